"""The safe parser: arithmetic accepted, everything else refused before evaluation."""

import time

import numpy as np
import pytest
import sympy as sp

from bvtheory.expressions import MAX_LENGTH, exact_str, parse, to_casadi

X, Y = sp.Symbol("x", real=True), sp.Symbol("y", real=True)


def test_parses_arithmetic_and_functions():
    e = parse("4/(1 + 0.25*(x**2 + y**2)) + exp(-x) * sqrt(y**2 + 1) - atan2(y, x) + pi", ("x", "y"))
    ref = 4 / (1 + sp.Float(0.25) * (X**2 + Y**2)) + sp.exp(-X) * sp.sqrt(Y**2 + 1) - sp.atan2(Y, X) + sp.pi
    assert sp.simplify(e - ref) == 0


def test_exact_float_round_trip():
    e = parse("0.30000000000000004*x + 1e-300*y", ("x", "y"))
    assert parse(exact_str(e), ("x", "y")) == e


DANGEROUS = [
    "__import__('os').system('touch /tmp/bvtheory_pwned')",
    "x.__class__",
    "(lambda: 1)()",
    "[c for c in ()]",
    "x if y else 1",
    "9**9**9**9",
    "x**100000",
    "10**400",
    "'abc'",
    "open('/etc/passwd')",
    "eval('1')",
    "exp(x=1)",
    "x[0]",
    "x; y",
    "x == y",
    "x and y",
    "f(x)",
    "z + 1",
    "x @ y",
    "x // y",
    "-" * 10 + "x" * (MAX_LENGTH + 1),
    "1" * 100,
    "",
    "   ",
]


@pytest.mark.parametrize("text", DANGEROUS)
def test_refuses_dangerous_or_invalid_input_quickly(text, tmp_path):
    t0 = time.perf_counter()
    with pytest.raises(ValueError, match="expr"):
        parse(text, ("x", "y"))
    assert time.perf_counter() - t0 < 5.0  # a hang would be a denial of service, not a timing target
    assert not (tmp_path / "bvtheory_pwned").exists()


def test_nothing_ran(tmp_path, monkeypatch):
    marker = tmp_path / "ran"
    with pytest.raises(ValueError):
        parse(f"__import__('pathlib').Path({str(marker)!r}).touch()", ("x",))
    assert not marker.exists()


def test_sympy_input_checked_for_symbols():
    with pytest.raises(ValueError, match="symbols"):
        parse(sp.Symbol("z") + 1, ("x", "y"))
    with pytest.raises(ValueError, match="undefined functions"):
        parse(sp.Function("f")(X), ("x", "y"))


def test_to_casadi_matches_sympy():
    import casadi as ca

    e = parse("exp(-x**2/3)*cos(y) + sqrt(1 + x**2)**3/(2 + tanh(y)) + Abs(x)**0.7", ("x", "y"))
    a, b = ca.SX.sym("a"), ca.SX.sym("b")
    f = ca.Function("f", [a, b], [to_casadi(e, {X: a, Y: b})])
    g = sp.lambdify((X, Y), e, "numpy")
    for xv, yv in [(0.3, -1.2), (-2.0, 0.5), (1.5, 3.0)]:
        assert float(f(xv, yv)) == pytest.approx(float(g(xv, yv)), rel=1e-14)
    assert np.isfinite(float(f(0.0, 0.0)))
