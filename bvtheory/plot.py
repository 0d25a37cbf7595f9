"""Figures in the paper's styles (Figs. 2-10). matplotlib is imported lazily, inside each function.

Every function takes an optional ``ax`` and returns the axes it drew on.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np

#: Up to this many trajectories drawn in their own colours get one legend entry each (their start);
#: more get one entry for all.
MAX_LEGEND_TRAJECTORIES = 10


def legend_below(ax: Any, **kwargs: Any) -> Any:
    """The legend under the axes (outside the data, also in a row of panels), or none when the axes
    have no labelled artists."""
    handles, labels = ax.get_legend_handles_labels()
    if not handles:
        return None
    kw = {"loc": "upper center", "bbox_to_anchor": (0.5, -0.13), "fontsize": 7, "ncol": 2,
          "frameon": False}
    kw.update(kwargs)
    return ax.legend(**kw)


def save_figure(fig: Any, path: Any, *, dpi: int = 120, **kwargs: Any) -> Any:
    """Write ``fig`` to ``path`` (its folder made if needed) and close it; returns the path.
    The format is the suffix's (matplotlib's default without one); the file is written atomically
    (:func:`bvtheory.files.atomic_write_bytes`: a crash never leaves half a figure).
    ``kwargs`` go to ``Figure.savefig`` (e.g. ``bbox_inches="tight"``)."""
    import io
    from pathlib import Path

    import matplotlib
    import matplotlib.pyplot as plt

    from .files import atomic_write_bytes

    out = Path(path)
    buf = io.BytesIO()
    try:
        fig.savefig(buf, dpi=dpi, format=out.suffix[1:].lower() or matplotlib.rcParams["savefig.format"], **kwargs)
    finally:
        plt.close(fig)
    atomic_write_bytes(out, buf.getvalue())
    return out


def figure_suffixes() -> set[str]:
    """The file suffixes :func:`save_figure` can write (matplotlib's formats: .png, .pdf, .svg, ...)."""
    from matplotlib.backend_bases import FigureCanvasBase

    return {f".{s}" for s in FigureCanvasBase.get_supported_filetypes()}


def _axes(ax: Any = None, figsize: tuple[float, float] = (5.0, 5.0)) -> Any:
    import matplotlib

    if ax is not None:
        return ax
    if matplotlib.get_backend().lower() not in ("agg", "module://matplotlib_inline.backend_inline"):
        try:
            import matplotlib.pyplot as plt
        except ImportError:  # pragma: no cover
            matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    _, ax = plt.subplots(figsize=figsize)
    return ax


def mark_sources(ax: Any, sources: Sequence[tuple[float, float]], label: str = "source") -> None:
    """The paper's red star at each source."""
    for i, (x, y) in enumerate(sources):
        ax.plot(x, y, marker="*", color="red", markersize=14, linestyle="none",
                label=label if i == 0 else None, zorder=5)


def plot_trajectories(traj: Any, ax: Any = None, *, sources: Sequence[tuple[float, float]] | None = None,
                 color: Any = None, label: str | None = None, start_marker: bool = True,
                 stimulus_contours: bool = True) -> Any:
    """Vehicle paths in the x-y plane with the source marked (paper, Figs. 2 and 4-10, left).

    Parameters
    ----------
    traj : Trajectory
        One or a batch of trajectories.
    sources : list of (x, y), optional
        Where to draw the red stars; default the vehicle's stimulus sources.
    """
    ax = _axes(ax)
    poses = traj.poses if traj.batched else traj.poses[None]
    veh = traj.vehicle
    if stimulus_contours and veh is not None:
        lo = np.nanmin(poses[..., :2], axis=(0, 1))
        hi = np.nanmax(poses[..., :2], axis=(0, 1))
        pad = 0.1 * max(float(np.max(hi - lo)), 1.0)
        gx = np.linspace(lo[0] - pad, hi[0] + pad, 120)
        gy = np.linspace(lo[1] - pad, hi[1] + pad, 120)
        xx, yy = np.meshgrid(gx, gy)
        cs = ax.contour(xx, yy, veh.stimulus(xx, yy), levels=8, colors="0.8", linewidths=0.6)
        ax.clabel(cs, fontsize=6, fmt="%.2g")
    n = len(poses)
    own_colours = color is None and n > 1
    for i, p in enumerate(poses):
        if not own_colours:
            lab = label if i == 0 else None
        elif n <= MAX_LEGEND_TRAJECTORIES:
            x0, y0, th0 = (0.0 if abs(v) < 5e-3 else v for v in p[0])   # no "-0.00", no 2e-16
            lab = f"from ({x0:.2f}, {y0:.2f}), theta0 = {th0:.2f}"
        else:
            lab = None
        ax.plot(p[:, 0], p[:, 1], color=color, lw=1.0, label=lab)
        if start_marker:
            ax.plot(p[0, 0], p[0, 1], "o", color=ax.lines[-1].get_color(), ms=3)
    if own_colours and n > MAX_LEGEND_TRAJECTORIES:
        ax.plot([], [], color="0.4", lw=1.0, label=f"{label or 'trajectories'} ({n}, one colour each)")
    if start_marker and "start positions" not in ax.get_legend_handles_labels()[1]:
        ax.plot([], [], "o", color="0.4", ms=3, linestyle="none", label="start positions")
    if sources is None and veh is not None:
        sources = veh.stimulus.sources
    if sources:
        mark_sources(ax, sources)
    ax.set_xlabel("x (stimulus length units)")
    ax.set_ylabel("y (stimulus length units)")
    ax.set_aspect("equal", adjustable="datalim")
    ax.set_title(f"{traj.model} model, {traj.method}, dt = {traj.dt:g}")
    legend_below(ax)
    return ax


def simulate_figure(traj: Any, stimulus: str, connection: str, *, rest_set: Any = None,
                    ax: Any = None) -> Any:
    """The figure of ``bvtheory simulate``: the trajectories (own colours, start positions), the rest
    set {S = s0} with its headings (when the vehicle has one), the source, and a title naming the
    stimulus, F and the integrator.

    Parameters
    ----------
    traj : Trajectory
        With its vehicle.
    stimulus, connection : str
        How the stimulus and F were given (command-line text), for the title.
    rest_set : Attractor, optional
        The vehicle's rest set (:func:`bvtheory.attractor`), drawn with its headings.
    """
    ax = plot_trajectories(traj, ax)
    att = rest_set
    if att is not None:
        plot_attractor(att, ax, sources=[], color="black")
    short = connection if len(connection) <= 40 else connection[:37] + "..."
    ax.set_title(f"S: {stimulus if len(stimulus) <= 40 else stimulus[:37] + '...'};  F: {short}\n"
                 f"{traj.model} model, {traj.method}, dt = {traj.dt:g}, t_final = {traj.t[-1]:g}", fontsize=9)
    legend_below(ax)
    return ax


def plot_connection(conns: Any, s_max: float = 4.0, ax: Any = None, *, labels: Sequence[str] | None = None,
               s_range: tuple[float, float] | None = None) -> Any:
    """F(s) curves on [0, s_max] with the zero line (paper, Figs. 2 and 4-10, right).

    Parameters
    ----------
    conns : Connection or list of Connection
    s_max : float
        S(source), drawn as a dashed vertical line.
    """
    from .connection import Connection

    ax = _axes(ax, (5.0, 3.5))
    if isinstance(conns, Connection):
        conns = [conns]
    lo, hi = s_range or (0.0, s_max)
    s = np.linspace(lo, hi, 400)
    for i, F in enumerate(conns):
        ax.plot(s, F(s), lw=1.2, label=(labels[i] if labels else None))
    ax.axhline(0.0, color="k", lw=0.6)
    ax.axvline(s_max, color="red", ls="--", lw=0.8, label="S(source)")
    ax.set_xlabel("stimulus s")
    ax.set_ylabel("F(s) (wheel speed, length units / time)")
    ax.legend(loc="best", fontsize=8)
    return ax


def plot_rewards(returns: Any, ax: Any = None, *, labels: Sequence[str] | None = None) -> Any:
    """Return against learning iteration (paper, Fig. 3)."""
    ax = _axes(ax, (5.0, 3.5))
    arr = [np.asarray(r, float) for r in (returns if np.ndim(returns[0]) else [returns])]
    for i, r in enumerate(arr):
        ax.plot(np.arange(1, r.size + 1), r, lw=1.0, label=(labels[i] if labels else None))
    ax.set_xlabel("learning iteration k")
    ax.set_ylabel("estimated return R (eq. 5)")
    if labels:
        ax.legend(loc="best", fontsize=8)
    return ax


def plot_attractor(att: Any, ax: Any = None, *, color: Any = "tab:green", label: str | None = None,
              headings: bool = True, n_arrows: int = 24, sources: Sequence[tuple[float, float]] | None = None) -> Any:
    """The rest set of an :class:`~bvtheory.Attractor`: its curves, the rest headings
    (arrows facing the source side) and the source (red star).

    Parameters
    ----------
    att : Attractor
    headings : bool
        Draw about ``n_arrows`` heading arrows spread over the points.
    sources : list of (x, y), optional
        Default the attractor's source.
    """
    ax = _axes(ax)
    lab = label if label is not None else f"rest set ({att.model}, s0 = {att.s0:.4g})" if att.s0 is not None \
        else f"no rest set ({att.model})"
    arrows = headings and len(att.points) and np.all(np.isfinite(att.headings))
    if label is None and att.s0 is not None and arrows:
        lab += ", arrows: headings at rest"
    for i, (c, closed) in enumerate(zip(att.curves, att.closed)):
        pts = np.vstack([c, c[:1]]) if closed and len(c) > 2 else c
        style = "-" if len(pts) > 1 else "o"
        ax.plot(pts[:, 0], pts[:, 1], style, color=color, lw=1.5, label=lab if i == 0 else None)
    if arrows:
        idx = np.unique(np.linspace(0, len(att.points) - 1, max(1, n_arrows)).astype(int))
        p, h = att.points[idx], att.headings[idx]
        ax.quiver(p[:, 0], p[:, 1], np.cos(h), np.sin(h), color=color, angles="xy", width=0.004,
                  scale=25, label=None)
    if not att.curves:
        ax.plot([], [], color=color, label=lab)
    mark_sources(ax, list(sources) if sources is not None else [tuple(att.source)])
    ax.set_xlabel("x (stimulus length units)")
    ax.set_ylabel("y (stimulus length units)")
    ax.set_aspect("equal", adjustable="datalim")
    ax.set_title(f"attractor: {att.kind} ({att.method})")
    legend_below(ax)
    return ax


#: Colours of the basin classes (:data:`bvtheory._basins.CLASSES`).
BASIN_COLOURS = {"attractor": "tab:green", "elsewhere": "tab:orange", "left": "tab:red",
                 "moving": "tab:blue", "nonfinite": "black"}


def plot_basins(bas: Any, ax: Any = None, *, attractor_set: bool = True, marker_size: float = 6.0) -> Any:
    """Start positions of a :class:`~bvtheory.Basins` coloured by end-state class, with the
    class fractions in the legend, the attractor set and the source (red star).

    Parameters
    ----------
    bas : Basins
    attractor_set : bool
        Also draw the rest set (:func:`plot_attractor`).
    """
    ax = _axes(ax)
    counts, frac = bas.counts, bas.fractions
    for c, colour in BASIN_COLOURS.items():
        sel = bas.labels == c
        if not np.any(sel):
            continue
        p = bas.poses0[sel]
        ax.scatter(p[:, 0], p[:, 1], s=marker_size, color=colour, label=f"{c}: {counts[c]} ({frac[c]:.1%})",
                   linewidths=0)
    if attractor_set and bas.attractor is not None and bas.attractor.curves:
        for i, cv in enumerate(bas.attractor.curves):
            ax.plot(cv[:, 0], cv[:, 1], "-" if len(cv) > 1 else "o", color="darkgreen", lw=1.2,
                    label="rest set" if i == 0 else None)
    src = bas.vehicle.stimulus.sources if bas.vehicle is not None else [tuple(bas.attractor.source)]
    mark_sources(ax, src)
    ax.set_xlabel("x0 (stimulus length units)")
    ax.set_ylabel("y0 (stimulus length units)")
    ax.set_aspect("equal", adjustable="datalim")
    ax.set_title(f"end states of {bas.n} start poses ({bas.model}, t_final = {bas.t_final:g})")
    legend_below(ax)
    return ax


#: Colours of proved basin labels (:class:`bvtheory.BasinProof`).
PROOF_COLOURS = {"reach": "tab:green", "leave": "tab:red", "unresolved": "0.75"}


def plot_basin_proof(proof: Any, axes: Any = None, *, paths: Any = None, seed: int = 0) -> Any:
    """A proved basin map: the cells in (r, alpha) and the start square in the plane coloured by
    proved label (reach green, leave red, unresolved grey), the rest circle, and a few simulated
    trajectories. Returns the two axes.

    Parameters
    ----------
    proof : BasinProof
    axes : pair of matplotlib axes, optional
    paths : ndarray (m, n, 3), optional
        Simulated trajectories to draw (``BasinProof.plot`` simulates them from the paper's
        start set), their start poses marked in the colour of their proved label.
    seed : int
        The 3000 start poses classified in the plane are drawn with seed ``seed + 1``.
    """
    import matplotlib.pyplot as plt
    from matplotlib.collections import PatchCollection
    from matplotlib.patches import Rectangle

    from .proofs._reduced_map import to_reduced
    from .sampling import sample_start_poses

    if axes is None:
        _axes(None)  # selects a usable backend
        _, axes = plt.subplots(1, 2, figsize=(11.0, 5.0))
    ax1, ax2 = axes
    names = np.array(["unresolved", "reach", "leave"])
    cols = [PROOF_COLOURS[names[v]] for v in proof.label]
    rects = [Rectangle((lo[1], lo[0]), hi[1] - lo[1], hi[0] - lo[0]) for lo, hi in zip(proof.lo, proof.hi)]
    ax1.add_collection(PatchCollection(rects, facecolor=cols, edgecolor="none"))
    ax1.set_xlim(-np.pi, np.pi)
    ax1.set_ylim(0, proof.r_max)
    ax1.set_xlabel("heading error alpha (rad)")
    ax1.set_ylabel("distance r from the source")
    if proof.target is not None:
        ax1.axhline(proof.target.z_star[0], color="darkgreen", lw=0.8)
    for s in (-proof.heading_spread, proof.heading_spread):
        ax1.axvline(s, color="k", lw=0.6, ls=":")
    fr = proof.fractions
    ax1.set_title(", ".join(f"{k} {v:.1%}" for k, v in fr.items()), fontsize=9)
    # the plane: start poses of the paper's start set at their positions, coloured by proved label
    h = proof.half_width
    src = proof.vehicle.stimulus.source
    starts = sample_start_poses(seed + 1, 3000, half_width=h, source=src, spread=proof.heading_spread)
    lab = proof.classify(starts)
    for name in names:
        sel = lab == name
        ax2.scatter(starts[sel, 0], starts[sel, 1], s=3, color=PROOF_COLOURS[name], linewidths=0,
                    label=f"{name} ({np.mean(sel):.1%} of 3000 starts)")
    if proof.target is not None:
        phi = np.linspace(0, 2 * np.pi, 200)
        rs = proof.target.z_star[0]
        ax2.plot(src[0] + rs * np.cos(phi), src[1] + rs * np.sin(phi), color="darkgreen", lw=1.2, label="rest circle")
    if paths is not None and len(paths):
        paths = np.asarray(paths, dtype=float).reshape(-1, np.shape(paths)[-2], 3)
        p0 = paths[:, 0]
        lab0 = proof.classify(p0)
        for i in range(p0.shape[0]):
            ax2.plot(paths[i, :, 0], paths[i, :, 1], lw=0.8, color="k")
            ax2.plot(*p0[i, :2], "o", ms=3, color=PROOF_COLOURS[lab0[i]], mec="k")
        z = to_reduced(paths, src)
        for i in range(min(p0.shape[0], 8)):
            ax1.plot(z[i, :, 1], z[i, :, 0], lw=0.6, color="k")
    mark_sources(ax2, proof.vehicle.stimulus.sources)
    ax2.set_xlim(src[0] - h, src[0] + h)
    ax2.set_ylim(src[1] - h, src[1] + h)
    ax2.set_aspect("equal")
    ax2.set_xlabel("x")
    ax2.set_ylabel("y")
    ax2.set_title("start poses (random headings) by proved label", fontsize=9)
    ax2.legend(loc="upper right", fontsize=7)
    return axes


#: Grid of (x, y) columns and headings per column of the pose-form figure.
POSE_PLOT_GRID = 120
POSE_PLOT_HEADINGS = 24


def plot_pose_basin_proof(proof: Any, ax: Any = None, *, paths: Any = None, curves: Any = ()) -> Any:
    """The pose form's proved basin in the plane: each (x, y) of the start square coloured by the
    share of its start headings (within ``heading_spread`` of the source direction) in proved reach
    cells (green) and proved leave cells (red); grey where neither. The rest curve(s) and a few
    simulated trajectories on top. Returns the axes.

    Parameters
    ----------
    proof : BasinProof
        With ``coordinates == "pose"``.
    ax : matplotlib axes, optional
    paths : ndarray (m, n, 3), optional
        Simulated trajectories, their start poses marked in the colour of their proved label.
    curves : sequence of ndarray (k, 2)
        The rest curve(s) (``bv.attractor(vehicle).curves``).
    """
    import matplotlib.pyplot as plt
    from matplotlib.colors import to_rgb

    from .sampling import source_direction

    if ax is None:
        _axes(None)
        _, ax = plt.subplots(figsize=(6.0, 5.5))
    h = proof.half_width
    xs, ys = proof.vehicle.stimulus.source
    g = POSE_PLOT_GRID
    u = (np.arange(g) + 0.5) / g * 2 * h - h
    X, Y = np.meshgrid(xs + u, ys + u)
    phi = source_direction(X.ravel(), Y.ravel(), (xs, ys))
    off = (np.arange(POSE_PLOT_HEADINGS) + 0.5) / POSE_PLOT_HEADINGS * 2 - 1
    th = phi[:, None] + proof.heading_spread * off[None, :]
    poses = np.column_stack([np.repeat(X.ravel(), off.size), np.repeat(Y.ravel(), off.size), th.ravel()])
    lab = proof.classify(poses).reshape(-1, off.size)
    reach, leave = np.mean(lab == "reach", axis=1), np.mean(lab == "leave", axis=1)
    cr, cl, cu = (np.array(to_rgb(PROOF_COLOURS[k])) for k in ("reach", "leave", "unresolved"))
    rgb = reach[:, None] * cr + leave[:, None] * cl + (1 - reach - leave)[:, None] * cu
    ax.imshow(rgb.reshape(g, g, 3), origin="lower", extent=(xs - h, xs + h, ys - h, ys + h), interpolation="nearest")
    for k, c in enumerate(curves or ()):
        c = np.asarray(c, float)
        ax.plot(c[:, 0], c[:, 1], color="darkgreen", lw=1.2, label="rest curve" if k == 0 else None)
    if paths is not None and len(paths):
        paths = np.asarray(paths, dtype=float).reshape(-1, np.shape(paths)[-2], 3)
        lab0 = proof.classify(paths[:, 0])
        for i in range(paths.shape[0]):
            ax.plot(paths[i, :, 0], paths[i, :, 1], lw=0.8, color="k")
            ax.plot(*paths[i, 0, :2], "o", ms=3, color=PROOF_COLOURS[lab0[i]], mec="k")
    ax.set_xlim(xs - h, xs + h)
    ax.set_ylim(ys - h, ys + h)
    ax.set_xlabel("x")
    ax.set_ylabel("y")
    ax.set_title(f"pose form, {proof.n_cells} cells: " + ", ".join(f"{k} {v:.1%}" for k, v in proof.fractions.items())
                 + " (proved shares of each point's start headings)", fontsize=8)
    if ax.get_legend_handles_labels()[0]:
        ax.legend(fontsize=7, loc="upper right")
    return ax


#: Colours of the proved stability map's answers (:class:`bvtheory.StabilityMap`).
MAP_COLOURS = {"pass": "tab:green", "fail": "tab:red", "neither": "0.75"}
#: What :func:`plot_stability_map` can show: the answers, or one per-point number on a colour scale.
MAP_QUANTITIES = ("answer", "reach", "leave", "unresolved", "seconds")


def _cell_edges(v: np.ndarray, log: bool) -> np.ndarray:
    """Edges of the cells centred on the grid values ``v`` (geometric midpoints on a log axis)."""
    w = np.log(v) if log else np.asarray(v, float)
    if w.size == 1:
        h = 0.1 if log else 0.05 * max(1.0, abs(float(w[0])))
        e = np.array([w[0] - h, w[0] + h])
    else:
        mid = (w[1:] + w[:-1]) / 2
        e = np.concatenate([[w[0] - (mid[0] - w[0])], mid, [w[-1] + (w[-1] - mid[-1])]])
    return np.exp(e) if log else e


def plot_stability_map(smap: Any, ax: Any = None, *, show: str = "answer", boundaries: bool = True) -> Any:
    """A :class:`~bvtheory.StabilityMap` over (delta/d, s0): per point the proved answer to "does at
    least ``decide`` of the start set come to rest?" (pass green, fail red, neither grey; hatched:
    no rest circle), or one proved number on a colour scale, with the closed-form local boundaries
    drawn over it. Returns the axes.

    Parameters
    ----------
    smap : StabilityMap
    show : {"answer", "reach", "leave", "unresolved", "seconds"}
    boundaries : bool
        Draw s0 = S(delta/2) (below it the two-sensor vehicle has a rest circle, locally attracting)
        and delta/d = 1/2 (the continuous model's near-source threshold: converges iff delta/d > 1/2).
    """
    from matplotlib.colors import ListedColormap
    from matplotlib.patches import Patch, Rectangle

    if show not in MAP_QUANTITIES:
        raise ValueError(f"`show` must be one of {list(MAP_QUANTITIES)}, got {show!r}")
    ax = _axes(ax, figsize=(6.0, 5.0))
    ratios, s0 = np.asarray(smap.ratio_values, float), np.asarray(smap.s0_values, float)
    log = ratios.size > 1 and ratios[-1] / ratios[0] >= 4.0
    xe, ye = _cell_edges(ratios, log), _cell_edges(s0, False)
    if show == "answer":
        code = np.select([smap.answer == a for a in MAP_COLOURS], np.arange(len(MAP_COLOURS)), -1)
        ax.pcolormesh(xe, ye, np.ma.masked_less(code, 0), cmap=ListedColormap(list(MAP_COLOURS.values())),
                      vmin=-0.5, vmax=len(MAP_COLOURS) - 0.5, edgecolors="white", linewidth=0.4)
        counts = smap.counts
        handles = [Patch(color=c, label=f"{a}: {counts[a]}") for a, c in MAP_COLOURS.items()]
        title = f"proved answer to 'reach >= {smap.decide:g}'"
    else:
        values = np.asarray(getattr(smap, show), float)
        top = 1.0 if show != "seconds" else float(np.nanmax(values)) or 1.0
        mesh = ax.pcolormesh(xe, ye, values, cmap="viridis", vmin=0.0, vmax=top, edgecolors="white", linewidth=0.4)
        ax.figure.colorbar(mesh, ax=ax, label="wall seconds" if show == "seconds" else f"proved {show} fraction")
        handles = []
        title = f"proved {show}" if show != "seconds" else "seconds per point"
    none = np.argwhere(~np.asarray(smap.rest_circle, bool))
    for i, j in none:
        ax.add_patch(Rectangle((xe[j], ye[i]), xe[j + 1] - xe[j], ye[i + 1] - ye[i], fill=False, hatch="///",
                               edgecolor="k", linewidth=0))
    if none.size:
        handles.append(Patch(facecolor="none", edgecolor="k", hatch="///", label="no rest circle"))
    if boundaries:
        r = np.geomspace(xe[0], xe[-1], 200) if log else np.linspace(xe[0], xe[-1], 200)
        (line,) = ax.plot(r, smap.rest_boundary(r), color="k", lw=1.4,
                          label="s0 = S(delta/2): rest circle below (locally attracting)")
        handles.append(line)
        if xe[0] < 0.5 < xe[-1]:
            handles.append(ax.axvline(0.5, color="k", lw=1.2, ls="--",
                                      label="delta/d = 1/2: continuous model converges at the source iff right"))
    if log:
        ax.set_xscale("log")
        ax.set_xticks(ratios, [f"{v:.3g}" for v in ratios], rotation=90, fontsize=7)
        ax.minorticks_off()
    ax.set_xlim(xe[0], xe[-1])
    ax.set_ylim(ye[0], ye[-1])
    ax.set_xlabel(f"delta/d (d = {smap.d:g}, delta = ratio x d)")
    ax.set_ylabel("s0 (F(s) = s0 - s)")
    ax.set_title(f"{title}, {smap.shape[0]} x {smap.shape[1]} points", fontsize=9)
    if handles:
        ax.legend(handles=handles, loc="upper center", bbox_to_anchor=(0.5, -0.16), fontsize=7, ncol=2,
                  frameon=False)
    return ax
