"""Opt-in SIMD roll-outs: ``BVTHEORY_SIMD=1`` (off by default).

The fast Euler/RK4 step (:func:`bvtheory.integrate.fast_step_function`, one pose, itself
generated from the symbolic model) is translated instruction by instruction from its CasADi SX
algorithm into a C kernel in structure-of-arrays form: one loop over a block of :data:`LANES`
poses per step, which gcc vectorises with glibc's vector math library (libmvec) under
:data:`SIMD_FLAGS`. On this machine's AVX-512 cores that is about 23 ns of CPU per vehicle-step
against 84 ns for the default compiled chunks and 115 ns for a vectorised NumPy Euler
(measured by the SIMD rows of ``python -m benchmarks.run``).

**Why it is not the default.** libmvec's exp, sin and cos are accurate to 4 ulp instead of
glibc's < 1 ulp, and ``-ffinite-math-only`` (needed for fmin/fmax to vectorise) lets the
compiler assume no NaN or inf inside the kernel. The trajectories then differ from the default
path by rounding, about 2e-12 after 400 steps of the benchmark problem (tested below 1e-9, the
issue's bound), so the equalities the default path guarantees do not hold: the plain path to
1e-12, and ``bv.simulate`` with sigma = 0 noise bit for bit. Within the SIMD path every pose runs
in the same vector code (blocks are padded), so a batch still equals its poses one by one, bit
for bit. Non-finite values still propagate through the arithmetic and are reported by
:func:`bvtheory.simulate` as usual.

The learner's return (:mod:`learn.returns`) has the same opt-in; there gcc 12 does not
vectorise the loop (the reward's switch on v > 0 leaves "control flow in loop"), so it runs as
scalar structure-of-arrays code, about 1.4x the default return (``benchmarks/results.json``).

Any instruction the translator does not know, or a failed compilation, falls back to the
default path.
"""

from __future__ import annotations

import ctypes
import os
from pathlib import Path
from typing import Any

import numpy as np

from . import compiled

#: Environment switch.
ENV_SIMD = "BVTHEORY_SIMD"
#: Poses per vector block (a multiple of the AVX-512 width of 8 doubles).
LANES = 16
#: Flags of the SIMD kernels: -D__FAST_MATH__ makes glibc's math.h declare the libmvec vector
#: variants; -ffinite-math-only lets fmin/fmax vectorise; -fno-trapping-math allows if-conversion;
#: -fno-builtin-sin/cos stop gcc merging sin and cos into sincos, which has no vector variant.
#: Not -ffast-math: no reassociation, no reciprocal approximations.
SIMD_FLAGS = ("-O3", "-fno-math-errno", "-fPIC", "-shared", "-march=native", "-fopenmp-simd", "-D__FAST_MATH__",
              "-ffinite-math-only", "-fno-trapping-math", "-fno-builtin-sin", "-fno-builtin-cos",
              "-ffp-contract=off")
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


def simd_enabled() -> bool:
    """True when ``BVTHEORY_SIMD`` is 1/true/yes/on (and JIT is not switched off)."""
    on = os.environ.get(ENV_SIMD, "0").strip().lower() in ("1", "true", "yes", "on")
    return on and compiled.jit_enabled()


def kernel_source(step: Any, name: str, lanes: int = LANES, final_only: bool = False) -> str:
    """C source of ``name(x0[m_pad*S], p, traj, start, stop, n)`` rolling blocks ``start..stop-1``
    of ``lanes`` states for n steps, from the SX instructions of ``step(x[S], p) -> x'`` (states
    and trajectory state-major: ``traj`` is (m_pad, n+1, S) with the start state, or (m_pad, S),
    the final state, with ``final_only``). S = ``step.nnz_in(0)``: 3 for a pose.

    Raises
    ------
    ValueError
        If ``step`` holds an instruction without a translation.
    """
    import casadi as ca

    keys = [*_BINARY, *_UNARY, "INPUT", "OUTPUT", "CONST"]
    names = {getattr(ca, f"OP_{k}"): k for k in keys if hasattr(ca, f"OP_{k}")}
    body = []
    n_work = 0
    for k in range(step.n_instructions()):
        op = names.get(step.instruction_id(k))
        out, ins = step.instruction_output(k), step.instruction_input(k)
        n_work = max([n_work, *(o + 1 for o in out)])
        if op == "INPUT":
            body.append(f"a{out[0]} = {f'z[{ins[1]}*P+i]' if ins[0] == 0 else f'p[{ins[1]}]'};")
        elif op == "OUTPUT":
            body.append(f"nz[{out[1]}*P+i] = a{ins[0]};")
        elif op == "CONST":
            body.append(f"a{out[0]} = {step.instruction_constant(k)!r};")
        elif op in _BINARY:
            body.append(f"a{out[0]} = " + _BINARY[op].format(f"a{ins[0]}", f"a{ins[1]}") + ";")
        elif op in _UNARY:
            body.append(f"a{out[0]} = " + _UNARY[op].format(f"a{ins[0]}") + ";")
        else:
            raise ValueError(f"instruction {step.instruction_id(k)} of {step.name()!r} has no SIMD translation")
    decl = "double " + ", ".join(f"a{j}" for j in range(n_work)) + ";"
    nl = "\n        "
    S = step.nnz_in(0)
    rows = "1" if final_only else "(n+1)"
    first = "" if final_only else "out[i*(n+1)*S+j] = z0[i*S+j];"
    loop = "for (int i = 0; i < P; i++) for (int j = 0; j < S; j++) "
    save_step = "" if final_only else loop + "out[(i*(n+1)+k+1)*S+j] = z[j*P+i];"
    save_final = loop + "out[i*S+j] = z[j*P+i];" if final_only else ""
    return f"""#include <math.h>
#define P {lanes}
#define S {S}
void {name}(const double* poses, const double* p, double* traj, long start, long stop, long n) {{
  double z[S*P], nz[S*P];
  for (long b = start; b < stop; ++b) {{
    const double* z0 = poses + b*P*S;
    double* out = traj + b*P*{rows}*S;
    for (int i = 0; i < P; i++) for (int j = 0; j < S; j++) {{ z[j*P+i] = z0[i*S+j]; {first} }}
    for (long k = 0; k < n; k++) {{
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

    def __init__(self, path: Path, name: str, n_state: int = 3, final_only: bool = False):
        self._lib = ctypes.CDLL(str(path))
        self._fn = getattr(self._lib, name)
        self._fn.restype = None
        self.n_state, self.final_only = n_state, final_only

    def __call__(self, poses0: np.ndarray, params: np.ndarray, n_steps: int,
                 n_threads: int | None = None) -> np.ndarray:
        m = poses0.shape[0]
        n_blocks = -(-m // LANES)
        pad = n_blocks * LANES - m
        P = np.ascontiguousarray(np.concatenate([poses0, np.repeat(poses0[:1], pad, axis=0)]) if pad else poses0,
                                 dtype=float)
        par = np.ascontiguousarray(params, dtype=float)
        shape = (n_blocks * LANES, self.n_state) if self.final_only else (n_blocks * LANES, n_steps + 1, self.n_state)
        traj = np.empty(shape)
        dp = ctypes.POINTER(ctypes.c_double)
        args = (P.ctypes.data_as(dp), par.ctypes.data_as(dp), traj.ctypes.data_as(dp))

        def run(start: int, stop: int) -> None:
            self._fn(*args, ctypes.c_long(start), ctypes.c_long(stop), ctypes.c_long(n_steps))

        threads = compiled.N_THREADS if n_threads is None else n_threads
        parts = max(1, min(threads, n_blocks))
        cuts = [round(n_blocks * i / parts) for i in range(parts + 1)]
        if parts == 1:
            run(0, n_blocks)
        else:
            for fu in [compiled._pool().submit(run, cuts[i], cuts[i + 1]) for i in range(parts)]:
                fu.result()
        return traj[:m]


def simd_rollout(step: Any, final_only: bool = False) -> SimdRollout | None:
    """Compile (or load from the disk cache) the SIMD roll-out of ``step``; None if it has an
    instruction without a translation or compilation fails."""
    name = f"bv_simd_{step.name()}{'_final' if final_only else ''}"
    try:
        source = kernel_source(step, name, final_only=final_only)
    except ValueError:
        return None
    path = compiled.shared_object_of_source(name, source, SIMD_FLAGS, SIMD_LIBS)
    if path is None:
        return None
    try:
        return SimdRollout(path, name, step.nnz_in(0), final_only)
    except OSError:
        return None
