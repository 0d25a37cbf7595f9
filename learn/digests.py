"""Digests of learned results: the facts of a trial that must come out the same on every machine.

A trial's *digest* (:func:`trial_digest`) holds what it learned, bit for bit, and how it was
judged, as robust facts:

* ``weights``: the learned parameters (exact: JSON floats round-trip), ``weights_sha256`` (the
  SHA-256 of their float64 little-endian bytes) and ``returns_sha256`` (of the return at every
  iteration), ``final_return``: the learner's last return estimate. These are portable bit for
  bit: the roll-outs run on the SIMD kernels with our own elementary functions, the start poses
  come from our atan2, the step lengths from correctly rounded sums (docs/learning.md, "What is
  portable bit for bit");
* ``verdicts``: ``check`` (bv.check passed), ``paper_criterion``, ``repaired``, the conditions each
  failed (``check_failed``, ``paper_failed``) and who decided the basin (``basin_decided_by``:
  "proof" or "sample"). Facts, not floats: a verdict's numbers (s0, basin fractions, repair
  distances) move with the proof's resolution and with libm, the verdicts do not.

:func:`grid.summarize <learn.grid.summarize>` puts one digest per trial into every cell of a
summary (``cell["digests"]``); :func:`compare` says how a digest differs from a committed one, and
:mod:`learn.verify` re-runs trials and compares them (``bvlearn reproduce --verify DIR``).

Examples
--------
>>> d = {"connection": {"weights": [0.5, 1.0]}, "returns": [1.0, 2.5], "verdicts": {"check": True,
...      "paper_criterion": True, "repaired": True}, "check_detail": {"failed": []},
...      "paper_criterion": {"failed": []}, "check": {"basin_decided_by": "proof"}}
>>> g = trial_digest(d)
>>> g["final_return"], g["weights_sha256"][:8], g["verdicts"]["basin_decided_by"]
(2.5, '79eefa85', 'proof')
>>> compare(g, g) is None
True
>>> h = trial_digest({**d, "connection": {"weights": [0.5, 1.25]}, "returns": [1.0, 2.0]})
>>> diff = compare(g, h)
>>> diff["final_return_diff"], diff["weights_max_abs_diff"], diff["verdicts"]
(-0.5, 0.25, {})
"""

from __future__ import annotations

import functools
import hashlib
import subprocess
from pathlib import Path
from typing import Any

import numpy as np

#: Version of the digest layout.
DIGEST_FORMAT = 1
#: The verdict facts of a digest, in order.
VERDICT_KEYS = ("check", "paper_criterion", "repaired", "check_failed", "paper_failed", "basin_decided_by")


def sha256_of(values: Any) -> str:
    """SHA-256 (hex) of ``values`` as float64 little-endian bytes."""
    return hashlib.sha256(np.asarray(values, dtype="<f8").tobytes()).hexdigest()


def learned_weights(trial: dict) -> list[float]:
    """The learned parameters of a trial dict: an RBF's ``weights``, a monotone F's ``u`` (and
    ``v``), an MLP's flattened layers."""
    c = trial["connection"]
    if "weights" in c and not isinstance(c["weights"][0] if c["weights"] else 0.0, list):
        return [float(w) for w in c["weights"]]
    if "u" in c:
        return [float(w) for w in c["u"]] + ([float(c["v"])] if c.get("s_star_range") else [])
    flat: list[float] = []
    for layer in c.get("layers", []):
        flat += [float(w) for w in np.ravel(layer["weights"])] + [float(b) for b in layer["bias"]]
    return flat


def trial_digest(trial: dict) -> dict:
    """The digest of a trial dict (:meth:`learn.trial.TrialResult.to_dict`); module docstring."""
    w = learned_weights(trial)
    returns = [float(r) for r in (trial.get("returns") or [])]
    v = trial.get("verdicts") or {}
    verdicts = {"check": v.get("check"), "paper_criterion": v.get("paper_criterion"), "repaired": v.get("repaired"),
                "check_failed": sorted((trial.get("check_detail") or {}).get("failed", [])),
                "paper_failed": sorted((trial.get("paper_criterion") or {}).get("failed", [])),
                "basin_decided_by": (trial.get("check") or {}).get("basin_decided_by")}
    return {"format": DIGEST_FORMAT, "weights": w, "weights_sha256": sha256_of(w),
            "returns_sha256": sha256_of(returns), "final_return": returns[-1] if returns else None,
            "verdicts": verdicts}


def compare(committed: dict, new: dict) -> dict | None:
    """How digest ``new`` differs from ``committed``: None when they are equal (same weights and
    returns bit for bit, same verdicts), else a dict with ``final_return_diff`` (new - committed),
    ``weights_max_abs_diff``, ``returns_equal`` and ``verdicts`` (key -> [committed, new] for every
    verdict fact that changed) and ``final_return`` ([committed, new])."""
    verdicts = {k: [committed["verdicts"].get(k), new["verdicts"].get(k)] for k in VERDICT_KEYS
                if committed["verdicts"].get(k) != new["verdicts"].get(k)}
    same = (committed["weights_sha256"] == new["weights_sha256"]
            and committed["returns_sha256"] == new["returns_sha256"] and not verdicts)
    if same:
        return None
    a, b = np.asarray(committed["weights"], float), np.asarray(new["weights"], float)
    dw = float(np.max(np.abs(a - b))) if a.shape == b.shape and a.size else float("inf")
    fa, fb = committed.get("final_return"), new.get("final_return")
    return {"final_return": [fa, fb], "final_return_diff": None if fa is None or fb is None else float(fb) - float(fa),
            "weights_max_abs_diff": dw, "returns_equal": committed["returns_sha256"] == new["returns_sha256"],
            "verdicts": verdicts}


@functools.lru_cache(maxsize=4)
def code_version(path: str | Path | None = None) -> str:
    """The git commit (short) of the checkout holding ``path`` (default: this package), with
    " (with uncommitted changes)" when bvtheory/ or learn/ differ from it; "unknown" outside git.
    Computed once per process."""
    where = Path(path) if path is not None else Path(__file__).parent
    try:
        rev = subprocess.run(["git", "rev-parse", "--short", "HEAD"], capture_output=True, text=True,
                             cwd=where, timeout=10).stdout.strip()
        dirty = subprocess.run(["git", "status", "--porcelain", "--", ":/bvtheory", ":/learn"], capture_output=True,
                               text=True, cwd=where, timeout=10).stdout.strip()
        return (rev or "unknown") + (" (with uncommitted changes)" if rev and dirty else "")
    except (OSError, subprocess.SubprocessError):
        return "unknown"
