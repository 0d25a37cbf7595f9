"""A tiny, slow, hand-rolled basin certificate for the checker's tests (not the prover).

It encloses each cell's k-step image with the checker's own arb map (bisected 2 x 2), proves a
trapping box around the rest point with the checker's target routine, and labels cells by the
all-successors rule. Its only purpose is a valid certificate, built without ``bv.prove_basin``,
that the tamper tests can break one claim at a time.
"""

from __future__ import annotations

import hashlib
import io
import json
import math
from pathlib import Path

import numpy as np

from bvtheory.certificates import FORMAT, PRECISION, VERSION
from bvtheory.certificates._arb import load_flint
from bvtheory.certificates._format import Certificate
from bvtheory.certificates._radial_checker import RadialChecker
from bvtheory.certificates._radial_map import ArbRadialMap, Box
from bvtheory.certificates._report import Failures

#: Geometry of the test certificate: a small domain and start set so that a coarse grid resolves.
R_MAX = 1.5
HALF_WIDTH = 1.0
SPREAD = math.pi / 2
DT = 0.05


def _enclose(m: ArbRadialMap, lo, hi, k: int, split: int = 2):
    rs, as_ = np.linspace(lo[0], hi[0], split + 1), np.linspace(lo[1], hi[1], split + 1)
    ilo, ihi, stays = [math.inf, math.inf], [-math.inf, -math.inf], True
    for i in range(split):
        for j in range(split):
            st = m.iterate([rs[i], as_[j]], [rs[i + 1], as_[j + 1]], k)
            if st is None:
                return None
            z = st[-1]
            ilo = [min(ilo[0], float(z.r.lower())), min(ilo[1], float(z.a.lower()))]
            ihi = [max(ihi[0], float(z.r.upper())), max(ihi[1], float(z.a.upper()))]
            stays &= all(s.r.upper() <= R_MAX for s in st)
    down = [math.nextafter(v, -math.inf) - 1e-12 for v in ilo]
    up = [math.nextafter(v, math.inf) + 1e-12 for v in ihi]
    return down, up, stays


def write(path: Path, arrays: dict, meta: dict) -> Path:
    """Write JSON + NPZ with the sha256 of the NPZ (what ``BasinProof.save`` does)."""
    buf = io.BytesIO()
    np.savez(buf, **arrays)
    raw = buf.getvalue()
    npz = path.with_suffix(".npz")
    npz.write_bytes(raw)
    meta = {**meta, "arrays": npz.name, "arrays_sha256": hashlib.sha256(raw).hexdigest()}
    path.write_text(json.dumps(meta, indent=1))
    return path


def build(vehicle, nr: int = 12, na: int = 24, k: int = 10) -> tuple[dict, dict]:
    """(meta, arrays) of a valid certificate of ``vehicle`` (radial stimulus, source at the origin)."""
    from flint import ctx

    with ctx.workprec(PRECISION):
        m = ArbRadialMap(vehicle, DT)
        re = np.linspace(0.0, R_MAX, nr + 1)
        ae = np.linspace(-math.pi, math.pi, na + 1)
        ae[0], ae[-1] = -math.pi, math.pi
        lo, hi, ilo, ihi, stays = [], [], [], [], []
        for i in range(nr):
            for j in range(na):
                e = _enclose(m, [re[i], ae[j]], [re[i + 1], ae[j + 1]], k)
                lo.append([re[i], ae[j]])
                hi.append([re[i + 1], ae[j + 1]])
                if e is None:
                    ilo.append([0.0, -10.0])
                    ihi.append([10.0, 10.0])
                    stays.append(False)
                else:
                    ilo.append(e[0])
                    ihi.append(e[1])
                    stays.append(e[2])
        n = len(lo)
        # the target: the rest point, its Jacobian's eigenbasis, a box that the checker accepts
        from bvtheory._attractor import attractor

        r_star = float(attractor(vehicle, "two-sensor").radius)
        J = m.jacobian(Box(load_flint().arb(r_star), load_flint().arb(0.0)))
        Jf = np.array([[float(v.mid()) for v in row] for row in J])
        w, T = np.linalg.eig(Jf)
        T = np.real(T)
        T_inv = np.linalg.inv(T)
    meta = {"format": FORMAT, "version": VERSION, "vehicle": vehicle.to_dict(), "model": "two-sensor",
            "dt": DT, "coordinates": "r-alpha", "periodic": [False, True],
            "domain": {"lo": [0.0, -math.pi], "hi": [R_MAX, math.pi]},
            "target": {"kind": "trapping-norm-box", "z_star": [r_star, 0.0], "T": T.tolist(),
                       "T_inv": T_inv.tolist(), "rho": 0.0, "q": 1.0},
            "start_set": {"half_width": HALF_WIDTH, "heading_spread": SPREAD},
            "fractions": {"reach": 0.0, "leave": 0.0, "unresolved": 1.0},
            "hypotheses": ["test certificate built by tests/certgen.py"]}
    arrays = {"lo": np.array(lo), "hi": np.array(hi), "k": np.full(n, k, np.int32),
              "image_lo": np.array(ilo), "image_hi": np.array(ihi), "stays": np.array(stays),
              "label": np.zeros(n, np.int8), "rank": np.full(n, -1, np.int32)}
    _target_and_labels(meta, arrays, vehicle)
    return meta, arrays


def _checker(meta: dict, arrays: dict) -> RadialChecker:
    cert = Certificate(Path("."), meta, arrays, "")
    return RadialChecker(cert, Failures())


def _target_and_labels(meta: dict, arrays: dict, vehicle) -> None:
    from flint import ctx

    with ctx.workprec(PRECISION):
        # the largest rho (of a few) for which the checker's own target bound proves a trap
        for rho in (0.4, 0.3, 0.2, 0.15, 0.1, 0.05):
            meta["target"]["rho"], meta["target"]["q"] = rho, 0.9999
            chk = _checker(meta, arrays)
            out = chk.target()
            q = out.get("q_bound", math.inf)
            if q < 1 and out["offset_bound"] <= (1 - q) * rho * 0.5:
                meta["target"]["q"] = math.nextafter(q, 1.0)
                break
        else:
            raise AssertionError("no trapping box found")
        chk = _checker(meta, arrays)
        chk.target()
        assert chk.structure() and chk.tiling()
        label, rank = arrays["label"], arrays["rank"]
        big = np.iinfo(np.int64).max // 2
        in_n = chk._elementary_in_target()
        n = len(label)
        for c in range(n):
            if arrays["stays"][c] and chk.box_in_target(chk.ilo[c], chk.ihi[c]):
                label[c], rank[c] = 1, 0
            elif chk.ilo[c, 0] > R_MAX:
                label[c], rank[c] = 2, 0
        for level in range(1, 60):
            chk.label, chk.rank = label.astype(np.int64), rank.astype(np.int64)
            lab_o, rank_o = chk.label[chk.owner], chk.rank[chk.owner]
            reach_key = np.where(in_n, -1, np.where(lab_o == 1, rank_o, big))
            leave_key = np.where(lab_o == 2, rank_o, big)
            new = []
            for c in np.flatnonzero(label == 0):
                if arrays["stays"][c] and chk.ihi[c, 0] <= R_MAX:
                    wk = chk._worst_key(reach_key, int(c))
                    if wk is not None and wk[0] < level:
                        new.append((c, 1))
                        continue
                wk = chk._worst_key(leave_key, int(c))
                if wk is None or wk[0] < level:
                    new.append((c, 2))
            if not new:
                break
            for c, lab in new:
                label[c], rank[c] = lab, level
        # fractions with the checker's own measure
        chk.label, chk.rank = label.astype(np.int64), rank.astype(np.int64)
        fr = chk.fractions()["recomputed"]
        meta["fractions"] = {k: 0.5 * (v[0] + v[1]) for k, v in fr.items()}
