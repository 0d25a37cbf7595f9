"""Stimuli against hand-computed values, gradients and Hessians; validation."""

import json

import numpy as np
import pytest

import bvtheory as bv

PTS = np.array([[0.0, 0.0], [2.0, 0.0], [1.0, -3.0], [-2.5, 0.7]])


def _square_ref(g0, eta, x, y):
    """S = g0/q with q = 1 + eta r^2: grad S = -2 g0 eta x/q^2,
    Hess S = -2 g0 eta/q^2 I + 8 g0 eta^2 x x^T/q^3."""
    q = 1 + eta * (x**2 + y**2)
    v = np.array([x, y])
    return g0 / q, -2 * g0 * eta * v / q**2, -2 * g0 * eta / q**2 * np.eye(2) + 8 * g0 * eta**2 * np.outer(v, v) / q**3


def _distance_ref(g0, eta, x, y):
    """S = g0 q^(-1/2): grad S = -g0 eta x q^(-3/2), Hess S = -g0 eta q^(-3/2) I + 3 g0 eta^2 x x^T q^(-5/2)."""
    q = 1 + eta * (x**2 + y**2)
    v = np.array([x, y])
    return (g0 * q**-0.5, -g0 * eta * v * q**-1.5,
            -g0 * eta * q**-1.5 * np.eye(2) + 3 * g0 * eta**2 * np.outer(v, v) * q**-2.5)


@pytest.mark.parametrize("make, ref", [(bv.inverse_square, _square_ref), (bv.inverse_distance, _distance_ref)])
@pytest.mark.parametrize("g0, eta", [(4.0, 0.25), (1.5, 2.0)])
def test_values_gradients_hessians(make, ref, g0, eta):
    S = make(g0=g0, eta=eta)
    for x, y in PTS:
        v, g, h = ref(g0, eta, x, y)
        assert S(x, y) == pytest.approx(v, rel=1e-14)
        np.testing.assert_allclose(S.gradient(x, y), g, rtol=1e-13, atol=1e-15)
        np.testing.assert_allclose(S.hessian(x, y), h, rtol=1e-13, atol=1e-15)


def test_vectorised_shapes():
    S = bv.inverse_square()
    xx, yy = np.meshgrid(np.linspace(-1, 1, 4), np.linspace(-2, 2, 5))
    assert S(xx, yy).shape == (5, 4)
    assert S.gradient(xx, yy).shape == (5, 4, 2)
    assert S.hessian(xx, yy).shape == (5, 4, 2, 2)
    assert S.gradient(1.0, 2.0).shape == (2,)


def test_paper_values():
    assert bv.inverse_square().peak == 4.0
    assert bv.inverse_square()(2.0, 0.0) == pytest.approx(2.0)  # 4/(1 + 0.25*4)
    assert bv.inverse_distance()(2.0, 0.0) == pytest.approx(4 / np.sqrt(2))


def test_casadi_matches_numpy():
    S = bv.inverse_distance(centre=(1.0, -0.5))
    for x, y in PTS:
        assert float(S.casadi_function([x, y])) == pytest.approx(float(S(x, y)), rel=1e-15)


def test_radial_detection():
    assert bv.inverse_square().is_radial
    assert bv.inverse_distance(centre=(2.0, 1.0)).is_radial
    assert not bv.Stimulus.from_expr("4/(1 + 0.25*(x**2 + 2*y**2))").is_radial


def test_sum_of_sources_finds_the_largest_maximum():
    S = bv.inverse_square(g0=4.0, centre=(-3.0, 0.0)) + bv.inverse_square(g0=3.0, centre=(3.0, 0.0))
    assert len(S.sources) == 2
    x, y = S.source
    assert x < -2.9 and abs(y) < 1e-9
    np.testing.assert_allclose(S.gradient(x, y), 0.0, atol=1e-10)
    # the sum is a Stimulus like any other and round-trips through its dict
    S2 = bv.Stimulus.from_dict(json.loads(json.dumps(S.to_dict())))
    assert S2(1.0, 2.0) == pytest.approx(S(1.0, 2.0), rel=1e-15)


def test_user_expression_round_trip():
    S = bv.Stimulus.from_expr("3*exp(-(x**2 + 2*y**2)/4) + 0.1", source=(0, 0))
    S2 = bv.Stimulus.from_dict(json.loads(json.dumps(S.to_dict())))
    assert S2.expr == S.expr and S2.source == S.source


@pytest.mark.parametrize("kwargs, arg", [
    ({"g0": 0.0}, "g0"), ({"g0": -1.0}, "g0"), ({"eta": 0.0}, "eta"), ({"eta": float("nan")}, "eta"),
    ({"g0": float("inf")}, "g0"), ({"centre": (0.0, float("nan"))}, "centre"),
])
def test_builtin_bad_parameters(kwargs, arg):
    for make in (bv.inverse_square, bv.inverse_distance):
        with pytest.raises(ValueError, match=arg):
            make(**kwargs)


@pytest.mark.parametrize("text, source, what", [
    ("4/(1 + x**2", (0, 0), "parse"),
    ("z + x", (0, 0), "name 'z'"),
    ("-1 - x**2", (0, 0), "negative at the source"),
    ("1/(x**2 + y**2)", (0, 0), "not finite at the source"),
    ("log(x)", (-1, 0), "not finite"),
    ("x + y", (0, float("inf")), "source"),
])
def test_from_expr_bad_input(text, source, what):
    with pytest.raises(ValueError, match=what):
        bv.Stimulus.from_expr(text, source=source)


def test_unknown_stimulus_type():
    with pytest.raises(ValueError, match="unknown stimulus type"):
        bv.Stimulus.from_dict({"type": "laser"})


def test_erf_stimulus_evaluates_on_arrays():
    """erf has no NumPy function: the lambdified stimulus must use SciPy's (vectorised) one."""
    from scipy.special import erf

    S = bv.Stimulus.from_expr("2*(1 - erf(0.3*sqrt(x**2 + y**2))) + 0.1")
    x, y = np.array([0.0, 1.0, -2.0]), np.array([0.0, 2.0, 0.5])
    np.testing.assert_allclose(S.value(x, y), 2 * (1 - erf(0.3 * np.hypot(x, y))) + 0.1, rtol=1e-14)
    xo, yo = x[1:], y[1:]                   # off the source, where sqrt(x^2 + y^2) is smooth
    assert np.all(np.isfinite(S.gradient(xo, yo))) and np.all(np.isfinite(S.hessian(xo, yo)))
    veh = bv.Vehicle(S, bv.linear(1.5))
    att = bv.attractor(veh)                 # the two-sensor rest curve: both sensors read s0
    r_sensor = np.hypot(att.radius, veh.delta / 2)
    assert att.kind == "curve" and float(S.value(r_sensor, 0.0)) == pytest.approx(1.5, abs=1e-9)


# ------------------------------------------------------------------------ the source must be the maximum

SHIFTED = "4/(1 + 0.25*((x - 1)**2 + y**2))"  # by hand: the maximum 4 is at (1, 0)


@pytest.mark.parametrize("expr, source, hand", [(SHIFTED, (0.0, 0.0), (1.0, 0.0)),
                                                ("4/(1 + 0.25*(x**2 + y**2))", (100.0, 100.0), (0.0, 0.0))])
def test_source_that_is_not_the_maximum_is_refused_with_where_it_is(expr, source, hand):
    import re

    with pytest.raises(ValueError, match="`source`") as err:
        bv.Stimulus.from_expr(expr, source=source)
    msg = str(err.value)
    x, y = (float(v) for v in re.search(r"pass source=\(([^,]+), ([^)]+)\)", msg).groups())
    assert (x, y) == pytest.approx(hand, abs=1e-6) and "S = 4 at" in msg
    S = bv.Stimulus.from_expr(expr, source=(x, y))  # the suggested source is accepted
    assert S.peak == pytest.approx(4.0, rel=1e-12)


def test_a_higher_peak_elsewhere_in_the_square_is_refused_by_the_analysis():
    """Near the origin S has a local maximum (moved off 0 by the second bump, so from_expr names it);
    S is higher at (12, 0), beyond the probes around the source but inside a square of half-width
    15: from_expr accepts the local maximum, check_region / bv.check / bv.basins refuse it there."""
    import re

    expr = "4/(1 + 0.25*(x**2 + y**2)) + 6/(1 + (x - 12)**2 + y**2)"
    with pytest.raises(ValueError, match="`source`") as err:
        bv.Stimulus.from_expr(expr)
    x, y = (float(v) for v in re.search(r"pass source=\(([^,]+), ([^)]+)\)", str(err.value)).groups())
    assert 0 < x < 0.01 and y == 0.0
    S = bv.Stimulus.from_expr(expr, source=(x, y))
    S.check_region(5.0)  # the higher peak is outside this square
    veh = bv.Vehicle(S, bv.linear(s0=3.5))
    for call in (lambda: S.check_region(15.0), lambda: bv.check(veh, region_half_width=15.0, basin_samples=0),
                 lambda: bv.basins(veh, n=4, region=15.0)):
        with pytest.raises(ValueError, match="`source`.*is not the maximum.*at \\(11\\.99"):
            call()


@pytest.mark.parametrize("expr", ["4*exp(-x**2)",                                # a ridge: flat along y
                                  "2*(1 - erf(0.3*sqrt(x**2 + y**2))) + 0.1",   # a cone: no gradient at 0
                                  "4 - (x**4 + y**4)"])                          # a flat maximum
def test_genuine_maxima_are_accepted(expr):
    S = bv.Stimulus.from_expr(expr)
    S.check_region(5.0) if expr != "4 - (x**4 + y**4)" else None
    assert S.source == (0.0, 0.0)
    bv.Stimulus.from_expr("4/(1 + 0.25*(x**2 + y**2))", source=(1e-9, 0.0))  # off by rounding: fine


def test_command_line_refuses_a_wrong_source(capsys):
    from bvtheory.cli import main

    for argv in (["check", "--stimulus", SHIFTED, "--connection", "3.5 - s", "--basin-samples", "0"],
                 ["attractor", "--stimulus", "4/(1 + 0.25*(x**2 + y**2))", "--source", "100", "100",
                  "--connection", "3.5 - s"]):
        try:
            code = main(argv)
        except SystemExit as ex:
            code = ex.code
        assert code == 2
        err = capsys.readouterr().err.strip().splitlines()
        assert len(err) == 1 and "is not the maximum" in err[0] and "--source" in err[0]
