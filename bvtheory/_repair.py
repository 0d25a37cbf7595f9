r"""Repair: the nearest connection that passes (i)-(iii) by construction, and its check.

A learned F that fails ``bv.check``'s (i)-(iii) is replaced by a member of the monotone family
:func:`bvtheory.monotone_for` (F(s) = sum_i c_i (Phi_i(s*) - Phi_i(s)), c_i > 0: F > 0 below
s*, F(s*) = 0, F' < 0 everywhere, for every parameter vector), with the zero s* kept where the
two-sensor vehicle has a rest set, s* in (0.75 S(0), S(delta/2)):

* **s***: the learned F's zero crossing s0 if it lies in that range (the vehicle keeps stopping
  where it stopped), otherwise the best of :data:`S_STAR_CANDIDATES` values across the range;
* **c**: non-negative least squares of F_learned on a uniform grid of :data:`REPAIR_GRID`
  readings over the readings met (default: the whole range of the training square,
  [s_lo, S(source)]), for that s*; every c_i is then raised to at least :data:`MIN_COEFFICIENT`
  so that F' is bounded away from zero (the proof of (iii) needs a margin).

So the repaired F is the least-squares nearest member of the family on the readings met (for the
chosen s*), and passes (i)-(iii) whatever the learned F was; whether it also passes the basin is
decided by the check it comes with. The distance between the two, max and RMS of
|F_learned - F_repaired| on the grid, says how far the learned F was from a valid one.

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

from ._repr import compact_repr
from ._validate import real_array, shown
from .connection import RBF, Monotone, monotone_for
from .files import jsonable
from .sampling import DEFAULT_HALF_WIDTH
from .vehicle import Vehicle

#: Readings of the least-squares grid over the readings met.
REPAIR_GRID = 401
#: Values of s* tried across the allowed range when the learned zero is outside it.
S_STAR_CANDIDATES = 81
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
    kept = s0 is not None and a + pad <= s0 <= b - pad
    stars = [float(s0)] if kept and s0 is not None else np.linspace(a + pad, b - pad, S_STAR_CANDIDATES).tolist()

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

    best = min((fit(s) for s in stars), key=lambda t: t[0])
    rms, G, diff = best
    veh = vehicle.with_connection(G)
    rep = check(veh, region_half_width=region_half_width, basin_samples=basin_samples, seed=seed, model=model)
    return Repair(veh, vehicle, G, rep, float(G.s_star), bool(kept), (lo, hi), float(np.max(np.abs(diff))), rms)


__all__ = ["DEFAULT_KERNELS", "MIN_COEFFICIENT", "REPAIR_GRID", "Repair", "S_STAR_CANDIDATES",
           "S_STAR_MARGIN", "repair"]
