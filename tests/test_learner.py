"""The hill climber of eq. 6: its finite-difference gradient, step rule, randomness and failures."""

import numpy as np
import pytest

import bvtheory as bv
from learn import hill_climb as hill_climb_mod
from learn.config import REASONS, LearnConfig
from learn.hill_climb import fd_gradient
from learn.learners import LEARNERS, get_learner
from learn.paper_criterion import sensor_readings
from learn.problem import LearningError, LearnProblem
from learn.returns import return_function

S = bv.inverse_square()
#: Short roll-outs keep these tests fast; the algebra does not depend on the horizon.
CFG = LearnConfig(t_final=4.0, n_rollouts=6, iterations=8)


def problem(reward=1, w=None):
    w = np.linspace(1.5, 0.5, 7) if w is None else w
    return LearnProblem(bv.Vehicle(S, bv.RBF(w, s_max=4.0)), reward)


def test_config_documents_every_field():
    import dataclasses

    assert {f.name for f in dataclasses.fields(LearnConfig)} == set(REASONS)
    assert all(len(v) > 10 for v in REASONS.values())


def test_config_rejects_nonsense():
    with pytest.raises(ValueError, match="`perturbation`"):
        LearnConfig(perturbation=0.0)
    with pytest.raises(ValueError, match="`t_final`"):
        LearnConfig(t_final=1.01)
    assert LearnConfig().digest != LearnConfig(iterations=7).digest


def test_fd_gradient_is_one_call_with_2n_plus_1_vectors(monkeypatch):
    prob = problem()
    calls = []
    real = LearnProblem.returns

    def spy(self, cfg, k):
        calls.append(k)
        return real(self, cfg, k)

    monkeypatch.setattr(LearnProblem, "returns", spy)
    poses = prob.sample_poses(CFG, np.random.default_rng(0))
    fd_gradient(prob, CFG, prob.connection.weights, poses)
    assert calls == [2 * 7 + 1]


@pytest.mark.parametrize("reward", [1, 2])
def test_fd_gradient_against_a_higher_order_stencil(reward):
    """Central differences (error O(h^2)) with the default h = 0.02 against the five-point
    stencil (error O(h^4)) with h = 1e-3, on the SAME start poses: they agree to the accuracy
    the O(h^2) term allows. Weights where F > 0 on the whole range keep the return smooth (no
    reward switch is crossed). (Reward 4's 1/|x|^2 is so steep near the source that its
    O(h^2) term is a few per cent at h = 0.02: a property of the reward, not of the code.)"""
    prob = problem(reward)
    w = prob.connection.weights
    poses = prob.sample_poses(CFG, np.random.default_rng(1))
    r0, g = fd_gradient(prob, CFG, w, poses)
    h = 1e-3
    n = w.size
    f = return_function(prob.vehicle, reward, t_final=CFG.t_final, n_poses=CFG.n_rollouts,
                        n_weights=4 * n + 1)
    e = np.eye(n)
    W = np.column_stack([w, w[:, None] + 2 * h * e, w[:, None] + h * e, w[:, None] - h * e,
                         w[:, None] - 2 * h * e])
    R = np.asarray(f(W, poses.T, CFG.delta, CFG.d)).ravel()
    p2, p1, m1, m2 = (R[1 + i * n:1 + (i + 1) * n] for i in range(4))
    g5 = (-p2 + 8 * p1 - 8 * m1 + m2) / (12 * h)
    assert R[0] == pytest.approx(r0, rel=1e-14)
    assert np.all(np.isfinite(g)) and np.linalg.norm(g5) > 0
    assert np.allclose(g, g5, rtol=2e-3, atol=2e-3 * np.abs(g5).max())


def test_the_problem_rolls_out_its_vehicle_whole():
    """The geometry of every roll-out is the problem's vehicle's, not the config's: the returns of
    a vehicle with delta = 0.3, d = 0.1 equal those of plain Euler roll-outs of that vehicle
    (bv.simulate: reward 1 pays (S_L + S_R) dt, the readings at the sensors delta apart, while
    moving forward, and this F is positive, so the vehicle always moves forward) and differ from
    the default geometry's; the learned vehicle
    keeps the geometry and the stimulus and changes only F's parameters."""
    w = np.linspace(1.5, 0.5, 7)
    veh = bv.Vehicle(S, bv.RBF(w, s_max=4.0), delta=0.3, d=0.1)
    prob = LearnProblem(veh, 1)
    poses = prob.sample_poses(CFG, np.random.default_rng(2))
    R = prob.returns_at(CFG, np.column_stack([w, 0.9 * w]), poses)
    for k, wk in enumerate([w, 0.9 * w]):
        traj = bv.simulate(veh.with_connection(veh.connection.with_params(wk)), poses, CFG.t_final)
        readings = sensor_readings(veh, traj.poses[:, :-1])   # left Riemann sum: z_0 .. z_{n-1}
        want = np.mean(np.sum(readings.sum(axis=-1), axis=1) * CFG.dt)
        assert R[k] == pytest.approx(want, rel=1e-12)
    default = LearnProblem(bv.Vehicle(S, bv.RBF(w, s_max=4.0)), 1).returns_at(CFG, w[:, None], poses)
    assert abs(default[0] - R[0]) > 1e-6
    learned = prob.vehicle_with(0.9 * w)
    assert (learned.delta, learned.d, learned.stimulus) == (0.3, 0.1, S)
    np.testing.assert_array_equal(learned.connection.params, 0.9 * w)


def test_a_short_training_run_raises_the_return():
    """Judged on 32 fixed start poses that the learner never saw."""
    cfg = LearnConfig(t_final=10.0, n_rollouts=8, iterations=15)
    w0 = np.random.default_rng(5).uniform(0, 1, 7)
    prob = problem(1, w0)
    res = LEARNERS["fd"](prob, cfg, np.random.default_rng(6))
    judge = cfg.replace(n_rollouts=32)
    poses = prob.sample_poses(judge, np.random.default_rng(99))
    f = prob.returns(judge, 2)
    before, after = np.asarray(f(np.column_stack([w0, res.weights]), poses.T, cfg.delta, cfg.d)).ravel()
    assert after > 1.2 * before
    assert res.returns.shape == (15,) and res.history.shape == (16, 7)
    assert res.n_rollouts == 15 * 8 * 15


def test_step_rule_is_a0_over_k_with_common_poses():
    """Replays the learner: the same generator gives the same poses per iteration; each step is
    (a0/k) grad R (capped at first_step), and the first step is exactly first_step long."""
    cfg = CFG.replace(iterations=5)
    prob = problem(3)
    res = LEARNERS["fd"](prob, cfg, np.random.default_rng(11))
    rng = np.random.default_rng(11)
    steps = np.diff(res.history, axis=0)
    assert np.linalg.norm(steps[0]) == pytest.approx(cfg.first_step, rel=1e-12)
    for k in range(1, cfg.iterations + 1):
        poses = prob.sample_poses(cfg, rng)
        r, g = fd_gradient(prob, cfg, res.history[k - 1], poses)
        assert r == res.returns[k - 1]
        want = res.a0 / k * g
        if np.linalg.norm(want) > cfg.step_cap:
            want *= cfg.step_cap / np.linalg.norm(want)
        assert np.allclose(steps[k - 1], want, rtol=1e-12, atol=1e-15)
    assert res.a0 == pytest.approx(cfg.first_step / np.linalg.norm(
        fd_gradient(prob, cfg, res.history[0], prob.sample_poses(cfg, np.random.default_rng(11)))[1]))


def test_same_seed_same_weights_bit_for_bit():
    a = LEARNERS["fd"](problem(2), CFG, np.random.default_rng(4))
    b = LEARNERS["fd"](problem(2), CFG, np.random.default_rng(4))
    c = LEARNERS["fd"](problem(2), CFG, np.random.default_rng(5))
    assert np.array_equal(a.history, b.history) and np.array_equal(a.returns, b.returns)
    assert not np.array_equal(a.weights, c.weights)


def test_non_finite_return_raises_with_iteration_and_weights(monkeypatch):
    real = hill_climb_mod.fd_gradient
    count = {"k": 0}

    def broken(*args, **kw):
        count["k"] += 1
        r, g = real(*args, **kw)
        return (float("nan"), g) if count["k"] == 3 else (r, g)

    monkeypatch.setattr(hill_climb_mod, "fd_gradient", broken)
    with pytest.raises(LearningError, match=r"non-finite return at iteration 3 .*weights \[") as info:
        LEARNERS["fd"](problem(), CFG, np.random.default_rng(0))
    part = info.value.partial
    assert part.returns.shape == (2,) and np.all(np.isfinite(part.returns))
    assert np.array_equal(part.weights, part.history[-1]) and part.history.shape == (3, 7)
    assert part.extra["failed_iteration"] == 3 and "iteration 3" in part.extra["error"]


def test_a_trial_whose_learning_fails_is_recorded_as_failed(monkeypatch):
    """The grid keeps going: the trial is checked at its last finite weights and counts as a
    failure, with the learning error first among its reasons (no NaN anywhere in its JSON)."""
    import json

    from learn.trial import run_trial

    real = hill_climb_mod.fd_gradient
    count = {"k": 0}

    def broken(*args, **kw):
        count["k"] += 1
        r, g = real(*args, **kw)
        return (r, g * np.inf) if count["k"] == 2 else (r, g)

    monkeypatch.setattr(hill_climb_mod, "fd_gradient", broken)
    res = run_trial("inverse-square", 1, 0, CFG.replace(basin_samples=0))
    d = res.to_dict()
    assert not d["passed"] and d["learning_error"].startswith("non-finite gradient at iteration 2")
    assert d["reasons"][0].startswith("learning stopped early: non-finite gradient at iteration 2")
    assert len(d["returns"]) == 1
    json.dumps(d, allow_nan=False)


def test_zero_first_gradient_is_an_error():
    # F = -1 everywhere (and -1 +- h): the vehicle always reverses, no reward depends on the weights
    with pytest.raises(LearningError, match="first gradient is zero"):
        LEARNERS["fd"](problem(1, np.full(7, -1.0)), CFG, np.random.default_rng(0))


def test_registry_and_validation():
    assert get_learner("fd") is LEARNERS["fd"]
    with pytest.raises(ValueError, match="`learner`"):
        get_learner("nope")
    with pytest.raises(TypeError, match="`rng`"):
        LEARNERS["fd"](problem(), CFG, 0)
    with pytest.raises(TypeError, match="`vehicle.connection`"):
        LearnProblem(bv.Vehicle(S, bv.linear(3.0)), 1)
    with pytest.raises(TypeError, match="`vehicle`"):
        LearnProblem(S, 1)
    with pytest.raises(ValueError, match="`poses`"):
        fd_gradient(problem(), CFG, np.ones(7), np.zeros((2, 3)))
