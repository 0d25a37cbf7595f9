"""The checker's own k-step images of cells, against claims of the last image only (version 1).

A version-1 certificate claims for each cell X only its k-step image: f^k(X) inside
[image_lo, image_hi] (the angle modulo 2 pi), ``stays`` (no iterate leaves D) and, for a leave
cell of rank 0 whose image is not outside D, that some inner iterate is. The checker encloses
f^1(X), ..., f^k(X) itself (Lohner's method in its compiled arithmetic,
:meth:`bvtheory.certificates._compiled.CompiledMap.iterate`, on the checker's own map) and
compares. A cell whose enclosure does not fit is halved along its widest side (relative to the
cell), and the halves are enclosed again (f^k of the cell is the union of its halves' images),
up to :data:`MAX_DEPTH` halvings and :data:`MAX_BOXES` boxes a cell; a box's midpoint whose
image lies certainly outside the claim refutes it at once.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

#: Halvings of one cell at most, and boxes per cell at most.
MAX_DEPTH = 16
MAX_BOXES = 4096


def _inside(olo: np.ndarray, ohi: np.ndarray, ilo: np.ndarray, ihi: np.ndarray, p: int) -> np.ndarray:
    """Enclosures (n, d) inside the claims, the angle (coordinate p) modulo 2 pi."""
    ok = np.ones(olo.shape[0], bool)
    for a in range(olo.shape[1]):
        if a == p:
            continue
        ok &= (olo[:, a] >= ilo[:, a]) & (ohi[:, a] <= ihi[:, a])
    with np.errstate(invalid="ignore"):
        s = np.round((0.5 * (ilo[:, p] + ihi[:, p]) - 0.5 * (olo[:, p] + ohi[:, p])) / (2 * math.pi))
    fit = np.zeros(olo.shape[0], bool)
    for ds in (0.0, -1.0, 1.0):
        k = s + ds
        # k 2 pi enclosed outward: float(2 pi) is 2.4e-16 below 2 pi
        lo_sh = np.where(k >= 0, k * 6.283185307179586, k * 6.283185307179587)
        hi_sh = np.where(k >= 0, k * 6.283185307179587, k * 6.283185307179586)
        a0 = np.nextafter(np.nextafter(olo[:, p] + lo_sh, -np.inf), -np.inf)
        a1 = np.nextafter(np.nextafter(ohi[:, p] + hi_sh, np.inf), np.inf)
        fit |= (a0 >= ilo[:, p]) & (a1 <= ihi[:, p])
    full = (ihi[:, p] - ilo[:, p]) >= 2 * math.pi
    return ok & (fit | full) & np.all(np.isfinite(olo) & np.isfinite(ohi), axis=1)


def check_images(iterate: Any, lo: np.ndarray, hi: np.ndarray, k: np.ndarray, ilo: np.ndarray, ihi: np.ndarray,
                 region: tuple[float, ...], need_stays: np.ndarray, need_exit: np.ndarray) -> dict:
    """Check the claims of cells (rows of ``lo``/``hi`` (n, d), ``k``, the claimed image
    ``ilo``/``ihi``) with ``iterate(lo, hi, k, region) -> (lo, hi, flags)`` (the compiled
    :meth:`CompiledMap.iterate` or :func:`iterate_python`): returns {"bad": {row: reason},
    "boxes": boxes enclosed}. ``need_stays`` (n,) cells whose every iterate must be shown inside
    the region, ``need_exit`` (n,) cells for which some iterate must be shown outside it (every
    box of the cell)."""
    n, d = lo.shape
    p = d - 1
    rows = np.arange(n)
    blo, bhi, depth = lo.copy(), hi.copy(), np.zeros(n, np.int64)
    width = hi - lo
    count = np.ones(n, np.int64)
    bad: dict[int, str] = {}
    boxes = 0
    while rows.size:
        olo, ohi, flags = iterate(blo, bhi, k[rows], region)
        boxes += rows.size
        ok = _inside(olo, ohi, ilo[rows], ihi[rows], p)
        ok &= ~need_stays[rows] | ((flags & 1) == 1)
        ok &= ~need_exit[rows] | ((flags & 2) == 2)
        fail = np.flatnonzero(~ok)
        if not fail.size:
            break
        # refutation: the midpoint of a failing box mapped certainly outside the claim
        mid = 0.5 * (blo[fail] + bhi[fail])
        mlo, mhi, _ = iterate(mid, mid, k[rows[fail]], region)
        for j, i in enumerate(fail):
            r = int(rows[i])
            if r not in bad and np.all(np.isfinite(mlo[j])) and _certainly_outside(mlo[j], mhi[j], ilo[r], ihi[r], p):
                bad[r] = (f"the claim is false: the point {np.round(mid[j], 12).tolist()} of the cell maps under "
                          f"f^{int(k[r])} to {np.round(0.5 * (mlo[j] + mhi[j]), 10).tolist()}, outside the claimed "
                          "image")
        keep = [i for i in fail if int(rows[i]) not in bad]
        nxt_rows, nxt_lo, nxt_hi, nxt_depth = [], [], [], []
        for i in keep:
            r = int(rows[i])
            if depth[i] >= MAX_DEPTH or count[r] + 1 > MAX_BOXES:
                why = ("its enclosure of f^k is not inside the claimed image" if not _inside(
                    olo[i:i + 1], ohi[i:i + 1], ilo[r:r + 1], ihi[r:r + 1], p)[0]
                    else ("an iterate is not shown to stay in D" if need_stays[r] and not flags[i] & 1
                          else "no iterate is shown to lie outside D"))
                bad[r] = f"{why} (within {MAX_BOXES} boxes, {MAX_DEPTH} halvings)"
                continue
            a = int(np.argmax((bhi[i] - blo[i]) / np.maximum(width[r], 1e-300)))
            m = 0.5 * (blo[i, a] + bhi[i, a])
            h1, l2 = bhi[i].copy(), blo[i].copy()
            h1[a], l2[a] = m, m
            nxt_rows += [r, r]
            nxt_lo += [blo[i], l2]
            nxt_hi += [h1, bhi[i]]
            nxt_depth += [depth[i] + 1, depth[i] + 1]
            count[r] += 1
        if not nxt_rows:
            break
        rows = np.array(nxt_rows, np.int64)
        rows_ok = np.array([r not in bad for r in nxt_rows])
        rows = rows[rows_ok]
        blo, bhi = np.array(nxt_lo)[rows_ok], np.array(nxt_hi)[rows_ok]
        depth = np.array(nxt_depth, np.int64)[rows_ok]
    return {"bad": bad, "boxes": boxes}


def _certainly_outside(zlo: np.ndarray, zhi: np.ndarray, ilo: np.ndarray, ihi: np.ndarray, p: int) -> bool:
    """The (tiny) box [zlo, zhi] lies outside [ilo, ihi] on every lift of the angle."""
    for a in range(zlo.size):
        if a != p and (zhi[a] < ilo[a] or zlo[a] > ihi[a]):
            return True
    if ihi[p] - ilo[p] >= 2 * math.pi:
        return False
    s0 = round((0.5 * (ilo[p] + ihi[p]) - 0.5 * (zlo[p] + zhi[p])) / (2 * math.pi))
    for s in range(s0 - 2, s0 + 3):
        lo_ = zlo[p] + s * 6.283185307179586 - 1e-15 * (1 + abs(s))
        hi_ = zhi[p] + s * 6.283185307179587 + 1e-15 * (1 + abs(s))
        if not (hi_ < ilo[p] or lo_ > ihi[p]):
            return False
    return True


def iterate_python(bmap: Any, lo: np.ndarray, hi: np.ndarray, k: np.ndarray, region: tuple[float, ...]
                   ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The Python backend's form of :meth:`CompiledMap.iterate` (the same Lohner steps on
    python-flint balls; the fallback without a C compiler)."""
    from . import _balls as B
    from ._step_claims import inverse, matmul, matvec

    arb = bmap.arb
    n, d = lo.shape
    olo, ohi = np.empty((n, d)), np.empty((n, d))
    flags = np.zeros(n, np.int32)
    with B.flint().ctx.workprec(B.PRECISION):
        for i in range(n):
            E = bmap.box(lo[i], hi[i])
            c = [0.5 * (float(a) + float(b)) for a, b in zip(lo[i], hi[i])]
            A = np.eye(d)
            R = [e - v for e, v in zip(E, c)]
            broken, inside, out, fin = False, True, False, True
            for _ in range(int(k[i])):
                H = E if broken else [B.hull(e, arb(v)) for e, v in zip(E, c)]
                Y, J, ctx = bmap.image_jac(H)
                Y = [B.meet(y, v) for y, v in zip(Y, bmap.image(H)[0])]
                if ctx.whole or not all(x.is_finite() for row in J for x in row):
                    broken = True
                if not broken:
                    fm = bmap.plain([arb(v) for v in c], B.Ctx(ctx.chosen))
                    Ab = [[arb(float(A[a, b])) for b in range(d)] for a in range(d)]
                    Bm = matmul(J, Ab)
                    An = np.array([[float(x.mid()) for x in row] for row in Bm])
                    cn = [float(v.mid()) for v in fm]
                    Ai = inverse(An)
                    if Ai is None or not all(v.is_finite() for v in fm):
                        broken = True
                    else:
                        R = [a + b for a, b in zip(matvec(Ai, [v - cc for v, cc in zip(fm, cn)], interval=False),
                                                   matvec(matmul(Ai, Bm), R))]
                        L = matvec([[arb(float(An[a, b])) for b in range(d)] for a in range(d)], R, interval=False)
                        Y = [B.meet(y, l + cc) for y, l, cc in zip(Y, L, cn)]
                        c, A = cn, An
                E = Y
                if d == 2:
                    E[0] = B.meet(E[0], arb.union(arb(0), arb(math.inf))) if E[0].upper() >= 0 else E[0]
                if not all(e.is_finite() for e in E):
                    fin = False
                    break
                if d == 2:
                    inside &= bool(E[0].upper() <= region[1])
                    out |= bool(E[0].lower() > region[1])
                else:
                    inside &= bool(E[0].lower() >= region[0] and E[0].upper() <= region[1]
                                   and E[1].lower() >= region[2] and E[1].upper() <= region[3])
                    out |= bool(E[0].lower() > region[1] or E[0].upper() < region[0]
                                or E[1].lower() > region[3] or E[1].upper() < region[2])
            for a in range(d):
                olo[i, a], ohi[i, a] = (B.down(E[a].lower()), B.up(E[a].upper())) if fin else (-math.inf, math.inf)
            flags[i] = (fin and inside) | ((fin and out) << 1) | ((not fin) << 2)
    return olo, ohi, flags
