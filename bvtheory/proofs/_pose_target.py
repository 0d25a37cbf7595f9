r"""A proved target around the two-sensor vehicle's rest *curve* on the full pose (x, y, theta).

For a non-radial stimulus the two-sensor rest poses (both sensors read a zero s0* of F) form
curves in (x, y, theta). Every point of such a curve is a fixed point of the Euler map
f(z) = z + dt rhs(z), and the tangent of the curve is an eigenvector of Df with eigenvalue 1: f
is *not* a contraction near the curve, so the 2-D argument (Banach on a box around one fixed
point, :mod:`bvtheory.proofs._radial`) does not apply. Instead the *sensor error*

.. math::  g(z) = (S(x_l(z)) - s_0^*,\; S(x_r(z)) - s_0^*) \in \mathbb{R}^2

contracts, and the orbit's displacement is summable. docs/proofs.md ("The target around a rest
curve (pose form)") has the long form; in short:

1. **Linear in the wheel speeds.** rhs(z) = B(theta) V(z), V = (v_L, v_R) = (F(S(x_l)), F(S(x_r)))
   (B derived from :mod:`bvtheory.model` by sympy and checked: rhs == B V exactly). With
   F(s0*) = 0 and the mean-value theorem, v_L = F'(xi_L) g_L, xi_L between S(x_l) and s0*, so
   f(z) - z = dt B(theta) diag(F'(xi)) g(z).
2. **g after one step.** g(f(z)) - g(z) = Jbar (f(z) - z), Jbar the row-wise mean of the Jacobian
   Jg (2 x 3) on the segment [z, f(z)]. So g(f(z)) = M g(z), with M in the interval matrix
   I + dt [Jg(H)] [B(H)] diag([F'(hull(S_L(H) u [a, b]))], [F'(hull(S_R(H) u [a, b]))])
   whenever z and the segment lie in a box H; s0* lies in [a, b] (F(a) > 0 > F(b) proved).
3. **A piece.** Around a rest pose z_c: a core box C, the hull H = C + [-m, m], T_inv (float) and
   T its exact inverse (enclosed). Over H, in interval arithmetic: q = sup ||T_inv M T||_inf < 1 and
   the drift bound D = dt |B|(H) |F'|(H) |T| (rho, rho)^T / (1 - q) <= m componentwise. Then
   N = {z in C : |T_inv g(z)|_inf <= rho} is proved: an orbit from N has
   |T_inv g(z_k)|_inf <= q^k rho, its steps |z_{k+1} - z_k| <= dt |B| |F'| |T| (q^k rho, q^k rho)^T
   sum to at most D, so (induction) it stays in z_0 + [-D, D] within H, converges (the steps are
   summable) to a point z_inf of H with g(z_inf) = 0: a rest pose.
4. **The target** is the union of the pieces' N_j along the stable part of the rest curve(s);
   pieces whose q is not below 1 (unstable rest poses, e.g. facing away) are dropped.
5. **theta** is periodic: f commutes with theta -> theta + 2 pi, so N_j + (0, 0, 2 pi k) is proved
   too; a box is tested against the shift that puts its theta nearest the piece's centre.

**Known answer (radial stimuli).** At a rest pose z* (xi = s0*, the segment a point),
M* = I + dt Jg B D. The 3-D Jacobian there is Df = I + dt B D Jg (B'(theta) V = 0 at rest), and
XY, YX share their nonzero eigenvalues, so eig(Df) = {1} u eig(M*). For a radial stimulus
g = h o pi with pi(x, y, theta) = (r, alpha) and h(r, alpha) = (S(x_l) - s0*, S(x_r) - s0*) in
polar form; pi o f = R o pi with R the reduced map (:func:`bvtheory.proofs._reduced_map.reduced_map`).
Differentiating g o f = (M g) at z* (g(z*) = 0): Jg Df = M* Jg, i.e. Dh Dpi Df = M* Dh Dpi, and
Dpi Df = DR Dpi, so Dh DR Dpi = M* Dh Dpi; Dpi is onto, so Dh DR = M* Dh, and where h is a local
diffeomorphism (Dh invertible: the two sensors' readings move independently in (r, alpha)),
M* = Dh DR Dh^-1 has the eigenvalues of the reduced map's Jacobian at (r*, 0).
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import sympy as sp

from .._repr import compact_repr
from ..connection import S_SYM
from ..expressions import numpy_modules
from ..model import DELTA, F_FUN, S_FUN, STATE, THETA, sensor_positions, stimulus_and_connection, two_sensor
from ..model import D as D_SYM
from ..stimulus import X, Y
from ..vehicle import Vehicle
from . import _numpy_intervals as iv
from ._connection_enclosures import encloses_itself
from ._interval_map import imatmul, inverse_enclosure
from ._reduced_map import TABLE_MARGIN, connection_univariate

#: The wheel speeds (left, right) that rhs is linear in: rhs = B(theta) (v_l, v_r)^T.
WHEELS = (sp.Symbol("v_l", real=True), sp.Symbol("v_r", real=True))
#: Sub-boxes per side of a piece's hull H over which Jg, B and the readings are enclosed (the
#: hull of the sub-box enclosures is tighter than one evaluation on H).
SPLIT = 4
#: Largest accepted piece bound q (a margin below 1 for an independent re-check).
Q_MAX = 0.995
#: The claimed q is the proved one plus this fraction of (1 - q): slack for a re-check whose
#: enclosures are looser; rho is chosen for the claimed q.
Q_SLACK = 0.05
#: Radii tried per piece: rho from this geometric grid, with the margin m = rho * w0 (w0 the drift
#: per unit rho over the core); the largest rho that proves is kept.
RHO_GRID = tuple(float(v) for v in np.geomspace(0.003, 3.0, 19))
#: Aspect ratios of T's second column tried per piece (as the 2-D target does).
ASPECTS = (0.125, 0.25, 0.5)
#: Core half-widths: CORE_ALONG |t| + CORE_ACROSS per coordinate (t the unit tangent of the rest
#: curve in (x, y, theta)); measured on the paper's vehicle, a longer core raises q over the hull.
CORE_ALONG = 0.1
CORE_ACROSS = 0.03
#: Core sizes tried per piece (times the core half-widths), largest first: where the contraction is
#: weak (a flat part of the stimulus) only a smaller hull keeps q below 1.
CORE_SCALES = (1.0, 0.5, 0.25)
#: Neighbouring piece centres differ by at most this fraction of the core half-width per
#: coordinate, so that cores overlap by at least half.
PIECE_STEP = 0.5
#: Relative width of the proved enclosure [a, b] of the zero of F aimed at.
S0_REL = 1e-12
#: Boxes per chunk in :meth:`PoseTarget.contains` (bounds memory of the box x piece tests).
CONTAINS_CHUNK = 1 << 20


# ------------------------------------------------------------------------ the result


@dataclass(frozen=True, eq=False)
class RestPiece:
    """One proved piece N = {z in C : |T_inv g(z)|_inf <= rho} of the target.

    Attributes
    ----------
    centre : ndarray, shape (3,)
        The rest pose (x, y, theta) the piece is built around (theta in [-pi, pi)).
    core_lo, core_hi : ndarray, shape (3,)
        The core box C (theta unwrapped near ``centre[2]``).
    hull_lo, hull_hi : ndarray, shape (3,)
        The box H = C + [-m, m] over which q and the drift bound were proved.
    T, T_inv : ndarray, shape (2, 2)
        T_inv defines the norm (exact floats); T is the midpoint of an enclosure of its inverse.
    rho : float
        Radius in stimulus units of the sensor error in the T basis.
    q : float
        The claimed bound of ||T_inv M T||_inf over H (< 1): the proved one plus a slack
        (:data:`Q_SLACK`), so that a re-check with looser enclosures confirms it; the drift bound
        holds for it.
    drift : ndarray, shape (3,)
        Proved bound of the total displacement of an orbit from N (<= hull - core per side).
    q_proved : float
        The bound the prover's enclosures gave.
    step : ndarray, shape (3,)
        The padding of the sub-boxes over which Jg was enclosed: a proved bound of one step
        |f(z) - z| for z in H with |T_inv g(z)|_inf <= rho (with slack: rho is below the radius
        the padding was computed for).
    """

    centre: np.ndarray
    core_lo: np.ndarray
    core_hi: np.ndarray
    hull_lo: np.ndarray
    hull_hi: np.ndarray
    T: np.ndarray
    T_inv: np.ndarray
    rho: float
    q: float
    drift: np.ndarray
    q_proved: float = math.nan
    step: np.ndarray = field(default_factory=lambda: np.full(3, np.nan))

    __repr__ = compact_repr

    def to_dict(self) -> dict:
        def fl(a: Any) -> list:
            return np.asarray(a, float).tolist()

        return {"centre": fl(self.centre), "core_lo": fl(self.core_lo), "core_hi": fl(self.core_hi),
                "hull_lo": fl(self.hull_lo), "hull_hi": fl(self.hull_hi), "T": fl(self.T),
                "T_inv": fl(self.T_inv), "rho": float(self.rho), "q": float(self.q), "drift": fl(self.drift),
                "q_proved": float(self.q_proved), "step": fl(self.step)}


@dataclass(frozen=True, eq=False)
class PoseTarget:
    """The proved target: the union of the pieces' N_j (entering any one suffices).

    Attributes
    ----------
    pieces : tuple of RestPiece
    s0_lo, s0_hi : float
        The enclosure [a, b] of the zero s0* of F (F(a) > 0 > F(b) proved).
    """

    pieces: tuple[RestPiece, ...]
    s0_lo: float
    s0_hi: float
    vehicle: Any = field(default=None, repr=False)

    def __repr__(self) -> str:
        return (f"PoseTarget({len(self.pieces)} pieces, rho >= {self.rho:.3g}, q <= {self.q:.4g}, "
                f"s0* in [{self.s0_lo!r}, {self.s0_hi!r}])")

    def __post_init__(self) -> None:
        if not self.pieces:
            raise ValueError("`pieces` must not be empty")
        if not (self.s0_lo <= self.s0_hi):
            raise ValueError(f"`s0_lo` must be <= `s0_hi`, got [{self.s0_lo!r}, {self.s0_hi!r}]")
        ps = self.pieces
        object.__setattr__(self, "_core_lo", np.array([p.core_lo for p in ps], float))
        object.__setattr__(self, "_core_hi", np.array([p.core_hi for p in ps], float))
        object.__setattr__(self, "_centre_t", np.array([0.5 * (p.core_lo[2] + p.core_hi[2]) for p in ps], float))
        object.__setattr__(self, "_T_inv", np.array([p.T_inv for p in ps], float))
        object.__setattr__(self, "_rho", np.array([p.rho for p in ps], float))
        object.__setattr__(self, "_buckets", _bucket_table(self._core_lo, self._core_hi))  # type: ignore[attr-defined]

    def bounding_box(self) -> tuple[np.ndarray, np.ndarray]:
        """The (x, y) bounding box of all cores, shape (2,) each (theta: any)."""
        return self._core_lo[:, :2].min(axis=0), self._core_hi[:, :2].max(axis=0)  # type: ignore[attr-defined]

    def contains(self, lo: np.ndarray, hi: np.ndarray) -> np.ndarray:
        """Whether each box (n, 3) (theta unwrapped, any 2 pi shift) lies inside some piece's N.

        Rigorous: the box, theta shifted by the multiple of 2 pi nearest the piece's centre
        (outward rounded with an interval 2 pi), lies in the core, and the interval enclosure of
        T_inv g over the box (mean-value form met with the plain one, for every s0* in
        [s0_lo, s0_hi]) lies in [-rho, rho]^2. Candidate (box, piece) pairs are found by core
        containment first; g is evaluated once per candidate box (g is 2 pi-periodic in theta)."""
        if self.vehicle is None:
            raise ValueError("this PoseTarget has no vehicle: contains() needs one to evaluate g")
        lo = np.atleast_2d(np.asarray(lo, float))
        hi = np.atleast_2d(np.asarray(hi, float))
        n = lo.shape[0]
        out = np.zeros(n, bool)
        if n == 0:
            return out
        clo, chi = self._core_lo, self._core_hi  # type: ignore[attr-defined]
        with np.errstate(invalid="ignore"):
            bx_lo, bx_hi = clo[:, :2].min(axis=0), chi[:, :2].max(axis=0)
            wmax = float(np.max(chi[:, 2] - clo[:, 2]))
            cand = np.all((lo[:, :2] >= bx_lo) & (hi[:, :2] <= bx_hi), axis=1) & (hi[:, 2] - lo[:, 2] <= wmax)
            cand &= np.all(np.isfinite(lo) & np.isfinite(hi), axis=1)
        idx = np.flatnonzero(cand)
        if not idx.size:
            return out
        # buckets: a coarse grid over the cores' (x, y) bounding box; a box is a candidate for the
        # pieces registered in the bucket of its low (x, y) corner
        g0, gh, table = self._buckets  # type: ignore[attr-defined]
        with np.errstate(invalid="ignore"):
            cell = np.floor((lo[idx, :2] - g0) / gh).astype(np.int64)
        nb = table.shape[:2]
        cell = np.clip(cell, 0, np.array(nb) - 1)
        cands = table[cell[:, 0], cell[:, 1]]  # (m, k)
        bi, kk = np.nonzero(cands >= 0)
        pj = cands[bi, kk]
        L, H = lo[idx[bi]], hi[idx[bi]]
        with np.errstate(invalid="ignore"):
            ok = np.all((L[:, :2] >= clo[pj, :2]) & (H[:, :2] <= chi[pj, :2]), axis=1)
            tl, th = _shift_theta(L[:, 2], H[:, 2], self._centre_t[pj])  # type: ignore[attr-defined]
            ok &= (tl >= clo[pj, 2]) & (th <= chi[pj, 2])
        pb, pp = [idx[bi[ok]]], [pj[ok]]
        boxes, pieces = np.concatenate(pb), np.concatenate(pp)
        if not boxes.size:
            return out
        ub, inv = np.unique(boxes, return_inverse=True)
        P = _pose(self.vehicle)
        with np.errstate(all="ignore"):
            glo, ghi = P.sensor_error(lo[ub], hi[ub], (self.s0_lo, self.s0_hi))
            A = self._T_inv[pieces]  # type: ignore[attr-defined]
            ulo, uhi = imatmul(A, A, glo[inv][:, :, None], ghi[inv][:, :, None])
            rho = self._rho[pieces][:, None]  # type: ignore[attr-defined]
            good = np.all((ulo[:, :, 0] >= -rho) & (uhi[:, :, 0] <= rho), axis=1)
        out[boxes[good]] = True
        return out

    def to_dict(self) -> dict:
        """JSON-safe, exact float reprs: the certificate's ``"target"`` entry."""
        return {"kind": "rest-curve-pieces", "s0_lo": float(self.s0_lo), "s0_hi": float(self.s0_hi),
                "pieces": [p.to_dict() for p in self.pieces]}

    @classmethod
    def from_dict(cls, data: dict, vehicle: Any = None) -> PoseTarget:
        """Rebuild from :meth:`to_dict` (no re-proof: that is the checker's job)."""
        if not isinstance(data, dict) or data.get("kind") != "rest-curve-pieces":
            raise ValueError("`data` must be a target dict of kind 'rest-curve-pieces'")

        def arr(v: Any, shape: tuple) -> np.ndarray:
            return np.asarray(v, float).reshape(shape)

        pieces = tuple(RestPiece(arr(p["centre"], (3,)), arr(p["core_lo"], (3,)), arr(p["core_hi"], (3,)),
                                 arr(p["hull_lo"], (3,)), arr(p["hull_hi"], (3,)), arr(p["T"], (2, 2)),
                                 arr(p["T_inv"], (2, 2)), float(p["rho"]), float(p["q"]), arr(p["drift"], (3,)),
                                 float(p.get("q_proved", math.nan)), arr(p.get("step", [math.nan] * 3), (3,)))
                       for p in data["pieces"])
        return cls(pieces, float(data["s0_lo"]), float(data["s0_hi"]), vehicle)

    def hypothesis(self) -> str:
        """The target's statement, for a certificate's hypotheses."""
        return (f"Target: the union of {len(self.pieces)} pieces N_j = {{z in C_j : |T_inv,j g(z)|_inf <= rho_j}} "
                "along the stable two-sensor rest curve(s), g = (S(x_l) - s0*, S(x_r) - s0*), s0* a zero of F in "
                f"[{self.s0_lo!r}, {self.s0_hi!r}] (F(a) > 0 > F(b) proved). Per piece, over its hull H_j: "
                f"||T_inv M T||_inf <= q_j <= {self.q!r} < 1 for g(f(z)) = M g(z), and the total drift of an orbit "
                "(a Neumann-series bound) within H_j - C_j; so every orbit from N_j stays in H_j and converges to a "
                "rest pose (docs/proofs.md, 'The target around a rest curve (pose form)').")

    @property
    def rho(self) -> float:
        """The smallest piece rho (for printing)."""
        return min(p.rho for p in self.pieces)

    @property
    def q(self) -> float:
        """The largest piece q."""
        return max(p.q for p in self.pieces)


def _bucket_table(clo: np.ndarray, chi: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(origin (2,), bucket size (2,), table (nx, ny, k)) of piece indices per bucket of a grid over
    the cores' (x, y) bounding box (bucket size the median core width); -1 pads."""
    g0 = clo[:, :2].min(axis=0)
    g1 = chi[:, :2].max(axis=0)
    gh = np.maximum(np.median(chi[:, :2] - clo[:, :2], axis=0), 1e-9)
    nb = np.maximum(1, np.ceil((g1 - g0) / gh).astype(np.int64))
    nb = np.minimum(nb, 4096)
    gh = np.maximum((g1 - g0) / nb, 1e-300)
    lists: dict[tuple[int, int], list[int]] = {}
    for j in range(clo.shape[0]):
        # a filter only (the exact core test follows): a pair missed by rounding is a False, not an error
        a = np.clip(np.floor((clo[j, :2] - g0) / gh).astype(np.int64), 0, nb - 1)
        b = np.clip(np.floor((chi[j, :2] - g0) / gh).astype(np.int64), 0, nb - 1)
        for ix in range(a[0], b[0] + 1):
            for iy in range(a[1], b[1] + 1):
                lists.setdefault((ix, iy), []).append(j)
    k = max((len(v) for v in lists.values()), default=1)
    table = np.full((int(nb[0]), int(nb[1]), k), -1, np.int64)
    for (ix, iy), v in lists.items():
        table[ix, iy, :len(v)] = v
    return g0, gh, table


def _shift_theta(tlo: np.ndarray, thi: np.ndarray, centre: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """theta intervals shifted by the multiple k of 2 pi that brings their middle nearest
    ``centre``, outward rounded with the interval 2 pi in [TWO_PI_LO, TWO_PI_HI]."""
    with np.errstate(invalid="ignore"):
        k = np.round(np.nan_to_num(0.5 * (tlo + thi) - centre) / (2 * math.pi))
    s_lo = np.where(k >= 0, k * iv.TWO_PI_LO, k * iv.TWO_PI_HI)  # k 2 pi in [s_lo, s_hi]
    s_hi = np.where(k >= 0, k * iv.TWO_PI_HI, k * iv.TWO_PI_LO)
    shift = k != 0
    return (np.where(shift, iv.down(tlo - iv.up(s_hi)), tlo), np.where(shift, iv.up(thi - iv.down(s_lo)), thi))


# ------------------------------------------------------------------------ symbolic pieces


@functools.cache
def wheel_matrix() -> sp.Matrix:
    """B(theta), shape (3, 2), with rhs = B (v_l, v_r)^T, derived from :func:`bvtheory.model.two_sensor`.

    The general model (undefined S and F) is taken, its two readings F(S(x_l)), F(S(x_r)) replaced
    by the symbols :data:`WHEELS`; B is the Jacobian in them, and the derivation checks that B is
    free of the wheel speeds and of the position (linearity) and that rhs == B V exactly."""
    gen = two_sensor()
    xr, xl = sensor_positions()
    reads = {F_FUN(S_FUN(xl[0], xl[1])): WHEELS[0], F_FUN(S_FUN(xr[0], xr[1])): WHEELS[1]}
    rhs = gen.rhs.xreplace(reads)
    if rhs.has(F_FUN) or rhs.has(S_FUN):  # pragma: no cover - the model's structure changed
        raise AssertionError(f"the two-sensor rhs has readings other than F(S(x_l)), F(S(x_r)): {rhs.T}")
    V = sp.Matrix(WHEELS)
    B = rhs.jacobian(V)
    if B.has(*WHEELS) or B.has(X) or B.has(Y):  # pragma: no cover
        raise AssertionError(f"the two-sensor rhs is not linear in the wheel speeds: B = {B}")
    if (rhs - B * V).applyfunc(sp.expand) != sp.zeros(3, 1):  # pragma: no cover
        raise AssertionError("rhs != B V")
    return B


class _Pose:
    """g, Jg, B, F, F' of a vehicle as interval programs and float functions (compiled from sympy)."""

    def __init__(self, vehicle: Vehicle) -> None:
        from ._constants import SymbolicVehicle

        self.vehicle = vehicle
        # the written constants as symbols (values in csyms / cvals), so that sympy folds none
        sv = SymbolicVehicle(vehicle)
        csyms, self.cvals = sv.constants.symbols, list(sv.constants.values)
        S, Fl = stimulus_and_connection(sv)  # type: ignore[arg-type]
        xr, xl = sensor_positions()
        self.readings = (S(xl[0], xl[1]), S(xr[0], xr[1]))  # (S_L, S_R)
        rd = sp.Matrix(self.readings)
        Jg = rd.jacobian(sp.Matrix(STATE))
        B = wheel_matrix()
        V = sp.Matrix([Fl(r) for r in self.readings])
        rhs = two_sensor(sv).rhs  # type: ignore[arg-type]
        if (rhs - B * V).applyfunc(sp.expand) != sp.zeros(3, 1):  # pragma: no cover
            raise AssertionError("the vehicle's rhs is not B(theta) (F(S(x_l)), F(S(x_r)))^T")
        con = vehicle.connection
        self.psyms = (*con.param_symbols, *csyms)
        self.pvals = [*(float(v) for v in con.params), *self.cvals]
        Ft = sv.connection.template(con.param_symbols)
        dF = sp.diff(Ft, S_SYM)
        # F' over an argument interval from a table of enclosures on a fine partition (as the 2-D
        # interval form does): the natural extension of a many-kernel network overestimates badly
        peak = vehicle.stimulus.peak
        Fu = connection_univariate("F_pose", vehicle, Fl, (-TABLE_MARGIN * peak, (1 + TABLE_MARGIN) * peak))
        if encloses_itself(con):   # a table or a network: F's expression is not evaluable, its node is
            Ft = Fu(S_SYM)
        ins = [X, Y, THETA, DELTA, *csyms]
        self.prog_g = iv.compile([*self.readings, *Jg], ins)
        self.prog_s = iv.compile(list(self.readings), ins)
        self.prog_B = iv.compile(list(B), [THETA, D_SYM])
        self.prog_F = iv.compile([Ft], [S_SYM, *self.psyms])
        self.prog_dF = iv.compile([Fu.derivative_class(S_SYM)], [S_SYM, *self.psyms])
        self.delta, self.d = float(vehicle.delta), float(vehicle.d)
        self._np_g = sp.lambdify(ins, [*self.readings, *Jg], numpy_modules(*self.readings), cse=True)
        self._np_B = sp.lambdify([THETA, D_SYM], list(B), "numpy")
        self._np_dF = sp.lambdify([S_SYM, *self.psyms], dF, numpy_modules(dF))

    # ---------------------------------------------------------------- float
    def readings_jac(self, z: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Float readings (n, 2) and Jg (n, 2, 3) at poses z (n, 3)."""
        z = np.atleast_2d(np.asarray(z, float))
        out = self._np_g(z[:, 0], z[:, 1], z[:, 2], self.delta, *self.cvals)
        out = [np.broadcast_to(o, z.shape[:1]) for o in out]
        return np.stack(out[:2], axis=-1), np.stack(out[2:], axis=-1).reshape(-1, 2, 3)

    def wheel_matrix(self, theta: float) -> np.ndarray:
        return np.array(self._np_B(float(theta), self.d), float).reshape(3, 2)

    def dF(self, s: float) -> float:
        return float(self._np_dF(float(s), *self.pvals))

    # ---------------------------------------------------------------- interval
    def _ins(self, lo: np.ndarray, hi: np.ndarray) -> tuple[list, list]:
        n = lo.shape[0]
        ps = [np.full(n, v) for v in (self.delta, *self.cvals)]
        return [*lo.T, *ps], [*hi.T, *ps]

    def readings_iv(self, lo: np.ndarray, hi: np.ndarray, jac: bool = True) -> tuple[np.ndarray, ...]:
        """Interval readings (n, 2) lo/hi and, with ``jac``, Jg (n, 2, 3) lo/hi over boxes (n, 3)."""
        prog = self.prog_g if jac else self.prog_s
        out, _ = prog(*self._ins(lo, hi))
        slo = np.column_stack([o[0] for o in out[:2]])
        shi = np.column_stack([o[1] for o in out[:2]])
        if not jac:
            return slo, shi
        jlo = np.stack([o[0] for o in out[2:]], axis=-1).reshape(-1, 2, 3)
        jhi = np.stack([o[1] for o in out[2:]], axis=-1).reshape(-1, 2, 3)
        return slo, shi, jlo, jhi

    def B_iv(self, tlo: np.ndarray, thi: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        n = tlo.shape[0]
        d = np.full(n, self.d)
        out, _ = self.prog_B([tlo, d], [thi, d])
        return (np.stack([o[0] for o in out], axis=-1).reshape(-1, 3, 2),
                np.stack([o[1] for o in out], axis=-1).reshape(-1, 3, 2))

    def _f_iv(self, prog: iv.Program, lo: np.ndarray, hi: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        lo, hi = np.asarray(lo, float), np.asarray(hi, float)
        ps = [np.full(lo.shape, v) for v in self.pvals]
        (out,), _ = prog([lo, *ps], [hi, *ps])
        return out

    def F_iv(self, lo: Any, hi: Any) -> tuple[np.ndarray, np.ndarray]:
        return self._f_iv(self.prog_F, lo, hi)

    def dF_iv(self, lo: Any, hi: Any) -> tuple[np.ndarray, np.ndarray]:
        return self._f_iv(self.prog_dF, lo, hi)

    def sensor_error(self, lo: np.ndarray, hi: np.ndarray, s0: tuple[float, float]) -> tuple[np.ndarray, np.ndarray]:
        """An enclosure of g = S(sensors) - s0* over boxes (n, 3) for every s0* in [s0]: the
        mean-value form S(c) + Jg(box) (box - c) met with the plain interval readings."""
        slo, shi, jlo, jhi = self.readings_iv(lo, hi)
        c = 0.5 * (lo + hi)
        clo, chi = self.readings_iv(c, c, jac=False)
        dlo, dhi = iv.down(lo - c), iv.up(hi - c)
        mlo, mhi = clo, chi
        for k in range(3):
            tl, th = iv.mul((jlo[:, :, k], jhi[:, :, k]), (dlo[:, k:k + 1], dhi[:, k:k + 1]))
            mlo, mhi = iv.down(mlo + tl), iv.up(mhi + th)
        with np.errstate(invalid="ignore"):
            glo, ghi = np.fmax(slo, mlo), np.fmin(shi, mhi)
        return iv.down(glo - s0[1]), iv.up(ghi - s0[0])


_POSE: dict[tuple, _Pose] = {}


def _pose(vehicle: Vehicle) -> _Pose:
    key = (sp.srepr(vehicle.stimulus.expr), vehicle.connection.structure_key, vehicle.delta, vehicle.d,
           tuple(float(v) for v in vehicle.connection.params))
    if key not in _POSE:
        _POSE[key] = _Pose(vehicle)
    return _POSE[key]


# ------------------------------------------------------------------------ the bounds over a hull


def _subboxes(lo: np.ndarray, hi: np.ndarray, split: int) -> tuple[np.ndarray, np.ndarray]:
    """split^3 sub-boxes of each box (n, 3) covering it (end points exact): (n * split^3, 3)."""
    t = np.arange(split + 1) / split
    e = lo[:, :, None] + (hi - lo)[:, :, None] * t  # (n, 3, split + 1)
    e[:, :, 0], e[:, :, -1] = lo, hi
    idx = np.stack(np.meshgrid(*(np.arange(split),) * 3, indexing="ij"), axis=-1).reshape(-1, 3)
    ar = np.arange(3)
    slo = e[:, ar, idx]  # (n, split^3, 3)
    shi = e[:, ar, idx + 1]
    return slo.reshape(-1, 3), shi.reshape(-1, 3)


@dataclass(frozen=True)
class _Bounds:
    """Enclosures over the k sub-boxes of each of n hulls: readings S (n, k, 2), Jg (n, k, 2, 3)
    over the sub-box padded by the step bound, B (n, k, 3, 2) and F'(hull(S u [a, b])) (n, k, 2)."""

    s_lo: np.ndarray
    s_hi: np.ndarray
    j_lo: np.ndarray
    j_hi: np.ndarray
    b_lo: np.ndarray
    b_hi: np.ndarray
    d_lo: np.ndarray
    d_hi: np.ndarray


def _bounds(P: _Pose, hlo: np.ndarray, hhi: np.ndarray, s0: tuple[float, float], pad: np.ndarray,
            split: int = SPLIT) -> _Bounds:
    """Bounds over split^3 sub-boxes Hi of each hull (n, 3). For z in Hi: B(theta_z) in B(Hi),
    F'(xi) in F'(hull(S(Hi) u [a, b])) (xi between a reading of z and s0*), and the segment
    [z, f(z)] (length <= ``pad`` (n, 3) per coordinate) lies in Hi + [-pad, pad], where Jg is
    enclosed: so the mean Jbar over the segment lies in it (row-wise convexity)."""
    n = hlo.shape[0]
    with np.errstate(invalid="ignore"):
        slo, shi = _subboxes(hlo, hhi, split)
    k = split**3
    pd = np.repeat(pad, k, axis=0)
    rlo, rhi = P.readings_iv(slo, shi, jac=False)
    _, _, jlo, jhi = P.readings_iv(iv.down(slo - pd), iv.up(shi + pd))
    blo, bhi = P.B_iv(slo[:, 2], shi[:, 2])
    alo, ahi = np.fmin(rlo, s0[0]), np.fmax(rhi, s0[1])
    alo = np.where(np.isnan(rlo), np.nan, alo)
    ahi = np.where(np.isnan(rhi), np.nan, ahi)
    dlo, dhi = P.dF_iv(alo.ravel(), ahi.ravel())
    return _Bounds(rlo.reshape(n, k, 2), rhi.reshape(n, k, 2), jlo.reshape(n, k, 2, 3), jhi.reshape(n, k, 2, 3),
                   blo.reshape(n, k, 3, 2), bhi.reshape(n, k, 3, 2), dlo.reshape(n, k, 2), dhi.reshape(n, k, 2))


def _mag(lo: np.ndarray, hi: np.ndarray) -> np.ndarray:
    """Upper bounds of |v| over intervals (NaN -> inf)."""
    m = np.maximum(np.abs(lo), np.abs(hi))
    return np.where(np.isnan(m), np.inf, m)


def _step_rate(bd: _Bounds, t_lo: np.ndarray, t_hi: np.ndarray, dt: float) -> np.ndarray:
    """|B diag(F') T| times dt over each hull (max over its sub-boxes), (n, 3, 2), rounded up:
    the step f(z) - z = dt B diag(F') T u, u = T_inv g."""
    n, k = bd.b_lo.shape[:2]
    with np.errstate(invalid="ignore", over="ignore"):
        blo, bhi = bd.b_lo.reshape(n * k, 3, 2), bd.b_hi.reshape(n * k, 3, 2)
        dlo, dhi = bd.d_lo.reshape(n * k, 1, 2), bd.d_hi.reshape(n * k, 1, 2)
        bdlo, bdhi = iv.mul((blo, bhi), (dlo, dhi))
        Tl, Th = np.broadcast_to(t_lo, (n * k, 2, 2)), np.broadcast_to(t_hi, (n * k, 2, 2))
        mlo, mhi = imatmul(bdlo, bdhi, Tl, Th)
        return iv.up(dt * np.max(_mag(mlo, mhi).reshape(n, k, 3, 2), axis=1))


def _piece_numbers(bd: _Bounds, T_inv: np.ndarray, t_lo: np.ndarray, t_hi: np.ndarray,
                   dt: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(q (n,), w (n, 3), step (n, 3)) over the bounds of n hulls, rounded up.

    q = sup ||A||_inf, A = T_inv M T = I + dt T_inv Jbar B diag(F') T (T in [t_lo, t_hi], the exact
    inverse of the float T_inv), the max over the sub-boxes. Ahat = the entrywise max of |A|: then
    |u_{k+1}| <= Ahat |u_k| componentwise (u = T_inv g), so |u_k| <= Ahat^k (rho, rho)^T, and the
    steps dt B diag(F') T u_k sum to at most w rho, w = dt |B diag(F') T| (I - Ahat)^-1 (1, 1)^T
    (Neumann series; inf where Ahat's spectral radius may reach 1). ``step`` = dt |B F' T| (1, 1)^T
    bounds one step per unit rho."""
    n, k = bd.s_lo.shape[:2]
    with np.errstate(invalid="ignore", over="ignore"):
        jlo, jhi = bd.j_lo.reshape(n * k, 2, 3), bd.j_hi.reshape(n * k, 2, 3)
        blo, bhi = bd.b_lo.reshape(n * k, 3, 2), bd.b_hi.reshape(n * k, 3, 2)
        dlo, dhi = bd.d_lo.reshape(n * k, 1, 2), bd.d_hi.reshape(n * k, 1, 2)
        A = np.broadcast_to(T_inv, (n * k, 2, 2))
        Tl, Th = np.broadcast_to(t_lo, (n * k, 2, 2)), np.broadcast_to(t_hi, (n * k, 2, 2))
        # the order matters: B diag(F') T first (the turning row of B is (-1/d, 1/d), and the
        # symmetric column of T cancels it there exactly), then Jg times it, then T_inv
        bdt = imatmul(*iv.mul((blo, bhi), (dlo, dhi)), Tl, Th)
        xlo, xhi = imatmul(A, A, *imatmul(jlo, jhi, *bdt))
        xlo, xhi = iv.scale(dt, (xlo, xhi))
        eye = np.eye(2, dtype=bool)
        ylo = np.where(eye, iv.down(1.0 + xlo), xlo)
        yhi = np.where(eye, iv.up(1.0 + xhi), xhi)
        mag = _mag(ylo, yhi)  # (n k, 2, 2)
        q = np.max(iv.up(mag[:, :, 0] + mag[:, :, 1]).reshape(n, k * 2), axis=1)
        q = np.where(np.isfinite(q), q, np.inf)
        a = np.max(mag.reshape(n, k, 2, 2), axis=1)  # Ahat (n, 2, 2)
        # (I - Ahat)^-1 (1, 1)^T = (1 - a22 + a12, a21 + 1 - a11) / det, rounded up
        om11, om22 = iv.down(1.0 - a[:, 0, 0]), iv.down(1.0 - a[:, 1, 1])
        det = iv.down(iv.down(om11 * om22) - iv.up(a[:, 0, 1] * a[:, 1, 0]))
        ok = (q < 1.0) & (om11 > 0) & (om22 > 0) & (det > 0)
        num = np.stack([iv.up(iv.up(1.0 - a[:, 1, 1]) + a[:, 0, 1]),
                        iv.up(a[:, 1, 0] + iv.up(1.0 - a[:, 0, 0]))], axis=1)
        sv = np.where(ok[:, None], iv.up(num / np.where(ok, det, 1.0)[:, None]), np.inf)  # (n, 2)
        bm = _step_rate(bd, t_lo, t_hi, dt)  # (n, 3, 2)
        w = iv.up(iv.up(bm[:, :, 0] * sv[:, None, 0]) + iv.up(bm[:, :, 1] * sv[:, None, 1]))
        step = iv.up(bm[:, :, 0] + bm[:, :, 1])
    return q, np.where(np.isnan(w), np.inf, w), np.where(np.isnan(step), np.inf, step)


# ------------------------------------------------------------------------ the zero of F, rest poses


def _bracket_zero(P: _Pose, s0: float) -> tuple[float, float] | None:
    """[a, b] around the float zero crossing s0 with F(a) > 0 > F(b) proved (interval F at the
    points a and b); the narrowest of a geometric ladder of widths, or None."""
    for rel in (S0_REL, 1e-10, 1e-8, 1e-6, 1e-4):
        h = rel * max(abs(s0), 1.0)
        a, b = s0 - h, s0 + h
        flo, fhi = P.F_iv(np.array([a, b]), np.array([a, b]))
        if flo[0] > 0 and fhi[1] < 0:
            return float(a), float(b)
    return None


def _project(P: _Pose, z: np.ndarray, s0: float, iters: int = 8) -> np.ndarray:
    """Poses (n, 3) moved onto g = 0 by Gauss-Newton (minimum-norm steps)."""
    z = np.array(z, float)
    for _ in range(iters):
        s, J = P.readings_jac(z)
        g = s - s0
        step = np.einsum("nij,nj->ni", np.linalg.pinv(J), g)
        z = z - step
    return z


def _tangents(J: np.ndarray) -> np.ndarray:
    """Unit tangents (n, 3) of the rest curve: the kernel of Jg (cross product of its rows)."""
    t = np.cross(J[:, 0], J[:, 1])
    return t / np.linalg.norm(t, axis=1, keepdims=True)


def _m_star(P: _Pose, z: np.ndarray, s0: float) -> np.ndarray:
    """M at a rest pose (float): I + dt-free part K = Jg B diag(F'(s0)) (n, 2, 2); M = I + dt K."""
    _, J = P.readings_jac(z)
    B = np.stack([P.wheel_matrix(t) for t in z[:, 2]])
    return np.einsum("nij,njk->nik", J, B) * P.dF(s0)


def _jordan(M: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The real Jordan basis T (columns scaled to max 1) and the eigenvalues of a 2 x 2 matrix."""
    ev, V = np.linalg.eig(M)
    if np.iscomplexobj(ev) and abs(ev[0].imag) > 1e-12 * max(abs(ev[0]), 1e-300):
        T = np.column_stack([V[:, 0].real, V[:, 0].imag])
    else:
        ev, V = ev.real, V.real
        T = V if abs(np.linalg.det(V)) > 1e-8 else np.eye(2)
    return T / np.max(np.abs(T), axis=0, keepdims=True), ev


# ------------------------------------------------------------------------ pieces


def _core_half(J: np.ndarray, scale: float = 1.0) -> np.ndarray:
    """Core half-widths (n, 3) at poses with reading Jacobians J (n, 2, 3), times ``scale``."""
    return scale * (CORE_ALONG * np.abs(_tangents(J)) + CORE_ACROSS)


def _prove_piece(P: _Pose, zc: np.ndarray, s0: tuple[float, float], dt: float, domain: tuple | None,
                 scale: float = 1.0) -> tuple[RestPiece | None, str]:
    """The best proved piece around the rest pose ``zc`` (3,) with the core half-widths
    :func:`_core_half` times ``scale``, or (None, why)."""
    zf = float(0.5 * (s0[0] + s0[1]))
    K = _m_star(P, zc[None], zf)[0]
    T0, ev = _jordan(np.eye(2) + dt * K)
    if max(abs(complex(e)) for e in np.atleast_1d(ev)) >= 1:
        return None, "unstable"
    _, J = P.readings_jac(zc[None])
    h = _core_half(J, scale)[0]
    clo, chi = iv.down(zc - h), iv.up(zc + h)
    rhos = np.array(RHO_GRID)
    best: RestPiece | None = None
    best_area = 0.0
    for aspect in ASPECTS:
        T = T0 * np.array([1.0, aspect])
        T_inv = np.linalg.inv(T)
        tlo, thi, ok = inverse_enclosure(T_inv[None])
        if not ok[0]:
            continue
        tlo, thi = tlo[0], thi[0]
        with np.errstate(all="ignore"):
            bd0 = _bounds(P, clo[None], chi[None], s0, np.zeros((1, 3)))
            q0, w0, st0 = _piece_numbers(bd0, T_inv, tlo, thi, dt)
            if not q0[0] < Q_MAX:
                continue
            m = iv.up(rhos[:, None] * w0)  # margins (n, 3)
            pad = iv.up(rhos[:, None] * st0)
            hlo, hhi = iv.down(clo - m), iv.up(chi + m)
            bd = _bounds(P, hlo, hhi, s0, pad)
            q, w, st = _piece_numbers(bd, T_inv, tlo, thi, dt)
            # claimed q with slack for an independent re-check; rho proved for the claim
            qc = iv.up(q + Q_SLACK * (1.0 - q))
            fit = np.min(np.where(w > 0, m / w, np.inf), axis=1)  # rho with w rho <= m
            ok_r = (q < 1) & (qc <= Q_MAX) & np.isfinite(fit)
            if domain is not None:
                ok_r &= np.all((hlo[:, :2] >= domain[0][:2]) & (hhi[:, :2] <= domain[1][:2]), axis=1)
        for i in np.flatnonzero(ok_r)[::-1]:
            rho = float(iv.down(np.array([min(rhos[i], fit[i]) * (1 - Q_SLACK)]))[0])
            drift = iv.up(rho * w[i])
            stp = iv.up(rho * st[i])
            if not (np.all(drift <= m[i]) and np.all(stp <= pad[i])):
                continue
            area = abs(np.linalg.det(0.5 * (tlo + thi))) * rho**2
            if area > best_area:
                best_area = area
                best = RestPiece(zc.copy(), clo, chi, hlo[i], hhi[i], 0.5 * (tlo + thi), T_inv, rho,
                                 float(max(qc[i], q[i])), drift, float(q[i]), pad[i].copy())
            break
    if best is None:
        return None, "no radius proves"
    return best, ""


def _dense_curve(P: _Pose, pts: np.ndarray, heads: np.ndarray, closed: bool, s0: float, spacing: np.ndarray
                 ) -> np.ndarray:
    """The rest curve through the poses (points, headings), theta unwrapped, resampled so that
    consecutive poses differ by at most ``spacing`` (3,) per coordinate, projected onto g = 0."""
    z = np.column_stack([pts, np.unwrap(heads)])
    if closed and len(z) > 1:
        end = z[0].copy()
        end[2] += np.round((z[-1, 2] - z[0, 2]) / (2 * np.pi)) * 2 * np.pi
        z = np.vstack([z, end])
    out = [z[:1]]
    for a, b in zip(z[:-1], z[1:]):
        n = max(1, int(np.ceil(np.max(np.abs(b - a) / spacing))))
        t = (np.arange(1, n + 1) / n)[:, None]
        out.append(a + t * (b - a))
    dense = np.vstack(out)
    return _project(P, dense, s0)


def _next_centre(dense: np.ndarray, i: int, half: np.ndarray) -> int:
    """The last pose after ``i`` on a dense curve (n, 3) within PIECE_STEP of the core half-widths
    ``half`` (3,) of the piece at i (so that neighbouring cores overlap by at least half)."""
    n = len(dense)
    j = i + 1
    while j < n - 1 and np.all(np.abs(dense[j + 1] - dense[i]) <= PIECE_STEP * half):
        j += 1
    return j


def prove_pose_target(vehicle: Vehicle, dt: float, domain_lo: np.ndarray, domain_hi: np.ndarray, *,
                      attractor: Any = None) -> tuple[PoseTarget | None, str]:
    """(target, "") or (None, reason) when there is no stable rest curve in the domain / nothing proves.

    Parameters
    ----------
    vehicle : Vehicle
    dt : float
        The Euler step.
    domain_lo, domain_hi : ndarray, shape (3,)
        The prover's domain in (x, y, theta); pieces whose hull leaves its (x, y) part are dropped.
    attractor : Attractor, optional
        ``bv.attractor(vehicle, "two-sensor")`` if already computed (its curves seed the pieces).

    Examples
    --------
    >>> import bvtheory as bv, numpy as np
    >>> veh = bv.Vehicle(bv.inverse_square(), bv.linear(s0=3.0))
    >>> lo, hi = np.array([0.5, -0.5, -np.pi]), np.array([2.0, 0.5, np.pi])   # near (r*, 0)
    >>> tg, why = prove_pose_target(veh, 0.05, lo, hi)
    >>> len(tg.pieces) > 2, tg.q < 1, bool(tg.contains(tg.pieces[0].centre - 1e-6, tg.pieces[0].centre + 1e-6)[0])
    (True, True, True)
    """
    from .._attractor import attractor as find_attractor

    if not isinstance(vehicle, Vehicle):
        raise TypeError(f"`vehicle` must be a Vehicle, got {type(vehicle).__name__}")
    dt = float(dt)
    if not (math.isfinite(dt) and dt > 0):
        raise ValueError(f"`dt` must be a finite number > 0, got {dt!r}")
    dlo, dhi = np.asarray(domain_lo, float).reshape(3), np.asarray(domain_hi, float).reshape(3)
    att = find_attractor(vehicle, "two-sensor") if attractor is None else attractor
    if att.kind != "curve" or att.s0 is None:
        return None, f"no two-sensor rest curve to reach ({att.reason})"
    P = _pose(vehicle)
    s0 = _bracket_zero(P, float(att.s0))
    if s0 is None:
        return None, f"the zero of F near s0 = {att.s0:.6g} could not be enclosed by a proved sign change"
    pieces: list[RestPiece] = []
    counts = {"unstable": 0, "no radius proves": 0, "outside": 0}
    zf = float(att.s0)
    for pts, heads, closed in zip(att.curves, att.curve_headings, att.closed):
        if len(pts) == 0:
            continue
        spacing = np.full(3, 0.25 * PIECE_STEP * CORE_ACROSS * CORE_SCALES[-1])
        dense = _dense_curve(P, pts, heads, bool(closed), zf, spacing)
        _, J = P.readings_jac(dense)
        i = 0
        while i < len(dense):
            zc = dense[i].copy()
            zc[2] = float(np.mod(zc[2] + np.pi, 2 * np.pi) - np.pi)
            scale = CORE_SCALES[-1]
            if not (np.all(zc[:2] > dlo[:2]) and np.all(zc[:2] < dhi[:2])):
                counts["outside"] += 1
            else:
                for scale in CORE_SCALES:  # the largest core that proves
                    piece, why = _prove_piece(P, zc, s0, dt, (dlo, dhi), scale)
                    if piece is not None:
                        pieces.append(piece)
                        break
                else:
                    counts[why] += 1
            if i == len(dense) - 1:
                break
            i = _next_centre(dense, i, _core_half(J[i:i + 1], scale)[0])
    if not pieces:
        return None, ("no piece of the rest curve could be proved ("
                      + ", ".join(f"{v} {k}" for k, v in counts.items() if v) + ")")
    return PoseTarget(tuple(pieces), s0[0], s0[1], vehicle), ""
