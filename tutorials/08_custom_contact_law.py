# ---
# jupyter:
#   jupytext:
#     formats: py:percent,ipynb
#     text_representation:
#       extension: .py
#       format_name: percent
# ---

# %% [markdown]
# # 8. Writing a contact law: cohesion
#
# Dry sand pours; wet sand, flour and fine powders stick. The difference is **cohesion**: an attraction
# between grains (capillary bridges, van der Waals forces) that the laws shipped with `granular` do not
# have. In this tutorial we write a cohesive law ourselves, by subclassing
# `granular.contact_laws.ContactLaw`, and then
#
# 1. run the public conformance suite `granular.testing.check_contact_law` on it, and show that it
#    catches two plausible mistakes;
# 2. derive, from an energy balance, the **capture velocity** below which two cohesive disks that
#    collide stay stuck together, and the restitution coefficient above it, and compare both with
#    simulated collisions;
# 3. show what cohesion does to a heap: a block of frictionless disks that flows flat like a liquid
#    when dry stands like a solid when cohesive;
# 4. write the same law once more as a `ScalarLaw`, a function of one contact, which the compiled engine
#    compiles into its contact loop: a student's law at compiled speed, no C++.
#
# `GRANULAR_FAST=1` (what the test suite uses) runs fewer collisions and a smaller block.

# %%
import math
import os
import time

import numpy as np

from granular import Disk, FlatWall, Simulation
from granular.contact_laws import ContactLaw
from granular.errors import check_nonnegative, check_positive
from granular.testing import check_contact_law
from granular.testing.contact_laws import CONTACT_LAW_CHECKS

FAST = os.environ.get("GRANULAR_FAST") == "1"

# %% [markdown]
# ## What a law is asked to do
#
# The engine hands a law a `Contacts` batch: the **touching** pairs of sites only, each with its overlap
# $\delta = r_i + r_j - |\mathbf r_j - \mathbf r_i| > 0$, the normal approach velocity
# $v_n = \dot\delta$, the reduced mass $m^* = m_i m_j/(m_i + m_j)$ (`c.effective_mass`) and more. The law
# returns the normal force magnitude $f_n$ (positive repels); the engine turns it into
# $\mathbf F_i = -f_n\hat n$, $\mathbf F_j = -\mathbf F_i$, and sets the force of every pair with
# $\delta \le 0$ to zero. (See the *Contact laws* concept page for the full contract.)
#
# That last rule shapes our law: an attraction must act while the sites overlap. So we give every disk
# a thin **shell**: the site radius $r$ is the outer radius of the shell, and the first $w$ of overlap
# is the shell region, where the grains attract; beyond it the hard cores touch and repel with a
# linear spring-dashpot (the law of tutorial 1, shifted by $w$):
#
# $$
# f_n(\delta, v_n) = \begin{cases}
#   -\dfrac{\pi W}{2w}\,\sin\dfrac{\pi\delta}{w} & 0 < \delta \le w \quad\text{(shell: attraction)}\\[2ex]
#   k\,(\delta - w) + \gamma\,m^*\,v_n & \delta > w \quad\text{(cores: spring and dashpot)}
# \end{cases}
# $$
#
# The shell force is the derivative of a smooth potential well of depth $W$,
#
# $$
# E_n(\delta) = \begin{cases}
#   -\dfrac W2\left(1 - \cos\dfrac{\pi\delta}{w}\right) & 0 < \delta \le w\\[2ex]
#   -W + \tfrac12 k\,(\delta - w)^2 & \delta > w
# \end{cases}
# \qquad f_n = \frac{\partial E_n}{\partial\delta}\ \text{at}\ v_n = 0,
# $$
#
# continuous with a continuous derivative: the force is zero at the outer edge of the shell, pulls
# hardest, $F_{max} = \pi W/(2w)$, half-way in, and is zero again where the cores meet. The well is
# $W = \int_0^w |f_n|\,d\delta$ deep: that is the work needed to pull two touching grains apart. The
# shell has no dashpot, so it stores and returns energy without loss; all the dissipation is in the
# cores. The law is frictionless (`has_tangential = False`), to keep the physics in one direction.
#
# Two more things the time-step advisor and the checks need:
#
# * `critical_frequency`: the angular frequency $\omega_0 = \sqrt{k_{max}/m^*}$ of the stiffest part of
#   the law. The shell is a spring too, with stiffness up to
#   $|\partial^2 E_n/\partial\delta^2| = \pi^2 W/(2w^2)$, so $k_{max}$ is the larger of that and $k$.
# * `normal_energy`: the potential above. It is what `sim.energies()` reports, and the suite checks
#   that its derivative is the force.

# %%
class CohesiveShell(ContactLaw):
    r"""A linear spring-dashpot core inside an attractive shell of width ``width`` and depth ``depth``.

    f_n = -(pi W / 2w) sin(pi delta / w)        for 0 < delta <= w   (attraction, no dissipation)
    f_n = k (delta - w) + gamma m* v_n          for delta > w        (the cores touch)
    """

    name = "cohesive-shell"
    history_size = 0           # no per-contact memory
    has_tangential = False     # frictionless

    def __init__(self, stiffness=200.0, damping=0.0, depth=1e-3, width=0.01):
        o = type(self).__name__
        self.stiffness = check_positive(o, "stiffness", stiffness, "pass k > 0 [force/length]")
        self.damping = check_nonnegative(o, "damping", damping, "pass gamma >= 0 [1/time]")
        self.depth = check_nonnegative(o, "depth", depth, "pass the well depth W >= 0 [energy]; 0 is dry")
        self.width = check_positive(o, "width", width, "pass the shell width w > 0 [length]")

    def normal_force(self, c):
        d, w, W = c.overlap, self.width, self.depth
        shell = -(math.pi * W / (2.0 * w)) * np.sin(np.pi * np.clip(d, 0.0, w) / w)
        core = self.stiffness * (d - w) + self.damping * c.effective_mass * c.vn
        return np.where(d <= w, shell, core)

    def normal_energy(self, c):
        d, w, W = c.overlap, self.width, self.depth
        shell = -0.5 * W * (1.0 - np.cos(np.pi * np.clip(d, 0.0, w) / w))
        core = -W + 0.5 * self.stiffness * (d - w) ** 2
        return np.where(d <= w, shell, core)

    def critical_frequency(self, mass, radius, contact_mass=None):
        m = mass if contact_mass is None else contact_mass
        k_shell = math.pi ** 2 * self.depth / (2.0 * self.width ** 2)
        return math.sqrt(max(self.stiffness, k_shell) / m)

    # ---- closed forms (derived below) -------------------------------------------------------
    def core_restitution(self, m_eff):
        """Restitution of the core collision alone, e = exp(-gamma t_c / 2) (tutorial 1)."""
        w0, beta = math.sqrt(self.stiffness / m_eff), 0.5 * self.damping
        return math.exp(-beta * math.pi / math.sqrt(w0 * w0 - beta * beta))

    def capture_velocity(self, m_eff):
        """Approach speed below which a collision ends bound: sqrt(2W/m*) sqrt(1 - e^2) / e."""
        e = self.core_restitution(m_eff)
        return math.sqrt(2.0 * self.depth / m_eff) * math.sqrt(1.0 - e * e) / e

    def restitution(self, u0, m_eff):
        """Effective restitution at approach speed u0: sqrt(e^2 - (1 - e^2) 2W / (m* u0^2)), 0 if captured."""
        e = self.core_restitution(m_eff)
        return math.sqrt(max(e * e - (1.0 - e * e) * 2.0 * self.depth / (m_eff * u0 * u0), 0.0))


# %% [markdown]
# The parameters, in units of the disk diameter $d = 1$ and mass $m = 1$: a core stiffness $k = 200$
# with a little damping $\gamma = 2$ (a core restitution of 0.85 for two disks, $m^* = 1/2$), and a shell
# 1 % of a diameter wide with a well $W = 3\times10^{-3}$ deep.

# %%
law = CohesiveShell(stiffness=200.0, damping=2.0, depth=3e-3, width=0.01)
m_eff = 0.5                                       # two disks of mass 1
print(law)
print(f"core restitution e = {law.core_restitution(m_eff):.4f}, strongest pull F_max = "
      f"{math.pi * law.depth / (2 * law.width):.3f}, capture velocity u_c = {law.capture_velocity(m_eff):.4f}")

# %% [markdown]
# ## The conformance suite
#
# `check_contact_law(law)` runs its checks and raises a `ConformanceError` (an `AssertionError`) naming
# the first that fails and the contact where it failed (it is silent when all pass): no force without
# overlap, Newton's third law, rotation and mirror equivariance, a batch gives the same numbers as its
# rows, inputs are not mutated, $f_n = \partial E_n/\partial\delta$ at rest, a repulsive force at deep
# overlaps, no energy injection (the non-elastic part of the force only ever dissipates), no work gained
# over a complete collision, and a head-on collision of two unit disks in a `Simulation` that conserves
# momentum with a restitution in $[0, 1]$. It samples grain-grain, flat-wall and sphere-wall contacts with
# overlaps from $10^{-4}$ of `max_overlap` up to `max_overlap` (half the smaller radius), so it probes both
# our shell (0.01 wide) and the cores.

# %%
t0 = time.perf_counter()
check_contact_law(law)
print(f"CohesiveShell passes all {len(CONTACT_LAW_CHECKS)} checks "
      f"({', '.join(CONTACT_LAW_CHECKS)}) in {time.perf_counter() - t0:.2f} s")

# %% [markdown]
# The `binary_collision` check throws the disks at each other at a relative speed of 0.1 and waits until
# they separate. Our law lets them (the capture velocity above is below 0.1); with a stronger cohesion
# they would stay stuck and the check would wait until its step limit. A law that is *meant* to capture
# at that speed should skip that check, with the reason in a comment:
# `check_contact_law(law, skip=("binary_collision",))`.
#
# ### A suite with teeth
#
# Two slips that are easy to make when writing such a law, and the checks that catch them:
#
# * `NoWellEnergy` forgets the well in its energy, keeping only the core spring. The simulation would
#   run fine, but `sim.energies()` would report the wrong potential energy, and every energy
#   balance built on it would be off by $W$ per contact. `elastic_matches_energy` catches it.
# * `OneWayDashpot` damps with $|v_n|$ instead of $v_n$, to "always resist". But a dashpot force
#   $\gamma m^* |v_n|$ *pushes the grains apart* while they separate ($v_n < 0$): it does positive
#   work, which `no_energy_injection` catches.

# %%
class NoWellEnergy(CohesiveShell):
    def normal_energy(self, c):
        return 0.5 * self.stiffness * np.maximum(c.overlap - self.width, 0.0) ** 2


class OneWayDashpot(CohesiveShell):
    def normal_force(self, c):
        core = self.stiffness * (c.overlap - self.width) + self.damping * c.effective_mass * np.abs(c.vn)
        return np.where(c.overlap <= self.width, super().normal_force(c), core)


for broken, expected in ((NoWellEnergy, "elastic_matches_energy"), (OneWayDashpot, "no_energy_injection")):
    try:
        check_contact_law(broken(stiffness=200.0, damping=2.0, depth=3e-3, width=0.01))
        message = None
    except AssertionError as err:
        message = str(err)
    print(f"{broken.__name__}: {message}")
    assert message is not None and expected in message, f"{broken.__name__} should fail {expected}"

# %% [markdown]
# ## When do two cohesive disks stick? An energy balance
#
# Two disks approach head-on with relative speed $u_0$ (measured while they are apart). Follow the
# kinetic energy of the relative motion, $\tfrac12 m^* u^2$, through the three stages of the collision:
#
# 1. **In through the shell.** The well does work $W$ on the pair, without loss:
#    $\tfrac12 m^* u_1^2 = \tfrac12 m^* u_0^2 + W$.
# 2. **The cores collide.** Inside the shell the law is exactly the linear spring-dashpot, shifted by
#    $w$, so the cores bounce with its velocity-independent restitution
#    $e = \exp(-\gamma t_c/2)$, $t_c = \pi/\sqrt{k/m^* - \gamma^2/4}$ (tutorial 1): $u_2 = e\,u_1$.
# 3. **Out through the shell.** Now the well takes $W$ back: $\tfrac12 m^* u_3^2 = \tfrac12 m^* u_2^2 - W$.
#
# Together, with $u_W^2 = 2W/m^*$,
#
# $$ u_3^2 = e^2 u_0^2 - (1 - e^2)\,u_W^2 . $$
#
# If the right-hand side is negative the pair cannot climb out of the well: it stops in the shell,
# falls back onto the cores, loses more energy, and ends **bound**. The collision is a capture when
#
# $$ u_0 < u_c = u_W\,\frac{\sqrt{1 - e^2}}{e} = \sqrt{\frac{2W}{m^*}}\,\frac{\sqrt{1 - e^2}}{e}, $$
#
# and above $u_c$, since $(1 - e^2)\,u_W^2 = e^2 u_c^2$, the effective restitution is
#
# $$ e_{eff}(u_0) = \frac{u_3}{u_0} = e\,\sqrt{1 - \frac{u_c^2}{u_0^2}} , $$
#
# which rises from 0 at $u_c$ towards the dry value $e$ at high speed, where the well no longer matters.
# Note what does *not* appear: the shape of the well and its width. Only its depth $W$ counts, and no
# dissipation without the dashpot: with $\gamma = 0$, $e = 1$ and $u_c = 0$, an elastic cohesive
# collision always ends in a rebound.

# %%
u_c = law.capture_velocity(m_eff)
e_core = law.core_restitution(m_eff)
for u0 in (0.5 * u_c, 1.2 * u_c, 3.0 * u_c):
    assert abs(law.restitution(u0, m_eff) - e_core * math.sqrt(max(1 - (u_c / u0) ** 2, 0.0))) < 1e-12


# %% [markdown]
# ## The test: collisions in a simulation
#
# Two unit disks, no gravity, start 0.02 apart and approach at relative speed $u_0$. We run long enough
# for them to part (or not) and measure the relative velocity afterwards, and whether they are still
# touching (overlap $> 0$: bound in the shell).

# %%
def collide(u0, law, gap=0.02):
    """Relative velocity after the collision / u0, and whether the pair ends bound."""
    # engine="numpy": a law written as a Python ContactLaw has no compiled kernel (engine="auto" would
    # fall back to numpy itself, and say so once); a ScalarLaw runs compiled (see the how-to)
    sim = Simulation(law=law, gravity=(0.0, 0.0), engine="numpy")
    sim.add_grains(Disk(diameter=1.0, mass=1.0), positions=[[0.0, 0.0], [1.0 + gap, 0.0]],
                   velocities=[[0.5 * u0, 0.0], [-0.5 * u0, 0.0]])
    sim.dt = sim.recommended_dt(0.01)
    t_c = math.pi / math.sqrt(law.stiffness / m_eff)
    sim.run(until=6.0 * gap / u0 + 40.0 * t_c)
    separation = sim.state.q[0, 1] - sim.state.q[0, 0]
    return (sim.state.v[0, 1] - sim.state.v[0, 0]) / u0, separation < 1.0


ratios = np.array([0.3, 0.8, 0.95, 1.05, 1.5, 3.0]) if FAST else np.r_[np.linspace(0.2, 0.95, 6),
                                                                          np.linspace(1.02, 1.3, 6),
                                                                          np.linspace(1.5, 4.0, 6)]
dry = CohesiveShell(stiffness=200.0, damping=2.0, depth=0.0, width=0.01)    # the same law, no well
rows = []
for ratio in ratios:
    u0 = ratio * u_c
    e_sim, bound = collide(u0, law)
    e_dry, bound_dry = collide(u0, dry)
    rows.append((ratio, e_sim, bound, law.restitution(u0, m_eff), e_dry, bound_dry))
    print(f"u0/u_c = {ratio:4.2f}: cohesive {'BOUND' if bound else f'e = {e_sim:.4f}'} "
          f"(formula {law.restitution(u0, m_eff):.4f}); dry e = {e_dry:.4f} (formula {e_core:.4f})")

for ratio, e_sim, bound, e_formula, e_dry, bound_dry in rows:
    assert bound == (ratio < 1.0), f"u0/u_c = {ratio}: bound = {bound}"          # capture below u_c only
    if not bound:
        assert abs(e_sim - e_formula) < 5e-3, (ratio, e_sim, e_formula)           # and the closed form above
    assert not bound_dry and abs(e_dry - e_core) < 5e-3                          # dry disks always bounce

# %% [markdown]
# Below $u_c$ the disks stay bound (the measured velocity is whatever is left of their oscillation in the
# well); above it the restitution follows the closed form to a few $10^{-3}$, the error of the time step
# (tutorial 2). The dry disks bounce with the same $e$ at every speed.

# %%
import sys

import matplotlib

if "ipykernel" not in sys.modules:        # as a script, draw off-screen; in a notebook, show the figures
    matplotlib.use("Agg")
import matplotlib.pyplot as plt

from granular.plotting import save_figure   # writes figures/NN_*.png next to the run and says where

r_plot = np.linspace(0.0, ratios.max() * 1.05, 400)
fig, ax = plt.subplots(figsize=(6, 3.6))
ax.plot(r_plot, [law.restitution(max(r, 1e-9) * u_c, m_eff) for r in r_plot], "C0-", label="cohesive: formula")
sim_free = [(r, e) for r, e, b, *_ in rows if not b]
ax.plot(*zip(*sim_free), "C0o", label="cohesive: simulated")
ax.plot([r for r, _, b, *_ in rows if b], [0.0] * sum(b for _, _, b, *_ in rows), "kx", ms=8,
        label="simulated: bound")
ax.axhline(e_core, color="C1", ls="--", label=f"dry: e = {e_core:.3f}")
ax.axvline(1.0, color="0.5", lw=0.8)
ax.set_xlabel("approach speed u0 / u_c")
ax.set_ylabel("effective restitution")
ax.legend(fontsize=8, loc="lower right")
fig.tight_layout()
save_figure(fig, "08_cohesive_restitution")

# %% [markdown]
# ## Cohesion holds a heap together
#
# Frictionless disks have no angle of repose at all: nothing stops them from sliding past each other, so a
# dry heap of them flows out flat, like a liquid. Cohesion alone can hold them. We stack disks in a
# triangular lattice (neighbours $1 - w$ apart: cores touching, at the bottom of the well) on a flat floor
# and let go.
#
# Whether the heap holds is a competition between the strongest pull of a contact, $F_{max}$, and a
# grain's weight $m g$: the **Bond number** $Bo = F_{max}/(m g)$. The checked law above, whose collisions
# at speed 0.1 must part, has a pull of only $F_{max} \approx 0.47$, so we choose a weak gravity,
# $g = 0.03$ (a time unit of $\sqrt{d/g} \approx 5.8$), for $Bo \approx 16$: a contact can hold sixteen
# times a grain's weight in tension, enough to keep a block of 6 to 10 rows from spreading.

# %%
g = 0.03
bond = math.pi * law.depth / (2 * law.width) / g
cols, n_rows, t_end = (5, 6, 40.0) if FAST else (7, 10, 100.0)


def heap(law, engine="auto"):
    """A triangular block of disks on a flat floor between two far walls, released under gravity."""
    a = 1.0 - law.width                           # centre distance: the cores touch
    pos = [[0.5 + k * a + (r % 2) * a / 2, 0.5 - law.width / 2 + r * a * math.sqrt(3) / 2]
           for r in range(n_rows) for k in range(cols - r % 2)]
    walls = [FlatWall((-10.0, 0.0), (20.0, 0.0), name="floor"), FlatWall((-10.0, 0.0), (-10.0, 15.0), name="left"),
             FlatWall((20.0, 0.0), (20.0, 15.0), name="right")]
    sim = Simulation(law=law, walls=walls, gravity=(0.0, -g), engine=engine)
    sim.add_grains(Disk(diameter=1.0, mass=1.0), positions=pos)
    y0 = sim.state.q[1].copy()
    sim.run(until=t_end)
    return sim, y0


heaps = {}
t0 = time.perf_counter()
for label, which in (("dry", dry), ("cohesive", law)):      # (a Python law: the numpy engine)
    sim, y0 = heap(which, "numpy")
    heaps[label] = sim
    x, y = sim.state.q[0], sim.state.q[1]
    print(f"{label:8s}: {sim.state.n_bodies} disks; top {y0.max():.2f} -> {y.max():.2f}, mean height "
          f"{y0.mean():.2f} -> {y.mean():.2f}, width {x.max() - x.min() + 1:.2f}, after t = {sim.t:.0f} "
          f"({sim.state.step} steps)")
print(f"Bond number {bond:.1f}; both heaps in {time.perf_counter() - t0:.1f} s")
height = {label: sim.state.q[1].mean() / y0.mean() for label, sim in heaps.items()}
assert height["cohesive"] > 0.99      # the cohesive block stands (it only settles by its tiny core overlaps)
assert height["dry"] < 0.6            # the dry one has flowed out

# %%
from granular.plotting import draw    # a simulation's grains and walls (the floor a dark line), axes labelled

fig, axes = plt.subplots(2, 1, figsize=(9, 5), sharex=True)
x_all = np.concatenate([sim.state.q[0] for sim in heaps.values()])
for ax, (label, sim) in zip(axes, heaps.items()):
    draw(sim, ax, unit="d", title=f"{label}, t = {sim.t:.0f} = {sim.t * math.sqrt(g):.0f} sqrt(d/g)")
    ax.set_xlim(x_all.min() - 2.0, x_all.max() + 2.0)   # (the side walls, at x = -10 and 20, are far off)
    ax.set_ylim(-0.5, y0.max() + 1.5)
axes[0].set_xlabel("")
fig.tight_layout()
save_figure(fig, "08_cohesive_heap")

# %% [markdown]
# ## The same law, compiled
#
# `CohesiveShell` runs on the `numpy` engine: its `normal_force` works on whole arrays of contacts. The
# `compiled` engine (Numba) cannot call arbitrary Python on its hot path, but it can compile a law that is
# written as **one function of one contact**: a `granular.contact_laws.ScalarLaw`. Its `kernel` gets
# one contact's overlap, velocities, masses, memory and the law's `parameters()`, and returns
# `(f_n, f_n^diss, f_t, h0_new, h1_new)`. Written with arithmetic and NumPy's element-wise functions only,
# the same function also runs on arrays, so the `numpy` and `reference` engines use it as it is.
#
# The rule that makes one function serve both is: no `if` and no `np.where` on the inputs. The shell and
# the core become one expression: $\sin(\pi\min(\delta, w)/w)$ vanishes once $\delta \ge w$, the core's
# spring is $k\max(\delta - w, 0)$, and its dashpot is switched on by
# $s = \operatorname{sign}(\max(\delta - w, 0))$, which is 1 in the core and 0 in the shell:
#
# $$ f_n = -\frac{\pi W}{2w}\sin\frac{\pi\min(\delta, w)}{w} + k\max(\delta - w, 0) + s\,\gamma m^* v_n. $$

# %%
from granular.contact_laws import ScalarLaw


class ScalarShell(ScalarLaw):
    """CohesiveShell written as a function of one contact (compiled by the compiled engine)."""

    name = "cohesive-shell-scalar"
    history_size = 0
    has_tangential = False

    def __init__(self, stiffness=200.0, damping=0.0, depth=1e-3, width=0.01):
        self.shell = CohesiveShell(stiffness, damping, depth, width)     # reuse its checks and closed forms
        self.stiffness, self.damping, self.depth, self.width = stiffness, damping, depth, width

    def parameters(self):
        return (self.stiffness, self.damping, self.depth, self.width)

    @staticmethod
    def kernel(overlap, vn, vt, m_i, m_j, wall, r_eff, h0, h1, dt, p):
        k, gamma, W, w = p
        m = 1.0 / (1.0 / m_i + 1.0 / m_j)                   # reduced mass (m_i at a wall: 1/inf = 0)
        core = np.maximum(overlap - w, 0.0)
        fd = np.sign(core) * gamma * m * vn                 # the dashpot acts in the core only
        fn = -(np.pi * W / (2.0 * w)) * np.sin(np.pi * np.minimum(overlap, w) / w) + k * core + fd
        return fn, fd, 0.0 * vt, h0, h1

    def normal_energy(self, c):
        return self.shell.normal_energy(c)

    def critical_frequency(self, mass, radius, contact_mass=None):
        return self.shell.critical_frequency(mass, radius, contact_mass)


fast = ScalarShell(stiffness=200.0, damping=2.0, depth=3e-3, width=0.01)
check_contact_law(fast)             # the same suite; for a ScalarLaw it also checks the compiled kernel
print("ScalarShell passes the suite, including scalar_kernel_compiles (the compiled kernel = the NumPy one)")

# %% [markdown]
# The two laws give the same heap, and the compiled engine runs the scalar one, at the speed of a built-in
# law: it builds its contact loop for the scene's kernels and Numba inlines `ScalarShell.kernel` into it,
# as it does the built-in laws' own kernels. The first compiled run of a new law on a machine compiles that
# loop (seconds, once: it is cached on disk, and later processes load it).

# %%
from granular.engine import numba_available

runs = {}
for label, which, engine in (("CohesiveShell, numpy", law, "numpy"), ("ScalarShell, numpy", fast, "numpy"),
                             ("ScalarShell, compiled", fast, "compiled")):
    if engine == "compiled" and not numba_available()[0]:
        print("(Numba is not installed: pip install 'granular[fast]' to run the compiled engine)")
        continue
    t0 = time.perf_counter()
    sim, _ = heap(which, engine)
    runs[label] = (sim, time.perf_counter() - t0)
    rep = sim.engine_report()
    print(f"{label:22s}: {rep['engine']:8s} engine, {sim.state.step} steps in {runs[label][1]:.2f} s"
          + (f" ({rep['compile_seconds']:.1f} s of it compiling or loading kernels)" if engine == "compiled" else ""))
ref = runs["CohesiveShell, numpy"][0].state.q
for label, (sim, _) in runs.items():
    gap = float(np.max(np.abs(sim.state.q - ref)))
    print(f"{label:22s}: largest difference from CohesiveShell on numpy {gap:.1e}")
    assert gap < 1e-9            # the same law: the heaps agree to rounding (chaos needs far longer to grow it)

# %% [markdown]
# ## What the suite does not tell you
#
# `check_contact_law` guarantees the *mechanics* are consistent: forces in pairs, energy that only
# leaves, the same answer in any frame. It cannot tell whether the law is a good model of wet sand.
# That needs physics tests like the capture velocity above: a closed form derived from the law, compared
# with the simulation. Put both in your own test file (see *Testing* in the documentation): the
# conformance check for the contract, the closed form for the physics.
