# Source of notebooks/02-stability.ipynb: edit this file, then run `python -m notebooks.build 02`.

# %% [markdown]
# # 02 · Where the vehicle stops, and whether it gets there
#
# For a chosen connection $F(s)$ this notebook computes
#
# 1. the **attractor set** $\{S(\mathbf{x}) = s_0\}$, where $s_0$ is the zero crossing of $F$, and the
#    **equilibria** of both models with their Jacobian eigenvalues (`bv.attractor`, `bv.equilibria`);
# 2. the **local stability conditions** near the source (`bv.local_stability`): the threshold
#    $\delta/d = 1/2$ and the oscillation threshold, each shown by a phase portrait (distance vs
#    relative heading) and trajectories on both sides;
# 3. **basins of attraction**: start positions coloured by where the vehicle ends (`bv.basins`);
# 4. an **interactive** explorer (sliders for $\delta/d$, $s_0$ and the stimulus), which draws static
#    figures when there is no widget front end (as in the test suite's headless execution).
# 5. **proved basins** of a linear and a learned controller (`bv.prove_basin`), re-checked by the
#    independent certificate checker;
# 6. a **proved stability map** over $(\delta/d, s_0)$ (`bv.proved_stability_map`): where the 90%
#    basin question is proved, refuted, or neither, beside the local conditions of section 2.
#
# Positions are in the stimulus's length units, times in the paper's time units. Relative heading
# $\varphi$ is the angle from the direction to the source to the heading: $\varphi = 0$ faces the
# source.

# %%
import json
import os
import tempfile
import warnings
from pathlib import Path

import matplotlib.pyplot as plt
import numpy as np

import bvtheory as bv
import bvtheory.plot as bvplot

#: Figure resolution: small PNGs keep the committed notebooks light.
plt.rcParams.update({"figure.dpi": 80, "savefig.dpi": 80, "figure.figsize": (6.0, 4.0)})
#: The notebook builder and the tests set BVTHEORY_STATIC=1: no widget front end is present.
STATIC = os.environ.get("BVTHEORY_STATIC") == "1"



def legend(ax, **kwargs):
    """ax.legend without repeated labels (several helpers mark the same source)."""
    handles, labels = ax.get_legend_handles_labels()
    unique = dict(zip(labels, handles))
    ax.legend(list(unique.values()), list(unique.keys()), **kwargs)


S = bv.inverse_square()  # g0 = 4, eta = 0.25 (paper, section 3.1)
D = 0.2  # wheelbase d (length units); delta is set through delta/d below

# %% [markdown]
# ## 1 · Attractor sets and equilibria
#
# Take the inverse-square stimulus and the linear connection $F(s) = 3.5 - s$: the vehicle moves
# while the reading is below $s_0 = 3.5$. The continuous model (eq. 1) rests on the circle
# $S = s_0$ facing the source, radius $r_0 = \sqrt{(g_0/s_0 - 1)/\eta}$; the two-sensor model rests
# only where *both* sensors read $s_0$, a circle of radius $\sqrt{r_0^2 - \delta^2/4}$.

# %%
F = bv.linear(s0=3.5)
veh = bv.Vehicle(S, F, delta=D, d=D)
atts = {m: bv.attractor(veh, model=m) for m in ("continuous", "two-sensor")}
for m, att in atts.items():
    print(f"{m:>10}: kind {att.kind}, s0 = {att.s0:.6g}, radius = {att.radius:.6f}, method {att.method}")
    print(f"            {att.reason}")
r0 = np.sqrt((S.peak / F.s0 - 1.0) / 0.25)
print(f"hand values: r0 = {r0:.6f}, two-sensor sqrt(r0^2 - delta^2/4) = {np.sqrt(r0**2 - D**2 / 4):.6f}")
assert abs(atts["continuous"].radius - r0) < 1e-9
assert abs(atts["two-sensor"].radius - np.sqrt(r0**2 - D**2 / 4)) < 1e-9

# %%
rng = np.random.default_rng(0)
poses0 = bv.sample_start_poses(rng, 12, half_width=3.0)
fig, axes = plt.subplots(1, 2, figsize=(10, 4.8))
for ax, (m, att) in zip(axes, atts.items()):
    tr = bv.simulate(veh, poses0, 40.0, model=m)
    bvplot.plot_trajectories(tr, ax=ax, color="0.55", label="trajectories (dot: start)", stimulus_contours=False)
    att.plot(ax=ax, label=f"attractor S = s0 = {att.s0:g} (arrows: rest heading)")
    ax.set_xlim(-3.3, 3.3)
    ax.set_ylim(-3.3, 3.3)
    ax.set_aspect("equal", adjustable="box")
    ax.set_xlabel("x (length units)")
    ax.set_ylabel("y (length units)")
    ax.set_title(f"{m} model, F(s) = 3.5 - s, delta = d = {D}")
    legend(ax, loc="upper right", fontsize=7)
plt.tight_layout()
plt.show()

# %% [markdown]
# The equilibria with their Jacobians: along the rest set one eigenvalue is 0 (the set is a curve
# of equilibria); the others, transverse to it, decide whether it attracts. Facing the source the
# continuous model's transverse eigenvalues are $-|\nabla G|$ and $-(\delta/d)|\nabla G|$
# ($G = F\circ S$, $|\nabla G| = |F'(s_0)||\nabla S| = 2k\eta r_0 s_0^2/g_0$ for $F = k(s_0 - s)$): attracting.
# Facing away they change sign: repelling. Here $\delta/d = 1$, so the two coincide.

# %%
def fmt_eig(v, digits=4):
    """A real or complex eigenvalue as short text (no '-0')."""
    v = complex(v)
    re, im = round(v.real, digits) + 0.0, round(v.imag, digits) + 0.0
    return f"{re:+.{digits}f}" + (f"{im:+.{digits}f}i" if im else "")


for m in ("continuous", "two-sensor"):
    for eq in bv.equilibria(veh, model=m):
        ev = ", ".join(fmt_eig(v) for v in eq.eigenvalues)
        print(f"{m:>10} {eq.set_kind:>18} at pose {np.round(eq.pose, 4).tolist()}: {eq.kind:>14}; "
              f"eigenvalues {ev}")
grad_G = 2 * 1.0 * 0.25 * r0 * F.s0**2 / S.peak  # |F'(s0)| |grad S(r0)| = 2 k eta r0 s0^2 / g0
facing = [eq for eq in bv.equilibria(veh, model="continuous") if eq.kind == "attracting"][0]
print(f"hand value: |grad G| = 2 k eta r0 s0^2 / g0 = {grad_G:.6f}")
assert np.allclose(np.sort(facing.eigenvalues.real), [-grad_G, -grad_G, 0.0], atol=1e-9)

# %% [markdown]
# With $F(s) = 4 - s$ the zero crossing is the peak $S(0) = 4$: the continuous model's rest set is
# the source itself, with every heading, and there every eigenvalue of the Jacobian is **zero** (it
# is nilpotent: only the heading responds, to the lateral offset) — the linear test says nothing
# (paper, section 2). The two-sensor model has no rest pose at all: its two sensors cannot
# both read the maximum.

# %%
F4 = bv.linear(s0=4.0)
veh4 = bv.Vehicle(S, F4, delta=D, d=D)
for m in ("continuous", "two-sensor"):
    att = bv.attractor(veh4, model=m)
    print(f"{m:>10}: kind {att.kind}. {att.reason}")
for eq in bv.equilibria(veh4, model="continuous"):
    print(f"continuous equilibrium at {np.round(eq.pose, 4).tolist()}: {eq.kind}; eigenvalues "
          f"{[fmt_eig(v, 12) for v in eq.eigenvalues]}; Jacobian\n{np.round(eq.jacobian, 12) + 0.0}")

# %% [markdown]
# ## 2 · Local stability near the source
#
# With $F(S(0)) = 0$ the linearisation is zero, so `bv.local_stability` works with distance and
# relative heading instead (see its docstring for the derivation): with $q = 2\delta/d$ and $\rho$ the
# ratio of the stimulus's curvatures across and along the approach axis, the vehicle
# **converges** iff $\delta/d > 1/2$, **escapes** iff $\delta/d < 1/2$, and **oscillates** about its
# approach axis iff $(q - 1)^2 < 4q(\rho - 1)$. The conditions and the quantities it used:

# %%
for ratio in (0.4, 0.6):
    loc = bv.local_stability(bv.Vehicle(S, F4, delta=ratio * D, d=D))
    print(f"delta/d = {ratio}: verdict {loc.verdict!r}. {loc.reason}")
print("conditions:")
for name, cond in loc.conditions.items():
    print(f"  {name}: {cond}")

# %% [markdown]
# ### The threshold $\delta/d = 1/2$: phase portraits
#
# For a radial stimulus the continuous model reduces to two variables, the distance $r$ to the
# source and the relative heading $\varphi$. The arrows are the model's own right-hand side
# (`Model.numpy_rhs`) at poses $(r, 0, \pi + \varphi)$, turned into $(\dot r, \dot\varphi)$ by the
# chain rule; the coloured curves are simulated trajectories from $r = 2$ with several headings.
# Below the threshold the heading turns away from the source as it gets close (trajectories run
# off to $\varphi = \pm\pi$ and out); above it $\varphi$ settles and $r \to 0$.

# %%
def polar_field(vehicle, model, r, phi):
    """(r', phi') of ``model`` at distance r and relative heading phi (radial stimulus at the origin)."""
    mdl = bv.model_of(vehicle, model)
    poses = np.stack([r, np.zeros_like(r), np.pi + phi], axis=-1)
    f = mdl.numpy_rhs(poses, vehicle.params)
    x, y = poses[..., 0], poses[..., 1]
    rdot = (x * f[..., 0] + y * f[..., 1]) / r
    bearing_dot = (x * f[..., 1] - y * f[..., 0]) / r**2
    return rdot, f[..., 2] - bearing_dot


def to_polar(poses):
    """(r, phi) of poses (..., 3) about the origin; phi wrapped to (-pi, pi]."""
    x, y, th = poses[..., 0], poses[..., 1], poses[..., 2]
    return np.hypot(x, y), np.angle(np.exp(1j * (th - np.arctan2(y, x) - np.pi)))


phi0 = np.linspace(-2.6, 2.6, 9)
starts = np.column_stack([2.0 * np.ones_like(phi0), np.zeros_like(phi0), np.pi + phi0])
fig, axes = plt.subplots(1, 2, figsize=(11, 4.3))
for ax, ratio in zip(axes, (0.4, 0.6)):
    v = bv.Vehicle(S, F4, delta=ratio * D, d=D)
    u, P = np.meshgrid(np.linspace(np.log(1e-3), np.log(4.0), 80), np.linspace(-np.pi, np.pi, 80))
    rdot, phidot = polar_field(v, "continuous", np.exp(u), P)
    ax.streamplot(u, P, rdot / np.exp(u), phidot, density=0.9, color="0.7", linewidth=0.6, arrowsize=0.8)
    tr = bv.simulate(v, starts, 400.0, model="continuous", method="rk4", dt=0.05, on_nonfinite="flag")
    r, phi = to_polar(tr.poses)
    for i in range(len(phi0)):
        keep = r[i] < 4.0
        ax.plot(np.log(r[i][keep]), phi[i][keep], lw=1.2)
    ax.axhline(0.0, color="k", lw=0.5)
    ax.set_xlim(np.log(1e-3), np.log(4.0))
    ax.set_ylim(-np.pi, np.pi)
    ticks = [1e-3, 1e-2, 1e-1, 1.0]
    ax.set_xticks(np.log(ticks), [f"{t:g}" for t in ticks])
    ax.set_xlabel("distance to source r (length units, log scale)")
    ax.set_ylabel("relative heading phi (rad; 0 = facing source)")
    verdict = bv.local_stability(v).verdict
    ax.set_title(f"delta/d = {ratio}: {verdict} (F = 4 - s, continuous model)")
axes[0].plot([], [], color="0.7", label="flow of eq. 1")
axes[0].plot([], [], color="tab:blue", label="simulated trajectories")
axes[0].legend(loc="lower left", fontsize=7)
plt.tight_layout()
plt.show()

# %% [markdown]
# The same threshold in the plane: start poses near the source from the paper's sampler (square of
# half-width 1.5, headings within $\pm 90°$ of the source direction), simulated for 200 time units.
# Below the threshold most vehicles overshoot, turn away and leave; above it most close in (the
# titles count them).

# %%
poses0 = bv.sample_start_poses(np.random.default_rng(1), 12, half_width=1.5)
fig, axes = plt.subplots(1, 2, figsize=(10, 4.8))
for ax, ratio in zip(axes, (0.4, 0.6)):
    v = bv.Vehicle(S, F4, delta=ratio * D, d=D)
    tr = bv.simulate(v, poses0, 200.0, model="continuous", method="rk4", dt=0.05, on_nonfinite="flag")
    bvplot.plot_trajectories(tr, ax=ax, label="trajectories (dot: start)", stimulus_contours=False)
    near, gone = np.mean(tr.distance_to()[:, -1] < 0.05), np.mean(tr.distance_to()[:, -1] > 3.0)
    ax.set_xlim(-4, 4)
    ax.set_ylim(-4, 4)
    ax.set_aspect("equal", adjustable="box")
    ax.set_xlabel("x (length units)")
    ax.set_ylabel("y (length units)")
    ax.set_title(f"delta/d = {ratio}: at t = 200, {near:.0%} within 0.05 of the source, {gone:.0%} beyond 3",
                 fontsize=9)
    ax.legend(loc="upper right", fontsize=7)
plt.tight_layout()
plt.show()

# %% [markdown]
# ### The oscillation threshold
#
# Make the stimulus anisotropic, $S = 4/(1 + 0.25(x^2 + c\,y^2))$: the curvature across the $x$ axis
# is $c$ times the curvature along it, and the vehicle approaches along the flatter $x$ axis, so
# $\rho = c$. With $\delta/d = 1$ ($q = 2$) the condition $(q-1)^2 < 4q(\rho - 1)$ reads $c > 9/8$.
# The lateral offset $y/r$ against the distance shows it: below the threshold it decays without
# changing sign, above it swings across the axis, more often the larger $c$.

# %%
cs = (1.05, 1.5, 3.0)
fig, (ax1, ax2) = plt.subplots(1, 2, figsize=(11, 4.3))
for c in cs:
    Sc = bv.Stimulus.from_expr(f"4/(1 + 0.25*(x**2 + {c}*y**2))")
    v = bv.Vehicle(Sc, F4, delta=D, d=D)
    loc = bv.local_stability(v)
    tr = bv.simulate(v, [2.0, 0.5, np.pi], 2000.0, model="continuous", method="cvodes", dt=0.25)
    x, y = tr.poses[:, 0], tr.poses[:, 1]
    r = np.hypot(x, y)
    crossings = int(np.sum(np.diff(np.sign(y)) != 0))
    lab = f"c = {c}: {loc.verdict} ({crossings} axis crossings)"
    ax1.plot(x, y, label=lab)
    ax2.semilogx(r, y / r, label=lab)
    print(lab, "|", loc.reason)
bvplot.mark_sources(ax1, [(0.0, 0.0)])
ax1.set_xlabel("x (length units)")
ax1.set_ylabel("y (length units)")
ax1.set_title("approach to the source, delta/d = 1")
ax1.legend(fontsize=7)
ax2.axhline(0.0, color="k", lw=0.5)
ax2.invert_xaxis()
ax2.set_xlabel("distance to source r (length units, log scale, decreasing)")
ax2.set_ylabel("lateral offset y / r")
ax2.set_title("threshold c = 9/8 (q = 2)")
ax2.legend(fontsize=7)
plt.tight_layout()
plt.show()

# %% [markdown]
# ## 3 · Basins of attraction
#
# `bv.basins` simulates start poses in one batch with the two-sensor model (the paper's Euler,
# $dt = 0.05$) and classifies each end state: on the attractor, elsewhere at rest, left the region,
# still moving. First the paper's sampler (positions uniform in the square $|x|, |y| \le 5$,
# headings within $\pm 90°$ of the source direction), for $F(s) = 3.5 - s$ with $\delta/d = 1$, and
# for a vehicle 3b ($F$ increasing, $F(s) = 0.5 + s/4$), which turns away from the source. The
# fractions come with 95% Wilson intervals. With $\delta/d = 1$ about 30% of the paper's start poses
# leave: the vehicle turns too slowly. That is why bvtheory's default wheelbase is $d = 0.05$
# ($\delta/d = 4$, `bvtheory.vehicle.DEFAULT_D`), with which nearly every start reaches the attractor.

# %%
vehicles = {"3a: F = 3.5 - s, delta = d = 0.2": veh,
            "3a: F = 3.5 - s, bvtheory's default delta = 0.2, d = 0.05": bv.Vehicle(S, F),
            "3b: F = 0.5 + s/4, delta = d = 0.2": bv.Vehicle(S, bv.Connection.from_expr("0.5 + s/4"), delta=D, d=D)}
for name, v in vehicles.items():
    bas = bv.basins(v, n=1000, seed=0)
    row = ", ".join(f"{k} {f:.1%} [{bas.intervals[k][0]:.1%}, {bas.intervals[k][1]:.1%}]"
                    for k, f in bas.fractions.items() if f > 0)
    print(f"{name}: {row}")

# %% [markdown]
# The sampled headings mix in every map of start *positions*, so the map below fixes the start
# heading relative to the source direction, $\varphi_0$, and colours a grid of start positions by
# class: a basin of attraction is a region of one colour. Facing the source the vehicle reaches the
# rest set from everywhere in the square; starting at a large angle it must turn before it runs out
# of the region, and far from the source, where the gradient is weak, it does not. This is why the
# paper's $\pm 90°$ sampler sees "left" end states even for a good $F$.

# %%
grid = np.linspace(-5.0, 5.0, 41)
gx, gy = np.meshgrid(grid, grid)
fig, axes = plt.subplots(1, 3, figsize=(13.5, 4.6))
for ax, phi_deg in zip(axes, (0, 60, 85)):
    theta0 = bv.source_direction(gx.ravel(), gy.ravel()) + np.radians(phi_deg)
    p0 = np.column_stack([gx.ravel(), gy.ravel(), theta0])
    bas = bv.basins(veh, poses0=p0)
    bas.plot(ax=ax, marker_size=12)
    ax.set_xlim(-5.5, 5.5)
    ax.set_ylim(-5.5, 5.5)
    ax.set_aspect("equal", adjustable="box")
    ax.set_xlabel("start x0 (length units)")
    ax.set_ylabel("start y0 (length units)")
    ax.set_title(f"start heading {phi_deg} deg off the source direction", fontsize=9)
    legend(ax, loc="upper right", fontsize=7)
fig.suptitle("Basins of the two-sensor vehicle, F = 3.5 - s, delta/d = 1 (t_final = 30)", fontsize=10)
plt.tight_layout()
plt.show()

# %% [markdown]
# ## 4 · Explore: $\delta/d$, $s_0$ and the stimulus
#
# `explore` draws, for one setting of $F(s) = s_0 - s$, trajectories of both models from the paper's
# start poses with the two-sensor attractor set, and the local-stability verdict of the continuous
# model. With a widget front end (Jupyter with ipywidgets) the next cell shows sliders; without one
# (a headless execution, or a viewer of the committed notebook) it draws the figure for three
# settings. Note the middle one: with $s_0 = S(0)$ the continuous model converges to the source,
# but the two-sensor vehicle has no rest pose and loops through the source again and again; the
# terms eq. 1 neglects decide what happens at the source itself.

# %%
STIMULI = {"inverse-square": bv.inverse_square(), "inverse-distance": bv.inverse_distance()}
START = bv.sample_start_poses(np.random.default_rng(2), 12, half_width=4.0)


def explore(delta_over_d=1.0, s0=3.5, stimulus="inverse-square", ax=None):
    """Trajectories, attractor and verdict for F(s) = s0 - s, d = 0.2, delta = (delta/d) d (on ``ax``
    if given, else in a new figure that is shown)."""
    v = bv.Vehicle(STIMULI[stimulus], bv.linear(s0=s0), delta=delta_over_d * D, d=D)
    tr = bv.simulate(v, START, 60.0, model="two-sensor", on_nonfinite="flag")
    tr_c = bv.simulate(v, START, 60.0, model="continuous", on_nonfinite="flag")
    att = bv.attractor(v, model="two-sensor")
    loc = bv.local_stability(v, model="continuous")
    own = ax is None
    if own:
        _, ax = plt.subplots(figsize=(5.2, 5.0))
    bvplot.plot_trajectories(tr, ax=ax, color="0.5", label="two-sensor model (eqs. 2-3; dot: start)",
                        stimulus_contours=False)
    for i, p in enumerate(tr_c.poses):
        ax.plot(p[:, 0], p[:, 1], "--", color="tab:blue", lw=0.7, label="continuous model (eq. 1)" if i == 0 else None)
    if att.kind != "none":
        att.plot(ax=ax, label=f"attractor S = s0 = {s0:g}")
    ax.set_xlim(-5, 5)
    ax.set_ylim(-5, 5)
    ax.set_aspect("equal", adjustable="box")
    ax.set_xlabel("x (length units)")
    ax.set_ylabel("y (length units)")
    ax.set_title(f"{stimulus}, delta/d = {delta_over_d:g}, s0 = {s0:g}\n"
                 f"continuous model near the rest set: {loc.verdict}", fontsize=9)
    legend(ax, loc="upper right", fontsize=7)
    if own:
        plt.show()


# %%
try:
    import ipywidgets as widgets
except ImportError:  # the notebook still runs, statically
    widgets = None

try:
    from IPython import get_ipython
    in_kernel = getattr(get_ipython(), "kernel", None) is not None
except ImportError:
    in_kernel = False
# BVTHEORY_WIDGETS=1 builds the sliders even without a kernel (the tests run this branch that way)
in_kernel = in_kernel or os.environ.get("BVTHEORY_WIDGETS") == "1"

if widgets is not None and in_kernel and not STATIC:
    widgets.interact(
        explore, ax=widgets.fixed(None),
        delta_over_d=widgets.FloatSlider(value=1.0, min=0.1, max=2.0, step=0.05, description="delta/d"),
        s0=widgets.FloatSlider(value=3.5, min=2.5, max=4.0, step=0.05, description="s0"),
        stimulus=widgets.Dropdown(options=list(STIMULI), value="inverse-square", description="stimulus"))
else:
    print("no widget front end (BVTHEORY_STATIC=1, no kernel or no ipywidgets): static figures instead")
    settings = ({"delta_over_d": 0.4, "s0": 4.0}, {"delta_over_d": 1.0, "s0": 4.0},
                {"delta_over_d": 1.0, "s0": 3.0, "stimulus": "inverse-distance"})
    fig, axes = plt.subplots(1, len(settings), figsize=(5.0 * len(settings), 5.0))
    for ax, setting in zip(axes, settings):
        explore(**setting, ax=ax)
    plt.tight_layout()
    plt.show()

# %% [markdown]
# ## 5 · Proved basins: a linear and a learned controller
#
# Sections 3 and 4 *sample* start poses. `bv.prove_basin` *proves* which start poses of the
# two-sensor vehicle (the paper's Euler map, $dt = 0.05$) reach the rest circle and which leave:
# for a radial stimulus the vehicle is exactly a map of $(r, \alpha)$ (distance, heading error),
# every cell of a grid over $(r, \alpha)$ gets an interval enclosure of its image, a neighbourhood of
# the rest point is proved trapping and contracting, and the cell graph is labelled **reach**
# (every orbit enters that neighbourhood), **leave** (every orbit leaves the region) or
# **unresolved**. The fractions are of the paper's start set (square of half-width 5, headings
# within 90 degrees of the source direction). The certificate is re-checked below by the
# independent checker (`bv.verify_certificate`: its own map of the vehicle and its own arithmetic,
# every labelled cell; docs/certificates.md). The learned controller is a
# valid-by-construction network learned with reward 3 on the inverse-distance stimulus
# (`docs/results/learners/noise-sweep.json`, noise-free, trial 0); the linear one is $F = 3 - s$ on the
# same stimulus. Plane panels: start positions facing the source coloured by their proved label,
# with simulated trajectories. What the coarse proof leaves unresolved is shown as such: a finer
# grid (or a better enclosure of the learned network) is what resolves it, never a guess.

# %%
#: Grids of the proofs (base cells in r and alpha; unresolved cells are refined where the answer can
#: still change, unless `refine=()`: the base grid alone). Coarse for the learned network, to keep
#: the notebook fast (seconds of CPU each).
PROOF_SETTINGS = ({"resolution": 32}, {"resolution": 32, "refine": ()})

# the repository's docs/ beside the package (the notebook may run from any folder)
DOCS = Path(bv.__file__).resolve().parents[1] / "docs"
sweep = json.loads((DOCS / "results" / "learners" / "noise-sweep.json").read_text())
learned = next(t for t in sweep["trials"] if t["sigma"] == 0.0 and t["success"])
geometry = {"delta": sweep["config"]["delta"], "d": sweep["config"]["d"]}
controllers = {
    "linear F = 3 - s": bv.Vehicle(bv.inverse_distance(), bv.linear(s0=3.0), **geometry),
    f"learned ({learned['family']}, reward {learned['reward']})":
        bv.Vehicle(bv.get_stimulus(learned["stimulus"]), bv.connection_from_dict(learned["connection"]), **geometry),
}
with warnings.catch_warnings():  # the interval backend's unbounded ends (overflow to inf) are expected
    warnings.simplefilter("ignore", RuntimeWarning)
    proofs = {name: bv.prove_basin(v, **kw) for (name, v), kw in zip(controllers.items(), PROOF_SETTINGS)}
fig, axes = plt.subplots(2, 2, figsize=(10.0, 9.0))
for row, (name, pr) in zip(axes, proofs.items()):
    pr.plot(axes=row, trajectories=8)
    row[0].set_title(f"{name}: " + row[0].get_title(), fontsize=9)
    print(f"{name}: {pr}")
plt.tight_layout()
plt.show()

# %% [markdown]
# The sampled fraction reaching the rest set (`bv.basins`, 400 start poses) must lie within the
# proved bounds [reach, 1 - leave], and the certificate must pass the independent checker:

# %%
with tempfile.TemporaryDirectory() as tmp:
    for name, pr in proofs.items():
        sampled = bv.basins(pr.vehicle, n=400, seed=0).fractions["attractor"]
        check = bv.verify_certificate(pr.save(Path(tmp) / "c.json"))
        print(f"{name}: proved reach {pr.reach:.3f} <= sampled {sampled:.3f} <= 1 - leave {1 - pr.leave:.3f}; "
              f"certificate {check.verdict.upper()} ({sum(check.checked.values())} labelled cells re-checked)")

# %% [markdown]
# ## 6 · A proved stability map over $(\delta/d, s_0)$
#
# Section 2's local conditions, for $F(s) = s_0 - s$ and this radial stimulus, in closed form:
#
# * the two-sensor vehicle rests where both sensors read $s_0$ facing the source, so it has a rest
#   circle iff $s_0 < S(\delta/2)$ (the level circle must be wider than the sensor pair), and that
#   circle is then locally attracting ($F'(s_0) = -1 < 0$: both normal eigenvalues negative);
# * the continuous model's rest circle attracts for every $s_0 < S(0)$; at the source itself it
#   converges iff $\delta/d > 1/2$.
#
# They say nothing about *how much* of the start set gets there. `bv.proved_stability_map` proves,
# at every point of an 11 x 11 grid of $(\delta/d, s_0)$ ($d = 0.2$, $\delta = (\delta/d)\,d$), the
# question `bv.check` asks of a basin: **pass**, reach $\ge 0.9$ proved (at least 90% of the paper's
# start set provably comes to rest); **fail**, $1 - \text{leave} < 0.9$ proved (more than 10% provably
# leaves); **neither**, not settled within the prover's budget. Each point is one
# `bv.prove_basin(vehicle, decide=0.9)`, stopping as soon as its answer is settled. The points run in
# worker processes through the executor the learning grid uses (`bvtheory.parallel`: joblib here;
# `scheduler="tcp://host:8786"` sends a larger map to a Dask cluster unchanged, with the same result).

# %%
MAP_S0 = np.array([*np.arange(1.5, 3.8, 0.25), 3.95])  # 11 zero crossings s0 of F
MAP_RATIOS = np.geomspace(0.25, 8.0, 11)  # 11 values of delta/d, a factor sqrt(2) apart
# BVTHEORY_MAP_STRIDE=k keeps every k-th value of both (the tests' quick run of this notebook)
MAP_STRIDE = int(os.environ.get("BVTHEORY_MAP_STRIDE", "1"))
MAP_S0, MAP_RATIOS = MAP_S0[::MAP_STRIDE], MAP_RATIOS[::MAP_STRIDE]
MAP_WORKERS = 2  # worker processes (at most the CPUs this process may use)
smap = bv.proved_stability_map(S, MAP_S0, MAP_RATIOS, d=D, decide=0.9, n_jobs=MAP_WORKERS, progress=False)
load = os.getloadavg()[0]
print(f"{smap.shape[0]} x {smap.shape[1]} points: {smap.wall_seconds:.0f} s wall with {smap.workers} worker "
      f"processes on {os.cpu_count()} CPUs (load average {load:.1f} at the end; {smap.seconds.sum():.0f} s in the "
      f"workers, median {np.median(smap.seconds):.1f} s per point)")
print("answers:", smap.counts)
fig, axes = plt.subplots(1, 2, figsize=(12.0, 5.8))
smap.plot(ax=axes[0])
smap.plot(ax=axes[1], show="reach")
plt.tight_layout()
plt.show()

# %% [markdown]
# The local verdicts beside the proved answers, point by point; per $s_0$, the smallest $\delta/d$
# of the grid from which on every point with a rest circle is a proved pass; and what the
# "neither" points are:

# %%
for model, verdicts in (("two-sensor", smap.local), ("continuous", smap.local_continuous)):
    for verdict in np.unique(verdicts):
        sel = verdicts == verdict
        print(f"local verdict ({model} model) {verdict:>9} at {sel.sum():3d} points: proved "
              + ", ".join(f"{a} {np.sum(smap.answer[sel] == a)}" for a in ("pass", "fail", "neither")))
print()
for i, s0 in enumerate(smap.s0_values):
    rest = np.flatnonzero(smap.rest_circle[i])  # a rest circle for delta/d up to the curve
    passed = smap.answer[i, rest] == "pass"
    first = next((k for k in range(len(rest)) if np.all(passed[k:])), len(rest))
    top = smap.ratio_values[rest[-1]]
    where = "no proved pass" if first == len(rest) else \
        f"proved pass for delta/d in [{smap.ratio_values[rest[first]]:.3g}, {top:.3g}]"
    below = smap.answer[i, rest[:first]]
    print(f"s0 = {s0:.2f}: rest circle for delta/d <= {top:.3g}; {where}; proved fail at "
          f"{np.sum(below == 'fail')} of the {below.size} delta/d below")
print()
for i, j in zip(*np.nonzero(smap.answer == "neither")):
    sampled = bv.basins(smap.vehicle(i, j), n=400, seed=0).fractions  # sampled, for comparison only
    print(f"neither at s0 = {smap.s0_values[i]:.2f}, delta/d = {smap.ratio_values[j]:.3g} (rest circle: "
          f"{bool(smap.rest_circle[i, j])}): {smap.stop[i, j]}; sampled: "
          + ", ".join(f"{k} {v:.0%}" for k, v in sampled.items() if v > 0))

# %% [markdown]
# What the map shows. Below the black curve $s_0 = S(\delta/2)$ every point is locally attracting,
# in both models, yet the 90% question is *refuted* over the whole left part of the map: there the
# vehicle turns too slowly and more than 10% of the start poses provably leave. It is a proved pass
# only to the right of a boundary that the local analysis does not see, and that moves right as the
# rest circle moves closer to the source (from $\delta/d \approx 0.7$ at $s_0 = 1.5$ to about 2.8 at
# $s_0 = 3.75$, and none at $s_0 = 3.95$, whose rest circle exists only up to $\delta/d = 2$: the
# table above); the near-source threshold $\delta/d = 1/2$ (dashed) lies well
# inside the refuted region. Local stability is necessary for the basin, not sufficient. Every
# "neither" of this map lies above the curve, where there is no rest circle: no point there can pass,
# and the prover, having no target and no start cell it can prove to leave after its first two
# rounds, stops without an answer (sampling, printed above for comparison, puts most of those
# starts beyond $r = 10$ by the end of its horizon). The same map, timed with 1 and 2 workers side by side, is
# `python -m benchmarks.stability_map` (docs/stability-map.md).
