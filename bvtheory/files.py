"""Result files: JSON-safe values and atomic writes (a crash never leaves a half-written file).

Every result object's ``to_dict`` turns its numbers into plain JSON values with :func:`jsonable`
(NumPy arrays and scalars to lists and Python numbers, NaN and infinity to None), so that a
result dict always passes ``json.dumps(..., allow_nan=False)``. The package's result files
(trial and summary JSON, connection files, certificates, tables) are written through
:func:`atomic_write_text` / :func:`atomic_write_json`. ``learn/`` uses both.

Examples
--------
>>> import numpy as np
>>> jsonable({"x": np.array([1.0, np.nan]), 2: (np.int64(3), np.bool_(True)), "z": 1 - 2j})
{'x': [1.0, None], '2': [3, True], 'z': [1.0, -2.0]}
"""

from __future__ import annotations

import json
import math
import os
import tempfile
from pathlib import Path
from typing import Any

import numpy as np

#: Mode of a new file before the umask (what ``open(path, "w")`` uses): 0644 under umask 022.
NEW_FILE_MODE = 0o666


def jsonable(value: Any) -> Any:
    """``value`` as plain JSON values, recursively.

    Dicts get string keys; lists, tuples and NumPy arrays become lists (arrays nested by their
    shape); NumPy booleans, integers and floats become Python ones; a non-finite float becomes
    None; a complex number becomes ``[real, imag]`` (its parts kept as they are). Anything else
    (str, None, Python ints and bools) is returned unchanged.
    """
    if isinstance(value, dict):
        return {str(k): jsonable(x) for k, x in value.items()}
    if isinstance(value, (list, tuple)):
        return [jsonable(x) for x in value]
    if isinstance(value, np.ndarray):
        return jsonable(value.tolist())
    if isinstance(value, (complex, np.complexfloating)):
        return [float(value.real), float(value.imag)]
    if isinstance(value, (bool, np.bool_)):
        return bool(value)
    if isinstance(value, (int, np.integer)):
        return int(value)
    if isinstance(value, (float, np.floating)):
        return float(value) if math.isfinite(value) else None
    return value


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
