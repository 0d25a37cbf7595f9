"""Version-1 certificates (one claimed image per cell) are still read and checked: genuine ones are
VALID on every cell, forgeries are caught naming the cell, malformed files refused."""

from __future__ import annotations

import hashlib
import json
from pathlib import Path

import numpy as np
import pytest

import bvtheory as bv
from bvtheory.certificates import _format_v2 as F
from bvtheory.certificates import verify_certificate

VEH = bv.Vehicle(bv.inverse_square(), bv.linear(3.0), delta=0.5, d=1.0)
KW = {"resolution": 48, "refine": (), "half_width": 1.5, "r_max": 3.0}


def _save_v1(proof, path: Path) -> Path:
    try:
        return Path(proof.save(path, version=1))
    except TypeError:                      # a prover that writes only version 1
        return Path(proof.save(path))


@pytest.fixture(scope="module")
def v1(tmp_path_factory):
    proof = bv.prove_basin(VEH, **KW)
    return _save_v1(proof, tmp_path_factory.mktemp("v1") / "c.json")


def _load(path):
    meta = json.loads(path.read_text())
    with np.load(path.with_suffix(".npz")) as z:
        return meta, {k: z[k].copy() for k in z.files}


def _write(meta, arrays, out: Path) -> Path:
    np.savez(out.with_suffix(".npz"), **arrays)
    meta = {**meta, "arrays": out.with_suffix(".npz").name,
            "arrays_sha256": hashlib.sha256(out.with_suffix(".npz").read_bytes()).hexdigest()}
    out.write_text(json.dumps(meta))
    return out


def test_a_genuine_version_1_certificate_verifies(v1):
    meta, arrays = _load(v1)
    assert meta["version"] == 1
    res = verify_certificate(v1)
    assert res.verdict == "valid" and res.version == 1, str(res)
    assert res.checked["reach"] == res.cells["reach"] > 0 and res.checked["leave"] == res.cells["leave"] > 0
    assert res.target["q_bound"] <= meta["target"]["q"]


def _first(arrays, label, rank_min=0):
    return int(np.flatnonzero((arrays["label"] == label) & (arrays["rank"] >= rank_min))[0])


def _shrunk(meta, arrays):
    c = _first(arrays, 1)
    mid = 0.5 * (arrays["image_lo"][c] + arrays["image_hi"][c])
    arrays["image_lo"][c] = mid - 0.05 * (arrays["image_hi"][c] - arrays["image_lo"][c])
    arrays["image_hi"][c] = 2 * mid - arrays["image_lo"][c]
    return c, {"steps"}


def _flipped(meta, arrays):
    c = int(np.flatnonzero(arrays["label"] == 0)[0])
    arrays["label"][c], arrays["rank"][c], arrays["stays"][c] = 1, 1, True
    return c, {"reach", "steps"}


def _rank(meta, arrays):
    c = _first(arrays, 1, 2)
    arrays["rank"][c] = 0
    return c, {"reach"}


def _dt(meta, arrays):
    meta["dt"] = 0.051
    return None, {"steps"}


def _fraction(meta, arrays):
    meta["fractions"]["reach"] += 1e-3
    meta["fractions"]["unresolved"] -= 1e-3
    return None, {"fractions"}


def _dropped(meta, arrays):
    for k in arrays:
        arrays[k] = arrays[k][1:]
    return None, {"tiling"}


@pytest.mark.parametrize("change", [_shrunk, _flipped, _rank, _dt, _fraction, _dropped],
                         ids=["image shrunk", "unresolved relabelled", "rank lowered", "dt", "fraction",
                              "cell dropped"])
def test_version_1_forgeries_are_caught(v1, tmp_path, change):
    meta, arrays = _load(v1)
    c, checks = change(meta, arrays)
    res = verify_certificate(_write(meta, arrays, tmp_path / "f.json"))
    assert res.verdict == "invalid", str(res)
    assert {f["check"] for f in res.failures} & checks, res.failures
    if c is not None:
        assert any(f["cell"] == c for f in res.failures), res.failures


def test_version_1_files_are_read_strictly(v1, tmp_path):
    meta, arrays = _load(v1)
    with pytest.raises(F.CertificateError, match="unknown key"):
        verify_certificate(_write({**meta, "padding": "x"}, arrays, tmp_path / "u.json"))
    with pytest.raises(F.CertificateError, match="lacks 'hypotheses'"):
        verify_certificate(_write({k: v for k, v in meta.items() if k != "hypotheses"}, arrays, tmp_path / "h.json"))
    with pytest.raises(F.CertificateError, match=r"`k_max` must lie in \[1, 10000\]"):
        verify_certificate(_write({**meta, "k_max": 10**9}, arrays, tmp_path / "k.json"))
    arrays["k"][0] = 2**30
    res = verify_certificate(_write(meta, arrays, tmp_path / "kk.json"))
    assert any("k must be in 1..k_max" in f["reason"] for f in res.failures)
    meta2, arrays2 = _load(v1)
    arrays2["rank"][int(np.flatnonzero(arrays2["label"] == 0)[0])] = 4
    res = verify_certificate(_write(meta2, arrays2, tmp_path / "r.json"))
    assert any("it is unresolved, so its rank must be -1 (got rank 4)" in f["reason"] for f in res.failures)


def test_changed_arrays_fail_the_digest(v1, tmp_path):
    meta, arrays = _load(v1)
    out = tmp_path / "d.json"
    out.write_text(json.dumps({**meta, "arrays": "d.npz"}))
    arrays["image_hi"][0] += 1.0
    np.savez(tmp_path / "d.npz", **arrays)
    res = verify_certificate(out)
    assert "digests" in {f["check"] for f in res.failures}


def test_a_version_1_sample_says_it_is_a_sample(v1):
    res = verify_certificate(v1, sample=7, seed=3)
    assert res.verdict == "sampled" and not res.passed and "NO FAILURE IN A SAMPLE" in str(res)
