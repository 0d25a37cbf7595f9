r"""Steps: every one-step map of the vehicle, built once from the symbolic model.

A *step* advances a state by one fixed time step ``dt``. It is a CasADi SX Function of one
state, ``step(x[S], p[n_p]) -> x'`` or, with a per-step input (the noise increments),
``step(x[S], p[n_p], u[U]) -> x'``, wrapped in a :class:`Step` that carries the key the roll-out
layer (:mod:`bvtheory.rollout`) caches its kernels under. Nothing here loops over steps or
poses: that is the roll-out layer's job, and every step below runs on every backend.

The steps (p = [delta, d, *F.params] unless said otherwise):

* :func:`plain_step`: Euler or RK4 (:data:`FIXED_STEP`) of any :class:`~bvtheory.Model`
  (two-sensor or continuous), translated directly (:func:`casadi_rhs`);
* :func:`fast_step`: Euler or RK4 of the two-sensor model in the exact fast form of
  :mod:`bvtheory.fast` (shared sub-expressions, Gaussian sums in two exponentials per block):
  what :func:`bvtheory.simulate` rolls;
* :func:`em_step`: Euler-Maruyama of the noisy two-sensor model (:mod:`bvtheory.noise`),
  ``x' = (x + f(x) dt) + g(x) xi sqrt(dt)``, with the fast drift f (so sigma = 0 is
  :func:`fast_step` bit for bit) and the diffusion g of the noisy symbolic model;
  p = [delta, d, *F.params, sigma_a, sigma_m], u = xi ~ N(0, I_2);
* :func:`running_step`: either of the last two with a running integral appended to the state,
  x = (pose, acc), ``acc' = acc + r(pose) dt`` (a left Riemann sum: the learner's return of
  eq. 5). The integrand is a sympy expression in the fast model's symbols, translated together
  with the step and passed through ``casadi.cse``, so it reuses the step's readings and F values
  and the poses are those of the step without it, bit for bit.

Every builder is cached per vehicle structure (:mod:`bvtheory._cache`): the parameter values
are symbolic inputs, so one build serves every weight vector.

To add an integration method: add ``name: step(f, z, p, dt)`` to :data:`FIXED_STEP`; simulate,
the fast path and every backend take it from there.

Examples
--------
>>> import bvtheory as bv
>>> veh = bv.Vehicle(bv.inverse_square(), bv.linear(s0=3.0))
>>> st = fast_step(veh, "euler", PAPER_DT)
>>> st.n_state, st.n_params, st.n_input
(3, 2, 0)
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import sympy as sp

from ._cache import BoundedCache, structure_of
from ._validate import shown
from .expressions import to_casadi
from .fast import fast_model, translate
from .model import NOISE, STATE, Model, model_of
from .vehicle import Vehicle

#: Paper, section 2.1: "the Euler method with a fixed time step of 0.05".
PAPER_DT = 0.05
#: Number of independent noise inputs of :func:`em_step`: one per sensor (right, left), in the
#: order of :data:`bvtheory.model.NOISE`.
N_NOISE = len(NOISE)
#: Built CasADi functions kept in memory (steps, right-hand sides). A structure needs a handful
#: (rhs, Euler, RK4, EM, a return per reward); 256 covers a sensitivity study's grid of them.
MAX_STEPS = 256

_STEPS = BoundedCache(MAX_STEPS)


@dataclass(frozen=True, eq=False)
class Step:
    """A built step and the key its kernels are cached under.

    Attributes
    ----------
    fn : casadi.Function
        ``(x[S], p[n_p]) -> x'`` or ``(x[S], p[n_p], u[U]) -> x'`` (SX, one state).
    key : tuple
        Hashable; equal keys mean the same function (the structure, the kind, method, dt).
    """

    fn: Any
    key: tuple

    @property
    def n_state(self) -> int:
        return int(self.fn.nnz_in(0))

    @property
    def n_params(self) -> int:
        return int(self.fn.nnz_in(1))

    @property
    def n_input(self) -> int:
        return int(self.fn.nnz_in(2)) if self.fn.n_in() == 3 else 0


def cached(key: tuple, build: Callable[[], Any]) -> Any:
    """``build()`` cached under ``key`` in the one bounded cache of built functions. Keys start
    with :func:`bvtheory._cache.structure_of` a vehicle (or a Model)."""
    return _STEPS.get(key, build)


# ------------------------------------------------------------------------ schemes


def _euler(f: Callable, z: Any, p: Any, dt: float) -> Any:
    return z + dt * f(z, p)


def _rk4(f: Callable, z: Any, p: Any, dt: float) -> Any:
    k1 = f(z, p)
    k2 = f(z + dt / 2 * k1, p)
    k3 = f(z + dt / 2 * k2, p)
    k4 = f(z + dt * k3, p)
    return z + dt / 6 * (k1 + 2 * k2 + 2 * k3 + k4)


def _euler_maruyama(z: Any, f: Any, g: Any, xi: Any, dt: float) -> Any:
    """The one Euler-Maruyama update: (z + f dt) + g xi sqrt(dt), in this order (with xi = 0 it
    rounds exactly like the Euler step z + dt f)."""
    import casadi as ca

    return (z + dt * f) + math.sqrt(dt) * ca.mtimes(g, xi)


#: Fixed-step schemes: name -> step(f, pose, p, dt).
FIXED_STEP: dict[str, Callable[..., Any]] = {"euler": _euler, "rk4": _rk4}


# ------------------------------------------------------------------------ right-hand sides


def _sx_inputs(model: Model) -> tuple[Any, Any, dict]:
    import casadi as ca

    z = ca.SX.sym("pose", 3)
    p = ca.SX.sym("p", len(model.params))
    mapping = {s: z[i] for i, s in enumerate(STATE)}
    mapping.update({s: p[i] for i, s in enumerate(model.params)})
    return z, p, mapping


def casadi_rhs(model: Model) -> Any:
    """CasADi Function ``f(pose[3], p[n_p]) -> pose_dot[3]`` generated from ``model``."""
    import casadi as ca

    def build() -> Any:
        z, p, mapping = _sx_inputs(model)
        # cse: the components share v and the kernels; computing them once changes no result.
        out = ca.cse(ca.vertcat(*(to_casadi(e, mapping) for e in model.rhs)))
        return ca.Function(f"rhs_{model.name.replace('-', '_')}", [z, p], [out], ["pose", "p"], ["dpose"])

    return cached((model, "rhs"), build)


def fast_rhs(vehicle: Vehicle) -> Any:
    """CasADi SX Function ``f(pose[3], p) -> pose_dot[3]`` of the two-sensor model, in the fast
    form of :mod:`bvtheory.fast` (one per structure; p = [delta, d, *F.params])."""
    import casadi as ca

    def build() -> Any:
        model = fast_model(vehicle)
        z = ca.SX.sym("pose", 3)
        p = ca.SX.sym("p", len(model.params))
        out = translate(list(model.rhs), model, vehicle.connection, z, p)
        return ca.Function("rhs_fast", [z, p], [out], ["pose", "p"], ["dpose"])

    return cached((*structure_of(vehicle), "rhs-fast"), build)


def sde_coefficients(model: Model) -> Any:
    """CasADi Function ``fg(pose[3], p[n_p]) -> (f[3], g[3, 2])`` from a noisy model's
    :attr:`~bvtheory.model.Model.drift` and :attr:`~bvtheory.model.Model.diffusion`."""
    import casadi as ca

    if len(model.noise) != N_NOISE:
        raise ValueError(f"`model` must be a noisy model (model_of(..., noisy=True)), got {shown(model.name)}")

    def build() -> Any:
        z, p, mapping = _sx_inputs(model)
        f = ca.vertcat(*(to_casadi(e, mapping) for e in model.drift))
        g = ca.vertcat(*(ca.horzcat(*(to_casadi(model.diffusion[i, j], mapping) for j in range(N_NOISE)))
                         for i in range(3)))
        return ca.Function("sde_fg", [z, p], [f, g], ["pose", "p"], ["f", "g"])

    return cached((model, "sde"), build)


# ------------------------------------------------------------------------ steps


def _check_method(method: str) -> None:
    if method not in FIXED_STEP:
        raise ValueError(f"`method` must be one of {list(FIXED_STEP)}, got {shown(method)}")


def plain_step(model: Model, method: str, dt: float) -> Step:
    """``step(pose[3], p) -> next pose`` of ``model`` (:func:`casadi_rhs`) for a fixed-step ``method``."""
    import casadi as ca

    _check_method(method)
    key = (model, "plain", method, float(dt))

    def build() -> Step:
        f = casadi_rhs(model)
        z = ca.SX.sym("pose", 3)
        p = ca.SX.sym("p", f.size1_in(1))
        return Step(ca.Function("step", [z, p], [FIXED_STEP[method](f, z, p, dt)], ["pose", "p"], ["next"]), key)

    return cached(key, build)  # type: ignore[no-any-return]


def fast_step(vehicle: Vehicle, method: str, dt: float) -> Step:
    """``step(pose[3], p) -> next pose`` of the two-sensor model in the fast form, ``method`` in
    :data:`FIXED_STEP`: the step :func:`bvtheory.simulate` rolls."""
    import casadi as ca

    _check_method(method)
    key = (*structure_of(vehicle), "fast", method, float(dt))

    def build() -> Step:
        f = fast_rhs(vehicle)
        z = ca.SX.sym("pose", 3)
        p = ca.SX.sym("p", f.size1_in(1))
        fn = ca.Function(f"step_fast_{method}", [z, p], [FIXED_STEP[method](f, z, p, dt)], ["pose", "p"], ["next"])
        return Step(fn, key)

    return cached(key, build)  # type: ignore[no-any-return]


def _em_parts(vehicle: Vehicle, z: Any, p: Any) -> tuple[Any, Any]:
    """(fast drift f, diffusion g) at SX pose z, noisy parameters p = [delta, d, *w, sigma_a, sigma_m]."""
    f = fast_rhs(vehicle)
    g = sde_coefficients(model_of(vehicle, "two-sensor", noisy=True))(z, p)[1]
    return f(z, p[:f.size1_in(1)]), g


def em_step(vehicle: Vehicle, dt: float) -> Step:
    """``step(pose[3], p, xi[2]) -> pose + f dt + g xi sqrt(dt)``: one Euler-Maruyama step of the
    noisy two-sensor model, p = [delta, d, *F.params, sigma_a, sigma_m], xi standard normal."""
    import casadi as ca

    key = (*structure_of(vehicle), "em", float(dt))

    def build() -> Step:
        n_p = fast_rhs(vehicle).size1_in(1) + 2
        z, p, xi = ca.SX.sym("pose", 3), ca.SX.sym("p", n_p), ca.SX.sym("xi", N_NOISE)
        f, g = _em_parts(vehicle, z, p)
        fn = ca.Function("em_step", [z, p, xi], [_euler_maruyama(z, f, g, xi, dt)], ["pose", "p", "xi"], ["next"])
        return Step(fn, key)

    return cached(key, build)  # type: ignore[no-any-return]


def running_step(vehicle: Vehicle, dt: float, integrand: Callable[[Model], sp.Expr], tag: tuple, *,
                 noisy: bool = False) -> Step:
    """The Euler step (or, with ``noisy``, the Euler-Maruyama step) with a running integral:
    ``(x[4], p[, xi[2]]) -> x'``, x = (pose, acc), pose' as :func:`fast_step` (:func:`em_step`),
    ``acc' = acc + r(pose) dt``.

    Parameters
    ----------
    vehicle : Vehicle
        Its structure is used, not its parameter values.
    dt : float
    integrand : callable(Model) -> sympy.Expr
        r, given the fast model (:func:`bvtheory.fast.fast_model`): an expression in (x, y,
        theta), the model's parameters and its F nodes (a reward of :mod:`learn.rewards`).
    tag : tuple
        Hashable name of the integrand for the cache (e.g. ("reward", 1, a, epsilon)); equal tags
        must mean equal integrands.
    noisy : bool
        Euler-Maruyama with p = [delta, d, *F.params, sigma_a, sigma_m] and the increments as
        third input; the integrand stays a function of the true pose.
    """
    import casadi as ca

    key = (*structure_of(vehicle), "running", bool(noisy), float(dt), tuple(tag))

    def build() -> Step:
        fm = fast_model(vehicle)
        n_det = len(fm.params)
        x = ca.SX.sym("x", 4)
        p = ca.SX.sym("p", n_det + (2 if noisy else 0))
        z, acc = x[:3], x[3]
        r = translate([integrand(fm)], fm, vehicle.connection, z, p[:n_det])
        if noisy:
            xi = ca.SX.sym("xi", N_NOISE)
            f, g = _em_parts(vehicle, z, p)
            nxt = _euler_maruyama(z, f, g, xi, dt)
            out = ca.cse(ca.vertcat(nxt, acc + dt * r))
            fn = ca.Function("step_running_em", [x, p, xi], [out], ["x", "p", "xi"], ["next"])
        else:
            nxt = fast_step(vehicle, "euler", dt).fn(z, p)
            out = ca.cse(ca.vertcat(nxt, acc + dt * r))
            fn = ca.Function("step_running", [x, p], [out], ["x", "p"], ["next"])
        return Step(fn, key)

    return cached(key, build)  # type: ignore[no-any-return]
