"""The cell complex of the (r, alpha) prover: a uniform base grid over D, base cells split into
leaves, and the lookup of the leaves an image meets (alpha modulo 2 pi)."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

#: Relative slack of index arithmetic when cells meeting an image are looked up: a cell that
#: only touches the image within this fraction of a cell width is counted as meeting it (more
#: successors: conservative for both reach and leave).
LOOKUP_EPS = 1e-7


@dataclass
class RadialGrid:
    """Uniform base grid (nr x na) over D; base cell b may be split into s_b x s_b leaves."""

    nr: int
    na: int
    r_max: float
    split: np.ndarray  # (nr * na,) int

    def __post_init__(self) -> None:
        self.r_edges = np.linspace(0.0, self.r_max, self.nr + 1)
        self.a_edges = np.linspace(-math.pi, math.pi, self.na + 1)
        # the last alpha edge a hair above pi, so that the cells cover the whole circle
        self.a_edges[-1] = math.nextafter(math.pi, math.inf)
        self.a_edges[0] = -math.pi
        self.start = np.concatenate([[0], np.cumsum(self.split**2)])
        self.hr = self.r_max / self.nr
        self.ha = 2 * math.pi / self.na

    @property
    def n_leaves(self) -> int:
        return int(self.start[-1])

    def leaves(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(lo (n, 2), hi (n, 2), base (n,)) of every leaf cell, in leaf order."""
        nb = self.nr * self.na
        base = np.repeat(np.arange(nb), self.split**2)
        s = self.split[base]
        local = np.arange(self.n_leaves) - self.start[base]
        qi, qj = local // s, local % s
        bi, bj = base // self.na, base % self.na
        r0, r1 = self.r_edges[bi], self.r_edges[bi + 1]
        a0, a1 = self.a_edges[bj], self.a_edges[bj + 1]
        rl = np.where(qi == 0, r0, r0 + (r1 - r0) * qi / s)
        rh = np.where(qi == s - 1, r1, r0 + (r1 - r0) * (qi + 1) / s)
        al = np.where(qj == 0, a0, a0 + (a1 - a0) * qj / s)
        ah = np.where(qj == s - 1, a1, a0 + (a1 - a0) * (qj + 1) / s)
        return np.column_stack([rl, al]), np.column_stack([rh, ah]), base

    def locate(self, z: np.ndarray) -> np.ndarray:
        """Leaf index of each (r, alpha) point (..., 2), alpha wrapped into [-pi, pi); -1 if r is
        outside [0, r_max]."""
        r = z[..., 0]
        a = np.mod(z[..., 1] + math.pi, 2 * math.pi) - math.pi
        ok = (r >= 0) & (r <= self.r_max) & np.isfinite(a)
        bi = np.clip(np.floor(np.where(ok, r, 0) / self.hr).astype(int), 0, self.nr - 1)
        bj = np.clip(np.floor((np.where(ok, a, 0) + math.pi) / self.ha).astype(int), 0, self.na - 1)
        # floating-point guard: move to the neighbouring base cell if the point is outside
        bi = np.where(r < self.r_edges[bi], bi - 1, np.where(r > self.r_edges[np.minimum(bi + 1, self.nr)], bi + 1, bi))
        bj = np.where(a < self.a_edges[bj], bj - 1, np.where(a > self.a_edges[np.minimum(bj + 1, self.na)], bj + 1, bj))
        bi, bj = np.clip(bi, 0, self.nr - 1), np.clip(bj, 0, self.na - 1)
        b = bi * self.na + bj
        s = self.split[b]
        r0, a0 = self.r_edges[bi], self.a_edges[bj]
        qi = np.clip(np.floor((r - r0) / (self.hr / s)).astype(int), 0, s - 1)
        qj = np.clip(np.floor((a - a0) / (self.ha / s)).astype(int), 0, s - 1)
        leaf = self.start[b] + qi * s + qj
        return np.where(ok, leaf, -1)

    def successors(self, ilo: np.ndarray, ihi: np.ndarray, valid: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Edges (src, dst) from every leaf whose image (n, 2) is ``valid`` to every leaf meeting
        the image (alpha modulo 2 pi; r clipped to [0, r_max] for the lookup only: the outside
        part is handled by the caller)."""
        src0 = np.flatnonzero(valid)
        rl = np.maximum(ilo[src0, 0], 0.0) / self.hr
        rh = np.minimum(ihi[src0, 0], self.r_max) / self.hr
        i0 = np.clip(np.floor(rl - LOOKUP_EPS).astype(np.int64), 0, self.nr - 1)
        i1 = np.clip(np.floor(rh + LOOKUP_EPS).astype(np.int64), 0, self.nr - 1)
        al = (ilo[src0, 1] + math.pi) / self.ha
        ah = (ihi[src0, 1] + math.pi) / self.ha
        full = (ah - al) >= self.na - 2 * LOOKUP_EPS - 1e-9
        j0 = np.floor(al - LOOKUP_EPS).astype(np.int64)
        j1 = np.floor(ah + LOOKUP_EPS).astype(np.int64)
        j0 = np.where(full, 0, j0)
        j1 = np.where(full, self.na - 1, np.minimum(j1, j0 + self.na - 1))
        ni, nj = i1 - i0 + 1, j1 - j0 + 1
        cnt = ni * nj
        tot = int(cnt.sum())
        pair_src = np.repeat(np.arange(len(src0)), cnt)
        off = np.arange(tot) - np.repeat(np.cumsum(cnt) - cnt, cnt)
        I = i0[pair_src] + off // nj[pair_src]
        Ju = j0[pair_src] + off % nj[pair_src]  # unrolled alpha index
        J = np.mod(Ju, self.na)
        b = I * self.na + J
        s = self.split[b]
        # leaves inside split base cells: keep those meeting the image (in unrolled index units)
        single = s == 1
        e_src = [src0[pair_src[single]]]
        e_dst = [self.start[b[single]]]
        for sv in np.unique(s[~single]):
            sel = np.flatnonzero(s == sv)
            ps = pair_src[sel]
            for qi in range(sv):
                rlo_q, rhi_q = I[sel] + qi / sv, I[sel] + (qi + 1) / sv
                mr = (rlo_q <= rh[ps] + LOOKUP_EPS) & (rhi_q >= rl[ps] - LOOKUP_EPS)
                for qj in range(sv):
                    alo_q, ahi_q = Ju[sel] + qj / sv, Ju[sel] + (qj + 1) / sv
                    ma = full[ps] | ((alo_q <= ah[ps] + LOOKUP_EPS) & (ahi_q >= al[ps] - LOOKUP_EPS))
                    m = mr & ma
                    e_src.append(src0[ps[m]])
                    e_dst.append(self.start[b[sel[m]]] + qi * sv + qj)
        src = np.concatenate(e_src)
        dst = np.concatenate(e_dst)
        key = np.unique(src.astype(np.int64) * self.n_leaves + dst)
        return key // self.n_leaves, key % self.n_leaves
