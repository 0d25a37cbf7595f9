"""The Python ball backend: tapes (:mod:`bvtheory.certificates._tapes`) run on python-flint's ``arb``.

The reference of the compiled backend (:mod:`bvtheory.certificates._compiled`, which prints the same
tapes as C calling FLINT's arb functions and implements the same operations the same way) and its
fallback where no C compiler is available. Every operation returns a ball containing the exact
result for all points of its argument balls (arb's guarantee, elementary functions included);
on top of arb's midpoint-radius arithmetic:

* ``mul`` / ``div`` of two balls that both have a radius: the interval product (the hull of the
  four endpoint products; a reciprocal by its end values), because the midpoint-radius product
  counts r_a r_b and both cross terms in full: a second-order overestimation that an enclosure of
  a Jacobian cannot afford;
* ``sqr`` / ``pow``: from |x|'s end values (an even power of a ball containing 0 starts at 0);
* ``sincos`` of a ball narrower than 2: the hull of the values at its two ends and +-1 at every
  extremum the ball may contain (continuous functions take their extremes at the ends or where the
  derivative vanishes), intersected with arb's own enclosure;
* ``abs`` by end values; ``hull`` the union; monotone functions (exp, log, sqrt, atan, tanh, erf,
  sinh, asin, acos) by their values at the two ends (cosh likewise, with its minimum 1 at 0), atan2
  by its values at the corners of the box (the extremes over a rectangle that misses the origin);
  a ball narrower than about 1e-9 of its magnitude by arb's own enclosure;
* ``tab`` (F^(k) of the connection): narrow balls (under :data:`TABLE_NARROW` pieces) and balls
  outside the table's range by F^(k)'s expression; wider ones by the hull of the table's enclosures
  of the pieces they meet (one piece of slack on either side), intersected with the expression;
* ``ang``: atan2(Y, X) on the lift of the evaluation's ``mode`` (0 principal: the box misses the
  cut, Y != 0 or X > 0; 1: atan(Y/X) + pi where X < 0; chosen per box when the mode is -1; 2 "whole":
  the box may hold the origin, the angle is the whole circle [-pi, pi] and the evaluation's
  ``whole`` flag is set), ``hyp`` the square root of the sum of squares' nonnegative part.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Any

import numpy as np

from ._tapes import Ref, Tape

#: Working precision of the balls (bits of the midpoint).
PRECISION = 64
#: The connection's table: pieces of width 2^-e (a power of two) on the range, at least this many.
TABLE_PIECES = 16384
#: Balls narrower than this many table pieces are evaluated by F^(k)'s expression alone.
TABLE_NARROW = 4.0
#: Ang lift modes.
PRINCIPAL, PI_LIFT, WHOLE, AUTO = 0, 1, 2, -1


def flint() -> Any:
    try:
        import flint as fl
    except ImportError as exc:  # pragma: no cover - a declared dependency
        raise ImportError("the certificate checker needs python-flint: pip install python-flint") from exc
    return fl


# =============================================================================== operations


class Ctx:
    """Evaluation state: the atan2 lift (``mode``, -1 auto), the lift ``chosen`` (the most severe
    over the evaluation's atan2 nodes) and the ``whole`` flag (some node's box may hold the origin)."""

    __slots__ = ("chosen", "mode", "whole")

    def __init__(self, mode: int = AUTO) -> None:
        self.mode = mode
        self.chosen = PRINCIPAL if mode == AUTO else mode
        self.whole = mode == WHOLE


def wide(x: Any) -> bool:
    return not x.is_exact()


def imul(a: Any, b: Any) -> Any:
    if a.is_exact() or b.is_exact() or not (a.is_finite() and b.is_finite()):
        return a * b
    al, au, bl, bu = a.lower(), a.upper(), b.lower(), b.upper()
    p1, p2, p3, p4 = al * bl, al * bu, au * bl, au * bu
    arb = type(a)
    return arb.union(arb.union(p1, p2), arb.union(p3, p4))


def idiv(a: Any, b: Any) -> Any:
    if b.is_exact() or not (a.is_finite() and b.is_finite()) or not (b > 0 or b < 0):
        return a / b
    arb = type(a)
    lo, hi = b.lower(), b.upper()
    return imul(a, arb.union(1 / hi, 1 / lo))


def isqr(a: Any) -> Any:
    return ipow(a, 2)


def ipow(a: Any, n: int) -> Any:
    if not a.is_finite():
        return a ** n
    arb = type(a)
    if n % 2 == 0:
        lo, hi = a.abs_lower(), a.abs_upper()
    else:
        lo, hi = a.lower(), a.upper()
    y = arb.union(lo ** n, hi ** n)
    return y.nonnegative_part() if n % 2 == 0 else y


def iabs(a: Any) -> Any:
    arb = type(a)
    return arb.union(a.abs_lower(), a.abs_upper()) if a.is_finite() else abs(a)


def hull(a: Any, b: Any) -> Any:
    return type(a).union(a, b)


def sincos(x: Any) -> tuple[Any, Any]:
    arb = type(x)
    s, c = x.sin_cos()
    if x.is_exact() or not x.is_finite():
        return s, c
    lo, hi = x.lower(), x.upper()
    if not (hi - lo < 2):
        return s, c
    sl, cl = lo.sin_cos()
    sh, ch = hi.sin_cos()
    so, co = arb.union(sl, sh), arb.union(cl, ch)
    pi = arb.pi()
    k0 = math.floor(float(lo) / math.pi) - 1
    for k in range(k0, k0 + 5):
        for phase, which in ((0.5, 0), (0.0, 1)):
            e = pi * (k + phase)
            if not (e < lo or e > hi):           # the extremum may lie in the ball
                v = arb(1) if (k % 2 == 0) else arb(-1)
                if which == 0:
                    so = arb.union(so, v)
                else:
                    co = arb.union(co, v)
    return meet(s, so), meet(c, co)


def meet(x: Any, y: Any) -> Any:
    """The intersection of two enclosures of the same number (x if y is not finite)."""
    if not y.is_finite():
        return x
    if not x.is_finite():
        return y
    try:
        return x.intersection(y)
    except ValueError:
        raise ArithmeticError("two enclosures of the same number are disjoint (an unsound ball evaluation)") \
            from None


def narrow(x: Any) -> bool:
    """A ball narrow enough that arb's midpoint-radius enclosure of a function over it is as tight
    as the end values would give."""
    return bool(x.rad() <= 0.5e-9 * (1 + abs(x).upper()))


def mono(x: Any, fn: str, increasing: bool = True) -> Any:
    """A monotone function of a ball from its values at the two ends (exact range)."""
    arb = type(x)
    if not x.is_finite() or narrow(x):
        return getattr(x, fn)()
    a, b = getattr(x.lower(), fn)(), getattr(x.upper(), fn)()
    return arb.union(a.lower(), b.upper()) if increasing else arb.union(b.lower(), a.upper())


def sqrt(x: Any) -> Any:
    return mono(x, "sqrt") if x >= 0 else x.sqrt()


def hyp(x: Any, y: Any) -> Any:
    return sqrt((isqr(x) + isqr(y)).nonnegative_part())


def atan2_box(y: Any, x: Any) -> Any:
    """atan2 on the principal branch over a box that misses the cut: extremes at corners."""
    arb = type(x)
    if narrow(x) and narrow(y):
        return arb.atan2(y, x)
    if x > 0:
        lo = arb.atan2(y.lower(), x.upper() if y.lower() >= 0 else x.lower())
        hi = arb.atan2(y.upper(), x.lower() if y.upper() >= 0 else x.upper())
        return arb.union(lo.lower(), hi.upper())
    out = None
    for yy in (y.lower(), y.upper()):
        for xx in (x.lower(), x.upper()):
            v = arb.atan2(yy, xx)
            out = v if out is None else arb.union(out, v)
    return out


def atan2(y: Any, x: Any) -> Any:
    """The principal atan2 of a user expression: the whole (-pi, pi] where the box meets the cut."""
    arb = type(x)
    if not (x > 0 or y > 0 or y < 0):
        return arb(0, 1) * arb.pi()
    return atan2_box(y, x)


def ang(x: Any, y: Any, ctx: Ctx) -> Any:
    arb = type(x)
    mode = ctx.mode
    if mode == AUTO:
        if not (x.is_finite() and y.is_finite()):
            mode = WHOLE
        elif x > 0 or y > 0 or y < 0:
            mode = PRINCIPAL
        elif x < 0:
            mode = PI_LIFT
        else:
            mode = WHOLE
        ctx.chosen = max(ctx.chosen, mode)
    if mode == PRINCIPAL:
        return atan2_box(y, x)
    if mode == PI_LIFT:
        return mono(idiv(y, x), "atan") + arb.pi()
    ctx.whole = True
    return arb(0, 1) * arb.pi()


def cosh(x: Any) -> Any:
    arb = type(x)
    if x >= 0:
        return mono(x, "cosh")
    if x <= 0:
        return mono(x, "cosh", False)
    return arb.union(arb(1), arb.union(x.lower().cosh(), x.upper().cosh()).upper())


# =============================================================================== tapes as Python


def _ref(r: Ref) -> str:
    kind, i = r
    return {"in": f"a{i}", "par": f"P[{i}]", "cst": f"K[{i}]", "tmp": f"t{i}"}[kind]


_SIMPLE = {"add": "{0} + {1}", "sub": "{0} - {1}", "neg": "-{0}", "mul": "imul({0}, {1})", "div": "idiv({0}, {1})",
           "sqr": "isqr({0})", "sqrt": "sqrt({0})", "exp": "mono({0}, 'exp')", "log": "mono({0}, 'log')",
           "tan": "({0}).tan()", "asin": "mono({0}, 'asin')", "acos": "mono({0}, 'acos', False)",
           "atan": "mono({0}, 'atan')", "sinh": "mono({0}, 'sinh')", "cosh": "cosh({0})",
           "tanh": "mono({0}, 'tanh')", "erf": "mono({0}, 'erf')", "abs": "iabs({0})",
           "atan2": "atan2({0}, {1})", "powr": "mono(imul({1}, mono({0}, 'log')), 'exp')", "hull": "hull({0}, {1})",
           "hyp": "hyp({0}, {1})", "ang": "ang({0}, {1}, ctx)"}


def python_source(tape: Tape, name: str = "_f") -> str:
    """The tape as a Python function ``name(ctx, P, K, T, a0, a1, ...) -> [outputs]``."""
    args = ", ".join(f"a{i}" for i in range(tape.n_in))
    lines = [f"def {name}(ctx, P, K, T, {args}):"]
    for op in tape.ops:
        a = [_ref(r) for r in op.args]
        out = _ref(op.out)
        if op.op == "sincos":
            lines.append(f"    {out}, {_ref(op.imm)} = sincos({a[0]})")
        elif op.op == "pow":
            lines.append(f"    {out} = ipow({a[0]}, {int(op.imm)})")
        elif op.op == "tab":
            lines.append(f"    {out} = T({int(op.imm)}, {a[0]})")
        elif op.op == "pol":
            lines.append(f"    {out} = Q.node({int(op.imm)}, {a[0]}, {a[1]})")
        elif op.op == "pdiag":
            lines.append(f"    {out} = Q.diag({int(op.imm)}, {a[0]})")
        else:
            lines.append(f"    {out} = {_SIMPLE[op.op].format(*a)}")
    lines.append("    return [" + ", ".join(_ref(r) for r in tape.outputs) + "]")
    return "\n".join(lines)


def constants(tape: Tape) -> list[Any]:
    """The tape's constants as balls."""
    arb = flint().arb
    out = []
    for kind, v in tape.consts:
        if kind == "int":
            out.append(arb(int(v)))
        elif kind == "rat":
            out.append(arb(int(v[0])) / int(v[1]))
        elif kind == "float":
            out.append(arb(float(v)))
        elif kind == "float~":
            out.append(arb(float(v), abs(float(v)) * 2.0 ** -50))
        elif kind == "pi":
            out.append(arb.pi())
        elif kind == "e":
            out.append(arb.const_e())
        else:  # pragma: no cover
            raise ValueError(kind)
    return out


class PyProgram:
    """A tape as a Python callable on balls: ``prog(inputs, ctx=None) -> list of balls``."""

    def __init__(self, tape: Tape, params: Sequence[Any], table: Any = None, policy: Any = None) -> None:
        arb = flint().arb
        env: dict[str, Any] = {"imul": imul, "idiv": idiv, "isqr": isqr, "ipow": ipow, "iabs": iabs, "hull": hull,
                               "sincos": sincos, "hyp": hyp, "ang": ang, "sqrt": sqrt, "arb": arb, "mono": mono,
                               "cosh": cosh, "atan2": atan2, "Q": policy}
        exec(compile(python_source(tape), "<bvtheory-ball-tape>", "exec"), env)  # noqa: S102 - generated from a tape
        self._f = env["_f"]
        self.P = list(params)
        self.K = constants(tape)
        self.table = table
        self.n_in = tape.n_in

    def __call__(self, inputs: Sequence[Any], ctx: Ctx | None = None) -> list[Any]:
        ctx = ctx if ctx is not None else Ctx()
        tab = self.table.lookup if self.table is not None else _no_table
        return self._f(ctx, self.P, self.K, tab, *inputs)


def _no_table(order: int, x: Any) -> Any:
    raise ValueError("this program has no connection table")


# =============================================================================== the connection's table


def table_grid(lo: float, hi: float, pieces: int = TABLE_PIECES) -> tuple[float, float, int]:
    """(a, h, n): n pieces [a + j h, a + (j + 1) h] of a power-of-two width h covering [lo, hi]
    with at least ``pieces`` pieces (the ends are exact floats)."""
    h = 2.0 ** math.floor(math.log2((hi - lo) / pieces))
    a = math.floor(lo / h) * h
    n = int(math.ceil((hi - a) / h))
    return a, h, n


def sparse_levels(lo: np.ndarray, hi: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Range-min/max tables: level l, index i holds the min of lo[i:i + 2^l] (max of hi)."""
    los, his = [lo], [hi]
    k = 1
    while 2 * k <= lo.size:
        a, b = los[-1], his[-1]
        na, nb = a.copy(), b.copy()
        na[:-k] = np.minimum(a[:-k], a[k:])
        nb[:-k] = np.maximum(b[:-k], b[k:])
        los.append(na)
        his.append(nb)
        k *= 2
    return np.stack(los), np.stack(his)


def down(x: Any) -> float:
    """A float <= the exact number x (an arb's lower())."""
    v = float(x)
    return math.nextafter(v, -math.inf) if math.isfinite(v) else (v if v == -math.inf else -math.inf)


def up(x: Any) -> float:
    v = float(x)
    return math.nextafter(v, math.inf) if math.isfinite(v) else (v if v == math.inf else math.inf)


class PyTable:
    """Enclosures of F, F', F'' on the pieces of :func:`table_grid` (each piece B with midpoint m:
    F^(k)(B) intersected with F^(k)(m) + F^(k+1)(B)(B - m) for k = 0, 1) and the lookup of the
    module doc. ``direct`` are the programs of F, F', F'' (one input s)."""

    def __init__(self, direct: Sequence[PyProgram], rng: tuple[float, float],
                 pieces: tuple[np.ndarray, np.ndarray] | None = None) -> None:
        arb = flint().arb
        self.direct = list(direct)
        self.a, self.h, self.n = table_grid(*rng)
        self.b = self.a + self.n * self.h
        if pieces is not None:    # the enclosures computed elsewhere (the compiled backend's)
            self.lo, self.hi = pieces
            self.levels = [sparse_levels(self.lo[k], self.hi[k]) for k in range(3)]
            return
        lo = np.empty((3, self.n))
        hi = np.empty((3, self.n))
        for j in range(self.n):
            x0, x1 = self.a + j * self.h, self.a + (j + 1) * self.h
            B = arb.union(arb(x0), arb(x1))
            m = arb(0.5 * (x0 + x1))
            vals = [p([B])[0] for p in self.direct]
            mids = [p([m])[0] for p in self.direct[:2]]
            for k in range(3):
                e = vals[k]
                if k < 2 and vals[k + 1].is_finite():
                    e = meet(e, mids[k] + vals[k + 1] * (B - m))
                lo[k, j], hi[k, j] = down(e.lower()), up(e.upper())
        self.lo, self.hi = lo, hi
        self.levels = [sparse_levels(lo[k], hi[k]) for k in range(3)]

    def lookup(self, order: int, x: Any) -> Any:
        direct = self.direct[order]([x])[0]
        if not x.is_finite():
            return direct
        xl, xu = float(x.lower()), float(x.upper())
        if xl < self.a or xu > self.b or xu - xl < TABLE_NARROW * self.h:
            return direct
        j0 = max(int(math.floor((xl - self.a) / self.h)) - 1, 0)
        j1 = min(int(math.floor((xu - self.a) / self.h)) + 1, self.n - 1)
        mlo, mhi = self.levels[order]
        k = int(math.floor(math.log2(j1 - j0 + 1)))
        j = j1 - (1 << k) + 1
        lo, hi = min(mlo[k, j0], mlo[k, j]), max(mhi[k, j0], mhi[k, j])
        if not (math.isfinite(lo) and math.isfinite(hi)):
            return direct
        arb = type(x)
        return meet(arb.union(arb(lo), arb(hi)), direct)
