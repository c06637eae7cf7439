"""Property-based tests (hypothesis): conservation laws, dissipation, mirror symmetry, relabelling."""

import math

import numpy as np
from hypothesis import example, given
from hypothesis import strategies as st

from granular import (Dimer, Disk, GallasSokolowski, HertzMindlin, LinearSpringDashpot, RollingResistance,
                      RoughWall, Simulation)

LAWS = {
    "linear": lambda: LinearSpringDashpot(stiffness=1e4, damping=10.0, friction=0.5),
    "hertz": lambda: HertzMindlin(stiffness=1e5, damping=5.0, friction=0.5),
    "paper": lambda: GallasSokolowski(young=1e4, dissipation=10.0, shear_dissipation=10.0, friction=0.2),
    "rolling": lambda: RollingResistance(LinearSpringDashpot(stiffness=1e4, damping=10.0), 0.2, viscosity=0.05),
}
INTEGRATORS = ["velocity-verlet", "gear5", "symplectic-euler"]


def cloud(seed, n, elongation, law, integrator="velocity-verlet", gravity=(0.0, 0.0), walls=(), speed=1.0,
          mirror=False, perm=None):
    """n grains on a jittered grid converging on their centre (so they collide), optionally mirrored/permuted."""
    rng = np.random.default_rng(seed)
    side = math.ceil(math.sqrt(n))
    k = np.arange(n)
    pitch = 1.1 + 1.5 * elongation  # the longest grain of the mixture is 1 + 1.5 e
    pos = np.column_stack([pitch * (k % side), pitch * (k // side)]) + rng.uniform(-0.04, 0.04, (n, 2)) + 1.5
    vel = rng.normal(0, 0.5 * speed, (n, 2))
    ang = rng.uniform(0, np.pi, n)
    om = rng.normal(0, 1.0, n)
    grains = [Dimer(elongation=elongation, diameter=1.0) if elongation > 0 else Disk(diameter=1.0)] * n
    if rng.random() < 0.5 and elongation > 0:   # a mixture of shapes and masses
        grains = [Dimer(elongation=elongation * (0.5 + (i % 3) / 2), diameter=1.0) for i in range(n)]
    if mirror:
        pos[:, 0] = -pos[:, 0]
        vel[:, 0] = -vel[:, 0]
        ang = math.pi - ang
        om = -om
    if perm is not None:
        pos, vel, ang, om = pos[perm], vel[perm], ang[perm], om[perm]
        grains = [grains[p] for p in perm]
    sim = Simulation(law=law, integrator=integrator, gravity=gravity, walls=walls)
    sim.add_grains(grains, pos, angles=ang, omegas=om)
    # converge on the centre (neighbours approach at ~2 pitch/s) so that they meet within a few hundred steps;
    # the random part is capped below the approach speed, so that two grains cannot fly past each other
    rel = pos.mean(0) - pos
    approach = 2.0 * speed * np.hypot(rel[:, 0], rel[:, 1])[:, None]
    vel = vel * np.minimum(1.0, 0.3 * approach / np.maximum(np.hypot(vel[:, 0], vel[:, 1])[:, None], 1e-300))
    sim.state.v[:2] = (vel + rel * 2.0 * speed).T
    sim.contact_count = 0

    def count(s):
        s.contact_count += sum(len(cs.contacts) for cs in s.contacts())

    sim.attach(count, every=10)
    return sim


def run_through_collisions(sim, after=300, limit=5000):
    """Run until contacts have happened, then ``after`` more steps (asserts that contacts happened)."""
    while sim.contact_count == 0 and sim.state.step < limit:
        sim.run(steps=50)
    assert sim.contact_count > 0, "the test must exercise contacts"
    sim.run(steps=after)


@given(seed=st.integers(0, 10_000), n=st.integers(2, 16), elongation=st.sampled_from([0.0, 0.3, 0.6, 1.0]),
       law=st.sampled_from(sorted(LAWS)), integrator=st.sampled_from(INTEGRATORS))
def test_isolated_system_conserves_momentum(seed, n, elongation, law, integrator):
    """No walls, no gravity: every contact force pair is equal and opposite at one point.

    Linear momentum is then conserved to rounding by every integrator (each step is linear in the
    summed forces, which cancel). Angular momentum is conserved exactly by the forces, but the
    discrete update moves positions with velocities from another instant than the forces, so its
    error is the integrator's truncation error (~1e-9 relative here), not rounding: tolerance 1e-6.
    """
    sim = cloud(seed, n, elongation, LAWS[law](), integrator)
    p0, l0 = sim.momentum(), sim.angular_momentum()
    scale_p = float(np.sum(sim.state.mass * np.hypot(*sim.state.v[:2])))
    scale_l = scale_p * 10.0 + float(np.sum(sim.state.inertia * np.abs(sim.state.v[2])))
    run_through_collisions(sim)
    assert np.all(np.abs(sim.momentum() - p0) <= 1e-11 * scale_p)
    assert abs(sim.angular_momentum() - l0) <= 1e-6 * scale_l


@given(seed=st.integers(0, 10_000), elongation=st.sampled_from([0.0, 0.5, 0.9]),
       law=st.sampled_from(sorted(LAWS)))
@example(seed=213, elongation=0.9, law="hertz")      # (a 51 % overlap on a wall sphere, see below)
def test_dissipative_undriven_box_never_gains_energy(seed, elongation, law):
    """Static rough walls and gravity: total energy (kinetic + potential + elastic) does not increase.

    Tolerance: velocity Verlet's energy error at dt = t_c/100 is a small fraction of the energy
    exchanged in contacts; we allow 0.5 % of the initial kinetic energy plus 1e-9 of |E|.

    The overlap guard is raised to 90 % of the smaller radius: the property is about energy, and the
    Hertz law's contacts with the walls' small spheres (radius 0.25, so a small effective radius and a
    soft contact) reach 51 % in rare configurations (seed 213, e = 0.9, found by Hypothesis in CI), where
    the default guard (50 %) stopped the run although the total energy fell all through it (measured:
    from 946 to 859 over the 1 000 steps around the deepest overlap, never rising).
    """
    walls = [RoughWall((0, 0), (14, 0), diameter=0.5, spacing=0.5, name="floor"),
             RoughWall((0, 0), (0, 20), diameter=0.5, spacing=0.5, name="left"),
             RoughWall((14, 0), (14, 20), diameter=0.5, spacing=0.5, name="right")]
    sim = cloud(seed, 12, elongation, LAWS[law](), gravity=(0.0, -9.81), walls=walls)
    sim.max_overlap = 0.9
    sim.dt = sim.recommended_dt(0.01)
    while sim.contact_count == 0 and sim.state.step < 5000:     # from the first contacts on
        sim.run(steps=40)
    e_prev = sim.energies()["total"]
    tol = 5e-3 * sim.energies()["kinetic"] + 1e-9 * abs(e_prev)
    worst = -math.inf
    for _ in range(30):
        sim.run(steps=40)
        e = sim.energies()["total"]
        worst = max(worst, e - e_prev)
        e_prev = min(e_prev, e)
    assert sim.contact_count > 0
    assert worst <= tol, f"energy rose by {worst:.3e} (tolerance {tol:.3e})"


@given(seed=st.integers(0, 10_000), n=st.integers(2, 10), elongation=st.sampled_from([0.0, 0.4, 0.8]),
       law=st.sampled_from(sorted(LAWS)))
def test_mirrored_start_gives_mirrored_trajectory(seed, n, elongation, law):
    a = cloud(seed, n, elongation, LAWS[law]())
    b = cloud(seed, n, elongation, LAWS[law](), mirror=True)
    run_through_collisions(a)
    b.run(steps=a.state.step)
    np.testing.assert_allclose(b.state.q[0], -a.state.q[0], atol=1e-9)
    np.testing.assert_allclose(b.state.q[1], a.state.q[1], atol=1e-9)
    np.testing.assert_allclose(b.state.v[0], -a.state.v[0], atol=1e-8)
    np.testing.assert_allclose(b.state.v[2], -a.state.v[2], atol=1e-8)
    # angles: theta -> pi - theta (mod 2 pi)
    d = np.angle(np.exp(1j * (b.state.q[2] - (math.pi - a.state.q[2]))))
    np.testing.assert_allclose(d, 0.0, atol=1e-9)


@given(seed=st.integers(0, 10_000), n=st.integers(2, 12), elongation=st.sampled_from([0.0, 0.5]),
       law=st.sampled_from(sorted(LAWS)), data=st.data())
def test_relabelling_permutes_the_result(seed, n, elongation, law, data):
    perm = np.array(data.draw(st.permutations(list(range(n)))))
    a = cloud(seed, n, elongation, LAWS[law]())
    b = cloud(seed, n, elongation, LAWS[law](), perm=perm)
    run_through_collisions(a)
    b.run(steps=a.state.step)
    np.testing.assert_allclose(b.state.q, a.state.q[:, perm], atol=1e-9)
    np.testing.assert_allclose(b.state.v, a.state.v[:, perm], atol=1e-8)
