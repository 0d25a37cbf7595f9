"""Other learners (exact, CMA-ES, random search), the monotone family in trials, noisy training."""

import numpy as np
import pytest

import bvtheory as bv
from learn.compare import ENTRIES, best_entry, entry_config, table
from learn.config import LearnConfig
from learn.learners import LEARNERS, get_learner, initial_connection
from learn.noisy import NoisyLearnProblem, noisy_return_function
from learn.problem import LearnProblem, rollout_budget
from learn.returns import return_function
from learn.search import learn_cma, learn_random

CFG = LearnConfig(t_final=2.0, n_rollouts=3, iterations=3, basin_samples=0)


def _problem(n=4, reward=3, family="rbf"):
    S = bv.inverse_square()
    F = initial_connection(CFG.replace(family=family, n_kernels=n), S, np.random.default_rng(5))
    return LearnProblem(bv.Vehicle(S, F), reward)


def test_registry_holds_every_learner():
    get_learner("fd")
    assert {"fd", "exact", "cma", "random"} <= set(LEARNERS)
    for name, (learner, family, _) in ENTRIES.items():
        c = entry_config(CFG, name)
        assert (c.learner, c.family) == (learner, family) and learner in LEARNERS
    with pytest.raises(ValueError, match="`entry`"):
        entry_config(CFG, "nope")


@pytest.mark.parametrize("learner", [learn_random, learn_cma])
def test_budget_seed_and_no_global_state(learner):
    prob = _problem()
    budget = rollout_budget(prob, CFG)
    assert budget == CFG.iterations * CFG.n_rollouts * (2 * 4 + 1)
    np.random.seed(1)  # noqa: NPY002 - disturbing the global state on purpose
    a = learner(prob, CFG, np.random.default_rng(3))
    np.random.seed(999)  # noqa: NPY002 - the global state must not matter
    b = learner(prob, CFG, np.random.default_rng(3))
    c = learner(prob, CFG, np.random.default_rng(4))
    assert 0 < a.n_rollouts <= budget
    np.testing.assert_array_equal(a.weights, b.weights)
    np.testing.assert_array_equal(a.returns, b.returns)
    assert not np.array_equal(a.weights, c.weights)
    assert np.all(np.isfinite(a.history))


def test_random_search_moves_only_uphill_on_its_poses():
    """Replays the search: every accepted move has a higher return than the point it left, on
    the poses of its iteration (the same stream of draws as the learner)."""
    prob = _problem()
    res = learn_random(prob, CFG, np.random.default_rng(8))
    rng = np.random.default_rng(8)
    f = prob.returns(CFG, 2)
    for k in range(CFG.iterations):
        poses = prob.sample_poses(CFG, rng)
        rng.standard_normal((4, 8))
        before, after = res.history[k], res.history[k + 1]
        if not np.array_equal(before, after):
            R = np.asarray(f(np.column_stack([before, after]), poses.T, CFG.delta, CFG.d)).ravel()
            assert R[1] > R[0]


def test_monotone_initial_network_matches_the_paper_one_and_is_valid():
    S = bv.inverse_square()
    rbf = initial_connection(CFG, S, np.random.default_rng(0))
    mono = initial_connection(CFG.replace(family="monotone"), S, np.random.default_rng(0))
    assert isinstance(rbf, bv.RBF) and isinstance(mono, bv.Monotone)
    assert float(mono(0.0)) == pytest.approx(float(rbf(0.0)), rel=1e-12)   # same top speed
    assert mono.n_params == CFG.n_kernels + 1 and mono.s_star_range[1] < S.peak
    with pytest.raises(ValueError, match="`family`"):
        LearnConfig(family="mlp")


def test_noisy_return_at_zero_noise_is_the_return_and_gradient_matches_fd():
    S, F = bv.inverse_square(), bv.RBF(np.linspace(1.0, 0.0, 5))
    M, K, n = 3, 2, 40
    W = np.column_stack([np.linspace(1, 0, 5), np.full(5, 0.4)])
    P = bv.sample_start_poses(0, M, half_width=5.0).T
    f = noisy_return_function(bv.Vehicle(S, F), 3, t_final=2.0, n_poses=M, n_weights=K)
    g = return_function(bv.Vehicle(S, F), 3, t_final=2.0, n_poses=M, n_weights=K)
    a = np.asarray(f(W, P, 0.2, 0.2, [0.0, 0.0], np.ones((2, n * M))))
    np.testing.assert_allclose(a, np.asarray(g(W, P, 0.2, 0.2)), rtol=1e-13)
    xi = np.random.default_rng(1).standard_normal((2, n * M))
    noisy = np.asarray(f(W, P, 0.2, 0.2, [0.1, 0.0], xi)).ravel()
    assert not np.allclose(noisy, a.ravel())
    fg = noisy_return_function(bv.Vehicle(S, F), 3, t_final=2.0, n_poses=M, n_weights=1, gradient=True)
    R, G = fg(W[:, 0], P, 0.2, 0.2, [0.1, 0.0], xi)
    h = 1e-6
    for i in range(5):
        e = np.zeros(5)
        e[i] = h
        fd = (np.asarray(fg(W[:, 0] + e, P, 0.2, 0.2, [0.1, 0.0], xi)[0]).item()
              - np.asarray(fg(W[:, 0] - e, P, 0.2, 0.2, [0.1, 0.0], xi)[0]).item()) / (2 * h)
        assert float(np.asarray(G).ravel()[i]) == pytest.approx(fd, rel=1e-5, abs=1e-7)


@pytest.mark.slow
def test_training_under_noise_same_seed_same_result():
    from learn.trial import run_trial

    cfg = CFG.replace(noise=0.1, n_kernels=4)
    a = run_trial("inverse-square", 3, 0, cfg)
    b = run_trial("inverse-square", 3, 0, cfg)
    c = run_trial("inverse-square", 3, 0, cfg.replace(noise=0.0))
    np.testing.assert_array_equal(a.result.weights, b.result.weights)
    assert not np.array_equal(a.result.weights, c.result.weights)
    np.testing.assert_array_equal(a.initial.params, c.initial.params)   # same trial, same start
    prob = NoisyLearnProblem(bv.Vehicle(bv.inverse_square(), a.initial), 3, noise=bv.SensorNoise(0.1),
                             noise_rng=np.random.default_rng(0))
    assert prob.noise.sigma == 0.1


def test_monotone_trial_passes_conditions_i_to_iii():
    from learn.trial import run_trial

    res = run_trial("inverse-distance", 4, 1, CFG.replace(family="monotone", n_kernels=5))
    assert isinstance(res.learned, bv.Monotone)
    for cond in ("positivity", "zero_crossing", "monotonicity"):
        assert res.check["conditions"][cond]["passed"], res.check["reasons"]
    assert res.to_dict()["connection"]["type"] == "monotone"


@pytest.mark.parametrize("family", ["rbf", "monotone"])
def test_exact_learner_uses_the_budget_on_more_poses_and_is_reproducible(family):
    from learn.hill_climb import exact_gradient, learn_exact

    prob = _problem(family=family)
    a = learn_exact(prob, CFG, np.random.default_rng(2))
    b = learn_exact(prob, CFG, np.random.default_rng(2))
    np.testing.assert_array_equal(a.weights, b.weights)
    assert a.n_rollouts == rollout_budget(prob, CFG)
    assert a.extra["poses_per_gradient"] == CFG.n_rollouts * (2 * prob.n_weights + 1)
    # the exact gradient agrees with central differences of the same sampled return
    w = np.array(prob.connection.params)
    poses = prob.sample_poses(CFG, np.random.default_rng(0))
    R, g = exact_gradient(prob, CFG, w, poses)
    h = 1e-6
    f = prob.returns(CFG, 2)
    for i in range(w.size):
        e = np.zeros(w.size)
        e[i] = h
        Rp, Rm = np.asarray(f(np.column_stack([w + e, w - e]), poses.T, CFG.delta, CFG.d)).ravel()
        assert g[i] == pytest.approx((Rp - Rm) / (2 * h), rel=1e-4, abs=1e-6)


def test_compare_table_and_best_entry():
    cells = [{"stimulus": "inverse-square", "reward": 1, "trials": 10, "successes": s, "median_gap": g,
              "rollouts_per_trial": 100, "wall_seconds": 5.0} for s, g in ((9, 0.5),)]
    rows = [{"name": "a", "cells": cells, "successes": 9, "trials": 10, "median_gap": 0.5,
             "rollouts_per_trial": 100, "wall_seconds": 5.0},
            {"name": "b", "cells": cells, "successes": 9, "trials": 10, "median_gap": 0.2,
             "rollouts_per_trial": 100, "wall_seconds": 50.0}]
    md = table(rows)
    assert "| a | 9/10 (0.50) | 9/10 | 100 | 5 |" in md
    assert best_entry({"rows": rows}) == "b"
