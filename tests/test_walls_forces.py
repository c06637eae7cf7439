"""Forces on the walls (granular.analysis.wall_forces) against Newton's laws.

A settled pile (measure_scenes.frictional_pile: frictional disks between rough walls of spheres, a
flat floor) holds its weight M g by the floor's normal force and the side walls' friction; what the
walls receive is minus what they exert on the grains.
"""

from __future__ import annotations

import numpy as np
import pytest

from granular import Disk, FlatWall, LinearSpringDashpot, RoughWall, Simulation
from granular.analysis.stress import contact_records
from granular.analysis.wall_forces import (WallForceRecorder, wall_axes, wall_forces, wall_load_profile,
                                           wall_pressure)
from granular.engine.base import numba_available
from granular.errors import GranularError

from measure_scenes import GRAVITY, settled_scene


def engines():
    out = ["numpy", "reference"]
    if numba_available()[0]:
        out.insert(1, "compiled")
    return out


@pytest.mark.parametrize("engine", engines())
def test_the_walls_hold_the_weight_of_a_settled_pile(engine):
    r"""M g = N_floor - T_left - T_right at rest (side walls built bottom to top: T < 0 is friction holding up).

    Newton's third law: the walls receive -sum_b F_b^{walls}, and the grain-grain forces cancel in
    sum_b F_b (sim.forces()), so sum_walls F^wall = -sum_b F_b exactly. At rest F_b = m_b g e_y; the
    tolerance is the residual |sum_b (F_b - m_b g e_y)| (the pile's net unbalanced force).
    """
    sim = settled_scene("frictional", engine)
    f = wall_forces(sim)
    F = sim.forces()
    total = sum(w.force for w in f.values())
    np.testing.assert_allclose(total, -F[:2].sum(axis=1), rtol=1e-11, atol=1e-11 * np.abs(F).sum())
    M = sim.state.mass.sum()
    residual = abs(F[1].sum() - M * GRAVITY)
    fl, left, right = f["floor"], f["left"], f["right"]
    assert fl.normal_axis.tolist() == [0.0, -1.0]
    assert left.tangent_axis.tolist() == pytest.approx([0.0, 1.0]) and right.normal_axis[0] == pytest.approx(1.0)
    assert abs(fl.normal - left.tangential - right.tangential - M * GRAVITY) <= residual + 1e-11 * M * GRAVITY
    assert residual < 1e-4 * M * GRAVITY                            # at rest
    # the side walls' vertical forces are not small (rough walls: friction and the spheres' slanted normals;
    # their sign depends on how the grains wedged), so the balance tests all three walls
    assert abs(left.force[1]) + abs(right.force[1]) > 0.01 * M * GRAVITY
    assert left.normal > 0 and right.normal > 0                     # and are pushed outward
    # the horizontal pushes balance, with the floor's friction (no net horizontal force on a pile at rest)
    assert abs(right.normal - left.normal + fl.tangential) <= abs(F[0].sum()) + 1e-11 * left.normal


def test_wall_force_is_minus_the_force_on_the_grains_contact_by_contact():
    """Per wall, F^wall = -(sum of the forces its contacts exert on the grains), and the torque about a shifted point
    changes by (o - o') x F."""
    sim = settled_scene("frictional", "numpy")
    rec = contact_records(sim)
    f0 = wall_forces(sim, about=(0.0, 0.0))
    f1 = wall_forces(sim, about=(2.0, -1.0))
    for k, w in enumerate(sim.walls):
        m = rec.wall == k
        np.testing.assert_allclose(f0[w.name].force, -rec.force[:, m].sum(axis=1), rtol=1e-13)
        F = f0[w.name].force
        d = np.array([0.0, 0.0]) - np.array([2.0, -1.0])
        assert f1[w.name].torque == pytest.approx(f0[w.name].torque + d[0] * F[1] - d[1] * F[0], rel=1e-10)
        assert f0[w.name].n_contacts == int(m.sum()) > 0


def test_torque_of_a_single_contact():
    r"""A disk of weight 10 at x = 1.5 on a floor: the floor's torque about (0, 0) is x F_y = 1.5 * (-10)."""
    sim = Simulation(law=LinearSpringDashpot(stiffness=1e4, friction=0.0), gravity=(0.0, -GRAVITY),
                     walls=[RoughWall((0.0, 0.0), (4.0, 0.0), diameter=0.5, spacing=0.5, name="floor")])
    sim.add_grains(Disk(1.0, mass=1.0), [[1.5, 0.749]])          # on the sphere at (1.5, 0), r + r_s = 0.75
    f = wall_forces(sim)["floor"]
    assert f.n_contacts == 1
    k_delta = 1e4 * 0.001
    assert f.normal == pytest.approx(k_delta, rel=1e-9)
    assert f.torque == pytest.approx(-1.5 * k_delta, rel=1e-9)


def test_floor_pressure_profile_integrates_to_its_normal_force():
    r"""sum_bins p_k Delta s_k = N_floor (every contact lies over one bin); the mean pressure is N / L."""
    sim = settled_scene("frictional", "numpy")
    L = 6.2
    prof = wall_load_profile(sim, "floor", np.linspace(0.0, L, 13))
    N = wall_forces(sim)["floor"].normal
    assert np.sum(prof.normal * np.diff(prof.edges)) == pytest.approx(N, rel=1e-12)
    assert wall_pressure(sim, "floor", (0.0, L)) == pytest.approx(N / L, rel=1e-12)
    assert np.all(prof.normal >= 0)
    np.testing.assert_allclose(prof.points[1], 0.0)
    # the default bins cover the whole wall too
    d = wall_load_profile(sim, "floor", bins=7)
    assert np.sum(d.normal * np.diff(d.edges)) == pytest.approx(N, rel=1e-12)
    # the side wall's profile: friction (tangential, along +y) is negative where grains hang on it
    side = wall_load_profile(sim, "left", np.linspace(0.0, 10.0, 11))
    assert np.sum(side.tangential * 1.0) == pytest.approx(wall_forces(sim)["left"].tangential, rel=1e-9)


@pytest.mark.parametrize("engine", engines())
def test_recorder_time_series_on_every_engine(engine):
    """A recorded settle: the floor's normal force tends to the weight of the disks (frictionless walls)."""
    sim = Simulation(law=LinearSpringDashpot(stiffness=1e4, damping=60.0, friction=0.0), gravity=(0.0, -GRAVITY),
                     walls=[FlatWall((0.0, 0.0), (3.0, 0.0), name="floor"),
                            FlatWall((0.0, 0.0), (0.0, 5.0), name="left")], engine=engine)
    sim.add_grains(Disk(1.0, mass=1.0), [[0.7, 0.6], [2.0, 0.6]])
    rec = WallForceRecorder().attach(sim, every=100)
    sim.run(until=3.0)
    s = rec.series("floor")
    assert s["t"].shape == (sim.state.step // 100,) and s["force"].shape == (len(s["t"]), 2)
    assert s["normal"][-1] == pytest.approx(2 * GRAVITY, rel=1e-6)
    assert s["normal"][0] == 0.0
    np.testing.assert_allclose(rec.series("left")["normal"], 0.0)
    with pytest.raises(GranularError, match="no wall named"):
        rec.series("roof")


def test_axes_and_bad_input():
    sim = settled_scene("frictional", "numpy")
    o, u, nu = wall_axes(sim, "right")
    assert u.tolist() == pytest.approx([0.0, 1.0]) and nu.tolist() == pytest.approx([1.0, 0.0])
    with pytest.raises(GranularError, match="no wall named 'roof'"):
        wall_load_profile(sim, "roof")
    with pytest.raises(GranularError, match="edges must be"):
        wall_load_profile(sim, "floor", [1.0, 0.0])
    with pytest.raises(GranularError, match="bins must be a positive int"):
        wall_load_profile(sim, "floor", bins=0)
    with pytest.raises(GranularError, match="interval must be"):
        wall_pressure(sim, "floor", (2.0, 1.0))
    with pytest.raises(GranularError, match="about must be a point"):
        wall_forces(sim, about=(1.0,))
