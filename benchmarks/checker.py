"""Benchmark of the independent certificate checker: its cost against the prover's, and per operation.

Usage::

    python -m benchmarks.checker            # the default certificate (F = 3 - s, delta 0.2, d 0.05)
    python -m benchmarks.checker --quick    # a 32 x 32 base grid instead of the default 64 x 64

1. **Prover against checker.** ``bv.prove_basin`` at its defaults on the inverse-square stimulus,
   F = 3 - s, delta = 0.2, d = 0.05 (timed: wall and CPU of the process, all threads), then its
   certificate (``BasinProof.save``, version 2; where a prover writes version 1 only, the test
   writer of ``tests/certgen.py`` makes version 2 of the same proof: its time is not counted).
   Then the checker verifies every labelled cell (timed: wall, CPU, per phase, per step). Both run
   in this process, one after the other, on the same machine, after a first untimed call of each
   (which builds or loads their compiled code); the load averages are recorded before and after
   (the machine is shared: compare within one run only).
2. **Per-operation costs**, side by side in one run: python-flint ``arb`` from Python; FLINT's arb
   called from C (64-bit precision: the route of a checker written on arb throughout); and the
   compiled checker's route (IEEE double intervals, every bound moved one ulp outwards, with arb at
   end points for elementary functions). Each is the mean of a loop of 200,000 (C) or 20,000
   (Python) operations on balls / intervals of radius about 1e-3.

Writes ``benchmarks/checker.json``.
"""

from __future__ import annotations

import argparse
import ctypes
import json
import os
import platform
import sys
import time
from pathlib import Path

OUT = Path(__file__).with_name("checker.json")

BENCH_C = r"""
#include <math.h>
#include <stdint.h>
#include <string.h>
#include <time.h>
typedef long slong;
typedef void *arbp;
typedef const void *arbc;
arbp _arb_vec_init(slong n);
void arb_set_d(arbp, double);
void arb_add_error_2exp_si(arbp, slong);
void arb_add(arbp, arbc, arbc, slong);
void arb_mul(arbp, arbc, arbc, slong);
void arb_div(arbp, arbc, arbc, slong);
void arb_sin_cos(arbp, arbp, arbc, slong);
void arb_atan2(arbp, arbc, arbc, slong);
void arb_exp(arbp, arbc, slong);
static double now(void) { struct timespec t; clock_gettime(CLOCK_MONOTONIC, &t); return t.tv_sec + 1e-9 * t.tv_nsec; }
typedef struct { double lo, hi; } iv;
static inline double up(double x) { if (!(x < INFINITY)) return x; if (x == 0.0) return 4.9406564584124654e-324;
  uint64_t u; memcpy(&u, &x, 8); u += (x > 0) ? 1 : (uint64_t)-1; memcpy(&x, &u, 8); return x; }
static inline double dn(double x) { if (!(x > -INFINITY)) return x; if (x == 0.0) return -4.9406564584124654e-324;
  uint64_t u; memcpy(&u, &x, 8); u += (x > 0) ? (uint64_t)-1 : 1; memcpy(&x, &u, 8); return x; }
static inline double mn(double a, double b) { return a < b ? a : b; }
static inline double mx(double a, double b) { return a > b ? a : b; }
static iv iv_mul(iv a, iv b) { double p1 = a.lo * b.lo, p2 = a.lo * b.hi, p3 = a.hi * b.lo, p4 = a.hi * b.hi;
  iv r = {dn(mn(mn(p1, p2), mn(p3, p4))), up(mx(mx(p1, p2), mx(p3, p4)))}; return r; }
static iv iv_add(iv a, iv b) { iv r = {dn(a.lo + b.lo), up(a.hi + b.hi)}; return r; }
/* ns per operation of kind k: 0 add, 1 mul, 2 div, 3 sin_cos, 4 atan2, 5 exp (arb, 64 bits) */
__attribute__((visibility("default"))) double bench_arb(int k, long n) {
  arbp a = _arb_vec_init(1), b = _arb_vec_init(1), c = _arb_vec_init(1), d = _arb_vec_init(1);
  arb_set_d(a, 0.7); arb_set_d(b, 1.3); arb_add_error_2exp_si(a, -10); arb_add_error_2exp_si(b, -10);
  double t = now();
  for (long i = 0; i < n; i++) {
    switch (k) {
      case 0: arb_add(c, a, b, 64); break;
      case 1: arb_mul(c, a, b, 64); break;
      case 2: arb_div(c, a, b, 64); break;
      case 3: arb_sin_cos(c, d, a, 64); break;
      case 4: arb_atan2(c, a, b, 64); break;
      default: arb_exp(c, a, 64);
    }
  }
  return (now() - t) / n * 1e9;
}
/* ns per operation on double intervals: 0 add, 1 mul (the compiled checker's + and *) */
__attribute__((visibility("default"))) double bench_iv(int k, long n) {
  volatile double seed = 0.7;
  iv a = {seed - 1e-3, seed + 1e-3}, b = {1.3 - 1e-3, 1.3 + 1e-3}, c = a;
  double t = now();
  for (long i = 0; i < n; i++) { c = k ? iv_mul(c, b) : iv_add(c, b); c.lo *= 0.5; c.hi *= 0.5; }
  volatile double sink = c.lo; (void)sink;
  return (now() - t) / n * 1e9;
}
"""


def c_costs() -> dict:
    from bvtheory.certificates._compiled import CFLAGS, flint_library
    from bvtheory.compiled import shared_object_of_source

    lib = flint_library()
    if lib is None:
        return {"error": "no FLINT library found"}
    path = shared_object_of_source("bvcheckbench", BENCH_C, CFLAGS,
                                   (f"-L{lib.parent}", f"-l:{lib.name}", f"-Wl,-rpath,{lib.parent}"))
    if path is None:
        return {"error": "no C compiler"}
    so = ctypes.CDLL(str(path))
    so.bench_arb.restype = so.bench_iv.restype = ctypes.c_double
    so.bench_arb.argtypes = so.bench_iv.argtypes = [ctypes.c_int, ctypes.c_long]
    n = 200_000
    arb = {name: so.bench_arb(k, n if k < 3 else n // 10) for k, name in
           enumerate(("add", "mul", "div", "sin_cos", "atan2", "exp"))}
    ivs = {name: so.bench_iv(k, 10 * n) for k, name in enumerate(("add", "mul"))}
    return {"c_arb_ns": arb, "c_interval_ns": ivs}


def python_costs() -> dict:
    from flint import arb, ctx

    ctx.prec = 64
    a, b = arb(0.7, 1e-3), arb(1.3, 1e-3)
    ops = {"add": lambda: a + b, "mul": lambda: a * b, "div": lambda: a / b, "sin_cos": lambda: a.sin_cos(),
           "atan2": lambda: arb.atan2(a, b), "exp": lambda: a.exp()}
    out = {}
    for name, f in ops.items():
        n = 20_000
        t = time.perf_counter()
        for _ in range(n):
            f()
        out[name] = (time.perf_counter() - t) / n * 1e9
    return {"python_arb_ns": out}


def checker_program_costs(veh) -> dict:
    """The compiled checker's programs on 20,000 boxes of width 0.01: ns per evaluation and per tape op."""
    import numpy as np

    from bvtheory.certificates._compiled import compiled_map

    m = compiled_map(veh, 0.05, "r-alpha")
    if m is None:
        return {}
    n = 20_000
    lo = np.tile([[1.0, 0.1]], (n, 1))
    out = {}
    for name, hi in (("ivj_box", lo + 0.01), ("plain_point", lo)):
        prog = name.split("_")[0]
        t = time.perf_counter()
        m.eval(prog, lo, hi)
        ns = (time.perf_counter() - t) / n * 1e9
        out[name] = {"ns_per_evaluation": ns, "tape_ops": len(m.tapes[prog].ops)}
    return out


def main(argv: list[str] | None = None) -> dict:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="a 32 x 32 base grid")
    ap.add_argument("--out", type=Path, default=OUT)
    args = ap.parse_args(argv)
    import bvtheory as bv

    sys.path.insert(0, str(Path(__file__).resolve().parent.parent / "tests"))
    import certgen

    veh = bv.Vehicle(bv.inverse_square(), bv.linear(s0=3.0), delta=0.2, d=0.05)
    kw = {"resolution": 32} if args.quick else {}
    load0 = os.getloadavg()
    t, c = time.perf_counter(), time.process_time()
    bv.prove_basin(veh, **kw)                                   # first call: builds or loads compiled code
    cold = {"wall_s": time.perf_counter() - t, "cpu_s": time.process_time() - c}
    t, c = time.perf_counter(), time.process_time()
    proof = bv.prove_basin(veh, **kw)
    prover = {"wall_s": time.perf_counter() - t, "cpu_s": time.process_time() - c, "cells": proof.n_cells,
              "reach": proof.reach, "leave": proof.leave, "unresolved": proof.unresolved, "first_call": cold}
    print(f"prover: {prover['wall_s']:.2f} s wall, {prover['cpu_s']:.2f} s CPU, {proof.n_cells} cells")
    import tempfile

    with tempfile.TemporaryDirectory() as tmp:
        t_save = time.perf_counter()
        path = Path(proof.save(Path(tmp) / "c.json"))
        writer = "BasinProof.save"
        if json.loads(path.read_text()).get("version") != 2:   # a prover that writes version 1
            path, _ = certgen.prove_v2(veh, Path(tmp) / "c2.json", **kw)
            writer = "tests/certgen.py (version 2 from the same prover)"
        prover["save_wall_s"] = time.perf_counter() - t_save
        t, c = time.perf_counter(), time.process_time()
        bv.verify_certificate(path)                             # first call: builds or loads compiled code
        cold = {"wall_s": time.perf_counter() - t, "cpu_s": time.process_time() - c}
        t, c = time.perf_counter(), time.process_time()
        res = bv.verify_certificate(path)
        checker = {"first_call": cold, "wall_s": time.perf_counter() - t, "cpu_s": time.process_time() - c,
                   "verdict": res.verdict,
                   "cells_checked": sum(res.checked.values()), "steps": res.stats.get("steps"),
                   "phase_wall_s": res.stats.get("phase_seconds"), "phase_cpu_s": res.stats.get("phase_cpu_seconds"),
                   "backend": res.backend, "certificate_writer": writer, "version": res.version}
        checker["step_cpu_us"] = 1e6 * checker["phase_cpu_s"]["steps"] / max(1, checker["steps"])
    print(f"checker: {checker['wall_s']:.2f} s wall, {checker['cpu_s']:.2f} s CPU, {checker['verdict']}, "
          f"{checker['steps']} steps ({checker['step_cpu_us']:.1f} us CPU a step)")
    costs = {**python_costs(), **c_costs(), "checker_programs": checker_program_costs(veh)}
    from bvtheory.certificates._compiled import threads

    out = {"machine": platform.platform(), "cpus": os.cpu_count(), "threads": threads(), "vehicle": veh.to_dict(),
           "prove_basin_kwargs": kw, "prover": prover, "checker": checker,
           "ratio_cpu": checker["cpu_s"] / prover["cpu_s"], "ratio_wall": checker["wall_s"] / prover["wall_s"],
           "per_operation": costs, "load_start": load0, "load_end": os.getloadavg()}
    print(f"checker / prover: {out['ratio_cpu']:.2f} x CPU, {out['ratio_wall']:.2f} x wall (load {load0[0]:.1f} -> "
          f"{out['load_end'][0]:.1f})")
    print(json.dumps(costs, indent=1))
    args.out.write_text(json.dumps(out, indent=2) + "\n")
    print(f"wrote {args.out}")
    return out


if __name__ == "__main__":
    main()
