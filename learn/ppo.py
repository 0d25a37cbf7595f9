r"""PPO (Stable-Baselines3) as one more learner of F(s), exported as an MLP connection for ``bv.check``.

**What is learned.** PPO trains one Gaussian policy on :class:`learn.gym_env.SharedConnectionVecEnv`
(vehicle 3a's shared F: every vehicle is two agents, each maps its own reading s to its own
wheel speed), so the policy's mean is a network s -> F(s), 1 -> 16 -> 16 -> 1 with tanh
(:data:`PPO_SETTINGS`). The deterministic controller is that mean, clipped to the action box
[-max_speed, max_speed] exactly as the environment clips it; the clip is written into the
exported network as two ReLU layers (clip(y, -a, a) = relu(y + a) - relu(y - a) - a, exact), so
the exported F is the very function the environment applies.

**Budget.** The paper learner's roll-outs, iterations x M x (2N + 1)
(:func:`learn.problem.rollout_budget`, N the RBF kernels of the config), counted in
vehicle-steps: B = budget x t_f/dt. PPO runs ``n_vehicles`` vehicles for one episode of t_f/dt
steps per update, B / (n_vehicles t_f/dt) updates; every vehicle-step is two agent-steps (its
two sides), so SB3's ``total_timesteps`` is 2B. The start poses come from the trial's generator
(the environment's ``np_random`` IS the trial's learner stream), the policy's sampling from
PyTorch's generator seeded from the same stream.

**Export** (:func:`mlp_dict`, :func:`write_mlp`, :func:`policy_layers`): JSON ``{"type":
"mlp", "layers": [{"weights", "bias", "activation"}, ...]}``, weights of shape (out, in) as
PyTorch stores them, first layer in = 1, last layer out = 1; read back by
``bv.load_connection``. :func:`mlp_dict` needs no PyTorch: any tool's weights can be written.

Install: ``pip install -e ".[rl]"`` (Stable-Baselines3 and the CPU build of PyTorch 2.13.0).

Examples
--------
>>> d = mlp_dict([([[2.0]], [0.5], "tanh"), ([[-1.0]], [0.0], "identity")])
>>> d["type"], [layer["activation"] for layer in d["layers"]]
('mlp', ['tanh', 'identity'])
>>> [layer["weights"] for layer in clip_output(d["layers"], 4.0)][-2:]
[[[-1.0], [-1.0]], [[1.0, -1.0]]]
"""

from __future__ import annotations

import json
import time
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from bvtheory.rollout import shown

from .config import LearnConfig
from .problem import LearnProblem, LearnResult, rollout_budget

#: Activations the MLP format knows (issue 14), by PyTorch module class name.
ACTIVATIONS: dict[str, str] = {"Tanh": "tanh", "Sigmoid": "sigmoid", "ReLU": "relu", "Softplus": "softplus",
                               "Identity": "identity"}

#: PPO's settings, each with its reason (SB3's defaults where none is given).
PPO_SETTINGS: dict[str, Any] = {
    # 240 vehicles (480 agents) per update = the roll-outs of one iteration of the paper's
    # learner (M (2N + 1) = 16 x 15): with the default budget PPO makes as many updates (100)
    # as the hill climber makes steps, each on a batch of 192,000 agent-steps
    "n_vehicles": 240,
    # F: two hidden layers of 16 tanh units, 321 parameters: smooth, enough for a decreasing
    # curve with a zero anywhere in [0, 4], small enough for bv.check's interval bounds
    "policy_layers": (16, 16),
    # the critic sees only its agent's reading too (SB3 shares the observation)
    "value_layers": (32, 32),
    # the return is undiscounted over 400 steps; 0.995 ~ a 200-step (10 time unit) horizon,
    # longer than the ~7 time units a vehicle needs from the square's corner to the source
    "gamma": 0.995,
    "gae_lambda": 0.95,
    # 1e-3, not SB3's 3e-4: only 100 updates fit the budget
    "learning_rate": 1e-3,
    # ONE epoch of 16 minibatches per update (SB3's default is 10): the passes over the batch are
    # PPO's CPU cost (~5-20 us per agent-step and epoch here, against ~0.01 us per vehicle-step for
    # the hill climber's compiled roll-outs), and the batch is large and redundant (both agents of
    # a vehicle share its reward). 1600 gradient steps in all with the default budget
    "n_epochs": 1,
    "batch_size": 12000,
    # initial action std 0.5 in wheel-speed units: explores speeds around the mean without
    # reversing most of the time (a reversing vehicle earns nothing)
    "log_std_init": float(np.log(0.5)),
    "clip_range": 0.2,
    "ent_coef": 0.0,
}


#: What the [rl] extra installs (import names).
RL_MODULES = ("gymnasium", "stable_baselines3", "torch")


def rl_available() -> bool:
    """True when the [rl] extra (Gymnasium, Stable-Baselines3, PyTorch) is importable."""
    import importlib.util

    return all(importlib.util.find_spec(name) is not None for name in RL_MODULES)


def require_rl() -> None:
    """Raise ImportError naming the missing packages and the install command, unless :func:`rl_available`."""
    import importlib.util

    missing = [name for name in RL_MODULES if importlib.util.find_spec(name) is None]
    if missing:
        raise ImportError(f"the PPO learner needs {', '.join(missing)}: pip install -e \".[rl]\" "
                          "(Stable-Baselines3 and the CPU build torch==2.13.0)")


# ------------------------------------------------------------------------ export (no PyTorch)


def _layer(weights: Any, bias: Any, activation: str, i: int) -> dict:
    W = np.asarray(weights, float)
    b = np.asarray(bias, float)
    if W.ndim != 2 or b.shape != (W.shape[0],):
        raise ValueError(f"layer {i}: `weights` must be (out, in) and `bias` (out,), got {W.shape} and {b.shape}")
    if not (np.all(np.isfinite(W)) and np.all(np.isfinite(b))):
        raise ValueError(f"layer {i}: weights and bias must be finite")
    if activation not in ACTIVATIONS.values():
        raise ValueError(f"layer {i}: `activation` must be one of {sorted(ACTIVATIONS.values())}, "
                         f"got {shown(activation)}")
    return {"weights": W.tolist(), "bias": b.tolist(), "activation": activation}


def mlp_dict(layers: Sequence[tuple[Any, Any, str]]) -> dict:
    """The MLP connection JSON of ``layers`` = [(weights (out, in), bias (out,), activation), ...].

    Checks that the network maps one reading to one speed (first in = 1, last out = 1) and that
    consecutive layers fit; no PyTorch needed.
    """
    if not layers:
        raise ValueError("`layers` must hold at least one layer")
    out = [_layer(W, b, act, i) for i, (W, b, act) in enumerate(layers)]
    shapes = [np.shape(d["weights"]) for d in out]
    if shapes[0][1] != 1 or shapes[-1][0] != 1:
        raise ValueError(f"an F(s) network maps 1 input to 1 output; got {shapes[0][1]} inputs and "
                         f"{shapes[-1][0]} outputs")
    for i in range(1, len(shapes)):
        if shapes[i][1] != shapes[i - 1][0]:
            raise ValueError(f"layer {i} takes {shapes[i][1]} inputs but layer {i - 1} gives {shapes[i - 1][0]}")
    return {"type": "mlp", "layers": out}


def clip_output(layers: Sequence[dict], bound: float) -> list[dict]:
    """``layers`` (dicts of :func:`mlp_dict`, last one identity) followed by clip(y, -bound, bound),
    written exactly as relu(y + bound) - relu(y - bound) - bound: the last layer is doubled into a
    ReLU pair and one identity layer subtracts."""
    if not layers or layers[-1]["activation"] != "identity":
        raise ValueError("the last layer must be an identity layer to clip its output")
    a = float(bound)
    last = layers[-1]
    W = np.asarray(last["weights"], float)
    b = np.asarray(last["bias"], float)
    pair = {"weights": np.vstack([W, W]).tolist(), "bias": [float(b[0]) + a, float(b[0]) - a], "activation": "relu"}
    diff = {"weights": [[1.0, -1.0]], "bias": [-a], "activation": "identity"}
    return [*layers[:-1], pair, diff]


def mlp_numpy(data: dict) -> Callable[[Any], np.ndarray]:
    """A NumPy evaluation of an MLP JSON (for tests and for comparing with the loaded connection)."""
    fns: dict[str, Callable[[np.ndarray], np.ndarray]] = {
        "tanh": np.tanh, "sigmoid": lambda x: 1.0 / (1.0 + np.exp(-x)), "relu": lambda x: np.maximum(x, 0.0),
        "softplus": lambda x: np.logaddexp(0.0, x), "identity": lambda x: x}

    def F(s: Any) -> np.ndarray:
        h = np.atleast_1d(np.asarray(s, float))[None, :]         # (1, n)
        for layer in data["layers"]:
            h = fns[layer["activation"]](np.asarray(layer["weights"]) @ h + np.asarray(layer["bias"])[:, None])
        return h[0].reshape(np.shape(s))

    return F


def write_mlp(path: str | Path, layers: Sequence[tuple[Any, Any, str]] | dict) -> Path:
    """Write an MLP connection JSON file (``layers`` as for :func:`mlp_dict`, or its dict)."""
    data = layers if isinstance(layers, dict) else mlp_dict(layers)
    p = Path(path)
    p.parent.mkdir(parents=True, exist_ok=True)
    p.write_text(json.dumps(data, indent=1) + "\n")
    return p


def policy_layers(model: Any, clip: float | None = None) -> dict:
    """The deterministic action of an SB3 PPO/A2C ``model`` (Box action of shape (1,), flat
    observation of shape (1,)) as MLP JSON: its policy network and action head, and the clip to
    [-clip, clip] when given (default: the action space's bound)."""
    import torch

    policy = model.policy
    if tuple(policy.observation_space.shape) != (1,) or tuple(policy.action_space.shape) != (1,):
        raise ValueError("the policy must map one reading to one wheel speed (observation and action of shape (1,)); "
                         "train it on learn.gym_env.SharedConnectionVecEnv")
    if getattr(policy, "squash_output", False):
        raise ValueError("a squashed (tanh) policy output is not exported; use PPO's default Gaussian policy")
    modules = list(policy.mlp_extractor.policy_net) + [policy.action_net]
    layers: list[tuple[Any, Any, str]] = []
    for m in modules:
        if isinstance(m, torch.nn.Linear):
            layers.append((m.weight.detach().cpu().numpy(), m.bias.detach().cpu().numpy(), "identity"))
        elif type(m).__name__ in ACTIVATIONS and layers and layers[-1][2] == "identity":
            layers[-1] = (layers[-1][0], layers[-1][1], ACTIVATIONS[type(m).__name__])
        else:
            raise ValueError(f"cannot export the module {m!r}: layers must be Linear, each followed by at most one of "
                             f"{sorted(ACTIVATIONS)}")
    data = mlp_dict(layers)
    bound = float(policy.action_space.high[0]) if clip is None else float(clip)
    return {"type": "mlp", "layers": clip_output(data["layers"], bound)}


def flat_params(data: dict) -> np.ndarray:
    """Every weight and bias of an MLP JSON, layer by layer, flattened (N,)."""
    return np.concatenate([np.concatenate([np.ravel(layer["weights"]), np.ravel(layer["bias"])])
                           for layer in data["layers"]])


# ------------------------------------------------------------------------ SB3 adapter and the learner


def sb3_vec_env(venv: Any) -> Any:
    """:class:`learn.gym_env.SharedConnectionVecEnv` as a Stable-Baselines3 ``VecEnv``: dones at
    truncation with ``TimeLimit.truncated`` and ``terminal_observation`` (so PPO bootstraps the
    value of the cut-off episode), and the mean vehicle return of every finished episode in
    ``episode_returns``."""
    from stable_baselines3.common.vec_env.base_vec_env import VecEnv

    class _SharedF(VecEnv):
        def __init__(self, inner: Any):
            self.inner = inner
            super().__init__(inner.num_envs, inner.single_observation_space, inner.single_action_space)
            self._actions: np.ndarray | None = None
            self._running = np.zeros(inner.n_vehicles)
            self.episode_returns: list[float] = []

        def reset(self) -> np.ndarray:
            obs, _ = self.inner.reset()
            self._running[:] = 0.0
            return obs

        def step_async(self, actions: np.ndarray) -> None:
            self._actions = actions

        def step_wait(self) -> tuple:
            obs, r, term, trunc, info = self.inner.step(self._actions)
            self._running += r[::2]
            dones = term | trunc
            infos: list[dict] = [{} for _ in range(self.num_envs)]
            if dones.any():
                self.episode_returns.append(float(self._running.mean()))
                self._running[:] = 0.0
                for i in np.flatnonzero(dones):
                    infos[i] = {"terminal_observation": info["final_obs"][i], "TimeLimit.truncated": bool(trunc[i])}
            return obs, r.astype(np.float32), dones, infos

        def close(self) -> None:
            self.inner.close()

        def get_attr(self, attr_name: str, indices: Any = None) -> list:
            return [getattr(self.inner, attr_name)] * len(self._idx(indices))

        def set_attr(self, attr_name: str, value: Any, indices: Any = None) -> None:
            setattr(self.inner, attr_name, value)

        def env_method(self, method_name: str, *args: Any, indices: Any = None, **kwargs: Any) -> list:
            return [getattr(self.inner, method_name)(*args, **kwargs)] * len(self._idx(indices))

        def env_is_wrapped(self, wrapper_class: Any, indices: Any = None) -> list:
            return [False] * len(self._idx(indices))

        def _idx(self, indices: Any) -> list:
            if indices is None:
                return list(range(self.num_envs))
            return [indices] if isinstance(indices, int) else list(indices)

        def seed(self, seed: int | None = None) -> list:   # the start poses come from the trial's generator
            return [None] * self.num_envs

    return _SharedF(venv)


def ppo_budget(problem: LearnProblem, cfg: LearnConfig) -> int:
    """The paper learner's budget in vehicle-steps: iterations x M x (2N + 1) x t_f/dt."""
    return rollout_budget(problem, cfg) * cfg.n_steps


def learn_ppo(problem: LearnProblem, cfg: LearnConfig, rng: np.random.Generator,
              progress: Callable[[int, float], None] | None = None,
              settings: dict[str, Any] | None = None) -> LearnResult:
    """PPO on the shared-F environment with the paper learner's budget (module docstring).

    Parameters
    ----------
    problem : LearnProblem
        Stimulus and reward; its initial RBF fixes N of the budget only.
    cfg : LearnConfig
        dt, t_final (the episode), delta, d, half_width, a, epsilon, and the budget's
        iterations, n_rollouts, n_kernels.
    rng : numpy.random.Generator
        The start poses (the environment's generator) and PyTorch's seed.
    progress : callable(k, R), optional
        After every update k, with the mean vehicle return of its episode.
    settings : dict, optional
        Overrides of :data:`PPO_SETTINGS`.

    Returns
    -------
    LearnResult
        ``learner == "ppo"``, ``connection`` the exported MLP (loaded with
        ``bv.connection.connection_from_dict``), ``initial`` the untrained policy's,
        ``returns`` the mean episode return per update, ``n_rollouts`` the vehicle episodes run,
        ``extra["mlp"]`` the JSON, ``extra["vehicle_steps"]``.
    """
    require_rl()
    import torch
    from stable_baselines3 import PPO

    from bvtheory.connection import connection_from_dict

    from .gym_env import DEFAULT_MAX_SPEED, SharedConnectionVecEnv

    if not isinstance(rng, np.random.Generator):
        raise TypeError(f"`rng` must be a numpy.random.Generator, got {type(rng).__name__}")
    s = {**PPO_SETTINGS, **(settings or {})}
    unknown = set(s) - set(PPO_SETTINGS)
    if unknown:
        raise ValueError(f"unknown PPO setting(s) {sorted(unknown)}; known: {sorted(PPO_SETTINGS)}")
    n = cfg.n_steps
    budget = ppo_budget(problem, cfg)
    m = min(int(s["n_vehicles"]), budget // n)      # never more vehicles than the budget has roll-outs
    updates = budget // (m * n)
    batch = min(int(s["batch_size"]), 2 * m * n)
    torch_seed = int(rng.integers(2**31 - 1))
    venv = SharedConnectionVecEnv(m, problem.stimulus, int(problem.reward), delta=problem.vehicle.delta,
                                  d=problem.vehicle.d, dt=cfg.dt,
                                  max_steps=n, max_speed=DEFAULT_MAX_SPEED, half_width=cfg.half_width, a=cfg.a,
                                  epsilon=cfg.epsilon)
    venv.np_random = rng
    env = sb3_vec_env(venv)
    threads = torch.get_num_threads()
    torch.set_num_threads(1)   # a 321-parameter network: threads cost more than they give, and 1 is deterministic
    t0 = time.perf_counter()
    try:
        model = PPO("MlpPolicy", env, n_steps=n, batch_size=batch, n_epochs=int(s["n_epochs"]),
                    gamma=float(s["gamma"]), gae_lambda=float(s["gae_lambda"]),
                    learning_rate=float(s["learning_rate"]), clip_range=float(s["clip_range"]),
                    ent_coef=float(s["ent_coef"]), seed=torch_seed, device="cpu", verbose=0,
                    policy_kwargs={"net_arch": {"pi": list(s["policy_layers"]), "vf": list(s["value_layers"])},
                                   "activation_fn": torch.nn.Tanh, "log_std_init": float(s["log_std_init"])})
        initial = policy_layers(model)

        from stable_baselines3.common.callbacks import BaseCallback

        class _Progress(BaseCallback):
            def _on_step(self) -> bool:
                return True

            def _on_rollout_end(self) -> None:
                if progress is not None and env.episode_returns:
                    progress(len(env.episode_returns), env.episode_returns[-1])

        model.learn(total_timesteps=updates * m * n * 2, callback=_Progress())
        learned = policy_layers(model)
    finally:
        torch.set_num_threads(threads)
    returns = np.array(env.episode_returns[:updates], float)
    history = np.array([flat_params(initial), flat_params(learned)])
    extra = {"mlp": learned, "vehicle_steps": updates * m * n, "budget_vehicle_steps": budget, "updates": updates,
             "n_vehicles": m, "torch_seed": torch_seed, "train_seconds": time.perf_counter() - t0,
             "ppo_settings": {k: (list(v) if isinstance(v, tuple) else v) for k, v in s.items()}}
    return LearnResult(history[-1], returns, history, updates * m, float("nan"), "ppo", extra,
                       connection=connection_from_dict(learned), initial=connection_from_dict(initial))
