"""Soundness of the NumPy interval backend: enclosures contain every float evaluation.

Random points in random boxes test the primitives and the vehicle map; tiny boxes pushed through
40 steps catch small errors (a wrong constant) that random points in wide boxes almost never see,
and a deliberately broken map shows that the tiny-box test can fail.
"""

import math

import numpy as np
import pytest
import sympy as sp

import bvtheory as bv
from bvtheory.proofs import _numpy_intervals as iv
from bvtheory.proofs._images import push_batch
from bvtheory.proofs._interval_map import IntervalMap
from bvtheory.proofs._reduced_map import map_params, reduced_map

X, Y = sp.Symbol("x", real=True), sp.Symbol("y", real=True)


def _boxes(rng, n, lo, hi, wmax):
    a = rng.uniform(lo, hi, n)
    w = rng.uniform(0, wmax, n) * rng.choice([1e-9, 1e-3, 1.0], n)
    return a, a + w


def _inside(v, lo, hi):
    return (v >= lo) & (v <= hi)


EXPRS = {
    "arith": (X * Y - X / (Y + 3) + 2 * X**2 - Y**3 + sp.Rational(1, 3) * X, (-3, 3), (-2, 2)),
    "exp": (sp.exp(-(X - 1) ** 2 * 3) * Y + sp.exp(Y), (-3, 3), (-5, 5)),
    "trig": (sp.sin(X) * sp.cos(Y) + sp.sin(3 * X + Y), (-20, 20), (-20, 20)),
    "sqrt_pow": (sp.sqrt(X**2 + Y**2 + 1) + (1 + X**2) ** sp.Rational(-3, 2) + (2 + Y**2) ** sp.Float(0.37),
                 (-4, 4), (-4, 4)),
    "atan2": (sp.atan2(Y, X), (-3, 3), (-3, 3)),
    "misc": (sp.tanh(X) + sp.erf(Y) + sp.Abs(X - Y) + sp.log(2 + X**2), (-3, 3), (-3, 3)),
}


@pytest.mark.parametrize("name", sorted(EXPRS))
def test_random_points_in_random_boxes(name):
    expr, (xl, xh), (yl, yh) = EXPRS[name]
    rng = np.random.default_rng(len(name))
    n, per = 20_000, 10
    xlo, xhi = _boxes(rng, n, xl, xh, 2.0)
    ylo, yhi = _boxes(rng, n, yl, yh, 2.0)
    (out,), cut = iv.compile([expr], [X, Y])([xlo, ylo], [xhi, yhi])
    f = sp.lambdify((X, Y), expr, ["numpy", "scipy"])
    u = rng.uniform(size=(2, per, n))
    u[:, 0], u[:, 1] = 0.0, 1.0  # the corners too
    px, py = xlo + u[0] * (xhi - xlo), ylo + u[1] * (yhi - ylo)
    v = f(px, py)
    lo, hi = out
    if name == "atan2":  # angles hold modulo 2 pi where the box met the branch cut
        v = np.where(cut, v + 2 * math.pi * np.round((0.5 * (lo + hi) - v) / (2 * math.pi)), v)
    assert np.all(_inside(v, lo, hi)), f"{np.sum(~_inside(v, lo, hi))} points outside"


def test_trig_exact_extrema_and_wide_arguments():
    rng = np.random.default_rng(1)
    centres = np.concatenate([np.arange(-40, 41) * math.pi / 2, rng.uniform(-1e6, 1e6, 500)])
    lo = centres - rng.uniform(0, 1e-12, centres.size)
    hi = centres + rng.uniform(0, 1e-12, centres.size)
    for fn, op in ((np.sin, iv.sin), (np.cos, iv.cos)):
        rlo, rhi = op((lo, hi))
        for t in np.linspace(0, 1, 11):
            v = fn(lo + t * (hi - lo))
            assert np.all(_inside(v, rlo, rhi))
    # an interval containing pi/2 must reach 1 for sin
    rlo, rhi = iv.sin((np.array([1.5]), np.array([1.6])))
    assert rhi[0] == 1.0 and rlo[0] < math.sin(1.5)


def test_division_by_an_interval_containing_zero_is_the_whole_line():
    lo, hi = iv.div((np.array([1.0]), np.array([2.0])), (np.array([-1.0]), np.array([1.0])))
    assert lo[0] == -math.inf and hi[0] == math.inf


def _veh(kind):
    if kind == "rbf":
        return bv.Vehicle(bv.inverse_distance(), bv.RBF(np.linspace(3.0, -1.0, 10), s_max=4.0))
    return bv.Vehicle(bv.inverse_square(), bv.linear(s0=3.0), delta=0.5, d=1.0)


@pytest.mark.parametrize("kind", ["linear", pytest.param("rbf", marks=pytest.mark.slow)])
def test_vehicle_map_and_jacobian_enclose_random_points(kind):
    veh = _veh(kind)
    f = reduced_map(veh)
    p = map_params(veh, 0.05)
    imap = IntervalMap(f, p)
    rng = np.random.default_rng(7)
    n, per = (50_000, 20) if kind == "linear" else (20_000, 20)  # a million points for the linear map
    rlo, rhi = _boxes(rng, n, 0.0, 10.0, 0.3)
    alo, ahi = _boxes(rng, n, -math.pi, math.pi, 0.3)
    lo, hi = np.column_stack([rlo, alo]), np.column_stack([rhi, ahi])
    ilo, ihi, jlo, jhi, cut = imap.image_jac(lo, hi)
    bad = 0
    for _ in range(per):
        z = lo + rng.uniform(size=lo.shape) * (hi - lo)
        v = f(z, p)
        # alpha' holds modulo 2 pi where an atan2 met its branch cut, exactly elsewhere
        near = v[:, 1] + 2 * math.pi * np.round((0.5 * (ilo[:, 1] + ihi[:, 1]) - v[:, 1]) / (2 * math.pi))
        v[:, 1] = np.where(cut, near, v[:, 1])
        bad += np.sum(~np.all(_inside(v, ilo, ihi), axis=1))
        J = f.jac(z, p)
        ok = np.all(_inside(J, jlo, jhi) | np.isnan(J), axis=(1, 2)) | cut
        bad += np.sum(~ok)
    assert bad == 0


#: Rounding of the float reference orbit: after 40 steps it may sit a few 1e-15 off the exact
#: orbit, and enclosures near the rest point contract to widths of 1e-15 (measured: misses of
#: 8e-16 at alpha ~ 1e-10 with enclosure widths 2e-15 before this slack).
FLOAT_SLACK = 1e-12


def _tiny_box_misses(veh, dt_float, n=2000, steps=40, seed=0):
    """Tiny boxes (width 1e-7) through ``steps`` interval steps of dt = 0.05; count the boxes
    whose float orbit (with ``dt_float``) leaves the enclosure at some step."""
    f = reduced_map(veh)
    imap = IntervalMap(f, map_params(veh, 0.05))
    rng = np.random.default_rng(seed)
    lo = np.column_stack([rng.uniform(0.5, 7.0, n), rng.uniform(-math.pi, math.pi, n)])
    hi = lo + 1e-7
    z = 0.5 * (lo + hi)
    pf = map_params(veh, dt_float)
    record: list = []
    push_batch(imap, lo, hi, k_max=steps, r_max=1e9, target=None, max_growth=1e12, record=record)
    miss = np.zeros(n, bool)
    for act, elo, ehi in record:  # step k: the enclosure of every cell still iterated
        z = f(z, pf)
        zk = z[act]
        za = zk[:, 1] + 2 * math.pi * np.round((0.5 * (elo[:, 1] + ehi[:, 1]) - zk[:, 1]) / (2 * math.pi))
        # the float orbit is itself rounded (about 1e-16 per step): a miss is a point more than
        # FLOAT_SLACK outside (the broken map below misses by about 1e-4 per step)
        t = FLOAT_SLACK
        out = (zk[:, 0] < elo[:, 0] - t) | (zk[:, 0] > ehi[:, 0] + t) | (za < elo[:, 1] - t) | (za > ehi[:, 1] + t)
        miss[act[out]] = True
    assert len(record) == steps
    return int(miss.sum())


@pytest.mark.slow
@pytest.mark.parametrize("kind", ["linear", "rbf"])
def test_tiny_boxes_through_40_steps_contain_the_float_orbit(kind):
    assert _tiny_box_misses(_veh(kind), 0.05, n=20_000 if kind == "linear" else 5_000) == 0


def test_tiny_boxes_catch_a_broken_map():
    # the float orbit with dt = 0.0499 instead of 0.05: tiny boxes see it at once
    assert _tiny_box_misses(_veh("linear"), 0.0499, n=200, steps=10) > 150


def test_tiny_boxes_hold_for_the_true_map_fast():
    assert _tiny_box_misses(_veh("linear"), 0.05, n=300, steps=15) == 0


@pytest.mark.slow
def test_tiny_boxes_against_an_exact_reference_orbit():
    """No slack: the reference orbit of each box centre is computed with 50 significant digits."""
    import mpmath

    veh = _veh("rbf")
    f = reduced_map(veh)
    p = map_params(veh, 0.05)
    imap = IntervalMap(f, p)
    fm = sp.lambdify((*f.state, *f.params), list(f.exprs), "mpmath")
    rng = np.random.default_rng(11)
    n = 60
    lo = np.column_stack([rng.uniform(0.5, 7.0, n), rng.uniform(-math.pi, math.pi, n)])
    lo[:20, 0] = rng.uniform(1.6, 1.9, 20)  # near the rest circle, where enclosures get thinnest
    lo[:20, 1] = rng.uniform(-0.05, 0.05, 20)
    hi = lo + 1e-7
    record: list = []
    push_batch(imap, lo, hi, k_max=40, r_max=1e9, target=None, max_growth=1e12, record=record)
    with mpmath.workdps(50):
        z = [[mpmath.mpf(float(a)) / 2 + mpmath.mpf(float(b)) / 2 for a, b in zip(lo[i], hi[i])] for i in range(n)]
        pm = [mpmath.mpf(float(v)) for v in p]
        bad = 0
        for act, elo, ehi in record:
            z = [list(fm(*zi, *pm)) for zi in z]
            for row, c in enumerate(act):
                r, a = z[c]
                mid = (elo[row, 1] + ehi[row, 1]) / 2
                a = a + 2 * mpmath.pi * mpmath.nint((mid - a) / (2 * mpmath.pi))
                ok = (mpmath.mpf(float(elo[row, 0])) <= r <= mpmath.mpf(float(ehi[row, 0]))
                      and mpmath.mpf(float(elo[row, 1])) <= a <= mpmath.mpf(float(ehi[row, 1])))
                bad += not ok
    assert len(record) == 40 and bad == 0
