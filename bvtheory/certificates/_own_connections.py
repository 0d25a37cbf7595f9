"""The checker's own ball evaluators of a table's and a network's F, F', F'' (from their data).

A table (``{"type": "table", "s", "F", "kind"}``) and a network (``{"type": "mlp", "layers"}``) have
no expression the checker's tapes can evaluate. The checker reads their data from the
certificate's vehicle and evaluates them itself, in python-flint arb balls (every operation
rigorous), without the prover's or the connections' own enclosures:

* **table**: the exact real interpolant of the samples, as the proof's hypotheses state it
  (``linear``: F_k + m_k (s - s_k), m_k = (F_{k+1} - F_k)/(s_{k+1} - s_k); ``pchip``: the cubic
  Hermite interpolant of the values F_k and the slopes d_k that scipy's PCHIP chooses, computed
  here from the samples by scipy), on a ball x: for every piece the ball meets, Horner's rule on
  the exact coefficients (arb) over t = (x meet piece) - s_k, and the union. F'' of a linear table is
  unbounded on a ball holding a sample where the slope changes. Outside the samples: unknown.
* **network**: forward mode through the layers in balls: z = W h + b, z' = W h', z'' = W h'';
  h = sigma(z), h' = sigma'(z) z', h'' = sigma''(z) z'^2 + sigma'(z) z'' with sigma', sigma'' as
  polynomials of y = sigma(z) (tanh: 1 - y^2, -2 y (1 - y^2); sigmoid: y (1 - y), y (1 - y)(1 - 2 y);
  softplus: sigmoid and its derivative); ReLU: 0/1 or [0, 1] for sigma', and sigma'' unbounded on
  a ball holding 0.

"Unknown" is the ball [+/- inf]: a claim resting on it fails (the checker never guesses).
"""

from __future__ import annotations

from fractions import Fraction
from typing import Any

import numpy as np

from ._balls import flint
from ._written import OWN_CONNECTION_KINDS

#: Connection kinds evaluated here.
OWN_KINDS = OWN_CONNECTION_KINDS


def _unknown() -> Any:
    return flint().arb(0, float("inf"))


def _hull(arb: Any, a: Any, b: Any) -> Any:
    return arb.union(a, b)


class TableBalls:
    """F^(order) of a table on balls (see the module doc). Call ``ev([x])`` -> ``[value]``."""

    def __init__(self, data: dict, order: int) -> None:
        arb = flint().arb
        self.arb = arb
        self.order = order
        s = np.asarray(data["s"], float)
        F = np.asarray(data["F"], float)
        kind = data.get("kind", "pchip")
        self.s = s
        linear = kind == "linear" or s.size == 2
        self.coef = []
        for k in range(s.size - 1):
            h = arb(float(s[k + 1])) - arb(float(s[k]))
            m = (arb(float(F[k + 1])) - arb(float(F[k]))) / h
            if linear:
                c = [arb(float(F[k])), m, arb(0), arb(0)]
            else:
                c = [arb(float(F[k])), None, None, None]
            self.coef.append(c)
        if not linear:
            from scipy.interpolate import PchipInterpolator

            p = PchipInterpolator(s, F, extrapolate=False)
            d = [float(v) for v in p.c[2]] + [float(p(s[-1], nu=1))]
            for k in range(s.size - 1):
                h = arb(float(s[k + 1])) - arb(float(s[k]))
                m = (arb(float(F[k + 1])) - arb(float(F[k]))) / h
                d0, d1 = arb(d[k]), arb(d[k + 1])
                self.coef[k][1:] = [d0, (3 * m - 2 * d0 - d1) / h, (d0 + d1 - 2 * m) / (h * h)]
        self.kinks: list[float] = []
        if linear:
            q = [Fraction(float(v)) for v in s]
            f = [Fraction(float(v)) for v in F]
            slopes = [(f[k + 1] - f[k]) / (q[k + 1] - q[k]) for k in range(len(q) - 1)]
            self.kinks = [float(s[k]) for k in range(1, len(q) - 1) if slopes[k - 1] != slopes[k]]

    def __call__(self, args: list[Any]) -> list[Any]:
        (x,) = args
        arb = self.arb
        if not x.is_finite():
            return [_unknown()]
        xl, xu = float(x.lower()), float(x.upper())
        s = self.s
        if xl < s[0] or xu > s[-1]:
            return [_unknown()]
        if self.order == 2 and any(xl <= kk <= xu for kk in self.kinks):
            return [_unknown()]
        # every piece [s_k, s_{k+1}] the ball meets (both neighbours of a sample it touches)
        k0 = max(int(np.searchsorted(s, xl, side="left")) - 1, 0)
        k1 = min(int(np.searchsorted(s, xu, side="right")) - 1, s.size - 2)
        out = None
        for k in range(k0, k1 + 1):
            a, b = max(xl, float(s[k])), min(xu, float(s[k + 1]))
            if a > b:
                continue
            t = (arb.union(arb(a), arb(b)) if a != b else arb(a)) - arb(float(s[k]))
            c0, c1, c2, c3 = self.coef[k]
            if self.order == 0:
                v = c0 + t * (c1 + t * (c2 + t * c3))
            elif self.order == 1:
                v = c1 + t * (2 * c2 + t * (3 * c3))
            else:
                v = 2 * c2 + t * (6 * c3)
            out = v if out is None else _hull(arb, out, v)
        return [_unknown() if out is None else out]


def _act(arb: Any, name: str, z: Any) -> tuple[Any, Any, Any]:
    """(sigma(z), sigma'(z), sigma''(z)) on a ball z."""
    if name == "identity":
        return z, arb(1), arb(0)
    if name == "relu":
        lo, hi = float(z.lower()), float(z.upper())
        if lo > 0:
            return z, arb(1), arb(0)
        if hi < 0:
            return arb(0), arb(0), arb(0)
        return (arb.union(arb(0), arb(max(hi, 0.0))), arb.union(arb(0), arb(1)), _unknown())
    if name == "tanh":
        y = z.tanh()
        return y, 1 - y * y, -2 * y * (1 - y * y)
    if name in ("sigmoid", "softplus"):
        sg = 1 / (1 + (-z).exp())
        d = sg * (1 - sg)
        if name == "sigmoid":
            return sg, d, d * (1 - 2 * sg)
        return (z.exp() + 1).log(), sg, d
    raise ValueError(f"the checker has no ball form of the activation {name!r}")


class NetworkBalls:
    """F^(order) of a network on balls (see the module doc). Call ``ev([x])`` -> ``[value]``."""

    def __init__(self, data: dict, order: int) -> None:
        arb = flint().arb
        self.arb = arb
        self.order = order
        self.layers = [([[arb(float(w)) for w in row] for row in layer["weights"]],
                         [arb(float(b)) for b in layer["bias"]], str(layer["activation"]))
                       for layer in data["layers"]]

    def __call__(self, args: list[Any]) -> list[Any]:
        (x,) = args
        arb = self.arb
        if not x.is_finite():
            return [_unknown()]
        h, d1, d2 = [x], [arb(1)], [arb(0)]
        for W, b, act in self.layers:
            nh, nd1, nd2 = [], [], []
            for row, bi in zip(W, b):
                z, dz, ddz = bi, arb(0), arb(0)
                for w, hj, dj, ddj in zip(row, h, d1, d2):
                    z += w * hj
                    dz += w * dj
                    ddz += w * ddj
                y, s1, s2 = _act(arb, act, z)
                nh.append(y)
                nd1.append(s1 * dz)
                nd2.append(s2 * dz * dz + s1 * ddz if s2.is_finite() else _unknown())
            h, d1, d2 = nh, nd1, nd2
        v = (h, d1, d2)[self.order][0]
        return [v if v.is_finite() else _unknown()]


def own_programs(connection: dict) -> list[Any] | None:
    """The ball evaluators of F, F', F'' of a table or a network (its dict), or None for a kind whose
    expression the checker's tapes evaluate."""
    kind = connection.get("type") if isinstance(connection, dict) else None
    if kind == "table":
        return [TableBalls(connection, k) for k in range(3)]
    if kind == "mlp":
        return [NetworkBalls(connection, k) for k in range(3)]
    return None


__all__ = ["OWN_KINDS", "NetworkBalls", "TableBalls", "own_programs"]
