"""The continuous model (eq. 1) derived from the two-sensor model (eqs. 2-3)."""

import numpy as np
import pytest
import sympy as sp

import bvtheory as bv
from bvtheory.model import DELTA, F_FUN, G_FUN, S_FUN, THETA, D, X, Y, derive_continuous


def test_derived_equals_papers_eq1():
    """The paper's eq. 1, typed here once as the reference the derivation must reproduce."""
    G = F_FUN(S_FUN(X, Y))
    e_p = sp.Matrix([-sp.sin(THETA), sp.cos(THETA)])
    grad = sp.Matrix([sp.diff(G, X), sp.diff(G, Y)])
    paper = sp.Matrix([G * sp.cos(THETA), G * sp.sin(THETA), -(DELTA / D) * (grad.T * e_p)[0]])
    derived = bv.continuous().rhs
    assert sp.simplify(derived - paper) == sp.zeros(3, 1)


def test_neglected_terms_are_second_order_in_speed_and_third_in_turn_rate():
    der = derive_continuous()
    assert der.speed[1] == 0 and der.turn_rate[0] == 0 and der.turn_rate[2] == 0
    assert der.speed[2] != 0 and der.turn_rate[3] != 0
    # the delta^2 speed term is -(1/8) e_p^T Hess(G) e_p
    g = G_FUN(X, Y)
    e_p = sp.Matrix([-sp.sin(THETA), sp.cos(THETA)])
    H = sp.hessian(g, (X, Y))
    assert sp.simplify(der.speed[2] - (e_p.T * H * e_p)[0] / 8) == 0


def test_derivation_matches_sympy_series_of_a_concrete_vehicle():
    """Independent check: differentiate the concrete two-sensor model in delta at delta = 0."""
    veh = bv.Vehicle(bv.inverse_distance(), bv.Connection.from_expr("4 - s + 0.3*sin(s)"))
    ts = bv.two_sensor(veh)
    co = bv.continuous(veh)
    rng = np.random.default_rng(1)
    pts = [{X: a, Y: b, THETA: c, D: 0.7} for a, b, c in rng.uniform(-2, 2, (3, 3))]
    v1 = sp.diff(ts.speed, DELTA).subs(DELTA, 0)
    w0 = ts.turn_rate.subs(DELTA, 0)
    w1 = sp.diff(ts.turn_rate, DELTA).subs(DELTA, 0)
    for p in pts:
        assert float(ts.speed.subs({**p, DELTA: 0})) == pytest.approx(float(co.speed.subs(p)), rel=1e-12)
        assert abs(float(v1.subs(p))) < 1e-12
        assert abs(float(w0.subs(p))) < 1e-12
        assert float(w1.subs(p)) == pytest.approx(float(sp.diff(co.turn_rate, DELTA).subs(p)), rel=1e-10)


def test_general_forms_print():
    text = str(bv.two_sensor())
    assert "F(S(" in text and "delta" in text
    assert r"\dot\theta" in bv.continuous().latex()


def test_models_agree_to_second_order_in_delta():
    """Fix delta/d = 1 (so eq. 1's turn rate is unchanged) and shrink delta: the gap between the
    two models over a short horizon must shrink as delta^2 (measured slope of log gap vs log delta)."""
    S, F = bv.inverse_square(), bv.linear(4.0)
    deltas = np.array([0.4, 0.2, 0.1, 0.05])
    gaps = []
    for dl in deltas:
        veh = bv.Vehicle(S, F, delta=dl, d=dl)
        kw = dict(method="rk4", dt=0.01)
        a = bv.simulate(veh, [[3.0, 1.0, 2.0], [-2.0, 2.5, -0.5]], 2.0, model="two-sensor", **kw)
        b = bv.simulate(veh, [[3.0, 1.0, 2.0], [-2.0, 2.5, -0.5]], 2.0, model="continuous", **kw)
        gaps.append(np.abs(a.poses - b.poses).max())
    slope = np.polyfit(np.log(deltas), np.log(gaps), 1)[0]
    assert 1.8 < slope < 2.2, (slope, gaps)


def test_model_cache_shared_across_weights():
    S = bv.inverse_square()
    a = bv.model_of(bv.Vehicle(S, bv.RBF([1.0, 0.0, -1.0])), "two-sensor")
    b = bv.model_of(bv.Vehicle(S, bv.RBF([5.0, 1.0, 2.0]), delta=0.5), "two-sensor")
    assert a is b
    with pytest.raises(ValueError, match="model"):
        bv.model_of(bv.Vehicle(S, bv.RBF([1.0])), "three-sensor")


def test_numpy_rhs_matches_casadi_rhs():
    from bvtheory.integrate import casadi_rhs

    veh = bv.Vehicle(bv.inverse_square(), bv.RBF(np.linspace(3, -1, 6)), delta=0.3, d=0.25)
    for name in ("two-sensor", "continuous"):
        m = bv.model_of(veh, name)
        pose = np.array([1.2, -0.7, 0.4])
        np.testing.assert_allclose(np.asarray(casadi_rhs(m)(pose, veh.params)).ravel(),
                                   m.numpy_rhs(pose, veh.params), rtol=1e-13, atol=1e-15)
