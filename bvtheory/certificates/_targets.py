r"""The target of a version-2 certificate, re-proved by the checker.

**trapping-norm-box** (the (r, alpha) map): N = {z : |A (z - z*)|_inf <= rho}, A = ``T_inv``. With
M(z, z') = \int_0^1 Df(z' + t (z - z')) dt, f(z) - f(z') = M (z - z') exactly (the integral form of
the mean-value theorem on the convex N), and M lies in the convex hull of the point Jacobians on
the segment; the operator norm is convex, so for z, z' in N

.. math:: |A (f(z) - f(z'))|_\infty \le q\, |A (z - z')|_\infty, \quad
          q = \sup_{\xi \in N} \|A\, Df(\xi)\, A^{-1}\|_\infty,

and q is bounded by the largest bound over the certificate's ``cover`` (a grid of sub-boxes that
must cover N's bounding box; each sub-box's bound is ||A [Df(sub-box)] [A^-1]||_inf from the
checker's interval Jacobian and an arb enclosure of the exact inverse of the float A; a sub-box
whose bound exceeds the claimed q is bisected, up to :data:`TARGET_DEPTH` halvings within
:data:`TARGET_BUDGET` evaluations). With q < 1 and |A (f(z*) - z*)|_inf <= (1 - q) rho, f maps N
into N and contracts it (Banach): every orbit in N converges to its one fixed point. The map's
alpha' is a lift (not wrapped) and f(r, alpha + 2 pi) = f(r, alpha) + (0, 2 pi), so all of this
holds in the lift of alpha and, shifted by any multiple of 2 pi, modulo 2 pi: N may straddle the
seam alpha = +-pi (a rest pose facing away from the source), and a box lies in N when its copy
shifted by the multiple of 2 pi nearest z* does. N's bounding box must lie in 0 < r <= r_max and
span less than 2 pi in alpha (one copy of N per turn).

**k-step-trapping-norm-box** (the (r, alpha) map): a trapping-norm-box ``inner`` (re-proved as
above) and a larger box N_k = {|A (z - z*)|_inf <= rho} with the inner box's z* and A on which
G = f^k contracts: G(z) - G(z') = M (z - z') with M in the convex hull of DG on the segment, and
DG(xi) = Df(f^{k-1} xi) ... Df(xi) lies in the product of the interval Jacobians over the
checker's own interval enclosures E_i of f^i on each sub-box of the cover, so
q_k = sup ||A DG A^-1||_inf is bounded by the product (A [Df(E_{k-1})] A^-1) ... (A [Df(E_0)] A^-1)'s
norm; with q_k < 1, |A (G(z*) - z*)|_inf <= (1 - q_k) rho and every E_i (i < k) inside D, G maps N_k
into N_k and contracts it to one fixed point, which is f's fixed point in the inner box (it is fixed
by G too): every orbit from N_k stays in D and converges to it.

**reduced-trapping-norm-box** (the pose map of a radial stimulus): the poses whose (r, alpha)
lies in the 2-D box above, re-proved on the (r, alpha) map; a pose box lies in it when the
checker's enclosure of its (r, alpha) does.

**rest-curve-pieces** (the pose map of any stimulus): the pieces of ``docs/proofs.md`` ("The
target around a rest curve"), re-proved by :func:`bvtheory.certificates._pose_target_checker.verify_pose_target`
(the independent checker of that target) with its containment test.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from typing import Any

import numpy as np

from . import _balls as B

#: Adaptive refinement of the cover where a sub-box's bound exceeds the claimed q.
TARGET_DEPTH = 8
TARGET_BUDGET = 50_000
#: Most edges per axis of a target's cover.
MAX_COVER = 1024
#: 2 float(pi), just below 2 pi: a one-step target's alpha extent must be below it.
TWO_PI_BELOW = 6.283185307179586

Contains = Callable[[np.ndarray, np.ndarray], np.ndarray]


def _dn(x: Any) -> Any:
    return np.nextafter(x, -np.inf)


def _up(x: Any) -> Any:
    return np.nextafter(x, np.inf)


def _fail(chk: Any, why: str) -> None:
    chk.fails.fail("target", why)


def _vec(t: dict, key: str, n: int) -> np.ndarray | None:
    v = t.get(key)
    if not (isinstance(v, list) and len(v) == n and all(isinstance(x, (int, float)) and not isinstance(x, bool)
                                                        and math.isfinite(x) for x in v)):
        return None
    return np.array(v, float)


def _mat(t: dict, key: str, n: int) -> np.ndarray | None:
    v = t.get(key)
    if not (isinstance(v, list) and len(v) == n):
        return None
    rows = [_vec({"r": r}, "r", n) for r in v]
    return None if any(r is None for r in rows) else np.array(rows)


def _num(t: dict, key: str) -> float | None:
    v = t.get(key)
    if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v):
        return None
    return float(v)


def arb_inverse(A: np.ndarray) -> list[list[Any]] | None:
    from ._step_claims import inverse

    return inverse(A)


def jacobians(chk: Any, lo: np.ndarray, hi: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Interval Jacobians (n, d, d) of boxes (both forms met) and a mask of the boxes where the lift
    was the whole circle (no Jacobian there)."""
    d = chk.dim
    if chk.cmap is not None:
        olo, ohi, flags = chk.cmap.eval("ivj", lo, hi)
        w = d + d * d
        jlo = np.maximum(olo[:, d:w], olo[:, w + d:])
        jhi = np.minimum(ohi[:, d:w], ohi[:, w + d:])
        return jlo.reshape(-1, d, d), jhi.reshape(-1, d, d), (flags & 1).astype(bool)
    n = lo.shape[0]
    jlo, jhi = np.empty((n, d, d)), np.empty((n, d, d))
    whole = np.zeros(n, bool)
    for i in range(n):
        _, J, ctx = chk.pmap.image_jac(chk.pmap.box(lo[i], hi[i]))
        whole[i] = ctx.whole
        for a in range(d):
            for b in range(d):
                jlo[i, a, b], jhi[i, a, b] = B.down(J[a][b].lower()), B.up(J[a][b].upper())
    return jlo, jhi, whole


def point_image(chk: Any, z: np.ndarray) -> list[Any]:
    """f(z) at a point as arb balls (the plain form)."""
    arb = B.flint().arb
    if chk.cmap is not None:
        olo, ohi, _ = chk.cmap.eval("plain", z[None], z[None])
        return [arb.union(arb(float(a)), arb(float(b))) for a, b in zip(olo[0], ohi[0])]
    v, _ = chk.pmap.image(chk.pmap.point(z))
    return v


def _imul(alo: np.ndarray, ahi: np.ndarray, blo: np.ndarray, bhi: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Interval products, elementwise, outward rounded (IEEE products are correctly rounded; each
    bound moves one ulp out)."""
    with np.errstate(invalid="ignore", over="ignore"):
        p = np.stack([alo * blo, alo * bhi, ahi * blo, ahi * bhi])
        lo, hi = _dn(p.min(axis=0)), _up(p.max(axis=0))
        bad = np.isnan(p).any(axis=0)
    return np.where(bad, -np.inf, lo), np.where(bad, np.inf, hi)


def _imatmul(alo: np.ndarray, ahi: np.ndarray, blo: np.ndarray, bhi: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Batched interval matrix products (n, a, b) x (n, b, c), outward rounded."""
    n, na, nb = alo.shape
    nc = blo.shape[2]
    lo, hi = np.zeros((n, na, nc)), np.zeros((n, na, nc))
    for i in range(na):
        for j in range(nc):
            sl, sh = np.zeros(n), np.zeros(n)
            for k in range(nb):
                pl, ph = _imul(alo[:, i, k], ahi[:, i, k], blo[:, k, j], bhi[:, k, j])
                sl, sh = _dn(sl + pl), _up(sh + ph)
            lo[:, i, j], hi[:, i, j] = sl, sh
    return lo, hi


def norm_bounds(A: np.ndarray, Ai: list[list[Any]], jlo: np.ndarray, jhi: np.ndarray, whole: np.ndarray) -> np.ndarray:
    """Upper bounds of ||A J A^-1||_inf over interval Jacobians J (n, d, d), A a float matrix and
    A^-1 its exact inverse enclosed by ``Ai`` (arb): vectorised interval arithmetic, outward rounded."""
    n, d, _ = jlo.shape
    ailo = np.array([[B.down(Ai[i][j].lower()) for j in range(d)] for i in range(d)])
    aihi = np.array([[B.up(Ai[i][j].upper()) for j in range(d)] for i in range(d)])
    Ab = np.broadcast_to(A, (n, d, d))
    aj = _imatmul(Ab, Ab, jlo, jhi)
    glo, ghi = _imatmul(*aj, np.broadcast_to(ailo, (n, d, d)), np.broadcast_to(aihi, (n, d, d)))
    mag = np.maximum(np.abs(glo), np.abs(ghi))
    rows = np.zeros((n, d))
    for j in range(d):
        rows = _up(rows + mag[:, :, j])
    out = rows.max(axis=1)
    bad = whole | ~np.all(np.isfinite(jlo) & np.isfinite(jhi), axis=(1, 2)) | ~np.isfinite(out)
    return np.where(bad, np.inf, out)


def _box_contains(A: np.ndarray, zs: np.ndarray, rho: float, p: int) -> Contains:
    """Vectorised, outward-rounded test that boxes lie in {|A (z - z*)|_inf <= rho}, the angle
    (coordinate p) shifted by the multiple of 2 pi that brings the box's centre nearest z*'s."""
    two_lo, two_hi = 6.283185307179586, 6.283185307179587     # 2 float(pi) < 2 pi < its successor

    def contains(lo: np.ndarray, hi: np.ndarray) -> np.ndarray:
        lo, hi = np.array(lo, float, copy=True), np.array(hi, float, copy=True)
        with np.errstate(invalid="ignore", over="ignore"):
            m = np.round(np.nan_to_num(0.5 * (lo[:, p] + hi[:, p]) - zs[p]) / (2 * math.pi))
            s_lo = np.where(m >= 0, _dn(m * two_lo), _dn(m * two_hi))
            s_hi = np.where(m >= 0, _up(m * two_hi), _up(m * two_lo))
            lo[:, p] = np.where(m != 0, _dn(lo[:, p] - s_hi), lo[:, p])
            hi[:, p] = np.where(m != 0, _up(hi[:, p] - s_lo), hi[:, p])
            dlo, dhi = _dn(lo - zs), _up(hi - zs)
            ok = np.all(np.isfinite(dlo) & np.isfinite(dhi), axis=1)
            for i in range(A.shape[0]):
                ulo = np.zeros(lo.shape[0])
                uhi = np.zeros(lo.shape[0])
                for j in range(A.shape[1]):
                    a = A[i, j]
                    plo = _dn(np.where(a >= 0, a * dlo[:, j], a * dhi[:, j]))
                    phi = _up(np.where(a >= 0, a * dhi[:, j], a * dlo[:, j]))
                    ulo, uhi = _dn(ulo + plo), _up(uhi + phi)
                ok &= (ulo >= -rho) & (uhi <= rho)
        return ok

    return contains


def _cover(chk: Any, t: dict, blo: np.ndarray, bhi: np.ndarray, default_cover: int | None
           ) -> tuple[np.ndarray, np.ndarray, list[np.ndarray]] | None:
    """The sub-boxes (lo, hi) of a target's ``cover`` and its edges per axis, checked to cover the
    bounding box [blo, bhi]; None (after recording the failure) otherwise."""
    d = blo.size
    cover = t.get("cover")
    if cover is None and default_cover is not None:
        cover = {"edges": [np.linspace(blo[i], bhi[i], default_cover + 1).tolist() for i in range(d)]}
    edges = cover.get("edges") if isinstance(cover, dict) and set(cover) == {"edges"} else None
    if not (isinstance(edges, list) and len(edges) == d):
        _fail(chk, "target `cover` must be {\"edges\": [r edges, alpha edges]}")
        return None
    ev = []
    for i, e in enumerate(edges):
        arr = _vec({"e": e}, "e", len(e)) if isinstance(e, list) and 2 <= len(e) <= MAX_COVER else None
        if arr is None or not np.all(np.diff(arr) > 0):
            _fail(chk, f"target cover edges of axis {i} must be 2 to {MAX_COVER} increasing numbers")
            return None
        if not (arr[0] <= blo[i] and arr[-1] >= bhi[i]):
            _fail(chk, f"the target's cover [{arr[0]!r}, {arr[-1]!r}] on axis {i} does not cover N's bounding box "
                       f"[{blo[i]!r}, {bhi[i]!r}]")
            return None
        ev.append(arr)
    gi, gj = np.meshgrid(np.arange(ev[0].size - 1), np.arange(ev[1].size - 1), indexing="ij")
    lo = np.column_stack([ev[0][gi.ravel()], ev[1][gj.ravel()]])
    hi = np.column_stack([ev[0][gi.ravel() + 1], ev[1][gj.ravel() + 1]])
    return lo, hi, ev


def _refined_bound(bound: Any, lo: np.ndarray, hi: np.ndarray, q: float, cost: int,
                   budget: int) -> tuple[float, int]:
    """(the largest bound over the cover, evaluations): ``bound(lo, hi)`` per box; a box whose bound
    exceeds ``q`` is bisected (up to :data:`TARGET_DEPTH` halvings, while ``cost`` evaluations per box
    stay within ``budget``) and bounded again."""
    depth = np.zeros(lo.shape[0], np.int64)
    done: list[float] = []
    evals = 0
    while lo.shape[0]:
        nb = bound(lo, hi)
        evals += lo.shape[0] * cost
        split = (nb > q) & (depth < TARGET_DEPTH) & (evals + 4 * cost * lo.shape[0] <= budget)
        done.extend(nb[~split].tolist())
        lo, hi, depth = lo[split], hi[split], depth[split]
        if lo.shape[0]:
            lo, hi = _bisect(lo, hi)
            depth = np.tile(depth + 1, 4)
    return max(done), evals


def _bisect(lo: np.ndarray, hi: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The four halves of each box (n, 2)."""
    mid = 0.5 * (lo + hi)
    nlo, nhi = [], []
    for sr in (0, 1):
        for sa in (0, 1):
            nlo.append(np.column_stack([mid[:, 0] if sr else lo[:, 0], mid[:, 1] if sa else lo[:, 1]]))
            nhi.append(np.column_stack([hi[:, 0] if sr else mid[:, 0], hi[:, 1] if sa else mid[:, 1]]))
    return np.concatenate(nlo), np.concatenate(nhi)


def images_jacobians(chk: Any, lo: np.ndarray, hi: np.ndarray
                     ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Interval images (n, d) and Jacobians (n, d, d) of boxes (both forms met; a NaN bound makes
    the box unknown) and a mask of the boxes whose angle lift was the whole circle."""
    d = chk.dim
    if chk.cmap is not None:
        olo, ohi, flags = chk.cmap.eval("ivj", lo, hi)
        w = d + d * d
        ilo, ihi = np.maximum(olo[:, :d], olo[:, w:w + d]), np.minimum(ohi[:, :d], ohi[:, w:w + d])
        jlo = np.maximum(olo[:, d:w], olo[:, w + d:])
        jhi = np.minimum(ohi[:, d:w], ohi[:, w + d:])
        return ilo, ihi, jlo.reshape(-1, d, d), jhi.reshape(-1, d, d), (flags & 1).astype(bool)
    n = lo.shape[0]
    ilo, ihi = np.empty((n, d)), np.empty((n, d))
    jlo, jhi = np.empty((n, d, d)), np.empty((n, d, d))
    whole = np.zeros(n, bool)
    for i in range(n):
        v, J, ctx = chk.pmap.image_jac(chk.pmap.box(lo[i], hi[i]))
        whole[i] = ctx.whole
        for a in range(d):
            ilo[i, a], ihi[i, a] = B.down(v[a].lower()), B.up(v[a].upper())
            for b in range(d):
                jlo[i, a, b], jhi[i, a, b] = B.down(J[a][b].lower()), B.up(J[a][b].upper())
    return ilo, ihi, jlo, jhi, whole


def kstep_norm_bounds(chk: Any, A: np.ndarray, Ai: list[list[Any]], lo: np.ndarray, hi: np.ndarray, k: int,
                      r_max: float) -> np.ndarray:
    """Upper bounds, per box X (n, 2), of ||A DG A^-1||_inf over X for G = f^k: the product
    (A [Df(E_{k-1})] A^-1) ... (A [Df(E_0)] A^-1) with E_0 = X and E_i the checker's interval image
    of E_{i-1}; inf where some E_i (i < k) may leave D, reach alpha = +-pi, or lose its lift."""
    n, d = lo.shape
    ailo = np.array([[B.down(Ai[i][j].lower()) for j in range(d)] for i in range(d)])
    aihi = np.array([[B.up(Ai[i][j].upper()) for j in range(d)] for i in range(d)])
    Ab = np.broadcast_to(A, (n, d, d))
    Il, Ih = np.broadcast_to(ailo, (n, d, d)), np.broadcast_to(aihi, (n, d, d))
    bad = np.zeros(n, bool)
    Mlo = Mhi = None
    with np.errstate(invalid="ignore", over="ignore"):
        for i in range(k):
            ilo, ihi, jlo, jhi, whole = images_jacobians(chk, lo, hi)
            Blo, Bhi = _imatmul(*_imatmul(Ab, Ab, jlo, jhi), Il, Ih)
            Mlo, Mhi = (Blo, Bhi) if Mlo is None or Mhi is None else _imatmul(Blo, Bhi, Mlo, Mhi)
            bad |= whole | ~np.all(np.isfinite(jlo) & np.isfinite(jhi), axis=(1, 2))
            if i < k - 1:
                bad |= ~(np.all(np.isfinite(ilo) & np.isfinite(ihi), axis=1) & (ihi[:, 0] <= r_max)
                         & (ilo[:, 1] > -math.pi) & (ihi[:, 1] < math.pi))
                lo, hi = ilo, ihi
        assert Mlo is not None and Mhi is not None
        mag = np.maximum(np.abs(Mlo), np.abs(Mhi))
        rows = np.zeros((n, d))
        for j in range(d):
            rows = _up(rows + mag[:, :, j])
        out = rows.max(axis=1)
    return np.where(bad | ~np.isfinite(out), np.inf, out)


#: Most Euler steps k of a k-step target, and most box-steps its adaptive cover may evaluate.
KSTEP_MAX = 64
KSTEP_BUDGET = 400_000


def kstep_box(chk: Any, t: dict, r_max: float) -> tuple[dict, Contains | None]:
    """Re-prove a k-step-trapping-norm-box target (docs/certificates.md): its ``inner``
    trapping-norm-box (:func:`trapping_box`), and for G = f^k on N = {|A (z - z*)|_inf <= rho}
    (the inner box's z* and A, rho >= the inner rho): sup over N of ||A DG A^-1||_inf <= q < 1 on
    the certificate's cover (bisected where a sub-box's bound exceeds q), f^i(N) inside D for
    i < k, and |A (G(z*) - z*)|_inf <= (1 - q) rho."""
    arb = B.flint().arb
    d = 2
    out: dict[str, Any] = {"kind": "k-step-trapping-norm-box"}
    inner = t.get("inner")
    if not isinstance(inner, dict):
        _fail(chk, "a k-step target's `inner` must be a trapping-norm-box target")
        return out, None
    out["inner"], inner_ok = trapping_box(chk, inner, r_max)
    k = t.get("steps")
    rho, q = _num(t, "rho"), _num(t, "q")
    out.update({"steps": k, "rho": rho, "q": q})
    if inner_ok is None:
        return out, None
    if isinstance(k, bool) or not isinstance(k, int) or not 1 <= k <= KSTEP_MAX:
        _fail(chk, f"target `steps` must be an integer in [1, {KSTEP_MAX}], got {k!r}")
        return out, None
    if rho is None or q is None or _num(t, "offset") is None:
        _fail(chk, "target `rho`, `q` and `offset` must be numbers")
        return out, None
    zs, A, rho1 = _vec(inner, "z_star", d), _mat(inner, "T_inv", d), _num(inner, "rho")
    assert zs is not None and A is not None and rho1 is not None   # the inner target was confirmed
    if not rho >= rho1:
        _fail(chk, f"target rho = {rho!r} must be at least the inner target's rho = {rho1!r}")
        return out, None
    if not 0 <= q < 1:
        _fail(chk, f"target q = {q!r} must lie in [0, 1): no contraction")
        return out, None
    with B.flint().ctx.workprec(B.PRECISION):
        Ai = arb_inverse(A)
        assert Ai is not None
        ext = [(B.iabs(Ai[i][0]) + B.iabs(Ai[i][1])) * rho for i in range(d)]
        blo = np.array([B.down((arb(float(zs[i])) - ext[i]).lower()) for i in range(d)])
        bhi = np.array([B.up((arb(float(zs[i])) + ext[i]).upper()) for i in range(d)])
        out["box"] = [blo.tolist(), bhi.tolist()]
        if not (blo[0] > 0 and bhi[0] <= r_max and blo[1] > -math.pi and bhi[1] < math.pi):
            _fail(chk, f"the target N (bounding box {out['box']}) does not lie inside the domain away from "
                       "alpha = +-pi")
            return out, None
        cover = _cover(chk, t, blo, bhi, None)
        if cover is None:
            return out, None
        lo, hi, ev = cover
        q_bound, evals = _refined_bound(lambda lo, hi: kstep_norm_bounds(chk, A, Ai, lo, hi, k, r_max),
                                        lo, hi, q, k, KSTEP_BUDGET)
        out.update({"q_bound": q_bound, "cover_boxes": int((ev[0].size - 1) * (ev[1].size - 1)),
                    "evaluations": evals})
        ok = True
        if not q_bound <= q:
            _fail(chk, f"target q = {q:.10g} is not a bound of ||T_inv D(f^{k}) T||_inf over N: recomputed on the "
                       f"certificate's cover (refined up to {TARGET_DEPTH} halvings), the bound is {q_bound:.10g}")
            ok = False
        plo, phi = zs[None, :].copy(), zs[None, :].copy()
        for _ in range(k):
            plo, phi, _, _, whole = images_jacobians(chk, plo, phi)
        u = []
        for i in range(d):
            acc = arb(0)
            for j in range(d):
                acc += arb(float(A[i, j])) * (arb.union(arb(float(plo[0, j])), arb(float(phi[0, j]))) - float(zs[j]))
            u.append(acc)
        offset = max(B.up(abs(v).upper()) for v in u)
        allowed = (1 - arb(q)) * rho
        out["offset_bound"], out["offset_allowed"] = offset, B.down(allowed.lower())
        if not (arb(offset) <= allowed and np.all(np.isfinite(plo) & np.isfinite(phi))):
            _fail(chk, f"target offset |T_inv (f^{k}(z*) - z*)|_inf <= {offset:.3g} exceeds (1 - q) rho = "
                       f"{float(allowed.lower()):.3g}")
            ok = False
    return out, (_box_contains(A, zs, rho, 1) if ok else None)


#: The cover of N's bounding box a version-1 target was bounded on (the prover's documented
#: 12 x 12 sub-boxes; version 2 states its cover).
V1_COVER = 12


def trapping_box(chk: Any, t: dict, r_max: float, default_cover: int | None = None) -> tuple[dict, Contains | None]:
    """Re-prove a trapping-norm-box target of the (r, alpha) map (module doc). A target without a
    ``cover`` (version 1) is bounded on ``default_cover`` x ``default_cover`` sub-boxes of N's
    bounding box."""
    arb = B.flint().arb
    d = 2
    zs, A = _vec(t, "z_star", d), _mat(t, "T_inv", d)
    rho, q = _num(t, "rho"), _num(t, "q")
    out: dict[str, Any] = {"kind": "trapping-norm-box", "q": q, "rho": rho}
    if zs is None or A is None or rho is None or q is None or _num(t, "offset") is None:
        _fail(chk, "target `z_star`, `T_inv`, `rho`, `q` and `offset` must be a 2-vector, a 2 x 2 matrix and numbers")
        return out, None
    if not rho > 0:
        _fail(chk, f"target rho = {rho!r} must be > 0")
        return out, None
    if not 0 <= q < 1:
        _fail(chk, f"target q = {q!r} must lie in [0, 1): no contraction")
        return out, None
    with B.flint().ctx.workprec(B.PRECISION):
        Ai = arb_inverse(A)
        if Ai is None:
            _fail(chk, "target T_inv may be singular")
            return out, None
        ext = [(B.iabs(Ai[i][0]) + B.iabs(Ai[i][1])) * rho for i in range(d)]
        blo = np.array([B.down((arb(float(zs[i])) - ext[i]).lower()) for i in range(d)])
        bhi = np.array([B.up((arb(float(zs[i])) + ext[i]).upper()) for i in range(d)])
        out["box"] = [blo.tolist(), bhi.tolist()]
        if not (blo[0] > 0 and bhi[0] <= r_max and _up(bhi[1] - blo[1]) < TWO_PI_BELOW):
            _fail(chk, f"the target N (bounding box {out['box']}) does not lie in 0 < r <= r_max = {r_max!r} "
                       "within less than one turn of alpha")
            return out, None
        cover = _cover(chk, t, blo, bhi, default_cover)
        if cover is None:
            return out, None
        lo, hi, ev = cover
        # a point of N where the norm already exceeds q refutes the claim at once (no refinement)
        mid = 0.5 * (lo + hi)
        plo, phi_, pwhole = jacobians(chk, mid, mid)
        at_points = norm_bounds(A, Ai, plo, phi_, pwhole)
        inside_n = _box_contains(A, zs, rho, 1)(mid, mid)
        worst = int(np.argmax(np.where(inside_n, at_points, -np.inf))) if inside_n.any() else -1
        if worst >= 0 and at_points[worst] > q * (1 + 1e-12) and np.isfinite(at_points[worst]):
            # the bound at a point is the point norm up to rounding (1e-12 relative)
            _fail(chk, f"target q = {q:.10g} is not a bound of ||T_inv Df T||_inf over N: at the point "
                       f"({mid[worst, 0]:.10g}, {mid[worst, 1]:.10g}) of N the norm is {at_points[worst]:.10g}")
            out["q_bound"] = float(at_points[worst])
            return out, None
        q_bound, evals = _refined_bound(lambda lo, hi: norm_bounds(A, Ai, *jacobians(chk, lo, hi)),
                                        lo, hi, q, 1, TARGET_BUDGET)
        out.update({"q_bound": q_bound, "cover_boxes": int((ev[0].size - 1) * (ev[1].size - 1)),
                    "evaluations": evals})
        ok = True
        if not q_bound <= q:
            _fail(chk, f"target q = {q:.10g} is not a bound of ||T_inv Df T||_inf over N: recomputed on the "
                       f"certificate's cover (refined up to {TARGET_DEPTH} halvings), the bound is {q_bound:.10g}")
            ok = False
        fz = point_image(chk, zs)
        u = [arb(float(A[i, 0])) * (fz[0] - float(zs[0])) + arb(float(A[i, 1])) * (fz[1] - float(zs[1]))
             for i in range(d)]
        offset = max(B.up(abs(v).upper()) for v in u)
        allowed = (1 - arb(q)) * rho
        out["offset_bound"], out["offset_allowed"] = offset, B.down(allowed.lower())
        if not arb(offset) <= allowed:
            _fail(chk, f"target offset |T_inv (f(z*) - z*)|_inf <= {offset:.3g} exceeds (1 - q) rho = "
                       f"{float(allowed.lower()):.3g}")
            ok = False
    return out, (_box_contains(A, zs, rho, 1) if ok else None)
