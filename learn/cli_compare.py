"""``bvlearn compare`` and ``bvlearn noise-sweep``, listed in :data:`COMMANDS` for the entry
module :mod:`learn.cli`.

Examples
--------
>>> [c.name for c in COMMANDS]
['compare', 'noise-sweep']
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

from bvtheory import cli_common as bvcli
from bvtheory.cli_common import command
from bvtheory.rollout import shown

from .cli_common import add_config_options, config_from_args
from .config import PAPER_TRIALS
from .rewards import REWARDS


def _entries_arg(p: argparse.ArgumentParser, default: str) -> None:
    from .compare import ENTRIES

    p.add_argument("--entry", action="append", choices=list(ENTRIES),
                   help=f"a learner entry (repeatable; default {default})")


@command("compare", "run each learner (paper FD, exact gradient, monotone family with each gradient, CMA-ES, "
         "random search, and PPO with the [rl] extra: minutes per trial) on the grid with the same budget, seeds "
         "and check; write compare.json and compare.md",
         "bvlearn compare --out runs/compare --jobs 2   # or: --entry paper-fd --entry cma --trials 3")
def cmd_compare(args: argparse.Namespace) -> int:
    from .compare import compare
    from .config import PAPER_STIMULI

    if args.learner or args.gradient or args.family != "rbf":
        raise ValueError("`--learner`, `--gradient` and `--family` are set by each entry of `bvlearn compare`; "
                         "choose entries with `--entry`")
    cfg = config_from_args(args)
    res = compare(args.out, cfg, args.entry, args.stimulus or PAPER_STIMULI, args.reward or sorted(REWARDS),
                  args.trials, n_jobs=args.jobs, progress=not args.json)
    if args.json:
        bvcli.print_json(res.to_dict())
    else:
        print(res.table())
    bvcli.wrote(Path(args.out) / "compare.json")
    bvcli.wrote(Path(args.out) / "compare.md")
    return 0


@cmd_compare.options
def _compare_args(p: argparse.ArgumentParser) -> None:
    from .config import PAPER_STIMULI

    bvcli.add_output(p, "--out", "dir", required=True, help="output folder (one resumable grid per entry)")
    _entries_arg(p, "all")
    p.add_argument("--trials", type=int, default=PAPER_TRIALS, help=f"trials per cell (default {PAPER_TRIALS})")
    p.add_argument("--stimulus", action="append", choices=PAPER_STIMULI, help="a stimulus (repeatable; default both)")
    p.add_argument("--reward", action="append", type=int, choices=sorted(REWARDS),
                   help="a reward 1-4 (repeatable; default all)")
    p.add_argument("--jobs", type=int, default=2, help="worker processes (default 2)")
    add_config_options(p)


def _cell(text: str) -> tuple[str, int]:
    from .config import PAPER_STIMULI

    try:
        stim, rew = text.rsplit(":", 1)
        r = int(rew)
    except ValueError:
        raise argparse.ArgumentTypeError(f"a cell is STIMULUS:REWARD, got {shown(text)}") from None
    if stim not in PAPER_STIMULI or r not in REWARDS:
        raise argparse.ArgumentTypeError(f"a cell is STIMULUS:REWARD with STIMULUS in {list(PAPER_STIMULI)} and "
                                         f"REWARD in {sorted(REWARDS)}, got {shown(text)}")
    return stim, r


@command("noise-sweep", "train and evaluate under sensor noise of growing intensity, for the paper's learner "
         "and the best one of a comparison; write noise-sweep.json and noise-sweep.png",
         "bvlearn noise-sweep --out runs/noise --compare runs/compare   # or: --entry paper-fd --sigma 0 --sigma 0.1")
def cmd_noise_sweep(args: argparse.Namespace) -> int:
    from .compare import best_entry
    from .noise_sweep import DEFAULT_CELLS, DEFAULT_SIGMAS, noise_sweep

    if args.learner or args.gradient or args.family != "rbf" or args.noise:
        raise ValueError("`--learner`, `--gradient`, `--family` and `--noise` are set by the sweep; "
                         "choose entries with `--entry` (or `--compare DIR`) and levels with `--sigma`")
    entries = list(args.entry or ["paper-fd"])
    if args.compare:
        path = Path(args.compare) / "compare.json"
        try:
            best = best_entry(json.loads(path.read_text()))
        except (OSError, ValueError, KeyError) as exc:
            raise ValueError(f"cannot read the comparison {shown(str(path))}: {exc}") from None
        if best not in entries:
            entries.append(best)
    cfg = config_from_args(args)
    data = noise_sweep(args.out, cfg, entries, args.sigma or DEFAULT_SIGMAS, args.cell or DEFAULT_CELLS,
                       args.trials, n_jobs=args.jobs, progress=not args.json)
    if args.json:
        bvcli.print_json(data)
    else:
        print("sigma      " + "  ".join(f"{s:>6g}" for s in data["sigmas"]))
        for e, s in data["summary"].items():
            print(f"{e:<16} success " + "  ".join(f"{v:6.2f}" for v in s["success_rate"]))
            print(f"{'':<16} dist    " + "  ".join(f"{v:6.3f}" for v in s["median_final_distance"]))
    bvcli.wrote(Path(args.out) / "noise-sweep.json")
    bvcli.wrote(Path(args.out) / "noise-sweep.png")
    return 0


@cmd_noise_sweep.options
def _noise_sweep_args(p: argparse.ArgumentParser) -> None:
    bvcli.add_output(p, "--out", "dir", required=True, help="output folder")
    _entries_arg(p, "paper-fd, plus the best entry of --compare")
    p.add_argument("--compare", metavar="DIR", help="a `bvlearn compare` folder: add its best entry")
    p.add_argument("--sigma", action="append", type=float, help="a noise intensity (repeatable)")
    p.add_argument("--cell", action="append", type=_cell, metavar="STIMULUS:REWARD",
                   help="a cell (repeatable; default inverse-distance:3)")
    p.add_argument("--trials", type=int, default=PAPER_TRIALS, help=f"trials per cell and sigma ({PAPER_TRIALS})")
    p.add_argument("--jobs", type=int, default=2, help="worker processes (default 2)")
    add_config_options(p)


#: These commands, in the order of ``bvlearn --help`` (joined into :data:`learn.cli.COMMANDS`).
COMMANDS = (cmd_compare, cmd_noise_sweep)
