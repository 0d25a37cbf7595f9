r"""The escape region E of the (r, alpha) map: where every orbit is proved to go beyond r_max.

E is a band of headings about a centre c far enough from the source:

* c = pi: E = {r >= r_in, alpha in [a_min, 2 pi - a_min] (mod 2 pi)}, heading away from the source
  (alpha = pi faces straight away): a vehicle that drives forwards out of it;
* c = 0: E = {r >= r_in, alpha in [-(pi - a_min), pi - a_min] (mod 2 pi)}, facing the source: a
  vehicle that backs away (wheel speeds negative far out, as Braitenberg's 2b).

In both, a_min is the least angle between the heading and the one opposite the centre. E is
proved, for every box B of a finite cover of E's part in D, [r_in, r_max] x (the band), by the
mean-value form of the increment g(z) = f(z) - z in interval arithmetic (outward rounding):

    g(B) in [f(c) - c] + ([Df(B)] - I)(B - c),   c the centre of B,

valid where the atan2 of the map does not meet its branch cut on B (f is then smooth on the convex
B, its angle continuous), that

* r' - r >= ``gain`` > 0 on B, and
* alpha' stays in the band [b_lo, b_hi]: alpha_lo(B) + g_alpha,lo >= b_lo and
  alpha_hi(B) + g_alpha,hi <= b_hi. For c = pi, b_lo = a_min and b_hi = 2 pi - a_min (2 pi rounded
  down); for c = 0, b_hi = -b_lo = pi - a_min rounded down (pi's float is below pi), and the
  cover spans [-u, u] with u = pi - a_min rounded up, so it holds the band.

So f maps E n D into E, and r grows by at least ``gain`` a step there: an orbit that enters E goes
beyond r_max within ceil((r_max - r_in) / gain) + 1 steps. A cell whose image lies in E is
therefore proved to leave (rank 0), as if its image lay entirely outside D, and a push may stop
as soon as it enters E (:mod:`bvtheory.proofs._radial`). The (r_in, a_min) tried come from a float
screen of the map (:func:`prove_escape`; the bands about pi first, then those about 0), which
decides only what is tried, never what is proved.
The cover is written to the certificate, and the independent checker re-proves E on it in ball
arithmetic (:mod:`bvtheory.certificates`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from . import _numpy_intervals as iv
from ._interval_map import imatvec

#: (r_in / r_max, a_min) tried, largest region first; the first that passes the float screen and
#: is then proved is kept. r_in / r_max: 0.2 is r = 2 for the paper's r_max = 10.
ESCAPE_CANDIDATES = ((0.2, 1.8), (0.3, 1.8), (0.4, 2.0), (0.6, 2.0))
#: The band centres tried, in order: heading away (pi), then facing the source (0).
ESCAPE_CENTRES = (math.pi, 0.0)
#: Base cover of E n D (r boxes, alpha boxes) before bisection.
ESCAPE_BASE = (32, 16)
#: Bisections of a failing box at most (per box), and boxes in the cover at most.
ESCAPE_MAX_DEPTH = 10
ESCAPE_MAX_BOXES = 20_000
#: Points of the float screen per axis, and the stride of its first, coarse pass ((64 - 1) / 7 + 1
#: = 10 points per axis: a subset of the grid with its boundaries).
SCREEN_POINTS = 64
SCREEN_STRIDE = 7


@dataclass(frozen=True, eq=False)
class Escape:
    """A proved escape region E = {r >= r_in, alpha in the band about ``centre``} (pi: [a_min,
    2 pi - a_min]; 0: [-(pi - a_min), pi - a_min], mod 2 pi): f maps E n D into E and
    r' - r >= ``gain`` there (the module doc); ``cover_lo``, ``cover_hi`` (m, 2) are the boxes on
    which that was shown."""

    r_in: float
    a_min: float
    gain: float
    r_max: float
    cover_lo: np.ndarray
    cover_hi: np.ndarray
    centre: float = math.pi

    def _band(self) -> tuple[float, float]:
        """The band's limits as the containment tests take them."""
        if self.centre == 0.0:
            b = band_limits(0.0, self.a_min)[1]
            return -b, b
        return self.a_min, 2 * math.pi - self.a_min

    def band_text(self) -> str:
        """The band in words, for hypotheses."""
        return band_text(self.centre, self.a_min)

    def contains(self, lo: np.ndarray, hi: np.ndarray) -> np.ndarray:
        """Whether each box (n, 2) (alpha unwrapped) lies in E: r_lo >= r_in and the alpha interval,
        shifted by a multiple of 2 pi, inside the band (a margin of 1e-12 against the rounding of
        the shift)."""
        b_lo, b_hi = self._band()
        with np.errstate(invalid="ignore"):
            w = hi[:, 1] - lo[:, 1]
            m = np.floor((lo[:, 1] - b_lo) / (2 * math.pi))
            s = lo[:, 1] - m * (2 * math.pi)
            ok = (np.isfinite(lo).all(axis=1) & np.isfinite(hi).all(axis=1) & (lo[:, 0] >= self.r_in)
                  & (s >= b_lo + 1e-12) & (s + w <= b_hi - 1e-12))
        return ok

    def grid_inside(self, r_edges: np.ndarray, a_edges: np.ndarray) -> np.ndarray:
        """(n_r, n_alpha) bool: which cells of a grid (edges per axis, alpha in [-pi, pi]) lie in E."""
        r_ok = r_edges[:-1] >= self.r_in
        if self.centre == 0.0:
            b = self._band()[1] - 1e-12
            return r_ok[:, None] & ((np.abs(a_edges[:-1]) <= b) & (np.abs(a_edges[1:]) <= b))[None, :]
        a_ok = (np.abs(a_edges[:-1]) >= self.a_min + 1e-12) & (np.abs(a_edges[1:]) >= self.a_min + 1e-12) \
            & (np.sign(a_edges[:-1]) * np.sign(a_edges[1:]) >= 0)
        return r_ok[:, None] & a_ok[None, :]

    def to_dict(self) -> dict:
        return {"kind": "escape-band", "r_in": float(self.r_in), "a_min": float(self.a_min),
                "gain": float(self.gain), "boxes": int(self.cover_lo.shape[0]), **self._centre_entry()}

    def _centre_entry(self) -> dict:
        """``{"centre": 0.0}`` for the band about 0; nothing for the band about pi (the default)."""
        return {} if self.centre != 0.0 else {"centre": 0.0}

    def certificate_entry(self) -> dict:
        """The entry of a version-2 certificate: the claimed numbers (the checker builds its own
        cover of E n D)."""
        return {"kind": "escape-band", "r_in": float(self.r_in), "a_min": float(self.a_min),
                "gain": float(self.claimed_gain), **self._centre_entry()}

    @property
    def claimed_gain(self) -> float:
        """The gain a certificate claims: half the proved one. Any positive lower bound of r' - r is
        as much a proof; the slack lets an independent checker, whose interval forms are looser,
        confirm it on its own cover."""
        return 0.5 * self.gain


def band_text(centre: float, a_min: float) -> str:
    """The heading band about ``centre`` in words: "[a_min, 2 pi - a_min]" or "[a_min - pi, pi - a_min]"."""
    if centre == 0.0:
        return f"[{a_min!r} - pi, pi - {a_min!r}]"
    return f"[{a_min!r}, 2 pi - {a_min!r}]"


def increment_bounds(imap: Any, lo: np.ndarray, hi: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(g_lo, g_hi, ok): an enclosure of f(z) - z over each box (n, 2) by the mean-value form
    [f(c) - c] + ([Df(B)] - I)(B - c); ``ok`` is False where the map's atan2 may meet its cut."""
    c = 0.5 * (lo + hi)
    _, _, jlo, jhi, cut = imap.image_jac(lo, hi)
    flo, fhi, cut2 = imap.image(c, c)
    eye = np.eye(2)[None]
    glo, ghi = iv.down(jlo - eye), iv.up(jhi - eye)
    ulo, uhi = imatvec(glo, ghi, iv.down(lo - c), iv.up(hi - c))
    clo, chi = iv.down(flo - c), iv.up(fhi - c)
    g_lo, g_hi = iv.down(clo + ulo), iv.up(chi + uhi)
    with np.errstate(invalid="ignore"):
        ok = ~cut & ~cut2 & np.isfinite(g_lo).all(axis=1) & np.isfinite(g_hi).all(axis=1)
    return g_lo, g_hi, ok


def band_limits(centre: float, a_min: float) -> tuple[float, float]:
    """(b_lo, b_hi): the band of E in alpha that images must stay in (module doc)."""
    if centre == 0.0:
        b = float(iv.down(np.array(iv.PI_LO - a_min)))
        return -b, b
    return a_min, float(iv.down(np.array(iv.TWO_PI_LO - a_min)))


def _cover_limits(centre: float, a_min: float) -> tuple[float, float]:
    """The alpha span of the cover: it holds the band of :func:`band_limits`."""
    if centre == 0.0:
        u = float(iv.up(np.array(iv.PI_HI - a_min)))
        return -u, u
    return a_min, iv.TWO_PI_HI - a_min  # at least 2 pi - a_min: the cover holds all of E n D


def _box_ok(imap: Any, lo: np.ndarray, hi: np.ndarray, a_min: float,
            centre: float = math.pi) -> tuple[np.ndarray, np.ndarray]:
    """(passes, lower bound of r' - r) per box of the cover."""
    g_lo, g_hi, ok = increment_bounds(imap, lo, hi)
    b_lo, b_hi = band_limits(centre, a_min)
    with np.errstate(invalid="ignore"):
        passes = ok & (g_lo[:, 0] > 0) & (iv.down(lo[:, 1] + g_lo[:, 1]) >= b_lo) \
            & (iv.up(hi[:, 1] + g_hi[:, 1]) <= b_hi)
    return passes, g_lo[:, 0]


def _screen(fmap: Any, params: np.ndarray, r_in: float, a_min: float, r_max: float,
            centre: float = math.pi) -> bool:
    """The float map on a grid of E n D (boundaries included): f maps it into E with r growing.
    Decides only which candidate is tried. The grid's every :data:`SCREEN_STRIDE`-th point per
    axis (a subset of it, boundaries included) is tested first: a candidate that fails there fails
    on the grid, and most candidates that fail do (a network policy's forward pass is most of the
    screen's cost)."""
    lo_a = a_min if centre != 0.0 else a_min - math.pi
    hi_a = 2 * math.pi - a_min if centre != 0.0 else math.pi - a_min
    r = np.linspace(r_in, r_max, SCREEN_POINTS)
    a = np.linspace(lo_a, hi_a, SCREEN_POINTS)
    for step in (SCREEN_STRIDE, 1):
        z = np.stack(np.meshgrid(r[::step], a[::step], indexing="ij"), axis=-1).reshape(-1, 2)
        with np.errstate(all="ignore"):
            z2 = fmap(z, params)
        a2 = np.mod(z2[:, 1] - lo_a, 2 * math.pi) + lo_a
        if not (np.all(np.isfinite(z2)) and np.all(z2[:, 0] > z[:, 0]) and np.all((a2 >= lo_a) & (a2 <= hi_a))):
            return False
    return True


def _prove_one(imap: Any, r_in: float, a_min: float, r_max: float, centre: float = math.pi) -> Escape | None:
    nr, na = ESCAPE_BASE
    c_lo, c_hi = _cover_limits(centre, a_min)
    re = np.linspace(r_in, r_max, nr + 1)
    ae = np.linspace(c_lo, c_hi if centre == 0.0 else 2 * math.pi - a_min, na + 1)
    re[0], re[-1], ae[0] = r_in, r_max, c_lo
    ae[-1] = c_hi
    gi, gj = np.meshgrid(np.arange(nr), np.arange(na), indexing="ij")
    lo = np.stack([re[gi.ravel()], ae[gj.ravel()]], axis=1)
    hi = np.stack([re[gi.ravel() + 1], ae[gj.ravel() + 1]], axis=1)
    done_lo, done_hi, gains = [], [], []
    for _ in range(ESCAPE_MAX_DEPTH + 1):
        passes, gain = _box_ok(imap, lo, hi, a_min, centre)
        done_lo.append(lo[passes])
        done_hi.append(hi[passes])
        gains.append(gain[passes])
        lo, hi = lo[~passes], hi[~passes]
        if not lo.shape[0]:
            break
        if sum(x.shape[0] for x in done_lo) + 2 * lo.shape[0] > ESCAPE_MAX_BOXES:
            return None
        # bisect each failing box along its relatively wider axis
        w = (hi - lo) / np.array([r_max - r_in, 2 * math.pi - 2 * a_min])
        ax = (w[:, 1] > w[:, 0]).astype(int)
        mid = 0.5 * (lo[np.arange(lo.shape[0]), ax] + hi[np.arange(lo.shape[0]), ax])
        lo2, hi2 = lo.copy(), hi.copy()
        hi1 = hi.copy()
        hi1[np.arange(lo.shape[0]), ax] = mid
        lo2[np.arange(lo.shape[0]), ax] = mid
        lo, hi = np.concatenate([lo, lo2]), np.concatenate([hi1, hi2])
    else:
        return None
    g = float(np.min(np.concatenate(gains)))
    if not g > 0:
        return None
    return Escape(float(r_in), float(a_min), g, float(r_max), np.concatenate(done_lo), np.concatenate(done_hi),
                  float(centre))


def prove_escape(imap: Any, r_max: float) -> Escape | None:
    """The first candidate of :data:`ESCAPE_CANDIDATES` (scaled by r_max), for each centre of
    :data:`ESCAPE_CENTRES` in turn, that the float screen accepts and the interval cover proves,
    or None. ``imap``: an interval map with ``image``,
    ``image_jac``, ``fmap`` and ``params`` (the engine, :class:`~bvtheory.proofs._lohner.EngineMap`)."""
    for centre in ESCAPE_CENTRES:
        for frac, a_min in ESCAPE_CANDIDATES:
            r_in = frac * r_max
            if not _screen(imap.fmap, imap.params, r_in, a_min, r_max, centre):
                continue
            esc = _prove_one(imap, r_in, a_min, r_max, centre)
            if esc is not None:
                return esc
    return None
