r"""Repair: the nearest connection that passes (i)-(iii) by construction, and its check.

A learned F that fails ``bv.check``'s (i)-(iii) is replaced by a member of the monotone family
:func:`bvtheory.monotone_for` (F(s) = sum_i c_i (Phi_i(s*) - Phi_i(s)), c_i > 0: F > 0 below
s*, F(s*) = 0, F' < 0 everywhere, for every parameter vector), with the zero s* kept where the
two-sensor vehicle has a rest circle that attracts fast enough for the check to see it:

* **c**: for a given s*, non-negative least squares of F_learned on a uniform grid of
  :data:`REPAIR_GRID` readings over the readings met (default: the whole range of the training
  square, [s_lo, S(source)]); every c_i is then raised to at least :data:`MIN_COEFFICIENT` so
  that F' is bounded away from zero (the proof of (iii) needs a margin);
* **s***: the learned F's zero crossing s0 if it lies in the allowed range below (the vehicle keeps
  stopping where it stopped), otherwise the best (least RMS distance) of :data:`S_STAR_CANDIDATES`
  values across the range and its top end.

**The allowed range of s*.** The two-sensor model has a rest circle for s* in
(0.75 S(0), S(delta/2)) (the lower end is (ii)'s, at the upper the circle vanishes), each end kept
:data:`S_STAR_MARGIN` of the range inside. Existence is not enough: as s* -> S(delta/2) the circle
shrinks to radius 0 and its normal eigenvalues -lambda, -(delta/d) lambda,
lambda = F'(s*) S'(r0) r_m / r0 (:mod:`bvtheory._equilibria`), go to 0 with the midpoint's radius
r_m, so the circle attracts ever more slowly. The check samples the basin over a horizon of
t = DEFAULT_T_FINAL = 30 (``bvtheory._basins``) and the prover needs the map to contract near the
circle; a circle whose slowest linear decay time tau = 1 / min(-Re lambda)
(:func:`bvtheory._equilibria.rest_decay_time`, from the exact spectrum of the two-sensor model's
Jacobian at the rest poses of the fitted F) is comparable with the horizon settles neither. The
rule: tau <= :data:`REST_DECAY_FRACTION` x DEFAULT_T_FINAL = 6 time units, so the linear part of
any error shrinks by e^-5 ~ 0.007 within one horizon: an error as large as the square's half
width (5) ends 0.03 from the circle, well inside the check's "near" distance of one sensor
separation (0.2 at the default delta), and the Euler map's slowest eigenvalue is at most
1 - dt / tau = 0.9917 (dt = 0.05; tau = 30 would give 0.9983), leaving the prover's
trapping-box contraction a margin.

Where the rule bites: the top end is the largest s* meeting the bound, found on
:data:`S_STAR_SCAN` values across the range from the top down: the first scanned value under the
bound, moved up by :data:`TOP_BISECTIONS` bisection steps towards the scanned value above it (over
the bound) if there is one. tau is not monotone in s* in general: the fitted c change with s*, and
where the fit of a flat learned F barely falls at s*, F'(s*) and with it lambda are small anywhere
in the range, bottom end included, while tau always blows up towards S(delta/2). So the rule is
not a contiguous range from the bottom end (which would be empty when the bottom end itself is
slow): s* is the least-squares best of the candidates below the top end (and the top end itself)
whose own tau meets the bound, each checked, best first (:attr:`Repair.decay_scan` holds every
tau evaluated). A kept learned zero must lie below the top end and meet the bound itself. If no
scanned s* meets it, s* is the scanned value of the smallest tau and :attr:`Repair.decay_met` is
False.

So the repaired F is the least-squares nearest member of the family on the readings met among the
s* with a fast enough rest circle, and passes (i)-(iii) whatever the learned F was; whether it
also passes the basin is decided by the check it comes with. The distance between the two, max
and RMS of |F_learned - F_repaired| on the grid, says how far the learned F was from a valid one.

Examples
--------
>>> import bvtheory as bv
>>> F = bv.RBF([1.0, 1.2, 0.8, 0.3, -0.4], s_max=4.0)            # rises at low readings: fails (iii)
>>> rep = repair(bv.Vehicle(bv.inverse_square(), F), basin_samples=0)
>>> rep.passed, rep.connection.kind, rep.max_distance > 0
(True, 'monotone', True)
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from ._basins import DEFAULT_T_FINAL
from ._repr import compact_repr
from ._validate import real_array, shown
from .connection import RBF, Monotone, monotone_for
from .files import jsonable
from .sampling import DEFAULT_HALF_WIDTH
from .vehicle import Vehicle

#: Readings of the least-squares grid over the readings met.
REPAIR_GRID = 401
#: Values of s* tried across the allowed range (with its top end) when the learned zero is not kept.
S_STAR_CANDIDATES = 81
#: The slowest linear decay time of the repaired vehicle's two-sensor rest circle is at most this
#: fraction of the check's horizon DEFAULT_T_FINAL (module doc: e^-5 of an error within one horizon).
REST_DECAY_FRACTION = 0.2
#: Values of s* across the range (every 4th of the S_STAR_CANDIDATES) on which the range's top end
#: is bracketed, from the top down.
S_STAR_SCAN = 21
#: Bisection steps between the last scanned s* under the bound and the next (over it): the top end
#: to 2^-16 of a scan step.
TOP_BISECTIONS = 16
#: s* is kept this fraction of the allowed range inside its ends, so that (ii)'s s0 >= 0.75 S(0)
#: holds with a margin and the rest set exists with a margin (S(delta/2) is where it vanishes).
S_STAR_MARGIN = 1e-3
#: Smallest coefficient c_i (speed units): F' <= -MIN_COEFFICIENT min_i phi_i < 0 with a margin
#: the interval proof of (iii) can see (a least-squares c_i of exactly 0 would leave F' ~ 1e-20
#: between distant kernels).
MIN_COEFFICIENT = 1e-3
#: Kernels of the repaired F when the learned F is not an RBF network (else its own number).
DEFAULT_KERNELS = 10


def _softplus_inv(c: np.ndarray) -> np.ndarray:
    """u with softplus(u) = c > 0, stable for large c (c + log(1 - e^-c))."""
    return c + np.log(-np.expm1(-c))


def _logit(p: float) -> float:
    return math.log(p / (1.0 - p))


def _basin_summary(entry: dict) -> dict:
    """How the repaired vehicle's basin condition was decided: by the proof or the sample, the
    proved fractions and the prover's stop reason (None where the proof did not run)."""
    proof = entry.get("proof") or {}
    return {"decided_by": entry.get("decided_by"), "reach": entry.get("reach"), "leave": entry.get("leave"),
            "unresolved": entry.get("unresolved"), "stop": proof.get("stop"), "cells": proof.get("cells"),
            "rest_circle": proof.get("rest_circle"), "seconds": proof.get("seconds")}


@dataclass(frozen=True, eq=False)
class Repair:
    """Result of :func:`repair`.

    Attributes
    ----------
    vehicle : Vehicle
        The repaired vehicle (same stimulus and geometry, ``connection`` below).
    original : Vehicle
    connection : Monotone
        The repaired F (valid by construction).
    check : CheckReport
        ``bv.check`` of the repaired vehicle.
    s_star : float
        Its zero.
    kept_zero : bool
        True when s* is the learned F's own zero crossing.
    readings : (float, float)
        The readings of the fit and of the distances.
    max_distance, rms_distance : float
        max and RMS over the grid of |F_learned - F_repaired| (speed units).
    decay_time : float
        Slowest linear decay time of the repaired vehicle's two-sensor rest circle facing the
        source (time units; :func:`bvtheory._equilibria.rest_decay_time`).
    decay_bound : float
        The bound it must meet: :data:`REST_DECAY_FRACTION` x the check's horizon.
    decay_met : bool
        ``decay_time <= decay_bound``.
    s_star_top : float or None
        Top end of the allowed range of s* (module doc); None when no scanned s* meets the bound.
    decay_scan : tuple of (float, float)
        Every (s*, decay time) pair evaluated, in increasing s* (``inf`` where nothing decays).
    """

    vehicle: Vehicle
    original: Vehicle = field(repr=False)
    connection: Monotone = field(repr=False)
    check: Any = field(repr=False)
    s_star: float
    kept_zero: bool
    readings: tuple[float, float]
    max_distance: float
    rms_distance: float
    decay_time: float
    decay_bound: float
    decay_met: bool
    s_star_top: float | None
    decay_scan: tuple = field(repr=False, default=())

    __repr__ = compact_repr

    @property
    def passed(self) -> bool:
        """The repaired vehicle's whole check (with the basin if it was sampled)."""
        return bool(self.check.passed)

    def to_dict(self) -> dict:
        # the parts of the check it keeps, without CheckReport.to_dict (which would also compute the
        # informational local-stability verdict: seconds of symbolic work for a new connection structure)
        rep = self.check
        conditions = jsonable(rep.conditions)
        return jsonable({"passed": self.passed, "connection": self.connection.to_dict(), "s_star": self.s_star,
                         "kept_zero": self.kept_zero, "readings": list(self.readings),
                         "max_distance": self.max_distance, "rms_distance": self.rms_distance,
                         "rest_decay": {"time": self.decay_time, "bound": self.decay_bound, "met": self.decay_met,
                                        "s_star_top": self.s_star_top,
                                        "evaluated": [list(p) for p in self.decay_scan],
                                        "fraction": REST_DECAY_FRACTION, "horizon": DEFAULT_T_FINAL},
                         "check": {"passed": rep.passed, "s0": rep.s0, "basin_fraction": rep.basin_fraction,
                                   "reasons": list(rep.reasons)},
                         "conditions": {k: (None if c.get("skipped") else bool(c["passed"]))
                                        for k, c in conditions.items()},
                         "basin": _basin_summary(conditions.get("basin") or {})})

    def plot(self, ax: Any = None) -> Any:
        """Learned and repaired F over the readings of the fit; returns the axes."""
        from .plot import plot_connection

        ax = plot_connection([self.original.connection, self.connection], self.original.stimulus.peak, ax,
                             labels=["learned F", f"repaired F (max |diff| {self.max_distance:.3g})"])
        ax.axvspan(*self.readings, color="0.9", zorder=0)
        return ax


def repair(vehicle: Vehicle, *, readings: Any = None, n: int | None = None,
           region_half_width: float = DEFAULT_HALF_WIDTH, basin_samples: int = 200,
           seed: int | np.random.Generator | None = 0, model: str = "two-sensor") -> Repair:
    """The nearest F that passes (i)-(iii) by construction, with its ``bv.check`` (module doc).

    Parameters
    ----------
    vehicle : Vehicle
        The vehicle with the learned F.
    readings : (float, float) or array_like, optional
        The readings met (their range is used): the fit and the distances are on a uniform grid
        over it. Default: [s_lo, S(source)] of the training square.
    n : int, optional
        Kernels of the repaired F; default the learned RBF's number (else :data:`DEFAULT_KERNELS`).
    region_half_width, basin_samples, seed, model
        Passed to :func:`bvtheory.check` of the repaired vehicle (``basin_samples=0`` checks
        (i)-(iii) only).

    Returns
    -------
    Repair
        ``.connection``, ``.check``, ``.passed``, ``.max_distance``, ``.rms_distance``.
    """
    from scipy.optimize import nnls

    from ._basins import check_basin_sizes
    from ._crossings import zero_crossing
    from ._equilibria import rest_decay_time
    from .checks import PROOF_MAX_CELLS, _check_values, check, weakest_reading
    from .integrate import check_sizes

    if not isinstance(vehicle, Vehicle):
        raise TypeError(f"`vehicle` must be a Vehicle, got {type(vehicle).__name__}")
    # every argument, and the size of the work, refused before any (bv.check's own rules)
    _check_values(region_half_width, basin_samples, None, seed, model, "auto", PROOF_MAX_CELLS)
    S, F = vehicle.stimulus, vehicle.F
    if readings is not None:
        r = real_array("readings", readings).ravel()
        r = r[np.isfinite(r)]
        if r.size < 2 or not r.max() > r.min():
            raise ValueError(f"`readings` must hold at least two different finite readings, got {shown(readings)}")
    if n is None:
        n = F.n_params if isinstance(F, RBF) and F.n_params >= 2 else DEFAULT_KERNELS
    if isinstance(n, bool) or not isinstance(n, (int, np.integer)) or n < 2:
        raise ValueError(f"`n` must be an integer >= 2, got {shown(n)}")
    # the repaired F has n + 1 parameters; its proofs and roll-outs are generated code like any
    # connection's (beyond a few thousand kernels the generated code no longer even compiles)
    check_sizes("repair", "", kernels=int(n) + 1, fix="", kernel_fix="ask for fewer kernels (`n`)")
    S.check_region(float(region_half_width))
    peak = float(S.peak)
    if readings is None:
        lo, hi = weakest_reading(S, float(region_half_width)), peak
    else:
        lo, hi = float(r.min()), float(r.max())
    family = monotone_for(S, vehicle.delta, int(n))
    if basin_samples > 0:
        check_basin_sizes(int(basin_samples), kernels=int(family.n_params), what="repair", count="`basin_samples`",
                          horizon_fix=False)
    assert family.s_star_range is not None
    a, b = family.s_star_range
    pad = S_STAR_MARGIN * (b - a)
    grid = np.linspace(lo, hi, REPAIR_GRID)
    target = np.asarray(F(grid), float)
    s0 = zero_crossing(F, lo, max(hi, peak)) if lo < max(hi, peak) else None

    def fit(s_star: float) -> tuple[float, Monotone, np.ndarray]:
        cand = family.with_params(np.concatenate([np.zeros(int(n)), [_logit((s_star - a) / (b - a))]]))
        B = cand.basis(grid)
        c, _ = nnls(B, target)
        c = np.maximum(c, MIN_COEFFICIENT)
        G = cand.with_params(np.concatenate([_softplus_inv(c), [cand.v]]))
        # F_G = sum_i c_i b_i on the grid, in closed form (G(grid) would lambdify G's sympy form
        # once per candidate)
        diff = target - B @ G.coefficients
        return float(np.sqrt(np.mean(diff**2))), G, diff

    bound = REST_DECAY_FRACTION * DEFAULT_T_FINAL
    decays: dict[float, float] = {}

    def decay(s_star: float) -> float:
        if s_star not in decays:
            G = fit(s_star)[1]
            decays[s_star] = rest_decay_time(vehicle.with_connection(G), "two-sensor", float(G.s_star))
        return decays[s_star]

    bottom, end = a + pad, b - pad
    scan = np.linspace(bottom, end, S_STAR_SCAN).tolist()
    # from the top end down to the first scanned s* that meets the bound (tau blows up only towards
    # S(delta/2), so this is usually the second or third; all of them when none does)
    last = next((i for i in range(len(scan) - 1, -1, -1) if decay(scan[i]) <= bound), None)
    top: float | None
    if last is None:
        top = None
    elif last == len(scan) - 1:
        top = end
    else:
        ok, bad = scan[last], scan[last + 1]
        for _ in range(TOP_BISECTIONS):
            mid = 0.5 * (ok + bad)
            ok, bad = (mid, bad) if decay(mid) <= bound else (ok, mid)
        top = ok
    kept = bool(s0 is not None and top is not None and bottom <= s0 <= top and decay(float(s0)) <= bound)
    if kept and s0 is not None:
        stars = [float(s0)]
    elif top is None:
        stars = [min(scan, key=decay)]
    else:
        stars = [x for x in np.linspace(bottom, end, S_STAR_CANDIDATES).tolist() if x < top] + [top]
    fits = sorted(((fit(x), x) for x in stars), key=lambda t: t[0][0])
    # the nearest (least RMS) candidate whose rest circle meets the bound: each is checked itself,
    # best first, so a candidate in a slow stretch below the top end is passed over
    chosen = next(((f, x) for f, x in fits if decay(x) <= bound), fits[0])
    (rms, G, diff), star = chosen
    tau = decay(star)
    veh = vehicle.with_connection(G)
    rep = check(veh, region_half_width=region_half_width, basin_samples=basin_samples, seed=seed, model=model)
    return Repair(veh, vehicle, G, rep, float(G.s_star), kept, (lo, hi), float(np.max(np.abs(diff))), rms,
                  float(tau), float(bound), bool(tau <= bound), top,
                  tuple(sorted((float(x), float(t)) for x, t in decays.items())))


__all__ = ["DEFAULT_KERNELS", "MIN_COEFFICIENT", "REPAIR_GRID", "REST_DECAY_FRACTION", "Repair",
           "S_STAR_CANDIDATES", "S_STAR_MARGIN", "S_STAR_SCAN", "TOP_BISECTIONS", "repair"]
