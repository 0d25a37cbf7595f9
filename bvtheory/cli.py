"""The ``bvtheory`` command line: derive, simulate (and the analysis commands).

Every command takes ``--json`` to print a machine-readable result. Errors are one line
(``bvtheory: error: ...``) with exit status 2, never a traceback.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any, NoReturn

import numpy as np

#: Default connection of the command line: F(s) = 3.5 - s, zero at s0 = 3.5 of S(0) = 4, where
#: the paper's learned networks for rewards 1-3 cross zero (section 3.1).
DEFAULT_CONNECTION = "3.5 - s"
#: Default stimulus of the command line (the paper's inverse-square, g0 = 4, eta = 0.25).
DEFAULT_STIMULUS = "inverse-square"
#: Endings of ``--connection`` that mean a file even when it does not exist (so the error says
#: "cannot read connection file", not "cannot parse the expression").
CONNECTION_SUFFIXES = (".json", ".csv", ".npy", ".npz")
#: Default output folder for figures.
DEFAULT_OUT = Path("bvtheory-out")

COMMANDS: dict[str, Any] = {}
_PARSERS: list[Callable[[Any], None]] = []


class CLIError(Exception):
    """An error reported as one line."""


def command(name: str, help: str, example: str) -> Callable:
    """Register ``func(args) -> exit code`` as a sub-command; its ``configure(parser)`` attribute
    (set with :func:`arguments`) adds the options."""

    def deco(func: Callable) -> Callable:
        COMMANDS[name] = func
        func.cli_name, func.cli_help, func.cli_example = name, help, example  # type: ignore[attr-defined]
        return func

    return deco


def arguments(func: Callable[[argparse.ArgumentParser], None]) -> Callable:
    """Attach an option-adding function to the last registered command."""
    last = list(COMMANDS.values())[-1]
    last.configure = func  # type: ignore[attr-defined]
    return func


# --------------------------------------------------------------------------- shared options


def add_vehicle_options(p: argparse.ArgumentParser) -> None:
    from .vehicle import DEFAULT_D, DEFAULT_DELTA

    # --stimulus, --delta, --d default to None: "not given", so that a trial file passed as
    # --connection supplies them (vehicle_from_args); the defaults below apply otherwise.
    p.add_argument("--stimulus", default=None,
                   help="built-in name (inverse-square, inverse-distance) or an expression in x, y "
                        f"(default: a trial file's stimulus, else {DEFAULT_STIMULUS}, g0 = 4, eta = 0.25)")
    p.add_argument("--source", type=float, nargs=2, default=(0.0, 0.0), metavar=("X", "Y"),
                   help="source of an expression stimulus (default 0 0)")
    p.add_argument("--connection", default=DEFAULT_CONNECTION,
                   help="a connection file (JSON of any type, a bvlearn trial file, a table as CSV 's,F' / "
                        ".npy / .npz, a PyTorch state_dict .npz; read by content) or an expression in s "
                        f"(default: {DEFAULT_CONNECTION!r})")
    p.add_argument("--delta", type=float, default=None,
                   help=f"sensor separation (default: a trial file's, else {DEFAULT_DELTA})")
    p.add_argument("--d", type=float, default=None, help=f"wheelbase (default: a trial file's, else {DEFAULT_D})")


def trial_of(args: argparse.Namespace) -> dict | None:
    """The dict of the ``bvlearn`` trial file given as ``--connection``, or None (cached on ``args``)."""
    if not hasattr(args, "_trial"):
        from .connection import is_trial

        data = None
        path = Path(args.connection)
        if path.is_file():
            try:
                data = json.loads(path.read_text())
            except (OSError, UnicodeDecodeError, json.JSONDecodeError):
                data = None
        args._trial = data if is_trial(data) else None
    return args._trial


def from_trial(args: argparse.Namespace, names: dict[str, tuple[Any, Any]]) -> list[str]:
    """Fill the options ``names`` (option -> (value in the trial file or None, default)) that the
    user left unset (None): from the trial file if it has them, else the default. Returns the
    options taken from the trial, as ``"name = value"``."""
    taken = []
    for name, (value, default) in names.items():
        if getattr(args, name) is None:
            setattr(args, name, default if value is None else value)
            if value is not None:
                taken.append(f"{name.replace('_', ' ')} = {value}")
    return taken


def say_from_trial(args: argparse.Namespace, taken: list[str]) -> None:
    """One line on stderr naming what came from the trial file."""
    if taken:
        print(f"using the trial's {', '.join(taken)} from {args.connection} (override with the options)",
              file=sys.stderr)


def vehicle_from_args(args: argparse.Namespace, also: dict[str, tuple[Any, Any]] | None = None) -> Any:
    """The vehicle of the options of :func:`add_vehicle_options`. When ``--connection`` is a
    ``bvlearn`` trial file, the stimulus and the geometry (delta, d) the user did not give come
    from it, and one line on stderr says so; ``also`` names more options to fill the same way
    (option -> (value in the trial or None, default), e.g. the check's settings)."""
    from .connection import Connection, load_connection
    from .stimulus import STIMULI, Stimulus
    from .vehicle import DEFAULT_D, DEFAULT_DELTA, Vehicle

    trial = trial_of(args) or {}
    geometry = trial.get("vehicle", {})
    taken = from_trial(args, {"stimulus": (trial.get("stimulus"), DEFAULT_STIMULUS),
                              "delta": (geometry.get("delta"), DEFAULT_DELTA),
                              "d": (geometry.get("d"), DEFAULT_D), **(also or {})})
    say_from_trial(args, taken)
    S = STIMULI[args.stimulus]() if args.stimulus in STIMULI else Stimulus.from_expr(
        args.stimulus, tuple(args.source))
    text = args.connection
    path = Path(text)
    F = load_connection(text) if path.is_file() or path.suffix.lower() in CONNECTION_SUFFIXES else \
        Connection.from_expr(text)  # type: ignore[attr-defined]
    return Vehicle(S, F, delta=args.delta, d=args.d)


def print_json(data: Any) -> None:
    print(json.dumps(data, indent=2, allow_nan=False))


def wrote(path: Path | str, what: str = "wrote") -> None:
    print(f"{what} {path}", file=sys.stderr)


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
    fmt = (lambda m: m.latex()) if args.latex else str
    print("Two-sensor model (eqs. 2-3), x_r/l = x -/+ (delta/2) e_p, e_p = (-sin theta, cos theta):")
    print(fmt(ts))
    print("\nContinuous model (eq. 1), derived by expanding eq. 2 in delta, G = F(S(x, y)):")
    print(fmt(co))
    print("\nNeglected terms: speed  delta^2 * (" + str(der.speed[2]) + ") + O(delta^4)")
    print("                 omega  delta^3 * (" + str(der.turn_rate[3]) + ") + O(delta^5)")
    return 0


@arguments
def _derive_args(p: argparse.ArgumentParser) -> None:
    p.add_argument("--latex", action="store_true", help="print LaTeX instead of plain text")


# --------------------------------------------------------------------------- simulate


def default_start_poses(stimulus: Any, n: int = 8, radius: float = 4.0) -> np.ndarray:
    """n start poses on a circle of ``radius`` about the source, headings turned 45 degrees away
    from the source direction alternately left and right (a fan that shows the steering)."""
    cx, cy = stimulus.source
    phi = np.linspace(0.0, 2 * np.pi, n, endpoint=False)
    to_src = np.arctan2(-np.sin(phi), -np.cos(phi))
    turn = np.where(np.arange(n) % 2 == 0, np.pi / 4, -np.pi / 4)
    return np.column_stack([cx + radius * np.cos(phi), cy + radius * np.sin(phi), to_src + turn])


@command("simulate", "integrate the vehicle from start poses and draw the trajectories",
         "bvtheory simulate --stimulus inverse-distance --connection F.json --t-final 40 "
         "--plot paths.png --json")
def cmd_simulate(args: argparse.Namespace) -> int:
    from .integrate import simulate

    veh = vehicle_from_args(args)
    poses = np.array(args.pose, float) if args.pose else default_start_poses(veh.stimulus)
    t0 = time.perf_counter()
    traj = simulate(veh, poses, args.t_final, model=args.model, method=args.method, dt=args.dt)
    elapsed = time.perf_counter() - t0
    dist = traj.distance_to(veh.stimulus.source)[:, -1]
    out = Path(args.plot) if args.plot else DEFAULT_OUT / "trajectory.png"
    if not args.no_plot:
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt

        ax = traj.plot()
        out.parent.mkdir(parents=True, exist_ok=True)
        ax.figure.savefig(out, dpi=120, bbox_inches="tight")
        plt.close(ax.figure)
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


@arguments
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
    p.add_argument("--plot", metavar="FILE", help=f"figure path (default {DEFAULT_OUT}/trajectory.png)")
    p.add_argument("--no-plot", action="store_true", help="do not draw a figure")


# --------------------------------------------------------------------------- main


class OneLineParser(argparse.ArgumentParser):
    """argparse, but a usage error is one line (what is wrong and where to look), not the whole
    usage block; sub-command parsers inherit it."""

    def error(self, message: str) -> NoReturn:
        self.exit(2, f"{self.prog}: error: {message} (see `{self.prog} --help`)\n")


def build_parser(prog: str = "bvtheory", commands: dict[str, Any] | None = None,
                 description: str = "Braitenberg vehicle 3a: models, simulation and analysis.",
                 ) -> argparse.ArgumentParser:
    commands = COMMANDS if commands is None else commands
    parser = OneLineParser(prog=prog, description=description)
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    sub.required = True
    for name, func in commands.items():
        p = sub.add_parser(name, help=func.cli_help, description=func.cli_help,
                           epilog=f"example:\n  {func.cli_example}",
                           formatter_class=argparse.RawDescriptionHelpFormatter)
        p.add_argument("--json", action="store_true", help="print the result as JSON")
        if hasattr(func, "configure"):
            func.configure(p)
        p.set_defaults(_func=func)
    return parser


def run(parser: argparse.ArgumentParser, argv: Sequence[str] | None) -> int:
    args = parser.parse_args(argv)
    try:
        return int(args._func(args))
    except (ValueError, TypeError, CLIError, ArithmeticError, OSError) as exc:
        msg = str(exc).splitlines()[0] if str(exc) else type(exc).__name__
        print(f"{parser.prog}: error: {msg}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print(f"{parser.prog}: interrupted", file=sys.stderr)
        return 130


def main(argv: Sequence[str] | None = None) -> int:
    # The analysis commands register themselves on import.
    from . import cli_analysis  # noqa: F401

    return run(build_parser(), argv)


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
