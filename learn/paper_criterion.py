r"""The paper's own success criterion, made explicit, beside ``bv.check``.

The paper (section 3.1) calls a learned F successful when it takes positive values, has a
negative slope and "becomes zero close to the stimulus maximum", and it judged that by eye from
its figures: the F curves over the readings its vehicles met ("it is positive for points not
experienced during the training") and trajectories that end near the source within the
simulated time. This module fixes that judgement ONCE, before any run, as three conditions on
roll-outs of the two-sensor model (Euler, the paper's dt) from the paper's start poses over the
training horizon t_f:

* **(P1) positive below the crossing, where met**: with the readings met = both sensors' readings
  at every step of every roll-out on [0, t_f], and s0 = the first zero crossing of F from + to -
  on [min met, S(0)] (:func:`bvtheory.zero_crossing`): F(s) > 0 for every met reading
  s < s0. (F at readings no vehicle meets is not looked at, as in the paper's figures.)
* **(P2) zero crossing near the peak**: s0 exists and :data:`S0_LOW` S(0) <= s0 <=
  :data:`S0_HIGH` S(0).
* **(P3) arrival within the horizon**: at least :data:`ARRIVED_FRACTION` of the start poses end,
  at t_f, where S(midpoint) >= :data:`NEAR_FRACTION` S(0).

No monotonicity is asked: the paper's "negative slope" was seen on the plotted curves, which
show what (P1)-(P2) test; where F' > 0 on readings the vehicles meet, the vehicles of (P3) show
its effect. ``bv.check`` asks more (proofs of F > 0 and F' < 0 on EVERY reading of the training
square, and 90% of start poses AT REST on the attractor after 30 time units); the difference
between the two verdicts is the point of the comparison.

Computed in the same pass (one batch of roll-outs to :data:`LONG_HORIZONS` x t_f):

* **long-horizon evidence**: the fraction of the start poses near the source (same "near") at
  t_f and still near at LONG_HORIZONS x t_f (a fly-by that collects reward and leaves after the
  horizon is near at t_f but not at 5 t_f);
* **how much a failed (iii) matters**: the intervals of readings in the check's range where
  F' > 0 (on a grid of :data:`SLOPE_GRID` readings; the check's proof gives one counterexample),
  and the share of start poses (and of their time on [0, t_f]) that ever meet those readings.

Examples
--------
>>> import bvtheory as bv
>>> from bvtheory.sampling import sample_start_poses
>>> veh = bv.Vehicle(bv.inverse_square(), bv.linear(s0=3.5), delta=0.2, d=0.05)
>>> ev = evaluate(veh, sample_start_poses(0, 16), t_final=20.0)
>>> ev.passed, round(ev.s0, 6), ev.conditions["arrival"]["fraction"]
(True, 3.5, 1.0)
"""

from __future__ import annotations

import functools
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from bvtheory.integrate import PAPER_DT, n_steps_for, simulate
from bvtheory.vehicle import Vehicle

#: (P2) lower end: s0 >= S0_LOW x S(0), the same 3/4 as bv.check's (ii) (the paper's learned
#: networks cross at 3-3.5 of S(0) = 4 and it calls them successful).
S0_LOW = 0.75
#: (P2) upper end: s0 <= S0_HIGH x S(0) (the paper's F(S(0)) = 0 is the highest allowed zero).
S0_HIGH = 1.0
#: "Near the source": S(midpoint) >= NEAR_FRACTION x S(0) (the region whose edge is P2's lowest s0).
NEAR_FRACTION = 0.75
#: (P3): at least this fraction of the start poses near the source at t_f. The paper shows its
#: trajectories and says they "stop relatively close to the source"; 80% leaves room for the few
#: that its figures show stopping short.
ARRIVED_FRACTION = 0.8
#: The long-horizon evidence looks at LONG_HORIZONS x t_f.
LONG_HORIZONS = 5
#: Readings of the grid on which the intervals where F' > 0 are located.
SLOPE_GRID = 4001
#: Start poses of the criterion: drawn from the check's basin seed, so with the check's default
#: basin_samples = 64 of both presets (learn.config) they are the check's own start poses.
CRITERION_POSES = 64
#: The conditions of the paper's criterion, in order.
CONDITIONS = ("positive_where_met", "zero_crossing", "arrival")


@functools.lru_cache(maxsize=1)
def _sensor_map() -> Any:
    """(x, y, theta, delta) -> (x_r, y_r, x_l, y_l), lambdified from bvtheory.model (written once)."""
    import sympy as sp

    from bvtheory.model import DELTA, STATE, sensor_positions

    xr, xl = sensor_positions()
    return sp.lambdify((*STATE, DELTA), [xr[0], xr[1], xl[0], xl[1]], "numpy")


def sensor_readings(vehicle: Vehicle, poses: Any) -> np.ndarray:
    """Both sensors' readings S(x_r), S(x_l) at the poses, shape (..., 2) (NaN for a NaN pose).

    Parameters
    ----------
    vehicle : Vehicle
    poses : array_like, shape (..., 3)

    Examples
    --------
    >>> import bvtheory as bv
    >>> veh = bv.Vehicle(bv.inverse_square(), bv.linear(s0=3.5), delta=2.0)
    >>> sensor_readings(veh, [0.0, 0.0, 0.0]).tolist()   # sensors at (0, -1) and (0, 1)
    [3.2, 3.2]
    """
    p = np.asarray(poses, float)
    if p.shape[-1] != 3:
        raise ValueError(f"`poses` must have shape (..., 3), got {p.shape}")
    xr, yr, xl, yl = (np.broadcast_to(a, p.shape[:-1]) for a in
                      _sensor_map()(p[..., 0], p[..., 1], p[..., 2], vehicle.delta))
    S = vehicle.stimulus
    with np.errstate(all="ignore"):
        return np.stack([S.value(xr, yr), S.value(xl, yl)], axis=-1)


def _runs(mask: np.ndarray) -> list[tuple[int, int]]:
    """(first, last) index of every run of True in a 1-d mask."""
    edges = np.diff(np.concatenate([[0], mask.astype(np.int8), [0]]))
    return list(zip(np.flatnonzero(edges == 1).tolist(), (np.flatnonzero(edges == -1) - 1).tolist()))


def rising_intervals(connection: Any, lo: float, hi: float, n: int = SLOPE_GRID) -> list[list[float]]:
    """The intervals [a, b] of [lo, hi] where F' > 0, on a grid of ``n`` readings (sampled).

    Examples
    --------
    >>> import bvtheory as bv
    >>> [[round(a, 3), round(b, 3)] for a, b in rising_intervals(bv.Connection.from_expr("cos(s)"), 0, 6)]
    [[3.143, 6.0]]
    """
    if not hi > lo:
        return []
    s = np.linspace(lo, hi, int(n))
    with np.errstate(all="ignore"):
        up = np.asarray(connection.derivative(s), float) > 0
    return [[float(s[i]), float(s[j])] for i, j in _runs(up)]


def _in_any(values: np.ndarray, intervals: list[list[float]]) -> np.ndarray:
    hit = np.zeros(values.shape, bool)
    with np.errstate(invalid="ignore"):
        for a, b in intervals:
            hit |= (values >= a) & (values <= b)
    return hit


@dataclass(frozen=True, eq=False)
class PaperEvidence:
    """The paper's criterion, the long-horizon evidence and the reach of F' > 0 for one vehicle.

    Attributes
    ----------
    passed : bool
        (P1)-(P3) all hold (see the module docstring).
    conditions : dict
        name -> {"passed", "reason", ...} for :data:`CONDITIONS`.
    s0 : float or None
        The first zero crossing of F on [min met reading, S(0)].
    readings : (float, float)
        Smallest and largest reading met on [0, t_f].
    long_horizon : dict
        "near_at_tf", "near_at_tf_and_long" (fractions of the start poses), "still_near" (of
        those near at t_f), "horizons" (= LONG_HORIZONS).
    rising : dict or None
        With ``check_range``: "intervals" where F' > 0 in the check's range, "poses_meeting" and
        "time_share" (of all pose-steps on [0, t_f]) with a reading in them,
        "time_share_of_meeting" (of the meeting poses' steps).
    """

    passed: bool
    conditions: dict
    s0: float | None
    readings: tuple[float, float]
    long_horizon: dict
    rising: dict | None
    settings: dict = field(default_factory=dict)

    @property
    def failed(self) -> list[str]:
        """Names of the failed conditions, in order."""
        return [c for c in CONDITIONS if not self.conditions[c]["passed"]]

    def to_dict(self) -> dict:
        return {"passed": self.passed, "failed": self.failed, "s0": self.s0,
                "readings": list(self.readings), "conditions": self.conditions,
                "long_horizon": self.long_horizon, "rising": self.rising, "settings": self.settings}


def evaluate(vehicle: Vehicle, poses0: Any, t_final: float, *, dt: float = PAPER_DT,
             check_range: tuple[float, float] | None = None) -> PaperEvidence:
    """The paper's criterion for ``vehicle`` from the start poses ``poses0`` (module docstring).

    Parameters
    ----------
    vehicle : Vehicle
    poses0 : array_like, shape (m, 3)
        The paper's start poses (e.g. :func:`bvtheory.sample_start_poses`).
    t_final : float
        The training horizon t_f, a multiple of ``dt``.
    dt : float
        Euler step (the paper's 0.05).
    check_range : (float, float), optional
        The range [s_lo, s_hi] on which ``bv.check`` proves F' < 0; if given, ``rising`` reports
        where F' > 0 in it and which start poses meet those readings.

    Returns
    -------
    PaperEvidence
    """
    from bvtheory import zero_crossing

    if not isinstance(vehicle, Vehicle):
        raise TypeError(f"`vehicle` must be a Vehicle, got {type(vehicle).__name__}")
    p0 = np.atleast_2d(np.asarray(poses0, float))
    if p0.ndim != 2 or p0.shape[1] != 3 or p0.shape[0] < 1:
        raise ValueError(f"`poses0` must have shape (m, 3) with m >= 1, got {p0.shape}")
    n_tf = n_steps_for(t_final, dt)
    traj = simulate(vehicle, p0, LONG_HORIZONS * t_final, dt=dt, on_nonfinite="flag")
    poses = traj.poses if traj.batched else traj.poses[None]
    S, F = vehicle.stimulus, vehicle.F
    peak = float(S.peak)
    train = poses[:, : n_tf + 1]
    read = sensor_readings(vehicle, train)                      # (m, n_tf + 1, 2)
    met = read[np.isfinite(read)]
    if met.size == 0:
        raise ValueError("no finite sensor reading along the roll-outs")
    lo_met, hi_met = float(met.min()), float(met.max())
    s0 = zero_crossing(F, lo_met, peak) if lo_met < peak else None

    # (P1) F > 0 at every met reading below s0
    below = met if s0 is None else met[met < s0]
    worst: dict[str, float | None]
    if below.size:
        fb = np.asarray(F(below), float)
        i = int(np.argmin(fb))
        ok1 = bool(fb[i] > 0)
        worst = {"min_F": float(fb[i]), "at": float(below[i])}
    else:
        ok1, worst = True, {"min_F": None, "at": None}
    where = "below s0" if s0 is not None else "(no zero crossing)"
    c1 = {"passed": ok1, **worst, "n_readings": int(met.size),
          "reason": (f"F > 0 at every reading met {where} (min {worst['min_F']:.3g} at s = {worst['at']:.4g})"
                     if ok1 and worst["min_F"] is not None else
                     "no reading met below s0" if ok1 else
                     f"F = {worst['min_F']:.3g} <= 0 at the met reading s = {worst['at']:.4g} {where}: "
                     "there the vehicle stops or reverses")}
    # (P2) s0 in [S0_LOW, S0_HIGH] x S(0)
    lo2, hi2 = S0_LOW * peak, S0_HIGH * peak
    ok2 = s0 is not None and lo2 <= s0 <= hi2
    c2 = {"passed": bool(ok2), "interval": [lo2, hi2], "s0": s0,
          "reason": (f"no zero crossing of F on the readings met [{lo_met:.4g}, S(0) = {peak:g}]" if s0 is None
                     else f"s0 = {s0:.4g} {'in' if ok2 else 'outside'} [{lo2:.4g}, {hi2:.4g}]")}
    # (P3) arrival: S(midpoint at t_f) >= NEAR_FRACTION S(0)
    need = NEAR_FRACTION * peak

    def near_at(k: int) -> np.ndarray:
        with np.errstate(invalid="ignore"):
            v = S.value(poses[:, k, 0], poses[:, k, 1])
        return np.isfinite(v) & (v >= need)

    near_tf, near_long = near_at(n_tf), near_at(poses.shape[1] - 1)
    frac = float(np.mean(near_tf))
    ok3 = frac >= ARRIVED_FRACTION
    c3 = {"passed": bool(ok3), "fraction": frac, "n": int(p0.shape[0]),
          "reason": f"{frac:.0%} of {p0.shape[0]} start poses end at t_f = {t_final:g} where S >= "
                    f"{NEAR_FRACTION:g} S(0) = {need:.4g} (needed {ARRIVED_FRACTION:.0%})"}
    conditions = {"positive_where_met": c1, "zero_crossing": c2, "arrival": c3}
    both = near_tf & near_long
    long_horizon = {"horizons": LONG_HORIZONS, "t_long": LONG_HORIZONS * t_final,
                    "near_at_tf": frac, "near_at_tf_and_long": float(np.mean(both)),
                    "still_near": float(both.sum() / near_tf.sum()) if near_tf.any() else None}
    rising = None
    if check_range is not None:
        a, b = float(check_range[0]), float(check_range[1])
        iv = rising_intervals(F, a, b)
        hit = np.asarray(_in_any(read, iv).any(axis=-1))             # (m, n_tf + 1)
        meets = np.asarray(hit.any(axis=1))
        rising = {"range": [a, b], "intervals": iv, "grid": SLOPE_GRID,
                  "max_slope": (float(np.max(F.derivative(np.linspace(a, b, SLOPE_GRID)))) if b > a else None),
                  "poses_meeting": float(np.mean(meets)), "time_share": float(np.mean(hit)),
                  "time_share_of_meeting": float(np.mean(hit[meets])) if meets.any() else 0.0,
                  "met_readings_in_intervals": bool(_in_any(met, iv).any())}
    settings = {"t_final": float(t_final), "dt": float(dt), "n_poses": int(p0.shape[0]), "s0_low": S0_LOW,
                "s0_high": S0_HIGH, "near_fraction": NEAR_FRACTION, "arrived_fraction": ARRIVED_FRACTION,
                "model": "two-sensor", "method": "euler"}
    return PaperEvidence(bool(ok1 and ok2 and ok3), conditions, s0, (lo_met, hi_met), long_horizon, rising,
                         settings)


def check_detail(check: dict) -> dict:
    """Per condition of a ``CheckReport.to_dict()``: passed (None if skipped), and the failed names."""
    conds = check.get("conditions", {})
    out = {name: (None if c.get("skipped") else bool(c.get("passed"))) for name, c in conds.items()}
    return {"passed": out, "failed": [n for n, v in out.items() if v is False]}


__all__ = ["ARRIVED_FRACTION", "CONDITIONS", "CRITERION_POSES", "LONG_HORIZONS", "NEAR_FRACTION",
           "S0_HIGH", "S0_LOW", "PaperEvidence", "check_detail", "evaluate", "rising_intervals",
           "sensor_readings"]
