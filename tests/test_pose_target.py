"""The proved target around a two-sensor rest curve (bvtheory.proofs._pose_target), checked against hand
derivations, the reduced map's known eigenvalues, plain float simulation and the arb re-check."""

import copy

import numpy as np
import pytest
import sympy as sp

import bvtheory as bv
from bvtheory.certificates._pose_target_checker import arb_contains, verify_pose_target
from bvtheory.model import F_FUN, S_FUN, model_of, sensor_positions, two_sensor, wheel_speed_model
from bvtheory.proofs import _pose_target as pt
from bvtheory.proofs._reduced_map import map_params, pose_map, reduced_map

DT = 0.05
ELLIPSE = "4/(1 + 0.25*((x/1.5)**2 + y**2))"
DOMAIN = (np.array([-8.0, -8.0, -np.pi]), np.array([8.0, 8.0, np.pi]))


def _radial():
    return bv.Vehicle(bv.inverse_square(), bv.linear(s0=3.0))


def _ellipse():
    return bv.Vehicle(bv.Stimulus.from_expr(ELLIPSE), bv.linear(s0=3.0))


def _two_sources():
    return bv.Vehicle(bv.inverse_square() + bv.inverse_square(centre=(3.0, 0.5)), bv.linear(s0=3.0))


def _few_pieces(veh, idx):
    """A target of the pieces proved at a few of the attractor's rest poses (fast)."""
    att = bv.attractor(veh, "two-sensor")
    P = pt._pose(veh)
    s0 = pt._bracket_zero(P, att.s0)
    pieces = []
    for i in idx:
        z = np.array([*att.points[i], att.headings[i]])
        for scale in pt.CORE_SCALES:
            piece, why = pt._prove_piece(P, z, s0, DT, None, scale)
            if piece is not None:
                break
        assert piece is not None, why
        pieces.append(piece)
    return pt.PoseTarget(tuple(pieces), s0[0], s0[1], veh)


@pytest.fixture(scope="module")
def ellipse_target():
    return _few_pieces(_ellipse(), (0, 17, 35, 83, 130))


@pytest.fixture(scope="module")
def radial_target():
    return _few_pieces(_radial(), (0, 25, 60))


# ------------------------------------------------------------------------ symbolic


def test_rhs_is_wheel_matrix_times_wheel_speeds_exactly():
    B = pt.wheel_matrix()
    xr, xl = sensor_positions()
    vl, vr = sp.symbols("VL VR")
    gen = two_sensor().rhs.xreplace({F_FUN(S_FUN(xl[0], xl[1])): vl, F_FUN(S_FUN(xr[0], xr[1])): vr})
    assert (gen - B * sp.Matrix([vl, vr])).applyfunc(sp.expand) == sp.zeros(3, 1)
    # and for a concrete non-radial vehicle, with its own stimulus and connection (their written
    # constants as symbols, as the target reads them)
    from bvtheory.proofs._constants import SymbolicVehicle

    veh = _ellipse()
    P = pt._pose(veh)
    sv = SymbolicVehicle(veh)
    F = sv.connection.template(veh.connection.param_symbols)
    s = sp.Symbol("s", real=True)
    V = sp.Matrix([F.xreplace({s: r}) for r in P.readings])
    assert (two_sensor(sv).rhs - B * V).applyfunc(sp.expand) == sp.zeros(3, 1)


def test_wheel_matrix_matches_finite_differences_of_the_wheel_speed_model():
    m = wheel_speed_model()  # rhs in (x, y, theta) driven by the parameters (d, v_r, v_l)
    rng = np.random.default_rng(1)
    B = sp.lambdify([sp.Symbol("theta", real=True), sp.Symbol("d", positive=True)], pt.wheel_matrix())
    for _ in range(5):
        z = rng.normal(size=3)
        d, vr, vl = 0.05, rng.normal(), rng.normal()
        h = 1e-6
        col_l = (m.numpy_rhs(z, [d, vr, vl + h]) - m.numpy_rhs(z, [d, vr, vl - h])) / (2 * h)
        col_r = (m.numpy_rhs(z, [d, vr + h, vl]) - m.numpy_rhs(z, [d, vr - h, vl])) / (2 * h)
        np.testing.assert_allclose(np.column_stack([col_l, col_r]), np.array(B(z[2], d), float), atol=1e-8)


def test_rhs_equals_B_times_readings_numerically_on_a_non_radial_vehicle():
    veh = _two_sources()
    P = pt._pose(veh)
    rng = np.random.default_rng(2)
    z = rng.uniform(-2, 2, size=(20, 3))
    s, _ = P.readings_jac(z)
    V = veh.connection(s)
    rhs = model_of(veh).numpy_rhs(z, veh.params)
    BV = np.stack([P.wheel_matrix(t) @ v for t, v in zip(z[:, 2], V)])
    np.testing.assert_allclose(rhs, BV, rtol=1e-12, atol=1e-12)


# ------------------------------------------------------------------------ known answer


@pytest.mark.parametrize("veh", [_radial(), bv.Vehicle(bv.inverse_distance(), bv.linear(s0=2.5))])
def test_radial_eigenvalues_of_M_equal_the_reduced_maps(veh):
    att = bv.attractor(veh, "two-sensor")
    P = pt._pose(veh)
    r = att.radius
    ev_red = np.sort_complex(np.linalg.eigvals(reduced_map(veh).jac(np.array([[r, 0.0]]), map_params(veh, DT))[0]))
    for i in (0, 37, 111):
        z = pt._project(P, np.array([[*att.points[i], att.headings[i]]]), att.s0)
        M = np.eye(2) + DT * pt._m_star(P, z, att.s0)[0]
        np.testing.assert_allclose(np.sort_complex(np.linalg.eigvals(M)), ev_red, atol=1e-10)
        # and the 3-D Jacobian has these and the eigenvalue 1 along the rest circle
        J3 = pose_map(veh).jac(z, map_params(veh, DT))[0]
        ev3 = np.sort_complex(np.linalg.eigvals(J3))
        np.testing.assert_allclose(ev3, np.sort_complex(np.r_[ev_red, 1.0]), atol=1e-9)


# ------------------------------------------------------------------------ soundness by simulation


def _g(P, z, s0):
    s, _ = P.readings_jac(z)
    return s - s0


def _sample_in_piece(P, piece, s0, n, rng):
    """Points of N (float check with a margin): uniform in the core, moved to a uniform target
    reading error T u by minimum-norm Newton steps, kept if inside the core and |T_inv g| <= 0.999 rho."""
    lo, hi = piece.core_lo, piece.core_hi
    z = rng.uniform(lo, hi, size=(n, 3))
    u = rng.uniform(-piece.rho, piece.rho, size=(n, 2))
    want = u @ piece.T.T
    for _ in range(4):
        s, J = P.readings_jac(z)
        z = z - np.einsum("nij,nj->ni", np.linalg.pinv(J), s - s0 - want)
    w = _g(P, z, s0) @ piece.T_inv.T
    ok = np.all((z >= lo) & (z <= hi), axis=1) & (np.max(np.abs(w), axis=1) <= 0.999 * piece.rho)
    return z[ok]


@pytest.mark.slow
@pytest.mark.parametrize("which", ["ellipse_target", "radial_target"])
def test_orbits_from_N_stay_in_the_hull_contract_and_come_to_rest(which, request):
    target = request.getfixturevalue(which)
    veh = target.vehicle
    P = pt._pose(veh)
    s0 = 0.5 * (target.s0_lo + target.s0_hi)
    f, par = pose_map(veh), map_params(veh, DT)
    rng = np.random.default_rng(7)
    total = 0
    for piece in target.pieces:
        z0 = _sample_in_piece(P, piece, s0, 800, rng)
        assert len(z0) > 100
        total += len(z0)
        z = z0.copy()
        bound = piece.rho
        for k in range(3000):
            z = f(z, par)
            bound *= piece.q_proved
            assert np.all((z >= piece.hull_lo - 1e-12) & (z <= piece.hull_hi + 1e-12)), f"left H at step {k + 1}"
            assert np.all(np.abs(z - z0) <= piece.drift + 1e-12), f"drift bound broken at step {k + 1}"
            w = np.max(np.abs(_g(P, z, s0) @ piece.T_inv.T), axis=1)
            assert np.all(w <= bound + 1e-12), f"|T_inv g| above q^k rho at step {k + 1}"
        assert np.max(np.abs(_g(P, z, s0))) < 1e-9  # at rest: both sensors read s0
        assert np.max(np.abs(f(z, par) - z)) < 1e-9
    assert total > 1000


@pytest.mark.parametrize("which", ["ellipse_target", "radial_target"])
def test_boxes_that_contains_accepts_lie_in_N(which, request):
    target = request.getfixturevalue(which)
    P = pt._pose(target.vehicle)
    s0 = 0.5 * (target.s0_lo + target.s0_hi)
    rng = np.random.default_rng(3)
    accepted = 0
    for piece in target.pieces:
        c = _sample_in_piece(P, piece, s0, 400, rng)
        half = rng.uniform(0.0, 1.0, size=(len(c), 1)) * np.array([2e-3, 2e-3, 1e-2])
        shift = 2 * np.pi * rng.integers(-2, 3, size=len(c))
        lo, hi = c - half, c + half
        lo[:, 2] += shift
        hi[:, 2] += shift
        inside = target.contains(lo, hi)
        accepted += int(inside.sum())
        for i in np.flatnonzero(inside)[:60]:
            pts = rng.uniform(lo[i], hi[i], size=(50, 3))
            pts = np.vstack([pts, lo[i], hi[i]])
            pts[:, 2] -= shift[i]
            ok_any = False
            for p in target.pieces:  # the same piece must hold every point of the box
                in_core = np.all((pts >= p.core_lo - 1e-12) & (pts <= p.core_hi + 1e-12))
                w = np.max(np.abs(_g(P, pts, s0) @ p.T_inv.T))
                ok_any |= bool(in_core and w <= p.rho * (1 + 1e-9))
            assert ok_any
    assert accepted > 200


def test_contains_rejects_boxes_outside_every_core_and_far_from_the_curve(ellipse_target):
    t = ellipse_target
    c = t.pieces[0].centre
    lo = np.array([c - 1e-4, c + [0.5, 0, 0] - 1e-4, c + [0, 0, 1.0] - 1e-4, c - 1.0])
    hi = np.array([c + 1e-4, c + [0.5, 0, 0] + 1e-4, c + [0, 0, 1.0] + 1e-4, c + 1.0])
    assert t.contains(lo, hi).tolist() == [True, False, False, False]
    assert t.contains(np.empty((0, 3)), np.empty((0, 3))).shape == (0,)


# ------------------------------------------------------------------------ the arb re-check


def test_arb_verifier_confirms_an_honest_target_and_rejects_tampered_ones(ellipse_target):
    d = ellipse_target.to_dict()
    veh = ellipse_target.vehicle.to_dict()
    assert verify_pose_target(d, veh, DT) == []
    lowered = copy.deepcopy(d)
    lowered["pieces"][1]["q"] = 0.9  # below the slow eigenvalue (about 0.94) of M at the rest pose: false
    assert any("exceeds the claimed" in f for f in verify_pose_target(lowered, veh, DT))
    raised = copy.deepcopy(d)
    raised["pieces"][2]["rho"] *= 1.5
    assert verify_pose_target(raised, veh, DT)
    shrunk = copy.deepcopy(d)
    p = shrunk["pieces"][0]
    p["hull_lo"] = [c - 0.3 * w for c, w in zip(p["core_lo"], p["drift"])]  # a margin below the drift
    p["hull_hi"] = [c + 0.3 * w for c, w in zip(p["core_hi"], p["drift"])]
    assert any("drift" in f for f in verify_pose_target(shrunk, veh, DT))
    bad_s0 = copy.deepcopy(d)
    bad_s0["s0_lo"], bad_s0["s0_hi"] = 3.1, 3.2
    assert any("bracket" in f for f in verify_pose_target(bad_s0, veh, DT))
    assert verify_pose_target(d, veh, 0.08)  # another dt is another map: q or the drift must fail


def test_arb_contains_agrees_with_contains(ellipse_target):
    t = ellipse_target
    d, veh = t.to_dict(), t.vehicle.to_dict()
    for p in t.pieces[:3]:
        c = p.centre
        for shift in (0.0, 2 * np.pi, -4 * np.pi):
            lo, hi = c - 2e-4 + [0, 0, shift], c + 2e-4 + [0, 0, shift]
            assert t.contains(lo[None], hi[None])[0]
            assert arb_contains(d, veh, DT, lo, hi)
    far = t.pieces[0].centre + [0.3, 0.0, 0.0]
    assert not arb_contains(d, veh, DT, far - 1e-4, far + 1e-4)


def test_to_dict_is_json_with_exact_floats(ellipse_target):
    import json

    d = ellipse_target.to_dict()
    back = json.loads(json.dumps(d))
    assert back == d and back["kind"] == "rest-curve-pieces"
    p0 = ellipse_target.pieces[0]
    assert back["pieces"][0]["rho"] == p0.rho and back["pieces"][0]["T_inv"] == p0.T_inv.tolist()
    again = pt.PoseTarget.from_dict(back, ellipse_target.vehicle)
    assert again.to_dict() == d and "pieces" in again.hypothesis()
    c = ellipse_target.pieces[1].centre
    assert again.contains(c - 1e-5, c + 1e-5).tolist() == [True]
    assert ellipse_target.rho == min(p.rho for p in ellipse_target.pieces) > 0
    assert ellipse_target.q == max(p.q for p in ellipse_target.pieces) < 1


# ------------------------------------------------------------------------ whole targets


def test_no_rest_curve_gives_none_with_a_reason():
    veh = bv.Vehicle(bv.inverse_square(), bv.linear(s0=5.0))  # F > 0 on [0, S(source)] = [0, 4]
    target, why = pt.prove_pose_target(veh, DT, *DOMAIN)
    assert target is None and "rest curve" in why


def test_a_domain_missing_the_rest_curve_gives_none():
    target, why = pt.prove_pose_target(_ellipse(), DT, np.array([3.0, 3.0, -np.pi]), np.array([6.0, 6.0, np.pi]))
    assert target is None and "outside" in why


@pytest.mark.slow
@pytest.mark.parametrize("make", [_ellipse, _two_sources])
def test_the_whole_stable_rest_curve_is_covered(make):
    veh = make()
    att = bv.attractor(veh, "two-sensor")
    target, why = pt.prove_pose_target(veh, DT, *DOMAIN, attractor=att)
    assert target is not None, why
    poses = att.poses
    inside = target.contains(poses - 1e-7, poses + 1e-7)
    assert inside.mean() > 0.98, inside.mean()
    assert verify_pose_target(target.to_dict(), veh.to_dict(), DT) == []


@pytest.mark.slow
def test_a_ten_kernel_rbf_connection_proves_and_re_checks():
    # F' comes from a table of enclosures: the natural interval extension of a 10-kernel network
    # overestimated so much that most of the curve did not prove (12% of its poses covered)
    from bvtheory.connection import RBF

    ss = np.linspace(0, 4, 200)
    phi = np.exp(-0.5 * ((ss[:, None] - np.linspace(0, 4, 10)[None]) / (4 / 9)) ** 2)
    F = RBF(np.linalg.lstsq(phi, 3.5 - ss, rcond=None)[0], s_max=4.0)
    veh = bv.Vehicle(bv.Stimulus.from_expr(ELLIPSE), F)
    target = _few_pieces(veh, (0, 35, 90))
    assert verify_pose_target(target.to_dict(), veh.to_dict(), DT) == []
    P = pt._pose(veh)
    s0 = 0.5 * (target.s0_lo + target.s0_hi)
    f, par = pose_map(veh), map_params(veh, DT)
    rng = np.random.default_rng(11)
    for piece in target.pieces:
        z0 = _sample_in_piece(P, piece, s0, 300, rng)
        z = z0
        for _ in range(2000):
            z = f(z, par)
            assert np.all((z >= piece.hull_lo - 1e-12) & (z <= piece.hull_hi + 1e-12))
        assert np.max(np.abs(_g(P, z, s0))) < 1e-8
