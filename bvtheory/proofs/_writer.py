"""Writing version-2 certificates: every step of every labelled cell's edge, as a padded claim.

:func:`save_v2` turns a :class:`~bvtheory.proofs.BasinProof` into the fields and arrays of
the version-2 format (docs/proofs.md, "Certificate"; the format itself, its digests and its
hypotheses are defined once, in :mod:`bvtheory.certificates`): the labelled cells are pushed again
by the proof's own engine with every step recorded (the push is deterministic, so the steps end
in exactly the images the labels rest on: checked here), unresolved cells carry no steps.
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

import numpy as np

from . import _numpy_intervals as iv


def _format() -> Any:
    """The version-2 format module, or None where it is not installed."""
    import importlib

    try:
        return importlib.import_module("bvtheory.certificates._format_v2")
    except ImportError:
        return None


def default_version(proof: Any) -> int:
    """2 for an adaptive (r, alpha) proof (it holds its engine) where the version-2 format is
    available, else 1."""
    return 2 if (_format() is not None and getattr(proof, "engine", None) is not None) else 1


def certificate_v2(proof: Any) -> tuple[dict, dict[str, np.ndarray]]:
    """(fields, arrays) of the version-2 certificate of an adaptive (r, alpha) proof."""
    eng = proof.engine
    leaves = proof.grid
    n, dim = proof.lo.shape
    lab = proof.label
    done = np.flatnonzero(lab != 0)
    # the steps are the same whatever stopped the cell (its target, a settled leaf, the growth):
    # push each cell exactly its k steps again, recording them
    rec = eng.push(proof.lo[done], proof.hi[done], record=True, k_exact=proof.k[done])
    same = (np.array_equal(rec.k, proof.k[done]) and np.array_equal(rec.lo, proof.image_lo[done])
            and np.array_equal(rec.hi, proof.image_hi[done]))
    if not same:  # pragma: no cover - the push is deterministic
        raise AssertionError("the recorded push does not reproduce the proof's images")
    st = rec.steps
    assert st is not None
    k = np.zeros(n, np.int32)
    k[done] = rec.k
    ptr = np.concatenate([[0], np.cumsum(k)]).astype(np.int64)
    rows = np.repeat(np.arange(done.size), rec.k)
    cols = np.concatenate([np.arange(kk) for kk in rec.k]) if done.size else np.zeros(0, np.int64)
    E_lo, E_hi = st.E_lo[rows, cols], st.E_hi[rows, cols]
    mv, cut = st.mv[rows, cols], st.cut[rows, cols]
    # where no frame is claimed, store the box itself as its frame (c its midpoint, A = I): finite
    c = np.where(mv[:, None], st.c[rows, cols], 0.5 * (E_lo + E_hi))
    A = np.where(mv[:, None, None], st.A[rows, cols], np.eye(dim)[None])
    R_lo = np.where(mv[:, None], st.R_lo[rows, cols], iv.down(E_lo - c))
    R_hi = np.where(mv[:, None], st.R_hi[rows, cols], iv.up(E_hi - c))
    stays = np.zeros(n, bool)
    stays[done] = rec.stays
    arrays = {"level": leaves.level.astype(np.int16), "index": leaves.index.astype(np.int64),
              "lo": proof.lo, "hi": proof.hi, "label": lab.astype(np.int8), "rank": proof.rank.astype(np.int32),
              "k": k, "stays": stays, "step_ptr": ptr, "E_lo": E_lo, "E_hi": E_hi, "c": c, "A": A,
              "R_lo": R_lo, "R_hi": R_hi, "mv": mv.astype(bool), "cut": cut.astype(bool)}
    pad = float(eng.settings.pad)
    meta = {"vehicle": proof.vehicle.to_dict(), "model": proof.model, "coordinates": "r-alpha",
            "domain": {"lo": [0.0, -math.pi], "hi": [float(proof.r_max), math.pi]}, "periodic": [False, True],
            "base": [int(b) for b in leaves.base], "dt": float(proof.dt), "k_max": int(proof.k_max),
            "half_width": float(proof.half_width), "heading_spread": float(proof.heading_spread),
            "r_max": float(proof.r_max), "pads": {"E": pad, "R": pad},
            "target": None if proof.target is None else proof.target.certificate_entry(),
            "fractions": dict(proof.fractions)}
    if proof.reason:
        meta["reason"] = proof.reason
    if getattr(proof, "escape", None) is not None:
        meta["escape"] = proof.escape.certificate_entry()
    return meta, arrays


def save_v2(proof: Any, path: str | Path) -> Path:
    """Write the version-2 certificate of ``proof`` to ``path`` (JSON) and ``path`` with suffix
    .npz (arrays)."""
    fmt = _format()
    if fmt is None:
        raise ValueError("certificate version 2 needs bvtheory.certificates (the format and its checker), which "
                         "this installation lacks; save(path, version=1) writes the older format")
    if getattr(proof, "engine", None) is None or proof.coordinates != "r-alpha":
        raise ValueError("certificate version 2 is written for the adaptive (r, alpha) proof; the pose form "
                         "writes version 1: save(path, version=1)")
    meta, arrays = certificate_v2(proof)
    return Path(fmt.write_certificate(path, meta, arrays))
