r"""The target N of the (r, alpha) map: a proved trapping, contracting box around the rest point.

z* = (r*, 0) with r* the two-sensor rest radius (Newton on the map). In the real Jordan basis T of
Df(z*), N = {z : |T^-1 (z - z*)|_inf <= rho}. With B the bounding box of N,
q = sup_B ||T^-1 Df T||_inf < 1 and |T^-1 (f(z*) - z*)|_inf <= (1 - q) rho, both in interval
arithmetic, f maps N into itself and is a contraction there (mean-value theorem on the convex N,
then Banach). rho is found on a geometric grid in two passes (:func:`prove_target`: the coarse
grid walked down from the largest radius until one passes, then the fine grid above it narrowed to
the boundary between passing and failing radii; every box shape's checks of one step in one call,
each radius checked in parts, corners first, only as far as the search's outcome needs:
:class:`_Lazy`); :func:`certified_target` is the target as a certificate states it.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from . import _numpy_intervals as iv
from ._interval_map import imatmul, imatvec
from ._reduced_map import StepMap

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
        """The entry of a version-2 certificate: the claimed numbers (:func:`certified_target`)
        and the cover of N's bounding box on which q was bounded (its sub-box edges per axis, as
        :func:`_check_target` makes them)."""
        d = certified_target(self)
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
        """Whether each box (n, 2) lies in N, its alpha shifted by the multiple of 2 pi that brings
        its centre nearest alpha* (N may straddle alpha = +-pi)."""
        lo, hi = _near_alpha(lo, hi, float(self.z_star[1]))
        dlo, dhi = iv.down(lo - self.z_star), iv.up(hi - self.z_star)
        n = lo.shape[0]
        P = np.broadcast_to(self.T_inv, (n, 2, 2))
        wlo, whi = imatvec(P, P, dlo, dhi)
        with np.errstate(invalid="ignore"):
            return np.all((wlo >= -self.rho) & (whi <= self.rho), axis=1)


def _near_alpha(lo: np.ndarray, hi: np.ndarray, a0: float) -> tuple[np.ndarray, np.ndarray]:
    """Shift alpha intervals by the multiple m of 2 pi that brings their centre nearest ``a0``
    (outward rounded with an interval 2 pi). The map is 2 pi-periodic in alpha and its alpha' is
    not wrapped, so a box lies in N modulo 2 pi exactly when a shifted copy of it lies in N; only
    the copy nearest N's centre can."""
    with np.errstate(invalid="ignore"):
        m = np.round(np.nan_to_num(0.5 * (lo[:, 1] + hi[:, 1]) - a0) / (2 * math.pi))
    lo, hi = lo.copy(), hi.copy()
    s_lo = np.where(m >= 0, m * iv.TWO_PI_LO, m * iv.TWO_PI_HI)  # m * 2pi in [s_lo, s_hi]
    s_hi = np.where(m >= 0, m * iv.TWO_PI_HI, m * iv.TWO_PI_LO)
    shift = m != 0
    lo[:, 1] = np.where(shift, iv.down(lo[:, 1] - iv.up(s_hi)), lo[:, 1])
    hi[:, 1] = np.where(shift, iv.up(hi[:, 1] - iv.down(s_lo)), hi[:, 1])
    return lo, hi


def _t_enclosure(T_inv: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """An interval matrix containing the exact inverse of the float matrix T_inv (adj / det); of
    each matrix of a stack (..., 2, 2) alike."""
    T_inv = np.asarray(T_inv, float)
    a, b, c, d = (np.atleast_1d(T_inv[..., i, j]) for i in range(2) for j in range(2))
    det = iv.sub(iv.mul((a, a), (d, d)), iv.mul((b, b), (c, c)))
    inv = iv.recip(det)
    ent = [iv.mul((d, d), inv), iv.neg(iv.mul((b, b), inv)), iv.neg(iv.mul((c, c), inv)), iv.mul((a, a), inv)]
    lo = np.stack([e[0] for e in ent], axis=-1).reshape(T_inv.shape)
    hi = np.stack([e[1] for e in ent], axis=-1).reshape(T_inv.shape)
    return lo, hi


def _fixed_point(fmap: StepMap, params: np.ndarray, r0: float) -> float:
    """Newton on r -> r'(r, 0) - r (alpha = 0 is invariant: the rest heading faces the source).
    It stops once a step is below 1e-15 r or no longer shrinks (at round-off, where a slowly
    contracting map's g / g' is noise several times the float spacing of r)."""
    r = float(r0)
    prev = math.inf
    for _ in range(30):
        z = np.array([[r, 0.0]])
        g = fmap(z, params)[0, 0] - r
        dg = fmap.jac(z, params)[0, 0, 0] - 1.0
        if not np.isfinite(g) or dg == 0:
            break
        step = g / dg
        if abs(step) >= 0.5 * prev:
            break
        r -= step
        prev = abs(step)
        if abs(step) < 1e-15 * max(r, 1.0):
            break
    return r


#: Relative size below which a Newton step of the 2-D fixed point that does not halve the one
#: before it is taken for round-off (quadratic convergence halves every step well above it).
NEWTON_NOISE = 1e-9


def _fixed_point_2d(fmap: StepMap, params: np.ndarray, z0: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Newton on z -> f(z) - z in (r, alpha) (a policy's fixed point: alpha = 0 need not be
    invariant, and a circle about the source has alpha near +-pi/2): (z, Df(z)). It stops once a
    step is below 1e-15 |z|, or once a step below :data:`NEWTON_NOISE` |z| no longer halves (at
    round-off, where the steps are noise that walks z by a few float spacings: from a fixed point
    already known to round-off, such as the attractor's, after one step)."""
    z = np.array(z0, float)
    eye = np.eye(2)
    prev = math.inf
    for _ in range(30):
        Jz = fmap.jac(z[None], params)[0]
        g = fmap(z[None], params)[0] - z
        J = Jz - eye
        if not (np.all(np.isfinite(g)) and np.all(np.isfinite(J))) or abs(np.linalg.det(J)) < 1e-300:
            break
        step = np.linalg.solve(J, g)
        size = float(np.max(np.abs(step)))
        if size >= 0.5 * prev and size < NEWTON_NOISE * max(float(np.max(np.abs(z))), 1.0):
            return z, Jz
        z = z - step
        prev = size
        if size < 1e-15 * max(float(np.max(np.abs(z))), 1.0):
            break
    return z, fmap.jac(z[None], params)[0]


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


def _check_target(imap: Any, z_star: np.ndarray, T_inv: np.ndarray, rhos: np.ndarray, r_max: float,
                  cells: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """For each radius in ``rhos``: (proved, q, offset) for N(T_inv, rho), with q and the offset
    |T_inv (f(z*) - z*)|_inf in interval arithmetic (see the module doc). ``T_inv`` is one matrix
    (2, 2) for every radius or one per radius (m, 2, 2), so that boxes of several shapes are
    checked in one call of the engine. q is the largest bound over a :data:`TARGET_SPLIT`^2 cover
    of N's bounding box by sub-boxes; a box not inside the region is not evaluated (q = inf).

    ``cells``: None (every sub-box of the cover), or a mask (m, TARGET_SPLIT^2) of the sub-boxes
    to evaluate per radius (sub-box i * TARGET_SPLIT + j: the i-th interval of r, the j-th of
    alpha); then q is the largest bound over those (-inf over none). Each sub-box's bound is the
    same whichever others are evaluated with it, and "proved" is monotone in q, so a radius
    proved over the whole cover exactly when it is proved over each part of a partition of the
    cells (q: the largest of the parts' q)."""
    rhos = np.atleast_1d(np.asarray(rhos, float))
    nr = len(rhos)
    Ts = np.broadcast_to(np.asarray(T_inv, float), (nr, 2, 2))
    tlo, thi = _t_enclosure(Ts)  # (m, 2, 2)
    ext = iv.up(iv.up(np.maximum(np.abs(tlo), np.abs(thi)).sum(axis=2)) * rhos[:, None])  # (m, 2)
    blo, bhi = iv.down(z_star - ext), iv.up(z_star + ext)
    a0 = float(z_star[1])
    # N within a quarter turn of alpha* (it may straddle alpha = +-pi: the map's alpha' is a lift,
    # 2 pi-periodic in alpha, so N is tested in that lift and holds modulo 2 pi)
    inside = (blo[:, 0] > 0) & (bhi[:, 0] < r_max) & (blo[:, 1] > a0 - math.pi / 2) & (bhi[:, 1] < a0 + math.pi / 2)
    q = np.full(nr, np.inf)
    m = TARGET_SPLIT
    per = m * m
    sel = np.ones((nr, per), bool) if cells is None else np.asarray(cells, bool).reshape(nr, per)
    use = np.flatnonzero(inside)
    q[use] = -np.inf
    use = use[sel[use].any(axis=1)]
    if use.size:
        t = np.arange(m + 1) / m
        bl, bh = blo[use], bhi[use]
        er = bl[:, :1] + (bh[:, :1] - bl[:, :1]) * t  # (nu, m + 1)
        ea = bl[:, 1:] + (bh[:, 1:] - bl[:, 1:]) * t
        er[:, 0], er[:, -1], ea[:, 0], ea[:, -1] = bl[:, 0], bh[:, 0], bl[:, 1], bh[:, 1]
        row, cell = np.nonzero(sel[use])  # the evaluated sub-boxes: radius use[row], cell
        gi, gj = cell // m, cell % m
        lo = np.stack([er[row, gi], ea[row, gj]], axis=-1)
        hi = np.stack([er[row, gi + 1], ea[row, gj + 1]], axis=-1)
        _, _, jlo, jhi, cut = imap.image_jac(lo, hi)
        P = Ts[use][row]
        Tl, Th = tlo[use][row], thi[use][row]
        with np.errstate(invalid="ignore"):
            mlo, mhi = imatmul(*imatmul(P, P, jlo, jhi), Tl, Th)
            mag = np.maximum(np.abs(mlo), np.abs(mhi))
            qb = np.max(iv.up(iv.up(mag[:, :, 0] + mag[:, :, 1])), axis=1)
        qb = np.where(cut | ~np.isfinite(qb), np.inf, qb)
        qu = np.full(use.size, -np.inf)
        np.maximum.at(qu, row, qb)
        q[use] = qu
    flo, fhi, _ = imap.image(z_star[None, :], z_star[None, :])
    dlo, dhi = iv.down(flo - z_star), iv.up(fhi - z_star)
    wlo, whi = imatvec(Ts, Ts, np.broadcast_to(dlo, (nr, 2)), np.broadcast_to(dhi, (nr, 2)))
    off = np.max(np.maximum(np.abs(wlo), np.abs(whi)), axis=1)
    with np.errstate(invalid="ignore"):
        ok = inside & (q <= TARGET_Q_MAX) & (off <= iv.down(iv.down(1.0 - q) * rhos))
    return ok, q, off


#: Radii of the coarse grid checked per box shape and call while the search walks down from the
#: largest.
TARGET_CHUNK = 2
#: Radii of the fine grid checked per box shape and call while the search narrows the bracket.
TARGET_PROBES = 3


@dataclass
class _Search:
    """The radius search of one box shape (one aspect of T): the coarse grid walked down from the
    largest radius, :data:`TARGET_CHUNK` radii at a time, until one passes (``i``: its index, or
    0 when only the smallest passes); then the fine grid between ``grid[i]`` (passes) and
    ``grid[i + 1]`` (fails) narrowed by :data:`TARGET_PROBES` probes a call to two neighbours, the
    lower passing, the upper failing (``lo``, ``hi``)."""

    T_inv: np.ndarray
    grid: np.ndarray
    top: int = 0
    i: int = -1
    q: float = math.nan
    off: float = math.nan
    fine: np.ndarray | None = None
    lo: int = 0
    hi: int = 0
    done: bool = False

    def probes(self) -> np.ndarray:
        """Indices of the radii to check next (of ``grid`` before ``fine`` exists, else of ``fine``)."""
        if self.fine is None:
            return np.arange(max(1, self.top - TARGET_CHUNK), self.top)
        gap = self.hi - self.lo
        return np.unique(self.lo + np.maximum(1, (gap * np.arange(1, TARGET_PROBES + 1)) // (TARGET_PROBES + 1)))

    def radii(self, idx: np.ndarray) -> np.ndarray:
        return (self.grid if self.fine is None else self.fine)[idx]

    def update(self, idx: np.ndarray, ok: np.ndarray, q: np.ndarray) -> None:
        if self.fine is None:
            if ok.any():
                j = int(np.flatnonzero(ok)[-1])
                self.i, self.q = int(idx[j]), float(q[j])
            else:
                self.top = int(idx[0])
                if self.top > 1:
                    return
                self.i = 0
            if self.i + 1 >= len(self.grid):
                self.done = True
                return
            self.fine = np.geomspace(self.grid[self.i], self.grid[self.i + 1], TARGET_CANDIDATES)
            self.lo, self.hi = 0, TARGET_CANDIDATES - 1
        else:
            passed = idx[ok]
            if passed.size:
                j = int(np.flatnonzero(ok)[-1])
                self.lo, self.q = int(idx[j]), float(q[j])
            above = idx[(idx > self.lo) & ~ok]
            if above.size:
                self.hi = int(above.min())
        self.done = self.hi - self.lo <= 1

    @property
    def ceiling(self) -> float:
        """A bound of the radii this search can still find: on the coarse grid the first radius
        known to fail (the fine grid below it may still pass up to it), or the largest radius
        while none is known to fail; then the fine grid's radius below the first known to fail."""
        if self.fine is None:
            return float(self.grid[min(self.top, len(self.grid) - 1)])
        return float(self.fine[self.hi - 1])

    @property
    def rho(self) -> float:
        return float(self.grid[self.i] if self.fine is None else self.fine[self.lo])


def _first_cells() -> np.ndarray:
    """The sub-boxes of a radius's cover checked first (mask (TARGET_SPLIT^2,)): the four corners
    of N's bounding box, where the measured maps' Jacobian bounds are largest, so that a radius
    that fails mostly fails on them and its other sub-boxes are never evaluated."""
    m = TARGET_SPLIT
    first = np.zeros((m, m), bool)
    first[[0, 0, -1, -1], [0, -1, 0, -1]] = True
    return first.ravel()


@dataclass
class _Probe:
    """One radius of one box shape being checked part by part (:func:`_check_target`'s ``cells``):
    ``seen`` the sub-boxes evaluated so far, ``ok`` and ``q`` over them."""

    rho: float
    seen: np.ndarray
    ok: bool = True
    q: float = -math.inf

    @property
    def failed(self) -> bool:
        return not self.ok

    @property
    def passed(self) -> bool:
        return self.ok and bool(self.seen.all())

    def add(self, cells: np.ndarray, ok: bool, q: float) -> None:
        self.seen = self.seen | cells
        self.ok = self.ok and ok
        self.q = max(self.q, q)


@dataclass
class _Lazy:
    """One box shape's search (:class:`_Search`) with its round's probes checked lazily: a round's
    update depends only on its probes from the largest down to the first that passes (the
    largest passing probe, and those above it failing), so the corners of every probe are checked
    first (:func:`_first_cells`), then the rest of the largest probe not yet failed, until that
    prefix is known; the probes below it are never checked in full."""

    T_inv: np.ndarray
    search: _Search | None = None
    idx: np.ndarray | None = None
    probes: list[_Probe] | None = None
    smallest: _Probe | None = None
    checked_smallest: bool = False

    @property
    def on_smallest(self) -> bool:
        """Whether the search's radius is the coarse grid's smallest, not checked yet (the search
        starts there, and stays there until a larger radius passes)."""
        s = self.search
        return (s is not None and not self.checked_smallest and s.i <= 0
                and (s.fine is None or s.lo == 0))

    def start_round(self, per: int) -> None:
        assert self.search is not None
        self.idx = self.search.probes()
        self.probes = [_Probe(float(r), np.zeros(per, bool)) for r in self.search.radii(self.idx)]

    def resolve(self) -> bool:
        """Update the search if the round's outcome is known (True), else leave it (False)."""
        assert self.search is not None and self.probes is not None and self.idx is not None
        if any(not p.seen.any() for p in self.probes):
            return False
        k = len(self.probes)
        for j in range(k - 1, -1, -1):
            p = self.probes[j]
            if p.failed:
                continue
            if not p.passed:
                return False
            k = j
            break
        else:
            k = 0
        part = slice(k, len(self.probes))
        self.search.update(self.idx[part], np.array([p.ok for p in self.probes[part]]),
                           np.array([p.q for p in self.probes[part]]))
        return True

    def wants(self, first: np.ndarray) -> list[tuple[_Probe, np.ndarray]]:
        """The checks the round needs next: the first cells of every probe not yet started, else
        the other cells of the largest probe not yet failed."""
        assert self.probes is not None
        fresh = [(p, first) for p in self.probes if not p.seen.any()]
        if fresh:
            return fresh
        for p in reversed(self.probes):
            if not p.failed:
                return [(p, ~p.seen)]
        return []


def _defer_dominated(want: list[tuple[int, _Probe, np.ndarray]], shapes: list[_Lazy],
                     scale: list[float]) -> list[tuple[int, _Probe, np.ndarray]]:
    """``want`` without the full checks (the cells after the corners) of a shape whose largest open
    radius gives a smaller box than another shape's radius checked in full in the same call: if
    that one passes, the shape stops and its check is not needed; if not, it is made in the next
    call. The shape with the largest open box is never deferred, so the search goes on."""
    full = {a: scale[a] * p.rho**2 for a, p, _ in want if p.seen.any() and p is not shapes[a].smallest}
    if len(full) < 2:
        return want
    keep = []
    for a, p, c in want:
        s = shapes[a].search
        if a in full and s is not None and any(scale[a] * s.ceiling**2 < v for b, v in full.items() if b != a):
            continue
        keep.append((a, p, c))
    return keep


def _search_radii(imap: Any, z: np.ndarray, T_invs: list[np.ndarray], top: float,
                  r_max: float) -> list[tuple[float, float, float] | None]:
    """For each box shape T_inv: (rho, q, offset) of the radius the search finds (:class:`_Search`:
    the largest radius of the coarse grid geomspace(1e-4, ``top``) that passes, then the boundary
    between passing and failing radii of the fine grid above it), or None when no radius passes.
    Every check any shape needs next is made in one call; a round's probes are checked lazily
    (:class:`_Lazy`: the same outcome as checking each in full, with fewer sub-boxes). The
    smallest radius is checked only when the search ends on it (no larger radius passed): where
    the checks pass below a boundary radius and fail above it, the outcome of checking it first."""
    grid = np.geomspace(1e-4, top, TARGET_CANDIDATES)
    per = TARGET_SPLIT * TARGET_SPLIT
    first = _first_cells()
    shapes = [_Lazy(np.asarray(T, float), _Search(np.asarray(T, float), grid, top=len(grid), i=0)) for T in T_invs]
    want: list[tuple[int, _Probe, np.ndarray]] = []
    for a, sh in enumerate(shapes):
        sh.start_round(per)
        want += [(a, p, c) for p, c in sh.wants(first)]
    offs: dict[int, float] = {}
    # a shape whose largest radius still open gives a smaller box than one that passed for
    # another shape cannot be the largest: its search stops (the choice is unchanged)
    scale = [abs(float(np.linalg.det(0.5 * np.add(*_t_enclosure(T))))) for T in T_invs]
    while want:
        # every check adds sub-boxes not yet evaluated, so the search ends
        assert all((c & ~p.seen).any() for _, p, c in want)
        Ts = np.stack([shapes[a].T_inv for a, _, _ in want])
        ok, q, off = _check_target(imap, z, Ts, np.array([p.rho for _, p, _ in want]), r_max,
                                   np.stack([c for _, _, c in want]))
        for j, (a, p, c) in enumerate(want):
            p.add(c, bool(ok[j]), float(q[j]))
            offs.setdefault(a, float(off[j]))
        for sh in shapes:
            while sh.search is not None and not sh.search.done and sh.resolve() and not sh.search.done:
                sh.start_round(per)
        best = max((scale[a] * sh.search.rho**2 for a, sh in enumerate(shapes)
                    if sh.search is not None and not sh.on_smallest), default=0.0)
        want = []
        for a, sh in enumerate(shapes):
            s = sh.search
            if s is None:
                continue
            if not s.done and scale[a] * s.ceiling**2 < best:
                s.done = True
            if not s.done:
                want += [(a, p, c) for p, c in sh.wants(first)]
            elif sh.on_smallest:  # the search ends on the smallest radius: check it in full
                if sh.smallest is None:
                    sh.smallest = _Probe(float(grid[0]), np.zeros(per, bool))
                if sh.smallest.failed:
                    sh.search = None
                elif sh.smallest.passed:
                    s.q = sh.smallest.q
                    sh.checked_smallest = True
                else:
                    want.append((a, sh.smallest, ~sh.smallest.seen))
        want = _defer_dominated(want, shapes, scale)
    return [None if sh.search is None else (sh.search.rho, sh.search.q, offs[a]) for a, sh in enumerate(shapes)]


def prove_target(imap: Any, r_star: Any, r_max: float) -> tuple[Target | None, str]:
    """The largest proved N around the rest fixed point over the box shapes of
    :data:`TARGET_ASPECTS`, or (None, reason). ``r_star``: the rest radius (the fixed point
    (r*, 0) of vehicle 3a, alpha = 0 invariant), or a point (r, alpha) near a fixed point of any
    other map (a policy's rest pose or circle), refined by Newton in both coordinates."""
    fmap = imap.fmap
    J: np.ndarray | None = None  # Df(z*), where Newton has it
    if np.ndim(r_star) == 0:
        r = _fixed_point(fmap, imap.params, float(r_star))
        if not (np.isfinite(r) and 0 < r < r_max):
            return None, f"Newton on the map did not find the rest fixed point near r = {float(r_star):.6g}"
        z = np.array([r, 0.0])
    else:
        z0 = np.asarray(r_star, float)
        z, J = _fixed_point_2d(fmap, imap.params, z0)
        moved = np.array([z[0] - z0[0], math.remainder(z[1] - z0[1], 2 * math.pi)]) if np.all(np.isfinite(z)) \
            else np.full(2, np.inf)
        wrapped = math.remainder(z[1], 2 * math.pi) if math.isfinite(z[1]) else z[1]
        if wrapped != z[1]:  # (remainder is exact: only a turn off alpha's range changes it)
            z[1], J = wrapped, None
        if not (np.all(np.isfinite(z)) and 0 < z[0] < r_max and np.max(np.abs(moved)) < 0.05 * max(1.0, z0[0])):
            return None, f"Newton on the map did not find the fixed point near (r, alpha) = ({z0[0]:.6g}, {z0[1]:.6g})"
        r = float(z[0])
    if J is None:
        J = fmap.jac(z[None], imap.params)[0]
    T0, ev = _jordan_basis(J)
    if max(abs(e) for e in ev) >= 1:
        return None, (f"the rest fixed point r* = {r:.6g} is not attracting for the map: eigenvalues "
                      f"{', '.join(f'{e:.4g}' for e in ev)}")
    T_invs = [np.linalg.inv(T0 * np.array([1.0, aspect])) for aspect in TARGET_ASPECTS]
    best: Target | None = None
    best_area = 0.0
    for T_inv, found in zip(T_invs, _search_radii(imap, z, T_invs, r, r_max)):
        if found is None:
            continue
        rho, qq, off = found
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


def certified_target(target: Target) -> dict:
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


# --------------------------------------------------------------------------- the k-step target
#: Steps k tried for the k-step target (f^k contracting on a larger box than f).
KSTEP_STEPS = (4, 8)
#: Radii tried for the k-step target, as multiples of the one-step target's rho (geometric).
KSTEP_GROWTH = 2.0
KSTEP_CANDIDATES = 8
#: Sub-boxes per side of the k-step target's bounding box over which q_k is bounded.
KSTEP_SPLIT = 32


@dataclass(frozen=True)
class KStepTarget:
    r"""A box N_k = {|T_inv (z - z*)|_inf <= rho} around the one-step target ``inner`` (same z*,
    same T_inv, rho >= inner.rho) on which G = f^k is proved contracting and trapping:
    sup over N_k of ||T_inv DG T||_inf <= q < 1 (DG(xi) = Df(f^{k-1} xi) ... Df(xi), each factor
    enclosed by the interval Jacobian of an interval enclosure of f^i over a sub-box of a cover of
    N_k's bounding box), |T_inv (G(z*) - z*)|_inf <= (1 - q) rho, and every f^i(N_k), i < k, inside
    D away from atan2's branch cut. Then G(N_k) is inside N_k and G contracts it to one fixed point,
    which is f's fixed point in ``inner`` (that one is a fixed point of G in N_k); so every orbit
    from N_k stays in D and converges to the rest pose (f^(jk + i)(z) = f^i(G^j(z)) -> z*)."""

    inner: Target
    rho: float
    steps: int
    q: float
    offset: float

    @property
    def box(self) -> Target:
        return Target(self.inner.z_star, self.inner.T, self.inner.T_inv, self.rho, self.q, self.offset,
                      self.inner.eigenvalues)

    @property
    def z_star(self) -> np.ndarray:
        return self.inner.z_star

    @property
    def T_inv(self) -> np.ndarray:
        return self.inner.T_inv

    @property
    def eigenvalues(self) -> tuple:
        return self.inner.eigenvalues

    def contains(self, lo: np.ndarray, hi: np.ndarray) -> np.ndarray:
        return self.box.contains(lo, hi)

    def bounding_box(self) -> tuple[np.ndarray, np.ndarray]:
        return self.box.bounding_box()

    def c_spec(self) -> tuple[int, np.ndarray]:
        return self.box.c_spec()

    def to_dict(self) -> dict:
        return {"kind": "k-step-trapping-norm-box", "steps": int(self.steps), "rho": float(self.rho),
                "q": float(self.q), "offset": float(self.offset), "inner": self.inner.to_dict()}

    def certificate_entry(self) -> dict:
        """The entry of a version-2 certificate: the inner target's entry, and k, rho, the claimed
        q_k (halfway between the proved bound and 1 where the offset bound holds for it, as for
        the inner target) and the cover of N_k's bounding box on which q_k was bounded."""
        blo, bhi = self.bounding_box()
        t = np.arange(KSTEP_SPLIT + 1) / KSTEP_SPLIT
        edges = []
        for a in range(2):
            e = blo[a] + (bhi[a] - blo[a]) * t
            e[0], e[-1] = blo[a], bhi[a]
            edges.append([float(v) for v in e])
        d = {"kind": "k-step-trapping-norm-box", "steps": int(self.steps), "rho": float(self.rho),
             "q": float(self.q), "offset": float(self.offset), "cover": {"edges": edges},
             "inner": self.inner.certificate_entry()}
        q_cert = float(iv.up(np.array([0.5 * (1.0 + self.q)]))[0])
        if q_cert < 1.0 and self.offset <= float(iv.down(np.array([(1.0 - q_cert) * self.rho]))[0]):
            d["q_proved"], d["q"] = d["q"], q_cert
        return d


def _check_kstep(imap: Any, inner: Target, k: int, rhos: np.ndarray, r_max: float
                 ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """For each radius in ``rhos``: (proved, q_k, offset) of the k-step box (:class:`KStepTarget`)
    on a :data:`KSTEP_SPLIT`^2 cover of its bounding box."""
    z_star, T_inv = inner.z_star, inner.T_inv
    rhos = np.atleast_1d(np.asarray(rhos, float))
    tlo, thi = _t_enclosure(T_inv)
    ext = iv.up(iv.up(np.maximum(np.abs(tlo), np.abs(thi)).sum(axis=1))[None, :] * rhos[:, None])
    blo, bhi = iv.down(z_star - ext), iv.up(z_star + ext)
    inside = (blo[:, 0] > 0) & (bhi[:, 0] < r_max) & (blo[:, 1] > -math.pi / 2) & (bhi[:, 1] < math.pi / 2)
    m = KSTEP_SPLIT
    t = np.arange(m + 1) / m
    er = blo[:, :1] + (bhi[:, :1] - blo[:, :1]) * t
    ea = blo[:, 1:] + (bhi[:, 1:] - blo[:, 1:]) * t
    er[:, 0], er[:, -1], ea[:, 0], ea[:, -1] = blo[:, 0], bhi[:, 0], blo[:, 1], bhi[:, 1]
    gi2, gj2 = np.meshgrid(np.arange(m), np.arange(m), indexing="ij")
    gi, gj = gi2.ravel(), gj2.ravel()
    lo = np.stack([er[:, gi], ea[:, gj]], axis=-1).reshape(-1, 2)
    hi = np.stack([er[:, gi + 1], ea[:, gj + 1]], axis=-1).reshape(-1, 2)
    n = lo.shape[0]
    P = np.broadcast_to(T_inv, (n, 2, 2))
    Tl, Th = np.broadcast_to(tlo, (n, 2, 2)), np.broadcast_to(thi, (n, 2, 2))
    bad = np.zeros(n, bool)
    Mlo = Mhi = None
    with np.errstate(invalid="ignore", over="ignore"):
        for i in range(k):
            ilo, ihi, jlo, jhi, cut = imap.image_jac(lo, hi)
            Blo, Bhi = imatmul(*imatmul(P, P, jlo, jhi), Tl, Th)
            Mlo, Mhi = (Blo, Bhi) if Mlo is None or Mhi is None else imatmul(Blo, Bhi, Mlo, Mhi)
            bad |= cut | ~np.all(np.isfinite(jlo) & np.isfinite(jhi), axis=(1, 2))
            if i < k - 1:  # f^(i+1)(sub-box): inside D, away from the angle's branch
                bad |= ~(np.all(np.isfinite(ilo) & np.isfinite(ihi), axis=1) & (ihi[:, 0] <= r_max)
                         & (ilo[:, 1] > -math.pi) & (ihi[:, 1] < math.pi))
                lo, hi = ilo, ihi
        assert Mlo is not None and Mhi is not None
        mag = np.maximum(np.abs(Mlo), np.abs(Mhi))
        qb = np.max(iv.up(iv.up(mag[:, :, 0] + mag[:, :, 1])), axis=1)
    qb = np.where(bad | ~np.isfinite(qb), np.inf, qb).reshape(len(rhos), -1)
    q = np.max(qb, axis=1)
    plo, phi = z_star[None, :].copy(), z_star[None, :].copy()
    for _ in range(k):
        plo, phi, _ = imap.image(plo, phi)
    dlo, dhi = iv.down(plo - z_star), iv.up(phi - z_star)
    wlo, whi = imatvec(T_inv[None], T_inv[None], dlo, dhi)
    off = float(np.max(np.maximum(np.abs(wlo), np.abs(whi))))
    ok = inside & (q <= TARGET_Q_MAX) & (off <= iv.down(iv.down(1.0 - q) * rhos)) & (rhos >= inner.rho)
    return ok, q, np.full(len(rhos), off)


def prove_kstep_target(imap: Any, inner: Target, r_max: float,
                       steps: tuple[int, ...] = KSTEP_STEPS) -> KStepTarget | None:
    """The largest k-step box (:class:`KStepTarget`) around ``inner`` over k in ``steps`` and
    radii ``inner.rho`` x a geometric grid up to :data:`KSTEP_GROWTH`, or None when none is
    larger than ``inner``."""
    best: KStepTarget | None = None
    grid = inner.rho * np.geomspace(1.0, KSTEP_GROWTH, KSTEP_CANDIDATES)[1:]
    for k in steps:
        ok, q, off = _check_kstep(imap, inner, k, grid, r_max)
        if not ok.any():
            continue
        i = int(np.flatnonzero(ok)[-1])
        rho, qq, oo = grid[i], q[i], off[i]
        if i + 1 < len(grid):  # one finer pass between the last radius that passed and the next
            fine = np.geomspace(grid[i], grid[i + 1], 5)[1:-1]
            ok2, q2, off2 = _check_kstep(imap, inner, k, fine, r_max)
            if ok2.any():
                j = int(np.flatnonzero(ok2)[-1])
                rho, qq, oo = fine[j], q2[j], off2[j]
        if best is None or rho > best.rho:
            best = KStepTarget(inner, float(rho), int(k), float(qq), float(oo))
    return best
