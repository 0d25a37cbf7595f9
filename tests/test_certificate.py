"""The independent certificate checker (bvtheory.certificates): its map against plain Euler
roll-outs, a valid certificate passes, and every kind of tampering is caught, naming the cell."""

from __future__ import annotations

import copy
import json
import math

import certgen  # noqa: I001 - the helper beside this file
import numpy as np
import pytest

import bvtheory as bv
from bvtheory.certificates import PRECISION, _arb, check_radial_certificate, compile_arb
from bvtheory.certificates._radial_map import ArbRadialMap

#: A vehicle with both reach and leave cells on certgen's coarse grid (d = 0.1: turns fast enough
#: to come back from near the rest circle, slowly enough that cells facing away leave).
VEH = bv.Vehicle(bv.inverse_square(), bv.linear(3.5), delta=0.2, d=0.1)


@pytest.fixture(scope="module")
def valid(tmp_path_factory):
    meta, arrays = certgen.build(VEH)
    return meta, arrays


def _write(tmp_path, meta, arrays, name="c.json"):
    return certgen.write(tmp_path / name, arrays, meta)


def _tampered(valid, tmp_path, change):
    meta, arrays = copy.deepcopy(valid[0]), {k: v.copy() for k, v in valid[1].items()}
    change(meta, arrays)
    n_labelled = int(np.sum(arrays["label"] != 0))     # the sample: every labelled cell
    return check_radial_certificate(_write(tmp_path, meta, arrays), sample=n_labelled)


def _plain_map(r, a, k, dt=certgen.DT):
    """k plain Euler steps of the 3-D model (bv.simulate), back to (r, alpha)."""
    poses = np.column_stack([r, np.zeros_like(r), a + np.pi])
    p = bv.simulate(VEH, poses, k * dt, method="euler", dt=dt).poses[:, -1]
    return np.hypot(p[:, 0], p[:, 1]), p[:, 2] - np.arctan2(-p[:, 1], -p[:, 0])


def _wrap(a):
    return np.mod(a + np.pi, 2 * np.pi) - np.pi


def test_arb_map_is_the_euler_rollout():
    rng = np.random.default_rng(1)
    r, a = rng.uniform(0.3, 6.0, 30), rng.uniform(-3.0, 3.0, 30)
    r1, a1 = _plain_map(r, a, 10)
    m = ArbRadialMap(VEH, certgen.DT)
    for i in range(30):
        z = m.iterate([r[i], a[i]], [r[i], a[i]], 10)[-1]
        assert abs(float(z.r.mid()) - r1[i]) < 1e-12
        assert abs(_wrap(float(z.a.mid()) - a1[i])) < 1e-12
        assert z.r.rad() < 1e-12 and z.a.rad() < 1e-12


def test_tiny_boxes_enclose_the_plain_map_and_catch_a_wrong_dt():
    # a broken map (dt 0.0499) escapes tiny boxes' enclosures; the right one never does
    rng = np.random.default_rng(2)
    m = ArbRadialMap(VEH, certgen.DT)
    lo = np.column_stack([rng.uniform(0.3, 4.0, 40), rng.uniform(-3.0, 3.0, 40)])
    hi = lo + 1e-7
    pts = lo + rng.uniform(0.1, 0.9, lo.shape) * 1e-7
    r1, a1 = _plain_map(pts[:, 0], pts[:, 1], 20)
    r2, a2 = _plain_map(pts[:, 0], pts[:, 1], 20, dt=0.0499)
    caught = 0
    for i in range(40):
        z = m.iterate(lo[i], hi[i], 20)[-1]
        da = _wrap(a1[i] - float(z.a.mid()))
        assert z.r.lower() - 1e-13 <= r1[i] <= z.r.upper() + 1e-13
        assert abs(da) <= float(z.a.rad()) + 1e-13
        caught += not (z.r.lower() <= r2[i] <= z.r.upper()
                       and abs(_wrap(a2[i] - float(z.a.mid()))) <= float(z.a.rad()))
    assert caught == 40


def test_atan2_lift_at_the_source_is_the_whole_circle():
    m = ArbRadialMap(VEH, certgen.DT)
    # F(S(0)) = -0.5: near the source the vehicle backs up by dt |v| ~ 0.025 a step, so from r <= 0.05
    # facing away it may land on the source: its heading error is then unknown
    z = m.iterate([0.0, 3.0], [0.05, math.pi], 1)[-1]
    assert float(z.a.upper()) - float(z.a.lower()) >= 2 * math.pi
    z = m.iterate([0.3, 3.0], [0.35, math.pi], 1)[-1]    # farther out it stays near pi
    assert float(z.a.upper()) - float(z.a.lower()) < 1.0


@pytest.mark.slow
def test_valid_certificate_passes(valid, tmp_path):
    meta, arrays = valid
    assert set(np.unique(arrays["label"])) == {0, 1, 2}
    assert np.any((arrays["label"] == 1) & (arrays["rank"] >= 1))
    path = _write(tmp_path, meta, arrays)
    res = check_radial_certificate(path, all_cells=True)
    assert res.passed, str(res)
    assert res.checked == res.cells and res.all_cells
    assert res.target["q_bound"] <= meta["target"]["q"] < 1
    assert res.fractions["recomputed"]["reach"][0] == pytest.approx(meta["fractions"]["reach"], abs=1e-9)
    json.dumps(res.to_dict(), allow_nan=False)
    sampled = check_radial_certificate(path, sample=3, seed=1)
    assert sampled.passed and sum(sampled.checked.values()) >= 3 and not sampled.all_cells
    assert "VALID" in str(sampled)


def _first(arrays, label, rank=None):
    ok = arrays["label"] == label
    if rank is not None:
        ok &= arrays["rank"] == rank
    return int(np.flatnonzero(ok)[0])


def _flip_to_reach(meta, arrays):
    c = _first(arrays, 0)
    arrays["label"][c], arrays["rank"][c], arrays["stays"][c] = 1, 1, True
    meta["_cell"] = c


def _shrink_image(meta, arrays):
    c = _first(arrays, 1, 1)
    mid = 0.5 * (arrays["image_lo"][c] + arrays["image_hi"][c])
    arrays["image_lo"][c] = mid - 0.005 * (arrays["image_hi"][c] - arrays["image_lo"][c])   # 1% of it: false
    arrays["image_hi"][c] = 2 * mid - arrays["image_lo"][c]
    meta["_cell"] = c


def _wrong_rank(meta, arrays):
    c = _first(arrays, 1, 1)
    arrays["rank"][c] = 0
    meta["_cell"] = c


def _wrong_leave_rank(meta, arrays):
    c = _first(arrays, 2)
    arrays["image_lo"][c, 0] = 0.5       # a claim that now meets the domain
    arrays["rank"][c] = 1
    meta["_cell"] = c


def _wrong_dt(meta, arrays):
    meta["dt"] = 0.06


def _smaller_q(meta, arrays):
    meta["target"]["q"] = 0.5


def _q_one(meta, arrays):
    meta["target"]["q"] = 1.0


def _bigger_rho(meta, arrays):
    meta["target"]["rho"] = 10.0


def _fraction(meta, arrays):
    meta["fractions"]["reach"] += 0.01
    meta["fractions"]["unresolved"] -= 0.01


def _drop_a_cell(meta, arrays):
    for key in arrays:
        arrays[key] = arrays[key][1:]


def _tamper(what, change, checks, slow=False):
    """One tamper case (the fast loop keeps the tiling's; the others re-evaluate enclosures in arb)."""
    return pytest.param(what, change, checks, id=what, marks=pytest.mark.slow if slow else ())


TAMPERS = [
    _tamper("label flipped to reach", _flip_to_reach, ("reach", "enclosures"), slow=True),
    _tamper("image shrunk", _shrink_image, ("enclosures",), slow=True),
    _tamper("reach rank lowered", _wrong_rank, ("reach",), slow=True),
    _tamper("leave rank on an image inside D", _wrong_leave_rank, ("leave", "enclosures"), slow=True),
    _tamper("dt changed", _wrong_dt, ("enclosures",), slow=True),
    _tamper("q below the true bound", _smaller_q, ("target",), slow=True),
    _tamper("q = 1", _q_one, ("target",), slow=True),
    _tamper("rho enlarged", _bigger_rho, ("target",), slow=True),
    _tamper("fractions", _fraction, ("fractions",), slow=True),
    _tamper("a cell removed", _drop_a_cell, ("tiling",)),
]


@pytest.mark.parametrize("what, change, checks", TAMPERS)
def test_tampering_is_caught(valid, tmp_path, what, change, checks):
    res = _tampered(valid, tmp_path, change)
    assert not res.passed
    failed = {f["check"] for f in res.failures}
    assert failed & set(checks), (what, res.failures)
    meta = copy.deepcopy(valid[0])
    arrays = {k: v.copy() for k, v in valid[1].items()}
    change(meta, arrays)
    if "_cell" in meta:
        c = meta["_cell"]
        assert any(f["cell"] == c and f"cell {c}" in f["reason"] for f in res.failures), res.failures


def test_modified_arrays_fail_the_hash(valid, tmp_path):
    path = _write(tmp_path, *valid)
    npz = path.with_suffix(".npz")
    with np.load(npz) as z:
        arrays = {k: z[k].copy() for k in z.files}
    arrays["image_hi"][0, 0] += 1.0          # a weaker claim, but not the arrays the JSON names
    np.savez(npz, **arrays)
    res = check_radial_certificate(path, sample=0)
    assert not res.passed and res.checks["arrays_sha256"] is False
    assert "sha256" in res.failures[0]["reason"]


@pytest.mark.parametrize("breakage, fragment", [
    ("no npz", "cannot read the certificate's arrays"),
    ("not json", "not JSON"),
    ("wrong format", "format"),
    ("wrong version", "version"),
    ("missing field", "target"),
    ("pose coordinates", "coordinates"),
    ("missing array", "rank"),
])
def test_malformed_files_are_refused(valid, tmp_path, breakage, fragment):
    meta, arrays = copy.deepcopy(valid[0]), dict(valid[1])
    if breakage == "missing array":
        arrays.pop("rank")
    path = _write(tmp_path, meta, arrays)
    data = json.loads(path.read_text())
    if breakage == "no npz":
        path.with_suffix(".npz").unlink()
    elif breakage == "not json":
        path.write_text("{'format': ")
    elif breakage == "wrong format":
        path.write_text(json.dumps({**data, "format": "something-else"}))
    elif breakage == "wrong version":
        path.write_text(json.dumps({**data, "version": 99}))
    elif breakage == "missing field":
        data.pop("target")
        path.write_text(json.dumps(data))
    elif breakage == "pose coordinates":
        path.write_text(json.dumps({**data, "coordinates": "pose"}))
    with pytest.raises(ValueError, match=fragment):
        check_radial_certificate(path)


def test_compile_arb_rationals_and_pi_are_balls():
    import sympy as sp
    from flint import arb

    x = sp.Symbol("x")
    (v,) = compile_arb([sp.Rational(1, 3) + sp.pi * x], [x])(arb(1))
    assert v.contains(arb(1) / 3 + arb.pi()) and v.rad() < 1e-15
    (w,) = compile_arb([x ** 2 - 1], [x])(arb(0, 1))   # x in [-1, 1]: x**2 is never negative
    assert w.lower() >= -1


# ---------------------------------------------------------------- bvtheory verify-certificate


def _cli(*argv):
    from bvtheory.cli import main

    return main(list(argv))


@pytest.mark.slow
def test_cli_valid_invalid_unreadable(valid, tmp_path, capsys):
    path = _write(tmp_path, *valid)
    assert _cli("verify-certificate", str(path), "--json") == 0
    out = json.loads(capsys.readouterr().out)
    assert out["passed"] is True and out["checked"]["reach"] == out["cells"]["reach"]
    meta = copy.deepcopy(valid[0])
    meta["target"]["q"] = 0.5
    bad = _write(tmp_path, meta, valid[1], "bad.json")
    assert _cli("verify-certificate", str(bad)) == 1
    text = capsys.readouterr().out
    assert text.startswith(f"certificate {bad}: INVALID") and "[target]" in text
    assert _cli("verify-certificate", str(tmp_path / "missing.json")) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert err[-1].startswith("bvtheory: error: cannot read the certificate") and "Traceback" not in "".join(err)


def test_cli_help_has_an_example(capsys):
    with pytest.raises(SystemExit):
        _cli("verify-certificate", "--help")
    out = capsys.readouterr().out
    assert "example:" in out and "bvtheory verify-certificate" in out and "--all" in out


# ---------------------------------------------------------------- the prover's certificates


@pytest.mark.slow
def test_a_prover_certificate_verifies_and_a_tamper_of_it_does_not(tmp_path):
    veh = bv.Vehicle(bv.inverse_square(), bv.linear(s0=3.0))
    proof = bv.prove_basin(veh, resolution=32, refine=())
    path = proof.save(tmp_path / "c.json")
    res = check_radial_certificate(path, sample=40)
    assert res.passed, str(res)
    assert sum(res.checked.values()) >= 40
    data = json.loads(path.read_text())
    data["dt"] = 0.055
    path.write_text(json.dumps(data))
    assert not check_radial_certificate(path, sample=40).passed


@pytest.mark.slow
def test_a_full_check_of_a_prover_certificate_passes(tmp_path):
    """Every cell of an honest certificate verifies (issue 12), the edge cells next to the source
    included: their exact image ends on the invariant line alpha = +-pi, and without the
    prover's padded claims (IMAGE_PAD = 0) the checker rejects 5 of the 10 edge cells with r < 1.5
    (about 90 s of CPU for the 1024 cells)."""
    veh = bv.Vehicle(bv.inverse_square(), bv.linear(s0=3.0), delta=0.2, d=0.05)
    proof = bv.prove_basin(veh, resolution=32, refine=())
    res = check_radial_certificate(proof.save(tmp_path / "c.json"), all_cells=True)
    assert res.passed, str(res)
    assert res.all_cells and res.checked == res.cells and sum(res.checked.values()) == proof.n_cells
    edge = (proof.lo[:, 1] == -math.pi) | (proof.hi[:, 1] > math.pi)
    assert np.count_nonzero(edge & (proof.lo[:, 0] < 1.5)) == 10


@pytest.mark.slow
def test_cli_prove_basin_then_verify(tmp_path, capsys):
    cert, fig = tmp_path / "c.json", tmp_path / "proof.png"
    assert _cli("prove-basin", "--connection", "3 - s", "--resolution", "24", "--certificate", str(cert),
                "--plot", str(fig), "--json") == 0
    captured = capsys.readouterr()
    out = json.loads(captured.out)
    assert out["certificate"] == str(cert) and cert.exists() and cert.with_suffix(".npz").exists()
    assert abs(sum(out["fractions"].values()) - 1) < 1e-12 and fig.exists() and str(fig) in captured.err
    assert _cli("verify-certificate", str(cert), "--sample", "20") == 0
    assert "VALID" in capsys.readouterr().out


def test_cli_prove_basin_refuses_a_bad_resolution(capsys):
    assert _cli("prove-basin", "--resolution", "0") == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert "--resolution" in err[-1] and "n_r >= 1" in err[-1]  # the prover's one rule, named as the option


def test_endpoint_sin_cos_are_sound():
    """The checker's sin/cos of a ball: the hull of the end values and the extrema inside, within
    arb's own enclosure (never wider), with the extremum when the ball holds one."""
    from flint import arb, ctx

    rng = np.random.default_rng(5)
    with ctx.workprec(PRECISION):
        for _ in range(3000):
            a, w = rng.uniform(-20, 20), 10 ** rng.uniform(-12, 0.7)
            x = arb.union(arb(a), arb(a + w))
            ys, yc = _arb._sin(x), _arb._cos(x)
            assert ys.overlaps(x.sin()) and yc.overlaps(x.cos())
            for t in [a, a + w, *rng.uniform(a, a + w, 4)]:
                assert ys.contains(arb(t).sin()) and yc.contains(arb(t).cos()), (a, w, t)
        x = arb.union(arb(math.pi - 1e-4), arb(math.pi))
        assert _arb._cos(x).rad() <= x.cos().rad() and _arb._cos(x).contains(-1)
        assert _arb._sin(arb.union(arb(1.5), arb(1.6))).contains(1)    # the maximum pi/2 inside
