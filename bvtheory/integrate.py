"""CasADi integration of the vehicle models (paper, section 2.1).

The right-hand side is translated from the one symbolic :class:`~bvtheory.model.Model` into a
CasADi SX function ``f(pose[3], p[n_p])`` with ``p = [delta, d, *F.params]``; every integrator
is built on it, so there is no second copy of the equations.

Methods (registry :data:`METHODS`):

* ``"euler"``: explicit Euler with fixed step ``dt``; the paper's integrator with dt = 0.05;
* ``"rk4"``: the classical fourth-order Runge-Kutta scheme with fixed step ``dt``;
* ``"cvodes"``: SUNDIALS CVODES (adaptive BDF), reporting at multiples of ``dt``.

A roll-out of n steps is one step function folded with ``mapaccum`` and mapped over the start
poses with ``map`` (two threads), built once per (model structure, method, dt, n, m) and
cached, so a batch of a thousand start poses costs one build and one call.

**The fast path** (the two-sensor model with a fixed-step method, what the paper simulates and
the learner's hot path): the step is built from :func:`bvtheory.fast.fast_rhs`, an exact
rewriting of the same symbolic model (shared sub-expressions computed once, Gaussian RBF sums
in two exponentials per block of kernels). By default it runs as the vectorised C kernel of
:mod:`bvtheory.simd` (the step's CasADi instructions in structure-of-arrays form, blocks of 16
poses, two threads; within 1e-9 of the CasADi path, about 2.5e-12 on the benchmark problem).
With ``BVTHEORY_SIMD=0`` (or where SIMD is not available) the n-step roll-out of a chunk of
:data:`CHUNK` poses is a CasADi ``mapaccum`` compiled to C with a loop over chunks
(:func:`bvtheory.compiled.compile_batched`, cached on disk; below :data:`JIT_MIN_STEPS` steps
it runs uncompiled in CasADi's VM, bit for bit the same) and run in :data:`N_THREADS` threads
on NumPy arrays in place. On either path the batch is padded to whole blocks, so every pose,
alone or in a batch, goes through the same code and a batch equals its poses simulated one by
one, bit for bit. The fast step agrees with the plain path to rounding (about 1e-16 per step;
tested to 1e-12).
"""

from __future__ import annotations

import contextlib
import functools
import io
import math
import os
import warnings
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from ._repr import compact_repr
from .expressions import to_casadi
from .model import MODELS, STATE, Model, model_of
from .vehicle import Vehicle

#: Paper, section 2.1: "the Euler method with a fixed time step of 0.05".
PAPER_DT = 0.05
#: Threads for mapping a roll-out over start poses (the machines have 2 cores).
N_THREADS = 2
#: Poses per compiled roll-out chunk on the fast path. The chunk's poses are independent chains
#: that the CPU overlaps: 4 per chunk took 86 ns of CPU per vehicle-step against 106 ns for 1
#: (1280 poses x 400 steps, 10 kernels, one thread); 2 and 8 gave 84 and 85 ns.
CHUNK = 4
#: Vehicle-steps below which a fast roll-out runs in CasADi's virtual machine instead of
#: compiling (about 20 ms there against 0.3-1 s of C compilation; the results are the same bit
#: for bit). Once compiled (or loaded from the disk cache), a function is used for every size.
JIT_MIN_STEPS = 20_000
#: CVODES tolerances (relative, absolute) unless given.
CVODES_RTOL = 1e-10
CVODES_ATOL = 1e-12
#: Relative tolerance with which t_final must be a whole number of steps dt.
STEP_RTOL = 1e-9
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


class NonFiniteTrajectoryError(ArithmeticError):
    """A trajectory left the finite numbers; the message names the pose and the step."""


class IntegrationError(ArithmeticError):
    """The integrator (CVODES) failed; the message names the method, the cause and what to try."""


class ResourceLimitError(ValueError):
    """A request that would not fit in memory or time, refused before it is attempted; the
    message gives the size it would need, the limit and how to change either."""


@dataclass(frozen=True, eq=False)
class Trajectory:
    """The result of :func:`simulate`.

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
        """Draw with :func:`bvtheory.plot.trajectories`; returns the axes."""
        from .plot import trajectories

        return trajectories(self, ax=ax, **kwargs)

    def to_dict(self) -> dict:
        return {"t": self.t.tolist(), "poses": self.poses.tolist(), "model": self.model,
                "method": self.method, "dt": self.dt,
                "nonfinite_step": np.asarray(self.nonfinite_step).tolist()}


# ------------------------------------------------------------------------ CasADi building blocks


@functools.lru_cache(maxsize=64)
def casadi_rhs(model: Model) -> Any:
    """CasADi Function ``f(pose[3], p[n_p]) -> pose_dot[3]`` generated from ``model``."""
    import casadi as ca

    z = ca.SX.sym("pose", 3)
    p = ca.SX.sym("p", len(model.params))
    mapping = {s: z[i] for i, s in enumerate(STATE)}
    mapping.update({s: p[i] for i, s in enumerate(model.params)})
    # cse: the components share v and the kernels; computing them once changes no result.
    out = ca.cse(ca.vertcat(*(to_casadi(e, mapping) for e in model.rhs)))
    return ca.Function(f"rhs_{model.name.replace('-', '_')}", [z, p], [out], ["pose", "p"], ["dpose"])


def _euler(f: Callable, z: Any, p: Any, dt: float) -> Any:
    return z + dt * f(z, p)


def _rk4(f: Callable, z: Any, p: Any, dt: float) -> Any:
    k1 = f(z, p)
    k2 = f(z + dt / 2 * k1, p)
    k3 = f(z + dt / 2 * k2, p)
    k4 = f(z + dt * k3, p)
    return z + dt / 6 * (k1 + 2 * k2 + 2 * k3 + k4)


#: Fixed-step schemes: name -> step(f, pose, p, dt).
FIXED_STEP: dict[str, Callable[..., Any]] = {"euler": _euler, "rk4": _rk4}
#: Every method :func:`simulate` accepts.
METHODS = (*FIXED_STEP, "cvodes")


@functools.lru_cache(maxsize=64)
def step_function(model: Model, method: str, dt: float) -> Any:
    """CasADi SX Function ``step(pose[3], p) -> next pose`` for a fixed-step ``method``."""
    import casadi as ca

    f = casadi_rhs(model)
    z = ca.SX.sym("pose", 3)
    p = ca.SX.sym("p", f.size1_in(1))
    return ca.Function("step", [z, p], [FIXED_STEP[method](f, z, p, dt)], ["pose", "p"], ["next"])


@functools.lru_cache(maxsize=64)
def rollout_function(model: Model, method: str, dt: float, n_steps: int, n_poses: int,
                     rtol: float = CVODES_RTOL, atol: float = CVODES_ATOL) -> Any:
    """CasADi Function ``roll(poses0[3, m], p) -> poses[3, m*n]`` (pose-major: column
    ``j*n + k`` is pose j after k+1 steps)."""
    import casadi as ca

    if method in FIXED_STEP:
        one = step_function(model, method, dt).mapaccum("roll", n_steps)
    else:
        f = casadi_rhs(model)
        z = ca.SX.sym("pose", 3)
        p = ca.SX.sym("p", f.size1_in(1))
        tout = [dt * (k + 1) for k in range(n_steps)]
        one = ca.integrator("cvodes", "cvodes", {"x": z, "p": p, "ode": f(z, p)}, 0.0, tout,
                            {"abstol": atol, "reltol": rtol, "max_num_steps": 100000})
        zs = ca.MX.sym("pose0", 3)
        ps = ca.MX.sym("p", f.size1_in(1))
        one = ca.Function("roll", [zs, ps], [one(x0=zs, p=ps)["xf"]])
    if n_poses == 1:
        return one
    return one.map(n_poses, "thread", N_THREADS)


# ------------------------------------------------------------------------ the fast path

_FAST: dict[tuple, Any] = {}


def _fast_key(vehicle: Vehicle, *rest: Any) -> tuple:
    return (vehicle.stimulus, vehicle.connection.structure_key, *rest)


def fast_step_function(vehicle: Vehicle, method: str, dt: float, batch: int = 1) -> Any:
    """CasADi SX Function ``step(Z[3, batch], p) -> Z'`` of the two-sensor model in the fast form
    (:func:`bvtheory.fast.fast_rhs`), ``method`` in :data:`FIXED_STEP`; each column is one pose."""
    import casadi as ca

    from .fast import fast_rhs

    key = _fast_key(vehicle, "step", method, float(dt), batch)
    if key not in _FAST:
        f = fast_rhs(vehicle)
        z = ca.SX.sym("pose", 3)
        p = ca.SX.sym("p", f.size1_in(1))
        one = ca.Function("step_fast", [z, p], [FIXED_STEP[method](f, z, p, dt)], ["pose", "p"], ["next"])
        if batch == 1:
            _FAST[key] = one
        else:
            Z = ca.SX.sym("Z", 3, batch)
            _FAST[key] = ca.Function("step_fast_batch", [Z, p], [one.map(batch)(Z, p)], ["Z", "p"], ["Z_next"])
    return _FAST[key]


def fast_rollout_chunk(vehicle: Vehicle, method: str, dt: float, n_steps: int, batch: int = CHUNK) -> Any:
    """Compiled :class:`~bvtheory.compiled.BatchedFunction` of ``roll(Z0[3, batch], p) ->
    Z[3, batch * (n_steps + 1)]``, column ``b*(n_steps + 1) + k`` = pose b after k steps (k = 0:
    the start pose). In C order a block is then (batch, n_steps + 1, 3), so the outputs of
    consecutive chunks are the (m, n + 1, 3) trajectory array itself. Cached in memory per
    structure and on disk by :func:`bvtheory.compiled.compile_batched`."""
    import casadi as ca

    from .compiled import compile_batched

    key = _fast_key(vehicle, "roll", method, float(dt), n_steps, batch)
    if key not in _FAST:
        step = fast_step_function(vehicle, method, dt, batch)
        Z0 = ca.MX.sym("Z0", 3, batch)
        p = ca.MX.sym("p", step.size1_in(1))
        # mapaccum maps the parameter input over the steps: repmat it once inside the function
        # (a n_p x n copy in C) instead of broadcasting it on every call from outside.
        Z = ca.horzcat(Z0, step.mapaccum("roll_fast", n_steps)(Z0, ca.repmat(p, 1, n_steps)))
        pose_major = [k * batch + b for b in range(batch) for k in range(n_steps + 1)]
        f = ca.Function(f"roll_fast_{method}_{batch}", [Z0, p], [Z[:, pose_major]], ["Z0", "p"], ["Z"])
        _FAST[key] = compile_batched(f, lazy=True)
    return _FAST[key]


def pad_chunks(p0: np.ndarray, batch: int = CHUNK) -> tuple[np.ndarray, int]:
    """Pad poses (m, 3) to a whole number of chunks by repeating the first pose; returns the
    padded (m_pad, 3) array (C order: chunk c is rows c*batch .. c*batch + batch - 1, which is
    CasADi's column-major (3, batch) block) and the number of chunks."""
    m = p0.shape[0]
    n_chunks = -(-m // batch)
    pad = n_chunks * batch - m
    cols = np.concatenate([p0, np.repeat(p0[:1], pad, axis=0)]) if pad else p0
    return np.ascontiguousarray(cols, dtype=float), n_chunks


def fast_rollout(vehicle: Vehicle, poses0: np.ndarray, n_steps: int, method: str = "euler",
                 dt: float = PAPER_DT, simd: bool | None = None) -> np.ndarray:
    """The fast path: the trajectories (m, n_steps + 1, 3) from validated poses0 (m, 3), start
    poses included.

    ``simd`` None follows ``BVTHEORY_SIMD`` (:func:`bvtheory.simd.simd_enabled`): the SIMD
    kernel, else (or with False) the compiled CasADi chunks, which run in :data:`N_THREADS`
    threads and write the result array in place (:class:`bvtheory.compiled.BatchedFunction`)."""
    m = poses0.shape[0]
    from .simd import simd_available, simd_enabled

    if simd_enabled() if simd is None else (simd and simd_available()):
        kernel = _simd_rollout(vehicle, method, dt)
        if kernel is not None:
            return kernel(poses0, vehicle.params, n_steps)
    roll = fast_rollout_chunk(vehicle, method, dt, n_steps)
    Z0, n_chunks = pad_chunks(poses0)
    jit = n_chunks * CHUNK * n_steps >= JIT_MIN_STEPS
    (res,) = roll(n_chunks, Z0, vehicle.params, shared=(False, True), jit=jit)   # (C, B * (n + 1) * 3)
    return res.reshape(n_chunks * CHUNK, n_steps + 1, 3)[:m]


def cached_kernel(vehicle: Vehicle, key: tuple, build: Any) -> Any:
    """``build()`` (a roll-out kernel, or None), cached per vehicle structure and ``key`` in the
    one in-memory cache of fast roll-outs (any parameter values, any horizon)."""
    full = _fast_key(vehicle, *key)
    if full not in _FAST:
        _FAST[full] = build()
    return _FAST[full]


def _simd_rollout(vehicle: Vehicle, method: str, dt: float) -> Any:
    """The cached SIMD roll-out (one compile per structure and method, any horizon), or None."""
    from .simd import simd_rollout

    return cached_kernel(vehicle, ("simd", method, float(dt)),
                         lambda: simd_rollout(fast_step_function(vehicle, method, dt, 1)))


def uses_fast_path(model: str, method: str) -> bool:
    """True when :func:`simulate` takes the fast path for this model and method."""
    return model == "two-sensor" and method in FIXED_STEP


# ------------------------------------------------------------------------ validation


def _check_number(name: str, value: Any) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float, np.floating, np.integer)):
        raise TypeError(f"`{name}` must be a number, got {value!r}")
    v = float(value)
    if not math.isfinite(v):
        raise ValueError(f"`{name}` must be finite, got {value!r}")
    return v


def check_poses(poses0: Any, name: str = "poses0") -> tuple[np.ndarray, bool]:
    """Validate start poses; returns an (m, 3) float array and whether one pose was given."""
    try:
        p = np.array(poses0, dtype=float)
    except (TypeError, ValueError):
        raise ValueError(f"`{name}` must be an array of poses (x, y, theta)") from None
    single = p.ndim == 1
    if single:
        p = p[None, :]
    if p.ndim != 2 or p.shape[1] != 3 or p.shape[0] == 0:
        raise ValueError(f"`{name}` must have shape (3,) or (m, 3) with m >= 1, got {np.shape(poses0)}")
    bad = np.argwhere(~np.isfinite(p))
    if bad.size:
        i = int(bad[0, 0])
        raise ValueError(f"`{name}` must be finite; pose {i} is {p[i].tolist()}")
    return p, single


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


def check_time_grid(t_final: Any, dt: Any) -> tuple[float, float]:
    """Validate an end time (>= 0) and a step (> 0); returns them as floats."""
    t_final = _check_number("t_final", t_final)
    dt = _check_number("dt", dt)
    if dt <= 0:
        raise ValueError(f"`dt` must be > 0, got {dt}")
    if t_final < 0:
        raise ValueError(f"`t_final` must be >= 0, got {t_final}")
    return t_final, dt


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
        raise ValueError(f"`{name}` must be a positive number, got {text!r}")
    return value


def _size(n_bytes: float) -> str:
    """``n_bytes`` in human units (powers of 1024)."""
    for unit in ("B", "KiB", "MiB", "GiB", "TiB", "PiB"):
        if n_bytes < 1024 or unit == "PiB":
            return f"{n_bytes:.3g} {unit}"
        n_bytes /= 1024
    return f"{n_bytes:.3g} PiB"  # pragma: no cover


def check_resources(vehicle: Vehicle, n_poses: int, n_steps: int, *, noisy: bool = False) -> None:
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
                vehicle_steps: float = 0.0, fix: str, array: str = "a trajectory array") -> None:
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
    """
    max_kernels = _limit("BVTHEORY_MAX_KERNELS", MAX_KERNELS)
    if kernels > max_kernels:
        raise ResourceLimitError(
            f"{what}: the connection has {kernels} kernels (parameters); generating its roll-out "
            f"would take about {kernels * 0.021:.3g} s before the first step, more than the limit of "
            f"{max_kernels:g} kernels allows (BVTHEORY_MAX_KERNELS); use fewer kernels")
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


def n_steps_for(t_final: float, dt: float) -> int:
    """Number of steps of size ``dt`` in ``t_final``; it must be a whole number."""
    n = round(t_final / dt)
    if abs(n * dt - t_final) > STEP_RTOL * max(1.0, t_final):
        raise ValueError(f"`t_final` ({t_final}) must be a whole multiple of `dt` ({dt}); "
                         f"try t_final={n * dt:g}")
    return int(n)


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
                             f"model={model!r}, method={method!r}")
        from .noise import simulate_noisy

        return simulate_noisy(vehicle, poses0, t_final, noise, seed=seed, dt=dt, on_nonfinite=on_nonfinite)
    if seed is not None:
        raise ValueError("`seed` is only used with `noise`; the deterministic simulation has no randomness")
    if model not in MODELS:
        raise ValueError(f"`model` must be one of {sorted(MODELS)}, got {model!r}")
    if method not in METHODS:
        raise ValueError(f"`method` must be one of {list(METHODS)}, got {method!r}")
    if on_nonfinite not in ("raise", "flag"):
        raise ValueError(f"`on_nonfinite` must be 'raise' or 'flag', got {on_nonfinite!r}")
    t_final, dt = check_time_grid(t_final, dt)
    for name, tol in (("rtol", rtol), ("atol", atol)):
        if _check_number(name, tol) <= 0:
            raise ValueError(f"`{name}` must be > 0, got {tol}")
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
            roll = rollout_function(model_of(vehicle, model), method, dt, n, m, rtol, atol)
            with _quiet_casadi(method):
                res = np.asarray(roll(p0.T, vehicle.params))
            out[:, 1:] = res.T.reshape(m, n, 3)
    first = first_nonfinite(out, p0, dt, raise_=on_nonfinite == "raise")
    t = dt * np.arange(n + 1)
    poses = out[0] if single else out
    return Trajectory(t, poses, model, method, dt, vehicle, first[0] if single else first)
