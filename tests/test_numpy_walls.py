"""The numpy engine fuses a wall into its rows through the wall's public contract, not by its class.

A wall whose :func:`~granular.walls.primitives_of` gives a :class:`~granular.walls.WallPrimitives` is evaluated
with the grains' rows (its spheres gathered as partner sites, its segments projected per row), a wall of
spheres *and* segments included; any other wall through its own :meth:`~granular.walls.Wall.geometry`. Here a
user's floor of one segment with three spheres on it (mixed primitives, turning for a while) and a user's
flat wall whose geometry is raised without new primitives are compared with the reference engine
(:func:`granular.testing.check_engine`) and, for the raised wall, with the force its geometry implies.
"""

import numpy as np
import pytest

from granular import Dimer, Disk, FlatWall, LinearSpringDashpot, Simulation
from granular.testing.engines import check_engine
from granular.walls import Rotation, WallGeometry, WallPrimitives, primitives_of
from test_compiled_plugins import PrimitiveWall   # (a wall that answers everything from its primitives)

LAW = LinearSpringDashpot(stiffness=1e4, damping=60.0, friction=0.5)
BUMPS = (-3.0, 0.0, 3.0)                     # x of the floor's spheres (radius 0.2, centred on the floor)


class BumpyFloor(PrimitiveWall):
    """A floor segment from (-6, 0) to (6, 0) with a sphere of radius 0.2 at each of :data:`BUMPS`: elements
    0, 1, 2 the spheres, 3 the segment (a student's wall that answers everything from its primitives)."""

    def primitives(self):
        return WallPrimitives(centers=[[x, 0.0] for x in BUMPS], radii=0.2, starts=[[-6.0, 0.0]],
                              directions=[[12.0, 0.0]])


class RaisedFloor(FlatWall):
    """A flat wall whose contact surface is ``lift`` above its segment: the geometry changes, the primitives
    (inherited from :class:`FlatWall`) do not say so, so they no longer describe the wall."""

    lift = 0.05

    def candidates(self, x, y, radius, skin, t):
        return super().candidates(x, y, radius, skin + self.lift, t)

    def geometry(self, site, element, x, y, radius, t):
        g = super().geometry(site, element, x, y, radius, t)
        return WallGeometry(g.nx, g.ny, g.distance - self.lift, g.overlap + self.lift, g.radius_j,
                            g.px - g.nx * 0.5 * self.lift, g.py - g.ny * 0.5 * self.lift)


def bumpy_scene(engine):
    """Disks (diameter 0.8) 0.005 into the floor between the bumps and 0.005 into each bump, two dimers above,
    in a box whose floor turns about its middle at 0.05 rad per time unit until t = 0.4."""
    floor = BumpyFloor(motion=Rotation(pivot=(0.0, 0.0), rate=0.05, stop=0.4), name="bumpy")
    walls = [floor, FlatWall((-6.0, 0.0), (-6.0, 8.0), name="left"), FlatWall((6.0, 0.0), (6.0, 8.0), name="right")]
    sim = Simulation(law=LAW, walls=walls, engine=engine)
    low = [[x, 0.395] for x in (-5.0, -4.0, -1.8, -1.0, 1.0, 1.8, 4.0, 5.0)]
    high = [[x, 0.595] for x in BUMPS]
    sim.add_grains(Disk(0.8, mass=1.0), np.array(low + high))
    sim.add_grains(Dimer(0.5, diameter=0.8), np.array([[-2.0, 1.6], [2.0, 1.6]]), angles=[0.3, -0.2])
    return sim


def test_a_wall_of_spheres_and_segments_is_fused_into_the_rows():
    sim = bumpy_scene("numpy")
    assert isinstance(primitives_of(sim.walls[0]), WallPrimitives)
    sim.run(steps=50)
    eng = sim.numpy_engine
    assert [l.wall.name for l in eng.fast_links] == ["bumpy", "left", "right"] and eng.generic_links == []
    sets = {c.kind: c for c in sim.contacts()}
    j = sets["bumpy"].contacts.j
    assert set(j.tolist()) == {0, 1, 2, 3}, j                # the three spheres and the segment
    keys = sets["bumpy"].contacts.i * 4 + j
    assert np.all(np.diff(keys) > 0)                        # one set, in the order of the wall's candidates
    mem_keys, _ = sim.contact_memory()["bumpy"]
    assert np.all(np.isin(keys, mem_keys))


def test_a_wall_of_spheres_and_segments_matches_the_reference():
    report = check_engine("numpy", scenes=[("bumpy", bumpy_scene)], seeds=(0,), steps=200)
    rec = report["scenes"]["bumpy[0]"]
    assert rec["contacts"]["bumpy"] >= 10, rec["contacts"]
    assert report["max_force_error"] < 1e-12 and report["max_memory_error"] < 1e-12
    sims = {e: bumpy_scene(e) for e in ("numpy", "reference")}
    for sim in sims.values():
        sim.run(steps=300)
    assert np.max(np.abs(sims["numpy"].state.q - sims["reference"].state.q)) < 1e-10
    assert np.max(np.abs(sims["numpy"].state.v - sims["reference"].state.v)) < 1e-8


@pytest.mark.parametrize("engine", ["numpy", "reference"])
def test_a_wall_whose_geometry_changed_without_primitives_takes_its_own_geometry(engine):
    """A disk of radius 0.5 at height 0.53 misses the segment but is 0.02 into the raised surface: at rest the
    spring-dashpot pushes it up by k * 0.02 (frictionless, no gravity)."""
    law = LinearSpringDashpot(stiffness=100.0, friction=0.0)
    floor = RaisedFloor((-5.0, 0.0), (5.0, 0.0), name="raised")
    assert isinstance(primitives_of(floor), str)
    sim = Simulation(law=law, walls=[floor], engine=engine, gravity=(0.0, 0.0))
    sim.add_grains(Disk(1.0), [[0.0, 0.53]])
    F = sim.forces()
    assert abs(F[1, 0] - 100.0 * 0.02) < 1e-12 and abs(F[0, 0]) < 1e-12, F
    if engine == "numpy":
        eng = sim.numpy_engine
        assert [l.wall.name for l in eng.generic_links] == ["raised"] and eng.fast_links == []


def test_a_wall_whose_geometry_changed_without_primitives_matches_the_reference():
    def scene(engine):
        sim = Simulation(law=LAW, walls=[RaisedFloor((-6.0, 0.0), (6.0, 0.0), name="raised")], engine=engine)
        sim.add_grains(Disk(0.8, mass=1.0), np.array([[x, 0.44] for x in (-2.0, -1.0, 0.0, 1.0, 2.0)]))
        sim.add_grains(Dimer(0.5, diameter=0.8), np.array([[-0.5, 1.4]]), angles=[0.2])
        return sim
    report = check_engine("numpy", scenes=[("raised", scene)], seeds=(0,), steps=400)
    rec = report["scenes"]["raised[0]"]
    assert rec["contacts"]["raised"] >= 5, rec["contacts"]
    assert report["max_force_error"] < 1e-12 and report["max_memory_error"] < 1e-12
