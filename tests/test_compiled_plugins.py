"""Plug-ins run compiled through their contract, not by name: a user's walls of segments and spheres, refusals.

The compiled engine asks each wall what it is made of (:meth:`Wall.primitives`, checked by
:func:`~granular.walls.primitives_of`), each motion for its row (:meth:`Motion.kernel_row`,
:func:`~granular.walls.kernel_row_of`) and the integrator for its scheme (:meth:`Integrator.kernel_scheme`,
:func:`~granular.integrators.kernel_scheme_of`). Here a user's V-shaped hopper of two segments, a rotating
drum of spheres and a hopper with sphere lips (spheres and segments in one wall) run compiled and pass
:func:`granular.testing.check_engine` against the reference; subclasses that change the geometry, the
motion or the step without saying what they now are are refused with the rule and the fix; the
built-ins' primitives, rows and schemes are what their own geometry, motion and steps compute.
"""

import ast
import math
import pathlib

import numpy as np
import pytest

from granular import Disk, FlatWall, GranularError, LinearSpringDashpot, RoughWall, Simulation
from granular.engine.base import numba_available
from granular.engine.compiled import CompiledEngine
from granular.errors import EngineFallbackWarning
from granular.integrators import (GEAR_CORRECTOR_COEFFICIENTS, ExplicitEuler, GearPredictorCorrector, Integrator,
                                  KernelScheme, SymplecticEuler, VelocityVerlet, kernel_scheme_of)
from granular.testing.engines import check_engine
from granular.walls import (Motion, Rotation, SphereWall, Static, Translation, Wall, WallPrimitives, kernel_row_of,
                            primitives_of)

needs_numba = pytest.mark.skipif(not numba_available()[0], reason="numba is not available: the compiled engine "
                                 "cannot run")


# ================================================================ a user's walls, as a student writes them
class PrimitiveWall(Wall):
    """A wall of spheres and segments that answers every question from its :class:`WallPrimitives`."""

    def candidates(self, x, y, radius, skin, t):
        return self.primitives().candidates(self.motion, x, y, radius, skin, t)

    def geometry(self, site, element, x, y, radius, t):
        return self.primitives().geometry(self.motion, site, element, x, y, radius, t)

    def reach(self):
        return self.primitives().reach(self.motion.pivot)

    def element_positions(self, t):
        px, py = self.primitives().points()
        return np.vstack(self.motion.to_world(px, py, t))

    @property
    def n_elements(self):
        return self.primitives().n_elements


class VHopper(PrimitiveWall):
    """Two straight sides rising at ``angle`` [deg] from the edges of an outlet of width ``outlet`` at ``(cx, cy)``."""

    def __init__(self, outlet, height, angle, cx=0.0, cy=0.0, motion=None, material=0, name=None):
        super().__init__(motion, material, name)
        self.outlet, self.height, self.angle, self.cx, self.cy = outlet, height, angle, cx, cy

    def primitives(self):
        run = self.height / math.tan(math.radians(self.angle))
        return WallPrimitives(starts=[[self.cx - self.outlet / 2, self.cy], [self.cx + self.outlet / 2, self.cy]],
                              directions=[[-run, self.height], [run, self.height]])


class Drum(PrimitiveWall):
    """``count`` spheres of diameter ``diameter`` on a circle of radius ``radius`` about ``(cx, cy)``."""

    def __init__(self, radius, count, diameter, cx=0.0, cy=0.0, motion=None, material=0, name=None):
        super().__init__(motion, material, name)
        self.radius, self.count, self.diameter, self.cx, self.cy = radius, count, diameter, cx, cy

    def primitives(self):
        a = 2.0 * np.pi * np.arange(self.count) / self.count
        return WallPrimitives(centers=np.column_stack([self.cx + self.radius * np.cos(a),
                                                       self.cy + self.radius * np.sin(a)]),
                              radii=0.5 * self.diameter)


class LippedHopper(VHopper):
    """A :class:`VHopper` with a sphere at each edge of the outlet: elements 0, 1 the lips, 2, 3 the sides."""

    def __init__(self, outlet, height, angle, lip, cx=0.0, cy=0.0, motion=None, material=0, name=None):
        super().__init__(outlet, height, angle, cx, cy, motion, material, name)
        self.lip = lip

    def primitives(self):
        sides = super().primitives()
        return WallPrimitives(centers=sides.starts, radii=0.5 * self.lip, starts=sides.starts,
                              directions=sides.directions)


LAW = LinearSpringDashpot(stiffness=1e4, damping=60.0, friction=0.5)      # (damping ratio 0.3: grains settle)


def _lip_grains():
    """Two disks (diameter 0.8) 0.005 into each lip (radius 0.2, at the outlet's edges) and into the side above it."""
    u = np.array([math.cos(math.radians(55.0)), math.sin(math.radians(55.0))])
    c = np.array([0.6, 1.0]) + math.sqrt(0.595 ** 2 - 0.395 ** 2) * u + 0.395 * np.array([-u[1], u[0]])
    return np.array([[-c[0], c[1]], c])


def _hopper_grains(rows):
    """Rows of disks (diameter 0.8) across the hopper, the outer ones 0.005 into its sides."""
    out = []
    for y in rows:
        x_max = 0.6 + (y - 1.0) / math.tan(math.radians(55.0)) - 0.395 / math.sin(math.radians(55.0))
        n = int(2 * x_max // 0.81) + 1
        out += [[x, y] for x in np.linspace(-x_max, x_max, n)]
    return np.array(out)


def _drum_grains():
    """Disks (diameter 1) 0.005 into the drum's bottom spheres, and a second layer on them."""
    out = []
    for rad, count in ((3.255, 9), (2.245, 5)):
        step = 1.01 / rad
        a = -0.5 * np.pi + step * (np.arange(count) - (count - 1) / 2)
        out += np.column_stack([rad * np.cos(a), rad * np.sin(a)]).tolist()
    return np.array(out)


def hopper_scene(engine, lipped=False):
    """Disks on the sides of a V hopper above a floor, the hopper shaken sideways for a while."""
    shake = Translation(velocity=(0.3, 0.0), stop=0.02)
    hopper = (LippedHopper(1.2, 4.0, 55.0, lip=0.4, cy=1.0, motion=shake, name="hopper") if lipped else
              VHopper(1.2, 4.0, 55.0, cy=1.0, motion=shake, name="hopper"))
    sim = Simulation(law=LAW, walls=[hopper, FlatWall((-6.0, 0.0), (6.0, 0.0), name="floor")], engine=engine)
    grains = (np.concatenate([_lip_grains(), _hopper_grains(2.72 + 0.82 * np.arange(2))]) if lipped else
              _hopper_grains(1.9 + 0.82 * np.arange(3)))
    sim.add_grains(Disk(0.8, mass=1.0), grains)
    return sim


def drum_scene(engine):
    """Disks resting in a drum of spheres that turns at 0.5 rad per time unit."""
    drum = Drum(4.0, 60, 0.5, motion=Rotation(pivot=(0.0, 0.0), rate=0.5), name="drum")
    sim = Simulation(law=LAW, walls=[drum], engine=engine)
    sim.add_grains(Disk(1.0, mass=1.0), _drum_grains())
    return sim


SCENES = [("v-hopper", hopper_scene), ("lipped-hopper", lambda e: hopper_scene(e, lipped=True)),
          ("drum", drum_scene)]


def test_a_user_wall_of_primitives_answers_as_its_primitives():
    hop = LippedHopper(1.2, 4.0, 55.0, lip=0.4, cy=1.0)
    p = primitives_of(hop)
    assert isinstance(p, WallPrimitives) and (p.n_spheres, p.n_segments, hop.n_elements) == (2, 2, 4)
    # a disk on the right side, away from the lip: one contact, with element 3 (the second segment)
    u = np.array([math.cos(math.radians(55.0)), math.sin(math.radians(55.0))])     # along the side
    normal = np.array([u[1], -u[0]])                                                # out of the hopper, down-right
    centre = np.array([0.6, 1.0]) + 2.0 * u - 0.45 * normal
    site, elem = hop.candidates(np.array([centre[0]]), np.array([centre[1]]), np.array([0.5]), 0.0, 0.0)
    assert site.tolist() == [0] and elem.tolist() == [3]
    g = hop.geometry(site, elem, np.array([centre[0]]), np.array([centre[1]]), np.array([0.5]), 0.0)
    assert abs(g.overlap[0] - 0.05) < 1e-12 and np.allclose([g.nx[0], g.ny[0]], normal, atol=1e-12)


@needs_numba
@pytest.mark.parametrize("name, factory", SCENES, ids=[s[0] for s in SCENES])
def test_a_user_wall_runs_compiled_and_passes_the_engine_checks(name, factory):
    assert CompiledEngine().unsupported(factory("numpy")) == []
    report = check_engine("compiled", scenes=[(name, factory)], seeds=(0,), steps=800)
    rec = report["scenes"][f"{name}[0]"]
    assert rec["contacts"][factory("numpy").walls[0].name] >= 3 and rec["contacts"]["site"] >= 3, rec["contacts"]
    assert report["max_force_error"] < 1e-12 and report["max_memory_error"] < 1e-12
    sims = {e: factory(e) for e in ("compiled", "numpy")}
    for sim in sims.values():
        sim.run(steps=300)
    assert sims["compiled"].engine_report()["engine"] == "compiled"
    assert np.max(np.abs(sims["compiled"].state.q - sims["numpy"].state.q)) < 1e-10
    assert np.max(np.abs(sims["compiled"].state.v - sims["numpy"].state.v)) < 1e-8


@needs_numba
def test_a_lipped_hopper_touches_lips_and_sides_with_their_own_keys():
    """Spheres and segments of one wall: the memory keys are ``site * 4 + element`` with both kinds of elements."""
    def scene(engine):
        hopper = LippedHopper(1.2, 4.0, 55.0, lip=0.4, cy=1.0, name="hopper")
        sim = Simulation(law=LAW, walls=[hopper], engine=engine)
        sim.add_grains(Disk(0.8, mass=1.0), _lip_grains())
        sim.run(steps=20)
        return {c.kind: c for c in sim.contacts()}["hopper"]
    mine, theirs = scene("compiled"), scene("numpy")
    assert sorted(mine.contacts.j.tolist()) == [0, 1, 2, 3]             # lips (spheres) and sides (segments)
    key = lambda c: (c.contacts.i * 4 + c.contacts.j).tolist()
    assert key(mine) == key(theirs) == [0, 2, 5, 7]
    # (the numpy engine fuses the wall into its rows: overlaps r_i + r_j - d of 0.005 agree to an ulp of d, 1e-16,
    # which the stiffness makes 1e-12 of force)
    assert np.allclose(mine.forces.normal, theirs.forces.normal, rtol=1e-12, atol=LAW.stiffness * 1e-15)
    assert np.allclose(mine.forces.history, theirs.forces.history, rtol=1e-12, atol=1e-15)


# ================================================================ refusals: the rule and the fix
class Bumpy(FlatWall):
    """A flat wall whose geometry is changed (here only in name): its parent's segment need not describe it."""

    def geometry(self, site, element, x, y, radius, t):
        return super().geometry(site, element, x, y, radius, t)


class BumpyWithPrimitives(Bumpy):
    """The same, saying again what it is made of: it runs compiled."""

    def primitives(self):
        return FlatWall.primitives(self)


class Miscounted(VHopper):
    """Primitives of two segments, but three elements claimed in the same class."""

    def primitives(self):
        return super().primitives()

    @property
    def n_elements(self):
        return 3


def _floor_scene(engine, floor, integrator="velocity-verlet", height=0.49):
    sim = Simulation(law=LAW, walls=[floor], engine=engine, integrator=integrator)
    sim.add_grains(Disk(1.0, mass=1.0), [[0.0, height], [1.2, height + 0.11]])
    return sim


@needs_numba
def test_a_wall_that_changes_its_geometry_without_primitives_is_refused_with_the_rule_and_the_fix():
    why = CompiledEngine().unsupported(_floor_scene("numpy", Bumpy((-3.0, 0.0), (3.0, 0.0), name="bumpy")))
    assert len(why) == 1
    assert "wall 'bumpy' (Bumpy) has no compiled kernel" in why[0]
    assert "Bumpy overrides geometry but inherits primitives() from FlatWall" in why[0]
    assert "write Bumpy.primitives()" in why[0] and "engine='numpy'" in why[0]
    strict = _floor_scene("compiled", Bumpy((-3.0, 0.0), (3.0, 0.0), name="bumpy"))
    with pytest.raises(GranularError, match="Bumpy overrides geometry"):
        strict.run(steps=1)
    auto = _floor_scene("auto", Bumpy((-3.0, 0.0), (3.0, 0.0), name="bumpy"))
    with pytest.warns(EngineFallbackWarning, match="Bumpy overrides geometry"):
        auto.run(steps=2)
    assert auto.engine_report()["engine"] == "numpy"
    ok = _floor_scene("compiled", BumpyWithPrimitives((-3.0, 0.0), (3.0, 0.0), name="bumpy"))
    ok.run(steps=50)
    same = _floor_scene("compiled", FlatWall((-3.0, 0.0), (3.0, 0.0), name="bumpy"))
    same.run(steps=50)
    assert ok.engine_report()["engine"] == "compiled" and np.array_equal(ok.state.q, same.state.q)


def test_the_wall_rules_in_primitives_of():
    class Sideways(VHopper):                 # a user's wall overriding a user's wall's geometry: the same rule
        def candidates(self, x, y, radius, skin, t):
            return super().candidates(x, y, radius, skin, t)
    why = primitives_of(Sideways(1.0, 2.0, 60.0))
    assert why.startswith("Sideways overrides candidates but inherits primitives() from VHopper")
    assert "Miscounted.primitives() numbers 2 elements (0 spheres, 2 segments) but the wall has n_elements = 3" in \
        primitives_of(Miscounted(1.0, 2.0, 60.0))

    class Plain(PrimitiveWall):              # geometry of its own, no primitives
        def primitives(self):
            return None
    assert "Plain.primitives() gives None" in primitives_of(Plain())
    assert "_NoPrims writes no primitives()" in primitives_of(_NoPrims())


class _NoPrims(Wall):
    def candidates(self, x, y, radius, skin, t):
        return np.zeros(0, np.int64), np.zeros(0, np.int64)

    def geometry(self, site, element, x, y, radius, t):
        raise AssertionError("never asked")

    def reach(self):
        return 0.0

    def element_positions(self, t):
        return np.zeros((2, 1))


def test_wall_primitives_refuse_bad_input_by_name():
    with pytest.raises(GranularError, match="radii must be given with centers"):
        WallPrimitives(centers=[[0.0, 0.0]])
    with pytest.raises(GranularError, match="radii must be positive"):
        WallPrimitives(centers=[[0.0, 0.0]], radii=0.0)
    with pytest.raises(GranularError, match="starts and directions must have the same shape"):
        WallPrimitives(starts=[[0.0, 0.0]], directions=[[1.0, 0.0], [0.0, 1.0]])
    with pytest.raises(GranularError, match="every direction must be non-zero"):
        WallPrimitives(starts=[[0.0, 0.0]], directions=[[0.0, 0.0]])
    with pytest.raises(GranularError, match="at least one sphere or segment"):
        WallPrimitives()


def test_motion_rows_and_the_motion_rule():
    assert Static().kernel_row().tolist() == [0.0, 0.0, 0.0, 0.0, 0.0, 0.0, math.inf]
    assert Rotation(pivot=(1.0, 2.0), rate=-0.3, start=1.0, stop=4.0).kernel_row().tolist() == \
        [1.0, 2.0, -0.3, 0.0, 0.0, 1.0, 4.0]
    assert Translation(velocity=(0.5, -0.25), start=0.5).kernel_row().tolist() == \
        [0.0, 0.0, 0.0, 0.5, -0.25, 0.5, math.inf]

    class Named(Rotation):                   # a subclass that changes nothing of the motion keeps its row
        def __repr__(self):
            return "Named()"

    class Faster(Translation):               # one that changes the shift does not
        def shift(self, t):
            return 2.0 * super().shift(t)
    assert kernel_row_of(Named(pivot=(0.0, 0.0), rate=1.0)).tolist()[2] == 1.0
    why = kernel_row_of(Faster(velocity=(1.0, 0.0)))
    assert why.startswith("Faster overrides shift but inherits kernel_row() from Translation")
    assert "writes no kernel_row()" in kernel_row_of(Motion())


@needs_numba
def test_a_user_motion_with_a_row_runs_compiled():
    class Sweep(Motion):
        """A turn about (0, 0) at 0.2 rad/time from t = 0, written from scratch with its row."""
        pivot = np.zeros(2)

        def angle(self, t):
            return 0.2 * max(t, 0.0)

        def omega(self, t):
            return 0.2 if t >= 0.0 else 0.0

        def kernel_row(self):
            return np.array([0.0, 0.0, 0.2, 0.0, 0.0, 0.0, math.inf])
    floor = lambda: RoughWall((-3.0, 0.0), (3.0, 0.0), diameter=0.5, motion=Sweep(), name="floor")
    mine, theirs = _floor_scene("compiled", floor(), height=0.745), _floor_scene("numpy", floor(), height=0.745)
    mine.run(steps=200)
    theirs.run(steps=200)
    assert mine.engine_report()["engine"] == "compiled"
    assert np.max(np.abs(mine.state.q - theirs.state.q)) < 1e-10


# ================================================================ integrators
class Damped(VelocityVerlet):
    """Velocity Verlet with a velocity damping after each step: no longer the kernels' velocity Verlet."""

    def step(self, dynamics, dt):
        super().step(dynamics, dt)
        dynamics.v *= 0.999


class CountingResets(VelocityVerlet):
    """Velocity Verlet that counts its resets: its steps are its parent's, so it keeps the scheme."""

    def reset(self):
        self.resets = getattr(self, "resets", 0) + 1
        super().reset()


class ShakyGear(GearPredictorCorrector):
    def step(self, dynamics, dt):
        super().step(dynamics, dt)


class HomeMadeVerlet(Integrator):
    """Claims the kernels' velocity Verlet but has no way to hand its cached acceleration over."""

    name = "home-made"

    def step(self, dynamics, dt):
        raise AssertionError("never stepped")

    def kernel_scheme(self):
        return KernelScheme("velocity-verlet")


@needs_numba
def test_an_integrator_that_changes_its_step_without_a_scheme_is_refused_with_the_rule_and_the_fix():
    floor = lambda: FlatWall((-3.0, 0.0), (3.0, 0.0), name="floor")
    why = CompiledEngine().unsupported(_floor_scene("numpy", floor(), integrator=Damped()))
    assert len(why) == 1 and "integrator velocity-verlet (Damped) has no compiled kernel" in why[0]
    assert "Damped overrides step but inherits kernel_scheme() from VelocityVerlet" in why[0]
    assert "write Damped.kernel_scheme()" in why[0] and "engine='numpy'" in why[0]
    with pytest.raises(GranularError, match="Damped overrides step"):
        _floor_scene("compiled", floor(), integrator=Damped()).run(steps=1)
    assert "ShakyGear overrides step but inherits kernel_scheme() from GearPredictorCorrector" in \
        kernel_scheme_of(ShakyGear())
    assert "HomeMadeVerlet has no cached_acceleration()" in kernel_scheme_of(HomeMadeVerlet())
    kept = _floor_scene("compiled", floor(), integrator=CountingResets())
    plain = _floor_scene("compiled", floor(), integrator=VelocityVerlet())
    kept.run(steps=100)
    plain.run(steps=100)
    assert kept.engine_report()["engine"] == "compiled" and np.array_equal(kept.state.q, plain.state.q)


def test_the_builtin_schemes_are_the_classes_numbers():
    assert kernel_scheme_of(VelocityVerlet()).method == "velocity-verlet"
    assert kernel_scheme_of(SymplecticEuler()).method == "symplectic-euler"
    assert kernel_scheme_of(ExplicitEuler()).method == "explicit-euler"
    for order in (3, 4, 5):
        s = kernel_scheme_of(GearPredictorCorrector(order=order))
        size = order + 1
        assert s.method == "gear" and s.order == order
        assert s.corrector.tolist() == [float(c) for c in GEAR_CORRECTOR_COEFFICIENTS[order]]
        assert s.predictor.tolist() == [[float(math.comb(k, j)) for k in range(size)] for j in range(size)]
    with pytest.raises(GranularError, match="method must be one of"):
        KernelScheme("leapfrog")
    with pytest.raises(GranularError, match="only for it"):
        KernelScheme("velocity-verlet", corrector=[1.0, 1.0, 1.0])


# ================================================================ the built-in walls' primitives are their geometry
@pytest.mark.parametrize("motion", [Static(), Rotation(pivot=(1.0, -0.5), rate=0.7), Translation(velocity=(0.3, 0.2))],
                         ids=["static", "rotation", "translation"])
def test_builtin_primitives_give_the_builtin_geometry(motion):
    rng = np.random.default_rng(4)
    x, y = rng.uniform(-3.0, 3.0, 400), rng.uniform(-1.0, 1.0, 400)
    r = rng.uniform(0.2, 0.6, 400)
    for wall in (FlatWall((-2.0, 0.1), (2.5, -0.3), motion=motion), RoughWall((-2.0, 0.0), (2.0, 0.5), diameter=0.4,
                                                                            spacing=0.3, motion=motion),
                 SphereWall([[0.0, 0.0], [1.0, 0.2]], [0.5, 0.3], motion=motion)):
        p = primitives_of(wall)
        assert isinstance(p, WallPrimitives) and p.n_elements == wall.n_elements
        for t in (0.0, 1.3):
            site, elem = wall.candidates(x, y, r, 0.1, t)
            s2, e2 = p.candidates(motion, x, y, r, 0.1, t)
            assert site.size > 0 and site.tolist() == s2.tolist() and elem.tolist() == e2.tolist()
            g, h = wall.geometry(site, elem, x, y, r, t), p.geometry(motion, site, elem, x, y, r, t)
            for k in ("nx", "ny", "distance", "overlap", "radius_j", "px", "py"):
                assert np.allclose(getattr(g, k), getattr(h, k), rtol=1e-12, atol=1e-12), k
            assert abs(wall.reach() - p.reach(motion.pivot)) < 1e-12


def test_compiled_names_no_wall_motion_or_integrator_class():
    """The compiled engine asks the plug-ins; its code (docstrings aside) names none of their classes."""
    import granular.integrators as integrators
    import granular.walls as walls
    classes = {n for mod in (walls, integrators) for n in mod.__all__ if isinstance(getattr(mod, n), type)}
    import granular.engine.compiled as compiled
    tree = ast.parse(pathlib.Path(compiled.__file__).read_text())
    used = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.Name):
            used.add(node.id)
        elif isinstance(node, ast.Attribute):
            used.add(node.attr)
        elif isinstance(node, ast.alias):
            used.add(node.asname or node.name.split(".")[-1])
    assert classes and not (used & classes), sorted(used & classes)


# ================================================================ granular.testing.check_wall
class Shifted(FlatWall):
    """Writes its geometry and its primitives in one class (so primitives_of accepts it), but they disagree:
    the geometry is that of the segment moved up by 0.1."""

    def geometry(self, site, element, x, y, radius, t):
        return super().geometry(site, element, x, y - 0.1, radius, t)

    def primitives(self):
        return FlatWall.primitives(self)


def test_check_wall_passes_the_builtin_and_user_walls_and_catches_a_disagreement():
    from granular.errors import ConformanceError
    from granular.testing import check_wall
    turning = Rotation(pivot=(0.5, -0.5), rate=0.4)
    for wall in (FlatWall((-2.0, 0.0), (3.0, 1.0), motion=turning), RoughWall((0.0, 0.0), (6.0, 0.0), diameter=0.5,
                                                                             motion=Translation(velocity=(0.2, 0.1))),
                 VHopper(1.2, 4.0, 55.0, motion=turning), LippedHopper(1.2, 4.0, 55.0, lip=0.4, motion=turning),
                 Drum(4.0, 60, 0.5, motion=turning)):
        report = check_wall(wall)
        assert report["runs_compiled"] and report["pairs"] > 50 and report["geometry_error"] < 1e-12, report
    numpy_only = check_wall(Bumpy((0.0, 0.0), (4.0, 0.0)))
    assert not numpy_only["runs_compiled"] and numpy_only["why"].startswith("Bumpy overrides geometry")
    with pytest.raises(ConformanceError, match="from the wall and .* from its primitives"):
        check_wall(Shifted((0.0, 0.0), (4.0, 0.0)))


class KickDrift(Integrator):
    """A user's symplectic Euler written from scratch, which says it is the kernels' ``"symplectic-euler"``."""

    name, accuracy_order, symplectic, evaluations_per_step = "kick-drift", 1, True, 1

    def step(self, dynamics, dt):
        dynamics.v += dt * dynamics.acceleration(dynamics.q, dynamics.v, dynamics.t)
        dynamics.q += dt * dynamics.v
        dynamics.t += dt

    def kernel_scheme(self):
        return KernelScheme("symplectic-euler")


@needs_numba
def test_a_user_integrator_that_names_a_scheme_runs_compiled_as_that_scheme():
    floor = lambda: FlatWall((-3.0, 0.0), (3.0, 0.0), name="floor")
    mine = _floor_scene("compiled", floor(), integrator=KickDrift())
    builtin = _floor_scene("compiled", floor(), integrator=SymplecticEuler())
    on_numpy = _floor_scene("numpy", floor(), integrator=KickDrift())
    for sim in (mine, builtin, on_numpy):
        sim.run(steps=400)
    assert mine.engine_report()["engine"] == "compiled"
    assert np.array_equal(mine.state.q, builtin.state.q)          # the kernels' scheme, bit for bit
    assert np.max(np.abs(mine.state.q - on_numpy.state.q)) < 1e-10   # and its own steps, to rounding
