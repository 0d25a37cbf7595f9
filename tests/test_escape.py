"""The escape region of the (r, alpha) prover: held-out poses in it leave as proved (plain
simulation), tiny boxes enclose the float map's increments and catch a broken map, leave cells
that rest on it leave, and the independent checker re-proves it and refuses forged ones. Both
bands: about alpha = pi (driving away, F = 3 - s) and about alpha = 0 (backing away, vehicle 2b)."""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest

import bvtheory as bv
from bvtheory.certificates import _format_v2 as F
from bvtheory.certificates._checker_v2 import verify_v2
from bvtheory.model import model_of
from bvtheory.proofs._cengine import make_engine
from bvtheory.proofs._escape import increment_bounds, prove_escape
from bvtheory.proofs._interval_map import interval_map
from bvtheory.proofs._lohner import Disc, EngineMap, PushSettings
from bvtheory.proofs._reduced_map import map_params, reduced_map
from bvtheory.sampling import sample_start_poses

#: The vehicle whose basin has a separatrix (about 40% of the start set leaves).
VEHICLE = bv.Vehicle(bv.inverse_square(), bv.linear(s0=3.0), delta=0.5, d=1.0)
R_MAX = 10.0


def _engine_map(vehicle, dt=0.05):
    imap = interval_map(reduced_map(vehicle), map_params(vehicle, dt))
    return EngineMap(make_engine(imap, PushSettings(k_max=40, max_growth=3.0, region=Disc(R_MAX)), "auto"))


@pytest.fixture(scope="module")
def escape():
    esc = prove_escape(_engine_map(VEHICLE), R_MAX)
    assert esc is not None
    return esc


def _points_in_escape(esc, m, rng):
    r = rng.uniform(esc.r_in, R_MAX, m)
    a = rng.uniform(esc.a_min, 2 * math.pi - esc.a_min, m)
    return np.column_stack([r, a])


def _poses(z, rng):
    phi = rng.uniform(-math.pi, math.pi, z.shape[0])
    return np.column_stack([z[:, 0] * np.cos(phi), z[:, 0] * np.sin(phi), z[:, 1] + math.pi + phi])


def test_held_out_poses_in_the_escape_region_leave_with_r_growing(escape):
    rng = np.random.default_rng(0)
    z = _points_in_escape(escape, 3000, rng)
    z[:100, 0] = escape.r_in  # its boundaries too
    z[100:200, 1] = escape.a_min
    z[200:300, 1] = 2 * math.pi - escape.a_min
    steps = math.ceil((R_MAX - escape.r_in) / escape.gain) + 1
    traj = bv.simulate(VEHICLE, _poses(z, rng), steps * 0.05, dt=0.05, method="euler")
    p = traj.poses
    r = np.hypot(p[..., 0], p[..., 1])
    alpha = np.mod(p[..., 2] - np.arctan2(-p[..., 1], -p[..., 0]), 2 * math.pi)
    inside = np.concatenate([np.ones((r.shape[0], 1), bool), (r <= R_MAX)[:, :-1]], axis=1)  # still in D before
    grow = np.diff(r, axis=1)
    # every step taken from E n D grows r by the proved gain (float rounding aside) and stays in E
    assert np.all(grow[inside[:, 1:] & (r[:, :-1] <= R_MAX)] >= escape.gain - 1e-9)
    band = (alpha >= escape.a_min - 1e-9) & (alpha <= 2 * math.pi - escape.a_min + 1e-9)
    assert np.all(band[inside]), "an orbit from E left the heading band while in D"
    assert np.all(r[inside] >= escape.r_in - 1e-12)
    assert np.all(np.any(r > R_MAX, axis=1)), "an orbit from E did not go beyond r_max within the proved steps"


def test_tiny_boxes_enclose_the_float_increments_and_catch_a_broken_map(escape):
    rng = np.random.default_rng(1)
    z = _points_in_escape(escape, 4000, rng)
    w = 1e-9 * np.array([R_MAX - escape.r_in, 2 * math.pi])
    lo, hi = z - w, z + w
    em = _engine_map(VEHICLE)
    g_lo, g_hi, ok = increment_bounds(em, lo, hi)
    assert ok.all()
    fmap, params = reduced_map(VEHICLE), map_params(VEHICLE, 0.05)
    g = fmap(z, params) - z
    assert np.all((g_lo <= g + 1e-15) & (g <= g_hi + 1e-15)), "a tiny box's increment misses the float map"
    broken = fmap(z, map_params(VEHICLE, 0.0499)) - z
    caught = ~np.all((g_lo <= broken) & (broken <= g_hi), axis=1)
    assert caught.mean() > 0.95


def test_a_vehicle_turning_back_fast_gets_no_escape_region():
    veh = bv.Vehicle(bv.inverse_square(), bv.linear(s0=3.0), delta=0.2, d=0.05)
    assert prove_escape(_engine_map(veh), R_MAX) is None


@pytest.fixture(scope="module")
def proof():
    return bv.prove_basin(VEHICLE, max_depth=4, tolerance=0.1)


def test_leave_cells_resting_on_the_escape_region_leave(proof):
    assert proof.escape is not None and proof.stats["escape"]["kind"] == "escape-band"
    inE = proof.escape.contains(proof.image_lo, proof.image_hi) & (proof.label == 2)
    assert inE.sum() > 50
    rng = np.random.default_rng(2)
    for cells in (np.flatnonzero(inE), np.flatnonzero(proof.label == 2)):
        pick = rng.choice(cells, 1500)
        z = proof.lo[pick] + rng.uniform(size=(1500, 2)) * (proof.hi[pick] - proof.lo[pick])
        traj = bv.simulate(VEHICLE, _poses(z, rng), 60.0, dt=0.05, method="euler")
        r = np.hypot(traj.poses[..., 0], traj.poses[..., 1])
        assert np.all(np.any(r > R_MAX, axis=1)), "a pose of a proved-leave cell did not leave"


@pytest.fixture(scope="module")
def cert(proof, tmp_path_factory):
    return proof.save(tmp_path_factory.mktemp("esc") / "c.json")


def _load(path: Path) -> tuple[dict, dict]:
    meta = json.loads(path.read_text())
    with np.load(path.with_suffix(".npz")) as z:
        arrays = {k: z[k].copy() for k in z.files}
    return meta, arrays


def _rewrite(meta: dict, arrays: dict, out: Path) -> Path:
    body = {k: v for k, v in meta.items() if k not in ("format", "version", "hypotheses", "arrays", "sha256")}
    return F.write_certificate(out, body, arrays)


def test_the_certificate_with_an_escape_region_verifies(cert):
    res = verify_v2(cert)
    assert res.verdict == "valid", res.failures
    assert res.checks["escape"] and res.target["escape"]["gain"] > 0


FORGED = [
    ("a_min lowered", "a_min", lambda v: 1.2),
    ("r_in lowered", "r_in", lambda v: 0.8),
    ("gain raised", "gain", lambda v: 0.5),
]


def _assert_forged_escape_invalid(cert, tmp_path, what, key, fn):
    meta, arrays = _load(cert)
    meta["escape"][key] = fn(meta["escape"][key])
    # the escape region is re-proved whole whatever the sample; 20 random cells keep the test fast
    res = verify_v2(_rewrite(meta, arrays, tmp_path / "f.json"), all_cells=False, sample=20)
    assert res.verdict == "invalid", what
    assert "escape" in {f["check"] for f in res.failures}, res.failures


@pytest.mark.parametrize("what, key, fn", FORGED, ids=[f[0] for f in FORGED])
def test_a_forged_escape_region_is_invalid(cert, tmp_path, what, key, fn):
    _assert_forged_escape_invalid(cert, tmp_path, what, key, fn)


def test_leave_cells_resting_on_a_removed_escape_region_are_invalid(cert, tmp_path):
    meta, arrays = _load(cert)
    del meta["escape"]
    res = verify_v2(_rewrite(meta, arrays, tmp_path / "n.json"))
    assert res.verdict == "invalid"
    assert "leave" in {f["check"] for f in res.failures}


def test_an_unresolved_cell_relabelled_leave_is_invalid(cert, tmp_path):
    meta, arrays = _load(cert)
    c = int(np.flatnonzero(arrays["label"] == 0)[0])
    arrays["label"][c], arrays["rank"][c] = 2, 0
    res = verify_v2(_rewrite(meta, arrays, tmp_path / "u.json"))
    assert res.verdict == "invalid"
    assert any(f["cell"] == c for f in res.failures), res.failures


def test_a_proof_with_an_escape_region_is_not_written_as_version_1(proof, tmp_path):
    with pytest.raises(ValueError, match="version-2 certificates only"):
        proof.save(tmp_path / "v1.json", version=1)


def test_the_band_about_pi_is_written_as_before(escape, cert):
    assert escape.centre == math.pi
    assert "centre" not in escape.certificate_entry() and "centre" not in json.loads(cert.read_text())["escape"]


# ------------------------------------------------------------------ the band about alpha = 0

#: Braitenberg's 2b: wheel speeds k (s - c) < 0 far from the source, so it backs away facing it.
BACKS = bv.Vehicle(bv.inverse_square(), bv.wiring("2b", k=1.0, c=3.0))


@pytest.fixture(scope="module")
def escape0():
    esc = prove_escape(_engine_map(BACKS), R_MAX)
    assert esc is not None and esc.centre == 0.0
    return esc


def _points_in_band0(esc, m, rng):
    h = math.pi - esc.a_min
    return np.column_stack([rng.uniform(esc.r_in, R_MAX, m), rng.uniform(-h, h, m)])


def _euler_numpy(veh, poses, steps, dt=0.05):
    """An independent plain simulation: explicit Euler on the model's NumPy right-hand side
    (generated from the one symbolic model; neither the prover's maps nor its engine). Returns the
    distances (steps + 1, m) and heading errors alpha in [-pi, pi) (steps + 1, m) of every step."""
    model = model_of(veh, "two-sensor")
    p = np.asarray(poses, float).copy()
    rs, als = [], []
    with np.errstate(all="ignore"):
        for k in range(steps + 1):
            rs.append(np.hypot(p[:, 0], p[:, 1]))
            als.append(np.mod(p[:, 2] - np.arctan2(-p[:, 1], -p[:, 0]) + math.pi, 2 * math.pi) - math.pi)
            if k < steps:
                p = p + dt * model.numpy_rhs(p, veh.params)
    return np.array(rs), np.array(als)


def test_poses_in_the_band_about_0_leave_with_r_growing_every_step(escape0):
    rng = np.random.default_rng(3)
    z = _points_in_band0(escape0, 3000, rng)
    z[:100, 0] = escape0.r_in  # its boundaries too
    z[100:200, 1] = -(math.pi - escape0.a_min) + 1e-12
    z[200:300, 1] = math.pi - escape0.a_min - 1e-12
    steps = math.ceil((R_MAX - escape0.r_in) / escape0.gain) + 1
    r, alpha = _euler_numpy(BACKS, _poses(z, rng), steps)
    inside = np.concatenate([np.ones((1, r.shape[1]), bool), (r <= R_MAX)[:-1]], axis=0)  # still in D before
    grow = np.diff(r, axis=0)
    assert np.all(grow[inside[1:] & (r[:-1] <= R_MAX)] >= escape0.gain - 1e-9)
    assert np.all(np.abs(alpha[inside]) <= math.pi - escape0.a_min + 1e-9), "an orbit left the band while in D"
    assert np.all(np.any(r > R_MAX, axis=0)), "an orbit from E did not go beyond r_max within the proved steps"


def test_tiny_boxes_in_the_band_about_0_enclose_the_float_increments_and_catch_a_broken_map(escape0):
    rng = np.random.default_rng(4)
    z = _points_in_band0(escape0, 4000, rng)
    w = 1e-9 * np.array([R_MAX - escape0.r_in, 2 * math.pi])
    g_lo, g_hi, ok = increment_bounds(_engine_map(BACKS), z - w, z + w)
    assert ok.all()
    fmap = reduced_map(BACKS)
    g = fmap(z, map_params(BACKS, 0.05)) - z
    assert np.all((g_lo <= g + 1e-15) & (g <= g_hi + 1e-15)), "a tiny box's increment misses the float map"
    broken = fmap(z, map_params(BACKS, 0.0499)) - z
    assert (~np.all((g_lo <= broken) & (broken <= g_hi), axis=1)).mean() > 0.95


def test_the_band_about_0_lies_where_the_vehicle_faces_the_source(escape0):
    h = math.pi - escape0.a_min
    lo = np.array([[escape0.r_in, -h + 1e-6], [escape0.r_in, 2 * math.pi - h + 1e-6], [escape0.r_in, h - 0.1],
                   [escape0.r_in - 0.01, 0.0], [escape0.r_in, h - 0.1], [escape0.r_in, math.pi - 0.1]])
    hi = lo + np.array([[0.1, 2 * h - 2e-6], [0.1, 2 * h - 2e-6], [0.1, 0.09], [0.1, 0.0], [0.1, 0.2], [0.1, 0.2]])
    assert escape0.contains(lo, hi).tolist() == [True, True, True, False, False, False]


@pytest.fixture(scope="module")
def proof0():
    return bv.prove_basin(BACKS)


def test_2b_s_proof_proves_leave_through_the_band_about_0(proof0):
    assert proof0.escape is not None and proof0.stats["escape"]["centre"] == 0.0
    assert proof0.leave > 0.9 and proof0.reach == 0.0
    assert any("alpha in [1.8 - pi, pi - 1.8]" in h for h in proof0.hypotheses)


def test_held_out_poses_of_2b_s_leave_cells_go_beyond_r_max(proof0):
    rng = np.random.default_rng(5)
    leave = np.flatnonzero(proof0.label == 2)
    pick = rng.choice(leave, 4000)
    z = proof0.lo[pick] + rng.uniform(size=(4000, 2)) * (proof0.hi[pick] - proof0.lo[pick])
    r, _ = _euler_numpy(BACKS, _poses(z, rng), 4000)
    assert np.all(np.nanmax(np.where(np.isfinite(r), r, np.inf), axis=0) > R_MAX), "a proved-leave pose stayed"


def test_2b_s_start_poses_classified_leave_go_beyond_r_max(proof0):
    poses = sample_start_poses(6, 3000, half_width=proof0.half_width, source=BACKS.stimulus.source,
                               spread=proof0.heading_spread)
    lab = proof0.classify(poses)
    assert (lab == "leave").mean() > 0.85
    r, _ = _euler_numpy(BACKS, poses[lab == "leave"], 4000)
    assert np.all(np.nanmax(np.where(np.isfinite(r), r, np.inf), axis=0) > R_MAX)


@pytest.fixture(scope="module")
def cert0(proof0, tmp_path_factory):
    return proof0.save(tmp_path_factory.mktemp("esc0") / "c.json")


def test_2b_s_certificate_with_the_band_about_0_verifies(cert0):
    assert json.loads(cert0.read_text())["escape"]["centre"] == 0.0
    res = verify_v2(cert0)
    assert res.verdict == "valid", res.failures
    assert res.checks["escape"] and res.target["escape"]["centre"] == 0.0


FORGED0 = [
    ("centre moved to pi", "centre", lambda v: math.pi),
    ("centre moved off 0", "centre", lambda v: 0.1),
    ("band widened", "a_min", lambda v: 1.2),
    ("r_in lowered", "r_in", lambda v: 0.8),
    ("gain raised", "gain", lambda v: 0.5),
]


@pytest.mark.parametrize("what, key, fn", FORGED0, ids=[f[0] for f in FORGED0])
def test_a_forged_band_about_0_is_invalid(cert0, tmp_path, what, key, fn):
    _assert_forged_escape_invalid(cert0, tmp_path, what, key, fn)


def test_a_band_about_0_with_its_centre_dropped_is_invalid(cert0, tmp_path):
    meta, arrays = _load(cert0)
    del meta["escape"]["centre"]   # read as the band about pi, which 2b does not have
    res = verify_v2(_rewrite(meta, arrays, tmp_path / "d.json"), all_cells=False, sample=20)
    assert res.verdict == "invalid"
