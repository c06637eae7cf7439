"""The compiled engine against the numpy engine and the reference: forces, trajectories, restarts, fallbacks."""

import os
import subprocess
import sys

import numpy as np
import pytest

from granular import (Dimer, Disk, FlatWall, GallasSokolowski, GranularError, HertzMindlin, LinearSpringDashpot,
                      MaterialTable, RollingResistance, Rotation, RoughWall, Simulation, Translation)
from granular.checkpoint import load_checkpoint, save_checkpoint
from granular.engine.base import numba_available
from granular.engine.reference import ReferenceEngine, site_positions
from granular.integrators import ExplicitEuler, Gear3, Gear4, Gear5, GearPredictorCorrector, SymplecticEuler
from granular.testing.engines import compare_forces, position_rounding

pytestmark = pytest.mark.skipif(not numba_available()[0], reason="numba is not available (GRANULAR_NO_NUMBA or "
                                "not installed): the compiled engine cannot run")

LAWS = {
    "paper": lambda: GallasSokolowski(young=1e4, dissipation=10.0, shear_dissipation=10.0, friction=0.2),
    "linear": lambda: LinearSpringDashpot(stiffness=1e4, damping=10.0, friction=0.5),
    "linear-clipped": lambda: LinearSpringDashpot(stiffness=1e4, damping=30.0, friction=0.3, limit_damping=True),
    "hertz": lambda: HertzMindlin(stiffness=1e5, damping=5.0, friction=0.4),
}


def box(engine, law, grain="disk", n=40, seed=0, fixed=False, integrator="velocity-verlet", spin=0.0):
    """Grains dropped into a box with a flat floor and rough side walls (one removed), gravity on.

    ``grain="mixed"``: disks of material 0 and dimers of material 1, alternating, on a floor of
    material 1 between rough walls of materials 0 (left) and 1 (right): every pair of a
    :class:`MaterialTable` of materials 0 and 1 touches, grain-grain and grain-wall. With ``spin``
    grains start with random spins of that size, so that rolling resistance has work to do.
    """
    walls = [FlatWall((-4.0, 0.0), (4.0, 0.0), name="floor", material=1),
             RoughWall((-4.0, 0.0), (-4.0, 9.0), diameter=0.5, spacing=0.5, name="left"),
             RoughWall((4.0, 0.0), (4.0, 9.0), diameter=0.4, spacing=0.5, name="right", material=1),
             RoughWall((-4.0, 9.0), (4.0, 9.0), diameter=0.5, name="lid")]
    sim = Simulation(law=law, walls=walls, engine=engine, gravity=(0.0, -9.81), integrator=integrator)
    sim.remove_wall("lid")
    rng = np.random.default_rng(seed)
    cols = 6
    k = np.arange(n)
    pos = np.column_stack([-3.0 + 1.2 * (k % cols), 0.6 + 1.15 * (k // cols)]) + rng.uniform(-0.02, 0.02, (n, 2))
    if grain == "mixed":
        g = [Disk(1.0, material=0) if a % 2 == 0 else Dimer(elongation=0.3, diameter=0.8, material=1)
             for a in range(n)]
    else:
        g = Disk(1.0) if grain == "disk" else Dimer(elongation=0.3, diameter=0.8)
    sim.add_grains(g, pos, angles=rng.uniform(0, np.pi, n), velocities=rng.normal(0, 0.3, (n, 2)),
                   omegas=rng.normal(0, spin, n) if spin else None)
    if fixed:
        sim.freeze([0])
    return sim


@pytest.mark.parametrize("law", sorted(LAWS))
@pytest.mark.parametrize("grain", ["disk", "dimer"])
def test_compiled_trajectory_matches_numpy(law, grain):
    """Same start, 1000 steps of a landing pile: positions agree to rounding growth; the run is deterministic."""
    a, b, c = (box(e, LAWS[law](), grain) for e in ("numpy", "compiled", "compiled"))
    for sim in (a, b, c):
        sim.run(steps=1000)
    assert b.engine_report()["engine"] == "compiled" and a.engine_report()["engine"] == "numpy"
    assert np.abs(a.state.q - b.state.q).max() < 1e-8
    assert np.array_equal(b.state.q, c.state.q) and np.array_equal(b.state.v, c.state.v)
    sets = {cs.kind: len(cs.contacts) for cs in b.contacts()}       # contacts were exercised
    assert sets.get("site", 0) > 0 and sets.get("floor", 0) > 0
    # and as many touch in both, kind by kind (the order of the sets is each engine's: numpy's groups, the
    # compiled engine's sim.walls order as the reference's)
    assert {cs.kind: len(cs.contacts) for cs in a.contacts()} == sets


@pytest.mark.parametrize("law", ["paper", "linear", "hertz"])
def test_one_compiled_step_equals_one_numpy_step(law):
    """From the same state and memory, one step of each engine gives the same state to 1e-12 (forces to rounding)."""
    a = box("numpy", LAWS[law](), "dimer", seed=3)
    a.run(steps=300)
    path_state = (a.state.q.copy(), a.state.v.copy())
    b = box("numpy", LAWS[law](), "dimer", seed=3)
    b.run(steps=300)
    assert np.array_equal(b.state.q, path_state[0])
    b.engine = "compiled"
    a.run(steps=1)
    b.run(steps=1)
    dv = np.abs(a.state.v - b.state.v).max()
    assert dv <= 1e-11 * np.abs(a.state.v).max() + 1e-15, dv
    assert np.abs(a.state.q - b.state.q).max() <= 1e-14 * np.abs(a.state.q).max()


def test_restart_is_bit_identical_and_crosses_engines(tmp_path):
    law = LAWS["linear"]
    ref = box("compiled", law(), "dimer", seed=5)
    ref.run(steps=600)
    half = box("compiled", law(), "dimer", seed=5)
    half.run(steps=300)
    path = tmp_path / "half.npz"
    save_checkpoint(half, path)
    again = load_checkpoint(path)
    again.engine = "compiled"
    again.run(steps=300)
    assert np.array_equal(again.state.q, ref.state.q) and np.array_equal(again.state.v, ref.state.v)
    other = load_checkpoint(path)            # written by the compiled engine, resumed by the numpy one
    other.engine = "numpy"
    other.run(steps=300)
    assert np.abs(other.state.q - ref.state.q).max() < 1e-9


def test_ledger_balances_and_divergence_is_caught():
    sim = box("compiled", LAWS["paper"](), "dimer")
    sim.run(steps=1500)
    b = sim.energy_balance()
    assert b["dissipated_normal"] > 0 and b["work_gravity"] > 0 and b["relative_error"] < 1e-2
    bad = box("compiled", LinearSpringDashpot(stiffness=1e4, damping=0.0, friction=0.0), "disk")
    bad.dt = 0.05                           # omega0 dt ~ 7: far beyond Verlet's limit of 2
    from granular import SimulationDiverged
    with pytest.warns(Warning), pytest.raises(SimulationDiverged, match="diverged by step"):
        bad.run(steps=2000)


class SofterLinear(LinearSpringDashpot):
    """A user's law: a subclass of a built-in one that changes the physics in NumPy and not in the kernel (so the
    inherited kernel is not its physics: it runs on the numpy engine)."""

    def normal_force(self, c):
        return 0.5 * super().normal_force(c)


class RenamedLinear(LinearSpringDashpot):
    """A subclass that changes no physics (a name of its own): the inherited kernel is its physics."""

    name = "renamed-linear"


def test_a_subclass_that_changes_no_physics_runs_compiled_and_follows_numpy():
    a = box("auto", RollingResistance(RenamedLinear(stiffness=1e4, damping=5.0), 0.1), "disk", n=6)
    b = box("numpy", RollingResistance(RenamedLinear(stiffness=1e4, damping=5.0), 0.1), "disk", n=6)
    a.run(steps=200)
    b.run(steps=200)
    assert a.engine_report()["engine"] == "compiled", a.engine_report()["engine_reason"]
    assert np.max(np.abs(a.state.q - b.state.q)) < 1e-10


def test_auto_falls_back_and_compiled_refuses_with_the_reason():
    rolling = lambda: RollingResistance(SofterLinear(stiffness=1e4, damping=5.0), 0.1)
    sim = box("auto", rolling(), "disk", n=6)
    sim.run(steps=5)
    r = sim.engine_report()
    assert r["engine"] == "numpy" and "RollingResistance(SofterLinear) has no compiled kernel" in r["engine_reason"]
    around_table = box("auto", RollingResistance(MaterialTable({(0, 1): LAWS["paper"]()},
                                                               default=LAWS["linear"]()), 0.1), "disk", n=6)
    around_table.run(steps=2)
    assert "RollingResistance(MaterialTable) has no compiled kernel" in around_table.engine_report()["engine_reason"]
    gap = box("auto", MaterialTable({(0, 0): LAWS["paper"](), (1, 1): LAWS["linear"]()}), "mixed", n=6)
    gap.run(steps=2)                              # materials 0 and 1 touch, and the table has no law for them
    assert "no law for the material pair (0, 1)" in gap.engine_report()["engine_reason"]
    user_in_table = box("auto", MaterialTable({(0, 0): SofterLinear()}, default=LAWS["paper"]()), "disk", n=6)
    user_in_table.run(steps=2)
    assert "SofterLinear (in the MaterialTable, materials (0, 0))" in user_in_table.engine_report()["engine_reason"]
    class Wobble(Rotation):                       # a user's motion: its angle may be anything
        def angle(self, t):
            return 0.01 * np.sin(t)
    moving = box("auto", LAWS["paper"](), "disk", n=6)
    moving.set_motion("floor", Wobble(pivot=(0.0, 0.0), rate=0.01))
    moving.run(steps=5)
    assert "motion of type Wobble with no compiled kernel" in moving.engine_report()["engine_reason"]
    strict = box("compiled", rolling(), "disk", n=6)
    with pytest.raises(GranularError, match="engine='compiled' cannot run this scene: law RollingResistance"):
        strict.run(steps=1)
    with pytest.raises(GranularError, match="engine must be one of"):
        Simulation(engine="cuda")


def test_without_numba_auto_runs_numpy():
    code = ("from granular import Simulation, Disk, LinearSpringDashpot\n"
            "sim = Simulation(law=LinearSpringDashpot(stiffness=1e3))\n"
            "sim.add_grains(Disk(1.0), [[0.0, 0.0], [1.2, 0.0]])\n"
            "sim.run(steps=3)\n"
            "r = sim.engine_report()\n"
            "print(r['engine'], '|', r['engine_reason'])\n")
    env = dict(os.environ, GRANULAR_NO_NUMBA="1")
    env.pop("GRANULAR_ENGINE", None)
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, env=env, check=True)
    assert out.stdout.startswith("numpy |") and "GRANULAR_NO_NUMBA" in out.stdout


def test_granular_engine_environment_variable():
    code = "from granular import Simulation; print(Simulation().engine)"
    env = dict(os.environ, GRANULAR_ENGINE="numpy")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, env=env, check=True)
    assert out.stdout.strip() == "numpy"
    env["GRANULAR_ENGINE"] = "warp"
    bad = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, env=env)
    assert bad.returncode != 0 and "GRANULAR_ENGINE must be one of" in bad.stderr


@pytest.mark.parametrize("law", ["paper", "linear", "hertz"])
@pytest.mark.parametrize("grain", ["disk", "dimer"])
def test_moving_walls_match_numpy_and_the_reference(law, grain):
    """A tilting floor (the paper's test) and a translating rough wall: the three engines agree,
    trajectories to rounding growth and the work done by the walls to 1e-9 relative."""
    from granular import Translation
    sims = {}
    for engine in ("numpy", "compiled", "reference"):
        sim = box(engine, LAWS[law](), grain, seed=2)
        sim.run(steps=300)
        t0 = sim.state.t
        sim.set_motion("floor", Rotation(pivot=(4.0, 0.0), rate=-0.3, start=t0, stop=t0 + 0.1))
        sim.set_motion("right", Translation(velocity=(-0.5, 0.0), start=t0))
        sim.run(steps=700)
        assert sim.engine_report()["engine"] == engine
        sims[engine] = sim
    a, b, r = sims["numpy"], sims["compiled"], sims["reference"]
    assert np.abs(a.state.q - b.state.q).max() < 1e-9 and np.abs(r.state.q - b.state.q).max() < 1e-9
    wa, wb = a.energy_balance()["work_walls"], b.energy_balance()["work_walls"]
    assert wb > 0 and abs(wa - wb) <= 1e-9 * abs(wa)          # the walls pushed the grains: positive work
    b.engine = "compiled"
    r.state.q[...] = b.state.q                                # the same state and memory for both
    r.state.v[...] = b.state.v
    r.load_contact_memory(b.contact_memory())
    Fb, Fr = b.forces(), r.forces()
    scale = np.abs(Fr).max(axis=1, keepdims=True)
    assert np.all(np.abs(Fb - Fr) <= 1e-12 * scale + 1e-300)


# ------------------------------------------------------------------ rolling resistance and material tables
def pile(engine, law, grain="mixed", seed=0, integrator=None, settle=3000):
    """A landed, contact-rich pile: ``box(...)`` run ``settle`` steps on the compiled engine (fast),
    saved and loaded from a checkpoint, then set to ``engine`` and ``integrator`` (velocity Verlet if None):
    the same start state and contact memory for every engine, with contacts everywhere and grains still
    turning (rolling resistance has work to do)."""
    import tempfile
    sim = box("compiled", law, grain, seed=seed)
    sim.run(steps=settle)
    with tempfile.TemporaryDirectory() as tmp:
        path = save_checkpoint(sim, f"{tmp}/settled.npz")
        sim = load_checkpoint(path)
    sim.engine = engine
    if integrator is not None:
        sim.integrator = integrator
    return sim


def rolling(inner="linear", coefficient=0.3, viscosity=0.05):
    return RollingResistance(LAWS[inner](), coefficient=coefficient, viscosity=viscosity)


def table():
    """Every kind of slot: rolling around the linear law, Hertz with its two memory values, the paper's law."""
    return MaterialTable({(0, 0): rolling("linear"), (0, 1): LAWS["hertz"](), (1, 1): LAWS["paper"]()})


NEW_LAWS = {
    "rolling-paper": lambda: rolling("paper"),
    "rolling-linear": lambda: rolling("linear"),
    "rolling-hertz": lambda: rolling("hertz"),
    "rolling-rolling": lambda: RollingResistance(rolling("linear", 0.9, 1.0), coefficient=0.3, viscosity=0.05),
    "table": table,
    "table-default": lambda: MaterialTable({(0, 1): rolling("hertz")}, default=MaterialTable({(1, 1): LAWS["paper"]()},
                                                                                               default=LAWS["linear"]())),
}


def _inner(law):
    """The scene's law without rolling resistance (what the forces would be without the couple)."""
    if isinstance(law, RollingResistance):
        return _inner(law.law)
    if isinstance(law, MaterialTable):
        return MaterialTable({k: _inner(v) for k, v in law.laws.items()},
                             default=None if law.default is None else _inner(law.default))
    return law


@pytest.mark.parametrize("law", sorted(NEW_LAWS))
@pytest.mark.parametrize("grain", ["disk", "dimer", "mixed"])
def test_new_laws_forces_match_the_reference(law, grain):
    """After 200 compiled steps: the kernel's forces and torques equal the reference engine's to rtol 1e-12
    (plus the rounding allowance of check_engine), and the rolling couples are far above that tolerance."""
    sim = pile("compiled", NEW_LAWS[law](), grain, seed=1)
    sim.run(steps=200)
    assert sim.engine_report()["engine"] == "compiled"
    step = ReferenceEngine().evaluate(sim)
    kinds = {kind: len(c) for kind, c, _ in step.sets}
    assert kinds["site"] > 5 and kinds["floor"] >= 3 and kinds["left"] + kinds["right"] > 0, kinds
    x, y = site_positions(sim.state, sim.state.q)
    floor = position_rounding(sim.law, step.sets, x, y, sim.dt)["force"]
    length = float(np.mean(sim.state.site_radius))
    F = sim.forces()
    rec = compare_forces(F, step.forces, rtol=1e-12, length=length, floor=floor, scene=f"{law}/{grain}")
    assert rec["force_error"] <= 1e-11 and rec["torque_error"] <= 1e-11
    if "rolling" in law or "default" in law or grain == "mixed":   # (table with disks only: no rolling pair)
        tau = np.concatenate([f.torque for _, _, f in step.sets if f.torque is not None and len(f.torque)])
        assert np.abs(tau).max() > 1e-6 * np.abs(step.forces[:2]).max() * length   # the couples act ...
        plain = sim.law
        sim.law = _inner(plain)                                    # ... and the kernel includes them
        sim._invalidate()
        without = sim.forces()
        sim.law = plain
        assert np.abs(without[2] - F[2]).max() > 1e3 * (1e-12 * np.abs(F[2]).max() + floor * length)


@pytest.mark.parametrize("law", ["rolling-hertz", "table", "table-default"])
def test_new_laws_one_step_and_memory_equal_numpy(law):
    """From the same state and memory, one step of each engine gives the same state and the same new contact
    memory (Hertz's two values, the linear spring) to rounding."""
    a = pile("numpy", NEW_LAWS[law](), "mixed", seed=3)
    a.run(steps=300)
    b = pile("numpy", NEW_LAWS[law](), "mixed", seed=3)
    b.run(steps=300)
    b.engine = "compiled"
    a.run(steps=1)
    b.run(steps=1)
    assert b.engine_report()["engine"] == "compiled"
    assert np.abs(a.state.v - b.state.v).max() <= 1e-11 * np.abs(a.state.v).max()
    ma, mb = a.contact_memory(), b.contact_memory()
    rows = 0
    for kind in ma:
        (ka, ha), (kb, hb) = ma[kind], mb[kind]
        live_a, live_b = np.any(ha != 0, axis=0), np.any(hb != 0, axis=0)
        assert np.array_equal(ka[live_a], kb[live_b]), kind          # the same contacts remember something
        scale = np.abs(ha).max() if ha.size else 0.0
        assert np.abs(ha[:, live_a] - hb[:, live_b]).max(initial=0.0) <= 1e-11 * scale + 1e-300, kind
        rows += int(live_a.sum())
    assert rows > 10


def test_rolling_ledger_balances_and_matches_numpy():
    """The ledger books the rolling couples' work (dissipated_rolling > 0) and balances, as on numpy."""
    out = {}
    for engine in ("numpy", "compiled"):
        sim = pile(engine, table(), "mixed", seed=4)
        sim.run(steps=800)
        assert sim.engine_report()["engine"] == engine
        out[engine] = sim.energy_balance()
    a, b = out["numpy"], out["compiled"]
    assert b["dissipated_rolling"] > 1e-3 * b["dissipated_normal"] > 0
    assert b["relative_error"] < 1e-2
    for key in ("dissipated_rolling", "dissipated_normal", "dissipated_friction", "work_gravity", "work_walls"):
        assert abs(a[key] - b[key]) <= 1e-8 * max(abs(a[key]), 1e-12), key


# ------------------------------------------------------------------ integrators
INTEGRATORS = {"symplectic-euler": SymplecticEuler, "explicit-euler": ExplicitEuler, "gear3": Gear3,
               "gear4": Gear4, "gear5": Gear5, "gear-order4": lambda: GearPredictorCorrector(order=4)}


@pytest.mark.filterwarnings("ignore:Simulation. explicit-euler is unstable")    # (it is: we compare engines)
@pytest.mark.parametrize("integrator", sorted(INTEGRATORS))
@pytest.mark.parametrize("law,grain", [("paper", "disk"), ("linear", "dimer"), ("hertz", "dimer"),
                                       ("table", "mixed")])
def test_integrators_trajectory_matches_numpy(integrator, law, grain):
    """300 steps of a landing pile with each integrator: the compiled run follows numpy's.

    Tolerance 1e-12 in positions and 1e-10 of the largest speed in velocities: the kernels compute the
    same arithmetic except the contact loop's rounding (fused multiply-adds, the order of the sums per
    body), about 1e-16 relative per evaluation, which the contacts amplify over 300 steps (measured:
    at most 5e-16 in q and 2e-14 in v). A wrong coefficient, a missing factor of dt or a velocity taken
    at the wrong point of the step moves the state by 1e-6 or more in one step.
    """
    make = (lambda: NEW_LAWS[law]()) if law in NEW_LAWS else LAWS[law]
    a, b = (pile(e, make(), grain, seed=2, integrator=INTEGRATORS[integrator]()) for e in ("numpy", "compiled"))
    a.run(steps=150)
    b.run(steps=150)
    b.run(steps=150)                     # (two runs: the history is handed over between them)
    a.run(steps=150)
    assert b.engine_report()["engine"] == "compiled" and a.engine_report()["engine"] == "numpy"
    assert a.state.step == b.state.step and a.state.t == b.state.t
    sets = {cs.kind: len(cs.contacts) for cs in b.contacts()}
    assert sets.get("site", 0) > 0 and sets.get("floor", 0) > 0
    assert np.abs(a.state.q - b.state.q).max() <= 1e-12
    assert np.abs(a.state.v - b.state.v).max() <= 1e-10 * np.abs(a.state.v).max()
    assert a.n_evaluations == b.n_evaluations      # Gear's start costs one evaluation more, in both
    if integrator.startswith("gear"):
        ra, rb = a.integrator.scaled_derivatives, b.integrator.scaled_derivatives
        assert ra.shape == rb.shape == (a.integrator.order + 1, 3, a.state.n_bodies)
        assert np.abs(ra - rb).max() <= 1e-10 * np.abs(ra).max(axis=(1, 2), keepdims=True).max()


@pytest.mark.parametrize("order", [3, 5])
def test_gear_checkpoints_cross_engines(tmp_path, order):
    """Gear's history travels in the checkpoint: compiled -> compiled is bit-identical, numpy -> compiled and
    compiled -> numpy continue the uninterrupted run to rounding; a time step change rescales it as numpy does."""
    def make(engine):
        return pile(engine, table(), "mixed", seed=5, integrator=GearPredictorCorrector(order=order))
    ref = {e: make(e) for e in ("numpy", "compiled")}
    for sim in ref.values():
        sim.run(steps=400)
    for writer, reader in (("compiled", "compiled"), ("numpy", "compiled"), ("compiled", "numpy")):
        half = make(writer)
        half.run(steps=200)
        path = tmp_path / f"{writer}-{reader}.npz"
        save_checkpoint(half, path)
        again = load_checkpoint(path)
        assert again.integrator.cached_history(again, again.dt) is not None    # the history came along
        again.engine = reader
        again.run(steps=200)
        assert again.engine_report()["engine"] == reader
        target = ref[writer if writer == reader else reader]
        if writer == reader:
            assert np.array_equal(again.state.q, target.state.q) and np.array_equal(again.state.v, target.state.v)
        else:
            assert np.abs(again.state.q - target.state.q).max() <= 1e-12
            assert np.abs(again.state.v - target.state.v).max() <= 1e-10 * np.abs(target.state.v).max()
        assert again.n_evaluations == target.n_evaluations     # no restart of the history on resuming
    for sim in ref.values():                                   # a new time step: the history is rescaled
        sim.dt = 0.7 * sim.dt
        sim.run(steps=100)
    a, b = ref["numpy"], ref["compiled"]
    assert a.n_evaluations == b.n_evaluations
    assert np.abs(a.state.q - b.state.q).max() <= 1e-12
    assert np.abs(a.state.v - b.state.v).max() <= 1e-10 * np.abs(a.state.v).max()


@pytest.mark.parametrize("integrator", ["symplectic-euler", "gear5"])
def test_integrators_dissipate_energy_on_compiled(integrator):
    """Gravity off, walls still, damped contacts: the total energy of a squeezed pile only goes down, as on numpy."""
    energies = {}
    for engine in ("numpy", "compiled"):
        sim = pile(engine, table(), "mixed", seed=6, integrator=INTEGRATORS[integrator]())
        sim.run(steps=300)                    # (landed: contacts everywhere)
        sim.set_gravity((0.0, 0.0))
        e = [sim.energies()["total"]]
        for _ in range(30):
            sim.run(steps=10)
            e.append(sim.energies()["total"])
        energies[engine] = np.array(e)
        assert sim.engine_report()["engine"] == engine
    e = energies["compiled"]
    assert np.all(np.diff(e) <= 1e-3 * e[0]) and e[-1] < 0.99 * e[0]
    assert np.abs(e - energies["numpy"]).max() <= 1e-9 * e[0]


def _memory_equal(a, b):
    return sorted(a) == sorted(b) and all(np.array_equal(a[k][0], b[k][0]) and np.array_equal(a[k][1], b[k][1])
                                          for k in a)


def test_memory_read_between_runs_changes_nothing_and_matches_a_numpy_hand_over():
    """The compiled engine hands its memory over lazily (Simulation.defer_contact_memory): reading it
    between two runs must not change the trajectory, and what is read must be the memory a fresh engine
    resumes from bit for bit (the numpy engine's run from the same checkpoint agrees to rounding)."""
    law = LAWS["linear"]
    quiet, looked = box("compiled", law(), "dimer", seed=3), box("compiled", law(), "dimer", seed=3)
    for sim in (quiet, looked):
        sim.run(steps=250)
    memory = looked.contact_memory()                 # the deferred memory is built here
    assert memory["site"][0].size > 0 and np.abs(memory["site"][1]).max() > 0      # (tangential springs loaded)
    assert _memory_equal(memory, looked.contact_memory())
    for sim in (quiet, looked):
        sim.run(steps=250)
    assert np.array_equal(quiet.state.q, looked.state.q) and np.array_equal(quiet.state.v, looked.state.v)
    assert _memory_equal(quiet.contact_memory(), looked.contact_memory())


def test_loading_memory_between_runs_is_taken_by_the_compiled_engine():
    """``load_contact_memory`` between two compiled runs replaces the engine's own copy (memory_version):
    zeroing the memory of a settling box must give the trajectory of a box resumed from a state with
    zero memory, not that of the untouched box."""
    law = LAWS["linear"]
    sims = [box("compiled", law(), "disk", seed=4) for _ in range(3)]
    for sim in sims:
        sim.run(steps=300)
    untouched, zeroed, resumed = sims
    zero = {name: (keys, np.zeros_like(hist)) for name, (keys, hist) in zeroed.contact_memory().items()}
    version = zeroed.memory_version
    zeroed.load_contact_memory(zero)
    assert zeroed.memory_version == version + 1
    d = resumed.state_dict()
    d["contact_memory"] = zero
    fresh = box("compiled", law(), "disk", seed=4)
    fresh.load_state_dict(d)
    for sim in (untouched, zeroed, fresh):
        sim.run(steps=200)
    assert np.array_equal(zeroed.state.q, fresh.state.q) and np.array_equal(zeroed.state.v, fresh.state.v)
    assert not np.array_equal(zeroed.state.v, untouched.state.v)


def test_a_deep_copy_keeps_its_own_deferred_memory():
    """copy.deepcopy of a simulation after a compiled run, the original run on: the copy's memory is
    still that of the step it was copied at (its deferred hand-over reads the copy's engine, not the
    original's), and the copy runs on as a twin made at that step would."""
    import copy
    law = LAWS["linear"]
    sim, twin = box("compiled", law(), "disk", seed=2), box("compiled", law(), "disk", seed=2)
    sim.run(steps=300)
    twin.run(steps=300)
    clone = copy.deepcopy(sim)
    sim.run(steps=300)
    assert _memory_equal(clone.contact_memory(), twin.contact_memory())
    assert not _memory_equal(sim.contact_memory(), twin.contact_memory())
    clone.run(steps=300)
    twin.run(steps=300)
    assert np.array_equal(clone.state.q, twin.state.q) and _memory_equal(clone.contact_memory(), twin.contact_memory())


def test_grains_added_between_compiled_runs_keep_the_memory_as_numpy_does():
    """A scene change after a compiled run (grains poured in: more sites, so other pair keys) takes in
    the memory the compiled engine deferred, keyed for the scene it was made in: the next runs and the
    memory then agree with the numpy engine's to rounding, key for key."""
    law = LAWS["linear"]
    sims = {e: box(e, law(), "dimer", n=30, seed=8) for e in ("numpy", "compiled")}
    for sim in sims.values():
        sim.run(steps=300)
        sim.add_grains(Disk(1.0), [[-2.0, 7.0], [0.0, 7.2], [2.0, 7.0]])
        sim.run(steps=300)
    a, b = (sims[e].contact_memory() for e in ("numpy", "compiled"))
    assert sorted(a) == sorted(b) and a["site"][0].size > 0
    for name in a:                            # (pairs without memory may be absent on one side)
        keys = np.intersect1d(a[name][0], b[name][0])
        ha = a[name][1][:, np.searchsorted(a[name][0], keys)]
        hb = b[name][1][:, np.searchsorted(b[name][0], keys)]
        assert np.abs(ha - hb).max(initial=0.0) <= 1e-8
    assert np.abs(sims["numpy"].state.q - sims["compiled"].state.q).max() <= 1e-8


@pytest.mark.parametrize("law", ["linear", "hertz"])
def test_compiled_contacts_are_the_kernels_own_and_match_the_reference_field_by_field(law, monkeypatch):
    """``sim.contacts()`` on the compiled engine is its own record (the numpy engine is never asked), and every
    field of every set agrees with the reference's (same kinds, keys, ids, bodies, masses, radii, materials; the
    geometry, velocities, forces and memory to 1e-12 of their scales: the rounding of a site position moves an
    overlap of 1e-2 by a part in 1e13 or so; a wrong sign, index or convention is off by O(1))."""
    from dataclasses import fields

    from granular.contacts import Contacts
    from granular.engine.numpy import NumpyEngine
    sim = box("compiled", LAWS[law](), "mixed", spin=0.5)
    sim.run(steps=400)
    ref = {kind: (c, f) for kind, c, f in ReferenceEngine().evaluate(sim).sets if len(c)}

    def refuse(self):
        raise AssertionError("the compiled engine's contacts must not come from the numpy engine")
    monkeypatch.setattr(NumpyEngine, "contact_sets", refuse)
    sets = sim.contacts()
    assert [cs.kind for cs in sets] == [kind for kind in ["site"] + [w.name for w in sim.walls] if kind in ref]
    exact = ("i", "j", "body_i", "body_j", "radius_i", "radius_j", "mass_i", "mass_j", "material_i", "material_j")
    for cs in sets:
        c, f = cs.contacts, cs.forces
        rc, rf = ref[cs.kind]
        for name in exact:
            np.testing.assert_array_equal(getattr(c, name), getattr(rc, name), err_msg=f"{cs.kind}: {name}")
        assert np.all(c.i < c.j) if cs.kind == "site" else np.all(c.body_j == -1)
        for name in [fl.name for fl in fields(Contacts) if fl.name not in exact] + ["normal", "tangential", "fhistory"]:
            a, b = ((f.history, rf.history) if name == "fhistory" else
                    (getattr(f, name), getattr(rf, name)) if name in ("normal", "tangential") else
                    (getattr(c, name), getattr(rc, name)))
            scale = max(float(np.abs(b).max()), 1.0 if name in ("nx", "ny") else 1e-300)
            assert np.abs(np.asarray(a) - b).max() <= 1e-12 * scale, (cs.kind, name)
