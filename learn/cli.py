"""The ``bvlearn`` command line: train one trial, reproduce the paper's grid (or verify a committed
one), print its tables, sensitivity study (and ``compare``, ``noise-sweep`` of
:mod:`learn.cli_compare`).

Built on :mod:`bvtheory.cli_common` (``build_parser`` and ``run``: one-line errors with exit
status 2, ``--help`` with an example, ``--json`` on every command), with its own command table
:data:`COMMANDS`; the learning settings' options are :mod:`learn.cli_common`'s.

Examples
--------
>>> sorted(COMMANDS)
['compare', 'noise-sweep', 'reproduce', 'sensitivity', 'tables', 'train']
"""

from __future__ import annotations

import argparse
import sys
from collections.abc import Sequence
from pathlib import Path

from bvtheory import cli_common as bvcli
from bvtheory.cli_common import Command, command, table

from . import cli_compare
from .cli_common import add_config_options, config_from_options
from .cli_common import check_learning_size as check_learning_size  # re-exported (was defined here)
from .cli_common import config_from_args as config_from_args  # re-exported (was defined here)
from .config import PAPER_TRIALS
from .rewards import REWARDS

#: Default output folder of ``bvlearn train``.
DEFAULT_TRAIN_OUT = Path("bvlearn-out")


# --------------------------------------------------------------------------- train


@command("train", "learn F(s) for one trial (stimulus, reward, seed = trial index), check the learned "
         "vehicle, write the trial JSON and its figure",
         "bvlearn train --stimulus inverse-square --reward 3 --seed 0 --out runs/one")
def cmd_train(args: argparse.Namespace) -> int:
    from tqdm.auto import tqdm

    from bvtheory.files import atomic_write_json

    from .figures import cell_figure, figure_path
    from .grid import trial_path
    from .trial import run_trial

    cfg = config_from_args(args)
    out = Path(args.out)
    with tqdm(total=cfg.iterations, desc="iterations", unit="it", disable=args.json) as bar:
        def progress(k: int, r: float) -> None:
            bar.set_postfix(R=f"{r:.4g}", refresh=False)
            bar.update(1)

        res = run_trial(args.stimulus, args.reward, args.seed, cfg, progress=progress)
    data = res.to_dict()
    path = atomic_write_json(trial_path(out, res.stimulus, res.reward, res.trial), data)
    if "mlp" in res.result.extra:   # PPO: the learned F as its own MLP file, for bvtheory check --connection
        bvcli.wrote(atomic_write_json(path.with_suffix(".mlp.json"), res.result.extra["mlp"]))
    fig = figure_path(out, res.stimulus, res.reward)
    cell_figure([data], fig, cfg)
    if args.json:
        bvcli.print_json(data)
    else:
        print(res)
    bvcli.wrote(path)
    bvcli.wrote(fig)
    return 0


@cmd_train.options
def _train_args(p: argparse.ArgumentParser) -> None:
    from .config import PAPER_STIMULI

    p.add_argument("--stimulus", choices=PAPER_STIMULI, default="inverse-square")
    p.add_argument("--reward", type=int, choices=sorted(REWARDS), default=1,
                   help="1 stimulus sum, 2 stimulus sum penalising perpendicular headings, 3 pose, "
                        "4 inverse-square distance")
    p.add_argument("--seed", type=int, default=0,
                   help="trial index K: the run repeats trial K of `bvlearn reproduce` bit for bit (default 0)")
    bvcli.add_output(p, "--out", "dir", default=str(DEFAULT_TRAIN_OUT),
                     help=f"output folder (default {DEFAULT_TRAIN_OUT})")
    add_config_options(p)


# --------------------------------------------------------------------------- reproduce


@command("reproduce", "run (or resume) the paper's grid: stimuli x rewards x trials, in parallel; "
         "write every trial, summary.json and one figure per cell, and print the table; with --verify DIR, "
         "re-run trials of a committed grid and compare them with its digests (exit status 1 if any differs)",
         "bvlearn reproduce --out runs/paper --jobs 2   # or: --trials 3 --stimulus inverse-square "
         "--reward 1 --reward 4 --scheduler tcp://host:8786; or: --verify docs/results/paper-grid --trials 2")
def cmd_reproduce(args: argparse.Namespace) -> int:
    from .config import PAPER_STIMULI
    from .grid import reproduce

    if args.verify:
        return _verify(args)
    if args.learning_only:
        raise ValueError("`--learning-only` belongs to `--verify DIR`")
    if not args.out:
        raise ValueError("`--out` is required (the output folder), unless `--verify DIR` compares with a "
                         "committed grid")
    cfg = config_from_args(args)
    trials = PAPER_TRIALS if args.trials is None else args.trials
    res = reproduce(args.out, cfg, args.stimulus or PAPER_STIMULI, args.reward or sorted(REWARDS),
                    trials, n_jobs=args.jobs, scheduler=args.scheduler, progress=not args.json,
                    figures=not args.no_figures, command=" ".join(["bvlearn", *sys.argv[1:]]) if sys.argv else None)
    if args.json:
        bvcli.print_json(res.to_dict())
    else:
        from .grid import verdict_table

        print(res.table())
        print(verdict_table({res.summary.get("preset") or "this run": res.summary}))
        print(f"{res.trials_run} trials run, {res.trials_reused} reused, {res.wall_seconds:.1f} s")
        from .grid import timing_text

        print(timing_text(res.summary.get("timing", {})))
    timing = res.summary.get("timing", {})
    if timing.get("n_jobs") not in (None, args.jobs):
        print(f"bvlearn: --jobs {args.jobs}: {timing['n_jobs']} worker process(es) used (at most one per trial "
              f"to run, {res.trials_run}, and per CPU, {timing.get('cpus_available')})", file=sys.stderr)
    bvcli.wrote(Path(args.out) / "summary.json")
    if res.figures:
        bvcli.wrote(Path(args.out) / "figures")
    return 0


def _verify(args: argparse.Namespace) -> int:
    """``reproduce --verify DIR``: the configuration is the committed summary's, so learning
    settings other than ``--preset`` (which picks the summary) are refused."""
    from .config import LearnConfig
    from .verify import verify

    if config_from_options(args) != LearnConfig():
        raise ValueError("`--verify` re-runs trials with the committed summary's own settings; drop the learning "
                         "options (only --preset, to pick the summary, --trials, --stimulus, --reward, --jobs, --out)")
    if args.scheduler:
        raise ValueError("`--verify` runs the trials here (--jobs); drop `--scheduler`")
    if args.learning_only and args.out:
        raise ValueError("`--learning-only` writes no trial files; drop `--out`")
    res = verify(args.verify, preset=args.preset, stimuli=args.stimulus, rewards=args.reward, trials=args.trials,
                 out_dir=args.out, n_jobs=args.jobs, progress=not args.json, learning_only=args.learning_only)
    if args.json:
        bvcli.print_json(res.to_dict())
    else:
        print(res.report())
    return 0 if res.ok else 1


@cmd_reproduce.options
def _reproduce_args(p: argparse.ArgumentParser) -> None:
    from .config import PAPER_STIMULI

    bvcli.add_output(p, "--out", "dir", help="output folder (resumed if it holds finished trials); required unless "
                                              "--verify")
    p.add_argument("--verify", metavar="DIR",
                   help="a committed grid (a folder of <preset>-summary.json, e.g. docs/results/paper-grid, or one "
                        "summary file): re-run its trials (all, or those --trials/--stimulus/--reward select; "
                        "--preset picks the summary, default 'default') in a temporary folder (or --out) and "
                        "compare the learned weights, returns and verdicts with its digests; exit status 1 if any "
                        "differs")
    p.add_argument("--learning-only", action="store_true",
                   help="with --verify: re-run only the learning and compare the learned weights and returns, not "
                        "the verdicts (seconds per trial instead of minutes)")
    p.add_argument("--trials", type=int, default=None,
                   help=f"trials per cell (default {PAPER_TRIALS}; with --verify: every trial of the summary)")
    p.add_argument("--stimulus", action="append", choices=PAPER_STIMULI,
                   help="a stimulus (repeatable; default both)")
    p.add_argument("--reward", action="append", type=int, choices=sorted(REWARDS),
                   help="a reward 1-4 (repeatable; default all)")
    p.add_argument("--jobs", type=int, default=2,
                   help="worker processes (default 2; at most one per trial to run and per CPU)")
    p.add_argument("--scheduler", metavar="ADDRESS", help="Dask distributed scheduler address (instead of --jobs)")
    p.add_argument("--no-figures", action="store_true", help="do not draw the per-cell figures")
    add_config_options(p)


# --------------------------------------------------------------------------- tables


@command("tables", "print the reproduction tables (successes per cell, both verdicts, failure counts) rendered "
         "from committed grid summaries, with the commit and command that produced them",
         "bvlearn tables docs/results/paper-grid")
def cmd_tables(args: argparse.Namespace) -> int:
    from .report import load_summaries, render, write_blocks

    if args.write and args.check:
        raise ValueError("`--write FILE` and `--check FILE`: give one (--check only compares)")
    if args.write or args.check:
        target = args.write or args.check
        changed = write_blocks(target, args.dir, args.preset, check=bool(args.check))
        if args.check:
            print(f"{target}: the tables blocks are {'NOT ' if changed else ''}what `bvlearn tables {args.dir}` "
                  f"renders{' (rewrite them with --write)' if changed else ''}")
            return 1 if changed else 0
        print(f"{target}: tables blocks {'rewritten' if changed else 'already current'}")
        return 0
    if args.json:
        bvcli.print_json(load_summaries(args.dir, args.preset))
    else:
        sys.stdout.write(render(args.dir, args.preset))
    return 0


@cmd_tables.options
def _tables_args(p: argparse.ArgumentParser) -> None:
    from .config import PRESETS

    p.add_argument("dir", metavar="DIR", help="folder of <preset>-summary.json files (python -m learn.verdicts writes "
                                              "them; the committed ones: docs/results/paper-grid)")
    p.add_argument("--preset", action="append", choices=sorted(PRESETS),
                   help="a preset (repeatable; default every one found)")
    bvcli.add_output(p, "--write", "file", metavar="FILE",
                     help="rewrite the blocks between `<!-- tables:begin NAME -->` and `<!-- tables:end NAME -->` "
                          "in FILE (NAME: successes, verdicts or all; e.g. README.md) instead of printing")
    p.add_argument("--check", metavar="FILE",
                   help="say whether FILE's tables blocks are what DIR renders; exit status 1 if not")


# --------------------------------------------------------------------------- sensitivity


@command("sensitivity", "vary one learning setting at a time (n_kernels, t_final, first_step, "
         "perturbation, n_rollouts, delta) on a small grid; write sensitivity.json and print a table",
         "bvlearn sensitivity --out runs/sens --trials 3 --reward 1 --reward 4")
def cmd_sensitivity(args: argparse.Namespace) -> int:
    from .sensitivity import run_sensitivity, sensitivity_table

    cfg = config_from_args(args)
    data = run_sensitivity(args.out, cfg, stimuli=args.stimulus or None, rewards=args.reward or None,
                           trials=args.trials, n_jobs=args.jobs, scheduler=args.scheduler,
                           progress=not args.json)
    if args.json:
        bvcli.print_json(data)
    else:
        print(sensitivity_table(data))
    bvcli.wrote(Path(args.out) / "sensitivity.json")
    return 0


@cmd_sensitivity.options
def _sensitivity_args(p: argparse.ArgumentParser) -> None:
    from .config import PAPER_STIMULI
    from .sensitivity import DEFAULT_TRIALS

    bvcli.add_output(p, "--out", "dir", required=True, help="output folder (one resumable grid per variant)")
    p.add_argument("--trials", type=int, default=DEFAULT_TRIALS,
                   help=f"trials per cell and variant (default {DEFAULT_TRIALS})")
    p.add_argument("--stimulus", action="append", choices=PAPER_STIMULI,
                   help="a stimulus (repeatable; default both)")
    p.add_argument("--reward", action="append", type=int, choices=sorted(REWARDS),
                   help="a reward (repeatable; default 1, 3 and 4)")
    p.add_argument("--jobs", type=int, default=2, help="worker processes (default 2)")
    p.add_argument("--scheduler", metavar="ADDRESS", help="Dask distributed scheduler address")
    add_config_options(p)


# --------------------------------------------------------------------------- the table, main

#: bvlearn's commands (name -> :class:`~bvtheory.cli_common.Command`), in the order of ``--help``.
#: A new command: defined in a command module, listed here (or in its module's ``COMMANDS``).
COMMANDS: dict[str, Command] = table([cmd_train, cmd_reproduce, cmd_tables, cmd_sensitivity, *cli_compare.COMMANDS])


def build_parser() -> argparse.ArgumentParser:
    return bvcli.build_parser("bvlearn", COMMANDS, "Reinforcement learning of F(s) for Braitenberg "
                              "vehicle 3a: the paper's experiments, every learned F checked by bv.check.")


def main(argv: Sequence[str] | None = None) -> int:
    return bvcli.run(build_parser(), argv)


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
