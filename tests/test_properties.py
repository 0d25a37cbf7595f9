"""Property tests (hypothesis) of the core: round trips exact, batch = per-pose, validation total.

The analysis properties (attractor points on S = s0, ``check`` never raising) live with the
analysis tests; these are the ones that hold for every valid input of the core.
"""

import json

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

import bvtheory as bv

finite = st.floats(min_value=-1e6, max_value=1e6, allow_nan=False, allow_infinity=False)
positive = st.floats(min_value=1e-3, max_value=1e3, allow_nan=False, allow_infinity=False)
#: Few examples: every example builds sympy/CasADi objects (tens of ms each).
FEW = settings(max_examples=25, deadline=None, suppress_health_check=[HealthCheck.too_slow])


@FEW
@given(w=st.lists(finite, min_size=1, max_size=12), width=positive,
       s_max=st.floats(min_value=0.1, max_value=100.0))
def test_rbf_json_round_trip_is_exact(w, width, s_max):
    F = bv.RBF(w, s_max=s_max, width=width)
    G = bv.connection_from_dict(json.loads(json.dumps(F.to_dict(), allow_nan=False)))
    assert G == F
    np.testing.assert_array_equal(G.weights, F.weights)
    np.testing.assert_array_equal(G.centres, F.centres)
    assert G.width == F.width


@FEW
@given(s0=finite, k=finite)
def test_linear_json_round_trip_is_exact(s0, k):
    F = bv.linear(s0, k)
    G = bv.connection_from_dict(json.loads(json.dumps(F.to_dict())))
    assert G == F and G.s0 == F.s0 and G.k == F.k


@FEW
@given(g0=positive, eta=positive, cx=st.floats(-10, 10), cy=st.floats(-10, 10))
def test_stimulus_dict_round_trip(g0, eta, cx, cy):
    S = bv.inverse_square(g0=g0, eta=eta, centre=(cx, cy))
    T = bv.Stimulus.from_dict(json.loads(json.dumps(S.to_dict())))
    pts = np.array([[cx, cy], [cx + 1.0, cy - 0.5]])
    np.testing.assert_array_equal(T.value(pts[:, 0], pts[:, 1]), S.value(pts[:, 0], pts[:, 1]))
    assert T.source == S.source


poses = st.tuples(st.floats(-5, 5), st.floats(-5, 5), st.floats(-np.pi, np.pi))


@settings(max_examples=15, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(p=st.lists(poses, min_size=2, max_size=5),
       w=st.lists(st.floats(-2, 2), min_size=3, max_size=3),
       delta=st.floats(0.05, 0.5), d=st.floats(0.05, 0.5),
       method=st.sampled_from(["euler", "rk4"]))
def test_batch_equals_per_pose(p, w, delta, d, method):
    veh = bv.Vehicle(bv.inverse_square(), bv.RBF(w, s_max=4.0), delta=delta, d=d)
    batch = bv.simulate(veh, p, t_final=1.0, method=method, on_nonfinite="flag")
    for j, pose in enumerate(p):
        one = bv.simulate(veh, pose, t_final=1.0, method=method, on_nonfinite="flag")
        np.testing.assert_array_equal(batch.poses[j], one.poses)


@FEW
@given(delta=st.one_of(st.floats(max_value=0.0), st.just(float("nan")), st.just(float("inf"))))
def test_vehicle_rejects_every_bad_delta(delta):
    with pytest.raises(ValueError, match="delta"):
        bv.Vehicle(bv.inverse_square(), bv.linear(3.0), delta=delta)


@FEW
@given(text=st.text(max_size=40))
def test_parser_never_raises_anything_but_valueerror(text):
    """Any string is either a valid expression in s or a ValueError: never another exception."""
    try:
        bv.Connection.from_expr(text)
    except ValueError:
        pass


# ---------------------------------------------------------------- analysis properties

stimuli = st.sampled_from(["inverse-square", "inverse-distance"])


@settings(max_examples=20, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(kind=stimuli, g0=st.floats(1.0, 10.0), eta=st.floats(0.05, 2.0), frac=st.floats(0.3, 0.97),
       delta=st.floats(0.02, 0.4), model=st.sampled_from(["two-sensor", "continuous"]))
def test_attractor_points_lie_on_the_level_set(kind, g0, eta, frac, delta, model):
    """Continuous model: every point has S = s0; two-sensor: both sensors read s0."""
    S = bv.get_stimulus(kind, g0=g0, eta=eta)
    s0 = frac * g0
    veh = bv.Vehicle(S, bv.linear(s0=s0), delta=delta, d=0.05)
    att = bv.attractor(veh, model)
    assert att.s0 == pytest.approx(s0, rel=1e-9)
    if att.kind == "none":
        return
    pts = np.asarray(att.points)
    if model == "continuous":
        np.testing.assert_allclose(S.value(pts[:, 0], pts[:, 1]), s0, rtol=1e-8)
    else:
        e_p = np.column_stack([-np.sin(att.headings), np.cos(att.headings)])
        for sign in (-1, 1):
            sens = pts + sign * delta / 2 * e_p
            np.testing.assert_allclose(S.value(sens[:, 0], sens[:, 1]), s0, rtol=1e-8)


@pytest.mark.slow
@settings(max_examples=20, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(kind=stimuli, w=st.lists(st.floats(-3.0, 5.0), min_size=3, max_size=10),
       width=st.one_of(st.none(), st.floats(0.1, 3.0)), delta=st.floats(0.02, 0.5),
       d=st.floats(0.02, 0.5))
def test_check_never_raises_on_valid_input(kind, w, width, delta, d):
    veh = bv.Vehicle(bv.get_stimulus(kind), bv.RBF(w, s_max=4.0, width=width), delta=delta, d=d)
    rep = bv.check(veh, basin_samples=4)
    assert isinstance(rep.passed, bool)
    json.dumps(rep.to_dict(), allow_nan=False)
    assert rep.reasons
