"""The proved stability map (bv.proved_stability_map) and the executor it shares with the learning
grid (bvtheory.parallel): known answers (the rest-circle boundary in closed form), agreement with
single bv.prove_basin calls, no proved pass where the vehicle has no rest circle or turns far too
slowly, a soundness spot check of a proved pass against plain simulation, the same map for 1 and
2 workers (and a Dask cluster), the figure and the boundary's refusals."""

import json
import math

import matplotlib
import numpy as np
import pytest

import bvtheory as bv
from bvtheory._stability_map import StabilityMap, rest_boundary
from bvtheory.parallel import check_jobs, run_unordered, worker_count
from bvtheory.threads import available_cpus

matplotlib.use("Agg")

S = bv.inverse_square()
#: The wheelbase of the maps here (the notebook's): delta = ratio x 0.2.
D = 0.2
#: A 2 x 2 map: s0 = 3.0 has a rest circle for every delta here; s0 = 3.9 has none at delta/d = 8
#: (delta = 1.6: S(0.8) = 4/1.16 = 3.448 < 3.9). delta/d = 0.2 is far below the continuous model's
#: near-source threshold 1/2 and turns far too slowly for 90% of the start set.
S0_VALUES, RATIOS = [3.0, 3.9], [0.2, 8.0]
#: Numbers that may differ between runs of the same map (time, and who ran it).
TIMING = ("seconds", "wall_seconds", "workers", "scheduler")


def without_timing(m: StabilityMap) -> dict:
    return {k: v for k, v in m.to_dict().items() if k not in TIMING}


@pytest.fixture(scope="module")
def small():
    return bv.proved_stability_map(S, S0_VALUES, RATIOS, d=D, n_jobs=1, progress=False)


# ------------------------------------------------------------------------ known answers, no proofs


def test_rest_boundary_is_the_stimulus_at_half_the_sensor_separation():
    """Inverse-square S = g0/(1 + eta r^2): S(delta/2) = 4/(1 + 0.25 delta^2/4) (hand-derived)."""
    delta = np.array([0.05, 0.4, 1.6])
    assert np.allclose(rest_boundary(S, delta), 4.0 / (1.0 + 0.25 * delta**2 / 4.0), rtol=1e-14)
    off = bv.Stimulus.from_expr("4/(1 + 0.25*((x - 1)**2 + (y + 2)**2))", source=(1.0, -2.0))
    assert np.allclose(rest_boundary(off, delta), 4.0 / (1.0 + 0.25 * delta**2 / 4.0), rtol=1e-12)


def test_executor_runs_tasks_in_order_alone_and_all_of_them_in_workers():
    assert list(run_unordered(math.pow, [(2, 3), (3, 2), (2, 0.5)])) == [8.0, 9.0, math.sqrt(2)]
    got = sorted(run_unordered(math.pow, [(2, k) for k in range(6)], n_jobs=2, worker_threads=1))
    assert got == [2.0**k for k in range(6)]
    assert worker_count(1000, 3) == min(3, available_cpus())
    assert worker_count(5, 0) == 1


@pytest.mark.parametrize("kwargs, match", [
    ({"n_jobs": 0}, "`n_jobs` must be an integer >= 1"),
    ({"n_jobs": True}, "`n_jobs` must be an integer >= 1"),
    ({"scheduler": ""}, "`scheduler` must be a Dask scheduler address"),
    ({"keys": ["a"]}, "`keys` must give one key per task"),
])
def test_executor_refuses_bad_arguments(kwargs, match):
    with pytest.raises(ValueError, match=match):
        list(run_unordered(math.pow, [(2, 3), (3, 2)], **kwargs))
    if "n_jobs" in kwargs:
        with pytest.raises(ValueError, match="`jobs` must be"):
            check_jobs(kwargs["n_jobs"], "jobs")


@pytest.mark.parametrize("args, kwargs, error, match", [
    (("inverse-square", [3.0], [1.0]), {}, TypeError, "`stimulus` must be a Stimulus"),
    ((bv.Stimulus.from_expr("4/(1 + 0.25*(x**2 + 2*y**2))"), [3.0], [1.0]), {}, ValueError, "must be radial"),
    ((S, [], [1.0]), {}, ValueError, "`s0_values` must be a non-empty 1-D"),
    ((S, [[3.0]], [1.0]), {}, ValueError, "`s0_values` must be a non-empty 1-D"),
    ((S, ["a"], [1.0]), {}, ValueError, "`s0_values` must be a 1-D sequence of numbers"),
    ((S, [3.0, math.nan], [1.0]), {}, ValueError, "`s0_values` must be finite"),
    ((S, [3.0, 2.0], [1.0]), {}, ValueError, "strictly increasing, got .*sort them"),
    ((S, [3.0], [0.0, 1.0]), {}, ValueError, "`ratio_values` must be > 0"),
    ((S, [3.0], [1.0]), {"d": -0.2}, ValueError, "`d` must be a finite number > 0"),
    ((S, [3.0], [1.0]), {"decide": 1.0}, ValueError, "`decide` must be a number in \\(0, 1\\)"),
    ((S, [3.0], [1.0]), {"decide": None}, ValueError, "`decide` must be a number in \\(0, 1\\)"),
    ((S, [3.0], [1.0]), {"n_jobs": 0}, ValueError, "`n_jobs` must be an integer >= 1"),
    ((S, [3.0], [1.0]), {"scheduler": 8786}, ValueError, "`scheduler` must be a Dask scheduler address"),
    ((S, [3.0], [1.0]), {"coordinates": "pose"}, TypeError, "`coordinates`: not an option of the map"),
    ((S, np.linspace(1, 3, 400), np.linspace(0.1, 8, 400)), {}, ValueError, "160000 points, more than"),
])
def test_bad_input_is_refused_before_any_proof(args, kwargs, error, match):
    with pytest.raises(error, match=match):
        bv.proved_stability_map(*args, progress=False, **kwargs)


def test_an_error_of_one_point_names_the_point():
    """s0 = 0.15 puts the rest circle at r* = 10.1, outside the region r <= 10 (the prover refuses)."""
    with pytest.raises(ValueError, match=r"the point s0 = 0.15, delta/d = 4: the region r <= r_max"):
        bv.proved_stability_map(S, [0.15], [4.0], d=D, progress=False)


def _fake_map() -> StabilityMap:
    """A map built by hand (no proofs), for the figure and the JSON round trip."""
    s0, ratios = np.array([2.0, 3.0, 3.9]), np.array([0.25, 1.0, 8.0])
    shape = (3, 3)
    answer = np.array([["fail", "pass", "pass"], ["fail", "neither", "pass"], ["fail", "fail", "neither"]])
    rest = np.ones(shape, bool)
    rest[2, 2] = False
    reach = np.where(answer == "pass", 0.95, 0.3)
    leave = np.where(answer == "fail", 0.5, 0.0)
    return StabilityMap(S, s0, ratios, D, 0.9, reach, leave, 1 - reach - leave, answer,
                        np.where(rest, "converges", "escapes"), np.full(shape, "converges"), rest,
                        np.where(rest, 1.0, np.nan), rest, np.full(shape, "settled"), np.full(shape, 100),
                        np.ones(shape), 9.0, 1)


def test_json_round_trip_and_the_figure():
    m = _fake_map()
    data = json.loads(json.dumps(m.to_dict()))
    assert data["counts"] == {"pass": 3, "fail": 4, "neither": 2, "no rest circle": 1}
    back = StabilityMap.from_dict(data)
    assert back.to_dict() == m.to_dict()
    assert np.isnan(back.rest_radius[2, 2])
    for show in ("answer", "reach", "seconds"):
        ax = m.plot(show=show)
        assert ax.get_xscale() == "log"                   # ratios over a factor 32: a log axis
        labels = [t.get_text() for t in ax.get_legend().get_texts()]
        assert any("no rest circle" in t for t in labels) and any("delta/d = 1/2" in t for t in labels)
        if show == "answer":
            assert {"pass: 3", "fail: 4", "neither: 2"} <= set(labels)
    with pytest.raises(ValueError, match="`show` must be one of"):
        m.plot(show="verdict")
    with pytest.raises(ValueError, match="format 1"):
        StabilityMap.from_dict({"format": 0})


# ------------------------------------------------------------------------ the proofs


def test_one_point_is_one_prove_basin_call():
    m = bv.proved_stability_map(S, [3.0], [4.0], d=D, progress=False)
    veh = bv.Vehicle(S, bv.linear(s0=3.0), delta=0.8, d=D)
    pr = bv.prove_basin(veh, decide=0.9)
    assert (m.reach[0, 0], m.leave[0, 0], m.unresolved[0, 0]) == (pr.reach, pr.leave, pr.unresolved)
    assert m.answer[0, 0] == "pass" and pr.reach >= 0.9
    assert m.local[0, 0] == bv.local_stability(veh, "two-sensor").verdict == "converges"
    assert m.rest_circle[0, 0] and m.rest_radius[0, 0] == pytest.approx(bv.attractor(veh, "two-sensor").radius)
    assert m.stop[0, 0] == pr.stats["stop"] and m.cells[0, 0] == pr.stats["pushed"]


@pytest.mark.slow
def test_the_map_agrees_with_single_prove_basin_calls(small):
    for i, s0 in enumerate(S0_VALUES):
        for j, ratio in enumerate(RATIOS):
            veh = small.vehicle(i, j)
            assert (veh.delta, veh.d, veh.connection.s0) == (ratio * D, D, s0)
            pr = bv.prove_basin(veh, decide=0.9)
            assert (small.reach[i, j], small.leave[i, j], small.unresolved[i, j]) == (pr.reach, pr.leave,
                                                                                      pr.unresolved)
            want = "pass" if pr.reach >= 0.9 else "fail" if 1 - pr.leave < 0.9 else "neither"
            assert small.answer[i, j] == want
            att = bv.attractor(veh, "two-sensor")
            assert small.rest_circle[i, j] == (att.kind == "curve")
            assert small.local[i, j] == bv.local_stability(veh, "two-sensor").verdict
            assert small.local_continuous[i, j] == bv.local_stability(veh, "continuous").verdict
    assert math.isclose(sum(small.counts[a] for a in ("pass", "fail", "neither")), 4)


@pytest.mark.slow
def test_no_proved_pass_without_a_rest_circle_or_far_below_the_turning_threshold(small):
    """(s0 = 3.9, delta/d = 8): no rest circle (s0 > S(delta/2) = 3.448), the two-sensor local verdict
    "escapes"; delta/d = 0.2 (q = 0.4, far below 1/2): neither s0 is a proved pass. The rest circle's
    existence agrees with the closed form s0 < S(delta/2) at every point."""
    assert not small.rest_circle[1, 1] and small.local[1, 1] == "escapes" and small.answer[1, 1] != "pass"
    assert small.reach[1, 1] == 0.0 and not small.target[1, 1]
    assert all(small.answer[i, 0] != "pass" for i in range(2))
    bound = small.rest_boundary(RATIOS)
    assert np.array_equal(small.rest_circle, np.asarray(S0_VALUES)[:, None] < bound[None, :])
    assert small.answer[0, 1] == "pass"       # the same check can say pass: (3.0, 8) is one


def _poses_in_cells(pr, cells, m, rng):
    """m poses uniform in the (r, alpha) boxes of ``cells``, each rotated about the source by a
    random angle (the map is rotation invariant): poses the proof never evaluated."""
    pick = rng.choice(cells, m)
    z = pr.lo[pick] + rng.uniform(size=(m, 2)) * (pr.hi[pick] - pr.lo[pick])
    phi = rng.uniform(-math.pi, math.pi, m)
    xs, ys = pr.vehicle.stimulus.source
    return np.column_stack([xs + z[:, 0] * np.cos(phi), ys + z[:, 0] * np.sin(phi), z[:, 1] + math.pi + phi])


@pytest.mark.slow
def test_a_proved_pass_comes_to_rest_from_random_poses_of_its_proved_cells(small):
    """Soundness spot check of the map's pass at (s0 = 3.0, delta/d = 8): 2000 poses drawn in its
    proved-reach cells, simulated plainly (Euler, dt = 0.05, 200 time units), all end on the rest
    circle and none goes beyond r_max on the way."""
    assert small.answer[0, 1] == "pass"
    pr = bv.prove_basin(small.vehicle(0, 1), decide=small.decide)
    reach = np.flatnonzero(pr.label == 1)
    poses = _poses_in_cells(pr, reach, 2000, np.random.default_rng(7))
    traj = bv.simulate(pr.vehicle, poses, 200.0, dt=pr.dt)
    xs, ys = pr.vehicle.stimulus.source
    r = np.hypot(traj.poses[..., 0] - xs, traj.poses[..., 1] - ys)
    assert np.all(np.abs(r[:, -1] - small.rest_radius[0, 1]) < 1e-3), "a pose of a proved-reach cell did not rest"
    assert not np.any(r > pr.r_max), "a pose of a proved-reach cell went beyond r_max"


@pytest.mark.slow
def test_the_same_map_with_one_and_two_workers(small):
    two = bv.proved_stability_map(S, S0_VALUES, RATIOS, d=D, n_jobs=2, progress=False)
    assert two.workers == min(2, available_cpus()) and small.workers == 1
    assert without_timing(two) == without_timing(small)


@pytest.mark.slow
def test_a_dask_cluster_gives_the_same_map(small):
    from dask.distributed import LocalCluster

    with LocalCluster(n_workers=2, threads_per_worker=1, processes=True, dashboard_address=None) as cluster:
        m = bv.proved_stability_map(S, S0_VALUES, RATIOS, d=D, scheduler=cluster.scheduler_address, progress=False)
    assert m.workers is None and m.scheduler == cluster.scheduler_address
    assert without_timing(m) == without_timing(small)
