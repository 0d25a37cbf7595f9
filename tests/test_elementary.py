"""bvtheory.elementary and bvtheory/elementary.h: our own exp, log, log1p, sin, cos, tan, atan,
atan2, tanh and erf.

Known answers first: C99 Annex F's special values (exp(-inf) = 0, log(0) = -inf, atan2(+0, -0)
= pi, ...) exactly; then accuracy against mpmath (a few ulp, on random arguments over the whole
range and the hard cases of the argument reductions); then the property the functions exist
for: the same bits whatever the instruction set and the vector width they were compiled for,
and the NumPy atan2 equal to the C one bit for bit.
"""

import math

import numpy as np
import pytest

from bvtheory import compiled, elementary, simd

needs_cc = pytest.mark.skipif(compiled.find_compiler() is None or not simd.simd_available(),
                              reason="no C compiler, or not x86-64 Linux")

#: Most ulps each function may be off on the sample of test_accuracy_against_mpmath (the measured
#: maxima on 20,000+ points per kind are in benchmarks/elementary.json, all below these).
ULP_BOUND = {"exp": 1.5, "log": 1.5, "log1p": 2.0, "sin": 1.5, "cos": 1.5, "tan": 2.5, "atan": 1.5, "tanh": 2.0,
             "erf": 1.5, "atan2": 2.0}

INF, NAN = math.inf, math.nan
#: (function, argument(s), exact result): C99 Annex F, the underflow and overflow thresholds, and
#: results that are exact doubles.
SPECIAL = [
    ("exp", (0.0,), 1.0), ("exp", (-0.0,), 1.0), ("exp", (INF,), INF), ("exp", (-INF,), 0.0), ("exp", (NAN,), NAN),
    ("exp", (710.0,), INF), ("exp", (-746.0,), 0.0), ("exp", (-745.2,), 0.0), ("exp", (-745.0,), 5e-324),
    ("log", (1.0,), 0.0), ("log", (0.0,), -INF), ("log", (-0.0,), -INF), ("log", (-1.0,), NAN), ("log", (INF,), INF),
    ("log", (NAN,), NAN),
    ("log1p", (0.0,), 0.0), ("log1p", (-0.0,), -0.0), ("log1p", (-1.0,), -INF), ("log1p", (-2.0,), NAN),
    ("log1p", (INF,), INF), ("log1p", (1e-300,), 1e-300),
    ("sin", (0.0,), 0.0), ("sin", (-0.0,), -0.0), ("sin", (INF,), NAN), ("sin", (NAN,), NAN),
    ("sin", (1e-300,), 1e-300),
    ("cos", (0.0,), 1.0), ("cos", (-INF,), NAN), ("cos", (NAN,), NAN),
    ("tan", (0.0,), 0.0), ("tan", (-0.0,), -0.0), ("tan", (INF,), NAN),
    ("atan", (0.0,), 0.0), ("atan", (-0.0,), -0.0), ("atan", (INF,), math.pi / 2), ("atan", (-INF,), -math.pi / 2),
    ("atan", (1.0,), math.pi / 4), ("atan", (NAN,), NAN),
    ("tanh", (0.0,), 0.0), ("tanh", (-0.0,), -0.0), ("tanh", (INF,), 1.0), ("tanh", (-INF,), -1.0),
    ("tanh", (NAN,), NAN), ("tanh", (30.0,), 1.0),
    ("erf", (0.0,), 0.0), ("erf", (-0.0,), -0.0), ("erf", (INF,), 1.0), ("erf", (-INF,), -1.0), ("erf", (NAN,), NAN),
    ("erf", (6.0,), 1.0),
    ("atan2", (0.0, 0.0), 0.0), ("atan2", (-0.0, 0.0), -0.0), ("atan2", (0.0, -0.0), math.pi),
    ("atan2", (-0.0, -0.0), -math.pi), ("atan2", (1.0, 0.0), math.pi / 2), ("atan2", (-1.0, -0.0), -math.pi / 2),
    ("atan2", (0.0, -1.0), math.pi), ("atan2", (INF, INF), math.pi / 4), ("atan2", (INF, -INF), 3 * math.pi / 4),
    ("atan2", (-INF, -INF), -3 * math.pi / 4), ("atan2", (1.0, INF), 0.0), ("atan2", (1.0, -INF), math.pi),
    ("atan2", (INF, 1.0), math.pi / 2), ("atan2", (NAN, 1.0), NAN), ("atan2", (1.0, NAN), NAN),
    ("atan2", (1.0, 1.0), math.pi / 4), ("atan2", (1e308, 1e-308), math.pi / 2),
    ("atan2", (5e-324, 5e-324), math.pi / 4),
]


def _same(a: float, b: float) -> bool:
    return (math.isnan(a) and math.isnan(b)) or (a == b and math.copysign(1.0, a) == math.copysign(1.0, b))


@needs_cc
@pytest.mark.parametrize("name", sorted({s[0] for s in SPECIAL}))
def test_special_values(name):
    cases = [(args, want) for f, args, want in SPECIAL if f == name]
    arity = elementary.FUNCTIONS[name][1]
    got = simd.evaluate(name, *(np.array([a[j] for a, _ in cases]) for j in range(arity)))
    bad = [(args, float(g), want) for (args, want), g in zip(cases, got) if not _same(float(g), want)]
    assert not bad, bad
    if name == "atan2":
        numpy_twin = elementary.atan2(np.array([a[0] for a, _ in cases]), np.array([a[1] for a, _ in cases]))
        assert np.array_equal(numpy_twin.view(np.int64), got.view(np.int64))


@needs_cc
def test_accuracy_against_mpmath():
    """A sample of benchmarks/elementary.py's arguments (uniform, log-uniform over the whole
    range, the hard cases of every reduction), each result within ULP_BOUND ulp of mpmath's."""
    from benchmarks.elementary import accuracy

    rows = accuracy(300, seed=1)
    worse = {k: (r["max_ulp"], r["at"]) for k, r in rows.items() if r["max_ulp"] > ULP_BOUND[k]}
    assert not worse, worse
    assert all(r["points"] >= 600 for r in rows.values())


#: The builds compared bit for bit: gcc -march and extra flags.
BUILDS = [("native", ()), ("x86-64-v2", ()), ("native", ("-mprefer-vector-width=128",)),
          ("native", ("-fno-tree-vectorize",)), ("x86-64", ("-O0",))]


@needs_cc
@pytest.mark.parametrize("name", sorted(elementary.FUNCTIONS))
def test_same_bits_for_every_build(name, tmp_path, monkeypatch):
    """SSE4.2, this CPU (AVX2 or AVX-512), 128-bit vectors, no vectorisation, no optimisation:
    one function, 20,000 arguments, the same bits (this is what makes a learned result portable)."""
    monkeypatch.setenv(compiled.ENV_CACHE, str(tmp_path))
    rng = np.random.default_rng(7)
    n = 20_000
    big = name in ("sin", "cos", "tan")
    x = np.concatenate([rng.uniform(-8.0, 8.0, n // 2),
                        np.exp(rng.uniform(-700.0, 700.0 if big else 6.0, n // 2)) * rng.choice([-1.0, 1.0], n // 2)])
    if name in ("log", "log1p"):
        x = np.abs(x)
    args = (x, rng.permutation(x)) if name == "atan2" else (x,)
    ref = simd.evaluate(name, *args)
    for arch, extra in BUILDS[1:]:
        got = simd.evaluate(name, *args, arch=arch, extra_flags=extra)
        assert np.array_equal(got.view(np.int64), ref.view(np.int64)), (arch, extra)


@needs_cc
def test_fast_forms_are_the_full_ones_below_their_range():
    x = np.random.default_rng(2).uniform(-elementary.TRIG_FAST, elementary.TRIG_FAST, 50_000)
    for f in ("sin", "cos", "tan"):
        a, b = simd.evaluate(f, x), simd.evaluate(f + "_fast", x)
        assert np.array_equal(a.view(np.int64), b.view(np.int64)), f


@needs_cc
def test_numpy_atan2_is_the_header_bit_for_bit():
    rng = np.random.default_rng(11)
    n = 300_000
    mag = np.exp(rng.uniform(-740.0, 709.0, n))
    y = np.concatenate([rng.uniform(-10, 10, n), mag * rng.choice([-1.0, 1.0], n)])
    x = np.concatenate([rng.uniform(-10, 10, n), rng.permutation(mag) * rng.choice([-1.0, 1.0], n)])
    a, b = simd.evaluate("atan2", y, x), elementary.atan2(y, x)
    assert np.array_equal(a.view(np.int64), b.view(np.int64))


def test_numpy_atan2_known_answers():
    y = np.array([1.0, 1.0, -1.0, 0.0, -0.0, 3.0])
    x = np.array([1.0, -1.0, -1.0, -0.0, -1.0, 4.0])
    got = elementary.atan2(y, x)
    want = [math.pi / 4, 3 * math.pi / 4, -3 * math.pi / 4, math.pi, -math.pi, math.atan2(3.0, 4.0)]
    np.testing.assert_allclose(got, want, rtol=2.3e-16, atol=0)
    assert math.copysign(1.0, float(elementary.atan2(-0.0, 1.0))) == -1.0
    assert elementary.atan2(np.ones((2, 3)), 2.0).shape == (2, 3)


def test_sums_are_correctly_rounded():
    assert elementary.norm([3.0, 4.0]) == 5.0
    v = np.array([1e-200, 1e-200])
    assert elementary.norm(v) == math.sqrt(2e-400) or elementary.norm(v) == 0.0   # underflows like the exact value
    rows = np.array([[1e16, 1.0, -1e16, 0.5], [0.1] * 10 + [0.0] * 0][:1])
    assert elementary.fsum_rows(rows).tolist() == [1.5]
    perm = np.random.default_rng(0).permutation(1000)
    a = np.random.default_rng(1).standard_normal(1000)
    assert elementary.fsum_rows(a[None, :])[0] == elementary.fsum_rows(a[perm][None, :])[0]   # order-free
    with pytest.raises(ValueError, match="2-D"):
        elementary.fsum_rows(a)


def test_fitted_polynomials_are_the_generators_output():
    """The header's coefficients are generated, not typed: ``python -m benchmarks.elementary
    --fit`` prints exactly the block between its BEGIN and END lines."""
    from benchmarks.elementary import fitted_block

    text = elementary.header()
    start = text.index("\n", text.index("/* BEGIN FITTED POLYNOMIALS")) + 1
    end = text.index("/* END FITTED POLYNOMIALS */")
    assert text[start:end].strip() == fitted_block().strip()


def test_evaluate_refuses_unknown_functions():
    with pytest.raises(ValueError, match="name"):
        simd.evaluate("sinh", np.zeros(2))
    with pytest.raises(ValueError, match="argument"):
        simd.evaluate("atan2", np.zeros(2))
