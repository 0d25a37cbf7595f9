"""bv.prove_basin: labels checked against plain simulation, fractions, certificate, errors."""

import hashlib
import json
import math

import numpy as np
import pytest

import bvtheory as bv
from bvtheory.proofs._labels import propagate
from bvtheory.proofs._start_measure import disc_square_area, start_measure

PAPER = dict(delta=0.2, d=0.05)


@pytest.fixture(scope="module")
def good():
    veh = bv.Vehicle(bv.inverse_square(), bv.linear(s0=3.0), **PAPER)
    return bv.prove_basin(veh)  # defaults: 64^2, refined 2x2 and 4x4


@pytest.fixture(scope="module")
def small():
    """A coarse proof of the paper's vehicle (16 x 16, unrefined): the certificate's contract in seconds."""
    veh = bv.Vehicle(bv.inverse_square(), bv.linear(s0=3.0), **PAPER)
    return bv.prove_basin(veh, resolution=16, refine=())


@pytest.fixture(scope="module")
def wide():
    veh = bv.Vehicle(bv.inverse_square(), bv.linear(s0=3.0), delta=0.5, d=1.0)
    return bv.prove_basin(veh)


def _simulate_labels(proof, n, seed):
    veh = proof.vehicle
    p0 = bv.sample_start_poses(seed, n, source=veh.stimulus.source)
    lab = proof.classify(p0)
    traj = bv.simulate(veh, p0, 200.0)
    r = np.hypot(traj.poses[..., 0] - veh.stimulus.source[0], traj.poses[..., 1] - veh.stimulus.source[1])
    rest = abs(r[:, -1] - bv.attractor(veh).radius) < 1e-3 if proof.target is not None else np.zeros(n, bool)
    beyond = np.any(r > proof.r_max, axis=1)
    return lab, rest, beyond


def _check_against_simulation(proof, n=2000, seed=5):
    lab, rest, beyond = _simulate_labels(proof, n, seed)
    reach, leave = lab == "reach", lab == "leave"
    assert np.all(rest[reach]) and not np.any(beyond[reach]), "a proved-reach start did not come to rest"
    assert np.all(beyond[leave]), "a proved-leave start did not leave"
    return reach.sum(), leave.sum()


@pytest.mark.slow
def test_fractions_sum_to_one_and_match_the_paper_case(good):
    assert good.reach + good.leave + good.unresolved == 1.0
    assert good.reach > 0.99  # sampled: 100% reach the rest circle
    assert good.target is not None and good.target.q < 1


@pytest.mark.slow
def test_reach_cells_come_to_rest_in_simulation(good):
    n_reach, _ = _check_against_simulation(good)
    assert n_reach > 1900


@pytest.mark.slow
def test_wide_sensors_fail_the_basin_condition_by_proof(wide):
    assert 1 - wide.leave < 0.9  # about 40% of the starts leave
    n_reach, n_leave = _check_against_simulation(wide, n=2000, seed=6)
    assert n_reach > 500 and n_leave > 400


@pytest.mark.slow
def test_inverse_distance_against_simulation():
    veh = bv.Vehicle(bv.inverse_distance(), bv.linear(s0=3.0), delta=0.5, d=1.0)
    pr = bv.prove_basin(veh)
    n_reach, n_leave = _check_against_simulation(pr, n=2000, seed=7)
    assert n_reach > 0 and n_leave > 0
    b = bv.basins(veh, n=1000, seed=3)
    lo, hi = b.intervals["attractor"]
    assert pr.reach <= hi and lo <= 1 - pr.leave


@pytest.mark.slow
@pytest.mark.parametrize("name", ["good", "wide"])
def test_sampled_fraction_lies_between_proved_bounds(name, request):
    pr = request.getfixturevalue(name)
    b = bv.basins(pr.vehicle, n=1000, seed=2)
    lo, hi = b.intervals["attractor"]  # Wilson 95% interval of the sampled fraction
    assert pr.reach <= hi and lo <= 1 - pr.leave


@pytest.mark.slow
def test_refinement_lowers_unresolved():
    veh = bv.Vehicle(bv.inverse_square(), bv.linear(s0=3.0), delta=0.5, d=1.0)
    pr = bv.prove_basin(veh, resolution=64, refine=(2,))
    lv = pr.stats["levels"]
    assert len(lv) == 2 and lv[1]["unresolved"] < lv[0]["unresolved"]
    assert lv[1]["pushed"] < lv[1]["cells"]  # only unresolved cells were subdivided


def test_no_rest_pose_means_no_target_only_leave():
    veh = bv.Vehicle(bv.inverse_square(), bv.linear(s0=5.0), **PAPER)  # F > 0 on [0, S(0)]: never rests
    pr = bv.prove_basin(veh, resolution=32, refine=())
    assert pr.target is None and pr.reach == 0.0 and "only 'leave'" in pr.reason
    assert pr.reach + pr.leave + pr.unresolved == 1.0


@pytest.mark.parametrize("name", ["small", pytest.param("good", marks=pytest.mark.slow)])
def test_save_writes_the_certificate_contract(name, request, tmp_path):
    good = request.getfixturevalue(name)
    path = good.save(tmp_path / "c.json")
    data = json.loads(path.read_text())
    assert data["format"] == "bvtheory-basin-certificate" and data["version"] == 1
    assert data["coordinates"] == "r-alpha" and data["periodic"] == [False, True]
    assert data["domain"]["hi"][0] == good.r_max
    assert set(data["target"]) >= {"kind", "z_star", "T", "T_inv", "rho", "q"}
    npz = tmp_path / data["arrays"]
    assert hashlib.sha256(npz.read_bytes()).hexdigest() == data["arrays_sha256"]
    with np.load(npz) as z:
        assert z["lo"].shape == (good.n_cells, 2) and z["k"].dtype == np.int32 and z["label"].dtype == np.int8
        assert z["rank"].dtype == np.int32 and z["stays"].dtype == bool
        assert np.all(z["k"] >= 1)
        lab, rank = z["label"], z["rank"]
        assert np.all((rank >= 0) == (lab > 0))
        # reach cells stay in D; rank-0 leave images lie outside D
        assert np.all(z["stays"][lab == 1])
        assert np.all(z["image_hi"][lab == 1, 0] <= good.r_max)
        assert np.all(z["image_lo"][(lab == 2) & (rank == 0), 0] > good.r_max)
    assert math.isclose(sum(data["fractions"].values()), 1.0)


@pytest.mark.slow
def test_classify_and_outside_domain(good):
    far = np.array([[30.0, 0.0, 0.0]])
    assert good.classify(far).tolist() == ["unresolved"]
    assert good.classify(np.array([2.0, 0.0, math.pi])) == "reach"  # facing the source near the rest circle
    with pytest.raises(ValueError, match="poses"):
        good.classify(np.zeros((2, 2)))


def test_start_measure_is_the_sampling_density():
    h = 5.0
    # closed form against exact values: r <= h is a disc, r >= h sqrt 2 the whole square
    assert math.isclose(float(disc_square_area(np.array(3.0), h)), math.pi * 9)
    assert math.isclose(float(disc_square_area(np.array(8.0), h)), 100.0)
    edges = np.linspace(0, 10, 41)
    lo = np.column_stack([edges[:-1], np.full(40, -0.3)])
    hi = np.column_stack([edges[1:], np.full(40, 0.5)])
    m = start_measure(lo, hi, h, math.pi / 2)
    poses = bv.sample_start_poses(0, 200_000)
    z = np.hypot(poses[:, 0], poses[:, 1])
    alpha = poses[:, 2] - np.arctan2(-poses[:, 1], -poses[:, 0])
    alpha = np.mod(alpha + math.pi, 2 * math.pi) - math.pi
    frac = np.mean((alpha >= -0.3) & (alpha <= 0.5))
    assert abs(m.sum() - frac) < 0.005
    assert abs(float(np.sum(m[:10])) / m.sum() - np.mean(z[(alpha >= -0.3) & (alpha <= 0.5)] < 2.5)) < 0.01


def test_all_successors_rule_on_a_small_graph():
    # 0 -> 1 -> T(2); 3 -> {1, 4}; 4 -> 4 (self-loop); 5 -> {0, 3}
    src = np.array([0, 1, 3, 3, 4, 5, 5])
    dst = np.array([1, 2, 1, 4, 4, 0, 3])
    base = np.zeros(6, bool)
    base[2] = True
    lab, rank = propagate(6, src, dst, base, np.ones(6, bool), np.zeros(6, bool))
    assert lab.tolist() == [True, True, True, False, False, False]
    assert rank.tolist() == [2, 1, 0, -1, -1, -1]


@pytest.mark.parametrize("kwargs, err, match", [
    (dict(resolution=2), ValueError, "resolution"),
    (dict(resolution="x"), TypeError, "resolution"),
    (dict(model="continuous"), ValueError, "model"),
    (dict(half_width=-1.0), ValueError, "half_width"),
    (dict(heading_spread=4.0), ValueError, "heading_spread"),
    (dict(t_max="a"), TypeError, "t_max"),
    (dict(refine=(4, 2)), ValueError, "refine"),
    (dict(attractor="x"), ValueError, "attractor"),
    (dict(attractor=bv.attractor(bv.Vehicle(bv.inverse_square(), bv.linear(s0=3.0)), "continuous")), ValueError,
     "two-sensor"),
])
def test_invalid_arguments_are_named(kwargs, err, match):
    veh = bv.Vehicle(bv.inverse_square(), bv.linear(s0=3.0))
    with pytest.raises(err, match=match):
        bv.prove_basin(veh, **kwargs)


def test_non_vehicle_and_non_radial():
    with pytest.raises(TypeError, match="vehicle"):
        bv.prove_basin("car")
    veh = bv.Vehicle(bv.inverse_square() + bv.inverse_square(centre=(3.0, 0.0)), bv.linear(s0=3.0))
    with pytest.raises(ValueError, match="radial"):
        bv.prove_basin(veh, coordinates="r-alpha")  # the default "auto" takes the pose form


@pytest.mark.slow
def test_plot_and_to_dict(good, tmp_path):
    import matplotlib

    matplotlib.use("Agg")
    ax1, ax2 = good.plot(trajectories=3)
    assert ax1.get_xlabel().startswith("heading error") and ax2.get_xlabel() == "x"
    ax1.figure.savefig(tmp_path / "proof.png")
    d = good.to_dict()
    json.dumps(d, allow_nan=False)
    assert d["fractions"] == good.fractions and d["target"]["q"] < 1
    assert "reach" in str(good) and "cells" in repr(good) or "BasinProof(" in repr(good)


@pytest.mark.slow
def test_rbf_connection_against_simulation():
    s = np.linspace(0.0, 4.0, 400)
    basis = bv.RBF(np.zeros(10), s_max=4.0).basis(s)
    w = np.linalg.lstsq(basis, 3.5 - s, rcond=None)[0]  # the benchmark's 10-kernel RBF
    veh = bv.Vehicle(bv.inverse_square(), bv.RBF(w, s_max=4.0), **PAPER)
    pr = bv.prove_basin(veh, resolution=32)
    assert pr.reach > 0.99 and pr.reach + pr.leave + pr.unresolved == 1.0
    n_reach, _ = _check_against_simulation(pr, n=2000, seed=8)
    assert n_reach > 1900
    b = bv.basins(veh, n=1000, seed=4)
    lo, hi = b.intervals["attractor"]
    assert pr.reach <= hi and lo <= 1 - pr.leave
