"""An independent table of enclosures of F and F' on the readings a vehicle meets."""

from __future__ import annotations

import math
from typing import Any

import numpy as np
import sympy as sp

from ._arb import compile_arb, float_above, float_below, load_flint, meet
from ._own_connections import own_programs
from ._written import of_expressions, template_expressions

#: The connection table: pieces of width 2**-TABLE_BITS on [-0.25, 1.25] x S(source); balls
#: narrower than TABLE_NARROW pieces are evaluated by the expression alone.
TABLE_BITS = 10
TABLE_NARROW = 4.0


class ConnectionTable:
    """Enclosures of F and F' on the readings a vehicle meets, by pieces (an independent table).

    On each piece B (width 2**-TABLE_BITS, dyadic ends, so exact floats) F(B) is enclosed by the
    mean-value form F(m) + F'(B)(B - m) intersected with F evaluated on B, and F'(B) likewise with
    F''; the enclosure of a ball is the union over the pieces it meets (one piece more on either
    side against the rounding of the index). Balls outside the table use the expression directly.
    The expression is the connection's template with its parameters and its written constants as
    symbols bound to exact point balls (:mod:`bvtheory.certificates._written`), so sympy folds no two
    of them into a rounded float in F' or F''.
    """

    def __init__(self, connection: Any, s_top: float) -> None:
        from ..connection import S_SYM

        arb = load_flint().arb
        self.arb = arb
        own = own_programs(connection.to_dict())
        f3: Any
        #: the expressions evaluated (F, F', F''; none for a table or a network)
        self.exprs: list[sp.Expr] = []
        if own is not None:   # a table or a network: the checker's own ball evaluators of its data
            def f3(x: Any) -> tuple:
                return tuple(p([x])[0] for p in own)

            self._direct = lambda x: f3(x)[:2]
        else:   # the template in F's parameters and its written constants as symbols (bound below)
            w = of_expressions(template_expressions(connection))
            psyms = tuple(connection.param_symbols)
            expr = w.symbolic(connection.template(psyms))
            d1, d2 = sp.diff(expr, S_SYM), sp.diff(expr, S_SYM, 2)
            self.exprs = [expr, d1, d2]
            args = [S_SYM, *psyms, *w.symbols]
            bound = [arb(float(v)) for v in (*connection.params, *w.values)]
            direct2, direct3 = compile_arb([expr, d1], args), compile_arb([expr, d1, d2], args)
            self._direct = lambda x: direct2(x, *bound)

            def f3(x: Any) -> tuple:
                return tuple(direct3(x, *bound))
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
            encs = (meet(fB, fm + dB * (B - m)) if dB.is_finite() else fB,
                    meet(dB, dm + ddB * (B - m)) if ddB.is_finite() else dB)
            for i, e in enumerate(encs):
                lo[i, j] = float_below(e.lower())
                hi[i, j] = float_above(e.upper())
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
        return meet(arb.union(arb(lo), arb(hi)), direct)

    def value(self, x: Any) -> Any:
        return self._enclose(x, 0)

    def derivative(self, x: Any) -> Any:
        return self._enclose(x, 1)
