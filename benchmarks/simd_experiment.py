"""Experiment (not used by bvtheory): how fast could a SIMD roll-out be, and what would it cost?

``python -m benchmarks.simd_experiment`` translates the SX instruction list of the fast Euler step
(:func:`bvtheory.integrate.fast_step_function`, one pose) into a C kernel in
structure-of-arrays form, one loop over a block of poses per step, and compiles it three ways:

* ``scalar``: the library's flags (IEEE, glibc's scalar exp/sin/cos): equal to ``bv.simulate``
  bit for bit;
* ``simd``: ``-march=native -fopenmp-simd -D__FAST_MATH__ -ffinite-math-only
  -fno-trapping-math -fno-builtin-sin -fno-builtin-cos``: gcc vectorises the loop with glibc's
  libmvec (exp, sin, cos within 4 ulp; -ffinite-math-only lets fmin/fmax vectorise; keeping sin
  and cos as builtins would merge them into sincos, which has no vector variant here);
* ``fast-math``: ``-march=native -fopenmp -ffast-math`` (reassociation allowed).

It prints the CPU time per vehicle-step and the largest pose difference from ``bv.simulate`` on
the benchmark problem, and writes ``benchmarks/simd_results.json``. The library does not use the
SIMD kernel: it would break the equalities the tests demand (poses equal to the plain path to
1e-12, the sigma = 0 noisy roll-out equal bit for bit); see the report in the results file.
"""

from __future__ import annotations

import ctypes
import json
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

import numpy as np

import bvtheory as bv
from bvtheory import compiled, integrate

from .run import DT, HERE, N_POSES, N_STEPS, poses, vehicle

#: Poses per SIMD block (a multiple of every vector width).
LANES = 64

_BINARY = {"ADD": "({0}+{1})", "SUB": "({0}-{1})", "MUL": "({0}*{1})", "DIV": "({0}/{1})", "FMIN": "fmin({0},{1})",
           "FMAX": "fmax({0},{1})", "LT": "(double)({0}<{1})", "LE": "(double)({0}<={1})", "EQ": "(double)({0}=={1})",
           "NE": "(double)({0}!={1})", "ATAN2": "atan2({0},{1})", "IF_ELSE_ZERO": "({0}!=0?{1}:0.0)",
           "CONSTPOW": "pow({0},{1})", "POW": "pow({0},{1})", "AND": "(double)({0}!=0&&{1}!=0)",
           "OR": "(double)({0}!=0||{1}!=0)"}
_UNARY = {"NEG": "(-{0})", "EXP": "exp({0})", "SIN": "sin({0})", "COS": "cos({0})", "SQ": "({0}*{0})",
          "SQRT": "sqrt({0})", "INV": "(1.0/{0})", "NOT": "(double)({0}==0)", "FABS": "fabs({0})", "ERF": "erf({0})",
          "LOG": "log({0})", "TWICE": "(2.0*{0})", "TAN": "tan({0})", "ATAN": "atan({0})", "TANH": "tanh({0})"}
VARIANTS = {
    "scalar": list(compiled.CFLAGS),
    "simd": ["-O3", "-fno-math-errno", "-fPIC", "-shared", "-march=native", "-fopenmp-simd", "-D__FAST_MATH__",
             "-ffinite-math-only", "-fno-trapping-math", "-fno-builtin-sin", "-fno-builtin-cos"],
    "fast-math": ["-O3", "-fPIC", "-shared", "-march=native", "-fopenmp", "-ffast-math", "-fno-builtin-sin",
                  "-fno-builtin-cos"],
}


def kernel_source(step: Any, lanes: int = LANES) -> str:
    """C source of ``roll(z0[3*lanes], p, traj[lanes*(n+1)*3], n)`` from the SX instructions of
    ``step(pose[3], p) -> pose'`` (structure of arrays inside, pose-major trajectory out)."""
    import casadi as ca

    names = {getattr(ca, f"OP_{k}"): k for k in list(_BINARY) + list(_UNARY) + ["INPUT", "OUTPUT", "CONST"]
             if hasattr(ca, f"OP_{k}")}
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
            raise ValueError(f"instruction {step.instruction_id(k)} has no translation")
    decl = "double " + ", ".join(f"a{j}" for j in range(n_work)) + ";"
    nl = "\n      "
    return f"""#include <math.h>
#define P {lanes}
void roll(const double* z0, const double* p, double* traj, long n) {{
  double z[3*P], nz[3*P];
  for (int j = 0; j < 3*P; j++) z[j] = z0[j];
  for (long k = 0; k < n; k++) {{
    #pragma omp simd
    for (int i = 0; i < P; i++) {{
      {decl}
      {nl.join(body)}
    }}
    for (int j = 0; j < 3*P; j++) z[j] = nz[j];
    for (int i = 0; i < P; i++) for (int j = 0; j < 3; j++) traj[(i*(n+1)+k+1)*3+j] = z[j*P+i];
  }}
}}
"""


def run_variant(source: str, flags: list[str], veh: bv.Vehicle, P0: np.ndarray, n: int, repeats: int = 5) -> dict:
    cc = compiled.find_compiler()
    with tempfile.TemporaryDirectory() as tmp:
        c_path, so = Path(tmp) / "k.c", Path(tmp) / "k.so"
        c_path.write_text(source)
        subprocess.run([cc or "gcc", *flags, str(c_path), "-o", str(so), "-lm", "-lmvec"], check=True,
                       capture_output=True, text=True)
        lib = ctypes.CDLL(str(so))
    dp = ctypes.POINTER(ctypes.c_double)
    m = P0.shape[0]
    traj = np.zeros((m, n + 1, 3))
    traj[:, 0] = P0
    par = np.ascontiguousarray(veh.params)
    blocks = [np.ascontiguousarray(P0[c:c + LANES].T) for c in range(0, m, LANES)]

    def once() -> None:
        for b, blk in enumerate(blocks):
            lib.roll(blk.ctypes.data_as(dp), par.ctypes.data_as(dp), traj[b * LANES:].ctypes.data_as(dp),
                     ctypes.c_long(n))

    best = float("inf")
    for _ in range(repeats):
        c = time.process_time()
        once()
        best = min(best, time.process_time() - c)
    ref = bv.simulate(veh, P0, n * DT).poses
    return {"flags": flags, "cpu_s": best, "ns_per_step": best / (m * n) * 1e9,
            "max_abs_pose_diff_vs_simulate": float(np.abs(traj - ref).max()),
            "bit_identical_to_simulate": bool(np.array_equal(traj, ref))}


def main(argv: list[str] | None = None) -> int:
    if compiled.find_compiler() is None:
        print("no C compiler: nothing to measure")
        return 0
    veh = vehicle()
    P0 = poses(N_POSES)
    source = kernel_source(integrate.fast_step_function(veh, "euler", DT, 1))
    res: dict[str, Any] = {"problem": f"{N_POSES} poses x {N_STEPS} Euler steps, 10-kernel RBF, one thread, CPU time",
                           "lanes": LANES}
    # the library's compiled chunk, one thread, for comparison
    roll = integrate.fast_rollout_chunk(veh, "euler", DT, N_STEPS)
    Z0, n_chunks = integrate.pad_chunks(P0)
    roll(n_chunks, Z0, veh.params, shared=(False, True), n_threads=1)
    best = float("inf")
    for _ in range(5):
        c = time.process_time()
        roll(n_chunks, Z0, veh.params, shared=(False, True), n_threads=1)
        best = min(best, time.process_time() - c)
    res["library_chunk"] = {"cpu_s": best, "ns_per_step": best / (N_POSES * N_STEPS) * 1e9}
    for name, flags in VARIANTS.items():
        try:
            res[name] = run_variant(source, flags, veh, P0, N_STEPS)
        except (subprocess.CalledProcessError, OSError) as exc:
            res[name] = {"error": str(exc)}
    for k, v in res.items():
        if isinstance(v, dict) and "ns_per_step" in v:
            extra = (f", max |pose - simulate| {v['max_abs_pose_diff_vs_simulate']:.1e}"
                     if "max_abs_pose_diff_vs_simulate" in v else "")
            print(f"{k:14s} {v['ns_per_step']:6.1f} ns CPU per vehicle-step{extra}")
    out = HERE / "simd_results.json"
    out.write_text(json.dumps(res, indent=2) + "\n")
    print(f"wrote {out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
