"""Property test of the certificate checker: for randomly drawn vehicles (stimulus, F = s0 - s,
delta, d, resolution, both coordinate forms) every genuine certificate is VALID, and every forgery
of a set of kinds (relabelled cell, moved image, edited number, raised k, removed hypothesis) is
INVALID (or, never here, a verdict that says only a sample was checked)."""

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
from bvtheory.certificates._checker_v2 import verify_v2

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


def forge(kind: str, meta: dict, arrays: dict, rng: np.random.Generator) -> tuple[dict, dict, bool]:
    """Apply one forgery; returns (meta, arrays, keep_hypotheses)."""
    lab = arrays["label"]
    labelled = np.flatnonzero(lab != 0)
    if kind == "relabelled cell":
        c = int(rng.choice(np.flatnonzero(lab == 0)))
        d = arrays["lo"].shape[1]
        t = meta["target"]
        if t is not None and meta["coordinates"] == "r-alpha":
            new_label, z = 1, np.array(t["z_star"], float)           # claimed to land on z*
        else:
            new_label, z = 2, np.array(meta["domain"]["hi"], float) + 5.0   # claimed to jump far outside
        lab[c], arrays["rank"][c], arrays["k"][c], arrays["stays"][c] = new_label, 0, 1, new_label == 1
        j = int(arrays["step_ptr"][c])
        for name in ("E_lo", "E_hi", "c", "R_lo", "R_hi"):
            arrays[name] = np.insert(arrays[name], j, 0.0, axis=0)
        arrays["A"] = np.insert(arrays["A"], j, np.eye(d), axis=0)
        arrays["mv"] = np.insert(arrays["mv"], j, False)
        arrays["cut"] = np.insert(arrays["cut"], j, False)
        arrays["E_lo"][j], arrays["E_hi"][j], arrays["c"][j] = z - 1e-6, z + 1e-6, z
        arrays["step_ptr"][c + 1:] += 1
        return meta, arrays, False
    if kind == "moved image":
        c = int(rng.choice(labelled))
        j = int(arrays["step_ptr"][c + 1] - 1)
        a = int(rng.integers(arrays["E_lo"].shape[1] - 1))               # a position coordinate
        w = arrays["E_hi"][j, a] - arrays["E_lo"][j, a]
        arrays["E_lo"][j, a] += 0.6 * w
        arrays["E_hi"][j, a] += 0.6 * w
        return meta, arrays, False
    if kind == "edited number":
        if labelled.size:
            meta["dt"] = meta["dt"] * (1 + 1e-2)            # every step claim rests on it
        else:
            meta["fractions"]["reach"] += 1e-3             # nothing rests on dt: forge a fraction
            meta["fractions"]["unresolved"] -= 1e-3
        return meta, arrays, False
    if kind == "raised k":
        c = int(rng.choice(labelled))
        arrays["k"][c] = meta["k_max"] + 1
        return meta, arrays, False
    meta["hypotheses"] = meta["hypotheses"][1:]
    return meta, arrays, True


@pytest.mark.slow
@settings(max_examples=10, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(stimulus=st.sampled_from(["inverse-square", "inverse-distance"]), s0=st.floats(2.6, 3.9),
       delta=st.floats(0.1, 0.6), d=st.floats(0.05, 1.0), resolution=st.sampled_from([16, 24, 32]),
       coordinates=st.sampled_from(["r-alpha", "r-alpha", "pose"]), kind=st.sampled_from(KINDS),
       seed=st.integers(0, 2**16))
def test_genuine_certificates_verify_and_forgeries_do_not(stimulus, s0, delta, d, resolution, coordinates, kind, seed):
    S = bv.inverse_square() if stimulus == "inverse-square" else bv.inverse_distance()
    veh = bv.Vehicle(S, bv.linear(s0), delta=delta, d=d)
    if coordinates == "pose":
        kw = {"coordinates": "pose", "resolution": (4, 4, 8), "refine": (), "half_width": 1.5, "r_max": 3.0}
    else:
        kw = {"resolution": resolution, "refine": (), "half_width": 1.5, "r_max": 3.0}
    with tempfile.TemporaryDirectory() as tmp:
        path, proof = certgen.prove_v2(veh, Path(tmp) / "c.json", **kw)
        res = verify_v2(path)
        assert res.verdict == "valid", str(res)
        meta, arrays = _load(path)
        if (kind in ("moved image", "raised k") and not np.any(arrays["label"] != 0)) or \
                (kind == "relabelled cell" and not np.any(arrays["label"] == 0)):
            kind = "edited number"               # no cell of the kind to forge: forge a number instead
        rng = np.random.default_rng(seed)
        meta, arrays, keep = forge(kind, meta, arrays, rng)
        bad = verify_v2(_write(meta, arrays, Path(tmp) / "forged.json", keep))
        assert bad.verdict == "invalid" and not bad.passed, (kind, str(bad))
