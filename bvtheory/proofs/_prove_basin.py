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
                refine: Any = None, coordinates: str = "auto", attractor: Any = None, decide: float | None = None,
                **kwargs: Any) -> BasinProof:
    """Prove which start poses reach the rest set and which leave: ``bv.prove_basin``.

    A radial stimulus is proved on the exact (r, alpha) map by the adaptive prover
    (:func:`bvtheory.proofs.prove_radial_basin`, docs/proofs.md: a coarse base grid refined
    where the answer can still change, the compiled interval engine); any other on the full pose
    (x, y, theta) with 3-D cells (this module's doc; docs/proofs.md, "The pose form").

    Parameters
    ----------
    vehicle : Vehicle
    half_width, heading_spread : float
        The start set whose fractions are reported: positions uniform in the square of this
        half-width about the source, headings within ``heading_spread`` of the source direction
        (as :func:`bvtheory.basins` samples).
    resolution : int or tuple of int, optional
        Base grid: (n_r, n_alpha) >= 1 cells each, within the cell budget, default
        :data:`bvtheory.proofs.DEFAULT_RESOLUTION` (16 x 16); the pose form
        (n_x, n_y, n_theta), n_x, n_y >= 4, n_theta >= 8, at most 100,000 cells, default
        :data:`DEFAULT_POSE_RESOLUTION` (16^3).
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
        In r-alpha the deepest refinement as subdivisions (powers of 2: (2, 4) is 2 levels below
        the base grid, () none); ``max_depth`` says the same directly. In the pose form the
        subdivisions of unresolved base cells, applied in turn, default (2, 4, 8): the first level
        for every unresolved base cell in the start set, the later ones for the frontier of reach
        and leave only (up to 100,000 cells).
    coordinates : {"auto", "r-alpha", "pose"}
        "r-alpha" needs a radial stimulus (ValueError otherwise); "pose" works for every stimulus
        (on a radial one it is a cross-check of the 2-D proof); "auto": r-alpha for a radial
        stimulus, pose otherwise.
    attractor : Attractor, optional
        ``bvtheory.attractor(vehicle, "two-sensor")`` if the caller has it already (not computed
        again).
    decide : float, optional
        r-alpha only: stop refining as soon as reach >= ``decide`` or 1 - leave < ``decide`` is
        proved (the question ``bv.check`` asks with 0.9). None (default): the full fractions,
        refined until at most ``tolerance`` of the start set is unresolved.
    **kwargs
        Of the (r, alpha) prover: ``tolerance`` (default 0.01), ``max_cells`` (cells pushed in
        all, default 40,000), ``max_depth`` (levels below the base grid, default 7), ``backend``
        ("auto": the compiled engine where a C compiler is available; "c"; "numpy").

    Returns
    -------
    BasinProof
        ``stats["stop"]`` says why the refinement stopped (settled, tolerance, budget, depth).
        In the pose form ``reach`` and ``leave`` are proved LOWER bounds of the start-set fractions
        (sums of lower bounds of the cells' measures) and ``unresolved`` = 1 - reach - leave.

    Notes
    -----
    Cost of the pose form (measured, ``python -m benchmarks.pose_proof``): 16^3 base cells refined
    once (``refine=(2,)``), about 9,000 cells, 4-5 s of CPU; 24^3, about 28,000 cells, 15 s; the
    default 16^3 with (2, 4, 8), 20,000-80,000 cells, 8-18 s; a rest-curve target adds about 10 s.
    At these resolutions it proves far less than the 2-D form (docs/proofs.md, "The pose form").

    Examples
    --------
    >>> import bvtheory as bv
    >>> veh = bv.Vehicle(bv.inverse_square(), bv.linear(s0=3.0))
    >>> pr = bv.prove_basin(veh, resolution=32, refine=())
    >>> round(pr.reach + pr.leave + pr.unresolved, 12)
    1.0
    >>> bv.prove_basin(veh, decide=0.9).reach >= 0.9
    True
    """
    from .._basins import LEFT_FACTOR

    if coordinates not in ("auto", "r-alpha", "pose"):
        raise ValueError(f"`coordinates` must be 'auto', 'r-alpha' or 'pose', got {coordinates!r}")
    if not isinstance(vehicle, Vehicle):
        raise TypeError(f"`vehicle` must be a Vehicle, got {type(vehicle).__name__}")
    if coordinates == "auto":
        coordinates = "r-alpha" if vehicle.stimulus.is_radial else "pose"
    if not vehicle.has_connection:
        vehicle = _policy_vehicle(vehicle, coordinates)
    if decide is not None:
        kwargs["decide"] = decide
    if coordinates == "r-alpha":
        return prove_radial_basin(vehicle, half_width=half_width, heading_spread=heading_spread, resolution=resolution,
                                  t_max=t_max, model=model, dt=dt, r_max=r_max, max_growth=max_growth, refine=refine,
                                  attractor=attractor, **kwargs)
    if kwargs:
        raise TypeError(f"{', '.join(f'`{k}`' for k in sorted(kwargs))}: not an argument of the pose form "
                        "(coordinates='pose'), only of the (r, alpha) proof of a radial stimulus")
    half_width, heading_spread, dt, k_max, r_max, max_growth, res, refine = validate_arguments(
        vehicle, half_width, heading_spread, DEFAULT_POSE_RESOLUTION if resolution is None else resolution, t_max,
        dt, model, r_max, max_growth, DEFAULT_POSE_REFINE if refine is None else refine, LEFT_FACTOR)
    vehicle.stimulus.check_region(r_max)
    return prove_pose_basin(vehicle, half_width=half_width, heading_spread=heading_spread, resolution=res,
                            k_max=k_max, dt=dt, r_max=r_max, max_growth=max_growth, refine=refine,
                            attractor=attractor)


def _policy_vehicle(vehicle: Vehicle, coordinates: str) -> Vehicle:
    """The vehicle a policy's proof runs on: itself, except a same-side wiring of a table or a
    network F, which is vehicle 3a with F (the same model term for term, so F's own enclosures
    serve: its expression is not evaluable); refused, in one line: the pose form, and a crossed
    wiring of a table or a network."""
    from ..policy import Wiring
    from ._connection_enclosures import encloses_itself

    pol = vehicle.connection
    if isinstance(pol, Wiring) and not pol.crossed and encloses_itself(pol.connection):
        return vehicle.with_connection(pol.connection)
    if coordinates != "r-alpha":
        raise ValueError("the basin proof of a policy of both readings runs on the (r, alpha) map of a radial "
                         "stimulus; the pose form (non-radial stimuli) proves connections F(s) only")
    if isinstance(pol, Wiring) and encloses_itself(pol.connection):
        raise ValueError(f"a crossed wiring of a {type(pol.connection).__name__} is not proved (its F has no "
                         "expression for the interval evaluator); a same-side wiring, an expression policy and a "
                         "network policy are")
    return vehicle
