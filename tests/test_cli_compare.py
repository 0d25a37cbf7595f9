"""bvlearn compare / noise-sweep and the --learner/--gradient/--family/--noise options, end to end (tiny)."""

import json

import numpy as np
import pytest

from learn.cli import main
from learn.noise_sweep import plot_sweep

TINY = ["--iterations", "2", "--n-rollouts", "2", "--t-final", "2", "--basin-samples", "0"]


@pytest.mark.slow
def test_train_options_reach_the_trial(tmp_path):
    out = tmp_path / "t"
    assert main(["train", "--stimulus", "inverse-square", "--reward", "3", "--seed", "0", "--out", str(out),
                 "--gradient", "exact", "--family", "monotone", "--noise", "0.05", *TINY]) == 0
    data = json.loads(next(out.rglob("*.json")).read_text())
    assert data["learner"] == "exact" and data["connection"]["type"] == "monotone"
    assert data["check"]["conditions"]["monotonicity"]["passed"]


def test_gradient_contradicting_learner_is_refused(tmp_path, capsys):
    code = main(["train", "--out", str(tmp_path), "--learner", "cma", "--gradient", "exact", *TINY])
    assert code == 2
    assert "--gradient exact" in capsys.readouterr().err


def test_compare_writes_json_and_table(tmp_path):
    out = tmp_path / "c"
    assert main(["compare", "--out", str(out), "--entry", "paper-fd", "--entry", "random", "--trials", "1",
                 "--stimulus", "inverse-square", "--reward", "3", "--jobs", "1", *TINY]) == 0
    data = json.loads((out / "compare.json").read_text())
    assert [r["name"] for r in data["rows"]] == ["paper-fd", "random"]
    assert data["rows"][0]["rollouts_per_trial"] == data["rows"][1]["rollouts_per_trial"] == 2 * 2 * 15
    md = (out / "compare.md").read_text()
    assert md.startswith("| learner | sq r3 |") and "| random |" in md


def test_noise_sweep_writes_json_and_figure(tmp_path):
    out = tmp_path / "n"
    assert main(["noise-sweep", "--out", str(out), "--entry", "random", "--sigma", "0", "--sigma", "0.2",
                 "--cell", "inverse-square:3", "--trials", "1", "--jobs", "1", *TINY]) == 0
    data = json.loads((out / "noise-sweep.json").read_text())
    assert data["sigmas"] == [0.0, 0.2] and len(data["trials"]) == 2
    s = data["summary"]["random"]
    assert len(s["success_rate"]) == 2 and all(np.isfinite(s["median_final_distance"]))
    assert (out / "noise-sweep.png").stat().st_size > 0
    plot_sweep(data)


def test_bad_cell_is_refused(tmp_path):
    with pytest.raises(SystemExit):
        main(["noise-sweep", "--out", str(tmp_path), "--cell", "inverse-square:9"])
