r"""The one-step map of an (r, alpha) certificate, in arb, built here.

From the certificate's vehicle (:meth:`bvtheory.Vehicle.from_dict`) and the symbolic two-sensor
right-hand side of :mod:`bvtheory.model` (the physics is written once), the pose
(x_s + r, y_s, alpha + pi) takes one Euler step with the certificate's dt; with P = x' - x_s,
Q = y' - y_s and W = dt omega,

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

f^k is enclosed by the mean-value form f^k(c) + [D f^k](B)(B - c), with [D f^k](B) the product of
interval Jacobians along the plain interval iterates, intersected with the plain iterate at every
step (:meth:`ArbRadialMap.iterate`).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import sympy as sp

from ._arb import PRECISION, compile_arb, ipow, load_flint, meet
from ._connection_table import ConnectionTable


@dataclass(frozen=True)
class Box:
    """An axis-parallel box in (r, alpha) as two arb balls."""

    r: Any
    a: Any



class ArbRadialMap:
    """The one-step map (r, alpha) -> (r', alpha') of a radial vehicle, in arb (module docstring).

    Parameters
    ----------
    vehicle : Vehicle
        Its stimulus must be radial about its source.
    dt : float
        The Euler step.
    """

    def __init__(self, vehicle: Any, dt: float) -> None:
        from ..model import DELTA, F_FUN, S_FUN, STATE, two_sensor
        from ..stimulus import X, Y

        if not vehicle.stimulus.is_radial:
            raise ValueError("the certificate's stimulus is not radial: an (r, alpha) certificate needs a radial "
                             "stimulus")
        if not (isinstance(dt, float) and math.isfinite(dt) and dt > 0):
            raise ValueError(f"`dt` must be a finite float > 0, got {dt!r}")
        from ..model import D as D_SYM

        flint = load_flint()
        self.arb = flint.arb
        self.vehicle, self.dt = vehicle, dt
        # the general two-sensor model, the stimulus substituted and F kept as an undefined function:
        # F and F' are then enclosed by a table of the connection (ConnectionTable), not by its expression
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
            self.table = ConnectionTable(vehicle.connection, vehicle.stimulus.peak)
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
        rr = (ipow(P, 2) + ipow(Q, 2)).nonnegative_part().sqrt()  # >= 0; a ball may dip below
        th, mode = self._theta(P, Q, mode)
        return Box(rr, z.a + W - th), mode

    def jacobian(self, z: Box) -> list[list[Any]] | None:
        """Interval Jacobian d(r', alpha')/d(r, alpha) over the box (None where it is unbounded)."""
        P, Q, W, Pr, Pa, Qr, Qa, Wr, Wa = self._fj(z.r, z.a, *self._params)
        q2 = ipow(P, 2) + ipow(Q, 2)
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
        return Box(meet(plain.r, fm.r + JC[0][0] * dr + JC[0][1] * da),
                   meet(plain.a, fm.a + JC[1][0] * dr + JC[1][1] * da))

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
        flint = load_flint()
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
                        Xn = Box(meet(Xp.r, mv_r), meet(Xp.a, mv_a))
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
