r"""The :class:`ContactLaw` base class: the base owns geometry, masks and signs; a law writes physics.

A contact law receives a :class:`~granular.contacts.Contacts` batch (only the
touching pairs) and returns, per contact, the normal force magnitude
:math:`f_n` (positive repels), the tangential force :math:`f_t` along
:math:`\hat t`, optionally a rolling torque, and its updated per-contact memory.
The engine turns these into vectors: the force on *i* is
:math:`-f_n\hat n + f_t\hat t`, the force on *j* its negative, both at the
contact point (see :mod:`granular.contacts`).

Writing a law
-------------
1. Subclass :class:`ContactLaw`; validate parameters in ``__init__`` with
   :mod:`granular.errors`.
2. Implement :meth:`ContactLaw.normal_force` (and :meth:`normal_energy`, the
   potential whose derivative is the elastic part of :math:`f_n`).
3. If the law has friction, implement :meth:`ContactLaw.tangential_force`;
   if it needs memory (a tangential spring), set ``history_size`` and return
   the new memory; the engine stores it per pair and carries it across
   neighbour-list rebuilds.
4. Run :func:`granular.testing.check_contact_law` on an instance.

Example
-------
A frictionless linear spring in four lines:

>>> import numpy as np
>>> from granular.contact_laws import ContactLaw
>>> from granular.contacts import Contacts
>>> class Spring(ContactLaw):
...     name = "spring"
...     def __init__(self, stiffness=1e3):
...         self.stiffness = stiffness
...     def normal_force(self, c):
...         return self.stiffness * c.overlap
...     def normal_energy(self, c):
...         return 0.5 * self.stiffness * c.overlap ** 2
>>> c = Contacts.from_arrays(xi=[0.0], yi=[0.0], ri=[0.5], xj=[0.99], yj=[0.0], rj=[0.5])
>>> f = Spring().evaluate(c, dt=1e-3)
>>> round(float(f.normal[0]), 6)
10.0
"""

from __future__ import annotations

import copy
import inspect
import math

from abc import ABC, abstractmethod
from dataclasses import dataclass

import numpy as np

from ..contacts import Contacts

__all__ = ["ContactLaw", "ContactForces"]


@dataclass
class ContactForces:
    """What a law returns for ``n`` contacts.

    Attributes
    ----------
    normal : (n,) float64
        Normal force magnitude :math:`f_n` [force]; positive is repulsive.
    tangential : (n,) float64
        Tangential force :math:`f_t` on *i* along :math:`\\hat t` [force].
    torque : (n,) float64 or None
        Extra torque on *i* (rolling resistance) [force length]; *j* gets its negative.
    history : (k, n) float64
        Updated per-contact memory.
    """

    normal: np.ndarray
    tangential: np.ndarray
    torque: np.ndarray | None
    history: np.ndarray


class ContactLaw(ABC):
    """Base class of contact force laws, vectorised over a batch of contacts.

    Attributes
    ----------
    name : str
        Registry name.
    history_size : int
        Number of per-contact memory values (0 for memoryless laws).
    has_tangential : bool
        False for frictionless laws; the engine then skips tangential work.
    """

    name: str = "contact-law"
    history_size: int = 0
    has_tangential: bool = True

    # -------------------------------------------------------------- the physics
    @abstractmethod
    def normal_force(self, c: Contacts) -> np.ndarray:
        """Normal force magnitude :math:`f_n`, shape ``(n,)``, positive = repulsive."""

    def normal_energy(self, c: Contacts) -> np.ndarray:
        """Elastic energy stored in the normal deformation, shape ``(n,)``.

        Must satisfy :math:`f_n = \\partial E/\\partial\\delta` when all velocities are zero.
        """
        raise NotImplementedError(f"{type(self).__name__} does not define normal_energy")

    def tangential_force(self, c: Contacts, fn: np.ndarray, dt: float) -> tuple[np.ndarray, np.ndarray]:
        """Tangential force on *i* along :math:`\\hat t` and the new history; default frictionless."""
        return np.zeros_like(fn), c.history

    def tangential_energy(self, c: Contacts) -> np.ndarray:
        """Elastic energy stored in the tangential spring, shape ``(n,)`` (default 0)."""
        return np.zeros(len(c))

    def normal_dissipative_force(self, c: Contacts, fn: np.ndarray) -> np.ndarray:
        """The dissipative part of :math:`f_n`: the force minus its value at :math:`v_n = 0`, shape ``(n,)``.

        The energy ledger (:mod:`granular.ledger`) integrates :math:`f^{diss}_n v_n` as the energy
        lost to the normal dashpot; the rest of :math:`f_n v_n` must then be the rate of change of
        :meth:`normal_energy`, which is what the ledger's balance checks. This default evaluates
        :meth:`normal_force` a second time with :math:`v_n = 0`; laws with a closed form override it.
        """
        c0 = copy.copy(c)
        if "_lazy" in c0.__dict__:                     # LazyContacts: do not share its pending fields
            c0.__dict__["_lazy"] = dict(c.__dict__["_lazy"])
        c0.vn = np.zeros_like(c.vn)
        return fn - self.normal_force(c0)

    def rolling_torque(self, c: Contacts, fn: np.ndarray) -> np.ndarray | None:
        """Rolling-resistance torque on *i* (``None`` for none)."""
        return None

    # -------------------------------------------------------------- the engine side
    def evaluate(self, c: Contacts, dt: float) -> ContactForces:
        """Forces for a batch; pairs with ``overlap <= 0`` get zero force and zero history."""
        # --8<-- [start:evaluate]  (this block is shown in docs/concepts/reference-step.md)
        # the engine's batches hold touching contacts only (it says so with ``all_touching``)
        touching = None if c.__dict__.get("all_touching") else c.overlap > 0
        fn = self.normal_force(c)
        if self.has_tangential:
            ft, hist = self.tangential_force(c, fn, dt)
        else:
            ft, hist = np.zeros_like(fn), c.history
        tau = self.rolling_torque(c, fn)
        if touching is not None and not touching.all():
            fn = np.where(touching, fn, 0.0)
            ft = np.where(touching, ft, 0.0)
            hist = np.where(touching, hist, 0.0)
            if tau is not None:
                tau = np.where(touching, tau, 0.0)
        return ContactForces(fn, ft, tau, hist)
        # --8<-- [end:evaluate]

    def elastic_energy(self, c: Contacts) -> np.ndarray:
        """Total elastic energy per contact (normal + tangential), zero when not touching."""
        e = self.normal_energy(c) + self.tangential_energy(c)
        return np.where(c.overlap > 0, e, 0.0)

    def init_history(self, n: int) -> np.ndarray:
        """Fresh memory for ``n`` new contacts, shape ``(history_size, n)``."""
        return np.zeros((self.history_size, n))

    def damping_ratio(self, mass: float, radius: float, contact_mass: float | None = None) -> float:
        """Damping ratio :math:`\\zeta = c/(2 m_c \\omega_0)` of a contact, for the time-step advisor.

        :math:`c = \\partial f_n/\\partial v_n` is measured numerically at an overlap of 1 % of the
        radius (exact for a linear dashpot), :math:`\\omega_0` is :meth:`critical_frequency` and
        :math:`m_c` the contact mass (default ``mass``). Returns 0 for an undamped law.

        Example
        -------
        >>> from granular import LinearSpringDashpot
        >>> law = LinearSpringDashpot(stiffness=1e4, damping=20.0)
        >>> round(law.damping_ratio(mass=1.0, radius=0.5, contact_mass=0.5), 4)   # gamma / (2 omega0)
        0.0707
        """
        m = mass if contact_mass is None else contact_mass
        w = self.critical_frequency(mass, radius, contact_mass)
        if not (w > 0 and math.isfinite(w)):
            return float("nan")
        d = 0.01 * radius
        eps = 1e-3 * w * radius
        c = Contacts.from_arrays(xi=[0.0, 0.0], yi=[0.0, 0.0], ri=[radius, radius], xj=[2.0 * radius - d] * 2,
                                 yj=[0.0, 0.0], rj=[radius, radius], mass_i=[mass, mass], mass_j=[mass, mass],
                                 vi=[[0.0, eps], [0.0, 0.0]], history=self.init_history(2))
        fn = self.normal_force(c)
        return max(0.0, float((fn[1] - fn[0]) / eps / (2.0 * m * w)))

    def critical_frequency(self, mass: float, radius: float, contact_mass: float | None = None) -> float:
        """Angular frequency :math:`\\omega_0 = \\sqrt{k/m_c}` of a contact, for the time-step advisor.

        ``mass`` is the mass of the two (equal) bodies, ``radius`` the site radius
        and ``contact_mass`` the effective mass :math:`m_c` the contact works
        against (the reduced mass; for clusters it includes their rotational
        inertia), default ``mass``. This default measures the tangent stiffness
        :math:`k = \\partial f_n/\\partial\\delta` numerically at an overlap of 1 %
        of the radius, so any law gets a sensible time step; laws with a closed
        form override it. Returns ``nan`` if the stiffness is not positive.
        """
        m = mass if contact_mass is None else contact_mass
        d = 0.01 * radius
        xj = 2.0 * radius - np.array([d, 1.001 * d])
        c = Contacts.from_arrays(xi=[0.0, 0.0], yi=[0.0, 0.0], ri=[radius, radius], xj=xj, yj=[0.0, 0.0],
                                 rj=[radius, radius], mass_i=[mass, mass], mass_j=[mass, mass],
                                 history=self.init_history(2))
        fn = self.normal_force(c)
        k = (fn[1] - fn[0]) / (c.overlap[1] - c.overlap[0])
        return float(np.sqrt(k / m)) if k > 0 else float("nan")

    # -------------------------------------------------------------- repr and equality
    def _init_parameters(self) -> dict:
        """The constructor's parameters and their current values, ``{name: value}``.

        Only names of ``type(self).__init__``'s signature that are also attributes of the instance
        are listed: derived attributes (``has_tangential``, ``history_size``, ``name``) are not
        constructor parameters and are left out, so that ``eval(repr(law))`` builds the same law.
        """
        try:
            sig = inspect.signature(type(self).__init__)
        except (TypeError, ValueError):
            return {}
        out = {}
        for p in list(sig.parameters.values())[1:]:
            if p.kind in (p.VAR_POSITIONAL, p.VAR_KEYWORD):
                continue
            if p.name in vars(self):
                out[p.name] = vars(self)[p.name]
        return out

    def __repr__(self) -> str:
        """``Name(param=value, ...)`` over the constructor's parameters only; ``eval`` gives back an equal law.

        Example
        -------
        >>> from granular import LinearSpringDashpot
        >>> LinearSpringDashpot(stiffness=1e4, friction=0.0)
        LinearSpringDashpot(stiffness=10000.0, damping=0.0, tangential_stiffness=2857.142857142857, tangential_damping=0.0, friction=0.0, limit_damping=False)
        """
        params = ", ".join(f"{k}={v!r}" for k, v in self._init_parameters().items())
        return f"{type(self).__name__}({params})"

    def __eq__(self, other) -> bool:
        """Same class and same constructor parameters (see :meth:`__repr__`)."""
        if type(other) is not type(self):
            return NotImplemented
        return self._init_parameters() == other._init_parameters()

    def __hash__(self) -> int:
        # by class only: laws are mutable, and equal laws must hash alike
        return hash(type(self).__qualname__)
