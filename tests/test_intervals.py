"""Interval sign proofs: hand-solved cases first, then the slivers a grid misses."""

import json
import math

import numpy as np
import pytest
import sympy as sp

import bvtheory as bv
from bvtheory.connection import S_SYM
from bvtheory.intervals import prove_sign

# The paper's square |x|, |y| <= 5 around the inverse-square source (g0 = 4, eta = 0.25): the
# weakest reading is at a corner, S = 4 / (1 + 0.25 * 50) = 4 / 13.5.
S_LO = 4 / 13.5
CENTRES = np.linspace(0.0, 4.0, 10)
#: Kernel width at which the first ripple of F' of the "staircase" RBF below peaks at +2e-6
#: (found once with brentq on max F' over [0.31, 0.38]; see sliver_rbf).
STAIRCASE_WIDTH = 0.21397458117368612


def sliver_rbf():
    """A 10-kernel RBF with weights 3.5 - c_i (samples of the linear F = 3.5 - s) and kernels
    narrower than their spacing (0.48 of it). Such an F is a staircase: F' ripples with the
    centre spacing, and its largest ripple, the first above s = 0, rises to +2e-6 at
    s = 0.33869 on the sliver (0.33855, 0.33883) only, between two points of any 1000-point
    grid on [S_LO, s0]. The vehicle in the square's corners reads exactly there."""
    return bv.RBF(3.5 - CENTRES, s_max=4.0, width=STAIRCASE_WIDTH)


SLIVER = (0.33855, 0.33883)


def test_linear_known_margins():
    # F = 3 - s on [0, 2.5]: min F = F(2.5) = 0.5 exactly; F' = -1 everywhere
    p = prove_sign(bv.linear(s0=3.0), 0.0, 2.5, sign=+1)
    assert p.proved and p.margin == 0.5 and p.counterexample is None
    q = prove_sign(bv.linear(s0=3.0), 0.0, 4.0, sign=-1, derivative=1)
    assert q.proved and q.margin == -1.0


def test_claim_false_at_endpoint_gives_that_point():
    # F = 3 - s is 0 at s = 3: "F > 0 on [0, 3]" fails exactly at 3 (F(3) = 0, not > 0)
    p = prove_sign(bv.linear(s0=3.0), 0.0, 3.0, sign=+1)
    assert not p.proved and p.counterexample == 3.0 and p.counterexample_value == (0.0, 0.0)


def test_quadratic_dip_counterexample():
    # (s - 1)^2 - 0.01 < 0 exactly for |s - 1| < 0.1
    F = bv.Connection.from_expr("(s - 1)**2 - 0.01")
    p = prove_sign(F, 0.0, 2.0, sign=+1)
    assert not p.proved and abs(p.counterexample - 1.0) < 0.1
    assert F(p.counterexample) < 0 and p.counterexample_value[1] <= 0


def test_touching_zero_at_a_float_is_a_counterexample():
    # F = -(s - 1)^3: F' = -3 (s - 1)^2 is 0 at s = 1, so F' < 0 fails there (a bisection midpoint)
    p = prove_sign(bv.Connection.from_expr("-(s - 1)**3"), 0.0, 2.0, sign=-1, derivative=1)
    assert not p.proved and p.counterexample == 1.0


def test_touching_zero_between_floats_is_undecided():
    # -(s - 1/3)^2 < 0 except at s = 1/3, which is no double: neither provable nor refutable
    p = prove_sign(-(S_SYM - sp.Rational(1, 3)) ** 2, 0.0, 1.0, sign=-1, tol=1e-6)
    assert not p.proved and p.counterexample is None and p.undecided
    a, b = p.undecided[0]
    assert a <= 1 / 3 <= b and b - a <= 1e-6


def test_point_interval():
    assert prove_sign(bv.linear(s0=3.0), 2.0, 2.0, sign=+1).margin == 1.0


def test_rbf_positive_proof_and_certificate_covers():
    F = bv.RBF(np.linspace(3.0, 1.0, 10), s_max=4.0)
    p = prove_sign(F, 0.0, 4.0, sign=+1)
    assert p.proved and p.margin > 0
    s = np.linspace(0, 4, 2001)
    assert p.margin <= F(s).min()  # the proven bound is below every sampled value
    boxes = p.certificate["boxes"]
    assert boxes[0][0] == 0.0 and boxes[-1][1] == 4.0
    assert all(b0[1] == b1[0] for b0, b1 in zip(boxes, boxes[1:]))  # contiguous cover
    assert p.certificate["n_boxes"] == len(boxes)
    json.dumps(p.to_dict(), allow_nan=False)


def test_staircase_rbf_grid_says_decreasing_proof_finds_sliver():
    F = sliver_rbf()
    s0 = 3.4894366068713585  # its zero crossing (brentq)
    grid = np.linspace(S_LO, s0, 1000)
    assert np.all(F.derivative(grid) < 0)  # a fine grid calls it decreasing
    p = prove_sign(F, S_LO, s0, sign=-1, derivative=1)
    assert not p.proved
    assert SLIVER[0] < p.counterexample < SLIVER[1]
    assert F.derivative(p.counterexample) > 0 and p.counterexample_value[0] > 0
    # and the sliver is all there is: F' < 0 is proved on either side of it
    assert prove_sign(F, S_LO, SLIVER[0] - 1e-4, sign=-1, derivative=1).proved
    assert prove_sign(F, SLIVER[1] + 1e-4, s0, sign=-1, derivative=1).proved


def test_negative_sliver_inside_positive_range():
    # 4 (s - 1.7)^2 - 1e-7 < 0 only for |s - 1.7| < 1.58e-4; the nearest grid points of
    # linspace(0, 4, 1000) are 1.6977 and 1.7017
    F = bv.Connection.from_expr("4*(s - 1.7)**2 - 1e-7")
    assert np.all(F(np.linspace(0, 4, 1000)) > 0)
    p = prove_sign(F, 0.0, 4.0, sign=+1)
    assert not p.proved and abs(p.counterexample - 1.7) < 1.6e-4 and F(p.counterexample) < 0


@pytest.mark.parametrize("text, lo, hi, sign, derivative", [
    ("2*tanh(3 - s)", 0.0, 2.9, +1, 0),
    ("2*tanh(3 - s)", 0.0, 4.0, -1, 1),
    ("atan(3 - s) + sinh(0.1*(3 - s))", 0.0, 2.9, +1, 0),
    ("cosh(s - 5) - 1", 0.0, 4.0, +1, 0),
    ("sqrt(5 - s) - 1", 0.0, 3.9, +1, 0),
    ("Abs(s - 5) - 0.5", 0.0, 4.0, +1, 0),
    ("exp(-s) - exp(-4.5)", 0.0, 4.0, +1, 0),
    ("3.5/(1 + s**2) - 0.1", 0.1, 4.0, -1, 1),  # F'(0) = 0: start above it
])
def test_expression_connections_proved(text, lo, hi, sign, derivative):
    F = bv.Connection.from_expr(text)
    p = prove_sign(F, lo, hi, sign=sign, derivative=derivative)
    assert p.proved, p.reason
    g = F(np.linspace(lo, hi, 501)) if derivative == 0 else F.derivative(np.linspace(lo, hi, 501))
    assert np.all(sign * g >= sign * p.margin)


def test_unsupported_function_is_refused():
    with pytest.raises(ValueError, match="cannot evaluate"):
        prove_sign(bv.Connection.from_expr("atan2(1, s) - 0.1"), 0.0, 1.0)


@pytest.mark.parametrize("kwargs, match", [
    ({"lo": 2.0, "hi": 1.0}, "`lo` must be <= `hi`"),
    ({"sign": 0}, "`sign`"),
    ({"derivative": 2}, "`derivative`"),
    ({"tol": -1.0}, "`tol`"),
    ({"lo": math.nan}, "`lo`"),
])
def test_validation(kwargs, match):
    args = {"lo": 0.0, "hi": 1.0, **kwargs}
    lo, hi = args.pop("lo"), args.pop("hi")
    with pytest.raises(ValueError, match=match):
        prove_sign(bv.linear(s0=3.0), lo, hi, **args)


def test_connection_type_checked():
    with pytest.raises(TypeError, match="`connection`"):
        prove_sign("3 - s", 0.0, 1.0)


def test_outside_the_domain_is_a_counterexample():
    # sqrt(s - 1) is not real below s = 1: "F > 0 on [0, 4]" fails there
    p = prove_sign(bv.Connection.from_expr("sqrt(s - 1) + 1"), 0.0, 4.0, sign=+1)
    assert not p.proved and p.counterexample < 1.0 and "not a real number" in p.reason
    json.dumps(p.to_dict(), allow_nan=False)
    # and on [1, 4] it holds: sqrt(s - 1) + 1 >= 1
    assert prove_sign(bv.Connection.from_expr("sqrt(s - 1) + 1"), 1.0, 4.0, sign=+1).margin == 1.0


# ------------------------------------------------------------------------ up to a zero of higher order


@pytest.mark.parametrize("expr, zero, order", [("(4 - s)**2", 4, 2), ("(3 - s)**3", 3, 3), ("(3 - s)**5", 3, 5),
                                               ("exp(s)*(3.5 - s)**2", 3.5, 2), ("(pi - s)**3", sp.pi, 3),
                                               ("(2*sqrt(2) - s)**3", 2 * sp.sqrt(2), 3)])
def test_prove_sign_to_a_zero_of_any_order(expr, zero, order):
    """By hand: these F are > 0 below their zero, which has the given order; F' vanishes there, so
    no bracket with F' < 0 exists, but Taylor with F^(m) of one sign next to the zero proves it."""
    from bvtheory.intervals import exact_zero, prove_sign_to_zero

    F = bv.Connection.from_expr(expr)
    s0 = float(zero) * (1 + 2e-16)  # as a root finder returns it, a rounding off
    assert exact_zero(F, s0) == (sp.nsimplify(zero), order)
    p = prove_sign_to_zero(F, 0.3, s0, sign=+1)
    assert p.proved and p.certificate["order"] == order and p.certificate["zero_float"] == float(zero)
    z = float(zero)
    assert not prove_sign(F, z - 1e-7, z + 1e-7, sign=-1, derivative=1).proved  # the old route fails
    s = np.linspace(0.3, z, 10001)[:-1]
    assert np.all(F(s) > 0)  # the claim, on a plain grid


def test_prove_sign_to_zero_keeps_counterexamples_and_refuses_inexact_zeros():
    from bvtheory.intervals import exact_zero, prove_sign_to_zero

    # -(4 - s)^2 < 0 below 4: F > 0 fails, with a point where it fails
    p = prove_sign_to_zero(bv.Connection.from_expr("-(4 - s)**2"), 0.3, 4.0, sign=+1)
    assert not p.proved and p.counterexample is not None and float(-(4 - p.counterexample) ** 2) < 0
    # (4 - s)^2 (s - 1): negative on [0.3, 1): the part below the Taylor interval fails with its point
    q = prove_sign_to_zero(bv.Connection.from_expr("(4 - s)**2*(s - 1)"), 0.3, 4.0, sign=+1)
    assert not q.proved and q.counterexample is not None and q.counterexample <= 1.0
    # the zero of (3.7 - s)^3 is the double nearest 3.7, that of (1.1 pi - s)^3 that double times pi
    assert exact_zero(bv.Connection.from_expr("(3.7 - s)**3"), 3.6999999999999975)[0] == sp.Rational(3.7)
    assert exact_zero(bv.Connection.from_expr("(1.1*pi - s)**3"), 3.455751918948768)[0] == sp.Rational(1.1) * sp.pi
    # an RBF's zero is not exact: no claim (the caller keeps its bracket proof)
    F = bv.RBF([3.0, 2.0, 1.0, -0.5, -2.0], s_max=4.0)
    assert prove_sign_to_zero(F, 0.3, bv.zero_crossing(F, 0.0, 4.0)) is None
