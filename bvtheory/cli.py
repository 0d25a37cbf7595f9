"""The ``bvtheory`` command line: derive, simulate (and the analysis commands).

Every command takes ``--json`` to print a machine-readable result. Errors are one line
(``bvtheory: error: ...``) with exit status 2, never a traceback.
"""

from __future__ import annotations

import argparse
import difflib
import json
import os
import re
import sys
import threading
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
#: Default output folder for figures.
DEFAULT_OUT = Path("bvtheory-out")

#: Suffixes that make a ``--connection`` value a file (any other value is an expression in s);
#: a value written ``@PATH`` is a file whatever its name. Other file formats add their suffix here.
CONNECTION_FILE_SUFFIXES: tuple[str, ...] = (".json", ".csv", ".npy", ".npz")
#: Seconds of silence before a long command shows a progress line on a terminal (stderr).
PROGRESS_DELAY = 1.0

#: API argument names whose command-line option has another name (API name -> option dest), so
#: an error from the API names the option (the others share their name with the option).
API_NAMES = {"poses0": "pose", "region_half_width": "region", "n_jobs": "jobs"}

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
    from .stimulus import STIMULI
    from .vehicle import DEFAULT_D, DEFAULT_DELTA

    # --stimulus, --delta, --d default to None: "not given", so that a trial file passed as
    # --connection supplies them (vehicle_from_args); the defaults below apply otherwise.
    p.add_argument("--stimulus", default=None,
                   help=f"built-in name ({', '.join(sorted(STIMULI))}) or an expression in x, y "
                        f"(default: a trial file's stimulus, else {DEFAULT_STIMULUS}, g0 = 4, eta = 0.25)")
    p.add_argument("--source", type=float, nargs=2, default=(0.0, 0.0), metavar=("X", "Y"),
                   help="source of an expression stimulus (default 0 0)")
    p.add_argument("--connection", default=DEFAULT_CONNECTION,
                   help="a connection file (JSON of any type, a bvlearn trial file, a table as CSV 's,F' / .npy / "
                        ".npz, a PyTorch state_dict .npz; read by content): a value ending in "
                        f"{', '.join(CONNECTION_FILE_SUFFIXES)} or written @FILE; any other value is an "
                        f"expression in s, whatever files exist (default: {DEFAULT_CONNECTION!r})")
    p.add_argument("--delta", type=float, default=None,
                   help=f"sensor separation (default: a trial file's, else {DEFAULT_DELTA})")
    p.add_argument("--d", type=float, default=None, help=f"wheelbase (default: a trial file's, else {DEFAULT_D})")



def connection_source(text: str) -> tuple[str, str]:
    """How a ``--connection`` value is read: ``("file", path)`` or ``("expr", text)``.

    The rule looks at the text only, never at the file system, so the same value means the same
    thing in every folder: ``@PATH`` is the file PATH; a value ending in one of
    :data:`CONNECTION_FILE_SUFFIXES` (any case) is a file; everything else is an expression in s.

    >>> connection_source("F.json"), connection_source("@s"), connection_source("s")
    (('file', 'F.json'), ('file', 's'), ('expr', 's'))
    """
    if text.startswith("@"):
        if not text[1:]:
            raise ValueError("`--connection @` names no file; write @FILE")
        return "file", text[1:]
    if text.strip().lower().endswith(CONNECTION_FILE_SUFFIXES):
        return "file", text.strip()
    return "expr", text


def _option_error(exc: ValueError, option: str) -> ValueError:
    """``exc`` with the parser's internal argument name (`` `expr` ``) replaced by ``option``."""
    return ValueError(str(exc).replace("`expr`", f"`{option}`"))


#: A value with the shape of a name (letters, digits, - and _), as a mistyped built-in has.
_NAME_LIKE = re.compile(r"^[A-Za-z_][A-Za-z0-9_-]*$")
#: A value with the shape of a file name: a name with a suffix of letters, or a path.
_FILE_LIKE = re.compile(r"^[\w.~-]*[/\\][\w./\\~-]*$|^[\w~-]+\.[A-Za-z]\w*$")


def stimulus_from_arg(text: str, source: Sequence[float] = (0.0, 0.0)) -> Any:
    """The ``--stimulus`` value: a built-in name, else an expression in x, y. A value shaped like a
    name that is neither gets the list of built-in names and the closest one."""
    from .stimulus import STIMULI, Stimulus

    if text in STIMULI:
        return STIMULI[text]()
    try:
        return Stimulus.from_expr(text, tuple(source))
    except ValueError as exc:
        if _NAME_LIKE.match(text.strip()) and "not allowed" in str(exc):
            close = difflib.get_close_matches(text.strip(), list(STIMULI), n=1, cutoff=0.5)
            hint = f"did you mean {close[0]!r}? " if close else ""
            raise ValueError(f"`--stimulus {text}` is not a built-in stimulus; {hint}built-in names: "
                             f"{', '.join(sorted(STIMULI))}; or give an expression in x, y") from None
        raise _option_error(exc, "--stimulus") from None


def connection_from_arg(text: str) -> Any:
    """The ``--connection`` value, read by :func:`connection_source`."""
    from .connection import Connection, load_connection

    kind, value = connection_source(text)
    if kind == "file":
        return load_connection(value)
    try:
        return Connection.from_expr(value)  # type: ignore[attr-defined]
    except ValueError as exc:
        if _FILE_LIKE.match(value.strip()):
            raise ValueError(f"`--connection {value}` is read as an expression in s and does not parse; a "
                             f"connection file must end in {', '.join(CONNECTION_FILE_SUFFIXES)} or be "
                             f"written @FILE") from None
        raise _option_error(exc, "--connection") from None


def trial_of(args: argparse.Namespace) -> dict | None:
    """The dict of the ``bvlearn`` trial file given as ``--connection``, or None (cached on ``args``)."""
    if not hasattr(args, "_trial"):
        from .connection import is_trial

        data = None
        kind, value = connection_source(args.connection)
        path = Path(value)
        if kind == "file" and path.is_file():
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
    (option -> (value in the trial or None, default), e.g. the check's settings). A connection with
    more kernels than any command can handle in reasonable time is refused here, before simulate,
    attractor or check start on it."""
    from .integrate import check_sizes
    from .vehicle import DEFAULT_D, DEFAULT_DELTA, Vehicle

    trial = trial_of(args) or {}
    geometry = trial.get("vehicle", {})
    taken = from_trial(args, {"stimulus": (trial.get("stimulus"), DEFAULT_STIMULUS),
                              "delta": (geometry.get("delta"), DEFAULT_DELTA),
                              "d": (geometry.get("d"), DEFAULT_D), **(also or {})})
    say_from_trial(args, taken)
    S = stimulus_from_arg(args.stimulus, args.source)
    F = connection_from_arg(args.connection)
    check_sizes("--connection", "", kernels=int(F.n_params), fix="use fewer kernels")
    return Vehicle(S, F, delta=args.delta, d=args.d)


class progress_line:
    """A one-line progress display on stderr for long work without steps to count: after
    :data:`PROGRESS_DELAY` s of silence it shows ``what ... N s`` and updates it every second;
    only on a terminal and not with ``--json`` (``enabled``); cleared when the work ends.

    >>> with progress_line("integrating", enabled=False) as p:
    ...     p.set("still integrating")
    """

    def __init__(self, what: str, *, enabled: bool | None = None, stream: Any = None,
                 delay: float = PROGRESS_DELAY, interval: float = 1.0):
        self.stream = sys.stderr if stream is None else stream
        if enabled is None:
            enabled = bool(getattr(self.stream, "isatty", lambda: False)())
        self.what, self.enabled, self.delay, self.interval = what, enabled, delay, interval
        self._stop = threading.Event()
        self._thread: threading.Thread | None = None
        self._shown = False
        self._t0 = 0.0

    def set(self, what: str) -> None:
        """Change the text (the next update shows it)."""
        self.what = what

    def _run(self) -> None:
        if self._stop.wait(self.delay):
            return
        while True:
            self.stream.write(f"\r{self.what} ... {time.perf_counter() - self._t0:.0f} s\x1b[K")
            self.stream.flush()
            self._shown = True
            if self._stop.wait(self.interval):
                return

    def __enter__(self) -> progress_line:
        self._t0 = time.perf_counter()
        if self.enabled:
            self._thread = threading.Thread(target=self._run, name="bvtheory-progress", daemon=True)
            self._thread.start()
        return self

    def __exit__(self, *exc: Any) -> None:
        self._stop.set()
        if self._thread is not None:
            self._thread.join()
        if self._shown:
            self.stream.write("\r\x1b[K")
            self.stream.flush()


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


@arguments
def _derive_args(p: argparse.ArgumentParser) -> None:
    p.add_argument("--latex", action="store_true", help="print a LaTeX fragment (headings as \\paragraph, equations in "
                                                       "display math) instead of plain text")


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
    steps = f"{args.t_final / args.dt:.6g}" if args.dt > 0 else "?"    # (simulate refuses dt <= 0)
    with progress_line(f"bvtheory simulate: {len(poses)} start poses x {steps} steps ({args.model}, "
                       f"{args.method}; the first run of a connection structure compiles)",
                       enabled=None if not args.json else False):
        traj = simulate(veh, poses, args.t_final, model=args.model, method=args.method, dt=args.dt)
    elapsed = time.perf_counter() - t0
    dist = traj.distance_to(veh.stimulus.source)[:, -1]
    out = Path(args.plot) if args.plot else DEFAULT_OUT / "trajectory.png"
    if not args.no_plot:
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt

        from ._attractor import attractor
        from .plot import simulate_figure

        try:
            rest = attractor(traj.vehicle, args.model)
        except (ValueError, ArithmeticError):   # no rest set to draw; the trajectories still are
            rest = None
        ax = simulate_figure(traj, args.stimulus, args.connection, rest_set=rest)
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
        options = {a.dest: a.option_strings[-1] for a in p._actions if a.option_strings and a.dest != "help"}
        options.update({api: options[dest] for api, dest in API_NAMES.items() if dest in options})
        p.set_defaults(_func=func, _options=options)
    return parser


def _option_names(message: str, options: dict[str, str]) -> str:
    """``message`` with API argument names (`` `t_final` ``, ``t_final=``) replaced by the command's
    options (``--t-final``), so an error names what the user typed."""
    for dest, flag in options.items():
        message = message.replace(f"`{dest}`", f"`{flag}`")
        if "_" in dest:
            message = re.sub(rf"\b{re.escape(dest)}=", f"{flag} ", message)
    return message


def _quiet_broken_pipe() -> int:
    """The reader of stdout went away (``bvtheory derive --json | head``): stop quietly, as a
    process killed by SIGPIPE would (exit status 128 + 13), with no error about the pipe."""
    try:
        devnull = os.open(os.devnull, os.O_WRONLY)
        os.dup2(devnull, sys.stdout.fileno())   # the interpreter's final flush has nowhere to fail
    except (OSError, ValueError, AttributeError):  # pragma: no cover - stdout without a descriptor
        pass
    return 141


def run(parser: argparse.ArgumentParser, argv: Sequence[str] | None) -> int:
    import warnings

    args = parser.parse_args(argv)

    def one_line_warning(message: Any, category: Any, *rest: Any, **kw: Any) -> None:
        text = str(message).splitlines()[0] if str(message) else category.__name__
        print(f"{parser.prog}: warning: {text}", file=sys.stderr)

    with warnings.catch_warnings():
        warnings.showwarning = one_line_warning   # restored on leaving (in-process callers, tests)
        return _run(parser, args)


def _run(parser: argparse.ArgumentParser, args: argparse.Namespace) -> int:
    try:
        code = int(args._func(args))
        sys.stdout.flush()
        return code
    except BrokenPipeError:
        return _quiet_broken_pipe()
    except (ValueError, TypeError, CLIError, ArithmeticError, OSError, MemoryError) as exc:
        msg = str(exc).splitlines()[0] if str(exc) else type(exc).__name__
        if isinstance(exc, MemoryError):
            msg = f"out of memory: {msg}"
        print(f"{parser.prog}: error: {_option_names(msg, getattr(args, '_options', {}))}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print(f"{parser.prog}: interrupted", file=sys.stderr)
        return 130
    except Exception as exc:  # a bug: one line, the traceback only on request
        if os.environ.get("BVTHEORY_TRACEBACK"):
            raise
        msg = str(exc).splitlines()[0] if str(exc) else ""
        print(f"{parser.prog}: internal error: {type(exc).__name__}: {msg} (a bug; please report it with "
              f"the command line; BVTHEORY_TRACEBACK=1 shows the traceback)", file=sys.stderr)
        return 2


def main(argv: Sequence[str] | None = None) -> int:
    # The analysis commands register themselves on import.
    from . import cli_analysis  # noqa: F401

    return run(build_parser(), argv)


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
