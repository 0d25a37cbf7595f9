"""One learning trial of the paper's grid: random initial F, hill climbing, then ``bv.check``.

A trial is named by (stimulus, reward, trial index) and a :class:`~learn.config.LearnConfig`;
everything random in it comes from ``np.random.SeedSequence(cfg.base_seed,
spawn_key=(stimulus index, reward, trial))`` (see ``REASONS["base_seed"]``), split into three
independent streams: the initial weights, the learner's start poses and the check's basin
sample. So a trial is reproducible bit for bit on its own (``bvlearn train --seed K`` repeats
trial K of the grid), whatever else runs, in whatever order, in whichever process.

Examples
--------
>>> cfg = LearnConfig(t_final=2.0, n_rollouts=2, iterations=2, basin_samples=0)
>>> seeds = trial_seeds(cfg, "inverse-square", 1, 0)
>>> seeds.spawn_key
(0, 1, 0)
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np

from bvtheory.connection import Connection
from bvtheory.files import jsonable
from bvtheory.rollout import shown
from bvtheory.vehicle import Vehicle

from .config import PAPER_STIMULI as PAPER_STIMULI  # re-exported (defined here before)
from .config import REASONS, LearnConfig, paper_stimulus, stimulus_index
from .digests import code_version
from .figures import cell_figure
from .learners import get_learner, initial_connection
from .problem import LearningError, LearnProblem, LearnResult
from .rewards import get_reward

#: Version of the trial JSON layout (bump when a field changes meaning). 2: the paper's
#: criterion, the long-horizon evidence, the check's per-condition detail and the repair.
TRIAL_FORMAT = 2


def _trial_index(trial: Any) -> int:
    if isinstance(trial, bool) or not isinstance(trial, (int, np.integer)) or trial < 0:
        raise ValueError(f"`trial` must be an integer >= 0, got {shown(trial)}")
    return int(trial)


def trial_seeds(cfg: LearnConfig, stimulus: str, reward: int | str, trial: int) -> np.random.SeedSequence:
    """The trial's root ``SeedSequence(cfg.base_seed, spawn_key=(stimulus index, reward, trial))``."""
    return np.random.SeedSequence(cfg.base_seed, spawn_key=(stimulus_index(stimulus),
                                                             get_reward(reward).number,
                                                             _trial_index(trial)))


def check_vehicle(vehicle: Vehicle, cfg: LearnConfig, seed: int) -> Any:
    """``bv.check`` of a learned vehicle with the trial's settings (the success criterion)."""
    from bvtheory.checks import check

    return check(vehicle, basin_samples=cfg.basin_samples, seed=seed,
                    region_half_width=cfg.half_width)


@dataclass(frozen=True)
class TrialResult:
    """One finished trial: what was learned, how, and the verdict of ``bv.check``.

    Attributes
    ----------
    stimulus : str
    reward : int
    trial : int
    config : LearnConfig
    initial : Connection
        The random initial network.
    learned : Connection
        The learned network (same centres and width).
    result : LearnResult
    check : dict
        ``CheckReport.to_dict()`` of the learned vehicle.
    seed : dict
        base_seed, spawn_key and the check's basin seed.
    wall_seconds : float
        Learning + check time (+ the paper's criterion and the repair).
    paper : dict or None
        :func:`paper_verdicts`: "paper_criterion" (:mod:`learn.paper_criterion`), "long_horizon",
        "check_detail" (per condition, with how much a failed (iii) matters).
    repair : dict or None
        :meth:`bvtheory.Repair.to_dict` of the learned vehicle if it fails the check (else None).
    timing : dict or None
        Seconds per part, ``{"parts": {part: {"wall", "cpu"}}, "wall"}`` (:data:`TIMED_PARTS`; the
        proofs' CPU is inside their part's): different on every run, so no digest uses it.
    """

    stimulus: str
    reward: int
    trial: int
    config: LearnConfig
    initial: Connection
    learned: Connection
    result: LearnResult
    check: dict
    seed: dict
    wall_seconds: float
    paper: dict | None = None
    repair: dict | None = None
    timing: dict | None = None

    @property
    def learning_error(self) -> str | None:
        """Why learning stopped early (a non-finite return or weight, a zero first gradient), or None."""
        err = self.result.extra.get("error")
        return None if err is None else str(err)

    @property
    def passed(self) -> bool:
        """The check's verdict; a trial whose learning stopped early fails whatever the check says."""
        return bool(self.check["passed"]) and self.learning_error is None

    @property
    def reasons(self) -> list[str]:
        """The check's reasons, after the learning error if there was one."""
        first = [f"learning stopped early: {self.learning_error}"] if self.learning_error else []
        return first + [str(r) for r in self.check.get("reasons", [])]

    @property
    def s0(self) -> float | None:
        """The learned F's zero crossing (None if it has none in the checked range)."""
        s0 = self.check.get("s0")
        return None if s0 is None else float(s0)

    @property
    def vehicle(self) -> Vehicle:
        """The learned vehicle."""
        return Vehicle(paper_stimulus(self.stimulus), self.learned, self.config.delta, self.config.d)

    def to_dict(self) -> dict:
        """The trial JSON of ``DIR/<stimulus>/reward-<r>/trial-<k>.json`` (JSON-safe)."""
        return {
            "format": TRIAL_FORMAT,
            "stimulus": self.stimulus,
            "reward": self.reward,
            "reward_name": get_reward(self.reward).name,
            "trial": self.trial,
            "config_digest": self.config.digest,
            "seed": self.seed,
            "connection": self.learned.to_dict(),
            "initial_connection": self.initial.to_dict(),
            "vehicle": {"delta": self.config.delta, "d": self.config.d},
            "returns": jsonable(self.result.returns),
            "weights_history": jsonable(self.result.history),
            "learner": self.result.learner,
            "a0": jsonable(self.result.a0),
            "n_rollouts": self.result.n_rollouts,
            "passed": self.passed,
            "s0": self.s0,
            "reasons": self.reasons,
            "learning_error": self.learning_error,
            "check": self.check,
            "verdicts": {"paper_criterion": None if self.paper is None else self.paper["paper_criterion"]["passed"],
                         "check": self.passed,
                         "repaired": self.passed or bool(self.repair is not None and self.repair["passed"])},
            "paper_criterion": None if self.paper is None else self.paper["paper_criterion"],
            "long_horizon": None if self.paper is None else self.paper["long_horizon"],
            "check_detail": None if self.paper is None else self.paper["check_detail"],
            "repair": self.repair,
            "code": code_version(),
            "wall_seconds": self.wall_seconds,
            "timing": self.timing,
        }

    def plot(self, path: Any = None) -> Any:
        """The trial's figure (trajectories, F(s), returns); see :func:`learn.figures.cell_figure`."""
        return cell_figure([self.to_dict()], path)

    def _return_text(self) -> str:
        r = self.result.returns
        return f"{r[0]:.4g} -> {r[-1]:.4g}" if r.size else "not estimated"

    def __str__(self) -> str:
        verdict = "PASSED" if self.passed else "FAILED"
        peak = f"S(0) = {paper_stimulus(self.stimulus).peak:g}"
        s0 = (f"no s0 (F does not cross zero in the checked range; {peak})" if self.s0 is None
              else f"s0 = {self.s0:.3f} of {peak}")
        lines = [f"{self.stimulus}, reward {self.reward} ({get_reward(self.reward).name}), trial "
                 f"{self.trial}: {verdict}, {s0}",
                 f"  return {self._return_text()} in "
                 f"{self.result.returns.size} iterations, {self.result.n_rollouts} roll-outs, "
                 f"{self.wall_seconds:.1f} s",
                 f"  weights {np.array2string(self.learned.params, precision=3)}"]
        lines += [f"  - {r}" for r in self.reasons]
        return "\n".join(lines)


def paper_verdicts(vehicle: Vehicle, cfg: LearnConfig, seed: int, report: Any) -> dict:
    """The paper's criterion, the long-horizon evidence and the check's per-condition detail.

    The start poses are :data:`learn.paper_criterion.CRITERION_POSES` poses of the paper's sampler
    with the check's basin seed (the check's own basin poses when it samples that many); the
    horizon is the training horizon ``cfg.t_final``. For a failed (iii) ``check_detail["rising"]``
    says where F' > 0 in the check's range and which start poses meet those readings.
    """
    from bvtheory.sampling import sample_start_poses

    from .paper_criterion import CRITERION_POSES, check_detail, evaluate

    rep = report.to_dict()
    S = vehicle.stimulus
    poses0 = sample_start_poses(seed, CRITERION_POSES, half_width=cfg.half_width, source=S.source)
    s_lo = rep.get("s_lo")
    hi = rep.get("s0") if rep.get("s0") is not None else rep.get("s_top")
    rng = (s_lo, hi) if s_lo is not None and hi is not None and hi > s_lo else None
    ev = evaluate(vehicle, poses0, cfg.t_final, dt=cfg.dt, check_range=rng)
    detail = check_detail(rep)
    detail["rising"] = ev.rising if detail["passed"].get("monotonicity") is False else None
    return {"paper_criterion": {k: v for k, v in ev.to_dict().items() if k not in ("long_horizon", "rising")},
            "long_horizon": ev.long_horizon, "check_detail": detail, "readings_met": list(ev.readings)}


def learn_trial(stimulus: str, reward: int | str, trial: int, cfg: LearnConfig, *,
                progress: Callable[[int, float], None] | None = None) -> tuple[LearnProblem, Connection, LearnResult]:
    """The learning part of :func:`run_trial` alone: (problem, initial F, learner's result).

    The initial weights and the learner's start poses come from the first two of the trial's
    three seed streams (:func:`trial_seeds`), a noisy problem's increments from a fourth. A
    learner that stops early on a non-finite value returns its last finite weights (the trial
    then counts as failed). Everything here is portable bit for bit for the paper's learner
    ("fd") on the RBF family without noise (docs/learning.md, "What is portable bit for bit").
    """
    reward_n = get_reward(reward).number
    trial = _trial_index(trial)
    root = trial_seeds(cfg, stimulus, reward_n, trial)
    init_ss, learn_ss, _ = root.spawn(3)
    S = paper_stimulus(stimulus)
    F0 = initial_connection(cfg, S, np.random.default_rng(init_ss))  # cfg.family; RBF: U(init_low, init_high)
    problem = LearnProblem(Vehicle(S, F0, cfg.delta, cfg.d), reward_n)   # the learner changes only F's parameters
    if cfg.noise > 0:  # training under sensor noise: its own stream, after the three above
        from bvtheory.noise import SensorNoise

        from .noisy import NoisyLearnProblem

        problem = NoisyLearnProblem(problem.vehicle, reward_n, noise=SensorNoise(cfg.noise),
                                    noise_rng=np.random.default_rng(root.spawn(1)[0]))
    try:
        result = get_learner(cfg.learner)(problem, cfg, np.random.default_rng(learn_ss), progress)
    except LearningError as exc:
        if exc.partial is None:
            raise
        result = exc.partial   # the last finite weights: checked by run_trial, the trial counts as failed
    return problem, F0, result


def run_trial(stimulus: str, reward: int | str, trial: int, cfg: LearnConfig, *,
              progress: Callable[[int, float], None] | None = None) -> TrialResult:
    """Learn F for one (stimulus, reward, trial) and check the learned vehicle.

    Parameters
    ----------
    stimulus : {"inverse-square", "inverse-distance"}
        Built with the paper's g0 = 4, eta = 0.25.
    reward : int or str
        1-4 or a reward name (:data:`learn.rewards.REWARDS`).
    trial : int
        Trial index >= 0 (part of the seed).
    cfg : LearnConfig
    progress : callable(k, R), optional
        Passed to the learner, called after every iteration.

    Returns
    -------
    TrialResult
        Initial weights U(init_low, init_high) on ``n_kernels`` centres equidistant on
        [0, S(source)], the learner ``cfg.learner``'s result, ``bv.check`` of the learned
        vehicle with ``basin_samples=cfg.basin_samples``, ``region_half_width=cfg.half_width``,
        the paper's criterion beside it (:func:`paper_verdicts`) and, for a failed trial, the
        repaired F (:func:`bvtheory.repair` fitted on the readings met, checked with the same
        basin seed).
    """
    if not isinstance(cfg, LearnConfig):
        raise TypeError(f"`cfg` must be a LearnConfig, got {type(cfg).__name__}")
    t0 = time.perf_counter()
    clock = _Clock()
    reward_n = get_reward(reward).number
    trial = _trial_index(trial)
    root = trial_seeds(cfg, stimulus, reward_n, trial)
    with clock("learning"):
        problem, F0, result = learn_trial(stimulus, reward_n, trial, cfg, progress=progress)
    F = result.connection if result.connection is not None else F0.with_params(result.weights.tolist())
    if result.initial is not None:   # a learner of another family (PPO's MLP) starts from its own F
        F0 = result.initial
    check_seed = int(root.spawn(3)[2].generate_state(1)[0])
    vehicle = problem.vehicle.with_connection(F)
    with clock("check"):
        report = check_vehicle(vehicle, cfg, check_seed)
        checked = report.to_dict()
    clock.part("proof", _proof_seconds(checked.get("conditions", {}).get("basin")))
    with clock("paper_criterion"):
        paper = paper_verdicts(vehicle, cfg, check_seed, report)
    fixed = None
    if not (report.passed and result.extra.get("error") is None):
        from bvtheory import repair

        with clock("repair"):
            fixed = repair(vehicle, readings=paper["readings_met"], region_half_width=cfg.half_width,
                           basin_samples=cfg.basin_samples, seed=check_seed).to_dict()
        clock.part("repair_proof", _proof_seconds(fixed.get("basin")))
    seed = {"base_seed": cfg.base_seed, "spawn_key": list(root.spawn_key), "check_seed": check_seed}
    wall = time.perf_counter() - t0
    return TrialResult(stimulus, reward_n, trial, cfg, F0, F, result, checked, seed,
                       wall, paper, fixed, clock.timing(wall))


#: The parts of a trial whose time the trial file records (``timing``): "proof" is inside "check"
#: and "repair_proof" inside "repair" (the prover's own wall time).
TIMED_PARTS = ("learning", "check", "proof", "paper_criterion", "repair", "repair_proof")


def _proof_seconds(entry: Any) -> float | None:
    """The prover's wall seconds in a check's basin entry (None where no proof ran)."""
    if not isinstance(entry, dict):
        return None
    sec = (entry.get("proof") or {}).get("seconds") if "proof" in entry else entry.get("seconds")
    return None if sec is None else float(sec)


class _Clock:
    """Wall (``time.perf_counter``) and CPU (``time.process_time``: this process, all its threads)
    seconds per part of a trial."""

    def __init__(self) -> None:
        self.parts: dict[str, dict] = {}

    def __call__(self, name: str) -> Any:
        import contextlib

        @contextlib.contextmanager
        def timed() -> Any:
            w, c = time.perf_counter(), time.process_time()
            try:
                yield
            finally:
                self.parts[name] = {"wall": time.perf_counter() - w, "cpu": time.process_time() - c}
        return timed()

    def part(self, name: str, wall: float | None) -> None:
        """A part timed elsewhere (wall seconds only), e.g. the prover inside the check."""
        if wall is not None:
            self.parts[name] = {"wall": float(wall), "cpu": None}

    def timing(self, wall: float) -> dict:
        return {"parts": {k: self.parts[k] for k in TIMED_PARTS if k in self.parts}, "wall": wall}


def trial_dict(stimulus: str, reward: int, trial: int, cfg: LearnConfig) -> dict:
    """``run_trial(...).to_dict()``: what a grid worker sends back (a plain, picklable dict)."""
    return run_trial(stimulus, reward, trial, cfg).to_dict()


__all__ = ["PAPER_STIMULI", "REASONS", "TrialResult", "check_vehicle", "learn_trial", "paper_stimulus",
           "paper_verdicts", "run_trial",
           "stimulus_index", "trial_dict", "trial_seeds"]
