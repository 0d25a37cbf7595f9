r"""Proved basins of attraction of the two-sensor vehicle's Euler map (set-oriented, interval).

:func:`prove_basin` covers the domain D = [0, r_max] x [-pi, pi) of the exact reduced map
(r, alpha) -> (r', alpha') (:mod:`bvtheory._reduced`; alpha periodic) by cells and proves, cell by
cell, one of

* **reach**: every orbit from the cell enters N without ever leaving D; in N it stays and
  converges to the rest circle (z*), so the vehicle comes to rest on the rest circle;
* **leave**: every orbit from the cell leaves D (r > r_max) within finitely many steps;
* **unresolved**: neither proved.

The argument (docs/proofs.md has the long form):

1. **Target N.** z* = (r*, 0) with r* the two-sensor rest radius (Newton on the map). In the real
   Jordan basis T of Df(z*), N = {z : |T^-1 (z - z*)|_inf <= rho}. With B the bounding box of N,
   q = sup_B ||T^-1 Df T||_inf < 1 and |T^-1 (f(z*) - z*)|_inf <= (1 - q) rho, both in interval
   arithmetic, f maps N into itself and is a contraction there (mean-value theorem on the convex
   N, then Banach). rho is the largest radius of a geometric grid (two passes) that passes.
2. **Cell images.** For each cell X, k Euler steps (k chosen per cell, 1 <= k <= k_max) are
   enclosed step by step: E_j = F(E_{j-1}) (the plain interval image) intersected with the
   mean-value form carried in a moving frame (Lohner: f^j(X) lies in {c_j + A_j u : u in R_j},
   A_j the midpoint of the interval Jacobian product), sound because every iterate of X lies in
   the E_j. Where an atan2 met its branch cut (a step may pass over the source) the map jumps by
   2 pi in alpha, so the mean-value form is dropped from there on and only the plain image is
   used. After every inner step: "stays in D" (r_hi <= r_max), "entered N", "entirely outside
   D" are checked. k stops at the first of these, or before the image grows beyond
   ``max_growth`` cell widths.
3. **Graph.** Successors of a cell: every cell meeting its image (alpha modulo 2 pi), and an
   explicit *outside* node if the image may have r > r_max (images are never clipped).
4. **Labels,** propagated backwards with the all-successors rule in O(V + E): a cell is reach
   when it stays in D and every successor is reach (or lies inside N); leave when every
   successor is outside or leave. Ranks (edges along the longest path to N / outside) prove
   that no orbit stays in the unresolved-free part forever: transience is proved, not assumed.
5. **Refinement.** Base cells with an unresolved leaf are subdivided (2 x 2, then 4 x 4) and the
   labels recomputed.
"""

from __future__ import annotations

import hashlib
import json
import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from . import _ivnp as iv
from ._reduced import StepMap, to_reduced
from ._repr import compact_repr
from .files import atomic_write_json
from .integrate import PAPER_DT
from .sampling import DEFAULT_HALF_WIDTH, HEADING_SPREAD
from .vehicle import Vehicle

#: Labels as stored in the certificate (``label`` array).
UNRESOLVED, REACH, LEAVE = 0, 1, 2
LABELS = {UNRESOLVED: "unresolved", REACH: "reach", LEAVE: "leave"}
#: Default base grid (r cells, alpha cells) of the adaptive prover (bvtheory.proofs._adaptive):
#: coarse, since refinement goes as deep as needed where it is needed.
DEFAULT_RESOLUTION = (16, 16)
#: Default longest time spanned by one graph edge: 40 Euler steps of dt = 0.05.
DEFAULT_T_MAX = 2.0
#: A k-step image may grow to this many widths of its cell (per coordinate) before k stops
#: growing: larger images meet many cells and rarely resolve.
DEFAULT_MAX_GROWTH = 3.0
#: Subdivisions of unresolved base cells, in order (2 = 2 x 2 leaves, then 4 = 4 x 4).
DEFAULT_REFINE = (2, 4)
#: Sub-boxes per side over which the target's Jacobian bound q is taken.
TARGET_SPLIT = 12
#: Radii rho tried per pass (two passes: a coarse geometric grid, then between its last success
#: and the next); the largest that passes is kept.
TARGET_CANDIDATES = 16
#: Largest accepted contraction bound q: a margin below 1 so that an independent re-check with a
#: different backend (and different rounding) confirms q < 1 too.
TARGET_Q_MAX = 0.995
#: Aspect ratios tried for the second column of T (the target's box shape in the Jordan basis).
TARGET_ASPECTS = (0.5, 1.0, 2.0, 4.0)
#: Relative slack of index arithmetic when cells meeting an image are looked up: a cell that
#: only touches the image within this fraction of a cell width is counted as meeting it (more
#: successors: conservative for both reach and leave).
LOOKUP_EPS = 1e-7
#: Every claimed k-step image is widened outwards by this fraction of its cell's width (per
#: coordinate) before it is labelled and saved: a weaker claim, as sound, that leaves an
#: independent checker's looser enclosures room where the exact image touches the claim
#: (the invariant line alpha = +-pi; docs/proofs.md, "Padded images").
IMAGE_PAD = 1e-5
#: Most cells a pose-form proof may have: a base grid above it is refused, a refinement level that
#: would exceed it is not done (time: about 0.3 ms of CPU a cell; the frontier of leave at 8 x 8 x 8
#: on the wide ellipse would be 183,534 cells).
MAX_POSE_CELLS = 100_000
#: End time of the trajectories :meth:`BasinProof.plot` draws (600 paper steps).
PLOT_T_FINAL = 30.0
#: Cells processed per batch in the interval evaluation (bounds memory; cache-friendly).
BATCH = 4096
#: Threads over batches (the machines have 2 cores; NumPy releases the GIL in its loops).
N_THREADS = 2


# ------------------------------------------------------------------------ the interval map


@dataclass(eq=False)
class _IntervalMap:
    """The reduced map's interval programs and its parameters as exact point intervals."""

    fmap: StepMap
    params: np.ndarray

    def __post_init__(self) -> None:
        fm = self.fmap
        ins = [*fm.state, *fm.params]
        forms = [(fm.exprs, fm.jacobian)]
        if fm.iv_exprs is not None:  # the equal divided-difference form: intersect both enclosures
            forms.append((fm.interval_exprs, fm.interval_jacobian))
        self.n_forms = len(forms)
        self.prog_f = iv.compile([e for f, _ in forms for e in f], ins)
        self.prog_fj = iv.compile([e for f, j in forms for e in (*f, *(x for row in j for x in row))], ins)
        self.dim = len(fm.state)

    def _ins(self, lo: np.ndarray, hi: np.ndarray) -> tuple[list, list]:
        n = lo.shape[0]
        ps = [np.full(n, v) for v in self.params]
        return [*lo.T, *ps], [*hi.T, *ps]

    def _meet(self, out: list, width: int) -> tuple[np.ndarray, np.ndarray]:
        """Intersection of the forms' enclosures (each form gives ``width`` outputs)."""
        lo = np.column_stack([o[0] for o in out[:width]])
        hi = np.column_stack([o[1] for o in out[:width]])
        for f in range(1, self.n_forms):
            part = out[f * width:(f + 1) * width]
            with np.errstate(invalid="ignore"):
                lo = np.fmax(lo, np.column_stack([o[0] for o in part]))
                hi = np.fmin(hi, np.column_stack([o[1] for o in part]))
        return lo, hi

    def image(self, lo: np.ndarray, hi: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Interval image of boxes (n, dim): (lo, hi, met_cut)."""
        out, cut = self.prog_f(*self._ins(lo, hi))
        ilo, ihi = self._meet(out, self.dim)
        return ilo, ihi, cut

    def image_jac(self, lo: np.ndarray, hi: np.ndarray) -> tuple[np.ndarray, ...]:
        """Image and interval Jacobian: (lo, hi (n, dim), jlo, jhi (n, dim, dim), met_cut)."""
        out, cut = self.prog_fj(*self._ins(lo, hi))
        d = self.dim
        blo, bhi = self._meet(out, d + d * d)
        return blo[:, :d], bhi[:, :d], blo[:, d:].reshape(-1, d, d), bhi[:, d:].reshape(-1, d, d), cut


def _imatmul(alo: np.ndarray, ahi: np.ndarray, blo: np.ndarray, bhi: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Batched interval matrix product (n, a, b) x (n, b, c) with outward rounding."""
    n, na, nb = alo.shape
    nc = blo.shape[2]
    lo = np.empty((n, na, nc))
    hi = np.empty((n, na, nc))
    for i in range(na):
        for j in range(nc):
            acc = iv.mul((alo[:, i, 0], ahi[:, i, 0]), (blo[:, 0, j], bhi[:, 0, j]))
            for k in range(1, nb):
                acc = iv.add(acc, iv.mul((alo[:, i, k], ahi[:, i, k]), (blo[:, k, j], bhi[:, k, j])))
            lo[:, i, j], hi[:, i, j] = acc
    return lo, hi


def _imatvec(alo: np.ndarray, ahi: np.ndarray, vlo: np.ndarray, vhi: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Batched interval matrix-vector product (n, a, b) x (n, b)."""
    lo, hi = _imatmul(alo, ahi, vlo[:, :, None], vhi[:, :, None])
    return lo[:, :, 0], hi[:, :, 0]


# ------------------------------------------------------------------------ the target N


@dataclass(frozen=True)
class Target:
    """A proved trapping, contracting neighbourhood N = {|T_inv (z - z*)|_inf <= rho} of z*."""

    z_star: np.ndarray
    T: np.ndarray
    T_inv: np.ndarray
    rho: float
    q: float
    offset: float
    eigenvalues: tuple

    def to_dict(self) -> dict:
        return {"kind": "trapping-norm-box", "z_star": [float(v) for v in self.z_star],
                "T": self.T.tolist(), "T_inv": self.T_inv.tolist(), "rho": float(self.rho),
                "q": float(self.q), "offset": float(self.offset),
                "eigenvalues": [[float(np.real(e)), float(np.imag(e))] for e in self.eigenvalues]}

    def certificate_entry(self) -> dict:
        """The entry of a version-2 certificate: the claimed numbers (:func:`_certified_target`)
        and the cover of N's bounding box on which q was bounded (its sub-box edges per axis, as
        :func:`_check_target` makes them)."""
        d = _certified_target(self)
        tlo, thi = _t_enclosure(self.T_inv)
        ext = iv.up(iv.up(np.maximum(np.abs(tlo), np.abs(thi)).sum(axis=1)) * self.rho)
        blo, bhi = iv.down(self.z_star - ext), iv.up(self.z_star + ext)
        t = np.arange(TARGET_SPLIT + 1) / TARGET_SPLIT
        edges = []
        for a in range(2):
            e = blo[a] + (bhi[a] - blo[a]) * t
            e[0], e[-1] = blo[a], bhi[a]
            edges.append([float(v) for v in e])
        d["cover"] = {"edges": edges}
        return d

    def c_spec(self) -> tuple[int, np.ndarray]:
        """(1, [z*, T_inv, rho]): this box for the compiled engine's containment test (the same
        test as :meth:`contains`)."""
        return 1, np.concatenate([self.z_star, self.T_inv.ravel(), [self.rho]])

    def bounding_box(self) -> tuple[np.ndarray, np.ndarray]:
        tlo, thi = _t_enclosure(self.T_inv)
        ext = iv.up(np.maximum(np.abs(tlo), np.abs(thi)).sum(axis=1) * self.rho)
        ext = iv.up(ext)
        return iv.down(self.z_star - ext), iv.up(self.z_star + ext)

    def contains(self, lo: np.ndarray, hi: np.ndarray) -> np.ndarray:
        """Whether each box (n, 2) lies in N (alpha shifted by the nearest multiple of 2 pi)."""
        lo, hi = _near_zero_alpha(lo, hi)
        dlo, dhi = iv.down(lo - self.z_star), iv.up(hi - self.z_star)
        n = lo.shape[0]
        P = np.broadcast_to(self.T_inv, (n, 2, 2))
        wlo, whi = _imatvec(P, P, dlo, dhi)
        with np.errstate(invalid="ignore"):
            return np.all((wlo >= -self.rho) & (whi <= self.rho), axis=1)


def _near_zero_alpha(lo: np.ndarray, hi: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Shift alpha intervals by the multiple m of 2 pi that brings their centre nearest 0
    (outward rounded with an interval 2 pi)."""
    with np.errstate(invalid="ignore"):
        m = np.round(np.nan_to_num(0.5 * (lo[:, 1] + hi[:, 1])) / (2 * math.pi))
    lo, hi = lo.copy(), hi.copy()
    s_lo = np.where(m >= 0, m * iv.TWO_PI_LO, m * iv.TWO_PI_HI)  # m * 2pi in [s_lo, s_hi]
    s_hi = np.where(m >= 0, m * iv.TWO_PI_HI, m * iv.TWO_PI_LO)
    shift = m != 0
    lo[:, 1] = np.where(shift, iv.down(lo[:, 1] - iv.up(s_hi)), lo[:, 1])
    hi[:, 1] = np.where(shift, iv.up(hi[:, 1] - iv.down(s_lo)), hi[:, 1])
    return lo, hi


def _t_enclosure(T_inv: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """An interval matrix containing the exact inverse of the float matrix T_inv (adj / det)."""
    a, b, c, d = (np.array([v]) for v in T_inv.ravel())
    det = iv.sub(iv.mul((a, a), (d, d)), iv.mul((b, b), (c, c)))
    inv = iv.recip(det)
    ent = [iv.mul((d, d), inv), iv.neg(iv.mul((b, b), inv)), iv.neg(iv.mul((c, c), inv)), iv.mul((a, a), inv)]
    lo = np.array([e[0][0] for e in ent]).reshape(2, 2)
    hi = np.array([e[1][0] for e in ent]).reshape(2, 2)
    return lo, hi


def _fixed_point(fmap: StepMap, params: np.ndarray, r0: float) -> float:
    """Newton on r -> r'(r, 0) - r (alpha = 0 is invariant: the rest heading faces the source)."""
    r = float(r0)
    for _ in range(30):
        z = np.array([[r, 0.0]])
        g = fmap(z, params)[0, 0] - r
        dg = fmap.jac(z, params)[0, 0, 0] - 1.0
        if not np.isfinite(g) or dg == 0:
            break
        step = g / dg
        r -= step
        if abs(step) < 1e-15 * max(r, 1.0):
            break
    return r


def _jordan_basis(J: np.ndarray) -> tuple[np.ndarray, tuple]:
    ev, V = np.linalg.eig(J)
    if np.iscomplexobj(ev) and abs(ev[0].imag) > 1e-12 * max(abs(ev[0]), 1e-300):
        u = V[:, 0]
        T = np.column_stack([u.real, u.imag])
    else:
        ev = ev.real
        V = V.real
        T = V if abs(np.linalg.det(V)) > 1e-8 else np.eye(2)
    T = T / np.max(np.abs(T), axis=0, keepdims=True)
    return T, tuple(complex(e) for e in np.atleast_1d(ev))


def _check_target(imap: Any, z_star: np.ndarray, T_inv: np.ndarray, rhos: np.ndarray,
                  r_max: float) -> tuple[np.ndarray, np.ndarray, float]:
    """For each radius in ``rhos``: (proved, q) for N(T_inv, rho), and the offset
    |T_inv (f(z*) - z*)|_inf, all in interval arithmetic (see the module doc). q is the largest
    bound over a :data:`TARGET_SPLIT`^2 cover of N's bounding box by sub-boxes."""
    rhos = np.atleast_1d(np.asarray(rhos, float))
    tlo, thi = _t_enclosure(T_inv)
    ext = iv.up(iv.up(np.maximum(np.abs(tlo), np.abs(thi)).sum(axis=1))[None, :] * rhos[:, None])  # (m, 2)
    blo, bhi = iv.down(z_star - ext), iv.up(z_star + ext)
    inside = (blo[:, 0] > 0) & (bhi[:, 0] < r_max) & (blo[:, 1] > -math.pi / 2) & (bhi[:, 1] < math.pi / 2)
    m = TARGET_SPLIT
    t = np.arange(m + 1) / m
    er = blo[:, :1] + (bhi[:, :1] - blo[:, :1]) * t  # (nr, m + 1)
    ea = blo[:, 1:] + (bhi[:, 1:] - blo[:, 1:]) * t
    er[:, 0], er[:, -1], ea[:, 0], ea[:, -1] = blo[:, 0], bhi[:, 0], blo[:, 1], bhi[:, 1]
    gi2, gj2 = np.meshgrid(np.arange(m), np.arange(m), indexing="ij")
    gi, gj = gi2.ravel(), gj2.ravel()
    lo = np.stack([er[:, gi], ea[:, gj]], axis=-1).reshape(-1, 2)
    hi = np.stack([er[:, gi + 1], ea[:, gj + 1]], axis=-1).reshape(-1, 2)
    _, _, jlo, jhi, cut = imap.image_jac(lo, hi)
    n = lo.shape[0]
    P = np.broadcast_to(T_inv, (n, 2, 2))
    Tl, Th = np.broadcast_to(tlo, (n, 2, 2)), np.broadcast_to(thi, (n, 2, 2))
    with np.errstate(invalid="ignore"):
        mlo, mhi = _imatmul(*_imatmul(P, P, jlo, jhi), Tl, Th)
        mag = np.maximum(np.abs(mlo), np.abs(mhi))
        qb = np.max(iv.up(iv.up(mag[:, :, 0] + mag[:, :, 1])), axis=1)
    qb = np.where(cut | ~np.isfinite(qb), np.inf, qb).reshape(len(rhos), -1)
    q = np.max(qb, axis=1)
    flo, fhi, _ = imap.image(z_star[None, :], z_star[None, :])
    dlo, dhi = iv.down(flo - z_star), iv.up(fhi - z_star)
    wlo, whi = _imatvec(T_inv[None], T_inv[None], dlo, dhi)
    off = float(np.max(np.maximum(np.abs(wlo), np.abs(whi))))
    ok = inside & (q <= TARGET_Q_MAX) & (off <= iv.down(iv.down(1.0 - q) * rhos))
    return ok, q, off


def prove_target(imap: Any, r_star: float, r_max: float) -> tuple[Target | None, str]:
    """The largest proved N around the rest fixed point, or (None, reason)."""
    fmap = imap.fmap
    r = _fixed_point(fmap, imap.params, r_star)
    if not (np.isfinite(r) and 0 < r < r_max):
        return None, f"Newton on the map did not find the rest fixed point near r = {r_star:.6g}"
    z = np.array([r, 0.0])
    J = fmap.jac(z[None], imap.params)[0]
    T0, ev = _jordan_basis(J)
    if max(abs(e) for e in ev) >= 1:
        return None, (f"the rest fixed point r* = {r:.6g} is not attracting for the map: eigenvalues "
                      f"{', '.join(f'{e:.4g}' for e in ev)}")
    best: Target | None = None
    best_area = 0.0
    for aspect in TARGET_ASPECTS:
        T = T0 * np.array([1.0, aspect])
        T_inv = np.linalg.inv(T)
        grid = np.geomspace(1e-4, r, TARGET_CANDIDATES)
        ok, q, off = _check_target(imap, z, T_inv, grid, r_max)
        if not ok[0]:
            continue
        i = int(np.flatnonzero(ok)[-1])
        if i + 1 < len(grid):  # one finer pass between the last radius that passed and the next
            fine = np.geomspace(grid[i], grid[i + 1], TARGET_CANDIDATES)
            ok2, q2, off2 = _check_target(imap, z, T_inv, fine, r_max)
            j = int(np.flatnonzero(ok2)[-1]) if ok2.any() else -1
            rho, qq = (fine[j], q2[j]) if j >= 0 else (grid[i], q[i])
        else:
            rho, qq = grid[i], q[i]
        tlo, thi = _t_enclosure(T_inv)
        area = abs(np.linalg.det(0.5 * (tlo + thi))) * rho**2
        if area > best_area:
            best_area = area
            best = Target(z, 0.5 * (tlo + thi), T_inv, float(rho), float(qq), off, ev)
    if best is None:
        return None, (f"no trapping box around the rest fixed point r* = {r:.6g} could be proved "
                      f"(eigenvalues {', '.join(f'{e:.4g}' for e in ev)}; the interval Jacobian bound "
                      f"q is not below {TARGET_Q_MAX} on any box in the Jordan basis)")
    return best, ""


# ------------------------------------------------------------------------ multi-step images


@dataclass
class _Images:
    k: np.ndarray
    lo: np.ndarray
    hi: np.ndarray
    stays: np.ndarray
    finite: np.ndarray


def _push(imap: _IntervalMap, lo: np.ndarray, hi: np.ndarray, *, k_max: int, r_max: float,
          target: Any, max_growth: float, region: Any = None) -> _Images:
    """k-step enclosures of the cells (n, dim), in batches (``region``: see :func:`_push_batch`),
    widened by :data:`IMAGE_PAD`."""
    n, dim = lo.shape
    out = _Images(np.ones(n, np.int32), np.full((n, dim), -np.inf), np.full((n, dim), np.inf),
                  np.zeros(n, bool), np.zeros(n, bool))
    slices = [slice(s, min(n, s + BATCH)) for s in range(0, n, BATCH)]

    def run(sl: slice) -> None:
        with np.errstate(all="ignore"):  # inf - inf, 0 * inf: NaN bounds are read as "unknown"
            r = _push_batch(imap, lo[sl], hi[sl], k_max=k_max, r_max=r_max, target=target,
                            max_growth=max_growth, region=region)
        out.k[sl], out.lo[sl], out.hi[sl], out.stays[sl], out.finite[sl] = r.k, r.lo, r.hi, r.stays, r.finite

    if N_THREADS > 1 and len(slices) > 1:
        # NumPy releases the GIL inside its array loops: batches run side by side on the cores
        from concurrent.futures import ThreadPoolExecutor

        with ThreadPoolExecutor(N_THREADS) as pool:
            list(pool.map(run, slices))
    else:
        for sl in slices:
            run(sl)
    pad = IMAGE_PAD * (hi - lo)
    with np.errstate(invalid="ignore"):
        out.lo, out.hi = iv.down(out.lo - pad), iv.up(out.hi + pad)
    return out


def _point_matmul(alo: np.ndarray, ahi: np.ndarray, P: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Interval matrix (n, a, b) times point matrix (n, b, c)."""
    return _imatmul(alo, ahi, P, P)


def _inverse_enclosure(A: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Interval enclosure of the exact inverse of float matrices A (n, d, d), d = 2 or 3, by
    cofactors over an interval determinant; ``ok`` (n,) is False where the determinant may be 0."""
    n, d, _ = A.shape
    P = [[(A[:, i, j], A[:, i, j]) for j in range(d)] for i in range(d)]

    def det2(a: Any, b: Any, c: Any, e: Any) -> iv.Pair:
        return iv.sub(iv.mul(a, e), iv.mul(b, c))

    cof: list[list[Any]]
    if d == 2:
        cof = [[P[1][1], iv.neg(P[1][0])], [iv.neg(P[0][1]), P[0][0]]]
        det = det2(P[0][0], P[0][1], P[1][0], P[1][1])
    else:
        cof = [[None] * 3 for _ in range(3)]
        for i in range(3):
            for j in range(3):
                rows = [r for r in range(3) if r != i]
                cols = [c for c in range(3) if c != j]
                m = det2(P[rows[0]][cols[0]], P[rows[0]][cols[1]], P[rows[1]][cols[0]], P[rows[1]][cols[1]])
                cof[i][j] = m if (i + j) % 2 == 0 else iv.neg(m)
        det = iv.mul(P[0][0], cof[0][0])
        det = iv.add(det, iv.mul(P[0][1], cof[0][1]))
        det = iv.add(det, iv.mul(P[0][2], cof[0][2]))
    with np.errstate(invalid="ignore"):
        ok = ~((det[0] <= 0) & (det[1] >= 0)) & np.isfinite(det[0]) & np.isfinite(det[1])
    inv = iv.recip(det)
    lo = np.empty((n, d, d))
    hi = np.empty((n, d, d))
    for i in range(d):
        for j in range(d):
            e = iv.mul(cof[j][i], inv)  # inverse = adjugate (transposed cofactors) / det
            lo[:, i, j], hi[:, i, j] = e
    return lo, hi, ok


def _push_batch(imap: _IntervalMap, lo: np.ndarray, hi: np.ndarray, *, k_max: int, r_max: float,
                target: Any, max_growth: float, record: list | None = None, region: Any = None) -> _Images:
    """k-step enclosures of one batch of cells by Lohner's method (the mean-value form carried
    in a moving frame: iterate j is enclosed as {c_j + A_j u : u in R_j}, with A_j the midpoint of
    the interval Jacobian product, so the enclosure follows the linearised deformation instead of
    wrapping it in boxes), intersected at every step with the plain interval image.

    The region is D of the (r, alpha) map (r <= r_max; r >= 0 clamps every enclosure) unless
    ``region`` is given: an object whose ``meets_outside(lo, hi)`` (n,) bool says which boxes may
    leave it (the pose form's square, :mod:`bvtheory._pose_proof`); nothing is clamped then.
    ``target`` has ``contains(lo, hi)`` (boxes proved inside N). The last coordinate is the angle
    (a box 2 pi wide in it stops growing k)."""
    n, dim = lo.shape
    width = hi - lo
    res = _Images(np.ones(n, np.int32), np.full((n, dim), -np.inf), np.full((n, dim), np.inf),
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
        Blo, Bhi = _point_matmul(jlo, jhi, A)
        with np.errstate(invalid="ignore", over="ignore"):
            An = 0.5 * (Blo + Bhi)
            An = np.where(np.isfinite(An), An, np.eye(dim))
            Ailo, Aihi, ok = _inverse_enclosure(An)
            cn = 0.5 * (Fclo + Fchi)
            cn = np.where(np.isfinite(cn), cn, 0.0)
            broken = broken | ~ok
            # R_j = [A_j^-1] ([f(c)] - c_j) + ([A_j^-1] [B]) R_{j-1}
            u1 = _imatvec(Ailo, Aihi, iv.down(Fclo - cn), iv.up(Fchi - cn))
            G = _imatmul(Ailo, Aihi, Blo, Bhi)
            u2 = _imatvec(*G, Rlo, Rhi)
            Rlo, Rhi = iv.add(u1, u2)
            # box of c_j + A_j R_j
            Llo, Lhi = _imatvec(An, An, Rlo, Rhi)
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


# ------------------------------------------------------------------------ the cell complex


def _propagate(n: int, src: np.ndarray, dst: np.ndarray, base: np.ndarray, candidate: np.ndarray,
               good0: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """All-successors backward propagation in O(V + E).

    ``base``: cells labelled with rank 0; ``good0``: further cells that count as good successors
    without a label of their own (cells inside N); ``candidate``: cells that may be labelled
    (their successor lists are complete). A candidate is labelled once *every* successor is good,
    with rank 1 + the largest rank among its successors (the round in which it is labelled).
    Returns (labelled (n,) bool, rank (n,) int32, -1 where not labelled)."""
    rank = np.full(n, -1, np.int32)
    rank[base] = 0
    labelled = base.copy()
    good = base | good0
    active = candidate & ~good
    e = active[src] & ~good[dst]
    s, d = src[e], dst[e]
    pending = np.bincount(s, minlength=n)
    order = np.argsort(d, kind="stable")
    s_sorted = s[order]
    ptr = np.searchsorted(d[order], np.arange(n + 1))
    newly = np.flatnonzero(active & (pending == 0))
    t = 1
    while newly.size:
        labelled[newly] = True
        rank[newly] = t
        starts, cnt = ptr[newly], ptr[newly + 1] - ptr[newly]
        tot = int(cnt.sum())
        idx = np.repeat(starts - (np.cumsum(cnt) - cnt), cnt) + np.arange(tot)
        preds = s_sorted[idx]
        pending -= np.bincount(preds, minlength=n)
        cand = np.unique(preds)
        newly = cand[active[cand] & ~labelled[cand] & (pending[cand] == 0)]
        t += 1
    return labelled, rank


# ------------------------------------------------------------------------ start-set measure


def disc_square_area(r: np.ndarray, h: float) -> np.ndarray:
    """Area of the disc of radius r (centred) inside the square [-h, h]^2 (closed form)."""
    r = np.asarray(r, float)
    rc = np.clip(r, 0.0, h * math.sqrt(2))
    inner = np.pi * rc**2
    with np.errstate(invalid="ignore", divide="ignore"):
        seg = rc**2 * np.arccos(np.clip(h / np.maximum(rc, 1e-300), -1, 1)) - h * np.sqrt(np.maximum(rc**2 - h**2, 0))
    a = np.where(rc <= h, inner, inner - 4 * seg)
    return np.where(r >= h * math.sqrt(2), 4 * h * h, a)


def start_measure(lo: np.ndarray, hi: np.ndarray, half_width: float, spread: float) -> np.ndarray:
    """Start-set probability of each (r, alpha) cell: uniform position in the square of
    half-width ``half_width`` about the source, alpha uniform on [-spread, spread]."""
    h = float(half_width)
    pr = (disc_square_area(hi[:, 0], h) - disc_square_area(lo[:, 0], h)) / (4 * h * h)
    if spread == 0:
        pa = ((lo[:, 1] <= 0) & (hi[:, 1] > 0)).astype(float)
    else:
        pa = np.clip(np.minimum(hi[:, 1], spread) - np.maximum(lo[:, 1], -spread), 0, None) / (2 * spread)
    return np.maximum(pr, 0.0) * pa


# ------------------------------------------------------------------------ the result


@dataclass(frozen=True, eq=False)
class BasinProof:
    """Result of :func:`prove_basin`: proved reach / leave / unresolved cells and fractions.

    Attributes
    ----------
    reach, leave, unresolved : float
        Start-set fractions (the uniform density of :func:`bvtheory.basins`) of the cells proved
        reach, proved leave and neither; they sum to 1. In the pose form (``coordinates ==
        "pose"``) a cell's measure has no closed form: ``reach`` and ``leave`` are sums of proved
        LOWER bounds of the cells' measures (``measure``; upper bounds in ``measure_hi``) and
        ``unresolved`` = 1 - reach - leave, so reach and leave are proved lower bounds there.
    lo, hi : ndarray (n, 2) or (n, 3)
        The cells: (r, alpha), or (x, y, theta) in the pose form.
    label : ndarray of int8 (n,)
        0 unresolved, 1 reach, 2 leave.
    k, image_lo, image_hi, stays, rank : the certificate arrays (see docs/proofs.md).
    target : Target or None
        The proved neighbourhood N of the rest point (None: nothing to reach).
    hypotheses : tuple of str
        What the proof assumes (model, time step, region, rounding).
    reason : str
        Why there is no target, if there is none; else "".
    wall_time : float
        Seconds.
    """

    vehicle: Vehicle = field(repr=False)
    reach: float
    leave: float
    unresolved: float
    lo: np.ndarray = field(repr=False)
    hi: np.ndarray = field(repr=False)
    label: np.ndarray = field(repr=False)
    k: np.ndarray = field(repr=False)
    image_lo: np.ndarray = field(repr=False)
    image_hi: np.ndarray = field(repr=False)
    stays: np.ndarray = field(repr=False)
    rank: np.ndarray = field(repr=False)
    measure: np.ndarray = field(repr=False)
    target: Target | None = field(repr=False)
    grid: Any = field(repr=False)
    r_max: float = 10.0
    half_width: float = DEFAULT_HALF_WIDTH
    heading_spread: float = HEADING_SPREAD
    dt: float = PAPER_DT
    resolution: tuple = DEFAULT_RESOLUTION
    k_max: int = 40
    model: str = "two-sensor"
    coordinates: str = "r-alpha"
    hypotheses: tuple = field(default=(), repr=False)
    reason: str = ""
    wall_time: float = 0.0
    stats: dict = field(default_factory=dict, repr=False)
    measure_hi: np.ndarray | None = field(default=None, repr=False)
    engine: Any = field(default=None, repr=False)

    __repr__ = compact_repr

    @property
    def n_cells(self) -> int:
        return int(self.label.size)

    @property
    def fractions(self) -> dict[str, float]:
        return {"reach": self.reach, "leave": self.leave, "unresolved": self.unresolved}

    def __str__(self) -> str:
        t = "no target" if self.target is None else f"N: rho = {self.target.rho:.3g}, q = {self.target.q:.4f}"
        return (f"BasinProof({self.coordinates}, {self.n_cells} cells, {t}): reach {self.reach:.4f}, "
                f"leave {self.leave:.4f}, unresolved {self.unresolved:.4f} ({self.wall_time:.2f} s)")

    def classify(self, poses: Any) -> np.ndarray:
        """Labels "reach", "leave" or "unresolved" of poses (m, 3) (or one pose (3,)), by the
        cell that holds each; a pose outside the analysed domain is "unresolved"."""
        p = np.asarray(poses, float)
        if p.ndim not in (1, 2) or p.shape[-1] != 3:
            raise ValueError(f"`poses` must have shape (m, 3) or (3,), got {p.shape}")
        if self.coordinates == "pose":
            leaf = self.grid.locate(np.atleast_2d(p))
        else:
            leaf = self.grid.locate(to_reduced(np.atleast_2d(p), self.vehicle.stimulus.source))
        names = np.array(["unresolved", "reach", "leave"])
        out = np.where(leaf >= 0, names[self.label[np.maximum(leaf, 0)]], "unresolved")
        return out if p.ndim == 2 else out[0]

    def to_dict(self) -> dict:
        """JSON-safe summary (no cell arrays; see :meth:`save` for the certificate)."""
        return {"format": "bvtheory-basin-proof", "vehicle": self.vehicle.to_dict(), "model": self.model,
                "dt": self.dt, "coordinates": self.coordinates, "resolution": list(self.resolution),
                "k_max": self.k_max, "r_max": self.r_max, "n_cells": self.n_cells,
                "start_set": {"half_width": self.half_width, "heading_spread": self.heading_spread},
                "fractions": self.fractions,
                "target": None if self.target is None else self.target.to_dict(),
                "reason": self.reason, "hypotheses": list(self.hypotheses), "wall_time": self.wall_time,
                "stats": self.stats}

    def save(self, path: str | Path, version: int | None = None) -> Path:
        """Write the certificate: ``path`` (JSON) and ``path`` with suffix ``.npz`` (arrays).

        ``version`` 2 (the default where :mod:`bvtheory.certificates` provides the format) stores
        every step of every reach and leave cell's edge as a padded claim, the leaves' (level,
        index) and the target's cover (docs/proofs.md, "Certificate"); 1 the older format (cells,
        final images, labels, ranks)."""
        from .proofs._writer import default_version, save_v2

        version = default_version(self) if version is None else version
        if version == 2:
            return save_v2(self, path)
        if version != 1:
            raise ValueError(f"`version` must be 1 or 2, got {version!r}")
        p = Path(path)
        npz = p.with_suffix(".npz")
        npz.parent.mkdir(parents=True, exist_ok=True)
        with open(npz, "wb") as fh:
            np.savez_compressed(fh, lo=self.lo, hi=self.hi, k=self.k.astype(np.int32),
                                image_lo=self.image_lo, image_hi=self.image_hi, stays=self.stays.astype(bool),
                                label=self.label.astype(np.int8), rank=self.rank.astype(np.int32))
        digest = hashlib.sha256(npz.read_bytes()).hexdigest()
        dim = self.lo.shape[1]
        if dim == 2:
            domain = {"lo": [0.0, -math.pi], "hi": [self.r_max, math.pi]}
            target = None if self.target is None else _certified_target(self.target)
        else:
            xs, ys = self.vehicle.stimulus.source
            domain = {"lo": [xs - self.r_max, ys - self.r_max, -math.pi],
                      "hi": [xs + self.r_max, ys + self.r_max, math.pi]}
            target = None if self.target is None else self.target.to_dict()
        data: dict[str, Any] = {"format": "bvtheory-basin-certificate", "version": 1,
                                "vehicle": self.vehicle.to_dict(),
                "model": self.model, "dt": self.dt, "coordinates": self.coordinates,
                "periodic": [False, True] if dim == 2 else [False, False, True],
                "domain": domain, "target": target,
                "start_set": {"half_width": self.half_width, "heading_spread": self.heading_spread},
                "fractions": self.fractions, "hypotheses": list(self.hypotheses),
                "resolution": list(self.resolution), "k_max": self.k_max, "reason": self.reason,
                "arrays": npz.name, "arrays_sha256": digest}
        if dim == 3:
            data["start_set"] = {**data["start_set"], "measure_split": int(self.stats["measure_split"])}
        atomic_write_json(p, data)
        return p

    def plot(self, axes: Any = None, *, trajectories: int = 8, seed: int = 0) -> Any:
        """The proved map in (r, alpha) and in the plane; see :func:`bvtheory.plot.basin_proof`
        (the pose form: one plane axes, :func:`bvtheory.plot.pose_basin_proof`)."""
        from .integrate import simulate
        from .plot import basin_proof, pose_basin_proof
        from .sampling import sample_start_poses

        paths = None
        if trajectories:
            p0 = sample_start_poses(seed, int(trajectories), half_width=self.half_width,
                                    source=self.vehicle.stimulus.source, spread=self.heading_spread)
            paths = simulate(self.vehicle, p0, PLOT_T_FINAL, dt=self.dt).poses
        if self.coordinates == "pose":
            from ._attractor import attractor

            curves = attractor(self.vehicle, "two-sensor").curves
            return pose_basin_proof(self, ax=axes, paths=paths, curves=curves)
        return basin_proof(self, axes=axes, paths=paths, seed=seed)


def _certified_target(target: Target) -> dict:
    """The target as the certificate states it: the contraction bound claimed is q_cert, halfway
    between the proved q and 1 (``q_proved`` is kept beside it), whenever the offset bound still
    holds for it. Any number in [q, 1) is as much a bound of ||T^-1 Df T||_inf over N's box as q
    is, and f(N) in N follows from q_cert just as from q; the slack lets an independent checker,
    whose interval forms are looser than the prover's, confirm the bound without matching the
    prover's cover exactly."""
    d = target.to_dict()
    q_cert = float(iv.up(np.array([0.5 * (1.0 + target.q)]))[0])
    if q_cert < 1.0 and target.offset <= float(iv.down(np.array([(1.0 - q_cert) * target.rho]))[0]):
        d["q_proved"], d["q"] = d["q"], q_cert
    return d


def load_certificate_arrays(path: str | Path) -> tuple[dict, dict[str, np.ndarray]]:
    """(JSON dict, arrays) of a saved certificate (no verification: that is the checker's job)."""
    p = Path(path)
    data = json.loads(p.read_text())
    with np.load(p.with_name(data["arrays"])) as z:
        arrays = {k: z[k] for k in z.files}
    return data, arrays


# ------------------------------------------------------------------------ the prover


def _validate(vehicle: Any, half_width: Any, heading_spread: Any, resolution: Any, t_max: Any, dt: Any,
              model: Any, r_max: Any, max_growth: Any, refine: Any, left_factor: float, dim: int = 2) -> tuple:
    if not isinstance(vehicle, Vehicle):
        raise TypeError(f"`vehicle` must be a Vehicle, got {type(vehicle).__name__}")
    if model != "two-sensor":
        raise ValueError(f"`model` must be 'two-sensor' (the Euler map of eqs. 2-3), got {model!r}; the "
                         "continuous model is a flow, see docs/proofs.md")

    def num(name: str, v: Any, lo: float = 0.0, hi: float = math.inf, closed: bool = False) -> float:
        if isinstance(v, bool) or not isinstance(v, (int, float, np.integer, np.floating)):
            raise TypeError(f"`{name}` must be a number, got {v!r}")
        v = float(v)
        if not math.isfinite(v) or not ((lo <= v if closed else lo < v) and v <= hi):
            raise ValueError(f"`{name}` must be a finite number in {'[' if closed else '('}{lo:g}, {hi:g}], got {v!r}")
        return v

    half_width = num("half_width", half_width)
    heading_spread = num("heading_spread", heading_spread, 0.0, math.pi, closed=True)
    dt = num("dt", dt)
    t_max = num("t_max", t_max)
    k_max = max(1, int(round(t_max / dt)))
    r_max = left_factor * half_width if r_max is None else num("r_max", r_max)
    if r_max < half_width * math.sqrt(2):
        raise ValueError(f"`r_max` = {r_max:g} must cover the start square's corners (>= sqrt(2) * half_width = "
                         f"{half_width * math.sqrt(2):.6g})")
    max_growth = num("max_growth", max_growth)
    res: tuple[int, ...]
    if dim == 3:
        res = _validate_pose_resolution(resolution)
    else:
        res = _validate_resolution(resolution)
    try:
        refine = tuple(int(s) for s in refine)
    except TypeError:
        raise TypeError(f"`refine` must be a sequence of subdivisions like (2, 4), got {refine!r}") from None
    if any(s < 2 or s > 8 for s in refine) or list(refine) != sorted(set(refine)):
        raise ValueError(f"`refine` must be increasing subdivisions in 2..8, got {refine!r}")
    return half_width, heading_spread, dt, k_max, r_max, max_growth, res, refine


def _validate_pose_resolution(resolution: Any) -> tuple[int, int, int]:
    """(nx, ny, nt) of the pose form from an int or a triple; 4 <= nx, ny <= 512, 8 <= nt <= 512."""
    if isinstance(resolution, (int, np.integer)) and not isinstance(resolution, bool):
        resolution = (int(resolution),) * 3
    try:
        nx, ny, nt = (int(v) for v in resolution)
    except (TypeError, ValueError):
        raise TypeError(f"`resolution` must be an int or a triple (n_x, n_y, n_theta) for the pose form, "
                        f"got {resolution!r}") from None
    from ._resources import ResourceLimitError

    if not (4 <= nx and 4 <= ny and 8 <= nt):
        raise ValueError(f"`resolution` must have n_x, n_y >= 4 and n_theta >= 8 base cells for the pose form "
                         f"(and n_x n_y n_theta <= {MAX_POSE_CELLS}), got {resolution!r}")
    if nx * ny * nt > MAX_POSE_CELLS:
        raise ResourceLimitError(f"prove_basin: the pose grid {nx} x {ny} x {nt} has {nx * ny * nt} base cells, more "
                                 f"than the pose form's limit of {MAX_POSE_CELLS} cells (about 0.3 ms of CPU each, "
                                 f"before refinement); take a coarser base grid")
    return nx, ny, nt


def _validate_resolution(resolution: Any) -> tuple[int, int]:
    if isinstance(resolution, (int, np.integer)) and not isinstance(resolution, bool):
        resolution = (int(resolution), int(resolution))
    try:
        nr, na = (int(v) for v in resolution)
    except (TypeError, ValueError):
        raise TypeError(f"`resolution` must be an int or a pair (n_r, n_alpha), got {resolution!r}") from None
    if nr < 4 or na < 8 or nr > 4096 or na > 4096:
        raise ValueError(f"`resolution` must have 4 <= n_r <= 4096 and 8 <= n_alpha <= 4096, got {resolution!r}")
    return nr, na


def two_sensor_attractor(vehicle: Vehicle, att: Any = None) -> Any:
    """``att`` if it is a two-sensor Attractor (the caller's, computed once), else the vehicle's."""
    from ._attractor import Attractor, attractor

    if att is None:
        return attractor(vehicle, "two-sensor")
    if not (isinstance(att, Attractor) and att.model == "two-sensor"):
        raise ValueError(f"`attractor` must be the 'two-sensor' Attractor of this vehicle "
                         f"(bvtheory.attractor(vehicle, 'two-sensor')), got {att!r}")
    return att


def _find_target(vehicle: Vehicle, imap: Any, r_max: float,
                 att: Any = None) -> tuple[Target | None, str]:
    att = two_sensor_attractor(vehicle, att)
    if att.kind != "curve" or att.radius is None:
        return None, f"no rest circle to reach ({att.reason}); only 'leave' can be proved"
    target, why = prove_target(imap, float(att.radius), r_max)
    if target is None:
        return None, why + "; only 'leave' can be proved"
    return target, ""


def _merge(imgs: _Images, old: np.ndarray, same: np.ndarray, fresh: _Images) -> _Images:
    """Images of a refined grid: the unchanged leaves' from ``imgs`` (indices ``old``), the rest
    from ``fresh``."""
    n = same.size
    dim = fresh.lo.shape[1]
    out = _Images(np.empty(n, np.int32), np.empty((n, dim)), np.empty((n, dim)), np.empty(n, bool),
                  np.empty(n, bool))
    for name in ("k", "lo", "hi", "stays", "finite"):
        a = getattr(out, name)
        a[same] = getattr(imgs, name)[old]
        a[~same] = getattr(fresh, name)
    return out


def _fractions(meas: np.ndarray, label: np.ndarray) -> dict[str, float]:
    total = math.fsum(meas)
    fr = {name: math.fsum(meas[label == code]) / total for code, name in LABELS.items()}
    big = max(fr, key=lambda k: fr[k])
    for _ in range(8):
        s = fr["reach"] + fr["leave"] + fr["unresolved"]
        if s == 1.0:
            break
        fr[big] += 1.0 - s
    return fr


def _hypotheses(vehicle: Vehicle, dt: float, r_max: float, target: Target | None) -> list[str]:
    h = [f"Model: the two-sensor model (eqs. 2-3) advanced by the explicit Euler method with dt = {dt!r}, "
         "in exact real arithmetic with the float64 values of every parameter; proved for this map, not for "
         "the floating-point simulation (which rounds) nor for the continuous-time flow.",
         "Radial stimulus: the Euler step depends on the pose only through (r, alpha); the reduced map is "
         "derived symbolically from bvtheory.model (bvtheory._reduced) and equals the 3-D roll-out to round-off. "
         "Radial symmetry is checked numerically (Stimulus.radial_profile); the built-in stimuli are radial "
         "by construction.",
         f"Domain D = [0, {r_max!r}] x [-pi, pi) in (r, alpha), alpha periodic; 'leave' means r > {r_max!r}.",
         "Rounding: + - * / sqrt are IEEE 754 correctly rounded (round-to-nearest) and widened by one ulp; "
         "exp, sin, cos, atan2, pow, tanh, erf from NumPy's ufuncs (glibc, or NumPy's own SIMD kernels on "
         "AVX-512 machines) and SciPy are assumed accurate to a relative 2^-40 (plus 2^-1022 absolute): "
         "their error bounds are measured, not proven.",
         "Alpha enclosures hold modulo 2 pi (atan2 across its branch cut is evaluated on (0, 2 pi))."]
    if target is not None:
        h.append(f"Target N = {{|T_inv (z - z*)|_inf <= rho}}, z* = ({target.z_star[0]!r}, 0), rho = {target.rho!r}: "
                 f"sup over N's bounding box of ||T_inv Df T||_inf <= q = {target.q!r} < 1 and "
                 f"|T_inv (f(z*) - z*)|_inf <= (1 - q) rho, so f(N) is inside N and f contracts N to one fixed "
                 "point, the rest pose facing the source.")
    return h
