"""The catalogue of bad inputs (issue 8): every one refused with a clear error naming what is wrong.

Each case is (surface, what is wrong, how it is fed, the exception, a fragment the message must
contain). ``docs/reliability.md`` lists the same cases; :func:`test_doc_lists_every_case` keeps
the two in step, and ``python tests/test_reliability.py`` prints the table for the document.
"""

from __future__ import annotations

import json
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
                                   {"weights": [[1.0, 1.0, 1.0]], "bias": [0]}]}))), ValueError, "layer 0 has out = 2"),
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
