# Source of notebooks/03-learned-controllers.ipynb: edit this file, then run
# `python -m notebooks.build 03` (with BVTHEORY_RESULTS=DIR to draw a full `bvlearn reproduce` run).

# %% [markdown]
# # 03 · Learned controllers: the paper's Figures 2-10, verified
#
# The paper learns the connection $F(s)$ of vehicle 3a, an RBF network (eq. 4), by hill climbing on
# a sampled return (eqs. 5-6) for two stimuli and four rewards, 10 trials each, and shows the
# successful trials: trajectories with the source (red star) and the learned $F(s)$ curves
# (Figs. 2, 4-10), and the evolution of the reward (Fig. 3). This notebook draws the same figures
# from the output folder of
#
# ```bash
# bvlearn reproduce --out runs/paper          # the whole grid: 2 stimuli x 4 rewards x 10 trials
# BVTHEORY_RESULTS=runs/paper python -m notebooks.build 03
# ```
#
# and re-verifies every learned $F$ with `bv.check`, whose report says why a trial fails. Without
# `BVTHEORY_RESULTS` it runs a tiny grid itself (1 trial of each of the two cells of Fig. 3, with
# fewer iterations), so that it always executes; its figures then show what one short run learns,
# not the paper's statistics. Positions are in the stimulus's length units, times in time units.

# %%
import json
import os
import tempfile
from pathlib import Path

import matplotlib.pyplot as plt
import numpy as np

import bvtheory as bv
import bvtheory.plot as bvplot
from learn.config import LearnConfig
from learn.grid import PAPER_TABLE, load_trial, reproduce, summarize, table, trial_path
from learn.rewards import get_reward
from learn.trial import PAPER_STIMULI, paper_stimulus

#: Figure resolution: small PNGs keep the committed notebooks light.
plt.rcParams.update({"figure.dpi": 80, "savefig.dpi": 80, "figure.figsize": (6.0, 4.0)})
#: The paper's figure of each (stimulus, reward) cell (sections 3.1 and 3.2).
PAPER_FIGURE = {("inverse-square", 1): 2, ("inverse-square", 2): 4, ("inverse-square", 3): 5,
                ("inverse-square", 4): 6, ("inverse-distance", 1): 7, ("inverse-distance", 2): 8,
                ("inverse-distance", 3): 9, ("inverse-distance", 4): 10}
#: The two cells of the paper's Fig. 3 (reward evolution): (a) phototaxis, reward 1; (b) phonotaxis, reward 3.
FIG3_CELLS = (("inverse-square", 1), ("inverse-distance", 3))
#: Settings of the tiny grid run when no results folder is given: the defaults of learn/config.py
#: except fewer hill-climbing steps, so the notebook executes in seconds.
TINY_ITERATIONS = 40

# %%
results = os.environ.get("BVTHEORY_RESULTS")
scratch = None  # the tiny grid's temporary folder, removed at the end
if results:
    out = Path(results).expanduser().resolve()
    if not (out / "summary.json").is_file():
        raise FileNotFoundError(f"BVTHEORY_RESULTS={results}: no summary.json there; run "
                                f"`bvlearn reproduce --out {results}` first")
    stored = json.loads((out / "summary.json").read_text())
    cfg = LearnConfig.from_dict(stored["config"])
    cells = [(c["stimulus"], c["reward"], c["trial_indices"]) for c in stored["cells"]]
    print(f"results: folder {out.name!r} from BVTHEORY_RESULTS ({sum(len(k) for *_, k in cells)} trials in "
          f"{len(cells)} cells, configuration digest {stored['config_digest']})")
else:
    scratch = tempfile.TemporaryDirectory(prefix="bvtheory-notebook-03-")
    out = Path(scratch.name)
    cfg = LearnConfig(iterations=TINY_ITERATIONS)
    for stim, rew in FIG3_CELLS:
        reproduce(out, cfg, stimuli=[stim], rewards=[rew], trials=1, n_jobs=1, progress=False, figures=False)
    cells = [(stim, rew, [0]) for stim, rew in FIG3_CELLS]
    print(f"no BVTHEORY_RESULTS: ran a tiny grid (1 trial x {len(cells)} cells, {TINY_ITERATIONS} iterations) "
          "in a temporary folder")
trials = {}
for s, r, ks in cells:
    loaded = {k: load_trial(trial_path(out, s, r, k), cfg, s, r, k) for k in ks}
    bad = [k for k, t in loaded.items() if t is None]
    assert not bad, f"{s}, reward {r}: trial file(s) {bad} unreadable or from another configuration"
    trials[(s, r)] = list(loaded.values())
print("configuration:", json.dumps({k: v for k, v in cfg.to_dict().items() if v is not None}))

# %% [markdown]
# ## Successes per cell, next to the paper's
#
# A trial succeeds when `bv.check` passes: $F > 0$ and $F' < 0$ proved (interval arithmetic) on the
# readings the vehicle meets before it stops, the zero crossing $s_0 \ge 0.75\,S(0)$, and at least
# 90% of sampled start poses reaching the attractor. The paper's criterion was the same in words
# ("taking positive values, having a negative slope, and they become zero close to the stimulus
# maximum"); its counts are out of 10. Why this project's counts differ from the paper's, cell by
# cell (rewards 1-2 learn no zero crossing, rising slivers of F near the weakest readings), is worked
# out in `docs/learning.md`; the reports at the end of this notebook give each trial's reasons.

# %%
stims = [s for s in PAPER_STIMULI if any(c[0] == s for c in cells)]
rews = sorted({r for _, r, _ in cells})
summary = summarize(out, cfg, stimuli=stims, rewards=rews, trials=sorted({k for *_, ks in cells for k in ks}))
summary["cells"] = [c for c in summary["cells"] if c["trials"] > 0]
print(table(summary))

# %% [markdown]
# ## The paper's Figures 2 and 4-10
#
# One figure per cell. Left: one trajectory of each learned vehicle (two-sensor model, the paper's
# Euler with $dt = 0.05$, twice the training horizon), from start poses drawn as in training, with
# the source as a red star. Right: the learned $F(s)$ of the same trials, in the same colours; the
# vehicle stops where $F$ crosses zero, at the level set $S(\mathbf{x}) = s_0$. The paper shows only
# the successful trials; here they are drawn solid and the trials that fail `bv.check` are added
# thin and dashed, so that nothing is hidden. A trial has the same colour in both panels.

# %%
def cell_figure(stim, rew, ts):
    S = paper_stimulus(stim)
    ok = [t for t in ts if t["passed"]]
    poses0 = bv.sample_start_poses(0, len(ts), half_width=cfg.half_width, source=S.source)
    fig, (ax_t, ax_f) = plt.subplots(1, 2, figsize=(11, 4.6))
    s_grid = np.linspace(0.0, S.peak, 400)
    for i, (t, p0) in enumerate(zip(ts, poses0)):
        F = bv.connection_from_dict(t["connection"])
        veh = bv.Vehicle(S, F, t["vehicle"]["delta"], t["vehicle"]["d"])
        tr = bv.simulate(veh, p0, 2 * cfg.t_final, dt=cfg.dt, on_nonfinite="flag")
        colour, style, lw = f"C{i % 10}", ("-" if t["passed"] else "--"), (1.3 if t["passed"] else 0.8)
        s0 = "no s0" if t["s0"] is None else f"s0 = {t['s0']:.2f}"
        lab = f"trial {t['trial']} ({s0})" + ("" if t["passed"] else ", failed")
        ax_t.plot(tr.poses[:, 0], tr.poses[:, 1], style, color=colour, lw=lw, label=lab)
        ax_t.plot(*p0[:2], "o", color=colour, ms=3)
        ax_f.plot(s_grid, F(s_grid), style, color=colour, lw=lw, label=lab)
    bvplot.mark_sources(ax_t, S.sources)
    h = 1.6 * cfg.half_width
    ax_t.set_xlim(-h, h)
    ax_t.set_ylim(-h, h)
    ax_t.set_aspect("equal", adjustable="box")
    ax_t.set_xlabel("x (length units)")
    ax_t.set_ylabel("y (length units)")
    ax_t.set_title(f"trajectories (dot: start), t <= {2 * cfg.t_final:g}")
    ax_t.legend(loc="upper left", fontsize=7)
    ax_f.axhline(0.0, color="k", lw=0.6)
    ax_f.axvline(S.peak, color="red", ls=":", lw=0.8, label=f"S(source) = {S.peak:g}")
    ax_f.set_xlabel("stimulus reading s (stimulus units)")
    ax_f.set_ylabel("F(s) (wheel speed, length units / time unit)")
    ax_f.set_title("learned connections F(s) (RBF, eq. 4)")
    ax_f.legend(loc="upper right", fontsize=7)
    paper = PAPER_TABLE.get((stim, rew))
    paper = f"{paper}/10" if isinstance(paper, int) else paper
    fig.suptitle(f"Fig. {PAPER_FIGURE[(stim, rew)]}: {stim} stimulus, reward {rew} ({get_reward(rew).name}): "
                 f"{len(ok)}/{len(ts)} successful (paper: {paper})", fontsize=10)
    plt.tight_layout()
    plt.show()


for (stim, rew), ts in sorted(trials.items(), key=lambda kv: PAPER_FIGURE[kv[0]]):
    cell_figure(stim, rew, ts)

# %% [markdown]
# ## Fig. 3 and the reward evolution of every cell
#
# The estimated return (eq. 5, sampled over the training start poses) at each hill-climbing
# iteration. The paper's Fig. 3 shows (a) a phototaxis trial with reward 1 and (b) a phonotaxis trial
# with reward 3; the returns of different rewards have different scales, so each cell has its own
# axes. Every trial is drawn; failed ones dashed.

# %%
keys = sorted(trials, key=lambda k: (k not in FIG3_CELLS, PAPER_FIGURE[k]))
ncol = min(4, len(keys))
nrow = int(np.ceil(len(keys) / ncol))
fig, axes = plt.subplots(nrow, ncol, figsize=(3.6 * ncol, 3.0 * nrow), squeeze=False)
for ax, key in zip(axes.flat, keys):
    ts = trials[key]
    for i, t in enumerate(ts):
        r = np.asarray(t["returns"])
        ax.plot(np.arange(1, r.size + 1), r, "-" if t["passed"] else "--", color=f"C{i % 10}", lw=0.9,
                label=f"trial {t['trial']}" + ("" if t["passed"] else " (failed)"))
    tag = f"Fig. 3({'ab'[FIG3_CELLS.index(key)]}): " if key in FIG3_CELLS else ""
    ax.set_title(f"{tag}{key[0]}, reward {key[1]}", fontsize=8)
    ax.set_xlabel("learning iteration k")
    ax.set_ylabel("estimated return R (eq. 5)")
    if len(ts) <= 3:
        ax.legend(fontsize=6)
for ax in axes.flat[len(keys):]:
    ax.set_visible(False)
plt.tight_layout()
plt.show()

# %% [markdown]
# ## Verifying every learned $F$ with `bv.check`
#
# Each learned vehicle is checked again here, from its JSON alone, with the settings of its trial
# (the same basin sample seed), and the verdict must agree with the one stored when the trial ended.
# The report names each condition, its proof or counterexample, and the reasons for a failure.

# %%
agree = 0
for (stim, rew), ts in sorted(trials.items(), key=lambda kv: PAPER_FIGURE[kv[0]]):
    print(f"=== Fig. {PAPER_FIGURE[(stim, rew)]}: {stim}, reward {rew} ===")
    for t in ts:
        veh = bv.Vehicle(paper_stimulus(stim), bv.connection_from_dict(t["connection"]),
                         t["vehicle"]["delta"], t["vehicle"]["d"])
        rep = bv.check(veh, basin_samples=cfg.basin_samples, seed=t["seed"]["check_seed"],
                       region_half_width=cfg.half_width)
        agree += rep.passed == t["passed"]
        print(f"--- trial {t['trial']}: {'PASSED' if rep.passed else 'FAILED'} "
              f"(stored verdict: {'passed' if t['passed'] else 'failed'})")
        print(rep)
n = sum(len(ts) for ts in trials.values())
print(f"\n{agree}/{n} re-checked verdicts agree with the stored ones")
assert agree == n
if scratch is not None:
    scratch.cleanup()
