"""Benchmarks of the hot path: one command, a table, ``benchmarks/results.json``.

Usage::

    python -m benchmarks.run            # everything but the learning grid (a few minutes)
    python -m benchmarks.run --quick    # fewer repeats, smaller ranges (about a minute)
    python -m benchmarks.run --grid     # also time the full `bvlearn reproduce` grid

Every timing is repeated; ``best`` and ``median`` (seconds) are both reported, and the ratios
that are the targets are computed within one run from the best times (the machines are shared
and noisy; absolute times are not a target). The first call of each compiled function is timed
separately (``first_call_s``): it builds the CasADi functions and compiles them to C, or loads
them from the disk cache (``compile_stats``).

Sections (keys of results.json):

1. ``throughput``: 1280 start poses x 400 Euler steps, two-sensor model, 10-kernel RBF,
   inverse-square stimulus, through ``bv.simulate`` (the roll-out layer's default SIMD kernels,
   :mod:`bvtheory.simd`, and the compiled CasADi chunks of ``BVTHEORY_SIMD=0`` on 2 threads and on
   1) and through the learner's return (:func:`learn.returns.return_function`, on the same two
   backends), and the SIMD kernels alone (the simulate step, the return's step for rewards 1
   and 3) with our portable elementary functions and with glibc's libmvec
   (``portable_over_libmvec``: the cost of portability), side by side with the hand-written NumPy
   baseline (:mod:`benchmarks.baseline`) and the model's lambdified NumPy right-hand side, timed
   round-robin (:func:`timeit_interleaved`); vehicle-steps per second, ratios, max |pose
   difference| to the baseline.
2. ``gradient``: one gradient of the sampled return (N = 10, reward 1, M = 16 and 256 poses):
   exact (:func:`learn.returns.return_gradient_function`) and central differences (2N + 1
   weight vectors in one call), each as a multiple of one roll-out (the return of one weight
   vector on the same poses).
3. ``check`` and ``import``: ``bv.check`` on the benchmark vehicle; ``import bvtheory`` in a
   fresh interpreter (best of 5).
4. ``scaling``: cost against batch size, horizon and number of kernels (the points of a sweep
   timed round-robin); log-log exponents of the best wall time and of the best CPU time, fitted
   over the range where per-call overhead does not dominate (stated with the fit).
5. ``grid``: wall time of ``bvlearn reproduce`` with the documented defaults (``--grid``).
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import statistics
import subprocess
import sys
import tempfile
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np

import bvtheory as bv
from bvtheory import compiled, rollout, simd
from bvtheory.steps import fast_step
from bvtheory.threads import thread_count
from learn import returns as ret

from .baseline import numpy_euler, numpy_model_euler

HERE = Path(__file__).resolve().parent
#: The benchmark problem.
N_POSES, N_STEPS, N_KERNELS, DT = 1280, 400, 10, 0.05


def linear_fit_weights(n_kernels: int, s_max: float = 4.0) -> np.ndarray:
    """Weights of the n-kernel RBF (default width) closest in least squares to the classical
    F(s) = S(0) - s on [0, S(0)]: decreasing, zero at the source, so the vehicles converge to it.
    (A connection whose zero lies inside the range, such as linspace(3, -1, N), parks the vehicles
    on the ring F = 0 where v ~ 0 changes sign with the rounding: the trajectories and the reward
    switch there are ill-conditioned, and no two correct implementations agree to 1e-9.)"""
    F = bv.RBF(np.zeros(n_kernels), s_max=s_max)
    s = np.linspace(0.0, s_max, 4 * n_kernels + 200)
    return np.linalg.lstsq(F.basis(s), s_max - s, rcond=None)[0]


#: The benchmark connection: the 10-kernel RBF fit of F = 4 - s.
WEIGHTS = linear_fit_weights(N_KERNELS)
#: Seed of the start poses (bv.sample_start_poses: the paper's square and +-90 degree headings).
SEED = 0
#: Agreement required between the compiled path and the NumPy baseline.
BASELINE_TOL = 1e-9
#: Reward of the gradient benchmark (the paper's reward 1, S_L + S_R while v > 0) and its pose counts.
GRAD_REWARD = 1
GRAD_POSES = (16, 256)


def timeit(fn: Callable[[], Any], repeats: int) -> dict:
    """Run ``fn`` ``repeats`` times; best and median wall time in seconds, and the best CPU time
    of the process (all threads; less sensitive to other load on the machine)."""
    return timeit_interleaved({"fn": fn}, repeats)["fn"]


def timeit_interleaved(fns: dict[str, Callable[[], Any]], repeats: int | dict[str, int]) -> dict[str, dict]:
    """:func:`timeit` of several functions, round-robin: repeat r runs every function once before
    repeat r + 1 starts, so a burst of load from other jobs on the shared machine hits all of
    them alike instead of one point of a sweep (``repeats`` may give a count per function)."""
    want = {k: repeats if isinstance(repeats, int) else repeats[k] for k in fns}
    times: dict[str, list[float]] = {k: [] for k in fns}
    cpu: dict[str, list[float]] = {k: [] for k in fns}
    for r in range(max(want.values())):
        for k, fn in fns.items():
            if r >= want[k]:
                continue
            c = time.process_time()
            t = time.perf_counter()
            fn()
            times[k].append(time.perf_counter() - t)
            cpu[k].append(time.process_time() - c)
    return {k: {"best": min(times[k]), "median": statistics.median(times[k]), "cpu_best": min(cpu[k]),
                "repeats": want[k]} for k in fns}


def first_call(fn: Callable[[], Any]) -> float:
    t = time.perf_counter()
    fn()
    return time.perf_counter() - t


def vehicle(n_kernels: int = N_KERNELS) -> bv.Vehicle:
    w = WEIGHTS if n_kernels == N_KERNELS else linear_fit_weights(n_kernels)
    return bv.Vehicle(bv.inverse_square(), bv.RBF(w, s_max=4.0))


def poses(m: int, seed: int = SEED) -> np.ndarray:
    return bv.sample_start_poses(np.random.default_rng(seed), m)


# ------------------------------------------------------------------------ 1. throughput


def bench_throughput(repeats: int) -> dict:
    veh = vehicle()
    P = poses(N_POSES)
    t_final = N_STEPS * DT
    steps = N_POSES * N_STEPS
    S = veh.stimulus
    out: dict[str, Any] = {"problem": {"poses": N_POSES, "steps": N_STEPS, "kernels": N_KERNELS, "dt": DT,
                                       "stimulus": "inverse-square g0=4 eta=0.25", "threads": thread_count(),
                                       "delta": veh.delta, "d": veh.d, "weights": WEIGHTS.tolist()}}

    def switched(value: str, fn: Callable[[], Any]) -> Callable[[], Any]:
        """fn with $BVTHEORY_SIMD set to value for the call (restored after)."""
        def run() -> Any:
            before = os.environ.get(rollout.ENV_SIMD)
            os.environ[rollout.ENV_SIMD] = value
            try:
                return fn()
            finally:
                if before is None:
                    os.environ.pop(rollout.ENV_SIMD, None)
                else:
                    os.environ[rollout.ENV_SIMD] = before
        return run

    sim = switched("", lambda: bv.simulate(veh, P, t_final))              # the default: SIMD kernels
    sim_casadi = switched("0", lambda: bv.simulate(veh, P, t_final))      # the compiled CasADi chunks
    f_ret = ret.return_function(bv.Vehicle(S, veh.connection), 1, t_final=t_final, n_poses=N_POSES, n_weights=1)
    args = (WEIGHTS[:, None], P.T, veh.delta, veh.d)
    ret_default = switched("", lambda: f_ret(*args))                       # the return's default: SIMD
    ret_casadi = switched("0", lambda: f_ret(*args))
    chunks = rollout.CasadiChunks(fast_step(veh, "euler", DT), final_only=False)

    def casadi_1thread() -> Any:
        return chunks.run(P, veh.params[None, :], N_STEPS, None, n_threads=1)

    def base() -> np.ndarray:
        return numpy_euler(P, WEIGHTS, veh.connection.centres, veh.connection.width, delta=veh.delta, d=veh.d,
                           g0=4.0, eta=0.25, dt=DT, n_steps=N_STEPS)

    runs = {"simulate": sim, "simulate_casadi": sim_casadi, "simulate_casadi_1thread": casadi_1thread,
            "return": ret_default, "return_casadi": ret_casadi}
    # the kernels alone, with our portable elementary functions and with glibc's libmvec (as they
    # were built before they were portable): the cost of portability
    x4 = np.column_stack([P, np.zeros(N_POSES)])
    kernel_steps = {"simulate": (fast_step(veh, "euler", DT).fn, False, P),
                    "return1": (ret.reward_step(veh, 1, DT, 3.0, 0.2).fn, True, x4),
                    "return3": (ret.reward_step(veh, 3, DT, 3.0, 0.2).fn, True, x4)}
    for label, (fn, final_only, x0) in kernel_steps.items():
        for functions in ("portable", "libmvec"):
            k = simd.simd_rollout(fn, final_only=final_only, functions=functions)
            if k is not None:
                runs[f"kernel_{label}_{functions}"] = lambda k=k, x0=x0: k(x0, veh.params, N_STEPS)
    out["first_call_s"] = {k: first_call(fn) for k, fn in runs.items()}
    model = bv.model_of(veh)
    runs["numpy_baseline"] = base
    runs["numpy_model_rhs"] = lambda: numpy_model_euler(model, veh.params, P, DT, N_STEPS)
    times = timeit_interleaved(runs, {**{k: repeats for k in runs}, "numpy_model_rhs": max(1, repeats // 2)})
    out["times_s"] = times
    out["vehicle_steps_per_s"] = {k: steps / v["best"] for k, v in times.items()}
    b = times["numpy_baseline"]["best"]
    out["ratio_vs_numpy_baseline"] = {k: b / v["best"] for k, v in times.items() if k != "numpy_baseline"}
    out["cpu_ratio_vs_numpy_baseline"] = {k: times["numpy_baseline"]["cpu_best"] / v["cpu_best"]
                                          for k, v in times.items() if k != "numpy_baseline"}
    out["portable_over_libmvec"] = {
        label: {"wall": times[f"kernel_{label}_portable"]["best"] / times[f"kernel_{label}_libmvec"]["best"],
                "cpu": times[f"kernel_{label}_portable"]["cpu_best"] / times[f"kernel_{label}_libmvec"]["cpu_best"]}
        for label in kernel_steps if f"kernel_{label}_libmvec" in times and f"kernel_{label}_portable" in times}
    reference = base()
    poses_of = {"simulate": sim().poses, "simulate_casadi": sim_casadi().poses,
                "numpy_model_rhs": numpy_model_euler(model, veh.params, P, DT, N_STEPS)}
    out["max_abs_pose_diff_vs_numpy_baseline"] = {k: float(np.abs(v - reference).max()) for k, v in poses_of.items()}
    out["max_abs_pose_diff_simd_vs_casadi"] = float(np.abs(poses_of["simulate"] - poses_of["simulate_casadi"]).max())
    if "kernel_simulate_libmvec" in runs:
        out["max_abs_pose_diff_portable_vs_libmvec"] = float(np.abs(runs["kernel_simulate_portable"]()
                                                                    - runs["kernel_simulate_libmvec"]()).max())
    # the learner's return against the baseline's (the same roll-outs, reward 1 = S_L + S_R while v > 0)
    _, r_base = numpy_euler(P, WEIGHTS, veh.connection.centres, veh.connection.width, delta=veh.delta, d=veh.d,
                            g0=4.0, eta=0.25, dt=DT, n_steps=N_STEPS, with_return=True)
    r = {"return": float(np.asarray(ret_default()).ravel()[0]),
         "return_casadi": float(np.asarray(ret_casadi()).ravel()[0])}
    out["return_reward1"] = {**r, "numpy_baseline": r_base, "abs_diff": {k: abs(v - r_base) for k, v in r.items()}}
    out["agrees_to_1e-9"] = bool(all(v < BASELINE_TOL for v in out["max_abs_pose_diff_vs_numpy_baseline"].values())
                                 and all(v < BASELINE_TOL * max(1.0, abs(r_base))
                                         for v in out["return_reward1"]["abs_diff"].values()))
    return out


# ------------------------------------------------------------------------ 2. gradient


#: Positive decreasing weights for the gradient benchmark: F > 0 on [0, 4], so no roll-out
#: crosses the v > 0 switch (a learner's weights in mid-training).
GRAD_WEIGHTS = np.linspace(2.2, 0.2, N_KERNELS)


def _gradient_row(M: int, repeats: int) -> dict:
    veh = vehicle()
    S, F = veh.stimulus, veh.connection
    N = F.n_params
    h = 0.02                                            # LearnConfig.perturbation
    w = GRAD_WEIGHTS
    P = poses(M, seed=1).T
    one = ret.return_function(bv.Vehicle(S, F), GRAD_REWARD, t_final=N_STEPS * DT, n_poses=M, n_weights=1)
    fd = ret.return_function(bv.Vehicle(S, F), GRAD_REWARD, t_final=N_STEPS * DT, n_poses=M, n_weights=2 * N + 1)
    ex = ret.return_gradient_function(bv.Vehicle(S, F), GRAD_REWARD, t_final=N_STEPS * DT, n_poses=M)
    W = np.column_stack([w, w[:, None] + h * np.eye(N), w[:, None] - h * np.eye(N)])
    calls = {"rollout": lambda: one(w[:, None], P, veh.delta, veh.d), "fd": lambda: fd(W, P, veh.delta, veh.d),
             "exact": lambda: ex(w, P, veh.delta, veh.d)}
    first = {k: first_call(c) for k, c in calls.items()}
    t = timeit_interleaved(calls, repeats)
    Rs = np.asarray(calls["fd"]()).ravel()
    g_fd = (Rs[1:N + 1] - Rs[N + 1:]) / (2 * h)
    g_ex = np.asarray(calls["exact"]()[1]).ravel()
    h_small = 1e-4                                      # FD converges to the exact gradient as h^2
    Ws = np.column_stack([w, w[:, None] + h_small * np.eye(N), w[:, None] - h_small * np.eye(N)])
    Rs = np.asarray(fd(Ws, P, veh.delta, veh.d)).ravel()
    g_fd_small = (Rs[1:N + 1] - Rs[N + 1:]) / (2 * h_small)
    return {"n_poses": M, "n_kernels": N, "reward": GRAD_REWARD, "steps": N_STEPS, "delta": veh.delta, "d": veh.d,
            "first_call_s": first,
            "times_s": t, "exact_over_rollout": t["exact"]["best"] / t["rollout"]["best"],
            "fd_over_rollout": t["fd"]["best"] / t["rollout"]["best"],
            "exact_over_rollout_cpu": t["exact"]["cpu_best"] / t["rollout"]["cpu_best"],
            "fd_over_rollout_cpu": t["fd"]["cpu_best"] / t["rollout"]["cpu_best"], "fd_vectors": 2 * N + 1, "fd_h": h,
            "max_rel_diff_exact_vs_fd": float(np.abs(g_ex - g_fd).max() / np.abs(g_ex).max()),
            "max_rel_diff_exact_vs_fd_h1e-4": float(np.abs(g_ex - g_fd_small).max() / np.abs(g_ex).max())}


def bench_gradient(repeats: int) -> dict:
    return {"rows": [_gradient_row(M, repeats) for M in GRAD_POSES],
            "weights": GRAD_WEIGHTS.tolist(),
            "note": "one roll-out = the return of one weight vector on the same M poses; FD = central "
                    "differences, 2N + 1 weight vectors in one call; exact vs FD differ by FD's O(h^2) "
                    "error: large at the learner's h = 0.02 (the return is strongly curved), ~1e-5 at "
                    "h = 1e-4"}


# ------------------------------------------------------------------------ 3. check, import


def bench_check_and_import(repeats: int) -> dict:
    out: dict[str, Any] = {}
    try:
        check = bv.check
    except (AttributeError, ImportError) as exc:
        out["check"] = {"skipped": f"bv.check is not available ({exc})"}
    else:
        veh = vehicle()
        first = first_call(lambda: check(veh))
        t = timeit(lambda: check(veh), repeats)
        out["check"] = {"first_call_s": first, "times_s": t, "passed": bool(check(veh).passed)}
    code = "import time; t = time.perf_counter(); import bvtheory; print(time.perf_counter() - t)"
    times = []
    for _ in range(5):
        res = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True,
                             cwd=HERE.parent)
        times.append(float(res.stdout.strip()))
    out["import_bvtheory_s"] = {"best": min(times), "median": statistics.median(times), "repeats": 5}
    return out


# ------------------------------------------------------------------------ 4. scaling


def _fit(xs: list[float], timings: list[dict], lo: float) -> dict:
    """Log-log slopes of the best wall time and of the best CPU time (process time, all threads)
    against x, over x >= lo and over the full range."""
    x = np.asarray(xs, float)
    sel = x >= lo

    def slope(t: np.ndarray, mask: np.ndarray) -> float:
        return float(np.polyfit(np.log(x[mask]), np.log(t[mask]), 1)[0]) if mask.sum() >= 2 else float("nan")

    wall = np.asarray([r["best"] for r in timings], float)
    cpu = np.asarray([r["cpu_best"] for r in timings], float)
    return {"best_s": wall.tolist(), "cpu_best_s": cpu.tolist(), "exponent": slope(wall, sel),
            "exponent_cpu": slope(cpu, sel), "fit_range": [float(x[sel].min()), float(x[sel].max())],
            "exponent_full_range": slope(wall, np.ones_like(sel)),
            "exponent_cpu_full_range": slope(cpu, np.ones_like(sel))}


def bench_scaling(repeats: int, quick: bool) -> dict:
    out: dict[str, Any] = {}
    veh = vehicle()
    # batch size (n = 400)
    sizes = [1, 10, 100, 1000, 10_000] + ([] if quick else [100_000])
    P_all = poses(max(sizes), seed=2)
    fns = {}
    for m in sizes:
        P = P_all[:m]
        bv.simulate(veh, P, N_STEPS * DT)
        fns[str(m)] = lambda P=P: bv.simulate(veh, P, N_STEPS * DT)
    timings = list(timeit_interleaved(fns, {str(m): repeats if m < 100_000 else 2 for m in sizes}).values())
    fit = _fit(sizes, timings, 1000)
    out["batch"] = {"sizes": sizes, **fit, "steps_per_s": [m * N_STEPS / t for m, t in zip(sizes, fit["best_s"])],
                    "fixed": "400 steps, 10 kernels"}
    # horizon (m = 1280)
    P = poses(N_POSES, seed=3)
    horizons = [25, 50, 100, 200, 400, 800] + ([] if quick else [1600])
    fns = {}
    for n in horizons:
        bv.simulate(veh, P, n * DT)
        fns[str(n)] = lambda n=n: bv.simulate(veh, P, n * DT)
    timings = list(timeit_interleaved(fns, repeats).values())
    out["horizon"] = {"steps": horizons, **_fit(horizons, timings, 100), "fixed": "1280 poses, 10 kernels"}
    # kernels (m = 1280, n = 400)
    kernels = [5, 10, 20, 40, 80, 160] + ([] if quick else [320, 640])
    fns = {}
    for k in kernels:
        vk = vehicle(k)
        bv.simulate(vk, P, N_STEPS * DT)
        fns[str(k)] = lambda vk=vk: bv.simulate(vk, P, N_STEPS * DT)
    timings = list(timeit_interleaved(fns, repeats).values())
    out["kernels"] = {"kernels": kernels, **_fit(kernels, timings, 80 if quick else 160),
                      "fixed": "1280 poses, 400 steps",
                      "note": "cost = a + b N: the stimulus, sin/cos, the output array and the 2 exponentials per "
                              "block of 13 kernels do not grow with N, so the exponent approaches 1 where the "
                              "per-kernel multiply-adds dominate. Before bvtheory.fast clamped u (U_CLAMP), blocks "
                              "far from the reading walked through subnormal numbers, which made 40-640 kernels "
                              "2-5x slower and the exponent 0.67"}
    return out


# ------------------------------------------------------------------------ 5. grid


def _grid_run(tmp: str, name: str, simd_switch: str) -> dict:
    """``bvlearn reproduce`` with the documented defaults in a fresh process; wall time and the
    successes per cell."""
    out_dir = Path(tmp) / name
    cmd = [sys.executable, "-m", "learn.cli", "reproduce", "--out", str(out_dir), "--jobs", "2"]
    env = {**os.environ, rollout.ENV_SIMD: simd_switch}
    t = time.perf_counter()
    res = subprocess.run(cmd, capture_output=True, text=True, cwd=HERE.parent, env=env)
    wall = time.perf_counter() - t
    command = " ".join([f"{rollout.ENV_SIMD}={simd_switch}", "bvlearn", *cmd[3:]])
    row: dict[str, Any] = {"wall_s": wall, "command": command,
                           "returncode": res.returncode,
                           "tail": (res.stdout or res.stderr).strip().splitlines()[-3:]}
    summary = out_dir / "summary.json"
    if summary.exists():
        cells = json.loads(summary.read_text())["cells"]
        row["successes"] = {f"{c['stimulus']} r{c['reward']}": c["successes"] for c in cells}
        row["total_successes"] = sum(c["successes"] for c in cells)
    return row


def _compare_trials(a: Path, b: Path) -> dict:
    """Trial by trial: max |learned weight difference| and the trials whose check verdict differs."""
    dw, differ, same_reasons = [], [], 0
    for fa in sorted(a.glob("*/*/trial-*.json")):
        fb = b / fa.relative_to(a)
        if not fb.exists():
            continue
        ta, tb = json.loads(fa.read_text()), json.loads(fb.read_text())
        dw.append(float(np.abs(np.subtract(ta["connection"]["weights"], tb["connection"]["weights"])).max()))
        same_reasons += ta["reasons"] == tb["reasons"]
        if ta["passed"] != tb["passed"]:
            differ.append(f"{fa.relative_to(a).with_suffix('')}: {ta['passed']} -> {tb['passed']}")
    d = np.asarray(dw)
    return {"trials": len(dw), "weights_identical": int((d == 0).sum()),
            "max_abs_weight_diff_median": float(np.median(d)) if dw else None,
            "max_abs_weight_diff_max": float(d.max()) if dw else None,
            "trials_weights_differ_over_1e-2": int((d > 1e-2).sum()), "check_reasons_identical": same_reasons,
            "verdict_differs": differ}


def bench_grid(enabled: bool) -> dict:
    """The default grid (every roll-out on the SIMD kernels) and the same with BVTHEORY_SIMD=0
    (CasADi everywhere): wall times, and trial by trial whether weights and verdicts agree."""
    if not enabled:
        return {"wall_s": None, "reason": "not run: pass --grid (the full grid takes minutes)"}
    try:
        import learn.grid  # noqa: F401
    except ImportError as exc:
        return {"wall_s": None, "reason": f"bvlearn reproduce is not available ({exc})"}
    with tempfile.TemporaryDirectory() as tmp:
        default = _grid_run(tmp, "default", "")
        casadi = _grid_run(tmp, "casadi", "0")
        casadi["vs_default"] = _compare_trials(Path(tmp) / "default", Path(tmp) / "casadi")
    return {**default, "casadi_everywhere": casadi,
            "note": "the SIMD kernels differ from the CasADi path by ~1e-12 rounding; the hill climber "
                    "amplifies it, so single trials can end differently and the success counts move by a few "
                    "of 80 (see docs/learning.md)"}


# ------------------------------------------------------------------------ main


def _machine() -> dict:
    import casadi as ca

    return {"cpus": os.cpu_count(), "platform": platform.platform(), "python": platform.python_version(),
            "casadi": str(getattr(ca, "__version__", "?")), "numpy": np.__version__,
            "compiler": compiled.find_compiler(), "cflags": list(compiled.CFLAGS), "simd_flags": list(simd.SIMD_FLAGS),
            "jit": compiled.jit_enabled(), "simd": rollout.backend() == "simd",
            "loadavg_start": list(os.getloadavg())}


def table(res: dict) -> str:
    lines = [""]
    th = res.get("throughput")
    if th:
        lines.append("1. roll-out throughput, 1280 poses x 400 Euler steps (vehicle-steps/s; best of repeats)")
        lines.append("   (simulate, return: the default backend, SIMD kernels of bvtheory.simd; *_casadi: "
                     "BVTHEORY_SIMD=0, the compiled CasADi chunks; *_1thread: the chunks alone in one thread)")
        for k, v in th["vehicle_steps_per_s"].items():
            ratio = th["ratio_vs_numpy_baseline"].get(k)
            r = f"{ratio:6.2f}x baseline" if ratio else "      (baseline)"
            cpu = th["cpu_ratio_vs_numpy_baseline"].get(k)
            c = f"(CPU time {cpu:5.2f}x)" if cpu else ""
            lines.append(f"   {k:24s} {v / 1e6:8.2f} M/s   {r} {c:20s} median {th['times_s'][k]['median']:.3f} s")
        diffs = ", ".join(f"{k} {v:.1e}" for k, v in th["max_abs_pose_diff_vs_numpy_baseline"].items())
        rets = ", ".join(f"{k} {v:.1e}" for k, v in th["return_reward1"]["abs_diff"].items())
        lines.append(f"   max |pose - baseline|: {diffs}; SIMD vs CasADi {th['max_abs_pose_diff_simd_vs_casadi']:.1e}; "
                     f"|return - baseline return|: {rets}")
        if th.get("portable_over_libmvec"):
            cost = ", ".join(f"{k} {v['wall']:.2f}x (CPU {v['cpu']:.2f}x)"
                             for k, v in th["portable_over_libmvec"].items())
            lines.append(f"   portable kernels / libmvec kernels (time, best of repeats): {cost}")
    if "gradient" in res:
        lines.append("2. gradient of the sampled return, as multiples of one roll-out")
        for r in res["gradient"]["rows"]:
            lines.append(f"   M={r['n_poses']:4d} N={r['n_kernels']}: exact {r['exact_over_rollout']:5.2f}x "
                         f"(CPU {r['exact_over_rollout_cpu']:.2f}x), FD ({r['fd_vectors']} vectors) "
                         f"{r['fd_over_rollout']:5.2f}x (CPU {r['fd_over_rollout_cpu']:.2f}x), "
                         f"roll-out {r['times_s']['rollout']['best'] * 1e3:.2f} ms, "
                         f"|exact - FD|/|exact| {r['max_rel_diff_exact_vs_fd']:.1e} (h={r['fd_h']}), "
                         f"{r['max_rel_diff_exact_vs_fd_h1e-4']:.1e} (h=1e-4)")
    ci = res.get("check_import")
    if ci:
        chk = ci["check"]
        lines.append("3. " + (f"bv.check: {chk['times_s']['best']:.3f} s (first call {chk['first_call_s']:.2f} s)"
                              if "times_s" in chk else chk["skipped"])
                     + f"; import bvtheory: {ci['import_bvtheory_s']['best']:.3f} s (best of 5)")
    sc = res.get("scaling")
    if sc:
        fits = [f"{k} {sc[k]['exponent']:.2f} (CPU {sc[k].get('exponent_cpu', float('nan')):.2f}) over "
                f"{sc[k]['fit_range'][0]:g}-{sc[k]['fit_range'][1]:g} (full range {sc[k]['exponent_full_range']:.2f})"
                for k in ("batch", "horizon", "kernels")]
        lines.append("4. scaling exponents (log-log fit of the best wall time, and of the best CPU time): "
                     + ", ".join(fits))
    g = res.get("grid")
    if g:
        wall = f"{g['wall_s']:.1f} s" if g["wall_s"] is not None else g["reason"]
        line = f"5. bvlearn reproduce grid: {wall}"
        if "total_successes" in g:
            line += f" ({g['total_successes']}/80 pass bv.check)"
        cg = g.get("casadi_everywhere")
        if cg:
            vs = cg.get("vs_default", {})
            line += (f"; with BVTHEORY_SIMD=0: {cg['wall_s']:.1f} s ({cg.get('total_successes')}/80, weights "
                     f"identical in {vs.get('weights_identical')}, check reasons in {vs.get('check_reasons_identical')}"
                     f" of {vs.get('trials')} trials, {len(vs.get('verdict_differs', []))} verdicts differ)")
        lines.append(line)
    return "\n".join(lines)


#: The sections, in the order they run.
SECTIONS = ("throughput", "gradient", "check_import", "scaling", "grid")


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(prog="python -m benchmarks.run", description=__doc__.split("\n")[0])
    p.add_argument("--quick", action="store_true", help="fewer repeats and smaller ranges")
    p.add_argument("--grid", action="store_true", help="also time the full `bvlearn reproduce` grid")
    p.add_argument("--out", default=str(HERE / "results.json"), help="results file (default benchmarks/results.json)")
    p.add_argument("--sections", default=",".join(SECTIONS),
                   help=f"comma-separated subset of {','.join(SECTIONS)}; the others are kept from an existing "
                        "results file (default: all)")
    args = p.parse_args(argv)
    wanted = [x.strip() for x in args.sections.split(",") if x.strip()]
    unknown = set(wanted) - set(SECTIONS)
    if unknown:
        p.error(f"unknown section(s) {sorted(unknown)}; choose from {list(SECTIONS)}")
    repeats = 3 if args.quick else 7
    out_path = Path(args.out)
    res: dict[str, Any] = {}
    if set(wanted) != set(SECTIONS) and out_path.exists():
        res = json.loads(out_path.read_text())
    res["machine"] = _machine()
    res["note"] = ("shared 2-core machine: other engineers ran test suites at the same time (see the load "
                   "averages), so wall times are noisy; ratios are taken within one section's run from the best "
                   "of the repeats; CPU-time ratios (process time, all threads) are less sensitive to the load")
    steps = [("throughput", lambda: bench_throughput(repeats)), ("gradient", lambda: bench_gradient(repeats)),
             ("check_import", lambda: bench_check_and_import(repeats)),
             ("scaling", lambda: bench_scaling(repeats, args.quick)),
             ("grid", lambda: bench_grid(args.grid))]
    for name, fn in steps:
        if name not in wanted:
            continue
        t = time.perf_counter()
        res[name] = fn()
        print(f"[{name}: {time.perf_counter() - t:.1f} s]", file=sys.stderr, flush=True)
    res["machine"]["loadavg_end"] = list(os.getloadavg())
    res["compile_stats"] = compiled.STATS.to_dict()
    res.setdefault("sections_run_at", {}).update({k: time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime())
                                                  for k in wanted})
    out_path.write_text(json.dumps(res, indent=2) + "\n")
    print(table(res))
    print(f"wrote {args.out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
