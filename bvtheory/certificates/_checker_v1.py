"""The checker of version-1 certificates (one claimed image per cell), on the version-2 machinery.

A version-1 file has no leaf levels: its cells must be a dyadic refinement of the uniform base grid
its ``resolution`` names (as the prover that wrote them made them), and their (level, index) are
inferred from the boxes; the tiling, the graph, the target and the fractions are then checked as
in version 2 (:mod:`bvtheory.certificates._checker_v2`). Per cell the claims are f^k(X) inside
the claimed image (the angle modulo 2 pi), ``stays`` for reach cells, and for a leave cell of rank
0 whose image is not outside D that some inner iterate is: the checker encloses the iterates itself
(:mod:`bvtheory.certificates._own_images`). The target has no stored cover: q is bounded on the
prover's documented 12 x 12 sub-boxes of N's bounding box (refined where needed). The hypotheses
must be present; version 1 defines no regeneration of them, and no digest of the JSON (only of the
NPZ file): an edit of a JSON number is caught only where a claim stops holding for it.
"""

from __future__ import annotations

import math
import time
from typing import Any

import numpy as np

from . import _format_v2 as F
from ._checker_v2 import Checker2, _select
from ._format_v1 import CertificateV1, read_v1
from ._leaves import Domain, LeafIndex
from ._report import CertificateCheck, Failures, sample_note
from ._targets import V1_COVER

REDERIVED_V1 = ("every labelled cell's claimed image (or the sample's), by the checker's own k-step enclosure",
                "`stays` of reach cells and the inner exit of rank-0 leave cells", "the tiling of the domain",
                "the graph, labels and ranks from the claimed images",
                "the target's contraction bound q and offset (on 12 x 12 sub-boxes of N's bounding box)",
                "the start-set fractions", "the digest of the arrays file")
TRUSTED_V1 = ("the vehicle, dt, the domain, the start set and k: the statement proved",
              "the hypotheses' text (version 1 has no rule to regenerate it), the JSON (no digest in version 1)")


def _infer_leaves(dom_lo: np.ndarray, dom_hi: np.ndarray, base: np.ndarray, lo: np.ndarray, hi: np.ndarray
                  ) -> tuple[np.ndarray, np.ndarray] | str:
    """(level, index) of dyadic cells of the base grid from their boxes, or why they are not."""
    w0 = (dom_hi - dom_lo) / base
    ratio = w0[None, :] / (hi - lo)
    with np.errstate(divide="ignore", invalid="ignore"):
        lv = np.log2(ratio)
    level = np.rint(lv[:, 0]).astype(np.int64)
    bad = np.flatnonzero(~np.all(np.abs(lv - level[:, None]) < 1e-6, axis=1) | (level < 0) | (level > 20))
    if bad.size:
        c = int(bad[0])
        return (f"cell {c} ({lo[c].tolist()} - {hi[c].tolist()}) is not a dyadic refinement of the {base.tolist()} "
                "base grid: the version-1 checker needs the prover's grid")
    scale = base[None, :] * (2.0 ** level)[:, None]
    index = np.floor((lo - dom_lo) / (dom_hi - dom_lo) * scale + 0.5).astype(np.int64)
    return level, index


class Checker1(Checker2):
    """One verification run of a version-1 certificate (module doc)."""

    def __init__(self, cert: CertificateV1, fails: Failures, backend: str = "auto") -> None:
        from bvtheory._resources import check_sizes
        from bvtheory.vehicle import Vehicle

        m = cert.meta
        self.cert, self.fails = cert, fails  # type: ignore[assignment]
        try:
            self.vehicle = Vehicle.from_dict(m["vehicle"])
        except (ValueError, TypeError, KeyError) as exc:
            raise F.CertificateError(f"{str(cert.path)!r}: field `vehicle` is not a valid vehicle: {exc}") from None
        check_sizes("verify-certificate", "the certificate's vehicle", kernels=int(self.vehicle.connection.n_params),
                    fix="this certificate cannot be checked within the limit")
        self.coords = m["coordinates"]
        self.dim = cert.dim
        self.dt = float(m["dt"])
        a = cert.arrays
        self.k = a["k"].astype(np.int64)
        self.k_max = int(m.get("k_max", max(int(self.k.max()), 1)))
        if self.coords == "r-alpha":
            self.r_max = float(m["domain"]["hi"][0])
        else:
            self.r_max = float(m["domain"]["hi"][0]) - float(self.vehicle.stimulus.source[0])
        dom_lo, dom_hi = np.array(m["domain"]["lo"], float), np.array(m["domain"]["hi"], float)
        if "resolution" in m:
            base = np.array(m["resolution"], np.int64)
        else:
            base = np.rint((dom_hi - dom_lo) / np.max(a["hi"] - a["lo"], axis=0)).astype(np.int64)
        self.dom = Domain(dom_lo, dom_hi, base, self.dim - 1)
        ss = m["start_set"]
        # the fields the version-2 machinery reads
        self.meta = {**m, "half_width": ss["half_width"], "heading_spread": ss["heading_spread"],
                     "measure_split": ss.get("measure_split", 8), "r_max": self.r_max, "k_max": self.k_max}
        self.label = a["label"].astype(np.int64)
        self.rank = a["rank"].astype(np.int64)
        self.arrays = a
        self.ptr = np.zeros(self.label.size + 1, np.int64)
        self.backend_pref = backend
        self.backend = ""
        self.in_target = None
        self.own: dict = {}
        self.leaves_ok = True
        got = _infer_leaves(dom_lo, dom_hi, base, a["lo"], a["hi"])
        if isinstance(got, str):
            self.leaves_ok, self.why_leaves = False, got
            self.level = np.zeros(self.label.size, np.int64)
            self.index = np.zeros((self.label.size, self.dim), np.int64)
        else:
            self.level, self.index = got

    # ---------------------------------------------------------------- structure
    def structure(self) -> bool:
        f = self.fails
        ok = True
        dom = self.dom
        if self.coords == "r-alpha":
            want_lo, want_hi = [0.0, -math.pi], [self.r_max, math.pi]
        else:
            xs, ys = (float(v) for v in self.vehicle.stimulus.source)
            want_lo, want_hi = [xs - self.r_max, ys - self.r_max, -math.pi], [xs + self.r_max, ys + self.r_max, math.pi]
        if dom.lo.tolist() != want_lo or dom.hi.tolist() != want_hi:
            f.fail("structure", f"the domain must be lo {want_lo}, hi {want_hi}, got lo {dom.lo.tolist()}, hi "
                                f"{dom.hi.tolist()}")
            return False
        lab, rank, k = self.label, self.rank, self.k
        il, ih = self.arrays["image_lo"], self.arrays["image_hi"]
        checks = [
            (~np.isin(lab, (0, 1, 2)), lambda c: f"its label is {lab[c]}, not 0 (unresolved), 1 (reach) or 2 (leave)"),
            ((lab == 0) & (rank != -1), lambda c: f"it is unresolved, so its rank must be -1 (got rank {rank[c]})"),
            ((lab != 0) & (rank < 0), lambda c: f"it is labelled, so its rank must be >= 0 (got rank {rank[c]})"),
            ((k < 1) | (k > self.k_max), lambda c: f"its k must be in 1..k_max = {self.k_max} (got k {k[c]})"),
            (np.any(il > ih, axis=1), lambda c: "its image_lo is above its image_hi"),
        ]
        for mask, why in checks:
            idx = np.flatnonzero(mask)
            if idx.size:
                c = int(idx[0])
                f.fail("structure", f"cell {c}: {why(c)}; {idx.size} such cell(s)", c)
                ok = False
        if not self.leaves_ok:
            f.fail("tiling", self.why_leaves)
            return False
        if ok:
            f.ok("structure")
        return ok

    def hypotheses(self) -> None:
        self.fails.ok("hypotheses")     # present (the reader requires them); version 1 has no regeneration

    # ---------------------------------------------------------------- target
    def target(self) -> dict:
        from ._pose_v2 import pose_target
        from ._targets import trapping_box

        t = self.meta["target"]
        if t is None:
            self.fails.ok("target")
            return {"kind": None}
        if self.coords == "r-alpha":
            if t.get("kind") != "trapping-norm-box":
                self.fails.fail("target", f"an (r, alpha) certificate's target must be 'trapping-norm-box', got "
                                          f"{t.get('kind')!r}")
                return {"kind": t.get("kind")}
            out, self.in_target = trapping_box(self, {**t, "offset": t.get("offset", 0.0)}, self.r_max, V1_COVER)
        else:
            out, self.in_target = pose_target(self, t, V1_COVER)
        self.fails.ok("target")
        return out

    # ---------------------------------------------------------------- the claimed images
    def region(self) -> tuple[float, ...]:
        if self.coords == "r-alpha":
            return (0.0, self.r_max)
        d = self.dom
        return (float(d.lo[0]), float(d.hi[0]), float(d.lo[1]), float(d.hi[1]))

    def steps(self, cells: np.ndarray) -> dict:
        from ._own_images import check_images, iterate_python

        f = self.fails
        a = self.arrays
        il, ih = a["image_lo"][cells], a["image_hi"][cells]
        meets, allout = self._outside(il, ih)
        need_stays = self.label[cells] == F.REACH
        need_exit = (self.label[cells] == F.LEAVE) & (self.rank[cells] == 0) & ~allout
        iterate = self.cmap.iterate if self.cmap is not None else (
            lambda lo, hi, k, reg: iterate_python(self.pmap, lo, hi, k, reg))
        res = check_images(iterate, self.lo[cells], self.hi[cells], self.k[cells], il, ih, self.region(),
                           need_stays, need_exit)
        for row, why in sorted(res["bad"].items()):
            c = int(cells[row])
            f.fail("steps", f"cell {c} ({F.LABELS[int(self.label[c])]}, k = {int(self.k[c])}): {why}", c)
        self.own = {"exit_ok": {int(cells[i]) for i in np.flatnonzero(need_exit) if i not in res["bad"]}}
        f.ok("steps")
        return {"cells": int(cells.size), "steps": int(self.k[cells].sum()), "boxes": int(res["boxes"])}

    # ---------------------------------------------------------------- graph
    def graph(self) -> None:
        f = self.fails
        a = self.arrays
        lab, rank = self.label, self.rank
        labelled = np.flatnonzero(lab != 0)
        ilo, ihi = a["image_lo"][labelled], a["image_hi"][labelled]
        meets_out, all_out = self._outside(ilo, ihi)
        img_in_n = self.in_target(ilo, ihi) if self.in_target is not None else np.zeros(labelled.size, bool)
        leaf_in_n = self.in_target(self.lo, self.hi) if self.in_target is not None else np.zeros(lab.size, bool)
        src, dst = LeafIndex(self.dom, self.level, self.index).query(ilo, ihi)
        s_cell = labelled[src]
        good = np.where(lab[s_cell] == F.REACH, leaf_in_n[dst] | ((lab[dst] == F.REACH) & (rank[dst] < rank[s_cell])),
                        (lab[dst] == F.LEAVE) & (rank[dst] < rank[s_cell]))
        n_bad = np.bincount(src[~good], minlength=labelled.size)
        first_bad = np.full(labelled.size, -1, np.int64)
        first_bad[src[~good][::-1]] = dst[~good][::-1]
        exit_ok = self.own.get("exit_ok", set())
        for name, code in (("reach", F.REACH), ("leave", F.LEAVE)):
            for i in np.flatnonzero(lab[labelled] == code):
                c, rk = int(labelled[i]), int(rank[labelled[i]])
                why = None
                if code == F.REACH:
                    if not bool(a["stays"][c]):
                        why = "a reach cell must claim `stays`"
                    elif meets_out[i]:
                        why = "its image may leave the domain"
                    elif img_in_n[i]:
                        pass
                    elif rk == 0:
                        why = "rank 0, but its image does not lie in the target"
                    elif n_bad[i]:
                        o = int(first_bad[i])
                        why = (f"rank {rk}, but its image meets cell {o} ({F.LABELS[int(lab[o])]}"
                               + (f", rank {int(rank[o])}" if lab[o] == F.REACH else "")
                               + "), which is neither in the target nor a reach cell of smaller rank")
                else:
                    if all_out[i]:
                        pass
                    elif rk == 0:
                        if c not in exit_ok:
                            why = "rank 0, but neither its image nor an inner iterate is shown to lie outside D"
                    elif n_bad[i]:
                        o = int(first_bad[i])
                        why = (f"rank {rk}, but its image meets cell {o} ({F.LABELS[int(lab[o])]}"
                               + (f", rank {int(rank[o])}" if lab[o] == F.LEAVE else "")
                               + ") inside the domain, which is not a leave cell of smaller rank")
                if why:
                    f.fail(name, f"cell {c} ({name}): {why}", c)
            f.ok(name)


def verify_v1(path: Any, *, all_cells: bool = True, sample: int | None = None, seed: int = 0,
              backend: str = "auto", meta: dict | None = None) -> CertificateCheck:
    """Verify a version-1 certificate (module doc); see :func:`bvtheory.verify_certificate`."""
    t0, c0 = time.perf_counter(), time.process_time()
    cert = read_v1(path, meta)
    fails = Failures()
    if cert.sha256 != cert.meta["arrays_sha256"]:
        fails.fail("digests", f"the arrays file's sha256 is {cert.sha256}, the certificate names "
                              f"{cert.meta['arrays_sha256']!r}: the arrays were changed or damaged")
    fails.ok("digests")
    chk = Checker1(cert, fails, backend)
    cells = {lab: int(np.sum(chk.label == code)) for code, lab in F.LABELS.items()}
    checked = {lab: 0 for lab in F.LABELS.values()}
    target: dict = {}
    fractions: dict = {}
    stats: dict = {}
    chosen = np.zeros(0, np.int64)
    notes = [f"re-derived: {'; '.join(REDERIVED_V1)}", f"taken as given: {'; '.join(TRUSTED_V1)}"]
    if chk.structure() and chk.tiling():
        chk.hypotheses()
        chk.maps()
        target = chk.target()
        chosen = _select(chk, all_cells, sample, seed)
        # rank-0 leave cells whose image is not outside rest on an inner exit: always re-evaluated
        il, ih = cert.arrays["image_lo"], cert.arrays["image_hi"]
        _, allout = chk._outside(il, ih)
        exit_cells = np.flatnonzero((chk.label == F.LEAVE) & (chk.rank == 0) & ~allout)
        todo = np.union1d(chosen, exit_cells)
        stats = chk.steps(todo)
        for code, lab in F.LABELS.items():
            checked[lab] = int(np.sum(chk.label[chosen] == code))
        chk.graph()
        fractions = chk.fractions()
    n_lab = int(np.sum(chk.label != 0))
    full = chosen.size == n_lab
    verdict = "invalid" if fails.n else ("valid" if full else "sampled")
    if verdict == "sampled":
        notes.insert(0, sample_note(int(chosen.size), n_lab))
    return CertificateCheck(verdict == "valid", str(path), checked, cells, fails.items, fails.n, fails.checks, target,
                            fractions, time.perf_counter() - t0, full, verdict, 1, chk.backend,
                            time.process_time() - c0, notes, stats)
