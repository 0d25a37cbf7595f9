"""The all-successors propagation (bvtheory.proofs._labels.propagate) against a brute-force fixed
point on random graphs: the same labelled set and the same ranks."""

import numpy as np
import pytest

from bvtheory.proofs._labels import propagate


def _reference(n, src, dst, base, candidate, good0):
    """Rank by rounds: a candidate is labelled in round t when every successor is good (labelled
    before round t, or in good0), with rank t."""
    succ = [[] for _ in range(n)]
    for s, d in zip(src, dst):
        succ[s].append(d)
    rank = np.where(base, 0, -1)
    good = base | good0
    t = 1
    while True:
        new = [i for i in range(n) if candidate[i] and not good[i] and all(good[j] for j in succ[i])]
        if not new:
            break
        for i in new:
            rank[i] = t
        good[new] = True
        t += 1
    return rank >= 0, rank


@pytest.mark.parametrize("backend", ["auto", "numpy"])
@pytest.mark.parametrize("seed", range(40))
def test_propagate_equals_the_brute_force_fixed_point(seed, backend):
    rng = np.random.default_rng(seed)
    n = int(rng.integers(1, 60))
    m = int(rng.integers(0, 4 * n))
    src, dst = rng.integers(0, n, m), rng.integers(0, n, m)
    base = rng.random(n) < 0.15
    good0 = rng.random(n) < 0.1
    candidate = rng.random(n) < 0.8
    lab, rank = propagate(n, src, dst, base, candidate, good0, backend=backend)
    ref_lab, ref_rank = _reference(n, src, dst, base, candidate, good0)
    assert np.array_equal(lab, ref_lab)
    assert np.array_equal(rank, ref_rank)


def test_compiled_propagation_equals_numpy_on_a_large_graph():
    """The compiled loop and the NumPy one give the same labels and ranks on a graph of long
    chains (ranks in the hundreds) and random edges."""
    rng = np.random.default_rng(5)
    n = 20000
    chain = np.arange(n - 1)
    src = np.concatenate([chain + 1, rng.integers(0, n, 3 * n)])
    dst = np.concatenate([chain, rng.integers(0, n, 3 * n)])
    keep = (dst < src) | (rng.random(src.size) < 0.01)
    src, dst = src[keep], dst[keep]
    base = np.zeros(n, bool)
    base[0] = True
    candidate = rng.random(n) < 0.995
    a = propagate(n, src, dst, base, candidate, np.zeros(n, bool), backend="auto")
    b = propagate(n, src, dst, base, candidate, np.zeros(n, bool), backend="numpy")
    assert np.array_equal(a[0], b[0]) and np.array_equal(a[1], b[1])
    assert a[1].max() > 10 and 0 < a[0].sum() < n
