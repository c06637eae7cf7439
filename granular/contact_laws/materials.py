r"""A contact law per pair of materials."""

from __future__ import annotations

import numpy as np

from ..contacts import Contacts
from ..errors import GranularError
from .base import ContactForces, ContactLaw

__all__ = ["MaterialTable"]


class MaterialTable(ContactLaw):
    r"""Dispatch each contact to the law of its (unordered) material pair.

    Parameters
    ----------
    laws : dict[(int, int), ContactLaw]
        ``{(a, b): law}``; ``(a, b)`` and ``(b, a)`` are the same pair.
    default : ContactLaw, optional
        Law for pairs not in the table; without it such a contact raises an error.

    Example
    -------
    >>> from granular.contact_laws import LinearSpringDashpot, GallasSokolowski
    >>> table = MaterialTable({(0, 0): LinearSpringDashpot(), (0, 1): GallasSokolowski()})
    >>> table.law_for(1, 0).name
    'gallas-sokolowski'
    """

    name = "material-table"

    def __init__(self, laws: dict, default: ContactLaw | None = None):
        if not isinstance(laws, dict) or not laws:
            raise GranularError("MaterialTable: laws must be a non-empty dict {(a, b): ContactLaw}, "
                                f"got {laws!r}")
        self.laws = {}
        for key, law in laws.items():
            if not (isinstance(key, tuple) and len(key) == 2
                    and all(isinstance(k, (int, np.integer)) and not isinstance(k, bool) and 0 <= k < 2**31
                            for k in key)):
                raise GranularError(f"MaterialTable: keys must be pairs of int material labels in [0, 2**31), "
                                    f"got {key!r}; pass e.g. {{(0, 1): law}}")
            if not isinstance(law, ContactLaw):
                raise GranularError(f"MaterialTable: value for {key} must be a ContactLaw, got {law!r}")
            self.laws[tuple(sorted(int(k) for k in key))] = law
        if default is not None and not isinstance(default, ContactLaw):
            raise GranularError(f"MaterialTable: default must be a ContactLaw or None, got {default!r}; "
                                "pass e.g. default=LinearSpringDashpot()")
        self.default = default
        all_laws = list(self.laws.values()) + ([default] if default is not None else [])
        self.history_size = max(law.history_size for law in all_laws)
        self.has_tangential = any(law.has_tangential for law in all_laws)

    def law_for(self, a: int, b: int) -> ContactLaw:
        """The law for materials ``a`` and ``b``."""
        key = (min(a, b), max(a, b))
        if key in self.laws:
            return self.laws[key]
        if self.default is not None:
            return self.default
        raise GranularError(f"MaterialTable: no law for material pair {key}; add it to the table or pass default=")

    def _groups(self, c: Contacts):
        lo = np.minimum(c.material_i, c.material_j)
        hi = np.maximum(c.material_i, c.material_j)
        key = lo * (1 << 32) + hi
        for k in np.unique(key):
            idx = np.flatnonzero(key == k)
            yield self.law_for(int(k >> 32), int(k & 0xFFFFFFFF)), idx

    def evaluate(self, c: Contacts, dt: float) -> ContactForces:
        n = len(c)
        fn, ft, tau = np.zeros(n), np.zeros(n), None
        hist = np.zeros((self.history_size, n))
        for law, idx in self._groups(c):
            sub = c.subset(idx)
            sub.history = sub.history[: law.history_size]
            f = law.evaluate(sub, dt)
            fn[idx], ft[idx] = f.normal, f.tangential
            hist[: law.history_size, idx] = f.history
            if f.torque is not None:
                tau = np.zeros(n) if tau is None else tau
                tau[idx] = f.torque
        return ContactForces(fn, ft, tau, hist)

    def normal_force(self, c: Contacts) -> np.ndarray:
        return self.evaluate(c, 0.0).normal

    def elastic_energy(self, c: Contacts) -> np.ndarray:
        e = np.zeros(len(c))
        for law, idx in self._groups(c):
            sub = c.subset(idx)
            sub.history = sub.history[: law.history_size]
            e[idx] = law.elastic_energy(sub)
        return e

    def normal_energy(self, c: Contacts) -> np.ndarray:
        e = np.zeros(len(c))
        for law, idx in self._groups(c):
            e[idx] = law.normal_energy(c.subset(idx))
        return e

    def critical_frequency(self, mass, radius, contact_mass=None):
        return max(law.critical_frequency(mass, radius, contact_mass) for law in self.laws.values())
