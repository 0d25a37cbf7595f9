"""Cost of ``bv.check`` for controllers learned elsewhere: tables and networks.

Usage::

    python -m benchmarks.foreign            # prints a table, writes benchmarks/foreign.json

For each connection: the first ``bv.check(veh, basin_samples=0)`` (proofs of (i)-(iii), zero
crossing, attractor; the first of each structure builds its numeric forms) and the best of three
repeats; for the 2 x 64 network also the check with the default 200 basin samples, first call
(builds and compiles the roll-out, into a fresh disk cache) and a repeat. The tables sample
3.5 - s - 0.1 sin(2 s) (decreasing) at n readings on [0, 4]; the networks are the decreasing
1-h-h-1 tanh nets of ``tests/test_mlp.py`` (positive inner, negative output weights). All pass.

The proof of a two-reading network policy's basin (a 2-64-64-2 tanh policy against the same
proof for F = 3 - s, side by side) is ``python -m benchmarks.policy_proof``; this benchmark
prints that row from ``benchmarks/policy_proof.json`` at its end (it does not re-run it).
"""

from __future__ import annotations

import json
import os
import tempfile
import time
from pathlib import Path

import numpy as np

OUT = Path(__file__).resolve().parent / "foreign.json"


def _net(hidden: int, seed: int = 0):  # type: ignore[no-untyped-def]
    import bvtheory as bv

    rng = np.random.default_rng(seed)
    W1, b1 = rng.uniform(0.2, 1.0, (hidden, 1)), rng.uniform(-2, 2, hidden)
    W2, b2 = rng.uniform(0, 1, (hidden, hidden)) / hidden, rng.normal(0, 0.1, hidden)
    W3 = -rng.uniform(0.5, 1.5, (1, hidden)) / np.sqrt(hidden)

    def net(b3: float) -> bv.MLP:
        return bv.MLP([{"weights": W1, "bias": b1, "activation": "tanh"},
                       {"weights": W2, "bias": b2, "activation": "tanh"},
                       {"weights": W3, "bias": [b3], "activation": "identity"}])

    return net(-float(net(0.0)(3.5)))


def _time(veh, **kw) -> tuple[float, object]:  # type: ignore[no-untyped-def]
    import bvtheory as bv

    t0 = time.perf_counter()
    out = bv.check(veh, **kw)
    return time.perf_counter() - t0, out


def main() -> None:
    os.environ.setdefault("BVTHEORY_CACHE", tempfile.mkdtemp(prefix="bv-foreign-"))
    import bvtheory as bv

    S = bv.inverse_square()
    cases = []
    for n in (9, 65, 513):
        s = np.linspace(0.0, 4.0, n)
        cases.append((f"table pchip n={n}", bv.Tabulated(s, 3.5 - s - 0.1 * np.sin(2 * s))))
    for h in (16, 64, 128):
        F = _net(h)
        cases.append((f"mlp 1-{h}-{h}-1 ({F.n_weights} weights)", F))
    rows = []
    for name, F in cases:
        veh = bv.Vehicle(S, F)
        first, rep = _time(veh, basin_samples=0)
        again = min(_time(veh, basin_samples=0)[0] for _ in range(3))
        row = {"connection": name, "passed": rep.passed, "first_s": first, "repeat_s": again}  # type: ignore[attr-defined]
        if "1-64-64-1" in name:
            row["basin200_first_s"] = _time(veh)[0]
            row["basin200_repeat_s"] = _time(veh)[0]
        rows.append(row)
        print(json.dumps(row))
    load = os.getloadavg()[0]
    OUT.write_text(json.dumps({"load_1min": load, "rows": rows}, indent=1) + "\n")
    print(f"load average {load:.1f}; wrote {OUT}")
    _policy_proof_row()


def _policy_proof_row() -> None:
    """The network policy's proof against F = 3 - s, from benchmarks/policy_proof.json."""
    path = OUT.with_name("policy_proof.json")
    if not path.exists():
        print("policy proof: run `python -m benchmarks.policy_proof`")
        return
    rows = {r["controller"]: r for r in json.loads(path.read_text())["rows"]}
    for name in ("connection F = 3 - s", "network 2-64-64-2 tanh + (3 - s)",
                 "network 2-64-64-2 tanh, output layer 0, + (3 - s)"):
        if name in rows:
            for mode, m in rows[name].items():
                if isinstance(m, dict):
                    print(f"policy proof ({path.name}): {name}, {mode}: {m['seconds']:.2f} s, "
                          f"{m['ratio']:.1f} x the connection's, engine {m['engine']}")


if __name__ == "__main__":
    main()
