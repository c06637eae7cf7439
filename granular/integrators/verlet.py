r"""Velocity Verlet: the second-order, symplectic workhorse of molecular and granular dynamics.

Example
-------
>>> from granular.integrators import VelocityVerlet
>>> from granular.testing.integrators import Oscillator
>>> osc, verlet = Oscillator(frequency=1.0), VelocityVerlet()
>>> e0, band = osc.energy(), []
>>> for _ in range(20_000):              # ~300 periods at w dt = 0.1
...     verlet.step(osc, 0.1)
...     band.append(osc.energy() / e0)
>>> round(min(band), 6), round(max(band), 6)   # 1 - (w dt)^2/4 <= E/E0 <= 1: bounded, no drift
(0.9975, 1.0)
"""

from __future__ import annotations

from contextlib import contextmanager

import numpy as np

from .base import Dynamics, Integrator, KernelScheme
from .explicit import _check_flag, _workspace

__all__ = ["VelocityVerlet"]

_SCHEME = KernelScheme("velocity-verlet")


class VelocityVerlet(Integrator):
    r"""Velocity Verlet (kick-drift-kick leapfrog) with a cached acceleration.

    One step of size :math:`\Delta t`, starting from :math:`q_n, v_n` and the
    acceleration :math:`a_n` cached from the previous step:

    .. math::

        v_{n+1/2} &= v_n + \tfrac12\,a_n\,\Delta t        &&\text{(half kick)}\\
        q_{n+1}   &= q_n + v_{n+1/2}\,\Delta t            &&\text{(drift)}\\
        a_{n+1}   &= a(q_{n+1},\ v_{n+1/2},\ t_{n+1})    &&\text{(one evaluation)}\\
        v_{n+1}   &= v_{n+1/2} + \tfrac12\,a_{n+1}\,\Delta t &&\text{(half kick)}

    For forces that depend only on positions this is the Störmer-Verlet
    method: time-reversible, symplectic and second-order accurate (global
    error ~ ``dt**2``). On :math:`\ddot x = -\omega^2 x` it is stable for
    :math:`\omega\Delta t < 2` and conserves the shadow energy
    :math:`v^2 + \omega^2(1 - \omega^2\Delta t^2/4)\,x^2` exactly, so the true
    energy oscillates within a relative band
    :math:`(\omega\Delta t)^2/4 \,/\, (1 - (\omega\Delta t)^2/4)` forever.
    In DEM the stiffest contact sets :math:`\omega = \sqrt{k/m_\text{eff}}`
    and a contact should last 20-50 steps, far inside the limit.

    **Velocity-dependent forces.** Contact damping and tangential friction
    depend on the velocity, which at the evaluation point is only known to
    half a step. Following the usual DEM practice (it is what LAMMPS' ``fix
    nve`` with granular pair styles does: forces are computed after the
    drift, while the velocities are at the half step), the new
    acceleration is evaluated with the half-step velocity
    :math:`v_{n+1/2}`, which lags the true :math:`v(t_{n+1})` by
    :math:`a\,\Delta t/2`. This keeps one evaluation per step but makes the
    velocity-dependent part of the force **first-order accurate**: on a
    damped oscillator :math:`\ddot x = -\omega^2 x - \gamma\dot x` the global
    error is ~ ``gamma * dt`` (measured slope 1.05), while the conservative
    part stays second order. (Evaluating with the extrapolated
    :math:`v_n + a_n\Delta t` instead would restore second order at no cost,
    but is not what DEM codes conventionally do.)

    **Cache and history.** :math:`a_{n+1}` is copied into a private array
    and reused as :math:`a_n` by the next step, so each step costs exactly
    one evaluation; so is the half kick :math:`a_{n+1}\Delta t/2`, which the
    next step adds again without recomputing it when :math:`\Delta t` has not
    changed (the same numbers, one pass over the state fewer). The first step, and the first step after :meth:`reset`,
    evaluates :math:`a(q, v, t)` first (two evaluations). The cache is also
    discarded automatically when ``dynamics.q``, ``dynamics.v`` or
    ``dynamics.t`` differ from what this integrator left there (someone moved
    a grain, froze a velocity, restarted the clock), when the number of
    bodies changes, or when a different dynamics object is stepped. Changes
    of the *forces* with the state untouched (a wall removed, a material
    changed) cannot be seen: call :meth:`reset` after those. If
    ``acceleration`` raises, the state is left mid-step and the next step
    starts afresh.

    During the evaluation ``dynamics.q``, ``dynamics.v`` and ``dynamics.t``
    hold exactly the evaluation point :math:`(q_{n+1}, v_{n+1/2}, t_{n+1})`.

    Parameters
    ----------
    detect_changes : bool, default True
        Compare ``q`` and ``v`` with the values left by the previous step
        (two ``O(n)`` copies and comparisons per step, a few per cent of a
        DEM step). With False only the dynamics object, the number of bodies
        and ``t`` are compared, and the caller must call :meth:`reset` after
        changing ``q`` or ``v`` (a :class:`Simulation` that always does so
        may switch it off).

    Attributes
    ----------
    name : str
        ``"velocity-verlet"``.
    accuracy_order : int
        2 (measured slope 2.00 on undamped oscillators; 1.05 with damping, see above).
    symplectic : bool
        True (for velocity-independent forces).
    evaluations_per_step : int
        1 (2 on the first step after a start or reset).
    stability_limit : float
        ``2.0``: the largest :math:`\omega\Delta t` for which an undamped
        oscillator stays bounded.

    Example
    -------
    A pure drag ``a = -gamma v`` shows the half-step velocity at work: one
    step multiplies ``v`` by ``(1 - gamma dt / 2)**2`` instead of the exact
    ``exp(-gamma dt)``, a first-order difference ``gamma**2 dt**2 / 4`` per step:

    >>> import numpy as np
    >>> from granular.integrators import VelocityVerlet
    >>> class Drag:
    ...     def __init__(self, gamma):
    ...         self.gamma, self.q, self.v, self.t = gamma, np.zeros((3, 1)), np.ones((3, 1)), 0.0
    ...     def acceleration(self, q, v, t):
    ...         return -self.gamma * v
    >>> body = Drag(gamma=2.0)
    >>> VelocityVerlet().step(body, 0.1)
    >>> float(body.v[0, 0]), (1 - 2.0 * 0.1 / 2) ** 2, float(np.exp(-2.0 * 0.1))
    (0.81, 0.81, 0.818730...)
    """

    name = "velocity-verlet"
    accuracy_order = 2
    symplectic = True
    evaluations_per_step = 1
    stability_limit = 2.0

    def __init__(self, detect_changes: bool = True) -> None:
        self.detect_changes = _check_flag(type(self).__name__, "detect_changes", detect_changes)
        self._tmp: np.ndarray | None = None
        self._exclusive = False                  # inside an exclusive() block (reset() keeps it)
        self.reset()

    def kernel_scheme(self) -> KernelScheme:
        """The kernels' ``"velocity-verlet"``: the same kick, drift, evaluation and kick (see :meth:`Integrator.kernel_scheme`)."""
        return _SCHEME

    def reset(self) -> None:
        """Forget the cached acceleration; the next step evaluates ``a(q, v, t)`` afresh."""
        self._a: np.ndarray | None = None        # cached acceleration, (3, n)
        self._kick: np.ndarray | None = None     # a * dt/2 of the last half kick, reused by the next step
        self._kick_dt: float | None = None       # the dt that _kick was made with (None: not valid)
        self._q_seen: np.ndarray | None = None   # q, v, t as left by the last step
        self._v_seen: np.ndarray | None = None
        self._t_seen: float | None = None
        self._owner: Dynamics | None = None
        self._trusted = False                    # inside exclusive(): q, v as left by the last step, unchecked
        self._in_step = False

    @contextmanager
    def exclusive(self, dynamics: Dynamics):
        """Steps of ``dynamics`` in which nobody else changes ``q`` or ``v``: skip the comparisons, look again at the end.

        Comparing ``q`` and ``v`` with the copies left by the last step costs two array
        comparisons (and two copies) per step. A driver that guarantees nobody else moves the
        bodies during a block of steps (:meth:`granular.Simulation.run`: observers only read, and
        a protocol that changes the scene calls :meth:`reset`) wraps them in this block; the first
        step of the block still compares (the user may have moved a grain before the run), the
        following ones trust the state, and the end of the block records ``q, v`` as seen
        (:meth:`remember`), so that the next block again notices a change made in between.

        >>> import numpy as np
        >>> from granular.integrators import VelocityVerlet
        >>> class Free:
        ...     q, v, t = np.zeros((3, 1)), np.ones((3, 1)), 0.0
        ...     def acceleration(self, q, v, t):
        ...         return np.zeros_like(q)
        >>> body, integ = Free(), VelocityVerlet()
        >>> with integ.exclusive(body):
        ...     for _ in range(3):
        ...         integ.step(body, 0.5)
        >>> float(body.q[0, 0]), integ.cached_acceleration(body) is not None
        (1.5, True)
        """
        self._exclusive = True
        try:
            yield self
        finally:
            self._exclusive = False
            self.remember(dynamics)

    def history_dict(self) -> dict:
        """The history a checkpoint stores (see :meth:`Integrator.history_dict`); whether a block is open is not history."""
        d = super().history_dict()
        d.pop("_exclusive", None)
        return d

    def remember(self, dynamics: Dynamics) -> None:
        """Record ``q, v`` as seen, and stop trusting them (the end of an :meth:`exclusive` block calls this).

        After a block of steps that skipped the comparisons, this makes the next step
        compare ``q`` and ``v`` with their values now, so that it can still tell whether
        someone changed the state in between. A step that was interrupted forgets the cache.
        """
        self._trusted = False
        if self._in_step:
            self.reset()
            return
        if self.detect_changes and self._q_seen is not None and self._q_seen.shape == dynamics.q.shape:
            np.copyto(self._q_seen, dynamics.q)
            np.copyto(self._v_seen, dynamics.v)

    def cached_acceleration(self, dynamics: Dynamics) -> np.ndarray | None:
        """The acceleration :math:`a_n` this integrator would reuse for the next step of ``dynamics``, or None.

        None when the cache is not valid for ``dynamics`` as it is now (see :meth:`step`). An
        engine that runs this method's steps in compiled code (:mod:`granular.engine.compiled`)
        starts from it, so that switching engines or restarting from a checkpoint changes nothing.
        """
        return self._a.copy() if self._cache_is_valid(dynamics) else None

    def adopt_acceleration(self, dynamics: Dynamics, a: np.ndarray) -> None:
        """Take ``a`` (3, n) as the cached acceleration of ``dynamics`` at its current ``q, v, t``.

        The inverse of :meth:`cached_acceleration`: after an engine has advanced ``dynamics``
        with velocity Verlet steps of its own, the next step of this object continues exactly
        where it stopped (and a checkpoint stores the cache).
        """
        self._a = np.array(a, dtype=float, order="C", copy=True)
        self._q_seen = np.array(dynamics.q, order="C", copy=True)
        self._v_seen = np.array(dynamics.v, order="C", copy=True)
        self._t_seen = dynamics.t
        self._owner = dynamics
        self._kick_dt = None
        self._trusted = False
        self._in_step = False

    def _cache_is_valid(self, dynamics: Dynamics) -> bool:
        # Cheap O(n) comparisons, negligible next to one force evaluation.
        return (self._a is not None
                and dynamics is self._owner
                and dynamics.t == self._t_seen
                and dynamics.q.shape == self._a.shape
                and dynamics.v.shape == self._a.shape
                and (not self.detect_changes or self._trusted
                     or (np.array_equal(dynamics.q, self._q_seen, equal_nan=True)
                         and np.array_equal(dynamics.v, self._v_seen, equal_nan=True))))

    def step(self, dynamics: Dynamics, dt: float) -> None:
        """Advance ``dynamics`` by ``dt`` (half kick, drift, one evaluation, half kick)."""
        q, v = dynamics.q, dynamics.v
        self._in_step = True
        if not self._cache_is_valid(dynamics):
            a0 = dynamics.acceleration(q, v, dynamics.t)
            self._a = np.array(a0, dtype=q.dtype, order="C", copy=True)
            self._q_seen = np.array(q, order="C")
            self._v_seen = np.array(v, order="C")
            self._owner = dynamics
            self._kick_dt = None
        a = self._a
        self._tmp = tmp = _workspace(self._tmp, q)
        half_dt = 0.5 * dt
        if self._kick_dt != dt or self._kick is None or self._kick.shape != a.shape:
            self._kick = kick = _workspace(self._kick, q)
            np.multiply(a, half_dt, out=kick)      # (else: a_n dt/2 is still there from the last step)
        kick = self._kick

        v += kick                                  # v_{n+1/2}
        np.multiply(v, dt, out=tmp)
        q += tmp                                   # q_{n+1}
        dynamics.t += dt
        self._kick_dt = None                       # (if acceleration raises, the kick is stale)
        np.copyto(a, dynamics.acceleration(q, v, dynamics.t))   # a_{n+1}, copied: the
        np.multiply(a, half_dt, out=kick)                       # returned array may be reused
        v += kick                                  # v_{n+1}
        self._kick_dt = dt

        if self.detect_changes and not self._trusted:
            np.copyto(self._q_seen, q)
            np.copyto(self._v_seen, v)
        self._t_seen = dynamics.t
        self._in_step = False
        if self._exclusive:
            self._trusted = True                   # (the next steps of the block skip the comparisons)

    def __repr__(self) -> str:
        return f"{type(self).__name__}({'' if self.detect_changes else 'detect_changes=False'})"
