"""Multi-step enclosures of cells: k Euler steps per cell by Lohner's method.

:func:`push` encloses the k-step images of many cells (in batches over threads);
:func:`push_batch` is one batch: the plain interval image intersected at every step with the
mean-value form carried in a moving frame, k chosen per cell (it stops at the target, at the exit
from the region, at ``k_max`` or before the image grows beyond ``max_growth`` cell widths).
Shared by the (r, alpha) prover (:mod:`bvtheory.proofs._radial`) and the pose prover
(:mod:`bvtheory.proofs._pose`), whose square region is passed as ``region``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from ..threads import thread_count
from . import _numpy_intervals as iv
from ._interval_map import IntervalMap, imatmul, imatvec, inverse_enclosure, point_matmul

#: Default longest time spanned by one graph edge: 40 Euler steps of dt = 0.05.
DEFAULT_T_MAX = 2.0
#: A k-step image may grow to this many widths of its cell (per coordinate) before k stops
#: growing: larger images meet many cells and rarely resolve.
DEFAULT_MAX_GROWTH = 3.0
#: Every claimed k-step image is widened outwards by this fraction of its cell's width (per
#: coordinate) before it is labelled and saved: a weaker claim, as sound, that leaves an
#: independent checker's looser enclosures room where the exact image touches the claim
#: (the invariant line alpha = +-pi; docs/proofs.md, "Padded images").
IMAGE_PAD = 1e-5
#: Cells processed per batch in the interval evaluation (bounds memory; cache-friendly).
BATCH = 4096


@dataclass
class Images:
    k: np.ndarray
    lo: np.ndarray
    hi: np.ndarray
    stays: np.ndarray
    finite: np.ndarray


def push(imap: IntervalMap, lo: np.ndarray, hi: np.ndarray, *, k_max: int, r_max: float,
          target: Any, max_growth: float, region: Any = None) -> Images:
    """k-step enclosures of the cells (n, dim), in batches (``region``: see :func:`push_batch`),
    widened by :data:`IMAGE_PAD`."""
    n, dim = lo.shape
    out = Images(np.ones(n, np.int32), np.full((n, dim), -np.inf), np.full((n, dim), np.inf),
                  np.zeros(n, bool), np.zeros(n, bool))
    slices = [slice(s, min(n, s + BATCH)) for s in range(0, n, BATCH)]

    def run(sl: slice) -> None:
        with np.errstate(all="ignore"):  # inf - inf, 0 * inf: NaN bounds are read as "unknown"
            r = push_batch(imap, lo[sl], hi[sl], k_max=k_max, r_max=r_max, target=target,
                            max_growth=max_growth, region=region)
        out.k[sl], out.lo[sl], out.hi[sl], out.stays[sl], out.finite[sl] = r.k, r.lo, r.hi, r.stays, r.finite

    threads = thread_count()
    if threads > 1 and len(slices) > 1:
        # NumPy releases the GIL inside its array loops: batches run side by side on the cores
        from concurrent.futures import ThreadPoolExecutor

        with ThreadPoolExecutor(threads) as pool:
            list(pool.map(run, slices))
    else:
        for sl in slices:
            run(sl)
    pad = IMAGE_PAD * (hi - lo)
    with np.errstate(invalid="ignore"):
        out.lo, out.hi = iv.down(out.lo - pad), iv.up(out.hi + pad)
    return out


def push_batch(imap: IntervalMap, lo: np.ndarray, hi: np.ndarray, *, k_max: int, r_max: float,
                target: Any, max_growth: float, record: list | None = None, region: Any = None) -> Images:
    """k-step enclosures of one batch of cells by Lohner's method (the mean-value form carried
    in a moving frame: iterate j is enclosed as {c_j + A_j u : u in R_j}, with A_j the midpoint of
    the interval Jacobian product, so the enclosure follows the linearised deformation instead of
    wrapping it in boxes), intersected at every step with the plain interval image.

    The region is D of the (r, alpha) map (r <= r_max; r >= 0 clamps every enclosure) unless
    ``region`` is given: an object whose ``meets_outside(lo, hi)`` (n,) bool says which boxes may
    leave it (the pose form's square, :mod:`bvtheory.proofs._pose`); nothing is clamped then.
    ``target`` has ``contains(lo, hi)`` (boxes proved inside N). The last coordinate is the angle
    (a box 2 pi wide in it stops growing k)."""
    n, dim = lo.shape
    width = hi - lo
    res = Images(np.ones(n, np.int32), np.full((n, dim), -np.inf), np.full((n, dim), np.inf),
                  np.zeros(n, bool), np.zeros(n, bool))
    act = np.arange(n)
    Elo, Ehi = lo.copy(), hi.copy()
    c = 0.5 * (lo + hi)
    A = np.broadcast_to(np.eye(dim), (n, dim, dim)).copy()
    Rlo, Rhi = iv.down(lo - c), iv.up(hi - c)
    broken = np.zeros(n, bool)
    left = np.zeros(n, bool)  # some earlier iterate may have left the region (pose form only)
    for j in range(1, k_max + 1):
        Plo, Phi, jlo, jhi, cut1 = imap.image_jac(Elo, Ehi)
        Fclo, Fchi, cut2 = imap.image(c, c)
        broken = broken | cut1 | cut2
        Blo, Bhi = point_matmul(jlo, jhi, A)
        with np.errstate(invalid="ignore", over="ignore"):
            An = 0.5 * (Blo + Bhi)
            An = np.where(np.isfinite(An), An, np.eye(dim))
            Ailo, Aihi, ok = inverse_enclosure(An)
            cn = 0.5 * (Fclo + Fchi)
            cn = np.where(np.isfinite(cn), cn, 0.0)
            broken = broken | ~ok
            # R_j = [A_j^-1] ([f(c)] - c_j) + ([A_j^-1] [B]) R_{j-1}
            u1 = imatvec(Ailo, Aihi, iv.down(Fclo - cn), iv.up(Fchi - cn))
            G = imatmul(Ailo, Aihi, Blo, Bhi)
            u2 = imatvec(*G, Rlo, Rhi)
            Rlo, Rhi = iv.add(u1, u2)
            # box of c_j + A_j R_j
            Llo, Lhi = imatvec(An, An, Rlo, Rhi)
            Llo, Lhi = iv.down(Llo + cn), iv.up(Lhi + cn)
            use = (~broken)[:, None] & np.isfinite(Llo) & np.isfinite(Lhi)
            nlo = np.where(use, np.maximum(Plo, Llo), Plo)
            nhi = np.where(use, np.minimum(Phi, Lhi), Phi)
        if region is None:
            nlo[:, 0] = np.maximum(nlo[:, 0], 0.0)  # r >= 0 for every true iterate
        if record is not None:  # for the soundness tests: every inner enclosure
            record.append((act.copy(), nlo.copy(), nhi.copy()))
        with np.errstate(invalid="ignore"):
            finite = np.all(np.isfinite(nlo) & np.isfinite(nhi) & (nlo <= nhi), axis=1)
            exits = ~finite | (nhi[:, 0] > r_max if region is None else region.meets_outside(nlo, nhi))
            w = (nhi - nlo) / width[act]
            grown = ~(np.max(w, axis=1) <= max_growth) | ((nhi[:, -1] - nlo[:, -1]) >= 2 * math.pi)
        inN = target.contains(nlo, nhi) & finite & ~exits if target is not None else np.zeros(len(act), bool)
        if region is None:
            stop_here = inN | (exits & finite) | ((j == k_max) & finite)
        else:
            # the pose form goes on past a possible exit (such a cell cannot be reach any more, and
            # for leave every orbit only has to be outside at the last step or in a leave cell)
            # until the image is entirely outside
            stop_here = inN | (region.all_outside(nlo, nhi) & finite) | ((j == k_max) & finite)
        stop_prev = (grown | ~finite) & ~stop_here & (j > 1)
        stop_here |= (grown | ~finite) & (j == 1)
        idx = act[stop_here]
        res.k[idx] = j
        res.lo[idx], res.hi[idx] = nlo[stop_here], nhi[stop_here]
        res.stays[idx] = ~(exits | left)[stop_here]
        res.finite[idx] = finite[stop_here]
        idx = act[stop_prev]  # these stop with the previous step's image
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
    return res



def merge_images(imgs: Images, old: np.ndarray, same: np.ndarray, fresh: Images) -> Images:
    """Images of a refined grid: the unchanged leaves' from ``imgs`` (indices ``old``), the rest
    from ``fresh``."""
    n = same.size
    dim = fresh.lo.shape[1]
    out = Images(np.empty(n, np.int32), np.empty((n, dim)), np.empty((n, dim)), np.empty(n, bool),
                  np.empty(n, bool))
    for name in ("k", "lo", "hi", "stays", "finite"):
        a = getattr(out, name)
        a[same] = getattr(imgs, name)[old]
        a[~same] = getattr(fresh, name)
    return out
