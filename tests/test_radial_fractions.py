"""The radial prover's fractions: exact sums per label, equal to math.fsum's."""

import math

import numpy as np
import pytest

from bvtheory.proofs._radial import group_fsums


def _values(kind, rng, n):
    if kind == "wide":
        return rng.random(n) * 10.0 ** rng.integers(-300, 300, n)
    if kind == "signed":
        return rng.standard_normal(n) * 10.0 ** rng.integers(-20, 20, n)
    if kind == "cancelling":
        x = rng.standard_normal(n)
        return np.concatenate([x, -x + rng.standard_normal(n) * 1e-17])
    if kind == "subnormal":
        return rng.random(n) * 1e-310
    return np.where(rng.random(n) < 0.5, 0.0, rng.random(n) * 1e-3)   # measures, many zero


@pytest.mark.parametrize("kind", ["wide", "signed", "cancelling", "subnormal", "measures"])
def test_group_sums_are_fsum_bit_for_bit(kind):
    rng = np.random.default_rng(len(kind))
    for _ in range(200):
        x = _values(kind, rng, int(rng.integers(0, 2000)))
        g = rng.integers(0, 3, x.size)
        want = [math.fsum(x[g == k]) for k in range(3)] + [math.fsum(x)]
        assert group_fsums(x, g, 4) == want


def test_group_sums_of_non_finite_values_are_fsum():
    x = np.array([1.0, np.inf, 2.0, 3.0])
    g = np.array([0, 1, 0, 2])
    assert group_fsums(x, g, 4) == [3.0, math.inf, 3.0, math.inf]
    assert math.isnan(group_fsums(np.array([np.nan, 1.0]), np.array([0, 0]), 2)[0])
