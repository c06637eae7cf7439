# ---
# jupyter:
#   jupytext:
#     formats: py:percent,ipynb
#     text_representation:
#       extension: .py
#       format_name: percent
# ---

# %% [markdown]
# # 4. Pouring and packing: disks against dimers
#
# The first stage of the paper's experiment: $N$ grains are placed at random in a box with rough walls
# and fall under gravity until they come to rest. Gallas and Sokolowski's Fig. 2 shows the result for
# disks ($e = 0$) and for dimers of elongation $e = 0.6\,\sigma$, and they remark that the dimers
# settle into a looser packing. Here we pour both, draw them side by side and measure
#
# * the **packing fraction** $\phi$, the fraction of an area covered by grains, and the **porosity**
#   $1 - \phi$;
# * the **coordination number** $Z$, the mean number of grains each grain touches.
#
# The scene is `granular.experiments.presets.PaperScene`, the paper's parameters in SI units: disks of diameter
# $\sigma = 1$ mm and grains of mass $m = 1$ g, $g = 10\ \mathrm{m/s^2}$, and the paper's contact law
# (`GallasSokolowski`), per contact
#
# $$ f_n = Y m_{ij}\,\delta + \gamma\, m_{ij}\, v_n, \qquad
#    f_t = -\operatorname{sign}(v_t)\,\min\left(\gamma_s m_{ij} |v_t|,\ \mu |f_n|\right), $$
#
# with overlap $\delta$, normal and tangential relative velocities $v_n, v_t$ at the contact point,
# $Y = 10^7\ \mathrm{s^{-2}}$ (a grain's own weight compresses a contact by $\sigma/1000$),
# $\gamma = \gamma_s = 10^3\ \mathrm{s^{-1}}$ and $\mu = 0.2$. The preset's damping is $10^4\ \mathrm{s^{-1}}$
# (the paper's "100 g" read in reduced units, the reading its [study](../study.md) chose), which makes
# every contact overdamped: grains stick where they land, and disks and dimers of $e = 0.6\,\sigma$
# then settle at nearly the same packing fraction, 0.84 (the paper page's table). This tutorial is about
# how grains *find* a dense packing, so it takes the other reading, $10^3\ \mathrm{s^{-1}}$ (restitution
# 0.49), in which they bounce and rearrange. The walls are rows of touching spheres
# of diameter $\sigma/2$: smooth walls cannot hold a pile. `PROVENANCE` says where every number
# comes from (the paper, or our reading of it).
#
# `GRANULAR_FAST=1` pours 40 grains into a box 8 σ wide; the full run pours 200 into the default
# 20 σ box, three times with different seeds.

# %%
import os

import numpy as np

from granular import Dimer, Disk
from granular.analysis import coordination_number
from granular.experiments import measure_box, snapshot
from granular.experiments.presets import PROVENANCE, PaperScene
from granular.protocols import Pour, RestCriterion

FAST = os.environ.get("GRANULAR_FAST") == "1"

BOUNCY = dict(dissipation=1e3, shear_dissipation=1e3)   # restitution 0.49 (the preset's 1e4 is overdamped)
if FAST:
    base = PaperScene(n_grains=40, box_width=8.0, rest_threshold=1e-3, **BOUNCY)
    seeds = [1]
else:
    base = PaperScene(n_grains=200, **BOUNCY)
    seeds = [1, 2, 3]
for field in ("young", "dissipation", "friction", "wall_diameter", "integrator"):
    print(f"{field:15s} {getattr(base, field)!r:18}  {PROVENANCE[field]}")
print(f"this run: n_grains={base.n_grains}, box_width={base.box_width} sigma, rest_threshold={base.rest_threshold}")

# %% [markdown]
# ## Disks, not dimers with $e = 0$
#
# `PaperScene(elongation=0).grains(rng)` builds dimers of elongation 0: two sites at the same place.
# Geometrically that is a disk. A naive engine would evaluate the contact law for every pair of
# *sites*, four times per contact; `granular` merges the coincident sites of a grain, so each contact
# is counted once. Two touching $e = 0$ dimers:

# %%
from granular import Simulation

s = base.sigma
probe = Simulation(law=base.law(), gravity=(0.0, 0.0))
probe.add_grains(Dimer(0.0, diameter=s, mass=base.mass), positions=[[0.0, 0.0], [0.999 * s, 0.0]])
pairs = [len(cs.contacts) for cs in probe.contacts() if cs.kind == "site"]
print(f"Dimer(e=0): {Dimer(0.0).n_sites} sites; site contacts between two touching grains: {sum(pairs)}")
assert sum(pairs) == 1          # coincident sites are merged: one contact, as for two disks

# %% [markdown]
# One site contact, as for two touching disks: the two coincident sites of each grain were merged, so
# an $e = 0$ dimer touches exactly like a disk of the same diameter and mass (same law, same stiffness
# and dissipation; its exact inertia is that of the disk, too). Had the sites not been merged, the
# contact would carry the law four times over: four times stiffer and more dissipative. We still pour
# true `Disk`s for the spherical limit, one site per grain, the cleanest statement of "disks"; the
# dimers are the scene's own class-A grains.
#
# ## The pour
#
# `Pour` puts each grain in its own cell of a grid above the floor (random cell, random offset and
# angle inside it, so no two grains overlap), lets them fall and runs until the pile is **at rest**.
# At rest is a choice: `RestCriterion` asks that the mean kinetic energy per grain in units of
# $m g \sigma$,
#
# $$ \kappa = \frac{E_{kin}/N}{m\,g\,\sigma}, $$
#
# stays below a threshold for 3 checks in a row, $2\sqrt{\sigma/g}$ apart. The paper stopped at a total
# of about $10^{-6}$ J for 300 grains, i.e. $\kappa \approx 3\times10^{-4}$; the scene's default is
# $10^{-4}$ (the fast mode accepts $10^{-3}$).

# %%
from granular.animation import Recorder

tu = np.sqrt(s / base.gravity)                        # the time unit sqrt(sigma/g), in seconds


def pour(grains, scene, seed, recorder=None):
    rng = np.random.default_rng(seed)
    sim = scene.simulation(grains)                    # the box: rough floor, left and right walls
    if recorder is not None:                          # an observer: it reads the run, does not change it
        recorder.attach(sim, interval=0.5 * tu)
    rest = RestCriterion(threshold=scene.rest_threshold, max_time=scene.max_time)
    report = Pour(grains, scene.pour_region(grains), rng=rng, rest=rest).execute(sim)
    return sim, report


movie = Recorder(max_frames=60)                       # the frames of one pour, for the animation below
runs = {}
for seed in seeds:
    for e in (0.0, 0.6):
        scene = base.with_(elongation=e)
        grains = ([Disk(diameter=s, mass=scene.mass)] * scene.n_grains if e == 0
                  else scene.grains(np.random.default_rng(seed)))
        sim, report = pour(grains, scene, seed, recorder=movie if (seed, e) == (seeds[0], 0.6) else None)
        box = measure_box(sim, scene)
        runs[seed, e] = dict(sim=sim, report=report, box=box, scene=scene, snap=snapshot(sim))
        print(f"seed {seed}, e = {e}: settled={report.completed} after {report.sim_time:.3f} s simulated "
              f"({report.steps} steps of {sim.dt:.3g} s, {report.wall_time:.1f} s of wall time)")
        assert report.completed, report.message

# %% [markdown]
# What a pour looks like: the dimers of the first seed, from the drop until they are at rest, recorded
# during the run above by a `granular.animation.Recorder` (an observer, attached to the simulation: a
# frame every $0.5\sqrt{\sigma/g}$) and played here by `granular.animation.animate_html`, an animation
# in the notebook itself (HTML and JavaScript; press play). `granular.animation.animate` writes the
# same frames as a GIF (the documentation's `docs/figures/pour.gif`, 80 dimers, is made by
# `python docs/figures/make_animations.py`).

# %%
from granular.animation import animate_html

assert len(movie.frames) >= 5, len(movie.frames)
animate_html(movie.frames, scale=s, time_unit=tu, time_label="√(σ/g)", fit="grains", figsize=(3.6, 4.6),
             max_frames=40, title=f"{base.n_grains} dimers poured (e = 0.6 σ)")

# %% [markdown]
# The kinetic energy per grain during the pours: the fall, the impact, and then a roughly exponential
# decay as the dashpots drain the energy, down through the threshold.

# %%
import sys

import matplotlib

if "ipykernel" not in sys.modules:        # as a script, draw off-screen; in a notebook, show the figures
    matplotlib.use("Agg")
import matplotlib.pyplot as plt

from granular.plotting import save_figure   # writes figures/NN_*.png next to the run and says where

fig, ax = plt.subplots(figsize=(6, 3.5))
for (seed, e), run in runs.items():
    t, kappa = np.array(run["report"].data["kinetic_history"]).T
    tu = RestCriterion.time_unit(run["sim"])
    ax.semilogy(t / tu, kappa, ".-", color="C0" if e == 0 else "C1", alpha=0.8,
                label=("disks" if e == 0 else "dimers e = 0.6") if seed == seeds[0] else None)
ax.axhline(base.rest_threshold, color="k", ls=":", label="rest threshold")
ax.set_xlabel("time / sqrt(σ/g)")
ax.set_ylabel("κ = kinetic energy per grain / (m g σ)")
ax.legend(fontsize=8)
fig.tight_layout()
save_figure(fig, "04_pour_energy")

# %% [markdown]
# ## Measuring the packing
#
# `granular.experiments.runs.measure_box` first finds the **fill height** $z_0$, the mean surface height
# $h(x)$ of the settled grains, then measures $\phi$ in the rectangle between the inner faces of the
# side walls, from the top of the floor spheres up to $z_0 - 2\sigma$: the bulk, away from the
# ragged free surface. `packing_fraction` rasterises that rectangle on a grid of spacing $r/10$ and
# counts the grid points covered by at least one disk (overlaps count once), so
#
# $$ \phi = \frac{|R \cap \bigcup_s D_s|}{|R|} \approx
#    \frac{\#\{\text{grid points inside some site}\}}{\#\{\text{grid points in } R\}} . $$
#
# The coordination number counts distinct touching *grain* partners from `sim.contacts()` (walls
# excluded): two dimers touching at two points are one partner. We also count the contact points per
# grain, $2 N_c / N$ with $N_c$ the number of touching site pairs.

# %%
def contacts_per_grain(sim):
    n_site_contacts = sum(len(cs.contacts) for cs in sim.contacts() if cs.kind == "site")
    return 2.0 * n_site_contacts / sim.state.n_bodies


print(f"{'seed':>4s} {'grains':>14s} {'fill z0/σ':>9s} {'phi':>6s} {'porosity':>8s} {'Z partners':>10s} "
      f"{'contacts/grain':>14s}")
for (seed, e), run in runs.items():
    b = run["box"]
    run["cpg"] = contacts_per_grain(run["sim"])
    z = coordination_number(run["sim"].contacts(), run["sim"].state.n_bodies)
    assert abs(z - b["coordination_number"]) < 1e-12
    name = "disks" if e == 0 else f"dimers e={e}"
    print(f"{seed:4d} {name:>14s} {b['fill_height']:9.2f} {b['packing_fraction']:6.3f} {b['porosity']:8.3f} "
          f"{b['coordination_number']:10.2f} {run['cpg']:14.2f}")
    assert 0.6 < b["packing_fraction"] < 0.95

# %% [markdown]
# ## The two packings side by side (the paper's Fig. 2)
#
# `granular.plotting.draw_grains` draws a snapshot (sites coloured by grain; the wall spheres grey);
# the dashed rectangle is the region in which $\phi$ was measured.

# %%
from matplotlib.patches import Rectangle

from granular.plotting import draw_grains

fig, axes = plt.subplots(1, 2, figsize=(9, 6) if not FAST else (7, 5), sharey=True)
for ax, e in zip(axes, (0.0, 0.6)):
    run = runs[seeds[0], e]
    draw_grains(ax, run["snap"], scale=s)
    b, sc = run["box"], run["scene"]
    floor = 0.5 * sc.wall_diameter
    ax.add_patch(Rectangle((floor, floor), sc.box_width - 2 * floor, b["fill_height"] - 2.0,
                           fill=False, ls="--", lw=1, color="r"))
    ax.set_title(f"{'disks' if e == 0 else f'dimers, e = {e} σ'}: φ = {b['packing_fraction']:.3f}, "
                 f"Z = {b['coordination_number']:.2f}", fontsize=9)
    ax.set_xlabel("x / σ")
    top = max(np.max(runs[seeds[0], ee]["snap"]["y"]) for ee in (0.0, 0.6)) / s
    ax.set_xlim(-1, sc.box_width + 1)                 # the floor runs on to floor_length: not needed here
    ax.set_ylim(-1, top + 2)
axes[0].set_ylabel("y / σ")
fig.tight_layout()
save_figure(fig, "04_packings")

# %% [markdown]
# ## Do the dimers pack less densely?
#
# The paper's Fig. 2 claims a looser packing for $e = 0.6$. Before believing a difference of a few
# per cent in $\phi$, compare it with the scatter between pours that differ only in the random seed:

# %%
phi = {e: np.array([runs[sd, e]["box"]["packing_fraction"] for sd in seeds]) for e in (0.0, 0.6)}
zz = {e: np.array([runs[sd, e]["box"]["coordination_number"] for sd in seeds]) for e in (0.0, 0.6)}
for e, name in ((0.0, "disks"), (0.6, "dimers")):
    spread = f" ± {phi[e].std(ddof=1):.3f} (std over {len(seeds)} seeds)" if len(seeds) > 1 else ""
    print(f"{name:6s}: phi = {phi[e].mean():.3f}{spread}, Z = {zz[e].mean():.2f}")
looser = bool(np.all(phi[0.6] < phi[0.0]))
print("dimers less dense than disks in every pour:", looser)
cpg = {e: np.array([runs[sd, e]["cpg"] for sd in seeds]) for e in (0.0, 0.6)}
print(f"contact points per grain: disks {cpg[0.0].mean():.2f}, dimers {cpg[0.6].mean():.2f}")
assert zz[0.0].mean() > zz[0.6].mean()       # disks: more distinct partners
assert cpg[0.6].mean() > cpg[0.0].mean()     # dimers: more contact points (two disks per grain)

# %% [markdown]
# **What we find.** With the paper's parameters this measurement does *not* reproduce the paper's
# claim: in our checks (200 and 300 grains, several seeds) the dimers were never clearly looser than
# the disks; at 200 grains the two overlapped within the seed-to-seed scatter, at 300 grains the
# dimers were the denser ones. So this tutorial prints the comparison and does not assert it; read
# your own output above. Some things to keep in mind when comparing with Fig. 2:
#
# * monodisperse disks in 2D **crystallise**: they order in hexagonal patches (perfect close packing
#   has $\phi = \pi/(2\sqrt3) \approx 0.907$ and $Z = 6$), visible in the drawing; a pour is a mixture
#   of ordered patches and defects, and which wins is a matter of chance. Dimers frustrate that order
#   but can interlock side by side.
# * The paper's statement is about its Fig. 2, a pair of pictures of 300 grains. Looking at a picture
#   one also sees the voids along the rough walls and the ragged free surface, which `measure_box`
#   leaves out on purpose: it measures the bulk.
# * The contacts do separate the shapes, as asserted above: a disk has more distinct partners, a dimer
#   touches its partners at more points (one neighbour can touch both of its disks). Counting
#   constraints gives the reference values: a rigid body in 2D has 3 degrees of freedom, a
#   frictionless contact blocks one of them and a frictional contact two, so a packing is just rigid
#   (isostatic) at $Z_{iso} = 2 \times \text{dof} / \text{constraints per contact}$ contacts per
#   grain: 3 for frictional grains of any shape, 4 for frictionless disks (their rotation does not
#   matter: 2 degrees of freedom) and 6 for frictionless dimers.
