"""The one-step target's radius search (bvtheory.proofs._radial_target): walking the radii down
from the largest finds the radius that checking every radius at once finds."""

from __future__ import annotations

import math

import numpy as np

import bvtheory as bv
from bvtheory.proofs import _radial_target as rt


def test_the_walk_down_finds_the_last_passing_radius(monkeypatch):
    """On made-up pass/fail patterns (not monotone in the radius): the last radius that passes, its q."""
    rng = np.random.default_rng(3)
    for _ in range(200):
        n = int(rng.integers(1, 20))
        ok = rng.uniform(size=n) < rng.uniform()
        qs = rng.uniform(0, 1, n)
        stop = int(rng.integers(0, 2))

        grid = np.arange(n, dtype=float)

        def fake(imap, z, T_inv, rhos, r_max, ok=ok, qs=qs, grid=grid):
            i = np.searchsorted(grid, rhos)
            return ok[i], qs[i], 0.0

        monkeypatch.setattr(rt, "_check_target", fake)
        j, q = rt._last_passing(None, None, None, grid, 1.0, stop=stop)
        want = [i for i in range(stop, n) if ok[i]]
        assert j == (want[-1] if want else -1)
        assert (q == qs[j]) if want else math.isnan(q)


def _all_at_once(imap, z_star, T_inv, rhos, r_max, stop=0):
    ok, q, _ = rt._check_target(imap, z_star, T_inv, rhos, r_max)
    ok[:stop] = False
    return (int(np.flatnonzero(ok)[-1]), float(q[np.flatnonzero(ok)[-1]])) if ok.any() else (-1, math.nan)


def test_the_proved_target_is_the_one_every_radius_checked_gives(monkeypatch):
    veh = bv.Vehicle(bv.inverse_square(), bv.linear(s0=3.0), delta=0.2, d=0.05)
    kw = {"resolution": 8, "max_depth": 0}
    walked = bv.prove_basin(veh, **kw).target
    monkeypatch.setattr(rt, "_last_passing", _all_at_once)
    every = bv.prove_basin(veh, **kw).target
    assert (walked.rho, walked.q, walked.offset) == (every.rho, every.q, every.offset)
    assert np.array_equal(walked.T_inv, every.T_inv)
