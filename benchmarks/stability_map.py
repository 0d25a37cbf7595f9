"""Wall time of the proved stability map with 1 and 2 worker processes, side by side in one run.

Usage::

    python -m benchmarks.stability_map              # notebook 02's 11 x 11 map, 2 workers then 1
    python -m benchmarks.stability_map --quick      # a 4 x 4 corner of it
    python -m benchmarks.stability_map --out FILE   # the JSON result elsewhere (default benchmarks/stability_map.json)

The map is notebook 02's: ``bv.proved_stability_map(bv.inverse_square(), S0, RATIOS, d=0.2,
decide=0.9)`` with S0 = 1.5, 1.75, ..., 3.75, 3.95 and RATIOS = 11 values of delta/d from 0.25 to 8,
a factor sqrt(2) apart. It runs once unmeasured (so every interval engine and roll-out is compiled
and on disk), then with 2 workers and with 1, and the result records both wall times, their ratio,
the workers' summed seconds, the answers (pass / fail / neither, no rest circle) and whether the two
runs gave the same map (they must: only the timing may differ). The machine is shared: the load
averages are recorded beside the numbers, and only the ratio within one run means much.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
from pathlib import Path

import numpy as np

import bvtheory as bv
from bvtheory.threads import available_cpus

OUT = Path(__file__).with_name("stability_map.json")
S0_VALUES = np.array([*np.arange(1.5, 3.8, 0.25), 3.95])
RATIOS = np.geomspace(0.25, 8.0, 11)
D = 0.2
TIMING = ("seconds", "wall_seconds", "workers", "scheduler")


def run(s0: np.ndarray, ratios: np.ndarray, n_jobs: int) -> bv.StabilityMap:
    return bv.proved_stability_map(bv.inverse_square(), s0, ratios, d=D, decide=0.9, n_jobs=n_jobs, progress=True)


def main(argv: list[str] | None = None) -> dict:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="a 4 x 4 corner of the map")
    ap.add_argument("--out", type=Path, default=OUT)
    args = ap.parse_args(argv)
    s0, ratios = (S0_VALUES[-4:], RATIOS[4:8]) if args.quick else (S0_VALUES, RATIOS)
    warm = run(s0, ratios, 2)
    load0 = os.getloadavg()
    maps = {n: run(s0, ratios, n) for n in (2, 1)}
    same = all({k: v for k, v in m.to_dict().items() if k not in TIMING}
               == {k: v for k, v in warm.to_dict().items() if k not in TIMING} for m in maps.values())
    out = {"machine": platform.platform(), "cpus": os.cpu_count(), "cpus_available": available_cpus(),
           "load_start": load0, "load_end": os.getloadavg(), "grid": [len(s0), len(ratios)], "d": D,
           "s0_values": s0.tolist(), "ratio_values": ratios.tolist(), "counts": warm.counts,
           "same_map_for_1_and_2_workers": same,
           "runs": {str(n): {"workers": m.workers, "wall_seconds": m.wall_seconds,
                             "worker_seconds": float(m.seconds.sum()),
                             "median_point_seconds": float(np.median(m.seconds))} for n, m in maps.items()},
           "wall_ratio_1_to_2_workers": maps[1].wall_seconds / maps[2].wall_seconds,
           "map": warm.to_dict()}
    for n, r in out["runs"].items():
        print(f"{n} worker(s): {r['wall_seconds']:.1f} s wall, {r['worker_seconds']:.1f} s in the workers")
    print(f"1 worker / 2 workers: {out['wall_ratio_1_to_2_workers']:.2f}x; same map: {same}; answers {warm.counts}")
    args.out.write_text(json.dumps(out, indent=2) + "\n")
    print(f"load averages {load0} -> {out['load_end']}; wrote {args.out}")
    return out


if __name__ == "__main__":
    main()
