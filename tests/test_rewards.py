"""The four rewards of section 3 against values worked out by hand, and the start-pose sampler.

Vehicle: inverse-square stimulus S = 4 / (1 + r^2 / 4), delta = d = 0.2, F = 4 - s (positive,
so the vehicle moves forward, wherever S < 4). e_p = (-sin theta, cos theta); the right sensor
is at x - (delta/2) e_p, the left at x + (delta/2) e_p.
"""

import math

import numpy as np
import pytest

import bvtheory as bv
from bvtheory.sampling import sample_start_poses
from learn.rewards import REWARDS, REWARDS_BY_NAME, get_reward

S = bv.inverse_square()
FORWARD = bv.Vehicle(S, bv.linear(s0=4.0))
#: F = 1 - s: negative wherever S > 1, so the vehicle reverses there (no reward).
BACKWARD = bv.Vehicle(S, bv.linear(s0=1.0))


def s(r2):
    return 4.0 / (1.0 + 0.25 * r2)


def reward(n, pose, veh=FORWARD, **kw):
    return float(REWARDS[n].numpy(veh, [pose], **kw)[0])


# Pose A = (2, 0, pi): facing the source. e_p = (0, -1): sensors at (2, 0.1) and (2, -0.1),
# both at r^2 = 4.01.
A = (2.0, 0.0, math.pi)
# Pose B = (2, 0, pi/2): perpendicular. e_p = (-1, 0): right sensor (2.1, 0), left (1.9, 0).
B = (2.0, 0.0, math.pi / 2)


def test_registry_by_number_and_name():
    assert sorted(REWARDS) == [1, 2, 3, 4]
    for n, r in REWARDS.items():
        assert get_reward(n) is r and get_reward(str(n)) is r and get_reward(r.name) is r
        assert REWARDS_BY_NAME[r.name] is r
    with pytest.raises(ValueError, match="`reward`"):
        get_reward(5)


def test_reward_1_stimulus_sum():
    assert reward(1, A) == pytest.approx(2 * s(4.01), rel=1e-14)
    assert reward(1, B) == pytest.approx(s(2.1**2) + s(1.9**2), rel=1e-14)


def test_reward_2_penalises_perpendicular_headings():
    # facing the source both sensors read the same: no penalty
    assert reward(2, A) == pytest.approx(2 * s(4.01), rel=1e-14)
    sl, sr = s(1.9**2), s(2.1**2)
    assert reward(2, B) == pytest.approx((sl + sr) / (1 + (sl - sr) ** 2), rel=1e-14)
    assert reward(2, B) < reward(1, B)


def test_reward_3_pose_with_a_3():
    # facing the source: alpha = 0 -> a + 1/(1 + |x|^2) = 3 + 1/5
    assert reward(3, A) == pytest.approx(3.2, rel=1e-14)
    # perpendicular: alpha = -pi/2
    assert reward(3, B) == pytest.approx(3 / (1 + math.pi**2 / 4) + 0.2, rel=1e-14)
    # a is a parameter
    assert reward(3, A, a=1.0) == pytest.approx(1.2, rel=1e-14)


@pytest.mark.parametrize("x, y", [(2.0, 1.0), (-2.0, 1.0), (-2.0, -1.0), (2.0, -1.0)])
@pytest.mark.parametrize("turn", [0.3, -0.3, 0.3 - 2 * math.pi, 0.3 + 2 * math.pi])
def test_reward_3_heading_error_in_every_quadrant(x, y, turn):
    """alpha uses atan2(-y, -x) and wraps to [-pi, pi]: heading = source direction + 0.3 (or
    -0.3, or that plus a full turn) gives alpha^2 = 0.09 in all four quadrants. The paper's
    arctan(y/x) - pi would be off by pi for x < 0."""
    theta = math.atan2(-y, -x) + turn
    want = 3 / (1 + 0.09) + 1 / (1 + x * x + y * y)
    assert reward(3, (x, y, theta)) == pytest.approx(want, rel=1e-12)


def test_reward_4_inverse_square_distance_and_cap():
    assert reward(4, A) == pytest.approx(0.25, rel=1e-14)                    # 1 / |x|^2 = 1/4
    assert reward(4, (0.3, 0.0, math.pi)) == pytest.approx(1 / 0.09, rel=1e-12)
    # inside epsilon = 0.2 the reward is capped at 1 / epsilon^2 = 25
    assert reward(4, (0.1, 0.0, math.pi)) == pytest.approx(25.0, rel=1e-14)
    assert reward(4, (0.0, 0.0, 0.0)) == pytest.approx(25.0, rel=1e-14)
    assert reward(4, (0.1, 0.0, math.pi), epsilon=0.5) == pytest.approx(4.0, rel=1e-14)


@pytest.mark.parametrize("n", [1, 2, 3, 4])
def test_reward_only_while_moving_forward(n):
    # F = 1 - s at pose A: S ~ 2 > 1, both wheels turn backwards, v < 0: no reward at all
    assert reward(n, A, BACKWARD) == 0.0
    # far away S < 1, F > 0: the same reward as the forward vehicle (the reward does not
    # depend on F except through the switch)
    far = (6.0, 0.0, math.pi)
    assert reward(n, far, BACKWARD) == reward(n, far) > 0


def test_rewards_are_symbolic_piecewise_in_the_speed():
    import sympy as sp

    expr = REWARDS[1].expr(FORWARD)
    assert isinstance(expr, sp.Piecewise)


@pytest.mark.parametrize("source", [(0.0, 0.0), (1.5, -2.0)])
def test_sampler_headings_within_90_degrees_in_all_quadrants(source):
    rng = np.random.default_rng(3)
    p = sample_start_poses(rng, 4000, half_width=5.0, source=source)
    rx, ry = p[:, 0] - source[0], p[:, 1] - source[1]
    assert np.all(np.abs(rx) <= 5.0) and np.all(np.abs(ry) <= 5.0)
    true_dir = np.arctan2(-ry, -rx)
    diff = np.angle(np.exp(1j * (p[:, 2] - true_dir)))
    for qx, qy in [(1, 1), (-1, 1), (-1, -1), (1, -1)]:
        q = (np.sign(rx) == qx) & (np.sign(ry) == qy)
        assert q.sum() > 800
        assert np.all(np.abs(diff[q]) <= np.pi / 2 + 1e-12)
        # the headings fill the whole +-90 degree fan, not a narrower one
        assert diff[q].max() > 1.45 and diff[q].min() < -1.45
    # the paper's arctan(y/x) - pi points AWAY from the source for x < 0
    paper = np.arctan(ry / rx) - np.pi
    off = np.abs(np.angle(np.exp(1j * (paper - true_dir))))
    assert np.allclose(off[rx < 0], np.pi) and np.allclose(off[rx > 0], 0.0, atol=1e-12)


def test_sampler_same_seed_same_poses():
    a = sample_start_poses(np.random.default_rng(7), 10)
    b = sample_start_poses(np.random.default_rng(7), 10)
    assert np.array_equal(a, b)
