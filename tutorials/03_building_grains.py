# ---
# jupyter:
#   jupytext:
#     formats: py:percent,ipynb
#     text_representation:
#       extension: .py
#       format_name: percent
# ---

# %% [markdown]
# # 3. Building grains: disks, dimers, chains, clusters
#
# Gallas and Sokolowski build non-spherical grains by gluing disks together rigidly (their Fig. 1):
# (a) a chain of collinear disks, (b) three disks in a plane, (c) the grain of the paper, a **dimer**
# of two disks whose centres are a distance $e$ apart, the *elongation*. $e = 0$ is the spherical
# limit; at $e = \sigma$ (the disk diameter) the two disks just touch.
#
# In `granular` a grain is an immutable **template**: the body-frame centres of its disks ("sites",
# `offsets`, shape `(M, 2)`, centre of mass at the origin), their `radii`, and the mass properties
# `mass` $m$ and polar moment of inertia `inertia` $I$. The simulation copies them into every body
# that uses the template. This tutorial builds each kind of grain, derives the area of two
# overlapping disks and shows why adding up disks gets the mass properties wrong, draws populations
# of the paper's classes A-D, and checks a home-made grain with `check_grain`.

# %%
import os

import numpy as np

from granular import Cluster, Dimer, Disk, RigidChain, dimer_population
from granular.grains import sum_properties, union_properties
from granular.testing import check_grain

FAST = os.environ.get("GRANULAR_FAST") == "1"

# %% [markdown]
# ## A gallery
#
# All lengths in units of the disk diameter $\sigma = 1$, every grain with mass $m = 1$ (as in the
# paper, where every grain weighs 1 g whatever its shape). `bounding_radius` is the radius of the
# smallest circle about the centre of mass that holds the grain; the pouring protocol sizes its
# placement cells with it, and the time-step advisor uses it as the longest lever arm of a contact.

# %%
gallery = {
    "Disk": Disk(diameter=1.0, mass=1.0),
    **{f"Dimer e={e:g}": Dimer(elongation=e, mass=1.0) for e in (0.25, 0.5, 0.75, 1.0)},
    "RigidChain M=4": RigidChain(diameters=1.0, spacing=0.5, n_sites=4, mass=1.0),    # Fig. 1a
    "Cluster.trimer": Cluster.trimer(spacing=0.5, mass=1.0),                          # Fig. 1b
}
print(f"{'grain':16s} {'sites':>5s} {'area':>7s} {'inertia':>8s} {'bounding r':>10s}")
for name, g in gallery.items():
    print(f"{name:16s} {g.n_sites:5d} {g.area:7.4f} {g.inertia:8.4f} {g.bounding_radius:10.4f}")
assert gallery["Disk"].inertia == 0.125                        # m r^2 / 2
assert all(g.inertia > gallery["Disk"].inertia for name, g in gallery.items() if name != "Disk")

# %% [markdown]
# To draw them we use `granular.plotting.draw_grains`, which takes a *snapshot*: site positions
# `x, y`, radii `r` and the owning `body` of each site (the same dict that
# `granular.plotting.snapshot(sim)` makes from a running simulation; `granular.plotting.draw(sim)` does
# both in one call, walls and labelled axes included). Each grain is placed with
# its centre of mass at $X_b$, turned by an angle $\theta_b$: a site sits at
# $\mathbf r_s = \mathbf X_b + R(\theta_b)\,\mathbf a_s$, which is what `grain.rotated(theta)` computes.

# %%
import sys

import matplotlib

if "ipykernel" not in sys.modules:        # as a script, draw off-screen; in a notebook, show the figures
    matplotlib.use("Agg")
import matplotlib.pyplot as plt

from granular.plotting import draw_grains, save_figure   # save_figure: figures/NN_*.png, next to the run


def snapshot_of(grains, centers, angles):
    """A drawable snapshot of grains placed at ``centers`` (n, 2) and turned by ``angles`` (n,)."""
    xs, ys, rs, bodies = [], [], [], []
    for b, (g, c, th) in enumerate(zip(grains, centers, angles)):
        sites = np.asarray(c) + g.rotated(th)
        xs += sites[:, 0].tolist()
        ys += sites[:, 1].tolist()
        rs += g.radii.tolist()
        bodies += [b] * g.n_sites
    return {"x": xs, "y": ys, "r": rs, "body": bodies, "walls": {}}


grains = list(gallery.values())
centers = np.column_stack([np.arange(len(grains)) * 2.6, np.zeros(len(grains))])
angles = np.where([isinstance(g, Cluster) for g in grains], 0.0, np.pi / 2)   # stand the chains upright
fig, ax = plt.subplots(figsize=(11, 2.8))
draw_grains(ax, snapshot_of(grains, centers, angles))
ax.plot(centers[:, 0], centers[:, 1], "r+", ms=8, label="centre of mass")
for (cx, _), name in zip(centers, gallery):
    ax.text(cx, -2.0, name, ha="center", fontsize=7)
ax.set_ylim(-2.4, 1.8)
ax.legend(loc="upper right", fontsize=7)
ax.set_axis_off()
fig.tight_layout()
save_figure(fig, "03_grain_classes")

# %% [markdown]
# ## The exact area of two overlapping disks
#
# Two disks of radius $r$ whose centres are $d < 2r$ apart overlap in a **lens**. The two circles cross
# where the common chord is, at the distance $d/2$ from each centre; seen from a centre, the crossing
# points lie at the angles $\pm\alpha$ from the line of centres, with $\cos\alpha = d/(2r)$. The lens
# is two circular segments, each a sector of angle $2\alpha$ minus the triangle spanned by the chord:
#
# $$ A_{seg} = r^2\alpha - \frac d2\, r\sin\alpha
#     = r^2 \arccos\frac{d}{2r} - \frac d2 \sqrt{r^2 - \frac{d^2}{4}}, $$
#
# $$ A_{lens}(d) = 2A_{seg} = 2r^2\arccos\frac{d}{2r} - \frac d2\sqrt{4r^2 - d^2}, \qquad
#    A_{union} = 2\pi r^2 - A_{lens}. $$
#
# Checks: $d = 0$ gives $A_{lens} = \pi r^2$ (the disks coincide), $d = 2r$ gives 0 (they touch).
# `granular.grains.union_properties` does not use this formula: it finds the boundary arcs of any
# union of disks and integrates along them with Green's theorem. We compare the two for two unit
# disks ($r = 1$):

# %%
def lens_area(d, r=1.0):
    return 2 * r * r * np.arccos(d / (2 * r)) - d / 2 * np.sqrt(4 * r * r - d * d)


for d in np.linspace(0.0, 2.0, 9):
    exact = union_properties([[0.0, 0.0], [d, 0.0]], [1.0, 1.0]).area
    formula = 2 * np.pi - lens_area(d)
    print(f"d = {d:5.3f}: union_properties {exact:.12f}, 2 pi - A_lens {formula:.12f}")
    assert abs(exact - formula) <= 1e-12 * formula

# %% [markdown]
# The polar second moment $J = \iint_U |\mathbf r - \mathbf c|^2\,dA$ of the union (the moment of
# inertia per unit density) has no formula as short, so we check `union_properties` against a brute
# force Monte Carlo estimate: throw random points into the bounding box and keep those inside some
# disk. (The statistical error of $n$ points is of order $1/\sqrt n$.)

# %%
rng = np.random.default_rng(0)
n_mc = 200_000 if FAST else 2_000_000
d = 1.2
centers2, radii2 = np.array([[0.0, 0.0], [d, 0.0]]), np.array([1.0, 1.0])
box = (-1.0, d + 1.0, -1.0, 1.0)
pts = rng.uniform([box[0], box[2]], [box[1], box[3]], size=(n_mc, 2))
inside = np.any(np.hypot(pts[:, None, 0] - centers2[:, 0], pts[:, None, 1] - centers2[:, 1]) < radii2, axis=1)
box_area = (box[1] - box[0]) * (box[3] - box[2])
area_mc = box_area * inside.mean()
c_mc = pts[inside].mean(axis=0)
J_mc = box_area * np.mean(np.where(inside, np.sum((pts - c_mc) ** 2, axis=1), 0.0))
p = union_properties(centers2, radii2)
print(f"area: exact {p.area:.5f}, Monte Carlo {area_mc:.5f};  J: exact {p.second_moment:.5f}, "
      f"Monte Carlo {J_mc:.5f} ({n_mc} points)")
assert abs(area_mc / p.area - 1) < 0.01 and abs(J_mc / p.second_moment - 1) < 0.01

# %% [markdown]
# ## What the naive sum of disks gets wrong
#
# A common shortcut gives each disk of a cluster the mass of a full disk, counting every overlap
# twice: $A_\Sigma = \sum_k \pi r_k^2$ and
# $J_\Sigma = \sum_k (\pi r_k^4/2 + \pi r_k^2 |\mathbf c_k - \mathbf c_\Sigma|^2)$ (each disk's own
# moment plus the parallel-axis term). `granular` keeps it as `mass_model="sum"` so that its error can
# be shown; the default `mass_model="exact"` uses the union. For a dimer of unit-diameter disks:
#
# * at a fixed **density** the sum's mass is too large by $A_\Sigma/A - 1$ (100% at $e = 0$, where the
#   two disks coincide);
# * at a fixed **mass** (the paper's choice) the area drops out of the mass but not of the inertia,
#   $I = m J/A$: the error is $(J_\Sigma/A_\Sigma)/(J/A) - 1$. It vanishes at $e = 0$ (two coincident
#   disks have the radius of gyration of one) and at $e \ge \sigma$ (no overlap). In between the
#   doubly counted lens sits at the centre of the grain: the sum puts too much of the mass near the
#   axis of rotation, and its moment of inertia comes out too *small*.

# %%
elongations = np.linspace(0.0, 1.1, 23)
area_err, inertia_err = [], []
for e in elongations:
    exact, naive = Dimer(e, mass=1.0), Dimer(e, mass=1.0, mass_model="sum")
    area_err.append(naive.area / exact.area - 1)
    inertia_err.append(naive.inertia / exact.inertia - 1)
area_err, inertia_err = np.array(area_err), np.array(inertia_err)
print(f"{'e/sigma':>7s} {'area exact':>10s} {'area sum':>9s} {'area err':>9s} {'I exact':>8s} "
      f"{'I sum':>8s} {'I err':>7s}   (m = 1)")
for e in (0.0, 0.2, 0.4, 0.5, 0.6, 0.8, 1.0):
    ex, nv = Dimer(e, mass=1.0), Dimer(e, mass=1.0, mass_model="sum")
    print(f"{e:7.2f} {ex.area:10.4f} {nv.area:9.4f} {nv.area / ex.area - 1:9.1%} {ex.inertia:8.4f} "
          f"{nv.inertia:8.4f} {nv.inertia / ex.inertia - 1:7.2%}")
assert abs(area_err[0] - 1.0) < 1e-12                       # coincident disks: counted twice
assert np.all(np.diff(area_err) <= 1e-12)                   # the error shrinks as the overlap does
assert abs(area_err[-1]) < 1e-12 and abs(inertia_err[-1]) < 1e-12   # e > sigma: no overlap, no error
assert inertia_err[1:-3].max() < 0                          # in between, the sum understates I

# %%
fig, ax = plt.subplots(figsize=(6, 3.5))
ax.plot(elongations, 100 * area_err, "o-", ms=3, label="area (= mass at fixed density)")
ax.plot(elongations, 100 * inertia_err, "s-", ms=3, label="moment of inertia at fixed mass")
ax.axhline(0, color="k", lw=0.5)
ax.set_xlabel("elongation e / σ")
ax.set_ylabel("sum of disks: relative error [%]")
ax.set_title("dimer of two unit-diameter disks")
ax.legend(fontsize=8)
fig.tight_layout()
save_figure(fig, "03_sum_of_disks_error")

# %% [markdown]
# ## Populations: the paper's classes A-D
#
# The paper sorts media of dimers (disk diameters $\sigma_1, \sigma_2$, elongation $e$) into four
# classes; `dimer_population(n, grain_class, ...)` builds `n` grains of one class:
#
# | class | diameters $\sigma_1, \sigma_2$ | elongation $e$ |
# |---|---|---|
# | A | equal, constant | constant |
# | B | different, both constant | constant |
# | C | random | constant |
# | D | random | random |
#
# The paper gives no distributions; `granular`'s defaults are uniform on $[0.8, 1.2]\,\sigma$ for each
# diameter and uniform on $[0, 2e]$ for the elongation of class D (mean $e$); pass your own as
# callables `(rng, size) -> array`. The random classes need an explicit `numpy.random.Generator`
# (or an int seed): the global NumPy random state is never used, so a seed reproduces a population.
# Identical grains share one immutable template.

# %%
n_pop = 500 if FAST else 5000
global_state = np.random.get_state()[1].copy()
pops = {
    "A": dimer_population(n_pop, "A", elongation=0.5, mass=1.0),
    "B": dimer_population(n_pop, "B", diameter2=0.7, elongation=0.5, mass=1.0),
    "C": dimer_population(n_pop, "C", elongation=0.5, mass=1.0, rng=np.random.default_rng(1)),
    "D": dimer_population(n_pop, "D", elongation=0.5, mass=1.0, rng=np.random.default_rng(2)),
}
assert np.array_equal(np.random.get_state()[1], global_state)     # global random state untouched

stats = {}
for cls, pop in pops.items():
    diam = np.array([g.diameters for g in pop]).ravel()
    elong = np.array([g.elongation for g in pop])
    stats[cls] = (diam, elong)
    print(f"class {cls}: {len({id(g) for g in pop}):5d} distinct templates; diameters in "
          f"[{diam.min():.3f}, {diam.max():.3f}], elongation in [{elong.min():.3f}, {elong.max():.3f}], "
          f"mean e = {elong.mean():.3f}")

assert len({id(g) for g in pops["A"]}) == 1                       # class A: one shape, shared
assert np.ptp(stats["D"][1]) > 0.5 and np.ptp(stats["D"][0]) > 0.2  # class D: sizes and e vary
assert np.ptp(stats["C"][1]) == 0                                 # class C: e constant
again = dimer_population(n_pop, "D", elongation=0.5, mass=1.0, rng=np.random.default_rng(2))
assert [g.elongation for g in again] == list(stats["D"][1])       # same seed, same population

# %%
fig, axes = plt.subplots(2, 4, figsize=(11, 4.5), sharex="row")
for k, (cls, (diam, elong)) in enumerate(stats.items()):
    axes[0, k].hist(diam, bins=np.linspace(0.6, 1.3, 36), color=f"C{k}")
    axes[0, k].set_title(f"class {cls}")
    axes[1, k].hist(elong, bins=np.linspace(0.0, 1.05, 36), color=f"C{k}")
axes[0, 0].set_ylabel("disk diameters σ1, σ2")
axes[1, 0].set_ylabel("elongation e")
for ax in axes[1]:
    ax.set_xlabel("σ units")
fig.tight_layout()
save_figure(fig, "03_populations")

# %% [markdown]
# A few grains of class D, drawn at random angles: same mass, different shapes.

# %%
few = pops["D"][:12]
draw_rng = np.random.default_rng(3)
centers = np.column_stack([np.arange(12) % 6 * 2.2, -(np.arange(12) // 6) * 2.2])
fig, ax = plt.subplots(figsize=(8, 3.2))
draw_grains(ax, snapshot_of(few, centers, draw_rng.uniform(0, 2 * np.pi, 12)))
ax.set_axis_off()
fig.tight_layout()
save_figure(fig, "03_chains")

# %% [markdown]
# ## Your own grain, checked
#
# Any layout of disks is a `Cluster`: pass the centres (any frame) and diameters. Here an L of five
# unit disks half a diameter apart. The centre of mass of the union is *not* the mean of the centres:
# the corner disk overlaps two neighbours, so less of its area counts, and the centre of mass moves
# away from the corner (the body frame, whose origin is the centre of mass, moves with it).
#
# `check_grain` is the contract every grain must meet before a simulation can use it, written as
# one function you can call in your own tests: the arrays have the right shapes and are read-only,
# the recomputed centroid is at the origin, the area and $I/m = J/A$ match an independent computation
# from the sites, rotating the grain does not change its mass properties, the bounding radius covers
# every site. It raises `AssertionError` naming the failed check, and returns nothing otherwise.

# %%
L_centers = [[0.0, 0.0], [0.5, 0.0], [1.0, 0.0], [0.0, 0.5], [0.0, 1.0]]
ell = Cluster(L_centers, diameters=1.0, mass=1.0)
check_grain(ell)
check_grain(Cluster(L_centers, diameters=1.0, mass=1.0, mass_model="sum"))
mean_of_centres = np.mean(L_centers, axis=0)
com = mean_of_centres - ell.offsets.mean(axis=0)          # where the body origin sits in the input frame
print(f"L-shaped cluster: area {ell.area:.4f} (sum of disks {5 * np.pi / 4:.4f}), inertia {ell.inertia:.4f}")
print(f"mean of the centres {mean_of_centres.round(4)}, centre of mass of the union {com.round(4)}")
assert np.allclose(union_properties(ell.offsets, ell.radii).centroid, 0.0, atol=1e-12)
assert not np.allclose(com, mean_of_centres)

# %% [markdown]
# And what a failure looks like. A grain class that reports the naive sum-of-disks inertia next to the
# exact area (an easy slip when a grain class computes its own mass properties) is caught:

# %%
class SloppyL(Cluster):
    @property
    def inertia(self):
        return self.mass * sum_properties(self.offsets, self.radii).second_moment / (5 * np.pi / 4)


try:
    check_grain(SloppyL(L_centers, diameters=1.0, mass=1.0))
    caught = None
except AssertionError as err:
    caught = err
print(caught)
assert caught is not None and "check_grain[inertia]" in str(caught)

# %%
fig, ax = plt.subplots(figsize=(3.5, 3.5))
draw_grains(ax, snapshot_of([ell], [[0.0, 0.0]], [0.0]), cmap="Pastel2")
ax.plot(0.0, 0.0, "r+", ms=12, label="centre of mass")
ax.plot(*ell.offsets.mean(axis=0), "kx", ms=8, label="mean of the centres")
ax.legend(fontsize=7, loc="upper right")
fig.tight_layout()
save_figure(fig, "03_cluster")
