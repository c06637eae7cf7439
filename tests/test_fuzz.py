"""Fuzzing the public constructors and the configuration loader with malformed input (hypothesis).

The property, for every generated input: the call either succeeds and gives a finite, sane object, or
raises :class:`~granular.errors.GranularError`. Anything else fails the test: TypeError, IndexError,
ZeroDivisionError, OverflowError, MemoryError, NumPy's errors, a RuntimeWarning (overflow, invalid value;
turned into an error here), a NaN in the result, or a simulation left half-changed by a refused call.

The number of inputs tried is counted per test (``FUZZ_COUNTS`` in ``conftest.py``): the terminal
summary prints it and ``tests/.fuzz_counts.json`` records it. A default run tries a few thousand
inputs in well under a minute; ``GRANULAR_FUZZ_EXAMPLES=N`` runs N examples per test instead (a
longer hunt, e.g. ``GRANULAR_FUZZ_EXAMPLES=2000``).
"""

from __future__ import annotations

import dataclasses
import math
import os
import string
import warnings

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from hypothesis.extra import numpy as hnp

from conftest import FUZZ_COUNTS
from granular import (Cluster, Dimer, Disk, ExplicitEuler, FlatWall, GallasSokolowski, GearPredictorCorrector,
                      HertzMindlin, LinearSpringDashpot, MaterialTable, RigidChain, RollingResistance, Rotation,
                      RoughWall, Simulation, SphereWall, SymplecticEuler, Translation, VelocityVerlet,
                      dimer_population)
from granular.experiments.config import (RUN_OPTIONS, SCENE_KEYS, SWEEP_OPTIONS, SweepConfig, loads_scene,
                             loads_sweep, to_toml)
from granular.experiments.study import load_config  # noqa: E402
from granular.errors import GranularError, GranularWarning
from granular.integrators import INTEGRATORS, get_integrator
from granular.experiments.presets import PaperScene
from granular.walls import Static

_ENV = os.environ.get("GRANULAR_FUZZ_EXAMPLES")


def fuzz(examples: int):
    """Hypothesis settings of one fuzz test: ``examples`` inputs (``GRANULAR_FUZZ_EXAMPLES`` overrides)."""
    return settings(max_examples=int(_ENV) if _ENV else examples, deadline=None, derandomize=False,
                    suppress_health_check=[HealthCheck.too_slow, HealthCheck.filter_too_much,
                                           HealthCheck.data_too_large])


REFUSED = object()


def attempt(fn, *args, **kwargs):
    """``fn(*args, **kwargs)``, or :data:`REFUSED` if it raised GranularError; anything else propagates.

    A RuntimeWarning (NumPy overflow, invalid value, division by zero) is raised as an error: a constructor
    that computes garbage silently is as wrong as one that crashes. GranularWarning (legal but risky input)
    is allowed.
    """
    with warnings.catch_warnings():
        warnings.simplefilter("error", RuntimeWarning)
        warnings.simplefilter("ignore", GranularWarning)
        try:
            return fn(*args, **kwargs)
        except GranularError as err:
            msg = str(err)
            assert msg and ": " in msg, f"a GranularError must say who complains and why, got {msg!r}"
            return REFUSED


def count(name: str) -> None:
    FUZZ_COUNTS[name] = FUZZ_COUNTS.get(name, 0) + 1


def finite(*values) -> bool:
    return all(np.all(np.isfinite(np.asarray(v, dtype=float))) for v in values)


# ============================================================================================ strategies
class Opaque:
    """An object that is no number, no array, no grain, no law."""

    def __repr__(self):
        return "Opaque()"


#: values that are wrong almost everywhere a number or array is wanted
junk = st.one_of(
    st.none(), st.booleans(), st.text(max_size=4), st.binary(max_size=3), st.just(Opaque()),
    st.complex_numbers(max_magnitude=10, allow_nan=False), st.integers(min_value=-10**30, max_value=10**30),
    st.sampled_from([10**400, -10**400, math.nan, math.inf, -math.inf, np.float64(np.nan), np.int64(-3), np.bool_(True), 1e308, -1e308,
                     5e-324, 1e-300, 1e300, 0, 0.0, -0.0, -1, 2**63, np.float32(1e38)]),
    st.lists(st.floats(allow_nan=True, allow_infinity=True), max_size=3), st.dictionaries(st.text(max_size=2),
                                                                                       st.integers(), max_size=2),
    st.tuples(), st.just([[1.0], [1.0, 2.0]]), st.just(np.array([1.0, 2.0])), st.just(np.zeros((2, 2))),
)
#: ordinary positive numbers (so that many inputs pass and the success path is checked too)
plausible = st.one_of(st.floats(min_value=1e-3, max_value=1e3), st.integers(min_value=1, max_value=100))
#: any float at all: tiny, huge, negative, NaN, inf
any_float = st.floats(allow_nan=True, allow_infinity=True)
number = st.one_of(plausible, any_float, junk)

#: arrays of any shape and dtype, most of them malformed for any particular use
any_array = hnp.arrays(
    dtype=st.sampled_from([np.float64, np.float32, np.int64, np.bool_, np.complex128, np.dtype("U2")]),
    shape=hnp.array_shapes(min_dims=0, max_dims=3, min_side=0, max_side=4),
)


def arrays_of(shape, elements=None):
    """float64 arrays of exactly ``shape`` with any elements (NaN, inf, huge, negative)."""
    return hnp.arrays(np.float64, shape, elements=elements if elements is not None else any_float)


def array_like(shape):
    """Something meant to be an array of ``shape``: right, wrong shape, wrong dtype, ragged lists, junk."""
    good = arrays_of(shape, st.floats(min_value=-50, max_value=50))
    return st.one_of(good, good.map(lambda a: a.tolist()), arrays_of(shape), any_array,
                     st.lists(st.lists(number, max_size=3), max_size=3), junk)


masses = st.one_of(st.none(), plausible, number)
common = st.fixed_dictionaries({}, optional={
    "density": masses, "mass": masses, "mass_model": st.one_of(st.sampled_from(["exact", "sum"]), junk),
    "material": st.one_of(st.integers(min_value=-3, max_value=2**40), junk)})


# ============================================================================================ grains
def check_grain(g) -> None:
    """A grain that was built is finite and consistent: the union-of-disks bounds hold."""
    r = np.asarray(g.radii)
    assert g.n_sites >= 1 and g.offsets.shape == (g.n_sites, 2) and r.shape == (g.n_sites,)
    assert finite(g.offsets, r, g.area, g.shape_area, g.mass, g.inertia, g.density, g.bounding_radius)
    assert np.all(r > 0) and g.area > 0 and g.mass > 0 and g.inertia > 0 and g.density > 0
    disks = math.pi * r**2
    assert disks.max() * (1 - 1e-9) <= g.shape_area <= disks.sum() * (1 + 1e-9)
    assert g.bounding_radius >= r.max() * (1 - 1e-12)
    assert g.mass == pytest.approx(g.density * g.area, rel=1e-9)
    assert np.any(g.contact_mask) and not g.offsets.flags.writeable
    assert repr(g).startswith(type(g).__name__ + "(")


def _grain_case(name, fn, *args, **kwargs):
    count(name)
    g = attempt(fn, *args, **kwargs)
    if g is not REFUSED:
        check_grain(g)


@fuzz(600)
@given(diameter=number, kw=common)
def test_fuzz_disk(diameter, kw):
    _grain_case("Disk", Disk, diameter, **kw)


@fuzz(600)
@given(elongation=number, diameter=st.one_of(plausible, number), diameter2=st.one_of(st.none(), plausible, number),
       kw=common)
def test_fuzz_dimer(elongation, diameter, diameter2, kw):
    _grain_case("Dimer", Dimer, elongation, diameter, diameter2, **kw)


@fuzz(500)
@given(diameters=st.one_of(plausible, array_like((3,)), array_like((2,))),
       spacing=st.one_of(plausible, array_like((2,)), array_like((1,)), number),
       n_sites=st.one_of(st.none(), st.integers(min_value=-2, max_value=2**70), junk), kw=common)
def test_fuzz_rigid_chain(diameters, spacing, n_sites, kw):
    _grain_case("RigidChain", RigidChain, diameters, spacing, n_sites=n_sites, **kw)


@fuzz(500)
@given(centers=st.one_of(array_like((3, 2)), array_like((1, 2)), array_like((0, 2))),
       diameters=st.one_of(plausible, array_like((3,)), number), kw=common)
def test_fuzz_cluster(centers, diameters, kw):
    _grain_case("Cluster", Cluster, centers, diameters, **kw)


@fuzz(300)
@given(spacing=number, diameter=st.one_of(plausible, number), bond_angle=st.one_of(
    st.floats(min_value=0.01, max_value=3.2), number), kw=common)
def test_fuzz_trimer(spacing, diameter, bond_angle, kw):
    _grain_case("Cluster.trimer", Cluster.trimer, spacing, diameter, bond_angle=bond_angle, **kw)


@fuzz(400)
@given(n=st.one_of(st.integers(min_value=-2, max_value=30), st.integers(min_value=10**7 + 1, max_value=10**30), junk),
       cls=st.one_of(st.sampled_from(["A", "B", "C", "D", "b", "E", ""]), junk),
       diameter=st.one_of(plausible, number), diameter2=st.one_of(st.none(), plausible, number),
       elongation=st.one_of(plausible, number), rng=st.one_of(st.none(), st.integers(-1, 2**64), junk),
       kw=common)
def test_fuzz_dimer_population(n, cls, diameter, diameter2, elongation, rng, kw):
    count("dimer_population")
    grains = attempt(dimer_population, n, cls, diameter=diameter, diameter2=diameter2, elongation=elongation,
                     rng=rng, **kw)
    if grains is not REFUSED:
        assert len(grains) == n
        for g in {id(g): g for g in grains}.values():
            check_grain(g)


# ============================================================================================ contact laws
def check_law(law) -> None:
    numbers = {k: v for k, v in vars(law).items() if isinstance(v, (int, float, np.floating)) and
               not isinstance(v, bool)}
    assert finite(*numbers.values()), numbers
    assert isinstance(law.history_size, int) and law.history_size >= 0
    assert isinstance(law.has_tangential, bool)
    for name in ("stiffness", "young", "tangential_stiffness"):
        if name in numbers:
            assert numbers[name] > 0
    for name in ("damping", "dissipation", "shear_dissipation", "friction", "tangential_damping",
                 "coefficient", "viscosity"):
        if name in numbers:
            assert numbers[name] >= 0
    if hasattr(law, "limit_damping"):
        assert isinstance(law.limit_damping, bool)


flag = st.one_of(st.booleans(), st.just(np.bool_(False)), junk)
optional_number = st.one_of(st.none(), number)


@fuzz(400)
@given(cls=st.sampled_from([LinearSpringDashpot, HertzMindlin]), stiffness=number, damping=number,
       kt=optional_number, gt=optional_number, friction=number, limit=flag)
def test_fuzz_spring_laws(cls, stiffness, damping, kt, gt, friction, limit):
    count(cls.__name__)
    law = attempt(cls, stiffness=stiffness, damping=damping, tangential_stiffness=kt, tangential_damping=gt,
                  friction=friction, limit_damping=limit)
    if law is not REFUSED:
        check_law(law)


@fuzz(300)
@given(young=number, dissipation=number, shear=number, friction=number, limit=flag)
def test_fuzz_gallas_sokolowski(young, dissipation, shear, friction, limit):
    count("GallasSokolowski")
    law = attempt(GallasSokolowski, young=young, dissipation=dissipation, shear_dissipation=shear,
                  friction=friction, limit_damping=limit)
    if law is not REFUSED:
        check_law(law)
        assert math.isfinite(law.critical_frequency(1.0, 0.5))


laws = st.one_of(st.builds(LinearSpringDashpot), st.builds(GallasSokolowski), st.builds(HertzMindlin))


@fuzz(200)
@given(law=st.one_of(laws, junk), coefficient=number, viscosity=number)
def test_fuzz_rolling_resistance(law, coefficient, viscosity):
    count("RollingResistance")
    rr = attempt(RollingResistance, law, coefficient, viscosity=viscosity)
    if rr is not REFUSED:
        check_law(rr)
        assert rr.history_size == law.history_size


material = st.one_of(st.integers(min_value=-2, max_value=2**33), junk)
label = st.one_of(st.integers(min_value=-2, max_value=5), st.sampled_from([True, False, 2**31, 2**31 - 1, np.int64(1),
                                                                         np.uint8(3)]))
hashable = st.one_of(st.integers(min_value=-2, max_value=2**33), st.none(), st.booleans(), st.text(max_size=3),
                     st.floats(), st.just(np.int64(1)), st.just(np.bool_(False)))


@fuzz(300)
@given(table=st.one_of(st.dictionaries(st.one_of(st.tuples(label, label), st.tuples(hashable, hashable), hashable,
                                                 st.tuples(hashable)),
                                       st.one_of(laws, laws, junk), min_size=1, max_size=3), junk),
       default=st.one_of(st.none(), laws, junk))
def test_fuzz_material_table(table, default):
    count("MaterialTable")
    mt = attempt(MaterialTable, table, default=default)
    if mt is not REFUSED:
        assert mt.laws and all(0 <= a <= b < 2**31 for a, b in mt.laws)
        assert isinstance(mt.history_size, int) and mt.history_size >= 0


# ============================================================================================ walls
def check_wall(w) -> None:
    pos = w.element_positions(0.0)            # spheres: their centres; a flat wall: its two end points
    assert pos.shape == (2, w.n_elements if isinstance(w, SphereWall) else 2) and w.n_elements >= 1
    assert finite(pos)
    assert math.isfinite(w.reach()) and w.reach() >= 0
    assert isinstance(w.name, str) and w.name and isinstance(w.material, int) and w.material >= 0
    assert isinstance(w.motion, Static | Rotation | Translation)


def check_motion(m) -> None:
    assert m.stop > m.start and not math.isnan(m.stop)
    for t in (m.start, m.start + 1.0, 1e6):
        assert finite(m.angle(t), m.omega(t), m.shift(t), m.shift_velocity(t))


point = st.one_of(array_like((2,)), st.tuples(st.floats(-1e3, 1e3), st.floats(-1e3, 1e3)))
motions = st.one_of(st.none(), st.builds(Static), st.builds(Rotation, st.just((0.0, 0.0)), st.floats(-1, 1)),
                    st.builds(Translation, st.just((1.0, 0.0))), junk)
wall_common = st.fixed_dictionaries({}, optional={"material": material, "name": st.one_of(st.none(), st.text(
    max_size=5), junk), "motion": motions})


@fuzz(400)
@given(start=point, end=point, kw=wall_common)
def test_fuzz_flat_wall(start, end, kw):
    count("FlatWall")
    w = attempt(FlatWall, start, end, **kw)
    if w is not REFUSED:
        check_wall(w)
        assert math.isfinite(float(np.sum((w.end - w.start) ** 2))) and np.any(w.end != w.start)


@fuzz(400)
@given(start=point, end=point, diameter=st.one_of(plausible, number), spacing=st.one_of(st.none(), plausible,
                                                                                         number), kw=wall_common)
def test_fuzz_rough_wall(start, end, diameter, spacing, kw):
    count("RoughWall")
    w = attempt(RoughWall, start, end, diameter, spacing, **kw)
    if w is not REFUSED:
        check_wall(w)
        assert np.all(w.radii > 0)


@fuzz(400)
@given(centers=st.one_of(array_like((3, 2)), array_like((0, 2))), diameters=st.one_of(
    plausible, array_like((3,)), number), kw=wall_common)
def test_fuzz_sphere_wall(centers, diameters, kw):
    count("SphereWall")
    w = attempt(SphereWall, centers, diameters, **kw)
    if w is not REFUSED:
        check_wall(w)
        assert w.radii.shape == (w.n_elements,) and np.all(w.radii > 0) and finite(w.radii)


times = st.one_of(st.floats(-10, 10), number)


@fuzz(400)
@given(kind=st.sampled_from(["rotation", "translation"]), vector=point, rate=number, start=times, stop=times)
def test_fuzz_motions(kind, vector, rate, start, stop):
    count("Rotation/Translation")
    if kind == "rotation":
        m = attempt(Rotation, vector, rate, start=start, stop=stop)
    else:
        m = attempt(Translation, vector, start=start, stop=stop)
    if m is not REFUSED:
        check_motion(m)


# ============================================================================================ integrators
@fuzz(200)
@given(spec=st.one_of(st.sampled_from(sorted(INTEGRATORS)), st.text(max_size=12), junk,
                      st.sampled_from([VelocityVerlet, GearPredictorCorrector, ExplicitEuler])),
       order=st.one_of(st.integers(-1, 7), junk), detect=flag)
def test_fuzz_integrators(spec, order, detect):
    count("integrators")
    for fn, args in ((get_integrator, (spec,)), (GearPredictorCorrector, (order, detect)),
                     (VelocityVerlet, (detect,)), (SymplecticEuler, ())):
        integ = attempt(fn, *args)
        if integ is not REFUSED:
            assert isinstance(integ.name, str) and integ.name
            assert math.isfinite(integ.stability_limit) and integ.stability_limit >= 0
            assert integ.accuracy_order >= 1


# ============================================================================================ simulations
def check_simulation(sim, n_bodies=0) -> None:
    st_ = sim.state
    assert st_.n_bodies == n_bodies
    assert finite(sim.gravity) and sim.gravity.shape == (2,)
    assert finite(st_.q, st_.v, st_.mass, st_.inertia, st_.site_offset, st_.site_radius)
    assert np.all(st_.mass > 0) and np.all(st_.inertia > 0) and np.all(st_.site_radius > 0)
    assert st_.fixed.dtype == bool and st_.fixed.shape == (n_bodies,)
    assert isinstance(sim.check_every, int) and sim.check_every >= 1
    assert sim.dt_fraction > 0 and sim.max_overlap > 0 and sim.overlap_tolerance > 0


def _floor():
    return FlatWall((0.0, 0.0), (10.0, 0.0), name="floor")


@fuzz(400)
@given(law=st.one_of(laws, st.sampled_from(["gallas-sokolowski", "linear-spring-dashpot", "nope"]), junk),
       integrator=st.one_of(st.sampled_from(sorted(INTEGRATORS)), st.builds(VelocityVerlet), junk),
       walls=st.one_of(st.just(()), st.builds(lambda: [_floor()]), st.builds(_floor), st.builds(
           lambda: [_floor(), _floor()]), st.lists(junk, max_size=2), junk),
       kw=st.fixed_dictionaries({}, optional={
           "gravity": array_like((2,)), "dt": st.one_of(st.none(), number), "skin": st.one_of(st.none(), number),
           "overlap_tolerance": number, "check_every": st.one_of(st.integers(-1, 100), junk),
           "max_overlap": number, "dt_fraction": number}))
def test_fuzz_simulation(law, integrator, walls, kw):
    count("Simulation")
    sim = attempt(Simulation, law, integrator=integrator, walls=walls, **kw)
    if sim is not REFUSED:
        check_simulation(sim)
        assert all(isinstance(w.name, str) for w in sim.walls)
        assert len({w.name for w in sim.walls}) == len(sim.walls)


grain_specs = st.one_of(st.builds(Disk), st.builds(Dimer, st.floats(0.0, 2.0)), st.just([Disk(), Dimer(0.5)]),
                        st.lists(st.sampled_from([Disk(), Dimer(0.3)]), max_size=3), junk)


@fuzz(800)
@given(grains=grain_specs, positions=st.one_of(array_like((2, 2)), array_like((0, 2)), array_like((1, 2)),
                                               array_like((3,))),
       angles=st.one_of(st.none(), array_like((2,)), number), velocities=st.one_of(st.none(), array_like((2, 2)),
                                                                                  array_like((2,)), number),
       omegas=st.one_of(st.none(), array_like((2,)), number),
       fixed=st.one_of(st.booleans(), hnp.arrays(np.bool_, st.integers(0, 3)), st.lists(st.booleans(), max_size=3),
                       junk))
def test_fuzz_add_grains(grains, positions, angles, velocities, omegas, fixed):
    """add_grains either adds finite bodies or refuses and leaves the simulation exactly as it was."""
    count("Simulation.add_grains")
    sim = Simulation(law=LinearSpringDashpot(), gravity=(0.0, -9.81))
    sim.add_grains(Disk(), positions=[[-50.0, -50.0]])                 # something to keep intact
    before = (sim.state.n_bodies, sim.state.n_sites, len(sim.grains), sim.state.q.copy())
    ids = attempt(sim.add_grains, grains, positions, angles=angles, velocities=velocities, omegas=omegas,
                  fixed=fixed)
    if ids is REFUSED:
        assert (sim.state.n_bodies, sim.state.n_sites, len(sim.grains)) == before[:3]
        assert np.array_equal(sim.state.q, before[3])
        assert sim.body_grain.shape == (sim.state.n_bodies,)
    else:
        n = len(ids)
        assert np.array_equal(ids, np.arange(1, 1 + n))
        check_simulation(sim, 1 + n)
        assert sim.body_grain.shape == (1 + n,)
        assert sim.state.n_sites >= sim.state.n_bodies


# ============================================================================================ the preset
scene_values = {
    "sigma": st.one_of(st.sampled_from([1e-3, 1.0, 2e-3]), number),
    "mass": st.one_of(st.sampled_from([1e-3, 1.0]), number),
    "n_grains": st.one_of(st.integers(-1, 500), st.integers(10**6 + 1, 10**30), junk),
    "bins": st.one_of(st.integers(0, 300), junk),
    "elongation": st.one_of(st.floats(0.0, 2.0), number),
    "grain_class": st.one_of(st.sampled_from(["A", "B", "C", "D", "a"]), junk),
    "diameter2": st.one_of(st.none(), st.floats(0.3, 1.5), number),
    "box_width": st.one_of(st.floats(1.0, 40.0), number),
    "floor_length": st.one_of(st.floats(5.0, 200.0), number),
    "wall_diameter": st.one_of(st.floats(0.1, 1.0), number),
    "wall_spacing": st.one_of(st.floats(0.1, 2.0), number),
    "integrator": st.one_of(st.sampled_from(sorted(INTEGRATORS)), st.text(max_size=6), junk),
    "contact_law": st.one_of(st.sampled_from(["gallas-sokolowski", "linear-spring-dashpot"]), st.text(max_size=6),
                             junk),
    "limit_damping": st.one_of(st.booleans(), junk),
    "floor_disorder": st.one_of(st.floats(0.0, 0.9), number),
}
other_fields = [f for f in SCENE_KEYS if f not in scene_values]
scene_kwargs = st.fixed_dictionaries({}, optional={**scene_values, **{f: number for f in other_fields}})


def check_scene(scene) -> None:
    for f in dataclasses.fields(PaperScene):
        v = getattr(scene, f.name)
        if f.name in ("grain_class", "integrator", "contact_law"):
            assert isinstance(v, str)
        elif f.name == "limit_damping":
            assert type(v) is bool
        elif f.name in ("n_grains", "bins"):
            assert type(v) is int and v >= 1
        elif v is not None:
            assert type(v) is float and math.isfinite(v), (f.name, v)
    assert scene.floor_length > scene.box_width
    assert (scene.diameter2 is not None) == (scene.grain_class == "B")
    assert loads_scene(to_toml(scene)) == (scene, {k: o[1] for k, o in RUN_OPTIONS.items()})


@fuzz(600)
@given(kw=scene_kwargs)
def test_fuzz_paper_scene(kw):
    """PaperScene(**kwargs): valid scenes are finite, write to TOML and read back; the rest is refused."""
    count("PaperScene")
    scene = attempt(PaperScene, **kw)
    if scene is not REFUSED:
        check_scene(scene)
        if scene.n_grains <= 500:     # the grains it makes, and the box they are poured into
            grains = scene.grains(np.random.default_rng(0))
            assert len(grains) == scene.n_grains
            x0, x1, y0, y1 = scene.pour_region(grains)
            assert finite(x0, x1, y0, y1) and x0 < x1 and y0 < y1


# ============================================================================================ TOML documents
_bare = string.ascii_letters + string.digits + "_-"
toml_scalar = st.one_of(
    st.integers(min_value=-10**25, max_value=10**25), st.floats(allow_nan=True, allow_infinity=True),
    st.booleans(), st.text(max_size=6), st.sampled_from([0, 1, 300, 0.6, 20.0, 100.0, 1e-4, "A", "B", "tilt",
                                                         "repose", "0:1:0.5", "gravity", "velocity-verlet"]))
toml_value = st.recursive(toml_scalar, lambda inner: st.one_of(
    st.lists(inner, max_size=3), st.dictionaries(st.text(_bare, min_size=1, max_size=4), inner, max_size=2)),
    max_leaves=5)
all_keys = sorted({*SCENE_KEYS, *RUN_OPTIONS, *SWEEP_OPTIONS, "seed", "elongaton", "n_grain", "Seed"})
toml_key = st.one_of(st.sampled_from(all_keys), st.text(_bare, min_size=1, max_size=8), st.text(min_size=1,
                                                                                                max_size=4))
toml_table = st.dictionaries(toml_key, toml_value, max_size=5)
toml_doc = st.dictionaries(st.one_of(st.sampled_from(["scene", "run", "sweep"]), toml_key),
                           st.one_of(toml_table, toml_value), max_size=3)


def _key(k: str) -> str:
    return k if k and all(c in _bare for c in k) else '"' + k.replace("\\", "\\\\").replace('"', '\\"') + '"'


def _render(v) -> str:
    if isinstance(v, dict):
        return "{" + ", ".join(f"{_key(k)} = {_render(x)}" for k, x in v.items()) + "}"
    if isinstance(v, list):
        return "[" + ", ".join(_render(x) for x in v) + "]"
    if isinstance(v, str):
        return '"' + "".join(c if c.isprintable() and c not in '"\\' else f"\\u{ord(c):04X}"
                             for c in v if not 0xD800 <= ord(c) <= 0xDFFF) + '"'
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, float):
        return "nan" if math.isnan(v) else ("inf" if v > 0 else "-inf") if math.isinf(v) else repr(v)
    return str(v)


def render_doc(doc: dict) -> str:
    """A generated document as TOML: plain keys first, then one [table] per dict value."""
    lines = [f"{_key(k)} = {_render(v)}" for k, v in doc.items() if not isinstance(v, dict)]
    for k, v in doc.items():
        if isinstance(v, dict):
            lines.append(f"[{_key(k)}]")
            lines += [f"{_key(kk)} = {_render(vv)}" for kk, vv in v.items()]
    return "\n".join(lines) + "\n"


def _load_any(text, source):
    """What ``load_config`` does, on text: a [sweep] table makes it a sweep."""
    if "[sweep]" in text:
        return "sweep", loads_sweep(text, source)
    return "scene", loads_scene(text, source)


def check_loaded(kind, cfg, source) -> None:
    if kind == "sweep":
        assert isinstance(cfg, SweepConfig) and len(cfg) >= 1
        check_scene(cfg.scene)
        assert all(math.isfinite(e) and e >= 0 for e in cfg.elongations)
        assert loads_sweep(cfg.to_toml(), source) == cfg
    else:
        scene, run = cfg
        check_scene(scene)
        assert set(run) == set(RUN_OPTIONS)
        assert loads_scene(to_toml(scene, run), source) == (scene, run)


def _fuzz_text(text, source="fuzz.toml"):
    result = attempt(_load_any, text, source)
    if result is REFUSED:
        with pytest.raises(GranularError) as err:      # refused again, and the message names the document
            _load_any(text, source)
        assert str(err.value).startswith(source + ": "), str(err.value)
    else:
        check_loaded(*result, source)


@fuzz(800)
@given(doc=toml_doc)
def test_fuzz_toml_documents(doc):
    """Random tables, keys (valid, misspelt, arbitrary) and values (wrong types, NaN, inf, huge ints, nesting)."""
    count("TOML documents")
    _fuzz_text(render_doc(doc))


_valid_scene = {"elongation": 0.3, "n_grains": 60, "box_width": 10.0, "floor_length": 50.0}


@fuzz(600)
@given(key=st.sampled_from(SCENE_KEYS + tuple(f"run.{k}" for k in RUN_OPTIONS)), value=toml_value,
       sweep=st.booleans(), sweep_key=st.sampled_from(tuple(SWEEP_OPTIONS)), sweep_value=toml_value)
def test_fuzz_one_bad_value_in_a_valid_file(key, value, sweep, sweep_key, sweep_value):
    """A valid file with one value replaced by anything: only that value can make it fail."""
    count("TOML one value")
    scene = dict(_valid_scene)
    table, _, name = key.rpartition(".")
    run = {}
    if table == "run":
        run[name] = value
    else:
        scene[name] = value
    doc = {"scene": scene}
    if sweep:
        scene.pop("elongation", None)
        doc["sweep"] = {sweep_key: sweep_value, "workers": 1} if sweep_key not in ("workers", "scheduler") \
            else {sweep_key: sweep_value}
    elif run:
        doc["run"] = run
    _fuzz_text(render_doc(doc))


@fuzz(400)
@given(text=st.one_of(st.text(max_size=60), st.text(alphabet="[]=\"'#.,{}\n abc1-e_", max_size=60)))
def test_fuzz_toml_text(text):
    """Arbitrary text, mostly not TOML at all."""
    count("TOML text")
    _fuzz_text(text)


@fuzz(50)
@given(data=st.binary(max_size=40))
def test_fuzz_config_files(data, tmp_path_factory):
    """Arbitrary bytes in a file (not UTF-8, NUL bytes, ...) through load_config."""
    count("TOML files")
    path = tmp_path_factory.mktemp("fuzz") / "c.toml"
    path.write_bytes(data)
    result = attempt(load_config, path)
    if result is not REFUSED:
        check_loaded(*result, str(path))
