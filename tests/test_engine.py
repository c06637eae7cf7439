"""The fast contact engine against slow references that share none of its code.

The engine fuses every candidate row (site-site, rough-wall spheres, flat walls) into one batch
with complex-number geometry, per-row constants and pseudo-bodies for walls. Each test below
rebuilds the same forces a different way:

* site-site forces from :meth:`Contacts.assemble` over *all* overlapping pairs found by brute force;
* wall forces through the generic per-wall path (a wall subclass that overrides ``geometry`` is
  not fused, so it goes through ``Wall.geometry`` and its own ``Contacts.assemble`` batch).
"""

import numpy as np
import pytest

from granular import (Dimer, Disk, FlatWall, GallasSokolowski, HertzMindlin, LinearSpringDashpot, RoughWall,
                      Rotation, Simulation, Translation)
from granular.contacts import Contacts
from granular.contact_laws import RollingResistance


class SlowFlat(FlatWall):
    """A FlatWall that the engine cannot fuse (it overrides geometry), so it takes the generic path."""

    def geometry(self, *args):
        return super().geometry(*args)


class SlowRough(RoughWall):
    def geometry(self, *args):
        return super().geometry(*args)


def scene(slow=False, moving=False, law=None, grain=None, seed=0, n=30):
    rng = np.random.default_rng(seed)
    F, R = (SlowFlat, SlowRough) if slow else (FlatWall, RoughWall)
    rot = Rotation(pivot=(6.0, 0.0), rate=0.3, start=0.0) if moving else None
    walls = [R((-0.5, 0.0), (6.5, 0.0), diameter=0.5, spacing=0.5, name="floor", motion=rot),
             F((0.0, -0.5), (0.0, 20.0), name="left", motion=rot),
             F((6.0, -0.5), (6.0, 20.0), name="right",
               motion=Translation(velocity=(-0.2, 0.0)) if moving else None)]
    sim = Simulation(law=law or LinearSpringDashpot(stiffness=2e4, damping=10.0, friction=0.4),
                     walls=walls, gravity=(0.0, -9.81))
    g = grain or Dimer(elongation=0.5, diameter=1.0, mass=1.0)
    cols = 3
    k = np.arange(n)
    pos = np.column_stack([1.2 + 1.75 * (k % cols) + 0.05 * rng.random(n), 1.0 + 1.6 * (k // cols)])
    sim.add_grains(g, pos, angles=rng.uniform(0, np.pi, n), velocities=rng.normal(0, 0.3, (n, 2)))
    return sim


def copy_state(src, dst):
    dst.state.q[...] = src.state.q
    dst.state.v[...] = src.state.v
    dst.state.t = src.state.t


LAWS = {
    "linear": lambda: LinearSpringDashpot(stiffness=2e4, damping=10.0, friction=0.4),
    "paper": lambda: GallasSokolowski(young=2e4, dissipation=10.0, shear_dissipation=10.0, friction=0.4),
    "hertz": lambda: HertzMindlin(stiffness=1e5, damping=5.0, friction=0.4),
    "rolling": lambda: RollingResistance(LinearSpringDashpot(stiffness=2e4, damping=10.0, friction=0.4), 0.1),
    "frictionless": lambda: LinearSpringDashpot(stiffness=2e4, damping=10.0, friction=0.0),
}


@pytest.mark.parametrize("law", sorted(LAWS))
@pytest.mark.parametrize("moving", [False, True])
def test_fused_walls_equal_the_generic_wall_path(law, moving):
    """Same scene, fused walls vs unfused walls: identical trajectories (history included) to rounding."""
    fast = scene(law=LAWS[law](), moving=moving)
    slow = scene(slow=True, law=LAWS[law](), moving=moving)
    hits = []
    fast.attach(lambda s: hits.append(sum(len(cs.contacts) for cs in s.contacts() if cs.kind != "site")), every=25)
    for sim in (fast, slow):
        sim.dt = 2e-4
        sim.run(steps=2500)
    assert len(slow.numpy_engine.generic_links) == 3 and len(fast.numpy_engine.generic_links) == 0
    assert sum(hits) > 20, hits          # the walls were really in play
    scale = np.abs(fast.state.v).max()
    np.testing.assert_allclose(fast.state.q, slow.state.q, rtol=0, atol=1e-9)
    np.testing.assert_allclose(fast.state.v, slow.state.v, rtol=0, atol=1e-7 * scale)


def reference_site_forces(sim):
    """Site-site contact forces on every body, from all overlapping site pairs found by brute force."""
    st = sim.state
    st.update_sites()
    x, y = st.site_pos
    r = st.site_radius
    i, j = np.triu_indices(st.n_sites, 1)
    keep = (st.site_body[i] != st.site_body[j]) & (np.hypot(x[j] - x[i], y[j] - y[i]) < r[i] + r[j])
    i, j = i[keep], j[keep]
    bi, bj = st.site_body[i], st.site_body[j]
    dx, dy = x[j] - x[i], y[j] - y[i]
    d = np.hypot(dx, dy)
    nx, ny = dx / d, dy / d
    ov = r[i] + r[j] - d
    px, py = x[i] + nx * (r[i] - ov / 2), y[i] + ny * (r[i] - ov / 2)
    q, v = st.q, st.v
    c = Contacts.assemble(i=i, j=j, body_i=bi, body_j=bj, nx=nx, ny=ny, distance=d, overlap=ov, radius_i=r[i],
                          radius_j=r[j], mass_i=st.mass[bi], mass_j=st.mass[bj], px=px, py=py,
                          ci=(q[0][bi], q[1][bi]), cj=(q[0][bj], q[1][bj]), vi=(v[0][bi], v[1][bi]),
                          vj=(v[0][bj], v[1][bj]), omega_i=v[2][bi], omega_j=v[2][bj],
                          material_i=st.site_material[i], material_j=st.site_material[j],
                          history=sim.law.init_history(i.size))
    f = sim.law.evaluate(c, sim.dt)
    Fx = -f.normal * nx - f.tangential * ny
    Fy = -f.normal * ny + f.tangential * nx
    nb = st.n_bodies
    out = np.zeros((3, nb))
    np.add.at(out[0], bi, Fx)
    np.add.at(out[0], bj, -Fx)
    np.add.at(out[1], bi, Fy)
    np.add.at(out[1], bj, -Fy)
    np.add.at(out[2], bi, c.axi * Fy - c.ayi * Fx)
    np.add.at(out[2], bj, -(c.axj * Fy - c.ayj * Fx))
    return out, i.size


@pytest.mark.parametrize("block_rows", [32768, 7])
@pytest.mark.parametrize("grain", ["disk", "dimer", "trimer"])
@pytest.mark.parametrize("law", ["linear", "paper", "hertz", "frictionless"])
def test_site_forces_equal_a_brute_force_reference(grain, law, block_rows):
    """No walls, fresh contacts (no history yet): the engine's forces are the brute-force ones,
    evaluated in one block or in blocks of 7 rows."""
    from granular import Cluster
    g = {"disk": Disk(diameter=1.0, mass=1.0), "dimer": Dimer(elongation=0.7, diameter=1.0, mass=1.0),
         "trimer": Cluster.trimer(diameter=1.0, spacing=0.6, mass=1.0)}[grain]
    sim = Simulation(law=LAWS[law](), gravity=(0.0, 0.0))
    sim.block_rows = block_rows
    rng = np.random.default_rng(3)
    n = 40
    k = np.arange(n)
    pos = np.column_stack([1.25 * (k % 6), 1.25 * (k // 6)]) + rng.uniform(-0.05, 0.05, (n, 2))
    sim.add_grains(g, pos, angles=rng.uniform(0, np.pi, n), velocities=rng.normal(0, 1.0, (n, 2)),
                   omegas=rng.normal(0, 2.0, n))
    sim.overlap_tolerance = 1.0
    sim.state.q[:2] *= 0.79 if grain == "disk" else 0.9       # squeeze: many overlaps
    ref, n_contacts = reference_site_forces(sim)
    assert n_contacts > 20
    st = sim.state
    a = sim.acceleration(st.q, st.v, st.t)
    got = np.vstack([a[0] * st.mass, a[1] * st.mass, a[2] * st.inertia])
    np.testing.assert_allclose(got, ref, rtol=1e-10, atol=1e-9 * np.abs(ref).max())
    assert (len(sim.numpy_engine.rows.blocks) > 5) == (block_rows == 7)


@pytest.mark.parametrize("law", ["linear", "rolling"])
@pytest.mark.parametrize("moving", [False, True])
def test_blocks_change_nothing_but_rounding(law, moving):
    """The same walled scene evaluated in one block and in blocks of 4 rows: the same trajectory
    (contact memory and moving walls included), the same contact sets, the same energy ledger."""
    one = scene(law=LAWS[law](), moving=moving)
    many = scene(law=LAWS[law](), moving=moving)
    one.engine = many.engine = "numpy"          # (blocks are the numpy engine's)
    many.block_rows = 4
    seen = 0
    for sim in (one, many):
        sim.dt = 2e-4
    for chunk in range(12):                    # 1.2 time units: the dimers land and pile up
        for sim in (one, many):
            sim.run(steps=500)
        sa, sb = one.contacts(), many.contacts()
        assert [s.kind for s in sa] == [s.kind for s in sb]
        for a, b in zip(sa, sb):
            np.testing.assert_array_equal(a.contacts.i, b.contacts.i)
            np.testing.assert_array_equal(a.contacts.body_j, b.contacts.body_j)
            np.testing.assert_allclose(b.forces.normal, a.forces.normal, rtol=1e-6, atol=1e-9)
            np.testing.assert_allclose(b.forces.history, a.forces.history, rtol=1e-6, atol=1e-12)
            seen += len(a.contacts)
    assert seen > 50, seen
    assert one.engine_report()["blocks"] == 1 and many.engine_report()["blocks"] > 3
    scale = np.abs(one.state.v).max()
    np.testing.assert_allclose(many.state.q, one.state.q, rtol=0, atol=1e-9)
    np.testing.assert_allclose(many.state.v, one.state.v, rtol=0, atol=1e-7 * scale)
    ea, eb = one.energy_balance(), many.energy_balance()
    assert abs(ea["relative_error"]) < 2e-3
    for key in ("work_gravity", "work_walls", "dissipated_normal", "dissipated_friction", "dissipated_rolling"):
        assert eb[key] == pytest.approx(ea[key], rel=1e-6, abs=1e-9), key


def test_engine_report_names_the_pieces_used():
    """Disks + frictionless law: the cheap path; dimers + friction: the general one; far walls cost nothing."""
    from granular import Cluster
    cheap = scene(law=LAWS["frictionless"](), grain=Disk(diameter=1.0, mass=1.0))
    cheap.add_wall(SlowFlat((100.0, 0.0), (100.0, 5.0), name="far"))
    cheap.dt = 2e-4
    cheap.run(steps=2500)
    r = cheap.engine_report()
    assert r["geometry"] == "disks" and r["site_is_body"] and r["tangential"] is False
    assert r["fused_walls"] == ["floor", "left", "right"] and r["generic_walls"] == ["far"]
    assert "far" in r["walls_out_of_reach"] and "floor" not in r["walls_out_of_reach"]
    full = scene(law=LAWS["linear"]())
    full.run(steps=5)
    r = full.engine_report()
    assert r["geometry"] == "rigid clusters" and r["tangential"] is True and r["candidate_rows"] > 0



@pytest.mark.parametrize("bad", [0, -3, 1.5, True, "many"])
def test_block_rows_must_be_a_positive_int(bad):
    from granular.errors import GranularError
    sim = Simulation()
    with pytest.raises(GranularError, match="block_rows must be a positive int"):
        sim.block_rows = bad
