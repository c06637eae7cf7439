r"""The simulation state: a struct of arrays for bodies and their sites.

Layout
------
``granular`` stores everything *coordinate-major*: a planar vector field over
``n`` entities is a ``(2, n)`` array whose rows are the x and the y components,
and the generalised coordinates of the rigid bodies are a ``(3, n)`` array

.. math:: q = (x, y, \theta), \qquad v = \dot q = (v_x, v_y, \omega).

Rows are contiguous, so gathering ``x[i]`` for a batch of contacts is a fast
1-D fancy index (much faster than indexing an ``(n, 2)`` array by rows). The
familiar ``(n, 2)`` views are available as properties (:attr:`State.position`,
:attr:`State.velocity`, :attr:`State.site_position`).

A *body* is a rigid grain (its centre of mass, angle, velocities, mass and
moment of inertia); a *site* is one disk of a body (owning body, body-frame
offset, radius, world position). A disk grain is one body with one site at
offset zero; a dimer is one body with two sites. No Python object per grain is
used during a step.

Example
-------
>>> import numpy as np
>>> from granular.state import State
>>> s = State.empty()
>>> b = s.add_bodies(position=[[0.0, 0.0], [2.0, 0.0]], mass=[1.0, 1.0], inertia=[0.125, 0.125])
>>> s.add_sites(body=b, offset=np.zeros((2, 2)), radius=[0.5, 0.5])
array([0, 1])
>>> s.update_sites()
>>> s.site_position.tolist()
[[0.0, 0.0], [2.0, 0.0]]
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from .errors import GranularError, check_array

__all__ = ["State"]


def _empty(shape) -> np.ndarray:
    return np.zeros(shape, dtype=np.float64)


@dataclass
class State:
    """Struct of arrays holding all bodies and sites.

    Attributes
    ----------
    q : (3, n_bodies) float64
        Generalised coordinates ``x, y`` of the centre of mass [length] and the
        angle ``theta`` [rad] of each body.
    v : (3, n_bodies) float64
        Velocities ``vx, vy`` [length/time] and angular velocity ``omega`` [rad/time].
    mass : (n_bodies,) float64
        Mass of each body [mass], positive and finite (a fixed body keeps its mass but feels no force).
    inertia : (n_bodies,) float64
        Moment of inertia about the centre of mass [mass length^2].
    fixed : (n_bodies,) bool
        Fixed bodies feel no force: their acceleration is zero.
    site_body : (n_sites,) int64
        Index of the body owning each site.
    site_offset : (2, n_sites) float64
        Body-frame position of each site centre relative to its body's centre of mass.
    site_radius : (n_sites,) float64
        Radius of each site [length].
    site_material : (n_sites,) int64
        Material label of each site (selects the contact law in a material table).
    site_pos : (2, n_sites) float64
        World position of each site centre; refreshed by :meth:`update_sites`.
    t : float
        Simulation time.
    step : int
        Number of completed time steps.
    """

    q: np.ndarray = field(default_factory=lambda: _empty((3, 0)))
    v: np.ndarray = field(default_factory=lambda: _empty((3, 0)))
    mass: np.ndarray = field(default_factory=lambda: _empty(0))
    inertia: np.ndarray = field(default_factory=lambda: _empty(0))
    fixed: np.ndarray = field(default_factory=lambda: np.zeros(0, dtype=bool))
    site_body: np.ndarray = field(default_factory=lambda: np.zeros(0, dtype=np.int64))
    site_offset: np.ndarray = field(default_factory=lambda: _empty((2, 0)))
    site_radius: np.ndarray = field(default_factory=lambda: _empty(0))
    site_material: np.ndarray = field(default_factory=lambda: np.zeros(0, dtype=np.int64))
    site_pos: np.ndarray = field(default_factory=lambda: _empty((2, 0)))
    t: float = 0.0
    step: int = 0

    # ------------------------------------------------------------------ building
    @classmethod
    def empty(cls) -> "State":
        """A state with no bodies and no sites."""
        return cls()

    @property
    def n_bodies(self) -> int:
        """Number of bodies."""
        return self.q.shape[1]

    @property
    def n_sites(self) -> int:
        """Number of sites."""
        return self.site_radius.shape[0]

    def add_bodies(self, position, mass, inertia, angle=None, velocity=None, omega=None,
                   fixed=None) -> np.ndarray:
        """Append bodies; return their indices, shape ``(n_new,)``.

        Parameters
        ----------
        position : (n_new, 2) array_like
            Centre-of-mass positions.
        mass, inertia : (n_new,) array_like
            Positive masses and moments of inertia.
        angle, omega : (n_new,) array_like, optional
            Initial angles and angular velocities (default 0).
        velocity : (n_new, 2) array_like, optional
            Initial velocities (default 0).
        fixed : (n_new,) array_like of bool, optional
            Whether each body is fixed (default False).
        """
        pos = check_array("State", "position", position, (None, 2))
        n = pos.shape[0]
        mass = check_array("State", "mass", np.broadcast_to(mass, (n,)), (n,), positive=True)
        inertia = check_array("State", "inertia", np.broadcast_to(inertia, (n,)), (n,), positive=True)
        ang = np.zeros(n) if angle is None else check_array("State", "angle", np.broadcast_to(angle, (n,)), (n,))
        vel = np.zeros((n, 2)) if velocity is None else check_array(
            "State", "velocity", np.broadcast_to(velocity, (n, 2)), (n, 2))
        om = np.zeros(n) if omega is None else check_array("State", "omega", np.broadcast_to(omega, (n,)), (n,))
        fx = np.zeros(n, bool) if fixed is None else np.broadcast_to(np.asarray(fixed, bool), (n,))
        start = self.n_bodies
        self.q = np.concatenate([self.q, np.vstack([pos.T, ang[None]])], axis=1)
        self.v = np.concatenate([self.v, np.vstack([vel.T, om[None]])], axis=1)
        self.mass = np.concatenate([self.mass, mass])
        self.inertia = np.concatenate([self.inertia, inertia])
        self.fixed = np.concatenate([self.fixed, fx])
        return np.arange(start, start + n)

    def add_sites(self, body, offset, radius, material=0) -> np.ndarray:
        """Append sites; return their indices, shape ``(n_new,)``.

        Parameters
        ----------
        body : (n_new,) array_like of int
            Owning body of each site (must exist).
        offset : (n_new, 2) array_like
            Body-frame offsets of the site centres from the body's centre of mass.
        radius : (n_new,) array_like
            Positive site radii.
        material : int or (n_new,) array_like of int
            Material labels.
        """
        body = np.asarray(body, dtype=np.int64).reshape(-1)
        n = body.shape[0]
        if n and (body.min() < 0 or body.max() >= self.n_bodies):
            raise GranularError(
                f"State: site body indices must be in [0, {self.n_bodies}), got range "
                f"[{body.min()}, {body.max()}]; add the bodies first with add_bodies")
        off = check_array("State", "offset", offset, (n, 2))
        rad = check_array("State", "radius", np.broadcast_to(radius, (n,)), (n,), positive=True)
        mat = np.broadcast_to(np.asarray(material, dtype=np.int64), (n,))
        start = self.n_sites
        self.site_body = np.concatenate([self.site_body, body])
        self.site_offset = np.concatenate([self.site_offset, off.T], axis=1)
        self.site_radius = np.concatenate([self.site_radius, rad])
        self.site_material = np.concatenate([self.site_material, mat])
        self.site_pos = np.concatenate([self.site_pos, _empty((2, n))], axis=1)
        return np.arange(start, start + n)

    # ------------------------------------------------------------------ kinematics
    @property
    def all_offsets_zero(self) -> bool:
        """True when every site sits at its body's centre (every grain is a disk)."""
        return not np.any(self.site_offset)

    def site_world_offsets(self, q: np.ndarray | None = None) -> np.ndarray:
        """World-frame offsets ``R(theta) @ offset`` of every site, shape ``(2, n_sites)``."""
        q = self.q if q is None else q
        th = q[2][self.site_body]
        c, s = np.cos(th), np.sin(th)
        ox, oy = self.site_offset
        return np.vstack([c * ox - s * oy, s * ox + c * oy])

    def update_sites(self, q: np.ndarray | None = None) -> None:
        """Recompute :attr:`site_pos` from the body coordinates ``q`` (default :attr:`q`).

        .. math:: \\mathbf r_s = \\mathbf X_{b(s)} + R(\\theta_{b(s)})\\,\\mathbf a_s
        """
        q = self.q if q is None else q
        b = self.site_body
        if self.all_offsets_zero:
            self.site_pos[0] = q[0][b]
            self.site_pos[1] = q[1][b]
        else:
            w = self.site_world_offsets(q)
            self.site_pos[0] = q[0][b] + w[0]
            self.site_pos[1] = q[1][b] + w[1]

    # ------------------------------------------------------------------ totals over the free bodies
    def kinetic_energy(self) -> float:
        r"""Translational plus rotational kinetic energy :math:`\sum \tfrac12 m v^2 + \tfrac12 I\omega^2` of the free bodies.

        >>> s = State.empty()
        >>> _ = s.add_bodies(position=[[0.0, 0.0], [1.0, 0.0]], mass=[2.0, 3.0], inertia=[1.0, 1.0],
        ...                  velocity=[[1.0, 0.0], [2.0, 0.0]], omega=[2.0, 0.0], fixed=[False, True])
        >>> s.kinetic_energy()             # 1/2 2 1^2 + 1/2 1 2^2; the fixed body is left out
        3.0
        """
        free = ~self.fixed
        return 0.5 * float(np.sum(self.mass[free] * (self.v[0][free] ** 2 + self.v[1][free] ** 2))
                           + np.sum(self.inertia[free] * self.v[2][free] ** 2))

    def momentum(self) -> np.ndarray:
        r"""Total linear momentum :math:`\sum m\mathbf v` of the free bodies, shape (2,)."""
        free = ~self.fixed
        return np.array([np.sum(self.mass[free] * self.v[0][free]), np.sum(self.mass[free] * self.v[1][free])])

    def angular_momentum(self, origin=(0.0, 0.0)) -> float:
        r"""Total angular momentum :math:`\sum m\,(\mathbf X-\mathbf o)\times\mathbf v + I\omega` of the free bodies about ``origin``."""
        free = ~self.fixed
        x = self.q[0][free] - origin[0]
        y = self.q[1][free] - origin[1]
        m = self.mass[free]
        return float(np.sum(m * (x * self.v[1][free] - y * self.v[0][free]) + self.inertia[free] * self.v[2][free]))

    # ------------------------------------------------------------------ views
    @property
    def position(self) -> np.ndarray:
        """Centre-of-mass positions as an ``(n_bodies, 2)`` view."""
        return self.q[:2].T

    @property
    def angle(self) -> np.ndarray:
        """Body angles, shape ``(n_bodies,)`` [rad] (a view)."""
        return self.q[2]

    @property
    def velocity(self) -> np.ndarray:
        """Centre-of-mass velocities as an ``(n_bodies, 2)`` view."""
        return self.v[:2].T

    @property
    def omega(self) -> np.ndarray:
        """Angular velocities, shape ``(n_bodies,)`` [rad/time] (a view)."""
        return self.v[2]

    @property
    def site_position(self) -> np.ndarray:
        """World positions of the site centres as an ``(n_sites, 2)`` view."""
        return self.site_pos.T

    def copy(self) -> "State":
        """A deep copy (all arrays copied)."""
        return State(**{k: (v.copy() if isinstance(v, np.ndarray) else v) for k, v in self.__dict__.items()})
