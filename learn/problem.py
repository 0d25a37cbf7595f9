"""What is learned and what comes out: :class:`LearnProblem`, :class:`LearnResult`,
:class:`LearningError`, the :class:`Learner` signature.

The types every learner shares and the roll-out budget they all get (:func:`rollout_budget`),
below the learners themselves (:mod:`learn.hill_climb`, the paper's eq. 6 learners;
:mod:`learn.search`, CMA-ES and random search; :mod:`learn.ppo`; the registry
:mod:`learn.learners`; :mod:`learn.noisy`, the problem under sensor noise), so that none of those
modules imports another in a circle.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any, Protocol

import numpy as np

from bvtheory.connection import Connection
from bvtheory.files import jsonable
from bvtheory.sampling import sample_start_poses
from bvtheory.stimulus import Stimulus
from bvtheory.vehicle import Vehicle

from .config import LearnConfig
from .returns import return_function, return_gradient_function
from .rewards import get_reward


class LearningError(ArithmeticError):
    """The learner met a non-finite return or weight, or a gradient it cannot step along.

    ``partial`` (when the learner provides it) is the :class:`LearnResult` up to the last
    finite weights, with the message in ``partial.extra["error"]``: a grid records the trial
    as failed with it instead of stopping (:func:`learn.trial.run_trial`).
    """

    def __init__(self, message: str, partial: LearnResult | None = None):
        super().__init__(message)
        self.partial = partial


@dataclass(frozen=True)
class LearnProblem:
    """What is learned: a vehicle whose connection's parameters are learned, and the reward.

    The vehicle is kept whole: its stimulus and geometry (delta, d) are those of every roll-out,
    its connection's structure (the RBF's centres and width, ...) is the network and its
    parameters are the starting point Phi_1. A learner changes only the parameters
    (:meth:`vehicle_with`).

    Parameters
    ----------
    vehicle : Vehicle
        Its connection must have parameters (RBF, Monotone).
    reward : int or str
        A key of :data:`learn.rewards.REWARDS`; stored as the reward number.
    """

    vehicle: Vehicle
    reward: int | str

    def __post_init__(self) -> None:
        if not isinstance(self.vehicle, Vehicle):
            raise TypeError(f"`vehicle` must be a Vehicle, got {type(self.vehicle).__name__}")
        if self.vehicle.connection.n_params == 0:
            raise TypeError(f"`vehicle.connection` must be a Connection with parameters (RBF, Monotone), got "
                            f"{type(self.vehicle.connection).__name__}")
        object.__setattr__(self, "reward", get_reward(self.reward).number)

    @property
    def stimulus(self) -> Stimulus:
        """The vehicle's stimulus."""
        return self.vehicle.stimulus

    @property
    def connection(self) -> Connection:
        """The vehicle's (initial) connection."""
        return self.vehicle.F

    @property
    def n_weights(self) -> int:
        """N, the number of learned parameters (the RBF weights)."""
        return self.connection.n_params

    def vehicle_with(self, params: Any) -> Vehicle:
        """The vehicle with the connection's parameters ``params`` (N,) (same structure, stimulus,
        geometry)."""
        return self.vehicle.with_connection(self.connection.with_params(params))

    def returns(self, cfg: LearnConfig, n_vectors: int) -> Any:
        """The return ``R(W[N, n_vectors], poses0[3, M], delta, d) -> (1, n_vectors)``
        (:func:`learn.returns.return_function`); :meth:`returns_at` calls it with the vehicle's
        delta and d."""
        return return_function(self.vehicle, self.reward, t_final=cfg.t_final,
                               dt=cfg.dt, n_poses=cfg.n_rollouts, n_weights=n_vectors, a=cfg.a,
                               epsilon=cfg.epsilon)

    def returns_at(self, cfg: LearnConfig, W: np.ndarray, poses: np.ndarray) -> np.ndarray:
        """The sampled returns (K,) of the K parameter vectors ``W`` (N, K) on the common start
        poses (M, 3), M = ``cfg.n_rollouts``, in one call."""
        R = self.returns(cfg, W.shape[1])(W, poses.T, self.vehicle.delta, self.vehicle.d)
        return np.asarray(R, float).ravel()

    def return_and_gradient(self, cfg: LearnConfig, params: np.ndarray, poses: np.ndarray) -> tuple[float, np.ndarray]:
        """The sampled return at ``params`` on ``poses`` (M', 3) and its exact gradient (N,)
        (:func:`learn.returns.return_gradient_function`)."""
        f = return_gradient_function(self.vehicle, self.reward, t_final=cfg.t_final, dt=cfg.dt,
                                     n_poses=poses.shape[0], a=cfg.a, epsilon=cfg.epsilon)
        R, g = f(np.asarray(params, float), poses.T, self.vehicle.delta, self.vehicle.d)
        return float(np.asarray(R).ravel()[0]), np.asarray(g, float).ravel()

    def sample_poses(self, cfg: LearnConfig, rng: np.random.Generator) -> np.ndarray:
        """M start poses (M, 3) from the paper's square and +-90 degree heading rule."""
        return sample_start_poses(rng, cfg.n_rollouts, half_width=cfg.half_width,
                                  source=self.stimulus.source)


@dataclass(frozen=True)
class LearnResult:
    """The outcome of one learning run.

    Attributes
    ----------
    weights : ndarray (N,)
        The learned weights Phi_{K+1} (after the last step).
    returns : ndarray (K,)
        The estimated return R(Phi_k) at every iteration k = 1..K, each on that iteration's poses.
    history : ndarray (K + 1, N)
        Phi_1 .. Phi_{K+1}.
    n_rollouts : int
        Roll-outs simulated (start poses x weight vectors, summed over iterations).
    a0 : float
        The initial learning rate that was used (nan for learners without one).
    learner : str
        The key in :data:`LEARNERS`.
    connection, initial : Connection or None
        The learned and the initial F when the learner's F is not the problem's family with
        ``weights`` (PPO: an MLP); None means ``problem.connection.with_params(weights)`` and
        ``problem.connection`` (the learned vehicle is ``problem.vehicle_with(weights)``).
    """

    weights: np.ndarray
    returns: np.ndarray
    history: np.ndarray
    n_rollouts: int
    a0: float = float("nan")
    learner: str = "fd"
    extra: dict = field(default_factory=dict)
    connection: Connection | None = None
    initial: Connection | None = None

    def to_dict(self) -> dict:
        """JSON-safe (:func:`bvtheory.files.jsonable`; a0 of nan is None)."""
        return jsonable({"learner": self.learner, "weights": self.weights, "returns": self.returns,
                         "history": self.history, "n_rollouts": self.n_rollouts, "a0": self.a0, **self.extra})

    def plot(self, ax: Any = None) -> Any:
        """The return against the iteration (:func:`bvtheory.plot.plot_rewards`)."""
        from bvtheory import plot

        return plot.plot_rewards(self.returns, ax=ax)


class Learner(Protocol):
    def __call__(self, problem: LearnProblem, cfg: LearnConfig, rng: np.random.Generator,
                 progress: Callable[[int, float], None] | None = None) -> LearnResult: ...


def nonfinite_message(what: str, k: int, values: np.ndarray, weights: np.ndarray) -> str | None:
    """The error message if ``values`` has a non-finite entry, else None."""
    if np.all(np.isfinite(values)):
        return None
    bad = np.flatnonzero(~np.isfinite(np.ravel(values))).tolist()
    return f"non-finite {what} at iteration {k} (entries {bad}) with weights {np.asarray(weights).tolist()}"


def rollout_budget(problem: LearnProblem, cfg: LearnConfig) -> int:
    """The paper learner's roll-outs, the budget of every learner: iterations x M x (2N + 1)."""
    return cfg.iterations * cfg.n_rollouts * (2 * problem.n_weights + 1)
