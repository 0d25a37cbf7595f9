"""What a new user meets: a fresh clone, a fresh virtual environment, an empty compilation cache.

Usage::

    python -m benchmarks.fresh_clone                 # install, the main job, the fast test loop
    python -m benchmarks.fresh_clone --skip-tests    # install and the main job only

1. ``git clone`` of this checkout's ``HEAD`` into a temporary folder (committed files only: what a
   reader of the repository gets);
2. ``python -m venv`` there and ``pip install -e ".[test]"`` (pip's own download cache is left as
   it is: the time is that of a machine that has fetched the wheels once; the size is the
   environment's on disk);
3. ``bvlearn reproduce --out results`` with ``BVTHEORY_CACHE`` pointing at an empty folder, so
   every kernel and interval program is compiled as on a new machine; its wall time, the CPU time
   of it and its workers, and the lines it prints (its tables and where the time went);
4. ``python -m pytest -q`` (the README's test command: every test but the slow ones), timed.

The load average before and after is recorded: the machine may be shared, and a wall time under
load is longer than on a quiet machine. Writes ``benchmarks/fresh-clone.json``, which the README's
measured block quotes (``python -m benchmarks.readme``).
"""

from __future__ import annotations

import argparse
import datetime
import json
import os
import platform
import resource
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
OUT = Path(__file__).with_name("fresh-clone.json")


def _children_cpu() -> float:
    r = resource.getrusage(resource.RUSAGE_CHILDREN)
    return r.ru_utime + r.ru_stime


def _run(cmd: list[str], cwd: Path, env: dict[str, str], log: Path) -> dict:
    """Run ``cmd`` to completion; its wall and CPU seconds (children summed), exit code, output."""
    cpu0, t0 = _children_cpu(), time.perf_counter()
    with open(log, "w") as fh:
        proc = subprocess.run(cmd, cwd=cwd, env=env, stdout=fh, stderr=subprocess.STDOUT)
    wall, cpu = time.perf_counter() - t0, _children_cpu() - cpu0
    text = log.read_text(errors="replace")
    return {"command": " ".join(cmd), "returncode": proc.returncode, "wall_s": round(wall, 1),
            "cpu_s": round(cpu, 1), "output_tail": text.splitlines()[-40:]}


def _du(path: Path) -> int:
    return sum(p.stat().st_size for p in path.rglob("*") if p.is_file() and not p.is_symlink())


def main(argv: list[str] | None = None) -> dict:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--skip-tests", action="store_true", help="do not run the test loop")
    ap.add_argument("--keep", action="store_true", help="keep the temporary folder (its path is printed)")
    ap.add_argument("--out", type=Path, default=OUT, help=f"result file (default {OUT.name})")
    args = ap.parse_args(argv)

    commit = subprocess.run(["git", "rev-parse", "HEAD"], cwd=ROOT, capture_output=True, text=True,
                            check=True).stdout.strip()
    dirty = subprocess.run(["git", "status", "--porcelain", "--untracked-files=no"], cwd=ROOT,
                           capture_output=True, text=True, check=True).stdout.strip()
    tmp = Path(tempfile.mkdtemp(prefix="bvtheory-fresh-"))
    repo, venv, cache = tmp / "bvtheory", tmp / "venv", tmp / "cache"
    cache.mkdir()
    out: dict = {"commit": commit, "uncommitted_changes_ignored": bool(dirty),
                 "date": datetime.datetime.now(datetime.timezone.utc).strftime("%Y-%m-%d"),
                 "machine": platform.platform(), "cpus": len(os.sched_getaffinity(0)),
                 "python": platform.python_version(), "load_start": list(os.getloadavg())}
    try:
        subprocess.run(["git", "clone", "-q", str(ROOT), str(repo)], check=True)
        subprocess.run([sys.executable, "-m", "venv", str(venv)], check=True)
        env = {k: v for k, v in os.environ.items() if k not in ("PYTHONPATH", "VIRTUAL_ENV")}
        env.update(PATH=f"{venv / 'bin'}{os.pathsep}{env.get('PATH', '')}", VIRTUAL_ENV=str(venv),
                   BVTHEORY_CACHE=str(cache), MPLBACKEND="Agg")
        py = str(venv / "bin" / "python")
        steps = {"install": [py, "-m", "pip", "install", "--quiet", "-e", ".[test]"],
                 "reproduce": [str(venv / "bin" / "bvlearn"), "reproduce", "--out", str(tmp / "results")]}
        if not args.skip_tests:
            steps["tests"] = [py, "-m", "pytest", "-q", "-p", "no:cacheprovider"]
        for name, cmd in steps.items():
            print(f"{name}: {' '.join(cmd)}", flush=True)
            out[name] = _run(cmd, repo, env, tmp / f"{name}.log")
            print(f"  exit {out[name]['returncode']}, {out[name]['wall_s']} s wall, "
                  f"{out[name]['cpu_s']} s CPU", flush=True)
            if name == "install":
                out[name]["venv_mb"] = round(_du(venv) / 2**20)
            if out[name]["returncode"] != 0:
                print("\n".join(out[name]["output_tail"]), file=sys.stderr)
                break
        out["load_end"] = list(os.getloadavg())
    finally:
        if args.keep:
            print(f"kept {tmp}")
        else:
            shutil.rmtree(tmp, ignore_errors=True)
    args.out.write_text(json.dumps(out, indent=2) + "\n")
    print(f"wrote {args.out}")
    return out


if __name__ == "__main__":
    main()
