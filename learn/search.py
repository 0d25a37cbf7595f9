r"""Learners without a gradient (CMA-ES, random local search) on the same return, budget, seeds
and criterion as the paper's.

Every learner here has the signature of the entries of :data:`learn.learners.LEARNERS`,
``learn(problem, cfg, rng, progress=None) -> LearnResult``, reads the same sampled return of
eq. 5 (:meth:`learn.problem.LearnProblem.returns`: mean over M start poses of the summed reward
along the Euler roll-out), draws all its start poses from the trial's ``rng`` with the paper's
sampler, and is judged afterwards by the same ``bv.check``. What differs is only how the
roll-outs are spent.

**The budget** is the paper learner's: B = iterations x M x (2N + 1) roll-outs
(:func:`learn.problem.rollout_budget`), N parameters, M = ``cfg.n_rollouts``.

* ``"exact"`` (:func:`learn.hill_climb.learn_exact`, in the one eq. 6 loop beside the paper's):
  eq. 6 (a_k = a0/k, a0 from the first step length, the same step cap) with the exact gradient
  of the sampled return (CasADi reverse mode through the roll-out,
  :func:`learn.returns.return_gradient_function`). One exact gradient needs no perturbed
  roll-outs, so with the same budget and the same number of iterations it averages over
  M (2N + 1) start poses instead of M: the same roll-outs buy a less noisy gradient. Its extra
  cost is the reverse sweep (a small multiple of the forward roll-out, reported as wall time).
* ``"cma"``: CMA-ES (the ``cma`` package, maximising the return) with population lambda (the
  package's default 4 + floor(3 ln N)); each generation evaluates the lambda candidates and the
  mean on ONE fresh set of M start poses (common random numbers, like the paper's differences),
  so a generation costs (lambda + 1) M roll-outs and it runs B // ((lambda + 1) M) generations.
  The result is the final mean (less noisy than the best sample). CMA's sampling draws from the
  trial's generator (option ``randn``), never from NumPy's global state (``seed=nan``).
* ``"random"``: greedy random local search, the baseline: each iteration evaluates the current
  parameters and 2N Gaussian perturbations of std :data:`RANDOM_SIGMA` on one fresh set of M
  poses (the cost of one paper gradient) and moves to the best perturbation if it beats the
  current point on those poses. Same iterations as the paper's learner, same budget.

Examples
--------
>>> import numpy as np, bvtheory as bv
>>> from learn.config import LearnConfig
>>> from learn.problem import LearnProblem, rollout_budget
>>> cfg = LearnConfig(t_final=2.0, n_rollouts=2, iterations=3)
>>> prob = LearnProblem(bv.Vehicle(bv.inverse_square(), bv.RBF(np.full(3, 0.5), s_max=4.0)), reward=3)
>>> rollout_budget(prob, cfg)
42
>>> res = learn_random(prob, cfg, np.random.default_rng(0))
>>> res.n_rollouts, res.weights.shape
(42, (3,))
"""


from __future__ import annotations

import math
from collections.abc import Callable
from typing import Any

import numpy as np

from bvtheory.sampling import check_generator

from .config import LearnConfig
from .problem import LearningError, LearnProblem, LearnResult, nonfinite_message, rollout_budget

#: Initial step size of CMA-ES in parameter space. The paper's initial RBF weights are drawn
#: from U(0, 1) (learn.config); a quarter of that range explores around the start without
#: jumping straight to speeds far outside what the initial networks produce.
CMA_SIGMA0 = 0.25
#: Std of the random-search perturbations (same reasoning as CMA_SIGMA0; random search has no
#: step-size adaptation, so this is its one tuning constant).
RANDOM_SIGMA = 0.1


def _finite(what: str, k: int, values: Any, params: np.ndarray) -> None:
    msg = nonfinite_message(what, k, np.asarray(values, float), params)
    if msg:
        raise LearningError(msg)


# ------------------------------------------------------------------------ CMA-ES


def learn_cma(problem: LearnProblem, cfg: LearnConfig, rng: np.random.Generator,
              progress: Callable[[int, float], None] | None = None) -> LearnResult:
    """CMA-ES on the sampled return with the paper learner's budget (module docstring).

    Returns
    -------
    LearnResult
        ``weights`` the final CMA mean, ``returns`` the mean's return per generation (on that
        generation's poses), ``history`` the means, ``extra`` the population size and sigma.
    """
    import cma

    check_generator("rng", rng)
    w0 = np.array(problem.connection.params, float)
    budget = rollout_budget(problem, cfg)

    def randn(*shape: int) -> np.ndarray:
        return rng.standard_normal(shape)

    # no stopping rule but the budget: the sampled return is noisy, so cma's flat-fitness and
    # tolerance tests would stop early for reasons that are not convergence
    es = cma.CMAEvolutionStrategy(w0, CMA_SIGMA0, {"seed": math.nan, "randn": randn, "verbose": -9,
                                                   "maxfevals": math.inf, "tolfun": 0.0, "tolx": 0.0,
                                                   "tolstagnation": 10**9, "tolflatfitness": 10**9,
                                                   "tolfunhist": 0.0})
    lam = int(es.popsize)
    generations = max(1, budget // ((lam + 1) * cfg.n_rollouts))
    history, returns = [w0.copy()], np.empty(generations)
    for k in range(1, generations + 1):
        X = np.array(es.ask(), float)                     # (lam, N)
        poses = problem.sample_poses(cfg, rng)
        W = np.column_stack([X.T, es.mean])
        R = problem.returns_at(cfg, W, poses)
        _finite("return", k, R, es.mean)
        es.tell(list(X), (-R[:lam]).tolist())             # cma minimises
        returns[k - 1] = R[lam]
        history.append(np.array(es.mean, float))
        if progress is not None:
            progress(k, float(R[lam]))
    w = np.array(es.mean, float)
    return LearnResult(w, returns, np.array(history), generations * (lam + 1) * cfg.n_rollouts,
                       float("nan"), "cma", {"popsize": lam, "generations": generations,
                                             "sigma_final": float(es.sigma)})


# ------------------------------------------------------------------------ random search


def learn_random(problem: LearnProblem, cfg: LearnConfig, rng: np.random.Generator,
                 progress: Callable[[int, float], None] | None = None) -> LearnResult:
    """Greedy random local search with the paper learner's budget (module docstring)."""
    check_generator("rng", rng)
    w = np.array(problem.connection.params, float)
    n = w.size
    history, returns = [w.copy()], np.empty(cfg.iterations)
    moves = 0
    for k in range(1, cfg.iterations + 1):
        poses = problem.sample_poses(cfg, rng)
        cand = w[:, None] + RANDOM_SIGMA * rng.standard_normal((n, 2 * n))
        R = problem.returns_at(cfg, np.column_stack([w, cand]), poses)
        _finite("return", k, R, w)
        j = int(np.argmax(R[1:]))
        if R[1 + j] > R[0]:
            w = cand[:, j].copy()
            moves += 1
        returns[k - 1] = R[0]
        history.append(w.copy())
        if progress is not None:
            progress(k, float(R[0]))
    return LearnResult(w, returns, np.array(history), rollout_budget(problem, cfg), float("nan"),
                       "random", {"accepted_moves": moves, "sigma": RANDOM_SIGMA})
