"""The provers' argument checks (one wording for both forms) and the rest set they start from."""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from ..vehicle import Vehicle


def validate_arguments(vehicle: Any, half_width: Any, heading_spread: Any, resolution: Any, t_max: Any, dt: Any,
              model: Any, r_max: Any, max_growth: Any, refine: Any, left_factor: float, dim: int = 2) -> tuple:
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
    res: tuple[int, ...]
    if dim == 3:
        res = validate_pose_resolution(resolution)
    else:
        res = validate_resolution(resolution)
    try:
        refine = tuple(int(s) for s in refine)
    except TypeError:
        raise TypeError(f"`refine` must be a sequence of subdivisions like (2, 4), got {refine!r}") from None
    if any(s < 2 or s > 8 for s in refine) or list(refine) != sorted(set(refine)):
        raise ValueError(f"`refine` must be increasing subdivisions in 2..8, got {refine!r}")
    return half_width, heading_spread, dt, k_max, r_max, max_growth, res, refine


def validate_pose_resolution(resolution: Any) -> tuple[int, int, int]:
    """(nx, ny, nt) of the pose form from an int or a triple; 4 <= nx, ny <= 512, 8 <= nt <= 512."""
    if isinstance(resolution, (int, np.integer)) and not isinstance(resolution, bool):
        resolution = (int(resolution),) * 3
    try:
        nx, ny, nt = (int(v) for v in resolution)
    except (TypeError, ValueError):
        raise TypeError(f"`resolution` must be an int or a triple (n_x, n_y, n_theta) for the pose form, "
                        f"got {resolution!r}") from None
    if not (4 <= nx <= 512 and 4 <= ny <= 512 and 8 <= nt <= 512):
        raise ValueError(f"`resolution` must have 4 <= n_x, n_y <= 512 and 8 <= n_theta <= 512 for the pose form, "
                         f"got {resolution!r}")
    return nx, ny, nt


def validate_resolution(resolution: Any) -> tuple[int, int]:
    if isinstance(resolution, (int, np.integer)) and not isinstance(resolution, bool):
        resolution = (int(resolution), int(resolution))
    try:
        nr, na = (int(v) for v in resolution)
    except (TypeError, ValueError):
        raise TypeError(f"`resolution` must be an int or a pair (n_r, n_alpha), got {resolution!r}") from None
    if nr < 4 or na < 8 or nr > 4096 or na > 4096:
        raise ValueError(f"`resolution` must have 4 <= n_r <= 4096 and 8 <= n_alpha <= 4096, got {resolution!r}")
    return nr, na

def two_sensor_attractor(vehicle: Vehicle, att: Any = None) -> Any:
    """``att`` if it is a two-sensor Attractor (the caller's, computed once), else the vehicle's."""
    from .._attractor import Attractor, attractor

    if att is None:
        return attractor(vehicle, "two-sensor")
    if not (isinstance(att, Attractor) and att.model == "two-sensor"):
        raise ValueError(f"`attractor` must be the 'two-sensor' Attractor of this vehicle "
                         f"(bvtheory.attractor(vehicle, 'two-sensor')), got {att!r}")
    return att
