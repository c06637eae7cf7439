r"""Rolling resistance as a separate piece that wraps any contact law."""

from __future__ import annotations

import numpy as np

from ..contacts import Contacts
from ..errors import GranularError, check_nonnegative
from .base import ContactLaw

__all__ = ["RollingResistance"]


class RollingResistance(ContactLaw):
    r"""Add a rolling-resistance torque to any law (composition, not inheritance).

    .. math::
        \tau_i = -\operatorname{sign}(\omega_i-\omega_j)\,
                 \min\!\left(\eta\, |\omega_i-\omega_j|,\ \mu_r R^* |f_n|\right),
        \qquad \tau_j = -\tau_i,

    a viscous torque (coefficient :math:`\eta`, [force length time]) capped by the
    constant-torque limit :math:`\mu_r R^* f_n` (model "A" of Ai et al., Powder
    Technol. 206, 269 (2011)). The torque pair is a couple, so angular momentum
    is conserved, and its power :math:`\tau_i(\omega_i-\omega_j)\le 0` never
    injects energy. It gives disks a way to stop rolling on a slope, which the
    paper's law lacks.

    Parameters
    ----------
    law : ContactLaw
        The law that provides normal and tangential forces.
    coefficient : float
        :math:`\mu_r \ge 0` (dimensionless).
    viscosity : float, default 1e-3
        :math:`\eta \ge 0` [force length time]; regularises the sign at zero spin.

    Example
    -------
    >>> from granular.contact_laws import LinearSpringDashpot
    >>> law = RollingResistance(LinearSpringDashpot(stiffness=1e4), coefficient=0.1)
    >>> law.history_size
    1
    """

    def __init__(self, law: ContactLaw, coefficient: float, viscosity: float = 1e-3):
        if not isinstance(law, ContactLaw):
            raise GranularError(f"RollingResistance: law must be a ContactLaw instance, got {law!r}; "
                                "wrap e.g. LinearSpringDashpot()")
        self.law = law
        self.coefficient = check_nonnegative("RollingResistance", "coefficient", coefficient)
        self.viscosity = check_nonnegative("RollingResistance", "viscosity", viscosity)
        self.name = f"{law.name}+rolling"
        self.history_size = law.history_size
        self.has_tangential = law.has_tangential

    def normal_force(self, c: Contacts) -> np.ndarray:
        return self.law.normal_force(c)

    def normal_energy(self, c: Contacts) -> np.ndarray:
        return self.law.normal_energy(c)

    def tangential_force(self, c, fn, dt):
        return self.law.tangential_force(c, fn, dt)

    def tangential_energy(self, c):
        return self.law.tangential_energy(c)

    def rolling_torque(self, c: Contacts, fn: np.ndarray) -> np.ndarray:
        w = c.rolling_omega
        cap = self.coefficient * c.effective_radius * np.abs(fn)
        return -np.sign(w) * np.minimum(self.viscosity * np.abs(w), cap)

    def critical_frequency(self, mass, radius, contact_mass=None):
        return self.law.critical_frequency(mass, radius, contact_mass)

    def restitution(self, *args, **kwargs) -> float:
        r"""The wrapped law's normal restitution (same arguments as its ``restitution``).

        A head-on collision does not spin the bodies, so the rolling torque does not change *e*. To
        set the wrapped law from a restitution coefficient, build it with its ``from_restitution``
        and wrap that, e.g.
        ``RollingResistance(LinearSpringDashpot.from_restitution(0.8, stiffness=1e4, mass2=1.0), 0.1)``.

        Example
        -------
        >>> from granular.contact_laws import LinearSpringDashpot
        >>> inner = LinearSpringDashpot.from_restitution(0.8, stiffness=1e4, mass=1.0, mass2=1.0)
        >>> round(RollingResistance(inner, coefficient=0.1).restitution(1.0, 1.0), 12)
        0.8
        """
        if not hasattr(self.law, "restitution"):
            raise GranularError(f"RollingResistance.restitution: the wrapped law {self.law!r} has no restitution(); "
                                "measure it with a two-body collision instead")
        return self.law.restitution(*args, **kwargs)
