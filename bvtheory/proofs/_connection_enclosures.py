r"""Sound enclosures of F, F', F'' of a table or a network over intervals of readings, for the
basin prover's tabulated univariate nodes.

The interval map (:mod:`bvtheory.proofs._reduced_map`) keeps F, F', F'' as univariate nodes and
encloses them on 4096 pieces of the readings (:class:`bvtheory.proofs._numpy_intervals.Table`).
For an expression connection each piece is enclosed by the natural interval extension of the
expression. A table (a sympy ``Piecewise``) and a network (an opaque function node) have no
expression the interval backend can evaluate; for them the pieces are enclosed here, by the
connection's own data, and an argument outside the range is "unknown" (NaN: the cell is not
proved), never evaluated.

**A table** (:class:`bvtheory.tabulated.Tabulated`). What the proof is about is the exact real
interpolant of the samples (s_k, F_k):

* ``kind="linear"``: on [s_k, s_{k+1}], F = F_k + m_k (s - s_k), m_k = (F_{k+1} - F_k)/(s_{k+1} - s_k)
  in exact arithmetic (so F is exactly continuous);
* ``kind="pchip"``: the cubic Hermite interpolant of the values F_k and the slopes d_k that scipy's
  PCHIP chooses (floats, :attr:`Tabulated.slopes`), with the Hermite coefficients
  c2 = (3 m_k - 2 d_k - d_{k+1})/h_k, c3 = (d_k + d_{k+1} - 2 m_k)/h_k^2 in exact arithmetic, so F is
  exactly C^1 and F'' is bounded on every piece.

The simulation evaluates the same pieces through coefficients rounded once to floats
(:attr:`Tabulated.coefficients`): they differ from the exact ones by rounding, and the rounded F
is not exactly continuous at the samples, which a mean-value argument cannot cross; the proof is
therefore about the exact interpolant, and says so in its hypotheses.

Each piece of the prover's table is enclosed by interval Horner's rule on the exact coefficients
(themselves enclosed by outward-rounded interval operations) over t = s - s_k, for every
interpolation piece it meets. F'' of a linear table is 0 inside the pieces and a Dirac mass at
a sample where the slope changes (m_{k-1} != m_k, compared exactly): a piece holding such a
sample gets F'' = [-inf, inf] (the divided-difference form's Jacobian is then unbounded there,
and the other enclosures carry the proof).

**A network** (:class:`bvtheory.mlp.MLP`): :meth:`MLP.enclose_batch` (interval bound propagation
of F, F', F'' through the layers, rounding covered; a ReLU's F'' is unbounded on pieces where its
pre-activation may cross 0).
"""

from __future__ import annotations

from fractions import Fraction
from typing import Any

import numpy as np

from . import _numpy_intervals as iv


def encloses_itself(connection: Any) -> bool:
    """Whether the prover encloses ``connection`` from its data (a table or a network)."""
    from ..mlp import MLP
    from ..tabulated import Tabulated

    return isinstance(connection, (Tabulated, MLP))


def piece_enclosures(connection: Any, lo: np.ndarray, hi: np.ndarray, order: int,
                     values: Any = ()) -> tuple[np.ndarray, np.ndarray]:
    """Enclosures of F^(order) (order 0, 1, 2) over [lo_i, hi_i] (arrays, lo <= hi); NaN where a
    piece leaves the connection's domain. ``values``: the connection's parameter values (a
    trainable network's weights), empty for a fixed one."""
    from ..mlp import MLP
    from ..tabulated import Tabulated

    lo, hi = np.asarray(lo, float), np.asarray(hi, float)
    if isinstance(connection, MLP):
        net = connection.with_params(np.asarray(values, float)) if len(values) else connection
        out = net.enclose_batch(lo, hi)
        return out[2 * order], out[2 * order + 1]
    if isinstance(connection, Tabulated):
        return _table_enclosures(connection, lo, hi, order)
    raise TypeError(f"no piece enclosures for a {type(connection).__name__}")


def _point(v: float, n: int) -> iv.Pair:
    return np.full(n, v), np.full(n, v)


def _table_enclosures(table: Any, lo: np.ndarray, hi: np.ndarray, order: int) -> tuple[np.ndarray, np.ndarray]:
    s, F = table.s, table.values
    linear = table.interpolation == "linear" or s.size == 2
    d = np.zeros(s.size) if linear else np.asarray(table.slopes, float)
    out_lo = np.full(lo.shape, np.inf)
    out_hi = np.full(lo.shape, -np.inf)
    # a query meets piece k iff lo <= s_{k+1} and hi >= s_k (closed intervals); sorted queries (the
    # prover's pieces) find theirs by bisection
    ordered = bool(np.all(np.diff(lo) >= 0) and np.all(np.diff(hi) >= 0))
    for k in range(s.size - 1):
        a, b = float(s[k]), float(s[k + 1])
        sel: Any
        if ordered:
            i0, i1 = np.searchsorted(hi, a, side="left"), np.searchsorted(lo, b, side="right")
            sel, n = slice(i0, i1), int(i1 - i0)
        else:
            sel = np.flatnonzero((lo <= b) & (hi >= a))
            n = int(sel.size)
        if n <= 0:
            continue
        xa, xb = np.maximum(lo[sel], a), np.minimum(hi[sel], b)
        t = iv.sub((xa, xb), _point(a, n))                     # t = s - s_k over the query's part
        t = (np.maximum(t[0], 0.0), t[1])                         # t >= 0 on the piece
        h = iv.sub(_point(b, n), _point(a, n))
        m = iv.div(iv.sub(_point(float(F[k + 1]), n), _point(float(F[k]), n)), h)
        if linear:
            c = [_point(float(F[k]), n), m, _point(0.0, n), _point(0.0, n)]
        else:
            dk, dk1 = _point(float(d[k]), n), _point(float(d[k + 1]), n)
            c2 = iv.div(iv.sub(iv.sub(iv.scale(3.0, m), iv.scale(2.0, dk)), dk1), h)
            c3 = iv.div(iv.sub(iv.add(dk, dk1), iv.scale(2.0, m)), iv.sqr(h))
            c = [_point(float(F[k]), n), dk, c2, c3]
        if order == 0:
            v = iv.add(c[0], iv.mul(t, iv.add(c[1], iv.mul(t, iv.add(c[2], iv.mul(t, c[3]))))))
        elif order == 1:
            v = iv.add(c[1], iv.mul(t, iv.add(iv.scale(2.0, c[2]), iv.mul(t, iv.scale(3.0, c[3])))))
        else:
            v = iv.add(iv.scale(2.0, c[2]), iv.mul(t, iv.scale(6.0, c[3])))
        out_lo[sel] = np.minimum(out_lo[sel], v[0])
        out_hi[sel] = np.maximum(out_hi[sel], v[1])
    if order == 2 and linear:   # F'' of a linear table: a Dirac mass where the slope changes
        for k in _kinks(s, F):
            hit = (lo <= s[k]) & (hi >= s[k])
            out_lo[hit], out_hi[hit] = -np.inf, np.inf
    outside = (lo < s[0]) | (hi > s[-1]) | ~(lo <= hi)
    out_lo[outside], out_hi[outside] = np.nan, np.nan
    return out_lo, out_hi


def _kinks(s: np.ndarray, F: np.ndarray) -> list[int]:
    """Interior samples of a linear table where the exact slope changes."""
    q = [Fraction(float(v)) for v in s]
    f = [Fraction(float(v)) for v in F]
    m = [(f[k + 1] - f[k]) / (q[k + 1] - q[k]) for k in range(len(q) - 1)]
    return [k for k in range(1, len(q) - 1) if m[k - 1] != m[k]]
