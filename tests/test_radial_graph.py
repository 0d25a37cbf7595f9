"""The radial prover's refinement graph searches (relevant cells, stuck cells): the compiled ones
equal the SciPy ones on random graphs."""

import numpy as np
import pytest

from bvtheory.proofs import _cgraph
from bvtheory.proofs._radial import _relevant, _stuck


def _graph(seed):
    rng = np.random.default_rng(seed)
    n = int(rng.integers(1, 400))
    m = int(rng.integers(0, 5 * n))
    src, dst = rng.integers(0, n, m), rng.integers(0, n, m)
    if m and seed % 3 == 0:   # long chains and a few cycles
        src = np.concatenate([src, np.arange(1, n)])
        dst = np.concatenate([dst, np.arange(n - 1)])
    return n, src, dst, rng.random(n) < 0.7, rng.random(n) < 0.3, rng


@pytest.mark.parametrize("seed", range(30))
def test_compiled_relevant_and_stuck_equal_scipy(seed):
    if _cgraph._lib() is None:
        pytest.skip("no C compiler")
    n, src, dst, unres, start, rng = _graph(seed)
    rel_c = _relevant(n, src, dst, unres, start)
    rel_s = _relevant(n, src, dst, unres, start, backend="scipy")
    assert np.array_equal(rel_c, rel_s)
    rel = rel_c | (rng.random(n) < 0.2) & unres
    st_c = _stuck(n, src, dst, unres, rel)
    st_s = _stuck(n, src, dst, unres, rel, backend="scipy")
    assert np.array_equal(st_c, st_s)


def test_stuck_marks_a_cycle_a_self_loop_and_a_dead_end_but_not_a_chain_into_them():
    # 0 -> 1 -> 2 -> 1 (cycle {1, 2}); 3 -> 3 (self-loop); 4 -> 5 (5 has no unresolved successor)
    src = np.array([0, 1, 2, 3, 4])
    dst = np.array([1, 2, 1, 3, 5])
    n = 6
    every = np.ones(n, bool)
    for backend in ("auto", "scipy"):
        st = _stuck(n, src, dst, every, every, backend=backend)
        assert st.tolist() == [False, True, True, True, False, True]


def test_a_proof_without_the_compiled_graph_is_the_same_proof(monkeypatch):
    """The NumPy and SciPy fallbacks (no compiled graph helpers) give the same leaves, labels,
    ranks and step counts as the compiled helpers."""
    import bvtheory as bv
    from benchmarks.proof import vehicles

    veh = vehicles()["F = 3.97 - s, delta 0.2, d 0.05"]
    a = bv.prove_basin(veh, max_cells=3000)
    monkeypatch.setattr(_cgraph, "_lib", lambda: None)
    b = bv.prove_basin(veh, max_cells=3000)
    assert (a.reach, a.leave, a.unresolved) == (b.reach, b.leave, b.unresolved)
    for name in ("lo", "hi", "label", "rank", "k", "image_lo", "image_hi"):
        assert np.array_equal(getattr(a, name), getattr(b, name)), name
    assert a.reach > 0.5


@pytest.mark.parametrize("threads", ["1", "3"])
def test_the_edges_looked_up_while_pushing_are_the_edges_of_one_lookup(monkeypatch, threads):
    """With several threads the edges of the old images are looked up while the new leaves are
    pushed (two lookups); with one thread in one lookup: the same proof either way, and both
    edge updates give the same lists after a refinement."""
    import bvtheory as bv
    from benchmarks.proof import vehicles
    from bvtheory.proofs import _radial

    veh = vehicles()["F = 3 - s, delta 0.5, d 1"]
    calls = []
    update = _radial._update_edges

    def checked(old_n, leaves, kept, img, src, dst, incomplete):
        out = update(old_n, leaves, kept, img, src, dst, incomplete)
        old = _radial.Pushed(*(np.empty((old_n, *a.shape[1:]), a.dtype) for a in (img.k, img.lo, img.hi, img.stays,
                                                                                  img.finite)))
        for a, b in zip((old.k, old.lo, old.hi, old.stays, old.finite), (img.k, img.lo, img.hi, img.stays, img.finite)):
            a[kept[kept >= 0]] = b[kept >= 0]   # the kept leaves' images in their old rows
        two = _radial._new_edges(leaves, img, _radial._old_edges(old_n, leaves, kept, old, src, dst, incomplete))
        for x, y in zip(out, two):
            assert np.array_equal(x, y)
        calls.append(1)
        return out

    monkeypatch.setenv("BVTHEORY_THREADS", "1")
    monkeypatch.setattr(_radial, "_update_edges", checked)
    a = bv.prove_basin(veh, max_cells=3000)
    assert calls
    monkeypatch.setenv("BVTHEORY_THREADS", threads)
    b = bv.prove_basin(veh, max_cells=3000)
    assert (a.reach, a.leave, a.unresolved) == (b.reach, b.leave, b.unresolved)
    for name in ("lo", "hi", "label", "rank", "k", "image_lo", "image_hi"):
        assert np.array_equal(getattr(a, name), getattr(b, name)), name
