"""The default time step: fixed at the first run, refused when a later scene makes it unstable.

Analytics: two equal disks of mass m and stiffness k meet at omega0 = sqrt(2k/m) (reduced mass
m/2); velocity Verlet is stable for omega0 dt < 2 undamped. Disks of mass 1e-6 instead of 1 raise
omega0 by 1000, so the first scene's default step (0.02 sqrt(2) pi / omega0 of that scene, omega0 dt
= 0.089) gives omega0 dt = 89 for the new contacts: far beyond the limit.
"""

from __future__ import annotations

import math
import warnings

import pytest

from granular import Disk, GranularError, GranularWarning, LinearSpringDashpot, Simulation


def _sim(**kw):
    sim = Simulation(law=LinearSpringDashpot(stiffness=1e4, friction=0.0), gravity=(0.0, 0.0), **kw)
    sim.add_grains(Disk(1.0, mass=1.0), [[0.0, 0.0], [3.0, 0.0]])
    return sim


def test_the_default_step_is_fixed_by_the_first_run_and_kept_for_alike_grains():
    sim = _sim()
    sim.run(steps=3)
    dt = sim.dt
    assert math.isclose(dt * math.sqrt(2 * 1e4 / 1.0), 0.02 * math.sqrt(2.0) * math.pi, rel_tol=1e-12)
    sim.add_grains(Disk(1.0, mass=1.0), [[6.0, 0.0]])
    sim.run(steps=3)
    assert sim.dt == dt                        # same grains, same step (a run's steps stay alike)


def test_a_default_step_the_new_scene_cannot_take_is_refused_with_the_step_it_needs():
    sim = _sim()
    sim.run(steps=3)
    sim.add_grains(Disk(0.1, mass=1e-6), [[10.0, 0.0], [10.2, 0.0]])
    step = sim.state.step
    with pytest.raises(GranularError, match=r"default time step .* beyond velocity-verlet's stability limit.*"
                                            r"omega0\*dt=88\.9 > 1\.99.*Set sim\.dt = 6\.28e-07"):
        sim.run(steps=3)
    assert sim.state.step == step              # refused before any step
    sim.dt = sim.recommended_dt()
    sim.run(steps=3)
    assert sim.state.step == step + 3


def test_a_step_the_user_chose_is_only_warned_about():
    sim = _sim(dt=6.283185307179586e-4)
    sim.add_grains(Disk(0.1, mass=1e-6), [[10.0, 0.0], [10.2, 0.0]])
    with warnings.catch_warnings(record=True) as seen:
        warnings.simplefilter("always")
        sim.run(steps=1)
    assert any(issubclass(w.category, GranularWarning) and "stability limit" in str(w.message) for w in seen)
