r"""Forces on the walls: the total force, its normal and tangential parts, the torque, the load profile.

A wall receives, at every contact point :math:`\mathbf p_c`, minus the force it exerts on the grain
(Newton's third law): :math:`\mathbf F^{\text{wall}}_c = -\mathbf F_c = f_n\hat n - f_t\hat t`
(:mod:`granular.contacts`: :math:`\hat n` points from the grain's site into the wall). For one wall,
summed over its contacts (a rough wall's spheres all belong to it):

.. math:: \mathbf F^{\text{wall}} = \sum_c \mathbf F^{\text{wall}}_c,\qquad
          \tau^{\text{wall}} = \sum_c (\mathbf p_c - \mathbf o)\times\mathbf F^{\text{wall}}_c - \sum_c \tau^{roll}_c,

with :math:`\mathbf u\times\mathbf F = u_x F_y - u_y F_x` and :math:`\tau^{roll}` the rolling torque
of a law that has one (the wall receives its negative). The torque is taken about the point
:math:`\mathbf o` = ``about``; by default the pivot of the wall's motion (``wall.motion.pivot``, the
origin for a static or translating wall): for a wall that turns, the torque its drive must supply.

The wall's **axes**: :math:`\hat u` along the wall, from ``start`` to ``end`` (a sphere wall without
them: the principal axis of its spheres), and the normal :math:`\hat\nu`, perpendicular to
:math:`\hat u` and pointing *from the grains into the wall*: the side its contacts touch it from
(the sum of their contact normals), or without contacts the side of the centre of mass of the free
bodies. Then

* the **normal force** :math:`N = \mathbf F^{\text{wall}}\cdot\hat\nu` [force], positive when the grains
  push on the wall;
* the **tangential force** :math:`T = \mathbf F^{\text{wall}}\cdot\hat u` [force] (on a vertical side
  wall built from bottom to top, :math:`T < 0` is the grains' weight hanging on it by friction).

The **pressure on a segment** of the wall (:func:`wall_load_profile`, :func:`wall_pressure`) is the
normal force of the contacts whose contact point lies over that segment, divided by its length:
a force per length [force/length], the 2D unit of pressure.

Functions
---------
==============================  ===================================================================
:func:`wall_forces`             force, normal, tangential, torque of every wall (:class:`WallForce`)
:func:`wall_load_profile`       normal and tangential force per length along one wall, in bins
:func:`wall_pressure`           the pressure on one segment ``(s_min, s_max)`` of a wall
:class:`WallForceRecorder`      an observer: every wall's force as a time series
==============================  ===================================================================

Example
-------
A disk of weight 10 rests on a floor: the floor carries 10, pointing down (into the floor):

>>> from granular import Simulation, Disk, FlatWall, LinearSpringDashpot
>>> sim = Simulation(law=LinearSpringDashpot(stiffness=1e4, friction=0.0), gravity=(0.0, -10.0),
...                  walls=[FlatWall((-2.0, 0.0), (2.0, 0.0), name="floor")])
>>> _ = sim.add_grains(Disk(1.0, mass=1.0), [[0.5, 0.499]])
>>> f = wall_forces(sim)["floor"]
>>> f.force.round(6).tolist(), round(f.normal, 6), round(f.tangential, 6), f.normal_axis.tolist()
([0.0, -10.0], 10.0, 0.0, [0.0, -1.0])
>>> round(f.torque, 6)                              # about the origin: (0.5, 0) x (0, -10)
-5.0
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from ..errors import GranularError
from .stress import contact_records

__all__ = ["WallForce", "WallLoadProfile", "wall_forces", "wall_axes", "wall_load_profile", "wall_pressure",
           "WallForceRecorder"]


@dataclass(frozen=True)
class WallForce:
    r"""What one wall receives from the grains at one instant.

    Attributes
    ----------
    name : str
        The wall's name.
    force : (2,) float64
        :math:`\mathbf F^{\text{wall}}` [force].
    normal, tangential : float
        :math:`N = \mathbf F\cdot\hat\nu` (> 0: pushed) and :math:`T = \mathbf F\cdot\hat u` [force].
    torque : float
        About ``about`` [force length], counter-clockwise positive.
    about : (2,) float64
        The point the torque is taken about [length].
    n_contacts : int
    tangent_axis, normal_axis : (2,) float64
        :math:`\hat u` and :math:`\hat\nu`.
    t : float
        Simulation time.
    """

    name: str
    force: np.ndarray
    normal: float
    tangential: float
    torque: float
    about: np.ndarray
    n_contacts: int
    tangent_axis: np.ndarray
    normal_axis: np.ndarray
    t: float


def wall_axes(sim, wall, records=None) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    r"""``(origin, u, nu)``: the wall's start, its unit direction and its inward unit normal, world frame, now.

    ``origin`` is where the arc length :math:`s` along the wall is zero (``start``; for a sphere
    wall without it, its first sphere along :math:`\hat u`); :math:`\hat\nu \perp \hat u` points from
    the grains into the wall: along the sum of the contact normals of the wall's contacts
    (``records``, from :func:`~granular.analysis.stress.contact_records`; computed if not given), or,
    without contacts, away from the centre of mass of the free bodies.

    >>> from granular import Simulation, Disk, FlatWall
    >>> sim = Simulation(walls=[FlatWall((0.0, 0.0), (0.0, 5.0), name="left")])
    >>> _ = sim.add_grains(Disk(1.0), [[1.0, 1.0]])
    >>> [a.tolist() for a in wall_axes(sim, "left")]
    [[0.0, 0.0], [0.0, 1.0], [-1.0, 0.0]]
    """
    w = sim.wall(wall) if isinstance(wall, str) else wall
    t = sim.t
    if hasattr(w, "start") and hasattr(w, "end"):
        sx, sy = w.motion.to_world(np.array([w.start[0]]), np.array([w.start[1]]), t)
        d = np.asarray(w.end, float) - np.asarray(w.start, float)
        ux, uy = w.motion.direction(np.array([d[0]]), np.array([d[1]]), t)
        origin = np.array([sx[0], sy[0]], float)
        u = np.array([ux[0], uy[0]], float)
    else:
        e = np.asarray(w.element_positions(t), float)
        c = e.mean(axis=1)
        if e.shape[1] < 2:
            u = np.array([1.0, 0.0])
        else:
            _, vec = np.linalg.eigh(np.cov(e))
            u = vec[:, -1]
        s = u @ (e - c[:, None])
        origin = c + s.min() * u
    u = u / np.hypot(*u)
    nu = np.array([-u[1], u[0]])
    if records is None:
        records = contact_records(sim, walls=True)
    side = float(np.sum(nu @ records.normal[:, records.wall == _wall_index(sim, w)]))
    st = sim.state
    free = ~st.fixed
    if side != 0.0:
        if side < 0:
            nu = -nu
    elif free.any():
        com = st.q[:2, free] @ st.mass[free] / st.mass[free].sum()
        if (com - origin) @ nu > 0:
            nu = -nu
    return origin, u, nu


def _wall_index(sim, wall) -> int:
    names = [w.name for w in sim.walls]
    name = wall if isinstance(wall, str) else getattr(wall, "name", None)
    if name not in names:
        raise GranularError(f"wall forces: no wall named {name!r}; the walls are {names}")
    return names.index(name)


def wall_forces(sim, about=None) -> dict[str, WallForce]:
    r"""The force, normal and tangential force and torque every wall receives now, by wall name.

    Parameters
    ----------
    sim : Simulation
    about : (2,) array_like, optional
        The point every torque is taken about [length]; default each wall's motion pivot.

    Returns
    -------
    dict of str to WallForce
        Every wall of ``sim.walls`` (a removed wall, or one without contacts, with zeros).

    Example
    -------
    See the module docstring.
    """
    rec = contact_records(sim, walls=True)
    fw = -rec.force                                   # what the walls receive
    p = rec.point
    if about is not None:
        o_given = np.asarray(about, float)
        if o_given.shape != (2,) or not np.all(np.isfinite(o_given)):
            raise GranularError(f"wall_forces: about must be a point (x, y) [length], got {about!r}; "
                                "pass e.g. about=(0.0, 0.0)")
    out = {}
    for k, w in enumerate(sim.walls):              # (a loop over walls, not over contacts)
        m = rec.wall == k
        o = o_given if about is not None else np.asarray(w.motion.pivot, float)
        F = fw[:, m].sum(axis=1)
        dx, dy = p[0, m] - o[0], p[1, m] - o[1]
        tau = float(np.sum(dx * fw[1, m] - dy * fw[0, m]) - np.sum(rec.torque[m]))
        _, u, nu = wall_axes(sim, w, rec)
        out[w.name] = WallForce(name=w.name, force=F, normal=float(F @ nu), tangential=float(F @ u), torque=tau,
                                about=np.array(o, float), n_contacts=int(m.sum()), tangent_axis=u, normal_axis=nu,
                                t=float(sim.t))
    return out


@dataclass(frozen=True)
class WallLoadProfile:
    r"""The load along one wall, in bins of arc length :math:`s` from its start.

    Attributes
    ----------
    edges : (k + 1,) float64
        Bin edges in :math:`s` [length].
    normal : (k,) float64
        Normal force per length in each bin [force/length]: the pressure on that segment.
    tangential : (k,) float64
        Tangential force per length [force/length].
    origin, tangent_axis, normal_axis : (2,) float64
        The wall's axes (:func:`wall_axes`).
    """

    edges: np.ndarray
    normal: np.ndarray
    tangential: np.ndarray
    origin: np.ndarray
    tangent_axis: np.ndarray
    normal_axis: np.ndarray

    @property
    def centers(self) -> np.ndarray:
        """``(k,)`` bin centres in :math:`s` [length]."""
        return 0.5 * (self.edges[1:] + self.edges[:-1])

    @property
    def points(self) -> np.ndarray:
        """``(2, k)`` world positions of the bin centres on the wall [length]."""
        return self.origin[:, None] + self.tangent_axis[:, None] * self.centers[None, :]


def wall_load_profile(sim, wall, edges=None, *, bins: int = 20) -> WallLoadProfile:
    r"""Normal and tangential force per length along ``wall`` now (the pressure profile on the wall).

    A contact counts in the bin over which its contact point lies,
    :math:`s = (\mathbf p - \mathbf o)\cdot\hat u`; the bin's normal force divided by its width is the
    pressure on that segment.

    Parameters
    ----------
    sim : Simulation
    wall : str or Wall
    edges : (k + 1,) array_like, optional
        Increasing bin edges in :math:`s` [length]; default ``bins`` equal bins over the wall's length
        (its elements' extent along :math:`\hat u`).
    bins : int, default 20

    Example
    -------
    Two disks of weight 10 on a floor of length 4, in two bins of width 2: 5 per length in each:

    >>> from granular import Simulation, Disk, FlatWall, LinearSpringDashpot
    >>> sim = Simulation(law=LinearSpringDashpot(stiffness=1e4, friction=0.0), gravity=(0.0, -10.0),
    ...                  walls=[FlatWall((0.0, 0.0), (4.0, 0.0), name="floor")])
    >>> _ = sim.add_grains(Disk(1.0, mass=1.0), [[1.0, 0.499], [3.0, 0.499]])
    >>> wall_load_profile(sim, "floor", bins=2).normal.round(6).tolist()
    [5.0, 5.0]
    """
    k = _wall_index(sim, wall)
    w = sim.walls[k]
    rec = contact_records(sim, walls=True)
    origin, u, nu = wall_axes(sim, w, rec)
    if edges is None:
        if isinstance(bins, bool) or not isinstance(bins, (int, np.integer)) or bins < 1:
            raise GranularError(f"wall_load_profile: bins must be a positive int, got {bins!r}; pass e.g. bins=20")
        e = np.asarray(w.element_positions(sim.t), float)
        s = u @ (e - origin[:, None])
        lo, hi = float(s.min()), float(s.max())
        if hasattr(w, "radii"):
            lo, hi = lo - float(np.max(w.radii)), hi + float(np.max(w.radii))
        edges = np.linspace(lo, hi, int(bins) + 1)
    edges = np.asarray(edges, float)
    if edges.ndim != 1 or edges.size < 2 or not np.all(np.isfinite(edges)) or not np.all(np.diff(edges) > 0):
        raise GranularError(f"wall_load_profile: edges must be at least two increasing, finite arc lengths [length], "
                            f"got {np.asarray(edges).ravel()[:5].tolist()!r}; pass e.g. edges=np.linspace(0, L, 21)")
    m = rec.wall == k
    fw = -rec.force[:, m]
    s = u @ (rec.point[:, m] - origin[:, None])
    nb = edges.size - 1
    idx = np.searchsorted(edges, s, side="right") - 1
    ok = (idx >= 0) & (idx < nb)
    width = np.diff(edges)
    fn = np.bincount(idx[ok], weights=(nu @ fw)[ok], minlength=nb) / width
    ft = np.bincount(idx[ok], weights=(u @ fw)[ok], minlength=nb) / width
    return WallLoadProfile(edges=edges, normal=fn, tangential=ft, origin=origin, tangent_axis=u, normal_axis=nu)


def wall_pressure(sim, wall, interval) -> float:
    r"""The pressure on the segment ``interval = (s_min, s_max)`` of ``wall`` [force/length].

    :math:`s` is the arc length from the wall's start along :math:`\hat u` (:func:`wall_axes`); the
    normal force of the contacts over the segment divided by :math:`s_{max} - s_{min}`.

    >>> from granular import Simulation, Disk, FlatWall, LinearSpringDashpot
    >>> sim = Simulation(law=LinearSpringDashpot(stiffness=1e4, friction=0.0), gravity=(0.0, -10.0),
    ...                  walls=[FlatWall((0.0, 0.0), (4.0, 0.0), name="floor")])
    >>> _ = sim.add_grains(Disk(1.0, mass=1.0), [[1.0, 0.499], [3.0, 0.499]])
    >>> round(wall_pressure(sim, "floor", (0.0, 4.0)), 6), round(wall_pressure(sim, "floor", (0.0, 2.0)), 6)
    (5.0, 5.0)
    """
    try:
        s0, s1 = (float(v) for v in interval)
    except (TypeError, ValueError):
        s0 = s1 = float("nan")
    if not (np.isfinite(s0) and np.isfinite(s1) and s1 > s0):
        raise GranularError(f"wall_pressure: interval must be (s_min, s_max) with s_min < s_max, arc lengths along the "
                            f"wall [length], got {interval!r}; pass e.g. interval=(0.0, 1.0)")
    return float(wall_load_profile(sim, wall, [s0, s1]).normal[0])


@dataclass
class WallForceRecorder:
    r"""An observer that records every wall's force (:func:`wall_forces`) as a time series.

    Parameters
    ----------
    about : (2,) array_like, optional
        Passed to :func:`wall_forces`.

    Attributes
    ----------
    records : list of dict
        One :func:`wall_forces` result per call, in time order.

    Example
    -------
    >>> from granular import Simulation, Disk, FlatWall, LinearSpringDashpot
    >>> sim = Simulation(law=LinearSpringDashpot(stiffness=1e4, damping=20.0, friction=0.0), gravity=(0.0, -10.0),
    ...                  walls=[FlatWall((-2.0, 0.0), (2.0, 0.0), name="floor")])
    >>> _ = sim.add_grains(Disk(1.0, mass=1.0), [[0.0, 0.6]])
    >>> rec = WallForceRecorder().attach(sim, every=100)
    >>> sim.run(steps=3000)
    >>> s = rec.series("floor")
    >>> s["t"].shape, s["force"].shape, round(float(s["normal"][-1]), 3)      # the disk's weight, at rest
    ((30,), (30, 2), 10.0)
    """

    about: tuple | None = None
    records: list = field(default_factory=list)

    def __call__(self, sim) -> None:
        self.records.append(wall_forces(sim, about=self.about))

    def attach(self, sim, every: int = 1) -> "WallForceRecorder":
        """Attach to ``sim`` (every ``every`` steps); returns the recorder."""
        sim.attach(self, every=every)
        return self

    def detach(self, sim) -> None:
        """Stop recording ``sim`` (the records are kept)."""
        sim.observers[:] = [(obs, k) for obs, k in sim.observers if obs is not self]

    def series(self, name: str) -> dict[str, np.ndarray]:
        """The time series of wall ``name``: ``t``, ``normal``, ``tangential``, ``torque`` ``(k,)``, ``force`` ``(k, 2)``."""
        if self.records and name not in self.records[0]:
            raise GranularError(f"WallForceRecorder.series: no wall named {name!r}; recorded walls are "
                                f"{sorted(self.records[0])}")
        rs = [r[name] for r in self.records]
        return {"t": np.array([r.t for r in rs]), "force": np.array([r.force for r in rs]).reshape(-1, 2),
                "normal": np.array([r.normal for r in rs]), "tangential": np.array([r.tangential for r in rs]),
                "torque": np.array([r.torque for r in rs])}
