r"""Exact, cheaper CasADi forms of the generated two-sensor model (the hot path of roll-outs).

Nothing here is a second copy of the vehicle. The fast right-hand side is the general
two-sensor model :func:`bvtheory.model.two_sensor` (undefined S and F) with the vehicle's
stimulus substituted for S and the connection F kept as an *undefined function* node
``F(reading)``; :func:`fast_model` returns it and a test checks that substituting the
connection's template for F gives back ``model_of(vehicle).rhs`` exactly (sympy structural
equality). Only the evaluation of those F nodes changes:

1. **Shared work.** The three components are translated together and passed through
   ``casadi.cse``, so each reading, each F value and sin/cos(theta) are computed once per step
   (the plain translation of :func:`bvtheory.steps.casadi_rhs` computes the 2N kernels of
   v once for x' and once more for y', and the reward would repeat them again).
2. **Gaussian sums on equidistant centres** (eq. 4 with c_i = c_0 + i h, width w), in two
   exponentials per block of kernels instead of one per kernel. With u = (s - c_m)/w for a
   reference centre c_m of the block and beta = h / w,

   .. math::

       \phi_{m+j}(s) = e^{-(u - j\beta)^2/2} = e^{-u^2/2}\, \big(e^{\beta u}\big)^{j}\,
       e^{-j^2\beta^2/2},

   so :math:`\phi_{m+j} = \phi_{m+j-1}\, g\, \rho_j` with :math:`g = e^{\beta u}` and constants
   :math:`\rho_j = e^{-(2j-1)\beta^2/2}` (and the same downwards with 1/g). Every intermediate
   *is* a kernel value, so nothing overflows on the way: there is no huge q^i times tiny r_i.
   The guards: a block spans at most :data:`BLOCK_SPAN` widths (so the reference kernel of the
   block holding the reading is far from underflow), and u is clamped to +-:data:`U_CLAMP`
   before both exponentials, which changes only terms below 1e-135 of sum |w_i| and keeps every
   intermediate a normal number and every exponent argument inside glibc's fast path (see
   :data:`U_CLAMP`: without it a block far from the reading walked through subnormal numbers,
   which slowed the whole step down severalfold: ``benchmarks/README.md``). Relative to the sum of
   |w_i| phi_i(s) (plus 1e-135 sum |w_i|) the result equals the direct
   form to about 1e-14 (tested to 1e-12 on a grid of readings, weights and kernel counts).

The fast step (:func:`bvtheory.steps.fast_step`, built on :func:`translate`) is equal to the
plain one to rounding (about 1e-16 per step), not bit for bit; :func:`bvtheory.simulate` and
:mod:`learn.returns` both use it, so on the same backend they agree bit for bit with each other.

Examples
--------
>>> import numpy as np, casadi as ca
>>> s, w = ca.SX.sym("s"), ca.SX.sym("w", 5)
>>> f = ca.Function("F", [s, w], [gaussian_sum(s, w, np.linspace(0.0, 4.0, 5), 1.0)])
>>> round(float(f(1.3, [1, 0, 0, 0, 0])), 12) == round(float(np.exp(-1.3**2 / 2)), 12)
True
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
import sympy as sp

from ._validate import shown
from .connection import RBF, S_SYM, Connection
from .expressions import to_casadi
from .model import F_FUN, P_FUNS, S_FUN, STATE, Model, model_of, two_sensor, two_sensor_policy
from .policy import Policy, Wiring
from .stimulus import X, Y
from .vehicle import Vehicle

#: Largest span of one block of kernels, in kernel widths. A reading inside a block is then at
#: most BLOCK_SPAN / 2 widths from the block's reference kernel, whose value exp(-u^2/2) stays
#: above exp(-18) = 1.5e-8: far from underflow, and the rounding of u^2/2 (<= 18 ulp) and of
#: beta*u (<= BLOCK_SPAN/2 * |u| ulp after j steps) keeps the kernels within ~1e-14 relative.
BLOCK_SPAN = 12.0
#: Clamp of u = (s - c_m)/w, the reading's distance from a block's reference kernel in widths,
#: before both exponentials of the block. With a half-span of at most BLOCK_SPAN / 2 = 6 widths:
#:
#: * every computed kernel value (and every intermediate t g, which is phi_j / rho_j >= phi_j)
#:   is at least exp(-(U_CLAMP + 6)^2 / 2) = exp(-684.5) > 2.2e-308: a normal number. Unclamped,
#:   a block far from the reading walked through subnormals (100+ cycles per multiplication)
#:   and exp() of arguments below -512 (glibc's slow path, libmvec's scalar fallback);
#: * the exponent arguments stay inside (-512, 512): u^2/2 <= 480.5 and beta u <= 6 * 31
#:   (a block of more than one kernel has beta <= BLOCK_SPAN / 2);
#: * the clamp acts only when |u| > U_CLAMP, where every true kernel of the block is below
#:   exp(-(U_CLAMP - 6)^2 / 2) = exp(-312.5) < 2.5e-136 and so is every computed one: F moves
#:   by less than 2.5e-136 * sum |w_i| (a speed of 1e-136 is rest for every purpose here).
U_CLAMP = 31.0
#: Relative tolerance of "equidistant" centres (as :attr:`bvtheory.RBF.equidistant`).
EQUIDISTANT_RTOL = 1e-12


def _blocks(n: int, beta: float) -> list[tuple[int, int]]:
    """Split kernel indices 0..n-1 into consecutive blocks whose kernels lie at most
    BLOCK_SPAN / 2 widths from the block's reference kernel, the middle one (m = (lo + hi - 1) // 2,
    so up to ceil((size - 1) / 2) kernels on one side): size - 1 <= 2 floor(BLOCK_SPAN / (2 beta)).
    For beta > BLOCK_SPAN / 2 every kernel is its own block (one exponential, no recursion)."""
    per = 2 * int(math.floor(BLOCK_SPAN / (2 * beta))) + 1 if beta > 0 else n
    n_blocks = -(-n // per)
    size = -(-n // n_blocks)                     # balanced: 14 kernels -> 7 + 7, not 13 + 1
    return [(i, min(i + size, n)) for i in range(0, n, size)]


def _clamp(u: Any, bound: float) -> Any:
    """u clamped to [-bound, bound] by comparisons, so that NaN stays NaN (fmin/fmax would turn
    it into a bound and hide a non-finite reading)."""
    import casadi as ca

    return ca.if_else(u < -bound, -bound, ca.if_else(u > bound, bound, u))


def gaussian_sum(s: Any, weights: Any, centres: Any, width: float) -> Any:
    r"""sum_i w_i exp(-(s - c_i)^2 / (2 width^2)) for equidistant centres, in two
    exponentials and one division per block (see the module docstring).

    Parameters
    ----------
    s : casadi.SX or MX, scalar
        The reading.
    weights : casadi.SX or MX, shape (N,), or a sequence of N numbers/expressions
    centres : array_like, shape (N,)
        Equidistant (to :data:`EQUIDISTANT_RTOL`) and increasing.
    width : float
        The kernels' standard deviation, > 0.

    Returns
    -------
    casadi expression, scalar

    Raises
    ------
    ValueError
        If the centres are not equidistant or the width is not positive.
    """
    import casadi as ca

    c = np.asarray(centres, dtype=float)
    if c.ndim != 1 or c.size < 1:
        raise ValueError(f"`centres` must be a 1-D array of at least one centre, got shape {c.shape}")
    if not (math.isfinite(width) and width > 0):
        raise ValueError(f"`width` must be a finite number > 0, got {shown(width)}")
    n = c.size
    if n > 1:
        d = np.diff(c)
        if np.any(d <= 0) or not np.allclose(d, d[0], rtol=EQUIDISTANT_RTOL, atol=0):
            raise ValueError("`centres` must be equidistant and increasing for the two-exponential form")
    h = float((c[-1] - c[0]) / (n - 1)) if n > 1 else 0.0
    beta = h / width
    inv_w = 1.0 / width                           # a multiplication, not a division, per block
    total = None
    for lo, hi in _blocks(n, beta):
        m = (lo + hi - 1) // 2
        u = _clamp((s - float(c[m])) * inv_w, U_CLAMP)
        t0 = ca.exp(-0.5 * (u * u))
        acc = weights[m] * t0
        if hi - lo > 1:
            g = ca.exp(beta * u)
            gi = 1.0 / g
            t = t0
            for j in range(1, hi - m):             # upwards: phi_{m+j} = phi_{m+j-1} g rho_j
                t = t * g * math.exp(-0.5 * (2 * j - 1) * beta * beta)
                acc = acc + weights[m + j] * t
            t = t0
            for j in range(1, m - lo + 1):         # downwards with 1/g
                t = t * gi * math.exp(-0.5 * (2 * j - 1) * beta * beta)
                acc = acc + weights[m - j] * t
        total = acc if total is None else total + acc
    return total


def supports_fast(connection: Connection) -> bool:
    """True when :func:`fast_connection` can use the two-exponential form (an equidistant RBF)."""
    return isinstance(connection, RBF) and connection.equidistant


def fast_connection(connection: Connection) -> Any:
    """A callable ``F(s, w) -> casadi expression`` for CasADi reading ``s`` and weights ``w``:
    :func:`gaussian_sum` for an equidistant RBF, the connection's own template otherwise."""
    if supports_fast(connection):
        assert isinstance(connection, RBF)
        centres, width = connection.centres.copy(), connection.width
        return lambda s, w: gaussian_sum(s, w, centres, width)

    syms = connection.param_symbols
    template = connection.template(syms)

    def direct(s: Any, w: Any) -> Any:
        return to_casadi(template, {S_SYM: s, **{sym: w[i] for i, sym in enumerate(syms)}})

    return direct


_GENERAL: dict[str, Model] = {}


def _general_two_sensor(policy: bool = False) -> Model:
    """The two-sensor model in undefined S and F (vehicle 3a) or S and P_L, P_R (a policy)."""
    key = "policy" if policy else "connection"
    if key not in _GENERAL:
        _GENERAL[key] = two_sensor_policy() if policy else two_sensor()
    return _GENERAL[key]


def fast_model(vehicle: Vehicle) -> Model:
    """The two-sensor model of ``vehicle`` with the controller left as undefined functions:
    F (:data:`bvtheory.model.F_FUN`) for a connection, P_L and P_R
    (:data:`bvtheory.model.P_FUNS`, of the readings (S_L, S_R)) for a policy; the general
    two-sensor model with the stimulus substituted for S.

    Its parameters are those of ``model_of(vehicle)``; replacing F_FUN (or P_L, P_R) by the
    controller's template gives that model's rhs exactly (tested).
    """
    general = _general_two_sensor(isinstance(vehicle.connection, Policy))
    a, b = sp.Dummy("a", real=True), sp.Dummy("b", real=True)
    S = sp.Lambda((a, b), vehicle.stimulus.expr.xreplace({X: a, Y: b}))
    plain = model_of(vehicle, "two-sensor")
    return Model("two-sensor", general.speed.replace(S_FUN, S), general.turn_rate.replace(S_FUN, S),
                 plain.params)


def translate(exprs: Any, model: Model, connection: Connection | Policy, z: Any, p: Any) -> Any:
    """CasADi translation of sympy expressions in (x, y, theta), ``model.params`` and the
    controller's nodes: F(reading) for a connection, P_L(s_l, s_r) and P_R(s_l, s_r) for a policy.

    Each ``F(reading)`` node is evaluated with :func:`fast_connection`; the two nodes of a policy
    at the same readings are evaluated together by one :meth:`Policy.casadi` (a network runs one
    forward pass for both wheels); the expressions are stacked with ``vertcat`` and passed
    through ``casadi.cse``.

    Parameters
    ----------
    exprs : sequence of sympy.Expr
    model : Model
        From :func:`fast_model` (gives the parameter order ``(delta, d, w_0, ...)``).
    connection : Connection or Policy
    z, p : casadi.SX
        Pose (3,) and parameters (n_p,).

    Returns
    -------
    casadi.SX, shape (len(exprs), 1)
    """
    import casadi as ca

    mapping: dict[sp.Basic, Any] = {s: z[i] for i, s in enumerate(STATE)}
    mapping.update({s: p[i] for i, s in enumerate(model.params)})
    n_w = connection.n_params
    w = [p[len(model.params) - n_w + i] for i in range(n_w)]
    exprs = [sp.sympify(e) for e in exprs]
    subs: dict[sp.Basic, sp.Symbol] = {}
    if isinstance(connection, Policy):
        wheels = _policy_wheels(connection)
        apps = sorted(set().union(*(e.atoms(*P_FUNS) for e in exprs)), key=sp.default_sort_key)
        at: dict[tuple, tuple[Any, Any]] = {}
        for k, app in enumerate(apps):
            if app.args not in at:
                at[app.args] = wheels(*(to_casadi(a, mapping) for a in app.args), w)
            sym = sp.Symbol(f"_P_{k}", real=True)
            subs[app] = sym
            mapping[sym] = at[app.args][P_FUNS.index(app.func)]
    else:
        F = fast_connection(connection)
        apps = sorted(set().union(*(e.atoms(F_FUN) for e in exprs)), key=sp.default_sort_key)
        for k, app in enumerate(apps):
            sym = sp.Symbol(f"_F_{k}", real=True)
            subs[app] = sym
            mapping[sym] = F(to_casadi(app.args[0], mapping), w)
    out = ca.vertcat(*(to_casadi(e.xreplace(subs), mapping) for e in exprs))
    return ca.cse(out)


def _policy_wheels(policy: Policy) -> Any:
    """``wheels(s_l, s_r, w) -> (v_l, v_r)`` in CasADi: a wiring of an equidistant RBF through
    :func:`gaussian_sum` (as vehicle 3a's F), any other policy through :meth:`Policy.casadi`
    with the parameters symbolic."""
    if isinstance(policy, Wiring) and supports_fast(policy.connection):
        F = fast_connection(policy.connection)

        def wired(s_l: Any, s_r: Any, w: Any) -> tuple[Any, Any]:
            vl, vr = F(s_l, w), F(s_r, w)
            return (vr, vl) if policy.crossed else (vl, vr)

        return wired
    return lambda s_l, s_r, w: policy.casadi(s_l, s_r, w if policy.n_params else None)
