"""The paper's experiment grid (2 stimuli x 4 rewards x 10 trials), resumable and parallel.

Layout of an output folder ``DIR`` (other tools read it):

* ``DIR/<stimulus>/reward-<r>/trial-<k>.json``: one finished trial
  (:meth:`learn.trial.TrialResult.to_dict`), written atomically by the parent process the
  moment the trial's result arrives, so a killed run loses at most the trials in flight;
* ``DIR/summary.json``: one entry per cell ``{"stimulus", "reward", "trials", "successes",
  "s0", "paper_successes", ..., "digests"}`` (``digests``: one :func:`learn.digests.trial_digest`
  per trial, the learned weights and returns bit for bit and the verdicts as facts), the full
  configuration with its reasons, the timing of the run and its ``"provenance"`` (command, code
  versions). Everything except ``"timing"`` and ``"provenance"`` is a pure function of the trial
  files, so a resumed run writes the same summary as an uninterrupted one;
* ``DIR/figures/<stimulus>-reward-<r>.png``: one figure per cell (:mod:`learn.figures`);
* ``DIR/.lock``: held (``fcntl.flock``) while a run writes; a second run on the same folder is
  refused at once.

On restart a trial whose file is valid JSON with the same configuration digest is not redone.
Trials run in parallel in joblib's loky processes, or on a Dask distributed cluster when a
scheduler address is given (``client.submit`` + ``as_completed``; the executor is
:mod:`bvtheory.parallel`, shared with the proved stability map): the same trial function either
way, and the same numbers (each trial's seed depends only on its name).

Examples
--------
>>> PAPER_TABLE[("inverse-distance", 4)]
7
>>> trial_path("out", "inverse-square", 2, 3).as_posix()
'out/inverse-square/reward-2/trial-3.json'
"""

from __future__ import annotations

import contextlib
import fcntl
import json
import math
import os
import statistics
import time
from collections.abc import Callable, Iterator, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from bvtheory.files import atomic_write_json
from bvtheory.parallel import run_unordered, worker_count
from bvtheory.rollout import shown
from bvtheory.threads import available_cpus

from .config import PAPER_STIMULI, PAPER_TRIALS, PRESETS, REASONS, LearnConfig, preset_reasons, stimulus_index
from .digests import code_version, trial_digest
from .figures import cell_figure, figure_path
from .rewards import REWARDS, get_reward
from .trial import TRIAL_FORMAT, trial_dict

#: The paper's successes out of 10 per (stimulus, reward) (sections 3.1 and 3.2). For the
#: inverse-square stimulus with reward 4 the paper gives no count, only that "each vehicle
#: easily finds its way to the stimulus source".
PAPER_TABLE: dict[tuple[str, int], int | str] = {
    ("inverse-square", 1): 9, ("inverse-square", 2): 8, ("inverse-square", 3): 10,
    ("inverse-square", 4): "all shown reach the source",
    ("inverse-distance", 1): 9, ("inverse-distance", 2): 10, ("inverse-distance", 3): 10,
    ("inverse-distance", 4): 7,
}
#: Name of the lock file in the output folder.
LOCK_NAME = ".lock"
#: Version of the summary layout.
SUMMARY_FORMAT = 1


class GridLockedError(OSError):
    """Another run holds the output folder's lock."""


def trial_path(out_dir: str | Path, stimulus: str, reward: int, trial: int) -> Path:
    """``DIR/<stimulus>/reward-<r>/trial-<k>.json``."""
    return Path(out_dir) / stimulus / f"reward-{reward}" / f"trial-{trial}.json"


def load_trial(path: str | Path, cfg: LearnConfig, stimulus: str, reward: int, trial: int) -> dict | None:
    """The finished trial at ``path`` if it is valid and belongs to this run, else None.

    Valid means: readable JSON object of :data:`~learn.trial.TRIAL_FORMAT`, naming the same
    stimulus, reward and trial, with ``cfg``'s configuration digest and a ``passed`` verdict.
    """
    try:
        data = json.loads(Path(path).read_text())
    except (OSError, ValueError):
        return None
    if not isinstance(data, dict):
        return None
    want = {"format": TRIAL_FORMAT, "stimulus": stimulus, "reward": reward, "trial": trial,
            "config_digest": cfg.digest}
    if any(data.get(k) != v for k, v in want.items()) or not isinstance(data.get("passed"), bool):
        return None
    return data


def grid_figures(out_dir: str | Path, summary: dict, cfg: LearnConfig) -> tuple[Path, ...]:
    """One figure per cell of ``summary`` from the trial files in ``out_dir``
    (:func:`learn.figures.cell_figure`, at :func:`learn.figures.figure_path`); their paths."""
    paths = []
    for cell in summary["cells"]:
        s, r = cell["stimulus"], cell["reward"]
        trials = [d for k in cell["trial_indices"]
                  if (d := load_trial(trial_path(out_dir, s, r, k), cfg, s, r, k)) is not None]
        if trials:
            paths.append(figure_path(out_dir, s, r))
            cell_figure(trials, paths[-1], cfg)
    return tuple(paths)


@contextlib.contextmanager
def grid_lock(out_dir: str | Path) -> Iterator[Path]:
    """Hold ``DIR/.lock`` (exclusive, non-blocking ``fcntl.flock``) for the duration.

    Raises
    ------
    GridLockedError
        At once, with a one-line message, if another process holds it. The kernel drops the
        lock when its holder dies (even by SIGKILL), so a stale lock file never blocks.
    """
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    path = out / LOCK_NAME
    fd = os.open(path, os.O_RDWR | os.O_CREAT, 0o644)   # not inherited by child processes (PEP 446)
    try:
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            holder = os.pread(fd, 64, 0).decode(errors="replace").strip() or "?"
            raise GridLockedError(f"another run (pid {holder}) is writing to {out}; wait for it to "
                                  f"finish or choose another output folder") from None
        os.ftruncate(fd, 0)
        os.pwrite(fd, f"{os.getpid()}\n".encode(), 0)
        yield path
    finally:
        os.close(fd)   # releases the lock


def _selection(stimuli: Sequence[str], rewards: Sequence[int | str], trials: int | Sequence[int],
               ) -> tuple[list[str], list[int], list[int]]:
    stims = list(dict.fromkeys(stimuli))
    if not stims:
        raise ValueError("`stimuli` must name at least one stimulus")
    for s in stims:
        stimulus_index(s)
    rews = list(dict.fromkeys(get_reward(r).number for r in rewards))
    if not rews:
        raise ValueError("`rewards` must name at least one reward")
    if isinstance(trials, bool):
        raise ValueError(f"`trials` must be an integer >= 1 or a list of trial indices, got {shown(trials)}")
    if isinstance(trials, int):
        if trials < 1:
            raise ValueError(f"`trials` must be an integer >= 1, got {trials}")
        idx = list(range(trials))
    else:
        idx = sorted(set(trials))
        if not idx or any(isinstance(k, bool) or not isinstance(k, int) or k < 0 for k in idx):
            raise ValueError(f"`trials` must be trial indices >= 0, got {shown(list(trials))}")
    return stims, rews, idx


def summarize(out_dir: str | Path, cfg: LearnConfig, stimuli: Sequence[str] = PAPER_STIMULI,
              rewards: Sequence[int | str] = tuple(REWARDS), trials: int | Sequence[int] = PAPER_TRIALS,
              ) -> dict:
    """The summary of the trial files in ``out_dir`` (a pure function of them and the selection).

    Returns
    -------
    dict
        ``{"format", "config", "config_digest", "reasons", "complete", "cells": [...]}``. Each
        cell: ``stimulus``, ``reward``, ``reward_name``, ``trials`` (files found), ``expected``,
        ``successes``, ``s0`` (per trial, in trial order; None without a zero crossing),
        ``median_s0`` (over the trials with one), ``passed`` (per trial), ``reasons`` (trial ->
        the check's reasons, failed trials only), ``paper_successes``, the verdicts' detail
        (:func:`verdict_fields`) and ``digests`` (per trial, :func:`learn.digests.trial_digest`).
    """
    stims, rews, idx = _selection(stimuli, rewards, trials)
    cells = []
    complete = True
    for s in stims:
        for r in rews:
            found = [(k, d) for k in idx
                     if (d := load_trial(trial_path(out_dir, s, r, k), cfg, s, r, k)) is not None]
            complete &= len(found) == len(idx)
            s0 = [d["s0"] for _, d in found]
            known = [v for v in s0 if v is not None]
            cells.append({
                "stimulus": s, "reward": r, "reward_name": get_reward(r).name,
                "trials": len(found), "expected": len(idx),
                "successes": sum(bool(d["passed"]) for _, d in found),
                "s0": s0,
                "median_s0": statistics.median(known) if known else None,
                "passed": [bool(d["passed"]) for _, d in found],
                "trial_indices": [k for k, _ in found],
                "reasons": {str(k): d["reasons"] for k, d in found if not d["passed"]},
                "final_return": [d["returns"][-1] if d["returns"] else None for _, d in found],
                "paper_successes": PAPER_TABLE.get((s, r)),
                **verdict_fields([d for _, d in found]),
                "digests": [trial_digest(d) for _, d in found],
            })
    name = preset_name(cfg)
    config = cfg.to_dict()
    reasons = preset_reasons(name) if name else dict(REASONS)
    return {"format": SUMMARY_FORMAT, "config": config, "config_digest": cfg.digest,
            "preset": name, "reasons": {k: v for k, v in reasons.items() if k in config},
            "complete": complete, "cells": cells}


def preset_name(cfg: LearnConfig) -> str | None:
    """The name of the :data:`learn.config.PRESETS` entry equal to ``cfg``, or None."""
    return next((name for name, (c, _) in PRESETS.items() if c == cfg), None)


def verdict_fields(found: Sequence[dict]) -> dict:
    """A cell's two verdicts and their detail, from its trial dicts.

    ``paper_criterion_successes`` (:mod:`learn.paper_criterion`), ``repaired_successes`` (trials
    that pass bv.check, or whose repaired F passes it), per trial ``paper_criterion`` /
    ``repaired`` verdicts and ``long_horizon`` (fraction of start poses near the source at t_f and
    still at 5 t_f), and how often each condition fails under each verdict
    (``paper_failed``, ``check_failed``), with, for failed (iii), the median share of start poses
    meeting readings where F' > 0 (``rising_poses_meeting``).
    """
    pc = [d["verdicts"]["paper_criterion"] for d in found]
    rep = [d["verdicts"]["repaired"] for d in found]
    lh = [d["long_horizon"]["near_at_tf_and_long"] for d in found]
    paper_failed: dict[str, int] = {}
    check_failed: dict[str, int] = {}
    meeting, dist = [], []
    for d in found:
        for c in d["paper_criterion"]["failed"]:
            paper_failed[c] = paper_failed.get(c, 0) + 1
        for c in d["check_detail"]["failed"]:
            check_failed[c] = check_failed.get(c, 0) + 1
        if d["check_detail"].get("rising"):
            meeting.append(d["check_detail"]["rising"]["poses_meeting"])
        if d.get("repair"):
            dist.append(d["repair"]["max_distance"])
    return {"paper_criterion": pc, "paper_criterion_successes": sum(bool(v) for v in pc),
            "repaired": rep, "repaired_successes": sum(bool(v) for v in rep),
            "paper_yes_check_no": sum(bool(a) and not d["passed"] for a, d in zip(pc, found)),
            "long_horizon": lh, "mean_long_horizon": statistics.fmean(lh) if lh else None,
            "paper_failed": paper_failed, "check_failed": check_failed,
            "rising_poses_meeting": statistics.median(meeting) if meeting else None,
            "repair_median_max_distance": statistics.median(dist) if dist else None}


def verdict_table(summaries: dict[str, dict]) -> str:
    """ONE table of both verdicts for several runs (label -> summary), a row per run and cell.

    Columns: the paper's count, ours under the paper's criterion, ours under bv.check, the
    repaired count (bv.check passes for the learned F or for its repair), and the mean fraction
    of start poses near the source at t_f and still at 5 t_f.
    """
    lines = ["| preset | stimulus | reward | paper | paper's criterion | bv.check | repaired | "
             "near at t_f and 5 t_f |", "|---|---|---|---|---|---|---|---|"]
    for label, summary in summaries.items():
        for c in summary["cells"]:
            p = c["paper_successes"]
            paper = f"{p}/10" if isinstance(p, int) else ("all shown" if p else "-")
            n = c["trials"]
            lh = "-" if c.get("mean_long_horizon") is None else f"{c['mean_long_horizon']:.2f}"
            lines.append(f"| {label} | {c['stimulus']} | {c['reward']} | {paper} | "
                         f"{c['paper_criterion_successes']}/{n} | {c['successes']}/{n} | "
                         f"{c['repaired_successes']}/{n} | {lh} |")
        tot = {k: sum(c[k] for c in summary["cells"]) for k in
               ("paper_criterion_successes", "successes", "repaired_successes", "trials")}
        known = [c["paper_successes"] for c in summary["cells"] if isinstance(c["paper_successes"], int)]
        paper = f"{sum(known)}/{10 * len(known)} + ?"
        lines.append(f"| {label} | all | all | {paper} | {tot['paper_criterion_successes']}/{tot['trials']} | "
                     f"{tot['successes']}/{tot['trials']} | {tot['repaired_successes']}/{tot['trials']} | |")
    return "\n".join(lines)


def table(summary: dict) -> str:
    """The summary as the README's table: successes per cell (median s0), paper in brackets."""
    cells = summary["cells"]
    rews = sorted({c["reward"] for c in cells})
    head = "| stimulus | " + " | ".join(f"reward {r}" for r in rews) + " |"
    lines = [head, "|---" * (len(rews) + 1) + "|"]
    for s in dict.fromkeys(c["stimulus"] for c in cells):
        row, paper = [], []
        for r in rews:
            c = next((c for c in cells if c["stimulus"] == s and c["reward"] == r), None)
            if c is None:
                row.append("")
                paper.append("")
                continue
            med = "no s0" if c["median_s0"] is None else f"s0 {c['median_s0']:.2f}"
            row.append(f"{c['successes']}/{c['trials']} ({med})")
            p = c["paper_successes"]
            paper.append(f"{p}/10" if isinstance(p, int) else str(p))
        lines.append(f"| {s} (this project) | " + " | ".join(row) + " |")
        lines.append(f"| {s} (paper) | " + " | ".join(paper) + " |")
    return "\n".join(lines)


@dataclass(frozen=True)
class GridResult:
    """What :func:`reproduce` did: the summary, where it wrote, and how long it took."""

    out_dir: Path
    summary: dict
    trials_run: int
    trials_reused: int
    wall_seconds: float
    figures: tuple[Path, ...] = ()

    def to_dict(self) -> dict:
        return {"out_dir": str(self.out_dir), "summary": self.summary, "trials_run": self.trials_run,
                "trials_reused": self.trials_reused, "wall_seconds": self.wall_seconds,
                "figures": [str(p) for p in self.figures]}

    def table(self) -> str:
        return table(self.summary)

    def plot(self) -> tuple[Path, ...]:
        """Draw (again) the per-cell figures; returns their paths."""
        return grid_figures(self.out_dir, self.summary, self.config)

    @property
    def config(self) -> LearnConfig:
        return LearnConfig.from_dict(self.summary["config"])


def _results_local(todo: list[tuple[str, int, int]], cfg: LearnConfig, n_jobs: int) -> Iterator[dict]:
    return run_unordered(trial_dict, [(s, r, k, cfg) for s, r, k in todo], n_jobs=n_jobs)


def _results_dask(todo: list[tuple[str, int, int]], cfg: LearnConfig, scheduler: str) -> Iterator[dict]:
    return run_unordered(trial_dict, [(s, r, k, cfg) for s, r, k in todo], scheduler=scheduler,
                         keys=[f"bvlearn-{s}-{r}-{k}-{cfg.digest}" for s, r, k in todo])


def reproduce(out_dir: str | Path, cfg: LearnConfig | None = None, stimuli: Sequence[str] = PAPER_STIMULI,
              rewards: Sequence[int | str] = tuple(REWARDS), trials: int | Sequence[int] = PAPER_TRIALS,
              n_jobs: int = 2, scheduler: str | None = None, progress: bool | Any = True,
              figures: bool = True, on_trial: Callable[[dict], None] | None = None,
              command: str | None = None) -> GridResult:
    """Run (or resume) the grid of trials and write the trial files, the summary and the figures.

    Parameters
    ----------
    out_dir : path
        Output folder (created); see the module docstring for its layout.
    cfg : LearnConfig, optional
        Default ``LearnConfig()``.
    stimuli, rewards : sequences
        The cells: every stimulus with every reward.
    trials : int or list of int
        K (trials 0..K-1 of every cell) or explicit trial indices.
    n_jobs : int
        Worker processes of joblib's loky backend (1: in this process), at most one per trial to
        run and per CPU (:func:`worker_count`). Workers exit when this process dies.
    scheduler : str, optional
        Address of a Dask distributed scheduler (``tcp://host:8786``): the trials go there
        instead, ``n_jobs`` is ignored.
    progress : bool or tqdm bar
        A tqdm bar over the trials (with ETA) on stderr; or a bar of the caller's to advance (by
        the reused trials at once, then by one per trial run), as :func:`learn.sensitivity.
        run_sensitivity` does for its overall count.
    figures : bool
        Draw ``DIR/figures/<stimulus>-reward-<r>.png`` at the end.
    on_trial : callable(dict), optional
        Called with each trial dict after its file is written.
    command : str, optional
        The command line that asked for the run, recorded in the summary's ``"provenance"``
        (with the code version that wrote the summary and those the trial files were made by).

    Returns
    -------
    GridResult

    Raises
    ------
    GridLockedError
        Another run is writing to ``out_dir``.

    Examples
    --------
    >>> cfg = LearnConfig(t_final=1.0, n_rollouts=2, iterations=2, basin_samples=0)
    >>> import tempfile
    >>> res = reproduce(tempfile.mkdtemp(), cfg, rewards=[1], trials=1, n_jobs=1, progress=False,
    ...                 figures=False)        # doctest: +SKIP
    """
    cfg = LearnConfig() if cfg is None else cfg
    if not isinstance(cfg, LearnConfig):
        raise TypeError(f"`cfg` must be a LearnConfig, got {type(cfg).__name__}")
    if isinstance(n_jobs, bool) or not isinstance(n_jobs, int) or n_jobs < 1:
        raise ValueError(f"`n_jobs` must be an integer >= 1, got {shown(n_jobs)}")
    if scheduler is not None and (not isinstance(scheduler, str) or not scheduler):
        raise ValueError(f"`scheduler` must be a Dask scheduler address, got {shown(scheduler)}")
    stims, rews, idx = _selection(stimuli, rewards, trials)
    out = Path(out_dir)
    t0 = time.perf_counter()
    with grid_lock(out):
        cells = [(s, r, k) for s in stims for r in rews for k in idx]
        todo = [c for c in cells if load_trial(trial_path(out, *c), cfg, *c) is None]
        from tqdm.auto import tqdm

        workers = worker_count(n_jobs, len(todo))
        external = not isinstance(progress, bool)
        bar: Any = progress if external else tqdm(total=len(todo), desc="trials", unit="trial",
                                             disable=not progress or not todo, dynamic_ncols=True)
        if external:
            bar.update(len(cells) - len(todo))
        successes = 0
        with contextlib.nullcontext(bar) if external else bar:
            results = _results_dask(todo, cfg, scheduler) if scheduler else _results_local(todo, cfg, workers)
            for data in results:
                atomic_write_json(trial_path(out, data["stimulus"], data["reward"], data["trial"]), data)
                successes += bool(data["passed"])
                bar.set_postfix(passed=successes, refresh=False)
                bar.update(1)
                if on_trial is not None:
                    on_trial(data)
        summary = summarize(out, cfg, stims, rews, idx)
        paths: tuple[Path, ...] = ()
        if figures:
            paths = grid_figures(out, summary, cfg)
        wall = time.perf_counter() - t0
        loaded = [load_trial(trial_path(out, s, r, k), cfg, s, r, k) for s, r, k in cells]
        trial_seconds = math.fsum(float(d["wall_seconds"]) for d in loaded if d)
        summary["timing"] = {"wall_seconds": wall, "trials_run": len(todo),
                             "trials_reused": len(cells) - len(todo),
                             "trial_seconds_total": trial_seconds, **time_per_part([d for d in loaded if d]),
                             "n_jobs": None if scheduler else workers,
                             "n_jobs_requested": None if scheduler else n_jobs, "scheduler": scheduler,
                             "cpu_count": os.cpu_count(), "cpus_available": available_cpus(),
                             "note": "timing is the only part of the summary that depends on the run; "
                                     "the machine may be shared, so treat wall times as indicative"}
        summary["provenance"] = provenance(out, summary, cfg, command)
        atomic_write_json(out / "summary.json", summary)
    return GridResult(out, summary, len(todo), len(cells) - len(todo), wall, paths)


#: How many of the slowest trials ``summary["timing"]["slowest"]`` lists.
SLOWEST_TRIALS = 5


def time_per_part(trials: list[dict]) -> dict:
    """Where the trials' time went: ``{"parts": {part: {"wall", "cpu", "trials"}}, "slowest": [...]}``,
    the seconds of each part (:data:`learn.trial.TIMED_PARTS`) summed over the trial files that
    record them, and the :data:`SLOWEST_TRIALS` slowest trials with their parts' wall seconds."""
    from .trial import TIMED_PARTS

    parts: dict[str, dict] = {}
    for name in TIMED_PARTS:
        got: list[dict] = [g for d in trials if (g := ((d.get("timing") or {}).get("parts") or {}).get(name))]
        if got:
            cpu = [g["cpu"] for g in got if g.get("cpu") is not None]
            parts[name] = {"wall": math.fsum(g["wall"] for g in got),
                           "cpu": math.fsum(cpu) if cpu else None, "trials": len(got)}
    slow = sorted(trials, key=lambda d: -float(d["wall_seconds"]))[:SLOWEST_TRIALS]
    slowest = [{"trial": f"{d['stimulus']}/reward-{d['reward']}/trial-{d['trial']}", "wall": float(d["wall_seconds"]),
                "parts": {k: v["wall"] for k, v in ((d.get("timing") or {}).get("parts") or {}).items()}}
               for d in slow]
    return {"parts": parts, "slowest": slowest}


def timing_text(timing: dict) -> str:
    """Where the time went, as ``bvlearn reproduce`` prints it (from ``summary["timing"]``)."""
    t = timing
    lines = [f"where the time went ({t.get('trials_run', 0)} trials run, {t.get('trials_reused', 0)} reused; "
             f"{t.get('wall_seconds', 0.0):.1f} s wall, {t.get('trial_seconds_total', 0.0):.1f} s summed over the "
             f"trials on {t.get('n_jobs') or 'the scheduler'}'s worker(s)):"]
    inner = {"proof": "inside check", "repair_proof": "inside repair"}
    for name, p in (timing.get("parts") or {}).items():
        cpu = "" if p.get("cpu") is None else f", {p['cpu']:8.1f} s CPU"
        note = f" ({inner[name]})" if name in inner else ""
        lines.append(f"  {name:<16} {p['wall']:8.1f} s wall{cpu} over {p['trials']} trials{note}")
    if timing.get("slowest"):
        lines.append("  slowest trials:")
        for t in timing["slowest"]:
            parts = ", ".join(f"{k} {v:.1f}" for k, v in t["parts"].items())
            lines.append(f"    {t['trial']:<36} {t['wall']:6.1f} s ({parts})")
    return "\n".join(lines)


def provenance(out_dir: str | Path, summary: dict, cfg: LearnConfig, command: str | None = None) -> dict:
    """Where a summary came from: the command, the code version writing it, and the code versions
    (git commits) its trial files were made by (a resumed run can mix them)."""
    made_by = set()
    for cell in summary["cells"]:
        s, r = cell["stimulus"], cell["reward"]
        for k in cell["trial_indices"]:
            d = load_trial(trial_path(out_dir, s, r, k), cfg, s, r, k)
            if d is not None:
                made_by.add(str(d.get("code", "unknown")))
    return {"command": command, "summary_code": code_version(), "trials_code": sorted(made_by),
            "note": "like timing, provenance depends on the run; everything else is a function of the trial files"}
