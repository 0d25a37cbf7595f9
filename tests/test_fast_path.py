"""The fast path (bvtheory.fast + the fast step of bvtheory.steps, rolled out by bvtheory.rollout)
against the plain path: the same model, the same numbers.

Known answers: a Gaussian sum with a single non-zero weight is one kernel exp(-(s - c)^2/2w^2);
the two-exponential form is an identity (module docstring of bvtheory.fast), so it must equal
the direct sum to rounding relative to sum |w_i| phi_i(s) for every reading, and be ~0 (not
NaN, not inf) far from every centre.
"""

import casadi as ca
import numpy as np
import pytest
import sympy as sp

import bvtheory as bv
from bvtheory import _cache, compiled, rollout
from bvtheory.connection import S_SYM
from bvtheory.fast import BLOCK_SPAN, U_CLAMP, fast_model, gaussian_sum
from bvtheory.integrate import fast_rollout
from bvtheory.model import F_FUN
from bvtheory.rollout import CHUNK, casadi_rollout
from bvtheory.steps import casadi_rhs, fast_rhs, fast_step

#: The two-exponential form against the direct sum, relative to sum |w_i| phi_i(s): the
#: identity is exact, rounding is ~1e-14 (see BLOCK_SPAN).
GAUSS_RTOL = 1e-12
#: Fast vs plain roll-outs, absolute on poses of size O(1): rounding differences of ~1e-16 per
#: step, grown by the dynamics over the horizon.
POSE_TOL = 1e-12
#: Largest kernel value a clamped block can hold (bvtheory.fast.U_CLAMP): exp(-312.5) = 2.4e-136.
FAR_KERNEL = float(np.exp(-((U_CLAMP - BLOCK_SPAN / 2) ** 2) / 2))

POSES = np.array([[3.0, 1.0, 2.5], [-2.0, 2.0, -0.3], [0.5, -3.0, 1.4], [4.0, -4.0, 2.3], [-1.0, -0.5, 0.2]])


def _direct(s, w, c, width):
    return (np.exp(-((s[:, None] - c) ** 2) / (2 * width**2)) * w).sum(axis=1)


def _scale(s, w, c, width):
    return (np.exp(-((s[:, None] - c) ** 2) / (2 * width**2)) * np.abs(w)).sum(axis=1)


@pytest.mark.parametrize("n, beta", [(1, 1.0), (2, 1.0), (3, 0.5), (7, 1.0), (10, 1.0), (10, 0.3), (10, 3.0),
                                     (25, 1.0), (60, 1.0), (40, 0.25), (8, 20.0)])
def test_gaussian_sum_equals_direct_form(n, beta):
    rng = np.random.default_rng(n)
    c = np.linspace(0.0, 4.0, n)
    h = c[1] - c[0] if n > 1 else 1.0
    width = h / beta
    s_sym, w_sym = ca.SX.sym("s"), ca.SX.sym("w", n)
    f = ca.Function("g", [s_sym, w_sym], [gaussian_sum(s_sym, w_sym, c, width)]).map(1000)
    s = np.linspace(c[0] - 10 * width, c[-1] + 10 * width, 1000)
    for _ in range(3):
        w = rng.normal(size=n)
        fast = np.asarray(f(s[None, :], w)).ravel()
        err = np.abs(fast - _direct(s, w, c, width))
        assert np.all(err <= GAUSS_RTOL * _scale(s, w, c, width) + FAR_KERNEL * np.abs(w).sum()), err.max()


def test_gaussian_sum_single_kernel_and_far_readings():
    c = np.linspace(0.0, 4.0, 30)
    width = (c[1] - c[0]) * 0.8
    s_sym, w_sym = ca.SX.sym("s"), ca.SX.sym("w", 30)
    f = ca.Function("g", [s_sym, w_sym], [gaussian_sum(s_sym, w_sym, c, width)])
    for i in (0, 7, 29):
        w = np.zeros(30)
        w[i] = 1.0
        for s in (-0.3, 1.1, 2.9, 4.4):
            want = np.exp(-((s - c[i]) ** 2) / (2 * width**2))
            assert float(f(s, w)) == pytest.approx(want, rel=1e-13, abs=FAR_KERNEL)
    w = np.ones(30)
    for s in (-1e6, -1e3, 1e3, 1e6, np.inf):
        v = float(f(s, w))
        assert np.isfinite(v) and 0.0 <= v < FAR_KERNEL * 30
    assert np.isnan(float(f(np.nan, w)))


def test_gaussian_sum_keeps_intermediates_normal():
    """No subnormal number and no exp() argument beyond +-512 anywhere in the evaluation, for
    readings far outside the kernels (the clamp's purpose: subnormals cost 100+ cycles each)."""
    c = np.linspace(0.0, 4.0, 160)
    width = c[1] - c[0]
    s_sym, w_sym = ca.SX.sym("s"), ca.SX.sym("w", 160)
    g = ca.Function("g", [s_sym, w_sym], [gaussian_sum(s_sym, w_sym, c, width)])
    # replay the algorithm in NumPy, instruction by instruction, and look at every value
    for s in (-50.0, -1.0, 0.3, 2.0, 4.0, 16.0, 1e3):
        work: dict[int, float] = {}
        w = np.ones(160)
        for k in range(g.n_instructions()):
            op, out, ins = g.instruction_id(k), g.instruction_output(k), g.instruction_input(k)
            if op == ca.OP_INPUT:
                v = s if ins[0] == 0 else w[ins[1]]
            elif op == ca.OP_OUTPUT:
                continue
            elif op == ca.OP_CONST:
                v = g.instruction_constant(k)
            else:
                args = [work[i] for i in ins if i >= 0][: 2 if op not in (ca.OP_EXP, ca.OP_NEG, ca.OP_SQ) else 1]
                v = float(ca.Function("op", [], [ca.SX.binary(op, *args) if len(args) == 2
                                                  else ca.SX.unary(op, args[0])])()["o0"])
                if op == ca.OP_EXP:
                    assert abs(args[0]) < 512, (s, args[0])
            assert v == 0.0 or abs(v) >= np.finfo(float).tiny, (s, k, v)
            work[out[0]] = v


def test_gaussian_sum_uses_few_exponentials():
    """Two exponentials per block of at most BLOCK_SPAN widths (one block for the paper-sized RBF)."""
    for n, blocks in [(10, 1), (13, 1), (14, 2), (40, 4)]:
        c = np.linspace(0.0, 4.0, n)
        s_sym, w_sym = ca.SX.sym("s"), ca.SX.sym("w", n)
        g = ca.Function("g", [s_sym, w_sym], [gaussian_sum(s_sym, w_sym, c, c[1] - c[0])])
        n_exp = sum(1 for k in range(g.n_instructions()) if g.instruction_id(k) == ca.OP_EXP)
        assert n_exp == 2 * blocks, (n, n_exp)
        assert (n - 1) / blocks <= BLOCK_SPAN + 1


def test_gaussian_sum_rejects_uneven_centres():
    s, w = ca.SX.sym("s"), ca.SX.sym("w", 3)
    with pytest.raises(ValueError, match="centres"):
        gaussian_sum(s, w, [0.0, 1.0, 3.0], 1.0)
    with pytest.raises(ValueError, match="width"):
        gaussian_sum(s, w, [0.0, 1.0, 2.0], 0.0)


@pytest.mark.parametrize("stimulus", [bv.inverse_square(), bv.inverse_distance()])
def test_fast_model_is_a_rewriting_of_the_model(stimulus):
    """Putting the connection's template back for the F nodes gives model_of(vehicle) exactly."""
    for F in (bv.RBF(np.linspace(3.0, -1.0, 10), s_max=4.0), bv.linear(3.0, 2.0)):
        veh = bv.Vehicle(stimulus, F)
        fm = fast_model(veh)
        s = sp.Dummy("s", real=True)
        F_lambda = sp.Lambda(s, F.template(F.param_symbols).xreplace({S_SYM: s}))
        assert len(fm.rhs.atoms(F_FUN)) == 2
        assert fm.rhs.replace(F_FUN, F_lambda) == bv.model_of(veh).rhs
        assert fm.params == bv.model_of(veh).params


@pytest.mark.parametrize("F", [bv.RBF(np.linspace(3.0, -1.0, 10), s_max=4.0), bv.RBF([1.0, -0.5, 2.0, 0.3], s_max=4.0),
                               bv.linear(3.0, 1.5), bv.Connection.from_expr("4 - s**2/4")])
def test_fast_rhs_equals_plain_rhs(F):
    veh = bv.Vehicle(bv.inverse_square(), F)
    rng = np.random.default_rng(1)
    P = np.c_[rng.uniform(-5, 5, (200, 2)), rng.uniform(-np.pi, np.pi, 200)]
    fast = np.asarray(fast_rhs(veh).map(200)(P.T, veh.params))
    plain = np.asarray(casadi_rhs(bv.model_of(veh)).map(200)(P.T, veh.params))
    np.testing.assert_allclose(fast, plain, rtol=1e-13, atol=1e-12)


@pytest.mark.parametrize("method", ["euler", "rk4"])
def test_simulate_fast_path_equals_plain_path(method):
    """bv.simulate (fast, compiled) against the plain roll-out (direct kernels, CasADi VM), the
    paper's horizon of 400 Euler steps."""
    veh = bv.Vehicle(bv.inverse_square(), bv.RBF(np.linspace(1.0, -0.2, 10), s_max=4.0))
    tr = bv.simulate(veh, POSES, 20.0, method=method)
    plain = np.asarray(casadi_rollout(bv.model_of(veh), method, 0.05, 400, len(POSES))(POSES.T, veh.params))
    plain = plain.T.reshape(len(POSES), 400, 3)
    assert np.ptp(tr.poses[:, :, :2]) > 1.0          # the vehicles move
    np.testing.assert_allclose(tr.poses[:, 1:], plain, rtol=0, atol=POSE_TOL)


def test_compiled_roll_out_equals_uncompiled(monkeypatch):
    """The compiled CasADi chunk and the same chunk in CasADi's virtual machine (BVTHEORY_JIT=0)."""
    veh = bv.Vehicle(bv.inverse_distance(), bv.RBF(np.linspace(2.0, -0.5, 7), s_max=4.0))
    monkeypatch.setenv(rollout.ENV_SIMD, "0")
    fast = fast_rollout(veh, POSES, 100)[:, 1:]
    step = fast_step(veh, "euler", 0.05).fn
    vm = np.asarray(step.mapaccum("r", 100).map(len(POSES))(POSES.T, veh.params)).T.reshape(len(POSES), 100, 3)
    np.testing.assert_allclose(fast, vm, rtol=0, atol=1e-13)
    monkeypatch.setenv(compiled.ENV_JIT, "0")
    monkeypatch.setattr(rollout, "_KERNELS", _cache.BoundedCache(rollout.MAX_KERNELS))
    np.testing.assert_allclose(fast_rollout(veh, POSES, 100)[:, 1:], fast, rtol=0, atol=1e-13)


def test_batch_is_padded_to_chunks_and_equals_single_poses():
    veh = bv.Vehicle(bv.inverse_square(), bv.RBF(np.linspace(1.0, -0.2, 10), s_max=4.0))
    for m in (1, CHUNK - 1, CHUNK, CHUNK + 1, 3 * CHUNK + 2):
        P = np.tile(POSES, (4, 1))[:m]
        batch = bv.simulate(veh, P, 2.0)
        assert batch.poses.shape == (m, 41, 3)
        for j in (0, m - 1):
            np.testing.assert_array_equal(bv.simulate(veh, P[j], 2.0).poses, batch.poses[j])


def test_small_roll_outs_do_not_compile_and_agree_bit_for_bit(monkeypatch, tmp_path):
    """CasADi path (BVTHEORY_SIMD=0): below JIT_MIN_STEPS the chunk runs in CasADi's VM; the
    compiled chunk gives the same bits."""
    from bvtheory import integrate

    monkeypatch.setenv(rollout.ENV_SIMD, "0")
    monkeypatch.setenv(compiled.ENV_CACHE, str(tmp_path))
    monkeypatch.setattr(compiled, "_LOADED", {})
    monkeypatch.setattr(compiled, "STATS", compiled.CompileStats())
    monkeypatch.setattr(rollout, "_KERNELS", _cache.BoundedCache(rollout.MAX_KERNELS))
    veh = bv.Vehicle(bv.inverse_distance(), bv.RBF(np.linspace(2.5, -0.5, 6), s_max=4.0))
    small = bv.simulate(veh, POSES, 1.0)                     # 8 padded poses x 20 steps
    assert compiled.STATS.compiles == 0
    big = np.tile(POSES, (integrate.JIT_MIN_STEPS // 20 // len(POSES) + 1, 1))
    assert len(big) * 20 >= integrate.JIT_MIN_STEPS
    tr = bv.simulate(veh, big, 1.0)
    assert compiled.STATS.compiles == (1 if compiled.find_compiler() else 0)
    np.testing.assert_array_equal(tr.poses[:len(POSES)], small.poses)
    np.testing.assert_array_equal(bv.simulate(veh, POSES, 1.0).poses, small.poses)   # now compiled


def test_benchmark_numpy_baseline_agrees_with_simulate():
    """The hand-written NumPy Euler of benchmarks/baseline.py is the benchmark's reference: it must
    agree with bv.simulate to 1e-9 on the benchmark problem (here 64 of the 1280 poses), and its
    reward-1 return with learn.returns."""
    from benchmarks.baseline import numpy_euler
    from benchmarks.run import DT, N_STEPS, poses, vehicle
    from learn.returns import return_function

    veh = vehicle()
    P = poses(64)
    base, r_base = numpy_euler(P, veh.connection.weights, veh.connection.centres, veh.connection.width,
                               delta=veh.delta, d=veh.d, g0=4.0, eta=0.25, dt=DT, n_steps=N_STEPS, with_return=True)
    sim = bv.simulate(veh, P, N_STEPS * DT).poses
    assert np.abs(sim - base).max() < 1e-9
    f = return_function(veh, 1, t_final=N_STEPS * DT, n_poses=64, n_weights=1)
    assert f(veh.connection.weights, P.T, veh.delta, veh.d).item() == pytest.approx(r_base, rel=1e-12)
