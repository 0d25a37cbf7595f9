r"""The return of eq. 5, estimated by Euler roll-outs, as one function of the weights, and its
exact gradient.

.. math::

    \hat R(w) = \frac{1}{M} \sum_{j=1}^{M} \sum_{k=0}^{n-1} r(z_k^{(j)}(w))\, \Delta t,
    \qquad z_{k+1} = \mathrm{step}(z_k, w), \quad n = t_f / \Delta t,

a left Riemann sum of the reward along each roll-out from M common start poses z_0^{(j)}. The
step is :func:`bvtheory.steps.running_step`: the Euler step :func:`bvtheory.simulate` rolls,
with the reward's running sum appended to the state (the reward translated together with the
step, so it reuses the step's readings and F values, and the poses are simulate's bit for bit).
The roll-outs run through the roll-out layer (:func:`bvtheory.rollout.returns`) on the same
backend as ``bv.simulate`` (the SIMD kernels by default, the compiled CasADi chunks with
``BVTHEORY_SIMD=0``). One call evaluates K weight vectors at once on the same start poses, so
a central-difference gradient (2N + 1 vectors) is one call.

**Exact gradient** (:func:`return_gradient_function`). The same roll-out in chunks of
:data:`bvtheory.rollout.CHUNK` poses, differentiated in reverse mode by CasADi: the states are
stored by the forward ``mapaccum`` and a backward ``mapaccum`` applies CasADi's reverse mode
(vector-Jacobian product) of each step in reverse order (:func:`_compiled_chunk_gradient`);
compiled, run over the chunks and summed: R and dR/dw in one call, for a cost that does not
grow with N. It is CasADi's, so it runs on the CasADi arithmetic whatever the backend policy
(R agrees with :func:`return_function`'s to rounding). A test checks it against
``casadi.gradient`` of the whole roll-out and against central differences. How it treats the
switches of the rewards:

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
>>> f = return_function(bv.Vehicle(S, F), 1, t_final=1.0, dt=0.05, n_poses=2, n_weights=1)
>>> R = f(np.full((5, 1), 0.5), np.array([[3.0, 0.0, 3.1], [0.0, 3.0, -1.6]]).T, 0.2, 0.2)
>>> np.asarray(R).shape
(1, 1)
>>> g = return_gradient_function(bv.Vehicle(S, F), 1, t_final=1.0, dt=0.05, n_poses=2)
>>> R2, dR = g(np.full(5, 0.5), np.array([[3.0, 0.0, 3.1], [0.0, 3.0, -1.6]]).T, 0.2, 0.2)
>>> bool(abs(R2.item() - R.item()) < 1e-9), dR.shape
(True, (5, 1))
"""

from __future__ import annotations

from typing import Any

import numpy as np

from bvtheory.compiled import compile_batched
from bvtheory.rollout import CHUNK, check_count, check_pose_columns, n_steps_for, shown, trajectories
from bvtheory.rollout import returns as rollout_returns
from bvtheory.steps import PAPER_DT, Step, cached, fast_step, running_step
from bvtheory.vehicle import Vehicle

from .config import PAPER_A
from .rewards import get_reward


def reward_step(vehicle: Vehicle, reward: int, dt: float, a: float, epsilon: float, *, noisy: bool = False) -> Step:
    """The Euler step (Euler-Maruyama with ``noisy``) with the running reward, state (pose, acc):
    :func:`bvtheory.steps.running_step` with the integrand :meth:`learn.rewards.Reward.expr` (the
    reward of the true pose, paid only while v > 0)."""
    rew = get_reward(reward)
    return running_step(vehicle, dt, lambda fm: rew.expr(vehicle, fm, a=a, epsilon=epsilon),
                        ("reward", rew.number, float(a), float(epsilon)), noisy=noisy)


def step_reward_function(vehicle: Vehicle, reward: int, dt: float, a: float, epsilon: float,
                         batch: int = CHUNK) -> Any:
    """SX Function ``(Z[3, B], acc[1, B], p[n_p]) -> (Z', acc + r(Z) dt)`` for B poses: the step of
    :func:`reward_step` mapped over B poses with pose and running return as separate inputs (the
    form the reverse sweep of the exact gradient differentiates)."""
    import casadi as ca

    one = reward_step(vehicle, reward, dt, a, epsilon).fn
    Z, A = ca.SX.sym("Z", 3, batch), ca.SX.sym("A", 1, batch)
    p = ca.SX.sym("p", one.size1_in(1))
    X = one.map(batch)(ca.vertcat(Z, A), p)
    return ca.Function("batch_step_reward", [Z, A, p], [X[:3, :], X[3, :]], ["Z", "acc", "p"], ["Z_next", "acc_next"])


def _chunk_return(vehicle: Vehicle, reward: int, n_steps: int, dt: float, a: float, epsilon: float) -> Any:
    """MX Function ``(Z0[3, B], p[n_p]) -> acc[1, B]``: the sum of r dt along each roll-out of a
    chunk (the function the reverse sweep is checked against)."""
    import casadi as ca

    stepper = step_reward_function(vehicle, reward, dt, a, epsilon).mapaccum("roll_reward", n_steps, 2, {})
    Z0 = ca.MX.sym("Z0", 3, CHUNK)
    p = ca.MX.sym("p", 2 + vehicle.connection.n_params)
    _, acc = stepper(Z0, ca.DM.zeros(1, CHUNK), ca.repmat(p, 1, n_steps))
    return ca.Function("chunk_return", [Z0, p], [acc[:, (n_steps - 1) * CHUNK:]], ["Z0", "p"], ["acc"])


def _weights_arg(W: Any, n_params: int, n_weights: int) -> np.ndarray:
    """W as (N, K); a flat (N,) is one vector when K = 1."""
    Wa = np.asarray(W, dtype=float)
    if Wa.shape == (n_params,) and n_weights == 1:
        Wa = Wa[:, None]
    if Wa.shape != (n_params, n_weights):
        raise ValueError(f"`W` must have shape ({n_params}, {n_weights}) (one column per weight vector), "
                         f"got {Wa.shape}")
    return Wa


def parameter_rows(W: np.ndarray, delta: float, d: float, extra: Any = ()) -> np.ndarray:
    """(K, 2 + N + len(extra)) rows [delta, d, *W[:, k], *extra]: the step's parameters per vector."""
    K = W.shape[1]
    return np.column_stack([np.full(K, float(delta)), np.full(K, float(d)), W.T,
                            np.tile(np.asarray(extra, dtype=float), (K, 1))])


class ReturnFunction:
    """``R(W[N, K], poses0[3, M], delta, d) -> ndarray (1, K)``: the estimate of eq. 5 for K weight
    vectors (see :func:`return_function`), through :func:`bvtheory.rollout.returns`."""

    def __init__(self, step: Step, n_poses: int, n_weights: int, n_params: int, n_steps: int):
        self.step, self.n_poses, self.n_weights, self.n_params = step, n_poses, n_weights, n_params
        self.n_steps = n_steps

    def __call__(self, W: Any, poses0: Any, delta: float, d: float) -> np.ndarray:
        Wa = _weights_arg(W, self.n_params, self.n_weights)
        p0 = check_pose_columns(poses0, self.n_poses)
        return rollout_returns(self.step, p0, parameter_rows(Wa, delta, d), self.n_steps)[None, :]


class ReturnGradientFunction:
    """``(W[N], poses0[3, M], delta, d) -> (R ndarray (1, 1), dR/dW ndarray (N, 1))`` (see
    :func:`return_gradient_function`)."""

    def __init__(self, chunk: Any, n_poses: int, n_params: int):
        self.chunk, self.n_poses, self.n_params = chunk, n_poses, n_params

    def __call__(self, W: Any, poses0: Any, delta: float, d: float) -> tuple[np.ndarray, np.ndarray]:
        M, N = self.n_poses, self.n_params
        Wa = np.asarray(W, dtype=float)
        if Wa.size != N or Wa.ndim > 2:
            raise ValueError(f"`W` must have {N} entries (shape ({N},) or ({N}, 1)), got shape {Wa.shape}")
        Zp, C = pad_chunks(check_pose_columns(poses0, M))
        p = np.concatenate([[float(delta), float(d)], Wa.ravel()])
        mask = np.zeros(C * CHUNK)
        mask[:M] = 1.0
        J, g = self.chunk(C, Zp, p, mask, shared=(False, True, False))    # (C, 1), (C, n_p)
        return np.array([[J.sum() / M]]), (g.sum(axis=0)[2:] / M)[:, None]


def pad_chunks(p0: np.ndarray) -> tuple[np.ndarray, int]:
    """Poses (M, 3) padded to whole chunks of CHUNK by repeating the first one: ((C CHUNK, 3), C)."""
    n_chunks = -(-p0.shape[0] // CHUNK)
    pad = n_chunks * CHUNK - p0.shape[0]
    cols = np.concatenate([p0, np.repeat(p0[:1], pad, axis=0)]) if pad else p0
    return np.ascontiguousarray(cols, dtype=float), n_chunks


def _adjoint_step(vehicle: Vehicle, reward: int, dt: float, a: float, epsilon: float) -> Any:
    """SX Function ``(lam[3, B], g[n_p], Z_k[3, B], p, mask[1, B]) -> (lam_k, g + dg)``: one step
    of the reverse sweep. With F_k(Z_k, p) = (Z_{k+1}, r(Z_k) dt) the step of
    :func:`step_reward_function`, it is the vector-Jacobian product (CasADi reverse mode,
    ``jtimes(..., transpose=True)``) of F_k with the seeds (lam_{k+1}, mask): lam_k is the
    adjoint of Z_k and dg the contribution of step k to dJ/dp, J = sum_b mask_b acc_b."""
    import casadi as ca

    st = step_reward_function(vehicle, reward, dt, a, epsilon)
    n_p = st.size1_in(2)
    Z = ca.SX.sym("Z", 3, CHUNK)
    A = ca.SX.sym("A", 1, CHUNK)
    p = ca.SX.sym("p", n_p)
    lam = ca.SX.sym("lam", 3, CHUNK)
    g = ca.SX.sym("g", n_p)
    mask = ca.SX.sym("mask", 1, CHUNK)
    Zn, An = st(Z, A, p)
    x = ca.vertcat(ca.vec(Z), p)
    v = ca.cse(ca.jtimes(ca.vertcat(ca.vec(Zn), ca.vec(An)), x, ca.vertcat(ca.vec(lam), ca.vec(mask)), True))
    lam_k = ca.reshape(v[:3 * CHUNK], 3, CHUNK)
    return ca.Function("adjoint_step", [lam, g, Z, p, mask], [lam_k, g + v[3 * CHUNK:]],
                       ["lam", "g", "Z", "p", "mask"], ["lam_prev", "g_next"])


def _compiled_chunk_gradient(vehicle: Vehicle, reward: int, n_steps: int, dt: float, a: float,
                             epsilon: float) -> Any:
    """One chunk: J = sum_b mask_b acc_b and dJ/dp, compiled.

    Forward: the roll-out (``mapaccum``) storing every state. Backward: a second ``mapaccum``
    of :func:`_adjoint_step` over the states in reverse order, accumulating the adjoint of the
    state and dJ/dp (the chain rule over the steps, reverse mode within each step). This is
    what ``casadi.gradient`` of the roll-out computes (a test compares them), without the
    recomputation CasADi's reverse of its nested ``mapaccum`` does (benchmarks/README.md)."""
    import casadi as ca

    veh = vehicle
    n = n_steps
    n_p = 2 + veh.connection.n_params
    stepper = step_reward_function(veh, reward, dt, a, epsilon).mapaccum("roll_reward", n, 2, {})
    back = _adjoint_step(veh, reward, dt, a, epsilon).mapaccum("sweep", n, 2, {})
    Z0 = ca.MX.sym("Z0", 3, CHUNK)
    p = ca.MX.sym("p", n_p)
    mask = ca.MX.sym("mask", 1, CHUNK)
    Zs, acc = stepper(Z0, ca.DM.zeros(1, CHUNK), ca.repmat(p, 1, n))      # Z_1 .. Z_n; acc_1 .. acc_n
    J = ca.mtimes(acc[:, (n - 1) * CHUNK:], mask.T)
    Zin = ca.horzcat(Z0, Zs[:, :(n - 1) * CHUNK])                          # Z_0 .. Z_{n-1}
    order = [k * CHUNK + b for k in reversed(range(n)) for b in range(CHUNK)]
    _, gs = back(ca.DM.zeros(3, CHUNK), ca.DM.zeros(n_p, 1), Zin[:, order], ca.repmat(p, 1, n),
                 ca.repmat(mask, 1, n))
    return compile_batched(ca.Function("chunk_return_grad", [Z0, p, mask], [J, gs[:, n - 1]],
                                       ["Z0", "p", "mask"], ["J", "dJ_dp"]))


def _check_args(vehicle: Any, reward: int | str, t_final: float, dt: float, **counts: int) -> tuple[int, int]:
    if not isinstance(vehicle, Vehicle):
        raise TypeError(f"`vehicle` must be a Vehicle, got {type(vehicle).__name__}")
    connection = vehicle.connection
    if connection.n_params < 1:
        raise TypeError(f"`vehicle.connection` must be a Connection with parameters (an RBF, ...), got "
                        f"{shown(connection):.80}")
    rew = get_reward(reward).number
    for name, v in counts.items():
        check_count(name, v)
    return rew, n_steps_for(t_final, dt, minimum=1)


def return_function(vehicle: Vehicle, reward: int | str, *, t_final: float,
                    dt: float = PAPER_DT, n_poses: int, n_weights: int, a: float = PAPER_A,
                    epsilon: float = 0.2) -> Any:
    """The return ``R(W[N, K], poses0[3, M], delta, d) -> R[1, K]`` (eq. 5 estimate).

    Parameters
    ----------
    vehicle : Vehicle
        The vehicle whose connection's parameters are varied: any connection with parameters (the
        RBF of eq. 4, the monotone family, ...). Its structure (the stimulus and the connection's
        template) is used, its numbers are not: W, delta and d of each call hold them (a
        :class:`learn.problem.LearnProblem` passes its vehicle's). An equidistant RBF gets the
        two-exponential kernels of :mod:`bvtheory.fast`, others their own template.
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
    ReturnFunction
        A callable with the signature above, returning an ndarray (1, K); its step is built once
        per (stimulus, structure, reward, dt, a, epsilon) and its kernel cached by the roll-out
        layer (module docstring). ``R[0, k]`` is the mean over the M start poses of the sum of
        r dt along the Euler roll-out under weight vector ``W[:, k]``; it does not depend on K
        (the same kernel computes every roll-out).
    """
    rew, n = _check_args(vehicle, reward, t_final, dt, n_poses=n_poses, n_weights=n_weights)
    step = reward_step(vehicle, rew, float(dt), float(a), float(epsilon))
    return ReturnFunction(step, n_poses, n_weights, vehicle.connection.n_params, n)


def return_gradient_function(vehicle: Vehicle, reward: int | str, *, t_final: float,
                             dt: float = PAPER_DT, n_poses: int, a: float = PAPER_A,
                             epsilon: float = 0.2) -> Any:
    """The function ``(W[N, 1], poses0[3, M], delta, d) -> (R, dR/dW[N, 1])``: the return
    of :func:`return_function` and its exact gradient (reverse-mode algorithmic differentiation
    through the Euler roll-outs; see the module docstring for the reward switches).

    Parameters
    ----------
    vehicle, reward, t_final, dt, a, epsilon
        As :func:`return_function`.
    n_poses : int
        M start poses.

    Returns
    -------
    ReturnGradientFunction
        A callable returning (R (1, 1), dR/dW (N, 1)) ndarrays; cached per (stimulus, structure,
        reward, n, dt, M, a, epsilon); compiled. R equals :func:`return_function`'s to rounding
        (the sums run in another order).

    Examples
    --------
    >>> import numpy as np, bvtheory as bv
    >>> g = return_gradient_function(bv.Vehicle(bv.inverse_square(), bv.RBF(np.ones(4), s_max=4.0)), "pose",
    ...                              t_final=0.5, n_poses=3)
    >>> R, dR = g(np.ones(4), np.array([[3.0, 0, 3.1], [0, 3, -1.6], [2, 2, -2.4]]).T, 0.2, 0.2)
    >>> np.asarray(dR).shape
    (4, 1)
    """
    rew, n = _check_args(vehicle, reward, t_final, dt, n_poses=n_poses)
    step = reward_step(vehicle, rew, float(dt), float(a), float(epsilon))
    chunk = cached((*step.key, "gradient-chunk", n),
                   lambda: _compiled_chunk_gradient(vehicle, rew, n, float(dt), float(a), float(epsilon)))
    return ReturnGradientFunction(chunk, n_poses, vehicle.connection.n_params)


def rollout_poses(vehicle: Vehicle, poses0: Any, t_final: float, dt: float = PAPER_DT) -> np.ndarray:
    """The roll-outs the return integrates, as poses (m, n + 1, 3) (for tests and figures): the
    Euler step of the return without its running sum, on the same backend, so bit for bit
    :func:`bvtheory.simulate`'s."""
    from bvtheory.rollout import check_poses

    p0, _ = check_poses(poses0)
    return trajectories(fast_step(vehicle, "euler", dt), p0, vehicle.params, n_steps_for(t_final, dt))
