"""What the ``bvlearn`` commands share: the learning-settings options (:func:`add_config_options`)
and the :class:`~learn.config.LearnConfig` they give (:func:`config_from_args`), refused when a
trial would not fit (:func:`check_learning_size`). Imported by the command modules
(``learn/cli.py``, ``learn/cli_compare.py``); the parser, the one-line errors and the other
helpers are :mod:`bvtheory.cli_common`'s.
"""

from __future__ import annotations

import argparse

from .config import LearnConfig


def add_config_options(p: argparse.ArgumentParser) -> None:
    cfg = LearnConfig()
    g = p.add_argument_group("learning settings (defaults and reasons: learn/config.py, summary.json)")
    g.add_argument("--iterations", type=int, default=cfg.iterations, help=f"hill-climbing steps ({cfg.iterations})")
    g.add_argument("--n-rollouts", type=int, default=cfg.n_rollouts,
                   help=f"common start poses per return estimate ({cfg.n_rollouts})")
    g.add_argument("--t-final", type=float, default=cfg.t_final, help=f"roll-out horizon t_f ({cfg.t_final:g})")
    g.add_argument("--n-kernels", type=int, default=cfg.n_kernels, help=f"RBF kernels N ({cfg.n_kernels})")
    g.add_argument("--first-step", type=float, default=cfg.first_step,
                   help=f"length of the first step, fixes a0 ({cfg.first_step:g})")
    g.add_argument("--basin-samples", type=int, default=cfg.basin_samples,
                   help=f"start poses of the check's basin estimate, 0 skips it ({cfg.basin_samples})")
    g.add_argument("--base-seed", type=int, default=cfg.base_seed, help=f"root of every seed ({cfg.base_seed})")
    from .learners import LEARNERS
    g.add_argument("--learner", choices=sorted(LEARNERS),
                   help="learner (default fd, the paper's; exact = eq. 6 with the exact gradient)")
    g.add_argument("--gradient", choices=("fd", "exact"),
                   help="gradient of eq. 6: central finite differences (the paper's) or exact (reverse mode)")
    g.add_argument("--family", choices=("rbf", "monotone"), default=cfg.family,
                   help="connection family: the paper's RBF or the monotone family valid by construction "
                        f"({cfg.family})")
    g.add_argument("--noise", type=float, default=cfg.noise, metavar="SIGMA",
                   help=f"sensor-noise intensity during training ({cfg.noise:g}: none)")
    g.add_argument("--delta", type=float, default=cfg.delta, help=f"sensor separation delta ({cfg.delta:g})")
    g.add_argument("--d", type=float, default=cfg.d, help=f"wheelbase d ({cfg.d:g})")
    from .config import PRESETS

    g.add_argument("--preset", choices=sorted(PRESETS),
                   help="a named configuration of learn/config.py PRESETS (e.g. unit-gradient: an independent "
                        "reimplementation); options given with a value other than their default override it")


def _learner_from_args(args: argparse.Namespace) -> str:
    learner, gradient = getattr(args, "learner", None), getattr(args, "gradient", None)
    if gradient is None:
        return learner or "fd"
    if learner is None or learner == gradient:
        return gradient
    raise ValueError(f"`--gradient {gradient}` contradicts `--learner {learner}`; give one of them")


def check_learning_size(cfg: LearnConfig) -> LearnConfig:
    """Refuse a configuration whose trials cannot start, before any is started
    (:func:`bvtheory.integrate.check_sizes`): more kernels than the generated code can hold in
    reasonable time, a table of start poses per return call ((2N + 1) M poses x 4 numbers)
    that does not fit in memory, or a check's basin sample too big for memory or time
    (:func:`bvtheory.checks.check_basin_sizes`). Long runs that fit are not refused: they show their
    progress."""
    from bvtheory.checks import check_basin_sizes
    from bvtheory.integrate import check_sizes

    n = cfg.n_kernels + (1 if cfg.family == "monotone" else 0)
    check_sizes("one trial", f"{2 * n + 1} returns x {cfg.n_rollouts} start poses per iteration", kernels=n,
                array_bytes=float(2 * n + 1) * cfg.n_rollouts * 4 * 8,
                fix="take fewer `--n-rollouts` or `--n-kernels`", array="a table of start poses")
    if cfg.basin_samples > 0:   # the trial's check samples its basin (bv.check's default horizon)
        check_basin_sizes(cfg.basin_samples, kernels=n, what="one trial's check", count="`--basin-samples`",
                          horizon_fix=False)
    return cfg


def config_from_args(args: argparse.Namespace) -> LearnConfig:
    """A :class:`LearnConfig` with the command line's settings (on top of ``--preset`` if given),
    refused if a trial would not fit (:func:`check_learning_size`)."""
    cfg = config_from_options(args)
    name = getattr(args, "preset", None)
    if not name:
        return check_learning_size(cfg)
    from .config import preset

    default = LearnConfig()
    changed = {f: getattr(cfg, f) for f in default.to_dict() if getattr(cfg, f) != getattr(default, f)}
    return check_learning_size(preset(name).replace(**changed))


def config_from_options(args: argparse.Namespace) -> LearnConfig:
    """The :class:`LearnConfig` of the command line's learning options alone (no ``--preset``)."""
    return LearnConfig(iterations=args.iterations, n_rollouts=args.n_rollouts, t_final=args.t_final,
                       n_kernels=args.n_kernels, first_step=args.first_step,
                       basin_samples=args.basin_samples, base_seed=args.base_seed,
                       learner=_learner_from_args(args), family=getattr(args, "family", "rbf"),
                       noise=getattr(args, "noise", 0.0), delta=getattr(args, "delta", LearnConfig().delta),
                       d=getattr(args, "d", LearnConfig().d))

