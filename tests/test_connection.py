"""Connections: values against eq. 4 by hand, JSON round trips, validation."""

import json

import numpy as np
import pytest
import sympy as sp

import bvtheory as bv
from bvtheory.connection import S_SYM


def test_rbf_matches_eq4_by_hand():
    w = [1.0, -2.0, 0.5, 3.0, -1.0]
    F = bv.RBF(w, s_max=4.0)
    np.testing.assert_array_equal(F.centres, [0.0, 1.0, 2.0, 3.0, 4.0])
    assert F.width == 1.0  # default: the centre spacing
    s = np.linspace(-1, 5, 13)
    ref = sum(wi * np.exp(-((s - c) ** 2) / 2.0) for wi, c in zip(w, F.centres))
    np.testing.assert_allclose(F(s), ref, rtol=1e-14, atol=1e-15)
    dref = sum(-wi * (s - c) * np.exp(-((s - c) ** 2) / 2.0) for wi, c in zip(w, F.centres))
    np.testing.assert_allclose(F.derivative(s), dref, rtol=1e-13, atol=1e-14)
    np.testing.assert_allclose(F.basis(s) @ np.array(w), ref, rtol=1e-14, atol=1e-15)


def test_rbf_casadi_symbolic_and_numeric_parameters_agree():
    import casadi as ca

    F = bv.RBF(np.linspace(3, -1, 10), s_max=4.0, width=0.6)
    s, p = ca.SX.sym("s"), ca.SX.sym("p", F.n_params)
    f_sym = ca.Function("f", [s, p], [F.casadi(s, p)])
    f_num = ca.Function("g", [s], [F.casadi(s)])
    for sv in [0.0, 1.3, 3.9, 5.0]:
        assert float(f_sym(sv, F.params)) == pytest.approx(float(F(sv)), rel=1e-14)
        assert float(f_num(sv)) == pytest.approx(float(F(sv)), rel=1e-14)


def test_linear_and_expr():
    F = bv.linear(s0=3.0, k=2.0)
    assert F(1.0) == 4.0 and F.derivative(1.0) == -2.0
    G = bv.Connection.from_expr("2*tanh(3 - s)")
    assert G(3.0) == pytest.approx(0.0, abs=1e-15)
    assert sp.simplify(G.expr - 2 * sp.tanh(3 - S_SYM)) == 0


@pytest.mark.parametrize("F", [
    bv.RBF([0.1, -0.30000000000000004, 2.5e-17, 7.0], s_max=4.0, width=0.77),
    bv.RBF([1.0, 2.0], centres=[0.5, 3.25], width=2.0),
    bv.linear(3.3, 0.1),
    bv.Connection.from_expr("4 - s + 0.1*sin(3*s)"),
])
def test_json_round_trip_exact(F, tmp_path):
    path = F.save(tmp_path / "F.json")
    G = bv.load_connection(path)
    assert G == F and type(G) is type(F)
    s = np.linspace(0, 4, 7)
    np.testing.assert_array_equal(G(s), F(s))


def test_rbf_json_layout():
    d = bv.RBF([1.0, 0.0, -1.0], s_max=4.0).to_dict()
    assert d == {"type": "rbf", "weights": [1.0, 0.0, -1.0], "centres": [0.0, 2.0, 4.0], "width": 2.0}


@pytest.mark.parametrize("kwargs, arg", [
    ({"weights": []}, "weights"),
    ({"weights": [1.0, float("nan")]}, "weights"),
    ({"weights": [[1.0], [2.0]]}, "weights"),
    ({"weights": [1.0, 2.0], "width": 0.0}, "width"),
    ({"weights": [1.0, 2.0], "width": -1.0}, "width"),
    ({"weights": [1.0, 2.0], "s_max": 0.0}, "s_max"),
    ({"weights": [1.0, 2.0], "centres": [1.0, 1.0]}, "centres"),
    ({"weights": [1.0, 2.0], "centres": [0.0]}, "centres"),
])
def test_rbf_bad_input(kwargs, arg):
    with pytest.raises(ValueError, match=arg):
        bv.RBF(**kwargs)


@pytest.mark.parametrize("data, what", [
    ({"type": "rbf", "weights": [1.0], "centres": [0.0]}, "missing"),
    ({"type": "rbf", "weights": [1.0], "centres": [0.0], "width": 1.0, "extra": 1}, "unknown field"),
    ({"type": "rbf", "weights": [1.0, 2.0], "centres": [0.0, -1.0], "width": 1.0}, "increasing"),
    ({"type": "rbf", "weights": ["a"], "centres": [0.0], "width": 1.0}, "weights"),
    ({"type": "rbf", "weights": [1.0], "centres": [0.0], "width": "1"}, "width"),
    ({"type": "rbf", "weights": [1.0], "centres": [0.0], "width": True}, "width"),
    ({"type": "neural-net"}, "known types"),
    ({"weights": [1.0]}, "known types"),
    ({"type": "expr", "expr": "__import__('os')"}, "not allowed"),
    ({"type": "expr", "expr": 3}, "string"),
    ({"type": "linear", "s0": float("inf")}, "s0"),
    ([1, 2, 3], "JSON object"),
])
def test_load_rejects_bad_files(data, what, tmp_path):
    p = tmp_path / "F.json"
    p.write_text(json.dumps(data))
    with pytest.raises(ValueError, match=what):
        bv.load_connection(p)


def test_load_rejects_nan_and_broken_json(tmp_path):
    p = tmp_path / "F.json"
    p.write_text('{"type": "rbf", "weights": [NaN], "centres": [0.0], "width": 1.0}')
    with pytest.raises(ValueError, match="finite"):
        bv.load_connection(p)
    p.write_text('{"type": "rbf", "weights": [1.0, ')
    with pytest.raises(ValueError, match="not valid JSON"):
        bv.load_connection(p)
    with pytest.raises(ValueError, match="cannot read"):
        bv.load_connection(tmp_path / "missing.json")


def test_save_is_atomic(tmp_path, monkeypatch):
    """A failure while writing leaves the old file intact and no temporary file behind."""
    import os

    F = bv.RBF([1.0, 2.0, 3.0])
    path = F.save(tmp_path / "F.json")
    before = path.read_text()

    def boom(*a, **k):
        raise OSError("disk full")

    monkeypatch.setattr(os, "replace", boom)
    with pytest.raises(OSError):
        bv.RBF([9.0, 9.0, 9.0]).save(path)
    assert path.read_text() == before
    assert [p.name for p in tmp_path.iterdir()] == ["F.json"]


def test_with_params_keeps_structure():
    F = bv.RBF([1.0, 2.0, 3.0], s_max=4.0, width=0.5)
    G = F.with_params([0.0, 0.0, 1.0])
    assert G.structure_key == F.structure_key and G.width == 0.5


@pytest.mark.parametrize("F", [bv.RBF(np.linspace(3.0, -1.0, 10), s_max=4.0, width=0.6),
                               bv.RBF([1.0, -2.0, 0.5], centres=[0.0, 1.5, 4.0], width=2.0)])
def test_rbf_closed_form_equals_the_generic_lambdified_form(F):
    """RBF evaluates F, F', F'' in closed form; the generic path lambdifies F.expr and its sympy
    derivatives. They must agree."""
    generic = bv.Connection._np.func(F)   # the base class's lambdify path, on this network
    s = np.linspace(-1.0, 5.0, 61)
    for k in range(3):
        ref = generic[k](s)
        got = F(s) if k == 0 else F.derivative(s, k)
        np.testing.assert_allclose(got, ref, rtol=1e-12, atol=1e-13)
