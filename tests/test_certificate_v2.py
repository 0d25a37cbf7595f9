"""The version-2 checker (bvtheory/certificates): genuine certificates verify, each kind of forgery
and damage is caught naming what is wrong, sizes are bounded, a sample says it is a sample, and the
compiled and Python backends agree."""

from __future__ import annotations

import copy
import json
import math
from pathlib import Path

import certgen  # noqa: I001 - the helper beside this file
import numpy as np
import pytest

import bvtheory as bv
from bvtheory.certificates import _format_v2 as F
from bvtheory.certificates._checker_v2 import verify_v2

#: Small proofs with reach and leave cells (r_max 3 around a start square of half-width 1.5).
RADIAL = (bv.Vehicle(bv.inverse_square(), bv.linear(3.0), delta=0.5, d=1.0),
          {"resolution": 48, "refine": (), "half_width": 1.5, "r_max": 3.0})
#: A smaller one (90 reach cells) for the Python backend, which takes milliseconds a step.
TINY = (bv.Vehicle(bv.inverse_square(), bv.linear(3.0), delta=0.2, d=0.1),
        {"resolution": 16, "refine": (), "half_width": 1.5, "r_max": 3.0})
POSE = (bv.Vehicle(bv.inverse_square(), bv.linear(3.0), delta=0.5, d=1.0),
        {"coordinates": "pose", "resolution": (6, 6, 8), "refine": (), "half_width": 2.0, "r_max": 4.0})


@pytest.fixture(scope="module")
def radial(tmp_path_factory):
    path, proof = certgen.prove_v2(RADIAL[0], tmp_path_factory.mktemp("v2") / "radial.json", **RADIAL[1])
    return path


@pytest.fixture(scope="module")
def pose(tmp_path_factory):
    path, proof = certgen.prove_v2(POSE[0], tmp_path_factory.mktemp("v2p") / "pose.json", **POSE[1])
    return path


def load(path: Path) -> tuple[dict, dict]:
    meta = json.loads(path.read_text())
    with np.load(path.with_suffix(".npz")) as z:
        arrays = {k: z[k].copy() for k in z.files}
    return meta, arrays


def rewrite(path: Path, meta: dict, arrays: dict, out: Path) -> Path:
    """Write an edited certificate with its hypotheses regenerated and digests recomputed (a forger
    who knows the format)."""
    body = {k: v for k, v in meta.items() if k not in ("format", "version", "hypotheses", "arrays", "sha256")}
    return F.write_certificate(out, body, arrays)


def raw_write(out: Path, meta: dict, arrays: dict) -> Path:
    """Write the JSON exactly as given (digests recomputed over it), the arrays beside it."""
    meta = dict(meta)
    meta["arrays"] = out.with_suffix(".npz").name
    meta["sha256"] = {"arrays": {k: F.array_digest(v) for k, v in sorted(arrays.items())}}
    meta["sha256"]["json"] = F.body_digest(meta)
    np.savez(out.with_suffix(".npz"), **arrays)
    out.write_text(json.dumps(meta))
    return out


def failed(res) -> set[str]:
    return {f["check"] for f in res.failures}


# ------------------------------------------------------------------------------- genuine


def test_a_genuine_certificate_verifies(radial):
    res = verify_v2(radial)
    assert res.verdict == "valid" and res.passed, str(res)
    meta, arrays = load(radial)
    assert res.cells["reach"] > 0 and res.cells["leave"] > 0
    assert res.checked["reach"] == res.cells["reach"] and res.checked["leave"] == res.cells["leave"]
    assert res.target["q_bound"] <= meta["target"]["q"] < 1
    for k in ("reach", "leave", "unresolved"):
        lo, hi = res.fractions["recomputed"][k]
        assert lo - 1e-9 <= meta["fractions"][k] <= hi + 1e-9
    assert "compiled" in res.backend
    json.dumps(res.to_dict(), allow_nan=False)
    assert "VALID" in str(res)


def test_a_genuine_pose_certificate_verifies(pose):
    res = verify_v2(pose)
    assert res.verdict == "valid", str(res)
    assert res.cells["leave"] > 0


def test_the_python_backend_agrees_with_the_compiled_one(tmp_path):
    radial, _ = certgen.prove_v2(TINY[0], tmp_path / "tiny.json", **TINY[1])
    meta, arrays = load(radial)
    # a forged step: one reach cell's last claim shrunk to its middle tenth
    c = int(np.flatnonzero(arrays["label"] == 1)[0])
    j = int(arrays["step_ptr"][c + 1] - 1)
    mid = 0.5 * (arrays["E_lo"][j] + arrays["E_hi"][j])
    arrays["E_lo"][j] = mid - 0.05 * (arrays["E_hi"][j] - arrays["E_lo"][j])
    arrays["E_hi"][j] = 2 * mid - arrays["E_lo"][j]
    forged = rewrite(radial, meta, arrays, tmp_path / "forged.json")
    for path in (radial, forged):
        a = verify_v2(path, backend="compiled")
        b = verify_v2(path, backend="python")
        assert a.verdict == b.verdict
        assert {(f["check"], f["cell"]) for f in a.failures} == {(f["check"], f["cell"]) for f in b.failures}
    assert any(f["cell"] == c and f["check"] == "steps" for f in a.failures)


# ------------------------------------------------------------------------------- forgeries


def _unresolved_to_reach(meta, arrays):
    """An unresolved cell relabelled reach of rank 0, its one step claimed to land on z*."""
    c = int(np.flatnonzero(arrays["label"] == 0)[0])
    zs = np.array(meta["target"]["z_star"])
    arrays["label"][c], arrays["rank"][c], arrays["k"][c], arrays["stays"][c] = 1, 0, 1, True
    j = int(arrays["step_ptr"][c])
    for name in ("E_lo", "E_hi", "c", "R_lo", "R_hi"):
        arrays[name] = np.insert(arrays[name], j, 0.0, axis=0)
    arrays["A"] = np.insert(arrays["A"], j, np.eye(2), axis=0)
    arrays["mv"] = np.insert(arrays["mv"], j, False)
    arrays["cut"] = np.insert(arrays["cut"], j, False)
    arrays["E_lo"][j], arrays["E_hi"][j], arrays["c"][j] = zs - 1e-6, zs + 1e-6, zs
    arrays["step_ptr"][c + 1:] += 1
    return c


def _moved_image(meta, arrays):
    c = int(np.flatnonzero((arrays["label"] == 1) & (arrays["rank"] >= 1))[0])
    j = int(arrays["step_ptr"][c + 1] - 1)
    shift = 0.5 * (arrays["E_hi"][j, 0] - arrays["E_lo"][j, 0])
    arrays["E_lo"][j, 0] += shift
    arrays["E_hi"][j, 0] += shift
    return c


def _raised_rank_free_k(meta, arrays):
    """k of a cell raised beyond k_max (its step pointers kept)."""
    c = int(np.flatnonzero(arrays["label"] == 1)[0])
    arrays["k"][c] = 2**30
    return c


def _leave_rank_zero_inside(meta, arrays):
    c = int(np.flatnonzero((arrays["label"] == 2) & (arrays["rank"] >= 1))[0])
    arrays["rank"][c] = 0
    return c


def _reach_rank_lowered(meta, arrays):
    c = int(np.flatnonzero((arrays["label"] == 1) & (arrays["rank"] >= 2))[0])
    arrays["rank"][c] = 0
    return c


FORGERIES = [
    ("unresolved relabelled reach at z*", _unresolved_to_reach, {"steps"}),
    ("image moved", _moved_image, {"steps"}),
    ("k raised above k_max", _raised_rank_free_k, {"structure"}),
    ("leave rank 0 with the image inside", _leave_rank_zero_inside, {"leave"}),
    ("reach rank lowered", _reach_rank_lowered, {"reach"}),
]


@pytest.mark.parametrize("what, change, checks", FORGERIES, ids=[f[0] for f in FORGERIES])
def test_forged_cells_are_caught(radial, tmp_path, what, change, checks):
    meta, arrays = load(radial)
    c = change(meta, arrays)
    res = verify_v2(rewrite(radial, meta, arrays, tmp_path / "f.json"))
    assert res.verdict == "invalid", (what, str(res))
    assert failed(res) & checks, (what, res.failures)
    assert any(f["cell"] == c and f"cell {c}" in f["reason"] for f in res.failures), res.failures


def _edit(key: str, value_fn):
    def change(meta: dict) -> None:
        node = meta
        parts = key.split(".")
        for p in parts[:-1]:
            node = node[p]
        node[parts[-1]] = value_fn(node[parts[-1]])
    return change


EDITS = [
    ("dt", _edit("dt", lambda v: v + 1e-3), {"steps"}),
    ("delta", _edit("vehicle.delta", lambda v: v * 1.01), {"steps"}),
    ("q below the bound", _edit("target.q", lambda v: 0.5), {"target"}),
    ("rho enlarged", _edit("target.rho", lambda v: v * 3), {"target"}),
    ("z_star moved", _edit("target.z_star", lambda v: [v[0] + 0.05, v[1]]), {"target", "reach"}),
    ("reach fraction", _edit("fractions.reach", lambda v: v + 1e-6), {"fractions"}),
    ("half_width", _edit("half_width", lambda v: v * 1.01), {"fractions"}),
]


@pytest.mark.parametrize("what, change, checks", EDITS, ids=[e[0] for e in EDITS])
def test_edited_numbers_are_caught(radial, tmp_path, what, change, checks):
    meta, arrays = load(radial)
    change(meta)
    res = verify_v2(rewrite(radial, meta, arrays, tmp_path / "e.json"))
    assert res.verdict == "invalid", (what, str(res))
    assert failed(res) & checks, (what, res.failures)


def test_a_changed_json_or_array_fails_its_digest(radial, tmp_path):
    meta, arrays = load(radial)
    meta["dt"] = meta["dt"]                           # the same body
    out = tmp_path / "d.json"
    out.write_text(json.dumps({**meta, "half_width": meta["half_width"] + 1e-12}))
    (tmp_path / meta["arrays"]).write_bytes(radial.with_suffix(".npz").read_bytes())
    res = verify_v2(out)
    assert "digests" in failed(res) and any("JSON body" in f["reason"] for f in res.failures)
    arrays["label"] = arrays["label"].copy()
    np.savez(tmp_path / meta["arrays"], **arrays | {"rank": arrays["rank"] + 0})
    out.write_text(json.dumps(meta))
    res = verify_v2(out)
    assert res.verdict == "valid"          # the same numbers: the digests are of the arrays, not of the file
    arrays["E_lo"] = arrays["E_lo"] - 1e-3
    np.savez(tmp_path / meta["arrays"], **arrays)
    res = verify_v2(out)
    assert "digests" in failed(res) and any("'E_lo'" in f["reason"] for f in res.failures)


def test_hypotheses_altered_or_removed_are_refused(radial, tmp_path):
    meta, arrays = load(radial)
    altered = copy.deepcopy(meta)
    altered["hypotheses"][0] = altered["hypotheses"][0].replace("Euler", "Runge-Kutta")
    res = verify_v2(raw_write(tmp_path / "h.json", altered, arrays))
    assert "hypotheses" in failed(res) and res.verdict == "invalid"
    fewer = copy.deepcopy(meta)
    fewer["hypotheses"] = fewer["hypotheses"][:-1]
    assert "hypotheses" in failed(verify_v2(raw_write(tmp_path / "h2.json", fewer, arrays)))
    gone = {k: v for k, v in meta.items() if k != "hypotheses"}
    with pytest.raises(F.CertificateError, match="lacks 'hypotheses'"):
        verify_v2(raw_write(tmp_path / "h3.json", gone, arrays))


# ------------------------------------------------------------------------------- refusals and sizes


def test_unknown_keys_and_sizes_are_refused(radial, tmp_path):
    meta, arrays = load(radial)
    with pytest.raises(F.CertificateError, match="unknown key"):
        verify_v2(raw_write(tmp_path / "u.json", {**meta, "padding": "x" * 1000}, arrays))
    with pytest.raises(F.CertificateError, match="unknown key"):
        verify_v2(raw_write(tmp_path / "u2.json", {**meta, "target": {**meta["target"], "extra": 1}}, arrays))
    with pytest.raises(F.CertificateError, match=r"`k_max` must lie in \[1, 10000\]"):
        verify_v2(raw_write(tmp_path / "k.json", {**meta, "k_max": 10**9}, arrays))
    big = tmp_path / "big.json"
    big.write_text(json.dumps({**meta, "padding": "x" * (F.MAX_JSON_BYTES + 10)}))
    with pytest.raises(F.CertificateError, match=r"big.json.*larger than a certificate's JSON may be"):
        verify_v2(big)


def test_a_vehicle_beyond_the_kernel_limit_is_refused_quickly(radial, tmp_path):
    import time

    from bvtheory._resources import ResourceLimitError

    meta, arrays = load(radial)
    meta["vehicle"]["connection"] = bv.RBF(np.linspace(3, -1, 5000), s_max=4.0).to_dict()
    t = time.perf_counter()
    with pytest.raises(ResourceLimitError, match="5000 kernels"):
        verify_v2(rewrite(radial, meta, arrays, tmp_path / "rbf.json"))
    assert time.perf_counter() - t < 60


def test_rank_messages_say_what_is_wrong(radial, tmp_path):
    meta, arrays = load(radial)
    c = int(np.flatnonzero(arrays["label"] == 0)[0])
    arrays["rank"][c] = 3
    res = verify_v2(rewrite(radial, meta, arrays, tmp_path / "r.json"))
    assert any(f"cell {c}: it is unresolved, so its rank must be -1 (got rank 3)" in f["reason"] for f in res.failures)


@pytest.mark.parametrize("content, fragment", [
    (b"\x87" + np.random.default_rng(0).bytes(4095), "not UTF-8 text"),
    (b"[1, 2, 3]", "the JSON is a list"),
    (b'{"format": "something else"}', "is not a basin certificate"),
    (b"{ not json", "not JSON"),
], ids=["random-bytes", "a-list", "another-format", "broken-json"])
def test_unreadable_files_are_refused_naming_them(tmp_path, content, fragment):
    p = tmp_path / "junk.json"
    p.write_bytes(content)
    with pytest.raises(F.CertificateError, match=fragment) as err:
        verify_v2(p)
    assert "junk.json" in str(err.value)


def test_an_arrays_file_that_is_not_an_npz_is_refused(radial, tmp_path):
    meta, _ = load(radial)
    text = tmp_path / "notes.txt"
    text.write_text("hello\n" * 100)
    (tmp_path / meta["arrays"]).symlink_to(text)
    (tmp_path / "s.json").write_text(radial.read_text())
    with pytest.raises(F.CertificateError, match="not a readable NPZ"):
        verify_v2(tmp_path / "s.json")


def test_a_sample_says_it_is_a_sample(radial):
    res = verify_v2(radial, all_cells=False, sample=5, seed=1)
    assert res.verdict == "sampled" and not res.passed
    assert sum(res.checked.values()) == 5
    assert "only 5 of the" in str(res) and "NO FAILURE IN A SAMPLE" in str(res)
    none = verify_v2(radial, all_cells=False, sample=0)
    assert none.verdict == "sampled" and not none.passed


# ------------------------------------------------------------------------------- the leaves


def test_tiling_and_lookup_of_multilevel_leaves():
    from bvtheory.certificates._leaves import Domain, LeafIndex, boxes, check_tiling

    rng = np.random.default_rng(0)
    dom = Domain(np.array([0.0, -math.pi]), np.array([2.0, math.pi]), np.array([3, 4]), 1)
    level = np.zeros(12, np.int64)
    index = np.array([[i, j] for i in range(3) for j in range(4)], np.int64)
    for _ in range(12):                                  # refine random leaves
        c = int(rng.integers(level.size))
        kids = np.array([[2 * index[c, 0] + a, 2 * index[c, 1] + b] for a in (0, 1) for b in (0, 1)])
        index = np.vstack([np.delete(index, c, axis=0), kids])
        level = np.concatenate([np.delete(level, c), np.full(4, level[c] + 1)])
    assert check_tiling(dom, level, index) == ""
    assert "do not tile" in check_tiling(dom, level[1:], index[1:])
    dup = np.vstack([index, index[:1]])
    assert "same box" in check_tiling(dom, np.concatenate([level, level[:1]]), dup)
    lo, hi = boxes(dom, level, index)
    idx = LeafIndex(dom, level, index)
    for _ in range(300):
        c = rng.uniform([-0.2, -8.0], [2.2, 8.0])
        w = rng.uniform(0, [0.8, 3.0])
        qlo, qhi = c - w, c + w
        src, dst = idx.query(qlo[None], qhi[None])
        got = set(dst.tolist())
        # brute force: closed boxes, the angle modulo 2 pi
        want = set()
        for i in range(level.size):
            if qhi[0] < lo[i, 0] or qlo[0] > hi[i, 0]:
                continue
            if qhi[1] - qlo[1] >= 2 * math.pi or any(
                    not (qhi[1] + 2 * math.pi * k < lo[i, 1] or qlo[1] + 2 * math.pi * k > hi[i, 1])
                    for k in (-2, -1, 0, 1, 2)):
                want.add(i)
        assert want <= got, (qlo, qhi, sorted(want - got))
        # and no leaf far from the box (beyond the lookup slack)
        for i in got - want:
            assert (qhi[0] >= lo[i, 0] - 1e-6 and qlo[0] <= hi[i, 0] + 1e-6)
