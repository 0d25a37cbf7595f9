"""Tabulated F(s): values against scipy and numpy, proofs against dense grids, files, no extrapolation."""

import json

import numpy as np
import pytest
from helpers import assert_simulates_like

import bvtheory as bv
from bvtheory.intervals import prove_sign

S = bv.inverse_square()
#: Dense grid of the confirmations (10^5 points).
N_DENSE = 100_000
#: Rounding of the float evaluation of a piece (Horner in doubles) against the exact polynomial the
#: proofs bound: a few ulps of the terms, which on short pieces (large coefficients) reach 1e-12.
ROUND = 1e-11


def dense(lo: float, hi: float) -> np.ndarray:
    return np.linspace(lo, hi, N_DENSE)


def test_pchip_is_scipys_pchip_and_linear_is_interp():
    from scipy.interpolate import PchipInterpolator

    s = np.array([0.0, 0.4, 1.1, 2.0, 2.2, 3.1, 4.0])
    F = np.array([3.0, 2.9, 2.0, 1.2, 1.1, 0.1, -0.6])
    s_d = dense(0.0, 4.0)
    np.testing.assert_allclose(bv.Tabulated(s, F)(s_d), PchipInterpolator(s, F)(s_d), rtol=0, atol=1e-13)
    np.testing.assert_allclose(bv.Tabulated(s, F).derivative(s_d), PchipInterpolator(s, F).derivative()(s_d),
                               rtol=0, atol=1e-12)
    np.testing.assert_allclose(bv.Tabulated(s, F, kind="linear")(s_d), np.interp(s_d, s, F), rtol=0, atol=1e-14)
    # a monotone table stays monotone (PCHIP does not overshoot)
    assert np.all(np.diff(bv.Tabulated(s, F)(s_d)) <= 0)


def test_expression_and_numpy_forms_agree():
    """The sympy Piecewise (what the model and CasADi use) is the same polynomial as the NumPy form."""
    import casadi as ca

    from bvtheory.expressions import to_casadi

    T = bv.Tabulated([0.0, 1.0, 2.5, 4.0], [3.0, 2.5, 0.5, -1.0])
    x = ca.SX.sym("s")
    f = ca.Function("f", [x], [to_casadi(T.expr, {bv.connection.S_SYM: x})])
    for s in [0.0, 0.3, 1.0, 1.7, 2.5, 3.99, 4.0]:
        assert float(f(s)) == pytest.approx(float(T(s)), abs=1e-14)
    assert np.isnan(float(f(4.5))) and np.isnan(float(f(-0.1))) and np.isnan(T(4.5))


def test_linear_table_of_a_linear_F_simulates_like_it():
    """Known answer: the piecewise-linear table of 3.5 - s IS 3.5 - s, so the roll-outs agree."""
    s = np.linspace(0.0, 4.0, 9)
    T = bv.Tabulated(s, 3.5 - s, kind="linear")
    assert_simulates_like(T, bv.linear(3.5), S, atol=1e-11, t_continuous=5.0)


def test_casadi_derivative_of_the_step_matches_finite_differences():
    import casadi as ca

    from bvtheory.model import model_of
    from bvtheory.steps import plain_step

    T = bv.Tabulated(np.linspace(0, 4, 7), 3.5 - np.linspace(0, 4, 7) + 0.1 * np.sin(np.linspace(0, 4, 7)))
    veh = bv.Vehicle(S, T)
    step = plain_step(model_of(veh), "euler", 0.05).fn
    z = ca.SX.sym("z", 3)
    J = ca.Function("J", [z], [ca.jacobian(step(z, veh.params), z)])
    z0 = np.array([1.3, 0.7, 2.0])
    h = 1e-6
    fd = np.column_stack([(np.asarray(step(z0 + h * e, veh.params)) - np.asarray(step(z0 - h * e, veh.params)))
                          .ravel() / (2 * h) for e in np.eye(3)])
    np.testing.assert_allclose(np.asarray(J(z0)), fd, rtol=1e-6, atol=1e-8)


# ------------------------------------------------------------------------ proofs


def test_enclosure_is_sound_and_tight_on_random_tables():
    """The bound of each box contains every dense-grid value and is attained (to 1e-12) at its
    witness point: the exact extrema of the pieces, not the samples."""
    rng = np.random.default_rng(1)
    for kind in ("pchip", "linear"):
        for _ in range(20):
            s = np.sort(rng.uniform(0, 4, 8))
            T = bv.Tabulated(s, rng.normal(size=8), kind=kind)
            a, b = np.sort(rng.uniform(s[0], s[-1], 2))
            grid = np.linspace(a, b, 20_001)
            for d, g in ((0, T(grid)), (1, T.derivative(grid))):
                lo, hi, at_lo, at_hi = T.enclose(float(a), float(b), d)
                # ROUND: the float Horner values carry ~1e-16 of rounding; the bound is the exact polynomial's
                assert lo <= g.min() + ROUND and hi >= g.max() - ROUND
                assert a <= at_lo <= b and a <= at_hi <= b
                if kind == "pchip" or d == 0:      # linear F' jumps at the samples: a witness there is one side
                    # tight: the bounds are attained at the witnesses (the grid itself misses the extremes
                    # by up to 1e-6: they lie between its points)
                    f = T if d == 0 else T.derivative
                    assert f(at_lo) - lo < 1e-12 and hi - f(at_hi) < 1e-12


def test_tiny_boxes_contain_the_float_values():
    rng = np.random.default_rng(2)
    s = np.sort(rng.uniform(0, 4, 12))
    T = bv.Tabulated(s, rng.normal(size=12))
    for x in rng.uniform(s[0], s[-1] - 1e-6, 2000):
        for d, g in ((0, T(x)), (1, T.derivative(x))):
            lo, hi, _, _ = T.enclose(float(x), float(x) + 1e-7, d)
            assert lo - ROUND <= g <= hi + ROUND



def test_a_monotone_table_passes_by_proof_and_on_a_dense_grid():
    T = bv.Tabulated(np.linspace(0.0, 4.0, 17), (3.5 - np.linspace(0.0, 4.0, 17)) * 1.2)
    rep = bv.check(bv.Vehicle(S, T), basin_samples=0)
    assert rep.passed, rep.reasons
    assert rep.conditions["monotonicity"]["certificate"]["method"].startswith("exact extrema")
    g = dense(rep.s_lo, rep.s0)
    assert T(g[:-1]).min() > 0 and T.derivative(g).max() < 0
    assert rep.conditions["monotonicity"]["margin"] == pytest.approx(-1.2, abs=1e-12)


def test_a_table_negative_everywhere_fails_positivity_with_a_real_counterexample():
    s = np.linspace(0.0, 4.0, 9)
    T = bv.Tabulated(s, 0.2 - s)            # decreasing, but F <= 0 from s = 0.2: below s_lo = 0.296
    rep = bv.check(bv.Vehicle(S, T), basin_samples=0)
    c = rep.conditions["positivity"]
    assert not c["passed"] and rep.conditions["monotonicity"]["passed"]
    x = c["counterexample"]
    assert rep.s_lo <= x <= rep.s_top and T(x) <= 0 and c["counterexample_value"][1] <= 0
    assert T(dense(rep.s_lo, rep.s_top)).max() <= 0          # the dense grid agrees: never positive


def test_a_rising_piece_between_samples_fails_monotonicity_at_its_exact_maximum():
    """Data 3, 2, 2.5, 1, -1: PCHIP rises on [1, 2] (the samples' slopes alone do not show where);
    the proof's counterexample is a point where F' > 0, and a claim on the rising piece is refuted
    with the bound equal to the dense-grid maximum of F'."""
    T = bv.Tabulated([0.0, 1.0, 2.0, 3.0, 4.0], [3.0, 2.0, 2.5, 1.0, -1.0])
    rep = bv.check(bv.Vehicle(S, T), basin_samples=0)
    c = rep.conditions["monotonicity"]
    assert not c["passed"]
    x = c["counterexample"]
    assert T.derivative(x) > 0 and c["counterexample_value"][0] > 0
    g = dense(rep.s_lo, rep.s0)
    assert T.derivative(g).max() > 0
    lo, hi, _, at_hi = T.enclose(1.0, 2.0, 1)
    assert hi >= T.derivative(dense(1.0, 2.0)).max() > hi - 1e-8 and T.derivative(at_hi) > hi - 1e-8


def test_proof_of_a_touching_zero_gives_the_sample_as_counterexample():
    """F' = 0 exactly at a sample where the data turn (PCHIP's rule): F' < 0 fails there, and the
    witness is that sample, not an undecided sliver."""
    T = bv.Tabulated([0.0, 1.0, 2.0, 3.0], [2.0, 1.0, 1.0, 0.0])   # flat piece [1, 2]: F' = 0 there
    p = prove_sign(T, 0.0, 3.0, sign=-1, derivative=1)
    assert not p.proved and p.counterexample is not None and T.derivative(p.counterexample) >= 0


# ------------------------------------------------------------------------ range


def test_no_extrapolation_check_names_the_uncovered_readings():
    s = np.linspace(1.0, 3.9, 9)
    rep = bv.check(bv.Vehicle(S, bv.Tabulated(s, 3.5 - s)), basin_samples=0)
    assert not rep.passed
    msg = rep.conditions["positivity"]["reason"]
    assert "does not extrapolate" in msg and "[0.296296, 1)" in msg and "(3.9, 4]" in msg


def test_no_extrapolation_simulate_raises_with_the_readings():
    s = np.linspace(1.0, 4.0, 9)
    veh = bv.Vehicle(S, bv.Tabulated(s, 3.5 - s))
    with pytest.raises(bv.NonFiniteTrajectoryError, match=r"does not extrapolate.*met readings \[0\.65"):
        bv.simulate(veh, [4.5, 0.0, 3.14], t_final=1.0)
    # inside the table's range the roll-out is fine
    assert np.isfinite(bv.simulate(veh, [1.0, 0.0, 3.14], t_final=5.0).poses).all()


def test_attractor_of_a_table_starting_above_zero():
    s = np.linspace(1.0, 4.0, 9)
    att = bv.attractor(bv.Vehicle(S, bv.Tabulated(s, 3.5 - s)))
    assert att.s0 == pytest.approx(3.5, abs=1e-12)


# ------------------------------------------------------------------------ files


@pytest.mark.parametrize("kind", ["pchip", "linear"])
def test_every_file_format_round_trips(kind, tmp_path):
    s = np.array([0.0, 0.5, 1.25, 2.0, 4.0])
    T = bv.Tabulated(s, np.array([3.1, 2.0, 1.7, 0.2, -0.30000000000000004]), kind=kind)
    assert bv.load_connection(T.save(tmp_path / "F.json")) == T
    assert bv.Connection.from_dict(T.to_dict()) == T
    if kind == "pchip":          # the array formats carry no kind: pchip is their default
        T.save_csv(tmp_path / "F.csv")
        np.save(tmp_path / "F.npy", np.column_stack([T.s, T.values]))
        np.savez(tmp_path / "F.npz", s=T.s, F=T.values)
        for name in ("F.csv", "F.npy", "F.npz"):
            assert bv.load_connection(tmp_path / name) == T
        # by content, not by name
        (tmp_path / "table.txt").write_bytes((tmp_path / "F.csv").read_bytes())
        (tmp_path / "table.dat").write_bytes((tmp_path / "F.npz").read_bytes())
        assert bv.load_connection(tmp_path / "table.txt") == T == bv.load_connection(tmp_path / "table.dat")
    np.savez(tmp_path / "G.npz", s=T.s, F=T.values, kind=kind)
    assert bv.load_connection(tmp_path / "G.npz") == T


def test_pickle_after_use():
    import pickle

    T = bv.Tabulated([0.0, 1.0, 4.0], [3.0, 2.0, -1.0])
    T(1.5), T.expr                      # fill the caches (closures, sympy)
    U = pickle.loads(pickle.dumps(T))
    assert U == T and float(U(1.5)) == float(T(1.5))


def test_json_layout():
    d = bv.Tabulated([0.0, 4.0], [1.0, -1.0], kind="linear").to_dict()
    assert d == {"type": "table", "s": [0.0, 4.0], "F": [1.0, -1.0], "kind": "linear"}
    assert json.loads(json.dumps(d)) == d


@pytest.mark.parametrize("args, match", [
    (([0.0, 1.0, 1.0], [1.0, 2.0, 3.0]), "strictly increasing"),
    (([0.0, 2.0, 1.0], [1.0, 2.0, 3.0]), "strictly increasing"),
    (([0.0, 1.0], [1.0, 2.0, 3.0]), "one F per reading"),
    (([0.0], [1.0]), "at least 2"),
    (([0.0, 1.0], [1.0, float("nan")]), "`F` must be finite"),
    (([0.0, float("inf")], [1.0, 2.0]), "`s` must be finite"),
])
def test_bad_tables(args, match):
    with pytest.raises(ValueError, match=match):
        bv.Tabulated(*args)
    with pytest.raises(ValueError, match="kind"):
        bv.Tabulated([0.0, 1.0], [1.0, 0.0], kind="cubic")


def test_bad_table_files(tmp_path):
    (tmp_path / "a.csv").write_text("reading,value\n0,1\n1,0\n")
    with pytest.raises(ValueError, match="a.csv.*none of the known formats"):
        bv.load_connection(tmp_path / "a.csv")
    (tmp_path / "b.csv").write_text("s,F\n0,1\n1,x\n")
    with pytest.raises(ValueError, match="b.csv.*two numbers per row"):
        bv.load_connection(tmp_path / "b.csv")
    np.save(tmp_path / "c.npy", np.zeros((4, 3)))
    with pytest.raises(ValueError, match=r"c.npy.*shape \(n, 2\)"):
        bv.load_connection(tmp_path / "c.npy")
    np.savez(tmp_path / "d.npz", x=np.zeros(3))
    with pytest.raises(ValueError, match="d.npz.*'s' and 'F'"):
        bv.load_connection(tmp_path / "d.npz")
