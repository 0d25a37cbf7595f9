r"""An independent checker of basin certificates (``BasinProof.save``; format in ``docs/proofs.md``, this
checker in ``docs/proofs-continuous.md``).

:func:`verify_certificate` re-verifies, without the prover's code, what a certificate claims:

1. **Enclosures.** For every cell (or a random sample, ``all_cells=False``) an interval evaluation
   of f^k on the cell, in python-flint's ``arb`` ball arithmetic, lies inside the claimed
   ``[image_lo, image_hi]`` (alpha modulo 2 pi); with ``stays`` every inner iterate has
   r <= r_max. Where the evaluation of the whole cell is too wide, the cell is bisected (the
   union of the sub-boxes' enclosures encloses the cell's image, so this is sound).
2. **Reach labels**: ``stays``, the image inside N (rank 0) or inside N united with the reach
   cells of smaller rank, never outside D.
3. **Leave labels**: the image outside D, or some inner iterate outside D (rank 0, recomputed
   here), or the image inside "outside D" united with the leave cells of smaller rank.
4. **Target**: q = sup over the bounding box B of N of ||A Df(B) A^{-1}||_inf (A = ``T_inv``,
   A^{-1} its exact inverse in arb) is at most the claimed q < 1, and
   |A (f(z*) - z*)|_inf <= (1 - q) rho.
5. **Fractions**: the start-set measure of the reach / leave / unresolved cells, and that the
   cells tile the domain (without that, "every cell meeting the image" proves nothing).
6. **Arrays**: the NPZ's sha256 is the one the JSON names.

**The map, built here.** From the certificate's vehicle (:meth:`bvtheory.Vehicle.from_dict`)
and the symbolic two-sensor right-hand side of :mod:`bvtheory.model` (the physics is written
once), the pose (x_s + r, y_s, alpha + pi) takes one Euler step with the certificate's dt; with
P = x' - x_s, Q = y' - y_s and W = dt omega,

.. math::  r' = \sqrt{P^2 + Q^2}, \qquad \alpha' = \alpha + W - \operatorname{atan2}(Q, P)
           \pmod{2\pi}.

(theta' - atan2(-Q, -P) = alpha + pi + W - atan2(-Q, -P), and atan2(-Q, -P) = atan2(Q, P) + pi
modulo 2 pi.) The lift of atan2 is chosen per box: the principal branch where P > 0 or Q != 0
on the box (the box misses the branch cut), atan(Q/P) + pi where P < 0 (continuous across the
cut), and the whole circle where the box may contain the source (P and Q both contain 0): there
the vehicle may pass over the source and its heading error is unknown.

sympy expressions of P, Q, W and their derivatives in (r, alpha) are compiled to straight-line
Python code on ``arb`` balls (:func:`compile_arb`): rationals and pi as arb balls, floats as the
exact binary numbers the model holds. f^k is enclosed by the mean-value form
f^k(c) + [D f^k](B)(B - c), with [D f^k](B) the product of interval Jacobians along the plain
interval iterates, intersected with the plain iterate at every step.

**Rounding.** arb (FLINT's ball arithmetic) returns balls that contain the exact result of every
operation, elementary functions included (its documented, proved error bounds); nothing here
relies on the platform's libm.
"""

from __future__ import annotations

import hashlib
import json
import math
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import sympy as sp
from sympy.core.function import AppliedUndef

from ._repr import compact_repr

FORMAT = "bvtheory-basin-certificate"
VERSION = 1
#: Cells whose enclosure is re-evaluated by default (a random sample; ``all_cells=True`` for all).
DEFAULT_SAMPLE = 200
#: Bisection of a cell whose whole-cell enclosure does not fit the claim: at most this many
#: halvings per side, and at most MAX_SUBBOXES sub-boxes in all (only failing sub-boxes are split).
MAX_DEPTH = 26
MAX_SUBBOXES = 16384
#: Working precision of the arb balls (bits of the midpoint).
PRECISION = 64
#: Alpha coordinates within this of +-pi are the domain's edge (a prover's lo + i h rounds a few ulps off).
PI_SNAP = 8 * math.ulp(math.pi)
#: Failures kept in the result (the count of all of them is kept too).
MAX_FAILURES = 20
#: Tolerance of the recomputed start-set fractions against the claimed ones (the claims are
#: floating-point sums of cell measures).
FRACTION_TOL = 1e-9
#: The target box B is bisected adaptively where the Jacobian bound exceeds the claimed q: at most
#: TARGET_DEPTH halvings per side and TARGET_BUDGET Jacobian evaluations.
TARGET_DEPTH = 9
TARGET_BUDGET = 60000

LABELS = {0: "unresolved", 1: "reach", 2: "leave"}
_ARRAYS = {"lo": (np.floating, 2), "hi": (np.floating, 2), "k": (np.integer, 1),
           "image_lo": (np.floating, 2), "image_hi": (np.floating, 2), "stays": (np.bool_, 1),
           "label": (np.integer, 1), "rank": (np.integer, 1)}


# =============================================================================== sympy -> arb


def _flint() -> Any:
    try:
        import flint
    except ImportError as exc:  # pragma: no cover - a declared dependency
        raise ImportError("the certificate checker needs python-flint: pip install python-flint") from exc
    return flint


def _ipow(x: Any, n: int) -> Any:
    """x**n for an integer n >= 1 by multiplication (arb's pow returns NaN for a ball containing
    0); even powers are intersected with [0, inf), which they lie in."""
    y = x
    for _ in range(n - 1):
        y = y * x
    return y.nonnegative_part() if n % 2 == 0 else y


def _sqrt(x: Any) -> Any:
    return x.sqrt()


class _Printer:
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
        arb = _flint().arb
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
        raise ValueError(f"cannot evaluate {type(e).__name__} ({e}) in arb ball arithmetic")


def _endpoint_trig(x: Any, fn: str, phase: float) -> Any:
    """sin or cos of a ball from its endpoint values: the hull of fn(lower), fn(upper) and +-1 at
    every extremum (k + phase) pi the ball may contain, intersected with arb's own enclosure.

    Never wider than arb's own midpoint-radius enclosure, and narrower for balls that are wide
    compared with their distance to an extremum: fewer sub-boxes in the checker's bisection next
    to the invariant line alpha = +-pi. Sound: a continuous function on [a, b] takes its extremes
    at the ends or where its derivative vanishes."""
    arb = _flint().arb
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
    return _meet(plain, out)


def _sin(x: Any) -> Any:
    return _endpoint_trig(x, "sin", 0.5)


def _cos(x: Any) -> Any:
    return _endpoint_trig(x, "cos", 0.0)


def _abs(x: Any) -> Any:
    arb = _flint().arb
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
    of :class:`_Printer` (default :class:`_Printer`); the helpers it calls that are not in this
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
    pr = (printer or _Printer)(names, fun)
    subs, reduced = sp.cse(list(exprs), symbols=sp.numbered_symbols("t"))
    lines = [f"def _f({', '.join(names[s] for s in args)}):"]
    for sym, sub in subs:
        pr.names[sym] = str(sym)
        lines.append(f"    {sym} = {pr(sub)}")
    lines.append("    return [" + ", ".join(f"_ball({pr(e)})" for e in reduced) + "]")
    flint = _flint()
    arb = flint.arb
    env: dict[str, Any] = {"_ipow": _ipow, "_sqrt": _sqrt, "_abs": _abs, "_sin": _sin, "_cos": _cos,
                           "_atan2": arb.atan2,
                           "_ball": lambda x: x if isinstance(x, arb) else arb(x),
                           **pr.consts, **(functions or {})}
    exec(compile("\n".join(lines), "<bvtheory-arb>", "exec"), env)  # noqa: S102 - code generated from sympy
    return env["_f"]


# =============================================================================== the map


@dataclass(frozen=True)
class Box:
    """An axis-parallel box in (r, alpha) as two arb balls."""

    r: Any
    a: Any


#: The connection table: pieces of width 2**-TABLE_BITS on [-0.25, 1.25] x S(source); balls
#: narrower than TABLE_NARROW pieces are evaluated by the expression alone.
TABLE_BITS = 10
TABLE_NARROW = 4.0


class _Table:
    """Enclosures of F and F' on the readings a vehicle meets, by pieces (an independent table).

    On each piece B (width 2**-TABLE_BITS, dyadic ends, so exact floats) F(B) is enclosed by the
    mean-value form F(m) + F'(B)(B - m) intersected with F evaluated on B, and F'(B) likewise with
    F''; the enclosure of a ball is the union over the pieces it meets (one piece more on either
    side against the rounding of the index). Balls outside the table use the expression directly.
    """

    def __init__(self, connection: Any, s_top: float) -> None:
        from .connection import S_SYM

        arb = _flint().arb
        self.arb = arb
        expr = connection.expr
        d1, d2 = sp.diff(expr, S_SYM), sp.diff(expr, S_SYM, 2)
        self._direct = compile_arb([expr, d1], [S_SYM])
        f3 = compile_arb([expr, d1, d2], [S_SYM])
        self.h = 2.0 ** -TABLE_BITS
        self.a = math.floor(-0.25 * s_top / self.h) * self.h
        n = int(math.ceil((1.25 * s_top - self.a) / self.h))
        self.n = n
        self.b = self.a + n * self.h
        lo = np.empty((2, n))
        hi = np.empty((2, n))
        for j in range(n):
            x0, x1 = self.a + j * self.h, self.a + (j + 1) * self.h
            B = arb.union(arb(x0), arb(x1))
            m = arb(0.5 * (x0 + x1))
            fm, dm, _ = f3(m)
            fB, dB, ddB = f3(B)
            encs = (_meet(fB, fm + dB * (B - m)) if dB.is_finite() else fB,
                    _meet(dB, dm + ddB * (B - m)) if ddB.is_finite() else dB)
            for i, e in enumerate(encs):
                lo[i, j] = _down(e.lower())
                hi[i, j] = _upwards(e.upper())
        self.lo, self.hi = lo, hi

    def _enclose(self, x: Any, i: int) -> Any:
        arb = self.arb
        direct = self._direct(x)[i]
        xl, xu = float(x.lower()), float(x.upper())
        if (not (math.isfinite(xl) and math.isfinite(xu)) or xl < self.a or xu > self.b
                or xu - xl < TABLE_NARROW * self.h):   # thin balls: the expression is tighter
            return direct
        j0 = max(int(math.floor((xl - self.a) / self.h)) - 1, 0)
        j1 = min(int(math.floor((xu - self.a) / self.h)) + 1, self.n - 1)
        lo, hi = float(self.lo[i, j0:j1 + 1].min()), float(self.hi[i, j0:j1 + 1].max())
        if not (math.isfinite(lo) and math.isfinite(hi)):
            return direct
        return _meet(arb.union(arb(lo), arb(hi)), direct)

    def value(self, x: Any) -> Any:
        return self._enclose(x, 0)

    def derivative(self, x: Any) -> Any:
        return self._enclose(x, 1)


def _down(x: Any) -> float:
    """A float <= the exact arb number x (x.lower() or .upper())."""
    v = float(x)
    return math.nextafter(v, -math.inf) if math.isfinite(v) else -math.inf


def _upwards(x: Any) -> float:
    v = float(x)
    return math.nextafter(v, math.inf) if math.isfinite(v) else math.inf


class ArbMap:
    """The one-step map (r, alpha) -> (r', alpha') of a radial vehicle, in arb (module docstring).

    Parameters
    ----------
    vehicle : Vehicle
        Its stimulus must be radial about its source.
    dt : float
        The Euler step.
    """

    def __init__(self, vehicle: Any, dt: float) -> None:
        from .model import DELTA, F_FUN, S_FUN, STATE, two_sensor
        from .stimulus import X, Y

        if not vehicle.stimulus.is_radial:
            raise ValueError("the certificate's stimulus is not radial: an (r, alpha) certificate needs a radial "
                             "stimulus")
        if not (isinstance(dt, float) and math.isfinite(dt) and dt > 0):
            raise ValueError(f"`dt` must be a finite float > 0, got {dt!r}")
        from .model import D as D_SYM

        flint = _flint()
        self.arb = flint.arb
        self.vehicle, self.dt = vehicle, dt
        # the general two-sensor model, the stimulus substituted and F kept as an undefined function:
        # F and F' are then enclosed by a table of the connection (_Table), not by its expression
        u, v = sp.Dummy("u", real=True), sp.Dummy("v", real=True)
        S_l = sp.Lambda((u, v), vehicle.stimulus.expr.xreplace({X: u, Y: v}))
        gen = [e.replace(S_FUN, S_l) for e in two_sensor().rhs]
        r, a, h = sp.Symbol("r", real=True), sp.Symbol("alpha", real=True), sp.Symbol("dt", positive=True)
        xs, ys = (sp.Float(float(c)) for c in vehicle.stimulus.source)
        x, y, th = STATE
        pose = {x: xs + r, y: ys, th: a + sp.pi}
        rhs = [e.xreplace(pose) for e in gen]
        # one Euler step of eqs. 2-3 from the pose (x_s + r, y_s, alpha + pi), relative to the source
        P, Q, W = r + h * rhs[0], h * rhs[1], h * rhs[2]
        grads = [sp.diff(e, v) for e in (P, Q, W) for v in (r, a)]
        args = (r, a, h, DELTA, D_SYM)
        with flint.ctx.workprec(PRECISION):
            self.table = _Table(vehicle.connection, vehicle.stimulus.peak)
            fns = {"_F": self.table.value, "_dF": self.table.derivative}
            self._f = compile_arb([P, Q, W], args, fns, F_FUN)
            self._fj = compile_arb([P, Q, W, *grads], args, fns, F_FUN)
            self._params = [self.arb(dt), self.arb(float(vehicle.delta)), self.arb(float(vehicle.d))]
            self.pi = self.arb.pi()

    # --------------------------------------------------------------------- pieces
    def _theta(self, P: Any, Q: Any, mode: str | None = None) -> tuple[Any, str]:
        """atan2(Q, P) in the lift ``mode`` (chosen from this box if None)."""
        arb = self.arb
        if mode is None:
            if P > 0 or Q > 0 or Q < 0:
                mode = "principal"
            elif P < 0:
                mode = "pi-lift"
            else:
                mode = "whole"
        if mode == "principal":
            return arb.atan2(Q, P), mode
        if mode == "pi-lift":
            return (Q / P).atan() + self.pi, mode
        return arb.union(-self.pi, self.pi), mode

    def step(self, z: Box, mode: str | None = None) -> tuple[Box, str]:
        """f on a box (or a thin ball): the image box and the atan2 lift used."""
        P, Q, W = self._f(z.r, z.a, *self._params)
        rr = (_ipow(P, 2) + _ipow(Q, 2)).nonnegative_part().sqrt()  # >= 0; a ball may dip below
        th, mode = self._theta(P, Q, mode)
        return Box(rr, z.a + W - th), mode

    def jacobian(self, z: Box) -> list[list[Any]] | None:
        """Interval Jacobian d(r', alpha')/d(r, alpha) over the box (None where it is unbounded)."""
        P, Q, W, Pr, Pa, Qr, Qa, Wr, Wa = self._fj(z.r, z.a, *self._params)
        q2 = _ipow(P, 2) + _ipow(Q, 2)
        if not q2 > 0:
            return None
        rr = q2.nonnegative_part().sqrt()
        J = [[(P * Pr + Q * Qr) / rr, (P * Pa + Q * Qa) / rr],
             [Wr - (P * Qr - Q * Pr) / q2, 1 + Wa - (P * Qa - Q * Pa) / q2]]
        if not all(v.is_finite() for row in J for v in row):
            return None
        return J

    def _centre_step(self, C: Box, mode: str) -> Box:
        """f on the (thin) ball around the mean-value form's centre orbit, itself in mean-value form
        about its float midpoint: the plain ball would grow by the dependency factor every step."""
        arb = self.arb
        plain, _ = self.step(C, mode)
        m = Box(arb(float(C.r.mid())), arb(float(C.a.mid())))
        fm, _ = self.step(m, mode)
        JC = self.jacobian(C)
        if JC is None or not (fm.r.is_finite() and fm.a.is_finite()):
            return plain
        dr, da = C.r - m.r, C.a - m.a
        return Box(_meet(plain.r, fm.r + JC[0][0] * dr + JC[0][1] * da),
                   _meet(plain.a, fm.a + JC[1][0] * dr + JC[1][1] * da))

    # --------------------------------------------------------------------- k steps
    def iterate(self, lo: Sequence[float], hi: Sequence[float], k: int,
                edges: tuple[bool, bool] = (False, False)) -> list[Box] | None:
        """Enclosures of f^j(cell), j = 1..k (mean-value form intersected with the plain iterate).

        ``edges`` = (low, high): the cell is the low (resp. high) alpha edge cell. The float pi is
        1.2e-16 short of pi: the high edge cell is evaluated up to 2 pi - float(pi), the low one from
        the float -pi, so the two cover the circle between them (the prover's high edge cell reaches
        the float above pi, beyond 2 pi - float(pi)).
        Returns None where an enclosure is not finite (for instance a ball through the source that a
        later step cannot evaluate)."""
        arb = self.arb
        flint = _flint()
        out: list[Box] = []
        with flint.ctx.workprec(PRECISION):
            # The low edge cell starts at the float -pi, 1.2e-16 above -pi: that sliver of the circle
            # is the high edge cell's, which reaches 2 pi - float(pi) (the prover's reaches the
            # float above pi, beyond it). So the two edge cells cover the circle, each claim is
            # checked on the prover's own cell, and no point is left out.
            a_lo = arb(float(lo[1]))
            a_hi = 2 * self.pi - arb(math.pi) if edges[1] else arb(float(hi[1]))
            base = Box(arb.union(arb(float(lo[0])), arb(float(hi[0]))), arb.union(a_lo, a_hi))
            c = Box(arb(0.5 * (float(lo[0]) + float(hi[0]))), arb(0.5 * (float(lo[1]) + float(hi[1]))))
            X, C = base, c
            M: list[list[Any]] | None = [[arb(1), arb(0)], [arb(0), arb(1)]]
            for _ in range(int(k)):
                Xp, mode = self.step(X)
                if not (Xp.r.is_finite() and Xp.a.is_finite()):
                    return None
                Xn = Xp
                if M is not None and mode != "whole":
                    J = self.jacobian(X)
                    Cn = self._centre_step(C, mode)
                    if J is not None and Cn.r.is_finite() and Cn.a.is_finite():
                        M = [[J[i][0] * M[0][j] + J[i][1] * M[1][j] for j in range(2)] for i in range(2)]
                        dr, da = base.r - c.r, base.a - c.a
                        mv_r = Cn.r + M[0][0] * dr + M[0][1] * da
                        mv_a = Cn.a + M[1][0] * dr + M[1][1] * da
                        Xn = Box(_meet(Xp.r, mv_r), _meet(Xp.a, mv_a))
                        C = Cn
                    else:
                        M = None
                else:
                    M = None
                X = Xn
                out.append(X)
                if M is None:
                    # restart the mean-value form from this box
                    mid_r, mid_a = float(X.r.mid()), float(X.a.mid())
                    base, c = X, Box(arb(mid_r), arb(mid_a))
                    C = c
                    M = [[arb(1), arb(0)], [arb(0), arb(1)]]
        return out


def _meet(x: Any, y: Any) -> Any:
    """The intersection of two enclosures of the same number (x if y is not finite)."""
    if not y.is_finite():
        return x
    try:
        return x.intersection(y)
    except ValueError:  # disjoint: cannot happen for two true enclosures
        raise ArithmeticError("two enclosures of the same value are disjoint (an arb evaluation is unsound?)") \
            from None


# =============================================================================== claims


def _inside(x: Any, lo: float, hi: float) -> bool:
    """The ball x lies in [lo, hi] (exact comparison of its endpoints)."""
    return bool(x.lower() >= lo) and bool(x.upper() <= hi)


def _outside(z: Box, lo: Sequence[float], hi: Sequence[float], two_pi: Any) -> bool:
    """The ball z certainly lies outside the box [lo, hi] (alpha modulo 2 pi)."""
    if z.r.upper() < lo[0] or z.r.lower() > hi[0]:
        return True
    if hi[1] - lo[1] >= 2 * math.pi:
        return False
    m0 = round((0.5 * (lo[1] + hi[1]) - float(z.a.mid())) / (2 * math.pi))
    return all(bool((z.a + m * two_pi).upper() < lo[1]) or bool((z.a + m * two_pi).lower() > hi[1])
               for m in (m0 - 2, m0 - 1, m0, m0 + 1, m0 + 2))


def _inside_mod(x: Any, lo: float, hi: float, two_pi: Any) -> bool:
    """x + 2 pi m lies in [lo, hi] for some integer m (alpha is periodic). A claim [lo, hi] of
    length at least 2 pi covers the whole circle: every x is inside it."""
    if ((x * 0 + hi) - lo - two_pi).lower() >= 0:
        return True
    mid = 0.5 * (lo + hi) - float(x.mid())
    m0 = round(mid / (2 * math.pi))
    return any(_inside(x + m * two_pi, lo, hi) for m in (m0 - 1, m0, m0 + 1))


@dataclass
class _Cert:
    """The parsed certificate (JSON fields and arrays), validated for shape and type."""

    path: Path
    meta: dict
    arrays: dict
    sha256: str

    @property
    def n(self) -> int:
        return int(self.arrays["lo"].shape[0])


def _need(data: dict, key: str, where: str = "certificate") -> Any:
    if not isinstance(data, dict) or key not in data:
        raise ValueError(f"{where} is missing the field {key!r}")
    return data[key]


def _number(v: Any, name: str) -> float:
    if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v):
        raise ValueError(f"certificate field {name!r} must be a finite number, got {v!r}")
    return float(v)


def read_certificate(path: str | Path) -> _Cert:
    """Read and validate the structure of a certificate (JSON + NPZ); claims are not checked here.

    Raises
    ------
    ValueError
        The file cannot be read, is not JSON, is not a basin certificate of a known version, or a
        field or array is missing or malformed (the message names it).
    """
    p = Path(path)
    try:
        text = p.read_text()
    except OSError as exc:
        raise ValueError(f"cannot read the certificate {str(p)!r}: {exc.strerror or exc}") from None
    try:
        meta = json.loads(text)
    except json.JSONDecodeError as exc:
        raise ValueError(f"the certificate {str(p)!r} is not JSON: {exc.msg} at line {exc.lineno}") from None
    if not isinstance(meta, dict) or meta.get("format") != FORMAT:
        got = meta.get("format") if isinstance(meta, dict) else type(meta).__name__
        raise ValueError(f"{str(p)!r} is not a basin certificate: `format` must be {FORMAT!r}, got {got!r}")
    if meta.get("version") != VERSION:
        raise ValueError(f"certificate `version` {meta.get('version')!r} is not supported (this checker reads "
                         f"version {VERSION})")
    for key in ("vehicle", "model", "dt", "coordinates", "periodic", "domain", "target", "start_set",
                "fractions", "arrays", "arrays_sha256"):
        _need(meta, key)
    if meta["model"] != "two-sensor":
        raise ValueError(f"certificate `model` must be 'two-sensor', got {meta['model']!r}")
    if meta["coordinates"] not in ("r-alpha", "pose"):
        raise ValueError(f"certificate `coordinates` {meta['coordinates']!r} is not supported by this checker "
                         "(it verifies 'r-alpha' certificates of radial stimuli and 'pose' certificates)")
    dim = 2 if meta["coordinates"] == "r-alpha" else 3
    want = [False, True] if dim == 2 else [False, False, True]
    if meta["periodic"] != want:
        raise ValueError(f"certificate `periodic` must be {json.dumps(want)} for coordinates "
                         f"{meta['coordinates']!r}, got {meta['periodic']!r}")
    _number(meta["dt"], "dt")
    if not isinstance(meta["arrays"], str) or not meta["arrays"] or "/" in meta["arrays"] or "\\" in meta["arrays"]:
        raise ValueError(f"certificate `arrays` must be a file name beside the JSON, got {meta['arrays']!r}")
    npz = p.parent / meta["arrays"]
    try:
        raw = npz.read_bytes()
    except OSError as exc:
        raise ValueError(f"cannot read the certificate's arrays {str(npz)!r}: {exc.strerror or exc}") from None
    import io

    try:
        with np.load(io.BytesIO(raw), allow_pickle=False) as z:
            arrays = {k: z[k] for k in z.files}
    except Exception as exc:  # noqa: BLE001 - any unreadable archive is one error
        raise ValueError(f"the certificate's arrays {str(npz)!r} are not a readable NPZ: {exc}") from None
    n = None
    for key, (kind, ndim) in _ARRAYS.items():
        if key not in arrays:
            raise ValueError(f"the certificate's arrays lack {key!r}")
        a = arrays[key]
        if not np.issubdtype(a.dtype, kind) or a.ndim != ndim or (ndim == 2 and a.shape[1] != dim):
            shape = f"(n, {dim})" if ndim == 2 else "(n,)"
            raise ValueError(f"certificate array {key!r} must be {kind.__name__} of shape {shape}, got {a.dtype} "
                             f"{a.shape}")
        if n is None:
            n = a.shape[0]
        elif a.shape[0] != n:
            raise ValueError(f"certificate array {key!r} has {a.shape[0]} rows, expected {n}")
        if np.issubdtype(a.dtype, np.floating) and not np.all(np.isfinite(a)):
            raise ValueError(f"certificate array {key!r} holds non-finite numbers")
    if not n:
        raise ValueError("the certificate has no cells")
    return _Cert(p, meta, arrays, hashlib.sha256(raw).hexdigest())


# =============================================================================== the result


@dataclass(frozen=True, eq=False)
class CertificateCheck:
    """Result of :func:`verify_certificate`.

    Attributes
    ----------
    passed : bool
        Every check below held.
    path : str
    checked : dict
        label -> number of cells whose enclosure was re-evaluated.
    cells : dict
        label -> number of cells in the certificate.
    failures : list of dict
        The first :data:`MAX_FAILURES` failures: {"check", "cell" (index or None), "reason"}.
    n_failures : int
        All failures found.
    checks : dict
        check name -> True/False: "arrays_sha256", "structure", "tiling", "enclosures", "reach",
        "leave", "target", "fractions".
    target : dict
        The recomputed q bound, the offset bound and rho.
    fractions : dict
        The recomputed start-set fractions (label -> [lo, hi]) and the claimed ones.
    seconds : float
    all_cells : bool
    """

    passed: bool
    path: str
    checked: dict
    cells: dict
    failures: list
    n_failures: int
    checks: dict
    target: dict = field(default_factory=dict)
    fractions: dict = field(default_factory=dict)
    seconds: float = 0.0
    all_cells: bool = False

    __repr__ = compact_repr

    def to_dict(self) -> dict:
        return {"passed": self.passed, "path": self.path, "checked": dict(self.checked), "cells": dict(self.cells),
                "all_cells": self.all_cells, "checks": dict(self.checks), "failures": list(self.failures),
                "n_failures": self.n_failures, "target": dict(self.target), "fractions": dict(self.fractions),
                "seconds": self.seconds}

    def __str__(self) -> str:
        lines = [f"certificate {self.path}: {'VALID' if self.passed else 'INVALID'}"]
        lines.append("  enclosures re-evaluated: " + ", ".join(
            f"{lab} {self.checked.get(lab, 0)}/{self.cells.get(lab, 0)}" for lab in LABELS.values())
            + (" (all cells)" if self.all_cells else " (random sample)"))
        lines.append("  " + ", ".join(f"{k} {'ok' if v else 'FAILED'}" for k, v in self.checks.items()))
        if self.target and "q" not in self.target and "kind" in self.target:  # a pose target
            lines.append(f"  target: {self.target['kind']}"
                         + (f", {self.target['pieces']} pieces" if "pieces" in self.target else ""))
        elif self.target and "q" in self.target:
            t = self.target
            nan = float("nan")
            lines.append(f"  target: q <= {t.get('q_bound', nan):.6g} (claimed {t.get('q', nan):.6g}),"
                         f" offset {t.get('offset_bound', nan):.3g} <= (1 - q) rho = "
                         f"{t.get('offset_allowed', nan):.3g}")
        if self.fractions.get("recomputed"):
            fr = self.fractions["recomputed"]
            lines.append("  fractions: " + ", ".join(f"{k} {v[0]:.6f}" for k, v in fr.items()))
        for f in self.failures:
            lines.append(f"  - [{f['check']}] {f['reason']}")
        if self.n_failures > len(self.failures):
            lines.append(f"  ... and {self.n_failures - len(self.failures)} more failure(s)")
        lines.append(f"({self.seconds:.2f} s)")
        return "\n".join(lines)


class _Failures:
    def __init__(self) -> None:
        self.items: list[dict] = []
        self.n = 0
        self.checks: dict[str, bool] = {}

    def ok(self, check: str) -> None:
        self.checks.setdefault(check, True)

    def fail(self, check: str, reason: str, cell: int | None = None) -> None:
        self.checks[check] = False
        self.n += 1
        if len(self.items) < MAX_FAILURES:
            self.items.append({"check": check, "cell": cell, "reason": reason})


# =============================================================================== verification


class _Checker:
    """One verification run (see :func:`verify_certificate`)."""

    def __init__(self, cert: _Cert, fails: _Failures) -> None:
        from .vehicle import Vehicle

        self.cert, self.fails = cert, fails
        meta, arr = cert.meta, cert.arrays
        dom = _need(meta, "domain")
        self.dom_lo = [_number(v, "domain.lo") for v in _need(dom, "lo", "domain")]
        self.dom_hi = [_number(v, "domain.hi") for v in _need(dom, "hi", "domain")]
        if len(self.dom_lo) != 2 or len(self.dom_hi) != 2:
            raise ValueError("certificate `domain` must have two coordinates")
        self.r_max = self.dom_hi[0]
        self.lo = np.array(arr["lo"], float)
        self.hi = np.array(arr["hi"], float)
        # alpha edges computed as lo + i h may round a few ulps past +-pi: snap them to the float pi;
        # the high edge cell is then evaluated up to 2 pi - float(pi), so that with the low edge cell
        # (from the float -pi) the cells cover the circle (ArbMap.iterate)
        for x in (self.lo[:, 1], self.hi[:, 1]):
            near = np.abs(np.abs(x) - math.pi) <= PI_SNAP
            x[near] = np.sign(x[near]) * math.pi
        self.ilo = np.asarray(arr["image_lo"], float)
        self.ihi = np.asarray(arr["image_hi"], float)
        self.k = np.asarray(arr["k"], np.int64)
        self.stays = np.asarray(arr["stays"], bool)
        self.label = np.asarray(arr["label"], np.int64)
        self.rank = np.asarray(arr["rank"], np.int64)
        try:
            self.vehicle = Vehicle.from_dict(meta["vehicle"])
        except (ValueError, TypeError, KeyError) as exc:
            raise ValueError(f"certificate `vehicle` is not a valid vehicle: {exc}") from None
        self.dt = _number(meta["dt"], "dt")
        self.map = ArbMap(self.vehicle, self.dt)
        self.arb = self.map.arb
        self.two_pi = 2 * self.map.pi
        self.inner_exit: dict[int, bool] = {}

    # ---------------------------------------------------------------- structure and tiling
    def structure(self) -> bool:
        f = self.fails
        ok = True
        if self.dom_lo[0] != 0.0 or self.dom_lo[1] != -math.pi or self.dom_hi[1] != math.pi or not self.r_max > 0:
            f.fail("structure", f"the domain must be [0, r_max] x [-pi, pi], got lo {self.dom_lo}, hi {self.dom_hi}")
            return False
        bad = np.flatnonzero(~np.all(self.lo < self.hi, axis=1))
        if bad.size:
            f.fail("structure", f"cell {bad[0]} is empty or degenerate (lo {self.lo[bad[0]].tolist()}, hi "
                                f"{self.hi[bad[0]].tolist()}); {bad.size} such cell(s)", int(bad[0]))
            ok = False
        out = np.flatnonzero(np.any(self.lo < self.dom_lo, axis=1) | np.any(self.hi > self.dom_hi, axis=1))
        if out.size:
            f.fail("structure", f"cell {out[0]} lies outside the domain; {out.size} such cell(s)", int(out[0]))
            ok = False
        for name, bad_mask, what in (
                ("k", self.k < 1, "k must be >= 1"),
                ("label", ~np.isin(self.label, (0, 1, 2)), "label must be 0, 1 or 2"),
                ("rank", (self.label == 0) != (self.rank == -1), "rank must be -1 exactly for unresolved cells"),
                ("rank", (self.label != 0) & (self.rank < 0), "reach/leave cells need a rank >= 0"),
                ("image", np.any(self.ilo > self.ihi, axis=1), "image_lo must be <= image_hi")):
            idx = np.flatnonzero(bad_mask)
            if idx.size:
                f.fail("structure", f"cell {idx[0]}: {what} (got {name} "
                                    f"{getattr(self, name if name != 'image' else 'ilo')[idx[0]].tolist()}); "
                                    f"{idx.size} such cell(s)", int(idx[0]))
                ok = False
        if ok:
            f.ok("structure")
        return ok

    def tiling(self) -> bool:
        """The cells tile the domain: every elementary rectangle of their edge grid is in exactly one."""
        ur = np.unique(np.concatenate([self.lo[:, 0], self.hi[:, 0]]))
        ua = np.unique(np.concatenate([self.lo[:, 1], self.hi[:, 1]]))
        self.ur, self.ua = ur, ua
        i0, i1 = np.searchsorted(ur, self.lo[:, 0]), np.searchsorted(ur, self.hi[:, 0])
        j0, j1 = np.searchsorted(ua, self.lo[:, 1]), np.searchsorted(ua, self.hi[:, 1])
        diff = np.zeros((len(ur), len(ua)), np.int64)
        np.add.at(diff, (i0, j0), 1)
        np.add.at(diff, (i0, j1), -1)
        np.add.at(diff, (i1, j0), -1)
        np.add.at(diff, (i1, j1), 1)
        count = diff.cumsum(0).cumsum(1)[:-1, :-1]
        if ur[0] != self.dom_lo[0] or ur[-1] != self.r_max or ua[0] != -math.pi or ua[-1] != math.pi:
            self.fails.fail("tiling", "the cells do not reach the edges of the domain")
            return False
        if np.any(count != 1):
            i, j = np.argwhere(count != 1)[0]
            what = "no cell" if count[i, j] == 0 else f"{count[i, j]} cells"
            self.fails.fail("tiling", f"the cells do not tile the domain: the point (r, alpha) = "
                                      f"({0.5 * (ur[i] + ur[i + 1]):.6g}, {0.5 * (ua[j] + ua[j + 1]):.6g}) lies in "
                                      f"{what}")
            return False
        owner = np.empty(count.shape, np.int64)
        for c in range(len(self.lo)):
            owner[i0[c]:i1[c], j0[c]:j1[c]] = c
        self.owner = owner
        self.fails.ok("tiling")
        return True

    # ---------------------------------------------------------------- the target
    def target(self) -> dict:
        arb, f = self.arb, self.fails
        t = _need(self.cert.meta, "target")
        if t is None:   # nothing to reach (no rest circle): no cell may be labelled reach
            f.ok("target")
            return {"none": True}
        if _need(t, "kind", "target") != "trapping-norm-box":
            raise ValueError(f"target `kind` must be 'trapping-norm-box', got {t['kind']!r}")
        zs = [_number(v, "target.z_star") for v in _need(t, "z_star", "target")]
        A = np.array(_need(t, "T_inv", "target"), float)
        T = np.array(_need(t, "T", "target"), float)
        rho, q = _number(_need(t, "rho", "target"), "target.rho"), _number(_need(t, "q", "target"), "target.q")
        if A.shape != (2, 2) or T.shape != (2, 2) or len(zs) != 2 or not np.all(np.isfinite(A)):
            raise ValueError("target `T`, `T_inv` must be 2x2 and `z_star` of length 2")
        self.zs, self.A, self.rho = zs, A, rho
        out: dict[str, Any] = {"q": q, "rho": rho, "z_star": zs}
        if not rho > 0:
            f.fail("target", f"target rho = {rho!r} must be > 0")
            return out
        if not q < 1:
            f.fail("target", f"target q = {q!r} is not < 1: no contraction")
        if not np.allclose(T @ A, np.eye(2), atol=1e-9):
            f.fail("target", "target T is not the inverse of T_inv")
        Aa = [[arb(float(A[i, j])) for j in range(2)] for i in range(2)]
        det = Aa[0][0] * Aa[1][1] - Aa[0][1] * Aa[1][0]
        if det.contains(0):
            f.fail("target", "target T_inv is singular")
            return out
        Ai = [[Aa[1][1] / det, -Aa[0][1] / det], [-Aa[1][0] / det, Aa[0][0] / det]]
        self.Ai = Ai
        # bounding box of N = z* + A^{-1} [-rho, rho]^2
        half = [(abs(Ai[i][0]) + abs(Ai[i][1])) * rho for i in range(2)]
        B = Box(arb(zs[0]) + arb(0, 1) * half[0], arb(zs[1]) + arb(0, 1) * half[1])
        out["box"] = [[float(B.r.lower()), float(B.r.upper())], [float(B.a.lower()), float(B.a.upper())]]
        if not (B.r.lower() > 0 and B.r.upper() <= self.r_max and B.a.lower() > -self.map.pi
                and B.a.upper() < self.map.pi):
            f.fail("target", f"the target N (bounding box {out['box']}) does not lie inside the domain")
            return out
        def norm_on(sub: Box, lower: bool = False) -> float:
            J = self.map.jacobian(sub)
            if J is None:
                return -math.inf if lower else math.inf
            # ||A J A^{-1}||_inf: largest row sum of |entries|
            AJ = [[Aa[i][0] * J[0][j] + Aa[i][1] * J[1][j] for j in range(2)] for i in range(2)]
            G = [[AJ[i][0] * Ai[0][j] + AJ[i][1] * Ai[1][j] for j in range(2)] for i in range(2)]
            rows = [abs(G[i][0]) + abs(G[i][1]) for i in range(2)]
            if lower:   # a certain lower bound of the norm (at a point: the norm there)
                return _down(max(x.lower() for x in rows).lower()) if all(x.is_finite() for x in rows) \
                    else -math.inf
            return _up(max(float(x.upper()) for x in rows))

        # a point of B where the norm already exceeds the claim refutes it at once
        centre = Box(arb(float(B.r.mid())), arb(float(B.a.mid())))
        if norm_on(centre, lower=True) > q:
            out["q_bound"] = norm_on(centre)
            f.fail("target", f"target q = {q:.10g} is not a bound of ||T^-1 Df T||_inf over N's bounding box: at "
                             f"its centre z* the norm is {norm_on(centre, lower=True):.10g} (arb)")
            return out

        # adaptive: split (2 x 2) only the pieces whose bound exceeds the claimed q; the bound is the
        # largest over the final pieces (sup over B = max over a cover of B)
        todo = [(B, 0)]
        done: list[float] = []
        budget = TARGET_BUDGET
        while todo:
            sub, depth = todo.pop()
            v = norm_on(sub)
            budget -= 1
            if v <= q or depth >= TARGET_DEPTH or budget <= 0:
                done.append(v)
                continue
            todo.extend((piece, depth + 1) for piece in _split(sub, 2, arb))
        q_bound = max(done)
        out["q_bound"] = q_bound
        if not q_bound <= q:
            f.fail("target", f"target q = {q:.10g} is not a bound of ||T^-1 Df T||_inf over N's bounding box: "
                             f"recomputed in arb, the bound is {q_bound:.10g}")
        fz, _ = self.map.step(Box(arb(zs[0]), arb(zs[1])))
        u = [Aa[i][0] * (fz.r - zs[0]) + Aa[i][1] * (fz.a - zs[1]) for i in range(2)]
        offset = max(_up(float(abs(v).upper())) for v in u)
        allowed = (1 - arb(q)) * rho
        out["offset_bound"], out["offset_allowed"] = offset, float(allowed.lower())
        if not arb(offset) <= allowed:
            f.fail("target", f"target offset |T^-1 (f(z*) - z*)|_inf <= {offset:.3g} exceeds (1 - q) rho = "
                             f"{float(allowed.lower()):.3g}")
        f.ok("target")
        return out

    def box_in_target(self, lo: Sequence[float], hi: Sequence[float]) -> bool:
        """The box [lo, hi] (alpha modulo 2 pi) lies in N."""
        if not hasattr(self, "Ai"):
            return False
        arb = self.arb
        R = arb.union(arb(float(lo[0])), arb(float(hi[0]))) - self.zs[0]
        a = arb.union(arb(float(lo[1])), arb(float(hi[1]))) - self.zs[1]
        m0 = round(float(a.mid()) / (2 * math.pi))
        for m in (m0 - 1, m0, m0 + 1):
            am = a - m * self.two_pi
            if all(abs(float(self.A[i, 0]) * R + float(self.A[i, 1]) * am) <= self.rho for i in range(2)):
                return True
        return False

    # ---------------------------------------------------------------- enclosures
    def cell_box(self, c: int) -> tuple[list[float], list[float]]:
        return self.lo[c].tolist(), self.hi[c].tolist()

    @staticmethod
    def edges(lo: Sequence[float], hi: Sequence[float]) -> tuple[bool, bool]:
        return lo[1] == -math.pi, hi[1] == math.pi

    def verify_cell(self, c: int, need_exit: bool) -> str | None:
        """None if cell c's claims hold (bisecting where needed), else the reason they do not."""
        lo, hi = self.cell_box(c)
        ilo, ihi = self.ilo[c], self.ihi[c]
        stays, k = bool(self.stays[c]), int(self.k[c])
        budget = [MAX_SUBBOXES]
        worst: list[str] = []

        def one(blo: list[float], bhi: list[float], depth: int) -> bool:
            budget[0] -= 1
            steps = self.map.iterate(blo, bhi, k, self.edges(blo, bhi))
            why = None
            if steps is None:
                why = "its enclosure is not finite"
            else:
                z = steps[-1]
                if not (_inside(z.r, ilo[0], ihi[0]) and _inside_mod(z.a, ilo[1], ihi[1], self.two_pi)):
                    why = (f"f^{k} encloses to r in [{float(z.r.lower()):.10g}, {float(z.r.upper()):.10g}], alpha in "
                           f"[{float(z.a.lower()):.10g}, {float(z.a.upper()):.10g}], not inside the claimed image "
                           f"r [{ilo[0]:.10g}, {ihi[0]:.10g}], alpha [{ilo[1]:.10g}, {ihi[1]:.10g}] (mod 2 pi)")
                elif stays and not all(s.r.upper() <= self.r_max for s in steps):
                    j = next(i for i, s in enumerate(steps) if not s.r.upper() <= self.r_max) + 1
                    why = f"it claims to stay in r <= {self.r_max:g}, but f^{j} encloses to r up to " \
                          f"{float(steps[j - 1].r.upper()):.10g}"
                elif need_exit and not any(s.r.lower() > self.r_max for s in steps):
                    why = f"no iterate f^j, j <= {k}, is proved to lie outside r > {self.r_max:g}"
            if why is None:
                return True
            # a point of the box whose image is certainly outside the claim refutes it: no bisection
            mr, ma = 0.5 * (blo[0] + bhi[0]), 0.5 * (blo[1] + bhi[1])
            pt = self.map.iterate([mr, ma], [mr, ma], k)
            if pt is not None and _outside(pt[-1], ilo, ihi, self.two_pi):
                z = pt[-1]
                worst.append(f"the point (r, alpha) = ({mr:.10g}, {ma:.10g}) maps under f^{k} to r = "
                             f"{float(z.r.mid()):.10g}, alpha = {float(z.a.mid()):.10g}, outside the claimed image "
                             f"r [{ilo[0]:.10g}, {ihi[0]:.10g}], alpha [{ilo[1]:.10g}, {ihi[1]:.10g}] (mod 2 pi)")
                return False
            if depth >= MAX_DEPTH or budget[0] < 4:
                if not worst:
                    worst.append(f"on the sub-box r [{blo[0]:.10g}, {bhi[0]:.10g}] x alpha [{blo[1]:.10g}, "
                                 f"{bhi[1]:.10g}] {why}")
                return False
            mr, ma = 0.5 * (blo[0] + bhi[0]), 0.5 * (blo[1] + bhi[1])
            for sl, sh in (([blo[0], blo[1]], [mr, ma]), ([mr, blo[1]], [bhi[0], ma]),
                           ([blo[0], ma], [mr, bhi[1]]), ([mr, ma], [bhi[0], bhi[1]])):
                if not one(sl, sh, depth + 1):
                    return False
            return True

        if one(lo, hi, 0):
            return None
        return (f"cell {c} ({LABELS[int(self.label[c])]}, k = {k}): " + worst[0] if worst else
                f"cell {c}: its claims could not be verified within {MAX_SUBBOXES} sub-boxes")

    # ---------------------------------------------------------------- the graph
    def _columns(self, a_lo: float, a_hi: float) -> list[tuple[int, int]]:
        return periodic_index_ranges(self.ua, a_lo, a_hi)

    def _rows(self, r_lo: float, r_hi: float) -> tuple[int, int] | None:
        ur = self.ur
        ni = len(ur) - 1
        r_lo, r_hi = max(r_lo, 0.0), min(r_hi, self.r_max)
        if r_lo > r_hi:
            return None
        i0 = max(int(np.searchsorted(ur, r_lo, "left")) - 1, 0)
        i1 = min(int(np.searchsorted(ur, r_hi, "right")) - 1, ni - 1)
        return (i0, i1)

    def _worst_key(self, key: np.ndarray, c: int) -> tuple[int, int] | None:
        """The largest key over the elementary rectangles the image of cell c meets inside D, with the
        cell that holds it (None if the image lies outside D)."""
        rows = self._rows(self.ilo[c, 0], self.ihi[c, 0])
        if rows is None:
            return None
        best: tuple[int, int] | None = None
        for j0, j1 in self._columns(self.ilo[c, 1], self.ihi[c, 1]):
            sub = key[rows[0]:rows[1] + 1, j0:j1 + 1]
            flat = int(np.argmax(sub))
            i, j = np.unravel_index(flat, sub.shape)
            val = int(sub[i, j])
            if best is None or val > best[0]:
                best = (val, int(self.owner[rows[0] + i, j0 + j]))
        return best

    def graph(self) -> None:
        f = self.fails
        big = np.iinfo(np.int64).max // 2
        lab_owner = self.label[self.owner]
        rank_owner = self.rank[self.owner]
        in_n = self._elementary_in_target()
        reach_key = np.where(in_n, -1, np.where(lab_owner == 1, rank_owner, big))
        leave_key = np.where(lab_owner == 2, rank_owner, big)
        n_bad = {"reach": 0, "leave": 0}
        for ci in np.flatnonzero(self.label == 1):
            c = int(ci)
            rk = int(self.rank[c])
            why = None
            if not self.stays[c]:
                why = "a reach cell must claim `stays`"
            elif self.ihi[c, 0] > self.r_max:
                why = f"its image reaches r = {self.ihi[c, 0]:.10g} > r_max = {self.r_max:g} (outside D)"
            elif self.box_in_target(self.ilo[c], self.ihi[c]):
                pass
            elif rk == 0:
                why = "rank 0, but its image does not lie in the target N"
            else:
                worst = self._worst_key(reach_key, c)
                if worst is not None and worst[0] >= rk:
                    o = worst[1]
                    why = (f"rank {rk}, but its image meets cell {o} ({LABELS[int(self.label[o])]}"
                           + (f", rank {int(self.rank[o])}" if self.label[o] == 1 else "") + "), which is neither in "
                           "N nor a reach cell of smaller rank")
            if why:
                n_bad["reach"] += 1
                f.fail("reach", f"cell {c} (reach): {why}", c)
        for ci in np.flatnonzero(self.label == 2):
            c = int(ci)
            rk = int(self.rank[c])
            why = None
            if self.ilo[c, 0] > self.r_max:
                pass
            elif rk == 0:
                if not self.inner_exit.get(c, False):
                    why = "rank 0, but neither its image nor an inner iterate is proved to lie outside D"
            else:
                worst = self._worst_key(leave_key, c)
                if worst is not None and worst[0] >= rk:
                    o = worst[1]
                    why = (f"rank {rk}, but its image meets cell {o} ({LABELS[int(self.label[o])]}"
                           + (f", rank {int(self.rank[o])}" if self.label[o] == 2 else "") + ") inside D, which is not "
                           "a leave cell of smaller rank")
            if why:
                n_bad["leave"] += 1
                f.fail("leave", f"cell {c} (leave): {why}", c)
        f.ok("reach")
        f.ok("leave")

    def _elementary_in_target(self) -> np.ndarray:
        """Elementary rectangles of the tiling that lie in N (float evaluation with a safety margin)."""
        if not hasattr(self, "Ai"):
            return np.zeros(self.owner.shape, bool)
        ur, ua = self.ur, self.ua
        cr, hr = 0.5 * (ur[1:] + ur[:-1]) - self.zs[0], 0.5 * (ur[1:] - ur[:-1])
        ca, ha = 0.5 * (ua[1:] + ua[:-1]) - self.zs[1], 0.5 * (ua[1:] - ua[:-1])
        ok = np.ones((len(cr), len(ca)), bool)
        margin = self.rho * (1 - 1e-9)
        for i in range(2):
            a, b = self.A[i]
            ext = np.abs(a * cr[:, None] + b * ca[None, :]) + abs(a) * hr[:, None] + abs(b) * ha[None, :]
            ok &= ext <= margin
        return ok

    # ---------------------------------------------------------------- fractions
    def fractions(self) -> dict:
        arb, f = self.arb, self.fails
        ss = _need(self.cert.meta, "start_set")
        h = _number(_need(ss, "half_width", "start_set"), "start_set.half_width")
        s = _number(_need(ss, "heading_spread", "start_set"), "start_set.heading_spread")
        claimed = {k: _number(_need(self.cert.meta["fractions"], k, "fractions"), f"fractions.{k}")
                   for k in ("reach", "leave", "unresolved")}
        out: dict[str, Any] = {"claimed": claimed}
        if not (h > 0 and 0 < s <= math.pi):
            f.fail("fractions", f"start set half_width {h!r} must be > 0 and heading_spread {s!r} in (0, pi]")
            return out
        if not arb(h) * arb(2).sqrt() <= self.r_max:
            f.fail("fractions", f"the domain r <= {self.r_max:g} does not contain the start set (the square of "
                                f"half-width {h:g} reaches r = {h * math.sqrt(2):.6g})")
            return out
        ur = np.unique(np.concatenate([self.lo[:, 0], self.hi[:, 0]]))
        area = {float(R): _disk_in_square(arb(float(R)), arb(h), arb) for R in ur}
        total = arb(4) * h * h * 2 * s
        sums = {1: arb(0), 2: arb(0), 0: arb(0)}
        for c in range(len(self.lo)):
            a0, a1 = max(self.lo[c, 1], -s), min(self.hi[c, 1], s)
            if a1 <= a0:
                continue
            sums[int(self.label[c])] += (area[float(self.hi[c, 0])] - area[float(self.lo[c, 0])]) * (arb(a1) - a0)
        rec = {LABELS[k]: v / total for k, v in sums.items()}
        out["recomputed"] = {k: [float(v.lower()), float(v.upper())] for k, v in rec.items()}
        for k, v in rec.items():
            if not (v.lower() - FRACTION_TOL <= claimed[k] <= v.upper() + FRACTION_TOL):
                f.fail("fractions", f"claimed {k} fraction {claimed[k]:.12g} differs from the recomputed start-set "
                                    f"measure {float(v.mid()):.12g} of the {k} cells")
        f.ok("fractions")
        return out


def periodic_index_ranges(edges: np.ndarray, lo: float, hi: float) -> list[tuple[int, int]]:
    """Index ranges (j0, j1) of the cells with ``edges`` over [-pi, pi] that meet the angle
    interval [lo, hi] (not wrapped) modulo 2 pi, with a slack of 1e-12; the whole circle if
    [lo, hi] spans it."""
    n = len(edges) - 1
    if hi - lo >= 2 * math.pi - 1e-9:
        return [(0, n - 1)]
    m = math.floor((lo + math.pi) / (2 * math.pi))
    lo, hi = lo - 2 * math.pi * m - 1e-12, hi - 2 * math.pi * m + 1e-12
    pieces = [(lo, min(hi, math.pi))]
    if hi > math.pi:
        pieces.append((-math.pi, hi - 2 * math.pi))
    if lo < -math.pi:
        pieces.append((lo + 2 * math.pi, math.pi))
    out = []
    for pl, ph in pieces:
        j0 = max(int(np.searchsorted(edges, pl, "left")) - 1, 0)
        j1 = min(int(np.searchsorted(edges, ph, "right")) - 1, n - 1)
        if j1 >= j0:
            out.append((j0, j1))
    return out


def _up(x: float) -> float:
    """A float >= x (x from a rounded conversion of an upper bound)."""
    return math.nextafter(x, math.inf) if math.isfinite(x) else x


def _split(B: Box, n: int, arb: Any) -> list[Box]:
    if n == 1:
        return [B]
    rl, rh = B.r.lower(), B.r.upper()
    al, ah = B.a.lower(), B.a.upper()
    out = []
    for i in range(n):
        for j in range(n):
            out.append(Box(arb.union(rl + (rh - rl) * i / n, rl + (rh - rl) * (i + 1) / n),
                           arb.union(al + (ah - al) * j / n, al + (ah - al) * (j + 1) / n)))
    return out


def _disk_in_square(R: Any, h: Any, arb: Any) -> Any:
    """Area of the disk of radius R intersected with the square [-h, h]^2 (both centred at the source)."""
    if R <= h:
        return arb.pi() * R * R
    if R * R >= 2 * h * h:
        return 4 * h * h
    # disk minus four circular segments beyond the sides
    c = (h / R).acos()
    return arb.pi() * R * R - 4 * (R * R * c - h * (R * R - h * h).sqrt())


def verify_certificate(path: str | Path, *, all_cells: bool = False, sample: int = DEFAULT_SAMPLE, seed: int = 0,
                       progress: Callable[[int, int], None] | None = None) -> CertificateCheck:
    """Re-verify a basin certificate independently of the prover (module docstring).

    Parameters
    ----------
    path : str or Path
        The certificate's JSON file (its NPZ is the file its ``arrays`` field names, beside it).
    all_cells : bool
        Re-evaluate the enclosure of every cell; otherwise of a random sample.
    sample : int
        Cells in the random sample (>= 0): reach/leave cells first, unresolved ones where there are
        fewer. Leave cells of rank 0 whose claimed image is not outside the domain (they leave at an
        inner step, not recorded) are always re-evaluated.
    seed : int
        Seed of the sample.
    progress : callable, optional
        ``progress(done, total)`` after each re-evaluated cell.

    Returns
    -------
    CertificateCheck
        ``.passed``, the cells checked per label, the first failures with reasons naming the cell.

    Raises
    ------
    ValueError
        The file is not a readable certificate (see :func:`read_certificate`).

    Examples
    --------
    >>> import bvtheory as bv
    >>> proof = bv.prove_basin(veh)                           # doctest: +SKIP
    >>> proof.save("c.json")                                  # doctest: +SKIP
    >>> verify_certificate("c.json", all_cells=True).passed   # doctest: +SKIP
    True
    """
    if isinstance(sample, bool) or not isinstance(sample, (int, np.integer)) or sample < 0:
        raise ValueError(f"`sample` must be an integer >= 0, got {sample!r}")
    t0 = time.perf_counter()
    cert = read_certificate(path)
    fails = _Failures()
    if cert.sha256 != cert.meta["arrays_sha256"]:
        fails.fail("arrays_sha256", f"the arrays file's sha256 is {cert.sha256}, the certificate names "
                                    f"{cert.meta['arrays_sha256']!r}: the arrays were changed")
    else:
        fails.ok("arrays_sha256")
    if cert.meta["coordinates"] == "pose":
        raise ValueError("a pose certificate: bvtheory.verify_certificate (bvtheory._pose_checker) verifies it")
    flint = _flint()
    with flint.ctx.workprec(PRECISION):
        chk = _Checker(cert, fails)
        cells = {lab: int(np.sum(chk.label == code)) for code, lab in LABELS.items()}
        checked = {lab: 0 for lab in LABELS.values()}
        target: dict = {}
        fractions: dict = {}
        if chk.structure() and chk.tiling():
            target = chk.target()
            exit_cells = [int(c) for c in np.flatnonzero((chk.label == 2) & (chk.rank == 0)
                                                         & (chk.ilo[:, 0] <= chk.r_max))]
            if all_cells:
                chosen = list(range(cert.n))
            else:
                # the reach/leave cells first (their claims carry the labels), then unresolved ones
                rng = np.random.default_rng(seed)
                labelled, others = np.flatnonzero(chk.label != 0), np.flatnonzero(chk.label == 0)
                n_lab = min(sample, labelled.size)
                chosen = sorted(rng.choice(labelled, size=n_lab, replace=False).tolist()
                                + rng.choice(others, size=min(sample - n_lab, others.size), replace=False).tolist())
            todo = sorted(set(chosen) | set(exit_cells))
            for done, c in enumerate(todo, 1):
                need_exit = c in exit_cells
                why = chk.verify_cell(c, need_exit)
                if why is None:
                    if need_exit:
                        chk.inner_exit[c] = True
                else:
                    fails.fail("enclosures", why, c)
                checked[LABELS[int(chk.label[c])]] += 1
                if progress is not None:
                    progress(done, len(todo))
            fails.ok("enclosures")
            chk.graph()
            fractions = chk.fractions()
    passed = fails.n == 0
    return CertificateCheck(passed, str(path), checked, cells, fails.items, fails.n, fails.checks, target, fractions,
                            time.perf_counter() - t0, bool(all_cells))
