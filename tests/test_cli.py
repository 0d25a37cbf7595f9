"""The installed console script, run as a user would."""

import functools
import json
import shutil

import pytest
from helpers import console

EXE = shutil.which("bvtheory")


#: The console script as a user runs it (``python -m bvtheory.cli`` where it is not installed).
run = functools.partial(console, "bvtheory")


def test_console_script_installed():
    assert EXE is not None, "pip install -e . must install the `bvtheory` console script"


@pytest.mark.slow
def test_simulate_json_and_figure(tmp_path):
    fig = tmp_path / "paths.png"
    r = run("simulate", "--json", "--t-final", "30", "--plot", str(fig))
    assert r.returncode == 0, r.stderr
    out = json.loads(r.stdout)
    assert len(out["final_poses"]) == 8
    # default F = 3.5 - s: the two-sensor vehicle rests where both sensors read 3.5, at
    # sqrt(r0^2 - delta^2/4) from the source with r0^2 = 4 (4/3.5 - 1)
    r0sq = 4 * (4 / 3.5 - 1)
    for dist in out["final_distance"]:
        assert dist == pytest.approx((r0sq - 0.01) ** 0.5, abs=1e-3)
    assert fig.exists() and fig.stat().st_size > 10_000
    assert str(fig) in r.stderr


@pytest.mark.slow
def test_simulate_default_figure_location(tmp_path):
    r = run("simulate", "--t-final", "5", cwd=tmp_path)
    assert r.returncode == 0, r.stderr
    assert (tmp_path / "bvtheory-out" / "trajectory.png").exists()


def test_derive_json():
    r = run("derive", "--json")
    assert r.returncode == 0, r.stderr
    out = json.loads(r.stdout)
    assert out["continuous"][0] == "F(S(x, y))*cos(theta)"
    assert out["speed_series"][1] == "0"


@pytest.mark.parametrize("args, what", [
    (["simulate", "--dt", "-1"], "dt"),
    (["simulate", "--stimulus", "__import__('os').system('true')"], "not allowed"),
    pytest.param(["simulate", "--connection", "missing.json"], "cannot read",
                 marks=pytest.mark.slow),  # one console run each
    pytest.param(["simulate", "--delta", "0"], "delta", marks=pytest.mark.slow),
])
def test_errors_are_one_line(args, what, tmp_path):
    r = run(*args, cwd=tmp_path)
    assert r.returncode == 2
    assert "Traceback" not in r.stderr
    assert what in r.stderr and len(r.stderr.strip().splitlines()) == 1


def test_help_has_example():
    for sub in ("simulate", "derive"):
        r = run(sub, "--help")
        assert r.returncode == 0 and "example:" in r.stdout
