"""Certificate format version 1 (one claimed image per cell, written by the pose form), read strictly.

The fields are those ``BasinProof.save(..., version=1)`` writes (docs/certificates.md, "Version-1
certificates"): unknown keys are refused, sizes bounded, the NPZ's array shapes read from its
headers before anything is decompressed. Version 1 has a digest of the NPZ file only (no digest of
the JSON), and no per-step claims.
"""

from __future__ import annotations

import hashlib
import io
import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ._format_v2 import (
    K_MAX_CAP,
    MAX_ARRAY_BYTES,
    MAX_CELLS,
    MAX_NPZ_BYTES,
    CertificateError,
    _fail,
    _keys,
    _npz_headers,
    _number,
    read_json,
)

VERSION = 1
KEYS = {"format", "version", "vehicle", "model", "dt", "coordinates", "periodic", "domain", "target", "start_set",
        "fractions", "hypotheses", "arrays", "arrays_sha256"}
OPTIONAL_KEYS = {"resolution", "k_max", "reason"}
TARGET_KEYS = {"trapping-norm-box": ({"kind", "z_star", "T", "T_inv", "rho", "q"},
                                     {"offset", "eigenvalues", "q_proved"}),
               "reduced-trapping-norm-box": ({"kind", "source", "reduced"}, set()),
               "rest-curve-pieces": ({"kind", "s0_lo", "s0_hi", "pieces"}, set())}
ARRAYS = {"lo": "f", "hi": "f", "k": "i", "image_lo": "f", "image_hi": "f", "stays": "b", "label": "i", "rank": "i"}
DIMS = {"r-alpha": 2, "pose": 3}


@dataclass
class CertificateV1:
    path: Path
    meta: dict
    arrays: dict[str, np.ndarray]
    dim: int
    sha256: str

    @property
    def n(self) -> int:
        return int(self.arrays["lo"].shape[0])


def read_v1(path: str | Path, meta: dict | None = None) -> CertificateV1:
    """Read and validate a version-1 certificate's structure (claims are not checked here).

    Raises CertificateError naming the file and the field."""
    p = Path(path)
    meta = read_json(p) if meta is None else meta
    _keys(p, meta, "certificate", KEYS, OPTIONAL_KEYS)
    if meta["version"] != VERSION:
        raise _fail(p, f"certificate `version` {meta['version']!r} is not 1")
    if meta["model"] != "two-sensor":
        raise _fail(p, f"field `model` must be 'two-sensor', got {meta['model']!r}")
    coords = meta["coordinates"]
    if coords not in DIMS:
        raise _fail(p, f"field `coordinates` must be 'r-alpha' or 'pose', got {coords!r}")
    dim = DIMS[coords]
    want = [False, True] if dim == 2 else [False, False, True]
    if meta["periodic"] != want:
        raise _fail(p, f"field `periodic` must be {want} for coordinates {coords!r}, got {meta['periodic']!r}")
    _number(p, meta["dt"], "dt", 0.0, 1.0, open_lo=True)
    if "k_max" in meta:
        _number(p, meta["k_max"], "k_max", 1, K_MAX_CAP, integer=True)
    _keys(p, meta["domain"], "domain", {"lo", "hi"})
    for side in ("lo", "hi"):
        v = meta["domain"][side]
        if not isinstance(v, list) or len(v) != dim:
            raise _fail(p, f"field `domain.{side}` must list {dim} numbers")
        for i, x in enumerate(v):
            _number(p, x, f"domain.{side}[{i}]")
    ss = meta["start_set"]
    _keys(p, ss, "start_set", {"half_width", "heading_spread"}, {"measure_split"} if dim == 3 else set())
    _number(p, ss["half_width"], "start_set.half_width", 0.0, 1e6, open_lo=True)
    _number(p, ss["heading_spread"], "start_set.heading_spread", 0.0, math.pi, open_lo=True)
    if dim == 3:
        _number(p, ss.get("measure_split", 8), "start_set.measure_split", 1, 64, integer=True)
    _keys(p, meta["fractions"], "fractions", {"reach", "leave", "unresolved"})
    for k in ("reach", "leave", "unresolved"):
        _number(p, meta["fractions"][k], f"fractions.{k}", 0.0, 1.0)
    h = meta["hypotheses"]
    if not isinstance(h, list) or not h or not all(isinstance(x, str) and x for x in h):
        raise _fail(p, "field `hypotheses` must be a non-empty list of strings")
    if "resolution" in meta:
        r = meta["resolution"]
        if not isinstance(r, list) or len(r) != dim:
            raise _fail(p, f"field `resolution` must list {dim} cell counts")
        for i, x in enumerate(r):
            _number(p, x, f"resolution[{i}]", 1, 2**16, integer=True)
    t = meta["target"]
    if t is not None:
        if not isinstance(t, dict) or t.get("kind") not in TARGET_KEYS:
            raise _fail(p, f"target `kind` must be one of {sorted(TARGET_KEYS)}, got "
                           f"{t.get('kind') if isinstance(t, dict) else t!r}")
        req, opt = TARGET_KEYS[t["kind"]]
        _keys(p, t, "target", req, opt)
        if t["kind"] == "reduced-trapping-norm-box":
            req, opt = TARGET_KEYS["trapping-norm-box"]
            _keys(p, t["reduced"], "target.reduced", req, opt)
    if not isinstance(meta["arrays"], str) or not meta["arrays"] or "/" in meta["arrays"] or "\\" in meta["arrays"] \
            or meta["arrays"] in (".", ".."):
        raise _fail(p, f"field `arrays` must be a file name beside the JSON, got {meta['arrays']!r}")
    if not isinstance(meta["arrays_sha256"], str):
        raise _fail(p, "field `arrays_sha256` must be a hex string")
    npz = p.parent / meta["arrays"]
    try:
        if not npz.is_file():
            raise CertificateError(f"cannot read the certificate's arrays {str(npz)!r}: "
                                   + ("not a regular file" if npz.exists() else "no such file"))
        if npz.stat().st_size > MAX_NPZ_BYTES:
            raise _fail(npz, f"is larger than the {MAX_NPZ_BYTES // 2**30} GiB a certificate's arrays may take")
        raw = npz.read_bytes()
    except OSError as exc:
        raise CertificateError(f"cannot read the certificate's arrays {str(npz)!r}: {exc.strerror or exc}") from None
    heads = _npz_headers(npz, raw)
    missing = sorted(set(ARRAYS) - set(heads))
    if missing:
        raise _fail(npz, f"lacks the array(s) {', '.join(repr(k) for k in missing)}")
    unknown = sorted(set(heads) - set(ARRAYS))
    if unknown:
        raise _fail(npz, f"holds unknown array(s) {', '.join(repr(k[:40]) for k in unknown[:5])}")
    n = heads["lo"][1][0] if heads["lo"][1] else 0
    if not 1 <= n <= MAX_CELLS:
        raise _fail(npz, f"has {n} cells; a certificate holds 1 to {MAX_CELLS} cells")
    total = 0
    for name, kind in ARRAYS.items():
        dtype, shape = heads[name]
        want_shape = (n, dim) if name in ("lo", "hi", "image_lo", "image_hi") else (n,)
        if dtype.kind != kind or (kind == "f" and dtype.itemsize != 8) or shape != want_shape:
            names = {"i": "integers", "f": "float64", "b": "booleans"}
            raise _fail(npz, f"array {name!r} must be {names[kind]} of shape {want_shape}, got {dtype} {shape}")
        total += int(np.prod(shape)) * dtype.itemsize
    if total > MAX_ARRAY_BYTES:
        raise _fail(npz, "its arrays are larger than a certificate's may be")
    try:
        with np.load(io.BytesIO(raw), allow_pickle=False) as z:
            arrays = {k: z[k] for k in ARRAYS}
    except Exception:  # noqa: BLE001
        raise _fail(npz, "is not a readable NPZ archive of arrays") from None
    for name in ("lo", "hi", "image_lo", "image_hi"):
        if not np.all(np.isfinite(arrays[name])):
            raise _fail(npz, f"array {name!r} holds non-finite numbers")
    return CertificateV1(p, meta, arrays, dim, hashlib.sha256(raw).hexdigest())

