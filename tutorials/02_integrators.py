# ---
# jupyter:
#   jupytext:
#     formats: py:percent,ipynb
#     text_representation:
#       extension: .py
#       format_name: percent
# ---

# %% [markdown]
# # 2. Integrators: accuracy, cost and the time step that breaks them
#
# A soft-contact simulation is, between neighbour-list rebuilds, a large system of ordinary
# differential equations $\ddot q = a(q, \dot q, t)$. An **integrator** advances the coordinates
# $q$ and velocities $v = \dot q$ (arrays of shape `(3, n)`: $x, y, \theta$ of each body) by one time
# step $\Delta t$. It never sees grains or contacts: everything physical hides behind
# `dynamics.acceleration(q, v, t)`. So every integrator can be tested on the simplest problem with
# a known answer, the **harmonic oscillator**
#
# $$ \ddot x = -\omega^2 x, \qquad x(t) = x_0\cos\omega t + \frac{v_0}{\omega}\sin\omega t, $$
#
# which is also exactly what one soft contact is: a linear spring of stiffness $k$ on a mass $m$ has
# $\omega = \sqrt{k/m}$.
#
# This tutorial measures three things for every integrator that `granular` ships:
#
# 1. **accuracy**: the global error $e(\Delta t) = \max(|x - x_{exact}|, |v - v_{exact}|)$ at a fixed
#    time $T$ behaves like $C\,\Delta t^p$; $p$ is the *order*;
# 2. **cost**: the number of force evaluations (calls of `acceleration`) needed to reach $T$; in DEM
#    a force evaluation (finding the contacts and evaluating the law) is almost the whole cost of a step;
# 3. **stability**: the largest $\omega\Delta t$ for which the numerical solution stays bounded, and
#    what happens in a real `Simulation` beyond it.
#
# `GRANULAR_FAST=1` shortens the scans for CI.

# %%
import math
import os
import warnings

import numpy as np

from granular.integrators import INTEGRATORS, GearPredictorCorrector
from granular.integrators.base import Integrator
from granular.testing.integrators import Oscillator, check_integrator, measure_order

FAST = os.environ.get("GRANULAR_FAST") == "1"

# %% [markdown]
# ## The registered integrators
#
# `INTEGRATORS` maps a name (what `Simulation(integrator="gear5")` accepts) to a class. Each class
# declares its `accuracy_order` (the global order $p$), its `evaluations_per_step`, whether it is
# `symplectic` (it preserves phase-space area, which bounds the energy error forever) and its
# `stability_limit`, the largest stable $\omega\Delta t$ on the undamped oscillator.

# %%
print(f"{'name':18s} {'order':>5s} {'evals/step':>10s} {'symplectic':>10s} {'w dt limit':>10s}")
for name, cls in INTEGRATORS.items():
    print(f"{name:18s} {cls.accuracy_order:5d} {cls.evaluations_per_step:10d} {str(cls.symplectic):>10s} "
          f"{cls.stability_limit:10.4f}")

# %% [markdown]
# ## Accuracy against the time step
#
# One oscillator, $\omega = 1$, run to $T = 10$ (1.6 periods) with $\Delta t = T/N$ for
# $N = 100, 200, \dots$. We pick $x_0 = 1$ **and** $v_0 = 0.6$. The velocity matters for Gear's
# predictor-corrector: it starts its history of higher derivatives from the state, with
# $\dddot x(0)$ set to zero, while the truth is $\dddot x(0) = -\omega^2 v_0$. With $v_0 = 0$ that
# guess would be exact by accident and Gear would look better than it is on any real start.
#
# Every shipped method costs one evaluation per step; velocity Verlet and Gear add one at the start
# (Verlet caches the acceleration between steps, Gear needs $a(q_0)$ to start its history). We count
# the evaluations with the oscillator's own counter.
#
# To make the cost axis tell a story we add one integrator of our own: the classical fourth-order
# Runge-Kutta method, which evaluates the force **four** times per step. Writing an integrator is a
# subclass of `Integrator` with a `step` that updates `dynamics.q`, `dynamics.v` in place and advances
# `dynamics.t`; `check_integrator` runs the conformance suite on it (it raises on any failure).

# %%
class RK4(Integrator):
    """Classical Runge-Kutta on the first-order system (q, v)' = (v, a(q, v, t))."""

    name, accuracy_order, symplectic, evaluations_per_step = "rk4 (ours)", 4, False, 4
    stability_limit = 2 * math.sqrt(2)        # |R(ih)| <= 1 on the imaginary axis up to h = 2 sqrt 2

    def step(self, dyn, dt):
        q0, v0, t0 = dyn.q.copy(), dyn.v.copy(), dyn.t
        k1q, k1v = v0, dyn.acceleration(q0, v0, t0).copy()      # copy: the array may be reused
        k2q = v0 + 0.5 * dt * k1v
        k2v = dyn.acceleration(q0 + 0.5 * dt * k1q, k2q, t0 + 0.5 * dt).copy()
        k3q = v0 + 0.5 * dt * k2v
        k3v = dyn.acceleration(q0 + 0.5 * dt * k2q, k3q, t0 + 0.5 * dt).copy()
        k4q = v0 + dt * k3v
        k4v = dyn.acceleration(q0 + dt * k3q, k4q, t0 + dt).copy()
        dyn.q += dt / 6 * (k1q + 2 * k2q + 2 * k3q + k4q)
        dyn.v += dt / 6 * (k1v + 2 * k2v + 2 * k3v + k4v)
        dyn.t += dt


report = check_integrator(RK4)
print("check_integrator(RK4):", report["checks"], f"measured order {report['measured_order']:.2f}")
methods = {**INTEGRATORS, RK4.name: RK4}

# %% [markdown]
# The measurement: for each $\Delta t$, a fresh oscillator and a fresh integrator, $N$ steps, the error
# against `Oscillator.exact`. The order is the least-squares slope of $\log e$ against $\log\Delta t$;
# `granular.testing.measure_order` does the same computation, and we check that we agree with it.

# %%
w, T, x0, v0 = 1.0, 10.0, 1.0, 0.6


def problem():
    return Oscillator(frequency=w, q0=x0, v0=v0)


N = 100 * 2 ** np.arange(5 if FAST else 6)
dts = T / N
errors, evaluations, slopes = {}, {}, {}
for name, cls in methods.items():
    err, ev = [], []
    for n, dt in zip(N, dts):
        osc, integ = problem(), cls()
        for _ in range(n):
            integ.step(osc, dt)
        q_ex, v_ex = osc.exact(T)
        err.append(max(np.abs(osc.q - q_ex).max(), np.abs(osc.v - v_ex).max()))
        ev.append(osc.evaluations)
    errors[name], evaluations[name] = np.array(err), np.array(ev)
    slopes[name] = np.polyfit(np.log(dts), np.log(errors[name]), 1)[0]
    assert abs(slopes[name] - measure_order(cls, problem, dts, T)) < 1e-6

print(f"{'name':18s} {'declared':>8s} {'measured':>8s}   error at dt = {dts[0]:g} ... {dts[-1]:g}")
for name, cls in methods.items():
    print(f"{name:18s} {cls.accuracy_order:8d} {slopes[name]:8.3f}   "
          + " ".join(f"{e:.2e}" for e in errors[name]))
    assert abs(slopes[name] - cls.accuracy_order) < 0.3, (name, slopes[name])

# %% [markdown]
# Explicit and symplectic Euler are first order, velocity Verlet second order, and Gear 3, 4 and 5
# are **all second order** from this cold start, as they declare: the $O(\Delta t^3)$ error of the
# guessed $\dddot x$ leaks into the velocity, and from there into the position. Gear's errors are
# still roughly ten times smaller than Verlet's at the same step; print the ratio:

# %%
ratio = errors["velocity-verlet"] / errors["gear5"]
print("error(velocity-verlet) / error(gear5) at each dt:", np.round(ratio, 1))
assert np.all(ratio > 5)

# %% [markdown]
# ### Gear's intrinsic order
#
# Give Gear the exact higher derivatives at the start, $x^{(k)}(0)$ for $k = 3 \dots$ order, with
# `GearPredictorCorrector.initialize(dynamics, dt, derivatives)` and the start-up error is gone; the
# method then shows its intrinsic order, higher than 2. For the oscillator the derivatives are
# $x^{(k)}(0) = \omega^k\,[x_0 \cos(k\pi/2) + (v_0/\omega)\sin(k\pi/2)]$. (We fit the three largest
# steps only: at smaller ones gear5 reaches rounding error.) In DEM this is mostly academic: a contact
# force has a kink at first touch (and a dashpot force a jump), so every new contact corrupts the
# stored derivatives just like a cold start.

# %%
def exact_derivative(k):
    return w ** k * (x0 * round(math.cos(k * math.pi / 2)) + v0 / w * round(math.sin(k * math.pi / 2)))


gear_exact = {}
for order in (3, 4, 5):
    err = []
    for n, dt in zip(N[:3], dts[:3]):
        osc, gear = problem(), GearPredictorCorrector(order=order)
        derivs = np.array([np.full((3, 1), exact_derivative(k)) for k in range(3, order + 1)])
        gear.initialize(osc, dt, derivatives=derivs)
        for _ in range(n):
            gear.step(osc, dt)
        q_ex, v_ex = osc.exact(osc.t)
        err.append(max(np.abs(osc.q - q_ex).max(), np.abs(osc.v - v_ex).max()))
    gear_exact[order] = np.array(err)
    p = np.polyfit(np.log(dts[:3]), np.log(err), 1)[0]
    print(f"gear{order} started from exact derivatives: measured order {p:.2f}")
    assert p > 2.5

# %% [markdown]
# ### The chart: error against step and against cost
#
# Left, error against $\Delta t$: the slope of each line is its order. Right, the same errors against
# the number of force evaluations: this is what a simulation pays. RK4 has the steepest slope but
# pays four evaluations per step, so its line moves right; at a given *cost* compare the lines
# vertically.

# %%
import sys

import matplotlib

if "ipykernel" not in sys.modules:        # as a script, draw off-screen; in a notebook, show the figures
    matplotlib.use("Agg")
import matplotlib.pyplot as plt

from granular.plotting import save_figure   # writes figures/NN_*.png next to the run and says where

fig, (ax1, ax2) = plt.subplots(1, 2, figsize=(10, 4), sharey=True)
for name in methods:
    style = "--" if name == RK4.name else "o-"
    ax1.loglog(dts, errors[name], style, ms=3, label=f"{name} (slope {slopes[name]:.2f})")
    ax2.loglog(evaluations[name], errors[name], style, ms=3, label=name)
for order, err in gear_exact.items():
    ax1.loglog(dts[:3], err, ":", color="0.5")
ax1.text(dts[2], gear_exact[4][2], "gear, exact start", fontsize=7, color="0.4", va="top")
ax1.set_xlabel("time step Δt  (ω = 1)")
ax1.set_ylabel(f"error at T = {T:g}")
ax2.set_xlabel("force evaluations to reach T")
ax1.legend(fontsize=7)
fig.tight_layout()
save_figure(fig, "02_error_vs_step")

# %% [markdown]
# ## Explicit Euler gains energy at every step
#
# Explicit Euler moves the position with the *old* velocity:
# $x_{n+1} = x_n + v_n\Delta t$, $v_{n+1} = v_n - \omega^2 x_n\Delta t$. With $h = \omega\Delta t$ and
# the energy $E = \tfrac12(v^2 + \omega^2 x^2)$,
#
# $$ 2E_{n+1} = (v_n - \omega h x_n)^2 + \omega^2 (x_n + v_n h/\omega)^2
#    = (1 + h^2)(v_n^2 + \omega^2 x_n^2) = (1 + h^2)\, 2E_n, $$
#
# the cross terms cancel: the energy is multiplied by **exactly** $1 + h^2$ at every step, whatever
# the step. There is no stable time step. Symplectic Euler (kick, then drift with the *new*
# velocity) and velocity Verlet keep the energy in a bounded band instead. We check the factor step
# by step at $h = 0.1$:

# %%
h = 0.1
osc, euler = Oscillator(frequency=w, q0=x0, v0=v0), INTEGRATORS["explicit-euler"]()
energy = [osc.energy()]
steps = 200 if FAST else 1000
for _ in range(steps):
    euler.step(osc, h / w)
    energy.append(osc.energy())
energy = np.array(energy)
factor = energy[1:] / energy[:-1]
print(f"per-step energy factor: min {factor.min():.15f}, max {factor.max():.15f}; 1 + h^2 = {1 + h * h}")
print(f"after {steps} steps E/E0 = {energy[-1] / energy[0]:.4g}, (1 + h^2)^{steps} = {(1 + h * h) ** steps:.4g}")
assert np.allclose(factor, 1 + h * h, rtol=1e-12, atol=0)

# %%
fig, ax = plt.subplots(figsize=(6, 3.5))
ax.semilogy(np.arange(steps + 1) * h, energy / energy[0], label="explicit-euler")
for name in ("symplectic-euler", "velocity-verlet"):
    osc, integ = Oscillator(frequency=w, q0=x0, v0=v0), INTEGRATORS[name]()
    e = [osc.energy()]
    for _ in range(steps):
        integ.step(osc, h / w)
        e.append(osc.energy())
    e = np.array(e) / e[0]
    ax.semilogy(np.arange(steps + 1) * h, e, label=name)
    print(f"{name}: E/E0 stays in [{e.min():.4f}, {e.max():.4f}]")
    assert 0.9 < e.min() and e.max() < 1.1
ax.set_xlabel("ω t")
ax.set_ylabel("E / E0")
ax.set_title(f"energy at ω Δt = {h}")
ax.legend()
fig.tight_layout()
save_figure(fig, "02_energy")

# %% [markdown]
# ## Too large a time step: velocity Verlet at $\omega\Delta t = 2$
#
# One velocity-Verlet step on the oscillator is a linear map of $z = (\omega x, v)$; with
# $h = \omega\Delta t$,
#
# $$ M(h) = \begin{pmatrix} 1 - h^2/2 & h \\ -h(1 - h^2/4) & 1 - h^2/2 \end{pmatrix}, \qquad
#    \det M = 1, \quad \operatorname{tr} M = 2 - h^2 . $$
#
# Its eigenvalues solve $\lambda^2 - (2 - h^2)\lambda + 1 = 0$. While $|2 - h^2| \le 2$, i.e.
# $h \le 2$, they are a complex pair on the unit circle: the solution rotates in phase space and stays
# bounded. Indeed the "shadow energy" $H = v^2 + \omega^2(1 - h^2/4)\,x^2$ is conserved exactly, so a
# start from rest at $x_0$ can never go beyond $|x| \le |x_0|$. For $h > 2$ both roots are real and
#
# $$ |\lambda| = \frac{h^2 - 2}{2} + \sqrt{\Big(\frac{h^2 - 2}{2}\Big)^2 - 1} > 1: $$
#
# the amplitude is multiplied by $|\lambda|$ at every step (with alternating sign). Two runs, just
# below and just above the limit:

# %%
def verlet_run(h, steps):
    osc, verlet = Oscillator(frequency=w, q0=1.0, v0=0.0), INTEGRATORS["velocity-verlet"]()
    xs = []
    for _ in range(steps):
        verlet.step(osc, h / w)
        xs.append(osc.q[0, 0])
    return np.array(xs)


below = verlet_run(1.99, 20_000)
above = verlet_run(2.01, 150)
lam = (2.01 ** 2 - 2) / 2 + math.sqrt(((2.01 ** 2 - 2) / 2) ** 2 - 1)
late = np.arange(20, above.size)                    # skip the first steps: the decaying root fades
growth = math.exp(np.polyfit(late, np.log(np.abs(above[late])), 1)[0])
print(f"w dt = 1.99: max |x| over {below.size} steps = {np.abs(below).max():.12f} (bound |x0| = 1)")
print(f"w dt = 2.01: |x| after {above.size} steps = {abs(above[-1]):.3e}; "
      f"growth per step {growth:.6f}, predicted |lambda| = {lam:.6f}")
assert np.abs(below).max() <= 1.0 + 1e-9           # stable: bounded by the shadow energy
assert abs(above[-1]) > 1e10 and abs(growth / lam - 1) < 1e-3   # unstable: grows like |lambda|^n

# %% [markdown]
# ### Every integrator's limit
#
# The same experiment for all methods: the largest $|x|$ reached within a fixed number of steps,
# against $\omega\Delta t$, with each declared `stability_limit` as a dotted line. Beyond it the
# amplitude explodes. Two details the chart shows honestly: explicit Euler grows at every step size
# (its limit is 0), and gear4 and gear5 grow *slowly* even below their limits (their principal roots
# sit slightly outside the unit circle, $|\lambda| - 1 \approx 0.04\,h^6$ and $0.07\,h^8$); the limit
# is where a parasitic root of the derivative history leaves the circle and the growth becomes violent.
# Gear3's roots sit slightly inside: it damps. Note that all of them are far above the
# $\omega\Delta t \approx 0.09$ that `granular` uses by default.

# %%
hs = np.linspace(0.05, 3.0, 24 if FAST else 60)
scan_steps = 300 if FAST else 1000
fig, ax = plt.subplots(figsize=(7, 4))
for k, (name, cls) in enumerate(methods.items()):
    peak = []
    for hh in hs:
        osc, integ = Oscillator(frequency=w, q0=1.0, v0=0.0), cls()
        m = 1.0
        for _ in range(scan_steps):
            integ.step(osc, hh / w)
            m = max(m, abs(osc.q[0, 0]))
            if m > 1e12:
                break
        peak.append(m)
    ax.semilogy(hs, peak, ".-", ms=3, color=f"C{k}", label=name)
    ax.axvline(cls.stability_limit, color=f"C{k}", ls=":", lw=1)
ax.set_ylim(0.5, 1e13)
ax.set_xlabel("ω Δt")
ax.set_ylabel(f"max |x| within {scan_steps} steps")
ax.legend(fontsize=7)
fig.tight_layout()
save_figure(fig, "02_stability_scan")

# %% [markdown]
# ## The same failure in a granular simulation
#
# A disk of mass $m$ resting on a flat floor under gravity is pressed onto it by its weight. With the
# linear law without damping, $f_n = k\,\delta$, the overlap $\delta$ oscillates about
# $\delta_{eq} = mg/k$ with $\omega = \sqrt{k/m}$: the oscillator above, as long as the disk never
# leaves the floor. We start it at $\delta_{eq}/2$, at rest, so it oscillates between
# $\delta_{eq}/2$ and $3\delta_{eq}/2$.
#
# The time-step advisor `sim.recommended_dt()` uses `sim.contact_frequency()`, the frequency of the
# stiffest *grain-grain* contact (two disks, reduced mass $m/2$, so $\sqrt 2$ higher than a disk on a
# wall), and takes the fraction `dt_fraction` of its contact time $\pi/\omega_0$. We ignore the
# advice on purpose and set $\Delta t = h/\omega$ for the wall contact with $h = 1.99$ and $h = 2.01$.
# (Your version of `granular` may warn before such a run; we print any warning it gives.)
#
# `Simulation.run` checks the state every `check_every` steps and raises
# `granular.SimulationDiverged` if positions become NaN/inf or an overlap exceeds `max_overlap`
# (half the radius); the message says when, and what to change.

# %%
from granular import Disk, FlatWall, LinearSpringDashpot, Simulation, SimulationDiverged

k_n, mass, g, radius = 1e4, 1.0, 10.0, 0.5
law = LinearSpringDashpot(stiffness=k_n, damping=0.0, friction=0.0)
w_wall = law.critical_frequency(mass, radius, contact_mass=mass)      # sqrt(k/m) for a disk on a wall
d_eq = mass * g / k_n


def disk_on_floor(h, steps):
    sim = Simulation(law=law, gravity=(0.0, -g), walls=[FlatWall((-5.0, 0.0), (5.0, 0.0), name="floor")],
                     dt=h / w_wall)
    sim.add_grains(Disk(diameter=2 * radius, mass=mass), positions=[[0.0, radius - 0.5 * d_eq]])
    overlap = []
    sim.attach(lambda s: overlap.append(radius - s.state.q[1, 0]))
    error = None
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        try:
            sim.run(steps=steps)
        except SimulationDiverged as err:
            error = err
    for wng in caught:
        print(f"  (granular warned: {wng.message})")
    return sim, np.array(overlap), error


sim, ov_ok, err_ok = disk_on_floor(1.99, 3000)
print(f"wall contact: omega = {w_wall:.1f}; sim.contact_frequency() = {sim.contact_frequency():.1f} "
      f"(grain-grain); recommended dt = {sim.recommended_dt():.3g}, used {sim.dt:.3g}")
print(f"h = 1.99: {ov_ok.size} steps, overlap/d_eq in [{ov_ok.min() / d_eq:.4f}, {ov_ok.max() / d_eq:.4f}]")
assert err_ok is None and ov_ok.min() > 0 and ov_ok.max() < 1.51 * d_eq    # never left the floor

sim, ov_bad, err_bad = disk_on_floor(2.01, 3000)
print(f"h = 2.01: SimulationDiverged after {ov_bad.size} steps:\n  {err_bad}")
assert isinstance(err_bad, SimulationDiverged)

# %% [markdown]
# If `granular` printed a warning above, notice that it judged $\omega\Delta t$ with
# `sim.contact_frequency()`, the grain-grain frequency, $\sqrt 2$ higher than the wall contact that is
# the only contact here: for this one disk the warning is conservative, and the $h = 1.99$ run is in
# fact stable, as measured.

# %% [markdown]
# Beyond the limit the overlap grows by $|\lambda| \approx 1.22$ per step until the disk is thrown off
# the floor; every landing then pumps in more energy, until one landing ends half a radius deep in the
# floor and the run stops. The overlap history (log scale):

# %%
fig, ax = plt.subplots(figsize=(6, 3.5))
for ov, label in ((ov_ok, "ω Δt = 1.99"), (ov_bad, "ω Δt = 2.01")):
    touching = np.flatnonzero(ov > 0)                  # airborne steps have no overlap: not drawn
    ax.semilogy(touching + 1, ov[touching] / d_eq, ".", ms=1.5, label=label)
ax.axhline(0.5 * radius / d_eq, color="k", ls=":", lw=1, label="max_overlap (half the radius)")
ax.set_xlabel("step")
ax.set_ylabel("overlap / (mg/k) while touching")
ax.legend(fontsize=7)
fig.tight_layout()
save_figure(fig, "02_contact_overlap")

# %% [markdown]
# In practice stay far from the limit: $\omega\Delta t = 2$ means a contact lasts only $\pi/2 \approx 1.6$
# steps. The default $\Delta t$ resolves the stiffest contact with about 35 steps, accurate as well
# as stable, and leaves room for what the single-contact estimate misses: in a packing a grain touches
# several neighbours at once, and the fastest collective mode of a network of springs is faster than
# one spring alone.
