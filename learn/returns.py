r"""The return of eq. 5, estimated by Euler roll-outs, as one CasADi Function of the weights, and
its exact gradient.

.. math::

    \hat R(w) = \frac{1}{M} \sum_{j=1}^{M} \sum_{k=0}^{n-1} r(z_k^{(j)}(w))\, \Delta t,
    \qquad z_{k+1} = \mathrm{step}(z_k, w), \quad n = t_f / \Delta t,

a left Riemann sum of the reward along each roll-out from M common start poses z_0^{(j)}. The
step is :func:`bvtheory.integrate.fast_step_function` (the two-sensor model, the paper's Euler
method, in the exact fast form of :mod:`bvtheory.fast`), so a roll-out here is the very
sequence :func:`bvtheory.simulate` returns (a test checks it bit for bit). One call evaluates K
weight vectors at once, so a central-difference gradient (2N + 1 vectors) is one call.

**Layout and speed.** The reward is translated together with the step and passed through
``casadi.cse``, so it reuses the step's sensor readings and F values. A chunk of
:data:`bvtheory.integrate.CHUNK` (pose, weight-vector) pairs is rolled out by one function
(``mapaccum`` over the n steps) compiled to C by :func:`bvtheory.compiled.compile`; the M K pairs
are padded to whole chunks (padding is masked out of every sum) and the chunks are mapped over
two threads. Building a return function generates and compiles C once per (stimulus,
structure, reward, n, dt, a, epsilon); the shared object is cached on disk.

**Exact gradient** (:func:`return_gradient_function`). The same chunk roll-out, differentiated
in reverse mode (``casadi.gradient`` of the chunk's summed return with respect to its parameter
vector, through the ``mapaccum``), compiled, mapped over the chunks and summed: R and dR/dw in
one call, for a cost that does not grow with N (measured: ``benchmarks/run.py``). How it treats
the switches of the rewards:

* *paid only while moving forward* (v > 0): the reward is ``if_else(v > 0, r, 0)``. Algorithmic
  differentiation differentiates the branch that is taken and ignores the switch itself: the
  derivative is that of r where v > 0 and 0 where v <= 0. The true return also jumps where a
  pose crosses v = 0 at some step as w changes; that jump has no derivative and is missed.
  For a fixed weight vector the set of start poses that sit exactly on a switch has measure
  zero, so the exact gradient is the derivative of the piecewise-smooth return almost
  everywhere, and equals the limit of central differences as the step h -> 0 (tested).
* *reward 4's cap* (min(1/|x|^2, 1/epsilon^2)): inside the cap the reward is constant, so its
  derivative is 0 there; the kink at |x| = epsilon is again ignored (one-sided derivative of the
  branch taken).
* *reward 3's heading error* wraps at +-pi (atan2(sin, cos)): the jump is ignored the same way.

Central differences with a finite h average across such switches instead; that is why they
agree with the exact gradient only to the accuracy h allows, and better for weights where F > 0
on the whole range (the forward-motion switch is then never crossed).

Examples
--------
>>> import numpy as np, bvtheory as bv
>>> S = bv.inverse_square()
>>> F = bv.RBF(np.full(5, 0.5), s_max=4.0)
>>> f = return_function(S, F, 1, t_final=1.0, dt=0.05, n_poses=2, n_weights=1)
>>> R = f(np.full((5, 1), 0.5), np.array([[3.0, 0.0, 3.1], [0.0, 3.0, -1.6]]).T, 0.2, 0.2)
>>> np.asarray(R).shape
(1, 1)
>>> g = return_gradient_function(S, F, 1, t_final=1.0, dt=0.05, n_poses=2)
>>> R2, dR = g(np.full(5, 0.5), np.array([[3.0, 0.0, 3.1], [0.0, 3.0, -1.6]]).T, 0.2, 0.2)
>>> bool(abs(float(R2) - float(R)) < 1e-12), np.asarray(dR).shape
(True, (5, 1))
"""

from __future__ import annotations

import functools
from typing import Any

import numpy as np

from bvtheory.compiled import compile as compile_function
from bvtheory.connection import Connection
from bvtheory.fast import fast_model, translate
from bvtheory.integrate import CHUNK, N_THREADS, PAPER_DT, check_poses, fast_rollout, fast_step_function, n_steps_for
from bvtheory.stimulus import Stimulus
from bvtheory.vehicle import Vehicle

from .config import PAPER_A
from .rewards import get_reward

#: One connection per structure key: the functions below are cached by the (hashable) key and
#: only need the connection's template, whose parameters stay symbolic.
_STRUCTURES: dict[tuple, Connection] = {}


def _register(connection: Connection) -> tuple:
    key = connection.structure_key
    _STRUCTURES.setdefault(key, connection)
    return key


def _connection_of(structure: tuple) -> Connection:
    return _STRUCTURES[structure]


def step_reward_function(vehicle: Vehicle, reward: int, dt: float, a: float, epsilon: float,
                         batch: int = CHUNK) -> Any:
    """SX Function ``(Z[3, B], acc[1, B], p[n_p]) -> (Z', acc + r(Z) dt)`` for B poses.

    The pose update is :func:`bvtheory.integrate.fast_step_function` (Euler) itself; the reward
    (:meth:`learn.rewards.Reward.expr` on the fast model, F left as a node) is evaluated at the
    pose before the step, and ``casadi.cse`` merges its readings and F values with the step's.
    CSE only merges identical operations, so the poses are bit-identical to
    :func:`bvtheory.simulate`'s.
    """
    import casadi as ca

    step = fast_step_function(vehicle, "euler", dt, 1)
    fm = fast_model(vehicle)
    r_expr = get_reward(reward).expr(vehicle, fm, a=a, epsilon=epsilon)
    n_p = step.size1_in(1)
    z = ca.SX.sym("z", 3)
    acc = ca.SX.sym("acc", 1)
    p = ca.SX.sym("p", n_p)
    r = translate([r_expr], fm, vehicle.connection, z, p)
    out = ca.cse(ca.vertcat(step(z, p), acc + dt * r))
    one = ca.Function("step_reward", [z, acc, p], [out[:3], out[3]], ["z", "acc", "p"], ["z_next", "acc_next"])
    Z = ca.SX.sym("Z", 3, batch)
    A = ca.SX.sym("A", 1, batch)
    Zn, An = one.map(batch)(Z, A, p)
    return ca.Function("batch_step_reward", [Z, A, p], [Zn, An], ["Z", "acc", "p"], ["Z_next", "acc_next"])


def _chunk_return(vehicle: Vehicle, reward: int, n_steps: int, dt: float, a: float, epsilon: float) -> Any:
    """MX Function ``(Z0[3, B], p[n_p]) -> acc[1, B]``: the sum of r dt along each roll-out."""
    import casadi as ca

    stepper = step_reward_function(vehicle, reward, dt, a, epsilon).mapaccum("roll_reward", n_steps, 2, {})
    Z0 = ca.MX.sym("Z0", 3, CHUNK)
    p = ca.MX.sym("p", 2 + vehicle.connection.n_params)
    _, acc = stepper(Z0, ca.DM.zeros(1, CHUNK), ca.repmat(p, 1, n_steps))
    return ca.Function("chunk_return", [Z0, p], [acc[:, (n_steps - 1) * CHUNK:]], ["Z0", "p"], ["acc"])


def _pad(Z0: Any, n_poses: int) -> tuple[Any, int]:
    """Pad the MX poses (3, M) to whole chunks with copies of the first pose."""
    import casadi as ca

    n_chunks = -(-n_poses // CHUNK)
    pad = n_chunks * CHUNK - n_poses
    return (ca.horzcat(Z0, ca.repmat(Z0[:, 0], 1, pad)) if pad else Z0), n_chunks


def _map(f: Any, n: int) -> Any:
    return f if n == 1 else f.map(n, "thread", N_THREADS)


@functools.lru_cache(maxsize=32)
def _return_function(stimulus: Stimulus, structure: tuple, reward: int, n_steps: int, dt: float,
                     n_poses: int, n_weights: int, a: float, epsilon: float) -> Any:
    import casadi as ca

    veh = Vehicle(stimulus, _connection_of(structure))
    chunk = _compiled_chunk_return(stimulus, structure, reward, n_steps, dt, a, epsilon)
    M, K = n_poses, n_weights
    N = veh.connection.n_params
    W = ca.MX.sym("W", N, K)
    Z0 = ca.MX.sym("poses0", 3, M)
    delta = ca.MX.sym("delta")
    d = ca.MX.sym("d")
    Zp, C = _pad(Z0, M)
    spread = ca.DM(np.kron(np.eye(K), np.ones((1, C))))          # (K, K C): chunk k*C + c <- k
    P = ca.vertcat(ca.repmat(ca.vertcat(delta, d), 1, K * C), ca.mtimes(W, spread))
    acc = _map(chunk, K * C)(ca.repmat(Zp, 1, K), P)               # (1, K C B): k*C*B + j
    select = np.zeros((K * C * CHUNK, K))                          # sums the M real poses of k
    for k in range(K):
        select[k * C * CHUNK:k * C * CHUNK + M, k] = 1.0
    R = ca.mtimes(acc, ca.DM(select)) / M                          # (1, K)
    return ca.Function("mean_return", [W, Z0, delta, d], [R], ["W", "poses0", "delta", "d"], ["R"])


@functools.lru_cache(maxsize=32)
def _compiled_chunk_return(stimulus: Stimulus, structure: tuple, reward: int, n_steps: int, dt: float,
                           a: float, epsilon: float) -> Any:
    veh = Vehicle(stimulus, _connection_of(structure))
    return compile_function(_chunk_return(veh, reward, n_steps, dt, a, epsilon))


@functools.lru_cache(maxsize=32)
def _gradient_function(stimulus: Stimulus, structure: tuple, reward: int, n_steps: int, dt: float,
                       n_poses: int, a: float, epsilon: float) -> Any:
    import casadi as ca

    veh = Vehicle(stimulus, _connection_of(structure))
    N = veh.connection.n_params
    # One chunk: J = sum_b mask_b acc_b and dJ/dp by reverse mode through the mapaccum, compiled.
    chunk = _chunk_return(veh, reward, n_steps, dt, a, epsilon)
    Zc = ca.MX.sym("Z0", 3, CHUNK)
    pc = ca.MX.sym("p", 2 + N)
    mask = ca.MX.sym("mask", 1, CHUNK)
    J = ca.mtimes(chunk(Zc, pc), mask.T)
    grad_chunk = compile_function(ca.Function("chunk_return_grad", [Zc, pc, mask], [J, ca.gradient(J, pc)],
                                              ["Z0", "p", "mask"], ["J", "dJ_dp"]))
    M = n_poses
    W = ca.MX.sym("W", N, 1)
    Z0 = ca.MX.sym("poses0", 3, M)
    delta = ca.MX.sym("delta")
    d = ca.MX.sym("d")
    Zp, C = _pad(Z0, M)
    masks = np.zeros((1, C * CHUNK))
    masks[0, :M] = 1.0
    p = ca.vertcat(delta, d, W)
    Js, gs = _map(grad_chunk, C)(Zp, ca.repmat(p, 1, C), ca.DM(masks))
    R = ca.sum2(Js) / M
    dR = ca.sum2(gs)[2:] / M
    return ca.Function("mean_return_gradient", [W, Z0, delta, d], [R, dR], ["W", "poses0", "delta", "d"],
                       ["R", "dR_dW"])


def _check_args(connection: Any, reward: int | str, t_final: float, dt: float, **counts: int) -> tuple[int, int]:
    if not isinstance(connection, Connection) or connection.n_params < 1:
        raise TypeError(f"`connection` must be a Connection with parameters (an RBF, ...), got {connection!r:.80}")
    rew = get_reward(reward).number
    for name, v in counts.items():
        if isinstance(v, bool) or not isinstance(v, int) or v < 1:
            raise ValueError(f"`{name}` must be an integer >= 1, got {v!r}")
    n = n_steps_for(t_final, dt)
    if n < 1:
        raise ValueError(f"`t_final` must be at least one step dt, got {t_final}")
    return rew, n


def return_function(stimulus: Stimulus, connection: Connection, reward: int | str, *, t_final: float,
                    dt: float = PAPER_DT, n_poses: int, n_weights: int, a: float = PAPER_A,
                    epsilon: float = 0.2) -> Any:
    """The CasADi Function ``R(W[N, K], poses0[3, M], delta, d) -> R[1, K]`` (eq. 5 estimate).

    Parameters
    ----------
    stimulus : Stimulus
    connection : Connection
        Any connection with parameters (the RBF of eq. 4, the monotone family, ...). Its structure
        (template) is used, its parameter values are not: W holds them. An equidistant RBF gets
        the two-exponential kernels of :mod:`bvtheory.fast`, others their own template.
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
        Built once per (stimulus, structure, reward, n, dt, M, K, a, epsilon) and cached; its
        roll-outs run in compiled C (module docstring). ``R[0, k]`` is the mean over the M start
        poses of the sum of r dt along the Euler roll-out under weight vector ``W[:, k]``; it does
        not depend on K (the same compiled chunk computes every roll-out).
    """
    rew, n = _check_args(connection, reward, t_final, dt, n_poses=n_poses, n_weights=n_weights)
    return _return_function(stimulus, _register(connection), rew, n, float(dt), n_poses,
                            n_weights, float(a), float(epsilon))


def return_gradient_function(stimulus: Stimulus, connection: Connection, reward: int | str, *, t_final: float,
                             dt: float = PAPER_DT, n_poses: int, a: float = PAPER_A,
                             epsilon: float = 0.2) -> Any:
    """The CasADi Function ``(W[N, 1], poses0[3, M], delta, d) -> (R, dR/dW[N, 1])``: the return
    of :func:`return_function` and its exact gradient (reverse-mode algorithmic differentiation
    through the Euler roll-outs; see the module docstring for the reward switches).

    Parameters
    ----------
    stimulus, connection, reward, t_final, dt, a, epsilon
        As :func:`return_function`.
    n_poses : int
        M start poses.

    Returns
    -------
    casadi.Function
        Cached per (stimulus, structure, reward, n, dt, M, a, epsilon); compiled. R equals
        :func:`return_function`'s to rounding (the sums run in another order).

    Examples
    --------
    >>> import numpy as np, bvtheory as bv
    >>> g = return_gradient_function(bv.inverse_square(), bv.RBF(np.ones(4), s_max=4.0), "pose",
    ...                              t_final=0.5, n_poses=3)
    >>> R, dR = g(np.ones(4), np.array([[3.0, 0, 3.1], [0, 3, -1.6], [2, 2, -2.4]]).T, 0.2, 0.2)
    >>> np.asarray(dR).shape
    (4, 1)
    """
    rew, n = _check_args(connection, reward, t_final, dt, n_poses=n_poses)
    return _gradient_function(stimulus, _register(connection), rew, n, float(dt), n_poses, float(a),
                              float(epsilon))


def rollout_poses(vehicle: Vehicle, poses0: Any, t_final: float, dt: float = PAPER_DT) -> np.ndarray:
    """The roll-outs the return integrates, as poses (m, n + 1, 3) (for tests and figures).

    Built from the same compiled step as :func:`return_function` and :func:`bvtheory.simulate`.
    """
    p0, _ = check_poses(poses0)
    n = n_steps_for(t_final, dt)
    out = np.empty((p0.shape[0], n + 1, 3))
    out[:, 0] = p0
    if n > 0:
        out[:, 1:] = fast_rollout(vehicle, p0, n, "euler", dt)
    return out
