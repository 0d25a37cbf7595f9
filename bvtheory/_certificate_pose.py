r"""An independent arb re-check of a pose target (:class:`bvtheory._pose_target.PoseTarget`).

Built from the model's symbolic right-hand side (:mod:`bvtheory.model`) with python-flint ball
arithmetic (:func:`bvtheory._certificate.compile_arb`), not from the prover's NumPy code.
"""

from __future__ import annotations

from typing import Any


def verify_pose_target(target: dict, vehicle_dict: dict, dt: float) -> list[str]:
    """Re-check a target dict (``PoseTarget.to_dict()``); returns failure reasons ([] = confirmed)."""
    raise NotImplementedError


def arb_contains(target: dict, vehicle_dict: dict, lo: Any, hi: Any) -> bool:
    """Whether the box [lo, hi] (3,) lies inside some piece's N, in arb."""
    raise NotImplementedError
