r"""The escape region of a version-2 certificate, re-proved by the checker on its own cover.

**escape-band** (the (r, alpha) map): E = {r >= r_in, alpha in a band [b_lo, b_hi] mod 2 pi}
about the entry's ``centre`` (pi when absent): [a_min, 2 pi - a_min] about pi (heading away), or
[-(pi - a_min), pi - a_min] about 0 (facing the source; the checker takes b_hi = -b_lo = pi - a_min
rounded down and covers [-u, u], u = pi - a_min rounded up). Any other centre is refused.
The checker covers E n D = [r_in, r_max] x [b_lo, b_hi] with boxes of its own (a grid,
each box failing the test bisected, up to :data:`ESCAPE_DEPTH` halvings within
:data:`ESCAPE_BUDGET` evaluations; it stops at the first failing box whose centre, as a box of its
own, fails too, which no bisection can confirm) and shows on every box B, with c its centre, that the increment
g(z) = f(z) - z, enclosed by the mean-value form

    g(B) in [f(c) - c] + ([Df(B)] - I)(B - c)

(the checker's interval Jacobian and its arb image of the point c; the angle of f(c) - c taken
modulo 2 pi: any lift of the angle is continuous on B away from the source and has the Jacobian
Df, so the form holds for the lift through that value), satisfies r' - r >= ``gain`` (the
claimed gain, > 0) and alpha + g_alpha in [b_lo, b_hi]. A box on which the atan2 lift
was the whole circle fails. Then f maps E n D into E and r grows by at least ``gain`` a step in
it, so every orbit that enters E goes beyond r_max: a leave cell of rank 0 may have its final
image E_k in E (tested by :func:`escape_region`'s containment, outward rounded) instead of a step
claim entirely outside D.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from typing import Any

import numpy as np

from . import _balls as B
from ._format_v2 import band_text
from ._targets import _imatmul, jacobians

#: The checker's base cover of E n D (r boxes, alpha boxes) and its bisection limits.
ESCAPE_BASE = (32, 16)
ESCAPE_DEPTH = 12
ESCAPE_BUDGET = 50_000
#: 2 pi enclosed by two floats: TWO_LO < 2 pi < TWO_HI.
TWO_LO, TWO_HI = 6.283185307179586, 6.283185307179587
#: pi enclosed by two floats: PI_LO < pi < PI_HI.
PI_LO, PI_HI = 3.141592653589793, 3.1415926535897936

Contains = Callable[[np.ndarray, np.ndarray], np.ndarray]


def _dn(x: Any) -> Any:
    return np.nextafter(x, -np.inf)


def _up(x: Any) -> Any:
    return np.nextafter(x, np.inf)


def _point_images(chk: Any, z: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Outward float enclosures (n, d) of f at the points z (n, d) (the plain form)."""
    if chk.cmap is not None:
        olo, ohi, _ = chk.cmap.eval("plain", z, z)
        return olo, ohi
    lo, hi = np.empty_like(z), np.empty_like(z)
    with B.flint().ctx.workprec(B.PRECISION):
        for i in range(z.shape[0]):
            v, _ = chk.pmap.image(chk.pmap.point(z[i]))
            for a in range(z.shape[1]):
                lo[i, a], hi[i, a] = B.down(v[a].lower()), B.up(v[a].upper())
    return lo, hi


def _shift(lo: np.ndarray, hi: np.ndarray, m: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """[lo, hi] - m 2 pi, outward rounded (m integers, 2 pi enclosed by two floats)."""
    s_lo = np.where(m >= 0, _dn(m * TWO_LO), _dn(m * TWO_HI))
    s_hi = np.where(m >= 0, _up(m * TWO_HI), _up(m * TWO_LO))
    return np.where(m != 0, _dn(lo - s_hi), lo), np.where(m != 0, _up(hi - s_lo), hi)


def _band(centre: float, a_min: float) -> tuple[float, float, float, float]:
    """(b_lo, b_hi, cover_lo, cover_hi): the band images must stay in, and the alpha span of the
    cover (which holds the band)."""
    if centre == 0.0:
        b, u = float(_dn(PI_LO - a_min)), float(_up(PI_HI - a_min))
        return -b, b, -u, u
    return a_min, float(_dn(TWO_LO - a_min)), a_min, float(_up(TWO_HI - a_min))


def _passes(chk: Any, lo: np.ndarray, hi: np.ndarray, a_min: float, gain: float,
            centre: float = math.pi) -> np.ndarray:
    """Whether each box (n, 2) of the cover passes the test of the module doc."""
    b_lo, b_hi, _, _ = _band(centre, a_min)
    c = 0.5 * (lo + hi)
    jlo, jhi, whole = jacobians(chk, lo, hi)
    flo, fhi = _point_images(chk, c)
    with np.errstate(invalid="ignore", over="ignore"):
        glo, ghi = _dn(flo - c), _up(fhi - c)
        m = np.round(np.nan_to_num(0.5 * (glo[:, 1] + ghi[:, 1])) / (2 * math.pi))
        glo[:, 1], ghi[:, 1] = _shift(glo[:, 1], ghi[:, 1], m)
        eye = np.eye(2)[None]
        dlo, dhi = _dn(jlo - eye), _up(jhi - eye)
        ulo, uhi = _imatmul(dlo, dhi, _dn(lo - c)[:, :, None], _up(hi - c)[:, :, None])
        g_lo, g_hi = _dn(glo + ulo[:, :, 0]), _up(ghi + uhi[:, :, 0])
        ok = ~whole & np.all(np.isfinite(g_lo) & np.isfinite(g_hi), axis=1)
        ok &= g_lo[:, 0] >= gain
        ok &= _dn(lo[:, 1] + g_lo[:, 1]) >= b_lo
        ok &= _up(hi[:, 1] + g_hi[:, 1]) <= b_hi
    return ok


def _contains(r_in: float, a_min: float, centre: float = math.pi) -> Contains:
    b_lo, b_hi, _, _ = _band(centre, a_min)

    def contains(lo: np.ndarray, hi: np.ndarray) -> np.ndarray:
        lo, hi = np.asarray(lo, float), np.asarray(hi, float)
        with np.errstate(invalid="ignore", over="ignore"):
            m = np.floor(np.nan_to_num(lo[:, 1] - b_lo) / (2 * math.pi))
            alo, ahi = _shift(lo[:, 1], hi[:, 1], m)
            ok = np.all(np.isfinite(lo) & np.isfinite(hi), axis=1) & (lo[:, 0] >= r_in)
            ok &= (alo >= b_lo) & (ahi <= b_hi)
        return ok

    return contains


def escape_region(chk: Any, e: dict, r_max: float) -> tuple[dict, Contains | None]:
    """Re-prove the certificate's escape region ``e`` (module doc): (report entry, containment
    test of E), or (entry, None) after recording the failure."""
    r_in, a_min, gain = float(e["r_in"]), float(e["a_min"]), float(e["gain"])
    centre = float(e.get("centre", math.pi))
    out: dict[str, Any] = {"kind": "escape-band", "r_in": r_in, "a_min": a_min, "gain": gain}
    if "centre" in e:
        out["centre"] = centre
    if centre not in (0.0, math.pi):
        chk.fails.fail("escape", "the escape band's centre must be 0 or pi (facing the source or away), "
                                 f"got {centre!r}")
        return out, None
    if not (0.0 < r_in < r_max and 0.0 < a_min < math.pi and gain > 0.0):
        chk.fails.fail("escape", f"the escape region needs 0 < r_in < r_max, 0 < a_min < pi and gain > 0, got "
                                 f"r_in = {r_in!r}, a_min = {a_min!r}, gain = {gain!r}")
        return out, None
    nr, na = ESCAPE_BASE
    re = np.linspace(r_in, r_max, nr + 1)
    _, _, c_lo, c_hi = _band(centre, a_min)
    ae = np.linspace(c_lo, TWO_HI - a_min if centre != 0.0 else c_hi, na + 1)
    re[0], re[-1], ae[0], ae[-1] = r_in, r_max, c_lo, c_hi
    gi, gj = (g.ravel() for g in np.meshgrid(np.arange(nr), np.arange(na), indexing="ij"))
    lo = np.stack([re[gi], ae[gj]], axis=1)
    hi = np.stack([re[gi + 1], ae[gj + 1]], axis=1)
    cost, boxes = 0, 0
    for depth in range(ESCAPE_DEPTH + 1):
        ok = _passes(chk, lo, hi, a_min, gain, centre)
        cost += lo.shape[0]
        boxes += int(ok.sum())
        lo, hi = lo[~ok], hi[~ok]
        if not lo.shape[0]:
            break
        # a failing box whose centre, as a box of its own, fails too cannot be confirmed by
        # bisection (every sub-box around the centre is as wide at least): stop there
        c = 0.5 * (lo + hi)
        bad = ~_passes(chk, c, c, a_min, gain, centre)
        cost += lo.shape[0]
        if bad.any():
            k = int(np.flatnonzero(bad)[0])
            chk.fails.fail("escape", f"the escape region is not confirmed: at (r, alpha) = ({c[k, 0]!r}, "
                                     f"{c[k, 1]!r}) r' - r >= {gain!r} or alpha' in "
                                     f"{band_text(centre, a_min)} does not follow")
            return out, None
        if depth == ESCAPE_DEPTH or cost + 2 * lo.shape[0] > ESCAPE_BUDGET:
            chk.fails.fail("escape", f"the escape region is not confirmed: on the box r in [{lo[0, 0]!r}, "
                                     f"{hi[0, 0]!r}], alpha in [{lo[0, 1]!r}, {hi[0, 1]!r}] (and "
                                     f"{lo.shape[0] - 1} more) r' - r >= {gain!r} or alpha' in "
                                     f"{band_text(centre, a_min)} does not follow")
            return out, None
        n = lo.shape[0]
        w = (hi - lo) / np.array([r_max - r_in, TWO_LO - 2 * a_min])
        ax = (w[:, 1] > w[:, 0]).astype(int)
        rows = np.arange(n)
        mid = 0.5 * (lo[rows, ax] + hi[rows, ax])
        hi1, lo2 = hi.copy(), lo.copy()
        hi1[rows, ax], lo2[rows, ax] = mid, mid
        lo, hi = np.concatenate([lo, lo2]), np.concatenate([hi1, hi])
    out["boxes"] = boxes
    out["evaluations"] = cost
    chk.fails.ok("escape")
    return out, _contains(r_in, a_min, centre)

