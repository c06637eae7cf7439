"""Tests of the time integrators, their registry and the public conformance suite.

Physics claims made in the docstrings of ``granular.integrators`` are checked here:
measured orders, energy growth of explicit Euler, bounded energy of the symplectic
methods, Gear's slow energy drift, stability limits on both sides, and that
``check_integrator`` rejects broken integrators.
"""

from __future__ import annotations

import math
from fractions import Fraction

import numpy as np
import pytest

from granular.errors import GranularError, SimulationDiverged
from granular.integrators import (
    GEAR_CORRECTOR_COEFFICIENTS,
    INTEGRATORS,
    Dynamics,
    ExplicitEuler,
    Gear3,
    Gear4,
    Gear5,
    GearPredictorCorrector,
    Integrator,
    SymplecticEuler,
    VelocityVerlet,
    get_integrator,
)
from granular.integrators.gear import _pascal
from granular.testing.integrators import Oscillator, check_integrator, measure_order

# Problems used for order measurements (same as the conformance suite's order check).
FREQ = [[1.0, 1.3], [0.7, 1.6], [1.1, 0.9]]
Q0 = [[1.0, -0.5], [0.3, 0.8], [-0.6, 0.2]]
V0 = [[0.4, 0.9], [-0.7, 0.1], [0.5, -1.2]]
T_END = 4.0
DTS = [T_END / (40 * 2**k) for k in range(4)]          # omega dt <= 0.16


def undamped():
    return Oscillator(n_bodies=2, frequency=FREQ, q0=Q0, v0=V0)


def damped():
    return Oscillator(n_bodies=2, frequency=FREQ, damping=0.3, q0=Q0, v0=V0)


def generic_oscillator(frequency=1.0, damping=0.0):
    return Oscillator(frequency=frequency, damping=damping, q0=[[1.0], [0.3], [-0.5]],
                      v0=[[0.2], [1.0], [0.7]])


class ExactStartGear(GearPredictorCorrector):
    """Gear started from the exact higher derivatives of an Oscillator (no start-up error)."""

    def __init__(self, order, c0=None):
        super().__init__(order)
        if c0 is not None:
            self._c[0] = c0

    def step(self, dynamics, dt):
        if self._owner is not dynamics:
            w2, g = dynamics.frequency ** 2, dynamics.damping
            d = [dynamics.q.copy(), dynamics.v.copy()]
            for k in range(2, self.order + 1):
                d.append(-w2 * d[k - 2] - g * d[k - 1])
            self.initialize(dynamics, dt, np.array(d[3:]))
        super().step(dynamics, dt)


# ====================================================================== conformance
@pytest.mark.parametrize("name", sorted(INTEGRATORS))
def test_every_registered_integrator_passes_the_conformance_suite(name):
    report = check_integrator(INTEGRATORS[name])
    assert report["checks"][-1] == "order"
    assert abs(report["measured_order"] - INTEGRATORS[name].accuracy_order) <= 0.3


def test_conformance_suite_accepts_instances_and_gear_orders():
    for integ in (VelocityVerlet(), GearPredictorCorrector(order=3), GearPredictorCorrector(order=4)):
        assert check_integrator(integ)["integrator"] == repr(integ)


# ====================================================================== measured orders
@pytest.mark.parametrize("name, order_undamped, order_damped", [
    ("explicit-euler", 1, 1),
    ("symplectic-euler", 1, 1),
    ("velocity-verlet", 2, 1),          # damping is evaluated with the half-step velocity
    ("gear3", 2, 2),                    # zero start of the higher derivatives
    ("gear4", 2, 2),
    ("gear5", 2, 2),
])
def test_measured_global_orders(name, order_undamped, order_damped):
    cls = INTEGRATORS[name]
    assert cls.accuracy_order == order_undamped
    assert measure_order(cls, undamped, DTS, T_END) == pytest.approx(order_undamped, abs=0.15)
    assert measure_order(cls, damped, DTS, T_END) == pytest.approx(order_damped, abs=0.15)


@pytest.mark.parametrize("order, undamped_order, damped_order", [(3, 3.3, 3.1), (4, 4.9, 4.1), (5, 5.4, 5.1)])
def test_gear_with_exact_starting_derivatives_reaches_its_intrinsic_order(order, undamped_order, damped_order):
    make = lambda: ExactStartGear(order)                                  # noqa: E731
    assert measure_order(make, undamped, DTS, T_END) == pytest.approx(undamped_order, abs=0.15)
    assert measure_order(make, damped, DTS, T_END) == pytest.approx(damped_order, abs=0.15)


def test_gear_c0_three_sixteenths_gives_no_better_order_with_damping():
    p_20 = measure_order(lambda: ExactStartGear(5), damped, DTS, T_END)
    p_16 = measure_order(lambda: ExactStartGear(5, c0=3 / 16), damped, DTS, T_END)
    assert p_20 == pytest.approx(5.0, abs=0.2) and p_16 == pytest.approx(5.0, abs=0.2)


def test_gear_is_much_more_accurate_than_verlet_at_the_same_step():
    _, e_verlet = measure_order(VelocityVerlet, undamped, DTS[:2], T_END, return_errors=True)
    for cls in (Gear3, Gear4, Gear5):
        _, e_gear = measure_order(cls, undamped, DTS[:2], T_END, return_errors=True)
        assert np.all(e_gear < e_verlet / 5)          # about 10x on this problem


def test_measure_order_without_exact_solution_uses_self_convergence():
    class NoExact:
        def __init__(self):
            self._osc = damped()
            self.q, self.v, self.t = self._osc.q, self._osc.v, self._osc.t

        def acceleration(self, q, v, t):
            return self._osc.acceleration(q, v, t)

    dts = [T_END / (40 * 2**k) for k in range(5)]
    assert measure_order(SymplecticEuler, NoExact, dts, T_END) == pytest.approx(1.0, abs=0.1)
    assert measure_order(Gear5, NoExact, dts, T_END) == pytest.approx(2.0, abs=0.1)


def test_measure_order_is_inf_for_an_exact_method():
    free = lambda: Oscillator(frequency=0.0, v0=1.5)                      # noqa: E731
    assert measure_order(VelocityVerlet, free, [0.25, 0.125], 1.0) == math.inf


def test_measure_order_input_errors():
    with pytest.raises(GranularError, match="whole number of steps"):
        measure_order(VelocityVerlet, Oscillator, [0.3, 0.15], 1.0)
    with pytest.raises(GranularError, match="at least 2"):
        measure_order(VelocityVerlet, Oscillator, [0.1], 1.0)
    with pytest.raises(GranularError, match="dts"):
        measure_order(VelocityVerlet, Oscillator, [0.1, -0.05], 1.0)
    with pytest.raises(GranularError, match="dynamics_factory"):
        measure_order(VelocityVerlet, Oscillator(), [0.1, 0.05], 1.0)
    with pytest.raises(GranularError, match="quantity"):
        measure_order(VelocityVerlet, Oscillator, [0.1, 0.05], 1.0, quantity="x")
    with pytest.raises(GranularError, match="Integrator instance or a zero-argument callable"):
        measure_order("velocity-verlet", Oscillator, [0.1, 0.05], 1.0)

    class NoExact:
        q, v, t = np.ones((3, 1)), np.zeros((3, 1)), 0.0

        def __init__(self):
            self.q, self.v = np.ones((3, 1)), np.zeros((3, 1))

        def acceleration(self, q, v, t):
            return -q

    with pytest.raises(GranularError, match="constant ratio"):
        measure_order(VelocityVerlet, NoExact, [0.1, 0.05, 0.02], 1.0)


def test_measure_order_reports_divergence():
    class Broken(Oscillator):
        def acceleration(self, q, v, t):
            return np.full_like(q, np.nan)

    with pytest.raises(SimulationDiverged, match="NaN"):
        measure_order(VelocityVerlet, Broken, [0.1, 0.05], 1.0)


# ====================================================================== energy
def test_explicit_euler_energy_grows_by_one_plus_w2dt2_every_step():
    # E' = [(v - w^2 x dt)^2 + w^2 (x + v dt)^2] / 2 = (1 + w^2 dt^2) E: the cross terms cancel.
    w = np.array([[0.5], [1.0], [3.0]])
    osc, euler, dt = Oscillator(frequency=w, q0=[[1.0], [0.3], [-0.5]], v0=[[0.2], [1.0], [0.7]]), ExplicitEuler(), 0.05

    def per_dof_energy():
        return 0.5 * (osc.v ** 2 + w ** 2 * osc.q ** 2)

    e0 = per_dof_energy()
    for _ in range(10):
        e_before = per_dof_energy()
        euler.step(osc, dt)
        np.testing.assert_allclose(per_dof_energy() / e_before, 1 + (w * dt) ** 2, rtol=1e-13)
    for _ in range(190):
        euler.step(osc, dt)
    np.testing.assert_allclose(per_dof_energy() / e0, (1 + (w * dt) ** 2) ** 200, rtol=1e-11)
    assert np.all(per_dof_energy() > e0)


def _history(integ, osc, dt, steps):
    q, v = np.empty((steps, 3)), np.empty((steps, 3))
    for i in range(steps):
        integ.step(osc, dt)
        q[i], v[i] = osc.q[:, 0], osc.v[:, 0]
    return q, v


def test_velocity_verlet_energy_bounded_over_ten_thousand_periods():
    # Shadow invariant I = v^2 + (1 - h^2/4) x^2 is exact, so E = (v^2 + x^2)/2 lies in
    # [I/2, I/(2 (1 - h^2/4))] forever (w = 1, h = w dt).
    h = 1.0
    steps = int(1e4 * 2 * np.pi / h)
    osc = generic_oscillator()
    invariant0 = osc.v[:, 0] ** 2 + (1 - h * h / 4) * osc.q[:, 0] ** 2
    q, v = _history(VelocityVerlet(), osc, h, steps)
    invariant = v ** 2 + (1 - h * h / 4) * q ** 2
    np.testing.assert_allclose(invariant, np.broadcast_to(invariant0, invariant.shape), rtol=1e-10)
    energy = 0.5 * (v ** 2 + q ** 2)
    assert np.all(energy >= invariant0 / 2 * (1 - 1e-10))
    assert np.all(energy <= invariant0 / (2 * (1 - h * h / 4)) * (1 + 1e-10))
    # and no drift: the band is already filled in the first hundred periods
    first, last = energy[: steps // 100], energy[-steps // 100:]
    np.testing.assert_allclose(last.max(axis=0), first.max(axis=0), rtol=1e-3)


def test_symplectic_euler_energy_bounded_over_ten_thousand_periods():
    # Shadow invariant Q = v^2 + x^2 - h x v (w = 1, values at the start of a step):
    # |x v| <= E gives Q/(2 + h) <= E <= Q/(2 - h).
    h = 1.0
    steps = int(1e4 * 2 * np.pi / h)
    osc = generic_oscillator()
    x0, v0 = osc.q[:, 0].copy(), osc.v[:, 0].copy()
    q0_inv = v0 ** 2 + x0 ** 2 - h * x0 * v0
    q, v = _history(SymplecticEuler(), osc, h, steps)
    np.testing.assert_allclose(v ** 2 + q ** 2 - h * q * v, np.broadcast_to(q0_inv, q.shape), rtol=1e-10)
    energy = 0.5 * (v ** 2 + q ** 2)
    assert np.all(energy >= q0_inv / (2 + h) * (1 - 1e-10))
    assert np.all(energy <= q0_inv / (2 - h) * (1 + 1e-10))


def _gear_matrix(order, h):
    """One-step matrix of Gear on x'' = -x with h = dt: (I + c l^T) P, l = (-h^2/2, 0, -1, 0...)."""
    size = order + 1
    c = np.array([float(x) for x in GEAR_CORRECTOR_COEFFICIENTS[order]])
    ell = np.zeros(size)
    ell[0], ell[2] = -h * h / 2, -1.0
    return (np.eye(size) + np.outer(c, ell)) @ _pascal(size)


@pytest.mark.parametrize("cls, sign", [(Gear3, -1), (Gear4, +1), (Gear5, +1)])
def test_gear_energy_drifts_at_the_rate_of_its_principal_root(cls, sign):
    # Not symplectic: gear3 slowly loses energy, gear4 and gear5 slowly gain it, at the rate
    # |lambda|^(2n) of the principal root of the one-step matrix.
    h, steps, window = 0.5, 1000, 40
    rho = max(abs(np.linalg.eigvals(_gear_matrix(cls().order, h))))
    assert np.sign(rho - 1) == sign
    osc, gear, energy = generic_oscillator(), cls(), []
    for _ in range(steps):
        gear.step(osc, h)
        energy.append(osc.energy())
    energy = np.array(energy)
    ratio = energy[-window:].mean() / energy[100:100 + window].mean()
    assert ratio == pytest.approx(rho ** (2 * (steps - window - 100)), rel=1e-3)


# ====================================================================== stability
def _growth_per_step(integ, h, steps=400, frequency=1.0, damping=0.0):
    """Asymptotic amplitude growth factor per step, from the second half of a run."""
    osc = generic_oscillator(frequency, damping)
    amplitude = []
    for _ in range(steps):
        integ.step(osc, h / frequency)
        amplitude.append(float(np.sqrt(osc.q ** 2 + (osc.v / frequency) ** 2).max()))
        if amplitude[-1] > 1e100:                  # stop long before overflow
            break
    amplitude = np.array(amplitude)
    half = len(amplitude) // 2
    w = min(64, half // 2)
    return math.exp((math.log(amplitude[-w:].max()) - math.log(amplitude[half - w:half].max()))
                    / (len(amplitude) - half))


@pytest.mark.parametrize("cls, limit", [
    (SymplecticEuler, 2.0), (VelocityVerlet, 2.0),
    (Gear3, math.sqrt(2.0)), (Gear4, 1.1065666703449775), (Gear5, 0.8401680504168062),
])
def test_stability_limit_on_the_undamped_oscillator_both_sides(cls, limit):
    assert cls.stability_limit == pytest.approx(limit, rel=1e-12)
    assert cls().stability_limit == pytest.approx(limit, rel=1e-12)
    assert _growth_per_step(cls(), 0.95 * limit) < 1.01         # below: bounded (gear4/5: weak growth)
    assert _growth_per_step(cls(), 1.05 * limit) > 1.05         # above: explodes
    # bisection on the implementation: where the growth first exceeds 2% per step
    lo, hi = 0.5 * limit, 1.5 * limit
    for _ in range(20):
        mid = 0.5 * (lo + hi)
        lo, hi = (lo, mid) if _growth_per_step(cls(), mid) > 1.02 else (mid, hi)
    assert limit <= hi <= 1.03 * limit


def test_verlet_and_symplectic_euler_just_inside_and_outside_w_dt_2():
    for cls in (VelocityVerlet, SymplecticEuler):
        osc = generic_oscillator(frequency=3.0)
        q, _ = _history(cls(), osc, 1.99 / 3.0, 4000)
        assert np.abs(q).max() < 20                             # bounded (eccentric ellipse) for 4000 steps
        assert _growth_per_step(cls(), 2.01, frequency=3.0) > 1.2


@pytest.mark.parametrize("order", [3, 4, 5])
def test_gear_stability_limits_are_where_a_parasitic_root_leaves_the_unit_circle(order):
    limit = GearPredictorCorrector(order).stability_limit

    def parasitic(h):
        roots = np.linalg.eigvals(_gear_matrix(order, h))
        principal = np.argsort(np.minimum(abs(roots - np.exp(1j * h)), abs(roots - np.exp(-1j * h))))[:2]
        return max(abs(np.delete(roots, principal)))

    assert parasitic(limit * (1 - 1e-7)) < 1 < parasitic(limit * (1 + 1e-7))


def test_explicit_euler_is_stable_on_a_damped_oscillator_only_below_gamma_over_w2():
    # |g|^2 = 1 - gamma dt + w^2 dt^2 < 1  <=>  dt < gamma / w^2 (underdamped)
    gamma, w = 0.2, 1.0
    for dt in (0.18, 0.22):
        growth = _growth_per_step(ExplicitEuler(), dt, steps=3000, damping=gamma)
        assert growth == pytest.approx(math.sqrt(1 - gamma * dt + (w * dt) ** 2), abs=1e-4)
        assert (growth < 1) == (dt < gamma / w ** 2)
    assert _growth_per_step(ExplicitEuler(), 0.01) > 1                       # undamped: always unstable


# ====================================================================== individual methods
class Falling:
    """Constant acceleration g in y, with a constant angular acceleration."""

    def __init__(self):
        self.q, self.v, self.t = np.zeros((3, 2)), np.array([[1.0, 0.0], [0.0, 2.0], [0.5, 0.0]]), 0.0
        self.g = np.array([[0.0], [-9.81], [2.0]])

    def acceleration(self, q, v, t):
        return np.broadcast_to(self.g, q.shape)      # read-only, not fresh: integrators must cope


@pytest.mark.parametrize("cls, sign", [(ExplicitEuler, -1), (SymplecticEuler, +1)])
def test_first_order_gravity_error_is_half_g_t_dt(cls, sign):
    # explicit Euler: q_n = q0 + v0 t + g t^2/2 - g t dt/2 (lags); symplectic Euler: + g t dt/2 (leads)
    for steps in (50, 100):
        body, integ, dt = Falling(), cls(), 1.0 / steps
        v0 = body.v.copy()
        for _ in range(steps):
            integ.step(body, dt)
        exact = v0 * 1.0 + 0.5 * body.g
        np.testing.assert_allclose(body.q - exact, np.broadcast_to(sign * body.g * dt / 2, exact.shape),
                                   atol=1e-13)
        np.testing.assert_allclose(body.v, v0 + body.g, atol=1e-13)


def test_velocity_verlet_evaluates_damping_with_the_half_step_velocity():
    class Drag:
        def __init__(self):
            self.q, self.v, self.t = np.zeros((3, 1)), np.ones((3, 1)), 0.0

        def acceleration(self, q, v, t):
            return -2.0 * v

    body = Drag()
    VelocityVerlet().step(body, 0.1)
    np.testing.assert_allclose(body.v, (1 - 2.0 * 0.1 / 2) ** 2, rtol=1e-15)
    np.testing.assert_allclose(body.q, 0.1 * (1 - 2.0 * 0.1 / 2), rtol=1e-15)


@pytest.mark.parametrize("cls", [VelocityVerlet, Gear3, Gear5])
def test_history_costs_one_evaluation_per_step_after_the_first(cls):
    osc, integ = damped(), cls()
    integ.step(osc, 0.01)
    assert osc.evaluations == 2
    for _ in range(10):
        integ.step(osc, 0.01)
    assert osc.evaluations == 12


@pytest.mark.parametrize("cls", [VelocityVerlet, Gear4, Gear5])
@pytest.mark.parametrize("what", ["q", "v", "t"])
def test_outside_changes_of_the_state_restart_the_history(cls, what):
    dt = 0.02
    osc, integ = damped(), cls()
    for _ in range(20):
        integ.step(osc, dt)
    if what == "q":
        osc.q[0, 1] += 0.1                       # someone moved a grain
    elif what == "v":
        osc.v[:, 0] = 0.0                        # someone froze a grain
    else:
        osc.t += 1.0                             # someone restarted the clock
    start_q, start_v, start_t = osc.q.copy(), osc.v.copy(), osc.t
    before = osc.evaluations
    integ.step(osc, dt)
    assert osc.evaluations - before == 2         # restart: one extra evaluation

    fresh = damped()
    fresh.q[...], fresh.v[...], fresh.t = start_q, start_v, start_t
    cls().step(fresh, dt)
    np.testing.assert_array_equal(osc.q, fresh.q)
    np.testing.assert_array_equal(osc.v, fresh.v)


@pytest.mark.parametrize("cls", [VelocityVerlet, Gear5])
def test_history_restarts_for_another_dynamics_or_another_body_count(cls):
    integ = cls()
    a, b = damped(), damped()
    integ.step(a, 0.01)
    integ.step(b, 0.01)                          # same state, other object: must not reuse a's history
    assert b.evaluations == 2
    grown = Oscillator(n_bodies=3)
    integ.step(grown, 0.01)
    assert grown.evaluations == 2 and grown.q.shape == (3, 3)


def test_gear_rescales_its_history_when_dt_changes():
    osc, gear = undamped(), Gear5()
    for _ in range(100):
        gear.step(osc, 0.02)
    for _ in range(200):
        gear.step(osc, 0.01)                     # no restart, r_k *= (1/2)^k
    assert osc.evaluations == 301
    q_ex, v_ex = osc.exact(osc.t)
    error = max(np.abs(osc.q - q_ex).max(), np.abs(osc.v - v_ex).max())
    reference, ref_gear = undamped(), Gear5()
    for _ in range(200):
        ref_gear.step(reference, 0.02)
    q_ref, v_ref = reference.exact(reference.t)
    ref_error = max(np.abs(reference.q - q_ref).max(), np.abs(reference.v - v_ref).max())
    assert error < 2 * ref_error                 # as accurate as a run at the coarser step


def test_gear_corrector_coefficients_annihilate_the_spurious_history():
    # For a vanishing force, (I - c e2^T) P must have characteristic polynomial
    # lambda^(K-2) (lambda - 1)^2 (exact rational arithmetic, Faddeev-LeVerrier).
    for order, coeffs in GEAR_CORRECTOR_COEFFICIENTS.items():
        size = order + 1
        assert coeffs[2] == 1
        pascal = [[Fraction(math.comb(k, j)) for k in range(size)] for j in range(size)]
        m = [[pascal[i][j] - coeffs[i] * pascal[2][j] for j in range(size)] for i in range(size)]

        def matmul(a, b):
            return [[sum(a[i][k] * b[k][j] for k in range(size)) for j in range(size)] for i in range(size)]

        poly = [Fraction(1)]                      # coefficients of lambda^K, lambda^(K-1), ...
        mk = [[Fraction(0)] * size for _ in range(size)]
        for k in range(1, size + 1):
            mk = matmul(m, mk)
            for i in range(size):
                mk[i][i] += poly[-1]
            am = matmul(m, mk)
            poly.append(-sum(am[i][i] for i in range(size)) / k)
        assert poly == [1, -2, 1] + [0] * (size - 2), (order, poly)


def test_gear_stores_scaled_derivatives_and_reproduces_the_parabola():
    body, gear, dt = Falling(), Gear5(), 0.01
    v0 = body.v.copy()
    assert gear.scaled_derivatives is None
    for _ in range(100):
        gear.step(body, dt)
    r = gear.scaled_derivatives
    assert r.shape == (6, 3, 2)
    np.testing.assert_allclose(r[2], np.broadcast_to(body.g * dt * dt / 2, (3, 2)), rtol=1e-12)
    np.testing.assert_allclose(r[3:], 0.0, atol=1e-15)
    np.testing.assert_allclose(body.q, v0 + 0.5 * body.g, rtol=1e-12, atol=1e-13)
    gear.reset()
    assert gear.scaled_derivatives is None


def test_gear_order_and_initialize_validation():
    for bad in (2, 6, 5.0, True, "5", None):
        with pytest.raises(GranularError, match="order must be one of 3, 4, 5"):
            GearPredictorCorrector(order=bad)
    gear, osc = GearPredictorCorrector(order=4), Oscillator(n_bodies=2)
    with pytest.raises(GranularError, match="dt must be > 0"):
        gear.initialize(osc, -0.1)
    with pytest.raises(GranularError, match=r"derivatives must be an array of shape \(2, 3, 2\)"):
        gear.initialize(osc, 0.1, derivatives=np.zeros((3, 3, 2)))
    assert repr(gear) == "GearPredictorCorrector(order=4)" and repr(Gear3()) == "Gear3()"
    assert gear.name == "gear4" and gear.corrector_coefficients == (19 / 120, 0.75, 1.0, 0.5, 1 / 12)


def test_integrator_declarations():
    table = {name: (cls.accuracy_order, cls.symplectic, cls.evaluations_per_step)
             for name, cls in INTEGRATORS.items()}
    assert table == {
        "explicit-euler": (1, False, 1),
        "symplectic-euler": (1, True, 1),
        "velocity-verlet": (2, True, 1),
        "gear3": (2, False, 1),
        "gear4": (2, False, 1),
        "gear5": (2, False, 1),
    }
    assert isinstance(Oscillator(), Dynamics)


# ====================================================================== registry
def test_registry_names_and_lookup():
    assert set(INTEGRATORS) == {"explicit-euler", "symplectic-euler", "velocity-verlet", "gear3", "gear4", "gear5"}
    for name, cls in INTEGRATORS.items():
        integ = get_integrator(name)
        assert type(integ) is cls and integ.name == name
    for k in (3, 4, 5):
        assert isinstance(get_integrator(f"gear{k}"), GearPredictorCorrector)
        assert get_integrator(f"gear{k}").order == k
    verlet = VelocityVerlet()
    assert get_integrator(verlet) is verlet


def test_registry_errors():
    with pytest.raises(GranularError, match=r"unknown integrator name 'leapfrog'.*'gear5'.*'velocity-verlet'"):
        get_integrator("leapfrog")
    with pytest.raises(GranularError, match=r"got the class VelocityVerlet; pass an instance, e.g. VelocityVerlet\(\)"):
        get_integrator(VelocityVerlet)
    for bad in (None, 2, 1.5, ["gear5"]):
        with pytest.raises(GranularError, match="Integrator instance or a registry name"):
            get_integrator(bad)


# ====================================================================== Oscillator
def test_oscillator_exact_solution_solves_its_equation():
    osc = Oscillator(n_bodies=4,
                     frequency=[[1.0, 2.0, 0.0, 0.0], [1.0, 1.0, 3.0, 0.5], [0.0, 2.0, 1.0, 1.0]],
                     damping=[[0.3, 4.0, 0.0, 1.0], [2.0, 0.0, 1.0, 5.0], [0.0, 0.1, 2.0, 0.2]],
                     q0=[[1.0, -1.0, 0.5, 2.0], [0.0, 1.0, -2.0, 0.3], [1.5, 0.0, 1.0, -1.0]],
                     v0=[[0.0, 2.0, -1.0, 0.5], [1.0, -1.0, 0.0, 0.2], [3.0, 1.0, -0.5, 0.0]],
                     t0=0.5)
    # covers under-, critically (w=1, gamma=2) and overdamped, free flight and pure drag
    q, v = osc.exact(0.5)
    np.testing.assert_allclose(q, osc.q0, atol=1e-15)
    np.testing.assert_allclose(v, osc.v0, atol=1e-15)
    h = 1e-5
    for t in (0.7, 1.9, 3.2):
        (qm, vm), (q, v), (qp, vp) = osc.exact(t - h), osc.exact(t), osc.exact(t + h)
        np.testing.assert_allclose((qp - qm) / (2 * h), v, rtol=1e-8, atol=1e-9)
        np.testing.assert_allclose((vp - vm) / (2 * h), osc.acceleration(q, v, t), rtol=1e-7, atol=1e-8)


def test_oscillator_validation_and_read_only_parameters():
    with pytest.raises(GranularError, match="n_bodies must be an integer >= 1"):
        Oscillator(n_bodies=0)
    with pytest.raises(GranularError, match="frequency must be >= 0"):
        Oscillator(frequency=-1.0)
    with pytest.raises(GranularError, match=r"q0 must broadcast to shape \(3, 2\)"):
        Oscillator(n_bodies=2, q0=np.ones((2, 2)))
    with pytest.raises(GranularError, match="damping must be finite"):
        Oscillator(damping=np.nan)
    osc = Oscillator()
    with pytest.raises(ValueError):
        osc.frequency[0, 0] = 2.0
    q, v = osc.q.copy(), osc.v.copy()
    osc.acceleration(osc.q, osc.v, 0.0)
    np.testing.assert_array_equal(osc.q, q)
    np.testing.assert_array_equal(osc.v, v)


# ====================================================================== broken integrators
class ForgetsTheClock(SymplecticEuler):
    def step(self, dynamics, dt):
        super().step(dynamics, dt)
        dynamics.t -= dt


class WrongVerletCoefficient(Integrator):
    """'Verlet' with q += v dt + a dt^2 (should be a dt^2 / 2); declares order 2."""

    name, accuracy_order, symplectic = "wrong-verlet", 2, True

    def step(self, dynamics, dt):
        q, v = dynamics.q, dynamics.v
        a = np.array(dynamics.acceleration(q, v, dynamics.t))
        q += v * dt + a * dt * dt
        dynamics.t += dt
        v += 0.5 * (a + dynamics.acceleration(q, v, dynamics.t)) * dt

    evaluations_per_step = 2


class LaggedVerlet(Integrator):
    """Uses the old acceleration for both half kicks: exact under gravity, but first order."""

    name, accuracy_order, symplectic = "lagged-verlet", 2, False

    def step(self, dynamics, dt):
        q, v = dynamics.q, dynamics.v
        a = dynamics.acceleration(q, v, dynamics.t) * (0.5 * dt)
        v += a
        q += v * dt
        v += a
        dynamics.t += dt


class KeepsReturnedArray(Integrator):
    """Heun's method that keeps the first returned acceleration without copying it."""

    name, accuracy_order, symplectic, evaluations_per_step = "sloppy-heun", 2, False, 2

    def step(self, dynamics, dt):
        q, v, t = dynamics.q, dynamics.v, dynamics.t
        a1 = dynamics.acceleration(q, v, t)              # kept across the next call
        q_pred, v_pred = q + v * dt, v + a1 * dt
        a2 = dynamics.acceleration(q_pred, v_pred, t + dt)
        q += 0.5 * (v + v_pred) * dt
        v += 0.5 * (a1 + a2) * dt
        dynamics.t += dt


class ScalesReturnedArrayInPlace(SymplecticEuler):
    def step(self, dynamics, dt):
        a = dynamics.acceleration(dynamics.q, dynamics.v, dynamics.t)
        a *= dt
        dynamics.v += a
        dynamics.q += dynamics.v * dt
        dynamics.t += dt


class ReplacesArrays(SymplecticEuler):
    def step(self, dynamics, dt):
        dynamics.v = dynamics.v + dynamics.acceleration(dynamics.q, dynamics.v, dynamics.t) * dt
        dynamics.q = dynamics.q + dynamics.v * dt
        dynamics.t += dt


class ForgetfulVerlet(Integrator):
    """Caches the acceleration but neither resets it nor notices outside changes."""

    name, accuracy_order, symplectic = "forgetful-verlet", 2, True

    def __init__(self):
        self._a = None

    def step(self, dynamics, dt):
        q, v = dynamics.q, dynamics.v
        if self._a is None:
            self._a = np.array(dynamics.acceleration(q, v, dynamics.t))
        v += 0.5 * dt * self._a
        q += v * dt
        dynamics.t += dt
        self._a = np.array(dynamics.acceleration(q, v, dynamics.t))
        v += 0.5 * dt * self._a


class CountsWrong(SymplecticEuler):
    def step(self, dynamics, dt):
        dynamics.acceleration(dynamics.q, dynamics.v, dynamics.t)
        super().step(dynamics, dt)


class MovesFixedBodies(SymplecticEuler):
    def step(self, dynamics, dt):
        super().step(dynamics, dt)
        dynamics.q += 1e-3 * dt * np.sign(dynamics.q)          # a spurious drift


class MixesRows(SymplecticEuler):
    def step(self, dynamics, dt):
        a = np.array(dynamics.acceleration(dynamics.q, dynamics.v, dynamics.t))
        a[2] = a[1]                                            # theta gets the y force
        dynamics.v += a * dt
        dynamics.q += dynamics.v * dt
        dynamics.t += dt


class WrapsAngles(VelocityVerlet):
    """Keeps theta in [-pi, pi): breaks theta = theta0 + omega t (and any derivative history)."""

    def step(self, dynamics, dt):
        super().step(dynamics, dt)
        dynamics.q[2] = np.mod(dynamics.q[2] + np.pi, 2 * np.pi) - np.pi


class BadName(SymplecticEuler):
    name = ""


class FractionalOrder(SymplecticEuler):
    accuracy_order = 1.5


@pytest.mark.parametrize("broken, check", [
    (ForgetsTheClock, "time-and-in-place"),
    (ReplacesArrays, "time-and-in-place"),
    (WrongVerletCoefficient, "constant-gravity"),
    (MovesFixedBodies, "free-flight"),
    (MixesRows, "constant-gravity"),
    (WrapsAngles, "spin"),
    (KeepsReturnedArray, "returned-array"),
    (ScalesReturnedArrayInPlace, "returned-array"),
    (CountsWrong, "evaluations"),
    (ForgetfulVerlet, "reset"),
    (LaggedVerlet, "order"),
    (BadName, "attributes"),
    (FractionalOrder, "attributes"),
])
def test_conformance_suite_catches_broken_integrators(broken, check):
    with pytest.raises(AssertionError, match=rf"check_integrator \[{check}\] {broken.__name__}\(\): "):
        check_integrator(broken)


def test_conformance_messages_carry_the_numbers():
    with pytest.raises(AssertionError) as info:
        check_integrator(LaggedVerlet)
    message = str(info.value)
    assert "measured global order 1.0" in message and "dt=0.1: " in message
    with pytest.raises(AssertionError, match=r"position error is \d\.\d{3}e-\d\d"):
        check_integrator(WrongVerletCoefficient)


def test_expected_order_overrides_the_declaration():
    report = check_integrator(LaggedVerlet, expected_order=1)
    assert report["expected_order"] == 1.0 and report["declared_order"] == 2
    assert report["measured_order"] == pytest.approx(1.0, abs=0.3)


def test_check_integrator_input_errors():
    with pytest.raises(GranularError, match="Integrator instance or a zero-argument callable"):
        check_integrator(42)
    with pytest.raises(GranularError, match="returned 42"):
        check_integrator(lambda: 42)
    with pytest.raises(GranularError, match="expected_order must be > 0"):
        check_integrator(VelocityVerlet, expected_order=-1)


# ====================================================================== detect_changes
@pytest.mark.parametrize("cls", [VelocityVerlet, Gear3, GearPredictorCorrector])
def test_detect_changes_off_relies_on_reset_and_gives_identical_steps(cls):
    on, off = damped(), damped()
    a, b = cls(), cls(detect_changes=False)
    for _ in range(20):
        a.step(on, 0.02)
        b.step(off, 0.02)
    np.testing.assert_array_equal(on.q, off.q)
    np.testing.assert_array_equal(on.v, off.v)
    off.v[:, 0] = 0.0                             # not noticed without detection ...
    b.step(off, 0.02)
    assert off.evaluations == 22
    b.reset()                                     # ... so the caller resets
    b.step(off, 0.02)
    assert off.evaluations == 24
    assert "detect_changes=False" in repr(b)
    with pytest.raises(GranularError, match="detect_changes must be True or False"):
        cls(detect_changes="yes")


def test_exclusive_block_skips_change_detection_inside_and_looks_again_at_its_end():
    """Integrator.exclusive (what Simulation.run wraps its steps in): velocity Verlet trusts q, v inside
    the block after its first step, and the end of the block records them, so that a change made
    after the block discards the cached acceleration (one extra evaluation)."""
    from granular.integrators import VelocityVerlet

    class Spring:
        def __init__(self):
            self.q, self.v, self.t, self.evaluations = np.ones((3, 1)), np.zeros((3, 1)), 0.0, 0

        def acceleration(self, q, v, t):
            self.evaluations += 1
            return -q

    body, integ = Spring(), VelocityVerlet()
    with integ.exclusive(body):
        integ.step(body, 0.01)
        assert body.evaluations == 2                       # the start: a(q0) and a(q1)
        integ.step(body, 0.01)
        assert body.evaluations == 3 and integ._trusted
    assert not integ._trusted and "_exclusive" not in integ.history_dict()
    integ.step(body, 0.01)
    assert body.evaluations == 4                           # nothing changed: the cache is reused
    body.q[0, 0] += 0.1                                    # an outside change after the block
    integ.step(body, 0.01)
    assert body.evaluations == 6                           # noticed: a(q) afresh, then a(q_{n+1})


def test_history_dict_round_trip_continues_bit_identically():
    """Integrator.history_dict / load_history_dict: what a checkpoint stores of the integrator."""
    from granular.integrators import Gear5, VelocityVerlet

    class Spring:
        def __init__(self):
            self.q, self.v, self.t = np.array([[1.0], [0.5], [0.0]]), np.zeros((3, 1)), 0.0

        def acceleration(self, q, v, t):
            return -q - 0.1 * v

    for make in (VelocityVerlet, Gear5):
        a, integ_a = Spring(), make()
        for _ in range(5):
            integ_a.step(a, 0.01)
        b, integ_b = Spring(), make()
        b.q[...], b.v[...], b.t = a.q, a.v, a.t
        integ_b.load_history_dict(integ_a.history_dict(), b)
        for _ in range(5):
            integ_a.step(a, 0.01)
            integ_b.step(b, 0.01)
        assert np.array_equal(a.q, b.q) and np.array_equal(a.v, b.v), make.__name__
