r"""One-step claims of a version-2 certificate, checked in ball arithmetic (the Python reference).

A cell's edge is stored step by step: for j = 1..k, f^j(X) lies in the box E_j and, where the
frame is in use (``mv``), in the parallelepiped P_j = {c_j + A_j u : u in R_j}; E_0 is the cell X,
P_0 the cell with c_0 its midpoint and A_0 = I. With S_{j-1} = E_{j-1} cap P_{j-1} (a step
without a frame has P = E: c the box's midpoint, A = I), each step claims

.. math:: f(S_{j-1}) \subset E_j \cap P_j \pmod{2\pi \text{ in the angle}},

and all of them together give f^j(X) in E_j cap P_j by induction: every step is checked alone
(the steps of all cells are independent). For a piece U of R_{j-1} (at first U = R_{j-1}) with
points z = c + A u, u in U, and m the point c + A mid(U) (c itself for the whole of R_{j-1}):

* H = hull((c + A U) cap E_{j-1}, m) holds the segments from m to every z of the piece;
* the interval form on H gives an enclosure of f(H) and the interval Jacobian J = [Df(H)];
* mean-value form: f(z) in f(m) + (J A)(u - mid U) (f(m) by the plain form at the point, on the
  atan2 lift chosen for H, so that f is continuous on H), intersected with f(H);
* the frame claim: [A_j^-1](f(m) + 2 pi s e_angle - c_j) + ([A_j^-1] J A)(U - mid U) must lie in
  R_j, [A_j^-1] an arb enclosure of the exact inverse of the float matrix A_j, s the integer that
  brings the image's angle to the claim's lift;
* the box claim: the enclosure (intersected with c_j + A_j R'_j) must lie in E_j, modulo 2 pi.

Where H may hold the source (atan2 on the whole circle) there is no mean-value form: only a
frameless claim can be checked, by the plain image. A piece that does not fit is split in two
along its widest direction (the union of the pieces' images encloses the image), up to
:data:`STEP_DEPTH` halvings and :data:`STEP_PIECES` pieces per step; a piece whose midpoint lies
in E_{j-1} and maps certainly outside the claim (every lift) refutes it at once.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Any

import numpy as np

from . import _balls as B
from ._ball_map import BallMap, finite

#: Halvings of one step's frame box at most, and pieces per step at most.
STEP_DEPTH = 24
STEP_PIECES = 256
#: Outcomes of a step.
OK, FAILED, REFUTED = 0, 1, 2


def ball(lo: float, hi: float) -> Any:
    arb = B.flint().arb
    return arb(float(lo)) if lo == hi else arb.union(arb(float(lo)), arb(float(hi)))


def inside(x: Any, lo: float, hi: float) -> bool:
    return bool(x.lower() >= lo) and bool(x.upper() <= hi)


def outside(x: Any, lo: float, hi: float) -> bool:
    return bool(x.upper() < lo) or bool(x.lower() > hi)


def inverse(A: np.ndarray) -> list[list[Any]] | None:
    """An arb enclosure of the exact inverse of the float matrix A (2 x 2 or 3 x 3) by cofactors;
    None where its determinant may be 0."""
    arb = B.flint().arb
    d = A.shape[0]
    M = [[arb(float(A[i, j])) for j in range(d)] for i in range(d)]
    if d == 2:
        det = M[0][0] * M[1][1] - M[0][1] * M[1][0]
        adj = [[M[1][1], -M[0][1]], [-M[1][0], M[0][0]]]
    else:
        cof = [[M[(i + 1) % 3][(j + 1) % 3] * M[(i + 2) % 3][(j + 2) % 3]
                - M[(i + 1) % 3][(j + 2) % 3] * M[(i + 2) % 3][(j + 1) % 3] for j in range(3)] for i in range(3)]
        det = M[0][0] * cof[0][0] + M[0][1] * cof[0][1] + M[0][2] * cof[0][2]
        adj = [[cof[j][i] for j in range(3)] for i in range(3)]
    if det.contains(0) or not det.is_finite():
        return None
    return [[adj[i][j] / det for j in range(d)] for i in range(d)]


def matvec(M: Sequence[Sequence[Any]], v: Sequence[Any], interval: bool = True) -> list[Any]:
    mul = B.imul if interval else (lambda a, b: a * b)
    out = []
    for row in M:
        acc = mul(row[0], v[0])
        for a, b in zip(row[1:], v[1:]):
            acc = acc + mul(a, b)
        out.append(acc)
    return out


def matmul(M: Sequence[Sequence[Any]], N: Sequence[Sequence[Any]]) -> list[list[Any]]:
    d = len(N[0])
    return [[sum((M[i][k] * N[k][j] for k in range(1, len(N))), M[i][0] * N[0][j]) for j in range(d)]
            for i in range(len(M))]


class StepChecker:
    """Checks the step claims of one certificate's cells with a :class:`BallMap` (module doc)."""

    def __init__(self, bmap: BallMap) -> None:
        self.m = bmap
        self.arb = bmap.arb
        self.dim = bmap.dim
        self.p = self.dim - 1              # the angle is the last coordinate
        self.two_pi = bmap.two_pi
        self.pieces = 0                    # pieces evaluated (statistics)
        # r' = hypot(X, Y) >= 0 in both forms of the (r, alpha) map; a ball of [0, u] is stored as
        # mid +- rad with rad rounded up (30 bits), so its lower end may sit u 2^-30 below 0
        self.nonneg = (0,) if getattr(bmap, "coordinates", None) == "r-alpha" else ()

    # ------------------------------------------------------------------ frames
    def frame(self, E_lo: np.ndarray, E_hi: np.ndarray, c: np.ndarray, A: np.ndarray, R_lo: np.ndarray,
              R_hi: np.ndarray, mv: bool) -> tuple[list[float], np.ndarray, list[Any]]:
        """(c, A, R) of a step's frame: the stored one where it is in use, else the box frame."""
        arb = self.arb
        if not mv:
            cc = [0.5 * (float(a) + float(b)) for a, b in zip(E_lo, E_hi)]
            R = [arb.union(arb(float(a)) - cc[i], arb(float(b)) - cc[i]) for i, (a, b) in enumerate(zip(E_lo, E_hi))]
            return cc, np.eye(self.dim), R
        return [float(v) for v in c], np.asarray(A, float), [ball(a, b) for a, b in zip(R_lo, R_hi)]

    # ------------------------------------------------------------------ one step
    def check_step(self, prev: tuple, claim: tuple) -> tuple[int, str]:
        """(outcome, reason) of the claim f(E_{j-1} cap P_{j-1}) in E_j cap P_j (module doc).
        ``prev`` and ``claim`` are (E_lo, E_hi, c, A, R_lo, R_hi, mv) of steps j - 1 and j."""
        E_lo, E_hi = prev[0], prev[1]
        c, A, R = self.frame(*prev)
        Ej_lo, Ej_hi, cj, Aj, Rj_lo, Rj_hi, mvj = claim
        Ainv = None
        if mvj:
            Ainv = inverse(np.asarray(Aj, float))
            if Ainv is None:
                return FAILED, "its frame matrix A_j may be singular"
        E = [ball(a, b) for a, b in zip(E_lo, E_hi)]
        stack: list[tuple[list[Any], int]] = [(R, 0)]
        n = 0
        why = ""
        while stack:
            U, depth = stack.pop()
            n += 1
            out, why = self._piece(E, c, A, U, depth == 0, claim, Ainv)
            if out == OK:
                continue
            refuted = self._refute(E, c, A, U, claim, Ainv)
            if refuted:
                return REFUTED, refuted
            if depth >= STEP_DEPTH or n + len(stack) >= STEP_PIECES:
                return FAILED, why + (f" (on a piece after {depth} halvings)" if depth else "")
            stack.extend((half, depth + 1) for half in self._halves(U, A))
        self.pieces += n
        return OK, ""

    def _halves(self, U: list[Any], A: np.ndarray) -> list[list[Any]]:
        arb = self.arb
        ext = [float(U[k].rad()) * float(np.max(np.abs(A[:, k]))) for k in range(self.dim)]
        k = int(np.argmax(ext))
        lo, hi = U[k].lower(), U[k].upper()
        mid = arb(U[k].mid())
        a, b = list(U), list(U)
        a[k], b[k] = arb.union(lo, mid), arb.union(mid, hi)
        return [a, b]

    def _piece(self, E: list[Any], c: list[float], A: np.ndarray, U: list[Any], top: bool, claim: tuple,
               Ainv: list[list[Any]] | None) -> tuple[int, str]:
        arb, d, p = self.arb, self.dim, self.p
        Ej_lo, Ej_hi, cj, Aj, Rj_lo, Rj_hi, mvj = claim
        Ab = [[arb(float(A[i, k])) for k in range(d)] for i in range(d)]
        cb = [arb(v) for v in c]
        Z = [cb[i] + sum((Ab[i][k] * U[k] for k in range(1, d)), Ab[i][0] * U[0]) for i in range(d)]
        Bx = []
        for zi, ei in zip(Z, E):
            try:
                Bx.append(zi.intersection(ei))
            except ValueError:          # the piece lies outside E_{j-1}: no point of S in it
                return OK, ""
        if top:
            m, D = cb, U
        else:
            mu = [arb(u.mid()) for u in U]
            m = [cb[i] + sum((Ab[i][k] * mu[k] for k in range(1, d)), Ab[i][0] * mu[0]) for i in range(d)]
            D = [u - v for u, v in zip(U, mu)]
        H = [B.hull(b, mi) for b, mi in zip(Bx, m)]
        vals, J, ctx = self.m.image_jac(H)
        use_mv = not ctx.whole and finite([v for row in J for v in row])
        fm = None
        JA = None
        if use_mv:
            fm = self.m.plain(m, B.Ctx(ctx.chosen))
            if not finite(fm):
                use_mv = False
        if use_mv:
            assert fm is not None
            JA = matmul(J, Ab)
            lin = matvec(JA, D)
            Y = [B.meet(v, a + b) for v, a, b in zip(vals, fm, lin)]
        else:
            if mvj:
                return FAILED, ("its frame claim cannot be checked: the step may pass over the source (no "
                                "mean-value form), so only a claim without a frame (mv = false) can hold there")
            Y, _ = self.m.image(Bx)
            Y = [B.meet(y, v) for y, v in zip(Y, vals)]
        if not finite(Y):
            return FAILED, "its image is not finite on the piece"
        ref = float(cj[p]) if mvj else 0.5 * (float(Ej_lo[p]) + float(Ej_hi[p]))
        s0 = round((ref - float(Y[p].mid())) / (2 * math.pi))
        why = ""
        for s in (s0, s0 - 1, s0 + 1):
            first = s == s0
            Ys = list(Y)
            Ys[p] = Y[p] + s * self.two_pi
            if mvj:
                assert fm is not None and JA is not None and Ainv is not None
                fs = list(fm)
                fs[p] = fm[p] + s * self.two_pi
                u1 = matvec(Ainv, [a - float(b) for a, b in zip(fs, cj)], interval=False)
                G = matmul(Ainv, JA)
                u2 = matvec(G, D)
                Rp = [a + b for a, b in zip(u1, u2)]
                bad = [i for i in range(d) if not inside(Rp[i], Rj_lo[i], Rj_hi[i])]
                if bad:
                    i = bad[0]
                    why = why if not first else (f"R_j[{i}] encloses to [{float(Rp[i].lower()):.10g}, "
                                                 f"{float(Rp[i].upper()):.10g}], not "
                           f"inside the claimed [{float(Rj_lo[i]):.10g}, {float(Rj_hi[i]):.10g}]")
                    continue
                L = matvec([[arb(float(Aj[i][k])) for k in range(d)] for i in range(d)], Rp, interval=False)
                Ys = [B.meet(y, l + float(cc)) for y, l, cc in zip(Ys, L, cj)]
            bad = [i for i in range(d) if not (inside(Ys[i], Ej_lo[i], Ej_hi[i])
                                               or (i in self.nonneg and Ej_lo[i] <= 0
                                                   and bool(Ys[i].upper() <= Ej_hi[i]))
                                               or (i == p and float(Ej_hi[i]) - float(Ej_lo[i]) >= 2 * math.pi))]
            if not bad:
                return OK, ""
            i = bad[0]
            why = why if not first else (f"E_j[{i}] encloses to [{float(Ys[i].lower()):.10g}, "
                                         f"{float(Ys[i].upper()):.10g}], not inside "
                   f"the claimed [{float(Ej_lo[i]):.10g}, {float(Ej_hi[i]):.10g}]" + (" (mod 2 pi)" if i == p else ""))
        return FAILED, why

    def _refute(self, E: list[Any], c: list[float], A: np.ndarray, U: list[Any], claim: tuple,
                Ainv: list[list[Any]] | None) -> str:
        """A reason if the piece's midpoint lies in E_{j-1} and its image lies outside the claim
        on every lift; else ""."""
        arb, d, p = self.arb, self.dim, self.p
        Ej_lo, Ej_hi, cj, Aj, Rj_lo, Rj_hi, mvj = claim
        u = [arb(x.mid()) for x in U]
        z = [arb(c[i]) + sum((arb(float(A[i, k])) * u[k] for k in range(d)), arb(0)) for i in range(d)]
        if not all(inside(zi, ei.lower(), ei.upper()) for zi, ei in zip(z, E)):
            return ""
        fz, ctx = self.m.image(z)
        if ctx.whole or not finite(fz):
            return ""
        s0 = round((0.5 * (float(Ej_lo[p]) + float(Ej_hi[p])) - float(fz[p].mid())) / (2 * math.pi))
        for s in range(s0 - 2, s0 + 3):
            fs = list(fz)
            fs[p] = fz[p] + s * self.two_pi
            out = any(outside(fs[i], Ej_lo[i], Ej_hi[i]) for i in range(d))
            if not out and mvj and Ainv is not None:
                v = matvec(Ainv, [a - float(b) for a, b in zip(fs, cj)], interval=False)
                out = any(outside(v[i], Rj_lo[i], Rj_hi[i]) for i in range(d))
            if not out:
                return ""
        pt = ", ".join(f"{float(x.mid()):.10g}" for x in z)
        img = ", ".join(f"{float(x.mid()):.10g}" for x in fz)
        return f"the claim is false: the point ({pt}) of S_(j-1) maps to ({img}), outside E_j cap P_j on every lift"

    # ------------------------------------------------------------------ a cell
    def check_cell(self, lo: np.ndarray, hi: np.ndarray, steps: dict[str, np.ndarray]) -> tuple[int, int, str]:
        """(outcome, failing step j (1-based; 0 if none), reason) for one cell's steps (arrays of
        its rows: E_lo, E_hi, c, A, R_lo, R_hi, mv)."""
        d = self.dim
        c0 = 0.5 * (lo + hi)
        prev = (lo, hi, c0, np.eye(d), lo - c0, hi - c0, False)
        # the cell's own frame: c_0 its midpoint, A_0 = I, R_0 = X - c_0 (the box frame of X)
        for j in range(len(steps["mv"])):
            claim = (steps["E_lo"][j], steps["E_hi"][j], steps["c"][j], steps["A"][j], steps["R_lo"][j],
                     steps["R_hi"][j], bool(steps["mv"][j]))
            out, why = self.check_step(prev, claim)
            if out != OK:
                return out, j + 1, why
            prev = claim
        return OK, 0, ""
