"""Fault runs: `bvlearn reproduce` SIGKILLed at random moments, several times, then
restarted until it completes, gives the summary of an uninterrupted run with the same seeds.

The kill moments come from a seeded generator (so a failure can be replayed) and range from
"during start-up" to "mid-grid"; each kill takes the whole process group (parent and loky
workers), as the OOM killer or a pulled plug would. After every kill, every trial file on disk
must parse (atomic writes), and no summary may exist before the grid is complete.
"""

import json
import os
import signal
import subprocess
import time

import numpy as np
import pytest
from test_grid import TINY_ARGS, bvlearn, trial_files, without_timing

ARGS = ["--trials", "5", "--stimulus", "inverse-square", "--stimulus", "inverse-distance",
        "--reward", "1", "--reward", "3", "--no-figures", *TINY_ARGS]
N_TRIALS = 20
#: Kills before the run is let finish; the moments are uniform in [0, MAX_DELAY] s after start.
N_KILLS = 4
MAX_DELAY = 6.0


def _start(out):
    return subprocess.Popen([*bvlearn(), "reproduce", "--out", str(out), "--jobs", "2", *ARGS],
                            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, start_new_session=True)


@pytest.mark.slow
def test_repeated_sigkill_then_resume_gives_the_uninterrupted_summary(tmp_path):
    rng = np.random.default_rng(20261214)
    out = tmp_path / "killed"
    log = []
    for _ in range(N_KILLS):
        proc = _start(out)
        time.sleep(float(rng.uniform(0.0, MAX_DELAY)))
        if proc.poll() is not None:          # finished before the kill: nothing left to test
            break
        os.killpg(proc.pid, signal.SIGKILL)
        proc.wait()
        files = list(out.rglob("trial-*.json"))
        for p in files:
            json.loads(p.read_text())       # every file that exists is whole
        if len(files) < N_TRIALS:
            assert not (out / "summary.json").exists()
        log.append(len(files))
    assert log == sorted(log), f"finished trials were lost between kills: {log}"
    r = subprocess.run([*bvlearn(), "reproduce", "--out", str(out), "--jobs", "2", *ARGS],
                       capture_output=True, text=True, timeout=600)
    assert r.returncode == 0, r.stderr
    whole = tmp_path / "whole"
    r = subprocess.run([*bvlearn(), "reproduce", "--out", str(whole), "--jobs", "1", *ARGS],
                       capture_output=True, text=True, timeout=600)
    assert r.returncode == 0, r.stderr
    a = json.loads((out / "summary.json").read_text())
    b = json.loads((whole / "summary.json").read_text())
    assert without_timing(a) == without_timing(b)
    assert trial_files(out) == trial_files(whole)
    print(f"trial files on disk after each kill: {log}")
