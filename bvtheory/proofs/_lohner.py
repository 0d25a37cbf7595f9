r"""The k-step enclosures of cells (Lohner's method), the engine contract, and the NumPy engine.

One *push* takes cells X (boxes, shape (n, dim)) and encloses their orbits step by step,
j = 1, ..., k, by

* the plain interval image F(E_{j-1}) of the previous enclosure, intersected with
* the mean-value form carried in a moving frame (Lohner's parallelepiped method): f^j(X) lies in
  P_j = {c_j + A_j u : u in R_j}, with A_j the midpoint of the interval product
  [Df(E_{j-1})] A_{j-1}, c_j the midpoint of the enclosure [f(c_{j-1})], and

  .. math:: R_j = [A_j^{-1}]([f(c_{j-1})] - c_j) + ([A_j^{-1}] [Df(E_{j-1})] A_{j-1}) R_{j-1},

  [A_j^{-1}] an interval enclosure of the exact inverse of the float matrix A_j (cofactors over an
  interval determinant). E_0 = X, c_0 its midpoint, A_0 = I, R_0 = X - c_0. [f(c_{j-1})] is the
  image of a point: where the map holds a network's nodes, by the plain form alone
  (:meth:`bvtheory.proofs._interval_map.IntervalMap.centre_image`: at a point it has no dependency
  problem, and the second form, wide there, would cost two more network passes).

Why it is sound: for x in f^{j-1}(X) we have x in E_{j-1} and x = c_{j-1} + A_{j-1} u with u in
R_{j-1}; the segment from c_{j-1} to x lies in the box E_{j-1} **because c_{j-1} is checked to lie
in E_{j-1}** (the frame is dropped otherwise), so the mean-value theorem gives
f(x) = f(c_{j-1}) + M A_{j-1} u with every row of M in the interval Jacobian [Df(E_{j-1})], and
A_j^{-1}(f(x) - c_j) lies in the interval expression above. Where an atan2 of the map may meet its
branch cut (the vehicle may pass over the source) the map jumps by 2 pi in the angle, so the frame
is dropped from that step on ("broken"), and the plain image holds modulo 2 pi only.

**Padding (what makes each step checkable alone).** After every step the prover widens R_j
(before the box c_j + A_j R_j is formed) and E_j outwards by ``pad`` times the cell's width per
coordinate, R_j also by :data:`R_PAD_REL` of its own magnitude, and continues from the padded
sets. So the one-step claims

    f(E_{j-1} cap P_{j-1}) is inside E_j,  and (where the frame is in use) inside P_j

hold with room, and an independent, differently rounded evaluation can confirm each of them
without bisection (docs/proofs.md, "Certificate"). A larger claim is as much a proof.

**Stop rules** (per cell, after every step j): with ``finite`` (all bounds finite, lo <= hi),
``exits`` (not finite, or the enclosure may leave the region), ``grown`` (the enclosure is wider
than ``max_growth`` cell widths in some coordinate, or 2 pi wide in the angle) and ``in_target``
(proved inside the target, finite, not exiting):

* the (r, alpha) form stops at step j when in_target, or exits (finite), or j = k_max (finite);
* the pose form goes on past a possible exit (the cell cannot be reach any more; for leave every
  orbit need only be outside at the last step) and stops when in_target, or entirely outside the
  region (finite), or j = k_max (finite);
* either form stops one step earlier, keeping E_{j-1}, where step j is grown or not finite (at
  j = 1 it keeps step 1's enclosure, marked as it is).

The result per cell: ``k``, the enclosure E_k (``lo``, ``hi``), ``stays`` (no iterate 1..k may have
left the region) and ``finite``; with ``record`` every step's E_j, c_j, A_j, R_j, the frame flag
``mv`` and the cut flag ``cut``.

**The engine contract (for developers).** An engine has ``push(lo, hi, record=False,
k_exact=None) -> Pushed`` implementing exactly the rules above for a :class:`PushSettings`
(``k_exact``: push cell i exactly ``k_exact[i]`` steps, whatever the stop rules say: the recorded
re-push of a certificate), ``image``, ``image_jac``, ``centre_image`` (the push's image of the
frame's centres) and ``with_settings``; the prover uses nothing else.
:class:`NumpyEngine` (this module) is the reference; :class:`bvtheory.proofs._cengine.CEngine`
runs the same loop in generated C and must agree with it (tests compare the two on random boxes).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from . import _numpy_intervals as iv
from ._interval_map import imatmul, imatvec, inverse_enclosure

#: Default widening of every claimed enclosure (E_j and R_j) per step, in cell widths.
DEFAULT_PAD = 1e-6
#: R_j is widened by this fraction of its own magnitude too (per coordinate, on top of the pad): in
#: frame units R_j can reach hundreds of cell widths (a long thin parallelepiped, A_j close to
#: singular), where a checker in ball arithmetic (radii rounded to 30 bits) encloses the frame step
#: about 5e-8 wider relative to R_j, beyond a pad of 1e-6 cell widths. A power of two: its products
#: are exact, so both engines round the padded bounds alike.
R_PAD_REL = 2.0**-20


# ------------------------------------------------------------------------ regions


@dataclass(frozen=True)
class Disc:
    """The (r, alpha) domain D = [0, r_max] x [-pi, pi): r >= 0 holds for every true iterate (r is a
    distance), so enclosures are clamped there; "outside" is r > r_max."""

    r_max: float

    kind = 0

    def meets_outside(self, lo: np.ndarray, hi: np.ndarray) -> np.ndarray:
        with np.errstate(invalid="ignore"):
            return ~(hi[:, 0] <= self.r_max)

    def all_outside(self, lo: np.ndarray, hi: np.ndarray) -> np.ndarray:
        with np.errstate(invalid="ignore"):
            return lo[:, 0] > self.r_max

    def c_data(self) -> list[float]:
        return [float(self.r_max)]


@dataclass(frozen=True)
class Square:
    """The pose domain: the square [lo, hi] of (x, y), theta free; "outside" is beyond the square."""

    lo: tuple[float, float]
    hi: tuple[float, float]

    kind = 1

    def meets_outside(self, lo: np.ndarray, hi: np.ndarray) -> np.ndarray:
        with np.errstate(invalid="ignore"):
            inside = ((lo[:, 0] >= self.lo[0]) & (hi[:, 0] <= self.hi[0])
                      & (lo[:, 1] >= self.lo[1]) & (hi[:, 1] <= self.hi[1]))
        return ~inside

    def all_outside(self, lo: np.ndarray, hi: np.ndarray) -> np.ndarray:
        with np.errstate(invalid="ignore"):
            return ((lo[:, 0] > self.hi[0]) | (hi[:, 0] < self.lo[0])
                    | (lo[:, 1] > self.hi[1]) | (hi[:, 1] < self.lo[1]))

    def c_data(self) -> list[float]:
        return [float(self.lo[0]), float(self.hi[0]), float(self.lo[1]), float(self.hi[1])]


@dataclass(frozen=True, eq=False)
class PushSettings:
    """What one push needs besides the map: ``k_max`` steps at most, the growth limit (cell
    widths), the per-step ``pad`` (cell widths), the region (:class:`Disc` or :class:`Square`) and
    the target (an object with ``contains(lo, hi) -> (n,) bool``, or None)."""

    k_max: int
    max_growth: float
    region: Any
    target: Any = None
    pad: float = DEFAULT_PAD
    labelled: Any = None


@dataclass(frozen=True, eq=False)
class LabelMap:
    """Where the labels are settled, on a uniform grid of D (r, alpha): ``value`` (n_r, n_alpha)
    int8, 1 where every leaf meeting the grid cell is reach (or lies in the target), 2 where every
    one is leave, 0 elsewhere. A push stops a cell at the first step whose enclosure lies in grid
    cells of one value: its successors are then settled leaves, so continuing would only cost
    steps. **A stopping rule only**: the labels still come from the successors of the final image
    (the all-successors rule), so a wrong map could cost proofs, never soundness.

    The grid cell (i, j) is [r0 + i hr, r0 + (i + 1) hr] x [a0 + j ha, a0 + (j + 1) ha]; indices
    of a box are taken with a slack of 1e-7 cells outwards, alpha modulo n_alpha cells."""

    value: np.ndarray
    r0: float
    hr: float
    a0: float
    ha: float

    #: Most grid cells one box may span before the test is skipped (it would rarely pass).
    MAX_SPAN = 64

    def lookup(self, lo: np.ndarray, hi: np.ndarray) -> np.ndarray:
        """(n,) int8: the common value of the grid cells the boxes (n, 2) meet, or 0."""
        nr, na = self.value.shape
        eps = 1e-7
        with np.errstate(invalid="ignore"):
            i0 = np.floor((lo[:, 0] - self.r0) / self.hr - eps)
            i1 = np.floor((hi[:, 0] - self.r0) / self.hr + eps)
            j0 = np.floor((lo[:, 1] - self.a0) / self.ha - eps)
            j1 = np.floor((hi[:, 1] - self.a0) / self.ha + eps)
        ok = (np.isfinite(i0) & np.isfinite(i1) & np.isfinite(j0) & np.isfinite(j1) & (i0 >= 0) & (i1 < nr)
              & ((i1 - i0 + 1) * np.minimum(j1 - j0 + 1, na) <= self.MAX_SPAN))
        out = np.zeros(lo.shape[0], np.int8)
        for c in np.flatnonzero(ok):
            jj = np.mod(np.arange(int(j0[c]), int(min(j1[c], j0[c] + na - 1)) + 1), na)
            v = self.value[int(i0[c]):int(i1[c]) + 1][:, jj]
            if v.size and np.all(v == v.flat[0]):
                out[c] = v.flat[0]
        return out

    def c_data(self) -> tuple[np.ndarray, list[float]]:
        return np.ascontiguousarray(self.value, np.uint8), [self.r0, self.hr, self.a0, self.ha]


@dataclass
class Steps:
    """Every step of every pushed cell (``record=True``): arrays (n, k_max, ...), rows past a
    cell's k unused (NaN / False)."""

    E_lo: np.ndarray
    E_hi: np.ndarray
    c: np.ndarray
    A: np.ndarray
    R_lo: np.ndarray
    R_hi: np.ndarray
    mv: np.ndarray
    cut: np.ndarray

    @classmethod
    def empty(cls, n: int, k_max: int, dim: int) -> Steps:
        nan = np.full((n, k_max, dim), np.nan)
        return cls(nan.copy(), nan.copy(), nan.copy(), np.full((n, k_max, dim, dim), np.nan), nan.copy(),
                   nan.copy(), np.zeros((n, k_max), bool), np.zeros((n, k_max), bool))


@dataclass
class Pushed:
    """Result of a push: per cell ``k`` (n,), the enclosure ``lo``, ``hi`` (n, dim) of f^k(cell)
    (padded), ``stays`` and ``finite`` (n,); ``steps`` when recorded."""

    k: np.ndarray
    lo: np.ndarray
    hi: np.ndarray
    stays: np.ndarray
    finite: np.ndarray
    steps: Steps | None = field(default=None, repr=False)

    @classmethod
    def empty(cls, n: int, dim: int) -> Pushed:
        return cls(np.ones(n, np.int32), np.full((n, dim), -np.inf), np.full((n, dim), np.inf),
                   np.zeros(n, bool), np.zeros(n, bool))

    def take(self, idx: np.ndarray) -> Pushed:
        return Pushed(self.k[idx], self.lo[idx], self.hi[idx], self.stays[idx], self.finite[idx])


# ------------------------------------------------------------------------ the NumPy engine


class NumpyEngine:
    """The reference engine: the push loop over arrays of cells in NumPy, with the interval map
    of :class:`bvtheory.proofs._interval_map.IntervalMap` (``imap``: ``image(lo, hi)``,
    ``image_jac(lo, hi)`` and, for the frame's centres, ``centre_image(lo, hi)``)."""

    name = "numpy"
    compiled = False

    def __init__(self, imap: Any, settings: PushSettings):
        self.imap = imap
        self.settings = settings
        self.dim = imap.dim

    def push(self, lo: np.ndarray, hi: np.ndarray, record: bool = False, k_exact: np.ndarray | None = None) -> Pushed:
        with np.errstate(all="ignore"):  # inf - inf, 0 * inf: NaN bounds are read as "unknown"
            return _push_numpy(self.imap, np.asarray(lo, float), np.asarray(hi, float), self.settings, record,
                               None if k_exact is None else np.asarray(k_exact, np.int64))

    def image(self, lo: np.ndarray, hi: np.ndarray) -> tuple[np.ndarray, ...]:
        with np.errstate(all="ignore"):
            return self.imap.image(np.asarray(lo, float), np.asarray(hi, float))  # type: ignore[no-any-return]

    def centre_image(self, lo: np.ndarray, hi: np.ndarray) -> tuple[np.ndarray, ...]:
        with np.errstate(all="ignore"):
            return self.imap.centre_image(np.asarray(lo, float), np.asarray(hi, float))  # type: ignore[no-any-return]

    def image_jac(self, lo: np.ndarray, hi: np.ndarray) -> tuple[np.ndarray, ...]:
        with np.errstate(all="ignore"):
            return self.imap.image_jac(np.asarray(lo, float), np.asarray(hi, float))  # type: ignore[no-any-return]

    def with_settings(self, settings: PushSettings) -> NumpyEngine:
        """The same engine with other settings (a target found with this engine, say)."""
        return NumpyEngine(self.imap, settings)


class EngineMap:
    """An engine seen as an interval map (``fmap``, ``params``, ``dim``, ``image``, ``image_jac``),
    for the target's proof: the target is proved with the same compiled evaluator."""

    def __init__(self, engine: Any):
        self.fmap = engine.imap.fmap
        self.params = engine.imap.params
        self.dim = engine.dim
        self.image = engine.image
        self.image_jac = engine.image_jac


def _push_numpy(imap: Any, lo: np.ndarray, hi: np.ndarray, st: PushSettings, record: bool,  # noqa: C901
                k_exact: np.ndarray | None = None) -> Pushed:
    n, dim = lo.shape
    k_max, region, target = st.k_max, st.region, st.target
    disc = region.kind == 0
    width = hi - lo
    padw = st.pad * width
    res = Pushed.empty(n, dim)
    steps = Steps.empty(n, k_max, dim) if record else None
    act = np.arange(n)
    Elo, Ehi = lo.copy(), hi.copy()
    c = 0.5 * (lo + hi)
    A = np.broadcast_to(np.eye(dim), (n, dim, dim)).copy()
    Rlo, Rhi = iv.down(lo - c), iv.up(hi - c)
    broken = np.zeros(n, bool)
    left = np.zeros(n, bool)  # some earlier iterate may have left the region (pose form only)
    eye = np.eye(dim)
    for j in range(1, k_max + 1):
        pw = padw[act]
        # the frame needs the segment from c to every point of E inside E: c in E
        broken = broken | ~np.all((Elo <= c) & (c <= Ehi), axis=1)
        Plo, Phi, jlo, jhi, cut1 = imap.image_jac(Elo, Ehi)
        Fclo, Fchi, cut2 = imap.centre_image(c, c)   # (a point: the plain form alone, where that is less work)
        broken = broken | cut1 | cut2
        Blo, Bhi = imatmul(jlo, jhi, A, A)
        An = 0.5 * (Blo + Bhi)
        An = np.where(np.isfinite(An), An, eye)
        Ailo, Aihi, ok = inverse_enclosure(An)
        cn = 0.5 * (Fclo + Fchi)
        cn = np.where(np.isfinite(cn), cn, 0.0)
        broken = broken | ~ok
        u1 = imatvec(Ailo, Aihi, iv.down(Fclo - cn), iv.up(Fchi - cn))
        G = imatmul(Ailo, Aihi, Blo, Bhi)
        u2 = imatvec(*G, Rlo, Rhi)
        Rlo, Rhi = iv.add(u1, u2)
        pr = pw + R_PAD_REL * np.maximum(np.abs(Rlo), np.abs(Rhi))
        Rlo, Rhi = iv.down(Rlo - pr), iv.up(Rhi + pr)
        Llo, Lhi = imatvec(An, An, Rlo, Rhi)
        Llo, Lhi = iv.down(Llo + cn), iv.up(Lhi + cn)
        mv = ~broken & np.all(np.isfinite(Llo) & np.isfinite(Lhi) & np.isfinite(Rlo) & np.isfinite(Rhi), axis=1)
        broken = ~mv
        nlo = np.where(mv[:, None], np.maximum(Plo, Llo), Plo)
        nhi = np.where(mv[:, None], np.minimum(Phi, Lhi), Phi)
        nlo, nhi = iv.down(nlo - pw), iv.up(nhi + pw)
        if disc:
            nlo[:, 0] = np.maximum(nlo[:, 0], 0.0)  # r >= 0 for every true iterate
        if steps is not None:
            steps.E_lo[act, j - 1], steps.E_hi[act, j - 1] = nlo, nhi
            steps.c[act, j - 1], steps.A[act, j - 1] = cn, An
            steps.R_lo[act, j - 1], steps.R_hi[act, j - 1] = Rlo, Rhi
            steps.mv[act, j - 1], steps.cut[act, j - 1] = mv, cut1
        finite = np.all(np.isfinite(nlo) & np.isfinite(nhi) & (nlo <= nhi), axis=1)
        exits = ~finite | region.meets_outside(nlo, nhi)
        w = (nhi - nlo) / width[act]
        grown = ~(np.max(w, axis=1) <= st.max_growth) | ((nhi[:, -1] - nlo[:, -1]) >= 2 * math.pi)
        if target is not None:
            inN = target.contains(nlo, nhi) & finite & ~exits
        else:
            inN = np.zeros(len(act), bool)
        if st.labelled is not None:
            inN |= (st.labelled.lookup(nlo, nhi) > 0) & finite & ~exits
        if disc:
            stop_here = inN | (exits & finite) | ((j == k_max) & finite)
        else:
            stop_here = inN | (region.all_outside(nlo, nhi) & finite) | ((j == k_max) & finite)
        stop_prev = (grown | ~finite) & ~stop_here & (j > 1)
        stop_here |= (grown | ~finite) & (j == 1)
        if k_exact is not None:  # a recorded re-push: exactly the given steps
            stop_here = j >= k_exact[act]
            stop_prev = np.zeros_like(stop_here)
        idx = act[stop_here]
        res.k[idx] = j
        res.lo[idx], res.hi[idx] = nlo[stop_here], nhi[stop_here]
        res.stays[idx] = ~(exits | left)[stop_here]
        res.finite[idx] = finite[stop_here]
        idx = act[stop_prev]  # these stop with the previous step's enclosure
        res.k[idx] = j - 1
        res.lo[idx], res.hi[idx] = Elo[stop_prev], Ehi[stop_prev]
        res.stays[idx] = ~left[stop_prev]
        res.finite[idx] = True
        keep = ~(stop_here | stop_prev)
        if not np.any(keep):
            break
        act = act[keep]
        Elo, Ehi = nlo[keep], nhi[keep]
        c, A = cn[keep], An[keep]
        Rlo, Rhi = Rlo[keep], Rhi[keep]
        broken = broken[keep]
        left = (left | exits)[keep]
    if steps is not None:  # rows past a cell's k are not part of its claim
        beyond = np.arange(k_max)[None, :] >= res.k[:, None]
        for a in (steps.E_lo, steps.E_hi, steps.c, steps.R_lo, steps.R_hi):
            a[beyond] = np.nan
        steps.A[beyond] = np.nan
        nomv = ~steps.mv | beyond  # no frame claim at these steps
        for a in (steps.c, steps.R_lo, steps.R_hi):
            a[nomv] = np.nan
        steps.A[nomv] = np.nan
        steps.mv[beyond] = False
        steps.cut[beyond] = False
        res.steps = steps
    return res
