r"""Where a policy's vehicle ends up: rest poses and circles about the source (relative equilibria).

For a radial stimulus the two-sensor model is invariant under rotations about the source, so
the motion reduces to (r, alpha): r the midpoint's distance from the source, alpha = theta -
atan2(-(y - y_s), -(x - x_s)) the heading error (0 = facing the source), the coordinates of
:mod:`bvtheory.proofs` (``_reduced_map``). Both readings are functions of (r, alpha) alone, so
any policy of the two readings gives

* the **reduced vector field** of the ODE (eqs. 2-3): with v, omega from the model at the pose
  (x_s + r, y_s, alpha + pi),

  .. math::  r' = -v\cos\alpha, \qquad \alpha' = \omega + \frac{v \sin\alpha}{r};

* the **reduced Euler map** (the paper's dt): one Euler step of the model from that pose,
  r' = |X|, alpha' = theta' - pi - atan2(Y, X) (the map the basin prover uses).

Their fixed points are of two kinds: **rest poses** (v = omega = 0: both wheels stopped) and
**circles** (v != 0: the vehicle drives round the source at constant r and alpha; in the ODE
alpha = +-pi/2 and omega = -v sin(alpha)/r, i.e. the turning rate that keeps it tangent). Each is
found numerically from a grid of seeds in (r, alpha) by Newton's method on the numbers the
generated model computes (:func:`bvtheory.model.model_of`: no second copy of the equations),
with the Jacobian of the field or the map (central differences), its eigenvalues and a kind:
``attracting`` (ODE: every real part < 0; map: every modulus < 1), ``repelling``, ``saddle`` or
``non-hyperbolic``. A rest pose's Euler multipliers are exactly 1 + dt lambda of its ODE
eigenvalues (the Euler step is the identity plus dt times the field, which vanishes there); a
circle's are not (docs/controllers.md derives both for Braitenberg's linear wirings).

For a non-radial stimulus there is no reduction; a policy whose zero set P(a, b) = 0 contains a
point on the diagonal a = b = s0 (a wiring of F with F(s0) = 0, for one) rests where both
sensors read s0, which the chord method of :mod:`bvtheory._attractor` finds; other zeros are
reported as not computed.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from .files import jsonable
from .vehicle import Vehicle

#: Seeds of the fixed-point search: radii (geometric from delta/8 to R_MAX_FACTOR x the radius
#: where S falls to 1% of its peak, at most R_MAX) and headings.
R_SEEDS, ALPHA_SEEDS = 100, 32
#: Radii searched: up to the radius where S falls to this fraction of its peak (at most R_MAX).
TAIL_FRACTION = 0.01
R_MAX = 100.0
#: Newton: iterations, accepted residual (in r units and radians per unit), merge distance.
NEWTON_ITERS, FIXED_TOL, MERGE_TOL = 40, 1e-11, 1e-6
#: After these many damped Newton steps the seeds are thinned to one per cell of THIN_CELL (in
#: log r and alpha): two fixed points closer than that may be reported as one.
THIN_AFTER, THIN_CELL = (6, 16), (3e-2, 1e-4)
#: Undamped Newton steps that polish each fixed point found.
POLISH_ITERS = 4
#: |v| below this is a rest pose (both wheels stopped), relative to the policy's speed scale.
REST_TOL = 1e-9
#: Central-difference step of the Jacobians.
JAC_STEP = 1e-6


@dataclass(frozen=True)
class FixedPoint:
    """One fixed point of the reduced (r, alpha) dynamics.

    Attributes
    ----------
    form : str
        ``"ode"`` (the reduced vector field) or ``"euler"`` (the reduced Euler map at ``dt``).
    r, alpha : float
        Distance from the source and heading error (0 = facing the source), alpha in (-pi, pi].
    speed, turn_rate : float
        v and omega there (0, 0 at a rest pose).
    rest : bool
        True for a rest pose (v = omega = 0), False for a circle about the source.
    jacobian : ndarray (2, 2)
        Of (r', alpha') w.r.t. (r, alpha): the field's (ode) or the map's (euler).
    eigenvalues : ndarray (2,) complex
    kind : str
        ``attracting``, ``repelling``, ``saddle`` or ``non-hyperbolic``.
    readings, wheels : (float, float)
        (S_L, S_R) and (v_L, v_R) there.
    """

    form: str
    r: float
    alpha: float
    speed: float
    turn_rate: float
    rest: bool
    jacobian: np.ndarray
    eigenvalues: np.ndarray
    kind: str
    readings: tuple[float, float]
    wheels: tuple[float, float]

    @property
    def period(self) -> float | None:
        """Time once round the source (circles of the ODE: 2 pi r / |v|), None at rest."""
        return None if self.rest else 2 * math.pi * self.r / abs(self.speed)

    def to_dict(self) -> dict:
        return {"form": self.form, "r": self.r, "alpha": self.alpha, "speed": self.speed, "turn_rate": self.turn_rate,
                "rest": self.rest, "kind": self.kind, "jacobian": jsonable(self.jacobian),
                "eigenvalues": [[float(z.real), float(z.imag)] for z in self.eigenvalues],
                "readings": list(self.readings), "wheels": list(self.wheels)}


def _wrap(a: np.ndarray) -> np.ndarray:
    return np.mod(np.asarray(a) + np.pi, 2 * np.pi) - np.pi


class _Reduced:
    """The reduced field and map of a vehicle on a radial stimulus, from its generated model."""

    def __init__(self, vehicle: Vehicle, dt: float):
        from .model import model_of

        self.vehicle, self.dt = vehicle, dt
        self.model = model_of(vehicle, "two-sensor")
        self.params = vehicle.params
        self.src = np.asarray(vehicle.stimulus.source, float)

    def poses(self, r: np.ndarray, alpha: np.ndarray) -> np.ndarray:
        return np.stack([self.src[0] + r, np.full_like(r, self.src[1]), alpha + np.pi], axis=-1)

    def rhs(self, r: np.ndarray, alpha: np.ndarray) -> np.ndarray:
        with np.errstate(all="ignore"):
            return self.model.numpy_rhs(self.poses(r, alpha), self.params)

    def field(self, z: np.ndarray) -> np.ndarray:
        r, a = z[..., 0], z[..., 1]
        f = self.rhs(r, a)
        theta = a + np.pi
        v = f[..., 0] * np.cos(theta) + f[..., 1] * np.sin(theta)
        return np.stack([-v * np.cos(a), f[..., 2] + v * np.sin(a) / r], axis=-1)

    def map(self, z: np.ndarray) -> np.ndarray:
        r, a = z[..., 0], z[..., 1]
        p = self.poses(r, a)
        q = p + self.dt * self.rhs(r, a)
        X, Y = q[..., 0] - self.src[0], q[..., 1] - self.src[1]
        return np.stack([np.hypot(X, Y), q[..., 2] - np.pi - np.arctan2(Y, X)], axis=-1)

    def residual(self, form: str, z: np.ndarray) -> np.ndarray:
        if form == "ode":
            return self.field(z)
        m = self.map(z)
        return np.stack([m[..., 0] - z[..., 0], _wrap(m[..., 1] - z[..., 1])], axis=-1)

    def jacobian(self, form: str, z: np.ndarray) -> np.ndarray:
        """Of the field (ode) or the map (euler), central differences, (..., 2, 2)."""
        fn = self.field if form == "ode" else self.map
        cols = []
        for j in range(2):
            e = np.zeros(2)
            e[j] = JAC_STEP
            d = fn(z + e) - fn(z - e)
            if form == "euler":
                d[..., 1] = _wrap(d[..., 1])
            cols.append(d / (2 * JAC_STEP))
        return np.stack(cols, axis=-1)


def _kind(form: str, ev: np.ndarray) -> str:
    x = ev.real if form == "ode" else np.abs(ev) - 1.0
    tol = 1e-9
    if np.any(np.abs(x) <= tol):
        return "non-hyperbolic"
    if np.all(x < 0):
        return "attracting"
    if np.all(x > 0):
        return "repelling"
    return "saddle"


def _solve(red: _Reduced, form: str, seeds: np.ndarray, r_max: float) -> list[np.ndarray]:
    z = seeds.copy()
    done = 0
    # most seeds run into the same few fixed points: after each stage keep one seed per cell (of
    # log r and alpha) and drop those that left the searched radii
    for iters, cell in zip(THIN_AFTER, THIN_CELL):
        z = _newton(red, form, z, r_max, iters - done, damped=True)
        done = iters
        z = z[np.all(np.isfinite(z), axis=-1) & (z[:, 0] <= 2 * r_max)]
        keys = np.column_stack([np.round(np.log(z[:, 0]) / cell), np.round(z[:, 1] / cell)])
        _, first = np.unique(keys, axis=0, return_index=True)
        z = z[np.sort(first)]
    z = _newton(red, form, z, r_max, NEWTON_ITERS - done, damped=True)
    g = red.residual(form, z)
    ok = np.all(np.isfinite(g), axis=-1) & (np.max(np.abs(g), axis=-1) < FIXED_TOL * np.maximum(1.0, z[..., 0])) \
        & (z[..., 0] <= r_max)
    found: list[np.ndarray] = []
    for p in z[ok]:
        if not any(abs(p[0] - q[0]) < MERGE_TOL * max(1.0, p[0]) and abs(_wrap(p[1] - q[1])) < MERGE_TOL
                   for q in found):
            found.append(p)
    if not found:
        return []
    polished = _newton(red, form, np.array(found), r_max, POLISH_ITERS, damped=False)
    keep = [q if np.max(np.abs(red.residual(form, q))) <= np.max(np.abs(red.residual(form, p))) else p
            for p, q in zip(found, polished)]
    return sorted(keep, key=lambda p: (p[0], p[1]))


def _newton(red: _Reduced, form: str, z: np.ndarray, r_max: float, iters: int, damped: bool) -> np.ndarray:
    for _ in range(iters):
        g = red.residual(form, z)
        J = red.jacobian(form, z) if form == "ode" else red.jacobian(form, z) - np.eye(2)
        with np.errstate(all="ignore"):
            det = J[..., 0, 0] * J[..., 1, 1] - J[..., 0, 1] * J[..., 1, 0]
            dr = (J[..., 1, 1] * g[..., 0] - J[..., 0, 1] * g[..., 1]) / det
            da = (J[..., 0, 0] * g[..., 1] - J[..., 1, 0] * g[..., 0]) / det
        step = np.stack([dr, da], axis=-1)
        step = np.where(np.isfinite(step), step, 0.0)
        # damped: at most a tenth of r and 0.3 rad per iteration
        scale = np.minimum(1.0, np.minimum(0.1 * np.abs(z[..., 0]) / np.maximum(np.abs(dr), 1e-300),
                                           0.3 / np.maximum(np.abs(da), 1e-300))) if damped else np.ones(len(z))
        z = z - scale[..., None] * step
        z[..., 1] = _wrap(z[..., 1])
        z[..., 0] = np.clip(z[..., 0], 1e-9, 10 * r_max)
    return z


def _search_radius(vehicle: Vehicle) -> float:
    S = vehicle.stimulus
    peak = S.peak
    rr = np.geomspace(1e-3, R_MAX, 400)
    vals = S.value(S.source[0] + rr, np.full_like(rr, S.source[1]))
    low = np.flatnonzero(vals < TAIL_FRACTION * peak)
    return float(rr[low[0]]) if low.size else R_MAX


def _readings_at(vehicle: Vehicle, pose: np.ndarray) -> tuple[float, float]:
    x, y, th = pose
    ep = np.array([-math.sin(th), math.cos(th)])
    xl, xr = np.array([x, y]) + vehicle.delta / 2 * ep, np.array([x, y]) - vehicle.delta / 2 * ep
    S = vehicle.stimulus
    return float(S.value(*xl)), float(S.value(*xr))


def _reason(fps: list[FixedPoint], r_max: float) -> str:
    eu = [f for f in fps if f.form == "euler"]
    if not eu:
        return (f"the reduced Euler map has no fixed point with r in (0, {r_max:.3g}]: the vehicle neither rests nor "
                "circles the source at a constant distance there")
    parts = []
    for f in eu:
        what = "rest pose" if f.rest else f"circle (v = {f.speed:.3g})"
        parts.append(f"{what} at r = {f.r:.6g}, alpha = {f.alpha:.4g} ({f.kind})")
    return "fixed points of the reduced Euler map: " + "; ".join(parts)


def fixed_points(vehicle: Vehicle, dt: float) -> tuple[list[FixedPoint], tuple[float, float]]:
    """Every fixed point of the reduced field and of the reduced Euler map at ``dt`` (module
    docstring) of a vehicle on a radial stimulus, and the radii searched."""
    red = _Reduced(vehicle, float(dt))
    r_max = _search_radius(vehicle)
    r_seeds = np.geomspace(vehicle.delta / 8, r_max, R_SEEDS)
    a_seeds = np.linspace(-np.pi, np.pi, ALPHA_SEEDS, endpoint=False)
    seeds = np.stack(np.meshgrid(r_seeds, a_seeds, indexing="ij"), axis=-1).reshape(-1, 2)
    scale = max(1.0, float(np.max(np.abs(red.rhs(seeds[:, 0], seeds[:, 1])[..., :2]), initial=0.0)))
    fps: list[FixedPoint] = []
    for form in ("ode", "euler"):
        for z in _solve(red, form, seeds, r_max):
            f = red.rhs(z[:1], z[1:])[0]
            theta = z[1] + np.pi
            v = float(f[0] * np.cos(theta) + f[1] * np.sin(theta))
            w = float(f[2])
            J = red.jacobian(form, z)
            ev = np.linalg.eigvals(J)
            sl, sr = _readings_at(vehicle, red.poses(z[:1], z[1:])[0])
            wheels = vehicle.policy([sl, sr])
            rest = abs(v) < REST_TOL * scale and abs(w) < REST_TOL * scale / vehicle.d
            fps.append(FixedPoint(form, float(z[0]), float(z[1]), v, w, rest, J, ev, _kind(form, ev), (sl, sr),
                                  (float(wheels[0]), float(wheels[1]))))
    return fps, (float(r_seeds[0]), r_max)


def describe(fps: list[FixedPoint], r_max: float) -> str:
    """The Euler fixed points in words (the attractor's reason)."""
    return _reason(fps, r_max)
