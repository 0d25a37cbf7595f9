"""A vehicle's one-step map in ball arithmetic (the Python backend), from the checker's own forms.

:class:`BallMap` holds the programs of :func:`bvtheory.certificates._interval_forms.build_map` for one
vehicle and time step: ``plain`` (the plain form's next state), ``ivj`` (the interval form's next
state and Jacobian) and the connection's table. :meth:`BallMap.image` intersects both forms'
enclosures of the image of a box; :meth:`BallMap.image_jac` returns the image and the interval
Jacobian. Boxes are lists of arb balls.
"""

from __future__ import annotations

import hashlib
import json
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import sympy as sp

from . import _balls as B
from ._interval_forms import StepForms, build_map, map_parameters, table_range
from ._own_connections import own_programs
from ._tapes import Tape, compile_tape, tape_from_json, tape_to_json

_TAPES: dict[str, dict[str, Tape]] = {}
#: The coordinates' dimensions.
DIMS = {"r-alpha": 2, "pose": 3}


def tapes_of_forms(forms: StepForms, connection_tapes: bool = True) -> dict[str, Tape]:
    """The tapes of a map's programs: ``plain`` (the plain form's values), ``ivj`` (both forms'
    values and Jacobians: plain values, plain Jacobian row by row, interval values, interval
    Jacobian) and ``F0``, ``F1``, ``F2`` (the connection and its derivatives, one input s)."""
    s = forms.s_sym
    psyms = forms.params[3:]
    f = forms.f_expr
    out = {"plain": compile_tape(list(forms.plain), forms.state, forms.params),
           "ivj": compile_tape([*forms.plain, *(e for row in forms.plain_jacobian for e in row),
                                *forms.interval, *(e for row in forms.jacobian for e in row)], forms.state,
                               forms.params)}
    for k in range(3 if connection_tapes else 0):   # a table's or network's F: its own ball evaluators
        out[f"F{k}"] = compile_tape([sp.diff(f, s, k) if k else f], [s], [sp.Dummy(), sp.Dummy(), sp.Dummy(), *psyms])
    return out


def _code_digest() -> str:
    """Digest of the code that derives the tapes: a change to it invalidates the cache."""
    h = hashlib.sha256()
    here = Path(__file__).resolve().parent
    for name in ("_interval_forms.py", "_tapes.py", "_ball_map.py", "_own_connections.py", "_own_policies.py",
                 "_written.py"):
        h.update((here / name).read_bytes())
    import bvtheory.model as model

    h.update(Path(model.__file__).read_bytes())
    return h.hexdigest()


def tapes(vehicle: Any, coordinates: str) -> dict[str, Tape]:
    """The tapes of ``vehicle``'s map in ``coordinates`` (:func:`tapes_of_forms`), cached in memory
    and on disk (``$BVTHEORY_CACHE``/checker, keyed by the vehicle's structure, i.e. its stimulus
    expression, connection structure and written constants, and by the digest of the code deriving them; a file whose
    own digest does not match is rebuilt), so a second process need not run sympy."""
    from bvtheory.compiled import cache_dir
    from bvtheory.files import atomic_write_text

    from ._written import written

    key_text = json.dumps([coordinates, sp.srepr(vehicle.stimulus.expr), repr(vehicle.connection.structure_key),
                           written(vehicle).key(), _code_digest()])
    key = hashlib.sha256(key_text.encode()).hexdigest()[:32]
    if key in _TAPES:
        return _TAPES[key]
    path = cache_dir() / "checker" / f"tapes-{key}.json"
    out: dict[str, Tape] | None = None
    try:
        data = json.loads(path.read_text())
        body = json.dumps(data["tapes"], sort_keys=True)
        if data.get("sha256") == hashlib.sha256(body.encode()).hexdigest():
            out = {name: tape_from_json(t) for name, t in data["tapes"].items()}
    except (OSError, ValueError, KeyError, TypeError):
        out = None
    if out is None:
        out = tapes_of_forms(build_map(vehicle, coordinates),
                             vehicle.has_connection and own_programs(vehicle.connection.to_dict()) is None)
        enc = {name: tape_to_json(t) for name, t in out.items()}
        body = json.dumps(enc, sort_keys=True)
        try:
            atomic_write_text(path, json.dumps({"tapes": enc, "sha256": hashlib.sha256(body.encode()).hexdigest()}))
        except OSError:
            pass
    if len(_TAPES) > 32:
        _TAPES.clear()
    _TAPES[key] = out
    return out


class BallMap:
    """The map of ``vehicle`` with step ``dt`` in ``coordinates`` on python-flint balls."""

    def __init__(self, vehicle: Any, dt: float, coordinates: str) -> None:
        fl = B.flint()
        self.arb = fl.arb
        self.dim = DIMS[coordinates]
        self.coordinates = coordinates
        self.values = map_parameters(vehicle, dt)
        tp = tapes(vehicle, coordinates)
        with fl.ctx.workprec(B.PRECISION):
            self.params = [self.arb(v) for v in self.values]
            if not vehicle.has_connection:     # a policy of both readings: no table of F
                from ._own_policies import policy_balls

                pb = policy_balls(vehicle.connection.to_dict())
                self.table = None
                self.plain = B.PyProgram(tp["plain"], self.params, None, pb)
                self.ivj = B.PyProgram(tp["ivj"], self.params, None, pb)
                self.pi = self.arb.pi()
                self.two_pi = 2 * self.pi
                return
            own = own_programs(vehicle.connection.to_dict())
            direct = own if own is not None else [B.PyProgram(tp[f"F{k}"], self.params) for k in range(3)]
            self.table = B.PyTable(direct, table_range(vehicle))
            self.plain = B.PyProgram(tp["plain"], self.params, self.table)
            self.ivj = B.PyProgram(tp["ivj"], self.params, self.table)
            self.pi = self.arb.pi()
            self.two_pi = 2 * self.pi

    def box(self, lo: Sequence[float], hi: Sequence[float]) -> list[Any]:
        arb = self.arb
        return [arb.union(arb(float(a)), arb(float(b))) if a != b else arb(float(a)) for a, b in zip(lo, hi)]

    def point(self, z: Sequence[float]) -> list[Any]:
        return [self.arb(float(v)) for v in z]

    def image(self, z: Sequence[Any], mode: int = B.AUTO) -> tuple[list[Any], B.Ctx]:
        """The intersection of both forms' enclosures of f(z), and the evaluation context (its
        ``whole`` flag: the atan2 lift could not be chosen)."""
        v, _, ctx = self.image_jac(z, mode)
        return v, ctx

    def image_jac(self, z: Sequence[Any], mode: int = B.AUTO) -> tuple[list[Any], list[list[Any]], B.Ctx]:
        """(image, Jacobian rows, context) on the box z: both forms' enclosures intersected."""
        ctx = B.Ctx(mode)
        out = self.ivj(z, ctx)
        d = self.dim
        w = d + d * d
        both = [B.meet(a, b) for a, b in zip(out[:w], out[w:])]
        return both[:d], [both[d + i * d: d + (i + 1) * d] for i in range(d)], ctx

def finite(xs: Sequence[Any]) -> bool:
    return all(x.is_finite() for x in xs)


__all__ = ["DIMS", "BallMap", "finite", "tapes", "tapes_of_forms"]
