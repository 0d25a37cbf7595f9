"""learn: reinforcement learning of the connection F(s) of Braitenberg vehicle 3a.

Depends on :mod:`bvtheory`, never the other way round.

With Gymnasium installed, importing this package registers the environment id
``"bvtheory/Vehicle3a-v0"`` (:mod:`learn.envs`), so ``import learn`` or
``gymnasium.register_envs(learn)`` (Gymnasium 1.x's idiom for plugin packages) make
``gymnasium.make("bvtheory/Vehicle3a-v0")`` work; Gymnasium 0.26-0.29 also find it through the
package's entry point without any import.
"""

import importlib.util as _util

if _util.find_spec("gymnasium") is not None:   # Gymnasium is optional (the [gym] extra)
    from .envs import register_envs as _register_envs

    _register_envs()
