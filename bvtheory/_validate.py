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


def check_number(name: str, value: Any) -> float:
    """``value`` as a finite float; TypeError for a non-number (bools included), ValueError for
    nan/inf."""
    if isinstance(value, bool) or not isinstance(value, (int, float, np.floating, np.integer)):
        raise TypeError(f"`{name}` must be a number, got {value!r}")
    v = float(value)
    if not math.isfinite(v):
        raise ValueError(f"`{name}` must be finite, got {value!r}")
    return v


def check_positive(name: str, value: Any) -> float:
    """``value`` as a finite float > 0."""
    v = check_number(name, value)
    if v <= 0:
        raise ValueError(f"`{name}` must be > 0, got {value!r}")
    return v


def check_count(name: str, value: Any, minimum: int = 1) -> int:
    """``value`` as an int >= ``minimum`` (bools and floats refused)."""
    if isinstance(value, bool) or not isinstance(value, (int, np.integer)) or value < minimum:
        raise ValueError(f"`{name}` must be an integer >= {minimum}, got {value!r}")
    return int(value)


def check_choice(name: str, value: Any, choices: Collection[Any]) -> Any:
    """``value`` if it is one of ``choices``."""
    if value not in choices:
        raise ValueError(f"`{name}` must be one of {list(choices)}, got {value!r}")
    return value


def check_generator(name: str, value: Any) -> np.random.Generator:
    """``value`` if it is a ``numpy.random.Generator`` (the one source of randomness, STYLE.md
    habit 6); a seed is not accepted where a generator is threaded through."""
    if not isinstance(value, np.random.Generator):
        raise TypeError(f"`{name}` must be a numpy.random.Generator, got {type(value).__name__}")
    return value


def check_poses(poses0: Any, name: str = "poses0") -> tuple[np.ndarray, bool]:
    """Validate start poses; returns an (m, 3) float array and whether one pose was given."""
    try:
        p = np.array(poses0, dtype=float)
    except (TypeError, ValueError):
        raise ValueError(f"`{name}` must be an array of poses (x, y, theta)") from None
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
    Z = np.asarray(poses0, dtype=float)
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
