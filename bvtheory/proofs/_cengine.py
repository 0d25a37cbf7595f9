r"""The compiled interval engine: the push loop of :mod:`bvtheory.proofs._lohner` in generated C.

:class:`CEngine` translates the interval programs the NumPy engine runs
(:class:`bvtheory.proofs._numpy_intervals.Program`: its ``tape``, instruction by instruction) into straight-line C,
appends the whole per-cell Lohner loop of :func:`bvtheory.proofs._lohner._push_numpy` (image,
Jacobian, frame, inverse enclosure, padding, stop rules, target containment), compiles it with
:data:`CFLAGS` through :func:`bvtheory.compiled.shared_object_of_source` (cached on disk, keyed
by the source and the flags) and runs it over batches of cells in threads (``ctypes`` releases
the GIL; cells are handed out in chunks from one atomic counter, so a thread that gets cheap
cells takes more).

**Rounding: the same rules as the NumPy backend** (:mod:`bvtheory.proofs._numpy_intervals`).

* ``+ - * /`` and ``sqrt`` are IEEE 754 correctly rounded (round-to-nearest; nothing here changes
  the mode, and :data:`CFLAGS` has no ``-ffast-math``: no reassociation, no reciprocal
  approximations, no FMA contraction: ``-ffp-contract=off``). Every bound is then moved one ulp
  outwards by integer arithmetic on its bits (:c:func:`up`, :c:func:`dn`), which is exactly
  ``np.nextafter``: the C engine and the NumPy engine agree bit for bit on these operations.
* ``exp, log, sin, cos, atan2, tanh, erf, pow`` come from the C library (glibc) and are widened by
  the relative 2^-40 plus 2^-1022 of :data:`bvtheory.proofs._numpy_intervals.REL` and
  :data:`~bvtheory.proofs._numpy_intervals.ABS`: the same stated assumption (glibc's error bounds
  are measured, not proven). NumPy may use its own SIMD kernels for some of these, so here the two
  engines differ by an ulp or so before widening. On a CPU with AVX-512, sin, cos and atan2 come
  from glibc's vector math library (:func:`vector_libm`: a few ulp, the same widening). atan2 off
  its branch cut is evaluated at the two corners of a box where the exact atan2 is least and
  largest (it is monotone in x on each side of y = 0 and in y on each side of x = 0), not at all
  four: the same enclosure of the exact range.
* min / max propagate NaN like ``np.minimum`` / ``np.maximum``; the intersection of the map's two
  forms uses ``fmax`` / ``fmin`` like ``np.fmax`` / ``np.fmin`` (a NaN bound of one form is
  replaced by the other form's, which is sound).
* The tabulated univariate nodes read the tables the NumPy backend builds
  (:class:`bvtheory.proofs._numpy_intervals.Table`: passed as arrays), with the same index arithmetic; an argument
  outside the table's range is evaluated by the natural interval extension, generated from the
  table's own program.

With no C compiler (or ``BVTHEORY_JIT=0``, or a failed compilation) :func:`make_engine` returns
the NumPy engine and says so (``engine.name``).
"""

from __future__ import annotations

import copy
import ctypes
import ctypes.util
import functools
import math
import os
import threading
from collections.abc import Sequence
from typing import Any

import numpy as np

from .. import compiled
from ..threads import thread_count
from . import _cnetwork
from . import _numpy_intervals as iv
from ._lohner import R_PAD_REL, NumpyEngine, Pushed, PushSettings, Steps

#: Compiler flags: -O2; -fno-fast-math and -ffp-contract=off: IEEE arithmetic exactly as written
#: (no reassociation, no FMA contraction, no reciprocal approximations), which the outward
#: rounding relies on; -fno-math-errno lets gcc inline sqrt (it sets no errno; the result is the
#: same correctly rounded sqrt); -march=native -ftree-vectorize: the lane loops in SIMD registers
#: (IEEE operations lane by lane, results unchanged; the disk cache key then holds the host CPU);
#: -fno-trapping-math: no floating-point traps are enabled, so selects may be if-converted (after
#: -fno-fast-math, which turns trapping math back on: in the other order no lane loop with a
#: select vectorised).
CFLAGS = ("-O2", "-march=native", "-ftree-vectorize", "-fno-fast-math", "-fno-trapping-math", "-ffp-contract=off",
          "-fno-math-errno", "-fPIC", "-shared")
LIBS = ("-lm",)
#: ``BVTHEORY_LIBMVEC=0``: sin, cos and atan2 from the scalar C library even where glibc's vector
#: library could be used (:func:`vector_libm`).
ENV_LIBMVEC = "BVTHEORY_LIBMVEC"
#: Cells a thread takes from the shared counter at a time.
CHUNK = 16
#: Cells evaluated together by one pass through the interval program (each at its own step): the
#: programs are long straight-line code, so one pass serves several cells, and every lane operation
#: runs over this many lanes (four 8-double vectors: the call of each operation, its loop and the
#: scalar library calls' loops are shared by more cells than with 8 or 16, which took 1.3 and 1.1
#: times the CPU per interval step, measured on F = 3 - s, delta 0.5, d 1; 64 gained nothing).
LANES = 32
#: The fewest lanes: of a program too long for :data:`LANES` (see :data:`STACK_BYTES`), and of every
#: program with network instructions (see :func:`generate_source`).
MIN_LANES = 8
#: Stack bytes the slot arrays of one program call may take (16 bytes a slot and lane): a longer
#: program runs with fewer lanes, halved down to :data:`MIN_LANES`.
STACK_BYTES = 1 << 20


def lanes_for(n_slots: int) -> int:
    """The lanes of an engine whose longest program has ``n_slots`` slots (see :data:`STACK_BYTES`)."""
    lanes = LANES
    while lanes > MIN_LANES and 16 * lanes * n_slots > STACK_BYTES:
        lanes //= 2
    return lanes
def _hex(v: float) -> str:
    """A C double literal equal to v (hexadecimal: exact)."""
    if math.isnan(v):
        return "NAN"
    if math.isinf(v):
        return "INFINITY" if v > 0 else "(-INFINITY)"
    return float(v).hex()


RUNTIME = f"#define R_PAD_REL {_hex(R_PAD_REL)}\n" + r"""
#include <math.h>
#include <stdint.h>
#include <string.h>

#define REL 0x1p-40
#define ABSW 0x1p-1022
#define PI_LO 0x1.921fb54442d18p+1
#define PI_HI 0x1.921fb54442d19p+1
#define TWO_PI_LO 0x1.921fb54442d18p+2
#define TWO_PI_HI 0x1.921fb54442d19p+2
#define HALF_PI 0x1.921fb54442d18p+0
#define INL static inline __attribute__((always_inline))
#define RP const double* restrict
#define WP double* restrict

/* one ulp outwards: np.nextafter(x, +inf) and np.nextafter(x, -inf) */
INL double up(double x) {
  double y = x + 0.0;  /* -0 -> +0 (round to nearest); nothing else changes */
  uint64_t u; memcpy(&u, &y, 8);
  uint64_t r = u + (uint64_t)(((int64_t)u >> 63) | 1);  /* one ulp away from zero if y > 0, towards it if y < 0 */
  double z; memcpy(&z, &r, 8);
  return (y < INFINITY) ? z : y;  /* +inf and NaN stay */
}
INL double dn(double x) { return -up(-x); }
/* NaN-propagating min / max (np.minimum / np.maximum); a < b ? a : b is one minsd */
INL double mn(double a, double b) { return (a != a) ? a : (a < b ? a : b); }
INL double mx(double a, double b) { return (a != a) ? a : (a > b ? a : b); }
/* np.fmax / np.fmin: a NaN operand is ignored (libm's fmax, fmin inlined: they are a call each) */
INL double fmx(double a, double b) { return ((a > b) | (b != b)) ? a : b; }
INL double fmn(double a, double b) { return ((a < b) | (b != b)) ? a : b; }
INL double wlo(double x) { return x - (fabs(x) * REL + ABSW); }
INL double whi(double x) { return x + (fabs(x) * REL + ABSW); }
INL int isnan2(double a, double b) { return (a != a) | (b != b); }

#define IV(name) INL void name
IV(iv_add)(double al, double ah, double bl, double bh, double* rl, double* rh) { *rl = dn(al + bl); *rh = up(ah + bh); }
IV(iv_sub)(double al, double ah, double bl, double bh, double* rl, double* rh) { *rl = dn(al - bh); *rh = up(ah - bl); }
IV(iv_neg)(double al, double ah, double* rl, double* rh) { double t = -ah; *rh = -al; *rl = t; }
IV(iv_scale)(double c, double al, double ah, double* rl, double* rh) {
  if (c >= 0) { *rl = dn(c * al); *rh = up(c * ah); } else { double t = dn(c * ah); *rh = up(c * al); *rl = t; }
}
IV(iv_mul)(double al, double ah, double bl, double bh, double* rl, double* rh) {
  double p1 = al * bl, p2 = al * bh, p3 = ah * bl, p4 = ah * bh;
  int nan = (p1 != p1) | (p2 != p2) | (p3 != p3) | (p4 != p4);
  double m12 = p1 < p2 ? p1 : p2, m34 = p3 < p4 ? p3 : p4, M12 = p1 > p2 ? p1 : p2, M34 = p3 > p4 ? p3 : p4;
  double lo = dn(m12 < m34 ? m12 : m34), hi = up(M12 > M34 ? M12 : M34);
  *rl = nan ? NAN : lo; *rh = nan ? NAN : hi;
}
IV(iv_recip)(double al, double ah, double* rl, double* rh) {
  int zero = (al <= 0) & (ah >= 0);  /* & not &&: no branch, so the lanes vectorise */
  double lo = dn(1.0 / ah), hi = up(1.0 / al);
  *rl = zero ? -INFINITY : lo; *rh = zero ? INFINITY : hi;
}
IV(iv_div)(double al, double ah, double bl, double bh, double* rl, double* rh) {
  double il, ih; iv_recip(bl, bh, &il, &ih); iv_mul(al, ah, il, ih, rl, rh);
}
/* sqr and sqrt: the lower bound max(dn(.), 0) is selected after the outward step (the same
   values as selecting first; gcc vectorises this form, not a select inside dn's bit arithmetic) */
IV(iv_sqr)(double al, double ah, double* rl, double* rh) {
  double l2 = al * al, h2 = ah * ah;
  int pos = al >= 0, neg = ah <= 0;
  double d = dn(pos ? l2 : h2);
  double lo = d > 0.0 ? d : 0.0;
  *rl = (pos | neg) ? lo : 0.0; *rh = up(mx(l2, h2));
}
IV(iv_sqrt)(double al, double ah, double* rl, double* rh) {
  double d = dn(sqrt(al > 0.0 ? al : 0.0));
  double lo = d > 0.0 ? d : 0.0;
  *rl = (al != al) ? al : lo; *rh = up(sqrt(ah));
}
IV(iv_fpow)(double al, double ah, double p, double* rl, double* rh) {
  double b = mx(al, 0.0);
  double e1 = pow(b, p), e2 = pow(ah, p);
  double lo = (p > 0) ? e1 : e2, hi = (p > 0) ? e2 : e1;
  lo = mx(wlo(lo), 0.0); hi = whi(hi);
  if (p < 0) hi = (b <= 0) ? INFINITY : hi;
  *rl = lo; *rh = hi;
}
IV(iv_exp)(double al, double ah, double* rl, double* rh) { *rl = mx(wlo(exp(al)), 0.0); *rh = whi(exp(ah)); }
IV(iv_log)(double al, double ah, double* rl, double* rh) {
  *rl = (al <= 0) ? -INFINITY : wlo(log(mx(al, 0.0))); *rh = whi(log(ah));
}
IV(iv_tanh)(double al, double ah, double* rl, double* rh) {
  *rl = mx(wlo(tanh(al)), -1.0); *rh = mn(whi(tanh(ah)), 1.0); }
IV(iv_erf)(double al, double ah, double* rl, double* rh) { *rl = mx(wlo(erf(al)), -1.0); *rh = mn(whi(erf(ah)), 1.0); }
IV(iv_abs)(double al, double ah, double* rl, double* rh) {
  double lo = (al >= 0) ? al : ((ah <= 0) ? -ah : 0.0);
  *rl = lo; *rh = mx(fabs(al), fabs(ah));
}
INL int has_point(double al, double ah, double k) {
  double c_lo = (k >= 0) ? k * (PI_LO / 2) : k * (PI_HI / 2);
  double c_hi = (k >= 0) ? k * (PI_HI / 2) : k * (PI_LO / 2);
  return (dn(c_lo) <= ah) & (up(c_hi) >= al);
}
/* Python's x mod 4 of an integer-valued float (np.mod): exact (x / 4 and 4 floor(x / 4) are exact,
   and so is the difference, an integer in [0, 3]); NaN for an infinite or NaN x; branch-free */
INL double pymod4(double x) { return x - 4.0 * floor(x * 0.25); }
/* sin (max_k 1) or cos (max_k 0) over [lo, hi] from the library's values v1, v2 at lo and hi, in
   n <= L lanes (loops over the lanes, so that they vectorise) */
INL void trig_bounds(int n, RP lo, RP hi, RP v1, RP v2, int max_k, WP rl, WP rh) {
  double rlo[L], rhi[L], k0[L];
  int wide[L];
  for (int i = 0; i < n; ++i) {
    rlo[i] = wlo(mn(v1[i], v2[i])); rhi[i] = whi(mx(v1[i], v2[i]));
    wide[i] = !(hi[i] - lo[i] < 6.0);
    k0[i] = floor((wide[i] ? 0.0 : lo[i]) / HALF_PI) - 1;
  }
  for (int j = 0; j < 6; ++j)
    for (int i = 0; i < n; ++i) {
      double k = k0[i] + j;
      int inside = has_point(lo[i], hi[i], k);
      double kk = pymod4(k - max_k);
      rhi[i] = (inside & (kk == 0)) ? 1.0 : rhi[i];
      rlo[i] = (inside & (kk == 2)) ? -1.0 : rlo[i];
    }
  for (int i = 0; i < n; ++i) {
    double a = wide[i] ? -1.0 : mx(rlo[i], -1.0), b = wide[i] ? 1.0 : mn(rhi[i], 1.0);
    int nan = isnan2(lo[i], hi[i]);
    rl[i] = nan ? NAN : a; rh[i] = nan ? NAN : b;
  }
}
INL int same_bits(double a, double b) { uint64_t u, v; memcpy(&u, &a, 8); memcpy(&v, &b, 8); return u == v; }
static void iv_trig(double lo, double hi, int max_k, double* rl, double* rh) {
  double v1 = max_k ? sin(lo) : cos(lo), v2 = same_bits(lo, hi) ? v1 : (max_k ? sin(hi) : cos(hi));
  trig_bounds(1, &lo, &hi, &v1, &v2, max_k, rl, rh);
}
IV(iv_sin)(double al, double ah, double* rl, double* rh) { iv_trig(al, ah, 1, rl, rh); }
IV(iv_cos)(double al, double ah, double* rl, double* rh) { iv_trig(al, ah, 0, rl, rh); }
/* off atan2's branch cut: the corners (y0, x0) and (y1, x1) of the box where the exact atan2 takes
   its least and its largest value (see iv_atan2) */
INL void atan2_corners(double ylo, double yhi, double xlo, double xhi, double* y0, double* x0, double* y1,
                       double* x1) {
  int pos = ylo > 0, neg = yhi < 0;
  *x0 = pos ? xhi : xlo;
  *y0 = pos ? ((xhi >= 0) ? ylo : yhi) : (neg ? ((xlo >= 0) ? ylo : yhi) : ylo);
  *x1 = pos ? xlo : (neg ? xhi : xlo);
  *y1 = pos ? ((xlo >= 0) ? yhi : ylo) : (neg ? ((xhi >= 0) ? yhi : ylo) : yhi);
}
static void iv_atan2(double ylo, double yhi, double xlo, double xhi, double* rl, double* rh, int* cut_out) {
  int origin = (xlo <= 0) & (xhi >= 0) & (ylo <= 0) & (yhi >= 0);
  int cut = (xlo <= 0) & (ylo <= 0) & (yhi >= 0);
  double lo, hi;
  if (cut) {  /* the box meets the branch cut: every corner, on the branch (0, 2 pi) */
    double c[4] = {atan2(ylo, xlo), atan2(ylo, xhi), atan2(yhi, xlo), atan2(yhi, xhi)};
    double l2[4], h2[4];
    for (int i = 0; i < 4; ++i) {
      l2[i] = (c[i] < 0) ? c[i] + TWO_PI_LO : c[i];
      h2[i] = (c[i] < 0) ? c[i] + TWO_PI_HI : c[i];
      if (l2[i] == -PI_LO) l2[i] = PI_LO;
    }
    lo = mn(mn(l2[0], l2[1]), mn(l2[2], l2[3])); hi = mx(mx(h2[0], h2[1]), mx(h2[2], h2[3]));
  } else {
    /* off the cut the exact atan2 is smooth on the box and monotone in x on each side of y = 0
       (decreasing where y > 0, increasing where y < 0) and in y on each side of x = 0 (increasing
       where x > 0): its least and largest values over the box lie at the corners chosen here
       (a box meeting y = 0 lies in x > 0). The library's values there, widened, enclose them. */
    double y0, x0, y1, x1;
    atan2_corners(ylo, yhi, xlo, xhi, &y0, &x0, &y1, &x1);
    lo = atan2(y0, x0); hi = atan2(y1, x1);
  }
  lo = origin ? -PI_HI : wlo(lo);
  hi = origin ? PI_HI : whi(hi);
  int nan = isnan2(ylo, yhi) | isnan2(xlo, xhi);
  *rl = nan ? NAN : lo; *rh = nan ? NAN : hi;
  *cut_out |= cut | nan;
}

/* a tabulated univariate node: the sparse min/max table of bvtheory.proofs._numpy_intervals.Table */
typedef struct { const double* mlo; const double* mhi; double e0, eN, h; int64_t n;
                 int64_t mv; const double* dmlo; const double* dmhi; const double* cm; const double* fcl;
                 const double* fch; } tab_t;
"""

#: The lane versions of the interval operations: each applies the scalar operation to the L lanes
#: of its arguments (outputs never alias inputs: the tape assigns every result a new slot). The
#: generated programs are sequences of calls to these, so gcc compiles (and vectorises) each
#: operation once, and the programs compile in about a second whatever their length.
VECTOR_OPS = r"""
#define V2(name) static void v_##name(RP al, RP ah, RP bl, RP bh, WP rl, WP rh) { \
  for (int i = 0; i < L; ++i) iv_##name(al[i], ah[i], bl[i], bh[i], &rl[i], &rh[i]); }
#define V1(name) static void v_##name(RP al, RP ah, WP rl, WP rh) { \
  for (int i = 0; i < L; ++i) iv_##name(al[i], ah[i], &rl[i], &rh[i]); }
V2(add) V2(sub) V2(mul) V2(div)
V1(neg) V1(sqr) V1(recip) V1(sqrt) V1(exp) V1(log) V1(tanh) V1(erf) V1(abs)
#if BV_MVEC && defined(__AVX512F__)
/* glibc's vector math library (libmvec, AVX-512: 8 doubles a call) for sin, cos and atan2 */
#include <immintrin.h>
__m512d _ZGVeN8v_sin(__m512d);
__m512d _ZGVeN8v_cos(__m512d);
__m512d _ZGVeN8vv_atan2(__m512d, __m512d);
#define MVEC 1
INL void mv_sin(const double* x, double* r) {
  for (int i = 0; i < L; i += 8) _mm512_storeu_pd(r + i, _ZGVeN8v_sin(_mm512_loadu_pd(x + i))); }
INL void mv_cos(const double* x, double* r) {
  for (int i = 0; i < L; i += 8) _mm512_storeu_pd(r + i, _ZGVeN8v_cos(_mm512_loadu_pd(x + i))); }
INL void mv_atan2(const double* y, const double* x, double* r) {
  for (int i = 0; i < L; i += 8)
    _mm512_storeu_pd(r + i, _ZGVeN8vv_atan2(_mm512_loadu_pd(y + i), _mm512_loadu_pd(x + i))); }
#define VTRIG(name, max_k, fn) static void v_##name(RP al, RP ah, WP rl, WP rh) { \
  double v1[L], v2[L]; mv_##fn(al, v1); mv_##fn(ah, v2); trig_bounds(L, al, ah, v1, v2, max_k, rl, rh); }
#else
#define MVEC 0
/* sin, cos: the library's calls lane by lane (one for a point), then the extrema vectorised */
#define VTRIG(name, max_k, fn) static void v_##name(RP al, RP ah, WP rl, WP rh) { \
  double v1[L], v2[L]; \
  for (int i = 0; i < L; ++i) { v1[i] = fn(al[i]); v2[i] = same_bits(al[i], ah[i]) ? v1[i] : fn(ah[i]); } \
  trig_bounds(L, al, ah, v1, v2, max_k, rl, rh); }
#endif
VTRIG(sin, 1, sin) VTRIG(cos, 0, cos)
/* sin and cos of one argument (one sincos call where the C library has it: glibc's equals its sin
   and cos bit for bit, measured) */
#if defined(__GLIBC__)
void sincos(double, double*, double*);
INL void sin_cos(double x, double* s, double* c) { sincos(x, s, c); }
#else
INL void sin_cos(double x, double* s, double* c) { *s = sin(x); *c = cos(x); }
#endif
static void v_sincos(RP al, RP ah, WP sl, WP sh, WP cl, WP ch) {
  double s1[L], s2[L], c1[L], c2[L];
#if MVEC
  mv_sin(al, s1); mv_sin(ah, s2); mv_cos(al, c1); mv_cos(ah, c2);
#else
  for (int i = 0; i < L; ++i) {
    sin_cos(al[i], &s1[i], &c1[i]);
    if (same_bits(al[i], ah[i])) { s2[i] = s1[i]; c2[i] = c1[i]; } else sin_cos(ah[i], &s2[i], &c2[i]);
  }
#endif
  trig_bounds(L, al, ah, s1, s2, 1, sl, sh);
  trig_bounds(L, al, ah, c1, c2, 0, cl, ch);
}
static void v_scale(double c, RP al, RP ah, WP rl, WP rh) {
  for (int i = 0; i < L; ++i) iv_scale(c, al[i], ah[i], &rl[i], &rh[i]); }
static void v_cmul(double cl, double ch, RP al, RP ah, WP rl, WP rh) {
  for (int i = 0; i < L; ++i) iv_mul(cl, ch, al[i], ah[i], &rl[i], &rh[i]); }
static void v_shift(double cl, double ch, RP al, RP ah, WP rl, WP rh) {
  for (int i = 0; i < L; ++i) { rl[i] = dn(cl + al[i]); rh[i] = up(ch + ah[i]); } }
static void v_const(double cl, double ch, WP rl, WP rh) { for (int i = 0; i < L; ++i) { rl[i] = cl; rh[i] = ch; } }
static void v_fpow(RP al, RP ah, double q, WP rl, WP rh) {
  for (int i = 0; i < L; ++i) iv_fpow(al[i], ah[i], q, &rl[i], &rh[i]); }
static void v_hull(RP al, RP ah, RP bl, RP bh, WP rl, WP rh) {
  for (int i = 0; i < L; ++i) { rl[i] = mn(al[i], bl[i]); rh[i] = mx(ah[i], bh[i]); } }
static void v_atan2(RP yl, RP yh, RP xl, RP xh, WP rl, WP rh, int* cut) {
#if MVEC
  /* the two corners of every lane at once; a box on the cut (rare) as iv_atan2 */
  double y0[L], x0[L], y1[L], x1[L], a0[L], a1[L];
  int on[L];
  for (int i = 0; i < L; ++i) {
    on[i] = (xl[i] <= 0) & (yl[i] <= 0) & (yh[i] >= 0);
    atan2_corners(yl[i], yh[i], xl[i], xh[i], &y0[i], &x0[i], &y1[i], &x1[i]);
  }
  mv_atan2(y0, x0, a0); mv_atan2(y1, x1, a1);
  for (int i = 0; i < L; ++i) {
    int nan = isnan2(yl[i], yh[i]) | isnan2(xl[i], xh[i]);
    rl[i] = nan ? NAN : wlo(a0[i]); rh[i] = nan ? NAN : whi(a1[i]);
    cut[i] |= nan;
  }
  for (int i = 0; i < L; ++i) if (on[i]) iv_atan2(yl[i], yh[i], xl[i], xh[i], &rl[i], &rh[i], &cut[i]);
#else
  for (int i = 0; i < L; ++i) iv_atan2(yl[i], yh[i], xl[i], xh[i], &rl[i], &rh[i], &cut[i]);
#endif
}
/* out-of-line scalar operations for the tables' fallback programs (rarely run: kept small) */
#define NOINL static __attribute__((noinline))
#define S2(name) NOINL void f_##name(double al, double ah, double bl, double bh, double* rl, double* rh) { \
  iv_##name(al, ah, bl, bh, rl, rh); }
#define S1(name) NOINL void f_##name(double al, double ah, double* rl, double* rh) { iv_##name(al, ah, rl, rh); }
S2(add) S2(sub) S2(mul) S2(div)
S1(neg) S1(sqr) S1(recip) S1(sqrt) S1(exp) S1(log) S1(tanh) S1(erf) S1(abs) S1(sin) S1(cos)
NOINL void f_scale(double c, double al, double ah, double* rl, double* rh) { iv_scale(c, al, ah, rl, rh); }
NOINL void f_fpow(double al, double ah, double q, double* rl, double* rh) { iv_fpow(al, ah, q, rl, rh); }
NOINL void f_atan2(double yl, double yh, double xl, double xh, double* rl, double* rh, int* cut) {
  iv_atan2(yl, yh, xl, xh, rl, rh, cut); }
typedef void (*fallback_t)(double, double, const double*, double*, double*);
/* tab_lookup over the lanes: the index arithmetic and the mean-value refinement in vectorised loops,
   the table's loads lane by lane, then the natural extension where an argument lies outside */
static void v_table(const tab_t* t, fallback_t fb, const double* p, RP al, RP ah, WP rl, WP rh) {
  const double e0 = t->e0, eN = t->eN, h = t->h, top = (double)(t->n - 1);
  const int64_t n = t->n;
  double x0[L], x1[L], dl[L], dh[L], c[L], fl[L], fh[L];
  int64_t i0[L], i1[L];
  int inside[L];
  for (int i = 0; i < L; ++i) {
    int in = (al[i] >= e0) & (ah[i] <= eN);
    x0[i] = in ? al[i] : e0; x1[i] = in ? ah[i] : e0;
    /* the floors are whole numbers in [0, n] (x0, x1 lie in [e0, eN]): clipped as doubles, exactly */
    double f0 = floor((x0[i] - e0) / h) - 1.0, f1 = floor((x1[i] - e0) / h) + 1.0;
    i0[i] = (int64_t)(f0 > top ? top : (f0 >= 0.0 ? f0 : 0.0));
    i1[i] = (int64_t)(f1 > top ? top : (f1 >= 0.0 ? f1 : 0.0));
    inside[i] = in;
  }
  for (int i = 0; i < L; ++i) {
    int k = 63 - __builtin_clzll((unsigned long long)(i1[i] - i0[i] + 1));
    int64_t j = i1[i] - ((int64_t)1 << k) + 1, o = (int64_t)k * n + i0[i], oj = (int64_t)k * n + j;
    rl[i] = mn(t->mlo[o], t->mlo[oj]); rh[i] = mx(t->mhi[o], t->mhi[oj]);
    if (t->mv) {
      int64_t m = (i0[i] + i1[i]) / 2;
      dl[i] = mn(t->dmlo[o], t->dmlo[oj]); dh[i] = mx(t->dmhi[o], t->dmhi[oj]);
      c[i] = t->cm[m]; fl[i] = t->fcl[m]; fh[i] = t->fch[m];
    }
  }
  if (t->mv)   /* mean-value refinement: g(c) + g'(pieces) (x - c) (bvtheory.proofs._numpy_intervals.Table) */
    for (int i = 0; i < L; ++i) {
      double pl, ph;
      iv_mul(dl[i], dh[i], dn(x0[i] - c[i]), up(x1[i] - c[i]), &pl, &ph);
      double mvl = dn(fl[i] + pl), mvh = up(fh[i] + ph);
      int keep = isnan2(rl[i], rh[i]);   /* np.fmax: a NaN bound of the refinement is ignored */
      rl[i] = ((!keep) & (mvl > rl[i])) ? mvl : rl[i]; rh[i] = ((!keep) & (mvh < rh[i])) ? mvh : rh[i];
    }
  for (int i = 0; i < L; ++i) if (!inside[i]) fb(al[i], ah[i], p, &rl[i], &rh[i]);
}
"""


# ------------------------------------------------------------------------ tape -> C


def _scalar_program_c(prog: iv.Program, input_src: Sequence[tuple[str, str]], signature: str,
                      write_outputs: Any) -> str:
    """C for one interval program on single intervals (a table's fallback): ``signature``, every
    tape instruction as a statement on the locals ``l[slot]``, ``h[slot]``, then
    ``write_outputs(output_slots)``. ``input_src[i]``: the C expressions (lo, hi) of input slot i."""
    n_in = len(prog.inputs)
    nslots = n_in + len(prog.tape)
    lines = [signature + " {", f"  double l[{nslots}], h[{nslots}]; int cut = 0; (void)cut;"]
    for i in range(n_in):
        lines.append(f"  l[{i}] = {input_src[i][0]}; h[{i}] = {input_src[i][1]};")
    for t, op in enumerate(prog.tape):
        s = n_in + t
        kind = op[0]
        out = f"&l[{s}], &h[{s}]"

        def a(slot: int) -> str:
            return f"l[{slot}], h[{slot}]"

        if kind in ("add", "div"):
            st = f"f_{kind}({a(op[1])}, {a(op[2])}, {out});"
        elif kind == "mul":
            st = f"f_sqr({a(op[1])}, {out});" if op[1] == op[2] else f"f_mul({a(op[1])}, {a(op[2])}, {out});"
        elif kind == "scale":
            c_lo, c_hi, x = op[1], op[2], op[3]
            st = (f"f_scale({_hex(c_lo)}, {a(x)}, {out});" if c_lo == c_hi
                  else f"f_mul({_hex(c_lo)}, {_hex(c_hi)}, {a(x)}, {out});")
        elif kind == "shift":
            st = f"l[{s}] = dn({_hex(op[1])} + l[{op[3]}]); h[{s}] = up({_hex(op[2])} + h[{op[3]}]);"
        elif kind == "const":
            st = f"l[{s}] = {_hex(op[1])}; h[{s}] = {_hex(op[2])};"
        elif kind == "ipow":
            st = _ipow_c(int(op[1]), a(op[2]), f"l[{s}], h[{s}]", vector=False)
        elif kind == "fpow":
            st = f"f_fpow({a(op[2])}, {_hex(op[1])}, {out});"
        elif kind == "hull":
            st = f"l[{s}] = mn(l[{op[1]}], l[{op[2]}]); h[{s}] = mx(h[{op[1]}], h[{op[2]}]);"
        elif kind == "atan2":
            st = f"f_atan2({a(op[1])}, {a(op[2])}, {out}, &cut);"
        elif kind in _UNARY_OPS:
            st = f"f_{kind}({a(op[1])}, {out});"
        else:  # pragma: no cover - a table's own program has no tables
            raise ValueError(f"the C engine cannot translate the interval instruction {kind!r} here")
        lines.append("  " + st)
    lines.append(write_outputs(prog.outputs))
    lines.append("}")
    return "\n".join(lines)


_UNARY_OPS = ("neg", "exp", "log", "sin", "cos", "tanh", "erf", "abs", "sqrt", "recip")



class _Networks:
    """The C functions of the network instructions of a map's programs: one enclosure function per
    network (:mod:`bvtheory.proofs._cnetwork`) and one mean-value function per ``mv``
    sub-program, each written once; ``parts`` holds their source in the order written."""

    def __init__(self) -> None:
        self.parts: list[str] = []
        self._tags: dict[tuple, str] = {}
        self._data: dict[int, str] = {}
        self._consts: dict[int, str] = {}     # the diagonal functions' constants
        self._written: set[int] = set()          # networks whose other constants are written
        self._mv: dict[int, str] = {}
        self._keep: list[Any] = []

    def network(self, prog: Any, order: int, needed: int, value: bool = True, left: bool = True) -> str:
        """The name of the enclosure function of the network program ``prog`` of derivative order
        ``order`` whose readers need derivatives up to ``needed`` (and the value, with ``value``;
        derivatives in s_l, with ``left``)."""
        needed = min(max(int(needed), order - 1), order)   # (the orders network_source tells apart)
        value = value or order != 1                        # (only order 1 skips anything without it)
        right = not value and not left                     # (then only d_r v is read)
        key = (id(prog), order, needed) + (() if value else ("no value",)) + (("right",) if right else ())
        if key not in self._tags:
            tag = f"n{len(self._tags)}"
            data = self._data.get(id(prog))   # the network's weights once, whatever the orders
            self.parts.append(_cnetwork.network_source(prog, tag, order, needed, data,
                                                       id(prog) not in self._written, value, right))
            self._tags[key] = tag
            self._data.setdefault(id(prog), tag)
            self._written.add(id(prog))
            self._keep.append(prog)
        return f"net_{self._tags[key]}"

    def pair(self, prog: Any, order: int, needed: int, diagonal: tuple[int, int] | None = None) -> str:
        """The name of ``net_<tag>_pair`` (:func:`bvtheory.proofs._cnetwork.pair_source`) beside the
        order-2 enclosure function of :meth:`network`; with ``diagonal`` (the order and needed
        order of a :meth:`diagonal` function of ``prog``), of the pair that also encloses the
        outputs at equal readings over its first reading, kept with that function's lane batches."""
        name = self.network(prog, order, needed)
        dname = None if diagonal is None else self.diagonal(prog, *diagonal)
        key = ("pair", name, dname)
        if key not in self._tags:
            low = min(max(int(needed), order - 1), order)
            if diagonal is None or dname is None:
                self.parts.append(_cnetwork.pair_source(name[4:], low))
                self._tags[key] = f"{name}_pair"
            else:
                dn = min(max(int(diagonal[1]), diagonal[0] - 1), diagonal[0])   # (as :meth:`diagonal`)
                self.parts.append(_cnetwork.pair_source(name[4:], low, prog, dname[4:], self._data.get(id(prog)),
                                                        shared=dn == diagonal[0] - 1))
                self._tags[key] = f"{name}_{dname[4:]}_pair"
        return self._tags[key]

    def diagonal(self, prog: Any, order: int, needed: int) -> str:
        """The name of the enclosure function of the network program ``prog``'s outputs at equal
        readings (:func:`bvtheory.proofs._cnetwork.diagonal_source`)."""
        needed = min(max(int(needed), order - 1), order)
        key = (id(prog), "diagonal", order, needed)
        if key not in self._tags:
            tag = f"d{len(self._tags)}"
            self.parts.append(_cnetwork.diagonal_source(prog, tag, order, needed, self._data.get(id(prog)),
                                                        self._consts.get(id(prog))))
            self._tags[key] = tag
            self._data.setdefault(id(prog), tag)
            self._consts.setdefault(id(prog), tag)
            self._keep.append(prog)
        return f"net_{self._tags[key]}"

    def mean_value(self, sub: iv.Program, order_of: Any) -> str:
        """The name of the lane function (xl, xh, rl, rh) of g over x met with the mean-value form
        g(c) + g'(x) (x - c) (:func:`bvtheory.proofs._numpy_intervals._mean_value`), ``sub``
        evaluating (g, g') on its one input."""
        if id(sub) not in self._mv:
            name = f"mv{len(self._mv)}"
            sig = f"static void {name}_g(const double* xl, const double* xh, double ol[2][L], double oh[2][L])"

            def outs(slots: Sequence[int]) -> str:
                return "\n".join(f"  for (int i = 0; i < L; ++i) {{ ol[{j}][i] = l[{o}][i]; oh[{j}][i] = h[{o}][i]; }}"
                                 for j, o in enumerate(slots))

            body = _lane_program_c(sub, [("xl[i]", "xh[i]")], {}, {}, sig, outs, self, order_of)
            # g alone where every lane is narrow (g' is not read there): its networks' value only
            sig_v = sig.replace(f"{name}_g(", f"{name}_v(")
            body_v = _lane_program_c(sub, [("xl[i]", "xh[i]")], {}, {}, sig_v, outs, self, order_of,
                                     value_only=True)
            self.parts.append(body + "\n" + body_v + f"""
static __attribute__((noinline)) void {name}(RP xl, RP xh, WP rl, WP rh) {{
  double gl[2][L], gh[2][L], c[L], cl[2][L], ch[2][L];
  int narrow[L], all_narrow = 1;
  for (int i = 0; i < L; ++i) {{
    c[i] = 0.5 * (xl[i] + xh[i]); if (!isfinite(c[i])) c[i] = 0.0;
    narrow[i] = xh[i] - xl[i] <= NARROW * (1.0 + fabs(c[i]));   /* (the form gains nothing) */
    all_narrow &= narrow[i];
  }}
  if (all_narrow) {name}_v(xl, xh, gl, gh);
  else {name}_g(xl, xh, gl, gh);
  for (int i = 0; i < L; ++i) {{ rl[i] = gl[0][i]; rh[i] = gh[0][i]; }}
  if (all_narrow) return;
  {name}_g(c, c, cl, ch);
  for (int i = 0; i < L; ++i) {{
    if (narrow[i]) continue;
    double pl, ph; iv_mul(gl[1][i], gh[1][i], dn(xl[i] - c[i]), up(xh[i] - c[i]), &pl, &ph);
    rl[i] = fmx(gl[0][i], dn(cl[0][i] + pl)); rh[i] = fmn(gh[0][i], up(ch[0][i] + ph));
  }}
}}""")
            self._mv[id(sub)] = name
            self._keep.append(sub)
        return self._mv[id(sub)]


#: The operand positions of each tape instruction kind (the others are constants); None: an
#: instruction :func:`_duplicates` leaves alone (so does any kind not listed here that is not a
#: function of one slot, ``iv._FUNCS``).
_OPERANDS: dict[str, tuple[int, ...] | None] = {
    "add": (1, 2), "mul": (1, 2), "div": (1, 2), "hull": (1, 2), "atan2": (1, 2), "scale": (3,),
    "shift": (3,), "ipow": (2,), "fpow": (2,), "table": (2,), "const": (), "net": None, "dnet": None,
    "mv": None}


def _duplicates(prog: iv.Program) -> list[int]:
    """For every slot of ``prog``, the first slot holding the same value: an instruction equal to
    an earlier one (the same kind and constants on the same slots, after replacing each operand by
    its first equal) computes the same bits, so it is evaluated once. (The tape holds one
    instruction per distinct sympy sub-expression, but equal operations reached through different
    expression trees, e.g. a product a b inside a b c and a b d, recur: 58 of the 379 instructions
    of the linear connection's image and Jacobian.) A product of one slot with itself is squared
    in both engines, so whether the original operands were one slot is part of the key."""
    n_in = len(prog.inputs)
    first = list(range(n_in + len(prog.tape)))
    seen: dict[tuple, int] = {}
    for t, op in enumerate(prog.tape):
        pos = _OPERANDS.get(op[0], (1,) if op[0] in iv._FUNCS else None)
        if pos is None:
            continue
        rest = tuple(float(x).hex() if isinstance(x, float) else (id(x) if isinstance(x, type) or callable(x) else x)
                     for i, x in enumerate(op) if i > 0 and i not in pos)   # (-0.0 is not 0.0 here)
        key = (op[0], tuple(first[op[i]] for i in pos), rest, op[0] == "mul" and op[1] == op[2])
        if key in seen:
            first[n_in + t] = seen[key]
        else:
            seen[key] = n_in + t
    return first


def _lane_program_c(prog: iv.Program, input_src: Sequence[tuple[str, str]], tables: dict[int, int],
                    fallbacks: dict[int, str], signature: str, write_outputs: Any,
                    networks: _Networks | None = None, order_of: Any = _cnetwork.order,
                    value_only: bool = False) -> str:
    """C for one interval program on :data:`LANES` boxes at once: ``signature``, then every tape
    instruction as one call of a lane operation (:data:`VECTOR_OPS`) on the arrays ``l[slot]``,
    ``h[slot]`` (one value per lane), then ``write_outputs(output_slots)``. ``input_src[i]``: the C
    expressions (lo, hi) of input slot i in lane ``i``. A network's instructions call the
    functions ``networks`` writes: one enclosure per network and pair of reading slots (as the
    NumPy engine's cache), of the derivative order ``order_of(needed)`` (``needed``: the highest
    its instructions read; 0 with ``value_only``: its narrow boxes' derivatives are then NaN), its
    slots copied out by each instruction."""
    n_in = len(prog.inputs)
    nslots = n_in + len(prog.tape)
    lines = [signature + " {", f"  double l[{nslots}][L], h[{nslots}][L];"]
    net_calls: dict[tuple, int] = {}
    need: dict[tuple, int] = {}   # the derivative order each enclosure's instructions read
    values: set[tuple] = set()    # the enclosures whose value an instruction reads
    lefts: set[tuple] = set()     # the enclosures of which an instruction reads a derivative in s_l
    for op in prog.tape:
        if op[0] == "net":
            k = (id(op[1]), op[5], op[6])
            need[k] = 0 if value_only else max(need.get(k, 0), op[3] + op[4])
            if value_only or op[3] + op[4] == 0:
                values.add(k)
            if value_only or op[3] > 0:
                lefts.add(k)
        elif op[0] == "dnet":
            k = (id(op[1]), "diagonal", op[4])
            need[k] = 0 if value_only else max(need.get(k, 0), op[3])
    # an order-2 enclosure over (s_l, s_r) whose program also encloses the network over (s_l,
    # hull(s_r, s_l)), a box that contains it: both by one order-2 pass over the containing box
    # (_cnetwork.pair_source), written where the first of them is read
    # (smooth networks only: at a relu's or a clip's kink the Hessian is unbounded, and the
    # containing box's gradient would be all that is left)
    hulls = {(op[1], op[2]): n_in + t for t, op in enumerate(prog.tape) if op[0] == "hull"}
    containing: dict[tuple, tuple[int, tuple, tuple[int, int] | None]] = {}
    for op in prog.tape:
        if op[0] != "net" or value_only or not _cnetwork.smooth(op[1]):
            continue
        k = (id(op[1]), op[5], op[6])
        for hk in ((op[6], op[5]), (op[5], op[6])):
            sup = (id(op[1]), op[5], hulls.get(hk, -1))
            if sup in need and order_of(need[k]) == 2 and order_of(need[sup]) == 2 and k not in containing:
                containing[k] = (sup[2], hk, _pair_diagonal(prog, op[1], op[5], need, order_of)
                                 if iv.DIAGONAL_IN_PAIR and need[sup] >= 2 else None)
    for i in range(n_in):
        lo_src, hi_src = input_src[i]
        lines.append(f"  for (int i = 0; i < L; ++i) {{ l[{i}][i] = {lo_src}; h[{i}][i] = {hi_src}; }}")
    same = _duplicates(prog)
    # sin and cos of one slot: both at the first of the two (every slot is declared above)
    first: dict[tuple[str, int], int] = {}
    pair: dict[int, int] = {}
    for t, op in enumerate(prog.tape):
        if op[0] in ("sin", "cos") and same[n_in + t] == n_in + t:
            other = first.get(("cos" if op[0] == "sin" else "sin", same[op[1]]))
            if other is not None and other not in pair:
                pair[other] = t
                pair[t] = -1
            first.setdefault((op[0], same[op[1]]), t)
    for t, op in enumerate(prog.tape):
        s = n_in + t
        kind = op[0]
        out = f"l[{s}], h[{s}]"

        def a(slot: int) -> str:
            return f"l[{same[slot]}], h[{same[slot]}]"

        if same[s] != s:   # an earlier instruction computed it
            continue
        if t in pair:
            if pair[t] < 0:
                continue
            o = f"l[{n_in + pair[t]}], h[{n_in + pair[t]}]"
            sin_out, cos_out = (out, o) if kind == "sin" else (o, out)
            lines.append(f"  v_sincos({a(op[1])}, {sin_out}, {cos_out});")
            continue
        if kind in ("add", "div"):
            st = f"v_{kind}({a(op[1])}, {a(op[2])}, {out});"
        elif kind == "mul":
            st = f"v_sqr({a(op[1])}, {out});" if op[1] == op[2] else f"v_mul({a(op[1])}, {a(op[2])}, {out});"
        elif kind == "scale":
            c_lo, c_hi, x = op[1], op[2], op[3]
            st = (f"v_scale({_hex(c_lo)}, {a(x)}, {out});" if c_lo == c_hi
                  else f"v_cmul({_hex(c_lo)}, {_hex(c_hi)}, {a(x)}, {out});")
        elif kind == "shift":
            st = f"v_shift({_hex(op[1])}, {_hex(op[2])}, {a(op[3])}, {out});"
        elif kind == "const":
            st = f"v_const({_hex(op[1])}, {_hex(op[2])}, {out});"
        elif kind == "ipow":
            st = _ipow_c(int(op[1]), a(op[2]), out, vector=True)
        elif kind == "fpow":
            st = f"v_fpow({a(op[2])}, {_hex(op[1])}, {out});"
        elif kind == "hull":
            st = f"v_hull({a(op[1])}, {a(op[2])}, {out});"
        elif kind == "atan2":
            st = f"v_atan2({a(op[1])}, {a(op[2])}, {out}, cut);"
        elif kind == "table":
            st = f"v_table(&tabs[{tables[t]}], {fallbacks[t]}, p, {a(op[2])}, {out});"
        elif kind == "net" and networks is not None:
            _, nprog, i_out, da, db, sl, sr = op
            key = (id(nprog), sl, sr)
            st = ""
            pk = (id(nprog), sl, containing[key][0]) if key in containing else None
            if key not in net_calls and pk is not None and pk not in net_calls:
                ha, hb = containing[key][1]
                j = net_calls[key] = len(net_calls)
                js = net_calls[pk] = len(net_calls)
                st = (f"double NL{j}[{_cnetwork.N_OUT}][L], NH{j}[{_cnetwork.N_OUT}][L], NL{js}[{_cnetwork.N_OUT}][L], "
                      f"NH{js}[{_cnetwork.N_OUT}][L]; {{ double HL[L], HH[L]; v_hull({a(ha)}, {a(hb)}, HL, HH); "
                      f"{networks.pair(nprog, order_of(need[pk]), need[pk], containing[key][2])}"
                      f"({a(sl)}, {a(sr)}, HL, HH, "
                      f"NL{j}, NH{j}, NL{js}, NH{js}); }} ")
            elif key not in net_calls:
                j = net_calls[key] = len(net_calls)
                fn = networks.network(nprog, order_of(need[key]), need[key], key in values, key in lefts)
                st = (f"double NL{j}[{_cnetwork.N_OUT}][L], NH{j}[{_cnetwork.N_OUT}][L]; "
                      f"{fn}({a(sl)}, {a(sr)}, NL{j}, NH{j}); ")
            j, q = net_calls[key], _cnetwork.slot(da, db, i_out)
            st += f"for (int i = 0; i < L; ++i) {{ l[{s}][i] = NL{j}[{q}][i]; h[{s}][i] = NH{j}[{q}][i]; }}"
        elif kind == "dnet" and networks is not None:
            _, nprog, i_out, dk, sx = op
            key = (id(nprog), "diagonal", sx)
            st = ""
            if key not in net_calls:
                j = net_calls[key] = len(net_calls)
                st = (f"double NL{j}[{_cnetwork.N_OUT_DIAG}][L], NH{j}[{_cnetwork.N_OUT_DIAG}][L]; "
                      f"{networks.diagonal(nprog, order_of(need[key]), need[key])}({a(sx)}, NL{j}, NH{j}); ")
            j, q = net_calls[key], _cnetwork.diagonal_slot(dk, i_out)
            st += f"for (int i = 0; i < L; ++i) {{ l[{s}][i] = NL{j}[{q}][i]; h[{s}][i] = NH{j}[{q}][i]; }}"
        elif kind == "mv" and networks is not None:
            st = f"{networks.mean_value(op[1], order_of)}({a(op[2])}, {out});"
        elif kind in _UNARY_OPS:
            st = f"v_{kind}({a(op[1])}, {out});"
        else:  # pragma: no cover - every op of _ivnp.Program is translated above
            raise ValueError(f"the C engine cannot translate the interval instruction {kind!r}")
        lines.append("  " + st)
    lines.append(write_outputs([same[o] for o in prog.outputs]))
    lines.append("}")
    return "\n".join(lines)


def _pair_diagonal(prog: iv.Program, nprog: Any, s: int, need: dict, order_of: Any) -> tuple[int, int] | None:
    """The (order, needed) of the one :meth:`_Networks.diagonal` function of the network ``nprog``
    that every reader of its outputs at equal readings over slot ``s`` of ``prog`` calls (the
    ``dnet`` instructions on it and those of the ``mv`` sub-programs on it, as their lane programs
    choose it), where that is of order 2 (None: no such readers, or more than one function)."""
    def norm(needed: int) -> tuple[int, int]:
        o = order_of(needed)
        return o, min(max(int(needed), o - 1), o)

    found: set[tuple[int, int]] = set()
    key = (id(nprog), "diagonal", s)
    if key in need:
        found.add(norm(need[key]))
    for op in prog.tape:
        if op[0] == "mv" and op[2] == s:
            reads = [d[3] for d in op[1].tape if d[0] == "dnet" and d[1] is nprog]
            if reads:   # (the sub-program's value-only variant reads order 0: the same function)
                found |= {norm(max(reads)), norm(0)}
    return found.pop() if len(found) == 1 and next(iter(found))[0] == 2 else None


def _ipow_c(n: int, arg: str, out: str, vector: bool) -> str:
    """C statements for a**n as :func:`bvtheory.proofs._numpy_intervals.ipow` computes it (the same recursion,
    unrolled: repeated squaring, a reciprocal for n < 0); ``arg`` and ``out`` are "lo, hi" pairs
    (arrays of L lanes with ``vector``, else scalars)."""
    lines: list[str] = []
    count = [0]
    f = "v_" if vector else "f_"
    ref = "" if vector else "&"

    def rec(m: int) -> str:  # returns the C pair "lo, hi" of a**m
        if m == 1:
            return arg
        t = count[0]
        count[0] += 1
        lines.append(f"double tl{t}[L], th{t}[L];" if vector else f"double tl{t}, th{t};")
        dest = f"{ref}tl{t}, {ref}th{t}"
        if m == 0:
            lines.append(f"{f}const(1.0, 1.0, {dest});" if vector else f"tl{t} = 1.0; th{t} = 1.0;")
        elif m < 0:
            lines.append(f"{f}recip({rec(-m)}, {dest});")
        elif m % 2 == 0:
            lines.append(f"{f}sqr({rec(m // 2)}, {dest});")
        else:
            lines.append(f"{f}mul({arg}, {rec(m - 1)}, {dest});")
        return f"tl{t}, th{t}"

    res = rec(n)
    olo, ohi = out.split(", ")
    rlo, rhi = res.split(", ")
    if vector:
        copy = f"for (int i = 0; i < L; ++i) {{ {olo}[i] = {rlo}[i]; {ohi}[i] = {rhi}[i]; }}"
    else:
        copy = f"{olo} = {rlo}; {ohi} = {rhi};"
    return "{ " + " ".join(lines) + f" {copy} }}"


def _fallback_program(cls: Any) -> tuple[iv.Program, tuple]:
    """The program a :class:`bvtheory.proofs._numpy_intervals.Table` evaluates outside its range: g^(k)(h) on the
    inputs (h, *parameters) (the table's own, :func:`bvtheory.proofs._numpy_intervals.table_program`)."""
    var = cls.g.variables[0]
    syms = tuple(sorted(cls.g.expr.free_symbols - {var}, key=str))
    return iv.table_program(cls, syms), syms


def _programs(imap: Any) -> list[tuple[iv.Program, str]]:
    """An interval map's programs and their C names: ``prog_f`` (image), ``prog_fj`` (image and
    Jacobian) and, where the map has it, ``prog_c`` (the frame's centres' image by the plain form
    alone, :meth:`bvtheory.proofs._interval_map.IntervalMap.centre_image`)."""
    progs = [(imap.prog_f, "prog_f"), (imap.prog_fj, "prog_fj")]
    prog_c = getattr(imap, "prog_c", None)
    return progs + ([(prog_c, "prog_c")] if prog_c is not None else [])


def _map_sources(imap: Any) -> tuple[str, list[tuple]]:
    """C functions ``prog_f`` (image), ``prog_fj`` (image and Jacobian) and ``prog_c`` (see
    :func:`_programs`) of an interval map, on :data:`LANES` boxes at once, and the table
    instructions they read (program, tape index, op) in the order of ``tabs``."""
    dim = imap.dim
    parts: list[str] = []
    networks = _Networks()
    table_ops: list[tuple] = []
    made: dict[tuple, str] = {}
    for prog, name in _programs(imap):
        n_out = len(prog.outputs)
        tables: dict[int, int] = {}
        fallbacks: dict[int, str] = {}
        for t, op in enumerate(prog.tape):
            if op[0] != "table":
                continue
            tables[t] = len(table_ops)
            table_ops.append((prog, t, op))
            key = (op[1], tuple(op[3]))
            if key not in made:  # one fallback per function and parameter slots
                fb_prog, syms = _fallback_program(op[1])
                fb_name = f"fallback{len(made)}"
                # the fallback's inputs: the argument interval, then the main program's parameter slots
                srcs = [("al", "ah")] + [(f"p[{ps - dim}]", f"p[{ps - dim}]") for ps in op[3]]
                sig = f"static void {fb_name}(double al, double ah, const double* p, double* ol, double* oh)"
                parts.append(_scalar_program_c(fb_prog, srcs, sig, lambda o: f"  *ol = l[{o[0]}]; *oh = h[{o[0]}];"))
                made[key] = fb_name
            fallbacks[t] = made[key]
        srcs = [(f"xl[{i}][i]", f"xh[{i}][i]") for i in range(dim)]
        srcs += [(f"p[{i}]", f"p[{i}]") for i in range(len(prog.inputs) - dim)]
        # a sequence of calls: -O1 compiles it much faster than -O2, and runs it as fast
        sig = (f"__attribute__((optimize(\"O1\"))) static void {name}(const double xl[D][L], const double xh[D][L], "
               "const double* p, "
               f"const tab_t* tabs, double ol[{n_out}][L], double oh[{n_out}][L], int* cut)")
        def outs(slots: Sequence[int]) -> str:
            return "\n".join(f"  for (int i = 0; i < L; ++i) {{ ol[{j}][i] = l[{o}][i]; oh[{j}][i] = h[{o}][i]; }}"
                             for j, o in enumerate(slots))

        parts.append(_lane_program_c(prog, srcs, tables, fallbacks, sig, outs, networks,
                                     _cnetwork.jacobian_order if name == "prog_fj" else _cnetwork.order))
    head = [_cnetwork.RUNTIME, *networks.parts] if networks.parts else []
    return "\n\n".join(head + parts), table_ops


PUSH = r"""
/* ------------------------------------------------------------------ the push loop (see _lohner.py) */
#define NOUT_F (NF * D)
#define W_FJ (D + D * D)
#define NOUT_FJ (NF * W_FJ)

/* the forms' enclosures intersected (np.fmax / np.fmin of IntervalMap._meet) */
static void image(const double xl[D][L], const double xh[D][L], const double* p, const tab_t* tabs,
                  double ol[D][L], double oh[D][L], int* cut) {
  double al[NOUT_F][L], ah[NOUT_F][L];
  prog_f(xl, xh, p, tabs, al, ah, cut);
  for (int j = 0; j < D; ++j)
    for (int i = 0; i < L; ++i) {
      double lo = al[j][i], hi = ah[j][i];
      for (int f = 1; f < NF; ++f) { lo = fmx(lo, al[f * D + j][i]); hi = fmn(hi, ah[f * D + j][i]); }
      ol[j][i] = lo; oh[j][i] = hi;
    }
}

/* the frame's centres: by the plain form alone where prog_c is written (IntervalMap.centre_image) */
static void centre_image(const double xl[D][L], const double xh[D][L], const double* p, const tab_t* tabs,
                         double ol[D][L], double oh[D][L], int* cut) {
#if PLAIN_CENTRE
  prog_c(xl, xh, p, tabs, ol, oh, cut);
#else
  image(xl, xh, p, tabs, ol, oh, cut);
#endif
}

static void image_jac(const double xl[D][L], const double xh[D][L], const double* p, const tab_t* tabs,
                      double ol[W_FJ][L], double oh[W_FJ][L], int* cut) {
  double al[NOUT_FJ][L], ah[NOUT_FJ][L];
  prog_fj(xl, xh, p, tabs, al, ah, cut);
  for (int j = 0; j < W_FJ; ++j)
    for (int i = 0; i < L; ++i) {
      double lo = al[j][i], hi = ah[j][i];
      for (int f = 1; f < NF; ++f) { lo = fmx(lo, al[f * W_FJ + j][i]); hi = fmn(hi, ah[f * W_FJ + j][i]); }
      ol[j][i] = lo; oh[j][i] = hi;
    }
}

/* C = A B, A (na x nb), B (nb x nc) interval matrices, row-major; the sum in k order */
static void imatmul(int na, int nb, int nc, const double* Al, const double* Ah, const double* Bl,
                    const double* Bh, double* Cl, double* Ch) {
  for (int i = 0; i < na; ++i)
    for (int j = 0; j < nc; ++j) {
      double sl, sh, tl, th;
      iv_mul(Al[i * nb], Ah[i * nb], Bl[j], Bh[j], &sl, &sh);
      for (int k = 1; k < nb; ++k) {
        iv_mul(Al[i * nb + k], Ah[i * nb + k], Bl[k * nc + j], Bh[k * nc + j], &tl, &th);
        iv_add(sl, sh, tl, th, &sl, &sh);
      }
      Cl[i * nc + j] = sl; Ch[i * nc + j] = sh;
    }
}

/* the target: kind 0 none; 1 the norm box {|T_inv (z - z*)|_inf <= rho}: data z* (D), T_inv (D x D),
   rho; 2 the ellipse {|L (z - z*)|_2^2 <= s2}: z* (D), L (D x D), s2. The angle (last coordinate)
   is first shifted by the multiple of 2 pi that brings its centre nearest z*'s (an interval 2 pi):
   the target may straddle the angle's seam +-pi. */
static int target_contains(int kind, const double* td, const double* lo, const double* hi) {
  if (kind == 0) return 0;
  double l[D], h[D];
  for (int i = 0; i < D; ++i) { l[i] = lo[i]; h[i] = hi[i]; }
  {
    double mid = 0.5 * (l[D - 1] + h[D - 1]) - td[D - 1];
    if (mid != mid) mid = 0.0;
    else if (mid == INFINITY) mid = 1.7976931348623157e308;
    else if (mid == -INFINITY) mid = -1.7976931348623157e308;
    double m = nearbyint(mid / TWO_PI_LO);
    double s_lo = (m >= 0) ? m * TWO_PI_LO : m * TWO_PI_HI, s_hi = (m >= 0) ? m * TWO_PI_HI : m * TWO_PI_LO;
    if (m != 0) { l[D - 1] = dn(l[D - 1] - up(s_hi)); h[D - 1] = up(h[D - 1] - dn(s_lo)); }
  }
  double dl[D], dh[D], wl[D], wh[D];
  for (int i = 0; i < D; ++i) { dl[i] = dn(l[i] - td[i]); dh[i] = up(h[i] - td[i]); }
  imatmul(D, D, 1, td + D, td + D, dl, dh, wl, wh);
  double r = td[D + D * D];
  if (kind == 1) {
    for (int i = 0; i < D; ++i) if (!(wl[i] >= -r && wh[i] <= r)) return 0;
    return 1;
  }
  double s = 0.0;
  for (int i = 0; i < D; ++i) { double a = fabs(wl[i]), b = fabs(wh[i]); double m = mx(a, b); s = up(s + up(m * m)); }
  return s <= r;
}

typedef struct {
  int64_t n, k_max, region, target, record, n_params;
  double max_growth, pad;
  double region_data[4];
  const int32_t* k_exact;  /* push cell i exactly k_exact[i] steps (a recorded re-push), or NULL */
  const uint8_t* lmap;  /* LabelMap of _lohner.py, or NULL */
  int64_t lmap_nr, lmap_na;
  double lmap_geo[4];   /* r0, hr, a0, ha */
} settings_t;

/* the common value of the LabelMap cells a box meets (0: none, mixed, or too many) */
static int lmap_lookup(const settings_t* st, const double* lo, const double* hi) {
  if (!st->lmap) return 0;
  const double eps = 1e-7, *g = st->lmap_geo;
  double i0 = floor((lo[0] - g[0]) / g[1] - eps), i1 = floor((hi[0] - g[0]) / g[1] + eps);
  double j0 = floor((lo[D - 1] - g[2]) / g[3] - eps), j1 = floor((hi[D - 1] - g[2]) / g[3] + eps);
  if (!(isfinite(i0) && isfinite(i1) && isfinite(j0) && isfinite(j1))) return 0;
  if (i0 < 0 || i1 >= (double)st->lmap_nr) return 0;
  double nj = j1 - j0 + 1 < (double)st->lmap_na ? j1 - j0 + 1 : (double)st->lmap_na;
  if ((i1 - i0 + 1) * nj > 64 || i1 < i0 || nj < 1) return 0;
  const int64_t na = st->lmap_na, n_j = (int64_t)nj;
  int64_t jw0 = (int64_t)j0 % na; if (jw0 < 0) jw0 += na;   /* the first column, wrapped */
  const int v = st->lmap[(int64_t)i0 * na + jw0];
  if (v == 0) return 0;   /* (0 whatever the others hold) */
  for (int64_t i = (int64_t)i0; i <= (int64_t)i1; ++i) {
    const uint8_t* row = st->lmap + i * na;
    int64_t jw = jw0;
    for (int64_t q = 0; q < n_j; ++q) {
      if (row[jw] != v) return 0;
      if (++jw == na) jw = 0;
    }
  }
  return v;
}

static int meets_outside(const settings_t* st, const double* lo, const double* hi) {
  const double* rd = st->region_data;
  if (st->region == 0) return !(hi[0] <= rd[0]);
  return !((lo[0] >= rd[0]) && (hi[0] <= rd[1]) && (lo[1] >= rd[2]) && (hi[1] <= rd[3]));
}
static int all_outside(const settings_t* st, const double* lo, const double* hi) {
  const double* rd = st->region_data;
  if (st->region == 0) return lo[0] > rd[0];
  return (lo[0] > rd[1]) || (hi[0] < rd[0]) || (lo[1] > rd[3]) || (hi[1] < rd[2]);
}

typedef struct {
  double *E_lo, *E_hi, *c, *A, *R_lo, *R_hi;
  uint8_t *mv, *cut;
} rec_t;

typedef struct {
  int32_t *k; double *img_lo, *img_hi; uint8_t *stays, *finite;
} out_t;

/* one cell's state in a lane */
typedef struct {
  int64_t cell, j;
  int broken, left;
  double w[D], pw[D], El[D], Eh[D], c[D], A[D * D], Rl[D], Rh[D];
} lane_t;

/* ---- the moving frame of all L lanes at once (lane_step's arithmetic, branch-free, so that the
   lane loops vectorise): the same operations in the same order as the scalar imatmul and
   inverse_enclosure above, lane by lane; a lane whose frame is not in use discards the result. */
#define LP(x) double (*restrict x)[L]
#define LC(x) const double (*x)[L]
/* C = A B, A (na x nb), B (nb x nc) interval matrices, each entry L lanes; the sum in k order */
INL void lane_matmul(int na, int nb, int nc, LC(Al), LC(Ah), LC(Bl), LC(Bh), LP(Cl), LP(Ch)) {
  for (int i = 0; i < na; ++i)
    for (int j = 0; j < nc; ++j) {
      double sl[L], sh[L];
      for (int q = 0; q < L; ++q) iv_mul(Al[i * nb][q], Ah[i * nb][q], Bl[j][q], Bh[j][q], &sl[q], &sh[q]);
      for (int k = 1; k < nb; ++k)
        for (int q = 0; q < L; ++q) {
          double tl, th;
          iv_mul(Al[i * nb + k][q], Ah[i * nb + k][q], Bl[k * nc + j][q], Bh[k * nc + j][q], &tl, &th);
          iv_add(sl[q], sh[q], tl, th, &sl[q], &sh[q]);
        }
      for (int q = 0; q < L; ++q) { Cl[i * nc + j][q] = sl[q]; Ch[i * nc + j][q] = sh[q]; }
    }
}

/* inverse_enclosure of the lanes' point matrices A; ok[q] as its return value */
INL void lane_inverse(LC(A), LP(Il), LP(Ih), int* restrict ok) {
  double cl[D * D][L], ch[D * D][L], dl[L], dh[L];
#if D == 2
  for (int q = 0; q < L; ++q) {
    cl[0][q] = A[3][q]; ch[0][q] = A[3][q];
    cl[1][q] = -A[2][q]; ch[1][q] = -A[2][q];
    cl[2][q] = -A[1][q]; ch[2][q] = -A[1][q];
    cl[3][q] = A[0][q]; ch[3][q] = A[0][q];
    double xl, xh, yl, yh;
    iv_mul(A[0][q], A[0][q], A[3][q], A[3][q], &xl, &xh); iv_mul(A[1][q], A[1][q], A[2][q], A[2][q], &yl, &yh);
    iv_sub(xl, xh, yl, yh, &dl[q], &dh[q]);
  }
#else
  for (int i = 0; i < 3; ++i)
    for (int j = 0; j < 3; ++j) {
      int r0 = i == 0 ? 1 : 0, r1 = i == 2 ? 1 : 2, c0 = j == 0 ? 1 : 0, c1 = j == 2 ? 1 : 2;
      for (int q = 0; q < L; ++q) {
        double xl, xh, yl, yh, ml, mh;
        iv_mul(A[r0 * 3 + c0][q], A[r0 * 3 + c0][q], A[r1 * 3 + c1][q], A[r1 * 3 + c1][q], &xl, &xh);
        iv_mul(A[r0 * 3 + c1][q], A[r0 * 3 + c1][q], A[r1 * 3 + c0][q], A[r1 * 3 + c0][q], &yl, &yh);
        iv_sub(xl, xh, yl, yh, &ml, &mh);
        if ((i + j) % 2) iv_neg(ml, mh, &ml, &mh);
        cl[i * 3 + j][q] = ml; ch[i * 3 + j][q] = mh;
      }
    }
  for (int q = 0; q < L; ++q) {
    double tl, th;
    iv_mul(A[0][q], A[0][q], cl[0][q], ch[0][q], &dl[q], &dh[q]);
    iv_mul(A[1][q], A[1][q], cl[1][q], ch[1][q], &tl, &th); iv_add(dl[q], dh[q], tl, th, &dl[q], &dh[q]);
    iv_mul(A[2][q], A[2][q], cl[2][q], ch[2][q], &tl, &th); iv_add(dl[q], dh[q], tl, th, &dl[q], &dh[q]);
  }
#endif
  double il[L], ih[L];
  for (int q = 0; q < L; ++q) {
    ok[q] = (!((dl[q] <= 0) & (dh[q] >= 0))) & isfinite(dl[q]) & isfinite(dh[q]);
    iv_recip(dl[q], dh[q], &il[q], &ih[q]);
  }
  for (int i = 0; i < D; ++i)
    for (int j = 0; j < D; ++j)
      for (int q = 0; q < L; ++q)
        iv_mul(cl[j * D + i][q], ch[j * D + i][q], il[q], ih[q], &Il[i * D + j][q], &Ih[i * D + j][q]);
}

/* the frame's step for every lane, from its Jacobian J (rows D.. of PJ), the centre's image F, its
   frame A and R and padding pw: the new frame An, centre cn, R (padded) and the parallelepiped's
   box [Ll, Lh]; ok: the inverse enclosure holds, fin: R and the box are finite */
typedef struct {
  double An[D * D][L], cn[D][L], Rl[D][L], Rh[D][L], Ll[D][L], Lh[D][L];
  int ok[L], fin[L];
} frame_t;
static void lane_frame(LC(PJl), LC(PJh), LC(Fl), LC(Fh), LC(A), LC(Rl), LC(Rh), LC(pw), frame_t* restrict o) {
  double Bl[D * D][L], Bh[D * D][L], Ail[D * D][L], Aih[D * D][L], dl[D][L], dh[D][L];
  double u1l[D][L], u1h[D][L], Gl[D * D][L], Gh[D * D][L], u2l[D][L], u2h[D][L], Ll[D][L], Lh[D][L];
  lane_matmul(D, D, D, PJl + D, PJh + D, A, A, Bl, Bh);
  for (int i = 0; i < D * D; ++i)
    for (int q = 0; q < L; ++q) {
      double a = 0.5 * (Bl[i][q] + Bh[i][q]);
      o->An[i][q] = isfinite(a) ? a : ((i % (D + 1) == 0) ? 1.0 : 0.0);
    }
  lane_inverse((LC())o->An, Ail, Aih, o->ok);
  for (int i = 0; i < D; ++i)
    for (int q = 0; q < L; ++q) {
      double c = 0.5 * (Fl[i][q] + Fh[i][q]);
      c = isfinite(c) ? c : 0.0;
      o->cn[i][q] = c; dl[i][q] = dn(Fl[i][q] - c); dh[i][q] = up(Fh[i][q] - c);
    }
  lane_matmul(D, D, 1, (LC())Ail, (LC())Aih, (LC())dl, (LC())dh, u1l, u1h);
  lane_matmul(D, D, D, (LC())Ail, (LC())Aih, (LC())Bl, (LC())Bh, Gl, Gh);
  lane_matmul(D, D, 1, (LC())Gl, (LC())Gh, Rl, Rh, u2l, u2h);
  for (int i = 0; i < D; ++i)
    for (int q = 0; q < L; ++q) {
      double rl, rh;
      iv_add(u1l[i][q], u1h[i][q], u2l[i][q], u2h[i][q], &rl, &rh);
      double t = pw[i][q] + R_PAD_REL * mx(fabs(rl), fabs(rh));  /* the pad and R_PAD_REL of |R| */
      o->Rl[i][q] = dn(rl - t); o->Rh[i][q] = up(rh + t);
    }
  lane_matmul(D, D, 1, (LC())o->An, (LC())o->An, (LC())o->Rl, (LC())o->Rh, Ll, Lh);
  for (int q = 0; q < L; ++q) o->fin[q] = 1;
  for (int i = 0; i < D; ++i)
    for (int q = 0; q < L; ++q) {
      double a = dn(Ll[i][q] + o->cn[i][q]), b = up(Lh[i][q] + o->cn[i][q]);
      o->Ll[i][q] = a; o->Lh[i][q] = b;
      o->fin[q] &= isfinite(a) & isfinite(b) & isfinite(o->Rl[i][q]) & isfinite(o->Rh[i][q]);
    }
}

/* the step's plain part for every lane at once (branch-free: vectorised): whether the frame was
   in use (c in E, no cut: pre = 0), the frame claim mv, the padded enclosure E_j = [nl, nh], and the
   stop tests that need no lookup */
typedef struct {
  double nl[D][L], nh[D][L];
  int pre[L], mv[L], finite[L], exits[L], grown[L];
} post_t;
static void lane_post(const settings_t* st, LC(xl), LC(xh), LC(cc), LC(PJl), LC(PJh), LC(w), LC(pw),
                      const int* broken, const int* cut1, const int* cut2, const frame_t* fr, post_t* restrict o) {
  const double* rd = st->region_data;
  const int disc = st->region == 0;
  for (int q = 0; q < L; ++q) {
    /* the mean-value form needs the segment from c to every point of E inside E: c in E */
    int pre = broken[q] | cut1[q] | cut2[q];
    for (int i = 0; i < D; ++i) pre |= !((xl[i][q] <= cc[i][q]) & (cc[i][q] <= xh[i][q]));
    o->pre[q] = pre;
    o->mv[q] = (!pre) & fr->ok[q] & fr->fin[q];
  }
  for (int i = 0; i < D; ++i)
    for (int q = 0; q < L; ++q) {
      int mv = o->mv[q];
      double a = mv ? mx(PJl[i][q], fr->Ll[i][q]) : PJl[i][q], b = mv ? mn(PJh[i][q], fr->Lh[i][q]) : PJh[i][q];
      double l = dn(a - pw[i][q]);
      o->nl[i][q] = (disc & (i == 0)) ? mx(l, 0.0) : l; o->nh[i][q] = up(b + pw[i][q]);
    }
  double g[L];
  for (int q = 0; q < L; ++q) { o->finite[q] = 1; g[q] = (o->nh[0][q] - o->nl[0][q]) / w[0][q]; }
  for (int i = 0; i < D; ++i)
    for (int q = 0; q < L; ++q)
      o->finite[q] &= isfinite(o->nl[i][q]) & isfinite(o->nh[i][q]) & (o->nl[i][q] <= o->nh[i][q]);
  for (int i = 1; i < D; ++i)
    for (int q = 0; q < L; ++q) g[q] = mx(g[q], (o->nh[i][q] - o->nl[i][q]) / w[i][q]);
  const double mg = st->max_growth, r0 = rd[0], r1 = rd[1], r2 = rd[2], r3 = rd[3];
  for (int q = 0; q < L; ++q) {
    int out = disc ? !(o->nh[0][q] <= r0)
                   : !((o->nl[0][q] >= r0) & (o->nh[0][q] <= r1) & (o->nl[1][q] >= r2) & (o->nh[1][q] <= r3));
    o->exits[q] = (!o->finite[q]) | out;
    o->grown[q] = (!(g[q] <= mg)) | ((o->nh[D - 1][q] - o->nl[D - 1][q]) >= TWO_PI_LO);
  }
}

static void lane_start(lane_t* s, const settings_t* st, int64_t cell, const double* lo, const double* hi) {
  s->cell = cell; s->j = 0; s->broken = 0; s->left = 0;
  for (int i = 0; i < D; ++i) {
    double a = lo[cell * D + i], b = hi[cell * D + i];
    s->w[i] = b - a; s->pw[i] = st->pad * s->w[i];
    s->El[i] = a; s->Eh[i] = b; s->c[i] = 0.5 * (a + b);
    s->Rl[i] = dn(a - s->c[i]); s->Rh[i] = up(b - s->c[i]);
    for (int q = 0; q < D; ++q) s->A[i * D + q] = (i == q) ? 1.0 : 0.0;
  }
}

/* step j of the cell in lane `ln` (its plain image and Jacobian P, J, the centre's image F and the
   frame's step fr given); returns 1 when the cell is done (its outputs written) */
static int lane_step(lane_t* s, const settings_t* st, const double* td, int ln, const frame_t* fr,
                     const post_t* ps, int cut1, const out_t* out, const rec_t* rec) {
  const int64_t j = ++s->j, cell = s->cell;
  const int disc = st->region == 0, mv = ps->mv[ln], finite = ps->finite[ln], exits = ps->exits[ln],
            grown = ps->grown[ln];
  double nl[D], nh[D], An[D * D], cn[D];
  if (!ps->pre[ln]) {   /* the frame was in use: its new R (see lane_post) */
    for (int i = 0; i < D * D; ++i) An[i] = fr->An[i][ln];
    for (int i = 0; i < D; ++i) { cn[i] = fr->cn[i][ln]; s->Rl[i] = fr->Rl[i][ln]; s->Rh[i] = fr->Rh[i][ln]; }
  }
  s->broken = !mv;
  for (int i = 0; i < D; ++i) { nl[i] = ps->nl[i][ln]; nh[i] = ps->nh[i][ln]; }
  if (rec) {
    int64_t o = cell * st->k_max + (j - 1);
    for (int i = 0; i < D; ++i) {
      rec->E_lo[o * D + i] = nl[i]; rec->E_hi[o * D + i] = nh[i];
      rec->c[o * D + i] = mv ? cn[i] : NAN;
      rec->R_lo[o * D + i] = mv ? s->Rl[i] : NAN; rec->R_hi[o * D + i] = mv ? s->Rh[i] : NAN;
    }
    for (int i = 0; i < D * D; ++i) rec->A[o * D * D + i] = mv ? An[i] : NAN;
    rec->mv[o] = (uint8_t)mv; rec->cut[o] = (uint8_t)cut1;
  }
  int inN = finite && !exits && (target_contains((int)st->target, td, nl, nh) || lmap_lookup(st, nl, nh) > 0);
  int stop_here = disc ? (inN || (exits && finite) || (j == st->k_max && finite))
                       : (inN || (all_outside(st, nl, nh) && finite) || (j == st->k_max && finite));
  int stop_prev = (grown || !finite) && !stop_here && (j > 1);
  stop_here = stop_here || ((grown || !finite) && j == 1);
  if (st->k_exact) { stop_here = j >= st->k_exact[cell]; stop_prev = 0; }
  if (stop_here) {
    out->k[cell] = (int32_t)j;
    for (int i = 0; i < D; ++i) { out->img_lo[cell * D + i] = nl[i]; out->img_hi[cell * D + i] = nh[i]; }
    out->stays[cell] = (uint8_t)!(exits || s->left); out->finite[cell] = (uint8_t)finite;
    return 1;
  }
  if (stop_prev) {
    out->k[cell] = (int32_t)(j - 1);
    for (int i = 0; i < D; ++i) { out->img_lo[cell * D + i] = s->El[i]; out->img_hi[cell * D + i] = s->Eh[i]; }
    out->stays[cell] = (uint8_t)!s->left; out->finite[cell] = 1;
    if (rec) {  /* step j is not part of the claim */
      int64_t o = cell * st->k_max + (j - 1);
      for (int i = 0; i < D; ++i) {
        rec->E_lo[o * D + i] = NAN; rec->E_hi[o * D + i] = NAN; rec->c[o * D + i] = NAN;
        rec->R_lo[o * D + i] = NAN; rec->R_hi[o * D + i] = NAN;
      }
      for (int i = 0; i < D * D; ++i) rec->A[o * D * D + i] = NAN;
      rec->mv[o] = 0; rec->cut[o] = 0;
    }
    return 1;
  }
  for (int i = 0; i < D; ++i) { s->El[i] = nl[i]; s->Eh[i] = nh[i]; }
  if (!s->broken) { for (int i = 0; i < D; ++i) s->c[i] = cn[i]; for (int i = 0; i < D * D; ++i) s->A[i] = An[i]; }
  s->left = s->left || exits;
  return 0;
}

/* The push of cells lo, hi (n x D): L cells at a time in lanes (one interval program evaluation
   serves L cells, each at its own step); a lane whose cell is done takes the next one. Cells are
   taken CHUNK at a time from *counter, which the calling threads share. */
int bv_push(const settings_t* st, const double* p, const tab_t* tabs, const double* td,
            const double* lo, const double* hi, int64_t* counter, int32_t* k, double* img_lo,
            double* img_hi, uint8_t* stays, uint8_t* finite, double* rE_lo, double* rE_hi, double* rc,
            double* rA, double* rR_lo, double* rR_hi, uint8_t* rmv, uint8_t* rcut) {
  rec_t rec = {rE_lo, rE_hi, rc, rA, rR_lo, rR_hi, rmv, rcut};
  const rec_t* r = st->record ? &rec : 0;
  out_t out = {k, img_lo, img_hi, stays, finite};
  lane_t lane[L];
  int64_t q = 0, qend = 0;
  int exhausted = 0;
  double xl[D][L], xh[D][L], cc[D][L], PJl[W_FJ][L], PJh[W_FJ][L], Fl[D][L], Fh[D][L];
  double Af[D * D][L], Rl[D][L], Rh[D][L], pw[D][L], w[D][L];
  frame_t fr;
  post_t ps;
  int cut1[L], cut2[L], brk[L];
  for (int i = 0; i < L; ++i) lane[i].cell = -1;
  for (;;) {
    int active = 0;
    for (int i = 0; i < L; ++i) {
      if (lane[i].cell < 0 && !exhausted) {
        if (q >= qend) {
          q = __atomic_fetch_add(counter, CHUNK, __ATOMIC_RELAXED);
          qend = q + CHUNK < st->n ? q + CHUNK : st->n;
          if (q >= st->n) exhausted = 1;
        }
        if (q < qend) lane_start(&lane[i], st, q++, lo, hi);
      }
      active += lane[i].cell >= 0;
    }
    if (!active) break;
    for (int i = 0; i < L; ++i) {
      int a = lane[i].cell >= 0;
      for (int d = 0; d < D; ++d) {
        xl[d][i] = a ? lane[i].El[d] : 1.0; xh[d][i] = a ? lane[i].Eh[d] : 1.0;
        cc[d][i] = a ? lane[i].c[d] : 1.0;
        Rl[d][i] = a ? lane[i].Rl[d] : 0.0; Rh[d][i] = a ? lane[i].Rh[d] : 0.0; pw[d][i] = a ? lane[i].pw[d] : 0.0;
        w[d][i] = a ? lane[i].w[d] : 1.0;
      }
      brk[i] = a ? lane[i].broken : 1;
      for (int d = 0; d < D * D; ++d) Af[d][i] = a ? lane[i].A[d] : (d % (D + 1) == 0);
      cut1[i] = 0; cut2[i] = 0;
    }
    image_jac(xl, xh, p, tabs, PJl, PJh, cut1);
    centre_image(cc, cc, p, tabs, Fl, Fh, cut2);
    lane_frame((LC())PJl, (LC())PJh, (LC())Fl, (LC())Fh, (LC())Af, (LC())Rl, (LC())Rh, (LC())pw, &fr);
    lane_post(st, (LC())xl, (LC())xh, (LC())cc, (LC())PJl, (LC())PJh, (LC())w, (LC())pw, brk, cut1, cut2, &fr, &ps);
    for (int i = 0; i < L; ++i)
      if (lane[i].cell >= 0 && lane_step(&lane[i], st, td, i, &fr, &ps, cut1[i], &out, r))
        lane[i].cell = -1;
  }
  return 0;
}

typedef void (*image_t)(const double xl[D][L], const double xh[D][L], const double* p, const tab_t* tabs,
                        double ol[D][L], double oh[D][L], int* cut);

/* the interval image of n boxes by `f` (image or centre_image) */
static void images(image_t f, int64_t n, const double* p, const tab_t* tabs, const double* lo, const double* hi,
                   double* ol, double* oh, int32_t* cut) {
  double xl[D][L], xh[D][L], Pl[D][L], Ph[D][L];
  int c[L];
  for (int64_t s = 0; s < n; s += L) {
    for (int i = 0; i < L; ++i) {
      int64_t b = s + i < n ? s + i : n - 1;
      for (int d = 0; d < D; ++d) { xl[d][i] = lo[b * D + d]; xh[d][i] = hi[b * D + d]; }
      c[i] = 0;
    }
    f(xl, xh, p, tabs, Pl, Ph, c);
    for (int i = 0; i < L && s + i < n; ++i) {
      int64_t b = s + i;
      for (int d = 0; d < D; ++d) { ol[b * D + d] = Pl[d][i]; oh[b * D + d] = Ph[d][i]; }
      cut[b] = c[i];
    }
  }
}

/* the interval image of n boxes */
int bv_image(int64_t n, const double* p, const tab_t* tabs, const double* lo, const double* hi,
             double* ol, double* oh, int32_t* cut) {
  images(image, n, p, tabs, lo, hi, ol, oh, cut);
  return 0;
}

/* the interval image of n boxes as the push images the frame's centres (the tests against NumPy) */
int bv_centre_image(int64_t n, const double* p, const tab_t* tabs, const double* lo, const double* hi,
                    double* ol, double* oh, int32_t* cut) {
  images(centre_image, n, p, tabs, lo, hi, ol, oh, cut);
  return 0;
}

/* the interval image and Jacobian of n boxes (the target's bound, the tests against NumPy) */
int bv_image_jac(int64_t n, const double* p, const tab_t* tabs, const double* lo, const double* hi,
                 double* ol, double* oh, double* jl, double* jh, int32_t* cut) {
  double xl[D][L], xh[D][L], PJl[W_FJ][L], PJh[W_FJ][L];
  int c[L];
  for (int64_t s = 0; s < n; s += L) {
    for (int i = 0; i < L; ++i) {
      int64_t b = s + i < n ? s + i : n - 1;
      for (int d = 0; d < D; ++d) { xl[d][i] = lo[b * D + d]; xh[d][i] = hi[b * D + d]; }
      c[i] = 0;
    }
    image_jac(xl, xh, p, tabs, PJl, PJh, c);
    for (int i = 0; i < L && s + i < n; ++i) {
      int64_t b = s + i;
      for (int d = 0; d < D; ++d) { ol[b * D + d] = PJl[d][i]; oh[b * D + d] = PJh[d][i]; }
      for (int d = 0; d < D * D; ++d) { jl[b * D * D + d] = PJl[D + d][i]; jh[b * D * D + d] = PJh[D + d][i]; }
      cut[b] = c[i];
    }
  }
  return 0;
}
"""


class _Tab(ctypes.Structure):
    _fields_ = [("mlo", ctypes.c_void_p), ("mhi", ctypes.c_void_p), ("e0", ctypes.c_double),
                ("eN", ctypes.c_double), ("h", ctypes.c_double), ("n", ctypes.c_int64), ("mv", ctypes.c_int64),
                ("dmlo", ctypes.c_void_p), ("dmhi", ctypes.c_void_p), ("cm", ctypes.c_void_p),
                ("fcl", ctypes.c_void_p), ("fch", ctypes.c_void_p)]


class _Settings(ctypes.Structure):
    _fields_ = [("n", ctypes.c_int64), ("k_max", ctypes.c_int64), ("region", ctypes.c_int64),
                ("target", ctypes.c_int64), ("record", ctypes.c_int64), ("n_params", ctypes.c_int64),
                ("max_growth", ctypes.c_double), ("pad", ctypes.c_double), ("region_data", ctypes.c_double * 4),
                ("k_exact", ctypes.c_void_p), ("lmap", ctypes.c_void_p), ("lmap_nr", ctypes.c_int64),
                ("lmap_na", ctypes.c_int64), ("lmap_geo", ctypes.c_double * 4)]


@functools.lru_cache(maxsize=1)
def _libmvec_present() -> bool:
    name = ctypes.util.find_library("mvec")
    if name is None or "avx512f" not in compiled.host_cpu().split():
        return False
    try:
        lib = ctypes.CDLL(name)
    except OSError:
        return False
    return all(hasattr(lib, f) for f in ("_ZGVeN8v_sin", "_ZGVeN8v_cos", "_ZGVeN8vv_atan2"))


def vector_libm() -> bool:
    """Whether the engine takes sin, cos and atan2 from glibc's vector math library (libmvec,
    its AVX-512 variants, 8 doubles a call; atan2 since glibc 2.35): on a CPU with AVX-512 where
    the library is found and :data:`ENV_LIBMVEC` is not 0. Their errors (measured against mpmath on
    320,000 arguments: at most 3 ulp) are, like the scalar library's, an assumption, far inside
    the same 2^-40 widening."""
    return os.environ.get(ENV_LIBMVEC, "1") != "0" and _libmvec_present()


def generate_source(imap: Any) -> tuple[str, list[tuple]]:
    """The whole C source of an interval map's engine (structure only: parameter values, tables and
    settings are passed at run time), and its table instructions."""
    body, table_ops = _map_sources(imap)
    progs = [prog for prog, _ in _programs(imap)]
    n_slots = max(len(prog.inputs) + len(prog.tape) for prog in progs)
    # a network's enclosures (most of such a step) run as fast with 8 lanes: measured, 32 lanes took
    # 1.03 times the CPU of 8 for a 2-64-64-2 tanh policy's proof
    networks = any(op[0] in ("net", "dnet", "mv") for prog in progs for op in prog.tape)
    lanes = MIN_LANES if networks else lanes_for(n_slots)
    head = (f"#define D {imap.dim}\n#define NF {imap.n_forms}\n#define PLAIN_CENTRE {int(len(progs) > 2)}\n"
            f"#define CHUNK {CHUNK}\n"
            f"#define L {lanes}\n#define BV_MVEC {int(vector_libm())}\n")
    return head + RUNTIME + VECTOR_OPS + "\n" + body + "\n" + PUSH, table_ops


_LIBS: dict[str, Any] = {}
_LIBS_LOCK = threading.Lock()


def _load(source: str) -> Any:
    """The loaded shared object of ``source`` (compiled and cached on disk), or None."""
    vector = "#define BV_MVEC 1" in source
    path = compiled.shared_object_of_source(
        "bv_interval_engine", source, CFLAGS, (*LIBS, "-lmvec") if vector else LIBS,
        fallback="retrying with the scalar C library" if vector else "using the NumPy interval engine")
    if path is None and vector:   # (a vector math library found but not linkable)
        return _load(source.replace("#define BV_MVEC 1", "#define BV_MVEC 0"))
    if path is None:
        return None
    with _LIBS_LOCK:
        key = str(path)
        if key not in _LIBS:
            lib = ctypes.CDLL(key)
            lib.bv_push.restype = ctypes.c_int
            lib.bv_image_jac.restype = ctypes.c_int
            lib.bv_image.restype = ctypes.c_int
            lib.bv_centre_image.restype = ctypes.c_int
            _LIBS[key] = lib
        return _LIBS[key]


def _ptr(a: np.ndarray | None) -> Any:
    return None if a is None else ctypes.c_void_p(a.ctypes.data)


class CEngine:
    """The push of :mod:`bvtheory.proofs._lohner` in compiled C (see the module doc).

    Built by :func:`make_engine`; ``push`` has the engine contract's signature."""

    name = "c"
    compiled = True

    def __init__(self, imap: Any, settings: PushSettings, lib: Any, table_ops: list[tuple], threads: int):
        self.imap = imap
        self.settings = settings
        self.dim = imap.dim
        self._lib = lib
        self._table_ops = table_ops
        self.threads = threads
        self.params = np.ascontiguousarray(imap.params, float)
        self._tables = self._build_tables(table_ops)
        self._target_kind, self._target_data = _target_spec(settings.target, self.dim)

    def with_settings(self, settings: PushSettings) -> Any:
        """The same compiled engine with other settings (the NumPy engine if the target has no C
        containment test)."""
        if not c_target_supported(settings.target):
            return NumpyEngine(self.imap, settings)
        out = copy.copy(self)   # the same map, parameters and tables (they do not depend on the settings)
        out.settings = settings
        out._target_kind, out._target_data = _target_spec(settings.target, self.dim)
        return out

    def _build_tables(self, table_ops: list[tuple]) -> Any:
        """The tables of every table instruction, built by the NumPy backend (same arrays)."""
        keep = []
        tabs = (_Tab * max(1, len(table_ops)))()
        n_in = self.dim
        for i, (prog, _t, op) in enumerate(table_ops):
            cls, pslots, syms = op[1], op[3], op[4]
            values = [float(self.params[ps - n_in]) for ps in pslots]
            key = (cls, tuple(values))
            if key not in prog._tables:
                prog._tables[key] = iv.Table(cls, syms, values)
            tab = prog._tables[key]
            mlo, mhi = np.ascontiguousarray(tab.mlo), np.ascontiguousarray(tab.mhi)
            keep += [mlo, mhi]
            mv = [np.ascontiguousarray(a) for a in ((tab.dmlo, tab.dmhi, tab.cmid, tab.fcl, tab.fch) if tab.mv
                                                     else (mlo, mhi, mlo[0], mlo[0], mhi[0]))]
            keep += mv
            tabs[i] = _Tab(mlo.ctypes.data, mhi.ctypes.data, float(tab.edges[0]), float(tab.edges[-1]),
                           float(tab.h), int(tab.n), int(tab.mv), *(a.ctypes.data for a in mv))
        self._keep = keep
        return tabs

    def _settings(self, n: int, record: bool, k_exact: np.ndarray | None, keep: list) -> _Settings:
        """The C settings of one push; ``keep`` receives the arrays they point to (alive while the
        push runs)."""
        st = self.settings
        rd = (ctypes.c_double * 4)(*(list(st.region.c_data()) + [0.0] * 4)[:4])
        out = _Settings(n, int(st.k_max), int(st.region.kind), self._target_kind, int(record),
                        self.params.size, float(st.max_growth), float(st.pad), rd)
        if k_exact is not None:
            kx = np.ascontiguousarray(k_exact, np.int32)
            if kx.shape != (n,) or np.any(kx < 1) or np.any(kx > st.k_max):
                raise ValueError(f"`k_exact` must be {n} step counts in [1, k_max = {st.k_max}]")
            keep.append(kx)
            out.k_exact = kx.ctypes.data
        if st.labelled is not None:
            if self.dim != 2:  # pragma: no cover - the label map is the (r, alpha) driver's
                raise ValueError("a LabelMap is for (r, alpha) cells")
            arr, geo = st.labelled.c_data()
            keep.append(arr)
            out.lmap = arr.ctypes.data
            out.lmap_nr, out.lmap_na = arr.shape
            out.lmap_geo = (ctypes.c_double * 4)(*geo)
        return out

    def push(self, lo: np.ndarray, hi: np.ndarray, record: bool = False, k_exact: np.ndarray | None = None,
             during: Any = None) -> Pushed:
        """The images of the cells (n, dim) (:class:`~bvtheory.proofs._lohner.Pushed`); ``during``:
        a callable run in the calling thread once the other threads have started on the cells
        (before the push with one thread), that then pushes with them."""
        lo = np.ascontiguousarray(lo, float)
        hi = np.ascontiguousarray(hi, float)
        n, dim = lo.shape
        if dim != self.dim or hi.shape != lo.shape:
            raise ValueError(f"`lo` and `hi` must have shape (n, {self.dim}), got {lo.shape} and {hi.shape}")
        k = np.ones(n, np.int32)
        ilo = np.full((n, dim), -np.inf)
        ihi = np.full((n, dim), np.inf)
        stays = np.zeros(n, np.uint8)
        finite = np.zeros(n, np.uint8)
        km = int(self.settings.k_max)
        steps = Steps.empty(n, km, dim) if record else None
        rec: list[np.ndarray | None] = [None] * 8
        mv = cut = None
        if steps is not None:
            mv = np.zeros((n, km), np.uint8)
            cut = np.zeros((n, km), np.uint8)
            rec = [steps.E_lo, steps.E_hi, steps.c, steps.A, steps.R_lo, steps.R_hi, mv, cut]
        keep: list = []
        st = self._settings(n, record, k_exact, keep)
        counter = np.zeros(1, np.int64)
        args = (ctypes.byref(st), _ptr(self.params), self._tables, _ptr(self._target_data), _ptr(lo), _ptr(hi),
                _ptr(counter), _ptr(k), _ptr(ilo), _ptr(ihi), _ptr(stays), _ptr(finite), *(_ptr(a) for a in rec))
        threads = max(1, min(self.threads, (n + CHUNK - 1) // CHUNK))
        if threads == 1:
            if during is not None:
                during()
            self._lib.bv_push(*args)
        else:
            # the calling thread takes its share of the cells too (they are taken CHUNK at a time
            # from the shared counter, so who pushes a cell never changes its result)
            futures = [compiled.thread_pool().submit(self._lib.bv_push, *args) for _ in range(threads - 1)]
            try:
                if during is not None:
                    during()
                self._lib.bv_push(*args)
            finally:
                for fu in futures:
                    fu.result()
        out = Pushed(k, ilo, ihi, stays.astype(bool), finite.astype(bool))
        if steps is not None:
            assert mv is not None and cut is not None
            steps.mv, steps.cut = mv.astype(bool), cut.astype(bool)
            beyond = np.arange(km)[None, :] >= k[:, None]
            steps.mv[beyond] = False
            steps.cut[beyond] = False
            out.steps = steps
        return out

    def _split(self, fn: Any, n: int, arrays: Sequence[tuple[np.ndarray, int]]) -> None:
        """``fn(n_part, p, tabs, *pointers)`` over the rows of ``arrays`` (each with its row width),
        in parts of whole lane batches across the engine's threads (each box's result does not
        depend on the batch it is evaluated in)."""
        threads = max(1, min(self.threads, n // (4 * LANES)))
        step = -(-n // threads)
        step = -(-step // LANES) * LANES
        calls = []
        for s in range(0, n, step):
            m = min(step, n - s)
            ptrs = [ctypes.c_void_p(a.ctypes.data + s * w * a.itemsize) for a, w in arrays]
            calls.append((ctypes.c_int64(m), _ptr(self.params), self._tables, *ptrs))
        if len(calls) == 1:
            fn(*calls[0])
        else:
            futures = [compiled.thread_pool().submit(fn, *c) for c in calls[1:]]
            fn(*calls[0])   # the calling thread evaluates the first part
            for fu in futures:
                fu.result()

    def image(self, lo: np.ndarray, hi: np.ndarray) -> tuple[np.ndarray, ...]:
        """The interval image of boxes (n, dim), as ``imap.image``: (lo, hi, met_cut)."""
        return self._image(self._lib.bv_image, lo, hi)

    def centre_image(self, lo: np.ndarray, hi: np.ndarray) -> tuple[np.ndarray, ...]:
        """The interval image of boxes (n, dim) as the push images the frame's centres, as
        ``imap.centre_image``: (lo, hi, met_cut)."""
        return self._image(self._lib.bv_centre_image, lo, hi)

    def _image(self, fn: Any, lo: np.ndarray, hi: np.ndarray) -> tuple[np.ndarray, ...]:
        lo = np.ascontiguousarray(lo, float)
        hi = np.ascontiguousarray(hi, float)
        n, d = lo.shape
        ol, oh = np.empty((n, d)), np.empty((n, d))
        cut = np.zeros(n, np.int32)
        if n:
            self._split(fn, n, [(lo, d), (hi, d), (ol, d), (oh, d), (cut, 1)])
        return ol, oh, cut.astype(bool)

    def image_jac(self, lo: np.ndarray, hi: np.ndarray) -> tuple[np.ndarray, ...]:
        """The interval image and Jacobian of boxes (n, dim), as ``imap.image_jac``: (lo, hi,
        jlo, jhi, met_cut)."""
        lo = np.ascontiguousarray(lo, float)
        hi = np.ascontiguousarray(hi, float)
        n, d = lo.shape
        ol, oh = np.empty((n, d)), np.empty((n, d))
        jl, jh = np.empty((n, d, d)), np.empty((n, d, d))
        cut = np.zeros(n, np.int32)
        if n:
            self._split(self._lib.bv_image_jac, n, [(lo, d), (hi, d), (ol, d), (oh, d), (jl, d * d), (jh, d * d),
                                                    (cut, 1)])
        return ol, oh, jl, jh, cut.astype(bool)


def diagonal_enclosure(prog: Any, lo: np.ndarray, hi: np.ndarray, order: int = 2,
                       needed: int = 2) -> tuple[np.ndarray, ...] | None:
    """The compiled engine's enclosure of a network program's outputs at equal readings over
    intervals [lo, hi] (n,) of s, as :meth:`bvtheory.network.Program.enclose_diagonal`: (value lo,
    hi, d/ds lo, hi, d^2/ds^2 lo, hi), each (n, 2); NaN: unknown. The C of
    :func:`bvtheory.proofs._cnetwork.diagonal_source`, compiled on its own (for tests and
    comparisons); None when it cannot be compiled."""
    if not _cnetwork.translatable(prog):
        raise ValueError("the network has an operation without a C form (see bvtheory.proofs._cnetwork)")
    n_out = _cnetwork.N_OUT_DIAG
    entry = f"""
int bv_diagonal(int64_t n, const double* lo, const double* hi, double* ol, double* oh) {{
  double xl[L], xh[L], rl[{n_out}][L], rh[{n_out}][L];
  for (int64_t s = 0; s < n; s += L) {{
    for (int i = 0; i < L; ++i) {{ int64_t b = s + i < n ? s + i : n - 1; xl[i] = lo[b]; xh[i] = hi[b]; }}
    net_d0(xl, xh, rl, rh);
    for (int i = 0; i < L && s + i < n; ++i)
      for (int q = 0; q < {n_out}; ++q) {{
        ol[(s + i) * {n_out} + q] = rl[q][i]; oh[(s + i) * {n_out} + q] = rh[q][i]; }}
  }}
  return 0;
}}
"""
    source = (f"#define L {LANES}\n" + RUNTIME + VECTOR_OPS + _cnetwork.RUNTIME
              + _cnetwork.diagonal_source(prog, "d0", order, needed) + entry)
    path = compiled.shared_object_of_source("bv_diagonal", source, CFLAGS, LIBS, fallback="no C enclosure")
    if path is None:
        return None
    lib = ctypes.CDLL(str(path))
    lo = np.ascontiguousarray(np.ravel(lo), float)
    hi = np.ascontiguousarray(np.ravel(hi), float)
    n = lo.shape[0]
    ol, oh = np.empty((n, n_out)), np.empty((n, n_out))
    lib.bv_diagonal(ctypes.c_int64(n), _ptr(lo), _ptr(hi), _ptr(ol), _ptr(oh))
    return tuple(o[:, 2 * k:2 * k + 2] for k in range(3) for o in (ol, oh))


def pair_enclosure(prog: Any, lo: np.ndarray, hi: np.ndarray, slo: np.ndarray, shi: np.ndarray,
                   diagonal: bool = False) -> tuple[tuple[np.ndarray, ...], ...] | None:
    """The compiled engine's order-2 enclosures of a network program over boxes of readings [lo,
    hi] (n, 2) and over boxes [slo, shi] that contain them with the same first reading
    (:func:`bvtheory.proofs._cnetwork.pair_source`), each in the layout of
    :func:`network_enclosure`; with ``diagonal`` also the outputs at equal readings over s in
    [lo[:, 0], hi[:, 0]] from the same pass and at the centre c of that interval, each in the
    layout of :func:`diagonal_enclosure` (what the diagonal function returns for that input and
    for the point c after the pair: the lane batches it keeps); for tests and comparisons; None
    when it cannot be compiled."""
    if not _cnetwork.translatable(prog):
        raise ValueError("the network has an operation without a C form (see bvtheory.proofs._cnetwork)")
    n_out, n_d = _cnetwork.N_OUT, _cnetwork.N_OUT_DIAG
    call = "net_n0_d1_pair" if diagonal else "net_n0_pair"
    entry = f"""
int bv_pair(int64_t n, const double* lo, const double* hi, const double* slo, const double* shi,
            double* ol, double* oh, double* pl, double* ph, double* dl, double* dh, double* el, double* eh) {{
  double al[L], ah[L], bl[L], bh[L], cl[L], ch[L], sl[{n_out}][L], sh[{n_out}][L];
  double rl[{n_out}][L], rh[{n_out}][L], ul[{n_d}][L], uh[{n_d}][L], xl[{n_d}][L], xh[{n_d}][L], cc[L];
  for (int64_t s = 0; s < n; s += L) {{
    for (int i = 0; i < L; ++i) {{
      int64_t b = s + i < n ? s + i : n - 1;
      al[i] = lo[2 * b]; ah[i] = hi[2 * b]; bl[i] = lo[2 * b + 1]; bh[i] = hi[2 * b + 1];
      cl[i] = slo[2 * b + 1]; ch[i] = shi[2 * b + 1];
    }}
    {call}(al, ah, bl, bh, cl, ch, rl, rh, sl, sh);
    {"net_d1(al, ah, ul, uh);" if diagonal else ""}
    for (int i = 0; i < L; ++i) cc[i] = 0.5 * (al[i] + ah[i]);
    {"net_d1(cc, cc, xl, xh);" if diagonal else ""}
    for (int i = 0; i < L && s + i < n; ++i) {{
      for (int q = 0; q < {n_out}; ++q) {{
        ol[(s + i) * {n_out} + q] = rl[q][i]; oh[(s + i) * {n_out} + q] = rh[q][i];
        pl[(s + i) * {n_out} + q] = sl[q][i]; ph[(s + i) * {n_out} + q] = sh[q][i]; }}
      for (int q = 0; q < {n_d} && {int(diagonal)}; ++q) {{
        dl[(s + i) * {n_d} + q] = ul[q][i]; dh[(s + i) * {n_d} + q] = uh[q][i];
        el[(s + i) * {n_d} + q] = xl[q][i]; eh[(s + i) * {n_d} + q] = xh[q][i]; }}
    }}
  }}
  return 0;
}}
"""
    pair = (_cnetwork.diagonal_source(prog, "d1", 2, 1, "n0") + "\n" + _cnetwork.pair_source("n0", 2, prog, "d1", "n0")
            if diagonal else _cnetwork.pair_source("n0", 2))
    source = (f"#define L {LANES}\n" + RUNTIME + VECTOR_OPS + _cnetwork.RUNTIME
              + _cnetwork.network_source(prog, "n0", 2, 2) + "\n" + pair + entry)
    path = compiled.shared_object_of_source("bv_pair", source, CFLAGS, LIBS, fallback="no C enclosure")
    if path is None:
        return None
    lib = ctypes.CDLL(str(path))
    lo, hi = np.ascontiguousarray(lo, float), np.ascontiguousarray(hi, float)
    slo = np.ascontiguousarray(np.column_stack([lo[:, 0], np.asarray(slo, float)[:, 1]]))
    shi = np.ascontiguousarray(np.column_stack([hi[:, 0], np.asarray(shi, float)[:, 1]]))
    n = lo.shape[0]
    ol, oh, pl, ph = (np.empty((n, n_out)) for _ in range(4))
    dl, dh, el, eh = (np.full((n, n_d), np.nan) for _ in range(4))
    lib.bv_pair(ctypes.c_int64(n), *(_ptr(a) for a in (lo, hi, slo, shi, ol, oh, pl, ph, dl, dh, el, eh)))
    out = (_unpack_slots(ol, oh), _unpack_slots(pl, ph))
    if not diagonal:
        return out
    return (*out, *(tuple(o[:, 2 * k:2 * k + 2] for k in range(3) for o in ends) for ends in ((dl, dh), (el, eh))))


def _unpack_slots(ol: np.ndarray, oh: np.ndarray) -> tuple[np.ndarray, ...]:
    """(value lo, hi (n, 2), gradient lo, hi (n, 2, 2), Hessian lo, hi (n, 2, 2, 2)) of the 12
    output slots of a network enclosure (:func:`bvtheory.proofs._cnetwork.slot`)."""
    n = ol.shape[0]
    out: list[np.ndarray] = []
    for o in (ol, oh):
        v = o[:, :2]
        g = o[:, 2:6].reshape(n, 2, 2)
        h3 = o[:, 6:].reshape(n, 2, 3)
        h = np.stack([h3[:, :, 0], h3[:, :, 1], h3[:, :, 1], h3[:, :, 2]], axis=-1).reshape(n, 2, 2, 2)
        out += [v, g, h]
    return out[0], out[3], out[1], out[4], out[2], out[5]


def network_enclosure(prog: Any, lo: np.ndarray, hi: np.ndarray, order: int = 2, needed: int = 2,
                      value: bool = True, right: bool = False) -> tuple[np.ndarray, ...] | None:
    """The compiled engine's enclosure of a network program over boxes of readings [lo, hi]
    (n, 2), as :meth:`bvtheory.network.Program.enclose_derivatives`: (value lo, hi (n, 2),
    gradient lo, hi (n, 2, 2), Hessian lo, hi (n, 2, 2, 2)); NaN: unknown. The network's C of
    :mod:`bvtheory.proofs._cnetwork` (``needed``, ``value``, ``right``: see
    :func:`~bvtheory.proofs._cnetwork.network_source`),
    compiled on its own (for tests and comparisons); None when it cannot be compiled."""
    if not _cnetwork.translatable(prog):
        raise ValueError("the network has an operation without a C form (see bvtheory.proofs._cnetwork)")
    entry = f"""
int bv_network(int64_t n, const double* lo, const double* hi, double* ol, double* oh) {{
  double al[L], ah[L], bl[L], bh[L], rl[{_cnetwork.N_OUT}][L], rh[{_cnetwork.N_OUT}][L];
  for (int64_t s = 0; s < n; s += L) {{
    for (int i = 0; i < L; ++i) {{
      int64_t b = s + i < n ? s + i : n - 1;
      al[i] = lo[2 * b]; ah[i] = hi[2 * b]; bl[i] = lo[2 * b + 1]; bh[i] = hi[2 * b + 1];
    }}
    net_n0(al, ah, bl, bh, rl, rh);
    for (int i = 0; i < L && s + i < n; ++i)
      for (int q = 0; q < {_cnetwork.N_OUT}; ++q) {{
        ol[(s + i) * {_cnetwork.N_OUT} + q] = rl[q][i]; oh[(s + i) * {_cnetwork.N_OUT} + q] = rh[q][i]; }}
  }}
  return 0;
}}
"""
    source = (f"#define L {LANES}\n" + RUNTIME + VECTOR_OPS + _cnetwork.RUNTIME
              + _cnetwork.network_source(prog, "n0", order, needed, value=value, right=right) + entry)
    path = compiled.shared_object_of_source("bv_network", source, CFLAGS, LIBS, fallback="no C enclosure")
    if path is None:
        return None
    lib = ctypes.CDLL(str(path))
    lo = np.ascontiguousarray(lo, float)
    hi = np.ascontiguousarray(hi, float)
    n = lo.shape[0]
    ol, oh = np.empty((n, _cnetwork.N_OUT)), np.empty((n, _cnetwork.N_OUT))
    lib.bv_network(ctypes.c_int64(n), _ptr(lo), _ptr(hi), _ptr(ol), _ptr(oh))
    return _unpack_slots(ol, oh)


def _target_spec(target: Any, dim: int) -> tuple[int, np.ndarray]:
    """(kind, data) of a target for the C loop: 0 none, 1 norm box, 2 ellipse (see PUSH)."""
    if target is None:
        return 0, np.zeros(dim + dim * dim + 1)
    spec = getattr(target, "c_spec", None)
    if spec is None:
        raise TypeError(f"the C engine cannot test containment in a {type(target).__name__}")
    kind, data = spec()
    return int(kind), np.ascontiguousarray(data, float)


def _translatable(prog: iv.Program) -> bool:
    """Whether every instruction of ``prog`` has a C translation: a network's only if every
    operation of the network has one (:func:`bvtheory.proofs._cnetwork.translatable`), a mean-value
    node's only if its sub-program's have."""
    for op in prog.tape:
        if op[0] in ("net", "dnet") and not _cnetwork.translatable(op[1]):
            return False
        if op[0] == "mv" and not _translatable(op[1]):
            return False
    return True


def c_translatable(imap: Any) -> bool:
    """Whether every instruction of the map's programs has a C translation (a map that holds one
    without runs on the NumPy engine)."""
    return all(_translatable(prog) for prog, _ in _programs(imap))


def c_target_supported(target: Any) -> bool:
    return target is None or getattr(target, "c_spec", None) is not None


def make_engine(imap: Any, settings: PushSettings, backend: str = "auto", threads: int | None = None) -> Any:
    """The engine for ``imap`` and ``settings``: ``backend`` "c" (compiled; falls back to NumPy
    with a warning when it cannot be built), "numpy", or "auto" (C where its target test is
    available, else NumPy)."""
    if backend not in ("auto", "c", "numpy"):
        raise ValueError(f"`backend` must be 'auto', 'c' or 'numpy', got {backend!r}")
    if backend == "numpy" or not c_target_supported(settings.target) or not compiled.jit_enabled() \
            or not c_translatable(imap):
        return NumpyEngine(imap, settings)
    source, table_ops = _cached_source(imap)
    lib = _load(source)
    if lib is None:
        return NumpyEngine(imap, settings)
    return CEngine(imap, settings, lib, table_ops, thread_count() if threads is None else int(threads))


_SOURCES: dict[tuple, tuple[str, list[tuple]]] = {}


def _cached_source(imap: Any) -> tuple[str, list[tuple]]:
    """The C source of an interval map, generated once per pair of programs (the programs are
    shared by every vehicle of one structure: :func:`interval_map`)."""
    key = (id(imap.prog_f), id(imap.prog_fj), vector_libm())
    if key not in _SOURCES:
        _SOURCES[key] = generate_source(imap)
    return _SOURCES[key]
