r"""The proved stability map: the basin proof of F = s0 - s over a grid of (delta/d, s0).

:func:`proved_stability_map` proves, for every point of a grid of sensor-separation ratios
delta/d (wheelbase ``d`` fixed, delta = ratio x d) and zero crossings s0 of the linear connection
F(s) = s0 - s, the basin question :func:`bvtheory.check` asks: does at least the fraction
``decide`` (0.9) of the paper's start set come to rest? Each point is one
``bv.prove_basin(vehicle, decide=decide)``; its answer is

* **pass**: proved reach >= decide (at least that fraction provably comes to rest);
* **fail**: proved 1 - leave < decide (more than 1 - decide provably leaves);
* **neither**: the prover could not settle it within its budget (``stop`` says why).

Beside it, per point, what the closed-form local analysis of :mod:`bvtheory.stability` says
(``bv.local_stability``, the two-sensor model the proof is about and the continuous model eq. 1),
and whether the two-sensor vehicle has a rest circle at all. For F = s0 - s and a radial
stimulus these local conditions are known in closed form (module docstring of
:mod:`bvtheory.stability`):

* the two-sensor vehicle rests where both sensors read s0 facing the source, at distance
  sqrt(R^2 - delta^2/4) from it, S(R) = s0: a rest circle exists iff **s0 < S(delta/2)** (S at
  distance delta/2 from the source), and it is then locally attracting (F'(s0) = -1 < 0: both
  normal eigenvalues negative);
* the continuous model's rest circle attracts for every s0 < S(source) (F'(s0) < 0); at the
  source itself (s0 = S(source)) it converges iff **delta/d > 1/2** (q = 2 delta/d > 1; the
  heading error scales like r^(q - 1)), the threshold that also governs a rest circle close to
  the source.

The local verdicts say nothing about how large the basin is; the map shows where the two differ.

The points run through :mod:`bvtheory.parallel`, the executor the learning grid uses: in this
process, in ``n_jobs`` local worker processes, or on a Dask cluster (``scheduler``), with the same
result (every point's proof is a deterministic function of its vehicle; only ``seconds`` depend
on the run).
"""

from __future__ import annotations

import hashlib
import json
import math
import time
import warnings
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from ._repr import compact_repr
from ._validate import shown
from .files import jsonable
from .stimulus import Stimulus
from .vehicle import DEFAULT_D

#: The answers of one point, in the order of :attr:`StabilityMap.counts`.
ANSWERS = ("pass", "fail", "neither")
#: The basin question bv.check asks: at least this fraction of the start set comes to rest.
DEFAULT_DECIDE = 0.9
#: Most points of one map (about a second each on one core; a larger map: split it, or send the
#: parts to a cluster one after the other).
MAX_POINTS = 100_000
#: Options of :func:`bvtheory.prove_basin` a map passes on to every point's proof.
PROOF_OPTIONS = ("half_width", "heading_spread", "resolution", "t_max", "dt", "r_max", "max_growth",
                 "refine", "tolerance", "max_cells", "max_depth", "backend")
#: Version of :meth:`StabilityMap.to_dict`'s layout.
MAP_FORMAT = 1


@dataclass(frozen=True, eq=False)
class StabilityMap:
    """Result of :func:`proved_stability_map`: one proved basin answer per (s0, delta/d).

    Every array has the shape ``(len(s0_values), len(ratio_values))``: row i is s0_values[i],
    column j is ratio_values[j].

    Attributes
    ----------
    stimulus : Stimulus
    s0_values, ratio_values : ndarray
        The grid: zero crossings s0 of F(s) = s0 - s, and delta/d (delta = ratio x d).
    d : float
        The wheelbase (length units).
    decide : float
        The question: reach >= decide (pass) or 1 - leave < decide (fail).
    reach, leave, unresolved : ndarray of float
        The proved start-set fractions (sum 1 at each point).
    answer : ndarray of str
        "pass", "fail" or "neither".
    local, local_continuous : ndarray of str
        ``bv.local_stability(vehicle, model).verdict`` for the two-sensor model (the one proved)
        and the continuous model: converges / oscillates / escapes / undetermined.
    rest_circle : ndarray of bool
        The two-sensor vehicle has a rest circle facing the source.
    rest_radius : ndarray of float
        Its radius (NaN without one).
    target : ndarray of bool
        The prover proved a trapping neighbourhood of the rest point (reach is possible at all).
    stop : ndarray of str
        Why the point's proof stopped (``BasinProof.stats["stop"]``).
    cells : ndarray of int
        Cells the point's proof pushed.
    seconds : ndarray of float
        Wall seconds of the point (attractor, local analysis and proof), in its worker.
    wall_seconds : float
        The whole map, in this process.
    workers : int or None
        Local worker processes (None: a Dask scheduler ran it).
    scheduler : str or None
    options : dict
        The options every proof got (beside ``decide``).
    """

    stimulus: Stimulus = field(repr=False)
    s0_values: np.ndarray
    ratio_values: np.ndarray
    d: float
    decide: float
    reach: np.ndarray
    leave: np.ndarray
    unresolved: np.ndarray
    answer: np.ndarray
    local: np.ndarray
    local_continuous: np.ndarray
    rest_circle: np.ndarray
    rest_radius: np.ndarray
    target: np.ndarray
    stop: np.ndarray = field(repr=False)
    cells: np.ndarray = field(repr=False)
    seconds: np.ndarray
    wall_seconds: float
    workers: int | None
    scheduler: str | None = None
    options: dict = field(default_factory=dict)

    __repr__ = compact_repr

    @property
    def shape(self) -> tuple[int, int]:
        """(len(s0_values), len(ratio_values))."""
        return (len(self.s0_values), len(self.ratio_values))

    @property
    def counts(self) -> dict[str, int]:
        """How many points answer pass / fail / neither, and how many have no rest circle."""
        out = {a: int(np.sum(self.answer == a)) for a in ANSWERS}
        out["no rest circle"] = int(np.sum(~self.rest_circle))
        return out

    def vehicle(self, i: int, j: int) -> Any:
        """The vehicle of point (s0_values[i], ratio_values[j]): ``bv.prove_basin(m.vehicle(i, j),
        decide=m.decide, **m.options)`` proves it again (the same answer)."""
        return _vehicle(self.stimulus, float(self.s0_values[i]), float(self.ratio_values[j]), self.d)

    def rest_boundary(self, ratios: Any = None) -> np.ndarray:
        """S(delta/2) for delta = ratio x d (default: 200 ratios over the map's range): the two-sensor
        vehicle has a rest circle iff s0 < S(delta/2) (the module docstring)."""
        if ratios is None:
            lo, hi = float(self.ratio_values[0]), float(self.ratio_values[-1])
            ratios = np.geomspace(lo, hi, 200) if lo > 0 else np.linspace(lo, hi, 200)
        return rest_boundary(self.stimulus, np.asarray(ratios, float) * self.d)

    def plot(self, ax: Any = None, **kwargs: Any) -> Any:
        """:func:`bvtheory.plot.plot_stability_map`."""
        from .plot import plot_stability_map

        return plot_stability_map(self, ax=ax, **kwargs)

    def to_dict(self) -> dict:
        """JSON-safe: the grid, every per-point array as nested lists (NaN as None), the timing."""
        arrays = {k: getattr(self, k).tolist() for k in ("reach", "leave", "unresolved", "answer", "local",
                                                          "local_continuous", "rest_circle", "rest_radius",
                                                          "target", "stop", "cells", "seconds")}
        return jsonable({"format": MAP_FORMAT, "stimulus": self.stimulus.to_dict(), "connection": "F(s) = s0 - s",
                         "s0_values": self.s0_values.tolist(), "ratio_values": self.ratio_values.tolist(),
                         "d": self.d, "decide": self.decide, "options": dict(self.options), "counts": self.counts,
                         **arrays, "wall_seconds": self.wall_seconds, "workers": self.workers,
                         "scheduler": self.scheduler})

    @classmethod
    def from_dict(cls, data: dict) -> StabilityMap:
        """The map of :meth:`to_dict`'s output (e.g. a map computed on a cluster, saved as JSON)."""
        if not isinstance(data, dict) or data.get("format") != MAP_FORMAT:
            raise ValueError(f"stability map data must be a dict of format {MAP_FORMAT} (StabilityMap.to_dict), "
                             f"got {shown(data)}")

        def a(key: str, dtype: Any) -> np.ndarray:
            v = np.array(data[key], dtype=object)
            return np.where(v == None, np.nan, v).astype(dtype) if dtype is float else v.astype(dtype)  # noqa: E711

        return cls(Stimulus.from_dict(data["stimulus"]), a("s0_values", float), a("ratio_values", float),
                   float(data["d"]), float(data["decide"]), a("reach", float), a("leave", float),
                   a("unresolved", float), a("answer", str), a("local", str), a("local_continuous", str),
                   a("rest_circle", bool), a("rest_radius", float), a("target", bool), a("stop", str),
                   a("cells", np.int64), a("seconds", float), float(data["wall_seconds"]), data["workers"],
                   data["scheduler"], dict(data["options"]))


def rest_boundary(stimulus: Stimulus, delta: Any) -> np.ndarray:
    """S at distance delta/2 from the source, for each delta (a radial stimulus): the largest s0 for
    which F = s0 - s gives the two-sensor vehicle a rest circle (both sensors on S = s0 facing the
    source need a level circle of radius > delta/2)."""
    delta = np.asarray(delta, float)
    xs, ys = stimulus.source
    return np.asarray(stimulus.value(xs + delta / 2.0, np.full_like(delta, ys)), float)


def _vehicle(stimulus: Stimulus, s0: float, ratio: float, d: float) -> Any:
    from .connection import linear
    from .vehicle import Vehicle

    return Vehicle(stimulus, linear(s0=s0), delta=ratio * d, d=d)


_STIMULI: dict[str, Stimulus] = {}


def _stimulus(spec: dict) -> Stimulus:
    """The stimulus of ``spec``, built once per process (its compiled programs are then reused)."""
    key = json.dumps(spec, sort_keys=True)
    if key not in _STIMULI:
        _STIMULI[key] = Stimulus.from_dict(spec)
    return _STIMULI[key]


def prove_point(spec: dict, s0: float, ratio: float, d: float, decide: float, options: dict,
                index: tuple[int, int]) -> dict:
    """One point of the map (a task of :mod:`bvtheory.parallel`: module level, picklable arguments
    and result): the two-sensor attractor, both local verdicts and the basin proof of
    F = s0 - s, delta = ratio x d."""
    from ._attractor import attractor
    from .proofs import prove_basin
    from .stability import local_stability

    t0 = time.perf_counter()
    veh = _vehicle(_stimulus(spec), s0, ratio, d)
    try:
        att = attractor(veh, "two-sensor")
        rest = att.kind == "curve" and att.radius is not None
        local = local_stability(veh, "two-sensor", attractor=att).verdict
        local_c = local_stability(veh, "continuous").verdict
        with warnings.catch_warnings():  # the interval backend's unbounded ends (overflow to inf) are expected
            warnings.simplefilter("ignore", RuntimeWarning)
            pr = prove_basin(veh, decide=decide, attractor=att, **options)
    except (ValueError, TypeError) as exc:
        msg = f"the point s0 = {s0:g}, delta/d = {ratio:g}: {exc}"
        try:
            named = type(exc)(msg)
        except Exception:  # an exception type with another constructor: its kind is kept by ValueError's
            named = ValueError(msg) if isinstance(exc, ValueError) else TypeError(msg)
        raise named from None
    answer = "pass" if pr.reach >= decide else "fail" if 1.0 - pr.leave < decide else "neither"
    return {"index": tuple(index), "reach": float(pr.reach), "leave": float(pr.leave),
            "unresolved": float(pr.unresolved), "answer": answer, "local": local, "local_continuous": local_c,
            "rest_circle": bool(rest), "rest_radius": math.nan if att.radius is None or not rest else float(att.radius),
            "target": pr.target is not None, "stop": str(pr.stats.get("stop", "")),
            "cells": int(pr.stats.get("pushed", len(pr.label))), "seconds": time.perf_counter() - t0}


def _grid(name: str, values: Any, positive: bool) -> np.ndarray:
    try:
        v = np.asarray(values, dtype=float)
    except (TypeError, ValueError):
        raise ValueError(f"`{name}` must be a 1-D sequence of numbers, got {shown(values)}") from None
    if v.ndim != 1 or v.size < 1:
        raise ValueError(f"`{name}` must be a non-empty 1-D sequence of numbers, got shape {v.shape}")
    if not np.all(np.isfinite(v)):
        raise ValueError(f"`{name}` must be finite, got {shown(values)}")
    if positive and np.any(v <= 0):
        raise ValueError(f"`{name}` must be > 0 (delta/d of a vehicle), got {shown(values)}")
    if v.size > 1 and np.any(np.diff(v) <= 0):
        raise ValueError(f"`{name}` must be strictly increasing, got {shown(values)}; sort them and drop repeats")
    return v


def proved_stability_map(stimulus: Stimulus, s0_values: Sequence[float], ratio_values: Sequence[float], *,
                         d: float = DEFAULT_D, decide: float = DEFAULT_DECIDE, n_jobs: int = 1,
                         scheduler: str | None = None, progress: bool = True, **options: Any) -> StabilityMap:
    """Prove the basin of F(s) = s0 - s for every (delta/d, s0) of a grid: ``bv.proved_stability_map``.

    Parameters
    ----------
    stimulus : Stimulus
        A radial stimulus (the proofs run on the exact (r, alpha) map).
    s0_values : sequence of float
        Zero crossings s0 of F (rows of the map), strictly increasing. s0 >= S(delta/2) gives no rest
        circle: such points are proved "fail" where the prover shows enough leaving, else "neither".
    ratio_values : sequence of float
        delta/d (columns), > 0, strictly increasing.
    d : float
        Wheelbase; delta = ratio x d. Default bvtheory's DEFAULT_D (0.05).
    decide : float
        The question, 0 < decide < 1: pass iff reach >= decide is proved, fail iff 1 - leave < decide
        (default 0.9, bv.check's).
    n_jobs : int
        Local worker processes (joblib's loky; 1: in this process), at most one per point and per
        CPU; each worker computes in CPUs / workers threads (``BVTHEORY_THREADS`` overrides).
    scheduler : str, optional
        A Dask distributed scheduler's address: the points go there, ``n_jobs`` is ignored.
    progress : bool
        A tqdm bar over the points on stderr (with the answers so far).
    **options
        Passed to every :func:`bvtheory.prove_basin`: ``half_width``, ``heading_spread``,
        ``resolution``, ``t_max``, ``dt``, ``r_max``, ``max_growth``, ``refine``, ``tolerance``,
        ``max_cells``, ``max_depth``, ``backend``.

    Returns
    -------
    StabilityMap
        Per point: reach, leave, unresolved, the answer (pass / fail / neither), both local
        verdicts, whether there is a rest circle, the proof's stop reason and its seconds.

    Raises
    ------
    TypeError, ValueError
        A bad argument, named; an error of one point's proof names the point.

    Examples
    --------
    >>> import bvtheory as bv
    >>> m = bv.proved_stability_map(bv.inverse_square(), [3.0], [4.0], d=0.2, progress=False)
    >>> m.answer.tolist(), m.local.tolist(), bool(m.rest_circle[0, 0])
    ([['pass']], [['converges']], True)
    """
    from .parallel import check_jobs, check_scheduler, run_unordered, worker_count
    from .threads import available_cpus

    if not isinstance(stimulus, Stimulus):
        raise TypeError(f"`stimulus` must be a Stimulus (e.g. bv.inverse_square()), got {type(stimulus).__name__}")
    if not stimulus.is_radial:
        raise ValueError("`stimulus` must be radial: the map proves on the exact (r, alpha) map of a radial "
                         "stimulus; for another one prove single vehicles with bv.prove_basin (the pose form)")
    s0 = _grid("s0_values", s0_values, positive=False)
    ratios = _grid("ratio_values", ratio_values, positive=True)
    if isinstance(d, bool) or not isinstance(d, (int, float)) or not (math.isfinite(d) and d > 0):
        raise ValueError(f"`d` must be a finite number > 0 (the wheelbase), got {shown(d)}")
    if isinstance(decide, bool) or not isinstance(decide, (int, float)) or not 0.0 < decide < 1.0:
        raise ValueError(f"`decide` must be a number in (0, 1) (the fraction that must come to rest, 0.9 "
                         f"for bv.check's question), got {shown(decide)}")
    check_jobs(n_jobs)
    check_scheduler(scheduler)
    unknown = sorted(set(options) - set(PROOF_OPTIONS))
    if unknown:
        raise TypeError(f"{', '.join(f'`{k}`' for k in unknown)}: not an option of the map; it passes on to "
                        f"bv.prove_basin only {', '.join(PROOF_OPTIONS)}")
    n = s0.size * ratios.size
    if n > MAX_POINTS:
        raise ValueError(f"the map has {s0.size} x {ratios.size} = {n} points, more than {MAX_POINTS}; "
                         "split it into smaller maps")
    spec = stimulus.to_dict()
    tasks = [(spec, float(s0[i]), float(ratios[j]), float(d), float(decide), dict(options), (i, j))
             for i in range(s0.size) for j in range(ratios.size)]
    digest = hashlib.sha256(json.dumps([spec, s0.tolist(), ratios.tolist(), float(d), float(decide),
                                        repr(sorted(options.items()))], sort_keys=True).encode()).hexdigest()[:12]
    workers = worker_count(n_jobs, n)
    from tqdm.auto import tqdm

    t0 = time.perf_counter()
    found: dict[tuple[int, int], dict] = {}
    done = {a: 0 for a in ANSWERS}
    with tqdm(total=n, desc="stability map", unit="point", disable=not progress, dynamic_ncols=True) as bar:
        results = run_unordered(prove_point, tasks, n_jobs=workers, scheduler=scheduler,
                                keys=[f"bvtheory-map-{digest}-{i}-{j}" for *_, (i, j) in tasks],
                                worker_threads=max(1, available_cpus() // workers))
        for res in results:
            found[tuple(res["index"])] = res
            done[res["answer"]] += 1
            bar.set_postfix(done, refresh=False)
            bar.update(1)
    wall = time.perf_counter() - t0

    def arr(key: str, dtype: Any) -> np.ndarray:
        out = np.empty(s0.size * ratios.size, dtype=dtype)
        for k, (*_, ij) in enumerate(tasks):
            out[k] = found[ij][key]
        return out.reshape(s0.size, ratios.size)

    return StabilityMap(stimulus, s0, ratios, float(d), float(decide), arr("reach", float), arr("leave", float),
                        arr("unresolved", float), arr("answer", object).astype(str), arr("local", object).astype(str),
                        arr("local_continuous", object).astype(str), arr("rest_circle", bool),
                        arr("rest_radius", float), arr("target", bool), arr("stop", object).astype(str),
                        arr("cells", np.int64), arr("seconds", float), wall,
                        None if scheduler else workers, scheduler, dict(options))
