"""What the command lines ``bvtheory`` and ``bvlearn`` share: the :class:`Command` value, the
parser that builds from a table of them, the one-line error handling (:func:`run`), and the
options and helpers of several commands (the vehicle options, :func:`vehicle_from_args`,
:func:`print_json`, :func:`wrote`, :class:`progress_line`).

A command module (``bvtheory/cli.py``, ``cli_analysis.py``, ``learn/cli.py``, ``cli_compare.py``)
imports this module, never an entry module; it defines its commands with :func:`command` and
lists them in a ``COMMANDS`` tuple, which the entry module (``bvtheory.cli``, ``learn.cli``)
joins into its table for :func:`build_parser`.
"""

from __future__ import annotations

import argparse
import difflib
import json
import math
import os
import re
import sys
import threading
import time
from collections.abc import Callable, Iterable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any, NoReturn

import numpy as np

from ._validate import shown

#: Default connection of the command line: F(s) = 3.5 - s, zero at s0 = 3.5 of S(0) = 4, where
#: the paper's learned networks for rewards 1-3 cross zero (section 3.1).
DEFAULT_CONNECTION = "3.5 - s"
#: Default stimulus of the command line (the paper's inverse-square, g0 = 4, eta = 0.25).
DEFAULT_STIMULUS = "inverse-square"
#: Default output folder for figures.
DEFAULT_OUT = Path("bvtheory-out")

#: Suffixes that make a ``--connection`` value a file (any other value is an expression in s);
#: a value written ``@PATH`` is a file whatever its name. Other file formats add their suffix here.
CONNECTION_FILE_SUFFIXES: tuple[str, ...] = (".json", ".csv", ".npy", ".npz", ".onnx", ".zip")
#: Seconds of silence before a long command shows a progress line on a terminal (stderr).
PROGRESS_DELAY = 1.0

#: API argument names whose command-line option has another name (API name -> option dest), so
#: an error from the API names the option (the others share their name with the option).
API_NAMES = {"poses0": "pose", "region_half_width": "region", "half_width": "region", "n_jobs": "jobs"}

#: A command's option-adding function, ``configure(parser)``.
Configure = Callable[[argparse.ArgumentParser], None]


class CLIError(Exception):
    """An error reported as one line."""


@dataclass
class Command:
    """One sub-command: its name, one-line help, an example command line (shown by ``--help``),
    ``run(args) -> exit code`` and ``configure(parser)``, which adds its options (set with
    :meth:`options`; None: no options but ``--json``). Calling the command runs it."""

    name: str
    help: str
    example: str
    run: Callable[[argparse.Namespace], int]
    configure: Configure | None = None

    def __call__(self, args: argparse.Namespace) -> int:
        return self.run(args)

    def options(self, configure: Configure) -> Configure:
        """Decorator: ``configure(parser)`` adds this command's options."""
        self.configure = configure
        return configure


def command(name: str, help: str, example: str) -> Callable[[Callable[[argparse.Namespace], int]], Command]:
    """Decorator: ``func(args) -> exit code`` as the :class:`Command` ``name`` (registered
    nowhere: the module lists its commands in its ``COMMANDS`` tuple)."""

    def deco(func: Callable[[argparse.Namespace], int]) -> Command:
        return Command(name, help, example, func)

    return deco


def table(commands: Iterable[Command]) -> dict[str, Command]:
    """Name -> command, in the given order (the order of ``--help``); a name given twice is an error.

    >>> hello = command("hello", "say hello", "bvtheory hello")(lambda args: print("hello") or 0)
    >>> @hello.options
    ... def _hello_args(p):
    ...     p.add_argument("--loud", action="store_true")
    >>> list(table([hello])), run(build_parser("demo", table([hello]), "a demo"), ["hello", "--loud"])
    hello
    (['hello'], 0)
    """
    out: dict[str, Command] = {}
    for c in commands:
        if c.name in out:
            raise ValueError(f"two commands are named {shown(c.name)}")
        out[c.name] = c
    return out


# --------------------------------------------------------------------------- shared options


def add_vehicle_options(p: argparse.ArgumentParser) -> None:
    from .stimulus import STIMULI
    from .vehicle import DEFAULT_D, DEFAULT_DELTA

    # --stimulus, --delta, --d default to None: "not given", so that a trial file passed as
    # --connection supplies them (vehicle_from_args); the defaults below apply otherwise.
    p.add_argument("--stimulus", default=None,
                   help=f"built-in name ({', '.join(sorted(STIMULI))}) or an expression in x, y "
                        f"(default: a trial file's stimulus, else {DEFAULT_STIMULUS}, g0 = 4, eta = 0.25)")
    p.add_argument("--source", type=float, nargs=2, default=None, metavar=("X", "Y"),
                   help="source of an expression stimulus (default 0 0)")
    p.add_argument("--connection", default=DEFAULT_CONNECTION,
                   help="a connection file (JSON of any type, a bvlearn trial file, a table as CSV 's,F' / .npy / "
                        ".npz, a PyTorch state_dict .npz; read by content): a value ending in "
                        f"{', '.join(CONNECTION_FILE_SUFFIXES)} or written @FILE; any other value is an "
                        f"expression in s, whatever files exist (default: {shown(DEFAULT_CONNECTION)})")
    p.add_argument("--delta", type=float, default=None,
                   help=f"sensor separation (default: a trial file's, else {DEFAULT_DELTA})")
    p.add_argument("--d", type=float, default=None, help=f"wheelbase (default: a trial file's, else {DEFAULT_D})")



#: Kinds of output options (:func:`add_output`): what :func:`check_outputs` checks for each.
OUTPUT_KINDS = ("figure", "file", "certificate", "dir")


def add_output(p: argparse.ArgumentParser, flag: str, kind: str, **kwargs: Any) -> argparse.Action:
    """Add an output option (``--plot FILE``, ``--certificate FILE``, ``--out DIR``): the one way
    both command lines declare where they write, so that :func:`run` checks every such path
    before the command starts (:func:`check_outputs`). ``kind``: "figure" (a file whose suffix is
    a matplotlib format), "file", "certificate" (a JSON and its ``.npz`` beside it), "dir" (a
    folder, made if missing)."""
    if kind not in OUTPUT_KINDS:
        raise ValueError(f"`kind` must be one of {list(OUTPUT_KINDS)}, got {kind!r}")
    action = p.add_argument(flag, **kwargs)
    outputs = dict(p.get_default("_outputs") or {})
    outputs[action.dest] = (flag, kind)
    p.set_defaults(_outputs=outputs)
    return action


def check_outputs(args: argparse.Namespace) -> None:
    """Check every output option given (:func:`add_output`) before any work: one line naming the
    option for a device, a folder where a file is meant (or a file where a folder is), an empty
    name, a missing or unwritable folder, a figure suffix matplotlib cannot write, a certificate
    path ending in .npz, or two options writing the same file (:mod:`bvtheory.files`)."""
    from .files import certificate_paths, check_distinct, check_output_dir, check_output_file

    files: dict[str, Path] = {}
    for dest, (flag, kind) in (getattr(args, "_outputs", None) or {}).items():
        value = getattr(args, dest, None)
        if value is None or (kind == "figure" and getattr(args, "no_plot", False)):
            continue
        if kind == "dir":
            check_output_dir(value, dest)
        elif kind == "certificate":
            files[flag], files[f"{flag} (its arrays)"] = certificate_paths(value, dest)
        elif kind == "figure":
            from .plot import figure_suffixes

            files[flag] = check_output_file(value, dest, suffixes=figure_suffixes())
        else:
            files[flag] = check_output_file(value, dest)
    check_distinct(files)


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
            hint = f"did you mean {shown(close[0])}? " if close else ""
            raise ValueError(f"`--stimulus {text}` is not a built-in stimulus; {hint}built-in names: "
                             f"{', '.join(sorted(STIMULI))}; or give an expression in x, y") from None
        raise _option_error(exc, "--stimulus") from None


def connection_from_arg(text: str) -> Any:
    """The ``--connection`` value, read by :func:`connection_source`: a connection F(s) or, from
    a file, a policy of both readings (:func:`bvtheory.policy.load_controller`)."""
    from .connection import Connection
    from .policy import load_controller

    kind, value = connection_source(text)
    if kind == "file":
        return load_controller(value)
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
    if not hasattr(args, "_from_trial"):
        args._from_trial = set()
    for name, (value, default) in names.items():
        if getattr(args, name) is None:
            setattr(args, name, default if value is None else value)
            if value is not None:
                taken.append(f"{name.replace('_', ' ')} = {value if isinstance(value, str) else shown(value)}")
                args._from_trial.add(name)
    return taken


def say_from_trial(args: argparse.Namespace, taken: list[str]) -> None:
    """One line on stderr naming what came from the trial file."""
    if taken:
        print(f"using the trial's {', '.join(taken)} from {args.connection} (override with the options)",
              file=sys.stderr)


def vehicle_from_args(args: argparse.Namespace, also: dict[str, tuple[Any, Any]] | None = None, *,
                      say: bool = True) -> Any:
    """The vehicle of the options of :func:`add_vehicle_options`. When ``--connection`` is a
    ``bvlearn`` trial file, the stimulus and the geometry (delta, d) the user did not give come
    from it, and one line on stderr says so; ``also`` names more options to fill the same way
    (option -> (value in the trial or None, default), e.g. the check's settings); ``say=False``
    leaves that line to the caller (``say_from_trial(args, args._taken)``, once its own checks pass). A connection with
    more kernels than any command can handle in reasonable time is refused here, before simulate,
    attractor or check start on it."""
    from .integrate import check_sizes
    from .vehicle import DEFAULT_D, DEFAULT_DELTA, Vehicle

    trial = trial_of(args) or {}
    geometry = trial.get("vehicle", {})
    taken = from_trial(args, {"stimulus": (trial.get("stimulus"), DEFAULT_STIMULUS),
                              "delta": (geometry.get("delta"), DEFAULT_DELTA),
                              "d": (geometry.get("d"), DEFAULT_D), **(also or {})})
    args._taken = taken
    from_file: set[str] = getattr(args, "_from_trial", set())
    where = f"trial file {args.connection}"
    unknown = sorted(set(geometry) - {"delta", "d"}) if isinstance(geometry, dict) else []
    if unknown:
        raise ValueError(f"{where}: field 'vehicle' has unknown field(s) {unknown}; a trial's vehicle holds 'delta' "
                         "and 'd'")
    for name in ("delta", "d"):
        value = getattr(args, name)
        if name in from_file and (isinstance(value, bool) or not isinstance(value, (int, float))
                                  or not math.isfinite(value) or value <= 0):
            raise ValueError(f"{where}: field 'vehicle.{name}' must be a number > 0, got {shown(value):.60} (give "
                             f"--{name} to override it)")
    try:
        S = stimulus_from_arg(args.stimulus, (0.0, 0.0) if args.source is None else args.source)
    except ValueError as exc:
        msg = str(exc)
        if args.source is None:    # an error about the source names the option only if it was given
            msg = msg.replace("`source` (0, 0)", "the source (0, 0) (the default of --source)")
        if "stimulus" not in from_file:
            raise ValueError(msg) from None
        msg = msg.replace("`--stimulus`", "the stimulus").replace("`--stimulus ", "`")
        raise ValueError(f"{where}: field 'stimulus' ({shown(args.stimulus):.60}): {msg} (give --stimulus to "
                         "override it)") from None
    F = connection_from_arg(args.connection)
    check_sizes("--connection", "", kernels=int(F.n_params), fix="use fewer kernels")
    veh = Vehicle(S, F, delta=args.delta, d=args.d)
    if say:   # after the checks, so that a refusal stays one line (``say=False``: the caller says it later)
        say_from_trial(args, taken)
    return veh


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


def default_start_poses(stimulus: Any, n: int = 8, radius: float = 4.0) -> np.ndarray:
    """n start poses on a circle of ``radius`` about the source, headings turned 45 degrees away
    from the source direction alternately left and right (a fan that shows the steering)."""
    cx, cy = stimulus.source
    phi = np.linspace(0.0, 2 * np.pi, n, endpoint=False)
    to_src = np.arctan2(-np.sin(phi), -np.cos(phi))
    turn = np.where(np.arange(n) % 2 == 0, np.pi / 4, -np.pi / 4)
    return np.column_stack([cx + radius * np.cos(phi), cy + radius * np.sin(phi), to_src + turn])


# --------------------------------------------------------------------------- parser, one-line errors


class OneLineParser(argparse.ArgumentParser):
    """argparse, but a usage error is one line (what is wrong and where to look), not the whole
    usage block; sub-command parsers inherit it."""

    def error(self, message: str) -> NoReturn:
        self.exit(2, f"{self.prog}: error: {message} (see `{self.prog} --help`)\n")


def build_parser(prog: str, commands: dict[str, Command], description: str) -> argparse.ArgumentParser:
    """The parser of the commands ``commands`` (name -> :class:`Command`): each with ``--json``
    and an example in its ``--help``."""
    parser = OneLineParser(prog=prog, description=description)
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    sub.required = True
    for name, func in commands.items():
        p = sub.add_parser(name, help=func.help, description=func.help,
                           epilog=f"example:\n  {func.example}",
                           formatter_class=argparse.RawDescriptionHelpFormatter)
        p.add_argument("--json", action="store_true", help="print the result as JSON")
        if func.configure is not None:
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
        check_outputs(args)   # every output path before any work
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

