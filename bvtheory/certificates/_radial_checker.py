r"""An independent checker of basin certificates (``BasinProof.save``; format in ``docs/proofs.md``, this
checker in ``docs/proofs-continuous.md``).

:func:`check_radial_certificate` re-verifies, without the prover's code, what an (r, alpha)
certificate claims:

1. **Enclosures.** For every cell (or a random sample, ``all_cells=False``) an interval evaluation
   of f^k on the cell, in python-flint's ``arb`` ball arithmetic, lies inside the claimed
   ``[image_lo, image_hi]`` (alpha modulo 2 pi); with ``stays`` every inner iterate has
   r <= r_max. Where the evaluation of the whole cell is too wide, the cell is bisected (the
   union of the sub-boxes' enclosures encloses the cell's image, so this is sound).
2. **Reach labels**: ``stays``, the image inside N (rank 0) or inside N united with the reach
   cells of smaller rank, never outside D.
3. **Leave labels**: the image outside D, or some inner iterate outside D (rank 0, recomputed
   here), or the image inside "outside D" united with the leave cells of smaller rank.
4. **Target**: q = sup over the bounding box B of N of ||A Df(B) A^{-1}||_inf (A = ``T_inv``,
   A^{-1} its exact inverse in arb) is at most the claimed q < 1, and
   |A (f(z*) - z*)|_inf <= (1 - q) rho.
5. **Fractions**: the start-set measure of the reach / leave / unresolved cells, and that the
   cells tile the domain (without that, "every cell meeting the image" proves nothing).

The map is :class:`bvtheory.certificates._radial_map.ArbRadialMap`, composed from the model in
arb (ball arithmetic with proved enclosures: nothing relies on the platform's libm).
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from ._arb import PRECISION, float_below, load_flint
from ._format import LABELS, Certificate, finite_number, need_field, read_certificate
from ._radial_map import ArbRadialMap, Box
from ._report import DEFAULT_SAMPLE, CertificateCheck, Failures

#: Bisection of a cell whose whole-cell enclosure does not fit the claim: at most this many
#: halvings per side, and at most MAX_SUBBOXES sub-boxes in all (only failing sub-boxes are split).
MAX_DEPTH = 26
MAX_SUBBOXES = 16384
#: Alpha coordinates within this of +-pi are the domain's edge (a prover's lo + i h rounds a few ulps off).
PI_SNAP = 8 * math.ulp(math.pi)
#: Tolerance of the recomputed start-set fractions against the claimed ones (the claims are
#: floating-point sums of cell measures).
FRACTION_TOL = 1e-9
#: The target box B is bisected adaptively where the Jacobian bound exceeds the claimed q: at most
#: TARGET_DEPTH halvings per side and TARGET_BUDGET Jacobian evaluations.
TARGET_DEPTH = 9
TARGET_BUDGET = 60000


def _inside(x: Any, lo: float, hi: float) -> bool:
    """The ball x lies in [lo, hi] (exact comparison of its endpoints)."""
    return bool(x.lower() >= lo) and bool(x.upper() <= hi)


def _outside(z: Box, lo: Sequence[float], hi: Sequence[float], two_pi: Any) -> bool:
    """The ball z certainly lies outside the box [lo, hi] (alpha modulo 2 pi)."""
    if z.r.upper() < lo[0] or z.r.lower() > hi[0]:
        return True
    if hi[1] - lo[1] >= 2 * math.pi:
        return False
    m0 = round((0.5 * (lo[1] + hi[1]) - float(z.a.mid())) / (2 * math.pi))
    return all(bool((z.a + m * two_pi).upper() < lo[1]) or bool((z.a + m * two_pi).lower() > hi[1])
               for m in (m0 - 2, m0 - 1, m0, m0 + 1, m0 + 2))


def _inside_mod(x: Any, lo: float, hi: float, two_pi: Any) -> bool:
    """x + 2 pi m lies in [lo, hi] for some integer m (alpha is periodic). A claim [lo, hi] of
    length at least 2 pi covers the whole circle: every x is inside it."""
    if ((x * 0 + hi) - lo - two_pi).lower() >= 0:
        return True
    mid = 0.5 * (lo + hi) - float(x.mid())
    m0 = round(mid / (2 * math.pi))
    return any(_inside(x + m * two_pi, lo, hi) for m in (m0 - 1, m0, m0 + 1))


class RadialChecker:
    """One verification run (see :func:`check_radial_certificate`)."""

    def __init__(self, cert: Certificate, fails: Failures) -> None:
        from ..vehicle import Vehicle

        self.cert, self.fails = cert, fails
        meta, arr = cert.meta, cert.arrays
        dom = need_field(meta, "domain")
        self.dom_lo = [finite_number(v, "domain.lo") for v in need_field(dom, "lo", "domain")]
        self.dom_hi = [finite_number(v, "domain.hi") for v in need_field(dom, "hi", "domain")]
        if len(self.dom_lo) != 2 or len(self.dom_hi) != 2:
            raise ValueError("certificate `domain` must have two coordinates")
        self.r_max = self.dom_hi[0]
        self.lo = np.array(arr["lo"], float)
        self.hi = np.array(arr["hi"], float)
        # alpha edges computed as lo + i h may round a few ulps past +-pi: snap them to the float pi;
        # the high edge cell is then evaluated up to 2 pi - float(pi), so that with the low edge cell
        # (from the float -pi) the cells cover the circle (ArbRadialMap.iterate)
        for x in (self.lo[:, 1], self.hi[:, 1]):
            near = np.abs(np.abs(x) - math.pi) <= PI_SNAP
            x[near] = np.sign(x[near]) * math.pi
        self.ilo = np.asarray(arr["image_lo"], float)
        self.ihi = np.asarray(arr["image_hi"], float)
        self.k = np.asarray(arr["k"], np.int64)
        self.stays = np.asarray(arr["stays"], bool)
        self.label = np.asarray(arr["label"], np.int64)
        self.rank = np.asarray(arr["rank"], np.int64)
        try:
            self.vehicle = Vehicle.from_dict(meta["vehicle"])
        except (ValueError, TypeError, KeyError) as exc:
            raise ValueError(f"certificate `vehicle` is not a valid vehicle: {exc}") from None
        self.dt = finite_number(meta["dt"], "dt")
        self.map = ArbRadialMap(self.vehicle, self.dt)
        self.arb = self.map.arb
        self.two_pi = 2 * self.map.pi
        self.inner_exit: dict[int, bool] = {}

    # ---------------------------------------------------------------- structure and tiling
    def structure(self) -> bool:
        f = self.fails
        ok = True
        if self.dom_lo[0] != 0.0 or self.dom_lo[1] != -math.pi or self.dom_hi[1] != math.pi or not self.r_max > 0:
            f.fail("structure", f"the domain must be [0, r_max] x [-pi, pi], got lo {self.dom_lo}, hi {self.dom_hi}")
            return False
        bad = np.flatnonzero(~np.all(self.lo < self.hi, axis=1))
        if bad.size:
            f.fail("structure", f"cell {bad[0]} is empty or degenerate (lo {self.lo[bad[0]].tolist()}, hi "
                                f"{self.hi[bad[0]].tolist()}); {bad.size} such cell(s)", int(bad[0]))
            ok = False
        out = np.flatnonzero(np.any(self.lo < self.dom_lo, axis=1) | np.any(self.hi > self.dom_hi, axis=1))
        if out.size:
            f.fail("structure", f"cell {out[0]} lies outside the domain; {out.size} such cell(s)", int(out[0]))
            ok = False
        for name, bad_mask, what in (
                ("k", self.k < 1, "k must be >= 1"),
                ("label", ~np.isin(self.label, (0, 1, 2)), "label must be 0, 1 or 2"),
                ("rank", (self.label == 0) != (self.rank == -1), "rank must be -1 exactly for unresolved cells"),
                ("rank", (self.label != 0) & (self.rank < 0), "reach/leave cells need a rank >= 0"),
                ("image", np.any(self.ilo > self.ihi, axis=1), "image_lo must be <= image_hi")):
            idx = np.flatnonzero(bad_mask)
            if idx.size:
                f.fail("structure", f"cell {idx[0]}: {what} (got {name} "
                                    f"{getattr(self, name if name != 'image' else 'ilo')[idx[0]].tolist()}); "
                                    f"{idx.size} such cell(s)", int(idx[0]))
                ok = False
        if ok:
            f.ok("structure")
        return ok

    def tiling(self) -> bool:
        """The cells tile the domain: every elementary rectangle of their edge grid is in exactly one."""
        ur = np.unique(np.concatenate([self.lo[:, 0], self.hi[:, 0]]))
        ua = np.unique(np.concatenate([self.lo[:, 1], self.hi[:, 1]]))
        self.ur, self.ua = ur, ua
        i0, i1 = np.searchsorted(ur, self.lo[:, 0]), np.searchsorted(ur, self.hi[:, 0])
        j0, j1 = np.searchsorted(ua, self.lo[:, 1]), np.searchsorted(ua, self.hi[:, 1])
        diff = np.zeros((len(ur), len(ua)), np.int64)
        np.add.at(diff, (i0, j0), 1)
        np.add.at(diff, (i0, j1), -1)
        np.add.at(diff, (i1, j0), -1)
        np.add.at(diff, (i1, j1), 1)
        count = diff.cumsum(0).cumsum(1)[:-1, :-1]
        if ur[0] != self.dom_lo[0] or ur[-1] != self.r_max or ua[0] != -math.pi or ua[-1] != math.pi:
            self.fails.fail("tiling", "the cells do not reach the edges of the domain")
            return False
        if np.any(count != 1):
            i, j = np.argwhere(count != 1)[0]
            what = "no cell" if count[i, j] == 0 else f"{count[i, j]} cells"
            self.fails.fail("tiling", f"the cells do not tile the domain: the point (r, alpha) = "
                                      f"({0.5 * (ur[i] + ur[i + 1]):.6g}, {0.5 * (ua[j] + ua[j + 1]):.6g}) lies in "
                                      f"{what}")
            return False
        owner = np.empty(count.shape, np.int64)
        for c in range(len(self.lo)):
            owner[i0[c]:i1[c], j0[c]:j1[c]] = c
        self.owner = owner
        self.fails.ok("tiling")
        return True

    # ---------------------------------------------------------------- the target
    def target(self) -> dict:
        arb, f = self.arb, self.fails
        t = need_field(self.cert.meta, "target")
        if t is None:   # nothing to reach (no rest circle): no cell may be labelled reach
            f.ok("target")
            return {"none": True}
        if need_field(t, "kind", "target") != "trapping-norm-box":
            raise ValueError(f"target `kind` must be 'trapping-norm-box', got {t['kind']!r}")
        zs = [finite_number(v, "target.z_star") for v in need_field(t, "z_star", "target")]
        A = np.array(need_field(t, "T_inv", "target"), float)
        T = np.array(need_field(t, "T", "target"), float)
        rho = finite_number(need_field(t, "rho", "target"), "target.rho")
        q = finite_number(need_field(t, "q", "target"), "target.q")
        if A.shape != (2, 2) or T.shape != (2, 2) or len(zs) != 2 or not np.all(np.isfinite(A)):
            raise ValueError("target `T`, `T_inv` must be 2x2 and `z_star` of length 2")
        self.zs, self.A, self.rho = zs, A, rho
        out: dict[str, Any] = {"q": q, "rho": rho, "z_star": zs}
        if not rho > 0:
            f.fail("target", f"target rho = {rho!r} must be > 0")
            return out
        if not q < 1:
            f.fail("target", f"target q = {q!r} is not < 1: no contraction")
        if not np.allclose(T @ A, np.eye(2), atol=1e-9):
            f.fail("target", "target T is not the inverse of T_inv")
        Aa = [[arb(float(A[i, j])) for j in range(2)] for i in range(2)]
        det = Aa[0][0] * Aa[1][1] - Aa[0][1] * Aa[1][0]
        if det.contains(0):
            f.fail("target", "target T_inv is singular")
            return out
        Ai = [[Aa[1][1] / det, -Aa[0][1] / det], [-Aa[1][0] / det, Aa[0][0] / det]]
        self.Ai = Ai
        # bounding box of N = z* + A^{-1} [-rho, rho]^2
        half = [(abs(Ai[i][0]) + abs(Ai[i][1])) * rho for i in range(2)]
        B = Box(arb(zs[0]) + arb(0, 1) * half[0], arb(zs[1]) + arb(0, 1) * half[1])
        out["box"] = [[float(B.r.lower()), float(B.r.upper())], [float(B.a.lower()), float(B.a.upper())]]
        if not (B.r.lower() > 0 and B.r.upper() <= self.r_max and B.a.lower() > -self.map.pi
                and B.a.upper() < self.map.pi):
            f.fail("target", f"the target N (bounding box {out['box']}) does not lie inside the domain")
            return out
        def norm_on(sub: Box, lower: bool = False) -> float:
            J = self.map.jacobian(sub)
            if J is None:
                return -math.inf if lower else math.inf
            # ||A J A^{-1}||_inf: largest row sum of |entries|
            AJ = [[Aa[i][0] * J[0][j] + Aa[i][1] * J[1][j] for j in range(2)] for i in range(2)]
            G = [[AJ[i][0] * Ai[0][j] + AJ[i][1] * Ai[1][j] for j in range(2)] for i in range(2)]
            rows = [abs(G[i][0]) + abs(G[i][1]) for i in range(2)]
            if lower:   # a certain lower bound of the norm (at a point: the norm there)
                return float_below(max(x.lower() for x in rows).lower()) if all(x.is_finite() for x in rows) \
                    else -math.inf
            return _up(max(float(x.upper()) for x in rows))

        # a point of B where the norm already exceeds the claim refutes it at once
        centre = Box(arb(float(B.r.mid())), arb(float(B.a.mid())))
        if norm_on(centre, lower=True) > q:
            out["q_bound"] = norm_on(centre)
            f.fail("target", f"target q = {q:.10g} is not a bound of ||T^-1 Df T||_inf over N's bounding box: at "
                             f"its centre z* the norm is {norm_on(centre, lower=True):.10g} (arb)")
            return out

        # adaptive: split (2 x 2) only the pieces whose bound exceeds the claimed q; the bound is the
        # largest over the final pieces (sup over B = max over a cover of B)
        todo = [(B, 0)]
        done: list[float] = []
        budget = TARGET_BUDGET
        while todo:
            sub, depth = todo.pop()
            v = norm_on(sub)
            budget -= 1
            if v <= q or depth >= TARGET_DEPTH or budget <= 0:
                done.append(v)
                continue
            todo.extend((piece, depth + 1) for piece in _split(sub, 2, arb))
        q_bound = max(done)
        out["q_bound"] = q_bound
        if not q_bound <= q:
            f.fail("target", f"target q = {q:.10g} is not a bound of ||T^-1 Df T||_inf over N's bounding box: "
                             f"recomputed in arb, the bound is {q_bound:.10g}")
        fz, _ = self.map.step(Box(arb(zs[0]), arb(zs[1])))
        u = [Aa[i][0] * (fz.r - zs[0]) + Aa[i][1] * (fz.a - zs[1]) for i in range(2)]
        offset = max(_up(float(abs(v).upper())) for v in u)
        allowed = (1 - arb(q)) * rho
        out["offset_bound"], out["offset_allowed"] = offset, float(allowed.lower())
        if not arb(offset) <= allowed:
            f.fail("target", f"target offset |T^-1 (f(z*) - z*)|_inf <= {offset:.3g} exceeds (1 - q) rho = "
                             f"{float(allowed.lower()):.3g}")
        f.ok("target")
        return out

    def box_in_target(self, lo: Sequence[float], hi: Sequence[float]) -> bool:
        """The box [lo, hi] (alpha modulo 2 pi) lies in N."""
        if not hasattr(self, "Ai"):
            return False
        arb = self.arb
        R = arb.union(arb(float(lo[0])), arb(float(hi[0]))) - self.zs[0]
        a = arb.union(arb(float(lo[1])), arb(float(hi[1]))) - self.zs[1]
        m0 = round(float(a.mid()) / (2 * math.pi))
        for m in (m0 - 1, m0, m0 + 1):
            am = a - m * self.two_pi
            if all(abs(float(self.A[i, 0]) * R + float(self.A[i, 1]) * am) <= self.rho for i in range(2)):
                return True
        return False

    # ---------------------------------------------------------------- enclosures
    def cell_box(self, c: int) -> tuple[list[float], list[float]]:
        return self.lo[c].tolist(), self.hi[c].tolist()

    @staticmethod
    def edges(lo: Sequence[float], hi: Sequence[float]) -> tuple[bool, bool]:
        return lo[1] == -math.pi, hi[1] == math.pi

    def verify_cell(self, c: int, need_exit: bool) -> str | None:
        """None if cell c's claims hold (bisecting where needed), else the reason they do not."""
        lo, hi = self.cell_box(c)
        ilo, ihi = self.ilo[c], self.ihi[c]
        stays, k = bool(self.stays[c]), int(self.k[c])
        budget = [MAX_SUBBOXES]
        worst: list[str] = []

        def one(blo: list[float], bhi: list[float], depth: int) -> bool:
            budget[0] -= 1
            steps = self.map.iterate(blo, bhi, k, self.edges(blo, bhi))
            why = None
            if steps is None:
                why = "its enclosure is not finite"
            else:
                z = steps[-1]
                if not (_inside(z.r, ilo[0], ihi[0]) and _inside_mod(z.a, ilo[1], ihi[1], self.two_pi)):
                    why = (f"f^{k} encloses to r in [{float(z.r.lower()):.10g}, {float(z.r.upper()):.10g}], alpha in "
                           f"[{float(z.a.lower()):.10g}, {float(z.a.upper()):.10g}], not inside the claimed image "
                           f"r [{ilo[0]:.10g}, {ihi[0]:.10g}], alpha [{ilo[1]:.10g}, {ihi[1]:.10g}] (mod 2 pi)")
                elif stays and not all(s.r.upper() <= self.r_max for s in steps):
                    j = next(i for i, s in enumerate(steps) if not s.r.upper() <= self.r_max) + 1
                    why = f"it claims to stay in r <= {self.r_max:g}, but f^{j} encloses to r up to " \
                          f"{float(steps[j - 1].r.upper()):.10g}"
                elif need_exit and not any(s.r.lower() > self.r_max for s in steps):
                    why = f"no iterate f^j, j <= {k}, is proved to lie outside r > {self.r_max:g}"
            if why is None:
                return True
            # a point of the box whose image is certainly outside the claim refutes it: no bisection
            mr, ma = 0.5 * (blo[0] + bhi[0]), 0.5 * (blo[1] + bhi[1])
            pt = self.map.iterate([mr, ma], [mr, ma], k)
            if pt is not None and _outside(pt[-1], ilo, ihi, self.two_pi):
                z = pt[-1]
                worst.append(f"the point (r, alpha) = ({mr:.10g}, {ma:.10g}) maps under f^{k} to r = "
                             f"{float(z.r.mid()):.10g}, alpha = {float(z.a.mid()):.10g}, outside the claimed image "
                             f"r [{ilo[0]:.10g}, {ihi[0]:.10g}], alpha [{ilo[1]:.10g}, {ihi[1]:.10g}] (mod 2 pi)")
                return False
            if depth >= MAX_DEPTH or budget[0] < 4:
                if not worst:
                    worst.append(f"on the sub-box r [{blo[0]:.10g}, {bhi[0]:.10g}] x alpha [{blo[1]:.10g}, "
                                 f"{bhi[1]:.10g}] {why}")
                return False
            mr, ma = 0.5 * (blo[0] + bhi[0]), 0.5 * (blo[1] + bhi[1])
            for sl, sh in (([blo[0], blo[1]], [mr, ma]), ([mr, blo[1]], [bhi[0], ma]),
                           ([blo[0], ma], [mr, bhi[1]]), ([mr, ma], [bhi[0], bhi[1]])):
                if not one(sl, sh, depth + 1):
                    return False
            return True

        if one(lo, hi, 0):
            return None
        return (f"cell {c} ({LABELS[int(self.label[c])]}, k = {k}): " + worst[0] if worst else
                f"cell {c}: its claims could not be verified within {MAX_SUBBOXES} sub-boxes")

    # ---------------------------------------------------------------- the graph
    def _columns(self, a_lo: float, a_hi: float) -> list[tuple[int, int]]:
        return periodic_index_ranges(self.ua, a_lo, a_hi)

    def _rows(self, r_lo: float, r_hi: float) -> tuple[int, int] | None:
        ur = self.ur
        ni = len(ur) - 1
        r_lo, r_hi = max(r_lo, 0.0), min(r_hi, self.r_max)
        if r_lo > r_hi:
            return None
        i0 = max(int(np.searchsorted(ur, r_lo, "left")) - 1, 0)
        i1 = min(int(np.searchsorted(ur, r_hi, "right")) - 1, ni - 1)
        return (i0, i1)

    def _worst_key(self, key: np.ndarray, c: int) -> tuple[int, int] | None:
        """The largest key over the elementary rectangles the image of cell c meets inside D, with the
        cell that holds it (None if the image lies outside D)."""
        rows = self._rows(self.ilo[c, 0], self.ihi[c, 0])
        if rows is None:
            return None
        best: tuple[int, int] | None = None
        for j0, j1 in self._columns(self.ilo[c, 1], self.ihi[c, 1]):
            sub = key[rows[0]:rows[1] + 1, j0:j1 + 1]
            flat = int(np.argmax(sub))
            i, j = np.unravel_index(flat, sub.shape)
            val = int(sub[i, j])
            if best is None or val > best[0]:
                best = (val, int(self.owner[rows[0] + i, j0 + j]))
        return best

    def graph(self) -> None:
        f = self.fails
        big = np.iinfo(np.int64).max // 2
        lab_owner = self.label[self.owner]
        rank_owner = self.rank[self.owner]
        in_n = self._elementary_in_target()
        reach_key = np.where(in_n, -1, np.where(lab_owner == 1, rank_owner, big))
        leave_key = np.where(lab_owner == 2, rank_owner, big)
        n_bad = {"reach": 0, "leave": 0}
        for ci in np.flatnonzero(self.label == 1):
            c = int(ci)
            rk = int(self.rank[c])
            why = None
            if not self.stays[c]:
                why = "a reach cell must claim `stays`"
            elif self.ihi[c, 0] > self.r_max:
                why = f"its image reaches r = {self.ihi[c, 0]:.10g} > r_max = {self.r_max:g} (outside D)"
            elif self.box_in_target(self.ilo[c], self.ihi[c]):
                pass
            elif rk == 0:
                why = "rank 0, but its image does not lie in the target N"
            else:
                worst = self._worst_key(reach_key, c)
                if worst is not None and worst[0] >= rk:
                    o = worst[1]
                    why = (f"rank {rk}, but its image meets cell {o} ({LABELS[int(self.label[o])]}"
                           + (f", rank {int(self.rank[o])}" if self.label[o] == 1 else "") + "), which is neither in "
                           "N nor a reach cell of smaller rank")
            if why:
                n_bad["reach"] += 1
                f.fail("reach", f"cell {c} (reach): {why}", c)
        for ci in np.flatnonzero(self.label == 2):
            c = int(ci)
            rk = int(self.rank[c])
            why = None
            if self.ilo[c, 0] > self.r_max:
                pass
            elif rk == 0:
                if not self.inner_exit.get(c, False):
                    why = "rank 0, but neither its image nor an inner iterate is proved to lie outside D"
            else:
                worst = self._worst_key(leave_key, c)
                if worst is not None and worst[0] >= rk:
                    o = worst[1]
                    why = (f"rank {rk}, but its image meets cell {o} ({LABELS[int(self.label[o])]}"
                           + (f", rank {int(self.rank[o])}" if self.label[o] == 2 else "") + ") inside D, which is not "
                           "a leave cell of smaller rank")
            if why:
                n_bad["leave"] += 1
                f.fail("leave", f"cell {c} (leave): {why}", c)
        f.ok("reach")
        f.ok("leave")

    def _elementary_in_target(self) -> np.ndarray:
        """Elementary rectangles of the tiling that lie in N (float evaluation with a safety margin)."""
        if not hasattr(self, "Ai"):
            return np.zeros(self.owner.shape, bool)
        ur, ua = self.ur, self.ua
        cr, hr = 0.5 * (ur[1:] + ur[:-1]) - self.zs[0], 0.5 * (ur[1:] - ur[:-1])
        ca, ha = 0.5 * (ua[1:] + ua[:-1]) - self.zs[1], 0.5 * (ua[1:] - ua[:-1])
        ok = np.ones((len(cr), len(ca)), bool)
        margin = self.rho * (1 - 1e-9)
        for i in range(2):
            a, b = self.A[i]
            ext = np.abs(a * cr[:, None] + b * ca[None, :]) + abs(a) * hr[:, None] + abs(b) * ha[None, :]
            ok &= ext <= margin
        return ok

    # ---------------------------------------------------------------- fractions
    def fractions(self) -> dict:
        arb, f = self.arb, self.fails
        ss = need_field(self.cert.meta, "start_set")
        h = finite_number(need_field(ss, "half_width", "start_set"), "start_set.half_width")
        s = finite_number(need_field(ss, "heading_spread", "start_set"), "start_set.heading_spread")
        claimed = {k: finite_number(need_field(self.cert.meta["fractions"], k, "fractions"), f"fractions.{k}")
                   for k in ("reach", "leave", "unresolved")}
        out: dict[str, Any] = {"claimed": claimed}
        if not (h > 0 and 0 < s <= math.pi):
            f.fail("fractions", f"start set half_width {h!r} must be > 0 and heading_spread {s!r} in (0, pi]")
            return out
        if not arb(h) * arb(2).sqrt() <= self.r_max:
            f.fail("fractions", f"the domain r <= {self.r_max:g} does not contain the start set (the square of "
                                f"half-width {h:g} reaches r = {h * math.sqrt(2):.6g})")
            return out
        ur = np.unique(np.concatenate([self.lo[:, 0], self.hi[:, 0]]))
        area = {float(R): _disk_in_square(arb(float(R)), arb(h), arb) for R in ur}
        total = arb(4) * h * h * 2 * s
        sums = {1: arb(0), 2: arb(0), 0: arb(0)}
        for c in range(len(self.lo)):
            a0, a1 = max(self.lo[c, 1], -s), min(self.hi[c, 1], s)
            if a1 <= a0:
                continue
            sums[int(self.label[c])] += (area[float(self.hi[c, 0])] - area[float(self.lo[c, 0])]) * (arb(a1) - a0)
        rec = {LABELS[k]: v / total for k, v in sums.items()}
        out["recomputed"] = {k: [float(v.lower()), float(v.upper())] for k, v in rec.items()}
        for k, v in rec.items():
            if not (v.lower() - FRACTION_TOL <= claimed[k] <= v.upper() + FRACTION_TOL):
                f.fail("fractions", f"claimed {k} fraction {claimed[k]:.12g} differs from the recomputed start-set "
                                    f"measure {float(v.mid()):.12g} of the {k} cells")
        f.ok("fractions")
        return out


def periodic_index_ranges(edges: np.ndarray, lo: float, hi: float) -> list[tuple[int, int]]:
    """Index ranges (j0, j1) of the cells with ``edges`` over [-pi, pi] that meet the angle
    interval [lo, hi] (not wrapped) modulo 2 pi, with a slack of 1e-12; the whole circle if
    [lo, hi] spans it."""
    n = len(edges) - 1
    if hi - lo >= 2 * math.pi - 1e-9:
        return [(0, n - 1)]
    m = math.floor((lo + math.pi) / (2 * math.pi))
    lo, hi = lo - 2 * math.pi * m - 1e-12, hi - 2 * math.pi * m + 1e-12
    pieces = [(lo, min(hi, math.pi))]
    if hi > math.pi:
        pieces.append((-math.pi, hi - 2 * math.pi))
    if lo < -math.pi:
        pieces.append((lo + 2 * math.pi, math.pi))
    out = []
    for pl, ph in pieces:
        j0 = max(int(np.searchsorted(edges, pl, "left")) - 1, 0)
        j1 = min(int(np.searchsorted(edges, ph, "right")) - 1, n - 1)
        if j1 >= j0:
            out.append((j0, j1))
    return out


def _up(x: float) -> float:
    """A float >= x (x from a rounded conversion of an upper bound)."""
    return math.nextafter(x, math.inf) if math.isfinite(x) else x


def _split(B: Box, n: int, arb: Any) -> list[Box]:
    if n == 1:
        return [B]
    rl, rh = B.r.lower(), B.r.upper()
    al, ah = B.a.lower(), B.a.upper()
    out = []
    for i in range(n):
        for j in range(n):
            out.append(Box(arb.union(rl + (rh - rl) * i / n, rl + (rh - rl) * (i + 1) / n),
                           arb.union(al + (ah - al) * j / n, al + (ah - al) * (j + 1) / n)))
    return out


def _disk_in_square(R: Any, h: Any, arb: Any) -> Any:
    """Area of the disk of radius R intersected with the square [-h, h]^2 (both centred at the source)."""
    if R <= h:
        return arb.pi() * R * R
    if R * R >= 2 * h * h:
        return 4 * h * h
    # disk minus four circular segments beyond the sides
    c = (h / R).acos()
    return arb.pi() * R * R - 4 * (R * R * c - h * (R * R - h * h).sqrt())


def check_radial_certificate(path: str | Path, *, all_cells: bool = False, sample: int = DEFAULT_SAMPLE,
                             seed: int = 0, progress: Callable[[int, int], None] | None = None) -> CertificateCheck:
    """Re-verify a basin certificate independently of the prover (module docstring).

    Parameters
    ----------
    path : str or Path
        The certificate's JSON file (its NPZ is the file its ``arrays`` field names, beside it).
    all_cells : bool
        Re-evaluate the enclosure of every cell; otherwise of a random sample.
    sample : int
        Cells in the random sample (>= 0): reach/leave cells first, unresolved ones where there are
        fewer. Leave cells of rank 0 whose claimed image is not outside the domain (they leave at an
        inner step, not recorded) are always re-evaluated.
    seed : int
        Seed of the sample.
    progress : callable, optional
        ``progress(done, total)`` after each re-evaluated cell.

    Returns
    -------
    CertificateCheck
        ``.passed``, the cells checked per label, the first failures with reasons naming the cell.

    Raises
    ------
    ValueError
        The file is not a readable certificate (see :func:`read_certificate`).

    Examples
    --------
    >>> import bvtheory as bv
    >>> proof = bv.prove_basin(veh)                           # doctest: +SKIP
    >>> proof.save("c.json")                                  # doctest: +SKIP
    >>> check_radial_certificate("c.json", all_cells=True).passed   # doctest: +SKIP
    True
    """
    if isinstance(sample, bool) or not isinstance(sample, (int, np.integer)) or sample < 0:
        raise ValueError(f"`sample` must be an integer >= 0, got {sample!r}")
    t0 = time.perf_counter()
    cert = read_certificate(path)
    fails = Failures()
    if cert.sha256 != cert.meta["arrays_sha256"]:
        fails.fail("arrays_sha256", f"the arrays file's sha256 is {cert.sha256}, the certificate names "
                                    f"{cert.meta['arrays_sha256']!r}: the arrays were changed")
    else:
        fails.ok("arrays_sha256")
    if cert.meta["coordinates"] == "pose":
        raise ValueError("a pose certificate: bvtheory.verify_certificate (or check_pose_certificate) verifies it")
    flint = load_flint()
    with flint.ctx.workprec(PRECISION):
        chk = RadialChecker(cert, fails)
        cells = {lab: int(np.sum(chk.label == code)) for code, lab in LABELS.items()}
        checked = {lab: 0 for lab in LABELS.values()}
        target: dict = {}
        fractions: dict = {}
        if chk.structure() and chk.tiling():
            target = chk.target()
            exit_cells = [int(c) for c in np.flatnonzero((chk.label == 2) & (chk.rank == 0)
                                                         & (chk.ilo[:, 0] <= chk.r_max))]
            if all_cells:
                chosen = list(range(cert.n))
            else:
                # the reach/leave cells first (their claims carry the labels), then unresolved ones
                rng = np.random.default_rng(seed)
                labelled, others = np.flatnonzero(chk.label != 0), np.flatnonzero(chk.label == 0)
                n_lab = min(sample, labelled.size)
                chosen = sorted(rng.choice(labelled, size=n_lab, replace=False).tolist()
                                + rng.choice(others, size=min(sample - n_lab, others.size), replace=False).tolist())
            todo = sorted(set(chosen) | set(exit_cells))
            for done, c in enumerate(todo, 1):
                need_exit = c in exit_cells
                why = chk.verify_cell(c, need_exit)
                if why is None:
                    if need_exit:
                        chk.inner_exit[c] = True
                else:
                    fails.fail("enclosures", why, c)
                checked[LABELS[int(chk.label[c])]] += 1
                if progress is not None:
                    progress(done, len(todo))
            fails.ok("enclosures")
            chk.graph()
            fractions = chk.fractions()
    passed = fails.n == 0
    return CertificateCheck(passed, str(path), checked, cells, fails.items, fails.n, fails.checks, target, fractions,
                            time.perf_counter() - t0, bool(all_cells))
