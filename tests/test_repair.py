"""bv.repair: the nearest valid-by-construction F, proved to pass (i)-(iii), with its distance."""

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

import bvtheory as bv

SQ = bv.inverse_square()


def test_a_member_of_the_family_is_its_own_repair():
    """A learned F that already is a monotone-family member (zero inside the allowed range, every
    coefficient above the floor) comes back unchanged: same zero, distance ~ 0."""
    fam = bv.monotone_for(SQ, 0.2, 7)
    F = fam.with_params(np.array([0.3, -0.5, 1.0, 0.2, 0.8, -0.2, 0.4, 0.5]))
    rep = bv.repair(bv.Vehicle(SQ, F), n=7, basin_samples=0)
    assert rep.kept_zero and rep.s_star == pytest.approx(F.s_star, abs=1e-12)
    assert rep.max_distance < 1e-8 and rep.passed


def test_repair_keeps_a_valid_zero_and_reports_the_distance():
    F = bv.RBF([1.0, 1.2, 0.8, 0.3, -0.4], s_max=4.0)         # F' > 0 at low readings: fails (iii)
    veh = bv.Vehicle(SQ, F)
    assert not bv.check(veh, basin_samples=0).conditions["monotonicity"]["passed"]
    rep = bv.repair(veh, basin_samples=0)
    s0 = bv.zero_crossing(F, rep.readings[0], 4.0)
    assert rep.kept_zero and rep.s_star == pytest.approx(s0, abs=1e-9)
    s = np.linspace(*rep.readings, 401)
    diff = np.abs(F(s) - rep.connection(s))
    assert rep.max_distance == pytest.approx(diff.max())
    assert rep.rms_distance == pytest.approx(np.sqrt(np.mean(diff**2)))
    d = rep.to_dict()
    assert d["passed"] and d["conditions"]["monotonicity"] and d["connection"]["type"] == "monotone"


def test_repair_moves_a_zero_outside_the_rest_range_inside_it():
    """No zero in the square (F = 4.5 - s) or one too far out (F = 2 - s): s* lands in
    (0.75 S(0), S(delta/2)), where the two-sensor vehicle has a rest set."""
    hi = 4.0 / (1 + 0.25 * 0.1**2)
    for F in (bv.linear(s0=4.5), bv.linear(s0=2.0)):
        rep = bv.repair(bv.Vehicle(SQ, F), basin_samples=0)
        assert not rep.kept_zero and 3.0 < rep.s_star < hi and rep.passed


def _slowest_decay(veh):
    """1 / min(-Re) of the normal eigenvalues of the two-sensor rest set facing the source, from
    bv.equilibria's full linearisation (every sampled pose), independently of the repair's scan."""
    eqs = [e for e in bv.equilibria(veh, "two-sensor") if e.facing == "source"]
    assert eqs and all(e.kind == "attracting" for e in eqs)
    return -1.0 / max(float(e.normal_real_range[:, 1].max()) for e in eqs)


def test_repair_of_a_zero_above_the_range_has_a_fast_rest_circle():
    """F = 4.5 - s (no zero in the square, its fit wants s* at the top of the range, where the rest
    circle barely exists): the repaired vehicle's slowest decay time is at most the bound, 1/5 of
    the check's horizon, and the range's top end is where the bound is met with equality."""
    from bvtheory._basins import DEFAULT_T_FINAL
    from bvtheory._repair import REST_DECAY_FRACTION

    hi = bv.connection.two_sensor_rest_limit(SQ, 0.2)
    rep = bv.repair(bv.Vehicle(SQ, bv.linear(s0=4.5)), basin_samples=0)
    assert rep.decay_bound == pytest.approx(REST_DECAY_FRACTION * DEFAULT_T_FINAL) == pytest.approx(6.0)
    assert rep.decay_met and not rep.kept_zero and 3.0 < rep.s_star < hi
    assert _slowest_decay(rep.vehicle) <= rep.decay_bound * (1 + 1e-9)
    assert rep.decay_time == pytest.approx(_slowest_decay(rep.vehicle), rel=1e-9)
    # the fit wants the top: s* is the range's top end, where the decay time meets the bound
    assert rep.s_star_top == pytest.approx(rep.s_star) and rep.decay_time == pytest.approx(6.0, rel=1e-2)
    d = rep.to_dict()["rest_decay"]
    assert d["met"] and d["time"] <= d["bound"] == pytest.approx(6.0) and d["horizon"] == 30.0


def test_a_kept_zero_whose_rest_circle_is_too_slow_is_moved():
    """A family member with its zero 0.25% of the range below S(delta/2) fits itself exactly, but its
    rest circle decays in about 12 time units, twice the bound: the repair moves s* down to where
    it decays in 6, at the cost of a non-zero distance."""
    fam = bv.monotone_for(SQ, 0.2, 7)
    F = fam.with_params(np.array([0.3, -0.5, 1.0, 0.2, 0.8, -0.2, 0.4, 6.0]))
    assert _slowest_decay(bv.Vehicle(SQ, F)) > 1.5 * 6.0
    rep = bv.repair(bv.Vehicle(SQ, F), n=7, basin_samples=0)
    assert not rep.kept_zero and rep.s_star < F.s_star and rep.decay_met
    assert _slowest_decay(rep.vehicle) <= 6.0 * (1 + 1e-9)
    assert rep.max_distance > 1e-3 and rep.passed


def test_a_repaired_vehicles_basin_is_decided_by_the_proof():
    """The repair of F = 4.5 - s (whose old s* left the proof with nothing to settle): bv.check's
    basin is decided by the proof, and an independent plain simulation of other start poses
    agrees with the proved bounds [reach, 1 - leave]."""
    rep = bv.repair(bv.Vehicle(SQ, bv.linear(s0=4.5)), basin_samples=64)
    basin = rep.check.conditions["basin"]
    assert basin["decided_by"] == "proof" and rep.passed
    assert basin["reach"] >= 0.9
    sampled = bv.basins(rep.vehicle, n=400, seed=12345).fractions["attractor"]
    # 400 poses: a 4-sigma binomial band around the proved interval
    tol = 4 * np.sqrt(0.25 / 400)
    assert basin["reach"] - tol <= sampled <= 1 - basin["leave"] + tol


def test_repair_rejects_nonsense():
    with pytest.raises(TypeError, match="`vehicle`"):
        bv.repair("F")
    with pytest.raises(ValueError, match="`readings`"):
        bv.repair(bv.Vehicle(SQ, bv.linear(s0=3.5)), readings=[1.0, 1.0])
    with pytest.raises(ValueError, match="`n`"):
        bv.repair(bv.Vehicle(SQ, bv.linear(s0=3.5)), n=1)


@pytest.mark.slow
@settings(max_examples=12, deadline=None)
@given(weights=st.lists(st.floats(-3.0, 3.0, allow_nan=False), min_size=7, max_size=7),
       stim=st.sampled_from(["inverse-square", "inverse-distance"]), delta=st.sampled_from([0.2, 1.0]),
       lo=st.floats(0.05, 2.0), width=st.floats(0.3, 2.0))
def test_repair_always_passes_i_to_iii(weights, stim, delta, lo, width):
    """Whatever the learned RBF and the readings met, the repaired F passes (i)-(iii), proved by
    bv.check's interval arithmetic (basin_samples=0), and the distance is a finite number."""
    S = bv.get_stimulus(stim)
    veh = bv.Vehicle(S, bv.RBF(weights, s_max=S.peak), delta=delta, d=0.05)
    rep = bv.repair(veh, readings=(lo, min(lo + width, S.peak)), basin_samples=0)
    assert rep.check.passed, rep.check.reasons
    assert 0.75 * S.peak < rep.s_star < bv.connection.two_sensor_rest_limit(S, delta)
    # the rest circle meets the decay bound unless not even the bottom of the range can
    assert rep.decay_met or rep.s_star_top is None
    assert np.isfinite(rep.max_distance) and rep.max_distance >= rep.rms_distance >= 0
