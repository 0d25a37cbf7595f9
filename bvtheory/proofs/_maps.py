"""The prover's interval maps, compiled once per map structure.

:func:`interval_map` returns the interval form of a vehicle's Euler map
(:class:`bvtheory._basin_proof._IntervalMap`: the derived map and its equal interval form, each
with its Jacobian, as :mod:`bvtheory._ivnp` programs) for given parameter values. The programs
depend only on the map's structure (stimulus, connection structure: the parameters are program
inputs), so they are compiled once per :class:`~bvtheory._reduced.StepMap` and shared by every
vehicle of that structure (and so is the generated C of :mod:`bvtheory.proofs._cengine`).
"""

from __future__ import annotations

import threading
from typing import Any

import numpy as np

from .._basin_proof import _IntervalMap
from .._reduced import StepMap

_PROGRAMS: dict[int, tuple[StepMap, Any, Any, int]] = {}
_LOCK = threading.Lock()


def interval_map(fmap: StepMap, params: np.ndarray) -> _IntervalMap:
    """The interval map of ``fmap`` at ``params`` (programs compiled on first use of ``fmap``)."""
    with _LOCK:
        hit = _PROGRAMS.get(id(fmap))
        if hit is None:
            im = _IntervalMap(fmap, np.asarray(params, float))
            _PROGRAMS[id(fmap)] = (fmap, im.prog_f, im.prog_fj, im.n_forms)  # holds fmap: its id stays valid
            return im
    im = _IntervalMap.__new__(_IntervalMap)
    im.fmap, im.params = fmap, np.asarray(params, float)
    im.prog_f, im.prog_fj, im.n_forms, im.dim = hit[1], hit[2], hit[3], len(fmap.state)
    return im
