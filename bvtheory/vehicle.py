"""The vehicle: a stimulus, a controller (a connection F(s) or a policy) and the geometry (paper, Fig. 1)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ._validate import check_positive
from .connection import Connection
from .policy import Policy, as_policy, controller_from_dict
from .stimulus import Stimulus

#: Default sensor separation delta and wheelbase d (the paper gives neither).
#:
#: delta = 0.2 is a tenth of the stimuli's length scale 1/sqrt(eta) = 2, so the continuous model
#: (eq. 1), exact to O(delta^2), stays close to the two-sensor model the paper simulates.
#:
#: d = 0.05 (delta/d = 4) was chosen from the *ideal* controller, before any learning: the
#: paper's figures show vehicles reaching the source from the whole sampled square with headings
#: up to 90 degrees off the source direction, and the vehicle must turn fast enough for that.
#: With d = 0.2 (delta/d = 1) even F(s) = 3.5 - s brings only 73% of the paper's start poses to
#: its attractor (inverse-square; the rest start nearly tangential and drive off); d = 0.1 gives
#: 92%, d = 0.05 gives 99.5% (inverse-distance: 90%, 99.8%, 100%); ``bv.basins(..., n=400,
#: seed=0)``. delta/d = 4 is also far above 1/2, below which the heading at the source is
#: unstable (:func:`bvtheory.local_stability`), and the turning eigenvalue -(delta/d)|grad G|
#: stays well inside Euler's stability region at dt = 0.05 for the slopes the learner finds.
DEFAULT_DELTA = 0.2
DEFAULT_D = 0.05


@dataclass(frozen=True)
class Vehicle:
    """A two-sensor vehicle: stimulus, controller, sensor separation, wheelbase.

    Parameters
    ----------
    stimulus : Stimulus
    connection : Connection or Policy
        The controller. A :class:`~bvtheory.Connection` F(s) is Braitenberg's vehicle 3a: the same
        F drives both wheels, right sensor -> right wheel, left -> left. A
        :class:`~bvtheory.Policy` sets both wheel speeds from both readings (S_L, S_R) -> (v_L, v_R)
        (:func:`bvtheory.wiring`'s 2a, 2b, 3a, 3b, a network from ONNX, ...).
    delta : float
        Distance between the two sensors (length units of the stimulus), > 0.
    d : float
        Wheelbase (distance between the wheels), > 0.

    Examples
    --------
    >>> import bvtheory as bv
    >>> veh = bv.Vehicle(bv.inverse_square(), bv.linear(s0=4.0))
    >>> veh.delta, veh.d
    (0.2, 0.05)
    """

    stimulus: Stimulus
    connection: Connection | Policy
    delta: float = DEFAULT_DELTA
    d: float = DEFAULT_D

    def __post_init__(self) -> None:
        if not isinstance(self.stimulus, Stimulus):
            raise TypeError(f"`stimulus` must be a Stimulus, got {type(self.stimulus).__name__}")
        if not isinstance(self.connection, (Connection, Policy)):
            raise TypeError(f"`connection` must be a Connection F(s) or a Policy (S_L, S_R) -> (v_L, v_R), got "
                            f"{type(self.connection).__name__}")
        for name in ("delta", "d"):
            object.__setattr__(self, name, check_positive(name, getattr(self, name)))

    @property
    def params(self) -> np.ndarray:
        """The numeric parameter vector the compiled model takes: [delta, d, *F.params]."""
        return np.concatenate([[self.delta, self.d], self.connection.params])

    @property
    def controller(self) -> Connection | Policy:
        """The controller (the ``connection`` field): a Connection or a Policy."""
        return self.connection

    @property
    def policy(self) -> Policy:
        """The controller as a :class:`~bvtheory.Policy` (a connection F: its same-side wiring)."""
        return as_policy(self.connection)

    @property
    def F(self) -> Connection:
        """The connection F(s) of vehicle 3a; a vehicle driven by a policy has none (one-line
        TypeError naming the analyses that take a policy)."""
        if not isinstance(self.connection, Connection):
            raise TypeError(f"this vehicle is driven by a policy of both readings ({type(self.connection).__name__}), "
                            "not by a connection F(s): this analysis is of vehicle 3a's F; for a policy use "
                            "bv.attractor, bv.basins, bv.check or bv.simulate")
        return self.connection

    @property
    def has_connection(self) -> bool:
        """True for vehicle 3a (a connection F(s) drives both wheels), False for a policy."""
        return isinstance(self.connection, Connection)

    def with_connection(self, connection: Connection | Policy) -> Vehicle:
        return Vehicle(self.stimulus, connection, self.delta, self.d)

    def to_dict(self) -> dict:
        return {"stimulus": self.stimulus.to_dict(), "connection": self.connection.to_dict(),
                "delta": self.delta, "d": self.d}

    @classmethod
    def from_dict(cls, data: dict) -> Vehicle:
        if not isinstance(data, dict):
            raise ValueError("vehicle data must be a JSON object")
        missing = {"stimulus", "connection", "delta", "d"} - set(data)
        if missing:
            raise ValueError(f"vehicle data is missing field(s) {sorted(missing)}")
        return cls(Stimulus.from_dict(data["stimulus"]), controller_from_dict(data["connection"]),
                   data["delta"], data["d"])
