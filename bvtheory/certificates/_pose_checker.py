r"""The independent checker of pose certificates (``BasinProof.save`` of the pose form).

:func:`check_pose_certificate` re-verifies a certificate with ``"coordinates": "pose"``
without the prover's code, in python-flint's ``arb`` ball arithmetic:

1. **Structure and tiling**: the domain is the square [x_s - R, x_s + R] x [y_s - R, y_s + R]
   (x_s, y_s the vehicle's source) times [-pi, pi]; the cells tile it (every elementary box of
   their edge grid lies in exactly one cell); labels and ranks are consistent.
2. **Enclosures** (every cell, or a random sample): f^k(cell) lies in the claimed
   ``[image_lo, image_hi]`` (theta modulo 2 pi), and with ``stays`` every inner iterate lies in the
   square. f is one Euler step of the model's own right-hand side (:mod:`bvtheory.model`, the
   stimulus substituted, F and F' from an independent table,
   :class:`bvtheory.certificates._connection_table.ConnectionTable`), composed here
   (:class:`bvtheory.certificates._pose_map.ArbPoseMap`); f^k is enclosed by Lohner's method in
   arb (moving frame A_j, the exact inverse of A_j as an arb matrix), intersected with the plain
   ball iterate, the turning rate also enclosed in mean-value form (F(s_r) - F(s_l) in
   F'(hull) (s_r - s_l), s_r - s_l in grad S(hull) . (x_r - x_l)). A cell whose enclosure does not
   fit is bisected along its widest side (the union of the halves' enclosures encloses the cell's
   image).
3. **Graph**, theta modulo 2 pi: a reach cell stays, and its image lies in the target or every
   elementary box it meets is in a cell inside the target or in a reach cell of smaller rank; a
   leave cell's image lies outside the square (rank 0) or every elementary box it meets inside the
   square is in a leave cell of smaller rank.
4. **Target**: ``reduced-trapping-norm-box`` (radial stimuli: the 2-D trapping box on (r, alpha),
   re-proved by the 2-D checker's target check; a pose box is in it when its (r, alpha) enclosure
   in arb is) or ``rest-curve-pieces`` (:func:`bvtheory.certificates._pose_target_checker.verify_pose_target`,
   :func:`bvtheory.certificates._pose_target_checker.arb_contains`).
5. **Fractions**: the claimed reach and leave are at most the LOWER bounds of the start-set measure
   of their cells recomputed here (sub-rectangles of each cell's (x, y) face, the source direction
   enclosed in arb), and reach + leave + unresolved = 1.
"""

from __future__ import annotations

import math
import time
from collections.abc import Sequence
from typing import Any

import numpy as np

from ._arb import PRECISION, float_above, float_below, interval_mul, load_flint
from ._format import LABELS, read_certificate
from ._pose_map import ArbPoseMap
from ._radial_checker import FRACTION_TOL, MAX_SUBBOXES, RadialChecker, periodic_index_ranges
from ._report import DEFAULT_SAMPLE, CertificateCheck, Failures

#: Bisection depth of a cell whose enclosure does not fit its claim (at most MAX_SUBBOXES in all).
POSE_MAX_DEPTH = 14


def _inside_mod(x: Any, lo: float, hi: float, two_pi: Any) -> bool:
    """x + 2 pi m in [lo, hi] for some integer m (a claim 2 pi long covers the circle)."""
    if ((x * 0 + hi) - lo - two_pi).lower() >= 0:
        return True
    m0 = round((0.5 * (lo + hi) - float(x.mid())) / (2 * math.pi))
    return any(bool((x + m * two_pi).lower() >= lo) and bool((x + m * two_pi).upper() <= hi)
               for m in (m0 - 1, m0, m0 + 1))


class PoseChecker:
    """One verification run of a pose certificate (see the module doc)."""

    def __init__(self, cert: Any, fails: Any) -> None:
        from ..vehicle import Vehicle

        self.cert, self.fails = cert, fails
        meta, arr = cert.meta, cert.arrays
        try:
            self.vehicle = Vehicle.from_dict(meta["vehicle"])
        except (ValueError, TypeError, KeyError) as exc:
            raise ValueError(f"certificate `vehicle` is not a valid vehicle: {exc}") from None
        self.dt = float(meta["dt"])
        dom = meta["domain"]
        self.dom_lo = [float(v) for v in dom["lo"]]
        self.dom_hi = [float(v) for v in dom["hi"]]
        if len(self.dom_lo) != 3 or len(self.dom_hi) != 3:
            raise ValueError("a pose certificate's `domain` must have three coordinates")
        self.lo = np.array(arr["lo"], float)
        self.hi = np.array(arr["hi"], float)
        self.ilo = np.asarray(arr["image_lo"], float)
        self.ihi = np.asarray(arr["image_hi"], float)
        self.k = np.asarray(arr["k"], np.int64)
        self.stays = np.asarray(arr["stays"], bool)
        self.label = np.asarray(arr["label"], np.int64)
        self.rank = np.asarray(arr["rank"], np.int64)
        self.map = ArbPoseMap(self.vehicle, self.dt)
        self.arb = self.map.arb
        self.two_pi = 2 * self.map.pi
        self.in_target = np.zeros(len(self.lo), bool)
        self._contains: Any = None

    # ---------------------------------------------------------------- structure, tiling
    def structure(self) -> bool:
        f = self.fails
        xs, ys = self.vehicle.stimulus.source
        R = self.dom_hi[0] - xs
        want_lo, want_hi = [xs - R, ys - R, -math.pi], [xs + R, ys + R, math.pi]
        if not (R > 0 and self.dom_lo == want_lo and self.dom_hi == want_hi):
            f.fail("structure", f"the domain must be the square of half-width R about the source {xs, ys} times "
                                f"[-pi, pi], got lo {self.dom_lo}, hi {self.dom_hi}")
            return False
        self.R = R
        ok = True
        hi_lim = np.array([want_hi[0], want_hi[1], math.nextafter(math.pi, math.inf)])
        checks = ((~np.all(self.lo < self.hi, axis=1), "is empty or degenerate"),
                  (np.any(self.lo < want_lo, axis=1) | np.any(self.hi > hi_lim, axis=1), "lies outside the domain"),
                  (self.k < 1, "has k < 1"), (~np.isin(self.label, (0, 1, 2)), "has a label not in 0, 1, 2"),
                  ((self.label == 0) != (self.rank == -1), "has rank -1 exactly when it is not unresolved (broken)"),
                  ((self.label != 0) & (self.rank < 0), "is labelled with a negative rank"),
                  (np.any(self.ilo > self.ihi, axis=1), "has image_lo > image_hi"))
        for bad, what in checks:
            idx = np.flatnonzero(bad)
            if idx.size:
                f.fail("structure", f"cell {idx[0]} {what}; {idx.size} such cell(s)", int(idx[0]))
                ok = False
        if ok:
            f.ok("structure")
        return ok

    def tiling(self) -> bool:
        self.u = [np.unique(np.concatenate([self.lo[:, a], self.hi[:, a]])) for a in range(3)]
        u = self.u
        if (u[0][0] != self.dom_lo[0] or u[0][-1] != self.dom_hi[0] or u[1][0] != self.dom_lo[1]
                or u[1][-1] != self.dom_hi[1] or u[2][0] != -math.pi or u[2][-1] < math.pi):
            self.fails.fail("tiling", "the cells do not reach the edges of the domain")
            return False
        i0 = [np.searchsorted(u[a], self.lo[:, a]) for a in range(3)]
        i1 = [np.searchsorted(u[a], self.hi[:, a]) for a in range(3)]
        shape = tuple(len(v) for v in u)
        if np.prod(shape) > 2e8:
            raise ValueError("the certificate's edge grid is too large for this checker")
        diff = np.zeros(shape, np.int32)
        for s in range(8):
            idx = tuple((i1 if (s >> a) & 1 else i0)[a] for a in range(3))
            np.add.at(diff, idx, (-1) ** bin(s).count("1"))
        count = diff.cumsum(0).cumsum(1).cumsum(2)[:-1, :-1, :-1]
        if np.any(count != 1):
            i, j, m = np.argwhere(count != 1)[0]
            what = "no cell" if count[i, j, m] == 0 else f"{count[i, j, m]} cells"
            self.fails.fail("tiling", f"the cells do not tile the domain: the elementary box at "
                                      f"({u[0][i]:.6g}, {u[1][j]:.6g}, {u[2][m]:.6g}) lies in {what}")
            return False
        owner = np.empty(count.shape, np.int64)
        for c in range(len(self.lo)):
            owner[i0[0][c]:i1[0][c], i0[1][c]:i1[1][c], i0[2][c]:i1[2][c]] = c
        self.owner = owner
        self.fails.ok("tiling")
        return True

    # ---------------------------------------------------------------- the target
    def target(self) -> dict:
        f = self.fails
        t = self.cert.meta["target"]
        if t is None:
            f.ok("target")
            return {"none": True}
        kind = t.get("kind") if isinstance(t, dict) else None
        if kind == "reduced-trapping-norm-box":
            out = self._reduced_target(t)
        elif kind == "rest-curve-pieces":
            from ._pose_target_checker import arb_contains, verify_pose_target

            try:
                reasons = verify_pose_target(t, self.cert.meta["vehicle"], self.dt)
            except NotImplementedError:
                reasons = ["the rest-curve target checker (bvtheory.certificates._pose_target_checker) is not "
                           "available"]
            for r in reasons:
                f.fail("target", r)
            if not reasons:
                vd = self.cert.meta["vehicle"]
                cores = [(p["core_lo"], p["core_hi"]) for p in t.get("pieces", [])]
                if cores:
                    box_lo = np.min([c[0] for c in cores], axis=0)[:2]
                    box_hi = np.max([c[1] for c in cores], axis=0)[:2]

                    def contains(lo: Any, hi: Any) -> bool:
                        # a box outside every core's (x, y) hull is in no piece; the rest is tested in arb
                        if np.any(np.asarray(lo)[:2] < box_lo) or np.any(np.asarray(hi)[:2] > box_hi):
                            return False
                        return bool(arb_contains(t, vd, self.dt, lo, hi))

                    self._contains = contains
            out = {"kind": kind, "pieces": len(t.get("pieces", [])), "reasons": reasons}
        else:
            raise ValueError(f"pose target `kind` must be 'reduced-trapping-norm-box' or 'rest-curve-pieces', "
                             f"got {kind!r}")
        if self._contains is not None:
            for c in range(len(self.lo)):
                self.in_target[c] = self._contains(self.lo[c], self.hi[c])
        f.ok("target")
        return out

    def _reduced_target(self, t: dict) -> dict:
        """The 2-D trapping box, re-proved by the 2-D checker's own target check on the (r, alpha) map."""
        from types import SimpleNamespace

        from ._radial_map import ArbRadialMap

        if not self.vehicle.stimulus.is_radial:
            raise ValueError("a 'reduced-trapping-norm-box' target needs a radial stimulus")
        src = [float(v) for v in t["source"]]
        if src != [float(v) for v in self.vehicle.stimulus.source]:
            self.fails.fail("target", f"the reduced target's source {src} is not the stimulus's source")
        amap = ArbRadialMap(self.vehicle, self.dt)
        shim = SimpleNamespace(arb=self.arb, fails=self.fails, cert=SimpleNamespace(meta={"target": t["reduced"]}),
                               r_max=self.R, map=amap, two_pi=self.two_pi)
        out = RadialChecker.target(shim)  # type: ignore[arg-type]
        if hasattr(shim, "Ai"):
            xs, ys = src
            arb = self.arb

            def contains(lo: Sequence[float], hi: Sequence[float]) -> bool:
                dx = arb.union(arb(float(lo[0])), arb(float(hi[0]))) - xs
                dy = arb.union(arb(float(lo[1])), arb(float(hi[1]))) - ys
                if dx.contains(0) and dy.contains(0):
                    return False
                # interval squares (see interval_mul)
                r = (interval_mul(dx, dx) + interval_mul(dy, dy)).nonnegative_part().sqrt()
                # phi = atan2(-dy, -dx): the principal branch off the cut, the pi-lift across it
                if -dx > 0 or dy > 0 or dy < 0:
                    phi = arb.atan2(-dy, -dx)
                else:
                    phi = (dy / dx).atan() + self.map.pi
                a = arb.union(arb(float(lo[2])), arb(float(hi[2]))) - phi
                return bool(RadialChecker.box_in_target(shim, [float_below(r.lower()), float_below(a.lower())],  # type: ignore[arg-type]
                                                   [float_above(r.upper()), float_above(a.upper())]))

            self._contains = contains
        return {"kind": "reduced-trapping-norm-box", **out}

    # ---------------------------------------------------------------- enclosures
    def verify_cell(self, c: int) -> str | None:
        """None if cell c's image claim (and ``stays``) holds, bisecting where needed, else why not."""
        k = int(self.k[c])
        ilo, ihi = self.ilo[c], self.ihi[c]
        stays = bool(self.stays[c])
        budget = [MAX_SUBBOXES]
        why: list[str] = []

        def one(blo: np.ndarray, bhi: np.ndarray, depth: int) -> bool:
            budget[0] -= 1
            steps = self.map.iterate(blo, bhi, k)
            bad = None
            if steps is None:
                bad = "an iterate is not finite"
            else:
                z = steps[-1]
                if not (bool(z[0].lower() >= ilo[0]) and bool(z[0].upper() <= ihi[0])
                        and bool(z[1].lower() >= ilo[1]) and bool(z[1].upper() <= ihi[1])
                        and _inside_mod(z[2], float(ilo[2]), float(ihi[2]), self.two_pi)):
                    bad = (f"f^{k} encloses to x [{float(z[0].lower()):.8g}, {float(z[0].upper()):.8g}], y "
                           f"[{float(z[1].lower()):.8g}, {float(z[1].upper()):.8g}], theta [{float(z[2].lower()):.8g}, "
                           f"{float(z[2].upper()):.8g}], not inside the claimed image {ilo.tolist()} - {ihi.tolist()}")
                elif stays and not all(self._in_square(s) for s in steps):
                    bad = f"it claims to stay in the square, but an iterate f^j, j <= {k}, may leave it"
            if bad is None:
                return True
            # the centre's image outside the claim refutes it at once
            m = 0.5 * (blo + bhi)
            pt = self.map.iterate(m, m, k)
            if pt is not None and not self._meets(pt[-1], ilo, ihi):
                why.append(f"the pose {m.tolist()} maps under f^{k} outside the claimed image")
                return False
            if depth >= POSE_MAX_DEPTH or budget[0] < 2:
                why.append(f"on the sub-box {blo.tolist()} - {bhi.tolist()}: {bad}")
                return False
            a = int(np.argmax((bhi - blo) / np.maximum(self.hi[c] - self.lo[c], 1e-300)))
            mid = 0.5 * (blo[a] + bhi[a])
            h1, l2 = bhi.copy(), blo.copy()
            h1[a], l2[a] = mid, mid
            return one(blo, h1, depth + 1) and one(l2, bhi, depth + 1)

        if one(self.lo[c].copy(), self.hi[c].copy(), 0):
            return None
        return f"cell {c} ({LABELS[int(self.label[c])]}, k = {k}): {why[0] if why else 'not verified'}"

    def _in_square(self, z: Sequence[Any]) -> bool:
        return (bool(z[0].lower() >= self.dom_lo[0]) and bool(z[0].upper() <= self.dom_hi[0])
                and bool(z[1].lower() >= self.dom_lo[1]) and bool(z[1].upper() <= self.dom_hi[1]))

    def _meets(self, z: Sequence[Any], lo: np.ndarray, hi: np.ndarray) -> bool:
        """The point ball z may lie in [lo, hi] (theta modulo 2 pi)."""
        for i in range(2):
            if z[i].upper() < lo[i] or z[i].lower() > hi[i]:
                return False
        if hi[2] - lo[2] >= 2 * math.pi:
            return True
        m0 = round((0.5 * (lo[2] + hi[2]) - float(z[2].mid())) / (2 * math.pi))
        shifted = [z[2] + m * self.two_pi for m in (m0 - 2, m0 - 1, m0, m0 + 1, m0 + 2)]
        return any(not (bool(t.upper() < lo[2]) or bool(t.lower() > hi[2])) for t in shifted)

    # ---------------------------------------------------------------- the graph
    def _range(self, a: int, lo: float, hi: float) -> tuple[int, int] | None:
        u = self.u[a]
        lo, hi = max(lo, u[0]), min(hi, u[-1])
        if lo > hi:
            return None
        i0 = max(int(np.searchsorted(u, lo, "left")) - 1, 0)
        i1 = min(int(np.searchsorted(u, hi, "right")) - 1, len(u) - 2)
        return (i0, i1)

    def _theta_ranges(self, lo: float, hi: float) -> list[tuple[int, int]]:
        return periodic_index_ranges(self.u[2], lo, hi)

    def _worst(self, key: np.ndarray, c: int) -> tuple[int, int] | None:
        """The largest key over the elementary boxes that cell c's image meets inside the square, and
        the cell holding it (None if the image lies outside the square)."""
        rx = self._range(0, self.ilo[c, 0] - 1e-12, self.ihi[c, 0] + 1e-12)
        ry = self._range(1, self.ilo[c, 1] - 1e-12, self.ihi[c, 1] + 1e-12)
        if rx is None or ry is None:
            return None
        best: tuple[int, int] | None = None
        for j0, j1 in self._theta_ranges(self.ilo[c, 2], self.ihi[c, 2]):
            sub = key[rx[0]:rx[1] + 1, ry[0]:ry[1] + 1, j0:j1 + 1]
            i, j, m = np.unravel_index(int(np.argmax(sub)), sub.shape)
            val = int(sub[i, j, m])
            if best is None or val > best[0]:
                best = (val, int(self.owner[rx[0] + i, ry[0] + j, j0 + m]))
        return best

    def _outside(self, c: int) -> bool:
        lo, hi = self.ilo[c], self.ihi[c]
        return bool(lo[0] > self.dom_hi[0] or hi[0] < self.dom_lo[0]
                    or lo[1] > self.dom_hi[1] or hi[1] < self.dom_lo[1])

    def _inside(self, c: int) -> bool:
        lo, hi = self.ilo[c], self.ihi[c]
        return bool(lo[0] >= self.dom_lo[0] and hi[0] <= self.dom_hi[0] and lo[1] >= self.dom_lo[1]
                    and hi[1] <= self.dom_hi[1])

    def graph(self) -> None:
        f = self.fails
        big = np.iinfo(np.int64).max // 2
        lab, rank, tgt = self.label[self.owner], self.rank[self.owner], self.in_target[self.owner]
        reach_key = np.where(tgt, -1, np.where(lab == 1, rank, big))
        leave_key = np.where(lab == 2, rank, big)
        for ci in np.flatnonzero(self.label == 1):
            c, rk = int(ci), int(self.rank[ci])
            why = None
            if not self.stays[c]:
                why = "a reach cell must claim `stays`"
            elif not self._inside(c):
                why = "its image may leave the square"
            elif self._contains is not None and self._contains(self.ilo[c], self.ihi[c]):
                pass
            elif rk == 0:
                why = "rank 0, but its image is not proved inside the target"
            else:
                worst = self._worst(reach_key, c)
                if worst is not None and worst[0] >= rk:
                    why = (f"rank {rk}, but its image meets cell {worst[1]} ({LABELS[int(self.label[worst[1]])]}, "
                           f"rank {int(self.rank[worst[1]])}), neither in the target nor a reach cell of smaller rank")
            if why:
                f.fail("reach", f"cell {c} (reach): {why}", c)
        for ci in np.flatnonzero(self.label == 2):
            c, rk = int(ci), int(self.rank[ci])
            why = None
            if self._outside(c):
                pass
            elif rk == 0:
                why = "rank 0, but its image does not lie outside the square"
            else:
                worst = self._worst(leave_key, c)
                if worst is not None and worst[0] >= rk:
                    why = (f"rank {rk}, but its image meets cell {worst[1]} ({LABELS[int(self.label[worst[1]])]}, "
                           f"rank {int(self.rank[worst[1]])}) inside the square, not a leave cell of smaller rank")
            if why:
                f.fail("leave", f"cell {c} (leave): {why}", c)
        f.ok("reach")
        f.ok("leave")

    # ---------------------------------------------------------------- fractions
    def fractions(self) -> dict:
        arb, f = self.arb, self.fails
        ss = self.cert.meta["start_set"]
        h, s = float(ss["half_width"]), float(ss["heading_spread"])
        m = int(ss.get("measure_split", 8))
        claimed = {k: float(self.cert.meta["fractions"][k]) for k in ("reach", "leave", "unresolved")}
        out: dict[str, Any] = {"claimed": claimed}
        if not (h > 0 and 0 < s <= math.pi and 1 <= m <= 64):
            f.fail("fractions", f"start set half_width {h!r} must be > 0, heading_spread {s!r} in (0, pi] and "
                                f"measure_split {m!r} in 1..64")
            return out
        if not h <= self.R:
            f.fail("fractions", f"the square of half-width {self.R:g} does not contain the start set (half-width "
                                f"{h:g})")
            return out
        xs, ys = self.vehicle.stimulus.source
        pi = self.map.pi
        sums = {1: arb(0), 2: arb(0)}
        for c in np.flatnonzero(self.label > 0):
            x0, x1 = max(self.lo[c, 0], xs - h), min(self.hi[c, 0], xs + h)
            y0, y1 = max(self.lo[c, 1], ys - h), min(self.hi[c, 1], ys + h)
            if x0 >= x1 or y0 >= y1:
                continue
            tf0, tf1 = float(self.lo[c, 2]), float(self.hi[c, 2])
            total = arb(0)
            ex = [arb(x0) + (arb(x1) - x0) * i / m for i in range(m + 1)]
            ey = [arb(y0) + (arb(y1) - y0) * i / m for i in range(m + 1)]
            for i in range(m):
                dx = arb(xs) - arb.union(ex[i], ex[i + 1])
                for j in range(m):
                    dy = arb(ys) - arb.union(ey[j], ey[j + 1])
                    if dx.contains(0) and dy.contains(0):
                        continue
                    phi = arb.atan2(dy, dx) if (dx > 0 or dy > 0 or dy < 0) else (dy / dx).atan() + pi
                    # [a, b] lies inside every heading window [phi - s, phi + s] of the rectangle
                    a = float_above((phi.upper() - s).upper())
                    b = float_below((phi.lower() + s).lower())
                    length = arb(0)
                    for sh in (-2, -1, 0, 1, 2):
                        top = float_below((b + sh * 2 * pi).lower())
                        bot = float_above((a + sh * 2 * pi).upper())
                        piece = (arb(min(tf1, top)) - arb(max(tf0, bot))).lower()
                        if piece > 0:
                            length += piece
                    frac = length / (2 * s)
                    total += frac * (ex[i + 1] - ex[i]) * (ey[j + 1] - ey[j])
            sums[int(self.label[c])] += total / (4 * h * h)
        rec = {"reach": sums[1], "leave": sums[2]}
        out["recomputed"] = {k: [float(v.lower()), float(v.upper())] for k, v in rec.items()}
        for k, v in rec.items():
            if not claimed[k] <= float(v.upper()) + FRACTION_TOL:
                f.fail("fractions", f"claimed {k} fraction {claimed[k]:.12g} exceeds the recomputed lower bound "
                                    f"{float(v.mid()):.12g} of the start-set measure of the {k} cells")
        if abs(claimed["reach"] + claimed["leave"] + claimed["unresolved"] - 1.0) > FRACTION_TOL:
            f.fail("fractions", "the claimed fractions do not sum to 1")
        f.ok("fractions")
        return out


def verify_pose_cells(cert: Any, fails: Any, all_cells: bool, sample: int, seed: int,
                      progress: Any) -> tuple[dict, dict, dict, dict]:
    """The pose part of :func:`check_pose_certificate`: (checked, cells, target,
    fractions), failures recorded in ``fails``."""
    chk = PoseChecker(cert, fails)
    cells = {lab: int(np.sum(chk.label == code)) for code, lab in LABELS.items()}
    checked = {lab: 0 for lab in LABELS.values()}
    target: dict = {}
    fractions: dict = {}
    if chk.structure() and chk.tiling():
        target = chk.target()
        n = len(chk.lo)
        if all_cells:
            chosen = list(range(n))
        else:
            rng = np.random.default_rng(seed)
            labelled, others = np.flatnonzero(chk.label != 0), np.flatnonzero(chk.label == 0)
            n_lab = min(sample, labelled.size)
            chosen = sorted(rng.choice(labelled, size=n_lab, replace=False).tolist()
                            + rng.choice(others, size=min(sample - n_lab, others.size), replace=False).tolist())
        for done, c in enumerate(chosen, 1):
            why = chk.verify_cell(int(c))
            if why is not None:
                fails.fail("enclosures", why, int(c))
            checked[LABELS[int(chk.label[c])]] += 1
            if progress is not None:
                progress(done, len(chosen))
        fails.ok("enclosures")
        chk.graph()
        fractions = chk.fractions()
    return checked, cells, target, fractions


def check_pose_certificate(path: Any, *, all_cells: bool = False, sample: int = DEFAULT_SAMPLE, seed: int = 0,
                           progress: Any = None) -> CertificateCheck:
    """Re-verify a pose certificate independently of the prover (module doc).

    Arguments and result as :func:`bvtheory.verify_certificate`, which hands pose certificates
    here. ``sample``: cells whose enclosure is re-evaluated (labelled cells first); ``all_cells``
    re-evaluates every cell (a pose cell costs far more in arb than an (r, alpha) one).

    Raises
    ------
    ValueError
        The file is not a readable certificate (:func:`bvtheory.certificates.read_certificate`), or
        it is an (r, alpha) certificate (:func:`bvtheory.certificates.check_radial_certificate`).
    """
    if isinstance(sample, bool) or not isinstance(sample, (int, np.integer)) or sample < 0:
        raise ValueError(f"`sample` must be an integer >= 0, got {sample!r}")
    t0 = time.perf_counter()
    cert = read_certificate(path)
    if cert.meta["coordinates"] != "pose":
        raise ValueError("an (r, alpha) certificate: bvtheory.verify_certificate (or check_radial_certificate) "
                         "verifies it")
    fails = Failures()
    if cert.sha256 != cert.meta["arrays_sha256"]:
        fails.fail("arrays_sha256", f"the arrays file's sha256 is {cert.sha256}, the certificate names "
                                    f"{cert.meta['arrays_sha256']!r}: the arrays were changed")
    else:
        fails.ok("arrays_sha256")
    with load_flint().ctx.workprec(PRECISION):
        checked, cells, target, fractions = verify_pose_cells(cert, fails, all_cells, sample, seed, progress)
    return CertificateCheck(fails.n == 0, str(path), checked, cells, fails.items, fails.n, fails.checks, target,
                            fractions, time.perf_counter() - t0, bool(all_cells))
