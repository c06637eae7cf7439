# ---
# jupyter:
#   jupytext:
#     formats: py:percent,ipynb
#     text_representation:
#       extension: .py
#       format_name: percent
# ---

# %% [markdown]
# # 9. Writing a grain shape: the L-tromino
#
# The paper's grains are dimers, but nothing in the engine is specific to them: a grain is any rigid
# cluster of glued disks. In this tutorial we write a new shape, three disks glued in an **L** (a corner
# disk with one neighbour along each axis, like the tromino of the puzzle game), by subclassing
# `granular.grains.base.Grain`, and then
#
# 1. run the public conformance check `granular.testing.check_grain` on it;
# 2. derive its area, centre of mass and moment of inertia by hand, lenses and all, and compare them
#    with what the base class computed;
# 3. pour it into the paper's box next to disks and dimers, remove the wall, and compare the angles of
#    repose.
#
# `GRANULAR_FAST=1` (what the test suite uses) pours 30 grains of each shape once; the full run pours 60,
# five times each (about a minute).

# %%
import math
import os
import time

import numpy as np

from granular import Cluster, Dimer, Disk
from granular.errors import GranularError, check_positive
from granular.grains import sum_properties, union_properties
from granular.grains.base import Grain
from granular.testing import check_grain

FAST = os.environ.get("GRANULAR_FAST") == "1"

# %% [markdown]
# ## The class
#
# The contract of `Grain` is short: store your own parameters (validated, with a message that says how
# to fix them), call `super().__init__(**common)` **last**, and implement `_sites()`, returning the disk
# centres `(M, 2)` and radii `(M,)` in any frame you like. The base class then computes the exact mass
# properties of the union of the disks, moves the centre of mass to the origin (the body frame), makes
# the arrays read-only and freezes the object. `_repr_params` is optional, for a readable `repr`.
#
# The common keywords are those of every grain: `mass` *or* `density`, `mass_model` and `material`.

# %%
class LTromino(Grain):
    """Three equal disks in an L: a corner disk at the origin, one neighbour along x, one along y.

    Parameters
    ----------
    spacing : float
        Distance between the corner disk and each neighbour, > 0 [length].
    diameter : float, default 1.0
        Disk diameter, > 0 [length].
    """

    def __init__(self, spacing, diameter=1.0, **common):
        o = type(self).__name__
        self.spacing = check_positive(o, "spacing", spacing, "pass the corner-to-arm distance > 0 [length]")
        self.diameter = check_positive(o, "diameter", diameter, "pass a positive disk diameter [length]")
        super().__init__(**common)

    def _sites(self):
        s = self.spacing
        return np.array([[0.0, 0.0], [s, 0.0], [0.0, s]]), np.full(3, 0.5 * self.diameter)

    def _repr_params(self):
        return {"spacing": self.spacing, "diameter": self.diameter}


ell = LTromino(spacing=0.8, mass=1.0)
print(ell, "| sites:", ell.n_sites, "| offsets:", ell.offsets.round(4).tolist())
print(f"area {ell.area:.6f}, mass {ell.mass}, inertia {ell.inertia:.6f}, bounding radius {ell.bounding_radius:.4f}")

# %% [markdown]
# The object is immutable and validates its input, like the shipped grains:

# %%
try:
    LTromino(spacing=-1.0)
except GranularError as err:
    print(err)
try:
    ell.spacing = 2.0
except AttributeError as err:
    print(err)

# %% [markdown]
# ## The conformance check
#
# `check_grain` never trusts the grain's own bookkeeping: it recomputes the centroid, the area and
# $J/A$ (the inertia per unit mass) from `offsets` and `radii` alone, checks the shapes, dtypes and
# read-only flags of the arrays, turns the grain by six angles and checks that nothing changes, and
# checks that `bounding_radius` covers every disk. It is silent when the grain keeps the contract.

# %%
for s in (0.5, 0.75, 0.8, 1.0, 1.5):
    for common in ({"mass": 1.0}, {"density": 2.0}, {"mass": 1.0, "mass_model": "sum"}):
        check_grain(LTromino(spacing=s, **common))
print("check_grain passes for 5 spacings x 3 mass settings")

# %% [markdown]
# A `Cluster` of the same three disks is the same grain (`Cluster` is the general "any layout of
# disks" class); a subclass earns its keep by naming its parameters, validating them, and being the unit
# your own code and tests talk about.

# %%
same = Cluster([[0.0, 0.0], [0.8, 0.0], [0.0, 0.8]], diameters=1.0, mass=1.0)
assert np.allclose(same.offsets, ell.offsets, atol=1e-15) and abs(same.inertia - ell.inertia) < 1e-15

# %% [markdown]
# ## The mass properties by hand
#
# Take disks of radius $r = d/2$ at $\mathbf p_0 = (0, 0)$, $\mathbf p_1 = (s, 0)$, $\mathbf p_2 = (0, s)$,
# with $d/\sqrt2 \le s < d$: the corner disk overlaps each arm disk in a **lens**, and the two arm
# disks, $s\sqrt2 \ge d$ apart, do not overlap each other (so neither do the two lenses).
#
# **One lens.** Two circles of radius $r$ whose centres are $s$ apart cross on a chord that is seen
# from each centre under the half-angle $\alpha$, $\cos\alpha = s/(2r)$, at the distance $h = s/2$.
# The lens is two circular **segments** back to back; each is a sector of half-angle $\alpha$ minus the
# triangle from the centre to the chord:
#
# $$ A_{seg} = r^2(\alpha - \sin\alpha\cos\alpha), \qquad
#    \bar x = \frac{4 r\sin^3\alpha}{3\,(2\alpha - \sin 2\alpha)} $$
#
# ($\bar x$: the distance of the segment's centroid from its circle's centre). Its polar second moment
# about that centre is the sector's, $r^4\alpha/2$, minus the triangle's. For the triangle with apex
# at the centre, height $h$ and half-angle $\alpha$,
# $\int_0^h\!\int_{-x\tan\alpha}^{x\tan\alpha} (x^2 + y^2)\,dy\,dx = \tfrac{h^4}{2}\tan\alpha\,(1 + \tfrac13\tan^2\alpha)$, so
#
# $$ J_{seg,O} = \frac{r^4\alpha}{2} - \frac{h^4}{2}\tan\alpha\left(1 + \frac{\tan^2\alpha}{3}\right). $$
#
# The lens is centred on the midpoint $M$ of the two centres, at distance $s/2$ from each. The parallel
# axis theorem, $J_O = J_G + A\,\bar x^2$ and $J_M = J_G + A\,(\bar x - s/2)^2$, moves each segment's
# moment to $M$:
#
# $$ A_{lens} = 2A_{seg}, \qquad J_{lens,M} = 2\left[J_{seg,O} + A_{seg}\left(\frac{s^2}{4} - \bar x\,s\right)\right]. $$
#
# **The union** is the three disks minus the two lenses counted twice:
#
# $$ A = 3\pi r^2 - 2A_{lens}, \qquad
#    \mathbf c = \frac{\pi r^2(\mathbf p_0 + \mathbf p_1 + \mathbf p_2) - A_{lens}(\mathbf m_1 + \mathbf m_2)}{A}
#    = (c, c),\quad c = \frac{\pi r^2 s - A_{lens}\,s/2}{A}, $$
#
# with the lens centres $\mathbf m_1 = (s/2, 0)$, $\mathbf m_2 = (0, s/2)$, and, by the parallel axis
# theorem once more,
#
# $$ J = \sum_{k=0}^{2}\left(\frac{\pi r^4}{2} + \pi r^2\,|\mathbf p_k - \mathbf c|^2\right)
#      - \sum_{l=1}^{2}\left(J_{lens,M} + A_{lens}\,|\mathbf m_l - \mathbf c|^2\right),
#    \qquad I = m\,\frac{J}{A} . $$
#
# Checks at the ends of the range: at $s = d$, $\alpha = 0$ and the lenses vanish (three touching disks);
# at $s \to 0$ the formula does not apply (the arm disks overlap too).

# %%
def l_tromino_exact(s, d=1.0):
    """Area, centre of mass (c, c) and polar second moment J of the L-tromino, for d/sqrt(2) <= s <= d."""
    if not d / math.sqrt(2) <= s <= d:
        raise ValueError("the closed form holds for d/sqrt(2) <= s <= d")
    r = d / 2
    alpha = math.acos(s / (2 * r))
    if alpha == 0.0:                                   # s = d: touching disks, no lens
        a_seg = j_lens = 0.0
    else:
        a_seg = r * r * (alpha - math.sin(alpha) * math.cos(alpha))
        x_bar = 4 * r * math.sin(alpha) ** 3 / (3 * (2 * alpha - math.sin(2 * alpha)))
        h = s / 2
        j_seg_o = r ** 4 * alpha / 2 - h ** 4 / 2 * math.tan(alpha) * (1 + math.tan(alpha) ** 2 / 3)
        j_lens = 2 * (j_seg_o + a_seg * (s * s / 4 - x_bar * s))
    a_lens = 2 * a_seg
    area = 3 * math.pi * r * r - 2 * a_lens
    c = (math.pi * r * r * s - a_lens * s / 2) / area
    com = np.array([c, c])
    disks = np.array([[0.0, 0.0], [s, 0.0], [0.0, s]])
    lenses = np.array([[s / 2, 0.0], [0.0, s / 2]])
    J = sum(math.pi * r ** 4 / 2 + math.pi * r * r * np.sum((p - com) ** 2) for p in disks)
    J -= sum(j_lens + a_lens * np.sum((m - com) ** 2) for m in lenses)
    return area, com, J


print(f"{'s/d':>5s} {'A (formula)':>13s} {'A (grain)':>13s} {'I (formula)':>13s} {'I (grain)':>13s} "
      f"{'I, sum of disks':>15s}")
for s in np.linspace(1 / math.sqrt(2), 1.0, 7):
    g = LTromino(spacing=s, mass=1.0)
    area, com, J = l_tromino_exact(s)
    naive = LTromino(spacing=s, mass=1.0, mass_model="sum")
    print(f"{s:5.3f} {area:13.10f} {g.area:13.10f} {J / area:13.10f} {g.inertia:13.10f} {naive.inertia:15.10f}")
    assert abs(g.area - area) <= 1e-12 * area                           # the area of the union
    assert abs(g.inertia - g.mass * J / area) <= 1e-12 * g.inertia      # I = m J / A
    # the body frame: the offsets are the input centres minus the centre of mass
    assert np.allclose(g.offsets, np.array([[0.0, 0.0], [s, 0.0], [0.0, s]]) - com, atol=1e-12)

# %% [markdown]
# The formula and the grain agree to rounding (the base class computes the union by integrating along
# its boundary arcs, `granular.grains.geometry`, a different route to the same numbers). The last
# column is what the naive sum of disks would claim (tutorial 3): it counts the lenses twice, at the
# elbow, near the axis of rotation, so it underestimates the moment of inertia, by 5 % at $s = 0.8$.

# %%
import sys

import matplotlib

if "ipykernel" not in sys.modules:        # as a script, draw off-screen; in a notebook, show the figures
    matplotlib.use("Agg")
import matplotlib.pyplot as plt

from granular.plotting import draw_grains, save_figure   # save_figure: figures/NN_*.png, next to the run


def drawable(grains, centers, angles):
    xs, ys, rs, bodies = [], [], [], []
    for b, (g, c, th) in enumerate(zip(grains, centers, angles)):
        sites = np.asarray(c) + g.rotated(th)
        xs += sites[:, 0].tolist()
        ys += sites[:, 1].tolist()
        rs += g.radii.tolist()
        bodies += [b] * g.n_sites
    return {"x": xs, "y": ys, "r": rs, "body": bodies, "walls": {}}


shapes = [Disk(mass=1.0), Dimer(0.6, mass=1.0), LTromino(1 / math.sqrt(2), mass=1.0), ell, LTromino(1.0, mass=1.0)]
names = ["disk", "dimer e = 0.6", "L, s = 0.707", "L, s = 0.8", "L, s = 1"]
centers = [[2.6 * k, 0.0] for k in range(len(shapes))]
fig, ax = plt.subplots(figsize=(10, 2.6))
draw_grains(ax, drawable(shapes, centers, [0.0] * len(shapes)), cmap="Pastel1")
ax.plot(*np.array(centers).T, "r+", ms=10)
for (cx, _), name, g in zip(centers, names, shapes):
    ax.text(cx, -1.5, f"{name}\nI = {g.inertia:.3f}", ha="center", fontsize=7)
ax.set_ylim(-2.0, 1.6)
ax.set_axis_off()
fig.tight_layout()
save_figure(fig, "09_shapes")

# %% [markdown]
# ## The angle of repose: disks, dimers and L-trominoes
#
# `granular.experiments.runs.run_repose` builds its dimers itself (from `scene.grains(rng)`), but the pieces
# it is made of take any grains: `PaperScene.simulation(grains)` builds the paper's box with rough
# walls and law, `PaperScene.pour_region(grains)` sizes the pouring region for their bounding radius,
# the `Pour` and `RemoveWall` protocols do the two stages (tutorial 5), and
# `granular.experiments.runs.measure_pile` measures $h(x)$ and fits the angle. So the experiment for a new
# shape is a few lines.
#
# Every grain has the same mass, $m = 1$ g, as in the paper, and the disks have $\sigma = 1$ mm. The
# scene is the small, fast one of tutorial 5 (a box 8 σ wide, a looser rest threshold and a coarser time
# step): the point is the method, not the third digit.

# %%
from granular.experiments import measure_pile, snapshot
from granular.experiments.presets import PaperScene
from granular.protocols import Pour, RemoveWall, RestCriterion

n_grains, seeds = (30, [1]) if FAST else (60, [1, 2, 3, 4, 5])
scene = PaperScene().quick().with_(n_grains=n_grains, box_width=8.0, floor_length=40.0, rest_threshold=1e-3,
                                   dt_fraction=0.06)
sigma = scene.sigma
candidates = {
    "disk": Disk(diameter=sigma, mass=scene.mass),
    "dimer (e = 0.6 σ)": Dimer(0.6 * sigma, diameter=sigma, mass=scene.mass),
    "L-tromino (s = 0.8 σ)": LTromino(0.8 * sigma, diameter=sigma, mass=scene.mass),
}
for grain in candidates.values():
    check_grain(grain)


def repose(grain, seed):
    """Pour scene.n_grains copies of grain, remove the right wall, measure. Returns (angle, sim, reports)."""
    grains = [grain] * scene.n_grains                 # one immutable template, many bodies
    sim = scene.simulation(grains)
    rest = RestCriterion(threshold=scene.rest_threshold, max_time=scene.max_time)
    pour = Pour(grains, scene.pour_region(grains), rng=seed, rest=rest).execute(sim)
    removal = RemoveWall("right", rest=rest).execute(sim)
    return measure_pile(sim, scene)["lsq"]["angle"], sim, (pour, removal)


angles, piles = {}, {}
t0 = time.perf_counter()
for name, grain in candidates.items():
    angles[name] = []
    for seed in seeds:
        angle, sim, (pour, removal) = repose(grain, seed)
        assert pour.completed and removal.completed, (name, seed, pour.message, removal.message)
        angles[name].append(angle)
        piles.setdefault(name, sim)
        print(f"{name:22s} seed {seed}: angle {angle:5.2f} deg ({removal.data['escaped']} grains fell off the "
              f"floor; {sim.state.step} steps, {pour.wall_time + removal.wall_time:.1f} s)")
print(f"{len(candidates) * len(seeds)} piles in {time.perf_counter() - t0:.0f} s")
summary = {}
for name, a in angles.items():
    sem = np.std(a, ddof=1) / math.sqrt(len(a)) if len(a) > 1 else float("nan")
    summary[name] = (float(np.mean(a)), sem)
    print(f"{name:22s}: {np.mean(a):5.2f} +- {sem:.2f} deg over {len(a)} pile(s)")
    assert all(2.0 < x < 45.0 for x in a), (name, a)       # a pile, not a heap of rubble or a flat layer
if len(seeds) > 1:                                         # differences in units of their standard error
    names = sorted(summary, key=lambda k: summary[k][0])
    for lo, hi in zip(names, names[1:]):
        (m1, s1), (m2, s2) = summary[lo], summary[hi]
        print(f"{hi} - {lo}: {m2 - m1:+.2f} deg = {(m2 - m1) / math.hypot(s1, s2):.1f} standard errors")

# %%
fig, axes = plt.subplots(len(piles), 1, figsize=(9, 2.2 * len(piles)), sharex=True)
for ax, (name, sim) in zip(axes, piles.items()):
    draw_grains(ax, snapshot(sim), scale=sigma)
    ax.set_title(f"{name}: {angles[name][0]:.1f}°", fontsize=9)
    ax.set_xlim(-1, 30)
    ax.set_ylim(-1, 12)
fig.tight_layout()
save_figure(fig, "09_piles")

# %% [markdown]
# ## Reading the numbers
#
# With so few grains one pile is a noisy sample: the scatter between seeds is a few degrees, so a single
# pile per shape (the fast mode) does not rank the shapes at all. Compare means over seeds, with their
# standard errors, as the full mode prints: a difference of one or two standard errors is not a result.
# And before reading a difference as an effect of the *shape*, keep in mind what else differs:
#
# * the paper's law has **no static friction** (tutorial 5): a disk on a slope rolls and a grain that
#   cannot roll creeps, so what holds a pile is geometry, how grains wedge between their neighbours and
#   the rough floor. An L can hook into the gaps of the pile in ways a dimer cannot;
# * every shape has the same mass here, as in the paper, but not the same size: the L covers 1.6 times
#   the area of the dimer and 2.8 times that of the disk, so in the same 8 σ box the same number of
#   grains makes a taller column of fewer, larger grains (the box is only four L's wide), which then
#   spreads further when the wall goes. Finite-size effects of this kind are part of what you measure;
#   compare piles of equal area, in wider boxes, before crediting the shape.
#
# Whatever you measure with a new shape, `check_grain` in your test file keeps it honest: a grain whose
# mass properties are wrong still pours, settles and gives an angle, just the wrong one.
