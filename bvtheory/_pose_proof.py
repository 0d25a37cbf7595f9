r"""Proved basins on the full pose (x, y, theta): the 3-D form of :func:`bvtheory.prove_basin`.

For a non-radial stimulus (several sources, elliptic level sets) the Euler step does not reduce
to (r, alpha); :func:`prove_pose_basin` runs the argument of :mod:`bvtheory._basin_proof` on the
pose map (:func:`bvtheory._reduced.pose_map`, derived from the model) with 3-D cells:

* **Domain** X = [x_s - R, x_s + R] x [y_s - R, y_s + R] x [-pi, pi) (theta periodic), R = r_max
  (default ``LEFT_FACTOR * half_width``, as in the 2-D form). Leaving the square implies
  r > R, the 2-D "leave"; an explicit outside node stands for everything beyond it (never clipped).
* **Cells**: a uniform base grid (``resolution``, default :data:`DEFAULT_POSE_RESOLUTION`), the
  unresolved base cells in the start set refined 2 x 2 x 2, then only the frontier (cells whose
  image meets a reach or leave cell, the target or the outside, or near the target) 4 x 4 x 4 and
  8 x 8 x 8 (``refine``, default :data:`DEFAULT_POSE_REFINE`; at most :data:`MAX_POSE_CELLS` cells).
* **Images**: k Euler steps per edge, Lohner's moving-frame mean-value enclosure intersected with
  the plain interval image, the exit from the square checked at every inner step (the 2-D code's
  :func:`bvtheory._basin_proof._push_batch`, with the square as its region).
* **Target**: the proved rest-curve target of :mod:`bvtheory._pose_target` (a union of pieces
  around the stable rest curve; see there), or, for a radial stimulus, the 2-D proof's trapping box
  read in pose coordinates (:class:`ReducedTarget`: {z : (r, alpha)(z) in N}; f(N) in N holds on
  the pose because the pose map reduces exactly to the (r, alpha) map). No target: only "leave".
* **Labels**: the all-successors rule with ranks (:func:`bvtheory._basin_proof._propagate`):

  - reach: every orbit from the cell enters the target without ever leaving the square; in the
    target it stays and converges to a rest pose;
  - leave: every orbit from the cell leaves the square (so r > r_max) within finitely many steps;
  - unresolved: neither proved.

**Start-set measure.** Positions uniform in the square of half-width ``half_width`` about the
source, headings uniform within ``heading_spread`` of the direction to the source (the density
:func:`bvtheory.basins` samples). A 3-D cell's measure has no closed form: :func:`pose_measure`
gives a LOWER and an UPPER bound by subdividing the cell's (x, y) face into
:data:`MEASURE_SPLIT`^2 rectangles and enclosing the source direction phi = atan2(y_s - y, x_s - x)
on each (interval atan2): the heading window [phi - spread, phi + spread] contains the
intersection of the windows over the rectangle and is contained in their union. ``reach`` and
``leave`` are the sums of the LOWER bounds over the reach and leave cells, ``unresolved`` is
1 - reach - leave: reach and leave are proved lower bounds of the start-set fractions, and the
true fraction that comes to rest lies in [reach, 1 - leave].
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass
from typing import Any

import numpy as np

from . import _ivnp as iv
from ._basin_proof import (
    DEFAULT_MAX_GROWTH,
    DEFAULT_T_MAX,
    LEAVE,
    MAX_POSE_CELLS,
    REACH,
    UNRESOLVED,
    BasinProof,
    Target,
    _Images,
    _IntervalMap,
    _merge,
    _propagate,
    _push,
    prove_target,
)
from ._reduced import map_params, pose_map, reduced_map
from .integrate import PAPER_DT
from .sampling import DEFAULT_HALF_WIDTH, HEADING_SPREAD
from .vehicle import Vehicle

#: Default base grid (x cells, y cells, theta cells) of the pose form: 16^3 = 4096 cells, refined.
DEFAULT_POSE_RESOLUTION = (16, 16, 16)
#: Default refinement of unresolved base cells (2 = 2 x 2 x 2 leaves): the first level refines every
#: unresolved base cell in the start set, the later ones only the frontier (unresolved cells whose
#: image meets a reach or leave cell, the target or the outside, or which meet the target's region),
#: as long as the cells stay within MAX_POSE_CELLS.
DEFAULT_POSE_REFINE = (2, 4, 8)
#: Slack of the pose grid's cell lookup, in base-cell widths (more successors: conservative).
POSE_LOOKUP_EPS = 1e-5
#: Sub-rectangles per side of a cell's (x, y) face over which the start-set measure is bounded.
MEASURE_SPLIT = 8
#: Most cells a proof may have (a base grid above it is refused, a refinement level that would
#: exceed it is not done): :data:`bvtheory._basin_proof.MAX_POSE_CELLS`.


# ------------------------------------------------------------------------ region, grid, target


@dataclass(frozen=True)
class PoseRegion:
    """The square [lo, hi] of (x, y) (theta free): the proof's domain and its "outside"."""

    lo: tuple[float, float]
    hi: tuple[float, float]

    def meets_outside(self, lo: np.ndarray, hi: np.ndarray) -> np.ndarray:
        """Boxes (n, 3) that may reach outside the square (NaN bounds: True)."""
        with np.errstate(invalid="ignore"):
            inside = ((lo[:, 0] >= self.lo[0]) & (hi[:, 0] <= self.hi[0])
                      & (lo[:, 1] >= self.lo[1]) & (hi[:, 1] <= self.hi[1]))
        return ~inside

    def all_outside(self, lo: np.ndarray, hi: np.ndarray) -> np.ndarray:
        """Boxes (n, 3) entirely outside the closed square (NaN bounds: False)."""
        with np.errstate(invalid="ignore"):
            return ((lo[:, 0] > self.hi[0]) | (hi[:, 0] < self.lo[0])
                    | (lo[:, 1] > self.hi[1]) | (hi[:, 1] < self.lo[1]))


@dataclass
class PoseGrid:
    """Uniform base grid (nx x ny x nt) over the square x [-pi, pi); base cell b may be split into
    s_b^3 leaves (leaf order: base cell, then x, y, theta sub-index)."""

    shape: tuple[int, int, int]
    lo0: tuple[float, float]
    hi0: tuple[float, float]
    split: np.ndarray  # (nx * ny * nt,) int

    def __post_init__(self) -> None:
        nx, ny, nt = self.shape
        self.edges = [np.linspace(self.lo0[0], self.hi0[0], nx + 1), np.linspace(self.lo0[1], self.hi0[1], ny + 1),
                      np.linspace(-math.pi, math.pi, nt + 1)]
        for a, (lo, hi) in enumerate(((self.lo0[0], self.hi0[0]), (self.lo0[1], self.hi0[1]))):
            self.edges[a][0], self.edges[a][-1] = lo, hi
        # the last theta edge a hair above pi, so that the closed cells cover the whole circle
        self.edges[2][0], self.edges[2][-1] = -math.pi, math.nextafter(math.pi, math.inf)
        self.h = np.array([(self.hi0[0] - self.lo0[0]) / nx, (self.hi0[1] - self.lo0[1]) / ny, 2 * math.pi / nt])
        self.origin = np.array([self.lo0[0], self.lo0[1], -math.pi])
        self.start = np.concatenate([[0], np.cumsum(self.split**3)])

    @property
    def n_base(self) -> int:
        return int(np.prod(self.shape))

    @property
    def n_leaves(self) -> int:
        return int(self.start[-1])

    def _base_index(self, b: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        _, ny, nt = self.shape
        return b // (ny * nt), (b // nt) % ny, b % nt

    def leaves(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(lo (n, 3), hi (n, 3), base (n,)) of every leaf cell, in leaf order."""
        base = np.repeat(np.arange(self.n_base), self.split**3)
        s = self.split[base]
        local = np.arange(self.n_leaves) - self.start[base]
        q = (local // (s * s), (local // s) % s, local % s)
        bidx = self._base_index(base)
        lo = np.empty((base.size, 3))
        hi = np.empty((base.size, 3))
        for a in range(3):
            e0, e1 = self.edges[a][bidx[a]], self.edges[a][bidx[a] + 1]
            lo[:, a] = np.where(q[a] == 0, e0, e0 + (e1 - e0) * q[a] / s)
            hi[:, a] = np.where(q[a] == s - 1, e1, e0 + (e1 - e0) * (q[a] + 1) / s)
        return lo, hi, base

    def locate(self, poses: np.ndarray) -> np.ndarray:
        """Leaf index of each pose (m, 3) (theta wrapped into [-pi, pi)); -1 outside the square."""
        p = np.array(poses, float, ndmin=2)
        p[:, 2] = np.mod(p[:, 2] + math.pi, 2 * math.pi) - math.pi
        ok = np.all(np.isfinite(p), axis=1)
        for a in range(2):
            ok &= (p[:, a] >= self.lo0[a]) & (p[:, a] <= self.hi0[a])
        pz = np.where(ok[:, None], p, self.origin)
        idx = []
        for a in range(3):
            n = self.shape[a]
            e = self.edges[a]
            i = np.clip(np.floor((pz[:, a] - self.origin[a]) / self.h[a]).astype(np.int64), 0, n - 1)
            # floating-point guard: move to the neighbouring base cell if the point is outside
            i = np.where(pz[:, a] < e[i], i - 1, np.where(pz[:, a] > e[i + 1], i + 1, i))
            idx.append(np.clip(i, 0, n - 1))
        _, ny, nt = self.shape
        b = (idx[0] * ny + idx[1]) * nt + idx[2]
        s = self.split[b]
        loc = np.zeros(b.size, np.int64)
        for a in range(3):
            e0 = self.edges[a][idx[a]]
            qa = np.clip(np.floor((pz[:, a] - e0) / (self.h[a] / s)).astype(np.int64), 0, s - 1)
            loc = loc * s + qa
        return np.where(ok, self.start[b] + loc, -1)

    def successors(self, ilo: np.ndarray, ihi: np.ndarray, valid: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Edges (src, dst) from every leaf whose image (n, 3) is ``valid`` to every leaf meeting
        the image (theta modulo 2 pi; x, y clipped to the square for the lookup only: the outside
        part is the caller's outside node). Index arithmetic with a slack of POSE_LOOKUP_EPS cells."""
        src0 = np.flatnonzero(valid)
        nx, ny, nt = self.shape
        lu, hu, i0, i1 = [], [], [], []
        for a, n in ((0, nx), (1, ny)):
            lo_a = (np.maximum(ilo[src0, a], self.lo0[a]) - self.lo0[a]) / self.h[a]
            hi_a = (np.minimum(ihi[src0, a], self.hi0[a]) - self.lo0[a]) / self.h[a]
            lu.append(lo_a)
            hu.append(hi_a)
            i0.append(np.clip(np.floor(lo_a - POSE_LOOKUP_EPS).astype(np.int64), 0, n - 1))
            i1.append(np.clip(np.floor(hi_a + POSE_LOOKUP_EPS).astype(np.int64), 0, n - 1))
        tl = (ilo[src0, 2] + math.pi) / self.h[2]
        th = (ihi[src0, 2] + math.pi) / self.h[2]
        full = (th - tl) >= nt - 2 * POSE_LOOKUP_EPS - 1e-9
        l0 = np.floor(tl - POSE_LOOKUP_EPS).astype(np.int64)
        l1 = np.floor(th + POSE_LOOKUP_EPS).astype(np.int64)
        l0 = np.where(full, 0, l0)
        l1 = np.where(full, nt - 1, np.minimum(l1, l0 + nt - 1))
        lu.append(tl)
        hu.append(th)
        i0.append(l0)
        i1.append(l1)
        nn = [i1[a] - i0[a] + 1 for a in range(3)]
        cnt = nn[0] * nn[1] * nn[2]
        tot = int(cnt.sum())
        ps = np.repeat(np.arange(len(src0)), cnt)
        off = np.arange(tot) - np.repeat(np.cumsum(cnt) - cnt, cnt)
        I = i0[0][ps] + off // (nn[1][ps] * nn[2][ps])
        J = i0[1][ps] + (off // nn[2][ps]) % nn[1][ps]
        Lu = i0[2][ps] + off % nn[2][ps]  # unrolled theta index
        b = (I * ny + J) * nt + np.mod(Lu, nt)
        s = self.split[b]
        single = s == 1
        e_src = [src0[ps[single]]]
        e_dst = [self.start[b[single]]]
        units = (I, J, Lu)
        for sv in np.unique(s[~single]):
            sel = np.flatnonzero(s == sv)
            pp = ps[sel]
            meets = []
            for a in range(3):
                u0 = units[a][sel]
                m_a = []
                for qa in range(sv):
                    m = ((u0 + qa / sv <= hu[a][pp] + POSE_LOOKUP_EPS)
                         & (u0 + (qa + 1) / sv >= lu[a][pp] - POSE_LOOKUP_EPS))
                    if a == 2:
                        m |= full[pp]
                    m_a.append(m)
                meets.append(m_a)
            for qi in range(sv):
                for qj in range(sv):
                    mij = meets[0][qi] & meets[1][qj]
                    for ql in range(sv):
                        m = mij & meets[2][ql]
                        e_src.append(src0[pp[m]])
                        e_dst.append(self.start[b[sel[m]]] + (qi * sv + qj) * sv + ql)
        src = np.concatenate(e_src)
        dst = np.concatenate(e_dst)
        key = np.unique(src.astype(np.int64) * self.n_leaves + dst)
        return key // self.n_leaves, key % self.n_leaves


def _pose_to_reduced_boxes(lo: np.ndarray, hi: np.ndarray,
                           source: tuple[float, float]) -> tuple[np.ndarray, np.ndarray]:
    """Interval enclosures (n, 2) of (r, alpha) over pose boxes (n, 3); alpha = theta - atan2(-dy, -dx)
    holds modulo 2 pi (atan2 across its cut is taken on (0, 2 pi); a box holding the source gets
    the whole circle)."""
    xs, ys = source
    dx = (iv.down(lo[:, 0] - xs), iv.up(hi[:, 0] - xs))
    dy = (iv.down(lo[:, 1] - ys), iv.up(hi[:, 1] - ys))
    r = iv.sqrt(iv.add(iv.sqr(dx), iv.sqr(dy)))
    plo, phi, _ = iv.atan2(iv.neg(dy), iv.neg(dx))
    a = iv.sub((lo[:, 2], hi[:, 2]), (plo, phi))
    return np.column_stack([r[0], a[0]]), np.column_stack([r[1], a[1]])


@dataclass(frozen=True, eq=False)
class ReducedTarget:
    """For a radial stimulus: N_pose = {z : (r, alpha)(z) in N}, N the 2-D proof's trapping box.

    The pose map reduces exactly to the (r, alpha) map f_r (pi o f = f_r o pi), so f(N_pose) is
    inside N_pose and every orbit in it converges to the rest circle, because f_r does that on N."""

    target: Target
    source: tuple[float, float]

    @property
    def rho(self) -> float:
        return self.target.rho

    @property
    def q(self) -> float:
        return self.target.q

    def contains(self, lo: np.ndarray, hi: np.ndarray) -> np.ndarray:
        """Boxes (n, 3) whose (r, alpha) enclosure lies in N."""
        with np.errstate(all="ignore"):
            zlo, zhi = _pose_to_reduced_boxes(lo, hi, self.source)
            ok = np.all(np.isfinite(zlo) & np.isfinite(zhi), axis=1)
            return self.target.contains(zlo, zhi) & ok

    def to_dict(self) -> dict:
        from ._basin_proof import _certified_target

        return {"kind": "reduced-trapping-norm-box", "source": [float(v) for v in self.source],
                "reduced": _certified_target(self.target)}


# ------------------------------------------------------------------------ start-set measure


def _overlap_mod(tlo: np.ndarray, thi: np.ndarray, a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Length of [tlo, thi] (within [-pi, pi + ulp]) intersected with the union of the windows
    [a + 2 pi k, b + 2 pi k] (b - a < 2 pi: disjoint; b - a >= 2 pi: all of [tlo, thi]; b < a: 0)."""
    total = np.zeros(np.broadcast(tlo, a).shape)
    for k in range(-2, 3):
        s = 2 * math.pi * k
        total += np.clip(np.minimum(thi, b + s) - np.maximum(tlo, a + s), 0.0, None)
    full = (b - a) >= 2 * math.pi
    return np.where(b < a, 0.0, np.where(full, thi - tlo, np.minimum(total, thi - tlo)))


def pose_measure(lo: np.ndarray, hi: np.ndarray, half_width: float, spread: float, source: tuple[float, float],
                 split: int = MEASURE_SPLIT) -> tuple[np.ndarray, np.ndarray]:
    """Lower and upper bounds (n,) of the start-set probability of pose cells (n, 3).

    The start set: (x, y) uniform in the square of half-width ``half_width`` about ``source``,
    theta uniform in [phi - spread, phi + spread], phi = atan2(y_s - y, x_s - x). Each cell's (x, y)
    face (clipped to the square) is split into ``split`` x ``split`` rectangles; on each, phi is
    enclosed in [phi_lo, phi_hi] (interval atan2, modulo 2 pi), and the heading probability lies
    between the overlap of [theta_lo, theta_hi] with [phi_hi - spread, phi_lo + spread] (inside every
    window) and with [phi_lo - spread, phi_hi + spread] (holding every window), over 2 spread.
    ``spread`` = 0 (the heading is phi): the rectangle's area counts fully in the lower bound if
    [phi_lo, phi_hi] lies in the theta interval, in the upper bound if it meets it."""
    h = float(half_width)
    xs, ys = source
    n = lo.shape[0]
    xl, xh = np.maximum(lo[:, 0], xs - h), np.minimum(hi[:, 0], xs + h)
    yl, yh = np.maximum(lo[:, 1], ys - h), np.minimum(hi[:, 1], ys + h)
    empty = (xl >= xh) | (yl >= yh)
    xh, yh = np.where(empty, xl, xh), np.where(empty, yl, yh)
    t = np.arange(split + 1) / split
    ex = xl[:, None] + (xh - xl)[:, None] * t  # (n, m + 1)
    ey = yl[:, None] + (yh - yl)[:, None] * t
    ex[:, -1], ey[:, -1] = xh, yh
    area = (np.diff(ex, axis=1)[:, :, None] * np.diff(ey, axis=1)[:, None, :]).reshape(n, -1)
    x0 = np.repeat(ex[:, :-1], split, axis=1)
    x1 = np.repeat(ex[:, 1:], split, axis=1)
    y0 = np.tile(ey[:, :-1], (1, split))
    y1 = np.tile(ey[:, 1:], (1, split))
    with np.errstate(all="ignore"):
        plo, phi, _ = iv.atan2((iv.down(ys - y1), iv.up(ys - y0)), (iv.down(xs - x1), iv.up(xs - x0)))
    tlo, thi = lo[:, 2:3], hi[:, 2:3]
    if spread > 0:
        low = _overlap_mod(tlo, thi, phi - spread, plo + spread) / (2 * spread)
        upp = _overlap_mod(tlo, thi, plo - spread, phi + spread) / (2 * spread)
    else:
        inside = np.zeros(plo.shape, bool)
        meets = np.zeros(plo.shape, bool)
        for k in range(-1, 2):
            s = 2 * math.pi * k
            inside |= (plo + s >= tlo) & (phi + s <= thi)
            meets |= (plo + s <= thi) & (phi + s >= tlo)
        low, upp = inside.astype(float), meets.astype(float)
    norm = 4 * h * h
    lower = np.where(empty, 0.0, np.sum(area * np.clip(low, 0, 1), axis=1) / norm)
    upper = np.where(empty, 0.0, np.sum(area * np.clip(upp, 0, 1), axis=1) / norm)
    return lower, upper


# ------------------------------------------------------------------------ the prover


def _find_pose_target(vehicle: Vehicle, imap: _IntervalMap, dt: float, region: PoseRegion,
                      r_max: float, att: Any = None) -> tuple[Any, str]:
    """The target: for a radial stimulus the 2-D trapping box read on the pose; otherwise the
    proved rest-curve target (:func:`bvtheory._pose_target.prove_pose_target`). ``att``: the
    two-sensor rest set if the caller has it (validated as the (r, alpha) prover does)."""
    from ._basin_proof import two_sensor_attractor

    att = two_sensor_attractor(vehicle, att)
    if att.kind != "curve":
        return None, f"no rest curve to reach ({att.reason}); only 'leave' can be proved"
    if vehicle.stimulus.is_radial and att.radius is not None:
        rmap = _IntervalMap(reduced_map(vehicle), map_params(vehicle, dt))
        with np.errstate(all="ignore"):
            t2, why = prove_target(rmap, float(att.radius), r_max)
        if t2 is None:
            return None, why + "; only 'leave' can be proved"
        return ReducedTarget(t2, vehicle.stimulus.source), ""
    try:
        from ._pose_target import prove_pose_target

        lo = np.array([region.lo[0], region.lo[1], -math.pi])
        hi = np.array([region.hi[0], region.hi[1], math.pi])
        with np.errstate(all="ignore"):
            target, why = prove_pose_target(vehicle, dt, lo, hi, attractor=att)
    except (ImportError, NotImplementedError):
        return None, "the rest-curve target is not available (bvtheory._pose_target); only 'leave' can be proved"
    if target is None:
        return None, why + "; only 'leave' can be proved"
    return target, ""


def _near_target(target: Any, lo: np.ndarray, hi: np.ndarray) -> np.ndarray:
    """Boxes (n, 3) that may meet the target (a refinement heuristic, not part of the proof): the
    (r, alpha) enclosure meets N's bounding box (radial), or the box meets a piece's core (theta
    shifted by the multiple of 2 pi nearest the piece's centre)."""
    n = lo.shape[0]
    out = np.zeros(n, bool)
    with np.errstate(all="ignore"):
        if isinstance(target, ReducedTarget):
            blo, bhi = target.target.bounding_box()
            zlo, zhi = _pose_to_reduced_boxes(lo, hi, target.source)
            m = np.round(0.5 * (zlo[:, 1] + zhi[:, 1]) / (2 * math.pi)) * 2 * math.pi
            out = ((zlo[:, 0] <= bhi[0]) & (zhi[:, 0] >= blo[0]) & (zlo[:, 1] - m <= bhi[1] + 1e-9)
                   & (zhi[:, 1] - m >= blo[1] - 1e-9))
        elif target is not None and hasattr(target, "pieces"):
            for p in target.pieces:
                c = 0.5 * (lo[:, 2] + hi[:, 2])
                m = np.round((c - p.centre[2]) / (2 * math.pi)) * 2 * math.pi
                out |= np.all((lo[:, :2] <= p.core_hi[:2]) & (hi[:, :2] >= p.core_lo[:2]), axis=1) \
                    & (lo[:, 2] - m <= p.core_hi[2]) & (hi[:, 2] - m >= p.core_lo[2])
    return out


def _label_pose(grid: PoseGrid, lo: np.ndarray, hi: np.ndarray, imgs: _Images, target: Any,
                region: PoseRegion) -> tuple[np.ndarray, np.ndarray, dict, np.ndarray]:
    """Reach / leave labels and ranks (the 2-D rule, with the square as D), and the frontier: the
    unresolved cells with an edge to a reach or leave cell, a cell inside the target or the outside,
    or near the target (:func:`_near_target`)."""
    n = lo.shape[0]
    ilo, ihi, stays, finite = imgs.lo, imgs.hi, imgs.stays, imgs.finite
    src, dst = grid.successors(ilo, ihi, finite)
    meets_out = ~finite | region.meets_outside(ilo, ihi)
    all_out = finite & region.all_outside(ilo, ihi)
    label = np.zeros(n, np.int8)
    rank = np.full(n, -1, np.int32)
    info: dict[str, Any] = {"edges": int(src.size)}
    if target is not None:
        with np.errstate(all="ignore"):
            in_n_img = target.contains(ilo, ihi) & finite & stays & ~meets_out
            cover = target.contains(lo, hi)
        cand = finite & stays & ~meets_out
        reach, rr = _propagate(n, src, dst, in_n_img, cand, cover & ~in_n_img)
        label[reach] = REACH
        rank[reach] = rr[reach]
        info["cells_in_target"] = int(cover.sum())
    good = (label == REACH) | (cover if target is not None else np.zeros(n, bool))
    frontier = _near_target(target, lo, hi)
    frontier[src[good[dst]]] = True
    cand = finite & ~all_out & (label == UNRESOLVED)
    leave, lr = _propagate(n, src, dst, all_out, cand, np.zeros(n, bool))
    leave &= label == UNRESOLVED
    label[leave] = LEAVE
    rank[leave] = lr[leave]
    # and the frontier of leave: unresolved cells whose image meets a leave cell or the outside
    frontier[src[(label == LEAVE)[dst]]] = True
    frontier |= meets_out
    frontier &= label == UNRESOLVED
    return label, rank, info, frontier


def _fractions_lower(lower: np.ndarray, label: np.ndarray) -> dict[str, float]:
    reach = math.fsum(lower[label == REACH])
    leave = math.fsum(lower[label == 2])
    return {"reach": reach, "leave": leave, "unresolved": 1.0 - reach - leave}


def prove_pose_basin(vehicle: Vehicle, *, half_width: float, heading_spread: float, resolution: Any, k_max: int,
                     dt: float, r_max: float, max_growth: float, refine: tuple,
                     attractor: Any = None) -> BasinProof:
    """The pose form of :func:`bvtheory.prove_basin` (arguments validated there; see the module doc)."""
    t0 = time.perf_counter()
    xs, ys = vehicle.stimulus.source
    region = PoseRegion((xs - r_max, ys - r_max), (xs + r_max, ys + r_max))
    fmap = pose_map(vehicle)
    imap = _IntervalMap(fmap, map_params(vehicle, dt))
    target, reason = _find_pose_target(vehicle, imap, dt, region, r_max, attractor)
    t_target = time.perf_counter() - t0
    res = tuple(int(v) for v in resolution)
    grid = PoseGrid(res, region.lo, region.hi, np.ones(int(np.prod(res)), np.int64))  # type: ignore[arg-type]
    lo, hi, base = grid.leaves()
    stats: dict[str, Any] = {"levels": [], "target_time": t_target, "measure_split": MEASURE_SPLIT}
    t1 = time.perf_counter()
    push = {"k_max": k_max, "r_max": r_max, "target": target, "max_growth": max_growth, "region": region}
    imgs = _push(imap, lo, hi, **push)
    levels = (1, *refine)
    source = vehicle.stimulus.source
    for level, s in enumerate(levels):
        label, rank, info, frontier = _label_pose(grid, lo, hi, imgs, target, region)
        meas_lo, meas_hi = pose_measure(lo, hi, half_width, heading_spread, source)
        fr = _fractions_lower(meas_lo, label)
        stats["levels"].append({"split": s, "cells": int(lo.shape[0]), "time": time.perf_counter() - t1,
                                "reach": fr["reach"], "leave": fr["leave"], "unresolved": fr["unresolved"],
                                "mean_k": float(imgs.k.mean()), **info})
        if level + 1 == len(levels):
            break
        bad = np.zeros(grid.n_base, bool)
        # only where the start set is; from the second refinement on only the frontier (cells whose
        # image meets a reach or leave cell, the target or the outside): refining all again costs 64x
        sel = (label == UNRESOLVED) & (meas_hi > 0) & (frontier if level >= 1 else True)
        bad[base[sel]] = True
        bad &= grid.split < levels[level + 1]
        split = grid.split.copy()
        split[bad] = levels[level + 1]
        if not bad.any() or int(np.sum(split**3)) > MAX_POSE_CELLS:
            break
        t1 = time.perf_counter()
        new = PoseGrid(res, region.lo, region.hi, split)  # type: ignore[arg-type]
        nlo, nhi, nbase = new.leaves()
        local = np.arange(nlo.shape[0]) - new.start[nbase]
        same = grid.split[nbase] == new.split[nbase]
        old = (grid.start[nbase] + local)[same]
        fresh = _push(imap, nlo[~same], nhi[~same], **push)
        imgs = _merge(imgs, old, same, fresh)
        grid, lo, hi, base = new, nlo, nhi, nbase
    stats["measure_upper"] = {"reach": math.fsum(meas_hi[label == REACH]),
                              "leave": math.fsum(meas_hi[label == 2])}
    hyps = _pose_hypotheses(vehicle, dt, region, target)
    return BasinProof(vehicle, fr["reach"], fr["leave"], fr["unresolved"], lo, hi, label, imgs.k, imgs.lo, imgs.hi,
                      imgs.stays, rank, meas_lo, target, grid, r_max, half_width, heading_spread, dt, res, k_max,
                      "two-sensor", "pose", tuple(hyps), reason, time.perf_counter() - t0, stats, meas_hi)


def _pose_hypotheses(vehicle: Vehicle, dt: float, region: PoseRegion, target: Any) -> list[str]:
    h = [f"Model: the two-sensor model (eqs. 2-3) advanced by the explicit Euler method with dt = {dt!r}, "
         "in exact real arithmetic with the float64 values of every parameter; proved for this map, not for "
         "the floating-point simulation (which rounds) nor for the continuous-time flow.",
         "Pose map: one Euler step on (x, y, theta) derived symbolically from bvtheory.model "
         "(bvtheory._reduced.pose_map); its interval form writes the turning rate with the mean of grad S "
         "along the segment between the sensors (an equal expression).",
         f"Domain X = [{region.lo[0]!r}, {region.hi[0]!r}] x [{region.lo[1]!r}, {region.hi[1]!r}] x [-pi, pi) in "
         "(x, y, theta), theta periodic; 'leave' means leaving this square (so r > r_max).",
         "Rounding: + - * / sqrt are IEEE 754 correctly rounded (round-to-nearest) and widened by one ulp; "
         "exp, sin, cos, atan2, pow, tanh, erf from NumPy's ufuncs (glibc, or NumPy's own SIMD kernels on "
         "AVX-512 machines) and SciPy are assumed accurate to a relative 2^-40 (plus 2^-1022 absolute): "
         "their error bounds are measured, not proven.",
         "Fractions: reach and leave are sums of LOWER bounds of the cells' start-set measure (no closed "
         "form in 3-D; bounded on sub-rectangles of each cell's (x, y) face with an interval source "
         "direction), unresolved = 1 - reach - leave."]
    if isinstance(target, ReducedTarget):
        t = target.target
        h.append(f"Target (radial stimulus): the poses whose (r, alpha) lies in N = {{|T_inv (z - z*)|_inf <= rho}}, "
                 f"z* = ({t.z_star[0]!r}, 0), rho = {t.rho!r}, proved for the (r, alpha) map as in the 2-D "
                 f"form (q = {t.q!r} < 1); the pose map reduces exactly to it.")
    elif target is not None:
        h.append(f"Target: the rest-curve pieces of bvtheory._pose_target ({len(target.pieces)} pieces, "
                 f"largest q = {target.q!r} < 1): an orbit entering one stays near it and converges to a rest pose.")
    return h



def prove_basin(vehicle: Vehicle, *, half_width: float = DEFAULT_HALF_WIDTH, heading_spread: float = HEADING_SPREAD,
                resolution: Any = None, t_max: float = DEFAULT_T_MAX, model: str = "two-sensor",
                dt: float = PAPER_DT, r_max: float | None = None, max_growth: float = DEFAULT_MAX_GROWTH,
                refine: Any = None, coordinates: str = "auto", attractor: Any = None, decide: float | None = None,
                **kwargs: Any) -> BasinProof:
    """Prove which start poses reach the rest set and which leave: ``bv.prove_basin``.

    A radial stimulus is proved on the exact (r, alpha) map by the adaptive prover
    (:func:`bvtheory.proofs._adaptive.prove_radial`, docs/proofs.md: a coarse base grid refined
    where the answer can still change, the compiled interval engine); any other on the full pose
    (x, y, theta) with 3-D cells (this module's doc; docs/proofs.md, "The pose form").

    Parameters
    ----------
    vehicle : Vehicle
    half_width, heading_spread : float
        The start set whose fractions are reported: positions uniform in the square of this
        half-width about the source, headings within ``heading_spread`` of the source direction
        (as :func:`bvtheory.basins` samples).
    resolution : int or tuple of int, optional
        Base grid: (n_r, n_alpha) >= 1 cells each, within the cell budget, default
        :data:`bvtheory._basin_proof.DEFAULT_RESOLUTION` (16 x 16); the pose form
        (n_x, n_y, n_theta), n_x, n_y >= 4, n_theta >= 8, at most 100,000 cells, default
        :data:`DEFAULT_POSE_RESOLUTION` (16^3).
    t_max : float
        Longest time one graph edge spans: k_max = t_max / dt Euler steps.
    model : {"two-sensor"}
        The Euler map of eqs. 2-3 with step ``dt`` (the paper's dt = 0.05).
    r_max : float, optional
        Half-width R of the region (radius in r-alpha, half-width of the square about the source in
        the pose form); default ``bvtheory._basins.LEFT_FACTOR * half_width``.
    max_growth : float
        k stops growing before a cell's image exceeds this many of its widths.
    refine : sequence of int, optional
        In r-alpha the deepest refinement as subdivisions (powers of 2: (2, 4) is 2 levels below
        the base grid, () none); ``max_depth`` says the same directly. In the pose form the
        subdivisions of unresolved base cells, applied in turn, default (2, 4, 8): the first level
        for every unresolved base cell in the start set, the later ones for the frontier of reach
        and leave only (up to 100,000 cells).
    coordinates : {"auto", "r-alpha", "pose"}
        "r-alpha" needs a radial stimulus (ValueError otherwise); "pose" works for every stimulus
        (on a radial one it is a cross-check of the 2-D proof); "auto": r-alpha for a radial
        stimulus, pose otherwise.
    attractor : Attractor, optional
        ``bvtheory.attractor(vehicle, "two-sensor")`` if the caller has it already (not computed
        again).
    decide : float, optional
        r-alpha only: stop refining as soon as reach >= ``decide`` or 1 - leave < ``decide`` is
        proved (the question ``bv.check`` asks with 0.9). None (default): the full fractions,
        refined until at most ``tolerance`` of the start set is unresolved.
    **kwargs
        Of the (r, alpha) prover: ``tolerance`` (default 0.01), ``max_cells`` (cells pushed in
        all, default 40,000), ``max_depth`` (levels below the base grid, default 7), ``backend``
        ("auto": the compiled engine where a C compiler is available; "c"; "numpy").

    Returns
    -------
    BasinProof
        ``stats["stop"]`` says why the refinement stopped (settled, tolerance, budget, depth).
        In the pose form ``reach`` and ``leave`` are proved LOWER bounds of the start-set fractions
        (sums of lower bounds of the cells' measures) and ``unresolved`` = 1 - reach - leave.

    Notes
    -----
    Cost of the pose form (measured, ``python -m benchmarks.pose_proof``): 16^3 base cells refined
    once (``refine=(2,)``), about 9,000 cells, 4-5 s of CPU; 24^3, about 28,000 cells, 15 s; the
    default 16^3 with (2, 4, 8), 20,000-80,000 cells, 8-18 s; a rest-curve target adds about 10 s.
    At these resolutions it proves far less than the 2-D form (docs/proofs.md, "The pose form").

    Examples
    --------
    >>> import bvtheory as bv
    >>> veh = bv.Vehicle(bv.inverse_square(), bv.linear(s0=3.0))
    >>> pr = bv.prove_basin(veh, resolution=32, refine=())
    >>> round(pr.reach + pr.leave + pr.unresolved, 12)
    1.0
    >>> bv.prove_basin(veh, decide=0.9).reach >= 0.9
    True
    """
    from ._basin_proof import _validate
    from ._basins import LEFT_FACTOR
    from .proofs._adaptive import DEFAULT_MAX_CELLS, DEFAULT_TOLERANCE, prove_radial

    if coordinates not in ("auto", "r-alpha", "pose"):
        raise ValueError(f"`coordinates` must be 'auto', 'r-alpha' or 'pose', got {coordinates!r}")
    if not isinstance(vehicle, Vehicle):
        raise TypeError(f"`vehicle` must be a Vehicle, got {type(vehicle).__name__}")
    if coordinates == "auto":
        coordinates = "r-alpha" if vehicle.stimulus.is_radial else "pose"
    if decide is not None:
        kwargs["decide"] = decide
    if coordinates == "r-alpha":
        return prove_radial(vehicle, half_width=half_width, heading_spread=heading_spread, resolution=resolution,
                            t_max=t_max, model=model, dt=dt, r_max=r_max, max_growth=max_growth, refine=refine,
                            attractor=attractor, **{"tolerance": DEFAULT_TOLERANCE, "max_cells": DEFAULT_MAX_CELLS,
                                                    **kwargs})
    if kwargs:
        raise TypeError(f"{', '.join(f'`{k}`' for k in sorted(kwargs))}: not an argument of the pose form "
                        "(coordinates='pose'), only of the (r, alpha) proof of a radial stimulus")
    half_width, heading_spread, dt, k_max, r_max, max_growth, res, refine = _validate(
        vehicle, half_width, heading_spread, DEFAULT_POSE_RESOLUTION if resolution is None else resolution, t_max,
        dt, model, r_max, max_growth, DEFAULT_POSE_REFINE if refine is None else refine, LEFT_FACTOR, 3)
    vehicle.stimulus.check_region(r_max)
    return prove_pose_basin(vehicle, half_width=half_width, heading_spread=heading_spread, resolution=res,
                            k_max=k_max, dt=dt, r_max=r_max, max_growth=max_growth, refine=refine,
                            attractor=attractor)
