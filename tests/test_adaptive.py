"""The adaptive prover: soundness against plain simulation and the float map, the decision mode,
the budgets, the boundary of prove_basin, certificate version 2."""

import json
import math

import numpy as np
import pytest

import bvtheory as bv
from benchmarks.proof import vehicles
from bvtheory.proofs._reduced_map import map_params, reduced_map

VEHICLES = vehicles()
NAMES = list(VEHICLES)
#: Rounding of the float reference orbit (see tests/test_proof_engine.py).
FLOAT_SLACK = 1e-12


@pytest.fixture(scope="module")
def proofs():
    return {}


def _proof(proofs, name, **kw):
    key = (name, tuple(sorted(kw.items())))
    if key not in proofs:
        proofs[key] = bv.prove_basin(VEHICLES[name], **kw)
    return proofs[key]


def _poses_in_cells(pr, cells, m, rng):
    """m poses drawn uniformly in the (r, alpha) boxes of ``cells``, each rotated about the source
    by a random angle (the map is rotation invariant): held-out points the proof never evaluated."""
    pick = rng.choice(cells, m)
    z = pr.lo[pick] + rng.uniform(size=(m, 2)) * (pr.hi[pick] - pr.lo[pick])
    phi = rng.uniform(-math.pi, math.pi, m)
    xs, ys = pr.vehicle.stimulus.source
    return np.column_stack([xs + z[:, 0] * np.cos(phi), ys + z[:, 0] * np.sin(phi), z[:, 1] + math.pi + phi])


def _simulate(pr, poses, t_final=200.0):
    traj = bv.simulate(pr.vehicle, poses, t_final, dt=pr.dt)
    xs, ys = pr.vehicle.stimulus.source
    r = np.hypot(traj.poses[..., 0] - xs, traj.poses[..., 1] - ys)
    return r


def _check_against_simulation(pr, n, seed):
    rng = np.random.default_rng(seed)
    reach, leave = np.flatnonzero(pr.label == 1), np.flatnonzero(pr.label == 2)
    if reach.size:
        r = _simulate(pr, _poses_in_cells(pr, reach, n, rng))
        r_star = bv.attractor(pr.vehicle).radius
        assert np.all(np.abs(r[:, -1] - r_star) < 1e-3), "a pose of a proved-reach cell did not come to rest"
        assert not np.any(r > pr.r_max), "a pose of a proved-reach cell went beyond r_max"
    if leave.size:
        r = _simulate(pr, _poses_in_cells(pr, leave, n, rng), t_final=60.0)
        assert np.all(np.any(r > pr.r_max, axis=1)), "a pose of a proved-leave cell did not leave"
    return reach.size, leave.size


def test_held_out_poses_of_proved_cells_behave_as_proved(proofs):
    pr = _proof(proofs, NAMES[0])
    n_reach, _ = _check_against_simulation(pr, 2000, seed=11)
    assert n_reach > 0


@pytest.mark.slow
@pytest.mark.parametrize("name", NAMES[1:])
def test_held_out_poses_of_proved_cells_behave_as_proved_slow(proofs, name):
    pr = _proof(proofs, name)
    n_reach, n_leave = _check_against_simulation(pr, 3000, seed=12)
    assert n_reach > 0 and (n_leave > 0 or name == NAMES[3])


def _edge_misses(pr, dt_float, seed=0, per_cell=2):
    """Random points of every labelled cell through the float map: the steps outside the cell's
    recorded per-step enclosures (every edge of the graph, step by step)."""
    done = np.flatnonzero(pr.label != 0)
    rec = pr.engine.push(pr.lo[done], pr.hi[done], record=True, k_exact=pr.k[done])
    assert np.array_equal(rec.lo, pr.image_lo[done]) and np.array_equal(rec.hi, pr.image_hi[done])
    f = reduced_map(pr.vehicle)
    p = map_params(pr.vehicle, dt_float)
    rng = np.random.default_rng(seed)
    miss = 0
    for _ in range(per_cell):
        z = pr.lo[done] + rng.uniform(size=(done.size, 2)) * (pr.hi[done] - pr.lo[done])
        bad = np.zeros(done.size, bool)
        for j in range(int(rec.k.max())):
            z = f(z, p)
            act = rec.k > j
            elo, ehi = rec.steps.E_lo[:, j], rec.steps.E_hi[:, j]
            a = z[:, 1] + 2 * math.pi * np.round((0.5 * (elo[:, 1] + ehi[:, 1]) - z[:, 1]) / (2 * math.pi))
            t = FLOAT_SLACK
            with np.errstate(invalid="ignore"):
                out = (z[:, 0] < elo[:, 0] - t) | (z[:, 0] > ehi[:, 0] + t) | (a < elo[:, 1] - t) | (a > ehi[:, 1] + t)
            bad |= act & out
        miss += int(bad.sum())
    return miss, done.size


def _tiny_edge_misses(pr, dt_float, seed=0):
    """A tiny box (1e-9 cell widths) at a random point of every labelled cell, pushed through the
    cell's k steps: the cells where the float orbit of the point (step ``dt_float``) leaves the tiny
    box's enclosure at some step, and those where that enclosure misses the cell's claim E_j."""
    from bvtheory.proofs._lohner import Disc, PushSettings

    done = np.flatnonzero(pr.label != 0)
    rec = pr.engine.push(pr.lo[done], pr.hi[done], record=True, k_exact=pr.k[done])
    rng = np.random.default_rng(seed)
    z = pr.lo[done] + rng.uniform(size=(done.size, 2)) * (pr.hi[done] - pr.lo[done])
    w = 1e-9 * (pr.hi[done] - pr.lo[done])
    tiny = pr.engine.with_settings(PushSettings(k_max=pr.k_max, max_growth=1e12, region=Disc(1e9), target=None,
                                                pad=pr.engine.settings.pad))
    t = tiny.push(z - w, z + w, record=True)
    f = reduced_map(pr.vehicle)
    p = map_params(pr.vehicle, dt_float)
    miss = np.zeros(done.size, bool)
    apart = np.zeros(done.size, bool)
    for j in range(int(rec.k.max())):
        z = f(z, p)
        act = (rec.k > j) & (t.k > j)
        tlo, thi = t.steps.E_lo[:, j], t.steps.E_hi[:, j]
        a = z[:, 1] + 2 * math.pi * np.round((0.5 * (tlo[:, 1] + thi[:, 1]) - z[:, 1]) / (2 * math.pi))
        s = FLOAT_SLACK
        with np.errstate(invalid="ignore"):
            out = (z[:, 0] < tlo[:, 0] - s) | (z[:, 0] > thi[:, 0] + s) | (a < tlo[:, 1] - s) | (a > thi[:, 1] + s)
            elo, ehi = rec.steps.E_lo[:, j], rec.steps.E_hi[:, j]
            gap = 0.5 * (elo[:, 1] + ehi[:, 1]) - 0.5 * (tlo[:, 1] + thi[:, 1])
            shift = 2 * math.pi * np.round(gap / (2 * math.pi))
            meet = ((tlo[:, 0] <= ehi[:, 0]) & (thi[:, 0] >= elo[:, 0]) & (tlo[:, 1] + shift <= ehi[:, 1] + 1e-9)
                    & (thi[:, 1] + shift >= elo[:, 1] - 1e-9))
        miss |= act & out
        apart |= act & ~meet
    return int(miss.sum()), int(apart.sum()), done.size


@pytest.mark.parametrize("name", [*NAMES[:3], pytest.param(NAMES[3], marks=pytest.mark.slow)])
def test_every_edge_holds_for_the_float_map(proofs, name):
    pr = _proof(proofs, name, decide=0.9)
    miss, n = _edge_misses(pr, pr.dt)
    assert n > 100 and miss == 0
    miss, apart, _ = _tiny_edge_misses(pr, pr.dt)
    assert miss == 0 and apart == 0


def test_tiny_boxes_through_every_edge_catch_a_broken_map(proofs):
    # the float orbit with dt = 0.0499 instead of 0.05: the tiny boxes see it on most edges (whole
    # cells would not: their enclosures are wider than the error)
    pr = _proof(proofs, NAMES[0], decide=0.9)
    miss, _, n = _tiny_edge_misses(pr, 0.0499)
    assert miss > 0.8 * n
    assert _edge_misses(pr, 0.0499, per_cell=1)[0] < 0.1 * n


def test_defaults_settle_the_question_with_at_most_one_percent_unresolved(proofs):
    pr = _proof(proofs, NAMES[0])
    assert pr.reach + pr.leave + pr.unresolved == 1.0
    assert pr.unresolved <= 0.01 and pr.reach >= 0.9
    assert "tolerance" in pr.stats["stop"] and pr.stats["engine"] in ("c", "numpy")
    # refined only where needed: leaves of several levels
    assert len(np.unique(pr.grid.level)) >= 3


@pytest.mark.parametrize("name, verdict", [(NAMES[0], "reach"), (NAMES[1], "leave")])
def test_decide_stops_once_the_question_is_settled(proofs, name, verdict):
    full = _proof(proofs, name)
    pr = _proof(proofs, name, decide=0.9)
    assert pr.stats["stop"].startswith("settled")
    if verdict == "reach":
        assert pr.reach >= 0.9
    else:
        assert 1 - pr.leave < 0.9
    assert pr.stats["pushed"] <= full.stats["pushed"]


def test_no_target_and_nothing_leaving_stops_early_with_a_reason():
    veh = bv.Vehicle(bv.inverse_square(), bv.linear(s0=5.0), delta=0.2, d=0.05)  # F > 0: never rests
    pr = bv.prove_basin(veh, decide=0.9)
    assert pr.target is None and pr.reach == 0.0 and "only 'leave'" in pr.reason
    if pr.leave == 0.0:
        assert "nothing can be settled" in pr.stats["stop"] and pr.stats["pushed"] < 3000


def test_the_budget_stops_refinement_and_says_so():
    pr = bv.prove_basin(VEHICLES[NAMES[1]], max_cells=1500)
    assert pr.stats["pushed"] <= 1500 and "budget" in pr.stats["stop"]


def test_the_older_refine_is_a_depth():
    veh = VEHICLES[NAMES[0]]
    pr = bv.prove_basin(veh, resolution=8, refine=())
    assert pr.n_cells == 64 and pr.stats["pushed"] == 64
    pr2 = bv.prove_basin(veh, resolution=8, refine=(2, 4))
    assert pr2.grid.level.max() <= 2
    with pytest.raises(ValueError, match="powers of 2"):
        bv.prove_basin(veh, refine=(3,))
    with pytest.raises(TypeError, match="not both"):
        bv.prove_basin(veh, refine=(2,), max_depth=2)


def test_sizes_are_refused_before_any_work():
    veh = VEHICLES[NAMES[0]]
    with pytest.raises(bv.ResourceLimitError, match="16777216 cells"):
        bv.prove_basin(veh, resolution=4096)
    with pytest.raises(bv.ResourceLimitError, match="2e\\+09 Euler steps per graph edge"):
        bv.prove_basin(veh, dt=1e-9)
    with pytest.raises(bv.ResourceLimitError, match="134217728 base cells"):
        bv.prove_basin(veh, coordinates="pose", resolution=512)
    with pytest.raises(ValueError, match="n_r >= 1 and n_alpha >= 1"):
        bv.prove_basin(veh, resolution=0)
    with pytest.raises(ValueError, match="decide"):
        bv.prove_basin(veh, decide=1.5)


def test_a_region_without_the_rest_circle_is_refused():
    veh = VEHICLES[NAMES[0]]
    with pytest.raises(ValueError, match="does not contain the rest circle"):
        bv.prove_basin(veh, half_width=0.001)


def test_pose_only_arguments_are_named():
    veh = VEHICLES[NAMES[0]]
    with pytest.raises(TypeError, match="`decide`: not an argument of the pose form"):
        bv.prove_basin(veh, coordinates="pose", decide=0.9)


def test_certificate_version_2_holds_every_step_of_every_labelled_cell(proofs, tmp_path):
    from bvtheory.certificates import _format_v2 as fmt

    pr = _proof(proofs, NAMES[0], decide=0.9)
    path = pr.save(tmp_path / "c.json")
    data = json.loads(path.read_text())
    assert data["version"] == 2 and data["coordinates"] == "r-alpha" and data["base"] == [16, 16]
    assert data["target"]["kind"] == "trapping-norm-box" and len(data["target"]["cover"]["edges"]) == 2
    assert data["hypotheses"] == fmt.hypotheses(data)
    with np.load(tmp_path / data["arrays"]) as z:
        k, ptr, lab = z["k"], z["step_ptr"], z["label"]
        assert np.array_equal(np.diff(ptr), k) and np.all((k > 0) == (lab > 0))
        assert np.all(np.isfinite(z["E_lo"])) and np.all(np.isfinite(z["A"]))
        last = ptr[1:][lab > 0] - 1
        assert np.array_equal(z["E_lo"][last], pr.image_lo[lab > 0])  # the final step is the image labelled
        assert not np.any(z["mv"] & z["cut"])
    v1 = pr.save(tmp_path / "c1.json", version=1)
    assert json.loads(v1.read_text())["version"] == 1


def test_certificate_version_2_verifies(proofs, tmp_path):
    res = bv.verify_certificate(_proof(proofs, NAMES[0], decide=0.9).save(tmp_path / "c.json"))
    assert res.verdict == "valid" and res.passed, str(res)


#: The prover's own certificates that the independent checker must find VALID on every labelled
#: cell: the four benchmark vehicles at the defaults, base grids 16 and 64, another stimulus.
GENUINE = [(NAMES[0], {}), (NAMES[2], {}), ("inverse-distance", {"resolution": 16}),
           pytest.param(NAMES[0], {"resolution": 64}, marks=pytest.mark.slow),
           pytest.param(NAMES[1], {}, marks=pytest.mark.slow),
           pytest.param(NAMES[3], {}, marks=pytest.mark.slow),
           pytest.param(NAMES[1], {"resolution": 64}, marks=pytest.mark.slow)]


@pytest.mark.parametrize("name, kw", GENUINE)
def test_the_prover_s_own_certificates_verify_on_every_labelled_cell(proofs, tmp_path, name, kw):
    if name == "inverse-distance":
        pr = bv.prove_basin(bv.Vehicle(bv.inverse_distance(), bv.linear(s0=3.0)), **kw)
    else:
        pr = _proof(proofs, name, **kw)
    path = pr.save(tmp_path / "c.json")
    assert json.loads(path.read_text())["version"] == 2
    res = bv.verify_certificate(path)
    assert res.verdict == "valid" and res.passed, str(res)
    labelled = int(np.count_nonzero(pr.label != 0))
    assert labelled > 0 and sum(res.checked.values()) == labelled


def test_leaves_without_a_successor_list_are_labelled_only_with_rank_zero(tmp_path, monkeypatch):
    """With the successor cap at 8 (far below the default), every labelled leaf of rank > 0 has at
    most 8 successors (recounted by the leaf lookup), held-out poses of the proved cells behave as
    proved, and the certificate is VALID in the independent checker."""
    from bvtheory.proofs import _radial

    monkeypatch.setattr(_radial, "MAX_SUCCESSORS", 8)
    veh = VEHICLES[NAMES[1]]
    pr = bv.prove_basin(veh, resolution=16, max_depth=3)
    s, _ = pr.grid.successors(pr.image_lo, pr.image_hi, np.all(np.isfinite(pr.image_lo), axis=1))
    deg = np.bincount(s, minlength=pr.n_cells)
    assert np.all(deg[(pr.label != 0) & (pr.rank > 0)] <= 8)
    assert np.any(deg[pr.label == 0] > 8)                  # the cap did bind
    assert pr.reach > 0.2 and pr.leave > 0.0
    _check_against_simulation(pr, 1000, seed=11)
    res = bv.verify_certificate(pr.save(tmp_path / "c.json"))
    assert res.verdict == "valid", str(res)
