"""Basins by sampling: class fractions, reproducibility, and the vehicles whose fate is known."""

import json
import math

import numpy as np
import pytest

import bvtheory as bv
from bvtheory._basins import CLASSES, basins, wilson_interval

#: A vehicle that turns ten times faster than the default one (d = delta / 10): with the default
#: delta = d = 0.2 about 29% of the paper's start poses head off tangentially and never come back
#: even with the ideal linear F (measured: test_default_geometry_loses_the_tangential_starts).
FAST_TURNING = {"delta": 0.2, "d": 0.02}


def vehicle(F, **geometry):
    return bv.Vehicle(bv.inverse_square(), F, **(geometry or FAST_TURNING))


def test_wilson_known_values():
    # textbook values: 0 of 10 -> (0, 0.2775); 5 of 10 -> (0.2366, 0.7634)
    assert wilson_interval(0, 10) == (0.0, pytest.approx(0.27753, abs=1e-5))
    lo, hi = wilson_interval(5, 10)
    assert lo == pytest.approx(0.23659, abs=1e-5) and hi == pytest.approx(0.76341, abs=1e-5)
    assert wilson_interval(10, 10)[1] == 1.0


def test_linear_vehicle_all_reach_and_table_is_exact():
    b = basins(vehicle(bv.linear(s0=3.5)), n=300, seed=0)
    assert b.counts["attractor"] == 300
    assert sum(b.fractions.values()) == 1.0 and math.fsum(b.fractions.values()) == 1.0
    assert set(b.fractions) == set(CLASSES)
    # they rest on the two-sensor circle sqrt(r0^2 - delta^2/4), r0^2 = 4 (4/3.5 - 1)
    r = np.hypot(b.final[:, 0], b.final[:, 1])
    assert np.allclose(r, math.sqrt(4 * (4 / 3.5 - 1) - 0.01), atol=1e-3)
    d = b.to_dict()
    json.dumps(d, allow_nan=False)
    assert d["counts"]["attractor"] == 300 and len(d["labels"]) == 300


def test_vehicle_3b_does_not_reach():
    b = basins(vehicle(bv.linear(s0=3.0, k=-1.0)), n=200, seed=0)
    assert b.counts["attractor"] == 0
    assert b.attractor.kind == "none"
    assert sum(b.fractions.values()) == 1.0


def test_default_geometry_loses_the_tangential_starts():
    b = basins(vehicle(bv.linear(s0=3.5), delta=0.2, d=0.2), n=400, seed=0)
    assert 0.6 < b.fractions["attractor"] < 0.8
    assert b.fractions["left"] == pytest.approx(1 - b.fractions["attractor"])
    # those that leave started with headings far from the source direction
    off = np.angle(np.exp(1j * (b.poses0[:, 2] - bv.source_direction(b.poses0[:, 0], b.poses0[:, 1]))))
    assert np.median(np.abs(off[b.labels == "left"])) > np.median(np.abs(off[b.labels == "attractor"]))


def test_seeds_agree_within_intervals_and_same_seed_same_labels():
    veh = vehicle(bv.linear(s0=3.5), delta=0.2, d=0.1)
    a, b = basins(veh, n=400, seed=1), basins(veh, n=400, seed=2)
    for c in CLASSES:
        lo_a, hi_a = a.intervals[c]
        lo_b, hi_b = b.intervals[c]
        assert lo_a <= hi_b and lo_b <= hi_a, c  # the intervals overlap
    again = basins(veh, n=400, seed=1)
    assert np.array_equal(a.labels, again.labels) and np.array_equal(a.poses0, again.poses0)
    assert not np.array_equal(a.poses0, b.poses0)


def test_source_point_two_sensor_keeps_moving_continuous_rests():
    # F = 4 - s: the continuous model rests at the source; the two sensors can never both read
    # the peak, so the two-sensor vehicle has no rest pose and keeps circling
    F = bv.linear(s0=4.0)
    assert basins(vehicle(F), n=100, seed=0, model="continuous").fractions["attractor"] == 1.0
    two = basins(vehicle(F), n=100, seed=0)
    assert two.counts["attractor"] == 0 and two.counts["moving"] >= 95


def test_given_poses_and_left_class():
    # facing straight away from the source at distance 5 with F = 3.5 - s > 0: radial motion
    # outwards (omega = 0 by symmetry), beyond 2 * region = 4 long before t = 10
    b = basins(vehicle(bv.linear(s0=3.5)), poses0=[[5.0, 0.0, 0.0], [2.0, 0.0, math.pi]], region=2.0,
               t_final=10.0)
    assert b.labels.tolist() == ["left", "attractor"]


def test_nonfinite_is_a_class():
    # S = 4 - r^2/4 is negative beyond r = 4, where sqrt(s) in F is NaN; facing outwards from
    # r = 3.9 the vehicle gets there in the first steps
    S = bv.Stimulus.from_expr("4 - (x**2 + y**2)/4")
    veh = bv.Vehicle(S, bv.Connection.from_expr("3.5 - s + 1e-9*sqrt(s)"), **FAST_TURNING)
    # region 2.8: S >= 0 on that square (corner r = 3.96), so basins accepts the field; a whole
    # square of half-width 5 is refused (next-but-one test)
    b = basins(veh, poses0=[[3.9, 0.0, 0.0], [2.0, 0.0, math.pi]], t_final=2.0, region=2.8)
    assert b.labels[0] == "nonfinite" and b.labels[1] != "nonfinite"
    assert b.counts["nonfinite"] == 1 and sum(b.fractions.values()) == 1.0
    json.dumps(b.to_dict(), allow_nan=False)


def test_plot_draws_every_class_present(tmp_path):
    b = basins(vehicle(bv.linear(s0=3.5), delta=0.2, d=0.2), n=100, seed=0)
    ax = b.plot()
    texts = [t.get_text() for t in ax.get_legend().get_texts()]
    assert any(t.startswith("attractor") for t in texts) and any(t.startswith("left") for t in texts)
    ax.figure.savefig(tmp_path / "b.png")


@pytest.mark.parametrize("kwargs, exc, match", [
    ({"n": 0}, ValueError, "`n`"),
    ({"region": -1.0}, ValueError, "`region`"),
    ({"t_final": 1.01}, ValueError, "`t_final`"),
    ({"model": "three-sensor"}, ValueError, "`model`"),
])
def test_validation(kwargs, exc, match):
    with pytest.raises(exc, match=match):
        basins(vehicle(bv.linear(s0=3.5)), **{"n": 5, **kwargs})


def test_vehicle_type():
    with pytest.raises(TypeError, match="`vehicle`"):
        basins("not a vehicle")


def test_basins_under_sensor_noise_same_seed_same_labels_and_noise_costs_arrivals():
    """Noisy readings: the same seed gives the same labels; the start poses are those
    of the noise-free run; small noise keeps the ideal vehicle at its attractor, large noise
    does not."""
    veh = bv.Vehicle(bv.inverse_square(), bv.linear(s0=3.5))
    quiet = basins(veh, n=60, seed=3)
    a = basins(veh, n=60, seed=3, noise=bv.SensorNoise(0.02))
    b = basins(veh, n=60, seed=3, noise=bv.SensorNoise(0.02))
    np.testing.assert_array_equal(a.labels, b.labels)
    np.testing.assert_array_equal(a.poses0, quiet.poses0)
    assert sum(a.fractions.values()) == 1.0
    assert a.fractions["attractor"] >= quiet.fractions["attractor"] - 0.1
    loud = basins(veh, n=60, seed=3, noise=bv.SensorNoise(1.0))
    assert loud.fractions["attractor"] < a.fractions["attractor"]
    assert a.to_dict()["noise"]["sigma"] == 0.02 and quiet.to_dict()["noise"] is None


def test_basins_refuse_a_stimulus_negative_in_the_square():
    veh = bv.Vehicle(bv.Stimulus.from_expr("4 - x**2/4"), bv.linear(s0=3.5))
    with pytest.raises(ValueError, match="negative at"):
        basins(veh, n=10)


def test_slow_controller_is_run_until_it_settles():
    """F = 0.1 (3.5 - s): ten times slower than the linear F the old fixed horizon (30) was measured
    on. Plain simulation to t = 300 puts every sampled pose on the two-sensor circle of radius
    sqrt(r0^2 - delta^2/4), r0^2 = 4 (4/3.5 - 1); a fixed t_final = 30 undercounts (157 of 200), the
    default horizon runs the stragglers on and finds them all, and says how long it ran."""
    veh = vehicle(bv.linear(s0=3.5, k=0.1))
    poses = bv.sample_start_poses(0, 200)
    plain = bv.simulate(veh, poses, t_final=300.0, model="two-sensor")
    rm = math.sqrt(4 * (4 / 3.5 - 1) - 0.2**2 / 4)
    on_circle = int(np.sum(np.abs(np.hypot(*plain.final[:, :2].T) - rm) < 0.2))
    assert on_circle == 200
    fixed = basins(veh, n=200, seed=0, t_final=30.0)
    assert fixed.counts["attractor"] < on_circle and not fixed.auto and fixed.t_final == 30.0
    b = basins(veh, n=200, seed=0)
    assert b.counts["attractor"] == on_circle
    assert b.auto and b.t_final > 30.0 and b.horizon["extended"] > 0 and b.horizon["still_moving"] == 0
    assert b.t_end.max() == b.t_final and "until settled" in str(b)
    again = basins(veh, n=200, seed=0)
    assert np.array_equal(again.labels, b.labels) and np.array_equal(again.t_end, b.t_end)
    assert np.array_equal(again.final, b.final)
    json.dumps(b.to_dict(), allow_nan=False)


def test_circling_vehicle_is_not_run_to_the_cap():
    """F = 4 - s, two-sensor: no rest pose, every pose keeps circling; nothing to wait for."""
    b = basins(vehicle(bv.linear(s0=4.0)), n=50, seed=0)
    assert b.t_final == 30.0 and b.horizon["still_moving"] == b.counts["moving"] >= 45


def test_basins_and_check_see_the_rest_set_of_a_narrow_level_set():
    """S = 4/(1 + 0.25 (x^2 + 2 y^2)), s0 = 3.99: the rest poses (0, +-y*, -+pi/2) (by hand, see
    tests/test_attractor.py) were missed, so every pose that settled there counted as "elsewhere"."""
    S = bv.Stimulus.from_expr("4/(1 + 0.25*(x**2 + 2*y**2))")
    veh = bv.Vehicle(S, bv.linear(s0=3.99), delta=0.2, d=0.2)
    ystar = math.sqrt(((4 / 3.99 - 1) / 0.25 - 0.01) / 2)
    hand = np.array([[0.0, ystar, -np.pi / 2], [0.0, -ystar, np.pi / 2]])
    b = basins(veh, poses0=hand + 1e-4 * np.array([[1.0, 0.5, 1.0], [-1.0, -0.5, -1.0]]))
    assert b.attractor.kind == "curve" and b.counts["attractor"] == 2
    rep = bv.check(veh, basin_samples=0)
    assert rep.attractor["kind"] == "curve" and rep.attractor["closed"] == [True]


def test_pose_chunks_keep_the_labels_of_whole_trajectories(monkeypatch):
    """Basins keeps only the final stretch of each roll-out, a few poses at a time; the
    labels and final poses equal those of whole bv.simulate trajectories classified here by hand
    (module docstring's table), bit for bit."""
    import importlib

    mod = importlib.import_module("bvtheory._basins")
    monkeypatch.setattr(mod, "POSE_CHUNK", 7)   # 300 poses: 42 full chunks and a remainder of 6
    veh = bv.Vehicle(bv.inverse_square(), bv.linear(s0=3.5), delta=0.2, d=0.2)
    poses0 = bv.sample_start_poses(3, 300)
    b = basins(veh, poses0=poses0, t_final=30.0)
    traj = bv.simulate(veh, poses0, 30.0, on_nonfinite="flag")
    poses = traj.poses
    final = poses[:, -1]
    win = round(mod.STILL_WINDOW / bv.PAPER_DT)
    path = np.sum(np.hypot(*np.moveaxis(np.diff(poses[:, -win - 1:, :2], axis=1), -1, 0)), axis=1)
    dist = b.attractor.distance(final[:, :2])
    r = np.hypot(final[:, 0], final[:, 1])
    still, near = path < 0.25 * veh.delta, dist < 1.0 * veh.delta
    want = np.where(still & near, "attractor", np.where(r > 2.0 * 5.0, "left",
                    np.where(still, "elsewhere", "moving")))
    assert np.array_equal(b.final, final) and np.array_equal(b.poses0, poses0)
    assert b.labels.tolist() == want.tolist()
    assert {"attractor", "left"} <= set(want.tolist())


def test_noisy_pose_chunks_draw_the_increments_of_the_whole_batch(monkeypatch):
    """With sensor noise too, basins keeps only the final stretch, a few poses at a time: the
    increments are (pose, step, sensor), drawn pose after pose from one stream, so the final poses
    equal one noisy bv.simulate of the whole batch from that stream (``NOISE_STREAM``, a child of
    the seed), bit for bit, and the labels (also with the default, extended horizon) do not depend
    on the chunk size."""
    import importlib

    mod = importlib.import_module("bvtheory._basins")
    veh = bv.Vehicle(bv.inverse_square(), bv.linear(s0=3.5), delta=0.2, d=0.05)
    noise = bv.SensorNoise(0.05)
    poses0 = bv.sample_start_poses(4, 40)
    whole = basins(veh, poses0=poses0, seed=5, noise=noise)   # default horizon, one chunk
    monkeypatch.setattr(mod, "POSE_CHUNK", 7)                # 40 poses: 5 full chunks and 5
    b = basins(veh, poses0=poses0, t_final=10.0, seed=5, noise=noise)
    rng = np.random.default_rng(np.random.SeedSequence([5, mod.NOISE_STREAM]))
    traj = bv.simulate(veh, poses0, 10.0, noise=noise, seed=rng, on_nonfinite="flag")
    assert np.array_equal(b.final, traj.poses[:, -1])
    chunked = basins(veh, poses0=poses0, seed=5, noise=noise)
    assert chunked.labels.tolist() == whole.labels.tolist()
    assert np.array_equal(chunked.final, whole.final) and chunked.t_final == whole.t_final
