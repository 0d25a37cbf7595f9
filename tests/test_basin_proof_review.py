"""Adversarial review of bv.prove_basin: the places a set-oriented proof usually breaks.

* Tiny boxes at the source (r = 0 and the radii from which one Euler step carries the vehicle
  over the source, where atan2 meets its branch cut) and at the alpha = +-pi seam, pushed
  through up to 40 interval steps, against an orbit computed with 50 significant digits
  (tests/test_ivnp.py covers r in [0.5, 7] only).
* Proved cells at the edges of the domain (alpha = +-pi, the first r ring, r near r_max) and
  next to a cell of another label, sampled densely, against plain float Euler simulation for
  a long horizon (t = 300): reach must come to rest on the rest circle without r ever exceeding
  r_max, leave must exceed r_max.
"""

import math

import numpy as np
import pytest
import sympy as sp

import bvtheory as bv
from bvtheory.proofs import LEAVE, REACH, UNRESOLVED
from bvtheory.proofs._images import push_batch
from bvtheory.proofs._interval_map import IntervalMap
from bvtheory.proofs._reduced_map import map_params, reduced_map

WIDE = dict(delta=0.5, d=1.0)
PAPER = dict(delta=0.2, d=0.05)
PI_UP = math.nextafter(math.pi, 4.0)
#: Start poses simulated at once (6000 steps each).
CHUNK = 2000


def _source_and_seam_boxes():
    """Boxes (lo, hi) at r = 0, around r = dt |v(source)| (a step passes over the source) and at
    the alpha = +-pi seam."""
    boxes = []
    for r0 in (0.0, 1e-9, 1e-4, 0.03, 0.045, 0.05, 0.055, 0.07, 2.5):
        for w in (1e-9, 1e-6, 1e-3):
            for a0 in (-math.pi, -math.pi + 1e-12, -1e-3, 1.0, math.pi - w):
                boxes.append((r0, a0, r0 + w, min(a0 + w, PI_UP)))
    b = np.array(boxes)
    return b[:, :2], b[:, 2:]


@pytest.mark.slow
@pytest.mark.parametrize("kind", ["linear-wide", "rbf-paper"])
def test_tiny_boxes_at_source_and_seam_contain_the_exact_orbit(kind):
    import mpmath

    if kind == "linear-wide":
        veh = bv.Vehicle(bv.inverse_square(), bv.linear(s0=3.0), **WIDE)
    else:
        veh = bv.Vehicle(bv.inverse_square(), bv.RBF([3.0, 2.0, 1.0, -0.5, -2.0], s_max=4.0), **PAPER)
    f = reduced_map(veh)
    p = map_params(veh, 0.05)
    imap = IntervalMap(f, p)
    lo, hi = _source_and_seam_boxes()
    record: list = []
    push_batch(imap, lo, hi, k_max=40, r_max=1e9, target=None, max_growth=1e12, record=record)
    fm = sp.lambdify((*f.state, *f.params), list(f.exprs), "mpmath")
    rng = np.random.default_rng(3)
    n = lo.shape[0]
    # three points per box: the lower corner, the upper corner (alpha capped at pi), a random one
    u = np.stack([np.zeros((n, 2)), np.ones((n, 2)), rng.random((n, 2))], axis=1)
    checked = bad = 0
    with mpmath.workdps(50):
        pm = [mpmath.mpf(float(v)) for v in p]
        two_pi = 2 * mpmath.pi
        pts = []
        for i in range(n):
            for q in range(3):
                r = mpmath.mpf(float(lo[i, 0])) + mpmath.mpf(float(u[i, q, 0])) * (float(hi[i, 0]) - float(lo[i, 0]))
                a = mpmath.mpf(float(lo[i, 1])) + mpmath.mpf(float(u[i, q, 1])) * (float(hi[i, 1]) - float(lo[i, 1]))
                pts.append([r, min(a, mpmath.pi)])
        for act, elo, ehi in record:
            pts = [list(fm(*z, *pm)) for z in pts]
            fin = np.isfinite(elo).all(axis=1) & np.isfinite(ehi).all(axis=1)
            for row, c in enumerate(act):
                if not fin[row]:
                    continue  # "unknown": the prover treats it as "may be anywhere"
                for q in range(3):
                    r, a = pts[3 * c + q]
                    mid = (elo[row, 1] + ehi[row, 1]) / 2
                    a = a + two_pi * mpmath.nint((mid - a) / two_pi)
                    ok = (mpmath.mpf(float(elo[row, 0])) <= r <= mpmath.mpf(float(ehi[row, 0]))
                          and mpmath.mpf(float(elo[row, 1])) <= a <= mpmath.mpf(float(ehi[row, 1])))
                    bad += not ok
                    checked += 1
    assert checked > 10 * n and bad == 0


def _frontier_cells(pr):
    """Proved cells on the domain's edges (alpha = +-pi, r = 0 ring, r = r_max ring) or touching a
    cell of another label (unresolved included)."""
    lo, hi, lab = pr.lo, pr.hi, pr.label
    eps = 1e-9
    edge = (lo[:, 1] <= -math.pi + eps) | (hi[:, 1] >= math.pi - eps) | (lo[:, 0] <= eps) | \
        (hi[:, 0] >= pr.r_max - eps)
    # touching (closed boxes meet, alpha modulo 2 pi): by bounding-box overlap with a margin
    other = np.zeros(lab.size, bool)
    for i in range(lab.size):
        if lab[i] == UNRESOLVED:
            continue
        mr = (lo[:, 0] <= hi[i, 0] + eps) & (hi[:, 0] >= lo[i, 0] - eps)
        da = np.minimum.reduce([np.abs(lo[:, 1] - hi[i, 1]), np.abs(hi[:, 1] - lo[i, 1]),
                                np.abs(lo[:, 1] - hi[i, 1] + 2 * math.pi), np.abs(hi[:, 1] - lo[i, 1] - 2 * math.pi)])
        ma = ((lo[:, 1] <= hi[i, 1] + eps) & (hi[:, 1] >= lo[i, 1] - eps)) | (da <= eps)
        other[i] = np.any(mr & ma & (lab != lab[i]))
    return np.flatnonzero((edge | other) & (lab != UNRESOLVED))


def _attack(pr, per_cell, seed, t_final=300.0):
    veh = pr.vehicle
    cells = _frontier_cells(pr)
    rng = np.random.default_rng(seed)
    c = np.repeat(cells, per_cell)
    u = rng.random((c.size, 2))
    u[::per_cell] = 0.0  # every cell's lower corner too
    r = pr.lo[c, 0] + u[:, 0] * (pr.hi[c, 0] - pr.lo[c, 0])
    a = np.minimum(pr.lo[c, 1] + u[:, 1] * (pr.hi[c, 1] - pr.lo[c, 1]), math.nextafter(math.pi, 0.0))
    phi = rng.uniform(-math.pi, math.pi, c.size)  # rotated about the source: the map is invariant
    xs, ys = veh.stimulus.source
    poses = np.column_stack([xs + r * np.cos(phi), ys + r * np.sin(phi), a + phi + math.pi])
    r0, r_end, r_top = [], [], []
    for i in range(0, len(poses), CHUNK):  # in chunks: the trajectory array is bounded in size
        q = bv.simulate(veh, poses[i:i + CHUNK], t_final).poses
        R = np.hypot(q[..., 0] - xs, q[..., 1] - ys)
        r0.append(R[:, 0])
        r_end.append(R[:, -1])
        r_top.append(R.max(axis=1))
    start_in = np.concatenate(r0) <= pr.r_max  # rotation may round a start at r = r_max a hair outside D
    beyond = np.concatenate(r_top) > pr.r_max
    R_end = np.concatenate(r_end)
    lab = pr.label[c]
    reach, leave = start_in & (lab == REACH), start_in & (lab == LEAVE)
    if pr.target is not None:
        rest = np.abs(R_end - bv.attractor(veh).radius) < 1e-3
        assert np.all(rest[reach]) and not np.any(beyond[reach]), \
            f"proved-reach starts that do not rest in D: {poses[reach & (~rest | beyond)][:3].tolist()}"
    else:
        assert not reach.any()
    assert np.all(beyond[leave]), f"proved-leave starts that stay in D: {poses[leave & ~beyond][:3].tolist()}"
    return int(reach.sum()), int(leave.sum())


@pytest.mark.slow
@pytest.mark.parametrize("name", ["linear-wide", "rbf-wide", "no-rest"])
def test_frontier_cells_against_long_simulation(name):
    s = bv.inverse_square()
    veh = {"linear-wide": bv.Vehicle(s, bv.linear(s0=3.5), **WIDE),
           "rbf-wide": bv.Vehicle(s, bv.RBF([3.0, 2.0, 1.0, -0.5, -2.0], s_max=4.0), **WIDE),
           "no-rest": bv.Vehicle(s, bv.linear(s0=4.5), **WIDE)}[name]
    pr = bv.prove_basin(veh, resolution=32)
    n_reach, n_leave = _attack(pr, per_cell=8, seed=1)
    assert n_leave > 500
    assert (n_reach > 500) if name != "no-rest" else (n_reach == 0 and pr.target is None)


def test_lohner_centre_lies_in_the_box_the_jacobian_is_taken_over():
    """The mean-value step f(x) - f(c) in [Df(E)] (x - c) needs the segment [c, x] inside E: every
    centre c_{j-1} must lie in E_{j-1} (argued by inclusion isotonicity, not checked by the
    prover; the tabulated connection and the intersection of two forms make isotonicity less than
    obvious), wherever the mean-value form is used (no branch cut met)."""
    from bvtheory.proofs._radial_grid import RadialGrid

    veh = bv.Vehicle(bv.inverse_square(), bv.RBF([3.0, 2.0, 1.0, -0.5, -2.0], s_max=4.0), **WIDE)
    imap = IntervalMap(reduced_map(veh), map_params(veh, 0.05))
    lo, hi, _ = RadialGrid(16, 16, 10.0, np.ones(256, np.int64)).leaves()
    seen = {"E": None, "cut": None, "pairs": 0, "outside": 0}
    image_jac, image = imap.image_jac, imap.image

    def spy_jac(a, b):
        out = image_jac(a, b)
        seen["E"], seen["cut"] = (a.copy(), b.copy()), out[-1]
        return out

    def spy_image(a, b):
        out = image(a, b)
        if seen["E"] is not None and np.array_equal(a, b) and a.shape == seen["E"][0].shape:
            elo, ehi = seen["E"]
            fin = np.isfinite(elo).all(axis=1) & np.isfinite(ehi).all(axis=1) & ~seen["cut"] & ~out[2]
            seen["pairs"] += int(fin.sum())
            seen["outside"] += int((fin & ~((a >= elo) & (a <= ehi)).all(axis=1)).sum())
        return out

    imap.image_jac, imap.image = spy_jac, spy_image
    with np.errstate(all="ignore"):
        push_batch(imap, lo, hi, k_max=40, r_max=10.0, target=None, max_growth=3.0)
    assert seen["pairs"] > 1000 and seen["outside"] == 0
