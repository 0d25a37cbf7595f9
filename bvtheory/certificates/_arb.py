"""sympy expressions compiled to straight-line Python on python-flint ``arb`` balls.

The checker's arithmetic (and that of :func:`bvtheory.stability.prove_local_stability`): arb
(FLINT's ball arithmetic) returns balls that contain the exact result of every operation,
elementary functions included (its documented, proved error bounds); nothing here relies on the
platform's libm. :func:`compile_arb` turns expressions into a function of balls (common
subexpressions once; rationals and pi as arb balls, floats as the exact binary numbers they are);
:func:`compile_arb_interval` does the same with products of two or more factors taken as
interval products (:func:`interval_mul`), tighter for wide balls.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from typing import Any

import sympy as sp
from sympy.core.function import AppliedUndef

#: Working precision of the arb balls (bits of the midpoint).
PRECISION = 64


def load_flint() -> Any:
    try:
        import flint
    except ImportError as exc:  # pragma: no cover - a declared dependency
        raise ImportError("the certificate checker needs python-flint: pip install python-flint") from exc
    return flint


def ipow(x: Any, n: int) -> Any:
    """x**n for an integer n >= 1 by multiplication (arb's pow returns NaN for a ball containing
    0); even powers are intersected with [0, inf), which they lie in."""
    y = x
    for _ in range(n - 1):
        y = y * x
    return y.nonnegative_part() if n % 2 == 0 else y


def _sqrt(x: Any) -> Any:
    return x.sqrt()


class ArbPrinter:
    """Straight-line code for sympy expressions on arb balls; constants become named balls."""

    def __init__(self, names: dict[sp.Symbol, str], fun: Any = None) -> None:
        self.names = dict(names)
        self.consts: dict[str, Any] = {}
        self.fun = fun

    def const(self, value: Any) -> str:
        name = f"_c{len(self.consts)}"
        self.consts[name] = value
        return name

    def number(self, e: sp.Expr) -> str:
        arb = load_flint().arb
        if e.is_Integer:
            return f"({int(e)})"
        if e.is_Rational:
            return self.const(arb(int(e.p)) / int(e.q))
        if e.is_Float:
            if e._prec <= 53:
                return self.const(arb(float(e)))
            return self.const(arb(float(e), abs(float(e)) * 2.0 ** -50))
        if e is sp.pi:
            return self.const(arb.pi())
        if e is sp.E:
            return self.const(arb.const_e())
        raise ValueError(f"cannot evaluate the number {e} in arb")

    def __call__(self, e: sp.Expr) -> str:
        if e in self.names:
            return self.names[e]
        if e.is_Number or e in (sp.pi, sp.E):
            return self.number(e)
        if e.is_Add:
            return "(" + " + ".join(self(a) for a in e.args) + ")"
        if e.is_Mul:
            num, den = [], []
            for a in e.args:
                if a.is_Pow and a.exp.is_Integer and a.exp < 0:
                    den.append(self(a.base) if a.exp == -1 else f"_ipow({self(a.base)}, {-int(a.exp)})")
                elif a is sp.S.NegativeOne:
                    num.append("(-1)")
                else:
                    num.append(self(a))
            text = " * ".join(num) if num else "(1)"
            return f"({text} / ({' * '.join(den)}))" if den else f"({text})"
        if e.is_Pow:
            b, x = e.base, e.exp
            if x.is_Integer:
                n = int(x)
                if n == 0:
                    return "(1)"
                return f"_ipow({self(b)}, {n})" if n > 0 else f"(1 / _ipow({self(b)}, {-n}))"
            if x.is_Rational and x.q == 2:
                root = f"_sqrt({self(b)})"
                n = int(x.p)
                return f"_ipow({root}, {n})" if n > 0 else f"(1 / _ipow({root}, {-n}))"
            return f"({self(b)} ** {self(x)})" if x.is_Number else f"(({self(x)}) * ({self(b)}).log()).exp()"
        if self.fun is not None and isinstance(e, AppliedUndef) and e.func == self.fun:
            return f"_F({self(e.args[0])})"
        if self.fun is not None and isinstance(e, sp.Subs):
            d = e.expr
            if (isinstance(d, sp.Derivative) and isinstance(d.expr, AppliedUndef) and d.expr.func == self.fun
                    and len(d.variables) == 1 and len(e.variables) == 1):
                return f"_dF({self(e.point[0])})"
        if isinstance(e, sp.atan2):
            return f"_atan2({self(e.args[0])}, {self(e.args[1])})"
        if isinstance(e, (sp.sin, sp.cos)):
            return f"_{type(e).__name__}({self(e.args[0])})"
        unary = {sp.exp: "exp", sp.log: "log", sp.tan: "tan", sp.asin: "asin",
                 sp.acos: "acos", sp.atan: "atan", sp.sinh: "sinh", sp.cosh: "cosh", sp.tanh: "tanh",
                 sp.erf: "erf"}
        for cls, meth in unary.items():
            if isinstance(e, cls):
                return f"({self(e.args[0])}).{meth}()"
        if isinstance(e, sp.Abs):
            return f"_abs({self(e.args[0])})"
        raise ValueError(f"cannot evaluate {type(e).__name__} in arb ball arithmetic")


def _endpoint_trig(x: Any, fn: str, phase: float) -> Any:
    """sin or cos of a ball from its endpoint values: the hull of fn(lower), fn(upper) and +-1 at
    every extremum (k + phase) pi the ball may contain, intersected with arb's own enclosure.

    Never wider than arb's own midpoint-radius enclosure, and narrower for balls that are wide
    compared with their distance to an extremum: fewer sub-boxes in the checker's bisection next
    to the invariant line alpha = +-pi. Sound: a continuous function on [a, b] takes its extremes
    at the ends or where its derivative vanishes."""
    arb = load_flint().arb
    plain = getattr(x, fn)()
    if x.rad() == 0 or not x.is_finite():
        return plain
    lo, hi = arb(x.lower()), arb(x.upper())
    if not (hi - lo < 2):          # wide balls: arb's own enclosure is as good
        return plain
    out = arb.union(getattr(lo, fn)(), getattr(hi, fn)())
    pi = arb.pi()
    k0 = math.floor(float(x.lower()) / math.pi - phase) - 1
    for k in range(k0, k0 + 4):
        c = pi * (k + phase)
        if not (c < lo or c > hi):   # the extremum may lie in the ball
            out = arb.union(out, getattr(c, fn)())
    return meet(plain, out)


def _sin(x: Any) -> Any:
    return _endpoint_trig(x, "sin", 0.5)


def _cos(x: Any) -> Any:
    return _endpoint_trig(x, "cos", 0.0)


def _abs(x: Any) -> Any:
    arb = load_flint().arb
    if x > 0:
        return x
    if x < 0:
        return -x
    hi = max(abs(x.lower()), abs(x.upper()))
    return arb.union(arb(0), hi)


def compile_arb(exprs: Sequence[sp.Expr], args: Sequence[sp.Symbol], functions: dict | None = None,
                fun: Any = None, printer: type | None = None) -> Callable[..., list]:
    """A Python function of arb balls ``f(*args) -> [expr, ...]`` (common subexpressions once).

    ``fun``: an undefined sympy function whose calls ``fun(x)`` and first derivatives become calls of
    ``functions["_F"]`` and ``functions["_dF"]`` (ball -> ball enclosures). ``printer``: a subclass
    of :class:`ArbPrinter` (default :class:`ArbPrinter`); the helpers it calls that are not in this
    module's environment come in ``functions``.

    Examples
    --------
    >>> from flint import arb
    >>> x = sp.Symbol("x")
    >>> f = compile_arb([sp.Rational(1, 3) * x ** 2, sp.exp(x)], [x])
    >>> a, b = f(arb(0, 1))           # x in [-1, 1]
    >>> bool(a.contains(0)) and bool(a.contains(arb(1) / 3)), bool(b.contains(1)), bool(b.contains(arb(1).exp()))
    (True, True, True)
    """
    names = {s: f"a{i}" for i, s in enumerate(args)}
    pr = (printer or ArbPrinter)(names, fun)
    subs, reduced = sp.cse(list(exprs), symbols=sp.numbered_symbols("t"))
    lines = [f"def _f({', '.join(names[s] for s in args)}):"]
    for sym, sub in subs:
        pr.names[sym] = str(sym)
        lines.append(f"    {sym} = {pr(sub)}")
    lines.append("    return [" + ", ".join(f"_ball({pr(e)})" for e in reduced) + "]")
    flint = load_flint()
    arb = flint.arb
    env: dict[str, Any] = {"_ipow": ipow, "_sqrt": _sqrt, "_abs": _abs, "_sin": _sin, "_cos": _cos,
                           "_atan2": arb.atan2,
                           "_ball": lambda x: x if isinstance(x, arb) else arb(x),
                           **pr.consts, **(functions or {})}
    exec(compile("\n".join(lines), "<bvtheory-arb>", "exec"), env)  # noqa: S102 - code generated from sympy
    return env["_f"]


def float_below(x: Any) -> float:
    """A float <= the exact arb number x (x.lower() or .upper())."""
    v = float(x)
    return math.nextafter(v, -math.inf) if math.isfinite(v) else -math.inf


def float_above(x: Any) -> float:
    v = float(x)
    return math.nextafter(v, math.inf) if math.isfinite(v) else math.inf


def meet(x: Any, y: Any) -> Any:
    """The intersection of two enclosures of the same number (x if y is not finite)."""
    if not y.is_finite():
        return x
    try:
        return x.intersection(y)
    except ValueError:  # disjoint: cannot happen for two true enclosures
        raise ArithmeticError("two enclosures of the same value are disjoint (an arb evaluation is unsound?)") \
            from None



def interval_mul(a: Any, b: Any) -> Any:
    """The product of two balls as intervals: the hull of the endpoint products (a midpoint-radius
    product of two wide balls overestimates, r_a r_b and both cross terms counted in full)."""
    arb = load_flint().arb
    if not isinstance(a, arb) or not isinstance(b, arb):
        return a * b
    if a.rad() == 0 or b.rad() == 0 or not (a.is_finite() and b.is_finite()):
        return a * b
    al, au, bl, bu = a.lower(), a.upper(), b.lower(), b.upper()
    p = [al * bl, al * bu, au * bl, au * bu]
    return arb.union(arb.union(p[0], p[1]), arb.union(p[2], p[3]))


class IntervalProductPrinter(ArbPrinter):
    """:class:`ArbPrinter` with products of two or more factors as interval
    products (:func:`interval_mul`)."""

    def __call__(self, e: sp.Expr) -> str:
        if e.is_Mul and e not in self.names:
            num, den = [], []
            for a in e.args:
                if a.is_Pow and a.exp.is_Integer and a.exp < 0:
                    den.append(self(a.base) if a.exp == -1 else f"_ipow({self(a.base)}, {-int(a.exp)})")
                elif a is sp.S.NegativeOne:
                    num.append("(-1)")
                else:
                    num.append(self(a))
            text = num[0] if num else "(1)"
            for t in num[1:]:
                text = f"_imul({text}, {t})"
            return f"({text} / ({' * '.join(den)}))" if den else f"({text})"
        return super().__call__(e)


def compile_arb_interval(exprs: Sequence[sp.Expr], args: Sequence[sp.Symbol], functions: dict | None = None,
             fun: Any = None) -> Any:
    """:func:`compile_arb` with the interval products of :class:`IntervalProductPrinter`."""
    return compile_arb(exprs, args, {"_imul": interval_mul, **(functions or {})}, fun, printer=IntervalProductPrinter)
