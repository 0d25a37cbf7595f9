"""The written constants of a vehicle as symbols of the prover's maps.

The stimulus's expression (g0, eta, the source's coordinates), the controller's template (an
expression's literal numbers, a linear F's coefficients, RBF centres and width, a table's
coefficients) hold sympy Floats. sympy folds every product, sum or quotient of Floats it meets
into one rounded Float: g0 * eta in the derivative of the profile g0 / (1 + eta q), 3 * 0.17 in
the derivative of 0.17 (s0 - s)^3, g0 * (1 - 0.1059) in an expression policy's turning rate. A map
built from those expressions holds constants up to an ulp off the written ones: another map.

:func:`constants` reads the written constants of a vehicle (each distinct value once; a short
binary fraction such as 4.0 or 0.25 is the exact rational instead, whose products sympy forms
exactly, so that the paper's g0 eta = 1 stays the exact 1 of a map without multiplications by it)
and :class:`SymbolicVehicle` stands for the vehicle in the model's functions
(:func:`bvtheory.model.two_sensor`, :func:`bvtheory.model.stimulus_and_connection`): its
stimulus's expression, radial profile and source and its controller's template hold one symbol
per constant instead of the Float. The model's equations are not rewritten: the model's own
functions build the map from these pieces, and sympy folds no two constants, since no two are
floats. The constants' values enter the map's parameter vector after the connection's parameters
(:func:`bvtheory.proofs._reduced_map.map_params`): the interval programs read them as exact point
intervals, and every operation on them is rounded outward like any other.

The roll-outs, :func:`bvtheory.model.model_of` and its caches are untouched: they keep the Floats.
"""

from __future__ import annotations

import functools
from collections.abc import Sequence
from dataclasses import dataclass
from fractions import Fraction
from typing import Any

import numpy as np
import sympy as sp

from ..connection import Connection
from ..policy import Policy
from ..stimulus import X, Y

#: Prefix of the constants' symbols (``const_0``, ``const_1``, ...).
PREFIX = "const"
#: A float whose exact value has a denominator up to this (a power of two) enters the maps as that
#: exact rational, not as a symbol: sympy's products of such rationals are exact (g0 eta = 4 * 1/4),
#: and the interval compiler encloses any rational it cannot hold exactly outward.
SHORT_DENOMINATOR = 2**16


def _short(value: float) -> bool:
    return Fraction(value).denominator <= SHORT_DENOMINATOR


def _floats(e: Any) -> set[float]:
    return {float(f) for f in e.atoms(sp.Float)} if isinstance(e, sp.Basic) else set()


def _template(controller: Any) -> tuple[sp.Expr, ...]:
    t = controller.template(controller.param_symbols)
    return tuple(t) if isinstance(t, tuple) else (t,)


@dataclass(frozen=True, eq=False)
class Constants:
    """The distinct written constants of a vehicle (sorted) and their symbols."""

    values: tuple[float, ...]

    @functools.cached_property
    def symbols(self) -> tuple[sp.Symbol, ...]:
        return tuple(sp.Symbol(f"{PREFIX}_{i}", positive=True) if v > 0 else sp.Symbol(f"{PREFIX}_{i}", negative=True)
                     for i, v in enumerate(self.values))

    def symbol(self, value: float) -> sp.Expr:
        """The symbol of a written constant (the exact rational of a short binary fraction)."""
        if _short(float(value)):
            q = Fraction(float(value))
            return sp.Rational(q.numerator, q.denominator)
        return self.symbols[self.values.index(float(value))]

    def symbolic(self, e: sp.Expr) -> sp.Expr:
        """``e`` with every Float replaced by its symbol (or exact rational)."""
        return e.xreplace({f: self.symbol(float(f)) for f in e.atoms(sp.Float)})


def constants(vehicle: Any) -> Constants:
    """The written constants of ``vehicle``: the Floats of its stimulus's expression, its source's
    coordinates and its controller's template, short binary fractions aside."""
    S = vehicle.stimulus
    vals = _floats(S.expr) | {float(c) for c in S.source}
    for e in _template(vehicle.connection):
        vals |= _floats(e)
    return Constants(tuple(sorted(v for v in vals if not _short(v))))


class _Stimulus:
    """The stimulus's expression, source and radial profile in the constants' symbols."""

    def __init__(self, stimulus: Any, c: Constants) -> None:
        self.expr = c.symbolic(stimulus.expr)
        self.source = tuple(c.symbol(float(v)) for v in stimulus.source)
        self.peak = stimulus.peak
        self.is_radial = stimulus.is_radial

    @functools.cached_property
    def radial_profile(self) -> sp.Expr:
        """S(source + (r, 0)) in the symbol ``r`` and the constants (cf. :attr:`bvtheory.Stimulus.radial_profile`)."""
        r = sp.Symbol("r", nonnegative=True)
        return self.expr.xreplace({X: self.source[0] + r, Y: self.source[1]})


class _Symbolic:
    """A controller's stand-in: its parameters and saved form are the controller's own, its
    template holds the constants' symbols instead of its Floats (:meth:`Constants.symbolic`)."""

    def __init__(self, controller: Connection | Policy, c: Constants) -> None:
        self._inner, self._c = controller, c

    @property
    def params(self) -> np.ndarray:
        return self._inner.params

    @functools.cached_property
    def param_symbols(self) -> tuple[sp.Symbol, ...]:
        return self._inner.param_symbols

    def template(self, p: Sequence[sp.Symbol]) -> Any:
        t = self._inner.template(p)
        return tuple(self._c.symbolic(e) for e in t) if isinstance(t, tuple) else self._c.symbolic(t)

    def to_dict(self) -> dict:  # pragma: no cover - a stand-in inside the prover, never saved
        return self._inner.to_dict()


class _SymbolicConnection(_Symbolic, Connection):
    """A connection's template with its Floats replaced by the constants' symbols."""


class _SymbolicPolicy(_Symbolic, Policy):
    """A policy's template with its Floats replaced by the constants' symbols."""


class SymbolicVehicle:
    """A vehicle whose stimulus and controller hold the constants' symbols, for the model's
    functions (a :class:`bvtheory.Stimulus` refuses symbols other than x and y, so the stimulus is
    a plain stand-in with ``expr``, ``source``, ``radial_profile``, ``peak``, ``is_radial``).
    ``vehicle`` is the real one (for what reads the controller's data: tables, networks)."""

    def __init__(self, vehicle: Any) -> None:
        self.vehicle = vehicle
        self.constants = constants(vehicle)
        self.stimulus = _Stimulus(vehicle.stimulus, self.constants)
        ctl = vehicle.connection
        self.connection: Any = (_SymbolicPolicy(ctl, self.constants) if isinstance(ctl, Policy)
                                else _SymbolicConnection(ctl, self.constants))
        self.delta, self.d = vehicle.delta, vehicle.d


__all__ = ["Constants", "SymbolicVehicle", "constants"]
