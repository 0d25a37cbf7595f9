"""bvtheory.simd (the default backend of the roll-out layer; BVTHEORY_SIMD=0 gives the CasADi
path): the vectorised roll-out against the CasADi path, and against itself built for other
instruction sets.

Known answers: the kernel is a line-by-line translation of the step's SX instructions, so with
the library's own (IEEE) flags and libm it reproduces the CasADi path bit for bit; with our own
elementary functions (bvtheory/elementary.h, a few ulp from libm's) the poses agree with the
CasADi path to rounding grown over the horizon (the bound 1e-9; measured ~1e-12 after 400
steps); and since every operation is IEEE and the elementary functions are ours, kernels built
for SSE4.2 (x86-64-v2), for this CPU, with 128-bit vectors or not vectorised at all give the
same bits.
"""

import re

import numpy as np
import pytest

import bvtheory as bv
from bvtheory import _cache, compiled, integrate, noise, rollout, simd, steps

needs_cc = pytest.mark.skipif(compiled.find_compiler() is None or not simd.simd_available(),
                              reason="no C compiler, or not x86-64 Linux")
#: SIMD vs CasADi poses after 400 steps (the bound the fast path keeps against the CasADi baseline).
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
    """The translation itself is exact: compiled with the library's IEEE flags and libm it is
    bit-identical."""
    veh = _vehicle()
    step = steps.fast_step(veh, "euler", 0.05).fn
    monkeypatch.setenv(compiled.ENV_CACHE, str(tmp_path))
    path = compiled.shared_object_of_source("bv_soa_ieee", simd.kernel_source(step, "bv_soa_ieee", functions="libm"))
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
    path = compiled.shared_object_of_source("bv_soa_em", simd.kernel_source(step, "bv_soa_em", functions="libm"))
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
    flags = simd.simd_flags(arch="native")
    a = compiled.source_key("int f;", "/usr/bin/gcc", flags)
    assert a == compiled.source_key("int f;", "/usr/bin/gcc", flags)
    assert compiled.source_key("int f;", "/usr/bin/gcc", simd.simd_flags(arch="x86-64-v2")) != a   # flags in the key
    monkeypatch.setattr(compiled, "host_cpu", lambda: "another cpu")
    assert compiled.source_key("int f;", "/usr/bin/gcc", flags) != a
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


def _vectorised(step, name, tmp_path, arch=None) -> bool:
    """Whether gcc reports the kernel's per-step loop over the lanes as vectorised."""
    import subprocess

    src = tmp_path / f"{name}.c"
    src.write_text(simd.kernel_source(step, name))
    res = subprocess.run([compiled.find_compiler(), *simd.simd_flags(arch=arch), "-fopt-info-vec-optimized", str(src),
                          "-o", str(tmp_path / f"{name}.so"), *simd.simd_libs()], capture_output=True, text=True,
                         check=True)
    lines = src.read_text().splitlines()
    first = next(i for i, ln in enumerate(lines, 1) if "#pragma omp simd" in ln)
    last = next(i for i, ln in enumerate(lines, 1) if "z[j] = nz[j]" in ln)
    found = re.findall(rf"{name}\.c:(\d+):\d+: optimized: loop vectorized", res.stderr)
    return any(first < int(n) < last for n in found)


needs_gcc = pytest.mark.skipif(compiled.find_compiler() is None or __import__("platform").machine() != "x86_64"
                               or "gcc" not in str(compiled.find_compiler()), reason="gcc on x86_64")


def _all_steps(quick: bool) -> dict:
    from learn import returns as ret

    veh = _vehicle()
    mono = bv.Vehicle(veh.stimulus, bv.monotone_for(veh.stimulus, 0.2, 7), 0.2, 0.05)   # erf, and exp of parameters
    if quick:
        return {"euler": steps.fast_step(veh, "euler", 0.05).fn, "reward3": ret.reward_step(veh, 3, 0.05, 3.0, 0.2).fn,
                "monotone": steps.fast_step(mono, "euler", 0.05).fn}
    built = {"euler": steps.fast_step(veh, "euler", 0.05).fn, "rk4": steps.fast_step(veh, "rk4", 0.05).fn,
             "em": steps.em_step(veh, 0.05).fn, "monotone": steps.fast_step(mono, "euler", 0.05).fn,
             "monotone_reward1": ret.reward_step(mono, 1, 0.05, 3.0, 0.2).fn}
    for reward in (1, 2, 3, 4):
        built[f"reward{reward}"] = ret.reward_step(veh, reward, 0.05, 3.0, 0.2).fn
        built[f"noisy_reward{reward}"] = ret.reward_step(veh, reward, 0.05, 3.0, 0.2, noisy=True).fn
    return built


@needs_gcc
@pytest.mark.parametrize("arch, quick", [("native", True),
                                         pytest.param("native", False, marks=pytest.mark.slow),
                                         pytest.param("x86-64-v2", False, marks=pytest.mark.slow)])
def test_kernels_are_vectorised(tmp_path, arch, quick):
    """The point of the path: gcc must vectorise the lane loop of every step we roll (Euler, RK4,
    Euler-Maruyama, the return's step for each reward, with and without noise, the monotone
    family's step; the fast loop checks Euler, reward 3 and the monotone step, with exp, sin, cos,
    atan2, erf and exp of parameters, which the kernel computes before its loops), on this CPU and
    for SSE4.2. A change to the model, the elementary functions or the flags that leaves a branch in
    the loop (gcc: "control flow in loop") fails here, not silently."""
    missed = [k for k, f in _all_steps(quick).items() if not _vectorised(f, f"v_{k}", tmp_path, arch)]
    assert missed == ([] if quick else list(SCALAR_LANE_LOOPS)), f"not vectorised: {missed}"


#: Steps whose lane loop gcc does not vectorise, with the reason: the list is exact (a step that
#: starts or stops being vectorised fails the test above), so it says what runs scalar.
SCALAR_LANE_LOOPS = {
    "em": "the Euler-Maruyama step's lane loop (about 1,400 lines: the noisy readings' RBF features, "
          "64 exp) is not if-converted by gcc 12 ('control flow in loop'); the noisy roll-outs run "
          "with one lane per iteration, with the same bits",
}


@needs_cc
def test_failed_simd_compilation_falls_back_to_the_casadi_path(tmp_path, fresh, monkeypatch):
    """A kernel that does not link (say): one warning, and simulate gives the CasADi path's numbers."""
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
    """Off x86-64 Linux nothing is compiled for SIMD and nothing warns."""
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


# ------------------------------------------------------------------ the same bits on every target

#: Targets a kernel is built for in the tests below: gcc -march, and extra flags (the vector
#: width; no vectorisation at all). Every one must give the same bits.
TARGETS = [("native", ()), ("x86-64-v2", ()), ("native", ("-mprefer-vector-width=128",)),
           ("native", ("-fno-tree-vectorize",))]


def _roll_for(step_fn, arch, extra, x0, params, n, tmp_path, final_only=False, inputs=None):
    name = f"bv_t_{step_fn.name()}"
    src = simd.kernel_source(step_fn, name, final_only=final_only)
    path = compiled.shared_object_of_source(name, src, simd.simd_flags(arch=arch) + extra, simd.simd_libs())
    assert path is not None
    n_input = step_fn.nnz_in(2) if step_fn.n_in() == 3 else 0
    return simd.SimdRollout(path, name, step_fn.nnz_in(0), final_only, n_input)(x0, params, n, inputs=inputs)


@needs_cc
@pytest.mark.parametrize("quick", [True, pytest.param(False, marks=pytest.mark.slow)])
def test_kernels_give_the_same_bits_for_every_instruction_set(quick, tmp_path, monkeypatch):
    """Euler, RK4, Euler-Maruyama and the learner's return steps (rewards 1-4, reward 3 with
    atan2), built for SSE4.2, for this CPU, with 128-bit vectors and unvectorised: bit for bit.
    (The fast loop: Euler and reward 3, for SSE4.2 and this CPU.)"""
    from learn import returns as ret

    monkeypatch.setenv(compiled.ENV_CACHE, str(tmp_path))
    veh = _vehicle()
    x4 = np.column_stack([POSES, np.zeros(len(POSES))])
    sn = bv.SensorNoise(0.05)
    xi = noise.draw_increments(2, len(POSES), 200)
    cases = {"euler": (steps.fast_step(veh, "euler", 0.05).fn, POSES, veh.params, None),
             "rk4": (steps.fast_step(veh, "rk4", 0.05).fn, POSES, veh.params, None),
             "em": (steps.em_step(veh, 0.05).fn, POSES, np.concatenate([veh.params, sn.params]), xi)}
    for reward in (1, 2, 3, 4):
        cases[f"reward{reward}"] = (ret.reward_step(veh, reward, 0.05, 3.0, 0.2).fn, x4, veh.params, None)
    targets = TARGETS[:2] if quick else TARGETS
    if quick:
        cases = {k: cases[k] for k in ("euler", "reward3")}
    for label, (fn, x0, params, inputs) in cases.items():
        outs = [_roll_for(fn, arch, extra, x0, params, 200, tmp_path, inputs=inputs) for arch, extra in targets]
        assert np.abs(outs[0][:, -1, :2] - x0[:, :2]).max() > 0.5, label   # the vehicles moved
        for (arch, extra), out in zip(targets[1:], outs[1:]):
            assert np.array_equal(out.view(np.int64), outs[0].view(np.int64)), (label, arch, extra)


@needs_cc
@pytest.mark.parametrize("connection", ["tanh(2 - s) + 1.2", pytest.param("monotone", marks=pytest.mark.slow),
                                        "log(1 + 3/(1 + s))", "atan(4 - s) + erf(2 - s)", "2*tan(0.3*(3.5 - s))"])
def test_connections_with_other_elementary_functions_run_on_simd_portably(connection, tmp_path, fresh, monkeypatch):
    """tanh, erf, exp and log (the monotone family: Gaussian CDFs, softplus of its parameters),
    log, atan, tan: the SIMD path is taken, agrees with the CasADi path to rounding, and gives the
    same bits for SSE4.2 and this CPU. (An MLP connection is a CasADi call, which has no
    translation: it takes the CasADi path.)"""
    monkeypatch.setenv(compiled.ENV_CACHE, str(tmp_path))
    S = bv.inverse_square()
    F = bv.monotone_for(S, 0.2, 5) if connection == "monotone" else bv.Connection.from_expr(connection)
    veh = bv.Vehicle(S, F)
    step = steps.fast_step(veh, "euler", 0.05)
    assert rollout.kernel(step)[0] == "simd"
    fast = bv.simulate(veh, POSES, 5.0)
    monkeypatch.setenv(rollout.ENV_SIMD, "0")
    plain = bv.simulate(veh, POSES, 5.0)
    np.testing.assert_allclose(fast.poses, plain.poses, rtol=0, atol=SIMD_TOL)
    a, b = (_roll_for(step.fn, arch, (), POSES, veh.params, 100, tmp_path) for arch in ("x86-64-v2", "native"))
    assert np.array_equal(a.view(np.int64), b.view(np.int64))


@needs_cc
def test_half_integer_powers_are_translated_and_others_fall_back(fresh, monkeypatch):
    """x^(n + 1/2) becomes x^n sqrt(x) (CasADi writes integer powers as products itself); any
    other constant power has no portable translation and takes the CasADi path."""
    S = bv.inverse_square()
    half = bv.Vehicle(S, bv.Connection.from_expr("4*(1 + s)**(-1.5) - 0.2*s**2.5"))
    assert rollout.kernel(steps.fast_step(half, "euler", 0.05))[0] == "simd"
    fast = bv.simulate(half, POSES, 5.0)
    monkeypatch.setenv(rollout.ENV_SIMD, "0")
    np.testing.assert_allclose(fast.poses, bv.simulate(half, POSES, 5.0).poses, rtol=0, atol=SIMD_TOL)
    monkeypatch.delenv(rollout.ENV_SIMD)
    other = bv.Vehicle(S, bv.Connection.from_expr("4 - s**1.3"))
    assert simd.simd_rollout(steps.fast_step(other, "euler", 0.05).fn) is None
    assert rollout.kernel(steps.fast_step(other, "euler", 0.05))[0] == "casadi"


def test_target_is_validated(monkeypatch):
    monkeypatch.setenv(simd.ENV_ARCH, "x86-64-v2")
    assert simd.arch_flags() == ("-march=x86-64-v2",)
    assert simd.arch_flags("native") == ("-march=native", "-mprefer-vector-width=512")
    monkeypatch.setenv(simd.ENV_ARCH, "-O0 -march=foo")
    with pytest.raises(ValueError, match="BVTHEORY_SIMD_ARCH"):
        simd.arch_flags()
    with pytest.raises(ValueError, match="functions"):
        simd.simd_flags("fast-math")


@needs_cc
def test_headings_beyond_the_fast_range_are_redone_in_full(tmp_path, fresh, monkeypatch):
    """A heading beyond 2^26 (the fast sin/cos's range): that lane is redone with Payne-Hanek's
    reduction, so the poses agree with the CasADi path (libm) to rounding and are the same bits
    for every target, next to ordinary lanes of the same block."""
    monkeypatch.setenv(compiled.ENV_CACHE, str(tmp_path))
    veh = _vehicle()
    start = np.array(POSES[:5])
    start[1, 2], start[3, 2] = 1.0e9, -3.0e15
    fast = bv.simulate(veh, start, 2.0)
    monkeypatch.setenv(rollout.ENV_SIMD, "0")
    np.testing.assert_allclose(fast.poses[:, :, :2], bv.simulate(veh, start, 2.0).poses[:, :, :2], rtol=0, atol=1e-9)
    step = steps.fast_step(veh, "euler", 0.05).fn
    a, b = (_roll_for(step, arch, (), start, veh.params, 40, tmp_path) for arch in ("x86-64-v2", "native"))
    assert np.array_equal(a.view(np.int64), b.view(np.int64))
    np.testing.assert_array_equal(a, fast.poses)
