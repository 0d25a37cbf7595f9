"""The checker's two forms of the (r, alpha) map on a stimulus whose constants' products are not
floats (g0 eta, g0 eta^2 rounded when sympy folds them): both forms' ball enclosures of the same
number must meet, and a genuine certificate must get a verdict, not an exception.

Known to fail: the interval form's profile derivatives P'(q) = -g0 eta / (1 + eta q)^2 and
P''(q) carry the products folded into rounded floats (relative error about 5e-17), which the
checker's 64-bit balls resolve; at alpha = 0 its enclosure of d alpha' / d alpha then misses the
plain form's (and the exact value). The prover's float enclosures contain the exact Jacobian at
the same points (its outward rounding is wider than the error), so no proved label is affected.
"""

import numpy as np
import pytest

import bvtheory as bv

#: A stimulus whose g0 * eta is not a float (the sweep's vehicle 6).
G0, ETA = 3.331632071431039, 0.2917125498415996


@pytest.mark.xfail(strict=True, raises=ArithmeticError,
                   reason="the checker's interval form folds g0 * eta into a rounded float")
def test_both_forms_of_the_checker_meet_at_alpha_zero():
    from bvtheory.certificates import _balls as B
    from bvtheory.certificates._ball_map import BallMap

    veh = bv.Vehicle(bv.inverse_square(g0=G0, eta=ETA), bv.linear(s0=2.22683337), delta=0.5621440262017405,
                     d=0.09110190509305924)
    bm = BallMap(veh, 0.05, "r-alpha")
    with B.flint().ctx.workprec(B.PRECISION):
        for r in np.linspace(0.5, 4.0, 8):
            bm.image_jac(bm.point([float(r), 0.0]))     # meets both forms: raises where they are disjoint


@pytest.mark.xfail(strict=True, raises=ArithmeticError,
                   reason="the checker's interval form folds g0 * eta into a rounded float")
def test_a_policy_certificate_on_such_a_stimulus_gets_a_verdict(tmp_path):
    veh = bv.Vehicle(bv.inverse_square(g0=G0, eta=ETA),
                     bv.ExprPolicy("2.22683337 - s_l", "2.22683337 - s_r + 0.1059*(s_r - s_l)"),
                     delta=0.5621440262017405, d=0.09110190509305924)
    pr = bv.prove_basin(veh, resolution=4, max_depth=0)
    assert pr.target is not None and pr.target.z_star[1] != 0.0     # Newton's alpha* is round-off, not 0
    res = bv.verify_certificate(pr.save(tmp_path / "c.json"))
    assert res.verdict == "valid", str(res)
