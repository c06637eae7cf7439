"""The stress tensor (granular.analysis.stress) against physics: statics, two pressed disks, symmetry, a gas.

Every reference value is derived here from Newton's laws or kinetic theory; the scenes are in
measure_scenes.py (disks of diameter 1, mass 1, gravity 10, linear springs k = 1e4).
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from granular import Disk, FlatWall, LinearSpringDashpot, Simulation
from granular.analysis.stress import (StressRecorder, contact_records, grain_stress, pressure, shear_stress, stress,
                                      wall_bounding_area)
from granular.engine.base import numba_available
from granular.errors import GranularError

from measure_scenes import GRAVITY, settle, settled_scene

K = 1e4


def engines():
    out = ["numpy", "reference"]
    if numba_available()[0]:
        out.insert(1, "compiled")
    return out


# ------------------------------------------------------------------------------ (b) two pressed disks
@pytest.mark.parametrize("engine", engines())
@pytest.mark.parametrize("angle", [0.0, 0.7, 2.0])
def test_two_pressed_disks_give_F_l_over_A(engine, angle):
    r"""Two disks at distance l < d along n: F = k (d - l), sigma = F l n n^T / A exactly (compression > 0)."""
    l, d, A = 0.98, 1.0, 3.5
    n = np.array([math.cos(angle), math.sin(angle)])
    sim = Simulation(law=LinearSpringDashpot(stiffness=K, friction=0.0), gravity=(0.0, 0.0), engine=engine)
    sim.add_grains(Disk(d, mass=1.0), [[0.2, -0.1], [0.2 + l * n[0], -0.1 + l * n[1]]])
    s = stress(sim, area=A, kinetic="none")
    F = K * (d - l)
    np.testing.assert_allclose(s.contact, F * l * np.outer(n, n) / A, rtol=1e-12, atol=1e-12)
    assert s.pressure == pytest.approx(F * l / (2 * A), rel=1e-12)     # tr(n n^T) = 1
    assert s.shear == pytest.approx(F * l / (2 * A), rel=1e-12)        # uniaxial: tau = p
    # the per-grain moments add up to the box's: each disk carries F (d/2 - delta/2) = F l / 2
    g = grain_stress(sim, kinetic="none")
    np.testing.assert_allclose(g.moment.sum(axis=0), s.contact * A, rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(g.moment[0, 0, 0] + g.moment[0, 1, 1], F * l / 2, rtol=1e-12)
    np.testing.assert_allclose(g.area, math.pi / 4, rtol=1e-12)


# ------------------------------------------------------------------------------ (a) a static column
@pytest.fixture(scope="module")
def column():
    """N = 8 disks stacked on a floor between frictionless walls 1.2 apart (not touching), settled."""
    N, L = 8, 1.2
    law = LinearSpringDashpot(stiffness=K, damping=60.0, friction=0.0)
    walls = [FlatWall((0.0, 0.0), (L, 0.0), name="floor"), FlatWall((0.0, 0.0), (0.0, 20.0), name="left"),
             FlatWall((L, 0.0), (L, 20.0), name="right")]
    sim = Simulation(law=law, walls=walls, gravity=(0.0, -GRAVITY))
    sim.add_grains(Disk(1.0, mass=1.0), [[L / 2, 0.5 + 1.0 * k] for k in range(N)])
    settle(sim)
    return sim, N, L


@pytest.mark.parametrize("engine", engines())
def test_base_of_a_static_column_carries_the_weight(column, engine):
    r"""The bottom disk's region [0, 1]: sigma_yy = (1/h) int_0^h W(y) dy / L, W(y) the weight above height y.

    In a column of N disks on a floor (equilibrium), the floor pushes with N m g and the second disk
    with (N - 1) m g. Each force is carried along the bottom disk's branch from its centre to the contact
    point, of length r - delta/2 with delta = f / k: the Love-Weber sum over the bodies in the region
    0 <= y < h = 1 (the bottom disk) is

        sigma_yy L h = N m g (r - delta_f / 2) + (N - 1) m g (r - delta_12 / 2),

    the average of the weight above y over the floor width: N m g / L below the centre, (N - 1) m g / L
    above it, the grain's own weight acting at its centre. Its base value is the total weight over the
    width, W / L = N m g / L. Tolerance: each contact force differs from its static value by at most the sum of the residual
    forces |F_b - m g| of the bodies above it, so twice their sum times r / (L h).
    """
    base, N, L = column
    sim = Simulation(law=base.law, walls=base.walls, gravity=(0.0, -GRAVITY), engine=engine)
    sim.add_grains(Disk(1.0, mass=1.0), base.state.q[:2].T)
    sim.load_state_dict(base.state_dict())
    r, h, mg = 0.5, 1.0, GRAVITY
    df, d12 = N * mg / K, (N - 1) * mg / K
    expected = (N * mg * (r - df / 2) + (N - 1) * mg * (r - d12 / 2)) / (L * h)
    residual = 2 * np.abs(sim.forces()[1] - mg).sum() * r / (L * h)
    s = stress(sim, region=(0.0, L, 0.0, h), kinetic="none")
    assert s.n_bodies == 1 and s.area == pytest.approx(L * h)
    assert abs(s.contact[1, 1] - expected) <= residual + 1e-12 * expected, (s.contact, expected, residual)
    assert residual < 1e-4 * expected                                          # it is at rest
    assert abs(s.contact[0, 0]) <= 1e-12 * expected                            # no horizontal force
    # the base value: the region's stress tends to W / L as h -> 0 (here the bottom half-branch alone)
    assert N * mg * (r - df / 2) / (L * r) == pytest.approx(N * mg / L, rel=df)


@pytest.mark.parametrize("engine", engines())
def test_box_stress_is_the_weight_profile_averaged_over_the_box(engine):
    r"""Frictionless walls, a random packing at rest: A sigma_yy = g sum_b m_b y_b - sum_floor F_y p_y.

    Each body is in equilibrium, sum_c F^{c,b} = m_b g e_y (the contacts hold its weight). Summing
    -F_y a_y = -F_y (p_y - y_b) over all records: the grain-grain pairs give -F_y p_y + F_y p_y = 0,
    the side walls (frictionless) F_y = 0, the floor's contacts -F_y p_y, and the -(-F_y y_b) terms
    g sum m_b y_b. So the box-averaged sigma_yy is W y_cm / A: the vertical stress W(y) / L averaged
    over the box height (floor contact points are at height delta / 2). The identity holds for the
    forces as they are (sum_b y_b F_b^y replaces g sum m y), so the tolerance is the residual
    sum_b y_b |F_b^y - m_b g| at rest.
    """
    sim = settled_scene("frictionless", engine)
    st = sim.state
    F = sim.forces()
    rec = contact_records(sim)
    floor = rec.wall == [w.name for w in sim.walls].index("floor")
    floor_term = np.sum(rec.force[1, floor] * rec.point[1, floor])
    s = stress(sim, kinetic="none")
    assert s.area == pytest.approx(7.0 * 30.0) == wall_bounding_area(sim)
    lhs = s.contact[1, 1] * s.area
    exact = np.sum(st.q[1] * F[1]) - floor_term                           # an identity of the bookkeeping
    assert lhs == pytest.approx(exact, rel=1e-11)
    physics = GRAVITY * np.sum(st.mass * st.q[1]) - floor_term
    residual = np.sum(st.q[1] * np.abs(F[1] - st.mass * GRAVITY))
    assert abs(lhs - physics) <= residual
    assert residual < 1e-3 * physics                                       # and the pile is at rest


# ------------------------------------------------------------------------------ (c) symmetry
@pytest.mark.parametrize("engine", engines())
def test_static_contact_stress_is_symmetric_within_the_residual_torques(engine):
    r"""sigma_xy - sigma_yx = (1/A) sum_b tau_b (the contact forces' torques); at rest each tau_b -> 0.

    -F_x a_y + F_y a_x = a x F summed over a body's contacts is its contact torque tau_b (no rolling
    resistance here), so the asymmetry is exactly (1/A) sum_b tau_b, bounded by (1/A) sum_b |tau_b|.
    """
    sim = settled_scene("frictional", engine)
    s = stress(sim, kinetic="none")
    tau = sim.forces()[2]
    assert s.asymmetry == pytest.approx(tau.sum() / s.area, abs=1e-12 * abs(s.pressure))
    bound = np.abs(tau).sum() / s.area
    assert abs(s.asymmetry) <= bound + 1e-12 * abs(s.pressure)
    assert bound < 1e-3 * s.pressure                                       # small: the pile is at rest
    assert abs(s.contact[0, 1]) > 10 * bound                               # while the shear part is not
    # per grain: each grain's moment is symmetric to within its own torque
    g = grain_stress(sim, kinetic="none")
    np.testing.assert_allclose(g.moment[:, 0, 1] - g.moment[:, 1, 0], tau, atol=1e-12 * np.abs(g.moment).max())


def test_the_engines_agree_on_the_stress():
    ref = stress(settled_scene("frictional", "reference"))
    for engine in engines():
        s = stress(settled_scene("frictional", engine))
        np.testing.assert_allclose(s.contact, ref.contact, rtol=1e-10, atol=1e-12 * abs(ref.pressure))


# ------------------------------------------------------------------------------ (d) an ideal gas
def test_kinetic_stress_of_an_ideal_gas_is_n_kT():
    r"""N disks far apart (no contacts) with Maxwell velocities at temperature kT: p = n kT (2D, per axis).

    Equipartition gives m <v_x^2> = m <v_y^2> = kT, so sigma^k_xx = (1/A) sum m v_x^2 = n m <v_x^2>
    and p = tr/2 = n m <v^2> / 2 = n kT. The sample estimate m <v^2>/2 of kT is a chi-squared with 2N
    degrees of freedom over 2N: relative standard deviation 1 / sqrt(N); the tolerance is 4 of them.
    """
    N, m, kT, spacing = 900, 2.0, 3.0, 3.0
    rng = np.random.default_rng(11)
    side = int(math.sqrt(N))
    g = np.arange(side) * spacing
    pos = np.column_stack([np.repeat(g, side), np.tile(g, side)])
    vel = rng.normal(0.0, math.sqrt(kT / m), (N, 2)) + [0.3, -0.2]           # a drift the fluctuation removes
    sim = Simulation(law=LinearSpringDashpot(), gravity=(0.0, 0.0))
    sim.add_grains(Disk(1.0, mass=m), pos, velocities=vel)
    A = (side * spacing) ** 2
    n = N / A
    raw = stress(sim, area=A, kinetic="raw")
    np.testing.assert_allclose(raw.contact, 0.0)
    np.testing.assert_allclose(raw.kinetic, n * m * (vel.T @ vel) / N, rtol=1e-12)
    fl = stress(sim, area=A)
    dv = vel - vel.mean(axis=0)
    np.testing.assert_allclose(fl.kinetic, n * m * (dv.T @ dv) / N, rtol=1e-12)
    assert fl.kinetic_pressure == pytest.approx(n * m * np.mean(np.sum(dv ** 2, axis=1)) / 2, rel=1e-12)
    assert abs(fl.pressure / (n * kT) - 1) < 4 / math.sqrt(N)
    assert stress(sim, area=A, kinetic="none").pressure == 0.0


# ------------------------------------------------------------------------------ observer and input
@pytest.mark.parametrize("engine", engines())
def test_recorder_follows_a_settling_disk_to_its_weight(engine):
    r"""A disk dropped on a floor: the recorded sigma_yy A tends to m g (r - delta / 2), delta = m g / k."""
    sim = Simulation(law=LinearSpringDashpot(stiffness=K, damping=60.0, friction=0.0), gravity=(0.0, -GRAVITY),
                     walls=[FlatWall((-2.0, 0.0), (2.0, 0.0), name="floor")], engine=engine)
    sim.add_grains(Disk(1.0, mass=1.0), [[0.0, 0.7]])
    rec = StressRecorder(area=4.0).attach(sim, every=50)
    sim.run(until=2.0)
    assert len(rec.records) == sim.state.step // 50
    assert np.all(np.diff(rec.times) > 0)
    expected = GRAVITY * (0.5 - GRAVITY / K / 2) / 4.0
    assert rec.contact[-1, 1, 1] == pytest.approx(expected, rel=1e-6)
    assert rec.contact[0, 1, 1] == 0.0                           # falling, no contact yet
    assert rec.kinetic_stress[0, 1, 1] == 0.0                    # one body: no fluctuation about its own mean
    rec.detach(sim)
    sim.run(steps=100)
    assert len(rec.records) == len(rec.pressure)


def test_invariants_of_tensors():
    s = np.array([[[3.0, 1.0], [1.0, 1.0]], [[2.0, 0.0], [0.0, 2.0]]])
    np.testing.assert_allclose(pressure(s), [2.0, 2.0])
    ev = np.linalg.eigvalsh(s)                                   # tau = (sigma_1 - sigma_2) / 2
    np.testing.assert_allclose(shear_stress(s), (ev[:, 1] - ev[:, 0]) / 2)
    with pytest.raises(GranularError, match=r"shape \(\.\.\., 2, 2\)"):
        pressure([1.0, 2.0])


def test_bad_input_names_the_parameter():
    sim = Simulation(law=LinearSpringDashpot(), gravity=(0.0, 0.0))
    sim.add_grains(Disk(1.0), [[0.0, 0.0]])
    with pytest.raises(GranularError, match="area=None needs active walls"):
        stress(sim)
    with pytest.raises(GranularError, match="area must be a positive"):
        stress(sim, area=-1.0)
    with pytest.raises(GranularError, match="kinetic must be one of"):
        stress(sim, area=1.0, kinetic="thermal")
    with pytest.raises(GranularError, match="region must be"):
        stress(sim, region=(1.0, 0.0, 0.0, 1.0))
    with pytest.raises(GranularError, match="area must be one positive area or 1"):
        grain_stress(sim, area=[1.0, 2.0])
    with pytest.raises(GranularError, match="kinetic must be one of"):
        StressRecorder(kinetic="x")


@pytest.mark.parametrize("engine", engines())
def test_dimers_branch_from_their_centres_of_mass(engine):
    r"""For grains of several disks the branch of a contact is l = X_j - X_i between the bodies' centres of mass.

    A contact between site s of body i and site t of body j, force f on j at the point p: the records
    -F_i a_i - F_j a_j = f (p - X_i) - f (p - X_j) = f (X_j - X_i), whatever the point; so the box's
    contact stress is the sum of f (X) l over the touching pairs, divided by A.
    """
    from granular import Dimer

    sim = Simulation(law=LinearSpringDashpot(stiffness=K, friction=0.5), gravity=(0.0, 0.0), engine=engine)
    sim.add_grains(Dimer(elongation=0.6, diameter=1.0), [[0.0, 0.0], [0.9, 1.2]], angles=[0.3, 1.4],
                   velocities=[[0.0, 0.0], [-0.2, 0.1]], omegas=[0.0, 0.5])
    sim.run(steps=5)                                      # a tangential spring and a velocity in the contact
    cs = [c for c in sim.contacts() if c.kind == "site"][0]
    c, f = cs.contacts, cs.forces
    assert len(c) >= 1
    fx = -(-f.normal * c.nx - f.tangential * c.ny)        # force on j
    fy = -(-f.normal * c.ny + f.tangential * c.nx)
    X = sim.state.q[:2]
    lx, ly = X[0, c.body_j] - X[0, c.body_i], X[1, c.body_j] - X[1, c.body_i]
    expected = np.array([[np.sum(fx * lx), np.sum(fx * ly)], [np.sum(fy * lx), np.sum(fy * ly)]]) / 2.0
    s = stress(sim, area=2.0, kinetic="none")
    np.testing.assert_allclose(s.contact, expected, rtol=1e-12, atol=1e-14 * np.abs(expected).max())
    assert abs(expected[0, 1] - expected[1, 0]) > 0                          # the pair is not in equilibrium
