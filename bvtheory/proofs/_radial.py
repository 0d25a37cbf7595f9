r"""The adaptive radial prover: coarse cells first, refined only where the answer can still change.

:func:`prove_radial_basin` proves, for cells of D = [0, r_max] x [-pi, pi) of the exact (r, alpha)
Euler map (:mod:`bvtheory.proofs._reduced_map`), reach / leave / unresolved (the argument of
docs/proofs.md), on a subdivision that is refined where it matters:

1. **Start coarse.** A base grid (``resolution``) of leaves (:class:`~bvtheory.proofs._cells.Leaves`).
2. **Push** every leaf that has no image yet through k Euler steps (the compiled engine,
   :mod:`bvtheory.proofs._cengine`, or the NumPy reference; :mod:`bvtheory.proofs._lohner`).
3. **Graph and labels** from all stored images: successors by the multi-level lookup, the
   all-successors rule with ranks (reach: every successor reach or inside the target, rank 0 when
   the image lies in the target; leave: every successor leave or outside, rank 0 when the image
   lies entirely outside D).
4. **Refine** the unresolved leaves that matter: those of positive start measure and every
   unresolved leaf an unresolved start leaf's image meets, transitively (what blocks them), each
   into its 2^2 children, as deep as ``max_depth`` levels below the base grid, within
   ``max_cells`` cells pushed in all; children of the largest start measure first when the budget
   binds. Only the new leaves are pushed; the graph is rebuilt from the stored images.
5. **Stop** as soon as the question is settled (``decide``: reach >= decide, or
   1 - leave < decide), or the unresolved share is at most ``tolerance`` (``decide=None``), or the
   budget or the depth is exhausted, or (no target and no leaving cell) nothing can be settled;
   ``stats["stop"]`` says which.

Which cells are refined never enters the proof: every label rests on its own cell's image and its
successors' labels, whatever the subdivision.
"""

from __future__ import annotations

import dataclasses
import functools
import math
import time
from dataclasses import dataclass
from typing import Any

import numpy as np

from ..integrate import PAPER_DT
from ..sampling import DEFAULT_HALF_WIDTH, HEADING_SPREAD
from ..vehicle import Vehicle
from ._arguments import two_sensor_attractor
from ._cells import MAX_LEVEL, Leaves
from ._cengine import CEngine, make_engine
from ._escape import Escape, prove_escape
from ._images import DEFAULT_MAX_GROWTH, DEFAULT_T_MAX
from ._interval_map import interval_map
from ._labels import LABELS, LEAVE, REACH, UNRESOLVED, propagate
from ._lohner import DEFAULT_PAD, Disc, EngineMap, LabelMap, Pushed, PushSettings
from ._radial_target import KStepTarget, Target, prove_kstep_target, prove_target
from ._reduced_map import map_params, reduced_map
from ._result import DEFAULT_RESOLUTION, BasinProof
from ._start_measure import start_measure

#: Default base grid (r cells, alpha cells) of the adaptive prover.
DEFAULT_BASE = DEFAULT_RESOLUTION
#: Default deepest refinement below the base grid (16 x 2^7 = 2048 cells per axis at the finest).
DEFAULT_MAX_DEPTH = 7
#: Default budget: cells pushed in all (base grid and every refinement).
DEFAULT_MAX_CELLS = 40_000
#: Default unresolved share at which the full fractions (``decide=None``) stop refining.
DEFAULT_TOLERANCE = 0.01
#: Largest cell budget (``max_cells``) and base grid any proof may ask for: about 1 kB of arrays a
#: cell, so a million cells is a gigabyte. ``BVTHEORY_MAX_PROOF_CELLS`` raises it.
MAX_PROOF_CELLS = 1_000_000
#: Most Euler steps one graph edge may span (k_max = t_max / dt): a cell's enclosures are kept
#: step by step for its certificate. ``BVTHEORY_MAX_EDGE_STEPS`` raises it.
MAX_EDGE_STEPS = 10_000
#: Most Euler steps of interval evaluation a proof may ask for (max_cells x k_max), about an hour
#: on one core at 3 us a step. ``BVTHEORY_MAX_PROOF_STEPS`` raises it.
MAX_PROOF_STEPS = 1e9


@dataclass
class _Round:
    leaves: Leaves
    img: Pushed
    lo: np.ndarray
    hi: np.ndarray
    meas: np.ndarray
    label: np.ndarray
    rank: np.ndarray
    src: np.ndarray
    dst: np.ndarray
    info: dict


def _in_target(target: Any, lo: np.ndarray, hi: np.ndarray, img: Pushed, old: tuple | None = None,
               kept: np.ndarray | None = None, bbox: tuple | None = None) -> tuple[np.ndarray, np.ndarray]:
    """(leaf box inside the target, image inside the target) per leaf; after a refinement
    (``kept``: the old row of each leaf, -1 for new ones) only the new leaves are tested (a kept
    leaf's box and image are unchanged)."""
    n = lo.shape[0]
    if target is None:
        return np.zeros(n, bool), np.zeros(n, bool)
    bbox = target.bounding_box() if bbox is None else bbox
    if old is None or kept is None:
        return _contains(target, lo, hi, bbox), _contains(target, img.lo, img.hi, bbox)
    new = kept < 0
    return (_carry(old[0], kept, _contains(target, lo[new], hi[new], bbox)),
            _carry(old[1], kept, _contains(target, img.lo[new], img.hi[new], bbox)))


def _contains(target: Any, lo: np.ndarray, hi: np.ndarray, bbox: tuple) -> np.ndarray:
    """``target.contains`` of the boxes (n, 2), evaluated only for those whose r-interval lies in
    the target's bounding box (an outward-rounded box holding N: a box outside it in r is not in
    N, whatever its alpha; ``bbox``: ``target.bounding_box()``)."""
    blo, bhi = bbox
    with np.errstate(invalid="ignore"):
        cand = np.flatnonzero((lo[:, 0] >= blo[0]) & (hi[:, 0] <= bhi[0]))
        out = np.zeros(lo.shape[0], bool)
        if cand.size:
            out[cand] = target.contains(lo[cand], hi[cand])
    return out


def _label(leaves: Leaves, lo: np.ndarray, hi: np.ndarray, img: Pushed, target: Any, r_max: float,
           src: np.ndarray, dst: np.ndarray, inside: tuple | None = None,
           incomplete: np.ndarray | None = None, escape: Escape | None = None,
           escaped: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray, dict]:
    """Labels and ranks of every leaf by the all-successors rule (docs/proofs.md), on the edges
    (src, dst): every leaf meeting each finite image, except for the ``incomplete`` leaves (their
    successors are not listed, so they are labelled only with rank 0). ``inside``:
    :func:`_in_target` of the leaves (computed here when None). ``escape``: a proved escape region
    (:mod:`bvtheory.proofs._escape`); an image inside it leaves with rank 0, as one entirely
    outside D does; ``escaped``: ``escape.contains`` of the images, when already known."""
    n = leaves.n
    listed = np.ones(n, bool) if incomplete is None else ~incomplete
    ilo, ihi, stays, finite = img.lo, img.hi, img.stays, img.finite
    with np.errstate(invalid="ignore"):
        meets_out = ~finite | ~(ihi[:, 0] <= r_max)
        all_out = finite & (ilo[:, 0] > r_max)
    if escape is not None:
        all_out |= finite & (escape.contains(ilo, ihi) if escaped is None else escaped)
    label = np.zeros(n, np.int8)
    rank = np.full(n, -1, np.int32)
    info: dict[str, Any] = {"edges": int(src.size)}
    if target is not None:
        cover, img_in = _in_target(target, lo, hi, img) if inside is None else inside
        in_n_img = img_in & finite & stays & ~meets_out
        cand = finite & stays & ~meets_out & listed
        reach, rr = propagate(n, src, dst, in_n_img, cand, cover & ~in_n_img)
        label[reach] = REACH
        rank[reach] = rr[reach]
        info["cells_in_target"] = int(cover.sum())
    cand = finite & ~all_out & (label == UNRESOLVED) & listed
    leave, lr = propagate(n, src, dst, all_out, cand, np.zeros(n, bool))
    leave &= label == UNRESOLVED
    label[leave] = LEAVE
    rank[leave] = lr[leave]
    return label, rank, info


#: A leaf whose image meets more leaves than this gets no successor list (it is "incomplete" and
#: can be labelled only with rank 0): such an image is far wider than the leaves it meets. In the
#: four benchmark proofs no leaf with more than 91 successors was labelled, while the unresolved
#: leaves with more than 100 held most of the edges (164,000 of 213,000 for F = 3.97 - s).
#: Refinement splits such leaves as stuck (they have no listed unresolved successor). A refinement
#: only adds leaves to an image's list, so an incomplete leaf stays incomplete until it is split.
MAX_SUCCESSORS = 128


def _update_edges(old_n: int, leaves: Leaves, kept: np.ndarray, img: Pushed, src: np.ndarray,
                  dst: np.ndarray, incomplete: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The edges after a refinement: an old edge stays (renumbered) unless its source was split or
    its source's image met a split leaf; those sources and the new leaves get their successors
    looked up again (without the images meeting more than :data:`MAX_SUCCESSORS` leaves: those are
    incomplete). An incomplete leaf that was not split stays incomplete. ``img``: the images of
    the refined leaves (new rows). :func:`_old_edges` and :func:`_new_edges` give the same edges
    in two parts, the first from the old images alone."""
    new_of_old, keep_e, redo_old, was = _renumber(old_n, kept, src, dst, incomplete)
    redo = kept < 0
    redo[new_of_old[redo_old]] = True
    s2, d2, over = leaves.successors_capped(img.lo, img.hi, img.finite & redo & ~was, MAX_SUCCESSORS)
    return (np.concatenate([new_of_old[src[keep_e]], s2]), np.concatenate([new_of_old[dst[keep_e]], d2]),
            was | over)


def _renumber(old_n: int, kept: np.ndarray, src: np.ndarray, dst: np.ndarray,
              incomplete: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Of :func:`_update_edges`: (the new row of each old leaf or -1, the old edges kept, the old
    leaves kept whose image met a split leaf, the incomplete flags in the new rows)."""
    new_of_old = np.full(old_n, -1, np.int64)
    stay = kept >= 0
    new_of_old[kept[stay]] = np.flatnonzero(stay)
    split = new_of_old < 0
    dirty = np.zeros(old_n, bool)
    dirty[src[split[dst]]] = True
    keep_e = ~(split | dirty)[src]
    was = _carry(incomplete, kept, np.zeros(int(np.count_nonzero(~stay)), bool))
    return new_of_old, keep_e, np.flatnonzero(dirty & ~split & ~incomplete), was


def _old_edges(old_n: int, leaves: Leaves, kept: np.ndarray, old_img: Pushed, src: np.ndarray, dst: np.ndarray,
               incomplete: np.ndarray) -> tuple:
    """The part of :func:`_update_edges` that needs only the images from before a refinement
    (``old_img``, in the old rows; a kept leaf's image is unchanged): the kept edges renumbered and
    the sources whose image met a split leaf looked up again among the new leaves. It can run
    while the new leaves are pushed (:func:`_new_edges` adds theirs)."""
    new_of_old, keep_e, redo_old, was = _renumber(old_n, kept, src, dst, incomplete)
    redo = np.zeros(old_n, bool)
    redo[redo_old] = True
    # looked up in the old rows (a kept leaf keeps its order: the pairs come out as in one lookup)
    s2, d2, over = leaves.successors_capped(old_img.lo, old_img.hi, old_img.finite & redo, MAX_SUCCESSORS)
    inc = was.copy()
    inc[new_of_old[np.flatnonzero(over[:old_n] & redo)]] = True
    return (np.concatenate([new_of_old[src[keep_e]], new_of_old[s2]]),
            np.concatenate([new_of_old[dst[keep_e]], d2]), inc, kept < 0)


def _new_edges(leaves: Leaves, img: Pushed, old: tuple) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """:func:`_update_edges` from :func:`_old_edges`'s part: the new leaves' successors added, once
    their images (``img``, in the new rows) are known."""
    s, d, inc, new = old
    s3, d3, over = leaves.successors_capped(img.lo, img.hi, img.finite & new, MAX_SUCCESSORS)
    return np.concatenate([s, s3]), np.concatenate([d, d3]), inc | (over & new)


def _relevant(n: int, src: np.ndarray, dst: np.ndarray, unresolved: np.ndarray, start: np.ndarray,
              backend: str = "auto") -> np.ndarray:
    """Unresolved leaves reachable from unresolved start leaves along edges between unresolved
    leaves (the start leaves included): what can still change a start leaf's label. ``backend``
    "auto": the compiled search (:mod:`bvtheory.proofs._cgraph`) where available, else SciPy."""
    if backend == "auto":
        from ._cgraph import relevant

        out = relevant(n, src, dst, unresolved, start)
        if out is not None:
            return out
    from scipy.sparse import csr_matrix
    from scipy.sparse.csgraph import breadth_first_order

    seeds = np.flatnonzero(unresolved & start)
    if not seeds.size:
        return np.zeros(n, bool)
    e = unresolved[src] & unresolved[dst]
    s, d = src[e], dst[e]
    # one virtual node (index n) with an edge to every seed
    s = np.concatenate([s, np.full(seeds.size, n)])
    d = np.concatenate([d, seeds])
    g = csr_matrix((np.ones(s.size, np.int8), (s, d)), shape=(n + 1, n + 1))
    order = breadth_first_order(g, n, directed=True, return_predecessors=False)
    out = np.zeros(n + 1, bool)
    out[order] = True
    return out[:n]


STRATEGY = "scc"
#: Rounds a cell may wait for the cells it depends on before it is refined itself.
MAX_WAIT = 1


TARGET_FIRST = True
#: Near the target, cells are refined first until they are at most this fraction of the target's
#: bounding box wide (per axis): a tiny target is reached only by cells small against it.
TARGET_CELL_FRACTION = 0.25
#: Refine the cells near the target several levels in one round (:func:`_deepen_near_target`)
#: instead of one level a round.
TARGET_DEEPEN = True


def _near_target(lo: np.ndarray, hi: np.ndarray, leaves: Leaves, target: Any, unres: np.ndarray,
                 max_depth: int, bbox: tuple | None = None) -> np.ndarray:
    """Unresolved leaves meeting the target's bounding box that are wider than
    :data:`TARGET_CELL_FRACTION` of it in some axis (a refinement heuristic: not part of the
    proof)."""
    if target is None:
        return np.zeros(leaves.n, bool)
    blo, bhi = target.bounding_box() if bbox is None else bbox
    out = np.zeros(lo.shape[0], bool)
    rows = np.flatnonzero(unres & (leaves.level < max_depth) & (lo[:, 0] <= bhi[0]) & (hi[:, 0] >= blo[0]))
    a_lo, a_hi = lo[rows, 1], hi[rows, 1]
    meets = np.zeros(rows.size, bool)
    for turn in (-2 * math.pi, 0.0, 2 * math.pi):   # the box may straddle alpha = +-pi
        meets |= (a_lo <= bhi[1] + turn) & (a_hi >= blo[1] + turn)
    big = np.any((hi[rows] - lo[rows]) > TARGET_CELL_FRACTION * (bhi - blo), axis=1)
    out[rows] = meets & big
    return out


def _deepen_near_target(leaves: Leaves, kept: np.ndarray, lo: np.ndarray, hi: np.ndarray, target: Any,
                        max_depth: int, room: int, bbox: tuple | None = None) -> tuple[Leaves, np.ndarray,
                                                                                       np.ndarray, np.ndarray]:
    """After a refinement near the target: split the new children that still meet the target's
    bounding box and are wider than :data:`TARGET_CELL_FRACTION` of it again, level after level
    in the same round (none of them is pushed before it is small enough), while the new leaves
    stay within ``room`` cells. Returns (leaves, ``kept`` composed: the old row of each leaf or
    -1, lo, hi). A refinement heuristic: not part of the proof."""
    while True:
        fresh = kept < 0
        more = _near_target(lo, hi, leaves, target, fresh, max_depth, bbox)
        if more.any():   # a child inside the target is settled as it is
            with np.errstate(invalid="ignore"):
                more[more] = ~target.contains(lo[more], hi[more])
        n_new = int(fresh.sum())
        if not more.any() or n_new + 3 * int(more.sum()) > room:
            return leaves, kept, lo, hi
        leaves, kept2, _ = leaves.refine(more)
        kept = np.where(kept2 >= 0, kept[np.maximum(kept2, 0)], -1)
        lo, hi = _boxes(leaves, kept2, lo, hi)


def _stuck(n: int, src: np.ndarray, dst: np.ndarray, unres: np.ndarray, rel: np.ndarray,
           backend: str = "auto") -> np.ndarray:
    """The relevant leaves that cannot be resolved by refining others: those on a cycle of the
    unresolved graph (a strongly connected component with an edge inside it) and those with no
    unresolved successor (their own image is the obstacle). The others (on the acyclic part) may
    be resolved once what they map into is. ``backend`` "auto": the compiled Tarjan search
    (:mod:`bvtheory.proofs._cgraph`) where available, else SciPy."""
    if backend == "auto":
        from ._cgraph import stuck

        out = stuck(n, src, dst, unres, rel)
        if out is not None:
            return out
    from scipy.sparse import csr_matrix
    from scipy.sparse.csgraph import connected_components

    e = rel[src] & unres[dst]
    s, d = src[e], dst[e]
    g = csr_matrix((np.ones(s.size, np.int8), (s, d)), shape=(n, n))
    _, comp = connected_components(g, directed=True, connection="strong")
    size = np.bincount(comp, minlength=n)
    cyc = size[comp] > 1
    selfloop = np.zeros(n, bool)
    selfloop[s[s == d]] = True
    has_unres = np.zeros(n, bool)
    has_unres[s] = True
    return rel & (cyc | selfloop | ~has_unres)


def _prove(vehicle: Any, *, half_width: float, heading_spread: float, base: tuple[int, int], k_max: int,
                       dt: float, r_max: float, max_growth: float, decide: float | None, tolerance: float,
                       max_cells: int, max_depth: int, attractor: Any = None, backend: str = "auto",
                       pad: float = DEFAULT_PAD) -> BasinProof:
    """The adaptive (r, alpha) proof (arguments validated by :func:`bvtheory.prove_basin`; see the
    module doc)."""
    t0 = time.perf_counter()
    att = two_sensor_attractor(vehicle, attractor)
    if att.kind == "curve" and att.radius is not None and not float(att.radius) < r_max:
        raise ValueError(f"the region r <= r_max = {r_max:.6g} does not contain the rest circle (r* = "
                         f"{float(att.radius):.6g}): 'leave' (beyond r_max) would include coming to rest; "
                         "pass a larger `half_width` (r_max = LEFT_FACTOR x half_width) or `r_max`")
    fmap = reduced_map(vehicle)
    imap = interval_map(fmap, map_params(vehicle, dt))
    settings = PushSettings(k_max=k_max, max_growth=max_growth, region=Disc(r_max), target=None, pad=pad)
    engine = make_engine(imap, settings, backend)
    t_build = time.perf_counter() - t0
    with np.errstate(all="ignore"):
        target, reason = _find_target(vehicle, EngineMap(engine), r_max, att)
    engine = engine.with_settings(dataclasses.replace(settings, target=target))
    t_target = time.perf_counter() - t0 - t_build
    t1 = time.perf_counter()
    with np.errstate(all="ignore"):
        escape = prove_escape(EngineMap(engine), r_max) if ESCAPE else None
    t_escape = time.perf_counter() - t1
    leaves = Leaves.uniform([0.0, -math.pi], [r_max, math.pi], base, (False, True))
    lo, hi = leaves.boxes()
    t1 = time.perf_counter()
    if escape is not None and LABEL_STOP:
        none = np.zeros(leaves.n, bool)
        img = engine.with_settings(dataclasses.replace(engine.settings, labelled=label_map(
            leaves, np.zeros(leaves.n, np.int8), none, escape))).push(lo, hi)
    else:
        img = engine.push(lo, hi)
    src, dst, incomplete = leaves.successors_capped(img.lo, img.hi, img.finite, MAX_SUCCESSORS)
    pushed = leaves.n
    steps = int(img.k.sum())
    push_time = time.perf_counter() - t1
    edge_time = 0.0
    stats: dict[str, Any] = {"rounds": [], "engine": engine.name, "build_time": t_build, "target_time": t_target,
                             "escape_time": t_escape, "escape": None if escape is None else escape.to_dict(),
                             "max_cells": max_cells,
                             "max_depth": max_depth, "decide": decide, "tolerance": tolerance}
    stop = ""
    waited = np.zeros(leaves.n, np.int64)
    bbox = None if target is None else target.bounding_box()
    inside = _in_target(target, lo, hi, img, bbox=bbox)
    meas = start_measure(lo, hi, half_width, heading_spread)
    escaped = None if escape is None else escape.contains(img.lo, img.hi)
    esc_cells = None if escape is None else escape_grid(leaves, escape)
    while True:
        t2 = time.perf_counter()
        label, rank, info = _label(leaves, lo, hi, img, target, r_max, src, dst, inside, incomplete, escape,
                                   escaped)
        fr = _fractions(meas, label)
        t3 = time.perf_counter()
        stats["rounds"].append({"cells": leaves.n, "pushed": pushed, "steps": steps, "depth": int(leaves.level.max()),
                                "push_time": push_time - edge_time, "graph_time": t3 - t2 + edge_time, **fr, **info,
                                "mean_k": float(img.k.mean())})
        if decide is not None:
            if fr["reach"] >= decide:
                stop = f"settled: reach {fr['reach']:.4f} >= {decide:g}"
                break
            if 1.0 - fr["leave"] < decide:
                stop = f"settled: 1 - leave = {1.0 - fr['leave']:.4f} < {decide:g}"
                break
        elif fr["unresolved"] <= tolerance:
            stop = f"unresolved {fr['unresolved']:.4f} <= tolerance {tolerance:g}"
            break
        if target is None and fr["leave"] == 0.0 and len(stats["rounds"]) >= 2:
            stop = ("nothing can be settled: there is no target to reach and no start cell is proved to leave "
                    f"(after {pushed} cells)")
            break
        unres = label == UNRESOLVED
        rel = _relevant(leaves.n, src, dst, unres, meas > 0) & (leaves.level < max_depth)
        near = (_near_target(lo, hi, leaves, target, unres, max_depth, bbox) if TARGET_FIRST
                else np.zeros(leaves.n, bool))
        if near.any():
            rel = near
        elif STRATEGY == "scc":
            stuck = _stuck(leaves.n, src, dst, unres, rel)
            go = stuck | (rel & (waited >= MAX_WAIT))
            if go.any():
                waited = np.where(rel & ~go, waited + 1, 0)
                rel = go
        cand = np.flatnonzero(rel)
        if not cand.size:
            stop = f"no unresolved cell left to refine within max_depth = {max_depth}" + _open(decide, fr)
            break
        room = (max_cells - pushed) // 4
        if room < 1:
            stop = f"cell budget spent: {pushed} cells pushed (max_cells = {max_cells})" + _open(decide, fr)
            break
        if cand.size > room:
            order = np.argsort(-meas[cand], kind="stable")
            cand = np.sort(cand[order[:room]])
        t1 = time.perf_counter()
        old_n = leaves.n
        if LABEL_STOP:
            lmap = label_map(leaves, label, (label == REACH) | inside[0], escape, escape_cells=esc_cells)
            pusher = engine.with_settings(dataclasses.replace(engine.settings, labelled=lmap))
        else:
            pusher = engine
        leaves, kept, _parent = leaves.refine(cand)
        lo, hi = _boxes(leaves, kept, lo, hi)
        if near.any() and TARGET_DEEPEN:
            leaves, kept, lo, hi = _deepen_near_target(leaves, kept, lo, hi, target, max_depth,
                                                       max_cells - pushed, bbox)
        new = kept < 0
        lo_new, hi_new = lo[new], hi[new]
        before: dict[str, Any] = {}
        overlap = isinstance(pusher, CEngine) and pusher.threads > 1
        if overlap:
            # what needs no new image is done by this thread while the others start the push
            work = functools.partial(_before_push, before, lo_new, hi_new, half_width, heading_spread, old_n,
                                     leaves, kept, img, src, dst, incomplete)
            fresh = pusher.push(lo_new, hi_new, during=work)
        else:
            fresh = pusher.push(lo_new, hi_new)
            before.update(meas=start_measure(lo_new, hi_new, half_width, heading_spread), time=0.0)
        img = _combine(img, kept, fresh)
        inside = _in_target(target, lo, hi, img, inside, kept, bbox)
        # a kept leaf's box and image are unchanged: only the new rows are evaluated
        meas = _carry(meas, kept, before["meas"])
        if escape is not None and escaped is not None:
            escaped = _carry(escaped, kept, escape.contains(fresh.lo, fresh.hi))
        t4 = time.perf_counter()
        if overlap:
            src, dst, incomplete = _new_edges(leaves, img, before["edges"])
        else:   # one lookup (its tree built once)
            src, dst, incomplete = _update_edges(old_n, leaves, kept, img, src, dst, incomplete)
        edge_time = time.perf_counter() - t4 + before["time"]
        waited = np.where(kept >= 0, waited[np.maximum(kept, 0)], 0)
        pushed += int(new.sum())
        steps += int(fresh.k.sum())
        push_time = time.perf_counter() - t1
    stats["stop"] = stop
    stats["pushed"] = pushed
    stats["steps"] = steps
    hyps = _hypotheses(vehicle, dt, r_max, target, escape)
    return BasinProof(vehicle, fr["reach"], fr["leave"], fr["unresolved"], lo, hi, label, img.k, img.lo, img.hi,
                      img.stays, rank, meas, target, leaves, r_max, half_width, heading_spread, dt, tuple(base),
                      k_max, "two-sensor", "r-alpha", tuple(hyps), reason, time.perf_counter() - t0, stats,
                      engine=engine, escape=escape)


#: Stop a pushed cell where its enclosure lies in settled leaves (a stopping rule: the labels still
#: come from the successors of the final image).
LABEL_STOP = True
#: Prove an escape region (:mod:`bvtheory.proofs._escape`) and use it: an image inside it leaves
#: (rank 0), and a push stops there.
ESCAPE = True
#: Most cells of the label map (its level is the deepest whose grid stays within this).
LABEL_MAP_CELLS = 2**16


def label_map(leaves: Leaves, label: np.ndarray, good: np.ndarray, escape: Escape | None = None,
              backend: str = "auto", escape_cells: np.ndarray | None = None) -> LabelMap:
    """The :class:`~bvtheory.proofs._lohner.LabelMap` of the current labels: on the level-L grid
    of D (the deepest with at most :data:`LABEL_MAP_CELLS` cells), 1 where every leaf in (or
    holding) the grid cell is reach or inside the target (``good``), 2 where every one is leave
    or the grid cell lies in the proved escape region ``escape``. ``backend`` "auto": the grid
    filled in C (:mod:`bvtheory.proofs._cgraph`) where available; "numpy": in NumPy.
    ``escape_cells``: :func:`escape_grid` of ``escape`` when already known (it does not change
    between rounds)."""
    from ._cgraph import label_grid

    L, nr, na, h = _label_map_grid(leaves)
    val = np.where(good, 1, np.where(label == LEAVE, 2, 0)).astype(np.int8)
    out = label_grid(leaves, val, L) if backend == "auto" else None
    if out is None:
        out = _label_grid_numpy(leaves, val, L, nr, na)
    if escape is not None:
        out[escape_grid(leaves, escape) if escape_cells is None else escape_cells] = 2
    return LabelMap(out.reshape(nr, na), float(leaves.dom_lo[0]), float(h[0]), float(leaves.dom_lo[1]), float(h[1]))


def _label_map_grid(leaves: Leaves) -> tuple[int, int, int, np.ndarray]:
    """(L, n_r, n_alpha, cell widths) of the label map's grid of ``leaves``' domain (see
    :func:`label_map`)."""
    nb = np.array(leaves.base, np.int64)
    L = 0
    while int(np.prod(nb << (L + 1))) <= LABEL_MAP_CELLS:
        L += 1
    nr, na = (int(v) for v in nb << L)
    return L, nr, na, (leaves.dom_hi - leaves.dom_lo) / np.array([nr, na], float)


def escape_grid(leaves: Leaves, escape: Escape) -> np.ndarray:
    """The label map's grid cells (flat, bool) that lie in the escape region ``escape``."""
    _, nr, na, h = _label_map_grid(leaves)
    return escape.grid_inside(leaves.dom_lo[0] + h[0] * np.arange(nr + 1),
                              leaves.dom_lo[1] + h[1] * np.arange(na + 1)).ravel()


def _label_grid_numpy(leaves: Leaves, val: np.ndarray, L: int, nr: int, na: int) -> np.ndarray:
    """The label map's flat grid in NumPy (see :func:`label_map`)."""
    out = np.zeros(nr * na, np.int8)
    lv, ix = leaves.level, leaves.index
    # a leaf at level l <= L covers a block of s = 2^(L - l) grid cells per axis: level by level,
    # the grid seen as blocks (a view) takes each leaf's value
    for level in np.unique(lv[lv <= L]):
        at = np.flatnonzero(lv == level)
        s = 1 << int(L - level)
        blocks = out.reshape(nr // s, s, na // s, s).swapaxes(1, 2)
        blocks[ix[at, 0], ix[at, 1]] = val[at, None, None]
    # grid cells split into deeper leaves: the common value of those leaves, else 0
    deep = np.flatnonzero(lv > L)
    if deep.size:
        sh = (lv[deep] - L)[:, None]
        anc = ix[deep] >> sh
        code = anc[:, 0] * na + anc[:, 1]
        vd = val[deep]
        total = np.bincount(code, minlength=nr * na)
        cells = np.flatnonzero(total)
        common = np.zeros(cells.size, np.int8)
        for v in (1, 2):
            common[np.bincount(code[vd == v], minlength=nr * na)[cells] == total[cells]] = v
        out[cells] = common
    return out


def _open(decide: float | None, fr: dict) -> str:
    """What is still open when the refinement stops unsettled."""
    if decide is None:
        return f"; unresolved {fr['unresolved']:.4f}"
    return (f"; the question is not settled: [reach, 1 - leave] = [{fr['reach']:.4f}, {1.0 - fr['leave']:.4f}] "
            f"holds {decide:g}")


def _before_push(out: dict, lo_new: np.ndarray, hi_new: np.ndarray, half_width: float, heading_spread: float,
                 old_n: int, leaves: Leaves, kept: np.ndarray, old_img: Pushed, src: np.ndarray, dst: np.ndarray,
                 incomplete: np.ndarray) -> None:
    """What a round needs that no new image changes, into ``out``: the new leaves' start measure
    ("meas") and :func:`_old_edges` ("edges"), with the time taken ("time")."""
    t = time.perf_counter()
    out["meas"] = start_measure(lo_new, hi_new, half_width, heading_spread)
    out["edges"] = _old_edges(old_n, leaves, kept, old_img, src, dst, incomplete)
    out["time"] = time.perf_counter() - t


def _boxes(leaves: Leaves, kept: np.ndarray, lo: np.ndarray, hi: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The leaves' boxes after a refinement: a kept leaf's (``kept`` >= 0) from the old ``lo``,
    ``hi``, the new leaves' from their (level, index) (the same float edges, row by row)."""
    new = kept < 0
    nlo, nhi = leaves.boxes(new)
    return _carry(lo, kept, nlo), _carry(hi, kept, nhi)


def _carry(old: np.ndarray, kept: np.ndarray, of_new: np.ndarray, dtype: Any = None) -> np.ndarray:
    """A per-leaf array after a refinement: the old value of each kept leaf (``kept`` >= 0), and
    ``of_new`` (the values of the new rows, in order) for the rest (of ``old``'s dtype, or
    ``dtype``)."""
    out = np.empty((kept.size, *old.shape[1:]), old.dtype if dtype is None else dtype)
    m = _kept_prefix(kept)
    if m is not None:   # kept rows first, then the new ones (as Leaves.refine orders them)
        np.take(old, kept[:m], axis=0, out=out[:m])
        out[m:] = of_new
        return out
    new = kept < 0
    out[~new] = old[kept[~new]]
    out[new] = of_new
    return out


def _kept_prefix(kept: np.ndarray) -> int | None:
    """The number m of kept leaves when they are the first m rows (``kept`` >= 0 there and -1 after,
    the order :meth:`~bvtheory.proofs._cells.Leaves.refine` gives), else None."""
    m = int(np.count_nonzero(kept >= 0))
    if (m and int(kept[:m].min()) < 0) or (m < kept.size and int(kept[m:].max()) >= 0):
        return None
    return m


def _combine(old: Pushed, kept: np.ndarray, fresh: Pushed) -> Pushed:
    """Images of the refined leaves: old rows for kept leaves (``kept`` >= 0), ``fresh`` for the rest
    in order."""
    return Pushed(_carry(old.k, kept, fresh.k, np.int32), _carry(old.lo, kept, fresh.lo, float),
                  _carry(old.hi, kept, fresh.hi, float), _carry(old.stays, kept, fresh.stays, bool),
                  _carry(old.finite, kept, fresh.finite, bool))


def _number(name: str, v: Any, lo: float = 0.0, hi: float = math.inf, closed: bool = False,
            hi_open: bool = False) -> float:
    if isinstance(v, bool) or not isinstance(v, (int, float, np.integer, np.floating)):
        raise TypeError(f"`{name}` must be a number, got {v!r}")
    v = float(v)
    ok_lo = lo <= v if closed else lo < v
    ok_hi = v < hi if hi_open else v <= hi
    if not (math.isfinite(v) and ok_lo and ok_hi):
        raise ValueError(f"`{name}` must be a finite number in {'[' if closed else '('}{lo:g}, {hi:g}"
                         f"{')' if hi_open else ']'}, got {v!r}")
    return v


def _integer(name: str, v: Any, lo: int, hi: int) -> int:
    if isinstance(v, bool) or not isinstance(v, (int, np.integer)):
        raise TypeError(f"`{name}` must be an integer, got {v!r}")
    if not lo <= int(v) <= hi:
        raise ValueError(f"`{name}` must be an integer in [{lo}, {hi}], got {v!r}")
    return int(v)


def limits() -> tuple[int, int, float]:
    """(cells, steps per edge, steps in all): the prover's resource limits, environment included."""
    from .._resources import _limit

    return (int(_limit("BVTHEORY_MAX_PROOF_CELLS", MAX_PROOF_CELLS)), int(_limit("BVTHEORY_MAX_EDGE_STEPS",
                                                                                 MAX_EDGE_STEPS)),
            float(_limit("BVTHEORY_MAX_PROOF_STEPS", MAX_PROOF_STEPS)))


def check_budget(what: str, base_cells: int, max_cells: int, k_max: int, dt: float, t_max: float) -> None:
    """Refuse, before any work, a proof that cannot fit: a base grid above the cell budget, a cell
    budget above :data:`MAX_PROOF_CELLS`, k_max above :data:`MAX_EDGE_STEPS`, or max_cells x k_max
    above :data:`MAX_PROOF_STEPS` (:class:`bvtheory.ResourceLimitError`, naming the size needed)."""
    from .._resources import ResourceLimitError

    cap_cells, cap_k, cap_steps = limits()
    if k_max > cap_k:
        raise ResourceLimitError(
            f"{what}: t_max / dt = {t_max:g} / {dt:g} = {k_max:.3g} Euler steps per graph edge, more than the limit "
            f"of {cap_k} (BVTHEORY_MAX_EDGE_STEPS); take a larger `dt` or a smaller `t_max`")
    if max_cells > cap_cells:
        raise ResourceLimitError(
            f"{what}: `max_cells` = {max_cells} is more than the limit of {cap_cells} cells (BVTHEORY_MAX_PROOF_CELLS, "
            f"about 1 kB each); ask for fewer")
    if base_cells > max_cells:
        raise ResourceLimitError(
            f"{what}: the base grid `resolution` has {base_cells} cells, more than the cell budget `max_cells` = "
            f"{max_cells}; take a coarser base grid (refinement goes deeper only where it is needed) or raise "
            f"`max_cells` (at most {cap_cells}, BVTHEORY_MAX_PROOF_CELLS)")
    if float(max_cells) * k_max > cap_steps:
        raise ResourceLimitError(
            f"{what}: `max_cells` x k_max = {max_cells} x {k_max} = {float(max_cells) * k_max:.3g} Euler steps of "
            f"interval evaluation, more than the limit of {cap_steps:.3g} (BVTHEORY_MAX_PROOF_STEPS, about an "
            "hour); ask for fewer cells, a larger `dt` or a smaller `t_max`")


def radial_resolution(resolution: Any) -> tuple[int, int]:
    """(n_r, n_alpha) from an int or a pair of positive ints (the base grid; any size within the
    cell budget: refinement adds depth where it is needed)."""
    if isinstance(resolution, (int, np.integer)) and not isinstance(resolution, bool):
        resolution = (int(resolution), int(resolution))
    try:
        nr, na = resolution
    except (TypeError, ValueError):
        raise TypeError(f"`resolution` must be an int or a pair (n_r, n_alpha) of base cells, got {resolution!r}") \
            from None
    for v in (nr, na):
        if isinstance(v, bool) or not isinstance(v, (int, np.integer)):
            raise TypeError(f"`resolution` must be an int or a pair (n_r, n_alpha) of base cells, got {resolution!r}")
    if nr < 1 or na < 1:
        raise ValueError(f"`resolution` must have n_r >= 1 and n_alpha >= 1 base cells, got {resolution!r}")
    return int(nr), int(na)


def check_radial_resolution(resolution: Any, max_cells: int) -> tuple[int, int]:
    """:func:`radial_resolution` and the base grid against the cell budget ``max_cells`` (the rule
    :func:`prove_radial_basin` applies before any work; :class:`bvtheory.ResourceLimitError`)."""
    base = radial_resolution(resolution)
    cap = limits()[0]
    if base[0] * base[1] > min(max_cells, cap):
        check_budget("prove_basin", base[0] * base[1], min(max_cells, cap), 1, 1.0, 1.0)
    return base


def depth_of_refine(refine: Any) -> int:
    """``max_depth`` from the older ``refine`` (subdivisions of unresolved base cells, e.g. (2, 4)):
    leaves are dyadic now, so a subdivision s is log2(s) levels; () is no refinement."""
    try:
        subs = [int(v) for v in refine]
    except (TypeError, ValueError):
        raise TypeError(f"`refine` must be a sequence of subdivisions like (2, 4), got {refine!r}") from None
    if any(v < 2 or v & (v - 1) for v in subs) or subs != sorted(set(subs)):
        raise ValueError(f"`refine` must be increasing powers of 2 like (2, 4, 8) (cells are halved per level), "
                         f"got {refine!r}; or pass `max_depth`")
    return int(math.log2(subs[-1])) if subs else 0


def prove_radial_basin(vehicle: Vehicle, *, half_width: float = DEFAULT_HALF_WIDTH,
                       heading_spread: float = HEADING_SPREAD, resolution: Any = None, t_max: float = DEFAULT_T_MAX,
                       model: str = "two-sensor", dt: float = PAPER_DT, r_max: float | None = None,
                       max_growth: float = DEFAULT_MAX_GROWTH, refine: Any = None, attractor: Any = None,
                       decide: float | None = None, tolerance: float = DEFAULT_TOLERANCE,
                       max_cells: int = DEFAULT_MAX_CELLS, max_depth: int | None = None,
                       backend: str = "auto") -> BasinProof:
    """Prove which start poses reach the rest circle and which leave, on the (r, alpha) map of a
    radial stimulus (the module doc; :func:`bvtheory.prove_basin` documents the arguments).

    Examples
    --------
    >>> import bvtheory as bv
    >>> veh = bv.Vehicle(bv.inverse_square(), bv.linear(s0=3.0))
    >>> pr = prove_radial_basin(veh, resolution=16, refine=())
    >>> round(pr.reach + pr.leave + pr.unresolved, 12)
    1.0
    """
    from .._basins import LEFT_FACTOR

    if not isinstance(vehicle, Vehicle):
        raise TypeError(f"`vehicle` must be a Vehicle, got {type(vehicle).__name__}")
    if model != "two-sensor":
        raise ValueError(f"`model` must be 'two-sensor' (the Euler map of eqs. 2-3), got {model!r}; the "
                         "continuous model is a flow, see docs/proofs.md")
    if not vehicle.stimulus.is_radial:
        raise ValueError("`vehicle` has a non-radial stimulus: the (r, alpha) proof needs a radial one; "
                         "bv.prove_basin(..., coordinates='pose') (or 'auto') proves it on the full pose")
    half_width = _number("half_width", half_width)
    heading_spread = _number("heading_spread", heading_spread, 0.0, math.pi, closed=True)
    dt = _number("dt", dt)
    t_max = _number("t_max", t_max)
    r_max = LEFT_FACTOR * half_width if r_max is None else _number("r_max", r_max)
    if r_max < half_width * math.sqrt(2):
        raise ValueError(f"`r_max` = {r_max:g} must cover the start square's corners (>= sqrt(2) * half_width = "
                         f"{half_width * math.sqrt(2):.6g})")
    max_growth = _number("max_growth", max_growth)
    base = radial_resolution(DEFAULT_BASE if resolution is None else resolution)
    if decide is not None:
        decide = _number("decide", decide, 0.0, 1.0, hi_open=True)
    tolerance = _number("tolerance", tolerance, 0.0, 1.0, closed=True, hi_open=True)
    max_cells = _integer("max_cells", max_cells, 1, 2**62)
    if refine is not None and max_depth is not None:
        raise TypeError("pass `max_depth` or the older `refine`, not both")
    depth = depth_of_refine(refine) if refine is not None else (
        DEFAULT_MAX_DEPTH if max_depth is None else _integer("max_depth", max_depth, 0, MAX_LEVEL))
    if backend not in ("auto", "c", "numpy"):
        raise ValueError(f"`backend` must be 'auto', 'c' or 'numpy', got {backend!r}")
    k_max = max(1, int(round(t_max / dt))) if t_max / dt < 2**62 else 2**62
    check_budget("prove_basin", base[0] * base[1], max_cells, k_max, dt, t_max)
    vehicle.stimulus.check_region(r_max)
    return _prove(vehicle, half_width=half_width, heading_spread=heading_spread, base=base, k_max=k_max,
                              dt=dt, r_max=r_max, max_growth=max_growth, decide=decide, tolerance=tolerance,
                              max_cells=max_cells, max_depth=depth, attractor=attractor, backend=backend)


#: Try the k-step target (:class:`~bvtheory.proofs._radial_target.KStepTarget`, f^k contracting on
#: a box larger than the one-step target) and use it where it is proved. Off by default: measured
#: by ``python -m benchmarks.proof`` (its parts table), its proof costs more than it saves.
KSTEP_TARGET = False


def _find_target(vehicle: Vehicle, imap: Any, r_max: float,
                 att: Any = None) -> tuple[Target | KStepTarget | None, str]:
    att = two_sensor_attractor(vehicle, att)
    if not vehicle.has_connection:
        return _policy_target(imap, att, r_max)
    if att.kind != "curve" or att.radius is None:
        return None, f"no rest circle to reach ({att.reason}); only 'leave' can be proved"
    target, why = prove_target(imap, float(att.radius), r_max)
    if target is None:
        return None, why + "; only 'leave' can be proved"
    if KSTEP_TARGET:
        big = prove_kstep_target(imap, target, r_max)
        if big is not None:
            return big, ""
    return target, ""


def _policy_target(imap: Any, att: Any, r_max: float) -> tuple[Target | None, str]:
    """The target of a policy's vehicle: a proved trapping box around an attracting fixed point of
    the reduced Euler map (:attr:`bvtheory.PolicyAttractor.fixed_points`, form "euler"): a rest
    pose or a circle about the source; rest poses first, then by |alpha|; the first that proves."""
    fps = [f for f in getattr(att, "fixed_points", ()) if f.form == "euler" and f.kind == "attracting" and f.r < r_max]
    fps.sort(key=lambda f: (not f.rest, abs(f.alpha), f.r))
    if not fps:
        return None, f"no attracting fixed point of the reduced map ({att.reason}); only 'leave' can be proved"
    why = []
    for f in fps:
        target, reason = prove_target(imap, np.array([f.r, f.alpha]), r_max)
        if target is not None:
            return target, ""
        why.append(reason)
    return None, "; ".join(why) + "; only 'leave' can be proved"


def _fractions(meas: np.ndarray, label: np.ndarray) -> dict[str, float]:
    sums = group_fsums(meas, label, len(LABELS) + 1)
    total = sums[-1]
    fr = {name: sums[code] / total for code, name in LABELS.items()}
    big = max(fr, key=lambda k: fr[k])
    for _ in range(8):
        s = fr["reach"] + fr["leave"] + fr["unresolved"]
        if s == 1.0:
            break
        fr[big] += 1.0 - s
    return fr


#: Split of an int64 significand into a high part below 2^27 and a low part below 2^26: float64
#: sums of up to 2^26 such parts are exact integers.
_SPLIT = 26


def group_fsums(x: np.ndarray, group: np.ndarray, n_groups: int) -> list[float]:
    """``math.fsum(x[group == g])`` for g in 0 .. n_groups - 2, and ``math.fsum(x)`` last: each the
    exact sum rounded once to float64 (as ``math.fsum``), from integer sums per group and binary
    exponent (x = M 2^(e - 53) with an integer significand M, each M split in two parts whose float
    sums stay exact integers), in a few NumPy passes instead of one ``fsum`` per group. ``group``:
    integers in [0, n_groups - 1). Falls back to ``math.fsum`` for non-finite values or more than
    2^26 of them."""
    x = np.asarray(x, float)
    group = np.asarray(group)
    nz = x != 0.0
    xs = x[nz]
    if not xs.size or xs.size >= 1 << _SPLIT or not np.isfinite(xs).all():
        return [math.fsum(x[group == g]) for g in range(n_groups - 1)] + [math.fsum(x)]
    m, e = np.frexp(xs)
    sig = np.ldexp(m, 53).astype(np.int64)   # exact: |sig| < 2^53
    e_min = int(e.min())
    shift = (e - e_min).astype(np.int64)
    nb = int(shift.max()) + 1
    key = group[nz].astype(np.int64) * nb + shift
    size = (n_groups - 1) * nb
    high = np.bincount(key, weights=(sig >> _SPLIT).astype(float), minlength=size)
    low = np.bincount(key, weights=(sig & ((1 << _SPLIT) - 1)).astype(float), minlength=size)
    exact = []
    for g in range(n_groups - 1):
        t = 0
        for b in np.flatnonzero((high[g * nb:(g + 1) * nb] != 0) | (low[g * nb:(g + 1) * nb] != 0)):
            t += ((int(high[g * nb + b]) << _SPLIT) + int(low[g * nb + b])) << int(b)
        exact.append(t)
    exact.append(sum(exact))
    scale = e_min - 53
    # an int, or an int over a power of 2, to float: correctly rounded (half to even), as fsum
    return [float(t << scale) if scale >= 0 else t / (1 << -scale) for t in exact]


def connection_hypotheses(connection: Any) -> list[str]:
    """What the proof takes F to be, for a table or a network (from the connection's dict)."""
    from ..certificates._format_v2 import connection_hypotheses as of_dict

    return of_dict(connection)


def _hypotheses(vehicle: Vehicle, dt: float, r_max: float, target: Target | KStepTarget | None,
                escape: Escape | None = None) -> list[str]:
    h = [f"Model: the two-sensor model (eqs. 2-3) advanced by the explicit Euler method with dt = {dt!r}, "
         "in exact real arithmetic with the float64 values of every parameter; proved for this map, not for "
         "the floating-point simulation (which rounds) nor for the continuous-time flow.",
         "Radial stimulus: the Euler step depends on the pose only through (r, alpha); the reduced map is "
         "derived symbolically from bvtheory.model (bvtheory.proofs._reduced_map) and equals the 3-D roll-out to "
         "round-off. "
         "Radial symmetry is checked numerically (Stimulus.radial_profile); the built-in stimuli are radial "
         "by construction.",
         f"Domain D = [0, {r_max!r}] x [-pi, pi) in (r, alpha), alpha periodic; 'leave' means r > {r_max!r}.",
         "Rounding: + - * / sqrt are IEEE 754 correctly rounded (round-to-nearest) and widened by one ulp; "
         "exp, sin, cos, atan2, pow, tanh, erf from NumPy's ufuncs (glibc, or NumPy's own SIMD kernels on "
         "AVX-512 machines), from the C library in the compiled engine (glibc's libm, and its vector library "
         "libmvec for sin, cos, atan2 on AVX-512 machines) and SciPy are assumed accurate to a relative 2^-40 "
         "(plus 2^-1022 absolute): their error bounds are measured, not proven.",
         "Alpha enclosures hold modulo 2 pi (atan2 across its branch cut is evaluated on (0, 2 pi))."]
    h += connection_hypotheses(vehicle.connection.to_dict())
    if isinstance(target, KStepTarget):
        i = target.inner
        h.append(f"Target N = {{|T_inv (z - z*)|_inf <= rho}}, z* = ({target.z_star[0]!r}, 0), rho = {target.rho!r}, "
                 f"k = {target.steps}: with G = f^k, sup over N's bounding box of ||T_inv DG T||_inf <= q = "
                 f"{target.q!r} < 1, |T_inv (G(z*) - z*)|_inf <= (1 - q) rho and f^i(N) inside D for i < k, so G "
                 f"maps N into N and contracts it; the one-step box of radius {i.rho!r} inside it (q = {i.q!r}) "
                 "holds f's fixed point, so every orbit from N stays in D and converges to the rest pose facing "
                 "the source.")
    elif target is not None:
        h.append(f"Target N = {{|T_inv (z - z*)|_inf <= rho}}, z* = ({target.z_star[0]!r}, {target.z_star[1]!r}), "
                 f"rho = {target.rho!r}: "
                 f"sup over N's bounding box of ||T_inv Df T||_inf <= q = {target.q!r} < 1 and "
                 f"|T_inv (f(z*) - z*)|_inf <= (1 - q) rho, so f(N) is inside N and f contracts N to one fixed "
                 + ("point, the rest pose facing the source." if vehicle.has_connection else
                    "point: the fixed point z* of the reduced map (" + _fixed_point_kind(target) + ")."))
    if escape is not None:
        h.append(f"Escape region E = {{r >= {escape.r_in!r}, alpha in {escape.band_text()} "
                 f"mod 2 pi}}: on E n D, r' - r >= {escape.gain!r} > 0 and alpha' stays in that band (mean-value "
                 f"form of f(z) - z on {escape.cover_lo.shape[0]} boxes covering E n D), so f maps E n D into E and "
                 "every orbit entering E goes beyond r_max; an image inside E is leave (rank 0).")
    return h


def _fixed_point_kind(target: Target) -> str:
    """In words, what converging to a policy's fixed point z* = (r*, alpha*) means for the vehicle."""
    r, a = float(target.z_star[0]), float(target.z_star[1])
    return (f"r* = {r:.6g}, alpha* = {a:.6g}: the vehicle's distance from the source and heading error "
            "converge to these values, at rest where the policy stops both wheels there, else circling the source")
