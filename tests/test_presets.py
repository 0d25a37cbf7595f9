"""Named configurations (learn.config.PRESETS), the unit-gradient step rule, and the trial's two verdicts."""

import dataclasses
import json

import numpy as np
import pytest

import bvtheory as bv
from learn.config import PRESETS, REASONS, LearnConfig, preset, preset_reasons
from learn.hill_climb import fd_gradient, learn_fd, unit_step
from learn.problem import LearnProblem


def test_unit_gradient_preset_is_the_independent_reimplementation():
    cfg = preset("unit-gradient")
    assert (cfg.delta, cfg.d, cfg.n_kernels, cfg.width, cfg.t_final, cfg.n_rollouts) == (1.0, 1.0, 10, None, 20.0, 64)
    assert (cfg.perturbation, cfg.step_rule, cfg.a0, cfg.iterations) == (0.05, "unit", 2.0, 100)
    assert (cfg.init_low, cfg.init_high, cfg.epsilon, cfg.dt) == (0.0, 0.1, 0.1, 0.05)
    assert cfg.step_cap >= cfg.a0            # the cap never binds: steps are a0/k <= a0
    # width None = the spacing of 10 centres on [0, 4]
    assert bv.RBF(np.zeros(10), s_max=4.0).width == pytest.approx(4.0 / 9)


def test_presets_record_a_reason_for_every_setting_that_differs():
    default = LearnConfig()
    assert preset("default") == default
    for name, (cfg, reasons) in PRESETS.items():
        differ = {f.name for f in dataclasses.fields(cfg) if getattr(cfg, f.name) != getattr(default, f.name)}
        assert differ <= set(reasons), name
        assert set(preset_reasons(name)) == set(REASONS)
    with pytest.raises(ValueError, match="`preset`"):
        preset("nope")


def test_digests_keep_old_folders_and_separate_the_presets():
    # the default configuration's digest is the one of the grid run before the presets (the new
    # fields are left out of to_dict while at their defaults), so old folders are still found
    assert LearnConfig().digest == "33a97ca0d7bf268c"
    assert "step_rule" not in LearnConfig().to_dict()
    ug = preset("unit-gradient")
    assert ug.digest != LearnConfig().digest
    assert LearnConfig.from_dict(json.loads(json.dumps(ug.to_dict()))) == ug
    assert LearnConfig.from_dict(LearnConfig().to_dict()) == LearnConfig()


def test_step_rule_validation():
    with pytest.raises(ValueError, match="`step_rule`"):
        LearnConfig(step_rule="adam")
    with pytest.raises(ValueError, match="`a0`"):
        LearnConfig(step_rule="unit")
    with pytest.raises(ValueError, match="`a0`"):
        LearnConfig(a0=1.0)


def test_unit_step_known_answers():
    np.testing.assert_allclose(unit_step(2.0, 1, np.array([0.0, -5.0])), [0.0, -2.0])
    np.testing.assert_allclose(unit_step(2.0, 4, np.array([3.0, 4.0])), [0.3, 0.4])
    assert not unit_step(2.0, 3, np.zeros(3)).any()


def test_unit_rule_steps_have_length_a0_over_k_along_the_gradient():
    """Every step of learn_fd with step_rule='unit' has length a0/k and the direction of the FD
    gradient at that iteration (recomputed on the same poses from an independent copy of the
    generator), whatever the reward's scale."""
    cfg = LearnConfig(t_final=2.0, n_rollouts=3, iterations=5, step_rule="unit", a0=0.7, max_step=1.0)
    prob = LearnProblem(bv.Vehicle(bv.inverse_square(), bv.RBF(np.linspace(1.5, 0.5, 5), s_max=4.0)), 3)
    res = learn_fd(prob, cfg, np.random.default_rng(3))
    steps = np.diff(res.history, axis=0)
    np.testing.assert_allclose(np.linalg.norm(steps, axis=1), 0.7 / np.arange(1, 6), rtol=1e-12)
    rng = np.random.default_rng(3)
    for k, w in enumerate(res.history[:-1], start=1):
        _, g = fd_gradient(prob, cfg, w, prob.sample_poses(cfg, rng))
        np.testing.assert_allclose(steps[k - 1], 0.7 / k * g / np.linalg.norm(g), rtol=1e-9, atol=1e-15)
    assert res.a0 == 0.7


def test_cli_preset_with_overrides():
    from learn.cli import build_parser, config_from_args

    p = build_parser()
    args = p.parse_args(["reproduce", "--out", "x", "--preset", "unit-gradient"])
    assert config_from_args(args) == preset("unit-gradient")
    args = p.parse_args(["reproduce", "--out", "x", "--preset", "unit-gradient", "--iterations", "7"])
    assert config_from_args(args) == preset("unit-gradient").replace(iterations=7)
    args = p.parse_args(["reproduce", "--out", "x"])
    assert config_from_args(args) == LearnConfig()


@pytest.mark.slow
def test_trial_file_carries_both_verdicts_and_the_repair(tmp_path):
    from learn.grid import reproduce, verdict_table

    cfg = LearnConfig(t_final=2.0, n_rollouts=2, iterations=2, basin_samples=0)
    res = reproduce(tmp_path, cfg, ["inverse-square"], [1], 2, n_jobs=1, progress=False, figures=False)
    for k in range(2):
        d = json.loads((tmp_path / "inverse-square" / "reward-1" / f"trial-{k}.json").read_text())
        assert d["format"] == 2
        assert set(d["verdicts"]) == {"paper_criterion", "check", "repaired"}
        assert d["verdicts"]["check"] is d["passed"]
        assert d["verdicts"]["paper_criterion"] is d["paper_criterion"]["passed"]
        assert set(d["paper_criterion"]["conditions"]) == {"positive_where_met", "zero_crossing", "arrival"}
        assert 0 <= d["long_horizon"]["near_at_tf_and_long"] <= d["long_horizon"]["near_at_tf"] <= 1
        assert set(d["check_detail"]["passed"]) == {"positivity", "zero_crossing", "monotonicity", "basin"}
        if d["passed"]:
            assert d["repair"] is None
        else:
            # the repair always passes (i)-(iii); basin_samples = 0, so that is the whole check
            assert d["repair"]["passed"] and d["verdicts"]["repaired"]
            assert d["repair"]["max_distance"] >= d["repair"]["rms_distance"] >= 0
        if d["check_detail"]["passed"]["monotonicity"] is False:
            assert d["check_detail"]["rising"]["intervals"]
    cell = res.summary["cells"][0]
    assert cell["paper_criterion_successes"] == sum(cell["paper_criterion"])
    assert cell["repaired_successes"] == 2
    text = verdict_table({"tiny": res.summary})
    assert "| tiny | inverse-square | 1 | 9/10 |" in text and "| tiny | all | all |" in text
    from learn.verdicts import failure_table, pick_disagreement

    rows = failure_table({"tiny": res.summary}).splitlines()
    assert len(rows) == 3 and rows[2].startswith("| tiny | inverse-square | 1 | ")
    picked = pick_disagreement(tmp_path, res.summary, cfg)
    assert picked is None or (picked["verdicts"]["paper_criterion"] and not picked["passed"])
