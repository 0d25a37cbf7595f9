"""The installed ``bvlearn`` console script, run as a user would."""

import functools
import json
import shutil

import pytest
from helpers import console

EXE = shutil.which("bvlearn")
TINY = ["--iterations", "3", "--n-rollouts", "2", "--t-final", "1", "--basin-samples", "0"]


#: The console script as a user runs it (``python -m learn.cli`` where it is not installed).
run = functools.partial(console, "bvlearn")


def test_console_script_installed():
    assert EXE is not None, "pip install -e . must install the `bvlearn` console script"


@pytest.mark.parametrize("command, example", [
    ("train", "bvlearn train --stimulus inverse-square --reward 3 --seed 0"),
    pytest.param("reproduce", "bvlearn reproduce --out", marks=pytest.mark.slow),   # one console run each: seconds
    pytest.param("sensitivity", "bvlearn sensitivity --out", marks=pytest.mark.slow),
])
def test_help_shows_an_example(command, example):
    r = run(command, "--help")
    assert r.returncode == 0 and "example:" in r.stdout and example in r.stdout


@pytest.mark.slow
def test_train_writes_the_trial_and_its_figure(tmp_path):
    r = run("train", "--stimulus", "inverse-distance", "--reward", "4", "--seed", "2", "--out", str(tmp_path), *TINY)
    assert r.returncode == 0, r.stderr
    trial = tmp_path / "inverse-distance" / "reward-4" / "trial-2.json"
    fig = tmp_path / "figures" / "inverse-distance-reward-4.png"
    assert str(trial) in r.stderr and str(fig) in r.stderr
    data = json.loads(trial.read_text())
    assert data["seed"]["spawn_key"] == [1, 4, 2] and len(data["returns"]) == 3
    assert ("PASSED" if data["passed"] else "FAILED") in r.stdout
    assert fig.stat().st_size > 10_000
    # --json prints the same trial (same seed, same numbers)
    j = run("train", "--stimulus", "inverse-distance", "--reward", "4", "--seed", "2", "--out",
            str(tmp_path / "again"), "--json", *TINY)
    assert j.returncode == 0, j.stderr
    again = json.loads(j.stdout)
    assert again["connection"] == data["connection"] and again["check"] == data["check"]


@pytest.mark.slow
def test_train_repeats_the_grid_trial(tmp_path):
    run("reproduce", "--out", str(tmp_path / "grid"), "--trials", "2", "--stimulus", "inverse-square",
        "--reward", "2", "--jobs", "1", "--no-figures", *TINY)
    r = run("train", "--stimulus", "inverse-square", "--reward", "2", "--seed", "1", "--out",
            str(tmp_path / "one"), *TINY)
    assert r.returncode == 0, r.stderr
    rel = "inverse-square/reward-2/trial-1.json"
    a = json.loads((tmp_path / "grid" / rel).read_text())
    b = json.loads((tmp_path / "one" / rel).read_text())
    assert a["connection"] == b["connection"] and a["returns"] == b["returns"]


@pytest.mark.slow
def test_reproduce_prints_the_table_and_where_it_wrote(tmp_path):
    r = run("reproduce", "--out", str(tmp_path), "--trials", "1", "--stimulus", "inverse-square",
            "--reward", "1", "--reward", "3", "--jobs", "1", *TINY)
    assert r.returncode == 0, r.stderr
    assert "| inverse-square (paper) | 9/10 | 10/10 |" in r.stdout
    assert "2 trials run, 0 reused" in r.stdout
    assert f"wrote {tmp_path / 'summary.json'}" in r.stderr
    assert "trials" in r.stderr            # the progress bar
    summary = json.loads((tmp_path / "summary.json").read_text())
    assert [c["reward"] for c in summary["cells"]] == [1, 3]


@pytest.mark.parametrize("args, message", [
    (["train", "--iterations", "0"], "`--iterations` must be an integer >= 1, got 0"),   # the option's name
    pytest.param(["train", "--t-final", "1.01"], "`--t-final` (1.01) must be a whole multiple of `dt`",
                 marks=pytest.mark.slow),
    pytest.param(["reproduce", "--out", "x", "--trials", "0"], "`--trials` must be an integer >= 1, got 0",
                 marks=pytest.mark.slow),
    pytest.param(["reproduce", "--out", "x", "--jobs", "0"], "`--jobs` must be an integer >= 1, got 0",
                 marks=pytest.mark.slow),
])
def test_errors_are_one_line(tmp_path, args, message):
    r = run(*args, cwd=tmp_path)
    assert r.returncode == 2
    lines = r.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("bvlearn: error: ") and message in lines[0]


def test_unknown_choices_are_refused_by_the_parser():
    r = run("train", "--reward", "7")
    assert r.returncode == 2 and "invalid choice: 7" in r.stderr


@pytest.mark.slow
def test_sensitivity_writes_json_and_table(tmp_path):
    r = run("sensitivity", "--out", str(tmp_path), "--trials", "1", "--reward", "1", "--jobs", "1", *TINY)
    assert r.returncode == 0, r.stderr
    data = json.loads((tmp_path / "sensitivity.json").read_text())
    settings = [(v["setting"], v["value"]) for v in data["variants"]]
    assert settings[0] == (None, None) and len(settings) == 13
    assert ("n_kernels", 5) in settings and ("delta", 0.4) in settings
    assert "n_kernels = 10" in r.stdout and "base" in r.stdout
    assert (tmp_path / "t_final=10" / "summary.json").exists()
