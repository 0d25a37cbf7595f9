"""Benchmark of the pose form of the basin prover: cost and labels against resolution.

Usage::

    python -m benchmarks.pose_proof            # base resolutions 12, 16, 24 (about a minute of CPU)
    python -m benchmarks.pose_proof --quick    # 12 and 16 only

Vehicles (linear F = 3 - s):

* ``ellipse-wide``: the elliptic stimulus 4 / (1 + 0.25 (x^2 + 2 y^2)), delta = 0.5, d = 1 (a
  non-radial stimulus whose rest set is a closed curve; about 40% of the starts leave);
* ``ellipse-paper``: the same stimulus with delta = 0.2, d = 0.05 (sampled: 99% come to rest);
* ``radial-paper``: inverse-square, delta = 0.2, d = 0.05, proved in the pose form (the 2-D
  trapping box read on the pose is its target) beside the 2-D proof of the same vehicle.

For each base resolution n (n^3 cells over (x, y, theta), unresolved base cells in the start set
refined 2 x 2 x 2 once), and for the default 16^3 with ``refine=(2, 4, 8)`` (later levels on the
frontier of reach only), ``bv.prove_basin(coordinates="pose")`` is timed once (wall and process CPU,
two threads), beside ``bv.basins(veh, n=2000)``. Results go to ``benchmarks/pose_proof.json`` with
the machine's load averages (the machines are shared: times are comparable within one run).
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import time
from pathlib import Path

import bvtheory as bv

OUT = Path(__file__).with_name("pose_proof.json")
ELLIPSE = "4/(1 + 0.25*(x**2 + 2*y**2))"


def vehicles() -> dict[str, bv.Vehicle]:
    return {"ellipse-wide": bv.Vehicle(bv.Stimulus.from_expr(ELLIPSE), bv.linear(s0=3.0), delta=0.5, d=1.0),
            "ellipse-paper": bv.Vehicle(bv.Stimulus.from_expr(ELLIPSE), bv.linear(s0=3.0), delta=0.2, d=0.05),
            "radial-paper": bv.Vehicle(bv.inverse_square(), bv.linear(s0=3.0), delta=0.2, d=0.05)}


def run(resolutions: list[int]) -> dict:
    rows = []
    for name, veh in vehicles().items():
        t = time.perf_counter()
        b = bv.basins(veh, n=2000, seed=0)
        t_sample = time.perf_counter() - t
        for n, refine in [*((n, (2,)) for n in resolutions), (16, (2, 4, 8))]:
            t, c = time.perf_counter(), time.process_time()
            pr = bv.prove_basin(veh, coordinates="pose", resolution=n, refine=refine)
            wall, cpu = time.perf_counter() - t, time.process_time() - c
            rows.append({"vehicle": name, "base": n, "refine": list(refine), "cells": pr.n_cells,
                         "wall_s": round(wall, 2),
                         "cpu_s": round(cpu, 2), "reach": pr.reach, "leave": pr.leave, "unresolved": pr.unresolved,
                         "target": pr.target is not None, "target_s": round(pr.stats["target_time"], 2),
                         "sampled_attractor": b.fractions["attractor"], "basins_2000_s": round(t_sample, 2)})
            print(rows[-1], flush=True)
    return {"rows": rows, "load": os.getloadavg(), "machine": platform.machine(), "cpus": os.cpu_count()}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="base resolutions 12 and 16 only")
    args = ap.parse_args()
    out = run([12, 16] if args.quick else [12, 16, 24])
    OUT.write_text(json.dumps(out, indent=1) + "\n")
    print(f"wrote {OUT}")


if __name__ == "__main__":
    main()
