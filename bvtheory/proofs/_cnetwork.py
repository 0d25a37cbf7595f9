r"""Generated C for a network policy's enclosures in the compiled interval engine.

A network policy's outputs enter the reduced map as ``net`` instructions of the interval tape
(:func:`bvtheory.proofs._numpy_intervals._network_node`: the value, gradient or Hessian entry of
output i over a box of readings (s_l, s_r)). :func:`network_source` writes one C function per
network :class:`bvtheory.network.Program` and derivative order that encloses, for the
:data:`bvtheory.proofs._cengine.LANES` boxes of a lane batch at once, the outputs (2), their
gradient (2 x 2) and their Hessian (2 x 3: d_ll, d_lr, d_rr) by the bound propagation of
:meth:`bvtheory.network.Program.enclose_derivatives`: forward mode of value, gradient and
Hessian, the value and the gradient also by the mean-value form about the box's centre, the
narrower kept. The weights are written into the source (hexadecimal literals: exact), so the
compiled engine is cached per network.

The outputs at equal readings, u_i(s) = v_i(s, s) (``dnet`` instructions: W(s, s) and its
derivative), have their own functions (:func:`diagonal_source`, as
:meth:`bvtheory.network.Program.enclose_diagonal`): forward mode in the one direction (1, 1), so
u' and u'' are one column each (3 columns a lane at order 2 where both readings take 6) and are
not sums of separately enclosed partials. Where a program encloses the same smooth network over
(s_l, s_r) and over (s_l, hull(s_r, s_l)), a box that contains it (the Jacobian program's plain
form and policy slope), both come from one order-2 pass over the containing box and one order-1
pass at the smaller box's centre (:func:`pair_source`, as
:meth:`bvtheory.network.Program.enclose_pair`); where the program also reads u_i over s in s_l
(W(s, s) of the Jacobian program, whose segment {(s, s)} lies in the containing box), that pass
carries the direction (1, 1) as a third derivative column (8 columns a lane), and u_i, u_i',
u_i'' over s_l, met with the mean-value forms about (c, c), are kept with the diagonal function's
lane batches, where its readers find them: no order-2 diagonal pass. The centre's u_i(c) and
u_i'(c) (kept for the point c, where the mean-value node finds them) come from the pair's centre
pass at m and the containing box's gradient and Hessian (which holds m and (c, c)), as
:func:`bvtheory.network._diagonal_centre`, and from the diagonal function's order-1 pass at the
point only in a lane batch with a lane where they are wide against their forms' other terms
(:data:`bvtheory.network.CENTRE_RATIO`; the lanes that need it take its values). An order-1
enclosure whose value no instruction reads has no centre pass (its mean-value form tightens the
value only).

**Rounding** (the engine's rules, :mod:`bvtheory.proofs._cengine`):

* an affine layer W x + b in midpoint-radius form on every column (value, gradient, Hessian
  entries) of the lane batch: c = mid(x), r = max(hi - c, c - lo) rounded to nearest (0 where
  the difference is 0: then it is exact), its bounds: r (1 + 2^-22) rounded to a float (at least
  r / (1 - 2^-53), which holds the exact radius; at least 2^-126 where r > 0, so that no subnormal
  radius slows the products down), and a column's largest r two ulps up (for the narrow lanes'
  row sums); z_c = fl(W c) + b by fused multiply-adds in k order; z_r, a bound on |W| r, from the
  same dot product in single precision (|W| rounded up to floats; the computed sum t of the
  n non-negative fused products satisfies |W| r <= (t + n 2^-150) (1 + gamma32_n), gamma32_n =
  n 2^-24 / (1 - n 2^-24), Higham's lemma 3.1 with the subnormal range's absolute error; z_r =
  t (1 + gamma32_n) (1 + 2^-51) + (n + 1) 2^-149 in double covers it with its own roundings: the
  radius about 4e-6 wider than in double, the dot product twice as fast); the radius (z_r +
  gamma_{n+2} (||W_i||_1 max|c| + |b_i|)) (1 + 2 gamma_{n+2}) + 2^-1000 (n + 2) covers |W| r
  and the rounding of the midpoint's dot product (Higham's bound holds for any summation order
  and for fused multiply-adds; the row sums ||W_i||_1 are summed exactly and rounded up in
  Python); the bounds z_c -+ radius are moved one ulp outwards;
* an affine layer of the readings (or of such a layer) has exact constant gradient columns (W
  e_j: a column of W, checked exactly in rationals) and a zero Hessian: only its value columns
  are propagated, and the next activation takes y' = s G and y'' = k (G_a G_b) (G_a G_b rounded
  outwards from its exact value) from constants;
* sums and products of intervals by the engine's ``iv_add``, ``iv_mul`` (one ulp outwards);
* tanh by ``bv_tanh`` of ``bvtheory/elementary.h`` (a fixed sequence of IEEE operations, inlined:
  the neurons' loop vectorises) at both ends of the argument interval, widened by 2^-44 relative
  (256 ulps, far above its error measured against mpmath over all doubles, 1.33 ulps:
  docs/elementary.md) plus 2^-1000; the slope and curvature from that value in the same
  branch-free form;
* exp and log1p (sigmoid, softplus) from glibc, widened by 2^-50 relative plus 2^-1000 (the NumPy
  propagation's :data:`bvtheory.mlp.ACT_REL`, :data:`~bvtheory.mlp.ACT_ABS`: 8 ulps, above glibc's
  measured errors of 1-2 ulps; the same kind of stated assumption as the engine's 2^-40); an
  argument interval narrower than 2^-40 (1 + |m|) is evaluated at its centre m once and widened
  by its half-width (the activations' slopes are at most 1: Lipschitz);
* slopes and curvatures as functions of the activation's value y (tanh' = 1 - y^2, tanh'' =
  -2 y (1 - y^2), sigmoid' = y (1 - y), sigmoid'' = y (1 - y) (1 - 2 y)) over the value's
  enclosure: the polynomial's range from its ends and its critical points, widened by 2^-44
  absolute (:data:`bvtheory.mlp.ACT2_ABS`); relu and clip by every one-sided derivative at their
  kinks (unbounded curvature where a box meets a kink), as the NumPy propagation.

A non-finite bound, or an input box that is not an interval, gives NaN (unknown), as the NumPy
node. Each enclosure function keeps (per thread) its last :data:`KEEP` lane batches' inputs and
results, boxes and the centres of their mean-value forms, and returns a result again for inputs
equal bit for bit: the Jacobian program meets the box W(s, s) both in a mean-value form and beside
it, and W(c, c) at the centre c of s, the centre of W(s, s)'s own mean-value form. The ``mul``
operation (a product of two vectors) has no C form: a network holding one runs on the NumPy
engine (:func:`translatable`).
"""

from __future__ import annotations

import math
from fractions import Fraction
from typing import Any

import numpy as np

from .. import elementary
from .. import network as _network
from ..network import smooth as smooth

#: Program operations with a C form.
OPS = ("affine", "add", "sub", "addc", "mulc", "act", "clip", "concat", "slice")
#: Activations with a C form.
ACTS = ("tanh", "sigmoid", "relu", "softplus", "identity")
#: Output slots of one enclosure: value 2, gradient 2 x 2, Hessian 2 x 3.
N_OUT = 12
#: Columns of a vector per lane by derivative order: value; + gradient (2); + Hessian (3).
COLUMNS = {0: 1, 1: 3, 2: 6}
#: Output slots of one diagonal enclosure (the outputs at equal readings s_l = s_r = s):
#: value 2, d/ds 2, d^2/ds^2 2 (:func:`diagonal_slot`).
N_OUT_DIAG = 6
#: Columns of a vector per lane of a diagonal enclosure by derivative order: value, u', u''.
COLUMNS_DIAG = {0: 1, 1: 2, 2: 3}
#: Output slots of a pair's pass over the containing box that also encloses the outputs at equal
#: readings: the 12 of :func:`slot`, then the 6 of :func:`diagonal_slot` (over the box).
N_OUT_PAIR = N_OUT + N_OUT_DIAG
#: The directions of the readings whose derivatives a pass propagates: both readings (the
#: gradient and the Hessian), the diagonal (1, 1), s_r alone (d_r v: the slope's readers), or both
#: readings and the diagonal (a pair's containing box that also encloses the outputs at equal
#: readings: 8 columns a lane, value, 3 first derivatives, d_ll, d_lr, d_rr and d_(1,1)(1,1)).
_DIRECTIONS = {"both": np.eye(2), "diagonal": np.ones((2, 1)), "right": np.array([[0.0], [1.0]]),
               "pair": np.array([[1.0, 0.0, 1.0], [0.0, 1.0, 1.0]])}
#: Lane batches each enclosure function keeps (per thread) to return again for the same inputs
#: (boxes, and the centres of their mean-value forms).
KEEP = 4
#: Derivative order of the enclosures of the image program: None, the order its instructions
#: read (at least 1: the gradient tightens the value through the mean-value form); 2 as the NumPy
#: node. The Jacobian program's are of order 2 (:func:`jacobian_order`): the Hessian tightens the
#: gradient the Jacobian is made of (without it the Jacobian's enclosures were up to 25 times
#: wider), while the image's enclosures are as narrow at order 1.
ORDER: int | None = None
_U = 2.0**-53


def order(needed: int) -> int:
    """The derivative order of an enclosure whose instructions read derivatives up to ``needed``."""
    return max(1, int(needed)) if ORDER is None else ORDER


def jacobian_order(needed: int) -> int:
    """The derivative order of an enclosure in the Jacobian program: 2."""
    return 2


def translatable(prog: Any) -> bool:
    """Whether a network program has a C form (every operation and activation listed above)."""
    return all(op[0] in OPS and (op[0] != "act" or op[2] in ACTS) for op in prog.ops)


def slot(a: int, b: int, i: int) -> int:
    """The output slot of d^(a+b) v_i / ds_l^a ds_r^b."""
    if a + b == 0:
        return i
    if a + b == 1:
        return 2 + 2 * i + (0 if a else 1)
    return 6 + 3 * i + {(2, 0): 0, (1, 1): 1, (0, 2): 2}[(a, b)]


def diagonal_slot(k: int, i: int) -> int:
    """The output slot of d^k/ds^k v_i(s, s) in a diagonal enclosure."""
    return 2 * k + i


def _hex(v: float) -> str:
    return float(v).hex()


def _array(name: str, a: np.ndarray) -> str:
    a = np.asarray(a, float)
    if a.ndim == 1:
        return f"static const double {name}[{a.size}] = {{{', '.join(_hex(x) for x in a)}}};"
    rows = ",\n  ".join("{" + ", ".join(_hex(x) for x in row) + "}" for row in a)
    return f"static const double {name}[{a.shape[0]}][{a.shape[1]}] = {{\n  {rows}}};"


def _array32_up(name: str, a: np.ndarray) -> str:
    """A static float array of the entries of ``a`` (>= 0) rounded up to single precision."""
    a = np.asarray(a, float)
    f = a.astype(np.float32)
    f = np.where(f.astype(float) < a, np.nextafter(f, np.float32(np.inf)), f)
    assert np.all(f.astype(float) >= a)
    rows = ",\n  ".join("{" + ", ".join(float(x).hex() + "f" for x in row) + "}" for row in f)
    return f"static const float {name}[{a.shape[0]}][{a.shape[1]}] = {{\n  {rows}}};"


def _row_abs_up(W: np.ndarray) -> np.ndarray:
    """sum_k |W_ik| per row, rounded up (math.fsum is correctly rounded; one ulp up bounds it)."""
    return np.array([np.nextafter(math.fsum(abs(float(x)) for x in row), np.inf) for row in W])


#: The critical points of the activations' curvature polynomials (the nearest doubles; a range
#: test that misses the exact point by an ulp changes the extremum by far less than ACT2_ABS).
_CRITICAL = {"CRIT_TANH": 1.0 / math.sqrt(3.0), "CRIT_SIG_LO": 0.5 - math.sqrt(3.0) / 6.0,
             "CRIT_SIG_HI": 0.5 + math.sqrt(3.0) / 6.0}

#: bvtheory/elementary.h (its bv_tanh), then the network runtime.
RUNTIME = elementary.header() + "".join(f"#define {k} {float(v).hex()}\n" for k, v in _CRITICAL.items()) + r"""
/* ------------------------------------------------------------------ network enclosures (_cnetwork.py) */
#define ACT_ABS 0x1p-1000
#define ACT_REL 0x1p-50
/* a library function's value widened by ACT_REL relative, ACT_ABS absolute (bvtheory.mlp.ACT_REL) */
INL double alo(double x) { return x - (fabs(x) * ACT_REL + ACT_ABS); }
INL double ahi(double x) { return x + (fabs(x) * ACT_REL + ACT_ABS); }
#define ACT2_ABS 0x1p-44
#define NARROW 0x1p-40
/* a monotone library function f over [zl, zh] (f(z) = fz(z)) with Lipschitz constant 1 */
#define MONO(fz, zl, zh, yl, yh) do { \
    if ((zh) - (zl) <= NARROW * (1.0 + fabs(zl))) { double m_ = 0.5 * ((zl) + (zh)), t_ = fz(m_); \
      *(yl) = dn(alo(t_) - up(m_ - (zl))); *(yh) = up(ahi(t_) + up((zh) - m_)); } \
    else { *(yl) = alo(fz(zl)); *(yh) = ahi(fz(zh)); } } while (0)
/* zc = W cx in double, zr = A rx in single precision (W, A: nout x nin; cx, rx, zc, zr: rows of
   M, a multiple of 8), fused multiply-adds in e order; two rows by 16 columns at a time in
   registers (then 8) */
#define GEMM_BLOCK(NB) \
      double c0[NB] = {0}, c1[NB] = {0}; float r0[NB] = {0}, r1[NB] = {0}; \
      for (int e = 0; e < nin; ++e) { \
        const double* x = cx + (int64_t)e * M + m0; const float* y = rx + (int64_t)e * M + m0; \
        double w0 = W[i * nin + e], w1 = W[i1 * nin + e]; float a0 = A[i * nin + e], a1 = A[i1 * nin + e]; \
        _Pragma("GCC unroll 16") \
        for (int j = 0; j < NB; ++j) { \
          c0[j] = fma(w0, x[j], c0[j]); c1[j] = fma(w1, x[j], c1[j]); \
          r0[j] = fmaf(a0, y[j], r0[j]); r1[j] = fmaf(a1, y[j], r1[j]); \
        } \
      } \
      for (int j = 0; j < NB; ++j) { \
        zc[(int64_t)i * M + m0 + j] = c0[j]; zr[(int64_t)i * M + m0 + j] = r0[j]; \
        zc[(int64_t)i1 * M + m0 + j] = c1[j]; zr[(int64_t)i1 * M + m0 + j] = r1[j]; \
      }
static void gemm2(int nout, int nin, int M, const double* restrict W, const float* restrict A,
                  const double* restrict cx, const float* restrict rx, double* restrict zc, float* restrict zr) {
  for (int i = 0; i < nout; i += 2) {
    const int i1 = i + 1 < nout ? i + 1 : i;   /* (an odd last row twice: the same values) */
    int m0 = 0;
    for (; m0 + 16 <= M; m0 += 16) { GEMM_BLOCK(16) }
    for (; m0 < M; m0 += 8) { GEMM_BLOCK(8) }
  }
}
#undef GEMM_BLOCK
/* a bound in single precision on the exact radius max(hi - c, c - lo) from its value r >= 0
   rounded to nearest (or NaN): r (1 + 2^-22) rounded to the nearest float is at least r (1 +
   2^-22) (1 - 2^-53) (1 - 2^-24) >= r / (1 - 2^-53), which bounds the exact radius (a difference
   rounded to nearest; a subnormal one is exact); at least 2^-126 where r > 0 (every radius below
   it: and no subnormal radii slow the products down) */
INL float up32(double r) {
  float f = (float)(r * 0x1.000004p+0);
  return (r > 0 && !(f >= 0x1p-126f)) ? 0x1p-126f : f;
}
/* zc = W cx only (the radius of a narrow box by row sums instead) */
static void gemm1(int nout, int nin, int M, const double* restrict W, const double* restrict cx, double* restrict zc) {
  int i = 0;
  for (; i + 3 < nout; i += 4)
    for (int m0 = 0; m0 < M; m0 += 8) {
      double c0[8] = {0}, c1[8] = {0}, c2[8] = {0}, c3[8] = {0};
      for (int e = 0; e < nin; ++e) {
        const double* x = cx + (int64_t)e * M + m0;
        double w0 = W[i * nin + e], w1 = W[(i + 1) * nin + e], w2 = W[(i + 2) * nin + e], w3 = W[(i + 3) * nin + e];
#pragma GCC unroll 8
        for (int j = 0; j < 8; ++j) {
          c0[j] = fma(w0, x[j], c0[j]); c1[j] = fma(w1, x[j], c1[j]);
          c2[j] = fma(w2, x[j], c2[j]); c3[j] = fma(w3, x[j], c3[j]);
        }
      }
      for (int j = 0; j < 8; ++j) {
        zc[(int64_t)i * M + m0 + j] = c0[j]; zc[(int64_t)(i + 1) * M + m0 + j] = c1[j];
        zc[(int64_t)(i + 2) * M + m0 + j] = c2[j]; zc[(int64_t)(i + 3) * M + m0 + j] = c3[j];
      }
    }
  for (; i < nout; ++i)
    for (int m0 = 0; m0 < M; m0 += 8) {
      double c0[8] = {0};
      for (int e = 0; e < nin; ++e) {
        const double* x = cx + (int64_t)e * M + m0;
        double w0 = W[i * nin + e];
#pragma GCC unroll 8
        for (int j = 0; j < 8; ++j) c0[j] = fma(w0, x[j], c0[j]);
      }
      for (int j = 0; j < 8; ++j) zc[(int64_t)i * M + m0 + j] = c0[j];
    }
}
static double sigm(double z) { return 1.0 / (1.0 + exp(-z)); }
static double splus(double z) { return (z > 0 ? z : 0.0) + log1p(exp(-fabs(z))); }
/* the range of a polynomial p over [yl, yh] from its ends and its critical points r[0..n) */
#define POLY_RANGE(p, yl, yh, crit, ncrit, ol, oh) do { \
    double a_ = p(yl), b_ = p(yh), lo_ = mn(a_, b_), hi_ = mx(a_, b_); \
    for (int c_ = 0; c_ < (ncrit); ++c_) if ((yl) <= (crit)[c_] && (yh) >= (crit)[c_]) { \
      double v_ = p((crit)[c_]); lo_ = mn(lo_, v_); hi_ = mx(hi_, v_); } \
    *(ol) = lo_ - ACT2_ABS; *(oh) = hi_ + ACT2_ABS; } while (0)
INL double p_tanh2(double y) { return -2.0 * y * (1.0 - y * y); }
static double p_sig1(double y) { return y * (1.0 - y); }
static double p_sig2(double y) { return y * (1.0 - y) * (1.0 - 2.0 * y); }
static const double crit_tanh2[2] = {-CRIT_TANH, CRIT_TANH};  /* -+1/sqrt(3) */
static const double crit_sig1[1] = {0.5};
static const double crit_sig2[2] = {CRIT_SIG_LO, CRIT_SIG_HI};  /* 1/2 -+ sqrt(3)/6 */
/* tanh over [zl, zh] and its slope and curvature bounds (act_bounds' kind 0), branch-free and
   inline, so a lane loop of them vectorises: the value by bv_tanh (bvtheory/elementary.h, a fixed
   sequence of IEEE operations; measured within 1.33 ulp of tanh over all doubles,
   docs/elementary.md) at both ends (tanh is increasing), widened by TANH_REL relative (2^-44:
   256 ulps) plus ACT_ABS; the slope 1 - y^2 and the curvature -2 y (1 - y^2) over that value */
#define TANH_REL 0x1p-44
INL void tanh_widen(double a, double b, double* yl, double* yh) {
  *yl = mx(a - (fabs(a) * TANH_REL + ACT_ABS), -1.0); *yh = mn(b + (fabs(b) * TANH_REL + ACT_ABS), 1.0);
}
INL void tanh_value(double zl, double zh, double* yl, double* yh) { tanh_widen(bv_tanh(zl), bv_tanh(zh), yl, yh); }
/* tanh at both ends of [zl, zh] with one division for the two large branches: bv_tanh's small
   branch where |z| < 0.55, else 1 - 2 / (e + 1), e = exp(2 min(|z|, 20)) by bv_exp, from q = 1 /
   ((el + 1) (eh + 1)) as 1 - 2 (eh + 1) q and 1 - 2 (el + 1) q. Each quotient is within (1 + u)^3 /
   (1 - u) of bv_tanh's 2 / (e + 1) (u = 2^-53; the product, the reciprocal, the product with the
   exact 2 (e + 1)), which is below 0.5 here (e + 1 > 4): the value moves by at most 1.5 ulps of a
   result >= 0.5 beyond bv_tanh's (measured: 1.33 ulps), far inside TANH_REL's 256; beyond |z| = 20
   the quotient is below 2^-56, so the value rounds to +-1 as tanh's does (and e, the product stay
   finite). A NaN end gives NaN at its end (and through q at the other: the enclosure is NaN). */
INL void tanh_pair(double zl, double zh, double* yl, double* yh) {
  double al = fabs(zl), ah = fabs(zh);
  double cl = al > 20.0 ? 20.0 : al, ch = ah > 20.0 ? 20.0 : ah;   /* (a NaN stays NaN) */
  double el = bv_exp(2.0 * cl) + 1.0, eh = bv_exp(2.0 * ch) + 1.0;
  double q = 1.0 / (el * eh);
  double ll = bv_copysign(1.0 - (2.0 * eh) * q, zl), lh = bv_copysign(1.0 - (2.0 * el) * q, zh);
  tanh_widen(al < BV_TANH_SWITCH ? bv_tanh_small(zl) : ll, ah < BV_TANH_SWITCH ? bv_tanh_small(zh) : lh, yl, yh);
}
/* tanh_pair over n entries, eight at a time: where all sixteen ends of eight entries lie below
   bv_tanh's switch in magnitude, only the small branch is evaluated (the same bits) */
static void tanh_values(int n, const double* restrict zl, const double* restrict zh, double* restrict yl,
                        double* restrict yh) {
  int q = 0;
  for (; q + 8 <= n; q += 8) {
    int ns = 0;
    for (int i = 0; i < 8; ++i) ns += (fabs(zl[q + i]) < BV_TANH_SWITCH) + (fabs(zh[q + i]) < BV_TANH_SWITCH);
    if (ns == 16)
      for (int i = 0; i < 8; ++i)
        tanh_widen(bv_tanh_small(zl[q + i]), bv_tanh_small(zh[q + i]), &yl[q + i], &yh[q + i]);
    else
      for (int i = 0; i < 8; ++i) tanh_pair(zl[q + i], zh[q + i], &yl[q + i], &yh[q + i]);
  }
  for (; q < n; ++q) tanh_pair(zl[q], zh[q], &yl[q], &yh[q]);
}
INL void tanh_slopes(double zl, double zh, double lo, double hi, double* yl, double* yh, double* sl, double* sh,
                     double* cl, double* ch) {
  /* 1 - y^2 over [lo, hi]: y^2 between min(|lo|, |hi|)^2 (0 where the box holds 0) and max(lo^2,
     hi^2), each rounded outwards (iv_sqr's bounds, in a form that gcc vectorises with the rest) */
  double l2 = lo * lo, h2 = hi * hi, m = fabs(lo) < fabs(hi) ? fabs(lo) : fabs(hi);
  double ql = (lo <= 0 && hi >= 0) ? 0.0 : m * m, qh = l2 > h2 ? l2 : h2;
  double s0 = mx(dn(1.0 - up(qh)), 0.0), s1 = mn(up(1.0 - dn(ql)), 1.0);
  double pa = p_tanh2(lo), pb = p_tanh2(hi), kl = mn(pa, pb), kh = mx(pa, pb);
  double vm = p_tanh2(-CRIT_TANH), vp = p_tanh2(CRIT_TANH);   /* the extrema at -+1/sqrt(3) */
  /* (selects on the comparisons themselves: gcc does not vectorise int masks here) */
  kl = (lo <= -CRIT_TANH && hi >= -CRIT_TANH) ? mn(kl, vm) : kl;
  kh = (lo <= -CRIT_TANH && hi >= -CRIT_TANH) ? mx(kh, vm) : kh;
  kl = (lo <= CRIT_TANH && hi >= CRIT_TANH) ? mn(kl, vp) : kl;
  kh = (lo <= CRIT_TANH && hi >= CRIT_TANH) ? mx(kh, vp) : kh;
#define NAN_IN (zl != zl || zh != zh)
  *yl = NAN_IN ? NAN : lo; *yh = NAN_IN ? NAN : hi; *sl = NAN_IN ? NAN : s0; *sh = NAN_IN ? NAN : s1;
  *cl = NAN_IN ? NAN : kl - ACT2_ABS; *ch = NAN_IN ? NAN : kh + ACT2_ABS;
#undef NAN_IN
}
INL void tanh_bounds(double zl, double zh, double* yl, double* yh, double* sl, double* sh, double* cl, double* ch) {
  double lo, hi; tanh_value(zl, zh, &lo, &hi); tanh_slopes(zl, zh, lo, hi, yl, yh, sl, sh, cl, ch);
}
/* [sl, sh] [xl, xh] for 0 <= sl <= sh (an increasing activation's slope): two products, one ulp
   outwards (iv_mul's result for such a factor; NaN in, NaN out) */
INL void iv_mul_pos(double sl, double sh, double xl, double xh, double* rl, double* rh) {
  double lo = xl >= 0 ? sl * xl : sh * xl, hi = xh >= 0 ? sh * xh : sl * xh;
  int nan = (sl != sl) | (sh != sh) | (xl != xl) | (xh != xh);
  *rl = nan ? NAN : dn(lo); *rh = nan ? NAN : up(hi);
}
/* value, slope and curvature bounds of an activation over [zl, zh] (kind 0 tanh, 1 sigmoid,
   2 relu, 3 softplus, 4 clip to [c0, c1]) */
static void act_bounds(int kind, double zl, double zh, double c0, double c1, int order, double* b) {
  double yl, yh, sl = 0, sh = 0, cl = 0, ch = 0;
  if (kind == 0) {
    tanh_bounds(zl, zh, &yl, &yh, &sl, &sh, &cl, &ch);
  } else if (kind == 1 || kind == 3) {
    double gl, gh;   /* sigmoid over [zl, zh]: the value (1) or the slope (3) */
    if (zh - zl <= NARROW * (1.0 + fabs(zl))) {
      double m = 0.5 * (zl + zh), e = exp(-m), d = up(m - zl) > up(zh - m) ? up(m - zl) : up(zh - m);
      double el = mx(alo(e), 0.0), eh = ahi(e);
      gl = dn(dn(1.0 / up(1.0 + eh)) - d); gh = up(up(1.0 / dn(1.0 + el)) + d);
    } else {
      double el = mx(alo(exp(-zh)), 0.0), eh = ahi(exp(-zl));
      gl = dn(1.0 / up(1.0 + eh)); gh = up(1.0 / dn(1.0 + el));
    }
    gl = mx(gl, 0.0); gh = mn(gh, 1.0);
    if (kind == 1) {
      yl = gl; yh = gh;
      POLY_RANGE(p_sig1, yl, yh, crit_sig1, 1, &sl, &sh);
      sl = mx(sl, 0.0); sh = mn(sh, 0.25);
      if (order >= 2) POLY_RANGE(p_sig2, yl, yh, crit_sig2, 2, &cl, &ch);
    } else {
      MONO(splus, zl, zh, &yl, &yh);
      yl = mx(dn(alo(yl)), 0.0); yh = up(ahi(yh));   /* log1p of exp: two library errors */
      sl = gl; sh = gh;
      if (order >= 2) { POLY_RANGE(p_sig1, gl, gh, crit_sig1, 1, &cl, &ch); cl = mx(cl, 0.0); }
    }
  } else if (kind == 2) {
    yl = mx(zl, 0.0); yh = mx(zh, 0.0);
    sl = zl > 0 ? 1.0 : 0.0; sh = zh >= 0 ? 1.0 : 0.0;
    int kink = (zl <= 0) & (zh >= 0);
    cl = kink ? -INFINITY : 0.0; ch = kink ? INFINITY : 0.0;
  } else {
    yl = mn(mx(zl, c0), c1); yh = mn(mx(zh, c0), c1);
    sl = ((zl > c0) & (zh < c1)) ? 1.0 : 0.0; sh = !((zh < c0) | (zl > c1)) ? 1.0 : 0.0;
    int kink = ((zl <= c0) & (zh >= c0)) | ((zl <= c1) & (zh >= c1));
    cl = kink ? -INFINITY : 0.0; ch = kink ? INFINITY : 0.0;
  }
  if (zl != zl || zh != zh) { yl = yh = sl = sh = cl = ch = NAN; }
  b[0] = yl; b[1] = yh; b[2] = sl; b[3] = sh; b[4] = cl; b[5] = ch;
}
"""


def _exact_gradients(prog: Any, directions: str = "both") -> dict[int, np.ndarray]:
    """The vectors of ``prog`` whose gradient columns are constants known here and whose Hessian
    is exactly 0, with their gradients (w x nd, exact rationals; with ``diag`` their derivatives
    along (1, 1), w x 1): the readings (the identity; (1, 1)), and an affine layer of such a vector
    where W G is exactly a double in every entry of the columns of the readings (so W e_j of the
    readings: a column of W; W (1, 1): its row sums); with ``pair`` (both readings and (1, 1)) the
    vectors of both readings, their third column the sum of the first two (exact, not always a
    double: its constants are rounded outwards). Their derivative columns are not propagated; an
    affine layer of one computes its value columns only, an activation of one reads the constants."""
    if directions == "pair":
        both = _exact_gradients(prog, "both")
        return {x: np.column_stack([G, G[:, 0] + G[:, 1]]) for x, G in both.items()}
    exact: dict[int, np.ndarray] = {0: np.vectorize(Fraction)(_DIRECTIONS[directions])}
    for k, op in enumerate(prog.ops):
        if op[0] != "affine" or op[1] not in exact:
            continue
        G = exact[op[1]]
        W = np.asarray(op[2], float)
        Z = np.empty((W.shape[0], G.shape[1]), dtype=object)
        ok = True
        for i in range(W.shape[0]):
            for j in range(G.shape[1]):
                Z[i, j] = sum((Fraction(float(W[i, e])) * G[e, j] for e in range(W.shape[1])), Fraction(0))
                ok &= Fraction(float(Z[i, j])) == Z[i, j]
        if ok:
            exact[k + 1] = Z
    return exact


def _outward(a: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Doubles [lo, hi] around exact rationals (the nearest double, one ulp out where inexact)."""
    lo, hi = np.empty(a.shape), np.empty(a.shape)
    for idx in np.ndindex(a.shape):
        x: Any = a[idx]
        f = Fraction(x.item() if isinstance(x, np.generic) else x)
        d = float(f)
        lo[idx] = d if Fraction(d) <= f else np.nextafter(d, -np.inf)
        hi[idx] = d if Fraction(d) >= f else np.nextafter(d, np.inf)
    return lo, hi


def _product_bounds(a: np.ndarray, b: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Elementwise |a b| of exact rationals as an interval [lo, hi] of doubles (from the exact
    product, rounded outwards) and the sign mask (1.0 where a b < 0)."""
    lo, hi = _outward(np.vectorize(lambda x, y: abs(Fraction(x) * Fraction(y)), otypes=[object])(a, b))
    neg = np.vectorize(lambda x, y: 1.0 if Fraction(x) * Fraction(y) < 0 else 0.0, otypes=[float])(a, b)
    return lo, hi, neg


def _forward_c(prog: Any, tag: str, order: int, dtag: str | None = None, diag: bool = False,  # noqa: C901
               xtag: str | None = None, right: bool = False, pair: bool = False) -> tuple[str, str, str]:
    """(weights, constants, function) C of the forward interval pass of order ``order``:
    ``net_<tag>_f<order>`` maps readings il, ih [2][L] to the 12 output slots [12][L] (slots above
    the order: NaN); with ``diag`` the derivatives are taken along the direction (1, 1) (the
    readings il[0] = il[1]: the outputs at equal readings), into the 6 slots of
    :func:`diagonal_slot`. The weight arrays are named by ``dtag`` (default ``tag``): functions of
    the same network share them; the exact derivative columns' arrays (which depend on the
    directions) by ``xtag`` (default ``dtag``, and a "D" before it with ``diag``). With ``right``
    (order 1 at most) only the derivatives in s_r are propagated: the value and d_r v_i (slots 3
    and 5; the others NaN), the same bits as those columns of the pass in both readings. With
    ``pair`` (order 2) the derivatives are taken in both readings and along (1, 1), into the 18
    slots of :data:`N_OUT_PAIR` (``net_<tag>_f2``'s 12 with the same bits, then the 6 of
    :func:`diagonal_slot` over the box)."""
    dtag = tag if dtag is None else dtag
    directions = "pair" if pair else "diagonal" if diag else "right" if right else "both"
    xtag = ({"diagonal": "D", "right": "R", "pair": "P"}.get(directions, "") + dtag) if xtag is None else xtag
    nd = _DIRECTIONS[directions].shape[1]          # derivative directions
    if right and order > 1:
        raise ValueError("a pass in s_r alone is of order 1 at most")
    if pair and order != 2:
        raise ValueError("a pass in both readings and along (1, 1) is of order 2")
    nc = 8 if pair else (COLUMNS if directions == "both" else COLUMNS_DIAG)[order]
    n_out = N_OUT_PAIR if pair else N_OUT_DIAG if diag else N_OUT
    # the second-derivative columns (1 + nd + q) as pairs (a, b) of first-derivative columns
    pairs = {1: [(1, 1)], 2: [(1, 1), (1, 2), (2, 2)], 3: [(1, 1), (1, 2), (2, 2), (3, 3)]}[nd]
    M = f"{nc} * L"
    widths = prog.widths
    data: list[str] = []      # the weights (shared by every function of the network)
    xdata: list[str] = []     # the exact derivative columns' constants (per direction set)
    body: list[str] = []
    # vector 0: the readings; gradient e_j (or (1, 1)); Hessian 0
    body.append(f"  double V0l[2][{M}], V0h[2][{M}];")
    body.append("  for (int e = 0; e < 2; ++e) for (int i = 0; i < L; ++i) {")
    body.append("    V0l[e][i] = il[e][i]; V0h[e][i] = ih[e][i];")
    if order >= 1:
        unit = {"both": "e == j", "diagonal": "1.0", "right": "e == 1", "pair": "(e == j) | (j == 2)"}[directions]
        body.append(f"    for (int j = 0; j < {nd}; ++j) {{ V0l[e][(1 + j) * L + i] = {unit}; "
                    f"V0h[e][(1 + j) * L + i] = {unit}; }}")
    if order >= 2:
        body.append(f"    for (int j = {1 + nd}; j < {nc}; ++j) {{ V0l[e][j * L + i] = 0.0; "
                    "V0h[e][j * L + i] = 0.0; }")
    body.append("  }")
    # vectors whose derivative columns are constants (written here, not propagated): the arrays
    # are written whatever the order (functions of one network share them)
    exact = _exact_gradients(prog, directions)
    for x, G in exact.items():
        glo, ghi = _outward(G)
        xdata += [_array(f"XG{xtag}_{x}", glo), _array(f"XU{xtag}_{x}", ghi)]
    known = set(exact) if order >= 1 else set()   # (at order 0 there are no derivative columns)
    written = {0}   # exact vectors whose derivative columns are in their arrays

    def materialise(x: int) -> None:
        """Write the constant derivative columns of an exact vector x (for a reader of all its columns)."""
        if x not in known or x in written:
            return
        written.add(x)
        body.append(f"  for (int e = 0; e < {widths[x]}; ++e) for (int i = 0; i < L; ++i) {{")
        body.append(f"    for (int j = 0; j < {nd}; ++j) {{ V{x}l[e][(1 + j) * L + i] = XG{xtag}_{x}[e][j]; "
                    f"V{x}h[e][(1 + j) * L + i] = XU{xtag}_{x}[e][j]; }}")
        if order >= 2:
            body.append(f"    for (int j = {1 + nd}; j < {nc}; ++j) {{ V{x}l[e][j * L + i] = 0.0; "
                        f"V{x}h[e][j * L + i] = 0.0; }}")
        body.append("  }")

    for k, op in enumerate(prog.ops):
        v = k + 1
        w = widths[v]
        name = op[0]
        if not (name in ("affine", "clip") or (name == "act" and op[2] != "identity")):
            for x in (op[1] if name == "concat" else op[1:3] if name in ("add", "sub") else op[1:2]):
                materialise(int(x))
        body.append(f"  double V{v}l[{w}][{M}], V{v}h[{w}][{M}];  /* {name} */")
        if name == "affine":
            _, x, W, b = op
            # an exact input: its value columns only (the output's derivative columns: constants)
            Ma = "L" if v in known else M
            if v not in known:
                materialise(x)
            n_in = W.shape[1]
            n = n_in + 2
            gamma = n * _U / (1.0 - n * _U)
            bias = np.zeros(W.shape[0]) if b is None else np.asarray(b, float)
            # the radius's dot products in single precision: |W| rounded up, r rounded up, and the
            # computed sum t of n_in non-negative fused products (each rounded to nearest: relative
            # error <= u = 2^-24, absolute <= 2^-150 in the subnormal range) bounds the exact sum S by
            # S <= (t + n_in 2^-150) (1 + gamma), gamma = n_in u / (1 - n_in u) (Higham, lemma 3.1);
            # t (1 + gamma) (1 + 2^-51) + (n_in + 1) 2^-149 in double covers that with its own two
            # roundings (relative 2^-53 each)
            u32 = 2.0**-24
            g32 = n_in * u32 / (1.0 - n_in * u32)
            k32 = float(np.nextafter(np.nextafter((1.0 + g32) * (1.0 + 2.0**-51), np.inf), np.inf))
            t32 = (n_in + 1) * 2.0**-149
            data += [_array(f"W{dtag}_{k}", W), _array32_up(f"A{dtag}_{k}", np.abs(W)), _array(f"B{dtag}_{k}", bias),
                     _array(f"R{dtag}_{k}", _row_abs_up(W))]
            body.append(f"""  {{ double cx[{n_in}][{Ma}], mc[{Ma}], rm[{Ma}]; float rx[{n_in}][{Ma}];
    for (int m = 0; m < {Ma}; ++m) {{ mc[m] = 0.0; rm[m] = 0.0; }}
#define MIDRAD(RX) for (int e = 0; e < {n_in}; ++e) for (int m = 0; m < {Ma}; ++m) {{ \
      double lo = V{x}l[e][m], hi = V{x}h[e][m], c = 0.5 * (lo + hi); \
      double r = mx(hi - c, c - lo); \
      cx[e][m] = c; mc[m] = mx(mc[m], fabs(c)); rm[m] = mx(rm[m], r); RX; }}
    if (all_narrow) {{ MIDRAD((void)0) }}   /* (narrow lanes only: every radius by row sums) */
    else {{ MIDRAD(rx[e][m] = up32(r)) }}
#undef MIDRAD
    /* the largest radius, rounded to nearest: two ulps up bound the exact one (0 stays 0: exact) */
    for (int m = 0; m < {Ma}; ++m) rm[m] = rm[m] > 0 ? up(up(rm[m])) : rm[m];
    double zc[{W.shape[0]}][{Ma}]; float zr[{W.shape[0]}][{Ma}];
    if (all_narrow) memset(zr, 0, sizeof(zr));
    if (all_narrow) gemm1({W.shape[0]}, {n_in}, {Ma}, &W{dtag}_{k}[0][0], &cx[0][0], &zc[0][0]);
    else gemm2({W.shape[0]}, {n_in}, {Ma}, &W{dtag}_{k}[0][0], &A{dtag}_{k}[0][0], &cx[0][0], &rx[0][0],
            &zc[0][0], &zr[0][0]);
    double bs[{Ma}], nw[{Ma}];   /* the bias's column mask; the lanes whose radius is by row sums */
    for (int m = 0; m < {Ma}; ++m) {{ bs[m] = m < L; nw[m] = all_narrow | narrow[m % L]; }}
    for (int i = 0; i < {W.shape[0]}; ++i) {{
      const double bi = B{dtag}_{k}[i], ri = R{dtag}_{k}[i];
      for (int m = 0; m < {Ma}; ++m) {{
        double zi = zc[i][m] + bs[m] * bi;   /* + b in the value's columns, + 0 (exact) elsewhere */
        double ac = ri * mc[m] + bs[m] * fabs(bi);
        /* |W| r <= ||W_i||_1 max r (narrow lanes), or the single-precision sum's bound */
        double zrm = nw[m] != 0.0 ? ri * rm[m] : (double)zr[i][m] * {_hex(k32)} + {_hex(t32)};
        double rad = (zrm + {_hex(gamma)} * ac) * {_hex(1.0 + 2.0 * gamma)} + {_hex(2.0**-1000 * n)};
        V{v}l[i][m] = dn(zi - rad); V{v}h[i][m] = up(zi + rad);
      }}
    }} }}""")
        elif name in ("add", "sub"):
            x, y = op[1], op[2]
            body.append(f"  for (int e = 0; e < {w}; ++e) for (int m = 0; m < {M}; ++m) "
                        f"iv_{name}(V{x}l[e][m], V{x}h[e][m], V{y}l[e][m], V{y}h[e][m], &V{v}l[e][m], &V{v}h[e][m]);")
        elif name in ("addc", "mulc"):
            x = op[1]
            data.append(_array(f"C{dtag}_{k}", op[2]))
            if name == "addc":
                st = (f"if (m < L) {{ V{v}l[e][m] = dn(V{x}l[e][m] + C{dtag}_{k}[e]); "
                      f"V{v}h[e][m] = up(V{x}h[e][m] + C{dtag}_{k}[e]); }} "
                      f"else {{ V{v}l[e][m] = V{x}l[e][m]; V{v}h[e][m] = V{x}h[e][m]; }}")
            else:
                st = f"iv_scale(C{dtag}_{k}[e], V{x}l[e][m], V{x}h[e][m], &V{v}l[e][m], &V{v}h[e][m]);"
            body.append(f"  for (int e = 0; e < {w}; ++e) for (int m = 0; m < {M}; ++m) {{ {st} }}")
        elif name == "concat":
            off = 0
            for x in op[1]:
                body.append(f"  memcpy(&V{v}l[{off}][0], &V{x}l[0][0], sizeof(V{x}l)); "
                            f"memcpy(&V{v}h[{off}][0], &V{x}h[0][0], sizeof(V{x}h));")
                off += widths[x]
        elif name == "slice":
            _, x, s, e = op
            body.append(f"  memcpy(&V{v}l[0][0], &V{x}l[{s}][0], sizeof(V{v}l)); "
                        f"memcpy(&V{v}h[0][0], &V{x}h[{s}][0], sizeof(V{v}h));")
        elif name == "act" and op[2] == "identity":
            x = op[1]
            body.append(f"  memcpy(V{v}l, V{x}l, sizeof(V{v}l)); memcpy(V{v}h, V{x}h, sizeof(V{v}h));")
        else:  # act, clip
            x = op[1]
            if name == "clip":
                data += [_array(f"C{dtag}_{k}", op[2]), _array(f"D{dtag}_{k}", op[3])]
                kind, c0, c1 = "4", f"C{dtag}_{k}[e]", f"D{dtag}_{k}[e]"
            else:
                kind, c0, c1 = str({"tanh": 0, "sigmoid": 1, "relu": 2, "softplus": 3}[op[2]]), "0.0", "0.0"
            lines = [f"  {{ double Sl[{w}][L], Sh[{w}][L], Kl[{w}][L], Kh[{w}][L];"]
            if kind == "0":   # tanh: branch-free inline bounds over contiguous copies (one vector loop)
                # (flat arrays: one loop over all w L entries indexes within its array)
                lines += [f"  double Zl[{w} * L], Zh[{w} * L], Yl[{w} * L], Yh[{w} * L];",
                          f"  for (int e = 0; e < {w}; ++e) {{ memcpy(&Zl[e * L], V{x}l[e], L * sizeof(double)); "
                          f"memcpy(&Zh[e * L], V{x}h[e], L * sizeof(double)); }}",
                          f"  tanh_values({w} * L, Zl, Zh, Yl, Yh);",
                          f"  for (int e = 0; e < {w}; ++e) for (int i = 0; i < L; ++i)",
                          f"    tanh_slopes(Zl[e * L + i], Zh[e * L + i], Yl[e * L + i], Yh[e * L + i], &V{v}l[e][i], "
                          f"&V{v}h[e][i], &Sl[e][i], &Sh[e][i], &Kl[e][i], &Kh[e][i]);"]
            else:
                lines += [f"  for (int e = 0; e < {w}; ++e) for (int i = 0; i < L; ++i) {{",
                          "    double bb[6];",
                          f"    act_bounds({kind}, V{x}l[e][i], V{x}h[e][i], {c0}, {c1}, {order}, bb);",
                          f"    V{v}l[e][i] = bb[0]; V{v}h[e][i] = bb[1]; Sl[e][i] = bb[2]; Sh[e][i] = bb[3]; "
                          "Kl[e][i] = bb[4]; Kh[e][i] = bb[5];",
                          "  }"]
            lines.append("  (void)Kl; (void)Kh;")
            # the derivative columns lane by lane (branch-free interval products: vectorised)
            if x in exact:   # (whatever the order: functions of one network share the arrays)
                ia, ib = [a - 1 for a, _ in pairs], [b - 1 for _, b in pairs]
                pa, pb, pn = _product_bounds(exact[x][:, ia], exact[x][:, ib])
                xdata += [_array(f"PA{xtag}_{k}", pa), _array(f"PB{xtag}_{k}", pb), _array(f"PN{xtag}_{k}", pn)]
            if order >= 1 and x in known:   # y' = s G, y'' = k (G_a G_b) (G constant, its Hessian 0)
                lines.append(f"  for (int e = 0; e < {w}; ++e) for (int j = 1; j < {1 + nd}; ++j) "
                             "for (int i = 0; i < L; ++i)")
                lines.append(f"    iv_mul_pos(Sl[e][i], Sh[e][i], XG{xtag}_{x}[e][j - 1], XU{xtag}_{x}[e][j - 1], "
                             f"&V{v}l[e][j * L + i], &V{v}h[e][j * L + i]);")
                if order >= 2:   # |G_a G_b| k, negated where G_a G_b < 0
                    lines.append(f"  for (int e = 0; e < {w}; ++e) for (int q = 0; q < {len(pairs)}; ++q) {{")
                    lines.append(f"    const double pa = PA{xtag}_{k}[e][q], pb = PB{xtag}_{k}[e][q], "
                                 f"ng = PN{xtag}_{k}[e][q]; const int hc = ({1 + nd} + q) * L;")
                    lines.append("    for (int i = 0; i < L; ++i) {")
                    lines.append("      double tl, th; iv_mul_pos(pa, pb, Kl[e][i], Kh[e][i], &tl, &th);")
                    lines.append(f"      V{v}l[e][hc + i] = ng > 0.0 ? -th : tl; "
                                 f"V{v}h[e][hc + i] = ng > 0.0 ? -tl : th;")
                    lines.append("    }")
                    lines.append("  }")
            elif order >= 1:
                lines.append(f"  for (int e = 0; e < {w}; ++e) for (int j = 1; j < {1 + nd}; ++j) "
                             "for (int i = 0; i < L; ++i)")
                lines.append(f"    iv_mul_pos(Sl[e][i], Sh[e][i], V{x}l[e][j * L + i], V{x}h[e][j * L + i], "
                             f"&V{v}l[e][j * L + i], &V{v}h[e][j * L + i]);")
            if order >= 2 and x not in known:
                lines.append(f"  for (int e = 0; e < {w}; ++e) for (int q = 0; q < {len(pairs)}; ++q) {{")
                ca = "1" if nd == 1 else "1 + (q == 2)" if nd == 2 else "(q == 3 ? 3 : 1 + (q == 2))"
                cb = "1" if nd == 1 else "1 + (q > 0)" if nd == 2 else "(q == 3 ? 3 : 1 + (q > 0))"
                lines.append(f"    const int a = {ca}, b = {cb}, hc = ({1 + nd} + q) * L;")
                lines.append("    for (int i = 0; i < L; ++i) {")
                lines.append("      double pl, ph, ql, qh, tl, th;")
                lines.append(f"      iv_mul(V{x}l[e][a * L + i], V{x}h[e][a * L + i], V{x}l[e][b * L + i], "
                             f"V{x}h[e][b * L + i], &pl, &ph);")
                lines.append("      iv_mul(Kl[e][i], Kh[e][i], pl, ph, &ql, &qh);")
                lines.append(f"      iv_mul_pos(Sl[e][i], Sh[e][i], V{x}l[e][hc + i], V{x}h[e][hc + i], &tl, &th);")
                lines.append(f"      iv_add(ql, qh, tl, th, &V{v}l[e][hc + i], &V{v}h[e][hc + i]);")
                lines.append("    }")
                lines.append("  }")
            lines.append("  }")
            body.append("\n".join(lines))
    last = len(prog.ops)
    materialise(last)
    out = ["  for (int i = 0; i < L; ++i) {"]
    for s in range(n_out):
        src: tuple[int, int] | None
        if pair and s >= N_OUT:   # the outputs at equal readings: value, u' (column 3), u'' (column 7)
            src = ((s - N_OUT) % 2, (0, 3, 7)[(s - N_OUT) // 2])
        elif diag:
            src = (s % 2, s // 2) if s // 2 <= order else None
        elif right:   # value; d_r v_i in slots 3 and 5
            src = (s, 0) if s < 2 else ((s - 2) // 2, 1) if s in (3, 5) and order >= 1 else None
        elif s < 2:
            src = (s, 0)
        elif s < 6:
            src = ((s - 2) // 2, 1 + (s - 2) % 2) if order >= 1 else None
        else:
            src = ((s - 6) // 3, 1 + nd + (s - 6) % 3) if order >= 2 else None
        if src is None:
            out.append(f"    ol[{s}][i] = NAN; oh[{s}][i] = NAN;")
        else:
            e, col = src
            out.append(f"    ol[{s}][i] = V{last}l[{e}][{col} * L + i]; oh[{s}][i] = V{last}h[{e}][{col} * L + i];")
    out.append("  }")
    sig = (f"static __attribute__((noinline)) void net_{tag}_f{order}(const double il[2][L], const double ih[2][L], "
           f"double ol[{n_out}][L], double oh[{n_out}][L], const int* narrow, int all_narrow)")
    return "\n".join(data), "\n".join(xdata), sig + " {\n" + "\n".join(body + out) + "\n}"


def network_source(prog: Any, tag: str, order: int = 2, needed: int = 2, data: str | None = None,
                   consts: bool | None = None, value: bool = True, right: bool = False) -> str:
    """C of ``net_<tag>(al, ah, bl, bh, ol, oh)``: the enclosure of the network ``prog`` over the
    lane boxes of readings [al, ah] x [bl, bh] (each [L]) into the 12 output slots ([12][L], see
    :func:`slot`), of derivative order ``order`` (1 or 2) with the mean-value forms. Where every
    lane's box is narrow (no mean-value form) only the ``needed`` order is computed: the same
    value (and gradient, for ``needed`` >= 1; the derivative columns do not enter the lower
    orders), the slots above it NaN. ``data``: the tag of an earlier function of the same network
    whose weight arrays these functions read (None: written here); ``consts``: whether the
    constant derivative columns are written here (default: where the weights are; they are named
    by ``data``'s tag and shared by every function of the network but its diagonal ones). Without
    ``value`` (no reader of the value) an order-1 enclosure has no mean-value form (it tightens
    the value only) and no centre: the same derivatives, the value not met with the form. With
    ``right`` (order 1 without ``value``: readers of d_r v only) only the s_r column of the
    gradient is propagated (the value and slots 3 and 5; the same bits as the full pass's)."""
    if right and (order != 1 or value):
        raise ValueError("a pass in s_r alone is for an order-1 enclosure whose value is not read")
    if order not in (1, 2):
        raise ValueError(f"`order` must be 1 or 2, got {order!r}")
    low_order = min(max(int(needed), order - 1), order)
    dtag = tag if data is None else data
    arrays, xarrays, low = _forward_c(prog, tag, order - 1, dtag)
    write = data is None if consts is None else consts
    parts = [arrays if data is None else "", xarrays if write else "", low]   # (once per network)
    if right:   # its own constants (the directions' exact columns)
        _, rconsts, f = _forward_c(prog, tag, order, dtag, right=True, xtag="R" + tag)
        parts += [rconsts, f]
    else:
        parts.append(_forward_c(prog, tag, order, dtag)[2])
    grad_mv = ""
    if order == 2:
        grad_mv = """
        for (int j = 0; j < 2; ++j) {   /* gradient: J(m) + H(box) (box - m) */
          double sl = ml[2 + 2 * o + j][i], sh = mh[2 + 2 * o + j][i];
          for (int q = 0; q < 2; ++q) {
            int hs = 6 + 3 * o + j + q;   /* (j, q) -> d_ll, d_lr, d_rr */
            double pl, ph; iv_mul(ol[hs][i], oh[hs][i], dl[q], dh[q], &pl, &ph);
            iv_add(sl, sh, pl, ph, &sl, &sh);
          }
          tl[2 + 2 * o + j] = sl; th[2 + 2 * o + j] = sh;
        }"""
    # the centre's enclosure is what net_<tag> returns for the point box (cm, cm) where that is
    # the same function (order - 1 == low_order): it is looked up in and kept with the lane batches
    shared = "1" if low_order == order - 1 else "0"
    parts.append(f"""static __thread double net_{tag}_kin[{KEEP}][4][L], net_{tag}_kol[{KEEP}][{N_OUT}][L],
  net_{tag}_koh[{KEEP}][{N_OUT}][L];
static __thread int net_{tag}_kfull[{KEEP}], net_{tag}_knext;
/* the kept lane batches, per thread: a program that meets the same boxes twice (W(s, s) in a
   mean-value form and beside it, a box's centre as the centre of its mean-value form and as a
   point) computes them once (the result depends on the inputs' bits only) */
static int net_{tag}_find(const double in[4][L], double ol[{N_OUT}][L], double oh[{N_OUT}][L]) {{
  for (int k = 0; k < {KEEP}; ++k)
    if (net_{tag}_kfull[k] && !memcmp(net_{tag}_kin[k], in, sizeof(net_{tag}_kin[k]))) {{
      memcpy(ol, net_{tag}_kol[k], sizeof(net_{tag}_kol[k])); memcpy(oh, net_{tag}_koh[k], sizeof(net_{tag}_koh[k]));
      return 1; }}
  return 0;
}}
static void net_{tag}_keep(const double in[4][L], double ol[{N_OUT}][L], double oh[{N_OUT}][L]) {{
  int k = net_{tag}_knext;
  memcpy(net_{tag}_kin[k], in, sizeof(net_{tag}_kin[k]));
  memcpy(net_{tag}_kol[k], ol, sizeof(net_{tag}_kol[k])); memcpy(net_{tag}_koh[k], oh, sizeof(net_{tag}_koh[k]));
  net_{tag}_kfull[k] = 1; net_{tag}_knext = (k + 1) % {KEEP};
}}
static void net_{tag}_compute(const double* al, const double* ah, const double* bl,
                             const double* bh, double ol[{N_OUT}][L], double oh[{N_OUT}][L]);
static __attribute__((noinline)) void net_{tag}(const double* al, const double* ah,
    const double* bl, const double* bh, double ol[{N_OUT}][L], double oh[{N_OUT}][L]) {{
  double in[4][L];
  memcpy(in[0], al, sizeof(in[0])); memcpy(in[1], ah, sizeof(in[1]));
  memcpy(in[2], bl, sizeof(in[2])); memcpy(in[3], bh, sizeof(in[3]));
  if (net_{tag}_find(in, ol, oh)) return;
  net_{tag}_compute(al, ah, bl, bh, ol, oh);
  net_{tag}_keep(in, ol, oh);
}}

static void net_{tag}_compute(const double* al, const double* ah, const double* bl,
                             const double* bh, double ol[{N_OUT}][L], double oh[{N_OUT}][L]) {{
  double il[2][L], ih[2][L], cm[2][L], ml[{N_OUT}][L], mh[{N_OUT}][L];
  int bad[L], narrow[L], all_narrow = 1, points[L];
  for (int i = 0; i < L; ++i) {{
    bad[i] = !((al[i] <= ah[i]) & (bl[i] <= bh[i]));
    il[0][i] = bad[i] ? 0.0 : al[i]; ih[0][i] = bad[i] ? 0.0 : ah[i];
    il[1][i] = bad[i] ? 0.0 : bl[i]; ih[1][i] = bad[i] ? 0.0 : bh[i];
    narrow[i] = 1; points[i] = 1;
    for (int e = 0; e < 2; ++e) {{
      cm[e][i] = 0.5 * (il[e][i] + ih[e][i]);
      if (!(ih[e][i] - il[e][i] <= NARROW * (1.0 + fabs(cm[e][i])))) narrow[i] = 0;
    }}
    all_narrow &= narrow[i];
  }}
  if (all_narrow) net_{tag}_f{low_order}(il, ih, ol, oh, narrow, 1);
  else net_{tag}_f{order}(il, ih, ol, oh, narrow, 0);
  if (!all_narrow && {int(value or order != 1)}) {{   /* the mean-value forms about the centre (narrow: no gain) */
    double cin[4][L];
    int finite = 1;
    for (int i = 0; i < L; ++i) {{
      cin[0][i] = cm[0][i]; cin[1][i] = cm[0][i]; cin[2][i] = cm[1][i]; cin[3][i] = cm[1][i];
      finite &= isfinite(cm[0][i]) & isfinite(cm[1][i]);
    }}
    /* a finite centre's enclosure is net_{tag}'s of the point box (cm, cm) when that is the same
       function: the same bits whether it is found or computed */
    const int shared = {shared} && finite;
    if (!(shared && net_{tag}_find(cin, ml, mh))) {{
      net_{tag}_f{order - 1}(cm, cm, ml, mh, points, 1);
      for (int s = 0; s < {N_OUT}; ++s)
        for (int i = 0; i < L; ++i)
          if (!(isfinite(ml[s][i]) & isfinite(mh[s][i]))) {{ ml[s][i] = NAN; mh[s][i] = NAN; }}
      if (shared) net_{tag}_keep(cin, ml, mh);
    }}
    for (int i = 0; i < L; ++i) {{
      if (narrow[i]) continue;
      double dl[2], dh[2], tl[{N_OUT}], th[{N_OUT}];
      for (int e = 0; e < 2; ++e) {{ dl[e] = dn(il[e][i] - cm[e][i]); dh[e] = up(ih[e][i] - cm[e][i]); }}
      for (int o = 0; o < 2; ++o) {{
        double sl = ml[o][i], sh = mh[o][i];   /* value: v(m) + G(box) (box - m) */
        for (int q = 0; q < 2; ++q) {{
          double pl, ph; iv_mul(ol[2 + 2 * o + q][i], oh[2 + 2 * o + q][i], dl[q], dh[q], &pl, &ph);
          iv_add(sl, sh, pl, ph, &sl, &sh);
        }}
        tl[o] = sl; th[o] = sh;{grad_mv}
      }}
      for (int s = 0; s < {2 if order == 1 else 6}; ++s) {{
        ol[s][i] = fmx(ol[s][i], tl[s]); oh[s][i] = fmn(oh[s][i], th[s]); }}
    }}
  }}
  for (int s = 0; s < {N_OUT}; ++s)
    for (int i = 0; i < L; ++i)
      if (bad[i] | !(isfinite(ol[s][i]) & isfinite(oh[s][i]))) {{ ol[s][i] = NAN; oh[s][i] = NAN; }}
}}""")
    return "\n\n".join(p for p in parts if p)


def diagonal_source(prog: Any, tag: str, order: int = 2, needed: int = 2, data: str | None = None,
                    consts: str | None = None) -> str:
    """C of ``net_<tag>(xl, xh, ol, oh)``: the enclosure of the network ``prog``'s outputs at equal
    readings, u_i(s) = v_i(s, s), and of their derivatives d^k u_i / ds^k up to ``order`` (1 or 2)
    over the lane intervals [xl, xh] of s ([L] each) into the 6 slots of :func:`diagonal_slot`
    ([6][L]): forward mode in the one direction (1, 1) (3 columns a lane at order 2, where both
    readings' 6), the value and u' also by the mean-value forms about the interval's centre, the
    narrower kept, as :meth:`bvtheory.network.Program.enclose_diagonal`. ``needed``: as in
    :func:`network_source`. ``data``: the tag of an earlier function of the same network whose
    weight arrays these functions read, ``consts``: of an earlier diagonal one whose constant
    derivative columns they read (None: written here)."""
    if order not in (1, 2):
        raise ValueError(f"`order` must be 1 or 2, got {order!r}")
    low_order = min(max(int(needed), order - 1), order)
    dtag = tag if data is None else data
    xtag = "D" + (tag if consts is None else consts)
    arrays, xarrays, low = _forward_c(prog, tag, order - 1, dtag, diag=True, xtag=xtag)
    parts = [arrays if data is None else "", xarrays if consts is None else "", low,
             _forward_c(prog, tag, order, dtag, diag=True, xtag=xtag)[2]]
    n = N_OUT_DIAG
    grad_mv = ""
    if order == 2:   # u'(m) + u''(x) (x - m)
        grad_mv = """
        { double pl, ph; iv_mul(ol[4 + o][i], oh[4 + o][i], dl, dh, &pl, &ph);
          iv_add(ml[2 + o][i], mh[2 + o][i], pl, ph, &tl[2 + o], &th[2 + o]); }"""
    shared = "1" if low_order == order - 1 else "0"
    parts.append(f"""static __thread double net_{tag}_kin[{KEEP}][2][L], net_{tag}_kol[{KEEP}][{n}][L],
  net_{tag}_koh[{KEEP}][{n}][L];
static __thread int net_{tag}_kfull[{KEEP}], net_{tag}_knext;
/* the kept lane batches, per thread (as a network's enclosure: the mean-value node meets the
   interval and its centre again) */
static int net_{tag}_find(const double in[2][L], double ol[{n}][L], double oh[{n}][L]) {{
  for (int k = 0; k < {KEEP}; ++k)
    if (net_{tag}_kfull[k] && !memcmp(net_{tag}_kin[k], in, sizeof(net_{tag}_kin[k]))) {{
      memcpy(ol, net_{tag}_kol[k], sizeof(net_{tag}_kol[k])); memcpy(oh, net_{tag}_koh[k], sizeof(net_{tag}_koh[k]));
      return 1; }}
  return 0;
}}
static void net_{tag}_keep(const double in[2][L], double ol[{n}][L], double oh[{n}][L]) {{
  int k = net_{tag}_knext;
  memcpy(net_{tag}_kin[k], in, sizeof(net_{tag}_kin[k]));
  memcpy(net_{tag}_kol[k], ol, sizeof(net_{tag}_kol[k])); memcpy(net_{tag}_koh[k], oh, sizeof(net_{tag}_koh[k]));
  net_{tag}_kfull[k] = 1; net_{tag}_knext = (k + 1) % {KEEP};
}}
static void net_{tag}_compute(const double* xl, const double* xh, double ol[{n}][L], double oh[{n}][L]);
static __attribute__((noinline)) void net_{tag}(const double* xl, const double* xh, double ol[{n}][L],
                                                double oh[{n}][L]) {{
  double in[2][L];
  memcpy(in[0], xl, sizeof(in[0])); memcpy(in[1], xh, sizeof(in[1]));
  if (net_{tag}_find(in, ol, oh)) return;
  net_{tag}_compute(xl, xh, ol, oh);
  net_{tag}_keep(in, ol, oh);
}}

static void net_{tag}_compute(const double* xl, const double* xh, double ol[{n}][L], double oh[{n}][L]) {{
  double il[2][L], ih[2][L], cm[2][L], ml[{n}][L], mh[{n}][L];
  int bad[L], narrow[L], all_narrow = 1, points[L];
  for (int i = 0; i < L; ++i) {{
    bad[i] = !(xl[i] <= xh[i]);
    il[0][i] = il[1][i] = bad[i] ? 0.0 : xl[i]; ih[0][i] = ih[1][i] = bad[i] ? 0.0 : xh[i];
    points[i] = 1;
    cm[0][i] = cm[1][i] = 0.5 * (il[0][i] + ih[0][i]);
    narrow[i] = ih[0][i] - il[0][i] <= NARROW * (1.0 + fabs(cm[0][i]));
    all_narrow &= narrow[i];
  }}
  if (all_narrow) net_{tag}_f{low_order}(il, ih, ol, oh, narrow, 1);
  else net_{tag}_f{order}(il, ih, ol, oh, narrow, 0);
  if (!all_narrow) {{   /* the mean-value forms about the centre (for a narrow interval: no gain) */
    int finite = 1;
    for (int i = 0; i < L; ++i) finite &= isfinite(cm[0][i]);
    /* a finite centre's enclosure is net_{tag}'s of the point (cm, cm) when that is the same
       function: the same bits whether it is found or computed */
    const int shared = {shared} && finite;
    if (!(shared && net_{tag}_find(cm, ml, mh))) {{
      net_{tag}_f{order - 1}(cm, cm, ml, mh, points, 1);
      for (int s = 0; s < {n}; ++s)
        for (int i = 0; i < L; ++i)
          if (!(isfinite(ml[s][i]) & isfinite(mh[s][i]))) {{ ml[s][i] = NAN; mh[s][i] = NAN; }}
      if (shared) net_{tag}_keep(cm, ml, mh);
    }}
    for (int i = 0; i < L; ++i) {{
      if (narrow[i]) continue;
      double dl = dn(il[0][i] - cm[0][i]), dh = up(ih[0][i] - cm[0][i]), tl[{n}], th[{n}];
      for (int o = 0; o < 2; ++o) {{
        {{ double pl, ph; iv_mul(ol[2 + o][i], oh[2 + o][i], dl, dh, &pl, &ph);   /* u(m) + u'(x) (x - m) */
          iv_add(ml[o][i], mh[o][i], pl, ph, &tl[o], &th[o]); }}{grad_mv}
      }}
      for (int s = 0; s < {2 if order == 1 else 4}; ++s) {{
        ol[s][i] = fmx(ol[s][i], tl[s]); oh[s][i] = fmn(oh[s][i], th[s]); }}
    }}
  }}
  for (int s = 0; s < {n}; ++s)
    for (int i = 0; i < L; ++i)
      if (bad[i] | !(isfinite(ol[s][i]) & isfinite(oh[s][i]))) {{ ol[s][i] = NAN; oh[s][i] = NAN; }}
}}""")
    return "\n\n".join(p for p in parts if p)



def pair_source(tag: str, needed: int = 2, prog: Any = None, diagonal: str | None = None,
                data: str | None = None, shared: bool = True) -> str:
    """C of ``net_<tag>_pair(al, ah, bl, bh, hl, hh, ol, oh, sl, sh)``, beside an order-2
    :func:`network_source` of ``tag`` (of that ``needed``): the enclosures over the lane boxes [al,
    ah] x [bl, bh] (into ol, oh) and over boxes [al, ah] x [hl, hh] that contain them (into sl,
    sh; the caller's guarantee: the Jacobian program's (s_l, s_r) and (s_l, hull(s_r, s_l))), as
    :meth:`bvtheory.network.Program.enclose_pair`: one forward pass of order 2 over the containing
    box, one of order 1 at the centre m of the smaller box (the containing box's centre where m
    is not in it), the containing box's value and gradient met with the mean-value forms about m,
    and the smaller box's bounds those, met with the mean-value forms about m with the containing
    box's gradient and Hessian.

    With ``diagonal`` (the tag of the :func:`diagonal_source` function of the network ``prog``
    whose weights are ``data``'s; ``needed`` 2): ``net_<tag>_<diagonal>_pair``, whose pass over the
    containing box also carries the direction (1, 1) (8 columns a lane, the first 12 slots the same
    bits): the outputs at equal readings over s in [al, ah] (the segment {(s, s)} lies in the
    containing box: NaN in a lane where [hl, hh] does not hold [al, ah]) are its value (met with
    its form about m) and its columns u', u'', met with the mean-value forms about (c, c), c the
    centre of [al, ah], as :meth:`bvtheory.network.Program.enclose_pair` with ``diagonal``: u(c)
    and u'(c) from the centre pass at m and the containing box's gradient and Hessian, or, in a
    batch with a lane where they are wide against the forms' other terms
    (:data:`bvtheory.network.CENTRE_RATIO`), the diagonal function's order-1 pass at the point for
    the lanes that need it. They are kept with that function's lane batches for the input [al, ah]
    and (where ``shared``: the function's own pass at a point is that order-1 pass) for the point
    c, so that its next calls on them (W(s, s) in the mean-value node and beside it, W(c, c) at
    the node's centre) return them."""
    if diagonal is not None and int(needed) != 2:
        raise ValueError("a pair that encloses the outputs at equal readings is of needed order 2")
    n = N_OUT
    low_order = min(max(int(needed), 1), 2)
    mv = """
      double vl = cl[o][i], vh = ch[o][i];   /* value: v(m) + G (box - m) */
      for (int q = 0; q < 2; ++q) {
        double pl, ph; iv_mul(EL[2 + 2 * o + q][i], EH[2 + 2 * o + q][i], dl[q], dh[q], &pl, &ph);
        iv_add(vl, vh, pl, ph, &vl, &vh);
      }
      XL[o][i] = fmx(XL[o][i], vl); XH[o][i] = fmn(XH[o][i], vh);
      for (int j = 0; j < 2; ++j) {   /* gradient: J(m) + H (box - m) */
        double gl = cl[2 + 2 * o + j][i], gh = ch[2 + 2 * o + j][i];
        for (int q = 0; q < 2; ++q) {
          int hs = 6 + 3 * o + j + q;   /* (j, q) -> d_ll, d_lr, d_rr */
          double pl, ph; iv_mul(EL[hs][i], EH[hs][i], dl[q], dh[q], &pl, &ph);
          iv_add(gl, gh, pl, ph, &gl, &gh);
        }
        XL[2 + 2 * o + j][i] = fmx(XL[2 + 2 * o + j][i], gl); XH[2 + 2 * o + j][i] = fmn(XH[2 + 2 * o + j][i], gh);
      }"""
    sup_mv = mv.replace("EL", "sl").replace("EH", "sh").replace("XL", "sl").replace("XH", "sh")
    own_mv = mv.replace("EL", "sl").replace("EH", "sh").replace("XL", "ol").replace("XH", "oh")
    name = f"net_{tag}" if diagonal is None else f"net_{tag}_{diagonal}"
    forward = ""
    if diagonal is None:
        first = f"""  if (all_narrow) net_{tag}_f{low_order}(il, ih, sl, sh, narrow, 1);
  else net_{tag}_f2(il, ih, sl, sh, narrow, 0);"""
        last = ""
    else:
        dtag = tag if data is None else data
        _, xarrays, forward = _forward_c(prog, f"{tag}_{diagonal}", 2, dtag, xtag=f"P{tag}{diagonal}", pair=True)
        forward = xarrays + "\n" + forward + "\n\n"
        d = N_OUT_DIAG
        first = f"""  /* both readings (the first {n} slots), then (1, 1) */
  double PL[{N_OUT_PAIR}][L], PH[{N_OUT_PAIR}][L];
  net_{tag}_{diagonal}_f2(il, ih, PL, PH, narrow, all_narrow);
  memcpy(sl, PL, sizeof(double) * {n} * L); memcpy(sh, PH, sizeof(double) * {n} * L);"""
        ratio = _network.CENTRE_RATIO   # (None: the pass at (c, c) in every lane)
        need = "1" if ratio is None else (f"!((mh[o][i] - ml[o][i]) <= {_hex(ratio)} * 2.0 * h * mag "
                                          "+ 0x1p-40 * (1.0 + fabs(ml[o][i])))")
        last = f"""
  {{ /* the outputs at equal readings over s in [al, ah], kept with net_{diagonal}'s lane batches */
    double xl[L], xh[L], cc[2][L], ml[{d}][L], mh[{d}][L], DL[{d}][L], DH[{d}][L], in[2][L];
    int finite = 1;
    for (int i = 0; i < L; ++i) {{
      int b = !(al[i] <= ah[i]);
      xl[i] = b ? 0.0 : al[i]; xh[i] = b ? 0.0 : ah[i];
      cc[0][i] = cc[1][i] = 0.5 * (xl[i] + xh[i]);
      finite &= isfinite(cc[0][i]);
    }}
    /* the centre (c, c) without a pass of its own: the pair's centre pass at m and the containing
       box's gradient G and Hessian H (the box holds (c, c) and m, so the segment between them), d
       = (c, c) - m: u(c) = v(c, c) in v(m) + g(m) . d + d^T H d / 2 and in v(m) + G . d; u'(c) in
       g(m) . (1, 1) + (H d) . (1, 1) (NaN where the containing box does not hold s_l) */
    for (int i = 0; i < L; ++i) {{
      const int held = !bad[i] & (hl[i] <= al[i]) & (ah[i] <= hh[i]);
      double d0l, d0h, d1l, d1h, e0l, e0h, e1l, e1h, xl_, xh_;
      const int z0 = cc[0][i] == cm[0][i], z1 = cc[1][i] == cm[1][i];   /* (an exact 0 stays 0) */
      d0l = z0 ? 0.0 : dn(cc[0][i] - cm[0][i]); d0h = z0 ? 0.0 : up(cc[0][i] - cm[0][i]);
      d1l = z1 ? 0.0 : dn(cc[1][i] - cm[1][i]); d1h = z1 ? 0.0 : up(cc[1][i] - cm[1][i]);
      iv_sqr(d0l, d0h, &e0l, &e0h); iv_sqr(d1l, d1h, &e1l, &e1h); iv_mul(d0l, d0h, d1l, d1h, &xl_, &xh_);
      for (int o = 0; o < 2; ++o) {{
        const int g0 = 2 + 2 * o, g1 = 3 + 2 * o, h00 = 6 + 3 * o, h01 = 7 + 3 * o, h11 = 8 + 3 * o;
        double al_, ah_, bl_, bh_, pl, ph, ql, qh;
        iv_mul(sl[g0][i], sh[g0][i], d0l, d0h, &pl, &ph); iv_add(cl[o][i], ch[o][i], pl, ph, &al_, &ah_);
        iv_mul(sl[g1][i], sh[g1][i], d1l, d1h, &pl, &ph); iv_add(al_, ah_, pl, ph, &al_, &ah_);
        iv_mul(sl[h00][i], sh[h00][i], e0l, e0h, &pl, &ph); iv_mul(sl[h11][i], sh[h11][i], e1l, e1h, &ql, &qh);
        iv_add(pl, ph, ql, qh, &pl, &ph); iv_scale(0.5, pl, ph, &pl, &ph);
        iv_mul(sl[h01][i], sh[h01][i], xl_, xh_, &ql, &qh); iv_add(pl, ph, ql, qh, &bl_, &bh_);
        iv_mul(cl[g0][i], ch[g0][i], d0l, d0h, &pl, &ph); iv_add(bl_, bh_, pl, ph, &bl_, &bh_);
        iv_mul(cl[g1][i], ch[g1][i], d1l, d1h, &pl, &ph); iv_add(bl_, bh_, pl, ph, &bl_, &bh_);
        iv_add(cl[o][i], ch[o][i], bl_, bh_, &bl_, &bh_);
        ml[o][i] = fmx(al_, bl_); mh[o][i] = fmn(ah_, bh_);
        iv_add(sl[h00][i], sh[h00][i], sl[h01][i], sh[h01][i], &pl, &ph); iv_mul(pl, ph, d0l, d0h, &pl, &ph);
        iv_add(sl[h01][i], sh[h01][i], sl[h11][i], sh[h11][i], &ql, &qh); iv_mul(ql, qh, d1l, d1h, &ql, &qh);
        iv_add(pl, ph, ql, qh, &pl, &ph);
        iv_add(cl[g0][i], ch[g0][i], cl[g1][i], ch[g1][i], &ql, &qh);
        iv_add(ql, qh, pl, ph, &ml[2 + o][i], &mh[2 + o][i]);
        ml[4 + o][i] = NAN; mh[4 + o][i] = NAN;
      }}
      for (int s = 0; s < {d}; ++s)
        if (!held | !(isfinite(ml[s][i]) & isfinite(mh[s][i]))) {{ ml[s][i] = NAN; mh[s][i] = NAN; }}
    }}
    {{ int need[L], any = 0;
      for (int i = 0; i < L; ++i) {{
        double h = 0.5 * (xh[i] - xl[i]);
        need[i] = 0;
        for (int o = 0; o < 4; ++o) {{   /* u (its form's other term: u'(box) (s - c)), u' (u'') */
          double mag = mx(fabs(PL[{n} + 2 + o][i]), fabs(PH[{n} + 2 + o][i]));
          need[i] |= {need};
        }}
        any |= need[i];
      }}
      if (any) {{   /* the order-1 pass at (c, c) for the lanes that need it */
        double pl_[{d}][L], ph_[{d}][L];
        net_{diagonal}_f1(cc, cc, pl_, ph_, points, 1);
        for (int i = 0; i < L; ++i)
          for (int s = 0; s < {d}; ++s)
            if (need[i]) {{
              int ok = isfinite(pl_[s][i]) & isfinite(ph_[s][i]);
              ml[s][i] = ok ? pl_[s][i] : NAN; mh[s][i] = ok ? ph_[s][i] : NAN; }}
      }}
    }}
    /* kept for the point (c, c) (a batch kept for it before: dropped, so that what is found there
       is this pair's whatever was enclosed before) */
    if ({int(shared)} && finite) {{
      for (int k = 0; k < {KEEP}; ++k)
        if (net_{diagonal}_kfull[k] && !memcmp(net_{diagonal}_kin[k], cc, sizeof(cc))) net_{diagonal}_kfull[k] = 0;
      net_{diagonal}_keep(cc, ml, mh);
    }}
    for (int i = 0; i < L; ++i) {{
      const int held = !bad[i] & (hl[i] <= al[i]) & (ah[i] <= hh[i]);
      double dl = dn(xl[i] - cc[0][i]), dh = up(xh[i] - cc[0][i]);
      for (int o = 0; o < 2; ++o) {{
        double pl, ph, tl, th;
        iv_mul(PL[{n} + 2 + o][i], PH[{n} + 2 + o][i], dl, dh, &pl, &ph);   /* u(c) + u'(box) (s - c) */
        iv_add(ml[o][i], mh[o][i], pl, ph, &tl, &th);
        DL[o][i] = fmx(sl[o][i], tl); DH[o][i] = fmn(sh[o][i], th);
        iv_mul(PL[{n} + 4 + o][i], PH[{n} + 4 + o][i], dl, dh, &pl, &ph);   /* u'(c) + u''(box) (s - c) */
        iv_add(ml[2 + o][i], mh[2 + o][i], pl, ph, &tl, &th);
        DL[2 + o][i] = fmx(PL[{n} + 2 + o][i], tl); DH[2 + o][i] = fmn(PH[{n} + 2 + o][i], th);
        DL[4 + o][i] = PL[{n} + 4 + o][i]; DH[4 + o][i] = PH[{n} + 4 + o][i];
      }}
      for (int s = 0; s < {d}; ++s)
        if (!held | !(isfinite(DL[s][i]) & isfinite(DH[s][i]))) {{ DL[s][i] = NAN; DH[s][i] = NAN; }}
    }}
    memcpy(in[0], al, sizeof(in[0])); memcpy(in[1], ah, sizeof(in[1]));
    /* (a batch kept for the same s_l with another containing box: dropped, so that what is found
       for s_l is this pair's whatever was enclosed before) */
    for (int k = 0; k < {KEEP}; ++k)
      if (net_{diagonal}_kfull[k] && !memcmp(net_{diagonal}_kin[k], in, sizeof(in))) net_{diagonal}_kfull[k] = 0;
    net_{diagonal}_keep(in, DL, DH);
  }}"""
    return forward + f"""static __attribute__((noinline)) void {name}_pair(const double* al, const double* ah,
    const double* bl, const double* bh, const double* hl, const double* hh, double ol[{n}][L], double oh[{n}][L],
    double sl[{n}][L], double sh[{n}][L]) {{
  double il[2][L], ih[2][L], cm[2][L], cl[{n}][L], ch[{n}][L];
  int bad[L], sbad[L], narrow[L], all_narrow = 1, points[L];
  for (int i = 0; i < L; ++i) {{
    sbad[i] = !((al[i] <= ah[i]) & (hl[i] <= hh[i]));
    bad[i] = sbad[i] | !(bl[i] <= bh[i]);
    il[0][i] = sbad[i] ? 0.0 : al[i]; ih[0][i] = sbad[i] ? 0.0 : ah[i];
    il[1][i] = sbad[i] ? 0.0 : hl[i]; ih[1][i] = sbad[i] ? 0.0 : hh[i];
    narrow[i] = 1; points[i] = 1;
    for (int e = 0; e < 2; ++e) {{
      double c = 0.5 * (il[e][i] + ih[e][i]);
      if (!(ih[e][i] - il[e][i] <= NARROW * (1.0 + fabs(c)))) narrow[i] = 0;
    }}
    all_narrow &= narrow[i];
    /* m: the smaller box's centre, where it lies in the containing box (else that one's) */
    cm[0][i] = 0.5 * (il[0][i] + ih[0][i]);
    double m = 0.5 * (bl[i] + bh[i]);
    cm[1][i] = (!bad[i] && il[1][i] <= m && m <= ih[1][i]) ? m : 0.5 * (il[1][i] + ih[1][i]);
  }}
{first}
  net_{tag}_f1(cm, cm, cl, ch, points, 1);
  for (int s = 0; s < {n}; ++s)
    for (int i = 0; i < L; ++i)
      if (!(isfinite(cl[s][i]) & isfinite(ch[s][i]))) {{ cl[s][i] = NAN; ch[s][i] = NAN; }}
  for (int i = 0; i < L; ++i) {{   /* the containing box: the mean-value forms about m (narrow: no gain) */
    if (narrow[i]) continue;
    double dl[2], dh[2];
    for (int e = 0; e < 2; ++e) {{ dl[e] = dn(il[e][i] - cm[e][i]); dh[e] = up(ih[e][i] - cm[e][i]); }}
    for (int o = 0; o < 2; ++o) {{{sup_mv}
    }}
  }}
  for (int s = 0; s < {n}; ++s)
    for (int i = 0; i < L; ++i)
      if (sbad[i] | !(isfinite(sl[s][i]) & isfinite(sh[s][i]))) {{ sl[s][i] = NAN; sh[s][i] = NAN; }}
  memcpy(ol, sl, sizeof(double) * {n} * L); memcpy(oh, sh, sizeof(double) * {n} * L);
  for (int i = 0; i < L; ++i) {{   /* the smaller box: the containing box's bounds, and about m */
    if (bad[i]) continue;
    double dl[2], dh[2];
    dl[0] = dn(al[i] - cm[0][i]); dh[0] = up(ah[i] - cm[0][i]);
    dl[1] = dn(bl[i] - cm[1][i]); dh[1] = up(bh[i] - cm[1][i]);
    for (int o = 0; o < 2; ++o) {{{own_mv}
    }}
  }}
  for (int s = 0; s < {n}; ++s)
    for (int i = 0; i < L; ++i)
      if (bad[i] | !(isfinite(ol[s][i]) & isfinite(oh[s][i]))) {{ ol[s][i] = NAN; oh[s][i] = NAN; }}{last}
}}"""
