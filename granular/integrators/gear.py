r"""Gear's predictor-corrector for second-order equations of motion (the paper's integrator).

The method carries, for every degree of freedom, the position and its first
``order`` time derivatives, *scaled* by the time step (Nordsieck form):

.. math::

    r_k = \frac{\Delta t^k}{k!}\,\frac{d^k q}{dt^k}, \qquad k = 0, 1, \dots, K-1,
    \qquad K = \text{order} + 1,

so :math:`r_0 = q`, :math:`r_1 = v\,\Delta t`, :math:`r_2 = a\,\Delta t^2/2`,
each an array of shape ``(3, n)`` (stored together as ``(K, 3, n)``). One
step is

1. **Predict** by a Taylor series, which in scaled variables is the Pascal
   triangle: :math:`r_j^p = \sum_{k \ge j} \binom{k}{j} r_k`
   (one matrix product ``P @ r`` with :math:`P_{jk} = \binom{k}{j}`).
2. **Evaluate** the acceleration once at the predicted state,
   :math:`a = a(r_0^p,\ r_1^p/\Delta t,\ t + \Delta t)` (a simulation with periodic
   boundaries, ``dynamics.boundary``, wraps the predicted positions there by whole box lengths; the
   wrapped :math:`r_0^p` is taken back from ``dynamics.q``).
3. **Correct** every derivative with the error signal
   :math:`\Delta = a\,\Delta t^2/2 - r_2^p`:
   :math:`r_k = r_k^p + c_k\,\Delta`.

Gear's corrector coefficients for second-order equations (C. W. Gear,
*Numerical Initial Value Problems in Ordinary Differential Equations*,
Prentice-Hall 1971; tabulated in M. P. Allen & D. J. Tildesley, *Computer
Simulation of Liquids*, Oxford 1987, sec. 3.2 and appendix E, whose Fiche F.2
uses the 5-value set; also T. Pöschel & T. Schwager, *Computational Granular
Dynamics*, Springer 2005):

=======  ==============  ===========================================================
order    stored values   :math:`c_0, c_1, \dots, c_{K-1}`
=======  ==============  ===========================================================
3        4               1/6, 5/6, 1, 1/3
4        5               19/120, 3/4, 1, 1/2, 1/12
5        6               3/20, 251/360, 1, 11/18, 1/6, 1/60
=======  ==============  ===========================================================

Where they come from (checked exactly in ``tests/test_integrators.py``):
:math:`c_2 = 1` makes the stored acceleration equal the evaluated one, and
:math:`c_1, c_3, \dots` are chosen so that for a vanishing force the one-step
matrix :math:`M = (I - c\,e_2^T)\,P` has characteristic polynomial
:math:`\lambda^{K-2}(\lambda - 1)^2`: the two physical modes (position and
velocity) are kept and every spurious component of the derivative history is
annihilated as fast as possible. :math:`c_0` (which does not enter that
polynomial) is chosen for accuracy of the position. Some references quote
:math:`c_0 = 3/16` instead of 3/20 for the 6-value method with velocity-
dependent forces; on the damped oscillator (started from exact derivatives)
we measured the same global order with either value (5.1), so Gear's 3/20
is used.

Example
-------
>>> from granular.integrators import GearPredictorCorrector
>>> from granular.testing.integrators import Oscillator
>>> osc, gear = Oscillator(frequency=1.0, damping=0.1), GearPredictorCorrector(order=5)
>>> for _ in range(500):
...     gear.step(osc, 0.01)
>>> q_exact, v_exact = osc.exact(osc.t)
>>> bool(abs(osc.q - q_exact).max() < 1e-6)
True
"""

from __future__ import annotations

import math
from fractions import Fraction
from numbers import Integral

import numpy as np

from ..errors import GranularError, check_array, check_positive
from .base import Dynamics, Integrator, KernelScheme
from .explicit import _check_flag

__all__ = ["GEAR_CORRECTOR_COEFFICIENTS", "GearPredictorCorrector", "Gear3", "Gear4", "Gear5"]

#: Gear's corrector coefficients for second-order ODEs, keyed by ``order``
#: (the highest derivative kept; ``order + 1`` stored values).
GEAR_CORRECTOR_COEFFICIENTS: dict[int, tuple[Fraction, ...]] = {
    3: (Fraction(1, 6), Fraction(5, 6), Fraction(1), Fraction(1, 3)),
    4: (Fraction(19, 120), Fraction(3, 4), Fraction(1), Fraction(1, 2), Fraction(1, 12)),
    5: (Fraction(3, 20), Fraction(251, 360), Fraction(1), Fraction(11, 18), Fraction(1, 6),
        Fraction(1, 60)),
}

# Largest w*dt for which no root of the one-step matrix on x'' = -w^2 x other than
# the principal pair leaves the unit circle (bisection on the exact amplification
# matrix; reproduced from the implementation in tests/test_integrators.py).
_STABILITY_LIMIT = {3: math.sqrt(2.0), 4: 1.1065666703449775, 5: 0.8401680504168062}


def _pascal(size: int) -> np.ndarray:
    """Upper-triangular Pascal matrix ``P[j, k] = binomial(k, j)``, shape ``(size, size)``."""
    return np.array([[math.comb(k, j) for k in range(size)] for j in range(size)], dtype=np.float64)


class GearPredictorCorrector(Integrator):
    r"""Gear predictor-corrector of order 3, 4 or 5 for :math:`\ddot q = a(q, \dot q, t)`.

    See the module docstring for the predictor (Pascal triangle), the single
    evaluation at the predicted position *and predicted velocity*
    :math:`r_1^p/\Delta t`, and the corrector coefficients.

    Parameters
    ----------
    order : {3, 4, 5}, default 5
        Highest time derivative of ``q`` kept. ``order + 1`` scaled derivative
        arrays :math:`r_0 \dots r_{order}` of shape ``(3, n)`` are stored, i.e.
        the 4-, 5- and 6-value methods. ``order=5`` is the method of the paper.
    detect_changes : bool, default True
        Compare ``q`` and ``v`` with the values left by the previous step and
        restart the history if they differ (see below; one ``O(n)`` copy and
        two comparisons per step). With False only the dynamics object, the
        number of bodies and ``t`` are compared, and the caller must call
        :meth:`reset` after changing ``q`` or ``v``.

    Start-up and measured accuracy
    ------------------------------
    On the first step (and after :meth:`reset` or a detected outside change
    of the state, see below) the history is started from what the state
    knows: :math:`r_0 = q`, :math:`r_1 = v\,\Delta t`,
    :math:`r_2 = a(q, v, t)\,\Delta t^2/2`, and the higher derivatives
    :math:`r_3 \dots` set to **zero**. The true :math:`r_3` is
    :math:`\dddot q\,\Delta t^3/6`, so the start leaves an :math:`O(\Delta t^3)`
    error in the history; the corrector damps its spurious part within a few
    steps but a fraction lands in the persistent velocity mode, an
    :math:`O(\Delta t^3)` error in :math:`r_1 = v\Delta t`, i.e.
    :math:`O(\Delta t^2)` in :math:`v` and then in :math:`q`. The observed
    **global order is therefore 2 for order 3, 4 and 5 alike**, which is the
    declared ``accuracy_order``. Measured with ``measure_order`` (six
    oscillators with :math:`\omega \in [0.7, 1.6]`, generic initial
    conditions, largest error in ``q`` or ``v`` at :math:`t = 4`,
    :math:`\Delta t = 0.1, 0.05, 0.025, 0.0125`; damped: :math:`\gamma = 0.3`;
    all numbers are asserted in ``tests/test_integrators.py``):

    ===============  ==========  ==========  ==========================================
    method           undamped    damped      started from exact derivatives (und./d.)
    ===============  ==========  ==========  ==========================================
    gear3            1.99        2.12        3.3 / 3.1
    gear4            2.00        2.03        4.9 / 4.1
    gear5            2.00        2.00        5.4 / 5.1
    velocity Verlet  2.00        1.05        --
    ===============  ==========  ==========  ==========================================

    With the zero start the errors of gear3, gear4 and gear5 are nearly equal
    (the start-up error dominates), and about 10 times smaller than velocity
    Verlet's at the same step on the undamped problem (8.6e-4 against 8.3e-3 at
    :math:`\Delta t = 0.1`; 70 times smaller with damping). Exact higher
    derivatives can be supplied with :meth:`initialize` (last column). In DEM
    the point is mostly academic: contact forces are not smooth at first touch
    (a dashpot force jumps, a spring force has a kink), so each new contact
    corrupts the stored higher derivatives just as a start-up does.

    Stability on the undamped oscillator
    ------------------------------------
    For :math:`\ddot x = -\omega^2 x` one step is a linear map with matrix
    :math:`M(h) = (I + c\,\ell^T) P`, :math:`h = \omega\Delta t`,
    :math:`\ell = (-h^2/2, 0, -1, 0, \dots)`. The measured limits
    (``stability_limit``), beyond which a parasitic root of :math:`M` leaves
    the unit circle and the solution explodes within a few periods:

    * gear3: :math:`h < \sqrt 2 = 1.4142`; below it the principal roots are
      slightly *inside* the circle (energy decays, :math:`|\lambda| - 1 \approx -0.04\,h^6`).
    * gear4: :math:`h < 1.1066`; the principal roots are slightly *outside*
      (:math:`|\lambda| - 1 \approx +0.04\,h^6`): energy grows slowly at every
      step size.
    * gear5: :math:`h < 0.8402`; again weakly growing, :math:`|\lambda| - 1 \approx +0.07\,h^8`
      (at :math:`h = 0.1`, :math:`7\times 10^{-10}` per step).

    Compare :math:`h < 2` for velocity Verlet, at the same cost of one
    evaluation per step. Gear is not symplectic.

    Outside changes, ``reset`` and variable steps
    ---------------------------------------------
    The stored history is restarted automatically (one extra evaluation)
    when ``dynamics.q`` differs from :math:`r_0`, ``dynamics.v`` differs from
    the velocity this integrator wrote, ``dynamics.t`` differs from the time
    it left, the number of bodies changed, or another dynamics object is
    stepped (``detect_changes=False`` keeps only the last three tests).
    Grains added or removed through :meth:`granular.Simulation.add_grains` and
    :meth:`~granular.Simulation.remove_grains` (a :class:`~granular.flow.Source`,
    a :class:`~granular.flow.Sink`) do not restart it: :meth:`carry_bodies` keeps
    the columns of the bodies that stay, drops the removed ones and starts the new
    ones with zero higher derivatives.
    These are ``O(n)`` comparisons, negligible next to a force
    evaluation. Changes of the forces alone (a wall removed) are invisible:
    call :meth:`reset`. A change of ``dt`` between steps does *not* restart
    the history: the scaled derivatives are rescaled,
    :math:`r_k \leftarrow r_k\,(\Delta t_\text{new}/\Delta t_\text{old})^k`.
    Wrapping positions into a periodic box counts as an outside change.

    During the evaluation ``dynamics.q``, ``dynamics.v`` and ``dynamics.t``
    hold the predicted state and the new time, which are exactly the
    arguments passed to ``acceleration``. If ``acceleration`` raises, the
    state is left at the predicted point and the next step restarts.

    Attributes
    ----------
    name : str
        ``"gear3"``, ``"gear4"`` or ``"gear5"``.
    accuracy_order : int
        2 (measured; see the table above).
    symplectic : bool
        False.
    evaluations_per_step : int
        1 (2 on the first step after a start or restart).
    stability_limit : float
        The :math:`\omega\Delta t` at which a parasitic root leaves the unit circle on the
        undamped oscillator (the solution then explodes within a few periods). For gear4 and
        gear5 the principal roots sit slightly *outside* the circle at every step, so undamped
        runs grow slowly even below it (gear5: :math:`|\lambda|-1 = 2.3\times10^{-4}` per step at
        :math:`\omega\Delta t = 0.5`); a little damping (:math:`\zeta \approx 0.01`) restores the
        limit, strong damping lowers it (gear5 at :math:`\zeta = 0.5`: 0.08; ``benchmarks/stability.py``).

    Example
    -------
    The error signal is zero under constant gravity, so the parabola is exact
    and the stored ``r_2`` is ``g dt**2 / 2``:

    >>> import numpy as np
    >>> from granular.integrators import GearPredictorCorrector
    >>> class Falling:
    ...     def __init__(self):
    ...         self.q, self.v, self.t = np.zeros((3, 1)), np.zeros((3, 1)), 0.0
    ...     def acceleration(self, q, v, t):
    ...         return np.array([[0.0], [-9.81], [0.0]])
    >>> gear, body = GearPredictorCorrector(order=5), Falling()
    >>> for _ in range(100):
    ...     gear.step(body, 0.01)
    >>> float(body.q[1, 0]), float(body.v[1, 0])
    (-4.905, -9.81)
    >>> gear.scaled_derivatives.shape, float(gear.scaled_derivatives[2, 1, 0])
    ((6, 3, 1), -0.0004905)
    >>> gear.corrector_coefficients
    (0.15, 0.69722..., 1.0, 0.61111..., 0.16666..., 0.01666...)
    """

    name = "gear5"
    accuracy_order = 2
    symplectic = False
    evaluations_per_step = 1
    stability_limit = _STABILITY_LIMIT[5]

    def __init__(self, order: int = 5, detect_changes: bool = True) -> None:
        if (isinstance(order, bool) or not isinstance(order, Integral)
                or int(order) not in GEAR_CORRECTOR_COEFFICIENTS):
            raise GranularError(
                f"{type(self).__name__}: order must be one of 3, 4, 5 (the highest time derivative "
                f"of q kept, i.e. 4, 5 or 6 stored values), got {order!r}; use order=5 for the "
                f"6-value method of the paper")
        self._order = int(order)
        self.detect_changes = _check_flag(type(self).__name__, "detect_changes", detect_changes)
        self.name = f"gear{self._order}"
        self.stability_limit = _STABILITY_LIMIT[self._order]
        size = self._order + 1
        self._pascal = _pascal(size)
        self._c = np.array([float(c) for c in GEAR_CORRECTOR_COEFFICIENTS[self._order]])
        self._r: np.ndarray | None = None
        self.reset()

    # ------------------------------------------------------------------ public
    @property
    def order(self) -> int:
        """Highest time derivative of ``q`` kept (3, 4 or 5)."""
        return self._order

    @property
    def corrector_coefficients(self) -> tuple[float, ...]:
        """Gear's corrector coefficients :math:`c_0 \\dots c_{order}` as floats."""
        return tuple(float(c) for c in self._c)

    def kernel_scheme(self) -> KernelScheme:
        r"""The kernels' ``"gear"`` with this order's Pascal predictor :math:`P_{jk} = \binom{k}{j}` and corrector
        coefficients (see :meth:`Integrator.kernel_scheme`).

        >>> GearPredictorCorrector(order=4).kernel_scheme().corrector.shape
        (5,)
        """
        if getattr(self, "_scheme", None) is None:          # (made once: the order is fixed at construction)
            self._scheme = KernelScheme("gear", predictor=self._pascal, corrector=self._c)
        return self._scheme

    @property
    def scaled_derivatives(self) -> np.ndarray | None:
        """A copy of the history :math:`r_k = \\Delta t^k/k!\\; d^k q/dt^k`, shape ``(order + 1, 3, n)``.

        ``None`` before the first step and after :meth:`reset`.
        """
        return None if self._r is None or self._owner is None else self._r.copy()

    def cached_history(self, dynamics: Dynamics, dt: float) -> np.ndarray | None:
        r"""The history the next step of ``dynamics`` with step ``dt`` would start from, or None.

        A copy of the scaled derivatives :math:`r_k = \Delta t^k/k!\; d^k q/dt^k`, shape
        ``(order + 1, 3, n)``, rescaled to ``dt`` as :meth:`step` would rescale them
        (:math:`r_k (\Delta t/\Delta t_{old})^k`, the same arithmetic); None when the history is not
        valid for ``dynamics`` as it is now (:meth:`step` would restart it: see "Outside changes").
        An engine that runs Gear steps in compiled code (:mod:`granular.engine.compiled`) starts
        from it and hands its result back with :meth:`adopt_history`, so switching engines or
        restarting from a checkpoint continues the same trajectory.

        Example
        -------
        >>> from granular.integrators import Gear4
        >>> from granular.testing.integrators import Oscillator
        >>> osc, gear = Oscillator(frequency=1.0), Gear4()
        >>> gear.cached_history(osc, 0.1) is None          # no step yet
        True
        >>> gear.step(osc, 0.1)
        >>> r = gear.cached_history(osc, 0.05)             # rescaled by (1/2)^k
        >>> r.shape, bool(abs(r[1] - gear.scaled_derivatives[1] / 2).max() < 1e-17)
        ((5, 3, 1), True)
        """
        if self._r is None or not self._history_is_valid(dynamics):
            return None
        r = self._r.copy()
        if dt != self._dt:
            r *= ((dt / self._dt) ** np.arange(self._order + 1))[:, None, None]
        return r

    def adopt_history(self, dynamics: Dynamics, r: np.ndarray, dt: float) -> None:
        r"""Take ``r`` (order + 1, 3, n) as the history of ``dynamics`` at its current ``q, v, t``, scaled for ``dt``.

        The inverse of :meth:`cached_history`: after an engine has advanced ``dynamics`` with Gear
        steps of its own (``dynamics.q`` must equal ``r[0]`` and ``dynamics.v`` be
        :math:`r_1/\Delta t` as that engine wrote it), the next :meth:`step` of this object
        continues exactly where it stopped, and a checkpoint stores the history.

        Example
        -------
        >>> import numpy as np
        >>> from granular.integrators import Gear3
        >>> from granular.testing.integrators import Oscillator
        >>> a, b = Oscillator(frequency=1.0), Oscillator(frequency=1.0)
        >>> ga, gb = Gear3(), Gear3()
        >>> for _ in range(5):
        ...     ga.step(a, 0.1)
        >>> b.q[...], b.v[...], b.t = a.q, a.v, a.t
        >>> gb.adopt_history(b, ga.cached_history(a, 0.1), 0.1)
        >>> ga.step(a, 0.1); gb.step(b, 0.1)
        >>> bool(np.array_equal(a.q, b.q) and np.array_equal(a.v, b.v))
        True
        """
        q = dynamics.q
        r = np.array(r, dtype=q.dtype, order="C", copy=True)
        shape = (self._order + 1,) + q.shape
        if r.shape != shape:
            raise GranularError(f"{type(self).__name__}.adopt_history: r must have shape {shape} (order + 1 scaled "
                                f"derivatives of q), got {r.shape}")
        self._r = r
        self._rp = np.empty(shape, dtype=q.dtype)
        self._work = np.empty(shape, dtype=q.dtype)
        self._delta = np.empty(q.shape, dtype=q.dtype)
        self._v_seen = np.array(dynamics.v, order="C", copy=True)
        self._t_seen = dynamics.t
        self._dt = float(dt)
        self._owner = dynamics

    def body_history(self, dynamics):
        """``(r, dt)``: a copy of the scaled derivatives ``(order + 1, 3, n)`` and their step, if valid for ``dynamics`` now; else None.

        What :meth:`granular.Simulation.add_grains` and :meth:`~granular.Simulation.remove_grains`
        read before they change the bodies, to hand it to :meth:`carry_bodies` afterwards.
        """
        if self._r is None or not self._history_is_valid(dynamics):
            return None
        return self._r.copy(), self._dt

    def carry_bodies(self, dynamics, history, keep, acceleration_new) -> None:
        r"""Continue the history ``history`` (from :meth:`body_history`) after bodies were removed or added.

        The columns of the bodies that stay (``keep`` ``(n_old,)`` bool, in their order) are kept as
        they are, so their motion does not notice the change; the removed bodies' columns go; a new
        body (appended after them, as :meth:`~granular.Simulation.add_grains` does) starts the way
        :meth:`step` starts every body: :math:`r_0 = q`, :math:`r_1 = v\,\Delta t`,
        :math:`r_2 = a\,\Delta t^2/2` with ``acceleration_new`` ``(3, n_new)`` (the driver's estimate,
        gravity for a free grain, which is exact for a grain inserted without contacts, as a
        :class:`~granular.flow.Source` inserts them) and **zero higher derivatives**
        :math:`r_3 = \dots = r_K = 0`. Nothing is evaluated. With ``history`` None (no valid history)
        nothing is carried: the next step restarts every body.

        Example
        -------
        >>> import numpy as np
        >>> from granular import Disk, Simulation
        >>> sim = Simulation(integrator="gear5", gravity=(0.0, -1.0))
        >>> _ = sim.add_grains(Disk(1.0), [[0.0, 0.0], [5.0, 0.0]])
        >>> sim.run(steps=3)
        >>> before = sim.integrator.scaled_derivatives
        >>> _ = sim.add_grains(Disk(1.0), [[10.0, 0.0]])
        >>> r = sim.integrator.scaled_derivatives
        >>> bool(np.array_equal(r[:, :, :2], before)), r[3:, :, 2].tolist() == np.zeros((3, 3)).tolist()
        (True, True)
        >>> bool(r[2, 1, 2] == -0.5 * sim.dt ** 2)        # a dt^2 / 2 with a = g
        True
        """
        if history is None:
            return
        old, dt = history
        keep = np.asarray(keep, bool)
        q, v = dynamics.q, dynamics.v
        n_keep = int(np.count_nonzero(keep))
        shape = (self._order + 1,) + q.shape
        r = np.zeros(shape, dtype=q.dtype)
        r[:, :, :n_keep] = old[:, :, keep]
        new = slice(n_keep, q.shape[1])
        r[0, :, new] = q[:, new]
        r[1, :, new] = v[:, new] * dt
        r[2, :, new] = np.asarray(acceleration_new, dtype=q.dtype).reshape(3, -1) * (0.5 * dt * dt)
        self.adopt_history(dynamics, r, dt)

    def reset(self) -> None:
        """Forget the derivative history; the next step restarts it from ``q``, ``v`` and ``a(q, v, t)``."""
        self._owner: Dynamics | None = None
        self._t_seen: float | None = None
        self._dt: float | None = None

    def initialize(self, dynamics: Dynamics, dt: float, derivatives=None) -> None:
        r"""Start the history now from the state of ``dynamics`` (one evaluation).

        Sets :math:`r_0 = q`, :math:`r_1 = v\,\Delta t`,
        :math:`r_2 = a(q, v, t)\,\Delta t^2/2` and
        :math:`r_k = \Delta t^k/k!\; q^{(k)}` for :math:`k \ge 3`, from
        ``derivatives`` if given, else zero (what :meth:`step` does on its
        own). Supplying exact higher derivatives removes the start-up error
        and reveals the intrinsic order (see the class docstring).

        Parameters
        ----------
        dynamics : Dynamics
            The system to be stepped next.
        dt : float
            The step size of the next step [time].
        derivatives : (order - 2, 3, n) array_like, optional
            Unscaled derivatives :math:`d^k q/dt^k` for :math:`k = 3 \dots order`
            [length/time^k, rad/time^k], at time ``dynamics.t``.

        Example
        -------
        >>> import numpy as np
        >>> from granular.integrators import GearPredictorCorrector
        >>> from granular.testing.integrators import Oscillator
        >>> osc, gear = Oscillator(frequency=2.0, v0=0.0), GearPredictorCorrector(order=3)
        >>> gear.initialize(osc, 0.1, derivatives=np.zeros((1, 3, 1)))  # q''' = -w^2 v0 = 0
        >>> gear.scaled_derivatives[:, 0, 0]
        array([ 1.  ,  0.  , -0.02,  0.  ])
        """
        dt = check_positive(type(self).__name__, "dt", dt, fix="pass a positive, finite time step")
        if derivatives is not None:
            n = dynamics.q.shape[1]
            derivatives = check_array(type(self).__name__, "derivatives", derivatives,
                                      (self._order - 2, 3, n),
                                      fix=f"pass d^k q/dt^k for k = 3..{self._order}, each of shape (3, {n})")
        self._start(dynamics, dt, derivatives)

    def step(self, dynamics: Dynamics, dt: float) -> None:
        """Advance ``dynamics`` by ``dt``: predict, evaluate once, correct."""
        if not self._history_is_valid(dynamics):
            self._start(dynamics, dt, None)
        elif dt != self._dt:
            self._rescale(dt)
        q, v = dynamics.q, dynamics.v
        r, rp = self._r, self._rp
        size = r.shape[0]

        np.matmul(self._pascal, r.reshape(size, -1), out=rp.reshape(size, -1))   # predict
        q[...] = rp[0]
        np.divide(rp[1], dt, out=v)
        dynamics.t += dt
        a = dynamics.acceleration(q, v, dynamics.t)                               # evaluate
        box = getattr(dynamics, "boundary", None)
        if box is not None:
            np.copyto(rp[0], q)    # (a periodic simulation wraps q by whole box lengths in the evaluation: keep it)
            if box.shears:         # (a sheared box makes x velocities jump there too; unchanged ones stay bit-equal)
                rp[1] += (v - rp[1] / dt) * dt
        delta = self._delta
        np.multiply(a, 0.5 * dt * dt, out=delta)
        delta -= rp[2]                                                            # error signal
        np.multiply(self._c[:, None, None], delta, out=self._work)
        rp += self._work                                                          # correct
        q[...] = rp[0]
        np.divide(rp[1], dt, out=v)

        if self.detect_changes:
            np.copyto(self._v_seen, v)
        self._t_seen = dynamics.t
        self._r, self._rp = rp, r

    def __repr__(self) -> str:
        flag = "" if self.detect_changes else "detect_changes=False"
        if type(self) is GearPredictorCorrector:
            return f"GearPredictorCorrector(order={self._order}{', ' + flag if flag else ''})"
        return f"{type(self).__name__}({flag})"

    # ------------------------------------------------------------------ private
    def _history_is_valid(self, dynamics: Dynamics) -> bool:
        r = self._r
        return (self._owner is not None
                and dynamics is self._owner
                and dynamics.t == self._t_seen
                and dynamics.q.shape == r.shape[1:]
                and dynamics.v.shape == r.shape[1:]
                and (not self.detect_changes
                     or (np.array_equal(dynamics.q, r[0], equal_nan=True)
                         and np.array_equal(dynamics.v, self._v_seen, equal_nan=True))))

    def _start(self, dynamics: Dynamics, dt: float, derivatives) -> None:
        q, v = dynamics.q, dynamics.v
        shape = (self._order + 1,) + q.shape
        if self._r is None or self._r.shape != shape or self._r.dtype != q.dtype:
            self._r = np.empty(shape, dtype=q.dtype)
            self._rp = np.empty(shape, dtype=q.dtype)
            self._work = np.empty(shape, dtype=q.dtype)
            self._delta = np.empty(q.shape, dtype=q.dtype)
            self._v_seen = np.empty(q.shape, dtype=q.dtype)
        r = self._r
        a = dynamics.acceleration(q, v, dynamics.t)
        np.multiply(a, 0.5 * dt * dt, out=r[2])
        r[0] = q
        np.multiply(v, dt, out=r[1])
        r[3:] = 0.0
        if derivatives is not None:
            for k in range(3, self._order + 1):
                r[k] = derivatives[k - 3] * (dt ** k / math.factorial(k))
        np.copyto(self._v_seen, v)
        self._t_seen = dynamics.t
        self._dt = dt
        self._owner = dynamics

    def _rescale(self, dt: float) -> None:
        ratio = dt / self._dt
        self._r *= (ratio ** np.arange(self._order + 1))[:, None, None]
        self._dt = dt


class Gear3(GearPredictorCorrector):
    """``GearPredictorCorrector(order=3)`` (4 stored values) as a class: registry name ``"gear3"``.

    Example
    -------
    >>> from granular.integrators import Gear3
    >>> Gear3().order, Gear3().name, round(Gear3.stability_limit, 4)
    (3, 'gear3', 1.4142)
    """

    name = "gear3"
    stability_limit = _STABILITY_LIMIT[3]

    def __init__(self, detect_changes: bool = True) -> None:
        super().__init__(order=3, detect_changes=detect_changes)


class Gear4(GearPredictorCorrector):
    """``GearPredictorCorrector(order=4)`` (5 stored values) as a class: registry name ``"gear4"``.

    Example
    -------
    >>> from granular.integrators import Gear4
    >>> Gear4().order, Gear4().name, round(Gear4.stability_limit, 4)
    (4, 'gear4', 1.1066)
    """

    name = "gear4"
    stability_limit = _STABILITY_LIMIT[4]

    def __init__(self, detect_changes: bool = True) -> None:
        super().__init__(order=4, detect_changes=detect_changes)


class Gear5(GearPredictorCorrector):
    """``GearPredictorCorrector(order=5)`` (6 stored values; the paper says only "a predictor-corrector") as a class: registry name ``"gear5"``.

    Example
    -------
    >>> from granular.integrators import Gear5
    >>> Gear5().order, Gear5().name, round(Gear5.stability_limit, 4)
    (5, 'gear5', 0.8402)
    """

    name = "gear5"
    stability_limit = _STABILITY_LIMIT[5]

    def __init__(self, detect_changes: bool = True) -> None:
        super().__init__(order=5, detect_changes=detect_changes)
