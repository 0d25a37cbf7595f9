r"""Noisy sensors: the two-sensor model as a stochastic differential equation (Euler-Maruyama).

The paper leaves noisy sensors to future work. Here each sensor reading is perturbed by
Gaussian white noise, additively or multiplicatively,

.. math::

    s_{r,l} \to s_{r,l} + \sigma\, \eta_{r,l}(t) \quad\text{or}\quad
    s_{r,l} \to s_{r,l}\,(1 + \sigma\, \eta_{r,l}(t)),

with independent standard white noises eta (E eta(t) eta(t') = delta(t - t')). The symbolic
model :func:`bvtheory.model.two_sensor` with ``noisy=True`` carries the noise inputs
n = (n_r, n_l) and the intensities (sigma_a, sigma_m); white noise only makes sense to first
order in n, so the vehicle becomes the Itô SDE

.. math::

    dX = f(X)\, dt + g(X)\, dW, \qquad f = \mathrm{rhs}|_{n=0}\ (\text{Model.drift}), \quad
    g = \partial\,\mathrm{rhs}/\partial n|_{n=0}\ (\text{Model.diffusion}, 3\times 2),

integrated with Euler-Maruyama, :math:`X_{k+1} = X_k + f(X_k)\,\Delta t + g(X_k)\,\xi_k
\sqrt{\Delta t}`, :math:`\xi_k \sim N(0, I_2)`. Both f and g are generated from the one
symbolic model (no equation is typed here); the step is :func:`bvtheory.steps.em_step` (the one
Euler-Maruyama step of the package, also under the learner's noisy return) and it is rolled out
by :mod:`bvtheory.rollout` on the same backend as :func:`bvtheory.simulate`'s, so with sigma = 0
the two agree bit for bit on either backend.

**Meaning of sigma.** sigma is the intensity of white noise: its units are reading units times
sqrt(time). Over one Euler step the reading noise enters as n_k = xi_k / sqrt(dt), so to first
order sigma is equivalent to an independent per-step reading error of standard deviation
sigma / sqrt(dt) (at the paper's dt = 0.05, 4.47 sigma); :meth:`SensorNoise.reading_std` and
:meth:`SensorNoise.from_reading_std` convert. Defining sigma as an intensity, not a per-step
std, makes the process (and every result) converge as dt -> 0 instead of depending on dt.

**Itô, not Stratonovich.** For physical noise with a short correlation time, Wong-Zakai says the
limit is the Stratonovich SDE, which differs by the drift 1/2 sum_j (g_j . grad) g_j. Here g
depends on the pose only through F'(s) and s (the sensor positions), so the correction is
O(sigma^2); we integrate the Itô form, as the brief asks.

**Randomness.** Every increment is drawn up front from ``np.random.default_rng(seed)`` as an
array of shape (m, n, 2) (pose, step, sensor), so the same seed gives bit-identical results,
and pose j of a batch equals a single roll-out from pose j given increments ``xi[j]``. The
increments are drawn pose after pose, so consecutive chunks of a batch simulated with one
Generator get exactly the whole batch's increments (:func:`bvtheory.basins` relies on it).

Examples
--------
>>> import bvtheory as bv
>>> veh = bv.Vehicle(bv.inverse_square(), bv.linear(s0=3.0))
>>> traj = bv.simulate(veh, [3.0, 0.0, 3.0], t_final=1.0, noise=bv.SensorNoise(0.1), seed=0)
>>> traj.poses.shape, traj.method
((21, 3), 'euler-maruyama')
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from ._resources import check_resources
from ._validate import check_number, check_poses, check_positive, check_time_grid, n_steps_for, shown
from .rollout import trajectories
from .steps import N_NOISE as N_NOISE
from .steps import PAPER_DT, em_step
from .steps import sde_coefficients as sde_coefficients
from .trajectory import Trajectory, check_on_nonfinite, first_nonfinite
from .vehicle import Vehicle

#: The method name a noisy :class:`~bvtheory.integrate.Trajectory` reports.
EM_METHOD = "euler-maruyama"


@dataclass(frozen=True)
class SensorNoise:
    """Gaussian white noise on both sensor readings (see the module docstring for units).

    Parameters
    ----------
    sigma : float
        Noise intensity, >= 0 (reading units x sqrt(time); additive) or relative intensity
        (1/sqrt(time); multiplicative). 0 gives the deterministic vehicle.
    multiplicative : bool
        False: reading s + sigma eta. True: s (1 + sigma eta), noise proportional to the reading.

    Examples
    --------
    >>> n = SensorNoise(0.1)
    >>> n.params.tolist(), round(n.reading_std(0.05), 4)
    ([0.1, 0.0], 0.4472)
    >>> SensorNoise.from_dict(n.to_dict()) == n
    True
    """

    sigma: float
    multiplicative: bool = False

    def __post_init__(self) -> None:
        s = self.sigma
        try:
            check_number("sigma", s)
        except ValueError:
            raise ValueError(f"`sigma` must be a finite number >= 0, got {shown(s)}") from None
        if s < 0:
            raise ValueError(f"`sigma` must be a finite number >= 0, got {shown(s)}")
        if not isinstance(self.multiplicative, (bool, np.bool_)):
            raise TypeError(f"`multiplicative` must be True or False, got {shown(self.multiplicative)}")
        object.__setattr__(self, "sigma", float(s))
        object.__setattr__(self, "multiplicative", bool(self.multiplicative))

    @property
    def sigma_a(self) -> float:
        """Additive intensity (the model's ``sigma_a``)."""
        return 0.0 if self.multiplicative else self.sigma

    @property
    def sigma_m(self) -> float:
        """Multiplicative intensity (the model's ``sigma_m``)."""
        return self.sigma if self.multiplicative else 0.0

    @property
    def params(self) -> np.ndarray:
        """(sigma_a, sigma_m): the values of the noisy model's last two parameters, shape (2,)."""
        return np.array([self.sigma_a, self.sigma_m])

    def reading_std(self, dt: float) -> float:
        """Per-step reading error std equivalent to this intensity to first order: sigma/sqrt(dt)."""
        return self.sigma / math.sqrt(check_positive("dt", dt))

    @classmethod
    def from_reading_std(cls, std: float, dt: float = PAPER_DT, multiplicative: bool = False) -> SensorNoise:
        """The intensity whose per-step reading error at step ``dt`` has std ``std``: std sqrt(dt)."""
        std = check_number("std", std)
        dt = check_positive("dt", dt)
        if std < 0:
            raise ValueError(f"`std` must be >= 0, got {std}")
        return cls(std * math.sqrt(dt), multiplicative)

    def to_dict(self) -> dict:
        return {"type": "sensor-noise", "sigma": self.sigma, "multiplicative": self.multiplicative}

    @classmethod
    def from_dict(cls, data: Any) -> SensorNoise:
        if not isinstance(data, dict) or data.get("type") != "sensor-noise":
            raise ValueError("sensor noise data must be a JSON object with 'type': 'sensor-noise'")
        unknown = set(data) - {"type", "sigma", "multiplicative"}
        if unknown:
            raise ValueError(f"sensor noise data has unknown field(s) {sorted(unknown)}")
        if "sigma" not in data:
            raise ValueError("sensor noise data is missing field 'sigma'")
        return cls(data["sigma"], data.get("multiplicative", False))


# ------------------------------------------------------------------------ the entry point


def draw_increments(seed: int | np.random.Generator, n_poses: int, n_steps: int) -> np.ndarray:
    """Standard normal increments xi, shape (n_poses, n_steps, 2), from ``default_rng(seed)``."""
    if seed is None or isinstance(seed, bool):
        raise ValueError(f"`seed` must be an int or a numpy Generator, got {shown(seed)}")
    rng = np.random.default_rng(seed)
    return rng.standard_normal((n_poses, n_steps, N_NOISE))


def simulate_noisy(vehicle: Vehicle, poses0: Any, t_final: float, noise: SensorNoise, *,
                   seed: int | np.random.Generator | None = None, dt: float = PAPER_DT,
                   increments: np.ndarray | None = None, on_nonfinite: str = "raise") -> Trajectory:
    """Euler-Maruyama roll-outs of the two-sensor model with noisy sensors.

    Usually reached through ``bv.simulate(vehicle, poses0, t_final, noise=..., seed=...)``.

    Parameters
    ----------
    vehicle : Vehicle
    poses0 : array_like, shape (3,) or (m, 3)
    t_final : float
        A whole multiple of ``dt``.
    noise : SensorNoise
    seed : int or numpy.random.Generator
        Source of the increments (required unless ``increments`` is given).
    dt : float
        Step, the paper's 0.05 by default.
    increments : ndarray, shape (m, n, 2), optional
        Explicit standard normal increments (pose, step, sensor) instead of drawing them.
    on_nonfinite : {"raise", "flag"}
        As in :func:`bvtheory.simulate`.

    Returns
    -------
    Trajectory
        ``method == "euler-maruyama"``, ``poses`` (n + 1, 3) or (m, n + 1, 3).

    Examples
    --------
    >>> import bvtheory as bv
    >>> veh = bv.Vehicle(bv.inverse_square(), bv.linear(s0=3.0))
    >>> a = simulate_noisy(veh, [[3, 0, 3], [0, 3, -1.6]], 2.0, SensorNoise(0.2), seed=1)
    >>> b = simulate_noisy(veh, [[3, 0, 3], [0, 3, -1.6]], 2.0, SensorNoise(0.2), seed=1)
    >>> bool((a.poses == b.poses).all())
    True
    """
    if not isinstance(vehicle, Vehicle):
        raise TypeError(f"`vehicle` must be a Vehicle, got {type(vehicle).__name__}")
    if not isinstance(noise, SensorNoise):
        raise TypeError(f"`noise` must be a SensorNoise, got {type(noise).__name__}")
    check_on_nonfinite(on_nonfinite)
    t_final, dt = check_time_grid(t_final, dt)
    p0, single = check_poses(poses0)
    n = n_steps_for(t_final, dt)
    m = p0.shape[0]
    check_resources(vehicle, m, n, noisy=True)
    if increments is None:
        if seed is None:
            raise ValueError("`seed` must be given with `noise` (an int or a numpy Generator), so that the "
                             "run can be reproduced")
        xi = draw_increments(seed, m, n)
    else:
        xi = np.asarray(increments, dtype=float)
        if xi.shape != (m, n, N_NOISE):
            raise ValueError(f"`increments` must have shape {(m, n, N_NOISE)} (poses, steps, sensors), "
                             f"got {xi.shape}")

    out = trajectories(em_step(vehicle, dt), p0, np.concatenate([vehicle.params, noise.params]), n, inputs=xi)
    first = first_nonfinite(out, p0, dt, raise_=on_nonfinite == "raise", what="noisy trajectory")
    t = dt * np.arange(n + 1)
    poses = out[0] if single else out
    return Trajectory(t, poses, "two-sensor", EM_METHOD, dt, vehicle, first[0] if single else first)
