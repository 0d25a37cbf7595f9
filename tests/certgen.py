"""Version-2 certificates for the checker's tests, made from the prover's cells.

While a prover writes version 1 (one image per cell), :func:`prove_v2` makes version 2 of the same
proof: the prover's interval map pushes every cell step by step as its ``_push_batch`` does, every
claim padded outwards (E_j by PAD_E, R_j by PAD_R cell widths) and the iteration continued from
the padded sets, as the format asks; the prover's own graph and labels then run on the padded final
images. The file is written by the format's own writer (:mod:`bvtheory.certificates._format_v2`).
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

import bvtheory as bv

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
    from bvtheory.proofs import _interval_map as bp
    from bvtheory.proofs import _numpy_intervals as iv
    from bvtheory.proofs._images import Images

    n, dim = lo.shape
    width = hi - lo
    res = Images(np.ones(n, np.int32), np.full((n, dim), -np.inf), np.full((n, dim), np.inf),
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
        Blo, Bhi = bp.point_matmul(jlo, jhi, A)
        with np.errstate(invalid="ignore", over="ignore"):
            An = 0.5 * (Blo + Bhi)
            An = np.where(np.isfinite(An), An, np.eye(dim))
            Ailo, Aihi, ok = bp.inverse_enclosure(An)
            cn = 0.5 * (Fclo + Fchi)
            cn = np.where(np.isfinite(cn), cn, 0.0)
            broken = broken | ~ok
            u1 = bp.imatvec(Ailo, Aihi, iv.down(Fclo - cn), iv.up(Fchi - cn))
            G = bp.imatmul(Ailo, Aihi, Blo, Bhi)
            u2 = bp.imatvec(*G, Rlo, Rhi)
            Rlo, Rhi = iv.add(u1, u2)
            Rlo, Rhi = iv.down(Rlo - pad_r * w), iv.up(Rhi + pad_r * w)
            Llo, Lhi = bp.imatvec(An, An, Rlo, Rhi)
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
        from bvtheory.proofs._images import Images

        n, dim = lo.shape
        out = Images(np.ones(n, np.int32), np.full((n, dim), -np.inf), np.full((n, dim), np.inf),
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
    from bvtheory.proofs import _numpy_intervals as iv
    from bvtheory.proofs import _radial_target as bp

    t = proof.target
    if t is None:
        return None
    inner = t.target if hasattr(t, "target") and not hasattr(t, "T_inv") else t
    d = bp.certified_target(inner)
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
    from bvtheory.certificates import _format_v2 as fmt
    from bvtheory.proofs import _pose as pp
    from bvtheory.proofs import _radial as bp

    rec = _Recorder(pad_e, pad_r)
    saved = (bp.push, pp.push)
    bp.push = pp.push = rec
    try:
        proof = bv.prove_basin(vehicle, **kwargs)
    finally:
        bp.push, pp.push = saved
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
