"""Trial files and the other connection formats as ``--connection`` of the ``bvtheory`` commands."""

import json
from pathlib import Path

import numpy as np
import pytest

import bvtheory as bv
from bvtheory.cli import main as bvtheory_main

LEARN = ["--trials", "1", "--stimulus", "inverse-square", "--stimulus", "inverse-distance", "--reward", "1",
         "--iterations", "3", "--n-rollouts", "4", "--t-final", "5", "--basin-samples", "20", "--jobs", "1",
         "--no-figures"]


@pytest.fixture(scope="module")
def trial_files(tmp_path_factory):
    """The trial files of two small ``bvlearn reproduce`` runs: RBF (fails (ii)/(iii)) and the
    Monotone family (passes (i)-(iii); the basin decides)."""
    from learn.cli import main as bvlearn_main

    out = tmp_path_factory.mktemp("reproduce")
    for family in ("rbf", "monotone"):
        assert bvlearn_main(["reproduce", "--out", str(out / family), *LEARN, "--family", family]) == 0
    files = sorted(out.glob("*/*/reward-*/trial-*.json"))
    assert len(files) == 4
    return files


@pytest.mark.slow
def test_every_trial_file_gets_its_stored_verdict(trial_files, capsys):
    verdicts = []
    for f in trial_files:
        stored = json.loads(f.read_text())
        code = bvtheory_main(["check", "--connection", str(f), "--json"])
        out = capsys.readouterr()
        got = json.loads(out.out)
        assert code == (0 if got["passed"] else 1)
        assert got["passed"] == stored["check"]["passed"]
        assert got["conditions"] == stored["check"]["conditions"]
        assert f"using the trial's stimulus = {stored['stimulus']}, delta = 0.2, d = 0.05" in out.err
        assert f"seed = {stored['seed']['check_seed']}" in out.err and str(f) in out.err
        verdicts.append(got["passed"])
    assert True in verdicts and False in verdicts          # both kinds of verdict are exercised


@pytest.mark.slow
def test_trial_file_in_simulate_and_attractor_and_overrides(trial_files, capsys, tmp_path):
    f = next(p for p in trial_files if "inverse-distance" in str(p) and "monotone" in str(p))
    stored = json.loads(f.read_text())
    assert bvtheory_main(["attractor", "--connection", str(f), "--json"]) == 0
    out = capsys.readouterr()
    got = json.loads(out.out)
    assert got["vehicle"]["stimulus"] == bv.inverse_distance().to_dict()
    assert got["vehicle"]["connection"] == stored["connection"]
    assert "using the trial's stimulus = inverse-distance" in out.err
    # an explicit option wins and is not reported as taken from the trial
    assert bvtheory_main(["simulate", "--connection", str(f), "--stimulus", "inverse-square", "--delta", "0.3",
                          "--t-final", "1", "--no-plot", "--json"]) == 0
    out = capsys.readouterr()
    got = json.loads(out.out)
    assert got["vehicle"]["stimulus"] == bv.inverse_square().to_dict() and got["vehicle"]["delta"] == 0.3
    assert "using the trial's d = 0.05 from" in out.err and "stimulus" not in out.err.split("from")[0]
    # the API: load_connection returns the trial's connection
    assert bv.load_connection(f).to_dict() == stored["connection"]


@pytest.mark.slow
def test_table_and_network_files_in_the_cli(tmp_path, capsys):
    s = np.linspace(0.0, 4.0, 33)
    np.savez(tmp_path / "F.npz", s=s, F=3.5 - s)
    assert bvtheory_main(["check", "--connection", str(tmp_path / "F.npz"), "--basin-samples", "0"]) == 0
    assert "PASSED" in capsys.readouterr().out
    bv.MLP([{"weights": [[-1.0]], "bias": [3.5], "activation": "identity"}]).save(tmp_path / "net.json")
    assert bvtheory_main(["check", "--connection", str(tmp_path / "net.json"), "--basin-samples", "0"]) == 0
    out = capsys.readouterr()
    assert "PASSED" in out.out and "using the trial" not in out.err
    (tmp_path / "G.csv").write_text("s,F\n1,2\n4,-1\n")      # does not cover s_lo = 0.296
    assert bvtheory_main(["check", "--connection", str(tmp_path / "G.csv"), "--basin-samples", "0"]) == 1
    assert "does not extrapolate" in capsys.readouterr().out


def test_unknown_file_is_one_line_exit_2(tmp_path, capsys):
    p = tmp_path / "F.npz"
    p.write_bytes(b"\x00\x01 not a connection")
    assert bvtheory_main(["check", "--connection", str(p)]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "none of the known formats" in err and str(p) in err
    assert bvtheory_main(["check", "--connection", str(Path(tmp_path) / "missing.csv")]) == 2
    assert "cannot read connection file" in capsys.readouterr().err
