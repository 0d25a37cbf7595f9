"""The Monotone family: valid by construction for every parameter value.

Known answers. With c = pos(u), Phi the standard normal CDF and phi its density,
F(s) = sum_i c_i (Phi((s* - c'_i)/w) - Phi((s - c'_i)/w)) and F'(s) = -sum_i c_i phi((s - c'_i)/w)/w
(the fundamental theorem of calculus on b_i = int_s^{s*} N(t; c'_i, w) dt). One kernel, u = 0,
softplus: c = log 2. Rest radius of the two-sensor vehicle on S = g0/(1 + eta r^2) with zero s*:
the sensors sit on the circle r0^2 = (g0/s* - 1)/eta, the midpoint at sqrt(r0^2 - delta^2/4).
"""

import json
import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy import stats

import bvtheory as bv
from bvtheory.connection import (
    DEFAULT_S_STAR_RANGE,
    Monotone,
    monotone,
    monotone_for,
    two_sensor_rest_limit,
)

#: Distance below s* from which positivity is asserted on a grid: closer, F ~ |F'(s*)| (s* - s)
#: meets the rounding of the erf differences (the exact statement F > 0 on [s_lo, s*) is proved
#: by interval arithmetic in bv.check).
GRID_GAP = 1e-3

params = st.lists(st.floats(-5.0, 5.0), min_size=2, max_size=12)


def _hand(F: Monotone, s):
    s = np.asarray(s, float)[..., None]
    c = F.coefficients
    w = F.width
    val = (c * (stats.norm.cdf((F.s_star - F.centres) / w) - stats.norm.cdf((s - F.centres) / w))).sum(-1)
    der = -(c * stats.norm.pdf((s - F.centres) / w) / w).sum(-1)
    return val, der


@pytest.mark.slow
@settings(max_examples=60, deadline=None)
@given(u=params, positive=st.sampled_from(["softplus", "exp"]),
       v=st.one_of(st.none(), st.floats(-8.0, 8.0)))
def test_every_parameter_vector_satisfies_the_conditions(u, positive, v):
    kw = {"s_star_range": (3.0, 4.0), "v": v} if v is not None else {}
    F = Monotone(u, s_max=4.0, positive=positive, **kw)
    assert 3.0 <= F.s_star <= 4.0
    scale = float(F.coefficients.sum())
    assert abs(float(F(F.s_star))) <= 1e-13 * max(scale, 1.0)             # (ii) F(s*) = 0
    below = np.linspace(0.0, F.s_star - GRID_GAP, 400)
    assert np.all(F(below) > 0)                                            # (i) F > 0 below s*
    everywhere = np.linspace(-2.0, 7.0, 500)
    assert np.all(F.derivative(everywhere) < 0)                            # (iii) F' < 0
    val, der = _hand(F, everywhere)
    np.testing.assert_allclose(F(everywhere), val, rtol=1e-9, atol=1e-12 * max(scale, 1.0))
    np.testing.assert_allclose(F.derivative(everywhere), der, rtol=1e-9, atol=1e-300)


@settings(max_examples=40, deadline=None)
@given(u=params, v=st.floats(-30.0, 30.0), positive=st.sampled_from(["softplus", "exp"]),
       learned=st.booleans())
def test_json_round_trip_is_exact(u, v, positive, learned, tmp_path_factory):
    kw = {"s_star_range": (2.5, 3.9), "v": v} if learned else {"s_star": 3.7}
    F = Monotone(u, s_max=4.0, positive=positive, **kw)
    G = bv.connection_from_dict(json.loads(json.dumps(F.to_dict())))
    assert isinstance(G, Monotone) and G == F
    np.testing.assert_array_equal(G.params, F.params)
    assert G.s_star == F.s_star
    path = F.save(tmp_path_factory.mktemp("m") / "F.json")
    assert bv.load_connection(path) == F


def test_single_kernel_by_hand():
    F = Monotone([0.0], centres=[2.0], width=0.5, s_star=3.0)
    assert F.coefficients[0] == pytest.approx(math.log(2.0), rel=1e-15)
    for s in (0.0, 1.7, 2.0, 3.0, 3.4):
        ref = math.log(2.0) * (stats.norm.cdf(2.0) - stats.norm.cdf((s - 2.0) / 0.5))
        assert float(F(s)) == pytest.approx(ref, rel=1e-12, abs=1e-15)
        dref = -math.log(2.0) * stats.norm.pdf((s - 2.0) / 0.5) / 0.5
        assert float(F.derivative(s)) == pytest.approx(dref, rel=1e-12)
    E = Monotone([0.0], centres=[2.0], width=0.5, s_star=3.0, positive="exp")
    assert float(E(2.0)) == pytest.approx(stats.norm.cdf(2.0) - 0.5, rel=1e-12)


def test_learned_s_star_is_the_sigmoid_of_v():
    F = Monotone(np.zeros(4), s_max=4.0, s_star_range=(3.0, 4.0), v=math.log(3.0))
    assert F.s_star == pytest.approx(3.75, rel=1e-15)       # sigmoid(log 3) = 3/4
    assert F.n_params == 5 and F.params[-1] == pytest.approx(math.log(3.0))
    G = F.with_params([0.1, 0.2, 0.3, 0.4, -50.0])
    assert G.s_star == pytest.approx(3.0) and G.structure_key == F.structure_key
    assert abs(float(G(G.s_star))) < 1e-13


def test_casadi_symbolic_and_numeric_parameters_agree_with_numpy():
    import casadi as ca

    F = monotone(7, u=np.linspace(-1, 2, 7), v=0.3)
    s, p = ca.SX.sym("s"), ca.SX.sym("p", F.n_params)
    f_sym = ca.Function("f", [s, p], [F.casadi(s, p)])
    f_num = ca.Function("g", [s], [F.casadi(s)])
    for sv in [0.0, 1.3, F.s_star, 3.9, 5.0]:
        assert float(f_sym(sv, F.params)) == pytest.approx(float(F(sv)), rel=1e-12, abs=1e-13)
        assert float(f_num(sv)) == pytest.approx(float(F(sv)), rel=1e-12, abs=1e-13)
    # the parameter gradient is finite for extreme u (stable softplus) and positive (c grows with u)
    g = ca.Function("dg", [s, p], [ca.gradient(F.casadi(s, p), p)])
    big = np.array([800.0, -800.0, 0.0, 1.0, 2.0, 3.0, 4.0, 0.0])
    grad = np.asarray(g(1.0, big)).ravel()
    assert np.all(np.isfinite(grad)) and np.all(grad[:7] >= 0) and grad[0] > 0


def test_validation():
    with pytest.raises(ValueError, match="`positive`"):
        Monotone([0.0, 1.0], positive="relu")
    with pytest.raises(ValueError, match="not both"):
        Monotone([0.0, 1.0], s_star=3.0, s_star_range=(3.0, 4.0))
    with pytest.raises(ValueError, match="`s_star_range`"):
        Monotone([0.0, 1.0], s_star_range=(4.0, 3.0))
    with pytest.raises(ValueError, match="`v`"):
        Monotone([0.0, 1.0], v=1.0)
    with pytest.raises(ValueError, match="`u`|`weights`"):
        Monotone([0.0, float("nan")])
    with pytest.raises(ValueError, match="`params`"):
        monotone(3).with_params([1.0, 2.0])
    good = monotone(3).to_dict()
    for bad, msg in [({**good, "extra": 1}, "unknown"), ({k: v for k, v in good.items() if k != "v"}, "'v'"),
                     ({**good, "s_star": 3.0}, "both"), ({**good, "positive": 3}, "positive"),
                     ({**good, "width": -1.0}, "width")]:
        with pytest.raises(ValueError, match=msg):
            bv.connection_from_dict(bad)


def test_rest_limit_and_family_for_a_vehicle():
    S = bv.inverse_square()
    assert two_sensor_rest_limit(S, 0.2) == pytest.approx(4.0 / (1 + 0.25 * 0.01), rel=1e-14)
    S2 = bv.inverse_distance()
    assert two_sensor_rest_limit(S2, 0.2) == pytest.approx(4.0 / math.sqrt(1 + 0.25 * 0.01), rel=1e-14)
    F = monotone_for(S, 0.2, 10)
    assert F.s_star_range == pytest.approx((DEFAULT_S_STAR_RANGE[0] * 4.0, 4.0 / 1.0025))
    assert F.centres[-1] == 4.0


def test_simulated_rest_radius_is_the_closed_form():
    g0, eta, delta, s_star = 4.0, 0.25, 0.2, 3.5
    F = Monotone(np.linspace(1.0, -1.0, 8), s_max=4.0, s_star=s_star)
    veh = bv.Vehicle(bv.inverse_square(g0=g0, eta=eta), F, delta=delta, d=0.2)
    poses = bv.sample_start_poses(1, 12, half_width=4.0)
    traj = bv.simulate(veh, poses, t_final=60.0)
    r_mid = math.sqrt((g0 / s_star - 1) / eta - delta**2 / 4)
    r = traj.distance_to()[:, -1]
    at_rest = np.abs(r - r_mid) < 1e-3
    assert at_rest.mean() >= 0.75, r        # the others never turned in (basin < 1)
    assert np.all(r[~at_rest] > 10.0)


@pytest.mark.slow
def test_zero_at_the_peak_leaves_the_two_sensor_vehicle_without_rest():
    """Why s* is learned below the rest limit: with s* = S(source) the vehicle reaches the
    source, circles and eventually leaves along a ray; with s* below the limit it stops."""
    poses = bv.sample_start_poses(0, 40, half_width=5.0)
    S = bv.inverse_square()
    at_peak = bv.Vehicle(S, Monotone(np.zeros(10), s_max=4.0))
    below = bv.Vehicle(S, Monotone(np.zeros(10), s_max=4.0, s_star=3.9))
    r_peak = bv.simulate(at_peak, poses, t_final=100.0).distance_to()
    r_below = bv.simulate(below, poses, t_final=100.0).distance_to()
    came = r_peak.min(axis=1) < 0.05                     # reached the source ...
    assert came.mean() > 0.3
    assert np.median(r_peak[came, -1]) > 10.0           # ... and left it again
    stopped = r_below.min(axis=1) < 0.35
    r_rest = math.sqrt((4.0 / 3.9 - 1) / 0.25 - 0.01)
    np.testing.assert_allclose(r_below[stopped, -1], r_rest, atol=1e-3)
    assert stopped.mean() == pytest.approx(came.mean(), abs=0.1)


@pytest.mark.slow
@settings(max_examples=15, deadline=None)
@given(u=st.lists(st.floats(-4.0, 4.0), min_size=7, max_size=7), v=st.floats(-8.0, 8.0),
       stimulus=st.sampled_from(["inverse-square", "inverse-distance"]))
def test_bv_check_conditions_i_to_iii_pass_for_every_parameter_vector(u, v, stimulus):
    """The sound interval proofs of bv.check, not a grid: every member of the family passes."""
    from bvtheory.checks import check

    S = bv.get_stimulus(stimulus)
    F = monotone_for(S, 0.2, 7).with_params([*u, v])
    rep = check(bv.Vehicle(S, F), basin_samples=0)
    for cond in ("positivity", "zero_crossing", "monotonicity"):
        assert rep.conditions[cond]["passed"], rep.reasons
    assert rep.s0 == pytest.approx(F.s_star, abs=1e-9)
