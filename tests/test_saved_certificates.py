"""Certificates saved earlier stay readable and verify.

``tests/data/certificates/`` holds two small version-1 certificates written by ``BasinProof.save``
of the inverse-square stimulus with F = 3 - s (defaults otherwise): ``radial.json`` from
``bv.prove_basin(veh, resolution=(12, 24), refine=())`` (288 cells, 4 of them reach) and
``pose.json`` from ``bv.prove_basin(veh, coordinates="pose", resolution=(4, 4, 8), refine=())``
(128 cells, the radial trapping box read on the pose). ``expected_checks.json`` holds what the
checker found of them: the verdict, the cells, the fractions claimed and the start-set fractions
recomputed; the checker must read the files unchanged and reach the same verdict with the same
numbers (every labelled cell re-derived).
"""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import pytest

import bvtheory as bv

DATA = Path(__file__).parent / "data" / "certificates"
KEEP = ("verdict", "passed", "version", "cells", "checked", "all_cells", "checks", "failures", "n_failures")


def _expected() -> dict:
    return json.loads((DATA / "expected_checks.json").read_text())


def _summary(check) -> dict:
    d = json.loads(json.dumps(check.to_dict()))
    out = {k: d[k] for k in KEEP}
    out["fractions"] = {k: [round(v, 12) for v in lohi] for k, lohi in d["fractions"].get("recomputed", {}).items()}
    out["claimed"] = d["fractions"].get("claimed")
    return out


@pytest.mark.parametrize("name", ["pose.json", "radial.json"])
def test_a_saved_certificate_verifies_as_when_it_was_written(name):
    check = bv.verify_certificate(DATA / name)
    assert check.passed, str(check)
    assert _summary(check) == _expected()[name]


def test_a_changed_saved_certificate_fails(tmp_path):
    """The same files with one claim changed (the reach fraction): the checker notices."""
    for f in DATA.glob("radial.*"):
        shutil.copy(f, tmp_path / f.name)
    meta = json.loads((tmp_path / "radial.json").read_text())
    meta["fractions"]["reach"] += 0.01
    (tmp_path / "radial.json").write_text(json.dumps(meta))
    check = bv.verify_certificate(tmp_path / "radial.json")
    assert not check.passed and check.checks["fractions"] is False
