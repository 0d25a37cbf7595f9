r"""The checker's own one-step maps, built from the symbolic model (:mod:`bvtheory.model`).

Two maps, each in two *equal* forms whose enclosures are intersected:

* the **(r, alpha) map** of a radial stimulus: the pose (x_s + r, y_s, alpha + pi) takes one Euler
  step of the two-sensor right-hand side with step dt, and (X, Y) = (x' - x_s, y' - y_s) gives
  r' = hypot(X, Y), alpha' = theta' - pi - atan2(Y, X) (modulo 2 pi equal to theta' - atan2(-Y, -X));
* the **pose map** (x, y, theta) -> (x, y, theta) + dt rhs(x, y, theta).

The *plain* form is the model's right-hand side with the stimulus substituted and F(s) a
tabulated node (:class:`Tab`). The *interval form* rewrites the two terms whose term-by-term
enclosure suffers from the dependency problem:

* the turning rate omega = c (F(s_r) - F(s_l)) (c read off the model: 1/d) as
  c F[s_r, s_l] (s_r - s_l), with g[a, b] = (g(a) - g(b))/(a - b) the divided difference
  (:class:`Slope`; it lies in g'(hull(a, b)), its partial derivatives in g''(hull(a, b))/2 by the
  integral form of the mean-value theorem), and s_r - s_l = (q_r - q_l) P[q_r, q_l] for a radial
  stimulus S = P(q) of the squared distance q (q_r - q_l simplified by sympy: -2 delta r sin alpha),
  or G . (x_r - x_l) for the pose map, G the mean gradient of S along the segment between the
  sensors (:class:`SegmentGrad`: in grad S over the box holding the segment; partials in the
  Hessian there over 2), x_r - x_l simplified by sympy (a rigid pair: a function of theta alone);
* r' and atan2(Y, X) as nodes :class:`Hyp` and :class:`Ang` whose derivatives are
  (cos, sin)(angle) and (-sin, cos)(angle)/radius, instead of the quotients X/hypot, Y/hypot.

Both forms are built from the model's pieces (its sensor positions, speed and turning rate), so no
equation is typed twice; :func:`build_map` checks that the two forms agree at random points.

The parameters (dt, delta, d and the connection's parameters) and the written constants (the
stimulus's g0, eta and source, the controller's literal numbers, coefficients, centres and widths:
:mod:`bvtheory.certificates._written`) stay symbols; numbers enter only at evaluation, so no two
float constants are ever folded into a rounded third.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np
import sympy as sp

from ._written import template_expressions, written

#: The state symbols of the (r, alpha) map and the step symbol.
R_SYM = sp.Symbol("r", real=True)
A_SYM = sp.Symbol("alpha", real=True)
DT_SYM = sp.Symbol("dt", positive=True)
#: Relative margin of the connection's tables beyond [0, S(source)].
TABLE_MARGIN = 0.25


# =============================================================================== nodes


class Tab(sp.Function):
    """F^(order)(s) of the connection, enclosed by a table of pieces intersected with the
    expression (:mod:`bvtheory.certificates._compiled`). Subclasses made by :func:`tab_classes` carry
    ``order`` (0, 1, 2) and differentiate to the next order."""

    nargs = 1
    order: int = 0
    nxt: Any = None

    def fdiff(self, argindex: int = 1) -> sp.Expr:
        if self.nxt is None:
            raise NotImplementedError("third derivatives of the connection are not needed")
        return self.nxt(*self.args)


def tab_classes() -> tuple[Any, Any, Any]:
    """The classes of F, F', F'' (each differentiates to the next)."""
    t2 = type("Tab2", (Tab,), {"order": 2, "nxt": None})
    t1 = type("Tab1", (Tab,), {"order": 1, "nxt": t2})
    t0 = type("Tab0", (Tab,), {"order": 0, "nxt": t1})
    return t0, t1, t2


class Hull(sp.Function):
    """The interval hull of its two arguments (an enclosure node only: never differentiated)."""

    nargs = 2


class Slope(sp.Function):
    """g[a, b], the divided difference of a one-variable g; ``first`` and ``second`` are
    callables of the hull node giving g' and g''/2 over it. Subclasses carry ``part`` (-1: the
    value; 0, 1: the partial derivative in a, b)."""

    nargs = 2
    part: int = -1
    first: Any = None
    second: Any = None
    partials: tuple = ()

    def fdiff(self, argindex: int = 1) -> sp.Expr:
        if self.part >= 0:
            raise NotImplementedError("second derivatives of a divided difference are not needed")
        return self.partials[argindex - 1](*self.args)

    def enclosure(self) -> sp.Expr:
        h = Hull(*self.args)
        return self.first(h) if self.part < 0 else self.second(h)


def slope_class(name: str, first: Any, second: Any) -> Any:
    parts = tuple(type(f"{name}_d{i}", (Slope,), {"part": i, "first": first, "second": second}) for i in (0, 1))
    return type(name, (Slope,), {"part": -1, "first": first, "second": second, "partials": parts})


class SegmentGrad(sp.Function):
    """G_i(a_x, b_x, a_y, b_y), the mean of dS/dx_i along the segment from b to a, so that
    S(a) - S(b) = G_x (a_x - b_x) + G_y (a_y - b_y); enclosed by dS/dx_i on the box
    hull(a_x, b_x) x hull(a_y, b_y), its partial derivatives by S_ij there over 2. Subclasses
    carry ``comp`` (0, 1), ``wrt`` (-1: the value; 0, 1: the partial in the coordinate wrt, the
    same for a and b) and ``grad``/``hess``: callables of the two hull nodes."""

    nargs = 4
    comp: int = 0
    wrt: int = -1
    grad: Any = None
    hess: Any = None
    partials: tuple = ()

    def fdiff(self, argindex: int = 1) -> sp.Expr:
        if self.wrt >= 0:
            raise NotImplementedError("second derivatives of a segment gradient are not needed")
        # arguments (a_x, b_x, a_y, b_y): indices 1, 2 are x, 3, 4 are y
        return self.partials[(argindex - 1) // 2](*self.args)

    def enclosure(self) -> sp.Expr:
        ax, bx, ay, by = self.args
        hx, hy = Hull(ax, bx), Hull(ay, by)
        if self.wrt < 0:
            return self.grad[self.comp](hx, hy)
        return self.hess[self.comp][self.wrt](hx, hy) / 2


class Hyp(sp.Function):
    """hypot(X, Y) with partial derivatives cos and sin of :class:`Ang`."""

    nargs = 2

    def fdiff(self, argindex: int = 1) -> sp.Expr:
        phi = Ang(*self.args)
        return sp.cos(phi) if argindex == 1 else sp.sin(phi)


class Ang(sp.Function):
    """atan2(Y, X) of the arguments (X, Y) on the lift chosen per evaluation (principal where the
    box misses the branch cut, atan(Y/X) + pi where X < 0, the whole circle where the box may hold
    the origin); partial derivatives (-sin, cos)(angle) / :class:`Hyp`."""

    nargs = 2

    def fdiff(self, argindex: int = 1) -> sp.Expr:
        phi, rho = Ang(*self.args), Hyp(*self.args)
        return -sp.sin(phi) / rho if argindex == 1 else sp.cos(phi) / rho


class Pol(sp.Function):
    """d^(a+b) v_i / ds_l^a ds_r^b of a network policy at the readings (s_l, s_r): evaluated by the
    checker's own forward mode through the network's program in balls
    (:mod:`bvtheory.certificates._own_policies`). Subclasses made by :func:`pol_class` carry
    ``out`` (i: 0 for v_L, 1 for v_R), ``da`` and ``db`` (orders up to 2 in all)."""

    nargs = 2
    out: int = 0
    da: int = 0
    db: int = 0

    def fdiff(self, argindex: int = 1) -> sp.Expr:
        a, b = self.da + (argindex == 1), self.db + (argindex == 2)
        if a + b > 2:
            raise NotImplementedError("third derivatives of a policy are not needed")
        return pol_class(self.out, a, b)(*self.args)


_POL: dict[tuple[int, int, int], Any] = {}


def pol_class(i: int, a: int, b: int) -> Any:
    key = (i, a, b)
    if key not in _POL:
        _POL[key] = type(f"Pol{i}_{a}{b}", (Pol,), {"out": i, "da": a, "db": b})
    return _POL[key]


class PolDiag(sp.Function):
    """W(s, s) (order 0) and d/ds W(s, s) (order 1) for the wheel-speed difference W = v_R - v_L of
    a network policy: enclosed by the checker's own forward mode, the value met with the mean-value
    form W(m, m) + W'(x)(x - m) about the ball's midpoint m."""

    nargs = 1
    order: int = 0

    def fdiff(self, argindex: int = 1) -> sp.Expr:
        if self.order:
            raise NotImplementedError("second derivatives of W(s, s) are not needed")
        return _POL_DIAG1(*self.args)


_POL_DIAG0 = type("PolDiag0", (PolDiag,), {"order": 0})
_POL_DIAG1 = type("PolDiag1", (PolDiag,), {"order": 1})


class PolSlope(sp.Function):
    r"""G(x, a, b) = \int_0^1 \partial_2 W(x, b + t (a - b)) dt of W(s_l, s_r) = v_R - v_L, so
    that W(s_l, s_r) = W(s_l, s_l) + (s_r - s_l) G(s_l, s_r, s_l) exactly; enclosed by
    d_2 W(x, Hull(a, b)), its partial in x by d_12 W there, in a and in b by d_22 W there over 2.
    Subclasses carry ``W`` (in the readings :data:`bvtheory.policy.S_L`, ``S_R``) and ``part``."""

    nargs = 3
    W: Any = None
    part: str = ""
    partials: tuple = ()

    def fdiff(self, argindex: int = 1) -> sp.Expr:
        if self.part:
            raise NotImplementedError("second derivatives of a policy slope are not needed")
        return self.partials[0 if argindex == 1 else 1](*self.args)

    def enclosure(self) -> sp.Expr:
        from bvtheory.policy import S_L, S_R

        x, a, b = self.args
        e = {"": sp.diff(self.W, S_R), "x": sp.diff(self.W, S_L, S_R), "ab": sp.diff(self.W, S_R, 2) / 2}[self.part]
        return e.xreplace({S_L: x, S_R: Hull(a, b)})


def pol_slope_class(W: sp.Expr) -> Any:
    parts = tuple(type(f"PolSlope_{p}", (PolSlope,), {"W": W, "part": p}) for p in ("x", "ab"))
    return type("PolSlope", (PolSlope,), {"W": W, "part": "", "partials": parts})


def resolve(e: sp.Expr) -> sp.Expr:
    """Replace every :class:`Slope`, :class:`SegmentGrad` and :class:`PolSlope` node by its
    enclosure expression."""
    return e.replace(lambda x: isinstance(x, (Slope, SegmentGrad, PolSlope)), lambda x: x.enclosure())


# =============================================================================== the maps


@dataclass(frozen=True, eq=False)
class StepForms:
    """One Euler step in its two forms, with the interval form's Jacobian.

    ``state`` (r, alpha) or (x, y, theta); ``params`` (dt, delta, d, *connection parameters, *the
    written constants: :func:`bvtheory.certificates._written.written`);
    ``plain`` and ``interval`` the next state (the angle last, not wrapped; the interval form with
    its enclosure nodes resolved, ``exact`` the same before that), ``jacobian`` the interval
    form's d next / d state (resolved), ``plain_jacobian`` the plain form's. Tab nodes stand for F and its
    derivatives; ``f_expr`` is F in the symbol ``s_sym`` and the connection's parameter symbols.
    """

    coordinates: str
    state: tuple[sp.Symbol, ...]
    params: tuple[sp.Symbol, ...]
    plain: tuple[sp.Expr, ...]
    interval: tuple[sp.Expr, ...]
    jacobian: tuple[tuple[sp.Expr, ...], ...]
    plain_jacobian: tuple[tuple[sp.Expr, ...], ...]
    exact: tuple[sp.Expr, ...]
    f_expr: sp.Expr
    s_sym: sp.Symbol
    table_range: tuple[float, float]

    @property
    def dim(self) -> int:
        return len(self.state)


def _turn_factor(model: Any, Fr: sp.Symbol, Fl: sp.Symbol, fr: sp.Expr, fl: sp.Expr) -> sp.Expr:
    """The model's turning rate as c (F(s_r) - F(s_l)): returns c (raises if it is not of that form)."""
    w = model.turn_rate.xreplace({fr: Fr, fl: Fl})
    c = sp.diff(w, Fr)
    if w.free_symbols & {Fr, Fl} != {Fr, Fl} or sp.simplify(sp.diff(w, Fl) + c) != 0 \
            or c.has(Fr) or c.has(Fl) or sp.simplify(w.xreplace({Fr: 0, Fl: 0})) != 0:
        raise ValueError("the model's turning rate is not c (F(s_r) - F(s_l)): the checker's interval form "
                         "needs that structure")
    return c


def _general_model() -> tuple[Any, sp.Expr, sp.Expr, Any, Any]:
    from bvtheory.model import F_FUN, S_FUN, sensor_positions, two_sensor

    model = two_sensor()
    xr, xl = sensor_positions()
    fr, fl = F_FUN(S_FUN(xr[0], xr[1])), F_FUN(S_FUN(xl[0], xl[1]))
    return model, fr, fl, xr, xl


def _base(vehicle: Any) -> dict:
    """Common pieces: the stimulus Lambda, F's expression and Tab classes, the plain rhs."""
    from bvtheory.connection import S_SYM
    from bvtheory.model import F_FUN, S_FUN
    from bvtheory.stimulus import X, Y

    conn = vehicle.connection
    w = written(vehicle)
    psyms = tuple(conn.param_symbols)
    f_expr = conn.template(psyms)
    if template_expressions(conn):    # evaluated by the tapes (a table's or network's F: its own evaluators)
        f_expr = w.symbolic(f_expr)
    u, v = sp.Dummy("u", real=True), sp.Dummy("v", real=True)
    S_l = sp.Lambda((u, v), w.symbolic(vehicle.stimulus.expr).xreplace({X: u, Y: v}))
    T0, T1, T2 = tab_classes()
    model, fr, fl, xr, xl = _general_model()
    plain_rhs = [e.replace(S_FUN, S_l).replace(F_FUN, T0) for e in model.rhs]
    peak = float(vehicle.stimulus.peak)
    return {"S": S_l, "T": (T0, T1, T2), "model": model, "fr": fr, "fl": fl, "xr": xr, "xl": xl,
            "plain_rhs": plain_rhs, "f_expr": f_expr, "s_sym": S_SYM, "psyms": psyms,
            "csyms": w.symbols, "written": w,
            "range": (-TABLE_MARGIN * peak, (1 + TABLE_MARGIN) * peak)}


def _params(b: dict) -> tuple[sp.Symbol, ...]:
    from bvtheory.model import DELTA
    from bvtheory.model import D as D_SYM

    return (DT_SYM, DELTA, D_SYM, *b["psyms"], *b["csyms"])


def _interval_rhs(b: dict, ds: sp.Expr, sr: sp.Expr, sl: sp.Expr) -> list[sp.Expr]:
    """The model's rhs with v = V(F(s_r), F(s_l)) on Tab nodes and omega = c F[s_r, s_l] ds."""
    from bvtheory.model import Model

    T0, T1, T2 = b["T"]
    model = b["model"]
    Fr, Fl = sp.Dummy("Fr"), sp.Dummy("Fl")
    c = _turn_factor(model, Fr, Fl, b["fr"], b["fl"])
    speed = model.speed.xreplace({b["fr"]: T0(sr), b["fl"]: T0(sl)})
    h = sp.Dummy("h", real=True)
    DF = slope_class("SlopeF", sp.Lambda(h, T1(h)), sp.Lambda(h, T2(h) / 2))
    return list(Model("checker-interval-form", speed, c * DF(sr, sl) * ds, model.params).rhs)


def _radial(vehicle: Any) -> StepForms:
    from bvtheory.model import STATE

    b = _base(vehicle)
    prof = vehicle.stimulus.radial_profile
    if prof is None:
        raise ValueError("the certificate's stimulus is not radial: an (r, alpha) certificate needs a radial stimulus")
    (rsym,) = prof.free_symbols
    w = b["written"]
    prof = w.symbolic(prof)
    q = sp.Dummy("q", positive=True)
    Pq = prof.xreplace({rsym: sp.sqrt(q)})
    h = sp.Dummy("h", positive=True)
    P1, P2 = sp.diff(Pq, q), sp.diff(Pq, q, 2)
    DP = slope_class("SlopeP", sp.Lambda(h, P1.xreplace({q: h})), sp.Lambda(h, P2.xreplace({q: h}) / 2))
    x, y, th = STATE
    xs, ys = (w.symbol(float(c)) for c in vehicle.stimulus.source)
    pose = {x: xs + R_SYM, y: ys, th: A_SYM + sp.pi}
    xr, xl = b["xr"], b["xl"]
    qr = ((xr[0] - xs) ** 2 + (xr[1] - ys) ** 2).xreplace(pose)
    ql = ((xl[0] - xs) ** 2 + (xl[1] - ys) ** 2).xreplace(pose)
    dq = sp.expand(qr - ql)
    if dq.has(R_SYM ** 2) or dq == 0:
        raise ValueError(f"q_r - q_l did not simplify ({dq})")
    sr, sl = Pq.xreplace({q: qr}), Pq.xreplace({q: ql})
    iv_rhs = [e.xreplace(pose) for e in _interval_rhs(b, dq * DP(qr, ql), sr, sl)]
    plain_rhs = [e.xreplace(pose) for e in b["plain_rhs"]]

    def reduce(rhs: list[sp.Expr], polar: bool) -> tuple[sp.Expr, sp.Expr]:
        X_, Y_ = R_SYM + DT_SYM * rhs[0], DT_SYM * rhs[1]       # x' - x_s, y' - y_s
        th1 = A_SYM + sp.pi + DT_SYM * rhs[2]
        if polar:
            return Hyp(X_, Y_), th1 - sp.pi - Ang(X_, Y_)
        return sp.sqrt(X_ ** 2 + Y_ ** 2), th1 - sp.pi - Ang(X_, Y_)

    plain = reduce(plain_rhs, False)
    interval = reduce(iv_rhs, True)
    state = (R_SYM, A_SYM)
    jac = tuple(tuple(resolve(sp.diff(e, s)) for s in state) for e in interval)
    pjac = tuple(tuple(sp.diff(e, s) for s in state) for e in plain)
    return StepForms("r-alpha", state, _params(b), tuple(plain), tuple(resolve(e) for e in interval), jac, pjac,
                     tuple(interval), b["f_expr"], b["s_sym"], b["range"])


def _pose(vehicle: Any) -> StepForms:
    from bvtheory.model import STATE

    b = _base(vehicle)
    S = b["S"]
    u, v = S.variables
    grad = [sp.diff(S.expr, w) for w in (u, v)]
    hess = [[sp.diff(g, w) for w in (u, v)] for g in grad]
    gl = [sp.Lambda((u, v), g) for g in grad]
    hl = [[sp.Lambda((u, v), e) for e in row] for row in hess]
    xr, xl = b["xr"], b["xl"]
    dx, dy = sp.simplify(xr[0] - xl[0]), sp.simplify(xr[1] - xl[1])
    if dx.has(STATE[0]) or dy.has(STATE[1]):
        raise ValueError(f"x_r - x_l did not simplify ({dx}, {dy})")
    comps = []
    for comp in (0, 1):
        parts = tuple(type(f"SegG{comp}_d{j}", (SegmentGrad,), {"comp": comp, "wrt": j, "grad": gl, "hess": hl})
                      for j in (0, 1))
        comps.append(type(f"SegG{comp}", (SegmentGrad,), {"comp": comp, "wrt": -1, "grad": gl, "hess": hl,
                                                           "partials": parts}))
    args = (xr[0], xl[0], xr[1], xl[1])
    sr, sl = S(xr[0], xr[1]), S(xl[0], xl[1])
    iv_rhs = _interval_rhs(b, comps[0](*args) * dx + comps[1](*args) * dy, sr, sl)
    state = tuple(STATE)
    plain = tuple(s + DT_SYM * e for s, e in zip(state, b["plain_rhs"]))
    interval = tuple(s + DT_SYM * e for s, e in zip(state, iv_rhs))
    jac = tuple(tuple(resolve(sp.diff(e, s)) for s in state) for e in interval)
    pjac = tuple(tuple(sp.diff(e, s) for s in state) for e in plain)
    return StepForms("pose", state, _params(b), plain, tuple(resolve(e) for e in interval), jac, pjac,
                     interval, b["f_expr"], b["s_sym"], b["range"])


def _radial_policy(vehicle: Any) -> StepForms:
    r"""The (r, alpha) map of a vehicle driven by a policy of both readings, in two forms.

    *Plain*: the general two-sensor model of a policy (:func:`bvtheory.model.two_sensor_policy`,
    v_L = P_L(S(x_l), S(x_r)), v_R = P_R(...)) with the stimulus and the policy substituted: an
    expression policy's template, or a network's :class:`Pol` nodes. *Interval*: the turning rate
    c (v_R - v_L) (c read off the model) as c (W(s_l, s_l) + (s_r - s_l) G(s_l, s_r, s_l))
    (:class:`PolSlope`), s_r - s_l = (q_r - q_l) P[q_r, q_l] as for a connection; W(s, s) of a
    network is the :class:`PolDiag` node, of an expression the expression."""
    from bvtheory.model import P_FUNS, S_FUN, STATE, Model, sensor_positions, two_sensor_policy
    from bvtheory.policy import S_L, S_R
    from bvtheory.stimulus import X, Y

    pol = vehicle.connection
    w = written(vehicle)
    network = pol.to_dict().get("type") == "network"
    if network:
        vl_t, vr_t = pol_class(0, 0, 0)(S_L, S_R), pol_class(1, 0, 0)(S_L, S_R)
        psyms: tuple = ()
    else:
        psyms = tuple(pol.param_symbols)
        vl_t, vr_t = (w.symbolic(e) for e in pol.template(psyms))
    W = vr_t - vl_t
    u, v = sp.Dummy("u", real=True), sp.Dummy("v", real=True)
    S_l = sp.Lambda((u, v), w.symbolic(vehicle.stimulus.expr).xreplace({X: u, Y: v}))
    PL = sp.Lambda((u, v), vl_t.xreplace({S_L: u, S_R: v}))
    PR = sp.Lambda((u, v), vr_t.xreplace({S_L: u, S_R: v}))
    model = two_sensor_policy()
    xr, xl = sensor_positions()
    rl, rr = S_FUN(xl[0], xl[1]), S_FUN(xr[0], xr[1])
    fl, fr = P_FUNS[0](rl, rr), P_FUNS[1](rl, rr)
    Fr, Fl = sp.Dummy("Fr"), sp.Dummy("Fl")
    c = _turn_factor(model, Fr, Fl, fr, fl)
    prof = vehicle.stimulus.radial_profile
    if prof is None:
        raise ValueError("the certificate's stimulus is not radial: an (r, alpha) certificate needs a radial stimulus")
    (rsym,) = prof.free_symbols
    prof = w.symbolic(prof)
    q = sp.Dummy("q", positive=True)
    Pq = prof.xreplace({rsym: sp.sqrt(q)})
    h = sp.Dummy("h", positive=True)
    P1, P2 = sp.diff(Pq, q), sp.diff(Pq, q, 2)
    DP = slope_class("SlopeP", sp.Lambda(h, P1.xreplace({q: h})), sp.Lambda(h, P2.xreplace({q: h}) / 2))
    x, y, th = STATE
    xs, ys = (w.symbol(float(cc)) for cc in vehicle.stimulus.source)
    pose = {x: xs + R_SYM, y: ys, th: A_SYM + sp.pi}
    qr = ((xr[0] - xs) ** 2 + (xr[1] - ys) ** 2).xreplace(pose)
    ql = ((xl[0] - xs) ** 2 + (xl[1] - ys) ** 2).xreplace(pose)
    dq = sp.expand(qr - ql)
    if dq.has(R_SYM ** 2) or dq == 0:
        raise ValueError(f"q_r - q_l did not simplify ({dq})")
    sr, sl = Pq.xreplace({q: qr}), Pq.xreplace({q: ql})
    s = sp.Dummy("s", real=True)
    D = _POL_DIAG0(sl) if network else W.xreplace({S_L: s, S_R: s}).xreplace({s: sl})
    G = pol_slope_class(W)(sl, sr, sl)
    speed = model.speed.xreplace({fl: PL(sl, sr), fr: PR(sl, sr)})
    iv_rhs = [e.xreplace(pose) for e in Model("checker-policy-form", speed, c * (D + dq * DP(qr, ql) * G),
                                               model.params).rhs]
    plain_rhs = [e.replace(S_FUN, S_l).replace(P_FUNS[0], PL).replace(P_FUNS[1], PR).xreplace(pose)
                 for e in model.rhs]

    def reduce(rhs: list[sp.Expr], polar: bool) -> tuple[sp.Expr, sp.Expr]:
        X_, Y_ = R_SYM + DT_SYM * rhs[0], DT_SYM * rhs[1]
        th1 = A_SYM + sp.pi + DT_SYM * rhs[2]
        if polar:
            return Hyp(X_, Y_), th1 - sp.pi - Ang(X_, Y_)
        return sp.sqrt(X_ ** 2 + Y_ ** 2), th1 - sp.pi - Ang(X_, Y_)

    plain = reduce(plain_rhs, False)
    interval = reduce(iv_rhs, True)
    state = (R_SYM, A_SYM)
    jac = tuple(tuple(resolve(sp.diff(e, st)) for st in state) for e in interval)
    pjac = tuple(tuple(sp.diff(e, st) for st in state) for e in plain)
    peak = float(vehicle.stimulus.peak)
    from bvtheory.model import DELTA
    from bvtheory.model import D as D_SYM

    return StepForms("r-alpha", state, (DT_SYM, DELTA, D_SYM, *psyms, *w.symbols), tuple(plain),
                     tuple(resolve(e) for e in interval), jac, pjac, tuple(interval), sp.Integer(0), s,
                     (-TABLE_MARGIN * peak, (1 + TABLE_MARGIN) * peak))


def _structure_key(vehicle: Any, coordinates: str) -> tuple:
    return (coordinates, sp.srepr(vehicle.stimulus.expr), vehicle.connection.structure_key,
            tuple(written(vehicle).key()))


_FORMS: dict[tuple, StepForms] = {}


def build_map(vehicle: Any, coordinates: str) -> StepForms:
    """The step forms of ``vehicle`` in ``coordinates`` ("r-alpha" or "pose"), cached by the
    vehicle's structure (stimulus expression and connection structure; the numbers are
    parameters)."""
    if coordinates not in ("r-alpha", "pose"):
        raise ValueError(f"`coordinates` must be 'r-alpha' or 'pose', got {coordinates!r}")
    key = _structure_key(vehicle, coordinates)
    if key not in _FORMS:
        if len(_FORMS) > 32:
            _FORMS.clear()
        if not vehicle.has_connection:
            if coordinates != "r-alpha":
                raise ValueError("a certificate of a policy of both readings must be in (r, alpha) coordinates")
            _FORMS[key] = _radial_policy(vehicle)
        else:
            _FORMS[key] = _radial(vehicle) if coordinates == "r-alpha" else _pose(vehicle)
    return _FORMS[key]


def float_forms(forms: StepForms) -> Any:
    """A NumPy evaluator of the plain form and the exact interval form (before its enclosure
    nodes are resolved) at points, for the test that the two forms agree: Tab nodes become F's
    derivatives, Hyp/Ang hypot/atan2, a divided difference (g(a) - g(b))/(a - b) and a segment
    gradient the mean of grad S at 8 Gauss-Legendre points along the segment."""
    s = forms.s_sym
    fexpr = forms.f_expr
    T = {0: fexpr, 1: sp.diff(fexpr, s), 2: sp.diff(fexpr, s, 2)}

    gauss_t, gauss_w = np.polynomial.legendre.leggauss(8)

    def slope(x: Any) -> sp.Expr:
        a, b = x.args   # g[a, b] = int_0^1 g'(b + t (a - b)) dt, by Gauss-Legendre
        return sum(float(w) / 2 * x.first(b + (a - b) * (1 + float(t)) / 2) for t, w in zip(gauss_t, gauss_w))

    def seg(x: Any) -> sp.Expr:
        ax, bx, ay, by = x.args
        return sum(float(w) / 2 * x.grad[x.comp](bx + (ax - bx) * (1 + float(t)) / 2,
                                                 by + (ay - by) * (1 + float(t)) / 2)
                   for t, w in zip(gauss_t, gauss_w))

    def lower(e: sp.Expr) -> sp.Expr:
        e = e.replace(lambda x: isinstance(x, Slope), slope)
        e = e.replace(lambda x: isinstance(x, SegmentGrad), seg)
        e = e.replace(lambda x: isinstance(x, Tab), lambda x: T[type(x).order].xreplace({s: x.args[0]}))
        e = e.replace(lambda x: isinstance(x, Hyp), lambda x: sp.sqrt(x.args[0] ** 2 + x.args[1] ** 2))
        return e.replace(lambda x: isinstance(x, Ang), lambda x: sp.atan2(x.args[1], x.args[0]))

    args = (*forms.state, *forms.params)
    return sp.lambdify(args, [lower(e) for e in (*forms.plain, *forms.exact)], "numpy", cse=True)


def map_parameters(vehicle: Any, dt: float) -> list[float]:
    """The numbers of :attr:`StepForms.params`: [dt, delta, d, *connection parameters, *the
    written constants] (:func:`bvtheory.certificates._written.written`)."""
    return [float(dt), float(vehicle.delta), float(vehicle.d), *(float(v) for v in vehicle.connection.params),
            *written(vehicle).values]


def table_range(vehicle: Any) -> tuple[float, float]:
    peak = float(vehicle.stimulus.peak)
    return (-TABLE_MARGIN * peak, (1 + TABLE_MARGIN) * peak)


__all__ = ["Ang", "Hull", "Hyp", "Pol", "PolDiag", "PolSlope", "SegmentGrad", "Slope", "StepForms", "Tab", "build_map",
           "float_forms", "map_parameters", "resolve", "table_range"]
