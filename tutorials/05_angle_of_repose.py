# ---
# jupyter:
#   jupytext:
#     formats: py:percent,ipynb
#     text_representation:
#       extension: .py
#       format_name: percent
# ---

# %% [markdown]
# # 5. The angle of repose
#
# The paper's experiment, end to end (Gallas and Sokolowski, Figs. 3-4): pour dimers into a box with
# rough walls (tutorial 4), **remove the right wall**, let the grains flow out onto the long rough
# floor until they are at rest again, and measure the slope of the pile that stays leaning on the left
# wall. The measurement:
#
# 1. divide the base into about 100 equal bins and take the surface height $h(x)$ above each bin
#    centre $x_b$, the top of the highest disk over it:
#    $h(x_b) = \max_s \big(y_s + \sqrt{r_s^2 - (x_b - x_s)^2}\big) - y_{floor}$;
# 2. fit a least-squares line $h = a + m x$ to the sloping part, and report
#    $\alpha = \arctan|m|$ with its standard error $\sigma_\alpha = \sigma_m/(1 + m^2)$;
# 3. the paper's rough "geometrical" estimate, its eq. (2): $\tan\alpha = h/b$, with $h$ the height
#    next to the wall and $b$ the length of the base of the pile.
#
# `granular.experiments.runs.run_repose(scene, seed)` does all of it and returns a JSON-ready dict. We
# run it on `PaperScene().quick()`, 60 dimers with $e = 0.6\,\sigma$ in a box 10 σ wide on a floor
# 50 σ long. `GRANULAR_FAST=1` runs 40 grains in a box 8 σ wide, with a looser rest threshold and a
# coarser time step (`dt_fraction=0.06`: $\omega_0\Delta t \approx 0.19$, still ten times inside the
# stability limit of velocity Verlet; see tutorial 2) so that CI finishes in seconds.

# %%
import math
import os

import numpy as np

from granular.analysis import fit_angle, geometric_angle, surface_profile
from granular.experiments import run_repose
from granular.experiments.presets import PaperScene

FAST = os.environ.get("GRANULAR_FAST") == "1"

if FAST:
    scene = PaperScene().quick().with_(n_grains=40, box_width=8.0, floor_length=40.0,
                                       rest_threshold=1e-3, dt_fraction=0.06)
else:
    scene = PaperScene().quick().with_(observe_time=60.0)   # keep watching 60 sqrt(sigma/g) after rest
print(scene)

# %% [markdown]
# ## When is a pile at rest?
#
# Both stages stop by the same rule (`granular.protocols.RestCriterion`): every
# $2\sqrt{\sigma/g}$ of simulated time the mean kinetic energy per grain is measured in units of
# $m g \sigma$,
#
# $$ \kappa = \frac{E_{kin}/N}{m\,g\,\sigma}, $$
#
# and the stage ends once $\kappa$ stayed below `rest_threshold` for 3 checks in a row (or after
# `max_time`, and then the report says it did not settle). Grains that roll off the end of the floor
# would fall forever and keep $\kappa$ high; they are frozen and counted as `escaped`.
#
# Why this matters with the paper's law: its shear force
# $f_t = -\operatorname{sign}(v_t)\min(\gamma_s m |v_t|, \mu|f_n|)$ is **viscous** below the
# Coulomb cap. There is no tangential spring, so no *static* friction: a tangential load $F$ is only
# balanced by a sliding velocity, $F = \gamma_s m v_t$ per contact. A dimer lying flat on a smooth
# incline of angle $\theta$ touches it with both disks and cannot roll; while neither contact reaches
# the Coulomb cap, the downhill pull is balanced when $2\gamma_s m v_t = m g\sin\theta$: the dimer
# never stops, it slides steadily at
#
# $$ v_t = \frac{g\sin\theta}{2\gamma_s}, \qquad \kappa = \frac{v_t^2}{2 g\sigma} . $$
#
# We check it with a one-grain simulation on a smooth `FlatWall`, tilting gravity instead of the wall.
# On a steeper incline the friction torque (the forces act below the centre of mass) unloads the
# uphill disk until it reaches its cap $\mu f_n$, and the dimer slides faster than the formula.

# %%
from granular import Dimer, FlatWall, Simulation

s = scene.sigma
slide = {}
for theta in (5.0, 10.0):
    th = math.radians(theta)
    one = Simulation(law=scene.law(), walls=[FlatWall((-1.0, 0.0), (1.0, 0.0), name="incline")],
                     gravity=(scene.gravity * math.sin(th), -scene.gravity * math.cos(th)))
    one.add_grains(Dimer(scene.elongation * s, diameter=s, mass=scene.mass), positions=[[0.0, 0.5 * s]])
    one.run(until=0.02)                                       # 40 relaxation times 1/(2 gamma_s)
    v_formula = scene.gravity * math.sin(th) / (2 * scene.shear_dissipation)
    slide[theta] = (one.state.v[0, 0], v_formula)
    print(f"{theta:4.0f} degrees: v = {one.state.v[0, 0] * 1e3:.4f} mm/s (formula {v_formula * 1e3:.4f}), "
          f"kappa = {one.state.v[0, 0] ** 2 / (2 * scene.gravity * s):.1e}, rest threshold {scene.rest_threshold:g}")
assert abs(slide[5.0][0] / slide[5.0][1] - 1) < 1e-6          # viscous sliding, exactly as derived
assert slide[10.0][0] > slide[10.0][1]                         # one contact capped: faster
assert slide[5.0][0] ** 2 / (2 * scene.gravity * s) < scene.rest_threshold   # sliding, yet 'at rest'

# %% [markdown]
# A grain that slides like this for ever can have a $\kappa$ below the rest threshold: the criterion
# cannot tell slow creep from rest. Only geometry (the rough floor, grains wedged between
# neighbours) holds a grain still. So a pile **creeps**, and its angle depends on when it is called
# static. With `observe_time` the experiment keeps running after the rest criterion fired and keeps
# measuring the angle; the full mode does that.

# %% [markdown]
# ## The run

# %%
result = run_repose(scene, seed=1)
sim = result.pop("_sim")                     # the live Simulation (the rest of the dict is JSON-ready)
tu = result["time_unit"]
for stage in ("pour", "removal"):
    r = result[stage]
    print(f"{stage:8s}: settled={r['completed']}, {r['sim_time'] / tu:6.1f} sqrt(sigma/g) simulated, "
          f"{r['steps']} steps, {r['wall_time']:.1f} s wall time {r['message']}")
print(f"grains that fell off the floor: {result['escaped']}; box filled to {result['box']['fill_height']:.2f} "
      f"sigma before the wall was removed")
lsq = result["angle"]["lsq"]
print(f"angle of repose (LSQ): {lsq['angle']:.2f} +- {lsq['stderr']:.2f} deg over x = "
      f"{lsq['region'][0]:.1f} .. {lsq['region'][1]:.1f} sigma (R^2 = {lsq['r_squared']:.3f})")
print(f"geometric angle, eq. (2): {result['angle']['geometric']:.2f} deg")
assert result["pour"]["completed"] and result["removal"]["completed"]
assert 3.0 < lsq["angle"] < 45.0 and lsq["stderr"] > 0

# %% [markdown]
# The removal of the wall, seen on a taller column (100 dimers in a box 6 σ wide, made by
# `python docs/figures/make_animations.py`): the grains pour out of the open side and spread along the
# floor until a heap leaning on the left wall is left.
#
# ![A column of dimers collapses when the right wall is removed](../docs/figures/column_collapse.gif)

# %% [markdown]
# ## The measurement, by hand
#
# What `run_repose` measured, redone with the analysis functions on the final state, so that every
# step is visible. The base starts at the inner face of the left wall (and the floor level is the
# top of the floor spheres), $x_{min} = y_{floor} = d_0/2$ with $d_0 = \sigma/2$, and ends at the
# rightmost grain. `fit_angle` chooses the slope region itself: starting at the summit, it walks
# downhill over the occupied bins whose height lies between 10% and 90% of the maximum, which drops the
# plateau by the wall and the thin toe of the pile (both would bias the slope towards zero).
# `geometric_angle` takes $h$ of the first bin and $b$ from the wall to the centre of the last
# occupied bin of the pile.

# %%
st = sim.state
free = ~st.fixed[st.site_body]                                   # escaped grains are frozen: skip them
x, y, r = st.site_pos[0][free], st.site_pos[1][free], st.site_radius[free]
s = scene.sigma
floor = 0.5 * scene.wall_diameter * s
profile = surface_profile(x, y, r, x_min=floor, x_max=float(np.max(x + r)), bins=scene.bins, floor=floor)
fit = fit_angle(profile, side="right")
alpha_geo = geometric_angle(profile, side="right")
print(f"by hand: LSQ {fit.angle:.4f} deg on {fit.n_points} bins, geometric {alpha_geo:.4f} deg")
assert abs(fit.angle - lsq["angle"]) < 1e-9 and abs(alpha_geo - result["angle"]["geometric"]) < 1e-9

# %% [markdown]
# ## The pile and its profile (Figs. 3 and 4)
#
# Top: the grains after the wall removal (the removed wall is drawn faint). Bottom: $h(x)$, the
# least-squares line over its region, and the line of the geometric estimate from the top of the first
# bin down to the end of the base.

# %%
import sys

import matplotlib

if "ipykernel" not in sys.modules:        # as a script, draw off-screen; in a notebook, show the figures
    matplotlib.use("Agg")
import matplotlib.pyplot as plt

from granular.plotting import draw_grains, draw_profile, save_figure   # save_figure: figures/NN_*.png

fig, (a1, a2) = plt.subplots(2, 1, figsize=(9, 6.5), sharex=True, gridspec_kw={"height_ratios": [1.2, 1]})
draw_grains(a1, result["snapshots"]["pile"], scale=s)
a1.set_title(f"pile after removing the right wall, e = {scene.elongation} σ, N = {scene.n_grains}")
a1.set_ylabel("y / σ")
draw_profile(a2, result)
h0, b = profile.height[0] / s, profile.height[0] / s / math.tan(math.radians(alpha_geo))
a2.plot([floor / s, floor / s + b], [h0, 0.0], "k--", lw=1, label=f"geometric: {alpha_geo:.1f}°")
a2.legend(fontsize=8)
x_end = float(np.max(x + r)) / s + 2
a1.set_xlim(-1, x_end)
a1.set_ylim(-1, max(result["snapshots"]["pile"]["y"]) / s + 2)
fig.tight_layout()
save_figure(fig, "05_pile_and_profile")

# %% [markdown]
# ## The creep: angle against time since the wall was removed
#
# `result["angle_history"]` holds, for every rest check after the removal, the time (in
# $\sqrt{\sigma/g}$), $\kappa$ and the LSQ angle measured at that moment. Early on the pile is still
# flowing and "the angle" is just the shape of an avalanche in progress; once $\kappa$ has dropped
# the angle settles, but with a law without static friction it keeps drifting slowly.
# `angle_at_threshold` reports the angle at the first check below a few thresholds.

# %%
hist = result["angle_history"]
t_hist, k_hist, a_hist = (np.array(hist[k]) for k in ("t", "kinetic_per_grain", "angle"))
t_rest = result["removal"]["sim_time"] / tu
print(f"{'t / sqrt(sigma/g)':>18s} {'kappa':>9s} {'angle':>7s}")
for t, k, a in zip(t_hist, k_hist, a_hist):
    print(f"{t:18.1f} {k:9.1e} {a:7.2f}" + ("   <- called at rest" if abs(t - t_rest) < 1e-6 else ""))
print("angle at the first check below each threshold:", {k: None if v is None else round(v, 2)
                                                          for k, v in result["angle_at_threshold"].items()})
after = t_hist >= t_rest - 1e-9
if after.sum() > 1:
    drift = np.polyfit(t_hist[after], a_hist[after], 1)[0]
    print(f"after the rest criterion fired: angle {a_hist[after][0]:.2f} -> {a_hist[after][-1]:.2f} deg in "
          f"{t_hist[after][-1] - t_rest:.0f} time units (trend {drift * 100:+.2f} deg per 100 sqrt(sigma/g))")
assert t_hist.size > 0 and np.all(np.diff(t_hist) > 0)

# %%
fig, ax = plt.subplots(figsize=(7, 4))
ax.plot(t_hist, a_hist, "o-", ms=3, color="C0")
ax.axvline(t_rest, color="k", ls=":", lw=1)
ax.text(t_rest, ax.get_ylim()[1], " rest criterion met", va="top", fontsize=8)
ax.set_xlabel("time since wall removal / sqrt(σ/g)")
ax.set_ylabel("angle of repose (LSQ) / deg", color="C0")
ax2 = ax.twinx()
ax2.semilogy(t_hist, k_hist, "s-", ms=2, color="C1")
ax2.axhline(scene.rest_threshold, color="C1", ls=":", lw=1)
ax2.set_ylabel("κ = kinetic energy per grain / (m g σ)", color="C1")
fig.tight_layout()
save_figure(fig, "05_relaxation")

# %% [markdown]
# ## Reading the number
#
# * The standard error of the fit assumes independent residuals, but neighbouring bins see the same
#   disks, so it understates the uncertainty; the surface is scalloped by about one radius, a
#   systematic error of order $r/L$ radians over a slope of length $L$.
# * One pile is one sample. The paper's Fig. 5 averages over runs, and the scatter between seeds is
#   larger than the stderr of one fit: `granular sweep --elongation 0:1:0.1 --seeds 5` runs that study.
# * The angle depends on the rest criterion, as the creep above shows. Quote the threshold (and any
#   `observe_time`) with the angle.
