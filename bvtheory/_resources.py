"""Resource limits: work that cannot fit in memory or time is refused before it is attempted.

A roll-out allocates its trajectory array (and, with sensor noise, its increments) up front and
generates code whose size grows with the connection's parameters; :func:`check_sizes` estimates
both from the request and raises :class:`ResourceLimitError` with the size it would need, the limit
and how to change either (the limits are named constants, each overridable by an environment
variable). :func:`check_resources` is its form for one :func:`bvtheory.simulate` call.
"""

from __future__ import annotations

import math
import os
from typing import Any

from ._validate import shown

#: Largest trajectory array :func:`simulate` allocates, in bytes (24 per pose and step, 40 with
#: sensor noise, whose increments are drawn up front): 2 GiB, a tenth of the 23 GB machines this
#: project runs on, and 11 million vehicle-steps (8 poses to t = 70 000 at dt = 0.05). Larger
#: requests are refused before anything is allocated; ``BVTHEORY_MAX_BYTES`` raises the limit.
MAX_TRAJECTORY_BYTES = 2 * 2**30
#: Most parameters (RBF kernels, monotone terms) of a connection that :func:`simulate` generates
#: and compiles a roll-out for: code generation costs about 21 ms per kernel (measured: 2.6 s for
#: 100 kernels, 21 s for 1000, 71 s for 3000), so a million kernels would take hours before the
#: first step. ``BVTHEORY_MAX_KERNELS`` raises the limit.
MAX_KERNELS = 1000
#: Most work of one :func:`simulate` call, in vehicle-steps x (kernels + 1): 1e11 is about two
#: minutes on the SIMD path (81 M vehicle-steps/s with 10 kernels on 2 cores) and ten on the
#: CasADi path. ``BVTHEORY_MAX_WORK`` raises the limit.
MAX_WORK = 1e11
#: Bytes per pose and step of the trajectory array (x, y, theta as float64), and of the noise
#: increments (two sensors) drawn up front with sensor noise.
POSE_BYTES = 3 * 8
NOISE_BYTES = 2 * 8


class ResourceLimitError(ValueError):
    """A request that would not fit in memory or time, refused before it is attempted; the
    message gives the size it would need, the limit and how to change either."""


def _limit(name: str, default: float) -> float:
    """The resource limit ``default``, or the environment variable ``name`` when it is set."""
    text = os.environ.get(name)
    if text is None or not text.strip():
        return default
    try:
        value = float(text)
    except ValueError:
        value = math.nan
    if not value > 0:
        raise ValueError(f"`{name}` must be a positive number, got {shown(text)}")
    return value


def _size(n_bytes: float) -> str:
    """``n_bytes`` in human units (powers of 1024)."""
    for unit in ("B", "KiB", "MiB", "GiB", "TiB", "PiB"):
        if n_bytes < 1024 or unit == "PiB":
            return f"{n_bytes:.3g} {unit}"
        n_bytes /= 1024
    return f"{n_bytes:.3g} PiB"  # pragma: no cover


def check_resources(vehicle: Any, n_poses: int, n_steps: int, *, noisy: bool = False) -> None:
    """Refuse a roll-out that would not fit in memory or time, before anything is allocated.

    Parameters
    ----------
    vehicle : Vehicle
    n_poses, n_steps : int
        Start poses m and steps n of the roll-out: the trajectory array is (m, n + 1, 3).
    noisy : bool
        Sensor noise: its increments (m, n, 2) are drawn up front as well.

    Raises
    ------
    ResourceLimitError
        Naming the size the request would need, the limit (:data:`MAX_TRAJECTORY_BYTES`,
        :data:`MAX_KERNELS`, :data:`MAX_WORK`) and the environment variable that raises it.

    Examples
    --------
    >>> import bvtheory as bv
    >>> check_resources(bv.Vehicle(bv.inverse_square(), bv.linear(3.5)), 8, 600)   # fine
    >>> try:
    ...     check_resources(bv.Vehicle(bv.inverse_square(), bv.linear(3.5)), 8, 2 * 10**13)
    ... except ResourceLimitError as exc:
    ...     print(str(exc)[:80])
    simulate: 8 start poses x 2e+13 steps need a trajectory array of 3.41 PiB, more
    """
    kernels = int(vehicle.connection.n_params)
    steps = float(n_poses) * float(n_steps + 1)
    check_sizes("simulate", f"{n_poses} start poses x {n_steps:.3g} steps", kernels=kernels,
                array_bytes=steps * (POSE_BYTES + (NOISE_BYTES if noisy else 0)),
                vehicle_steps=float(n_poses) * float(n_steps),
                fix="shorten `t_final`, take a larger `dt` or fewer start poses")


def check_sizes(what: str, size: str, *, kernels: int = 0, array_bytes: float = 0.0,
                vehicle_steps: float = 0.0, fix: str, array: str = "a trajectory array",
                kernel_fix: str = "use fewer kernels") -> None:
    """Refuse work above the limits (:data:`MAX_KERNELS`, :data:`MAX_TRAJECTORY_BYTES`,
    :data:`MAX_WORK`, or their environment variables) with :class:`ResourceLimitError`.

    Parameters
    ----------
    what : str
        The operation, first in the message ("simulate").
    size : str
        The request in words ("8 start poses x 600 steps").
    kernels : int
        Parameters of the connection (its generated code grows with them).
    array_bytes : float
        Bytes the operation allocates at once (``array`` names what, in the message).
    vehicle_steps : float
        Poses times steps it integrates; the work is this times (kernels + 1).
    fix : str
        What to change, the end of the message.
    kernel_fix : str
        What to change when the connection has too many kernels.
    """
    max_kernels = _limit("BVTHEORY_MAX_KERNELS", MAX_KERNELS)
    if kernels > max_kernels:
        raise ResourceLimitError(
            f"{what}: the connection has {kernels} kernels (parameters); generating its roll-out "
            f"would take about {kernels * 0.021:.3g} s before the first step, more than the limit of "
            f"{max_kernels:g} kernels allows (BVTHEORY_MAX_KERNELS); {kernel_fix}")
    max_bytes = _limit("BVTHEORY_MAX_BYTES", MAX_TRAJECTORY_BYTES)
    if array_bytes > max_bytes:
        raise ResourceLimitError(
            f"{what}: {size} need {array} of {_size(array_bytes)}, more than the limit of "
            f"{_size(max_bytes)} (BVTHEORY_MAX_BYTES); {fix}")
    work = vehicle_steps * (kernels + 1)
    max_work = _limit("BVTHEORY_MAX_WORK", MAX_WORK)
    if work > max_work:
        raise ResourceLimitError(
            f"{what}: {size} x {kernels + 1} (kernels + 1) is {work:.3g} units of work, more than the "
            f"limit of {max_work:.3g} (BVTHEORY_MAX_WORK, about two minutes); {fix}")
