# ---
# jupyter:
#   jupytext:
#     formats: py:percent,ipynb
#     text_representation:
#       extension: .py
#       format_name: percent
# ---

# %% [markdown]
# # 1. Two disks collide
#
# The smallest granular-dynamics experiment: two disks approach head-on, overlap a little, and bounce
# apart slower than they came. We measure the **coefficient of normal restitution** $e$ and the
# **contact time** $t_c$ and compare them with the closed form of the linear spring-dashpot,
#
# $$ f_n = k_n\,\delta + \gamma_n m^*\,\dot\delta, \qquad
#    \ddot\delta + \gamma_n\dot\delta + \frac{k_n}{m^*}\delta = 0, $$
#
# a damped oscillator in the overlap $\delta$ with reduced mass $m^* = m_1 m_2/(m_1+m_2)$:
#
# $$ t_c = \frac{\pi}{\sqrt{k_n/m^* - \gamma_n^2/4}}, \qquad e = \exp(-\gamma_n t_c/2). $$
#
# Run this file as a script (`python tutorials/01_two_disks_collide.py`) or open it as a notebook with
# jupytext. `GRANULAR_FAST=1` shortens it for CI. Every tutorial saves its figures as PNG files in
# `figures/` under the directory you run it from (`GRANULAR_FIGURES=DIR` puts them elsewhere) and prints
# each path; in a notebook they are also shown below their cells.

# %%
import os

import numpy as np

from granular import Disk, LinearSpringDashpot, Simulation

FAST = os.environ.get("GRANULAR_FAST") == "1"

# %% [markdown]
# Two unit disks of mass 1, no gravity, no friction. The time step is a small fraction of the contact
# time; `sim.recommended_dt(fraction)` computes it from the stiffest contact.

# %%
law = LinearSpringDashpot(stiffness=1e4, damping=20.0, friction=0.0)
sim = Simulation(law=law, gravity=(0.0, 0.0))
v0 = 0.1
sim.add_grains(Disk(diameter=1.0, mass=1.0), positions=[[0.0, 0.0], [1.002, 0.0]],
               velocities=[[v0, 0.0], [-v0, 0.0]])
sim.dt = sim.recommended_dt(0.005 if FAST else 0.001)

# %% [markdown]
# An *observer* is any function of the simulation; here it records the time, the overlap and the
# normal force whenever the disks touch.

# %%
record = []


def watch(s):
    for cs in s.contacts():
        if len(cs.contacts):
            record.append((s.t, cs.contacts.overlap[0], cs.forces.normal[0]))


sim.attach(watch)
sim.run(until=0.05)
t, overlap, force = np.array(record).T

# %%
e_measured = (sim.state.v[0, 1] - sim.state.v[0, 0]) / (2 * v0)
tc_measured = t[-1] - t[0] + sim.dt
print(f"restitution: measured {e_measured:.4f}, closed form {law.restitution(1.0, 1.0):.4f}")
print(f"contact time: measured {tc_measured:.5f}, closed form {law.contact_time(1.0, 1.0):.5f}")
assert abs(e_measured - law.restitution(1.0, 1.0)) < 5e-3
assert abs(tc_measured / law.contact_time(1.0, 1.0) - 1) < 2e-2

# %% [markdown]
# The force during the contact: a half sine, damped, that becomes slightly *attractive* just before
# the disks separate, because the dashpot pulls while the overlap shrinks. `limit_damping=True`
# clips it at zero (and then the closed form for $e$ no longer holds exactly).
#
# Units: the scene has no SI units of its own. The disks' mass $m = 1$ and diameter $d = 1$ are the units
# of mass and length, and the time unit $\tau$ is the one in which the stiffness is $k = 10^4\,m/\tau^2$;
# a force is then in $m\,d/\tau^2$. The time axis is in contact times $t_c$ (from the first touch).

# %%
import sys

import matplotlib

if "ipykernel" not in sys.modules:        # as a script, draw off-screen; in a notebook, show the figures
    matplotlib.use("Agg")
import matplotlib.pyplot as plt

from granular.plotting import save_figure   # writes figures/NN_*.png next to the run and says where

fig, ax = plt.subplots(figsize=(5, 3))
t_c = law.contact_time(1.0, 1.0)
ax.plot((t - t[0]) / t_c, force, label="f_n")
ax.axhline(0, color="k", lw=0.5)
ax.set_xlabel(f"time since first touch, t / t_c   (t_c = {t_c:.4f} τ)")
ax.set_ylabel("normal force f_n / (m d τ⁻²)")
ax.legend()
fig.tight_layout()
save_figure(fig, "01_collision_force")
assert force.min() < 0 < force.max()   # the dashpot's pull at the end of the contact

# %% [markdown]
# ## The same collision on every engine
#
# `granular` computes a step with one of three **engines** ([Engines](../concepts/engines.md)):
# `"reference"` is the textbook step, written to be read
# ([`granular.engine.reference`](../api/engine.md)): site positions, touching pairs, a `Contacts`
# batch, the law, `np.bincount`. `"numpy"` is the vectorised one and `"compiled"` runs Numba kernels
# (where Numba is installed; `"auto"`, the default, picks it when it can). They must agree to
# rounding: here the final velocities of the three runs of the collision above.

# %%
from granular.engine import numba_available

final = {}
for engine in ["reference", "numpy"] + (["compiled"] if numba_available()[0] else []):
    run = Simulation(law=law, gravity=(0.0, 0.0), engine=engine, dt=sim.dt)
    run.add_grains(Disk(diameter=1.0, mass=1.0), positions=[[0.0, 0.0], [1.002, 0.0]],
                   velocities=[[v0, 0.0], [-v0, 0.0]])
    run.run(until=0.05)
    final[engine] = run.state.v[0].copy()
    print(f"{engine:>9}: v = {final[engine]}, ran on {run.engine_report()['engine']}")
for engine, v in final.items():
    assert np.allclose(v, final["reference"], rtol=1e-12, atol=1e-15), engine

# %% [markdown]
# ## Inside one reference step
#
# `engine="reference"` computes every force evaluation with the six functions of
# `granular.engine.reference`, and you can call the engine yourself. Here is the collision at the moment
# the disks overlap by 0.01: the one `Contacts` batch (normal from disk 0 to disk 1, overlap
# $\delta$, approach velocity $v_n = \dot\delta$) and the law's answer $f_n = k_n\delta + \gamma_n m^* v_n$,
# which pushes disk 0 back along $-\hat n$ and disk 1 forward. The page
# [The reference step, line by line](../concepts/reference-step.md) reads the code of each stage, with a
# diagram of the whole pipeline.

# %%
from granular.engine.reference import ReferenceEngine

touch = Simulation(law=law, gravity=(0.0, 0.0), engine="reference", dt=sim.dt)
touch.add_grains(Disk(diameter=1.0, mass=1.0), positions=[[0.0, 0.0], [0.99, 0.0]],
                 velocities=[[v0, 0.0], [-v0, 0.0]])
step = ReferenceEngine().evaluate(touch)
kind, c, f = step.sets[0]
print(f"{kind}: i={c.i}, j={c.j}, normal=({c.nx[0]:.0f}, {c.ny[0]:.0f}), overlap={c.overlap[0]:.4f}")
print(f"v_n = {c.vn[0]:.2f}, f_n = {f.normal[0]:.2f}")
print("fx on the disks:", step.forces[0])
m_star = c.effective_mass
assert np.allclose(f.normal, law.stiffness * c.overlap + law.damping * m_star * c.vn)
assert np.allclose(step.forces[0], [-f.normal[0], f.normal[0]])
