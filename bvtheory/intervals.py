r"""Sound sign proofs for F(s) and F'(s) on an interval, by interval arithmetic.

A fine grid of F' that is negative everywhere does not show that F is decreasing: F may rise
on a sliver between two grid points. :func:`prove_sign` gives a *proof* instead: it covers
[lo, hi] by sub-intervals ("boxes") on each of which an interval enclosure of the function
has the claimed sign, or it returns a point where the claim fails, checked by an interval
evaluation at that point (so the counterexample is as sound as the proof would have been).

Enclosures (mpmath's ``iv`` context, outward rounding at 53 bits). For g = F or g = F' on a
box X = [a, b] with midpoint m, both

* the natural interval extension g(X) (every operation of the sympy tree in interval
  arithmetic), and
* the mean-value form g([m, m]) + g'(X) (X - m) (sound by the mean-value theorem: for s in
  X, g(s) = g(m) + g'(xi)(s - m) for some xi in X)

contain g(X); the bound used is their intersection. The natural extension overestimates by
O(width) (each RBF kernel is bounded on its own), the mean-value form by O(width^2), so
bisection converges fast near a tight spot. A box whose enclosure straddles zero is split at
its midpoint, and the midpoint value is checked: if it already violates the claim, that is
the counterexample. Boxes narrower than ``tol`` are not split further; a few points in them
are tried as counterexamples, and if none fails the claim is reported *undecided* (not
proved, no counterexample), for example F'(s) < 0 where F' touches 0 at one point.

**Up to a zero of any order** (:func:`prove_sign_to_zero`). Where F vanishes at s0 together with
F', ..., F^(m-1) ((4 - s)^2, (3 - s)^3), no bracket around s0 has F' of one sign. If sympy proves
the zero exact (F(c) = 0 at a rational c next to s0, F's floats taken at their binary values) and
F^(m)(c) != 0, Taylor's theorem with the Lagrange remainder, F(s) = F^(m)(xi) (s - c)^m / m!,
gives the sign of F on [c - eps, c) from an interval proof that F^(m) has one sign on
[c - eps, c]; below c - eps F itself is proved. The same exact test turns an undecided sliver
around a touching zero ((s - 2)^2 at 2) into a counterexample with F = 0 there.

**No bound is no counterexample.** A point where g is not a real number (the log of a negative
number, a table outside its readings) refutes the claim. A point whose enclosure has no finite
bound (a network with weights near the largest double overflows) refutes nothing: the claim is
then reported *could not be proved*, with that point, and the bisection stops.

Functions handled: + * powers (integer, 1/2, any constant, s-dependent), exp, log, sqrt, sin,
cos, tan, erf (mpmath ``iv``), the monotone tanh, sinh, atan, asin, acos and the even cosh
(bounds from endpoint values computed at 113 bits and widened by 2^-100 relative: sound as
long as mpmath's functions are accurate to 2^-100 at 113 bits, which they are by design) and
Abs. Anything else (atan2, Piecewise) is refused with a ValueError.

**For developers: the interval backend.** A connection whose expression this prover cannot
bound (a table: a Piecewise; a network: one opaque function node) bounds itself by overriding
:meth:`bvtheory.Connection.enclose` ``(a, b, derivative) -> (lo, hi, s_lo, s_hi)``: sound bounds
of F or F' on [a, b] and, if known, where they are attained (tried as counterexamples before
splitting); infinite (or NaN) bounds where it cannot bound g (an overflow), a ``ValueError`` where
g is not a real number (a table outside its readings). :func:`prove_sign` then runs the same
screen, bisection, counterexample check and certificate on those bounds;
:class:`bvtheory.Tabulated` (exact piece extrema) and :class:`bvtheory.MLP` (interval bound
propagation) implement it, and nothing else is needed for conditions (i) and (iii) of
:func:`bvtheory.check`.

Examples
--------
>>> import bvtheory as bv
>>> p = prove_sign(bv.linear(s0=3.0), 0.0, 2.5, sign=+1)
>>> p.proved, p.margin
(True, 0.5)
>>> q = prove_sign(bv.Connection.from_expr("(s - 1)**2 - 0.01"), 0.0, 2.0, sign=+1)
>>> q.proved, 0.9 < q.counterexample < 1.1
(False, True)
"""

from __future__ import annotations

import contextlib
import functools
import math
from collections.abc import Callable, Iterator, Sequence
from dataclasses import dataclass, field
from typing import Any

import mpmath
import numpy as np
import sympy as sp
from mpmath import iv

from ._validate import shown
from .connection import S_SYM, Connection
from .expressions import numpy_modules
from .files import jsonable
from .integrate import _check_number as _number

#: Default smallest box width (stimulus units): boxes narrower than this are not split. At
#: 1e-9 a claim that fails only on a sliver narrower than a nanounit of stimulus is reported
#: undecided rather than proved, and bisecting [0, 4] down to it takes at most 32 levels.
DEFAULT_TOL = 1e-9
#: Most boxes examined before giving up (the proof is then "undecided: budget exhausted").
#: A smooth 10-kernel RBF needs tens to a few hundred; each costs about a millisecond.
MAX_BOXES = 20_000
#: Points of a cheap floating-point screen tried first: a clear violation there is confirmed
#: by an interval evaluation and returned at once, without bisecting.
SCREEN_POINTS = 65
#: Points tried as counterexamples inside a box that reached the smallest width.
LEAF_POINTS = 9
#: Undecided boxes in which an exact zero (sympy, :func:`exact_zero`) is looked for as a counterexample.
LEAF_EXACT_TRIES = 3
#: Working precision of mpmath's interval context (bits): endpoints are then doubles exactly.
IV_PREC = 53
#: Precision (bits) and relative widening of the endpoint values of the monotone functions
#: that mpmath's ``iv`` lacks (tanh, sinh, atan, asin, acos).
POINT_PREC = 113
POINT_WIDEN = 2.0**-100

_SIGNS = {1: ">", -1: "<"}
#: What an evaluation that gives no finite bound returns (an overflow): neither a proof nor a
#: counterexample there (a claim is "could not be proved", never refuted by it).
UNBOUNDED = object()
#: How a proof on a sympy expression encloses g (``Proof.method``; tables and networks name their own).
DEFAULT_METHOD = "mpmath.iv natural extension intersected with the mean-value form, bisection"
#: Highest derivative order :func:`prove_sign` accepts, and the highest order of a zero that
#: :func:`prove_sign_to_zero` looks for (F = (s0 - s)^m H(s) with m up to this).
MAX_DERIVATIVE = 8
MAX_ZERO_ORDER = 8
#: :func:`prove_sign_to_zero`: the candidate exact zero must lie this close to the given s0
#: (relative), and the Taylor interval [c - eps, c] starts at this eps, shrinking tenfold down to
#: ZERO_EPS_MIN until the sign of the m-th derivative is proved on it.
ZERO_RTOL = 1e-9
#: ... and s0's neighbours up to this many doubles away are tried as exact zeros too.
ZERO_ULPS = 4
ZERO_EPS_START = 1e-2
ZERO_EPS_MIN = 1e-8


class _Names(dict):
    def __missing__(self, k: int) -> str:
        return f"F^({k})(s)"


_NAMES = _Names({0: "F(s)", 1: "F'(s)", 2: "F''(s)"})


# ------------------------------------------------------------------------ interval evaluation


@contextlib.contextmanager
def _iv_precision() -> Iterator[None]:
    """Run with mpmath's interval context at :data:`IV_PREC` bits (restored afterwards)."""
    old = iv.prec
    iv.prec = IV_PREC
    try:
        yield
    finally:
        iv.prec = old


def _point(f: Callable[[Any], Any], a: Any) -> Any:
    """Interval containing f(a) for an mpmath (non-interval) function ``f`` at a double ``a``."""
    with mpmath.workprec(POINT_PREC):
        v = f(mpmath.mpf(a))
        w = abs(v) * POINT_WIDEN + mpmath.mpf(2) ** -1000
        lo, hi = v - w, v + w
    return iv.mpf([lo, hi])


def _monotone(f: Callable[[Any], Any], increasing: bool = True) -> Callable[[Any], Any]:
    def g(x: Any) -> Any:
        a, b = float(x.a), float(x.b)
        if not (math.isfinite(a) and math.isfinite(b)):
            return iv.mpf([-math.inf, math.inf])  # no bound; sound, and rare
        fa, fb = _point(f, a), _point(f, b)
        return iv.mpf([fa.a, fb.b]) if increasing else iv.mpf([fb.a, fa.b])

    return g


def _abs(x: Any) -> Any:
    if x.a >= 0:
        return x
    if x.b <= 0:
        return -x
    return iv.mpf([0, max(-x.a, x.b)])


def _cosh(x: Any) -> Any:
    y = _abs(x)  # cosh is even and increasing on [0, inf)
    return (iv.exp(y) + iv.exp(-y)) / 2


def _bounded_domain(f: Callable[[Any], Any], lo: float, hi: float, name: str) -> Callable[[Any], Any]:
    def g(x: Any) -> Any:
        if x.a < lo or x.b > hi:
            return iv.mpf([-math.inf, math.inf])  # argument may leave the domain: no bound
        return f(x)

    g.__name__ = name
    return g


_FUNCS: dict[Any, Callable[[Any], Any]] = {
    sp.exp: iv.exp, sp.log: iv.log, sp.sin: iv.sin, sp.cos: iv.cos, sp.tan: iv.tan,
    sp.erf: _monotone(mpmath.erf),  # iv.erf raises NoConvergence on intervals (mpmath 1.3)
    sp.tanh: _monotone(mpmath.tanh), sp.sinh: _monotone(mpmath.sinh), sp.atan: _monotone(mpmath.atan),
    sp.asin: _bounded_domain(_monotone(mpmath.asin), -1, 1, "asin"),
    sp.acos: _bounded_domain(_monotone(mpmath.acos, increasing=False), -1, 1, "acos"),
    sp.cosh: _cosh, sp.Abs: _abs,
}


def _const(e: sp.Expr) -> Any:
    if e.is_Integer:
        return iv.mpf(int(e))
    if e.is_Rational:
        return iv.mpf(int(e.p)) / iv.mpf(int(e.q))
    if e.is_Float:
        return iv.mpf(mpmath.mpf(e._mpf_))  # exact at the Float's precision, rounded outward
    if e is sp.pi:
        return iv.pi
    if e is sp.E:
        return iv.e
    raise ValueError(f"the interval prover cannot evaluate the constant {e}")


def _pow_fn(ex: sp.Expr) -> Callable[[Any], Any]:
    if ex.is_Integer:
        n = int(ex)
        if n >= 0:
            return lambda x: x**n
        return lambda x: 1 / x ** (-n)
    if ex == sp.Rational(1, 2):
        return iv.sqrt
    if ex == -sp.Rational(1, 2):
        return lambda x: 1 / iv.sqrt(x)
    c = _const(ex)
    return lambda x: iv.exp(c * iv.log(x))


class _Tape:
    """A sympy expression list compiled into a straight-line program over mpmath intervals.

    Identical subexpressions (sympy hashes them structurally) become one tape entry, so F and
    F' share their exponentials; subtrees free of ``s`` are folded into constants.
    """

    def __init__(self, exprs: Sequence[sp.Expr], var: sp.Symbol = S_SYM):
        self.ops: list[tuple[Callable[..., Any] | None, tuple[int, ...], Any]] = []
        index: dict[sp.Basic, int] = {}
        with _iv_precision():
            self.outputs = [self._visit(sp.sympify(e), var, index) for e in exprs]

    def _emit(self, fn: Callable[..., Any] | None, args: tuple[int, ...], const: Any = None) -> int:
        self.ops.append((fn, args, const))
        return len(self.ops) - 1

    def _visit(self, e: sp.Basic, var: sp.Symbol, index: dict[sp.Basic, int]) -> int:
        if e in index:
            return index[e]
        if e == var:
            i = self._emit(None, (), "var")
        elif var not in e.free_symbols:
            if e.free_symbols:
                raise ValueError(f"the expression has free symbols other than {var}: "
                                 f"{sorted(map(str, e.free_symbols))}")
            i = self._emit(None, (), self._fold(e))
        elif isinstance(e, sp.Add):
            i = self._emit(_sum, tuple(self._visit(a, var, index) for a in e.args))
        elif isinstance(e, sp.Mul):
            i = self._emit(_prod, tuple(self._visit(a, var, index) for a in e.args))
        elif isinstance(e, sp.Pow):
            base, ex = e.args
            if var in ex.free_symbols:
                lg = self._emit(iv.log, (self._visit(base, var, index),))
                prod = self._emit(_prod, (self._visit(ex, var, index), lg))
                i = self._emit(iv.exp, (prod,))
            else:
                i = self._emit(_pow_fn(ex), (self._visit(base, var, index),))
        elif isinstance(e, sp.Function) and e.func in _FUNCS and len(e.args) == 1:
            i = self._emit(_FUNCS[e.func], (self._visit(e.args[0], var, index),))
        else:
            name = getattr(e.func, "__name__", type(e).__name__)
            raise ValueError(f"the interval prover cannot evaluate {name}(...)")
        index[e] = i
        return i

    @staticmethod
    def _fold(e: sp.Basic) -> Any:
        """Interval enclosure of a constant subtree (no variable)."""
        if e.is_Number or e in (sp.pi, sp.E):
            return _const(e)
        args = [_Tape._fold(a) for a in e.args]
        if isinstance(e, sp.Add):
            return _sum(*args)
        if isinstance(e, sp.Mul):
            return _prod(*args)
        if isinstance(e, sp.Pow):
            return _pow_fn(e.args[1])(args[0])
        if isinstance(e, sp.Function) and e.func in _FUNCS and len(args) == 1:
            return _FUNCS[e.func](args[0])
        raise ValueError(f"the interval prover cannot evaluate the constant {e}")

    @functools.cached_property
    def _program(self) -> list[Callable[[list, Any], Any]]:
        """One closure per tape entry, ``f(values so far, x) -> value`` (no per-call dispatch)."""
        return [_closure(fn, args, const) for fn, args, const in self.ops]

    def __call__(self, x: Any) -> list[Any]:
        vals: list[Any] = []
        for f in self._program:
            vals.append(f(vals, x))
        return [vals[j] for j in self.outputs]


def _closure(fn: Callable[..., Any] | None, args: tuple[int, ...], const: Any) -> Callable[[list, Any], Any]:
    """The evaluation of one tape entry as ``f(values so far, x)``."""
    if fn is None:
        if isinstance(const, str):  # the variable

            def var(v: list, x: Any) -> Any:
                return x

            return var

        def constant(v: list, x: Any) -> Any:
            return const

        return constant
    if len(args) == 2 and fn in (_sum, _prod):
        a, b = args
        if fn is _sum:

            def add(v: list, x: Any) -> Any:
                return v[a] + v[b]

            return add

        def mul(v: list, x: Any) -> Any:
            return v[a] * v[b]

        return mul
    if len(args) == 1:
        (a,) = args

        def unary(v: list, x: Any) -> Any:
            return fn(v[a])

        return unary

    def nary(v: list, x: Any) -> Any:
        return fn(*[v[j] for j in args])

    return nary


def _sum(*a: Any) -> Any:
    r = a[0]
    for t in a[1:]:
        r = r + t
    return r


def _prod(*a: Any) -> Any:
    r = a[0]
    for t in a[1:]:
        r = r * t
    return r


@functools.lru_cache(maxsize=256)
def _diff(expr: sp.Expr, order: int) -> sp.Expr:
    """d^order expr / ds^order, cached (F' serves both the F proof's slope and the F' proof)."""
    return expr if order == 0 else sp.diff(_diff(expr, order - 1), S_SYM)


@functools.lru_cache(maxsize=128)
def _tapes(expr: sp.Expr, derivative: int) -> tuple[_Tape, _Tape]:
    """(tape of [g, g'], tape of [g]) for g = d^derivative expr / ds^derivative.

    If g' has a function the prover cannot bound (e.g. sign(...) from Abs), the first tape
    computes [g] only and the mean-value form is skipped.
    """
    g, gp = _diff(expr, derivative), _diff(expr, derivative + 1)
    tape_g = _Tape([g])
    try:
        both = _Tape([g, gp])
    except ValueError:
        both = tape_g
    return both, tape_g


@functools.lru_cache(maxsize=128)
def _float_fn(expr: sp.Expr, derivative: int) -> Callable[[np.ndarray], np.ndarray]:
    """g in floating point (for the screen only; never part of a proof)."""
    g = _diff(expr, derivative)
    f = sp.lambdify(S_SYM, g, numpy_modules(g))
    return lambda s: np.broadcast_to(np.asarray(f(s), float), np.shape(s))


# ------------------------------------------------------------------------ the proof


@dataclass(frozen=True)
class Proof:
    """The outcome of :func:`prove_sign`.

    Attributes
    ----------
    claim : str
        For example ``"F'(s) < 0 for s in [0.3, 3.5]"``.
    lo, hi : float
        The interval.
    sign : {+1, -1}
    derivative : {0, 1}
    proved : bool
        True only if every box of a cover of [lo, hi] has an enclosure of the claimed sign.
    margin : float or None
        The proven bound: min over [lo, hi] of g >= margin > 0 (sign +1) or max g <= margin < 0
        (sign -1); None unless proved.
    counterexample : float or None
        A point where the claim fails, confirmed by an interval evaluation there.
    counterexample_value : (float, float) or None
        The interval enclosure of g at the counterexample (entirely on the wrong side of 0,
        or containing 0 when g is exactly 0 there).
    boxes : tuple of (a, b, bound)
        The proven boxes with the bound on each (lower bound for sign +1, upper for -1).
    undecided : tuple of (a, b)
        Boxes of the smallest width on which neither a proof nor a counterexample was found.
    n_evaluations : int
        Interval evaluations made (boxes examined).
    reason : str
        One plain sentence: what was shown.
    zero : dict
        :func:`prove_sign_to_zero` only: the exact zero ("zero", "zero_float"), its "order" m, the
        Taylor interval and the bounds proved (also in :attr:`certificate`).
    """

    claim: str
    lo: float
    hi: float
    sign: int
    derivative: int
    proved: bool
    margin: float | None
    counterexample: float | None
    counterexample_value: tuple[float, float] | None
    boxes: tuple[tuple[float, float, float], ...] = field(repr=False)
    undecided: tuple[tuple[float, float], ...]
    n_evaluations: int
    reason: str
    method: str = DEFAULT_METHOD
    #: prove_sign_to_zero: the exact zero c, its order m and the Taylor step (else empty)
    zero: dict = field(default_factory=dict, repr=False, compare=False)

    @property
    def certificate(self) -> dict:
        """Compact summary of the cover: number of boxes, narrowest box, margin, the boxes."""
        widths = [b - a for a, b, _ in self.boxes]
        out = {"method": self.method,
               "n_boxes": len(self.boxes), "narrowest_box": min(widths) if widths else None,
               "margin": self.margin, "boxes": [list(b) for b in self.boxes]}
        zero = self.zero
        if zero:  # prove_sign_to_zero: the exact zero and the Taylor step
            out["method"] = str(out["method"]) + "; up to an exact zero c of order m by Taylor with g^(m) of " \
                "one sign next to c"
            out.update(zero)
        return out

    def to_dict(self) -> dict:
        """JSON-safe dict (infinite bounds become None)."""
        return {"claim": self.claim, "interval": [self.lo, self.hi], "sign": self.sign,
                "derivative": self.derivative, "proved": self.proved, "margin": jsonable(self.margin),
                "counterexample": self.counterexample,
                "counterexample_value": None if self.counterexample_value is None
                else [jsonable(v) for v in self.counterexample_value],
                "n_boxes": len(self.boxes), "n_evaluations": self.n_evaluations,
                "undecided": [list(b) for b in self.undecided], "reason": self.reason,
                "certificate": {**self.certificate,
                                "boxes": [[a, b, jsonable(v)] for a, b, v in self.boxes]}}




def has_backend(connection: Any) -> bool:
    """True when ``connection`` bounds itself (:meth:`bvtheory.Connection.enclose`: a table, a
    network) instead of the prover bounding its sympy expression."""
    return isinstance(connection, Connection) and type(connection).enclose is not Connection.enclose


class _Backend:
    """A connection's own enclosure (:meth:`bvtheory.Connection.enclose`) in the tape's calling
    convention: ``backend(X) -> [g(X)]`` for an mpmath interval X, and :meth:`witness`."""

    def __init__(self, connection: Connection, derivative: int):
        self.connection, self.derivative = connection, derivative
        self._last: tuple[float | None, float | None] = (None, None)
        self.method = str(getattr(connection, "enclosure_method", type(connection).__name__ + ".enclose")) \
            + ", bisection"

    def __call__(self, x: Any) -> list[Any]:
        a, b = float(x.a), float(x.b)
        out = self.connection.enclose(a, b, self.derivative)
        assert out is not None
        lo, hi, s_lo, s_hi = out
        if not (lo <= hi):  # NaN bounds: the backend could not bound g here (an overflow): no bound
            self._last = (None, None)
            return [iv.mpf([-math.inf, math.inf])]
        self._last = (s_lo, s_hi)
        return [iv.mpf([lo, hi])]

    def witness(self, sign: int) -> float | None:
        """Where the last enclosure's bound on the wrong side of the claim is attained, if known."""
        return self._last[0] if sign > 0 else self._last[1]


def _expr_of(connection: Any) -> sp.Expr:
    if isinstance(connection, Connection):
        return connection.expr
    if isinstance(connection, sp.Expr):
        extra = connection.free_symbols - {S_SYM}
        if extra:
            raise ValueError(f"`connection` may only use the symbol s, got {sorted(map(str, extra))}")
        return connection
    raise TypeError(f"`connection` must be a Connection or a sympy expression in s, got "
                    f"{type(connection).__name__}")


def prove_sign(connection: Connection | sp.Expr, lo: float, hi: float, *, sign: int = 1,
               derivative: int = 0, tol: float = DEFAULT_TOL, max_boxes: int = MAX_BOXES) -> Proof:
    """Prove sign(g(s)) = ``sign`` for all s in [lo, hi], g = F (``derivative=0``) or F'.

    Parameters
    ----------
    connection : Connection or sympy.Expr
        F, as its sympy expression in :data:`bvtheory.connection.S_SYM`.
    lo, hi : float
        The interval, lo <= hi (lo == hi proves the sign at one point).
    sign : {+1, -1}
        +1 proves g > 0, -1 proves g < 0 (strict).
    derivative : {0, 1}
        0 for F, 1 for F'.
    tol : float
        Smallest box width, > 0 (see :data:`DEFAULT_TOL`).
    max_boxes : int
        Budget of boxes (see :data:`MAX_BOXES`).

    Returns
    -------
    Proof
        ``.proved``, ``.margin``, ``.counterexample``, ``.certificate``.

    Raises
    ------
    ValueError
        If F contains a function the prover cannot bound, or the arguments are invalid.

    Examples
    --------
    >>> import bvtheory as bv
    >>> prove_sign(bv.linear(s0=3.0), 0.0, 4.0, sign=-1, derivative=1).margin
    -1.0
    """
    if not has_backend(connection):
        _expr_of(connection)  # TypeError for anything but a connection or an expression in s
    lo, hi = _number("lo", lo), _number("hi", hi)
    if lo > hi:
        raise ValueError(f"`lo` must be <= `hi`, got lo = {lo}, hi = {hi}")
    if sign not in (1, -1) or isinstance(sign, bool):
        raise ValueError(f"`sign` must be +1 or -1, got {shown(sign)}")
    if derivative not in (0, 1) or isinstance(derivative, bool):
        raise ValueError(f"`derivative` must be 0 or 1, got {shown(derivative)}")
    return _prove(connection, lo, hi, sign=sign, derivative=derivative, tol=tol, max_boxes=max_boxes)


def _prove(connection: Connection | sp.Expr, lo: float, hi: float, *, sign: int, derivative: int, tol: float,
           max_boxes: int) -> Proof:
    """:func:`prove_sign` for any derivative order 0 ... :data:`MAX_DERIVATIVE` (the Taylor step of
    :func:`prove_sign_to_zero` needs the m-th)."""
    expr = None if has_backend(connection) else _expr_of(connection)
    if not 0 <= derivative <= MAX_DERIVATIVE:
        raise ValueError(f"`derivative` must be in [0, {MAX_DERIVATIVE}], got {shown(derivative)}")
    tol = _number("tol", tol)
    if tol <= 0:
        raise ValueError(f"`tol` must be > 0, got {tol}")
    if isinstance(max_boxes, bool) or not isinstance(max_boxes, (int, np.integer)) or max_boxes < 1:
        raise ValueError(f"`max_boxes` must be an integer >= 1, got {shown(max_boxes)}")
    if has_backend(connection):
        assert isinstance(connection, Connection)
        backend = _Backend(connection, derivative)
        claim = f"{_NAMES[derivative]} {_SIGNS[sign]} 0 for s in [{lo:.10g}, {hi:.10g}]"
        g_backend = connection if derivative == 0 else connection.derivative
        with _iv_precision():
            return _Prover(backend, backend, g_backend, lo, hi, sign, derivative, tol, int(max_boxes), claim,
                           backend=backend).run()
    assert expr is not None
    both, tape_g = _tapes(expr, derivative)
    # the screen uses the connection's own compiled F / F' (already built by most callers)
    g_float = (connection if derivative == 0 else connection.derivative) \
        if isinstance(connection, Connection) and derivative <= 1 else _float_fn(expr, derivative)
    claim = f"{_NAMES[derivative]} {_SIGNS[sign]} 0 for s in [{lo:.10g}, {hi:.10g}]"
    with _iv_precision():
        proof = _Prover(both, tape_g, g_float, lo, hi, sign, derivative, tol, int(max_boxes), claim).run()
    if not proof.proved and proof.counterexample is None and proof.undecided:
        # a zero that touches 0 (g = 0 at one point, no sign change) leaves an undecided sliver: if
        # sympy proves g(c) = 0 exactly there, c is the counterexample to the strict claim
        for a, b in proof.undecided[:LEAF_EXACT_TRIES]:
            found = exact_zero(connection, 0.5 * (a + b), derivative=derivative)
            if found is not None and a - tol <= float(found[0]) <= b + tol and lo <= float(found[0]) <= hi:
                c = float(found[0])
                what = _NAMES[derivative].replace("(s)", f"({found[0]})")
                return Proof(claim, lo, hi, sign, derivative, False, None, c, (0.0, 0.0), proof.boxes, (),
                             proof.n_evaluations, f"the claim {claim} fails: {what} = 0 exactly (a zero of order "
                                                  f"{found[1]}, proved by sympy)")
    return proof


class _Prover:
    def __init__(self, both: Any, tape_g: Any, g_float: Callable[[np.ndarray], np.ndarray],
                 lo: float, hi: float, sign: int, derivative: int, tol: float, max_boxes: int, claim: str,
                 backend: _Backend | None = None):
        self.both, self.tape_g, self.g_float, self.backend = both, tape_g, g_float, backend
        self.lo, self.hi, self.sign, self.derivative = lo, hi, sign, derivative
        self.tol, self.max_boxes, self.claim = tol, max_boxes, claim
        self.n_eval = 0

    # a value enclosure v "violates" the claim when it is entirely on the wrong side (or at 0), or
    # when g is not real there (v is None)
    def _violates(self, v: Any) -> bool:
        if v is None:
            return True
        if v is UNBOUNDED:
            return False
        return bool(v.b <= 0) if self.sign > 0 else bool(v.a >= 0)

    def _holds(self, v: Any) -> bool:
        return bool(v.a > 0) if self.sign > 0 else bool(v.b < 0)

    def _at(self, s: float) -> Any:
        """Enclosure of g(s); None where g is not real (log or sqrt of a negative number, a table
        outside its readings...); :data:`UNBOUNDED` where the evaluation gives no finite bound (an
        overflow): that is no counterexample, the claim just cannot be proved there."""
        self.n_eval += 1
        try:
            v = self.tape_g(iv.mpf(s))[0]
        except OverflowError:
            return UNBOUNDED
        except (ArithmeticError, ValueError):
            return None
        if not (math.isfinite(v.a) and math.isfinite(v.b)):
            return UNBOUNDED
        return v

    def _unbounded(self, s: float, boxes: list) -> Proof:
        what = _NAMES[self.derivative].replace("(s)", f"({s:.10g})")
        return self._result(False, boxes, [(s, s)], None, None,
                            f"could not be proved: the interval evaluation of {what} gives no finite bound (it "
                            "overflows), so neither the claim nor a counterexample can be shown there")

    def _enclose(self, a: float, b: float) -> tuple[Any, Any]:
        """(enclosure of g on [a, b], enclosure of g at the midpoint)."""
        self.n_eval += 1
        x = iv.mpf([a, b])
        m = 0.5 * (a + b)
        gm = self._at(m)
        try:
            out = self.both(x)
        except (ArithmeticError, ValueError):  # g not real somewhere on the box: no bound here
            out = [iv.mpf([-math.inf, math.inf])]
        nat = out[0]
        if len(out) > 1 and a < b and gm is not None and gm is not UNBOUNDED:
            mv = gm + out[1] * (x - m)
            lo_, hi_ = max(nat.a, mv.a), min(nat.b, mv.b)
            if lo_ <= hi_:
                nat = iv.mpf([lo_, hi_])
        return nat, gm

    def _result(self, proved: bool, boxes: list, undecided: list, cex: float | None, cex_v: Any,
                reason: str) -> Proof:
        margin = None
        if proved:
            bounds = [v for _, _, v in boxes]
            margin = min(bounds) if self.sign > 0 else max(bounds)
        cv = None if cex_v is None else (float(cex_v.a), float(cex_v.b))
        if cex is not None and cex_v is None:
            cv = (math.nan, math.nan)
        method = DEFAULT_METHOD if self.backend is None else self.backend.method
        return Proof(self.claim, self.lo, self.hi, self.sign, self.derivative, proved, margin, cex, cv,
                     tuple(sorted(boxes)), tuple(sorted(undecided)), self.n_eval, reason, method)

    def _counterexample(self, s: float, v: Any, boxes: list) -> Proof:
        what = _NAMES[self.derivative].replace("(s)", f"({s:.10g})")
        if v is None:
            return self._result(False, boxes, [], s, None, f"the claim {self.claim} fails: {what} is not a real "
                                                           "number (outside the domain of a function in F)")
        return self._result(False, boxes, [], s, v,
                            f"the claim {self.claim} fails: {what} lies in [{float(v.a):.3g}, {float(v.b):.3g}] "
                            f"(interval evaluation at that point)")

    def _screen(self) -> float | None:
        s = np.linspace(self.lo, self.hi, SCREEN_POINTS)
        with np.errstate(all="ignore"):
            g = self.g_float(s)
        bad = ((g <= 0) if self.sign > 0 else (g >= 0)) | np.isnan(g)  # NaN: not real there
        order = np.argsort(self.sign * np.nan_to_num(g, nan=-self.sign * np.inf))
        for i in order[:3]:
            if bad[i]:
                return float(s[i])
        return None

    def run(self) -> Proof:
        boxes: list[tuple[float, float, float]] = []
        s = self._screen()
        if s is not None:
            v = self._at(s)
            if v is UNBOUNDED:
                return self._unbounded(s, boxes)
            if self._violates(v):
                return self._counterexample(s, v, boxes)
        undecided: list[tuple[float, float]] = []
        stack = [(self.lo, self.hi)]
        while stack:
            if self.n_eval >= self.max_boxes:
                undecided.extend(stack)
                return self._result(False, boxes, undecided, None, None,
                                    f"undecided: the claim {self.claim} was neither proved nor refuted "
                                    f"within {self.max_boxes} interval evaluations")
            a, b = stack.pop()
            enc, gm = self._enclose(a, b)
            if self._holds(enc):
                boxes.append((a, b, float(enc.a) if self.sign > 0 else float(enc.b)))
                continue
            m = 0.5 * (a + b)
            if gm is UNBOUNDED:
                return self._unbounded(m, boxes)
            if self._violates(gm):
                return self._counterexample(m, gm, boxes)
            w = None if self.backend is None else self.backend.witness(self.sign)
            if w is not None and a <= w <= b:  # the backend knows where its worst value is
                v = self._at(w)
                if self._violates(v):
                    return self._counterexample(w, v, boxes)
            if b - a <= self.tol or not (a < m < b):
                for t in np.linspace(a, b, LEAF_POINTS):
                    v = self._at(float(t))
                    if v is UNBOUNDED:
                        return self._unbounded(float(t), boxes)
                    if self._violates(v):
                        return self._counterexample(float(t), v, boxes)
                undecided.append((a, b))
                continue
            stack.append((m, b))
            stack.append((a, m))  # left half first: the first counterexample found is leftmost-ish
        if undecided:
            return self._result(False, boxes, undecided, None, None,
                                f"undecided: the claim {self.claim} could not be proved on "
                                f"{len(undecided)} box(es) of width <= {self.tol:g} near s = "
                                f"{undecided[0][0]:.10g}, and no point there violates it")
        return self._result(True, boxes, [], None, None,
                            f"proved: {self.claim} ({len(boxes)} boxes, bound "
                            f"{_NAMES[self.derivative]} {'>=' if self.sign > 0 else '<='} "
                            f"{(min if self.sign > 0 else max)(v for _, _, v in boxes):.6g})")


# ------------------------------------------------------------------------ up to an exact zero


def _exact(expr: sp.Expr) -> sp.Expr:
    """``expr`` with every Float replaced by the rational number it stands for (its binary value),
    so that sympy evaluates it exactly at a rational point."""
    return expr.xreplace({f: sp.Rational(f) for f in expr.atoms(sp.Float)})


def exact_zero(connection: Connection | sp.Expr, s0: float, *, derivative: int = 0) -> tuple[sp.Expr, int] | None:
    """An exact zero c of g = F^(derivative) within :data:`ZERO_RTOL` of ``s0`` and its order m, or None.

    The candidates are the simplest rational and closed form close to ``s0`` (``sympy.nsimplify``),
    the numbers written in F, and ``s0`` and its nearest doubles (exact binary values); c is accepted
    only if sympy *proves* g(c) = 0 exactly (``is_zero`` is True,
    with every Float of F replaced by its exact value), and m is the first k <= :data:`MAX_ZERO_ORDER`
    with g^(k)(c) provably non-zero. Zeros sympy cannot decide (an RBF's, in general) give None.

    Examples
    --------
    >>> import bvtheory as bv
    >>> exact_zero(bv.Connection.from_expr("(3 - s)**3"), 3.0000000000000004)
    (3, 3)
    """
    if has_backend(connection):  # a table or a network: no sympy expression to decide a zero on
        return None
    raw = _diff(_expr_of(connection), int(derivative))
    expr = _exact(raw)
    tol = ZERO_RTOL * max(1.0, abs(float(s0)))
    # candidates: the simplest rational and the simplest closed form near s0 (sqrt(2), pi/2, ...),
    # the numbers written in F (the zero of (3.7 - s)^3 is the double 3.7), s0 and its neighbours
    cands: list[sp.Expr] = []
    for kw in ({"rational": True}, {}, {"constants": [sp.pi, sp.E]}):
        try:
            cands.append(sp.nsimplify(sp.Float(float(s0), 17), tolerance=tol, **kw))
        except (ValueError, TypeError):  # pragma: no cover - nsimplify gives up
            pass
    cands += [sp.Rational(f) for f in raw.atoms(sp.Float) if abs(float(f) - float(s0)) <= tol]
    # the roots of F's polynomial factors ((1.1 pi - s)^3 exp(s): the root 1.1 pi, 1.1 at its binary value)
    for factor in sp.Mul.make_args(expr):
        base = factor.base if isinstance(factor, sp.Pow) and factor.exp.is_Integer else factor
        try:
            if base.is_polynomial(S_SYM) and 0 < sp.degree(base, S_SYM) <= MAX_ZERO_ORDER:
                cands += [r for r in sp.roots(sp.Poly(base, S_SYM)) if r.is_real
                          and abs(float(r) - float(s0)) <= tol]
        except (TypeError, ValueError, sp.PolynomialError, NotImplementedError):
            continue
    x = float(s0)
    for _ in range(ZERO_ULPS):
        x = float(np.nextafter(x, -math.inf))
    for _ in range(2 * ZERO_ULPS + 1):
        cands.append(sp.Rational(x))
        x = float(np.nextafter(x, math.inf))
    for c in dict.fromkeys(cands):
        if abs(float(c) - float(s0)) > tol:
            continue
        try:
            if expr.subs(S_SYM, c).is_zero is not True:
                continue
            g = expr
            for m in range(1, MAX_ZERO_ORDER + 1):
                g = sp.diff(g, S_SYM)
                z = g.subs(S_SYM, c).is_zero
                if z is False:
                    return c, m
                if z is None:
                    break
        except (TypeError, ValueError, ArithmeticError):
            continue
    return None


def prove_sign_to_zero(connection: Connection | sp.Expr, lo: float, s0: float, *, sign: int = 1,
                       derivative: int = 0, tol: float = DEFAULT_TOL, max_boxes: int = MAX_BOXES) -> Proof | None:
    """Prove sign(g(s)) = ``sign`` for s in [lo, c), g = F^(derivative), where c is an exact zero of g
    near ``s0`` (:func:`exact_zero`) of any order m; None if no exact zero is found.

    Near c, Taylor's theorem with the Lagrange remainder and g(c) = ... = g^(m-1)(c) = 0 give
    g(s) = g^(m)(xi) (s - c)^m / m! for some xi in (s, c): so g has the sign of
    (-1)^m g^(m) on [c - eps, c) once g^(m) is proved to have one sign on [c - eps, c] (intervals,
    :func:`prove_sign`); below c - eps, g is proved directly. Zeros of higher order ((4 - s)^2,
    (3 - s)^3) are then as provable as simple ones, which the bracket proof of
    :func:`bvtheory.check` (F' < 0 across the zero) cannot do.

    Returns
    -------
    Proof or None
        ``proved`` with the claim "g(s) > 0 for s in [lo, c)"; not proved with the failed part's
        counterexample or reason.

    Examples
    --------
    >>> import bvtheory as bv
    >>> p = prove_sign_to_zero(bv.Connection.from_expr("(4 - s)**2"), 0.3, 4.0)
    >>> p.proved, p.certificate["zero"], p.certificate["order"]
    (True, '4', 2)
    """
    lo, s0 = _number("lo", lo), _number("s0", s0)
    if sign not in (1, -1) or isinstance(sign, bool):
        raise ValueError(f"`sign` must be +1 or -1, got {shown(sign)}")
    found = exact_zero(connection, s0, derivative=derivative)
    if found is None:
        return None
    c, m = found
    cf = float(c)
    hi = cf if sp.Rational(cf) >= c else float(np.nextafter(cf, math.inf))
    name = _NAMES[derivative].replace("(s)", "")
    claim = f"{name}(s) {_SIGNS[sign]} 0 for s in [{lo:.10g}, {c}), {c} an exact zero of order {m} of {name}"
    want = sign * (-1) ** m  # the sign g^(m) must have on [c - eps, c]
    near = None
    eps = ZERO_EPS_START * max(1.0, abs(cf))
    while eps >= ZERO_EPS_MIN * max(1.0, abs(cf)):
        a = max(lo, hi - eps)
        near = _prove(connection, a, hi, sign=want, derivative=derivative + m, tol=tol, max_boxes=max_boxes)
        if near.proved or near.counterexample is not None and near.counterexample >= cf - ZERO_EPS_MIN:
            break
        eps /= 10
    assert near is not None
    if not near.proved:
        return _combined(claim, lo, cf, sign, derivative, False, [near], c, m, a,
                         f"the sign of {_NAMES[derivative + m]} next to the zero {c} was not proved: {near.reason}")
    parts = [near]
    if a > lo:
        below = _prove(connection, lo, a, sign=sign, derivative=derivative, tol=tol, max_boxes=max_boxes)
        parts.append(below)
        if not below.proved:
            return _combined(claim, lo, cf, sign, derivative, False, parts, c, m, a, below.reason, below)
    return _combined(claim, lo, cf, sign, derivative, True, parts, c, m, a,
                     f"proved: {claim} ({name} proved on [{lo:.10g}, {a:.10g}]; on [{a:.10g}, {c}) by Taylor: "
                     f"{name}(s) = {_NAMES[derivative + m].replace('(s)', '')}(xi) (s - {c})^{m}/{m}!, and "
                     f"{_NAMES[derivative + m]} {_SIGNS[want]} 0 there)")


def _combined(claim: str, lo: float, hi: float, sign: int, derivative: int, proved: bool, parts: list[Proof],
              c: sp.Expr, m: int, a: float, reason: str, failed: Proof | None = None) -> Proof:
    boxes = tuple(b for p in parts for b in p.boxes)
    below = [p for p in parts if p.derivative == derivative]
    # the bound proved below c - eps (g tends to 0 at c, so there is no positive bound on all of [lo, c))
    margin = below[0].margin if proved and below else None
    cex = failed or (parts[0] if not parts[0].proved else None)
    zero = {"zero": str(c), "zero_float": float(c), "order": m, "taylor_interval": [a, parts[0].hi],
            "taylor_derivative": derivative + m, "taylor_margin": parts[0].margin,
            "margin_below": below[0].margin if below else None}
    proof = Proof(claim, lo, hi, sign, derivative, proved, margin,
                  None if cex is None else cex.counterexample, None if cex is None else cex.counterexample_value,
                  boxes, () if cex is None else cex.undecided, sum(p.n_evaluations for p in parts), reason,
                  zero=zero)
    return proof
