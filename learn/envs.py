"""Gymnasium registration of the vehicle 3a environments (the ids and the one function that registers them).

This module imports nothing of Gymnasium at import time, so it can be Gymnasium's plugin entry
point (``[project.entry-points."gymnasium.envs"]`` in ``pyproject.toml``: ``bvtheory =
"learn.envs:register_envs"``) without an import cycle. How an id becomes known to
``gymnasium.make``:

* Gymnasium 0.26-0.29 read that entry point on ``import gymnasium``: after ``pip install``,
  ``gymnasium.make("bvtheory/Vehicle3a-v0")`` works with no import of ours.
* Gymnasium 1.x dropped plugin entry points. There importing the package registers the id:
  ``import learn``, ``import learn.envs``, ``import learn.gym_env`` (each runs
  :func:`register_envs` once, when Gymnasium is installed), so Gymnasium 1.x's idiom for plugin
  packages, ``import learn; gymnasium.register_envs(learn)``, works; so does the id that names
  the module itself, ``gymnasium.make("learn.gym_env:bvtheory/Vehicle3a-v0")``.

Examples
--------
>>> ENV_ID
'bvtheory/Vehicle3a-v0'
"""

from __future__ import annotations

#: The single-vehicle environment (:class:`learn.gym_env.Vehicle3aEnv`).
ENV_ID = "bvtheory/Vehicle3a-v0"
#: Where Gymnasium finds its class (imported only when an environment is made).
ENTRY_POINT = "learn.gym_env:Vehicle3aEnv"


def register_envs() -> None:
    """Register :data:`ENV_ID` with Gymnasium (idempotent: a second call changes nothing)."""
    # from the registration module: as a plugin this runs while `gymnasium` itself is still importing
    from gymnasium.envs.registration import register, registry

    if ENV_ID not in registry:
        register(id=ENV_ID, entry_point=ENTRY_POINT)
