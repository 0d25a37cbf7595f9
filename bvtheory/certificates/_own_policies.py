"""The checker's own ball evaluator of a network policy (S_L, S_R) -> (v_L, v_R), from its program.

A network policy's certificate holds the network as its program (``{"type": "network",
"program": [...]}``: the operations of :mod:`bvtheory.network` with their weights). The checker
replays that program itself, in python-flint arb balls, in forward mode: for every vector of the
program the value, the gradient in (s_l, s_r) and the Hessian (three entries), without the
prover's or the network's own enclosures:

* ``affine`` W x + b: one arb matrix product of the float weights (exact) with the columns
  [value | gradient | Hessian] (ball arithmetic is exact up to rounding for a point matrix);
* ``add``, ``sub``, ``addc``, ``mulc`` entrywise; ``mul`` by the product rule, products of two wide
  balls as interval products (:func:`bvtheory.certificates._balls.imul`);
* ``act``: sigma(z), sigma'(z) z', sigma''(z) z'^2 + sigma'(z) z'' with sigma', sigma'' as
  polynomials of y = sigma(z) (tanh: 1 - y^2, -2 y (1 - y^2); sigmoid: y (1 - y),
  y (1 - y)(1 - 2 y); softplus: sigmoid and its derivative), sigma and y by their monotone end
  values; ReLU and Clip: slopes 0, 1 or [0, 1], sigma'' unknown on a ball meeting a kink;
* ``concat``, ``slice``: rows.

Every value and first derivative is met with its mean-value form about the balls' midpoint (the
derivatives one order up over the balls), as in the prover: the forward mode alone wraps the
weights in absolute value. W(s, s) = v_R(s, s) - v_L(s, s)
(:class:`bvtheory.certificates._interval_forms.PolDiag`) is met with its mean-value form too, so
that for a policy that treats both sides alike it is not lost to the dependency problem.

"Unknown" is the ball [+/- inf]: a claim resting on it fails (the checker never guesses).
"""

from __future__ import annotations

from typing import Any

from . import _balls as B

#: Per vector: [value, d/ds_l, d/ds_r, d2/ds_l2, d2/ds_l ds_r, d2/ds_r2].
_COLS = 6
#: (a, b) of d^(a+b) / ds_l^a ds_r^b -> its column.
_COL = {(0, 0): 0, (1, 0): 1, (0, 1): 2, (2, 0): 3, (1, 1): 4, (0, 2): 5}


def _unknown() -> Any:
    return B.flint().arb(0, float("inf"))


def _monotone(z: Any, f: Any) -> Any:
    """f (increasing) on the ball z by its end values."""
    arb = B.flint().arb
    lo, hi = arb(z.lower()), arb(z.upper())
    return arb.union(f(lo), f(hi))


def _sigmoid(x: Any) -> Any:
    return 1 / (1 + (-x).exp())


def _act(name: str, z: Any) -> tuple[Any, Any, Any]:
    """(sigma(z), sigma'(z), sigma''(z)) on a ball z."""
    arb = B.flint().arb
    if not z.is_finite():
        return _unknown(), _unknown(), _unknown()
    if name == "identity":
        return z, arb(1), arb(0)
    if name == "relu":
        lo, hi = float(z.lower()), float(z.upper())
        if lo > 0:
            return z, arb(1), arb(0)
        if hi < 0:
            return arb(0), arb(0), arb(0)
        return arb.union(arb(0), arb(max(hi, 0.0))), arb.union(arb(0), arb(1)), _unknown()
    if name == "tanh":
        y = _monotone(z, lambda t: t.tanh())
        s1 = 1 - B.isqr(y)
        return y, s1, -2 * B.imul(y, s1)
    if name in ("sigmoid", "softplus"):
        sg = _monotone(z, _sigmoid)
        d = B.imul(sg, 1 - sg)
        if name == "sigmoid":
            return sg, d, B.imul(d, 1 - 2 * sg)
        return _monotone(z, lambda t: (t.exp() + 1).log()), sg, d
    raise ValueError(f"the checker has no ball form of the activation {name!r}")


def _scaled(row: list[Any], s1: Any, s2: Any) -> list[Any]:
    """The chain rule through an elementwise function with slope s1 and curvature s2."""
    v, gl, gr, hll, hlr, hrr = row
    if not s2.is_finite():
        curv = [_unknown(), _unknown(), _unknown()]
    else:
        curv = [B.imul(s2, B.isqr(gl)) + B.imul(s1, hll), B.imul(s2, B.imul(gl, gr)) + B.imul(s1, hlr),
                B.imul(s2, B.isqr(gr)) + B.imul(s1, hrr)]
    return [v, B.imul(s1, gl), B.imul(s1, gr), *curv]


class PolicyBalls:
    """A network policy's outputs and their derivatives on balls of readings (module doc):
    ``node(100 i + 10 a + b, x, y)`` is d^(a+b) v_i / ds_l^a ds_r^b over (x, y); ``diag(order, x)``
    is W(s, s) (order 0) or its derivative (order 1) over x."""

    def __init__(self, data: dict) -> None:
        fl = B.flint()
        arb, mat = fl.arb, fl.arb_mat
        self.arb = arb
        prog = data.get("program")
        if not isinstance(prog, list) or not prog:
            raise ValueError("a network policy's `program` must be a non-empty list of operations")
        self.ops: list[tuple] = []
        for op in prog:
            name = op[0]
            if name == "affine":
                W = [[float(w) for w in row] for row in op[2]]
                b = None if op[3] is None else [arb(float(v)) for v in op[3]]
                self.ops.append(("affine", int(op[1]), mat(W), b, len(W)))
            elif name in ("add", "sub", "mul"):
                self.ops.append((name, int(op[1]), int(op[2])))
            elif name in ("addc", "mulc", "clip"):
                consts = [[arb(float(v)) for v in (c if isinstance(c, list) else [c])] for c in op[2:]]
                self.ops.append((name, int(op[1]), *consts))
            elif name == "act":
                self.ops.append(("act", int(op[1]), str(op[2])))
            elif name == "concat":
                self.ops.append(("concat", [int(v) for v in op[1]]))
            elif name == "slice":
                self.ops.append(("slice", int(op[1]), int(op[2]), int(op[3])))
            else:
                raise ValueError(f"the checker has no ball form of the network operation {name!r}")
        self._cache: list[tuple[Any, Any, list]] = []

    # ------------------------------------------------------------------ forward mode
    def _forward(self, x: Any, y: Any) -> list[list[Any]]:
        for cx, cy, out in self._cache:
            if cx is x and cy is y:
                return out
        out = self._run(x, y)
        self._cache = [(x, y, out), *self._cache[:7]]      # the objects are held: their ids stay unique
        return out

    def _run(self, x: Any, y: Any) -> list[list[Any]]:
        arb, mat = self.arb, B.flint().arb_mat
        zero, one = arb(0), arb(1)
        vecs: list[list[list[Any]]] = [[[x, one, zero, zero, zero, zero], [y, zero, one, zero, zero, zero]]]
        for op in self.ops:
            name = op[0]
            if name == "affine":
                X = vecs[op[1]]
                Z = op[2] * mat([list(row) for row in X])
                rows = [[Z[i, j] for j in range(_COLS)] for i in range(op[4])]
                if op[3] is not None:
                    for row, bi in zip(rows, op[3]):
                        row[0] = row[0] + bi
                vecs.append(rows)
            elif name in ("add", "sub"):
                sgn = 1 if name == "add" else -1
                vecs.append([[a + sgn * b for a, b in zip(ra, rb)] for ra, rb in zip(vecs[op[1]], vecs[op[2]])])
            elif name == "mul":
                out = []
                for (u, ul, ur, ull, ulr, urr), (w, wl, wr, wll, wlr, wrr) in zip(vecs[op[1]], vecs[op[2]]):
                    m = B.imul
                    out.append([m(u, w), m(u, wl) + m(w, ul), m(u, wr) + m(w, ur),
                                m(u, wll) + m(w, ull) + 2 * m(ul, wl),
                                m(u, wlr) + m(w, ulr) + m(ul, wr) + m(ur, wl),
                                m(u, wrr) + m(w, urr) + 2 * m(ur, wr)])
                vecs.append(out)
            elif name == "addc":
                c = op[2]
                vecs.append([[row[0] + c[i % len(c)], *row[1:]] for i, row in enumerate(vecs[op[1]])])
            elif name == "mulc":
                c = op[2]
                vecs.append([[v * c[i % len(c)] for v in row] for i, row in enumerate(vecs[op[1]])])
            elif name == "act":
                out = []
                for row in vecs[op[1]]:
                    v, s1, s2 = _act(op[2], row[0])
                    out.append([v, *_scaled(row, s1, s2)[1:]])
                vecs.append(out)
            elif name == "clip":
                lo_c, hi_c = op[2], op[3]
                out = []
                for i, row in enumerate(vecs[op[1]]):
                    z, a, b = row[0], lo_c[i % len(lo_c)], hi_c[i % len(hi_c)]
                    if not z.is_finite():
                        out.append([_unknown()] * _COLS)
                    elif z > a and z < b:
                        out.append(list(row))
                    elif z < a or z > b:
                        out.append([a if z < a else b, zero, zero, zero, zero, zero])
                    else:
                        zl, zu = arb(z.lower()), arb(z.upper())
                        lo_v = a if zl < a else zl
                        hi_v = b if zu > b else zu
                        v = arb.union(lo_v, hi_v)
                        out.append([v, *_scaled(row, arb.union(zero, one), _unknown())[1:]])
                vecs.append(out)
            elif name == "concat":
                vecs.append([row for k in op[1] for row in vecs[k]])
            else:
                vecs.append(vecs[op[1]][op[2]:op[3]])
        last = vecs[-1]
        if len(last) != 2:
            raise ValueError(f"the network's output has width {len(last)}, not the 2 wheel speeds")
        return last

    # ------------------------------------------------------------------ the nodes
    def node(self, imm: int, x: Any, y: Any) -> Any:
        """The value or a first derivative is also met with its mean-value form about the
        midpoint (m_x, m_y) of the balls: v(m) + v_x (x - m_x) + v_y (y - m_y), the derivatives
        (one order up) over the balls, as the prover's enclosure does; the forward mode alone wraps
        the layers' weights in absolute value and overestimates."""
        i, a, b = imm // 100, (imm // 10) % 10, imm % 10
        row = self._forward(x, y)[i]
        col = _COL[(a, b)]
        v = row[col]
        if a + b < 2 and x.is_finite() and y.is_finite() and (x.rad() > 0 or y.rad() > 0):
            mx, my = self.arb(x.mid()), self.arb(y.mid())
            at_m = self._forward(mx, my)[i][col]
            dx, dy = row[_COL[(a + 1, b)]], row[_COL[(a, b + 1)]]
            if at_m.is_finite() and dx.is_finite() and dy.is_finite():
                v = B.meet(v, at_m + B.imul(dx, x - mx) + B.imul(dy, y - my))
        return v if v.is_finite() else _unknown()

    def diag(self, order: int, x: Any) -> Any:
        def w(z: Any, k: int) -> Any:
            rows = self._forward(z, z)
            if k == 0:
                return rows[1][0] - rows[0][0]
            return (rows[1][1] + rows[1][2]) - (rows[0][1] + rows[0][2])

        if order == 1:
            v = w(x, 1)
            return v if v.is_finite() else _unknown()
        v = w(x, 0)
        if x.is_finite():
            m = self.arb(x.mid())
            slope = w(x, 1)
            if slope.is_finite():
                v = B.meet(v, w(m, 0) + B.imul(slope, x - m))
        return v if v.is_finite() else _unknown()


def policy_balls(controller: dict) -> PolicyBalls | None:
    """The ball evaluator of a network policy (its dict), or None for a policy whose template is an
    expression (the checker's tapes evaluate it)."""
    if isinstance(controller, dict) and controller.get("type") == "network":
        return PolicyBalls(controller)
    return None


__all__ = ["PolicyBalls", "policy_balls"]
