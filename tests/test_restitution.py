"""Restitution coefficients: every built-in law's ``restitution()`` and ``from_restitution()`` against
simulated two-body collisions (two disks, or a disk on a flat wall), and the clipped closed form of the
linear law against a direct integration of its equation of motion.

A collision is resolved with about 300 steps per contact time / pi on the numpy engine (a fraction of a second
each), so the simulated *e* carries an integration error of order 1e-4; the run lasts 1.4 contact times.
"""

from __future__ import annotations

import math

import pytest

from granular import Disk, FlatWall, GallasSokolowski, HertzMindlin, LinearSpringDashpot, Simulation
from granular.contact_laws import RollingResistance
from granular.errors import GranularError


def collide(law, *, contact_time, v=1.0, m1=1.0, m2=1.0, d1=1.0, d2=1.0, steps_per_contact=300):
    """Two disks meet head-on at relative speed ``v`` (``m2=None``: one disk falls on a flat wall at ``v``);
    return the measured restitution (separation over approach speed)."""
    # contact_time: the collision's time scale, 1/omega (t_c / pi for the linear laws)
    dt = contact_time / steps_per_contact
    if m2 is None:
        sim = Simulation(law=law, gravity=(0.0, 0.0), walls=[FlatWall((-10.0, 0.0), (10.0, 0.0))],
                         engine="numpy", dt=dt)
        sim.add_grains(Disk(diameter=d1, mass=m1), positions=[[0.0, 0.5 * d1 + 20 * v * dt]],
                       velocities=[[0.0, -v]])
        sim.run(until=45 * dt + 1.4 * math.pi * contact_time)
        return float(sim.state.v[1, 0]) / v
    u1, u2 = v * m2 / (m1 + m2), -v * m1 / (m1 + m2)              # zero total momentum
    sim = Simulation(law=law, gravity=(0.0, 0.0), engine="numpy", dt=dt)
    sim.add_grains(Disk(diameter=d1, mass=m1), positions=[[0.0, 0.0]], velocities=[[u1, 0.0]])
    sim.add_grains(Disk(diameter=d2, mass=m2), positions=[[0.5 * (d1 + d2) + 20 * v * dt, 0.0]],
                   velocities=[[u2, 0.0]])
    sim.run(until=45 * dt + 1.4 * math.pi * contact_time)
    return float(sim.state.v[0, 1] - sim.state.v[0, 0]) / v


# ---------------------------------------------------------------------------------------- linear
@pytest.mark.parametrize("clipped", [False, True])
@pytest.mark.parametrize("zeta", [0.1, 0.3])
def test_linear_restitution_matches_a_simulated_collision(zeta, clipped):
    k, m_eff = 1e4, 0.5
    law = LinearSpringDashpot(stiffness=k, damping=2.0 * zeta * math.sqrt(k / m_eff), friction=0.0,
                              limit_damping=clipped)
    e_sim = collide(law, contact_time=law.contact_time(1.0, 1.0) / math.pi)
    assert e_sim == pytest.approx(law.restitution(1.0, 1.0), abs=2e-3)
    if clipped:                           # the unclipped formula is off by 2 % and 21 %: the bug it replaces
        unclipped = LinearSpringDashpot(stiffness=k, damping=law.damping, friction=0.0).restitution(1.0, 1.0)
        assert abs(e_sim - unclipped) > 0.01


def test_clipped_closed_form_is_the_solution_of_the_clipped_equation():
    """Schwager & Poeschel's e for the force max(0, k delta + gamma m* delta'), at damping ratios from 0.05
    to 3 (under-, critically and overdamped), against scipy's integration of that equation."""
    from scipy.integrate import solve_ivp

    k, m = 1.0, 1.0
    for zeta in (0.05, 0.3, 0.7071, 1.0, 1.5, 3.0):
        law = LinearSpringDashpot(stiffness=k, damping=2.0 * zeta, limit_damping=True)

        def rhs(_t, y, g=law.damping):
            return [y[1], -max(0.0, k * y[0] + g * m * y[1]) / m]

        def out(_t, y):
            return y[0]

        out.terminal, out.direction = True, -1
        sol = solve_ivp(rhs, (0.0, 1e3), [1e-300, 1.0], events=out, rtol=1e-11, atol=1e-13, max_step=0.01)
        assert -sol.y_events[0][0][1] == pytest.approx(law.restitution(m), rel=1e-7), zeta


@pytest.mark.parametrize("clipped", [False, True])
@pytest.mark.parametrize("e, mass2", [(0.9, 1.0), (0.5, 3.0), (0.7, None)])
def test_linear_from_restitution_gives_that_restitution(e, mass2, clipped):
    law = LinearSpringDashpot.from_restitution(e, stiffness=1e4, mass=1.0, mass2=mass2, friction=0.0,
                                               limit_damping=clipped)
    assert law.restitution(1.0, mass2) == pytest.approx(e, abs=1e-12)
    m_eff = 1.0 if mass2 is None else mass2 / (1.0 + mass2)
    e_sim = collide(law, m2=mass2, contact_time=math.sqrt(m_eff / 1e4))
    assert e_sim == pytest.approx(e, abs=2e-3)


def test_from_restitution_refuses_bad_input_with_the_rule():
    with pytest.raises(GranularError, match=r"restitution must be in \[0, 1\].*got 1.5"):
        LinearSpringDashpot.from_restitution(1.5)
    with pytest.raises(GranularError, match="not both"):
        LinearSpringDashpot.from_restitution(0.5, damping=3.0)
    with pytest.raises(GranularError, match="limit_damping=True"):
        LinearSpringDashpot.from_restitution(0.0, limit_damping=True)
    assert LinearSpringDashpot.from_restitution(0.0, stiffness=4.0).restitution(1.0) == 0.0   # critical damping


# ---------------------------------------------------------------------------------------- the paper's law
@pytest.mark.parametrize("m2", [1e-3, 3e-3, None])
def test_gallas_sokolowski_restitution_with_masses_and_walls(m2):
    law = GallasSokolowski(friction=0.0)
    wall = m2 is None
    e_sim = collide(law, v=0.1, m1=1e-3, m2=m2, d1=1e-3, d2=1e-3,
                    contact_time=law.contact_time(wall=wall) / math.pi)
    assert e_sim == pytest.approx(law.restitution(1e-3, m2, wall=wall), abs=2e-3)
    assert law.restitution(1e-3, 3e-3) == law.restitution()         # the pair mass makes e mass-independent
    assert law.restitution(1e-3, math.inf) == law.restitution(wall=True)


@pytest.mark.parametrize("wall", [False, True])
def test_gallas_sokolowski_from_restitution(wall):
    law = GallasSokolowski.from_restitution(0.8, wall=wall, friction=0.0)
    assert law.restitution(wall=wall) == pytest.approx(0.8, abs=1e-12)
    e_sim = collide(law, v=0.1, m1=1e-3, m2=None if wall else 1e-3, d1=1e-3, d2=1e-3,
                    contact_time=law.contact_time(wall=wall) / math.pi)
    assert e_sim == pytest.approx(0.8, abs=2e-3)


def test_gallas_sokolowski_clipped_and_contact_time():
    law = GallasSokolowski(limit_damping=True)
    assert law.restitution() > GallasSokolowski().restitution()
    e_sim = collide(GallasSokolowski(limit_damping=True, friction=0.0), v=0.1, m1=1e-3, m2=1e-3, d1=1e-3,
                    d2=1e-3, contact_time=law.contact_time() / math.pi)
    assert e_sim == pytest.approx(law.restitution(), abs=2e-3)
    assert GallasSokolowski(dissipation=0.0).contact_time(wall=True) == pytest.approx(
        math.sqrt(2.0) * GallasSokolowski(dissipation=0.0).contact_time())
    with pytest.raises(GranularError, match="mass"):
        law.restitution(-1.0)


# ---------------------------------------------------------------------------------------- Hertz
@pytest.mark.parametrize("clipped", [False, True])
@pytest.mark.parametrize("mass2", [1.0, None])
def test_hertz_from_restitution_matches_a_simulated_collision_at_that_speed(mass2, clipped):
    v = 0.5
    law = HertzMindlin.from_restitution(0.8, stiffness=1e6, mass=1.0, radius=0.5, impact_speed=v, mass2=mass2,
                                        friction=0.0, limit_damping=clipped)
    assert law.restitution(1.0, 0.5, v, mass2=mass2) == pytest.approx(0.8, abs=1e-8)
    m_eff, r_eff = (0.5, 0.25) if mass2 else (1.0, 0.5)
    scale = ((v * v * m_eff / (1e6 * math.sqrt(r_eff))) ** 0.4) / v        # the collision's time unit
    assert collide(law, v=v, m2=mass2, contact_time=scale) == pytest.approx(0.8, abs=2e-3)
    # e depends on the impact speed (q ~ v^(1/5)): a slower impact is more elastic
    assert law.restitution(1.0, 0.5, v / 10, mass2=mass2) > 0.8 > law.restitution(1.0, 0.5, 10 * v, mass2=mass2)


def test_rolling_resistance_reports_the_wrapped_laws_restitution():
    inner = LinearSpringDashpot.from_restitution(0.75, stiffness=1e4, mass=1.0, mass2=1.0)
    assert RollingResistance(inner, coefficient=0.1).restitution(1.0, 1.0) == pytest.approx(0.75)
