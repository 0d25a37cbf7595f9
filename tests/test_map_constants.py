"""The prover's maps hold no float constant that sympy folded from the written ones.

Every expression the prover evaluates (the (r, alpha) and pose maps in their plain and interval
forms, their Jacobians, the enclosure expressions behind their divided-difference, segment-gradient,
policy-slope, mean-value and tabulated nodes, and the pose target's readings, wheel matrix and F)
is walked, and each float constant in it must be, up to sign, one written in the stimulus (its
expression, radial profile, source) or in the controller (its template). A product, sum or quotient
of written constants that sympy folded into one rounded float (g0 * eta in the profile's
derivative, k * s0 of a linear F, g0 * (1 - 0.1059) of an expression policy) is a constant of
another map than the vehicle's: the proof would enclose that map, not the written one.
"""

from __future__ import annotations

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


def _floats(e: object) -> set[float]:
    """|value| of every float in ``e`` as the interval compiler would evaluate it, through the
    enclosure expressions of the map's nodes (a network's own program aside)."""
    out: set[float] = set()
    todo = [e]
    seen: set = set()
    while todo:
        x = todo.pop()
        if not isinstance(x, sp.Basic) or x in seen:
            continue
        seen.add(x)
        if isinstance(x, sp.Float):
            out.add(abs(float(x)))
            continue
        if getattr(x, "policy_node", None) is not None:
            todo.extend(x.args)
            continue
        if getattr(x, "interval_expr", None) is not None:
            todo.append(x.interval_expr())
        if getattr(x, "enclosure_expr", None) is not None:
            n = len(x.args) // 2
            todo.append(x.enclosure_expr(*(sp.Dummy("h", real=True) for _ in range(n))))
        if getattr(x, "derivative_expr", None) is not None and getattr(x, "piece_enclosure", None) is None:
            todo.append(x.derivative_expr(sp.Dummy("h", real=True)))
        if getattr(x, "mean_value_of", None) is not None:
            g = x.mean_value_of
            todo += [g.expr, sp.diff(g.expr, g.variables[0])]
        todo.extend(x.args)
    return out


def _evaluated(veh: bv.Vehicle) -> list[object]:
    """Every expression the prover evaluates for ``veh``."""
    from bvtheory.proofs._interval_map import interval_map
    from bvtheory.proofs._reduced_map import map_params, pose_map, reduced_map

    maps = []
    if veh.stimulus.is_radial:
        maps.append(reduced_map(veh))
    if veh.has_connection:
        maps.append(pose_map(veh))
    out: list[object] = []
    for fmap in maps:
        im = interval_map(fmap, map_params(veh, 0.05))
        out += [*fmap.exprs, *(e for row in fmap.jacobian for e in row), *im.prog_f.exprs, *im.prog_fj.exprs]
    if veh.has_connection:
        from bvtheory.proofs._pose_target import _pose

        p = _pose(veh)
        out += [*p.prog_g.exprs, *p.prog_B.exprs, *p.prog_F.exprs, *p.prog_dF.exprs]
    return out


CASES = [(f"{s}/{c}", s_obj, c_obj) for s, s_obj in _stimuli() for c, c_obj in _controllers()]


@pytest.mark.parametrize("name, S, ctl", CASES, ids=[c[0] for c in CASES])
def test_the_prover_evaluates_only_written_constants(name, S, ctl):
    veh = bv.Vehicle(S, ctl, **GEOMETRY)
    written = _written(veh)
    folded = set()
    for e in _evaluated(veh):
        folded |= _floats(e) - written
    assert not folded, f"{name}: constants folded by sympy: {sorted(folded)}"


EXACT = awkward_exact_cases()


@pytest.mark.parametrize("name, ctl, make", EXACT, ids=[e[0] for e in EXACT])
def test_both_engines_enclose_the_exact_map_of_the_written_constants(name, ctl, make):
    """Point and tiny boxes: the compiled engine and the NumPy engine agree and both hold the map
    and its Jacobian evaluated in 40-digit arithmetic with the written float64 constants (the map's
    expressions in mpmath, its parameters read exactly)."""
    import mpmath

    from bvtheory.proofs._cengine import CEngine, make_engine
    from bvtheory.proofs._interval_map import interval_map
    from bvtheory.proofs._lohner import Disc, NumpyEngine, PushSettings
    from bvtheory.proofs._reduced_map import map_params, reduced_map

    centre = (0.0, 0.0) if make is bv.inverse_square else CENTRE
    veh = bv.Vehicle(make(g0=G0, eta=ETA, centre=centre), ctl, **GEOMETRY)
    fmap, p = reduced_map(veh), map_params(veh, 0.05)
    imap = interval_map(fmap, p)
    st = PushSettings(k_max=40, max_growth=3.0, region=Disc(10.0))
    c = make_engine(imap, st, "c")
    engines = [NumpyEngine(imap, st)] + ([c] if isinstance(c, CEngine) else [])
    rng = np.random.default_rng(7)
    n = 60
    lo = np.column_stack([rng.uniform(0.3, 6.0, n), rng.uniform(-1.5, 1.5, n)])
    lo[:4, 1] = [0.0, -0.0, 1e-12, -3.1e-16]
    hi = lo + np.where(np.arange(n)[:, None] % 2 == 0, 0.0, 1e-9)
    outs = [e.image_jac(lo, hi) for e in engines]
    flat = [*fmap.exprs, *(e for row in fmap.jacobian for e in row)]
    f = sp.lambdify((*fmap.state, *fmap.params), flat, "mpmath")
    with mpmath.workdps(40):
        pm = [mpmath.mpf(float(v)) for v in p]
        for i in range(n):
            z = (mpmath.mpf(float(lo[i, 0])), mpmath.mpf(float(lo[i, 1])))
            exact = f(*z, *pm)
            for ilo, ihi, jlo, jhi, _ in outs:
                bounds = [(ilo[i, k], ihi[i, k]) for k in range(2)]
                bounds += [(jlo[i, a, b], jhi[i, a, b]) for a in range(2) for b in range(2)]
                for (bl, bh), v in zip(bounds, exact):
                    assert mpmath.mpf(float(bl)) <= v <= mpmath.mpf(float(bh)), (name, i, bl, v, bh)
