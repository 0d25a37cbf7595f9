"""Start poses as the paper samples them (section 2.2).

Positions are uniform in a square around the source; headings are uniform within +-pi/2 of
the direction from the position to the source. The paper writes that direction as
arctan(y0/x0) - pi, which is right only for x0 > 0; we use atan2(-(y0 - ys), -(x0 - xs)),
computed by :func:`bvtheory.elementary.atan2` (not ``np.arctan2``, whose result depends on the
CPU), so the same seed gives the same poses bit for bit on every machine.
"""

from __future__ import annotations

import numpy as np

from . import elementary
from ._validate import check_count, check_number, check_positive, shown
from ._validate import check_generator as check_generator

#: Half-width of the square of start positions (paper: "a square region around the origin",
#: size not given). 5 = 2.5 stimulus length scales 1/sqrt(eta): S falls to 0.55 (inverse-square)
#: and 1.4 (inverse-distance) of its peak 4 at the square's edge, so the vehicle starts where
#: the stimulus is weak but its gradient still steers.
DEFAULT_HALF_WIDTH = 5.0
#: Headings within +-HEADING_SPREAD of the source direction (paper: +-90 degrees).
HEADING_SPREAD = np.pi / 2


def source_direction(x: np.ndarray, y: np.ndarray, source: tuple[float, float] = (0.0, 0.0)) -> np.ndarray:
    """Heading (radians) from (x, y) towards ``source``: atan2(ys - y, xs - x), by
    :func:`bvtheory.elementary.atan2` (the same bits on every CPU)."""
    return elementary.atan2(source[1] - np.asarray(y, float), source[0] - np.asarray(x, float))


def sample_start_poses(rng: np.random.Generator | int | None, n: int, *,
                       half_width: float = DEFAULT_HALF_WIDTH,
                       source: tuple[float, float] = (0.0, 0.0),
                       spread: float = HEADING_SPREAD) -> np.ndarray:
    """``n`` start poses (x, y, theta), shape (n, 3), drawn with ``rng`` only.

    Parameters
    ----------
    rng : numpy.random.Generator or int seed
        The only source of randomness; the same seed gives the same poses.
    n : int
        Number of poses, >= 1.
    half_width : float
        Positions uniform in [xs - h, xs + h] x [ys - h, ys + h].
    spread : float
        Headings uniform in source direction +- spread.

    Examples
    --------
    >>> sample_start_poses(0, 2).shape
    (2, 3)
    """
    check_count("n", n)
    check_positive("half_width", half_width)
    if not 0 <= check_number("spread", spread) <= np.pi:
        raise ValueError(f"`spread` must be in [0, pi], got {shown(spread)}")
    if not isinstance(rng, np.random.Generator):
        rng = np.random.default_rng(rng)
    xy = rng.uniform(-half_width, half_width, size=(n, 2)) + np.asarray(source, float)
    theta = source_direction(xy[:, 0], xy[:, 1], source) + rng.uniform(-spread, spread, size=n)
    return np.column_stack([xy, theta])
