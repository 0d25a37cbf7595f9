"""Genuine certificates of awkward vehicles verify: the prover's defaults, its own ``save``.

Two vehicles whose certificates the checker once refused although every claim was true:

* vehicle 3b (a crossed linear wiring) on an inverse-square stimulus with awkward constants: a
  leave cell's frame drifts into a long thin parallelepiped (R_j about +-218 in frame units, A_j
  close to singular), where the checker's frame claim, evaluated in arb balls (radii rounded to 30
  bits: about 5e-8 looser relative to R_j), exceeded the prover's R_j padded by 1e-6 of a cell
  width only. Sampling shows the true claim holds with room (frame coordinates within +-54);
* a linear F on an elliptic stimulus (the pose form, rest-curve pieces): on a wide piece hull the
  target checker's midpoint-radius products put q about 1e-3 above the claimed bound, which the
  prover's interval bound (and 40-digit point values, at most 0.93) lie below.
"""

from __future__ import annotations

import pytest
from test_checker_constants import ETA, G0, GEOMETRY, S0

import bvtheory as bv
from bvtheory.certificates import verify_certificate

SOURCE = (0.3141592653589793, -0.1)
ELLIPSE = (f"{G0}/(1 + {ETA}*((x - {SOURCE[0]})**2 + 0.7071067811865476*(y + 0.1)**2))")


def _verify(veh: bv.Vehicle, tmp_path) -> bv.BasinProof:
    proof = bv.prove_basin(veh)
    res = verify_certificate(proof.save(tmp_path / "c.json"))
    assert res.verdict == "valid", str(res)
    return proof


def test_the_crossed_wiring_s_certificate_on_an_awkward_stimulus_verifies(tmp_path):
    veh = bv.Vehicle(bv.inverse_square(g0=G0, eta=ETA), bv.wiring("3b", k=1.3, c=1.7), **GEOMETRY)
    proof = _verify(veh, tmp_path)
    assert proof.leave > 0.5


@pytest.mark.slow
def test_the_elliptic_pose_certificate_with_a_wide_piece_hull_verifies(tmp_path):
    S = bv.Stimulus.from_expr(ELLIPSE, source=SOURCE)
    veh = bv.Vehicle(S, bv.linear(s0=S0, k=1.7), **GEOMETRY)
    proof = _verify(veh, tmp_path)
    assert proof.target is not None and len(proof.target.pieces) > 100


def test_the_pose_target_checker_confirms_the_wide_piece():
    """The piece the checker refused, re-checked alone (its numbers as the prover wrote them)."""
    from bvtheory.certificates._pose_target_checker import verify_pose_target

    S = bv.Stimulus.from_expr(ELLIPSE, source=SOURCE)
    veh = bv.Vehicle(S, bv.linear(s0=S0, k=1.7), **GEOMETRY)
    piece = {"centre": [1.5886330289407804, -0.2698520908395621, 3.047632374209938],
             "core_lo": [1.5503460098266244, -0.38691685473868975, 2.9691447242216076],
             "core_hi": [1.6269200480549364, -0.15278732694043443, 3.126120024198268],
             "hull_lo": [1.3523648203531036, -0.421082088844838, 2.7432286871233873],
             "hull_hi": [1.8249012375284572, -0.11862209283428622, 3.3520360612964883],
             "T_inv": [[0.5041652493304051, 0.49698819640544806], [-2.0119805863081472, 2.01666099732162]],
             "rho": 0.038147909036985415, "q": 0.9892301111635363,
             "step": [0.01739413880858857, 0.0030659722333721984, 0.09511289613480595]}
    target = {"kind": "rest-curve-pieces", "s0_lo": 2.2268333699977734, "s0_hi": 2.2268333700022267,
              "pieces": [piece]}
    assert verify_pose_target(target, veh.to_dict(), 0.05) == []
    lowered = {**target, "pieces": [{**piece, "q": 0.9}]}      # below the point values' 0.93: false
    assert any("exceeds the claimed" in f for f in verify_pose_target(lowered, veh.to_dict(), 0.05))
