"""Scenes shared by the measurement tests (test_stress, test_coarse_grain, test_walls_forces).

Disks of diameter 1 and mass 1 under gravity 10 in a box of width ``width``; the linear spring-dashpot
(k = 1e4, gamma = 60: restitution 0.39, a weight-10 column of 10 disks compresses each contact by
< 0.01) settles them. Settled scenes are cached per (kind, engine): each test reads them, never steps them.
"""

from __future__ import annotations

import functools

import numpy as np

from granular import Disk, FlatWall, LinearSpringDashpot, RoughWall, Simulation

GRAVITY = 10.0
ENGINES = ("numpy", "compiled", "reference")


def jittered_rows(n: int, width: float, rng, y0: float = 0.7) -> np.ndarray:
    """``n`` disk centres in rows 1.05 apart, 1.05 apart in a row, shifted at random by up to 0.02."""
    per_row = int((width - 0.2) // 1.05)
    k = np.arange(n)
    x = 0.6 + 1.05 * (k % per_row) + 0.5 * ((k // per_row) % 2) * 0.4
    y = y0 + 1.05 * (k // per_row)
    return np.column_stack([x, y]) + rng.uniform(-0.02, 0.02, (n, 2))


def frictionless_box(n: int = 36, width: float = 7.0, engine: str = "numpy") -> Simulation:
    """Frictionless disks in a box of flat, frictionless walls; the floor is at y = 0."""
    law = LinearSpringDashpot(stiffness=1e4, damping=60.0, friction=0.0)
    walls = [FlatWall((0.0, 0.0), (width, 0.0), name="floor"), FlatWall((0.0, 0.0), (0.0, 30.0), name="left"),
             FlatWall((width, 0.0), (width, 30.0), name="right")]
    sim = Simulation(law=law, walls=walls, gravity=(0.0, -GRAVITY), engine=engine)
    sim.add_grains(Disk(1.0, mass=1.0), jittered_rows(n, width, np.random.default_rng(3)))
    return sim


def frictional_pile(n: int = 48, width: float = 6.2, engine: str = "numpy") -> Simulation:
    """Frictional disks (mu = 0.5) between rough walls of spheres (diameter 0.5, touching), flat floor."""
    law = LinearSpringDashpot(stiffness=1e4, damping=60.0, friction=0.5)
    walls = [FlatWall((0.0, 0.0), (width, 0.0), name="floor"),
             RoughWall((-0.25, 0.0), (-0.25, 30.0), diameter=0.5, spacing=0.5, name="left"),
             RoughWall((width + 0.25, 0.0), (width + 0.25, 30.0), diameter=0.5, spacing=0.5, name="right")]
    sim = Simulation(law=law, walls=walls, gravity=(0.0, -GRAVITY), engine=engine)
    sim.add_grains(Disk(1.0, mass=1.0), jittered_rows(n, width, np.random.default_rng(5)))
    return sim


def settle(sim: Simulation, max_time: float = 40.0, chunk: float = 0.5, tolerance: float = 1e-5):
    """Run until every body is at rest: kinetic energy per grain < ``tolerance`` m g d and every body's net
    force (contacts and gravity) < ``tolerance`` m g, or ``max_time`` (both criteria: a bouncing
    column passes through zero kinetic energy at its turning points)."""
    st = sim.state
    while sim.t < max_time:
        sim.run(until=sim.t + chunk)
        F = sim.forces()
        net = np.hypot(F[0] + st.mass * sim.gravity[0], F[1] + st.mass * sim.gravity[1])
        if sim.kinetic_energy() / st.n_bodies < tolerance * GRAVITY and np.all(net < tolerance * st.mass * GRAVITY):
            break
    return sim


@functools.lru_cache(maxsize=None)
def settled(kind: str) -> dict:
    """The state dict of a settled scene (settled once per test process, on the fastest engine available)."""
    sim = {"frictionless": frictionless_box, "frictional": frictional_pile}[kind](engine="auto")
    settle(sim)
    return sim.state_dict()


def settled_scene(kind: str, engine: str) -> Simulation:
    """A fresh simulation of ``kind`` on ``engine`` holding the settled state."""
    sim = {"frictionless": frictionless_box, "frictional": frictional_pile}[kind](engine=engine)
    sim.load_state_dict(settled(kind))
    return sim
