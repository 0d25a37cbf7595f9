"""The leaves of a version-2 certificate: their boxes from (level, index), the tiling, the lookup.

A leaf at ``level`` l with integer position ``index`` (one per axis) is the box whose edges on axis
a are edge(l, i) and edge(l, i + 1),

    edge(l, i) = lo_a + (hi_a - lo_a) * (i / n_l),   n_l = base_a * 2**l,

in float arithmetic (i / n_l is the same float for (l, i) and (l + 1, 2 i), so a leaf's edges are
its children's), with edge(l, n_l) = hi_a, and on the periodic (angle) axis the last edge the
float above pi, so that the closed cells cover the whole circle (2 pi - float(pi) < that float).
The checker uses these boxes, not the stored ``lo``/``hi`` (which it compares with them).

:func:`check_tiling` proves that the leaves partition the domain: dyadic boxes are nested or
disjoint, so they tile exactly when no leaf contains another (no leaf is another's ancestor or
duplicate) and their volumes add up to the domain's. :class:`LeafIndex` finds every leaf a box
meets (closed boxes; the angle modulo 2 pi; a slack of :data:`LOOKUP_SLACK` of a cell at every
level, i.e. more successors, never fewer) by descending the refinement tree level by level.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

#: Relative slack of the index arithmetic of the lookup (in cell widths of each level).
LOOKUP_SLACK = 1e-7
#: Most cells per axis at the finest level (so that a leaf's code fits 64 bits in three dimensions).
MAX_PER_AXIS = 2**20
#: Most (image, cell) candidate pairs handled at once by the lookup.
CHUNK_PAIRS = 4_000_000


@dataclass(frozen=True)
class Domain:
    lo: np.ndarray         # (dim,)
    hi: np.ndarray
    base: np.ndarray       # (dim,) int
    periodic: int          # the periodic axis (the last), or -1

    @property
    def dim(self) -> int:
        return int(self.lo.size)


def edges(dom: Domain, level: np.ndarray, idx: np.ndarray, axis: int) -> np.ndarray:
    """edge(level, idx) on ``axis`` (module doc), elementwise."""
    n = dom.base[axis] * (2.0 ** level)
    q = idx / n
    e = dom.lo[axis] + (dom.hi[axis] - dom.lo[axis]) * q
    top = idx >= n
    e = np.where(top, dom.hi[axis], e)
    if axis == dom.periodic:
        e = np.where(top, math.nextafter(float(dom.hi[axis]), math.inf), e)
    return e


def boxes(dom: Domain, level: np.ndarray, index: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    lo = np.column_stack([edges(dom, level, index[:, a].astype(float), a) for a in range(dom.dim)])
    hi = np.column_stack([edges(dom, level, index[:, a].astype(float) + 1, a) for a in range(dom.dim)])
    return lo, hi


def codes(dom: Domain, level: int, index: np.ndarray) -> np.ndarray:
    """Linear codes of level-``level`` cells (rows of integer positions)."""
    n = dom.base.astype(np.int64) << level
    code = np.zeros(index.shape[0], np.int64)
    for a in range(dom.dim):
        code = code * n[a] + index[:, a]
    return code


def check_tiling(dom: Domain, level: np.ndarray, index: np.ndarray) -> str:
    """"" if the leaves (level, index) partition the domain, else the reason they do not."""
    n_leaves = level.size
    if n_leaves == 0:
        return "the certificate has no cells"
    if level.min() < 0:
        return f"cell {int(np.argmin(level))} has a negative level"
    top = int(level.max())
    per_axis = dom.base.astype(np.int64) << top
    if np.any(per_axis > MAX_PER_AXIS):
        return (f"the finest level {top} has {int(per_axis.max())} cells per axis, more than the "
                f"{MAX_PER_AXIS} a certificate may have")
    n_l = dom.base[None, :].astype(np.int64) << level[:, None].astype(np.int64)
    bad = np.flatnonzero(np.any((index < 0) | (index >= n_l), axis=1))
    if bad.size:
        c = int(bad[0])
        return (f"cell {c} has index {index[c].tolist()} outside its level-{int(level[c])} grid of "
                f"{n_l[c].tolist()} cells; {bad.size} such cell(s)")
    by_level = {int(lv): np.flatnonzero(level == lv) for lv in np.unique(level)}
    leaf_codes = {}
    for lv, ids in by_level.items():
        cs = codes(dom, lv, index[ids])
        order = np.argsort(cs, kind="stable")
        sc = cs[order]
        dup = np.flatnonzero(sc[1:] == sc[:-1])
        if dup.size:
            a, b = ids[order[dup[0]]], ids[order[dup[0] + 1]]
            return f"cells {int(a)} and {int(b)} are the same box (level {lv}, index {index[a].tolist()})"
        leaf_codes[lv] = sc
    # no leaf inside another: the ancestors of every leaf at each coarser level are not leaves
    for lv, ids in by_level.items():
        for up in sorted(k for k in by_level if k < lv):
            anc = codes(dom, up, index[ids] >> (lv - up))
            hit = np.isin(anc, leaf_codes[up])
            if hit.any():
                c = int(ids[np.flatnonzero(hit)[0]])
                return (f"cell {c} (level {lv}, index {index[c].tolist()}) lies inside a level-{up} cell that is a "
                        "leaf too: the cells overlap")
    total = sum(ids.size * (1 << ((top - lv) * dom.dim)) for lv, ids in by_level.items())
    want = int(np.prod(dom.base.astype(object))) * (1 << (top * dom.dim))
    if total != want:
        return (f"the cells cover {total / want:.9g} of the domain, not all of it: they do not tile it "
                f"({n_leaves} cells)")
    return ""


class LeafIndex:
    """Every leaf that boxes meet (module doc)."""

    def __init__(self, dom: Domain, level: np.ndarray, index: np.ndarray) -> None:
        self.dom = dom
        self.levels = sorted(int(v) for v in np.unique(level))
        self.top = self.levels[-1]
        self.leaf: dict[int, tuple[np.ndarray, np.ndarray]] = {}
        self.internal: dict[int, np.ndarray] = {}
        ids_all = np.arange(level.size)
        for lv in range(self.top + 1):
            sel = level == lv
            if sel.any():
                cs = codes(dom, lv, index[sel])
                order = np.argsort(cs)
                self.leaf[lv] = (cs[order], ids_all[sel][order])
            deeper = level > lv
            if deeper.any():
                anc = index[deeper] >> (level[deeper] - lv)[:, None]
                self.internal[lv] = np.unique(codes(dom, lv, anc))
            else:
                self.internal[lv] = np.zeros(0, np.int64)

    def _range(self, lo: np.ndarray, hi: np.ndarray, lv: int, axis: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Unrolled index range [u0, u1] of the level-lv cells the intervals meet on ``axis``, and
        whether it is the whole axis (periodic) / empty."""
        d = self.dom
        n = int(d.base[axis]) << lv
        h = (d.hi[axis] - d.lo[axis]) / n
        with np.errstate(invalid="ignore", over="ignore"):
            u0 = np.floor((lo - d.lo[axis]) / h - LOOKUP_SLACK)
            u1 = np.floor((hi - d.lo[axis]) / h + LOOKUP_SLACK)
        if axis == d.periodic:
            full = (u1 - u0 + 1 >= n) | ~np.isfinite(u0) | ~np.isfinite(u1)
            u0 = np.where(full, 0, u0)
            u1 = np.where(full, n - 1, u1)
            return u0.astype(np.int64), u1.astype(np.int64), np.zeros(lo.size, bool)
        empty = (u1 < 0) | (u0 > n - 1)
        u0 = np.clip(np.where(np.isfinite(u0), u0, 0), 0, n - 1)
        u1 = np.clip(np.where(np.isfinite(u1), u1, n - 1), 0, n - 1)
        return u0.astype(np.int64), u1.astype(np.int64), empty

    def query(self, lo: np.ndarray, hi: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(box row, leaf id) pairs: every leaf the closed box [lo, hi] (n, dim) meets."""
        d = self.dom
        m = lo.shape[0]
        out_src: list[np.ndarray] = []
        out_dst: list[np.ndarray] = []
        # level 0 candidates, in chunks of boxes
        rng0 = [self._range(lo[:, a], hi[:, a], 0, a) for a in range(d.dim)]
        empty = np.zeros(m, bool)
        for a in range(d.dim):
            empty |= rng0[a][2]
        cnt = np.ones(m, np.int64)
        for a in range(d.dim):
            cnt *= np.where(empty, 0, rng0[a][1] - rng0[a][0] + 1)
        start = 0
        while start < m:
            stop = start + 1
            csum = np.cumsum(cnt[start:])
            stop = start + max(1, int(np.searchsorted(csum, CHUNK_PAIRS, "right")))
            self._descend(np.arange(start, min(stop, m)), lo, hi, rng0, cnt, out_src, out_dst)
            start = stop
        if not out_src:
            return np.zeros(0, np.int64), np.zeros(0, np.int64)
        return np.concatenate(out_src), np.concatenate(out_dst)

    def _descend(self, rows: np.ndarray, lo: np.ndarray, hi: np.ndarray, rng0: list, cnt: np.ndarray,
                 out_src: list, out_dst: list) -> None:
        d = self.dom
        c = cnt[rows]
        tot = int(c.sum())
        if tot == 0:
            return
        src = np.repeat(rows, c)
        off = np.arange(tot) - np.repeat(np.cumsum(c) - c, c)
        idx = np.empty((tot, d.dim), np.int64)
        rem = off
        for a in reversed(range(d.dim)):
            u0, u1 = rng0[a][0][src], rng0[a][1][src]
            span = u1 - u0 + 1
            idx[:, a] = u0 + rem % span
            rem = rem // span
        n0 = d.base.astype(np.int64)
        if d.periodic >= 0:
            idx[:, d.periodic] %= n0[d.periodic]
        lv = 0
        while src.size:
            cs = codes(d, lv, idx)
            if lv in self.leaf:
                lc, lid = self.leaf[lv]
                pos = np.clip(np.searchsorted(lc, cs), 0, max(lc.size - 1, 0))
                is_leaf = lc.size > 0
                hit = (lc[pos] == cs) if is_leaf else np.zeros(cs.size, bool)
                out_src.append(src[hit])
                out_dst.append(lid[pos[hit]])
            else:
                hit = np.zeros(cs.size, bool)
            ic = self.internal.get(lv, np.zeros(0, np.int64))
            if ic.size == 0 or lv >= self.top:
                break
            pos = np.clip(np.searchsorted(ic, cs), 0, ic.size - 1)
            inner = (ic[pos] == cs) & ~hit
            src, idx = src[inner], idx[inner]
            if not src.size:
                break
            # the children meeting each box at the next level
            lv += 1
            kids = 1 << d.dim
            src = np.repeat(src, kids)
            idx = np.repeat(idx, kids, axis=0) * 2
            bits = np.tile(np.arange(kids), src.size // kids)
            keep = np.ones(src.size, bool)
            for a in range(d.dim):
                idx[:, a] += (bits >> (d.dim - 1 - a)) & 1
                u0, u1, empty = self._range(lo[src, a], hi[src, a], lv, a)
                if a == d.periodic:
                    n = int(d.base[a]) << lv
                    j = idx[:, a]
                    k = np.ceil((u0 - j) / n).astype(np.int64)
                    keep &= j + k * n <= u1
                else:
                    keep &= (idx[:, a] >= u0) & (idx[:, a] <= u1) & ~empty
            src, idx = src[keep], idx[keep]
