"""The energy ledger closes, converges with the time step, and catches laws that break energy."""

import numpy as np
import pytest

from granular import (Dimer, Disk, FlatWall, GallasSokolowski, GranularError, HertzMindlin, LinearSpringDashpot,
                      RoughWall, Simulation, Translation)
from granular.contact_laws import RollingResistance


def box(law, dt_fraction=0.0283, n=40, seed=0, until=1.0, walls=None, grain=None):
    """Dimers dropped into a rough-floored box: they bounce, slide and settle."""
    rng = np.random.default_rng(seed)
    walls = walls or [RoughWall((-0.5, 0.0), (8.5, 0.0), diameter=0.5, spacing=0.5, name="floor"),
                      FlatWall((0.0, -0.5), (0.0, 30.0), name="left"), FlatWall((8.0, -0.5), (8.0, 30.0), name="right")]
    sim = Simulation(law=law, walls=walls, dt_fraction=dt_fraction)
    k = np.arange(n)
    pos = np.column_stack([1.0 + 1.9 * (k % 4), 1.0 + 1.6 * (k // 4)])
    sim.add_grains(grain or Dimer(elongation=0.5, diameter=1.0, mass=1.0), pos, angles=rng.uniform(0, np.pi, n),
                   velocities=rng.normal(0, 0.5, (n, 2)))
    sim.run(until=until)
    return sim


LAWS = {
    "linear": lambda: LinearSpringDashpot(stiffness=2e4, damping=10.0, friction=0.4),
    "paper": lambda: GallasSokolowski(young=2e4, dissipation=30.0, shear_dissipation=30.0, friction=0.4),
    "hertz": lambda: HertzMindlin(stiffness=1e5, damping=5.0, friction=0.4),
    "rolling": lambda: RollingResistance(LinearSpringDashpot(stiffness=2e4, damping=10.0, friction=0.4), 0.05),
}


@pytest.mark.parametrize("law", sorted(LAWS))
def test_books_balance_in_a_settling_box(law):
    """Gravity's work goes into kinetic energy, springs and dissipation; the residual is rounding-small."""
    b = box(LAWS[law]()).energy_balance()
    assert b["work_gravity"] > 100.0                          # the grains fell several diameters
    assert b["dissipated_normal"] > 1.0 and b["dissipated_friction"] > 1.0
    if law == "rolling":
        assert b["dissipated_rolling"] > 0.0
    assert b["relative_error"] < 1e-3, b


def test_residual_converges_with_the_time_step():
    """Halving dt shrinks the ledger residual of an undamped frictionless box (no dissipation at all)."""
    law = lambda: LinearSpringDashpot(stiffness=2e4, damping=0.0, friction=0.0)
    errs = [box(law(), dt_fraction=f, until=0.6).energy_balance()["relative_error"] for f in (0.0566, 0.0283, 0.01415)]
    assert errs[0] > errs[1] > errs[2]
    order = np.log2(errs[0] / errs[2]) / 2
    assert order > 1.0, (errs, order)


def test_frictionless_elastic_box_dissipates_nothing():
    """No dashpot and no friction: both dissipation channels stay at the level of the residual."""
    b = box(LinearSpringDashpot(stiffness=2e4, damping=0.0, friction=0.0), dt_fraction=0.01415, until=0.6).energy_balance()
    assert b["dissipated_friction"] == 0.0
    assert abs(b["dissipated_normal"]) < 1e-4 * b["work_gravity"]


def test_a_moving_wall_does_work():
    """A wall pushed into the grains puts energy in: work_walls > 0, and the books still balance."""
    push = Translation(velocity=(-0.5, 0.0), start=0.3)
    walls = [RoughWall((-0.5, 0.0), (8.5, 0.0), diameter=0.5, spacing=0.5, name="floor"),
             FlatWall((0.0, -0.5), (0.0, 30.0), name="left"),
             FlatWall((8.0, -0.5), (8.0, 30.0), name="right", motion=push)]
    b = box(LAWS["linear"](), walls=walls, until=1.5).energy_balance()
    assert b["work_walls"] > 1.0
    assert b["relative_error"] < 1e-3, b


class WrongEnergy(LinearSpringDashpot):
    """Broken on purpose: the force is 1.5 k delta but the energy claims k delta^2 / 2."""

    def normal_force(self, c):
        return 1.5 * super().normal_force(c)


def test_a_law_whose_force_is_not_the_derivative_of_its_energy_is_caught():
    good = box(LinearSpringDashpot(stiffness=2e4, damping=0.0, friction=0.0), until=0.6).energy_balance()
    bad = box(WrongEnergy(stiffness=2e4, damping=0.0, friction=0.0), until=0.6).energy_balance()
    assert bad["relative_error"] > 100 * good["relative_error"]


def test_frozen_grains_and_removed_walls_are_booked():
    """Freezing moving grains and removing a loaded wall take their energy out through 'removed'."""
    sim = box(LAWS["linear"](), until=0.8)
    sim.freeze(np.arange(5))
    sim.remove_wall("right")
    sim.run(until=1.3)
    b = sim.energy_balance()
    assert b["removed"] > 0.0
    assert b["relative_error"] < 1e-3, b


def test_grains_added_mid_run_bring_their_energy():
    sim = box(LAWS["linear"](), until=0.5)
    sim.add_grains(Disk(diameter=1.0, mass=1.0), [[4.0, 25.0]], velocities=[[0.0, -3.0]])
    sim.run(until=1.2)
    b = sim.energy_balance()
    assert b["added"] == pytest.approx(4.5)
    assert b["relative_error"] < 1e-3, b


def test_ledger_off_and_not_started_are_clear_errors():
    sim = Simulation(law=LAWS["linear"](), energy_ledger=False)
    sim.add_grains(Disk(diameter=1.0, mass=1.0), [[0.0, 0.0]])
    sim.run(steps=3)
    with pytest.raises(GranularError, match="energy_ledger=False"):
        sim.energy_balance()
    fresh = Simulation(law=LAWS["linear"]())
    fresh.add_grains(Disk(diameter=1.0, mass=1.0), [[0.0, 0.0]])
    with pytest.raises(GranularError, match="no step has run"):
        fresh.energy_balance()
    with pytest.raises(GranularError, match="energy_ledger"):
        Simulation(energy_ledger="yes")


def test_ledger_does_not_change_the_trajectory():
    """Keeping the books only reads: with and without the ledger the runs are bit-identical."""
    a = box(LAWS["linear"](), until=0.3)
    rng = np.random.default_rng(0)
    sim = Simulation(law=LAWS["linear"](), energy_ledger=False, dt_fraction=0.0283,
                     walls=[RoughWall((-0.5, 0.0), (8.5, 0.0), diameter=0.5, spacing=0.5, name="floor"),
                            FlatWall((0.0, -0.5), (0.0, 30.0), name="left"),
                            FlatWall((8.0, -0.5), (8.0, 30.0), name="right")])
    k = np.arange(40)
    sim.add_grains(Dimer(elongation=0.5, diameter=1.0, mass=1.0), np.column_stack([1.0 + 1.9 * (k % 4), 1.0 + 1.6 * (k // 4)]),
                   angles=rng.uniform(0, np.pi, 40), velocities=rng.normal(0, 0.5, (40, 2)))
    sim.run(until=0.3)
    assert np.array_equal(a.state.q, sim.state.q) and np.array_equal(a.state.v, sim.state.v)


def _opened(engine, law, state, memory):
    """A fresh simulation of ``state`` on ``engine`` with ``memory`` committed; its books opened by a 0-step run."""
    sim = Simulation(law=law, walls=[RoughWall((-0.5, 0.0), (8.5, 0.0), diameter=0.5, spacing=0.5, name="floor"),
                                     FlatWall((0.0, -0.5), (0.0, 30.0), name="left"),
                                     FlatWall((8.0, -0.5), (8.0, 30.0), name="right", motion=Translation((0.3, 0.0)))],
                     engine=engine, dt=state["dt"])
    sim.add_grains(Dimer(elongation=0.5, diameter=1.0, mass=1.0), state["q"][:2].T, angles=state["q"][2],
                   velocities=state["v"][:2].T, omegas=state["v"][2])
    sim.load_contact_memory(memory)
    sim.run(steps=0)                                   # opens the books with the running engine's energies
    return sim


@pytest.mark.parametrize("law", ["linear", "paper"])
def test_the_books_open_with_the_same_energies_on_every_engine(law):
    """The ledger asks the running engine for its opening energies (``Engine.energies``): the reference
    engine (from its own contacts), numpy (its own evaluation) and compiled (the base class's default, from its
    contacts) open the same books, within 1e-12 of the energy scale, on a settling pile with a moving wall (so
    every channel's power is non-zero) and, with the linear law, tangential springs stretched."""
    from granular.engine.base import numba_available
    src = box(LAWS[law](), until=1.5)
    assert sum(len(cs.contacts) for cs in src.contacts()) > 20
    state = {"q": src.state.q.copy(), "v": src.state.v.copy(), "dt": src.dt}
    memory = src.contact_memory()
    engines = ["reference", "numpy"] + (["compiled"] if numba_available()[0] else [])
    sims = {e: _opened(e, LAWS[law](), state, memory) for e in engines}
    books = {e: (s.ledger.initial, s.ledger.last_powers) for e, s in sims.items()}
    ref_initial, ref_powers = books["reference"]
    assert ref_initial["normal"] > 0 and (ref_initial["tangential"] > 0 or law == "paper")   # (no spring in the paper's)
    assert all(abs(ref_powers[c]) > 0 for c in ("work_gravity", "work_walls", "normal_dissipation",
                                                 "tangential_power")), ref_powers
    scale = sum(ref_initial.values())
    pscale = sum(abs(p) for p in ref_powers.values())
    for e, (initial, powers) in books.items():
        for k in initial:
            assert abs(initial[k] - ref_initial[k]) <= 1e-12 * scale, (e, k, initial[k], ref_initial[k])
        for c in powers:
            assert abs(powers[c] - ref_powers[c]) <= 1e-12 * pscale, (e, c, powers[c], ref_powers[c])
    for e, s in sims.items():                          # energy_balance's elastic energy: the query engine's
        b = s.energy_balance()
        assert abs(b["elastic"] - (ref_initial["normal"] + ref_initial["tangential"])) <= 1e-12 * scale, e


def test_the_books_open_with_the_running_engine(monkeypatch):
    """The run loop opens the books through the engine it runs (not the numpy engine behind another)."""
    from granular.engine.reference import ReferenceEngine
    asked = []
    real = ReferenceEngine.energies

    def spy(self, sim, powers=True):
        asked.append(powers)
        return real(self, sim, powers)

    monkeypatch.setattr(ReferenceEngine, "energies", spy)
    sim = Simulation(law=LinearSpringDashpot(stiffness=1e4, friction=0.5), engine="reference",
                     walls=[FlatWall((-5.0, 0.0), (5.0, 0.0), name="floor")])
    sim.add_grains(Disk(1.0), [[0.0, 0.49]])
    monkeypatch.setattr(type(sim.numpy_engine), "ledger_start", lambda self: pytest.fail("numpy opened the books"))
    sim.run(steps=3)
    sim.energy_balance()
    assert asked == [True, False], asked
