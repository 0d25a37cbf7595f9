"""Learning and arriving with noisy sensors: success rate and final distance against noise.

For each noise intensity sigma (additive white noise on both readings, :class:`bvtheory.SensorNoise`;
sigma/sqrt(dt) is the equivalent per-step reading error) and each learner entry
(:data:`learn.compare.ENTRIES`), every trial of the chosen cells is

1. **trained under that noise**: the return of eq. 5 over Euler-Maruyama roll-outs
   (:class:`learn.noisy.NoisyLearnProblem`, the same increments for every parameter vector of
   one return call), with the trial's usual seeds (:func:`learn.trial.trial_seeds`: the same
   initial network and pose stream as the noise-free grid) plus one more stream for the noise;
2. **checked**: ``bv.check(..., basin_samples=0)``, conditions (i)-(iii) on F (noise does not
   change F);
3. **evaluated under the same noise**: :data:`EVAL_POSES` start poses from the paper's square,
   simulated for :data:`EVAL_T_FINAL` with ``bv.simulate(..., noise=...)``. A pose *arrives*
   when it ends where S >= S0_FRACTION S(0) (bv.check's condition (ii) region, the region in
   which the rest set of a passing F lies); the trial *succeeds* when (i)-(iii) hold and at
   least BASIN_THRESHOLD of the poses arrive (bv.check's basin threshold: the noise-free check
   asks the same of its basin sample). The final distance is the median over the poses.

``DIR/noise-sweep.json`` holds every trial; ``DIR/noise-sweep.png`` the figure; each finished
trial is also kept in ``DIR/trials/`` (:func:`trial_file`), so an interrupted sweep resumes and a
sweep with more entries reuses the trials it shares with an earlier one.

Examples
--------
>>> DEFAULT_SIGMAS[:3]
(0.0, 0.05, 0.1)
"""

from __future__ import annotations

import statistics
import time
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from bvtheory.files import atomic_write_json
from bvtheory.noise import SensorNoise
from bvtheory.rollout import shown
from bvtheory.sampling import sample_start_poses
from bvtheory.vehicle import Vehicle

from .config import PAPER_TRIALS, LearnConfig, paper_stimulus
from .learners import get_learner
from .problem import LearnProblem
from .rewards import get_reward
from .trial import trial_seeds

#: Noise intensities swept (reading units x sqrt(time)). At dt = 0.05 the largest, 0.4, is a
#: per-step reading error of std 1.8, 45% of the peak reading 4: far beyond a usable sensor.
DEFAULT_SIGMAS = (0.0, 0.05, 0.1, 0.2, 0.4)
#: Default cell: the inverse-distance stimulus with reward 3 (the pose reward; the paper's 10/10
#: cell, and the one where the paper's learner does best here). One cell, 10 trials per level:
#: each noisy trial costs about 3x a noise-free one (the diffusion term), and the sweep shares
#: two CPU cores; more cells with --cell.
DEFAULT_CELLS = (("inverse-distance", 3),)
#: Start poses of the noisy evaluation of each learned vehicle.
EVAL_POSES = 64
#: Horizon of the evaluation: the basin estimate's default horizon (30, bvtheory._basins.DEFAULT_T_FINAL).
EVAL_T_FINAL = 30.0
#: Version of noise-sweep.json.
SWEEP_FORMAT = 1


def _criteria() -> tuple[float, float]:
    from bvtheory.checks import BASIN_THRESHOLD, S0_FRACTION

    return S0_FRACTION, BASIN_THRESHOLD


def noise_trial(stimulus: str, reward: int, trial: int, cfg: LearnConfig, sigma: float) -> dict:
    """Train one trial under noise ``sigma``, check it and evaluate it under the same noise."""
    import bvtheory as bv
    from bvtheory.checks import check

    from .learners import initial_connection
    from .noisy import NoisyLearnProblem

    t0 = time.perf_counter()
    noise = SensorNoise(sigma)
    root = trial_seeds(cfg, stimulus, reward, trial)
    init_ss, learn_ss, check_ss, noise_ss = root.spawn(4)   # the first three are run_trial's
    S = paper_stimulus(stimulus)
    F0 = initial_connection(cfg, S, np.random.default_rng(init_ss))
    reward_n = get_reward(reward).number
    problem = LearnProblem(Vehicle(S, F0, cfg.delta, cfg.d), reward_n)
    if sigma > 0:
        problem = NoisyLearnProblem(problem.vehicle, reward_n, noise=noise, noise_rng=np.random.default_rng(noise_ss))
    result = get_learner(cfg.learner)(problem, cfg, np.random.default_rng(learn_ss))
    veh = problem.vehicle_with(result.weights)
    rep = check(veh, basin_samples=0, region_half_width=cfg.half_width)
    conditions_ok = all(rep.conditions[c]["passed"] for c in ("positivity", "zero_crossing", "monotonicity"))
    ev_rng = np.random.default_rng(check_ss)
    poses = sample_start_poses(ev_rng, EVAL_POSES, half_width=cfg.half_width, source=S.source)
    if sigma > 0:
        traj = bv.simulate(veh, poses, EVAL_T_FINAL, noise=noise, seed=ev_rng, on_nonfinite="flag")
    else:
        traj = bv.simulate(veh, poses, EVAL_T_FINAL, on_nonfinite="flag")
    s0_fraction, threshold = _criteria()
    final = traj.final
    finite = np.all(np.isfinite(final), axis=1)
    reading = np.where(finite, S.value(np.where(finite, final[:, 0], 0.0), np.where(finite, final[:, 1], 0.0)), 0.0)
    arrived = float(np.mean(finite & (reading >= s0_fraction * S.peak)))
    dist = np.where(finite, np.hypot(final[:, 0] - S.source[0], final[:, 1] - S.source[1]), np.inf)
    return {"stimulus": stimulus, "reward": reward_n, "trial": trial, "sigma": sigma, "learner": cfg.learner,
            "family": cfg.family, "conditions_passed": bool(conditions_ok), "s0": rep.s0,
            "arrived_fraction": arrived, "median_final_distance": float(np.median(dist)),
            "success": bool(conditions_ok and arrived >= threshold), "connection": veh.connection.to_dict(),
            "n_rollouts": result.n_rollouts, "wall_seconds": time.perf_counter() - t0}


def trial_file(out_dir: Path, stimulus: str, reward: int, trial: int, cfg: LearnConfig, sigma: float) -> Path:
    """``DIR/trials/<learner>-<family>/sigma-<sigma>/<stimulus>-reward-<r>-trial-<k>-<digest>.json``."""
    return (out_dir / "trials" / f"{cfg.learner}-{cfg.family}" / f"sigma-{sigma:g}"
            / f"{stimulus}-reward-{reward}-trial-{trial}-{cfg.digest}.json")


def _run(out_dir: Path, jobs: list[tuple], n_jobs: int, progress: bool) -> list[dict]:
    """Every job's trial dict; finished trials (files named by the configuration digest) are
    reused and new ones written as they arrive, so a killed sweep resumes."""
    import json

    from tqdm.auto import tqdm

    done, todo = [], []
    for j in jobs:
        path = trial_file(out_dir, *j)
        try:
            done.append(json.loads(path.read_text()))
        except (OSError, ValueError):
            todo.append(j)
    bar = tqdm(total=len(todo), desc="noise sweep", unit="trial", disable=not progress or not todo)
    if n_jobs == 1:
        results: Any = (noise_trial(*j) for j in todo)
    else:
        from joblib import Parallel, delayed

        par = Parallel(n_jobs=n_jobs, backend="loky", return_as="generator_unordered")
        results = par(delayed(noise_trial)(*j) for j in todo)
    by_key = {(j[0], j[1], j[2], j[3].learner, j[3].family, j[4]): j for j in todo}
    with bar:
        for d in results:
            j = by_key[(d["stimulus"], d["reward"], d["trial"], d["learner"], d["family"], d["sigma"])]
            atomic_write_json(trial_file(out_dir, *j), d)
            done.append(d)
            bar.update(1)
    return done


def noise_sweep(out_dir: str | Path, cfg: LearnConfig | None = None, entries: Sequence[str] = ("paper-fd",),
                sigmas: Sequence[float] = DEFAULT_SIGMAS, cells: Sequence[tuple[str, int]] = DEFAULT_CELLS,
                trials: int = PAPER_TRIALS, n_jobs: int = 2, progress: bool = True,
                figure: bool = True) -> dict:
    """Run the sweep (module docstring); writes ``DIR/noise-sweep.json`` and ``.png``.

    Parameters
    ----------
    out_dir : path
    cfg : LearnConfig, optional
        Shared settings; learner and family come from each entry.
    entries : list of str
        Keys of :data:`learn.compare.ENTRIES` (for example the paper's and the best of a comparison).
    sigmas : list of float
        Noise intensities, >= 0.
    cells : list of (stimulus, reward)
    trials : int
        Trials per cell and noise level.
    n_jobs : int
        Worker processes.

    Returns
    -------
    dict
        ``{"format", "config", "sigmas", "entries", "cells", "trials": [...], "summary": {entry:
        {"success_rate": [...], "median_final_distance": [...]}}}``.
    """
    from .compare import entry_config

    cfg = LearnConfig() if cfg is None else cfg
    sig = [SensorNoise(s).sigma for s in sigmas]
    if isinstance(trials, bool) or not isinstance(trials, int) or trials < 1:
        raise ValueError(f"`trials` must be an integer >= 1, got {shown(trials)}")
    cfgs = {e: entry_config(cfg, e) for e in entries}
    jobs = [(s, r, k, cfgs[e], sg) for e in entries for sg in sig for s, r in cells for k in range(trials)]
    t0 = time.perf_counter()
    out = Path(out_dir)
    rows = _run(out, jobs, n_jobs, progress)
    summary: dict[str, Any] = {}
    for e in entries:
        c = cfgs[e]
        rate, dist = [], []
        for sg in sig:
            sel = [d for d in rows if d["sigma"] == sg and d["learner"] == c.learner and d["family"] == c.family]
            rate.append(sum(d["success"] for d in sel) / len(sel))
            dist.append(statistics.median(d["median_final_distance"] for d in sel))
        summary[e] = {"success_rate": rate, "median_final_distance": dist}
    rows.sort(key=lambda d: (d["learner"], d["family"], d["sigma"], d["stimulus"], d["reward"], d["trial"]))
    data = {"format": SWEEP_FORMAT, "config": cfg.to_dict(), "sigmas": sig, "entries": list(entries),
            "cells": [list(c) for c in cells], "trials_per_cell": trials, "eval_poses": EVAL_POSES,
            "eval_t_final": EVAL_T_FINAL, "criteria": dict(zip(("s0_fraction", "basin_threshold"), _criteria())),
            "summary": summary, "trials": rows, "wall_seconds": time.perf_counter() - t0}
    atomic_write_json(out / "noise-sweep.json", data)
    if figure:
        plot_sweep(data, out / "noise-sweep.png")
    return data


def plot_sweep(data: dict, path: str | Path | None = None) -> Any:
    """Success rate and median final distance against sigma, one line per entry."""
    import matplotlib

    if path is not None:
        matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, (a1, a2) = plt.subplots(1, 2, figsize=(9, 3.6))
    x = np.asarray(data["sigmas"], float)
    for e, s in data["summary"].items():
        a1.plot(x, s["success_rate"], "o-", label=e)
        a2.plot(x, s["median_final_distance"], "o-", label=e)
    a1.set(xlabel="noise intensity sigma", ylabel="success rate", ylim=(-0.05, 1.05),
           title="trained and evaluated under noise")
    a2.set(xlabel="noise intensity sigma", ylabel="median final distance to source", yscale="log")
    for a in (a1, a2):
        a.grid(alpha=0.3)
        a.legend()
    cells = ", ".join(f"{s} r{r}" for s, r in data["cells"])
    fig.suptitle(f"{cells}; {data['trials_per_cell']} trials per cell and sigma", fontsize=9)
    fig.tight_layout()
    if path is not None:
        from bvtheory.plot import save_figure

        save_figure(fig, path, dpi=120)
    return fig
