"""Benchmark of the basin prover against sampling, side by side in one run.

Usage::

    python -m benchmarks.proof                # the four vehicles, defaults and decide=0.9, the parts
    python -m benchmarks.proof --quick        # one repetition, no parts table
    python -m benchmarks.proof --out FILE     # the JSON result elsewhere (default benchmarks/proof.json)

The vehicles (inverse-square stimulus, g0 = 4, eta = 0.25): F = 3 - s (delta 0.2, d 0.05), F = 3 - s
(delta 0.5, d 1), F = 3.97 - s (delta 0.2, d 0.05: rest radius 0.142, a tiny target), and a 10-kernel
RBF (centres equidistant on [0, 4], width = spacing) whose weights are the least-squares fit of
F = 3.5 - s on 400 points of [0, 4].

For each vehicle, after one warm-up call of each (which builds the symbolic map, compiles the
interval engine and the roll-out, and is timed on its own as ``cold_s``), ``--reps`` repetitions,
each running back to back (so that a change of the shared machine's load hits them alike; the
ratio to the sample is the median of the per-repetition ratios, ``ratio_of_medians`` beside it)

* ``bv.basins(veh, n=2000)`` (sampling; the fast roll-out path),
* ``bv.prove_basin(veh)`` at its defaults (refined until at most 1% of the start set is unresolved),
* ``bv.prove_basin(veh, decide=0.9)`` (stops once the 90% question is settled),

with wall and CPU time of the process, the ratio of the proof's wall time to the sample's, whether
the 90% question is settled (reach >= 0.9, or 1 - leave < 0.9) and how much is unresolved, cells
pushed and interval Euler steps, **cells pushed per second and interval steps per second** next to
the sample's **plain float vehicle-steps per second** (start poses x Euler steps of its horizon over
its wall time). The parts table repeats the default proof of each vehicle with one part changed: the
NumPy engine instead of the compiled one, refinement of every relevant cell instead of the stuck ones
first, one thread, the proved target inflated twofold (not a proof: an upper bound of what a larger
target can buy), the proved k-step target (f^k contracting on a larger box), every successor
listed (no cap on the successors of an image), and no escape region (leave only by going beyond
r_max). The machine is shared: the load averages are
recorded beside the numbers, and only ratios within one run are meaningful.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import statistics
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np

import bvtheory as bv

OUT = Path(__file__).with_name("proof.json")
#: The question bv.check asks of the basin.
THRESHOLD = 0.9


def benchmark_vehicle() -> bv.Vehicle:
    """Inverse-square stimulus and the 10-kernel least-squares RBF fit of F = 3.5 - s."""
    s = np.linspace(0.0, 4.0, 400)
    basis = bv.RBF(np.zeros(10), s_max=4.0).basis(s)
    w = np.linalg.lstsq(basis, 3.5 - s, rcond=None)[0]
    return bv.Vehicle(bv.inverse_square(), bv.RBF(w, s_max=4.0), delta=0.2, d=0.05)


def vehicles() -> dict[str, bv.Vehicle]:
    S = bv.inverse_square()
    return {"F = 3 - s, delta 0.2, d 0.05": bv.Vehicle(S, bv.linear(s0=3.0), delta=0.2, d=0.05),
            "F = 3 - s, delta 0.5, d 1": bv.Vehicle(S, bv.linear(s0=3.0), delta=0.5, d=1.0),
            "F = 3.97 - s, delta 0.2, d 0.05": bv.Vehicle(S, bv.linear(s0=3.97), delta=0.2, d=0.05),
            "10-kernel RBF, delta 0.2, d 0.05": benchmark_vehicle()}


def _timed(fn: Callable[[], Any], reps: int) -> tuple[Any, float, float]:
    """(result of the last run, median wall seconds, median CPU seconds of the process)."""
    walls, cpus, out = [], [], None
    for _ in range(reps):
        t, c = time.perf_counter(), time.process_time()
        out = fn()
        walls.append(time.perf_counter() - t)
        cpus.append(time.process_time() - c)
    return out, statistics.median(walls), statistics.median(cpus)


def _settled(pr: Any) -> str:
    if pr.reach >= THRESHOLD:
        return "pass"
    if 1.0 - pr.leave < THRESHOLD:
        return "fail"
    return "open"


def _proof_row(pr: Any, wall: float, cpu: float, t_basins: float, c_basins: float) -> dict:
    st = pr.stats
    return {"wall_s": wall, "cpu_s": cpu, "ratio_to_basins": wall / t_basins, "cpu_ratio_to_basins": cpu / c_basins,
            "reach": pr.reach, "leave": pr.leave,
            "unresolved": pr.unresolved, "settled": _settled(pr), "cells": pr.n_cells, "pushed": st["pushed"],
            "steps": st["steps"], "rounds": len(st["rounds"]), "stop": st["stop"], "engine": st["engine"],
            "threads": getattr(pr.engine, "threads", 1), "target_rho": None if pr.target is None else pr.target.rho,
            "target_s": st["target_time"], "escape": st.get("escape"), "escape_s": st.get("escape_time"),
            "cells_per_s": st["pushed"] / wall, "steps_per_s": st["steps"] / wall}


def run_vehicle(name: str, veh: bv.Vehicle, reps: int, parts: bool) -> dict:
    t = time.perf_counter()
    bv.basins(veh, n=20, seed=1)
    cold_basins = time.perf_counter() - t
    t = time.perf_counter()
    bv.prove_basin(veh, resolution=4, max_depth=0)
    cold_proof = time.perf_counter() - t
    # interleaved: each repetition runs the sample and both proofs back to back, so a change of the
    # machine's load hits all three alike; the ratios are the medians of the per-repetition ratios
    runs: dict[str, list] = {"b": [], "p": [], "d": []}
    for _ in range(reps):
        runs["b"].append(_timed(lambda: bv.basins(veh, n=2000, seed=0), 1))
        runs["p"].append(_timed(lambda: bv.prove_basin(veh), 1))
        runs["d"].append(_timed(lambda: bv.prove_basin(veh, decide=THRESHOLD), 1))
    b, t_b, c_b = runs["b"][-1][0], *(statistics.median(x[i] for x in runs["b"]) for i in (1, 2))
    pr, w, c = runs["p"][-1][0], *(statistics.median(x[i] for x in runs["p"]) for i in (1, 2))
    prd, wd, cd = runs["d"][-1][0], *(statistics.median(x[i] for x in runs["d"]) for i in (1, 2))

    def paired(key: str, i: int) -> float:
        return statistics.median(x[i] / y[i] for x, y in zip(runs[key], runs["b"]))

    vehicle_steps = 2000 * round(b.t_final / bv.PAPER_DT)
    row = {"vehicle": name, "cold_s": {"basins": cold_basins, "proof": cold_proof},
           "basins": {"wall_s": t_b, "cpu_s": c_b, "attractor_fraction": b.fractions["attractor"],
                      "t_final": b.t_final, "vehicle_steps": vehicle_steps, "vehicle_steps_per_s": vehicle_steps / t_b},
           "prove_default": {**_proof_row(pr, w, c, t_b, c_b), "ratio_to_basins": paired("p", 1),
                             "cpu_ratio_to_basins": paired("p", 2), "ratio_of_medians": w / t_b},
           "prove_decide": {**_proof_row(prd, wd, cd, t_b, c_b), "ratio_to_basins": paired("d", 1),
                            "cpu_ratio_to_basins": paired("d", 2), "ratio_of_medians": wd / t_b}}
    print(f"{name}: basins(n=2000) {t_b:.3f} s ({vehicle_steps / t_b:.3g} vehicle-steps/s, attractor "
          f"{b.fractions['attractor']:.4f}); prove_basin {w:.3f} s = {paired('p', 1):.1f}x (reach "
          f"{pr.reach:.4f}, leave {pr.leave:.4f}, unresolved {pr.unresolved:.4f}, {_settled(pr)}; "
          f"{pr.stats['pushed']} cells, "
          f"{pr.stats['steps'] / w:.3g} interval steps/s); decide=0.9 {wd:.3f} s = {paired('d', 1):.1f}x "
          f"({_settled(prd)}, unresolved {prd.unresolved:.4f})", flush=True)
    if parts:
        from bvtheory.proofs import _radial

        variants: dict[str, dict] = {}
        _, w_np, c_np = _timed(lambda: bv.prove_basin(veh, backend="numpy"), 1)
        variants["numpy engine"] = {"wall_s": w_np, "cpu_s": c_np, "ratio_to_default": w_np / w}
        saved = _radial.STRATEGY
        _radial.STRATEGY = "all"
        try:
            p_all, w_all, c_all = _timed(lambda: bv.prove_basin(veh), 1)
        finally:
            _radial.STRATEGY = saved
        variants["refine every relevant cell"] = {"wall_s": w_all, "cpu_s": c_all, "ratio_to_default": w_all / w,
                                                  "pushed": p_all.stats["pushed"], "steps": p_all.stats["steps"],
                                                  "unresolved": p_all.unresolved}
        saved_env = os.environ.get("BVTHEORY_THREADS")
        os.environ["BVTHEORY_THREADS"] = "1"
        try:
            _, w_1, c_1 = _timed(lambda: bv.prove_basin(veh), 1)
        finally:
            if saved_env is None:
                os.environ.pop("BVTHEORY_THREADS")
            else:
                os.environ["BVTHEORY_THREADS"] = saved_env
        variants["one thread"] = {"wall_s": w_1, "cpu_s": c_1, "ratio_to_default": w_1 / w}
        # what a larger target could buy at most: the proved box inflated (NOT a proof)
        import dataclasses

        found = _radial._find_target

        def inflated(*a: Any, **k: Any) -> Any:
            t, why = found(*a, **k)
            return (None if t is None else dataclasses.replace(t, rho=2.0 * t.rho)), why

        _radial._find_target = inflated
        try:
            p_big, w_big, c_big = _timed(lambda: bv.prove_basin(veh), 1)
        finally:
            _radial._find_target = found
        variants["target twice as large (unproved: an upper bound of the gain)"] = {
            "wall_s": w_big, "cpu_s": c_big, "ratio_to_default": w_big / w, "pushed": p_big.stats["pushed"],
            "steps": p_big.stats["steps"], "steps_ratio_to_default": p_big.stats["steps"] / pr.stats["steps"]}
        # the proved larger target: f^k contracting on a box around the one-step target
        _radial.KSTEP_TARGET = True
        try:
            p_k, w_k, c_k = _timed(lambda: bv.prove_basin(veh), 1)
        finally:
            _radial.KSTEP_TARGET = False
        kt = p_k.target
        variants["k-step target (proved)"] = {
            "wall_s": w_k, "cpu_s": c_k, "ratio_to_default": w_k / w, "pushed": p_k.stats["pushed"],
            "steps": p_k.stats["steps"], "steps_ratio_to_default": p_k.stats["steps"] / pr.stats["steps"],
            "target_s": p_k.stats["target_time"], "default_target_s": pr.stats["target_time"],
            "reach": p_k.reach, "unresolved": p_k.unresolved,
            "rho_ratio": None if kt is None or not hasattr(kt, "inner") else kt.rho / kt.inner.rho,
            "k": getattr(kt, "steps", None)}
        saved_cap = _radial.MAX_SUCCESSORS
        _radial.MAX_SUCCESSORS = 2**62
        try:
            p_nc, w_nc, c_nc = _timed(lambda: bv.prove_basin(veh), 1)
        finally:
            _radial.MAX_SUCCESSORS = saved_cap
        variants["every successor listed"] = {
            "wall_s": w_nc, "cpu_s": c_nc, "ratio_to_default": w_nc / w, "pushed": p_nc.stats["pushed"],
            "steps": p_nc.stats["steps"], "steps_ratio_to_default": p_nc.stats["steps"] / pr.stats["steps"],
            "unresolved": p_nc.unresolved}
        _radial.ESCAPE = False
        try:
            p_ne, w_ne, c_ne = _timed(lambda: bv.prove_basin(veh), 1)
        finally:
            _radial.ESCAPE = True
        variants["no escape region"] = {
            "wall_s": w_ne, "cpu_s": c_ne, "ratio_to_default": w_ne / w, "pushed": p_ne.stats["pushed"],
            "steps": p_ne.stats["steps"], "steps_ratio_to_default": p_ne.stats["steps"] / pr.stats["steps"],
            "unresolved": p_ne.unresolved}
        row["parts"] = variants
        print("   parts: " + "; ".join(f"{k} {v['wall_s']:.3f} s ({v['ratio_to_default']:.2f}x)"
                                      for k, v in variants.items()), flush=True)
    return row


def main(argv: list[str] | None = None) -> dict:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="one repetition, no parts table")
    ap.add_argument("--reps", type=int, default=3, help="repetitions per timing (median; default 3)")
    ap.add_argument("--out", type=Path, default=OUT)
    args = ap.parse_args(argv)
    reps = 1 if args.quick else args.reps
    load0 = os.getloadavg()
    rows = [run_vehicle(name, veh, reps, not args.quick) for name, veh in vehicles().items()]
    from bvtheory.threads import thread_count

    out = {"machine": platform.platform(), "cpus": os.cpu_count(), "threads": thread_count(),
           "reps": reps, "load_start": load0, "load_end": os.getloadavg(), "rows": rows,
           "max_ratio_default": max(r["prove_default"]["ratio_to_basins"] for r in rows),
           "max_ratio_decide": max(r["prove_decide"]["ratio_to_basins"] for r in rows)}
    args.out.write_text(json.dumps(out, indent=2) + "\n")
    print(f"load averages {load0} -> {out['load_end']}; wrote {args.out}")
    return out


if __name__ == "__main__":
    main()
