"""The certificate file: a JSON file of claims and an NPZ of cell arrays beside it
(``BasinProof.save`` writes it; docs/proofs.md describes every field). :func:`read_certificate`
reads and validates its structure; the claims are the checkers' business."""

from __future__ import annotations

import hashlib
import json
import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

FORMAT = "bvtheory-basin-certificate"
VERSION = 1
LABELS = {0: "unresolved", 1: "reach", 2: "leave"}
ARRAYS = {"lo": (np.floating, 2), "hi": (np.floating, 2), "k": (np.integer, 1),
           "image_lo": (np.floating, 2), "image_hi": (np.floating, 2), "stays": (np.bool_, 1),
           "label": (np.integer, 1), "rank": (np.integer, 1)}


@dataclass
class Certificate:
    """The parsed certificate (JSON fields and arrays), validated for shape and type."""

    path: Path
    meta: dict
    arrays: dict
    sha256: str

    @property
    def n(self) -> int:
        return int(self.arrays["lo"].shape[0])


def need_field(data: dict, key: str, where: str = "certificate") -> Any:
    if not isinstance(data, dict) or key not in data:
        raise ValueError(f"{where} is missing the field {key!r}")
    return data[key]


def finite_number(v: Any, name: str) -> float:
    if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v):
        raise ValueError(f"certificate field {name!r} must be a finite number, got {v!r}")
    return float(v)


def read_certificate(path: str | Path) -> Certificate:
    """Read and validate the structure of a certificate (JSON + NPZ); claims are not checked here.

    Raises
    ------
    ValueError
        The file cannot be read, is not JSON, is not a basin certificate of a known version, or a
        field or array is missing or malformed (the message names it).
    """
    p = Path(path)
    try:
        text = p.read_text()
    except OSError as exc:
        raise ValueError(f"cannot read the certificate {str(p)!r}: {exc.strerror or exc}") from None
    try:
        meta = json.loads(text)
    except json.JSONDecodeError as exc:
        raise ValueError(f"the certificate {str(p)!r} is not JSON: {exc.msg} at line {exc.lineno}") from None
    if not isinstance(meta, dict) or meta.get("format") != FORMAT:
        got = meta.get("format") if isinstance(meta, dict) else type(meta).__name__
        raise ValueError(f"{str(p)!r} is not a basin certificate: `format` must be {FORMAT!r}, got {got!r}")
    if meta.get("version") != VERSION:
        raise ValueError(f"certificate `version` {meta.get('version')!r} is not supported (this checker reads "
                         f"version {VERSION})")
    for key in ("vehicle", "model", "dt", "coordinates", "periodic", "domain", "target", "start_set",
                "fractions", "arrays", "arrays_sha256"):
        need_field(meta, key)
    if meta["model"] != "two-sensor":
        raise ValueError(f"certificate `model` must be 'two-sensor', got {meta['model']!r}")
    if meta["coordinates"] not in ("r-alpha", "pose"):
        raise ValueError(f"certificate `coordinates` {meta['coordinates']!r} is not supported by this checker "
                         "(it verifies 'r-alpha' certificates of radial stimuli and 'pose' certificates)")
    dim = 2 if meta["coordinates"] == "r-alpha" else 3
    want = [False, True] if dim == 2 else [False, False, True]
    if meta["periodic"] != want:
        raise ValueError(f"certificate `periodic` must be {json.dumps(want)} for coordinates "
                         f"{meta['coordinates']!r}, got {meta['periodic']!r}")
    finite_number(meta["dt"], "dt")
    if not isinstance(meta["arrays"], str) or not meta["arrays"] or "/" in meta["arrays"] or "\\" in meta["arrays"]:
        raise ValueError(f"certificate `arrays` must be a file name beside the JSON, got {meta['arrays']!r}")
    npz = p.parent / meta["arrays"]
    try:
        raw = npz.read_bytes()
    except OSError as exc:
        raise ValueError(f"cannot read the certificate's arrays {str(npz)!r}: {exc.strerror or exc}") from None
    import io

    try:
        with np.load(io.BytesIO(raw), allow_pickle=False) as z:
            arrays = {k: z[k] for k in z.files}
    except Exception as exc:  # noqa: BLE001 - any unreadable archive is one error
        raise ValueError(f"the certificate's arrays {str(npz)!r} are not a readable NPZ: {exc}") from None
    n = None
    for key, (kind, ndim) in ARRAYS.items():
        if key not in arrays:
            raise ValueError(f"the certificate's arrays lack {key!r}")
        a = arrays[key]
        if not np.issubdtype(a.dtype, kind) or a.ndim != ndim or (ndim == 2 and a.shape[1] != dim):
            shape = f"(n, {dim})" if ndim == 2 else "(n,)"
            raise ValueError(f"certificate array {key!r} must be {kind.__name__} of shape {shape}, got {a.dtype} "
                             f"{a.shape}")
        if n is None:
            n = a.shape[0]
        elif a.shape[0] != n:
            raise ValueError(f"certificate array {key!r} has {a.shape[0]} rows, expected {n}")
        if np.issubdtype(a.dtype, np.floating) and not np.all(np.isfinite(a)):
            raise ValueError(f"certificate array {key!r} holds non-finite numbers")
    if not n:
        raise ValueError("the certificate has no cells")
    return Certificate(p, meta, arrays, hashlib.sha256(raw).hexdigest())
