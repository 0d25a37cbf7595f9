"""The start set's measure of a cell: what the proved fractions are fractions of.

The start set is the density :func:`bvtheory.basins` samples: positions uniform in the square of
half-width ``half_width`` about the source, headings uniform within ``heading_spread`` of the
direction to the source. An (r, alpha) cell's measure has a closed form (:func:`start_measure`);
a pose cell's is bounded below and above (:func:`pose_measure`).
"""

from __future__ import annotations

import math

import numpy as np

from . import _numpy_intervals as iv

#: Sub-rectangles per side of a cell's (x, y) face over which the start-set measure is bounded.
MEASURE_SPLIT = 8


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


def _overlap_mod(tlo: np.ndarray, thi: np.ndarray, a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Length of [tlo, thi] (within [-pi, pi + ulp]) intersected with the union of the windows
    [a + 2 pi k, b + 2 pi k] (b - a < 2 pi: disjoint; b - a >= 2 pi: all of [tlo, thi]; b < a: 0)."""
    total = np.zeros(np.broadcast(tlo, a).shape)
    for k in range(-2, 3):
        s = 2 * math.pi * k
        total += np.clip(np.minimum(thi, b + s) - np.maximum(tlo, a + s), 0.0, None)
    full = (b - a) >= 2 * math.pi
    return np.where(b < a, 0.0, np.where(full, thi - tlo, np.minimum(total, thi - tlo)))


def pose_measure(lo: np.ndarray, hi: np.ndarray, half_width: float, spread: float, source: tuple[float, float],
                 split: int = MEASURE_SPLIT) -> tuple[np.ndarray, np.ndarray]:
    """Lower and upper bounds (n,) of the start-set probability of pose cells (n, 3).

    The start set: (x, y) uniform in the square of half-width ``half_width`` about ``source``,
    theta uniform in [phi - spread, phi + spread], phi = atan2(y_s - y, x_s - x). Each cell's (x, y)
    face (clipped to the square) is split into ``split`` x ``split`` rectangles; on each, phi is
    enclosed in [phi_lo, phi_hi] (interval atan2, modulo 2 pi), and the heading probability lies
    between the overlap of [theta_lo, theta_hi] with [phi_hi - spread, phi_lo + spread] (inside every
    window) and with [phi_lo - spread, phi_hi + spread] (holding every window), over 2 spread.
    ``spread`` = 0 (the heading is phi): the rectangle's area counts fully in the lower bound if
    [phi_lo, phi_hi] lies in the theta interval, in the upper bound if it meets it."""
    h = float(half_width)
    xs, ys = source
    n = lo.shape[0]
    xl, xh = np.maximum(lo[:, 0], xs - h), np.minimum(hi[:, 0], xs + h)
    yl, yh = np.maximum(lo[:, 1], ys - h), np.minimum(hi[:, 1], ys + h)
    empty = (xl >= xh) | (yl >= yh)
    xh, yh = np.where(empty, xl, xh), np.where(empty, yl, yh)
    t = np.arange(split + 1) / split
    ex = xl[:, None] + (xh - xl)[:, None] * t  # (n, m + 1)
    ey = yl[:, None] + (yh - yl)[:, None] * t
    ex[:, -1], ey[:, -1] = xh, yh
    area = (np.diff(ex, axis=1)[:, :, None] * np.diff(ey, axis=1)[:, None, :]).reshape(n, -1)
    x0 = np.repeat(ex[:, :-1], split, axis=1)
    x1 = np.repeat(ex[:, 1:], split, axis=1)
    y0 = np.tile(ey[:, :-1], (1, split))
    y1 = np.tile(ey[:, 1:], (1, split))
    with np.errstate(all="ignore"):
        plo, phi, _ = iv.atan2((iv.down(ys - y1), iv.up(ys - y0)), (iv.down(xs - x1), iv.up(xs - x0)))
    tlo, thi = lo[:, 2:3], hi[:, 2:3]
    if spread > 0:
        low = _overlap_mod(tlo, thi, phi - spread, plo + spread) / (2 * spread)
        upp = _overlap_mod(tlo, thi, plo - spread, phi + spread) / (2 * spread)
    else:
        inside = np.zeros(plo.shape, bool)
        meets = np.zeros(plo.shape, bool)
        for k in range(-1, 2):
            s = 2 * math.pi * k
            inside |= (plo + s >= tlo) & (phi + s <= thi)
            meets |= (plo + s <= thi) & (phi + s >= tlo)
        low, upp = inside.astype(float), meets.astype(float)
    norm = 4 * h * h
    lower = np.where(empty, 0.0, np.sum(area * np.clip(low, 0, 1), axis=1) / norm)
    upper = np.where(empty, 0.0, np.sum(area * np.clip(upp, 0, 1), axis=1) / norm)
    return lower, upper

