r"""The contact law of Gallas & Sokolowski (1993), eqs. 1a-1f, in the reading we defend."""

from __future__ import annotations

import math

import numpy as np

from ..contacts import Contacts
from ..errors import GranularError, check_flag, check_nonnegative, check_positive
from . import _closed_forms
from .base import ContactLaw

__all__ = ["GallasSokolowski", "pair_mass"]


def pair_mass(mass_i: np.ndarray, mass_j: np.ndarray) -> np.ndarray:
    r"""The symmetric mass :math:`m_{ij}` that replaces the paper's :math:`m_i`.

    .. math:: m_{ij} = \frac{2 m_i m_j}{m_i + m_j}\ \text{(two grains)},\qquad m_{ij} = m_i\ \text{(wall)}.

    The paper writes every force with the mass :math:`m_i` of the grain it acts
    on. For unequal masses that breaks Newton's third law (the force on *i*
    would be :math:`Y m_i\delta`, on *j* :math:`Y m_j\delta`). The harmonic mean is
    symmetric, equals :math:`m` for equal grains (so the paper's equal-mass
    results are unchanged). For :math:`m_j\to\infty` it would tend to
    :math:`2 m_i`; against a wall we use the paper's literal :math:`m_i` instead,
    since the paper treats a wall contact as meeting "another sphere" with the
    same forces (p. 4), i.e. the grain's own mass scale.

    Example
    -------
    >>> import numpy as np
    >>> pair_mass(np.array([1.0, 1.0]), np.array([1.0, np.inf])).tolist()
    [1.0, 1.0]
    """
    inv_i = 1.0 / np.asarray(mass_i, dtype=float)        # 0 for a wall (infinite mass)
    inv_j = 1.0 / np.asarray(mass_j, dtype=float)
    inv_j = np.where(inv_j == 0.0, inv_i, inv_j)          # a wall: m_ij = m_i
    inv_i = np.where(inv_i == 0.0, inv_j, inv_i)
    return 2.0 / (inv_i + inv_j)


class GallasSokolowski(ContactLaw):
    r"""The paper's law: elastic + dissipative normal force, viscous shear with a Coulomb cap.

    As printed (Gallas & Sokolowski 1993, eqs. 1a-1d), with
    :math:`\mathbf r` from sphere *i_n* to *j_m*:

    * (1a) elastic: :math:`Y m_i\,\{|\mathbf r| - (\sigma_i+\sigma_j)/2\}\,\hat r`
      (attractive when *separated*: the paper's sign; as a force on *i* during
      overlap it is a push of :math:`Y m_i \delta` away from *j*);
    * (1b) dissipation: :math:`-\gamma m_i\,\{(\mathbf v_i-\mathbf v_j)\cdot\mathbf r\}\,\mathbf r/|\mathbf r|^2`;
    * (1c-1d) sliding friction :math:`-\gamma_s m_i V^{tang}\,\hat t`;
    * (1e-1f) a "rolling friction" and a total shear force whose printed form
      is dimensionally inconsistent (it adds :math:`\mu|f_{slid}|` to a force
      projection and then takes the minimum of a force and that sum).

    What ``granular`` implements, and why
    -------------------------------------
    .. math::
        f_n = Y m_{ij}\,\delta + \gamma\, m_{ij}\, v_n, \qquad
        f_t = -\operatorname{sign}(v_t)\,\min\!\left(\gamma_s m_{ij} |v_t|,\ \mu |f_n|\right),

    * The only dimensionally consistent reading of 1e-1f that uses all of its
      ingredients (:math:`\mu = 0.2`, :math:`f_{slid}`, the min) is a
      viscous shear force capped by Coulomb's limit :math:`\mu|f_n|`: the form
      of the Haff-Werner / Cundall-Strack-without-spring laws of the same
      period (and of the authors' earlier papers, ref. 8).
    * :math:`v_n, v_t` are the relative velocity *at the contact point*
      (including :math:`\omega\times\mathbf a`), not the centre-of-mass
      velocities of eq. 1b: only then is the dissipated power
      :math:`-(f_n^{diss} v_n + f_t v_t)` guaranteed non-negative for rotating
      clusters (for disks the normal parts coincide).
    * :math:`m_{ij}` is :func:`pair_mass` (harmonic mean; :math:`m_i` for walls),
      so Newton's third law holds exactly when masses differ.
    * There is no tangential spring: the law has no true static friction
      (the paper says so, p. 4) and a grain that cannot roll creeps on any slope.
    * With ``limit_damping=True`` :math:`f_n` is clipped at zero so that
      damping never glues grains together at the end of a contact.

    Parameters
    ----------
    young : float, default 1e7
        :math:`Y` [1/time^2]: elastic force per unit mass and overlap. The
        paper's garbled "γ = 1000 g m/σ" is read as :math:`Y = 1000\,g/\sigma`
        (:math:`10^7\ \mathrm{s^{-2}}` for g = 10 m/s², σ = 1 mm): a grain's own
        weight then compresses a contact by σ/1000.
    dissipation : float, default 1e3
        :math:`\gamma` [1/time].
    shear_dissipation : float, default 1e3
        :math:`\gamma_s` [1/time].
    friction : float, default 0.2
        :math:`\mu` (the paper's value).
    limit_damping : bool, default False

    Example
    -------
    >>> from granular.contacts import Contacts
    >>> law = GallasSokolowski(young=1e7, dissipation=0.0, shear_dissipation=1e3, friction=0.2)
    >>> c = Contacts.from_arrays(xi=[0.0], yi=[0.0], ri=[5e-4], xj=[0.999e-3], yj=[0.0], rj=[5e-4],
    ...                          vi=[[0.0], [1.0]], mass_i=[1e-3], mass_j=[1e-3])
    >>> f = law.evaluate(c, dt=1e-6)
    >>> round(float(f.normal[0]), 6), round(float(f.tangential[0]), 6)   # Y m delta; capped at mu f_n
    (0.01, -0.002)
    """

    name = "gallas-sokolowski"
    history_size = 0

    def __init__(self, young: float = 1e7, dissipation: float = 1e3, shear_dissipation: float = 1e3,
                 friction: float = 0.2, limit_damping: bool = False):
        o = type(self).__name__
        self.young = check_positive(o, "young", young, "pass Y > 0 [1/time^2] (elastic force per mass per overlap)")
        self.dissipation = check_nonnegative(o, "dissipation", dissipation, "pass gamma >= 0 [1/time]")
        self.shear_dissipation = check_nonnegative(o, "shear_dissipation", shear_dissipation,
                                                   "pass gamma_s >= 0 [1/time]")
        self.friction = check_nonnegative(o, "friction", friction, "pass mu >= 0")
        self.limit_damping = check_flag(o, "limit_damping", limit_damping)
        self.has_tangential = self.friction > 0 and self.shear_dissipation > 0

    # ---------------------------------------------------------------- one contact (every engine's physics)
    kernel_parameters = ("young", "dissipation", "shear_dissipation", "friction", "limit_damping", "has_tangential")

    @staticmethod
    def kernel(overlap, vn, vt, m_i, m_j, wall, r_eff, h0, h1, dt, p):
        r"""One contact's ``(f_n, f_n^diss, f_t, 0, 0)``: the law as the compiled engine runs it.

        .. math::
            m_{ij} = \frac{2}{1/m_i + 1/m_j + [\text{wall}]/m_i},\qquad
            f_n = m_{ij}(Y\delta + \gamma v_n),\qquad f_n^{diss} = f_n - m_{ij} Y\delta,\qquad
            f_t = -\operatorname{sign}(v_t)\min(\gamma_s m_{ij}|v_t|,\ \mu|f_n|).

        :math:`m_{ij}` is :func:`pair_mass` without a branch: two grains give the harmonic mean
        :math:`2 m_i m_j/(m_i + m_j)`; at a wall :math:`1/m_j = 0` and the flag adds :math:`1/m_i`
        again, so :math:`m_{ij} = m_i`, the paper's literal mass. ``p`` is :meth:`parameters` (the
        attributes :attr:`kernel_parameters` names; flags as 0.0 / 1.0). Element-wise only: the same
        function runs on NumPy arrays and on Numba's scalars (the ``if`` are on parameters).

        Example
        -------
        >>> law = GallasSokolowski(young=1e7, dissipation=0.0, shear_dissipation=1e3, friction=0.2)
        >>> fn, fd, ft, _, _ = law.kernel(1e-6, 0.0, 1.0, 1e-3, 1e-3, False, 2.5e-4, 0.0, 0.0, 1e-6, law.parameters())
        >>> round(float(fn), 6), round(float(ft), 6)        # Y m delta; capped at mu f_n
        (0.01, -0.002)
        """
        young, gamma, gamma_s, mu, limit_damping, tangential = p
        m = 2.0 / (1.0 / m_i + 1.0 / m_j + wall / m_i)        # pair_mass: harmonic mean, m_i at a wall
        fn = m * (young * overlap + gamma * vn)
        if limit_damping:
            fn = np.maximum(fn, 0.0)
        fd = fn - m * young * overlap
        if not tangential:
            return fn, fd, 0.0 * vt, 0.0 * h0, 0.0 * h1
        ft = -np.sign(vt) * np.minimum(gamma_s * m * np.abs(vt), mu * np.abs(fn))
        return fn, fd, ft, 0.0 * h0, 0.0 * h1

    @staticmethod
    def _m(c: Contacts) -> np.ndarray:
        """:func:`pair_mass` of the batch, computed once per batch (kept on the batch)."""
        m = c.__dict__.get("_pair_mass")
        if m is None:
            m = c.__dict__["_pair_mass"] = pair_mass(c.mass_i, c.mass_j)
        return m

    def normal_force(self, c: Contacts) -> np.ndarray:
        m = self._m(c)
        fn = m * (self.young * c.overlap + self.dissipation * c.vn)
        return np.maximum(fn, 0.0) if self.limit_damping else fn

    def normal_energy(self, c: Contacts) -> np.ndarray:
        m = self._m(c)
        return 0.5 * self.young * m * np.maximum(c.overlap, 0.0) ** 2

    def normal_dissipative_force(self, c: Contacts, fn: np.ndarray) -> np.ndarray:
        """:math:`f_n - Y m_{ij}\\delta`: the dashpot :math:`\\gamma m_{ij} v_n` (or what clipping left of it)."""
        if type(self).normal_force is not GallasSokolowski.normal_force:   # a subclass changed the force
            return super().normal_dissipative_force(c, fn)
        return fn - self._m(c) * self.young * c.overlap

    def tangential_force(self, c, fn, dt):
        m = self._m(c)
        viscous = self.shear_dissipation * m * np.abs(c.vt)
        return -np.sign(c.vt) * np.minimum(viscous, self.friction * np.abs(fn)), c.history

    def critical_frequency(self, mass: float, radius: float, contact_mass: float | None = None) -> float:
        """:math:`\\omega_0=\\sqrt{Y m/m_c}` for pair mass :math:`m` and contact (reduced) mass :math:`m_c`."""
        return math.sqrt(self.young * mass / (mass if contact_mass is None else contact_mass))

    # ---------------------------------------------------------------- closed forms
    @staticmethod
    def _oscillator(young: float, dissipation: float, mass, mass2, wall: bool, owner: str):
        r""":math:`(\omega_0, \beta)` of the overlap of a head-on collision: with the pair mass
        :math:`m_{ij} = 2m^*` between two grains, :math:`\ddot\delta = -2Y\delta - 2\gamma\dot\delta`
        whatever the masses; against a wall (:math:`m_{ij} = m^* = m_i`),
        :math:`\ddot\delta = -Y\delta - \gamma\dot\delta`."""
        if mass is not None:
            check_positive(owner, "mass", mass, "pass the grain's mass, e.g. 1e-3 (kg)")
        if mass2 is not None and not math.isinf(mass2):
            check_positive(owner, "mass2", mass2, "pass the second grain's mass, or wall=True for a wall")
        against_wall = check_flag(owner, "wall", wall) or (mass2 is not None and math.isinf(mass2))
        if against_wall:
            return math.sqrt(young), 0.5 * dissipation
        return math.sqrt(2.0 * young), dissipation

    def contact_time(self, mass: float | None = None, mass2: float | None = None, *, wall: bool = False) -> float:
        r"""Duration of a head-on collision (unclipped force: until the overlap returns to zero).

        Two grains: :math:`t_c = \pi/\sqrt{2Y - \gamma^2}` for **any** masses, because the pair mass
        :math:`m_{ij} = 2 m_1 m_2/(m_1+m_2)` is twice the reduced mass, so
        :math:`\ddot\delta = -2Y\delta - 2\gamma\dot\delta`. A grain against a wall
        (``wall=True`` or ``mass2=inf``; :math:`m_{ij} = m_i`): :math:`t_c = \pi/\sqrt{Y - \gamma^2/4}`,
        :math:`\sqrt2` times longer when undamped. ``inf`` if overdamped.

        Parameters
        ----------
        mass, mass2 : float, optional
            The masses [kg]; checked but not needed (the result does not depend on them).
        wall : bool, default False
            A grain against a wall.

        Returns
        -------
        float
            :math:`t_c` [s].

        Example
        -------
        >>> law = GallasSokolowski()                       # Y = 1e7 s^-2, gamma = 1e3 s^-1
        >>> round(law.contact_time() * 1e6, 2), round(law.contact_time(wall=True) * 1e6, 2)   # microseconds
        (720.73, 1006.11)
        """
        w0, beta = self._oscillator(self.young, self.dissipation, mass, mass2, wall, f"{type(self).__name__}.contact_time")
        w2 = w0 * w0 - beta * beta
        return math.pi / math.sqrt(w2) if w2 > 0 else math.inf

    def restitution(self, mass: float | None = None, mass2: float | None = None, *, wall: bool = False) -> float:
        r"""Normal restitution coefficient of a head-on collision (two grains, or ``wall=True``).

        The overlap is a damped oscillator :math:`\ddot\delta + 2\beta\dot\delta + \omega_0^2\delta = 0`
        with :math:`\omega_0^2 = 2Y, \beta = \gamma` between two grains (any masses: the pair mass is
        twice the reduced mass) and :math:`\omega_0^2 = Y, \beta = \gamma/2` against a wall. Then
        :math:`e = \exp(-\beta\pi/\omega)`, :math:`\omega = \sqrt{\omega_0^2-\beta^2}` (two grains:
        :math:`\exp(-\gamma t_c)`), or with ``limit_damping=True`` the clipped form
        :math:`e = \exp(-\tfrac{2\beta}{\omega}\arctan\tfrac{\omega}{\beta})` (see
        :meth:`LinearSpringDashpot.restitution <granular.contact_laws.LinearSpringDashpot.restitution>`).

        Parameters
        ----------
        mass, mass2 : float, optional
            The masses [kg] (checked; the result does not depend on them). ``mass2=inf`` means a wall.
        wall : bool, default False
            A grain against a wall: a damping ratio 1/sqrt(2) times that of two grains, so a higher *e*.

        Example
        -------
        >>> law = GallasSokolowski()                       # the paper's Y = 1e7 s^-2, gamma = 1e3 s^-1
        >>> round(law.restitution(), 3), round(law.restitution(1e-3, 3e-3), 3), round(law.restitution(wall=True), 3)
        (0.486, 0.486, 0.605)
        """
        w0, beta = self._oscillator(self.young, self.dissipation, mass, mass2, wall, f"{type(self).__name__}.restitution")
        return _closed_forms.restitution(w0, beta, self.limit_damping)

    @classmethod
    def from_restitution(cls, restitution: float, young: float = 1e7, *, wall: bool = False,
                         **params) -> "GallasSokolowski":
        r"""The paper's law with the dissipation :math:`\gamma` that gives restitution ``restitution``.

        Inverts :meth:`restitution`: two grains :math:`\gamma = \beta`, a wall :math:`\gamma = 2\beta`, with
        :math:`\beta = -\omega_0\ln e/\sqrt{\pi^2+\ln^2 e}` (:math:`\omega_0^2 = 2Y` or :math:`Y`), or the
        clipped form solved numerically with ``limit_damping=True``. The same law then gives a *different*
        *e* for the other kind of contact (a wall contact is less damped).

        Parameters
        ----------
        restitution : float
            The wanted *e* in [0, 1].
        young : float, default 1e7
            :math:`Y` [1/s^2].
        wall : bool, default False
            Match *e* for a grain hitting a wall instead of two grains.
        **params
            ``shear_dissipation``, ``friction``, ``limit_damping`` (not ``dissipation``).

        Example
        -------
        >>> law = GallasSokolowski.from_restitution(0.9)
        >>> round(law.dissipation, 2), round(law.restitution(), 12), round(law.restitution(wall=True), 4)
        (149.9, 0.9, 0.9282)
        """
        owner = f"{cls.__name__}.from_restitution"
        if "dissipation" in params:
            raise GranularError(f"{owner}: pass restitution or dissipation, not both (got dissipation="
                                f"{params['dissipation']!r}); drop dissipation, it is computed from the restitution")
        y = check_positive(owner, "young", young, "pass Y > 0 [1/time^2]")
        clipped = check_flag(owner, "limit_damping", params.get("limit_damping", False))
        w0, _ = cls._oscillator(y, 0.0, None, None, wall, owner)
        beta = _closed_forms.beta_for(restitution, w0, clipped, owner)
        return cls(young=y, dissipation=2.0 * beta if wall else beta, **params)
