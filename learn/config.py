"""Every choice of the learning experiments, with its reason, in one place.

The paper (sections 2.2 and 3) fixes dt = 0.05 (Euler), g0 = 4, eta = 0.25, a = 3, the
+-pi/2 heading spread, the step rule a_k = a0/k and 10 trials per cell. It is silent on
everything else; :class:`LearnConfig` holds our choice for each of those and says why. The
results and the sensitivity study (``bvlearn sensitivity``) that shows which of them matter
are in ``docs/learning.md``. :data:`PRESETS` names whole configurations (``bvlearn reproduce
--preset NAME``): "default" (these choices) and "unit-gradient" (the independent
reimplementation of the paper's learner), each setting that differs with its reason.

Examples
--------
>>> cfg = LearnConfig()
>>> cfg.n_kernels, cfg.t_final, cfg.n_rollouts
(7, 20.0, 16)
>>> LearnConfig(n_kernels=1)
Traceback (most recent call last):
...
ValueError: `n_kernels` must be an integer >= 2, got 1
"""

from __future__ import annotations

import dataclasses
import hashlib
import json
import math
from dataclasses import dataclass
from typing import Any

from bvtheory.integrate import PAPER_DT
from bvtheory.rollout import shown
from bvtheory.sampling import DEFAULT_HALF_WIDTH
from bvtheory.stimulus import STIMULI, Stimulus
from bvtheory.vehicle import DEFAULT_D, DEFAULT_DELTA

#: Paper, section 3: "We ran 10 learning experiments per reward function".
PAPER_TRIALS = 10
#: Paper, section 3, reward 3: "a = 3 represents the relative importance of heading vs. distance".
PAPER_A = 3.0
#: The paper's stimuli in a FIXED order: the index is part of every trial's seed
#: (:func:`learn.trial.trial_seeds`), so it must never depend on which stimuli a run selects.
PAPER_STIMULI: tuple[str, ...] = ("inverse-square", "inverse-distance")


def stimulus_index(stimulus: str) -> int:
    """Position of ``stimulus`` in :data:`PAPER_STIMULI` (part of the trial seed)."""
    if stimulus not in PAPER_STIMULI:
        raise ValueError(f"`stimulus` must be one of {list(PAPER_STIMULI)}, got {shown(stimulus)}")
    return PAPER_STIMULI.index(stimulus)


def paper_stimulus(stimulus: str) -> Stimulus:
    """The built-in stimulus with the paper's g0 = 4, eta = 0.25."""
    stimulus_index(stimulus)
    return STIMULI[stimulus]()


#: Why each default is what it is (field -> reason). Printed by ``bvlearn reproduce --help``
#: is too long; it is written into ``summary.json`` and ``docs/learning.md`` instead.
REASONS: dict[str, str] = {
    "dt": "paper, section 2.1: Euler with a fixed time step of 0.05",
    "delta": "not in the paper; bvtheory's default 0.2 (bvtheory.vehicle.DEFAULT_DELTA: a tenth of "
             "the stimulus length scale 1/sqrt(eta) = 2, so eq. 1 stays close to the two-sensor model)",
    "d": "not in the paper; bvtheory's default wheelbase (bvtheory.vehicle.DEFAULT_D, chosen there "
         "from the ideal F = 3.5 - s before any learning, so that the vehicle can turn towards the "
         "source from the whole square; delta/d well above 1/2)",
    "n_kernels": "not in the paper; 7 centres on [0, S(0)] (spacing 2/3) are enough to bend F "
                 "into a decreasing curve with a zero anywhere in [0, 4], and the cost of one "
                 "central-difference gradient is 2N + 1 returns, so N is the main cost factor. Sensitivity "
                 "(docs/learning.md): the one setting with a visible effect; 5 wider kernels give "
                 "smoother F and more reward-3 successes, 10 narrow ones none. Kept at 7 (fixed "
                 "before the study; 5 trials per variant do not justify re-tuning)",
    "width": "not in the paper; None = the centre spacing (bvtheory.RBF's default: neighbouring "
             "kernels overlap so F is smooth between centres)",
    "t_final": "not in the paper; 20 time units = 400 Euler steps: a start at the square's "
               "corner is 7 units from the source and a vehicle with F ~ 1 gets there in ~7, "
               "leaving more than half the horizon to reward where it stops. Sensitivity: 10 and 40 "
               "both lose the few successes (40 lets reward 3 favour early zero crossings)",
    "half_width": "not in the paper ('a square region around the origin'); bvtheory.sampling's "
                  "5 = 2.5 stimulus length scales",
    "n_rollouts": "not in the paper; 16 common start poses per return estimate: the same poses "
                  "enter every perturbed return of one gradient (common random numbers), so "
                  "the pose noise cancels in the difference. Sensitivity: 8 and 32 give the same "
                  "success counts as 16",
    "perturbation": "not in the paper ('small random perturbations'); 0.02 in weight units "
                    "(weights are O(1)): small against the weights, large against round-off. "
                    "Sensitivity: 0.005 loses every success (the sampled return is only piecewise "
                    "smooth, so tiny differences are dominated by the switches), 0.08 is as good as 0.02",
    "first_step": "the paper gives a_k = a0/k but not a0. The four rewards differ in scale by "
                  "two orders of magnitude, so one a0 cannot serve them all: a0 is set once per "
                  "trial so that the first step moves the weights by this distance, "
                  "a0 = first_step / |grad R(w_1)|; from then on a_k = a0/k exactly as eq. 6. "
                  "Sensitivity: 0.25 moves too little from the random start, 1 overshoots",
    "iterations": "not in the paper; 100 hill-climbing steps: with a_k = a0/k the path length "
                  "is about first_step * ln(100) ~ 4.6 * first_step, enough to move O(1) weights "
                  "by a few units; the return curves flatten well before the end (reward figures), "
                  "and one step costs (2N + 1) M roll-outs (~40 ms here), so a trial is a few s",
    "max_step": "not in the paper: eq. 6's step a_k grad R is capped at this length in weight "
                "space (None = first_step). The sampled return is only piecewise smooth (the reward "
                "switches off when the vehicle reverses; vehicles that circle the source), and "
                "its FD gradient can jump by 10-50x between iterations (measured with d = 0.2: |grad R| ~ 20 "
                "for F = 3.5 - s, ~600 for F = 4 - s); without the cap one such jump threw "
                "the weights to O(10) and the return collapsed in 2 of 5 trial runs",
    "learner": "the paper's: central finite differences of the sampled return (eq. 6); other "
               "entries of learn.learners.LEARNERS can be selected here",
    "family": "the paper's RBF network (eq. 4); 'monotone' is valid by construction (bv.Monotone, "
              "s* learned below the two-sensor rest limit; learn.learners.initial_connection)",
    "noise": "not in the paper (future work there): intensity sigma of additive white noise on both "
             "sensor readings during training (bv.SensorNoise; 0 = the paper's noise-free sensors)",
    "init_low": "paper: 'random initialisations'; weights uniform in [init_low, init_high]",
    "init_high": "U(0, 1): F starts positive, so the vehicle moves forward and earns reward "
                 "(a vehicle that starts backwards earns none and has a zero gradient)",
    "epsilon": "not in the paper (reward 4's cap radius); 0.2 = the sensor separation delta: "
               "closer than one vehicle width the position is not resolved further",
    "a": "paper, reward 3: a = 3",
    "basin_samples": "start poses of the check's basin estimate (bv.check); 0 skips the basin",
    "base_seed": "every random draw comes from SeedSequence(base_seed, spawn_key=(stimulus, "
                 "reward, trial))",
    "step_rule": "how eq. 6's step is taken: 'first-step' (this project's default: a_k = a0/k times "
                 "the gradient g, a0 fixed by `first_step`, the step capped at `max_step`) or 'unit' "
                 "(an independent reimplementation of the paper's learner: a_k = a0/k times g/|g|, so the k-th step "
                 "has length a0/k whatever the reward's scale; `a0` gives a0, no cap needed)",
    "a0": "the initial learning rate of step_rule='unit' (None with 'first-step', where a0 is set from "
          "the first gradient); the paper gives a_k = a0/k but not a0",
}

#: Optional fields: left out of :meth:`LearnConfig.to_dict` (and so of the digest) while they hold
#: their default, so a configuration that does not use them has the digest, and finds the results
#: folders, of the same configuration without these fields (field -> default).
_LATE_FIELDS: dict[str, Any] = {"step_rule": "first-step", "a0": None}
#: Step rules of the paper learner (:func:`learn.hill_climb.learn_fd`).
STEP_RULES = ("first-step", "unit")


def _int(name: str, value: Any, lo: int) -> int:
    if isinstance(value, bool) or not isinstance(value, int) or value < lo:
        raise ValueError(f"`{name}` must be an integer >= {lo}, got {shown(value)}")
    return value


def _pos(name: str, value: Any) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value) \
            or value <= 0:
        raise ValueError(f"`{name}` must be a finite number > 0, got {shown(value)}")
    return float(value)


@dataclass(frozen=True)
class LearnConfig:
    """The settings of one learning trial (see :data:`REASONS` for why each default).

    Attributes
    ----------
    dt : float
        Euler step (paper: 0.05).
    delta, d : float
        Sensor separation and wheelbase.
    n_kernels : int
        N, Gaussian kernels on [0, S(0)] (eq. 4).
    width : float or None
        Kernel width; None = centre spacing.
    t_final : float
        Horizon t_f of the return (eq. 5), a multiple of dt.
    half_width : float
        Start positions uniform in [-h, h]^2 around the source.
    n_rollouts : int
        M, start poses per return estimate (common to all perturbations of one gradient).
    perturbation : float
        h of the central difference (R(w + h e_i) - R(w - h e_i)) / 2h.
    first_step : float
        Length of the first hill-climbing step in weight space; fixes a0.
    max_step : float or None
        Cap on the length of every step a_k |grad R|; None = ``first_step``.
    iterations : int
        Hill-climbing steps.
    init_low, init_high : float
        Initial weights uniform in [init_low, init_high].
    epsilon : float
        Cap radius of reward 4.
    a : float
        Heading weight of reward 3.
    basin_samples : int
        Start poses of the basin estimate in the success check.
    base_seed : int
        Root of every seed.
    learner : str
        Key of :data:`learn.learners.LEARNERS` ("fd": central differences).
    family : str
        "rbf" (the paper's network) or "monotone" (valid by construction).
    noise : float
        Sensor-noise intensity during training (0: none).
    step_rule : {"first-step", "unit"}
        Eq. 6's step: a0/k times the gradient (a0 from ``first_step``, capped at ``max_step``), or
        a0/k times the unit gradient g/|g| (a0 = ``a0``).
    a0 : float or None
        The initial learning rate of ``step_rule="unit"``.
    """

    dt: float = PAPER_DT
    delta: float = DEFAULT_DELTA
    d: float = DEFAULT_D
    n_kernels: int = 7
    width: float | None = None
    t_final: float = 20.0
    half_width: float = DEFAULT_HALF_WIDTH
    n_rollouts: int = 16
    perturbation: float = 0.02
    first_step: float = 0.5
    max_step: float | None = None
    iterations: int = 100
    init_low: float = 0.0
    init_high: float = 1.0
    epsilon: float = 0.2
    a: float = PAPER_A
    basin_samples: int = 64
    base_seed: int = 0
    learner: str = "fd"
    family: str = "rbf"
    noise: float = 0.0
    step_rule: str = "first-step"
    a0: float | None = None

    def __post_init__(self) -> None:
        if self.step_rule not in STEP_RULES:
            raise ValueError(f"`step_rule` must be one of {list(STEP_RULES)}, got {shown(self.step_rule)}")
        if self.a0 is not None:
            object.__setattr__(self, "a0", _pos("a0", self.a0))
        if (self.step_rule == "unit") != (self.a0 is not None):
            raise ValueError("`a0` is the learning rate of step_rule='unit' and needs it (with 'first-step' "
                             f"a0 comes from `first_step`); got step_rule={shown(self.step_rule)}, a0={shown(self.a0)}")
        if self.family not in ("rbf", "monotone"):
            raise ValueError(f"`family` must be 'rbf' or 'monotone', got {shown(self.family)}")
        nz = self.noise
        if isinstance(nz, bool) or not isinstance(nz, (int, float)) or not math.isfinite(nz) or nz < 0:
            raise ValueError(f"`noise` must be a finite number >= 0, got {shown(nz)}")
        object.__setattr__(self, "noise", float(nz))
        if not isinstance(self.learner, str) or not self.learner:
            raise ValueError(f"`learner` must be a non-empty string (a key of learn.learners.LEARNERS), "
                             f"got {shown(self.learner)}")
        for name in ("dt", "delta", "d", "t_final", "half_width", "perturbation", "first_step",
                     "epsilon", "a"):
            object.__setattr__(self, name, _pos(name, getattr(self, name)))
        for name in ("width", "max_step"):
            if getattr(self, name) is not None:
                object.__setattr__(self, name, _pos(name, getattr(self, name)))
        _int("n_kernels", self.n_kernels, 2)
        _int("n_rollouts", self.n_rollouts, 1)
        _int("iterations", self.iterations, 1)
        _int("basin_samples", self.basin_samples, 0)
        _int("base_seed", self.base_seed, 0)
        for name in ("init_low", "init_high"):
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v):
                raise ValueError(f"`{name}` must be a finite number, got {shown(v)}")
            object.__setattr__(self, name, float(v))
        if self.init_high < self.init_low:
            raise ValueError(f"`init_high` ({self.init_high}) must be >= `init_low` ({self.init_low})")
        n = round(self.t_final / self.dt)
        if abs(n * self.dt - self.t_final) > 1e-9 * max(1.0, self.t_final):
            raise ValueError(f"`t_final` ({self.t_final}) must be a whole multiple of `dt` ({self.dt})")

    @property
    def step_cap(self) -> float:
        """The cap on a step's length: ``max_step``, or ``first_step`` when that is None."""
        return self.first_step if self.max_step is None else self.max_step

    @property
    def n_steps(self) -> int:
        """Euler steps of one roll-out, t_final / dt."""
        return int(round(self.t_final / self.dt))

    def to_dict(self) -> dict:
        d = dataclasses.asdict(self)
        for name, default in _LATE_FIELDS.items():
            if d[name] == default:
                del d[name]
        return d

    @classmethod
    def from_dict(cls, data: dict) -> LearnConfig:
        if not isinstance(data, dict):
            raise ValueError("configuration must be a JSON object")
        known = {f.name for f in dataclasses.fields(cls)}
        unknown = set(data) - known
        if unknown:
            raise ValueError(f"configuration has unknown field(s) {sorted(unknown)}")
        return cls(**data)

    def replace(self, **changes: Any) -> LearnConfig:
        return dataclasses.replace(self, **changes)

    @property
    def digest(self) -> str:
        """Short hash of the configuration: trials of different configurations never mix."""
        text = json.dumps(self.to_dict(), sort_keys=True)
        return hashlib.sha256(text.encode()).hexdigest()[:16]


#: Named configurations of the whole experiment (``bvlearn reproduce --preset NAME``): name ->
#: (configuration, reason of every setting that differs from :class:`LearnConfig`'s defaults).
#: "default" is this project's choice (reasons: :data:`REASONS`); "unit-gradient" is the
#: independent reimplementation of the paper's learner, whose F look like
#: the paper's figures (decreasing, crossing zero at 3.1-3.9).
PRESETS: dict[str, tuple[LearnConfig, dict[str, str]]] = {
    "default": (LearnConfig(), {}),
    "unit-gradient": (
        LearnConfig(delta=1.0, d=1.0, n_kernels=10, width=None, t_final=20.0, n_rollouts=64,
                    perturbation=0.05, step_rule="unit", a0=2.0, first_step=2.0, max_step=2.0,
                    iterations=100, init_low=0.0, init_high=0.1, epsilon=0.1),
        {
            "delta": "the independent reimplementation: delta = d = 1 (the vehicle as wide as half the "
                     "stimulus length scale 1/sqrt(eta) = 2)",
            "d": "the independent reimplementation: d = delta = 1 (delta/d = 1, the slow-turning vehicle "
                 "of bvtheory.vehicle's note: 73% of start poses reach F = 3.5 - s's rest set)",
            "n_kernels": "the independent reimplementation: N = 10 kernels on [0, S(0)]",
            "width": "the independent reimplementation: kernel width equal to their spacing (None = spacing, "
                     "as the default)",
            "t_final": "the independent reimplementation: t_f = 20 (as the default)",
            "n_rollouts": "the independent reimplementation: M = 64 common start poses per gradient",
            "perturbation": "the independent reimplementation: h = 0.05",
            "step_rule": "the independent reimplementation: eq. 6 with the gradient normalised to unit length",
            "a0": "the independent reimplementation: a_k = 2/k",
            "first_step": "not used by step_rule='unit'; set to a0 so that the step cap below equals a0",
            "max_step": "= a0 = 2: the unit rule's steps have length 2/k <= 2, so the cap never binds "
                        "(the reimplementation has none)",
            "iterations": "the independent reimplementation: 100 iterations (as the default)",
            "init_low": "the independent reimplementation: initial weights uniform in [0, 0.1]",
            "init_high": "the independent reimplementation: initial weights uniform in [0, 0.1] (F starts "
                         "slow but positive, so the gradient is not zero)",
            "epsilon": "the independent reimplementation: reward 4's cap radius 0.1",
        }),
}


def preset(name: str) -> LearnConfig:
    """The configuration of :data:`PRESETS` ``name``.

    Examples
    --------
    >>> cfg = preset("unit-gradient")
    >>> cfg.delta, cfg.n_kernels, cfg.n_rollouts, cfg.step_rule, cfg.a0
    (1.0, 10, 64, 'unit', 2.0)
    >>> preset("default") == LearnConfig()
    True
    """
    if name not in PRESETS:
        raise ValueError(f"`preset` must be one of {sorted(PRESETS)}, got {shown(name)}")
    return PRESETS[name][0]


def preset_reasons(name: str) -> dict[str, str]:
    """Every setting of preset ``name`` with its reason: the preset's own, else :data:`REASONS`."""
    preset(name)
    return {**REASONS, **PRESETS[name][1]}
