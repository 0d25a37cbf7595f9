r"""The (r, alpha) prover's graph work in compiled C: successor lookup, label sweep, refinement
searches, label map.

* :func:`successors` -- :meth:`bvtheory.proofs._cells.Leaves.successors`: for every valid image
  box, every leaf whose (level, index) range meets the image's index range at that level, with
  the slack :data:`~bvtheory.proofs._cells.LOOKUP_EPS`, the periodic axis taken modulo its period
  and the other axes clipped to the domain. The index ranges are computed with the same float64
  operations in the same order (``-ffp-contract=off``: no fused multiply-add), so both give the
  same pairs. Instead of sorted key tables it builds, per call, the tree of the leaves (each
  node's 2^d children stored together) and descends it image by image, emitting (image, leaf)
  pairs sorted by image; with a limit it stops descending for an image that meets more leaves.
* :func:`propagate` -- :func:`bvtheory.proofs._labels.propagate` (the all-successors rounds; the
  same labels and ranks).
* :func:`relevant`, :func:`stuck` -- the refinement's searches of :mod:`bvtheory.proofs._radial`
  (breadth-first reachability; strongly connected components by an iterative Tarjan search).
* :func:`label_grid` -- the grid of :func:`bvtheory.proofs._radial.label_map`.

Each is checked against its NumPy (or SciPy) counterpart by the tests. It is compiled through
:func:`bvtheory.compiled.shared_object_of_source` (the project's disk cache) with the interval
engine's flags; without a compiler, with ``BVTHEORY_JIT=0`` (or, for the lookup, more than
:data:`MAX_DIM` axes) the functions return None and the callers run NumPy or SciPy instead.
"""

from __future__ import annotations

import ctypes
import threading
from typing import Any

import numpy as np

from .. import compiled
from ._cengine import CFLAGS, LIBS

#: Most axes the compiled lookup handles.
MAX_DIM = 4

SOURCE = r"""
#include <stdint.h>
#include <stdlib.h>
#include <math.h>

#define DMAX 4
#define LMAX 24

static int64_t pmod(int64_t x, int64_t n) { int64_t r = x % n; return r < 0 ? r + n : r; }

/* Returns the number of (image, leaf) pairs (written while below cap), or -1 (out of memory),
   -2 (leaves that do not form a tree), -3 (a level beyond LMAX). With limit > 0, an image meeting
   more than limit leaves contributes no pair and gets over[q] = 1. */
static inline __attribute__((always_inline)) int64_t successors_d(
    const int64_t d, const int64_t* base, const int64_t* periodic, const double* dom_lo, const double* h0,
    double eps, int64_t n_leaves, const int64_t* level, const int64_t* index, int64_t n_img, const int64_t* which,
    const double* ilo, const double* ihi, int64_t limit, uint8_t* over, int64_t cap, int64_t* out_src,
    int64_t* out_dst) {
  if (d < 1 || d > DMAX) return -3;
  int64_t nc = (int64_t)1 << d, nb = 1, top = 0, total = 0;
  for (int64_t a = 0; a < d; ++a) nb *= base[a];
  int64_t sum_lv = 0;
  for (int64_t j = 0; j < n_leaves; ++j) {
    if (level[j] < 0 || level[j] > LMAX - 2) return -3;
    sum_lv += level[j];
    if (level[j] > top) top = level[j];
  }
  int64_t cap_nodes = nb + nc * sum_lv + 1;
  int64_t* child = (int64_t*)malloc(sizeof(int64_t) * cap_nodes);
  int64_t* leaf = (int64_t*)malloc(sizeof(int64_t) * cap_nodes);
  int64_t* stack = (int64_t*)malloc(sizeof(int64_t) * (nc * (top + 2) + 1) * (2 + DMAX));
  if (!child || !leaf || !stack) { free(child); free(leaf); free(stack); return -1; }
  for (int64_t v = 0; v < nb; ++v) { child[v] = -1; leaf[v] = -1; }
  int64_t used = nb;
  /* the tree: every leaf inserted below its base cell along the bits of its index */
  for (int64_t j = 0; j < n_leaves; ++j) {
    int64_t L = level[j], node = 0;
    const int64_t* ix = index + j * d;
    for (int64_t a = 0; a < d; ++a) {
      int64_t b0 = ix[a] >> L;
      if (ix[a] < 0 || b0 >= base[a]) { free(child); free(leaf); free(stack); return -2; }
      node = node * base[a] + b0;
    }
    for (int64_t l = L - 1; l >= 0; --l) {
      if (leaf[node] >= 0) { free(child); free(leaf); free(stack); return -2; }
      int64_t b = 0;
      for (int64_t a = 0; a < d; ++a) b |= ((ix[a] >> l) & 1) << a;
      if (child[node] < 0) {
        child[node] = used;
        for (int64_t c = 0; c < nc; ++c) { child[used + c] = -1; leaf[used + c] = -1; }
        used += nc;
      }
      node = child[node] + b;
    }
    if (leaf[node] >= 0 || child[node] >= 0) { free(child); free(leaf); free(stack); return -2; }
    leaf[node] = j;
  }
  /* per image: the index range [u0, u1] per level and axis (whole: the full period) */
  int64_t U0[LMAX][DMAX], U1[LMAX][DMAX], WH[LMAX][DMAX];   /* on the stack: no thread-local lookups */
  for (int64_t q = 0; q < n_img; ++q) {
    int64_t s_id = which[q], first_pair = total;
    over[q] = 0;
    double plo[DMAX], phi[DMAX];
    int full[DMAX];
    for (int64_t a = 0; a < d; ++a) {
      double x0 = (ilo[s_id * d + a] - dom_lo[a]) / h0[a];
      double x1 = (ihi[s_id * d + a] - dom_lo[a]) / h0[a];
      double nbase = (double)base[a];
      full[a] = 0;
      if (periodic[a]) {
        full[a] = !((x1 - x0) < nbase - 2 * eps) || !(fabs(x0) < 0x1p40) || !(fabs(x1) < 0x1p40);
        if (full[a]) { x0 = 0.0; x1 = 0.0; }
      } else {
        if (!(x0 >= 0.0)) x0 = 0.0;       /* NaN too: conservative */
        if (x0 > nbase) x0 = nbase;
        if (!(x1 <= nbase)) x1 = nbase;
        if (x1 < 0.0) x1 = 0.0;
      }
      plo[a] = x0; phi[a] = x1;
    }
    for (int64_t lv = 0; lv <= top; ++lv) {
      double s = (double)((int64_t)1 << lv);
      for (int64_t a = 0; a < d; ++a) {
        int64_t n_l = base[a] << lv;
        int64_t u0 = (int64_t)floor(plo[a] * s - eps);
        int64_t u1 = (int64_t)floor(phi[a] * s + eps);
        int64_t wh = 0;
        if (periodic[a]) {
          wh = full[a] || (u1 - u0 + 1 >= n_l);
        } else {
          if (u0 < 0) u0 = 0;
          if (u0 > n_l - 1) u0 = n_l - 1;
          if (u1 < 0) u1 = 0;
          if (u1 > n_l - 1) u1 = n_l - 1;
        }
        if (periodic[a] && !wh) { int64_t span = u1 - u0; u0 = pmod(u0, n_l); u1 = u0 + span; }
        U0[lv][a] = u0; U1[lv][a] = u1; WH[lv][a] = wh;
      }
    }
    /* level 0: every base cell in the index box, then depth first below the internal ones */
    int64_t lo0[DMAX], cnt[DMAX], cur[DMAX];
    for (int64_t a = 0; a < d; ++a) {
      if (WH[0][a]) { lo0[a] = 0; cnt[a] = base[a]; }
      else { lo0[a] = U0[0][a]; cnt[a] = U1[0][a] - U0[0][a] + 1; }
      if (cnt[a] <= 0) cnt[a] = 0;
      cur[a] = 0;
    }
    int empty = 0;
    for (int64_t a = 0; a < d; ++a) if (cnt[a] == 0) empty = 1;
    while (!empty && !over[q]) {
      int64_t W[DMAX], node = 0;
      for (int64_t a = 0; a < d; ++a) {
        W[a] = lo0[a] + cur[a];
        if (periodic[a]) W[a] = pmod(W[a], base[a]);
        node = node * base[a] + W[a];
      }
      /* stack entries: node, level, W[0..d-1] */
      int64_t sp = 0, w = 2 + DMAX;
      stack[0] = node; stack[1] = 0;
      for (int64_t a = 0; a < d; ++a) stack[2 + a] = W[a];
      sp = 1;
      while (sp) {
        --sp;
        int64_t* e = stack + sp * w;
        int64_t nd = e[0], lv = e[1];
        if (leaf[nd] >= 0) {
          if (total < cap) { out_src[total] = s_id; out_dst[total] = leaf[nd]; }
          ++total;
          if (limit > 0 && total - first_pair > limit) { over[q] = 1; total = first_pair; break; }
          continue;
        }
        if (child[nd] < 0) continue;
        int64_t l1 = lv + 1, first = child[nd];
        unsigned okm[DMAX];   /* bit b: child bit b along axis a meets the image's range */
        for (int64_t a = 0; a < d; ++a) {
          if (WH[l1][a]) { okm[a] = 3u; continue; }
          int64_t n_l = base[a] << l1, span = U1[l1][a] - U0[l1][a];
          unsigned m = 0;
          for (int b = 0; b < 2; ++b) {
            int64_t rel = 2 * e[2 + a] + b - U0[l1][a];   /* the periodic u0 is in [0, n_l): rel mod n_l */
            if (periodic[a] && rel < 0) rel += n_l;
            if (rel >= 0 && rel <= span) m |= 1u << b;
          }
          okm[a] = m;
        }
        int64_t Wp[DMAX];
        for (int64_t a = 0; a < d; ++a) Wp[a] = e[2 + a];
        for (int64_t b = nc - 1; b >= 0; --b) {
          unsigned good = 1u;
          for (int64_t a = 0; a < d; ++a) good &= okm[a] >> ((b >> a) & 1);
          if (!(good & 1u)) continue;
          int64_t* f = stack + sp * w;
          f[0] = first + b; f[1] = l1;
          for (int64_t a = 0; a < d; ++a) f[2 + a] = 2 * Wp[a] + ((b >> a) & 1);
          ++sp;
        }
      }
      /* next base cell (mixed radix, last axis fastest) */
      int64_t a = d - 1;
      while (a >= 0) {
        if (++cur[a] < cnt[a]) break;
        cur[a] = 0; --a;
      }
      if (a < 0) break;
    }
  }
  free(child); free(leaf); free(stack);
  return total;
}

int64_t bv_successors(int64_t d, const int64_t* base, const int64_t* periodic, const double* dom_lo,
                      const double* h0, double eps, int64_t n_leaves, const int64_t* level,
                      const int64_t* index, int64_t n_img, const int64_t* which, const double* ilo,
                      const double* ihi, int64_t limit, uint8_t* over, int64_t cap, int64_t* out_src,
                      int64_t* out_dst) {
  /* the (r, alpha) form's two axes compiled with d known */
  if (d == 2)
    return successors_d(2, base, periodic, dom_lo, h0, eps, n_leaves, level, index, n_img, which, ilo, ihi,
                        limit, over, cap, out_src, out_dst);
  return successors_d(d, base, periodic, dom_lo, h0, eps, n_leaves, level, index, n_img, which, ilo, ihi,
                      limit, over, cap, out_src, out_dst);
}

/* The all-successors propagation of bvtheory.proofs._labels.propagate: labelled and rank (0 for
   base, t for the cells labelled in round t); returns 0, or -1 (out of memory). */
int64_t bv_propagate(int64_t n, int64_t ne, const int64_t* src, const int64_t* dst, const uint8_t* base,
                     const uint8_t* candidate, const uint8_t* good0, uint8_t* labelled, int32_t* rank) {
  int64_t* pending = (int64_t*)calloc((size_t)n + 1, sizeof(int64_t));
  int64_t* ptr = (int64_t*)calloc((size_t)n + 2, sizeof(int64_t));
  int64_t* preds = (int64_t*)malloc(sizeof(int64_t) * (ne + 1));
  int64_t* cur = (int64_t*)malloc(sizeof(int64_t) * (n + 1));
  int64_t* nxt = (int64_t*)malloc(sizeof(int64_t) * (n + 1));
  uint8_t* active = (uint8_t*)malloc((size_t)n + 1);
  if (!pending || !ptr || !preds || !cur || !nxt || !active) {
    free(pending); free(ptr); free(preds); free(cur); free(nxt); free(active); return -1;
  }
  for (int64_t v = 0; v < n; ++v) {
    int good = base[v] || good0[v];
    labelled[v] = base[v] ? 1 : 0;
    rank[v] = base[v] ? 0 : -1;
    active[v] = candidate[v] && !good;
  }
  /* the edges from an active cell to a cell that is not good: counted, and listed by dst */
  for (int64_t e = 0; e < ne; ++e) {
    int64_t s = src[e], d = dst[e];
    if (active[s] && !(base[d] || good0[d])) { pending[s] += 1; ptr[d + 1] += 1; }
  }
  for (int64_t v = 0; v < n; ++v) ptr[v + 1] += ptr[v];
  for (int64_t e = 0; e < ne; ++e) {
    int64_t s = src[e], d = dst[e];
    if (active[s] && !(base[d] || good0[d])) preds[ptr[d]++] = s;
  }
  for (int64_t v = n; v > 0; --v) ptr[v] = ptr[v - 1];
  ptr[0] = 0;
  int64_t nc = 0;
  for (int64_t v = 0; v < n; ++v) if (active[v] && pending[v] == 0) cur[nc++] = v;
  int32_t t = 1;
  while (nc) {
    for (int64_t i = 0; i < nc; ++i) { labelled[cur[i]] = 1; rank[cur[i]] = t; }
    int64_t nn = 0;
    for (int64_t i = 0; i < nc; ++i) {
      int64_t v = cur[i];
      for (int64_t k = ptr[v]; k < ptr[v + 1]; ++k) {
        int64_t p = preds[k];
        if (--pending[p] == 0 && !labelled[p]) nxt[nn++] = p;
      }
    }
    int64_t* sw = cur; cur = nxt; nxt = sw;
    nc = nn;
    ++t;
  }
  free(pending); free(ptr); free(preds); free(cur); free(nxt); free(active);
  return 0;
}

/* CSR (by source) of the edges e with keep_s[src[e]] && keep_d[dst[e]]; ptr (n + 1), adj. */
static int csr(int64_t n, int64_t ne, const int64_t* src, const int64_t* dst, const uint8_t* keep_s,
               const uint8_t* keep_d, int64_t** ptr_out, int64_t** adj_out) {
  int64_t* ptr = (int64_t*)calloc((size_t)n + 2, sizeof(int64_t));
  int64_t* adj = (int64_t*)malloc(sizeof(int64_t) * (ne + 1));
  if (!ptr || !adj) { free(ptr); free(adj); return -1; }
  for (int64_t e = 0; e < ne; ++e) if (keep_s[src[e]] && keep_d[dst[e]]) ptr[src[e] + 1] += 1;
  for (int64_t v = 0; v < n; ++v) ptr[v + 1] += ptr[v];
  for (int64_t e = 0; e < ne; ++e) if (keep_s[src[e]] && keep_d[dst[e]]) adj[ptr[src[e]]++] = dst[e];
  for (int64_t v = n; v > 0; --v) ptr[v] = ptr[v - 1];
  ptr[0] = 0;
  *ptr_out = ptr; *adj_out = adj;
  return 0;
}

/* out[v] = 1 for every cell reachable from a seed (unres && start) along edges between unres cells. */
int64_t bv_relevant(int64_t n, int64_t ne, const int64_t* src, const int64_t* dst, const uint8_t* unres,
                    const uint8_t* start, uint8_t* out) {
  int64_t *ptr, *adj;
  if (csr(n, ne, src, dst, unres, unres, &ptr, &adj)) return -1;
  int64_t* queue = (int64_t*)malloc(sizeof(int64_t) * (n + 1));
  if (!queue) { free(ptr); free(adj); return -1; }
  int64_t qh = 0, qt = 0;
  for (int64_t v = 0; v < n; ++v) {
    out[v] = unres[v] && start[v];
    if (out[v]) queue[qt++] = v;
  }
  while (qh < qt) {
    int64_t v = queue[qh++];
    for (int64_t k = ptr[v]; k < ptr[v + 1]; ++k) {
      int64_t w = adj[k];
      if (!out[w]) { out[w] = 1; queue[qt++] = w; }
    }
  }
  free(ptr); free(adj); free(queue);
  return 0;
}

/* out[v] = rel[v] && (v on a cycle of the graph of edges rel -> unres (a strongly connected
   component of more than one cell, or a self-loop) || v has no such edge). Tarjan, iterative. */
int64_t bv_stuck(int64_t n, int64_t ne, const int64_t* src, const int64_t* dst, const uint8_t* unres,
                 const uint8_t* rel, uint8_t* out) {
  int64_t *ptr, *adj;
  if (csr(n, ne, src, dst, rel, unres, &ptr, &adj)) return -1;
  int64_t* idx = (int64_t*)malloc(sizeof(int64_t) * (n + 1));
  int64_t* low = (int64_t*)malloc(sizeof(int64_t) * (n + 1));
  int64_t* it = (int64_t*)malloc(sizeof(int64_t) * (n + 1));
  int64_t* stk = (int64_t*)malloc(sizeof(int64_t) * (n + 1));
  int64_t* cs = (int64_t*)malloc(sizeof(int64_t) * (n + 1));
  uint8_t* on = (uint8_t*)calloc((size_t)n + 1, 1);
  uint8_t* cyc = (uint8_t*)calloc((size_t)n + 1, 1);
  if (!idx || !low || !it || !stk || !cs || !on || !cyc) {
    free(ptr); free(adj); free(idx); free(low); free(it); free(stk); free(cs); free(on); free(cyc); return -1;
  }
  for (int64_t v = 0; v < n; ++v) idx[v] = -1;
  int64_t counter = 0, sp = 0;
  for (int64_t v0 = 0; v0 < n; ++v0) {
    if (idx[v0] >= 0 || ptr[v0 + 1] == ptr[v0]) continue;
    int64_t csp = 0;
    idx[v0] = low[v0] = counter++; stk[sp++] = v0; on[v0] = 1; it[v0] = ptr[v0]; cs[csp++] = v0;
    while (csp) {
      int64_t v = cs[csp - 1];
      if (it[v] < ptr[v + 1]) {
        int64_t w = adj[it[v]++];
        if (w == v) { cyc[v] = 1; continue; }
        if (idx[w] < 0) {
          idx[w] = low[w] = counter++; stk[sp++] = w; on[w] = 1; it[w] = ptr[w]; cs[csp++] = w;
        } else if (on[w] && idx[w] < low[v]) {
          low[v] = idx[w];
        }
      } else {
        --csp;
        if (csp) { int64_t u = cs[csp - 1]; if (low[v] < low[u]) low[u] = low[v]; }
        if (low[v] == idx[v]) {
          int64_t top = sp, w;
          do { w = stk[--sp]; on[w] = 0; } while (w != v);
          if (top - sp > 1) for (int64_t q = sp; q < top; ++q) cyc[stk[q]] = 1;
        }
      }
    }
  }
  for (int64_t v = 0; v < n; ++v) out[v] = rel[v] && (cyc[v] || ptr[v + 1] == ptr[v]);
  free(ptr); free(adj); free(idx); free(low); free(it); free(stk); free(cs); free(on); free(cyc);
  return 0;
}
/* The label map's grid (nr x na, level L of a 2-D tree): a leaf at level <= L writes its value
   into its block of grid cells; the deeper leaves of a grid cell give it their common value, or 0
   where they differ. */
int64_t bv_label_grid(int64_t n, int64_t L, int64_t nr, int64_t na, const int64_t* level, const int64_t* index,
                      const int8_t* val, int8_t* out) {
  uint8_t* seen = (uint8_t*)calloc((size_t)(nr * na) + 1, 1);
  if (!seen) return -1;
  for (int64_t c = 0; c < nr * na; ++c) out[c] = 0;
  for (int64_t j = 0; j < n; ++j) {
    int64_t lv = level[j], i0 = index[2 * j], i1 = index[2 * j + 1];
    if (lv <= L) {
      int64_t s = (int64_t)1 << (L - lv);
      for (int64_t a = i0 * s; a < (i0 + 1) * s; ++a)
        for (int64_t b = i1 * s; b < (i1 + 1) * s; ++b) out[a * na + b] = val[j];
    } else {
      int64_t c = (i0 >> (lv - L)) * na + (i1 >> (lv - L));
      if (!seen[c]) { seen[c] = 1; out[c] = val[j]; }
      else if (out[c] != val[j]) out[c] = 0;
    }
  }
  free(seen);
  return 0;
}
"""

_LIB: list[Any] = []
_LOCK = threading.Lock()


def _lib() -> Any:
    """The loaded shared object, or None (no compiler, JIT off, compilation failed)."""
    if not compiled.jit_enabled():   # read every time: BVTHEORY_JIT=0 turns the helpers off at once
        return None
    with _LOCK:
        if not _LIB:
            path = compiled.shared_object_of_source("bv_cells_graph", SOURCE, CFLAGS, LIBS,
                                                    fallback="using the NumPy graph helpers")
            lib = None
            if path is not None:
                lib = ctypes.CDLL(str(path))
                lib.bv_successors.restype = ctypes.c_int64
                lib.bv_propagate.restype = ctypes.c_int64
                lib.bv_relevant.restype = ctypes.c_int64
                lib.bv_stuck.restype = ctypes.c_int64
                lib.bv_label_grid.restype = ctypes.c_int64
            _LIB.append(lib)
        return _LIB[0]


def _p(a: np.ndarray) -> Any:
    return ctypes.c_void_p(a.ctypes.data)


def successors(leaves: Any, ilo: np.ndarray, ihi: np.ndarray, valid: np.ndarray, eps: float,
               limit: int | None = None) -> tuple[np.ndarray, np.ndarray, np.ndarray] | None:
    """(src, dst, over) of :meth:`~bvtheory.proofs._cells.Leaves.successors` computed in C, sorted
    by src; with ``limit``, an image meeting more than ``limit`` leaves contributes no pair and is
    marked in ``over`` (n,) (all False without a limit). None where the compiled lookup is
    unavailable (the caller then uses NumPy)."""
    d = leaves.dim
    if d > MAX_DIM or (leaves.n and int(leaves.level.max()) > 22):
        return None
    lib = _lib()
    if lib is None:
        return None
    base = np.array(leaves.base, np.int64)
    per = np.array(leaves.periodic, np.int64)
    dom_lo = np.ascontiguousarray(leaves.dom_lo, float)
    h0 = np.ascontiguousarray((leaves.dom_hi - leaves.dom_lo) / base.astype(float))
    level = np.ascontiguousarray(leaves.level, np.int64)
    index = np.ascontiguousarray(leaves.index, np.int64)
    which = np.flatnonzero(valid).astype(np.int64)
    ilo = np.ascontiguousarray(ilo, float)
    ihi = np.ascontiguousarray(ihi, float)
    lim = 0 if limit is None or limit >= 2**20 else max(1, int(limit))   # a huge limit: counted after
    # room for the usual 10-20 successors an image; a second pass with the exact count otherwise
    cap = 24 * which.size + 4096
    flags = np.zeros(which.size, np.uint8)
    for _ in range(2):
        src = np.empty(cap, np.int64)
        dst = np.empty(cap, np.int64)
        total = lib.bv_successors(ctypes.c_int64(d), _p(base), _p(per), _p(dom_lo), _p(h0), ctypes.c_double(eps),
                                  ctypes.c_int64(leaves.n), _p(level), _p(index), ctypes.c_int64(which.size),
                                  _p(which), _p(ilo), _p(ihi), ctypes.c_int64(lim), _p(flags), ctypes.c_int64(cap),
                                  _p(src), _p(dst))
        if total < 0:
            if total == -1:
                raise MemoryError("the compiled successor lookup could not allocate its tree")
            return None
        if total <= cap:
            src, dst = src[:total], dst[:total]
            over = np.zeros(leaves.n, bool)
            over[which] = flags.astype(bool)
            if limit is not None and not lim:
                over = np.bincount(src, minlength=leaves.n) > limit
                keep = ~over[src]
                src, dst = src[keep], dst[keep]
            return src, dst, over
        cap = int(total)
    raise AssertionError("the compiled successor lookup changed its count")  # pragma: no cover


def _edges(n: int, src: np.ndarray, dst: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The edge lists as contiguous int64 arrays for the C helpers; IndexError where an edge names a
    cell outside 0..n-1 (the C code does not check)."""
    src = np.ascontiguousarray(src, np.int64)
    dst = np.ascontiguousarray(dst, np.int64)
    # seen as unsigned, a negative index is above every n: one reduction per array checks both ends
    if src.size and (int(src.view(np.uint64).max()) >= n or int(dst.view(np.uint64).max()) >= n):
        raise IndexError("an edge names a cell outside 0..n-1")
    return src, dst


def propagate(n: int, src: np.ndarray, dst: np.ndarray, base: np.ndarray, candidate: np.ndarray,
              good0: np.ndarray) -> tuple[np.ndarray, np.ndarray] | None:
    """:func:`bvtheory.proofs._labels.propagate` in C (the same labels and ranks); None where the
    compiled helper is unavailable."""
    lib = _lib()
    if lib is None:
        return None
    src, dst = _edges(n, src, dst)
    u8 = [np.ascontiguousarray(a, np.uint8) for a in (base, candidate, good0)]
    labelled = np.empty(n, np.uint8)
    rank = np.empty(n, np.int32)
    if lib.bv_propagate(ctypes.c_int64(n), ctypes.c_int64(src.size), _p(src), _p(dst), *(_p(a) for a in u8),
                        _p(labelled), _p(rank)) < 0:
        raise MemoryError("the compiled label propagation could not allocate its lists")
    return labelled.astype(bool), rank


def _marks(fn: str, n: int, src: np.ndarray, dst: np.ndarray, a: np.ndarray, b: np.ndarray) -> np.ndarray | None:
    lib = _lib()
    if lib is None:
        return None
    src, dst = _edges(n, src, dst)
    a8, b8 = np.ascontiguousarray(a, np.uint8), np.ascontiguousarray(b, np.uint8)
    out = np.empty(n, np.uint8)
    if getattr(lib, fn)(ctypes.c_int64(n), ctypes.c_int64(src.size), _p(src), _p(dst), _p(a8), _p(b8), _p(out)) < 0:
        raise MemoryError(f"the compiled {fn} could not allocate its lists")
    return out.astype(bool)


def relevant(n: int, src: np.ndarray, dst: np.ndarray, unresolved: np.ndarray, start: np.ndarray) -> \
        np.ndarray | None:
    """The cells reachable from the unresolved start cells along edges between unresolved cells
    (the radial prover's ``_relevant``) in C; None where the helper is unavailable."""
    return _marks("bv_relevant", n, src, dst, unresolved, start)


def stuck(n: int, src: np.ndarray, dst: np.ndarray, unres: np.ndarray, rel: np.ndarray) -> np.ndarray | None:
    """The relevant cells on a cycle of the edges rel -> unres (or with a self-loop) or with no
    such edge (the radial prover's ``_stuck``) in C; None where the helper is unavailable."""
    return _marks("bv_stuck", n, src, dst, unres, rel)


def label_grid(leaves: Any, val: np.ndarray, L: int) -> np.ndarray | None:
    """The label map's grid (flat, n_r x n_alpha cells of level ``L``) of the radial prover's
    ``label_map`` in C: each grid cell the common value ``val`` of the leaves holding or inside it,
    0 where they differ; None where the helper is unavailable or the leaves are not 2-D."""
    if leaves.dim != 2:
        return None
    lib = _lib()
    if lib is None:
        return None
    nr, na = (int(v) for v in np.array(leaves.base, np.int64) << L)
    level = np.ascontiguousarray(leaves.level, np.int64)
    index = np.ascontiguousarray(leaves.index, np.int64)
    v8 = np.ascontiguousarray(val, np.int8)
    out = np.empty(nr * na, np.int8)
    if lib.bv_label_grid(ctypes.c_int64(leaves.n), ctypes.c_int64(L), ctypes.c_int64(nr), ctypes.c_int64(na),
                         _p(level), _p(index), _p(v8), _p(out)) < 0:
        raise MemoryError("the compiled label map could not allocate its grid")
    return out
