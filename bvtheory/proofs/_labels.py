"""Cell labels and the all-successors rule that proves them.

A cell is *reach* when every successor is reach (or inside the target), *leave* when every
successor is leave (or outside), with ranks (edges along the longest path to the target or the
outside) that prove no orbit stays among the labelled cells forever. :func:`propagate` labels a
graph backwards in O(V + E); both provers use it.
"""

from __future__ import annotations

import numpy as np

#: Labels as stored in the certificate (``label`` array).
UNRESOLVED, REACH, LEAVE = 0, 1, 2
LABELS = {UNRESOLVED: "unresolved", REACH: "reach", LEAVE: "leave"}


def propagate(n: int, src: np.ndarray, dst: np.ndarray, base: np.ndarray, candidate: np.ndarray,
              good0: np.ndarray, backend: str = "auto") -> tuple[np.ndarray, np.ndarray]:
    """All-successors backward propagation in O(V + E).

    ``base``: cells labelled with rank 0; ``good0``: further cells that count as good successors
    without a label of their own (cells inside N); ``candidate``: cells that may be labelled
    (their successor lists are complete). A candidate is labelled once *every* successor is good,
    with rank 1 + the largest rank among its successors (the round in which it is labelled).
    Returns (labelled (n,) bool, rank (n,) int32, -1 where not labelled). ``backend`` "auto": the
    compiled loop (:mod:`bvtheory.proofs._cgraph`) where available; "numpy": this NumPy one."""
    if backend not in ("auto", "numpy"):
        raise ValueError(f"`backend` must be 'auto' or 'numpy', got {backend!r}")
    if backend == "auto":
        from ._cgraph import propagate as compiled_propagate

        out = compiled_propagate(n, src, dst, base, candidate, good0)
        if out is not None:
            return out
    rank = np.full(n, -1, np.int32)
    rank[base] = 0
    labelled = base.copy()
    good = base | good0
    active = candidate & ~good
    e = active[src] & ~good[dst]
    s, d = src[e], dst[e]
    pending = np.bincount(s, minlength=n)
    order = np.argsort(d, kind="stable")
    s_sorted = s[order]
    ptr = np.searchsorted(d[order], np.arange(n + 1))
    newly = np.flatnonzero(active & (pending == 0))
    t = 1
    while newly.size:
        labelled[newly] = True
        rank[newly] = t
        starts, cnt = ptr[newly], ptr[newly + 1] - ptr[newly]
        tot = int(cnt.sum())
        idx = np.repeat(starts - (np.cumsum(cnt) - cnt), cnt) + np.arange(tot)
        preds = s_sorted[idx]
        hits = np.bincount(preds, minlength=n)
        pending -= hits
        newly = np.flatnonzero((hits > 0) & active & ~labelled & (pending == 0))
        t += 1
    return labelled, rank
