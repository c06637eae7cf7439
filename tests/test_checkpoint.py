"""Checkpoints: N steps, save, load, N steps equals 2N steps exactly; bad files are refused."""

import json

import numpy as np
import pytest

from granular import (Dimer, FlatWall, GallasSokolowski, GranularError, HertzMindlin, LinearSpringDashpot,
                      RollingResistance, RoughWall, Rotation, Simulation)
from granular.checkpoint import FORMAT_VERSION, load_checkpoint, read_checkpoint, save_checkpoint

LAWS = {
    "linear": lambda: LinearSpringDashpot(stiffness=1e4, damping=5.0, friction=0.5),
    "hertz": lambda: HertzMindlin(stiffness=1e5, damping=5.0, friction=0.5),
    "rolling": lambda: RollingResistance(LinearSpringDashpot(stiffness=1e4, damping=5.0), 0.2, viscosity=0.05),
    "paper": lambda: GallasSokolowski(young=1e4, dissipation=10.0, shear_dissipation=10.0),
}


def scene(law, integrator):
    walls = [RoughWall((0, 0), (12, 0), diameter=0.5, spacing=0.5, name="floor",
                       motion=Rotation(pivot=(12.0, 0.0), rate=-0.05, start=0.05)),
             RoughWall((0, 0.5), (0, 20), diameter=0.5, spacing=0.5, name="left"),
             FlatWall((12, 0), (12, 20), name="right")]
    sim = Simulation(law=law, integrator=integrator, walls=walls, gravity=(0.0, -9.81))
    rng = np.random.default_rng(0)
    k = np.arange(20)
    pos = np.column_stack([1.5 + 2.1 * (k % 5), 1.2 + 1.8 * (k // 5)])
    sim.add_grains(Dimer(elongation=0.5), pos, angles=rng.uniform(0, np.pi, 20), velocities=rng.normal(0, 0.3, (20, 2)))
    return sim


CASES = [("linear", i) for i in ("velocity-verlet", "gear3", "gear4", "gear5", "symplectic-euler")] + \
    [(law, "velocity-verlet") for law in sorted(LAWS) if law != "linear"]


@pytest.mark.parametrize("law, integrator", CASES)
def test_restart_is_bit_identical(law, integrator, tmp_path):
    """Every integrator (with the memory law) and every law (with Verlet) restarts exactly."""
    a, b = scene(LAWS[law](), integrator), scene(LAWS[law](), integrator)
    while sum(len(cs.contacts) for cs in b.contacts()) < 10:   # until contact memory is being carried
        b.run(steps=100)
    b.run(steps=50)
    n = b.state.step
    a.run(steps=2 * n)
    path = save_checkpoint(b, tmp_path / "c.npz", extra={"note": "half way"})
    c = load_checkpoint(path)
    assert c.checkpoint_extra == {"note": "half way"}
    c.run(steps=n)
    for name in ("q", "v"):
        assert np.array_equal(getattr(a.state, name), getattr(c.state, name)), name
    assert a.t == c.t and a.state.step == c.state.step
    # contact memory agrees pair by pair (the candidate lists may have been rebuilt at other steps)
    ma, mc = a.contact_memory(), c.contact_memory()
    assert list(ma) == list(mc) == ["site"] + [w.name for w in a.walls]
    for (ka, ha), (kc, hc) in [(ma[kind], mc[kind]) for kind in ma]:
        common, ia, ic = np.intersect1d(ka, kc, return_indices=True)
        assert np.array_equal(ha[:, ia], hc[:, ic])
        assert not np.any(np.delete(ha, ia, axis=1)) and not np.any(np.delete(hc, ic, axis=1))


def test_removed_wall_stays_removed(tmp_path):
    sim = scene(LAWS["linear"](), "velocity-verlet")
    sim.run(steps=10)
    sim.remove_wall("right")
    c = load_checkpoint(save_checkpoint(sim, tmp_path / "c.npz"))
    assert not c.wall("right").active and c.wall("left").active
    assert isinstance(c.wall("floor").motion, Rotation) and c.wall("floor").motion.rate == -0.05


def test_truncated_and_corrupt_files_are_refused(tmp_path):
    sim = scene(LAWS["linear"](), "velocity-verlet")
    sim.run(steps=5)
    path = save_checkpoint(sim, tmp_path / "c.npz")
    data = path.read_bytes()
    (tmp_path / "trunc.npz").write_bytes(data[: len(data) // 2])
    with pytest.raises(GranularError, match="truncated or corrupt"):
        load_checkpoint(tmp_path / "trunc.npz")
    (tmp_path / "junk.npz").write_bytes(b"not a checkpoint at all")
    with pytest.raises(GranularError, match="truncated or corrupt"):
        load_checkpoint(tmp_path / "junk.npz")
    with pytest.raises(GranularError, match="no such file"):
        load_checkpoint(tmp_path / "missing.npz")


def test_other_format_versions_are_refused(tmp_path):
    sim = scene(LAWS["linear"](), "velocity-verlet")
    sim.run(steps=5)
    path = save_checkpoint(sim, tmp_path / "c.npz")
    header, arrays = read_checkpoint(path)
    header["format_version"] = FORMAT_VERSION + 1
    arrays["header"] = np.frombuffer(json.dumps(header).encode(), dtype=np.uint8)
    np.savez(tmp_path / "future.npz", **arrays)
    with pytest.raises(GranularError, match=f"format {FORMAT_VERSION + 1}.*reads format {FORMAT_VERSION}"):
        load_checkpoint(tmp_path / "future.npz")


def test_save_is_atomic(tmp_path, monkeypatch):
    """A crash while writing leaves the previous checkpoint intact and no temporary file behind."""
    sim = scene(LAWS["linear"](), "velocity-verlet")
    sim.run(steps=5)
    path = save_checkpoint(sim, tmp_path / "c.npz")
    before = path.read_bytes()

    def boom(*args, **kwargs):
        raise OSError("disk full")

    monkeypatch.setattr(np, "savez", boom)
    sim.run(steps=5)
    with pytest.raises(OSError, match="disk full"):
        save_checkpoint(sim, path)
    assert path.read_bytes() == before
    assert [p.name for p in tmp_path.iterdir()] == ["c.npz"]


# ---------------------------------------------------------------------------------------- grain templates
def _templates():
    from granular import Cluster, Disk, RigidChain
    return [Dimer(0.6, mass_model="sum"), Dimer(0.6), Dimer(0.3, 1.0, 0.7, mass=2.0), Disk(1.0, density=2.0),
            RigidChain([1.0, 0.8, 1.0], [0.5, 0.4], mass=3.0, mass_model="sum", material=1), Cluster.trimer(),
            Cluster([[0.0, 0.0], [0.7, 0.2]], [1.0, 0.6], mass_model="sum")]


def test_grain_templates_come_back_as_saved(tmp_path):
    grains = _templates()
    sim = Simulation(walls=[FlatWall((-30, 0), (30, 0))])
    for k, g in enumerate(grains):
        sim.add_grains(g, [[3.0 * k - 10.0, 2.0]])
    save_checkpoint(sim, tmp_path / "c.npz")
    back = load_checkpoint(tmp_path / "c.npz")
    for g, h in zip(grains, back.grains, strict=True):
        assert type(h) is type(g) and repr(h) == repr(g)
        assert h.mass_model == g.mass_model and h.material == g.material
        assert h.mass == g.mass and h.inertia == pytest.approx(g.inertia, rel=1e-12)
    # the state keeps the saved inertia, and the templates now agree with it
    assert back.grains[0].inertia == pytest.approx(float(back.state.inertia[0]), rel=1e-12)


def test_old_files_and_unknown_classes_keep_the_mass_model():
    from granular.checkpoint_file import build_grain
    from granular.errors import GranularWarning
    from granular.grains import Cluster
    g = Dimer(0.6, mass_model="sum")
    saved = {"offsets": g.offsets.tolist(), "radii": g.radii.tolist(), "mass": g.mass, "inertia": g.inertia,
             "material": 0}
    old = build_grain(saved)                  # a file written before templates and mass_model were saved
    assert isinstance(old, Cluster) and old.mass_model == "sum" and old.inertia == pytest.approx(g.inertia)
    with pytest.warns(GranularWarning, match="classes="):
        other = build_grain({**saved, "mass_model": "sum", "template": {"__class__": "MyDimer", "params": {}}})
    assert other.mass_model == "sum" and other.inertia == pytest.approx(g.inertia)
