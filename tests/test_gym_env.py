"""The Gymnasium environment against the model it claims to be.

Known answers: Gymnasium's own checker; a seeded reset draws the paper's start poses with the
generator Gymnasium seeds; one step and whole episodes against :func:`bvtheory.simulate`
(an independent code path: the SIMD or CasADi roll-out of the two-sensor model); rewards
against :mod:`learn.rewards`' CasADi translation; straight motion and turning on the spot.
"""

import math
import warnings

import numpy as np
import pytest

gymnasium = pytest.importorskip("gymnasium")

import bvtheory as bv  # noqa: E402
from bvtheory.sampling import sample_start_poses  # noqa: E402
from learn import envs  # noqa: E402
from learn.gym_env import DEFAULT_MAX_STEPS, SharedConnectionVecEnv, Vehicle3aEnv  # noqa: E402
from learn.returns import return_function  # noqa: E402
from learn.rewards import REWARDS  # noqa: E402

DT = 0.05
#: A decreasing F with its zero at 3.5 < S(0) = 4: positive wheel speeds on the whole square.
F_LIN = bv.linear(s0=3.5)


def _checker_warnings(env):
    from gymnasium.utils.env_checker import check_env

    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        check_env(env)
    return [str(w.message) for w in caught]


def test_check_env_clean_but_for_the_unnormalised_action_box():
    msgs = _checker_warnings(gymnasium.make(envs.ENV_ID, stimulus="inverse-square", reward=1).unwrapped)
    # the one warning is Gymnasium's advice to normalise the action Box: the actions are wheel
    # speeds in the model's units on purpose (documented on Vehicle3aEnv)
    assert len(msgs) == 1 and "normalized" in msgs[0], msgs


@pytest.mark.parametrize("reward", [1, 2, 3, 4])
def test_check_env_every_reward_and_pose_observation(reward):
    env = gymnasium.make(envs.ENV_ID, stimulus="inverse-distance", reward=reward, observe_pose=True)
    msgs = _checker_warnings(env.unwrapped)
    # plus: x, y, theta are unbounded
    assert all("normalized" in m or "infinity" in m for m in msgs), msgs


def test_make_by_id_and_by_module_prefix():
    env = gymnasium.make(envs.ENV_ID, stimulus="inverse-distance", reward=2, max_steps=7)
    assert isinstance(env.unwrapped, Vehicle3aEnv)
    assert env.unwrapped.task.reward == 2 and env.unwrapped.max_steps == 7
    env = gymnasium.make("learn.gym_env:" + envs.ENV_ID)
    assert isinstance(env.unwrapped, Vehicle3aEnv)
    envs.register_envs()   # idempotent
    assert envs.ENV_ID in gymnasium.registry


def test_entry_point_is_declared():
    """pyproject.toml declares the plugin entry point Gymnasium 0.26-0.29 read on import."""
    from pathlib import Path

    tomllib = pytest.importorskip("tomllib")   # Python >= 3.11
    data = tomllib.loads((Path(__file__).parents[1] / "pyproject.toml").read_text())
    assert data["project"]["entry-points"]["gymnasium.envs"] == {"bvtheory": "learn.envs:register_envs"}


def _episode(env, seed, actions):
    obs, info = env.reset(seed=seed)
    out = [(obs, 0.0, info["pose"])]
    for a in actions:
        obs, r, term, trunc, info = env.step(a)
        out.append((obs, r, info["pose"]))
    return out


def test_same_seed_same_episode_bit_for_bit():
    env = Vehicle3aEnv("inverse-square", 3)
    actions = np.random.default_rng(5).uniform(-1, 3, size=(50, 2))
    a, b = _episode(env, 11, actions), _episode(env, 11, actions)
    for (o1, r1, p1), (o2, r2, p2) in zip(a, b):
        assert np.array_equal(o1, o2) and r1 == r2 and np.array_equal(p1, p2)
    c = _episode(env, 12, actions)
    assert not np.array_equal(a[0][2], c[0][2])


def test_reset_draws_the_papers_start_poses_with_the_seeded_generator():
    env = Vehicle3aEnv("inverse-square", 1, half_width=3.0)
    for seed in range(5):
        _, info = env.reset(seed=seed)
        expected = sample_start_poses(np.random.default_rng(seed), 1, half_width=3.0)[0]
        assert np.array_equal(info["pose"], expected)
    # unseeded resets continue the same generator: positions in the square, headings within
    # +-90 degrees of the source direction
    poses = np.array([env.reset()[1]["pose"] for _ in range(200)])
    assert np.all(np.abs(poses[:, :2]) <= 3.0)
    err = np.angle(np.exp(1j * (poses[:, 2] - np.arctan2(-poses[:, 1], -poses[:, 0]))))
    assert np.all(np.abs(err) <= math.pi / 2 + 1e-12)
    _, info = env.reset(options={"pose": [1.0, 2.0, 0.5]})
    assert info["pose"].tolist() == [1.0, 2.0, 0.5]


@pytest.mark.parametrize("stimulus", ["inverse-square", "inverse-distance"])
def test_one_step_is_one_euler_step_of_simulate(stimulus):
    veh = bv.Vehicle(bv.get_stimulus(stimulus), F_LIN)
    env = Vehicle3aEnv(stimulus, 1)
    for seed in range(4):
        obs, info = env.reset(seed=seed)
        action = np.asarray(F_LIN(obs), float)             # v_L = F(S_L), v_R = F(S_R)
        _, _, _, _, info2 = env.step(action)
        ref = bv.simulate(veh, info["pose"], t_final=DT, method="euler", dt=DT).poses[-1]
        np.testing.assert_allclose(info2["pose"], ref, rtol=0, atol=1e-14)


def test_straight_motion_and_turning_on_the_spot():
    env = Vehicle3aEnv("inverse-square", 1, d=0.25)
    env.reset(options={"pose": [1.0, -2.0, 0.3]})
    _, _, _, _, info = env.step(np.array([2.0, 2.0]))          # v = 2, omega = 0
    np.testing.assert_allclose(info["pose"], [1.0 + 0.1 * math.cos(0.3), -2.0 + 0.1 * math.sin(0.3), 0.3],
                               atol=1e-15)
    env.reset(options={"pose": [1.0, -2.0, 0.3]})
    _, r, _, _, info = env.step(np.array([-1.0, 1.0]))         # v = 0, omega = 2 / 0.25
    np.testing.assert_allclose(info["pose"], [1.0, -2.0, 0.3 + DT * 8.0], atol=1e-15)
    assert r == 0.0                                              # v = 0 is not forward


def test_actions_are_clipped_to_the_box():
    env = Vehicle3aEnv("inverse-square", 1, max_speed=2.0)
    env.reset(options={"pose": [1.0, 1.0, 0.0]})
    o1, r1, _, _, i1 = env.step(np.array([5.0, -7.0]))
    env.reset(options={"pose": [1.0, 1.0, 0.0]})
    o2, r2, _, _, i2 = env.step(np.array([2.0, -2.0]))
    assert np.array_equal(i1["pose"], i2["pose"]) and r1 == r2


@pytest.mark.parametrize("stimulus", ["inverse-square", "inverse-distance"])
@pytest.mark.parametrize("reward", [1, 2, 3, 4])
def test_rewards_equal_learn_rewards_on_the_same_poses(stimulus, reward):
    S = bv.get_stimulus(stimulus)
    F_POS = bv.linear(s0=4.5)                 # > 0 on [0, S(0)] = [0, 4]: every step pays
    veh = bv.Vehicle(S, F_POS)
    env = Vehicle3aEnv(stimulus, reward)
    env.reset(seed=reward)
    poses, paid = [], []
    for _ in range(60):
        pose = env.pose
        obs = env.task.readings(pose[None])[0]
        _, r, _, _, _ = env.step(np.asarray(F_POS(obs), float))
        poses.append(pose)
        paid.append(r)
    poses = np.array(poses + [[0.05, 0.0, 2.0], [0.0, 0.1, -1.0]])   # and two poses inside reward 4's cap
    for p in poses[-2:]:
        env.reset(options={"pose": p})
        paid.append(env.step(np.asarray(F_POS(env.task.readings(p[None])[0]), float))[1])
    expected = REWARDS[reward].numpy(veh, poses) * DT
    np.testing.assert_allclose(paid, expected, rtol=1e-13, atol=0)
    assert np.all(expected > 0)


@pytest.mark.parametrize("reward", [1, 3])
def test_reward_only_while_moving_forward(reward):
    env = Vehicle3aEnv("inverse-square", reward)
    pose = [2.0, 1.0, math.pi]
    paid = {}
    for name, action in {"forward": [0.5, 0.7], "backward": [-0.5, -0.7], "spin": [-0.6, 0.6],
                         "net backward": [1.0, -1.2], "net forward": [-1.0, 1.2]}.items():
        env.reset(options={"pose": pose})
        paid[name] = env.step(np.array(action))[1]
    assert paid["forward"] > 0 and paid["net forward"] > 0
    assert paid["backward"] == paid["spin"] == paid["net backward"] == 0.0


def test_truncated_after_max_steps_never_terminated():
    env = Vehicle3aEnv("inverse-square", 1, max_steps=5)
    env.reset(seed=0)
    flags = [env.step(np.array([1.0, 1.0]))[2:4] for _ in range(5)]
    assert flags == [(False, False)] * 4 + [(False, True)]
    assert Vehicle3aEnv().max_steps == DEFAULT_MAX_STEPS == 400


def test_episode_return_is_the_learners_return():
    """Sum of rewards of an episode driven by F = the learner's sampled return (eq. 5) of F."""
    S = bv.inverse_square()
    F = bv.RBF(np.array([1.2, 1.0, 0.8, 0.5, 0.2]), s_max=4.0)
    n = 40
    env = Vehicle3aEnv(S, 3, max_steps=n)
    obs, info = env.reset(seed=3)
    total = 0.0
    for _ in range(n):
        obs, r, _, trunc, _ = env.step(np.asarray(F(obs), float))
        total += r
    assert trunc
    R = return_function(bv.Vehicle(S, F), 3, t_final=n * DT, dt=DT, n_poses=1, n_weights=1)
    ref = float(np.asarray(R(F.params[:, None], info["pose"][:, None], 0.2, 0.05)).ravel()[0])
    assert total == pytest.approx(ref, rel=1e-12)


# ------------------------------------------------------------------------ the shared-F form


def test_shared_connection_episode_equals_simulate():
    """Driving every agent with the same F is bv.simulate of the vehicle with that F, to round-off."""
    venv = SharedConnectionVecEnv(5, "inverse-distance", 2, max_steps=DEFAULT_MAX_STEPS)
    obs, info = venv.reset(seed=7)
    start = info["pose"][::2].copy()
    path = [start]
    for _ in range(DEFAULT_MAX_STEPS):
        obs, r, term, trunc, info = venv.step(F_LIN(obs))
        path.append(info["final_pose"][::2] if trunc.all() else info["pose"][::2])
    assert trunc.all() and not term.any()
    path = np.stack(path, axis=1)                                   # (m, n + 1, 3)
    veh = bv.Vehicle(bv.inverse_distance(), F_LIN)
    ref = bv.simulate(veh, start, t_final=DEFAULT_MAX_STEPS * DT, method="euler", dt=DT).poses
    np.testing.assert_allclose(path, ref, rtol=0, atol=1e-12)
    # and the episode really moved (not a trivially equal standstill)
    assert np.all(np.hypot(*(path[:, -1, :2] - path[:, 0, :2]).T) > 1.0)


def test_shared_connection_agents_layout_and_autoreset():
    venv = SharedConnectionVecEnv(3, "inverse-square", 1, max_steps=2)
    obs, info = venv.reset(seed=0)
    poses = venv.poses
    single = Vehicle3aEnv("inverse-square", 1)
    for j in range(3):                                # agent 2j reads S_L, 2j + 1 reads S_R of vehicle j
        o, _ = single.reset(options={"pose": poses[j]})
        assert obs[2 * j, 0] == o[0] and obs[2 * j + 1, 0] == o[1]
        assert np.array_equal(info["pose"][2 * j], poses[j]) and np.array_equal(info["pose"][2 * j + 1], poses[j])
    actions = np.tile([[0.4], [0.9]], (3, 1))
    _, r, _, trunc, _ = venv.step(actions)
    for j in range(3):
        single.reset(options={"pose": poses[j]})
        _, rs, _, _, _ = single.step(np.array([0.4, 0.9]))
        assert r[2 * j] == r[2 * j + 1] == rs
    assert not trunc.any()
    before = venv.poses
    obs, _, _, trunc, info = venv.step(actions)
    assert trunc.all() and info["final_obs"].shape == (6, 1)
    assert not np.array_equal(venv.poses, before)            # a new episode started in the same step
    assert np.array_equal(info["pose"][::2], venv.poses)


def test_shared_connection_same_seed_same_poses():
    a = SharedConnectionVecEnv(4, "inverse-square", 1)
    b = SharedConnectionVecEnv(4, "inverse-square", 1)
    assert np.array_equal(a.reset(seed=3)[0], b.reset(seed=3)[0])
    assert np.array_equal(a.poses, sample_start_poses(np.random.default_rng(3), 4))
    c = a.reset(options={"poses": np.zeros((4, 3)) + [1.0, 0.0, 0.0]})[1]["pose"]
    assert np.array_equal(c, np.tile([1.0, 0.0, 0.0], (8, 1)))


# ------------------------------------------------------------------------ bad arguments


@pytest.mark.parametrize("kwargs, error, text", [
    ({"stimulus": "square"}, ValueError, "`stimulus` must be one of"),
    ({"reward": 5}, ValueError, "`reward` must be one of"),
    ({"reward": True}, ValueError, "`reward`"),
    ({"delta": -0.1}, ValueError, "`delta` must be a finite number > 0"),
    ({"d": "0.2"}, TypeError, "`d` must be a number"),
    ({"dt": 0.0}, ValueError, "`dt`"),
    ({"max_steps": 0}, ValueError, "`max_steps` must be an integer >= 1"),
    ({"max_steps": 2.5}, ValueError, "`max_steps`"),
    ({"max_speed": math.inf}, ValueError, "`max_speed`"),
    ({"observe_pose": "yes"}, TypeError, "`observe_pose`"),
    ({"render_mode": "human"}, ValueError, "`render_mode` must be None"),
    ({"speed": 1.0}, TypeError, "speed"),
])
def test_bad_arguments_rejected(kwargs, error, text):
    with pytest.raises(error, match=text):
        Vehicle3aEnv(**kwargs)


def test_bad_actions_and_options_rejected():
    env = Vehicle3aEnv()
    env.reset(seed=0)
    with pytest.raises(ValueError, match=r"shape \(2,\)"):
        env.step(np.array([1.0, 1.0, 1.0]))
    with pytest.raises(ValueError, match="finite"):
        env.step(np.array([np.nan, 1.0]))
    with pytest.raises(ValueError, match="may only hold 'pose'"):
        env.reset(options={"poses": [0, 0, 0]})
    with pytest.raises(ValueError, match=r"shape \(3,\)"):
        env.reset(options={"pose": [0, 0]})
    venv = SharedConnectionVecEnv(2)
    venv.reset(seed=0)
    with pytest.raises(ValueError, match=r"shape \(4, 1\)"):
        venv.step(np.ones((2, 1)))
    with pytest.raises(ValueError, match="`n_vehicles`"):
        SharedConnectionVecEnv(0)


def test_connection_returns_are_the_learners_return():
    """Mean over vehicles of connection_returns = learn.returns' sampled return of the same F and poses."""
    from learn.gym_env import connection_returns

    S = bv.inverse_distance()
    F = bv.RBF(np.array([1.0, 1.1, 0.7, 0.4, 0.1]), s_max=4.0)
    n, m = 30, 3
    poses = sample_start_poses(np.random.default_rng(2), m)
    venv = SharedConnectionVecEnv(m, S, 2, max_steps=n)
    R = return_function(bv.Vehicle(S, F), 2, t_final=n * DT, dt=DT, n_poses=m, n_weights=1)
    ref = float(np.asarray(R(F.params[:, None], poses.T, 0.2, 0.05)).ravel()[0])
    assert connection_returns(F, venv, poses).mean() == pytest.approx(ref, rel=1e-12)
