"""``bv.simulate``: the vehicle integrated from one or many start poses (paper, section 2.1).

Methods (:data:`METHODS`): ``"euler"`` (the paper's integrator, dt = 0.05) and ``"rk4"``, fixed
steps from :mod:`bvtheory.steps`; ``"cvodes"``, SUNDIALS CVODES (adaptive BDF) reporting at
multiples of ``dt``. Either model (two-sensor, eqs. 2-3; continuous, eq. 1) is generated from
the one symbolic :class:`~bvtheory.model.Model`, so there is no second copy of the equations.

What the paper simulates -- the two-sensor model with a fixed step -- is the fast path: the
step of :func:`bvtheory.steps.fast_step` (an exact rewriting of the same model) rolled out by
:mod:`bvtheory.rollout`, which chooses the backend (SIMD kernels where available, else compiled
CasADi chunks), pads the batch to whole blocks (a batch equals its poses simulated one by one,
bit for bit) and runs it in threads. The continuous model and CVODES run in CasADi's virtual
machine (:func:`bvtheory.rollout.casadi_rollout`). With ``noise`` the two-sensor model is
integrated as an Itô SDE by :func:`bvtheory.noise.simulate_noisy`.

This module validates the arguments, picks the path and wraps the result in a
:class:`~bvtheory.trajectory.Trajectory`; it builds nothing itself.
"""

from __future__ import annotations

import contextlib
import io
import warnings
from typing import Any

import numpy as np

from ._resources import MAX_KERNELS as MAX_KERNELS
from ._resources import MAX_TRAJECTORY_BYTES as MAX_TRAJECTORY_BYTES
from ._resources import MAX_WORK as MAX_WORK
from ._resources import ResourceLimitError as ResourceLimitError
from ._resources import check_resources
from ._resources import check_sizes as check_sizes
from ._validate import STEP_RTOL as STEP_RTOL
from ._validate import check_choice, check_poses, check_positive, check_time_grid, n_steps_for, shown
from ._validate import check_number as _check_number  # noqa: F401  (bvtheory.intervals imports it)
from .model import MODELS, model_of
from .noise import simulate_noisy
from .rollout import CHUNK as CHUNK
from .rollout import CVODES_ATOL, CVODES_RTOL, casadi_rollout, trajectories
from .rollout import JIT_MIN_STEPS as JIT_MIN_STEPS
from .steps import FIXED_STEP, PAPER_DT, fast_step
from .steps import casadi_rhs as casadi_rhs
from .trajectory import NonFiniteTrajectoryError as NonFiniteTrajectoryError
from .trajectory import Trajectory, check_on_nonfinite, first_nonfinite
from .vehicle import Vehicle


class IntegrationError(ArithmeticError):
    """The integrator (CVODES) failed; the message names the method, the cause and what to try."""


#: Every method :func:`simulate` accepts.
METHODS = (*FIXED_STEP, "cvodes")

def uses_fast_path(model: str, method: str) -> bool:
    """True when :func:`simulate` takes the fast path for this model and method."""
    return model == "two-sensor" and method in FIXED_STEP


def fast_rollout(vehicle: Vehicle, poses0: np.ndarray, n_steps: int, method: str = "euler",
                 dt: float = PAPER_DT) -> np.ndarray:
    """The fast path: the trajectories (m, n_steps + 1, 3) from validated poses0 (m, 3), start
    poses included (the step of :func:`bvtheory.steps.fast_step` through the roll-out layer)."""
    return trajectories(fast_step(vehicle, method, dt), poses0, vehicle.params, n_steps)


def _outside_domain(vehicle: Vehicle, out: np.ndarray) -> str:
    """The readings a vehicle whose F has a domain (a table) met outside it: why its roll-out
    went NaN (F does not extrapolate)."""
    import sympy as sp

    from .model import DELTA, STATE, sensor_positions
    from .stimulus import X, Y

    lo, hi = vehicle.connection.domain  # type: ignore[misc]
    xr, xl = sensor_positions()
    S = vehicle.stimulus.expr
    readings = sp.lambdify((*STATE, DELTA), [S.xreplace({X: q[0], Y: q[1]}) for q in (xr, xl)], "numpy")
    finite = out[np.all(np.isfinite(out), axis=2)]
    with np.errstate(all="ignore"):
        sr, sl = (np.asarray(v, float) for v in readings(finite[:, 0], finite[:, 1], finite[:, 2], vehicle.delta))
    met = np.concatenate([np.ravel(sr), np.ravel(sl)])
    return (f"F is defined on readings [{lo:.6g}, {hi:.6g}] only and does not extrapolate; the vehicle met readings "
            f"[{np.nanmin(met):.6g}, {np.nanmax(met):.6g}] (S(source) = {vehicle.stimulus.peak:.6g}): extend the "
            "table to cover them")


def _casadi_cause(text: str) -> str:
    """The first line of what CasADi printed worth repeating (a WARNING(...) or a CV_... code)."""
    for line in text.splitlines():
        if "WARNING(" in line:
            inner = line.split("WARNING(", 1)[1].rsplit(")", 1)[0].strip().strip('"')
            return inner.removeprefix("Exception raised: ").strip()
    for line in text.splitlines():
        if "CV_" in line or "CVode" in line:
            return line.strip()
    return text.strip().splitlines()[0] if text.strip() else ""


@contextlib.contextmanager
def _quiet_casadi(method: str) -> Any:
    """Capture what CasADi prints while the integrator runs (it prints through Python's streams).

    A failure becomes :class:`IntegrationError` with the cause in one line (CasADi's own
    multi-line report is dropped); on success, a printed warning is passed on as one
    :class:`RuntimeWarning`."""
    buf = io.StringIO()
    try:
        with contextlib.redirect_stdout(buf), contextlib.redirect_stderr(buf):
            yield
    except RuntimeError as exc:
        cause = _casadi_cause(buf.getvalue()) or str(exc).splitlines()[-1].strip()
        hint = ("the right-hand side is not finite at the start: the connection or stimulus overflows "
                "(check F(s) on the readings)" if "Inf" in cause or "NaN" in cause or "FIRST_RHSFUNC" in cause
                else "try a fixed-step method (--method euler/rk4, which flags non-finite poses), a "
                     "shorter `t_final` or looser `rtol`/`atol`")
        raise IntegrationError(f"the {method} integrator failed: {cause}; {hint}") from None
    text = buf.getvalue().strip()
    if text:
        warnings.warn(f"{method}: {_casadi_cause(text)}", RuntimeWarning, stacklevel=3)


# ------------------------------------------------------------------------ the public entry point


def simulate(vehicle: Vehicle, poses0: Any, t_final: float = 20.0, *, model: str = "two-sensor",
             method: str = "euler", dt: float = PAPER_DT, rtol: float = CVODES_RTOL,
             atol: float = CVODES_ATOL, on_nonfinite: str = "raise", noise: Any = None,
             seed: Any = None) -> Trajectory:
    """Integrate the vehicle from one or many start poses.

    Parameters
    ----------
    vehicle : Vehicle
    poses0 : array_like, shape (3,) or (m, 3)
        Start poses (x, y, theta), theta in radians from the x axis.
    t_final : float
        End time, >= 0, a whole multiple of ``dt``.
    model : {"two-sensor", "continuous"}
        Eqs. 2-3 (what the paper simulates) or eq. 1.
    method : {"euler", "rk4", "cvodes"}
        Integrator (see the module docstring).
    dt : float
        Step (fixed-step methods) or output spacing (cvodes); the paper's 0.05 by default.
    rtol, atol : float
        CVODES tolerances.
    on_nonfinite : {"raise", "flag"}
        What to do when a pose leaves the finite numbers: raise
        :class:`NonFiniteTrajectoryError` naming the pose and step, or return the trajectory
        with :attr:`Trajectory.nonfinite_step` set.
    noise : bvtheory.SensorNoise, optional
        Noisy sensor readings: integrate the two-sensor model as an Itô SDE with Euler-Maruyama
        (``method`` must be "euler"); see :mod:`bvtheory.noise`.
    seed : int or numpy.random.Generator, optional
        Source of the noise increments; required with ``noise``.

    Returns
    -------
    Trajectory
        ``t`` (n,), ``poses`` (n, 3) or (m, n, 3), n = t_final/dt + 1.

    Examples
    --------
    >>> import bvtheory as bv
    >>> veh = bv.Vehicle(bv.inverse_square(), bv.linear(s0=3.0))
    >>> traj = bv.simulate(veh, [3.0, 0.0, 3.0], t_final=1.0)
    >>> traj.t.shape, traj.poses.shape
    ((21,), (21, 3))
    """
    if not isinstance(vehicle, Vehicle):
        raise TypeError(f"`vehicle` must be a Vehicle, got {type(vehicle).__name__}")
    if noise is not None:
        if model != "two-sensor" or method != "euler":
            raise ValueError(f"`noise` needs model='two-sensor' and method='euler' (Euler-Maruyama), got "
                             f"model={shown(model)}, method={shown(method)}")
        return simulate_noisy(vehicle, poses0, t_final, noise, seed=seed, dt=dt, on_nonfinite=on_nonfinite)
    if seed is not None:
        raise ValueError("`seed` is only used with `noise`; the deterministic simulation has no randomness")
    check_choice("model", model, sorted(MODELS))
    check_choice("method", method, METHODS)
    check_on_nonfinite(on_nonfinite)
    t_final, dt = check_time_grid(t_final, dt)
    check_positive("rtol", rtol)
    check_positive("atol", atol)
    p0, single = check_poses(poses0)
    n = n_steps_for(t_final, dt)
    m = p0.shape[0]
    check_resources(vehicle, m, n)

    if n > 0 and uses_fast_path(model, method):
        out = fast_rollout(vehicle, p0, n, method, dt)            # (m, n + 1, 3), written in place
    else:
        out = np.empty((m, n + 1, 3))
        out[:, 0] = p0
        if n > 0:
            roll = casadi_rollout(model_of(vehicle, model), method, dt, n, m, rtol, atol)
            with _quiet_casadi(method):
                res = np.asarray(roll(p0.T, vehicle.params))
            out[:, 1:] = res.T.reshape(m, n, 3)
    try:
        first = first_nonfinite(out, p0, dt, raise_=on_nonfinite == "raise")
    except NonFiniteTrajectoryError as exc:
        if vehicle.connection.domain is None:
            raise
        raise NonFiniteTrajectoryError(f"{exc}; {_outside_domain(vehicle, out)}") from None
    t = dt * np.arange(n + 1)
    poses = out[0] if single else out
    return Trajectory(t, poses, model, method, dt, vehicle, first[0] if single else first)
