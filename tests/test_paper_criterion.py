"""The paper's criterion (learn.paper_criterion) on hand-made vehicles, either side of each threshold.

The start poses are built so that every answer is known without simulating: vehicles on the x
axis heading along it read the same on both sensors (the stimulus is symmetric in y), so they
never turn; a vehicle whose two sensors both read the zero s0 of F is at rest.
"""

import math

import numpy as np
import pytest

import bvtheory as bv
from learn.paper_criterion import (
    ARRIVED_FRACTION,
    LONG_HORIZONS,
    NEAR_FRACTION,
    S0_LOW,
    evaluate,
    rising_intervals,
    sensor_readings,
)

S = bv.inverse_square()          # S(r) = 4 / (1 + r^2 / 4), S(0) = 4
DELTA = 0.2


def radius_of(s):
    """r with S(r) = s (inverse-square, g0 = 4, eta = 0.25)."""
    return math.sqrt((4.0 / s - 1.0) / 0.25)


def rest_pose(s0, side=-1.0):
    """A pose on the x axis, facing the source, whose two sensors both read s0 (at rest)."""
    r_mid = math.sqrt(radius_of(s0) ** 2 - (DELTA / 2) ** 2)
    return [side * r_mid, 0.0, 0.0 if side < 0 else math.pi]


def outward_pose(x):
    """On the positive x axis heading straight out: drives away along the axis forever."""
    return [x, 0.0, 0.0]


def vehicle(F):
    return bv.Vehicle(S, F, delta=DELTA, d=0.05)


def test_rest_pose_is_at_rest():
    veh = vehicle(bv.linear(s0=3.5))
    p = rest_pose(3.5)
    np.testing.assert_allclose(sensor_readings(veh, p), [3.5, 3.5], rtol=1e-14)
    traj = bv.simulate(veh, p, t_final=10.0)
    assert np.max(np.abs(traj.poses[-1] - traj.poses[0])) < 1e-10


@pytest.mark.parametrize("s0, ok", [(S0_LOW * 4 - 0.01, False), (S0_LOW * 4 + 0.01, True),
                                    (3.99, True), (4.0, True), (4.01, False)])
def test_zero_crossing_threshold(s0, ok):
    """(P2): s0 within [0.75 S(0), S(0)] = [3, 4]; the vehicles start at rest where S = 3.5 or
    drive in from S = 2 along the axis, so the readings met cover [2, 4) whatever s0 is."""
    ev = evaluate(vehicle(bv.linear(s0=s0)), [[-radius_of(2.0), 0.0, 0.0]], t_final=20.0)
    c = ev.conditions["zero_crossing"]
    assert c["passed"] is ok
    if s0 <= 4.0:
        assert ev.s0 == pytest.approx(s0, abs=1e-9)
    else:
        assert ev.s0 is None


@pytest.mark.parametrize("n_rest", [79, 80, 81])
def test_arrival_threshold_79_80_81_percent(n_rest):
    """(P3): n_rest of 100 start poses at rest near the source, the others driving away along the
    x axis: exactly n_rest% end where S >= 0.75 S(0), at t_f and at 5 t_f."""
    poses = [rest_pose(3.5, side=(-1.0) ** i) for i in range(n_rest)]
    poses += [outward_pose(4.0 + 0.01 * i) for i in range(100 - n_rest)]
    ev = evaluate(vehicle(bv.linear(s0=3.5)), poses, t_final=20.0)
    c = ev.conditions["arrival"]
    assert c["fraction"] == n_rest / 100
    assert c["passed"] is (n_rest / 100 >= ARRIVED_FRACTION) is (n_rest >= 80)
    assert ev.passed is (n_rest >= 80)
    assert ev.long_horizon["near_at_tf"] == ev.long_horizon["near_at_tf_and_long"] == n_rest / 100
    assert ev.long_horizon["still_near"] == 1.0


def test_long_horizon_sees_a_fly_by():
    """F = 4.5 - s never stops the vehicle: from (-0.5, 0) heading through the source it is near
    (S >= 3, r <= 1.15) at t_f = 2 and far at 5 t_f = 10 (speed >= 0.5 everywhere)."""
    ev = evaluate(vehicle(bv.linear(s0=4.5)), [[-0.5, 0.0, 0.0]], t_final=2.0)
    assert ev.conditions["arrival"]["fraction"] == 1.0
    assert ev.long_horizon["near_at_tf"] == 1.0 and ev.long_horizon["near_at_tf_and_long"] == 0.0
    assert ev.long_horizon["horizons"] == LONG_HORIZONS
    assert not ev.passed and ev.failed == ["zero_crossing"]      # F has no zero below S(0)


def test_positive_where_met_vs_not_met():
    """F = (s - 1)(3.5 - s) is negative below s = 1 and crosses down at 3.5. A vehicle starting
    at S = 0.8 (r = 4) meets F < 0 (it reverses): (P1) fails. One starting at S = 2 facing the
    source never reads below 2: (P1) holds although bv.check's (i), on the whole square, fails."""
    F = bv.Connection.from_expr("(s - 1)*(3.5 - s)")
    met = evaluate(vehicle(F), [[-4.0, 0.0, 0.0]], t_final=20.0)
    c = met.conditions["positive_where_met"]
    assert not c["passed"] and c["min_F"] < 0 and c["at"] < 1.0
    assert met.s0 == pytest.approx(3.5)
    not_met = evaluate(vehicle(F), [[-radius_of(2.0), 0.0, 0.0]], t_final=20.0)
    assert not_met.readings[0] == pytest.approx(2.0, abs=1e-2)
    assert not_met.conditions["positive_where_met"]["passed"] and not_met.passed
    rep = bv.check(vehicle(F), basin_samples=0)
    assert not rep.conditions["positivity"]["passed"]


def test_rising_readings_and_the_poses_that_meet_them():
    """F' > 0 just below s = 1.2 (a bump on 3.5 - s): met by the vehicle that starts at S = 0.8 and
    drives in along the axis, not by the one that starts at S = 2."""
    F = bv.Connection.from_expr("3.5 - s + 2*exp(-((s - 1.2)/0.2)**2)")
    iv = rising_intervals(F, 0.3, 3.5)
    assert len(iv) == 1 and 0.8 < iv[0][0] < iv[0][1] < 1.2
    ev = evaluate(vehicle(F), [[-4.0, 0.0, 0.0], [-radius_of(2.0), 0.0, 0.0]], t_final=20.0,
                  check_range=(0.3, 3.5))
    r = ev.rising
    assert r["intervals"] == iv and r["poses_meeting"] == 0.5
    assert 0 < r["time_share"] < r["time_share_of_meeting"] < 1


def test_near_means_three_quarters_of_the_peak():
    assert NEAR_FRACTION == 0.75 and S0_LOW == 0.75 and ARRIVED_FRACTION == 0.8
    # a vehicle at rest where S = 2.9 < 3 is not near
    ev = evaluate(vehicle(bv.linear(s0=2.9)), [rest_pose(2.9)], t_final=5.0)
    assert ev.conditions["arrival"]["fraction"] == 0.0


def test_rejects_bad_poses():
    with pytest.raises(ValueError, match="`poses0`"):
        evaluate(vehicle(bv.linear(s0=3.5)), np.zeros((2, 2)), t_final=1.0)
