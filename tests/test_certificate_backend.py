"""The checker's arithmetic: the compiled backend (C on IEEE intervals, arb for elementary
functions) and the Python backend (python-flint) enclose the exact values, agree with each other,
and the checker's own map is the model's Euler step."""

from __future__ import annotations

import math
import zlib

import numpy as np
import pytest
import sympy as sp

import bvtheory as bv
from bvtheory.certificates import _balls as B
from bvtheory.certificates import _compiled as C
from bvtheory.certificates import _interval_forms as Fm
from bvtheory.certificates import _tapes as T
from bvtheory.certificates._ball_map import BallMap, tapes

VEH = bv.Vehicle(bv.inverse_square(), bv.linear(3.0), delta=0.2, d=0.05)
x, y = sp.symbols("x y")
EXPRS = {"sin": sp.sin(x), "cos": sp.cos(x), "exp": sp.exp(x), "log": sp.log(x ** 2 + 1), "tanh": sp.tanh(x),
         "atan2": Fm.Ang(x, y), "hyp": Fm.Hyp(x, y), "prod": x * y - x / (y ** 2 + 1), "pow": (x - y) ** 3,
         "sqrt": sp.sqrt(x ** 2 + y ** 2 + 1), "erf": sp.erf(x), "abs": sp.Abs(x - y),
         # exact constants beyond 64 bits (products of short binary fractions can grow so)
         "bigrat": x * sp.Rational(2 ** 70 + 1, 3 * 2 ** 66) - sp.Integer(2 ** 66 + 1) / 2 ** 64}


@pytest.fixture(scope="module")
def programs():
    """The expressions compiled as extra programs of one compiled map (C) and as Python programs."""
    extra = {name: T.compile_tape([e], [x, y], []) for name, e in EXPRS.items()}
    m = C.compiled_map(VEH, 0.05, "r-alpha", extra)
    if m is None:
        pytest.skip("no C compiler")
    return m, {name: B.PyProgram(t, []) for name, t in extra.items()}


def _arb_at(name, px, py):
    """The exact value at a point, in arb at 100 bits (an independent evaluation)."""
    from flint import arb, ctx

    with ctx.workprec(100):
        X, Y = arb(float(px)), arb(float(py))
        return {"sin": X.sin(), "cos": X.cos(), "exp": X.exp(), "log": (X * X + 1).log(), "tanh": X.tanh(),
                "atan2": arb.atan2(Y, X), "hyp": (X * X + Y * Y).sqrt(), "prod": X * Y - X / (Y * Y + 1),
                "pow": (X - Y) ** 3, "sqrt": (X * X + Y * Y + 1).sqrt(), "erf": X.erf(), "abs": abs(X - Y),
                "bigrat": X * (arb(2 ** 70 + 1) / (3 * 2 ** 66)) - arb(2 ** 66 + 1) / 2 ** 64}[name]


def _contains(lo, hi, v, periodic=False):
    if periodic:
        m = round((0.5 * (lo + hi) - float(v.mid())) / (2 * math.pi))
        with B.flint().ctx.workprec(100):
            v = v + m * 2 * B.flint().arb.pi()
    return lo <= float(v.lower()) and float(v.upper()) <= hi


@pytest.mark.parametrize("name", list(EXPRS))
def test_compiled_enclosures_hold_at_random_points(programs, name):
    """Random boxes (widths 1e-9 to 2): the compiled enclosure holds the exact value at random
    points of the box; many nearby points exercise the anchors of the elementary functions."""
    m, _ = programs
    rng = np.random.default_rng(zlib.crc32(name.encode()))
    for trial in range(60):
        c = rng.uniform(-4, 4, 2)
        if name == "atan2" and trial % 2:
            c[0] = abs(c[0]) + 0.05          # the right half plane (the two-corner rule)
        w = 10.0 ** rng.uniform(-9, 0.3, 2)
        lo, hi = c - w, c + w
        olo, ohi, flags = m.eval(name, lo[None], hi[None])
        for _ in range(8):
            p = rng.uniform(lo, hi)
            v = _arb_at(name, *p)
            if name == "atan2" and (flags[0] & 1):
                continue                       # the box may hold the origin: the whole circle
            assert _contains(olo[0, 0], ohi[0, 0], v, name == "atan2"), (name, lo, hi, p, v, olo, ohi)
    pts = np.repeat(rng.uniform(0.3, 3, (10, 2)), 40, axis=0) + rng.uniform(-0.1, 0.1, (400, 2))
    olo, ohi, _ = m.eval(name, pts, pts)
    for i in range(0, 400, 7):
        v = _arb_at(name, *pts[i])
        assert _contains(olo[i, 0], ohi[i, 0], v, name == "atan2"), (name, pts[i], v, olo[i], ohi[i])
        assert ohi[i, 0] - olo[i, 0] <= 1e-13 * max(1.0, abs(float(v.mid())))


@pytest.mark.parametrize("name", list(EXPRS))
def test_the_two_backends_agree(programs, name):
    """Both backends give the exact range of the same interval program (to arb's 30-bit radii)."""
    from flint import arb

    m, py = programs
    rng = np.random.default_rng(7)
    for _ in range(40):
        c = rng.uniform(-3, 3, 2)
        w = 10.0 ** rng.uniform(-8, -0.5, 2)
        lo, hi = c - w, c + w
        olo, ohi, _ = m.eval(name, lo[None], hi[None])
        r = py[name]([arb.union(arb(lo[0]), arb(hi[0])), arb.union(arb(lo[1]), arb(hi[1]))])[0]
        if not r.is_finite():
            continue
        rl, rh = float(r.lower()), float(r.upper())
        tol = 1e-7 * (rh - rl) + 1e-13 * max(1.0, abs(rl), abs(rh))
        if name == "atan2":    # the lift may differ by 2 pi
            k = round((0.5 * (olo[0, 0] + ohi[0, 0]) - 0.5 * (rl + rh)) / (2 * math.pi))
            rl, rh = rl + 2 * math.pi * k, rh + 2 * math.pi * k
        assert abs(olo[0, 0] - rl) <= tol and abs(ohi[0, 0] - rh) <= tol, (name, lo, hi, olo, ohi, rl, rh)


def test_the_two_forms_are_the_models_euler_step():
    """The plain and the interval form (divided differences, polar nodes) agree with each other and
    with k Euler steps of bv.simulate converted to (r, alpha), for both stimuli."""
    for stim in (bv.inverse_square(), bv.inverse_distance()):
        veh = bv.Vehicle(stim, bv.RBF(np.linspace(2.5, -1, 6), s_max=4.0), delta=0.3, d=0.2)
        forms = Fm.build_map(veh, "r-alpha")
        f = Fm.float_forms(forms)
        par = Fm.map_parameters(veh, 0.05)
        rng = np.random.default_rng(3)
        r, a = rng.uniform(0.3, 6.0, 200), rng.uniform(-3.0, 3.0, 200)
        out = np.array(f(r, a, *par))
        assert np.abs(out[:2] - out[2:]).max() < 1e-12
        poses = np.column_stack([r, np.zeros_like(r), a + np.pi])
        p = bv.simulate(veh, poses, 0.05, method="euler", dt=0.05).poses[:, -1]
        r1 = np.hypot(p[:, 0], p[:, 1])
        a1 = p[:, 2] - np.arctan2(-p[:, 1], -p[:, 0])
        assert np.abs(out[0] - r1).max() < 1e-12
        assert np.abs(np.mod(out[1] - a1 + np.pi, 2 * np.pi) - np.pi).max() < 1e-12


def test_the_compiled_map_encloses_tiny_boxes_and_catches_a_wrong_dt():
    """Tiny boxes (width 1e-9) pushed through the compiled map hold the plain float orbit of
    their centre (to its own rounding), and a map with dt = 0.0499 escapes them."""
    m = C.compiled_map(VEH, 0.05, "r-alpha")
    if m is None:
        pytest.skip("no C compiler")
    rng = np.random.default_rng(4)
    z = np.column_stack([rng.uniform(0.3, 5.0, 200), rng.uniform(-3.0, 3.0, 200)])
    lo, hi = z - 1e-9, z + 1e-9
    poses = np.column_stack([z[:, 0], np.zeros(200), z[:, 1] + np.pi])
    for dt, inside in ((0.05, True), (0.0499, False)):
        p = bv.simulate(VEH, poses, dt, method="euler", dt=dt).poses[:, -1]
        r1 = np.hypot(p[:, 0], p[:, 1])
        a1 = p[:, 2] - np.arctan2(-p[:, 1], -p[:, 0])
        olo, ohi, _ = m.eval("plain", lo, hi)
        da = np.mod(a1 - 0.5 * (olo[:, 1] + ohi[:, 1]) + np.pi, 2 * np.pi) - np.pi
        held = ((olo[:, 0] - 1e-13 <= r1) & (r1 <= ohi[:, 0] + 1e-13)
                & (np.abs(da) <= 0.5 * (ohi[:, 1] - olo[:, 1]) + 1e-13))
        assert held.all() if inside else held.sum() < 10


def test_the_python_fallback_is_used_without_a_compiler(tmp_path, monkeypatch):
    """BVTHEORY_JIT=0 (or no compiler): the checker runs python-flint and says so."""
    monkeypatch.setenv("BVTHEORY_JIT", "0")
    monkeypatch.setattr(C, "_MAPS", {})
    assert C.compiled_map(VEH, 0.05, "r-alpha") is None
    bm = BallMap(VEH, 0.05, "r-alpha")
    v, ctx = bm.image(bm.box([1.0, 0.1], [1.01, 0.11]))
    assert all(b.is_finite() for b in v) and not ctx.whole


def test_tapes_are_cached_on_disk(tmp_path, monkeypatch):
    from bvtheory.certificates import _ball_map as BMod

    monkeypatch.setenv("BVTHEORY_CACHE", str(tmp_path))
    monkeypatch.setattr(BMod, "_TAPES", {})
    a = tapes(VEH, "r-alpha")
    files = list((tmp_path / "checker").glob("tapes-*.json"))
    assert len(files) == 1
    monkeypatch.setattr(BMod, "_TAPES", {})
    b = tapes(VEH, "r-alpha")
    assert {k: T.tape_to_json(t) for k, t in a.items()} == {k: T.tape_to_json(t) for k, t in b.items()}
    files[0].write_text(files[0].read_text().replace('"add"', '"sub"', 1))      # damaged: rebuilt, not used
    monkeypatch.setattr(BMod, "_TAPES", {})
    c = tapes(VEH, "r-alpha")
    assert {k: T.tape_to_json(t) for k, t in c.items()} == {k: T.tape_to_json(t) for k, t in a.items()}
