"""The compiled interval engine against the NumPy reference engine and the plain float map.

Known answers: the arithmetic (+ - * / sqrt, stepped one ulp outwards by bit arithmetic) is the
NumPy backend's operation for operation, so on boxes whose libm calls agree the two engines agree
bit for bit; both enclose the float map at random points; tiny boxes pushed through 40 steps
contain the float orbit of their centre, and the same test catches a map with dt = 0.0499.
"""

import dataclasses
import math

import numpy as np
import pytest
from helpers import orbit_misses

import bvtheory as bv
from bvtheory.proofs._cengine import CEngine, make_engine
from bvtheory.proofs._interval_map import interval_map
from bvtheory.proofs._lohner import Disc, EngineMap, LabelMap, NumpyEngine, PushSettings
from bvtheory.proofs._radial import _find_target
from bvtheory.proofs._reduced_map import map_params, reduced_map

PAPER = dict(delta=0.2, d=0.05)
#: Rounding of the float reference orbit (about 1e-16 per step; enclosures near the rest point
#: contract to widths of 1e-15): a miss is a point more than this outside.


def _veh(kind):
    if kind == "rbf":
        from benchmarks.proof import benchmark_vehicle

        return benchmark_vehicle()
    return bv.Vehicle(bv.inverse_square(), bv.linear(s0=3.0), **PAPER)


def _engines(veh, target=None, dt=0.05, **kw):
    imap = interval_map(reduced_map(veh), map_params(veh, dt))
    st = PushSettings(k_max=kw.pop("k_max", 40), max_growth=kw.pop("max_growth", 3.0),
                      region=Disc(kw.pop("r_max", 10.0)), target=target)
    c = make_engine(imap, st, "c", **kw)
    if not isinstance(c, CEngine):
        pytest.skip("no C compiler: the compiled engine is not built")
    return c, NumpyEngine(imap, st)


def _random_boxes(rng, n):
    """Boxes of widths 1e-9 to 1 over the domain, some on r = 0 and some of zero width."""
    c = np.column_stack([rng.uniform(0.0, 10.0, n), rng.uniform(-4.0, 4.0, n)])
    w = rng.choice([1e-9, 1e-5, 1e-2, 0.3, 1.0], (n, 1)) * rng.uniform(0.1, 1.0, (n, 2))
    lo, hi = c - w / 2, c + w / 2
    lo[: n // 10, 0] = 0.0
    hi[n // 10: n // 5] = lo[n // 10: n // 5]
    lo[:, 0] = np.maximum(lo[:, 0], 0.0)
    return lo, np.maximum(hi, lo)


def _close(a, b, absolute=0.0):
    """Equal, or both NaN, or within 2^-38 relative to max(|a|, |b|, 1) plus ``absolute`` (the libm
    calls may differ by an ulp before their 2^-40 widening; a bound near 0 that is a difference of
    terms of order 1, such as a Jacobian entry of the RBF vehicle near 3.5e-6, keeps their absolute
    difference)."""
    a, b = np.asarray(a), np.asarray(b)
    if a.dtype == bool:
        return a == b
    same = (a == b) | (np.isnan(a) & np.isnan(b))
    tol = 2.0**-38 * np.maximum(np.maximum(np.abs(a), np.abs(b)), 1.0) + absolute
    with np.errstate(invalid="ignore"):
        return same | (np.abs(a - b) <= tol)


@pytest.fixture(params=["scalar libm", "vector libm"])
def libm(request, monkeypatch):
    """The engine's sin, cos and atan2 from the scalar C library, or from glibc's vector library
    (skipped where it is not used); the absolute allowance of step-by-step comparisons: the
    vector library's values differ from NumPy's by a few ulp, and after 40 steps an enclosure
    near 0 differs by about 1e-14 (relative to the domain's size, a few times 2^-52)."""
    from bvtheory.proofs import _cengine

    if request.param == "scalar libm":
        monkeypatch.setenv(_cengine.ENV_LIBMVEC, "0")
        return 1e-300
    monkeypatch.delenv(_cengine.ENV_LIBMVEC, raising=False)
    if not _cengine.vector_libm():
        pytest.skip("glibc's vector math library (AVX-512) is not used on this machine")
    return 2.0**-38


@pytest.mark.parametrize("kind", ["linear", "rbf"])
def test_compiled_and_numpy_images_agree_and_enclose_the_float_map(kind, libm):
    veh = _veh(kind)
    c, npy = _engines(veh)
    rng = np.random.default_rng(1)
    lo, hi = _random_boxes(rng, 3000)
    got_c, got_n = c.image_jac(lo, hi), npy.image_jac(lo, hi)
    for x, y in zip(got_c, got_n):
        assert np.all(_close(x, y))
    ilo, ihi, jlo, jhi, cut = got_c
    f = reduced_map(veh)
    p = map_params(veh, 0.05)
    for _ in range(3):
        z = lo + rng.uniform(size=lo.shape) * (hi - lo)
        v = f(z, p)
        v[:, 1] = np.where(cut, v[:, 1] + 2 * math.pi * np.round((0.5 * (ilo[:, 1] + ihi[:, 1]) - v[:, 1])
                                                                  / (2 * math.pi)), v[:, 1])
        with np.errstate(invalid="ignore"):
            inside = (ilo <= v) & (v <= ihi) | ~np.isfinite(ilo) | ~np.isfinite(ihi)
            J = f.jac(z, p)
            jin = (jlo <= J) & (J <= jhi) | np.isnan(J) | ~np.isfinite(jlo) | ~np.isfinite(jhi)
        assert np.all(inside) and np.all(jin[~cut])


def test_compiled_and_numpy_pushes_agree_step_by_step(libm):
    veh = _veh("linear")
    c0, _ = _engines(veh)
    with np.errstate(all="ignore"):
        target, _ = _find_target(veh, EngineMap(c0), 10.0)
    c, npy = _engines(veh, target)
    rng = np.random.default_rng(2)
    n = 600
    lo = np.column_stack([rng.uniform(0.0, 9.5, n), rng.uniform(-math.pi, 2.8, n)])
    hi = lo + np.array([10 / 64, 2 * math.pi / 64]) * rng.uniform(0.05, 1.0, (n, 1))
    a, b = c.push(lo, hi, record=True), npy.push(lo, hi, record=True)
    assert np.array_equal(a.k, b.k) and np.array_equal(a.stays, b.stays) and np.array_equal(a.finite, b.finite)
    assert np.all(_close(a.lo, b.lo, libm)) and np.all(_close(a.hi, b.hi, libm))
    for name in ("E_lo", "E_hi", "c", "A", "R_lo", "R_hi"):
        assert np.all(_close(getattr(a.steps, name), getattr(b.steps, name), libm)), name
    assert np.array_equal(a.steps.mv, b.steps.mv) and np.array_equal(a.steps.cut, b.steps.cut)
    assert a.k.min() >= 1 and (a.k > 10).any() and target.contains(a.lo, a.hi).any()
    # a map of settled cells stops cells earlier, alike in both engines
    value = rng.choice(np.array([0, 1, 2], np.int8), (64, 64), p=[0.5, 0.3, 0.2])
    lmap = LabelMap(value, 0.0, 10.0 / 64, -math.pi, 2 * math.pi / 64)
    cm, nm = (e.with_settings(dataclasses.replace(e.settings, labelled=lmap)) for e in (c, npy))
    am, bm = cm.push(lo, hi), nm.push(lo, hi)
    assert np.array_equal(am.k, bm.k) and np.all(_close(am.lo, bm.lo, libm)) and (am.k < a.k).any()
    assert np.all((lmap.lookup(am.lo, am.hi) > 0) | (am.k == a.k))
    # pushing exactly the steps a push took gives the same enclosures and records them
    for e in (c, npy):
        again = e.push(lo, hi, record=True, k_exact=am.k)
        assert np.array_equal(again.k, am.k) and np.array_equal(again.lo, am.lo if e is c else bm.lo)


def test_threads_do_not_change_a_bit():
    veh = _veh("linear")
    c1, _ = _engines(veh, threads=1)
    c3, _ = _engines(veh, threads=3)
    rng = np.random.default_rng(3)
    lo = np.column_stack([rng.uniform(0.0, 9.0, 500), rng.uniform(-3.0, 3.0, 500)])
    hi = lo + 0.05
    a, b = c1.push(lo, hi), c3.push(lo, hi)
    for name in ("k", "lo", "hi", "stays", "finite"):
        assert np.array_equal(getattr(a, name), getattr(b, name))


def _tiny_box_misses(veh, dt_float, n, steps=40, seed=0):
    """Tiny boxes (width 1e-7) through ``steps`` steps of the compiled engine (dt = 0.05): how many
    have a float orbit (step ``dt_float``) outside some step's enclosure."""
    c, _ = _engines(veh, k_max=steps, r_max=1e9, max_growth=1e12)
    rng = np.random.default_rng(seed)
    lo = np.column_stack([rng.uniform(0.5, 7.0, n), rng.uniform(-math.pi, math.pi, n)])
    hi = lo + 1e-7
    out = c.push(lo, hi, record=True)
    assert np.all(out.k == steps)
    return orbit_misses(out, veh, lo, hi, steps, dt_float)


def test_tiny_boxes_through_the_compiled_engine_contain_the_float_orbit():
    assert _tiny_box_misses(_veh("linear"), 0.05, n=3000) == 0


@pytest.mark.slow
def test_tiny_boxes_through_the_compiled_engine_rbf():
    assert _tiny_box_misses(_veh("rbf"), 0.05, n=5000) == 0


def test_tiny_boxes_catch_a_broken_map():
    # the float orbit with dt = 0.0499 instead of 0.05: tiny boxes see it at once
    assert _tiny_box_misses(_veh("linear"), 0.0499, n=200, steps=10) > 150


def test_the_thread_count_is_the_package_s(monkeypatch):
    monkeypatch.setenv("BVTHEORY_THREADS", "3")
    c, _ = _engines(_veh("linear"))
    assert c.threads == 3


def test_without_compilation_the_numpy_engine_runs_and_says_so(monkeypatch):
    monkeypatch.setenv("BVTHEORY_JIT", "0")
    veh = bv.Vehicle(bv.inverse_square(), bv.linear(s0=3.0), **PAPER)
    pr = bv.prove_basin(veh, resolution=8, max_depth=1)
    assert pr.stats["engine"] == "numpy"
    monkeypatch.delenv("BVTHEORY_JIT")
    pc = bv.prove_basin(veh, resolution=8, max_depth=1)
    assert pc.stats["engine"] == "c"
    assert np.array_equal(pr.label, pc.label) and pr.reach == pc.reach


def _primitive_engine(exprs, syms):
    """A compiled engine whose image is ``exprs`` (two of them) on boxes of ``syms`` (two), and the
    NumPy program of the same expressions."""
    from bvtheory.proofs import _cengine as ce
    from bvtheory.proofs import _numpy_intervals as iv

    m = type("PrimitiveMap", (), {})()
    m.dim, m.n_forms, m.params = 2, 1, np.zeros(0)
    m.prog_f = iv.compile(exprs, syms)
    m.prog_fj = iv.compile([*exprs, *exprs, *exprs], syms)
    source, tables = ce.generate_source(m)
    lib = ce._load(source)
    if lib is None:
        pytest.skip("no C compiler: the compiled engine is not built")
    return ce.CEngine(m, PushSettings(k_max=1, max_growth=3.0, region=Disc(1.0)), lib, tables, 1), m.prog_f


def test_compiled_atan2_sin_cos_agree_with_numpy_and_enclose_exact_values(libm):
    """atan2 from the two corners its monotonicity picks (off the cut), sin and cos with the extrema
    in vectorised lane loops (sin and cos of one argument from one sincos): the NumPy reference's
    enclosures to 2^-38 (the library's values may differ by an ulp before widening), and the exact
    values (mpmath, 30 digits) at random points."""
    import mpmath
    import sympy as sp

    y, x = sp.symbols("y x")
    eng, prog = _primitive_engine([sp.atan2(y, x), sp.sin(x) + sp.cos(x) * sp.cos(y)], [y, x])
    rng = np.random.default_rng(7)
    n = 20000
    c = rng.uniform(-3.0, 3.0, (n, 2)) * rng.choice([1e-6, 1.0, 1.0, 30.0], (n, 1))
    c[: n // 8, 0] = 0.0                         # on the x axis (the cut for x < 0)
    c[n // 8: n // 4, 1] = 0.0                   # on the y axis
    c[n // 4: n // 4 + n // 16] = rng.integers(-8, 9, (n // 16, 2)) * (math.pi / 2)   # trig extrema
    w = rng.choice([0.0, 1e-15, 1e-9, 1e-4, 0.1, 2.0, 7.0], (n, 1)) * rng.uniform(0.0, 1.0, (n, 2))
    lo, hi = c - w * rng.uniform(0.0, 1.0, (n, 2)), c + w * rng.uniform(0.0, 1.0, (n, 2))
    ol, oh, cut = eng.image(lo, hi)
    out, ncut = prog([lo[:, 0], lo[:, 1]], [hi[:, 0], hi[:, 1]])
    assert np.array_equal(cut, ncut)
    for j in range(2):
        assert np.all(_close(ol[:, j], out[j][0])) and np.all(_close(oh[:, j], out[j][1]))
    mpmath.mp.dps = 30
    for i in rng.choice(n, 3000, replace=False):
        for _ in range(2):
            py, px = (float(v) for v in lo[i] + rng.uniform(0.0, 1.0, 2) * (hi[i] - lo[i]))
            a = mpmath.atan2(py, px)
            # modulo 2 pi where the box met the cut (the branch (0, 2 pi), or [-pi, pi] at the origin)
            shifts = (0, 1) if cut[i] else (0,)
            assert any(ol[i, 0] <= a + 2 * mpmath.pi * k <= oh[i, 0] for k in shifts), (lo[i], hi[i])
            s = mpmath.sin(px) + mpmath.cos(px) * mpmath.cos(py)
            assert ol[i, 1] <= s <= oh[i, 1] or not np.isfinite(ol[i, 1]), (lo[i], hi[i])


@pytest.mark.parametrize("kind", ["linear", "rbf"])
def test_an_instruction_evaluated_once_for_its_duplicates_has_their_values(kind):
    """The compiled programs evaluate an instruction equal to an earlier one once: in the NumPy
    reference every such slot holds the bits of the slot it is replaced by, on random boxes."""
    import copy

    from bvtheory.proofs._cengine import _duplicates

    imap = interval_map(reduced_map(_veh(kind)), map_params(_veh(kind), 0.05))
    lo, hi = _random_boxes(np.random.default_rng(3), 2000)
    for prog in (imap.prog_f, imap.prog_fj):
        same = _duplicates(prog)
        dup = [s for s, f in enumerate(same) if f != s]
        assert dup and all(same[f] == f for f in same)
        every = copy.copy(prog)
        every.outputs = list(range(len(prog.inputs) + len(prog.tape)))
        with np.errstate(all="ignore"):
            vals, _ = every(*imap._ins(lo, hi))
        for s in dup:
            for x, y in zip(vals[s], vals[same[s]]):
                assert np.array_equal(x, y, equal_nan=True), (s, prog.tape[s - len(prog.inputs)])


def test_an_engine_that_cannot_link_the_vector_library_uses_the_scalar_one(monkeypatch):
    from bvtheory import compiled
    from bvtheory.proofs import _cengine

    if not _cengine.vector_libm():
        pytest.skip("glibc's vector math library (AVX-512) is not used on this machine")
    real = compiled.shared_object_of_source
    asked = []

    def no_libmvec(name, source, flags, libs, fallback):
        asked.append("-lmvec" in libs)
        return None if "-lmvec" in libs else real(name, source, flags, libs, fallback)

    monkeypatch.setattr(compiled, "shared_object_of_source", no_libmvec)
    monkeypatch.setattr(_cengine, "_LIBS", {})
    c, npy = _engines(_veh("linear"))
    assert asked == [True, False] and isinstance(c, CEngine)
    lo, hi = _random_boxes(np.random.default_rng(4), 500)
    for x, y in zip(c.image_jac(lo, hi), npy.image_jac(lo, hi)):
        assert np.all(_close(x, y))
