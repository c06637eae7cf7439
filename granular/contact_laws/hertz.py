r"""Hertz-Mindlin-type non-linear contact law (LAMMPS ``gran/hertz/history`` form)."""

from __future__ import annotations

import math

import numpy as np

from ..contacts import Contacts
from ..errors import GranularError, check_flag, check_nonnegative, check_positive
from . import _closed_forms
from .base import ContactLaw

__all__ = ["HertzMindlin"]


class HertzMindlin(ContactLaw):
    r"""Non-linear (Hertzian) spring-dashpot with tangential history and Coulomb friction.

    Every term of :class:`~granular.contact_laws.LinearSpringDashpot` is
    multiplied by the contact-size factor :math:`\sqrt{R^*\delta}`:

    .. math::
        f_n = \sqrt{R^*\delta}\,(k_n\delta + \gamma_n m^*\dot\delta),\qquad
        f_t = F_s - \sqrt{R^*\delta}\,\gamma_t m^* v_t,\quad |f_t|\le\mu f_n,

    so the elastic force grows as :math:`\delta^{3/2}` (3-D Hertz theory) and its
    stored energy is :math:`E = \tfrac25 k_n \sqrt{R^*}\,\delta^{5/2}`. This is the
    form used by LAMMPS' ``pair_style gran/hertz/history``. Strictly, 2-D
    (cylinder) Hertz contacts are nearly linear with a logarithmic correction;
    the 3-D form is used here, as in most 2-D DEM codes, as "the non-linear
    law" against which the linear one can be compared. Unlike the linear law,
    its contact time depends on impact speed: :math:`t_c \propto v^{-1/5}`.

    The tangential spring is *incremental* (Mindlin-Deresiewicz style): the
    stored quantity is the spring force :math:`F_s`, updated each step by
    :math:`\Delta F_s = -k_t s\, v_t\Delta t` with the current stiffness
    :math:`k_t s`, :math:`s = \sqrt{R^*\delta}`, and scaled by
    :math:`s_{new}/s_{old}` when the contact unloads. Its stored energy is
    :math:`F_s^2/(2k_t s)`. Storing a displacement :math:`\xi` with force
    :math:`-k_t s\xi` instead (as LAMMPS' ``gran/hertz/history`` does) makes
    the energy :math:`\tfrac12 k_t s \xi^2` grow when a stuck contact is
    compressed further, without any work being done: the property tests found
    that this injects energy into a settling box; the incremental form never does.

    Parameters
    ----------
    stiffness : float, default 1e6
        :math:`k_n` [force / length^2]: the elastic force is :math:`k_n\sqrt{R^*}\,\delta^{3/2}`.
    damping : float, default 0.0
        :math:`\gamma_n` [1/(time length^{1/2})]. Hard to guess: set it from a restitution
        coefficient with :meth:`from_restitution` (and check one with :meth:`restitution`).
    tangential_stiffness, tangential_damping, friction, limit_damping :
        As in the linear law (defaults ``2/7 stiffness``, ``damping/2``, 0.5, False).

    Example
    -------
    >>> from granular.contacts import Contacts
    >>> c = Contacts.from_arrays(xi=[0.0], yi=[0.0], ri=[0.5], xj=[0.99], yj=[0.0], rj=[0.5])
    >>> law = HertzMindlin(stiffness=1e6)
    >>> round(float(law.normal_force(c)[0]), 3)   # 1e6 * sqrt(0.25) * 0.01**1.5
    500.0
    """

    name = "hertz-mindlin"
    history_size = 2   # [tangential spring force F_s, size factor s at the last step]

    def __init__(self, stiffness: float = 1e6, damping: float = 0.0, tangential_stiffness: float | None = None,
                 tangential_damping: float | None = None, friction: float = 0.5, limit_damping: bool = False):
        o = type(self).__name__
        self.stiffness = check_positive(o, "stiffness", stiffness, "pass k_n > 0 [force/length^2]")
        self.damping = check_nonnegative(o, "damping", damping, "pass gamma_n >= 0")
        self.tangential_stiffness = check_positive(
            o, "tangential_stiffness", 2.0 / 7.0 * self.stiffness if tangential_stiffness is None
            else tangential_stiffness, "pass k_t > 0")
        self.tangential_damping = check_nonnegative(
            o, "tangential_damping", 0.5 * self.damping if tangential_damping is None else tangential_damping,
            "pass gamma_t >= 0")
        self.friction = check_nonnegative(o, "friction", friction, "pass a Coulomb coefficient mu >= 0")
        self.limit_damping = check_flag(o, "limit_damping", limit_damping)
        self.has_tangential = self.friction > 0
        self.history_size = 2 if self.has_tangential else 0

    # ---------------------------------------------------------------- one contact (every engine's physics)
    kernel_parameters = ("stiffness", "damping", "tangential_stiffness", "tangential_damping", "friction",
                         "limit_damping", "has_tangential")

    @staticmethod
    def kernel(overlap, vn, vt, m_i, m_j, wall, r_eff, h0, h1, dt, p):
        r"""One contact's ``(f_n, f_n^diss, f_t, F_s', s)``: the law as the compiled engine runs it.

        With the contact size :math:`s = \sqrt{R^*\delta}` and :math:`m^* = m_i/(1 + m_i/m_j)`
        (:math:`m_i` at a wall):

        .. math::
            f_n = s\,(k_n\delta + \gamma_n m^* v_n),\qquad f_n^{diss} = f_n - s k_n\delta,

        and the incremental tangential spring :math:`F_s` (memory ``h0``, with the last size ``h1``):
        scaled by :math:`s/s_{old}` when the contact unloads (:math:`s < s_{old}`; a new contact,
        :math:`s_{old} = 0`, keeps it), then :math:`F_s \mathrel{-}= k_t s\,v_t\Delta t`; the trial
        force :math:`F_s - \gamma_t s m^* v_t` is capped at :math:`\mu\max(f_n, 0)` in magnitude, and
        the spring gives back what the cap cut (:math:`F_s = f_t + \gamma_t s m^* v_t` when sliding).
        ``p`` is :meth:`parameters` (the attributes :attr:`kernel_parameters` names). Element-wise
        only: the same function runs on NumPy arrays and on Numba's scalars.

        Example
        -------
        >>> law = HertzMindlin(stiffness=1e6)
        >>> fn, fd, ft, spring, s = law.kernel(0.01, 0.0, 0.0, 1.0, 1.0, False, 0.25, 0.0, 0.0, 1e-4, law.parameters())
        >>> round(float(fn), 3), round(float(s), 4)        # 1e6 * sqrt(0.25 * 0.01) * 0.01; s = 0.05
        (500.0, 0.05)
        """
        k_n, gamma_n, k_t, gamma_t, mu, limit_damping, tangential = p
        m_eff = m_i / (1.0 + m_i / m_j)                       # reduced mass; m_i at a wall (m_j = inf)
        s = np.sqrt(r_eff * np.maximum(overlap, 0.0))         # contact size sqrt(R* delta)
        fn = s * (k_n * overlap + gamma_n * m_eff * vn)
        if limit_damping:
            fn = np.maximum(fn, 0.0)
        fd = fn - s * k_n * overlap
        if not tangential:
            return fn, fd, 0.0 * vt, 0.0 * h0, 0.0 * h1
        new = h1 == 0.0                                       # a new contact: nothing to scale
        spring = h0 * ((np.minimum(s, h1) + new) / (h1 + new))   # unloading: times s / s_old
        spring = spring - k_t * s * vt * dt
        damp = gamma_t * s * m_eff * vt
        trial = spring - damp
        ft = np.copysign(np.minimum(np.abs(trial), mu * np.maximum(fn, 0.0)), trial)
        return fn, fd, ft, spring + (ft - trial), s

    def _size(self, c: Contacts) -> np.ndarray:
        return np.sqrt(c.effective_radius * np.maximum(c.overlap, 0.0))

    def normal_force(self, c: Contacts) -> np.ndarray:
        fn = self._size(c) * (self.stiffness * c.overlap + self.damping * c.effective_mass * c.vn)
        return np.maximum(fn, 0.0) if self.limit_damping else fn

    def normal_energy(self, c: Contacts) -> np.ndarray:
        d = np.maximum(c.overlap, 0.0)
        return 0.4 * self.stiffness * np.sqrt(c.effective_radius) * d ** 2.5

    def tangential_force(self, c, fn, dt):
        s = self._size(c)
        spring, s_old = c.history[0], c.history[1]
        with np.errstate(invalid="ignore", divide="ignore"):
            unload = (s_old > 0) & (s < s_old)
            spring = np.where(unload, spring * s / np.where(unload, s_old, 1.0), spring)
        spring = spring - self.tangential_stiffness * s * c.vt * dt
        damp = self.tangential_damping * s * c.effective_mass * c.vt
        ft = spring - damp
        cap = self.friction * np.maximum(fn, 0.0)
        slide = np.abs(ft) > cap
        if slide.any():
            with np.errstate(invalid="ignore", divide="ignore"):
                ft = np.where(slide, np.sign(ft) * cap, ft)
            spring = np.where(slide, ft + damp, spring)
        return ft, np.vstack([spring, s])

    def tangential_energy(self, c: Contacts) -> np.ndarray:
        if not self.has_tangential:
            return np.zeros(len(c))
        s = self._size(c)
        with np.errstate(invalid="ignore", divide="ignore"):
            e = c.history[0] ** 2 / (2.0 * self.tangential_stiffness * s)
        return np.where(s > 0, e, 0.0)

    # ---------------------------------------------------------------- restitution (numerical)
    @staticmethod
    def _pair(owner, mass, radius, mass2, radius2):
        r""":math:`(m^*, R^*)` of a head-on collision; ``mass2``/``radius2`` None: a wall."""
        m = check_positive(owner, "mass", mass, "pass the grain's mass, e.g. 1.0")
        r = check_positive(owner, "radius", radius, "pass the site radius (half the diameter), e.g. 0.5")
        wall = mass2 is None or math.isinf(mass2)
        if wall:
            return m, r if radius2 is None or math.isinf(radius2) else r * radius2 / (r + radius2)
        m2 = check_positive(owner, "mass2", mass2, "pass the second mass, or None for a wall")
        r2 = r if radius2 is None else check_positive(owner, "radius2", radius2, "pass the second radius")
        return m * m2 / (m + m2), (r * r2 / (r + r2) if not math.isinf(r2) else r)

    def _q(self, owner, mass, radius, impact_speed, mass2, radius2, damping):
        m_eff, r_eff = self._pair(owner, mass, radius, mass2, radius2)
        v = check_positive(owner, "impact_speed", impact_speed, "pass the approach speed [length/time], e.g. 1.0")
        a = self.stiffness * math.sqrt(r_eff) / m_eff
        return damping * math.sqrt(r_eff) * v ** 0.2 * a ** -0.6, math.sqrt(r_eff) * v ** 0.2 * a ** -0.6

    def restitution(self, mass: float, radius: float, impact_speed: float, mass2: float | None = None,
                    radius2: float | None = None) -> float:
        r"""Normal restitution of a head-on collision at ``impact_speed`` (computed, no closed form).

        The overlap obeys :math:`m^*\ddot\delta = -\sqrt{R^*\delta}\,(k_n\delta + \gamma_n m^*\dot\delta)`.
        In units of :math:`X = (v_0^2/a)^{2/5}`, :math:`a = k_n\sqrt{R^*}/m^*`, it has one parameter,
        :math:`q = \gamma_n\sqrt{R^*}\,v_0^{1/5}a^{-3/5}`, and *e* is found by integrating that
        equation (about a millisecond). So *e* depends on the impact speed, as :math:`v_0^{1/5}` enters
        :math:`q`: a law tuned for one speed is more elastic at lower speeds (the viscoelastic
        behaviour of Brilliantov et al., Phys. Rev. E 53, 5382 (1996)). ``limit_damping=True``
        ends the contact when the force vanishes.

        Parameters
        ----------
        mass, radius : float
            The first body's mass [mass] and site radius [length] (half its diameter).
        impact_speed : float
            The normal approach speed :math:`v_0` [length/time].
        mass2, radius2 : float, optional
            The second body; ``mass2=None`` for a wall (then :math:`m^* = m`, :math:`R^* = r`).
            ``radius2`` defaults to ``radius``.

        Returns
        -------
        float
            *e* in [0, 1].

        Example
        -------
        >>> law = HertzMindlin(stiffness=1e6, damping=30.0)
        >>> round(law.restitution(mass=1.0, radius=0.5, impact_speed=1.0, mass2=1.0), 3)
        0.996
        >>> round(HertzMindlin.from_restitution(0.8, stiffness=1e6, mass=1.0, radius=0.5,
        ...                                     impact_speed=1.0, mass2=1.0).damping, 1)
        1570.5
        """
        q, _ = self._q(f"{type(self).__name__}.restitution", mass, radius, impact_speed, mass2, radius2, self.damping)
        return _closed_forms.hertz_restitution(q, self.limit_damping)

    @classmethod
    def from_restitution(cls, restitution: float, stiffness: float = 1e6, *, mass: float, radius: float,
                         impact_speed: float, mass2: float | None = None, radius2: float | None = None,
                         **params) -> "HertzMindlin":
        r"""The law whose head-on collision at ``impact_speed`` has restitution ``restitution``.

        Inverts :meth:`restitution` for the damping :math:`\gamma_n` [1/(time length^{1/2})], whose
        unit makes a guess hopeless: :math:`\gamma_n = q\,a^{3/5}/(\sqrt{R^*}\,v_0^{1/5})` with
        :math:`q` solved numerically and :math:`a = k_n\sqrt{R^*}/m^*`. *e* is exact at that speed
        only: slower impacts bounce a little more, faster ones less (:math:`q \propto v_0^{1/5}`).

        Parameters
        ----------
        restitution : float
            The wanted *e* in (0, 1].
        stiffness : float, default 1e6
            :math:`k_n` [force/length^2].
        mass, radius, impact_speed, mass2, radius2 :
            The collision to match, as in :meth:`restitution` (keywords).
        **params
            ``tangential_stiffness``, ``tangential_damping``, ``friction``, ``limit_damping``
            (not ``damping``).

        Example
        -------
        >>> law = HertzMindlin.from_restitution(0.9, stiffness=1e6, mass=1.0, radius=0.5, impact_speed=0.5)
        >>> round(law.restitution(1.0, 0.5, impact_speed=0.5), 9)                # a disk on a wall
        0.9
        """
        owner = f"{cls.__name__}.from_restitution"
        if "damping" in params:
            raise GranularError(f"{owner}: pass restitution or damping, not both (got damping="
                                f"{params['damping']!r}); drop damping, it is computed from the restitution")
        law = cls(stiffness=stiffness, **params)
        _, scale = law._q(owner, mass, radius, impact_speed, mass2, radius2, 0.0)
        q = _closed_forms.hertz_q_for(restitution, law.limit_damping, owner)
        return cls(stiffness=stiffness, damping=q / scale, **params)

    def critical_frequency(self, mass: float, radius: float, contact_mass: float | None = None,
                           overlap_fraction: float = 0.01) -> float:
        """Tangent-stiffness frequency at an overlap of ``overlap_fraction * radius`` against a wall.

        :math:`k_{eff} = \\tfrac32 k_n\\sqrt{R\\delta}`, :math:`\\omega_0=\\sqrt{k_{eff}/m}`.
        """
        d = overlap_fraction * radius
        m = mass if contact_mass is None else contact_mass
        return math.sqrt(1.5 * self.stiffness * math.sqrt(radius * d) / m)
