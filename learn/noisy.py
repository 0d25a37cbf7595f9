r"""Learning with noisy sensors: the sampled return of eq. 5 over Euler-Maruyama roll-outs.

The step is :func:`bvtheory.steps.running_step` with ``noisy=True``: the one Euler-Maruyama step
of the package (:func:`bvtheory.steps.em_step`, drift and diffusion generated from the one
symbolic model) with the paper's reward of the TRUE pose and readings appended as a running sum
(:func:`learn.returns.reward_step`): the noise corrupts what the vehicle senses, not the
designer's measure of how well it did. So

.. math::

    \hat R(w) = \frac{1}{M}\sum_j \sum_{k<n} r(z_k^{(j)}(w, \xi))\,\Delta t, \qquad
    z_{k+1} = z_k + f(z_k)\Delta t + g(z_k)\,\xi_k^{(j)} \sqrt{\Delta t},

rolled out by :func:`bvtheory.rollout.returns` on the default backend, like the noise-free
return (with zero noise it equals that return bit for bit on the same backend).

**Common random numbers.** Within one call all K weight vectors see the SAME increments
xi (one path per start pose), exactly as they see the same start poses; the noise then largely
cancels in the differences a learner compares (finite differences, CMA ranking, random
search), as it does in the paper's pose sampling. The increments are drawn per call from the
problem's own generator, which the trial seeds (:class:`NoisyLearnProblem`).

Examples
--------
>>> import numpy as np, bvtheory as bv
>>> f = noisy_return_function(bv.Vehicle(bv.inverse_square(), bv.RBF(np.full(5, 0.5))), 3, t_final=1.0,
...                           n_poses=2, n_weights=1)
>>> XI = np.zeros((2, 20 * 2))
>>> R = f(np.full((5, 1), 0.5), np.array([[3.0, 0.0, 3.1], [0.0, 3.0, -1.6]]).T, 0.2, 0.2, [0, 0], XI)
>>> np.asarray(R).shape
(1, 1)
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np

from bvtheory.compiled import compile_batched
from bvtheory.noise import SensorNoise
from bvtheory.rollout import CHUNK, check_pose_columns
from bvtheory.rollout import returns as rollout_returns
from bvtheory.sampling import check_generator
from bvtheory.steps import N_NOISE, PAPER_DT, Step, cached
from bvtheory.vehicle import Vehicle

from .config import PAPER_A, LearnConfig
from .problem import LearnProblem
from .returns import _check_args, _weights_arg, pad_chunks, parameter_rows, reward_step


def _compiled_noisy_gradient(step: Step, n_steps: int) -> Any:
    """One chunk ``(Z0[3, B], p, XI[2, B n], mask[1, B]) -> (J = sum mask acc, dJ/dp)`` of the
    noisy running step, differentiated by CasADi (reverse mode through the ``mapaccum``),
    compiled with a loop over chunks. Column k*B + b of XI drives pose b at step k."""
    import casadi as ca

    B = CHUNK
    X, p, XI = ca.SX.sym("X", 4, B), ca.SX.sym("p", step.n_params), ca.SX.sym("XI", N_NOISE, B)
    one = ca.Function("noisy_chunk_step", [X, p, XI], [step.fn.map(B)(X, p, XI)])
    Z0, pm = ca.MX.sym("Z0", 3, B), ca.MX.sym("p", step.n_params)
    xi = ca.MX.sym("XI", N_NOISE, B * n_steps)
    Xs = one.mapaccum("noisy_roll", n_steps)(ca.vertcat(Z0, ca.DM.zeros(1, B)), ca.repmat(pm, 1, n_steps), xi)
    mask = ca.MX.sym("mask", 1, B)
    J = ca.mtimes(Xs[3, (n_steps - 1) * B:], mask.T)
    return compile_batched(ca.Function("noisy_chunk_grad", [Z0, pm, xi, mask], [J, ca.gradient(J, pm)]))


class NoisyReturnFunction:
    """``R(W[N, K], poses0[3, M], delta, d, sigma[2], XI[2, n M]) -> ndarray (1, K)`` (see
    :func:`noisy_return_function`); with ``gradient`` (K = 1) returns ``(R, dR/dW (N, 1))``."""

    def __init__(self, step: Step, n_poses: int, n_weights: int, n_params: int, n_steps: int,
                 gradient_chunk: Any = None):
        self.step, self.M, self.K, self.N = step, n_poses, n_weights, n_params
        self.n, self.chunk = n_steps, gradient_chunk

    @property
    def gradient(self) -> bool:
        return self.chunk is not None

    def __call__(self, W: Any, poses0: Any, delta: float, d: float, sigma: Any, XI: Any) -> Any:
        M, N, n = self.M, self.N, self.n
        Wa = _weights_arg(W, N, self.K)
        p0 = check_pose_columns(poses0, M)
        xi = np.asarray(XI, dtype=float)
        if xi.shape != (N_NOISE, n * M):
            raise ValueError(f"`XI` must have shape ({N_NOISE}, {n * M}) (column k*M + j: step k, pose j), "
                             f"got {xi.shape}")
        sig = np.asarray(sigma, dtype=float).ravel()
        if sig.shape != (2,) or not np.all(np.isfinite(sig)) or np.any(sig < 0):
            raise ValueError(f"`sigma` must be (sigma_a, sigma_m) >= 0, got {np.asarray(sigma).tolist()}")
        inputs = xi.T.reshape(n, M, N_NOISE).transpose(1, 0, 2)             # (pose, step, sensor)
        P = parameter_rows(Wa, delta, d, sig)
        if not self.gradient:
            return rollout_returns(self.step, p0, P, n, inputs)[None, :]
        Zp, C = pad_chunks(p0)
        B = CHUNK
        x = np.zeros((C * B, n, N_NOISE))
        x[:M] = inputs
        # block c holds poses c*B .. c*B + B - 1; its XI input is (2, B n), column k*B + b
        xb = np.ascontiguousarray(x.reshape(C, B, n, N_NOISE).transpose(0, 2, 1, 3))   # (C, n, B, 2)
        mask = np.zeros(C * B)
        mask[:M] = 1.0
        J, g = self.chunk(C, Zp, P[0], xb, mask, shared=(False, True, False, False))
        return np.array([[J.sum() / M]]), (g.sum(axis=0)[2:2 + N] / M)[:, None]


def noisy_return_function(vehicle: Vehicle, reward: int | str, *, t_final: float,
                          dt: float = PAPER_DT, n_poses: int, n_weights: int, a: float = PAPER_A,
                          epsilon: float = 0.2, gradient: bool = False) -> Any:
    """``R(W[N, K], poses0[3, M], delta, d, sigma[2], XI[2, n*M]) -> R[1, K]`` under sensor noise.

    Parameters
    ----------
    vehicle : Vehicle
        Its structure (the stimulus, the connection's kind, centres, width, ...) is used; its
        numbers are not (W, delta and d of each call hold them).
    reward : int or str
    t_final, dt : float
        n = t_final / dt Euler-Maruyama steps.
    n_poses, n_weights : int
        M start poses, K parameter vectors per call.
    a, epsilon : float
        Reward constants.
    gradient : bool
        Return ``(R, dR/dW)`` instead (reverse mode, on CasADi's compiled chunks); needs
        ``n_weights=1``.

    Returns
    -------
    callable
        ``sigma`` = (sigma_a, sigma_m) (:attr:`bvtheory.SensorNoise.params`); ``XI`` standard
        normal increments, column ``k*M + j`` for step k and start pose j, shared by all K
        parameter vectors (common random numbers). Built like :func:`learn.returns.return_function`
        (through the roll-out layer); with zero noise it equals that return.
    """
    rew, n = _check_args(vehicle, reward, t_final, dt, n_poses=n_poses, n_weights=n_weights)
    if gradient and n_weights != 1:
        raise ValueError(f"`gradient=True` needs `n_weights=1`, got {n_weights}")
    step = reward_step(vehicle, rew, float(dt), float(a), float(epsilon), noisy=True)
    chunk = cached((*step.key, "gradient-chunk", n), lambda: _compiled_noisy_gradient(step, n)) if gradient else None
    return NoisyReturnFunction(step, n_poses, n_weights, vehicle.connection.n_params, n, chunk)


@dataclass(frozen=True)
class NoisyLearnProblem(LearnProblem):
    """A :class:`~learn.problem.LearnProblem` whose returns are over noisy roll-outs.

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
        check_generator("noise_rng", self.noise_rng)

    def _increments(self, cfg: LearnConfig, m: int) -> np.ndarray:
        n = cfg.n_steps
        xi = self.noise_rng.standard_normal((n, m, N_NOISE))   # (step, pose, sensor)
        return xi.reshape(n * m, N_NOISE).T                    # (2, n*m): column k*m + j

    def returns(self, cfg: LearnConfig, n_vectors: int) -> Any:
        f = noisy_return_function(self.vehicle, self.reward, t_final=cfg.t_final, dt=cfg.dt,
                                  n_poses=cfg.n_rollouts, n_weights=n_vectors, a=cfg.a, epsilon=cfg.epsilon)
        sig = self.noise.params

        def R(W: Any, poses0: Any, delta: float, d: float) -> Any:
            m = np.shape(poses0)[1]
            return f(W, poses0, delta, d, sig, self._increments(cfg, m))

        return R

    def return_and_gradient(self, cfg: LearnConfig, params: np.ndarray, poses: np.ndarray) -> tuple[float, np.ndarray]:
        """The noisy sampled return at ``params`` on ``poses`` (M', 3) and its exact gradient."""
        m = poses.shape[0]
        f = noisy_return_function(self.vehicle, self.reward, t_final=cfg.t_final, dt=cfg.dt,
                                  n_poses=m, n_weights=1, a=cfg.a, epsilon=cfg.epsilon, gradient=True)
        R, g = f(np.asarray(params, float), poses.T, self.vehicle.delta, self.vehicle.d, self.noise.params,
                 self._increments(cfg, m))
        return float(np.asarray(R).ravel()[0]), np.asarray(g, float).ravel()
