r"""The return of eq. 5, estimated by Euler roll-outs, as one CasADi Function of the weights.

.. math::

    \hat R(w) = \frac{1}{M} \sum_{j=1}^{M} \sum_{k=0}^{n-1} r(z_k^{(j)}(w))\, \Delta t,
    \qquad z_{k+1} = \mathrm{step}(z_k, w), \quad n = t_f / \Delta t,

a left Riemann sum of the reward along each roll-out from M common start poses z_0^{(j)}. The
step is :func:`bvtheory.integrate.step_function` of the two-sensor model with the paper's Euler
method, so a roll-out here is the very sequence :func:`bvtheory.simulate` returns (a test checks
it bit for bit). One call evaluates K weight vectors at once, so a central-difference gradient
(2N + 1 vectors) is one call.

Layout: the B = M K (pose, weight-vector) pairs are the columns of one (3, B) state; column
``k*M + j`` is start pose j under weight vector k. One step of the whole batch is a mapped SX
function folded over the n steps (``Function.mapaccum``), and the result is a clean CasADi
expression of the weights (an exact gradient is ``casadi.jacobian`` of it).

Examples
--------
>>> import numpy as np, bvtheory as bv
>>> S = bv.inverse_square()
>>> F = bv.RBF(np.full(5, 0.5), s_max=4.0)
>>> f = return_function(S, F, 1, t_final=1.0, dt=0.05, n_poses=2, n_weights=1)
>>> R = f(np.full((5, 1), 0.5), np.array([[3.0, 0.0, 3.1], [0.0, 3.0, -1.6]]).T, 0.2, 0.2)
>>> np.asarray(R).shape
(1, 1)
"""

from __future__ import annotations

import functools
from typing import Any

import numpy as np

from bvtheory.compiled import compile as compile_function
from bvtheory.connection import RBF
from bvtheory.integrate import PAPER_DT, n_steps_for, step_function
from bvtheory.model import model_of
from bvtheory.stimulus import Stimulus
from bvtheory.vehicle import Vehicle

from .config import PAPER_A
from .rewards import get_reward


def _batch_step(model: Any, reward_f: Any, dt: float, batch: int) -> Any:
    """SX Function ``(Z[3,B], acc[1,B], P[n_p,B]) -> (Z', acc + r dt)`` for B columns.

    One column is :func:`bvtheory.integrate.step_function` (Euler) plus the reward at the pose
    before the step. The reward repeats the sensor readings and F values the step computes, so
    the pair is passed through ``casadi.cse`` (524 -> 187 instructions for a 7-kernel RBF) and
    the B columns are inlined into one flat SX function: about 2x faster in the CasADi virtual
    machine than a ``map`` of the single column. CSE only merges identical operations, so the
    poses are bit-identical to :func:`bvtheory.simulate`'s (tested).
    """
    import casadi as ca

    step = step_function(model, "euler", dt)
    n_p = step.size1_in(1)
    z = ca.SX.sym("z", 3)
    acc = ca.SX.sym("acc", 1)
    p = ca.SX.sym("p", n_p)
    out = ca.cse(ca.vertcat(step(z, p), acc + dt * reward_f(z, p)))
    one = ca.Function("step_reward", [z, acc, p], [out[:3], out[3]], ["z", "acc", "p"],
                      ["z_next", "acc_next"])
    Z = ca.SX.sym("Z", 3, batch)
    A = ca.SX.sym("A", 1, batch)
    P = ca.SX.sym("P", n_p, batch)
    Zn, An = one.map(batch)(Z, A, P)
    return ca.Function("batch_step", [Z, A, P], [Zn, An], ["Z", "acc", "P"], ["Z_next", "acc_next"])


@functools.lru_cache(maxsize=32)
def _return_function(stimulus: Stimulus, structure: tuple, reward: int, n_steps: int, dt: float,
                     n_poses: int, n_weights: int, a: float, epsilon: float) -> Any:
    import casadi as ca

    connection = _rbf_from_key(structure)
    veh = Vehicle(stimulus, connection)
    model = model_of(veh, "two-sensor")
    r = get_reward(reward).casadi(veh, model, a=a, epsilon=epsilon)
    M, K = n_poses, n_weights
    B = M * K
    N = connection.n_params
    # Both the poses and the running sum are accumulators; P is broadcast to every step.
    stepper = _batch_step(model, r, dt, B).mapaccum("roll", n_steps, 2, {})

    W = ca.MX.sym("W", N, K)
    Z0 = ca.MX.sym("poses0", 3, M)
    delta = ca.MX.sym("delta")
    d = ca.MX.sym("d")
    spread = ca.DM(np.kron(np.eye(K), np.ones((1, M))))   # (K, B): column k*M+j <- k
    P = ca.vertcat(ca.repmat(ca.vertcat(delta, d), 1, B), ca.mtimes(W, spread))
    _, acc = stepper(ca.repmat(Z0, 1, K), ca.DM.zeros(1, B), P)
    total = acc[:, (n_steps - 1) * B:]                   # the running sums after the last step
    R = ca.sum1(ca.reshape(total, M, K)) / M             # (1, K)
    f = ca.Function("mean_return", [W, Z0, delta, d], [R], ["W", "poses0", "delta", "d"], ["R"])
    return compile_function(f)


def _rbf_from_key(structure: tuple) -> RBF:
    kind, centres, width = structure
    if kind != "rbf":
        raise ValueError(f"`connection` must be an RBF network, got {kind!r}")
    return RBF(np.zeros(len(centres)), centres=centres, width=width)


def return_function(stimulus: Stimulus, connection: RBF, reward: int | str, *, t_final: float,
                    dt: float = PAPER_DT, n_poses: int, n_weights: int, a: float = PAPER_A,
                    epsilon: float = 0.2) -> Any:
    """The CasADi Function ``R(W[N, K], poses0[3, M], delta, d) -> R[1, K]`` (eq. 5 estimate).

    Parameters
    ----------
    stimulus : Stimulus
    connection : RBF
        Its centres and width fix the structure; its weights are not used.
    reward : int or str
        A key of :data:`learn.rewards.REWARDS`.
    t_final, dt : float
        Horizon and Euler step; n = t_final / dt steps.
    n_poses, n_weights : int
        M common start poses, K weight vectors per call.
    a, epsilon : float
        Reward constants (rewards 3 and 4).

    Returns
    -------
    casadi.Function
        Built once per (stimulus, structure, reward, n, dt, M, K, a, epsilon) and cached, passed
        through :func:`bvtheory.compiled.compile`. ``R[0, k]`` is the mean over the M start
        poses of the sum of r dt along the Euler roll-out under weight vector ``W[:, k]``.
    """
    if not isinstance(connection, RBF):
        raise TypeError(f"`connection` must be an RBF, got {type(connection).__name__}")
    rew = get_reward(reward).number
    for name, v in (("n_poses", n_poses), ("n_weights", n_weights)):
        if isinstance(v, bool) or not isinstance(v, int) or v < 1:
            raise ValueError(f"`{name}` must be an integer >= 1, got {v!r}")
    n = n_steps_for(t_final, dt)
    if n < 1:
        raise ValueError(f"`t_final` must be at least one step dt, got {t_final}")
    return _return_function(stimulus, connection.structure_key, rew, n, float(dt), n_poses,
                            n_weights, float(a), float(epsilon))


@functools.lru_cache(maxsize=16)
def _trajectory_function(stimulus: Stimulus, structure: tuple, n_steps: int, dt: float, batch: int) -> Any:
    connection = _rbf_from_key(structure)
    model = model_of(Vehicle(stimulus, connection), "two-sensor")
    # The same batched step as the return, with a dummy reward, accumulated over all steps.
    import casadi as ca

    z = ca.SX.sym("z", 3)
    p = ca.SX.sym("p", 2 + connection.n_params)
    zero = ca.Function("zero", [z, p], [ca.SX(0)])
    return _batch_step(model, zero, dt, batch).mapaccum("roll", n_steps, 2, {})


def rollout_poses(vehicle: Vehicle, poses0: Any, t_final: float, dt: float = PAPER_DT) -> np.ndarray:
    """The roll-outs the return integrates, as poses (m, n + 1, 3) (for tests and figures).

    Built from the same batched step as :func:`return_function`.
    """
    if not isinstance(vehicle.connection, RBF):
        raise TypeError("`vehicle.connection` must be an RBF")
    p0 = np.atleast_2d(np.asarray(poses0, float))
    m = p0.shape[0]
    n = n_steps_for(t_final, dt)
    f = _trajectory_function(vehicle.stimulus, vehicle.connection.structure_key, n, float(dt), m)
    P = np.repeat(vehicle.params[:, None], m, axis=1)
    zs, _ = f(p0.T, np.zeros((1, m)), P)
    zs = np.asarray(zs).reshape(3, m, n, order="F")   # column k*m + j: step k+1, pose j
    out = np.empty((m, n + 1, 3))
    out[:, 0] = p0
    out[:, 1:] = zs.transpose(1, 2, 0)
    return out
