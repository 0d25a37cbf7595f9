"""The provers' argument checks (one wording for both forms) and the rest set they start from."""

from __future__ import annotations

import json
import math
from typing import Any

import numpy as np

from .._cache import BoundedCache
from ..vehicle import Vehicle

#: Most cells a pose-form proof may have: a base grid above it is refused, a refinement level that
#: would exceed it is not done (time: about 0.3 ms of CPU a cell; the frontier of leave at 8 x 8 x 8
#: on the wide ellipse would be 183,534 cells).
MAX_POSE_CELLS = 100_000


def validate_arguments(vehicle: Any, half_width: Any, heading_spread: Any, resolution: Any, t_max: Any, dt: Any,
                       model: Any, r_max: Any, max_growth: Any, refine: Any, left_factor: float) -> tuple:
    """The pose form's arguments (the (r, alpha) form checks its own: :mod:`bvtheory.proofs._radial`)."""
    if not isinstance(vehicle, Vehicle):
        raise TypeError(f"`vehicle` must be a Vehicle, got {type(vehicle).__name__}")
    if model != "two-sensor":
        raise ValueError(f"`model` must be 'two-sensor' (the Euler map of eqs. 2-3), got {model!r}; the "
                         "continuous model is a flow, see docs/proofs.md")

    def num(name: str, v: Any, lo: float = 0.0, hi: float = math.inf, closed: bool = False) -> float:
        if isinstance(v, bool) or not isinstance(v, (int, float, np.integer, np.floating)):
            raise TypeError(f"`{name}` must be a number, got {v!r}")
        v = float(v)
        if not math.isfinite(v) or not ((lo <= v if closed else lo < v) and v <= hi):
            raise ValueError(f"`{name}` must be a finite number in {'[' if closed else '('}{lo:g}, {hi:g}], got {v!r}")
        return v

    half_width = num("half_width", half_width)
    heading_spread = num("heading_spread", heading_spread, 0.0, math.pi, closed=True)
    dt = num("dt", dt)
    t_max = num("t_max", t_max)
    k_max = max(1, int(round(t_max / dt)))
    r_max = left_factor * half_width if r_max is None else num("r_max", r_max)
    if r_max < half_width * math.sqrt(2):
        raise ValueError(f"`r_max` = {r_max:g} must cover the start square's corners (>= sqrt(2) * half_width = "
                         f"{half_width * math.sqrt(2):.6g})")
    max_growth = num("max_growth", max_growth)
    res = validate_pose_resolution(resolution)
    try:
        refine = tuple(int(s) for s in refine)
    except TypeError:
        raise TypeError(f"`refine` must be a sequence of subdivisions like (2, 4), got {refine!r}") from None
    if any(s < 2 or s > 8 for s in refine) or list(refine) != sorted(set(refine)):
        raise ValueError(f"`refine` must be increasing subdivisions in 2..8, got {refine!r}")
    return half_width, heading_spread, dt, k_max, r_max, max_growth, res, refine


def validate_pose_resolution(resolution: Any) -> tuple[int, int, int]:
    """(nx, ny, nt) of the pose form from an int or a triple: n_x, n_y >= 4, n_theta >= 8 and at most
    :data:`MAX_POSE_CELLS` base cells (a larger grid is refused before any work, with its size)."""
    from .._resources import ResourceLimitError

    if isinstance(resolution, (int, np.integer)) and not isinstance(resolution, bool):
        resolution = (int(resolution),) * 3
    try:
        nx, ny, nt = (int(v) for v in resolution)
    except (TypeError, ValueError):
        raise TypeError(f"`resolution` must be an int or a triple (n_x, n_y, n_theta) for the pose form, "
                        f"got {resolution!r}") from None
    if not (4 <= nx and 4 <= ny and 8 <= nt):
        raise ValueError(f"`resolution` must have n_x, n_y >= 4 and n_theta >= 8 base cells for the pose form "
                         f"(and n_x n_y n_theta <= {MAX_POSE_CELLS}), got {resolution!r}")
    if nx * ny * nt > MAX_POSE_CELLS:
        raise ResourceLimitError(f"prove_basin: the pose grid {nx} x {ny} x {nt} has {nx * ny * nt} base cells, more "
                                 f"than the pose form's limit of {MAX_POSE_CELLS} cells (about 0.3 ms of CPU each, "
                                 f"before refinement); take a coarser base grid")
    return nx, ny, nt


#: The two-sensor rest sets of recent vehicles (keyed by the vehicle's full JSON form: the rest set
#: depends on every parameter value): the symbolic solve costs about 13 ms, half of a sampled basin.
_ATTRACTORS = BoundedCache(64)


def two_sensor_attractor(vehicle: Vehicle, att: Any = None) -> Any:
    """``att`` if it is a two-sensor Attractor (the caller's, computed once), else the vehicle's
    (cached per vehicle value)."""
    from .._attractor import Attractor, attractor

    if att is None:
        try:
            key = json.dumps(vehicle.to_dict(), sort_keys=True)
        except (TypeError, ValueError, AttributeError, NotImplementedError):
            return attractor(vehicle, "two-sensor")
        return _ATTRACTORS.get(key, lambda: attractor(vehicle, "two-sensor"))
    if not (isinstance(att, Attractor) and att.model == "two-sensor"):
        raise ValueError(f"`attractor` must be the 'two-sensor' Attractor of this vehicle "
                         f"(bvtheory.attractor(vehicle, 'two-sensor')), got {att!r}")
    return att
