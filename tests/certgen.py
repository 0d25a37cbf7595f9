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

import bvtheory as bv
from bvtheory import _certificate as C

#: Geometry of the test certificate: a small domain and start set so that a coarse grid resolves.
R_MAX = 1.5
HALF_WIDTH = 1.0
SPREAD = math.pi / 2
DT = 0.05


def _enclose(m: C.ArbMap, lo, hi, k: int, split: int = 2):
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

    with ctx.workprec(C.PRECISION):
        m = C.ArbMap(vehicle, DT)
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
        J = m.jacobian(C.Box(C._flint().arb(r_star), C._flint().arb(0.0)))
        Jf = np.array([[float(v.mid()) for v in row] for row in J])
        w, T = np.linalg.eig(Jf)
        T = np.real(T)
        T_inv = np.linalg.inv(T)
    meta = {"format": C.FORMAT, "version": C.VERSION, "vehicle": vehicle.to_dict(), "model": "two-sensor",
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


def _checker(meta: dict, arrays: dict) -> C._Checker:
    cert = C._Cert(Path("."), meta, arrays, "")
    return C._Checker(cert, C._Failures())


def _target_and_labels(meta: dict, arrays: dict, vehicle) -> None:
    from flint import ctx

    with ctx.workprec(C.PRECISION):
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


# =============================================================================== version 2 (test-only writer)
#
# Until the prover writes version 2 itself, these functions make version-2 certificates from the
# current prover: its interval map pushes every cell step by step as ``_push_batch`` does, but every
# claim is padded outwards (E_j by PAD_E, R_j by PAD_R cell widths) and the iteration continues from
# the padded sets, as the format's contract asks; the prover's own graph and labels then run on the
# padded final images (``_push`` is replaced for the duration of one ``prove_basin`` call).

PAD_E = 1e-6
PAD_R = 1e-6


def _v2_push_batch(imap, lo, hi, *, k_max, r_max, target, max_growth, region=None, pad_e=PAD_E, pad_r=PAD_R):
    """_push_batch with padded per-step claims: returns (images, per-cell step lists)."""
    from bvtheory import _basin_proof as bp
    from bvtheory import _ivnp as iv

    n, dim = lo.shape
    width = hi - lo
    res = bp._Images(np.ones(n, np.int32), np.full((n, dim), -np.inf), np.full((n, dim), np.inf),
                     np.zeros(n, bool), np.zeros(n, bool))
    steps = [[] for _ in range(n)]
    act = np.arange(n)
    Elo, Ehi = lo.copy(), hi.copy()
    c = 0.5 * (lo + hi)
    A = np.broadcast_to(np.eye(dim), (n, dim, dim)).copy()
    Rlo, Rhi = iv.down(lo - c), iv.up(hi - c)
    broken = np.zeros(n, bool)
    left = np.zeros(n, bool)
    for j in range(1, k_max + 1):
        w = width[act]
        Plo, Phi, jlo, jhi, cut1 = imap.image_jac(Elo, Ehi)
        Fclo, Fchi, cut2 = imap.image(c, c)
        cut = cut1 | cut2
        broken = broken | cut
        Blo, Bhi = bp._point_matmul(jlo, jhi, A)
        with np.errstate(invalid="ignore", over="ignore"):
            An = 0.5 * (Blo + Bhi)
            An = np.where(np.isfinite(An), An, np.eye(dim))
            Ailo, Aihi, ok = bp._inverse_enclosure(An)
            cn = 0.5 * (Fclo + Fchi)
            cn = np.where(np.isfinite(cn), cn, 0.0)
            broken = broken | ~ok
            u1 = bp._imatvec(Ailo, Aihi, iv.down(Fclo - cn), iv.up(Fchi - cn))
            G = bp._imatmul(Ailo, Aihi, Blo, Bhi)
            u2 = bp._imatvec(*G, Rlo, Rhi)
            Rlo, Rhi = iv.add(u1, u2)
            Rlo, Rhi = iv.down(Rlo - pad_r * w), iv.up(Rhi + pad_r * w)
            Llo, Lhi = bp._imatvec(An, An, Rlo, Rhi)
            Llo, Lhi = iv.down(Llo + cn), iv.up(Lhi + cn)
            use = (~broken)[:, None] & np.isfinite(Llo) & np.isfinite(Lhi)
            nlo = np.where(use, np.maximum(Plo, Llo), Plo)
            nhi = np.where(use, np.minimum(Phi, Lhi), Phi)
            nlo, nhi = iv.down(nlo - pad_e * w), iv.up(nhi + pad_e * w)
        if region is None:
            nlo[:, 0] = np.maximum(nlo[:, 0], 0.0)
        with np.errstate(invalid="ignore"):
            finite = np.all(np.isfinite(nlo) & np.isfinite(nhi) & (nlo <= nhi), axis=1)
            exits = ~finite | (nhi[:, 0] > r_max if region is None else region.meets_outside(nlo, nhi))
            gw = (nhi - nlo) / width[act]
            grown = ~(np.max(gw, axis=1) <= max_growth) | ((nhi[:, -1] - nlo[:, -1]) >= 2 * math.pi)
        # the step's claim as stored: with the frame where it is in use, else the box frame
        for i, ci in enumerate(act):
            if not finite[i]:
                continue
            mv = bool(~broken[i])
            if mv:
                cc, AA, rl, rh = cn[i].copy(), An[i].copy(), Rlo[i].copy(), Rhi[i].copy()
            else:
                cc = 0.5 * (nlo[i] + nhi[i])
                AA = np.eye(dim)
                rl, rh = iv.down(nlo[i] - cc), iv.up(nhi[i] - cc)
            steps[ci].append((nlo[i].copy(), nhi[i].copy(), cc, AA, rl, rh, mv, bool(cut[i])))
        inN = target.contains(nlo, nhi) & finite & ~exits if target is not None else np.zeros(len(act), bool)
        if region is None:
            stop_here = inN | (exits & finite) | ((j == k_max) & finite)
        else:
            stop_here = inN | (region.all_outside(nlo, nhi) & finite) | ((j == k_max) & finite)
        stop_prev = (grown | ~finite) & ~stop_here & (j > 1)
        stop_here |= (grown | ~finite) & (j == 1)
        idx = act[stop_here]
        res.k[idx] = j
        res.lo[idx], res.hi[idx] = nlo[stop_here], nhi[stop_here]
        res.stays[idx] = ~(exits | left)[stop_here]
        res.finite[idx] = finite[stop_here]
        idx = act[stop_prev]
        res.k[idx] = j - 1
        res.lo[idx], res.hi[idx] = Elo[stop_prev], Ehi[stop_prev]
        res.stays[idx] = ~left[stop_prev]
        res.finite[idx] = True
        keep = ~(stop_here | stop_prev)
        if not np.any(keep):
            break
        act = act[keep]
        Elo, Ehi = nlo[keep], nhi[keep]
        c, A = cn[keep], An[keep]
        Rlo, Rhi = Rlo[keep], Rhi[keep]
        broken = broken[keep]
        left = (left | exits)[keep]
    for i in range(n):
        steps[i] = steps[i][: int(res.k[i])]
    return res, steps


class _Recorder:
    """Replaces the prover's ``_push`` (both forms) and keeps every pushed cell's step claims."""

    def __init__(self, pad_e: float, pad_r: float) -> None:
        self.pad_e, self.pad_r = pad_e, pad_r
        self.steps: dict[tuple, list] = {}

    def __call__(self, imap, lo, hi, *, k_max, r_max, target, max_growth, region=None):
        from bvtheory import _basin_proof as bp

        n, dim = lo.shape
        out = bp._Images(np.ones(n, np.int32), np.full((n, dim), -np.inf), np.full((n, dim), np.inf),
                         np.zeros(n, bool), np.zeros(n, bool))
        for s in range(0, n, 4096):
            sl = slice(s, min(n, s + 4096))
            with np.errstate(all="ignore"):
                r, st = _v2_push_batch(imap, lo[sl], hi[sl], k_max=k_max, r_max=r_max, target=target,
                                       max_growth=max_growth, region=region, pad_e=self.pad_e, pad_r=self.pad_r)
            out.k[sl], out.lo[sl], out.hi[sl], out.stays[sl], out.finite[sl] = r.k, r.lo, r.hi, r.stays, r.finite
            for i, steps in enumerate(st):
                self.steps[(lo[s + i].tobytes(), hi[s + i].tobytes())] = steps
        return out


def _level_index(lo, hi, dom_lo, dom_hi, base):
    """(level, index) of leaves from their boxes (the prover's grids are dyadic refinements)."""
    w0 = (np.asarray(dom_hi) - np.asarray(dom_lo)) / np.asarray(base)
    ratio = w0[None, :] / (hi - lo)
    level = np.rint(np.log2(ratio[:, 0])).astype(np.int64)
    scale = np.asarray(base)[None, :] * (2.0 ** level)[:, None]
    index = np.floor((lo - np.asarray(dom_lo)) / (np.asarray(dom_hi) - np.asarray(dom_lo)) * scale + 0.5)
    return level.astype(np.int16), index.astype(np.int64)


def _v2_target(proof):
    """The target entry of a version-2 certificate from the prover's target."""
    from bvtheory import _basin_proof as bp
    from bvtheory import _ivnp as iv

    t = proof.target
    if t is None:
        return None
    inner = t.target if hasattr(t, "target") and not hasattr(t, "T_inv") else t
    d = bp._certified_target(inner)
    tlo, thi = bp._t_enclosure(inner.T_inv)
    ext = iv.up(iv.up(np.maximum(np.abs(tlo), np.abs(thi)).sum(axis=1)) * inner.rho)
    blo, bhi = iv.down(inner.z_star - ext), iv.up(inner.z_star + ext)
    m = bp.TARGET_SPLIT
    tt = np.arange(m + 1) / m
    edges = []
    for a in range(2):
        e = blo[a] + (bhi[a] - blo[a]) * tt
        e[0], e[-1] = blo[a], bhi[a]
        edges.append(e.tolist())
    d["cover"] = {"edges": edges}
    if inner is not t:
        return {"kind": "reduced-trapping-norm-box", "source": list(proof.vehicle.stimulus.source), "reduced": d}
    return d


def prove_v2(vehicle, path, *, pad_e=PAD_E, pad_r=PAD_R, **kwargs):
    """Prove the basin of ``vehicle`` with the current prover, record padded per-step claims and
    write a version-2 certificate to ``path``; returns (path, proof)."""
    from bvtheory import _basin_proof as bp
    from bvtheory import _pose_proof as pp
    from bvtheory.certificates import _format_v2 as fmt

    rec = _Recorder(pad_e, pad_r)
    saved = (bp._push, pp._push)
    bp._push = pp._push = rec
    try:
        proof = bv.prove_basin(vehicle, **kwargs)
    finally:
        bp._push, pp._push = saved
    lo, hi = proof.lo, proof.hi
    dim = lo.shape[1]
    if dim == 2:
        dom_lo, dom_hi = [0.0, -math.pi], [proof.r_max, math.pi]
        coords = "r-alpha"
    else:
        xs, ys = vehicle.stimulus.source
        dom_lo, dom_hi = [xs - proof.r_max, ys - proof.r_max, -math.pi], [xs + proof.r_max, ys + proof.r_max, math.pi]
        coords = "pose"
    base = [int(v) for v in proof.resolution]
    level, index = _level_index(lo, hi, dom_lo, dom_hi, base)
    cols = {k: [] for k in ("E_lo", "E_hi", "c", "A", "R_lo", "R_hi", "mv", "cut")}
    ptr = [0]
    k = np.zeros(len(lo), np.int32)
    for i in range(len(lo)):
        st = rec.steps[(lo[i].tobytes(), hi[i].tobytes())] if proof.label[i] != 0 else []
        k[i] = len(st)
        for s in st:
            for name, v in zip(cols, s):
                cols[name].append(v)
        ptr.append(ptr[-1] + len(st))
    m = ptr[-1]
    arrays = {"level": level, "index": index, "lo": lo, "hi": hi, "label": proof.label.astype(np.int8),
              "rank": proof.rank.astype(np.int32), "k": k, "stays": np.where(proof.label != 0, proof.stays, False),
              "step_ptr": np.array(ptr, np.int64)}
    for name in ("E_lo", "E_hi", "c", "R_lo", "R_hi"):
        arrays[name] = np.array(cols[name], float).reshape(m, dim)
    arrays["A"] = np.array(cols["A"], float).reshape(m, dim, dim)
    arrays["mv"] = np.array(cols["mv"], bool).reshape(m)
    arrays["cut"] = np.array(cols["cut"], bool).reshape(m)
    meta = {"vehicle": vehicle.to_dict(), "model": "two-sensor", "coordinates": coords,
            "domain": {"lo": dom_lo, "hi": dom_hi}, "periodic": [False] * (dim - 1) + [True], "base": base,
            "dt": proof.dt, "k_max": proof.k_max, "half_width": proof.half_width,
            "heading_spread": proof.heading_spread, "r_max": proof.r_max, "pads": {"E": pad_e, "R": pad_r},
            "target": _v2_target(proof), "fractions": proof.fractions}
    if proof.reason:
        meta["reason"] = proof.reason
    if dim == 3:
        meta["measure_split"] = int(proof.stats["measure_split"])
    fmt.write_certificate(path, meta, arrays)
    return Path(path), proof
