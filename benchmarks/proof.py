"""Benchmark of the basin prover (issue 12): wall time and unresolved share against resolution.

Usage::

    python -m benchmarks.proof            # base resolutions 32, 48, 64, 96, 128 (a few minutes)
    python -m benchmarks.proof --quick    # 32 and 64 only

The vehicle: inverse-square stimulus (g0 = 4, eta = 0.25), delta = 0.2, d = 0.05, and a 10-kernel
RBF (centres equidistant on [0, 4], width = spacing) whose weights are the least-squares fit of
F = 3.5 - s on 400 points of [0, 4]. For each base resolution n (n x n cells in (r, alpha), then
unresolved base cells subdivided 2 x 2 and 4 x 4), ``bv.prove_basin`` is timed once (the first
call includes building the symbolic map and its interval program; a second call at the first
resolution is timed as well), beside ``bv.basins(veh, n=2000)`` (sampling, the fast roll-out
path, timed after one small warm-up call that builds the compiled roll-out). Results go to
``benchmarks/proof.json`` with the machine's load averages, since the
machines are shared: absolute times are only comparable within one run.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import time
from pathlib import Path

import numpy as np

import bvtheory as bv

OUT = Path(__file__).with_name("proof.json")


def benchmark_vehicle() -> bv.Vehicle:
    """Inverse-square stimulus and the 10-kernel least-squares RBF fit of F = 3.5 - s."""
    s = np.linspace(0.0, 4.0, 400)
    basis = bv.RBF(np.zeros(10), s_max=4.0).basis(s)
    w = np.linalg.lstsq(basis, 3.5 - s, rcond=None)[0]
    return bv.Vehicle(bv.inverse_square(), bv.RBF(w, s_max=4.0), delta=0.2, d=0.05)


def main(argv: list[str] | None = None) -> dict:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="resolutions 32 and 64 only")
    ap.add_argument("--resolutions", type=int, nargs="*", default=None)
    ap.add_argument("--out", type=Path, default=OUT)
    args = ap.parse_args(argv)
    res = args.resolutions or ([32, 64] if args.quick else [32, 48, 64, 96, 128])
    veh = benchmark_vehicle()
    rows = []
    bv.basins(veh, n=20, seed=1)  # builds (or loads) the compiled roll-out once
    t = time.perf_counter()
    b = bv.basins(veh, n=2000, seed=0)
    t_basins = time.perf_counter() - t
    print(f"bv.basins(n=2000): {t_basins:.2f} s, attractor fraction {b.fractions['attractor']:.4f}")
    for i, n in enumerate(res):
        for rep in range(2 if i == 0 else 1):
            t = time.perf_counter()
            cpu = time.process_time()
            pr = bv.prove_basin(veh, resolution=n)
            wall, cpu = time.perf_counter() - t, time.process_time() - cpu
            row = {"resolution": n, "first_call": rep == 0 and i == 0, "wall_s": wall, "cpu_s": cpu,
                   "cells": pr.n_cells, "reach": pr.reach, "leave": pr.leave, "unresolved": pr.unresolved,
                   "levels": pr.stats["levels"], "target_rho": None if pr.target is None else pr.target.rho,
                   "target_q": None if pr.target is None else pr.target.q, "load": os.getloadavg()}
            rows.append(row)
            print(f"n = {n:4d}: {wall:7.2f} s wall, {cpu:7.2f} s CPU, {pr.n_cells:7d} cells, reach {pr.reach:.4f}, "
                  f"leave {pr.leave:.4f}, unresolved {pr.unresolved:.4f}")
    out = {"vehicle": veh.to_dict(), "machine": platform.platform(), "cpus": os.cpu_count(),
           "basins_n2000_s": t_basins, "basins_attractor_fraction": b.fractions["attractor"],
           "proof": rows, "load_end": os.getloadavg()}
    args.out.write_text(json.dumps(out, indent=2) + "\n")
    print(f"wrote {args.out}")
    return out


if __name__ == "__main__":
    main()
