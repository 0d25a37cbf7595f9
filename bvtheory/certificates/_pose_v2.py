r"""Pose certificates (coordinates (x, y, theta)): the target kinds and the start-set measure.

**Reduced target** (a radial stimulus): the trapping box N of the (r, alpha) map, re-proved by
:func:`bvtheory.certificates._targets.trapping_box` on the checker's (r, alpha) map; a pose box
lies in the target when the checker's enclosure of its (r, alpha) = (|x - x_s|,
theta - pi - atan2(y - y_s, x - x_s)) (the angle on the lift where the box misses the cut; no
enclosure where it may hold the source) lies in N.

**Rest-curve pieces**: :func:`bvtheory.certificates._pose_target_checker.verify_pose_target` re-proves the pieces
and :func:`bvtheory.certificates._pose_target_checker.arb_contains` tests a box (both python-flint; independent of
the prover).

**Start-set measure**: a cell's (x, y) face, clipped to the start square, is split into
``measure_split``^2 rectangles; on each the source direction phi = atan2(y_s - y, x_s - x) is
enclosed (the checker's interval atan2, on the lift where the rectangle misses the cut; a rectangle
that may hold the source contributes nothing), and the heading interval inside every window
[phi - s, phi + s] of the rectangle, [phi_hi - s, phi_lo + s], gives a lower bound of the heading
probability. The claimed reach and leave fractions must not exceed the sums of these lower bounds
(float lower bounds, summed exactly and rounded down).
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
import sympy as sp

from ._interval_forms import Ang, Hyp
from ._tapes import Tape, compile_tape

_TWO_PI_LO, _TWO_PI_HI = 6.283185307179586, 6.283185307179587


def _dn(x: Any) -> Any:
    return np.nextafter(x, -np.inf)


def _up(x: Any) -> Any:
    return np.nextafter(x, np.inf)


def extra_tapes(vehicle: Any) -> dict[str, Tape]:
    """The pose checker's extra programs, in (x, y, theta): ``reduce`` -> (r, alpha) and ``phi``
    -> the direction from the position to the source."""
    from bvtheory.model import STATE

    x, y, th = STATE
    xs, ys = (sp.Float(float(c)) for c in vehicle.stimulus.source)
    dx, dy = x - xs, y - ys
    red = compile_tape([Hyp(dx, dy), th - sp.pi - Ang(dx, dy)], STATE, [])
    phi = compile_tape([Ang(xs - x, ys - y)], STATE, [])
    return {"reduce": red, "phi": phi}


def _eval(chk: Any, name: str, lo: np.ndarray, hi: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """An extra program on boxes: (lo, hi, whole) with the compiled or the Python backend."""
    if chk.cmap is not None:
        olo, ohi, flags = chk.cmap.eval(name, lo, hi)
        return olo, ohi, (flags & 1).astype(bool)
    from . import _balls as B

    prog = chk.extra_py[name]
    n = lo.shape[0]
    nout = len(prog_outputs(chk, name))
    olo, ohi, whole = np.empty((n, nout)), np.empty((n, nout)), np.zeros(n, bool)
    for i in range(n):
        ctx = B.Ctx()
        out = prog(chk.pmap.box(lo[i], hi[i]), ctx)
        whole[i] = ctx.whole
        for k, v in enumerate(out):
            olo[i, k], ohi[i, k] = B.down(v.lower()), B.up(v.upper())
    return olo, ohi, whole


def prog_outputs(chk: Any, name: str) -> list:
    return chk.extra_tapes[name].outputs


class _Shim:
    """The (r, alpha) view of a pose check, for the reduced target's re-proof."""

    def __init__(self, chk: Any) -> None:
        from ._ball_map import BallMap
        from ._compiled import compiled_map

        self.fails = chk.fails
        self.dim = 2
        self.coords = "r-alpha"
        self.r_max = chk.r_max
        self.cmap = compiled_map(chk.vehicle, chk.dt, "r-alpha") if chk.cmap is not None else None
        self.pmap = BallMap(chk.vehicle, chk.dt, "r-alpha") if self.cmap is None else None


def pose_target(chk: Any, t: dict, default_cover: int | None = None) -> tuple[dict, Any]:
    kind = t.get("kind")
    if kind == "reduced-trapping-norm-box":
        from ._targets import _box_contains, trapping_box

        if not chk.vehicle.stimulus.is_radial:
            chk.fails.fail("target", "a 'reduced-trapping-norm-box' target needs a radial stimulus")
            return {"kind": kind}, None
        src = t.get("source")
        if not (isinstance(src, list) and [float(v) for v in src] == [float(v) for v in chk.vehicle.stimulus.source]):
            chk.fails.fail("target", f"the reduced target's source {src!r} is not the stimulus's source")
            return {"kind": kind}, None
        red = t.get("reduced")
        if not isinstance(red, dict) or red.get("kind") != "trapping-norm-box":
            chk.fails.fail("target", "the reduced target's `reduced` entry must be a 'trapping-norm-box' target")
            return {"kind": kind}, None
        out, contains2 = trapping_box(_Shim(chk), red, chk.r_max, default_cover)
        out["kind"] = kind
        if contains2 is None:
            return out, None
        A, zs, rho = np.array(red["T_inv"], float), np.array(red["z_star"], float), float(red["rho"])
        inside = _box_contains(A, zs, rho, 1)

        def contains(lo: np.ndarray, hi: np.ndarray) -> np.ndarray:
            rlo, rhi, whole = _eval(chk, "reduce", lo, hi)
            return inside(rlo, rhi) & ~whole

        return out, contains
    if kind == "rest-curve-pieces":
        from ._pose_target_checker import arb_contains, verify_pose_target

        vd = chk.meta["vehicle"]
        reasons = verify_pose_target(t, vd, chk.dt)
        for r in reasons:
            chk.fails.fail("target", r)
        out = {"kind": kind, "pieces": len(t.get("pieces", []))}
        if reasons:
            return out, None
        cores = [(p["core_lo"], p["core_hi"]) for p in t["pieces"]]
        box_lo = np.min([c[0] for c in cores], axis=0)[:2]
        box_hi = np.max([c[1] for c in cores], axis=0)[:2]

        def contains_pieces(lo: np.ndarray, hi: np.ndarray) -> np.ndarray:
            res = np.zeros(lo.shape[0], bool)
            near = np.all(lo[:, :2] >= box_lo, axis=1) & np.all(hi[:, :2] <= box_hi, axis=1)
            for i in np.flatnonzero(near):
                res[i] = bool(arb_contains(t, vd, chk.dt, lo[i], hi[i]))
            return res

        return out, contains_pieces
    chk.fails.fail("target", f"a pose certificate's target must be 'reduced-trapping-norm-box' or "
                             f"'rest-curve-pieces', got {kind!r}")
    return {"kind": kind}, None


def pose_fractions(chk: Any, out: dict) -> dict:
    f = chk.fails
    h = float(chk.meta["half_width"])
    s = float(chk.meta["heading_spread"])
    m = int(chk.meta["measure_split"])
    xs, ys = (float(v) for v in chk.vehicle.stimulus.source)
    claimed = out["claimed"]
    sums = {1: 0.0, 2: 0.0}
    for code in (1, 2):
        cells = np.flatnonzero(chk.label == code)
        if not cells.size:
            continue
        lo, hi = chk.lo[cells], chk.hi[cells]
        x0, x1 = np.maximum(lo[:, 0], xs - h), np.minimum(hi[:, 0], xs + h)
        y0, y1 = np.maximum(lo[:, 1], ys - h), np.minimum(hi[:, 1], ys + h)
        keep = (x1 > x0) & (y1 > y0)
        cells, lo, hi, x0, x1, y0, y1 = cells[keep], lo[keep], hi[keep], x0[keep], x1[keep], y0[keep], y1[keep]
        if not cells.size:
            continue
        t = np.arange(m + 1) / m
        ex = x0[:, None] + (x1 - x0)[:, None] * t[None, :]
        ey = y0[:, None] + (y1 - y0)[:, None] * t[None, :]
        ex[:, -1], ey[:, -1] = x1, y1
        gi, gj = np.meshgrid(np.arange(m), np.arange(m), indexing="ij")
        ii, jj = gi.ravel(), gj.ravel()
        n = cells.size
        rlo = np.column_stack([ex[:, ii].ravel(), ey[:, jj].ravel(), np.zeros(n * m * m)])
        rhi = np.column_stack([ex[:, ii + 1].ravel(), ey[:, jj + 1].ravel(), np.zeros(n * m * m)])
        plo, phi, whole = _eval(chk, "phi", rlo, rhi)
        plo, phi = plo[:, 0], phi[:, 0]
        # headings inside every window [phi - s, phi + s] of the rectangle: [phi_hi - s, phi_lo + s]
        a, b = _up(phi - s), _dn(plo + s)
        tf0 = np.repeat(lo[:, 2], m * m)
        tf1 = np.repeat(hi[:, 2], m * m)
        length = np.zeros(a.size)
        for sh in (-2, -1, 0, 1, 2):
            top = _dn(b + sh * (_TWO_PI_LO if sh < 0 else _TWO_PI_HI))
            bot = _up(a + sh * (_TWO_PI_HI if sh < 0 else _TWO_PI_LO))
            piece = _dn(np.minimum(tf1, top) - np.maximum(tf0, bot))
            length += np.where(piece > 0, piece, 0.0)
        length = np.where(whole | ~np.isfinite(length), 0.0, _dn(length))
        area = _dn(_dn(rhi[:, 0] - rlo[:, 0]) * _dn(rhi[:, 1] - rlo[:, 1]))
        contrib = _dn(_dn(length / _up(2 * s)) * _dn(area / _up(4 * h * h)))
        sums[code] = float(_dn(math.fsum(np.maximum(contrib, 0.0).tolist())))
    rec = {"reach": sums[1], "leave": sums[2]}
    out["recomputed"] = {k: [v, v] for k, v in rec.items()}
    from ._fractions import FRACTION_TOL

    for k, v in rec.items():
        if not claimed[k] <= v + FRACTION_TOL:
            f.fail("fractions", f"claimed {k} fraction {claimed[k]:.12g} exceeds the recomputed lower bound {v:.12g} "
                                f"of the start-set measure of the {k} cells")
    f.ok("fractions")
    return out
