"""The ``bvlearn`` command line: train one trial, reproduce the paper's grid, sensitivity study.

Built on :mod:`bvtheory.cli` (``build_parser`` and ``run``: one-line errors with exit status 2,
``--help`` with an example, ``--json`` on every command), with its own command table.

Examples
--------
>>> sorted(COMMANDS)
['compare', 'noise-sweep', 'reproduce', 'sensitivity', 'train']
"""

from __future__ import annotations

import argparse
import sys
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

from bvtheory import cli as bvcli

from .config import PAPER_TRIALS, LearnConfig
from .rewards import REWARDS

#: bvlearn's commands (name -> function), read by :func:`bvtheory.cli.build_parser`.
COMMANDS: dict[str, Any] = {}
#: Default output folder of ``bvlearn train``.
DEFAULT_TRAIN_OUT = Path("bvlearn-out")


def command(name: str, help: str, example: str) -> Callable:
    """:func:`bvtheory.cli.command`, registering in bvlearn's :data:`COMMANDS` instead."""

    def deco(func: Callable) -> Callable:
        bvcli.command(name, help, example)(func)
        COMMANDS[name] = bvcli.COMMANDS.pop(name)
        return func

    return deco


def arguments(func: Callable[[argparse.ArgumentParser], None]) -> Callable:
    """Attach an option-adding function to the last command registered in :data:`COMMANDS`."""
    list(COMMANDS.values())[-1].configure = func
    return func


def _add_config_options(p: argparse.ArgumentParser) -> None:
    cfg = LearnConfig()
    g = p.add_argument_group("learning settings (defaults and reasons: learn/config.py, summary.json)")
    g.add_argument("--iterations", type=int, default=cfg.iterations, help=f"hill-climbing steps ({cfg.iterations})")
    g.add_argument("--n-rollouts", type=int, default=cfg.n_rollouts,
                   help=f"common start poses per return estimate ({cfg.n_rollouts})")
    g.add_argument("--t-final", type=float, default=cfg.t_final, help=f"roll-out horizon t_f ({cfg.t_final:g})")
    g.add_argument("--n-kernels", type=int, default=cfg.n_kernels, help=f"RBF kernels N ({cfg.n_kernels})")
    g.add_argument("--first-step", type=float, default=cfg.first_step,
                   help=f"length of the first step, fixes a0 ({cfg.first_step:g})")
    g.add_argument("--basin-samples", type=int, default=cfg.basin_samples,
                   help=f"start poses of the check's basin estimate, 0 skips it ({cfg.basin_samples})")
    g.add_argument("--base-seed", type=int, default=cfg.base_seed, help=f"root of every seed ({cfg.base_seed})")
    from .learner import LEARNERS, get_learner

    get_learner("fd")  # registers the other learners (learn.learners)
    g.add_argument("--learner", choices=sorted(LEARNERS),
                   help="learner (default fd, the paper's; exact = eq. 6 with the exact gradient)")
    g.add_argument("--gradient", choices=("fd", "exact"),
                   help="gradient of eq. 6: central finite differences (the paper's) or exact (reverse mode)")
    g.add_argument("--family", choices=("rbf", "monotone"), default=cfg.family,
                   help="connection family: the paper's RBF or the monotone family valid by construction "
                        f"({cfg.family})")
    g.add_argument("--noise", type=float, default=cfg.noise, metavar="SIGMA",
                   help=f"sensor-noise intensity during training ({cfg.noise:g}: none)")
    g.add_argument("--delta", type=float, default=cfg.delta, help=f"sensor separation delta ({cfg.delta:g})")
    g.add_argument("--d", type=float, default=cfg.d, help=f"wheelbase d ({cfg.d:g})")
    from .config import PRESETS

    g.add_argument("--preset", choices=sorted(PRESETS),
                   help="a named configuration of learn/config.py PRESETS (e.g. unit-gradient: issue 15's "
                        "reimplementation); options given with a value other than their default override it")


def _learner_from_args(args: argparse.Namespace) -> str:
    learner, gradient = getattr(args, "learner", None), getattr(args, "gradient", None)
    if gradient is None:
        return learner or "fd"
    if learner is None or learner == gradient:
        return gradient
    raise ValueError(f"`--gradient {gradient}` contradicts `--learner {learner}`; give one of them")


def check_learning_size(cfg: LearnConfig) -> LearnConfig:
    """Refuse a configuration whose trials cannot start, before any is started
    (:func:`bvtheory.integrate.check_sizes`): more kernels than the generated code can hold in
    reasonable time, or a table of start poses per return call ((2N + 1) M poses x 4 numbers)
    that does not fit in memory. Long runs that fit are not refused: they show their progress."""
    from bvtheory.integrate import check_sizes

    n = cfg.n_kernels + (1 if cfg.family == "monotone" else 0)
    check_sizes("one trial", f"{2 * n + 1} returns x {cfg.n_rollouts} start poses per iteration", kernels=n,
                array_bytes=float(2 * n + 1) * cfg.n_rollouts * 4 * 8,
                fix="take fewer `--n-rollouts` or `--n-kernels`", array="a table of start poses")
    return cfg


def config_from_args(args: argparse.Namespace) -> LearnConfig:
    """A :class:`LearnConfig` with the command line's settings (on top of ``--preset`` if given),
    refused if a trial would not fit (:func:`check_learning_size`)."""
    cfg = _config_from_options(args)
    name = getattr(args, "preset", None)
    if not name:
        return check_learning_size(cfg)
    from .config import preset

    default = LearnConfig()
    changed = {f: getattr(cfg, f) for f in default.to_dict() if getattr(cfg, f) != getattr(default, f)}
    return check_learning_size(preset(name).replace(**changed))


def _config_from_options(args: argparse.Namespace) -> LearnConfig:
    return LearnConfig(iterations=args.iterations, n_rollouts=args.n_rollouts, t_final=args.t_final,
                       n_kernels=args.n_kernels, first_step=args.first_step,
                       basin_samples=args.basin_samples, base_seed=args.base_seed,
                       learner=_learner_from_args(args), family=getattr(args, "family", "rbf"),
                       noise=getattr(args, "noise", 0.0), delta=getattr(args, "delta", LearnConfig().delta),
                       d=getattr(args, "d", LearnConfig().d))


# --------------------------------------------------------------------------- train


@command("train", "learn F(s) for one trial (stimulus, reward, seed = trial index), check the learned "
         "vehicle, write the trial JSON and its figure",
         "bvlearn train --stimulus inverse-square --reward 3 --seed 0 --out runs/one")
def cmd_train(args: argparse.Namespace) -> int:
    from tqdm.auto import tqdm

    from bvtheory._io import atomic_write_json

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


@arguments
def _train_args(p: argparse.ArgumentParser) -> None:
    from .trial import PAPER_STIMULI

    p.add_argument("--stimulus", choices=PAPER_STIMULI, default="inverse-square")
    p.add_argument("--reward", type=int, choices=sorted(REWARDS), default=1,
                   help="1 stimulus sum, 2 stimulus sum penalising perpendicular headings, 3 pose, "
                        "4 inverse-square distance")
    p.add_argument("--seed", type=int, default=0,
                   help="trial index K: the run repeats trial K of `bvlearn reproduce` bit for bit (default 0)")
    p.add_argument("--out", default=str(DEFAULT_TRAIN_OUT), help=f"output folder (default {DEFAULT_TRAIN_OUT})")
    _add_config_options(p)


# --------------------------------------------------------------------------- reproduce


@command("reproduce", "run (or resume) the paper's grid: stimuli x rewards x trials, in parallel; "
         "write every trial, summary.json and one figure per cell, and print the table",
         "bvlearn reproduce --out runs/paper --jobs 2   # or: --trials 3 --stimulus inverse-square "
         "--reward 1 --reward 4 --scheduler tcp://host:8786")
def cmd_reproduce(args: argparse.Namespace) -> int:
    from .grid import reproduce
    from .trial import PAPER_STIMULI

    cfg = config_from_args(args)
    res = reproduce(args.out, cfg, args.stimulus or PAPER_STIMULI, args.reward or sorted(REWARDS),
                    args.trials, n_jobs=args.jobs, scheduler=args.scheduler, progress=not args.json,
                    figures=not args.no_figures)
    if args.json:
        bvcli.print_json(res.to_dict())
    else:
        from .grid import verdict_table

        print(res.table())
        print(verdict_table({res.summary.get("preset") or "this run": res.summary}))
        print(f"{res.trials_run} trials run, {res.trials_reused} reused, {res.wall_seconds:.1f} s")
    timing = res.summary.get("timing", {})
    if timing.get("n_jobs") not in (None, args.jobs):
        print(f"bvlearn: --jobs {args.jobs}: {timing['n_jobs']} worker process(es) used (at most one per trial "
              f"to run, {res.trials_run}, and per CPU, {timing.get('cpus_available')})", file=sys.stderr)
    bvcli.wrote(Path(args.out) / "summary.json")
    if res.figures:
        bvcli.wrote(Path(args.out) / "figures")
    return 0


@arguments
def _reproduce_args(p: argparse.ArgumentParser) -> None:
    from .trial import PAPER_STIMULI

    p.add_argument("--out", required=True, help="output folder (resumed if it holds finished trials)")
    p.add_argument("--trials", type=int, default=PAPER_TRIALS, help=f"trials per cell (default {PAPER_TRIALS})")
    p.add_argument("--stimulus", action="append", choices=PAPER_STIMULI,
                   help="a stimulus (repeatable; default both)")
    p.add_argument("--reward", action="append", type=int, choices=sorted(REWARDS),
                   help="a reward 1-4 (repeatable; default all)")
    p.add_argument("--jobs", type=int, default=2,
                   help="worker processes (default 2; at most one per trial to run and per CPU)")
    p.add_argument("--scheduler", metavar="ADDRESS", help="Dask distributed scheduler address (instead of --jobs)")
    p.add_argument("--no-figures", action="store_true", help="do not draw the per-cell figures")
    _add_config_options(p)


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


@arguments
def _sensitivity_args(p: argparse.ArgumentParser) -> None:
    from .sensitivity import DEFAULT_TRIALS
    from .trial import PAPER_STIMULI

    p.add_argument("--out", required=True, help="output folder (one resumable grid per variant)")
    p.add_argument("--trials", type=int, default=DEFAULT_TRIALS,
                   help=f"trials per cell and variant (default {DEFAULT_TRIALS})")
    p.add_argument("--stimulus", action="append", choices=PAPER_STIMULI,
                   help="a stimulus (repeatable; default both)")
    p.add_argument("--reward", action="append", type=int, choices=sorted(REWARDS),
                   help="a reward (repeatable; default 1, 3 and 4)")
    p.add_argument("--jobs", type=int, default=2, help="worker processes (default 2)")
    p.add_argument("--scheduler", metavar="ADDRESS", help="Dask distributed scheduler address")
    _add_config_options(p)


# --------------------------------------------------------------------------- compare, noise-sweep

from . import cli_compare  # noqa: E402, F401  (registers "compare" and "noise-sweep")

# --------------------------------------------------------------------------- main


def build_parser() -> argparse.ArgumentParser:
    return bvcli.build_parser("bvlearn", COMMANDS, "Reinforcement learning of F(s) for Braitenberg "
                              "vehicle 3a: the paper's experiments, every learned F checked by bv.check.")


def main(argv: Sequence[str] | None = None) -> int:
    return bvcli.run(build_parser(), argv)


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
