"""Checks of the numbers, poses and time grids that cross the public boundary.

One place for what every entry point (``simulate``, the noisy roll-out, the learner's returns,
the analysis) must refuse, with one wording: the argument's name, what was expected, what was
received, and the fix where there is one (STYLE.md, habit 4). Each check returns the value in
the form the code below it uses (a float, an int, an (m, 3) array), so a caller validates once
and passes the result on.

Public names for ``learn/`` are re-exported by :mod:`bvtheory.rollout` (poses, counts, time
grids) and :mod:`bvtheory.sampling` (:func:`check_generator`).
"""

from __future__ import annotations

import math
from collections.abc import Collection
from typing import Any

import numpy as np

#: Relative tolerance with which t_final must be a whole number of steps dt.
STEP_RTOL = 1e-9
#: Arrays with at most this many entries are printed in full in a message (else by shape).
SHOWN_ENTRIES = 8


def _plain(value: Any) -> Any:
    """``value`` with NumPy scalars as Python numbers, recursively through lists, tuples, dicts."""
    if isinstance(value, np.generic):
        return value.item()
    if isinstance(value, np.ndarray):
        return _plain(value.tolist())
    if isinstance(value, (list, tuple)):
        return type(value)(_plain(v) for v in value)
    if isinstance(value, dict):
        return {_plain(k): _plain(v) for k, v in value.items()}
    return value


def shown(value: Any) -> str:
    """``value`` as a message prints it: ``repr``, but NumPy numbers as plain numbers (``4.2``,
    not ``np.float64(4.2)``), also inside lists, tuples and dicts, and an array of more than
    :data:`SHOWN_ENTRIES` entries by its shape and dtype.

    >>> import numpy as np
    >>> shown(np.float64(4.2)), shown([np.int64(3), "a"]), shown(np.zeros((50, 2)))
    ('4.2', "[3, 'a']", 'an array of shape (50, 2) (float64)')
    """
    if isinstance(value, np.ndarray) and value.size > SHOWN_ENTRIES:
        return f"an array of shape {value.shape} ({value.dtype})"
    return repr(_plain(value))


def real_array(name: str, value: Any) -> np.ndarray:
    """``value`` as a float array, refusing what a plain ``np.array(value, dtype=float)`` would
    cast silently or mistake: complex numbers (the imaginary part would be dropped), booleans,
    strings ("1.5" would be parsed), and object arrays holding anything but real numbers. The one
    conversion of every array that crosses the public boundary (tables, networks, weights, poses).

    >>> real_array("s", [0, 1.5]).tolist()
    [0.0, 1.5]
    >>> try:
    ...     real_array("F", np.array([1.0, 1 + 2j]))
    ... except ValueError as exc:
    ...     print(str(exc)[:66])
    `F` must hold real numbers, got complex values (entry 1 is (1+2j))
    """
    try:
        a = np.asarray(value)
    except (TypeError, ValueError):
        raise ValueError(f"`{name}` must be a (nested) list of numbers of one shape, got {shown(value):.80}") from None
    kind = a.dtype.kind
    if kind == "O" and a.ndim == 0:
        raise ValueError(f"`{name}` must be a (nested) list of numbers, got {shown(value):.80}")
    if kind == "O":
        flat = a.ravel()
        for i, v in enumerate(flat.tolist()):
            if isinstance(v, (bool, np.bool_)) or not isinstance(v, (int, float, np.integer, np.floating)):
                if isinstance(v, (complex, np.complexfloating)):
                    kind = "c"
                    break
                raise ValueError(f"`{name}` must hold numbers; entry {_index(a.shape, i)} is {shown(v):.60}")
        else:
            return a.astype(float)
    if kind in "fiu":
        if not isinstance(value, np.ndarray) and _has_bool(value):   # [0, 1, True]: NumPy makes True a 1
            raise ValueError(f"`{name}` must hold numbers, got a boolean among them ({shown(value):.60})")
        return a.astype(float, copy=False)
    if kind == "c":
        flat = a.ravel()
        bad = next((i for i, v in enumerate(flat.tolist()) if complex(v).imag != 0), 0)
        where = f"entry {_index(a.shape, bad)} is " if a.ndim else ""
        raise ValueError(f"`{name}` must hold real numbers, got complex values ({where}"
                         f"{shown(complex(flat[bad])):.60}); pass the real part (np.real) if that is what is meant")
    what = {"b": "booleans", "U": "strings", "S": "bytes", "M": "dates", "m": "time spans"}.get(kind, f"{a.dtype}")
    raise ValueError(f"`{name}` must hold numbers, got {what} ({shown(value):.60})")


def _has_bool(value: Any) -> bool:
    """True if a (nested) list or tuple holds a bool (NumPy would have cast it to a number)."""
    if isinstance(value, (bool, np.bool_)):
        return True
    if isinstance(value, (list, tuple)):
        return any(_has_bool(v) for v in value)
    return False


def _index(shape: tuple[int, ...], flat: int) -> Any:
    """The index of flat entry ``flat`` of an array of ``shape``: an int in 1-D, else a tuple."""
    idx = tuple(int(i) for i in np.unravel_index(flat, shape)) if len(shape) != 1 else (flat,)
    return idx[0] if len(idx) == 1 else idx


def check_number(name: str, value: Any) -> float:
    """``value`` as a finite float; TypeError for a non-number (bools included), ValueError for
    nan/inf."""
    if isinstance(value, (bool, np.bool_)) or not isinstance(value, (int, float, np.floating, np.integer)):
        raise TypeError(f"`{name}` must be a number, got {shown(value)}")
    v = float(value)
    if not math.isfinite(v):
        raise ValueError(f"`{name}` must be finite, got {shown(value)}")
    return v


def check_positive(name: str, value: Any) -> float:
    """``value`` as a finite float > 0."""
    v = check_number(name, value)
    if v <= 0:
        raise ValueError(f"`{name}` must be > 0, got {shown(value)}")
    return v


def check_count(name: str, value: Any, minimum: int = 1) -> int:
    """``value`` as an int >= ``minimum`` (bools and floats refused)."""
    if isinstance(value, bool) or not isinstance(value, (int, np.integer)) or value < minimum:
        raise ValueError(f"`{name}` must be an integer >= {minimum}, got {shown(value)}")
    return int(value)


def check_choice(name: str, value: Any, choices: Collection[Any]) -> Any:
    """``value`` if it is one of ``choices``."""
    if value not in choices:
        raise ValueError(f"`{name}` must be one of {shown(list(choices))}, got {shown(value)}")
    return value


def check_generator(name: str, value: Any) -> np.random.Generator:
    """``value`` if it is a ``numpy.random.Generator`` (the one source of randomness, STYLE.md
    habit 6); a seed is not accepted where a generator is threaded through."""
    if not isinstance(value, np.random.Generator):
        raise TypeError(f"`{name}` must be a numpy.random.Generator, got {type(value).__name__}")
    return value


def check_poses(poses0: Any, name: str = "poses0") -> tuple[np.ndarray, bool]:
    """Validate start poses; returns an (m, 3) float array and whether one pose was given."""
    p = np.array(real_array(name, poses0))
    single = p.ndim == 1
    if single:
        p = p[None, :]
    if p.ndim != 2 or p.shape[1] != 3 or p.shape[0] == 0:
        raise ValueError(f"`{name}` must have shape (3,) or (m, 3) with m >= 1, got {np.shape(poses0)}")
    bad = np.argwhere(~np.isfinite(p))
    if bad.size:
        i = int(bad[0, 0])
        raise ValueError(f"`{name}` must be finite; pose {i} is {p[i].tolist()}")
    return p, single


def check_pose_columns(poses0: Any, n_poses: int, name: str = "poses0") -> np.ndarray:
    """Start poses given in CasADi's layout (3, M) with M = ``n_poses``; returns them as (M, 3)."""
    Z = real_array(name, poses0)
    if Z.shape != (3, n_poses):
        raise ValueError(f"`{name}` must have shape (3, {n_poses}) (one column per start pose), got {Z.shape}")
    return check_poses(Z.T, name)[0]


def check_time_grid(t_final: Any, dt: Any) -> tuple[float, float]:
    """Validate an end time (>= 0) and a step (> 0); returns them as floats."""
    t_final = check_number("t_final", t_final)
    dt = check_positive("dt", dt)
    if t_final < 0:
        raise ValueError(f"`t_final` must be >= 0, got {t_final}")
    return t_final, dt


def n_steps_for(t_final: float, dt: float, minimum: int = 0) -> int:
    """Number of steps of size ``dt`` in ``t_final``; it must be a whole number >= ``minimum``."""
    n = round(t_final / dt)
    if abs(n * dt - t_final) > STEP_RTOL * max(1.0, t_final):
        raise ValueError(f"`t_final` ({t_final}) must be a whole multiple of `dt` ({dt}); "
                         f"try t_final={n * dt:g}")
    if n < minimum:
        raise ValueError(f"`t_final` must be at least {minimum} step(s) dt, got {t_final}")
    return int(n)
