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
symbolic model (no equation is typed here). The step is translated into the vectorised kernel of
:mod:`bvtheory.simd`, as :func:`bvtheory.simulate`'s is (``BVTHEORY_SIMD=0``: a single CasADi
``mapaccum`` over the steps, ``map``-ped over the start poses), so with sigma = 0 the two agree
bit for bit on either path.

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
and pose j of a batch equals a single roll-out from pose j given increments ``xi[j]``.

Examples
--------
>>> import bvtheory as bv
>>> veh = bv.Vehicle(bv.inverse_square(), bv.linear(s0=3.0))
>>> traj = bv.simulate(veh, [3.0, 0.0, 3.0], t_final=1.0, noise=bv.SensorNoise(0.1), seed=0)
>>> traj.poses.shape, traj.method
((21, 3), 'euler-maruyama')
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from .expressions import to_casadi
from .integrate import (
    N_THREADS,
    PAPER_DT,
    Trajectory,
    _check_number,
    cached_kernel,
    check_poses,
    check_resources,
    check_time_grid,
    first_nonfinite,
    n_steps_for,
)
from .model import NOISE, STATE, Model, model_of
from .simd import simd_enabled
from .vehicle import Vehicle

#: Number of independent noise inputs: one per sensor (right, left), in the order of
#: :data:`bvtheory.model.NOISE`.
N_NOISE = len(NOISE)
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
        if isinstance(s, bool) or not isinstance(s, (int, float, np.floating, np.integer)):
            raise TypeError(f"`sigma` must be a number, got {s!r}")
        if not math.isfinite(s) or s < 0:
            raise ValueError(f"`sigma` must be a finite number >= 0, got {s!r}")
        if not isinstance(self.multiplicative, (bool, np.bool_)):
            raise TypeError(f"`multiplicative` must be True or False, got {self.multiplicative!r}")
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
        dt = _check_number("dt", dt)
        if dt <= 0:
            raise ValueError(f"`dt` must be > 0, got {dt}")
        return self.sigma / math.sqrt(dt)

    @classmethod
    def from_reading_std(cls, std: float, dt: float = PAPER_DT, multiplicative: bool = False) -> SensorNoise:
        """The intensity whose per-step reading error at step ``dt`` has std ``std``: std sqrt(dt)."""
        std = _check_number("std", std)
        dt = _check_number("dt", dt)
        if dt <= 0:
            raise ValueError(f"`dt` must be > 0, got {dt}")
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


# ------------------------------------------------------------------------ CasADi building blocks


@functools.lru_cache(maxsize=32)
def sde_coefficients(model: Model) -> Any:
    """CasADi Function ``fg(pose[3], p[n_p]) -> (f[3], g[3, 2])`` from a noisy model's
    :attr:`~bvtheory.model.Model.drift` and :attr:`~bvtheory.model.Model.diffusion`."""
    import casadi as ca

    if len(model.noise) != N_NOISE:
        raise ValueError(f"`model` must be a noisy model (model_of(..., noisy=True)), got {model.name!r}")
    z = ca.SX.sym("pose", 3)
    p = ca.SX.sym("p", len(model.params))
    mapping = {s: z[i] for i, s in enumerate(STATE)}
    mapping.update({s: p[i] for i, s in enumerate(model.params)})
    f = ca.vertcat(*(to_casadi(e, mapping) for e in model.drift))
    g = ca.vertcat(*(ca.horzcat(*(to_casadi(model.diffusion[i, j], mapping) for j in range(N_NOISE)))
                     for i in range(3)))
    return ca.Function("sde_fg", [z, p], [f, g], ["pose", "p"], ["f", "g"])


@functools.lru_cache(maxsize=32)
def sde_step_function(model: Model, dt: float, drift: Any = None) -> Any:
    """CasADi SX Function ``step(pose[3], p, xi[2]) -> pose + f dt + g xi sqrt(dt)``
    (one Euler-Maruyama step; ``xi`` standard normal). ``drift``: optional CasADi Function
    ``f(pose, p[:n])`` to use for f (the deterministic simulator's, so sigma = 0 is bit for bit
    ``bv.simulate``)."""
    import casadi as ca

    fg = sde_coefficients(model)
    z = ca.SX.sym("pose", 3)
    p = ca.SX.sym("p", fg.size1_in(1))
    xi = ca.SX.sym("xi", N_NOISE)
    f, g = fg(z, p)
    if drift is not None:
        f = drift(z, p[:drift.size1_in(1)])
    nxt = (z + dt * f) + math.sqrt(dt) * ca.mtimes(g, xi)
    return ca.Function("em_step", [z, p, xi], [nxt], ["pose", "p", "xi"], ["next"])


@functools.lru_cache(maxsize=32)
def sde_rollout_function(model: Model, dt: float, n_steps: int, n_poses: int, drift: Any = None) -> Any:
    """CasADi Function ``roll(poses0[3, m], p, xi[2, m*n]) -> poses[3, m*n]`` (pose-major:
    column ``j*n + k`` is pose j after k+1 steps, driven by ``xi[:, j*n + k]``)."""
    one = sde_step_function(model, dt, drift).mapaccum("em_roll", n_steps)
    if n_poses == 1:
        return one
    return one.map(n_poses, "thread", N_THREADS)


def _simd_em(vehicle: Vehicle, dt: float) -> Any:
    """The SIMD roll-out (:mod:`bvtheory.simd`) of the Euler-Maruyama step with the fast drift,
    one per structure and dt (cached with the other roll-outs), or None when it cannot be built."""
    from .fast import fast_rhs
    from .simd import simd_rollout

    def build() -> Any:
        model = model_of(vehicle, "two-sensor", noisy=True)
        return simd_rollout(sde_step_function(model, dt, fast_rhs(vehicle)))

    return cached_kernel(vehicle, ("simd", EM_METHOD, float(dt)), build)


def draw_increments(seed: int | np.random.Generator, n_poses: int, n_steps: int) -> np.ndarray:
    """Standard normal increments xi, shape (n_poses, n_steps, 2), from ``default_rng(seed)``."""
    if seed is None or isinstance(seed, bool):
        raise ValueError(f"`seed` must be an int or a numpy Generator, got {seed!r}")
    rng = np.random.default_rng(seed)
    return rng.standard_normal((n_poses, n_steps, N_NOISE))


# ------------------------------------------------------------------------ the entry point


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
    if on_nonfinite not in ("raise", "flag"):
        raise ValueError(f"`on_nonfinite` must be 'raise' or 'flag', got {on_nonfinite!r}")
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

    out = np.empty((m, n + 1, 3))
    out[:, 0] = p0
    if n > 0:
        params = np.concatenate([vehicle.params, noise.params])
        kernel = _simd_em(vehicle, dt) if simd_enabled() else None
        if kernel is not None:               # the default (bvtheory.simd), as bv.simulate's
            out = kernel(p0, params, n, inputs=xi)
        else:
            from .fast import fast_rhs  # the drift bv.simulate integrates (exact fast form)

            model = model_of(vehicle, "two-sensor", noisy=True)
            roll = sde_rollout_function(model, dt, n, m, fast_rhs(vehicle))
            res = np.asarray(roll(p0.T, params, xi.reshape(m * n, N_NOISE).T))
            out[:, 1:] = res.T.reshape(m, n, 3)
    first = first_nonfinite(out, p0, dt, raise_=on_nonfinite == "raise", what="noisy trajectory")
    t = dt * np.arange(n + 1)
    poses = out[0] if single else out
    return Trajectory(t, poses, "two-sensor", EM_METHOD, dt, vehicle, first[0] if single else first)
