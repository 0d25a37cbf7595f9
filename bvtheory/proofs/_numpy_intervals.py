r"""A vectorised NumPy interval backend with outward rounding, compiled from sympy expressions.

An interval is a pair of float64 arrays ``(lo, hi)`` of one shape (one box per element); every
operation returns a pair that contains the exact real result of the operation applied to every
pair of reals in its arguments.

**Rounding (what soundness rests on).**

* ``+ - * /`` and ``sqrt`` are correctly rounded in IEEE 754 binary64 with round-to-nearest (the
  mode NumPy runs in; nothing here changes it), so the exact result lies within half an ulp of the
  computed one: one ``np.nextafter`` step outwards on each bound (:func:`down`, :func:`up`) makes
  the bound sound. Negation, ``abs`` and comparisons are exact.
* ``exp, log, sin, cos, atan2, tanh, erf`` and ``pow`` with a non-half-integer exponent come from
  the C library (glibc) or SciPy, whose error bounds are *measured*, not proven (glibc's manual
  lists at most 1-2 ulps for these on x86-64). Their bounds are widened by a relative
  :data:`REL` = 2^-40 (about 8000 ulps) plus an absolute :data:`ABS` = 2^-1022 (the smallest normal
  number, which covers results that underflow to zero or a subnormal). This is an assumption, and
  it is stated in every proof's hypotheses.
* Monotone functions (exp, log, sqrt, tanh, erf, odd and positive powers) are evaluated at the
  endpoints. ``sin``/``cos`` take the endpoint values and add +-1 wherever an extremum k pi/2 may
  lie in the argument (the candidate points k pi/2 are enclosed with an interval pi, so the test is
  exact for every argument size); an argument wider than 2 pi gives [-1, 1].
* A divisor containing 0 gives the whole line [-inf, inf]; a result that is NaN (e.g. inf - inf)
  is kept as NaN, and callers treat a NaN bound as "unknown: may be anywhere, may exit".
* ``atan2(y, x)`` on a box: off the branch cut (the box avoids {x <= 0, y = 0}) the range is
  spanned by the corner values; a box that meets the cut but not the origin is evaluated on the
  branch (0, 2 pi) (corner values below zero raised by an interval 2 pi), which encloses the
  principal value modulo 2 pi; a box containing the origin gives [-pi, pi]. :func:`atan2` reports
  which boxes met the cut, because the principal atan2 jumps there, so a mean-value form (which
  needs a derivative) is not valid across it. Angles are therefore enclosed *modulo 2 pi*.
* ``sqrt`` and ``log`` of an argument interval that reaches below zero are evaluated on its part
  in their domain: sound for expressions that are real on the whole box (every sqrt in the
  vehicle's map is of a sum of squares); an argument entirely below zero gives NaN.
* A divided difference g[a, b] = (g(a) - g(b))/(a - b) (a node with an ``enclosure_expr``, see
  :class:`bvtheory.proofs._reduced_map.DividedDifference`) is enclosed by g'(hull(a, b)), its partial
  derivatives by g''(hull(a, b))/2: the mean-value theorem in integral form. A node with four
  arguments (a_x, b_x, a_y, b_y) (:class:`bvtheory.proofs._reduced_map.SegmentGradient`) gets the two hulls
  of (a_x, b_x) and (a_y, b_y), i.e. a box holding the segment from b to a.
* Constants: floats are exact; a rational or symbolic constant (1/3, pi) is enclosed by its two
  neighbouring floats.

**The protocol (for developers).** An interval backend implements, for pairs ``(lo, hi)``:
``add, sub, neg, mul, div, sqr, pow, exp, log, sqrt, sin, cos, atan2, abs, tanh, erf`` with the
containment property above, plus ``const(value)`` (an enclosure of a sympy number). :func:`compile`
then turns any list of sympy expressions into a :class:`Program` that evaluates them on arrays
of boxes; the prover uses nothing else. A second backend (for example ball arithmetic) only needs
these functions to run the same programs.

Examples
--------
>>> import sympy as sp
>>> x = sp.Symbol("x")
>>> prog = compile([sp.exp(x) - x**2], [x])
>>> outputs, met_cut = prog([np.array([0.0])], [np.array([1.0])])
>>> (lo, hi), = outputs      # exp(x) - x^2 on [0, 1] takes the values [1, e - 1]
>>> bool(lo[0] <= 1.0 and hi[0] >= np.e - 1), bool(met_cut[0])
(True, False)
"""

from __future__ import annotations

import functools
import math
from collections.abc import Callable, Sequence
from fractions import Fraction
from typing import Any

import numpy as np
import sympy as sp

Pair = tuple[np.ndarray, np.ndarray]

#: Relative widening of the libm/SciPy functions' bounds (glibc's error bounds are measured).
REL = 2.0**-40
#: Absolute widening of the same (the smallest normal float: covers underflow to 0/subnormals).
ABS = 2.0**-1022
_INF = math.inf

#: Enclosures of pi and 2 pi (float(pi) is below pi, so its successor is above).
PI_LO = math.pi
PI_HI = math.nextafter(math.pi, _INF)
TWO_PI_LO = 2 * PI_LO
TWO_PI_HI = 2 * PI_HI


def down(x: np.ndarray) -> np.ndarray:
    """The next float towards -inf (a sound lower bound of a round-to-nearest result)."""
    return np.nextafter(x, -_INF)


def up(x: np.ndarray) -> np.ndarray:
    """The next float towards +inf."""
    return np.nextafter(x, _INF)


def _wlo(x: np.ndarray) -> np.ndarray:
    """Lower bound of a libm result: widened by REL relative and ABS absolute."""
    return x - (np.abs(x) * REL + ABS)


def _whi(x: np.ndarray) -> np.ndarray:
    return x + (np.abs(x) * REL + ABS)


# ------------------------------------------------------------------------ arithmetic


def add(a: Pair, b: Pair) -> Pair:
    return down(a[0] + b[0]), up(a[1] + b[1])


def sub(a: Pair, b: Pair) -> Pair:
    return down(a[0] - b[1]), up(a[1] - b[0])


def neg(a: Pair) -> Pair:
    return -a[1], -a[0]


def scale(c: float, a: Pair) -> Pair:
    """c * a for an exact float c."""
    if c >= 0:
        return down(c * a[0]), up(c * a[1])
    return down(c * a[1]), up(c * a[0])


def shift(c: float, a: Pair) -> Pair:
    """c + a for an exact float c."""
    return down(c + a[0]), up(c + a[1])


def mul(a: Pair, b: Pair) -> Pair:
    p1, p2, p3, p4 = a[0] * b[0], a[0] * b[1], a[1] * b[0], a[1] * b[1]
    lo = np.minimum(np.minimum(p1, p2), np.minimum(p3, p4))
    hi = np.maximum(np.maximum(p1, p2), np.maximum(p3, p4))
    return down(lo), up(hi)


def recip(a: Pair) -> Pair:
    """1 / a; the whole line where a contains 0."""
    zero = (a[0] <= 0) & (a[1] >= 0)
    with np.errstate(divide="ignore", invalid="ignore"):
        lo, hi = down(1.0 / a[1]), up(1.0 / a[0])
    return np.where(zero, -_INF, lo), np.where(zero, _INF, hi)


def div(a: Pair, b: Pair) -> Pair:
    return mul(a, recip(b))


def sqr(a: Pair) -> Pair:
    l2, h2 = a[0] * a[0], a[1] * a[1]
    lo = np.where(a[0] >= 0, l2, np.where(a[1] <= 0, h2, 0.0))
    hi = np.maximum(l2, h2)
    return np.maximum(down(lo), 0.0), up(hi)


def ipow(a: Pair, n: int) -> Pair:
    """a**n for an integer n (by repeated squaring: every step is a sound interval operation)."""
    if n == 0:
        one = np.ones_like(a[0])
        return one, one.copy()
    if n < 0:
        return recip(ipow(a, -n))
    if n == 1:
        return a
    if n % 2 == 0:
        return sqr(ipow(a, n // 2))
    return mul(a, ipow(a, n - 1))


def sqrt(a: Pair) -> Pair:
    with np.errstate(invalid="ignore"):
        lo = np.maximum(down(np.sqrt(np.maximum(a[0], 0.0))), 0.0)
        hi = up(np.sqrt(a[1]))
    return lo, hi


def fpow(a: Pair, p: float) -> Pair:
    """a**p for a real constant p that is not an integer or half-integer (base must be >= 0)."""
    with np.errstate(all="ignore"):
        b = np.maximum(a[0], 0.0)
        e1, e2 = np.power(b, p), np.power(a[1], p)
        lo, hi = (e1, e2) if p > 0 else (e2, e1)
        lo, hi = np.maximum(_wlo(lo), 0.0), _whi(hi)
        if p < 0:
            hi = np.where(b <= 0, _INF, hi)
    return lo, hi


def exp(a: Pair) -> Pair:
    with np.errstate(over="ignore"):
        return np.maximum(_wlo(np.exp(a[0])), 0.0), _whi(np.exp(a[1]))


def log(a: Pair) -> Pair:
    with np.errstate(divide="ignore", invalid="ignore"):
        lo = np.where(a[0] <= 0, -_INF, _wlo(np.log(np.maximum(a[0], 0.0))))
        hi = _whi(np.log(a[1]))
    return lo, hi


def tanh(a: Pair) -> Pair:
    return np.maximum(_wlo(np.tanh(a[0])), -1.0), np.minimum(_whi(np.tanh(a[1])), 1.0)


def erf(a: Pair) -> Pair:
    from scipy.special import erf as _erf

    return np.maximum(_wlo(_erf(a[0])), -1.0), np.minimum(_whi(_erf(a[1])), 1.0)


def abs_(a: Pair) -> Pair:
    lo = np.where(a[0] >= 0, a[0], np.where(a[1] <= 0, -a[1], 0.0))
    return lo, np.maximum(np.abs(a[0]), np.abs(a[1]))


def _has_point(a: Pair, k: np.ndarray) -> np.ndarray:
    """Whether k pi/2 (k integer array) may lie in [lo, hi], with pi enclosed in [PI_LO, PI_HI]."""
    c_lo = np.where(k >= 0, k * (PI_LO / 2), k * (PI_HI / 2))  # k*pi/2 in [c_lo, c_hi] (halving exact)
    c_hi = np.where(k >= 0, k * (PI_HI / 2), k * (PI_LO / 2))
    return (down(c_lo) <= a[1]) & (up(c_hi) >= a[0])


def _trig(a: Pair, f: Callable[[np.ndarray], np.ndarray], max_k: int) -> Pair:
    """sin (max_k = 1: maxima at pi/2 + 2 pi m) or cos (max_k = 0: maxima at 2 pi m)."""
    lo, hi = a
    with np.errstate(invalid="ignore"):
        v1, v2 = f(lo), f(hi)
    rlo, rhi = _wlo(np.minimum(v1, v2)), _whi(np.maximum(v1, v2))
    wide = ~(hi - lo < 6.0)  # wider than 2 pi (6 < 2 pi leaves a margin); NaN -> wide
    with np.errstate(invalid="ignore"):
        k0 = np.floor(np.where(wide, 0.0, lo) / (np.pi / 2)) - 1
    for j in range(6):  # candidates k0 .. k0+5 cover [lo, hi] of width < 6 < 4 * pi/2 with margin
        k = k0 + j
        inside = _has_point(a, k)
        kk = np.mod(k - max_k, 4)  # 0: a maximum (+1), 2: a minimum (-1)
        rhi = np.where(inside & (kk == 0), 1.0, rhi)
        rlo = np.where(inside & (kk == 2), -1.0, rlo)
    rlo = np.where(wide, -1.0, np.maximum(rlo, -1.0))
    rhi = np.where(wide, 1.0, np.minimum(rhi, 1.0))
    nan = np.isnan(lo) | np.isnan(hi)
    return np.where(nan, np.nan, rlo), np.where(nan, np.nan, rhi)


def sin(a: Pair) -> Pair:
    return _trig(a, np.sin, 1)


def cos(a: Pair) -> Pair:
    return _trig(a, np.cos, 0)


def atan2(y: Pair, x: Pair) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """atan2 on boxes: (lo, hi, met_cut) (see the module doc; angles enclosed modulo 2 pi)."""
    ylo, yhi = y
    xlo, xhi = x
    origin = (xlo <= 0) & (xhi >= 0) & (ylo <= 0) & (yhi >= 0)
    cut = (xlo <= 0) & (ylo <= 0) & (yhi >= 0)
    with np.errstate(invalid="ignore"):
        c = [np.arctan2(yy, xx) for yy in (ylo, yhi) for xx in (xlo, xhi)]
    # off the cut the corners' principal values span the range
    lo = np.minimum(np.minimum(c[0], c[1]), np.minimum(c[2], c[3]))
    hi = np.maximum(np.maximum(c[0], c[1]), np.maximum(c[2], c[3]))
    # on the cut (not the origin): the branch (0, 2 pi); a corner with y = 0, x < 0 is pi there
    c2lo = [np.where(cc < 0, cc + TWO_PI_LO, cc) for cc in c]
    c2hi = [np.where(cc < 0, cc + TWO_PI_HI, cc) for cc in c]
    c2lo = [np.where((cc == -math.pi), PI_LO, cc) for cc in c2lo]
    lo2 = np.minimum(np.minimum(c2lo[0], c2lo[1]), np.minimum(c2lo[2], c2lo[3]))
    hi2 = np.maximum(np.maximum(c2hi[0], c2hi[1]), np.maximum(c2hi[2], c2hi[3]))
    lo = np.where(cut, lo2, lo)
    hi = np.where(cut, hi2, hi)
    lo = np.where(origin, -PI_HI, _wlo(lo))
    hi = np.where(origin, PI_HI, _whi(hi))
    nan = np.isnan(ylo) | np.isnan(yhi) | np.isnan(xlo) | np.isnan(xhi)
    return np.where(nan, np.nan, lo), np.where(nan, np.nan, hi), cut | nan


def const(value: sp.Expr) -> tuple[float, float]:
    """An enclosure [lo, hi] of a sympy number by floats."""
    if isinstance(value, sp.Float) and value._prec <= 53:
        v = float(value)
        return v, v
    if value.is_Rational:
        q = Fraction(int(value.p), int(value.q))
        v = float(q)
        if Fraction(v) == q:
            return v, v
        return (math.nextafter(v, -_INF), v) if Fraction(v) > q else (v, math.nextafter(v, _INF))
    v = float(sp.N(value, 30))
    return math.nextafter(v, -_INF), math.nextafter(v, _INF)


# ------------------------------------------------------------------------ the compiler


class Program:
    """Interval evaluation of a list of sympy expressions (see :func:`compile`).

    Calling ``prog(lo, hi)`` with one array per input symbol (same shape) returns
    ``(outputs, met_cut)``: ``outputs`` a list of ``(lo, hi)`` pairs, ``met_cut`` a bool array: a
    box on which some atan2 met its branch cut (its angle outputs hold modulo 2 pi only).
    """

    def __init__(self, inputs: Sequence[sp.Symbol], exprs: Sequence[sp.Expr]):
        self.inputs = tuple(inputs)
        self.exprs = tuple(exprs)
        self.tape: list[tuple[Any, ...]] = []
        self._slot: dict[sp.Expr, int] = {}
        for i, s in enumerate(self.inputs):
            self._slot[s] = i
        self._n = len(self.inputs)
        self._tables: dict[tuple, Table] = {}
        self._hulls: dict[tuple[int, int], int] = {}
        self.outputs = [self._emit(e) for e in self.exprs]

    def _table(self, op: tuple, vals: list) -> Table:
        cls, pslots, syms = op[1], op[3], op[4]
        values = []
        for ps in pslots:
            lo, hi = vals[ps]
            v = float(np.asarray(lo).flat[0])
            if not (np.all(lo == v) and np.all(hi == v)):
                raise ValueError(f"the parameters of {cls.__name__} must be the same point for every box")
            values.append(v)
        key = (cls, tuple(values))
        if key not in self._tables:
            self._tables[key] = Table(cls, syms, values)
        return self._tables[key]

    @property
    def n_ops(self) -> int:
        """Instructions on the tape (after sharing identical sub-expressions)."""
        return len(self.tape)

    def _new(self, op: Any) -> int:
        self.tape.append(op)
        self._n += 1
        return self._n - 1

    def _emit(self, e: sp.Expr) -> int:  # noqa: C901 (one branch per node type)
        slot: int | None
        if e in self._slot:
            return self._slot[e]
        if e.is_Number or e.is_NumberSymbol:
            lo, hi = const(e)
            slot = self._new(("const", lo, hi))
        elif isinstance(e, sp.Symbol):
            raise ValueError(f"symbol {e} is not an input of the interval program")
        elif isinstance(e, sp.Add):
            coeff, terms = e.as_coeff_add()
            args = [self._emit(t) for t in terms]
            slot = args[0]
            for a in args[1:]:
                slot = self._new(("add", slot, a))
            if coeff != 0:
                lo, hi = const(coeff)
                slot = self._new(("shift", lo, hi, slot))
        elif isinstance(e, sp.Mul):
            coeff, factors = e.as_coeff_mul()
            num = [f for f in factors if not (f.is_Pow and f.exp.is_Number and f.exp < 0)]
            den = [1 / f for f in factors if f.is_Pow and f.exp.is_Number and f.exp < 0]
            slot = None
            for f in num:
                s = self._emit(f)
                slot = s if slot is None else self._new(("mul", slot, s))
            dslot = None
            for f in den:
                s = self._emit(f)
                dslot = s if dslot is None else self._new(("mul", dslot, s))
            if slot is None:
                slot = self._emit(sp.Integer(1))
            if dslot is not None:
                slot = self._new(("div", slot, dslot))
            if coeff == -1:
                slot = self._new(("neg", slot))
            elif coeff != 1:
                lo, hi = const(coeff)
                slot = self._new(("scale", lo, hi, slot))
        elif isinstance(e, sp.Pow):
            base, ex = e.args
            if not ex.is_Number:
                slot = self._emit(sp.exp(ex * sp.log(base)))
            elif ex.is_Integer:
                n = int(ex)
                b = self._emit(base)
                slot = self._new(("ipow", n, b))
            elif ex == sp.Rational(1, 2) or ex == sp.Rational(-1, 2):
                slot = self._new(("sqrt", self._emit(base)))
                if ex < 0:
                    slot = self._new(("recip", slot))
            elif (2 * ex).is_Integer:
                half = self._new(("sqrt", self._emit(base)))
                slot = self._new(("ipow", int(2 * ex), half))
            else:
                lo, hi = const(ex)
                if lo != hi:
                    raise ValueError(f"exponent {ex} is not a float: the interval backend needs exact exponents")
                slot = self._new(("fpow", lo, self._emit(base)))
        elif getattr(e, "policy_node", None) is not None:  # a network policy's output (or derivative) node
            prog, i, a, b = e.policy_node
            slot = self._new(("net", prog, i, a, b, self._emit(e.args[0]), self._emit(e.args[1])))
        elif getattr(e, "policy_diagonal", None) is not None:  # a network's output at equal readings
            prog, i, k = e.policy_diagonal
            slot = self._new(("dnet", prog, i, k, self._emit(e.args[0])))
        elif getattr(e, "mean_value_of", None) is not None:  # g(s) in g(c) + g'(s) (s - c), c the centre
            g = e.mean_value_of
            h = sp.Dummy("h", real=True)
            sub = Program((h,), [g(h), sp.diff(g(h), h)])
            slot = self._new(("mv", sub, self._emit(e.args[0])))
        elif getattr(e, "interval_expr", None) is not None:  # a node with its own interval expression
            slot = self._emit(e.interval_expr())
        elif getattr(e, "enclosure_expr", None) is not None:  # a divided difference g[a, b]
            # one hull per pair of arguments: g[a, b] has one, a segment mean of a gradient two
            hs = []
            for i in range(0, len(e.args), 2):
                a, b = self._emit(e.args[i]), self._emit(e.args[i + 1])
                # one slot per hull (hull(a, a) is a; hull(a, b) = hull(b, a)): the nodes of one
                # segment share it, and a network's propagation over it runs once
                hull = a if a == b else self._hulls.get((min(a, b), max(a, b)), -1)
                if hull < 0:
                    hull = self._hulls[(min(a, b), max(a, b))] = self._new(("hull", a, b))
                h = sp.Dummy("hull", real=True)
                self._slot[h] = hull
                hs.append(h)
            slot = self._emit(e.enclosure_expr(*hs))
        elif getattr(e, "derivative_expr", None) is not None:  # a tabulated univariate g^(k)(s)
            var = e.g.variables[0]
            syms = tuple(sorted(e.g.expr.free_symbols - {var}, key=str))
            missing = [p for p in syms if p not in self._slot or self._slot[p] >= len(self.inputs)]
            if missing:
                raise ValueError(f"the parameters {missing} of {e.func.__name__} must be program inputs")
            slot = self._new(("table", e.func, self._emit(e.args[0]), tuple(self._slot[p] for p in syms), syms))
        elif isinstance(e, sp.atan2):
            slot = self._new(("atan2", self._emit(e.args[0]), self._emit(e.args[1])))
        elif type(e) in _UNARY:
            slot = self._new((_UNARY[type(e)], self._emit(e.args[0])))
        else:
            raise ValueError(f"the interval backend cannot evaluate {_node_name(e)}")
        assert slot is not None
        self._slot[e] = slot
        return slot

    @functools.cached_property
    def _containing(self) -> dict[tuple, tuple[int, tuple[int, int], bool]]:
        """The network enclosures over (s_l, s_r) whose program also encloses the same (smooth)
        network over (s_l, hull(s_r, s_l)), a box that contains it
        (both from one order-2 pass: :meth:`bvtheory.network.Program.enclose_pair`): key -> the
        hull's slot and its arguments."""
        from ..network import smooth

        n_in = len(self.inputs)
        hulls = {(op[1], op[2]): n_in + t for t, op in enumerate(self.tape) if op[0] == "hull"}
        nets = {(id(op[1]), op[5], op[6]) for op in self.tape if op[0] == "net"}
        diagonals = {(id(op[1]), op[4]) for op in self.tape if op[0] == "dnet"}
        diagonals |= {(id(d[1]), op[2]) for op in self.tape if op[0] == "mv" for d in op[1].tape if d[0] == "dnet"}
        out: dict[tuple, tuple[int, tuple[int, int], bool]] = {}
        for op in self.tape:
            if op[0] != "net" or not smooth(op[1]):
                continue
            key = (id(op[1]), op[5], op[6])
            for hk in ((op[6], op[5]), (op[5], op[6])):
                if (id(op[1]), op[5], hulls.get(hk, -1)) in nets and key not in out:
                    out[key] = (hulls[hk], hk, DIAGONAL_IN_PAIR and (id(op[1]), op[5]) in diagonals)
        return out

    def __call__(self, lo: Sequence[np.ndarray], hi: Sequence[np.ndarray],
                 known: dict | None = None) -> tuple[list[Pair], np.ndarray]:
        if len(lo) != len(self.inputs) or len(hi) != len(self.inputs):
            raise ValueError(f"expected {len(self.inputs)} input arrays, got {len(lo)}/{len(hi)}")
        shape = np.broadcast_shapes(*(np.shape(v) for v in (*lo, *hi)))
        vals: list[Any] = [(np.broadcast_to(np.asarray(a, float), shape), np.broadcast_to(np.asarray(b, float), shape))
                           for a, b in zip(lo, hi)]
        cut = np.zeros(shape, bool)
        cache: dict[tuple, Any] = dict(known or {})
        for op in self.tape:
            kind = op[0]
            if kind == "add":
                v = add(vals[op[1]], vals[op[2]])
            elif kind == "mul":
                a, b = op[1], op[2]
                v = sqr(vals[a]) if a == b else mul(vals[a], vals[b])
            elif kind == "div":
                v = div(vals[op[1]], vals[op[2]])
            elif kind == "neg":
                v = neg(vals[op[1]])
            elif kind == "scale":
                c_lo, c_hi, a = op[1], op[2], op[3]
                v = scale(c_lo, vals[a]) if c_lo == c_hi else mul((np.full(shape, c_lo), np.full(shape, c_hi)), vals[a])
            elif kind == "shift":
                c_lo, c_hi, a = op[1], op[2], op[3]
                v = (down(c_lo + vals[a][0]), up(c_hi + vals[a][1]))
            elif kind == "const":
                v = (np.full(shape, op[1]), np.full(shape, op[2]))
            elif kind == "ipow":
                v = ipow(vals[op[2]], op[1])
            elif kind == "fpow":
                v = fpow(vals[op[2]], op[1])
            elif kind == "table":
                v = self._table(op, vals)(vals[op[2]])
            elif kind == "net":
                v = _network_node(op, vals, cache, shape, self._containing)
            elif kind == "dnet":
                v = _diagonal_node(op, vals, cache, shape)
            elif kind == "mv":   # (with the diagonals over its argument and at its centre already enclosed here)
                over, at_c = ({(k[0], "diagonal", 0): e for k, e in cache.items()
                               if k[1:] == (what, op[2]) and np.shape(vals[op[2]][0]) == shape}
                              for what in ("diagonal", "diagonal centre"))
                v = _mean_value(op[1], vals[op[2]], over, at_c)
            elif kind == "hull":
                a, b = vals[op[1]], vals[op[2]]
                v = (np.minimum(a[0], b[0]), np.maximum(a[1], b[1]))
            elif kind == "atan2":
                lo_, hi_, c = atan2(vals[op[1]], vals[op[2]])
                cut |= c
                v = (lo_, hi_)
            else:
                v = _FUNCS[kind](vals[op[1]])
            vals.append(v)
        return [vals[s] for s in self.outputs], cut


#: (a, b) of d^(a+b) / ds_l^a ds_r^b -> the Hessian entry (j, k) of a network's enclosure.
_HESS_ENTRY = {(2, 0): (0, 0), (1, 1): (0, 1), (0, 2): (1, 1)}
#: Whether a pair's order-2 pass over the containing box (s_l, hull(s_r, s_l)) also encloses the
#: network's outputs at equal readings over s in s_l (the direction (1, 1) as one more column:
#: :meth:`bvtheory.network.Program.enclose_pair`) for the program's W(s, s) over the same slot
#: (read when a program first meets its pairs, and by the compiled engine when it writes a map's C;
#: False: W(s, s) by its own order-2 pass in both engines).
DIAGONAL_IN_PAIR = True


def _network_node(op: tuple, vals: list, cache: dict, shape: tuple, containing: dict | None = None) -> Pair:
    """A network policy's output i (or its derivative d^(a+b)/ds_l^a ds_r^b) over the boxes of
    readings (s_l, s_r): from the network's own interval bound propagation
    (:meth:`bvtheory.network.Program.enclose_derivatives`: value, gradient, Hessian, rounding
    covered), one propagation per pair of reading slots and call; where ``containing`` names the
    pair's hull (s_l, hull(a, b)), with the enclosure over that box
    (:meth:`bvtheory.network.Program.enclose_pair`). NaN: unknown."""
    _, prog, i, a, b, sl, sr = op
    key = (id(prog), sl, sr)
    enc = cache.get(key)
    if enc is None:
        def boxes(L: Pair, R: Pair) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
            lo = np.stack([np.broadcast_to(L[0], shape).ravel(), np.broadcast_to(R[0], shape).ravel()], axis=1)
            hi = np.stack([np.broadcast_to(L[1], shape).ravel(), np.broadcast_to(R[1], shape).ravel()], axis=1)
            return lo, hi, np.asarray(~(lo <= hi).all(axis=1))

        def nan_where(bad: np.ndarray, enc: tuple) -> tuple:
            return tuple(np.where(bad.reshape((-1,) + (1,) * (e.ndim - 1)), np.nan, e) for e in enc)

        lo, hi, bad = boxes(vals[sl], vals[sr])
        within = None if containing is None else containing.get(key)
        skey = None if within is None else (id(prog), sl, within[0])
        if within is not None and skey not in cache:   # with the containing box's (computed here)
            hk = within[1]
            h = (np.minimum(vals[hk[0]][0], vals[hk[1]][0]), np.maximum(vals[hk[0]][1], vals[hk[1]][1]))
            slo, shi, sbad = boxes(vals[sl], h)   # (the hull instruction's result: the same bits)
            dkey = (id(prog), "diagonal", sl)
            diagonal = within[2] and dkey not in cache
            encs = prog.enclose_pair(np.where(bad[:, None], 0.0, lo), np.where(bad[:, None], 0.0, hi),
                                     np.where(sbad[:, None], 0.0, slo), np.where(sbad[:, None], 0.0, shi), diagonal)
            small, sup = encs[0], encs[1]
            cache[skey] = nan_where(sbad, sup)
            enc = nan_where(bad | sbad, small)
            if diagonal:   # W(s, s) over s in s_l: the segment lies in the containing box
                cache[dkey] = nan_where(bad | sbad, encs[2])
                if encs[3] is not None:   # and at the centre c of s_l (the mean-value node's centre)
                    cache[(id(prog), "diagonal centre", sl)] = nan_where(bad | sbad, encs[3])
        else:
            enc = nan_where(bad, prog.enclose_derivatives(np.where(bad[:, None], 0.0, lo),
                                                          np.where(bad[:, None], 0.0, hi),
                                                          2))   # the Hessian also tightens the gradient and the value
        cache[key] = enc
    if a + b == 0:
        lo_, hi_ = enc[0][:, i], enc[1][:, i]
    elif a + b == 1:
        lo_, hi_ = enc[2][:, i, 0 if a else 1], enc[3][:, i, 0 if a else 1]
    else:
        j, k = _HESS_ENTRY[(a, b)]
        lo_, hi_ = enc[4][:, i, j, k], enc[5][:, i, j, k]
    return lo_.reshape(shape), hi_.reshape(shape)


def _diagonal_node(op: tuple, vals: list, cache: dict, shape: tuple) -> Pair:
    """A network policy's output i at equal readings, u_i(s) = v_i(s, s), or its derivative
    d^k u_i / ds^k, over the intervals of s: from the network's bound propagation in the one
    direction (1, 1) (:meth:`bvtheory.network.Program.enclose_diagonal`), one per reading slot
    and call. NaN: unknown."""
    _, prog, i, k, s = op
    key = (id(prog), "diagonal", s)
    enc = cache.get(key)
    if enc is None:
        lo = np.broadcast_to(vals[s][0], shape).ravel()
        hi = np.broadcast_to(vals[s][1], shape).ravel()
        bad = np.asarray(~(lo <= hi))
        enc = prog.enclose_diagonal(np.where(bad, 0.0, lo), np.where(bad, 0.0, hi), 2)
        enc = tuple(np.where(bad[:, None], np.nan, e) for e in enc)
        cache[key] = enc
    return enc[2 * k][:, i].reshape(shape), enc[2 * k + 1][:, i].reshape(shape)


def _mean_value(sub: Program, x: Pair, known: dict | None = None, at_centre: dict | None = None) -> Pair:
    """g over x met with the mean-value form g(c) + g'(x) (x - c), c the centre of x (``sub``
    evaluates (g, g') on its one input; ``known``, ``at_centre``: network enclosures over x and at
    c already computed, in the keys of its cache)."""
    lo, hi = np.asarray(x[0], float), np.asarray(x[1], float)
    (g, dg), _ = sub([lo], [hi], known)
    with np.errstate(all="ignore"):
        c = 0.5 * (lo + hi)
        c = np.where(np.isfinite(c), c, 0.0)
        (gc, _), _ = sub([c], [c], at_centre or None)
        p = mul(dg, (down(lo - c), up(hi - c)))
        mlo, mhi = down(gc[0] + p[0]), up(gc[1] + p[1])
        return np.fmax(g[0], mlo), np.fmin(g[1], mhi)


def _node_name(e: sp.Expr) -> str:
    """A one-line name of an expression node for messages (never the expression itself, which
    may be kilobytes of sympy)."""
    name = type(e).__name__
    return f"{name} (a piecewise expression)" if isinstance(e, sp.Piecewise) else name


_UNARY: dict[type, str] = {sp.exp: "exp", sp.log: "log", sp.sin: "sin", sp.cos: "cos", sp.tanh: "tanh",
                           sp.erf: "erf", sp.Abs: "abs"}
_FUNCS: dict[str, Callable[[Pair], Pair]] = {"exp": exp, "log": log, "sin": sin, "cos": cos, "tanh": tanh,
                                            "erf": erf, "abs": abs_, "sqrt": sqrt, "recip": recip}


#: Sub-intervals of a univariate enclosure table.
TABLE_SIZE = 4096


_TABLE_PROGRAMS: dict[tuple, Program] = {}


def table_program(cls: Any, syms: tuple[sp.Symbol, ...]) -> Program:
    """The program of g^(k)(h) on the inputs (h, *syms) of a univariate node class (built once per
    class: a new table of the same function with other parameter values reuses it)."""
    key = (cls, syms)
    if key not in _TABLE_PROGRAMS:
        h = sp.Dummy("s", real=True)
        _TABLE_PROGRAMS[key] = Program((h, *syms), [cls.derivative_expr(h)])
    return _TABLE_PROGRAMS[key]


class Table:
    """Enclosures of a univariate g^(k) (a :class:`bvtheory.proofs._reduced_map.Univariate` node) on a fine
    partition of its range: for an argument interval, the hull of the enclosures of the pieces it
    meets (a sparse table answers the range min/max in two lookups). Each piece is enclosed by the
    natural interval extension of g^(k)'s expression on that piece, so the table is as sound as the
    backend; arguments reaching outside the range are evaluated by that extension directly."""

    def __init__(self, cls: Any, syms: Sequence[sp.Symbol], values: Sequence[float], n: int = TABLE_SIZE):
        self.prog = table_program(cls, tuple(syms))
        self.expr = self.prog.exprs[0]
        self.values = [float(v) for v in values]
        a, b = cls.table_range
        self.edges = np.linspace(a, b, n + 1)
        self.n = n
        self.h = (b - a) / n
        consts = [np.full(n, v) for v in self.values]
        own = getattr(cls, "piece_enclosure", None)
        if own is not None:   # a table or a network: its own enclosures
            out = own(self.edges[:-1], self.edges[1:], self.values)
        else:
            (out,), _ = self.prog([self.edges[:-1], *consts], [self.edges[1:], *consts])
        self.mlo, self.mhi = _sparse_levels(out[0], out[1])
        # mean-value refinement (connections enclosed from their own data, whose expression is
        # never evaluated): g(x) in g(c) + g'(pieces) (x - c), c the centre of a middle piece
        deriv = getattr(cls, "derivative_class", None)
        self.mv = own is not None and deriv is not None and getattr(deriv, "piece_enclosure", None) is not None
        if self.mv:
            assert own is not None and deriv is not None
            self.cmid = 0.5 * (self.edges[:-1] + self.edges[1:])
            self.fcl, self.fch = own(self.cmid, self.cmid, self.values)
            self.dmlo, self.dmhi = _sparse_levels(*deriv.piece_enclosure(self.edges[:-1], self.edges[1:], self.values))

    def __call__(self, a: Pair) -> Pair:
        alo, ahi = np.asarray(a[0], float), np.asarray(a[1], float)
        with np.errstate(invalid="ignore"):
            inside = (alo >= self.edges[0]) & (ahi <= self.edges[-1])
        x0 = np.where(inside, alo, self.edges[0])
        x1 = np.where(inside, ahi, self.edges[0])
        # one piece of slack on each side absorbs the rounding of the index arithmetic
        i0 = np.clip(np.floor((x0 - self.edges[0]) / self.h).astype(np.int64) - 1, 0, self.n - 1)
        i1 = np.clip(np.floor((x1 - self.edges[0]) / self.h).astype(np.int64) + 1, 0, self.n - 1)
        length = i1 - i0 + 1
        k = np.floor(np.log2(length)).astype(np.int64)
        j = i1 - (1 << k) + 1
        lo = np.minimum(self.mlo[k, i0], self.mlo[k, j])
        hi = np.maximum(self.mhi[k, i0], self.mhi[k, j])
        if self.mv:
            d = (np.minimum(self.dmlo[k, i0], self.dmlo[k, j]), np.maximum(self.dmhi[k, i0], self.dmhi[k, j]))
            m = (i0 + i1) // 2
            c = self.cmid[m]
            with np.errstate(invalid="ignore"):
                p = mul(d, (down(x0 - c), up(x1 - c)))
                mvl, mvh = down(self.fcl[m] + p[0]), up(self.fch[m] + p[1])
                keep = ~(np.isnan(lo) | np.isnan(hi))
                lo = np.where(keep, np.fmax(lo, mvl), lo)
                hi = np.where(keep, np.fmin(hi, mvh), hi)
        if not np.all(inside):
            out = np.flatnonzero(~inside)
            consts = [np.full(out.size, v) for v in self.values]
            (f,), _ = self.prog([alo.ravel()[out], *consts], [ahi.ravel()[out], *consts])
            lo, hi = lo.copy(), hi.copy()
            lo.ravel()[out], hi.ravel()[out] = f
        return lo, hi


def _sparse_levels(lo: np.ndarray, hi: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The sparse min/max table of piece enclosures: level k holds the hull of pieces i .. i + 2^k - 1."""
    n = lo.size
    levels_lo, levels_hi = [lo], [hi]
    k = 1
    while 2 * k <= n:
        lo_p, hi_p = levels_lo[-1], levels_hi[-1]
        lo_n, hi_n = lo_p.copy(), hi_p.copy()
        lo_n[:-k] = np.minimum(lo_p[:-k], lo_p[k:])
        hi_n[:-k] = np.maximum(hi_p[:-k], hi_p[k:])
        levels_lo.append(lo_n)
        levels_hi.append(hi_n)
        k *= 2
    return np.stack(levels_lo), np.stack(levels_hi)


def compile(exprs: Sequence[sp.Expr], inputs: Sequence[sp.Symbol]) -> Program:  # noqa: A001
    """A :class:`Program` evaluating ``exprs`` in interval arithmetic on the ``inputs`` symbols.

    Identical sub-expressions are evaluated once. Raises ValueError for a function the backend
    does not implement (the message names it).
    """
    return Program(inputs, exprs)


# ------------------------------------------------------------------------ interval matrices


def matmul(A: list[list[Pair]], B: list[list[Pair]]) -> list[list[Pair]]:
    """Product of interval matrices given as nested lists of pairs."""
    n, m, p = len(A), len(B), len(B[0])
    out = []
    for i in range(n):
        row = []
        for j in range(p):
            acc = mul(A[i][0], B[0][j])
            for k in range(1, m):
                acc = add(acc, mul(A[i][k], B[k][j]))
            row.append(acc)
        out.append(row)
    return out
