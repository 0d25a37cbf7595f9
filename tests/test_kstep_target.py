"""The k-step target (f^k contracting on a box larger than the one-step target): proved larger,
every held-out pose in it simulated independently comes to rest with the claimed contraction, the
bound holds at sampled points, its certificate verifies in the independent checker, and forged
k-step targets (raised radius, moved centre, lowered q, fewer steps) are INVALID."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

import bvtheory as bv
from bvtheory.certificates import _format_v2 as F
from bvtheory.certificates._checker_v2 import verify_v2
from bvtheory.proofs import _radial
from bvtheory.proofs._radial_target import KStepTarget, Target, _check_kstep
from bvtheory.proofs._reduced_map import map_params, reduced_map, to_reduced

VEHICLES = {"F = 3 - s": bv.Vehicle(bv.inverse_square(), bv.linear(s0=3.0), delta=0.2, d=0.05),
            "F = 3.97 - s": bv.Vehicle(bv.inverse_square(), bv.linear(s0=3.97), delta=0.2, d=0.05)}
KW = {"resolution": 16, "max_depth": 2}


@pytest.fixture(scope="module")
def proofs():
    saved = _radial.KSTEP_TARGET
    _radial.KSTEP_TARGET = True
    try:
        return {name: bv.prove_basin(veh, **KW) for name, veh in VEHICLES.items()}
    finally:
        _radial.KSTEP_TARGET = saved


@pytest.fixture(scope="module")
def certificate(proofs, tmp_path_factory):
    path = tmp_path_factory.mktemp("kstep") / "k.json"
    proofs["F = 3 - s"].save(path)
    return path


def _points_in(target, m, rng):
    """m points of N_k = {|T_inv (z - z*)|_inf <= rho} (uniform in the T basis, kept where the float
    test passes with room)."""
    u = rng.uniform(-target.rho, target.rho, size=(4 * m, 2))
    z = target.z_star + u @ target.inner.T.T
    w = (z - target.z_star) @ target.T_inv.T
    keep = np.all(np.abs(w) <= 0.999 * target.rho, axis=1) & (z[:, 0] > 0)
    return z[keep][:m]


@pytest.mark.parametrize("name", list(VEHICLES))
def test_the_k_step_target_is_proved_larger_than_the_one_step_box(proofs, name):
    t = proofs[name].target
    assert isinstance(t, KStepTarget) and isinstance(t.inner, Target)
    assert t.rho > 1.1 * t.inner.rho and t.q < 1 and t.steps >= 2
    assert "k = " in " ".join(proofs[name].hypotheses)


@pytest.mark.parametrize("name", list(VEHICLES))
def test_held_out_poses_in_the_k_step_target_come_to_rest_as_proved(proofs, name):
    """3000 points of N_k (never evaluated by the proof), rotated about the source, simulated by
    bv.simulate for 3000 Euler steps: every one stays in D, contracts at the G = f^k iterates by at
    least q per k steps in the T_inv norm, and ends at the rest point."""
    pr, rng = proofs[name], np.random.default_rng(7)
    t = pr.target
    z = _points_in(t, 3000, rng)
    assert z.shape[0] == 3000
    phi = rng.uniform(-math.pi, math.pi, z.shape[0])
    xs, ys = pr.vehicle.stimulus.source
    poses = np.column_stack([xs + z[:, 0] * np.cos(phi), ys + z[:, 0] * np.sin(phi), z[:, 1] + math.pi + phi])
    traj = bv.simulate(pr.vehicle, poses, 150.0, dt=pr.dt).poses          # (m, 3001, 3)
    red = to_reduced(traj.reshape(-1, 3), pr.vehicle.stimulus.source).reshape(traj.shape[0], traj.shape[1], 2)
    red[..., 1] = np.mod(red[..., 1] + math.pi, 2 * math.pi) - math.pi
    assert np.all(red[..., 0] <= pr.r_max)
    k = t.steps
    w = np.abs((red[:, ::k] - t.z_star) @ t.T_inv.T).max(axis=2)          # |T_inv (G^j(z) - z*)|_inf
    j = np.arange(w.shape[1])
    bound = t.q ** j * t.rho + 1e-9
    assert np.all(w <= bound[None, :]), float((w - bound).max())
    assert np.all(np.abs(red[:, -1] - t.z_star).max(axis=1) < 1e-6)


@pytest.mark.parametrize("name", list(VEHICLES))
def test_the_k_step_bound_holds_at_sampled_points(proofs, name):
    """||T_inv DG(z) T||_inf at 2000 points of N_k, DG the product of the float map's Jacobians
    along the orbit, stays below the proved q."""
    pr, rng = proofs[name], np.random.default_rng(3)
    t = pr.target
    fmap = reduced_map(pr.vehicle)
    params = map_params(pr.vehicle, pr.dt)
    z = _points_in(t, 2000, rng)
    M = np.broadcast_to(np.eye(2), (z.shape[0], 2, 2)).copy()
    for _ in range(t.steps):
        M = fmap.jac(z, params) @ M
        z = fmap(z, params)
    norms = np.abs(t.T_inv @ M @ t.inner.T).sum(axis=2).max(axis=1)
    assert np.all(norms <= t.q), float(norms.max())


def test_the_prover_refuses_a_k_step_box_around_a_moved_centre(proofs):
    t = proofs["F = 3 - s"].target
    inner = t.inner
    moved = Target(inner.z_star + np.array([0.05, 0.0]), inner.T, inner.T_inv, inner.rho, inner.q, inner.offset,
                   inner.eigenvalues)
    from bvtheory.proofs._cengine import make_engine
    from bvtheory.proofs._interval_map import interval_map
    from bvtheory.proofs._lohner import Disc, EngineMap, PushSettings

    veh = proofs["F = 3 - s"].vehicle
    eng = make_engine(interval_map(reduced_map(veh), map_params(veh, 0.05)), PushSettings(40, 3.0, Disc(10.0)))
    ok, _, _ = _check_kstep(EngineMap(eng), inner, t.steps, np.array([t.rho]), 10.0)
    assert ok[0]
    ok, _, off = _check_kstep(EngineMap(eng), moved, t.steps, np.array([t.rho]), 10.0)
    assert not ok[0] and off[0] > 0.01


def test_the_k_step_certificate_verifies_in_the_independent_checker(certificate):
    meta = json.loads(certificate.read_text())
    assert meta["target"]["kind"] == "k-step-trapping-norm-box"
    res = verify_v2(certificate)
    assert res.verdict == "valid", str(res)


def _rewrite(path, edit, out):
    meta = json.loads(path.read_text())
    with np.load(path.with_suffix(".npz")) as z:
        arrays = {k: z[k].copy() for k in z.files}
    edit(meta["target"])
    body = {k: v for k, v in meta.items() if k not in ("format", "version", "hypotheses", "arrays", "sha256")}
    return F.write_certificate(out, body, arrays)


def _set(key, fn):
    def edit(t):
        node = t
        parts = key.split(".")
        for p in parts[:-1]:
            node = node[p]
        node[parts[-1]] = fn(node[parts[-1]])
    return edit


FORGERIES = [
    ("radius raised 1.5x", _set("rho", lambda v: 1.5 * v)),
    ("radius raised 3x", _set("rho", lambda v: 3.0 * v)),
    ("centre moved", _set("inner.z_star", lambda v: [v[0] + 0.05, v[1]])),
    ("q lowered", _set("q", lambda v: 0.5)),
    ("one step claimed", _set("steps", lambda v: 1)),
    ("inner radius raised", _set("inner.rho", lambda v: 3.0 * v)),
]


@pytest.mark.parametrize("what, edit", FORGERIES, ids=[f[0] for f in FORGERIES])
def test_forged_k_step_targets_are_invalid(certificate, tmp_path, what, edit):
    res = verify_v2(_rewrite(certificate, edit, tmp_path / "f.json"))
    assert res.verdict == "invalid", (what, str(res))
    assert "target" in {f["check"] for f in res.failures}, (what, res.failures)


def test_a_k_step_target_is_not_written_to_version_1(proofs, tmp_path):
    with pytest.raises(ValueError, match="version-2"):
        proofs["F = 3 - s"].save(tmp_path / "v1.json", version=1)
