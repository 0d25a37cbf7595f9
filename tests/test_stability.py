"""Local stability: every verdict of bvtheory.stability checked against simulations of the
continuous model on both sides of each threshold (delta/d = 1/2; the oscillation boundary
(q - 1)^2 = 4 q (rho - 1) in rho and in q), plus the curve and no-rest-set branches."""

import json
import math

import numpy as np
import pytest

import bvtheory as bv
from bvtheory.integrate import casadi_rhs
from bvtheory.stability import source_analysis

#: Near the source the log-distance grows like ln t, so the runs report on a geometric time grid
#: up to T_END; by then eta r^2 < 1e-16 and the stimulus has saturated at S0 in double precision.
T_END = 1e8
N_OUT = 1000


def log_time_run(veh, pose, t_end=T_END, n_out=N_OUT, rtol=1e-9):
    """CVODES on the generated continuous-model rhs (bv.integrate.casadi_rhs), reported on a geometric
    time grid (bv.simulate's grid is uniform in t). atol is tiny because x, y shrink to ~1e-8."""
    import casadi as ca

    f = casadi_rhs(bv.model_of(veh, "continuous"))
    z = ca.SX.sym("z", 3)
    p = ca.SX.sym("p", f.size1_in(1))
    tout = list(np.geomspace(1e-2, t_end, n_out))
    integ = ca.integrator("near_source", "cvodes", {"x": z, "p": p, "ode": f(z, p)}, 0.0, tout,
                          {"abstol": 1e-24, "reltol": rtol, "max_num_steps": 10**6})
    return np.asarray(integ(x0=np.asarray(pose, float), p=veh.params)["xf"]).T


def ellipse(c):
    """S = 4/(1 + 0.25 (x^2 + c y^2)): Hessian diag(-2, -2c) at 0; for c > 1 rho = c, x the flatter axis."""
    return bv.Stimulus.from_expr(f"4/(1 + 0.25*(x**2 + {c}*y**2))")


def heading_error(P):
    """Heading minus the direction to the source (atan2(-y, -x)), wrapped to (-pi, pi]."""
    return np.angle(np.exp(1j * (P[:, 2] - np.arctan2(-P[:, 1], -P[:, 0]))))


def sign_changes(y):
    s = np.sign(y[np.abs(y) > 0])
    return int(np.sum(s[:-1] * s[1:] < 0))


# ------------------------------------------------------------------------ delta/d = 1/2


@pytest.mark.parametrize("ratio, verdict", [(0.4, "escapes"), (0.6, "converges")])
def test_delta_over_d_threshold_radial(ratio, verdict):
    """Radial: the heading error psi ~ r^(q - 1), q = 2 delta/d. Below 1/2 it grows and the vehicle
    turns away and leaves (F > 0 everywhere below S0); above, it decays and the vehicle reaches the source."""
    veh = bv.Vehicle(bv.inverse_square(), bv.linear(s0=4.0), delta=0.2 * ratio, d=0.2)
    loc = bv.local_stability(veh)
    assert loc.verdict == verdict
    q = loc.quantities["q"]
    assert q == pytest.approx(2 * ratio) and loc.quantities["rho"] == pytest.approx(1.0)
    for pose in ([0.5, 0.1, np.pi + 0.3], [0.3, 0.0, np.pi - 0.1]):
        P = log_time_run(veh, pose)
        r, psi = np.hypot(P[:, 0], P[:, 1]), heading_error(P)
        small = (r < 0.05) & (np.abs(psi) < 0.3) & (np.abs(psi) > 1e-12)
        slope = np.polyfit(np.log(r[small]), np.log(np.abs(psi[small])), 1)[0]
        assert slope == pytest.approx(q - 1, abs=0.03)
        if verdict == "escapes":
            assert r[-1] > 10.0 and abs(psi[-1]) > 3.0  # driving straight away from the source
        else:
            assert r[-1] < 1e-6 and abs(psi[-1]) < abs(psi[0])


def test_exactly_half_and_flat_F_are_undetermined():
    S = bv.inverse_square()
    assert bv.local_stability(bv.Vehicle(S, bv.linear(s0=4.0), delta=0.1, d=0.2)).verdict == "undetermined"
    loc = bv.local_stability(bv.Vehicle(S, bv.Connection.from_expr("(4 - s)**3")))
    assert loc.verdict == "undetermined" and "F'(S0)" in loc.reason
    flat = bv.Stimulus.from_expr("4 - (x**2 + y**2)**2")
    assert source_analysis(bv.Vehicle(flat, bv.linear(s0=4.0)))["verdict"] == "undetermined"


# ------------------------------------------------------------------------ oscillation threshold


def expected_sign_changes(qa, tau):
    return tau * qa["oscillations_per_log_distance"]


@pytest.mark.parametrize("c, delta, verdict", [
    (1.08, 0.2, "converges"), (1.2, 0.2, "oscillates"),     # q = 2: threshold rho = 9/8
    (2.0, 0.64, "converges"), (2.0, 0.52, "oscillates"),    # rho = 2: threshold q = 3 + 2 sqrt 2 = 5.83
    (2.0, 0.2, "oscillates"),
])
def test_oscillation_threshold(c, delta, verdict):
    veh = bv.Vehicle(ellipse(c), bv.linear(s0=4.0), delta=delta, d=0.2)
    loc = bv.local_stability(veh)
    assert loc.verdict == verdict
    qa = loc.quantities
    assert (qa["discriminant"] < 0) == (verdict == "oscillates")
    assert np.allclose(np.abs(qa["approach_axis"]), [1.0, 0.0])
    for pose in ([0.5, 0.05, np.pi], [0.4, -0.1, np.pi - 0.2]):
        P = log_time_run(veh, pose)
        r = np.hypot(P[:, 0], P[:, 1])
        assert r[-1] < 1e-7  # converged in both cases
        n = sign_changes(P[:, 1])
        if verdict == "converges":
            assert n <= 1  # a real node crosses zero at most once
        else:
            tau = math.log(r[0] / r[-1])
            assert n >= 2 and abs(n - expected_sign_changes(qa, tau)) <= 1.5


def test_approach_along_the_flatter_axis():
    """Along the steep axis (rho < 1) the determinant q (rho - 1) < 0: a saddle. Started near it the
    vehicle turns and arrives along the flatter x axis."""
    veh = bv.Vehicle(ellipse(2.0), bv.linear(s0=4.0), delta=0.2, d=0.2)
    for pose in ([0.02, 0.5, -np.pi / 2 + 0.05], [-0.01, -0.4, np.pi / 2]):
        P = log_time_run(veh, pose)
        assert abs(P[-1, 0]) < 1e-7 and abs(P[-1, 1] / P[-1, 0]) < 0.01


def test_rotated_hessian_axis():
    S = bv.Stimulus.from_expr("4/(1 + 0.25*((x + y)**2/2 + 3*(x - y)**2/2))")
    qa = source_analysis(bv.Vehicle(S, bv.linear(s0=4.0)))
    assert qa["rho"] == pytest.approx(3.0)
    assert np.allclose(np.abs(qa["approach_axis"]), [1 / math.sqrt(2)] * 2)


# ------------------------------------------------------------------------ other branches


@pytest.mark.parametrize("model", ["continuous", "two-sensor"])
def test_stopping_on_a_curve_converges(model):
    veh = bv.Vehicle(bv.inverse_distance(), bv.linear(s0=3.0), delta=0.2, d=0.2)
    loc = bv.local_stability(veh, model)
    assert loc.verdict == "converges" and loc.converges
    ev = np.array(loc.quantities["normal_eigenvalues"][0])
    assert np.all(ev.real < 0)
    traj = bv.simulate(veh, [[2.5, 1.0, 2.0], [-1.0, -3.0, 0.5]], t_final=100.0, model=model)
    assert np.allclose(traj.distance_to()[:, -1], loc.quantities["radius"], atol=1e-3)
    json.dumps(loc.to_dict())


def test_no_rest_set_escapes_by_simulation():
    veh = bv.Vehicle(bv.inverse_square(), bv.linear(s0=5.0))  # F >= 1 everywhere
    loc = bv.local_stability(veh)
    assert loc.verdict == "escapes"
    traj = bv.simulate(veh, [[3.0, 0.0, 3.0], [0.0, -4.0, 1.2]], t_final=100.0)
    assert np.all(traj.distance_to()[:, -1] > 100.0)


def test_vehicle_3b_escapes_facing_the_source():
    """F = s - 3: the rest circle repels facing the source; start poses outside drive away backwards,
    one inside backs onto the circle facing away (the attracting pose the reason mentions)."""
    veh = bv.Vehicle(bv.inverse_square(), bv.linear(s0=3.0, k=-1.0))
    loc = bv.local_stability(veh)
    assert loc.verdict == "escapes" and "3b" in loc.reason and "backwards" in loc.reason
    traj = bv.simulate(veh, [[3.0, 0.0, 3.0], [0.0, -4.0, 1.2], [0.5, 0.2, 2.0]], t_final=100.0)
    d = traj.distance_to()[:, -1]
    r0 = bv.attractor(bv.Vehicle(bv.inverse_square(), bv.linear(s0=3.0)), "two-sensor").radius
    assert np.all(d[:2] > 100.0) and abs(d[2] - r0) < 1e-3
    x, y, th = traj.final[2]
    assert math.cos(th) * x + math.sin(th) * y > 0  # facing away from the source


def test_two_sensor_at_source_undetermined():
    veh = bv.Vehicle(bv.inverse_square(), bv.linear(s0=4.0))
    loc = bv.local_stability(veh, "two-sensor")
    assert loc.verdict == "undetermined" and loc.quantities["continuous"]["verdict"] == "converges"
    json.dumps(loc.to_dict())


def test_validation():
    veh = bv.Vehicle(bv.inverse_square(), bv.linear(s0=4.0))
    with pytest.raises(ValueError, match="`model`"):
        bv.local_stability(veh, "discrete")
    with pytest.raises(ValueError, match="`verdict`"):
        bv.LocalStability("maybe", "")


# ---------------------------------------------------------------- proved local stability (arb)


def test_proved_normal_eigenvalues_contain_the_closed_form():
    from bvtheory.stability import prove_local_stability

    # inverse-square, F = 2 - s: r0 = 2, |grad G| = 2 k eta r0 s0^2 / g0 = 1; eigenvalues -1, -(delta/d) = -2
    veh = bv.Vehicle(bv.inverse_square(), bv.linear(s0=2.0), delta=0.2, d=0.1)
    pr = prove_local_stability(veh)
    assert pr["proved"] and pr["radius"][0] <= 2.0 <= pr["radius"][1]
    (a, b, *_), (c, e, *_) = pr["normal_eigenvalues"]
    assert a <= -2.0 <= b and c <= -1.0 <= e and b - a < 1e-5 and e - c < 1e-5
    assert pr["trace"][1] < 0 < pr["determinant"][0]


def test_proved_two_sensor_eigenvalues_contain_the_numeric_ones():
    from bvtheory._equilibria import equilibria
    from bvtheory.stability import prove_local_stability

    veh = bv.Vehicle(bv.inverse_distance(), bv.linear(s0=3.0), delta=0.2, d=0.05)
    pr = prove_local_stability(veh, "two-sensor")
    numeric = np.sort(next(e for e in equilibria(veh, "two-sensor") if e.facing == "source").normal_eigenvalues.real)
    assert pr["proved"]
    for (lo, hi, *_), v in zip(pr["normal_eigenvalues"], numeric):
        assert lo - 1e-9 <= v <= hi + 1e-9


def test_proof_is_attached_on_request_and_refuses_what_it_cannot_prove():
    from bvtheory.stability import prove_local_stability

    veh = bv.Vehicle(bv.inverse_square(), bv.linear(s0=3.0))
    assert "proof" not in bv.local_stability(veh).to_dict()
    d = bv.local_stability(veh, proved=True).to_dict()
    assert d["proof"]["proved"] is True and "Krawczyk" in d["proof"]["reason"]
    with pytest.raises(ValueError, match="nilpotent"):
        prove_local_stability(bv.Vehicle(bv.inverse_square(), bv.linear(s0=4.0)))
    with pytest.raises(ValueError, match="radial"):
        prove_local_stability(bv.Vehicle(bv.Stimulus.from_expr("4/(1 + 0.25*(x**2 + 2*y**2))"), bv.linear(3.0)))
