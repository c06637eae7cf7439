r"""Smooth flat walls: line segments."""

from __future__ import annotations

import numpy as np

from ..errors import GranularError, check_array
from .base import Wall, WallGeometry, WallPrimitives, check_coordinates

__all__ = ["FlatWall"]


class FlatWall(Wall):
    r"""A smooth wall along the segment from ``start`` to ``end`` (zero thickness, rounded ends).

    A site of centre :math:`\mathbf p` and radius :math:`r` touches the wall when
    its distance to the closest point of the segment,

    .. math:: \mathbf Q = \mathbf A + s(\mathbf B-\mathbf A),\quad
              s = \operatorname{clip}\!\left(\frac{(\mathbf p-\mathbf A)\cdot(\mathbf B-\mathbf A)}{|\mathbf B-\mathbf A|^2}, 0, 1\right),

    is below :math:`r`; the normal points from :math:`\mathbf p` to :math:`\mathbf Q`,
    the overlap is :math:`r - |\mathbf Q - \mathbf p|` and the wall acts as a
    partner of infinite radius. Both faces are active. The paper notes smooth
    walls cannot hold a pile; use :class:`~granular.walls.RoughWall` for that.

    Parameters
    ----------
    start, end : (2,) array_like
        Segment end points in the wall frame (= world at t = 0) [length].
    motion, material, name :
        See :class:`~granular.walls.Wall`.

    Example
    -------
    >>> import numpy as np
    >>> floor = FlatWall((0.0, 0.0), (10.0, 0.0))
    >>> site, elem = floor.candidates(np.array([5.0]), np.array([0.45]), np.array([0.5]), 0.1, 0.0)
    >>> g = floor.geometry(site, elem, np.array([5.0]), np.array([0.45]), np.array([0.5]), 0.0)
    >>> round(float(g.overlap[0]), 12), float(g.ny[0])
    (0.05, -1.0)
    """

    def __init__(self, start, end, motion=None, material: int = 0, name: str | None = None):
        super().__init__(motion, material, name)
        self.start = check_coordinates("FlatWall", "start", check_array("FlatWall", "start", start, (2,)))
        self.end = check_coordinates("FlatWall", "end", check_array("FlatWall", "end", end, (2,)))
        d = self.end - self.start
        if float(d[0] * d[0] + d[1] * d[1]) <= 0:   # the contact geometry divides by |end - start|^2
            raise GranularError(f"FlatWall: start and end must differ (|end - start|^2 > 0), got "
                                f"start={self.start.tolist()}, end={self.end.tolist()}; give the segment a "
                                "positive length")

    def _closest(self, x, y, t):
        wx, wy = self.motion.to_wall(x, y, t)
        ax, ay = self.start
        ex, ey = self.end - self.start
        s = np.clip(((wx - ax) * ex + (wy - ay) * ey) / (ex * ex + ey * ey), 0.0, 1.0)
        qx, qy = ax + s * ex, ay + s * ey
        return wx, wy, qx - wx, qy - wy

    def candidates(self, x, y, radius, skin, t):
        _, _, dx, dy = self._closest(x, y, t)
        d = np.hypot(dx, dy)
        site = np.flatnonzero(d < radius + skin).astype(np.int64)
        return site, np.zeros_like(site)

    def geometry(self, site, element, x, y, radius, t):
        xs, ys, r = x[site], y[site], radius[site]
        _, _, dx, dy = self._closest(xs, ys, t)
        d = np.hypot(dx, dy)
        ex, ey = self.end - self.start
        L = np.hypot(ex, ey)
        with np.errstate(invalid="ignore", divide="ignore"):
            nxw = np.where(d > 0, dx / d, ey / L)
            nyw = np.where(d > 0, dy / d, -ex / L)
        nx, ny = self.motion.direction(nxw, nyw, t)
        overlap = r - d
        px = xs + nx * (r - 0.5 * overlap)
        py = ys + ny * (r - 0.5 * overlap)
        return WallGeometry(nx, ny, d, overlap, np.full(site.shape, np.inf), px, py)

    def primitives(self) -> WallPrimitives:
        """One segment, from ``start`` along ``end - start`` (element 0): how the compiled engine runs the wall.

        >>> FlatWall((1.0, 0.0), (4.0, 0.0)).primitives().directions.tolist()
        [[3.0, 0.0]]
        """
        if getattr(self, "_primitives", None) is None:      # (made once: the segment is fixed at construction)
            self._primitives = WallPrimitives(starts=self.start[None, :], directions=(self.end - self.start)[None, :])
        return self._primitives

    def reach(self):
        p = self.motion.pivot
        return float(max(np.hypot(*(self.start - p)), np.hypot(*(self.end - p))))

    def element_positions(self, t):
        x, y = self.motion.to_world(np.array([self.start[0], self.end[0]]),
                                    np.array([self.start[1], self.end[1]]), t)
        return np.vstack([x, y])
