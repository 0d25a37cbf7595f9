"""The analysis commands of ``bvtheory`` (attractor, check, prove-basin, verify-certificate),
listed in :data:`COMMANDS` for the entry module :mod:`bvtheory.cli`.

``bvtheory attractor`` prints where the vehicle comes to rest; ``bvtheory check`` the verdict of
:func:`bvtheory.check`. Both take the vehicle options of ``bvtheory simulate`` and ``--json``;
``--plot FILE`` draws the attractor with sample trajectories (and, for check, the basin map).
``bvtheory prove-basin`` runs :func:`bvtheory.prove_basin` and writes its certificate;
``bvtheory verify-certificate`` re-checks one with the independent checker
(:func:`bvtheory.verify_certificate`): exit status 0 valid, 1 invalid, 2 unreadable.
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path
from typing import Any

from ._validate import shown
from .cli_common import (
    add_output,
    add_vehicle_options,
    command,
    default_start_poses,
    print_json,
    progress_line,
    say_from_trial,
    trial_of,
    vehicle_from_args,
    wrote,
)

#: Default end time of the sample trajectories drawn with ``--plot`` (the basins' default).
PLOT_T_FINAL = 30.0
#: Number of sample trajectories drawn with ``--plot``.
PLOT_TRAJECTORIES = 8


def _figure_of(out: Any) -> Any:
    """The figure of what a ``.plot()`` returned (axes, an array or tuple of axes, or a figure)."""
    if hasattr(out, "savefig"):
        return out
    if hasattr(out, "figure"):
        return out.figure
    import numpy as np

    return np.ravel(np.asarray(out, dtype=object))[0].figure


def _save(fig: Any, path: str) -> Path:
    from .plot import save_figure

    out = save_figure(fig, path, dpi=120, bbox_inches="tight")
    wrote(out)
    return Path(out)


def _attractor_panel(veh: Any, att: Any, model: str, t_final: float, ax: Any) -> None:
    from .integrate import simulate

    poses = default_start_poses(veh.stimulus, PLOT_TRAJECTORIES)
    traj = simulate(veh, poses, t_final, model=model, on_nonfinite="flag")
    traj.plot(ax=ax, stimulus_contours=True, sources=[], color="tab:blue",   # source: by att.plot
              label=f"{len(poses)} sample trajectories, t = 0-{t_final:g}")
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
    from ._attractor import attractor

    veh = vehicle_from_args(args)
    t0 = time.perf_counter()
    with progress_line("bvtheory attractor: searching the rest set", enabled=None if not args.json else False):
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
    if veh.has_connection:
        print(f"  s0 = {att.s0:.10g}" if att.s0 is not None else "  s0: none (F has no + to - zero crossing)")
    else:
        print("  a policy of both readings: its rest poses (v_L = v_R = 0) and circles about the source")
    if att.radius is not None:
        print(f"  radius = {att.radius:.10g} (distance of the rest set from the source)")
    if len(att.points):
        print(f"  {len(att.points)} rest poses sampled ({att.method}), level residual {att.level_residual:.2g}")
    for f in getattr(att, "fixed_points", ()):
        what = "rest pose" if f.rest else f"circle, v = {f.speed:.6g}"
        ev = ", ".join(f"{z.real:.6g}{z.imag:+.3g}j" if z.imag else f"{z.real:.6g}" for z in f.eigenvalues)
        print(f"  {f.form:5s} {what}: r = {f.r:.10g}, alpha = {f.alpha:.6g}, {f.kind} (eigenvalues {ev})")
    print(f"  {att.reason}")
    return 0


@cmd_attractor.options
def _attractor_args(p: argparse.ArgumentParser) -> None:
    from .model import MODELS

    add_vehicle_options(p)
    p.add_argument("--model", choices=sorted(MODELS), default="two-sensor")
    p.add_argument("--t-final", type=float, default=PLOT_T_FINAL,
                   help=f"end time of the sample trajectories drawn with --plot (default {PLOT_T_FINAL:g})")
    add_output(p, "--plot", "figure", metavar="FILE",
               help="draw the attractor with sample trajectories to FILE (its format by the suffix)")


# --------------------------------------------------------------------------- check


@command("check", "verdict on the vehicle's F: positive, decreasing, zero close to the peak, basin "
         "(bv.check); exit status 0 if it passes, 1 if not",
         "bvtheory check --stimulus inverse-distance --connection F.json --basin-samples 200 "
         "--plot check.png --json")
def cmd_check(args: argparse.Namespace) -> int:
    from .checks import (
        DEFAULT_BASIN_SAMPLES,
        PROOF_MAX_CELLS,
        PROOF_RESOLUTION,
        _check_arguments,
        check,
        stored_settings,
    )
    from .sampling import DEFAULT_HALF_WIDTH

    # a trial file's check settings, so that its stored verdict is reproduced (unless overridden);
    # every stored field is validated first (stored_settings): a file may not break or switch off a condition
    st = _stored_check_settings(trial_of(args), args, stored_settings)
    veh = vehicle_from_args(args, also={"region": (st.get("region_half_width"), DEFAULT_HALF_WIDTH),
                                        "basin_samples": (st.get("basin_samples"), DEFAULT_BASIN_SAMPLES),
                                        "seed": (st.get("seed"), 0), "t_final": (st.get("t_final"), None),
                                        "model": (st.get("model"), "two-sensor"), "basin": (st.get("basin"), "auto"),
                                        "basin_resolution": (st.get("basin_resolution"), PROOF_RESOLUTION),
                                        "basin_max_cells": (st.get("basin_max_cells"),
                                                                 PROOF_MAX_CELLS)}, say=False)
    # bv.check's own refusals (arguments, sizes), before any other line
    try:
        _check_arguments(veh, args.region, args.basin_samples, args.t_final, args.seed, args.model, args.basin,
                         args.basin_resolution, args.basin_max_cells)
    except ValueError as exc:
        if not args._taken:
            raise
        raise type(exc)(f"{exc} (from trial file {args.connection}: {', '.join(args._taken)})") from None
    say_from_trial(args, args._taken)
    if not veh.has_connection:
        print("bvtheory check: a policy of both readings: finding its rest poses and circles"
              + (f", integrating {args.basin_samples} start poses for the basin"
                 if args.basin_samples and args.basin != "proof" else "") + " ...", file=sys.stderr)
    else:
        print("bvtheory check: proving (i)-(iii) on F"
              + (f", proving the basin ({args.basin_resolution}^2 base cells refined where the 90% question is open, "
                 f"at most {args.basin_max_cells} cells)" if args.basin_samples and args.basin != "sample" else "")
              + (f", integrating {args.basin_samples} start poses for the basin"
                 if args.basin_samples and args.basin != "proof" else "")
              + " and the local stability (its first call for a connection structure takes seconds) ...",
              file=sys.stderr)
    t0 = time.perf_counter()
    with progress_line("bvtheory check: working", enabled=None if not args.json else False):
        rep = check(veh, region_half_width=args.region, basin_samples=args.basin_samples, t_final=args.t_final,
                    seed=args.seed, model=args.model, basin=args.basin,
                    basin_resolution=args.basin_resolution, basin_max_cells=args.basin_max_cells)
        rep.stability  # noqa: B018  (computed on first access: inside the progress line)
    elapsed = time.perf_counter() - t0
    fig_path = None
    if args.plot:
        from ._attractor import attractor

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


#: The check options a trial file's stored settings fill (option -> setting name).
_STORED = {"region": "region_half_width", "basin_samples": "basin_samples", "seed": "seed", "t_final": "t_final",
           "model": "model", "basin": "basin", "basin_resolution": "basin_resolution",
           "basin_max_cells": "basin_max_cells"}


def _stored_check_settings(trial: dict | None, args: argparse.Namespace, validate: Any) -> dict:
    """The stored check's settings of a trial file, without those the options override, validated
    by ``validate`` (:func:`bvtheory.checks.stored_settings`); {} without a trial or a stored check."""
    if not trial or "check" not in trial:
        return {}
    stored = trial["check"]
    where = f"trial file {args.connection}"
    if not isinstance(stored, dict):
        raise ValueError(f"{where}: field 'check' must be the stored bv.check report (an object), got "
                         f"{shown(stored):.60}")
    settings = stored.get("settings", {})
    if isinstance(settings, dict):   # what the command line sets is not taken from the file
        given = {name for option, name in _STORED.items() if getattr(args, option) is not None}
        settings = {k: v for k, v in settings.items() if k not in given}
    return dict(validate(settings, where=f"{where}, stored check"))


@cmd_check.options
def _check_args(p: argparse.ArgumentParser) -> None:
    from .checks import DEFAULT_BASIN_SAMPLES
    from .model import MODELS
    from .sampling import DEFAULT_HALF_WIDTH

    add_vehicle_options(p)
    # None: not given (a trial file's check settings, else the defaults; see cmd_check)
    p.add_argument("--model", choices=sorted(MODELS), default=None,
                   help="model of the attractor and the basin (default: a trial file's, else two-sensor)")
    p.add_argument("--region", type=float, default=None,
                   help=f"half-width of the training square around the source (default: a trial file's, else "
                        f"{DEFAULT_HALF_WIDTH:g})")
    p.add_argument("--basin-samples", type=int, default=None,
                   help="start poses for the basin condition, 0 to skip it (default: a trial file's, else "
                        f"{DEFAULT_BASIN_SAMPLES})")
    p.add_argument("--seed", type=int, default=None,
                   help="seed of the basin's start poses (default: a trial file's, else 0)")
    p.add_argument("--t-final", type=float, default=None,
                   help="end time of the basin roll-outs (default: a trial file's, else until the poses settle, "
                        "in chunks of 30, at most 300)")
    add_output(p, "--plot", "figure", metavar="FILE",
               help="draw the attractor, sample trajectories and the basin map to FILE (its format by the suffix)")
    from .checks import BASIN_MODES, PROOF_MAX_CELLS, PROOF_RESOLUTION

    p.add_argument("--basin", choices=BASIN_MODES, default=None,
                   help="how the basin condition is decided: by the proof where it settles it, else by the "
                        "sample (auto, the default unless a trial file says otherwise); by the proof alone (proof); "
                        "by the sample alone (sample)")
    p.add_argument("--basin-resolution", type=int, default=None,
                   help=f"base grid per side of the basin proof (default: a trial file's, else "
                        f"{PROOF_RESOLUTION})")
    p.add_argument("--basin-max-cells", type=int, default=None,
                   help="cell budget of the basin proof (cells pushed in all; default: a trial file's, else "
                        f"{PROOF_MAX_CELLS})")


# --------------------------------------------------------------------------- prove-basin


@command("prove-basin", "prove which start poses reach the rest circle and which leave (bv.prove_basin), "
         "and write the certificate", "bvtheory prove-basin --connection F.json --resolution 96 "
         "--certificate c.json --plot proof.png --json")
def cmd_prove_basin(args: argparse.Namespace) -> int:
    from .checks import proof_resolution
    from .proofs import DEFAULT_POSE_RESOLUTION, DEFAULT_RESOLUTION, prove_basin

    veh = vehicle_from_args(args)
    coords = args.coordinates
    if coords == "auto":
        coords = "r-alpha" if veh.stimulus.is_radial else "pose"
    if coords == "pose":
        n = DEFAULT_POSE_RESOLUTION[0] if args.resolution is None else args.resolution
        grid = f"{n}^3 grid in (x, y, theta)"
    else:
        n = DEFAULT_RESOLUTION[0] if args.resolution is None else args.resolution
        grid = f"{n} x {n} base grid in (r, alpha), refined where unresolved"
    proof_resolution(n, coords)   # the prover's own rule, before any work
    print(f"bvtheory prove-basin: enclosing the images of a {grid} and labelling it (seconds to minutes) ...",
          file=sys.stderr)
    t0 = time.perf_counter()
    extra = {} if args.decide is None else {"decide": args.decide}
    proof = prove_basin(veh, half_width=args.region, resolution=n, t_max=args.t_max, coordinates=coords, **extra)
    elapsed = time.perf_counter() - t0
    cert = None
    if args.certificate:
        from .files import certificate_paths

        cert = str(proof.save(args.certificate))
        wrote(cert)
        wrote(certificate_paths(cert)[1])
    fig_path = None
    if args.plot:
        import matplotlib

        matplotlib.use("Agg")
        fig_path = str(_save(_figure_of(proof.plot()), args.plot))
    if args.json:
        print_json({**proof.to_dict(), "seconds": elapsed, "certificate": cert, "figure": fig_path})
        return 0
    print(proof)
    print(f"  proved: reach {proof.reach:.4f}, leave {proof.leave:.4f}, unresolved {proof.unresolved:.4f} "
          f"of the start set (square of half-width {args.region:g}, headings within 90 degrees)")
    if cert:
        print(f"  certificate: {cert} (re-check with `bvtheory verify-certificate {cert} --all`)")
    print(f"({elapsed:.2f} s)")
    return 0


@cmd_prove_basin.options
def _prove_basin_args(p: argparse.ArgumentParser) -> None:
    from .proofs import DEFAULT_POSE_RESOLUTION, DEFAULT_RESOLUTION, DEFAULT_T_MAX
    from .sampling import DEFAULT_HALF_WIDTH

    res = int(DEFAULT_RESOLUTION[0])
    add_vehicle_options(p)
    p.add_argument("--resolution", type=int, default=None,
                   help=f"base grid cells per side (default {res} for r-alpha, {DEFAULT_POSE_RESOLUTION[0]} for pose)")
    p.add_argument("--coordinates", choices=("auto", "r-alpha", "pose"), default="auto",
                   help="r-alpha: the exact 2-D map of a radial stimulus; pose: 3-D cells over (x, y, theta), for "
                        "any stimulus, coarser; auto (default): r-alpha if the stimulus is radial, else pose")
    p.add_argument("--region", type=float, default=DEFAULT_HALF_WIDTH,
                   help=f"half-width of the start square around the source (default {DEFAULT_HALF_WIDTH:g})")
    p.add_argument("--t-max", type=float, default=DEFAULT_T_MAX,
                   help=f"longest time one graph edge spans (default {DEFAULT_T_MAX:g})")
    p.add_argument("--decide", type=float, default=None, metavar="THRESHOLD",
                   help="stop as soon as reach >= THRESHOLD or 1 - leave < THRESHOLD is proved (r-alpha only; "
                        "default: refine until at most 1%% of the start set is unresolved)")
    add_output(p, "--certificate", "certificate", metavar="FILE",
               help="write the certificate: its JSON to FILE and its arrays beside it, FILE with the suffix .npz "
                    "(c.json -> c.npz); FILE must be a new or regular file in an existing folder, not *.npz")
    add_output(p, "--plot", "figure", metavar="FILE", help="draw the proved map to FILE (its format by the suffix)")


# --------------------------------------------------------------------------- verify-certificate


@command("verify-certificate", "re-verify a basin certificate independently of the prover (its own map and "
         "arithmetic; every labelled cell by default); exit status 0 valid, 1 invalid, 2 unreadable, 3 a sample "
         "without failure (not a proof)",
         "bvtheory verify-certificate c.json --json")
def cmd_verify_certificate(args: argparse.Namespace) -> int:
    from .certificates import EXIT_STATUS, verify_certificate
    from .certificates._format_v2 import read_json

    if args.sample is not None and args.sample < 0:
        raise ValueError(f"`--sample` must be an integer >= 0, got {args.sample}")
    if args.seed < 0:
        raise ValueError(f"`--seed` must be an integer >= 0, got {args.seed}")
    read_json(Path(args.file))  # an unreadable file is one error line, before any progress
    sample = None if args.all else args.sample
    what = "every labelled cell" if sample is None else f"a random sample of {sample} labelled cells"
    print(f"bvtheory verify-certificate: re-deriving the claims of {what}, the graph, the target and the "
          "fractions ...", file=sys.stderr)
    res = verify_certificate(args.file, sample=sample, seed=args.seed)
    if args.json:
        print_json(res.to_dict())
    else:
        print(res)
    return EXIT_STATUS[res.verdict]


@cmd_verify_certificate.options
def _verify_args(p: argparse.ArgumentParser) -> None:
    p.add_argument("file", metavar="FILE", help="the certificate (JSON; its NPZ beside it)")
    p.add_argument("--all", action="store_true", help="re-derive every labelled cell's claims (the default)")
    p.add_argument("--sample", type=int, default=None, metavar="N",
                   help="re-derive only N random labelled cells' claims: a spot check, never VALID (exit status 3 "
                        "when it finds no failure)")
    p.add_argument("--seed", type=int, default=0, help="seed of the sample (default 0)")


#: The analysis commands, in the order of ``bvtheory --help`` (joined into :data:`bvtheory.cli.COMMANDS`).
COMMANDS = (cmd_attractor, cmd_check, cmd_prove_basin, cmd_verify_certificate)
