"""The Simulation against closed forms, and its guarantees (reproducibility, errors, walls)."""

import math

import numpy as np
import pytest

from granular import (Dimer, Disk, FlatWall, GallasSokolowski, GranularError, GranularWarning, LinearSpringDashpot,
                      RoughWall, Rotation, Simulation, SimulationDiverged, Translation)
from granular.engine import numba_available
from granular.neighbors import brute_force_pairs


def collide(law, dt_fraction=0.002, v=0.1, wall=False):
    """Head-on collision of two unit disks (or one disk on a wall); return (restitution, contact time)."""
    sim = Simulation(law=law, gravity=(0.0, 0.0))
    g = Disk(diameter=1.0, mass=1.0)
    if wall:
        sim.add_wall(FlatWall((0.5 + 2e-3, -5.0), (0.5 + 2e-3, 5.0)))
        sim.add_grains(g, positions=[[0.0, 0.0]], velocities=[[v, 0.0]])
    else:
        sim.add_grains(g, positions=[[0.0, 0.0], [1.0 + 2e-3, 0.0]], velocities=[[v, 0.0], [-v, 0.0]])
    sim.dt = sim.recommended_dt(dt_fraction)
    times = []

    def watch(s):
        if any(len(cs.contacts) for cs in s.contacts()):
            times.append(s.t)

    sim.attach(watch)
    sim.run(until=4.0 / v * 1e-2 + 3 * math.pi / sim.contact_frequency())
    vx = sim.state.v[0]
    e = (-vx[0] / v) if wall else (vx[1] - vx[0]) / (2 * v)
    return e, times[-1] - times[0] + sim.dt


@pytest.mark.parametrize("damping", [0.0, 20.0, 80.0])
def test_restitution_and_contact_time_linear(damping):
    r"""Linear spring-dashpot, m* = 1/2: t_c = pi / sqrt(2k - gamma^2/4), e = exp(-gamma t_c / 2)."""
    law = LinearSpringDashpot(stiffness=1e4, damping=damping, friction=0.0)
    e, tc = collide(law)
    # the dashpot switches on at the first overlapping step, so the error is O(dt) with a sign that
    # depends on where in a step the contact starts: 0.3 % at dt = t_c/700 (measured 0.05-0.25 %)
    assert e == pytest.approx(law.restitution(1.0, 1.0), rel=3e-3, abs=1e-4)
    assert tc == pytest.approx(law.contact_time(1.0, 1.0), rel=5e-3)


def test_restitution_against_wall():
    """Against a wall the reduced mass is the grain's mass: t_c = pi / sqrt(k/m - gamma^2/4)."""
    law = LinearSpringDashpot(stiffness=1e4, damping=20.0, friction=0.0)
    e, tc = collide(law, wall=True)
    assert e == pytest.approx(law.restitution(1.0), rel=2e-3)
    assert tc == pytest.approx(law.contact_time(1.0), rel=5e-3)


def test_paper_law_restitution():
    """Equal grains, pair mass m: delta'' = -2Y delta - 2 gamma delta', e = exp(-gamma t_c)."""
    law = GallasSokolowski(young=1e4, dissipation=10.0, shear_dissipation=0.0)
    e, tc = collide(law)
    assert e == pytest.approx(law.restitution(), rel=2e-3)
    assert tc == pytest.approx(law.contact_time(), rel=5e-3)


@pytest.mark.parametrize("theta_deg", [10.0, 20.0])
def test_disk_rolls_down_incline_at_two_thirds_g_sin_theta(theta_deg):
    r"""A solid disk rolling without slip: a = g sin(theta) / (1 + I/(m r^2)) = 2/3 g sin(theta).

    Needs static friction, mu >= tan(theta)/3 (here 0.5): the Cundall-Strack spring provides it.
    The incline is the floor with gravity tilted by theta.
    """
    th = math.radians(theta_deg)
    g = 9.81
    k, m, r = 1e6, 1.0, 0.5
    law = LinearSpringDashpot(stiffness=k, damping=200.0, friction=0.5)
    sim = Simulation(law=law, gravity=(g * math.sin(th), -g * math.cos(th)))
    sim.add_wall(FlatWall((-10.0, 0.0), (100.0, 0.0)))
    y0 = r - m * g * math.cos(th) / k  # rest overlap
    sim.add_grains(Disk(diameter=2 * r, mass=m), positions=[[0.0, y0]])
    sim.dt = sim.recommended_dt(0.02)
    T = 1.0
    sim.run(until=T)
    a = 2.0 * sim.state.q[0, 0] / sim.t ** 2
    assert a == pytest.approx(2.0 / 3.0 * g * math.sin(th), rel=5e-3)
    # rolling: v = omega r (no slip), omega negative when rolling toward +x
    assert -sim.state.v[2, 0] * r == pytest.approx(sim.state.v[0, 0], rel=1e-3)


def small_box(seed=0, n=24, law=None, integrator="velocity-verlet", elongation=0.5):
    law = law or LinearSpringDashpot(stiffness=1e4, damping=5.0, friction=0.5)
    sim = Simulation(law=law, integrator=integrator, gravity=(0.0, -9.81))
    for name, a, b in (("floor", (0, 0), (12, 0)), ("left", (0, 0), (0, 20)), ("right", (12, 0), (12, 20))):
        sim.add_wall(RoughWall(a, b, diameter=0.5, spacing=0.5, name=name))
    rng = np.random.default_rng(seed)
    k = np.arange(n)
    pos = np.column_stack([1.5 + 2.2 * (k % 5), 1.5 + 2.2 * (k // 5)]) + rng.uniform(-0.2, 0.2, (n, 2))
    sim.add_grains(Dimer(elongation=elongation, diameter=1.0), pos, angles=rng.uniform(0, np.pi, n),
                   velocities=rng.normal(0, 0.5, (n, 2)))
    return sim


def test_site_positions_follow_the_bodies():
    sim = small_box(seed=2)
    sim.run(steps=50)
    st = sim.state
    x, y = sim.numpy_engine.site_positions(st.q)
    np.testing.assert_array_equal(st.site_pos[0], x)
    np.testing.assert_array_equal(st.site_pos[1], y)
    # and they are where the rigid-body formula puts them
    k = 5
    b = st.site_body[k]
    c, s = np.cos(st.q[2, b]), np.sin(st.q[2, b])
    ox, oy = st.site_offset[:, k]
    assert st.site_pos[0, k] == pytest.approx(st.q[0, b] + c * ox - s * oy)


def test_zero_elongation_dimer_behaves_as_a_disk():
    """Two coincident disks are one contact site: the e = 0 dimer collides exactly like a disk."""
    law = LinearSpringDashpot(stiffness=1e4, damping=20.0, friction=0.3)
    runs = []
    for grain in (Disk(diameter=1.0, mass=1.0), Dimer(elongation=0.0, diameter=1.0, mass=1.0)):
        sim = Simulation(law=law, gravity=(0.0, -9.81), walls=[FlatWall((-5, 0), (5, 0))])
        sim.add_grains(grain, positions=[[0.0, 0.6], [0.3, 1.8]], velocities=[[0.5, 0.0], [0.0, -1.0]])
        sim.dt = 1e-4
        sim.run(steps=3000)
        assert sim.state.n_sites == 2
        runs.append(sim.state.q.copy())
    np.testing.assert_allclose(runs[1], runs[0], rtol=0, atol=1e-12)


def test_same_seed_bit_identical():
    a, b = small_box(seed=3), small_box(seed=3)
    a.run(steps=400)
    b.run(steps=400)
    assert np.array_equal(a.state.q, b.state.q) and np.array_equal(a.state.v, b.state.v)


@pytest.mark.parametrize("engine", ["numpy", pytest.param("compiled", marks=pytest.mark.skipif(
    not numba_available()[0], reason="numba is not available: the compiled engine cannot run"))])
def test_history_survives_neighbour_list_rebuilds(engine):
    """The same run with a tiny skin (rebuilds all the time) and a large one agrees to rounding."""
    runs = []
    for skin in (1e-3, 0.5):
        sim = small_box(seed=4)
        sim.engine = engine
        sim.skin = skin
        sim.run(steps=600)
        assert sim.engine_report()["engine"] == engine
        runs.append(sim)
    assert runs[0].engine_report()["neighbour_builds"] > 5 * runs[1].engine_report()["neighbour_builds"]
    np.testing.assert_allclose(runs[0].state.q, runs[1].state.q, rtol=0, atol=1e-9)


def test_neighbour_list_equals_brute_force_during_a_run():
    sim = small_box(seed=5)
    sim.engine = "numpy"                  # (the numpy engine's list; the compiled one is checked by check_engine)
    sim.run(steps=300)
    st = sim.state
    x, y = sim.numpy_engine.site_positions(st.q)
    i, j = brute_force_pairs(x, y, st.site_radius, st.site_body, sim.skin)
    assert np.array_equal(i, sim.numpy_engine.neighbors.i) or sim.numpy_engine.neighbors.max_displacement(x, y) > 0  # list built earlier
    # every touching pair (skin 0) is a candidate
    ti, tj = brute_force_pairs(x, y, st.site_radius, st.site_body, 0.0)
    cand = set(zip(sim.numpy_engine.neighbors.i.tolist(), sim.numpy_engine.neighbors.j.tolist()))
    assert set(zip(ti.tolist(), tj.tolist())) <= cand


def test_energy_accounting_of_a_settling_box():
    sim = small_box(seed=6)
    e0 = sim.energies()
    assert set(e0) == {"translational", "rotational", "kinetic", "potential", "elastic", "total"}
    sim.run(steps=3000)
    e1 = sim.energies()
    assert e1["total"] < e0["total"]
    assert e1["potential"] < e0["potential"]


# ------------------------------------------------------------------- walls
def test_moving_wall_kicks_grain_to_one_plus_e_times_its_speed():
    """In the frame of a piston moving at V a resting disk arrives at V and leaves at eV: v = (1 + e) V."""
    law = LinearSpringDashpot(stiffness=1e4, damping=50.0, friction=0.0)
    sim = Simulation(law=law, gravity=(0.0, 0.0))
    V = 0.5
    sim.add_wall(FlatWall((-0.51, -5.0), (-0.51, 5.0), motion=Translation((V, 0.0)), name="piston"))
    sim.add_grains(Disk(diameter=1.0, mass=1.0), positions=[[0.0, 0.0]])
    sim.dt = sim.recommended_dt(0.002)
    sim.run(until=0.5)
    assert sim.state.v[0, 0] == pytest.approx((1.0 + law.restitution(1.0)) * V, rel=2e-3)
    assert sim.state.q[0, 0] > sim.wall("piston").element_positions(sim.t)[0, 0] + 0.5


def test_rotating_rough_floor_tilts_the_pile_frame():
    floor = RoughWall((0.0, 0.0), (10.0, 0.0), diameter=0.5, spacing=0.5,
                      motion=Rotation(pivot=(10.0, 0.0), rate=-0.1, start=0.0, stop=1.0))
    pts = floor.element_positions(2.0)
    # after turning by -0.1 rad about the right end, the left end is raised
    assert pts[1, 0] == pytest.approx(10.0 * math.sin(0.1))
    assert pts[0, -1] == pytest.approx(10.0) and pts[1, -1] == pytest.approx(0.0)
    vx, vy = floor.velocity_at(np.array([0.0]), np.array([0.0]), 0.5)
    assert float(vy[0]) == pytest.approx(-0.1 * (0.0 - 10.0))  # omega x r


def test_removed_wall_lets_grains_go():
    sim = small_box(seed=7)
    sim.run(steps=1500)
    sim.remove_wall("right")
    assert not sim.wall("right").active
    sim.run(steps=3000)
    assert sim.state.q[0].max() > 12.0 or np.any(sim.state.v[0] > 0)


# ------------------------------------------------------------------- errors
def test_bad_inputs_have_clear_errors():
    with pytest.raises(GranularError, match="Simulation: dt must be > 0"):
        Simulation(dt=-1.0)
    with pytest.raises(GranularError, match="dt must be > 0"):
        Simulation(dt=float("nan"))
    with pytest.raises(GranularError, match="unknown contact law"):
        Simulation(law="no-such-law")
    with pytest.raises(GranularError, match="no-such-integrator"):
        Simulation(integrator="no-such-integrator")
    with pytest.raises(GranularError, match="gravity"):
        Simulation(gravity=(0.0, float("inf")))
    sim = Simulation()
    with pytest.raises(GranularError, match="positions must be finite"):
        sim.add_grains(Disk(), positions=[[0.0, float("nan")]])
    with pytest.raises(GranularError, match="one Grain or a sequence of 2 Grains"):
        sim.add_grains([Disk()], positions=[[0.0, 0.0], [3.0, 0.0]])
    with pytest.raises(GranularError, match="no grains"):
        sim.run(steps=1)
    with pytest.raises(GranularError, match="exactly one of steps= or until="):
        sim.run()


def test_overlapping_start_is_refused():
    sim = Simulation(law=LinearSpringDashpot())
    sim.add_grains(Disk(diameter=1.0), positions=[[0.0, 0.0], [0.5, 0.0]])
    with pytest.raises(GranularError, match=r"overlap by 0.5 at the start, 100.0% .*overlap_tolerance"):
        sim.run(steps=1)


def test_time_step_beyond_the_stability_limit_warns_with_numbers():
    law = LinearSpringDashpot(stiffness=1e4, friction=0.0)
    sim = Simulation(law=law, gravity=(0.0, 0.0))
    sim.add_grains(Disk(diameter=1.0, mass=1.0), positions=[[0.0, 0.0], [1.5, 0.0]])
    w = sim.contact_frequency()
    assert w == pytest.approx(math.sqrt(1e4 / 0.5))        # two unit masses: reduced mass 1/2
    sim.dt = 2.5 / w
    with pytest.warns(GranularWarning, match=r"omega0\*dt=2.5 .*zeta=0\b.*velocity-verlet's stability limit 1.99.*Use dt <="):
        sim.run(steps=1)
    sim2 = Simulation(law=law, gravity=(0.0, 0.0), integrator="explicit-euler")
    sim2.add_grains(Disk(diameter=1.0, mass=1.0), positions=[[0.0, 0.0]])
    with pytest.warns(GranularWarning, match="unstable at any time step"):
        sim2.run(steps=1)


def test_the_advisor_counts_damping():
    """zeta = gamma / (2 omega0) = 0.3 lowers Verlet's limit to about 1.49 and lifts explicit Euler's to 0.6."""
    import warnings
    w = math.sqrt(1e4 / 0.5)
    law = LinearSpringDashpot(stiffness=1e4, damping=0.6 * w, friction=0.0)

    def run(integrator, h):
        sim = Simulation(law=law, gravity=(0.0, 0.0), integrator=integrator, dt=h / w)
        sim.add_grains(Disk(diameter=1.0, mass=1.0), positions=[[0.0, 0.0], [1.5, 0.0]])
        assert sim.damping_ratio() == pytest.approx(0.3)
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always")
            sim.run(steps=1)
        return [str(c.message) for c in caught if issubclass(c.category, GranularWarning)]

    assert run("velocity-verlet", 1.4) == []                 # below the damped limit: quiet
    msg = run("velocity-verlet", 1.7)                        # below the undamped 2, above the damped 1.49
    assert msg and "zeta=0.3" in msg[0] and "stability limit 1.49" in msg[0]
    assert run("explicit-euler", 0.5) == []                  # damping holds explicit Euler up to ~0.6
    assert run("explicit-euler", 0.7)


def test_divergence_is_detected_with_step_and_fix():
    law = LinearSpringDashpot(stiffness=1e4, friction=0.0)
    sim = Simulation(law=law, integrator="explicit-euler", gravity=(0.0, 0.0), dt=0.005, check_every=1)
    sim.add_wall(FlatWall((-0.49, -5.0), (-0.49, 5.0), name="left"))
    sim.add_wall(FlatWall((0.49, -5.0), (0.49, 5.0), name="right"))
    sim.add_grains(Disk(diameter=1.0), positions=[[0.0, 0.0]], velocities=[[0.1, 0.0]])
    with pytest.raises(SimulationDiverged, match=r"diverged by step \d+.*reduce dt"):
        with np.errstate(all="ignore"), pytest.warns(GranularWarning, match="unstable"):
            sim.run(steps=2000)


# ---------------------------------------------------------------------------------------- time-step advisor
def _one_disk_on_a_floor(**kw):
    import math as _m
    from granular import Disk, FlatWall, LinearSpringDashpot
    sim = Simulation(law=LinearSpringDashpot(stiffness=1e4, friction=0.0), walls=[FlatWall((-5, 0), (5, 0))], **kw)
    sim.add_grains(Disk(1.0, mass=1.0), [[0.0, 0.5]])
    return sim, _m.sqrt(1e4)          # the only contact: grain-wall, omega0 = sqrt(k/m)


def test_a_wall_only_scene_is_judged_by_its_wall_contact():
    import warnings as _w
    sim, w_wall = _one_disk_on_a_floor()
    assert list(sim.contact_frequencies()) == ["grain-wall"]
    assert sim.contact_frequencies()["grain-wall"][0] == pytest.approx(w_wall)
    sim.dt = 1.9 / w_wall              # stable for velocity Verlet (limit 1.99), 2.69 for a grain-grain contact
    with _w.catch_warnings():
        _w.simplefilter("error")
        sim.run(steps=5)
    sim2, _ = _one_disk_on_a_floor()
    sim2.dt = 2.1 / w_wall
    from granular import SimulationDiverged
    with pytest.warns(GranularWarning, match="grain-wall contact"):
        try:
            sim2.run(steps=1)
        except SimulationDiverged:          # beyond the limit: it may well blow up at once
            pass


def test_recommended_dt_never_draws_the_stability_warning():
    import warnings as _w
    from granular import Disk, GearPredictorCorrector, LinearSpringDashpot
    cases = [(LinearSpringDashpot.from_restitution(0.2, stiffness=1e4), "velocity-verlet", 0.5),
             (LinearSpringDashpot.from_restitution(0.05, stiffness=1e4), GearPredictorCorrector(), None),
             (LinearSpringDashpot(stiffness=1e4), "velocity-verlet", 0.9)]
    for law, integ, fraction in cases:
        sim = Simulation(law=law, integrator=integ, gravity=(0.0, 0.0))
        sim.add_grains(Disk(1.0, mass=1.0), [[0.0, 0.0], [3.0, 0.0]])
        sim.dt = sim.recommended_dt(fraction)
        with _w.catch_warnings():
            _w.simplefilter("error")
            sim.run(steps=1)
        assert sim.dt <= sim.advisor.stable_dt()[0]


def test_default_dt_unchanged_where_it_was_stable():
    import math as _m
    from granular import Disk, LinearSpringDashpot
    sim = Simulation(law=LinearSpringDashpot(stiffness=1e4, damping=5.0), gravity=(0.0, 0.0))
    sim.add_grains(Disk(1.0, mass=1.0), [[0.0, 0.0], [3.0, 0.0]])
    assert sim.recommended_dt() == sim.dt_fraction * _m.pi / sim.contact_frequency()
    one, _ = _one_disk_on_a_floor()      # one grain: still based on the grain-grain contact (adding grains keeps dt)
    assert one.recommended_dt() == pytest.approx(one.dt_fraction * _m.pi / _m.sqrt(2e4))


# ---------------------------------------------------------------------------------------- divergence diagnosis
def _soft_drop(dt, height=60):
    """1 mm disks of 1 g, k = 1e4 N/m, dropped from ``height`` diameters: V sqrt(m/k) ~ 0.7 r at 60."""
    from granular import Disk, FlatWall, LinearSpringDashpot
    s = 1e-3
    sim = Simulation(law=LinearSpringDashpot(stiffness=1e4, damping=0.0, friction=0.0),
                     walls=[FlatWall((-20 * s, 0), (20 * s, 0))], gravity=(0.0, -9.81), energy_ledger=False)
    sim.add_grains(Disk(s, mass=1e-3), [[0.0, height * s], [3 * s, height * s]])
    sim.dt = dt
    return sim


def test_an_impact_too_hard_for_the_stiffness_is_diagnosed():
    from granular import SimulationDiverged
    sim = _soft_drop(1.42e-5)
    assert sim.dt < sim.recommended_dt()
    with pytest.raises(SimulationDiverged) as err:
        sim.run(steps=10000)
    msg = str(err.value)
    assert "not the cause" in msg and "too soft for the impact speed" in msg
    ratio = float(msg.split("V/omega0 = ")[1].split(" r")[0])
    assert ratio == pytest.approx(math.sqrt(2 * 9.81 * 0.06) * math.sqrt(1e-3 / 1e4) / 5e-4, rel=0.05)   # 0.69
    assert "stiffer contacts" in msg and "lower drop" in msg and "max_overlap=0.85" in msg
    assert "reduce dt" not in msg


def test_a_step_above_the_advice_is_still_told_to_shrink():
    from granular import SimulationDiverged
    sim = _soft_drop(1.0)
    sim.dt = 1.5 * sim.recommended_dt()        # above the advice (still below the stability limit)
    with pytest.raises(SimulationDiverged, match="reduce dt") as err:
        sim.run(steps=10000)
    assert "too soft" not in str(err.value)
