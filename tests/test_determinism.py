"""Same seed, same numbers across processes.

Two fresh processes running the same `bvlearn train` trial, and the same trial run in this
process, must agree to the last bit in everything but wall-clock fields: the learned weights,
the return at every iteration and the whole check report. (Across joblib worker counts and a
2-worker Dask cluster: tests/test_grid.py.)
"""

import json
import subprocess

import pytest
from test_grid import TINY, bvlearn

from learn.trial import run_trial

ARGS = ["--stimulus", "inverse-distance", "--reward", "3", "--seed", "2", "--iterations", "3",
        "--n-rollouts", "2", "--t-final", "1", "--basin-samples", "8"]
#: Fields that measure the machine, not the computation.
CLOCK_FIELDS = {"wall_seconds", "seconds", "timing", "elapsed", "time_s"}


def _strip(obj):
    if isinstance(obj, dict):
        return {k: _strip(v) for k, v in obj.items() if k not in CLOCK_FIELDS}
    if isinstance(obj, list):
        return [_strip(v) for v in obj]
    return obj


def _train(out):
    r = subprocess.run([*bvlearn(), "train", *ARGS, "--out", str(out)], capture_output=True, text=True,
                       timeout=600)
    assert r.returncode in (0, 1), r.stderr          # 1 = the learned vehicle failed its check
    (path,) = out.rglob("trial-*.json")
    return json.loads(path.read_text())


@pytest.mark.slow
def test_two_processes_and_this_one_agree_bit_for_bit(tmp_path):
    a = _train(tmp_path / "a")
    b = _train(tmp_path / "b")
    assert _strip(a) == _strip(b)
    here = run_trial("inverse-distance", 3, 2, TINY.replace(basin_samples=8)).to_dict()
    assert here["connection"] == a["connection"]
    assert here["returns"] == a["returns"]
    assert _strip(here["check"]) == _strip(a["check"])
