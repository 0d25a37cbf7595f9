"""The cell complex of the pose prover: the square region (x, y) about the source (its "outside"),
a uniform base grid over it times [-pi, pi), base cells split into leaves, and the lookup of the
leaves an image meets (theta modulo 2 pi)."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

#: Slack of the pose grid's cell lookup, in base-cell widths (more successors: conservative).
POSE_LOOKUP_EPS = 1e-5


@dataclass(frozen=True)
class PoseRegion:
    """The square [lo, hi] of (x, y) (theta free): the proof's domain and its "outside"."""

    lo: tuple[float, float]
    hi: tuple[float, float]

    def meets_outside(self, lo: np.ndarray, hi: np.ndarray) -> np.ndarray:
        """Boxes (n, 3) that may reach outside the square (NaN bounds: True)."""
        with np.errstate(invalid="ignore"):
            inside = ((lo[:, 0] >= self.lo[0]) & (hi[:, 0] <= self.hi[0])
                      & (lo[:, 1] >= self.lo[1]) & (hi[:, 1] <= self.hi[1]))
        return ~inside

    def all_outside(self, lo: np.ndarray, hi: np.ndarray) -> np.ndarray:
        """Boxes (n, 3) entirely outside the closed square (NaN bounds: False)."""
        with np.errstate(invalid="ignore"):
            return ((lo[:, 0] > self.hi[0]) | (hi[:, 0] < self.lo[0])
                    | (lo[:, 1] > self.hi[1]) | (hi[:, 1] < self.lo[1]))


@dataclass
class PoseGrid:
    """Uniform base grid (nx x ny x nt) over the square x [-pi, pi); base cell b may be split into
    s_b^3 leaves (leaf order: base cell, then x, y, theta sub-index)."""

    shape: tuple[int, int, int]
    lo0: tuple[float, float]
    hi0: tuple[float, float]
    split: np.ndarray  # (nx * ny * nt,) int

    def __post_init__(self) -> None:
        nx, ny, nt = self.shape
        self.edges = [np.linspace(self.lo0[0], self.hi0[0], nx + 1), np.linspace(self.lo0[1], self.hi0[1], ny + 1),
                      np.linspace(-math.pi, math.pi, nt + 1)]
        for a, (lo, hi) in enumerate(((self.lo0[0], self.hi0[0]), (self.lo0[1], self.hi0[1]))):
            self.edges[a][0], self.edges[a][-1] = lo, hi
        # the last theta edge a hair above pi, so that the closed cells cover the whole circle
        self.edges[2][0], self.edges[2][-1] = -math.pi, math.nextafter(math.pi, math.inf)
        self.h = np.array([(self.hi0[0] - self.lo0[0]) / nx, (self.hi0[1] - self.lo0[1]) / ny, 2 * math.pi / nt])
        self.origin = np.array([self.lo0[0], self.lo0[1], -math.pi])
        self.start = np.concatenate([[0], np.cumsum(self.split**3)])

    @property
    def n_base(self) -> int:
        return int(np.prod(self.shape))

    @property
    def n_leaves(self) -> int:
        return int(self.start[-1])

    def _base_index(self, b: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        _, ny, nt = self.shape
        return b // (ny * nt), (b // nt) % ny, b % nt

    def leaves(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(lo (n, 3), hi (n, 3), base (n,)) of every leaf cell, in leaf order."""
        base = np.repeat(np.arange(self.n_base), self.split**3)
        s = self.split[base]
        local = np.arange(self.n_leaves) - self.start[base]
        q = (local // (s * s), (local // s) % s, local % s)
        bidx = self._base_index(base)
        lo = np.empty((base.size, 3))
        hi = np.empty((base.size, 3))
        for a in range(3):
            e0, e1 = self.edges[a][bidx[a]], self.edges[a][bidx[a] + 1]
            lo[:, a] = np.where(q[a] == 0, e0, e0 + (e1 - e0) * q[a] / s)
            hi[:, a] = np.where(q[a] == s - 1, e1, e0 + (e1 - e0) * (q[a] + 1) / s)
        return lo, hi, base

    def locate(self, poses: np.ndarray) -> np.ndarray:
        """Leaf index of each pose (m, 3) (theta wrapped into [-pi, pi)); -1 outside the square."""
        p = np.array(poses, float, ndmin=2)
        p[:, 2] = np.mod(p[:, 2] + math.pi, 2 * math.pi) - math.pi
        ok = np.all(np.isfinite(p), axis=1)
        for a in range(2):
            ok &= (p[:, a] >= self.lo0[a]) & (p[:, a] <= self.hi0[a])
        pz = np.where(ok[:, None], p, self.origin)
        idx = []
        for a in range(3):
            n = self.shape[a]
            e = self.edges[a]
            i = np.clip(np.floor((pz[:, a] - self.origin[a]) / self.h[a]).astype(np.int64), 0, n - 1)
            # floating-point guard: move to the neighbouring base cell if the point is outside
            i = np.where(pz[:, a] < e[i], i - 1, np.where(pz[:, a] > e[i + 1], i + 1, i))
            idx.append(np.clip(i, 0, n - 1))
        _, ny, nt = self.shape
        b = (idx[0] * ny + idx[1]) * nt + idx[2]
        s = self.split[b]
        loc = np.zeros(b.size, np.int64)
        for a in range(3):
            e0 = self.edges[a][idx[a]]
            qa = np.clip(np.floor((pz[:, a] - e0) / (self.h[a] / s)).astype(np.int64), 0, s - 1)
            loc = loc * s + qa
        return np.where(ok, self.start[b] + loc, -1)

    def successors(self, ilo: np.ndarray, ihi: np.ndarray, valid: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Edges (src, dst) from every leaf whose image (n, 3) is ``valid`` to every leaf meeting
        the image (theta modulo 2 pi; x, y clipped to the square for the lookup only: the outside
        part is the caller's outside node). Index arithmetic with a slack of POSE_LOOKUP_EPS cells."""
        src0 = np.flatnonzero(valid)
        nx, ny, nt = self.shape
        lu, hu, i0, i1 = [], [], [], []
        for a, n in ((0, nx), (1, ny)):
            lo_a = (np.maximum(ilo[src0, a], self.lo0[a]) - self.lo0[a]) / self.h[a]
            hi_a = (np.minimum(ihi[src0, a], self.hi0[a]) - self.lo0[a]) / self.h[a]
            lu.append(lo_a)
            hu.append(hi_a)
            i0.append(np.clip(np.floor(lo_a - POSE_LOOKUP_EPS).astype(np.int64), 0, n - 1))
            i1.append(np.clip(np.floor(hi_a + POSE_LOOKUP_EPS).astype(np.int64), 0, n - 1))
        tl = (ilo[src0, 2] + math.pi) / self.h[2]
        th = (ihi[src0, 2] + math.pi) / self.h[2]
        full = (th - tl) >= nt - 2 * POSE_LOOKUP_EPS - 1e-9
        l0 = np.floor(tl - POSE_LOOKUP_EPS).astype(np.int64)
        l1 = np.floor(th + POSE_LOOKUP_EPS).astype(np.int64)
        l0 = np.where(full, 0, l0)
        l1 = np.where(full, nt - 1, np.minimum(l1, l0 + nt - 1))
        lu.append(tl)
        hu.append(th)
        i0.append(l0)
        i1.append(l1)
        nn = [i1[a] - i0[a] + 1 for a in range(3)]
        cnt = nn[0] * nn[1] * nn[2]
        tot = int(cnt.sum())
        ps = np.repeat(np.arange(len(src0)), cnt)
        off = np.arange(tot) - np.repeat(np.cumsum(cnt) - cnt, cnt)
        I = i0[0][ps] + off // (nn[1][ps] * nn[2][ps])
        J = i0[1][ps] + (off // nn[2][ps]) % nn[1][ps]
        Lu = i0[2][ps] + off % nn[2][ps]  # unrolled theta index
        b = (I * ny + J) * nt + np.mod(Lu, nt)
        s = self.split[b]
        single = s == 1
        e_src = [src0[ps[single]]]
        e_dst = [self.start[b[single]]]
        units = (I, J, Lu)
        for sv in np.unique(s[~single]):
            sel = np.flatnonzero(s == sv)
            pp = ps[sel]
            meets = []
            for a in range(3):
                u0 = units[a][sel]
                m_a = []
                for qa in range(sv):
                    m = ((u0 + qa / sv <= hu[a][pp] + POSE_LOOKUP_EPS)
                         & (u0 + (qa + 1) / sv >= lu[a][pp] - POSE_LOOKUP_EPS))
                    if a == 2:
                        m |= full[pp]
                    m_a.append(m)
                meets.append(m_a)
            for qi in range(sv):
                for qj in range(sv):
                    mij = meets[0][qi] & meets[1][qj]
                    for ql in range(sv):
                        m = mij & meets[2][ql]
                        e_src.append(src0[pp[m]])
                        e_dst.append(self.start[b[sel[m]]] + (qi * sv + qj) * sv + ql)
        src = np.concatenate(e_src)
        dst = np.concatenate(e_dst)
        key = np.unique(src.astype(np.int64) * self.n_leaves + dst)
        return key // self.n_leaves, key % self.n_leaves
