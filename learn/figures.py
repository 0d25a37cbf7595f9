"""Figures of the learning experiments, like the paper's Figs. 2-10 (one per grid cell).

Each figure has three panels: trajectories of the learned vehicles (one start pose per trial,
the source marked with the paper's red star), the learned F(s) of every trial of the cell,
and the evolution of the estimated return. A trial keeps the same colour in all three panels;
trials that fail ``bv.check`` are drawn dashed. matplotlib is imported lazily (Agg backend).

Examples
--------
>>> FIGURE_SEED
0
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from bvtheory.connection import connection_from_dict
from bvtheory.sampling import sample_start_poses
from bvtheory.vehicle import Vehicle

from .config import LearnConfig, paper_stimulus
from .rewards import get_reward

#: Seed of the figures' start poses (one per trial, the same in every cell, so figures of
#: different cells are comparable).
FIGURE_SEED = 0
#: The figures simulate this many training horizons t_f, to show where the vehicle comes to rest.
FIGURE_HORIZONS = 2
#: Axis limits: this many half-widths of the training square around the source.
FIGURE_ZOOM = 1.6


def _pyplot() -> Any:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def cell_figure(trials: Sequence[dict], path: str | Path | None = None, cfg: LearnConfig | None = None) -> Any:
    """The figure of one cell from its trial dicts (:meth:`learn.trial.TrialResult.to_dict`).

    Parameters
    ----------
    trials : list of dict
        Trials of ONE (stimulus, reward) cell.
    path : path, optional
        Where to save the PNG (parents created); the figure is closed after saving.
    cfg : LearnConfig, optional
        For the training square and horizon; default ``LearnConfig()``.

    Returns
    -------
    matplotlib.figure.Figure
    """
    import bvtheory as bv
    from bvtheory import plot

    if not trials:
        raise ValueError("`trials` must hold at least one trial")
    cfg = LearnConfig() if cfg is None else cfg
    stim_name, reward = trials[0]["stimulus"], trials[0]["reward"]
    if any(t["stimulus"] != stim_name or t["reward"] != reward for t in trials):
        raise ValueError("`trials` must all belong to one (stimulus, reward) cell")
    plt = _pyplot()
    S = paper_stimulus(stim_name)
    fig, (ax_t, ax_f, ax_r) = plt.subplots(1, 3, figsize=(16.0, 5.0))
    poses0 = sample_start_poses(FIGURE_SEED, len(trials), half_width=cfg.half_width, source=S.source)
    conns = [connection_from_dict(t["connection"]) for t in trials]
    labels = []
    for i, (t, F, p0) in enumerate(zip(trials, conns, poses0)):
        veh = Vehicle(S, F, t["vehicle"]["delta"], t["vehicle"]["d"])
        traj = bv.simulate(veh, p0[None], FIGURE_HORIZONS * cfg.t_final, dt=cfg.dt, on_nonfinite="flag")
        s0 = "no s0" if t["s0"] is None else f"s0 = {t['s0']:.2f}"
        labels.append(f"trial {t['trial']} ({'pass' if t['passed'] else 'FAIL'}, {s0})")
        first = len(ax_t.lines)
        plot.plot_trajectories(traj, ax_t, color=f"C{i % 10}", label=labels[-1], stimulus_contours=(i == 0),
                          sources=[S.source] if i == len(trials) - 1 else [])
        if not t["passed"]:
            ax_t.lines[first].set_linestyle("--")
    h = FIGURE_ZOOM * cfg.half_width
    ax_t.set_aspect("equal", adjustable="box")
    ax_t.set_xlim(S.source[0] - h, S.source[0] + h)
    ax_t.set_ylim(S.source[1] - h, S.source[1] + h)
    ax_t.set_title(f"learned vehicles, {FIGURE_HORIZONS} x t_f = {FIGURE_HORIZONS * cfg.t_final:g}")
    ax_t.legend(loc="upper left", fontsize=6)

    plot.plot_connection(conns, S.peak, ax_f, labels=labels)
    for i, t in enumerate(trials):
        ax_f.lines[i].set_color(f"C{i % 10}")
        if not t["passed"]:
            ax_f.lines[i].set_linestyle("--")
    s_lo = float(np.min(S(*np.meshgrid(*(2 * [np.linspace(-cfg.half_width, cfg.half_width, 41)])))))
    ax_f.axvline(s_lo, color="0.5", ls=":", lw=0.8, label="weakest reading in the training square")
    ax_f.legend(loc="best", fontsize=6)
    ax_f.set_title("learned F(s) (eq. 4)")

    plot.plot_rewards([t["returns"] for t in trials], ax_r, labels=[f"trial {t['trial']}" for t in trials])
    for i in range(len(trials)):
        ax_r.lines[i].set_color(f"C{i % 10}")
    ax_r.set_title("estimated return per iteration")
    n_pass = sum(bool(t["passed"]) for t in trials)
    fig.suptitle(f"{stim_name}, reward {reward} ({get_reward(reward).name}): {n_pass}/{len(trials)} "
                 f"pass bv.check")
    fig.tight_layout()
    if path is not None:
        p = Path(path)
        p.parent.mkdir(parents=True, exist_ok=True)
        fig.savefig(p, dpi=110)
        plt.close(fig)
    return fig


def figure_path(out_dir: str | Path, stimulus: str, reward: int) -> Path:
    """``DIR/figures/<stimulus>-reward-<r>.png``."""
    return Path(out_dir) / "figures" / f"{stimulus}-reward-{reward}.png"
