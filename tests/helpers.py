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
from typing import Any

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


#: Slack of a float orbit against an interval enclosure (the float map rounds too).
FLOAT_SLACK = 1e-12


def orbit_misses(out: object, veh: object, lo: object, hi: object, steps: int, dt_float: float,
                 k: object = None, points: object = None, per_box: bool = False) -> Any:
    """How many pushed boxes (``out``: an engine's ``push(lo, hi, record=True)``) have a float orbit
    of the reduced map (step ``dt_float``) from their centre outside some step's enclosure (the
    angle compared on the copy nearest the enclosure). ``k`` (per box): only its first ``k`` steps
    are compared (a push's own ``out.k``, say); ``points`` (n, 2): the orbits start there (a point
    of each box) instead of at the centres; ``per_box``: the (n,) bool array of boxes missed instead
    of their count."""
    import math

    import numpy as np

    from bvtheory.proofs._reduced_map import map_params, reduced_map

    f, p = reduced_map(veh), map_params(veh, dt_float)
    z = 0.5 * (np.asarray(lo) + np.asarray(hi)) if points is None else np.array(points, float)
    miss = np.zeros(z.shape[0], bool)
    for j in range(steps):
        z = f(z, p)
        elo, ehi = out.steps.E_lo[:, j], out.steps.E_hi[:, j]  # type: ignore[attr-defined]
        a = z[:, 1] + 2 * math.pi * np.round((0.5 * (elo[:, 1] + ehi[:, 1]) - z[:, 1]) / (2 * math.pi))
        t = FLOAT_SLACK
        with np.errstate(invalid="ignore"):
            bad = (z[:, 0] < elo[:, 0] - t) | (z[:, 0] > ehi[:, 0] + t) | (a < elo[:, 1] - t) | (a > ehi[:, 1] + t)
        miss |= bad if k is None else bad & (np.asarray(k) > j)
    return miss if per_box else int(miss.sum())


def tanh_policy(seed: int = 0, hidden: int = 16) -> object:
    """A random 2-h-2 tanh network added to 3 - s on each side (so that it has an attracting rest
    pose to reach): v = 3 - s + W2 tanh(W1 s + b1) + b2, not symmetric between the sides."""
    import numpy as np

    from bvtheory.network import NetworkPolicy

    rng = np.random.default_rng(seed)
    ops = [["affine", 0, rng.normal(0, 0.4, (hidden, 2)).tolist(), rng.normal(0, 0.4, hidden).tolist()],
           ["act", 1, "tanh"],
           ["affine", 2, rng.normal(0, 0.05, (2, hidden)).tolist(), rng.normal(0, 0.02, 2).tolist()],
           ["affine", 0, [[-1.0, 0.0], [0.0, -1.0]], [3.0, 3.0]],
           ["add", 3, 4]]
    return NetworkPolicy(ops)


#: An "awkward" vehicle: stimulus constants whose products are not floats (g0 * eta, eta ** 2, ...
#: round), an off-centre source, and a reading s0 with many digits.
AWKWARD_G0, AWKWARD_ETA = 3.331632071431039, 0.2917125498415996
AWKWARD_CENTRE = (0.3141592653589793, -0.7071067811865476)
AWKWARD_GEOMETRY = dict(delta=0.5621440262017405, d=0.09110190509305924)
AWKWARD_S0 = 2.22683337


def awkward_stimuli() -> list[tuple[str, object]]:
    """Both radial stimuli with the awkward constants (inverse-distance off centre)."""
    import bvtheory as bv

    return [("inverse-square", bv.inverse_square(g0=AWKWARD_G0, eta=AWKWARD_ETA)),
            ("inverse-distance", bv.inverse_distance(g0=AWKWARD_G0, eta=AWKWARD_ETA, centre=AWKWARD_CENTRE))]


def awkward_controllers() -> list[tuple[str, object]]:
    """One controller of every kind, with float constants whose products round."""
    import numpy as np

    import bvtheory as bv

    G0, S0 = AWKWARD_G0, AWKWARD_S0
    c = np.linspace(0.0, G0, 5)
    return [
        ("expr", bv.Connection.from_expr(f"1.3*tanh({S0} - s) + 0.17*({S0} - s)**3")),
        ("linear", bv.linear(s0=S0, k=1.7)),
        ("rbf", bv.RBF((1.1 * (S0 - c)).tolist(), s_max=G0)),
        ("monotone", bv.Monotone([0.3, 0.9, 0.4], s_max=G0, s_star_range=(0.75 * G0, 0.95 * G0), v=0.2)),
        ("table", bv.Tabulated(np.linspace(0.0, 1.3 * G0, 9), 1.3 * (S0 - np.linspace(0.0, 1.3 * G0, 9)))),
        ("mlp", bv.MLP([{"weights": [[-0.7], [0.4]], "bias": [0.3, -0.2], "activation": "tanh"},
                        {"weights": [[1.9, 0.6]], "bias": [0.05], "activation": "identity"}])),
        ("expr-policy", bv.ExprPolicy(f"{S0} - s_l", f"{S0} - s_r + 0.1059*(s_r - s_l)")),
        ("wiring", bv.wiring("3b", k=1.3, c=1.7)),
        ("network", tanh_policy(seed=3, hidden=4)),
    ]


def awkward_exact_cases() -> list[tuple[str, object, object]]:
    """(name, controller, stimulus maker) of the cases whose maps are compared with 40-digit values."""
    import bvtheory as bv

    ctl = dict(awkward_controllers())
    return [("expr-policy", ctl["expr-policy"], bv.inverse_square), ("linear", ctl["linear"], bv.inverse_distance),
            ("expr", ctl["expr"], bv.inverse_square)]


def written_constants(veh: Any) -> set[float]:
    """|value| of every float written in the vehicle's stimulus (expression, radial profile, source)
    and controller (its template, as sympy holds it)."""
    import sympy as sp

    S, ctl = veh.stimulus, veh.connection
    exprs = [S.expr, S.radial_profile or sp.Integer(0), *(sp.Float(c) for c in S.source)]
    t = ctl.template(ctl.param_symbols)
    exprs += list(t) if isinstance(t, tuple) else [t]
    return {abs(float(f)) for e in exprs for f in e.atoms(sp.Float)}
