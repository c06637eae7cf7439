"""ScalarLaw: a user's law written once, vectorised on numpy/reference and compiled into the compiled engine."""

from __future__ import annotations

import numpy as np
import pytest

from granular import Dimer, Disk, FlatWall, RollingResistance, RoughWall, Simulation
from granular.contact_laws import MaterialTable, ScalarLaw
from granular.contacts import Contacts
from granular.engine import numba_available
from granular.errors import GranularError
from granular.testing import ScalarSpringDashpot, check_contact_law, check_scalar_kernel
from granular.testing.engines import compare_forces

needs_numba = pytest.mark.skipif(not numba_available()[0], reason="the compiled engine needs Numba")


class Cohesive(ScalarLaw):
    """f_n = k delta + gamma m* v_n - f_c: a constant pull while touching; no friction."""

    name = "cohesive"
    has_tangential = False

    def __init__(self, k=1e4, gamma=40.0, fc=0.5):
        self.k, self.gamma, self.fc = k, gamma, fc

    def parameters(self):
        return (self.k, self.gamma, self.fc)

    @staticmethod
    def kernel(overlap, vn, vt, m_i, m_j, wall, r_eff, h0, h1, dt, p):
        k, gamma, fc = p
        fd = gamma * vn / (1.0 / m_i + 1.0 / m_j)
        return k * overlap + fd - fc, fd, 0.0 * vt, h0, h1

    def normal_energy(self, c):
        return 0.5 * self.k * c.overlap ** 2 - self.fc * c.overlap


def _scene(law, engine, n=30, seed=3):
    rng = np.random.default_rng(seed)
    sim = Simulation(law=law, engine=engine, gravity=(0.0, -9.81),
                     walls=[FlatWall((-8.0, 0.0), (8.0, 0.0), name="floor"),
                            RoughWall((-6.0, 0.0), (-6.0, 10.0), diameter=0.5, name="left")])
    grid = np.array([[x, y] for y in np.arange(0.8, 12.0, 1.5) for x in np.arange(-5.0, 5.5, 1.5)])[:n]
    grains = [Disk(1.0, mass=1.0) if k % 2 else Dimer(0.4, mass=1.0) for k in range(n)]
    sim.add_grains(grains, grid, angles=rng.uniform(0, np.pi, n), velocities=rng.normal(0, 0.2, (n, 2)))
    return sim


def test_the_vectorised_kernel_is_the_formula():
    law = Cohesive(k=1e4, gamma=0.0, fc=0.5)
    c = Contacts.from_arrays(xi=[0.0, 0.0], yi=[0.0, 0.0], ri=[0.5, 0.5], xj=[0.99, 0.995], yj=[0.0, 0.0],
                             rj=[0.5, 0.5], mass_i=[1.0, 1.0], mass_j=[1.0, 1.0])
    f = law.evaluate(c, dt=1e-4)
    assert f.normal == pytest.approx([1e4 * 0.01 - 0.5, 1e4 * 0.005 - 0.5], rel=1e-12)
    assert np.all(f.tangential == 0.0) and f.history.shape == (0, 2)


def test_shipped_example_passes_the_contact_law_suite():
    check_contact_law(ScalarSpringDashpot())


@needs_numba
def test_compiled_kernel_matches_numpy_and_the_check_can_fail(monkeypatch):
    assert check_scalar_kernel(ScalarSpringDashpot()) == 144 * 40      # every sample at every step
    assert check_scalar_kernel(Cohesive()) == 144 * 40
    law = Cohesive()
    real = ScalarLaw.evaluate

    def off_by_a_little(self, c, dt):                 # a NumPy path that disagrees with the kernel
        f = real(self, c, dt)
        f.normal = f.normal * (1.0 + 1e-9)
        return f

    monkeypatch.setattr(Cohesive, "evaluate", off_by_a_little)
    with pytest.raises(AssertionError, match="compiled kernel's f_n is"):
        check_scalar_kernel(law)


@needs_numba
@pytest.mark.parametrize("law", [Cohesive(), ScalarSpringDashpot(friction=0.5),
                                 RollingResistance(ScalarSpringDashpot(), coefficient=0.1, viscosity=1e-2)],
                         ids=["cohesive", "spring-dashpot", "rolling"])
def test_compiled_user_law_runs_compiled_and_follows_numpy(law):
    a, b = _scene(law, "compiled"), _scene(law, "numpy")
    a.run(steps=400)
    b.run(steps=400)
    assert a.engine_report()["engine"] == "compiled"
    assert np.max(np.abs(a.state.q - b.state.q)) < 1e-12 * 10
    assert np.max(np.abs(a.state.v - b.state.v)) < 1e-9 * max(1.0, float(np.max(np.abs(b.state.v))))
    compare_forces(a.forces(), b.forces(), rtol=1e-10, length=1.0)


class Wide(ScalarLaw):
    """A spring-dashpot with nine parameters (more than the seven the compiled engine once allowed): k_n is
    p[0] * p[1] * ... * p[8], gamma p[1] * 40."""

    name = "wide"
    has_tangential = False

    def parameters(self):
        return (1e4 / 256.0, 2.0, 2.0, 2.0, 2.0, 2.0, 2.0, 2.0, 2.0)

    @staticmethod
    def kernel(overlap, vn, vt, m_i, m_j, wall, r_eff, h0, h1, dt, p):
        k = p[0] * p[1] * p[2] * p[3] * p[4] * p[5] * p[6] * p[7] * p[8]
        fd = 20.0 * p[1] * vn / (1.0 / m_i + 1.0 / m_j)
        return k * overlap + fd, fd, 0.0 * vt, h0, h1


@needs_numba
def test_laws_of_several_classes_and_many_parameters_run_compiled():
    """A MaterialTable of two ScalarLaw classes (two kernels in one loop) and a law of nine parameters run on the
    compiled engine and follow the numpy engine."""
    class Other(Cohesive):                      # a subclass with the same kernel: the same kind, another slot
        name = "other"

    table = MaterialTable({(0, 0): Cohesive(), (0, 1): Other(fc=0.2), (1, 1): ScalarSpringDashpot()})
    for law in (table, Wide()):
        a, b = _scene(law, "auto"), _scene(law, "numpy")
        for sim in (a, b):
            sim.state.site_material[::2] = 1
            sim.run(steps=300)
        assert a.engine_report()["engine"] == "compiled", a.engine_report()["engine_reason"]
        assert np.max(np.abs(a.state.q - b.state.q)) < 1e-10
        compare_forces(a.forces(), b.forces(), rtol=1e-10, length=1.0)
    assert len(a.engine_choice.compiled.lp[0]) == 9


@needs_numba
def test_a_kernel_numba_cannot_compile_falls_back_with_a_reason():
    class Broken(Cohesive):
        name = "broken"

        @staticmethod
        def kernel(overlap, vn, vt, m_i, m_j, wall, r_eff, h0, h1, dt, p):   # fine for NumPy, not for Numba
            return p[0] * getattr(np, "abs")(overlap), 0.0 * vn, 0.0 * vt, h0, h1

    sim = _scene(Broken(), "auto")
    sim.run(steps=2)
    rep = sim.engine_report()
    assert rep["engine"] == "numpy" and "Broken.kernel (defined in " in rep["engine_reason"]
    assert "does not compile with Numba" in rep["engine_reason"]
    with pytest.raises(GranularError, match=r"(?s)Broken.kernel \(defined in .*, line \d+\) does not compile with Numba.*no `if`") as err:
        _scene(Broken(), "compiled").run(steps=2)
    assert "\x1b[" not in str(err.value)


def test_parameters_are_checked():
    class Many(Cohesive):
        def parameters(self):
            return tuple(range(8))

    assert Many().checked_parameters() == tuple(float(x) for x in range(8))      # any number of parameters

    class Worded(Cohesive):
        def parameters(self):
            return (1.0, "two")

    with pytest.raises(GranularError, match=r"Worded.parameters\(\)\[1\] must be a real number"):
        Worded().checked_parameters()

    class Deep(Cohesive):
        history_size = 3

    with pytest.raises(GranularError, match="history_size must be 0, 1 or 2"):
        Deep().checked_parameters()
