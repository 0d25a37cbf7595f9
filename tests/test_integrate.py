"""Integration: convergence orders, a conserved quantity, CVODES vs scipy, determinism, validation."""

import numpy as np
import pytest
from scipy.integrate import solve_ivp

import bvtheory as bv

POSES = np.array([[3.0, 1.0, 2.5], [-2.0, 2.0, -0.3], [0.5, -3.0, 1.4]])


@pytest.fixture(scope="module")
def veh():
    return bv.Vehicle(bv.inverse_square(), bv.RBF(np.linspace(3.0, -1.0, 10), s_max=4.0))


def _order(veh, method, dts, t_final=2.0, model="two-sensor"):
    ref = bv.simulate(veh, POSES, t_final, model=model, method="cvodes", dt=t_final, rtol=1e-13, atol=1e-13)
    errs = [np.abs(bv.simulate(veh, POSES, t_final, model=model, method=method, dt=h).final - ref.final).max()
            for h in dts]
    return np.polyfit(np.log(dts), np.log(errs), 1)[0], errs


@pytest.mark.parametrize("model", ["two-sensor", "continuous"])
def test_euler_is_first_order(veh, model):
    slope, errs = _order(veh, "euler", np.array([0.04, 0.02, 0.01, 0.005]), model=model)
    assert 0.9 < slope < 1.1, errs


@pytest.mark.parametrize("model", ["two-sensor", "continuous"])
def test_rk4_is_fourth_order(veh, model):
    slope, errs = _order(veh, "rk4", np.array([0.2, 0.1, 0.05, 0.025]), model=model)
    assert 3.7 < slope < 4.3, errs


def test_cvodes_matches_scipy(veh):
    """Independent numerics: scipy's DOP853 on the NumPy (lambdify) right-hand side."""
    m = bv.model_of(veh, "two-sensor")
    traj = bv.simulate(veh, POSES, 5.0, method="cvodes", dt=0.5, rtol=1e-12, atol=1e-12)
    for j, p0 in enumerate(POSES):
        sol = solve_ivp(lambda t, z: m.numpy_rhs(z, veh.params), (0, 5.0), p0, method="DOP853",
                        t_eval=traj.t, rtol=1e-12, atol=1e-12)
        np.testing.assert_allclose(traj.poses[j], sol.y.T, rtol=0, atol=1e-8)


@pytest.mark.parametrize("delta, d", [(0.2, 0.2), (0.1, 0.3), (0.3, 0.1)])
def test_conserved_quantity_of_continuous_model(delta, d):
    """For a radial stimulus, eq. 1 conserves C = r sin(beta) / G(r)^(delta/d), where
    G = F(S(r)) > 0 and beta is the angle between the heading and the outward radial.

    Derivation: with r' = G cos(beta), r phi' = G sin(beta) and theta' = (delta/d) G'(r) sin(beta)
    (the gradient of G is radial), beta = theta - phi obeys beta' = sin(beta)((delta/d) G' - G/r),
    so d ln|sin beta| / dr = (delta/d) G'/G - 1/r, i.e. r sin(beta) G^(-delta/d) is constant.
    In Cartesian form r sin(beta) = x sin(theta) - y cos(theta).
    """
    veh = bv.Vehicle(bv.inverse_distance(), bv.linear(4.0, 1.5), delta=delta, d=d)
    tr = bv.simulate(veh, [3.0, 1.0, 2.5], 4.0, model="continuous", method="cvodes", rtol=1e-12, atol=1e-12)
    x, y, th = tr.poses.T
    G = veh.connection(veh.stimulus(x, y))
    C = (x * np.sin(th) - y * np.cos(th)) / G ** (delta / d)
    assert np.ptp(C) < 1e-7 * abs(C[0])
    # and the quantity is not trivially constant: the pose moves a lot
    assert np.ptp(np.hypot(x, y)) > 0.5


def test_batch_equals_single_and_is_deterministic(veh):
    batch = bv.simulate(veh, POSES, 3.0)
    for j, p in enumerate(POSES):
        single = bv.simulate(veh, p, 3.0)
        assert single.poses.shape == (61, 3)
        np.testing.assert_array_equal(single.poses, batch.poses[j])
    again = bv.simulate(veh, POSES, 3.0)
    np.testing.assert_array_equal(again.poses, batch.poses)
    assert batch.t.shape == (61,) and batch.poses.shape == (3, 61, 3)


def test_euler_step_is_the_model(veh):
    """One Euler step of the CasADi roll-out equals pose + dt * rhs (NumPy, from the same sympy)."""
    m = bv.model_of(veh, "two-sensor")
    tr = bv.simulate(veh, POSES, 0.05)
    np.testing.assert_allclose(tr.poses[:, 1], POSES + 0.05 * m.numpy_rhs(POSES, veh.params), rtol=1e-14)


def test_t_final_zero(veh):
    tr = bv.simulate(veh, POSES[0], 0.0)
    assert tr.poses.shape == (1, 3)


@pytest.mark.parametrize("kwargs, arg", [
    ({"dt": 0.0}, "dt"), ({"dt": -0.1}, "dt"), ({"dt": float("nan")}, "dt"),
    ({"t_final": -1.0}, "t_final"), ({"t_final": float("inf")}, "t_final"), ({"t_final": 1.01}, "t_final"),
    ({"method": "leapfrog"}, "method"), ({"model": "three-sensor"}, "model"),
    ({"poses0": [1.0, 2.0]}, "poses0"), ({"poses0": [[1.0, 2.0, 3.0, 4.0]]}, "poses0"),
    ({"poses0": [1.0, np.nan, 0.0]}, "poses0"), ({"poses0": np.zeros((0, 3))}, "poses0"),
    ({"poses0": "here"}, "poses0"), ({"rtol": 0.0}, "rtol"), ({"on_nonfinite": "ignore"}, "on_nonfinite"),
])
def test_bad_input(veh, kwargs, arg):
    args = {"poses0": POSES, "t_final": 1.0, **kwargs}
    with pytest.raises(ValueError, match=arg):
        bv.simulate(veh, args.pop("poses0"), args.pop("t_final"), **args)


def test_bad_vehicle_type():
    with pytest.raises(TypeError, match="vehicle"):
        bv.simulate("car", POSES, 1.0)


def test_vehicle_validation():
    S, F = bv.inverse_square(), bv.linear(3.0)
    for kw, arg in [({"delta": 0.0}, "delta"), ({"d": -1.0}, "`d`"), ({"delta": float("nan")}, "delta")]:
        with pytest.raises(ValueError, match=arg):
            bv.Vehicle(S, F, **kw)
    with pytest.raises(TypeError, match="connection"):
        bv.Vehicle(S, lambda s: 3 - s)


def test_nonfinite_trajectory_is_reported():
    """F(s) = s^-3 blows up where the stimulus vanishes: far from the source the speed explodes
    and the pose leaves the floats within a few steps."""
    veh = bv.Vehicle(bv.inverse_square(), bv.Connection.from_expr("s**(-3)"))
    with pytest.raises(bv.NonFiniteTrajectoryError, match=r"poses0\[1\].*step"):
        bv.simulate(veh, [[1.0, 0.0, 0.0], [100.0, 0.0, 0.0]], 1.0)
    tr = bv.simulate(veh, [[1.0, 0.0, 0.0], [100.0, 0.0, 0.0]], 1.0, on_nonfinite="flag")
    assert tr.nonfinite_step[0] == -1 and tr.nonfinite_step[1] > 0
