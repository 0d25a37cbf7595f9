"""Basins of attraction by sampling: where do start poses from the paper's square end up?

Start poses are drawn as the paper draws them (section 2.2; :func:`bvtheory.sampling.sample_start_poses`:
positions uniform in a square around the source, headings within +-90 degrees of the source
direction), integrated as one batch, and each end state is put in one class:

========== ================================================================================
class      the end state at ``t_final``
========== ================================================================================
attractor  at rest on the attractor set (:func:`bvtheory.attractor`): within
           :data:`NEAR_DELTAS` sensor separations of it and moved less than
           :data:`STILL_PATH_DELTAS` separations during the last :data:`STILL_WINDOW` time units
left       farther than :data:`LEFT_FACTOR` x ``region`` from the source (outside the square of
           start positions, whose corners are at sqrt(2) ``region``)
elsewhere  at rest (same test as above), but not on the attractor
moving     none of these: still on its way, or circling
nonfinite  the integration left the finite numbers (reported, never a NaN in the table)
========== ================================================================================

The thresholds are in units of the sensor separation delta because the two-sensor vehicle
cannot resolve its position more finely than the distance between its own sensors.

The fractions come with Wilson 95% intervals, so two runs with different seeds can be compared.

The classes are decided by the dynamics, not by where the lines are drawn: for the linear
F = 3.5 - s the fractions do not move when t_final is halved or doubled or any threshold is
halved or doubled (the measurement and how to repeat it: ``benchmarks/README.md``, "Basins").

**The horizon.** A slower controller needs longer than a fixed horizon gives it, so by default
(``t_final=None``) the roll-outs run in chunks of :data:`DEFAULT_T_FINAL` until every pose has
settled or stopped approaching the rest set (at most :data:`MAX_T_FINAL`), and the result
reports the horizon used (``.t_final``, ``.horizon``). A fixed ``t_final`` runs every pose
exactly that long. Only the last :data:`STILL_WINDOW` time units of each roll-out are kept (the
classes need no more), in chunks of start poses, so memory does not grow with the horizon.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from ._repr import compact_repr
from ._validate import shown
from .files import jsonable
from .integrate import PAPER_DT, check_poses, n_steps_for, simulate
from .sampling import DEFAULT_HALF_WIDTH, sample_start_poses
from .vehicle import Vehicle

#: End-state classes, in table order.
CLASSES = ("attractor", "elsewhere", "left", "moving", "nonfinite")
#: Default end time. The paper's vehicle (inverse-square stimulus, F = 3.5 - s, delta = d = 0.2)
#: from 1000 start poses of the square |x|, |y| <= 5 settles (the "attractor" test below holds
#: from then on) after at most 11.6 time units (99% by 9.7; 6.5 from the corner (5, 5) facing
#: the source); F = 4 - s in the continuous model, the slowest case (speed ~ r^2 near the
#: source), by 15. 30 is twice the slowest: 600 Euler steps of the paper's dt. It is the first chunk of
#: the default horizon (``t_final=None``: chunks until settled, see MAX_T_FINAL), and the fixed horizon
#: of nothing else.
DEFAULT_T_FINAL = 30.0
#: With ``t_final=None`` (the default) the roll-outs run in chunks of DEFAULT_T_FINAL: after each,
#: the poses still "moving" (or "elsewhere": a slow vehicle moves less than STILL_PATH_DELTAS in the
#: window while still on its way) that came closer to the rest set during it (their distance fell below
#: PROGRESS_FACTOR times the distance a chunk before) run another chunk, until none does or the
#: horizon reaches MAX_T_FINAL (10 chunks, 6000 paper steps). Circling or receding poses stop at
#: once, so a vehicle that never settles costs one chunk, a slow one as many as it needs.
MAX_T_FINAL = 300.0
PROGRESS_FACTOR = 0.9
#: With sensor noise: poses of the last STILL_WINDOW that must all be near the rest set.
NOISY_WINDOW_SAMPLES = 5
#: Spawn key of the noise increments' stream, a child of the start poses' seed ("noise").
NOISE_STREAM = 0x6E6F697365
#: "Near the attractor": within this many sensor separations delta of the rest set.
NEAR_DELTAS = 1.0
#: "No longer moving": the midpoint's path over the last STILL_WINDOW time units is shorter than
#: this many sensor separations (mean speed < 0.125 delta per time unit at delta = 0.2: 1/25 of
#: the slowest start speed F(s_lo) of the paper's linear connections).
STILL_PATH_DELTAS = 0.25
#: Length (time units) of the final stretch over which "no longer moving" is judged: 40 paper steps.
STILL_WINDOW = 2.0
#: "Left": the final distance from the source exceeds this multiple of ``region``.
LEFT_FACTOR = 2.0
#: The roll-outs (noisy or not) run this many start poses at a time and keep of each only what the
#: classes need (the final pose and the last STILL_WINDOW of positions), so memory is O(n), not
#: O(n x steps): 4096 poses x 601 poses x 3 x 8 bytes = 59 MB per chunk at the default horizon
#: (with noise, plus 4096 x 600 x 2 x 8 bytes = 39 MB of increments). Every pose is integrated
#: independently and the noise increments are drawn pose after pose from one stream, so the
#: chunking does not change a bit.
POSE_CHUNK = 4096
#: Bytes :func:`basins` holds per start pose besides the roll-out of one chunk (start and final
#: poses, distances, labels, end times, the extension's indices): measured 182 with tracemalloc
#: (80 000 vs 40 000 poses, a fixed horizon), so 256 with room for the extensions.
BASIN_POSE_BYTES = 256
#: Normal quantile of the two-sided 95% Wilson interval.
Z95 = 1.959963984540054


def wilson_interval(count: int, n: int, z: float = Z95) -> tuple[float, float]:
    """Wilson score interval for a binomial proportion ``count / n`` (default 95%).

    Examples
    --------
    >>> lo, hi = wilson_interval(0, 100)
    >>> lo, round(hi, 4)
    (0.0, 0.037)
    """
    if n <= 0:
        raise ValueError(f"`n` must be >= 1, got {n}")
    p = count / n
    den = 1 + z * z / n
    centre = (p + z * z / (2 * n)) / den
    half = z / den * math.sqrt(p * (1 - p) / n + z * z / (4 * n * n))
    lo = 0.0 if count == 0 else max(0.0, centre - half)
    hi = 1.0 if count == n else min(1.0, centre + half)
    return lo, hi


def _exact_fractions(counts: dict[str, int], n: int) -> dict[str, float]:
    """counts / n, with the largest class nudged by at most a few ulps so that the values add up
    to exactly 1.0 both with ``sum`` (in class order) and with ``math.fsum``."""
    frac = {k: c / n for k, c in counts.items()}
    big = max(frac, key=lambda k: frac[k])
    for _ in range(8):
        total = sum(frac.values())
        if total == 1.0 and math.fsum(frac.values()) == 1.0:
            break
        frac[big] += 1.0 - total
    return frac


@dataclass(frozen=True, eq=False)
class Basins:
    """Result of :func:`basins`.

    Attributes
    ----------
    labels : ndarray of str, shape (n,)
        The class of each start pose (one of :data:`CLASSES`).
    poses0, final : ndarray, shape (n, 3)
        Start and end poses (NaN rows in ``final`` for non-finite runs).
    counts : dict class -> int
    fractions : dict class -> float
        Sum to exactly 1.
    intervals : dict class -> (lo, hi)
        Wilson 95% intervals of each fraction.
    distance : ndarray, shape (n,)
        Final distance of each midpoint from the attractor set (inf when there is none).
    attractor : Attractor
        The rest set used for the "attractor" class.
    t_final : float
        The horizon used: the longest roll-out (``t_end.max()``).
    t_end : ndarray, shape (n,)
        When each pose was classified (a multiple of the first chunk with ``t_final=None``).
    auto : bool
        True when the horizon was chosen by running until the poses settled (``t_final=None``).
    horizon : dict
        See :attr:`horizon`.
    """

    labels: np.ndarray
    poses0: np.ndarray
    final: np.ndarray
    distance: np.ndarray
    attractor: Any = field(repr=False)
    model: str = "two-sensor"
    method: str = "euler"
    dt: float = PAPER_DT
    t_final: float = DEFAULT_T_FINAL
    region: float = DEFAULT_HALF_WIDTH
    seed: Any = 0
    vehicle: Vehicle | None = field(default=None, repr=False)
    noise: Any = None
    t_end: np.ndarray | None = field(default=None, repr=False)
    auto: bool = False
    t_chunk: float = DEFAULT_T_FINAL

    __repr__ = compact_repr

    @property
    def horizon(self) -> dict:
        """How long the roll-outs ran: ``auto`` (chunks until settled) or fixed, the first chunk,
        the cap, how many poses needed more than the first chunk, the longest (``t_final``), and how
        many were still moving at the end."""
        t_end = self.t_end if self.t_end is not None else np.full(self.n, self.t_final)
        return {"auto": bool(self.auto), "t_chunk": float(self.t_chunk), "t_cap": MAX_T_FINAL if self.auto else
                self.t_final, "t_final": float(self.t_final),
                "extended": int(np.count_nonzero(t_end > self.t_chunk * (1 + 1e-12))),
                "still_moving": self.counts["moving"]}

    @property
    def n(self) -> int:
        return int(self.labels.size)

    @property
    def counts(self) -> dict[str, int]:
        return {c: int(np.count_nonzero(self.labels == c)) for c in CLASSES}

    @property
    def fractions(self) -> dict[str, float]:
        return _exact_fractions(self.counts, self.n)

    @property
    def intervals(self) -> dict[str, tuple[float, float]]:
        return {c: wilson_interval(k, self.n) for c, k in self.counts.items()}

    @property
    def thresholds(self) -> dict[str, float]:
        """The classification thresholds in absolute units for this vehicle."""
        delta = self.vehicle.delta if self.vehicle is not None else float("nan")
        return {"near_distance": NEAR_DELTAS * delta, "still_path": STILL_PATH_DELTAS * delta,
                "still_window": STILL_WINDOW, "left_distance": LEFT_FACTOR * self.region}

    def to_dict(self) -> dict:
        """JSON-safe: non-finite numbers become None."""
        att = self.attractor
        return {"n": self.n, "model": self.model, "method": self.method, "dt": self.dt,
                "t_final": self.t_final, "region": self.region, "horizon": self.horizon,
                "noise": None if self.noise is None else self.noise.to_dict(),
                "seed": self.seed if isinstance(self.seed, (int, type(None))) else repr(self.seed),
                "counts": self.counts, "fractions": self.fractions,
                "intervals": {k: list(v) for k, v in self.intervals.items()},
                "thresholds": jsonable(self.thresholds),
                "attractor": {"kind": att.kind, "s0": att.s0, "radius": att.radius, "reason": att.reason},
                "labels": self.labels.tolist(), "poses0": jsonable(self.poses0), "final": jsonable(self.final),
                "distance": jsonable(self.distance)}

    def plot(self, ax: Any = None, **kwargs: Any) -> Any:
        """Draw with :func:`bvtheory.plot.plot_basins`; returns the axes."""
        from .plot import plot_basins

        return plot_basins(self, ax=ax, **kwargs)

    def __str__(self) -> str:
        h = self.horizon
        how = (f" (until settled: {h['extended']} pose(s) ran past t = {h['t_chunk']:g}, {h['still_moving']} still "
               f"moving; cap {h['t_cap']:g})" if self.auto else " (fixed)")
        rows = [f"{self.n} start poses, {self.model} model, t_final = {self.t_final:g}{how}:"]
        for c in CLASSES:
            lo, hi = self.intervals[c]
            rows.append(f"  {c:<10} {self.counts[c]:>6}  {self.fractions[c]:7.1%}  (95%: {lo:.1%} - {hi:.1%})")
        return "\n".join(rows)


def _number(name: str, value: Any, *, positive: bool = True) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float, np.floating, np.integer)):
        raise TypeError(f"`{name}` must be a number, got {shown(value)}")
    v = float(value)
    if not math.isfinite(v) or (positive and v <= 0):
        raise ValueError(f"`{name}` must be a finite number > 0, got {shown(value)}")
    return v


def basins(vehicle: Vehicle, n: int = 1000, *, region: float = DEFAULT_HALF_WIDTH,
           t_final: float | None = None, seed: int | np.random.Generator | None = 0,
           model: str = "two-sensor", method: str = "euler", dt: float = PAPER_DT,
           poses0: Any = None, noise: Any = None, attractor: Any = None) -> Basins:
    """Classify the end states of ``n`` start poses from the paper's square (see the module doc).

    Parameters
    ----------
    vehicle : Vehicle
    n : int
        Number of start poses, >= 1 (ignored when ``poses0`` is given).
    region : float
        Half-width of the square of start positions around the source (the paper's square;
        :data:`bvtheory.sampling.DEFAULT_HALF_WIDTH`).
    t_final : float, optional
        End time, a multiple of ``dt``: every pose runs exactly this long. Default None: run in
        chunks of :data:`DEFAULT_T_FINAL` until every pose has settled (at rest, left, or no longer
        approaching the rest set) or :data:`MAX_T_FINAL` is reached; ``.t_final`` and
        ``.horizon`` report the horizon used.
    seed : int or numpy.random.Generator
        The only randomness: the start poses. Same seed, same poses, same labels.
    model, method, dt
        Passed to :func:`bvtheory.simulate`.
    poses0 : array_like, shape (m, 3), optional
        Start poses to use instead of sampling.
    noise : bvtheory.SensorNoise, optional
        Noisy sensor readings (Euler-Maruyama, two-sensor model; :mod:`bvtheory.noise`). The
        increments come from ``seed`` too (a child stream, so the start poses are the same as
        without noise). A noisy vehicle never stands still, so "at the attractor" then means: every
        one of :data:`NOISY_WINDOW_SAMPLES` poses spread over the last :data:`STILL_WINDOW` time
        units lies within ``NEAR_DELTAS * delta`` of the rest set; "stopped elsewhere" means a net
        displacement over that window below ``STILL_PATH_DELTAS * delta``.
    attractor : Attractor, optional
        ``bvtheory.attractor(vehicle, model)`` if the caller has it already (:func:`bvtheory.check`
        does); it is then not computed again.

    Returns
    -------
    Basins
        ``.fractions`` (summing to 1), ``.counts``, ``.intervals``, ``.labels`` (n,).

    Examples
    --------
    >>> import bvtheory as bv
    >>> veh = bv.Vehicle(bv.inverse_square(), bv.linear(s0=3.5), delta=0.2, d=0.02)
    >>> b = basins(veh, n=20, seed=1)
    >>> b.fractions["attractor"]
    1.0
    """
    from ._attractor import Attractor
    from ._attractor import attractor as find_attractor

    if not isinstance(vehicle, Vehicle):
        raise TypeError(f"`vehicle` must be a Vehicle, got {type(vehicle).__name__}")
    region = _number("region", region)
    dt = _number("dt", dt)
    auto = t_final is None
    t_final = DEFAULT_T_FINAL if t_final is None else _number("t_final", t_final)
    n_steps = n_steps_for(t_final, dt)
    if poses0 is None:
        if isinstance(n, bool) or not isinstance(n, (int, np.integer)) or n < 1:
            raise ValueError(f"`n` must be an integer >= 1, got {shown(n)}")
        check_basin_sizes(int(n), None if auto else t_final, dt, kernels=int(vehicle.connection.n_params),
                          noisy=noise is not None)
        poses0 = sample_start_poses(seed, int(n), half_width=region, source=vehicle.stimulus.source)
    else:
        poses0 = check_poses(poses0)[0]
        check_basin_sizes(poses0.shape[0], None if auto else t_final, dt, kernels=int(vehicle.connection.n_params),
                          noisy=noise is not None,
                          count="`poses0`")
    vehicle.stimulus.check_region(region)
    if attractor is None:
        att = find_attractor(vehicle, model)  # validates `model`
    elif isinstance(attractor, Attractor) and attractor.model == model:
        att = attractor
    else:
        raise ValueError(f"`attractor` must be the {shown(model)} Attractor of this vehicle, got {shown(attractor)}")
    noisy = noise is not None
    noise_seed = None
    if noisy:
        noise_seed = (int(seed.integers(2**63)) if isinstance(seed, np.random.Generator)
                      else np.random.SeedSequence([0 if seed is None else int(seed), NOISE_STREAM]))
    start = np.atleast_2d(np.asarray(poses0, float))

    win = max(1, min(n_steps, round(STILL_WINDOW / dt)))

    def one(p: np.ndarray, rng: Any) -> tuple[np.ndarray, np.ndarray]:
        traj = simulate(vehicle, p, t_final, model=model, method=method, dt=dt, on_nonfinite="flag", noise=noise,
                        seed=rng)
        poses = traj.poses if traj.batched else traj.poses[None]
        return poses[:, -win - 1:].copy(), np.asarray(traj.nonfinite_step).reshape(-1) >= 0

    def run(p: np.ndarray, chunk: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Labels, final poses and distances (:func:`_classify`) of a roll-out of the poses ``p``,
        classified chunk by chunk (only O(m) numbers are kept, never the m tails)."""
        # with noise, one stream per roll-out (extension ``chunk``) shared by its pose chunks in order:
        # the increments are (pose, step, sensor), drawn pose after pose, so the chunks draw exactly
        # the numbers the whole batch would
        rng = np.random.default_rng(noise_seed if chunk == 0 else _child_seed(noise_seed, chunk)) if noisy else None
        parts = [_classify(*one(p[i:i + POSE_CHUNK], rng), att, vehicle, region, noisy)
                 for i in range(0, p.shape[0], POSE_CHUNK)]
        return tuple(np.concatenate([part[k] for part in parts]) for k in range(3))  # type: ignore[return-value]

    p0 = start.copy()
    labels, final, dist = run(start, 0)
    t_end = np.full(p0.shape[0], t_final)
    if auto and att.kind != "none":
        # keep integrating the poses still on their way (closer to the rest set than a chunk ago); a
        # slow vehicle can also look "elsewhere" (moving less than STILL_PATH_DELTAS in the window)
        before = np.where(np.isfinite(dist), att.distance(np.nan_to_num(p0[:, :2])), np.inf)
        chunk = 0
        while t_end.max() + t_final <= MAX_T_FINAL * (1 + 1e-12):
            going = np.isin(labels, ("moving", "elsewhere")) & np.isfinite(dist) & (dist < before * PROGRESS_FACTOR)
            if not going.any():
                break
            chunk += 1
            idx = np.flatnonzero(going)
            lab, fin, dis = run(final[idx], chunk)
            before = np.full_like(dist, np.inf)
            before[idx] = dist[idx]
            labels[idx], final[idx], dist[idx] = lab, fin, dis
            t_end[idx] += t_final
    p0.setflags(write=False)
    final.setflags(write=False)
    labels.setflags(write=False)
    t_end.setflags(write=False)
    return Basins(labels, p0, final, dist, att, model, method, dt, float(t_end.max()), region, seed, vehicle, noise,
                  t_end, auto, t_final)


def check_basin_sizes(n: int, t_final: float | None = None, dt: float = PAPER_DT, *, kernels: int = 0,
                      noisy: bool = False, what: str = "basins", count: str = "`n`", horizon_fix: bool = True) -> None:
    """Refuse a sampled basin that would not fit in memory or time, before a pose is drawn.

    ``n`` start poses run ``t_final`` (None: chunks of :data:`DEFAULT_T_FINAL` up to
    :data:`MAX_T_FINAL`, so up to MAX_T_FINAL / dt steps each) with a connection of ``kernels``
    parameters; the limits are those of
    :func:`bvtheory.simulate` (:func:`bvtheory.integrate.check_sizes`): memory for ``n`` x
    :data:`BASIN_POSE_BYTES` plus one chunk's trajectory array, and work n x steps x (kernels + 1).
    ``what`` and ``count`` name the operation and its sample-count argument in the message;
    ``horizon_fix`` adds "or a fixed, shorter `t_final`" to the fix (where there is a ``t_final``).

    >>> check_basin_sizes(1000)     # fine
    >>> try:
    ...     check_basin_sizes(10**12)
    ... except ValueError as exc:
    ...     print(str(exc)[:63])
    basins: 1e+12 start poses x up to 6000 steps need arrays of 233
    """
    from ._resources import NOISE_BYTES, POSE_BYTES
    from .integrate import check_sizes

    horizon = MAX_T_FINAL if t_final is None else float(t_final)
    chunk = DEFAULT_T_FINAL if t_final is None else float(t_final)
    steps = max(1, round(horizon / dt))
    chunk_steps = max(1, round(chunk / dt))
    per_step = POSE_BYTES + (NOISE_BYTES if noisy else 0)
    array_bytes = float(n) * BASIN_POSE_BYTES + float(min(n, POSE_CHUNK)) * (chunk_steps + 1) * per_step
    check_sizes(what, f"{float(n):.3g} start poses x up to {steps} steps", kernels=int(kernels),
                array_bytes=array_bytes, vehicle_steps=float(n) * steps, array="arrays",
                fix=f"take fewer start poses ({count})" + (" or a fixed, shorter `t_final`"
                                                         if t_final is None and horizon_fix else ""))


def _child_seed(seed: Any, chunk: int) -> np.random.SeedSequence:
    """The noise stream of extension ``chunk`` (>= 1): a child of the first chunk's seed."""
    if isinstance(seed, np.random.SeedSequence):
        return np.random.SeedSequence(seed.entropy, spawn_key=(*seed.spawn_key, chunk))
    return np.random.SeedSequence([int(seed), NOISE_STREAM, chunk])


def _classify(poses: np.ndarray, nonfinite: np.ndarray, att: Any, vehicle: Vehicle, region: float,
              noisy: bool) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Labels (m,), final poses (m, 3) (NaN rows where non-finite) and distances to the rest set (m,)
    from the last STILL_WINDOW of the roll-outs, ``poses`` of shape (m, win + 1, 3) (the class table
    in the module docstring)."""
    final = poses[:, -1].copy()
    final[nonfinite] = np.nan
    tail = poses[:, :, :2]
    with np.errstate(invalid="ignore"):
        path = np.sum(np.hypot(*np.moveaxis(np.diff(tail, axis=1), -1, 0)), axis=1)
        dist = np.where(nonfinite, np.inf, att.distance(np.nan_to_num(final[:, :2])))
        r = np.hypot(final[:, 0] - vehicle.stimulus.source[0], final[:, 1] - vehicle.stimulus.source[1])
    still = path < STILL_PATH_DELTAS * vehicle.delta
    near = dist < NEAR_DELTAS * vehicle.delta
    if noisy:
        idx = np.linspace(0, tail.shape[1] - 1, NOISY_WINDOW_SAMPLES).round().astype(int)
        pts = np.nan_to_num(tail[:, idx].reshape(-1, 2))
        worst = att.distance(pts).reshape(tail.shape[0], -1).max(axis=1)
        near = ~nonfinite & (worst < NEAR_DELTAS * vehicle.delta)
        with np.errstate(invalid="ignore"):
            net = np.hypot(*(tail[:, -1] - tail[:, 0]).T)
        still = near | (net < STILL_PATH_DELTAS * vehicle.delta)
    labels = np.full(poses.shape[0], "moving", dtype="<U9")
    labels[still & ~near] = "elsewhere"
    labels[r > LEFT_FACTOR * region] = "left"
    labels[still & near] = "attractor"
    labels[nonfinite] = "nonfinite"
    return labels, final, dist
