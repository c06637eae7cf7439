r"""Linear spring-dashpot normal force with a Cundall-Strack tangential spring and Coulomb limit."""

from __future__ import annotations

import math

import numpy as np

from ..contacts import Contacts
from ..errors import GranularError, check_flag, check_nonnegative, check_positive
from . import _closed_forms
from .base import ContactLaw

__all__ = ["LinearSpringDashpot", "coulomb_spring"]


def coulomb_spring(xi, vt, dt, fn, kt, damping_t, m_eff, mu):
    r"""Advance a Cundall-Strack tangential spring with a Coulomb cap (vectorised).

    .. math::
        \xi' = \xi + v_t\,\Delta t, \qquad
        f_t^{trial} = -k_t \xi' - \gamma_t m^* v_t, \qquad
        |f_t| \le \mu\, \max(f_n, 0).

    When the trial force exceeds the Coulomb cone the contact slides: the force
    is scaled onto the cone and the spring is shortened so that it matches
    (:math:`\xi' = -(f_t + \gamma_t m^* v_t)/k_t`), as in LAMMPS' ``gran/hooke/history``.

    Parameters
    ----------
    xi, vt, fn, m_eff : (n,) arrays
        Stored tangential displacement [length], tangential velocity, normal force, reduced mass.
    dt, kt, damping_t, mu : float
        Time step, tangential stiffness [force/length], tangential damping rate [1/time], friction.

    Returns
    -------
    ft, xi_new : (n,) arrays

    Example
    -------
    >>> import numpy as np
    >>> ft, xi = coulomb_spring(np.array([0.0]), np.array([1.0]), 0.1, np.array([10.0]),
    ...                         kt=100.0, damping_t=0.0, m_eff=np.array([1.0]), mu=0.5)
    >>> float(ft[0]), float(xi[0])   # trial -10 exceeds mu*fn = 5: slides at -5
    (-5.0, 0.05)
    """
    xi_new = vt * dt
    xi_new += xi
    drag = m_eff * vt
    drag *= damping_t
    ft = xi_new * -kt
    ft -= drag
    cap = np.maximum(fn, 0.0)
    cap *= mu
    slide = (np.abs(ft) > cap).nonzero()[0]        # usually a few: work on those only
    if slide.size:
        fs = ft[slide]
        fs = np.copysign(cap[slide], fs)
        ft[slide] = fs
        xi_new[slide] = -(fs + drag[slide]) / kt
    return ft, xi_new


class LinearSpringDashpot(ContactLaw):
    r"""Linear spring-dashpot (Cundall & Strack 1979) with tangential history and Coulomb friction.

    .. math::
        f_n = k_n \delta + \gamma_n m^* \dot\delta, \qquad
        f_t = -k_t \xi - \gamma_t m^* v_t, \quad |f_t| \le \mu f_n,

    with :math:`m^* = m_i m_j/(m_i+m_j)` the reduced mass (:math:`m_i` against a
    wall) and :math:`\xi` the tangential spring, stretched by :math:`v_t\,\Delta t`
    each step and stored per contact pair. This is LAMMPS' ``gran/hooke/history``
    (its ``gamma_n`` is our ``damping``).

    Between two free bodies the overlap obeys
    :math:`\ddot\delta + \gamma_n\dot\delta + (k_n/m^*)\delta = 0`, so

    .. math::
        \omega_0 = \sqrt{k_n/m^*},\quad \beta=\gamma_n/2,\quad
        t_c = \frac{\pi}{\sqrt{\omega_0^2-\beta^2}},\quad e = \exp(-\beta t_c)

    are the contact time and normal restitution coefficient
    (:meth:`contact_time`, :meth:`restitution`). With ``limit_damping=True`` the
    normal force is clipped at zero (no attraction at the end of a contact) and
    :meth:`restitution` uses the clipped closed form. :meth:`from_restitution`
    builds the law from a wanted *e*.

    Parameters
    ----------
    stiffness : float, default 1e5
        :math:`k_n` [force/length].
    damping : float, default 0.0
        :math:`\gamma_n` [1/time] (multiplied by the reduced mass).
    tangential_stiffness : float, optional
        :math:`k_t` [force/length]; default ``2/7 * stiffness`` (a common choice, LAMMPS' default).
    tangential_damping : float, optional
        :math:`\gamma_t` [1/time]; default ``damping / 2`` (LAMMPS' default).
    friction : float, default 0.5
        Coulomb coefficient :math:`\mu \ge 0` (0 makes the law frictionless).
    limit_damping : bool, default False
        Clip :math:`f_n` at zero.

    Example
    -------
    >>> law = LinearSpringDashpot(stiffness=1e4, damping=20.0)
    >>> round(law.restitution(mass=1.0, mass2=1.0), 4)
    0.8004
    """

    name = "linear-spring-dashpot"
    history_size = 1

    def __init__(self, stiffness: float = 1e5, damping: float = 0.0, tangential_stiffness: float | None = None,
                 tangential_damping: float | None = None, friction: float = 0.5, limit_damping: bool = False):
        o = type(self).__name__
        self.stiffness = check_positive(o, "stiffness", stiffness, "pass k_n > 0 [force/length]")
        self.damping = check_nonnegative(o, "damping", damping, "pass gamma_n >= 0 [1/time]")
        self.tangential_stiffness = check_positive(
            o, "tangential_stiffness", 2.0 / 7.0 * self.stiffness if tangential_stiffness is None
            else tangential_stiffness, "pass k_t > 0 [force/length]")
        self.tangential_damping = check_nonnegative(
            o, "tangential_damping", 0.5 * self.damping if tangential_damping is None else tangential_damping,
            "pass gamma_t >= 0 [1/time]")
        self.friction = check_nonnegative(o, "friction", friction, "pass a Coulomb coefficient mu >= 0")
        self.limit_damping = check_flag(o, "limit_damping", limit_damping)
        self.has_tangential = self.friction > 0
        self.history_size = 1 if self.has_tangential else 0

    # ---------------------------------------------------------------- one contact (every engine's physics)
    kernel_parameters = ("stiffness", "damping", "tangential_stiffness", "tangential_damping", "friction",
                         "limit_damping", "has_tangential")

    @staticmethod
    def kernel(overlap, vn, vt, m_i, m_j, wall, r_eff, h0, h1, dt, p):
        r"""One contact's ``(f_n, f_n^diss, f_t, xi_new, 0)``: the law as the compiled engine runs it.

        .. math::
            m^* = \frac{m_i}{1 + m_i/m_j}\ (= m_i \text{ at a wall}),\qquad
            f_n = \gamma_n m^* v_n + k_n\delta\ (\text{clipped at 0 with limit\_damping}),\qquad
            f_n^{diss} = f_n - k_n\delta,

        and the Cundall-Strack spring: :math:`\xi' = \xi + v_t\Delta t`, trial force
        :math:`f^{tr} = -k_t\xi' - \gamma_t m^* v_t`, capped at :math:`\mu\max(f_n, 0)` in magnitude;
        when the cap cuts the force, the spring gives back what was cut,
        :math:`\xi' \mathrel{+}= (f^{tr} - f_t)/k_t`, which is :math:`\xi' = -(f_t + \gamma_t m^* v_t)/k_t`
        (:func:`coulomb_spring`). ``p`` is :meth:`parameters`: the attributes
        :attr:`kernel_parameters` names (flags as 0.0 / 1.0). Element-wise only, so the same function
        runs on NumPy arrays and on Numba's scalars (the ``if`` are on parameters).

        Example
        -------
        >>> law = LinearSpringDashpot(stiffness=1e4, damping=20.0, friction=0.5)
        >>> fn, fd, ft, xi, _ = law.kernel(0.01, 0.1, 1.0, 1.0, 1.0, False, 0.25, 0.0, 0.0, 1e-3, law.parameters())
        >>> round(fn, 6), round(fd, 6)            # k delta + gamma m* v_n, m* = 1/2
        (101.0, 1.0)
        >>> round(float(ft), 6), round(float(xi), 9)    # -k_t xi' - gamma_t m* v_t = -2.857 - 5.0, within mu f_n
        (-7.857143, 0.001)
        """
        # --8<-- [start:kernel]  (this block is shown in docs/how-to/write-a-contact-law.md)
        k_n, gamma_n, k_t, gamma_t, mu, limit_damping, tangential = p
        m_eff = m_i / (1.0 + m_i / m_j)                       # reduced mass; m_i at a wall (m_j = inf)
        fn = m_eff * vn * gamma_n + k_n * overlap
        if limit_damping:
            fn = np.maximum(fn, 0.0)
        fd = fn - k_n * overlap
        if not tangential:
            return fn, fd, 0.0 * vt, 0.0 * h0, 0.0 * h1
        xi = h0 + vt * dt
        drag = m_eff * vt * gamma_t
        trial = xi * -k_t - drag
        ft = np.copysign(np.minimum(np.abs(trial), np.maximum(fn, 0.0) * mu), trial)
        return fn, fd, ft, xi + (trial - ft) / k_t, 0.0 * h1
        # --8<-- [end:kernel]

    def normal_force(self, c: Contacts) -> np.ndarray:
        fn = c.effective_mass * c.vn
        fn *= self.damping
        fn += self.stiffness * c.overlap
        return np.maximum(fn, 0.0, out=fn) if self.limit_damping else fn

    def normal_energy(self, c: Contacts) -> np.ndarray:
        return 0.5 * self.stiffness * np.maximum(c.overlap, 0.0) ** 2

    def normal_dissipative_force(self, c: Contacts, fn: np.ndarray) -> np.ndarray:
        """:math:`f_n - k_n\\delta` (the dashpot :math:`\\gamma_n m^* v_n`, or what is left of it after clipping)."""
        if type(self).normal_force is not LinearSpringDashpot.normal_force:   # a subclass changed the force
            return super().normal_dissipative_force(c, fn)
        return fn - self.stiffness * c.overlap

    def tangential_force(self, c, fn, dt):
        ft, xi = coulomb_spring(c.history[0], c.vt, dt, fn, self.tangential_stiffness,
                                self.tangential_damping, c.effective_mass, self.friction)
        return ft, xi[None, :]

    def tangential_energy(self, c: Contacts) -> np.ndarray:
        if not self.has_tangential:
            return np.zeros(len(c))
        return 0.5 * self.tangential_stiffness * c.history[0] ** 2

    # ---------------------------------------------------------------- closed forms
    def _m_eff(self, mass, mass2):
        return mass if mass2 is None or math.isinf(mass2) else mass * mass2 / (mass + mass2)

    def contact_time(self, mass: float, mass2: float | None = None) -> float:
        """Duration :math:`t_c = \\pi/\\sqrt{k_n/m^* - \\gamma_n^2/4}` of a binary collision (``mass2=None``: wall)."""
        w2 = self.stiffness / self._m_eff(mass, mass2) - 0.25 * self.damping ** 2
        return math.pi / math.sqrt(w2) if w2 > 0 else math.inf

    def restitution(self, mass: float, mass2: float | None = None) -> float:
        r"""Normal restitution coefficient of a head-on collision (``mass2=None``: against a wall).

        With :math:`\omega_0 = \sqrt{k_n/m^*}`, :math:`\beta = \gamma_n/2` and
        :math:`\omega = \sqrt{\omega_0^2 - \beta^2}`:

        * ``limit_damping=False``: :math:`e = \exp(-\gamma_n t_c/2) = \exp(-\beta\pi/\omega)`
          (0 if overdamped: the overlap never returns to zero);
        * ``limit_damping=True``: the force is clipped at zero and the bodies part when it vanishes
          (:math:`\ddot\delta = 0`, at :math:`\omega t = 2\arctan(\omega/\beta)`), so
          :math:`e = \exp(-\tfrac{2\beta}{\omega}\arctan\tfrac{\omega}{\beta})`; above critical
          damping :math:`e = \exp(-\tfrac{2\beta}{\Omega}\operatorname{artanh}\tfrac{\Omega}{\beta})`,
          :math:`\Omega = \sqrt{\beta^2 - \omega_0^2}` (Schwager & Pöschel, Granular Matter 9, 465
          (2007)). Clipping removes the dashpot's final pull, so *e* is larger: 0.744 instead of
          0.729 at a damping ratio :math:`\beta/\omega_0 = 0.1`, 0.451 instead of 0.372 at 0.3.

        *e* depends on the damping ratio :math:`\beta/\omega_0` only.

        Parameters
        ----------
        mass, mass2 : float
            The two masses [mass]; ``mass2=None`` (or ``inf``) for a wall, where :math:`m^* = m`.

        Returns
        -------
        float
            *e* in [0, 1] (dimensionless): normal separation speed over approach speed.

        Example
        -------
        >>> round(LinearSpringDashpot(stiffness=1e4, damping=20.0).restitution(1.0, 1.0), 4)
        0.8004
        >>> round(LinearSpringDashpot(stiffness=1e4, damping=20.0, limit_damping=True).restitution(1.0, 1.0), 4)
        0.8084
        """
        w0 = math.sqrt(self.stiffness / self._m_eff(mass, mass2))
        return _closed_forms.restitution(w0, 0.5 * self.damping, self.limit_damping)

    @classmethod
    def from_restitution(cls, restitution: float, stiffness: float = 1e5, mass: float = 1.0,
                         mass2: float | None = None, **params) -> "LinearSpringDashpot":
        r"""The law whose head-on collisions of ``mass`` with ``mass2`` have restitution ``restitution``.

        Solves :meth:`restitution` for the damping: without clipping
        :math:`\gamma_n = 2\beta` with :math:`\beta = -\omega_0\ln e/\sqrt{\pi^2 + \ln^2 e}` and
        :math:`\omega_0 = \sqrt{k_n/m^*}`; with ``limit_damping=True`` the clipped form is solved
        numerically. *e* depends on :math:`\gamma_n/\omega_0`, so the same law gives this *e* to every
        pair with the same :math:`k_n/m^*`: a grain of mass *m* against a wall (:math:`m^* = m`,
        ``mass2=None``) has a slightly larger *e* than two such grains (:math:`m^* = m/2`).

        Parameters
        ----------
        restitution : float
            The wanted *e* in [0, 1] (0 is critical damping; with ``limit_damping=True``, (0, 1]).
        stiffness : float, default 1e5
            :math:`k_n` [force/length].
        mass : float, default 1.0
            The mass of the first body [mass].
        mass2 : float, optional
            The mass of the second body; None (default) for a wall. Pass ``mass2=mass`` for two equal grains.
        **params
            Any other parameter of :class:`LinearSpringDashpot` (``friction``, ``limit_damping``,
            ``tangential_stiffness``, ...), except ``damping``.

        Example
        -------
        >>> law = LinearSpringDashpot.from_restitution(0.8, stiffness=1e4, mass=1.0, mass2=1.0, friction=0.0)
        >>> round(law.damping, 4), round(law.restitution(1.0, 1.0), 12)
        (20.0395, 0.8)
        >>> clipped = LinearSpringDashpot.from_restitution(0.8, stiffness=1e4, mass=1.0, mass2=1.0,
        ...                                                limit_damping=True)
        >>> round(clipped.restitution(1.0, 1.0), 12), clipped.damping > law.damping
        (0.8, True)
        """
        owner = f"{cls.__name__}.from_restitution"
        if "damping" in params:
            raise GranularError(f"{owner}: pass restitution or damping, not both (got damping="
                                f"{params['damping']!r}); drop damping, it is computed from the restitution")
        k = check_positive(owner, "stiffness", stiffness, "pass k_n > 0 [force/length]")
        m = check_positive(owner, "mass", mass, "pass the mass of the first body, e.g. 1.0")
        m2 = None if mass2 is None else check_positive(owner, "mass2", mass2, "pass the second mass, or None for a wall")
        clipped = check_flag(owner, "limit_damping", params.get("limit_damping", False))
        m_eff = m if m2 is None or math.isinf(m2) else m * m2 / (m + m2)
        beta = _closed_forms.beta_for(restitution, math.sqrt(k / m_eff), clipped, owner)
        return cls(stiffness=k, damping=2.0 * beta, **params)

    def critical_frequency(self, mass: float, radius: float, contact_mass: float | None = None) -> float:
        """:math:`\\omega_0 = \\sqrt{k_n/m_c}` for contact mass :math:`m_c` (pass the reduced mass for a grain-grain contact)."""
        return math.sqrt(self.stiffness / (mass if contact_mass is None else contact_mass))
