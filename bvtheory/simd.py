"""The SIMD backend of the roll-out layer: a step translated into a vectorised C kernel.

A fixed step (a :class:`~bvtheory.steps.Step`'s CasADi SX function, itself generated from the
symbolic model) is translated instruction by instruction into a C kernel in structure-of-arrays
form: one loop over a block of :data:`LANES` states per step, which gcc vectorises with glibc's
vector math library (libmvec) under :data:`SIMD_FLAGS`. The kernel takes any horizon, an
optional per-step input (the noise increments of Euler-Maruyama) and writes either the whole
trajectory or only the final states. Which roll-outs use it is decided by the policy of
:mod:`bvtheory.rollout`, not here (speed: benchmarks/README.md).

**What differs from the CasADi path, and what does not.** The arithmetic is the same IEEE
arithmetic, operation for operation and in the same order (no -ffast-math: no reassociation, no
contraction into FMA, no reciprocal approximations, NaN and inf kept: no -ffinite-math-only).
Only the elementary functions come from libmvec (exp, sin and cos; tanh, log or erf where a
connection uses them), accurate to 4 ulp instead of glibc's < 1 ulp, so trajectories differ
from the CasADi path by rounding grown by the dynamics (tested below 1e-9; the measured size is
``max_abs_pose_diff_simd_vs_casadi`` of ``benchmarks/results.json``). Compiled with the
library's own flags the same kernel reproduces the CasADi path bit for bit (tested), so the
translation itself is exact. Every state runs in the same vector code (blocks are padded), so a
batch equals its states one by one, bit for bit.

The kernels are built with ``-march=native``, so the disk cache key includes the host CPU
(:func:`bvtheory.compiled.host_cpu`), and results may differ between CPUs by rounding (AVX2 and
AVX-512 variants of libmvec). Only x86-64 Linux with glibc's libmvec runs them
(:func:`simd_available`). An instruction without a translation, or a failed compilation (no
libmvec, say), makes :func:`simd_rollout` return None, and the roll-out layer takes the CasADi
path.
"""

from __future__ import annotations

import ctypes
import functools
import math
from pathlib import Path
from typing import Any

import numpy as np

from . import compiled
from .threads import thread_count

#: Poses per vector block (a multiple of the AVX-512 width of 8 doubles).
LANES = 16
#: Flags of the SIMD kernels: -D__FAST_MATH__ makes glibc's math.h declare the libmvec vector
#: variants (it changes nothing else in glibc 2.36's headers; the compiler's own fast-math
#: options stay off); -fno-trapping-math allows if-conversion of selects; -fno-builtin-sin/cos stop
#: gcc merging sin and cos into sincos, which has no vector variant (the kernel declares them
#: ``const`` again, without which gcc cannot if-convert a loop that calls them);
#: -mprefer-vector-width=512 uses AVX-512 where -march=native has it (11 against 15 ns per step);
#: -fno-tree-sink keeps gcc 12 from sinking work into the branches of a select, which left the
#: reward 3 step un-if-convertible ("control flow in loop"; it costs nothing measurable elsewhere).
#: Not -ffast-math: no reassociation, no reciprocal approximations, NaN and inf as IEEE says.
SIMD_FLAGS = ("-O3", "-fno-math-errno", "-fPIC", "-shared", "-march=native", "-mprefer-vector-width=512",
              "-fopenmp-simd", "-D__FAST_MATH__", "-fno-trapping-math", "-fno-builtin-sin", "-fno-builtin-cos",
              "-fno-tree-sink", "-ffp-contract=off")
#: Libraries of the SIMD kernels.
SIMD_LIBS = ("-lmvec", "-lm")

_BINARY = {"ADD": "({0}+{1})", "SUB": "({0}-{1})", "MUL": "({0}*{1})", "DIV": "({0}/{1})", "FMIN": "fmin({0},{1})",
           "FMAX": "fmax({0},{1})", "LT": "(double)({0}<{1})", "LE": "(double)({0}<={1})", "EQ": "(double)({0}=={1})",
           "NE": "(double)({0}!={1})", "ATAN2": "atan2({0},{1})", "IF_ELSE_ZERO": "({0}!=0?{1}:0.0)",
           "CONSTPOW": "pow({0},{1})", "POW": "pow({0},{1})", "AND": "(double)({0}!=0&&{1}!=0)",
           "OR": "(double)({0}!=0||{1}!=0)"}
_UNARY = {"NEG": "(-{0})", "EXP": "exp({0})", "SIN": "sin({0})", "COS": "cos({0})", "SQ": "({0}*{0})",
          "SQRT": "sqrt({0})", "INV": "(1.0/{0})", "NOT": "(double)({0}==0)", "FABS": "fabs({0})", "ERF": "erf({0})",
          "LOG": "log({0})", "TWICE": "(2.0*{0})", "TAN": "tan({0})", "ATAN": "atan({0})", "TANH": "tanh({0})"}


@functools.lru_cache(maxsize=1)
def simd_available() -> bool:
    """True on x86-64 Linux with glibc's vector math library (libmvec), which :data:`SIMD_FLAGS`
    and :data:`SIMD_LIBS` are written for. Elsewhere the CasADi path is used without trying
    (and without a warning per structure)."""
    import ctypes.util
    import platform
    import sys

    return (platform.machine() in ("x86_64", "AMD64") and sys.platform.startswith("linux")
            and ctypes.util.find_library("mvec") is not None)


def kernel_source(step: Any, name: str, lanes: int = LANES, final_only: bool = False) -> str:
    """C source of ``name(x0[m_pad*S], p, u, traj, start, stop, n)`` rolling blocks
    ``start..stop-1`` of ``lanes`` states for n steps, from the SX instructions of
    ``step(x[S], p) -> x'`` or ``step(x[S], p, u[U]) -> x'`` with a per-step input u (the noise
    increments of Euler-Maruyama). S = ``step.nnz_in(0)``: 3 for a pose.

    Layouts: states x0 pose-major (m_pad, S); u block-major (n_blocks, n, U, lanes), NULL
    without a third input; ``traj`` (m_pad, n+1, S) with the start state, or (m_pad, S), the
    final state, with ``final_only``.

    Raises
    ------
    ValueError
        If ``step`` holds an instruction without a translation, or has more than three inputs.
    """
    import casadi as ca

    if step.n_in() not in (2, 3):
        raise ValueError(f"a SIMD step takes (x, p) or (x, p, u), {step.name()!r} has {step.n_in()} inputs")
    if step.n_out() != 1 or step.nnz_out(0) != step.nnz_in(0):
        raise ValueError(f"a SIMD step returns the next state (one output of {step.nnz_in(0)} numbers); "
                         f"{step.name()!r} has {step.n_out()} outputs")
    keys = [*_BINARY, *_UNARY, "INPUT", "OUTPUT", "CONST"]
    names = {getattr(ca, f"OP_{k}"): k for k in keys if hasattr(ca, f"OP_{k}")}
    sources = ("z[{j}*P+i]", "p[{j}]", "uk[{j}*P+i]")
    body = []
    n_work = 0
    for k in range(step.n_instructions()):
        op = names.get(step.instruction_id(k))
        out, ins = step.instruction_output(k), step.instruction_input(k)
        n_work = max([n_work, *(o + 1 for o in out)])
        if op == "INPUT":
            body.append(f"a{out[0]} = {sources[ins[0]].format(j=ins[1])};")
        elif op == "OUTPUT":
            body.append(f"nz[{out[1]}*P+i] = a{ins[0]};")
        elif op == "CONST":
            c = step.instruction_constant(k)   # NaN (a table outside its range) and inf need C's macros
            body.append(f"a{out[0]} = {c!r};" if math.isfinite(c) else
                        f"a{out[0]} = {'NAN' if math.isnan(c) else ('INFINITY' if c > 0 else '-INFINITY')};")
        elif op in _BINARY:
            body.append(f"a{out[0]} = " + _BINARY[op].format(f"a{ins[0]}", f"a{ins[1]}") + ";")
        elif op in _UNARY:
            body.append(f"a{out[0]} = " + _UNARY[op].format(f"a{ins[0]}") + ";")
        else:
            raise ValueError(f"instruction {step.instruction_id(k)} of {step.name()!r} has no SIMD translation")
    decl = "double " + ", ".join(f"a{j}" for j in range(n_work)) + ";"
    nl = "\n        "
    S = step.nnz_in(0)
    U = step.nnz_in(2) if step.n_in() == 3 else 0
    rows = "1" if final_only else "(n+1)"
    first = "" if final_only else "out[i*(n+1)*S+j] = z0[i*S+j];"
    loop = "for (int i = 0; i < P; i++) for (int j = 0; j < S; j++) "
    save_step = "" if final_only else loop + "out[(i*(n+1)+k+1)*S+j] = z[j*P+i];"
    save_final = loop + "out[i*S+j] = z[j*P+i];" if final_only else ""
    per_step = f"const double* uk = u + (b*n + k)*{U}*P;" if U else ""
    return f"""#include <math.h>
/* declared const again: -fno-builtin-sin/cos drop the attribute, and gcc then cannot
   if-convert (and so vectorise) a loop that calls them */
extern double sin(double) __attribute__((const));
extern double cos(double) __attribute__((const));
#define P {lanes}
#define S {S}
void {name}(const double* poses, const double* p, const double* u, double* traj, long start, long stop, long n) {{
  double z[S*P], nz[S*P];
  (void)u;
  for (long b = start; b < stop; ++b) {{
    const double* z0 = poses + b*P*S;
    double* out = traj + b*P*{rows}*S;
    for (int i = 0; i < P; i++) for (int j = 0; j < S; j++) {{ z[j*P+i] = z0[i*S+j]; {first} }}
    for (long k = 0; k < n; k++) {{
      {per_step}
      #pragma omp simd
      for (int i = 0; i < P; i++) {{
        {decl}
        {nl.join(body)}
      }}
      for (int j = 0; j < S*P; j++) z[j] = nz[j];
      {save_step}
    }}
    {save_final}
  }}
}}
"""


class SimdRollout:
    """The compiled SIMD roll-out of one step function: ``(x0 (m, S), params, n) -> (m, n+1, S)``
    (or the final states (m, S) when built with ``final_only``)."""

    def __init__(self, path: Path, name: str, n_state: int = 3, final_only: bool = False, n_input: int = 0,
                 n_params: int | None = None):
        self._lib = ctypes.CDLL(str(path))
        self._fn = getattr(self._lib, name)
        self._fn.restype = None
        self.n_state, self.final_only, self.n_input, self.n_params = n_state, final_only, n_input, n_params

    def __call__(self, poses0: np.ndarray, params: np.ndarray, n_steps: int, inputs: np.ndarray | None = None,
                 n_threads: int | None = None) -> np.ndarray:
        """Roll ``poses0`` (m, S) for ``n_steps``; ``inputs`` (m, n_steps, U) are the per-step
        inputs of a three-input step (required exactly then)."""
        if poses0.ndim != 2 or poses0.shape[1] != self.n_state:
            raise ValueError(f"`poses0` must have shape (m, {self.n_state}), got {poses0.shape}")
        if self.n_params is not None and np.size(params) != self.n_params:
            raise ValueError(f"`params` must have {self.n_params} numbers, got {np.size(params)}")
        m = poses0.shape[0]
        n_blocks = -(-m // LANES)
        pad = n_blocks * LANES - m
        P = np.ascontiguousarray(np.concatenate([poses0, np.repeat(poses0[:1], pad, axis=0)]) if pad else poses0,
                                 dtype=float)
        par = np.ascontiguousarray(params, dtype=float)
        dp = ctypes.POINTER(ctypes.c_double)
        if (inputs is None) != (self.n_input == 0):
            raise ValueError(f"this kernel takes {self.n_input} per-step inputs; got "
                             f"{'none' if inputs is None else 'some'}")
        u_ptr = None
        if inputs is not None:
            if inputs.shape != (m, n_steps, self.n_input):
                raise ValueError(f"`inputs` must have shape {(m, n_steps, self.n_input)}, got {inputs.shape}")
            u = np.concatenate([inputs, np.zeros((pad, n_steps, self.n_input))]) if pad else inputs
            # (m_pad, n, U) -> (blocks, n, U, LANES): each step of a block reads one contiguous tile
            u = np.ascontiguousarray(u.reshape(n_blocks, LANES, n_steps, self.n_input).transpose(0, 2, 3, 1),
                                     dtype=float)
            u_ptr = u.ctypes.data_as(dp)
        shape = (n_blocks * LANES, self.n_state) if self.final_only else (n_blocks * LANES, n_steps + 1, self.n_state)
        traj = np.empty(shape)
        args = (P.ctypes.data_as(dp), par.ctypes.data_as(dp), u_ptr, traj.ctypes.data_as(dp))

        def run(start: int, stop: int) -> None:
            self._fn(*args, ctypes.c_long(start), ctypes.c_long(stop), ctypes.c_long(n_steps))

        threads = thread_count() if n_threads is None else n_threads
        parts = max(1, min(threads, n_blocks))
        cuts = [round(n_blocks * i / parts) for i in range(parts + 1)]
        if parts == 1:
            run(0, n_blocks)
        else:
            for fu in [compiled.thread_pool().submit(run, cuts[i], cuts[i + 1]) for i in range(parts)]:
                fu.result()
        return traj[:m].copy() if pad else traj      # a copy frees the padding (up to 15 poses)


def simd_rollout(step: Any, final_only: bool = False) -> SimdRollout | None:
    """Compile (or load from the disk cache) the SIMD roll-out of ``step``; None if it has an
    instruction without a translation or compilation fails (the caller then takes the CasADi
    path; a failed compilation warns once, as every compilation in :mod:`bvtheory.compiled`)."""
    name = f"bv_simd_{step.name()}{'_final' if final_only else ''}"
    try:
        source = kernel_source(step, name, final_only=final_only)
    except ValueError:
        return None
    path = compiled.shared_object_of_source(name, source, SIMD_FLAGS, SIMD_LIBS,
                                            fallback="using the CasADi path instead (BVTHEORY_SIMD=0 silences this)")
    if path is None:
        return None
    try:
        return SimdRollout(path, name, step.nnz_in(0), final_only, step.nnz_in(2) if step.n_in() == 3 else 0,
                           step.nnz_in(1))
    except OSError:
        return None
