"""A fair comparison of learners on the paper's grid: same return, budget, seeds and criterion.

Each entry of :data:`ENTRIES` (a learner of :data:`learn.learners.LEARNERS` and a connection
family) runs the paper's 8 cells x 10 trials with :func:`learn.grid.reproduce` into
``DIR/<entry>/`` (resumable), with everything else in the configuration equal: the same trial
seeds (so the same initial networks, up to the family's change of variables, and the same
pose streams), the same roll-out budget (see :mod:`learn.search`), the same ``bv.check``.
:func:`compare` then writes ``DIR/compare.json`` and the table ``DIR/compare.md``:
successes/10 per cell, median |S(0) - s0| over the trials that have a zero crossing, roll-outs
per trial and wall time.

Examples
--------
>>> sorted(ENTRIES)[:3]
['cma', 'exact', 'monotone-exact']
"""

from __future__ import annotations

import statistics
import time
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from bvtheory.files import atomic_write_json, atomic_write_text
from bvtheory.rollout import shown

from .config import PAPER_STIMULI, PAPER_TRIALS, LearnConfig, paper_stimulus
from .rewards import REWARDS

#: The comparison's rows: name -> (learner, family, description). The paper's learner first, then
#: the cheapest (so an interrupted run has the most rows; it resumes where it stopped).
ENTRIES: dict[str, tuple[str, str, str]] = {
    "paper-fd": ("fd", "rbf", "paper: RBF, central finite differences (eq. 6)"),
    "cma": ("cma", "rbf", "RBF, CMA-ES"),
    "random": ("random", "rbf", "RBF, random search"),
    "exact": ("exact", "rbf", "RBF, exact gradient (reverse mode)"),
    "monotone-fd": ("fd", "monotone", "monotone family, finite differences"),
    "monotone-exact": ("exact", "monotone", "monotone family, exact gradient"),
}

def _add_ppo_entry() -> None:
    """PPO (learn.ppo) when the [rl] extra is installed; its family is an MLP whatever ``family`` says."""
    from .ppo import rl_available

    if rl_available():
        ENTRIES["ppo"] = ("ppo", "rbf", "MLP F(s), PPO (Stable-Baselines3) on the shared-F Gymnasium environment")


_add_ppo_entry()
#: Version of compare.json.
COMPARE_FORMAT = 1


def entry_config(cfg: LearnConfig, name: str) -> LearnConfig:
    """``cfg`` with the entry's learner and family."""
    if name not in ENTRIES:
        raise ValueError(f"`entry` must be one of {list(ENTRIES)}, got {shown(name)}")
    learner, family, _ = ENTRIES[name]
    return cfg.replace(learner=learner, family=family)


def _cell_stats(cell: dict, trial_files: list[dict], peak: float) -> dict:
    gaps = [abs(peak - d["s0"]) for d in trial_files if d.get("s0") is not None]
    return {"stimulus": cell["stimulus"], "reward": cell["reward"], "trials": cell["trials"],
            "successes": cell["successes"],
            "median_gap": statistics.median(gaps) if gaps else None,
            "rollouts_per_trial": statistics.median(d["n_rollouts"] for d in trial_files) if trial_files else None,
            "wall_seconds": sum(float(d["wall_seconds"]) for d in trial_files)}


def _load_trials(out: Path, cell: dict, cfg: LearnConfig) -> list[dict]:
    from .grid import load_trial, trial_path

    found = []
    for k in cell["trial_indices"]:
        d = load_trial(trial_path(out, cell["stimulus"], cell["reward"], k), cfg, cell["stimulus"],
                       cell["reward"], k)
        if d is not None:
            found.append(d)
    return found


@dataclass(frozen=True)
class CompareResult:
    """What :func:`compare` wrote: ``rows`` (one per entry) and the markdown ``table``."""

    out_dir: Path
    rows: tuple[dict, ...]
    config: LearnConfig
    wall_seconds: float

    def to_dict(self) -> dict:
        return {"format": COMPARE_FORMAT, "out_dir": str(self.out_dir), "config": self.config.to_dict(),
                "rows": list(self.rows), "wall_seconds": self.wall_seconds,
                "note": "wall times are sums of per-trial times on a shared 2-core machine (indicative)"}

    def table(self) -> str:
        return table(self.rows)


def table(rows: Sequence[dict]) -> str:
    """Markdown: one row per learner; per cell "successes/trials (median |S(0) - s0|)"."""
    if not rows:
        return ""
    cells = [(c["stimulus"], c["reward"]) for c in rows[0]["cells"]]
    short = {"inverse-square": "sq", "inverse-distance": "dist"}
    head = ("| learner | " + " | ".join(f"{short.get(s, s)} r{r}" for s, r in cells)
            + " | total | roll-outs/trial | wall time (s) |")
    lines = [head, "|---" * (len(cells) + 4) + "|"]
    for row in rows:
        parts = []
        for c in row["cells"]:
            gap = "-" if c["median_gap"] is None else f"{c['median_gap']:.2f}"
            parts.append(f"{c['successes']}/{c['trials']} ({gap})")
        lines.append(f"| {row['name']} | " + " | ".join(parts)
                     + f" | {row['successes']}/{row['trials']} | {row['rollouts_per_trial']:,} "
                       f"| {row['wall_seconds']:.0f} |")
    lines.append("")
    lines.append("Cells: stimulus (sq = inverse-square, dist = inverse-distance) and reward r1-r4; each entry "
                 "successes out of trials by bv.check, in brackets the median |S(0) - s0| over the trials with a "
                 "zero crossing. Wall time: sum over the trials of learning + check, on a shared 2-core machine.")
    return "\n".join(lines)


def compare(out_dir: str | Path, cfg: LearnConfig | None = None, entries: Sequence[str] | None = None,
            stimuli: Sequence[str] = PAPER_STIMULI, rewards: Sequence[int] = tuple(REWARDS),
            trials: int = PAPER_TRIALS, n_jobs: int = 2, progress: bool = True) -> CompareResult:
    """Run every entry on the grid (resuming finished trials) and write the comparison.

    Parameters
    ----------
    out_dir : path
        ``DIR``; each entry's grid goes to ``DIR/<entry>/``.
    cfg : LearnConfig, optional
        The shared settings (learner and family are set per entry).
    entries : list of str, optional
        Keys of :data:`ENTRIES`; default all, in that order.
    stimuli, rewards, trials
        The cells and trials per cell (default: the paper's 2 x 4 x 10).
    n_jobs : int
        Worker processes per grid.
    progress : bool
        Progress bars.

    Returns
    -------
    CompareResult
        Also written: ``DIR/compare.json`` and ``DIR/compare.md``.
    """
    from .grid import reproduce

    cfg = LearnConfig() if cfg is None else cfg
    if not isinstance(cfg, LearnConfig):
        raise TypeError(f"`cfg` must be a LearnConfig, got {type(cfg).__name__}")
    names = list(ENTRIES) if entries is None else list(entries)
    for n in names:
        entry_config(cfg, n)  # validates the name
    out = Path(out_dir)
    t0 = time.perf_counter()
    rows = []
    for name in names:
        c = entry_config(cfg, name)
        if progress:
            print(f"[compare] {name}: {ENTRIES[name][2]}", flush=True)
        res = reproduce(out / name, c, stimuli, rewards, trials, n_jobs=n_jobs, progress=progress,
                        figures=False)
        cells = []
        for cell in res.summary["cells"]:
            files = _load_trials(out / name, cell, c)
            cells.append(_cell_stats(cell, files, float(paper_stimulus(cell["stimulus"]).peak)))
        gaps = [g for cell in cells if (g := cell["median_gap"]) is not None]
        rows.append({
            "name": name, "learner": c.learner, "family": c.family, "description": ENTRIES[name][2],
            "cells": cells, "successes": sum(x["successes"] for x in cells),
            "trials": sum(x["trials"] for x in cells),
            "median_gap": statistics.median(gaps) if gaps else None,
            "rollouts_per_trial": int(max((x["rollouts_per_trial"] or 0) for x in cells)),
            "wall_seconds": sum(x["wall_seconds"] for x in cells),
            "grid_wall_seconds": res.wall_seconds,
        })
    result = CompareResult(out, tuple(rows), cfg, time.perf_counter() - t0)
    atomic_write_json(out / "compare.json", result.to_dict())
    atomic_write_text(out / "compare.md", result.table() + "\n")
    return result


def best_entry(result: CompareResult | dict[str, Any]) -> str:
    """The entry with the most successes (ties: the smaller median gap, then the less wall time)."""
    rows = result.rows if isinstance(result, CompareResult) else result["rows"]

    def key(r: dict) -> tuple:
        gap = r["median_gap"] if r["median_gap"] is not None else float("inf")
        return (-r["successes"], gap, r["wall_seconds"])

    return min(rows, key=key)["name"]
