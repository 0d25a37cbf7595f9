"""The roll-out layer: a built step in, trajectories, final states or returns out.

Every fixed-step roll-out of the package goes through here: :func:`bvtheory.simulate` (the
two-sensor model's fast step), the noisy roll-out of :mod:`bvtheory.noise` (the Euler-Maruyama
step with its increments), and the learner's returns (:mod:`learn.returns`,
:mod:`learn.noisy`: the step with a running integral, final states only). What this module
owns, in one place: the backend policy, the kernel cache, the padding of a batch to whole
blocks and the threads.

**Contract.** Give :func:`trajectories` or :func:`final_states` a :class:`~bvtheory.steps.Step`
(``step(x[S], p[n_p]) -> x'`` or ``step(x[S], p[n_p], u[U]) -> x'``), start states x0 (m, S), the
parameters (n_p,) -- or (G, n_p) for G parameter vectors sharing the same start states, which is
how the learner evaluates 2N + 1 weight vectors in one call -- a number of steps n and, for a
three-input step, the per-step inputs (m, n, U) (shared by the G groups: common random numbers).
Out come the states (m, n + 1, S) with the start states (or (G, m, n + 1, S)), or only the
final states (m, S) (or (G, m, S)). Every start state runs in the same code, padded to whole
blocks, so a batch equals its states rolled one by one, bit for bit, and the result does not
depend on the number of threads or the grouping.

**Backend policy** (:func:`backend`): the SIMD kernels of :mod:`bvtheory.simd` where they can run
(x86-64 Linux and a C compiler), for everyone -- simulate, noise and the learner alike; else (or
with ``BVTHEORY_SIMD=0``) the compiled CasADi chunks of :mod:`bvtheory.compiled`. Both meet the
accuracy contract of the fast path (within 1e-9 of each other after the paper's 400 steps;
tested); each is deterministic: same inputs, same bits, in any process and with any number of
workers. The SIMD kernels compute only IEEE operations and elementary functions of our own
(:mod:`bvtheory.elementary`), so their results are also the same on every CPU, whatever its
vector width (tested across instruction sets); the CasADi path calls the system's libm, so its
results are the same wherever the libm is (glibc picks FMA variants per CPU; see
docs/architecture.md, "Determinism and CPUs").

**For developers: a roll-out backend** implements one function,
``kernel(step: Step, final_only: bool) -> Kernel | None``, where a Kernel is a callable
``kernel(x0 (m, S), params (n_p,), n_steps, inputs (m, n, U) | None, n_threads) -> (m, n + 1, S)``
(or (m, S) with ``final_only``), writing fresh arrays and releasing the GIL while it computes;
None means "cannot run this step" and the layer falls back to the CasADi chunks. Register it in
:data:`BACKENDS` and name it in :func:`backend`; grouping, padding, threads, caching and the
fallback are done here, for every backend. The two below are :func:`_simd_kernel` and
:class:`CasadiChunks`.

The plain CasADi roll-outs of the other models and of CVODES (:func:`casadi_rollout`) live here
too: they are the virtual machine's ``mapaccum``/``integrator`` mapped over the start poses.
"""

from __future__ import annotations

import os
from collections.abc import Callable
from typing import Any

import numpy as np

from . import compiled, elementary, simd
from ._cache import BoundedCache

# the validation of roll-out inputs, public here for learn/ (bvtheory._validate is private)
from ._validate import check_choice as check_choice
from ._validate import check_count as check_count
from ._validate import check_number as check_number
from ._validate import check_pose_columns as check_pose_columns
from ._validate import check_poses as check_poses
from ._validate import check_time_grid as check_time_grid
from ._validate import n_steps_for as n_steps_for
from ._validate import real_array as real_array
from ._validate import shown as shown
from .steps import FIXED_STEP, Step, cached, casadi_rhs, plain_step
from .threads import thread_count

#: Environment switch of the backend: 0/false/no/off gives the CasADi chunks everywhere;
#: unset, empty or 1/true/yes/on the default policy (SIMD where available).
ENV_SIMD = "BVTHEORY_SIMD"
#: Poses per compiled CasADi chunk. The chunk's poses are independent chains that the CPU
#: overlaps (benchmarks/README.md: 4 per chunk was fastest).
CHUNK = 4
#: Vehicle-steps below which a CasADi chunk runs in CasADi's virtual machine instead of compiling
#: (about 20 ms there against 0.3-1 s of C compilation; the results are the same bit for bit).
#: Once compiled (or loaded from the disk cache), a function is used for every size.
JIT_MIN_STEPS = 20_000
#: Roll-out kernels kept in memory (each holds a loaded shared object); see bvtheory._cache.
MAX_KERNELS = 128
#: CVODES tolerances (relative, absolute) unless given.
CVODES_RTOL = 1e-10
CVODES_ATOL = 1e-12

_KERNELS = BoundedCache(MAX_KERNELS)


# ------------------------------------------------------------------------ policy


def _switch() -> str | None:
    v = os.environ.get(ENV_SIMD)
    if v is None or not v.strip():
        return None
    v = v.strip().lower()
    if v in ("1", "true", "yes", "on"):
        return "on"
    if v in ("0", "false", "no", "off"):
        return "off"
    raise ValueError(f"${ENV_SIMD} must be 0/1 (or true/false, yes/no, on/off), got {shown(os.environ[ENV_SIMD])}")


def backend() -> str:
    """The backend every fixed-step roll-out takes: "simd" unless ``BVTHEORY_SIMD`` is off, JIT
    is off (``BVTHEORY_JIT=0``) or SIMD is not available here; else "casadi"."""
    if _switch() != "off" and compiled.jit_enabled() and simd.simd_available():
        return "simd"
    return "casadi"


# ------------------------------------------------------------------------ backends


class CasadiChunks:
    """The CasADi backend: the n-step roll-out of a chunk of :data:`CHUNK` states as one CasADi
    ``mapaccum``, compiled to C with a loop over chunks (:func:`bvtheory.compiled.compile_batched`,
    on disk; below :data:`JIT_MIN_STEPS` it runs in CasADi's VM, bit for bit the same), one
    function per horizon. Every group and chunk is one block of one call, so G parameter vectors
    cost one call."""

    def __init__(self, step: Step, final_only: bool):
        self.step, self.final_only = step, final_only
        self._by_n = BoundedCache(8)

    def _function(self, n_steps: int) -> Any:
        import casadi as ca

        def build() -> Any:
            S, n_p, U, B = self.step.n_state, self.step.n_params, self.step.n_input, CHUNK
            X = ca.SX.sym("X", S, B)
            p = ca.SX.sym("p", n_p)
            ins = [X, p] + ([ca.SX.sym("u", U, B)] if U else [])
            mapped = self.step.fn.map(B)
            one = ca.Function("step_chunk", ins, [mapped(*ins)])
            X0, pm = ca.MX.sym("X0", S, B), ca.MX.sym("p", n_p)
            args = [X0, pm]
            # mapaccum maps the parameter input over the steps: repmat it once inside the function
            # (a n_p x n copy in C) instead of broadcasting it on every call from outside.
            call = [X0, ca.repmat(pm, 1, n_steps)]
            if U:
                u = ca.MX.sym("u", U, B * n_steps)               # column k*B + b: step k, state b
                args.append(u)
                call.append(u)
            Z = one.mapaccum("roll", n_steps)(*call)
            if self.final_only:
                out = Z[:, (n_steps - 1) * B:]                   # (S, B): in C order (B, S)
            else:
                Z = ca.horzcat(X0, Z)
                out = Z[:, [k * B + b for b in range(B) for k in range(n_steps + 1)]]   # (B, n + 1, S)
            name = f"roll_{self.step.fn.name()}_{'final' if self.final_only else 'traj'}"
            return compiled.compile_batched(ca.Function(name, args, [out]), lazy=True)

        return self._by_n.get(n_steps, build)

    def run(self, x0: np.ndarray, params: np.ndarray, n_steps: int, inputs: np.ndarray | None,
            n_threads: int | None = None) -> np.ndarray:
        """x0 (m, S), params (G, n_p), inputs (m, n, U) or None -> (G, m, n + 1, S) or (G, m, S)."""
        S, U, B = self.step.n_state, self.step.n_input, CHUNK
        G, m = params.shape[0], x0.shape[0]
        n_chunks = -(-m // B)
        X0 = _pad(x0, n_chunks * B)
        blocks = G * n_chunks
        args: list[np.ndarray] = [np.tile(X0, (G, 1)) if G > 1 else X0,
                                  np.repeat(params, n_chunks, axis=0) if G > 1 else params[0]]
        shared = [False, G == 1]
        if U:
            assert inputs is not None
            u = np.zeros((n_chunks * B, n_steps, U))
            u[:m] = inputs
            u = np.ascontiguousarray(u.reshape(n_chunks, B, n_steps, U).transpose(0, 2, 1, 3))   # (C, n, B, U)
            args.append(np.tile(u, (G, 1, 1, 1)) if G > 1 else u)
            shared.append(False)
        fn = self._function(n_steps)
        (res,) = fn(blocks, *args, shared=shared, jit=blocks * B * n_steps >= JIT_MIN_STEPS, n_threads=n_threads)
        shape = (G, n_chunks * B, S) if self.final_only else (G, n_chunks * B, n_steps + 1, S)
        return res.reshape(shape)[:, :m]


def _pad(x0: np.ndarray, rows: int) -> np.ndarray:
    """x0 (m, S) padded to ``rows`` rows by repeating the first state (C order, float)."""
    pad = rows - x0.shape[0]
    cols = np.concatenate([x0, np.repeat(x0[:1], pad, axis=0)]) if pad else x0
    return np.ascontiguousarray(cols, dtype=float)


class _SimdGroups:
    """The SIMD backend's kernel run over G parameter groups: one kernel call per group, the
    groups in threads (fewer groups than threads: the states of each call in threads)."""

    def __init__(self, kernel: Any):
        self.kernel = kernel

    def run(self, x0: np.ndarray, params: np.ndarray, n_steps: int, inputs: np.ndarray | None) -> np.ndarray:
        G = params.shape[0]
        if G == 1:
            return self.kernel(x0, params[0], n_steps, inputs)[None]
        threads = thread_count()
        if G < threads:
            return np.stack([self.kernel(x0, params[g], n_steps, inputs) for g in range(G)])
        # ``threads`` contiguous runs of groups, one pool task each (the pool may have more workers)
        cuts = [round(G * i / threads) for i in range(threads + 1)]

        def run(part: int) -> list[np.ndarray]:
            return [self.kernel(x0, params[g], n_steps, inputs, n_threads=1) for g in range(cuts[part], cuts[part + 1])]

        return np.stack([out for part in compiled.thread_pool().map(run, range(threads)) for out in part])


def _simd_kernel(step: Step, final_only: bool) -> Any:
    """The SIMD backend (:func:`bvtheory.simd.simd_rollout`): one compile per step, any horizon."""
    kernel = simd.simd_rollout(step.fn, final_only=final_only)
    return None if kernel is None else _SimdGroups(kernel)


#: Backends by name: ``kernel(step, final_only) -> object with .run(x0, params (G, n_p), n, inputs)`` or None.
BACKENDS: dict[str, Callable[[Step, bool], Any]] = {"simd": _simd_kernel, "casadi": CasadiChunks}


def kernel(step: Step, final_only: bool = False) -> tuple[str, Any]:
    """The (backend name, runner) that rolls ``step`` under the current policy, from the one
    kernel cache; a backend that cannot run the step falls back to "casadi"."""
    if not isinstance(step, Step):
        raise TypeError(f"`step` must be a bvtheory.steps.Step, got {type(step).__name__}")
    name = backend()
    target = simd.arch_flags() if name == "simd" else ()       # $BVTHEORY_SIMD_ARCH may change in a process
    runner = _KERNELS.get((step.key, name, final_only, target), lambda: BACKENDS[name](step, final_only))
    if runner is None:
        name = "casadi"
        runner = _KERNELS.get((step.key, name, final_only, ()), lambda: CasadiChunks(step, final_only))
    return name, runner


def cached_kernels() -> list[tuple]:
    """The keys of the kernels in memory: (step key, backend, final_only, SIMD target flags)."""
    return [k for k in _KERNELS.keys() if isinstance(k, tuple)]  # noqa: SIM118


# ------------------------------------------------------------------------ the entry points


def _run(step: Step, x0: Any, params: Any, n_steps: int, inputs: Any, final_only: bool) -> np.ndarray:
    x = np.ascontiguousarray(x0, dtype=float)
    if x.ndim != 2 or x.shape[1] != step.n_state or x.shape[0] == 0:
        raise ValueError(f"`x0` must have shape (m, {step.n_state}) with m >= 1, got {x.shape}")
    par = np.asarray(params, dtype=float)
    grouped = par.ndim == 2
    P = par if grouped else par[None, :]
    if P.ndim != 2 or P.shape[1] != step.n_params or P.shape[0] == 0:
        raise ValueError(f"`params` must have shape ({step.n_params},) or (G, {step.n_params}), got {par.shape}")
    n = check_count("n_steps", n_steps, minimum=0)
    U = step.n_input
    if U:
        if inputs is None:
            raise ValueError(f"this step takes {U} per-step inputs: `inputs` must have shape {(x.shape[0], n, U)}")
        u = np.ascontiguousarray(inputs, dtype=float)
        if u.shape != (x.shape[0], n, U):
            raise ValueError(f"`inputs` must have shape {(x.shape[0], n, U)} (states, steps, inputs), got {u.shape}")
    elif inputs is not None:
        raise ValueError("`inputs` given, but the step takes no per-step inputs")
    else:
        u = None
    if n == 0:
        out = np.broadcast_to(x, (P.shape[0], *x.shape)) if final_only else \
            np.broadcast_to(x[:, None, :], (P.shape[0], x.shape[0], 1, x.shape[1]))
        out = out.copy()
    else:
        _, runner = kernel(step, final_only)
        out = runner.run(x, P, n, u)
    return out if grouped else out[0]


def trajectories(step: Step, x0: Any, params: Any, n_steps: int, inputs: Any = None) -> np.ndarray:
    """The states (m, n + 1, S) from x0 (m, S), start states included; with params (G, n_p),
    (G, m, n + 1, S). See the module docstring for the contract."""
    return _run(step, x0, params, n_steps, inputs, final_only=False)


def final_states(step: Step, x0: Any, params: Any, n_steps: int, inputs: Any = None) -> np.ndarray:
    """The states after n steps, (m, S), or (G, m, S) with params (G, n_p)."""
    return _run(step, x0, params, n_steps, inputs, final_only=True)


def returns(step: Step, poses0: np.ndarray, params: Any, n_steps: int, inputs: Any = None) -> np.ndarray:
    """Mean running integral of a :func:`bvtheory.steps.running_step` over the start poses
    (m, 3), for each of the G parameter vectors (G, n_p): shape (G,). The integral starts at 0."""
    p0 = np.asarray(poses0, dtype=float)
    x0 = np.zeros((p0.shape[0], 4))
    x0[:, :3] = p0
    par = np.asarray(params, dtype=float)
    final = final_states(step, x0, par if par.ndim == 2 else par[None, :], n_steps, inputs)   # (G, m, 4)
    return elementary.fsum_rows(final[:, :, 3]) / p0.shape[0]       # correctly rounded: no order, no CPU


# ------------------------------------------------------------------------ plain CasADi roll-outs


def casadi_rollout(model: Any, method: str, dt: float, n_steps: int, n_poses: int,
                   rtol: float = CVODES_RTOL, atol: float = CVODES_ATOL) -> Any:
    """CasADi Function ``roll(poses0[3, m], p) -> poses[3, m*n]`` (pose-major: column
    ``j*n + k`` is pose j after k+1 steps) of any model, fixed-step (:func:`bvtheory.steps.plain_step`)
    or CVODES, in CasADi's virtual machine, mapped over the poses in
    :func:`bvtheory.threads.thread_count` threads."""
    import casadi as ca

    def build() -> Any:
        if method in FIXED_STEP:
            one = plain_step(model, method, dt).fn.mapaccum("roll", n_steps)
        else:
            f = casadi_rhs(model)
            z = ca.SX.sym("pose", 3)
            p = ca.SX.sym("p", f.size1_in(1))
            tout = [dt * (k + 1) for k in range(n_steps)]
            integ = ca.integrator("cvodes", "cvodes", {"x": z, "p": p, "ode": f(z, p)}, 0.0, tout,
                                  {"abstol": atol, "reltol": rtol, "max_num_steps": 100000})
            zs = ca.MX.sym("pose0", 3)
            ps = ca.MX.sym("p", f.size1_in(1))
            one = ca.Function("roll", [zs, ps], [integ(x0=zs, p=ps)["xf"]])
        return one if n_poses == 1 else one.map(n_poses, "thread", threads)

    threads = thread_count()
    return cached((model, "vm-roll", method, float(dt), n_steps, n_poses, rtol, atol, threads), build)
