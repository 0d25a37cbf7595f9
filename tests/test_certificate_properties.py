"""Property test of the certificate checker: for randomly drawn vehicles (stimulus, F = s0 - s,
delta, d, resolution, both coordinate forms, both format versions) every genuine certificate is
VALID, and every forgery of a set of kinds (relabelled cell, moved image, edited number, raised k,
removed hypothesis) is INVALID (or refused outright; never a sample's verdict: every cell is
checked). The certificates are the prover's own (``BasinProof.save``: version 2 for the (r, alpha)
form, version 1 when asked), or, for version 2 of the pose form (whose prover writes version 1),
from ``tests/certgen.py``."""

from __future__ import annotations

import json
import tempfile
from pathlib import Path

import certgen  # noqa: I001 - the helper beside this file
import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

import bvtheory as bv
from bvtheory.certificates import _format_v2 as F
from bvtheory.certificates import verify_certificate

KINDS = ("relabelled cell", "moved image", "edited number", "raised k", "removed hypothesis")


def _load(path: Path) -> tuple[dict, dict]:
    meta = json.loads(path.read_text())
    with np.load(path.with_suffix(".npz")) as z:
        return meta, {k: z[k].copy() for k in z.files}


def _write(meta: dict, arrays: dict, out: Path, keep_hypotheses: bool = False) -> Path:
    if keep_hypotheses:
        meta = dict(meta)
        meta["arrays"] = out.with_suffix(".npz").name
        meta["sha256"] = {"arrays": {k: F.array_digest(v) for k, v in sorted(arrays.items())}}
        meta["sha256"]["json"] = F.body_digest(meta)
        np.savez(out.with_suffix(".npz"), **arrays)
        out.write_text(json.dumps(meta))
        return out
    body = {k: v for k, v in meta.items() if k not in ("format", "version", "hypotheses", "arrays", "sha256")}
    return F.write_certificate(out, body, arrays)


def _add_step(arrays: dict, c: int, z: np.ndarray) -> None:
    """Give cell c one stored step whose claim is a tiny box at z (version 2)."""
    d = arrays["lo"].shape[1]
    j = int(arrays["step_ptr"][c])
    for name in ("E_lo", "E_hi", "c", "R_lo", "R_hi"):
        arrays[name] = np.insert(arrays[name], j, 0.0, axis=0)
    arrays["A"] = np.insert(arrays["A"], j, np.eye(d), axis=0)
    arrays["mv"] = np.insert(arrays["mv"], j, False)
    arrays["cut"] = np.insert(arrays["cut"], j, False)
    arrays["E_lo"][j], arrays["E_hi"][j], arrays["c"][j] = z - 1e-6, z + 1e-6, z
    arrays["step_ptr"][c + 1:] += 1


def forge(kind: str, meta: dict, arrays: dict, rng: np.random.Generator) -> tuple[dict, dict, bool]:
    """Apply one forgery to a certificate of either version; returns (meta, arrays, raw): raw means
    write the JSON as it is (no regenerated hypotheses)."""
    v2 = meta["version"] == 2
    lab = arrays["label"]
    labelled = np.flatnonzero(lab != 0)
    if kind == "relabelled cell":
        c = int(rng.choice(np.flatnonzero(lab == 0)))
        t = meta["target"]
        if t is not None and meta["coordinates"] == "r-alpha":
            new_label, z = 1, np.array(t["z_star"], float)           # claimed to land on z*
        else:
            new_label, z = 2, np.array(meta["domain"]["hi"], float) + 5.0   # claimed to jump far outside
        lab[c], arrays["rank"][c], arrays["stays"][c] = new_label, 0, new_label == 1
        if v2:
            arrays["k"][c] = 1
            _add_step(arrays, c, z)
        else:
            arrays["k"][c] = 1
            arrays["image_lo"][c], arrays["image_hi"][c] = z - 1e-6, z + 1e-6
        return meta, arrays, False
    if kind == "moved image":
        c = int(rng.choice(labelled))
        a = int(rng.integers(arrays["lo"].shape[1] - 1))                 # a position coordinate
        if v2:
            lo_name, hi_name, j = "E_lo", "E_hi", int(arrays["step_ptr"][c + 1] - 1)
        else:
            lo_name, hi_name, j = "image_lo", "image_hi", c
        w = arrays[hi_name][j, a] - arrays[lo_name][j, a]
        arrays[lo_name][j, a] += 0.6 * w
        arrays[hi_name][j, a] += 0.6 * w
        return meta, arrays, False
    if kind == "edited number":
        # edits that make a claim false for sure (an edit of dt or delta may leave every claim true for the
        # edited map: near the rest circle the vehicle barely moves and the claims have room; the checker
        # then rightly finds the edited certificate valid)
        t = meta["target"]
        t = t.get("reduced", t) if isinstance(t, dict) else None
        if t is not None and "pieces" in t:               # rest-curve pieces: one piece's q
            t = t["pieces"][int(rng.integers(len(t["pieces"])))]
        if t is not None and rng.random() < 0.5:
            t["q"] = 0.5                                  # below the norm of Df at z* (its eigenvalues ~0.9)
        else:
            meta["fractions"]["reach"] += 1e-3
            meta["fractions"]["unresolved"] -= 1e-3
        return meta, arrays, False
    if kind == "raised k":
        c = int(rng.choice(labelled))
        arrays["k"][c] = meta.get("k_max", 40) + 1
        return meta, arrays, False
    if v2:
        meta["hypotheses"] = meta["hypotheses"][1:]       # regenerated and compared: one fewer is refused
    else:
        del meta["hypotheses"]                            # version 1 has no regeneration: the list is required
    return meta, arrays, True


def _write_any(meta: dict, arrays: dict, out: Path, raw: bool) -> Path:
    if meta["version"] == 2:
        return _write(meta, arrays, out, raw)
    import hashlib

    np.savez(out.with_suffix(".npz"), **arrays)
    meta = {**meta, "arrays": out.with_suffix(".npz").name,
            "arrays_sha256": hashlib.sha256(out.with_suffix(".npz").read_bytes()).hexdigest()}
    out.write_text(json.dumps(meta))
    return out


def certify(veh: bv.Vehicle, path: Path, kw: dict, version: int) -> Path:
    """The prover's certificate (as it writes it), or version 2 of the pose form from tests/certgen.py."""
    if version == 2:
        proof = bv.prove_basin(veh, **kw)
        p = Path(proof.save(path))
        if json.loads(p.read_text())["version"] == 2:
            return p
        return certgen.prove_v2(veh, path.with_name("v2.json"), **kw)[0]
    proof = bv.prove_basin(veh, **kw)
    if getattr(proof, "escape", None) is not None:  # version 1 cannot state an escape region: prove without
        from bvtheory.proofs import _radial

        saved, _radial.ESCAPE = _radial.ESCAPE, False
        try:
            proof = bv.prove_basin(veh, **kw)
        finally:
            _radial.ESCAPE = saved
    try:
        return Path(proof.save(path, version=1))
    except TypeError:
        return Path(proof.save(path))


def _genuine_valid_forgery_invalid(veh: bv.Vehicle, kw: dict, version: int, kind: str, seed: int) -> None:
    """The certificate of ``veh``'s proof (``kw``, format ``version``) verifies VALID, and a forgery
    of it of ``kind`` is INVALID (or, a version-1 certificate without its hypotheses, refused)."""
    with tempfile.TemporaryDirectory() as tmp:
        path = certify(veh, Path(tmp) / "c.json", kw, version)
        res = verify_certificate(path)
        assert res.verdict == "valid", str(res)
        meta, arrays = _load(path)
        if (kind in ("moved image", "raised k") and not np.any(arrays["label"] != 0)) or \
                (kind == "relabelled cell" and not np.any(arrays["label"] == 0)):
            kind = "edited number"               # no cell of the kind to forge: forge a number instead
        rng = np.random.default_rng(seed)
        meta, arrays, raw = forge(kind, meta, arrays, rng)
        forged = _write_any(meta, arrays, Path(tmp) / "forged.json", raw)
        try:
            bad = verify_certificate(forged)
        except F.CertificateError:
            assert kind == "removed hypothesis" and meta["version"] == 1   # refused outright
            return
        assert bad.verdict == "invalid" and not bad.passed, (kind, str(bad))


@pytest.mark.slow
@settings(max_examples=12, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(stimulus=st.sampled_from(["inverse-square", "inverse-distance"]), s0=st.floats(2.6, 3.9),
       delta=st.floats(0.1, 0.6), d=st.floats(0.05, 1.0), resolution=st.sampled_from([16, 24, 32]),
       coordinates=st.sampled_from(["r-alpha", "r-alpha", "pose"]), version=st.sampled_from([1, 2]),
       kind=st.sampled_from(KINDS), seed=st.integers(0, 2**16))
def test_genuine_certificates_verify_and_forgeries_do_not(stimulus, s0, delta, d, resolution, coordinates, version,
                                                          kind, seed):
    S = bv.inverse_square() if stimulus == "inverse-square" else bv.inverse_distance()
    veh = bv.Vehicle(S, bv.linear(s0), delta=delta, d=d)
    if coordinates == "pose":
        kw = {"coordinates": "pose", "resolution": (4, 4, 8), "refine": (), "half_width": 1.5, "r_max": 3.0}
    else:
        kw = {"resolution": resolution, "refine": (), "half_width": 1.5, "r_max": 3.0}
    _genuine_valid_forgery_invalid(veh, kw, version, kind, seed)


def _ellipse(aspect: float, source: tuple[float, float]) -> bv.Stimulus:
    """g0 / (1 + eta ((x - x_s)^2 + aspect (y - y_s)^2)) with the paper's g0 and eta: a rest curve."""
    xs, ys = source
    return bv.Stimulus.from_expr(f"4/(1 + 0.25*((x - {xs!r})**2 + {aspect!r}*(y - {ys!r})**2))", source=source)


@pytest.mark.slow
@settings(max_examples=8, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(case=st.sampled_from(["wiring", "wiring", "elliptic"]), name=st.sampled_from(["2a", "2b", "3a", "3b"]),
       k=st.floats(0.5, 2.0), c=st.floats(1.8, 3.5), aspect=st.floats(0.4, 0.9), xs=st.floats(-0.5, 0.5),
       delta=st.floats(0.1, 0.6), d=st.floats(0.05, 1.0), resolution=st.sampled_from([16, 24, 32]),
       kind=st.sampled_from(KINDS), seed=st.integers(0, 2**16))
def test_genuine_wiring_and_elliptic_pose_certificates_verify_and_forgeries_do_not(case, name, k, c, aspect, xs,
                                                                                  delta, d, resolution, kind, seed):
    """Braitenberg's wirings (policies of both readings, (r, alpha) certificates with their escape
    bands) and a linear F on an elliptic stimulus (pose certificates with rest-curve pieces). The
    wheels stop at c >= 1.8: the rest circle of 2a and 2b (r* <= 2.2) lies inside r_max = 3."""
    if case == "wiring":
        veh = bv.Vehicle(bv.inverse_square(), bv.wiring(name, k=k, c=c), delta=delta, d=d)
        kw: dict = {"resolution": resolution, "refine": (), "half_width": 1.5, "r_max": 3.0}
        version = 2
    else:
        veh = bv.Vehicle(_ellipse(aspect, (xs, -0.1)), bv.linear(s0=c), delta=delta, d=d)
        kw = {"coordinates": "pose", "resolution": (4, 4, 8), "refine": (), "half_width": 1.5, "r_max": 3.0}
        version = 1
    _genuine_valid_forgery_invalid(veh, kw, version, kind, seed)
