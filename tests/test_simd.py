"""bvtheory.simd (opt-in, BVTHEORY_SIMD=1): the vectorised roll-out against the default path.

Known answer: the kernel is a line-by-line translation of the fast step's SX instructions, so
with the library's own (IEEE) flags it reproduces the default compiled path bit for bit; with the
SIMD flags only libmvec's exp/sin/cos (4 ulp) differ, so the poses agree to rounding grown over
the horizon (the issue's bound 1e-9; measured ~2e-12 after 400 steps).
"""

import numpy as np
import pytest

import bvtheory as bv
from bvtheory import compiled, integrate, simd

needs_cc = pytest.mark.skipif(compiled.find_compiler() is None, reason="no C compiler")
#: SIMD vs default poses after 400 steps (issue 6's bound for the fast path against a baseline).
SIMD_TOL = 1e-9

POSES = bv.sample_start_poses(np.random.default_rng(3), 37)      # not a multiple of LANES


@pytest.fixture()
def simd_on(monkeypatch):
    monkeypatch.setenv(simd.ENV_SIMD, "1")
    monkeypatch.setattr(integrate, "_FAST", {})
    yield
    integrate._FAST.clear()


def _vehicle():
    """The benchmark's connection (RBF fit of F = 4 - s): the vehicles converge to the source, so
    the trajectories are well conditioned (a connection that lets them overshoot the source
    amplifies rounding differences of 1e-16 to 1e-9 within a hundred steps)."""
    from benchmarks.run import linear_fit_weights

    return bv.Vehicle(bv.inverse_square(), bv.RBF(linear_fit_weights(10), s_max=4.0))


def test_switch():
    assert not simd.simd_enabled() or compiled.jit_enabled()


@needs_cc
@pytest.mark.parametrize("method", ["euler", "rk4"])
def test_simd_equals_default_path(method, simd_on, monkeypatch):
    veh = _vehicle()
    fast = bv.simulate(veh, POSES, 20.0, method=method)
    assert integrate._simd_rollout(veh, method, 0.05) is not None
    monkeypatch.delenv(simd.ENV_SIMD)
    plain = bv.simulate(veh, POSES, 20.0, method=method)
    assert np.ptp(plain.poses[:, :, :2]) > 1.0
    np.testing.assert_allclose(fast.poses, plain.poses, rtol=0, atol=SIMD_TOL)
    np.testing.assert_array_equal(fast.poses[:, 0], POSES)


@needs_cc
def test_simd_batch_equals_single_poses_bit_for_bit(simd_on):
    veh = _vehicle()
    batch = bv.simulate(veh, POSES, 5.0)
    for j in (0, 17, 36):
        np.testing.assert_array_equal(bv.simulate(veh, POSES[j], 5.0).poses, batch.poses[j])


@needs_cc
def test_kernel_with_library_flags_is_the_default_path_bit_for_bit(tmp_path, monkeypatch):
    """The translation itself is exact: compiled with the library's IEEE flags it is bit-identical."""
    import ctypes

    veh = _vehicle()
    step = integrate.fast_step_function(veh, "euler", 0.05, 1)
    monkeypatch.setenv(compiled.ENV_CACHE, str(tmp_path))
    path = compiled.shared_object_of_source("bv_soa_ieee", simd.kernel_source(step, "bv_soa_ieee"))
    assert path is not None
    roll = simd.SimdRollout.__new__(simd.SimdRollout)
    roll._lib = ctypes.CDLL(str(path))
    roll._fn = roll._lib.bv_soa_ieee
    roll._fn.restype = None
    roll.n_state, roll.final_only = 3, False
    np.testing.assert_array_equal(roll(POSES, veh.params, 100), integrate.fast_rollout(veh, POSES, 100))


def test_unknown_instruction_falls_back():
    import casadi as ca

    x = ca.SX.sym("x", 3)
    p = ca.SX.sym("p", 1)
    f = ca.Function("odd", [x, p], [ca.vertcat(ca.floor(x[0]), x[1], x[2])])
    with pytest.raises(ValueError, match="no SIMD translation"):
        simd.kernel_source(f, "odd")
    assert simd.simd_rollout(f) is None


@needs_cc
@pytest.mark.parametrize("reward", [1, 3, 4])
def test_simd_return_equals_default_return(reward, simd_on, monkeypatch):
    from learn import returns as ret

    veh = _vehicle()
    F = veh.connection
    W = np.column_stack([F.weights, F.weights * 0.9, F.weights + 0.05])
    f = ret.return_function(veh.stimulus, F, reward, t_final=20.0, n_poses=len(POSES), n_weights=3)
    assert ret._simd_return_kernel(veh.stimulus, F.structure_key, reward, 0.05, 3.0, 0.2) is not None
    fast = f(W, POSES.T, veh.delta, veh.d)
    monkeypatch.delenv(simd.ENV_SIMD)
    plain = f(W, POSES.T, veh.delta, veh.d)
    assert fast.shape == plain.shape == (1, 3)
    np.testing.assert_allclose(fast, plain, rtol=1e-9)
