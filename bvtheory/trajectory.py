"""The result of a roll-out: :class:`Trajectory`, and the detection of non-finite states.

Shared by :func:`bvtheory.simulate` and the noisy roll-out (:mod:`bvtheory.noise`), which both
return it, so neither imports the other for it.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np

from ._repr import compact_repr
from ._validate import shown
from .files import jsonable
from .vehicle import Vehicle


class NonFiniteTrajectoryError(ArithmeticError):
    """A trajectory left the finite numbers; the message names the pose and the step."""


@dataclass(frozen=True, eq=False)
class Trajectory:
    """The result of :func:`bvtheory.simulate`.

    Attributes
    ----------
    t : ndarray, shape (n,)
        Times, ``t[0] = 0``.
    poses : ndarray, shape (n, 3) for one start pose or (m, n, 3) for m start poses
        (x, y, theta) at each time; theta is not wrapped.
    model, method : str
    dt : float
    nonfinite_step : ndarray of int, shape (m,) (or ())
        First step at which the pose was not finite, -1 where it stayed finite. Only non-negative
        entries are possible when ``simulate(..., on_nonfinite="flag")``.
    """

    t: np.ndarray
    poses: np.ndarray
    model: str
    method: str
    dt: float
    vehicle: Vehicle | None = field(default=None, repr=False)
    nonfinite_step: np.ndarray = field(default_factory=lambda: np.array(-1))

    __repr__ = compact_repr

    @property
    def batched(self) -> bool:
        return self.poses.ndim == 3

    @property
    def final(self) -> np.ndarray:
        """The last pose: (3,) or (m, 3)."""
        return self.poses[..., -1, :]

    def distance_to(self, point: tuple[float, float] = (0.0, 0.0)) -> np.ndarray:
        """Distance of the midpoint from ``point`` at every time: (n,) or (m, n)."""
        return np.hypot(self.poses[..., 0] - point[0], self.poses[..., 1] - point[1])

    def plot(self, ax: Any = None, **kwargs: Any) -> Any:
        """Draw with :func:`bvtheory.plot.plot_trajectories`; returns the axes."""
        from .plot import plot_trajectories

        return plot_trajectories(self, ax=ax, **kwargs)

    def to_dict(self) -> dict:
        """JSON-safe (:func:`bvtheory.files.jsonable`: poses past a non-finite step become None)."""
        return jsonable({"t": self.t, "poses": self.poses, "model": self.model,
                         "method": self.method, "dt": self.dt,
                         "nonfinite_step": np.asarray(self.nonfinite_step)})


def check_on_nonfinite(value: Any) -> str:
    """The ``on_nonfinite`` argument: "raise" or "flag"."""
    if value not in ("raise", "flag"):
        raise ValueError(f"`on_nonfinite` must be 'raise' or 'flag', got {shown(value)}")
    return str(value)


def first_nonfinite(out: np.ndarray, p0: np.ndarray, dt: float, *, raise_: bool,
                    what: str = "trajectory") -> np.ndarray:
    """First step at which each roll-out of ``out`` (m, n + 1, 3) left the finite numbers (-1:
    never); with ``raise_``, raise :class:`NonFiniteTrajectoryError` naming the first such start
    pose, the step, the time and the last finite pose instead."""
    m = out.shape[0]
    if np.isfinite(out).all():               # one pass in the usual case
        return np.full(m, -1)
    bad = ~np.all(np.isfinite(out), axis=2)
    first = np.where(bad.any(axis=1), bad.argmax(axis=1), -1)
    if raise_:
        j = int(np.flatnonzero(first >= 0)[0])
        k = int(first[j])
        raise NonFiniteTrajectoryError(
            f"the {what} from poses0[{j}] = {p0[j].tolist()} left the finite numbers at step "
            f"{k} (t = {k * dt:g}); last finite pose {out[j, k - 1].tolist()}")
    return first
