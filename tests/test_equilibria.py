"""Equilibria: eigenvalues against the hand formulas (module docstring of bvtheory._equilibria),
the nilpotent Jacobian at the source from the symbolic model, finite-difference Jacobians of the
generated right-hand side, vehicle 3b, and simulations that confirm attracting / repelling."""

import json
import math

import numpy as np
import pytest
import sympy as sp

import bvtheory as bv
from bvtheory._equilibria import classify, normal_part, rest_decay_time
from bvtheory.model import DELTA, STATE, THETA, D

G0, ETA = 4.0, 0.25


def grad_G_inverse_square(s0, k, g0=G0, eta=ETA):
    """|grad G| at r0 for S = g0/(1 + eta r^2), F = k (s0 - s): |F'| |S'(r0)| = k 2 eta r0 s0^2/g0."""
    r0 = math.sqrt((g0 / s0 - 1) / eta)
    return 2 * k * eta * r0 * s0**2 / g0, r0


def grad_S_inverse_distance(r0, g0=G0, eta=ETA):
    """|S'(r)| = g0 eta r (1 + eta r^2)^(-3/2)."""
    return g0 * eta * r0 * (1 + eta * r0**2) ** -1.5


def fd_jacobian(model, pose, params, h=1e-6):
    cols = []
    for j in range(3):
        e = np.zeros(3)
        e[j] = h
        cols.append((model.numpy_rhs(pose + e, params) - model.numpy_rhs(pose - e, params)) / (2 * h))
    return np.column_stack(cols)


@pytest.mark.parametrize("s0, k, delta, d", [(3.0, 1.0, 0.2, 0.2), (2.0, 2.5, 0.2, 0.4), (3.5, 0.7, 0.1, 0.3)])
def test_continuous_eigenvalues_inverse_square(s0, k, delta, d):
    veh = bv.Vehicle(bv.inverse_square(), bv.linear(s0=s0, k=k), delta=delta, d=d)
    eqs = bv.equilibria(veh, "continuous")
    assert [(e.facing, e.kind, e.set_kind) for e in eqs] == [("source", "attracting", "curve"),
                                                             ("away", "repelling", "curve")]
    g, r0 = grad_G_inverse_square(s0, k)
    hand = np.sort([-g, -(delta / d) * g])
    for e, sign in zip(eqs, (1, -1)):
        assert np.hypot(*e.pose[:2]) == pytest.approx(r0, abs=1e-12)
        assert np.allclose(np.sort(e.normal_eigenvalues.real), np.sort(sign * hand), atol=1e-10)
        assert np.allclose(e.normal_eigenvalues.imag, 0, atol=1e-12)
        assert np.min(np.abs(e.eigenvalues)) < 1e-12  # the zero along the circle
    json.dumps(eqs.to_dict())


def test_continuous_eigenvalues_inverse_distance():
    s0, k = 3.0, 1.5
    veh = bv.Vehicle(bv.inverse_distance(), bv.linear(s0=s0, k=k), delta=0.2, d=0.25)
    r0 = math.sqrt(((G0 / s0) ** 2 - 1) / ETA)
    g = k * grad_S_inverse_distance(r0)
    e = bv.equilibria(veh, "continuous")[0]
    assert np.allclose(np.sort(e.normal_eigenvalues.real), np.sort([-g, -(0.2 / 0.25) * g]), atol=1e-10)


@pytest.mark.parametrize("make", [bv.inverse_square, bv.inverse_distance])
def test_two_sensor_eigenvalues_radial_hand_formula(make):
    """eig J = {0, -lambda, -(delta/d) lambda}, lambda = F'(s0) S'(r0) r_m/r0 (facing the source)."""
    s0, k, delta, d = 3.0, 1.0, 0.3, 0.2
    veh = bv.Vehicle(make(), bv.linear(s0=s0, k=k), delta=delta, d=d)
    r0 = bv.attractor(veh, "continuous").radius
    rm = math.sqrt(r0**2 - delta**2 / 4)
    r = sp.Symbol("r", nonnegative=True)
    dS = float(sp.diff(veh.stimulus.radial_profile, r).subs(r, r0))
    lam = (-k) * dS * rm / r0
    eqs = bv.equilibria(veh, "two-sensor")
    assert [e.kind for e in eqs] == ["attracting", "repelling"]
    for e, sign in zip(eqs, (-1, 1)):
        assert np.hypot(*e.pose[:2]) == pytest.approx(rm, abs=1e-12)
        assert np.allclose(np.sort(e.normal_eigenvalues.real), np.sort(sign * np.array([lam, delta / d * lam])),
                           atol=1e-10)


@pytest.mark.parametrize("stim, model", [
    ("radial", "continuous"),
    *(pytest.param(s, m, marks=pytest.mark.slow) for s, m in (("radial", "two-sensor"), ("ellipse", "continuous"),
                                                              ("ellipse", "two-sensor"), ("two-source", "continuous"),
                                                              ("two-source", "two-sensor"))),
])
def test_jacobian_matches_finite_differences(model, stim):
    S = {"radial": bv.inverse_distance(),
         "ellipse": bv.Stimulus.from_expr("4/(1 + 0.25*(x**2 + 2*y**2))"),
         "two-source": bv.inverse_square(centre=(-2.0, 0.0)) + bv.inverse_square(centre=(2.0, 0.0))}[stim]
    veh = bv.Vehicle(S, bv.RBF([3.0, 2.5, 1.5, 0.5, -1.0], s_max=S.peak), delta=0.2, d=0.3)
    eqs = bv.equilibria(veh, model)
    assert eqs
    m = bv.model_of(veh, model)
    for e in eqs:
        assert np.allclose(m.numpy_rhs(e.pose, veh.params), 0.0, atol=1e-9)
        assert np.allclose(e.jacobian, fd_jacobian(m, e.pose, veh.params), atol=1e-6)
        assert e.kind == ("attracting" if e.facing == "source" else "repelling")


def test_symbolic_jacobian_at_the_source_is_nilpotent():
    """F(S(0)) = 0: rows 1-2 and the last column of J vanish for every heading; the one non-zero row is
    -(delta/d) F'(S0) (D^2 S(0) e_p)^T, so J^2 = 0 and every eigenvalue is 0."""
    k = 1.3
    veh = bv.Vehicle(bv.inverse_square(), bv.linear(s0=4.0, k=k), delta=0.2, d=0.3)
    J = bv.model_of(veh, "continuous").jacobian
    at_source = sp.simplify(J.subs({STATE[0]: 0, STATE[1]: 0}))
    e_p = sp.Matrix([-sp.sin(THETA), sp.cos(THETA)])
    hess = sp.Matrix([[-2 * G0 * ETA, 0], [0, -2 * G0 * ETA]])
    expected_row = -(DELTA / D) * (-k) * (hess * e_p).T
    assert at_source[:2, :] == sp.zeros(2, 3)
    assert sp.simplify(at_source[2, 2]) == 0
    assert sp.simplify(at_source[2, :2] - expected_row) == sp.zeros(1, 2)
    assert sp.simplify(at_source**2) == sp.zeros(3, 3)
    (e,) = bv.equilibria(veh, "continuous")
    assert (e.set_kind, e.kind, e.facing) == ("point-all-headings", "non-hyperbolic", "any")
    assert np.allclose(e.eigenvalues, 0) and np.allclose(e.jacobian[:2], 0) and not np.allclose(e.jacobian, 0)
    assert bv.equilibria(veh, "two-sensor") == ()  # no rest pose: the sensors can't both read 4


def test_vehicle_3b_facing_the_source_repels():
    """F = s - s0 (k = -1) increases: facing the source, grad G . u = +|grad S| > 0 (repelling); facing away
    the vehicle backs onto the set (F < 0 outside), so that heading attracts, by moving backwards."""
    veh = bv.Vehicle(bv.inverse_square(), bv.linear(s0=3.0, k=-1.0))
    assert bv.attractor(veh, "continuous").kind == "none"
    for model in ("continuous", "two-sensor"):
        kinds = {e.facing: e.kind for e in bv.equilibria(veh, model)}
        assert kinds == {"source": "repelling", "away": "attracting"}


def test_no_zero_no_equilibria():
    veh = bv.Vehicle(bv.inverse_square(), bv.linear(s0=5.0))
    assert bv.equilibria(veh) == () and bv.equilibria(veh).to_dict() == {"equilibria": []}


def test_classify_and_normal_part():
    assert classify([-1, -2]) == "attracting" and classify([1, 2]) == "repelling"
    assert classify([-1, 2]) == "saddle" and classify([0.0, -1]) == "non-hyperbolic"
    assert classify([-1 + 2j, -1 - 2j]) == "attracting"
    assert normal_part(np.array([-1.0, 1e-14, -2.0]), 1).tolist() == [-1.0, -2.0]


def test_attracting_and_repelling_confirmed_by_simulation():
    """Perturb the rest pose facing the source: returns to the circle; facing away: leaves it."""
    veh = bv.Vehicle(bv.inverse_square(), bv.linear(s0=3.0), delta=0.2, d=0.2)
    r0 = bv.attractor(veh, "continuous").radius
    att, rep = bv.equilibria(veh, "continuous")
    eps = np.array([1e-3, -1e-3, 1e-3])
    traj = bv.simulate(veh, np.array([att.pose + eps, rep.pose + eps]), t_final=30.0, model="continuous",
                       method="rk4", dt=0.05)
    dist = np.abs(traj.distance_to() - r0)
    assert dist[0, -1] < 1e-6
    assert dist[1, -1] > 0.1


# ------------------------------------------------------------------------ rest sets that attract in part


def test_rest_set_that_is_part_attracting_part_saddle_says_which():
    """Two sources at (+-2, 0), s0 = 3.999: the chords across the narrow waist attract on some arcs
    and are saddles on others. The set is "mixed" (not "non-hyperbolic"), with the kind per pose;
    checked by plain simulation: pushed by 1e-4, a pose called attracting stays within 5e-4, a pose
    called a saddle is carried more than 2e-3 away (measured: 1.0e-4 - 3.7e-4 and 4.3e-3 - 0.11)."""
    S = bv.inverse_square(centre=(-2.0, 0.0)) + bv.inverse_square(centre=(2.0, 0.0))
    veh = bv.Vehicle(S, bv.linear(s0=3.999), delta=0.2, d=0.2)
    eqs = bv.equilibria(veh, "two-sensor")
    mixed = [e for e in eqs if e.facing == "source" and e.kind == "mixed"]
    assert mixed, [(e.facing, e.kind) for e in eqs]
    e = mixed[0]
    counts = e.kind_counts
    assert set(counts) == {"attracting", "saddle"} and sum(counts.values()) == len(e.sample_poses)
    assert 0 < e.attracting_fraction < 1
    assert f"attracting on {counts['attracting']} of {len(e.point_kinds)}" in e.reason
    assert sum((b - a) % len(e.point_kinds) + 1 for a, b, _ in e.arcs) == len(e.point_kinds)
    rng = np.random.default_rng(1)
    for kind, bound in (("attracting", 5e-4), ("saddle", 2e-3)):
        for i in [i for i, k in enumerate(e.point_kinds) if k == kind][:3]:
            p = e.sample_poses[i]
            traj = bv.simulate(veh, p + 1e-4 * rng.standard_normal((8, 3)), t_final=200.0, model="two-sensor")
            drift = np.max(np.linalg.norm(traj.final[:, :2] - p[:2], axis=1))
            assert (drift < bound) if kind == "attracting" else (drift > bound), (kind, i, drift)
    # the saddle poses have an eigenvalue with Re > 0 by a finite-difference Jacobian of the model
    m = bv.model_of(veh, "two-sensor")
    i = e.point_kinds.index("saddle")
    ev = np.linalg.eigvals(fd_jacobian(m, e.sample_poses[i], veh.params))
    assert np.max(ev.real) > 1e-3
    json.dumps(eqs.to_dict())
    loc = bv.local_stability(veh, "two-sensor")
    assert loc.verdict == "converges" and "part of it only" in loc.reason
    assert 0 < loc.quantities["attracting_fraction"] < 1
    assert any(p["kind"] == "mixed" for p in loc.quantities["parts"])


@pytest.mark.parametrize("d", [0.05, 0.4])
def test_rest_decay_time_of_the_two_sensor_circle_is_the_closed_form(d):
    """F = k (s0 - s), inverse-square: the normal eigenvalues are -lambda and -(delta/d) lambda with
    lambda = k |S'(r0)| r_m / r0 (module docstring), so the slowest decay time is
    1 / (min(1, delta/d) lambda); it grows without bound as s0 -> S(delta/2) (r_m -> 0)."""
    g0, eta, delta, k = 4.0, 0.25, 0.2, 1.5
    taus = []
    for s0 in (3.2, 3.9, 3.985):
        veh = bv.Vehicle(bv.inverse_square(g0, eta), bv.linear(s0=s0, k=k), delta=delta, d=d)
        r0 = np.sqrt((g0 / s0 - 1) / eta)
        rm = np.sqrt(r0**2 - delta**2 / 4)
        lam = k * 2 * g0 * eta * r0 / (1 + eta * r0**2) ** 2 * rm / r0
        taus.append(rest_decay_time(veh))
        assert taus[-1] == pytest.approx(1 / (min(1.0, delta / d) * lam), rel=1e-7)
    assert taus[0] < taus[1] < taus[2]
    above = bv.Vehicle(bv.inverse_square(g0, eta), bv.linear(s0=3.995), delta=delta, d=d)   # > S(delta/2)
    assert rest_decay_time(above) == np.inf
