"""learn.noisy: the learner's return under sensor noise.

Known answers: (1) with a constant stimulus S = c and F(c) > 0 the vehicle always moves forward
(the TRUE readings are c whatever the noise does to the pose), so reward 1 pays S_L + S_R = 2c
at every step: R = 2 c t_final for any increments, and dR/dW = 0 (the reward does not depend on
the weights); (2) at zero noise the noisy return is the deterministic one, bit for bit on the
same backend; (3) the K weight vectors of one call see the same increments (common random
numbers): column k does not depend on the other columns.
"""

import numpy as np
import pytest

import bvtheory as bv
from learn.config import LearnConfig
from learn.noisy import NoisyLearnProblem, noisy_return_function
from learn.returns import return_function

C = 2.0
CONST = bv.Stimulus.from_expr(f"{C} + 0*x")
F = bv.RBF(np.linspace(1.0, 0.2, 5), s_max=4.0)                  # F > 0 on [0, 4]
P = bv.sample_start_poses(0, 6, half_width=3.0).T                # (3, M)
M, T, N_STEPS = 6, 2.0, 40


def _xi(seed, m=M):
    return np.random.default_rng(seed).standard_normal((2, N_STEPS * m))


@pytest.mark.parametrize("multiplicative", [False, True])
def test_constant_stimulus_return_is_2c_t_for_any_noise(multiplicative):
    f = noisy_return_function(bv.Vehicle(CONST, F), 1, t_final=T, n_poses=M, n_weights=2)
    W = np.column_stack([F.weights, F.weights + 0.3])
    sigma = [0.0, 0.5] if multiplicative else [0.5, 0.0]
    R = np.asarray(f(W, P, 0.2, 0.2, sigma, _xi(1))).ravel()
    np.testing.assert_allclose(R, 2 * C * T, rtol=1e-12)
    g = noisy_return_function(bv.Vehicle(CONST, F), 1, t_final=T, n_poses=M, n_weights=1, gradient=True)
    R1, dR = g(F.weights, P, 0.2, 0.2, sigma, _xi(1))
    assert R1.item() == pytest.approx(2 * C * T, rel=1e-12)
    np.testing.assert_array_equal(np.asarray(dR), np.zeros((5, 1)))


def test_the_noise_moves_the_poses():
    """Not trivially constant: on the inverse-square stimulus the noisy return differs from the
    noise-free one and depends on the increments."""
    S = bv.inverse_square()
    f = noisy_return_function(bv.Vehicle(S, F), 3, t_final=T, n_poses=M, n_weights=1)
    a, b, zero = (f(F.weights, P, 0.2, 0.2, s, x).item() for s, x in
                  (([0.3, 0], _xi(1)), ([0.3, 0], _xi(2)), ([0, 0], _xi(1))))
    assert a != b and a != zero


def test_zero_noise_is_the_deterministic_return_bit_for_bit():
    S = bv.inverse_square()
    W = np.column_stack([F.weights, F.weights[::-1]])
    f = noisy_return_function(bv.Vehicle(S, F), 2, t_final=T, n_poses=M, n_weights=2)
    g = return_function(bv.Vehicle(S, F), 2, t_final=T, n_poses=M, n_weights=2)
    np.testing.assert_array_equal(f(W, P, 0.2, 0.2, [0.0, 0.0], _xi(3)), g(W, P, 0.2, 0.2))


def test_columns_share_the_increments_and_do_not_depend_on_each_other():
    S = bv.inverse_square()
    W = np.column_stack([F.weights, F.weights * 0.5, F.weights + 0.2])
    f3 = noisy_return_function(bv.Vehicle(S, F), 3, t_final=T, n_poses=M, n_weights=3)
    f1 = noisy_return_function(bv.Vehicle(S, F), 3, t_final=T, n_poses=M, n_weights=1)
    xi = _xi(4)
    R3 = np.asarray(f3(W, P, 0.2, 0.2, [0.2, 0.0], xi)).ravel()
    for k in range(3):
        assert f1(W[:, k], P, 0.2, 0.2, [0.2, 0.0], xi).item() == R3[k]


def test_problem_draws_increments_from_its_generator():
    cfg = LearnConfig(t_final=T, n_rollouts=M, iterations=1)
    veh = bv.Vehicle(bv.inverse_square(), F)
    prob = NoisyLearnProblem(veh, 3, noise=bv.SensorNoise(0.3), noise_rng=np.random.default_rng(5))
    again = NoisyLearnProblem(veh, 3, noise=bv.SensorNoise(0.3), noise_rng=np.random.default_rng(5))
    W = F.weights[:, None]
    a = prob.returns(cfg, 1)(W, P, cfg.delta, cfg.d).item()
    b = prob.returns(cfg, 1)(W, P, cfg.delta, cfg.d).item()          # the next draw of the same stream
    assert a == again.returns(cfg, 1)(W, P, cfg.delta, cfg.d).item()
    assert a != b


@pytest.mark.parametrize("call, match", [
    (lambda f: f(F.weights, P, 0.2, 0.2, [0.1, 0.0], np.zeros((2, 5))), "`XI`"),
    (lambda f: f(F.weights, P, 0.2, 0.2, [-0.1, 0.0], _xi(0)), "`sigma`"),
    (lambda f: f(F.weights, P[:, :2], 0.2, 0.2, [0.1, 0.0], _xi(0)), "`poses0`"),
    (lambda f: f(np.ones(3), P, 0.2, 0.2, [0.1, 0.0], _xi(0)), "`W`"),
])
def test_bad_calls(call, match):
    f = noisy_return_function(bv.Vehicle(bv.inverse_square(), F), 1, t_final=T, n_poses=M, n_weights=1)
    with pytest.raises(ValueError, match=match):
        call(f)


def test_bad_arguments():
    with pytest.raises(ValueError, match="`gradient=True` needs `n_weights=1`"):
        noisy_return_function(bv.Vehicle(bv.inverse_square(), F), 1, t_final=T, n_poses=M, n_weights=2, gradient=True)
    with pytest.raises(ValueError, match="`n_poses`"):
        noisy_return_function(bv.Vehicle(bv.inverse_square(), F), 1, t_final=T, n_poses=0, n_weights=1)
    with pytest.raises(TypeError, match="`noise`"):
        NoisyLearnProblem(bv.Vehicle(bv.inverse_square(), F), 1, noise=0.1)
    with pytest.raises(TypeError, match="`noise_rng`"):
        NoisyLearnProblem(bv.Vehicle(bv.inverse_square(), F), 1, noise_rng=0)
