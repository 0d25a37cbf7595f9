# Source of notebooks/01-model.ipynb: edit this file, then run `python -m notebooks.build 01`.

# %% [markdown]
# # 01 · The model of Braitenberg vehicle 3a
#
# This notebook follows section 2 of *Reinforcement Learning for Bio-Inspired Target Seeking*:
#
# 1. the vehicle (Fig. 1): two sensors a distance $\delta$ apart, two wheels a wheelbase $d$ apart,
#    each sensor driving the wheel on its own side through the connection $F(s)$;
# 2. the **two-sensor model** (eqs. 2-3), the model the paper simulates;
# 3. the **continuous model** (eq. 1), *derived* here from the two-sensor model by expanding it in
#    $\delta$ (`bv.derive_continuous`), not typed in;
# 4. a trajectory of each model, and their difference shrinking like $\delta^2$.
#
# Every equation below is printed from the one symbolic model in `bvtheory/model.py`; every
# trajectory is integrated by CasADi code generated from it. Lengths are in the stimulus's
# arbitrary length units, times in the paper's arbitrary time units.

# %%
import matplotlib.pyplot as plt
import numpy as np
import sympy as sp
from IPython.display import Math, display

import bvtheory as bv
import bvtheory.plot as bvplot
from bvtheory.model import DELTA, STATE, THETA, X, Y, sensor_positions

#: Figure resolution: small PNGs keep the committed notebooks light.
plt.rcParams.update({"figure.dpi": 80, "savefig.dpi": 80, "figure.figsize": (6.0, 4.0)})

# %% [markdown]
# ## 1 · The vehicle
#
# The pose is $(x, y, \theta)$: the midpoint $\mathbf{x}$ between the sensors and the heading $\theta$
# from the $x$ axis. $\hat e_p = (-\sin\theta, \cos\theta)$ points to the vehicle's left; the right
# and left sensors sit at $\mathbf{x}_{r,l} = \mathbf{x} \mp \frac{\delta}{2}\hat e_p$ (section 2.1).
# The sketch places the sensors with `bvtheory.model.sensor_positions`, the same expressions the
# model uses; the wheels are drawn a wheelbase $d$ apart behind them.

# %%
sensors = sp.lambdify((*STATE, DELTA), [list(p) for p in sensor_positions()])
S = bv.inverse_square()  # S = g0 / (1 + eta r^2), g0 = 4, eta = 0.25 (section 3.1)
pose = np.array([2.2, -1.2, 2.3])
delta, d = 0.8, 0.6  # exaggerated for the sketch (the defaults are delta = 0.2, d = 0.05)
(xr, yr), (xl, yl) = sensors(*pose, delta)
e_h = np.array([np.cos(pose[2]), np.sin(pose[2])])  # heading
e_p = np.array([-np.sin(pose[2]), np.cos(pose[2])])  # to the left
mid = pose[:2]

fig, ax = plt.subplots(figsize=(5.5, 4.5))
gx, gy = np.meshgrid(np.linspace(-1, 4, 200), np.linspace(-3, 1.5, 200))
cs = ax.contourf(gx, gy, S(gx, gy), levels=12, cmap="YlOrBr")
fig.colorbar(cs, ax=ax, label="stimulus S(x, y)")
bvplot.mark_sources(ax, S.sources)
body = mid - 0.35 * e_h  # the axle, behind the sensors
for side in (-1, 1):
    w = body + side * d / 2 * e_p
    ax.plot(*np.array([w - 0.18 * e_h, w + 0.18 * e_h]).T, color="k", lw=5, solid_capstyle="butt")
ax.plot(*np.array([body - d / 2 * e_p, body + d / 2 * e_p]).T, color="k", lw=1)
ax.plot(*np.array([body, mid]).T, color="k", lw=1)
ax.plot([xr], [yr], "o", color="tab:blue", ms=8, label="right sensor $x_r$ (drives right wheel)")
ax.plot([xl], [yl], "o", color="tab:green", ms=8, label="left sensor $x_l$ (drives left wheel)")
ax.plot(*mid, "k+", ms=10, label="pose $(x, y)$: sensor midpoint")
ax.annotate("", mid + 0.9 * e_h, mid, arrowprops={"arrowstyle": "->", "color": "k"})
ax.annotate("", mid + 0.7 * e_p, mid, arrowprops={"arrowstyle": "->", "color": "0.4"})
ax.text(*(mid + 0.95 * e_h), r"heading $\theta$", fontsize=9)
ax.text(*(mid + 0.75 * e_p + [0.05, 0.1]), r"$\hat e_p$ (left)", fontsize=9)
ax.set_aspect("equal")
ax.set_xlabel("x (length units)")
ax.set_ylabel("y (length units)")
ax.set_title(f"Vehicle 3a (Fig. 1): delta = {delta}, d = {d}")
ax.legend(loc="lower left", fontsize=7)
plt.show()

# %% [markdown]
# ## 2 · The two-sensor model (eqs. 2-3)
#
# The wheel speeds are the connection of the readings, $v_{r,l} = F(S(\mathbf{x}_{r,l}))$, so
# $v = (v_r + v_l)/2$, $\omega = (v_r - v_l)/d$ and $(\dot x, \dot y, \dot\theta) = (v\cos\theta,
# v\sin\theta, \omega)$. In an undefined stimulus $S$ and connection $F$:

# %%
display(Math(bv.two_sensor().latex()))

# %% [markdown]
# ## 3 · Deriving the continuous model (eq. 1)
#
# Write $G = F\circ S$. Taylor's theorem at the midpoint with offset $h = \mp\frac{\delta}{2}\hat e_p$
# gives $G(\mathbf{x}+h) = \sum_k \frac{1}{k!}(h\cdot\nabla)^k G(\mathbf{x})$. In $v$ the odd powers of
# $\delta$ cancel, in $\omega$ the even ones. `bv.derive_continuous()` carries out the expansion and
# returns the coefficient of every power $\delta^k$, $k = 0..3$:

# %%
der = bv.derive_continuous()
rows = [rf"v:&\quad \delta^{k}:\; {sp.latex(c)}" for k, c in enumerate(der.speed)]
rows += [rf"\omega:&\quad \delta^{k}:\; {sp.latex(c)}" for k, c in enumerate(der.turn_rate)]
display(Math(r"\begin{aligned}" + r"\\".join(rows) + r"\end{aligned}"))
assert der.speed[1] == 0 and der.turn_rate[0] == 0 and der.turn_rate[2] == 0

# %% [markdown]
# Keeping the leading term of the speed ($\delta^0$) and of the turning rate ($\delta^1$) is the
# paper's eq. 1. The first neglected terms are the $\delta^2$ term of $v$,
# $\frac{\delta^2}{8}\hat e_p^T D^2 G\,\hat e_p$, and the $\delta^3$ term of $\omega$. With $G = F\circ S$
# substituted, `bv.continuous()` reads

# %%
display(Math(bv.continuous().latex()))

# %% [markdown]
# which is the paper's
# $\dot\theta = -\frac{\delta}{d}\nabla_{\mathbf{x}}F(S(\mathbf{x}))\cdot\hat e_p$ with
# $\hat e_p = (-\sin\theta, \cos\theta)$ written out. An independent check on a concrete vehicle:
# sympy's own derivative of the two-sensor turning rate in $\delta$ at $\delta = 0$ must equal the
# derived eq. 1 divided by $\delta$, and the two speeds must agree at $\delta = 0$.

# %%
veh_check = bv.Vehicle(bv.inverse_distance(), bv.Connection.from_expr("4 - s + 0.3*sin(s)"))
ts, co = bv.two_sensor(veh_check), bv.continuous(veh_check)
rng = np.random.default_rng(7)
for xv, yv, tv in rng.uniform(-2.0, 2.0, size=(3, 3)):
    at = {X: xv, Y: yv, THETA: tv, bv.model.D: 0.7}
    w1 = float(sp.diff(ts.turn_rate, DELTA).subs(DELTA, 0).subs(at))
    w_eq1 = float((co.turn_rate / DELTA).subs(at))
    v0, v_eq1 = float(ts.speed.subs({**at, DELTA: 0})), float(co.speed.subs(at))
    print(f"pose ({xv:+.2f}, {yv:+.2f}, {tv:+.2f}): d(omega)/d(delta) = {w1:+.12f}, eq. 1: {w_eq1:+.12f};"
          f" v(delta=0) = {v0:.12f}, eq. 1: {v_eq1:.12f}")
    assert abs(w1 - w_eq1) < 1e-10 and abs(v0 - v_eq1) < 1e-10

# %% [markdown]
# For a concrete vehicle, the paper's inverse-square stimulus with $g_0 = 4$, $\eta = 0.25$ and the
# linear connection $F(s) = 3.5 - s$ (zero at $s_0 = 3.5$, the zero crossing of most of the paper's
# learned networks), eq. 1 becomes

# %%
F = bv.linear(s0=3.5)
display(Math(bv.continuous(bv.Vehicle(S, F)).latex()))

# %% [markdown]
# ## 4 · One trajectory of each model
#
# The same start poses integrated with both models, with the paper's integrator (Euler,
# $dt = 0.05$), with $\delta = d = 0.4$, twice the default $\delta$. At this scale the two panels are hard to
# tell apart (the largest distance between them is printed below). The vehicles stop on the
# attractor set $S(\mathbf{x}) = s_0 = 3.5$, the circle of radius $\sqrt{(g_0/s_0 - 1)/\eta} = 0.76$
# (dotted).

# %%
poses0 = np.array([[4.0, 1.0, 2.5], [-3.5, 3.0, -0.3], [1.0, -4.5, 1.2], [-4.0, -2.0, 0.9]])
veh = bv.Vehicle(S, F, delta=0.4, d=0.4)
t_final = 30.0
trajs = {m: bv.simulate(veh, poses0, t_final, model=m, method="euler", dt=bv.PAPER_DT)
         for m in ("two-sensor", "continuous")}
r0 = np.sqrt((S.peak / F.s0 - 1.0) / 0.25)  # S(r0) = s0 for S = g0 / (1 + eta r^2)
fig, axes = plt.subplots(1, 2, figsize=(10, 4.8))
for ax, (name, tr) in zip(axes, trajs.items()):
    bvplot.plot_trajectories(tr, ax=ax, label="trajectories (dot: start)")
    ax.add_patch(plt.Circle((0, 0), r0, fill=False, ls=":", color="k", label="attractor S = s0"))
    ax.set_xlabel("x (length units)")
    ax.set_ylabel("y (length units)")
    ax.set_title(f"{name} model (eq. {'2-3' if name == 'two-sensor' else '1'}), delta = d = 0.4")
    ax.set_xlim(-5, 5)
    ax.set_ylim(-5, 4)
    ax.set_aspect("equal", adjustable="box")
    ax.legend(loc="upper right", fontsize=7)
plt.tight_layout()
plt.show()
gap = np.hypot(*(trajs["two-sensor"].poses[..., :2] - trajs["continuous"].poses[..., :2]).transpose(2, 0, 1))
print(f"largest distance between the two models' positions over t <= {t_final:g}: {gap.max():.3f} length units")

# %% [markdown]
# ## 5 · The difference shrinks like $\delta^2$
#
# Eq. 1 drops terms of order $\delta^2$ in the speed and $\delta^3$ in the turning rate, so, with
# $\delta/d$ held at 1 (which keeps eq. 1's turning rate fixed), the gap between the two models'
# trajectories should shrink like $\delta^2$. RK4 with $dt = 0.01$ makes the integration error
# negligible next to the model gap; the slope of $\log(\text{gap})$ against $\log\delta$ is measured.

# %%
deltas = np.array([0.4, 0.2, 0.1, 0.05, 0.025])
t_gap = 10.0
gaps, curves = [], []
for dl in deltas:
    v = bv.Vehicle(S, F, delta=dl, d=dl)
    a = bv.simulate(v, poses0, t_gap, model="two-sensor", method="rk4", dt=0.01)
    b = bv.simulate(v, poses0, t_gap, model="continuous", method="rk4", dt=0.01)
    dist = np.hypot(a.poses[..., 0] - b.poses[..., 0], a.poses[..., 1] - b.poses[..., 1]).max(axis=0)
    curves.append((a.t, dist))
    gaps.append(dist.max())
gaps = np.array(gaps)
slope, intercept = np.polyfit(np.log(deltas), np.log(gaps), 1)

fig, (ax1, ax2) = plt.subplots(1, 2, figsize=(10, 4))
for dl, (t, dist) in zip(deltas, curves):
    ax1.semilogy(t[1:], dist[1:], label=f"delta = d = {dl:g}")
ax1.set_xlabel("time t (time units)")
ax1.set_ylabel("max distance between models (length units)")
ax1.set_title("gap over time (4 start poses)")
ax1.legend(fontsize=7)
ax2.loglog(deltas, gaps, "o", label="measured: max gap, t <= 10")
ax2.loglog(deltas, np.exp(intercept) * deltas**slope, "-", label=f"fit: slope {slope:.2f}")
ax2.loglog(deltas, gaps[0] * (deltas / deltas[0]) ** 2, ":", color="k", label="reference slope 2")
ax2.set_xticks(deltas, [f"{dl:g}" for dl in deltas])
ax2.xaxis.set_minor_formatter(plt.NullFormatter())
ax2.set_xlabel("sensor separation delta (length units), d = delta")
ax2.set_ylabel("max gap (length units)")
ax2.set_title("two-sensor vs continuous model")
ax2.legend(fontsize=7)
plt.tight_layout()
plt.show()
print("delta:", deltas.tolist())
print("gap:  ", np.round(gaps, 6).tolist())
print(f"measured slope of log(gap) vs log(delta): {slope:.3f}")
assert 1.8 < slope < 2.2, slope

# %% [markdown]
# The measured slope is 2 to within a few per cent: the continuous model is a second-order
# approximation of the simulated one, and at the default $\delta = 0.2$ (with $d = \delta$) the two differ by less
# than a hundredth of a length unit over ten time units from these start poses. Eq. 1 is therefore a sound basis for the
# stability analysis of notebook 02, while the learner (notebook 03) simulates eqs. 2-3 as the paper
# does.
