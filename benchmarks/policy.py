"""Cost of a policy of both readings against vehicle 3a's connection: build, simulate, attractor.

Usage::

    python -m benchmarks.policy             # prints a table, writes benchmarks/policy.json

Rows, side by side in one run (fresh disk cache): F = 3 - s (a Connection), the same as the
wiring ``bv.wiring("3a", k=1, c=3)`` (a Policy on the SIMD kernels), the same as a network
(a 2-2 Gemm, ``NetworkPolicy``: the compiled CasADi path), and a 2-64-64-2 tanh network (SB3's
default MlpPolicy size). For each: the first ``bv.simulate`` of 1000 start poses x 400 Euler steps
(builds and compiles), the best of three repeats, and ``bv.attractor`` (the reduced-map fixed
points for a policy; the rest circle for the connection). Ratios are to the connection's row.
"""

from __future__ import annotations

import json
import os
import tempfile
import time
from pathlib import Path

import numpy as np

OUT = Path(__file__).resolve().parent / "policy.json"


def main() -> None:
    os.environ.setdefault("BVTHEORY_CACHE", tempfile.mkdtemp(prefix="bv-policy-"))
    import bvtheory as bv
    from bvtheory.network import NetworkPolicy

    S = bv.inverse_square()
    rng = np.random.default_rng(0)
    big = NetworkPolicy.from_layers([
        {"weights": rng.normal(0, 0.5, (64, 2)), "bias": rng.normal(0, 0.5, 64), "activation": "tanh"},
        {"weights": rng.normal(0, 0.2, (64, 64)), "bias": rng.normal(0, 0.2, 64), "activation": "tanh"},
        {"weights": rng.normal(0, 0.2, (2, 64)), "bias": [0.5, 0.5], "activation": "identity"}])
    cases = [("connection F = 3 - s", bv.linear(s0=3.0)),
             ("wiring 3a, k = 1, c = 3", bv.wiring("3a", k=1.0, c=3.0)),
             ("network 2-2 (Gemm of 3 - s)", NetworkPolicy.from_layers(
                 [{"weights": [[-1.0, 0.0], [0.0, -1.0]], "bias": [3.0, 3.0], "activation": "identity"}])),
             ("network 2-64-64-2 tanh", big)]
    poses = bv.sample_start_poses(np.random.default_rng(1), 1000)
    rows = []
    for name, ctl in cases:
        veh = bv.Vehicle(S, ctl)
        t0 = time.perf_counter()
        bv.simulate(veh, poses, 20.0)
        first = time.perf_counter() - t0
        rep = []
        for _ in range(3):
            t0 = time.perf_counter()
            bv.simulate(veh, poses, 20.0)
            rep.append(time.perf_counter() - t0)
        t0 = time.perf_counter()
        bv.attractor(veh)
        att = time.perf_counter() - t0
        rows.append({"controller": name, "simulate_first_s": first, "simulate_repeat_s": min(rep), "attractor_s": att})
    base = rows[0]
    for r in rows:
        r["simulate_repeat_ratio"] = r["simulate_repeat_s"] / base["simulate_repeat_s"]
        r["simulate_first_ratio"] = r["simulate_first_s"] / base["simulate_first_s"]
    out = {"load_1min": os.getloadavg()[0], "poses": 1000, "steps": 400, "rows": rows}
    OUT.write_text(json.dumps(out, indent=1) + "\n")
    print(f"load {out['load_1min']:.1f}; 1000 poses x 400 Euler steps")
    print(f"{'controller':32s} {'first s':>8s} {'repeat s':>9s} {'x conn':>7s} {'attractor s':>12s}")
    for r in rows:
        print(f"{r['controller']:32s} {r['simulate_first_s']:8.2f} {r['simulate_repeat_s']:9.3f} "
              f"{r['simulate_repeat_ratio']:7.1f} {r['attractor_s']:12.2f}")


if __name__ == "__main__":
    main()
