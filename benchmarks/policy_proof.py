"""Cost of the proved basin of a network policy against the same proof for F = 3 - s.

Usage::

    python -m benchmarks.policy_proof       # prints a table, writes benchmarks/policy_proof.json

Rows, side by side in one run (fresh disk cache; inverse-square stimulus, delta 0.2, d 0.05):
``bv.prove_basin`` in two modes (:data:`MODES`: a fixed grid of 16 x 16 base cells refined at most
two levels, ``resolution=16, max_depth=2``, and the defaults, which refine until at most 1% is
unresolved), for F = 3 - s (a Connection), the same as a 2-2 network (an ONNX-like Gemm), a
2-64-64-2 tanh policy (SB3's default MlpPolicy size) added to 3 - s on each side, so that it has
an attracting rest pose to reach, and the same network with its output layer zero (the vehicle
of F = 3 - s exactly, every layer still evaluated: the same cells and steps, so its ratio is the
network's cost alone, where the random output layer's vehicle circles and needs more steps);
each on the compiled interval engine (the default; a network's enclosures in generated C,
:mod:`bvtheory.proofs._cnetwork`) and, for F = 3 - s and the 2-64-64-2 policy, on the NumPy
engine (the reference, on the fixed grid only). The first call of each proof builds the map's
programs and compiles the engine into the fresh cache (``first_seconds``); then the proof is timed
:data:`REPEATS` more times on the compiled engine (once on the NumPy engine) and the least time is
reported (``seconds``; on a shared 2-core machine one run of a 30 ms proof is mostly noise).
Ratios are to the connection's row on the compiled engine: of the time, and of the interval Euler
steps (which do not depend on the load). Then, untimed (:func:`output_scales`), the same policy with
its output layer scaled by each of :data:`OUTPUT_SCALES` on the fixed grid: the radii of the
vehicle's circles about the source (saddles, from ``bv.attractor``), the proof's cells, steps and
fractions; the steps grow as the inner saddle circle moves in towards the rest pose. Last
(:func:`checker_sample`), the independent checker's time per cell on :data:`CHECK_SAMPLE` random
cells of the fixed-grid certificate of F = 3 - s and of the 2-64-64-2 policy.
"""

from __future__ import annotations

import json
import os
import tempfile
import time
from pathlib import Path

import numpy as np

OUT = Path(__file__).resolve().parent / "policy_proof.json"
#: The proofs timed: (name, keyword arguments of bv.prove_basin).
MODES = (("grid 16, depth 2", {"resolution": 16, "max_depth": 2}), ("defaults", {}))
#: Timed runs of each proof on the compiled engine after the first call (the least is reported).
REPEATS = 5
#: Cells of each fixed-grid certificate the independent checker re-verifies, drawn at random
#: (``bv.verify_certificate(sample=...)``), for its time per cell.
CHECK_SAMPLE = 20
#: Scales of the 2-64-64-2 policy's output layer whose proofs on the fixed grid are counted (not
#: timed): where the vehicle circles, and what that costs in cells and interval steps.
OUTPUT_SCALES = (0.0, 0.01, 0.1, 0.3, 0.6, 1.0)


def tanh_policy(hidden: int = 64, seed: int = 0, output: float = 1.0):  # type: ignore[no-untyped-def]
    """v = 3 - s + W3 tanh(W2 tanh(W1 s + b1) + b2) + b3 on each side: a 2-h-h-2 tanh network
    (plus the readings' affine map), not symmetric between the sides; ``output`` scales the output
    layer (W3, b3): 0 gives F = 3 - s through every layer."""
    from bvtheory.network import NetworkPolicy

    rng = np.random.default_rng(seed)
    ops = [["affine", 0, rng.normal(0, 0.5, (hidden, 2)).tolist(), rng.normal(0, 0.5, hidden).tolist()],
           ["act", 1, "tanh"],
           ["affine", 2, (rng.normal(0, 1.0, (hidden, hidden)) / np.sqrt(hidden)).tolist(),
            rng.normal(0, 0.2, hidden).tolist()],
           ["act", 3, "tanh"],
           ["affine", 4, (output * rng.normal(0, 0.05, (2, hidden)) / np.sqrt(hidden)).tolist(),
            [0.01 * output, -0.01 * output]],
           ["affine", 0, [[-1.0, 0.0], [0.0, -1.0]], [3.0, 3.0]],
           ["add", 5, 6]]
    return NetworkPolicy(ops)


def output_scales() -> list[dict]:
    """Cells and interval steps of the fixed-grid proof of :func:`tanh_policy` at each output scale
    of :data:`OUTPUT_SCALES`, with the radii of its circles (the Euler map's relative equilibria)."""
    import bvtheory as bv

    out = []
    for scale in OUTPUT_SCALES:
        veh = bv.Vehicle(bv.inverse_square(), tanh_policy(output=scale))
        att = bv.attractor(veh)
        pr = bv.prove_basin(veh, attractor=att, **dict(MODES[0][1]))
        circles = sorted(fp.r for fp in att.fixed_points if fp.form == "euler" and not fp.rest)
        out.append({"output_scale": scale, "circle_radii": circles, "reach": pr.reach, "leave": pr.leave,
                    "unresolved": pr.unresolved, "cells": int(pr.stats["pushed"]), "steps": int(pr.stats["steps"]),
                    "target_rho": None if pr.target is None else pr.target.rho})
        print(json.dumps(out[-1]), flush=True)
    return out


def checker_sample(cases: list[tuple[str, object]]) -> list[dict]:
    """The checker's wall time per cell on :data:`CHECK_SAMPLE` random labelled cells of each case's
    fixed-grid certificate (a spot check: verdict "sampled"; every claim confirmed or not)."""
    import bvtheory as bv

    out = []
    with tempfile.TemporaryDirectory(prefix="bv-policy-cert-") as tmp:
        for name, ctl in cases:
            veh = bv.Vehicle(bv.inverse_square(), ctl)
            pr = bv.prove_basin(veh, **dict(MODES[0][1]))
            path = pr.save(Path(tmp) / "cert.json")
            t0 = time.perf_counter()
            res = bv.verify_certificate(path, sample=CHECK_SAMPLE, seed=0)
            dt = time.perf_counter() - t0
            out.append({"controller": name, "cells": int(pr.stats["pushed"]), "sample": CHECK_SAMPLE,
                        "seconds": dt, "seconds_per_cell": dt / CHECK_SAMPLE, "verdict": res.verdict,
                        "failures": len(res.failures), "backend": res.backend})
            print(json.dumps(out[-1]), flush=True)
    return out


def main() -> None:
    os.environ.setdefault("BVTHEORY_CACHE", tempfile.mkdtemp(prefix="bv-policy-proof-"))
    import bvtheory as bv
    from bvtheory.network import NetworkPolicy

    load0 = os.getloadavg()[0]
    S = bv.inverse_square()
    cases = [("connection F = 3 - s", bv.linear(s0=3.0)),
             ("connection F = 3 - s, NumPy engine", bv.linear(s0=3.0)),
             ("network 2-2 (Gemm of 3 - s)", NetworkPolicy.from_layers(
                 [{"weights": [[-1.0, 0.0], [0.0, -1.0]], "bias": [3.0, 3.0], "activation": "identity"}])),
             ("network 2-64-64-2 tanh + (3 - s)", tanh_policy()),
             ("network 2-64-64-2 tanh + (3 - s), NumPy engine", tanh_policy()),
             ("network 2-64-64-2 tanh, output layer 0, + (3 - s)", tanh_policy(output=0.0))]
    rows = []
    for name, ctl in cases:
        veh = bv.Vehicle(S, ctl)
        att = bv.attractor(veh)
        row: dict = {"controller": name}
        for mode, kw in MODES:
            if "NumPy engine" in name:
                if kw.get("max_depth") is None:   # the defaults on the NumPy engine: minutes
                    continue
                kw = {**kw, "backend": "numpy"}
            t0 = time.perf_counter()
            bv.prove_basin(veh, attractor=att, **kw)           # builds the map's programs, compiles
            first = time.perf_counter() - t0
            times = []
            for _ in range(1 if "NumPy engine" in name else REPEATS):
                t0 = time.perf_counter()
                pr = bv.prove_basin(veh, attractor=att, **kw)
                times.append(time.perf_counter() - t0)
            row[mode] = {"seconds": min(times), "first_seconds": first, "runs": len(times), "reach": pr.reach,
                         "leave": pr.leave,
                         "unresolved": pr.unresolved, "cells": int(pr.stats["pushed"]),
                         "steps": int(pr.stats["steps"]), "engine": pr.stats["engine"],
                         "target_rho": None if pr.target is None else pr.target.rho}
            print(json.dumps({name: {mode: row[mode]}}), flush=True)
        rows.append(row)
    base = rows[0]
    for r in rows:
        for mode, _ in MODES:
            if mode in r:
                r[mode]["ratio"] = r[mode]["seconds"] / base[mode]["seconds"]
                r[mode]["steps_ratio"] = r[mode]["steps"] / base[mode]["steps"]
    out = {"load_1min": load0, "rows": rows, "output_scales": output_scales(),
           "checker_sample": checker_sample([("connection F = 3 - s", bv.linear(s0=3.0)),
                                             ("network 2-64-64-2 tanh + (3 - s)", tanh_policy())])}
    OUT.write_text(json.dumps(out, indent=1) + "\n")
    print(f"load {out['load_1min']:.1f}")
    print(f"{'controller':48s} {'grid':11s} {'first s':>8s} {'s':>8s} {'x conn':>7s} {'steps':>7s} {'reach':>7s} "
          f"{'unres':>7s} {'cells':>6s} {'engine':>6s}")
    for r in rows:
        for mode, _ in MODES:
            if mode not in r:
                continue
            m = r[mode]
            print(f"{r['controller']:48s} {mode:11s} {m['first_seconds']:8.2f} {m['seconds']:8.2f} {m['ratio']:7.1f} "
                  f"{m['steps']:7d} {m['reach']:7.4f} {m['unresolved']:7.4f} {m['cells']:6d} {m['engine']:>6s}")


if __name__ == "__main__":
    main()
