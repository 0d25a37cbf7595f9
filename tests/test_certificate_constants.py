"""The checker's (r, alpha) forms on a stimulus whose constants' products are not floats: the
stimulus's constants enter the forms as symbols (their values among the map's parameters), so
that sympy folds no product of them (g0 eta in the profile's derivative) into a rounded float.
Both forms' ball enclosures then hold the exact value of the map with the stimulus's float64
numbers, and a policy's certificate gets a verdict (with the products folded, the two enclosures
of d alpha' / d alpha at alpha = 0 are disjoint: an ArithmeticError out of ``verify_certificate``)."""

import mpmath
import numpy as np
import sympy as sp
from helpers import AWKWARD_ETA as ETA
from helpers import AWKWARD_G0 as G0
from helpers import AWKWARD_GEOMETRY as GEOMETRY

import bvtheory as bv


def _exact_jacobian(veh, z):
    """d f / d z of the map at the point z in 40-digit arithmetic, from the prover's derived map
    with every float constant of it read exactly (this stimulus's g0 / 2 and eta / 4 are exact)."""
    from bvtheory.proofs._reduced_map import map_params, reduced_map

    f = reduced_map(veh)
    fm = sp.lambdify((*f.state, *f.params), list(f.exprs), "mpmath")
    with mpmath.workdps(40):
        p = [mpmath.mpf(float(v)) for v in map_params(veh, 0.05)]
        r0, a0 = mpmath.mpf(z[0]), mpmath.mpf(z[1])
        return [[mpmath.diff(lambda r, k=k: fm(r, a0, *p)[k], r0), mpmath.diff(lambda a, k=k: fm(r0, a, *p)[k], a0)]
                for k in range(2)]


def test_both_forms_of_the_checker_hold_the_exact_jacobian_at_alpha_zero():
    from bvtheory.certificates import _balls as B
    from bvtheory.certificates._ball_map import BallMap

    veh = bv.Vehicle(bv.inverse_square(g0=G0, eta=ETA), bv.linear(s0=2.22683337), **GEOMETRY)
    bm = BallMap(veh, 0.05, "r-alpha")
    for r in np.linspace(0.5, 4.0, 5):
        for a in (0.0, -3.1e-16, 1e-12):
            with B.flint().ctx.workprec(B.PRECISION):
                out = bm.ivj(bm.point([float(r), a]), B.Ctx(B.AUTO))
                exact = B.flint().arb(mpmath.nstr(_exact_jacobian(veh, (float(r), a))[1][1], 36, min_fixed=-1,
                                                  max_fixed=1))
                for ball in (out[5], out[11]):   # d alpha' / d alpha: plain form, interval form
                    assert ball.contains(exact), (r, a, ball, exact)
                bm.image_jac(bm.point([float(r), a]))     # meets both forms: raises where they are disjoint


def test_a_policy_certificate_on_such_a_stimulus_verifies(tmp_path):
    veh = bv.Vehicle(bv.inverse_square(g0=G0, eta=ETA),
                     bv.ExprPolicy("2.22683337 - s_l", "2.22683337 - s_r + 0.1059*(s_r - s_l)"), **GEOMETRY)
    pr = bv.prove_basin(veh, resolution=4, max_depth=0)
    assert pr.target is not None and pr.target.z_star[1] != 0.0     # Newton's alpha* is round-off, not 0
    res = bv.verify_certificate(pr.save(tmp_path / "c.json"))
    assert res.verdict == "valid", str(res)
