"""The catalogue of bad inputs: every one refused with a clear error naming what is wrong.

Each case is (surface, what is wrong, how it is fed, the exception, a fragment the message must
contain). ``docs/reliability.md`` lists the same cases; :func:`test_doc_lists_every_case` keeps
the two in step, and ``python tests/test_reliability.py`` prints the table for the document.
"""

from __future__ import annotations

import json
import os
import sys
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pytest
from helpers import env, in_process

import bvtheory as bv
from bvtheory.cli import main as bvtheory_main
from bvtheory.integrate import ResourceLimitError

DOC = Path(__file__).resolve().parent.parent / "docs" / "reliability.md"
S = bv.inverse_square()
VEH = bv.Vehicle(S, bv.linear(3.5))
MARKER = Path("/tmp/bvtheory-reliability-marker")


@dataclass(frozen=True)
class Case:
    surface: str          # "API", "CLI" or "file"
    what: str             # the bad input, in words
    feed: Callable[[Path], object]
    exc: type[BaseException]
    fragment: str         # must appear in the message (the argument or field named)


def _file(tmp: Path, text: str) -> Path:
    p = tmp / "F.json"
    p.write_text(text)
    return p


def _rbf_file(tmp: Path, **fields: object) -> Path:
    data = {"type": "rbf", "weights": [1.0, 0.0], "centres": [0.0, 4.0], "width": 1.0}
    data.update(fields)
    return _file(tmp, json.dumps(data))


#: A certificate's JSON with every field but no arrays beside it.
_CERT_STUB = {"format": "bvtheory-basin-certificate", "version": 1, "vehicle": {}, "model": "two-sensor", "dt": 0.05,
              "coordinates": "r-alpha", "periodic": [False, True], "domain": {"lo": [0.0, -3.0], "hi": [10.0, 3.0]},
              "target": None, "start_set": {"half_width": 5.0, "heading_spread": 1.5},
              "fractions": {"reach": 0.0, "leave": 0.0, "unresolved": 1.0}, "hypotheses": ["h"], "arrays": "c.npz",
              "arrays_sha256": "0"}
NAN = float("nan")


def _named(tmp: Path, name: str, text: str) -> Path:
    p = tmp / name
    p.write_text(text)
    return p


def _npy(tmp: Path, array: np.ndarray) -> Path:
    np.save(tmp / "F.npy", array)
    return tmp / "F.npy"


def _npz(tmp: Path, **arrays: np.ndarray) -> Path:
    np.savez(tmp / "F.npz", **arrays)  # type: ignore[arg-type]
    return tmp / "F.npz"


def _mlp_file(tmp: Path, **fields: object) -> Path:
    layer = {"weights": [[-1.0]], "bias": [3.5], "activation": "identity"}
    layer.update(fields)
    return _file(tmp, json.dumps({"type": "mlp", "layers": [layer]}))


def _trial(tmp: Path, settings: object = None, **fields: object) -> Path:
    """A minimal ``bvlearn`` trial file (the command line reads its connection, stimulus, geometry
    and stored check settings); ``settings`` replaces the stored check's settings, ``fields`` the
    top-level fields."""
    data: dict = {"connection": {"type": "linear", "s0": 3.5, "k": 1.0}, "stimulus": "inverse-square",
                  "vehicle": {"delta": 0.2, "d": 0.05},
                  "check": {"passed": True, "settings": {"region_half_width": 5.0, "basin_samples": 20, "seed": 1,
                                                         "t_final": None, "model": "two-sensor",
                                                         "s0_fraction": 0.75, "basin_threshold": 0.9,
                                                         "bracket": 1e-7}}}
    if settings is not None:
        data["check"]["settings"] = {**data["check"]["settings"], **settings}  # type: ignore[dict-item]
    data.update(fields)
    path = tmp / "trial-0.json"
    path.write_text(json.dumps(data))
    return path


def _check_trial(settings: object = None, **fields: object) -> Callable[[Path], object]:
    """``bvtheory check --connection TRIAL`` on :func:`_trial`'s file."""
    return lambda t: _cli("check", "--connection", str(_trial(t, settings, **fields)))(t)


def _fifo(tmp: Path) -> str:
    """A named pipe: a path that exists and is no regular file (as /dev/null is), safe to refuse."""
    path = tmp / "pipe.json"
    os.mkfifo(path)
    return str(path)


def _env_reset(options: object) -> object:
    from learn.gym_env import Vehicle3aEnv

    return Vehicle3aEnv().reset(options=options)  # type: ignore[arg-type]


def _cli(*argv: str, main: Callable[[list[str]], int] = bvtheory_main) -> Callable[[Path], object]:
    """Run a console script's ``main`` in-process; a refused input exits 2 with one line on stderr."""

    def run(tmp: Path) -> None:
        r = in_process(main, *argv)
        sys.stderr.write(r.stderr)   # for the test's capsys
        if r.returncode == 2:
            raise SystemExit(2)

    return run


def _with_env(name: str, value: str, fn: Callable[[], object]) -> Callable[[Path], object]:
    """Call ``fn`` with the environment variable ``name`` set to ``value`` (restored after)."""

    def run(tmp: Path) -> object:
        with env(**{name: value}):
            return fn()

    return run


def _learn_cli(*argv: str) -> Callable[[Path], object]:
    """The same for bvlearn (imported on use: learn is the heavier package)."""
    from learn.cli import main as bvlearn_main

    return _cli(*argv, main=bvlearn_main)


CASES = [
    # ---- expressions (API): parsed without eval, whitelist only
    Case("API", "stimulus expression that does not parse (`x +* y`)",
         lambda t: bv.Stimulus.from_expr("x +* y"), ValueError, "expr"),
    Case("API", "stimulus in a symbol other than x, y (`x + z`)",
         lambda t: bv.Stimulus.from_expr("x + z"), ValueError, "'z'"),
    Case("API", "code in an expression (`__import__('os').system(...)`)",
         lambda t: bv.Connection.from_expr(f"__import__('os').system('touch {MARKER}')"), ValueError, "expr"),
    Case("API", "attribute access in an expression (`s.__class__`)",
         lambda t: bv.Connection.from_expr("s.__class__"), ValueError, "expr"),
    Case("API", "lambda in an expression", lambda t: bv.Connection.from_expr("(lambda: 1)()"), ValueError, "expr"),
    Case("API", "huge exponent tower (`9**9**9**9`)", lambda t: bv.Connection.from_expr("9**9**9**9"),
         ValueError, "expr"),
    Case("API", "very long expression (100 000 characters)", lambda t: bv.Connection.from_expr("s+" * 50000 + "s"),
         ValueError, "expr"),
    Case("API", "connection in a symbol other than s (`x - 1`)", lambda t: bv.Connection.from_expr("x - 1"),
         ValueError, "'x'"),
    # ---- stimuli (API)
    Case("API", "stimulus negative at its source", lambda t: bv.Stimulus.from_expr("-1 - x**2"), ValueError,
         "negative"),
    Case("API", "stimulus not finite at its source (`1/x`)", lambda t: bv.Stimulus.from_expr("1/x"), ValueError,
         "finite"),
    Case("API", "stimulus negative in the sampled region", lambda t: bv.Stimulus.from_expr("1 - x**2/4")
         .check_region(5.0), ValueError, "negative at"),
    Case("API", "inverse-square g0 <= 0", lambda t: bv.inverse_square(g0=0.0), ValueError, "g0"),
    Case("API", "inverse-distance eta < 0", lambda t: bv.inverse_distance(eta=-1.0), ValueError, "eta"),
    Case("API", "eta = NaN", lambda t: bv.inverse_square(eta=float("nan")), ValueError, "eta"),
    Case("API", "check on a stimulus negative in the training square",
         lambda t: bv.check(bv.Vehicle(bv.Stimulus.from_expr("4 - x**2/4"), bv.linear(3.5)), basin_samples=0),
         ValueError, "negative at"),
    Case("API", "check with a negative number of basin samples", lambda t: bv.check(VEH, basin_samples=-1),
         ValueError, "basin_samples"),
    Case("API", "check with a region of width 0", lambda t: bv.check(VEH, region_half_width=0.0), ValueError,
         "region_half_width"),
    Case("API", "basins with n = 0", lambda t: bv.basins(VEH, n=0), ValueError, "`n`"),
    Case("API", "sensor noise sigma < 0", lambda t: bv.SensorNoise(-0.1), ValueError, "sigma"),
    Case("API", "noisy simulation without a seed",
         lambda t: bv.simulate(VEH, [1.0, 0.0, 0.0], 1.0, noise=bv.SensorNoise(0.1)), ValueError, "seed"),
    # ---- connections (API)
    Case("API", "RBF with no weights", lambda t: bv.RBF([]), ValueError, "weights"),
    Case("API", "RBF weight NaN", lambda t: bv.RBF([1.0, float("nan")]), ValueError, "weights"),
    Case("API", "RBF width 0", lambda t: bv.RBF([1.0, 2.0], width=0.0), ValueError, "width"),
    Case("API", "RBF centres not increasing", lambda t: bv.RBF([1.0, 2.0], centres=[1.0, 1.0]), ValueError,
         "centres"),
    Case("API", "RBF centres and weights of different lengths", lambda t: bv.RBF([1.0, 2.0], centres=[0.0]),
         ValueError, "centres"),
    # ---- vehicle and simulate (API)
    Case("API", "vehicle delta = 0", lambda t: bv.Vehicle(S, bv.linear(3.0), delta=0.0), ValueError, "delta"),
    Case("API", "vehicle d < 0", lambda t: bv.Vehicle(S, bv.linear(3.0), d=-1.0), ValueError, "`d`"),
    Case("API", "vehicle built from a non-stimulus", lambda t: bv.Vehicle("light", bv.linear(3.0)), TypeError,
         "stimulus"),
    Case("API", "simulate dt = 0", lambda t: bv.simulate(VEH, [1.0, 0.0, 0.0], 1.0, dt=0.0), ValueError, "dt"),
    Case("API", "simulate t_final < 0", lambda t: bv.simulate(VEH, [1.0, 0.0, 0.0], -1.0), ValueError,
         "t_final"),
    Case("API", "simulate t_final not a multiple of dt", lambda t: bv.simulate(VEH, [1.0, 0.0, 0.0], 1.01),
         ValueError, "t_final"),
    Case("API", "start poses of shape (2,)", lambda t: bv.simulate(VEH, [1.0, 0.0], 1.0), ValueError, "poses0"),
    Case("API", "start pose NaN", lambda t: bv.simulate(VEH, [np.nan, 0.0, 0.0], 1.0), ValueError, "poses0"),
    Case("API", "switch BVTHEORY_SIMD set to something other than 0/1 (`maybe`)",
         _with_env("BVTHEORY_SIMD", "maybe", lambda: bv.simulate(VEH, [1.0, 0.0, 0.0], 1.0)), ValueError,
         "BVTHEORY_SIMD"),
    Case("API", "unknown integration method", lambda t: bv.simulate(VEH, [1.0, 0.0, 0.0], 1.0, method="heun"),
         ValueError, "method"),
    Case("API", "unknown model", lambda t: bv.simulate(VEH, [1.0, 0.0, 0.0], 1.0, model="three-sensor"),
         ValueError, "model"),
    Case("API", "trajectory that leaves the finite numbers (F = s**-3 far from the source)",
         lambda t: bv.simulate(bv.Vehicle(S, bv.Connection.from_expr("s**-3")), [40.0, 0.0, 0.0], 5.0),
         bv.NonFiniteTrajectoryError, "step"),
    Case("API", "start-pose sampler n = 0", lambda t: bv.sample_start_poses(0, 0), ValueError, "`n`"),
    # ---- files
    Case("file", "connection file that is not JSON", lambda t: bv.load_connection(_file(t, "{'type': ")),
         ValueError, "JSON"),
    Case("file", "connection file of unknown type", lambda t: bv.load_connection(_file(t, '{"type": "nn"}')),
         ValueError, "type"),
    Case("file", "RBF file without weights", lambda t: bv.load_connection(
        _file(t, '{"type": "rbf", "centres": [0.0], "width": 1.0}')), ValueError, "weights"),
    Case("file", "RBF file with weights as a string", lambda t: bv.load_connection(_rbf_file(t, weights="1,2")),
         ValueError, "weights"),
    Case("file", "RBF file with a negative width", lambda t: bv.load_connection(_rbf_file(t, width=-1.0)),
         ValueError, "width"),
    Case("file", "RBF file with NaN (JSON extension)", lambda t: bv.load_connection(
        _file(t, '{"type": "rbf", "weights": [NaN, 1], "centres": [0, 4], "width": 1}')), ValueError, "finite"),
    Case("file", "RBF file with decreasing centres", lambda t: bv.load_connection(_rbf_file(t, centres=[4.0, 0.0])),
         ValueError, "centres"),
    Case("file", "RBF file with an unknown field", lambda t: bv.load_connection(_rbf_file(t, code="rm -rf /")),
         ValueError, "unknown field"),
    Case("file", "expression file carrying code", lambda t: bv.load_connection(
        _file(t, json.dumps({"type": "expr", "expr": "__import__('os').getcwd()"}))), ValueError, "expr"),
    Case("file", "connection file that does not exist", lambda t: bv.load_connection(t / "missing.json"),
         ValueError, "cannot read"),
    # ---- command line (exit status 2, one line, no traceback)
    Case("CLI", "`bvtheory simulate --dt 0`", _cli("simulate", "--dt", "0"), SystemExit, "dt"),
    Case("CLI", "`bvtheory simulate --stimulus` with code", _cli("simulate", "--stimulus", "__import__('os')"),
         SystemExit, "--stimulus"),
    Case("CLI", "`bvtheory simulate --connection` naming a missing file",
         _cli("simulate", "--connection", "missing.json"), SystemExit, "cannot read"),
    Case("CLI", "`bvtheory simulate --delta -1`", _cli("simulate", "--delta", "-1"), SystemExit, "delta"),
    Case("CLI", "`bvtheory check` with a connection file of unknown type",
         lambda t: _cli("check", "--connection", str(_file(t, '{"type": "nn"}')))(t), SystemExit, "type"),
    Case("CLI", "`bvtheory attractor --stimulus` in an unknown symbol", _cli("attractor", "--stimulus", "x + q"),
         SystemExit, "'q'"),
    Case("CLI", "`bvlearn train --reward 7`", lambda t: _learn_cli("train", "--reward", "7")(t), SystemExit,
         "reward"),
    Case("CLI", "`bvlearn reproduce --trials 0`", lambda t: _learn_cli("reproduce", "--trials", "0", "--out",
                                                                      str(t / "o"))(t), SystemExit, "trials"),
    Case("file", "learning configuration with an unknown field",
         lambda t: __import__("learn.config", fromlist=["LearnConfig"]).LearnConfig.from_dict({"n_kernel": 7}),
         ValueError, "unknown field"),
    # ---- basin certificates (bv.verify_certificate, bvtheory verify-certificate)
    Case("file", "basin certificate that is not JSON", lambda t: bv.verify_certificate(_file(t, "{'format': ")),
         ValueError, "not JSON"),
    Case("file", "basin certificate of another format (a proof summary)",
         lambda t: bv.verify_certificate(_file(t, '{"format": "bvtheory-basin-proof"}')), ValueError, "format"),
    Case("file", "basin certificate whose NPZ arrays are missing",
         lambda t: bv.verify_certificate(_file(t, json.dumps(_CERT_STUB))), ValueError,
         "cannot read the certificate's arrays"),
    Case("CLI", "`bvtheory verify-certificate` on a missing file", _cli("verify-certificate", "missing.json"),
         SystemExit, "cannot read"),
    # ---- tables, networks, trial files (issue 14)
    Case("API", "Connection.from_dict of a dict without a type", lambda t: bv.Connection.from_dict({"s0": 3.0}),
         ValueError, "known types"),
    Case("API", "table with an unknown interpolation kind", lambda t: bv.Tabulated([0, 1], [1, 0], kind="cubic"),
         ValueError, "kind"),
    Case("file", "table file with readings not increasing", lambda t: bv.load_connection(
        _file(t, '{"type": "table", "s": [0, 2, 1], "F": [3, 2, 1]}')), ValueError, "strictly increasing"),
    Case("file", "table file with s and F of different lengths", lambda t: bv.load_connection(
        _file(t, '{"type": "table", "s": [0, 1, 2], "F": [3, 2]}')), ValueError, "one F per reading"),
    Case("file", "CSV table without the header row s,F", lambda t: bv.load_connection(
        _named(t, "F.csv", "0,3\n4,-1\n")), ValueError, "none of the known formats"),
    Case("file", "NPY table of shape (n, 3)", lambda t: bv.load_connection(_npy(t, np.zeros((4, 3)))),
         ValueError, "shape (n, 2)"),
    Case("file", "network file with NaN in the weights", lambda t: bv.load_connection(_mlp_file(t, weights=[[NAN]])),
         ValueError, "'weights' must be finite"),
    Case("file", "network file whose layer shapes do not chain", lambda t: bv.load_connection(_file(t, json.dumps(
        {"type": "mlp", "layers": [{"weights": [[1.0], [1.0]], "bias": [0, 0], "activation": "tanh"},
                                   {"weights": [[1.0, 1.0, 1.0]], "bias": [0], "activation": "identity"}]}))),
         ValueError, "layer 0 has out = 2"),
    Case("file", "network file with an unknown activation",
         lambda t: bv.load_connection(_mlp_file(t, activation="gelu")), ValueError, "unknown activation 'gelu'"),
    Case("file", "state_dict .npz with a key that is no layer", lambda t: bv.load_connection(
        _npz(t, **{"0.weight": np.ones((1, 1)), "0.bias": np.zeros(1), "optimizer": np.zeros(1)})),
         ValueError, "'<prefix><index>.weight'"),
    Case("file", "connection file in no known format (binary junk)", lambda t: bv.load_connection(
        _named(t, "F.bin", "\x00\x01junk")), ValueError, "none of the known formats"),
    Case("CLI", "`bvtheory check --connection @FILE` a file in no known format",
         lambda t: _cli("check", "--connection", "@" + str(_named(t, "F.dat", "hello")))(t), SystemExit,
         "none of the known formats"),
    Case("CLI", "`bvtheory check --connection` a network with an unknown activation",
         lambda t: _cli("check", "--connection", str(_mlp_file(t, activation="swish")))(t), SystemExit,
         "unknown activation 'swish'"),
    # ---- resources and the command line's two readings (issue 16): refused before they are attempted
    Case("CLI", "`bvtheory simulate --t-final 1e12` (a trajectory array of PiB)", _cli("simulate", "--t-final", "1e12"),
         SystemExit, "BVTHEORY_MAX_BYTES"),
    Case("API", "simulate whose trajectory array cannot fit in memory",
         lambda t: bv.simulate(VEH, [1.0, 0.0, 0.0], 1e12), ResourceLimitError, "trajectory array"),
    Case("file", "connection file with 20 000 kernels, simulated (code generation would take minutes)",
         lambda t: bv.simulate(bv.Vehicle(S, bv.RBF(np.linspace(1.0, -1.0, 20_000))), [1.0, 0.0, 0.0], 1.0),
         ResourceLimitError, "BVTHEORY_MAX_KERNELS"),
    Case("API", "resource limit BVTHEORY_MAX_BYTES set to something other than a positive number (`lots`)",
         _with_env("BVTHEORY_MAX_BYTES", "lots", lambda: bv.simulate(VEH, [1.0, 0.0, 0.0], 1.0)), ValueError,
         "BVTHEORY_MAX_BYTES"),
    Case("CLI", "`bvtheory simulate --method cvodes --connection 'exp(1000*s)'` (overflow in CVODES)",
         _cli("simulate", "--method", "cvodes", "--connection", "exp(1000*s)", "--no-plot"), SystemExit,
         "cvodes integrator failed"),
    Case("CLI", "`bvtheory simulate --stimulus inverse-cube` (a mistyped built-in name)",
         _cli("simulate", "--stimulus", "inverse-cube"), SystemExit, "did you mean 'inverse-square'"),
    Case("CLI", "`bvtheory simulate --connection 'x - 1'` (error names the option)",
         _cli("simulate", "--connection", "x - 1"), SystemExit, "`--connection`"),
    Case("CLI", "`bvtheory simulate --connection F.jsn` (neither a file name nor an expression)",
         _cli("simulate", "--connection", "F.jsn"), SystemExit, "@FILE"),
    Case("CLI", "`bvlearn train --n-kernels 1000000` (code generation would take hours)",
         lambda t: _learn_cli("train", "--n-kernels", "1000000", "--out", str(t / "o"))(t), SystemExit,
         "BVTHEORY_MAX_KERNELS"),
    Case("CLI", "`bvlearn reproduce --n-rollouts 1000000000` (a table of start poses of 447 GiB)",
         lambda t: _learn_cli("reproduce", "--n-rollouts", "1000000000", "--out", str(t / "o"))(t), SystemExit,
         "BVTHEORY_MAX_BYTES"),
    # ---- a trial file's stored check: validated field by field, never switching a condition off
    Case("file", "trial file whose stored check has `basin_samples = 0` (would skip the basin)",
         _check_trial({"basin_samples": 0}), SystemExit, "'basin_samples' is 0"),
    Case("file", "trial file whose stored check is the string `\"passed\"`", _check_trial(check="passed"),
         SystemExit, "field 'check'"),
    Case("file", "trial file whose stored check has `seed = \"abc\"`", _check_trial({"seed": "abc"}), SystemExit,
         "'seed' must be an integer"),
    Case("file", "trial file whose stored check has another criterion (`s0_fraction = 0.5`)",
         _check_trial({"s0_fraction": 0.5}), SystemExit, "'s0_fraction' is 0.5"),
    Case("file", "trial file whose stored check has a setting check does not record", _check_trial({"speed": 2}),
         SystemExit, "unknown setting(s) ['speed']"),
    Case("file", "trial file whose stored check has `basin_samples = 10^12`", _check_trial({"basin_samples": 10**12}),
         SystemExit, "BVTHEORY_MAX_BYTES"),
    Case("file", "trial file with `vehicle.delta = \"abc\"`", _check_trial(vehicle={"delta": "abc", "d": 0.05}),
         SystemExit, "field 'vehicle.delta'"),
    Case("file", "trial file with an expression stimulus that has no maximum (`x + y`)", _check_trial(stimulus="x + y"),
         SystemExit, "field 'stimulus'"),
    # ---- sampled basins and repair: sizes refused up front, like simulate's
    Case("API", "basins of 10^12 start poses (arrays of 233 TiB)", lambda t: bv.basins(VEH, n=10**12),
         ResourceLimitError, "BVTHEORY_MAX_BYTES"),
    Case("API", "check with basin_samples = 10^12", lambda t: bv.check(VEH, basin_samples=10**12), ResourceLimitError,
         "BVTHEORY_MAX_BYTES"),
    Case("CLI", "`bvtheory check --basin-samples 200000000`", _cli("check", "--basin-samples", "200000000"),
         SystemExit, "BVTHEORY_MAX_BYTES"),
    Case("CLI", "`bvlearn train --basin-samples 1000000000` (each trial's check would need 238 GiB)",
         lambda t: _learn_cli("train", "--basin-samples", "1000000000", "--out", str(t / "o"))(t), SystemExit,
         "BVTHEORY_MAX_BYTES"),
    Case("API", "repair with basin_samples = 10^9", lambda t: bv.repair(VEH, basin_samples=10**9), ResourceLimitError,
         "BVTHEORY_MAX_BYTES"),
    Case("API", "repair with n = 5000 kernels (its proofs would not even compile)",
         lambda t: bv.repair(VEH, n=5000, basin_samples=0), ResourceLimitError, "BVTHEORY_MAX_KERNELS"),
    Case("API", "repair with region_half_width = -1", lambda t: bv.repair(VEH, region_half_width=-1), ValueError,
         "region_half_width"),
    Case("API", "check of an RBF with 5000 kernels",
         lambda t: bv.check(bv.Vehicle(S, bv.RBF(np.linspace(1.0, -1.0, 5000))), basin_samples=0),
         ResourceLimitError, "BVTHEORY_MAX_KERNELS"),
    # ---- arrays: complex, boolean, string entries refused, never cast
    Case("file", "NPY table with complex F (3.5 - s + 5j)", lambda t: bv.load_connection(
        _npy(t, np.column_stack([np.linspace(0, 4, 9), 3.5 - np.linspace(0, 4, 9) + 5j]))), ValueError,
         "complex values"),
    Case("file", "NPZ table with complex F", lambda t: bv.load_connection(
        _npz(t, s=np.linspace(0, 4, 9), F=3.5 - np.linspace(0, 4, 9) + 1j)), ValueError, "complex values"),
    Case("API", "table with complex F (`Tabulated(s, F + 1j)`)",
         lambda t: bv.Tabulated([0.0, 2.0, 4.0], np.array([3.5, 1.5, -0.5]) + 1j), ValueError, "complex values"),
    Case("file", "table file with a boolean reading", lambda t: bv.load_connection(
        _file(t, '{"type": "table", "s": [0, 1, true], "F": [3, 2, 1]}')), ValueError, "boolean"),
    Case("file", "network file with weights as strings", lambda t: bv.load_connection(_mlp_file(t, weights=[["-1"]])),
         ValueError, "got strings"),
    Case("file", "network file with a layer without \"activation\"", lambda t: bv.load_connection(_file(t, json.dumps(
        {"type": "mlp", "layers": [{"weights": [[-1.0]], "bias": [3.5]}]}))), ValueError, "['activation']"),
    Case("API", "start pose with a complex coordinate", lambda t: bv.simulate(VEH, [1 + 1j, 0.0, 0.0], 1.0),
         ValueError, "complex values"),
    Case("API", "F evaluated at a complex reading", lambda t: bv.linear(3.5)(1 + 1j), ValueError, "complex"),
    # ---- limits and numbers in messages: the real rule, plain numbers
    Case("CLI", "`bvtheory prove-basin --resolution 2` (the prover's rule, before the work)",
         _cli("prove-basin", "--resolution", "2"), SystemExit, "4 <= n_r <= 4096 and 8 <= n_alpha"),
    Case("API", "check with basin_resolution = 2", lambda t: bv.check(VEH, basin_resolution=2), ValueError,
         "basin_resolution"),
    Case("API", "the constant 1e300 in an expression", lambda t: bv.Connection.from_expr("1e300 * s"), ValueError,
         "at most 1e+100 in magnitude"),
    Case("API", "an integer of 50 digits in an expression", lambda t: bv.Connection.from_expr("1" * 50 + " - s"),
         ValueError, "at most 40 digits"),
    Case("file", "table file with two readings 1e-320 apart (the slope overflows)", lambda t: bv.load_connection(
        _file(t, '{"type": "table", "s": [0, 1e-320, 4], "F": [3, 2, 1]}')), ValueError, "are so close"),
    Case("file", "CSV table with only its header row", lambda t: bv.load_connection(_named(t, "F.csv", "s,F\n")),
         ValueError, "at least two rows"),
    Case("API", "a NumPy number in a message (`inverse_square(g0=np.float64(-4.2))`)",
         lambda t: bv.inverse_square(g0=np.float64(-4.2)), ValueError, "got -4.2"),
    # ---- output paths: checked before the work
    Case("CLI", "`prove-basin --certificate` a path that is no regular file (a named pipe, like /dev/null)",
         lambda t: _cli("prove-basin", "--certificate", _fifo(t))(t), SystemExit, "not a regular file"),
    Case("CLI", "`prove-basin --certificate same.npz` (the JSON would overwrite its arrays)",
         _cli("prove-basin", "--certificate", "same.npz"), SystemExit, "ends in .npz"),
    Case("CLI", "`prove-basin --certificate ''`", _cli("prove-basin", "--certificate", ""), SystemExit, "is empty"),
    Case("CLI", "`prove-basin --certificate` a folder", lambda t: _cli("prove-basin", "--certificate", str(t))(t),
         SystemExit, "names a folder"),
    Case("CLI", "`prove-basin --certificate` in a missing folder",
         lambda t: _cli("prove-basin", "--certificate", str(t / "no" / "c.json"))(t), SystemExit, "does not exist"),
    Case("CLI", "`check --plot x.xyz` (no figure format)", _cli("check", "--plot", "x.xyz"), SystemExit,
         "must end in one of"),
    Case("CLI", "`prove-basin --certificate c.png --plot c.png` (two outputs, one file)",
         _cli("prove-basin", "--certificate", "c.png", "--plot", "c.png"), SystemExit, "both write"),
    Case("CLI", "`bvlearn train --out` a file", lambda t: _learn_cli("train", "--out", str(_named(t, "f", "x")))(t),
         SystemExit, "is not a folder"),
    # ---- the Gymnasium environment
    Case("API", "Gymnasium reset(options=[])", lambda t: _env_reset([]), TypeError, "must be a dict (or None)"),
    Case("API", "Gymnasium reset(options={\"pose\": [nan, 0, 0]})", lambda t: _env_reset({"pose": [NAN, 0, 0]}),
         ValueError, "must be finite; entry 0 is nan"),
]


@pytest.mark.parametrize("case", CASES, ids=[f"{c.surface}: {c.what}" for c in CASES])
def test_bad_input_is_refused(case, tmp_path, capsys, monkeypatch):
    monkeypatch.chdir(tmp_path)
    MARKER.unlink(missing_ok=True)
    with pytest.raises(case.exc) as info:
        case.feed(tmp_path)
    err = capsys.readouterr().err
    message = err if case.exc is SystemExit else str(info.value)
    assert case.fragment in message, message
    if case.exc is SystemExit:
        lines = [ln for ln in err.splitlines() if ln.strip()]
        assert len(lines) == 1 and "Traceback" not in err, err
    assert not MARKER.exists(), "code from an input ran"


def test_at_least_thirty_cases():
    assert len(CASES) >= 30


def doc_table() -> str:
    rows = ["| # | surface | bad input | refused with |", "|---|---|---|---|"]
    for i, c in enumerate(CASES, 1):
        rows.append(f"| {i} | {c.surface} | {c.what} | `{c.exc.__name__}` naming `{c.fragment}` |")
    return "\n".join(rows)


def test_doc_lists_every_case():
    text = DOC.read_text()
    missing = [c.what for c in CASES if c.what not in text]
    assert not missing, f"docs/reliability.md is stale; regenerate with `python tests/test_reliability.py`: {missing}"


if __name__ == "__main__":
    sys.stdout.write(doc_table() + "\n")
