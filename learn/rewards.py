r"""The four reward functions of the paper (section 3), built symbolically from the model.

Each reward is a sympy expression in the pose symbols (x, y, theta) and the model's parameter
symbols (delta, d, w_0, ...), assembled from :func:`bvtheory.model.sensor_positions`, the
stimulus expression and :attr:`bvtheory.model.Model.speed`; it is translated to CasADi with
:func:`bvtheory.expressions.to_casadi`. Nothing of the vehicle is typed here.

With S_R, S_L the stimulus at the right and left sensor, x the midpoint relative to the
source, v the forward speed (eq. 2):

1. ``stimulus-sum``: r = S_L + S_R
2. ``stimulus-sum-heading``: r = (S_L + S_R) / (1 + (S_L - S_R)^2)
3. ``pose``: r = a / (1 + alpha^2) + 1 / (1 + |x|^2), alpha = the angle from the source direction
   atan2(-y, -x) to the heading theta, wrapped to [-pi, pi] as atan2(sin, cos); a = 3.
4. ``inverse-square-distance``: r = min(1/|x|^2, 1/epsilon^2)

"To fulfil assumption (i) ... the reward was given only when the movement of the vehicle was in
the forward direction": every reward is multiplied by the step (v > 0), written as a sympy
``Piecewise`` that becomes ``casadi.if_else``. At v = 0 exactly no reward is paid; the return
is piecewise smooth in the weights and its derivative ignores the switch (a set of measure zero
of start poses for a given weight vector).

Examples
--------
>>> import bvtheory as bv
>>> r = REWARDS[1]
>>> r.name, r.number
('stimulus-sum', 1)
>>> veh = bv.Vehicle(bv.inverse_square(), bv.linear(s0=4.0))
>>> float(r.numpy(veh, [[0.0, 0.0, 0.0]])[0])   # sensors at (0, +-0.1): 2 * 4 / (1 + 0.25 * 0.01)
7.980049875311721
"""

from __future__ import annotations

import functools
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np
import sympy as sp

from bvtheory.expressions import to_casadi
from bvtheory.model import STATE, THETA, Model, model_of, sensor_positions
from bvtheory.rollout import shown
from bvtheory.stimulus import Stimulus, X, Y
from bvtheory.vehicle import Vehicle

from .config import PAPER_A

#: Symbols of the reward constants, substituted with numbers when a reward is built.
A_SYM = sp.Symbol("a", positive=True)
EPS_SYM = sp.Symbol("epsilon", positive=True)


def sensor_readings(stimulus: Stimulus) -> tuple[sp.Expr, sp.Expr]:
    """(S_R, S_L): the stimulus at the right and left sensor, in (x, y, theta, delta)."""
    xr, xl = sensor_positions()
    s_r = stimulus.expr.xreplace({X: xr[0], Y: xr[1]})
    s_l = stimulus.expr.xreplace({X: xl[0], Y: xl[1]})
    return s_r, s_l


def _relative(stimulus: Stimulus) -> tuple[sp.Expr, sp.Expr]:
    cx, cy = stimulus.source
    return X - sp.Float(cx), Y - sp.Float(cy)


def _stimulus_sum(stimulus: Stimulus) -> sp.Expr:
    s_r, s_l = sensor_readings(stimulus)
    return s_l + s_r


def _stimulus_sum_heading(stimulus: Stimulus) -> sp.Expr:
    s_r, s_l = sensor_readings(stimulus)
    return (s_l + s_r) / (1 + (s_l - s_r) ** 2)


def heading_error(stimulus: Stimulus) -> sp.Expr:
    """alpha(theta, theta_T) in [-pi, pi]: theta_T = atan2(-y, -x) (source direction; the
    paper's arctan(y/x) - pi is wrong for x < 0), wrapped with atan2(sin, cos)."""
    rx, ry = _relative(stimulus)
    diff = THETA - sp.atan2(-ry, -rx)
    return sp.atan2(sp.sin(diff), sp.cos(diff))


def _pose(stimulus: Stimulus) -> sp.Expr:
    rx, ry = _relative(stimulus)
    alpha = heading_error(stimulus)
    return A_SYM / (1 + alpha**2) + 1 / (1 + rx**2 + ry**2)


def _inverse_square_distance(stimulus: Stimulus) -> sp.Expr:
    rx, ry = _relative(stimulus)
    r2 = rx**2 + ry**2
    return sp.Piecewise((1 / EPS_SYM**2, r2 < EPS_SYM**2), (1 / r2, True))


@dataclass(frozen=True)
class Reward:
    """One of the paper's rewards: number, name, formula and its symbolic builder.

    ``builder(stimulus)`` returns the reward *before* the forward-motion step, in the symbols
    (x, y, theta, delta) and :data:`A_SYM`, :data:`EPS_SYM`.
    """

    number: int
    name: str
    formula: str
    builder: Callable[[Stimulus], sp.Expr]

    def base(self, stimulus: Stimulus, *, a: float = PAPER_A, epsilon: float = 0.2) -> sp.Expr:
        """The formula alone, before the forward-motion rule, in (x, y, theta, delta): for a
        controller whose speed v is not F's (the Gymnasium environment applies v > 0 itself)."""
        return self.builder(stimulus).xreplace({A_SYM: sp.Float(a), EPS_SYM: sp.Float(epsilon)})

    def expr(self, vehicle: Vehicle, model: Model | None = None, *, a: float = PAPER_A,
             epsilon: float = 0.2) -> sp.Expr:
        """The reward paid at a pose: the formula times (v > 0), v = ``model.speed``.

        In the symbols (x, y, theta) and ``model.params`` (delta, d, w_0, ...).
        """
        model = model or model_of(vehicle, "two-sensor")
        return sp.Piecewise((self.base(vehicle.stimulus, a=a, epsilon=epsilon), model.speed > 0),
                            (sp.Integer(0), True))

    def casadi(self, vehicle: Vehicle, model: Model | None = None, *, a: float = PAPER_A,
               epsilon: float = 0.2) -> Any:
        """CasADi SX Function ``r(pose[3], p[n_p]) -> reward``, p = [delta, d, *weights]."""
        model = model or model_of(vehicle, "two-sensor")
        return _casadi_reward(self.number, model, vehicle.stimulus, float(a), float(epsilon))

    def numpy(self, vehicle: Vehicle, poses: Any, *, a: float = PAPER_A, epsilon: float = 0.2) -> np.ndarray:
        """The reward at poses (m, 3) for ``vehicle``'s parameters; shape (m,)."""
        f = self.casadi(vehicle, a=a, epsilon=epsilon)
        p = np.atleast_2d(np.asarray(poses, float))
        fm = f.map(p.shape[0])
        return np.asarray(fm(p.T, vehicle.params)).ravel()


@functools.lru_cache(maxsize=64)
def _casadi_reward(number: int, model: Model, stimulus: Stimulus, a: float, epsilon: float) -> Any:
    import casadi as ca

    reward = REWARDS[number]
    veh_expr = sp.Piecewise(
        (reward.base(stimulus, a=a, epsilon=epsilon),
         model.speed > 0), (sp.Integer(0), True))
    z = ca.SX.sym("pose", 3)
    p = ca.SX.sym("p", len(model.params))
    mapping = {s: z[i] for i, s in enumerate(STATE)}
    mapping.update({s: p[i] for i, s in enumerate(model.params)})
    return ca.Function(f"reward_{number}", [z, p], [to_casadi(veh_expr, mapping)], ["pose", "p"], ["r"])


#: The paper's rewards by number (section 3, items 1-4).
REWARDS: dict[int, Reward] = {
    1: Reward(1, "stimulus-sum", "S_L + S_R", _stimulus_sum),
    2: Reward(2, "stimulus-sum-heading", "(S_L + S_R) / (1 + (S_L - S_R)^2)", _stimulus_sum_heading),
    3: Reward(3, "pose", "a / (1 + alpha^2) + 1 / (1 + |x|^2), a = 3", _pose),
    4: Reward(4, "inverse-square-distance", "min(1/|x|^2, 1/epsilon^2)", _inverse_square_distance),
}
#: The same rewards by name.
REWARDS_BY_NAME: dict[str, Reward] = {r.name: r for r in REWARDS.values()}


def get_reward(key: int | str) -> Reward:
    """A reward by number (1-4, or its text) or name."""
    if isinstance(key, str) and key.strip().isdigit():
        key = int(key)
    if isinstance(key, int) and not isinstance(key, bool) and key in REWARDS:
        return REWARDS[key]
    if isinstance(key, str) and key in REWARDS_BY_NAME:
        return REWARDS_BY_NAME[key]
    raise ValueError(f"`reward` must be one of {sorted(REWARDS)} or {sorted(REWARDS_BY_NAME)}, got {shown(key)}")
