# ---
# jupyter:
#   jupytext:
#     formats: py:percent,ipynb
#     text_representation:
#       extension: .py
#       format_name: percent
# ---

# %% [markdown]
# # 10. Force chains and order: a trajectory, the contact network, and hexatic order with freud
#
# A settled box of grains looks uniform, but the forces in it are not: the weight is carried by
# **force chains**, lines of strongly loaded contacts, while many grains between them carry almost
# nothing. Photoelastic disks show them directly (Majmudar & Behringer, *Nature* 435, 1079, 2005).
# And equal disks, poured into a box, do not stay disordered: they form **crystal domains**, patches
# of the triangular lattice, which the hexatic order parameter
#
# $$ \psi_6(i) = \frac{1}{6}\sum_{j \in \text{6 nearest}} e^{6 i \phi_{ij}} $$
#
# measures ($\phi_{ij}$ the angle of the bond $i \to j$ with the $x$ axis; $|\psi_6| = 1$ when the six
# neighbours of $i$ form a perfect hexagon, $\approx 0.3$-$0.4$ for random points).
#
# This tutorial
#
# 1. pours disks into the paper's box while a `TrajectoryWriter` records a **GSD trajectory** (the
#    HOOMD-blue format, which OVITO opens: see the how-to *Look at a run in OVITO*);
# 2. reads the file back and checks that the contact forces in it balance the weight of the grains;
# 3. draws the force chains;
# 4. measures $\psi_6$ and the Voronoi local packing fraction with
#    [freud](https://freud.readthedocs.io), the field's analysis library (`pip install "granular[io]"`).
#
# `GRANULAR_FAST=1` pours 60 disks into a box 10 σ wide; the full run pours 300 into the default 20 σ box.

# %%
import os
import sys
import tempfile
from pathlib import Path

import numpy as np

from granular import Disk
from granular.experiments.presets import PaperScene
from granular.protocols import Pour, RestCriterion
from granular.trajectory import TrajectoryWriter, read_trajectory

FAST = os.environ.get("GRANULAR_FAST") == "1"
# The damping of 1e3 1/s (restitution 0.49), not the preset's overdamped 1e4: disks that bounce find the
# floor's triangular packing, and that order is what this tutorial measures.
BOUNCY = dict(dissipation=1e3, shear_dissipation=1e3)
scene = (PaperScene(elongation=0.0, n_grains=60, box_width=10.0, rest_threshold=1e-3, **BOUNCY) if FAST
         else PaperScene(elongation=0.0, n_grains=300, **BOUNCY))
s, m, g = scene.sigma, scene.mass, scene.gravity
grains = [Disk(diameter=s, mass=m)] * scene.n_grains
print(f"{scene.n_grains} disks of diameter {s} m in a box {scene.box_width} sigma wide")

# %% [markdown]
# ## Pour with a trajectory writer
#
# The writer is an **observer** of the run (`Simulation.attach`): every `every` steps of the global
# step count it appends one frame: the sites as particles (position, diameter, body id, a type per
# grain template), the wall spheres as particles of their own types, each body's orientation and
# velocity, and, with `contacts=True` (the default), every touching contact as a *bond* with its
# normal and tangential force. Each frame is flushed to the disk as it is written, so a run killed at
# any moment leaves a readable file; a run resumed from a checkpoint continues it without a duplicate
# or a gap (`append=True`). Writing only reads the state: the run is bit-identical to one without it.

# %%
out = Path(tempfile.mkdtemp())
path = out / "pour.gsd"
sim = scene.simulation(grains)                       # the paper's box: rough floor and side walls
writer = TrajectoryWriter(path, every=2000).attach(sim)
rest = RestCriterion(threshold=scene.rest_threshold, max_time=scene.max_time)
report = Pour(grains, scene.pour_region(grains), rng=np.random.default_rng(1), rest=rest).execute(sim)
writer.detach(sim)                                   # and a last frame: the settled state
assert report.completed, report.message
print(f"settled after {report.steps} steps; {writer.frames_written} frames, "
      f"{path.stat().st_size / 1e6:.1f} MB ({path.stat().st_size / writer.frames_written / 1e3:.0f} kB per frame)")

# %% [markdown]
# ## Read it back
#
# `read_trajectory` gives the frames as NumPy arrays in the simulation's coordinates and units (SI
# here). The `particles` arrays are float32 in the file (HOOMD's default precision, 7 digits); the
# log arrays, among them the forces and the exact body coordinates, are float64.

# %%
traj = read_trajectory(path)
steps = traj.steps
assert np.all(np.diff(steps[:-1]) == 2000) and steps[-1] == sim.state.step   # every 2000 steps, and the end
frame = traj[-1]
print(f"{len(traj)} frames, steps {traj.steps[0]} ... {traj.steps[-1]}; the last one has {frame.n_sites} "
      f"sites and {len(frame.position) - frame.n_sites} wall spheres, types {frame.types}, "
      f"{len(frame.bonds)} contacts")
assert np.array_equal(frame.body_q, sim.state.q)           # the last frame is the settled state, exactly

# %% [markdown]
# ## The forces hold the grains up
#
# At rest, the forces that the walls exert on the grains carry their whole weight $N m g$. A contact
# between site $i$ and wall sphere $j$ pushes $i$ with $\mathbf F_i = -f_n\hat n + f_t\hat t$,
# $\hat n$ from $i$ to $j$ and $\hat t = (-n_y, n_x)$ (`granular.contacts`). Summing the $y$
# components over the wall bonds of the frame:

# %%
wall = frame.bond_type == 1
i, j = frame.bonds[wall].T
d = frame.position[j] - frame.position[i]
n = d / np.hypot(*d.T)[:, None]
t = np.column_stack([-n[:, 1], n[:, 0]])
F = -frame.normal_force[wall][:, None] * n + frame.tangential_force[wall][:, None] * t
weight = scene.n_grains * m * g
floor = np.array([frame.types[frame.typeid[k]] == "wall_floor" for k in j])
print(f"weight N m g = {weight:.4f} N; walls push up {F[:, 1].sum():.4f} N, "
      f"of which the floor {F[floor, 1].sum():.4f} N and the side walls {F[~floor, 1].sum():.4f} N (friction)")
assert abs(F[:, 1].sum() - weight) < 0.02 * weight

# %% [markdown]
# The side walls carry part of the weight by friction: the beginning of the **Janssen effect**
# (in a tall silo the pressure on the floor saturates with depth instead of growing with the weight).
#
# ## Force chains
#
# `ForceNetwork.from_frame` turns the bonds of a frame into segments between the touching centres;
# `draw_force_chains` draws them with width and colour proportional to $f_n$, here in units of a
# grain's weight $m g$.

# %%
import matplotlib

if "ipykernel" not in sys.modules:        # as a script, draw off-screen; in a notebook, show the figures
    matplotlib.use("Agg")
import matplotlib.pyplot as plt

from granular.analysis.forces import ForceNetwork, force_network
from granular.experiments import snapshot
from granular.plotting import save_figure                   # save_figure: figures/NN_*.png next to the run
from granular.plotting_forces import draw_force_chains

net = ForceNetwork.from_frame(frame)
same = force_network(sim, walls=False)                      # the same, from the simulation itself
assert np.array_equal(np.sort(net.normal[net.grain_grain]), np.sort(same.normal))
fig, ax = plt.subplots(figsize=(6, 6))
lines = draw_force_chains(ax, net, scale=s, force_unit=m * g, grains=snapshot(sim))
fig.colorbar(lines, ax=ax, shrink=0.7, label="$f_n$ / (m g)")
ax.set_title("force chains in the settled box")
ax.set_xlabel("x / σ")
ax.set_ylabel("y / σ")
fig.tight_layout()
save_figure(fig, "10_force_chains")
fn = net.normal[net.grain_grain] / (m * g)
strong = fn > fn.mean()
print(f"{strong.mean():.0%} of the grain contacts carry more than the mean force, and "
      f"{fn[strong].sum() / fn.sum():.0%} of the total; the strongest carries {fn.max():.1f} m g")
assert 0.2 < strong.mean() < 0.6 and fn[strong].sum() / fn.sum() > 0.5

# %% [markdown]
# A minority of the contacts, arranged in chains that run down to the floor and out to the walls,
# carries most of the load: the broad, roughly exponential distribution of contact forces of
# granular packings.
#
# ## Crystal domains: hexatic order with freud
#
# `granular.analysis.order` wraps freud: `hexatic_order` returns the complex $\psi_6$ of every disk
# (open boundaries here: the box is not periodic), `voronoi_packing_fraction` the area of each disk
# over the area of its Voronoi cell (NaN for the cells at the free surface, which no neighbour
# closes; the wall spheres are passed as `extra_points` so that they close the cells along the
# walls). The comparison: random points at the same density.

# %%
from granular.analysis import packing_fraction
from granular.analysis.order import hexatic_order, voronoi_packing_fraction

x, y = frame.position[:frame.n_sites].T
r = 0.5 * frame.diameter[:frame.n_sites]
walls = frame.position[frame.n_sites:]
psi = hexatic_order(x, y)
rng = np.random.default_rng(0)
xr, yr = rng.uniform(x.min(), x.max(), x.size), rng.uniform(y.min(), y.max(), y.size)
psi_random = hexatic_order(xr, yr)
phi = voronoi_packing_fraction(x, y, r, extra_points=walls)
top = y.max() - 2 * s
inside = np.isfinite(phi) & (y < top)
region = (0.5 * scene.wall_diameter * s, (scene.box_width - 0.5 * scene.wall_diameter) * s,
          0.5 * scene.wall_diameter * s, top)
phi_area = packing_fraction(x, y, r, region=region)
phi_voronoi = np.pi * np.sum(r[inside] ** 2) / np.sum(np.pi * r[inside] ** 2 / phi[inside])   # disks / cells
crystal = np.pi / (2 * np.sqrt(3))
print(f"mean |psi_6|: poured disks {np.abs(psi).mean():.2f}, random points {np.abs(psi_random).mean():.2f}")
print(f"packing fraction below the surface: Voronoi cells {phi_voronoi:.3f}, the box's area covered "
      f"{phi_area:.3f}; a perfect crystal: pi/(2 sqrt 3) = {crystal:.3f}")
assert np.abs(psi).mean() > np.abs(psi_random).mean() + 0.15
assert phi_area < phi_voronoi <= crystal + 1e-3

# %% [markdown]
# The Voronoi cells give each disk its own share of the space, and the disks are nearly as dense
# as the perfect crystal inside the domains. The box's covered area is lower: it also counts the
# looser layers along the walls, where the disks cannot interlock with the wall spheres, and the
# defects between domains: the **wall effect** on the packing fraction of a container.
#
# The phase of $\psi_6$ is six times the orientation of the local lattice, so colouring each disk by
# it shows the domains; the colour of $|\psi_6|$ shows where the order breaks (grain boundaries,
# the walls, the surface).

# %%
from matplotlib.collections import EllipseCollection

fig, axes = plt.subplots(1, 2, figsize=(10, 5), layout="constrained")
for ax, values, cmap, label in ((axes[0], np.angle(psi) / 6, "hsv", "orientation arg(ψ₆)/6 [rad]"),
                                (axes[1], np.abs(psi), "viridis", "|ψ₆|")):
    col = EllipseCollection(2 * r / s, 2 * r / s, np.zeros_like(r), units="xy",
                            offsets=np.column_stack([x, y]) / s, offset_transform=ax.transData, cmap=cmap)
    col.set_array(values)
    ax.add_collection(col)
    ax.set_xlim(x.min() / s - 1, x.max() / s + 1)
    ax.set_ylim(y.min() / s - 1, y.max() / s + 1)
    ax.set_aspect("equal")
    ax.set_xlabel("x / σ")
    fig.colorbar(col, ax=ax, shrink=0.7, label=label)
axes[0].set_title("crystal domains")
axes[1].set_title("hexatic order")
save_figure(fig, "10_hexatic_order")

# %% [markdown]
# ## Where to go next
#
# * The same file in OVITO: the how-to *Look at a run in OVITO* colours it by body or by force.
# * `granular repose --trajectory 1000` writes `trajectory.gsd` beside `result.json`, and its
#   `forces.png` shows the force chains of the settled box and of the pile.
# * A frame can start a new simulation: `frame.seed(sim)` (exact positions and velocities, but not a
#   bit-exact restart: the contact memory is not in a trajectory; use a checkpoint for that).

# %%
traj.close()
