"""Certificate format version 2: the fields, the arrays, the limits, the hashes, the hypotheses.

A version-2 certificate is a JSON file and an NPZ file beside it (``docs/certificates.md``). This
module is the one definition of the format: what keys and arrays exist and what they must hold
(:data:`KEYS`, :data:`ARRAYS`), the size limits (:data:`MAX_CELLS`, :data:`MAX_STEPS`,
:data:`K_MAX_CAP`, ...), the digests (:func:`array_digest`, :func:`body_digest`), the hypotheses
a certificate states (:func:`hypotheses`, regenerated from its other fields), the writer
(:func:`write_certificate`) and the reader (:func:`read_certificate`), which checks the file's
structure and refuses anything malformed with one line naming the file and the field. Whether the
claims hold is the checker's business (:mod:`bvtheory.certificates._checker_v2`).

The digests detect accidental damage (a truncated copy, a flipped bit); they are not a signature:
anyone can recompute them after an edit, which is why the checker re-derives every claim.
"""

from __future__ import annotations

import hashlib
import io
import json
import math
import os
import zipfile
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

FORMAT = "bvtheory-basin-certificate"
VERSION = 2
#: Largest JSON file read (bytes): a vehicle of the largest allowed network fits many times over.
MAX_JSON_BYTES = 8 * 2**20
#: Largest NPZ file read (bytes), and the largest total size of its arrays once loaded.
MAX_NPZ_BYTES = 4 * 2**30
MAX_ARRAY_BYTES = 6 * 2**30
#: Most leaves (cells) and most stored steps (sum of k over the cells).
MAX_CELLS = 2**22
MAX_STEPS = 2**25
#: Largest k_max: the most Euler steps one graph edge may span (1e4 steps = 500 time units at the
#: paper's dt = 0.05); k of every cell is at most k_max.
K_MAX_CAP = 10_000
#: Largest refinement level of a leaf and largest base grid per axis.
MAX_LEVEL = 30
MAX_BASE = 2**16
#: The labels.
UNRESOLVED, REACH, LEAVE = 0, 1, 2
LABELS = {UNRESOLVED: "unresolved", REACH: "reach", LEAVE: "leave"}

#: JSON keys: required, and optional.
KEYS = {"format", "version", "vehicle", "model", "coordinates", "domain", "periodic", "base", "dt", "k_max",
        "half_width", "heading_spread", "r_max", "pads", "target", "fractions", "hypotheses", "arrays",
        "sha256"}
OPTIONAL_KEYS = {"reason", "measure_split", "escape"}
#: Keys of the optional escape region (r, alpha certificates).
ESCAPE_KEYS = {"kind", "r_in", "a_min", "gain"}
#: Optional key of the escape region: the band's centre, 0 or pi (pi when absent).
ESCAPE_OPTIONAL = {"centre"}


def band_text(centre: float, a_min: float) -> str:
    """The escape region's heading band about ``centre`` in words: "[a_min, 2 pi - a_min]" (pi) or
    "[a_min - pi, pi - a_min]" (0)."""
    if centre == 0.0:
        return f"[{a_min!r} - pi, pi - {a_min!r}]"
    return f"[{a_min!r}, 2 pi - {a_min!r}]"
#: Target kinds and their keys (required, optional).
TARGET_KEYS: dict[str, tuple[set[str], set[str]]] = {
    "trapping-norm-box": ({"kind", "z_star", "T", "T_inv", "rho", "q", "offset", "cover"},
                          {"eigenvalues", "q_proved"}),
    "lyapunov-ellipse": ({"kind", "z_star", "P", "L", "level", "q", "offset", "cover"}, {"eigenvalues", "q_proved"}),
    "k-step-trapping-norm-box": ({"kind", "steps", "rho", "q", "offset", "cover", "inner"}, {"q_proved"}),
    "reduced-trapping-norm-box": ({"kind", "source", "reduced"}, set()),
    "rest-curve-pieces": ({"kind", "s0_lo", "s0_hi", "pieces"}, set()),
}
#: Arrays: name -> (dtype kind, shape with n = cells, m = steps, d = dimension).
ARRAYS: dict[str, tuple[str, tuple[str, ...]]] = {
    "level": ("i", ("n",)), "index": ("i", ("n", "d")), "lo": ("f", ("n", "d")), "hi": ("f", ("n", "d")),
    "label": ("i", ("n",)), "rank": ("i", ("n",)), "k": ("i", ("n",)), "stays": ("b", ("n",)),
    "step_ptr": ("i", ("n+1",)),
    "E_lo": ("f", ("m", "d")), "E_hi": ("f", ("m", "d")), "c": ("f", ("m", "d")), "A": ("f", ("m", "d", "d")),
    "R_lo": ("f", ("m", "d")), "R_hi": ("f", ("m", "d")), "mv": ("b", ("m",)), "cut": ("b", ("m",)),
}
DIMS = {"r-alpha": 2, "pose": 3}
PERIODIC = {"r-alpha": [False, True], "pose": [False, False, True]}


class CertificateError(ValueError):
    """The file is not a readable certificate (the message names the file and what is wrong)."""


# =============================================================================== digests


def array_digest(a: np.ndarray) -> str:
    """sha256 of an array: its dtype string, its shape and its C-order bytes."""
    a = np.ascontiguousarray(a)
    h = hashlib.sha256()
    h.update(f"{a.dtype.str}{list(a.shape)}".encode())
    h.update(a.tobytes())
    return h.hexdigest()


def canonical_body(meta: Mapping[str, Any]) -> bytes:
    """The JSON body without ``sha256``, with sorted keys and no spaces: the bytes hashed."""
    body = {k: v for k, v in meta.items() if k != "sha256"}
    return json.dumps(body, sort_keys=True, separators=(",", ":"), allow_nan=False).encode()


def body_digest(meta: Mapping[str, Any]) -> str:
    return hashlib.sha256(canonical_body(meta)).hexdigest()


# =============================================================================== hypotheses


def connection_hypotheses(connection: Any) -> list[str]:
    """What a proof takes F to be when F is a table or a network (nothing for an expression)."""
    kind = connection.get("type") if isinstance(connection, Mapping) else None
    if kind == "table":
        return ["F: the exact real interpolant of the table's samples (kind 'linear': piecewise linear; 'pchip': the "
                "cubic Hermite interpolant of the values and of scipy's PCHIP slopes at the samples), undefined "
                "outside the samples' range; the simulation's rounded piece coefficients differ from it by "
                "round-off. Enclosed piece by piece by interval Horner's rule on the exact coefficients."]
    if kind == "mlp":
        return ["F: the network of the given weights in exact real arithmetic; F, F', F'' enclosed by interval "
                "bound propagation through the layers (dot products' rounding by Higham's gamma_n, activations "
                "widened by a relative 2^-50 as measured accuracy of NumPy's tanh, exp and log1p)."]
    if kind == "network":
        return ["Policy: the network program's operations in exact real arithmetic with its float64 weights; the "
                "wheel speeds, their gradient and Hessian in the readings enclosed by interval bound propagation "
                "(dot products' rounding by Higham's gamma_n, activations widened by a relative 2^-50 as measured "
                "accuracy of NumPy's tanh, exp and log1p; on the compiled engine tanh is bvtheory/elementary.h's "
                "bv_tanh widened by a relative 2^-44, its measured accuracy being 1.33 ulp)."]
    return []


#: The JSON ``"type"`` of the policies of both readings (a vehicle's controller that is not F(s)).
POLICY_KINDS = ("wiring", "policy-expr", "network")


def is_policy(connection: Any) -> bool:
    """Whether a vehicle's controller dict is a policy of both readings."""
    return isinstance(connection, Mapping) and connection.get("type") in POLICY_KINDS


def hypotheses(meta: Mapping[str, Any]) -> list[str]:
    """What a certificate proves and assumes, from its other fields (the checker regenerates the
    list and refuses a certificate whose list differs)."""
    dt, r_max = meta["dt"], meta["r_max"]
    coords = meta["coordinates"]
    h = [f"Model: the two-sensor model (eqs. 2-3) of the certificate's vehicle, advanced by the explicit Euler "
         f"method with dt = {dt!r}, in exact real arithmetic with the float64 values of every parameter; proved "
         "for this map, not for the floating-point simulation (which rounds) nor for the continuous-time flow."]
    if coords == "r-alpha":
        h.append("Radial stimulus: the Euler step depends on the pose only through r (the distance of the sensor "
                 "midpoint from the source) and alpha (the heading error, 0 facing the source); the stimulus's "
                 "radial symmetry is checked numerically (Stimulus.radial_profile).")
        h.append(f"Domain D = [0, {r_max!r}] x [-pi, pi) in (r, alpha), alpha periodic; 'leave' means "
                 f"r > {r_max!r}.")
    else:
        h.append(f"Domain D = the square of half-width {r_max!r} around the source times [-pi, pi) in "
                 f"(x, y, theta), theta periodic; 'leave' means leaving the square (so r > {r_max!r}).")
    h.append(f"Cells: the leaves of a dyadic refinement of a {' x '.join(str(b) for b in meta['base'])} grid of D. "
             "reach: every orbit from the cell enters the target without leaving D; leave: every orbit from the "
             f"cell leaves D; each graph edge spans k <= {meta['k_max']!r} Euler steps, each step claimed "
             "separately (angles modulo 2 pi).")
    vehicle = meta.get("vehicle")
    h += connection_hypotheses(vehicle.get("connection") if isinstance(vehicle, Mapping) else None)
    t = meta.get("target")
    if t is None:
        h.append("No target: nothing is claimed to reach; only 'leave' is proved.")
    elif t.get("kind") == "trapping-norm-box":
        h.append(f"Target N = {{z : |T_inv (z - z*)|_inf <= rho}}, z* = {list(t['z_star'])!r}, rho = {t['rho']!r}: "
                 f"sup over N of ||T_inv Df T||_inf <= q = {t['q']!r} < 1 (bounded on the certificate's cover of "
                 "N's bounding box) and |T_inv (f(z*) - z*)|_inf <= (1 - q) rho, so f(N) lies in N and f "
                 "contracts N to one fixed point, "
                 + ("a fixed point of the policy's reduced map (a rest pose or a circle about the source)."
                    if is_policy(vehicle.get("connection") if isinstance(vehicle, Mapping) else None)
                    else "the rest pose facing the source."))
    elif t.get("kind") == "k-step-trapping-norm-box":
        i = t["inner"]
        h.append(f"Target N = {{z : |T_inv (z - z*)|_inf <= rho}}, z* = {list(i['z_star'])!r}, rho = {t['rho']!r}, "
                 f"k = {t['steps']!r}: with G = f^k, sup over N of ||T_inv DG T||_inf <= q = {t['q']!r} < 1 (DG a "
                 "product of interval Jacobians over enclosures of f^i on the certificate's cover of N's bounding "
                 "box), |T_inv (G(z*) - z*)|_inf <= (1 - q) rho and f^i(N) inside D for i < k, so G(N) lies in N "
                 "and G contracts N to one fixed point; inside N the one-step box N_1 of radius "
                 f"{i['rho']!r} (q = {i['q']!r} < 1, |T_inv (f(z*) - z*)|_inf <= (1 - q) rho) holds f's fixed "
                 "point, which is therefore G's: every orbit from N stays in D and converges to the rest pose "
                 "facing the source.")
    elif t.get("kind") == "lyapunov-ellipse":
        h.append(f"Target N = {{z : |L^T (z - z*)|_2^2 <= level}}, z* = {list(t['z_star'])!r}, "
                 f"level = {t['level']!r}: sup over N of ||L^T Df L^-T||_2 <= q = {t['q']!r} < 1 (bounded on the "
                 "certificate's cover of N's bounding box) and |L^T (f(z*) - z*)|_2 <= (1 - q) sqrt(level), so "
                 "f(N) lies in N and f contracts N to one fixed point.")
    elif t.get("kind") == "reduced-trapping-norm-box":
        r = t["reduced"]
        h.append(f"Target (radial stimulus): the poses whose (r, alpha) lies in N = {{|T_inv (z - z*)|_inf <= rho}}, "
                 f"z* = {list(r['z_star'])!r}, rho = {r['rho']!r}, a trapping box of the (r, alpha) map with "
                 f"q = {r['q']!r} < 1; the pose map reduces exactly to it.")
    elif t.get("kind") == "rest-curve-pieces":
        h.append(f"Target: {len(t['pieces'])} pieces along the stable rest curve F(S) = 0 (s0 in "
                 f"[{t['s0_lo']!r}, {t['s0_hi']!r}]), each proved trapping and contracting: an orbit entering one "
                 "stays near it and converges to a rest pose.")
    else:
        h.append(f"Target: {t.get('kind')!r}, as docs/certificates.md states it.")
    e = meta.get("escape")
    if isinstance(e, Mapping):
        band = band_text(float(e.get("centre", math.pi)), e["a_min"])
        h.append(f"Escape region E = {{r >= {e['r_in']!r}, alpha in {band} "
                 f"mod 2 pi}}: on E n D, r' - r >= {e['gain']!r} > 0 and alpha' stays in that band (mean-value form of "
                 "f(z) - z on a cover of E n D), so f maps E n D into E and every orbit entering E goes beyond "
                 "r_max; a leave cell of rank 0 has its image in E or a step claim entirely outside D.")
    h.append(f"Start set: positions uniform in the square of half-width {meta['half_width']!r} around the source, "
             f"headings uniform within {meta['heading_spread']!r} of the source direction; the fractions are "
             "its measures of the reach, leave and unresolved cells"
             + (" (lower bounds for reach and leave)." if coords == "pose" else "."))
    return h


# =============================================================================== writing


def write_certificate(path: str | Path, meta: Mapping[str, Any], arrays: Mapping[str, np.ndarray]) -> Path:
    """Write ``path`` (JSON) and its arrays ``path`` with suffix ``.npz`` (written first; both
    atomically). ``meta`` holds every JSON key but ``format``, ``version``, ``hypotheses``,
    ``arrays`` and ``sha256``, which are filled in here."""
    from bvtheory.files import atomic_write_text

    p = Path(path)
    npz = p.with_suffix(".npz")
    if npz == p:
        raise ValueError(f"`path` must not end in .npz (the arrays go to {npz.name}), got {str(p)!r}")
    data = dict(meta)
    data.update({"format": FORMAT, "version": VERSION})
    data["hypotheses"] = hypotheses(data)
    data["arrays"] = npz.name
    arrs = {k: np.ascontiguousarray(v) for k, v in arrays.items()}
    data["sha256"] = {"arrays": {k: array_digest(v) for k, v in sorted(arrs.items())}}
    data["sha256"]["json"] = body_digest(data)
    buf = io.BytesIO()
    np.savez_compressed(buf, **arrs)  # type: ignore[arg-type]
    npz.parent.mkdir(parents=True, exist_ok=True)
    tmp = npz.with_name(f".{npz.name}.{os.getpid()}.tmp")
    tmp.write_bytes(buf.getvalue())
    os.replace(tmp, npz)
    atomic_write_text(p, json.dumps(data, indent=1, allow_nan=False) + "\n")
    return p


# =============================================================================== reading


@dataclass
class Certificate:
    """A structurally valid version-2 certificate: its JSON fields and arrays, its dimension and
    the digests as recomputed (``digests_ok``; the mismatches in ``digest_errors``)."""

    path: Path
    meta: dict
    arrays: dict[str, np.ndarray]
    dim: int
    digest_errors: list[str]

    @property
    def n(self) -> int:
        return int(self.arrays["level"].shape[0])

    @property
    def m(self) -> int:
        return int(self.arrays["E_lo"].shape[0])


def _fail(p: Path, what: str) -> CertificateError:
    return CertificateError(f"{str(p)!r}: {what}")


def read_json(p: Path) -> dict:
    """The JSON object of a certificate file (any version), or CertificateError naming the file."""
    try:
        if p.is_dir():
            raise _fail(p, "is a directory, not a certificate")
        size = p.stat().st_size
    except OSError as exc:
        raise CertificateError(f"cannot read the certificate {str(p)!r}: {exc.strerror or exc}") from None
    if size > MAX_JSON_BYTES:
        raise _fail(p, f"is {size / 2**20:.1f} MiB, larger than a certificate's JSON may be ({MAX_JSON_BYTES // 2**20} "
                       "MiB): not a certificate")
    try:
        raw = p.read_bytes()
    except OSError as exc:
        raise CertificateError(f"cannot read the certificate {str(p)!r}: {exc.strerror or exc}") from None
    try:
        text = raw.decode("utf-8")
    except UnicodeDecodeError:
        raise _fail(p, "is not a certificate: it is not UTF-8 text (a certificate is a JSON file)") from None
    try:
        meta = json.loads(text)
    except json.JSONDecodeError as exc:
        raise _fail(p, f"is not a certificate: not JSON ({exc.msg} at line {exc.lineno})") from None
    if not isinstance(meta, dict):
        raise _fail(p, f"is not a certificate: the JSON is a {type(meta).__name__}, not an object")
    if meta.get("format") != FORMAT:
        raise _fail(p, f"is not a basin certificate: `format` must be {FORMAT!r}, got {meta.get('format')!r}")
    return meta


def _number(p: Path, v: Any, name: str, lo: float = -math.inf, hi: float = math.inf, *, open_lo: bool = False,
            integer: bool = False) -> float:
    if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v):
        raise _fail(p, f"field `{name}` must be a finite number, got {v!r}")
    if integer and not (isinstance(v, int) or float(v).is_integer()):
        raise _fail(p, f"field `{name}` must be an integer, got {v!r}")
    if v < lo or v > hi or (open_lo and v == lo):
        rng = f"{'(' if open_lo else '['}{lo:g}, {hi:g}]"
        raise _fail(p, f"field `{name}` must lie in {rng}, got {v!r}")
    return float(v)


def _vector(p: Path, v: Any, name: str, n: int) -> list[float]:
    if not isinstance(v, list) or len(v) != n:
        raise _fail(p, f"field `{name}` must be a list of {n} numbers, got {str(v)[:60]}")
    return [_number(p, x, f"{name}[{i}]") for i, x in enumerate(v)]


def _matrix(p: Path, v: Any, name: str, n: int) -> np.ndarray:
    if not isinstance(v, list) or len(v) != n:
        raise _fail(p, f"field `{name}` must be a {n} x {n} matrix (a list of rows), got {str(v)[:60]}")
    return np.array([_vector(p, row, f"{name}[{i}]", n) for i, row in enumerate(v)])


def _keys(p: Path, d: Any, name: str, required: set[str], optional: set[str] | frozenset[str] = frozenset()) -> None:
    if not isinstance(d, dict):
        raise _fail(p, f"field `{name}` must be an object, got {type(d).__name__}")
    missing = sorted(required - set(d))
    if missing:
        raise _fail(p, f"field `{name}` lacks {', '.join(repr(k) for k in missing)}")
    unknown = sorted(set(d) - required - set(optional))
    if unknown:
        shown = ", ".join(repr(k[:40]) for k in unknown[:5])
        raise _fail(p, f"field `{name}` has unknown key(s) {shown}: a certificate holds only the keys of its format "
                       "(docs/certificates.md)")


def check_meta(p: Path, meta: dict) -> int:
    """Validate the version-2 JSON fields' structure and ranges; returns the dimension."""
    _keys(p, meta, "certificate", KEYS, OPTIONAL_KEYS)
    if meta["version"] != VERSION:
        raise _fail(p, f"certificate `version` {meta['version']!r} is not {VERSION}")
    if meta["model"] != "two-sensor":
        raise _fail(p, f"field `model` must be 'two-sensor', got {meta['model']!r}")
    coords = meta["coordinates"]
    if coords not in DIMS:
        raise _fail(p, f"field `coordinates` must be 'r-alpha' or 'pose', got {coords!r}")
    dim = DIMS[coords]
    if meta["periodic"] != PERIODIC[coords]:
        raise _fail(p, f"field `periodic` must be {PERIODIC[coords]} for coordinates {coords!r}, "
                       f"got {meta['periodic']!r}")
    _keys(p, meta["domain"], "domain", {"lo", "hi"})
    _vector(p, meta["domain"]["lo"], "domain.lo", dim)
    _vector(p, meta["domain"]["hi"], "domain.hi", dim)
    base = meta["base"]
    if not isinstance(base, list) or len(base) != dim:
        raise _fail(p, f"field `base` must list {dim} cell counts, got {str(base)[:60]}")
    for i, b in enumerate(base):
        _number(p, b, f"base[{i}]", 1, MAX_BASE, integer=True)
    _number(p, meta["dt"], "dt", 0.0, 1.0, open_lo=True)
    _number(p, meta["k_max"], "k_max", 1, K_MAX_CAP, integer=True)
    _number(p, meta["half_width"], "half_width", 0.0, 1e6, open_lo=True)
    _number(p, meta["heading_spread"], "heading_spread", 0.0, math.pi, open_lo=True)
    _number(p, meta["r_max"], "r_max", 0.0, 1e6, open_lo=True)
    _keys(p, meta["pads"], "pads", {"E", "R"})
    for k in ("E", "R"):
        _number(p, meta["pads"][k], f"pads.{k}", 0.0, 1.0)
    _keys(p, meta["fractions"], "fractions", {"reach", "leave", "unresolved"})
    for k in ("reach", "leave", "unresolved"):
        _number(p, meta["fractions"][k], f"fractions.{k}", 0.0, 1.0)
    if not isinstance(meta["hypotheses"], list) or not all(isinstance(h, str) for h in meta["hypotheses"]):
        raise _fail(p, "field `hypotheses` must be a list of strings")
    if "reason" in meta and not isinstance(meta["reason"], str):
        raise _fail(p, "field `reason` must be a string")
    if coords == "pose":
        if "measure_split" not in meta:
            raise _fail(p, "a pose certificate needs the field `measure_split`")
        _number(p, meta["measure_split"], "measure_split", 1, 64, integer=True)
    elif "measure_split" in meta:
        raise _fail(p, "field `measure_split` belongs to pose certificates only")
    t = meta["target"]
    if t is not None:
        if not isinstance(t, dict) or t.get("kind") not in TARGET_KEYS:
            got = t.get("kind") if isinstance(t, dict) else t
            raise _fail(p, f"target `kind` must be one of {sorted(TARGET_KEYS)}, got {got!r}")
        req, opt = TARGET_KEYS[t["kind"]]
        _keys(p, t, "target", req, opt)
        if t["kind"] == "k-step-trapping-norm-box":
            inner = t["inner"]
            if not isinstance(inner, dict) or inner.get("kind") != "trapping-norm-box":
                raise _fail(p, "a k-step target's `inner` must be a 'trapping-norm-box' target")
            _keys(p, inner, "target.inner", *TARGET_KEYS["trapping-norm-box"])
    e = meta.get("escape")
    if e is not None:
        if coords != "r-alpha":
            raise _fail(p, "field `escape` belongs to (r, alpha) certificates only")
        if not isinstance(e, dict) or e.get("kind") != "escape-band":
            raise _fail(p, "field `escape` must be an 'escape-band' region")
        _keys(p, e, "escape", ESCAPE_KEYS, ESCAPE_OPTIONAL)
        _number(p, e["r_in"], "escape.r_in", 0.0, float(meta["r_max"]), open_lo=True)
        _number(p, e["a_min"], "escape.a_min", 0.0, math.pi, open_lo=True)
        _number(p, e["gain"], "escape.gain", 0.0, float(meta["r_max"]), open_lo=True)
        if "centre" in e:
            _number(p, e["centre"], "escape.centre", 0.0, 2 * math.pi)
    if not isinstance(meta["arrays"], str) or not meta["arrays"] or "/" in meta["arrays"] or "\\" in meta["arrays"] \
            or meta["arrays"] in (".", ".."):
        raise _fail(p, f"field `arrays` must be a file name beside the JSON, got {meta['arrays']!r}")
    sha = meta["sha256"]
    _keys(p, sha, "sha256", {"json", "arrays"})
    if not isinstance(sha["json"], str):
        raise _fail(p, "field `sha256.json` must be a hex string")
    _keys(p, sha["arrays"], "sha256.arrays", set(ARRAYS))
    return dim


def _npz_headers(p: Path, raw: bytes) -> dict[str, tuple[np.dtype, tuple[int, ...]]]:
    """dtype and shape of every member of the NPZ, read from the headers before any array is
    decompressed (a small file may inflate to gigabytes)."""
    out = {}
    try:
        with zipfile.ZipFile(io.BytesIO(raw)) as zf:
            for info in zf.infolist():
                name = info.filename[:-4] if info.filename.endswith(".npy") else info.filename
                with zf.open(info) as fh:
                    version = np.lib.format.read_magic(fh)
                    if version == (1, 0):
                        shape, fortran, dtype = np.lib.format.read_array_header_1_0(fh)
                    else:
                        shape, fortran, dtype = np.lib.format.read_array_header_2_0(fh)
                if dtype.hasobject:
                    raise _fail(p, f"array {name!r} holds Python objects: a certificate's arrays are numbers only")
                out[name] = (dtype, tuple(shape))
    except CertificateError:
        raise
    except Exception:  # noqa: BLE001 - any unreadable archive is one refusal
        raise _fail(p, "is not a readable NPZ (zip) archive of arrays") from None
    return out


def read_arrays(p: Path, meta: dict, dim: int) -> tuple[dict[str, np.ndarray], list[str]]:
    """The arrays named by the JSON, validated for dtype, shape and size; the digest mismatches."""
    npz = p.parent / meta["arrays"]
    try:
        if not npz.is_file():
            raise CertificateError(f"cannot read the certificate's arrays {str(npz)!r}: "
                                   + ("not a regular file" if npz.exists() else "no such file"))
        size = npz.stat().st_size
        if size > MAX_NPZ_BYTES:
            raise _fail(npz, f"is {size / 2**30:.2f} GiB, more than the {MAX_NPZ_BYTES // 2**30} GiB a certificate's "
                             "arrays may take")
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
    n = heads["level"][1][0] if heads["level"][1] else -1
    m = heads["E_lo"][1][0] if heads["E_lo"][1] else -1
    if not 1 <= n <= MAX_CELLS:
        raise _fail(npz, f"has {n} cells; a certificate holds 1 to {MAX_CELLS} cells")
    if not 0 <= m <= MAX_STEPS:
        raise _fail(npz, f"has {m} stored steps; a certificate holds at most {MAX_STEPS}")
    sizes = {"n": n, "n+1": n + 1, "m": m, "d": dim}
    total = 0
    for name, (kind, shape) in ARRAYS.items():
        dtype, got = heads[name]
        want = tuple(sizes[s] for s in shape)
        if dtype.kind != kind or (kind == "f" and dtype.itemsize != 8) or got != want:
            names = {"i": "integers", "f": "float64", "b": "booleans"}
            raise _fail(npz, f"array {name!r} must be {names[kind]} of shape {want}, got {dtype} {got}")
        total += int(np.prod(got)) * dtype.itemsize
    if total > MAX_ARRAY_BYTES:
        raise _fail(npz, f"its arrays take {total / 2**30:.2f} GiB, more than the {MAX_ARRAY_BYTES // 2**30} GiB "
                         "limit")
    try:
        with np.load(io.BytesIO(raw), allow_pickle=False) as z:
            arrays = {k: z[k] for k in ARRAYS}
    except Exception:  # noqa: BLE001
        raise _fail(npz, "is not a readable NPZ archive of arrays") from None
    for name in ("lo", "hi", "E_lo", "E_hi", "c", "A", "R_lo", "R_hi"):
        a = arrays[name]
        if a.size and not np.all(np.isfinite(a)):
            raise _fail(npz, f"array {name!r} holds non-finite numbers")
    errors = []
    digests = meta["sha256"]["arrays"]
    for name, a in arrays.items():
        if digests.get(name) != array_digest(a):
            errors.append(f"array {name!r} does not match its sha256 in the JSON (the arrays were changed or damaged)")
    return arrays, errors


def read_certificate(path: str | Path) -> Certificate:
    """Read and validate a version-2 certificate's structure (claims are not checked here).

    Raises
    ------
    CertificateError
        The file cannot be read or is not a well-formed version-2 certificate; the message names
        the file and the field.
    """
    p = Path(path)
    meta = read_json(p)
    dim = check_meta(p, meta)
    arrays, errors = read_arrays(p, meta, dim)
    if meta["sha256"]["json"] != body_digest(meta):
        errors.insert(0, "the JSON body does not match its sha256 (the JSON was changed or damaged)")
    return Certificate(p, meta, arrays, dim, errors)
