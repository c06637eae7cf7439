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

__all__ = ["ContactLaw", "ContactForces", "kernel_of"]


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

    # -------------------------------------------------------------- the one-contact kernel (compiled engine)
    #: The law's physics for **one contact**, a ``@staticmethod`` ``kernel(overlap, vn, vt, m_i, m_j, wall,
    #: r_eff, h0, h1, dt, p) -> (fn, fn_diss, ft, h0_new, h1_new)`` (the contract of
    #: :class:`~granular.contact_laws.ScalarLaw`, whose module documents it), or None (no kernel: the law runs
    #: on the numpy and reference engines only). Written with arithmetic and NumPy's element-wise functions
    #: only (an ``if`` on a *parameter* is fine), it runs on NumPy arrays and, compiled by Numba, on the
    #: scalars of the compiled engine's contact loop, which calls it inlined (:mod:`granular.engine.loop_builder`).
    kernel = None
    #: The names of the attributes :meth:`parameters` hands to ``kernel`` as the tuple ``p``, in order.
    kernel_parameters: tuple = ()

    def parameters(self) -> tuple:
        """The numbers ``kernel`` reads as ``p``: the attributes :attr:`kernel_parameters` names, as floats.

        Example
        -------
        >>> from granular import LinearSpringDashpot
        >>> LinearSpringDashpot(stiffness=1e4, friction=0.0).parameters()[:2]     # (k_n, gamma_n, ...)
        (10000.0, 0.0)
        """
        return tuple(float(getattr(self, name)) for name in self.kernel_parameters)

    def checked_parameters(self) -> tuple:
        """:meth:`parameters` as a tuple of floats, checked (type, finiteness, history size).

        The compiled engine has two memory slots per contact (the kernel's ``h0, h1``), so a law with
        a kernel keeps ``history_size`` at 0, 1 or 2; the number of parameters is free (each law's
        row of the engine's parameter table is as wide as the widest law of the scene).

        Example
        -------
        >>> from granular.contact_laws import ScalarLaw
        >>> class Bad(ScalarLaw):
        ...     def parameters(self):
        ...         return (1.0, "two")
        >>> Bad().checked_parameters()
        Traceback (most recent call last):
        ...
        granular.errors.GranularError: Bad.parameters()[1] must be a real number, got 'two'; return the law's numbers as floats, e.g. (self.stiffness, self.damping)
        """
        import numbers

        from ..errors import GranularError
        own = type(self).__name__
        if self.history_size not in (0, 1, 2):
            raise GranularError(f"{own}: history_size must be 0, 1 or 2 for a law with a kernel (the kernel has the "
                                f"memory slots h0 and h1), got {self.history_size!r}; keep at most two memory values")
        p = self.parameters()
        if not isinstance(p, (tuple, list)):
            raise GranularError(f"{own}.parameters() must return a tuple of numbers, got {type(p).__name__}; "
                                "e.g. return (self.stiffness, self.damping)")
        out = []
        for i, v in enumerate(p):
            if isinstance(v, bool) or not isinstance(v, numbers.Real):
                raise GranularError(f"{own}.parameters()[{i}] must be a real number, got {v!r}; return the law's "
                                    "numbers as floats, e.g. (self.stiffness, self.damping)")
            out.append(float(v))
        return tuple(out)

    def kernel_inputs(self, c: Contacts, dt: float) -> tuple:
        """The arguments of ``kernel`` for the batch ``c``: one array (or scalar) per kernel argument.

        ``(overlap, vn, vt, mass_i, mass_j, wall, r_eff, h0, h1, dt, parameters)``: the contacts'
        overlap, normal and tangential relative velocity, masses, whether side *j* is a wall (infinite
        mass), the effective radius :math:`r_i r_j/(r_i + r_j)` (:math:`r_i` against a flat wall), the
        two memory slots (zeros beyond ``history_size``), the step and :meth:`checked_parameters`.
        ``kernel(*law.kernel_inputs(c, dt))`` is the law on the whole batch; a check of the compiled
        kernel calls it contact by contact with the same numbers.
        """
        ri, rj = c.radius_i, c.radius_j
        flat = np.isinf(rj)
        r_eff = np.where(flat, ri, ri * rj / np.where(flat, 1.0, ri + rj))
        wall = np.isinf(c.mass_j)
        n = len(c)
        h = c.history
        h0 = h[0] if self.history_size > 0 else np.zeros(n)
        h1 = h[1] if self.history_size > 1 else np.zeros(n)
        return (c.overlap, c.vn, c.vt, c.mass_i, c.mass_j, wall, r_eff, h0, h1, float(dt),
                self.checked_parameters())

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


#: the vectorised methods of a law: a class below the one that defines ``kernel`` that overrides one of them
#: may have changed the physics, so its kernel is not trusted (see :func:`kernel_of`)
_PHYSICS = ("evaluate", "normal_force", "tangential_force", "normal_dissipative_force", "rolling_torque")


def _owner(cls, name):
    """The class of ``cls``'s MRO whose own namespace defines ``name`` (None: none)."""
    for k in cls.__mro__:
        if name in vars(k):
            return k
    return None


def kernel_of(law):
    """The law's ``kernel`` function if it computes the law's physics, else None.

    A law's kernel is its physics when the class that defines ``kernel`` is the class (or a subclass
    of the class) that defines each vectorised method (``evaluate``, ``normal_force``,
    ``tangential_force``, ``normal_dissipative_force``, ``rolling_torque``): a subclass that overrides
    one of them without writing a kernel of its own may have changed the physics, and runs on the
    numpy engine. A law with more than two memory values has no kernel (the kernel has two slots).

    Example
    -------
    >>> from granular import LinearSpringDashpot
    >>> kernel_of(LinearSpringDashpot()) is LinearSpringDashpot.kernel
    True
    >>> class Stiffer(LinearSpringDashpot):
    ...     def normal_force(self, c):
    ...         return 2.0 * super().normal_force(c)
    >>> kernel_of(Stiffer()) is None
    True
    """
    cls = type(law)
    home = _owner(cls, "kernel")
    if home is None or getattr(cls, "kernel", None) is None or law.history_size not in (0, 1, 2):
        return None
    for name in _PHYSICS:
        where = _owner(cls, name)
        if where is not None and where is not home and issubclass(where, home):
            return None
    return cls.kernel
