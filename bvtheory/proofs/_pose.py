r"""Proved basins on the full pose (x, y, theta): the 3-D form of :func:`bvtheory.prove_basin`.

For a non-radial stimulus (several sources, elliptic level sets) the Euler step does not reduce
to (r, alpha); :func:`prove_pose_basin` runs the argument of :mod:`bvtheory.proofs._radial` on the
pose map (:func:`bvtheory.proofs._reduced_map.pose_map`, derived from the model) with 3-D cells:

* **Domain** X = [x_s - R, x_s + R] x [y_s - R, y_s + R] x [-pi, pi) (theta periodic), R = r_max
  (default ``LEFT_FACTOR * half_width``, as in the 2-D form). Leaving the square implies
  r > R, the 2-D "leave"; an explicit outside node stands for everything beyond it (never clipped).
* **Cells**: a uniform base grid (``resolution``, default :data:`DEFAULT_POSE_RESOLUTION`), the
  unresolved base cells in the start set refined 2 x 2 x 2, then only the frontier (cells whose
  image meets a reach or leave cell, the target or the outside, or near the target) 4 x 4 x 4 and
  8 x 8 x 8 (``refine``, default :data:`DEFAULT_POSE_REFINE`; at most :data:`MAX_POSE_CELLS` cells).
* **Images**: k Euler steps per edge, Lohner's moving-frame mean-value enclosure intersected with
  the plain interval image, the exit from the square checked at every inner step (the 2-D code's
  :func:`bvtheory.proofs._images.push_batch`, with the square as its region).
* **Target**: the proved rest-curve target of :mod:`bvtheory.proofs._pose_target` (a union of pieces
  around the stable rest curve; see there), or, for a radial stimulus, the 2-D proof's trapping box
  read in pose coordinates (:class:`ReducedTarget`: {z : (r, alpha)(z) in N}; f(N) in N holds on
  the pose because the pose map reduces exactly to the (r, alpha) map). No target: only "leave".
* **Labels**: the all-successors rule with ranks (:func:`bvtheory.proofs._labels.propagate`):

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

from ..vehicle import Vehicle
from . import _numpy_intervals as iv
from ._arguments import two_sensor_attractor
from ._images import Images, merge_images, push
from ._interval_map import IntervalMap
from ._labels import LEAVE, REACH, UNRESOLVED, propagate
from ._pose_grid import PoseGrid, PoseRegion
from ._radial_target import Target, certified_target, prove_target
from ._reduced_map import map_params, pose_map, reduced_map
from ._result import BasinProof
from ._start_measure import MEASURE_SPLIT, pose_measure

#: Default base grid (x cells, y cells, theta cells) of the pose form: 16^3 = 4096 cells, refined.
DEFAULT_POSE_RESOLUTION = (16, 16, 16)
#: Default refinement of unresolved base cells (2 = 2 x 2 x 2 leaves): the first level refines every
#: unresolved base cell in the start set, the later ones only the frontier (unresolved cells whose
#: image meets a reach or leave cell, the target or the outside, or which meet the target's region),
#: as long as the cells stay within MAX_POSE_CELLS.
DEFAULT_POSE_REFINE = (2, 4, 8)
#: Most cells a proof may have: a refinement level that would exceed it is not done (time: about
#: 0.3 ms of CPU a cell; the frontier of leave at 8 x 8 x 8 on the wide ellipse would be 183,534 cells).
MAX_POSE_CELLS = 100_000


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
        return {"kind": "reduced-trapping-norm-box", "source": [float(v) for v in self.source],
                "reduced": certified_target(self.target)}


# ------------------------------------------------------------------------ the prover


def _find_pose_target(vehicle: Vehicle, imap: IntervalMap, dt: float, region: PoseRegion,
                      r_max: float, att: Any = None) -> tuple[Any, str]:
    """The target: for a radial stimulus the 2-D trapping box read on the pose; otherwise the
    proved rest-curve target (:func:`bvtheory.proofs._pose_target.prove_pose_target`). ``att``: the
    two-sensor rest set if the caller has it (validated as the (r, alpha) prover does)."""
    att = two_sensor_attractor(vehicle, att)
    if att.kind != "curve":
        return None, f"no rest curve to reach ({att.reason}); only 'leave' can be proved"
    if vehicle.stimulus.is_radial and att.radius is not None:
        rmap = IntervalMap(reduced_map(vehicle), map_params(vehicle, dt))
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
        return None, "the rest-curve target is not available (bvtheory.proofs._pose_target); only 'leave' can be proved"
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


def _label_pose(grid: PoseGrid, lo: np.ndarray, hi: np.ndarray, imgs: Images, target: Any,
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
        reach, rr = propagate(n, src, dst, in_n_img, cand, cover & ~in_n_img)
        label[reach] = REACH
        rank[reach] = rr[reach]
        info["cells_in_target"] = int(cover.sum())
    good = (label == REACH) | (cover if target is not None else np.zeros(n, bool))
    frontier = _near_target(target, lo, hi)
    frontier[src[good[dst]]] = True
    cand = finite & ~all_out & (label == UNRESOLVED)
    leave, lr = propagate(n, src, dst, all_out, cand, np.zeros(n, bool))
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
    imap = IntervalMap(fmap, map_params(vehicle, dt))
    target, reason = _find_pose_target(vehicle, imap, dt, region, r_max, attractor)
    t_target = time.perf_counter() - t0
    res = tuple(int(v) for v in resolution)
    grid = PoseGrid(res, region.lo, region.hi, np.ones(int(np.prod(res)), np.int64))  # type: ignore[arg-type]
    lo, hi, base = grid.leaves()
    stats: dict[str, Any] = {"levels": [], "target_time": t_target, "measure_split": MEASURE_SPLIT}
    t1 = time.perf_counter()
    push_args = {"k_max": k_max, "r_max": r_max, "target": target, "max_growth": max_growth, "region": region}
    imgs = push(imap, lo, hi, **push_args)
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
        fresh = push(imap, nlo[~same], nhi[~same], **push_args)
        imgs = merge_images(imgs, old, same, fresh)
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
         "(bvtheory.proofs._reduced_map.pose_map); its interval form writes the turning rate with the mean of "
         "grad S along the segment between the sensors (an equal expression).",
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
        h.append(f"Target: the rest-curve pieces of bvtheory.proofs._pose_target ({len(target.pieces)} pieces, "
                 f"largest q = {target.q!r} < 1): an orbit entering one stays near it and converges to a rest pose.")
    return h
