r"""The compiled ball backend: tapes printed as C that calls FLINT's arb functions directly.

python-flint costs about half a microsecond per ball operation from Python; the checker's step
claims need a few hundred operations each, for hundreds of thousands of steps. This module prints
the tapes of :mod:`bvtheory.certificates._tapes` (the map's programs and the connection's) as C
functions calling FLINT's ``arb_*`` functions, adds the step-claim check of
:mod:`bvtheory.certificates._step_claims` written in C, compiles the lot with the project's compile and
cache machinery (:func:`bvtheory.compiled.shared_object_of_source`: keyed by the source, the
flags and the compiler) and links it against the FLINT library python-flint itself loaded (the
wheel bundles it; no headers are shipped, so the few prototypes needed are declared here, every
ball and arf is allocated by FLINT's own ``_arb_vec_init`` / ``_arf_vec_init`` and handled by
pointer only: no struct layout is assumed).

Each operation is the same as in the Python backend (:mod:`bvtheory.certificates._balls`: the
interval products of wide balls, end-value powers, sin and cos from their end values, the
connection's table, the atan2 lift); the arithmetic is arb's, so every result is a ball that
contains the exact value. At load time the compiled programs are checked against the Python
backend on known values (:meth:`CompiledMap.validate`); with no C compiler, no loadable FLINT
library or a failed check, the checker falls back to the Python backend and says so.

Threads: the C functions release the GIL (ctypes), so the cells' steps are checked on all cores
the process may use, one workspace per thread.
"""

from __future__ import annotations

import ctypes
import math
import os
import re
import threading
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from . import _balls as B
from ._ball_map import tapes
from ._tapes import Op, Ref, Tape

#: Compiler flags (no -ffast-math: the C code only calls arb; -O2 is plenty).
#: Compiler flags: -ffp-contract=off (no fused multiply-add: every bound is one correctly rounded
#: operation moved one ulp outwards), no -ffast-math (IEEE semantics, NaN and infinity kept).
CFLAGS = ("-O2", "-fPIC", "-shared", "-ffp-contract=off", "-fno-fast-math", "-frounding-math")
#: Kernel limits, as in the Python backend.
from ._step_claims import STEP_DEPTH, STEP_PIECES  # noqa: E402

_LOCK = threading.Lock()
_WARNED: set[str] = set()


# =============================================================================== the FLINT library


def flint_library() -> Path | None:
    """The FLINT shared library python-flint loaded (from this process's memory map), else the
    one its wheel bundles; None if neither is found."""
    import flint  # noqa: F401 - loads the library

    try:
        for line in Path("/proc/self/maps").read_text().splitlines():
            path = line.split()[-1] if line.split() else ""
            if re.search(r"/libflint[^/]*\.so", path) and os.path.exists(path):
                return Path(path)
    except OSError:
        pass
    import flint as fl

    libs = Path(fl.__file__).resolve().parent.parent / "python_flint.libs"
    found = sorted(libs.glob("libflint*.so*")) if libs.is_dir() else []
    return found[0] if found else None


# =============================================================================== the C runtime

RUNTIME = r"""
/* bvtheory certificate checker: interval programs. + - * / sqrt in IEEE 754 double arithmetic with
   every bound moved one ulp outwards (round-to-nearest is correctly rounded, so the exact result
   lies within); every elementary function by FLINT's arb at the interval's end points (or corners,
   or on a narrow ball), whose results are proved enclosures. Prototypes declared here (no headers). */
#include <stdlib.h>
#include <string.h>
#include <math.h>
#include <stdint.h>
#include <fenv.h>
#if defined(__x86_64__) || defined(__i386__)
#include <xmmintrin.h>
#define HAVE_MXCSR 1
#endif
typedef long slong;
typedef void *arbp;
typedef const void *arbc;
typedef void *arfp;
typedef const void *arfc;
arbp _arb_vec_init(slong n);
void _arb_vec_clear(arbp v, slong n);
arfp _arf_vec_init(slong n);
void _arf_vec_clear(arfp v, slong n);
void arb_set_d(arbp, double);
void arb_set_interval_arf(arbp, arfc, arfc, slong);
void arf_set_d(arfp, double);
void arb_get_lbound_arf(arfp, arbc, slong);
void arb_get_ubound_arf(arfp, arbc, slong);
double arf_get_d(arfc, int);
void arb_exp(arbp, arbc, slong);
void arb_log(arbp, arbc, slong);
void arb_tan(arbp, arbc, slong);
void arb_asin(arbp, arbc, slong);
void arb_acos(arbp, arbc, slong);
void arb_atan(arbp, arbc, slong);
void arb_sinh(arbp, arbc, slong);
void arb_cosh(arbp, arbc, slong);
void arb_tanh(arbp, arbc, slong);
void arb_hypgeom_erf(arbp, arbc, slong);
void arb_sin_cos(arbp, arbp, arbc, slong);
void arb_atan2(arbp, arbc, arbc, slong);
void arb_const_pi(arbp, slong);
void arb_const_e(arbp, slong);
void arb_set_si(arbp, slong);
void arb_div_si(arbp, arbc, slong, slong);

#define PREC 64
#define RND_FLOOR 2
#define RND_CEIL 3
#define AUTO (-1)
#define PRINCIPAL 0
#define PILIFT 1
#define WHOLE 2
#define NARF 4
#define NSCR 8

typedef struct { double lo, hi; } iv;
typedef struct ws_s ws_t;
typedef struct model_s model_t;
typedef void (*prog_fn)(ws_t *, const iv *, iv *);

struct model_s {
  int npar;
  iv *par;           /* parameters (points) */
  iv *cst;           /* constants of every program */
  iv pi, two_pi;
  double ta, th, tb; long tn; int tlev;
  double *tlo[3], *thi[3];   /* the connection's table: [order] -> levels * tn */
};

/* anchors: recent points where arb evaluated sin/cos, atan2 or exp; a nearby point's value follows
   from an anchor's by an addition formula and a short series (no arb call) */
#define NANCH 16
typedef struct { double x; iv s, c; } sc_anchor;
typedef struct { double x, y; iv th; } at_anchor;
typedef struct { double x; iv v; } ex_anchor;

struct ws_s {
  model_t *M;
  arfp f[NARF];      /* scratch arfs and balls, each allocated by FLINT alone */
  arbp s[NSCR];
  int mode, chosen, whole;
  sc_anchor sca[NANCH]; int nsca, isca;
  at_anchor ata[NANCH]; int nata, iata;
  ex_anchor exa[NANCH]; int nexa, iexa;
  long arb_calls;
};

/* ------------------------------------------------------------------ rounding
   x is a result rounded to nearest, within half an ulp of the exact value; moving it by
   |x| 2^-52 (at least one ulp of x) plus 2^-1073 (subnormals) and rounding the move to nearest
   again lands on the far side of the exact value: a bound. Infinite x gives inf (away) or NaN
   (towards the finite side: read as "unknown"). */
static inline double up(double x) { return x + (fabs(x) * 0x1p-52 + 0x1p-1073); }
static inline double dn(double x) { return x - (fabs(x) * 0x1p-52 + 0x1p-1073); }
static const iv NANIV = {NAN, NAN};
static const iv ALL = {-INFINITY, INFINITY};
static inline iv P(double v) { iv r = {v, v}; return r; }
static inline iv I2(double a, double b) { iv r = {a, b}; return r; }
static inline int bad(iv a) { return a.lo != a.lo || a.hi != a.hi; }
static inline int fin(iv a) { return isfinite(a.lo) && isfinite(a.hi); }
static inline double mn(double a, double b) { return a < b ? a : b; }
static inline double mx(double a, double b) { return a > b ? a : b; }

/* the floating-point environment the bounds rely on: round to nearest, no flush to zero */
typedef struct { int round; unsigned int csr; } fpenv_t;
static fpenv_t fp_enter(void) {
  fpenv_t e; e.round = fegetround(); e.csr = 0;
  if (e.round != FE_TONEAREST) fesetround(FE_TONEAREST);
#ifdef HAVE_MXCSR
  e.csr = _mm_getcsr();
  if (e.csr & 0x8040u) _mm_setcsr(e.csr & ~0x8040u);   /* FTZ (bit 15) and DAZ (bit 6) off */
#endif
  return e;
}
static void fp_leave(fpenv_t e) {
  if (e.round != FE_TONEAREST) fesetround(e.round);
#ifdef HAVE_MXCSR
  if (e.csr & 0x8040u) _mm_setcsr(e.csr);
#endif
}

/* ------------------------------------------------------------------ + - * / */
static inline iv iv_add(iv a, iv b) { return I2(dn(a.lo + b.lo), up(a.hi + b.hi)); }
static inline iv iv_sub(iv a, iv b) { return I2(dn(a.lo - b.hi), up(a.hi - b.lo)); }
static inline iv iv_neg(iv a) { return I2(-a.hi, -a.lo); }
/* products and quotients by the signs of the bounds (the exact interval result's ends are
   products of ends; each rounded to nearest and moved one ulp out); infinite or NaN bounds take
   the general path (0 * inf gives the whole line) */
static iv iv_mul_slow(iv a, iv b) {
  if (bad(a) || bad(b)) return NANIV;
  double p1 = a.lo * b.lo, p2 = a.lo * b.hi, p3 = a.hi * b.lo, p4 = a.hi * b.hi;
  if (p1 != p1 || p2 != p2 || p3 != p3 || p4 != p4) return ALL;   /* 0 * inf */
  return I2(dn(mn(mn(p1, p2), mn(p3, p4))), up(mx(mx(p1, p2), mx(p3, p4))));
}
static iv iv_mul(iv a, iv b) {
  /* finite inputs (x - x is 0 exactly for finite x, NaN otherwise): no NaN product, branchless */
  if ((a.lo - a.lo) + (a.hi - a.hi) + (b.lo - b.lo) + (b.hi - b.hi) != 0.0) return iv_mul_slow(a, b);
  double p1 = a.lo * b.lo, p2 = a.lo * b.hi, p3 = a.hi * b.lo, p4 = a.hi * b.hi;
  return I2(dn(mn(mn(p1, p2), mn(p3, p4))), up(mx(mx(p1, p2), mx(p3, p4))));
}
static iv iv_div(iv a, iv b) {
  if (bad(a) || bad(b)) return NANIV;
  if (!(b.lo > 0 || b.hi < 0)) return ALL;
  if (!(fin(a) && fin(b))) {
    double q1 = a.lo / b.lo, q2 = a.lo / b.hi, q3 = a.hi / b.lo, q4 = a.hi / b.hi;
    if (q1 != q1 || q2 != q2 || q3 != q3 || q4 != q4) return ALL;
    return I2(dn(mn(mn(q1, q2), mn(q3, q4))), up(mx(mx(q1, q2), mx(q3, q4))));
  }
  double lo, hi;
  if (b.lo > 0) {
    lo = a.lo >= 0 ? a.lo / b.hi : a.lo / b.lo;
    hi = a.hi >= 0 ? a.hi / b.lo : a.hi / b.hi;
  } else {
    lo = a.hi >= 0 ? a.hi / b.hi : a.hi / b.lo;
    hi = a.lo >= 0 ? a.lo / b.lo : a.lo / b.hi;
  }
  return I2(dn(lo), up(hi));
}
static double pow_dn(double x, unsigned long n) {
  double r = 1.0;
  for (unsigned long i = 0; i < n; i++) r = dn(r * x);
  return r < 0 ? 0 : r;
}
static double pow_up(double x, unsigned long n) {
  double r = 1.0;
  for (unsigned long i = 0; i < n; i++) r = up(r * x);
  return r;
}
static iv iv_pow(iv a, unsigned long n) {            /* x^n, n >= 2 */
  if (bad(a)) return NANIV;
  if (n % 2 == 0) {
    double m = (a.lo > 0) ? a.lo : (a.hi < 0 ? -a.hi : 0.0), M = mx(fabs(a.lo), fabs(a.hi));
    return I2(pow_dn(m, n), pow_up(M, n));
  }
  double lo = a.lo >= 0 ? pow_dn(a.lo, n) : -pow_up(-a.lo, n);
  double hi = a.hi >= 0 ? pow_up(a.hi, n) : -pow_dn(-a.hi, n);
  return I2(lo, hi);
}
static iv iv_sqrt(iv a) {
  if (bad(a) || a.lo < 0) return NANIV;            /* a square root of a negative number: undefined */
  double lo = dn(sqrt(a.lo)); return I2(lo < 0 ? 0 : lo, up(sqrt(a.hi)));
}
static iv iv_abs(iv a) {
  if (bad(a)) return NANIV;
  if (a.lo >= 0) return a;
  if (a.hi <= 0) return iv_neg(a);
  return I2(0.0, mx(-a.lo, a.hi));
}
static inline iv iv_hull(iv a, iv b) { if (bad(a) || bad(b)) return NANIV; return I2(mn(a.lo, b.lo), mx(a.hi, b.hi)); }
static inline iv iv_meet(iv a, iv b) {   /* two enclosures of one number; a kept where b says nothing */
  if (bad(b) || !fin(b)) return (bad(a) || !fin(a)) && !bad(b) ? (bad(a) ? b : I2(mx(a.lo, b.lo), mn(a.hi, b.hi))) : a;
  if (bad(a)) return b;
  double lo = mx(a.lo, b.lo), hi = mn(a.hi, b.hi);
  return lo <= hi ? I2(lo, hi) : a;              /* disjoint: impossible for true enclosures */
}

/* ------------------------------------------------------------------ arb at points */
static inline double lo_d(ws_t *w, arbc x) {
  arb_get_lbound_arf(w->f[0], x, PREC); return arf_get_d(w->f[0], RND_FLOOR);
}
static inline double hi_d(ws_t *w, arbc x) {
  arb_get_ubound_arf(w->f[0], x, PREC); return arf_get_d(w->f[0], RND_CEIL);
}
static void set_ball(ws_t *w, arbp z, iv a) {
  if (a.lo == a.hi) { arb_set_d(z, a.lo); return; }
  arf_set_d(w->f[1], a.lo); arf_set_d(w->f[2], a.hi); arb_set_interval_arf(z, w->f[1], w->f[2], PREC);
}
static inline iv get_iv(ws_t *w, arbc z) { return I2(lo_d(w, z), hi_d(w, z)); }
/* an interval narrow enough that arb's midpoint-radius enclosure of f over it is as tight as the
   end values would give (its second-order excess is below the double rounding) */
static inline int narrow(iv a) { return a.hi - a.lo <= 1e-9 * (1.0 + mx(fabs(a.lo), fabs(a.hi))); }
typedef void (*afn)(arbp, arbc, slong);
static iv mono(ws_t *w, afn f, iv x, int increasing) {
  if (bad(x)) return NANIV;
  if (!fin(x)) return ALL;
  arbp t = w->s[0];
  if (narrow(x)) { set_ball(w, t, x); f(t, t, PREC); return get_iv(w, t); }
  arb_set_d(t, x.lo); f(t, t, PREC); iv a = get_iv(w, t);
  arb_set_d(t, x.hi); f(t, t, PREC); iv b = get_iv(w, t);
  return increasing ? I2(a.lo, b.hi) : I2(b.lo, a.hi);
}
static iv exp_pt(ws_t *w, double x);
static iv iv_exp(ws_t *w, iv x) {
  if (bad(x)) return NANIV;
  if (!fin(x)) return (x.hi == INFINITY) ? I2(x.lo == -INFINITY ? 0.0 : exp_pt(w, x.lo).lo, INFINITY)
                                         : I2(0.0, exp_pt(w, x.hi).hi);
  if (x.lo == x.hi) return exp_pt(w, x.lo);
  return I2(exp_pt(w, x.lo).lo, exp_pt(w, x.hi).hi);
}
static iv iv_log(ws_t *w, iv x) { if (!(x.lo > 0)) return NANIV; return mono(w, arb_log, x, 1); }
static iv iv_atan(ws_t *w, iv x) { return mono(w, arb_atan, x, 1); }
static iv iv_tanh(ws_t *w, iv x) { return mono(w, arb_tanh, x, 1); }
static iv iv_erf(ws_t *w, iv x) { return mono(w, arb_hypgeom_erf, x, 1); }
static iv iv_sinh(ws_t *w, iv x) { return mono(w, arb_sinh, x, 1); }
static iv iv_asin(ws_t *w, iv x) { if (!(x.lo >= -1 && x.hi <= 1)) return NANIV; return mono(w, arb_asin, x, 1); }
static iv iv_acos(ws_t *w, iv x) { if (!(x.lo >= -1 && x.hi <= 1)) return NANIV; return mono(w, arb_acos, x, 0); }
static iv iv_cosh(ws_t *w, iv x) {
  if (bad(x)) return NANIV;
  if (x.lo >= 0) return mono(w, arb_cosh, x, 1);
  if (x.hi <= 0) return mono(w, arb_cosh, x, 0);
  iv a = mono(w, arb_cosh, P(x.lo), 1), b = mono(w, arb_cosh, P(x.hi), 1);
  return I2(1.0, mx(a.hi, b.hi));
}
static iv iv_tan(ws_t *w, iv x) {
  if (bad(x) || !fin(x)) return bad(x) ? NANIV : ALL;
  /* a pole (k + 1/2) pi in the interval, with a margin above the rounding of the double k pi */
  double k = floor(x.lo / M_PI - 0.5) + 1, e = (k + 0.5) * M_PI, m = 1e-14 * (1 + fabs(e));
  if (e <= x.hi + m) return ALL;
  return mono(w, arb_tan, x, 1);
}

/* Taylor polynomials at a point 0 <= x <= SMALL by Horner's rule on interval coefficients 1/k!
   (each an enclosure of the rational), plus a bound of the rest: the series of sin, cos and atan
   alternate with decreasing terms there, so the rest is at most the first omitted term. */
#define SMALL 0.1
static iv INV_FACT[24];       /* enclosures of 1/k! */
static iv INV_ODD[24];        /* enclosures of 1/(2k+1) */
static int series_ready = 0;
static void series_init(void) {
  if (series_ready) return;
  iv f = P(1.0);
  INV_FACT[0] = P(1.0);
  for (int k = 1; k < 24; k++) { f = iv_div(f, P((double)k)); INV_FACT[k] = f; }
  for (int k = 0; k < 24; k++) INV_ODD[k] = iv_div(P(1.0), P((double)(2 * k + 1)));
  series_ready = 1;
}
/* the series on an interval x in [0, SMALL] (x is the enclosure of an exact difference, an ulp or
   so wide): Horner in interval arithmetic, plus the first omitted term bounded linearly in x
   (x^11/11! <= x 0.1^10/11!, x^10/10! <= x^2 0.1^8/10!, t^21/21 <= t 0.1^20/21 for x, t <= 0.1) */
/* terms: the fewest n (1..9) with h^(2n) <= 1e-17 for h = x.hi <= SMALL; the first omitted term of
   the sin, cos and atan series is then at most x 1e-17 / (2n+1)! resp. x^2 ... (bounded here by
   x * h^(2n) and x^2 * h^(2n-2), which exceed those terms) */
static int series_terms(double h, double *pw) {
  double h2 = h * h, p = h2;
  int n = 1;
  while (p > 1e-17 && n < 9) { p = up(p * h2); n++; }
  *pw = up(p);                 /* >= h^(2n) */
  return n;
}
static iv series_sin(iv x) {  /* sum_{k<n} (-1)^k x^(2k+1)/(2k+1)!, rest < x h^(2n)/(2n+1)! <= x h^(2n) */
  double pw; int n = series_terms(x.hi, &pw);
  iv x2 = iv_mul(x, x), p = INV_FACT[2 * n - 1];
  for (int k = 2 * n - 3; k >= 1; k -= 2) p = iv_sub(INV_FACT[k], iv_mul(p, x2));
  p = iv_mul(p, x);
  double r = up(x.hi * pw);
  return I2(dn(p.lo - r), up(p.hi + r));
}
static iv series_cos(iv x) {  /* sum_{k<n} (-1)^k x^(2k)/(2k)!, rest < h^(2n)/(2n)! <= h^(2n) */
  double pw; int n = series_terms(x.hi, &pw);
  iv x2 = iv_mul(x, x), p = INV_FACT[2 * n - 2];
  for (int k = 2 * n - 4; k >= 0; k -= 2) p = iv_sub(INV_FACT[k], iv_mul(p, x2));
  double r = pw;
  return I2(dn(p.lo - r), up(p.hi + r));
}
static iv series_atan(iv t) { /* sum_{k<n} (-1)^k t^(2k+1)/(2k+1), rest < t h^(2n)/(2n+1) <= t h^(2n) */
  double pw; int n = series_terms(t.hi, &pw);
  iv t2 = iv_mul(t, t), p = INV_ODD[n - 1];
  for (int k = n - 2; k >= 0; k--) p = iv_sub(INV_ODD[k], iv_mul(p, t2));
  p = iv_mul(p, t);
  double r = up(t.hi * pw);
  return I2(dn(p.lo - r), up(p.hi + r));
}
/* exp of a point |x| <= SMALL: sum_k x^k / k!, 12 terms; for x >= 0 the rest is at most
   x^13 / 13! e^x < 2 x^13 / 13! (positive terms), for x < 0 the series alternates */
static iv series_exp(iv x) {     /* 1 + x + ... + x^12/12!, rest below 2 |x|^13/13! <= |x| 3.3e-22 (|x| <= 0.1) */
  iv p = INV_FACT[12];
  for (int k = 11; k >= 0; k--) p = iv_add(iv_mul(p, x), INV_FACT[k]);
  double r = up(mx(fabs(x.lo), fabs(x.hi)) * 3.3e-22);
  return I2(dn(p.lo - r), up(p.hi + r));
}

/* sin and cos over an interval w in [0, SMALL]: sin increases, cos decreases there */
static void small_sincos(iv w, iv *s, iv *c) {
  iv x = I2(mx(w.lo, 0.0), w.hi);
  *s = series_sin(x);
  iv cc = series_cos(x);
  *c = I2(cc.lo, mn(cc.hi, 1.0));
}
/* atan over an interval t with |t| <= SMALL (increasing, odd) */
static iv small_atan(iv t) {
  if (t.lo >= 0) return series_atan(t);
  if (t.hi <= 0) return iv_neg(series_atan(iv_neg(t)));
  return I2(-series_atan(I2(0.0, -t.lo)).hi, series_atan(I2(0.0, t.hi)).hi);
}

/* sin, cos of x + d from those of x, d an interval with |d| <= SMALL (the addition formulas) */
static void shift_sincos(iv sx, iv cx, iv d, iv *s, iv *c) {
  iv sw, cw;
  if (d.lo >= 0) small_sincos(d, &sw, &cw);
  else if (d.hi <= 0) { small_sincos(iv_neg(d), &sw, &cw); sw = iv_neg(sw); }
  else {
    iv s1, c1, s2, c2;
    small_sincos(I2(0.0, d.hi), &s1, &c1); small_sincos(I2(0.0, -d.lo), &s2, &c2);
    sw = I2(-s2.hi, s1.hi); cw = I2(mn(c1.lo, c2.lo), 1.0);
  }
  iv rs = iv_add(iv_mul(sx, cw), iv_mul(cx, sw)), rc = iv_sub(iv_mul(cx, cw), iv_mul(sx, sw));
  *s = I2(mx(rs.lo, -1.0), mn(rs.hi, 1.0));
  *c = I2(mx(rc.lo, -1.0), mn(rc.hi, 1.0));
}
/* sin and cos of a point: from a nearby anchor, else by arb (which becomes an anchor) */
static void sincos_pt(ws_t *w, double x, iv *s, iv *c) {
  for (int j = 0; j < w->nsca; j++) {
    sc_anchor *A = &w->sca[(w->isca - 1 - j + 2 * NANCH) % NANCH];
    double d = x - A->x;
    if (fabs(d) <= SMALL) {
      if (d == 0) { *s = A->s; *c = A->c; return; }
      shift_sincos(A->s, A->c, I2(dn(d), up(d)), s, c);
      return;
    }
  }
  arbp a = w->s[0], b = w->s[1];
  arb_set_d(a, x); arb_sin_cos(a, b, a, PREC); w->arb_calls++;
  *s = get_iv(w, a); *c = get_iv(w, b);
  sc_anchor *A = &w->sca[w->isca]; A->x = x; A->s = *s; A->c = *c;
  w->isca = (w->isca + 1) % NANCH; if (w->nsca < NANCH) w->nsca++;
}
static iv exp_pt(ws_t *w, double x) {
  if (x != x) return NANIV;
  for (int i = 0; i < w->nexa; i++) {
    double d = x - w->exa[i].x;
    if (fabs(d) <= SMALL) {
      if (d == 0) return w->exa[i].v;
      iv e = series_exp(I2(dn(d), up(d)));          /* the exact difference lies in [dn(d), up(d)] */
      iv r = iv_mul(w->exa[i].v, e);
      return I2(mx(r.lo, 0.0), r.hi);
    }
  }
  arbp a = w->s[0];
  arb_set_d(a, x); arb_exp(a, a, PREC); w->arb_calls++;
  iv v = get_iv(w, a);
  if (!(x > -700 && x < 700)) return v;          /* no anchor near under/overflow */
  ex_anchor *A = &w->exa[w->iexa]; A->x = x; A->v = v;
  w->iexa = (w->iexa + 1) % NANCH; if (w->nexa < NANCH) w->nexa++;
  return v;
}

/* sin and cos from the end values and +-1 at every extremum the interval may hold; the upper end's
   values from the lower end's by the addition formulas where the interval is at most SMALL wide */
static void iv_sincos(ws_t *w, iv *s, iv *c, iv x) {
  if (bad(x)) { *s = *c = NANIV; return; }
  if (!fin(x) || x.hi - x.lo >= 8.0) { *s = *c = I2(-1, 1); return; }
  iv sl, cl, sh, ch;
  sincos_pt(w, x.lo, &sl, &cl);
  if (x.lo == x.hi) { *s = sl; *c = cl; return; }
  iv wv = I2(dn(x.hi - x.lo), up(x.hi - x.lo));
  if (wv.hi <= SMALL) shift_sincos(sl, cl, wv, &sh, &ch);
  else sincos_pt(w, x.hi, &sh, &ch);
  iv so = iv_hull(sl, sh), co = iv_hull(cl, ch);
  long k0 = (long)floor(x.lo / M_PI) - 1, k1 = (long)ceil(x.hi / M_PI) + 1;
  for (long k = k0; k <= k1; k++) {
    double v = (k % 2 == 0) ? 1.0 : -1.0;
    double es = ((double)k + 0.5) * M_PI, ec = (double)k * M_PI;
    double ms = 1e-14 * (1 + fabs(es)), mc = 1e-14 * (1 + fabs(ec));
    if (es >= x.lo - ms && es <= x.hi + ms) so = iv_hull(so, P(v));
    if (ec >= x.lo - mc && ec <= x.hi + mc) co = iv_hull(co, P(v));
  }
  *s = I2(mx(so.lo, -1.0), mn(so.hi, 1.0));
  *c = I2(mx(co.lo, -1.0), mn(co.hi, 1.0));
}

/* the angle of (x2, y2) from that of (x1, y1) (angle th1): th1 + atan(t), t = (x1 y2 - y1 x2) /
   (x1 x2 + y1 y2), where the angle between them is below 90 degrees and t small; 0 if not */
static int angle_from(double x1, double y1, iv th1, double x2, double y2, iv *out) {
  double dd = x1 * x2 + y1 * y2, nn = x1 * y2 - y1 * x2;      /* a float pre-test, then rigorously */
  if (!(dd > 0) || !(fabs(nn) < 0.09 * dd)) return 0;
  iv num = iv_sub(iv_mul(P(x1), P(y2)), iv_mul(P(y1), P(x2)));
  iv den = iv_add(iv_mul(P(x1), P(x2)), iv_mul(P(y1), P(y2)));
  if (!(den.lo > 0)) return 0;
  iv t = iv_div(num, den);
  if (!(t.lo >= -SMALL && t.hi <= SMALL)) return 0;
  *out = iv_add(th1, small_atan(t));
  return 1;
}
/* the principal atan2(y, x) of a point: from a nearby anchor (the result kept inside (-pi, pi), the
   principal branch), else by arb (which becomes an anchor) */
static iv atan2_pt(ws_t *w, double y, double x) {
  for (int j = 0; j < w->nata; j++) {                 /* the most recent anchor first */
    at_anchor *A = &w->ata[(w->iata - 1 - j + 2 * NANCH) % NANCH];
    if (A->x == x && A->y == y) return A->th;
    iv th;
    if (angle_from(A->x, A->y, A->th, x, y, &th) && th.lo > -3.141592653589793 && th.hi < 3.141592653589793)
      return th;
  }
  arbp a = w->s[0], b = w->s[1];
  arb_set_d(a, y); arb_set_d(b, x); arb_atan2(a, a, b, PREC); w->arb_calls++;
  iv th = get_iv(w, a);
  at_anchor *A = &w->ata[w->iata]; A->x = x; A->y = y; A->th = th;
  w->iata = (w->iata + 1) % NANCH; if (w->nata < NANCH) w->nata++;
  return th;
}
/* atan2(y, x) on the principal branch over a box that misses the branch cut: the extremes lie at
   corners (the angle is monotone along every edge of a rectangle that misses the origin) */
static iv atan2_box(ws_t *w, iv y, iv x) {
  if (x.lo > 0) {   /* right half plane: increasing in y / x; the extremes at two corners */
    double x1 = y.lo >= 0 ? x.hi : x.lo, y1 = y.lo, x2 = y.hi >= 0 ? x.lo : x.hi, y2 = y.hi;
    iv lo = atan2_pt(w, y1, x1), hi;
    if (x1 == x2 && y1 == y2) return lo;
    if (angle_from(x1, y1, lo, x2, y2, &hi)) return I2(lo.lo, hi.hi);   /* the second from the first */
    hi = atan2_pt(w, y2, x2);
    return I2(lo.lo, hi.hi);
  }
  iv r = atan2_pt(w, y.lo, x.lo);
  r = iv_hull(r, atan2_pt(w, y.lo, x.hi));
  r = iv_hull(r, atan2_pt(w, y.hi, x.lo));
  r = iv_hull(r, atan2_pt(w, y.hi, x.hi));
  return r;
}
static iv iv_atan2(ws_t *w, iv y, iv x) {          /* the principal atan2 of a user expression */
  if (bad(x) || bad(y) || !fin(x) || !fin(y)) return bad(x) || bad(y) ? NANIV : I2(-w->M->pi.hi, w->M->pi.hi);
  if (!(x.lo > 0 || y.lo > 0 || y.hi < 0)) return I2(-w->M->pi.hi, w->M->pi.hi);   /* meets the cut */
  return atan2_box(w, y, x);
}
static iv iv_ang(ws_t *w, iv x, iv y) {            /* Ang(X, Y) = atan2(Y, X) on the evaluation's lift */
  if (bad(x) || bad(y)) return NANIV;
  int mode = w->mode;
  if (mode == AUTO) {
    if (!fin(x) || !fin(y)) mode = WHOLE;
    else if (x.lo > 0 || y.lo > 0 || y.hi < 0) mode = PRINCIPAL;
    else if (x.hi < 0) mode = PILIFT;
    else mode = WHOLE;
    if (mode > w->chosen) w->chosen = mode;
  }
  if (mode == PRINCIPAL) return atan2_box(w, y, x);
  if (mode == PILIFT) return iv_add(iv_atan(w, iv_div(y, x)), w->M->pi);
  w->whole = 1;
  return I2(-w->M->pi.hi, w->M->pi.hi);
}
static iv iv_hyp(iv x, iv y) {
  iv s = iv_add(iv_pow(x, 2), iv_pow(y, 2));
  if (bad(s)) return NANIV;
  double lo = s.lo < 0 ? 0.0 : s.lo;
  double r = dn(sqrt(lo));
  return I2(r < 0 ? 0 : r, up(sqrt(s.hi)));
}
static iv iv_powr(ws_t *w, iv x, iv y) { return iv_exp(w, iv_mul(y, iv_log(w, x))); }
static iv tab_eval(ws_t *w, int order, iv x);
"""

TABLE_C = r"""
static iv tab_eval(ws_t *w, int order, iv x) {
  model_t *M = w->M;
  iv d;
  DIRECT[order](w, &x, &d);
  if (bad(x) || !fin(x) || M->tn == 0) return d;
  if (!(x.lo >= M->ta && x.hi <= M->tb) || x.hi - x.lo < TABLE_NARROW * M->th) return d;
  long j0 = (long)floor((x.lo - M->ta) / M->th) - 1, j1 = (long)floor((x.hi - M->ta) / M->th) + 1;
  if (j0 < 0) j0 = 0;
  if (j1 > M->tn - 1) j1 = M->tn - 1;
  long len = j1 - j0 + 1; int k = 0;
  while ((2L << k) <= len) k++;
  long j = j1 - (1L << k) + 1;
  double *L = M->tlo[order] + (size_t)k * M->tn, *H = M->thi[order] + (size_t)k * M->tn;
  iv t = I2(mn(L[j0], L[j]), mx(H[j0], H[j]));
  if (!fin(t)) return d;
  return iv_meet(t, d);
}
"""

KERNEL_C = r"""
/* ------------------------------------------------------------------ models, workspaces, tables */
EXPORT void *bvc_model_new(const double *par, int npar) {
  model_t *M = (model_t *)calloc(1, sizeof(model_t));
  M->npar = npar;
  M->par = (iv *)calloc(npar > 0 ? npar : 1, sizeof(iv));
  for (int i = 0; i < npar; i++) M->par[i] = P(par[i]);
  M->cst = (iv *)calloc(NCST > 0 ? NCST : 1, sizeof(iv));
  M->pi = I2(3.141592653589793, 3.1415926535897936);                /* the float pi < pi < its successor */
  M->two_pi = I2(6.283185307179586, 6.283185307179587);
  ws_t *w = (ws_t *)bvc_ws_new(M);
  init_constants(M, w);
  bvc_ws_free(w);
  return M;
}

EXPORT void bvc_model_free(void *m) {
  model_t *M = (model_t *)m;
  if (!M) return;
  free(M->par); free(M->cst);
  for (int k = 0; k < 3; k++) { free(M->tlo[k]); free(M->thi[k]); }
  free(M);
}

EXPORT void *bvc_ws_new(void *m) {
  series_init();
  ws_t *w = (ws_t *)calloc(1, sizeof(ws_t));
  w->M = (model_t *)m;
  for (int i = 0; i < NARF; i++) w->f[i] = _arf_vec_init(1);
  for (int i = 0; i < NSCR; i++) w->s[i] = _arb_vec_init(1);
  w->mode = AUTO;
  return w;
}

EXPORT void bvc_ws_free(void *p) {
  ws_t *w = (ws_t *)p;
  if (!w) return;
  for (int i = 0; i < NARF; i++) _arf_vec_clear(w->f[i], 1);
  for (int i = 0; i < NSCR; i++) _arb_vec_clear(w->s[i], 1);
  free(w);
}

/* the connection's table: pieces [a + j h, a + (j + 1) h], j < n; enclosures of F, F', F'' (each
   on its piece B with midpoint m: F^(k)(B) met with F^(k)(m) + F^(k+1)(B) (B - m)) */
EXPORT int bvc_table(void *m, void *p, double a, double h, long n) {
  model_t *M = (model_t *)m; ws_t *w = (ws_t *)p;
  fpenv_t fe = fp_enter();
  int lev = 1; while ((2L << (lev - 1)) <= n) lev++;
  M->ta = a; M->th = h; M->tn = 0; M->tb = a + (double)n * h; M->tlev = lev;
  for (int k = 0; k < 3; k++) {
    M->tlo[k] = (double *)malloc(sizeof(double) * (size_t)lev * (size_t)n);
    M->thi[k] = (double *)malloc(sizeof(double) * (size_t)lev * (size_t)n);
    if (!M->tlo[k] || !M->thi[k]) { fp_leave(fe); return 1; }
  }
  for (long j = 0; j < n; j++) {
    double x0 = a + (double)j * h, x1 = a + (double)(j + 1) * h, xm = 0.5 * (x0 + x1);
    iv B = I2(x0, x1), mid = P(xm), v[3], mv[2];
    for (int k = 0; k < 3; k++) DIRECT[k](w, &B, &v[k]);
    for (int k = 0; k < 2; k++) DIRECT[k](w, &mid, &mv[k]);
    for (int k = 0; k < 3; k++) {
      iv t = v[k];
      if (k < 2 && fin(v[k + 1])) t = iv_meet(t, iv_add(mv[k], iv_mul(v[k + 1], iv_sub(B, mid))));
      M->tlo[k][j] = (t.lo == t.lo) ? t.lo : -INFINITY;
      M->thi[k][j] = (t.hi == t.hi) ? t.hi : INFINITY;
    }
  }
  for (int k = 0; k < 3; k++) {
    for (int l = 1; l < lev; l++) {
      long s = 1L << (l - 1);
      double *pl = M->tlo[k] + (size_t)(l - 1) * n, *ph = M->thi[k] + (size_t)(l - 1) * n;
      double *ql = M->tlo[k] + (size_t)l * n, *qh = M->thi[k] + (size_t)l * n;
      for (long i = 0; i < n; i++) {
        ql[i] = pl[i]; qh[i] = ph[i];
        if (i + s < n) { if (pl[i + s] < ql[i]) ql[i] = pl[i + s]; if (ph[i + s] > qh[i]) qh[i] = ph[i + s]; }
      }
    }
  }
  M->tn = n;
  fp_leave(fe);
  return 0;
}

EXPORT long bvc_ws_arb_calls(void *p) { return ((ws_t *)p)->arb_calls; }

EXPORT int bvc_table_get(void *m, int order, double *lo, double *hi) {
  model_t *M = (model_t *)m;
  for (long j = 0; j < M->tn; j++) { lo[j] = M->tlo[order][j]; hi[j] = M->thi[order][j]; }
  return 0;
}

/* one program on n boxes (n x n_in bounds): outputs (n x n_out bounds); flags[r]: bit 0 the lift
   was the whole circle, bits 1-2 the lift chosen */
EXPORT int bvc_eval(void *p, int prog, int mode, long n, const double *lo, const double *hi, double *olo, double *ohi,
                    int *flags) {
  ws_t *w = (ws_t *)p;
  fpenv_t fe = fp_enter();
  int nin = PROG_NIN[prog], nout = PROG_NOUT[prog];
  iv in[8], out[64];
  for (long r = 0; r < n; r++) {
    for (int i = 0; i < nin; i++) in[i] = I2(lo[r * nin + i], hi[r * nin + i]);
    w->mode = mode; w->chosen = (mode == AUTO ? PRINCIPAL : mode); w->whole = (mode == WHOLE);
    PROGS[prog](w, in, out);
    for (int i = 0; i < nout; i++) { olo[r * nout + i] = out[i].lo; ohi[r * nout + i] = out[i].hi; }
    flags[r] = w->whole | (w->chosen << 1);
  }
  fp_leave(fe);
  return 0;
}

/* ------------------------------------------------------------------ the step claims */
#define D DIM
#define PA (DIM - 1)
typedef struct { const double *Elo, *Ehi, *c, *A, *Rlo, *Rhi; int mv; } claim_t;
typedef struct { int code, coord; double lo, hi, clo, chi; } why_t;
/* codes: 1 E_j claim, 2 R_j claim, 3 A_j singular, 4 no mean-value form for a frame claim,
   5 image not finite, 6 refuted, 7 piece budget */

/* the map's interval program on a box: both forms' enclosures met; values Y, Jacobian J (row major) */
static void image_jac(ws_t *w, const iv *H, iv *Y, iv *J, int mode) {
  iv out[2 * (D + D * D)];
  w->mode = mode; w->chosen = (mode == AUTO ? PRINCIPAL : mode); w->whole = (mode == WHOLE);
  PROGS[1](w, H, out);
  int nw = D + D * D;
  for (int i = 0; i < D; i++) Y[i] = iv_meet(out[i], out[nw + i]);
  if (J) for (int i = 0; i < D * D; i++) J[i] = iv_meet(out[D + i], out[nw + D + i]);
}
static void plain_at(ws_t *w, const iv *z, iv *out, int mode) {
  w->mode = mode; w->chosen = (mode == AUTO ? PRINCIPAL : mode); w->whole = (mode == WHOLE);
  PROGS[0](w, z, out);
}
static inline int inside(iv x, double lo, double hi) { return x.lo >= lo && x.hi <= hi; }
static inline int outside(iv x, double lo, double hi) { return x.hi < lo || x.lo > hi; }
static inline iv mid_iv(iv a) { double m = 0.5 * a.lo + 0.5 * a.hi; return P(m); }

/* an enclosure of the exact inverse of the float matrix A by cofactors; 1 where det may be 0 */
static int inverse(iv *Ai, const double *A) {
#if DIM == 2
  iv det = iv_sub(iv_mul(P(A[0]), P(A[3])), iv_mul(P(A[1]), P(A[2])));
  if (!(det.lo > 0 || det.hi < 0) || !fin(det)) return 1;
  Ai[0] = iv_div(P(A[3]), det); Ai[3] = iv_div(P(A[0]), det);
  Ai[1] = iv_neg(iv_div(P(A[1]), det)); Ai[2] = iv_neg(iv_div(P(A[2]), det));
#else
  iv cof[9];
  for (int i = 0; i < 3; i++) for (int j = 0; j < 3; j++) {
    int i1 = (i + 1) % 3, i2 = (i + 2) % 3, j1 = (j + 1) % 3, j2 = (j + 2) % 3;
    cof[i * 3 + j] = iv_sub(iv_mul(P(A[i1 * 3 + j1]), P(A[i2 * 3 + j2])), iv_mul(P(A[i1 * 3 + j2]), P(A[i2 * 3 + j1])));
  }
  iv det = iv_add(iv_add(iv_mul(P(A[0]), cof[0]), iv_mul(P(A[1]), cof[1])), iv_mul(P(A[2]), cof[2]));
  if (!(det.lo > 0 || det.hi < 0) || !fin(det)) return 1;
  for (int i = 0; i < 3; i++) for (int j = 0; j < 3; j++) Ai[i * 3 + j] = iv_div(cof[j * 3 + i], det);
#endif
  return 0;
}

typedef struct { const iv *E; const double *c, *A; const iv *Ai; const claim_t *cl; } step_t;

/* one piece U of the previous frame box: 0 if its image fits the claim, 1 if not (why filled) */
static int piece(ws_t *w, const step_t *st, const iv *U, int top, why_t *why) {
  const claim_t *cl = st->cl;
  const double *c = st->c, *A = st->A;
  iv Z[D], m[D], H[D], DD[D], Y[D], fm[D], J[D * D], JA[D * D], Ys[D];
  for (int i = 0; i < D; i++) {
    iv z = P(c[i]);
    for (int k = 0; k < D; k++) z = iv_add(z, iv_mul(P(A[i * D + k]), U[k]));
    Z[i] = I2(mx(z.lo, st->E[i].lo), mn(z.hi, st->E[i].hi));
    if (Z[i].lo > Z[i].hi) return 0;            /* the piece holds no point of E_{j-1}: nothing to check */
  }
  if (top) {
    for (int i = 0; i < D; i++) { m[i] = P(c[i]); DD[i] = U[i]; }
  } else {
    iv mu[D];
    for (int k = 0; k < D; k++) { mu[k] = mid_iv(U[k]); DD[k] = iv_sub(U[k], mu[k]); }
    for (int i = 0; i < D; i++) {
      iv z = P(c[i]);
      for (int k = 0; k < D; k++) z = iv_add(z, iv_mul(P(A[i * D + k]), mu[k]));
      m[i] = z;
    }
  }
  for (int i = 0; i < D; i++) H[i] = iv_hull(Z[i], m[i]);
  image_jac(w, H, Y, J, AUTO);
  int use_mv = !w->whole, chosen = w->chosen;
  for (int i = 0; i < D * D && use_mv; i++) if (!fin(J[i])) use_mv = 0;
  if (use_mv) {
    plain_at(w, m, fm, chosen);
    for (int i = 0; i < D; i++) if (!fin(fm[i])) use_mv = 0;
  }
  if (use_mv) {
    for (int i = 0; i < D; i++) for (int j = 0; j < D; j++) {
      iv s = P(0.0);
      for (int k = 0; k < D; k++) s = iv_add(s, iv_mul(J[i * D + k], P(A[k * D + j])));
      JA[i * D + j] = s;
    }
    for (int i = 0; i < D; i++) {
      iv s = fm[i];
      for (int k = 0; k < D; k++) s = iv_add(s, iv_mul(JA[i * D + k], DD[k]));
      Y[i] = iv_meet(Y[i], s);
    }
  } else {
    if (cl->mv) { why->code = 4; why->coord = -1; return 1; }
    iv Yb[D];
    image_jac(w, Z, Yb, NULL, AUTO);
    for (int i = 0; i < D; i++) Y[i] = iv_meet(Y[i], Yb[i]);
  }
  for (int i = 0; i < D; i++) if (!fin(Y[i])) { why->code = 5; why->coord = i; return 1; }
  double ref = cl->mv ? cl->c[PA] : 0.5 * (cl->Elo[PA] + cl->Ehi[PA]);
  long s0 = lround((ref - (0.5 * Y[PA].lo + 0.5 * Y[PA].hi)) / (2 * M_PI));
  long shifts[3] = {s0, s0 - 1, s0 + 1};
  for (int si = 0; si < 3; si++) {
    iv sh = iv_mul(w->M->two_pi, P((double)shifts[si]));
    for (int i = 0; i < D; i++) Ys[i] = Y[i];
    Ys[PA] = iv_add(Ys[PA], sh);
    if (cl->mv) {
      iv fs[D], Rp[D], G[D * D];
      for (int i = 0; i < D; i++) fs[i] = iv_sub(i == PA ? iv_add(fm[i], sh) : fm[i], P(cl->c[i]));
      for (int i = 0; i < D; i++) for (int j = 0; j < D; j++) {
        iv s = P(0.0);
        for (int k = 0; k < D; k++) s = iv_add(s, iv_mul(st->Ai[i * D + k], JA[k * D + j]));
        G[i * D + j] = s;
      }
      int badc = -1;
      for (int i = 0; i < D; i++) {
        iv s = P(0.0);
        for (int k = 0; k < D; k++)
          s = iv_add(s, iv_add(iv_mul(st->Ai[i * D + k], fs[k]), iv_mul(G[i * D + k], DD[k])));
        Rp[i] = s;
        if (badc < 0 && !inside(s, cl->Rlo[i], cl->Rhi[i])) badc = i;
      }
      if (badc >= 0) {
        if (si == 0) { why->code = 2; why->coord = badc; why->lo = Rp[badc].lo; why->hi = Rp[badc].hi;
                       why->clo = cl->Rlo[badc]; why->chi = cl->Rhi[badc]; }
        continue;
      }
      for (int i = 0; i < D; i++) {
        iv s = P(cl->c[i]);
        for (int k = 0; k < D; k++) s = iv_add(s, iv_mul(P(cl->A[i * D + k]), Rp[k]));
        Ys[i] = iv_meet(Ys[i], s);
      }
    }
    int badc = -1;
    for (int i = 0; i < D && badc < 0; i++) {
      if (i == PA && cl->Ehi[i] - cl->Elo[i] >= 2 * M_PI) continue;
      if (!inside(Ys[i], cl->Elo[i], cl->Ehi[i])) badc = i;
    }
    if (badc < 0) return 0;
    if (si == 0) { why->code = 1; why->coord = badc; why->lo = Ys[badc].lo; why->hi = Ys[badc].hi;
                   why->clo = cl->Elo[badc]; why->chi = cl->Ehi[badc]; }
  }
  return 1;
}

/* the piece's midpoint, if it lies in E_{j-1}, maps outside the claim on every lift: refuted */
static int refute(ws_t *w, const step_t *st, const iv *U, why_t *why) {
  const claim_t *cl = st->cl;
  iv z[D], fz[D];
  for (int i = 0; i < D; i++) {
    iv s = P(st->c[i]);
    for (int k = 0; k < D; k++) s = iv_add(s, iv_mul(P(st->A[i * D + k]), mid_iv(U[k])));
    if (!inside(s, st->E[i].lo, st->E[i].hi)) return 0;
    z[i] = s;
  }
  image_jac(w, z, fz, NULL, AUTO);
  if (w->whole) return 0;
  for (int i = 0; i < D; i++) if (!fin(fz[i])) return 0;
  long s0 = lround((0.5 * (cl->Elo[PA] + cl->Ehi[PA]) - (0.5 * fz[PA].lo + 0.5 * fz[PA].hi)) / (2 * M_PI));
  for (long s = s0 - 2; s <= s0 + 2; s++) {
    iv fs[D];
    int out = 0;
    for (int i = 0; i < D; i++) {
      fs[i] = i == PA ? iv_add(fz[i], iv_mul(w->M->two_pi, P((double)s))) : fz[i];
      if (outside(fs[i], cl->Elo[i], cl->Ehi[i])) out = 1;
    }
    if (!out && cl->mv) {
      for (int i = 0; i < D; i++) {
        iv v = P(0.0);
        for (int k = 0; k < D; k++) v = iv_add(v, iv_mul(st->Ai[i * D + k], iv_sub(fs[k], P(cl->c[k]))));
        if (outside(v, cl->Rlo[i], cl->Rhi[i])) out = 1;
      }
    }
    if (!out) return 0;
  }
  why->code = 6; why->coord = PA; why->lo = fz[PA].lo; why->hi = fz[PA].hi;
  why->clo = z[0].lo; why->chi = z[PA].lo;
  return 1;
}

/* outcome of one step: 0 ok, 1 failed, 2 refuted */
static int check_step(ws_t *w, const double *pEl, const double *pEh, const double *pc, const double *pA,
                      const double *pRl, const double *pRh, int pmv, const claim_t *cl, why_t *why, long *pieces) {
  iv E[D], Ai[D * D], stack[(STEP_DEPTH + 2) * D];
  int depth[STEP_DEPTH + 2];
  double c[D], A[D * D];
  for (int i = 0; i < D; i++) E[i] = I2(pEl[i], pEh[i]);
  if (pmv) {
    for (int i = 0; i < D; i++) { c[i] = pc[i]; stack[i] = I2(pRl[i], pRh[i]); }
    for (int i = 0; i < D * D; i++) A[i] = pA[i];
  } else {        /* the box frame: c the midpoint, A = I, R = E - c */
    for (int i = 0; i < D; i++) { c[i] = 0.5 * pEl[i] + 0.5 * pEh[i]; stack[i] = iv_sub(E[i], P(c[i])); }
    for (int i = 0; i < D * D; i++) A[i] = (i % (D + 1) == 0) ? 1.0 : 0.0;
  }
  if (cl->mv && inverse(Ai, cl->A)) { why->code = 3; why->coord = -1; return 1; }
  step_t st = {E, c, A, Ai, cl};
  int sp = 0; depth[0] = 0;
  long n = 0;
  while (sp >= 0) {
    iv *U = stack + sp * D;
    int dep = depth[sp];
    n++;
    if (!piece(w, &st, U, dep == 0, why)) { sp--; continue; }
    if (refute(w, &st, U, why)) { *pieces += n; return 2; }
    if (dep >= STEP_DEPTH || n + sp + 1 >= STEP_PIECES) { *pieces += n; return 1; }
    int kb = 0; double best = -1;
    for (int k = 0; k < D; k++) {
      double amax = 0;
      for (int i = 0; i < D; i++) amax = mx(amax, fabs(A[i * D + k]));
      double r = (U[k].hi - U[k].lo) * amax;
      if (r > best) { best = r; kb = k; }
    }
    iv *V = stack + (sp + 1) * D;
    for (int k = 0; k < D; k++) V[k] = U[k];
    double mid = 0.5 * U[kb].lo + 0.5 * U[kb].hi;
    U[kb].hi = mid; V[kb].lo = mid;
    depth[sp] = dep + 1; depth[sp + 1] = dep + 1;
    sp++;
  }
  *pieces += n;
  return 0;
}

/* the checker's own k-step enclosures of boxes (for version-1 certificates, which claim only the
   last image): Lohner's method as the step claims are checked, every step E_j = F(E_{j-1}) met with
   the box of c_j + A_j R_j, A_j the midpoint of [Df(H)] A_{j-1}, c_j the midpoint of f(c_{j-1}),
   R_j = [A_j^-1](f(c_{j-1}) - c_j) + ([A_j^-1] [Df(H)] A_{j-1}) R_{j-1}, H = hull(E_{j-1}, c_{j-1});
   where the lift is the whole circle or A_j is singular, the frame is dropped for good. flags:
   bit 0 every E_j (j <= k) inside the region, bit 1 some E_j entirely outside it, bit 2 not finite.
   region: r-alpha (kind 0) r <= reg[1]; pose (kind 1) [reg[0], reg[1]] x [reg[2], reg[3]]. */
EXPORT long bvc_iterate(void *p, long n, const double *lo, const double *hi, const int32_t *ks, int kind,
                        const double *reg, double *olo, double *ohi, int32_t *flags) {
  ws_t *w = (ws_t *)p;
  fpenv_t fe = fp_enter();
  for (long i = 0; i < n; i++) {
    iv E[D], R[D], Ai[D * D];
    double c[D], A[D * D];
    for (int a = 0; a < D; a++) { E[a] = I2(lo[i * D + a], hi[i * D + a]); c[a] = 0.5 * E[a].lo + 0.5 * E[a].hi;
                                  R[a] = iv_sub(E[a], P(c[a])); }
    for (int a = 0; a < D * D; a++) A[a] = (a % (D + 1) == 0) ? 1.0 : 0.0;
    int broken = 0, inside = 1, out = 0, finite_ = 1;
    for (int j = 0; j < ks[i]; j++) {
      iv H[D], Y[D], J[D * D], fm[D];
      for (int a = 0; a < D; a++) H[a] = iv_hull(E[a], P(c[a]));
      image_jac(w, broken ? E : H, Y, broken ? NULL : J, AUTO);
      int chosen = w->chosen;
      if (w->whole) broken = 1;
      if (!broken) {
        for (int a = 0; a < D * D; a++) if (!fin(J[a])) broken = 1;
      }
      if (!broken) {
        iv mc[D];
        for (int a = 0; a < D; a++) mc[a] = P(c[a]);
        plain_at(w, mc, fm, chosen);
        for (int a = 0; a < D; a++) if (!fin(fm[a])) broken = 1;
      }
      if (!broken) {
        iv Bm[D * D];
        double An[D * D], cn[D];
        for (int a = 0; a < D; a++) for (int b = 0; b < D; b++) {
          iv s = P(0.0);
          for (int k = 0; k < D; k++) s = iv_add(s, iv_mul(J[a * D + k], P(A[k * D + b])));
          Bm[a * D + b] = s; An[a * D + b] = 0.5 * s.lo + 0.5 * s.hi;
        }
        for (int a = 0; a < D; a++) cn[a] = 0.5 * fm[a].lo + 0.5 * fm[a].hi;
        if (inverse(Ai, An)) broken = 1;
        else {
          iv Rn[D];
          for (int a = 0; a < D; a++) {
            iv s = P(0.0);
            for (int k = 0; k < D; k++) {
              iv g = P(0.0);
              for (int m = 0; m < D; m++) g = iv_add(g, iv_mul(Ai[a * D + m], Bm[m * D + k]));
              s = iv_add(s, iv_add(iv_mul(Ai[a * D + k], iv_sub(fm[k], P(cn[k]))), iv_mul(g, R[k])));
            }
            Rn[a] = s;
          }
          for (int a = 0; a < D; a++) {
            iv s = P(cn[a]);
            for (int k = 0; k < D; k++) s = iv_add(s, iv_mul(P(An[a * D + k]), Rn[k]));
            Y[a] = iv_meet(Y[a], s);
            R[a] = Rn[a]; c[a] = cn[a];
          }
          for (int a = 0; a < D * D; a++) A[a] = An[a];
        }
      }
      for (int a = 0; a < D; a++) E[a] = Y[a];
      if (kind == 0) { E[0].lo = mx(E[0].lo, 0.0); }      /* r >= 0 for every true iterate */
      for (int a = 0; a < D; a++) if (!fin(E[a]) || E[a].lo > E[a].hi) finite_ = 0;
      if (!finite_) break;
      if (kind == 0) { if (!(E[0].hi <= reg[1])) inside = 0; if (E[0].lo > reg[1]) out = 1; }
      else {
        if (!(E[0].lo >= reg[0] && E[0].hi <= reg[1] && E[1].lo >= reg[2] && E[1].hi <= reg[3])) inside = 0;
        if (E[0].lo > reg[1] || E[0].hi < reg[0] || E[1].lo > reg[3] || E[1].hi < reg[2]) out = 1;
      }
    }
    for (int a = 0; a < D; a++) { olo[i * D + a] = E[a].lo; ohi[i * D + a] = E[a].hi; }
    flags[i] = (finite_ && inside) | ((finite_ && out) << 1) | ((!finite_) << 2);
  }
  fp_leave(fe);
  return 0;
}

/* the steps of cells [c0, c1) (rows of the gathered arrays): status 0 ok / 1 failed / 2 refuted, the
   failing step (1-based), info[i * 6 ...] = code, coordinate, enclosure lo, hi, claim lo, hi */
EXPORT long bvc_check_cells(void *p, long c0, long c1, const double *clo, const double *chi, const int64_t *ptr,
                            const double *Elo, const double *Ehi, const double *cc, const double *AA,
                            const double *Rlo, const double *Rhi, const uint8_t *mv,
                            int32_t *status, int32_t *step, double *info) {
  ws_t *w = (ws_t *)p;
  fpenv_t fe = fp_enter();
  long pieces = 0;
  for (long i = c0; i < c1; i++) {
    status[i] = 0; step[i] = 0;
    const double *pEl = clo + i * D, *pEh = chi + i * D, *pc = NULL, *pA = NULL, *pRl = NULL, *pRh = NULL;
    int pmv = 0;
    for (int64_t j = ptr[i]; j < ptr[i + 1]; j++) {
      claim_t cl = {Elo + j * D, Ehi + j * D, cc + j * D, AA + j * D * D, Rlo + j * D, Rhi + j * D, mv[j]};
      why_t why = {0, -1, 0, 0, 0, 0};
      int out = check_step(w, pEl, pEh, pc, pA, pRl, pRh, pmv, &cl, &why, &pieces);
      if (out) {
        status[i] = out; step[i] = (int32_t)(j - ptr[i] + 1);
        info[i * 6 + 0] = why.code; info[i * 6 + 1] = why.coord; info[i * 6 + 2] = why.lo; info[i * 6 + 3] = why.hi;
        info[i * 6 + 4] = why.clo; info[i * 6 + 5] = why.chi;
        break;
      }
      pEl = cl.Elo; pEh = cl.Ehi; pc = cl.c; pA = cl.A; pRl = cl.Rlo; pRh = cl.Rhi; pmv = cl.mv;
    }
  }
  fp_leave(fe);
  return pieces;
}
"""


# =============================================================================== code generation


def _c_ref(r: Ref, tmp_base: int, cst_base: int) -> str:
    kind, i = r
    if kind == "in":
        return f"in[{i}]"
    if kind == "par":
        return f"w->M->par[{i}]"
    if kind == "cst":
        return f"w->M->cst[{cst_base + i}]"
    return f"t[{i}]"


_C_ARB = {"exp": "iv_exp", "log": "iv_log", "tan": "iv_tan", "asin": "iv_asin", "acos": "iv_acos", "atan": "iv_atan",
          "sinh": "iv_sinh", "cosh": "iv_cosh", "tanh": "iv_tanh", "erf": "iv_erf"}


def _c_op(op: Op, R: Any) -> str:
    o = R(op.out)
    a = [R(x) for x in op.args]
    name = op.op
    simple = {"add": "iv_add({0}, {1})", "sub": "iv_sub({0}, {1})", "neg": "iv_neg({0})", "mul": "iv_mul({0}, {1})",
              "div": "iv_div({0}, {1})", "sqr": "iv_pow({0}, 2)", "sqrt": "iv_sqrt({0})", "abs": "iv_abs({0})",
              "hull": "iv_hull({0}, {1})", "hyp": "iv_hyp({0}, {1})", "atan2": "iv_atan2(w, {0}, {1})",
              "powr": "iv_powr(w, {0}, {1})", "ang": "iv_ang(w, {0}, {1})"}
    if name in simple:
        return f"{o} = {simple[name].format(*a)};"
    if name == "pow":
        return f"{o} = iv_pow({a[0]}, {int(op.imm)});"
    if name in _C_ARB:
        return f"{o} = {_C_ARB[name]}(w, {a[0]});"
    if name == "sincos":
        return f"iv_sincos(w, &{o}, &{R(op.imm)}, {a[0]});"
    if name == "tab":
        return f"{o} = tab_eval(w, {int(op.imm)}, {a[0]});"
    raise ValueError(f"no C form for the operation {name!r}")


def _c_int(n: int, ball: str) -> str:
    """C setting the arb ``ball`` to the integer n (beyond 62 bits from its decimal text, which
    arb_set_str encloses)."""
    if abs(n) < 2**62:
        return f"arb_set_si({ball}, {n}L);"
    return f'arb_set_str({ball}, "{n}", PREC);'


def _c_const(kind: str, v: Any, target: str) -> str:
    if kind == "int":
        if abs(int(v)) < 2**53:
            return f"{target} = P({float(int(v)).hex()});"
        return f"{_c_int(int(v), 'w->s[0]')} {target} = get_iv(w, w->s[0]);"
    if kind == "rat":
        p, q = int(v[0]), int(v[1])
        if abs(p) < 2**62 and q < 2**62:
            return (f"arb_set_si(w->s[0], {p}L); arb_div_si(w->s[0], w->s[0], {q}L, PREC); "
                    f"{target} = get_iv(w, w->s[0]);")
        return (f"{_c_int(p, 'w->s[0]')} {_c_int(q, 'w->s[1]')} arb_div(w->s[0], w->s[0], w->s[1], PREC); "
                f"{target} = get_iv(w, w->s[0]);")
    if kind == "float":
        return f"{target} = P({float(v).hex()});"
    if kind == "float~":
        e = abs(float(v)) * 2.0 ** -50
        return f"{target} = I2(dn({float(v).hex()} - {e.hex()}), up({float(v).hex()} + {e.hex()}));"
    if kind == "pi":
        return f"{target} = M->pi;"
    if kind == "e":
        return f"arb_const_e(w->s[0], PREC); {target} = get_iv(w, w->s[0]);"
    raise ValueError(kind)


def generate(progs: Sequence[Tape], direct: Sequence[Tape], dim: int) -> tuple[str, list[tuple[int, int]]]:
    """The C source of the checker for these map programs (``progs``: plain, ivj, then any extra
    programs of the same inputs) and the connection's direct programs F, F', F'' (``direct``);
    returns (source, [(n_in, n_out)]) in that order."""
    all_tapes = list(progs) + list(direct)
    cst_base = []
    nc = 0
    for t in all_tapes:
        cst_base.append(nc)
        nc += len(t.consts)
    fns = []
    for p, t in enumerate(all_tapes):
        def R(r: Ref, p: int = p) -> str:
            return _c_ref(r, 0, cst_base[p])
        body = [f"static void prog_{p}(ws_t *w, const iv *in, iv *out) {{", f"  iv t[{max(t.n_tmp, 1)}];"]
        body += ["  " + _c_op(op, R) for op in t.ops]
        body += [f"  out[{i}] = {R(r)};" for i, r in enumerate(t.outputs)]
        body += ["  (void)w; (void)in; (void)t;", "}"]
        fns.append("\n".join(body))
    init = ["static void init_constants(model_t *M, ws_t *w) {"]
    for p, t in enumerate(all_tapes):
        init += ["  " + _c_const(kind, v, f"M->cst[{cst_base[p] + i}]") for i, (kind, v) in enumerate(t.consts)]
    init += ["  (void)w;", "}"]
    np_ = len(all_tapes)
    head = [f"#define DIM {dim}", f"#define NPROG {np_}", f"#define NCST {nc}",
            f"#define STEP_DEPTH {STEP_DEPTH}", f"#define STEP_PIECES {STEP_PIECES}",
            f"#define TABLE_NARROW {B.TABLE_NARROW!r}",
            '#define EXPORT __attribute__((visibility("default")))',
            "EXPORT void *bvc_ws_new(void *m);", "EXPORT void bvc_ws_free(void *p);"]
    decl = [f"static void prog_{p}(ws_t *w, const iv *in, iv *out);" for p in range(np_)]
    tables = [f"static prog_fn PROGS[NPROG] = {{{', '.join(f'prog_{p}' for p in range(np_))}}};",
              f"static prog_fn DIRECT[3] = {{{', '.join(f'prog_{len(progs) + k}' for k in range(3))}}};",
              f"static int PROG_NIN[NPROG] = {{{', '.join(str(t.n_in) for t in all_tapes)}}};",
              f"static int PROG_NOUT[NPROG] = {{{', '.join(str(len(t.outputs)) for t in all_tapes)}}};"]
    src = "\n".join([*head, RUNTIME, *decl, *tables, TABLE_C, "\n".join(fns), "\n".join(init), KERNEL_C])
    return src, [(t.n_in, len(t.outputs)) for t in all_tapes]


# =============================================================================== loading


def threads() -> int:
    """Worker threads: the package's one thread count (``BVTHEORY_THREADS``, else the CPUs this
    process may use; :func:`bvtheory.threads.thread_count`)."""
    from bvtheory.threads import thread_count

    return thread_count()


def _warn(key: str, message: str) -> None:
    import warnings

    if key not in _WARNED:
        _WARNED.add(key)
        warnings.warn(message, RuntimeWarning, stacklevel=3)


_LIBS: dict[str, Any] = {}
_dbl = ctypes.POINTER(ctypes.c_double)
_i64 = ctypes.POINTER(ctypes.c_int64)
_i32 = ctypes.POINTER(ctypes.c_int32)
_u8 = ctypes.POINTER(ctypes.c_uint8)
_int = ctypes.POINTER(ctypes.c_int)


def _ptr(a: np.ndarray, t: Any) -> Any:
    return a.ctypes.data_as(t)


def _load(source: str, dim: int) -> Any:
    """Compile (or find in the cache) and load the checker's shared object; None (with a warning
    naming why) where that is impossible."""
    from bvtheory.compiled import jit_enabled, shared_object_of_source

    if not jit_enabled():
        return None
    lib = flint_library()
    if lib is None:
        _warn("no-flint", "the FLINT library python-flint uses was not found: the certificate checker runs its "
                          "Python ball arithmetic (slower)")
        return None
    libs = (f"-L{lib.parent}", f"-l:{lib.name}", f"-Wl,-rpath,{lib.parent}")
    path = shared_object_of_source(f"bvcheck{dim}", source, CFLAGS, libs,
                                   fallback="the certificate checker runs its Python ball arithmetic (slower)")
    if path is None:
        return None
    key = str(path)
    if key not in _LIBS:
        try:
            so = ctypes.CDLL(key)
        except OSError as exc:
            _warn(f"load-{key}", f"loading the compiled certificate checker failed ({exc}); it runs its Python ball "
                                 "arithmetic (slower)")
            return None
        so.bvc_model_new.restype = ctypes.c_void_p
        so.bvc_model_new.argtypes = [_dbl, ctypes.c_int]
        so.bvc_model_free.argtypes = [ctypes.c_void_p]
        so.bvc_ws_new.restype = ctypes.c_void_p
        so.bvc_ws_new.argtypes = [ctypes.c_void_p]
        so.bvc_ws_free.argtypes = [ctypes.c_void_p]
        so.bvc_table.argtypes = [ctypes.c_void_p, ctypes.c_void_p, ctypes.c_double, ctypes.c_double, ctypes.c_long]
        so.bvc_table_get.argtypes = [ctypes.c_void_p, ctypes.c_int, _dbl, _dbl]
        so.bvc_eval.argtypes = [ctypes.c_void_p, ctypes.c_int, ctypes.c_int, ctypes.c_long, _dbl, _dbl, _dbl, _dbl,
                                _int]
        so.bvc_iterate.restype = ctypes.c_long
        so.bvc_iterate.argtypes = [ctypes.c_void_p, ctypes.c_long, _dbl, _dbl, _i32, ctypes.c_int, _dbl, _dbl, _dbl,
                                   _i32]
        so.bvc_ws_arb_calls.restype = ctypes.c_long
        so.bvc_ws_arb_calls.argtypes = [ctypes.c_void_p]
        so.bvc_check_cells.restype = ctypes.c_long
        so.bvc_check_cells.argtypes = [ctypes.c_void_p, ctypes.c_long, ctypes.c_long, _dbl, _dbl, _i64, _dbl, _dbl,
                                       _dbl, _dbl, _dbl, _dbl, _u8, _i32, _i32, _dbl]
        _LIBS[key] = so
    return _LIBS[key]


class CompiledMap:
    """The checker's programs for one vehicle, time step and coordinates, compiled (module doc).

    Raises RuntimeError where the compiled backend is unavailable or fails its load-time check
    (:func:`compiled_map` turns that into None and a warning)."""

    def __init__(self, vehicle: Any, dt: float, coordinates: str, extra: dict[str, Tape] | None = None) -> None:
        from ._ball_map import DIMS
        from ._interval_forms import map_parameters, table_range

        self.dim = DIMS[coordinates]
        self.table_range = table_range(vehicle)
        tp = dict(tapes(vehicle, coordinates))
        extra = dict(extra or {})
        tp.update(extra)
        self.tapes = tp
        self.PROGRAMS = ("plain", "ivj", *extra, "F0", "F1", "F2")
        src, self.io = generate([tp["plain"], tp["ivj"], *extra.values()], [tp["F0"], tp["F1"], tp["F2"]], self.dim)
        self.so = _load(src, self.dim)
        if self.so is None:
            raise RuntimeError("the compiled backend is not available")
        self.values = np.array(map_parameters(vehicle, dt), float)
        self.model = self.so.bvc_model_new(_ptr(self.values, _dbl), len(self.values))
        self._local = threading.local()
        self._all_ws: list[int] = []
        self.table = B.table_grid(*self.table_range)
        a, h, n = self.table
        if self.so.bvc_table(self.model, self.workspace(), a, h, n):
            raise RuntimeError("the compiled backend could not allocate the connection's table")
        self.validate()

    def __del__(self) -> None:
        so = getattr(self, "so", None)
        if so is None:
            return
        for w in getattr(self, "_all_ws", []):
            so.bvc_ws_free(w)
        if getattr(self, "model", None):
            so.bvc_model_free(self.model)

    def iterate(self, lo: np.ndarray, hi: np.ndarray, k: np.ndarray, region: tuple[float, ...],
                n_threads: int | None = None) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """The checker's own k-step enclosures of boxes (n, dim) (``bvc_iterate``): (lo, hi, flags),
        flags bit 0 every iterate inside the region, bit 1 some iterate outside, bit 2 not finite.
        ``region``: (0, r_max) for (r, alpha), (x_lo, x_hi, y_lo, y_hi) for the pose."""
        from concurrent.futures import ThreadPoolExecutor

        lo = np.ascontiguousarray(lo, float)
        hi = np.ascontiguousarray(hi, float)
        ks = np.ascontiguousarray(k, np.int32)
        reg = np.ascontiguousarray(region, float)
        kind = 0 if self.dim == 2 else 1
        n = lo.shape[0]
        olo, ohi = np.empty_like(lo), np.empty_like(hi)
        flags = np.zeros(n, np.int32)
        nt = n_threads or threads()
        bounds = np.linspace(0, n, min(n, 8 * nt) + 1).astype(int) if n else np.zeros(1, int)

        def run(i: int) -> None:
            a, b = int(bounds[i]), int(bounds[i + 1])
            if b > a:
                self.so.bvc_iterate(self.workspace(), b - a, _ptr(lo[a:], _dbl), _ptr(hi[a:], _dbl), _ptr(ks[a:], _i32),
                                    kind, _ptr(reg, _dbl), _ptr(olo[a:], _dbl), _ptr(ohi[a:], _dbl),
                                    _ptr(flags[a:], _i32))

        if nt > 1 and len(bounds) > 2:
            with ThreadPoolExecutor(nt) as pool:
                list(pool.map(run, range(len(bounds) - 1)))
        else:
            for i in range(len(bounds) - 1):
                run(i)
        return olo, ohi, flags

    def arb_calls(self) -> int:
        """arb function calls made so far, over every thread's workspace."""
        return sum(int(self.so.bvc_ws_arb_calls(w)) for w in self._all_ws)

    def workspace(self) -> int:
        """This thread's workspace."""
        w = getattr(self._local, "ws", None)
        if w is None:
            with _LOCK:
                w = self.so.bvc_ws_new(self.model)
                self._all_ws.append(w)
            self._local.ws = w
        return w

    # ------------------------------------------------------------------ programs
    def eval(self, prog: str, lo: np.ndarray, hi: np.ndarray, mode: int = B.AUTO
             ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Program ``prog`` on n boxes (n, n_in): (out_lo, out_hi) (n, n_out) as outward floats and
        the flags (bit 0: the atan2 lift was the whole circle)."""
        p = self.PROGRAMS.index(prog)
        nin, nout = self.io[p]
        lo = np.ascontiguousarray(lo, float).reshape(-1, nin)
        hi = np.ascontiguousarray(hi, float).reshape(-1, nin)
        n = lo.shape[0]
        olo, ohi = np.empty((n, nout)), np.empty((n, nout))
        flags = np.zeros(n, np.intc)
        self.so.bvc_eval(self.workspace(), p, int(mode), n, _ptr(lo, _dbl), _ptr(hi, _dbl), _ptr(olo, _dbl),
                         _ptr(ohi, _dbl), _ptr(flags, _int))
        return olo, ohi, flags

    def table_pieces(self) -> tuple[np.ndarray, np.ndarray]:
        n = self.table[2]
        lo, hi = np.empty((3, n)), np.empty((3, n))
        for k in range(3):
            a, b = np.empty(n), np.empty(n)
            self.so.bvc_table_get(self.model, k, _ptr(a, _dbl), _ptr(b, _dbl))
            lo[k], hi[k] = a, b
        return lo, hi

    # ------------------------------------------------------------------ the load-time check
    def validate(self, n: int = 6, seed: int = 0) -> None:
        """Compare the compiled programs with python-flint on known values: table pieces against
        the connection's direct programs, and the map's programs on boxes and points against the
        Python backend (using the same table). Raises RuntimeError on a mismatch."""
        fl = B.flint()
        arb = fl.arb
        rng = np.random.default_rng(seed)
        with fl.ctx.workprec(B.PRECISION):
            params = [arb(float(v)) for v in self.values]
            direct = [B.PyProgram(self.tapes[f"F{k}"], params) for k in range(3)]
            a, h, nt = self.table
            tlo, thi = self.table_pieces()
            for j in rng.integers(0, nt, n):
                x = arb.union(arb(float(a + int(j) * h)), arb(float(a + (int(j) + 1) * h)))
                for k in range(3):
                    v = direct[k]([x])[0]
                    if v.is_finite() and not (tlo[k, j] <= float(v.upper()) and float(v.lower()) <= thi[k, j]):
                        raise RuntimeError(f"the compiled table of F^({k}) disagrees with python-flint on piece {j}")
            table = B.PyTable(direct, self.table_range, (tlo, thi))
            progs = {name: B.PyProgram(self.tapes[name], params, table) for name in ("plain", "ivj")}
            d = self.dim
            centre = np.array([1.5, 0.4, 0.3][:d]) if d == 2 else np.array([1.2, -0.8, 0.5])
            for i in range(n):
                c = centre + rng.uniform(-0.5, 0.5, d)
                w = 10.0 ** rng.uniform(-7, -1, d) if i else np.zeros(d)
                lo, hi = c - w, c + w
                for name in ("plain", "ivj"):
                    clo, chi, _ = self.eval(name, lo[None], hi[None])
                    ref = progs[name]([arb.union(arb(float(x)), arb(float(y))) if x != y else arb(float(x))
                                       for x, y in zip(lo, hi)])
                    for k, r in enumerate(ref):
                        if not r.is_finite():
                            continue
                        rl, rh = float(r.lower()), float(r.upper())
                        # arb's radii carry 30 bits (two ball evaluations of one interval program differ by
                        # about 1e-9 of the width) and a double bound moves by an ulp an operation (a long
                        # program with cancellation ends some 1e-14 wide at a point); a broken path
                        # differs by far more
                        tol = 1e-7 * (rh - rl) + 1e-12 * max(1.0, abs(rl), abs(rh))
                        if not (abs(clo[0, k] - rl) <= tol and abs(chi[0, k] - rh) <= tol):
                            raise RuntimeError(f"the compiled program {name!r} disagrees with python-flint "
                                               f"(output {k}: [{clo[0, k]!r}, {chi[0, k]!r}] against [{rl!r}, {rh!r}])")

    # ------------------------------------------------------------------ step claims
    def check_cells(self, cells: np.ndarray, arrays: dict[str, np.ndarray], n_threads: int | None = None
                    ) -> tuple[np.ndarray, np.ndarray, np.ndarray, int]:
        """Check the step claims of ``cells`` (indices into the certificate's arrays): returns
        (status, failing step, info (n, 6), pieces) for those cells (status 0 ok, 1 failed, 2 refuted;
        info: reason code, coordinate, enclosure lo, hi, claim lo, hi)."""
        from concurrent.futures import ThreadPoolExecutor

        d = self.dim
        cells = np.asarray(cells, np.int64)
        lo = np.ascontiguousarray(arrays["lo_checker"][cells], float)
        hi = np.ascontiguousarray(arrays["hi_checker"][cells], float)
        ptr0, ptr1 = arrays["step_ptr"][cells], arrays["step_ptr"][cells + 1]
        # gather the cells' steps contiguously
        counts = (ptr1 - ptr0).astype(np.int64)
        ptr = np.concatenate([[0], np.cumsum(counts)]).astype(np.int64)
        idx = np.repeat(ptr0 - ptr[:-1], counts) + np.arange(int(ptr[-1]))
        st = {k: np.ascontiguousarray(arrays[k][idx], float) for k in ("E_lo", "E_hi", "c", "A", "R_lo", "R_hi")}
        mv = np.ascontiguousarray(arrays["mv"][idx], np.uint8)
        n = cells.size
        status = np.zeros(n, np.int32)
        step = np.zeros(n, np.int32)
        info = np.zeros((n, 6))
        nt = n_threads or threads()
        # chunks balanced by steps
        chunks: list[tuple[int, int]] = []
        target = max(1, int(ptr[-1]) // (8 * nt) + 1)
        s = 0
        while s < n:
            e = int(np.searchsorted(ptr, ptr[s] + target, "left"))
            e = min(max(e, s + 1), n)
            chunks.append((s, e))
            s = e

        def run(ch: tuple[int, int]) -> int:
            return int(self.so.bvc_check_cells(
                self.workspace(), ch[0], ch[1], _ptr(lo, _dbl), _ptr(hi, _dbl), _ptr(ptr, _i64),
                _ptr(st["E_lo"], _dbl), _ptr(st["E_hi"], _dbl), _ptr(st["c"], _dbl), _ptr(st["A"], _dbl),
                _ptr(st["R_lo"], _dbl), _ptr(st["R_hi"], _dbl), _ptr(mv, _u8), _ptr(status, _i32), _ptr(step, _i32),
                _ptr(info, _dbl)))

        if nt > 1 and len(chunks) > 1:
            with ThreadPoolExecutor(nt) as pool:
                pieces = sum(pool.map(run, chunks))
        else:
            pieces = sum(run(ch) for ch in chunks)
        del d
        return status, step, info, pieces


_MAPS: dict[tuple, Any] = {}


def compiled_map(vehicle: Any, dt: float, coordinates: str, extra: dict[str, Tape] | None = None
                 ) -> CompiledMap | None:
    """The compiled map (with ``extra`` programs of the same inputs), or None (with a warning)
    where the compiled backend is unavailable or failed its load-time check."""
    key = (coordinates, repr(vehicle.to_dict()), float(dt), tuple(sorted(extra or {})))
    if key in _MAPS:
        return _MAPS[key]
    try:
        m: CompiledMap | None = CompiledMap(vehicle, dt, coordinates, extra)
    except RuntimeError as exc:
        if "not available" not in str(exc):
            _warn(f"check-{exc}", f"the compiled certificate checker failed its load-time check ({exc}); it runs its "
                                  "Python ball arithmetic (slower)")
        m = None
    if len(_MAPS) > 8:
        _MAPS.clear()
    _MAPS[key] = m
    return m


__all__ = ["CompiledMap", "compiled_map", "flint_library", "generate", "math", "threads"]
