"""What crosses the public boundary and must not come out wrong: wording by F's actual sign, an
overflowing enclosure that is "could not be proved" (never a counterexample), stored settings that
cannot switch a condition off, output paths checked before the work and certificates written
whole, plain numbers in messages, and the Gymnasium registration on import.

The refusals themselves (one line, the argument named) are in ``tests/test_reliability.py``'s
catalogue; these tests check what is *said* or *written* where the input is accepted.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from helpers import in_process

import bvtheory as bv
from bvtheory.cli import main as bvtheory_main
from bvtheory.intervals import prove_sign

S = bv.inverse_square()
ROOT = Path(__file__).resolve().parents[1]


def _trial(tmp: Path, settings: dict | None = None, **fields: object) -> Path:
    data: dict = {"connection": {"type": "linear", "s0": 3.5, "k": 1.0}, "stimulus": "inverse-square",
                  "vehicle": {"delta": 0.2, "d": 0.05},
                  "check": {"passed": True, "settings": {"region_half_width": 5.0, "basin_samples": 0, "seed": 1}}}
    if settings is not None:
        data["check"]["settings"] = settings
    data.update(fields)
    path = tmp / "trial-0.json"
    path.write_text(json.dumps(data))
    return path


# ---------------------------------------------------------------- F's sign, in words


def test_a_zero_connection_is_said_to_stand_still_not_to_drive_backwards():
    rep = bv.check(bv.Vehicle(S, bv.Connection.from_expr("0")), basin_samples=0)
    text = " ".join(rep.reasons) + " " + rep.attractor["reason"]
    assert "backwards" not in text, text
    assert "= 0 (interval evaluation)" in rep.conditions["positivity"]["reason"]
    assert "stands still" in rep.conditions["positivity"]["reason"]
    assert "(F = 0 there)" in rep.attractor["reason"] and "never moves" in rep.attractor["reason"]
    assert "flat" in rep.conditions["monotonicity"]["reason"]          # F' = 0: not "inhibition reversed"
    assert "reversed" not in rep.conditions["monotonicity"]["reason"]


def test_a_negative_connection_is_said_to_drive_backwards():
    rep = bv.check(bv.Vehicle(S, bv.Connection.from_expr("-1 - s")), basin_samples=0)
    assert "moves backwards" in rep.conditions["positivity"]["reason"]
    assert "(F < 0 there)" in rep.attractor["reason"]


# ---------------------------------------------------------------- no bound is no counterexample


def _overflowing_mlp() -> bv.MLP:
    """F = 1.3 for every s > 0 in floating point, but its interval propagation overflows."""
    return bv.MLP([{"weights": [[1e308], [1e308]], "bias": [0.0, 0.0], "activation": "tanh"},
                   {"weights": [[1e308, -1e308]], "bias": [1.3], "activation": "identity"}])


def test_an_overflowing_enclosure_is_could_not_be_proved_never_a_counterexample():
    F = _overflowing_mlp()
    with np.errstate(all="ignore"):
        assert np.all(F(np.linspace(0.3, 4.0, 5)) == 1.3)
    for derivative, sign in ((0, 1), (1, -1)):
        p = prove_sign(F, 0.3, 4.0, sign=sign, derivative=derivative)
        assert not p.proved and p.counterexample is None and "no finite bound" in p.reason, p.reason
    with np.errstate(all="ignore"):
        rep = bv.check(bv.Vehicle(S, F), basin_samples=0)
    for name in ("positivity", "monotonicity"):
        c = rep.conditions[name]
        assert not c["passed"] and c.get("counterexample") is None and "could not be proved" in c["reason"], c
        assert "moves backwards" not in c["reason"] and "[nan, nan]" not in c["reason"]


def test_a_backend_with_nan_bounds_gives_no_counterexample():
    class NanBounds(bv.Connection.from_expr("3.5 - s").__class__):   # the expr kind, bounds replaced
        def enclose(self, a, b, derivative):
            return float("nan"), float("nan"), None, None

    F = NanBounds("3.5 - s")
    p = prove_sign(F, 0.0, 3.0, sign=+1)
    assert not p.proved and p.counterexample is None


# ---------------------------------------------------------------- stored settings of a trial file


def test_a_stored_zero_basin_sample_is_honoured_only_when_asked_for_explicitly(tmp_path):
    trial = _trial(tmp_path)
    r = in_process(bvtheory_main, "check", "--connection", str(trial))
    assert r.returncode == 2 and "'basin_samples' is 0" in r.stderr and len(r.stderr.strip().splitlines()) == 1
    r = in_process(bvtheory_main, "check", "--connection", str(trial), "--basin-samples", "0", "--json")
    assert r.returncode == 0, r.stderr
    assert json.loads(r.stdout)["conditions"]["basin"]["skipped"]


def test_the_stored_model_is_reproduced(tmp_path):
    trial = _trial(tmp_path, {"basin_samples": 20, "seed": 3, "model": "continuous", "basin": "sample"})
    r = in_process(bvtheory_main, "check", "--connection", str(trial), "--json")
    out = json.loads(r.stdout)
    assert out["model"] == "continuous" and out["settings"]["seed"] == 3 and out["settings"]["basin"] == "sample"
    assert "model = continuous" in r.stderr


def test_a_trial_stimulus_without_a_maximum_does_not_blame_the_source_option(tmp_path):
    trial = _trial(tmp_path, {"basin_samples": 20}, stimulus="x + y")
    r = in_process(bvtheory_main, "check", "--connection", str(trial))
    assert r.returncode == 2 and "field 'stimulus'" in r.stderr and "no maximum" in r.stderr
    assert "--source" not in r.stderr.replace("give --stimulus", ""), r.stderr


def test_an_unbounded_stimulus_names_the_expression_not_the_source():
    with pytest.raises(ValueError, match="`expr` has no maximum"):
        bv.Stimulus.from_expr("x + y")


# ---------------------------------------------------------------- output paths and certificates


def test_output_paths_are_checked_before_the_work(tmp_path, monkeypatch):
    """A refused --certificate costs nothing: prove_basin is never called (and a pipe stays a pipe)."""
    import bvtheory.proofs as proofs

    def never(*a, **k):
        raise AssertionError("the proof ran before its output path was checked")

    monkeypatch.setattr(proofs, "prove_basin", never)
    pipe = tmp_path / "p.json"
    os.mkfifo(pipe)
    for target in (str(pipe), str(tmp_path), "", str(tmp_path / "x.npz"), str(tmp_path / "no" / "c.json")):
        r = in_process(bvtheory_main, "prove-basin", "--certificate", target)
        assert r.returncode == 2 and "--certificate" in r.stderr, (target, r.stderr)
    assert pipe.is_fifo() and not (tmp_path / "p.npz").exists() and not (tmp_path / "x.json").exists()


def test_the_certificate_help_says_where_the_arrays_go():
    from bvtheory.files import certificate_paths

    r = in_process(bvtheory_main, "prove-basin", "--help")
    assert "(c.json -> c.npz)" in " ".join(r.stdout.split())
    assert [p.name for p in certificate_paths("c.json")] == ["c.json", "c.npz"]


def test_a_certificate_is_written_whole_or_not_at_all(tmp_path, monkeypatch):
    """Arrays first, then the JSON, each atomically: a failing JSON write leaves the old certificate's
    JSON as it was and no temporary file; a good one verifies."""
    import bvtheory.files as files

    proof = bv.prove_basin(bv.Vehicle(S, bv.linear(s0=3.0)), resolution=8, refine=())
    path = proof.save(tmp_path / "c.json")
    old_json = path.read_text()
    real_replace = os.replace

    def fail_on_json(src, dst):
        if str(dst).endswith(".json"):
            raise OSError("disk full")
        return real_replace(src, dst)

    monkeypatch.setattr(files.os, "replace", fail_on_json)
    with pytest.raises(OSError):
        proof.save(tmp_path / "c.json")
    assert path.read_text() == old_json
    assert sorted(p.name for p in tmp_path.iterdir()) == ["c.json", "c.npz"]   # no temporary files left
    with pytest.raises(ValueError, match="ends in .npz"):
        proof.save(tmp_path / "same.npz")


def test_a_regular_file_or_a_new_name_is_accepted(tmp_path):
    from bvtheory.files import check_output_file

    (tmp_path / "old.png").write_bytes(b"x")
    assert check_output_file(tmp_path / "old.png", suffixes={".png"}).name == "old.png"
    assert check_output_file(tmp_path / "a" / "b.json", make_parents=True).name == "b.json"


# ---------------------------------------------------------------- plain numbers in messages


@pytest.mark.parametrize("call", [
    lambda: bv.inverse_square(g0=np.float64(-4.2)),
    lambda: bv.Vehicle(S, bv.linear(3.5), delta=np.float64(-0.2)),
    lambda: bv.Tabulated(np.array([1.0, 1.0]), [1.0, 2.0]),
    lambda: bv.basins(bv.Vehicle(S, bv.linear(3.5)), n=np.int64(0)),
    lambda: bv.check(bv.Vehicle(S, bv.linear(3.5)), region_half_width=np.float64(-1.0)),
    lambda: bv.simulate(bv.Vehicle(S, bv.linear(3.5)), [1.0, 0.0, 0.0], np.float64(-1.0)),
])
def test_messages_print_plain_numbers(call):
    with pytest.raises((ValueError, TypeError)) as info:
        call()
    assert "np." not in str(info.value) and "float64(" not in str(info.value), str(info.value)


# ---------------------------------------------------------------- Gymnasium 1.x registration


@pytest.mark.parametrize("code", ["import learn", "import learn.envs",
                                  "import gymnasium, learn; gymnasium.register_envs(learn)"])
def test_the_environment_is_registered_by_importing_the_package(code):
    pytest.importorskip("gymnasium")
    script = (f"{code}\nimport gymnasium\nenv = gymnasium.make('bvtheory/Vehicle3a-v0')\n"
              "print(env.reset(seed=0)[0].shape)")
    r = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True, timeout=300,
                       env={**os.environ, "PYTHONPATH": str(ROOT)})
    assert r.returncode == 0 and "(2,)" in r.stdout, r.stderr
