"""Contact laws: conformance suite on every shipped law, closed forms, and the suite's own teeth."""

import math

import numpy as np
import pytest

from granular.contact_laws import (CONTACT_LAWS, ContactLaw, GallasSokolowski, HertzMindlin, LinearSpringDashpot,
                                   MaterialTable, RollingResistance, coulomb_spring, get_contact_law, pair_mass)
from granular.contacts import Contacts
from granular.errors import GranularError
from granular.testing import check_contact_law

SHIPPED = [
    LinearSpringDashpot(stiffness=1e4, damping=10.0),
    LinearSpringDashpot(stiffness=1e4, damping=10.0, limit_damping=True),
    LinearSpringDashpot(stiffness=1e4, friction=0.0),
    HertzMindlin(stiffness=1e5, damping=5.0),
    GallasSokolowski(young=1e4, dissipation=10.0, shear_dissipation=10.0),
    GallasSokolowski(young=1e4, dissipation=10.0, shear_dissipation=10.0, limit_damping=True),
    RollingResistance(LinearSpringDashpot(stiffness=1e4, damping=10.0), coefficient=0.1),
    MaterialTable({(0, 0): LinearSpringDashpot(stiffness=1e4, damping=10.0)},
                  default=GallasSokolowski(young=1e4, dissipation=10.0, shear_dissipation=10.0)),
]


def test_every_registered_law_is_covered():
    covered = {type(law) for law in SHIPPED}
    assert set(CONTACT_LAWS.values()) <= covered


def _tangential_dashpot_beyond_the_cap(law):
    """A law whose Cundall-Strack spring has a tangential dashpot (see the test below)."""
    inner = getattr(law, "law", law)
    laws = list(inner.laws.values()) + [inner.default] if isinstance(inner, MaterialTable) else [inner]
    return any(isinstance(x, LinearSpringDashpot) and x.tangential_damping > 0 and x.friction > 0 for x in laws)


@pytest.mark.parametrize("law", SHIPPED, ids=lambda law: repr(law)[:60])
def test_conformance(law):
    # Finding of issue 23 (see test_linear_spring_dashpot_charges_its_spring_beyond_the_cap): when the
    # tangential dashpot alone exceeds the Coulomb limit the LAMMPS rescale charges the spring backwards,
    # which no_energy_injection (now sampling fast sliding at walls and deep overlaps) rejects.
    skip = ("no_energy_injection",) if _tangential_dashpot_beyond_the_cap(law) else ()
    check_contact_law(law, skip=skip)


@pytest.mark.xfail(strict=True, reason="issue 23 finding: LinearSpringDashpot follows LAMMPS gran/hooke/history, "
                   "whose sliding rescale xi = -(f_t + gamma_t m v_t)/k_t charges the spring backwards when the "
                   "tangential dashpot alone exceeds mu f_n; fix coulomb_spring and LinearSpringDashpot.kernel together")
def test_linear_spring_dashpot_charges_its_spring_beyond_the_cap():
    """One fresh contact sliding fast: the spring must not hold more than the Coulomb limit, nor gain more
    energy than the slip put in. Analytically: k = 1e4, gamma_t = 5, m* = 1, delta = 0.01, mu = 0.4, so
    mu f_n = 40; v_t = 20 gives a drag gamma_t m v_t = 100 > 40, and xi = -(f_t + drag)/k_t = -60/k_t."""
    law = LinearSpringDashpot(stiffness=1e4, damping=10.0, friction=0.4)
    c = Contacts.from_arrays(xi=[0.0], yi=[0.0], ri=[0.5], xj=[0.99], yj=[0.0], rj=[0.5], vi=[[0.0], [20.0]],
                             mass_i=[2.0], mass_j=[2.0], history=[[0.0]])
    dt = 1e-4
    f = law.evaluate(c, dt)
    assert f.tangential[0] == pytest.approx(-40.0)                     # at the Coulomb limit, opposing the slip
    spring = -law.tangential_stiffness * f.history[0, 0]
    assert abs(spring) <= 40.0 + 1e-9, f"the spring holds {spring:.4g}, beyond mu f_n = 40"


# --------------------------------------------------------------------------- the suite has teeth
class LiteralPaperMass(GallasSokolowski):
    """Eq. 1a read literally: the force on i uses m_i, so Newton's third law fails for unequal masses."""

    def normal_force(self, c):
        return c.mass_i * (self.young * c.overlap + self.dissipation * c.vn)


class EnergyPump(LinearSpringDashpot):
    """A 'damper' with the wrong sign: it pushes harder while approaching... and pulls on separation."""

    def normal_force(self, c):
        return self.stiffness * c.overlap - self.damping * c.effective_mass * c.vn


class Mutator(LinearSpringDashpot):
    def normal_force(self, c):
        c.overlap *= 1.0  # harmless value, but writes in place
        c.vn[:] = c.vn
        c.overlap[0] += 1e-3
        return super().normal_force(c)


class StickyWhenApart(LinearSpringDashpot):
    def evaluate(self, c, dt):
        f = super().evaluate(c, dt)
        f.normal = f.normal + 1e-3  # a force even without overlap
        return f


class WrongEnergy(LinearSpringDashpot):
    def normal_energy(self, c):
        return self.stiffness * c.overlap ** 2  # twice too large


class Chiral(LinearSpringDashpot):
    """Adds a tangential force with a fixed handedness: breaks mirror symmetry."""

    def tangential_force(self, c, fn, dt):
        ft, h = super().tangential_force(c, fn, dt)
        return ft + 0.01 * np.abs(fn), h


@pytest.mark.parametrize("broken, check", [
    (LiteralPaperMass(young=1e4, dissipation=10.0, shear_dissipation=10.0), "newton_third_law"),
    (EnergyPump(stiffness=1e4, damping=10.0), "no_energy_injection"),
    (Mutator(stiffness=1e4), "inputs_not_mutated"),
    (StickyWhenApart(stiffness=1e4), "zero_without_overlap"),
    (WrongEnergy(stiffness=1e4), "elastic_matches_energy"),
    (Chiral(stiffness=1e4), "mirror_equivariance"),
])
def test_suite_catches_broken_laws(broken, check):
    with pytest.raises(AssertionError, match=check):
        check_contact_law(broken)


# --------------------------------------------------------------------------- closed forms
def test_gallas_sokolowski_reading():
    """f_n = Y m delta + gamma m v_n and f_t = -sign(v_t) min(gamma_s m |v_t|, mu |f_n|)."""
    law = GallasSokolowski(young=1e7, dissipation=1e3, shear_dissipation=1e3, friction=0.2)
    m, delta, vn = 1e-3, 1e-6, 1e-3
    for vt in (1e-4, -1e-4, 1.0, -1.0):
        d = 1e-3 - delta
        # a pure normal approach vn plus a tangential slip vt (disk centres along x, so t = +y)
        c = Contacts.from_arrays(xi=[0.0], yi=[0.0], ri=[5e-4], xj=[d], yj=[0.0], rj=[5e-4],
                                 vi=[[vn], [vt]], mass_i=[m], mass_j=[m])
        f = law.evaluate(c, 1e-6)
        fn = 1e7 * m * delta + 1e3 * m * vn
        assert f.normal[0] == pytest.approx(fn, rel=1e-9)
        ft = -math.copysign(min(1e3 * m * abs(vt), 0.2 * fn), vt)
        assert f.tangential[0] == pytest.approx(ft, rel=1e-9)


def test_pair_mass_symmetric_and_paper_limits():
    mi, mj = np.array([1.0, 2.0, 1.0]), np.array([1.0, 3.0, np.inf])
    assert pair_mass(mi, mj).tolist() == pytest.approx([1.0, 2.4, 1.0])
    assert pair_mass(mj[:2], mi[:2]).tolist() == pytest.approx(pair_mass(mi[:2], mj[:2]).tolist())


def test_linear_spring_dashpot_closed_forms():
    law = LinearSpringDashpot(stiffness=1e4, damping=20.0)
    # m* = 1/2: omega0^2 = 2e4, beta = 10
    w = math.sqrt(2e4 - 100.0)
    assert law.contact_time(1.0, 1.0) == pytest.approx(math.pi / w)
    assert law.restitution(1.0, 1.0) == pytest.approx(math.exp(-10.0 * math.pi / w))
    assert LinearSpringDashpot(stiffness=1.0, damping=10.0).restitution(1.0) == 0.0  # overdamped


def test_coulomb_spring_sticks_then_slides():
    xi = np.zeros(1)
    ft, xi = coulomb_spring(xi, np.array([0.01]), 0.1, np.array([10.0]), 100.0, 0.0, np.array([1.0]), 0.5)
    assert ft[0] == pytest.approx(-0.1) and xi[0] == pytest.approx(1e-3)          # stick: -k xi
    ft, xi = coulomb_spring(xi, np.array([1.0]), 0.1, np.array([10.0]), 100.0, 0.0, np.array([1.0]), 0.5)
    assert ft[0] == pytest.approx(-5.0) and xi[0] == pytest.approx(0.05)          # slide: on the cone
    ft, xi = coulomb_spring(xi, np.array([0.0]), 0.1, np.array([0.0]), 100.0, 0.0, np.array([1.0]), 0.5)
    assert ft[0] == 0.0                                                            # no load, no friction


def test_hertz_energy_and_force_scale():
    law = HertzMindlin(stiffness=1e6, friction=0.0)
    c = Contacts.from_arrays(xi=[0.0, 0.0], yi=[0.0, 0.0], ri=[0.5, 0.5], xj=[0.99, 0.96], yj=[0.0, 0.0],
                             rj=[0.5, 0.5])
    fn = law.normal_force(c)
    assert fn[1] / fn[0] == pytest.approx(4.0 ** 1.5)      # delta^(3/2)
    assert law.normal_energy(c)[0] == pytest.approx(0.4 * 1e6 * math.sqrt(0.25) * 0.01 ** 2.5)


def test_rolling_resistance_opposes_spin_and_is_capped():
    law = RollingResistance(LinearSpringDashpot(stiffness=1e4, friction=0.0), coefficient=0.1, viscosity=1.0)
    c = Contacts.from_arrays(xi=[0.0, 0.0], yi=[0.0, 0.0], ri=[0.5, 0.5], xj=[0.99, 0.99], yj=[0, 0],
                             rj=[0.5, 0.5], omega_i=[1e-3, 100.0])
    tau = law.evaluate(c, 1e-4).torque
    assert tau[0] == pytest.approx(-1e-3)                          # viscous branch
    assert tau[1] == pytest.approx(-0.1 * 0.25 * 1e4 * 0.01)       # mu_r R* f_n


@pytest.mark.parametrize("kwargs, param", [
    (dict(stiffness=-1.0), "stiffness"), (dict(stiffness=float("nan")), "stiffness"),
    (dict(damping=-1.0), "damping"), (dict(friction=-0.1), "friction"),
    (dict(stiffness="stiff"), "stiffness"),
])
def test_bad_parameters_are_named(kwargs, param):
    with pytest.raises(GranularError, match=f"LinearSpringDashpot: {param} must be"):
        LinearSpringDashpot(**kwargs)


def test_bad_paper_parameters():
    with pytest.raises(GranularError, match="young"):
        GallasSokolowski(young=0.0)
    with pytest.raises(GranularError, match="ContactLaw"):
        RollingResistance("linear", 0.1)
    with pytest.raises(GranularError, match="pairs of int"):
        MaterialTable({"a": LinearSpringDashpot()})


def test_registry():
    assert isinstance(get_contact_law("hertz-mindlin"), HertzMindlin)
    law = LinearSpringDashpot()
    assert get_contact_law(law) is law
    with pytest.raises(GranularError, match="unknown contact law 'hooke'.*linear-spring-dashpot"):
        get_contact_law("hooke")
    with pytest.raises(GranularError, match="name or a ContactLaw"):
        get_contact_law(3.0)


def test_material_table_dispatch():
    a = LinearSpringDashpot(stiffness=1e4, friction=0.0)
    b = LinearSpringDashpot(stiffness=2e4, friction=0.0)
    table = MaterialTable({(0, 0): a, (0, 1): b})
    c = Contacts.from_arrays(xi=[0.0, 0.0], yi=[0, 0], ri=[0.5, 0.5], xj=[0.99, 0.99], yj=[0, 0], rj=[0.5, 0.5],
                             material_i=[0, 1], material_j=[0, 0])
    f = table.evaluate(c, 1e-4)
    assert f.normal.tolist() == pytest.approx([100.0, 200.0])
    c2 = Contacts.from_arrays(xi=[0.0], yi=[0], ri=[0.5], xj=[0.99], yj=[0], rj=[0.5], material_i=[1],
                              material_j=[1])
    with pytest.raises(GranularError, match=r"no law for material pair \(1, 1\)"):
        table.evaluate(c2, 1e-4)


def test_base_class_is_abstract():
    with pytest.raises(TypeError):
        ContactLaw()


# --------------------------------------------------------------------------- repr evaluates back
_REPR_NAMES = {"GallasSokolowski": GallasSokolowski, "LinearSpringDashpot": LinearSpringDashpot,
               "HertzMindlin": HertzMindlin, "RollingResistance": RollingResistance, "MaterialTable": MaterialTable}


@pytest.mark.parametrize("law", SHIPPED + [LinearSpringDashpot.from_restitution(0.8), HertzMindlin(friction=0.0)],
                         ids=lambda law: repr(law)[:60])
def test_repr_evaluates_to_an_equal_law(law):
    text = repr(law)
    for derived in ("has_tangential", "history_size", "name="):
        assert derived not in text, f"{derived} is derived, not a constructor parameter: {text}"
    back = eval(text, dict(_REPR_NAMES))
    assert type(back) is type(law) and back == law and repr(back) == text
    assert (back.has_tangential, back.history_size) == (law.has_tangential, law.history_size)


def test_equality_sees_parameters():
    assert LinearSpringDashpot() == LinearSpringDashpot()
    assert LinearSpringDashpot() != LinearSpringDashpot(stiffness=2e5)
    assert LinearSpringDashpot() != HertzMindlin()
    assert len({LinearSpringDashpot(), LinearSpringDashpot()}) == 1


def test_repr_of_a_user_law_leaves_out_instance_flags():
    class Viscous(ContactLaw):
        def __init__(self, stiffness=1.0, damping=0.0):
            self.stiffness, self.damping = stiffness, damping
            self.has_tangential = True          # set on the instance: not a parameter
            self.history_size = 1

        def normal_force(self, c):
            return self.stiffness * c.overlap

    assert repr(Viscous(2.0)) == "Viscous(stiffness=2.0, damping=0.0)"


# --------------------------------------------------------------------------- binary_collision explains itself
class _CohesiveJump(ContactLaw):
    """Undamped linear spring with a cohesive force -f_c that switches on at contact (a force jump)."""

    has_tangential = False

    def __init__(self, stiffness=1e4, cohesion=1.0):
        self.stiffness, self.cohesion = stiffness, cohesion

    def normal_force(self, c):
        return np.where(c.overlap > 0, self.stiffness * c.overlap - self.cohesion, 0.0)

    def normal_energy(self, c):
        return np.where(c.overlap > 0, 0.5 * self.stiffness * c.overlap**2 - self.cohesion * c.overlap, 0.0)


class _Injecting(LinearSpringDashpot):
    """Negative damping: the dissipative force pushes along the velocity (a real bug)."""

    def normal_force(self, c):
        return self.stiffness * c.overlap - 1.0 * c.effective_mass * c.vn


def test_binary_collision_names_a_force_jump_and_the_skip():
    from granular.testing.contact_laws import check_binary_collision
    with pytest.raises(AssertionError) as err:
        check_binary_collision(_CohesiveJump(), 1e-4, 1e-10)
    msg = str(err.value)
    assert "restitution 1.00" in msg and "force jump" in msg and 'skip=("binary_collision",)' in msg
    check_contact_law(_CohesiveJump(), skip=("binary_collision", "elastic_matches_energy", "no_energy_injection"))


def test_binary_collision_names_energy_injection():
    from granular.testing.contact_laws import check_binary_collision
    with pytest.raises(AssertionError, match="injects energy"):
        check_binary_collision(_Injecting(stiffness=1e4, friction=0.0), 1e-4, 1e-10)
