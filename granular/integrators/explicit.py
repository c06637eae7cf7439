r"""One-evaluation, first-order integrators: explicit Euler and symplectic Euler.

Both methods advance ``q`` (shape ``(3, n)``: ``x, y, theta``) and ``v``
(shape ``(3, n)``: ``vx, vy, omega``) with one call of
``dynamics.acceleration`` per step and are first-order accurate. They differ in
*which* velocity moves the positions, and that one choice decides whether the
energy of an oscillator explodes or stays bounded:

=========================  ==========================================  =========================
method                     update                                      undamped oscillator
=========================  ==========================================  =========================
:class:`ExplicitEuler`     ``q += v_old dt;  v += a(q_old, v_old) dt``   energy x ``(1 + w^2 dt^2)``
                                                                       every step: always unstable
:class:`SymplecticEuler`   ``v += a(q, v) dt;  q += v_new dt``           bounded for ``w dt < 2``
=========================  ==========================================  =========================

Explicit Euler is kept as the textbook example of a method that fails; never
use it for a granular simulation. Symplectic Euler (also called semi-implicit
or Euler-Cromer) is the cheapest usable method; velocity Verlet
(:class:`~granular.integrators.verlet.VelocityVerlet`) costs the same one
evaluation per step and is second order, so it is the better default.

Reference: E. Hairer, C. Lubich, G. Wanner, *Geometric Numerical Integration*,
2nd ed., Springer (2006), sec. I.1 and VI.3.

Example
-------
>>> import numpy as np
>>> from granular.integrators.explicit import ExplicitEuler, SymplecticEuler
>>> from granular.testing.integrators import Oscillator
>>> for method in (ExplicitEuler(), SymplecticEuler()):
...     osc = Oscillator(frequency=1.0)           # x'' = -x, E = (v^2 + x^2) / 2
...     for _ in range(1000):
...         method.step(osc, 0.1)
...     print(method.name, round(osc.energy() / Oscillator(frequency=1.0).energy(), 2))
explicit-euler 20959.16
symplectic-euler 1.04
"""

from __future__ import annotations

import numpy as np

from ..errors import GranularError
from .base import Dynamics, Integrator, KernelScheme

__all__ = ["ExplicitEuler", "SymplecticEuler"]


_EXPLICIT, _SYMPLECTIC = KernelScheme("explicit-euler"), KernelScheme("symplectic-euler")


def _check_flag(owner: str, name: str, value) -> bool:
    """Return ``bool(value)`` for a bool, else raise :class:`GranularError`."""
    if not isinstance(value, (bool, np.bool_)):
        raise GranularError(f"{owner}: {name} must be True or False, got {value!r}; pass {name}=True or False")
    return bool(value)


def _workspace(buffer: np.ndarray | None, like: np.ndarray) -> np.ndarray:
    """Return ``buffer`` if it matches ``like`` in shape and dtype, else a new empty array.

    Integrators keep their scratch arrays between steps so that the hot path
    allocates nothing; the buffer is re-created only when the number of bodies
    (or the dtype) changes.
    """
    if buffer is None or buffer.shape != like.shape or buffer.dtype != like.dtype:
        return np.empty_like(like, order="C")
    return buffer


class ExplicitEuler(Integrator):
    r"""Forward (explicit) Euler: the textbook method that fails.

    .. math::

        q_{n+1} = q_n + v_n\,\Delta t, \qquad
        v_{n+1} = v_n + a(q_n, v_n, t_n)\,\Delta t .

    Both updates use only old values (the position moves with the *old*
    velocity), so the method is first-order accurate and **unconditionally
    unstable on an undamped oscillator**. For :math:`\ddot x = -\omega^2 x`
    one step multiplies the complex amplitude :math:`z = \omega x + i v` by

    .. math:: g = 1 - i\,\omega\Delta t, \qquad |g| = \sqrt{1 + \omega^2\Delta t^2} > 1,

    so the energy :math:`E = (v^2 + \omega^2 x^2)/2` grows by *exactly*
    :math:`|g|^2 = 1 + \omega^2\Delta t^2` every step, whatever the step size
    (check: :math:`E_{n+1} = \tfrac12[(v - \omega^2 x\Delta t)^2 + \omega^2 (x + v\Delta t)^2]
    = (1 + \omega^2\Delta t^2)\,E_n`, the cross terms cancel). With a damping
    acceleration :math:`-\gamma v` (underdamped, :math:`\gamma < 2\omega`) the
    factor becomes :math:`|g|^2 = 1 - \gamma\Delta t + \omega^2\Delta t^2`, so
    the method is stable only while :math:`\Delta t < \gamma/\omega^2` -- a
    granular contact with a restitution coefficient near 1 has tiny
    :math:`\gamma` and explodes.

    It is kept for teaching and as a baseline in accuracy charts. Use
    :class:`SymplecticEuler` or velocity Verlet instead.

    It keeps no history between steps (each step needs only ``q, v, t``), so a simulation may
    switch engines (:mod:`granular.engine.compiled` has a kernel for it) or restart from a
    checkpoint between any two steps without handing anything over.

    Attributes
    ----------
    name : str
        ``"explicit-euler"``.
    accuracy_order : int
        1 (global error ~ ``dt``; measured slope 1.10 on the oscillators of
        :func:`~granular.testing.integrators.check_integrator` at
        ``omega dt <= 0.16``, tending to 1 as ``dt`` shrinks).
    symplectic : bool
        False.
    evaluations_per_step : int
        1.
    stability_limit : float
        ``0.0``: the largest :math:`\omega\Delta t` for which an undamped
        oscillator stays bounded (there is none).

    Example
    -------
    Energy grows by ``1 + (w dt)^2`` per step on ``x'' = -w^2 x``:

    >>> from granular.integrators import ExplicitEuler
    >>> from granular.testing.integrators import Oscillator
    >>> osc = Oscillator(frequency=2.0)
    >>> e0 = osc.energy()
    >>> ExplicitEuler().step(osc, 0.05)
    >>> osc.energy() / e0, 1 + (2.0 * 0.05) ** 2
    (1.01, 1.01)
    >>> osc.t
    0.05
    """

    name = "explicit-euler"
    accuracy_order = 1
    symplectic = False
    evaluations_per_step = 1
    stability_limit = 0.0

    def __init__(self) -> None:
        self._dv: np.ndarray | None = None
        self._dq: np.ndarray | None = None

    def kernel_scheme(self) -> KernelScheme:
        """The kernels' ``"explicit-euler"`` (see :meth:`Integrator.kernel_scheme`)."""
        return _EXPLICIT

    def step(self, dynamics: Dynamics, dt: float) -> None:
        """Advance ``dynamics`` by ``dt``: ``q += v dt`` (old ``v``), ``v += a(q_old, v_old, t) dt``."""
        q, v = dynamics.q, dynamics.v
        a = dynamics.acceleration(q, v, dynamics.t)
        # Scale the acceleration before touching q or v: the returned array
        # may alias something we are about to modify.
        self._dv = dv = _workspace(self._dv, q)
        self._dq = dq = _workspace(self._dq, q)
        np.multiply(a, dt, out=dv)
        np.multiply(v, dt, out=dq)
        q += dq
        v += dv
        dynamics.t += dt


class SymplecticEuler(Integrator):
    r"""Symplectic (semi-implicit) Euler: kick the velocity, then drift with the new velocity.

    .. math::

        v_{n+1} = v_n + a(q_n, v_n, t_n)\,\Delta t, \qquad
        q_{n+1} = q_n + v_{n+1}\,\Delta t .

    The only change from :class:`ExplicitEuler` is that positions move with
    the *new* velocity. The one-step map is then a composition of two shears
    in phase space (a kick and a drift), each of determinant 1, so it
    preserves phase-space area: the method is symplectic. On
    :math:`\ddot x = -\omega^2 x` with :math:`h = \omega\Delta t` the one-step
    matrix on :math:`(\omega x, v)` is

    .. math:: M = \begin{pmatrix} 1 - h^2 & h \\ -h & 1 \end{pmatrix},
              \qquad \det M = 1,\quad \operatorname{tr} M = 2 - h^2,

    whose eigenvalues lie on the unit circle while :math:`|2 - h^2| \le 2`,
    i.e. **stable for** :math:`\omega\Delta t < 2` (the same limit as
    velocity Verlet). The energy is not conserved but oscillates within
    :math:`O(h)` of its initial value forever: the exactly conserved quantity
    is :math:`v^2 + \omega^2 x^2 - \omega^2\Delta t\,x v` evaluated at the
    start of each step (a "shadow energy").

    Order 1 (global error ~ ``dt``); one evaluation per step; no history (so a simulation may
    switch engines, e.g. to :mod:`granular.engine.compiled`, which has a kernel for it, or restart
    from a checkpoint between any two steps without handing anything over).
    With velocity-dependent forces (damping, friction) the acceleration is
    evaluated with the old velocity, still first order.

    Attributes
    ----------
    name : str
        ``"symplectic-euler"``.
    accuracy_order : int
        1 (measured slope 0.98 undamped, 1.06 damped).
    symplectic : bool
        True.
    evaluations_per_step : int
        1.
    stability_limit : float
        ``2.0``: the largest :math:`\omega\Delta t` for which an undamped
        oscillator stays bounded.

    Example
    -------
    A falling body (``g = -9.81`` in y): the velocity is exact, the position
    runs ahead of the parabola by ``g t dt / 2``:

    >>> import numpy as np
    >>> from granular.integrators import SymplecticEuler
    >>> class Falling:
    ...     def __init__(self):
    ...         self.q, self.v, self.t = np.zeros((3, 1)), np.zeros((3, 1)), 0.0
    ...     def acceleration(self, q, v, t):
    ...         return np.array([[0.0], [-9.81], [0.0]])
    >>> body, euler, dt = Falling(), SymplecticEuler(), 0.01
    >>> for _ in range(100):
    ...     euler.step(body, dt)
    >>> float(body.v[1, 0]), float(body.q[1, 0]), -9.81 * 1.0**2 / 2 + (-9.81) * 1.0 * dt / 2
    (-9.81, -4.95405, -4.95405)
    """

    name = "symplectic-euler"
    accuracy_order = 1
    symplectic = True
    evaluations_per_step = 1
    stability_limit = 2.0

    def __init__(self) -> None:
        self._tmp: np.ndarray | None = None

    def kernel_scheme(self) -> KernelScheme:
        """The kernels' ``"symplectic-euler"`` (see :meth:`Integrator.kernel_scheme`)."""
        return _SYMPLECTIC

    def step(self, dynamics: Dynamics, dt: float) -> None:
        """Advance ``dynamics`` by ``dt``: ``v += a(q, v, t) dt``, then ``q += v_new dt``."""
        q, v = dynamics.q, dynamics.v
        a = dynamics.acceleration(q, v, dynamics.t)
        self._tmp = tmp = _workspace(self._tmp, q)
        np.multiply(a, dt, out=tmp)
        v += tmp
        np.multiply(v, dt, out=tmp)
        q += tmp
        dynamics.t += dt
