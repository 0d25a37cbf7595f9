r"""The independent checker of version-2 certificates (``docs/certificates.md``).

:func:`verify_v2` re-derives, without any code of the prover, everything a certificate claims:

1. **Digests** of the JSON body and of every array (accidental damage; not a signature).
2. **Structure**: the domain is the one the coordinates define ([0, r_max] x [-pi, pi] in
   (r, alpha); the square of half-width r_max around the source times [-pi, pi] in (x, y, theta));
   the vehicle is valid and within the project's kernel limit; labels, ranks, k <= k_max and the
   step pointers are consistent; the stored ``lo``/``hi`` are the boxes of (level, index).
3. **Tiling**: the leaves partition the domain (:func:`bvtheory.certificates._leaves.check_tiling`).
4. **Hypotheses**: regenerated from the other fields (:func:`bvtheory.certificates._format_v2.hypotheses`)
   and compared word for word.
5. **Target** re-proved (:mod:`bvtheory.certificates._targets`).
6. **Steps**: every step claim of every labelled cell (or of a random sample, and then the verdict
   says so) in the checker's own arithmetic (:mod:`bvtheory.certificates._step_claims`, compiled by
   :mod:`bvtheory.certificates._compiled`).
7. **Graph**: from the final images E_k, every leaf they meet (angle modulo 2 pi) and the outside
   are recomputed; a reach cell of rank p stays in D at every step (E_1..E_k) and every leaf its
   image meets lies in the target or is a reach leaf of rank < p (rank 0: the image lies in the
   target); a leave cell has some E_j (j <= k) entirely outside D, or its image in the escape
   region (re-proved by :mod:`bvtheory.certificates._escape`), or rank p > 0 and every leaf its
   image meets inside D is a leave leaf of rank < p.
8. **Fractions**: the start-set measures of the reach, leave and unresolved leaves, recomputed in arb.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable
from typing import Any

import numpy as np

from . import _balls as B
from . import _format_v2 as F
from ._leaves import Domain, LeafIndex, boxes, check_tiling
from ._report import REDERIVED, TRUSTED, CertificateCheck, Failures, sample_note

#: Tolerance of the recomputed start-set fractions against the claimed ones (the claims are float
#: sums of cell measures).
FRACTION_TOL = 1e-9
#: Stored cell boxes may differ from the boxes of (level, index) by this fraction of the cell width.
EDGE_TOL = 1e-9

_CODES = {1: "E_j[{c}] encloses to [{lo:.10g}, {hi:.10g}], not inside the claimed [{clo:.10g}, {chi:.10g}]",
          2: "R_j[{c}] encloses to [{lo:.10g}, {hi:.10g}], not inside the claimed [{clo:.10g}, {chi:.10g}]",
          3: "its frame matrix A_j may be singular",
          4: ("its frame claim cannot be checked: the step may pass over the source (no mean-value form), so only "
              "a claim without a frame (mv = false) can hold there"),
          5: "its image is not finite",
          6: ("the claim is false: a point of E_(j-1) cap P_(j-1) maps to angle [{lo:.10g}, {hi:.10g}], outside "
              "E_j cap P_j on every lift"),
          7: "its claim could not be confirmed within the piece budget"}


def _dn(x: Any) -> Any:
    return np.nextafter(x, -np.inf)


def _up(x: Any) -> Any:
    return np.nextafter(x, np.inf)


class Checker2:
    """One verification run of a version-2 certificate (module doc)."""

    def __init__(self, cert: F.Certificate, fails: Failures, backend: str = "auto") -> None:
        from bvtheory._resources import check_sizes
        from bvtheory.vehicle import Vehicle

        self.cert, self.fails = cert, fails
        meta, a = cert.meta, cert.arrays
        self.meta = meta
        try:
            self.vehicle = Vehicle.from_dict(meta["vehicle"])
        except (ValueError, TypeError, KeyError) as exc:
            raise F.CertificateError(f"{str(cert.path)!r}: field `vehicle` is not a valid vehicle: {exc}") from None
        check_sizes("verify-certificate", "the certificate's vehicle", kernels=int(self.vehicle.connection.n_params),
                    fix="this certificate cannot be checked within the limit")
        self.coords = meta["coordinates"]
        self.dim = cert.dim
        self.dt = float(meta["dt"])
        self.k_max = int(meta["k_max"])
        self.r_max = float(meta["r_max"])
        self.dom = Domain(np.array(meta["domain"]["lo"], float), np.array(meta["domain"]["hi"], float),
                          np.array(meta["base"], np.int64), self.dim - 1)
        self.level = a["level"].astype(np.int64)
        self.index = a["index"].astype(np.int64)
        self.label = a["label"].astype(np.int64)
        self.rank = a["rank"].astype(np.int64)
        self.k = a["k"].astype(np.int64)
        self.ptr = a["step_ptr"].astype(np.int64)
        self.arrays = a
        self.backend_pref = backend
        self.backend = ""
        self.in_target: Callable[[np.ndarray, np.ndarray], np.ndarray] | None = None
        self.in_escape: Callable[[np.ndarray, np.ndarray], np.ndarray] | None = None

    # ---------------------------------------------------------------- structure
    def structure(self) -> bool:
        f = self.fails
        ok = True
        d, dom = self.dim, self.dom
        if self.coords == "r-alpha":
            want_lo, want_hi = [0.0, -math.pi], [self.r_max, math.pi]
            if not self.vehicle.stimulus.is_radial:
                f.fail("structure", "an (r, alpha) certificate needs a radial stimulus; the vehicle's is not")
                ok = False
        else:
            xs, ys = (float(v) for v in self.vehicle.stimulus.source)
            want_lo, want_hi = [xs - self.r_max, ys - self.r_max, -math.pi], [xs + self.r_max, ys + self.r_max, math.pi]
        if dom.lo.tolist() != want_lo or dom.hi.tolist() != want_hi:
            f.fail("structure", f"the domain must be lo {want_lo}, hi {want_hi} for these coordinates and r_max, got "
                                f"lo {dom.lo.tolist()}, hi {dom.hi.tolist()}")
            return False
        if not self.meta["half_width"] * math.sqrt(2) <= self.r_max * (1 - 1e-15) and self.coords == "r-alpha":
            f.fail("structure", f"the domain r <= {self.r_max:g} does not contain the start set (the square of "
                                f"half-width {self.meta['half_width']:g})")
            ok = False
        if self.coords == "pose" and not self.meta["half_width"] <= self.r_max:
            f.fail("structure", f"the square of half-width {self.r_max:g} does not contain the start set")
            ok = False
        n, m = self.cert.n, self.cert.m
        lab, rank, k, ptr = self.label, self.rank, self.k, self.ptr
        checks = [
            (~np.isin(lab, (0, 1, 2)), lambda c: f"its label is {lab[c]}, not 0 (unresolved), 1 (reach) or 2 (leave)"),
            ((lab == 0) & (rank != -1), lambda c: f"it is unresolved, so its rank must be -1 (got rank {rank[c]})"),
            ((lab != 0) & (rank < 0), lambda c: f"it is labelled, so its rank must be >= 0 (got rank {rank[c]})"),
            ((lab != 0) & ((k < 1) | (k > self.k_max)),
             lambda c: f"it is labelled, so its k must be in 1..k_max = {self.k_max} (got k {k[c]})"),
            ((lab == 0) & (k != 0), lambda c: f"it is unresolved, so its k must be 0 (got k {k[c]})"),
        ]
        for mask, why in checks:
            idx = np.flatnonzero(mask)
            if idx.size:
                c = int(idx[0])
                f.fail("structure", f"cell {c}: {why(c)}; {idx.size} such cell(s)", c)
                ok = False
        if ptr[0] != 0 or ptr[-1] != m or np.any(np.diff(ptr) != k):
            bad = np.flatnonzero(np.diff(ptr) != k)
            c = int(bad[0]) if bad.size else 0
            f.fail("structure", f"step_ptr must start at 0, end at the {m} stored steps and give cell i exactly k[i] "
                                f"steps (cell {c}: step_ptr gives {int(ptr[c + 1] - ptr[c])}, k is {int(k[c])})")
            ok = False
        E_lo, E_hi = self.arrays["E_lo"], self.arrays["E_hi"]
        R_lo, R_hi = self.arrays["R_lo"], self.arrays["R_hi"]
        bad = np.flatnonzero(np.any(E_lo > E_hi, axis=1) | np.any(R_lo > R_hi, axis=1))
        if bad.size:
            f.fail("structure", f"stored step {int(bad[0])} has a lower bound above its upper bound; {bad.size} such "
                                "step(s)")
            ok = False
        bad = np.flatnonzero(self.arrays["cut"] & self.arrays["mv"])
        if bad.size:
            f.fail("structure", f"stored step {int(bad[0])} has both `cut` and `mv` (a step that may meet atan2's "
                                "branch cut has no frame)")
            ok = False
        del d, n
        if ok:
            f.ok("structure")
        return ok

    # ---------------------------------------------------------------- tiling
    def tiling(self) -> bool:
        f = self.fails
        why = check_tiling(self.dom, self.level, self.index)
        if why:
            f.fail("tiling", why)
            return False
        lo, hi = boxes(self.dom, self.level, self.index)
        self.lo, self.hi = lo, hi
        width = hi - lo
        dev = np.max(np.maximum(np.abs(self.arrays["lo"] - lo), np.abs(self.arrays["hi"] - hi)) / width, axis=1)
        bad = np.flatnonzero(~(dev <= EDGE_TOL))
        if bad.size:
            c = int(bad[0])
            stored = f"{self.arrays['lo'][c].tolist()} - {self.arrays['hi'][c].tolist()}"
            f.fail("tiling", f"cell {c}: its stored box {stored} "
                             f"is not the box of its level {int(self.level[c])} and index {self.index[c].tolist()} "
                             f"({lo[c].tolist()} - {hi[c].tolist()}); {bad.size} such cell(s)", c)
            return False
        f.ok("tiling")
        return True

    # ---------------------------------------------------------------- hypotheses
    def hypotheses(self) -> None:
        want = F.hypotheses(self.meta)
        got = self.meta["hypotheses"]
        if got != want:
            if len(got) != len(want):
                why = f"it lists {len(got)} hypotheses, the certificate's fields give {len(want)}"
            else:
                i = next(i for i, (a, b) in enumerate(zip(got, want)) if a != b)
                why = f"hypothesis {i + 1} reads {got[i][:80]!r}..., the certificate's fields give {want[i][:80]!r}..."
            self.fails.fail("hypotheses", f"the hypotheses differ from those regenerated from the other fields: {why}")
        else:
            self.fails.ok("hypotheses")

    # ---------------------------------------------------------------- the map backends
    def maps(self) -> None:
        from ._ball_map import BallMap
        from ._compiled import compiled_map
        from ._own_connections import own_programs

        self.cmap = None
        self.extra_tapes: dict = {}
        if self.coords == "pose":
            from ._pose_v2 import extra_tapes

            self.extra_tapes = extra_tapes(self.vehicle)
        # a table, a network or a policy of both readings: evaluated by the checker's own ball code
        own = not self.vehicle.has_connection or own_programs(self.vehicle.connection.to_dict()) is not None
        if own and self.backend_pref == "compiled":
            raise RuntimeError("the compiled checker has no evaluator of tables and networks: use backend='python'")
        if self.backend_pref in ("auto", "compiled") and not own:
            self.cmap = compiled_map(self.vehicle, self.dt, self.coords, self.extra_tapes)
            if self.cmap is None and self.backend_pref == "compiled":
                raise RuntimeError("the compiled checker is not available here")
        self.pmap = None
        self.extra_py: dict = {}
        if self.cmap is None:
            from ._balls import PyProgram

            self.pmap = BallMap(self.vehicle, self.dt, self.coords)
            self.extra_py = {k: PyProgram(t, []) for k, t in self.extra_tapes.items()}
        self.backend = ("compiled (C: IEEE intervals, FLINT arb for elementary functions)" if self.cmap is not None
                        else "python-flint (Python arb)")

    # ---------------------------------------------------------------- target
    def target(self) -> dict:
        from ._pose_v2 import pose_target
        from ._targets import kstep_box, trapping_box

        t = self.meta["target"]
        if t is None:
            self.fails.ok("target")
            return {"kind": None}
        kind = t.get("kind")
        if self.coords == "r-alpha":
            if kind == "k-step-trapping-norm-box":
                out, self.in_target = kstep_box(self, t, self.r_max)
            elif kind != "trapping-norm-box":
                self.fails.fail("target", "an (r, alpha) certificate's target must be 'trapping-norm-box' or "
                                          f"'k-step-trapping-norm-box', got {kind!r}")
                return {"kind": kind}
            else:
                out, self.in_target = trapping_box(self, t, self.r_max)
        else:
            out, self.in_target = pose_target(self, t)
        self.fails.ok("target")
        return out

    # ---------------------------------------------------------------- escape region
    def escape(self) -> dict | None:
        from ._escape import escape_region

        e = self.meta.get("escape")
        if e is None:
            return None
        out, self.in_escape = escape_region(self, e, self.r_max)
        return out

    # ---------------------------------------------------------------- steps
    def steps(self, cells: np.ndarray) -> dict:
        f = self.fails
        a = self.arrays
        stats: dict[str, Any] = {"cells": int(cells.size), "steps": int((self.ptr[cells + 1] - self.ptr[cells]).sum())}
        if self.cmap is not None:
            arr = {**a, "lo_checker": self.lo, "hi_checker": self.hi}
            calls = self.cmap.arb_calls()
            status, step, info, pieces = self.cmap.check_cells(cells, arr)
            stats["pieces"] = int(pieces)
            stats["arb_calls"] = self.cmap.arb_calls() - calls
            for i in np.flatnonzero(status):
                c = int(cells[i])
                code = int(info[i, 0])
                text = _CODES.get(code, "its claim does not hold").format(c=int(info[i, 1]), lo=info[i, 2],
                                                                          hi=info[i, 3], clo=info[i, 4], chi=info[i, 5])
                f.fail("steps", f"cell {c} ({F.LABELS[int(self.label[c])]}), step {int(step[i])} of {int(self.k[c])}: "
                                f"{text}", c)
        else:
            from ._step_claims import StepChecker

            assert self.pmap is not None
            sc = StepChecker(self.pmap)
            with B.flint().ctx.workprec(B.PRECISION):
                for c in cells:
                    c = int(c)
                    s0, s1 = int(self.ptr[c]), int(self.ptr[c + 1])
                    st = {k: a[k][s0:s1] for k in ("E_lo", "E_hi", "c", "A", "R_lo", "R_hi", "mv")}
                    out, j, why = sc.check_cell(self.lo[c], self.hi[c], st)
                    if out:
                        lab = F.LABELS[int(self.label[c])]
                        f.fail("steps", f"cell {c} ({lab}), step {j} of {int(self.k[c])}: {why}", c)
            stats["pieces"] = sc.pieces
        f.ok("steps")
        return stats

    # ---------------------------------------------------------------- graph
    def _outside(self, lo: np.ndarray, hi: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(may meet outside D, entirely outside D) for boxes (n, dim)."""
        if self.coords == "r-alpha":
            return hi[:, 0] > self.r_max, lo[:, 0] > self.r_max
        dl, dh = self.dom.lo, self.dom.hi
        meets = (lo[:, 0] < dl[0]) | (hi[:, 0] > dh[0]) | (lo[:, 1] < dl[1]) | (hi[:, 1] > dh[1])
        allout = (lo[:, 0] > dh[0]) | (hi[:, 0] < dl[0]) | (lo[:, 1] > dh[1]) | (hi[:, 1] < dl[1])
        return meets, allout

    def graph(self) -> None:
        f = self.fails
        a = self.arrays
        lab, rank, ptr = self.label, self.rank, self.ptr
        labelled = np.flatnonzero(lab != 0)
        last = ptr[labelled + 1] - 1
        ilo, ihi = a["E_lo"][last], a["E_hi"][last]
        # per step: may leave D / lies outside D
        meets_s, out_s = self._outside(a["E_lo"], a["E_hi"])
        step_cell = np.repeat(np.arange(lab.size), np.diff(ptr))
        ever_meets = np.zeros(lab.size, bool)
        ever_out = np.zeros(lab.size, bool)
        np.logical_or.at(ever_meets, step_cell, meets_s)
        np.logical_or.at(ever_out, step_cell, out_s)
        img_in_n = self.in_target(ilo, ihi) if self.in_target is not None else np.zeros(labelled.size, bool)
        leaf_in_n = self.in_target(self.lo, self.hi) if self.in_target is not None else np.zeros(lab.size, bool)
        meets_out, _ = self._outside(ilo, ihi)
        img_in_e = self.in_escape(ilo, ihi) if self.in_escape is not None else np.zeros(labelled.size, bool)
        src, dst = LeafIndex(self.dom, self.level, self.index).query(ilo, ihi)
        s_cell = labelled[src]
        is_reach = lab[s_cell] == F.REACH
        good = np.where(is_reach, leaf_in_n[dst] | ((lab[dst] == F.REACH) & (rank[dst] < rank[s_cell])),
                        (lab[dst] == F.LEAVE) & (rank[dst] < rank[s_cell]))
        n_bad = np.bincount(src[~good], minlength=labelled.size)
        first_bad = np.full(labelled.size, -1, np.int64)
        bad_src, bad_dst = src[~good], dst[~good]
        first_bad[bad_src[::-1]] = bad_dst[::-1]
        for name, code in (("reach", F.REACH), ("leave", F.LEAVE)):
            for i in np.flatnonzero(lab[labelled] == code):
                c = int(labelled[i])
                rk = int(rank[c])
                why = None
                if code == F.REACH:
                    if not bool(a["stays"][c]):
                        why = "a reach cell must claim `stays`"
                    elif ever_meets[c]:
                        j = int(np.flatnonzero(meets_s[ptr[c]:ptr[c + 1]])[0]) + 1
                        why = f"its step-{j} claim E_{j} may leave the domain, so its orbits are not shown to stay in D"
                    elif img_in_n[i]:
                        pass
                    elif rk == 0:
                        why = "rank 0, but its image E_k does not lie in the target"
                    elif n_bad[i]:
                        o = int(first_bad[i])
                        why = (f"rank {rk}, but its image meets cell {o} ({F.LABELS[int(lab[o])]}"
                               + (f", rank {int(rank[o])}" if lab[o] == F.REACH else "")
                               + "), which is neither in the target nor a reach cell of smaller rank")
                else:
                    if ever_out[c] or img_in_e[i]:
                        pass
                    elif rk == 0:
                        why = ("rank 0, but no step claim E_j, j <= k, lies outside the domain"
                               + (" and its image E_k does not lie in the escape region" if self.in_escape else ""))
                    elif n_bad[i]:
                        o = int(first_bad[i])
                        why = (f"rank {rk}, but its image meets cell {o} ({F.LABELS[int(lab[o])]}"
                               + (f", rank {int(rank[o])}" if lab[o] == F.LEAVE else "")
                               + ") inside the domain, which is not a leave cell of smaller rank")
                if why:
                    f.fail(name, f"cell {c} ({name}): {why}", c)
            f.ok(name)
        del meets_out

    # ---------------------------------------------------------------- fractions
    def fractions(self) -> dict:
        from ._fractions import fractions
        from ._pose_v2 import pose_fractions

        out = fractions(self)
        return pose_fractions(self, out) if self.coords == "pose" else out


def _select(chk: Checker2, all_cells: bool, sample: int | None, seed: int) -> np.ndarray:
    labelled = np.flatnonzero(chk.label != 0)
    if all_cells or sample is None or sample >= labelled.size:
        return labelled
    rng = np.random.default_rng(seed)
    return np.sort(rng.choice(labelled, size=int(sample), replace=False))


def verify_v2(path: Any, *, all_cells: bool = True, sample: int | None = None, seed: int = 0,
              backend: str = "auto", progress: Any = None) -> CertificateCheck:
    """Verify a version-2 certificate (module doc); see :func:`bvtheory.verify_certificate`."""
    t0, c0 = time.perf_counter(), time.process_time()
    cert = F.read_certificate(path)
    fails = Failures()
    for e in cert.digest_errors:
        fails.fail("digests", e)
    fails.ok("digests")
    chk = Checker2(cert, fails, backend)
    cells = {lab: int(np.sum(chk.label == code)) for code, lab in F.LABELS.items()}
    checked = {lab: 0 for lab in F.LABELS.values()}
    target: dict = {}
    fractions: dict = {}
    stats: dict = {}
    chosen = np.zeros(0, np.int64)
    notes = [f"re-derived: {'; '.join(REDERIVED)}", f"taken as given: {'; '.join(TRUSTED)}"]
    phases: dict[str, float] = {"read": time.perf_counter() - t0}
    cpu: dict[str, float] = {"read": time.process_time() - c0}
    marks = [time.process_time()]

    def phase(name: str, t: float) -> None:
        phases[name] = time.perf_counter() - t
        now = time.process_time()
        cpu[name] = now - marks[0]
        marks[0] = now

    t1 = time.perf_counter()
    if chk.structure() and chk.tiling():
        chk.hypotheses()
        phase("structure", t1)
        t1 = time.perf_counter()
        chk.maps()
        phase("maps", t1)
        t1 = time.perf_counter()
        target = chk.target()
        escape = chk.escape()
        if escape is not None:
            target = {**target, "escape": escape}
        phase("target", t1)
        chosen = _select(chk, all_cells, sample, seed)
        t1 = time.perf_counter()
        stats = chk.steps(chosen)
        phase("steps", t1)
        for code, lab in F.LABELS.items():
            checked[lab] = int(np.sum(chk.label[chosen] == code))
        t1 = time.perf_counter()
        chk.graph()
        phase("graph", t1)
        t1 = time.perf_counter()
        fractions = chk.fractions()
        phase("fractions", t1)
    stats["phase_seconds"] = phases
    stats["phase_cpu_seconds"] = cpu
    n_lab = int(np.sum(chk.label != 0))
    full = chosen.size == n_lab
    if fails.n:
        verdict = "invalid"
    elif not full:
        verdict = "sampled"
        notes.insert(0, sample_note(int(chosen.size), n_lab))
    else:
        verdict = "valid"
    return CertificateCheck(verdict == "valid", str(path), checked, cells, fails.items, fails.n, fails.checks, target,
                            fractions, time.perf_counter() - t0, full, verdict, 2, chk.backend,
                            time.process_time() - c0, notes, stats)
