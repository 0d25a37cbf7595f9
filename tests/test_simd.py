"""bvtheory.simd (the default backend of the roll-out layer; BVTHEORY_SIMD=0 gives the CasADi
path): the vectorised roll-out against the CasADi path.

Known answer: the kernel is a line-by-line translation of the step's SX instructions, so with
the library's own (IEEE) flags it reproduces the CasADi path bit for bit; with the SIMD flags
only libmvec's exp/sin/cos (4 ulp) differ, so the poses agree to rounding grown over the horizon
(the issue's bound 1e-9; measured ~2.5e-12 after 400 steps).
"""

import re

import numpy as np
import pytest

import bvtheory as bv
from bvtheory import _cache, compiled, integrate, noise, rollout, simd, steps

needs_cc = pytest.mark.skipif(compiled.find_compiler() is None or not simd.simd_available(),
                              reason="no C compiler, or not x86-64 Linux with libmvec")
#: SIMD vs CasADi poses after 400 steps (issue 6's bound for the fast path against a baseline).
SIMD_TOL = 1e-9

POSES = bv.sample_start_poses(np.random.default_rng(3), 37)      # not a multiple of LANES


@pytest.fixture()
def fresh(monkeypatch):
    """An empty in-memory cache of roll-out kernels."""
    monkeypatch.setattr(rollout, "_KERNELS", _cache.BoundedCache(rollout.MAX_KERNELS))


def _vehicle():
    """The benchmark's connection (RBF fit of F = 4 - s): the vehicles converge to the source, so
    the trajectories are well conditioned (a connection that lets them overshoot the source
    amplifies rounding differences of 1e-16 to 1e-9 within a hundred steps)."""
    from benchmarks.run import linear_fit_weights

    return bv.Vehicle(bv.inverse_square(), bv.RBF(linear_fit_weights(10), s_max=4.0))


@pytest.mark.parametrize("value, wanted", [(None, True), ("", True), ("1", True), ("on", True), ("0", False),
                                           ("false", False)])
def test_switch(value, wanted, monkeypatch):
    """One policy for every roll-out (simulate, noise, the learner's return)."""
    if value is None:
        monkeypatch.delenv(rollout.ENV_SIMD, raising=False)
    else:
        monkeypatch.setenv(rollout.ENV_SIMD, value)
    on = compiled.jit_enabled() and simd.simd_available()
    assert rollout.backend() == ("simd" if wanted and on else "casadi")


def test_switch_rejects_other_values(monkeypatch):
    monkeypatch.setenv(rollout.ENV_SIMD, "maybe")
    with pytest.raises(ValueError, match="BVTHEORY_SIMD"):
        rollout.backend()


@needs_cc
@pytest.mark.parametrize("method", ["euler", "rk4"])
def test_simd_equals_casadi_path(method, fresh, monkeypatch):
    monkeypatch.delenv(rollout.ENV_SIMD, raising=False)
    veh = _vehicle()
    fast = bv.simulate(veh, POSES, 20.0, method=method)
    assert rollout.kernel(steps.fast_step(veh, method, 0.05))[0] == "simd"      # the SIMD path was taken
    monkeypatch.setenv(rollout.ENV_SIMD, "0")
    plain = bv.simulate(veh, POSES, 20.0, method=method)
    assert np.ptp(plain.poses[:, :, :2]) > 1.0
    np.testing.assert_allclose(fast.poses, plain.poses, rtol=0, atol=SIMD_TOL)
    np.testing.assert_array_equal(fast.poses[:, 0], POSES)


@needs_cc
def test_simd_batch_equals_single_poses_bit_for_bit(fresh):
    veh = _vehicle()
    batch = bv.simulate(veh, POSES, 5.0)
    for j in (0, 17, 36):
        np.testing.assert_array_equal(bv.simulate(veh, POSES[j], 5.0).poses, batch.poses[j])


@needs_cc
def test_kernel_with_library_flags_is_the_casadi_path_bit_for_bit(tmp_path, fresh, monkeypatch):
    """The translation itself is exact: compiled with the library's IEEE flags it is bit-identical."""
    veh = _vehicle()
    step = steps.fast_step(veh, "euler", 0.05).fn
    monkeypatch.setenv(compiled.ENV_CACHE, str(tmp_path))
    path = compiled.shared_object_of_source("bv_soa_ieee", simd.kernel_source(step, "bv_soa_ieee"))
    assert path is not None
    roll = simd.SimdRollout(path, "bv_soa_ieee")
    monkeypatch.setenv(rollout.ENV_SIMD, "0")
    np.testing.assert_array_equal(roll(POSES, veh.params, 100), integrate.fast_rollout(veh, POSES, 100))


@needs_cc
def test_noisy_kernel_with_library_flags_is_the_casadi_path_bit_for_bit(tmp_path, fresh, monkeypatch):
    """The same for the Euler-Maruyama step and its per-step input (the increments)."""
    veh = _vehicle()
    sn = bv.SensorNoise(0.1)
    step = steps.em_step(veh, 0.05).fn
    monkeypatch.setenv(compiled.ENV_CACHE, str(tmp_path))
    path = compiled.shared_object_of_source("bv_soa_em", simd.kernel_source(step, "bv_soa_em"))
    roll = simd.SimdRollout(path, "bv_soa_em", n_input=2)
    xi = noise.draw_increments(5, len(POSES), 60)
    monkeypatch.setenv(rollout.ENV_SIMD, "0")
    plain = noise.simulate_noisy(veh, POSES, 3.0, sn, increments=xi)
    np.testing.assert_array_equal(roll(POSES, np.concatenate([veh.params, sn.params]), 60, inputs=xi), plain.poses)


@needs_cc
@pytest.mark.parametrize("multiplicative", [False, True])
def test_noisy_simd_equals_casadi_path(multiplicative, fresh, monkeypatch):
    veh = _vehicle()
    sn = bv.SensorNoise(0.05, multiplicative=multiplicative)
    fast = bv.simulate(veh, POSES, 20.0, noise=sn, seed=4)
    assert rollout.kernel(steps.em_step(veh, 0.05))[0] == "simd"
    monkeypatch.setenv(rollout.ENV_SIMD, "0")
    plain = bv.simulate(veh, POSES, 20.0, noise=sn, seed=4)
    assert np.ptp(plain.poses[:, :, :2]) > 1.0
    np.testing.assert_allclose(fast.poses, plain.poses, rtol=0, atol=SIMD_TOL)


@needs_cc
@pytest.mark.parametrize("switch", ["", "0"])
def test_zero_noise_is_simulate_bit_for_bit_on_either_path(switch, fresh, monkeypatch):
    monkeypatch.setenv(rollout.ENV_SIMD, switch)
    veh = _vehicle()
    det = bv.simulate(veh, POSES, 10.0)
    sto = bv.simulate(veh, POSES, 10.0, noise=bv.SensorNoise(0.0), seed=1)
    np.testing.assert_array_equal(sto.poses, det.poses)


@needs_cc
def test_nonfinite_detection_on_the_simd_path(fresh, monkeypatch):
    """A vehicle that blows up is reported at the same step on both paths (no -ffinite-math-only:
    inf and NaN propagate as IEEE says)."""
    veh = bv.Vehicle(bv.inverse_square(), bv.Connection.from_expr("s**(-3)"))   # explodes far out
    start = [[1.0, 0.0, 0.0], [100.0, 0.0, 0.0], [60.0, -3.0, 1.0]]
    fast = bv.simulate(veh, start, 1.0, on_nonfinite="flag")
    assert rollout.kernel(steps.fast_step(veh, "euler", 0.05))[0] == "simd"
    monkeypatch.setenv(rollout.ENV_SIMD, "0")
    plain = bv.simulate(veh, start, 1.0, on_nonfinite="flag")
    assert np.array_equal(np.isfinite(fast.poses), np.isfinite(plain.poses))
    assert list(fast.nonfinite_step) == list(plain.nonfinite_step)
    assert fast.nonfinite_step[0] == -1 and fast.nonfinite_step[1] > 0 and fast.nonfinite_step[2] > 0


def test_per_step_input_is_checked():
    import casadi as ca

    x, p, u = ca.SX.sym("x", 3), ca.SX.sym("p", 1), ca.SX.sym("u", 2)
    f = ca.Function("em_toy", [x, p, u], [x + p * ca.vertcat(u, 0)])
    src = simd.kernel_source(f, "em_toy")
    assert "uk[1*P+i]" in src
    if compiled.find_compiler() is None:
        return
    roll = simd.simd_rollout(f)
    assert roll is not None and roll.n_input == 2
    out = roll(np.zeros((3, 3)), np.array([0.5]), 4, inputs=np.ones((3, 4, 2)))
    np.testing.assert_array_equal(out[:, -1], [[2.0, 2.0, 0.0]] * 3)        # 4 steps of 0.5 * 1
    with pytest.raises(ValueError, match="inputs"):
        roll(np.zeros((3, 3)), np.array([0.5]), 4)
    with pytest.raises(ValueError, match="shape"):
        roll(np.zeros((3, 3)), np.array([0.5]), 4, inputs=np.ones((3, 5, 2)))


def test_cache_key_of_native_builds_names_the_cpu(monkeypatch):
    a = compiled.source_key("int f;", "/usr/bin/gcc", simd.SIMD_FLAGS)
    assert a == compiled.source_key("int f;", "/usr/bin/gcc", simd.SIMD_FLAGS)
    monkeypatch.setattr(compiled, "host_cpu", lambda: "another cpu")
    assert compiled.source_key("int f;", "/usr/bin/gcc", simd.SIMD_FLAGS) != a
    plain = compiled.source_key("int f;", "/usr/bin/gcc")                     # no -march=native: no CPU
    monkeypatch.undo()
    assert compiled.source_key("int f;", "/usr/bin/gcc") == plain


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
def test_simd_return_equals_casadi_return(reward, monkeypatch):
    """The learner's return takes the same default backend as simulate (SIMD); the CasADi path
    (BVTHEORY_SIMD=0) agrees to rounding, and the return's poses are simulate's bit for bit."""
    from learn import returns as ret

    veh = _vehicle()
    F = veh.connection
    W = np.column_stack([F.weights, F.weights * 0.9, F.weights + 0.05])
    f = ret.return_function(bv.Vehicle(veh.stimulus, F), reward, t_final=20.0, n_poses=len(POSES), n_weights=3)
    step = ret.reward_step(veh, reward, 0.05, 3.0, 0.2)
    monkeypatch.delenv(rollout.ENV_SIMD, raising=False)          # unset: the default, SIMD for everyone
    assert rollout.kernel(step, final_only=True)[0] == "simd"
    fast = f(W, POSES.T, veh.delta, veh.d)
    monkeypatch.setenv(rollout.ENV_SIMD, "0")
    plain = f(W, POSES.T, veh.delta, veh.d)
    assert fast.shape == plain.shape == (1, 3)
    np.testing.assert_allclose(fast, plain, rtol=1e-9)
    # the return kernel's poses are simulate's SIMD poses bit for bit (the same instructions)
    monkeypatch.delenv(rollout.ENV_SIMD)
    final = rollout.final_states(step, np.column_stack([POSES, np.zeros(len(POSES))]), veh.params, 400)
    np.testing.assert_array_equal(final[:, :3], bv.simulate(veh, POSES, 20.0).poses[:, -1])


def _vectorised(step, name, tmp_path) -> bool:
    """Whether gcc reports the kernel's per-step loop over the lanes as vectorised."""
    import subprocess

    src = tmp_path / f"{name}.c"
    src.write_text(simd.kernel_source(step, name))
    res = subprocess.run([compiled.find_compiler(), *simd.SIMD_FLAGS, "-fopt-info-vec-optimized", str(src), "-o",
                          str(tmp_path / f"{name}.so"), *simd.SIMD_LIBS], capture_output=True, text=True, check=True)
    lines = src.read_text().splitlines()
    first = next(i for i, ln in enumerate(lines, 1) if "#pragma omp simd" in ln)
    last = next(i for i, ln in enumerate(lines, 1) if "z[j] = nz[j]" in ln)
    found = re.findall(rf"{name}\.c:(\d+):\d+: optimized: loop vectorized", res.stderr)
    return any(first < int(n) < last for n in found)


@pytest.mark.slow
@pytest.mark.skipif(compiled.find_compiler() is None or __import__("platform").machine() != "x86_64"
                    or "gcc" not in str(compiled.find_compiler()), reason="gcc on x86_64 (libmvec)")
def test_kernels_are_vectorised(tmp_path):
    """The point of the path: gcc must vectorise the lane loop of every step we roll (Euler, RK4,
    Euler-Maruyama, and the return's step for each reward, with and without noise). A change to the model or the flags
    that leaves a branch in the loop (gcc: "control flow in loop") fails here, not silently."""
    from learn import returns as ret

    veh = _vehicle()
    built = {"euler": steps.fast_step(veh, "euler", 0.05).fn, "rk4": steps.fast_step(veh, "rk4", 0.05).fn,
             "em": steps.em_step(veh, 0.05).fn}
    for reward in (1, 2, 3, 4):
        built[f"reward{reward}"] = ret.reward_step(veh, reward, 0.05, 3.0, 0.2).fn
        built[f"noisy_reward{reward}"] = ret.reward_step(veh, reward, 0.05, 3.0, 0.2, noisy=True).fn
    missed = [k for k, f in built.items() if not _vectorised(f, f"v_{k}", tmp_path)]
    assert not missed, f"not vectorised: {missed}"


@needs_cc
def test_failed_simd_compilation_falls_back_to_the_casadi_path(tmp_path, fresh, monkeypatch):
    """No libmvec (say): one warning, and simulate gives the CasADi path's numbers."""
    monkeypatch.setenv(compiled.ENV_CACHE, str(tmp_path))
    monkeypatch.setattr(compiled, "_LOADED", {})
    monkeypatch.setattr(compiled, "_WARNED", set())
    monkeypatch.setattr(simd, "SIMD_LIBS", ("-lno-such-library-bvtheory",))
    veh = _vehicle()
    with pytest.warns(RuntimeWarning, match="CasADi path instead"):
        tr = bv.simulate(veh, POSES, 2.0)
    assert rollout.kernel(steps.fast_step(veh, "euler", 0.05))[0] == "casadi"
    monkeypatch.setenv(rollout.ENV_SIMD, "0")
    np.testing.assert_array_equal(tr.poses, bv.simulate(veh, POSES, 2.0).poses)


@needs_cc
def test_kernel_refuses_inconsistent_inputs_and_frees_padding(fresh):
    veh = _vehicle()
    name, runner = rollout.kernel(steps.fast_step(veh, "euler", 0.05))
    assert name == "simd"
    kernel = runner.kernel
    with pytest.raises(ValueError, match="poses0"):
        kernel(np.zeros((4, 2)), veh.params, 3)
    with pytest.raises(ValueError, match="params"):
        kernel(np.zeros((4, 3)), veh.params[:-1], 3)
    out = kernel(POSES[:1], veh.params, 5)
    assert out.shape == (1, 6, 3) and out.base is None            # not a view of 16 padded poses


def test_kernel_source_refuses_a_step_without_one_state_output():
    import casadi as ca

    x, p = ca.SX.sym("x", 3), ca.SX.sym("p", 1)
    with pytest.raises(ValueError, match="next state"):
        simd.kernel_source(ca.Function("two", [x, p], [x, x]), "two")
    with pytest.raises(ValueError, match="next state"):
        simd.kernel_source(ca.Function("short", [x, p], [x[:2]]), "short")


def test_not_available_means_the_casadi_path(fresh, monkeypatch):
    """Off x86-64 Linux with libmvec nothing is compiled for SIMD and nothing warns."""
    import warnings

    monkeypatch.setattr(simd, "simd_available", lambda: False)
    assert rollout.backend() == "casadi"
    veh = _vehicle()
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        tr = bv.simulate(veh, POSES, 1.0)
    assert not any(k[1] == "simd" for k in rollout.cached_kernels())
    monkeypatch.setenv(rollout.ENV_SIMD, "0")
    np.testing.assert_array_equal(tr.poses, bv.simulate(veh, POSES, 1.0).poses)
