r"""The vehicle's equations of motion, written once, symbolically (paper, eqs. 1-3).

**Two-sensor model** (eqs. 2-3, the model the paper simulates). With pose (x, y, theta),
e_p = (-sin theta, cos theta) pointing to the vehicle's left, the right and left sensors sit at
x_r = x - (delta/2) e_p and x_l = x + (delta/2) e_p, and

.. math::

    v = \frac{F(S(x_r)) + F(S(x_l))}{2}, \quad
    \omega = \frac{F(S(x_r)) - F(S(x_l))}{d}, \quad
    (\dot x, \dot y, \dot\theta) = (v\cos\theta, v\sin\theta, \omega).

**Continuous model** (eq. 1) is *derived* here, not typed in. Write G = F o S. Taylor's
theorem at the midpoint with offset h = -/+ (delta/2) e_p gives

.. math::

    G(\mathbf{x} + h) = \sum_k \frac{1}{k!} (h\cdot\nabla)^k G(\mathbf{x}),

so the even powers of delta cancel in omega and the odd powers in v:

.. math::

    v = G - \frac{\delta^2}{8} e_p^T D^2 G\, e_p + O(\delta^4), \qquad
    \omega = -\frac{\delta}{d} \nabla G\cdot e_p + O(\delta^3).

Keeping the leading term of v and the first-order term of omega is eq. 1. The neglected
terms are O(delta^2) in the speed and O(delta^3) in the turning rate; :func:`derive_continuous`
returns every coefficient so that tests can check which vanish.

Every numeric form (NumPy, CasADi) is generated from the :class:`Model` these functions return.
"""

from __future__ import annotations

import functools
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
import sympy as sp

from ._validate import shown
from .connection import S_SYM, Connection
from .expressions import numpy_modules
from .policy import READINGS, Policy
from .stimulus import X, Y
from .vehicle import Vehicle

THETA = sp.Symbol("theta", real=True)
DELTA = sp.Symbol("delta", positive=True)
D = sp.Symbol("d", positive=True)
#: The state symbols, in the order poses are stored: (x, y, theta).
STATE = (X, Y, THETA)

#: Undefined functions for the general (printable) forms: the stimulus S(x, y), the
#: connection F(s), and their composition G(x, y) = F(S(x, y)).
S_FUN = sp.Function("S")
F_FUN = sp.Function("F")
G_FUN = sp.Function("G")
#: Undefined functions of the general policy model: the wheel speeds v_L = P_L(S_L, S_R) and
#: v_R = P_R(S_L, S_R) of a :class:`~bvtheory.Policy` (arguments: the left reading first).
P_FUNS = (sp.Function("P_L"), sp.Function("P_R"))

#: Sensor noise (see :func:`two_sensor` with ``noisy=True``): standard normal inputs of the right
#: and left readings, and the additive and multiplicative noise intensities.
NOISE = (sp.Symbol("n_r", real=True), sp.Symbol("n_l", real=True))
SIGMA_A = sp.Symbol("sigma_a", nonnegative=True)
SIGMA_M = sp.Symbol("sigma_m", nonnegative=True)

#: Orders kept in the series of :func:`derive_continuous`.
SERIES_ORDER = 3


def _e_p() -> sp.Matrix:
    return sp.Matrix([-sp.sin(THETA), sp.cos(THETA)])


@dataclass(frozen=True, eq=False)
class Model:
    """A right-hand side (x', y', theta') = rhs(x, y, theta; params).

    Attributes
    ----------
    name : str
        ``"two-sensor"`` or ``"continuous"``.
    rhs : sympy.Matrix, shape (3, 1)
        In the symbols :data:`STATE` and :attr:`params`.
    params : tuple of sympy.Symbol
        ``(delta, d, w_0, ..., w_{N-1})`` for a concrete vehicle (the connection's parameters
        are symbolic so that one compiled function serves every weight vector); ``()`` for a
        general model in undefined S and F.
    speed, turn_rate : sympy.Expr
        v and omega.
    """

    name: str
    speed: sp.Expr
    turn_rate: sp.Expr
    params: tuple[sp.Symbol, ...] = ()
    noise: tuple[sp.Symbol, ...] = ()

    @functools.cached_property
    def rhs(self) -> sp.Matrix:
        v = self.speed
        return sp.Matrix([v * sp.cos(THETA), v * sp.sin(THETA), self.turn_rate])

    @functools.cached_property
    def drift(self) -> sp.Matrix:
        """The right-hand side with the noise inputs set to zero, shape (3, 1)."""
        return self.rhs.xreplace({n: 0 for n in self.noise})

    @functools.cached_property
    def diffusion(self) -> sp.Matrix:
        """d rhs / d noise at zero noise, shape (3, n_noise): the SDE's diffusion matrix g in
        dX = drift dt + g dW (readings perturbed by white noise of the given intensities)."""
        return self.rhs.jacobian(sp.Matrix(self.noise)).xreplace({n: 0 for n in self.noise})

    @functools.cached_property
    def jacobian(self) -> sp.Matrix:
        """d rhs / d (x, y, theta), shape (3, 3)."""
        return self.rhs.jacobian(sp.Matrix(STATE))

    @functools.cached_property
    def _np(self) -> tuple[Callable, Callable]:
        args = (*STATE, *self.params)
        mods = numpy_modules(*self.rhs)  # scipy's erf for the Monotone connection
        f = sp.lambdify(args, list(self.rhs), mods, cse=True)
        j = sp.lambdify(args, self.jacobian.tolist(), mods, cse=True)
        return f, j

    def numpy_rhs(self, poses: np.ndarray, params: np.ndarray) -> np.ndarray:
        """rhs at poses of shape (..., 3) for a parameter vector; returns (..., 3)."""
        p = np.asarray(poses, float)
        out = self._np[0](p[..., 0], p[..., 1], p[..., 2], *np.asarray(params, float))
        return np.stack([np.broadcast_to(c, p.shape[:-1]) for c in out], axis=-1)

    def numpy_jacobian(self, pose: np.ndarray, params: np.ndarray) -> np.ndarray:
        """Jacobian at one pose, shape (3, 3)."""
        p = np.asarray(pose, float)
        return np.array(self._np[1](p[0], p[1], p[2], *np.asarray(params, float)), float)

    def latex(self) -> str:
        """The three equations as a LaTeX ``aligned`` block."""
        names = [r"\dot x", r"\dot y", r"\dot\theta"]
        rows = [f"{n} &= {sp.latex(e)}" for n, e in zip(names, self.rhs)]
        return "\\begin{aligned}\n" + " \\\\\n".join(rows) + "\n\\end{aligned}"

    def __str__(self) -> str:
        names = ["x'", "y'", "theta'"]
        return "\n".join(f"{n} = {e}" for n, e in zip(names, self.rhs))


# ------------------------------------------------------------------------ the two-sensor model


def sensor_positions() -> tuple[sp.Matrix, sp.Matrix]:
    """(x_r, x_l) = x -/+ (delta/2) e_p, in the symbols (x, y, theta, delta) (section 2.1)."""
    mid = sp.Matrix([X, Y])
    return mid - DELTA / 2 * _e_p(), mid + DELTA / 2 * _e_p()


def wheel_kinematics(v_r: sp.Expr, v_l: sp.Expr) -> tuple[sp.Expr, sp.Expr]:
    """Eq. 2's conversion of the right and left wheel speeds into (v, omega) = ((v_r + v_l)/2,
    (v_r - v_l)/d): the one place the two-sensor model and :func:`wheel_speed_model` take it from."""
    return (v_r + v_l) / 2, (v_r - v_l) / D


#: A controller in the model: ``wheels(s_l, s_r) -> (v_l, v_r)`` on sympy readings.
Wheels = Callable[[sp.Expr, sp.Expr], tuple[sp.Expr, sp.Expr]]


def connection_wheels(F: Callable[[sp.Expr], sp.Expr]) -> Wheels:
    """Vehicle 3a's controller: the one connection F on each side, (F(s_l), F(s_r))."""
    return lambda sl, sr: (F(sl), F(sr))


def _wheels(S: Callable[[sp.Expr, sp.Expr], sp.Expr], wheels: Wheels,
            noisy: bool = False) -> tuple[sp.Expr, sp.Expr]:
    """Eq. 2: (v, omega) from the readings S(x_r), S(x_l) through the controller's wheel speeds.

    With ``noisy`` each reading s becomes s + (sigma_a + sigma_m s) n with n a noise input."""
    xr, xl = sensor_positions()
    sr, sl = S(xr[0], xr[1]), S(xl[0], xl[1])
    if noisy:
        sr = sr + (SIGMA_A + SIGMA_M * sr) * NOISE[0]
        sl = sl + (SIGMA_A + SIGMA_M * sl) * NOISE[1]
    v_l, v_r = wheels(sl, sr)
    return wheel_kinematics(v_r, v_l)


# ------------------------------------------------------------------------ derivation of eq. 1


@dataclass(frozen=True)
class Derivation:
    """The series of the two-sensor model's v and omega in powers of delta.

    ``speed[k]`` and ``turn_rate[k]`` are the coefficients of delta**k (k = 0..SERIES_ORDER),
    in the undefined composition G(x, y) = F(S(x, y)).
    """

    speed: tuple[sp.Expr, ...]
    turn_rate: tuple[sp.Expr, ...]

    @property
    def continuous_speed(self) -> sp.Expr:
        """The leading term of v: eq. 1's speed, G(x, y)."""
        return self.speed[0]

    @property
    def continuous_turn_rate(self) -> sp.Expr:
        """The first-order term of omega: eq. 1's heading rate."""
        return DELTA * self.turn_rate[1]


def _taylor(h: sp.Matrix, order: int) -> sp.Expr:
    """sum_{k<=order} (h . grad)^k G(x, y) / k!  (multivariate Taylor polynomial of G)."""
    g = G_FUN(X, Y)
    out = sp.Integer(0)
    for k in range(order + 1):
        for j in range(k + 1):
            dvars = [X] * j + [Y] * (k - j)
            deriv = g.diff(*dvars) if dvars else g
            out += sp.binomial(k, j) * h[0] ** j * h[1] ** (k - j) * deriv / sp.factorial(k)
    return out


@functools.cache
def derive_continuous(order: int = SERIES_ORDER) -> Derivation:
    """Expand eq. 2 in the sensor separation delta (see the module docstring).

    Returns
    -------
    Derivation
        Coefficients of delta**0..delta**order of v and omega.

    Examples
    --------
    >>> der = derive_continuous()
    >>> der.speed[0], der.speed[1], der.turn_rate[0], der.turn_rate[2]
    (G(x, y), 0, 0, 0)
    """
    e_p = _e_p()
    g_r = _taylor(-DELTA / 2 * e_p, order)
    g_l = _taylor(DELTA / 2 * e_p, order)
    v = sp.expand((g_r + g_l) / 2)
    w = sp.expand((g_r - g_l) / D)
    speed = tuple(sp.factor_terms(v.coeff(DELTA, k)) for k in range(order + 1))
    turn = tuple(sp.factor_terms(w.coeff(DELTA, k)) for k in range(order + 1))
    return Derivation(speed, turn)


# ------------------------------------------------------------------------ the models


def _stimulus_lambda(vehicle: Vehicle | None) -> sp.Lambda:
    a, b = sp.Dummy("a", real=True), sp.Dummy("b", real=True)
    if vehicle is None:
        return sp.Lambda((a, b), S_FUN(a, b))
    return sp.Lambda((a, b), vehicle.stimulus.expr.xreplace({X: a, Y: b}))


def stimulus_and_connection(vehicle: Vehicle | None) -> tuple[sp.Lambda, sp.Lambda]:
    """S as a Lambda of (x, y) and F as a Lambda of s: concrete (F with symbolic parameters) for
    a vehicle, undefined functions otherwise. A vehicle driven by a :class:`~bvtheory.Policy` has
    no F: :func:`stimulus_and_controller` covers both."""
    s = sp.Dummy("s", real=True)
    if vehicle is None:
        return _stimulus_lambda(None), sp.Lambda(s, F_FUN(s))
    if not isinstance(vehicle.connection, Connection):
        raise TypeError(f"this vehicle is driven by a policy of both readings ({type(vehicle.connection).__name__}), "
                        "not by a connection F(s) of one reading; this form needs F: for a policy use bv.attractor, "
                        "bv.basins, bv.check, bv.simulate or bv.prove_basin (radial stimuli)")
    F = vehicle.connection.template(vehicle.connection.param_symbols)
    return _stimulus_lambda(vehicle), sp.Lambda(s, F.xreplace({S_SYM: s}))


def stimulus_and_controller(vehicle: Vehicle | None) -> tuple[sp.Lambda, Wheels]:
    """S as a Lambda of (x, y) and the controller as ``wheels(s_l, s_r) -> (v_l, v_r)``: a
    connection F gives (F(s_l), F(s_r)), a policy its template (parameters symbolic); without a
    vehicle, the undefined F of vehicle 3a."""
    if vehicle is not None and isinstance(vehicle.connection, Policy):
        vl, vr = vehicle.connection.template(vehicle.connection.param_symbols)
        a, b = sp.Dummy("a", real=True), sp.Dummy("b", real=True)
        Pl, Pr = (sp.Lambda((a, b), e.xreplace(dict(zip(READINGS, (a, b))))) for e in (vl, vr))
        return _stimulus_lambda(vehicle), lambda sl, sr: (Pl(sl, sr), Pr(sl, sr))
    S, F = stimulus_and_connection(vehicle)
    return S, connection_wheels(F)


@functools.cache
def two_sensor_policy() -> Model:
    """The two-sensor model (eqs. 2-3) of a policy in undefined S and P_L, P_R (:data:`P_FUNS`):
    v_L = P_L(S(x_l), S(x_r)), v_R = P_R(S(x_l), S(x_r)).

    Examples
    --------
    >>> xl, xr = sensor_positions()[1], sensor_positions()[0]
    >>> readings = (S_FUN(*xl), S_FUN(*xr))
    >>> two_sensor_policy().turn_rate == (P_FUNS[1](*readings) - P_FUNS[0](*readings)) / D
    True
    """
    v, w = _wheels(_stimulus_lambda(None), lambda sl, sr: (P_FUNS[0](sl, sr), P_FUNS[1](sl, sr)))
    return Model("two-sensor", v, w)


def _composition(vehicle: Vehicle | None) -> sp.Lambda:
    """G = F o S as a sympy Lambda of (x, y)."""
    S, F = stimulus_and_connection(vehicle)
    a, b = sp.Dummy("a", real=True), sp.Dummy("b", real=True)
    return sp.Lambda((a, b), F(S(a, b)))


def _params(vehicle: Vehicle | None) -> tuple[sp.Symbol, ...]:
    if vehicle is None:
        return ()
    return (DELTA, D, *vehicle.connection.param_symbols)


def two_sensor(vehicle: Vehicle | None = None, noisy: bool = False) -> Model:
    """The two-sensor model (eqs. 2-3) of ``vehicle``, or in undefined S and F if None.

    With ``noisy=True`` each reading s is replaced by s + (sigma_a + sigma_m s) n, with noise
    inputs n = (n_r, n_l) (:data:`NOISE`); the parameters gain (sigma_a, sigma_m) at the end.
    :attr:`Model.drift` and :attr:`Model.diffusion` are then the SDE's coefficients.

    Examples
    --------
    >>> print(two_sensor().speed)
    F(S(-delta*sin(theta)/2 + x, delta*cos(theta)/2 + y))/2 + F(S(delta*sin(theta)/2 + x, -delta*cos(theta)/2 + y))/2
    """
    params = _params(vehicle)
    v, w = _wheels(*stimulus_and_controller(vehicle), noisy=noisy)
    if noisy:
        return Model("two-sensor-noisy", v, w, (*params, SIGMA_A, SIGMA_M), NOISE)
    return Model("two-sensor", v, w, params)


def continuous(vehicle: Vehicle | None = None) -> Model:
    """The continuous model (eq. 1), from :func:`derive_continuous` with G = F o S.

    Examples
    --------
    >>> continuous().speed
    F(S(x, y))
    """
    params = _params(vehicle)
    if vehicle is not None and isinstance(vehicle.connection, Policy):
        return _continuous_policy(vehicle, params)
    der = derive_continuous()
    G = _composition(vehicle)
    v = der.continuous_speed.replace(G_FUN, G).doit()
    w = der.continuous_turn_rate.replace(G_FUN, G).doit()
    return Model("continuous", v, w, params)


def _continuous_policy(vehicle: Vehicle, params: tuple[sp.Symbol, ...]) -> Model:
    r"""The continuous model of a policy vehicle: the two-sensor model's v and omega to the order
    in delta that eq. 1 keeps, v = v|_{delta=0} and omega = omega|_{delta=0} + delta d omega / d
    delta|_{delta=0}. With S_{L,R} = S -/+ ... (the sensors at m +/- (delta/2) e_p),

    .. math::

        v = \tfrac12 (P_L + P_R)(S, S), \qquad
        \omega = \frac{(P_R - P_L)(S, S)}{d}
            + \frac{\delta}{2d}\, (\nabla S\cdot e_p)\,
              \big[(\partial_L - \partial_R)(P_R - P_L)\big](S, S),

    which for the same-side wiring of F is eq. 1 (P_R - P_L = 0 at equal readings and
    (d_L - d_R)(P_R - P_L) = -2 F'), derived here by sympy from the two-sensor model, not typed."""
    two = two_sensor(vehicle)
    zero = {DELTA: 0}
    v = two.speed.subs(zero)
    w = two.turn_rate.subs(zero) + DELTA * sp.diff(two.turn_rate, DELTA).subs(zero)
    return Model("continuous", v, w, params)


#: Wheel-speed inputs of :func:`wheel_speed_model`, right and left.
WHEEL_SPEEDS = (sp.Symbol("v_r", real=True), sp.Symbol("v_l", real=True))


@functools.cache
def wheel_speed_model() -> Model:
    """Eq. 3 driven by the wheel speeds themselves (no stimulus, no F): the right-hand side in
    (x, y, theta) with parameters ``(d, v_r, v_l)`` (:data:`WHEEL_SPEEDS`), v and omega from
    :func:`wheel_kinematics`. What a controller that sets the wheel speeds directly drives, e.g.
    the Gymnasium environment of :mod:`learn.gym_env`.

    Examples
    --------
    >>> print(wheel_speed_model().rhs.T)
    Matrix([[(v_l/2 + v_r/2)*cos(theta), (v_l/2 + v_r/2)*sin(theta), (-v_l + v_r)/d]])
    """
    vr, vl = WHEEL_SPEEDS
    v, w = wheel_kinematics(vr, vl)
    return Model("wheel-speeds", v, w, (D, vr, vl))


#: Models by name: the registry the integrator, the analysis and the CLI read.
MODELS: dict[str, Callable[[Vehicle | None], Model]] = {
    "two-sensor": two_sensor,
    "continuous": continuous,
}

_CACHE: dict[tuple, Model] = {}


def model_of(vehicle: Vehicle, name: str = "two-sensor", *, noisy: bool = False) -> Model:
    """The (cached) model ``name`` of ``vehicle``; vehicles that differ only in geometry and
    connection parameter values share one Model. ``noisy`` (two-sensor only) adds sensor noise."""
    if name not in MODELS:
        raise ValueError(f"`model` must be one of {sorted(MODELS)}, got {shown(name)}")
    if noisy and name != "two-sensor":
        raise ValueError(f"sensor noise is modelled for the two-sensor model only, not {shown(name)}")
    key = (name, noisy, sp.srepr(vehicle.stimulus.expr), vehicle.connection.structure_key)
    if key not in _CACHE:
        _CACHE[key] = two_sensor(vehicle, noisy=True) if noisy else MODELS[name](vehicle)
    return _CACHE[key]
