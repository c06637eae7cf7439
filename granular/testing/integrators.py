r"""Conformance checks for time integrators, a test oscillator, and an order-of-accuracy meter.

Any :class:`~granular.integrators.base.Integrator` -- ours or yours -- should
pass :func:`check_integrator` (the idea is scikit-learn's ``check_estimator``:
one public suite that every plug-in runs from its own tests). Each check
builds a tiny :class:`~granular.integrators.base.Dynamics` whose exact
solution is known and raises :class:`AssertionError` naming the check, the
integrator and the numbers when the integrator gets it wrong:

====================  =====================================================================
check                 what must hold
====================  =====================================================================
attributes            ``name`` (str), ``accuracy_order`` (int >= 1), ``symplectic`` (bool),
                      ``evaluations_per_step`` (int >= 1)
time-and-in-place     ``dynamics.t`` grows by exactly ``dt`` per step; ``q`` and ``v`` are
                      updated in place (same array objects, shape ``(3, n)``)
free-flight           zero force: ``q(t) = q0 + v0 t`` and ``v = v0`` to rounding, angles included
constant-gravity      order >= 2: the parabola ``q0 + v0 t + g t^2/2`` is exact to rounding;
                      order 1: the error is at most ``|g| t dt`` and halves with ``dt``
spin                  a torque-free body keeps its angular velocity exactly (to rounding)
                      while its centre oscillates
fixed-bodies          bodies with zero velocity and zero acceleration never move (bitwise)
returned-array        the integrator neither modifies the array returned by ``acceleration``
                      nor relies on it after the next call (it may be a reused buffer)
evaluations           ``acceleration`` is called ``evaluations_per_step`` times per step
reset                 after ``reset()`` the integrator behaves exactly like a new one
order                 the global order measured on harmonic oscillators (error at a fixed
                      time, four step sizes a factor 2 apart) is the declared
                      ``accuracy_order`` +- 0.3
====================  =====================================================================

Example
-------
>>> from granular.integrators import SymplecticEuler
>>> from granular.testing.integrators import check_integrator
>>> report = check_integrator(SymplecticEuler)
>>> report["integrator"], round(report["measured_order"], 1)
('SymplecticEuler()', 1.0)

A method that forgets to advance the clock is caught:

>>> class Sloppy(SymplecticEuler):
...     def step(self, dynamics, dt):
...         super().step(dynamics, dt)
...         dynamics.t -= dt
>>> check_integrator(Sloppy)
Traceback (most recent call last):
    ...
AssertionError: check_integrator [time-and-in-place] Sloppy(): dynamics.t must advance by exactly dt per step...
"""

from __future__ import annotations

import math
from numbers import Integral

import numpy as np

from ..errors import GranularError, SimulationDiverged, check_array, check_choice, check_positive
from ..integrators.base import Integrator
from ..integrators.oscillator import Oscillator

__all__ = ["Oscillator", "check_integrator", "measure_order"]

_EPS = np.finfo(np.float64).eps


# ====================================================================== test dynamics
class _ReusedBufferOscillator(Oscillator):
    """An Oscillator whose acceleration is written into one buffer and returned read-only.

    The returned array is a non-contiguous ``(3, n)`` view that the next call
    overwrites: an integrator that keeps it must copy it, one that writes into
    it fails loudly.
    """

    def __init__(self, *args, **kwargs) -> None:
        super().__init__(*args, **kwargs)
        self._buffer = np.empty(self._shape[::-1])          # (n, 3): .T is a (3, n) F-ordered view

    def acceleration(self, q, v, t):
        self.evaluations += 1
        out = self._buffer.T
        np.multiply(self._w2, q, out=out)
        np.negative(out, out=out)
        if self._damped:
            out -= self._damping * v
        view = out.view()
        view.flags.writeable = False
        return view


class _ConstantAcceleration:
    """Bodies under a constant acceleration ``g`` (3, n): ``q = q0 + v0 tau + g tau^2 / 2``."""

    def __init__(self, q0, v0, g, t0=0.0) -> None:
        self.q = np.array(q0, dtype=np.float64)
        self.v = np.array(v0, dtype=np.float64)
        self.g = np.broadcast_to(np.asarray(g, dtype=np.float64), self.q.shape).copy()
        self.t = float(t0)
        self.q0, self.v0, self.t0 = self.q.copy(), self.v.copy(), self.t

    def acceleration(self, q, v, t):
        return self.g.copy()

    def exact(self, t):
        tau = t - self.t0
        return self.q0 + self.v0 * tau + 0.5 * self.g * tau * tau, self.v0 + self.g * tau


# ====================================================================== helpers
def _as_factory(owner: str, integrator):
    """Return ``(factory, label)``; ``factory()`` gives a fresh (or freshly reset) integrator."""
    if isinstance(integrator, Integrator):
        def factory():
            integrator.reset()
            return integrator
        return factory, repr(integrator)
    if callable(integrator):
        def factory():
            made = integrator()
            if not isinstance(made, Integrator):
                raise GranularError(
                    f"{owner}: integrator must be an Integrator instance or a zero-argument callable "
                    f"returning one (e.g. the class), but {integrator!r} returned {made!r}; subclass "
                    f"granular.integrators.Integrator")
            return made
        return factory, repr(factory())
    raise GranularError(
        f"{owner}: integrator must be an Integrator instance or a zero-argument callable returning "
        f"one (e.g. the class VelocityVerlet), got {integrator!r}; pass e.g. VelocityVerlet or "
        f"VelocityVerlet()")


def _run(integrator: Integrator, dynamics, dt: float, steps: int) -> None:
    for _ in range(steps):
        integrator.step(dynamics, dt)


def _rounding_tol(steps: int, *scales) -> float:
    """Tolerance for 'exact to rounding': generous multiple of the accumulated ulps."""
    return 64.0 * steps * _EPS * max(1.0, *(float(np.max(np.abs(s))) for s in scales))


class _Failure:
    def __init__(self, label: str) -> None:
        self.label = label

    def __call__(self, check: str, message: str) -> AssertionError:
        return AssertionError(f"check_integrator [{check}] {self.label}: {message}")


def _order_problem():
    """Six undamped oscillators with unrelated frequencies and generic initial conditions."""
    return Oscillator(n_bodies=2, frequency=[[1.0, 1.3], [0.7, 1.6], [1.1, 0.9]],
                      q0=[[1.0, -0.5], [0.3, 0.8], [-0.6, 0.2]],
                      v0=[[0.4, 0.9], [-0.7, 0.1], [0.5, -1.2]])


def _damped_problem(q0=None, v0=None, t0=0.3):
    q0 = [[1.0, -0.5, 0.2], [0.3, 0.8, -1.0], [-0.6, 0.2, 2.0]] if q0 is None else q0
    v0 = [[0.4, 0.9, 0.0], [-0.7, 0.1, 1.5], [0.5, -1.2, 3.0]] if v0 is None else v0
    return Oscillator(n_bodies=3, frequency=[[1.0, 1.3, 0.5], [0.7, 1.6, 2.0], [1.1, 0.0, 0.9]],
                      damping=[[0.2], [0.5], [0.1]], q0=q0, v0=v0, t0=t0)


# ====================================================================== the checks
def _check_attributes(make, fail) -> Integrator:
    integ = make()
    name = getattr(integ, "name", None)
    if not isinstance(name, str) or not name:
        raise fail("attributes", f"name must be a non-empty str (the registry name), got {name!r}")
    for attr in ("accuracy_order", "evaluations_per_step"):
        value = getattr(integ, attr, None)
        if isinstance(value, bool) or not isinstance(value, Integral) or value < 1:
            raise fail("attributes", f"{attr} must be an int >= 1, got {value!r}")
    symplectic = getattr(integ, "symplectic", None)
    if not isinstance(symplectic, (bool, np.bool_)):
        raise fail("attributes", f"symplectic must be a bool, got {symplectic!r}")
    return integ


def _check_time_and_in_place(make, fail) -> None:
    osc = _damped_problem(t0=0.1)
    integ = make()
    q_obj, v_obj, dt = osc.q, osc.v, 0.01
    for i in range(50):
        t_before = osc.t
        integ.step(osc, dt)
        if osc.t != t_before + dt:
            raise fail("time-and-in-place",
                       f"dynamics.t must advance by exactly dt per step (dynamics.t += dt); at step {i} "
                       f"it went from {t_before!r} to {osc.t!r} with dt={dt!r}")
        if osc.q is not q_obj or osc.v is not v_obj:
            raise fail("time-and-in-place",
                       "dynamics.q and dynamics.v must be updated in place (q += ..., q[...] = ...), "
                       "not replaced by new arrays: other objects hold views of them")
    if osc.q.shape != (3, 3) or osc.v.shape != (3, 3):
        raise fail("time-and-in-place", f"q and v must keep shape (3, n); got {osc.q.shape}, {osc.v.shape}")
    if not (np.all(np.isfinite(osc.q)) and np.all(np.isfinite(osc.v))):
        raise fail("time-and-in-place", "the state became NaN/inf on a gentle damped oscillator at dt=0.01")


def _check_free_flight(make, fail) -> None:
    q0 = [[0.3, -1.2, 2.5, 0.0], [1.1, 0.4, -0.7, 5.0], [0.0, 1.0, -2.0, 3.0]]
    v0 = [[1.5, -0.25, 0.0, 2.0], [-0.5, 0.75, 3.0, 0.0], [2.0, -4.0, 0.5, 0.0]]
    body = _ConstantAcceleration(q0, v0, g=0.0, t0=0.5)
    dt, steps = 1.0 / 64.0, 64
    _run(make(), body, dt, steps)
    q_ex, v_ex = body.exact(body.t0 + steps * dt)
    err_q, err_v = np.abs(body.q - q_ex).max(), np.abs(body.v - v_ex).max()
    tol = _rounding_tol(steps, q_ex, body.v0 * steps * dt)
    if not (err_q <= tol and err_v <= tol):
        raise fail("free-flight",
                   f"with zero force q(t) = q0 + v0 t and v = v0 must hold to rounding (angles included); "
                   f"after {steps} steps of dt={dt} the position error is {err_q:.3e} and the velocity "
                   f"error {err_v:.3e} (tolerance {tol:.1e})")


def _check_constant_gravity(make, fail, order: float) -> None:
    q0 = [[0.0, 1.0, -2.0], [10.0, 0.0, 5.0], [0.0, 0.5, 1.0]]
    v0 = [[1.0, -2.0, 0.0], [3.0, 0.0, -1.0], [0.5, 0.0, -2.0]]
    g = [[0.5], [-9.81], [2.0]]                     # gravity in y, a push in x, a constant torque
    g_max, t_span = 9.81, 1.0
    errors = []
    for steps in (32, 64, 128):
        body = _ConstantAcceleration(q0, v0, g=g)
        dt = t_span / steps
        _run(make(), body, dt, steps)
        q_ex, v_ex = body.exact(t_span)
        tol = _rounding_tol(steps, q_ex, v_ex)
        errors.append((dt, np.abs(body.q - q_ex).max(), np.abs(body.v - v_ex).max(), tol))
        if order >= 1.5:
            break
    if order >= 1.5:
        dt, eq, ev, tol = errors[0]
        if not (eq <= tol and ev <= tol):
            raise fail("constant-gravity",
                       f"a method of order {order:g} must reproduce the parabola q0 + v0 t + g t^2/2 (and "
                       f"v0 + g t) to rounding; after {round(t_span / dt)} steps of dt={dt} the position "
                       f"error is {eq:.3e} and the velocity error {ev:.3e} (tolerance {tol:.1e})")
        return
    for label, column in (("position", 1), ("velocity", 2)):
        errs = [e[column] for e in errors]
        tols = [e[3] for e in errors]
        if all(e <= t for e, t in zip(errs, tols)):
            continue                                   # exact: fine for a first-order method too
        ratios = [errs[i] / errs[i + 1] if errs[i + 1] > 0 else math.inf for i in range(2)]
        bound = [g_max * t_span * e[0] for e in errors]
        if not (all(1.6 <= r <= 2.5 for r in ratios) and all(e <= b for e, b in zip(errs, bound))):
            raise fail("constant-gravity",
                       f"a first-order method's {label} error under constant acceleration must be at most "
                       f"|g| t dt and halve with dt; at dt = 1/32, 1/64, 1/128 the errors are "
                       f"{', '.join(f'{e:.3e}' for e in errs)} (ratios {', '.join(f'{r:.2f}' for r in ratios)}, "
                       f"bounds {', '.join(f'{b:.3e}' for b in bound)})")


def _check_spin(make, fail) -> None:
    omega0 = np.array([3.0, -1.5, 0.25, 10.0])
    osc = Oscillator(n_bodies=4, frequency=[[1.2], [0.8], [0.0]],
                     q0=[[1.0, 0.0, -0.5, 2.0], [0.0, 1.0, 0.5, -1.0], [0.0, 1.0, -2.0, 0.5]],
                     v0=np.vstack([[0.3, -0.2, 0.0, 1.0], [0.0, 0.4, -0.6, 0.0], omega0]))
    dt, steps = 1.0 / 64.0, 128
    _run(make(), osc, dt, steps)
    theta_ex = osc.q0[2] + omega0 * steps * dt
    err_w = np.abs(osc.v[2] - omega0).max()
    err_th = np.abs(osc.q[2] - theta_ex).max()
    tol = _rounding_tol(steps, theta_ex, omega0)
    if not (err_w <= tol and err_th <= tol):
        raise fail("spin",
                   f"a torque-free body must keep its angular velocity and turn uniformly while its centre "
                   f"oscillates; after {steps} steps of dt={dt} omega drifted by {err_w:.3e} and theta by "
                   f"{err_th:.3e} (tolerance {tol:.1e}); are rows of q/v mixed up, or angles wrapped?")


def _check_fixed_bodies(make, fail) -> None:
    fixed = np.array([True, False, False, True, False, True])
    osc = Oscillator(n_bodies=6, frequency=np.where(fixed, 0.0, 1.3)[None, :],
                     q0=[[0.5, 1.0, -1.0, 2.0, 0.0, -3.0], [1.5, 0.0, 0.5, -2.0, 1.0, 4.0],
                         [0.25, 0.0, 1.0, -1.0, 2.0, 3.0]],
                     v0=np.where(fixed, 0.0, 0.7)[None, :] * np.ones((3, 1)))
    _run(make(), osc, 0.05, 100)
    moved = np.nonzero(np.any(osc.q[:, fixed] != osc.q0[:, fixed], axis=0)
                       | np.any(osc.v[:, fixed] != 0.0, axis=0))[0]
    if moved.size:
        j = np.nonzero(fixed)[0][moved[0]]
        raise fail("fixed-bodies",
                   f"a body with zero velocity and zero acceleration must never move; body {j} went from "
                   f"q={osc.q0[:, j].tolist()} to q={osc.q[:, j].tolist()}, v={osc.v[:, j].tolist()} in 100 "
                   f"steps of dt=0.05")
    if not np.all(np.isfinite(osc.q)):
        raise fail("fixed-bodies", "the moving bodies became NaN/inf at w dt = 0.065")


def _check_returned_array(make, fail) -> None:
    kwargs = dict(n_bodies=3, frequency=[[1.0, 1.3, 0.5], [0.7, 1.6, 2.0], [1.1, 0.0, 0.9]],
                  damping=0.3, q0=[[1.0, -0.5, 0.2], [0.3, 0.8, -1.0], [-0.6, 0.2, 2.0]],
                  v0=[[0.4, 0.9, 0.0], [-0.7, 0.1, 1.5], [0.5, -1.2, 3.0]])
    fresh, reused = Oscillator(**kwargs), _ReusedBufferOscillator(**kwargs)
    dt, steps = 0.05, 30
    _run(make(), fresh, dt, steps)
    try:
        _run(make(), reused, dt, steps)
    except ValueError as err:
        if "read-only" not in str(err):
            raise
        raise fail("returned-array",
                   f"the integrator wrote into the array returned by acceleration() ({err}); treat it as "
                   f"read-only and scale it into your own buffer (np.multiply(a, dt, out=tmp))") from None
    diff = max(np.abs(fresh.q - reused.q).max(), np.abs(fresh.v - reused.v).max())
    tol = 1e-12 * max(1.0, np.abs(fresh.q).max(), np.abs(fresh.v).max())
    if not diff <= tol:
        raise fail("returned-array",
                   f"the result changes by {diff:.3e} when acceleration() returns a buffer it overwrites "
                   f"on the next call (tolerance {tol:.1e}): the integrator keeps a reference to a returned "
                   f"array; copy what you keep (np.copyto(self._a, a))")


def _check_evaluations(make, fail, declared: int) -> None:
    osc = _damped_problem()
    integ = make()
    integ.step(osc, 0.02)                         # a start-up step may cost more
    before, steps = osc.evaluations, 20
    _run(integ, osc, 0.02, steps)
    calls = osc.evaluations - before
    if calls != steps * declared:
        raise fail("evaluations",
                   f"declares evaluations_per_step={declared} but called acceleration() {calls} times in "
                   f"{steps} steps ({calls / steps:g} per step); declare the true count (work-precision "
                   f"charts use it)")


def _check_reset(make, fail) -> None:
    dt, steps = 0.02, 10

    def trajectory(integ, osc):
        out = []
        for _ in range(steps):
            integ.step(osc, dt)
            out.append(np.concatenate([osc.q.ravel(), osc.v.ravel(), [osc.t]]))
        return np.array(out)

    start = _damped_problem()
    integ = make()
    integ.reset()                                 # reset before any step must be harmless
    first = trajectory(integ, start)

    other = _damped_problem(q0=-0.5, v0=2.0, t0=7.0)
    _run(integ, other, dt, 7)                     # build up some history on another state ...
    other.q[...] = start.q0                       # ... then move that same object back to the start
    other.v[...] = start.v0
    other.t = start.t0
    integ.reset()
    again = trajectory(integ, other)
    diff = np.abs(again - first).max()
    tol = 1e-12 * max(1.0, np.abs(first).max())
    if not diff <= tol:
        raise fail("reset",
                   f"after reset() the integrator must behave like a new one; restarting from the same "
                   f"state gave trajectories that differ by {diff:.3e} within {steps} steps (tolerance "
                   f"{tol:.1e}): clear every cached acceleration/derivative in reset()")


def _check_order(make, fail, order: float) -> float:
    t_end = 4.0
    w_max = 1.6
    w_dt = min(0.5, max(0.16, 8.0 * 10.0 ** (-10.0 / order)))     # keep errors above rounding
    base = math.ceil(t_end * w_max / w_dt)
    dts = [t_end / (base * 2 ** k) for k in range(4)]
    try:
        measured, errors = measure_order(make, _order_problem, dts, t_end, return_errors=True)
    except SimulationDiverged as err:
        raise fail("order", f"the oscillator run diverged: {err}") from None
    if not abs(measured - order) <= 0.3:
        table = ", ".join(f"dt={dt:.4g}: {e:.3e}" for dt, e in zip(dts, errors))
        raise fail("order",
                   f"measured global order {measured:.2f} on x'' = -w^2 x (w up to {w_max}, error in q and v "
                   f"at t={t_end}) but {order:g} is expected (+-0.3); errors {table}. Declare the order you "
                   f"measure, or pass expected_order= if this problem is special for your method")
    return measured


def check_integrator(integrator, *, expected_order=None) -> dict:
    r"""Run the conformance suite on an integrator; raise :class:`AssertionError` on the first failure.

    The checks, in the order they run, are listed in the module docstring:
    attributes, time-and-in-place, free-flight, constant-gravity, spin,
    fixed-bodies, returned-array, evaluations, reset, order. Together they
    take well under a second for a one-evaluation method.

    Parameters
    ----------
    integrator : Integrator or callable
        An instance (it is :meth:`~granular.integrators.base.Integrator.reset`
        before each check) or a zero-argument callable returning a new
        instance, such as the class itself.
    expected_order : float, optional
        Global order the ``order`` check compares the measurement with, and
        that selects the ``constant-gravity`` expectation (exact to rounding
        for orders >= 1.5, first-order convergence below).
        Default: the integrator's declared ``accuracy_order``. Pass it only
        when the harmonic oscillator is a special case for your method (e.g.
        it super-converges on linear problems), and say why in your tests.

    Returns
    -------
    dict
        ``{"integrator": repr, "declared_order": int, "expected_order": float,
        "measured_order": float, "checks": [names of the checks passed]}``.

    Raises
    ------
    AssertionError
        ``check_integrator [<check>] <integrator>: <what must hold, the numbers>``.
    GranularError
        If ``integrator`` is neither an Integrator nor a factory of one, or
        ``expected_order`` is not a positive number.

    Example
    -------
    >>> from granular.integrators import GearPredictorCorrector
    >>> from granular.testing.integrators import check_integrator
    >>> report = check_integrator(GearPredictorCorrector(order=5))
    >>> report["declared_order"], round(report["measured_order"], 1)
    (2, 2.0)
    >>> report["checks"][:3]
    ['attributes', 'time-and-in-place', 'free-flight']
    """
    make, label = _as_factory("check_integrator", integrator)
    if expected_order is not None:
        expected_order = check_positive("check_integrator", "expected_order", expected_order,
                                        fix="pass the global order of accuracy you expect, e.g. 2")
    fail = _Failure(label)
    done = []
    declared = _check_attributes(make, fail)
    done.append("attributes")
    order = float(declared.accuracy_order if expected_order is None else expected_order)
    _check_time_and_in_place(make, fail)
    done.append("time-and-in-place")
    _check_free_flight(make, fail)
    done.append("free-flight")
    _check_constant_gravity(make, fail, order)
    done.append("constant-gravity")
    _check_spin(make, fail)
    done.append("spin")
    _check_fixed_bodies(make, fail)
    done.append("fixed-bodies")
    _check_returned_array(make, fail)
    done.append("returned-array")
    _check_evaluations(make, fail, int(declared.evaluations_per_step))
    done.append("evaluations")
    _check_reset(make, fail)
    done.append("reset")
    measured = _check_order(make, fail, order)
    done.append("order")
    return {"integrator": label, "declared_order": int(declared.accuracy_order),
            "expected_order": order, "measured_order": measured, "checks": done}


# ====================================================================== order meter
def measure_order(integrator, dynamics_factory, dts, t_end, *, quantity: str = "both",
                  return_errors: bool = False):
    r"""Measure the global order of accuracy ``p`` in ``error ~ C dt**p``.

    For each step size ``dt`` in ``dts`` a fresh dynamics from
    ``dynamics_factory()`` is advanced ``t_end / dt`` steps (a whole number)
    by a fresh (or freshly reset) integrator, and the error at the final time
    is taken against

    * ``dynamics.exact(t)`` -> ``(q, v)`` if the dynamics has it (as
      :class:`Oscillator` does): :math:`e(\Delta t) = \lVert x_{\Delta t} - x_\text{exact}\rVert_\infty`;
    * otherwise the next-smaller step ("self-convergence", needs a constant
      ratio between successive ``dts``):
      :math:`e(\Delta t_i) = \lVert x_{\Delta t_i} - x_{\Delta t_{i+1}}\rVert_\infty`,
      which scales with the same power.

    The order is the least-squares slope of :math:`\log e` against
    :math:`\log \Delta t`. Choose ``dts`` in the asymptotic range: small
    enough that the slope is steady, large enough that errors stay well above
    rounding (about ``1e-12`` relative).

    Parameters
    ----------
    integrator : Integrator or callable
        An instance (reset before each run) or a zero-argument factory.
    dynamics_factory : callable
        Zero-argument callable returning a new Dynamics in its initial state.
    dts : (m,) array_like
        Positive step sizes, ``m >= 2`` (``m >= 3`` without ``exact``).
    t_end : float
        Duration of each run [time]; each ``t_end / dt`` must be an integer.
    quantity : {"both", "q", "v"}, default "both"
        Error in ``q``, in ``v``, or the larger of the two (in their own units).
    return_errors : bool, default False
        Also return the errors, shape ``(m,)`` (``(m - 1,)`` for self-convergence).

    Returns
    -------
    float or (float, ndarray)
        The slope; ``inf`` if some run is exact (zero error).

    Raises
    ------
    GranularError
        For invalid arguments.
    SimulationDiverged
        If a run produced NaN or inf.

    Example
    -------
    >>> from granular.integrators import VelocityVerlet, ExplicitEuler
    >>> from granular.testing.integrators import Oscillator, measure_order
    >>> dts = [0.1, 0.05, 0.025, 0.0125]
    >>> round(measure_order(VelocityVerlet, Oscillator, dts, t_end=2.0), 2)
    2.0
    >>> damped = lambda: Oscillator(frequency=1.0, damping=0.5, v0=0.3)
    >>> round(measure_order(VelocityVerlet, damped, dts, t_end=2.0), 1)     # half-step velocity
    1.0
    >>> round(measure_order(ExplicitEuler, damped, dts, t_end=2.0, quantity="q"), 1)
    1.0
    """
    owner = "measure_order"
    make, _ = _as_factory(owner, integrator)
    if not callable(dynamics_factory):
        raise GranularError(
            f"{owner}: dynamics_factory must be a zero-argument callable returning a new Dynamics, got "
            f"{dynamics_factory!r}; pass e.g. Oscillator or lambda: Oscillator(damping=0.1)")
    dts = check_array(owner, "dts", dts, (None,), positive=True, fix="pass a list of positive step sizes")
    if dts.size < 2:
        raise GranularError(f"{owner}: dts must hold at least 2 step sizes, got {dts.tolist()}; halve dt a few times")
    t_end = check_positive(owner, "t_end", t_end, fix="pass a positive duration")
    steps = np.rint(t_end / dts)
    if np.any(steps < 1) or np.any(np.abs(steps * dts - t_end) > 1e-9 * t_end):
        raise GranularError(
            f"{owner}: t_end / dt must be a whole number of steps for every dt, got t_end={t_end!r} and "
            f"dts={dts.tolist()}; use dts = t_end / N for integers N")
    check_choice(owner, "quantity", quantity, ("both", "q", "v"))

    finals, exact = [], None
    for dt, n in zip(dts, steps.astype(int)):
        dynamics = dynamics_factory()
        t_start = dynamics.t
        exact = getattr(dynamics, "exact", None)
        integ = make()
        for _ in range(n):
            integ.step(dynamics, float(dt))
        q, v = np.array(dynamics.q, dtype=float), np.array(dynamics.v, dtype=float)
        if not (np.all(np.isfinite(q)) and np.all(np.isfinite(v))):
            raise SimulationDiverged(
                f"{owner}: the run with dt={dt:g} produced NaN/inf within {n} steps; use smaller dts")
        finals.append((q, v, t_start + t_end, exact))

    def norm(dq, dv):
        eq, ev = float(np.abs(dq).max(initial=0.0)), float(np.abs(dv).max(initial=0.0))
        return {"both": max(eq, ev), "q": eq, "v": ev}[quantity]

    if exact is not None:
        errors = []
        for q, v, t, ex in finals:
            q_ex, v_ex = ex(t)
            errors.append(norm(q - q_ex, v - v_ex))
        used = dts
    else:
        ratios = dts[1:] / dts[:-1]
        if dts.size < 3 or np.any(np.abs(ratios / ratios[0] - 1) > 1e-9):
            raise GranularError(
                f"{owner}: without dynamics.exact(t) the order is measured by self-convergence, which "
                f"needs at least 3 dts in constant ratio, got {dts.tolist()}; use e.g. dt0 / 2**k")
        errors = [norm(a[0] - b[0], a[1] - b[1]) for a, b in zip(finals[:-1], finals[1:])]
        used = dts[:-1]
    errors = np.array(errors)
    if np.any(errors == 0):
        slope = math.inf
    else:
        slope = float(np.polyfit(np.log(used), np.log(errors), 1)[0])
    return (slope, errors) if return_errors else slope
