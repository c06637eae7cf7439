# ---
# jupyter:
#   jupytext:
#     formats: py:percent,ipynb
#     text_representation:
#       extension: .py
#       format_name: percent
# ---

# %% [markdown]
# # 7. Tilting the box: avalanches
#
# Is a pile at its angle of repose *critical*, so that the smallest disturbance sets off an
# avalanche? Gallas and Sokolowski checked with a second experiment: take the pile left after the
# wall removal, raise the left corner of the floor "by 'rotating' it clockwise slowly around the right
# (fixed) corner", and record the **tilting angle** at which "the total kinetic energy changed by
# non-negligible amounts". Their piles were not critical: they took a further tilt before they
# avalanched, and the tilting angle followed the angle of repose across elongations (the squares of
# their Fig. 5).
#
# `granular.protocols.Tilt` does this in two ways:
#
# * `mode="gravity"` (the default) turns the gravity vector instead of the box,
#   $\mathbf g(\theta) = g(\sin\theta, -\cos\theta)$: for a rigid box this is the paper's test seen from
#   the box, without the inertial forces of the turning frame, which vanish in the slow ("adiabatic")
#   limit the paper asks for;
# * `mode="walls"` really turns the floor and the left wall about the floor's right end
#   (`granular.walls.Rotation`), and measures the kinetic energy in the frame turning with them.
#
# Every `check_interval` it measures the kinetic energy per grain in units of $m g \sigma$, $\kappa$
# (tutorial 5), and stops at the first check where $\kappa$ exceeds `avalanche_threshold` (default
# $10^{-2}$, a hundred times the rest threshold: with the paper's law the pile creeps faster and
# faster as it is tilted, and a lower threshold would mostly measure that creep).
# `granular.experiments.runs.run_tilt(scene, seed, rate=..., mode=...)` runs the repose experiment and then
# the tilt in one call (it is what `granular tilt` and `granular sweep --tilt` run); here we do the two
# steps by hand so that we can tilt the *same* pile several times.
#
# The full mode uses `PaperScene().quick()` (60 dimers, $e = 0.6\,\sigma$) and takes a few minutes;
# `GRANULAR_FAST=1` a smaller pile, faster tilts and a coarser time step, in seconds.
#
# The first tilt below is recorded and played as an animation in the notebook (drawn with gravity
# pointing down, so the box seems to tilt); `docs/figures/avalanche.gif` is a longer one, made by
# `python docs/figures/make_animations.py`.

# %%
import math
import os
import tempfile
from pathlib import Path

import numpy as np

from granular.analysis import fit_angle, surface_profile
from granular.checkpoint import load_checkpoint, save_checkpoint
from granular.experiments import measure_pile, run_repose
from granular.experiments.presets import PaperScene
from granular.protocols import Tilt

FAST = os.environ.get("GRANULAR_FAST") == "1"

if FAST:
    scene = PaperScene().quick().with_(n_grains=30, box_width=7.0, floor_length=30.0,
                                       rest_threshold=1e-3, dt_fraction=0.06)
    base_rate, rates, wall_warmup = 1.0, [4.0, 2.0, 1.0], 5.0
else:
    scene = PaperScene().quick()
    base_rate, rates, wall_warmup = 0.2, [3.2, 1.6, 0.8, 0.4, 0.2, 0.1, 0.05], 10.0
CHECK = 0.5          # check the kinetic energy every 0.5 sqrt(sigma/g): the angle is resolved to rate * CHECK
THRESHOLD = 1e-2     # avalanche: kappa above this (the default)
print(f"{scene.n_grains} dimers, e = {scene.elongation} σ, box {scene.box_width} σ; tilt rates {rates} deg/sqrt(σ/g)")

# %% [markdown]
# ## The pile
#
# The repose experiment of tutorial 5 gives the pile and its angle of repose $\alpha$. We save the
# pile to a checkpoint (`granular.checkpoint`): every tilt below starts from exactly this state, and
# a run continued from a checkpoint is bit-identical to one that never stopped.

# %%
res = run_repose(scene, seed=1, keep_snapshots=False)
sim = res.pop("_sim")
tu = res["time_unit"]                              # sqrt(sigma/g) in seconds
alpha = res["angle"]["lsq"]["angle"]
print(f"angle of repose {alpha:.2f} ± {res['angle']['lsq']['stderr']:.2f} deg "
      f"(pile at rest after {res['removal']['sim_time'] / tu:.0f} sqrt(σ/g))")
assert res["removal"]["completed"] and 0.0 < alpha < 45.0
pile = Path(tempfile.mkdtemp(prefix="granular_tilt_")) / "pile.npz"
_ = save_checkpoint(sim, pile)                    # returns the path (not shown)

# %% [markdown]
# ## Tilt until it avalanches
#
# Gravity turns at `rate` degrees per $\sqrt{\sigma/g}$; the report's `history` holds
# `(t, tilt angle, κ)` at every check. The tilt stops at the first check above the threshold and
# reports the tilting angle $\theta$.

# %%
def tilt(rate, mode="gravity", start=None, **kw):
    """Tilt the saved pile (or ``start``); return the simulation and the Tilt report."""
    s = load_checkpoint(pile) if start is None else start
    report = Tilt(rate=rate, mode=mode, check_interval=CHECK, avalanche_threshold=THRESHOLD, **kw).execute(s)
    return s, report


from granular.animation import Recorder

t_tilt = sim.t
movie = Recorder(max_frames=80).attach(sim, interval=(0.5 if FAST else 2.0) * tu)   # frames of the tilt
sim, base = tilt(base_rate, start=sim)
movie(sim)                                        # and the last state, at the avalanche
movie.detach(sim)
h = np.array(base.data["history"])                # columns: t [s], tilt angle [deg], kappa
t_start = h[-1, 0] - base.sim_time
t_h, angle_h, kappa_h = (h[:, 0] - t_start) / tu, h[:, 1], h[:, 2]
theta = base.data["tilt_angle"]
print(f"avalanche: {base.completed} at a tilt of {theta:.2f} deg after {base.sim_time / tu:.1f} sqrt(σ/g); "
      f"kappa {kappa_h[-2]:.1e} -> {kappa_h[-1]:.1e} at the last two checks")
assert base.completed                                        # an avalanche was detected
assert kappa_h[-1] > THRESHOLD and np.all(kappa_h[:-1] <= THRESHOLD)   # stopped at the first check above it
print(f"the angle is resolved to rate x check interval = {base_rate * CHECK:g} deg")
assert np.all(np.diff(angle_h) > 0) and 0.0 < theta < 45.0

# %% [markdown]
# The tilt as an animation (`granular.animation.animate_html`: HTML and JavaScript in the notebook, no
# video encoder needed; press play). `upright=True` turns each frame so that its gravity points down,
# about the floor's right end: the box tilts, as in the paper's experiment.

# %%
from granular.animation import animate_html

assert len(movie.frames) >= 5, len(movie.frames)
animate_html(movie.frames, scale=scene.sigma, time_unit=tu, t0=t_tilt, time_label="√(σ/g) since the tilt began",
             upright=True, pivot=(scene.floor_length * scene.sigma, 0.0), fit="grains", figsize=(5.0, 2.8),
             max_frames=40, title=f"tilted at {base_rate}°/√(σ/g): avalanche at θ = {base.data['tilt_angle']:.1f}°")

# %% [markdown]
# The surface angle at the avalanche, measured from the horizontal, is the angle of the pile on its
# floor plus the tilt. `run_tilt` reports $\alpha + \theta$, which assumes that the pile kept its shape
# while it was tilted; with the paper's law it creeps, so we also measure the pile on its floor at the
# moment of the avalanche (in gravity mode the floor has not moved, so `measure_pile` applies as it is):

# %%
on_floor = measure_pile(sim, scene)["lsq"]["angle"]
surface = on_floor + theta
print(f"angle of repose before tilting      {alpha:6.2f} deg")
print(f"pile on its floor at the avalanche  {on_floor:6.2f} deg  (crept by {on_floor - alpha:+.2f})")
print(f"surface angle at the avalanche      {surface:6.2f} deg  (alpha + theta = {alpha + theta:.2f})")
assert surface > alpha                                       # not critical: it needed the extra tilt

# %%
import sys

import matplotlib

if "ipykernel" not in sys.modules:        # as a script, draw off-screen; in a notebook, show the figures
    matplotlib.use("Agg")
import matplotlib.pyplot as plt

from granular.plotting import save_figure   # writes figures/NN_*.png next to the run and says where

fig, (a1, a2) = plt.subplots(2, 1, figsize=(7, 5.5), sharex=True)
a1.plot(t_h, angle_h, "o-", ms=3)
a1.axhline(theta, color="k", ls=":", lw=1)
a1.set_ylabel("tilt angle / deg")
a1.set_title(f"tilting by gravity at {base_rate}°/√(σ/g): avalanche at θ = {theta:.1f}°")
a2.semilogy(t_h, kappa_h, "s-", ms=3, color="C1")
a2.axhline(THRESHOLD, color="C1", ls="--", lw=1, label="avalanche threshold")
a2.axhline(scene.rest_threshold, color="0.5", ls=":", lw=1, label="rest threshold")
a2.set_ylabel("κ = kinetic energy per grain / (m g σ)")
a2.set_xlabel("time since the tilt started / sqrt(σ/g)")
a2.legend(fontsize=8)
fig.tight_layout()
save_figure(fig, "07_tilt_run")

# %% [markdown]
# Read the lower panel from the left: $\kappa$ stays above the rest threshold almost from the start
# (the pile creeps a little faster at every degree), then rises by orders of magnitude within a few
# checks: the avalanche. The tilt angle at the avalanche is resolved only to `rate * check_interval`
# (printed above); the default check interval of 2 $\sqrt{\sigma/g}$ at rate 0.2 gives
# 0.4° steps, which is why two seeds of the committed tilt sweep report *identical* tilting angles
# (standard error 0) at some elongations.
#
# ## Restarts are exact
#
# The same tilt, started again from the checkpoint, detects the avalanche at the same angle, bit for bit:

# %%
_, again = tilt(base_rate)
print(f"from the checkpoint: {again.data['tilt_angle']!r} deg, first run: {theta!r} deg")
assert again.data["tilt_angle"] == theta and again.steps == base.steps

# %% [markdown]
# ## The rate matters, and so does chance
#
# The paper tilts "adiabatically", and a real test can only approach that limit. Two effects pull in
# opposite directions:
#
# * **overshoot**: when the pile starts to fail it takes a while, say $\tau$, for the motion to grow
#   until $\kappa$ crosses the threshold, and meanwhile the tilt goes on, so a fast tilt reports
#   $\theta(r) \approx \theta_0 + r\,\tau$;
# * **creep**: with the paper's law the pile creeps all the time it is tilted (the "crept by" above), and
#   a slow tilt gives it more time to flatten before it fails.
#
# On top of both, the moment of failure is **chaotic**: tilting at another rate is another history of
# the same pile, and the avalanche angle changes by an amount of the order of the scatter between
# seeds even where no trend is expected. Tilting the same pile at several rates:

# %%
by_rate = {base_rate: (theta, on_floor, base)}
for rate in rates:
    if rate == base_rate:
        continue
    s, rep = tilt(rate)
    assert rep.completed, rep.message
    by_rate[rate] = (rep.data["tilt_angle"], measure_pile(s, scene)["lsq"]["angle"], rep)
rs = np.array(sorted(by_rate))
thetas = np.array([by_rate[r][0] for r in rs])
surfaces = np.array([by_rate[r][0] + by_rate[r][1] for r in rs])
print(f"{'rate':>6s} {'tilt at the avalanche':>22s} {'pile on floor':>13s} {'surface':>8s} {'tilting time':>13s}")
for r, th, su in zip(rs, thetas, surfaces):
    rep = by_rate[r][2]
    print(f"{r:6.2f} {th:15.2f} ± {r * CHECK / 2:4.2f} {by_rate[r][1]:13.2f} {su:8.2f} "
          f"{rep.sim_time / tu:9.1f} √(σ/g)")
tau, theta0 = np.polyfit(rs, thetas, 1)
print(f"straight line through all rates: theta_0 = {theta0:.2f} deg, tau = {tau:.1f} sqrt(σ/g)")
print(f"fastest - slowest rate: tilt {thetas[-1] - thetas[0]:+.2f} deg, surface {surfaces[-1] - surfaces[0]:+.2f} deg")
assert all(su > alpha for su in surfaces)

# %% [markdown]
# How to read the table: at the fastest rates the tilt runs on by several degrees while the avalanche
# develops (a response time $\tau$ of a few $\sqrt{\sigma/g}$); at the slow rates the tilting angle
# changes by about a degree from rate to rate, up or down, which is the chaos of the failure rather
# than a trend, while the pile on its floor has crept flatter the longer the tilt lasted. So the
# straight line is a crude summary (one pile, few rates, angles resolved to $r\,\Delta t_{check}$),
# not a measurement of $\theta_0$; a converged adiabatic limit needs several seeds per rate. Quote
# the rate with every tilting angle. `docs/experiment.md` tilted the 300-grain pile at 0.2 and 0.05
# (8.40° and 8.10°).
#
# ## Turning the walls instead of gravity
#
# `mode="walls"` turns the floor and the left wall about the floor's right end. The grains must first
# pick up the floor's rotation, a transient that would trip the detector, so detection waits `warmup`
# time units; $\kappa$ is measured in the turning frame, where a pile carried along rigidly has none.
# The pile's angle on its floor is measured in the floor's frame: turn the positions back by $\theta$
# about the pivot first.

# %%
ws, wrep = tilt(base_rate, mode="walls", warmup=wall_warmup)
wtheta = wrep.data["tilt_angle"]
px, py = wrep.data["pivot"]
st = ws.state
free = ~st.fixed[st.site_body]
c, s_ = math.cos(math.radians(wtheta)), math.sin(math.radians(wtheta))   # undo the clockwise turn
dx, dy = st.site_pos[0][free] - px, st.site_pos[1][free] - py
x_f, y_f = px + c * dx - s_ * dy, py + s_ * dx + c * dy
floor = 0.5 * scene.wall_diameter * scene.sigma
r_f = st.site_radius[free]
prof = surface_profile(x_f, y_f, r_f, x_min=floor, x_max=float(np.max(x_f + r_f)),
                       bins=scene.bins, floor=floor)
w_on_floor = fit_angle(prof, side="right").angle
wh = np.array(wrep.data["history"])
print(f"walls mode: avalanche {wrep.completed} at {wtheta:.2f} deg (gravity mode: {theta:.2f}); pile on its floor "
      f"{w_on_floor:.2f} deg, surface {w_on_floor + wtheta:.2f} deg")
assert wrep.completed and wtheta >= base_rate * wall_warmup - 1e-9       # not before the warm-up ended
assert w_on_floor + wtheta > alpha

# %% [markdown]
# The two modes are different experiments only through the inertial forces of the turning frame
# (centrifugal, Euler and Coriolis), which are small at these rates, and through the start-up
# transient of the turning floor. At the resolution of the checks they should give similar angles
# (compare the two printed above; the chaos of the failure applies here too); a warm-up longer than
# the time to the avalanche would force a larger one.
#
# ## Against the angle of repose, across elongations
#
# The committed reduced tilt sweep (`granular sweep --elongation 0:1:0.25 --seeds 2 --tilt --rate 0.2`
# on the 300-grain scene, `docs/data/fig5_tilt_summary.json`) is the tilting curve of Fig. 5. We plot it
# beside this tutorial's pile:

# %%
import json

import granular


def repo_file(relative):
    """A file of the repository, found from the installed (editable) package or from the working directory."""
    for base_dir in [Path(granular.__file__).resolve().parents[1], Path.cwd(), *Path.cwd().parents]:
        if (base_dir / relative).is_file():
            return base_dir / relative
    raise FileNotFoundError(f"{relative} not found; run this tutorial from a clone of the repository")


sweep = json.loads(repo_file("docs/data/fig5_tilt_summary.json").read_text())["table"]
e_s = np.array([row["elongation"] for row in sweep])
for row in sweep:
    print(f"e = {row['elongation']:.2f}: repose {row['angle_mean']:5.2f} ± {row['angle_sem']:.2f}, tilt "
          f"{row['tilt_mean']:5.2f} ± {row['tilt_sem']:.2f}, surface at the avalanche "
          f"{row['surface_at_avalanche_mean']:5.2f} ± {row['surface_at_avalanche_sem']:.2f} deg (n = {row['n']})")
assert all(row["surface_at_avalanche_mean"] > row["angle_mean"] for row in sweep)

fig, (b1, b2) = plt.subplots(1, 2, figsize=(10, 4))
b1.errorbar(e_s, [r["angle_mean"] for r in sweep], yerr=[r["angle_sem"] for r in sweep], marker="^",
            capsize=3, label="angle of repose")
b1.errorbar(e_s, [r["surface_at_avalanche_mean"] for r in sweep], yerr=[r["surface_at_avalanche_sem"] for r in sweep],
            marker="s", capsize=3, label="surface angle at the avalanche")
b1.set_xlabel("elongation e / σ")
b1.set_ylabel("angle / deg")
b1.set_title("committed tilt sweep: 300 grains, 2 seeds, rate 0.2", fontsize=9)
b1.legend(fontsize=8)
b2.axhline(alpha, color="C0", ls="--", label=f"angle of repose, {alpha:.1f}°")
b2.plot(rs, surfaces, "s-", color="C1", label="surface angle at the avalanche (gravity)")
b2.plot(rs, [alpha + by_rate[r][0] for r in rs], "x:", color="C1", alpha=0.6, label="α + θ (no creep)")
b2.plot([base_rate], [w_on_floor + wtheta], "D", color="C2", label="surface angle, walls mode")
b2.set_xscale("log")
b2.minorticks_off()
b2.set_xticks(rs, [f"{r:g}" for r in rs])
b2.set_xlabel("tilt rate / (deg per sqrt(σ/g))")
b2.set_ylabel("angle / deg")
b2.set_title(f"this pile: {scene.n_grains} grains, e = {scene.elongation} σ, seed 1", fontsize=9)
b2.legend(fontsize=8)
fig.tight_layout()
save_figure(fig, "07_tilt_angles")

# %% [markdown]
# **What this shows.** None of the piles is critical: every one needs a further tilt before it
# avalanches, as the paper found, and the surface angle at the avalanche lies well above the angle of
# repose (about 19-26° against 10-14° in the committed sweep). The tilting curve follows the repose
# curve qualitatively, again as in the paper, but like the repose curve (tutorial 6) it shows no
# threshold at $e \approx 0.5$. The numbers depend on choices that must be quoted with them: the tilt
# rate (above), the avalanche threshold, the check interval (the resolution), and, as always, the seed.
