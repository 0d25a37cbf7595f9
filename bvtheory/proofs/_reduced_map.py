r"""The two-sensor vehicle's Euler step as an exact map of (r, alpha), derived from the model.

For a radial stimulus S(|x - x_s|) the two-sensor model (eqs. 2-3) is invariant under rotations
about the source, so one Euler step depends on the pose only through

* r, the distance of the sensor midpoint from the source, and
* alpha = theta - atan2(-(y - y_s), -(x - x_s)) (mod 2 pi), the heading error (0 = facing the
  source).

:func:`reduced_map` builds (r, alpha) -> (r', alpha') from the symbolic model of
:mod:`bvtheory.model` by sympy, not by hand: it substitutes the pose (x_s + r, y_s, alpha + pi)
(on the x axis to the right of the source, heading alpha + pi, so that alpha = 0 faces the source)
into the model's right-hand side, takes one Euler step

.. math:: (x', y', \theta') = (x, y, \theta) + dt\,\mathrm{rhs}(x, y, \theta),

and converts back with r' = sqrt(X^2 + Y^2), (X, Y) = (x' - x_s, y' - y_s), and

.. math:: \alpha' = \theta' - \pi - \operatorname{atan2}(Y, X)

which equals theta' - atan2(-Y, -X) modulo 2 pi (atan2(-Y, -X) = atan2(Y, X) + pi mod 2 pi). This
form is chosen because (X, Y) is close to (r, 0) after one step, far from atan2's branch cut on
the negative X axis; the cut is met only when a step carries the vehicle over the source. The
result is ``alpha' = alpha + dt*omega - atan2(Y, X)``: **not wrapped**, so alpha' is a smooth
function of (r, alpha) wherever (X, Y) stays off the cut, and 2 pi-periodic in alpha.

**The interval form.** The turning rate omega = (F(s_r) - F(s_l))/d is a difference of two nearly
equal numbers (the sensors are delta apart), multiplied by 1/d: evaluated term by term in interval
arithmetic its enclosure is dominated by the dependency problem, and so is its derivative. The
map therefore has a second, *equal* form, :attr:`StepMap.iv_exprs`, for the interval evaluator: with
q_r, q_l the squared sensor distances from the source and P the stimulus profile as a function of
squared distance (S = P(q)),

.. math::

    F(s_r) - F(s_l) = (q_r - q_l)\, P[q_r, q_l]\, F[s_r, s_l], \qquad q_r - q_l = -2\delta r \sin\alpha

(sympy's expansion), where g[a, b] = (g(a) - g(b))/(a - b) is a divided difference
(:class:`DividedDifference`). The interval backend encloses g[a, b] by g'(hull(a, b)) and its partial
derivatives by g''(hull(a, b))/2 (mean-value theorem; integral form of the remainder). The pieces
(S, F, the sensor positions) are the model's own (:mod:`bvtheory.model`); a test checks that both
forms agree.

The parameters (dt, delta, d and the connection's parameters) stay sympy symbols, and so do the
written constants of the stimulus and the controller (:mod:`bvtheory.proofs._constants`: the maps
are built from a :class:`~bvtheory.proofs._constants.SymbolicVehicle`): numeric values enter only
at evaluation, so sympy never folds two float constants into a rounded third one and
the interval evaluation (:mod:`bvtheory.proofs._numpy_intervals`) encloses exactly the map the float evaluation
computes with round-to-nearest.

:func:`pose_map` is the same one Euler step on the full pose (x, y, theta), for non-radial stimuli.
"""

from __future__ import annotations

import functools
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np
import sympy as sp

from ..expressions import numpy_modules
from ..model import DELTA, STATE, Model, sensor_positions, stimulus_and_connection, two_sensor
from ..model import D as D_SYM
from ..vehicle import Vehicle
from ._constants import SymbolicVehicle, constants

#: Relative margin of the connection's enclosure table beyond [0, S(source)].
TABLE_MARGIN = 0.25

R = sp.Symbol("r", nonnegative=True)
ALPHA = sp.Symbol("alpha", real=True)
DT = sp.Symbol("dt", positive=True)


class DividedDifference(sp.Function):
    """g[a, b] = (g(a) - g(b)) / (a - b) (g'(a) where a = b) of a one-variable function g.

    Subclasses made by :func:`divided_difference` carry ``g`` (a sympy Lambda) and ``order``: 0 for
    g[a, b] itself, 1 and 2 for its partial derivatives in a and b. Only the interval backend
    evaluates these: g[a, b] lies in g'(hull(a, b)), each partial derivative in g''(hull(a, b))/2.
    """

    nargs = 2
    g: sp.Lambda
    order: int = 0
    partials: tuple = ()

    def fdiff(self, argindex: int = 1) -> sp.Expr:
        if self.order != 0:
            raise NotImplementedError("second derivatives of a divided difference are not needed")
        return self.partials[argindex - 1](*self.args)

    #: optional Univariate class of g' (then g[a, b] encloses as dg(hull), partials as dg'(hull)/2)
    dg: Any = None

    def enclosure_expr(self, h: sp.Symbol) -> sp.Expr:
        """The expression in the hull variable h whose interval value encloses this node."""
        if self.dg is not None:
            return self.dg(h) if self.order == 0 else self.dg.derivative_class(h) / 2
        x = self.g.variables[0]
        k = 1 if self.order == 0 else 2
        e = sp.diff(self.g.expr, x, k).xreplace({x: h})
        return e if self.order == 0 else e / 2


class PolarRadius(sp.Function):
    """hypot(X, Y), for the interval form: its partial derivatives are cos and sin of the polar
    angle (instead of X / hypot, Y / hypot, whose interval quotients overestimate badly where X
    varies over a box: the enclosure of d r'/d r was [0.78, 1.14] where it is 0.943)."""

    nargs = 2

    def fdiff(self, argindex: int = 1) -> sp.Expr:
        phi = PolarAngle(*self.args)
        return sp.cos(phi) if argindex == 1 else sp.sin(phi)

    def interval_expr(self) -> sp.Expr:
        X, Y = self.args
        return sp.sqrt(X**2 + Y**2)


class PolarAngle(sp.Function):
    """atan2(Y, X) of the arguments (X, Y), with derivatives (-sin, cos)(angle) / radius."""

    nargs = 2

    def fdiff(self, argindex: int = 1) -> sp.Expr:
        phi, rho = PolarAngle(*self.args), PolarRadius(*self.args)
        return -sp.sin(phi) / rho if argindex == 1 else sp.cos(phi) / rho

    def interval_expr(self) -> sp.Expr:
        X, Y = self.args
        return sp.atan2(Y, X)


class Univariate(sp.Function):
    """g(s) of a one-variable function g kept as one node (not inlined), for the interval
    backend: it encloses g, g' and g'' over an argument interval from a table of enclosures on a
    fine partition of a range (see :class:`bvtheory.proofs._numpy_intervals.Table`), instead of evaluating g's
    expression (a 10-kernel RBF is 10 terms whose interval sum overestimates). Subclasses made by
    :func:`univariate` carry ``g`` and ``order`` (0, 1, 2: g, g', g'')."""

    nargs = 1
    g: sp.Lambda
    order: int = 0
    derivative_class: Any = None
    table_range: tuple[float, float] = (0.0, 1.0)

    def fdiff(self, argindex: int = 1) -> sp.Expr:
        if self.derivative_class is None:
            raise NotImplementedError("third derivatives of a tabulated function are not needed")
        return self.derivative_class(*self.args)

    @classmethod
    def derivative_expr(cls, h: sp.Symbol) -> sp.Expr:
        """g^(order) as an expression in h."""
        x = cls.g.variables[0]
        return sp.diff(cls.g.expr, x, cls.order).xreplace({x: h})


def univariate(name: str, g: sp.Lambda, table_range: tuple[float, float]) -> Any:
    """The :class:`Univariate` classes of g, g', g'' (each differentiates to the next)."""
    cls: Any = None
    for order in (2, 1, 0):
        cls = type(f"{name}{chr(39) * order}", (Univariate,),
                   {"g": g, "order": order, "derivative_class": cls, "table_range": table_range})
    return cls


def connection_univariate(name: str, vehicle: Vehicle, g: sp.Lambda, table_range: tuple[float, float]) -> Any:
    """The :class:`Univariate` classes of the vehicle's F (``g`` its Lambda): as
    :func:`univariate` for an expression; for a table or a network (whose expression the interval
    backend cannot evaluate) classes whose pieces are enclosed from the connection's own data
    (:mod:`bvtheory.proofs._connection_enclosures`) and whose value outside the table's range is
    unknown (NaN)."""
    from ._connection_enclosures import encloses_itself, piece_enclosures

    conn = vehicle.connection
    if not encloses_itself(conn):
        return univariate(name, g, table_range)
    cls: Any = None
    for order in (2, 1, 0):
        def enclosure(lo: np.ndarray, hi: np.ndarray, values: Any, order: int = order) -> tuple:
            return piece_enclosures(conn, lo, hi, order, values)

        cls = type(f"{name}{chr(39) * order}", (Univariate,),
                   {"g": g, "order": order, "derivative_class": cls, "table_range": table_range,
                    "piece_enclosure": staticmethod(enclosure),
                    "derivative_expr": classmethod(lambda c, h: sp.nan)})
    return cls


def divided_difference(name: str, g: sp.Lambda, dg: Any = None) -> type:
    """The :class:`DividedDifference` class of ``g`` (with its two partial-derivative classes)."""
    parts = tuple(type(f"{name}_d{i}", (DividedDifference,), {"g": g, "order": i, "dg": dg}) for i in (1, 2))
    return type(name, (DividedDifference,), {"g": g, "order": 0, "partials": parts, "dg": dg})


class SegmentGradient(sp.Function):
    """G_i(a_x, b_x, a_y, b_y) = int_0^1 dS/dx_i (b + t (a - b)) dt, the mean of one component of
    the gradient of a two-variable function S along the segment from b to a, so that

    S(a) - S(b) = G_x (a_x - b_x) + G_y (a_y - b_y)

    exactly (fundamental theorem of calculus along the segment). Subclasses made by
    :func:`segment_gradient` carry ``S`` (a sympy Lambda of two variables), ``comp`` (0: x,
    1: y) and, for the partial derivatives, ``wrt`` (0 or 1). Only the interval backend evaluates
    these: the segment lies in the box hull(a_x, b_x) x hull(a_y, b_y), so G_i lies in
    dS/dx_i(box) and each partial derivative (d/da_j = int t S_ij, d/db_j = int (1 - t) S_ij) in
    S_ij(box) / 2.
    """

    nargs = 4
    S: sp.Lambda
    comp: int = 0
    wrt: int = -1
    partials: tuple = ()

    def fdiff(self, argindex: int = 1) -> sp.Expr:
        if self.wrt >= 0:
            raise NotImplementedError("second derivatives of a segment gradient are not needed")
        return self.partials[(argindex - 1) // 2](*self.args)

    def enclosure_expr(self, hx: sp.Symbol, hy: sp.Symbol) -> sp.Expr:
        """The expression in the hull variables whose interval value encloses this node."""
        u, v = self.S.variables
        e = sp.diff(self.S.expr, (u, v)[self.comp])
        if self.wrt >= 0:
            e = sp.diff(e, (u, v)[self.wrt]) / 2
        return e.xreplace({u: hx, v: hy})


def segment_gradient(name: str, S: sp.Lambda) -> tuple[Any, Any]:
    """The :class:`SegmentGradient` classes (G_x, G_y) of ``S``, each with its partial classes."""
    out = []
    for comp in (0, 1):
        parts = tuple(type(f"{name}{comp}_d{j}", (SegmentGradient,), {"S": S, "comp": comp, "wrt": j})
                      for j in (0, 1))
        out.append(type(f"{name}{comp}", (SegmentGradient,), {"S": S, "comp": comp, "partials": parts}))
    return out[0], out[1]


@dataclass(frozen=True, eq=False)
class StepMap:
    """One Euler step as sympy expressions, with the Jacobian, and a NumPy evaluator.

    Attributes
    ----------
    state : tuple of sympy.Symbol
        (r, alpha) for the reduced map, (x, y, theta) for the pose map.
    exprs : tuple of sympy.Expr
        The next state, one expression per state variable, in ``state`` and ``params``.
    params : tuple of sympy.Symbol
        (dt, delta, d, *connection parameters, *the written constants' symbols).
    periodic : tuple of bool
        Per state variable: 2 pi-periodic (alpha, theta).
    iv_exprs : tuple of sympy.Expr, optional
        An equal form of ``exprs`` for interval evaluation (see the module doc); default ``exprs``.
    plain_iv_exprs : tuple of sympy.Expr, optional
        The plain form as the interval evaluator sees it; default ``exprs``. For a table or a
        network (whose F in ``exprs`` is a ``Piecewise`` or an opaque network node) the same
        model with F a tabulated node enclosed from the connection's data
        (:func:`connection_univariate`).
    """

    state: tuple[sp.Symbol, ...]
    exprs: tuple[sp.Expr, ...]
    params: tuple[sp.Symbol, ...]
    periodic: tuple[bool, ...]
    iv_exprs: tuple[sp.Expr, ...] | None = None
    plain_iv_exprs: tuple[sp.Expr, ...] | None = None

    @property
    def plain_interval_exprs(self) -> tuple[sp.Expr, ...]:
        return self.exprs if self.plain_iv_exprs is None else self.plain_iv_exprs

    @functools.cached_property
    def plain_interval_jacobian(self) -> tuple[tuple[sp.Expr, ...], ...]:
        """d plain_interval_exprs / d state."""
        if self.plain_iv_exprs is None:
            return self.jacobian
        return tuple(tuple(sp.diff(e, s) for s in self.state) for e in self.plain_iv_exprs)

    @property
    def interval_exprs(self) -> tuple[sp.Expr, ...]:
        return self.exprs if self.iv_exprs is None else self.iv_exprs

    @functools.cached_property
    def interval_jacobian(self) -> tuple[tuple[sp.Expr, ...], ...]:
        """d interval_exprs / d state (row i = component i)."""
        return tuple(tuple(sp.diff(e, s) for s in self.state) for e in self.interval_exprs)

    @functools.cached_property
    def jacobian(self) -> tuple[tuple[sp.Expr, ...], ...]:
        """d next / d state as nested tuples (row i = component i)."""
        return tuple(tuple(sp.diff(e, s) for s in self.state) for e in self.exprs)

    @functools.cached_property
    def _np(self) -> Callable:
        mods = numpy_modules(*self.exprs)
        return sp.lambdify((*self.state, *self.params), list(self.exprs), mods, cse=True)

    @functools.cached_property
    def _np_jac(self) -> Callable:
        flat = [e for row in self.jacobian for e in row]
        mods = numpy_modules(*flat)
        return sp.lambdify((*self.state, *self.params), flat, mods, cse=True)

    def __call__(self, z: np.ndarray, params: np.ndarray) -> np.ndarray:
        """The map at states ``z`` of shape (..., dim); returns (..., dim) (angles not wrapped)."""
        z = np.asarray(z, float)
        out = self._np(*np.moveaxis(z, -1, 0), *np.asarray(params, float))
        return np.stack([np.broadcast_to(c, z.shape[:-1]) for c in out], axis=-1)

    def jac(self, z: np.ndarray, params: np.ndarray) -> np.ndarray:
        """The Jacobian at states ``z`` (..., dim): shape (..., dim, dim)."""
        z = np.asarray(z, float)
        n = len(self.state)
        out = self._np_jac(*np.moveaxis(z, -1, 0), *np.asarray(params, float))
        flat = np.stack([np.broadcast_to(c, z.shape[:-1]) for c in out], axis=-1)
        return flat.reshape(*z.shape[:-1], n, n)

    def iterate(self, z0: np.ndarray, params: np.ndarray, n: int) -> np.ndarray:
        """``n`` steps from ``z0`` (..., dim): the orbit, shape (n + 1, ..., dim)."""
        out = [np.asarray(z0, float)]
        for _ in range(n):
            out.append(self(out[-1], params))
        return np.stack(out)


def map_params(vehicle: Vehicle, dt: float) -> np.ndarray:
    """The numeric parameter vector of :func:`reduced_map` / :func:`pose_map`: [dt, delta, d, *F,
    *the written constants] (:func:`bvtheory.proofs._constants.constants`)."""
    return np.concatenate([[float(dt)], vehicle.params, constants(vehicle).values])


def _model(sv: SymbolicVehicle) -> Model:
    """The model's two-sensor right-hand side (:func:`bvtheory.model.two_sensor`) of the symbolic
    vehicle, its parameters (delta, d, *F, *the constants' symbols)."""
    m = two_sensor(sv)  # type: ignore[arg-type]
    return Model(m.name, m.speed, m.turn_rate, (*m.params, *sv.constants.symbols))


def _euler_step(sv: SymbolicVehicle) -> tuple[sp.Matrix, tuple[sp.Symbol, ...]]:
    model = _model(sv)
    state = sp.Matrix(STATE)
    return state + DT * model.rhs, (DT, *model.params)


_MAPS: dict[tuple, StepMap] = {}


def _key(kind: str, vehicle: Vehicle) -> tuple:
    # the parameters are symbols, so one map serves every vehicle of the same structure (and
    # written constants: their symbols' order in the parameter vector is theirs)
    return (kind, sp.srepr(vehicle.stimulus.expr), vehicle.connection.structure_key, constants(vehicle).values)


def _to_reduced_step(step: sp.Matrix, xs: sp.Expr, ys: sp.Expr, polar: bool = False) -> tuple[sp.Expr, sp.Expr]:
    """(r', alpha') of one Euler step from the pose (xs + r, ys, alpha + pi); ``polar``: with the
    :class:`PolarRadius` / :class:`PolarAngle` nodes of the interval form."""
    X, Y, TH = STATE
    nxt = step.xreplace({X: xs + R, Y: ys, TH: ALPHA + sp.pi})
    dx, dy = nxt[0] - xs, nxt[1] - ys
    if polar:
        return PolarRadius(dx, dy), nxt[2] - sp.pi - PolarAngle(dx, dy)
    return sp.sqrt(dx**2 + dy**2), nxt[2] - sp.pi - sp.atan2(dy, dx)


def _build_reduced(vehicle: Vehicle) -> StepMap:
    from ..policy import Policy

    sv = SymbolicVehicle(vehicle)
    if isinstance(vehicle.connection, Policy):
        return _build_reduced_policy(sv)
    step, params = _euler_step(sv)
    xs, ys = sv.stimulus.source
    r1, a1 = _to_reduced_step(step, xs, ys)
    Fu = _connection_nodes(sv)
    plain = None
    if _encloses_itself(vehicle):   # the model's own step with F the tabulated node
        plain = _to_reduced_step(_tabulated_step(sv, Fu), xs, ys)
    return StepMap((R, ALPHA), (r1, a1), params, (False, True), _interval_form(sv, xs, ys, Fu), plain)


def _encloses_itself(vehicle: Vehicle) -> bool:
    from ._connection_enclosures import encloses_itself

    return encloses_itself(vehicle.connection)


def _connection_nodes(sv: SymbolicVehicle) -> Any:
    """The :class:`Univariate` classes of the vehicle's F on its table range (both interval forms
    share them, so each table is built once)."""
    _, F = stimulus_and_connection(sv)  # type: ignore[arg-type]
    peak = sv.stimulus.peak
    return connection_univariate("F", sv.vehicle, F, (-TABLE_MARGIN * peak, (1 + TABLE_MARGIN) * peak))


def _tabulated_step(sv: SymbolicVehicle, Fu: Any) -> sp.Matrix:
    """One Euler step of the model's two-sensor right-hand side (:func:`bvtheory.model._wheels`, the
    model's own wheels) with F the tabulated node ``Fu``."""
    from ..model import _wheels, connection_wheels

    S, _ = stimulus_and_connection(sv)  # type: ignore[arg-type]
    v, w = _wheels(S, connection_wheels(Fu))
    m = Model("two-sensor-tabulated", v, w, _model(sv).params)
    return sp.Matrix(STATE) + DT * m.rhs


def _squared_distances(vehicle: SymbolicVehicle, xs: sp.Expr, ys: sp.Expr) -> tuple[sp.Lambda, sp.Expr, sp.Expr]:
    """(P, q_r, q_l): the radial profile as a function of the squared distance, P(q) = S(sqrt(q)),
    and the squared distances of the right and left sensors from the source (xs, ys) at the reduced
    pose (x, y, theta) = (xs + r, ys, alpha + pi), so that the readings are P(q_r), P(q_l)."""
    prof = vehicle.stimulus.radial_profile
    rsym = sp.Symbol("r", nonnegative=True)
    q = sp.Dummy("q", positive=True)
    P = sp.Lambda(q, prof.xreplace({rsym: sp.sqrt(q)}))
    X, Y, TH = STATE
    pose = {X: xs + R, Y: ys, TH: ALPHA + sp.pi}
    xr, xl = sensor_positions()
    qr = ((xr[0] - xs) ** 2 + (xr[1] - ys) ** 2).xreplace(pose)
    ql = ((xl[0] - xs) ** 2 + (xl[1] - ys) ** 2).xreplace(pose)
    return P, qr, ql


def _interval_form(vehicle: SymbolicVehicle, xs: sp.Expr, ys: sp.Expr, Fu: Any = None) -> tuple[sp.Expr, sp.Expr]:
    """The reduced map with the turning rate in divided-difference form (see the module doc)."""
    model = _model(vehicle)
    _, F = stimulus_and_connection(vehicle)  # type: ignore[arg-type]
    P, qr, ql = _squared_distances(vehicle, xs, ys)
    sr, sl = P(qr), P(ql)
    DP = divided_difference("DD_S", P)
    # F, F', F'' tabulated on [0, S(source)] with a margin (arguments outside fall back to F's
    # expression); F[s_r, s_l] enclosed by F'(hull), its partials by F''(hull)/2
    Fu = _connection_nodes(vehicle) if Fu is None else Fu
    DF = divided_difference("DD_F", F, Fu.derivative_class)
    F = Fu
    diff_q = sp.expand(qr - ql)
    if diff_q.has(R**2) or not diff_q.has(DELTA):  # pragma: no cover (the expansion cancels r^2)
        raise AssertionError(f"q_r - q_l did not simplify: {diff_q}")
    v = (F(sr) + F(sl)) / 2
    w = diff_q * DP(qr, ql) * DF(sr, sl) / D_SYM
    # v and w are already in (r, alpha); the model's rhs supplies (v cos theta, v sin theta, w)
    m = Model("two-sensor-dd", v, w, model.params)
    step = sp.Matrix(STATE) + DT * m.rhs
    return _to_reduced_step(step, xs, ys, polar=True)


class PolicySlope(sp.Function):
    r"""G(x, x, a, b) = \int_0^1 \partial_2 W(x, b + t (a - b)) dt for the wheel-speed difference
    W(s_l, s_r) = v_R - v_L of a policy, so that W(s_l, s_r) = W(s_l, s_l) + (s_r - s_l)
    G(s_l, s_l, s_r, s_l) exactly (the fundamental theorem of calculus in the second reading).
    The first argument is written twice so that the interval backend's pairwise hulls give the
    box {x} x hull(a, b) holding the segment: G lies in d_2 W over it, dG/dx in d_12 W there,
    dG/da and dG/db (weights t and 1 - t) in d_22 W there over 2. Subclasses made by
    :func:`policy_slope` carry ``W`` (an expression in :data:`bvtheory.policy.S_L`, ``S_R``)
    and ``part``: "" for G, "x" for dG/dx, "ab" for dG/da = dG/db's enclosure."""

    nargs = 4
    W: sp.Expr
    part: str = ""
    partials: tuple = ()

    def fdiff(self, argindex: int = 1) -> sp.Expr:
        if self.part:
            raise NotImplementedError("second derivatives of a policy slope are not needed")
        if argindex == 2:
            return sp.Integer(0)
        return self.partials[0 if argindex == 1 else 1](*self.args)

    def enclosure_expr(self, hx: sp.Symbol, hab: sp.Symbol) -> sp.Expr:
        from ..policy import S_L, S_R

        e = {"": sp.diff(self.W, S_R), "x": sp.diff(self.W, S_L, S_R), "ab": sp.diff(self.W, S_R, 2) / 2}[self.part]
        return e.xreplace({S_L: hx, S_R: hab})


def policy_slope(name: str, W: sp.Expr) -> Any:
    """The :class:`PolicySlope` class of W with its partial classes."""
    parts = tuple(type(f"{name}_{p}", (PolicySlope,), {"W": W, "part": p}) for p in ("x", "ab"))
    return type(name, (PolicySlope,), {"W": W, "part": "", "partials": parts})


class MeanValue(sp.Function):
    """g(s) for a one-variable expression g that holds opaque nodes (a network's W(s, s)), kept as
    one node: the interval backend encloses it by g(x) met with the mean-value form
    g(c) + g'(x) (x - c) about the centre c of the argument interval, so that a difference of
    nearly equal network outputs (v_R - v_L at equal readings) is not lost to the dependency
    problem. Subclasses made by :func:`mean_value` carry ``mean_value_of`` (a Lambda)."""

    nargs = 1
    mean_value_of: sp.Lambda

    def fdiff(self, argindex: int = 1) -> sp.Expr:
        g = self.mean_value_of
        (x,) = g.variables
        return sp.diff(g.expr, x).xreplace({x: self.args[0]})


def mean_value(name: str, g: sp.Lambda) -> Any:
    return type(name, (MeanValue,), {"mean_value_of": g})


def _build_reduced_policy(vehicle: SymbolicVehicle) -> StepMap:
    """The reduced map of a vehicle driven by a policy: the derived map (the model with the
    policy's template, :func:`bvtheory.model.two_sensor`) as the plain form, and the interval
    form of :func:`_policy_interval_form`."""
    step, params = _euler_step(vehicle)
    xs, ys = vehicle.stimulus.source
    r1, a1 = _to_reduced_step(step, xs, ys)
    return StepMap((R, ALPHA), (r1, a1), params, (False, True), _policy_interval_form(vehicle, xs, ys), None)


def _policy_interval_form(vehicle: SymbolicVehicle, xs: sp.Expr, ys: sp.Expr) -> tuple[sp.Expr, sp.Expr]:
    r"""The reduced map of a policy with the turning rate in a form free of the dependency problem.

    With W(s_l, s_r) = v_R - v_L (the model's turning rate is W / d, :func:`bvtheory.model.wheel_kinematics`)

    .. math:: W(s_l, s_r) = W(s_l, s_l) + (s_r - s_l)\, G(s_l, s_l, s_r, s_l),
              \qquad s_r - s_l = (q_r - q_l) P[q_r, q_l]

    (:class:`PolicySlope`; the reading difference as in :func:`_interval_form`). For vehicle 3a's
    wiring W(s, s) = 0 and G = F[s_r, s_l]: the connection's form. W(s, s) of a network is one
    :class:`MeanValue` node; of an expression, the expression."""
    from ..model import wheel_kinematics
    from ..policy import S_L, S_R

    pol = vehicle.connection
    vl, vr = pol.template(pol.param_symbols)
    W = vr - vl
    P, qr, ql = _squared_distances(vehicle, xs, ys)
    sr, sl = P(qr), P(ql)
    diff_q = sp.expand(qr - ql)
    if diff_q.has(R**2) or not diff_q.has(DELTA):  # pragma: no cover (the expansion cancels r^2)
        raise AssertionError(f"q_r - q_l did not simplify: {diff_q}")
    ds = diff_q * divided_difference("DD_S", P)(qr, ql)
    s = sp.Dummy("s", real=True)
    diag = W.xreplace({S_L: s, S_R: s})
    opaque = any(getattr(f, "policy_node", None) is not None for f in diag.atoms(sp.Function))
    # a network's outputs at equal readings as nodes of the one reading (their derivatives along
    # the diagonal enclosed directly, not as sums of separately enclosed partials)
    diag = diag.xreplace({f: f.policy_node[0].diagonal_node(f.policy_node[1])(f.args[0])
                          for f in diag.atoms(sp.Function) if getattr(f, "policy_node", None) is not None
                          and f.args[0] == f.args[1] and f.policy_node[2] == f.policy_node[3] == 0})
    D = mean_value("W_diag", sp.Lambda(s, diag))(sl) if opaque else diag.xreplace({s: sl})
    G = policy_slope("G_W", W)(sl, sl, sr, sl)
    on = {S_L: sl, S_R: sr}
    v, _ = wheel_kinematics(vr.xreplace(on), vl.xreplace(on))
    _, w = wheel_kinematics(D + ds * G, sp.Integer(0))
    m = Model("two-sensor-policy-dd", v, w, _model(vehicle).params)
    step = sp.Matrix(STATE) + DT * m.rhs
    return _to_reduced_step(step, xs, ys, polar=True)


def reduced_map(vehicle: Vehicle) -> StepMap:
    """The exact (r, alpha) Euler map of a vehicle with a radial stimulus (see the module doc).

    Raises ValueError if the stimulus is not radial.

    Examples
    --------
    >>> import bvtheory as bv
    >>> veh = bv.Vehicle(bv.inverse_square(), bv.linear(s0=3.0))
    >>> f = reduced_map(veh)
    >>> f([[3.0, 0.1]], map_params(veh, 0.05)).shape
    (1, 2)
    """
    if not vehicle.stimulus.is_radial:
        raise ValueError("`vehicle` must have a radial stimulus for the (r, alpha) map; "
                         "use pose_map for the full pose")
    key = _key("reduced", vehicle)
    if key not in _MAPS:
        _MAPS[key] = _build_reduced(vehicle)
    return _MAPS[key]


def pose_map(vehicle: Vehicle) -> StepMap:
    """One Euler step of the two-sensor model on the pose (x, y, theta) (theta not wrapped).

    Its :attr:`StepMap.iv_exprs` is the equal form for interval evaluation (see
    :func:`_pose_interval_form`)."""
    key = _key("pose", vehicle)
    if key not in _MAPS:
        sv = SymbolicVehicle(vehicle)
        step, params = _euler_step(sv)
        Fu = _connection_nodes(sv)
        plain = tuple(_tabulated_step(sv, Fu)) if _encloses_itself(vehicle) else None
        _MAPS[key] = StepMap(tuple(STATE), tuple(step), params, (False, False, True),
                             _pose_interval_form(sv, Fu), plain)
    return _MAPS[key]


def _pose_interval_form(vehicle: SymbolicVehicle, Fu: Any = None) -> tuple[sp.Expr, ...]:
    """The pose map with the turning rate in mean-value form, for the interval evaluator.

    omega = (F(s_r) - F(s_l)) / d with s_r - s_l = S(x_r) - S(x_l) = G . (x_r - x_l), G the mean
    of grad S along the segment between the sensors (:class:`SegmentGradient`), and
    x_r - x_l = -delta e_p (sympy's simplification of the model's sensor positions), so
    F(s_r) - F(s_l) = F[s_r, s_l] G . (x_r - x_l) as in the reduced map's interval form; F, F', F''
    are tabulated univariate nodes. Evaluated term by term, the difference of the two nearly equal
    readings (times 1/d) loses the turning rate, and its derivative, to the dependency problem."""
    model = _model(vehicle)
    S, F = stimulus_and_connection(vehicle)  # type: ignore[arg-type]
    xr, xl = sensor_positions()
    sr, sl = S(xr[0], xr[1]), S(xl[0], xl[1])
    Gx, Gy = segment_gradient("SG_S", S)
    dx, dy = sp.simplify(xr[0] - xl[0]), sp.simplify(xr[1] - xl[1])
    if dx.has(STATE[0]) or dy.has(STATE[1]):  # pragma: no cover (the sensors are a rigid pair)
        raise AssertionError(f"x_r - x_l did not simplify: {dx}, {dy}")
    args = (xr[0], xl[0], xr[1], xl[1])
    Fu = _connection_nodes(vehicle) if Fu is None else Fu
    DF = divided_difference("DD_F", F, Fu.derivative_class)
    v = (Fu(sr) + Fu(sl)) / 2
    w = DF(sr, sl) * (Gx(*args) * dx + Gy(*args) * dy) / D_SYM
    m = Model("two-sensor-mv", v, w, model.params)
    return tuple(sp.Matrix(STATE) + DT * m.rhs)


def to_reduced(poses: np.ndarray, source: tuple[float, float]) -> np.ndarray:
    """Poses (..., 3) -> (r, alpha) (..., 2), alpha = wrap(theta - atan2(-(y - ys), -(x - xs))) in
    [-pi, pi)."""
    p = np.asarray(poses, float)
    dx, dy = p[..., 0] - source[0], p[..., 1] - source[1]
    a = p[..., 2] - np.arctan2(-dy, -dx)
    return np.stack([np.hypot(dx, dy), np.mod(a + np.pi, 2 * np.pi) - np.pi], axis=-1)


def from_reduced(z: np.ndarray, source: tuple[float, float]) -> np.ndarray:
    """(r, alpha) (..., 2) -> the pose (xs + r, ys, alpha + pi) (..., 3)."""
    z = np.asarray(z, float)
    return np.stack([source[0] + z[..., 0], np.full(z.shape[:-1], float(source[1])), z[..., 1] + np.pi], axis=-1)
