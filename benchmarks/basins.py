"""The measurements behind the basin classifier's thresholds and default horizon (``bvtheory._basins``).

Usage::

    python -m benchmarks.basins     # about half a minute

1. **Thresholds.** 1000 start poses of the paper's square (seed 0), inverse-square stimulus,
   F = 3.5 - s, delta = 0.2, d = 0.2 and d = 0.05: the attractor fraction for t_final = 15, 30,
   60 and for each threshold (``NEAR_DELTAS``, ``STILL_PATH_DELTAS``, ``LEFT_FACTOR``) halved and
   doubled, one at a time, at t_final = 30.
2. **Horizon.** The slow controller F = 0.1 (3.5 - s) (delta = 0.2, d = 0.02, 200 poses, seed 0):
   the class counts at the fixed t_final = 30 and 60 and with the default horizon (``t_final=None``,
   extended in chunks), and the horizon it used.

Prints the numbers; ``benchmarks/README.md`` ("Basins") quotes them.
"""

from __future__ import annotations

import importlib

import bvtheory as bv

#: The thresholds varied, each halved and doubled around its default.
THRESHOLDS = ("NEAR_DELTAS", "STILL_PATH_DELTAS", "LEFT_FACTOR")


def main() -> None:
    mod = importlib.import_module("bvtheory._basins")
    S = bv.inverse_square()
    for d in (0.2, 0.05):
        veh = bv.Vehicle(S, bv.linear(s0=3.5), delta=0.2, d=d)
        fractions = {f"t_final={t:g}": bv.basins(veh, n=1000, seed=0, t_final=t).fractions["attractor"]
                     for t in (15.0, 30.0, 60.0)}
        for name in THRESHOLDS:
            default = getattr(mod, name)
            for factor in (0.5, 2.0):
                setattr(mod, name, default * factor)
                try:
                    b = bv.basins(veh, n=1000, seed=0, t_final=30.0)
                finally:
                    setattr(mod, name, default)
                fractions[f"{name} x {factor:g}"] = b.fractions["attractor"]
        print(f"F = 3.5 - s, delta = 0.2, d = {d:g}: attractor fraction")
        for k, v in fractions.items():
            print(f"  {k:24s} {v:.3f}")
    slow = bv.Vehicle(S, bv.linear(3.5, 0.1), delta=0.2, d=0.02)
    print("F = 0.1 (3.5 - s), delta = 0.2, d = 0.02, 200 poses:")
    for t in (30.0, 60.0):
        print(f"  t_final = {t:g}: {bv.basins(slow, n=200, seed=0, t_final=t).counts}")
    b = bv.basins(slow, n=200, seed=0)
    print(f"  default horizon: {b.counts}, horizon {b.horizon}")


if __name__ == "__main__":
    main()
