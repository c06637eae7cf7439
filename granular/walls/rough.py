r"""Rough walls made of fixed spheres (the paper's walls)."""

from __future__ import annotations

import math

import numpy as np
from scipy.spatial import cKDTree

from ..errors import GranularError, check_array, check_positive
from ..grains.base import LENGTH_RANGE
from .base import Wall, WallGeometry, WallPrimitives, check_coordinates

__all__ = ["SphereWall", "RoughWall", "MAX_ELEMENTS"]

#: the most spheres one wall may have
MAX_ELEMENTS = 10_000_000


class SphereWall(Wall):
    r"""A wall made of fixed spheres at arbitrary wall-frame ``centers``.

    Each element acts on a site exactly like another site of diameter
    ``diameters[k]``: the paper's rule, "when any sphere of a grain collides with a
    wall the same forces act on it as if it would have encountered another sphere
    of diameter :math:`d_0` at the collision point".

    Parameters
    ----------
    centers : (n, 2) array_like
        Sphere centres in the wall frame [length].
    diameters : float or (n,) array_like
        Sphere diameters [length].

    Example
    -------
    >>> import numpy as np
    >>> w = SphereWall([[0.0, 0.0], [1.0, 0.0]], 0.5)
    >>> w.n_elements
    2
    """

    def __init__(self, centers, diameters, motion=None, material: int = 0, name: str | None = None):
        super().__init__(motion, material, name)
        c = check_array(type(self).__name__, "centers", centers, (None, 2))
        if c.shape[0] == 0:
            raise GranularError(f"{type(self).__name__}: centers must hold at least one sphere")
        if c.shape[0] > MAX_ELEMENTS:
            raise GranularError(f"{type(self).__name__}: a wall may have at most {MAX_ELEMENTS:_} spheres, got "
                                f"{c.shape[0]:_}; use fewer, larger spheres")
        d = check_array(type(self).__name__, "diameters", diameters,
                        fix=f"pass one positive diameter, or {c.shape[0]} (one per centre)")
        if d.ndim > 1 or (d.ndim == 1 and d.shape[0] != c.shape[0]):
            raise GranularError(f"{type(self).__name__}: diameters must be one number or {c.shape[0]} numbers "
                                f"(one per centre), got shape {d.shape}; pass e.g. diameters=0.5")
        d = check_array(type(self).__name__, "diameters", np.broadcast_to(d, (c.shape[0],)),
                        (c.shape[0],), positive=True, fix="pass positive, finite sphere diameters")
        check_coordinates(type(self).__name__, "centers", c)
        check_coordinates(type(self).__name__, "diameters", d)
        lo, hi = LENGTH_RANGE
        if not np.all((d >= lo) & (d <= hi)):
            bad = float(d[~((d >= lo) & (d <= hi))][0])
            raise GranularError(f"{type(self).__name__}: diameters must lie in [{lo:g}, {hi:g}] (the lengths a grain "
                                f"may have), got {bad!r}; pass sphere diameters in the scene's length unit")
        self.centers = c
        self.radii = 0.5 * d
        self._tree = cKDTree(c)

    @property
    def n_elements(self) -> int:
        return self.centers.shape[0]

    def candidates(self, x, y, radius, skin, t):
        if x.shape[0] == 0:
            e = np.zeros(0, np.int64)
            return e, e
        wx, wy = self.motion.to_wall(x, y, t)
        site_tree = cKDTree(np.column_stack([wx, wy]))
        cut = float(radius.max() + self.radii.max() + skin)
        m = site_tree.sparse_distance_matrix(self._tree, cut, output_type="ndarray")
        site, elem, dist = m["i"].astype(np.int64), m["j"].astype(np.int64), m["v"]
        keep = dist < radius[site] + self.radii[elem] + skin
        site, elem = site[keep], elem[keep]
        order = np.lexsort((elem, site))
        return site[order], elem[order]

    def geometry(self, site, element, x, y, radius, t):
        xs, ys, r = x[site], y[site], radius[site]
        cx, cy = self.motion.to_world(self.centers[element, 0], self.centers[element, 1], t)
        rj = self.radii[element]
        dx, dy = cx - xs, cy - ys
        d = np.hypot(dx, dy)
        with np.errstate(invalid="ignore", divide="ignore"):
            nx = np.where(d > 0, dx / d, 0.0)
            ny = np.where(d > 0, dy / d, -1.0)
        overlap = r + rj - d
        px = xs + nx * (r - 0.5 * overlap)
        py = ys + ny * (r - 0.5 * overlap)
        return WallGeometry(nx, ny, d, overlap, rj, px, py)

    def primitives(self) -> WallPrimitives:
        """The spheres, element ``k`` at ``centers[k]`` with radius ``radii[k]``: how the compiled engine runs the wall.

        >>> SphereWall([[0.0, 0.0], [1.0, 0.0]], 0.5).primitives().radii.tolist()
        [0.25, 0.25]
        """
        if getattr(self, "_primitives", None) is None:      # (made once: the spheres are fixed at construction)
            self._primitives = WallPrimitives(centers=self.centers, radii=self.radii)
        return self._primitives

    def reach(self):
        p = self.motion.pivot
        return float(np.max(np.hypot(self.centers[:, 0] - p[0], self.centers[:, 1] - p[1]) + self.radii))

    def element_positions(self, t):
        x, y = self.motion.to_world(self.centers[:, 0], self.centers[:, 1], t)
        return np.vstack([x, y])


class RoughWall(SphereWall):
    r"""Spheres of diameter ``diameter`` placed every ``spacing`` along the segment ``start`` → ``end``.

    The paper's walls (Gallas & Sokolowski 1993, p. 4-5): :math:`d_0=\sigma/2`,
    "rigidly packed at a distance :math:`\sigma/2` from each other", i.e.
    ``RoughWall(start, end, diameter=0.5 * sigma, spacing=0.5 * sigma)``: touching
    spheres, an "intermediate" roughness. Spheres sit at
    :math:`\mathbf A + k\,s\,\hat u` for :math:`k = 0 \dots \lfloor L/s\rfloor`.

    Example
    -------
    >>> floor = RoughWall((0.0, 0.0), (10.0, 0.0), diameter=0.5, spacing=0.5)
    >>> floor.n_elements
    21
    """

    def __init__(self, start, end, diameter: float, spacing: float | None = None, motion=None,
                 material: int = 0, name: str | None = None):
        o = type(self).__name__
        a = check_coordinates(o, "start", check_array(o, "start", start, (2,)))
        b = check_coordinates(o, "end", check_array(o, "end", end, (2,)))
        diameter = check_positive(o, "diameter", diameter)
        spacing = diameter if spacing is None else check_positive(o, "spacing", spacing)
        L = float(np.hypot(*(b - a)))
        if L <= 0:
            raise GranularError(f"{o}: start and end must differ, got {a.tolist()} twice")
        count = L / spacing
        if not count < MAX_ELEMENTS:    # also catches an infinite length or count
            raise GranularError(f"{o}: length / spacing = {count:.3g} spheres, must be < {MAX_ELEMENTS:_}; "
                                "use a shorter wall or a larger spacing")
        n = int(math.floor(count + 1e-9)) + 1
        u = (b - a) / L
        k = np.arange(n)[:, None]
        super().__init__(a + k * spacing * u, diameter, motion, material, name)
        self.start, self.end, self.diameter, self.spacing = a, b, diameter, spacing
