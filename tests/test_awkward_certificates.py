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
from helpers import AWKWARD_ETA as ETA
from helpers import AWKWARD_G0 as G0
from helpers import AWKWARD_GEOMETRY as GEOMETRY
from helpers import AWKWARD_S0 as S0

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


def test_the_pose_target_checker_s_readings_enclose_the_readings_at_points_of_random_boxes():
    """Its readings and their Jacobian (a ball tape now) on random boxes hold the model's values in
    40-digit arithmetic at random points of the box (the constants read exactly)."""
    import json

    import mpmath
    import numpy as np
    import sympy as sp

    from bvtheory.certificates._arb import load_flint
    from bvtheory.certificates._pose_target_checker import _ArbPose
    from bvtheory.certificates._written import of_expressions
    from bvtheory.model import DELTA, STATE

    S = bv.Stimulus.from_expr(ELLIPSE, source=SOURCE)
    veh = bv.Vehicle(S, bv.linear(s0=S0, k=1.7), **GEOMETRY)
    P = _ArbPose(json.dumps(veh.to_dict(), sort_keys=True))
    w = of_expressions([veh.stimulus.expr])     # the written constants' symbols, read exactly
    values = {s: sp.Rational(*float(v).as_integer_ratio()) for s, v in zip(w.symbols, w.values)}
    exact = [e.xreplace(values) for e in P.exprs["readings"]]
    assert not any(e.atoms(sp.Float) or e.free_symbols - {*STATE, DELTA} for e in exact)
    f = sp.lambdify([*STATE, DELTA], exact, "mpmath")
    arb = P.arb
    rng = np.random.default_rng(5)
    with mpmath.workdps(40), load_flint().ctx.workprec(64):
        for _ in range(40):
            c = rng.uniform([-2.0, -2.0, -np.pi], [2.0, 2.0, np.pi])
            w = rng.choice([1e-6, 1e-2, 0.3]) * rng.uniform(0.1, 1.0, 3)
            lo, hi = c - w, c + w
            reads, J = P.readings(P.box(lo, hi))
            balls = [*reads, *J[0], *J[1]]
            for z in (lo, hi, lo + (hi - lo) * rng.random(3)):
                vals = f(*(mpmath.mpf(float(v)) for v in z), mpmath.mpf(float(veh.delta)))
                for ball, v in zip(balls, vals):
                    assert ball.contains(arb(mpmath.nstr(v, 38, min_fixed=-1, max_fixed=1))), (z, ball, v)
