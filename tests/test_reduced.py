"""The exact (r, alpha) Euler map against the full 3-D Euler roll-out (bv.simulate)."""

import numpy as np
import pytest

import bvtheory as bv
from bvtheory.proofs._reduced_map import from_reduced, map_params, pose_map, reduced_map, to_reduced


def _vehicles():
    rng = np.random.default_rng(3)
    yield bv.Vehicle(bv.inverse_square(), bv.linear(s0=3.0))
    yield bv.Vehicle(bv.inverse_distance(centre=(0.5, -1.0)), bv.linear(s0=3.5), delta=0.5, d=1.0)
    yield bv.Vehicle(bv.inverse_square(g0=3.0, eta=0.4, centre=(-2.0, 1.0)), bv.RBF(rng.uniform(-1, 3, 10), s_max=3.0))
    yield bv.Vehicle(bv.inverse_distance(), bv.RBF(np.linspace(3.0, -1.0, 10), s_max=4.0), delta=0.3, d=0.1)


@pytest.mark.parametrize("veh", list(_vehicles()))
def test_iterated_map_equals_3d_euler_rollout(veh):
    f = reduced_map(veh)
    p = map_params(veh, 0.05)
    poses0 = bv.sample_start_poses(1, 25, source=veh.stimulus.source)
    traj = bv.simulate(veh, poses0, 15.0, method="euler", dt=0.05)  # 300 steps
    z = to_reduced(traj.poses, veh.stimulus.source)
    orbit = np.swapaxes(f.iterate(z[:, 0], p, z.shape[1] - 1), 0, 1)
    assert np.max(np.abs(orbit[..., 0] - z[..., 0])) < 1e-9
    dalpha = np.angle(np.exp(1j * (orbit[..., 1] - z[..., 1])))  # alpha' is not wrapped
    assert np.max(np.abs(dalpha)) < 1e-9


def test_pose_map_equals_one_euler_step():
    veh = bv.Vehicle(bv.inverse_square() + bv.inverse_square(centre=(3.0, 0.0)), bv.linear(s0=3.0))
    g = pose_map(veh)
    p0 = bv.sample_start_poses(2, 10)
    traj = bv.simulate(veh, p0, 0.05, method="euler")
    np.testing.assert_allclose(g(p0, map_params(veh, 0.05)), traj.poses[:, -1], atol=1e-12)


def test_rest_point_is_a_fixed_point_and_alpha_zero_invariant():
    veh = bv.Vehicle(bv.inverse_square(), bv.linear(s0=2.0))
    f = reduced_map(veh)
    r_star = bv.attractor(veh).radius  # sqrt(4 - delta^2/4), closed form
    z1 = f(np.array([[r_star, 0.0], [3.0, 0.0]]), map_params(veh, 0.05))
    assert abs(z1[0, 0] - r_star) < 1e-12 and z1[0, 1] == 0.0
    assert z1[1, 1] == 0.0  # facing the source it keeps facing it
    assert z1[1, 0] < 3.0  # and drives towards it (F(S(3)) > 0)


def test_coordinates_round_trip_and_non_radial_refused():
    z = np.array([[2.0, 0.3], [5.0, -3.0]])
    src = (1.0, -2.0)
    np.testing.assert_allclose(to_reduced(from_reduced(z, src), src), z, atol=1e-14)
    veh = bv.Vehicle(bv.Stimulus.from_expr("4/(1 + x**2/4 + y**2)"), bv.linear(s0=3.0))
    with pytest.raises(ValueError, match="radial"):
        reduced_map(veh)


def test_jacobian_matches_finite_differences():
    veh = bv.Vehicle(bv.inverse_distance(), bv.RBF(np.linspace(3.0, -1.0, 10), s_max=4.0))
    f = reduced_map(veh)
    p = map_params(veh, 0.05)
    z = np.array([[2.5, 0.4]])
    J = f.jac(z, p)[0]
    h = 1e-6
    fd = np.column_stack([(f(z + h * e, p) - f(z - h * e, p))[0] / (2 * h) for e in np.eye(2)])
    np.testing.assert_allclose(J, fd, atol=1e-7)


@pytest.mark.parametrize("veh", list(_vehicles())[::3])
def test_divided_difference_form_equals_the_derived_map(veh):
    from bvtheory.proofs import _numpy_intervals as iv

    f = reduced_map(veh)
    p = map_params(veh, 0.05)
    assert f.iv_exprs is not None
    prog = iv.compile(list(f.iv_exprs), [*f.state, *f.params])
    rng = np.random.default_rng(0)
    z = np.column_stack([rng.uniform(0.05, 9.0, 5000), rng.uniform(-np.pi, np.pi, 5000)])
    ins = [*z.T, *(np.full(len(z), v) for v in p)]
    (rr, aa), cut = prog(ins, ins)  # thin boxes: the form alone, no intersection with the other
    v = f(z, p)
    assert not cut.any()
    assert np.all((rr[0] <= v[:, 0]) & (v[:, 0] <= rr[1]))
    assert np.all((aa[0] <= v[:, 1]) & (v[:, 1] <= aa[1]))
