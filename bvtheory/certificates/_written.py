"""The written constants of a vehicle as symbols of the checker's forms.

The stimulus's expression (g0, eta, the source's coordinates) and the controller's template (an
expression's literal numbers, a linear F's coefficients, the RBF's centres and width, the monotone
family's) hold sympy Floats. sympy folds every product, sum or quotient of Floats it meets into one
rounded Float: g0 * eta in the derivative of the profile g0 / (1 + eta q), 3 * 0.17 in F' of
0.17 (s0 - s)^3, (1 - 0.1059) / 2 in an expression policy's speed. Forms built from those
expressions would hold constants up to an ulp off the written ones: the checker would verify
another map than the vehicle's.

:func:`written` reads the written constants of a vehicle (each distinct value once) and
:class:`Written` replaces each Float of an expression by a real symbol standing for it; the
symbols' values enter the forms' parameters, which the ball programs read as exact point balls,
so every operation on them is rounded outward like any other. A short binary fraction (4.0, 0.25:
denominator at most :data:`SHORT_DENOMINATOR`) becomes the exact rational instead, whose products
sympy forms exactly (the paper's g0 eta = 1), and the tapes hold exact rationals exactly.

Tables and networks (connections evaluated by :mod:`bvtheory.certificates._own_connections`,
policies by :mod:`bvtheory.certificates._own_policies`) are read from their data in arb directly:
their templates are not evaluated, so their numbers are not symbols here.
"""

from __future__ import annotations

import functools
from collections.abc import Iterable
from dataclasses import dataclass
from fractions import Fraction
from typing import Any

import sympy as sp

#: A float whose exact value has a denominator up to this (a power of two) enters the forms as
#: that exact rational, not as a symbol (its products with other such rationals are exact).
SHORT_DENOMINATOR = 2**16
#: Prefix of the constants' symbols (``written_c0``, ``written_c1``, ...).
PREFIX = "written_c"
#: Connection kinds the checker evaluates from their data (:mod:`bvtheory.certificates._own_connections`)
#: and policy kinds likewise (:mod:`bvtheory.certificates._own_policies`): their templates are not evaluated.
OWN_CONNECTION_KINDS = ("table", "mlp")
OWN_POLICY_KINDS = ("network",)


def short(value: float) -> bool:
    """True for a float whose exact value is a short binary fraction."""
    return Fraction(float(value)).denominator <= SHORT_DENOMINATOR


@dataclass(frozen=True, eq=False)
class Written:
    """Distinct written constants (sorted; short binary fractions aside) and their symbols."""

    values: tuple[float, ...]

    @functools.cached_property
    def symbols(self) -> tuple[sp.Symbol, ...]:
        return tuple(sp.Symbol(f"{PREFIX}{i}", real=True) for i in range(len(self.values)))

    def symbol(self, value: float) -> sp.Expr:
        """The symbol of a written constant (the exact rational of a short binary fraction)."""
        v = float(value)
        if short(v):
            q = Fraction(v)
            return sp.Rational(q.numerator, q.denominator)
        return self.symbols[self.values.index(v)]

    def symbolic(self, e: sp.Expr) -> sp.Expr:
        """``e`` with every Float replaced by its symbol (or exact rational)."""
        return e.xreplace({f: self.symbol(float(f)) for f in e.atoms(sp.Float)})

    def key(self) -> list[str]:
        """The values, exactly (hex), for cache keys."""
        return [v.hex() for v in self.values]


def of_expressions(exprs: Iterable[Any], extra: Iterable[float] = ()) -> Written:
    """The written constants of ``exprs`` (their Floats) and of the floats ``extra``."""
    vals = {float(f) for e in exprs if isinstance(e, sp.Basic) for f in e.atoms(sp.Float)}
    vals |= {float(v) for v in extra}
    return Written(tuple(sorted(v for v in vals if not short(v))))


def template_expressions(controller: Any) -> list[sp.Expr]:
    """The controller's template (v_L, v_R of a policy; F of a connection) when the checker's
    forms evaluate it; none for a table or a network (their own ball evaluators read the data)."""
    if controller.to_dict().get("type") in (*OWN_CONNECTION_KINDS, *OWN_POLICY_KINDS):
        return []
    t = controller.template(controller.param_symbols)
    return list(t) if isinstance(t, tuple) else [t]


def written(vehicle: Any) -> Written:
    """The written constants of ``vehicle``: the Floats of its stimulus's expression and radial
    profile, its source's coordinates and its controller's template (:func:`template_expressions`)."""
    S = vehicle.stimulus
    exprs: list[Any] = [S.expr, S.radial_profile, *template_expressions(vehicle.connection)]
    return of_expressions(exprs, S.source)


__all__ = ["OWN_CONNECTION_KINDS", "OWN_POLICY_KINDS", "SHORT_DENOMINATOR", "Written", "of_expressions", "short",
           "template_expressions", "written"]
