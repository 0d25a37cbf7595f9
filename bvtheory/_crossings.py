"""The zero crossings of a connection F: where F changes sign, and the one vehicle 3a stops at
(paper, section 2: the vehicle stops where F(S) = 0, F decreasing).

A property of F alone (no stimulus, no geometry), so it lives beside the connections; the rest
set {S = s0} (:mod:`bvtheory._attractor`), the checks and the repair use it. Re-exported as
:func:`bvtheory.zero_crossing`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from ._validate import shown
from .connection import DEFAULT_S_MAX, Connection

#: Grid points on [s_lo, s_hi] scanned for sign changes of F before ``brentq`` refines them. An
#: RBF with kernel width 1/4 of the range changes sign at most a few times per kernel, so 4001
#: points resolve every crossing that is not a double root closer than 1e-3 to another.
CROSSING_GRID = 4001
#: ``brentq`` absolute tolerance on s, and the bisection steps it falls back to (2^-200 of any range).
CROSSING_XTOL = 1e-14
BISECT_ITERS = 200



def sign_on(connection: Connection, s_lo: float, s_hi: float, *, n_grid: int = CROSSING_GRID) -> tuple[str, str]:
    """F's sign on [s_lo, s_hi] where it does not change sign, in words: (``"F > 0"`` etc., what the
    vehicle then does), read from the values of F on ``n_grid`` readings (the grid of
    :func:`zero_crossings`). The one wording of "F has no zero crossing here" for the attractor and
    the checks: zero is told apart from negative (F = 0 stands still, F < 0 drives backwards).

    >>> import bvtheory as bv
    >>> sign_on(bv.Connection.from_expr("0"), 0.0, 4.0)[0], sign_on(bv.linear(s0=-1.0), 0.0, 4.0)[0]
    ('F = 0', 'F < 0')
    """
    s = np.linspace(s_lo, s_hi, n_grid)
    with np.errstate(all="ignore"):
        v = np.asarray(connection(s), float)
    bad = np.flatnonzero(~np.isfinite(v))
    if bad.size:
        return (f"F is not a finite number at s = {s[bad[0]]:.6g} (F = {v[bad[0]]})",
                "its sign cannot be judged there")
    zero = v == 0.0
    if zero.all():
        return "F = 0", "the vehicle never moves (both wheels stand still)"
    at = f"s = {s[np.argmax(zero)]:.6g}" + (" and elsewhere" if zero.sum() > 1 else "")
    if (v > 0).all():
        return "F > 0", "the vehicle never stops: it runs through the source region and circles or leaves it"
    if (v < 0).all():
        return "F < 0", "the vehicle only moves backwards (paper, condition (i) violated)"
    if (v >= 0).all():
        return (f"F >= 0, F = 0 only at {at}",
                "F touches zero without crossing it: the vehicle never moves backwards, but has no crossing to stop at")
    if (v <= 0).all():
        return (f"F <= 0, F = 0 at {at}",
                "the vehicle never moves forward: it stands still where F = 0 and moves backwards elsewhere")
    return "F changes sign", "see the zero crossings"


def value_words(name: str, lo: float, hi: float) -> str:
    """An enclosure [lo, hi] of ``name`` (F or F') at a point, in words by its sign: ``"F = 0"``,
    ``"F < 0"``, ``"F <= 0"``, ``"F > 0"``, ``"F >= 0"``, or ``"F is not a real number"`` (NaN
    bounds), so a reason says what F actually is there.

    >>> value_words("F", 0.0, 0.0), value_words("F", -2.0, -1.0), value_words("F'", 0.0, 0.5)
    ('F = 0', 'F < 0', "F' >= 0")
    """
    if not (lo <= hi):
        return f"{name} is not a real number"
    if lo == hi == 0.0:
        return f"{name} = 0"
    if hi < 0:
        return f"{name} < 0"
    if lo > 0:
        return f"{name} > 0"
    return f"{name} <= 0" if hi <= 0 else f"{name} >= 0" if lo >= 0 else f"{name} is near 0"


@dataclass(frozen=True)
class Crossing:
    """One sign change of F: at ``s``, ``direction`` "down" (+ to -) or "up" (- to +), slope F'(s)."""

    s: float
    direction: str
    slope: float

    def to_dict(self) -> dict:
        return {"s": self.s, "direction": self.direction, "slope": self.slope}


def _check_range(connection: Any, s_lo: Any, s_hi: Any) -> tuple[float, float]:
    if not isinstance(connection, Connection):
        raise TypeError(f"`connection` must be a Connection, got {type(connection).__name__}")
    if s_hi is None:
        s_hi = getattr(connection, "s_max", DEFAULT_S_MAX)
    vals = []
    for name, v in (("s_lo", s_lo), ("s_hi", s_hi)):
        if isinstance(v, bool) or not isinstance(v, (int, float, np.floating, np.integer)):
            raise TypeError(f"`{name}` must be a number, got {shown(v)}")
        if not math.isfinite(float(v)):
            raise ValueError(f"`{name}` must be finite, got {shown(v)}")
        vals.append(float(v))
    if vals[1] <= vals[0]:
        raise ValueError(f"`s_hi` must be > `s_lo`, got s_lo={vals[0]}, s_hi={vals[1]}")
    return vals[0], vals[1]


def zero_crossings(connection: Connection, s_lo: float = 0.0, s_hi: float | None = None, *,
                   n_grid: int = CROSSING_GRID) -> list[Crossing]:
    """Every sign change of F on [s_lo, s_hi], in increasing s.

    A zero exactly at an end of the range counts as a crossing if F has the opposite sign next to
    it inside the range ("down" at ``s_hi`` if F > 0 just below: the vehicle stops at the source).
    Zeros where F touches 0 without changing sign are not reported.

    Parameters
    ----------
    connection : Connection
    s_lo, s_hi : float
        The range; ``s_hi`` defaults to the connection's ``s_max`` (RBF) or 4 (the paper's S(0)).
    n_grid : int
        Grid points scanned before refining with ``brentq``.

    Returns
    -------
    list of Crossing

    Examples
    --------
    >>> import bvtheory as bv
    >>> [(round(c.s, 12), c.direction) for c in zero_crossings(bv.Connection.from_expr("cos(s)"), 0, 6)]
    [(1.570796326795, 'down'), (4.712388980385, 'up')]
    """

    lo, hi = _check_range(connection, s_lo, s_hi)
    dom = connection.domain   # a table: only the readings it covers (it does not extrapolate)
    if dom is not None:
        lo, hi = max(lo, dom[0]), min(hi, dom[1])
        if not lo < hi:
            raise ValueError(f"`connection` is defined on [{dom[0]:g}, {dom[1]:g}] only, outside "
                             f"[{s_lo:g}, {s_hi:g}]")
    if int(n_grid) < 2:
        raise ValueError(f"`n_grid` must be >= 2, got {shown(n_grid)}")
    s = np.linspace(lo, hi, int(n_grid))
    with np.errstate(all="ignore"):
        f = connection(s)
    if not np.all(np.isfinite(f)):
        i = int(np.flatnonzero(~np.isfinite(f))[0])
        raise ValueError(f"`connection` is not finite at s = {s[i]:g}: F = {f[i]}")
    sign = np.sign(f)
    out: list[Crossing] = []

    def add(root: float, direction: str) -> None:
        out.append(Crossing(float(root), direction, float(connection.derivative(root))))

    # exact zeros on the grid, run by run: a crossing if the sign differs on the two sides of the
    # run (a run reaching an end of the range counts, with the sign on its one side)
    zero = (sign == 0).astype(np.int8)
    edges = np.diff(np.concatenate([[0], zero, [0]]))
    for i0, i1 in zip(np.flatnonzero(edges == 1), np.flatnonzero(edges == -1) - 1):
        left = float(sign[i0 - 1]) if i0 > 0 else 0.0
        right = float(sign[i1 + 1]) if i1 < s.size - 1 else 0.0
        if left > 0 and right <= 0:
            add(s[i0], "down")
        elif left < 0 and right >= 0:
            add(s[i0], "up")
        elif left == 0 and right != 0:
            add(s[i1], "down" if right < 0 else "up")
    # strict sign changes between neighbouring grid points
    for j in np.flatnonzero(sign[:-1] * sign[1:] < 0):
        add(_root(connection, s[j], s[j + 1]), "down" if sign[j] > 0 else "up")
    out.sort(key=lambda c: c.s)
    return out


def _root(connection: Connection, a: float, b: float) -> float:
    """The zero of F in [a, b] (F(a) F(b) < 0): ``brentq``, and bisection where Brent's
    interpolation crawls (a zero of high order, (pi - s)^3, is flat enough to exhaust its 100 steps)."""
    from scipy.optimize import bisect, brentq

    f = lambda x: float(connection(x))  # noqa: E731
    try:
        return float(brentq(f, a, b, xtol=CROSSING_XTOL))
    except RuntimeError:
        return float(bisect(f, a, b, xtol=CROSSING_XTOL, maxiter=BISECT_ITERS))


def zero_crossing(connection: Connection, s_lo: float = 0.0, s_hi: float | None = None) -> float | None:
    """The zero crossing s0 a vehicle 3a stops at: the smallest s in [s_lo, s_hi] where F changes
    sign from + to -, or None if there is none.

    Examples
    --------
    >>> import bvtheory as bv
    >>> zero_crossing(bv.linear(s0=3.0), 0.0, 4.0)
    3.0
    >>> zero_crossing(bv.linear(s0=5.0), 0.0, 4.0) is None
    True
    """
    for c in zero_crossings(connection, s_lo, s_hi):
        if c.direction == "down":
            return c.s
    return None
