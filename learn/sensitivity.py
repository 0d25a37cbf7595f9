"""Sensitivity of the learning results to the choices the paper leaves open.

One setting at a time is moved below and above its default (:data:`VARIANTS`), everything else
kept at the base configuration, and a small grid (by default the inverse-square stimulus,
rewards 1, 3 and 4, :data:`DEFAULT_TRIALS` trials) is run for each variant with
:func:`learn.grid.reproduce` into ``DIR/<setting>=<value>/`` (so the study resumes like the
grid does). ``DIR/sensitivity.json`` lists, per variant and cell, the successes under
``bv.check``, the median zero crossing s0 and the mean final return.

Examples
--------
>>> sorted(VARIANTS)
['delta', 'first_step', 'n_kernels', 'n_rollouts', 'perturbation', 't_final']
"""

from __future__ import annotations

import statistics
import time
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from bvtheory.files import atomic_write_json
from bvtheory.rollout import shown

from .config import REASONS, LearnConfig

#: The settings that matter and the values tried on either side of the default (the default
#: is the "base" run): about a factor 2 each way, the range a reader would argue about.
VARIANTS: dict[str, tuple[Any, ...]] = {
    "n_kernels": (5, 10),
    "t_final": (10.0, 40.0),
    "first_step": (0.25, 1.0),
    "perturbation": (0.005, 0.08),
    "n_rollouts": (8, 32),
    "delta": (0.1, 0.4),
}
#: Trials per cell and variant: 3 shows a trend at a cost of 13 x 3 x 3 = 117 trials (minutes).
DEFAULT_TRIALS = 3
#: Default cells of the study: the light-like stimulus with the stimulus reward (1), the pose
#: reward (3) and the distance reward (4), whose learned F differ most in the paper.
DEFAULT_STIMULI: tuple[str, ...] = ("inverse-square",)
DEFAULT_REWARDS: tuple[int, ...] = (1, 3, 4)


def _variant_dir(out: Path, setting: str | None, value: Any) -> Path:
    return out / ("base" if setting is None else f"{setting}={value:g}")


def run_sensitivity(out_dir: str | Path, cfg: LearnConfig | None = None, *,
                    stimuli: Sequence[str] | None = None, rewards: Sequence[int] | None = None,
                    trials: int = DEFAULT_TRIALS, n_jobs: int = 2, scheduler: str | None = None,
                    progress: bool = True, variants: dict[str, tuple[Any, ...]] | None = None) -> dict:
    """Run the one-at-a-time study and write ``DIR/sensitivity.json``; returns its content.

    Parameters
    ----------
    out_dir : path
    cfg : LearnConfig, optional
        The base configuration (default ``LearnConfig()``).
    stimuli, rewards : sequences, optional
        The cells (defaults :data:`DEFAULT_STIMULI`, :data:`DEFAULT_REWARDS`).
    trials : int
        Trials per cell and variant.
    n_jobs, scheduler, progress
        As in :func:`learn.grid.reproduce`.
    variants : dict, optional
        setting -> values (default :data:`VARIANTS`).

    Returns
    -------
    dict
        ``{"base", "reasons", "stimuli", "rewards", "trials", "variants": [{"setting",
        "value", "successes", "trials", "cells": [...]}], "seconds"}``; the base run has
        setting None.
    """
    from .grid import reproduce

    cfg = LearnConfig() if cfg is None else cfg
    variants = VARIANTS if variants is None else variants
    stims = tuple(stimuli or DEFAULT_STIMULI)
    rews = tuple(rewards or DEFAULT_REWARDS)
    out = Path(out_dir)
    runs: list[tuple[str | None, Any, LearnConfig]] = [(None, None, cfg)]
    for setting, values in variants.items():
        if setting not in REASONS:
            raise ValueError(f"`variants` names an unknown setting {shown(setting)}")
        runs += [(setting, v, cfg.replace(**{setting: v})) for v in values if v != getattr(cfg, setting)]
    from tqdm.auto import tqdm

    t0 = time.perf_counter()
    rows = []
    per_run = len(stims) * len(rews) * trials
    bar = tqdm(total=len(runs) * per_run, desc="sensitivity", unit="trial", disable=not progress,
               dynamic_ncols=True)
    with bar:
        for i, (name, value, c) in enumerate(runs, 1):
            bar.set_description(f"variant {i}/{len(runs)} {_variant_dir(out, name, value).name}")
            res = reproduce(_variant_dir(out, name, value), c, stims, rews, trials, n_jobs=n_jobs,
                            scheduler=scheduler, progress=bar if progress else False, figures=False)
            rows.append(_variant_row(name, value, c, res.summary))
    data = {"base": cfg.to_dict(), "reasons": dict(REASONS), "stimuli": list(stims), "rewards": list(rews),
            "trials": trials, "variants": rows, "seconds": time.perf_counter() - t0}
    atomic_write_json(out / "sensitivity.json", data)
    return data


def _variant_row(name: str | None, value: Any, c: LearnConfig, summary: dict) -> dict:
    """One variant's row of ``sensitivity.json`` from its grid summary."""
    cells: list[dict] = []
    for cell in summary["cells"]:
        ret = [r for r in cell["final_return"] if r is not None]
        cells.append({"stimulus": cell["stimulus"], "reward": cell["reward"],
                      "successes": cell["successes"], "trials": cell["trials"],
                      "median_s0": cell["median_s0"],
                      "no_crossing": sum(v is None for v in cell["s0"]),
                      "mean_final_return": statistics.fmean(ret) if ret else None})
    return {"setting": name, "value": value if name is None else getattr(c, name),
            "config_digest": c.digest,
            "successes": sum(x["successes"] for x in cells),
            "trials": sum(x["trials"] for x in cells), "cells": cells}


def sensitivity_table(data: dict) -> str:
    """The study as a text table: one row per variant, successes and median s0 per cell."""
    cells = [(c["stimulus"], c["reward"]) for c in data["variants"][0]["cells"]]
    head = f"{'setting':<24}" + "".join(f"{s[:11]} r{r:<14}" for s, r in cells) + "total"
    lines = [head, "-" * len(head)]
    for row in data["variants"]:
        name = "base" if row["setting"] is None else f"{row['setting']} = {row['value']:g}"
        parts = []
        for c in row["cells"]:
            med = "no s0" if c["median_s0"] is None else f"s0 {c['median_s0']:.2f}"
            parts.append(f"{c['successes']}/{c['trials']} {med:<9}".ljust(26))
        lines.append(f"{name:<24}" + "".join(parts) + f"{row['successes']}/{row['trials']}")
    lines.append("(successes under bv.check / trials, median zero crossing s0 of the learned F)")
    return "\n".join(lines)
