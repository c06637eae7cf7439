r"""Walls: rigid, massless boundaries on a prescribed motion, removable during a run.

A wall is made of *elements* (one segment, or many fixed spheres). The engine
asks a wall for candidate ``(site, element)`` pairs when it rebuilds its
neighbour lists (:meth:`Wall.candidates`) and, every force evaluation, for the
contact geometry of those candidates (:meth:`Wall.geometry`). Geometry is
computed in the wall's own frame (sites are mapped into it with
:meth:`Motion.to_wall`), so moving and rotating walls cost the same as static
ones. Against a wall the contact law sees a partner of infinite mass moving
with the wall's velocity at the contact point.

Writing a wall: subclass :class:`Wall`, implement :meth:`candidates`,
:meth:`geometry`, :meth:`reach` and :meth:`element_positions`.
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from numbers import Integral

import numpy as np

from ..errors import GranularError
from .motion import Motion, Static

__all__ = ["Wall", "WallGeometry", "COORDINATE_LIMIT", "check_coordinates"]

#: the largest |coordinate| and size of a wall element [length]: squared distances must stay finite
COORDINATE_LIMIT = 1e150


def check_coordinates(owner: str, name: str, values: np.ndarray) -> np.ndarray:
    """Return ``values`` if every entry is within :data:`COORDINATE_LIMIT` in magnitude, else raise.

    The contact geometry squares distances; beyond ~1e154 they overflow float64.

    >>> check_coordinates("FlatWall", "end", np.array([10.0, 0.0])).tolist()
    [10.0, 0.0]
    """
    if np.any(np.abs(values) > COORDINATE_LIMIT):
        raise GranularError(f"{owner}: {name} must lie within +-{COORDINATE_LIMIT:g} length units, got "
                            f"{np.asarray(values).tolist()!r:.80}; the contact geometry squares distances, which "
                            "would overflow float64; rescale your length unit")
    return values


class WallGeometry:
    """Contact geometry of ``n`` site-wall candidate pairs (arrays ``(n,)``, world frame).

    Attributes: ``nx, ny`` (unit normal from the site to the wall), ``distance``
    (site centre to the element's surface point or centre), ``overlap``,
    ``radius_j`` (``inf`` for a flat element), ``px, py`` (contact point).
    """

    __slots__ = ("nx", "ny", "distance", "overlap", "radius_j", "px", "py")

    def __init__(self, nx, ny, distance, overlap, radius_j, px, py):
        self.nx, self.ny, self.distance, self.overlap = nx, ny, distance, overlap
        self.radius_j, self.px, self.py = radius_j, px, py

    def subset(self, idx) -> "WallGeometry":
        return WallGeometry(*(getattr(self, k)[idx] for k in self.__slots__))


class Wall(ABC):
    """Base class of walls.

    Parameters
    ----------
    motion : Motion, optional
        Prescribed rigid motion (default :class:`Static`).
    material : int, default 0
        Material label (selects the law in a :class:`~granular.contact_laws.MaterialTable`).
    name : str, optional
        Used by :meth:`granular.Simulation.remove_wall` and in reports.
    """

    def __init__(self, motion: Motion | None = None, material: int = 0, name: str | None = None):
        if motion is None:
            motion = Static()
        if not isinstance(motion, Motion):
            raise GranularError(f"{type(self).__name__}: motion must be a Motion (Static, Rotation, "
                                f"Translation), got {motion!r}")
        owner = type(self).__name__
        if isinstance(material, bool) or not isinstance(material, Integral) or material < 0:
            raise GranularError(f"{owner}: material must be an integer label >= 0, got {material!r}; "
                                "pass e.g. material=0")
        if name is not None and (not isinstance(name, str) or not name.strip()):
            raise GranularError(f"{owner}: name must be a non-empty str (or None for the class name), got "
                                f"{name!r}; pass e.g. name='floor'")
        self.motion = motion
        self.material = int(material)
        self.name = name or owner
        self.active = True

    # ------------------------------------------------------------ to implement
    @abstractmethod
    def candidates(self, x, y, radius, skin, t) -> tuple[np.ndarray, np.ndarray]:
        """Pairs ``(site, element)`` whose gap is below ``skin``, sorted by site then element."""

    @abstractmethod
    def geometry(self, site, element, x, y, radius, t) -> WallGeometry:
        """Contact geometry of the given pairs, world frame."""

    @abstractmethod
    def reach(self) -> float:
        """Largest distance from the motion's pivot to any part of the wall (for displacement bounds)."""

    @abstractmethod
    def element_positions(self, t) -> np.ndarray:
        """World positions of the wall's elements (for plots), shape ``(2, n_elements)``."""

    @property
    def n_elements(self) -> int:
        """Number of elements (keys of the contact history are ``site * n_elements + element``)."""
        return 1

    # ------------------------------------------------------------ shared
    def velocity_at(self, px, py, t):
        """World velocity of the wall material at points ``(px, py)``."""
        return self.motion.velocity_at(px, py, t)

    def omega(self, t) -> float:
        """Angular velocity of the wall."""
        return self.motion.omega(t)

    def displacement_bound(self, t0: float, t1: float) -> float:
        """An upper bound on how far any wall point moved between ``t0`` and ``t1``."""
        if self.motion.is_static:
            return 0.0
        du = np.hypot(*(self.motion.shift(t1) - self.motion.shift(t0)))
        return float(du + abs(self.motion.angle(t1) - self.motion.angle(t0)) * self.reach())

    def remove(self) -> None:
        """Deactivate the wall (the right wall of the paper's box is removed this way)."""
        self.active = False

    def __repr__(self) -> str:
        return f"{type(self).__name__}(name={self.name!r}, active={self.active})"
