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
:meth:`geometry`, :meth:`reach` and :meth:`element_positions`. A wall made of fixed
spheres and flat segments also says so in :meth:`Wall.primitives` (a
:class:`WallPrimitives`, whose own :meth:`~WallPrimitives.candidates` and
:meth:`~WallPrimitives.geometry` the four methods may delegate to): the compiled
engine builds its kernels' walls from that, so the wall runs compiled as well
(:func:`primitives_of` says whether it does, and why not).
"""

from __future__ import annotations

import functools
from abc import ABC, abstractmethod
from numbers import Integral

import numpy as np

from ..errors import GranularError, check_array, override_below
from .motion import Motion, Static

__all__ = ["Wall", "WallGeometry", "WallPrimitives", "primitives_of", "COORDINATE_LIMIT", "check_coordinates"]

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


class WallPrimitives:
    r"""What a wall is made of in the compiled kernels' terms: fixed spheres and flat segments, in the wall frame.

    A sphere acts on a site as another site of its radius would (:class:`~granular.walls.SphereWall`); a
    segment from :math:`\mathbf A` along :math:`\mathbf D` acts as a :class:`~granular.walls.FlatWall` from
    :math:`\mathbf A` to :math:`\mathbf A + \mathbf D` does (zero thickness, rounded ends, both faces:
    the closest point :math:`\mathbf Q = \mathbf A + s\mathbf D`, :math:`s = \mathrm{clip}((\mathbf p -
    \mathbf A)\cdot\mathbf D / |\mathbf D|^2, 0, 1)`, a partner of infinite radius). The wall's elements
    are numbered spheres first, then segments: sphere ``k`` is element ``k``, segment ``s`` is element
    ``n_spheres + s``; contact memory is keyed ``site * n_elements + element``.

    Parameters
    ----------
    centers : (n_spheres, 2) array_like, optional
        Sphere centres in the wall frame (= the world at t = 0) [length].
    radii : float or (n_spheres,) array_like, optional
        Sphere radii [length], positive.
    starts : (n_segments, 2) array_like, optional
        Segment start points in the wall frame [length].
    directions : (n_segments, 2) array_like, optional
        Segment vectors ``end - start`` [length], non-zero.

    :meth:`candidates` and :meth:`geometry` compute what :meth:`Wall.candidates` and
    :meth:`Wall.geometry` must give for these elements, with NumPy (a wall made of primitives may
    simply delegate to them), and :meth:`reach` the wall's reach from a pivot.

    Example
    -------
    A V of two segments (a hopper with an outlet of width 1 at y = 0) and its contact with a disk:

    >>> import numpy as np
    >>> from granular.walls import Static
    >>> v = WallPrimitives(starts=[[-0.5, 0.0], [0.5, 0.0]], directions=[[-3.0, 3.0], [3.0, 3.0]])
    >>> v.n_spheres, v.n_segments, v.n_elements
    (0, 2, 2)
    >>> x, y, r = np.array([1.5]), np.array([0.5]), np.array([0.5])
    >>> site, element = v.candidates(Static(), x, y, r, 0.1, 0.0)
    >>> site.tolist(), element.tolist()           # touches the right-hand segment, element 1
    ([0], [1])
    >>> g = v.geometry(Static(), site, element, x, y, r, 0.0)
    >>> round(float(g.overlap[0]), 12), round(float(g.nx[0]), 12), float(g.radius_j[0])  # r - 0.5/sqrt(2)
    (0.146446609407, -0.707106781187, inf)
    """

    __slots__ = ("centers", "radii", "starts", "directions")

    def __init__(self, centers=None, radii=None, starts=None, directions=None):
        o = "WallPrimitives"
        c = np.zeros((0, 2)) if centers is None else check_array(o, "centers", centers, (None, 2))
        if radii is None and c.shape[0]:
            raise GranularError(f"{o}: radii must be given with centers ({c.shape[0]} spheres); pass e.g. radii=0.25")
        r = np.zeros(0) if radii is None else check_array(o, "radii", radii, fix="pass one positive radius, or "
                                                            f"{c.shape[0]} (one per centre)")
        if r.ndim > 1 or (r.ndim == 1 and r.shape[0] != c.shape[0]):
            raise GranularError(f"{o}: radii must be one number or {c.shape[0]} numbers (one per centre), got "
                                f"shape {r.shape}; pass e.g. radii=0.25")
        r = np.broadcast_to(r, (c.shape[0],)).astype(np.float64)
        if not np.all(r > 0):
            raise GranularError(f"{o}: radii must be positive, got {r[~(r > 0)][0]!r}; pass sphere radii > 0")
        a = np.zeros((0, 2)) if starts is None else check_array(o, "starts", starts, (None, 2))
        d = np.zeros((0, 2)) if directions is None else check_array(o, "directions", directions, (None, 2))
        if a.shape != d.shape:
            raise GranularError(f"{o}: starts and directions must have the same shape (one direction per segment), "
                                f"got {a.shape} and {d.shape}; pass directions = ends - starts")
        if d.shape[0] and not np.all(d[:, 0] * d[:, 0] + d[:, 1] * d[:, 1] > 0):
            raise GranularError(f"{o}: every direction must be non-zero (a segment of positive length), got "
                                f"{d.tolist()!r:.80}; pass directions = ends - starts of distinct points")
        if c.shape[0] + a.shape[0] == 0:
            raise GranularError(f"{o}: a wall needs at least one sphere or segment; pass centers and radii, or starts "
                                "and directions")
        for name, val in (("centers", c), ("radii", r), ("starts", a), ("directions", d)):
            check_coordinates(o, name, val)
        self.centers = np.ascontiguousarray(c, dtype=np.float64)
        self.radii = np.ascontiguousarray(r, dtype=np.float64)
        self.starts = np.ascontiguousarray(a, dtype=np.float64)
        self.directions = np.ascontiguousarray(d, dtype=np.float64)

    @property
    def n_spheres(self) -> int:
        """Number of spheres (elements ``0 .. n_spheres - 1``)."""
        return int(self.centers.shape[0])

    @property
    def n_segments(self) -> int:
        """Number of segments (elements ``n_spheres ..``)."""
        return int(self.starts.shape[0])

    @property
    def n_elements(self) -> int:
        """Spheres plus segments: what the wall's :attr:`Wall.n_elements` must be."""
        return self.n_spheres + self.n_segments

    def _closest(self, s: int, wx, wy):
        """Wall-frame offsets ``(dx, dy)`` from points to their closest points on segment ``s``."""
        ax, ay = self.starts[s]
        ex, ey = self.directions[s]
        u = np.clip(((wx - ax) * ex + (wy - ay) * ey) / (ex * ex + ey * ey), 0.0, 1.0)
        return ax + u * ex - wx, ay + u * ey - wy

    def candidates(self, motion, x, y, radius, skin, t) -> tuple[np.ndarray, np.ndarray]:
        """Pairs ``(site, element)`` whose gap is below ``skin`` (world sites ``x, y, radius`` (n,), the wall on
        ``motion`` at ``t``), sorted by site then element: what :meth:`Wall.candidates` returns."""
        sites, elems = [np.zeros(0, np.int64)], [np.zeros(0, np.int64)]
        if x.shape[0]:
            wx, wy = motion.to_wall(x, y, t)
            if self.n_spheres:
                from scipy.spatial import cKDTree
                cut = float(radius.max() + self.radii.max() + skin)
                m = cKDTree(np.column_stack([wx, wy])).sparse_distance_matrix(cKDTree(self.centers), cut,
                                                                              output_type="ndarray")
                i, e = m["i"].astype(np.int64), m["j"].astype(np.int64)
                keep = m["v"] < radius[i] + self.radii[e] + skin
                sites.append(i[keep])
                elems.append(e[keep])
            for s in range(self.n_segments):            # (a loop over the wall's few segments, not over grains)
                dx, dy = self._closest(s, wx, wy)
                i = np.flatnonzero(np.hypot(dx, dy) < radius + skin).astype(np.int64)
                sites.append(i)
                elems.append(np.full(i.shape, self.n_spheres + s, np.int64))
        site, elem = np.concatenate(sites), np.concatenate(elems)
        order = np.lexsort((elem, site))
        return site[order], elem[order]

    def geometry(self, motion, site, element, x, y, radius, t) -> WallGeometry:
        """Contact geometry (world frame) of the pairs ``(site, element)`` (n,): what :meth:`Wall.geometry` returns."""
        xs, ys, r = x[site], y[site], radius[site]
        n = site.shape[0]
        nx, ny, d, rj = np.zeros(n), np.zeros(n), np.zeros(n), np.full(n, np.inf)
        sph = element < self.n_spheres
        if np.any(sph):
            e = element[sph]
            cx, cy = motion.to_world(self.centers[e, 0], self.centers[e, 1], t)
            dx, dy = cx - xs[sph], cy - ys[sph]
            ds = np.hypot(dx, dy)
            with np.errstate(invalid="ignore", divide="ignore"):
                nx[sph] = np.where(ds > 0, dx / ds, 0.0)
                ny[sph] = np.where(ds > 0, dy / ds, -1.0)
            d[sph], rj[sph] = ds, self.radii[e]
        wx, wy = motion.to_wall(xs, ys, t)
        for s in np.unique(element[~sph]):               # (the wall's segments, not its contacts)
            on = element == s
            k = int(s) - self.n_spheres
            dx, dy = self._closest(k, wx[on], wy[on])
            ds = np.hypot(dx, dy)
            ex, ey = self.directions[k]
            L = np.hypot(ex, ey)
            with np.errstate(invalid="ignore", divide="ignore"):
                nxw = np.where(ds > 0, dx / ds, ey / L)
                nyw = np.where(ds > 0, dy / ds, -ex / L)
            nx[on], ny[on] = motion.direction(nxw, nyw, t)
            d[on] = ds
        overlap = r + np.where(sph, rj, 0.0) - d
        px = xs + nx * (r - 0.5 * overlap)
        py = ys + ny * (r - 0.5 * overlap)
        return WallGeometry(nx, ny, d, overlap, rj, px, py)

    def reach(self, pivot) -> float:
        """Largest distance from ``pivot`` (2,) to any part of the elements [length]: what :meth:`Wall.reach` returns."""
        px, py = float(pivot[0]), float(pivot[1])
        far = [0.0]
        if self.n_spheres:
            far.append(float(np.max(np.hypot(self.centers[:, 0] - px, self.centers[:, 1] - py) + self.radii)))
        if self.n_segments:
            ends = np.concatenate([self.starts, self.starts + self.directions])
            far.append(float(np.max(np.hypot(ends[:, 0] - px, ends[:, 1] - py))))
        return max(far)

    def points(self) -> np.ndarray:
        """Wall-frame points to draw, ``(2, n_spheres + 2 n_segments)``: the sphere centres, then each segment's
        start and end."""
        ends = np.column_stack([self.starts, self.starts + self.directions]).reshape(-1, 2)
        return np.concatenate([self.centers, ends]).T.copy()

    def __repr__(self) -> str:
        return f"WallPrimitives(n_spheres={self.n_spheres}, n_segments={self.n_segments})"


#: the methods that give a wall's geometry: a class that overrides one of them below the class that writes
#: its :meth:`Wall.primitives` may have changed the shape (see :func:`primitives_of`)
WALL_GEOMETRY_METHODS = ("candidates", "geometry", "n_elements")


@functools.lru_cache(maxsize=None)
def _wall_rule(cls) -> str:
    """Why the class's primitives cannot describe its walls (the rule of :func:`primitives_of`), or ""; once a class."""
    home, where, method = override_below(cls, "primitives", WALL_GEOMETRY_METHODS)
    if home is None or home is Wall:
        return (f"{cls.__name__} writes no primitives() (the fixed spheres and flat segments it is made of, as a "
                "WallPrimitives)")
    if where is not None:
        return (f"{where.__name__} overrides {method} but inherits primitives() from {home.__name__}, which then "
                f"need not describe its shape; write {where.__name__}.primitives() (its spheres and segments as a "
                "WallPrimitives, or None if it has none)")
    return ""


def primitives_of(wall) -> "WallPrimitives | str":
    """The wall's :meth:`Wall.primitives` if they describe it, else a str saying why not (the rule and the fix).

    The compiled engine builds its kernels' walls from these (and runs nothing else). They describe the
    wall when the class that writes ``primitives`` is the class (or a subclass of the class) that writes
    each of :data:`WALL_GEOMETRY_METHODS` (``candidates``, ``geometry``, ``n_elements``): a subclass that
    changes the geometry without writing primitives of its own may have changed the shape, so it does
    not run compiled with its parent's spheres and segments. They must also number as many elements as
    the wall (:attr:`Wall.n_elements`: the keys of its contact memory).

    Example
    -------
    >>> from granular.walls import FlatWall
    >>> primitives_of(FlatWall((0.0, 0.0), (2.0, 0.0))).directions.tolist()
    [[2.0, 0.0]]
    >>> class Bumpy(FlatWall):
    ...     def geometry(self, site, element, x, y, radius, t):
    ...         return super().geometry(site, element, x, y, radius, t)
    >>> print(primitives_of(Bumpy((0.0, 0.0), (2.0, 0.0))))
    Bumpy overrides geometry but inherits primitives() from FlatWall, which then need not describe its shape; write Bumpy.primitives() (its spheres and segments as a WallPrimitives, or None if it has none)
    """
    name = type(wall).__name__
    why = _wall_rule(type(wall))
    if why:
        return why
    prims = wall.primitives()
    if prims is None:
        return f"{name}.primitives() gives None (its shape is not made of fixed spheres and flat segments)"
    if not isinstance(prims, WallPrimitives):
        return f"{name}.primitives() must return a WallPrimitives or None, got {type(prims).__name__}"
    if prims.n_elements != wall.n_elements:
        return (f"{name}.primitives() numbers {prims.n_elements} elements ({prims.n_spheres} spheres, "
                f"{prims.n_segments} segments) but the wall has n_elements = {wall.n_elements} (the keys of its "
                "contact memory); make them agree")
    return prims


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

    def primitives(self) -> WallPrimitives | None:
        """The fixed spheres and flat segments the wall is made of, in its own frame, or None (the default).

        The compiled engine runs a wall from these (:func:`primitives_of` says when it may): each sphere as
        another site of its radius, each segment as a :class:`~granular.walls.FlatWall`'s, all moving on
        the wall's :attr:`motion`. They must describe exactly what :meth:`candidates` and :meth:`geometry`
        compute, element for element (spheres first, then segments; :class:`WallPrimitives`), which is
        simplest when those two delegate to :meth:`WallPrimitives.candidates` and
        :meth:`WallPrimitives.geometry`. None (the default) means the wall is not made of such pieces: it
        runs on the numpy and reference engines only.

        Example
        -------
        >>> from granular.walls import RoughWall
        >>> p = RoughWall((0.0, 0.0), (1.0, 0.0), diameter=0.5).primitives()
        >>> p.n_spheres, p.n_segments, p.radii.tolist()
        (3, 0, [0.25, 0.25, 0.25])
        """
        return None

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
