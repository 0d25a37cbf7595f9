"""Atomic file writes: a crash never leaves a half-written file.

The package's result files (trial and summary JSON, connection files, certificates, tables) are
written through :func:`atomic_write_text` / :func:`atomic_write_json`; ``learn/`` uses them too.
"""

from __future__ import annotations

import json
import os
import tempfile
from pathlib import Path
from typing import Any

#: Mode of a new file before the umask (what ``open(path, "w")`` uses): 0644 under umask 022.
NEW_FILE_MODE = 0o666


def current_umask() -> int:
    """The process's umask, read without changing it where the system says it (Linux 4.7+:
    ``/proc/self/status``), else by setting and restoring it."""
    try:
        with open("/proc/self/status") as fh:
            for line in fh:
                if line.startswith("Umask:"):
                    return int(line.split()[1], 8)
    except (OSError, ValueError, IndexError):
        pass
    mask = os.umask(0o022)
    os.umask(mask)
    return mask


def atomic_write_text(path: str | Path, text: str) -> Path:
    """Write ``text`` to ``path`` through a temporary file in the same folder and a rename.

    The rename is atomic on POSIX file systems, so readers see either the old file or the whole
    new one. Parent folders are created. The file gets the mode a plain ``open(path, "w")`` would
    give it (0666 less the umask: 0644 usually), not the temporary file's private 0600. Returns
    the path.
    """
    p = Path(path)
    p.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=f".{p.name}.", suffix=".tmp", dir=p.parent)
    try:
        with os.fdopen(fd, "w") as fh:
            os.fchmod(fh.fileno(), NEW_FILE_MODE & ~current_umask())
            fh.write(text)
            fh.flush()
            os.fsync(fh.fileno())
        os.replace(tmp, p)
    except BaseException:
        try:
            os.unlink(tmp)
        except FileNotFoundError:
            pass
        raise
    return p


def atomic_write_json(path: str | Path, data: Any) -> Path:
    """:func:`atomic_write_text` of ``json.dumps(data, indent=2)``; refuses NaN and infinity."""
    return atomic_write_text(path, json.dumps(data, indent=2, allow_nan=False) + "\n")
