"""The compiled engine against the numpy engine and the reference: forces, trajectories, restarts, fallbacks."""

import os
import subprocess
import sys

import numpy as np
import pytest

from granular import (Dimer, Disk, FlatWall, GallasSokolowski, GranularError, HertzMindlin, LinearSpringDashpot,
                      RollingResistance, Rotation, RoughWall, Simulation)
from granular.checkpoint import load_checkpoint, save_checkpoint
from granular.engine.base import numba_available

pytestmark = pytest.mark.skipif(not numba_available()[0], reason="numba is not available (GRANULAR_NO_NUMBA or "
                                "not installed): the compiled engine cannot run")

LAWS = {
    "paper": lambda: GallasSokolowski(young=1e4, dissipation=10.0, shear_dissipation=10.0, friction=0.2),
    "linear": lambda: LinearSpringDashpot(stiffness=1e4, damping=10.0, friction=0.5),
    "linear-clipped": lambda: LinearSpringDashpot(stiffness=1e4, damping=30.0, friction=0.3, limit_damping=True),
    "hertz": lambda: HertzMindlin(stiffness=1e5, damping=5.0, friction=0.4),
}


def box(engine, law, grain="disk", n=40, seed=0, fixed=False):
    """Grains dropped into a box with a flat floor and rough side walls (one removed), gravity on."""
    walls = [FlatWall((-4.0, 0.0), (4.0, 0.0), name="floor"),
             RoughWall((-4.0, 0.0), (-4.0, 9.0), diameter=0.5, spacing=0.5, name="left"),
             RoughWall((4.0, 0.0), (4.0, 9.0), diameter=0.4, spacing=0.5, name="right"),
             RoughWall((-4.0, 9.0), (4.0, 9.0), diameter=0.5, name="lid")]
    sim = Simulation(law=law, walls=walls, engine=engine, gravity=(0.0, -9.81))
    sim.remove_wall("lid")
    rng = np.random.default_rng(seed)
    cols = 6
    k = np.arange(n)
    pos = np.column_stack([-3.0 + 1.2 * (k % cols), 0.6 + 1.15 * (k // cols)]) + rng.uniform(-0.02, 0.02, (n, 2))
    g = Disk(1.0) if grain == "disk" else Dimer(elongation=0.3, diameter=0.8)
    sim.add_grains(g, pos, angles=rng.uniform(0, np.pi, n), velocities=rng.normal(0, 0.3, (n, 2)))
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
    for cs_a, cs_b in zip(a.contacts(), b.contacts()):             # and the same ones touch in both
        assert cs_a.kind == cs_b.kind and len(cs_a.contacts) == len(cs_b.contacts)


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


def test_auto_falls_back_and_compiled_refuses_with_the_reason():
    rolling = lambda: RollingResistance(HertzMindlin(stiffness=1e5, damping=5.0), 0.1)
    sim = box("auto", rolling(), "disk", n=6)
    sim.run(steps=5)
    r = sim.engine_report()
    assert r["engine"] == "numpy" and "RollingResistance has no compiled kernel" in r["engine_reason"]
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
