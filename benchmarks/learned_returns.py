"""The return of every learned F of a ``bvlearn compare`` folder on one common set of start poses.

Usage::

    python -m benchmarks.learned_returns DIR [--poses 256] [--seed 2026]

Each trial's F (RBF, monotone or PPO's MLP) drives 256 vehicles from the same start poses
(the paper's square and heading rule, ``--seed``) through
:func:`learn.gym_env.connection_returns` for the trial's horizon, with no speed limit (PPO's
exported F carries its own clip at the environment's 4): one deterministic number per learned
F, comparable across learners, unlike the training returns (each on its own poses; PPO's with
exploration noise).
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import numpy as np

from bvtheory.connection import connection_from_dict
from bvtheory.sampling import sample_start_poses
from learn.config import LearnConfig
from learn.gym_env import SharedConnectionVecEnv, connection_returns

#: No speed limit when evaluating (the hill climber's F are unbounded).
UNBOUNDED = 1e9


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("dir", help="a `bvlearn compare --out` folder")
    p.add_argument("--poses", type=int, default=256)
    p.add_argument("--seed", type=int, default=2026)
    args = p.parse_args(argv)
    out = Path(args.dir)
    summary = json.loads((out / "compare.json").read_text())
    cfg = LearnConfig.from_dict(summary["config"])
    poses = sample_start_poses(np.random.default_rng(args.seed), args.poses, half_width=cfg.half_width)
    print(f"| learner | trial | passed | s0 | return on {args.poses} common poses | wall (s) |")
    print("|---|---|---|---|---|---|")
    for row in summary["rows"]:
        for f in sorted((out / row["name"]).glob("*/reward-*/trial-*[0-9].json")):
            d = json.loads(f.read_text())
            venv = SharedConnectionVecEnv(args.poses, d["stimulus"], d["reward"], delta=d["vehicle"]["delta"],
                                          d=d["vehicle"]["d"], dt=cfg.dt, max_steps=cfg.n_steps,
                                          max_speed=UNBOUNDED, half_width=cfg.half_width, a=cfg.a,
                                          epsilon=cfg.epsilon)
            R = connection_returns(connection_from_dict(d["connection"]), venv, poses)
            s0 = "-" if d["s0"] is None else f"{d['s0']:.3f}"
            print(f"| {row['name']} ({d['stimulus']}, r{d['reward']}) | {d['trial']} | {d['passed']} | {s0} "
                  f"| {R.mean():.2f} | {d['wall_seconds']:.0f} |")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
