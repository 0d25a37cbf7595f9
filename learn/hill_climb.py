r"""Hill climbing on the sampled return (paper, eq. 6): the paper's learner and its exact-gradient twin.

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

Two learners follow eq. 6 here, through the one learning-rate loop :func:`hill_climb`: "fd"
(the paper's, central differences, :func:`learn_fd`) and "exact" (the exact gradient of the same
sampled return on more start poses for the same roll-out budget, :func:`learn_exact`;
:mod:`learn.search` explains the budget). Both are entries of the registry
:data:`learn.learners.LEARNERS`.

Examples
--------
>>> import numpy as np, bvtheory as bv
>>> from learn.config import LearnConfig
>>> from learn.problem import LearnProblem
>>> cfg = LearnConfig(t_final=2.0, n_rollouts=2, iterations=2)
>>> prob = LearnProblem(bv.Vehicle(bv.inverse_square(), bv.RBF(np.full(7, 0.5), s_max=4.0)), reward=1)
>>> res = learn_fd(prob, cfg, np.random.default_rng(0))
>>> res.weights.shape, len(res.returns), res.n_rollouts
((7,), 2, 60)
"""


from __future__ import annotations

from collections.abc import Callable

import numpy as np

from bvtheory.elementary import norm
from bvtheory.sampling import check_generator

from .config import LearnConfig
from .problem import LearningError, LearnProblem, LearnResult
from .problem import nonfinite_message as _nonfinite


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
    R = problem.returns_at(cfg, W, p)
    return float(R[0]), (R[1:n + 1] - R[n + 1:]) / (2.0 * h)


def unit_step(a0: float, k: int, g: np.ndarray) -> np.ndarray:
    """Eq. 6's k-th step with the unit-normalised gradient: (a0 / k) g / |g| (zero if g = 0).

    The step rule of ``LearnConfig(step_rule="unit")`` (an independent reimplementation of the paper's learner):
    its length is a0 / k whatever the scale of the reward, so no a0 per reward is needed.

    Examples
    --------
    >>> unit_step(2.0, 4, np.array([3.0, 4.0])).tolist()
    [0.3, 0.4]
    """
    g = np.asarray(g, float)
    length = norm(g)
    if length == 0.0:
        return np.zeros_like(g)
    return (a0 / k) * (g / length)


def learn_fd(problem: LearnProblem, cfg: LearnConfig, rng: np.random.Generator,
             progress: Callable[[int, float], None] | None = None) -> LearnResult:
    """Eq. 6 with the central-difference gradient (see the module docstring).

    Parameters
    ----------
    problem : LearnProblem
    cfg : LearnConfig
        Uses iterations, n_rollouts, perturbation, first_step, t_final, dt, a,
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
    return hill_climb(problem, cfg, rng, fd_gradient, progress=progress)


def hill_climb(problem: LearnProblem, cfg: LearnConfig, rng: np.random.Generator,
               gradient: Callable[[LearnProblem, LearnConfig, np.ndarray, np.ndarray], tuple[float, np.ndarray]],
               *, progress: Callable[[int, float], None] | None = None, learner: str = "fd",
               pose_cfg: LearnConfig | None = None, extra: dict | None = None) -> LearnResult:
    """The one learning-rate loop of eq. 6: Phi_{k+1} = Phi_k + a_k grad R, a_k = a0/k, a0 set
    by the first step's length (``cfg.first_step``), every step capped at ``cfg.step_cap``.

    ``gradient(problem, cfg, weights, poses) -> (R, grad R)`` estimates the gradient on the
    iteration's start poses, drawn from ``rng`` with ``pose_cfg`` (default ``cfg``: M =
    ``cfg.n_rollouts`` poses). Each iteration is charged M (2N + 1) roll-outs, the paper
    learner's cost. ``learner`` and ``extra`` label the result."""
    check_generator("rng", rng)
    w = np.array(problem.connection.params, float)
    n = w.size
    history = [w.copy()]
    returns = np.empty(cfg.iterations)
    a0 = float("nan")
    per_iteration = cfg.n_rollouts * (2 * n + 1)
    draw = cfg if pose_cfg is None else pose_cfg

    def fail(message: str, k: int) -> LearningError:
        partial = LearnResult(history[-1], returns[:k - 1].copy(), np.array(history), k * per_iteration,
                              a0, learner, {**(extra or {}), "error": message, "failed_iteration": k})
        return LearningError(message, partial)

    for k in range(1, cfg.iterations + 1):
        poses = problem.sample_poses(draw, rng)
        r0, g = gradient(problem, cfg, w, poses)
        msg = _nonfinite("return", k, np.array([r0]), w) or _nonfinite("gradient", k, g, w)
        if msg:
            raise fail(msg, k)
        if cfg.step_rule == "unit":
            assert cfg.a0 is not None  # LearnConfig requires a0 with step_rule="unit"
            step = unit_step(cfg.a0, k, g)
            a0 = cfg.a0
        else:
            if k == 1:
                g_norm = norm(g)
                if g_norm == 0.0:
                    raise fail(f"the first gradient is zero (weights {w.tolist()}): no reward depends "
                               "on them, so a0 cannot be set; start from weights that move the vehicle "
                               "forward", k)
                a0 = cfg.first_step / g_norm
            step = (a0 / k) * g
        length = norm(step)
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
    return LearnResult(w, returns, np.array(history), cfg.iterations * per_iteration, a0, learner, dict(extra or {}))


def exact_gradient(problem: LearnProblem, cfg: LearnConfig, params: np.ndarray,
                   poses: np.ndarray) -> tuple[float, np.ndarray]:
    """The sampled return at ``params`` on ``poses`` (M', 3) and its exact gradient (N,):
    :meth:`LearnProblem.return_and_gradient` (reverse mode through the roll-outs; the noisy
    problem has its own)."""
    return problem.return_and_gradient(cfg, params, poses)


def learn_exact(problem: LearnProblem, cfg: LearnConfig, rng: np.random.Generator,
                progress: Callable[[int, float], None] | None = None) -> LearnResult:
    """Eq. 6 with the exact gradient on M (2N + 1) start poses per iteration (see
    :mod:`learn.search` for the budget): the same loop, step rule and budget as "fd".

    Returns
    -------
    LearnResult
        ``learner == "exact"``, ``n_rollouts`` = the paper learner's budget,
        ``extra["poses_per_gradient"]`` = M (2N + 1).
    """
    m = cfg.n_rollouts * (2 * problem.n_weights + 1)
    return hill_climb(problem, cfg, rng, exact_gradient, progress=progress, learner="exact",
                      pose_cfg=cfg.replace(n_rollouts=m), extra={"poses_per_gradient": m})
