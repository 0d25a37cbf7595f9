"""Certificates saved earlier stay readable and verify to the same result.

``tests/data/certificates/`` holds two small certificates written by ``BasinProof.save`` of the
inverse-square stimulus with F = 3 - s (defaults otherwise): ``radial.json`` from
``bv.prove_basin(veh, resolution=(12, 24), refine=())`` (288 cells, 4 of them reach) and
``pose.json`` from ``bv.prove_basin(veh, coordinates="pose", resolution=(4, 4, 8), refine=())``
(128 cells, the radial trapping box read on the pose). ``expected_checks.json`` is what
``bv.verify_certificate`` said of them when they were written (radial: ``sample=6, seed=1``; pose:
``sample=0``, the structure, tiling, target, graph and fractions without re-evaluated cells).
The checker must read these files unchanged and reach the same verdict with the same numbers.
"""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import pytest

import bvtheory as bv

DATA = Path(__file__).parent / "data" / "certificates"
SAMPLES = {"radial.json": 6, "pose.json": 0}


def _expected() -> dict:
    return json.loads((DATA / "expected_checks.json").read_text())


@pytest.mark.parametrize("name", sorted(SAMPLES))
def test_a_saved_certificate_verifies_as_when_it_was_written(name):
    check = bv.verify_certificate(DATA / name, sample=SAMPLES[name], seed=1)
    got = json.loads(json.dumps(check.to_dict()))
    got.pop("seconds")
    got.pop("path")
    assert check.passed
    assert got == _expected()[name]


def test_a_changed_saved_certificate_fails(tmp_path):
    """The same files with one claim changed (a reach cell's rank): the checker notices."""
    for f in DATA.glob("radial.*"):
        shutil.copy(f, tmp_path / f.name)
    meta = json.loads((tmp_path / "radial.json").read_text())
    meta["fractions"]["reach"] += 0.01
    (tmp_path / "radial.json").write_text(json.dumps(meta))
    check = bv.verify_certificate(tmp_path / "radial.json", sample=0)
    assert not check.passed and check.checks["fractions"] is False
