"""The one-step map of a pose certificate in arb: one Euler step of the two-sensor model on
(x, y, theta), its Jacobian, and k-step enclosures by Lohner's method (the exact inverse of the
moving frame as an arb matrix), the turning rate also in mean-value form (see
:mod:`bvtheory.certificates._pose_checker`)."""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import sympy as sp

from ._arb import PRECISION, compile_arb_interval, load_flint
from ._connection_table import ConnectionTable


class ArbPoseMap:
    """One Euler step of the two-sensor model on (x, y, theta) in arb, with its Jacobian."""

    def __init__(self, vehicle: Any, dt: float) -> None:
        from ..model import DELTA, F_FUN, S_FUN, STATE, sensor_positions, two_sensor
        from ..model import D as D_SYM
        from ..stimulus import X as SX
        from ..stimulus import Y as SY

        flint = load_flint()
        self.arb, self.arb_mat = flint.arb, flint.arb_mat
        u, v = sp.Dummy("u", real=True), sp.Dummy("v", real=True)
        S_expr = vehicle.stimulus.expr.xreplace({SX: u, SY: v})
        S_l = sp.Lambda((u, v), S_expr)
        model = two_sensor()
        rhs = [e.replace(S_FUN, S_l) for e in model.rhs]
        h = sp.Symbol("dt", positive=True)
        x, y, th = STATE
        step = [x + h * rhs[0], y + h * rhs[1], th + h * rhs[2]]
        jac = [sp.diff(e, s) for e in step for s in (x, y, th)]
        args = (x, y, th, h, DELTA, D_SYM)
        xr, xl = sensor_positions()
        # the sign of the turning rate in the model: omega = +-(F(S(x_r)) - F(S(x_l))) / d
        diff = (F_FUN(S_FUN(xr[0], xr[1])) - F_FUN(S_FUN(xl[0], xl[1]))) / D_SYM
        sign = next((sg for sg in (1, -1) if sp.simplify(model.turn_rate - sg * diff) == 0), 0)
        self.sign = sign
        with flint.ctx.workprec(PRECISION):
            self.table = ConnectionTable(vehicle.connection, vehicle.stimulus.peak)
            fns = {"_F": self.table.value, "_dF": self.table.derivative}
            self._f = compile_arb_interval(step, args, fns, F_FUN)
            self._fj = compile_arb_interval([*step, *jac], args, fns, F_FUN)
            # x_r - x_l simplified symbolically (a rigid pair: a function of theta alone), so that the
            # difference carries no dependency on the box's width in x, y
            self._sens = compile_arb_interval([xr[0], xr[1], xl[0], xl[1], sp.simplify(xr[0] - xl[0]),
                                      sp.simplify(xr[1] - xl[1])], (x, y, th, DELTA))
            self._S = compile_arb_interval([S_expr, sp.diff(S_expr, u), sp.diff(S_expr, v)], (u, v))
            self.params = [self.arb(float(dt)), self.arb(float(vehicle.delta)), self.arb(float(vehicle.d))]
            self.pi = self.arb.pi()

    def _theta_mv(self, z: Sequence[Any], th1: Any) -> Any:
        """theta' intersected with theta + dt omega, omega in mean-value form (module doc)."""
        if not self.sign:
            return th1
        arb = self.arb
        h, delta, d = self.params
        ax, ay, bx, by, ex, ey = self._sens(z[0], z[1], z[2], delta)
        sr, _, _ = self._S(ax, ay)
        sl, _, _ = self._S(bx, by)
        _, gx, gy = self._S(arb.union(ax, bx), arb.union(ay, by))
        ds = gx * ex + gy * ey
        dF = self.table.derivative(arb.union(sr, sl))
        w = z[2] + h * self.sign * dF * ds / d
        return _meet(th1, w)

    def step(self, z: Sequence[Any]) -> list[Any]:
        out = self._f(*z, *self.params)
        out[2] = self._theta_mv(z, out[2])
        return out

    def jacobian(self, z: Sequence[Any]) -> Any:
        out = self._fj(*z, *self.params)
        return self.arb_mat(3, 3, out[3:])

    def iterate(self, lo: Any, hi: Any, k: int) -> list[list[Any]] | None:
        """Enclosures of f^j(box), j = 1..k (Lohner in arb, intersected with the plain iterate);
        None where an enclosure stops being finite."""
        arb, mat = self.arb, self.arb_mat
        E = [arb.union(arb(float(a)), arb(float(b))) for a, b in zip(lo, hi)]
        c = [0.5 * (float(a) + float(b)) for a, b in zip(lo, hi)]
        A = mat([[1, 0, 0], [0, 1, 0], [0, 0, 1]])
        R = mat(3, 1, [E[i] - c[i] for i in range(3)])
        out = []
        for _ in range(int(k)):
            P = self.step(E)
            if not all(p.is_finite() for p in P):
                return None
            Ec = [arb.union(E[i], arb(c[i])) for i in range(3)]  # the segments from c lie in it
            J = self.jacobian(Ec)
            fc = self.step([arb(v) for v in c])
            ok = all(J[i, j].is_finite() for i in range(3) for j in range(3)) and all(v.is_finite() for v in fc)
            En = P
            if ok:
                B = J * A
                Am = mat([[float(B[i, j].mid()) for j in range(3)] for i in range(3)])
                try:
                    Ai = Am.inv()
                except ZeroDivisionError:
                    ok = False
                if ok:
                    cn = [float(v.mid()) for v in fc]
                    R = Ai * mat(3, 1, [fc[i] - cn[i] for i in range(3)]) + (Ai * B) * R
                    L = Am * R
                    En = [_meet(P[i], L[i, 0] + cn[i]) for i in range(3)]
                    c, A = cn, Am
            if not ok:  # restart the frame from the plain box
                c = [float(v.mid()) for v in En]
                A = mat([[1, 0, 0], [0, 1, 0], [0, 0, 1]])
                R = mat(3, 1, [En[i] - c[i] for i in range(3)])
            E = En
            out.append(E)
        return out


def _meet(x: Any, y: Any) -> Any:
    if not y.is_finite():
        return x
    if not x.is_finite():
        return y
    try:
        return x.intersection(y)
    except ValueError:
        raise ArithmeticError("two enclosures of the same value are disjoint (an arb evaluation is unsound?)") \
            from None
