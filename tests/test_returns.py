"""learn.returns: the batched return against a plain computation, its exact gradient against
central differences, independence of batching/padding, compiled == uncompiled.

Known answer used: R(w) is the mean over the start poses of sum_{k<n} r(z_k) dt along the
Euler roll-out; the plain path computes each factor separately (the plain CasADi roll-out of
the model, the reward evaluated on its poses by learn.rewards) and must give the same number.
"""

import numpy as np
import pytest

import bvtheory as bv
from bvtheory import _cache, compiled, rollout, steps
from learn import returns as ret
from learn.rewards import REWARDS, get_reward

S = bv.inverse_square()
F = bv.RBF(np.array([2.2, 1.9, 1.6, 1.2, 0.9, 0.5, 0.2]), s_max=4.0)   # F > 0 on [0, 4]: no switch crossed
POSES = np.array([[3.0, 1.0, 2.5], [-2.0, 2.0, -0.3], [0.5, -3.0, 1.4], [4.0, -4.0, 2.3], [-1.0, -0.5, 0.2]])
T_FINAL = 3.0
#: Fast vs plain return: the roll-outs differ by rounding (~1e-16 per step).
RETURN_RTOL = 1e-12


def _plain_return(reward, weights, poses, t_final=T_FINAL, dt=0.05, connection=F):
    veh = bv.Vehicle(S, connection.with_params(weights), delta=0.2, d=0.2)   # the geometry the tests pass
    n = round(t_final / dt)
    roll = rollout.casadi_rollout(bv.model_of(veh), "euler", dt, n, len(poses))
    zs = np.asarray(roll(poses.T, veh.params)).T.reshape(len(poses), n, 3)
    traj = np.concatenate([poses[:, None, :], zs[:, :-1]], axis=1)        # z_0 .. z_{n-1}
    r = get_reward(reward).numpy(veh, traj.reshape(-1, 3)).reshape(len(poses), n)
    return float(np.mean(r.sum(axis=1) * dt))


@pytest.mark.parametrize("reward", sorted(REWARDS))
def test_return_equals_plain_computation(reward):
    f = ret.return_function(bv.Vehicle(S, F), reward, t_final=T_FINAL, n_poses=len(POSES), n_weights=2)
    W = np.column_stack([F.weights, F.weights[::-1] - 0.5])             # the second one has F < 0 too
    R = np.asarray(f(W, POSES.T, 0.2, 0.2)).ravel()
    for k in range(2):
        assert R[k] == pytest.approx(_plain_return(reward, W[:, k], POSES), rel=RETURN_RTOL)
    assert R[0] != pytest.approx(R[1], rel=1e-3)


def test_return_of_a_non_rbf_connection():
    """Any connection with parameters: here the monotone family (erf kernels), its own template."""
    from bvtheory.connection import Monotone

    L = Monotone([0.0, 1.0, -1.0, 0.5, 0.0], s_max=4.0)
    f = ret.return_function(bv.Vehicle(S, L), 3, t_final=T_FINAL, n_poses=len(POSES), n_weights=1)
    R = f(L.params[:, None], POSES.T, 0.2, 0.2).item()
    assert R == pytest.approx(_plain_return(3, L.params, POSES, connection=L), rel=RETURN_RTOL)
    g = ret.return_gradient_function(bv.Vehicle(S, L), 3, t_final=T_FINAL, n_poses=len(POSES))
    R2, dR = g(L.params, POSES.T, 0.2, 0.2)
    assert R2.item() == pytest.approx(R, rel=1e-12) and dR.shape == (5, 1)


def test_return_does_not_depend_on_batching_or_padding():
    """R of pose set P equals the mean of single-pose returns, for M not a multiple of the chunk,
    and R[k] does not depend on the number K of weight vectors."""
    f5 = ret.return_function(bv.Vehicle(S, F), 3, t_final=T_FINAL, n_poses=5, n_weights=3)
    f1 = ret.return_function(bv.Vehicle(S, F), 3, t_final=T_FINAL, n_poses=1, n_weights=1)
    W = np.column_stack([F.weights, F.weights * 0.8, F.weights + 0.1])
    R5 = np.asarray(f5(W, POSES.T, 0.2, 0.2)).ravel()
    singles = [f1(W[:, :1], p[:, None], 0.2, 0.2).item() for p in POSES]
    assert R5[0] == pytest.approx(np.mean(singles), rel=1e-14)
    fk1 = ret.return_function(bv.Vehicle(S, F), 3, t_final=T_FINAL, n_poses=5, n_weights=1)
    assert fk1(W[:, 2:], POSES.T, 0.2, 0.2).item() == R5[2]


def test_rollout_poses_are_simulate_bit_for_bit_on_the_same_path(monkeypatch):
    """The return's roll-outs are simulate's bit for bit on either backend (the default SIMD
    kernels and BVTHEORY_SIMD=0's CasADi chunks), and the two backends agree to rounding."""
    veh = bv.Vehicle(S, F)
    by_path = {}
    for switch in ("", "0"):
        monkeypatch.setenv(rollout.ENV_SIMD, switch)
        rp = ret.rollout_poses(veh, POSES, T_FINAL)
        np.testing.assert_array_equal(rp, bv.simulate(veh, POSES, T_FINAL).poses)
        by_path[switch] = rp
    np.testing.assert_allclose(by_path[""], by_path["0"], rtol=0, atol=1e-9)


@pytest.mark.parametrize("reward", sorted(REWARDS))
def test_exact_gradient_matches_central_differences(reward):
    """Central differences (R(w + h e_i) - R(w - h e_i)) / 2h on the same poses converge to the
    exact gradient as h^2 until round-off (~1e-16 R / h) takes over: at h = 1e-4 and 1e-5 they
    agree to ~1e-7 and ~1e-9 of max |dR/dw| (measured; the tolerances leave a factor 100). F > 0
    on the whole range, so the forward-motion switch is never crossed; reward 4's cap is, and a
    wide stencil (h = 2e-3) straddling it is off by 0.3% -- finite differences average over the
    kink that the exact gradient ignores (module docstring of learn.returns)."""
    g = ret.return_gradient_function(bv.Vehicle(S, F), reward, t_final=T_FINAL, n_poses=len(POSES))
    R, dR = g(F.weights, POSES.T, 0.2, 0.2)
    dR = np.asarray(dR).ravel()
    n = F.n_params
    e = np.eye(n)
    w = F.weights
    f = ret.return_function(bv.Vehicle(S, F), reward, t_final=T_FINAL, n_poses=len(POSES), n_weights=2 * n + 1)
    assert np.linalg.norm(dR) > 0
    for h, tol in ((1e-4, 1e-5), (1e-5, 1e-7)):
        Rs = np.asarray(f(np.column_stack([w, w[:, None] + h * e, w[:, None] - h * e]), POSES.T, 0.2, 0.2)).ravel()
        assert R.item() == pytest.approx(Rs[0], rel=1e-12)
        fd = (Rs[1:n + 1] - Rs[n + 1:]) / (2 * h)
        assert np.abs(fd - dR).max() <= tol * np.abs(dR).max(), (h, np.abs(fd - dR).max() / np.abs(dR).max())


@pytest.mark.parametrize("reward", [2, 4])
def test_adjoint_sweep_equals_casadi_gradient_of_the_roll_out(reward):
    """The backward mapaccum of vector-Jacobian products is casadi.gradient of the whole roll-out."""
    import casadi as ca

    veh = bv.Vehicle(S, F, delta=0.2, d=0.2)   # the geometry passed below
    n = 40
    chunk = ret._chunk_return(veh, reward, n, 0.05, 3.0, 0.2)
    Z = ca.MX.sym("Z", 3, rollout.CHUNK)
    p = ca.MX.sym("p", 2 + F.n_params)
    J = ca.sum2(chunk(Z, p))
    ref = ca.Function("ref", [Z, p], [J, ca.gradient(J, p)])
    P4 = POSES[:rollout.CHUNK]
    J_ref, g_ref = (np.asarray(x).ravel() for x in ref(P4.T, veh.params))
    g = ret.return_gradient_function(bv.Vehicle(S, F), reward, t_final=n * 0.05, n_poses=len(P4))
    R, dR = g(F.weights, P4.T, 0.2, 0.2)
    assert R.item() * len(P4) == pytest.approx(J_ref[0], rel=1e-13)
    np.testing.assert_allclose(dR.ravel() * len(P4), g_ref[2:], rtol=1e-11, atol=1e-12 * np.abs(g_ref).max())


def test_gradient_with_padding_and_switches_is_finite():
    """M = 6 (padded to 8) and weights with F < 0 near the source (the v > 0 switch is crossed):
    the padded poses do not count, and the gradient is finite."""
    g6 = ret.return_gradient_function(bv.Vehicle(S, F), 1, t_final=T_FINAL, n_poses=6)
    g1 = ret.return_gradient_function(bv.Vehicle(S, F), 1, t_final=T_FINAL, n_poses=1)
    w = np.linspace(2.0, -1.0, F.n_params)
    P = np.vstack([POSES, [[1.0, 1.0, -2.0]]])
    R6, d6 = (np.asarray(x).ravel() for x in g6(w, P.T, 0.2, 0.2))
    parts = [tuple(np.asarray(x).ravel() for x in g1(w, p[:, None], 0.2, 0.2)) for p in P]
    assert R6[0] == pytest.approx(np.mean([p[0][0] for p in parts]), rel=1e-13)
    np.testing.assert_allclose(d6, np.mean([p[1] for p in parts], axis=0), rtol=1e-12, atol=1e-14)
    assert np.all(np.isfinite(d6))


def test_compiled_equals_uncompiled(monkeypatch):
    """The CasADi backend (BVTHEORY_SIMD=0) compiled and in CasADi's virtual machine (BVTHEORY_JIT=0)."""
    monkeypatch.setenv(rollout.ENV_SIMD, "0")

    def build():
        monkeypatch.setattr(steps, "_STEPS", _cache.BoundedCache(steps.MAX_STEPS))
        monkeypatch.setattr(rollout, "_KERNELS", _cache.BoundedCache(rollout.MAX_KERNELS))
        f = ret.return_function(bv.Vehicle(S, F), 2, t_final=1.0, n_poses=5, n_weights=2)
        g = ret.return_gradient_function(bv.Vehicle(S, F), 2, t_final=1.0, n_poses=5)
        W = np.column_stack([F.weights, F.weights * 0.5])
        return (np.asarray(f(W, POSES.T, 0.2, 0.2)),
                *(np.asarray(x) for x in g(F.weights, POSES.T, 0.2, 0.2)))

    fast = build()
    monkeypatch.setenv(compiled.ENV_JIT, "0")
    slow = build()
    monkeypatch.delenv(compiled.ENV_JIT)
    for a, b in zip(fast, slow):
        np.testing.assert_allclose(a, b, rtol=1e-13, atol=1e-15)


@pytest.mark.parametrize("kwargs, arg", [({"n_poses": 0}, "n_poses"), ({"n_poses": 2.5}, "n_poses"),
                                         ({"t_final": 0.0}, "t_final"), ({"t_final": 1.01}, "t_final")])
def test_bad_arguments(kwargs, arg):
    args = {"t_final": 1.0, "n_poses": 2, **kwargs}
    with pytest.raises(ValueError, match=arg):
        ret.return_gradient_function(bv.Vehicle(S, F), 1, **args)
    with pytest.raises(ValueError, match=arg):
        ret.return_function(bv.Vehicle(S, F), 1, n_weights=1, **args)
    f = ret.return_function(bv.Vehicle(S, F), 1, t_final=1.0, n_poses=2, n_weights=1)
    with pytest.raises(ValueError, match="`W`"):
        f(np.ones(3), POSES[:2].T, 0.2, 0.2)
    with pytest.raises(ValueError, match="`poses0`"):
        f(F.weights, POSES[:3].T, 0.2, 0.2)
    with pytest.raises(TypeError, match="connection"):
        ret.return_gradient_function(bv.Vehicle(S, bv.Connection.from_expr("4 - s")), 1, t_final=1.0, n_poses=2)
    with pytest.raises(TypeError, match="`vehicle`"):
        ret.return_function(S, 1, t_final=1.0, n_poses=2, n_weights=1)
