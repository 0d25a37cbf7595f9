"""Soundness sweep of the (r, alpha) prover on random vehicles: no proved label is contradicted by
plain float simulation.

Vehicles are drawn at random (seeded): inverse-square or inverse-distance stimuli (peak, width and
source position drawn too), delta and d over the stability map's range (delta/d from 1/2 to 8),
linear, RBF, Monotone and expression connections with a rest circle, small tanh network policies
added to s0 - s, Braitenberg's linear wirings and an expression policy. Each is proved by
``bv.prove_basin`` at the defaults, with ``decide=0.9`` and on small grids, and held-out poses of
its proved cells (uniform in the cells, and on their corners and edges, each turned about the
source by a random angle) are simulated with ``bv.simulate`` (the model's Euler step as CasADi
generates it from the symbolic model: none of the prover's code). The ranks and the target make
every claim a finite one, checked without allowance for "not yet":

* reach (rank R): the orbit never goes beyond r_max, enters the target N within (R + 1) k_max
  steps, stays in it (a one-step N; a k-step N_k at every k-th step after entry) and contracts
  there: |T_inv (z_t - z*)|_inf <= q^j rho + offset / (1 - q) after j (k-)steps in N;
* leave (rank R): the orbit goes beyond r_max within (R + 1) k_max steps, plus the escape
  region's ceil((r_max - r_in) / gain) + 1 when there is one.

Besides: every labelled cell pushed again gives the same image, the reduced map's float orbit of
its points stays in every step's recorded enclosure and so does a tiny box's enclosure; two proofs
of one vehicle (other settings, the NumPy engine against the compiled one) never call one pose
reach and the other leave; and the independent checker finds the certificates valid.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import pytest
from helpers import orbit_misses, tanh_policy

import bvtheory as bv
from bvtheory.proofs import LEAVE, REACH
from bvtheory.proofs._radial_target import KStepTarget

#: Allowance of the float orbit against the real one in the target test (it rounds; the target's
#: containment is proved with padding far above this).
FLOAT_SLACK = 1e-9
#: Steps simulated per call of bv.simulate (the trajectory array of a chunk stays small).
SEGMENT = 500
#: Steps simulated beyond the longest claimed entry time, to see the contraction in N.
AFTER = 1000


# ------------------------------------------------------------------------- random vehicles
def _stimulus(rng: np.random.Generator) -> tuple[str, bv.Stimulus]:
    kind = rng.choice(["inverse-square", "inverse-distance"])
    if rng.random() < 0.5:
        g0, eta = 4.0, 0.25
    else:
        g0, eta = float(rng.uniform(2.0, 6.0)), float(rng.uniform(0.1, 1.0))
    centre = (0.0, 0.0) if rng.random() < 0.5 else tuple(float(v) for v in rng.uniform(-3.0, 3.0, 2))
    make = bv.inverse_square if kind == "inverse-square" else bv.inverse_distance
    return f"{kind} g0={g0:.3f} eta={eta:.3f} at {np.round(centre, 3).tolist()}", make(g0=g0, eta=eta, centre=centre)


def _geometry(rng: np.random.Generator) -> tuple[float, float]:
    delta = float(rng.uniform(0.1, 0.6))
    ratio = float(np.exp(rng.uniform(math.log(0.5), math.log(8.0))))   # delta / d
    return delta, delta / ratio


def _s0(rng: np.random.Generator, S: bv.Stimulus, delta: float) -> float:
    """A zero crossing with a two-sensor rest circle: below S(delta / 2)."""
    top = bv.connection.two_sensor_rest_limit(S, delta)
    return float(rng.uniform(0.3, 0.995) * top)


def random_vehicle(seed: int) -> tuple[str, bv.Vehicle]:
    """(description, vehicle) number ``seed`` of the sweep."""
    rng = np.random.default_rng([2026, seed])
    stim, S = _stimulus(rng)
    delta, d = _geometry(rng)
    peak = float(S.peak)
    kind = ["linear", "rbf", "monotone", "expr", "network", "wiring", "expr-policy"][seed % 7]
    if kind == "linear":
        s0, k = _s0(rng, S, delta), float(rng.uniform(0.5, 2.0))
        ctl = bv.linear(s0=s0, k=k)
        what = f"linear s0={s0:.4f} k={k:.3f}"
    elif kind == "rbf":
        n = int(rng.integers(3, 11))
        s0 = _s0(rng, S, delta)
        c = np.linspace(0.0, peak, n)
        w = float(rng.uniform(0.5, 1.5)) * (s0 - c) + rng.normal(0.0, 0.1, n)
        ctl = bv.RBF(w.tolist(), s_max=peak)
        what = f"rbf n={n} w={np.round(w, 3).tolist()}"
    elif kind == "monotone":
        n = int(rng.integers(3, 9))
        ctl = bv.monotone_for(S, delta, n, u=rng.normal(0.0, 1.0, n).tolist(), v=float(rng.normal(0.0, 1.5)))
        what = f"monotone n={n} s*={ctl.s_star:.4f}"
    elif kind == "expr":
        s0 = _s0(rng, S, delta)
        a, b = float(rng.uniform(0.5, 2.0)), float(rng.uniform(0.0, 0.3))
        ctl = bv.Connection.from_expr(f"{a:.6g}*tanh({s0:.9g} - s) + {b:.6g}*({s0:.9g} - s)**3")
        what = f"expr {ctl}"
    elif kind == "network":
        ctl = tanh_policy(seed=seed, hidden=int(rng.choice([4, 8, 16])))
        make = bv.inverse_square if rng.random() < 0.5 else bv.inverse_distance
        S = make(centre=S.source)
        stim = f"{make.__name__} at {np.round(S.source, 3).tolist()}"
        what = "tanh network + (3 - s)"
    elif kind == "wiring":
        name = str(rng.choice(["2a", "2b", "3a", "3b"]))
        k = float(rng.uniform(0.5, 2.0))
        c = float(rng.uniform(0.3, 0.99) * bv.connection.two_sensor_rest_limit(S, delta))
        ctl = bv.wiring(name, k=k, c=c)
        what = f"wiring {name} k={k:.3f} c={c:.4f}"
    else:
        s0 = _s0(rng, S, delta)
        e = float(rng.uniform(-0.2, 0.2))
        ctl = bv.ExprPolicy(f"{s0:.9g} - s_l", f"{s0:.9g} - s_r + {e:.4g}*(s_r - s_l)")
        what = f"expr policy s0={s0:.4f} e={e:.3f}"
    veh = bv.Vehicle(S, ctl, delta=delta, d=d)
    return f"#{seed} {kind}: {stim}; {what}; delta={delta:.3f}, d={d:.3f}", veh


# ------------------------------------------------------------------------- held-out poses
def poses_in_cells(pr: object, cells: np.ndarray, per_cell: int, rng: np.random.Generator
                   ) -> tuple[np.ndarray, np.ndarray]:
    """(cell of each pose, poses (m, 3)): ``per_cell`` points of each cell, the first on a corner,
    the second on an edge, the rest uniform inside; each turned about the source by a random angle
    (the map is rotation invariant)."""
    c = np.repeat(cells, per_cell)
    u = rng.random((c.size, 2))
    first = np.arange(c.size) % per_cell == 0
    u[first] = rng.integers(0, 2, (int(first.sum()), 2))               # a corner
    second = np.arange(c.size) % per_cell == 1
    u[second, 0] = rng.integers(0, 2, int(second.sum()))               # an edge r = const
    lo, hi = pr.lo[c], pr.hi[c]                                        # type: ignore[attr-defined]
    z = lo + u * (hi - lo)
    z[:, 0] = np.minimum(z[:, 0], pr.r_max)                            # type: ignore[attr-defined]
    phi = rng.uniform(-math.pi, math.pi, c.size)
    xs, ys = pr.vehicle.stimulus.source                                # type: ignore[attr-defined]
    poses = np.column_stack([xs + z[:, 0] * np.cos(phi), ys + z[:, 0] * np.sin(phi), z[:, 1] + math.pi + phi])
    return c, poses


def reduced(vehicle: bv.Vehicle, poses: np.ndarray) -> np.ndarray:
    """(r, alpha) of poses (..., 3): distance from the source and heading minus the source
    direction atan2(-(y - y_s), -(x - x_s)), unwrapped."""
    xs, ys = vehicle.stimulus.source
    dx, dy = poses[..., 0] - xs, poses[..., 1] - ys
    return np.stack([np.hypot(dx, dy), poses[..., 2] - np.arctan2(-dy, -dx)], axis=-1)


@dataclass
class Orbits:
    """What the simulation saw per pose."""

    top: np.ndarray        # largest r
    exit: np.ndarray       # first step with r > r_max (-1: none)
    entry: np.ndarray      # first step in N (-1: none)
    stray: np.ndarray      # a step after entry outside N (at the steps the target claims)
    excess: np.ndarray     # largest T-norm distance beyond the contraction bound after entry
    last: np.ndarray       # T-norm distance to z* at the last step
    steps: int


def _tnorm(target: object, z: np.ndarray) -> np.ndarray:
    zs = target.z_star                                                 # type: ignore[attr-defined]
    dz = np.stack([z[..., 0] - zs[0], np.remainder(z[..., 1] - zs[1] + math.pi, 2 * math.pi) - math.pi], axis=-1)
    return np.max(np.abs(dz @ np.asarray(target.T_inv).T), axis=-1)   # type: ignore[attr-defined]


def simulate_orbits(pr: object, poses: np.ndarray, steps: int) -> Orbits:
    """Simulate ``poses`` for ``steps`` Euler steps of ``bv.simulate`` and record what
    :class:`Orbits` holds, against the proof's region and target."""
    veh, dt, r_max = pr.vehicle, pr.dt, pr.r_max                       # type: ignore[attr-defined]
    tg = pr.target                                                     # type: ignore[attr-defined]
    m = poses.shape[0]
    top = np.zeros(m)
    exit_ = np.full(m, -1)
    entry = np.full(m, -1)
    stray = np.zeros(m, bool)
    excess = np.full(m, -np.inf)
    last = np.full(m, np.nan)
    kstep = isinstance(tg, KStepTarget)
    every = int(tg.steps) if kstep else 1
    if tg is not None:
        rho, q, off = float(tg.rho), float(tg.q), float(tg.offset)
        floor = off / (1.0 - q) + FLOAT_SLACK
    p, t0 = poses.copy(), 0
    while t0 < steps:
        n = min(SEGMENT, steps - t0)
        traj = bv.simulate(veh, p, n * dt, dt=dt, on_nonfinite="flag").poses   # (m, n + 1, 3)
        z = reduced(veh, traj)
        r = z[..., 0]
        rng_t = np.arange(t0, t0 + n + 1)
        top = np.maximum(top, np.nanmax(r, axis=1))
        out = r > r_max
        first = np.where(out.any(axis=1), np.argmax(out, axis=1) + t0, -1)
        exit_ = np.where((exit_ < 0) & (first >= 0), first, exit_)
        if tg is not None:
            d = _tnorm(tg, z)
            inside = d <= rho * (1 + FLOAT_SLACK) + FLOAT_SLACK
            f_in = np.where(inside.any(axis=1), np.argmax(inside, axis=1) + t0, -1)
            entry = np.where((entry < 0) & (f_in >= 0), f_in, entry)
            since = rng_t[None, :] - entry[:, None]
            claimed = (entry[:, None] >= 0) & (since >= 0) & (since % every == 0)
            stray |= np.any(claimed & ~inside, axis=1)
            bound = rho * q ** np.maximum(since // every, 0) + floor
            excess = np.maximum(excess, np.max(np.where(claimed, d - bound, -np.inf), axis=1))
            last = d[:, -1]
        p = traj[:, -1]
        t0 += n
    return Orbits(top, exit_, entry, stray, excess, last, steps)


def escape_steps(pr: object) -> int:
    esc = pr.escape                                                    # type: ignore[attr-defined]
    return 0 if esc is None else int(math.ceil((pr.r_max - esc.r_in) / esc.gain)) + 1  # type: ignore[attr-defined]


@dataclass
class Check:
    """The poses checked and what contradicted the proof (empty lists: nothing)."""

    n_reach: int
    n_leave: int
    bad: list
    steps: int


def check_proof(pr: object, per_cell: int, seed: int, max_poses: int = 6000) -> Check:
    """Held-out poses of every proved cell (at most ``max_poses`` per label: cells drawn at random
    when there are more), simulated for their claimed time and :data:`AFTER` steps more."""
    rng = np.random.default_rng(seed)
    bad: list = []
    lab, rank, k_max = pr.label, pr.rank, pr.k_max                     # type: ignore[attr-defined]
    counts = {}
    steps_used = 0
    for which in (REACH, LEAVE):
        cells = np.flatnonzero(lab == which)
        if cells.size * per_cell > max_poses:
            cells = rng.choice(cells, max_poses // per_cell, replace=False)
        counts[which] = cells.size * per_cell
        if not cells.size:
            continue
        c, poses = poses_in_cells(pr, cells, per_cell, rng)
        start_r = reduced(pr.vehicle, poses)[:, 0]                     # type: ignore[attr-defined]
        ok_start = start_r <= pr.r_max                                 # type: ignore[attr-defined]
        bound = (rank[c] + 1) * k_max + (escape_steps(pr) if which == LEAVE else 0)
        steps = int(bound.max()) + (AFTER if which == REACH else 1)
        steps_used = max(steps_used, steps)
        o = simulate_orbits(pr, poses, steps)
        if which == REACH:
            fail = ok_start & ((o.top > pr.r_max) | (o.entry < 0) | (o.entry > bound) | o.stray  # type: ignore[attr-defined]
                               | (o.excess > 0))
        else:
            fail = ok_start & ((o.exit < 0) | (o.exit > bound))
        for i in np.flatnonzero(fail)[:5]:
            bad.append({"label": "reach" if which == REACH else "leave", "cell": int(c[i]),
                        "box": [pr.lo[c[i]].tolist(), pr.hi[c[i]].tolist()],  # type: ignore[attr-defined]
                        "rank": int(rank[c[i]]), "bound": int(bound[i]), "pose": poses[i].tolist(),
                        "top": float(o.top[i]), "exit": int(o.exit[i]), "entry": int(o.entry[i]),
                        "stray": bool(o.stray[i]), "excess": float(o.excess[i]), "last": float(o.last[i])})
        if fail.any():
            bad.append({"label": "count", "which": int(which), "n": int(fail.sum())})
    return Check(counts[REACH], counts[LEAVE], bad, steps_used)


def edge_misses(pr: object, max_cells: int, per_cell: int, seed: int, dt_float: float | None = None) -> dict:
    """Labelled cells (at most ``max_cells``, drawn at random) pushed again through their k steps
    with the proof's engine, in another batch (a cell's enclosures depend on its own bits alone):
    ``cells``; ``differ``: those whose image differs from the proof's; ``miss``: those where the
    reduced map's float orbit of one of ``per_cell`` points of the cell (a corner, then uniform)
    leaves a step's recorded enclosure; ``tiny``: those where a tiny box (1e-9 cell widths) at a
    point of the cell, pushed through the same steps, does not hold the point's float orbit or
    does not meet the cell's enclosure (far narrower than a cell's enclosure: it sees errors the
    cell's width hides). ``dt_float``: the float map's step (default the proof's; another one is
    a broken reference, which ``tiny`` must see)."""
    from bvtheory.proofs._lohner import Disc, PushSettings

    rng = np.random.default_rng(seed)
    done = np.flatnonzero(pr.label != 0)                               # type: ignore[attr-defined]
    if done.size > max_cells:
        done = np.sort(rng.choice(done, max_cells, replace=False))
    out = {"cells": int(done.size), "differ": 0, "miss": 0, "tiny": 0}
    if not done.size:
        return out
    veh, eng = pr.vehicle, pr.engine                                   # type: ignore[attr-defined]
    dt = pr.dt if dt_float is None else dt_float                       # type: ignore[attr-defined]
    lo, hi = pr.lo[done], pr.hi[done]                                  # type: ignore[attr-defined]
    rec = eng.push(lo, hi, record=True, k_exact=pr.k[done])            # type: ignore[attr-defined]
    ilo, ihi = pr.image_lo[done], pr.image_hi[done]                    # type: ignore[attr-defined]
    same = (np.all(rec.lo == ilo, axis=1) & np.all(rec.hi == ihi, axis=1)) | \
        (~np.isfinite(ilo).all(axis=1) & ~np.isfinite(rec.lo).all(axis=1))
    out["differ"] = int((~same).sum())
    kk = int(rec.k.max())
    miss = np.zeros(done.size, bool)
    for j in range(per_cell):
        u = rng.integers(0, 2, lo.shape).astype(float) if j == 0 else rng.random(lo.shape)
        miss |= orbit_misses(rec, veh, lo, hi, kk, dt, k=rec.k, points=lo + u * (hi - lo), per_box=True)
    out["miss"] = int(miss.sum())
    z = lo + rng.random(lo.shape) * (hi - lo)
    w = 1e-9 * (hi - lo)
    tiny = eng.with_settings(PushSettings(k_max=pr.k_max, max_growth=1e12, region=Disc(1e9), target=None,  # type: ignore[attr-defined]
                                          pad=eng.settings.pad))
    t = tiny.push(z - w, z + w, record=True)
    n_t = np.minimum(t.k, rec.k)
    bad = orbit_misses(t, veh, z - w, z + w, kk, dt, k=n_t, points=z, per_box=True)
    for j in range(kk):   # the tiny box's enclosure meets the cell's (angles on the nearest copy)
        act = n_t > j
        tlo, thi = t.steps.E_lo[:, j], t.steps.E_hi[:, j]
        elo, ehi = rec.steps.E_lo[:, j], rec.steps.E_hi[:, j]
        with np.errstate(invalid="ignore"):
            gap = 0.5 * (elo[:, 1] + ehi[:, 1]) - 0.5 * (tlo[:, 1] + thi[:, 1])
            shift = 2 * math.pi * np.round(gap / (2 * math.pi))
            meet = ((tlo[:, 0] <= ehi[:, 0]) & (thi[:, 0] >= elo[:, 0]) & (tlo[:, 1] + shift <= ehi[:, 1] + 1e-9)
                    & (thi[:, 1] + shift >= elo[:, 1] - 1e-9))
            fin = np.isfinite(tlo).all(axis=1) & np.isfinite(elo).all(axis=1)
        bad |= act & fin & ~meet
    out["tiny"] = int(bad.sum())
    return out


def contradictions(a: object, b: object, m: int, seed: int) -> int:
    """Poses of the start square (any heading) one proof calls reach and the other leave."""
    rng = np.random.default_rng(seed)
    xs, ys = a.vehicle.stimulus.source                                 # type: ignore[attr-defined]
    r = a.r_max * np.sqrt(rng.random(m))                               # type: ignore[attr-defined]
    phi = rng.uniform(-math.pi, math.pi, m)
    poses = np.column_stack([xs + r * np.cos(phi), ys + r * np.sin(phi), rng.uniform(-math.pi, math.pi, m)])
    la, lb = a.classify(poses), b.classify(poses)                      # type: ignore[attr-defined]
    return int(np.sum(((la == "reach") & (lb == "leave")) | ((la == "leave") & (lb == "reach"))))


# ------------------------------------------------------------------------- the tests
#: Proof settings of the sweep: the defaults, the decision mode, small base grids, and per vehicle
#: one drawn at random (another time step, start square and edge length; :func:`odd_settings`).
SETTINGS = {"defaults": {}, "decide": {"decide": 0.9}, "small": {"resolution": 4, "max_depth": 3},
            "coarse": {"resolution": (8, 32), "max_depth": 4, "max_cells": 4000}}
#: Vehicles of the fast test and of the slow sweep.
FAST_SEEDS = (1, 5, 6, 11)
SLOW_SEEDS = tuple(range(42))


def odd_settings(seed: int) -> dict:
    """Settings drawn for vehicle ``seed``: dt, the start square's half-width (so r_max), t_max,
    the base grid and the tolerance."""
    rng = np.random.default_rng([7, seed])
    return {"dt": float(rng.choice([0.02, 0.05, 0.1])), "half_width": float(rng.uniform(3.0, 7.0)),
            "t_max": float(rng.choice([0.5, 2.0, 4.0])), "resolution": int(rng.choice([2, 8, 16, 32])),
            "tolerance": float(rng.choice([0.003, 0.03])), "max_cells": 20000}


def prove(veh: bv.Vehicle, name: str, seed: int) -> object:
    """``bv.prove_basin`` of the setting ``name``: one of :data:`SETTINGS`, "odd"
    (:func:`odd_settings`), or "kstep" (the defaults with the k-step target, which is off by
    default)."""
    from bvtheory.proofs import _radial

    if name == "odd":
        return bv.prove_basin(veh, **odd_settings(seed))
    if name == "kstep":
        saved = _radial.KSTEP_TARGET
        _radial.KSTEP_TARGET = True
        try:
            return bv.prove_basin(veh)
        finally:
            _radial.KSTEP_TARGET = saved
    return bv.prove_basin(veh, **SETTINGS[name])


def _sweep_one(seed: int, names: tuple, per_cell: int) -> list:
    what, veh = random_vehicle(seed)
    bad = []
    proofs = {}
    for name in names:
        try:
            pr = prove(veh, name, seed)
        except ValueError as exc:   # a region without the rest circle (a drawn half-width): refused
            assert name == "odd" and "does not contain the rest circle" in str(exc)
            continue
        proofs[name] = pr
        chk = check_proof(pr, per_cell, seed=seed)
        bad += [{"vehicle": what, "settings": name, **b} for b in chk.bad]
        e = edge_misses(pr, 20000, per_cell, seed)
        if e["differ"] or e["miss"] or e["tiny"]:
            bad.append({"vehicle": what, "settings": name, **e})
    names = [n for n in proofs if n != "odd"]   # the same region and time step
    for i in range(len(names)):
        for j in range(i + 1, len(names)):
            n = contradictions(proofs[names[i]], proofs[names[j]], 20000, seed)
            if n:
                bad.append({"vehicle": what, "settings": f"{names[i]} vs {names[j]}", "contradictions": n})
    return bad


@pytest.mark.parametrize("seed", FAST_SEEDS)
def test_random_vehicles_proved_labels_hold_in_simulation(seed):
    bad = _sweep_one(seed, ("small", "decide"), per_cell=2)
    assert not bad, bad


@pytest.mark.slow
@pytest.mark.parametrize("seed", SLOW_SEEDS)
def test_random_vehicles_proved_labels_hold_in_simulation_slow(seed):
    bad = _sweep_one(seed, (*SETTINGS, "odd", "kstep"), per_cell=4)
    assert not bad, bad


@pytest.mark.slow
@pytest.mark.parametrize("seed", (0, 1, 2, 4, 5))
def test_compiled_and_numpy_engines_never_contradict(seed):
    _, veh = random_vehicle(seed)
    kw = {"resolution": 8, "max_depth": 3}
    c = bv.prove_basin(veh, backend="c", **kw)
    n = bv.prove_basin(veh, backend="numpy", **kw)
    assert contradictions(c, n, 20000, seed) == 0
    if c.n_cells == n.n_cells and np.array_equal(c.lo, n.lo) and np.array_equal(c.hi, n.hi):
        # the same leaves: a label the NumPy engine proves, the compiled one proves too, or leaves open
        both = (c.label != 0) & (n.label != 0)
        assert np.array_equal(c.label[both], n.label[both])


def test_the_checks_see_a_wrong_label_and_a_wrong_map():
    """The sweep's checks can fail: labels swapped (reach <-> leave) on a proof with both are
    contradicted by the simulation, and the float map at dt = 0.0499 instead of 0.05 falls
    outside the tiny boxes' enclosures on most edges."""
    import dataclasses

    _, veh = random_vehicle(1)
    pr = bv.prove_basin(veh, decide=0.9)
    assert (pr.label == REACH).any() and (pr.label == LEAVE).any()
    swapped = dataclasses.replace(pr, label=np.where(pr.label == 0, 0, 3 - pr.label).astype(np.int8))
    chk = check_proof(swapped, 2, seed=0, max_poses=400)
    counts = {b["which"]: b["n"] for b in chk.bad if b["label"] == "count"}
    assert counts[REACH] > 0.9 * chk.n_reach and counts[LEAVE] > 0.9 * chk.n_leave
    e = edge_misses(pr, 500, 1, seed=0, dt_float=0.0499)
    assert e["differ"] == 0 and e["tiny"] > 0.8 * e["cells"]


@pytest.mark.slow
@pytest.mark.parametrize("seed", [s for s in SLOW_SEEDS if s % 7 != 4])   # a network checks for minutes
def test_random_vehicles_certificates_verify(seed, tmp_path):
    """The independent checker finds every random vehicle's certificate VALID on every labelled
    cell (a verdict, never an exception)."""
    _, veh = random_vehicle(seed)
    pr = bv.prove_basin(veh, resolution=8, max_depth=2)
    res = bv.verify_certificate(pr.save(tmp_path / "c.json"))
    assert res.verdict == "valid", str(res)
    assert sum(res.checked.values()) == int(np.count_nonzero(pr.label != 0))
