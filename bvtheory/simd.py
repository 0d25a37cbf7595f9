"""The SIMD backend of the roll-out layer: a step translated into a vectorised C kernel.

A fixed step (a :class:`~bvtheory.steps.Step`'s CasADi SX function, itself generated from the
symbolic model) is translated instruction by instruction into a C kernel in structure-of-arrays
form: one loop over a block of :data:`LANES` states per step, which gcc vectorises (the values
of the parameters alone, such as the monotone family's softplus of its coefficients, are
computed once per call, before the loops). The kernel
takes any horizon, an optional per-step input (the noise increments of Euler-Maruyama) and
writes either the whole trajectory or only the final states. Which roll-outs use it is decided
by the policy of :mod:`bvtheory.rollout`, not here (speed: benchmarks/README.md).

**The same bits on every CPU.** Every instruction of the step becomes the same IEEE operation
in the same order (no -ffast-math: no reassociation, no reciprocal approximations, NaN and inf
kept; -ffp-contract=off: no fused multiply-add), and every elementary function is ours
(:mod:`bvtheory.elementary`: exp, log, log1p, sin, cos, tan, atan, atan2, tanh, erf in
``bvtheory/elementary.h``, a fixed sequence of IEEE operations each, no libm, no libmvec). So a
lane computes the same bits whatever the vector width (2, 4 or 8 doubles) and the instruction
set (SSE4.2, AVX2, AVX-512) the kernel was built for: a roll-out, and everything learned from
roll-outs, is a function of its inputs, not of the machine (tested: x86-64-v2 and native builds,
128- and 256-bit vectors, bit for bit). The kernels are built with ``-march=native`` for speed
(:data:`ENV_ARCH` names another target, for instance ``x86-64-v2``); the disk cache key holds
the flags and, for a native build, the host CPU. Every state runs in the same vector code
(blocks are padded), so a batch equals its states one by one, bit for bit.

**What differs from the CasADi path.** Only the elementary functions: the CasADi path calls the
system's libm (glibc: correctly rounded in most cases, with FMA variants chosen per CPU), ours are
within a few ulp (benchmarks/elementary.json), so trajectories differ from the CasADi path by
rounding grown by the dynamics (tested below 1e-9; the measured size is
``max_abs_pose_diff_simd_vs_casadi`` of ``benchmarks/results.json``). Compiled with the library's
own flags and libm (``math="libm"``) the same kernel reproduces the CasADi path bit for bit
(tested), so the translation itself is exact. ``math="libmvec"`` builds the kernels as they were
before they were portable (glibc's vector math library, whose AVX2 and AVX-512 variants round
differently); only the roll-out benchmark uses it, to measure the cost of portability.

Only x86-64 Linux runs them (:func:`simd_available`). An instruction without a translation (asin,
acos, sinh, cosh, a power other than an integer or half-integer one, ...), or a failed
compilation, makes :func:`simd_rollout` return None, and the roll-out layer takes the CasADi path.
"""

from __future__ import annotations

import ctypes
import functools
import math
import os
from pathlib import Path
from typing import Any

import numpy as np

from . import compiled, elementary
from .threads import thread_count

#: Poses per vector block (a multiple of the AVX-512 width of 8 doubles).
LANES = 16
#: The flags every SIMD kernel is built with: -fno-trapping-math allows if-conversion of selects
#: (the elementary functions are branch-free, so a loop calling them vectorises); -fno-tree-sink
#: keeps gcc 12 from sinking work into the branches of a select, which left the reward 3 step
#: un-if-convertible ("control flow in loop"; it costs nothing measurable elsewhere);
#: -ffp-contract=off: no FMA. Not -ffast-math: no reassociation, no reciprocal approximations,
#: no flush of subnormals, NaN and inf as IEEE says. The target (-march) is added by
#: :func:`arch_flags`.
SIMD_FLAGS = ("-O3", "-fno-math-errno", "-fPIC", "-shared", "-fopenmp-simd", "-fno-trapping-math",
              "-fno-tree-sink", "-ffp-contract=off")
#: Libraries of the SIMD kernels (none but libm's sqrt and fabs, which gcc inlines).
SIMD_LIBS = ("-lm",)
#: Environment variable naming the instruction set of the kernels (gcc's -march): "native"
#: (the default: this CPU, with 512-bit vectors where it has AVX-512) or a target such as
#: "x86-64-v2" (SSE4.2, 2 doubles per vector), "x86-64-v3" (AVX2 and FMA), "x86-64-v4" (AVX-512).
#: The results are the same bit for bit; only the speed differs.
ENV_ARCH = "BVTHEORY_SIMD_ARCH"
#: The elementary functions a kernel can use: "portable" (ours, the default), "libmvec" (glibc's
#: vector math library; for the benchmark) or "libm" (the library's own CFLAGS and libm: the
#: CasADi path's arithmetic, for the test that the translation is exact).
FUNCTIONS = ("portable", "libmvec", "libm")
#: Flags of the libmvec build (as the kernels were built before they were portable):
#: -D__FAST_MATH__ makes glibc's math.h declare the vector variants (it changes nothing else in
#: glibc 2.36's headers), -fno-builtin-sin/cos stop gcc merging sin and cos into sincos, which
#: has no vector variant.
LIBMVEC_FLAGS = ("-D__FAST_MATH__", "-fno-builtin-sin", "-fno-builtin-cos")
#: The largest |n| of a half-integer power x^(n + 1/2) translated as x^n sqrt(x) (CasADi itself
#: writes integer powers as products).
MAX_HALF_POWER = 8

_BINARY = {"ADD": "({0}+{1})", "SUB": "({0}-{1})", "MUL": "({0}*{1})", "DIV": "({0}/{1})", "FMIN": "fmin({0},{1})",
           "FMAX": "fmax({0},{1})", "LT": "(double)({0}<{1})", "LE": "(double)({0}<={1})", "EQ": "(double)({0}=={1})",
           "NE": "(double)({0}!={1})", "IF_ELSE_ZERO": "({0}!=0?{1}:0.0)",
           "AND": "(double)({0}!=0&&{1}!=0)", "OR": "(double)({0}!=0||{1}!=0)"}
_UNARY = {"NEG": "(-{0})", "SQ": "({0}*{0})", "SQRT": "sqrt({0})", "INV": "(1.0/{0})", "NOT": "(double)({0}==0)",
          "FABS": "fabs({0})", "TWICE": "(2.0*{0})"}
#: The elementary functions (CasADi operation -> name in bvtheory.elementary.FUNCTIONS and libm):
#: bv_<name> in a portable kernel, libm's (or libmvec's) <name> otherwise.
_ELEMENTARY = {"EXP": "exp", "SIN": "sin", "COS": "cos", "TAN": "tan", "ATAN": "atan", "TANH": "tanh", "LOG": "log",
               "LOG1P": "log1p", "ERF": "erf", "ATAN2": "atan2"}
#: The functions with a fast form for the vector loop (bvtheory.elementary.TRIG_FAST).
_TRIG = ("sin", "cos", "tan")


def arch_flags(arch: str | None = None) -> tuple[str, ...]:
    """The target flags: ``-march=ARCH`` with ARCH = ``arch``, else ``$BVTHEORY_SIMD_ARCH``, else
    "native" (which adds ``-mprefer-vector-width=512``: 512-bit vectors where the CPU has AVX-512,
    11 against 15 ns per step there)."""
    a = arch if arch is not None else (os.environ.get(ENV_ARCH) or "native").strip()
    if not a or any(c.isspace() for c in a) or a.startswith("-"):
        raise ValueError(f"${ENV_ARCH} must name a gcc -march target (native, x86-64-v2, x86-64-v3, ...), "
                         f"got {a!r}")
    return (f"-march={a}",) + (("-mprefer-vector-width=512",) if a == "native" else ())


def _check_functions(functions: str) -> str:
    if functions not in FUNCTIONS:
        raise ValueError(f"`functions` must be one of {list(FUNCTIONS)}, got {functions!r}")
    return functions


def simd_flags(functions: str = "portable", arch: str | None = None) -> tuple[str, ...]:
    """All compiler flags of a kernel with the elementary functions ``functions`` (see
    :data:`FUNCTIONS`; "libm" means the library's own :data:`bvtheory.compiled.CFLAGS`)."""
    if _check_functions(functions) == "libm":
        return compiled.CFLAGS
    return SIMD_FLAGS + arch_flags(arch) + (LIBMVEC_FLAGS if functions == "libmvec" else ())


def simd_libs(functions: str = "portable") -> tuple[str, ...]:
    """The libraries a kernel with the elementary functions ``functions`` links."""
    return ("-lmvec", "-lm") if _check_functions(functions) == "libmvec" else SIMD_LIBS


@functools.lru_cache(maxsize=1)
def simd_available() -> bool:
    """True on x86-64 Linux, which :data:`SIMD_FLAGS` and :func:`arch_flags` are written for.
    Elsewhere the CasADi path is used without trying (and without a warning per structure)."""
    import platform
    import sys

    return platform.machine() in ("x86_64", "AMD64") and sys.platform.startswith("linux")


def _half_power(base: str, e: float) -> str | None:
    """C for base^e with e = n + 1/2, |n| <= MAX_HALF_POWER: x^n sqrt(x) (x^-n: the reciprocal of
    x^|n| sqrt(x)), the integer power as a product chain; None for any other exponent."""
    n2 = 2.0 * e
    if not math.isfinite(e) or n2 != int(n2) or int(n2) % 2 == 0 or abs(e) > MAX_HALF_POWER + 0.5:
        return None
    m = int(abs(e) - 0.5)

    def chain(k: int) -> str:
        if k == 1:
            return base
        half = chain(k // 2)
        sq = f"({half}*{half})"
        return sq if k % 2 == 0 else f"({sq}*{base})"

    pos = f"sqrt({base})" if m == 0 else f"({chain(m)}*sqrt({base}))"
    return pos if e > 0 else f"(1.0/{pos})"


def _prelude(functions: str) -> str:
    if functions == "portable":
        return "#include <math.h>\n" + elementary.header()
    if functions == "libmvec":
        return """#include <math.h>
/* declared const again: -fno-builtin-sin/cos drop the attribute, and gcc then cannot
   if-convert (and so vectorise) a loop that calls them */
extern double sin(double) __attribute__((const));
extern double cos(double) __attribute__((const));
"""
    return "#include <math.h>\n"


def kernel_source(step: Any, name: str, lanes: int = LANES, final_only: bool = False,
                  functions: str = "portable") -> str:
    """C source of ``name(x0[m_pad*S], p, u, traj, start, stop, n)`` rolling blocks
    ``start..stop-1`` of ``lanes`` states for n steps, from the SX instructions of
    ``step(x[S], p) -> x'`` or ``step(x[S], p, u[U]) -> x'`` with a per-step input u (the noise
    increments of Euler-Maruyama). S = ``step.nnz_in(0)``: 3 for a pose. ``functions`` names the
    elementary functions (:data:`FUNCTIONS`: ours by default).

    Layouts: states x0 pose-major (m_pad, S); u block-major (n_blocks, n, U, lanes), NULL
    without a third input; ``traj`` (m_pad, n+1, S) with the start state, or (m_pad, S), the
    final state, with ``final_only``.

    Raises
    ------
    ValueError
        If ``step`` holds an instruction without a translation, or has more than three inputs.
    """
    import casadi as ca

    _check_functions(functions)
    if step.n_in() not in (2, 3):
        raise ValueError(f"a SIMD step takes (x, p) or (x, p, u), {step.name()!r} has {step.n_in()} inputs")
    if step.n_out() != 1 or step.nnz_out(0) != step.nnz_in(0):
        raise ValueError(f"a SIMD step returns the next state (one output of {step.nnz_in(0)} numbers); "
                         f"{step.name()!r} has {step.n_out()} outputs")
    keys = [*_BINARY, *_UNARY, *_ELEMENTARY, "INPUT", "OUTPUT", "CONST", "CONSTPOW", "POW"]
    names = {getattr(ca, f"OP_{k}"): k for k in keys if hasattr(ca, f"OP_{k}")}
    sources = ("z[{j}*P+i]", "p[{j}]", "uk[{j}*P+i]")
    # Every value gets its own name v<k> (instruction k's output; CasADi reuses its work slots).
    # Values of the parameters and constants alone are computed once per call, before the loops
    # (`pre`, scalar: the same operations, so the same bits): less work, and gcc does not
    # vectorise a loop in which such a value goes through exp's integer operations.
    cur: dict[int, str] = {}                  # work slot -> the name of the value it holds now
    invariant: set[str] = set()
    constants: dict[str, float] = {}
    pre: list[str] = []
    body: list[str] = []
    scalar: dict[int, str] = {}               # statements of the scalar re-run that differ from the vector loop's
    variant: list[str] = []
    trig = False
    for k in range(step.n_instructions()):
        op = names.get(step.instruction_id(k))
        out, ins = step.instruction_output(k), step.instruction_input(k)
        v = f"v{k}"
        if op == "OUTPUT":
            body.append(f"nz[{out[1]}*P+i] = {cur[ins[0]]};")
            continue
        if op == "INPUT":
            expr, inv = sources[ins[0]].format(j=ins[1]), ins[0] == 1
        elif op == "CONST":
            c = step.instruction_constant(k)   # NaN (a table outside its range) and inf need C's macros
            constants[v] = c
            expr, inv = (repr(c) if math.isfinite(c) else ("NAN" if math.isnan(c) else
                                                           ("INFINITY" if c > 0 else "-INFINITY"))), True
        else:
            if op in ("CONSTPOW", "POW"):
                arity = 2
            elif op in _ELEMENTARY:
                arity = elementary.FUNCTIONS[_ELEMENTARY[op]][1]
            elif op in _BINARY:
                arity = 2
            elif op in _UNARY:
                arity = 1
            else:
                raise ValueError(f"instruction {step.instruction_id(k)} of {step.name()!r} has no SIMD translation")
            args = [cur[j] for j in ins[:arity]]
            inv = all(a in invariant for a in args)
            if op in ("CONSTPOW", "POW"):
                e = constants.get(args[1])
                power = None if e is None else _half_power(args[0], e)
                if power is None:
                    raise ValueError(f"instruction {step.instruction_id(k)} of {step.name()!r} (a power with "
                                     f"exponent {e!r}) has no SIMD translation")
                expr = power
            elif op in _ELEMENTARY:
                fn = _ELEMENTARY[op]
                call = ",".join(args)
                if functions != "portable":
                    expr = f"{fn}({call})"
                elif inv:                      # scalar, once: the full forms (out of line)
                    expr = f"{elementary.FUNCTIONS[fn][0]}{'' if fn in _TRIG else '_call'}({call})"
                elif fn in _TRIG:              # the fast form; a lane beyond its range is redone below
                    trig = True
                    body.append(f"{v} = {elementary.FUNCTIONS[fn + '_fast'][0]}({call}); "
                                f"big = bv_fabs({call}) >= BV_TRIG_FAST ? 1.0 : big;")
                    scalar[len(body) - 1] = f"{v} = {elementary.FUNCTIONS[fn][0]}({call});"
                    variant.append(v)
                    cur[out[0]] = v
                    continue
                else:
                    expr = f"{elementary.FUNCTIONS[fn][0]}({call})"
                    scalar[len(body)] = f"{v} = {elementary.FUNCTIONS[fn][0]}_call({call});"
            elif op in _BINARY:
                expr = _BINARY[op].format(*args)
            else:
                expr = _UNARY[op].format(*args)
        if inv:
            pre.append(f"const double {v} = {expr};")
            invariant.add(v)
        else:
            body.append(f"{v} = {expr};")
            variant.append(v)
        cur[out[0]] = v
    decl = ("double " + ", ".join(variant) + ";") if variant else ""
    nl = "\n        "
    nl2 = "\n  "
    S = step.nnz_in(0)
    U = step.nnz_in(2) if step.n_in() == 3 else 0
    rows = "1" if final_only else "(n+1)"
    first = "" if final_only else "out[i*(n+1)*S+j] = z0[i*S+j];"
    loop = "for (int i = 0; i < P; i++) for (int j = 0; j < S; j++) "
    save_step = "" if final_only else loop + "out[(i*(n+1)+k+1)*S+j] = z[j*P+i];"
    save_final = loop + "out[i*S+j] = z[j*P+i];" if final_only else ""
    per_step = f"const double* uk = u + (b*n + k)*{U}*P;" if U else ""
    flag_decl, flag_init, flag_save, redo = "", "", "", ""
    if trig:   # lanes with a sin/cos/tan argument beyond the fast forms' range: the step again, in full
        flag_decl, flag_init, flag_save = "double big_[P];", "double big = 0.0;", "big_[i] = big;"
        again = nl.join(scalar.get(j, st) for j, st in enumerate(body))
        redo = f"""{{ double any = 0.0;
        for (int i = 0; i < P; i++) any += big_[i];
        if (any != 0.0) for (int i = 0; i < P; i++) if (big_[i] != 0.0) {{
        {decl}
        {again}
        }} }}"""
    return f"""{_prelude(functions)}
#define P {lanes}
#define S {S}
void {name}(const double* poses, const double* p, const double* u, double* traj, long start, long stop, long n) {{
  double z[S*P], nz[S*P];
  {flag_decl}
  (void)u;
  {nl2.join(pre)}
  for (long b = start; b < stop; ++b) {{
    const double* z0 = poses + b*P*S;
    double* out = traj + b*P*{rows}*S;
    for (int i = 0; i < P; i++) for (int j = 0; j < S; j++) {{ z[j*P+i] = z0[i*S+j]; {first} }}
    for (long k = 0; k < n; k++) {{
      {per_step}
      #pragma omp simd
      for (int i = 0; i < P; i++) {{
        {decl}
        {flag_init}
        {nl.join(body)}
        {flag_save}
      }}
      {redo}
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


def simd_rollout(step: Any, final_only: bool = False, functions: str = "portable",
                 arch: str | None = None) -> SimdRollout | None:
    """Compile (or load from the disk cache) the SIMD roll-out of ``step``, for the target
    ``arch`` (default :func:`arch_flags`'s) with the elementary functions ``functions`` (default
    ours); None if it has an instruction without a translation or compilation fails (the caller
    then takes the CasADi path; a failed compilation warns once, as every compilation in
    :mod:`bvtheory.compiled`)."""
    name = f"bv_simd_{step.name()}{'_final' if final_only else ''}"
    try:
        source = kernel_source(step, name, final_only=final_only, functions=functions)
    except ValueError:
        return None
    path = compiled.shared_object_of_source(name, source, simd_flags(functions, arch), simd_libs(functions),
                                            fallback="using the CasADi path instead (BVTHEORY_SIMD=0 silences this)")
    if path is None:
        return None
    try:
        return SimdRollout(path, name, step.nnz_in(0), final_only, step.nnz_in(2) if step.n_in() == 3 else 0,
                           step.nnz_in(1))
    except OSError:
        return None


def evaluate(name: str, *args: Any, functions: str = "portable", arch: str | None = None,
             extra_flags: tuple[str, ...] = ()) -> np.ndarray:
    """Elementary function ``name`` (:data:`bvtheory.elementary.FUNCTIONS`) of the arrays
    ``args`` (broadcast together), computed as a kernel computes it: compiled with the kernels'
    flags for ``arch`` (plus ``extra_flags``, such as ``-mprefer-vector-width=128`` or
    ``-fno-tree-vectorize``), in a vectorised loop. For the tests and the accuracy benchmark.

    Raises
    ------
    ValueError
        For an unknown function or the wrong number of arguments.
    RuntimeError
        When there is no C compiler or compilation fails.
    """
    if name not in elementary.FUNCTIONS:
        raise ValueError(f"`name` must be one of {sorted(elementary.FUNCTIONS)}, got {name!r}")
    c_name, arity = elementary.FUNCTIONS[name] if functions == "portable" else (name, elementary.FUNCTIONS[name][1])
    if len(args) != arity:
        raise ValueError(f"{name} takes {arity} argument(s), got {len(args)}")
    arrays = [np.ascontiguousarray(a, dtype=float) for a in np.broadcast_arrays(*(np.asarray(a, float) for a in args))]
    params = ", ".join(f"const double* x{j}" for j in range(arity))
    call = ", ".join(f"x{j}[i]" for j in range(arity))
    fn = f"bv_eval_{name}"
    source = (_prelude(functions) + f"\nvoid {fn}(long n, {params}, double* y) {{\n"
              f"  #pragma omp simd\n  for (long i = 0; i < n; i++) y[i] = {c_name}({call});\n}}\n")
    path = compiled.shared_object_of_source(fn, source, simd_flags(functions, arch) + tuple(extra_flags),
                                            simd_libs(functions), fallback="cannot evaluate it")
    if path is None:
        raise RuntimeError(f"compiling {fn!r} failed (no C compiler?)")
    lib = ctypes.CDLL(str(path))
    dp = ctypes.POINTER(ctypes.c_double)
    out = np.empty(arrays[0].shape)
    getattr(lib, fn)(ctypes.c_long(out.size), *(a.ctypes.data_as(dp) for a in arrays), out.ctypes.data_as(dp))
    return out
