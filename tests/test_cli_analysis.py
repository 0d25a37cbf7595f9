"""The analysis commands (attractor, check) through the installed console script."""

import functools
import json
import math
import shutil

import pytest
from helpers import console

EXE = shutil.which("bvtheory")


#: The console script as a user runs it (``python -m bvtheory.cli`` where it is not installed).
run = functools.partial(console, "bvtheory")


def test_attractor_json_known_radius():
    r = run("attractor", "--json", "--connection", "3.5 - s")
    assert r.returncode == 0, r.stderr
    att = json.loads(r.stdout)["attractor"]
    # two-sensor chord midpoints: sqrt(r0^2 - delta^2/4), r0^2 = 4 (4/3.5 - 1)
    assert att["kind"] == "curve" and att["s0"] == 3.5
    assert att["radius"] == pytest.approx(math.sqrt(4 * (4 / 3.5 - 1) - 0.01), rel=1e-12)


@pytest.mark.slow
def test_attractor_readable_and_plot(tmp_path):
    fig = tmp_path / "att.png"
    r = run("attractor", "--connection", "3 - s", "--model", "continuous", "--plot", str(fig))
    assert r.returncode == 0, r.stderr
    assert "attractor (continuous model): curve" in r.stdout and "radius = " in r.stdout
    assert fig.exists() and fig.stat().st_size > 10_000 and str(fig) in r.stderr


@pytest.mark.slow
def test_check_pass_json_and_figure(tmp_path):
    fig = tmp_path / "check.png"
    r = run("check", "--json", "--d", "0.02", "--basin-samples", "40", "--plot", str(fig))
    assert r.returncode == 0, r.stderr
    out = json.loads(r.stdout)
    assert out["passed"] is True and out["basin_fraction"] == 1.0
    assert set(out["conditions"]) == {"positivity", "zero_crossing", "monotonicity", "basin"}
    assert fig.exists() and str(fig) in r.stderr


def test_check_fail_is_exit_1_with_reasons(tmp_path):
    r = run("check", "--connection", "s - 3", "--basin-samples", "0")
    assert r.returncode == 1, r.stderr
    assert r.stdout.startswith("bv.check: FAILED") and "F' < 0 fails" in r.stdout


@pytest.mark.slow
def test_check_connection_file(tmp_path):
    import bvtheory as bv

    path = tmp_path / "F.json"
    bv.RBF([3.0, 2.0, 1.0, 0.0, -1.0], s_max=4.0).save(path)
    r = run("check", "--json", "--connection", str(path), "--basin-samples", "0")
    assert r.returncode in (0, 1), r.stderr
    out = json.loads(r.stdout)
    assert out["vehicle"]["connection"]["type"] == "rbf" and out["s0"] is not None


@pytest.mark.parametrize("args, what", [
    (["check", "--region", "-1"], "--region"),
    pytest.param(["check", "--basin-samples", "-3"], "--basin-samples",
                 marks=pytest.mark.slow),  # one console run each: seconds
    pytest.param(["attractor", "--connection", "missing.json"], "cannot read", marks=pytest.mark.slow),
    pytest.param(["check", "--delta", "0"], "delta", marks=pytest.mark.slow),
])
def test_errors_are_one_line(args, what, tmp_path):
    r = run(*args, cwd=tmp_path)
    assert r.returncode == 2
    assert "Traceback" not in r.stderr
    assert what in r.stderr and len(r.stderr.strip().splitlines()) == 1


def test_help_has_example():
    for sub in ("attractor", "check"):
        r = run(sub, "--help")
        assert r.returncode == 0 and "example:" in r.stdout and f"bvtheory {sub}" in r.stdout
