r"""Hill climbing on the sampled return (paper, eq. 6), as a registry of learners.

.. math::

    \Phi_{k+1} = \Phi_k + a_k \widehat{\nabla R}[\Phi_k], \qquad a_k = a_0 / k,

with the gradient estimated by central finite differences of the return of eq. 5
(:func:`learn.returns.return_function`):

.. math::

    \widehat{\partial_i R}[\Phi] = \frac{\hat R(\Phi + h e_i) - \hat R(\Phi - h e_i)}{2h},

where every :math:`\hat R` of one gradient uses the SAME M start poses (common random numbers:
the pose noise is common to both sides of every difference and cancels), freshly drawn at each
iteration from the trial's generator. The 2N perturbed weight vectors and the current one are
the K = 2N + 1 columns of ONE call of the return function.

The paper gives a_k = a0/k but not a0 (see ``REASONS["first_step"]`` in :mod:`learn.config`):
a0 is fixed at the first iteration so that the first step has length ``cfg.first_step`` in
weight space, a0 = first_step / |grad R(Phi_1)|; after that a_k = a0/k exactly.

Every learner of :data:`LEARNERS` has the signature ``learn(problem, cfg, rng, progress=None)
-> LearnResult``, so other gradient estimates ("exact", "cma", "random") plug in beside "fd".

Examples
--------
>>> import numpy as np, bvtheory as bv
>>> from learn.config import LearnConfig
>>> cfg = LearnConfig(t_final=2.0, n_rollouts=2, iterations=2)
>>> prob = LearnProblem(bv.inverse_square(), bv.RBF(np.full(7, 0.5), s_max=4.0), reward=1)
>>> res = LEARNERS["fd"](prob, cfg, np.random.default_rng(0))
>>> res.weights.shape, len(res.returns), res.n_rollouts
((7,), 2, 60)
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any, Protocol

import numpy as np

from bvtheory.connection import Connection
from bvtheory.sampling import sample_start_poses
from bvtheory.stimulus import Stimulus

from .config import LearnConfig
from .returns import return_function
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
    """What is learned: the stimulus, the RBF network (structure + initial weights), the reward.

    Parameters
    ----------
    stimulus : Stimulus
    connection : RBF
        Its centres and width fix the network; its weights are the starting point Phi_1.
    reward : int or str
        A key of :data:`learn.rewards.REWARDS`; stored as the reward number.
    """

    stimulus: Stimulus
    connection: Connection
    reward: int | str

    def __post_init__(self) -> None:
        if not isinstance(self.stimulus, Stimulus):
            raise TypeError(f"`stimulus` must be a Stimulus, got {type(self.stimulus).__name__}")
        if not isinstance(self.connection, Connection) or self.connection.n_params == 0:
            raise TypeError(f"`connection` must be a Connection with parameters (RBF, Monotone), got "
                            f"{type(self.connection).__name__}")
        object.__setattr__(self, "reward", get_reward(self.reward).number)

    @property
    def n_weights(self) -> int:
        """N, the number of RBF weights."""
        return self.connection.n_params

    def returns(self, cfg: LearnConfig, n_vectors: int) -> Any:
        """The CasADi return ``R(W[N, n_vectors], poses0[3, M], delta, d) -> (1, n_vectors)``."""
        return return_function(self.stimulus, self.connection, self.reward, t_final=cfg.t_final,
                               dt=cfg.dt, n_poses=cfg.n_rollouts, n_weights=n_vectors, a=cfg.a,
                               epsilon=cfg.epsilon)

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
    """

    weights: np.ndarray
    returns: np.ndarray
    history: np.ndarray
    n_rollouts: int
    a0: float = float("nan")
    learner: str = "fd"
    extra: dict = field(default_factory=dict)

    def to_dict(self) -> dict:
        return {"learner": self.learner, "weights": self.weights.tolist(),
                "returns": self.returns.tolist(), "history": self.history.tolist(),
                "n_rollouts": self.n_rollouts,
                "a0": self.a0 if np.isfinite(self.a0) else None, **self.extra}

    def plot(self, ax: Any = None) -> Any:
        """The return against the iteration (:func:`bvtheory.plot.rewards`)."""
        from bvtheory import plot

        return plot.rewards(self.returns, ax=ax)


class Learner(Protocol):
    def __call__(self, problem: LearnProblem, cfg: LearnConfig, rng: np.random.Generator,
                 progress: Callable[[int, float], None] | None = None) -> LearnResult: ...


def _nonfinite(what: str, k: int, values: np.ndarray, weights: np.ndarray) -> str | None:
    """The error message if ``values`` has a non-finite entry, else None."""
    if np.all(np.isfinite(values)):
        return None
    bad = np.flatnonzero(~np.isfinite(np.ravel(values))).tolist()
    return f"non-finite {what} at iteration {k} (entries {bad}) with weights {np.asarray(weights).tolist()}"


def fd_gradient(problem: LearnProblem, cfg: LearnConfig, weights: np.ndarray, poses: np.ndarray,
                *, perturbation: float | None = None) -> tuple[float, np.ndarray]:
    """The return and its central-difference gradient at ``weights``, from ONE return call.

    Parameters
    ----------
    weights : ndarray (N,)
    poses : ndarray (M, 3)
        The common start poses of all 2N + 1 returns; M must equal ``cfg.n_rollouts``.
    perturbation : float, optional
        h; default ``cfg.perturbation``.

    Returns
    -------
    (R(w), g) : float, ndarray (N,)
        g_i = (R(w + h e_i) - R(w - h e_i)) / 2h.
    """
    w = np.asarray(weights, float)
    n = w.size
    if n != problem.n_weights:
        raise ValueError(f"`weights` must have {problem.n_weights} entries, got {n}")
    p = np.asarray(poses, float)
    if p.shape != (cfg.n_rollouts, 3):
        raise ValueError(f"`poses` must have shape ({cfg.n_rollouts}, 3), got {p.shape}")
    h = cfg.perturbation if perturbation is None else float(perturbation)
    eye = np.eye(n)
    W = np.column_stack([w, w[:, None] + h * eye, w[:, None] - h * eye])   # (N, 2N + 1)
    R = np.asarray(problem.returns(cfg, 2 * n + 1)(W, p.T, cfg.delta, cfg.d)).ravel()
    return float(R[0]), (R[1:n + 1] - R[n + 1:]) / (2.0 * h)


def unit_step(a0: float, k: int, g: np.ndarray) -> np.ndarray:
    """Eq. 6's k-th step with the unit-normalised gradient: (a0 / k) g / |g| (zero if g = 0).

    The step rule of ``LearnConfig(step_rule="unit")`` (issue 15's independent reimplementation):
    its length is a0 / k whatever the scale of the reward, so no a0 per reward is needed.

    Examples
    --------
    >>> unit_step(2.0, 4, np.array([3.0, 4.0])).tolist()
    [0.3, 0.4]
    """
    g = np.asarray(g, float)
    norm = float(np.linalg.norm(g))
    if norm == 0.0:
        return np.zeros_like(g)
    return (a0 / k) * (g / norm)


def learn_fd(problem: LearnProblem, cfg: LearnConfig, rng: np.random.Generator,
             progress: Callable[[int, float], None] | None = None) -> LearnResult:
    """Eq. 6 with the central-difference gradient (see the module docstring).

    Parameters
    ----------
    problem : LearnProblem
    cfg : LearnConfig
        Uses iterations, n_rollouts, perturbation, first_step, t_final, dt, delta, d, a,
        epsilon, half_width, step_rule and a0 (``step_rule="unit"``: step (a0/k) g/|g|, see
        :func:`unit_step`; the cap ``cfg.step_cap`` still applies).
    rng : numpy.random.Generator
        Draws the start poses of every iteration; nothing else is random.
    progress : callable(k, R), optional
        Called after every iteration with the iteration number and its return.

    Raises
    ------
    LearningError
        A non-finite return, gradient or weight (naming the iteration and the weights), or a
        zero first gradient (a0 cannot be set).
    """
    if not isinstance(rng, np.random.Generator):
        raise TypeError(f"`rng` must be a numpy.random.Generator, got {type(rng).__name__}")
    w = np.array(problem.connection.params, float)
    n = w.size
    history = [w.copy()]
    returns = np.empty(cfg.iterations)
    a0 = float("nan")
    per_iteration = cfg.n_rollouts * (2 * n + 1)

    def fail(message: str, k: int) -> LearningError:
        partial = LearnResult(history[-1], returns[:k - 1].copy(), np.array(history), k * per_iteration,
                              a0, "fd", {"error": message, "failed_iteration": k})
        return LearningError(message, partial)

    for k in range(1, cfg.iterations + 1):
        poses = problem.sample_poses(cfg, rng)
        r0, g = fd_gradient(problem, cfg, w, poses)
        msg = _nonfinite("return", k, np.array([r0]), w) or _nonfinite("gradient", k, g, w)
        if msg:
            raise fail(msg, k)
        if cfg.step_rule == "unit":
            assert cfg.a0 is not None  # LearnConfig requires a0 with step_rule="unit"
            step = unit_step(cfg.a0, k, g)
            a0 = cfg.a0
        else:
            if k == 1:
                norm = float(np.linalg.norm(g))
                if norm == 0.0:
                    raise fail(f"the first gradient is zero (weights {w.tolist()}): no reward depends "
                               "on them, so a0 cannot be set; start from weights that move the vehicle "
                               "forward", k)
                a0 = cfg.first_step / norm
            step = (a0 / k) * g
        length = float(np.linalg.norm(step))
        if length > cfg.step_cap:
            step *= cfg.step_cap / length
        msg = _nonfinite("weights", k, w + step, w)
        if msg:
            raise fail(msg, k)
        w = w + step
        returns[k - 1] = r0
        history.append(w.copy())
        if progress is not None:
            progress(k, r0)
    return LearnResult(w, returns, np.array(history), cfg.iterations * per_iteration, a0, "fd")


#: Learners by name: ``learn(problem, cfg, rng, progress=None) -> LearnResult``.
LEARNERS: dict[str, Learner] = {"fd": learn_fd}


def get_learner(name: str) -> Learner:
    """A learner of :data:`LEARNERS` by name."""
    from . import learners  # noqa: F401  (registers "exact", "cma", "random")

    if name not in LEARNERS:
        raise ValueError(f"`learner` must be one of {sorted(LEARNERS)}, got {name!r}")
    return LEARNERS[name]
