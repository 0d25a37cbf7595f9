r"""The start-set fractions of a version-2 certificate, recomputed in arb.

The start set: positions uniform in the square [-h, h]^2 around the source, headings uniform
within s of the source direction (the density :func:`bvtheory.basins` samples). In (r, alpha) a
cell [r0, r1] x [a0, a1] has measure

.. math:: \frac{(D(r_1) - D(r_0))\, |[a_0, a_1] \cap [-s, s]|}{4 h^2 \cdot 2 s},

D(R) the area of the disk of radius R in the square (closed form: the disk minus four circular
segments), because position and heading error are independent under that density. Pose cells have
no closed form: lower bounds on sub-rectangles (:mod:`bvtheory.certificates._pose_v2`).
"""

from __future__ import annotations

from typing import Any

import numpy as np

from . import _balls as B

#: Tolerance of the recomputed fractions against the claimed (float sums of cell measures).
FRACTION_TOL = 1e-9


def disk_in_square(R: Any, h: Any) -> Any:
    """Area of the disk of radius R in the square [-h, h]^2 (both centred at the source), in arb."""
    arb = type(R)
    if R <= h:
        return arb.pi() * R * R
    if R * R >= 2 * h * h:
        return 4 * h * h
    c = (h / R).acos()
    return arb.pi() * R * R - 4 * (R * R * c - h * (R * R - h * h).sqrt())


def fractions(chk: Any) -> dict:
    """The claimed fractions against the recomputed start-set measures ((r, alpha); a pose
    certificate gets only the common checks here)."""
    f = chk.fails
    claimed = {k: float(chk.meta["fractions"][k]) for k in ("reach", "leave", "unresolved")}
    out: dict[str, Any] = {"claimed": claimed}
    if abs(claimed["reach"] + claimed["leave"] + claimed["unresolved"] - 1.0) > FRACTION_TOL:
        f.fail("fractions", "the claimed fractions do not add up to 1")
    if chk.coords == "pose":
        return out      # the caller: bvtheory.certificates._pose_v2.pose_fractions
    arb = B.flint().arb
    h = float(chk.meta["half_width"])
    s = float(chk.meta["heading_spread"])
    with B.flint().ctx.workprec(B.PRECISION):
        hb, sb = arb(h), arb(s)
        ur, inv = np.unique(np.concatenate([chk.lo[:, 0], chk.hi[:, 0]]), return_inverse=True)
        area = [disk_in_square(arb(float(R)), hb) for R in ur]
        n = chk.lo.shape[0]
        i0, i1 = inv[:n], inv[n:]
        sums = {0: arb(0), 1: arb(0), 2: arb(0)}
        a0 = np.maximum(chk.lo[:, 1], -s)
        a1 = np.minimum(chk.hi[:, 1], s)
        for c in np.flatnonzero(a1 > a0):
            da = arb(float(a1[c])) - float(a0[c])
            sums[int(chk.label[c])] += (area[i1[c]] - area[i0[c]]) * da
        total = 4 * hb * hb * 2 * sb
        rec = {name: sums[code] / total for code, name in ((1, "reach"), (2, "leave"), (0, "unresolved"))}
    out["recomputed"] = {k: [float(v.lower()), float(v.upper())] for k, v in rec.items()}
    for k, v in rec.items():
        if not (float(v.lower()) - FRACTION_TOL <= claimed[k] <= float(v.upper()) + FRACTION_TOL):
            f.fail("fractions", f"claimed {k} fraction {claimed[k]:.12g} differs from the recomputed start-set measure "
                                f"{float(v.mid()):.12g} of the {k} cells")
    f.ok("fractions")
    return out


__all__ = ["FRACTION_TOL", "disk_in_square", "fractions"]
