"""The compiled engine's network enclosures (bvtheory.proofs._cnetwork): they enclose the float
network and the NumPy engine's enclosures, for every operation and activation with a C form, and
a policy's proof on the compiled engine agrees with the NumPy engine's."""

from __future__ import annotations

import math

import numpy as np
import pytest
from helpers import tanh_policy

import bvtheory as bv
from bvtheory import network
from bvtheory.network import NetworkPolicy, Program
from bvtheory.proofs import _cengine
from bvtheory.proofs._interval_map import interval_map
from bvtheory.proofs._lohner import Disc, PushSettings
from bvtheory.proofs._reduced_map import map_params, reduced_map

S = bv.inverse_square()


def _program(act: str, seed: int, hidden: int = 12) -> Program:
    """A random 2-h-h-2 program through ``act`` and the other operations with a C form (sub,
    addc, mulc, clip, concat, slice), so that every one is exercised."""
    rng = np.random.default_rng(seed)
    h = hidden
    ops = [["affine", 0, rng.normal(0, 0.8, (h, 2)).tolist(), rng.normal(0, 0.5, h).tolist()],   # 1
           ["act", 1, act],                                                                      # 2
           ["mulc", 2, rng.uniform(0.5, 1.5, h).tolist()],                                       # 3
           ["addc", 3, rng.normal(0, 0.2, h).tolist()],                                          # 4
           ["affine", 4, (rng.normal(0, 1, (h, h)) / math.sqrt(h)).tolist(), None],              # 5
           ["act", 5, act],                                                                      # 6
           ["slice", 6, 0, h // 2],                                                              # 7
           ["slice", 6, h // 2, h],                                                              # 8
           ["sub", 7, 8],                                                                        # 9
           ["concat", [9, 7]],                                                                   # 10
           ["affine", 10, rng.normal(0, 0.3, (2, h)).tolist(), [0.1, -0.1]],                     # 11
           ["clip", 11, [-5.0, -5.0], [5.0, 5.0]]]                                               # 12
    return Program(ops)


def _boxes(n: int, seed: int) -> tuple[np.ndarray, np.ndarray]:
    rng = np.random.default_rng(seed)
    c = rng.uniform(-1, 5, (n, 2))
    w = 10 ** rng.uniform(-12, 0, (n, 2))
    return c - w, c + w


@pytest.mark.parametrize("act", ["tanh", "sigmoid", "relu", "softplus", "identity"])
def test_the_c_enclosures_contain_the_float_network_and_the_numpy_enclosures(act):
    prog = _program(act, seed=3)
    lo, hi = _boxes(2000, seed=4)
    c = _cengine.network_enclosure(prog, lo, hi)
    if c is None:
        pytest.skip("no C compiler")
    a = prog.enclose_derivatives(lo, hi)
    rng = np.random.default_rng(6)
    for _ in range(3):   # random points of the boxes (and their corners): value, gradient, Hessian
        x = lo + (hi - lo) * rng.uniform(size=lo.shape)
        for v, (el, eh) in zip(prog.forward(x, 2), ((c[0], c[1]), (c[2], c[3]), (c[4], c[5]))):
            known = ~np.isnan(el)
            assert np.all((el[known] <= v[known]) & (v[known] <= eh[known]))
    # boxes wider than 1e-11 (narrower ones, 2^-40 (1 + |c|): a radius by row sums, no
    # mean-value forms; wider in absolute terms by at most 1e-9)
    wide = (hi - lo).max(axis=1) > 1e-11
    for k in (0, 2, 4):   # the NumPy engine's enclosures' midpoints; widths alike
        known = ~(np.isnan(a[k]) | np.isnan(c[k]))
        m = 0.5 * (a[k] + a[k + 1])[known]
        assert np.all((c[k][known] <= m) & (m <= c[k + 1][known]))
        wa, wc = (a[k + 1] - a[k]), (c[k + 1] - c[k])
        sel = known & wide.reshape((-1,) + (1,) * (known.ndim - 1))
        # within 5%, or rounding-level absolute (slopes as 1 - y^2 and y (1 - y) of the value's
        # enclosure, accurate to an ulp of 1 where NumPy's are relative)
        assert np.all(wc[sel] <= 1.05 * wa[sel] + 1e-10 * (1 + np.abs(a[k][sel])))
        thin = known & ~wide.reshape((-1,) + (1,) * (known.ndim - 1))
        assert np.all(wc[thin] - wa[thin] <= 1e-9 * (1 + np.abs(a[k][thin])))
        assert np.mean(np.isnan(c[k])) <= np.mean(np.isnan(a[k])) + 0.01
    if act == "relu":   # the kinks: an unbounded curvature is unknown, as in NumPy
        assert np.isnan(c[4]).any()


@pytest.mark.parametrize("act", ["tanh", "sigmoid", "relu", "softplus", "identity"])
def test_the_c_diagonal_enclosures_contain_the_float_network_and_the_numpy_ones(act):
    """The outputs at equal readings u_i(s) = v_i(s, s), u', u'' (one forward-mode direction
    (1, 1)): every order and needed order of the compiled form holds the float network at random
    points and the NumPy enclosure's midpoint, as narrow within 5% (or rounding-level absolute)."""
    prog = _program(act, seed=3)
    lo, hi = (b[:, 0] for b in _boxes(2000, seed=5))
    a = prog.enclose_diagonal(lo, hi)
    rng = np.random.default_rng(8)
    wide = (hi - lo) > 1e-11
    for order, needed in ((2, 2), (2, 1), (1, 1), (1, 0)):
        c = _cengine.diagonal_enclosure(prog, lo, hi, order, needed)
        if c is None:
            pytest.skip("no C compiler")
        for _ in range(3):
            x = lo + (hi - lo) * rng.uniform(size=lo.shape)
            v, g, h = prog.forward(np.column_stack([x, x]), 2)
            for k, u in enumerate((v, g.sum(axis=-1), h.sum(axis=(-2, -1)))):
                known = ~np.isnan(c[2 * k])
                assert np.all((c[2 * k][known] <= u[known]) & (u[known] <= c[2 * k + 1][known]))
        for k in range(order + 1):
            known = ~(np.isnan(a[2 * k]) | np.isnan(c[2 * k]))
            m = 0.5 * (a[2 * k] + a[2 * k + 1])[known]
            assert np.all((c[2 * k][known] <= m) & (m <= c[2 * k + 1][known]))
            if order == 2:
                wa, wc = a[2 * k + 1] - a[2 * k], c[2 * k + 1] - c[2 * k]
                sel = known & wide[:, None]
                assert np.all(wc[sel] <= 1.05 * wa[sel] + 1e-10 * (1 + np.abs(a[2 * k][sel])))
                assert np.mean(np.isnan(c[2 * k])) <= np.mean(np.isnan(a[2 * k])) + 0.01
        assert np.isnan(c[4]).all() == (order == 1)


def test_a_broken_c_diagonal_enclosure_would_be_caught():
    """The test above can fail: a network 1e-6 off the float network's weights misses it."""
    prog = _program("tanh", seed=3)
    ops = prog.to_list()
    ops[0][2][0][0] += 1e-6
    lo, hi = (b[:, 0] for b in _boxes(2000, seed=5))
    c = _cengine.diagonal_enclosure(Program(ops), lo, hi)
    if c is None:
        pytest.skip("no C compiler")
    x = 0.5 * (lo + hi)
    v = prog.forward(np.column_stack([x, x]), 0)[0]
    assert np.sum((v < c[0]) | (v > c[1])) > 100


def _within_boxes(n: int, seed: int) -> tuple[np.ndarray, ...]:
    """Boxes of readings (s_l, s_r) and the boxes (s_l, hull(s_r, s_l)) that contain them, as the
    Jacobian program meets them (the two readings of nearby sensors: s_r within +-0.05 of s_l)."""
    rng = np.random.default_rng(seed)
    c = rng.uniform(-1, 5, (n, 1)) + np.column_stack([np.zeros(n), rng.uniform(-0.05, 0.05, n)])
    w = 10 ** rng.uniform(-12, -1, (n, 2))
    lo, hi = c - w, c + w
    slo, shi = lo.copy(), hi.copy()
    slo[:, 1], shi[:, 1] = np.minimum(lo[:, 0], lo[:, 1]), np.maximum(hi[:, 0], hi[:, 1])
    return lo, hi, slo, shi


@pytest.mark.parametrize("act", ["tanh", "sigmoid", "relu", "softplus", "identity"])
def test_a_pair_of_enclosures_holds_the_float_network_nearly_as_narrow_as_each_box_s_own(act):
    """The enclosures over a box and over a box that contains it from one order-2 pass (the
    mean-value forms about the smaller box's centre) hold the float network at random points of
    each box and the NumPy pair's midpoints; for a smooth network the smaller box's value and
    gradient are nearly as narrow as its own enclosure's (measured medians 1.00 and 1.05-1.20),
    the containing box's value and gradient as narrow as its own's within 5% in the median."""
    prog = _program(act, seed=3)
    lo, hi, slo, shi = _within_boxes(2000, seed=9)
    pair = _cengine.pair_enclosure(prog, lo, hi, slo, shi)
    if pair is None:
        pytest.skip("no C compiler")
    ref = prog.enclose_pair(lo, hi, slo, shi)
    rng = np.random.default_rng(10)
    for (a, b), c, r in zip(((lo, hi), (slo, shi)), pair, ref):
        for _ in range(3):
            x = a + (b - a) * rng.uniform(size=a.shape)
            for v, (el, eh) in zip(prog.forward(x, 2), ((c[0], c[1]), (c[2], c[3]), (c[4], c[5]))):
                known = ~np.isnan(el)
                assert np.all((el[known] <= v[known]) & (v[known] <= eh[known]))
        for k in (0, 2, 4):
            known = ~(np.isnan(r[k]) | np.isnan(c[k]))
            m = 0.5 * (r[k] + r[k + 1])[known]
            assert np.all((c[k][known] <= m) & (m <= c[k + 1][known]))
    if act in ("relu", "identity"):   # (unbounded curvature at the kinks; exact where linear)
        return
    wide = (hi - lo).max(axis=1) > 1e-11
    for (a, b), c, bounds in zip(((lo, hi), (slo, shi)), pair, ((1.02, 1.3), (1.05, 1.05))):
        own = _cengine.network_enclosure(prog, a, b)
        assert own is not None
        for k, bound in zip((0, 2), bounds):
            known = ~(np.isnan(own[k]) | np.isnan(c[k])) & wide.reshape((-1,) + (1,) * (own[k].ndim - 1))
            ratio = (c[k + 1] - c[k])[known] / (own[k + 1] - own[k])[known]
            assert np.median(ratio) < bound


def test_a_pair_whose_box_is_not_contained_would_be_caught():
    """The test above can fail: containing boxes shifted off the boxes do not enclose them."""
    prog = _program("tanh", seed=3)
    lo, hi, slo, shi = _within_boxes(2000, seed=9)
    shift = 0.5 * (shi - slo) + 1e-3
    lo2, hi2 = lo + shift * [0, 1], hi + shift * [0, 1]
    pair = _cengine.pair_enclosure(prog, lo2, hi2, slo, shi)
    if pair is None:
        pytest.skip("no C compiler")
    v = prog.forward(hi2, 0)[0]
    c = pair[0]
    assert np.sum((v < c[0]) | (v > c[1])) > 100


@pytest.mark.parametrize("act", ["tanh", "sigmoid", "softplus"])
def test_a_pair_that_encloses_the_diagonal_keeps_its_pair_s_bits_and_holds_the_outputs_at_equal_readings(act):
    """A pair whose pass over the containing box also carries the direction (1, 1): the pair's
    slots are the same bits as without it, and what the diagonal function returns for s_l after it
    (its kept lane batches) holds the float network's u, u', u'' at (x, x), x in s_l, and the NumPy
    reference's midpoints (Program.enclose_pair with ``diagonal``), u and u' within 1.5x the
    diagonal function's own width in the median; with a containing box that does not hold s_l,
    NaN (the test can fail)."""
    prog = _program(act, seed=3)
    lo, hi, slo, shi = _within_boxes(2000, seed=9)
    plain = _cengine.pair_enclosure(prog, lo, hi, slo, shi)
    if plain is None:
        pytest.skip("no C compiler")
    got = _cengine.pair_enclosure(prog, lo, hi, slo, shi, diagonal=True)
    assert got is not None
    for t in range(2):
        for a, b in zip(plain[t], got[t]):
            assert np.array_equal(a, b, equal_nan=True)
    d, ref = got[2], prog.enclose_pair(lo, hi, slo, shi, diagonal=True)[2]
    assert not np.isnan(np.array(d)).any()
    rng = np.random.default_rng(14)
    for x in (lo[:, 0], hi[:, 0], *(lo[:, 0] + (hi[:, 0] - lo[:, 0]) * rng.uniform(size=len(lo)) for _ in range(3))):
        v, g, h = prog.forward(np.column_stack([x, x]), 2)
        for k, u in enumerate((v, g.sum(axis=-1), h.sum(axis=(-2, -1)))):
            assert np.all((d[2 * k] <= u) & (u <= d[2 * k + 1]))
    alone = _cengine.diagonal_enclosure(prog, lo[:, 0], hi[:, 0], 2, 1)
    assert alone is not None
    for k in range(3):
        m = 0.5 * (ref[2 * k] + ref[2 * k + 1])
        assert np.all((d[2 * k] <= m) & (m <= d[2 * k + 1]))
        if k < 2:
            assert np.median((d[2 * k + 1] - d[2 * k]) / (alone[2 * k + 1] - alone[2 * k])) < 1.5
    off = slo.copy()
    off[:, 1] = lo[:, 0] + 0.5 * (hi[:, 0] - lo[:, 0])
    bad = _cengine.pair_enclosure(prog, lo, hi, off, shi, diagonal=True)
    assert bad is not None and np.isnan(bad[2][0]).all()


@pytest.mark.parametrize("ratio", [None, 0.0, 2.0, 1e300])
@pytest.mark.parametrize("act", ["tanh", "sigmoid", "softplus"])
def test_the_diagonal_s_centre_from_the_pair_holds_the_outputs_at_equal_readings(act, ratio, monkeypatch):
    """The centre (c, c) of the mean-value forms of a pair's outputs at equal readings (c the
    centre of s_l), from the pair's centre pass and its containing box's gradient and Hessian
    (bvtheory.network.CENTRE_RATIO: where that u'(c) is narrow enough; else, and with None, the
    pass at (c, c)): what the diagonal function returns for the point c after the pair holds the
    float network's u(c) and u'(c) and the NumPy reference's midpoints (its fourth tuple), also
    where the containing box does not hold s_l (there the pass at (c, c))."""
    monkeypatch.setattr(network, "CENTRE_RATIO", ratio)
    prog = _program(act, seed=3)
    lo, hi, slo, shi = _within_boxes(2000, seed=9)
    got = _cengine.pair_enclosure(prog, lo, hi, slo, shi, diagonal=True)
    if got is None:
        pytest.skip("no C compiler")
    e = got[3]
    c = 0.5 * (lo[:, 0] + hi[:, 0])
    v, g, _ = prog.forward(np.column_stack([c, c]), 2)
    assert not np.isnan(np.array(e[:4])).any()
    for k, u in enumerate((v, g.sum(axis=-1))):
        assert np.all((e[2 * k] <= u) & (u <= e[2 * k + 1]))
    ref = prog.enclose_pair(lo, hi, slo, shi, diagonal=True)[3]
    if ratio is None:
        assert ref is None
    else:
        for k in range(2):
            m = 0.5 * (ref[2 * k] + ref[2 * k + 1])
            assert not np.isnan(m).any()
            assert np.all((e[2 * k] <= m) & (m <= e[2 * k + 1]))
    off = slo.copy()
    off[:, 1] = lo[:, 0] + 0.5 * (hi[:, 0] - lo[:, 0])
    bad = _cengine.pair_enclosure(prog, lo, hi, off, shi, diagonal=True)
    assert bad is not None and np.isnan(bad[2][0]).all()
    for k, u in enumerate((v, g.sum(axis=-1))):   # (there: the pass at (c, c))
        assert np.all((bad[3][2 * k] <= u) & (u <= bad[3][2 * k + 1]))


def test_the_diagonal_s_centre_from_the_pair_holds_the_network_and_its_pass_is_left_out_where_it_can_be():
    """The derived centre (bvtheory.network._diagonal_centre) holds the float network's u(c) and
    u'(c); the reference takes the pass at (c, c) in some boxes and the derived centre in the
    others at the default ratio (the test can fail either way)."""
    prog = _program("tanh", seed=3)
    lo, hi, slo, shi = _within_boxes(2000, seed=9)
    c = 0.5 * (lo[:, 0] + hi[:, 0])
    own = prog._propagate2(np.column_stack([c, c]), np.column_stack([c, c]), 1, np.ones((2, 1)))
    with np.errstate(all="ignore"):
        m = 0.5 * (lo + hi)
        centre = prog._propagate2(m, m, 1)
        sup = prog.enclose_pair(lo, hi, slo, shi)[1]
        derived = network._diagonal_centre(centre, sup, c, m)
    assert np.all(np.isfinite(np.array(derived)))
    v, g, _ = prog.forward(np.column_stack([c, c]), 1)
    for k, u in enumerate((v, g.sum(axis=-1))):
        assert np.all((derived[2 * k] <= u) & (u <= derived[2 * k + 1]))
    ref = prog.enclose_pair(lo, hi, slo, shi, diagonal=True)[3]
    by_pass = np.all((ref[2] == own[2][..., 0]) & (ref[3] == own[3][..., 0]), axis=1)
    assert 0 < by_pass.sum() < len(by_pass)


def test_an_order_1_enclosure_in_s_r_alone_is_the_full_pass_s_value_and_d_r_columns():
    """Readers of d_r v only (the image program's policy slope): the pass in s_r alone gives the
    same bits as the pass in both readings in the value and d_r v (forward-mode columns do not
    interact), the other slots unknown."""
    prog = _program("tanh", seed=3)
    lo, hi = _boxes(2000, seed=12)
    full = _cengine.network_enclosure(prog, lo, hi, 1, 1, value=False)
    if full is None:
        pytest.skip("no C compiler")
    right = _cengine.network_enclosure(prog, lo, hi, 1, 1, value=False, right=True)
    assert right is not None
    for k in (0, 1):
        assert np.array_equal(right[k], full[k], equal_nan=True)
    for k in (2, 3):
        assert np.array_equal(right[k][:, :, 1], full[k][:, :, 1], equal_nan=True)
        assert np.isnan(right[k][:, :, 0]).all() and not np.isnan(full[k][:, :, 0]).all()
    assert np.isnan(right[4]).all()


def test_a_broken_c_enclosure_would_be_caught():
    """The test above can fail: a network whose weights differ by 1e-6 from the float network's
    is not enclosed at some of the narrow boxes."""
    prog = _program("tanh", seed=3)
    ops = prog.to_list()
    ops[0][2][0][0] += 1e-6
    lo, hi = _boxes(2000, seed=4)
    c = _cengine.network_enclosure(Program(ops), lo, hi)
    if c is None:
        pytest.skip("no C compiler")
    v = prog.forward(0.5 * (lo + hi), 0)[0]
    assert np.sum((v < c[0]) | (v > c[1])) > 100


_policy = tanh_policy


def test_the_c_engine_images_of_a_policy_enclose_the_float_map_as_narrow_as_numpy():
    veh = bv.Vehicle(S, _policy())
    imap = interval_map(reduced_map(veh), map_params(veh, 0.05))
    assert _cengine.c_translatable(imap)
    eng = _cengine.make_engine(imap, PushSettings(k_max=5, max_growth=1e12, region=Disc(1e9), target=None), "c")
    if eng.name != "c":
        pytest.skip("no C compiler")
    rng = np.random.default_rng(1)
    n = 1500
    lo = np.column_stack([rng.uniform(0.5, 7.0, n), rng.uniform(-math.pi, math.pi, n)])
    hi = lo + 10 ** rng.uniform(-8, -1, (n, 2))
    a, c = imap.image_jac(lo, hi), eng.image_jac(lo, hi)
    f = reduced_map(veh)
    p = map_params(veh, 0.05)
    for _ in range(4):
        z = lo + (hi - lo) * rng.uniform(size=lo.shape)
        fz, J = f(z, p), f.jac(z, p)
        assert np.all((c[0] - 1e-12 <= fz) & (fz <= c[1] + 1e-12))
        assert np.all((c[2] - 1e-9 <= J) & (J <= c[3] + 1e-9))
    for k in (0, 2):
        m = 0.5 * (a[k] + a[k + 1])
        assert np.all((c[k] <= m) & (m <= c[k + 1]))
        assert np.median((c[k + 1] - c[k]) / (a[k + 1] - a[k])) < 1.01
    ia, ic = imap.image(lo, hi), eng.image(lo, hi)
    assert np.all((ic[0] <= 0.5 * (ia[0] + ia[1])) & (0.5 * (ia[0] + ia[1]) <= ic[1]))


def test_the_centre_image_of_a_policy_by_the_plain_form_holds_the_float_map_as_narrow_as_both_forms():
    """At a point the push images the frame's centre by the plain form alone: on random centres
    (both engines) it holds the float map and is as narrow as the two forms' intersection, to a
    few ulps (the second form alone is some 1e10 times wider there in the heading)."""
    veh = bv.Vehicle(S, _policy())
    f, p = reduced_map(veh), map_params(veh, 0.05)
    imap = interval_map(f, p)
    assert imap.prog_c is not None and imap.n_forms == 2
    lin = bv.Vehicle(S, bv.linear(s0=3.0))   # (a connection's centres keep both forms: it gains ~2%)
    assert interval_map(reduced_map(lin), map_params(lin, 0.05)).prog_c is None
    rng = np.random.default_rng(5)
    n = 2000
    c = np.column_stack([rng.uniform(0.05, 7.0, n), rng.uniform(-math.pi, math.pi, n)])
    fz = f(c, p)
    ulp = np.spacing(np.abs(fz))
    eng = _cengine.make_engine(imap, PushSettings(k_max=5, max_growth=1e12, region=Disc(1e9), target=None), "c")
    for e in (imap, *([eng] if eng.name == "c" else [])):
        lo, hi, cut = e.centre_image(c, c)
        mlo, mhi, mcut = e.image(c, c)
        ok = ~(cut | mcut)
        assert ok.mean() > 0.95
        assert np.all((lo[ok] <= fz[ok]) & (fz[ok] <= hi[ok]))
        w, wm = (hi - lo)[ok], (mhi - mlo)[ok]
        assert np.all(w <= wm + 8 * ulp[ok]) and np.median(w / wm) == 1.0
        assert np.all(w <= 1e-11)   # rounding-level


def test_a_policy_s_proof_on_the_c_engine_agrees_with_the_numpy_engine():
    veh = bv.Vehicle(S, _policy())
    c = bv.prove_basin(veh, resolution=8, max_depth=1)
    if c.stats["engine"] != "c":
        pytest.skip("no C compiler")
    n = bv.prove_basin(veh, resolution=8, max_depth=1, backend="numpy")
    assert n.stats["engine"] == "numpy"
    assert np.array_equal(c.label, n.label) and c.stats["steps"] == n.stats["steps"]


def test_a_policy_s_jacobian_program_encloses_w_s_s_in_the_pair_s_pass_and_not_again():
    """The Jacobian program of a smooth policy's reduced map calls one pair that also encloses the
    outputs at equal readings over s_l (the mean-value node of W(s, s) and its derivative beside it
    find them), on both engines; a second batch with the same s_l and another containing box gets
    the second pair's diagonal (what is found does not depend on what was enclosed before)."""
    import re

    from bvtheory.proofs import _numpy_intervals as iv

    veh = bv.Vehicle(S, _policy())
    imap = interval_map(reduced_map(veh), map_params(veh, 0.05))
    assert iv.DIAGONAL_IN_PAIR and any(c[2] for c in imap.prog_fj._containing.values())
    source, _ = _cengine._map_sources(imap)
    fj = source[source.index("void prog_fj("):]
    assert re.search(r"net_n\d+_d\d+_pair\(", fj) and not re.search(r"net_n\d+_pair\(", fj)
    prog = _program("tanh", seed=3)
    L = _cengine.LANES
    lo, hi, slo, shi = _within_boxes(L, seed=21)
    wider = shi.copy()
    wider[:, 1] += 0.5
    a = _cengine.pair_enclosure(prog, np.vstack([lo, lo]), np.vstack([hi, hi]), np.vstack([slo, slo]),
                                np.vstack([wider, shi]), diagonal=True)
    if a is None:
        pytest.skip("no C compiler")
    b = _cengine.pair_enclosure(prog, lo, hi, slo, shi, diagonal=True)
    assert b is not None
    for x, y in zip(a[2], b[2]):
        assert np.array_equal(x[L:], y, equal_nan=True)
    assert np.any(a[2][3][:L] - a[2][2][:L] > b[2][3] - b[2][2])


def test_a_network_without_a_c_form_runs_on_the_numpy_engine():
    ops = _policy().program.to_list()
    ops.append(["mul", 5, 5])            # v^2: an elementwise product of vectors has no C form
    ops.append(["mulc", 6, [0.1, 0.1]])
    ops.append(["add", 7, 5])
    veh = bv.Vehicle(S, NetworkPolicy(ops))
    imap = interval_map(reduced_map(veh), map_params(veh, 0.05))
    assert not _cengine.c_translatable(imap)


@pytest.mark.parametrize("act, y_star", [("tanh", 1 / math.sqrt(3)), ("tanh", -1 / math.sqrt(3)),
                                         ("sigmoid", 0.5 - math.sqrt(3) / 6), ("sigmoid", 0.5 + math.sqrt(3) / 6),
                                         ("softplus", 0.5)])
def test_the_curvature_s_extremum_is_enclosed(act, y_star):
    """Boxes around the point where the activation's second derivative is extremal (tanh'' at
    tanh = -+1/sqrt(3), sigmoid'' at sigmoid = 1/2 -+ sqrt(3)/6, softplus'' = sigmoid' at 0): the
    Hessian's enclosure holds the float value there (random points rarely land on it)."""
    z_star = {"tanh": math.atanh, "sigmoid": lambda y: math.log(y / (1 - y)), "softplus": lambda y: 0.0}[act](y_star)
    prog = Program([["affine", 0, [[1.0, 0.0]], [0.0]], ["act", 1, act], ["affine", 2, [[1.0], [-1.0]], [0.0, 0.0]]])
    rng = np.random.default_rng(8)
    w = 10 ** rng.uniform(-6, -1, 200)
    lo = np.column_stack([z_star - w * rng.uniform(0, 1, 200), np.zeros(200)])
    hi = np.column_stack([z_star + w * rng.uniform(0, 1, 200), np.zeros(200)])
    c = _cengine.network_enclosure(prog, lo, hi)
    if c is None:
        pytest.skip("no C compiler")
    h = prog.forward(np.array([[z_star, 0.0]]), 2)[2][0, :, 0, 0]      # (v_0, v_1)'' at the extremum
    assert np.all((c[4][:, :, 0, 0] <= h) & (h <= c[5][:, :, 0, 0]))


def _tanh_arguments(rng: np.random.Generator) -> np.ndarray:
    """Arguments for tanh: log-uniform from the subnormals to 1e300 (both signs), uniform on
    [-20, 20], near bv_tanh's switch at |x| = 0.55, and +-0, the smallest subnormal, the largest double."""
    big = np.finfo(float).max
    tiny = np.array([0.0, -0.0, 5e-324, -5e-324, 2.0**-1022, -(2.0**-1022), big, -big])
    logu = rng.choice([-1.0, 1.0], 1500) * 10.0 ** rng.uniform(-323, 300, 1500)
    near0 = rng.choice([-1.0, 1.0], 1000) * 10.0 ** rng.uniform(-20, 0, 1000)
    uni = rng.uniform(-20, 20, 1000)
    switch = 0.55 + rng.uniform(-1e-6, 1e-6, 500) * rng.choice([-1.0, 1.0], 500)
    return np.concatenate([tiny, logu, near0, uni, switch, -switch])


def test_the_compiled_tanh_enclosure_holds_mpmath_s_tanh():
    """The value, slope and curvature enclosures of tanh (bvtheory/elementary.h's bv_tanh widened
    by 2^-44) over point boxes and boxes between two arguments contain tanh, 1 - tanh^2 and
    -2 tanh (1 - tanh^2) at 200 bits (mpmath), at 5,000 arguments from the subnormals to the
    largest double; a point box's value is at most 2^-42 |tanh| + 2^-999 wide."""
    mpmath = pytest.importorskip("mpmath")
    mpmath.mp.prec = 200
    prog = Program([["act", 0, "tanh"]])
    rng = np.random.default_rng(12)
    x = _tanh_arguments(rng)
    with np.errstate(over="ignore"):
        y = np.where(rng.uniform(size=x.size) < 0.5, x, x + np.abs(x) * 10.0 ** rng.uniform(-16, -1, x.size))
    y[:8] = x[:8]   # (the largest double has no larger neighbour)
    lo, hi = np.column_stack([x, x]), np.column_stack([x, y])     # lane 0: a point; lane 1: [x, y]
    c = _cengine.network_enclosure(prog, lo, hi)
    if c is None:
        pytest.skip("no C compiler")
    vl, vh, gl, gh, hl, hh = c
    assert not np.isnan(vl[:, 0]).any()
    for k in range(x.size):
        for lane, (a, b) in enumerate(((x[k], x[k]), (x[k], y[k]))):
            ta, tb = mpmath.tanh(mpmath.mpf(float(a))), mpmath.tanh(mpmath.mpf(float(b)))
            assert mpmath.mpf(float(vl[k, lane])) <= ta and tb <= mpmath.mpf(float(vh[k, lane])), (a, b)
            if lane == 0:
                s, q = 1 - ta**2, -2 * ta * (1 - ta**2)
                assert mpmath.mpf(float(gl[k, 0, 0])) <= s <= mpmath.mpf(float(gh[k, 0, 0])), a
                assert mpmath.mpf(float(hl[k, 0, 0, 0])) <= q <= mpmath.mpf(float(hh[k, 0, 0, 0])), a
    t = np.tanh(x)
    assert np.all(vh[:, 0] - vl[:, 0] <= 2.0**-42 * np.abs(t) + 2.0**-999)


def test_the_compiled_tanh_enclosure_does_not_depend_on_the_lane_batch():
    """The tanh bounds evaluate only the small branch where all eight entries of a vector lie
    below the switch at 0.55, both branches elsewhere: the enclosure of each box is the same bits
    whether its lane batch holds only small arguments (sorted by size), only large ones, or a mix
    (shuffled); and an end beyond |z| = 20, where the large branch's argument is clamped, gives +-1
    widened like tanh's value there."""
    prog = Program([["act", 0, "tanh"]])
    rng = np.random.default_rng(21)
    x = np.concatenate([_tanh_arguments(rng), [20.0, -20.0, 20.5, -20.5, 1e3, -1e3]])
    with np.errstate(over="ignore"):
        y = np.where(rng.uniform(size=x.size) < 0.5, x, x + np.abs(x) * 10.0 ** rng.uniform(-16, -1, x.size))
    y[:8] = x[:8]
    y = np.maximum(x, y)
    order = np.argsort(np.abs(x), kind="stable")
    shuffle = rng.permutation(x.size)
    results = []
    for perm in (order, shuffle):
        lo, hi = np.column_stack([x, x])[perm], np.column_stack([x, y])[perm]
        c = _cengine.network_enclosure(prog, lo, hi)
        if c is None:
            pytest.skip("no C compiler")
        inv = np.argsort(perm)
        results.append([np.asarray(a)[inv] for a in c])
    for a, b in zip(*results):
        np.testing.assert_array_equal(a, b)
    vl, vh = results[0][0], results[0][1]
    far = np.abs(x) >= 20.0
    assert np.all(vl[far, 0] <= np.tanh(x[far])) and np.all(np.tanh(x[far]) <= vh[far, 0])
    assert np.all(vh[far, 0] - vl[far, 0] <= 2.0**-42)


def test_a_repeated_lane_batch_is_reused_only_when_every_bit_is_the_same():
    """The enclosure functions keep their last lane batches: a batch that repeats one of them
    gets its enclosure again; a batch that differs in one lane's bound (there, 1e-3 wide -> 1 wide)
    gets its own, which holds the float network on the wider box."""
    prog = _program("tanh", seed=5)
    L = _cengine.LANES
    lo, hi = _boxes(L, seed=9)
    hi = lo + 1e-3
    lo2, hi2 = lo.copy(), hi.copy()
    hi2[3, 0] = lo2[3, 0] + 1.0
    a_lo, a_hi = np.vstack([lo, lo, lo2, lo]), np.vstack([hi, hi, hi2, hi])
    c = _cengine.network_enclosure(prog, a_lo, a_hi)
    if c is None:
        pytest.skip("no C compiler")
    for k in range(6):
        assert np.array_equal(c[k][:L], c[k][L:2 * L], equal_nan=True)
        assert np.array_equal(c[k][:L], c[k][3 * L:], equal_nan=True)
    assert c[1][2 * L + 3, 0] - c[0][2 * L + 3, 0] > c[1][3, 0] - c[0][3, 0]
    x = lo2 + (hi2 - lo2) * np.random.default_rng(2).uniform(size=(2000, L, 2))
    v = prog.forward(x.reshape(-1, 2), 0)[0].reshape(2000, L, 2)
    assert np.all((c[0][2 * L:3 * L] <= v) & (v <= c[1][2 * L:3 * L]))


def test_a_box_s_enclosure_does_not_depend_on_what_was_enclosed_before():
    """The centre of a box's mean-value form is kept with the lane batches and found again as a
    point box (the Jacobian program's order 2, value and gradient read): a batch of boxes and the
    batch of their centres get the same bits whether the centres come first, after the boxes, or
    after enough other batches that nothing is found; the boxes' enclosures hold the float network."""
    prog = _program("tanh", seed=5)
    L = _cengine.LANES
    lo, hi = _boxes(L, seed=11)
    c = 0.5 * (lo + hi)
    other_lo, other_hi = _boxes(4 * L, seed=12)
    first = _cengine.network_enclosure(prog, np.vstack([lo, c]), np.vstack([hi, c]), 2, needed=1)
    if first is None:
        pytest.skip("no C compiler")
    later = _cengine.network_enclosure(prog, np.vstack([c, other_lo, lo]), np.vstack([c, other_hi, hi]), 2,
                                       needed=1)
    alone = _cengine.network_enclosure(prog, np.vstack([other_lo, lo, other_lo, c]),
                                       np.vstack([other_hi, hi, other_hi, c]), 2, needed=1)
    for k in range(4):   # value and gradient (the Hessian of a point box is not computed: NaN)
        assert np.array_equal(first[k][:L], later[k][5 * L:], equal_nan=True)
        assert np.array_equal(first[k][:L], alone[k][4 * L:5 * L], equal_nan=True)
        assert np.array_equal(first[k][L:], later[k][:L], equal_nan=True)
        assert np.array_equal(first[k][L:], alone[k][9 * L:], equal_nan=True)
    assert np.all(np.isfinite(first[0][:L])) and np.all(np.isnan(first[4][L:]))
    x = lo + (hi - lo) * np.random.default_rng(3).uniform(size=(2000, L, 2))
    v, g, _ = prog.forward(x.reshape(-1, 2), 1)
    assert np.all((first[0][:L] <= v.reshape(2000, L, 2)) & (v.reshape(2000, L, 2) <= first[1][:L]))
    g = g.reshape(2000, L, 2, 2)
    assert np.all((first[2][:L] <= g) & (g <= first[3][:L]))


def test_a_64_wide_layer_s_single_precision_radii_hold_the_float_network_at_the_corners():
    """Through a 64 x 64 layer (the radius's dot products in single precision, their rounding
    bounded by (1 + gamma_64)) value, gradient and Hessian enclose the float network at the
    corners and random points of boxes up to 1 wide, at most 1e-3 wider than the NumPy engine's
    (relative; 2e-5 in the median) where both are known."""
    rng = np.random.default_rng(21)
    h = 64
    prog = Program([["affine", 0, rng.normal(0, 0.8, (h, 2)).tolist(), rng.normal(0, 0.5, h).tolist()],
                    ["act", 1, "tanh"],
                    ["affine", 2, (rng.normal(0, 1.5, (h, h)) / math.sqrt(h)).tolist(), rng.normal(0, 0.2, h).tolist()],
                    ["act", 3, "tanh"],
                    ["affine", 4, rng.normal(0, 0.3, (2, h)).tolist(), [0.1, -0.1]]])
    n = 1000
    c = rng.uniform(-1, 5, (n, 2))
    w = 10 ** rng.uniform(-6, 0, (n, 2))
    lo, hi = c - w, c + w
    enc = _cengine.network_enclosure(prog, lo, hi)
    if enc is None:
        pytest.skip("no C compiler")
    corners = [np.column_stack([(lo if a else hi)[:, 0], (lo if b else hi)[:, 1]]) for a in (0, 1) for b in (0, 1)]
    points = corners + [lo + (hi - lo) * rng.uniform(size=lo.shape) for _ in range(4)]
    for x in points:
        for v, (el, eh) in zip(prog.forward(x, 2), ((enc[0], enc[1]), (enc[2], enc[3]), (enc[4], enc[5]))):
            known = ~np.isnan(el)
            assert known.mean() > 0.99
            assert np.all((el[known] <= v[known]) & (v[known] <= eh[known]))
    ref = prog.enclose_derivatives(lo, hi)
    for k in (0, 2, 4):
        known = ~(np.isnan(ref[k]) | np.isnan(enc[k]))
        wa, wc = (ref[k + 1] - ref[k])[known], (enc[k + 1] - enc[k])[known]
        assert np.all(wc <= (1 + 1e-3) * wa + 1e-12 * (1 + np.abs(ref[k][known])))
        assert np.median(wc / wa) < 1 + 2e-5    # the single-precision bound: ~4e-6 wider radii
