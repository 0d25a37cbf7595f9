"""Cost of the basin proof of a table and of a network of F = 3 - s, beside the analytic F.

Usage::

    python -m benchmarks.connection_proofs     # prints a table, writes benchmarks/connection_proofs.json

For each connection (``bv.linear(s0=3.0)``; the PCHIP and the linear table of 3 - s at 41 readings
on [0, 5]; the ReLU/identity network relu(100 - s) - 97, equal to 3 - s on every reading) on the
paper's vehicle (inverse-square stimulus, delta = 0.2, d = 0.05): ``bv.prove_basin`` at its
defaults with the map caches cleared first (each structure derived and built from scratch; the
compiled code comes from the disk cache), after one warm-up round; then a full
``bv.verify_certificate`` of the network's certificate (the checker's Python backend). The proved
fractions must be equal: a table or network of 3 - s is the same vehicle.
"""

from __future__ import annotations

import json
import os
import tempfile
import time
from pathlib import Path

import numpy as np

OUT = Path(__file__).resolve().parent / "connection_proofs.json"


def connections() -> dict:
    import bvtheory as bv
    from bvtheory.mlp import MLP
    from bvtheory.tabulated import Tabulated

    s = np.linspace(0.0, 5.0, 41)
    return {"linear F = 3 - s": bv.linear(s0=3.0), "pchip table, 41 samples": Tabulated(s, 3 - s),
            "linear table, 41 samples": Tabulated(s, 3 - s, kind="linear"),
            "relu/identity network 1-1-1": MLP([{"weights": [[-1.0]], "bias": [100.0], "activation": "relu"},
                                                {"weights": [[1.0]], "bias": [-97.0], "activation": "identity"}])}


def _prove(conn: object) -> tuple:
    import bvtheory as bv
    from bvtheory.proofs import _interval_map, _reduced_map

    _reduced_map._MAPS.clear()
    _interval_map._PROGRAMS.clear()
    veh = bv.Vehicle(bv.inverse_square(), conn, delta=0.2, d=0.05)
    t = time.perf_counter()
    pr = bv.prove_basin(veh)
    return pr, time.perf_counter() - t


def main() -> dict:
    import bvtheory as bv

    load0 = os.getloadavg()
    conns = connections()
    for c in conns.values():       # warm-up: compiled code into the disk cache
        _prove(c)
    rows = {}
    proofs = {}
    for name, c in conns.items():
        pr, wall = _prove(c)
        proofs[name] = pr
        rows[name] = {"wall_s": wall, "build_s": pr.stats["build_time"], "target_s": pr.stats["target_time"],
                      "cells": pr.stats["pushed"], "reach": pr.reach, "leave": pr.leave,
                      "unresolved": pr.unresolved, "engine": pr.stats["engine"]}
        print(f"{name}: {wall:.1f} s (build {pr.stats['build_time']:.1f} s, target {pr.stats['target_time']:.1f} s), "
              f"reach {pr.reach:.4f}, leave {pr.leave:.4f}, {pr.stats['pushed']} cells")
    base = rows["linear F = 3 - s"]
    for r in rows.values():
        r["time_ratio"] = r["wall_s"] / base["wall_s"]
        r["same_fractions"] = (r["reach"], r["leave"]) == (base["reach"], base["leave"])
    with tempfile.TemporaryDirectory() as tmp:
        path = proofs["relu/identity network 1-1-1"].save(Path(tmp) / "net.json")
        t = time.perf_counter()
        res = bv.verify_certificate(path)
        check = {"wall_s": time.perf_counter() - t, "verdict": res.verdict, "backend": res.backend,
                 "cells_checked": sum(res.checked.values())}
    print(f"checker on the network's certificate: {check['verdict']} in {check['wall_s']:.1f} s ({check['backend']})")
    out = {"proofs": rows, "checker_network": check, "cpus": os.cpu_count(), "load_start": load0,
           "load_end": os.getloadavg()}
    OUT.write_text(json.dumps(out, indent=2) + "\n")
    print(f"load {load0[0]:.1f} -> {out['load_end'][0]:.1f}; wrote {OUT}")
    return out


if __name__ == "__main__":
    main()
