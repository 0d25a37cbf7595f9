"""Helpers the test files share: the console scripts (in a subprocess, as a user runs them, or
in this process) and a temporary environment.

Import with ``from helpers import ...`` (pytest puts ``tests/`` on the path).
"""

from __future__ import annotations

import contextlib
import io
import os
import shutil
import subprocess
import sys
from collections.abc import Callable, Iterator
from dataclasses import dataclass

#: The console scripts and the modules that implement them.
SCRIPTS = {"bvtheory": "bvtheory.cli", "bvlearn": "learn.cli"}


def console(script: str, *args: str, cwd: object = None, timeout: float = 300) -> subprocess.CompletedProcess:
    """Run the installed console script ``script`` (or ``python -m`` its module when it is not
    installed) with ``args``; stdout and stderr captured as text."""
    exe = shutil.which(script)
    cmd = [exe] if exe else [sys.executable, "-m", SCRIPTS[script]]
    return subprocess.run([*cmd, *args], capture_output=True, text=True, cwd=cwd, timeout=timeout)


@dataclass(frozen=True)
class Run:
    """What an in-process run of a ``main(argv) -> int`` returned and printed."""

    returncode: int
    stdout: str
    stderr: str


def in_process(main: Callable[[list[str]], int], *argv: str) -> Run:
    """Call a console script's ``main`` in this process, capturing what it prints; an
    ``argparse`` exit (SystemExit) becomes the return code."""
    out, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        try:
            code = main([*argv])
        except SystemExit as exc:
            code = exc.code if isinstance(exc.code, int) else (0 if exc.code is None else 1)
    return Run(int(code or 0), out.getvalue(), err.getvalue())


@contextlib.contextmanager
def env(**values: str | None) -> Iterator[None]:
    """Set (a string) or unset (None) environment variables for the block; restored after."""
    before = {k: os.environ.get(k) for k in values}
    try:
        for k, v in values.items():
            if v is None:
                os.environ.pop(k, None)
            else:
                os.environ[k] = v
        yield
    finally:
        for k, v in before.items():
            if v is None:
                os.environ.pop(k, None)
            else:
                os.environ[k] = v


def assert_simulates_like(F: object, G: object, stimulus: object, *, atol: float, t_continuous: float = 4.0) -> None:
    """Known answer for a connection F that equals G as a function (a table or a network of a
    linear F): two-sensor Euler roll-outs from two poses to t = 10 and a continuous-model RK4
    roll-out to ``t_continuous`` agree to ``atol``."""
    import numpy as np

    import bvtheory as bv

    poses = [[3.0, 0.5, 3.0], [1.0, -2.0, 1.0]]
    for kw, t_final, p0 in (({}, 10.0, poses), ({"model": "continuous", "method": "rk4"}, t_continuous, poses[0])):
        a = bv.simulate(bv.Vehicle(stimulus, F), p0, t_final=t_final, **kw).poses
        b = bv.simulate(bv.Vehicle(stimulus, G), p0, t_final=t_final, **kw).poses
        np.testing.assert_allclose(a, b, rtol=0, atol=atol)
