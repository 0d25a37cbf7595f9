"""The radial prover's label map (the push's stopping grid) against a cell-by-cell reference."""

import math

import numpy as np
import pytest

from bvtheory.proofs import _radial
from bvtheory.proofs._cells import Leaves
from bvtheory.proofs._labels import LEAVE, REACH, UNRESOLVED


def _reference(leaves, label, good, L):
    """Grid cell by grid cell: the common value (1 good, 2 leave, else 0) of the leaves that meet
    it (a leaf at level <= L holds it; deeper leaves lie in it)."""
    nr, na = (int(v) for v in np.array(leaves.base) << L)
    val = np.where(good, 1, np.where(label == LEAVE, 2, 0))
    seen = [[set() for _ in range(na)] for _ in range(nr)]
    for j in range(leaves.n):
        lv, (i0, i1) = int(leaves.level[j]), leaves.index[j]
        if lv <= L:
            s = 1 << (L - lv)
            for a in range(i0 * s, (i0 + 1) * s):
                for b in range(i1 * s, (i1 + 1) * s):
                    seen[a][b].add(int(val[j]))
        else:
            seen[i0 >> (lv - L)][i1 >> (lv - L)].add(int(val[j]))
    return np.array([[next(iter(c)) if len(c) == 1 else 0 for c in row] for row in seen], np.int8)


@pytest.mark.parametrize("backend", ["auto", "numpy"])
@pytest.mark.parametrize("seed", range(4))
def test_label_map_is_the_common_value_of_the_leaves_in_each_grid_cell(seed, backend, monkeypatch):
    monkeypatch.setattr(_radial, "LABEL_MAP_CELLS", 2**8)   # base 4 x 4 -> level-2 grid of 16 x 16
    rng = np.random.default_rng(seed)
    leaves = Leaves.uniform([0.0, -math.pi], [3.0, math.pi], (4, 4), (False, True))
    for _ in range(5):
        leaves, _, _ = leaves.refine(rng.random(leaves.n) < 0.35)
    # labels constant on some level-1 blocks (so deep grid cells get a common value), random elsewhere
    block = leaves.index >> np.maximum(leaves.level - 1, 0)[:, None]
    code = block[:, 0] * 97 + block[:, 1]
    pick = rng.integers(0, 3, 10_000)
    label = np.where(rng.random(leaves.n) < 0.5, pick[code % 10_000],
                     rng.integers(0, 3, leaves.n)).astype(np.int8)
    label = np.choose(label, [UNRESOLVED, REACH, LEAVE]).astype(np.int8)
    good = label == REACH
    lm = _radial.label_map(leaves, label, good, backend=backend)
    want = _reference(leaves, label, good, 2)
    assert lm.value.shape == (16, 16)
    assert np.array_equal(lm.value, want)
    assert {0, 1, 2} <= set(np.unique(want))
