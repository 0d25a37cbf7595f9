"""The checker's maps hold no float constant that sympy folded from the written ones.

Every expression the independent checker evaluates is walked: the tapes of its one-step maps (the
plain and interval forms of the (r, alpha) and pose maps with their Jacobians, which the targets,
the escape region and the step claims all evaluate; the connection's F, F', F''), the pose
checker's reduction to (r, alpha), and the pose target checker's readings, their Jacobian, its
wheel matrix and its table of F and F'. Each float constant in them must be, up to sign, one written
in the stimulus (its expression, radial profile, source) or in the controller (its template, as
sympy holds it). A product, sum or quotient of written constants folded into one rounded float
(g0 * eta in the profile's derivative, 3 * 0.17 in F' of 0.17 (s0 - s)^3, 0.5 * (1 - 0.1059) in an
expression policy's speed) is a constant of another map than the vehicle's: the checker would
verify that map, not the written one.
"""

from __future__ import annotations

import json

import numpy as np
import pytest
import sympy as sp
from helpers import AWKWARD_CENTRE as CENTRE
from helpers import AWKWARD_ETA as ETA
from helpers import AWKWARD_G0 as G0
from helpers import AWKWARD_GEOMETRY as GEOMETRY
from helpers import awkward_controllers as _controllers
from helpers import awkward_exact_cases
from helpers import awkward_stimuli as _stimuli
from helpers import written_constants as _written

import bvtheory as bv


def _tape_floats(tape: object) -> set[float]:
    return {abs(float(v)) for kind, v in tape.consts if kind in ("float", "float~")}


def _expr_floats(exprs: list) -> set[float]:
    return {abs(float(f)) for e in exprs if isinstance(e, sp.Basic) for f in e.atoms(sp.Float)}


def _evaluated(veh: bv.Vehicle) -> dict[str, set[float]]:
    """The float constants of every expression the checker evaluates for ``veh``, by program."""
    from bvtheory.certificates._ball_map import tapes
    from bvtheory.certificates._pose_target_checker import _ArbPose
    from bvtheory.certificates._pose_v2 import extra_tapes

    out: dict[str, set[float]] = {}
    coords = (["r-alpha"] if veh.stimulus.is_radial else []) + (["pose"] if veh.has_connection else [])
    for c in coords:
        for name, t in tapes(veh, c).items():
            out[f"{c}:{name}"] = _tape_floats(t)
    if veh.has_connection:
        for name, t in extra_tapes(veh).items():
            out[f"pose:{name}"] = _tape_floats(t)
        P = _ArbPose(json.dumps(veh.to_dict(), sort_keys=True))
        for name, exprs in P.exprs.items():
            out[f"pose-target:{name}"] = _expr_floats(exprs)
    return out


CASES = [(f"{s}/{c}", s_obj, c_obj) for s, s_obj in _stimuli() for c, c_obj in _controllers()]


@pytest.mark.parametrize("name, S, ctl", CASES, ids=[c[0] for c in CASES])
def test_the_checker_evaluates_only_written_constants(name, S, ctl):
    veh = bv.Vehicle(S, ctl, **GEOMETRY)
    written = _written(veh)
    folded = {prog: sorted(fl - written) for prog, fl in _evaluated(veh).items() if fl - written}
    assert not folded, f"{name}: constants folded by sympy: {folded}"


EXACT = awkward_exact_cases()


@pytest.mark.parametrize("name, ctl, make", EXACT, ids=[e[0] for e in EXACT])
def test_both_forms_of_the_checker_hold_the_exact_map_of_the_written_constants(name, ctl, make):
    """At points, the checker's balls of the (r, alpha) map and its Jacobian (plain and interval form)
    hold the map evaluated in 40-digit arithmetic with the written float64 constants (the prover's
    derived map, every parameter read exactly)."""
    import mpmath

    from bvtheory.certificates import _balls as B
    from bvtheory.certificates._ball_map import BallMap
    from bvtheory.proofs._reduced_map import map_params, reduced_map

    centre = (0.0, 0.0) if make is bv.inverse_square else CENTRE
    veh = bv.Vehicle(make(g0=G0, eta=ETA, centre=centre), ctl, **GEOMETRY)
    fmap, p = reduced_map(veh), map_params(veh, 0.05)
    f = sp.lambdify((*fmap.state, *fmap.params), [*fmap.exprs, *(e for row in fmap.jacobian for e in row)], "mpmath")
    bm = BallMap(veh, 0.05, "r-alpha")
    arb = B.flint().arb
    rng = np.random.default_rng(11)
    pts = np.column_stack([rng.uniform(0.3, 6.0, 30), rng.uniform(-1.5, 1.5, 30)])
    pts[:3, 1] = [0.0, -3.1e-16, 1e-12]
    with mpmath.workdps(40), B.flint().ctx.workprec(B.PRECISION):
        pm = [mpmath.mpf(float(v)) for v in p]
        for z in pts:
            exact = f(mpmath.mpf(float(z[0])), mpmath.mpf(float(z[1])), *pm)
            out = bm.ivj(bm.point([float(z[0]), float(z[1])]), B.Ctx(B.AUTO))
            for form in (out[:6], out[6:]):
                for k, (ball, v) in enumerate(zip(form, exact)):
                    if k == 1:   # alpha' of the checker is a lift: the copy of the exact value nearest it
                        v = v + 2 * mpmath.pi * mpmath.nint((mpmath.mpf(float(ball.mid())) - v) / (2 * mpmath.pi))
                    assert ball.contains(arb(mpmath.nstr(v, 38, min_fixed=-1, max_fixed=1))), (name, z, k, ball, v)
