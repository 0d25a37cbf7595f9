r"""A proved target around the two-sensor vehicle's rest *curve* on the full pose (x, y, theta).

For a non-radial stimulus the two-sensor rest poses (both sensors read a zero s0* of F) form
curves in (x, y, theta). Every point of such a curve is a fixed point of the Euler map
f(z) = z + dt rhs(z), and the tangent of the curve is an eigenvector of Df with eigenvalue 1: f
is *not* a contraction near the curve, so the 2-D argument (Banach on a box around one fixed
point, :mod:`bvtheory._basin_proof`) does not apply. Instead the *sensor error*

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
polar form; pi o f = R o pi with R the reduced map (:func:`bvtheory._reduced.reduced_map`).
Differentiating g o f = (M g) at z* (g(z*) = 0): Jg Df = M* Jg, i.e. Dh Dpi Df = M* Dh Dpi, and
Dpi Df = DR Dpi, so Dh DR Dpi = M* Dh Dpi; Dpi is onto, so Dh DR = M* Dh, and where h is a local
diffeomorphism (Dh invertible: the two sensors' readings move independently in (r, alpha)),
M* = Dh DR Dh^-1 has the eigenvalues of the reduced map's Jacobian at (r*, 0).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np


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
        Proved bound of ||T_inv M T||_inf over H (< 1).
    drift : ndarray, shape (3,)
        Proved bound of the total displacement of an orbit from N (<= hull - core per side).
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

    def to_dict(self) -> dict:
        def fl(a: Any) -> list:
            return np.asarray(a, float).tolist()

        return {"centre": fl(self.centre), "core_lo": fl(self.core_lo), "core_hi": fl(self.core_hi),
                "hull_lo": fl(self.hull_lo), "hull_hi": fl(self.hull_hi), "T": fl(self.T),
                "T_inv": fl(self.T_inv), "rho": float(self.rho), "q": float(self.q), "drift": fl(self.drift)}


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
    _checker: Any = None

    def contains(self, lo: np.ndarray, hi: np.ndarray) -> np.ndarray:
        """Whether each box (n, 3) (theta unwrapped, any 2 pi shift) lies inside some piece's N.

        Rigorous (interval g); candidate (box, piece) pairs are found by core containment first."""
        raise NotImplementedError

    def to_dict(self) -> dict:
        """JSON-safe, exact float reprs: the certificate's ``"target"`` entry."""
        return {"kind": "rest-curve-pieces", "s0_lo": float(self.s0_lo), "s0_hi": float(self.s0_hi),
                "pieces": [p.to_dict() for p in self.pieces]}

    @property
    def rho(self) -> float:
        """The smallest piece rho (for printing)."""
        return min(p.rho for p in self.pieces)

    @property
    def q(self) -> float:
        """The largest piece q."""
        return max(p.q for p in self.pieces)


def prove_pose_target(vehicle: Any, dt: float, domain_lo: np.ndarray, domain_hi: np.ndarray, *,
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
        ``bv.attractor(vehicle, "two-sensor")`` if already computed.
    """
    raise NotImplementedError
