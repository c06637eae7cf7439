r"""A batch of contacts: the geometry and kinematics every contact law reads.

Conventions (fixed here, once, for the whole library)
----------------------------------------------------
* The unit **normal** :math:`\hat n` points from site *i* to site (or wall) *j*.
* The **overlap** :math:`\delta = r_i + r_j - |\mathbf r_j - \mathbf r_i|` is
  positive when the two touch. A flat wall is a disk of infinite radius.
* The **tangent** is :math:`\hat t = (-n_y, n_x)` (the normal turned 90°
  counter-clockwise).
* The contact point lies inside the overlap region, at distance
  :math:`r_i - \delta/2` from the centre of *i* along :math:`\hat n`.
* The **branch vectors** :math:`\mathbf a_i, \mathbf a_j` run from each body's
  centre of mass to the contact point, and the **relative velocity** of *i*
  with respect to *j* at the contact point is

  .. math:: \mathbf v_{ij} = (\mathbf v_i + \omega_i \times \mathbf a_i)
                            - (\mathbf v_j + \omega_j \times \mathbf a_j),
            \qquad \omega \times \mathbf a = \omega\,(-a_y, a_x).

  Its normal part :math:`v_n = \mathbf v_{ij}\cdot\hat n = \dot\delta` is
  positive while the two approach; :math:`v_t = \mathbf v_{ij}\cdot \hat t`.
* A law returns the **normal force magnitude** :math:`f_n` (positive =
  repulsive) and the **tangential force** :math:`f_t`; the force on *i* is
  :math:`\mathbf F_i = -f_n \hat n + f_t \hat t`, the force on *j* is
  :math:`-\mathbf F_i`, both applied at the contact point, so linear *and*
  angular momentum are conserved exactly. An optional rolling torque
  :math:`\tau` acts on *i* and :math:`-\tau` on *j*.

Example
-------
Two unit disks 0.9 apart along x, the left one moving right at 1:

>>> import numpy as np
>>> c = Contacts.from_arrays(
...     xi=[0.0], yi=[0.0], ri=[0.5], xj=[0.9], yj=[0.0], rj=[0.5],
...     vi=[[1.0], [0.0]], vj=[[0.0], [0.0]])
>>> float(c.overlap[0]), float(c.nx[0]), float(c.vn[0]), float(c.vt[0])
(0.1, 1.0, 1.0, 0.0)
"""

from __future__ import annotations

from dataclasses import dataclass, fields, replace
from functools import cached_property

import numpy as np

__all__ = ["Contacts", "LazyContacts", "ContactSet"]


@dataclass
class Contacts:
    """Geometry and kinematics of ``n`` contacts, all arrays ``(n,)`` float64 unless noted.

    Attributes
    ----------
    i, j : (n,) int64
        Site index of side *i*; site (or wall element) index of side *j*.
    body_i, body_j : (n,) int64
        Owning bodies (``body_j = -1`` for a wall).
    nx, ny : (n,) float64
        Unit normal from *i* to *j*.
    distance : (n,) float64
        Centre distance :math:`d` (flat walls: distance to the closest point of the wall).
    overlap : (n,) float64
        :math:`\\delta > 0` when touching [length].
    radius_i, radius_j : (n,) float64
        Radii (``inf`` for a flat wall).
    mass_i, mass_j : (n,) float64
        Masses of the owning bodies (``inf`` for walls).
    axi, ayi, axj, ayj : (n,) float64
        Branch vectors from the centres of mass to the contact point.
    vn, vt : (n,) float64
        Normal (approach) and tangential relative velocity at the contact point.
    omega_i, omega_j : (n,) float64
        Angular velocities of the two bodies.
    material_i, material_j : (n,) int64
        Material labels.
    history : (k, n) float64
        Per-contact memory of the law (e.g. the tangential spring), ``k = law.history_size``.
    """

    i: np.ndarray
    j: np.ndarray
    body_i: np.ndarray
    body_j: np.ndarray
    nx: np.ndarray
    ny: np.ndarray
    distance: np.ndarray
    overlap: np.ndarray
    radius_i: np.ndarray
    radius_j: np.ndarray
    mass_i: np.ndarray
    mass_j: np.ndarray
    axi: np.ndarray
    ayi: np.ndarray
    axj: np.ndarray
    ayj: np.ndarray
    vn: np.ndarray
    vt: np.ndarray
    omega_i: np.ndarray
    omega_j: np.ndarray
    material_i: np.ndarray
    material_j: np.ndarray
    history: np.ndarray

    # ------------------------------------------------------------ derived values
    def __len__(self) -> int:
        return self.overlap.shape[0]

    @property
    def tx(self) -> np.ndarray:
        """x component of the unit tangent :math:`\\hat t = (-n_y, n_x)`."""
        return -self.ny

    @property
    def ty(self) -> np.ndarray:
        """y component of the unit tangent."""
        return self.nx

    @cached_property
    def effective_radius(self) -> np.ndarray:
        """:math:`R^* = r_i r_j / (r_i + r_j)`; equals :math:`r_i` against a flat wall (computed once per batch)."""
        ri, rj = self.radius_i, self.radius_j
        with np.errstate(invalid="ignore"):
            out = ri * rj / (ri + rj)
        return np.where(np.isinf(rj), ri, out)

    @cached_property
    def effective_mass(self) -> np.ndarray:
        """Reduced mass :math:`m^* = m_i m_j / (m_i + m_j)`; equals :math:`m_i` against a wall (computed once per batch)."""
        mi, mj = self.mass_i, self.mass_j
        with np.errstate(invalid="ignore"):
            out = mi * mj / (mi + mj)
        return np.where(np.isinf(mj), mi, np.where(np.isinf(mi), mj, out))

    @property
    def rolling_omega(self) -> np.ndarray:
        """Relative rolling angular velocity :math:`\\omega_i - \\omega_j`."""
        return self.omega_i - self.omega_j

    def subset(self, mask_or_index) -> "Contacts":
        """The contacts selected by a boolean mask or an index array (copies)."""
        kw = {}
        for f in fields(self):
            a = getattr(self, f.name)
            kw[f.name] = a[:, mask_or_index] if f.name == "history" else a[mask_or_index]
        return Contacts(**kw)

    def copy(self) -> "Contacts":
        """A deep copy."""
        return replace(self, **{f.name: getattr(self, f.name).copy() for f in fields(self)})

    # ------------------------------------------------------------ construction
    @classmethod
    def from_arrays(cls, xi, yi, ri, xj, yj, rj, *, vi=None, vj=None, omega_i=None, omega_j=None,
                    mass_i=None, mass_j=None, com_i=None, com_j=None, history=None,
                    material_i=None, material_j=None) -> "Contacts":
        """Build a batch from site centres, radii and body velocities (for tests and tutorials).

        Parameters
        ----------
        xi, yi, ri, xj, yj, rj : (n,) array_like
            Site centres and radii of the two sides.
        vi, vj : (2, n) array_like, optional
            Centre-of-mass velocities of the owning bodies (default 0).
        omega_i, omega_j : (n,) array_like, optional
            Angular velocities (default 0).
        mass_i, mass_j : (n,) array_like, optional
            Body masses (default 1).
        com_i, com_j : (2, n) array_like, optional
            Centres of mass of the owning bodies (default: the site centres, i.e. disks).
        history : (k, n) array_like, optional
            Law memory (default: zero rows).
        """
        f = lambda a: np.atleast_1d(np.asarray(a, dtype=np.float64))
        xi, yi, ri, xj, yj, rj = map(f, (xi, yi, ri, xj, yj, rj))
        n = xi.shape[0]
        z = np.zeros(n)
        vi = np.zeros((2, n)) if vi is None else np.asarray(vi, float).reshape(2, n)
        vj = np.zeros((2, n)) if vj is None else np.asarray(vj, float).reshape(2, n)
        oi = z.copy() if omega_i is None else f(omega_i)
        oj = z.copy() if omega_j is None else f(omega_j)
        mi = np.ones(n) if mass_i is None else f(mass_i)
        mj = np.ones(n) if mass_j is None else f(mass_j)
        ci = np.vstack([xi, yi]) if com_i is None else np.asarray(com_i, float).reshape(2, n)
        cj = np.vstack([xj, yj]) if com_j is None else np.asarray(com_j, float).reshape(2, n)
        hist = np.zeros((0, n)) if history is None else np.asarray(history, float).reshape(-1, n)
        dx, dy = xj - xi, yj - yi
        d = np.hypot(dx, dy)
        with np.errstate(invalid="ignore", divide="ignore"):
            nx = np.where(d > 0, dx / d, 1.0)
            ny = np.where(d > 0, dy / d, 0.0)
        overlap = ri + rj - d
        px = xi + nx * (ri - 0.5 * overlap)
        py = yi + ny * (ri - 0.5 * overlap)
        idx = np.arange(n, dtype=np.int64)
        mat_i = np.zeros(n, np.int64) if material_i is None else np.asarray(material_i, np.int64)
        mat_j = np.zeros(n, np.int64) if material_j is None else np.asarray(material_j, np.int64)
        return cls.assemble(i=idx, j=idx, body_i=idx, body_j=idx, nx=nx, ny=ny, distance=d,
                            overlap=overlap, radius_i=ri, radius_j=rj, mass_i=mi, mass_j=mj,
                            px=px, py=py, ci=ci, cj=cj, vi=vi, vj=vj, omega_i=oi, omega_j=oj,
                            material_i=mat_i, material_j=mat_j, history=hist)

    @classmethod
    def assemble(cls, *, i, j, body_i, body_j, nx, ny, distance, overlap, radius_i, radius_j,
                 mass_i, mass_j, px, py, ci, cj, vi, vj, omega_i, omega_j, material_i, material_j,
                 history) -> "Contacts":
        """Compute branch vectors and relative velocities from the contact point ``(px, py)``.

        ``ci, cj`` are the ``(2, n)`` centres of mass and ``vi, vj`` the ``(2, n)``
        centre-of-mass velocities of the two sides (for a wall, ``cj`` is any point
        of the wall's rigid motion and ``vj`` the wall velocity at that point).
        """
        # --8<-- [start:assemble]  (this block is shown in docs/concepts/reference-step.md)
        axi, ayi = px - ci[0], py - ci[1]
        axj, ayj = px - cj[0], py - cj[1]
        # velocity of the material point of each body at the contact: v + omega x a
        rvx = (vi[0] - omega_i * ayi) - (vj[0] - omega_j * ayj)
        rvy = (vi[1] + omega_i * axi) - (vj[1] + omega_j * axj)
        vn = rvx * nx + rvy * ny
        vt = -rvx * ny + rvy * nx
        return cls(i=i, j=j, body_i=body_i, body_j=body_j, nx=nx, ny=ny, distance=distance,
                   overlap=overlap, radius_i=radius_i, radius_j=radius_j, mass_i=mass_i,
                   mass_j=mass_j, axi=axi, ayi=ayi, axj=axj, ayj=ayj, vn=vn, vt=vt,
                   omega_i=omega_i, omega_j=omega_j, material_i=material_i,
                   material_j=material_j, history=history)
        # --8<-- [end:assemble]


class LazyContacts(Contacts):
    """A :class:`Contacts` batch whose less used fields are computed on first access.

    The engine builds one batch per force evaluation. A law that reads only
    ``overlap``, ``vn``, ``vt``, ``effective_mass`` and ``history`` (the linear
    spring-dashpot) should not pay for gathering radii, materials or branch
    vectors it never reads, so those are given as zero-argument callables in
    ``lazy`` and evaluated (once) when a law first asks for them. To a law it
    is an ordinary :class:`Contacts`.

    Example
    -------
    >>> import numpy as np
    >>> calls = []
    >>> c = LazyContacts({"radius_i": lambda: calls.append(1) or np.ones(2)}, overlap=np.zeros(2))
    >>> len(calls)                       # nothing computed yet
    0
    >>> float(c.radius_i[0]), float(c.radius_i[1]), len(calls)   # computed once, on first access
    (1.0, 1.0, 1)
    """

    def __init__(self, lazy: dict, **given):   # noqa: D107 (no dataclass __init__: fields may be lazy)
        self.__dict__.update(given)
        self.__dict__["_lazy"] = dict(lazy)

    def __getattr__(self, name):
        lazy = self.__dict__.get("_lazy")
        if lazy is not None and name in lazy:
            value = lazy.pop(name)()
            self.__dict__[name] = value
            return value
        raise AttributeError(f"{type(self).__name__} has no field {name!r}")

    def copy(self) -> Contacts:
        """A deep copy as a plain :class:`Contacts` (every field evaluated)."""
        return Contacts(**{f.name: np.array(getattr(self, f.name), copy=True) for f in fields(self)})


@dataclass
class ContactSet:
    """Touching contacts of one kind at one instant, with their forces.

    ``kind`` is ``"site"`` for grain-grain contacts or the wall's name.
    """

    kind: str
    contacts: Contacts
    forces: "ContactForces"
