"""The analysis commands of ``bvtheory`` (attractor, check); they register on import.

``bvtheory attractor`` prints where the vehicle comes to rest; ``bvtheory check`` the verdict of
:func:`bvtheory.check`. Both take the vehicle options of ``bvtheory simulate`` and ``--json``;
``--plot FILE`` draws the attractor with sample trajectories (and, for check, the basin map).
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path
from typing import Any

from .cli import (
    add_vehicle_options,
    arguments,
    command,
    default_start_poses,
    print_json,
    trial_of,
    vehicle_from_args,
    wrote,
)

#: Default end time of the sample trajectories drawn with ``--plot`` (the basins' default).
PLOT_T_FINAL = 30.0
#: Number of sample trajectories drawn with ``--plot``.
PLOT_TRAJECTORIES = 8


def _save(fig: Any, path: str) -> Path:
    import matplotlib.pyplot as plt

    out = Path(path)
    out.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(out, dpi=120, bbox_inches="tight")
    plt.close(fig)
    wrote(out)
    return out


def _attractor_panel(veh: Any, att: Any, model: str, t_final: float, ax: Any) -> None:
    from .integrate import simulate

    poses = default_start_poses(veh.stimulus, PLOT_TRAJECTORIES)
    traj = simulate(veh, poses, t_final, model=model, on_nonfinite="flag")
    traj.plot(ax=ax, stimulus_contours=True, sources=[], label="sample trajectories")  # source: by att.plot
    att.plot(ax=ax)


def _figure(n_panels: int) -> tuple[Any, Any]:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, n_panels, figsize=(5.5 * n_panels, 5.0), squeeze=False)
    return fig, axes[0]


# --------------------------------------------------------------------------- attractor


@command("attractor", "the rest set {S = s0} of the vehicle: where it stops, facing where",
         "bvtheory attractor --connection '3.5 - s' --model two-sensor --plot attractor.png --json")
def cmd_attractor(args: argparse.Namespace) -> int:
    from .attractor import attractor

    veh = vehicle_from_args(args)
    t0 = time.perf_counter()
    att = attractor(veh, args.model)
    elapsed = time.perf_counter() - t0
    fig_path = None
    if args.plot:
        fig, (ax,) = _figure(1)
        _attractor_panel(veh, att, args.model, args.t_final, ax)
        fig_path = str(_save(fig, args.plot))
    if args.json:
        print_json({"vehicle": veh.to_dict(), "attractor": att.to_dict(), "seconds": elapsed, "figure": fig_path})
        return 0
    print(f"attractor ({args.model} model): {att.kind}")
    print(f"  s0 = {att.s0:.10g}" if att.s0 is not None else "  s0: none (F has no + to - zero crossing)")
    if att.radius is not None:
        print(f"  radius = {att.radius:.10g} (distance of the rest set from the source)")
    if len(att.points):
        print(f"  {len(att.points)} rest poses sampled ({att.method}), level residual {att.level_residual:.2g}")
    print(f"  {att.reason}")
    return 0


@arguments
def _attractor_args(p: argparse.ArgumentParser) -> None:
    from .model import MODELS

    add_vehicle_options(p)
    p.add_argument("--model", choices=sorted(MODELS), default="two-sensor")
    p.add_argument("--t-final", type=float, default=PLOT_T_FINAL,
                   help=f"end time of the sample trajectories drawn with --plot (default {PLOT_T_FINAL:g})")
    p.add_argument("--plot", metavar="FILE", help="draw the attractor with sample trajectories to FILE")


# --------------------------------------------------------------------------- check


@command("check", "verdict on the vehicle's F: positive, decreasing, zero close to the peak, basin "
         "(bv.check); exit status 0 if it passes, 1 if not",
         "bvtheory check --stimulus inverse-distance --connection F.json --basin-samples 200 "
         "--plot check.png --json")
def cmd_check(args: argparse.Namespace) -> int:
    from .checks import DEFAULT_BASIN_SAMPLES, check
    from .sampling import DEFAULT_HALF_WIDTH

    # a trial file's check settings, so that its stored verdict is reproduced (unless overridden)
    st = (trial_of(args) or {}).get("check", {}).get("settings", {})
    veh = vehicle_from_args(args, also={"region": (st.get("region_half_width"), DEFAULT_HALF_WIDTH),
                                        "basin_samples": (st.get("basin_samples"), DEFAULT_BASIN_SAMPLES),
                                        "seed": (st.get("seed"), 0), "t_final": (st.get("t_final"), None)})
    if not args.region > 0:
        raise ValueError(f"`--region` must be > 0, got {args.region}")
    if args.basin_samples < 0:
        raise ValueError(f"`--basin-samples` must be >= 0, got {args.basin_samples}")
    print("bvtheory check: proving (i)-(iii) on F"
          + (f", integrating {args.basin_samples} start poses for the basin" if args.basin_samples else "")
          + " and the local stability (its first call for a connection structure takes seconds) ...",
          file=sys.stderr)
    t0 = time.perf_counter()
    rep = check(veh, region_half_width=args.region, basin_samples=args.basin_samples, t_final=args.t_final,
                seed=args.seed, model=args.model)
    elapsed = time.perf_counter() - t0
    fig_path = None
    if args.plot:
        from .attractor import attractor

        n = 2 if rep.basins is not None else 1
        fig, axes = _figure(n)
        _attractor_panel(veh, attractor(veh, args.model), args.model,
                         args.t_final if args.t_final is not None else PLOT_T_FINAL, axes[0])
        if rep.basins is not None:
            rep.basins.plot(ax=axes[1])
        fig.suptitle(f"bv.check: {'PASSED' if rep.passed else 'FAILED'}")
        fig_path = str(_save(fig, args.plot))
    if args.json:
        print_json({**rep.to_dict(), "seconds": elapsed, "figure": fig_path})
    else:
        print(rep)
        print(f"({elapsed:.2f} s)")
    return 0 if rep.passed else 1


@arguments
def _check_args(p: argparse.ArgumentParser) -> None:
    from .checks import DEFAULT_BASIN_SAMPLES
    from .model import MODELS
    from .sampling import DEFAULT_HALF_WIDTH

    add_vehicle_options(p)
    p.add_argument("--model", choices=sorted(MODELS), default="two-sensor")
    # None: not given (a trial file's check settings, else the defaults; see cmd_check)
    p.add_argument("--region", type=float, default=None,
                   help=f"half-width of the training square around the source (default: a trial file's, else "
                        f"{DEFAULT_HALF_WIDTH:g})")
    p.add_argument("--basin-samples", type=int, default=None,
                   help="start poses for the basin condition, 0 to skip it (default: a trial file's, else "
                        f"{DEFAULT_BASIN_SAMPLES})")
    p.add_argument("--seed", type=int, default=None,
                   help="seed of the basin's start poses (default: a trial file's, else 0)")
    p.add_argument("--t-final", type=float, default=None,
                   help="end time of the basin roll-outs (default: a trial file's, else "
                        "bvtheory.basins.DEFAULT_T_FINAL = 30)")
    p.add_argument("--plot", metavar="FILE", help="draw the attractor, sample trajectories and the basin map")
