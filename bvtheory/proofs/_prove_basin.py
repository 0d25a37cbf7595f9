"""``bv.prove_basin``: the one entry point of the prover, dispatching to the (r, alpha) form
(:func:`~bvtheory.proofs.prove_radial_basin`) or the pose form
(:func:`~bvtheory.proofs.prove_pose_basin`)."""

from __future__ import annotations

from typing import Any

from ..integrate import PAPER_DT
from ..sampling import DEFAULT_HALF_WIDTH, HEADING_SPREAD
from ..vehicle import Vehicle
from ._arguments import validate_arguments
from ._images import DEFAULT_MAX_GROWTH, DEFAULT_T_MAX
from ._pose import DEFAULT_POSE_REFINE, DEFAULT_POSE_RESOLUTION, prove_pose_basin
from ._radial import prove_radial_basin
from ._result import BasinProof


def prove_basin(vehicle: Vehicle, *, half_width: float = DEFAULT_HALF_WIDTH, heading_spread: float = HEADING_SPREAD,
                resolution: Any = None, t_max: float = DEFAULT_T_MAX, model: str = "two-sensor",
                dt: float = PAPER_DT, r_max: float | None = None, max_growth: float = DEFAULT_MAX_GROWTH,
                refine: Any = None, coordinates: str = "auto", attractor: Any = None, **kwargs: Any) -> BasinProof:
    """Prove which start poses reach the rest set and which leave: ``bv.prove_basin``.

    A radial stimulus is proved on the exact (r, alpha) map
    (:func:`bvtheory.proofs.prove_radial_basin`, docs/proofs.md); any other on the full pose
    (x, y, theta) with 3-D cells (this module's doc; docs/proofs.md, "The pose form").

    Parameters
    ----------
    vehicle : Vehicle
    half_width, heading_spread : float
        The start set whose fractions are reported: positions uniform in the square of this
        half-width about the source, headings within ``heading_spread`` of the source direction
        (as :func:`bvtheory.basins` samples).
    resolution : int or tuple of int, optional
        Base grid: (n_r, n_alpha), default :data:`bvtheory.proofs.DEFAULT_RESOLUTION`
        (64 x 64); the pose form (n_x, n_y, n_theta), default :data:`DEFAULT_POSE_RESOLUTION`
        (16^3).
    t_max : float
        Longest time one graph edge spans: k_max = t_max / dt Euler steps.
    model : {"two-sensor"}
        The Euler map of eqs. 2-3 with step ``dt`` (the paper's dt = 0.05).
    r_max : float, optional
        Half-width R of the region (radius in r-alpha, half-width of the square about the source in
        the pose form); default ``bvtheory._basins.LEFT_FACTOR * half_width``.
    max_growth : float
        k stops growing before a cell's image exceeds this many of its widths.
    refine : sequence of int, optional
        Subdivisions of unresolved base cells, applied in turn: default (2, 4) in r-alpha; in the
        pose form (2, 4, 8), the first level for every unresolved base cell in the start set, the
        later ones for the frontier of reach and leave only (up to 100,000 cells).
    coordinates : {"auto", "r-alpha", "pose"}
        "r-alpha" needs a radial stimulus (ValueError otherwise); "pose" works for every stimulus
        (on a radial one it is a cross-check of the 2-D proof); "auto": r-alpha for a radial
        stimulus, pose otherwise.
    attractor : Attractor, optional
        ``bvtheory.attractor(vehicle, "two-sensor")`` if the caller has it already (not computed
        again).
    **kwargs
        Passed to the (r, alpha) prover.

    Returns
    -------
    BasinProof
        In the pose form ``reach`` and ``leave`` are proved LOWER bounds of the start-set fractions
        (sums of lower bounds of the cells' measures) and ``unresolved`` = 1 - reach - leave.

    Notes
    -----
    The cost of either form grows with the number of cells; ``python -m benchmarks.proof`` and
    ``python -m benchmarks.pose_proof`` measure it (benchmarks/proof.json, benchmarks/pose_proof.json,
    quoted in docs/proofs.md). At the default resolutions the pose form proves far less than the
    (r, alpha) form (docs/proofs.md, "The pose form").

    Examples
    --------
    >>> import bvtheory as bv
    >>> veh = bv.Vehicle(bv.inverse_square(), bv.linear(s0=3.0))
    >>> pr = bv.prove_basin(veh, resolution=32, refine=())
    >>> round(pr.reach + pr.leave + pr.unresolved, 12)
    1.0
    """
    from .._basins import LEFT_FACTOR

    if coordinates not in ("auto", "r-alpha", "pose"):
        raise ValueError(f"`coordinates` must be 'auto', 'r-alpha' or 'pose', got {coordinates!r}")
    if not isinstance(vehicle, Vehicle):
        raise TypeError(f"`vehicle` must be a Vehicle, got {type(vehicle).__name__}")
    if coordinates == "auto":
        coordinates = "r-alpha" if vehicle.stimulus.is_radial else "pose"
    if coordinates == "r-alpha":
        extra = {k: v for k, v in (("resolution", resolution), ("refine", refine)) if v is not None}
        return prove_radial_basin(vehicle, half_width=half_width, heading_spread=heading_spread, t_max=t_max,
                                  model=model, dt=dt, r_max=r_max, max_growth=max_growth, attractor=attractor,
                                  **extra, **kwargs)
    if kwargs:
        raise TypeError(f"the pose form takes no arguments {sorted(kwargs)}")
    half_width, heading_spread, dt, k_max, r_max, max_growth, res, refine = validate_arguments(
        vehicle, half_width, heading_spread, DEFAULT_POSE_RESOLUTION if resolution is None else resolution, t_max,
        dt, model, r_max, max_growth, DEFAULT_POSE_REFINE if refine is None else refine, LEFT_FACTOR, 3)
    vehicle.stimulus.check_region(r_max)
    return prove_pose_basin(vehicle, half_width=half_width, heading_spread=heading_spread, resolution=res,
                            k_max=k_max, dt=dt, r_max=r_max, max_growth=max_growth, refine=refine,
                            attractor=attractor)
