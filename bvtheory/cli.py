"""The ``bvtheory`` command line: derive, simulate (and the analysis commands of
:mod:`bvtheory.cli_analysis`).

Every command takes ``--json`` to print a machine-readable result. Errors are one line
(``bvtheory: error: ...``) with exit status 2, never a traceback. This is the entry module: it
joins the command modules' ``COMMANDS`` into :data:`COMMANDS` and builds the parser from it
(:mod:`bvtheory.cli_common`); no command module imports it.
"""

from __future__ import annotations

import argparse
import sys
import time
from collections.abc import Sequence
from pathlib import Path

import numpy as np

from . import cli_analysis
from .cli_common import API_NAMES as API_NAMES  # re-exported: the names bvtheory.cli had before cli_common
from .cli_common import CONNECTION_FILE_SUFFIXES as CONNECTION_FILE_SUFFIXES
from .cli_common import DEFAULT_CONNECTION as DEFAULT_CONNECTION
from .cli_common import DEFAULT_OUT as DEFAULT_OUT
from .cli_common import DEFAULT_STIMULUS as DEFAULT_STIMULUS
from .cli_common import PROGRESS_DELAY as PROGRESS_DELAY
from .cli_common import CLIError as CLIError
from .cli_common import Command as Command
from .cli_common import OneLineParser as OneLineParser
from .cli_common import add_output as add_output
from .cli_common import add_vehicle_options as add_vehicle_options
from .cli_common import build_parser as _build_parser
from .cli_common import command as command
from .cli_common import connection_from_arg as connection_from_arg
from .cli_common import connection_source as connection_source
from .cli_common import default_start_poses as default_start_poses
from .cli_common import from_trial as from_trial
from .cli_common import print_json as print_json
from .cli_common import progress_line as progress_line
from .cli_common import run as run
from .cli_common import say_from_trial as say_from_trial
from .cli_common import stimulus_from_arg as stimulus_from_arg
from .cli_common import table as table
from .cli_common import trial_of as trial_of
from .cli_common import vehicle_from_args as vehicle_from_args
from .cli_common import wrote as wrote
from .files import check_output_file

# --------------------------------------------------------------------------- derive


@command("derive", "print the two-sensor model (eqs. 2-3) and the continuous model (eq. 1) "
         "derived from it", "bvtheory derive --latex")
def cmd_derive(args: argparse.Namespace) -> int:
    from .model import continuous, derive_continuous, two_sensor

    ts, co, der = two_sensor(), continuous(), derive_continuous()
    if args.json:
        print_json({"two_sensor": [str(e) for e in ts.rhs], "continuous": [str(e) for e in co.rhs],
                    "two_sensor_latex": ts.latex(), "continuous_latex": co.latex(),
                    "speed_series": [str(c) for c in der.speed],
                    "turn_rate_series": [str(c) for c in der.turn_rate]})
        return 0
    if args.latex:
        import sympy as sp

        print(r"\paragraph{Two-sensor model (eqs.~2--3)} $x_{r/l} = x \mp (\delta/2)\, e_p$, "
              r"$e_p = (-\sin\theta, \cos\theta)$:")
        print(r"\[" + ts.latex() + r"\]")
        print(r"\paragraph{Continuous model (eq.~1)} derived by expanding eq.~2 in $\delta$, "
              r"$G = F(S(x, y))$:")
        print(r"\[" + co.latex() + r"\]")
        print(r"\paragraph{Neglected terms}")
        print(r"\[\begin{aligned}")
        print(r"v &: \delta^2 \left(" + sp.latex(der.speed[2]) + r"\right) + O(\delta^4) \\")
        print(r"\omega &: \delta^3 \left(" + sp.latex(der.turn_rate[3]) + r"\right) + O(\delta^5)")
        print(r"\end{aligned}\]")
        return 0
    print("Two-sensor model (eqs. 2-3), x_r/l = x -/+ (delta/2) e_p, e_p = (-sin theta, cos theta):")
    print(ts)
    print("\nContinuous model (eq. 1), derived by expanding eq. 2 in delta, G = F(S(x, y)):")
    print(co)
    print("\nNeglected terms: speed  delta^2 * (" + str(der.speed[2]) + ") + O(delta^4)")
    print("                 omega  delta^3 * (" + str(der.turn_rate[3]) + ") + O(delta^5)")
    return 0


@cmd_derive.options
def _derive_args(p: argparse.ArgumentParser) -> None:
    p.add_argument("--latex", action="store_true", help="print a LaTeX fragment (headings as \\paragraph, equations in "
                                                       "display math) instead of plain text")


# --------------------------------------------------------------------------- simulate


@command("simulate", "integrate the vehicle from start poses and draw the trajectories",
         "bvtheory simulate --stimulus inverse-distance --connection F.json --t-final 40 "
         "--plot paths.png --json")
def cmd_simulate(args: argparse.Namespace) -> int:
    from .integrate import simulate

    out = Path(args.plot) if args.plot else DEFAULT_OUT / "trajectory.png"
    if not args.no_plot and not args.plot:   # the default figure path: its folder is made
        check_output_file(out, "plot", make_parents=True)
    veh = vehicle_from_args(args)
    poses = np.array(args.pose, float) if args.pose else default_start_poses(veh.stimulus)
    t0 = time.perf_counter()
    steps = f"{args.t_final / args.dt:.6g}" if args.dt > 0 else "?"    # (simulate refuses dt <= 0)
    with progress_line(f"bvtheory simulate: {len(poses)} start poses x {steps} steps ({args.model}, "
                       f"{args.method}; the first run of a connection structure compiles)",
                       enabled=None if not args.json else False):
        traj = simulate(veh, poses, args.t_final, model=args.model, method=args.method, dt=args.dt)
    elapsed = time.perf_counter() - t0
    dist = traj.distance_to(veh.stimulus.source)[:, -1]
    if not args.no_plot:
        import matplotlib

        matplotlib.use("Agg")

        from ._attractor import attractor
        from .plot import save_figure, simulate_figure

        try:
            rest = attractor(veh, args.model)
        except (ValueError, ArithmeticError):   # no rest set to draw; the trajectories still are
            rest = None
        ax = simulate_figure(traj, args.stimulus, args.connection, rest_set=rest)
        save_figure(ax.figure, out, dpi=120, bbox_inches="tight")
        wrote(out)
    result = {"vehicle": veh.to_dict(), "model": args.model, "method": args.method, "dt": args.dt,
              "t_final": args.t_final, "start_poses": poses.tolist(),
              "final_poses": traj.final.tolist(), "final_distance": dist.tolist(),
              "seconds": elapsed, "figure": None if args.no_plot else str(out)}
    if args.json:
        print_json(result)
    else:
        print(f"{len(poses)} start poses, {args.model} model, {args.method}, dt = {args.dt}, "
              f"t_final = {args.t_final} ({elapsed:.2f} s)")
        for p, q, r in zip(poses, traj.final, dist):
            print(f"  from ({p[0]:+.2f}, {p[1]:+.2f}, {p[2]:+.2f})  to ({q[0]:+.3f}, {q[1]:+.3f})"
                  f"  distance to source {r:.3f}")
    return 0


@cmd_simulate.options
def _simulate_args(p: argparse.ArgumentParser) -> None:
    from .integrate import METHODS, PAPER_DT
    from .model import MODELS

    add_vehicle_options(p)
    p.add_argument("--pose", type=float, nargs=3, action="append", metavar=("X", "Y", "THETA"),
                   help="a start pose (repeatable; default: 8 poses on a circle of radius 4)")
    p.add_argument("--t-final", type=float, default=30.0, help="end time (default 30)")
    p.add_argument("--model", choices=sorted(MODELS), default="two-sensor")
    p.add_argument("--method", choices=list(METHODS), default="euler")
    p.add_argument("--dt", type=float, default=PAPER_DT, help=f"time step (default {PAPER_DT})")
    add_output(p, "--plot", "figure", metavar="FILE",
               help=f"figure path, its format by the suffix (default {DEFAULT_OUT}/trajectory.png)")
    p.add_argument("--no-plot", action="store_true", help="do not draw a figure")


# --------------------------------------------------------------------------- the table, main

#: bvtheory's commands (name -> :class:`~bvtheory.cli_common.Command`), in the order of ``--help``.
#: A new command: defined in a command module, listed here (or in its module's ``COMMANDS``).
COMMANDS: dict[str, Command] = table([cmd_derive, cmd_simulate, *cli_analysis.COMMANDS])


def build_parser(prog: str = "bvtheory", commands: dict[str, Command] | None = None,
                 description: str = "Braitenberg vehicle 3a: models, simulation and analysis.",
                 ) -> argparse.ArgumentParser:
    """The parser of ``commands`` (default :data:`COMMANDS`), see :func:`bvtheory.cli_common.build_parser`."""
    return _build_parser(prog, COMMANDS if commands is None else commands, description)


def main(argv: Sequence[str] | None = None) -> int:
    return run(build_parser(), argv)


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
