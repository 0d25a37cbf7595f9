"""The README's measured block, rendered from the benchmark result files (never typed by hand).

Usage::

    python -m benchmarks.readme            # rewrite the blocks between the markers (README.md, docs/performance.md)
    python -m benchmarks.readme --check    # exit 1 if a block differs from the files

The block sits between ``<!-- measured:begin -->`` and ``<!-- measured:end -->``. Each line
names the file it comes from, and each file names the command that wrote it:

* ``benchmarks/fresh-clone.json``: ``python -m benchmarks.fresh_clone`` (install, the main job and
  the test loop from a fresh clone with an empty compilation cache);
* ``benchmarks/proof.json``: ``python -m benchmarks.proof`` (the prover against ``bv.basins``);
* ``benchmarks/checker.json``: ``python -m benchmarks.checker`` (the checker against the prover);
* ``benchmarks/policy_proof.json``: ``python -m benchmarks.policy_proof`` (a network policy's proof
  against the same proof for F = 3 - s);
* ``benchmarks/results.json``: ``python -m benchmarks.run`` (roll-outs against plain NumPy).

A file that is missing leaves its line out; the block says so.

``docs/performance.md`` holds a second block between the same markers, the roll-out benchmark in
more detail (:func:`render_performance`: throughput against plain NumPy on each backend, gradient
cost, ``bv.check`` and import times, scaling exponents, each with the date its section was run
and the load), ``docs/proofs.md`` a third, the prover against the sample in detail
(:func:`render_proof_cost`: the four vehicles' times, ratios, fractions and work, and what each
part of the method buys), and ``docs/controllers.md`` a fourth, a network policy's proof against
the connection's (:func:`render_policy_cost`); the same command rewrites them, and ``--check``
checks all four files.
"""

from __future__ import annotations

import argparse
import json
import sys
from collections.abc import Callable
from pathlib import Path

HERE = Path(__file__).resolve().parent
README = HERE.parent / "README.md"
PERFORMANCE = HERE.parent / "docs" / "performance.md"
PROOFS = HERE.parent / "docs" / "proofs.md"
CONTROLLERS = HERE.parent / "docs" / "controllers.md"
BEGIN, END = "<!-- measured:begin -->", "<!-- measured:end -->"


def _load(name: str) -> dict | None:
    path = HERE / name
    return json.loads(path.read_text()) if path.exists() else None


def _minutes(seconds: float) -> str:
    m, s = divmod(round(seconds), 60)
    return f"{m} min {s} s" if m else f"{s} s"


def _load_range(d: dict) -> str:
    a, b = d.get("load_start"), d.get("load_end")
    if not a or not b:
        return ""
    first = lambda v: v[0] if isinstance(v, list) else v  # noqa: E731
    return f"load {first(a):.1f}-{first(b):.1f}"


def _fresh(d: dict) -> list[str]:
    rows = []
    where = f"commit `{d['commit'][:7]}`, {d['date']}, {d['cpus']} cores, {_load_range(d)}"
    if "install" in d:
        rows.append(f"| `pip install -e \".[test]\"` in a fresh virtual environment | "
                    f"{_minutes(d['install']['wall_s'])}, {d['install'].get('venv_mb', '?')} MB | {where} |")
    if "reproduce" in d and d["reproduce"]["returncode"] == 0:
        r = d["reproduce"]
        rows.append(f"| `bvlearn reproduce --out results` (80 trials, empty compilation cache) | "
                    f"**{_minutes(r['wall_s'])} wall**, {_minutes(r['cpu_s'])} of CPU | {where} |")
    if "tests" in d and d["tests"]["returncode"] == 0:
        t = d["tests"]
        rows.append(f"| `python -m pytest` (every test but the slow ones) | {_minutes(t['wall_s'])} wall | {where} |")
    return rows


def _proof(d: dict) -> list[str]:
    rows = []
    for row in d.get("rows", []):
        p = row.get("prove_default")
        if not p:
            continue
        rows.append(f"| `bv.prove_basin` at its defaults, {row['vehicle']} | {p['ratio_to_basins']:.1f}x the time of "
                    f"`bv.basins(n=2000)`; reach {p['reach']:.4f}, leave {p['leave']:.4f}, unresolved "
                    f"{p['unresolved']:.4f} | `python -m benchmarks.proof`, {_load_range(d)} |")
    return rows


def _checker(d: dict) -> list[str]:
    c, p = d.get("checker", {}), d.get("prover", {})
    if not c or not p:
        return []
    return [f"| `verify-certificate --all` of the default certificate ({c.get('cells_checked', '?')} cells) | "
            f"{c['cpu_s']:.3g} s of CPU, {c['cpu_s'] / p['cpu_s']:.2f}x the prover's {p['cpu_s']:.3g} s; "
            f"verdict {c.get('verdict', '?')} | `python -m benchmarks.checker`, {_load_range(d)} |"]


def _modes(row: dict) -> list[tuple[str, dict]]:
    """A policy_proof row's (mode, result) pairs, in the file's order."""
    return [(k, v) for k, v in row.items() if k != "controller"]


def _policy(d: dict) -> list[str]:
    """The 2-64-64-2 tanh policies' proofs on the compiled engine against F = 3 - s's."""
    rows = []
    for row in d.get("rows", []):
        name = row["controller"]
        if not name.startswith("network 2-64-64-2") or "NumPy" in name:
            continue
        what = ("a 2-64-64-2 tanh policy whose output layer is 0 (the vehicle of F = 3 - s)" if "output layer 0" in name
                else "a 2-64-64-2 tanh policy")
        parts = [f"{r['ratio']:.1f}x ({mode}: {r['seconds']:.2g} s, {r['steps_ratio']:.2f}x the steps)"
                 for mode, r in _modes(row)]
        rows.append(f"| `bv.prove_basin` of {what} | {'; '.join(parts)} the time of the same proof for F = 3 - s "
                    f"| `python -m benchmarks.policy_proof`, load {d.get('load_1min', float('nan')):.1f} |")
    return rows


def _return_keys(ratio: dict) -> tuple[str, str]:
    """The keys of the learner's return on the SIMD kernels and on the CasADi path: files written
    while the CasADi path was the return's default name them ``return_simd`` and ``return``."""
    return ("return_simd", "return") if "return_simd" in ratio else ("return", "return_casadi")


def _rollout(d: dict) -> list[str]:
    t = d.get("throughput", {})
    r = t.get("ratio_vs_numpy_baseline", {})
    if "simulate" not in r:
        return []
    m = d.get("machine", {})
    load = _load_range({"load_start": m.get("loadavg_start"), "load_end": m.get("loadavg_end")})
    prob = t.get("problem", {})
    what = (f"{prob.get('poses', '?')} poses x {prob.get('steps', '?')} Euler steps, "
            f"{prob.get('kernels', '?')}-kernel RBF")
    ret = r.get(_return_keys(r)[0], float("nan"))
    rows = [f"| roll-out through `bv.simulate` ({what}) | {r['simulate']:.1f}x plain vectorised NumPy; "
            f"the learner's return {ret:.1f}x | `python -m benchmarks.run`, {load} |"]
    return rows


def render() -> str:
    """The block's text, markers included."""
    lines = [BEGIN, "<!-- generated by `python -m benchmarks.readme` from benchmarks/*.json: do not edit -->", "",
             "| what | measured | where |", "|---|---|---|"]
    missing = []
    for name, fn in (("fresh-clone.json", _fresh), ("proof.json", _proof), ("checker.json", _checker),
                     ("policy_proof.json", _policy), ("results.json", _rollout)):
        d = _load(name)
        if d is None:
            missing.append(name)
            continue
        lines += fn(d)
    if missing:
        lines += ["", f"(not measured yet: {', '.join(missing)})"]
    lines += ["", END]
    return "\n".join(lines)


def _date(d: dict, section: str) -> str:
    at = (d.get("sections_run_at") or {}).get(section, "")
    return at[:10] if at else "date not recorded"


def _performance_rows(d: dict) -> list[str]:
    m = d.get("machine", {})
    load = _load_range({"load_start": m.get("loadavg_start"), "load_end": m.get("loadavg_end")})
    rows = []
    t = d.get("throughput", {})
    ratio, cpu = t.get("ratio_vs_numpy_baseline", {}), t.get("cpu_ratio_vs_numpy_baseline", {})
    prob = t.get("problem", {})
    what = (f"{prob.get('poses', '?')} poses x {prob.get('steps', '?')} Euler steps, "
            f"{prob.get('kernels', '?')}-kernel RBF, {prob.get('threads', '?')} threads")
    simd_return, casadi_return = _return_keys(ratio)
    names = {"simulate": "`bv.simulate` (the default: SIMD kernels)",
             "simulate_casadi": "`bv.simulate` with `BVTHEORY_SIMD=0` (compiled CasADi chunks)",
             "simulate_casadi_1thread": "the CasADi chunks in one thread",
             simd_return: "the learner's return (the default: SIMD kernels)",
             casadi_return: "the learner's return with `BVTHEORY_SIMD=0`"}
    for key, name in names.items():
        if key in ratio:
            rows.append(f"| {name} | {ratio[key]:.2f}x the plain vectorised NumPy Euler "
                        f"(CPU time {cpu.get(key, float('nan')):.2f}x) | {_date(d, 'throughput')} |")
    diff = t.get("max_abs_pose_diff_vs_numpy_baseline", {}).get("simulate")
    if diff is not None:
        rows.append(f"| largest pose difference, `bv.simulate` against the NumPy Euler | {diff:.1e} | "
                    f"{_date(d, 'throughput')} |")
    for g in d.get("gradient", {}).get("rows", []):
        rows.append(f"| one gradient of the return, N = {g['n_kernels']} kernels, {g['n_poses']} poses: exact "
                    f"(reverse mode) / central differences ({g['fd_vectors']} returns) | "
                    f"{g['exact_over_rollout']:.1f}x / {g['fd_over_rollout']:.1f}x one roll-out | "
                    f"{_date(d, 'gradient')} |")
    ci = d.get("check_import", {})
    if "check" in ci:
        c = ci["check"]
        rows.append(f"| `bv.check` of the benchmark vehicle, no basin: repeat / first call after import | "
                    f"{c['times_s']['best']:.3f} s / {c['first_call_s']:.2f} s | {_date(d, 'check_import')} |")
    if "import_bvtheory_s" in ci:
        rows.append(f"| `import bvtheory` in a fresh interpreter | {ci['import_bvtheory_s']['best']:.2f} s | "
                    f"{_date(d, 'check_import')} |")
    sc = d.get("scaling", {})
    parts = []
    for key, unit in (("batch", "poses"), ("horizon", "steps"), ("kernels", "kernels")):
        s = sc.get(key)
        if s and "exponent" in s:
            lo, hi = s.get("fit_range", ("?", "?"))
            parts.append(f"{unit} {lo:g}-{hi:g}: {s['exponent']:.2f} (CPU {s.get('exponent_cpu', float('nan')):.2f})")
    if parts:
        rows.append(f"| cost against size, log-log exponent of the best time | {'; '.join(parts)} | "
                    f"{_date(d, 'scaling')} |")
    runs = sorted(set((d.get("sections_run_at") or {}).values()))
    last = f" (the run of {runs[-1][:10]}; the file keeps the load of its last run only)" if len(runs) > 1 else ""
    return [f"`benchmarks/results.json`, written by `python -m benchmarks.run` on {m.get('cpus', '?')} cores, "
            f"{load}{last}; the roll-outs: {what}.", "", "| what | measured | run on |", "|---|---|---|", *rows]


def _file_block(name: str, rows: Callable[[dict], list[str]]) -> str:
    """The block of the rows that ``rows`` renders from ``benchmarks/name``, markers included."""
    d = _load(name)
    body = rows(d) if d else [f"(not measured yet: {name})"]
    return "\n".join([BEGIN, f"<!-- generated by `python -m benchmarks.readme` from benchmarks/{name}: "
                      "do not edit -->", "", *body, "", END])


def render_performance() -> str:
    """docs/performance.md's block, markers included."""
    return _file_block("results.json", _performance_rows)


def _span(values: list[float], fmt: str) -> str:
    lo, hi = min(values), max(values)
    return format(lo, fmt) if format(lo, fmt) == format(hi, fmt) else f"{format(lo, fmt)}-{format(hi, fmt)}"


def _proof_cost_rows(d: dict) -> list[str]:
    rows = d.get("rows", [])
    m = d.get("load_start"), d.get("load_end")
    first = lambda v: v[0] if isinstance(v, list) else v  # noqa: E731
    out = [f"`benchmarks/proof.json`, written by `python -m benchmarks.proof --reps {d.get('reps', '?')}` on "
           f"{d.get('cpus', '?')} cores, {d.get('threads', '?')} threads, 1-minute load average "
           f"{first(m[0]):.1f} at the start and {first(m[1]):.1f} at the end. The ratio to the sample is the median "
           "of the per-repetition ratios (a change of load then hits both sides of a ratio alike); the CPU-time "
           "ratio is given beside it.", "",
           "| vehicle | `bv.basins(n=2000)` | `prove_basin` (defaults) | reach / leave / unresolved | "
           "`decide=0.9` | cells / steps |", "|---|---|---|---|---|---|"]
    for row in rows:
        b, p, q = row["basins"], row["prove_default"], row["prove_decide"]
        out.append(f"| {row['vehicle']} | {b['wall_s']:.3f} s | {p['wall_s']:.3f} s ({p['ratio_to_basins']:.1f}x; "
                   f"CPU {p['cpu_ratio_to_basins']:.1f}x) | {p['reach']:.4f} / {p['leave']:.4f} / "
                   f"{p['unresolved']:.4f} | {q['wall_s']:.3f} s ({q['ratio_to_basins']:.1f}x, {q['settled']}, "
                   f"unresolved {q['unresolved']:.4f}) | {p['pushed']} / {p['steps']} |")
    if not rows:
        return out
    p_all = [r["prove_default"] for r in rows]
    met = sum(p["ratio_to_basins"] <= 10 and p["unresolved"] <= 0.01 for p in p_all)
    out += ["", "(reach / leave / unresolved of the default proof; \"cells / steps\": cells pushed and interval "
            "Euler steps in all.) The ratio to the sampled estimate at the defaults: "
            + ", ".join(f"{p['ratio_to_basins']:.1f}x" for p in p_all)
            + f" ({met} of {len(p_all)} within 10x at most 1% unresolved); with `decide=0.9`: "
            + ", ".join(f"{r['prove_decide']['ratio_to_basins']:.1f}x" for r in rows)
            + f". Cells pushed per second: {_span([p['cells_per_s'] for p in p_all], '.1e')}; interval steps per "
            f"second: {_span([p['steps_per_s'] for p in p_all], '.1e')}, against "
            f"{_span([r['basins']['vehicle_steps_per_s'] for r in rows], '.1e')} plain float vehicle-steps per "
            "second of the sampled roll-out (SIMD, 2000 poses) in the same run."]
    names = list(rows[0].get("parts", {}))
    if names:
        out += ["", "What each part buys: the default proof with one part changed, one run each; the time ratio to "
                "the default's median and, where the part changes the work, the ratio of interval steps (which "
                "does not depend on the load).", "",
                "| part changed | " + " | ".join(r["vehicle"] for r in rows) + " |",
                "|---|" + "---|" * len(rows)]
        for name in names:
            cells = []
            for r in rows:
                part, base = r["parts"].get(name, {}), r["prove_default"]
                cell = f"{part['ratio_to_default']:.2f}x" if "ratio_to_default" in part else "?"
                if "steps" in part:
                    cell += f" ({part['steps'] / base['steps']:.2f} of the steps)"
                cells.append(cell)
            out.append(f"| {name} | " + " | ".join(cells) + " |")
    return out


def render_proof_cost() -> str:
    """docs/proofs.md's block, markers included."""
    return _file_block("proof.json", _proof_cost_rows)


def _table(intro: str, header: tuple[str, ...], rows: list[tuple]) -> list[str]:
    """A Markdown table after a blank line and its one-line introduction."""
    return ["", intro, "", "| " + " | ".join(header) + " |", "|" + "---|" * len(header),
            *("| " + " | ".join(str(c) for c in row) + " |" for row in rows)]


def _policy_cost_rows(d: dict) -> list[str]:
    names = {"connection F = 3 - s, NumPy engine": "the same on the NumPy engine",
             "network 2-64-64-2 tanh + (3 - s), NumPy engine": "the same on the NumPy engine"}
    out = [f"`benchmarks/policy_proof.json`, written by `python -m benchmarks.policy_proof` (1-minute load average "
           f"{d.get('load_1min', float('nan')):.1f} at the start, 2 cores):", "",
           "| controller | proof | engine | first | time | x connection | reach / leave / unresolved | cells "
           "| interval steps |",
           "|---|---|---|---|---|---|---|---|---|"]
    for row in d.get("rows", []):
        for mode, r in _modes(row):
            engine = "NumPy" if r.get("engine") == "numpy" else "C"
            ratio = r.get("ratio", float("nan"))
            out.append(f"| {names.get(row['controller'], row['controller'])} | {mode} | {engine} | "
                       f"{r['first_seconds']:.3g} s | {r['seconds']:.3g} s | {ratio:.3g} | {r['reach']:.4f} / "
                       f"{r['leave']:.4g} / {r['unresolved']:.4f} | {r['cells']} | {r['steps']:,} |")
    scales = d.get("output_scales", [])
    if scales:
        out += _table("The 2-64-64-2 policy with its output layer scaled (fixed grid, not timed; its circles about "
                      "the source are saddles of the reduced map):",
                      ("output scale", "circle radii", "reach / leave / unresolved", "cells", "interval steps"),
                      [(f"{r['output_scale']:g}", ", ".join(f"{x:.2f}" for x in r["circle_radii"]) or "none",
                        f"{r['reach']:.4f} / {r['leave']:.4g} / {r['unresolved']:.4f}", r["cells"], f"{r['steps']:,}")
                       for r in scales])
    checks = d.get("checker_sample", [])
    if checks:
        out += _table("The independent checker (`bv.verify_certificate(sample=...)`) on random cells of the "
                      "fixed-grid certificates:",
                      ("controller", "certificate cells", "cells checked", "time", "per cell", "verdict", "backend"),
                      [(r["controller"], r["cells"], r["sample"], f"{r['seconds']:.3g} s",
                        f"{r['seconds_per_cell']:.3g} s",
                        r["verdict"] + ("" if not r["failures"] else f", {r['failures']} failures"), r["backend"])
                       for r in checks])
    return out


def render_policy_cost() -> str:
    """docs/controllers.md's block, markers included."""
    return _file_block("policy_proof.json", _policy_cost_rows)


def replace_block(text: str, block: str) -> str:
    """``text`` with its measured block replaced by ``block``; ValueError without markers."""
    i, j = text.find(BEGIN), text.find(END)
    if i < 0 or j < i:
        raise ValueError(f"no {BEGIN} ... {END} block")
    return text[:i] + block + text[j + len(END):]


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--check", action="store_true", help="exit 1 if a file's block is stale")
    args = ap.parse_args(argv)
    stale = []
    for path, block in ((README, render()), (PERFORMANCE, render_performance()), (PROOFS, render_proof_cost()),
                        (CONTROLLERS, render_policy_cost())):
        text = path.read_text()
        try:
            new = replace_block(text, block)
        except ValueError as exc:
            print(f"benchmarks.readme: {path.name}: {exc}", file=sys.stderr)
            return 2
        if new == text:
            continue
        stale.append(path)
        if not args.check:
            path.write_text(new)
    names = ", ".join(str(p.relative_to(HERE.parent)) for p in stale)
    if args.check:
        if stale:
            print(f"the measured block of {names} is stale: run python -m benchmarks.readme", file=sys.stderr)
            return 1
        print("the measured blocks of README.md and docs/performance.md, proofs.md and controllers.md match "
              "benchmarks/*.json")
        return 0
    print(f"rewrote the measured block of {names}" if stale else "the measured blocks are already current")
    return 0


if __name__ == "__main__":
    sys.exit(main())
