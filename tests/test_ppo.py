"""PPO as a learner: the MLP export (no PyTorch needed) and, with the [rl] extra, a tiny training run.

Known answers for the export: a network written by hand, evaluated by hand; the clip layers
against numpy.clip; the loaded connection (bv.load_connection) against the JSON's own NumPy
evaluation. With the extra: the exported F equals the policy's deterministic action (clipped),
the budget in vehicle-steps equals the paper learner's, a trial file records it like any other.
"""

import json
import math

import numpy as np
import pytest

from learn.ppo import clip_output, flat_params, mlp_dict, mlp_numpy, rl_available, write_mlp

#: A hand-written F(s) = 3 - 2 tanh(0.5 s - 1) ... - 1: decreasing, F(0) = 3 + 2 tanh(1) - 1.
HAND = [([[0.5], [1.0]], [-1.0, 0.0], "tanh"), ([[-2.0, 0.0]], [2.0], "identity")]


def test_mlp_dict_layout_and_values():
    d = mlp_dict(HAND)
    assert d["type"] == "mlp" and len(d["layers"]) == 2
    assert d["layers"][0] == {"weights": [[0.5], [1.0]], "bias": [-1.0, 0.0], "activation": "tanh"}
    F = mlp_numpy(d)
    s = np.array([0.0, 1.0, 4.0])
    np.testing.assert_allclose(F(s), 2.0 - 2.0 * np.tanh(0.5 * s - 1.0), rtol=1e-15)
    assert flat_params(d).tolist() == [0.5, 1.0, -1.0, 0.0, -2.0, 0.0, 2.0]
    assert json.loads(json.dumps(d)) == d


@pytest.mark.parametrize("layers, text", [
    ([], "at least one layer"),
    ([([[1.0, 1.0]], [0.0], "tanh")], "1 input to 1 output"),
    ([([[1.0], [1.0]], [0.0, 0.0], "tanh")], "1 input to 1 output"),
    ([([[1.0]], [0.0], "tanh"), ([[1.0, 1.0]], [0.0], "identity")], "layer 1 takes 2 inputs"),
    ([([[1.0]], [0.0, 1.0], "tanh")], r"`bias` \(out,\)"),
    ([([[1.0]], [0.0], "elu")], "`activation` must be one of"),
    ([([[math.nan]], [0.0], "tanh")], "finite"),
])
def test_mlp_dict_rejects_bad_layers(layers, text):
    with pytest.raises(ValueError, match=text):
        mlp_dict(layers)


def test_clip_layers_are_an_exact_clip():
    d = mlp_dict([([[3.0]], [-1.0], "identity")])            # y = 3 s - 1
    clipped = {"type": "mlp", "layers": clip_output(d["layers"], 2.0)}
    assert [layer["activation"] for layer in clipped["layers"]] == ["relu", "identity"]
    s = np.linspace(-3.0, 3.0, 61)
    np.testing.assert_allclose(mlp_numpy(clipped)(s), np.clip(3.0 * s - 1.0, -2.0, 2.0), rtol=0, atol=1e-15)
    with pytest.raises(ValueError, match="identity"):
        clip_output(mlp_dict([([[1.0]], [0.0], "tanh")])["layers"], 1.0)


def test_write_mlp_and_load_connection(tmp_path):
    """The file loads with bv.load_connection as the same function (needs bv.MLP)."""
    bv = pytest.importorskip("bvtheory")
    if not hasattr(bv, "MLP"):
        pytest.skip("bv.MLP is not on this branch")
    path = write_mlp(tmp_path / "F.json", HAND)
    F = bv.load_connection(path)
    assert isinstance(F, bv.MLP)
    s = np.linspace(0.0, 4.0, 41)
    np.testing.assert_allclose(np.asarray(F(s), float), mlp_numpy(mlp_dict(HAND))(s), rtol=1e-14, atol=1e-14)


# ------------------------------------------------------------------------ with the [rl] extra

rl = pytest.mark.skipif(not rl_available(), reason="needs the [rl] extra (stable-baselines3, torch)")


def _tiny_cfg():
    from learn.config import LearnConfig

    # budget: 2 iterations x 2 roll-outs x (2 x 3 + 1) = 28 roll-outs of 20 steps = 560 vehicle-steps
    return LearnConfig(t_final=1.0, n_rollouts=2, iterations=2, n_kernels=3, basin_samples=0)


def _problem(cfg):
    import bvtheory as bv
    from learn.problem import LearnProblem

    return LearnProblem(bv.Vehicle(bv.inverse_square(), bv.RBF(np.full(cfg.n_kernels, 0.5), s_max=4.0)), reward=3)


TINY = {"n_vehicles": 7, "batch_size": 70, "n_epochs": 2, "policy_layers": (4,), "value_layers": (8,)}


@rl
def test_exported_f_is_the_policys_deterministic_action():
    """policy_layers(model) evaluated by NumPy = SB3's predict(deterministic=True) (mean, clipped)."""
    import torch
    from stable_baselines3 import PPO

    from learn.gym_env import SharedConnectionVecEnv
    from learn.ppo import policy_layers, sb3_vec_env

    env = sb3_vec_env(SharedConnectionVecEnv(2, max_steps=5, max_speed=0.3))
    model = PPO("MlpPolicy", env, n_steps=5, batch_size=20, seed=1, device="cpu",
                policy_kwargs={"net_arch": {"pi": [5, 3], "vf": [4]}, "activation_fn": torch.nn.Tanh})
    with torch.no_grad():                          # move the mean so that the clip at 0.3 matters
        model.policy.action_net.bias += 0.3
    data = policy_layers(model)
    assert [layer["activation"] for layer in data["layers"]] == ["tanh", "tanh", "relu", "identity"]
    s = np.linspace(0.0, 4.0, 81)
    expected, _ = model.predict(s[:, None], deterministic=True)
    F = mlp_numpy(data)(s)
    np.testing.assert_allclose(F, expected.ravel(), rtol=0, atol=2e-7)     # float32 network
    assert np.any(np.isclose(F, 0.3, rtol=0, atol=1e-12)) and np.any(F < 0.3 - 1e-3)   # both sides of the clip


@rl
def test_ppo_budget_same_seed_same_run():
    from learn.ppo import learn_ppo, ppo_budget
    from learn.problem import rollout_budget

    cfg = _tiny_cfg()
    prob = _problem(cfg)
    assert ppo_budget(prob, cfg) == rollout_budget(prob, cfg) * cfg.n_steps == 28 * 20
    res = learn_ppo(prob, cfg, np.random.default_rng(0), settings=TINY)
    assert res.learner == "ppo" and res.extra["vehicle_steps"] == 4 * 7 * 20 <= 560
    assert res.n_rollouts == 28 and res.returns.shape == (4,)
    data = res.extra["mlp"]
    assert [np.shape(layer["weights"]) for layer in data["layers"]] == [(4, 1), (2, 4), (1, 2)]
    assert np.all(np.abs(mlp_numpy(data)(np.linspace(0.0, 4.0, 9))) <= 4.0)
    res2 = learn_ppo(prob, cfg, np.random.default_rng(0), settings=TINY)
    assert np.array_equal(res.weights, res2.weights) and np.array_equal(res.returns, res2.returns)


@rl
@pytest.mark.slow
def test_bvlearn_train_ppo_writes_the_mlp_and_its_verdict(tmp_path):
    """`bvlearn train --learner ppo`: the trial file records the MLP and the check; the MLP file,
    loaded by bv.load_connection and checked by bv.check, gives the same verdict."""
    import bvtheory as bv
    from learn.cli import main

    out = tmp_path / "run"
    assert main(["train", "--learner", "ppo", "--stimulus", "inverse-square", "--reward", "3", "--iterations", "2",
                 "--n-rollouts", "2", "--t-final", "1", "--n-kernels", "3", "--basin-samples", "0",
                 "--out", str(out)]) == 0
    trial = json.loads((out / "inverse-square" / "reward-3" / "trial-0.json").read_text())
    assert trial["learner"] == "ppo" and trial["n_rollouts"] == 28
    assert trial["connection"]["type"] == "mlp" and trial["initial_connection"]["type"] == "mlp"
    mlp_file = out / "inverse-square" / "reward-3" / "trial-0.mlp.json"
    assert json.loads(mlp_file.read_text()) == trial["connection"]
    F = bv.load_connection(mlp_file)
    rep = bv.check(bv.Vehicle(bv.inverse_square(), F, trial["vehicle"]["delta"], trial["vehicle"]["d"]),
                   basin_samples=0, region_half_width=5.0)
    assert rep.passed == trial["check"]["passed"]
    assert [str(r) for r in rep.to_dict()["reasons"]] == trial["check"]["reasons"]


def test_compare_has_a_ppo_row_exactly_when_the_extra_is_installed():
    from learn.compare import ENTRIES
    from learn.learners import get_learner

    assert ("ppo" in ENTRIES) == rl_available()
    assert get_learner("ppo").__name__ == "learn_ppo"     # registered either way; needs the extra to run


def test_without_the_extra_the_error_says_what_to_install(monkeypatch):
    import importlib.util

    from learn import ppo

    real = importlib.util.find_spec
    monkeypatch.setattr(importlib.util, "find_spec", lambda name, *a: None if name == "torch" else real(name, *a))
    assert not ppo.rl_available()
    with pytest.raises(ImportError, match=r'needs torch: pip install -e "\.\[rl\]"'):
        ppo.require_rl()
