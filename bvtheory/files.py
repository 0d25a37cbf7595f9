"""Result files: JSON-safe values and atomic writes (a crash never leaves a half-written file).

Output paths are checked before the work (:func:`check_output_file`, :func:`check_output_dir`,
:func:`certificate_paths`): a device, a folder, a missing folder or an empty name is refused at
once, not after minutes of computing.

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
    return atomic_write_bytes(path, text.encode("utf-8"))


def atomic_write_bytes(path: str | Path, data: bytes) -> Path:
    """:func:`atomic_write_text` for bytes (a figure, an NPZ archive)."""
    p = Path(path)
    p.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=f".{p.name}.", suffix=".tmp", dir=p.parent)
    try:
        with os.fdopen(fd, "wb") as fh:
            os.fchmod(fh.fileno(), NEW_FILE_MODE & ~current_umask())
            fh.write(data)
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


# ------------------------------------------------------------------------ output paths, checked before the work


def check_output_file(path: Any, name: str = "path", *, make_parents: bool = False,
                      suffixes: Any = None) -> Path:
    """``path`` as a place a result file may be written to, checked before any work is done.

    Accepted: an existing regular file (it is replaced, atomically) or a new name in an existing,
    writable folder (``make_parents``: also in folders still to be made, where the nearest existing
    one is writable). Refused with ``ValueError`` naming the argument ``name``: an empty path, a
    folder, a device (``/dev/null``), a pipe or socket, a missing folder, an unwritable one, and,
    with ``suffixes`` (lower case, with the dot), any other suffix.

    Examples
    --------
    >>> import tempfile
    >>> d = tempfile.mkdtemp()
    >>> check_output_file(f"{d}/out.json").name
    'out.json'
    >>> try:
    ...     check_output_file(d, "plot")
    ... except ValueError as exc:
    ...     print(str(exc)[:30])
    `plot` names a folder, not a f
    """
    if isinstance(path, Path):
        text = str(path)
    elif isinstance(path, str):
        text = path
    else:
        raise TypeError(f"`{name}` must be a file path (str or Path), got {type(path).__name__}")
    if not text.strip():
        raise ValueError(f"`{name}` is empty; give a file name")
    p = Path(text)
    if p.is_dir():
        raise ValueError(f"`{name}` names a folder, not a file ({text!r}); give a file name inside it, e.g. "
                         f"{str(p / ('out' + _example_suffix(suffixes)))!r}")
    if p.exists() and not p.is_file():
        raise ValueError(f"`{name}` names {text!r}, which exists and is not a regular file (a device, pipe or "
                         "socket); give the name of a regular file")
    if suffixes is not None and p.suffix.lower() not in suffixes:
        raise ValueError(f"`{name}` must end in one of {', '.join(sorted(suffixes))} (the format is taken from the "
                         f"suffix), got {text!r}")
    folder = p.parent
    if not folder.is_dir():
        if not make_parents:
            raise ValueError(f"`{name}`: the folder {str(folder)!r} of {text!r} does not exist; create it first")
        while not folder.exists():
            folder = folder.parent
        if not folder.is_dir():
            raise ValueError(f"`{name}`: {str(folder)!r} on the way to {text!r} is not a folder")
    if not os.access(folder, os.W_OK | os.X_OK):
        raise ValueError(f"`{name}`: cannot write into the folder {str(folder)!r} (permission denied)")
    return p


def _example_suffix(suffixes: Any) -> str:
    if not suffixes:
        return ".json"
    return ".png" if ".png" in suffixes else sorted(suffixes)[0]


def check_output_dir(path: Any, name: str = "out") -> Path:
    """``path`` as a folder a command may write into, checked before any work: an existing folder,
    or a new one whose nearest existing ancestor is a writable folder (the command makes the
    rest); anything else (an empty path, a file, a device) is refused naming ``name``."""
    if not isinstance(path, (str, Path)):
        raise TypeError(f"`{name}` must be a folder path (str or Path), got {type(path).__name__}")
    text = str(path)
    if not text.strip():
        raise ValueError(f"`{name}` is empty; give a folder name")
    p = Path(text)
    if p.exists() and not p.is_dir():
        raise ValueError(f"`{name}` names {text!r}, which exists and is not a folder; give a folder name")
    folder = p
    while not folder.exists():
        folder = folder.parent
    if not folder.is_dir():
        raise ValueError(f"`{name}`: {str(folder)!r} on the way to {text!r} is not a folder")
    if not os.access(folder, os.W_OK | os.X_OK):
        raise ValueError(f"`{name}`: cannot write into the folder {str(folder)!r} (permission denied)")
    return p


def certificate_paths(path: Any, name: str = "path") -> tuple[Path, Path]:
    """The two files of a certificate written to ``path``: the JSON ``path`` and its arrays beside
    it, ``path`` with the suffix ``.npz`` (``c.json`` -> ``c.npz``, ``c`` -> ``c.npz``). Both are
    checked by :func:`check_output_file`; a ``path`` ending in ``.npz`` is refused (the JSON would
    be written over its own arrays).

    >>> [p.name for p in certificate_paths("c.json")]
    ['c.json', 'c.npz']
    """
    json_path = check_output_file(path, name)
    npz = json_path.with_suffix(".npz")
    if npz == json_path:
        raise ValueError(f"`{name}` ends in .npz, the suffix of the certificate's arrays, so the JSON would be written "
                         f"over them ({str(path)!r}); name the JSON e.g. {str(json_path.with_suffix('.json'))!r} (its "
                         f"arrays then go to {str(npz)!r})")
    try:
        check_output_file(npz, name)
    except ValueError as exc:
        raise ValueError(f"{exc} (the certificate's arrays go to {str(npz)!r}, beside its JSON)") from None
    return json_path, npz


def check_distinct(paths: dict[str, Path]) -> None:
    """Refuse two outputs of one command that are the same file (``{"--plot": p, ...}``)."""
    seen: dict[Path, str] = {}
    for option, p in paths.items():
        key = Path(os.path.abspath(p))
        if key in seen:
            raise ValueError(f"`{seen[key]}` and `{option}` both write {str(p)!r}; give them different files")
        seen[key] = option


def atomic_write_json(path: str | Path, data: Any) -> Path:
    """:func:`atomic_write_text` of ``json.dumps(data, indent=2)``; refuses NaN and infinity."""
    return atomic_write_text(path, json.dumps(data, indent=2, allow_nan=False) + "\n")
