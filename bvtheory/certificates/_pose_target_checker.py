r"""An independent arb re-check of a pose target (:class:`bvtheory.proofs._pose_target.PoseTarget`).

Nothing of the prover's NumPy code is used: from the target's vehicle (:meth:`bvtheory.Vehicle.from_dict`)
and the general symbolic two-sensor model of :mod:`bvtheory.model` this module composes

* the readings S(x_l), S(x_r) at the model's sensor positions and their Jacobian Jg in (x, y, theta)
  (the stimulus's written constants as symbols, :mod:`bvtheory.certificates._written`);
* the wheel matrix B(theta) as the derivatives of the model's rhs in its two applied readings
  F(S(x_l)), F(S(x_r)) (by sympy differentiation, checked linear: the second derivatives vanish);
* F and F' from the connection's expression (through the basin checker's arb table of it,
  :class:`bvtheory.certificates._connection_table.ConnectionTable`),

evaluates them in python-flint ``arb`` ball arithmetic (arb's enclosures are proved, elementary
functions included): the readings and their Jacobian as a ball tape of the basin checker
(:mod:`bvtheory.certificates._tapes` on :class:`bvtheory.certificates._balls.PyProgram`: products,
quotients and powers of wide balls by their end values, as interval arithmetic does), the wheel
matrix by :func:`bvtheory.certificates.compile_arb`, and the matrix products below as interval
products (:func:`bvtheory.certificates._arb.interval_mul`). A midpoint-radius product of two wide
balls counts the product of the radii and both cross terms in full: on a wide hull its q was about
1e-3 above the interval bound (0.98971 against 0.98840 on the same sub-boxes), enough to refuse a
genuine claim. Per piece, over :data:`CHECK_SPLIT`^3 sub-boxes of its hull H, it recomputes:

1. q = max ||I + dt T_inv Jg(Hi + pad) (B(Hi) diag F'(hull(S(Hi) u [a, b])) T)||_inf with T the exact
   inverse of the stated float T_inv (in arb) must be at most the claimed q < 1;
2. the one-step bound rho dt |B F' T| (1, 1)^T must be at most the claimed ``step`` (the padding used);
3. the drift rho dt |B F' T| (I - Ahat)^-1 (1, 1)^T must be at most the margin core - hull on each side;
4. F(a) > 0 > F(b) for the stated [a, b] = [s0_lo, s0_hi].

:func:`arb_contains` re-checks that a box lies in some piece's N (the checker of a pose basin
certificate needs it for every cell labelled as entering the target).
"""

from __future__ import annotations

import functools
import json
import math
from typing import Any

import sympy as sp

from ._arb import compile_arb, interval_mul, load_flint
from ._balls import PyProgram
from ._connection_table import ConnectionTable
from ._tapes import compile_tape
from ._written import of_expressions

#: Sub-boxes per side of a hull in the re-check.
CHECK_SPLIT = 5
#: Working precision (bits) of the re-check.
PRECISION = 64
#: Bisection depth of a box in :func:`arb_contains` when one evaluation is too wide.
CONTAINS_DEPTH = 3


class _ArbPose:
    """g, Jg, B, F, F' of a vehicle in arb, composed from the model here."""

    def __init__(self, vehicle_json: str) -> None:
        from ..model import DELTA, F_FUN, S_FUN, STATE, THETA, sensor_positions, two_sensor
        from ..model import D as D_SYM
        from ..stimulus import X, Y
        from ..vehicle import Vehicle

        vehicle = Vehicle.from_dict(json.loads(vehicle_json))
        self.arb = load_flint().arb
        xr, xl = sensor_positions()
        gen = two_sensor().rhs
        atoms = [F_FUN(S_FUN(xl[0], xl[1])), F_FUN(S_FUN(xr[0], xr[1]))]
        cols = [[sp.diff(e, a) for e in gen] for a in atoms]
        second = [sp.diff(e, a, b) for e in gen for a in atoms for b in atoms]
        if any(sp.simplify(s) != 0 for s in second) or any(c.has(F_FUN) or c.has(S_FUN) for col in cols for c in col):
            raise ValueError("the two-sensor rhs is not linear in its readings F(S(x_l)), F(S(x_r))")
        B = [[cols[j][i] for j in range(2)] for i in range(3)]  # 3 x 2
        u, v = sp.Dummy("u", real=True), sp.Dummy("v", real=True)
        w = of_expressions([vehicle.stimulus.expr])   # its constants as symbols: sympy folds none of them
        S = sp.Lambda((u, v), w.symbolic(vehicle.stimulus.expr).xreplace({X: u, Y: v}))
        reads = [S(xl[0], xl[1]), S(xr[0], xr[1])]
        jac = [sp.diff(r, s) for r in reads for s in STATE]
        with load_flint().ctx.workprec(PRECISION):
            self.delta, self.d = self.arb(float(vehicle.delta)), self.arb(float(vehicle.d))
            # the readings and Jg as a ball tape: interval products and powers of wide balls
            tape = compile_tape([*reads, *jac], list(STATE), [DELTA, *w.symbols])
            self._g = PyProgram(tape, [self.delta, *(self.arb(float(c)) for c in w.values)])
            self._B = compile_arb([e for row in B for e in row], [THETA, D_SYM])
            # F and F' from the basin checker's own table of the connection (pieces of width 2^-10)
            self.table = ConnectionTable(vehicle.connection, vehicle.stimulus.peak)
        #: the expressions evaluated, by program
        self.exprs = {"readings": [*reads, *jac], "wheels": [e for row in B for e in row], "F": self.table.exprs}

    def box(self, lo: Any, hi: Any) -> list:
        return [self.arb.union(self.arb(float(a)), self.arb(float(b))) for a, b in zip(lo, hi)]

    def readings(self, z: list) -> tuple[list, list]:
        out = self._g(z)
        return out[:2], [out[2:5], out[5:8]]

    def wheels(self, theta: Any) -> list:
        b = self._B(theta, self.d)
        return [b[0:2], b[2:4], b[4:6]]

    def F(self, s: Any) -> tuple[Any, Any]:
        return self.table.value(s), self.table.derivative(s)


@functools.lru_cache(maxsize=8)
def _arb_pose(vehicle_json: str) -> _ArbPose:
    return _ArbPose(vehicle_json)


def _key(vehicle_dict: dict) -> str:
    return json.dumps(vehicle_dict, sort_keys=True)


def _inverse(arb: Any, A: list) -> list | None:
    """The exact inverse of a 2 x 2 float matrix, in arb (None if it may be singular)."""
    a, b, c, d = (arb(float(A[i][j])) for i in (0, 1) for j in (0, 1))
    det = a * d - b * c
    if det.contains(0):
        return None
    return [[d / det, -b / det], [-c / det, a / det]]


def _mm(A: list, B: list) -> list:
    """The matrix product of two matrices of balls, each product an interval product."""
    return [[sum((interval_mul(A[i][k], B[k][j]) for k in range(1, len(B))), interval_mul(A[i][0], B[0][j]))
             for j in range(len(B[0]))] for i in range(len(A))]


def _up(x: Any) -> float:
    """A float >= every point of the ball x (inf if not finite)."""
    if not x.is_finite():
        return math.inf
    v = float(x.upper())
    return v if v >= x.upper() else math.nextafter(v, math.inf)


def _piece_failures(P: _ArbPose, piece: dict, s0: tuple[Any, Any], dt: float, j: int) -> list[str]:
    arb = P.arb
    fails: list[str] = []
    T_inv = piece["T_inv"]
    rho = float(piece["rho"])
    q_claim = float(piece["q"])
    Tt = _inverse(arb, T_inv)
    if Tt is None:
        return [f"piece {j}: T_inv may be singular"]
    A = [[arb(float(T_inv[i][k])) for k in range(2)] for i in range(2)]
    clo, chi = piece["core_lo"], piece["core_hi"]
    hlo, hhi = piece["hull_lo"], piece["hull_hi"]
    pad = [float(v) for v in piece["step"]]
    if not all(hlo[i] <= clo[i] <= chi[i] <= hhi[i] for i in range(3)):
        return [f"piece {j}: the hull does not contain the core"]
    if not (0 < rho and q_claim < 1 and all(math.isfinite(p) and p >= 0 for p in pad)):
        return [f"piece {j}: rho, q or step out of range"]
    n = CHECK_SPLIT
    edges = [[hlo[i] + (hhi[i] - hlo[i]) * k / n for k in range(n + 1)] for i in range(3)]
    for i in range(3):
        edges[i][0], edges[i][-1] = hlo[i], hhi[i]
    q_max = arb(0)
    ahat = [[arb(0), arb(0)], [arb(0), arb(0)]]
    bdt_max = [[arb(0), arb(0)] for _ in range(3)]
    one = arb(1)
    for ix in range(n):
        for iy in range(n):
            for it in range(n):
                lo = [edges[0][ix], edges[1][iy], edges[2][it]]
                hi = [edges[0][ix + 1], edges[1][iy + 1], edges[2][it + 1]]
                z = P.box(lo, hi)
                zp = [z[i] + arb(0, pad[i]) for i in range(3)]
                reads, _ = P.readings(z)
                _, J = P.readings(zp)
                Bm = P.wheels(z[2])
                D = [P.F(arb.union(r, arb.union(s0[0], s0[1])))[1] for r in reads]
                BD = [[interval_mul(Bm[i][k], D[k]) for k in range(2)] for i in range(3)]
                BDT = _mm(BD, Tt)  # first: the turning row of B cancels in T's symmetric column
                X = _mm(A, _mm(J, BDT))
                Y = [[(one if i == k else arb(0)) + dt * X[i][k] for k in range(2)] for i in range(2)]
                for i in range(2):
                    row = Y[i][0].abs_upper() + Y[i][1].abs_upper()
                    q_max = q_max.max(row)
                    for k in range(2):
                        ahat[i][k] = ahat[i][k].max(Y[i][k].abs_upper())
                for i in range(3):
                    for k in range(2):
                        bdt_max[i][k] = bdt_max[i][k].max(BDT[i][k].abs_upper())
    if not q_max < 1:
        fails.append(f"piece {j}: the re-checked q = {_up(q_max):.6g} is not below 1")
    if not q_max <= arb(q_claim):
        fails.append(f"piece {j}: the re-checked q = {_up(q_max):.6g} exceeds the claimed {q_claim!r}")
    if fails:
        return fails
    step = [dt * rho * (bdt_max[i][0] + bdt_max[i][1]) for i in range(3)]
    if not all(step[i] <= arb(pad[i]) for i in range(3)):
        fails.append(f"piece {j}: the one-step bound {[_up(s) for s in step]} exceeds the stated step {pad}")
    om11, om22 = one - ahat[0][0], one - ahat[1][1]
    det = om11 * om22 - ahat[0][1] * ahat[1][0]
    if not (om11 > 0 and om22 > 0 and det > 0):
        return [*fails, f"piece {j}: the Neumann series of |A| may diverge"]
    sv = [(om22 + ahat[0][1]) / det, (ahat[1][0] + om11) / det]
    drift = [dt * rho * (bdt_max[i][0] * sv[0] + bdt_max[i][1] * sv[1]) for i in range(3)]
    for i in range(3):
        low = arb(float(clo[i])) - arb(float(hlo[i]))
        high = arb(float(hhi[i])) - arb(float(chi[i]))
        if not (drift[i] <= low and drift[i] <= high):
            fails.append(f"piece {j}: the drift bound {_up(drift[i]):.6g} in coordinate {i} exceeds the margin "
                         f"{min(float(clo[i]) - float(hlo[i]), float(hhi[i]) - float(chi[i])):.6g}")
    return fails


def verify_pose_target(target: dict, vehicle_dict: dict, dt: float) -> list[str]:
    """Re-check a target dict (``PoseTarget.to_dict()``); returns failure reasons ([] = confirmed).

    Parameters
    ----------
    target : dict
        ``{"kind": "rest-curve-pieces", "s0_lo", "s0_hi", "pieces": [...]}``.
    vehicle_dict : dict
        ``Vehicle.to_dict()``.
    dt : float
        The Euler step the target was proved for.
    """
    if not isinstance(target, dict) or target.get("kind") != "rest-curve-pieces":
        return ["the target is not of kind 'rest-curve-pieces'"]
    try:
        P = _arb_pose(_key(vehicle_dict))
    except (ValueError, TypeError, KeyError) as exc:
        return [f"the vehicle could not be rebuilt: {exc}"]
    flint = load_flint()
    arb = P.arb
    fails: list[str] = []
    dt = float(dt)
    with flint.ctx.workprec(PRECISION):
        a, b = arb(float(target["s0_lo"])), arb(float(target["s0_hi"]))
        if not (P.F(a)[0] > 0 and P.F(b)[0] < 0):
            fails.append(f"[s0_lo, s0_hi] = [{target['s0_lo']!r}, {target['s0_hi']!r}] does not bracket a "
                         "zero of F (F(a) > 0 > F(b) not confirmed)")
        pieces = target.get("pieces") or []
        if not pieces:
            fails.append("the target has no pieces")
        for j, piece in enumerate(pieces):
            fails.extend(_piece_failures(P, piece, (a, b), dt, j))
    return fails


def _in_piece(P: _ArbPose, piece: dict, s0: tuple[Any, Any], lo: list, hi: list, depth: int) -> bool:
    arb = P.arb
    clo, chi = piece["core_lo"], piece["core_hi"]
    if not all(clo[i] <= lo[i] and hi[i] <= chi[i] for i in range(3)):
        return False
    rho = arb(float(piece["rho"]))
    A = piece["T_inv"]
    reads, _ = P.readings(P.box(lo, hi))
    g = [arb.union(r - s0[0], r - s0[1]) for r in reads]
    if all(abs(arb(float(A[i][0])) * g[0] + arb(float(A[i][1])) * g[1]) <= rho for i in range(2)):
        return True
    if depth <= 0:
        return False
    k = max(range(3), key=lambda i: (hi[i] - lo[i]) / max(chi[i] - clo[i], 1e-300))
    mid = 0.5 * (lo[k] + hi[k])
    a_hi, b_lo = list(hi), list(lo)
    a_hi[k], b_lo[k] = mid, mid
    return _in_piece(P, piece, s0, lo, a_hi, depth - 1) and _in_piece(P, piece, s0, b_lo, hi, depth - 1)


def arb_contains(target: dict, vehicle_dict: dict, dt: float, lo: Any, hi: Any) -> bool:
    """Whether the box [lo, hi] (3,) lies inside some piece's N, in arb (bisected up to
    :data:`CONTAINS_DEPTH` times where one evaluation is too wide). theta is shifted by the multiple
    of 2 pi nearest each piece's core centre; the shift is applied in arb, with 2 pi enclosed.
    ``dt`` is not used (N is defined by g alone; that orbits from N come to rest for this dt is
    :func:`verify_pose_target`'s part); it is kept as in the published interface."""
    del dt
    P = _arb_pose(_key(vehicle_dict))
    flint = load_flint()
    arb = P.arb
    lo = [float(v) for v in lo]
    hi = [float(v) for v in hi]
    with flint.ctx.workprec(PRECISION):
        a, b = arb(float(target["s0_lo"])), arb(float(target["s0_hi"]))
        two_pi = 2 * arb.pi()
        for piece in target["pieces"]:
            c = 0.5 * (piece["core_lo"][2] + piece["core_hi"][2])
            k = round((0.5 * (lo[2] + hi[2]) - c) / (2 * math.pi))
            if k:
                t_lo = (arb(lo[2]) - k * two_pi)
                t_hi = (arb(hi[2]) - k * two_pi)
                lo_s = [lo[0], lo[1], math.nextafter(float(t_lo.lower()), -math.inf)]
                hi_s = [hi[0], hi[1], math.nextafter(float(t_hi.upper()), math.inf)]
            else:
                lo_s, hi_s = lo, hi
            if _in_piece(P, piece, (a, b), lo_s, hi_s, CONTAINS_DEPTH):
                return True
    return False
