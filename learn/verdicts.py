"""The paper's experiment judged two ways, for every preset: one command for the summaries, the
tables and the figures.

``python -m learn.verdicts --results DIR --docs docs/results/paper-grid --figures docs/figures
--write README.md --write docs/learning.md`` runs (or resumes) the grid of every preset of
:data:`learn.config.PRESETS` into ``DIR/<preset>`` with :func:`learn.grid.reproduce`, then writes
into ``--docs``:

* ``<preset>-summary.json``: each run's ``summary.json`` (small: no trial files), with the digest
  of every trial (:mod:`learn.digests`: the learned weights and returns bit for bit, the
  verdicts) that ``bvlearn reproduce --verify`` compares a re-run with, and its provenance;
* ``verdicts.md``: the tables of :func:`learn.report.render` (``bvlearn tables``: per preset and
  cell the successes, the paper's count, ours under the paper's criterion, under ``bv.check``,
  repaired, the long-horizon fraction, the per-condition failure counts, where the summaries
  came from) and the timing of the invocation;
* ``paper-criterion-vs-check-<preset>.png`` (in ``--figures``, default ``--docs``): a learned F
  that the paper's criterion accepts and ``bv.check`` rejects, with the readings where F' > 0
  marked, its repair, and its vehicles (:func:`disagreement_figure`);

and with ``--write FILE`` rewrites the tables blocks of FILE from the new summaries
(:func:`learn.report.write_blocks`): one command regenerates the summaries, their digests and
every table the docs show.

Everything but the timing and the provenance is a pure function of the trial files, so a re-run
on the same code writes the same tables.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from bvtheory.files import atomic_write_json, atomic_write_text

from .config import PRESETS, LearnConfig, preset
from .grid import load_trial, reproduce, trial_path, verdict_table
from .report import failure_table as failure_table  # re-exported (defined here before)
from .report import render, write_blocks

#: File name prefix of the figures of a trial the two verdicts disagree on.
FIGURE_PREFIX = "paper-criterion-vs-check"
def pick_disagreement(out_dir: str | Path, summary: dict, cfg: LearnConfig) -> dict | None:
    """The first trial (in grid order) that the paper's criterion accepts and bv.check rejects,
    preferring one that fails (iii) only; None if there is none."""
    cands = []
    for c in summary["cells"]:
        for k, pc, ok in zip(c["trial_indices"], c["paper_criterion"], c["passed"]):
            if pc and not ok:
                d = load_trial(trial_path(out_dir, c["stimulus"], c["reward"], k), cfg, c["stimulus"], c["reward"], k)
                if d is not None:
                    cands.append(d)
    if not cands:
        return None
    only3 = [d for d in cands if d["check_detail"]["failed"] == ["monotonicity"]]
    return (only3 or cands)[0]


def disagreement_figure(trial: dict, cfg: LearnConfig, path: str | Path | None = None) -> Any:
    """A learned F accepted by the paper's criterion and rejected by bv.check, and its vehicles.

    Left: the trial's criterion start poses over t_f (solid) and on to 5 t_f (faint), with the
    points where a sensor reads in an interval where F' > 0 in red. Right: the learned F with
    those intervals shaded, the readings met, s0, 0.75 S(0), and the repaired F.
    """
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    import bvtheory as bv
    from bvtheory.connection import connection_from_dict
    from bvtheory.sampling import sample_start_poses

    from .config import paper_stimulus
    from .paper_criterion import CRITERION_POSES, LONG_HORIZONS, NEAR_FRACTION, sensor_readings

    S = paper_stimulus(trial["stimulus"])
    F = connection_from_dict(trial["connection"])
    veh = bv.Vehicle(S, F, trial["vehicle"]["delta"], trial["vehicle"]["d"])
    seed = trial["seed"]["check_seed"]
    poses0 = sample_start_poses(seed, CRITERION_POSES, half_width=cfg.half_width, source=S.source)
    n_tf = int(round(cfg.t_final / cfg.dt))
    traj = bv.simulate(veh, poses0, LONG_HORIZONS * cfg.t_final, dt=cfg.dt, on_nonfinite="flag")
    rising = (trial["check_detail"].get("rising") or {}).get("intervals", [])
    fig, (ax_t, ax_f) = plt.subplots(1, 2, figsize=(13.0, 5.5))
    for p in traj.poses:
        ax_t.plot(p[n_tf:, 0], p[n_tf:, 1], color="0.8", lw=0.6)
    for p in traj.poses:
        ax_t.plot(p[: n_tf + 1, 0], p[: n_tf + 1, 1], color="C0", lw=0.8)
        ax_t.plot(p[0, 0], p[0, 1], "o", color="C0", ms=2.5)
    read = sensor_readings(veh, traj.poses[:, : n_tf + 1])
    hit = np.zeros(read.shape[:2], bool)
    for a, b in rising:
        hit |= ((read >= a) & (read <= b)).any(axis=-1)
    pts = traj.poses[:, : n_tf + 1][hit]
    ax_t.plot(pts[:, 0], pts[:, 1], ".", color="red", ms=2.5, label="a sensor reads where F' > 0")
    th = np.linspace(0, 2 * np.pi, 200)
    try:  # the "near" circle S = 0.75 S(0) of the radial built-ins
        from scipy.optimize import brentq

        r_near = brentq(lambda r: float(S.value(S.source[0] + r, S.source[1])) - NEAR_FRACTION * S.peak, 1e-9, 50)
        ax_t.plot(S.source[0] + r_near * np.cos(th), S.source[1] + r_near * np.sin(th), "k:", lw=0.8,
                  label=f"S = {NEAR_FRACTION:g} S(0)")
    except ValueError:
        pass
    ax_t.plot(*S.source, "*", color="red", ms=12)
    h = 1.6 * cfg.half_width
    ax_t.set_xlim(S.source[0] - h, S.source[0] + h)
    ax_t.set_ylim(S.source[1] - h, S.source[1] + h)
    ax_t.set_aspect("equal", adjustable="box")
    lh = trial["long_horizon"]
    ax_t.set_title(f"{CRITERION_POSES} start poses: t_f = {cfg.t_final:g} (blue), to {LONG_HORIZONS} t_f (grey); "
                   f"near at t_f {lh['near_at_tf']:.0%}, and at {LONG_HORIZONS} t_f {lh['near_at_tf_and_long']:.0%}",
                   fontsize=8)
    ax_t.legend(loc="upper left", fontsize=7)

    s = np.linspace(0.0, S.peak, 800)
    ax_f.plot(s, F(s), color="C0", lw=1.5, label="learned F")
    if trial.get("repair"):
        G = connection_from_dict(trial["repair"]["connection"])
        ax_f.plot(s, G(s), color="C2", ls="--", lw=1.2,
                  label=f"repaired F (max abs diff {trial['repair']['max_distance']:.2f}; "
                        f"passes bv.check: {trial['repair']['passed']})")
    for i, (a, b) in enumerate(rising):
        ax_f.axvspan(a, b, color="red", alpha=0.25, label="F' > 0 (bv.check's (iii) fails)" if i == 0 else None)
    lo, hi = trial["paper_criterion"]["readings"]
    ax_f.axvspan(lo, hi, color="0.92", zorder=0, label="readings met on [0, t_f]")
    ax_f.axvline(trial["check"]["s_lo"], color="0.4", ls=":", lw=0.8, label="weakest reading in the square")
    ax_f.axvline(0.75 * S.peak, color="k", ls="-.", lw=0.8, label="0.75 S(0)")
    ax_f.axhline(0.0, color="k", lw=0.6)
    if trial["paper_criterion"]["s0"] is not None:
        ax_f.plot(trial["paper_criterion"]["s0"], 0.0, "kx", ms=8, label=f"s0 = {trial['paper_criterion']['s0']:.2f}")
    ax_f.set_xlabel("stimulus s")
    ax_f.set_ylabel("F(s)")
    r = trial["check_detail"].get("rising") or {}
    share = "" if not r else (f"; {r['poses_meeting']:.0%} of start poses meet F' > 0, "
                              f"{r['time_share']:.1%} of their time")
    ax_f.set_title(f"paper's criterion: PASS; bv.check: FAIL ({', '.join(trial['check_detail']['failed'])}){share}",
                   fontsize=8)
    ax_f.legend(loc="best", fontsize=7)
    fig.suptitle(f"{trial['stimulus']}, reward {trial['reward']}, trial {trial['trial']} "
                 f"(delta = {veh.delta:g}, d = {veh.d:g})")
    fig.tight_layout()
    if path is not None:
        from bvtheory.plot import save_figure

        save_figure(fig, path, dpi=110)
    return fig


def run(results: str | Path, docs: str | Path, presets: Sequence[str] = tuple(PRESETS), n_jobs: int = 2,
        progress: bool = True, figures: str | Path | None = None,
        write: Sequence[str | Path] = ()) -> dict[str, dict]:
    """Run or resume every preset's grid into ``results/<preset>`` and write the docs (module doc);
    the figures go to ``figures`` (default ``docs``); then the tables blocks of every file in
    ``write`` are rendered anew (:func:`learn.report.write_blocks`, e.g. README.md)."""
    out = Path(docs)
    fig_dir = out if figures is None else Path(figures)
    command = (f"python -m learn.verdicts --results {Path(results).as_posix()} --docs {out.as_posix()}"
               + (f" --figures {Path(figures).as_posix()}" if figures is not None else "")
               + "".join(f" --preset {name}" for name in presets if tuple(presets) != tuple(PRESETS))
               + "".join(f" --write {Path(w).as_posix()}" for w in write))
    summaries: dict[str, dict] = {}
    walls: dict[str, float] = {}
    for name in presets:
        cfg = preset(name)
        t0 = time.perf_counter()
        res = reproduce(Path(results) / name, cfg, n_jobs=n_jobs, progress=progress, figures=False, command=command)
        walls[name] = time.perf_counter() - t0
        summaries[name] = res.summary
        atomic_write_json(out / f"{name}-summary.json", res.summary)
        trial = pick_disagreement(Path(results) / name, res.summary, cfg)
        if trial is not None:
            disagreement_figure(trial, cfg, fig_dir / f"{FIGURE_PREFIX}-{name}.png")
    text = ["# The paper's experiment, reproduced and judged two ways", "",
            f"Written by `{command}`; `bvlearn tables {out.as_posix()}` prints the same tables.", "",
            render(out),
            "Timing of this invocation (reused trials are not re-run; the sum of the trial times comes from "
            "the trial files, i.e. from the run that computed them; shared machine):", ""]
    for name in presets:
        t = summaries[name].get("timing", {})
        text.append(f"* {name}: {t.get('trials_run', '?')} trials run, {t.get('trials_reused', '?')} reused, "
                    f"{walls[name]:.0f} s wall; sum of trial times {t.get('trial_seconds_total', 0):.0f} s")
    atomic_write_text(out / "verdicts.md", "\n".join(text) + "\n")
    for path in write:
        write_blocks(path, out)
    return summaries


def main(argv: Sequence[str] | None = None) -> int:
    from bvtheory import cli_common as bvcli
    from bvtheory.files import check_output_file

    from .report import block_names

    prog = "python -m learn.verdicts"
    p = argparse.ArgumentParser(prog=prog, description=__doc__.splitlines()[0])
    bvcli.add_output(p, "--results", "dir", required=True, help="folder of the raw runs (one sub-folder per preset)")
    bvcli.add_output(p, "--docs", "dir", required=True, help="where the table, the summaries and the figures go")
    bvcli.add_output(p, "--figures", "dir", help="where the disagreement figures go (default: --docs)")
    p.add_argument("--write", action="append", default=[], metavar="FILE",
                   help="then rewrite the tables blocks of FILE from the new summaries (`bvlearn tables DOCS "
                        "--write FILE`; repeatable: README.md, docs/learning.md)")
    p.add_argument("--preset", action="append", choices=sorted(PRESETS), help="a preset (repeatable; default all)")
    p.add_argument("--jobs", type=int, default=2, help="worker processes (default 2)")
    args = p.parse_args(argv)
    try:
        bvcli.check_outputs(args)
        for path in args.write:
            check_output_file(path, "--write")
            if not Path(path).is_file():
                raise ValueError(f"`--write`: no file {path!r}; give a Markdown file holding a "
                                 "`<!-- tables:begin NAME -->` block (README.md, docs/learning.md)")
            if not block_names(Path(path).read_text()):
                raise ValueError(f"`--write`: {path!r} holds no `<!-- tables:begin NAME -->` block")
        if args.jobs < 1:
            raise ValueError(f"`--jobs` must be a whole number >= 1, got {args.jobs}")
    except (ValueError, OSError) as exc:
        print(f"{prog}: {exc}", file=sys.stderr)
        return 2
    summaries = run(args.results, args.docs, args.preset or tuple(PRESETS), args.jobs, figures=args.figures,
                    write=args.write)
    print(verdict_table(summaries))
    print(json.dumps({k: v.get("complete") for k, v in summaries.items()}), file=sys.stderr)
    return 0


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
