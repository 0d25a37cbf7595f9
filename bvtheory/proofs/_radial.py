r"""Proved basins of attraction of the two-sensor vehicle's Euler map (set-oriented, interval).

:func:`prove_radial_basin` covers the domain D = [0, r_max] x [-pi, pi) of the exact reduced map
(r, alpha) -> (r', alpha') (:mod:`bvtheory.proofs._reduced_map`; alpha periodic) by cells and proves, cell by
cell, one of

* **reach**: every orbit from the cell enters N without ever leaving D; in N it stays and
  converges to the rest circle (z*), so the vehicle comes to rest on the rest circle;
* **leave**: every orbit from the cell leaves D (r > r_max) within finitely many steps;
* **unresolved**: neither proved.

The argument (docs/proofs.md has the long form):

1. **Target N.** z* = (r*, 0) with r* the two-sensor rest radius (Newton on the map). In the real
   Jordan basis T of Df(z*), N = {z : |T^-1 (z - z*)|_inf <= rho}. With B the bounding box of N,
   q = sup_B ||T^-1 Df T||_inf < 1 and |T^-1 (f(z*) - z*)|_inf <= (1 - q) rho, both in interval
   arithmetic, f maps N into itself and is a contraction there (mean-value theorem on the convex
   N, then Banach). rho is the largest radius of a geometric grid (two passes) that passes.
2. **Cell images.** For each cell X, k Euler steps (k chosen per cell, 1 <= k <= k_max) are
   enclosed step by step: E_j = F(E_{j-1}) (the plain interval image) intersected with the
   mean-value form carried in a moving frame (Lohner: f^j(X) lies in {c_j + A_j u : u in R_j},
   A_j the midpoint of the interval Jacobian product), sound because every iterate of X lies in
   the E_j. Where an atan2 met its branch cut (a step may pass over the source) the map jumps by
   2 pi in alpha, so the mean-value form is dropped from there on and only the plain image is
   used. After every inner step: "stays in D" (r_hi <= r_max), "entered N", "entirely outside
   D" are checked. k stops at the first of these, or before the image grows beyond
   ``max_growth`` cell widths.
3. **Graph.** Successors of a cell: every cell meeting its image (alpha modulo 2 pi), and an
   explicit *outside* node if the image may have r > r_max (images are never clipped).
4. **Labels,** propagated backwards with the all-successors rule in O(V + E): a cell is reach
   when it stays in D and every successor is reach (or lies inside N); leave when every
   successor is outside or leave. Ranks (edges along the longest path to N / outside) prove
   that no orbit stays in the unresolved-free part forever: transience is proved, not assumed.
5. **Refinement.** Base cells with an unresolved leaf are subdivided (2 x 2, then 4 x 4) and the
   labels recomputed.
"""


from __future__ import annotations

import math
import time
from typing import Any

import numpy as np

from ..integrate import PAPER_DT
from ..sampling import DEFAULT_HALF_WIDTH, HEADING_SPREAD
from ..vehicle import Vehicle
from ._arguments import two_sensor_attractor, validate_arguments
from ._images import DEFAULT_MAX_GROWTH, DEFAULT_T_MAX, Images, merge_images, push
from ._interval_map import IntervalMap
from ._labels import LABELS, LEAVE, REACH, UNRESOLVED, propagate
from ._radial_grid import RadialGrid
from ._radial_target import Target, prove_target
from ._reduced_map import map_params, reduced_map
from ._result import DEFAULT_RESOLUTION, BasinProof
from ._start_measure import start_measure

#: Subdivisions of unresolved base cells, in order (2 = 2 x 2 leaves, then 4 = 4 x 4).
DEFAULT_REFINE = (2, 4)


def prove_radial_basin(vehicle: Vehicle, *, half_width: float = DEFAULT_HALF_WIDTH,
                       heading_spread: float = HEADING_SPREAD, resolution: Any = DEFAULT_RESOLUTION,
                       t_max: float = DEFAULT_T_MAX, model: str = "two-sensor", dt: float = PAPER_DT,
                       r_max: float | None = None, max_growth: float = DEFAULT_MAX_GROWTH,
                       refine: Any = DEFAULT_REFINE, attractor: Any = None) -> BasinProof:
    """Prove which start poses reach the rest circle and which leave (see the module doc).

    Parameters
    ----------
    vehicle : Vehicle
        A radial stimulus (the (r, alpha) map); any other: the pose form,
        :func:`bvtheory.proofs.prove_pose_basin` (``bv.prove_basin`` chooses the form).
    half_width, heading_spread : float
        The start set whose fractions are reported: positions uniform in the square of this
        half-width about the source, headings within ``heading_spread`` of the source direction
        (as :func:`bvtheory.basins` samples).
    resolution : int or (int, int)
        Base grid cells in r and alpha.
    t_max : float
        Longest time one graph edge spans: k_max = t_max / dt Euler steps.
    model : {"two-sensor"}
        The Euler map of eqs. 2-3 with step ``dt`` (the paper's dt = 0.05).
    r_max : float, optional
        Outer radius of D; default ``bvtheory._basins.LEFT_FACTOR * half_width`` (the line
        :func:`bvtheory.basins` calls "left").
    max_growth : float
        k stops growing before a cell's image exceeds this many of its widths.
    refine : sequence of int
        Subdivisions of base cells with unresolved leaves, applied in turn.
    attractor : Attractor, optional
        ``bvtheory.attractor(vehicle, "two-sensor")`` if the caller has it already
        (:func:`bvtheory.check` does); it is then not computed again. It only seeds the search
        for the target (Newton on the map refines its radius; the target is proved anyway).

    Returns
    -------
    BasinProof

    Examples
    --------
    >>> import bvtheory as bv
    >>> veh = bv.Vehicle(bv.inverse_square(), bv.linear(s0=3.0))
    >>> pr = prove_radial_basin(veh, resolution=32, refine=())
    >>> round(pr.reach + pr.leave + pr.unresolved, 12)
    1.0
    """
    from .._basins import LEFT_FACTOR

    t0 = time.perf_counter()
    half_width, heading_spread, dt, k_max, r_max, max_growth, res, refine = validate_arguments(
        vehicle, half_width, heading_spread, resolution, t_max, dt, model, r_max, max_growth, refine, LEFT_FACTOR)
    if not vehicle.stimulus.is_radial:
        raise ValueError("`vehicle` has a non-radial stimulus: the (r, alpha) proof needs a radial one; "
                         "bv.prove_basin(..., coordinates='pose') (or 'auto') proves it on the full pose")
    vehicle.stimulus.check_region(r_max)
    fmap = reduced_map(vehicle)
    imap = IntervalMap(fmap, map_params(vehicle, dt))
    with np.errstate(all="ignore"):
        target, reason = _find_target(vehicle, imap, r_max, attractor)
    grid = RadialGrid(res[0], res[1], r_max, np.ones(res[0] * res[1], np.int64))
    lo, hi, base = grid.leaves()
    stats: dict[str, Any] = {"levels": []}
    pushed = np.ones(lo.shape[0], bool)
    t1 = time.perf_counter()
    imgs = push(imap, lo, hi, k_max=k_max, r_max=r_max, target=target, max_growth=max_growth)
    levels = (1, *refine)
    for level, s in enumerate(levels):
        label, rank, info = _label(grid, lo, hi, imgs, target, r_max)
        meas = start_measure(lo, hi, half_width, heading_spread)
        unres = float(meas[label == UNRESOLVED].sum())
        stats["levels"].append({"split": s, "cells": int(lo.shape[0]), "pushed": int(pushed.sum()),
                                "time": time.perf_counter() - t1, "unresolved": unres,
                                "mean_k": float(imgs.k.mean()), **info})
        if level + 1 == len(levels):
            break
        bad = np.zeros(grid.nr * grid.na, bool)
        bad[base[label == UNRESOLVED]] = True
        bad &= grid.split < levels[level + 1]
        if not bad.any():
            break
        t1 = time.perf_counter()
        split = grid.split.copy()
        split[bad] = levels[level + 1]
        new = RadialGrid(res[0], res[1], r_max, split)
        nlo, nhi, nbase = new.leaves()
        local = np.arange(nlo.shape[0]) - new.start[nbase]
        same = grid.split[nbase] == new.split[nbase]
        old = (grid.start[nbase] + local)[same]
        pushed = ~same
        fresh = push(imap, nlo[pushed], nhi[pushed], k_max=k_max, r_max=r_max, target=target,
                      max_growth=max_growth)
        imgs = merge_images(imgs, old, same, fresh)
        grid, lo, hi, base = new, nlo, nhi, nbase
    k, ilo, ihi, stays = imgs.k, imgs.lo, imgs.hi, imgs.stays
    fr = _fractions(meas, label)
    hyps = _hypotheses(vehicle, dt, r_max, target)
    return BasinProof(vehicle, fr["reach"], fr["leave"], fr["unresolved"], lo, hi, label, k, ilo, ihi, stays, rank,
                      meas, target, grid, r_max, half_width, heading_spread, dt, res, k_max, "two-sensor", "r-alpha",
                      tuple(hyps), reason, time.perf_counter() - t0, stats)


def _find_target(vehicle: Vehicle, imap: IntervalMap, r_max: float,
                 att: Any = None) -> tuple[Target | None, str]:
    att = two_sensor_attractor(vehicle, att)
    if att.kind != "curve" or att.radius is None:
        return None, f"no rest circle to reach ({att.reason}); only 'leave' can be proved"
    target, why = prove_target(imap, float(att.radius), r_max)
    if target is None:
        return None, why + "; only 'leave' can be proved"
    return target, ""


def _label(grid: RadialGrid, lo: np.ndarray, hi: np.ndarray, imgs: Images, target: Target | None,
           r_max: float) -> tuple:
    n = lo.shape[0]
    ilo, ihi, stays, finite = imgs.lo, imgs.hi, imgs.stays, imgs.finite
    src, dst = grid.successors(ilo, ihi, finite)
    with np.errstate(invalid="ignore"):
        meets_out = ~finite | (ihi[:, 0] > r_max)
        all_out = finite & (ilo[:, 0] > r_max)
    label = np.zeros(n, np.int8)
    rank = np.full(n, -1, np.int32)
    info: dict[str, Any] = {"edges": int(src.size)}
    if target is not None:
        in_n_img = target.contains(ilo, ihi) & finite & stays & ~meets_out
        cover = target.contains(lo, hi)
        cand = finite & stays & ~meets_out
        reach, rr = propagate(n, src, dst, in_n_img, cand, cover & ~in_n_img)
        label[reach] = REACH
        rank[reach] = rr[reach]
        info["cells_in_target"] = int(cover.sum())
    # leave: the image is outside, or every cell it meets is leave
    cand = finite & ~all_out & (label == UNRESOLVED)
    leave, lr = propagate(n, src, dst, all_out, cand, np.zeros(n, bool))
    leave &= label == UNRESOLVED
    label[leave] = LEAVE
    rank[leave] = lr[leave]
    return label, rank, info


def _fractions(meas: np.ndarray, label: np.ndarray) -> dict[str, float]:
    total = math.fsum(meas)
    fr = {name: math.fsum(meas[label == code]) / total for code, name in LABELS.items()}
    big = max(fr, key=lambda k: fr[k])
    for _ in range(8):
        s = fr["reach"] + fr["leave"] + fr["unresolved"]
        if s == 1.0:
            break
        fr[big] += 1.0 - s
    return fr


def _hypotheses(vehicle: Vehicle, dt: float, r_max: float, target: Target | None) -> list[str]:
    h = [f"Model: the two-sensor model (eqs. 2-3) advanced by the explicit Euler method with dt = {dt!r}, "
         "in exact real arithmetic with the float64 values of every parameter; proved for this map, not for "
         "the floating-point simulation (which rounds) nor for the continuous-time flow.",
         "Radial stimulus: the Euler step depends on the pose only through (r, alpha); the reduced map is "
         "derived symbolically from bvtheory.model (bvtheory.proofs._reduced_map) and equals the 3-D roll-out to "
         "round-off. "
         "Radial symmetry is checked numerically (Stimulus.radial_profile); the built-in stimuli are radial "
         "by construction.",
         f"Domain D = [0, {r_max!r}] x [-pi, pi) in (r, alpha), alpha periodic; 'leave' means r > {r_max!r}.",
         "Rounding: + - * / sqrt are IEEE 754 correctly rounded (round-to-nearest) and widened by one ulp; "
         "exp, sin, cos, atan2, pow, tanh, erf from NumPy's ufuncs (glibc, or NumPy's own SIMD kernels on "
         "AVX-512 machines) and SciPy are assumed accurate to a relative 2^-40 (plus 2^-1022 absolute): "
         "their error bounds are measured, not proven.",
         "Alpha enclosures hold modulo 2 pi (atan2 across its branch cut is evaluated on (0, 2 pi))."]
    if target is not None:
        h.append(f"Target N = {{|T_inv (z - z*)|_inf <= rho}}, z* = ({target.z_star[0]!r}, 0), rho = {target.rho!r}: "
                 f"sup over N's bounding box of ||T_inv Df T||_inf <= q = {target.q!r} < 1 and "
                 f"|T_inv (f(z*) - z*)|_inf <= (1 - q) rho, so f(N) is inside N and f contracts N to one fixed "
                 "point, the rest pose facing the source.")
    return h
