r"""Learning with noisy sensors: the sampled return of eq. 5 over Euler-Maruyama roll-outs.

The roll-out is :func:`bvtheory.noise.sde_step_function` of the noisy two-sensor model (the
drift and diffusion generated from the one symbolic model), the reward is the paper's reward
of the TRUE pose and readings (:meth:`learn.rewards.Reward.casadi`): the noise corrupts what
the vehicle senses, not the designer's measure of how well it did. So

.. math::

    \hat R(w) = \frac{1}{M}\sum_j \sum_{k<n} r(z_k^{(j)}(w, \xi))\,\Delta t, \qquad
    z_{k+1} = z_k + f(z_k)\Delta t + g(z_k)\,\xi_k^{(j)} \sqrt{\Delta t}.

**Common random numbers.** Within one call all K weight vectors see the SAME increments
xi (one path per start pose), exactly as they see the same start poses; the noise then largely
cancels in the differences a learner compares (finite differences, CMA ranking, random
search), as it does in the paper's pose sampling. The increments are drawn per call from the
problem's own generator, which the trial seeds (:class:`NoisyLearnProblem`).

Examples
--------
>>> import numpy as np, bvtheory as bv
>>> f = noisy_return_function(bv.inverse_square(), bv.RBF(np.full(5, 0.5)), 3, t_final=1.0,
...                           n_poses=2, n_weights=1)
>>> XI = np.zeros((2, 20 * 2))
>>> R = f(np.full((5, 1), 0.5), np.array([[3.0, 0.0, 3.1], [0.0, 3.0, -1.6]]).T, 0.2, 0.2, [0, 0], XI)
>>> np.asarray(R).shape
(1, 1)
"""

from __future__ import annotations

import functools
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from bvtheory.connection import Connection
from bvtheory.integrate import PAPER_DT, n_steps_for
from bvtheory.model import model_of
from bvtheory.noise import N_NOISE, SensorNoise, sde_step_function
from bvtheory.stimulus import Stimulus
from bvtheory.vehicle import Vehicle

from .config import PAPER_A, LearnConfig
from .learner import LearnProblem
from .rewards import get_reward


def _skeleton(connection: Connection) -> Connection:
    """The connection with zero parameters: a hashable stand-in for its structure."""
    return connection.with_params(np.zeros(connection.n_params))


@functools.lru_cache(maxsize=16)
def _noisy_return(stimulus: Stimulus, skeleton: Connection, reward: int, n_steps: int, dt: float,
                  n_poses: int, n_weights: int, a: float, epsilon: float, gradient: bool) -> Any:
    import casadi as ca

    veh = Vehicle(stimulus, skeleton)
    det = model_of(veh, "two-sensor")
    noisy = model_of(veh, "two-sensor", noisy=True)
    r = get_reward(reward).casadi(veh, det, a=a, epsilon=epsilon)
    em = sde_step_function(noisy, dt)
    n_p = em.size1_in(1)
    n_det = r.size1_in(1)
    z, acc = ca.SX.sym("z", 3), ca.SX.sym("acc", 1)
    p, xi = ca.SX.sym("p", n_p), ca.SX.sym("xi", N_NOISE)
    one = ca.Function("em_reward", [z, acc, p, xi], [em(z, p, xi), acc + dt * r(z, p[:n_det])])
    M, K = n_poses, n_weights
    B = M * K
    stepper = one.map(B).mapaccum("noisy_roll", n_steps, 2, {})

    N = skeleton.n_params
    W = ca.MX.sym("W", N, K)
    Z0 = ca.MX.sym("poses0", 3, M)
    delta, d = ca.MX.sym("delta"), ca.MX.sym("d")
    sig = ca.MX.sym("sigma", 2)
    XI = ca.MX.sym("XI", N_NOISE, n_steps * M)          # column k*M + j: step k, pose j
    spread = ca.DM(np.kron(np.eye(K), np.ones((1, M))))   # (K, B): column kk*M + j <- weight kk
    P = ca.vertcat(ca.repmat(ca.vertcat(delta, d), 1, B), ca.mtimes(W, spread), ca.repmat(sig, 1, B))
    # the same increments for every weight vector: repeat each step's (2, M) block K times
    XB = ca.reshape(ca.repmat(ca.reshape(XI, N_NOISE * M, n_steps), K, 1), N_NOISE, B * n_steps)
    _, accs = stepper(ca.repmat(Z0, 1, K), ca.DM.zeros(1, B), P, XB)
    total = accs[:, (n_steps - 1) * B:]
    R = ca.sum1(ca.reshape(total, M, K)) / M
    ins, names = [W, Z0, delta, d, sig, XI], ["W", "poses0", "delta", "d", "sigma", "XI"]
    if gradient:
        return ca.Function("noisy_return_grad", ins, [R, ca.gradient(R[0, 0], W)], names, ["R", "dR_dW"])
    return ca.Function("noisy_return", ins, [R], names, ["R"])


def noisy_return_function(stimulus: Stimulus, connection: Connection, reward: int | str, *, t_final: float,
                          dt: float = PAPER_DT, n_poses: int, n_weights: int, a: float = PAPER_A,
                          epsilon: float = 0.2, gradient: bool = False) -> Any:
    """``R(W[N, K], poses0[3, M], delta, d, sigma[2], XI[2, n*M]) -> R[1, K]`` under sensor noise.

    Parameters
    ----------
    stimulus : Stimulus
    connection : Connection
        Its structure (kind, centres, width, ...) is used; its parameter values are not.
    reward : int or str
    t_final, dt : float
        n = t_final / dt Euler-Maruyama steps.
    n_poses, n_weights : int
        M start poses, K parameter vectors per call.
    a, epsilon : float
        Reward constants.
    gradient : bool
        Also return dR/dW (reverse mode) of the first column; use with ``n_weights=1``.

    Returns
    -------
    casadi.Function
        ``sigma`` = (sigma_a, sigma_m) (:attr:`bvtheory.SensorNoise.params`); ``XI`` standard
        normal increments, column ``k*M + j`` for step k and start pose j, shared by all K
        parameter vectors (common random numbers).
    """
    for name, v in (("n_poses", n_poses), ("n_weights", n_weights)):
        if isinstance(v, bool) or not isinstance(v, int) or v < 1:
            raise ValueError(f"`{name}` must be an integer >= 1, got {v!r}")
    if gradient and n_weights != 1:
        raise ValueError(f"`gradient=True` needs `n_weights=1`, got {n_weights}")
    n = n_steps_for(t_final, dt)
    if n < 1:
        raise ValueError(f"`t_final` must be at least one step dt, got {t_final}")
    return _noisy_return(stimulus, _skeleton(connection), get_reward(reward).number, n, float(dt),
                         n_poses, n_weights, float(a), float(epsilon), bool(gradient))


@dataclass(frozen=True)
class NoisyLearnProblem(LearnProblem):
    """A :class:`~learn.learner.LearnProblem` whose returns are over noisy roll-outs.

    Every learner works on it unchanged: :meth:`returns` gives a function with the usual
    signature ``R(W, poses0, delta, d)`` that draws the increments of each call from
    ``noise_rng`` (shared by the K columns of the call).

    Parameters
    ----------
    noise : SensorNoise
    noise_rng : numpy.random.Generator
        Source of every increment (seed it from the trial's seed).
    """

    noise: SensorNoise = field(default_factory=lambda: SensorNoise(0.0))
    noise_rng: np.random.Generator = field(default_factory=lambda: np.random.default_rng(0), compare=False)

    def __post_init__(self) -> None:
        super().__post_init__()
        if not isinstance(self.noise, SensorNoise):
            raise TypeError(f"`noise` must be a SensorNoise, got {type(self.noise).__name__}")
        if not isinstance(self.noise_rng, np.random.Generator):
            raise TypeError(f"`noise_rng` must be a numpy.random.Generator, got {type(self.noise_rng).__name__}")

    def _increments(self, cfg: LearnConfig, m: int) -> np.ndarray:
        n = n_steps_for(cfg.t_final, cfg.dt)
        xi = self.noise_rng.standard_normal((n, m, N_NOISE))   # (step, pose, sensor)
        return xi.reshape(n * m, N_NOISE).T                    # (2, n*m): column k*m + j

    def returns(self, cfg: LearnConfig, n_vectors: int) -> Any:
        f = noisy_return_function(self.stimulus, self.connection, self.reward, t_final=cfg.t_final, dt=cfg.dt,
                                  n_poses=cfg.n_rollouts, n_weights=n_vectors, a=cfg.a, epsilon=cfg.epsilon)
        sig = self.noise.params

        def R(W: Any, poses0: Any, delta: float, d: float) -> Any:
            m = np.shape(poses0)[1]
            return f(W, poses0, delta, d, sig, self._increments(cfg, m))

        return R

    def return_and_gradient(self, cfg: LearnConfig, params: np.ndarray, poses: np.ndarray) -> tuple[float, np.ndarray]:
        """The noisy sampled return at ``params`` on ``poses`` (M', 3) and its exact gradient."""
        m = poses.shape[0]
        f = noisy_return_function(self.stimulus, self.connection, self.reward, t_final=cfg.t_final, dt=cfg.dt,
                                  n_poses=m, n_weights=1, a=cfg.a, epsilon=cfg.epsilon, gradient=True)
        R, g = f(np.asarray(params, float), poses.T, cfg.delta, cfg.d, self.noise.params,
                 self._increments(cfg, m))
        return float(np.asarray(R).ravel()[0]), np.asarray(g, float).ravel()
