r"""Where vehicle 3a stops: the zero crossing s0 of F and the rest set {S = s0} (paper, 2 and 3.1).

**The zero crossing.** Coming from far away the vehicle reads a rising stimulus; it moves forward
while F(s) > 0 and stops where F first turns negative. :func:`zero_crossing` returns that value
s0: the smallest s in [s_lo, s_hi] where F changes sign from + to - (a fine grid, then
``brentq``). :func:`zero_crossings` lists every sign change with its direction.

**Continuous model** (eq. 1). x' = G cos(theta), y' = G sin(theta) with G = F o S vanish exactly
on {S = s0}; theta' = -(delta/d) grad G . e_p vanishes when e_p is perpendicular to grad G, so
the heading is parallel to +-grad S. The rest set is the level set {S = s0} with the heading
facing up the gradient (towards the source side), and the same set with the opposite heading
(facing away; repelling for a decreasing F, see :mod:`bvtheory._equilibria`). If s0 = S(source)
the level set is the source point and every heading is a rest pose (grad G = 0 there).

**Two-sensor model** (eqs. 2-3). v = 0 and omega = 0 need F(S(x_r)) = F(S(x_l)) = 0, so *both
sensors* read s0: the sensor pair is a chord of length delta with both ends on {S = s0}; the
midpoint is the chord's midpoint and the heading is the chord normal (e_p = (x_l - x_r)/delta).
For a radial stimulus with S(r0) = s0 the chord midpoints lie on the circle of radius

.. math::  r_m = \sqrt{r_0^2 - \delta^2/4}

(Pythagoras in the isosceles triangle source-x_r-x_l), none if r0 < delta/2. If s0 = S(source)
the sensors can never both read the maximum (they are delta apart, and the maximum is a single
point), so the two-sensor vehicle has no rest pose: it keeps moving around the source.

**Closed forms** with F = k (s0 - s). Inverse square S = g0/(1 + eta r^2): S(r0) = s0 gives
r0^2 = (g0/s0 - 1)/eta. Inverse distance S = g0/sqrt(1 + eta r^2): r0^2 = ((g0/s0)^2 - 1)/eta.

**How S = s0 is solved.** Radial stimuli: ``sympy.solve(profile - s0, r)`` (positive real roots),
falling back to a 1-D bracketing search on the profile. Otherwise the level set is traced on a
grid with matplotlib's contour generator (``contourpy``), resampled by arc length and every point
refined by Newton steps along the gradient to |S - s0| < :data:`LEVEL_TOL`.

**How the two-sensor rest poses are found** (non-radial stimuli). A rest pose is a chord (x_r, x_l)
of the level set of length delta, so the chords are solved for directly, as the curve
{S(p) = s0, S(q) = s0, |q - p| = delta} in the space of the two sensor positions (4 unknowns, 3
equations). Seeds: every level-set point p (resampled to at most :data:`CHORD_SEED_SPACING` delta
apart) with every place where the distance to p, walked along any component of the level set,
crosses delta (chords between two components included); each is projected onto the equations.
From a seed the chord curve is traced by pseudo-arclength continuation until it closes (on
itself, or on the same chord with the sensors swapped), leaves the tracing box or stalls; seeds on
a traced curve start no new trace. No guess is anchored to a level-set point, so there is no limit
on how far the midpoint lies from the level set or how far the heading turns from its normal (a
level ellipse barely longer than delta has its rest poses near its centre, facing along the minor
axis). Every reported pose is verified: both sensors read s0 to :data:`LEVEL_TOL`. The heading
at each chord is the one facing up the gradient, (grad S(x_r) + grad S(x_l)) . u >= 0; along one
curve it can flip by pi where that product changes sign.
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import sympy as sp

from ._crossings import CROSSING_GRID as CROSSING_GRID  # re-exported: zero crossings are a property of F
from ._crossings import Crossing as Crossing
from ._crossings import sign_on
from ._crossings import zero_crossing as zero_crossing
from ._crossings import zero_crossings as zero_crossings
from ._repr import compact_repr
from ._validate import shown
from .expressions import numpy_modules
from .files import jsonable
from .model import MODELS
from .stimulus import Stimulus
from .vehicle import Vehicle

#: s0 counts as the peak S(source) if it is within this relative distance of it (brentq finds a
#: crossing at the peak to ~1e-14; learned F's that cross within 1e-9 of the peak are "at" it).
PEAK_RTOL = 1e-9
#: Level-set points must satisfy |S - s0| below this (the brief's acceptance is 1e-8).
LEVEL_TOL = 1e-10
#: Newton iterations for level-set and two-sensor refinement (quadratic convergence: 5-6 suffice).
NEWTON_ITERS = 40
#: Grid points per side for tracing a level set.
LEVEL_GRID = 401
#: The tracing box (half-width L around the sources' centre) doubles until S < s0 on its boundary,
#: at most this many times (then the level set is reported as clipped by the box).
MAX_DOUBLINGS = 12
#: If doubling the tracing box lowers max S on its boundary by less than this (relative), S does not
#: decay in some direction and the box stops growing (the level set is then clipped by it).
NO_DECAY_RTOL = 1e-3
#: At least this many points per connected component of a traced level set.
MIN_POINTS_PER_CURVE = 16
#: Two-sensor rest poses are chords (p, q) of the level set with |q - p| = delta. Seeds: every level-set
#: point p, the level set resampled to at most this many delta apart (so a chord curve whose sensors
#: sweep less than this along the level set can be missed; 1/16 delta is 0.0125 at the default delta)...
CHORD_SEED_SPACING = 1.0 / 16.0
#: ... and this many seed points in total, shared by length (finer on a small level set; the pairs are
#: examined in chunks of CHORD_CHUNK rows).
CHORD_MAX_SEEDS = 1500
CHORD_CHUNK = 512
#: Chord equations solved to max |residual| below this (stimulus units; well inside LEVEL_TOL).
CHORD_RES_TOL = 1e-13
#: Newton iterations per projection or continuation step (quadratic convergence: 3-5 suffice).
CHORD_NEWTON_ITERS = 12
#: Continuation: longest step (x delta, in the space of the two sensor positions) ...
CHORD_MAX_STEP = 0.5
#: ... the largest turn of the tangent per step (rad) ...
CHORD_MAX_TURN = 0.15
#: ... the shortest step (x delta) before the trace is reported as stalled, and the most steps per trace.
CHORD_MIN_STEP = 1e-10
CHORD_MAX_STEPS = 20_000
#: A seed within this fraction of the longest step of a traced curve (or of its mirror, the sensors
#: swapped) lies on it and starts no new trace; at most CHORD_MAX_COMPONENTS traces.
CHORD_COVER = 0.25
CHORD_MAX_COMPONENTS = 64

MODEL_NAMES = tuple(MODELS)


# ------------------------------------------------------------------------ the result


def _ro(a: Any) -> np.ndarray:
    arr = np.array(a, dtype=float)
    arr.setflags(write=False)
    return arr


@dataclass(frozen=True, eq=False)
class Attractor:
    """The rest set of a vehicle 3a: where it stops, and facing where.

    Attributes
    ----------
    model : str
        ``"two-sensor"`` or ``"continuous"``.
    s0 : float or None
        The zero crossing of F the vehicle stops at (:func:`zero_crossing` on [0, S(source)]).
    kind : str
        ``"point"`` (the source), ``"curve"`` (closed or clipped curves) or ``"none"``.
    points : ndarray, shape (k, 2)
        Midpoints (x, y) sampled on the rest set.
    headings : ndarray, shape (k,)
        The rest heading at each point, facing the source side (up the gradient; two-sensor: the
        chord normal turned so that (grad S(x_r) + grad S(x_l)) . u >= 0, which can flip by pi
        along a curve where that product changes sign). The opposite heading theta + pi is also a
        rest pose (a repelling one for a decreasing F). NaN where every heading is a rest pose
        (continuous model at the source).
    radius : float or None
        Distance of the rest set from the source for radial stimuli (0 at the source).
    curves : tuple of ndarray, each (k_i, 2)
        The points split into connected components.
    method : str
        ``"symbolic"`` (sympy solved S = s0), ``"radial-numeric"`` (1-D root search on a radial
        profile), ``"level-set"`` (traced and Newton-refined) or ``"none"``.
    reason : str
        Plain words: what the vehicle does.
    closed : tuple of bool
        Whether each curve is closed (False when clipped by the tracing box, or, two-sensor, when
        the trace of the chords did not close: the reason says why).
    curve_headings : tuple of ndarray, each (k_i,)
        Headings split like ``curves``.
    source : (float, float)
        The stimulus's source.
    all_headings : bool
        True when every heading is a rest pose (the continuous model with s0 = S(source)).
    level_residual : float
        max |S - s0| over the points (two-sensor: over both sensors); 0 for kind "none".
    """

    model: str
    s0: float | None
    kind: str
    points: np.ndarray
    headings: np.ndarray
    radius: float | None
    curves: tuple
    method: str
    reason: str
    closed: tuple = ()
    curve_headings: tuple = ()
    source: tuple = (0.0, 0.0)
    all_headings: bool = False
    level_residual: float = 0.0
    radii: tuple = field(default=())

    __repr__ = compact_repr

    def __post_init__(self) -> None:
        if self.model not in MODEL_NAMES:
            raise ValueError(f"`model` must be one of {list(MODEL_NAMES)}, got {shown(self.model)}")
        if self.kind not in ("point", "curve", "none"):
            raise ValueError(f"`kind` must be 'point', 'curve' or 'none', got {shown(self.kind)}")
        pts = _ro(np.reshape(self.points, (-1, 2)))
        hd = _ro(np.reshape(self.headings, (-1,)))
        if hd.shape[0] != pts.shape[0]:
            raise ValueError(f"`headings` has {hd.shape[0]} entries but `points` has {pts.shape[0]}")
        object.__setattr__(self, "points", pts)
        object.__setattr__(self, "headings", hd)
        object.__setattr__(self, "curves", tuple(_ro(np.reshape(c, (-1, 2))) for c in self.curves))
        object.__setattr__(self, "curve_headings", tuple(_ro(h) for h in self.curve_headings))
        if not self.closed:
            object.__setattr__(self, "closed", tuple(False for _ in self.curves))

    @property
    def poses(self) -> np.ndarray:
        """Rest poses (x, y, theta) facing the source side, shape (k, 3)."""
        return np.column_stack([self.points, self.headings])

    def to_dict(self) -> dict:
        """JSON-safe: lists, floats, None (NaN headings become None)."""
        return {
            "model": self.model, "s0": self.s0, "kind": self.kind, "method": self.method,
            "reason": self.reason, "radius": self.radius, "radii": [float(r) for r in self.radii],
            "source": [float(v) for v in self.source], "all_headings": self.all_headings,
            "level_residual": float(self.level_residual),
            "points": jsonable(self.points), "headings": jsonable(self.headings),
            "curves": [jsonable(c) for c in self.curves], "closed": [bool(c) for c in self.closed],
        }

    def plot(self, ax: Any = None, **kwargs: Any) -> Any:
        """Draw with :func:`bvtheory.plot.plot_attractor`; returns the axes."""
        from .plot import plot_attractor

        return plot_attractor(self, ax=ax, **kwargs)

    def distance(self, xy: Any) -> np.ndarray:
        """Distance of points to the rest set (midpoints), shape (m,) for ``xy`` of shape (m, 2).

        Radial stimuli: exactly |  |x - source| - r |. Otherwise the distance to the polyline
        through the sampled points (closed curves closed). ``inf`` for kind "none".
        """
        p = np.asarray(xy, dtype=float)
        if p.ndim == 1:
            p = p[None, :]
        if p.ndim != 2 or p.shape[1] != 2:
            raise ValueError(f"`xy` must have shape (m, 2), got {np.shape(xy)}")
        if self.kind == "none":
            return np.full(p.shape[0], np.inf)
        if self.radii:
            r = np.hypot(p[:, 0] - self.source[0], p[:, 1] - self.source[1])
            return np.min(np.abs(r[:, None] - np.asarray(self.radii)[None, :]), axis=1)
        best = np.full(p.shape[0], np.inf)
        for c, closed in zip(self.curves, self.closed):
            a = c if not closed else np.vstack([c, c[:1]])
            if a.shape[0] == 1:
                best = np.minimum(best, np.hypot(*(p - a[0]).T))
                continue
            s0, s1 = a[:-1], a[1:]
            seg = s1 - s0
            L2 = np.maximum(np.sum(seg**2, axis=1), 1e-300)
            t = np.clip(np.einsum("mkj,kj->mk", p[:, None, :] - s0[None], seg) / L2, 0.0, 1.0)
            proj = s0[None] + t[..., None] * seg[None]
            best = np.minimum(best, np.min(np.linalg.norm(p[:, None, :] - proj, axis=2), axis=1))
        return best


# ------------------------------------------------------------------------ solving S = s0


#: The level symbol of :func:`_general_radial_solutions`.
_LEVEL = sp.Symbol("s_level", positive=True)


@functools.lru_cache(maxsize=64)
def _general_radial_solutions(prof: sp.Expr, r: sp.Symbol) -> tuple[sp.Expr, ...] | None:
    """The solutions r(s) of profile(r) = s for a symbol s, solved once per profile (None where
    sympy cannot): evaluating them at a reading costs a millisecond, a solve of its own ~0.1 s."""
    try:
        return tuple(sp.solve(sp.Eq(prof, _LEVEL), r, simplify=False, check=False))
    except (NotImplementedError, TypeError, ValueError):
        return None


def _positive_real_roots(sols: Any, prof: sp.Expr, r: sp.Symbol, s0: float, at: Any = None) -> list[float]:
    """The real positive values among ``sols`` (evaluated to 30 digits, at ``at`` if given) that
    really solve profile = s0 (the solves run without checksol)."""
    roots = []
    for sol in sols:
        v = complex(sp.N(sol if at is None else sol.subs(at), 30))
        if abs(v.imag) <= 1e-12 * max(1.0, abs(v.real)) and v.real > 0:
            roots.append(float(v.real))
    return [x for x in roots if abs(float(prof.subs(r, x)) - s0) <= 1e-9 * max(1.0, abs(s0))]


def _radial_roots(stimulus: Stimulus, s0: float) -> tuple[list[float], str]:
    """Positive radii r with profile(r) = s0: sympy first (its general solution r(s), solved once
    per profile, then a solve for this s0 if that finds none), then a bracketing scan."""
    prof = stimulus.radial_profile
    assert prof is not None
    r = next(iter(prof.free_symbols)) if prof.free_symbols else sp.Symbol("r", nonnegative=True)
    general = _general_radial_solutions(prof, r) if prof.free_symbols else None
    if general:
        roots = _positive_real_roots(general, prof, r, s0, at={_LEVEL: sp.Float(s0, 30)})
        if roots:
            return sorted(roots), "symbolic"
    try:
        # no simplify and no checksol (~0.5 s): the real positive roots are verified just below
        sols = sp.solve(sp.Eq(prof, sp.Float(s0)), r, simplify=False, check=False)
        roots = _positive_real_roots(sols, prof, r, s0)
        if sols:
            return sorted(roots), "symbolic"
    except (NotImplementedError, TypeError, ValueError):
        pass
    from scipy.optimize import brentq

    f = sp.lambdify(r, prof - s0, numpy_modules(prof))
    rr = np.concatenate([np.linspace(0.0, 10.0, 2001)[1:], np.geomspace(10.0, 1e6, 400)[1:]])
    vals = np.asarray(f(rr), float)
    roots = [float(brentq(f, rr[i], rr[i + 1], xtol=1e-15))
             for i in np.flatnonzero(np.sign(vals[:-1]) * np.sign(vals[1:]) < 0)]
    roots += [float(rr[i]) for i in np.flatnonzero(vals == 0)]
    return sorted(roots), "radial-numeric"


def _newton_level(stimulus: Stimulus, pts: np.ndarray, s0: float) -> np.ndarray:
    """Newton steps along the gradient: p <- p - (S(p) - s0) grad S / |grad S|^2."""
    p = np.array(pts, float)
    for _ in range(NEWTON_ITERS):
        res = stimulus.value(p[:, 0], p[:, 1]) - s0
        if np.all(np.abs(res) < 1e-3 * LEVEL_TOL):
            break
        g = stimulus.gradient(p[:, 0], p[:, 1])
        g2 = np.sum(g**2, axis=1)
        step = np.where(g2[:, None] > 0, res[:, None] * g / np.where(g2 > 0, g2, 1.0)[:, None], 0.0)
        p = p - step
    return p


def _resample(line: np.ndarray, n: int, closed: bool) -> np.ndarray:
    seg = np.linalg.norm(np.diff(line, axis=0), axis=1)
    s = np.concatenate([[0.0], np.cumsum(seg)])
    if s[-1] <= 0:
        return line[:1]
    t = np.linspace(0.0, s[-1], n + 1 if closed else n)
    if closed:
        t = t[:-1]
    return np.column_stack([np.interp(t, s, line[:, j]) for j in range(line.shape[1])])


def _trace_level_set(stimulus: Stimulus, s0: float, n_points: int
                     ) -> tuple[list[np.ndarray], list[bool], bool, tuple[np.ndarray, float]]:
    """Connected components of {S = s0}: (curves, closed flags, clipped by the box, (box centre, half-width))."""
    import contourpy

    srcs = np.array(stimulus.sources, float)
    centre = srcs.mean(axis=0)
    spread = float(np.max(np.linalg.norm(srcs - centre, axis=1)))
    # start from the radius the quadratic approximation at the source predicts
    h = stimulus.hessian(*stimulus.source)
    a = float(np.max(np.abs(np.linalg.eigvalsh(h))))
    r_est = math.sqrt(2.0 * max(stimulus.peak - s0, 0.0) / a) if a > 0 else 1.0
    L = max(1.5 * spread + r_est, 1.2 * r_est, 1e-6)
    clipped = True
    previous = math.inf
    for _ in range(MAX_DOUBLINGS + 1):
        g = np.linspace(-L, L, LEVEL_GRID)
        xx, yy = np.meshgrid(centre[0] + g, centre[1] + g)
        with np.errstate(all="ignore"):
            z = stimulus.value(xx, yy)
        edge = np.concatenate([z[0], z[-1], z[:, 0], z[:, -1]])
        top = float(np.max(edge)) if np.all(np.isfinite(edge)) else math.inf
        if top < s0:
            clipped = False
            break
        if top >= previous * (1.0 - NO_DECAY_RTOL):
            break  # S does not decay along some direction (a ridge): the level set is unbounded
        previous = top
        L *= 2.0
    gen = contourpy.contour_generator(centre[0] + g, centre[1] + g, z, line_type="Separate")
    lines = [np.asarray(ln, float) for ln in gen.lines(s0) if len(ln) >= 2]
    if not lines:
        return [], [], clipped, (centre, L)
    lengths = np.array([np.sum(np.linalg.norm(np.diff(ln, axis=0), axis=1)) for ln in lines])
    total = float(lengths.sum()) or 1.0
    curves, closed = [], []
    for ln, length in zip(lines, lengths):
        is_closed = bool(np.allclose(ln[0], ln[-1], atol=1e-12 * max(1.0, L)))
        n = max(MIN_POINTS_PER_CURVE, int(round(n_points * length / total)))
        pts = _newton_level(stimulus, _resample(ln, n, is_closed), s0)
        curves.append(pts)
        closed.append(is_closed)
    return curves, closed, clipped, (centre, L)


# ------------------------------------------------------------------------ two-sensor rest poses: chords


def _chord_eqs(stimulus: Stimulus, z: np.ndarray, s0: float, delta: float) -> tuple[np.ndarray, np.ndarray]:
    """Residuals E (k, 3) and Jacobians J (k, 3, 4) of the chord equations at z = (p, q), shape (k, 4):
    S(p) = s0, S(q) = s0, (|q - p|^2 - delta^2) / (2 delta) = 0."""
    pq = z.reshape(-1, 2, 2)
    v = stimulus.value(pq[..., 0], pq[..., 1])
    g = stimulus.gradient(pq[..., 0], pq[..., 1])
    d = pq[:, 1] - pq[:, 0]
    E = np.column_stack([v - s0, (np.sum(d**2, axis=1) - delta**2) / (2 * delta)])
    J = np.zeros((len(z), 3, 4))
    J[:, 0, :2] = g[:, 0]
    J[:, 1, 2:] = g[:, 1]
    J[:, 2, :2] = -d / delta
    J[:, 2, 2:] = d / delta
    return E, J


def _chord_project(stimulus: Stimulus, z: np.ndarray, s0: float, delta: float,
                   iters: int = CHORD_NEWTON_ITERS) -> tuple[np.ndarray, np.ndarray]:
    """Gauss-Newton with the least-norm step onto the chord manifold; (z (k, 4), max |residual| (k,))."""
    z = np.array(z, float)
    for _ in range(iters):
        E, J = _chord_eqs(stimulus, z, s0, delta)
        if np.all(np.abs(E) < CHORD_RES_TOL):
            break
        JJt = np.einsum("kij,klj->kil", J, J)
        with np.errstate(all="ignore"):
            lam = np.linalg.solve(JJt + 1e-300 * np.eye(3), E[..., None])[..., 0]
        step = np.einsum("kij,ki->kj", J, lam)
        z = z - np.where(np.isfinite(step), step, 0.0)
    E, _ = _chord_eqs(stimulus, z, s0, delta)
    return z, np.max(np.abs(E), axis=1)


def _chord_seeds(stimulus: Stimulus, curves: list[np.ndarray], closed: list[bool], s0: float,
                 delta: float) -> np.ndarray:
    """Chords (p, q) with |q - p| = delta and both ends on the level set, shape (k, 4).

    Every sample point p of the level set (resampled to at most :data:`CHORD_SEED_SPACING` delta
    apart) is paired with every place where the distance to p, walked along any component,
    crosses delta; the linear guesses are projected onto the chord equations."""
    pts, nxt = [], []
    offset = 0
    lengths = [float(np.sum(np.linalg.norm(np.diff(np.vstack([c, c[:1]]) if cl else c, axis=0), axis=1)))
               for c, cl in zip(curves, closed)]
    total = sum(lengths) or 1.0
    for c, cl, length in zip(curves, closed, lengths):
        # the whole budget of seed points, shared by length (a small level set is sampled finely:
        # its chord curve may sweep only a sliver of it), and at least CHORD_SEED_SPACING delta apart
        n = max(len(c), int(round(CHORD_MAX_SEEDS * length / total)),
                min(CHORD_MAX_SEEDS, math.ceil(length / (CHORD_SEED_SPACING * delta))))
        if n > len(c):
            c = _newton_level(stimulus, _resample(np.vstack([c, c[:1]]) if cl else c, n, cl), s0)
        k = len(c)
        idx = np.arange(k) + 1
        if cl:
            idx[-1] = 0
        else:
            idx[-1] = -1
        pts.append(c)
        nxt.append(np.where(idx >= 0, idx + offset, -1))
        offset += k
    P = np.vstack(pts)
    after = np.concatenate(nxt)
    seg = after >= 0
    i0, i1 = np.flatnonzero(seg), after[seg]
    seeds = []
    for start in range(0, len(P), CHORD_CHUNK):
        p = P[start:start + CHORD_CHUNK]
        D = np.linalg.norm(p[:, None, :] - P[None, :, :], axis=2) - delta
        a, b = D[:, i0], D[:, i1]
        ii, jj = np.nonzero((a < 0) != (b < 0))
        if not len(ii):
            continue
        w = a[ii, jj] / (a[ii, jj] - b[ii, jj])
        q = P[i0[jj]] + w[:, None] * (P[i1[jj]] - P[i0[jj]])
        seeds.append(np.column_stack([p[ii], q]))
    if not seeds:
        return np.empty((0, 4))
    z, res = _chord_project(stimulus, np.vstack(seeds), s0, delta)
    return z[res < CHORD_RES_TOL]


def _swap(z: np.ndarray) -> np.ndarray:
    return np.concatenate([z[..., 2:], z[..., :2]], axis=-1)


def _continue_chords(stimulus: Stimulus, z0: np.ndarray, s0: float, delta: float, box: tuple[np.ndarray, float],
                     h_max: float, direction: float = 1.0) -> tuple[np.ndarray, str, np.ndarray]:
    """Pseudo-arclength continuation of the chord curve from ``z0`` (on it), shape (4,).

    Predictor along the tangent (the null vector of the 3 x 4 Jacobian), Newton corrector on the
    chord equations plus the arclength condition; the step halves when the corrector fails or the
    tangent turns by more than :data:`CHORD_MAX_TURN` and grows after easy steps.

    Returns (points (k, 4), how it ended, lead-in (j, 4)): "closed" (the last point is the first
    again, or the first with the sensors swapped, the same rest pose), "box" (left the tracing
    box), "stalled" (the step fell below :data:`CHORD_MIN_STEP` delta) or "steps"
    (:data:`CHORD_MAX_STEPS`). Where two branches of the chord curve pass closer than a step (near
    a singular level set) the trace can change branch and run into a loop that misses ``z0``: the
    loop is returned, closed, and the way into it as the lead-in."""
    centre, L = box
    z = z0.copy()
    _, J = _chord_eqs(stimulus, z[None], s0, delta)
    t = np.linalg.svd(J[0])[2][-1] * direction
    h = h_max / 4
    out = np.empty((CHORD_MAX_STEPS + 1, 4))
    out[0] = z
    arc = np.zeros(CHORD_MAX_STEPS + 1)
    k = 0
    empty = np.empty((0, 4))
    while k < CHORD_MAX_STEPS:
        ok = False
        n_iter = 0
        while h >= CHORD_MIN_STEP * delta:
            zp = z + h * t
            zn = zp.copy()
            for n_iter in range(CHORD_NEWTON_ITERS):  # noqa: B007 - the count is used below
                E, J = _chord_eqs(stimulus, zn[None], s0, delta)
                if np.max(np.abs(E)) < CHORD_RES_TOL:
                    break
                A = np.vstack([J[0], t])
                rhs = np.concatenate([E[0], [t @ (zn - zp)]])
                try:
                    zn = zn - np.linalg.solve(A, rhs)
                except np.linalg.LinAlgError:
                    break
            E, J = _chord_eqs(stimulus, zn[None], s0, delta)
            tn = np.linalg.svd(J[0])[2][-1]
            tn = tn if tn @ t >= 0 else -tn
            if (np.all(np.isfinite(zn)) and np.max(np.abs(E)) < CHORD_RES_TOL and tn @ t > math.cos(CHORD_MAX_TURN)
                    and np.linalg.norm(zn - z) < 2 * h):
                ok = True
                break
            h /= 2
        if not ok:
            return out[:k + 1].copy(), "stalled", empty
        k += 1
        arc[k] = arc[k - 1] + float(np.linalg.norm(zn - z))
        z, t = zn, tn
        out[k] = z
        if n_iter <= 2:
            h = min(h * 1.5, h_max)
        m = 0.5 * (z[:2] + z[2:])
        if np.any(np.abs(z.reshape(2, 2) - centre) > L) or np.any(np.abs(m - centre) > L):
            return out[:k + 1].copy(), "box", empty
        if arc[k] <= 4 * h:
            continue
        # back at the start (or at the start with the sensors swapped: the same rest pose)
        for target in (z0, _swap(z0)):
            if np.linalg.norm(z - target) < 1.5 * h:
                out[k] = target
                return out[:k + 1].copy(), "closed", empty
        # back at an earlier point of this trace: a loop entered after a change of branch
        old = int(np.searchsorted(arc[:k], arc[k] - 4 * h))
        if old > 1:
            dist = np.linalg.norm(out[1:old] - z, axis=1)
            j = int(np.argmin(dist))
            if dist[j] < 1.5 * h:
                j += 1
                out[k] = out[j]
                return out[j:k + 1].copy(), "closed", out[:j + 1].copy()
    return out[:k + 1].copy(), "steps", empty


def _densify(line: np.ndarray, spacing: float) -> np.ndarray:
    """The polyline ``line`` (n, k) with points added so that neighbours are at most ``spacing`` apart."""
    if len(line) < 2:
        return line
    seg = np.linalg.norm(np.diff(line, axis=0), axis=1)
    parts = [line[:1]]
    for a, b, length in zip(line[:-1], line[1:], seg):
        m = max(1, int(math.ceil(length / spacing)))
        w = np.arange(1, m + 1)[:, None] / m
        parts.append(a + w * (b - a))
    return np.vstack(parts)


def _chord_poses(stimulus: Stimulus, z: np.ndarray, delta: float) -> np.ndarray:
    """Rest poses (k, 3) of chords z = (p, q): midpoint, heading with e_p along the chord, turned so
    that the vehicle faces up the gradient, (grad S(x_r) + grad S(x_l)) . u >= 0."""
    p, q = z[:, :2], z[:, 2:]
    m = 0.5 * (p + q)
    ep = (q - p) / np.linalg.norm(q - p, axis=1, keepdims=True)
    th = np.arctan2(-ep[:, 0], ep[:, 1])
    g = stimulus.gradient(p[:, 0], p[:, 1]) + stimulus.gradient(q[:, 0], q[:, 1])
    u = np.column_stack([np.cos(th), np.sin(th)])
    th = np.where(np.sum(g * u, axis=1) < 0, th + np.pi, th)
    return np.column_stack([m, np.mod(th + np.pi, 2 * np.pi) - np.pi])


def _two_sensor_rest_set(stimulus: Stimulus, curves: list[np.ndarray], closed: list[bool], s0: float,
                         delta: float, box: tuple[np.ndarray, float], n_points: int
                         ) -> tuple[list[np.ndarray], list[np.ndarray], list[bool], list[str]]:
    """Rest poses of the two-sensor model: the chords of length delta of {S = s0}, traced.

    Returns, per component of the chord curve: midpoints (k, 2), headings (k,), closed flag, and
    how the trace ended (see :func:`_continue_chords`)."""
    from scipy.spatial import cKDTree

    seeds = _chord_seeds(stimulus, curves, closed, s0, delta)
    if not len(seeds):
        return [], [], [], []
    level_length = sum(float(np.sum(np.linalg.norm(np.diff(c, axis=0), axis=1))) for c in curves)
    h_max = max(min(CHORD_MAX_STEP * delta, level_length / MIN_POINTS_PER_CURVE), 1e-9)
    traced: list[tuple[np.ndarray, bool, str]] = []
    covered = np.zeros(len(seeds), bool)
    for _ in range(CHORD_MAX_COMPONENTS):
        left = np.flatnonzero(~covered)
        if not len(left):
            break
        z0 = seeds[left[0]]
        fwd, end, lead = _continue_chords(stimulus, z0, s0, delta, box, h_max)
        if end == "closed":  # the last point is the first again (or the first with the sensors swapped)
            line, is_closed = fwd, True
        else:
            back, end_b, lead_b = _continue_chords(stimulus, z0, s0, delta, box, h_max, direction=-1.0)
            if end_b == "closed":
                line, is_closed, end, lead = back, True, end_b, lead_b
            else:
                line, is_closed = np.vstack([back[::-1], fwd[1:]]), False
                end = end if end == end_b else f"{end_b}/{end}"
        traced.append((line, is_closed, end))
        seglen = np.linalg.norm(np.diff(line, axis=0), axis=1)
        tol = CHORD_COVER * (float(np.max(seglen)) if len(seglen) else h_max) + 1e-9 * delta
        dense = _densify(np.vstack([line, lead]) if len(lead) else line, tol / 2)
        tree = cKDTree(np.vstack([dense, _swap(dense)]))
        covered |= np.isfinite(tree.query(seeds, distance_upper_bound=tol)[0])
        covered[left[0]] = True
    lengths = []
    for line, _, _ in traced:
        lengths.append(float(np.sum(np.linalg.norm(np.diff(line, axis=0), axis=1))))
    total = sum(lengths) or 1.0
    out_c, out_h, out_closed, ends = [], [], [], []
    for (line, is_closed, end), length in zip(traced, lengths):
        n = max(MIN_POINTS_PER_CURVE, int(round(n_points * length / total)))
        z = _resample(line, n, is_closed) if len(line) > 1 else line
        z, _ = _chord_project(stimulus, z, s0, delta)
        poses = _chord_poses(stimulus, z, delta)
        out_c.append(poses[:, :2])
        out_h.append(poses[:, 2])
        out_closed.append(is_closed)
        ends.append(end)
    return out_c, out_h, out_closed, ends


def _none(model: str, s0: float | None, reason: str, source: tuple) -> Attractor:
    return Attractor(model, s0, "none", np.empty((0, 2)), np.empty(0), None, (), "none", reason,
                     source=source)


def _check_vehicle_model(vehicle: Any, model: Any) -> None:
    if not isinstance(vehicle, Vehicle):
        raise TypeError(f"`vehicle` must be a Vehicle, got {type(vehicle).__name__}")
    if model not in MODEL_NAMES:
        raise ValueError(f"`model` must be one of {list(MODEL_NAMES)}, got {shown(model)}")


def rest_set(vehicle: Vehicle, model: str, s0: float, *, n_points: int = 200) -> Attractor:
    """The rest set of ``model`` where the sensor(s) read ``s0`` (any zero of F, not only the
    one :func:`zero_crossing` picks); :func:`attractor` and :mod:`bvtheory._equilibria` use it.

    Returns an :class:`Attractor` (``kind`` "none" with the reason if the set is empty).
    """
    _check_vehicle_model(vehicle, model)
    if isinstance(n_points, bool) or not isinstance(n_points, (int, np.integer)) or n_points < 1:
        raise ValueError(f"`n_points` must be an integer >= 1, got {shown(n_points)}")
    S = vehicle.stimulus
    src = tuple(S.source)
    peak = S.peak
    delta = vehicle.delta
    if s0 > peak * (1 + PEAK_RTOL) + 1e-300:
        return _none(model, s0, f"S never reaches s0 = {s0:.6g} (S(source) = {peak:.6g}): the vehicle "
                     "never reads the zero of F", src)
    if abs(s0 - peak) <= PEAK_RTOL * max(abs(peak), 1e-300):
        if model == "continuous":
            return Attractor(model, s0, "point", np.array([src]), np.array([np.nan]), 0.0,
                             (np.array([src]),), "symbolic",
                             f"F(S(source)) = 0 (s0 = {s0:.6g} = S(source)): the continuous model rests at "
                             "the source with every heading (grad G = 0 there; the linear test is silent, "
                             "see local_stability)",
                             (True,), (np.array([np.nan]),), src, True, 0.0, (0.0,))
        return _none(model, s0, f"s0 = S(source) = {peak:.6g}: the two sensors, delta = {delta:g} apart, can "
                     "never both read the maximum, so the two-sensor vehicle has no rest pose; it keeps "
                     "moving, approaching and circling the source", src)
    if S.is_radial:
        roots, method = _radial_roots(S, s0)
        if not roots:
            return _none(model, s0, f"no radius r > 0 has S(r) = s0 = {s0:.6g}", src)
        radii = roots
        if model == "two-sensor":
            radii = [math.sqrt(r0**2 - delta**2 / 4) for r0 in roots if r0 >= delta / 2]
            if not radii:
                return _none(model, s0, f"the level circle r0 = {roots[0]:.6g} is smaller than delta/2 = "
                             f"{delta / 2:g}: no chord of length delta fits, so no rest pose", src)
        phi = np.linspace(0.0, 2 * np.pi, n_points, endpoint=False)
        curves = [np.column_stack([src[0] + rm * np.cos(phi), src[1] + rm * np.sin(phi)]) for rm in radii]
        # facing the source: theta = phi + pi, wrapped to (-pi, pi]
        heads = [np.mod(phi, 2 * np.pi) - np.pi for _ in radii]
        which = "continuous model: level circle S = s0" if model == "continuous" else \
            "two-sensor model: chord midpoints sqrt(r0^2 - delta^2/4)"
        reason = (f"F crosses zero at s0 = {s0:.6g}; radial stimulus, {which}, radius "
                  f"{', '.join(f'{r:.6g}' for r in radii)}; the vehicle stops there facing the source "
                  "(facing away is also a rest pose)")
        pts, hd = np.vstack(curves), np.concatenate(heads)
        return Attractor(model, s0, "curve", pts, hd, float(radii[0]), tuple(curves), method, reason,
                         tuple(True for _ in radii), tuple(heads), src, False,
                         _residual(S, model, pts, hd, s0, delta), tuple(float(r) for r in radii))
    curves, closed, clipped, box = _trace_level_set(S, s0, n_points)
    out_c, out_h, out_closed, dropped = [], [], [], 0
    ends: list[str] = []
    if model == "continuous":
        for c, cl in zip(curves, closed):
            keep = np.abs(S.value(c[:, 0], c[:, 1]) - s0) < LEVEL_TOL
            g = S.gradient(c[:, 0], c[:, 1])
            dropped += int(np.sum(~keep))
            if np.any(keep):
                out_c.append(c[keep])
                out_h.append(np.arctan2(g[keep, 1], g[keep, 0]))
                out_closed.append(cl and bool(np.all(keep)))
    elif curves:
        cs, hs, cls, ends = _two_sensor_rest_set(S, curves, closed, s0, delta, box, n_points)
        for c, h, cl in zip(cs, hs, cls):
            # verify every pose: both sensors read s0
            ep = np.column_stack([-np.sin(h), np.cos(h)])
            res = np.maximum(np.abs(S.value(*(c - delta / 2 * ep).T) - s0),
                             np.abs(S.value(*(c + delta / 2 * ep).T) - s0))
            keep = res < LEVEL_TOL
            dropped += int(np.sum(~keep))
            if np.any(keep):
                out_c.append(c[keep])
                out_h.append(h[keep])
                out_closed.append(cl and bool(np.all(keep)))
    if not out_c:
        return _none(model, s0, f"no point with S = s0 = {s0:.6g} was found"
                     + (" (two-sensor: no chord of length delta with both ends on it)"
                        if curves and model == "two-sensor" else ""), src)
    pts, hd = np.vstack(out_c), np.concatenate(out_h)
    if model == "continuous":
        reason = (f"F crosses zero at s0 = {s0:.6g}; the level set S = s0 has {len(out_c)} component(s); the "
                  "vehicle stops there facing the source side (facing away is also a rest pose)")
    else:
        reason = (f"F crosses zero at s0 = {s0:.6g}; the rest poses (both sensors on S = s0: chords of length "
                  f"delta = {delta:g} of the level set, traced by continuation) form {len(out_c)} curve(s) of "
                  "midpoints; the vehicle stops there facing the source side (facing away is also a rest pose)")
        bad = [e for e in ends if e not in ("closed", "box")]
        if bad:
            reason += f"; {len(bad)} trace(s) ended early ({', '.join(bad)}) and are reported not closed"
    if clipped:
        reason += "; the level set reaches beyond the tracing box and is clipped"
    if dropped:
        reason += f"; {dropped} sample point(s) did not converge and were dropped"
    radius = None
    return Attractor(model, s0, "curve", pts, hd, radius, tuple(out_c), "level-set", reason,
                     tuple(out_closed), tuple(out_h), src, False, _residual(S, model, pts, hd, s0, delta))


def _residual(S: Stimulus, model: str, pts: np.ndarray, hd: np.ndarray, s0: float, delta: float) -> float:
    if model == "continuous":
        return float(np.max(np.abs(S.value(pts[:, 0], pts[:, 1]) - s0)))
    ep = np.column_stack([-np.sin(hd), np.cos(hd)])
    xr, xl = pts - delta / 2 * ep, pts + delta / 2 * ep
    return float(max(np.max(np.abs(S.value(*xr.T) - s0)), np.max(np.abs(S.value(*xl.T) - s0))))


def attractor(vehicle: Vehicle, model: str = "two-sensor", *, n_points: int = 200) -> Attractor:
    """The set where vehicle 3a comes to rest: {S = s0}, s0 = :func:`zero_crossing` (F, 0, S(source)).

    Parameters
    ----------
    vehicle : Vehicle
    model : {"two-sensor", "continuous"}
        Eqs. 2-3 (both sensors read s0) or eq. 1 (the midpoint reads s0).
    n_points : int
        Points sampled on the rest set (per circle for radial stimuli, in total otherwise).

    Returns
    -------
    Attractor
        ``points`` (k, 2), ``headings`` (k,), ``radius`` for radial stimuli.

    Examples
    --------
    >>> import bvtheory as bv
    >>> veh = bv.Vehicle(bv.inverse_square(g0=4.0, eta=0.25), bv.linear(s0=2.0))
    >>> att = attractor(veh, "continuous")
    >>> att.kind, round(att.radius, 12)     # r0^2 = (g0/s0 - 1)/eta = 4
    ('curve', 2.0)
    >>> round(attractor(veh, "two-sensor").radius, 12) == round((4 - 0.2**2 / 4) ** 0.5, 12)
    True
    """
    _check_vehicle_model(vehicle, model)
    if not vehicle.has_connection:     # a policy of both readings: rest poses and circles
        return policy_attractor(vehicle, model, n_points=n_points)
    S = vehicle.stimulus
    s0 = zero_crossing(vehicle.F, 0.0, S.peak)
    if s0 is None:
        cr = zero_crossings(vehicle.F, 0.0, S.peak)
        if not cr:
            what, more = sign_on(vehicle.F, 0.0, S.peak)
            reason = f"F never changes sign on [0, S(source)] = [0, {S.peak:.6g}] ({what} there): {more}"
        else:
            reason = (f"F changes sign only from - to + on [0, S(source)] (at s = "
                      f"{', '.join(f'{c.s:.6g}' for c in cr)}): an increasing connection (vehicle 3b, "
                      "negative taxis) has no attracting rest set in front of the source")
        return _none(model, None, reason, tuple(S.source))
    return rest_set(vehicle, model, s0, n_points=n_points)


# ------------------------------------------------------------------------ a policy of both readings


@dataclass(frozen=True, eq=False)
class PolicyAttractor(Attractor):
    """:class:`bvtheory.Attractor` of a policy: the attracting rest poses as the rest set
    (``points``, ``headings``, ``radii``; what :func:`bvtheory.basins` calls "attractor"), and
    every fixed point of the reduced dynamics (:attr:`fixed_points`, both forms)."""

    fixed_points: tuple = field(default=())
    dt: float | None = None
    searched: tuple = field(default=())

    def rest_poses(self, form: str = "euler") -> list[Any]:
        """The rest poses (:class:`bvtheory._policy_attractor.FixedPoint`) of ``form`` ("euler" or "ode")."""
        return [f for f in self.fixed_points if f.rest and f.form == form]

    def circles(self, form: str = "euler") -> list[Any]:
        """The circles about the source (relative equilibria) of ``form`` ("euler" or "ode")."""
        return [f for f in self.fixed_points if not f.rest and f.form == form]

    def to_dict(self) -> dict:
        """:meth:`Attractor.to_dict` and the fixed points."""
        d = super().to_dict()
        d.update({"controller": "policy", "dt": self.dt, "fixed_points": [f.to_dict() for f in self.fixed_points],
                  "searched": {"r": list(self.searched[:2]), "alpha": [-math.pi, math.pi]} if self.searched else None})
        return d


def policy_attractor(vehicle: Vehicle, model: str = "two-sensor", *, dt: float | None = None,
                     n_points: int = 200) -> PolicyAttractor:
    """Rest poses and circles of a vehicle driven by a :class:`~bvtheory.Policy`
    (:mod:`bvtheory._policy_attractor` finds them); :func:`attractor` calls it for a policy.

    Parameters
    ----------
    vehicle : Vehicle
        Its controller a Policy.
    model : {"two-sensor"}
        The continuous model (eq. 1) is derived for vehicle 3a's F; a policy is analysed on the
        two-sensor model.
    dt : float, optional
        The Euler step of the reduced map; default the paper's 0.05.
    n_points : int
        Points sampled on each circle of attracting rest poses.
    """
    from ._policy_attractor import describe, fixed_points
    from ._validate import check_positive
    from .steps import PAPER_DT

    if model != "two-sensor":
        raise ValueError(f"`model` must be 'two-sensor' for a policy (eq. 1, the continuous model, is derived for a "
                         f"connection F(s)), got {model!r}")
    dt = PAPER_DT if dt is None else check_positive("dt", dt)
    S = vehicle.stimulus
    src = tuple(float(c) for c in S.source)
    if not S.is_radial:
        return _non_radial(vehicle, src, float(dt), n_points)
    fps, searched = fixed_points(vehicle, float(dt))
    stable = [f for f in fps if f.form == "euler" and f.rest and f.kind == "attracting"]
    phi = np.linspace(0.0, 2 * np.pi, n_points, endpoint=False)
    curves = [np.column_stack([src[0] + f.r * np.cos(phi), src[1] + f.r * np.sin(phi)]) for f in stable]
    heads = [np.mod(phi + f.alpha, 2 * np.pi) - np.pi for f in stable]     # theta = phi + pi + alpha, wrapped
    reason = describe(fps, searched[1])
    if not stable:
        return PolicyAttractor("two-sensor", None, "none", np.empty((0, 2)), np.empty(0), None, (), "reduced-map",
                               reason, source=src, fixed_points=tuple(fps), dt=float(dt), searched=searched)
    return PolicyAttractor("two-sensor", None, "curve", np.vstack(curves), np.concatenate(heads), stable[0].r,
                           tuple(curves), "reduced-map", reason, tuple(True for _ in stable), tuple(heads), src,
                           False, 0.0, tuple(f.r for f in stable), fixed_points=tuple(fps), dt=float(dt),
                           searched=searched)


def _non_radial(vehicle: Vehicle, src: tuple, dt: float, n_points: int) -> PolicyAttractor:
    """Rest poses by the chord method where both readings are equal at a zero of the policy."""
    from scipy.optimize import brentq

    from .connection import Linear

    P = vehicle.policy
    peak = vehicle.stimulus.peak
    s = np.linspace(0.0, peak, 4001)
    diag = P(np.column_stack([s, s]))
    both = np.flatnonzero((np.sign(diag[:-1, 0]) * np.sign(diag[1:, 0]) <= 0)
                          & (np.sign(diag[:-1, 1]) * np.sign(diag[1:, 1]) <= 0))
    zeros: list[float] = []
    for i in both:
        try:
            s0 = brentq(lambda t: float(P([t, t])[0]), s[i], s[i + 1], xtol=1e-14)
        except ValueError:
            continue
        if abs(float(P([s0, s0])[1])) < 1e-9 and not any(abs(s0 - z) < 1e-9 for z in zeros):
            zeros.append(s0)
    if not zeros:
        return PolicyAttractor("two-sensor", None, "none", np.empty((0, 2)), np.empty(0), None, (), "none",
                               "non-radial stimulus: no reading s with P(s, s) = (0, 0) on [0, S(source)]; rest poses "
                               "with unequal readings are not computed for a non-radial stimulus", source=src, dt=dt)
    att = rest_set(vehicle.with_connection(Linear(zeros[0])), "two-sensor", zeros[0], n_points=n_points)
    reason = (f"non-radial stimulus: P(s0, s0) = (0, 0) at s0 = {zeros[0]:.6g}; rest poses where both sensors read "
              f"s0 (chord method); their stability and any circles are not computed for a non-radial stimulus")
    return PolicyAttractor("two-sensor", zeros[0], att.kind, att.points, att.headings, att.radius, att.curves,
                           att.method, reason, att.closed, att.curve_headings, src, False, att.level_residual,
                           att.radii, dt=dt)
