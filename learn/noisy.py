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
import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from bvtheory.connection import Connection
from bvtheory.integrate import CHUNK, PAPER_DT, n_steps_for
from bvtheory.model import model_of
from bvtheory.noise import N_NOISE, SensorNoise, sde_coefficients
from bvtheory.stimulus import Stimulus
from bvtheory.vehicle import Vehicle

from .config import PAPER_A, LearnConfig
from .learner import LearnProblem
from .rewards import get_reward


def _noisy_step_reward(vehicle: Vehicle, reward: int, dt: float, a: float, epsilon: float) -> Any:
    """SX Function ``(Z[3, B], acc[1, B], p[n_p + 2], XI[2, B]) -> (Z', acc + r(Z) dt)``, B = CHUNK.

    Z' is the deterministic fast Euler step of :func:`learn.returns.step_reward_function` (the
    drift: the same instructions as ``bv.simulate``'s step, bit for bit its CasADi path) plus
    g(Z) xi sqrt(dt), g the diffusion of the
    noisy symbolic model (:func:`bvtheory.noise.sde_coefficients`); p = [delta, d, *params,
    sigma_a, sigma_m]. The reward is the noise-free one of the true pose."""
    import casadi as ca

    from .returns import step_reward_function

    det = step_reward_function(vehicle, reward, dt, a, epsilon, batch=CHUNK)
    fg = sde_coefficients(model_of(vehicle, "two-sensor", noisy=True))
    n_det = det.size1_in(2)
    Z, A = ca.SX.sym("Z", 3, CHUNK), ca.SX.sym("A", 1, CHUNK)
    p, XI = ca.SX.sym("p", n_det + 2), ca.SX.sym("XI", N_NOISE, CHUNK)
    Zn, An = det(Z, A, p[:n_det])
    kick = ca.horzcat(*(ca.mtimes(fg(Z[:, b], p)[1], XI[:, b]) for b in range(CHUNK)))
    return ca.Function("noisy_step_reward", [Z, A, p, XI], [Zn + math.sqrt(dt) * kick, An])


@functools.lru_cache(maxsize=16)
def _compiled_noisy_chunk(stimulus: Stimulus, structure: tuple, reward: int, n_steps: int, dt: float,
                          a: float, epsilon: float, gradient: bool) -> Any:
    """One chunk ``(Z0[3, B], p, XI[2, B n]) -> acc[1, B]`` (or, with ``gradient``, ``(Z0, p, XI,
    mask[1, B]) -> (J = sum mask acc, dJ/dp)``), compiled with a loop over chunks."""
    import casadi as ca

    from bvtheory.compiled import compile_batched

    from .returns import _connection_of

    veh = Vehicle(stimulus, _connection_of(structure))
    one = _noisy_step_reward(veh, reward, dt, a, epsilon)
    stepper = one.mapaccum("noisy_roll", n_steps, 2, {})
    n_p = one.size1_in(2)
    Z0, p = ca.MX.sym("Z0", 3, CHUNK), ca.MX.sym("p", n_p)
    XI = ca.MX.sym("XI", N_NOISE, CHUNK * n_steps)
    _, acc = stepper(Z0, ca.DM.zeros(1, CHUNK), ca.repmat(p, 1, n_steps), XI)
    final = acc[:, (n_steps - 1) * CHUNK:]
    if not gradient:
        return compile_batched(ca.Function("noisy_chunk_return", [Z0, p, XI], [final]))
    mask = ca.MX.sym("mask", 1, CHUNK)
    J = ca.mtimes(final, mask.T)
    return compile_batched(ca.Function("noisy_chunk_grad", [Z0, p, XI, mask], [J, ca.gradient(J, p)]))


class NoisyReturnFunction:
    """``R(W[N, K], poses0[3, M], delta, d, sigma[2], XI[2, n M]) -> ndarray (1, K)`` (see
    :func:`noisy_return_function`); with ``gradient`` (K = 1) returns ``(R, dR/dW (N, 1))``."""

    def __init__(self, chunk: Any, n_poses: int, n_weights: int, n_params: int, n_steps: int, gradient: bool):
        self.chunk, self.M, self.K, self.N = chunk, n_poses, n_weights, n_params
        self.n, self.gradient = n_steps, gradient

    def __call__(self, W: Any, poses0: Any, delta: float, d: float, sigma: Any, XI: Any) -> Any:
        from bvtheory.integrate import check_poses, pad_chunks

        M, K, N, n = self.M, self.K, self.N, self.n
        Wa = np.asarray(W, dtype=float)
        if Wa.shape == (N,) and K == 1:
            Wa = Wa[:, None]
        if Wa.shape != (N, K):
            raise ValueError(f"`W` must have shape ({N}, {K}) (one column per parameter vector), got {Wa.shape}")
        Z = np.asarray(poses0, dtype=float)
        if Z.shape != (3, M):
            raise ValueError(f"`poses0` must have shape (3, {M}), got {Z.shape}")
        xi = np.asarray(XI, dtype=float)
        if xi.shape != (N_NOISE, n * M):
            raise ValueError(f"`XI` must have shape ({N_NOISE}, {n * M}) (column k*M + j: step k, pose j), "
                             f"got {xi.shape}")
        sig = np.asarray(sigma, dtype=float).ravel()
        if sig.shape != (2,) or not np.all(np.isfinite(sig)) or np.any(sig < 0):
            raise ValueError(f"`sigma` must be (sigma_a, sigma_m) >= 0, got {np.asarray(sigma).tolist()}")
        p0, _ = check_poses(Z.T)
        Zp, C = pad_chunks(p0)
        B = CHUNK
        x = np.zeros((n, C * B, N_NOISE))
        x[:, :M] = xi.T.reshape(n, M, N_NOISE)                              # (step, pose, sensor)
        # block c holds poses c*B .. c*B + B - 1; its XI input is (2, B n), column k*B + b
        xb = np.ascontiguousarray(x.reshape(n, C, B, N_NOISE).transpose(1, 0, 2, 3))   # (C, n, B, 2)
        P = np.empty((K * C, 2 + N + 2))
        P[:, 0], P[:, 1] = float(delta), float(d)
        P[:, 2:2 + N] = np.repeat(Wa.T, C, axis=0)                          # block k*C + c <- vector k
        P[:, 2 + N:] = sig
        if self.gradient:
            mask = np.zeros(C * B)
            mask[:M] = 1.0
            J, g = self.chunk(C, Zp, P[0], xb, mask, shared=(False, True, False, False))
            return np.array([[J.sum() / M]]), (g.sum(axis=0)[2:2 + N] / M)[:, None]
        (acc,) = self.chunk(K * C, np.tile(Zp, (K, 1)), P, np.tile(xb, (K, 1, 1, 1)),
                            shared=(False, False, False))
        return (acc.reshape(K, C * B)[:, :M].sum(axis=1) / M)[None, :]


@functools.lru_cache(maxsize=32)
def _noisy_return(stimulus: Stimulus, structure: tuple, reward: int, n_steps: int, dt: float, n_poses: int,
                  n_weights: int, a: float, epsilon: float, gradient: bool) -> NoisyReturnFunction:
    from .returns import _connection_of

    chunk = _compiled_noisy_chunk(stimulus, structure, reward, n_steps, dt, a, epsilon, gradient)
    return NoisyReturnFunction(chunk, n_poses, n_weights, _connection_of(structure).n_params, n_steps, gradient)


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
        Return ``(R, dR/dW)`` instead (reverse mode); needs ``n_weights=1``.

    Returns
    -------
    callable
        ``sigma`` = (sigma_a, sigma_m) (:attr:`bvtheory.SensorNoise.params`); ``XI`` standard
        normal increments, column ``k*M + j`` for step k and start pose j, shared by all K
        parameter vectors (common random numbers). Built like :func:`learn.returns.return_function`
        (chunks of compiled C, two threads); with zero noise it equals that return to rounding.
    """
    from .returns import _register

    for name, v in (("n_poses", n_poses), ("n_weights", n_weights)):
        if isinstance(v, bool) or not isinstance(v, int) or v < 1:
            raise ValueError(f"`{name}` must be an integer >= 1, got {v!r}")
    if gradient and n_weights != 1:
        raise ValueError(f"`gradient=True` needs `n_weights=1`, got {n_weights}")
    n = n_steps_for(t_final, dt)
    if n < 1:
        raise ValueError(f"`t_final` must be at least one step dt, got {t_final}")
    return _noisy_return(stimulus, _register(connection), get_reward(reward).number, n, float(dt), n_poses,
                         n_weights, float(a), float(epsilon), bool(gradient))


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
