"""bv.prove_basin(coordinates="pose"): the 3-D form checked against plain simulation, tiny boxes
through the plain float map, the 2-D proof on a radial stimulus, sampling, and the measure bounds."""

import json
import math

import numpy as np
import pytest

import bvtheory as bv
from bvtheory.proofs._images import push_batch
from bvtheory.proofs._interval_map import IntervalMap
from bvtheory.proofs._pose_grid import PoseGrid, PoseRegion
from bvtheory.proofs._reduced_map import map_params, pose_map
from bvtheory.proofs._start_measure import pose_measure

#: An elliptic stimulus: its rest set (both sensors on S = 3) is a closed curve, not a circle.
ELLIPSE = "4/(1 + 0.25*(x**2 + 2*y**2))"
WIDE = dict(delta=0.5, d=1.0)  # about 40% of the starts leave: leave cells to test


def _ellipse_vehicle(**kw):
    return bv.Vehicle(bv.Stimulus.from_expr(ELLIPSE), bv.linear(s0=3.0), **kw)


def _leave_only(vehicle, **kw):
    """The pose proof without its rest-curve target (tested in tests/test_pose_target.py; it costs
    about 10 s of CPU and holds no cell at these resolutions): a leave-only proof."""
    import bvtheory.proofs._pose as pp

    with pytest.MonkeyPatch.context() as mp:
        mp.setattr(pp, "_find_pose_target", lambda *a: (None, "no target (test)"))
        return bv.prove_basin(vehicle, **kw)


@pytest.fixture(scope="module")
def ell_wide():
    return _leave_only(_ellipse_vehicle(**WIDE), resolution=16, refine=(2,))


@pytest.fixture(scope="module")
def rad_wide():
    veh = bv.Vehicle(bv.inverse_square(), bv.linear(s0=3.0), **WIDE)
    return bv.prove_basin(veh, coordinates="pose", resolution=16, refine=(2,))


def _poses_in_cells(proof, label, n, seed):
    """n random poses, uniform in randomly chosen cells of ``label``."""
    rng = np.random.default_rng(seed)
    cells = np.flatnonzero(proof.label == label)
    assert cells.size, f"no cell labelled {label}"
    c = rng.choice(cells, size=n)
    p = proof.lo[c] + (proof.hi[c] - proof.lo[c]) * rng.random((n, 3))
    p[:, 2] = np.minimum(p[:, 2], math.pi - 1e-12)  # the last theta edge is one ulp above pi
    return p


def _left_square(proof, traj):
    xs, ys = proof.vehicle.stimulus.source
    p = traj.poses
    return np.any((np.abs(p[..., 0] - xs) > proof.r_max) | (np.abs(p[..., 1] - ys) > proof.r_max), axis=1)


@pytest.mark.slow
def test_dispatch_and_result_object(ell_wide):
    pr = ell_wide
    assert pr.coordinates == "pose" and pr.lo.shape[1] == 3 and pr.label.size == pr.n_cells
    assert pr.reach + pr.leave + pr.unresolved == pytest.approx(1.0, abs=1e-12)
    assert pr.leave > 0 and pr.stats["levels"][1]["cells"] > pr.stats["levels"][0]["cells"]
    assert "pose" in str(pr)
    # the measure bounds bracket each cell and their sums bracket 1
    assert np.all(pr.measure <= pr.measure_hi) and pr.measure.sum() <= 1.0 <= pr.measure_hi.sum()
    d = pr.to_dict()
    json.dumps(d, allow_nan=False)
    assert d["coordinates"] == "pose"
    with pytest.raises(ValueError, match="radial"):
        bv.prove_basin(_ellipse_vehicle(), coordinates="r-alpha")
    with pytest.raises(ValueError, match="coordinates"):
        bv.prove_basin(_ellipse_vehicle(), coordinates="polar")
    with pytest.raises(ValueError, match="resolution"):
        bv.prove_basin(_ellipse_vehicle(), resolution=(16, 16, 2))


@pytest.mark.slow
@pytest.mark.parametrize("name", ["ell_wide", "rad_wide"])
def test_leave_cells_leave_in_plain_simulation(name, request):
    pr = request.getfixturevalue(name)
    p0 = _poses_in_cells(pr, 2, 2000, seed=1)
    traj = bv.simulate(pr.vehicle, p0, 60.0)
    assert np.all(_left_square(pr, traj)), "a proved-leave start did not leave the square"


def test_tiny_boxes_contain_the_plain_float_orbit():
    veh = _ellipse_vehicle(**WIDE)
    imap = IntervalMap(pose_map(veh), map_params(veh, 0.05))
    region = PoseRegion((-10.0, -10.0), (10.0, 10.0))
    rng = np.random.default_rng(3)
    n = 2000
    c = np.column_stack([rng.uniform(-6, 6, n), rng.uniform(-6, 6, n), rng.uniform(-math.pi, math.pi, n)])
    lo, hi = c - 5e-8, c + 5e-8
    rec: list = []
    with np.errstate(all="ignore"):
        push_batch(imap, lo, hi, k_max=40, r_max=10.0, target=None, max_growth=1e12, record=rec, region=region)
    fm, params = pose_map(veh), map_params(veh, 0.05)
    z = c.copy()
    misses = 0
    for act, elo, ehi in rec:
        z = fm(z, params)
        zz = z[act]
        ok = np.isfinite(zz).all(axis=1)
        misses += int(np.sum(ok & ~np.all((zz >= elo - 1e-12) & (zz <= ehi + 1e-12), axis=1)))
    assert len(rec) == 40 and misses == 0


def test_a_broken_map_is_caught_by_tiny_boxes():
    veh = _ellipse_vehicle(**WIDE)
    imap = IntervalMap(pose_map(veh), map_params(veh, 0.05))
    region = PoseRegion((-10.0, -10.0), (10.0, 10.0))
    rng = np.random.default_rng(4)
    c = np.column_stack([rng.uniform(-4, 4, 200), rng.uniform(-4, 4, 200), rng.uniform(-math.pi, math.pi, 200)])
    rec: list = []
    with np.errstate(all="ignore"):
        push_batch(imap, c - 5e-8, c + 5e-8, k_max=10, r_max=10.0, target=None, max_growth=1e12, record=rec,
                    region=region)
    fm, params = pose_map(veh), map_params(veh, 0.0499)  # the wrong step
    z, caught = c.copy(), np.zeros(200, bool)
    for act, elo, ehi in rec:
        z = fm(z, params)
        caught[act] |= ~np.all((z[act] >= elo) & (z[act] <= ehi), axis=1)
    assert caught.sum() > 150


def test_pose_interval_form_encloses_the_float_map():
    veh = _ellipse_vehicle(**WIDE)
    fm, params = pose_map(veh), map_params(veh, 0.05)
    imap = IntervalMap(fm, params)
    rng = np.random.default_rng(5)
    for w in (1e-6, 0.05, 0.5):
        c = np.column_stack([rng.uniform(-8, 8, 500), rng.uniform(-8, 8, 500), rng.uniform(-4, 4, 500)])
        lo, hi = c - w, c + w
        with np.errstate(all="ignore"):
            blo, bhi, jlo, jhi, _ = imap.image_jac(lo, hi)
        p = lo + (hi - lo) * rng.random(lo.shape)
        f, J = fm(p, params), fm.jac(p, params)
        assert np.all((f >= blo) & (f <= bhi))
        assert np.all((J >= jlo) & (J <= jhi))


@pytest.mark.slow
def test_radial_pose_proof_never_contradicts_the_2d_proof(rad_wide):
    two = bv.prove_basin(rad_wide.vehicle, resolution=32, refine=(2,))
    rng = np.random.default_rng(6)
    p = np.column_stack([rng.uniform(-10, 10, 50_000), rng.uniform(-10, 10, 50_000),
                         rng.uniform(-math.pi, math.pi, 50_000)])
    l3, l2 = rad_wide.classify(p), two.classify(p)
    assert not np.any((l3 == "reach") & (l2 == "leave")) and not np.any((l3 == "leave") & (l2 == "reach"))
    assert rad_wide.reach <= two.reach + two.unresolved + 1e-12
    assert rad_wide.leave <= two.leave + two.unresolved + 1e-12


@pytest.mark.slow
@pytest.mark.parametrize("name", ["ell_wide", "rad_wide"])
def test_sampled_fraction_lies_between_proved_bounds(name, request):
    pr = request.getfixturevalue(name)
    b = bv.basins(pr.vehicle, n=1000, seed=2)
    lo, hi = b.intervals["attractor"]  # Wilson 95% interval of the sampled fraction
    assert pr.reach <= hi and lo <= 1 - pr.leave


def test_measure_bounds_bracket_the_sampled_density():
    src = (0.5, -0.25)
    grid = PoseGrid((6, 6, 8), (src[0] - 10, src[1] - 10), (src[0] + 10, src[1] + 10), np.ones(288, np.int64))
    lo, hi, _ = grid.leaves()
    low, upp = pose_measure(lo, hi, 5.0, math.pi / 2, src)
    assert np.all(low <= upp) and low.sum() <= 1.0 <= upp.sum() and upp.sum() - low.sum() < 0.2
    p = bv.sample_start_poses(0, 400_000, source=src)
    freq = np.bincount(grid.locate(p), minlength=lo.shape[0]) / p.shape[0]
    tol = 4 * np.sqrt(np.maximum(upp, 1e-6) / p.shape[0]) + 1e-5
    assert np.all(freq >= low - tol) and np.all(freq <= upp + tol)
    # headings fixed on the source direction (spread 0): the bounds still bracket
    low0, upp0 = pose_measure(lo, hi, 5.0, 0.0, src)
    assert low0.sum() <= 1.0 <= upp0.sum()


def test_grid_locate_and_successors_are_consistent():
    grid = PoseGrid((4, 4, 8), (-10.0, -10.0), (10.0, 10.0), np.r_[np.full(64, 2), np.ones(64, np.int64)])
    lo, hi, _ = grid.leaves()
    rng = np.random.default_rng(7)
    leaf = rng.integers(0, lo.shape[0], 3000)
    p = lo[leaf] + (hi[leaf] - lo[leaf]) * rng.uniform(0.01, 0.99, (3000, 3))
    assert np.array_equal(grid.locate(p), leaf)
    assert grid.locate(np.array([[10.5, 0.0, 0.0]])).tolist() == [-1]
    # an image box around a point: its leaf is among the successors (theta shifted by 2 pi too)
    for shift in (0.0, 2 * math.pi):
        q = p[:50] + [0, 0, shift]
        src, dst = grid.successors(q - 1e-3, q + 1e-3, np.ones(50, bool))
        edges = set(zip(src.tolist(), dst.tolist()))
        assert all((i, int(leaf[i])) in edges for i in range(50))


@pytest.mark.slow
def test_reach_cells_come_to_rest_in_plain_simulation():
    # radial stimulus, pose form: the target is the 2-D trapping box read on the pose
    veh = bv.Vehicle(bv.inverse_square(), bv.linear(s0=3.0), delta=0.2, d=0.05)
    pr = bv.prove_basin(veh, coordinates="pose", resolution=16)  # refined (2, 4, 8) on the frontier
    assert pr.reach > 0.05 and pr.stats["levels"][-1]["split"] == 8
    p0 = _poses_in_cells(pr, 1, 2000, seed=8)
    traj = bv.simulate(veh, p0, 100.0)
    r = np.hypot(traj.poses[:, -1, 0], traj.poses[:, -1, 1])
    assert not np.any(_left_square(pr, traj))
    assert np.all(np.abs(r - bv.attractor(veh).radius) < 1e-3)


@pytest.mark.slow
def test_plot_save_and_check(ell_wide, tmp_path):
    import matplotlib

    matplotlib.use("Agg")
    ax = ell_wide.plot(trajectories=3)
    assert ax.get_xlabel() == "x" and "pose form" in ax.get_title()
    ax.figure.savefig(tmp_path / "pose.png")
    path = ell_wide.save(tmp_path / "c.json")
    data = json.loads(path.read_text())
    assert data["coordinates"] == "pose" and data["periodic"] == [False, False, True]
    assert data["domain"]["hi"][:2] == [10.0, 10.0] and data["start_set"]["measure_split"] > 0
    with np.load(tmp_path / data["arrays"]) as z:
        assert z["lo"].shape == (ell_wide.n_cells, 3)
        lab, rank = z["label"], z["rank"]
        assert np.all((rank >= 0) == (lab > 0))
    rep = bv.check(ell_wide.vehicle, basin_samples=200, basin_resolution=(8, 8, 8))  # with the target
    basin = rep.conditions["basin"]
    assert basin["decided_by"] in ("proof", "sample") and basin["proof"]["cells"] > 0
    assert "pose" in repr(rep.basin_proof.coordinates)


# ---------------------------------------------------------------- certificates and the checker


@pytest.fixture(scope="module")
def small_cert(tmp_path_factory):
    """A 12^3 pose proof of the elliptic wide vehicle, saved."""
    pr = _leave_only(_ellipse_vehicle(**WIDE), resolution=12, refine=(2,))
    assert pr.leave > 0
    path = pr.save(tmp_path_factory.mktemp("pose") / "c.json")
    return pr, path


def _tampered(path, tmp_path, edit):
    """A copy of the certificate with arrays changed by ``edit(arrays)`` and the sha256 updated."""
    import hashlib

    data = json.loads(path.read_text())
    with np.load(path.with_name(data["arrays"])) as z:
        arrays = {k: z[k].copy() for k in z.files}
    edit(arrays)
    out = tmp_path / "t.json"
    npz = out.with_suffix(".npz")
    with open(npz, "wb") as fh:
        np.savez_compressed(fh, **arrays)
    data["arrays"], data["arrays_sha256"] = npz.name, hashlib.sha256(npz.read_bytes()).hexdigest()
    out.write_text(json.dumps(data))
    return out


@pytest.mark.slow
def test_pose_certificate_round_trips_and_the_checker_confirms_it(small_cert):
    from bvtheory.certificates import verify_certificate

    pr, path = small_cert
    res = verify_certificate(path)
    assert res.passed, str(res)
    assert res.checked["leave"] == res.cells["leave"] > 0 and all(res.checks.values())
    lo, hi = res.fractions["recomputed"]["leave"]
    assert pr.leave <= hi + 1e-9


def test_tampering_is_caught(small_cert, tmp_path):
    from bvtheory.certificates import verify_certificate

    pr, path = small_cert
    unres = int(np.flatnonzero(pr.label == 0)[0])
    leave1 = int(np.flatnonzero((pr.label == 2) & (pr.rank >= 1))[0])
    leave0 = int(np.flatnonzero((pr.label == 2) & (pr.rank == 0))[0])

    def flip(a):  # an unresolved cell claimed leave
        a["label"][unres], a["rank"][unres] = 2, 1

    def wrong_rank(a):  # a leave cell's rank lowered to 0: its image is not outside the square
        a["rank"][leave1] = 0

    def shrink(a):  # the image of a leave cell shrunk in x
        a["image_lo"][leave0, 0] += 0.3 * (a["image_hi"][leave0, 0] - a["image_lo"][leave0, 0])

    for edit, check, cell in ((flip, "leave", unres), (wrong_rank, "leave", leave1), (shrink, "steps", leave0)):
        res = verify_certificate(_tampered(path, tmp_path, edit))
        assert not res.passed and not res.checks[check], str(res)
        assert any(f["cell"] == cell for f in res.failures), res.failures
    # changed arrays without a new sha256
    data = json.loads(path.read_text())
    with np.load(path.with_name(data["arrays"])) as z:
        arrays = {k: z[k].copy() for k in z.files}
    arrays["label"][unres] = 2
    bad = tmp_path / "b.json"
    np.savez_compressed(bad.with_suffix(".npz"), **arrays)
    bad.write_text(json.dumps({**data, "arrays": bad.with_suffix(".npz").name}))
    assert not verify_certificate(bad).checks["digests"]


@pytest.mark.slow
def test_rest_curve_target_certificate_is_confirmed(tmp_path):
    from bvtheory.certificates import verify_certificate
    from bvtheory.certificates._checker_v1 import Checker1
    from bvtheory.certificates._format_v1 import read_v1
    from bvtheory.certificates._report import Failures

    veh = _ellipse_vehicle(delta=0.2, d=0.05)  # the paper's sensors: a stable rest curve
    pr = bv.prove_basin(veh, resolution=(8, 8, 8), refine=())
    assert pr.target is not None and pr.target.to_dict()["kind"] == "rest-curve-pieces"
    path = pr.save(tmp_path / "c.json")
    res = verify_certificate(path)
    assert res.passed and res.checks["target"], str(res)
    # the checker's containment (arb) agrees with the prover's on a box at a piece's rest pose
    chk = Checker1(read_v1(path), Failures())
    assert chk.structure() and chk.tiling()
    chk.maps()
    chk.target()
    c = np.asarray(pr.target.pieces[0].centre)
    assert chk.in_target((c - 1e-9)[None], (c + 1e-9)[None])[0] and pr.target.contains((c - 1e-9)[None],
                                                                                       (c + 1e-9)[None])[0]
    assert not chk.in_target(np.array([[5.0, 5.0, 0.0]]), np.array([[5.1, 5.1, 0.1]]))[0]
