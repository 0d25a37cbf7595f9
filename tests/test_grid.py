"""The experiment grid: trial files, summary purity, resume after SIGKILL, lock, loky vs Dask."""

import json
import os
import shutil
import signal
import subprocess
import sys
import time

import numpy as np
import pytest

from learn.config import LearnConfig
from learn.grid import (
    PAPER_TABLE,
    GridLockedError,
    grid_lock,
    load_trial,
    reproduce,
    summarize,
    table,
    trial_path,
)
from learn.trial import run_trial, trial_seeds

#: A configuration that learns nothing useful but runs every stage in ~0.3 s per trial.
TINY = LearnConfig(t_final=1.0, n_rollouts=2, iterations=3, basin_samples=0)
TINY_ARGS = ["--iterations", "3", "--n-rollouts", "2", "--t-final", "1", "--basin-samples", "0"]
EXE = shutil.which("bvlearn")


def bvlearn(*args):
    return [EXE] if EXE else [sys.executable, "-m", "learn.cli"]


def without_timing(summary):
    """The summary without what depends on the run (its timing and its provenance: the commands
    and the commits the trials ran on); the rest is a function of the trial files."""
    return {k: v for k, v in summary.items() if k not in ("timing", "provenance")}


def trial_files(out):
    return sorted(p.relative_to(out).as_posix() for p in out.rglob("trial-*.json"))


def test_seeds_depend_only_on_the_trial_name():
    a = trial_seeds(TINY, "inverse-distance", 3, 7)
    assert a.spawn_key == (1, 3, 7) and a.entropy == TINY.base_seed
    assert trial_seeds(TINY.replace(base_seed=5), "inverse-distance", 3, 7).entropy == 5
    with pytest.raises(ValueError, match="`stimulus`"):
        trial_seeds(TINY, "nope", 1, 0)
    with pytest.raises(ValueError, match="`trial`"):
        trial_seeds(TINY, "inverse-square", 1, -1)


def test_trial_json_layout_and_bit_for_bit_repeat():
    a = run_trial("inverse-square", 2, 1, TINY).to_dict()
    b = run_trial("inverse-square", 2, 1, TINY).to_dict()
    for key in ("connection", "vehicle", "seed", "returns", "check", "stimulus", "reward", "trial",
                "config_digest", "wall_seconds", "n_rollouts", "passed", "s0"):
        assert key in a
    assert a["connection"]["type"] == "rbf" and len(a["connection"]["weights"]) == TINY.n_kernels
    assert a["vehicle"] == {"delta": TINY.delta, "d": TINY.d}
    assert len(a["returns"]) == TINY.iterations
    assert a["seed"]["spawn_key"] == [0, 2, 1]
    json.dumps(a, allow_nan=False)
    assert a["connection"] == b["connection"] and a["returns"] == b["returns"] and a["check"] == b["check"]
    assert run_trial("inverse-square", 2, 2, TINY).to_dict()["connection"] != a["connection"]


def test_trial_records_time_per_part_outside_its_digest():
    """Each trial file says how long learning, the check (the proof inside it), the paper's
    criterion and the repair took; the digest, which must be equal run to run, ignores it."""
    from learn.digests import trial_digest
    from learn.grid import time_per_part, timing_text
    from learn.trial import TIMED_PARTS

    a = run_trial("inverse-square", 2, 1, TINY).to_dict()
    parts = a["timing"]["parts"]
    assert {"learning", "check", "paper_criterion"} <= set(parts) <= set(TIMED_PARTS)
    assert ("repair" in parts) == (a["repair"] is not None)
    for p in parts.values():
        assert p["wall"] >= 0 and (p["cpu"] is None or p["cpu"] >= 0)
    assert sum(p["wall"] for k, p in parts.items() if "proof" not in k) <= a["timing"]["wall"] == a["wall_seconds"]
    b = {**a, "timing": {"parts": {k: {"wall": 99.0, "cpu": 99.0} for k in parts}, "wall": 99.0}, "wall_seconds": 99}
    assert trial_digest(a) == trial_digest(b)
    summed = time_per_part([a, b])
    assert summed["parts"]["learning"] == {"wall": parts["learning"]["wall"] + 99.0,
                                           "cpu": parts["learning"]["cpu"] + 99.0, "trials": 2}
    assert [t["wall"] for t in summed["slowest"]] == [99.0, a["wall_seconds"]]
    text = timing_text({"trials_run": 2, "wall_seconds": 1.0, "n_jobs": 1, **summed})
    assert "where the time went" in text and "learning" in text and "inverse-square/reward-2/trial-1" in text


@pytest.mark.slow
def test_grid_layout_summary_and_table(tmp_path):
    res = reproduce(tmp_path, TINY, ["inverse-square"], [1, 4], 2, n_jobs=1, progress=False)
    assert trial_files(tmp_path) == [f"inverse-square/reward-{r}/trial-{k}.json" for r in (1, 4) for k in (0, 1)]
    summary = json.loads((tmp_path / "summary.json").read_text())
    assert summary == json.loads(json.dumps(res.summary))
    cells = summary["cells"]
    assert [(c["stimulus"], c["reward"]) for c in cells] == [("inverse-square", 1), ("inverse-square", 4)]
    for c in cells:
        assert {"stimulus", "reward", "trials", "successes", "s0", "paper_successes"} <= set(c)
        assert c["trials"] == 2 and len(c["s0"]) == 2 and 0 <= c["successes"] <= 2
        assert c["paper_successes"] == PAPER_TABLE[(c["stimulus"], c["reward"])]
    assert summary["config"] == TINY.to_dict() and set(summary["reasons"]) == set(TINY.to_dict())
    assert summary["timing"]["trials_run"] == 4
    assert (tmp_path / "figures" / "inverse-square-reward-4.png").stat().st_size > 10_000
    text = table(summary)
    assert "inverse-square (paper) | 9/10 | all shown reach the source |" in text
    # a second run reuses every trial and writes the same summary
    again = reproduce(tmp_path, TINY, ["inverse-square"], [1, 4], 2, n_jobs=1, progress=False, figures=False)
    assert again.trials_run == 0 and again.trials_reused == 4
    assert without_timing(again.summary) == without_timing(summary)


@pytest.mark.slow
def test_summary_is_a_pure_function_of_the_trial_files(tmp_path):
    reproduce(tmp_path, TINY, ["inverse-distance"], [3], 3, n_jobs=1, progress=False, figures=False)
    s1 = summarize(tmp_path, TINY, ["inverse-distance"], [3], 3)
    # a trial of another configuration, a corrupt file: neither counts, and both are redone
    other = tmp_path / "inverse-distance" / "reward-3" / "trial-1.json"
    data = json.loads(other.read_text())
    other.write_text(json.dumps({**data, "config_digest": "0" * 16}))
    (tmp_path / "inverse-distance" / "reward-3" / "trial-2.json").write_text("{not json")
    s2 = summarize(tmp_path, TINY, ["inverse-distance"], [3], 3)
    assert s2["cells"][0]["trials"] == 1 and not s2["complete"]
    res = reproduce(tmp_path, TINY, ["inverse-distance"], [3], 3, n_jobs=1, progress=False, figures=False)
    assert res.trials_run == 2
    assert without_timing(res.summary) == s1


@pytest.mark.slow
def test_same_weights_with_one_and_two_jobs(tmp_path):
    a = reproduce(tmp_path / "a", TINY, ["inverse-square"], [3], 3, n_jobs=1, progress=False, figures=False)
    b = reproduce(tmp_path / "b", TINY, ["inverse-square"], [3], 3, n_jobs=2, progress=False, figures=False)
    assert without_timing(a.summary) == without_timing(b.summary)
    for name in trial_files(tmp_path / "a"):
        da = json.loads((tmp_path / "a" / name).read_text())
        db = json.loads((tmp_path / "b" / name).read_text())
        assert da["connection"] == db["connection"] and da["returns"] == db["returns"]
        assert da["weights_history"] == db["weights_history"]


def test_a_second_run_on_the_same_folder_is_refused(tmp_path):
    with grid_lock(tmp_path):
        with pytest.raises(GridLockedError, match=r"another run \(pid \d+\) is writing to"):
            reproduce(tmp_path, TINY, ["inverse-square"], [1], 1, n_jobs=1, progress=False)
    # released: now it runs
    assert reproduce(tmp_path, TINY, ["inverse-square"], [1], 1, n_jobs=1, progress=False,
                     figures=False).trials_run == 1


@pytest.mark.slow
def test_two_concurrent_command_line_runs(tmp_path):
    out = tmp_path / "grid"
    first = subprocess.Popen([*bvlearn(), "reproduce", "--out", str(out), "--trials", "40",
                              "--stimulus", "inverse-square", "--jobs", "1", "--no-figures", *TINY_ARGS],
                             stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, start_new_session=True)
    try:
        deadline = time.monotonic() + 120
        while not any(out.rglob("trial-*.json")):
            assert first.poll() is None and time.monotonic() < deadline
            time.sleep(0.05)
        second = subprocess.run([*bvlearn(), "reproduce", "--out", str(out), "--trials", "1", *TINY_ARGS],
                                capture_output=True, text=True, timeout=120)
        assert second.returncode == 2
        lines = second.stderr.strip().splitlines()
        assert len(lines) == 1 and lines[0].startswith("bvlearn: error: another run (pid ")
        assert str(first.pid) in lines[0]
    finally:
        os.killpg(first.pid, signal.SIGKILL)
        first.wait()


@pytest.mark.slow
def test_resume_after_sigkill_gives_the_uninterrupted_summary(tmp_path):
    """Start the command line on a small grid, SIGKILL it (and its workers) as soon as the
    first trial file appears, restart: finished trials are kept untouched, the rest are run,
    and the summary equals that of an uninterrupted run."""
    args = ["--trials", "6", "--stimulus", "inverse-square", "--reward", "1", "--reward", "2",
            "--no-figures", *TINY_ARGS]
    killed = tmp_path / "killed"
    proc = subprocess.Popen([*bvlearn(), "reproduce", "--out", str(killed), "--jobs", "2", *args],
                            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, start_new_session=True)
    deadline = time.monotonic() + 180
    while not any(killed.rglob("trial-*.json")):
        assert proc.poll() is None, "the run ended before a trial file appeared"
        assert time.monotonic() < deadline
        time.sleep(0.02)
    os.killpg(proc.pid, signal.SIGKILL)
    proc.wait()
    done = {p: p.stat().st_mtime_ns for p in killed.rglob("trial-*.json")}
    assert 1 <= len(done) < 12, "the kill came too late to test a resume"
    assert not (killed / "summary.json").exists()
    for p in done:
        json.loads(p.read_text())                    # every file that exists is whole
    r = subprocess.run([*bvlearn(), "reproduce", "--out", str(killed), "--jobs", "2", *args],
                       capture_output=True, text=True, timeout=300)
    assert r.returncode == 0, r.stderr
    assert f"{12 - len(done)} trials run, {len(done)} reused" in r.stdout
    assert all(p.stat().st_mtime_ns == t for p, t in done.items())
    whole = tmp_path / "whole"
    r = subprocess.run([*bvlearn(), "reproduce", "--out", str(whole), "--jobs", "1", *args],
                       capture_output=True, text=True, timeout=300)
    assert r.returncode == 0, r.stderr
    a = json.loads((killed / "summary.json").read_text())
    b = json.loads((whole / "summary.json").read_text())
    assert without_timing(a) == without_timing(b)
    assert trial_files(killed) == trial_files(whole)
    for name in trial_files(whole):
        assert json.loads((killed / name).read_text())["connection"] == \
            json.loads((whole / name).read_text())["connection"]


@pytest.mark.slow
def test_dask_cluster_gives_the_joblib_summary(tmp_path):
    from dask.distributed import LocalCluster

    cells = (["inverse-square", "inverse-distance"], [1, 3], 2)
    a = reproduce(tmp_path / "joblib", TINY, *cells, n_jobs=2, progress=False, figures=False)
    with LocalCluster(n_workers=2, threads_per_worker=1, processes=True, dashboard_address=None) as cluster:
        b = reproduce(tmp_path / "dask", TINY, *cells, scheduler=cluster.scheduler_address,
                      progress=False, figures=False)
    assert b.trials_run == 8 and b.summary["timing"]["scheduler"] == cluster.scheduler_address
    assert without_timing(a.summary) == without_timing(b.summary)
    for name in trial_files(tmp_path / "joblib"):
        wa = json.loads((tmp_path / "joblib" / name).read_text())["connection"]["weights"]
        wb = json.loads((tmp_path / "dask" / name).read_text())["connection"]["weights"]
        assert np.array_equal(wa, wb)


def test_load_trial_rejects_other_cells(tmp_path):
    reproduce(tmp_path, TINY, ["inverse-square"], [1], 1, n_jobs=1, progress=False, figures=False)
    p = trial_path(tmp_path, "inverse-square", 1, 0)
    assert load_trial(p, TINY, "inverse-square", 1, 0) is not None
    assert load_trial(p, TINY, "inverse-square", 2, 0) is None
    assert load_trial(p, TINY.replace(iterations=4), "inverse-square", 1, 0) is None


def test_grid_validation(tmp_path):
    with pytest.raises(ValueError, match="`trials`"):
        reproduce(tmp_path, TINY, trials=0)
    with pytest.raises(ValueError, match="`n_jobs`"):
        reproduce(tmp_path, TINY, n_jobs=0)
    with pytest.raises(ValueError, match="`stimulus`"):
        reproduce(tmp_path, TINY, stimuli=["inverse-cube"])
    with pytest.raises(ValueError, match="`reward`"):
        reproduce(tmp_path, TINY, rewards=[9])
