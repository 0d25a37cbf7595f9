r"""Equilibrium sets of the vehicle models, their Jacobians and eigenvalues (paper, section 2).

Every zero s_i of F on [0, S(source)] gives a rest set (:func:`bvtheory._attractor.rest_set`), each
with two headings: facing the source side (up the gradient) and facing away. The Jacobian is the
symbolic :attr:`Model.jacobian` evaluated at the rest pose (:meth:`Model.numpy_jacobian`).

**Continuous model (eq. 1)**, G = F o S, u = (cos theta, sin theta), e_p = (-sin theta, cos theta).
At a rest pose G = 0 and grad G . e_p = 0. Differentiating x' = G cos theta, y' = G sin theta,
theta' = -(delta/d) grad G . e_p, and using d e_p / d theta = -u:

.. math::

    J = \begin{pmatrix} u\,\nabla G^T & -G\,(\sin\theta, -\cos\theta)^T \\
        -\tfrac{\delta}{d} (D^2 G\, e_p)^T & \tfrac{\delta}{d} \nabla G\cdot u \end{pmatrix},
    \qquad G = 0 .

J is block lower triangular; the rank-one block u grad G^T has eigenvalues grad G . u and 0, so

.. math::  \operatorname{eig} J = \{0,\ \nabla G\cdot u,\ (\delta/d)\,\nabla G\cdot u\}.

The 0 belongs to the direction along the rest curve. With grad G = F'(s0) grad S and the heading
facing the source, u = grad S/|grad S|: the normal eigenvalues are -|grad G| and
-(delta/d)|grad G| for F'(s0) < 0 (attracting); facing away both change sign (repelling). For the
inverse-square stimulus with F = k (s0 - s): |grad S| = 2 eta r0 S^2/g0, so
|grad G| = 2 k eta r0 s0^2 / g0.

**At the source with F(S(source)) = 0** every heading is a rest pose and grad G = F'(S0) grad S = 0,
G = 0, so the first two rows of J and its last column vanish: J has the single non-zero row
(-(delta/d) F'(S0) (D^2 S e_p)^T, 0), it is nilpotent, and all three eigenvalues are 0. The
linear test says nothing ("non-hyperbolic"; paper, section 2); see :mod:`bvtheory.stability`.

**Two-sensor model (eqs. 2-3).** x_r = m - (delta/2) e_p, x_l = m + (delta/2) e_p, so
d x_r / d theta = (delta/2) u and d x_l / d theta = -(delta/2) u. With g_r = grad G(x_r),
g_l = grad G(x_l) and v = 0 at rest,

.. math::

    J = \begin{pmatrix} u\,\tfrac12 (g_r + g_l)^T & u\,\tfrac{\delta}{4} (g_r - g_l)\cdot u \\
        \tfrac1d (g_r - g_l)^T & \tfrac{\delta}{2d} (g_r + g_l)\cdot u \end{pmatrix}.

Radial stimulus, source at 0, both sensors at distance r0, midpoint at r_m = sqrt(r0^2 - delta^2/4),
gamma = F'(s0) S'(r0) (> 0 for a decreasing F): g = gamma x/r0, so g_r + g_l = 2 gamma m/r0 and
g_r - g_l = -gamma delta e_p/r0, which is perpendicular to u; the top-right entry vanishes, J is
block lower triangular again and, facing the source (u = -m/r_m),

.. math::  \operatorname{eig} J = \{0,\ -\lambda,\ -(\delta/d)\lambda\}, \qquad
    \lambda = F'(s_0) S'(r_0)\, \frac{r_m}{r_0},

with the signs reversed facing away. As delta -> 0 this tends to the continuous result.

**Classification along a set.** Away from radial symmetry the eigenvalues vary along a rest curve,
and a two-sensor rest set can attract on some arcs and be a saddle on others (the chords across a
narrow waist, or a level set barely longer than delta). Every sampled pose is linearised and
classified; a component whose poses disagree is ``"mixed"``, with ``point_kinds`` per pose,
``arcs`` (runs of one kind along it) and a summary such as "attracting on 6 of 16 sampled poses
(2 arcs), saddle on 10 (2 arcs)".
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from ._attractor import Attractor, _check_vehicle_model, rest_set, zero_crossings
from ._repr import compact_repr
from ._validate import shown
from .files import jsonable
from .model import model_of
from .vehicle import Vehicle

#: An eigenvalue counts as zero if |Re| <= EIG_RTOL * max(1, max |J_ij|): the Jacobian is evaluated
#: in double precision at poses with |S - s0| < 1e-10, so its entries carry errors of ~1e-12.
EIG_RTOL = 1e-8
#: Rest poses of a rest-set component that are linearised to classify it. Non-radial sets have
#: eigenvalues that vary along the curve, and a set can attract on one arc and be a saddle on
#: another, so every sampled pose is classified (a rest set has 200 points by default; about 0.1 ms
#: each); radial sets (the same eigenvalues everywhere) use this many.
N_CLASSIFY = 64

SET_KINDS = ("point", "curve", "point-all-headings")
#: "mixed": the sampled poses of one component do not all have the same kind; ``point_kinds`` and
#: ``arcs`` say which attract and which do not.
KINDS = ("attracting", "repelling", "saddle", "non-hyperbolic", "mixed")


def _ro(a: Any, dtype: Any = float) -> np.ndarray:
    arr = np.array(a, dtype=dtype)
    arr.setflags(write=False)
    return arr


@dataclass(frozen=True, eq=False)
class Equilibrium:
    """One rest set (or one heading of it) of a vehicle model, with its linearisation.

    Attributes
    ----------
    model : str
        ``"two-sensor"`` or ``"continuous"``.
    pose : ndarray, shape (3,)
        A representative rest pose (x, y, theta).
    set_kind : str
        ``"curve"`` (a curve of rest poses), ``"point-all-headings"`` (the source, any heading)
        or ``"point"``.
    jacobian : ndarray, shape (3, 3)
        d rhs / d (x, y, theta) of the symbolic model at ``pose``.
    eigenvalues : ndarray, shape (3,), complex
    normal_eigenvalues : ndarray, complex
        The eigenvalues transverse to the set (one zero, the direction along a curve or the free
        heading at the source, removed); shape (2,) for curves and point-all-headings.
    kind : str
        ``"attracting"``, ``"repelling"``, ``"saddle"`` or ``"non-hyperbolic"`` when every sampled
        pose of the component has that kind, else ``"mixed"`` (see ``point_kinds`` and ``arcs``).
    reason : str
    s0 : float
        The zero of F the sensors read.
    facing : str
        ``"source"``, ``"away"`` or ``"any"``.
    component : int
        Which connected component of the level set.
    normal_real_range : ndarray, shape (2, 2)
        Over the sampled poses of the component: [min, max] of the real part of each normal
        eigenvalue (sorted by real part).
    sample_poses : ndarray, shape (k, 3)
        The classified rest poses, in order along the component.
    point_kinds : tuple of str, length k
        The kind at each of ``sample_poses``.
    arcs : tuple of (int, int, str)
        Runs of one kind along the component: (first index, last index, kind) into
        ``sample_poses`` (on a closed curve a run may wrap around: first > last).
    """

    model: str
    pose: np.ndarray
    set_kind: str
    jacobian: np.ndarray
    eigenvalues: np.ndarray
    normal_eigenvalues: np.ndarray
    kind: str
    reason: str
    s0: float = math.nan
    facing: str = "source"
    component: int = 0
    normal_real_range: np.ndarray = field(default_factory=lambda: np.empty((0, 2)))
    sample_poses: np.ndarray = field(default_factory=lambda: np.empty((0, 3)))
    point_kinds: tuple = ()
    arcs: tuple = ()

    __repr__ = compact_repr

    def __post_init__(self) -> None:
        if self.set_kind not in SET_KINDS:
            raise ValueError(f"`set_kind` must be one of {list(SET_KINDS)}, got {shown(self.set_kind)}")
        if self.kind not in KINDS:
            raise ValueError(f"`kind` must be one of {list(KINDS)}, got {shown(self.kind)}")
        pose = _ro(self.pose)
        jac = _ro(self.jacobian)
        if pose.shape != (3,) or jac.shape != (3, 3):
            raise ValueError(f"`pose` must have shape (3,) and `jacobian` (3, 3), got {pose.shape}, {jac.shape}")
        object.__setattr__(self, "pose", pose)
        object.__setattr__(self, "jacobian", jac)
        object.__setattr__(self, "eigenvalues", _ro(self.eigenvalues, complex))
        object.__setattr__(self, "normal_eigenvalues", _ro(self.normal_eigenvalues, complex))
        object.__setattr__(self, "normal_real_range", _ro(self.normal_real_range))
        object.__setattr__(self, "sample_poses", _ro(np.reshape(self.sample_poses, (-1, 3))))
        object.__setattr__(self, "point_kinds", tuple(str(k) for k in self.point_kinds))
        bad = set(self.point_kinds) - set(KINDS)
        if bad:
            raise ValueError(f"`point_kinds` must be among {list(KINDS)}, got {sorted(bad)}")
        if self.point_kinds and len(self.point_kinds) != self.sample_poses.shape[0]:
            raise ValueError(f"`point_kinds` has {len(self.point_kinds)} entries but `sample_poses` has "
                             f"{self.sample_poses.shape[0]}")

    @property
    def kind_counts(self) -> dict[str, int]:
        """How many of the sampled poses have each kind (only the kinds that occur)."""
        out: dict[str, int] = {}
        for k in self.point_kinds:
            out[k] = out.get(k, 0) + 1
        return out

    @property
    def attracting_fraction(self) -> float:
        """Fraction of the sampled poses that attract (1.0 or 0.0 for a single-kind set)."""
        if not self.point_kinds:
            return 1.0 if self.kind == "attracting" else 0.0
        return self.kind_counts.get("attracting", 0) / len(self.point_kinds)

    def to_dict(self) -> dict:
        """JSON-safe (:func:`bvtheory.files.jsonable`); eigenvalues as [re, im] pairs."""
        return jsonable({
            "model": self.model, "pose": self.pose, "set_kind": self.set_kind,
            "jacobian": self.jacobian, "eigenvalues": np.ravel(self.eigenvalues).astype(complex),
            "normal_eigenvalues": np.ravel(self.normal_eigenvalues).astype(complex), "kind": self.kind,
            "reason": self.reason, "s0": float(self.s0), "facing": self.facing,
            "component": int(self.component), "normal_real_range": self.normal_real_range,
            "kind_counts": self.kind_counts, "attracting_fraction": float(self.attracting_fraction),
            "arcs": [[int(a), int(b), k] for a, b, k in self.arcs],
        })


class Equilibria(tuple):
    """A tuple of :class:`Equilibrium` with :meth:`to_dict`."""

    def to_dict(self) -> dict:
        return {"equilibria": [e.to_dict() for e in self]}

    def of_kind(self, kind: str) -> Equilibria:
        """The equilibria whose ``kind`` is ``kind``."""
        return Equilibria(e for e in self if e.kind == kind)


def normal_part(eigenvalues: np.ndarray, n_along: int) -> np.ndarray:
    """Drop the ``n_along`` eigenvalues of smallest modulus (the directions along the set)."""
    ev = np.asarray(eigenvalues, complex)
    if n_along <= 0:
        return ev
    keep = np.sort(np.argsort(np.abs(ev), kind="stable")[n_along:])
    return ev[keep]


def classify(normal: np.ndarray, scale: float = 1.0) -> str:
    """attracting (all Re < 0), repelling (all Re > 0), saddle (both signs) or non-hyperbolic
    (some |Re| <= EIG_RTOL * max(1, scale))."""
    re = np.real(np.asarray(normal, complex))
    tol = EIG_RTOL * max(1.0, scale)
    if re.size == 0 or np.any(np.abs(re) <= tol):
        return "non-hyperbolic"
    if np.all(re < 0):
        return "attracting"
    if np.all(re > 0):
        return "repelling"
    return "saddle"


def _linearise(model: Any, vehicle: Vehicle, pose: np.ndarray, n_along: int) -> tuple[np.ndarray, np.ndarray,
                                                                                      np.ndarray, str]:
    jac = model.numpy_jacobian(pose, vehicle.params)
    ev = np.linalg.eigvals(jac)
    normal = normal_part(ev, n_along)
    return jac, ev, normal, classify(normal, float(np.max(np.abs(jac))))


def _fmt(z: np.ndarray) -> str:
    return ", ".join(f"{v.real:.4g}" if abs(v.imag) < 1e-12 else f"{v.real:.4g}{v.imag:+.4g}j" for v in z)


WHAT = {
    "attracting": "attracting normal to the set: nearby poses return to it",
    "repelling": "repelling: the vehicle drives off the set",
    "saddle": "a saddle normal to the set",
    "non-hyperbolic": "non-hyperbolic: the linear test says nothing",
    "mixed": "attracting on part of the set only",
}


def _arcs(kinds: list[str], closed: bool) -> list[tuple[int, int, str]]:
    """Runs of equal kinds along a component: (first, last, kind); a closed curve's first and last
    runs join when they have the same kind."""
    runs: list[tuple[int, int, str]] = []
    for i, k in enumerate(kinds):
        if runs and runs[-1][2] == k:
            runs[-1] = (runs[-1][0], i, k)
        else:
            runs.append((i, i, k))
    if closed and len(runs) > 1 and runs[0][2] == runs[-1][2]:
        runs[0] = (runs[-1][0], runs[0][1], runs[0][2])
        runs.pop()
    return runs


def summary(kinds: list[str], arcs: list[tuple[int, int, str]]) -> str:
    """Plain words: "attracting on 150 of 200 sampled poses (1 arc), saddle on 50 (1 arc)"."""
    n = len(kinds)
    counts: dict[str, int] = {}
    for k in kinds:
        counts[k] = counts.get(k, 0) + 1
    order = sorted(counts, key=lambda k: (k != "attracting", KINDS.index(k)))
    parts = []
    for j, k in enumerate(order):
        n_arcs = sum(1 for a in arcs if a[2] == k)
        arc_text = f" ({n_arcs} arc{'s' if n_arcs != 1 else ''})"
        parts.append(f"{k} on {counts[k]}" + (f" of {n} sampled poses" if j == 0 else "") + arc_text)
    return ", ".join(parts)


def _from_rest_set(rs: Attractor, model: Any, vehicle: Vehicle) -> list[Equilibrium]:
    out: list[Equilibrium] = []
    s0 = float(rs.s0) if rs.s0 is not None else math.nan
    if rs.kind == "none":
        return out
    if rs.all_headings:
        pose = np.array([rs.source[0], rs.source[1], 0.0])
        jac, ev, normal, kind = _linearise(model, vehicle, pose, 1)
        # the kind must not depend on the heading: check a few
        kinds = {_linearise(model, vehicle, np.array([*rs.source, th]), 1)[3]
                 for th in np.linspace(0, 2 * np.pi, 8, endpoint=False)}
        if len(kinds) > 1:
            kind = "non-hyperbolic"
        reason = (f"F(S(source)) = 0: the source with every heading is a rest set; grad G = 0 there, so "
                  f"the Jacobian is nilpotent, eigenvalues {_fmt(ev)}: {WHAT[kind]} (see local_stability)")
        return [Equilibrium(rs.model, pose, "point-all-headings", jac, ev, normal, kind, reason, s0, "any", 0,
                            np.repeat(np.real(np.sort_complex(normal))[:, None], 2, axis=1))]
    set_kind = "point" if rs.kind == "point" else "curve"
    n_along = 1 if set_kind == "curve" else 0
    where = (f"circle r = {rs.radii[0]:.6g}" if rs.radii else "level set") if set_kind == "curve" else "point"
    for ci, (pts, hd) in enumerate(zip(rs.curves, rs.curve_headings)):
        n_sample = min(N_CLASSIFY, len(pts)) if rs.radii else len(pts)
        idx = np.unique(np.linspace(0, len(pts) - 1, n_sample).astype(int))
        closed = bool(rs.closed[ci]) if ci < len(rs.closed) else False
        for facing, flip in (("source", 0.0), ("away", np.pi)):
            facing_text = "facing the source" if facing == "source" else "facing away from the source"
            th = np.mod(hd + flip + np.pi, 2 * np.pi) - np.pi
            lin = [_linearise(model, vehicle, np.array([*pts[i], th[i]]), n_along) for i in idx]
            point_kinds = [k for *_, k in lin]
            kinds = set(point_kinds)
            kind = kinds.pop() if len(kinds) == 1 else "mixed"
            arcs = _arcs(point_kinds, closed and len(idx) == len(pts))
            re = np.array([np.sort(np.real(n)) for _, _, n, _ in lin])
            rng = np.column_stack([re.min(axis=0), re.max(axis=0)]) if re.size else np.empty((0, 2))
            # the representative pose: the first attracting one of a mixed set
            first = point_kinds.index("attracting") if kind == "mixed" and "attracting" in point_kinds else 0
            jac, ev, normal, _ = lin[first]
            reason = (f"rest set S = {s0:.6g} ({where}, component {ci}), {facing_text}: normal "
                      f"eigenvalues {_fmt(normal)}: {WHAT[kind]}")
            if kind == "mixed":
                reason = (f"rest set S = {s0:.6g} ({where}, component {ci}), {facing_text}: "
                          f"{summary(point_kinds, arcs)}; normal eigenvalues from {_fmt(rng[:, 0])} to "
                          f"{_fmt(rng[:, 1])} (real parts)")
            elif len(lin) > 1 and not rs.radii:
                reason += f" (checked at {len(lin)} poses along it)"
            sample = np.column_stack([pts[idx], th[idx]])
            out.append(Equilibrium(rs.model, sample[first], set_kind, jac, ev, normal,
                                   kind, reason, s0, facing, ci, rng, sample, tuple(point_kinds), tuple(arcs)))
    return out


#: Rest poses of the set linearised by :func:`rest_decay_time` (a radial set has one spectrum, the
#: others vary along the curve: the slowest of these many poses counts; about 1 ms each).
DECAY_POINTS = 16


def rest_decay_time(vehicle: Vehicle, model: str = "two-sensor", s0: float | None = None) -> float:
    """Slowest linear decay time (time units) of the rest set facing the source where the sensors
    read ``s0`` (default: F's + to - zero crossing): 1 / min(-Re lambda) over the normal eigenvalues
    lambda of the model's Jacobian at :data:`DECAY_POINTS` rest poses along it (at one pose of each
    circle of a radial stimulus, where rotation about the source gives every pose one spectrum), the time in which
    the slowest linearised error shrinks by 1/e. ``inf`` when there is no such rest set or some
    normal eigenvalue has Re >= 0 there (nothing decays).

    Examples
    --------
    >>> import bvtheory as bv
    >>> veh = bv.Vehicle(bv.inverse_square(), bv.linear(s0=2.0), delta=0.2, d=0.1)
    >>> round(rest_decay_time(veh, "continuous"), 9)        # eigenvalues -|grad G| = -1 and -2
    1.0
    """
    from ._crossings import zero_crossing

    _check_vehicle_model(vehicle, model)
    S = vehicle.stimulus
    if s0 is None:
        s0 = zero_crossing(vehicle.F, 0.0, S.peak)
        if s0 is None:
            return math.inf
    rs = rest_set(vehicle, model, float(s0), n_points=DECAY_POINTS)
    m = model_of(vehicle, model)
    if rs.radii and rs.kind != "none" and not rs.all_headings:
        # circles about the source of a radial stimulus: a rotation about the source maps the
        # model onto itself, so every pose of a circle has the same spectrum; one pose a circle
        if any(len(pts) == 0 for pts in rs.curves):
            return math.inf
        normals = [_linearise(m, vehicle, np.array([*pts[0], np.mod(hd[0] + np.pi, 2 * np.pi) - np.pi]), 1)[2]
                   for pts, hd in zip(rs.curves, rs.curve_headings)]
        if not normals or any(n.size == 0 for n in normals):
            return math.inf
        slowest = max(float(np.max(np.real(n))) for n in normals)
        return -1.0 / slowest if slowest < 0 else math.inf
    eqs = [e for e in _from_rest_set(rs, m, vehicle) if e.facing == "source"]
    if not eqs or any(e.normal_real_range.size == 0 for e in eqs):
        return math.inf
    slowest = max(float(np.max(e.normal_real_range[:, 1])) for e in eqs)
    return -1.0 / slowest if slowest < 0 else math.inf


def equilibria(vehicle: Vehicle, model: str = "continuous") -> Equilibria:
    """The rest sets of ``model`` for every zero of F on [0, S(source)], linearised.

    Parameters
    ----------
    vehicle : Vehicle
    model : {"continuous", "two-sensor"}

    Returns
    -------
    Equilibria
        A tuple of :class:`Equilibrium`: for each zero of F and each component of its rest set, the
        pose facing the source and the pose facing away (or one entry for the source with every
        heading). Empty if F has no zero that the vehicle can read.

    Examples
    --------
    >>> import bvtheory as bv
    >>> veh = bv.Vehicle(bv.inverse_square(), bv.linear(s0=2.0), delta=0.2, d=0.2)
    >>> eqs = equilibria(veh, "continuous")
    >>> [(e.facing, e.kind) for e in eqs]
    [('source', 'attracting'), ('away', 'repelling')]
    >>> np.round(np.sort(eqs[0].normal_eigenvalues.real), 12).tolist()   # |grad G| = 2 k eta r0 s0^2/g0 = 1
    [-1.0, -1.0]
    """
    _check_vehicle_model(vehicle, model)
    m = model_of(vehicle, model)
    S = vehicle.stimulus
    out: list[Equilibrium] = []
    seen: list[float] = []
    for c in zero_crossings(vehicle.F, 0.0, S.peak):
        if any(abs(c.s - s) <= 1e-12 * max(1.0, abs(s)) for s in seen):
            continue
        seen.append(c.s)
        out.extend(_from_rest_set(rest_set(vehicle, model, c.s), m, vehicle))
    return Equilibria(out)
