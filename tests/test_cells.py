"""Multi-level dyadic leaves: exact tiling, successors against brute force, point location."""

import math

import numpy as np
import pytest

from bvtheory.proofs._cells import MAX_LEVEL, Leaves, check_tiling

PI = math.pi


def _random_leaves(seed, base=(8, 8), rounds=5, p=0.3):
    rng = np.random.default_rng(seed)
    L = Leaves.uniform([0.0, -PI], [10.0, PI], base, (False, True))
    for _ in range(rounds):
        L, _, _ = L.refine(rng.random(L.n) < p)
    return L, rng


def test_refined_leaves_tile_the_domain_with_shared_float_edges():
    L, _ = _random_leaves(0)
    assert check_tiling(L) and L.level.max() == 5
    lo, hi = L.boxes()
    assert lo[:, 0].min() == 0.0 and hi[:, 0].max() == 10.0
    assert lo[:, 1].min() == -PI and hi[:, 1].max() == math.nextafter(PI, math.inf)  # the closed cells cover the circle
    # a leaf's edges are its children's: split everything once more and compare
    M, kept, parent = L.refine(np.ones(L.n, bool))
    mlo, mhi = M.boxes()
    assert np.all(kept == -1)
    plo, phi = lo[parent], hi[parent]
    for a in range(2):
        assert np.all((mlo[:, a] == plo[:, a]) | (mhi[:, a] == phi[:, a]))
        assert np.all((mlo[:, a] >= plo[:, a]) & (mhi[:, a] <= phi[:, a]))
    # areas: exact sum of dyadic volumes, and a missing or doubled leaf is detected
    assert not check_tiling(Leaves(L.dom_lo, L.dom_hi, L.base, L.periodic, L.level[1:], L.index[1:]))
    dup = Leaves(L.dom_lo, L.dom_hi, L.base, L.periodic, np.r_[L.level, L.level[:1]], np.r_[L.index, L.index[:1]])
    assert not check_tiling(dup)


def _brute(lo, hi, ilo, ihi):
    """Exact meeting of closed boxes, the angle modulo 2 pi."""
    P = 2 * PI
    mr = (lo[None, :, 0] <= ihi[:, None, 0]) & (hi[None, :, 0] >= ilo[:, None, 0])
    ma = np.broadcast_to((ihi[:, None, 1] - ilo[:, None, 1]) >= P, mr.shape).copy()
    for k in range(-3, 4):
        ma |= (lo[None, :, 1] <= ihi[:, None, 1] + k * P) & (hi[None, :, 1] >= ilo[:, None, 1] + k * P)
    return mr & ma


def test_successors_are_every_leaf_meeting_the_image():
    L, rng = _random_leaves(1)
    lo, hi = L.boxes()
    n = 400
    c = np.column_stack([rng.uniform(-1, 11, n), rng.uniform(-9, 9, n)])  # unrolled angles, r beyond D
    w = np.column_stack([10 ** rng.uniform(-4, 0.5, n), 10 ** rng.uniform(-4, 1.0, n)])
    ilo, ihi = c - w, c + w
    ilo[:20], ihi[:20] = lo[:20], hi[:20]  # images equal to a leaf: edges touch exactly
    src, dst = L.successors(ilo, ihi, np.ones(n, bool))
    got = np.zeros((n, L.n), bool)
    got[src, dst] = True
    want = _brute(lo, hi, ilo, ihi)
    inside_r = (ihi[:, 0] >= 0) & (ilo[:, 0] <= 10)
    assert not np.any(want & ~got), "a leaf meeting an image is missing"
    # more successors only within the lookup slack, or from the clipping of r outside D
    extra = got & ~want
    assert not np.any(extra[inside_r & (ilo[:, 0] >= 0) & (ihi[:, 0] <= 10)] & ~_brute(lo, hi, ilo - 1e-6, ihi + 1e-6)[
        inside_r & (ilo[:, 0] >= 0) & (ihi[:, 0] <= 10)])
    assert src.size == np.unique(src * L.n + dst).size  # no pair twice


def test_invalid_images_have_no_successors():
    L, _ = _random_leaves(2, rounds=2)
    lo, hi = L.boxes()
    valid = np.zeros(L.n, bool)
    valid[::7] = True
    src, _ = L.successors(lo, hi, valid)
    assert set(np.unique(src)) == set(np.flatnonzero(valid))


def test_locate_finds_the_leaf_holding_a_point():
    L, rng = _random_leaves(3)
    lo, hi = L.boxes()
    z = np.column_stack([rng.uniform(0, 10, 3000), rng.uniform(-12, 12, 3000)])
    leaf = L.locate(z)
    a = np.mod(z[:, 1] + PI, 2 * PI) - PI
    assert np.all(leaf >= 0)
    assert np.all((lo[leaf, 0] <= z[:, 0]) & (z[:, 0] <= hi[leaf, 0]) & (lo[leaf, 1] <= a) & (a <= hi[leaf, 1]))
    assert L.locate(np.array([[10.5, 0.0], [-0.1, 0.0], [np.nan, 0.0]])).tolist() == [-1, -1, -1]


def test_refinement_stops_at_the_deepest_level():
    L = Leaves(np.array([0.0, -PI]), np.array([1.0, PI]), (1, 1), (False, True), np.array([MAX_LEVEL]),
               np.array([[0, 0]]))
    with pytest.raises(ValueError, match="level"):
        L.refine(np.array([True]))


@pytest.mark.parametrize("seed", range(6))
def test_compiled_successors_equal_the_numpy_lookup(seed):
    """The compiled lookup gives the NumPy lookup's pairs, sorted by src, on random trees and
    images (leaf-sized, tiny, wide, unrolled, partly outside D, some invalid)."""
    from bvtheory.proofs import _cgraph

    rng = np.random.default_rng(100 + seed)
    L = Leaves.uniform([0.0, -PI], [10.0, PI], (int(rng.integers(1, 17)), int(rng.integers(1, 17))), (False, True))
    for _ in range(int(rng.integers(1, 8))):
        L, _, _ = L.refine(rng.random(L.n) < 0.3)
    n = L.n
    c = np.column_stack([rng.uniform(-1, 11, n), rng.uniform(-9, 9, n)])
    w = np.column_stack([10 ** rng.uniform(-6, 0.5, n), 10 ** rng.uniform(-6, 1.0, n)])
    ilo, ihi = c - w, c + w
    lo, hi = L.boxes()
    ilo[: n // 5], ihi[: n // 5] = lo[: n // 5], hi[: n // 5]
    ilo[n // 5: n // 4, 1] += 2 * PI * rng.integers(-3, 4, n // 4 - n // 5)  # whole turns away
    ihi[n // 5: n // 4, 1] = ilo[n // 5: n // 4, 1]
    valid = rng.random(n) < 0.9
    got = _cgraph.successors(L, ilo, ihi, valid, 1e-7)
    if got is None:
        pytest.skip("no C compiler")
    want = L.successors(ilo, ihi, valid, backend="numpy")
    assert np.all(np.diff(got[0]) >= 0)
    assert np.array_equal(np.sort(got[0] * n + got[1]), np.sort(want[0] * n + want[1]))
    assert got[0].size > n // 2
    auto = L.successors(ilo, ihi, valid)
    assert np.array_equal(auto[0], got[0]) and np.array_equal(auto[1], got[1])


def test_compiled_successors_refuse_a_set_that_is_not_a_tree():
    """Leaves that overlap (a leaf and its own child) are not a subdivision: the compiled lookup
    declines (None) instead of inventing a tree."""
    from bvtheory.proofs import _cgraph

    L = Leaves.uniform([0.0, -PI], [10.0, PI], (4, 4), (False, True))
    M, _, _ = L.refine(np.array([0]))
    bad = Leaves(L.dom_lo, L.dom_hi, L.base, L.periodic, np.r_[M.level, 0], np.r_[M.index, [[0, 0]]])
    lo, hi = bad.boxes()
    if _cgraph._lib() is None:
        pytest.skip("no C compiler")
    assert _cgraph.successors(bad, lo, hi, np.ones(bad.n, bool), 1e-7) is None


@pytest.mark.parametrize("limit", [1, 8, 40, 2**62])
def test_capped_successors_drop_exactly_the_images_over_the_limit(limit):
    """successors_capped (compiled, stopping early) equals the full NumPy list without the images
    that meet more than ``limit`` leaves, and marks exactly those."""
    rng = np.random.default_rng(7)
    L = Leaves.uniform([0.0, -PI], [10.0, PI], (8, 8), (False, True))
    for _ in range(5):
        L, _, _ = L.refine(rng.random(L.n) < 0.3)
    n = L.n
    c = np.column_stack([rng.uniform(-1, 11, n), rng.uniform(-9, 9, n)])
    w = np.column_stack([10 ** rng.uniform(-4, 0.5, n), 10 ** rng.uniform(-4, 1.0, n)])
    valid = rng.random(n) < 0.9
    src, dst = L.successors(c - w, c + w, valid, backend="numpy")
    count = np.bincount(src, minlength=n)
    want_over = count > limit
    for backend in ("auto", "numpy"):
        s, d, over = L.successors_capped(c - w, c + w, valid, limit, backend=backend)
        assert np.array_equal(over, want_over)
        keep = ~want_over[src]
        assert np.array_equal(np.sort(s * n + d), np.sort(src[keep] * n + dst[keep]))
    assert 0 < want_over.sum() < valid.sum() or limit == 2**62


def test_compiled_successors_of_images_covering_the_domain_list_every_leaf():
    """Images holding all of D meet every leaf (more pairs than the lookup's first output buffer
    holds, so the count is taken and the lookup runs again)."""
    L, _ = _random_leaves(3, rounds=3)
    n = L.n
    lo = np.tile([-1.0, -10.0], (n, 1))
    hi = np.tile([11.0, 10.0], (n, 1))
    src, dst = L.successors(lo, hi, np.ones(n, bool))
    assert src.size == n * n and np.all(np.bincount(src, minlength=n) == n)
    assert np.all(np.bincount(dst, minlength=n) == n)


def test_compiled_successors_equal_the_numpy_lookup_in_three_dimensions():
    """The lookup's general-dimension path (three axes, the last periodic)."""
    from bvtheory.proofs import _cgraph

    rng = np.random.default_rng(9)
    L = Leaves.uniform([0.0, -1.0, -PI], [4.0, 1.0, PI], (3, 4, 5), (False, False, True))
    for _ in range(3):
        L, _, _ = L.refine(rng.random(L.n) < 0.25)
    n = L.n
    c = np.column_stack([rng.uniform(-0.5, 4.5, n), rng.uniform(-1.2, 1.2, n), rng.uniform(-9, 9, n)])
    w = 10 ** rng.uniform(-4, -0.5, (n, 3))
    valid = rng.random(n) < 0.9
    got = _cgraph.successors(L, c - w, c + w, valid, 1e-7)
    if got is None:
        pytest.skip("no C compiler")
    want = L.successors(c - w, c + w, valid, backend="numpy")
    assert np.array_equal(np.sort(got[0] * n + got[1]), np.sort(want[0] * n + want[1]))
    assert got[0].size > n
