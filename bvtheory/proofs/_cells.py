r"""Multi-level dyadic cells: the leaves of an adaptive subdivision, and who meets an image.

The domain [lo_a, hi_a] (per axis a; the last axis may be periodic, an angle: [-pi, pi)) has a
*base grid* of n_a cells per axis (level 0). A leaf is a cell of level L >= 0 with integer index
i = (i_a), 0 <= i_a < n_a 2^L: the box whose edges are

.. math:: e_a(L, i) = lo_a + (hi_a - lo_a) \cdot \mathrm{fl}(i / (n_a 2^L))

evaluated in float64 (round to nearest), with e_a(L, 0) = lo_a and e_a(L, n_a 2^L) = hi_a exactly,
except on the periodic axis, whose last edge is the float above hi_a = float(pi), so that the
closed cells cover the whole circle (float(pi) is below pi). The same rational i / (n_a 2^L) at
every level gives the same float, so a parent's edge equals its children's edge and **the leaves
tile the domain exactly** (closed boxes, shared float edges). (The certificate's checker computes
the edges by the same rule from (level, index).)
Refining a leaf replaces it by its 2^d children (L + 1, 2 i + b), b in {0, 1}^d.

**Successors** (:meth:`Leaves.successors`): for every image box, every leaf meeting it, found by
descending the tree from the base grid: at each level only the children whose index range meets
the image's are kept. The index of a coordinate x at level L is computed as
(x - lo_a) / h_a * 2^L with h_a the base width, with a slack of :data:`LOOKUP_EPS` cells of that
level on each side, so a leaf that only touches the image (within the slack) counts as meeting
it: more successors than the exact set, never fewer. The periodic axis is taken modulo its period
(an image may be unrolled, e.g. [3.0, 3.5] meets the leaves at [-pi, -2.78]); an image spanning
the whole period meets every leaf in that axis. Non-periodic coordinates are clipped to the domain
for the lookup only: the part of an image outside the domain is the caller's "outside" node
(images are never clipped).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np

#: Slack of the successor lookup, in cells of the level looked up (conservative: more successors).
LOOKUP_EPS = 1e-7
#: Deepest level: the keys (level, linear index) stay well inside int64.
MAX_LEVEL = 20
#: An unrolled angle (in base cells) at or beyond this magnitude counts as spanning the period.
BIG = 2.0**40


def edges(lo: float, hi: float, n: int, level: Any, i: Any, periodic: bool = False) -> np.ndarray:
    """The float edges e(level, i) of one axis (see the module doc), for arrays of levels and
    indices: lo + (hi - lo) * fl(i / (n 2^level)), exactly lo at i = 0 and hi at i = n 2^level
    (the float above hi on a periodic axis)."""
    i = np.asarray(i, np.int64)
    m = np.left_shift(np.int64(n), np.asarray(level, np.int64))
    e = lo + (hi - lo) * (i / m.astype(float))
    e = np.where(i <= 0, lo, e)
    return np.where(i >= m, math.nextafter(hi, math.inf) if periodic else hi, e)


@dataclass
class Leaves:
    """The leaves of an adaptive subdivision (see the module doc).

    Attributes
    ----------
    dom_lo, dom_hi : ndarray (d,)
        The domain; on a periodic axis [-pi, pi] with pi the float (the cells' last edge is the
        float above it).
    base : tuple of int
        Cells per axis at level 0.
    periodic : tuple of bool
    level : ndarray of int (n,)
    index : ndarray of int64 (n, d)
    """

    dom_lo: np.ndarray
    dom_hi: np.ndarray
    base: tuple[int, ...]
    periodic: tuple[bool, ...]
    level: np.ndarray
    index: np.ndarray

    @classmethod
    def uniform(cls, dom_lo: Any, dom_hi: Any, base: tuple[int, ...], periodic: tuple[bool, ...]) -> Leaves:
        """The base grid: every level-0 cell a leaf (C order of the index)."""
        grids = np.meshgrid(*[np.arange(n) for n in base], indexing="ij")
        index = np.stack([g.ravel() for g in grids], axis=1).astype(np.int64)
        return cls(np.asarray(dom_lo, float), np.asarray(dom_hi, float), tuple(int(n) for n in base),
                   tuple(bool(p) for p in periodic), np.zeros(index.shape[0], np.int64), index)

    @property
    def n(self) -> int:
        return int(self.level.size)

    @property
    def dim(self) -> int:
        return len(self.base)

    def boxes(self, sel: Any = slice(None)) -> tuple[np.ndarray, np.ndarray]:
        """(lo, hi) of the leaves ``sel``, shape (m, d), from their (level, index)."""
        lv, ix = self.level[sel], self.index[sel]
        lo = np.empty(ix.shape)
        hi = np.empty(ix.shape)
        for a in range(self.dim):
            per = self.periodic[a]
            lo[:, a] = edges(self.dom_lo[a], self.dom_hi[a], self.base[a], lv, ix[:, a], per)
            hi[:, a] = edges(self.dom_lo[a], self.dom_hi[a], self.base[a], lv, ix[:, a] + 1, per)
        return lo, hi

    def refine(self, which: np.ndarray) -> tuple[Leaves, np.ndarray, np.ndarray]:
        """Split the leaves ``which`` (bool (n,) or indices) into their 2^d children.

        Returns (new leaves, ``kept``: for each new leaf the old leaf it is (-1 for a child),
        ``parent``: for each new leaf the old leaf it came from (itself if kept)). Kept leaves come
        first, in their old order, then the children."""
        sel = np.zeros(self.n, bool)
        sel[which] = True
        if np.any(self.level[sel] >= MAX_LEVEL):
            raise ValueError(f"cannot refine beyond level {MAX_LEVEL}")
        keep = np.flatnonzero(~sel)
        split = np.flatnonzero(sel)
        d = self.dim
        bits = np.array([[(b >> a) & 1 for a in range(d)] for b in range(1 << d)], np.int64)  # (2^d, d)
        child_index = (2 * self.index[split][:, None, :] + bits[None]).reshape(-1, d)
        child_level = np.repeat(self.level[split] + 1, 1 << d)
        new = Leaves(self.dom_lo, self.dom_hi, self.base, self.periodic,
                     np.concatenate([self.level[keep], child_level]),
                     np.concatenate([self.index[keep], child_index]))
        kept = np.concatenate([keep, np.full(child_level.size, -1)])
        parent = np.concatenate([keep, np.repeat(split, 1 << d)])
        return new, kept, parent

    # ---------------------------------------------------------------- lookup structures

    def _keys(self, level: np.ndarray, wrapped: np.ndarray) -> np.ndarray:
        """Unique int64 keys of (level, index) cells."""
        lin = np.zeros(level.shape, np.int64)
        for a in range(self.dim):
            lin = lin * (np.int64(self.base[a]) << level) + wrapped[:, a]
        return lin * 32 + level

    def _tables(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Sorted keys of the leaves (with leaf ids) and of the internal nodes (every ancestor)."""
        cache = getattr(self, "_tab", None)
        if cache is not None:
            return cache  # type: ignore[no-any-return]
        keys = self._keys(self.level, self.index)
        order = np.argsort(keys)
        leaf_keys, leaf_ids = keys[order], order
        anc = []
        lv, ix = self.level.copy(), self.index.copy()
        while np.any(lv > 0):
            m = lv > 0
            lv, ix = lv[m] - 1, ix[m] // 2
            anc.append(self._keys(lv, ix))
        internal = np.unique(np.concatenate(anc)) if anc else np.zeros(0, np.int64)
        self._tab = (leaf_keys, leaf_ids, internal)
        return self._tab

    def _nodes(self) -> tuple[np.ndarray, np.ndarray]:
        """Every node of the tree (leaves and their ancestors): sorted keys, and the leaf id of
        each (-1 for an internal node)."""
        cache = getattr(self, "_nod", None)
        if cache is not None:
            return cache  # type: ignore[no-any-return]
        leaf_keys, leaf_ids, internal = self._tables()
        keys = np.concatenate([leaf_keys, internal])
        vals = np.concatenate([leaf_ids, np.full(internal.size, -1, np.int64)])
        order = np.argsort(keys, kind="stable")
        self._nod = (keys[order], vals[order])
        return self._nod

    def _find(self, sorted_keys: np.ndarray, keys: np.ndarray) -> np.ndarray:
        """Position of each key in ``sorted_keys``, -1 where absent."""
        if sorted_keys.size == 0:
            return np.full(keys.shape, -1)
        pos = np.searchsorted(sorted_keys, keys)
        pos_c = np.minimum(pos, sorted_keys.size - 1)
        return np.where(sorted_keys[pos_c] == keys, pos_c, -1)

    # ---------------------------------------------------------------- successors

    def successors(self, ilo: np.ndarray, ihi: np.ndarray, valid: np.ndarray,
                   backend: str = "auto") -> tuple[np.ndarray, np.ndarray]:
        """Edges (src, dst): from every leaf whose image (n, d) is ``valid`` to every leaf meeting
        it (see the module doc); unique pairs, sorted by src. ``backend`` "auto": the compiled
        lookup (:mod:`bvtheory.proofs._cgraph`) where it is available, else NumPy; "numpy": NumPy
        (the same pairs, in another order within a src)."""
        if backend not in ("auto", "numpy"):
            raise ValueError(f"`backend` must be 'auto' or 'numpy', got {backend!r}")
        if backend == "auto":
            from ._cgraph import successors as compiled_successors

            out = compiled_successors(self, ilo, ihi, valid, LOOKUP_EPS)
            if out is not None:
                return out[0], out[1]
        leaf_keys, leaf_ids, internal = self._tables()
        d = self.dim
        src0 = np.flatnonzero(valid)
        h0 = (self.dom_hi - self.dom_lo) / np.array(self.base, float)
        base = np.array(self.base, np.int64)
        # positions in base-cell units; non-periodic axes clipped to the domain for the lookup
        plo = np.empty((src0.size, d))
        phi = np.empty((src0.size, d))
        full = np.zeros((src0.size, d), bool)
        for a in range(d):
            x0 = (ilo[src0, a] - self.dom_lo[a]) / h0[a]
            x1 = (ihi[src0, a] - self.dom_lo[a]) / h0[a]
            if self.periodic[a]:
                # an unrolled angle too large for its cell index spans the whole period
                full[:, a] = ~((x1 - x0) < base[a] - 2 * LOOKUP_EPS) | ~(np.abs(x0) < BIG) | ~(np.abs(x1) < BIG)
                x0, x1 = np.where(full[:, a], 0.0, x0), np.where(full[:, a], 0.0, x1)
            else:
                x0, x1 = np.clip(x0, 0.0, base[a]), np.clip(x1, 0.0, base[a])
            plo[:, a], phi[:, a] = x0, x1

        per = np.array(self.periodic)
        top = int(self.level.max()) if self.n else 0
        # index ranges [u0, u1] of every image at every level (unrolled on a periodic axis), and
        # whether they hold the whole period
        U0, U1, WH = [], [], []
        for level in range(top + 1):
            s = float(1 << level)
            n_l = base << level
            u0 = np.floor(plo * s - LOOKUP_EPS).astype(np.int64)
            u1 = np.floor(phi * s + LOOKUP_EPS).astype(np.int64)
            whole = np.zeros(u0.shape, bool)
            for a in range(d):
                if self.periodic[a]:
                    whole[:, a] = full[:, a] | (u1[:, a] - u0[:, a] + 1 >= n_l[a])
                else:
                    u0[:, a] = np.clip(u0[:, a], 0, n_l[a] - 1)
                    u1[:, a] = np.clip(u1[:, a], 0, n_l[a] - 1)
            U0.append(u0)
            U1.append(u1)
            WH.append(whole)
        node_keys, node_vals = self._nodes()

        # level 0: every base cell in the index box (a whole period where the image spans one)
        u0 = np.where(WH[0], 0, U0[0])
        u1 = np.where(WH[0], base[None, :] - 1, U1[0])
        cnt = np.prod(u1 - u0 + 1, axis=1)
        rows = np.repeat(np.arange(src0.size), cnt)
        off = np.arange(int(cnt.sum())) - np.repeat(np.cumsum(cnt) - cnt, cnt)
        W = np.empty((rows.size, d), np.int64)
        span = (u1 - u0 + 1)[rows]
        rem = off
        for a in range(d - 1, -1, -1):
            W[:, a] = u0[rows, a] + rem % span[:, a]
            rem = rem // span[:, a]
        W = np.where(per[None, :], np.mod(W, base[None, :]), W)
        e_src, e_dst = [], []
        bits = np.array([[(b >> a) & 1 for a in range(d)] for b in range(1 << d)], np.int64)
        level = 0
        while rows.size:
            keys = self._keys(np.full(rows.size, level, np.int64), W)
            pos = np.minimum(np.searchsorted(node_keys, keys), node_keys.size - 1)
            found = node_keys[pos] == keys
            val = node_vals[pos]
            hit = found & (val >= 0)
            e_src.append(src0[rows[hit]])
            e_dst.append(val[hit])
            inner = found & (val < 0)
            rows, W = rows[inner], W[inner]
            if not rows.size:
                break
            level += 1
            if level > top:  # pragma: no cover - an internal node has a leaf below it
                raise AssertionError("leaf lookup descended below the deepest leaf")
            # the children 2 W + b whose index meets the image's range, axis by axis
            n_l = base << level
            u0, u1, whole = U0[level][rows], U1[level][rows], WH[level][rows]
            ok = np.empty((rows.size, d, 2), bool)
            for a in range(d):
                for b in (0, 1):
                    c = 2 * W[:, a] + b
                    rel = np.mod(c - u0[:, a], n_l[a]) if self.periodic[a] else c - u0[:, a]
                    ok[:, a, b] = whole[:, a] | ((rel >= 0) & (rel <= u1[:, a] - u0[:, a]))
            keep = np.ones((rows.size, 1 << d), bool)
            for a in range(d):
                keep &= ok[:, a, :][:, bits[:, a]]
            r_idx, c_idx = np.nonzero(keep)
            W = 2 * W[r_idx] + bits[c_idx]
            rows = rows[r_idx]
        src = np.concatenate(e_src) if e_src else np.zeros(0, np.int64)
        dst = np.concatenate(e_dst) if e_dst else np.zeros(0, np.int64)
        # each (image, leaf) pair is met once in the descent: no duplicates to remove
        order = np.argsort(src, kind="stable")
        return src[order], dst[order]

    def successors_capped(self, ilo: np.ndarray, ihi: np.ndarray, valid: np.ndarray, limit: int,
                          backend: str = "auto") -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """:meth:`successors` without the pairs of the images that meet more than ``limit``
        leaves, and the mask (n,) of those images (a compiled lookup stops descending for them)."""
        if backend == "auto":
            from ._cgraph import successors as compiled_successors

            out = compiled_successors(self, ilo, ihi, valid, LOOKUP_EPS, limit)
            if out is not None:
                return out
        src, dst = self.successors(ilo, ihi, valid, backend="numpy")
        over = np.bincount(src, minlength=self.n) > limit
        keep = ~over[src]
        return src[keep], dst[keep], over

    # ---------------------------------------------------------------- points

    def locate(self, z: np.ndarray) -> np.ndarray:
        """The leaf holding each point (m, d) (periodic coordinates wrapped), -1 outside the domain
        (on a shared edge: one of the leaves holding it)."""
        z = np.array(z, float, ndmin=2)
        leaf_keys, leaf_ids, internal = self._tables()
        d = self.dim
        base = np.array(self.base, np.int64)
        h0 = (self.dom_hi - self.dom_lo) / base
        pos = np.empty(z.shape)
        ok = np.all(np.isfinite(z), axis=1)
        for a in range(d):
            x = z[:, a]
            if self.periodic[a]:
                period = self.dom_hi[a] - self.dom_lo[a]
                x = self.dom_lo[a] + np.mod(x - self.dom_lo[a], period)
            else:
                ok &= (x >= self.dom_lo[a]) & (x <= self.dom_hi[a])
            pos[:, a] = (np.where(ok, x, self.dom_lo[a]) - self.dom_lo[a]) / h0[a]
        out = np.full(z.shape[0], -1, np.int64)
        todo = np.flatnonzero(ok)
        for level in range(MAX_LEVEL + 1):
            if not todo.size:
                break
            n_l = base << level
            idx = np.clip(np.floor(pos[todo] * float(1 << level)).astype(np.int64), 0, n_l - 1)
            keys = self._keys(np.full(todo.size, level, np.int64), idx)
            p = self._find(leaf_keys, keys)
            out[todo[p >= 0]] = leaf_ids[p[p >= 0]]
            todo = todo[p < 0]
        return out


def check_tiling(leaves: Leaves) -> bool:
    """Whether the leaves tile the domain: every index in range, no leaf inside another (dyadic
    cells are nested or disjoint) and their volumes sum to the domain's."""
    d = leaves.dim
    n_l = np.array(leaves.base, np.int64)[None, :] << leaves.level[:, None]
    if np.any(leaves.index < 0) or np.any(leaves.index >= n_l):
        return False
    keys = leaves._keys(leaves.level, leaves.index)
    if np.unique(keys).size != leaves.n:
        return False
    lv, ix = leaves.level.copy(), leaves.index.copy()
    while np.any(lv > 0):
        m = lv > 0
        lv, ix = lv[m] - 1, ix[m] // 2
        if np.isin(leaves._keys(lv, ix), keys).any():
            return False
    vol = math.fsum(np.ldexp(1.0, -d * leaves.level.astype(int)))
    return vol == float(np.prod(leaves.base))
