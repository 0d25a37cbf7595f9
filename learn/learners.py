"""The learners by name (:data:`LEARNERS`) and the connection every trial starts from.

Every learner has the signature ``learn(problem, cfg, rng, progress=None) -> LearnResult``
(:class:`learn.problem.Learner`): eq. 6 with central differences, the paper's ("fd"), and with the
exact gradient ("exact") in :mod:`learn.hill_climb`; CMA-ES ("cma") and random local search
("random") in :mod:`learn.search`; PPO ("ppo") in :mod:`learn.ppo`. To add one, write it with that
signature and add it to :data:`LEARNERS`; it evaluates parameter vectors with
``problem.returns_at(cfg, W, poses)`` (or ``problem.return_and_gradient``) and gets the roll-out
budget :func:`learn.problem.rollout_budget`.

>>> sorted(LEARNERS)
['cma', 'exact', 'fd', 'ppo', 'random']
"""

from __future__ import annotations

from typing import Any

import numpy as np

from bvtheory.connection import Connection
from bvtheory.rollout import shown

from .config import LearnConfig
from .hill_climb import learn_exact, learn_fd
from .ppo import learn_ppo
from .problem import Learner
from .search import learn_cma, learn_random

#: Learners by name: ``learn(problem, cfg, rng, progress=None) -> LearnResult``.
LEARNERS: dict[str, Learner] = {"fd": learn_fd, "exact": learn_exact, "cma": learn_cma, "random": learn_random,
                              "ppo": learn_ppo}


def get_learner(name: str) -> Learner:
    """A learner of :data:`LEARNERS` by name."""
    if name not in LEARNERS:
        raise ValueError(f"`learner` must be one of {sorted(LEARNERS)}, got {shown(name)}")
    return LEARNERS[name]


#: Connection families a trial can learn (``cfg.family``).
FAMILIES = ("rbf", "monotone")
#: Smallest initial coefficient of the monotone family (softplus^-1 of 0 is -inf).
MIN_INITIAL_COEFFICIENT = 1e-6


def initial_connection(cfg: LearnConfig, stimulus: Any, rng: np.random.Generator) -> Connection:
    """The trial's random initial F: the paper's RBF, or the monotone family started alike.

    RBF: weights U(init_low, init_high) on ``n_kernels`` centres equidistant on [0, S(source)].
    Monotone (:func:`bvtheory.monotone_for`: s* learned below the two-sensor rest limit, v = 0):
    from the SAME draws w, coefficients c = w * F_rbf(0) / F_w(0), where F_w is the monotone F
    with c = w, so that it starts with the same top speed F(0) as the paper's network of the same
    trial; u = softplus^-1(c).
    """
    from bvtheory.connection import RBF, monotone_for

    family = getattr(cfg, "family", "rbf")
    if family not in FAMILIES:
        raise ValueError(f"`family` must be one of {list(FAMILIES)}, got {shown(family)}")
    w0 = rng.uniform(cfg.init_low, cfg.init_high, cfg.n_kernels)
    rbf = RBF(w0, s_max=stimulus.peak, width=cfg.width)
    if family == "rbf":
        return rbf
    mono = monotone_for(stimulus, cfg.delta, cfg.n_kernels, width=cfg.width)
    top_w = float(mono.basis(0.0) @ w0)
    scale = float(rbf(0.0)) / top_w if top_w > 0 else 1.0
    c = np.maximum(w0 * scale, MIN_INITIAL_COEFFICIENT)
    u = np.log(np.expm1(c))
    return mono.with_params(np.concatenate([u, [0.0]]))

