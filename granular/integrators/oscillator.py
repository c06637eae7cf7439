r"""Damped harmonic oscillators with their exact solution: the integrators' test problem.

:class:`Oscillator` is a :class:`~granular.integrators.base.Dynamics` (``q``, ``v``, ``t`` and
``acceleration(q, v, t)``) whose solution is known in closed form, so an integrator's error can be
measured exactly. It lives with the integrators (not in :mod:`granular.testing`) because
:mod:`granular.integrators.stability` maps the stability limits with it at run time;
:mod:`granular.testing.integrators` re-exports it for the conformance checks.
"""

from __future__ import annotations

import numpy as np

from numbers import Integral

from ..errors import GranularError, check_array, check_finite

__all__ = ["Oscillator"]


class Oscillator:
    r"""Independent (optionally damped) harmonic oscillators, one per degree of freedom.

    Every entry of the ``(3, n)`` coordinates -- ``x``, ``y`` and ``theta`` of
    each of ``n`` bodies -- obeys its own linear equation

    .. math:: \ddot q = -\omega^2 q - \gamma\,\dot q ,

    with frequency :math:`\omega` [rad/time] and damping rate :math:`\gamma`
    [1/time] given per degree of freedom. The exact solution, used by
    :meth:`exact`, is (with :math:`\tau = t - t_0` and
    :math:`\omega_d = \sqrt{\omega^2 - \gamma^2/4}`, imaginary when overdamped)

    .. math::

        q(t) &= e^{-\gamma\tau/2}\Big[q_0 \cos\omega_d\tau
                 + \big(v_0 + \tfrac{\gamma}{2} q_0\big)\frac{\sin\omega_d\tau}{\omega_d}\Big],\\
        v(t) &= e^{-\gamma\tau/2}\Big[v_0 \cos\omega_d\tau
                 - \big(\omega^2 q_0 + \tfrac{\gamma}{2} v_0\big)\frac{\sin\omega_d\tau}{\omega_d}\Big],

    which covers free flight (:math:`\omega = \gamma = 0`:
    :math:`q_0 + v_0\tau`) and a spinning body (:math:`\omega = 0` on the
    ``theta`` row). It implements the
    :class:`~granular.integrators.base.Dynamics` protocol, so it is the
    natural first test problem for an integrator and the one used by
    :func:`~granular.testing.integrators.check_integrator` and the tutorials.

    Parameters
    ----------
    n_bodies : int, default 1
        Number of bodies ``n``.
    frequency : float or (3, n) array_like, default 1.0
        Angular frequency :math:`\omega \ge 0` of each degree of freedom [rad/time];
        broadcast to ``(3, n)`` (a ``(3, 1)`` column sets one value per row).
    damping : float or (3, n) array_like, default 0.0
        Damping rate :math:`\gamma \ge 0` [1/time]; the acceleration has a
        term :math:`-\gamma v`. :math:`\gamma < 2\omega` is underdamped.
    q0 : float or (3, n) array_like, default 1.0
        Initial coordinates (``x, y`` [length], ``theta`` [rad]).
    v0 : float or (3, n) array_like, default 0.0
        Initial velocities (``vx, vy`` [length/time], ``omega`` [rad/time]).
    t0 : float, default 0.0
        Initial time.

    Attributes
    ----------
    q, v : (3, n) float64
        Current state (the integrator updates them in place).
    t : float
        Current time.
    q0, v0 : (3, n) float64
        Initial state (read-only).
    t0 : float
        Initial time.
    frequency, damping : (3, n) float64
        Parameters (read-only).
    evaluations : int
        Number of :meth:`acceleration` calls so far (for work-precision charts).

    Example
    -------
    >>> import numpy as np
    >>> from granular.integrators.oscillator import Oscillator
    >>> osc = Oscillator(n_bodies=2, frequency=[[1.0], [2.0], [0.0]], v0=[[0.0], [0.0], [3.0]])
    >>> osc.acceleration(osc.q, osc.v, osc.t)
    array([[-1., -1.],
           [-4., -4.],
           [-0., -0.]])
    >>> q, v = osc.exact(np.pi)          # x: half a period, y: a full one, theta spins
    >>> q.round(6), v.round(6)
    (array([[-1.      , -1.      ],
           [ 1.      ,  1.      ],
           [10.424778, 10.424778]]), array([[-0., -0.],
           [ 0.,  0.],
           [ 3.,  3.]]))
    >>> osc.energy()                      # sum of (v^2 + w^2 q^2) / 2 [per unit mass]
    14.0
    """

    def __init__(self, n_bodies: int = 1, frequency=1.0, damping=0.0, *, q0=1.0, v0=0.0,
                 t0: float = 0.0) -> None:
        if isinstance(n_bodies, bool) or not isinstance(n_bodies, Integral) or n_bodies < 1:
            raise GranularError(
                f"Oscillator: n_bodies must be an integer >= 1, got {n_bodies!r}; pass the number of bodies")
        self._shape = (3, int(n_bodies))
        freq = self._field("frequency", frequency, nonnegative=True)
        damp = self._field("damping", damping, nonnegative=True)
        self.q = self._field("q0", q0).copy()
        self.v = self._field("v0", v0).copy()
        self.t = check_finite("Oscillator", "t0", t0)
        self._q0, self._v0, self._t0 = self.q.copy(), self.v.copy(), self.t
        for arr in (freq, damp, self._q0, self._v0):
            arr.flags.writeable = False
        self._frequency, self._damping = freq, damp
        self._w2 = freq * freq
        self._damped = bool(np.any(damp))
        self.evaluations = 0

    def _field(self, name, value, nonnegative=False) -> np.ndarray:
        shape = self._shape
        arr = check_array("Oscillator", name, value, nonnegative=nonnegative,
                          fix=f"pass a finite scalar or an array broadcastable to shape (3, {shape[1]})")
        try:
            return np.array(np.broadcast_to(arr, shape), dtype=np.float64)
        except ValueError:
            raise GranularError(
                f"Oscillator: {name} must broadcast to shape (3, {shape[1]}), got shape {arr.shape}; "
                f"pass a scalar, a (3, 1) column or a (3, {shape[1]}) array") from None

    @property
    def q0(self) -> np.ndarray:
        """Initial coordinates, ``(3, n)`` (read-only)."""
        return self._q0

    @property
    def v0(self) -> np.ndarray:
        """Initial velocities, ``(3, n)`` (read-only)."""
        return self._v0

    @property
    def t0(self) -> float:
        """Initial time."""
        return self._t0

    @property
    def frequency(self) -> np.ndarray:
        """Angular frequency of each degree of freedom, ``(3, n)`` [rad/time] (read-only)."""
        return self._frequency

    @property
    def damping(self) -> np.ndarray:
        """Damping rate of each degree of freedom, ``(3, n)`` [1/time] (read-only)."""
        return self._damping

    def acceleration(self, q: np.ndarray, v: np.ndarray, t: float) -> np.ndarray:
        """Return :math:`-\\omega^2 q - \\gamma v`, a new ``(3, n)`` array; inputs are not modified."""
        self.evaluations += 1
        a = -self._w2 * q
        if self._damped:
            a -= self._damping * v
        return a

    def exact(self, t: float) -> tuple[np.ndarray, np.ndarray]:
        """Exact ``(q, v)`` at time ``t``, each ``(3, n)`` (formula in the class docstring)."""
        tau = check_finite("Oscillator", "t", t) - self._t0
        w, g, q0, v0 = self._frequency, self._damping, self._q0, self._v0
        wd = np.sqrt(w * w - 0.25 * g * g + 0j)
        nonzero = wd != 0
        cos = np.cos(wd * tau)
        sinc = np.where(nonzero, np.sin(wd * tau) / np.where(nonzero, wd, 1.0), tau)  # sin(wd tau)/wd
        decay = np.exp(-0.5 * g * tau)
        q = decay * (q0 * cos + (v0 + 0.5 * g * q0) * sinc)
        v = decay * (v0 * cos - (w * w * q0 + 0.5 * g * v0) * sinc)
        return q.real, v.real

    def energy(self, q: np.ndarray | None = None, v: np.ndarray | None = None) -> float:
        """Mechanical energy per unit mass, :math:`\\sum (v^2 + \\omega^2 q^2)/2` (default: current state)."""
        q = self.q if q is None else q
        v = self.v if v is None else v
        return float(0.5 * np.sum(v * v + self._w2 * q * q))
