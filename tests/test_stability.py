"""Both sides of the damped stability limit, on a real granular contact (a disk resting on a floor).

The advisor's limit (:func:`granular.integrators.stability.stability_limit_at`) is measured on a
damped oscillator; here a disk pressed on a flat floor by gravity, a contact with
omega0 = sqrt(k/m) and zeta = gamma / (2 omega0), is run below and above it.
"""

import math
import warnings

import numpy as np
import pytest

from granular import Disk, FlatWall, GranularWarning, LinearSpringDashpot, Simulation, SimulationDiverged
from granular.integrators.stability import stability_limit_at

K, M, G = 1e4, 1.0, 10.0
W = math.sqrt(K / M)


def disk_on_floor(integrator, h, zeta, periods=60):
    law = LinearSpringDashpot(stiffness=K, damping=2 * zeta * W, friction=0.0)
    sim = Simulation(law=law, integrator=integrator, gravity=(0.0, -G), dt=h / W,
                     walls=[FlatWall((-5.0, 0.0), (5.0, 0.0))], max_overlap=0.5)
    d_eq = M * G / K
    sim.add_grains(Disk(diameter=1.0, mass=M), positions=[[0.0, 0.5 - 0.5 * d_eq]], velocities=[[0.0, -0.5 * W * d_eq]])
    peak = []
    sim.attach(lambda s: peak.append(0.5 - s.state.q[1, 0]), every=1)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", GranularWarning)
        try:
            sim.run(until=periods * 2 * math.pi / W)
        except SimulationDiverged as err:
            return None, err
    return np.array(peak) / d_eq, None


@pytest.mark.parametrize("integrator", ["velocity-verlet", "symplectic-euler", "gear3", "explicit-euler"])
@pytest.mark.parametrize("zeta", [0.1, 0.3])
def test_bounded_below_the_damped_limit_and_caught_above(integrator, zeta):
    from granular.integrators import get_integrator
    limit = stability_limit_at(get_integrator(integrator), zeta)
    assert limit > 0.05
    ok, err = disk_on_floor(integrator, 0.9 * limit, zeta)
    assert err is None and ok.max() < 3.0, (limit, None if ok is None else ok.max())   # stays near equilibrium
    bad, err = disk_on_floor(integrator, 1.15 * limit, zeta, periods=200)
    assert err is not None and "diverged" in str(err), (limit, None if bad is None else bad.max())
