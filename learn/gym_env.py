r"""Vehicle 3a as a Gymnasium environment: the paper's task for any RL library.

:class:`Vehicle3aEnv` (id ``"bvtheory/Vehicle3a-v0"``, registered on import of this module; see
:mod:`learn.envs` for ``gymnasium.make`` without the import):

* **observation**: the two sensor readings (S_L, S_R) at the current pose (with
  ``observe_pose=True`` also the pose: (S_L, S_R, x, y, theta));
* **action**: the two wheel speeds (v_L, v_R), a Box [-max_speed, max_speed]^2 (actions outside
  are clipped to it, as by an actuator's limits);
* **step**: exactly one Euler step of eqs. 2-3 with those wheel speeds: the right-hand side is
  :func:`bvtheory.model.wheel_speed_model` (v = (v_R + v_L)/2, omega = (v_R - v_L)/d, generated
  from the symbolic model like every other numeric form), the step
  :data:`bvtheory.integrate.FIXED_STEP` ``["euler"]``;
* **reward**: the paper's reward 1-4 (:data:`learn.rewards.REWARDS`, the same sympy
  definitions) at the pose *before* the step, paid only while the vehicle moves forward,
  v = (v_L + v_R)/2 > 0 ("to fulfil assumption (i) ... the reward was given only when the movement
  of the vehicle was in the forward direction"), times ``dt``: the undiscounted return of an
  episode is then the left Riemann sum of eq. 5 that the hill climber maximises
  (:mod:`learn.returns`), for the same start pose and wheel speeds;
* **start poses**: the paper's square and heading rule (:func:`bvtheory.sample_start_poses`,
  half-width ``half_width``, headings within +-90 degrees of the source direction), drawn with
  the environment's own generator ``self.np_random``, seeded the Gymnasium way by
  ``reset(seed=...)``; ``reset(options={"pose": (x, y, theta)})`` starts from a given pose;
* ``info["pose"]``: the pose (x, y, theta) after ``reset`` and after every ``step`` (theta not
  wrapped, as :func:`bvtheory.simulate` stores it);
* never terminates (the task has no goal state: the vehicle should come to rest at the source);
  truncated after ``max_steps`` steps (default 400 = the learner's t_f 20 / dt).

**One F for both sides** (vehicle 3a's structure): :class:`SharedConnectionVecEnv` is a
vectorised two-agent form of the same task. Each vehicle is two agents, its left and right
sensor-wheel pair; agent ``2j`` observes S_L of vehicle j and sets v_L, agent ``2j + 1`` observes
S_R and sets v_R; both agents earn their vehicle's reward. A single-agent learner trained on it
(one policy shared by all agents, as any vectorised learner does) learns a map from ONE reading s
to ONE wheel speed: the policy is an F(s) and, exported, a connection that ``bv.check`` verifies
(:mod:`learn.ppo`).

Examples
--------
>>> env = Vehicle3aEnv(stimulus="inverse-square", reward=3)
>>> obs, info = env.reset(seed=0)
>>> obs.shape, info["pose"].shape
((2,), (3,))
>>> obs, r, terminated, truncated, info = env.step(np.array([1.0, 1.0]))
>>> bool(terminated), bool(truncated), bool(r > 0)
(False, False, True)
"""

from __future__ import annotations

import functools
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import gymnasium
import numpy as np
import sympy as sp
from gymnasium import spaces

from bvtheory.expressions import numpy_modules
from bvtheory.integrate import FIXED_STEP, PAPER_DT
from bvtheory.model import DELTA, STATE, wheel_speed_model
from bvtheory.rollout import real_array, shown
from bvtheory.sampling import DEFAULT_HALF_WIDTH, HEADING_SPREAD, sample_start_poses
from bvtheory.stimulus import STIMULI, Stimulus
from bvtheory.vehicle import DEFAULT_D, DEFAULT_DELTA

from .config import PAPER_A, LearnConfig
from .envs import register_envs
from .rewards import get_reward, sensor_readings

#: Bound of each wheel speed, |v| <= DEFAULT_MAX_SPEED. S(0) = 4 (g0, section 3.1): a linear F =
#: s0 - s with its zero s0 in [0, 4] has top speed F(0) = s0 <= 4, and the paper's initial RBF
#: networks (weights U(0, 1)) stay below 2, so the box holds every F the learners meet; the
#: symmetric range lets a policy drive backwards (which earns nothing, as in the paper).
DEFAULT_MAX_SPEED = 4.0
#: Steps per episode: the learner's horizon t_f = 20 at dt = 0.05 (learn.config).
DEFAULT_MAX_STEPS = LearnConfig().n_steps
#: Reward 4's cap radius: the learner's default (learn.config REASONS["epsilon"]).
DEFAULT_EPSILON = LearnConfig().epsilon


def _number(name: str, value: Any, *, positive: bool = True) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float, np.integer, np.floating)):
        raise TypeError(f"`{name}` must be a number, got {shown(value)}")
    v = float(value)
    if not np.isfinite(v) or (positive and v <= 0):
        raise ValueError(f"`{name}` must be a finite number{' > 0' if positive else ''}, got {shown(value)}")
    return v


def _stimulus(stimulus: Any) -> Stimulus:
    if isinstance(stimulus, Stimulus):
        return stimulus
    if isinstance(stimulus, str) and stimulus in STIMULI:
        return STIMULI[stimulus]()
    raise ValueError(f"`stimulus` must be one of {sorted(STIMULI)} (the paper's g0 = 4, eta = 0.25) or a "
                     f"bvtheory Stimulus (e.g. bv.Stimulus.from_expr('...')), got {shown(stimulus)}")


@functools.lru_cache(maxsize=32)
def _numerics(stimulus: Stimulus, reward: int, a: float, epsilon: float) -> tuple[Callable, Callable]:
    """NumPy callables generated from the symbolic definitions: readings(x, y, theta, delta) ->
    [S_L, S_R] and the reward formula r(x, y, theta, delta) before the forward-motion rule."""
    s_r, s_l = sensor_readings(stimulus)
    base = get_reward(reward).base(stimulus, a=a, epsilon=epsilon)
    args = (*STATE, DELTA)
    readings = sp.lambdify(args, [s_l, s_r], numpy_modules(s_l, s_r), cse=True)
    rew = sp.lambdify(args, base, numpy_modules(base), cse=True)
    return readings, rew


@functools.cache
def _speed_function() -> Callable:
    model = wheel_speed_model()
    return sp.lambdify(model.params, model.speed, "numpy")


@dataclass(frozen=True)
class VehicleTask:
    """The numbers of the task, for a batch of m vehicles at once (no Gymnasium in here).

    Parameters
    ----------
    stimulus : Stimulus
    reward : int
        1-4 (:data:`learn.rewards.REWARDS`).
    delta, d : float
        Sensor separation and wheelbase.
    dt : float
        Euler step.
    a, epsilon : float
        Reward 3's heading weight and reward 4's cap radius.
    """

    stimulus: Stimulus
    reward: int
    delta: float = DEFAULT_DELTA
    d: float = DEFAULT_D
    dt: float = PAPER_DT
    a: float = PAPER_A
    epsilon: float = DEFAULT_EPSILON

    def readings(self, poses: np.ndarray) -> np.ndarray:
        """(S_L, S_R) at poses (m, 3); shape (m, 2)."""
        p = np.asarray(poses, float)
        f, _ = _numerics(self.stimulus, self.reward, self.a, self.epsilon)
        s_l, s_r = f(p[:, 0], p[:, 1], p[:, 2], self.delta)
        return np.column_stack(np.broadcast_arrays(s_l, s_r, p[:, 0])[:2])

    def speed(self, v_l: np.ndarray, v_r: np.ndarray) -> np.ndarray:
        """Forward speed v of wheel speeds (m,), from :func:`bvtheory.model.wheel_speed_model`."""
        return np.asarray(_speed_function()(self.d, v_r, v_l), float)

    def rewards(self, poses: np.ndarray, v_l: np.ndarray, v_r: np.ndarray) -> np.ndarray:
        """What a step from poses (m, 3) with these wheel speeds pays: r(pose) dt where v > 0, else 0."""
        p = np.asarray(poses, float)
        _, f = _numerics(self.stimulus, self.reward, self.a, self.epsilon)
        r = np.broadcast_to(np.asarray(f(p[:, 0], p[:, 1], p[:, 2], self.delta), float), p.shape[:1])
        return np.where(self.speed(v_l, v_r) > 0, r * self.dt, 0.0)

    def step(self, poses: np.ndarray, v_l: np.ndarray, v_r: np.ndarray) -> np.ndarray:
        """One Euler step of eq. 3 driven by the wheel speeds; poses (m, 3) -> (m, 3)."""
        model = wheel_speed_model()            # params (d, v_r, v_l)
        params = np.broadcast_arrays(np.full(len(poses), self.d), np.asarray(v_r, float), np.asarray(v_l, float))
        return FIXED_STEP["euler"](model.numpy_rhs, np.asarray(poses, float), np.stack(params), self.dt)


def _task(stimulus: Any, reward: Any, delta: Any, d: Any, dt: Any, a: Any, epsilon: Any) -> VehicleTask:
    return VehicleTask(_stimulus(stimulus), get_reward(reward).number, _number("delta", delta),
                       _number("d", d), _number("dt", dt), _number("a", a), _number("epsilon", epsilon))


def _max_steps(value: Any) -> int:
    if isinstance(value, bool) or not isinstance(value, (int, np.integer)) or value < 1:
        raise ValueError(f"`max_steps` must be an integer >= 1, got {shown(value)}")
    return int(value)


def _start_pose(value: Any, name: str, shape: tuple[int, ...]) -> np.ndarray:
    what = f"options['{name}']"
    p = np.array(real_array(what, value))
    if p.shape != shape:
        raise ValueError(f"`{what}` must have shape {shape} (x, y, theta{' per vehicle' if len(shape) > 1 else ''}), "
                         f"got shape {p.shape}")
    bad = np.argwhere(~np.isfinite(p))
    if bad.size:
        i = tuple(int(j) for j in bad[0])
        raise ValueError(f"`{what}` must be finite; entry {i[0] if len(i) == 1 else i} is {float(p[i])}")
    return p


def _options(options: Any, allowed: str) -> dict[str, Any]:
    """``reset``'s ``options``: None or a dict whose only key is ``allowed``."""
    if options is None:
        return {}
    if not isinstance(options, dict):
        raise TypeError(f"`options` must be a dict (or None), e.g. {{'{allowed}': ...}}, got "
                        f"{type(options).__name__} {shown(options):.60}")
    unknown = set(options) - {allowed}
    if unknown:
        raise ValueError(f"`options` may only hold '{allowed}', got {shown(sorted(map(str, unknown)))}")
    return options


class Vehicle3aEnv(gymnasium.Env):
    """Vehicle 3a with the wheel speeds as actions (see the module docstring).

    Parameters
    ----------
    stimulus : {"inverse-square", "inverse-distance"} or Stimulus
        The names are the paper's fields with g0 = 4, eta = 0.25.
    reward : int or str
        1-4 or a reward name (:data:`learn.rewards.REWARDS`).
    delta, d : float
        Sensor separation and wheelbase (bvtheory's defaults).
    dt : float
        Euler step (paper: 0.05).
    max_steps : int
        Steps before truncation (default 400 = t_f 20 / dt).
    observe_pose : bool
        Observe (S_L, S_R, x, y, theta) instead of (S_L, S_R).
    max_speed : float
        Wheel speeds are in [-max_speed, max_speed].
    half_width : float
        Start positions uniform in the square of this half-width around the source.
    a, epsilon : float
        Reward 3's heading weight and reward 4's cap radius.
    render_mode : None
        No rendering (plot ``info["pose"]`` with :mod:`bvtheory.plot` instead).

    Notes
    -----
    ``check_env`` passes; it warns once that the action Box is not [-1, 1], which is deliberate:
    the actions are wheel speeds in the model's units.
    """

    metadata: dict[str, Any] = {"render_modes": []}

    def __init__(self, stimulus: str | Stimulus = "inverse-square", reward: int | str = 1, *,
                 delta: float = DEFAULT_DELTA, d: float = DEFAULT_D, dt: float = PAPER_DT,
                 max_steps: int = DEFAULT_MAX_STEPS, observe_pose: bool = False,
                 max_speed: float = DEFAULT_MAX_SPEED, half_width: float = DEFAULT_HALF_WIDTH,
                 a: float = PAPER_A, epsilon: float = DEFAULT_EPSILON, render_mode: str | None = None):
        if render_mode is not None:
            raise ValueError(f"`render_mode` must be None (this environment does not render), got {shown(render_mode)}")
        if not isinstance(observe_pose, bool):
            raise TypeError(f"`observe_pose` must be True or False, got {shown(observe_pose)}")
        self.task = _task(stimulus, reward, delta, d, dt, a, epsilon)
        self.max_steps = _max_steps(max_steps)
        self.max_speed = _number("max_speed", max_speed)
        self.half_width = _number("half_width", half_width)
        self.observe_pose = observe_pose
        self.render_mode = render_mode
        peak = self.task.stimulus.peak
        if observe_pose:
            low = np.array([0.0, 0.0, -np.inf, -np.inf, -np.inf])
            high = np.array([peak, peak, np.inf, np.inf, np.inf])
        else:
            low, high = np.zeros(2), np.full(2, peak)
        self.observation_space = spaces.Box(low, high, dtype=np.float64)
        self.action_space = spaces.Box(-self.max_speed, self.max_speed, shape=(2,), dtype=np.float64)
        self._pose = np.zeros(3)
        self._steps = 0

    @property
    def pose(self) -> np.ndarray:
        """The current pose (x, y, theta) (a copy)."""
        return self._pose.copy()

    def _obs(self) -> np.ndarray:
        s = self.task.readings(self._pose[None])[0]
        # a reading can exceed the peak by a rounding error next to the source
        s = np.minimum(s, self.task.stimulus.peak)
        return np.concatenate([s, self._pose]) if self.observe_pose else s

    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None
              ) -> tuple[np.ndarray, dict[str, Any]]:
        """Start an episode from a start pose drawn with ``self.np_random`` (or ``options["pose"]``)."""
        # bad options are refused before anything (the generator included) changes
        options = _options(options, "pose")
        pose = _start_pose(options["pose"], "pose", (3,)) if "pose" in options else None
        super().reset(seed=seed)
        if pose is not None:
            self._pose = pose
        else:
            self._pose = sample_start_poses(self.np_random, 1, half_width=self.half_width,
                                            source=self.task.stimulus.source, spread=HEADING_SPREAD)[0]
        self._steps = 0
        return self._obs(), {"pose": self.pose}

    def step(self, action: Any) -> tuple[np.ndarray, float, bool, bool, dict[str, Any]]:
        """One Euler step with wheel speeds ``action = (v_L, v_R)`` (clipped to the action Box)."""
        a = real_array("action", action)
        if a.shape != (2,):
            raise ValueError(f"`action` must be the two wheel speeds (v_L, v_R), shape (2,), got shape {a.shape}")
        if not np.all(np.isfinite(a)):
            raise ValueError(f"`action` must be finite, got {a.tolist()}")
        a = np.clip(a, -self.max_speed, self.max_speed)
        v_l, v_r = a[:1], a[1:]
        p = self._pose[None]
        reward = float(self.task.rewards(p, v_l, v_r)[0])
        self._pose = self.task.step(p, v_l, v_r)[0]
        self._steps += 1
        truncated = self._steps >= self.max_steps
        return self._obs(), reward, False, truncated, {"pose": self.pose}


class SharedConnectionVecEnv(gymnasium.vector.VectorEnv):
    """Vehicle 3a's shared F as a vectorised two-agent task: ``n_vehicles`` vehicles, 2 agents each.

    Agent ``2j`` is vehicle j's left side (observes S_L, sets v_L), agent ``2j + 1`` its right
    side (observes S_R, sets v_R); each agent's reward is its vehicle's (so a vehicle's reward is
    counted twice in the sum over agents). Observations (2m, 1) in [0, S(source)], actions (2m, 1)
    in [-max_speed, max_speed]. One policy for all agents is a map s -> wheel speed, i.e. F(s);
    running the policy ``F`` on this environment drives every vehicle with v_L = F(S_L),
    v_R = F(S_R): exactly :func:`bvtheory.simulate` of ``bv.Vehicle(S, F)`` with Euler.

    All vehicles start together and are truncated together after ``max_steps``; then the
    environment resets itself in the same step (Gymnasium's ``AutoresetMode.SAME_STEP``): the
    returned observation is the new episode's, ``infos["final_obs"]`` and
    ``infos["final_pose"]`` hold the last ones. ``infos["pose"]`` (2m, 3) is each agent's vehicle
    pose. Start poses are drawn with ``self.np_random`` (``reset(seed=...)``) or given as
    ``reset(options={"poses": (m, 3)})``.

    Parameters
    ----------
    n_vehicles : int
        m >= 1.
    stimulus, reward, delta, d, dt, max_steps, max_speed, half_width, a, epsilon
        As for :class:`Vehicle3aEnv`.

    Examples
    --------
    >>> import bvtheory as bv
    >>> venv = SharedConnectionVecEnv(2, stimulus="inverse-square", reward=1)
    >>> obs, info = venv.reset(seed=0)
    >>> obs.shape, info["pose"].shape
    ((4, 1), (4, 3))
    >>> F = bv.linear(s0=3.5)
    >>> obs, r, term, trunc, info = venv.step(F(obs))      # v_L = F(S_L), v_R = F(S_R)
    >>> r.shape, bool(r[0] == r[1])
    ((4,), True)
    """

    metadata: dict[str, Any] = {"render_modes": [], "autoreset_mode": "SameStep"}

    def __init__(self, n_vehicles: int = 16, stimulus: str | Stimulus = "inverse-square", reward: int | str = 1, *,
                 delta: float = DEFAULT_DELTA, d: float = DEFAULT_D, dt: float = PAPER_DT,
                 max_steps: int = DEFAULT_MAX_STEPS, max_speed: float = DEFAULT_MAX_SPEED,
                 half_width: float = DEFAULT_HALF_WIDTH, a: float = PAPER_A, epsilon: float = DEFAULT_EPSILON):
        if isinstance(n_vehicles, bool) or not isinstance(n_vehicles, (int, np.integer)) or n_vehicles < 1:
            raise ValueError(f"`n_vehicles` must be an integer >= 1, got {shown(n_vehicles)}")
        self.task = _task(stimulus, reward, delta, d, dt, a, epsilon)
        self.n_vehicles = int(n_vehicles)
        self.max_steps = _max_steps(max_steps)
        self.max_speed = _number("max_speed", max_speed)
        self.half_width = _number("half_width", half_width)
        try:
            from gymnasium.vector import AutoresetMode

            self.metadata = {**self.metadata, "autoreset_mode": AutoresetMode.SAME_STEP}
        except ImportError:  # gymnasium < 1.0: same-step autoreset is the only mode
            pass
        self.num_envs = 2 * self.n_vehicles
        self.single_observation_space = spaces.Box(0.0, self.task.stimulus.peak, shape=(1,), dtype=np.float64)
        self.single_action_space = spaces.Box(-self.max_speed, self.max_speed, shape=(1,), dtype=np.float64)
        self.observation_space = spaces.Box(0.0, self.task.stimulus.peak, shape=(self.num_envs, 1), dtype=np.float64)
        self.action_space = spaces.Box(-self.max_speed, self.max_speed, shape=(self.num_envs, 1), dtype=np.float64)
        self.render_mode = None
        self.closed = False
        self._poses = np.zeros((self.n_vehicles, 3))
        self._steps = 0
        self._np_random: np.random.Generator | None = None

    @property
    def np_random(self) -> np.random.Generator:
        """The generator of the start poses (seeded by ``reset(seed=...)``)."""
        if self._np_random is None:
            self._np_random, _ = gymnasium.utils.seeding.np_random()
        return self._np_random

    @np_random.setter
    def np_random(self, value: np.random.Generator) -> None:
        self._np_random = value

    @property
    def poses(self) -> np.ndarray:
        """The vehicles' poses (m, 3) (a copy)."""
        return self._poses.copy()

    def _obs(self) -> np.ndarray:
        s = np.minimum(self.task.readings(self._poses), self.task.stimulus.peak)   # (m, 2): S_L, S_R
        return s.reshape(self.num_envs, 1)

    def _per_agent(self, poses: np.ndarray) -> np.ndarray:
        return np.repeat(poses, 2, axis=0)

    def _new_episode(self) -> None:
        self._poses = sample_start_poses(self.np_random, self.n_vehicles, half_width=self.half_width,
                                         source=self.task.stimulus.source, spread=HEADING_SPREAD)
        self._steps = 0

    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None
              ) -> tuple[np.ndarray, dict[str, Any]]:
        """New start poses for every vehicle; observations (2m, 1) and ``{"pose": (2m, 3)}``."""
        options = _options(options, "poses")
        poses = _start_pose(options["poses"], "poses", (self.n_vehicles, 3)) if "poses" in options else None
        if seed is not None:
            if isinstance(seed, (list, tuple)):
                raise ValueError("`seed` must be one integer: the vehicles' start poses are drawn from one generator")
            self._np_random, _ = gymnasium.utils.seeding.np_random(seed)
        if poses is not None:
            self._poses = poses
            self._steps = 0
        else:
            self._new_episode()
        return self._obs(), {"pose": self._per_agent(self._poses)}

    def step(self, actions: Any) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, dict[str, Any]]:
        """One Euler step of every vehicle with v_L = actions[2j], v_R = actions[2j + 1]."""
        a = real_array("actions", actions)
        if a.shape not in ((self.num_envs, 1), (self.num_envs,)):
            raise ValueError(f"`actions` must have shape ({self.num_envs}, 1): one wheel speed per agent "
                             f"(2 per vehicle), got shape {a.shape}")
        if not np.all(np.isfinite(a)):
            raise ValueError("`actions` must be finite")
        a = np.clip(a.reshape(self.n_vehicles, 2), -self.max_speed, self.max_speed)
        v_l, v_r = a[:, 0], a[:, 1]
        r = self.task.rewards(self._poses, v_l, v_r)
        self._poses = self.task.step(self._poses, v_l, v_r)
        self._steps += 1
        done = self._steps >= self.max_steps
        terminated = np.zeros(self.num_envs, dtype=bool)
        truncated = np.full(self.num_envs, done)
        infos: dict[str, Any] = {}
        if done:
            infos["final_obs"] = self._obs()
            infos["final_pose"] = self._per_agent(self._poses)
            infos["_final_obs"] = truncated.copy()
            self._new_episode()
        infos["pose"] = self._per_agent(self._poses)
        return self._obs(), np.repeat(r, 2), terminated, truncated, infos

    def close(self, **kwargs: Any) -> None:
        self.closed = True


def connection_returns(connection: Callable[[np.ndarray], Any], venv: SharedConnectionVecEnv,
                       poses: np.ndarray) -> np.ndarray:
    """Each vehicle's undiscounted episode return (m,) when every agent of ``venv`` is driven by
    ``connection`` (any F(s): a ``bv`` connection, an exported MLP, a policy's mean) from ``poses``
    (m, 3): the same number for every learner, whatever it was trained with.

    Examples
    --------
    >>> import bvtheory as bv
    >>> venv = SharedConnectionVecEnv(2, "inverse-square", 1, max_steps=3)
    >>> connection_returns(bv.linear(s0=3.5), venv, np.array([[3.0, 0.0, 3.1], [0.0, 3.0, -1.6]])).shape
    (2,)
    """
    obs, _ = venv.reset(options={"poses": poses})
    total = np.zeros(venv.n_vehicles)
    for _ in range(venv.max_steps):
        obs, r, _, _, _ = venv.step(np.asarray(connection(obs), float).reshape(venv.num_envs, 1))
        total += r[::2]
    return total


register_envs()
