"""Policies of both readings: the one model, the wirings, networks, enclosures, where they rest.

The known answers are derived in docs/controllers.md (inverse-square stimulus, linear wirings).
"""

from __future__ import annotations

import hashlib
import json
import math
from pathlib import Path

import numpy as np
import pytest
from scipy.optimize import brentq

import bvtheory as bv
from bvtheory.model import model_of
from bvtheory.network import NetworkPolicy
from bvtheory.policy import ExprPolicy, Wiring, as_policy, controller_from_dict, load_controller
from bvtheory.steps import fast_step

DATA = Path(__file__).parent / "data"
S = bv.inverse_square()          # g0 = 4, eta = 0.25
G0, ETA, DELTA, D, DT = 4.0, 0.25, 0.2, 0.05, 0.05


# ------------------------------------------------------------------------ a connection is unchanged


def _connections() -> dict:
    return {"rbf": bv.RBF(np.linspace(2, -1, 8), s_max=4.0), "linear": bv.linear(s0=3.0),
            "monotone": bv.monotone(5),
            "mlp": bv.MLP([{"weights": [[-1.0], [1.0]], "bias": [3.0, 0.0], "activation": "tanh"},
                           {"weights": [[1.0, -0.5]], "bias": [0.0], "activation": "identity"}])}


def test_the_generated_step_of_a_connection_is_what_it_was_before_policies():
    ref = json.loads((DATA / "connection_steps.json").read_text())
    import casadi

    if casadi.__version__ != ref["casadi"]:
        pytest.skip(f"the reference digests were taken with CasADi {ref['casadi']}")
    for name, F in _connections().items():
        fn = fast_step(bv.Vehicle(S, F), "euler", DT).fn
        assert hashlib.sha256(fn.serialize().encode()).hexdigest()[:16] == ref["steps"][name], name


def test_same_side_wiring_of_F_is_vehicle_3a_term_for_term():
    for F in (bv.linear(s0=3.0), bv.RBF(np.linspace(2, -1, 6), s_max=4.0)):
        a, b = model_of(bv.Vehicle(S, F)), model_of(bv.Vehicle(S, Wiring(F)))
        assert a.rhs == b.rhs and a.params == b.params
    poses = np.random.default_rng(0).uniform(-3, 3, (6, 3))
    F = bv.RBF(np.linspace(2, -1, 6), s_max=4.0)
    t1 = bv.simulate(bv.Vehicle(S, F), poses, 10.0).poses
    t2 = bv.simulate(bv.Vehicle(S, Wiring(F)), poses, 10.0).poses
    np.testing.assert_allclose(t2, t1, rtol=0, atol=1e-11)


# ------------------------------------------------------------------------ the wirings


@pytest.mark.parametrize("name, expected", [("2a", [2 * (1 - 3), 2 * (2 - 3)]), ("2b", [2 * (2 - 3), 2 * (1 - 3)]),
                                            ("3a", [2 * (3 - 1), 2 * (3 - 2)]), ("3b", [2 * (3 - 2), 2 * (3 - 1)])])
def test_wirings_are_braitenbergs_linear_vehicles(name, expected):
    P = bv.wiring(name, k=2.0, c=3.0)
    assert P([1.0, 2.0]).tolist() == expected
    J = P.jacobian([1.0, 2.0])
    crossed, excit = name.endswith("b"), name.startswith("2")
    sign = 2.0 if excit else -2.0
    assert J.tolist() == ([[0, sign], [sign, 0]] if crossed else [[sign, 0], [0, sign]])
    assert bv.Policy.from_dict(P.to_dict()) == P


def test_wiring_refusals_name_the_argument():
    with pytest.raises(ValueError, match="`name` must be one of"):
        bv.wiring("4a", c=3.0)
    with pytest.raises(ValueError, match="`k` must be a finite number > 0"):
        bv.wiring("3a", k=-1.0, c=3.0)
    with pytest.raises(TypeError, match="`connection` must be a Connection F"):
        bv.Vehicle(S, "3 - s")  # type: ignore[arg-type]


def test_policy_files_round_trip(tmp_path):
    net = NetworkPolicy.from_layers([{"weights": [[0.5, -1.0], [1.0, 0.2], [0.1, 0.1]], "bias": [0.0, 1.0, -1.0],
                                      "activation": "tanh"},
                                     {"weights": [[1.0, 0.0, 2.0], [0.0, 1.0, -1.0]], "bias": [0.1, 0.2],
                                      "activation": "identity"}])
    for P in (bv.wiring("3b", k=1.5, c=3.0), ExprPolicy("3 - s_r", "3 - s_l + 0.1*s_r"), net):
        path = P.save(tmp_path / f"{P.kind}.json")
        Q = bv.load_connection(path)
        assert Q == P and Q.structure_key == P.structure_key
        r = np.random.default_rng(1).uniform(0, 4, (5, 2))
        np.testing.assert_array_equal(Q(r), P(r))
    # an MLP JSON with two inputs and two outputs is a policy; one of 1 x 1 stays a connection
    mlp = {"type": "mlp", "layers": [{"weights": [[0.0, -1.0], [-1.0, 0.0]], "bias": [3.0, 3.0],
                                      "activation": "identity"}]}
    (tmp_path / "p.json").write_text(json.dumps(mlp))
    P = load_controller(tmp_path / "p.json")
    assert isinstance(P, NetworkPolicy) and P([2.0, 2.5]).tolist() == [0.5, 1.0]
    assert isinstance(controller_from_dict(bv.linear(s0=3.0).to_dict()), bv.Connection)
    with pytest.raises(ValueError, match="controller field 'type' is 'wheel'"):
        controller_from_dict({"type": "wheel"})


def test_a_vehicle_with_a_policy_saves_and_loads():
    veh = bv.Vehicle(S, bv.wiring("2b", k=1.0, c=0.5), 0.2, 0.05)
    back = bv.Vehicle.from_dict(json.loads(json.dumps(veh.to_dict())))
    assert back.connection == veh.connection and not back.has_connection
    assert isinstance(as_policy(bv.linear(s0=3.0)), Wiring)


# ------------------------------------------------------------------------ networks: the numeric forms


def _random_network(rng, hidden=16, act="tanh") -> NetworkPolicy:
    return NetworkPolicy.from_layers([
        {"weights": rng.normal(0, 1, (hidden, 2)).tolist(), "bias": rng.normal(0, 1, hidden).tolist(),
         "activation": act},
        {"weights": rng.normal(0, 0.5, (2, hidden)).tolist(), "bias": rng.normal(0, 0.5, 2).tolist(),
         "activation": "identity"}])


def _odd_program() -> NetworkPolicy:
    """Every operation once: affine, act (relu, softplus, sigmoid), mul, add, sub, addc, mulc, clip,
    concat, slice."""
    rng = np.random.default_rng(3)
    return NetworkPolicy([
        ["affine", 0, rng.normal(0, 1, (4, 2)).tolist(), rng.normal(0, 1, 4).tolist()],   # 1
        ["act", 1, "softplus"],                                                           # 2
        ["act", 1, "sigmoid"],                                                            # 3
        ["mul", 2, 3],                                                                    # 4
        ["slice", 4, 0, 2],                                                               # 5
        ["slice", 1, 2, 4],                                                               # 6
        ["act", 6, "relu"],                                                               # 7
        ["sub", 5, 7],                                                                    # 8
        ["addc", 8, [0.5, -0.25]],                                                        # 9
        ["mulc", 9, [-2.0, 1.5]],                                                         # 10
        ["clip", 10, [-1.0, -3.0], [2.0, 0.5]],                                           # 11
        ["concat", [11, 0]],                                                              # 12
        ["affine", 12, rng.normal(0, 1, (2, 4)).tolist(), None],                          # 13
        ["add", 13, 0],                                                                   # 14
    ])


@pytest.mark.parametrize("make", [lambda: _random_network(np.random.default_rng(0)), _odd_program])
def test_network_derivatives_and_casadi_agree_with_the_forward_pass(make):
    import casadi as ca

    P = make()
    r = np.random.default_rng(5).uniform(0.2, 4.0, (20, 2))
    h = 1e-6
    Jn = np.stack([(P(r + h * e) - P(r - h * e)) / (2 * h) for e in np.eye(2)], axis=-1)
    np.testing.assert_allclose(P.jacobian(r), Jn, atol=1e-7)
    Hn = np.stack([(P.jacobian(r + h * e) - P.jacobian(r - h * e)) / (2 * h) for e in np.eye(2)], axis=-1)
    np.testing.assert_allclose(P.hessian(r), Hn, atol=1e-6)
    f = P.program.casadi_functions[0]
    out = np.array([np.asarray(f(a, b)).ravel() for a, b in r])
    np.testing.assert_allclose(out, P(r), rtol=1e-14, atol=1e-14)
    # the sympy nodes evaluate (and differentiate) to the same numbers
    vl, vr = P.template(())
    import sympy as sp

    from bvtheory.policy import S_L, S_R

    g = sp.lambdify((S_L, S_R), [sp.diff(vl, S_R), sp.diff(vr, S_L, S_R)])
    a, b = g(r[:, 0], r[:, 1])
    np.testing.assert_allclose(a, P.jacobian(r)[:, 0, 1], rtol=1e-14)
    np.testing.assert_allclose(b, P.hessian(r)[:, 1, 0, 1], rtol=1e-14)
    assert isinstance(ca.Function, type)


def test_a_2_64_64_2_network_builds_and_simulates_and_matches_the_numpy_model():
    rng = np.random.default_rng(2)
    layers = [{"weights": rng.normal(0, 0.5, (64, 2)).tolist(), "bias": rng.normal(0, 0.5, 64).tolist(),
               "activation": "tanh"},
              {"weights": rng.normal(0, 0.2, (64, 64)).tolist(), "bias": rng.normal(0, 0.2, 64).tolist(),
               "activation": "tanh"},
              {"weights": rng.normal(0, 0.2, (2, 64)).tolist(), "bias": [0.5, 0.5], "activation": "identity"}]
    veh = bv.Vehicle(S, NetworkPolicy.from_layers(layers))
    poses = rng.uniform(-3, 3, (4, 3))
    tr = bv.simulate(veh, poses, 2.0)
    # an independent Euler loop on the generated NumPy model
    m = model_of(veh)
    z = poses.copy()
    for _ in range(40):
        z = z + DT * m.numpy_rhs(z, veh.params)
    np.testing.assert_allclose(tr.final, z, atol=1e-10)


# ------------------------------------------------------------------------ enclosures


@pytest.mark.parametrize("make", [lambda: _random_network(np.random.default_rng(7)),
                                  lambda: _random_network(np.random.default_rng(8), act="relu"),
                                  _odd_program])
def test_enclosures_are_sound_at_random_points_of_random_boxes(make):
    P = make()
    rng = np.random.default_rng(11)
    for width in (2.0, 0.3, 1e-3, 0.0):
        lo = rng.uniform(0.0, 4.0, (40, 2))
        box = np.stack([lo, lo + width * rng.uniform(0, 1, (40, 2))], axis=-1)
        e = P.enclose(box)
        t = rng.uniform(0, 1, (40, 200, 2))
        pts = box[:, None, :, 0] + t * (box[:, None, :, 1] - box[:, None, :, 0])
        v = P(pts)
        J = P.jacobian(pts)
        # the float forward pass has its own rounding (1 - tanh^2 is off by ~1e-16): allowed 1e-13
        eps = 1e-13
        assert np.all(e.lo[:, None] <= v + eps) and np.all(v - eps <= e.hi[:, None])
        assert np.all(e.jac_lo[:, None] <= J + eps) and np.all(J - eps <= e.jac_hi[:, None])
        if width == 0.0:   # a point: the enclosure is tight to rounding
            assert np.all(e.hi - e.lo <= 1e-12 * (1 + np.abs(e.hi)))


def test_enclosures_hold_the_exact_values_at_points():
    """At degenerate boxes the enclosure is a few ulps wide: against 40-digit values (mpmath)."""
    import mpmath as mp

    P = _random_network(np.random.default_rng(7))
    (W1, b1), (W2, b2) = [(op[2], op[3]) for op in P.program.ops if op[0] == "affine"]
    x = np.random.default_rng(4).uniform(0.0, 4.0, (30, 2))
    e = P.enclose(np.stack([x, x], axis=-1))
    with mp.workdps(40):
        for k in range(x.shape[0]):
            z = [sum(mp.mpf(W1[i, j]) * mp.mpf(x[k, j]) for j in range(2)) + mp.mpf(b1[i]) for i in range(W1.shape[0])]
            h = [mp.tanh(zi) for zi in z]
            for o in range(2):
                v = sum(mp.mpf(W2[o, i]) * h[i] for i in range(len(h))) + mp.mpf(b2[o])
                assert e.lo[k, o] <= v <= e.hi[k, o]
                for j in range(2):
                    d = sum(mp.mpf(W2[o, i]) * (1 - h[i] ** 2) * mp.mpf(W1[i, j]) for i in range(len(h)))
                    assert e.jac_lo[k, o, j] <= d <= e.jac_hi[k, o, j]


def test_wiring_enclosure_comes_from_F_where_F_bounds_itself():
    F = bv.MLP([{"weights": [[-1.0], [1.0]], "bias": [3.0, 0.0], "activation": "tanh"},
                {"weights": [[1.0, -0.5]], "bias": [0.0], "activation": "identity"}])
    P = Wiring(F, crossed=True)
    e = P.enclose([[1.0, 1.5], [2.0, 2.5]])
    s = np.random.default_rng(0).uniform([1.0, 2.0], [1.5, 2.5], (500, 2))
    v = P(s)
    assert np.all(e.lo <= v) and np.all(v <= e.hi)
    assert e.jac_lo[0, 0, 0] == e.jac_hi[0, 0, 0] == 0.0     # v_L does not depend on S_L when crossed
    assert Wiring(bv.linear(s0=3.0)).enclose([[1, 2], [1, 2]]) is None   # an expression: the evaluator bounds it


# ------------------------------------------------------------------------ where the wirings rest and circle


def _S(r):
    return G0 / (1 + ETA * r * r)


def _dP(q):   # d S / d (r^2)
    return -G0 * ETA / (1 + ETA * q) ** 2


@pytest.mark.parametrize("name", ["2a", "2b", "3a", "3b"])
def test_linear_wirings_rest_and_circle_where_the_hand_derivation_says(name):
    k, c = 1.0, 3.0
    veh = bv.Vehicle(S, bv.wiring(name, k=k, c=c), DELTA, D)
    att = bv.attractor(veh)
    # rest poses: both sensors read c, r0^2 = (g0/c - 1)/eta, midpoint r_m = sqrt(r0^2 - delta^2/4)
    r0sq = (G0 / c - 1) / ETA
    r_m = math.sqrt(r0sq - DELTA**2 / 4)
    p = _dP(r0sq)
    f = k if name.startswith("2") else -k                       # F'(c)
    crossed = name.endswith("b")
    for form in ("ode", "euler"):
        rest = att.rest_poses(form)
        assert len(rest) == 2, (form, rest)
        for fp in rest:
            assert fp.r == pytest.approx(r_m, rel=1e-10)
            facing = abs(fp.alpha) < 1e-8
            assert facing or abs(abs(fp.alpha) - math.pi) < 1e-8
            sgn = 1.0 if facing else -1.0                         # alpha = 0 facing the source, pi away
            lam_r = -2 * f * p * r_m * sgn
            lam_a = (2 if crossed else -2) * f * p * DELTA * r_m / D * sgn
            lam = np.sort([lam_r, lam_a])
            got = np.sort(fp.eigenvalues.real)
            if form == "ode":
                np.testing.assert_allclose(got, lam, rtol=1e-5)
            else:                                                 # the Euler multipliers: 1 + dt lambda
                np.testing.assert_allclose(got, np.sort(1 + DT * lam), rtol=1e-6)
            want = ("attracting" if max(lam) < 0 else "repelling" if min(lam) > 0 else "saddle")
            assert fp.kind == want
    # circles of the ODE: tangent (alpha = -+pi/2), a = S(r - delta/2), b = S(r + delta/2),
    # a + b - 2c = -+ 2 r (a - b)/d (sign: - for 2a and 3a, + for 2b and 3b)
    sign = -1.0 if name in ("2a", "3a") else 1.0

    def h(r):
        a, b = _S(r - DELTA / 2), _S(r + DELTA / 2)
        return a + b - 2 * c - sign * 2 * r * (a - b) / D

    rr = np.geomspace(DELTA / 2, 30, 4000)
    hv = h(rr)
    roots = [brentq(h, rr[i], rr[i + 1], xtol=1e-14) for i in np.flatnonzero(hv[:-1] * hv[1:] < 0)]
    circles = att.circles("ode")
    assert sorted({round(fp.r, 8) for fp in circles}) == sorted({round(r, 8) for r in roots})
    for fp in circles:
        assert abs(abs(fp.alpha) - math.pi / 2) < 1e-8
        a, b = _S(fp.r - DELTA / 2), _S(fp.r + DELTA / 2)
        assert fp.speed == pytest.approx(f * (a + b - 2 * c) / 2, rel=1e-8)     # v = (F(a) + F(b))/2
    assert len(att.circles("euler")) == len(circles)


def test_euler_circles_are_kept_by_the_simulated_vehicle():
    veh = bv.Vehicle(S, bv.wiring("3a", k=1.0, c=3.0), DELTA, D)
    (fp, *_) = bv.attractor(veh).circles("euler")
    pose = np.array([fp.r, 0.0, fp.alpha + np.pi])
    tr = bv.simulate(veh, pose, t_final=5.0)
    r = np.hypot(tr.poses[:, 0], tr.poses[:, 1])
    alpha = np.angle(np.exp(1j * (tr.poses[:, 2] - np.arctan2(-tr.poses[:, 1], -tr.poses[:, 0]))))
    assert np.max(np.abs(r - fp.r)) < 1e-8 and np.max(np.abs(alpha - fp.alpha)) < 1e-8
    assert np.hypot(*(tr.final[:2] - pose[:2])) > 1.0     # it moved: a circle, not a rest pose


def test_policy_basins_equal_the_connection_basins():
    F = bv.linear(s0=3.0)
    a = bv.basins(bv.Vehicle(S, F), n=60, seed=1)
    b = bv.basins(bv.Vehicle(S, bv.wiring("3a", k=1.0, c=3.0)), n=60, seed=1)
    assert a.labels.tolist() == b.labels.tolist()
    assert b.attractor.radius == pytest.approx(a.attractor.radius, rel=1e-12)


def test_check_of_a_policy_says_which_conditions_apply():
    rep = bv.check(bv.Vehicle(S, bv.wiring("3b", k=1.0, c=3.0)), basin_samples=0)
    assert not rep.passed
    for name in ("positivity", "zero_crossing", "monotonicity"):
        assert rep.conditions[name]["skipped"] and "does not apply" in rep.conditions[name]["reason"]
    assert rep.conditions["rest_set"]["passed"] is False and "saddle" in rep.conditions["rest_set"]["reason"]
    ok = bv.check(bv.Vehicle(S, bv.wiring("3a", k=1.0, c=3.0)), basin_samples=40, basin="proof")
    assert ok.passed and ok.conditions["rest_set"]["passed"]
    assert ok.conditions["basin"]["decided_by"] == "proof" and ok.conditions["basin"]["reach"] >= 0.9
    json.dumps(ok.to_dict(), allow_nan=False)


def test_check_of_a_policy_proves_its_basin_and_samples_only_where_the_proof_cannot_apply():
    auto = bv.check(bv.Vehicle(S, bv.wiring("3a", k=1.0, c=3.0)), basin_samples=200)
    assert auto.passed and auto.conditions["basin"]["decided_by"] == "proof"
    assert "proved" in auto.reasons[0]
    ell = bv.Stimulus.from_expr("4/(1 + ((x/1.5)**2 + y**2)/4)")
    rep = bv.check(bv.Vehicle(ell, bv.ExprPolicy("3 - s_l + 0.01*s_r", "3 - s_r + 0.01*s_l")), basin_samples=200)
    assert rep.conditions["basin"]["decided_by"] == "sample"
    assert "radial" in rep.conditions["basin"]["reason"]


def test_non_radial_rest_poses_by_the_chord_method():
    S2 = bv.Stimulus.from_expr("4/(1 + 0.25*x**2 + 0.5*y**2)")
    att = bv.attractor(bv.Vehicle(S2, bv.wiring("3b", k=1.0, c=3.0)))
    ref = bv.attractor(bv.Vehicle(S2, bv.linear(s0=3.0)))
    assert att.kind == "curve" and att.s0 == pytest.approx(3.0)
    np.testing.assert_allclose(att.points, ref.points)


# ------------------------------------------------------------------------ the environment and the learner's return


def test_a_policy_acting_on_the_environment_is_the_simulated_vehicle():
    pytest.importorskip("gymnasium")
    from learn.gym_env import Vehicle3aEnv

    P = bv.wiring("3b", k=1.0, c=3.0)           # |v| <= 3 < the environment's max_speed 4: no clipping
    env = Vehicle3aEnv(stimulus="inverse-square", reward=1)
    obs, info = env.reset(options={"pose": (3.0, 0.5, 2.5)})
    poses = [info["pose"]]
    for _ in range(100):
        obs, _, _, _, info = env.step(P(obs))
        poses.append(info["pose"])
    tr = bv.simulate(bv.Vehicle(S, P), [3.0, 0.5, 2.5], t_final=5.0)
    np.testing.assert_allclose(np.array(poses), tr.poses, rtol=0, atol=1e-10)


def test_the_learners_return_takes_a_policy_with_parameters():
    from learn.returns import return_function

    F = bv.RBF(np.linspace(2.0, -1.0, 6), s_max=4.0)
    poses = np.random.default_rng(0).uniform(-3, 3, (5, 3)).T
    W = np.asarray(F.params)[:, None]
    R = {}
    for name, ctl in (("F", F), ("same", Wiring(F)), ("crossed", Wiring(F, crossed=True))):
        f = return_function(bv.Vehicle(S, ctl), 1, t_final=5.0, n_poses=5, n_weights=1)
        R[name] = float(np.asarray(f(W, poses, DELTA, D)).ravel()[0])
    assert R["same"] == pytest.approx(R["F"], rel=1e-12)
    assert abs(R["crossed"] - R["F"]) > 1e-3


def test_check_of_a_large_network_policy_samples_its_basin_in_auto_mode():
    from bvtheory.checks import AUTO_PROOF_MAX_WEIGHTS
    from bvtheory.network import NetworkPolicy

    rng = np.random.default_rng(0)
    P = NetworkPolicy.from_layers([
        {"weights": rng.normal(0, 0.5, (32, 2)), "bias": rng.normal(0, 0.5, 32), "activation": "tanh"},
        {"weights": rng.normal(0, 0.2, (32, 32)), "bias": rng.normal(0, 0.2, 32), "activation": "tanh"},
        {"weights": rng.normal(0, 0.2, (2, 32)), "bias": [0.5, 0.5], "activation": "identity"}])
    assert P.n_weights > AUTO_PROOF_MAX_WEIGHTS
    rep = bv.check(bv.Vehicle(S, P), basin_samples=20)
    assert rep.conditions["basin"]["decided_by"] == "sample"
    assert "basin='proof' proves it" in rep.conditions["basin"]["reason"]
