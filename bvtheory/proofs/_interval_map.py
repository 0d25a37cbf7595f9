"""The map's interval programs, and the interval linear algebra of its enclosures.

:class:`IntervalMap` compiles a :class:`~bvtheory.proofs._reduced_map.StepMap` (the exact
(r, alpha) or pose map) to programs of the NumPy interval engine
(:mod:`bvtheory.proofs._numpy_intervals`) and evaluates the image and the interval Jacobian of
batches of boxes; where the map has an equal second form for interval evaluation (the divided
differences of the turning rate) both enclosures are intersected, except at the Lohner frame's
centres (:meth:`IntervalMap.centre_image`). The batched interval matrix
products and the enclosure of an exact matrix inverse serve the Lohner push
(:mod:`bvtheory.proofs._images`) and the targets.
"""

from __future__ import annotations

import threading
from dataclasses import dataclass
from typing import Any

import numpy as np

from . import _numpy_intervals as iv
from ._reduced_map import StepMap


@dataclass(eq=False)
class IntervalMap:
    """The reduced map's interval programs and its parameters as exact point intervals."""

    fmap: StepMap
    params: np.ndarray

    def __post_init__(self) -> None:
        fm = self.fmap
        ins = [*fm.state, *fm.params]
        forms = [(fm.plain_interval_exprs, fm.plain_interval_jacobian)]
        if fm.iv_exprs is not None:  # the equal divided-difference form: intersect both enclosures
            forms.append((fm.interval_exprs, fm.interval_jacobian))
        self.n_forms = len(forms)
        self.prog_f = iv.compile([e for f, _ in forms for e in f], ins)
        self.prog_fj = iv.compile([e for f, j in forms for e in (*f, *(x for row in j for x in row))], ins)
        two = self.n_forms > 1 and plain_at_centres(self.prog_f)
        self.prog_c = iv.compile(list(fm.plain_interval_exprs), ins) if two else None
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

    def centre_image(self, lo: np.ndarray, hi: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Interval image of the Lohner frame's centres (boxes (n, dim), points as a rule): (lo, hi,
        met_cut). By the plain form alone where :attr:`prog_c` is compiled (see
        :func:`plain_at_centres`), else as :meth:`image`."""
        if self.prog_c is None:
            return self.image(lo, hi)
        out, cut = self.prog_c(*self._ins(lo, hi))
        return np.column_stack([o[0] for o in out]), np.column_stack([o[1] for o in out]), cut

    def image_jac(self, lo: np.ndarray, hi: np.ndarray) -> tuple[np.ndarray, ...]:
        """Image and interval Jacobian: (lo, hi (n, dim), jlo, jhi (n, dim, dim), met_cut)."""
        out, cut = self.prog_fj(*self._ins(lo, hi))
        d = self.dim
        blo, bhi = self._meet(out, d + d * d)
        return blo[:, :d], bhi[:, :d], blo[:, d:].reshape(-1, d, d), bhi[:, d:].reshape(-1, d, d), cut


def plain_at_centres(prog_f: iv.Program) -> bool:
    """Whether the Lohner frame's centres are imaged by the plain form alone: where the map holds a
    network's nodes. At a point the plain form has no dependency problem: its enclosure is
    rounding-level, while the divided-difference form holds the readings' hull (s_r and s_l are
    delta apart), so its enclosure at a point is many orders wider, and intersecting it gains
    nothing (measured: the intersection was the plain form's bits at every centre sampled); for a
    network it costs two of the three network passes of the centre's image."""
    return any(op[0] in ("net", "dnet", "mv") for op in prog_f.tape)


_PROGRAMS: dict[int, tuple[StepMap, Any, Any, Any, int]] = {}
_LOCK = threading.Lock()


def interval_map(fmap: StepMap, params: np.ndarray) -> IntervalMap:
    """The interval map of ``fmap`` at ``params``, its programs compiled on first use of ``fmap``.

    The programs depend only on the map's structure (stimulus, connection structure: the
    parameters are program inputs), so every vehicle of one structure shares them (and so does the
    generated C of :mod:`bvtheory.proofs._cengine`)."""
    with _LOCK:
        hit = _PROGRAMS.get(id(fmap))
        if hit is None:
            im = IntervalMap(fmap, np.asarray(params, float))
            _PROGRAMS[id(fmap)] = (fmap, im.prog_f, im.prog_fj, im.prog_c, im.n_forms)  # holds fmap: its id stays valid
            return im
    im = IntervalMap.__new__(IntervalMap)
    im.fmap, im.params = fmap, np.asarray(params, float)
    im.prog_f, im.prog_fj, im.prog_c, im.n_forms, im.dim = hit[1], hit[2], hit[3], hit[4], len(fmap.state)
    return im


def imatmul(alo: np.ndarray, ahi: np.ndarray, blo: np.ndarray, bhi: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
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


def imatvec(alo: np.ndarray, ahi: np.ndarray, vlo: np.ndarray, vhi: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Batched interval matrix-vector product (n, a, b) x (n, b)."""
    lo, hi = imatmul(alo, ahi, vlo[:, :, None], vhi[:, :, None])
    return lo[:, :, 0], hi[:, :, 0]

def point_matmul(alo: np.ndarray, ahi: np.ndarray, P: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Interval matrix (n, a, b) times point matrix (n, b, c)."""
    return imatmul(alo, ahi, P, P)


def inverse_enclosure(A: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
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
