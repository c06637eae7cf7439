r"""The contact law of Gallas & Sokolowski (1993), eqs. 1a-1f, in the reading we defend."""

from __future__ import annotations

import math

import numpy as np

from ..contacts import Contacts
from ..errors import check_flag, check_nonnegative, check_positive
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

    def contact_time(self) -> float:
        """Duration of a head-on collision of two equal grains, :math:`\\pi/\\sqrt{2Y-\\gamma^2}`.

        With pair mass :math:`m` and reduced mass :math:`m/2`:
        :math:`\\ddot\\delta = -2Y\\delta - 2\\gamma\\dot\\delta`.
        """
        w2 = 2.0 * self.young - self.dissipation ** 2
        return math.pi / math.sqrt(w2) if w2 > 0 else math.inf

    def restitution(self) -> float:
        """Normal restitution of two equal grains, :math:`\\exp(-\\gamma t_c)`."""
        tc = self.contact_time()
        return 0.0 if math.isinf(tc) else math.exp(-self.dissipation * tc)
