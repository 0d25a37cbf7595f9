"""The one-step target's radius search (bvtheory.proofs._radial_target): the coarse grid walked down
from the largest radius, the fine grid above the last passing radius narrowed to the boundary, all
box shapes in one call a round. On radii whose checks pass below a boundary and fail above it, this
finds the radius that checking every radius at once finds; on any pattern, it returns a radius whose
check passed."""

from __future__ import annotations

import numpy as np
import pytest
from helpers import tanh_policy

import bvtheory as bv
from bvtheory.proofs import _radial_target as rt


def _fake_checks(monkeypatch, passes):
    """_check_target replaced: a radius passes when ``passes(shape, rho)`` (shape: the T_inv's
    first entry); q = rho / 100, over any part of its cover (``cells``) as over the whole."""
    calls = []

    def fake(imap, z, T_inv, rhos, r_max, cells=None):
        rhos = np.atleast_1d(rhos)
        Ts = np.broadcast_to(T_inv, (len(rhos), 2, 2))
        ok = np.array([passes(float(T[0, 0]), r) for T, r in zip(Ts, rhos)])
        calls.append(len(rhos))
        return ok, rhos / 100, np.zeros(len(rhos))

    monkeypatch.setattr(rt, "_check_target", fake)
    return calls


def _every_radius(top, passes, shape):
    """The radius the two passes give when every radius of both grids is checked."""
    grid = np.geomspace(1e-4, top, rt.TARGET_CANDIDATES)
    if not passes(shape, grid[0]):
        return None
    i = max([j for j in range(1, len(grid)) if passes(shape, grid[j])], default=0)
    if i + 1 == len(grid):
        return grid[i]
    fine = np.geomspace(grid[i], grid[i + 1], rt.TARGET_CANDIDATES)
    return fine[max(j for j in range(len(fine)) if j == 0 or passes(shape, fine[j]))]


def _largest(found, area):
    return max(((area[a] * r[0] ** 2, r[0]) for a, r in enumerate(found) if r is not None), default=None)


def test_the_search_finds_the_largest_box(monkeypatch):
    """Each shape passes below its own boundary (drawn at random, some below the smallest radius,
    some above the largest): the largest box found (area |det T| rho^2) is the one every radius
    checked gives, with its q; a shape whose search stopped early (it could not give the largest
    box) has a radius that passed, at most its boundary radius."""
    rng = np.random.default_rng(3)
    for _ in range(300):
        n = int(rng.integers(1, 5))
        bound = 10.0 ** rng.uniform(-5, 0.5, n)
        passes = lambda t, r, bound=bound: r <= bound[int(round(10 * (t - 1)))]  # noqa: E731
        calls = _fake_checks(monkeypatch, passes)
        T_invs = [np.eye(2) * (1 + 0.1 * a) for a in range(n)]
        area = [1 / (1 + 0.1 * a) ** 2 for a in range(n)]
        found = rt._search_radii(None, np.zeros(2), T_invs, 1.0, 1.0)
        want = [_every_radius(1.0, passes, float(T[0, 0])) for T in T_invs]
        for got, w in zip(found, want):
            assert (got is None) == (w is None)
            if got is not None:
                assert got[0] <= w and got[1] == got[0] / 100
        assert _largest(found, area) == _largest([None if w is None else (w,) for w in want], area)
        assert len(calls) <= 16


def test_a_shape_on_the_coarse_grid_is_not_stopped_below_what_its_fine_grid_finds(monkeypatch):
    """Two shapes whose boundaries lie between the same two coarse radii: the second (the larger
    box at equal radius) still walks the coarse grid when the first has passed; it may stop only
    if no radius below the first coarse radius known to fail could give a larger box (the fine
    grid below that radius may still pass)."""
    for bound in ([0.50203962, 0.55108545], [0.01267568, 0.00312677, 0.01404154, 0.00350869]):
        passes = lambda t, r, bound=bound: r <= bound[int(round(10 * (t - 1)))]  # noqa: E731
        _fake_checks(monkeypatch, passes)
        T_invs = [np.eye(2) * (1 + 0.1 * a) for a in range(len(bound))]
        area = [1 / (1 + 0.1 * a) ** 2 for a in range(len(bound))]
        found = rt._search_radii(None, np.zeros(2), T_invs, 1.0, 1.0)
        want = [_every_radius(1.0, passes, float(T[0, 0])) for T in T_invs]
        assert _largest(found, area) == _largest([(w,) for w in want], area)


def test_on_any_pattern_the_radius_found_passed(monkeypatch):
    """Pass/fail patterns that are not monotone in the radius: the radius returned was checked and
    passed (a target is never a radius that failed or was not checked)."""
    rng = np.random.default_rng(5)
    for _ in range(300):
        p = rng.uniform()
        seen = {}

        def passes(a, r, p=p, seen=seen):
            key = (float(a), float(r))
            if key not in seen:
                seen[key] = bool(rng.uniform() < p)
            return seen[key]

        _fake_checks(monkeypatch, passes)
        found = rt._search_radii(None, np.zeros(2), [np.eye(2), 2 * np.eye(2)], 1.0, 1.0)
        for a, got in enumerate(found):
            if got is not None:
                assert seen[(float(a + 1), float(got[0]))]


def _all_at_once(imap, z, T_invs, top, r_max):
    out = []
    for T in T_invs:
        grid = np.geomspace(1e-4, top, rt.TARGET_CANDIDATES)
        ok, q, off = rt._check_target(imap, z, T, grid, r_max)
        if not ok[0]:
            out.append(None)
            continue
        i = int(np.flatnonzero(ok)[-1])
        rho, qq = grid[i], q[i]
        if i + 1 < len(grid):
            fine = np.geomspace(grid[i], grid[i + 1], rt.TARGET_CANDIDATES)
            ok2, q2, _ = rt._check_target(imap, z, T, fine, r_max)
            ok2[0] = True
            j = int(np.flatnonzero(ok2)[-1])
            rho, qq = fine[j], (q[i] if j == 0 else q2[j])
        out.append((float(rho), float(qq), float(off[0])))
    return out


def _newton_every_step(fmap, params, z0):
    """Newton in (r, alpha) without the stop at round-off (it runs until a step is below 1e-15 |z|,
    at most 30 steps): the reference of :func:`rt._fixed_point_2d`."""
    z = np.array(z0, float)
    for _ in range(30):
        g = fmap(z[None], params)[0] - z
        J = fmap.jac(z[None], params)[0] - np.eye(2)
        step = np.linalg.solve(J, g)
        z = z - step
        if np.max(np.abs(step)) < 1e-15 * max(float(np.max(np.abs(z))), 1.0):
            break
    return z, fmap.jac(z[None], params)[0]


def _benchmark_policy():
    from benchmarks.policy_proof import tanh_policy as benchmark_tanh_policy

    return benchmark_tanh_policy()


TARGET_CASES = {
    "F = 3 - s": (lambda: bv.linear(s0=3.0), {}),
    "2-16-2 tanh policy": (tanh_policy, {}),
    "2-64-64-2 tanh policy": (_benchmark_policy, {}),
    "wiring 2a": (lambda: bv.wiring("2a", k=1.0, c=3.0), {"half_width": 1.5, "r_max": 3.0}),
    "wiring 3a": (lambda: bv.wiring("3a", k=1.435, c=3.12), {"half_width": 1.5, "r_max": 3.0}),
}


@pytest.mark.parametrize("case", sorted(TARGET_CASES))
def test_the_proved_target_is_the_one_every_radius_checked_gives(monkeypatch, case):
    """The lazy search (corners first, each round's probes only down to the first that passes)
    gives the target bit for bit that checking every radius of both grids in full gives; with
    Newton also run without its stop at round-off, the same radius and box shape, and z*, T^-1
    and q within round-off."""
    make, extra = TARGET_CASES[case]
    veh = bv.Vehicle(bv.inverse_square(), make(), delta=0.2, d=0.05)
    kw = {"resolution": 4, "max_depth": 0, **extra}
    searched = bv.prove_basin(veh, **kw).target
    assert searched is not None
    monkeypatch.setattr(rt, "_search_radii", _all_at_once)
    every = bv.prove_basin(veh, **kw).target
    assert (searched.rho, searched.q, searched.offset) == (every.rho, every.q, every.offset)
    assert np.array_equal(searched.T_inv, every.T_inv) and np.array_equal(searched.z_star, every.z_star)
    monkeypatch.setattr(rt, "_fixed_point_2d", _newton_every_step)
    slow = bv.prove_basin(veh, **kw).target
    assert slow.rho == searched.rho
    assert np.allclose(slow.T_inv, searched.T_inv, rtol=0, atol=1e-12)
    assert np.allclose(slow.z_star, searched.z_star, rtol=0, atol=1e-12)
    assert abs(slow.q - searched.q) < 1e-12
