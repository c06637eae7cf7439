r"""The :class:`Grain` base class: a rigid cluster of glued disks.

Following Gallas & Sokolowski (1993, Fig. 1), a grain is ``M`` disks ("sites",
"centres of force") glued rigidly together. Contacts act between sites; the
grain moves as one rigid body with a mass :math:`m` and a polar moment of
inertia :math:`I` about its centre of mass.

A grain object is a *template*: it holds the body-frame layout of the sites
and the mass properties, and nothing about where the grain is. The simulation
copies its arrays into the struct-of-arrays :class:`granular.state.State`
(one body, ``n_sites`` sites with ``site_offset = R(theta) @ offset``).

Mass model
----------
The areal density :math:`\rho` [mass/length^2] is uniform over the grain's shape.
Two shapes can carry it (``mass_model``):

``"exact"`` (default)
    the union of the disks, each overlap counted once
    (:func:`granular.grains.geometry.union_properties`): the physical shape drawn
    in the paper's Fig. 1;
``"sum"``
    the disks added up, overlaps counted twice
    (:func:`granular.grains.geometry.sum_properties`): a common shortcut, kept
    for comparison.

Then :math:`m = \rho A` and :math:`I = \rho J`, with :math:`A` and :math:`J` (the
polar second moment of area about the centroid) of the chosen model. If the
``mass`` is given instead (the paper gives every grain :math:`m = 1` g whatever
its shape), :math:`\rho = m / A` and :math:`I = m J / A`. The body frame is
centred on the centroid of the chosen model, which is the centre of mass
(offset components within ``1e-14`` of the grain size of zero are rounded to
exactly zero, so a disk's offset is exactly 0 and symmetric grains stay symmetric).

Writing a grain
---------------
1. Subclass :class:`Grain`; in ``__init__`` validate and store your own
   parameters, then call ``super().__init__(density=..., mass=..., mass_model=...,
   material=...)`` last (it calls :meth:`Grain._sites` and freezes the object).
2. Implement :meth:`Grain._sites` returning ``(centers (M, 2), radii (M,))`` in any
   frame; the base class moves the centroid to the origin and computes everything else.
3. Optionally implement :meth:`Grain._repr_params` (your parameters, for ``repr``).
4. Run :func:`granular.testing.grains.check_grain` on an instance.

Example
-------
>>> import numpy as np
>>> from granular.grains.base import Grain
>>> class Triangle(Grain):
...     '''Three equal disks on the corners of an equilateral triangle.'''
...     def __init__(self, side=1.0, **common):
...         self.side = side
...         super().__init__(**common)
...     def _sites(self):
...         angles = np.array([0.0, 2.0, 4.0]) * np.pi / 3
...         centers = self.side / np.sqrt(3) * np.c_[np.cos(angles), np.sin(angles)]
...         return centers, np.full(3, 0.5)
>>> g = Triangle(side=1.0, mass=1.0)
>>> g.n_sites, g.mass, np.round(g.offsets.sum(axis=0), 12).tolist()
(3, 1.0, [0.0, 0.0])
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from numbers import Integral

import numpy as np

from granular.errors import GranularError, check_array, check_choice, check_positive
from granular.grains.geometry import UnionProperties, _covered_mask, sum_properties, union_properties

__all__ = ["Grain", "MASS_MODELS", "MAX_SITES", "LENGTH_RANGE", "MAX_SPAN"]

#: the mass models a grain can use, and what they mean
MASS_MODELS = {
    "exact": "uniform density over the union of the disks (overlaps counted once)",
    "sum": "uniform density over each disk, overlaps counted twice (the naive sum of disks)",
}


#: offsets within this fraction of the grain size of zero are set to exactly 0 (rounding noise)
_SNAP = 1e-14

#: the most disks one grain may have (the mass properties and the covered-disk test cost O(M^2))
MAX_SITES = 1000
#: site radii and centre coordinates must lie within this range [length]: the second moment of area grows
#: as r^4, which must stay a normal float64 (1e-50^4 = 1e-200, 1e50^4 = 1e200)
LENGTH_RANGE = (1e-50, 1e50)
#: largest spread of a grain's site centres, in units of its smallest radius: beyond it the coordinates'
#: rounding (their ulp) is no longer small against the radii and the union geometry loses its digits
MAX_SPAN = 1e6


def _readonly(a: np.ndarray) -> np.ndarray:
    a = np.array(a, dtype=np.float64)
    a.setflags(write=False)
    return a


class Grain(ABC):
    r"""Abstract rigid grain made of ``M`` glued disks ("sites").

    Parameters
    ----------
    density : float, optional
        Areal density :math:`\rho` [mass/length^2], > 0. Default 1.0 when ``mass``
        is not given. Give ``density`` or ``mass``, not both.
    mass : float, optional
        Grain mass [mass], > 0. If given, ``density = mass / area``.
    mass_model : {"exact", "sum"}, default "exact"
        Which shape carries the density: the exact union of the disks or the naive
        sum of disks (see the module docstring and :data:`MASS_MODELS`).
    material : int, default 0
        Material label (>= 0) of every site of the grain; selects the contact law
        in a material table.

    Attributes
    ----------
    offsets : (M, 2) float64, read-only
        Body-frame site centres [length]; the centroid of the shape (the centre of
        mass) is at the origin.
    radii, diameters : (M,) float64, read-only
        Site radii and diameters [length].
    n_sites : int
        ``M``.
    area : float
        Area of the chosen mass model [length^2] (for ``"sum"`` overlaps count twice).
    shape_area : float
        Exact area of the union of the disks [length^2], whatever the mass model
        (use it for packing fractions).
    density, mass, inertia : float
        :math:`\rho`, :math:`m = \rho A` [mass] and :math:`I = \rho J` [mass length^2],
        :math:`J` the polar second moment of area about the centre of mass.
    bounding_radius : float
        :math:`\max_k (|\mathbf a_k| + r_k)`: the smallest disk about the centre of
        mass that holds the whole grain [length].
    mass_model : str
        ``"exact"`` or ``"sum"``.
    material : int
        Material label.

    Grains are immutable: attributes cannot be set after construction and the
    arrays are read-only, so one grain object can safely serve as the template of
    many bodies.

    Limits: at most :data:`MAX_SITES` sites; radii and centre coordinates within
    :data:`LENGTH_RANGE` (the second moment grows as :math:`r^4` and must stay a
    float64); density, mass and inertia must come out finite and positive.
    Anything else raises :class:`~granular.errors.GranularError`.
    """

    # ------------------------------------------------------------------ building
    def __init__(self, *, density=None, mass=None, mass_model="exact", material=0):
        owner = type(self).__name__
        check_choice(owner, "mass_model", mass_model, MASS_MODELS)
        if isinstance(material, bool) or not isinstance(material, Integral) or material < 0:
            raise GranularError(f"{owner}: material must be an integer label >= 0, got {material!r}; "
                                "pass e.g. material=0")
        if density is not None and mass is not None:
            raise GranularError(f"{owner}: give density or mass, not both, got density={density!r} and "
                                f"mass={mass!r}; drop one (the other follows from the area)")
        if density is not None:
            density = check_positive(owner, "density", density,
                                     fix="pass a positive areal density [mass/length^2]")
        if mass is not None:
            mass = check_positive(owner, "mass", mass, fix="pass a positive grain mass")

        with np.errstate(all="ignore"):      # an overflowing layout (inf, NaN) is refused just below
            centers, radii = self._sites()
        centers = check_array(owner, "site centers", centers, (None, 2),
                              fix="_sites() must return finite (M, 2) centres")
        m = centers.shape[0]
        if m == 0:
            raise GranularError(f"{owner}: a grain needs at least one site, got {m}; "
                                "_sites() must return M >= 1 disks")
        radii = check_array(owner, "site radii", radii, (m,), positive=True,
                            fix="_sites() must return M positive, finite radii")
        if m > MAX_SITES:
            raise GranularError(f"{owner}: a grain may have at most {MAX_SITES} sites, got {m}; "
                                "build a coarser grain (its mass properties cost O(M^2))")
        lo, hi = LENGTH_RANGE
        r_min, extent = float(np.min(radii)), float(max(np.max(np.abs(centers)), np.max(radii)))
        if r_min < lo or extent > hi:
            raise GranularError(f"{owner}: site radii and centre coordinates must lie within [{lo:g}, {hi:g}] "
                                f"length units, got radii from {r_min!r} and coordinates up to {extent!r}; "
                                "choose a length unit near the grain size (the second moment ~ r^4 must fit "
                                "in float64)")
        span = float(np.max(np.ptp(centers, axis=0))) if m > 1 else 0.0
        if span > MAX_SPAN * r_min:
            raise GranularError(f"{owner}: the sites spread over {span:.4g} length units, more than {MAX_SPAN:g} "
                                f"times the smallest radius {r_min:.4g}: the disk geometry (lens areas) would be "
                                "lost in rounding; a grain is a compact cluster of disks, bring the centres closer")

        compute = union_properties if mass_model == "exact" else sum_properties
        with np.errstate(all="ignore"):       # extreme densities are caught by the checks below
            props = compute(centers, radii)
            shape_area = props.area if mass_model == "exact" else union_properties(centers, radii).area
        offsets = centers - props.centroid
        size = float(np.max(np.abs(offsets)) + np.max(radii))
        offsets[np.abs(offsets) <= _SNAP * size] = 0.0   # rounding noise: a disk sits exactly at 0
        # A disk inside another (e.g. the two coincident disks of a dimer with e = 0) can never touch
        # anything its cover does not touch first: as a contact site it would only count contacts twice
        # (a wall contact twice, a grain-grain contact four times). It stays part of the shape (and of
        # the mass model) but is not a contact site: see contact_mask.
        mask = ~_covered_mask(centers, radii, 1e-12 * float(np.max(radii)))
        mask.setflags(write=False)
        self._contact_mask = mask
        if density is None:
            density = 1.0 if mass is None else mass / props.area
        self._offsets = _readonly(offsets)
        self._radii = _readonly(radii)
        self._diameters = _readonly(2.0 * radii)
        self._properties = UnionProperties(area=props.area, centroid=np.zeros(2),
                                           second_moment=props.second_moment)
        self._shape_area = float(shape_area)
        self._density = float(density)
        self._mass = float(mass) if mass is not None else float(density * props.area)
        self._inertia = float(self._mass * props.second_moment / props.area)
        self._mass_given = mass is not None
        self._mass_model = mass_model
        self._material = int(material)
        self._bounding_radius = float(np.max(np.hypot(offsets[:, 0], offsets[:, 1]) + radii))
        for what, value in (("area", props.area), ("second moment of area", props.second_moment),
                            ("density", self._density), ("mass", self._mass), ("inertia", self._inertia)):
            check_positive(owner, what, value,
                           fix=f"the grain's {what} left the float64 range (density x area or mass x size^2 "
                               "over- or underflows); choose units in which density, mass and size are "
                               "nearer 1")
        self._frozen = True

    @abstractmethod
    def _sites(self) -> tuple[np.ndarray, np.ndarray]:
        """Return ``(centers, radii)``: ``(M, 2)`` site centres in any frame and ``(M,)`` radii."""

    def _repr_params(self) -> dict:
        """The subclass's own constructor parameters, in order, for :meth:`__repr__` (a subclass's hook)."""
        return {}

    def parameters(self) -> dict:
        """The constructor parameters that build this grain again, unrounded: ``type(g)(**g.parameters())``.

        The subclass's own parameters (its ``_repr_params()``, e.g. ``elongation`` and ``diameter``
        of a dimer), then ``mass`` if it was given or else ``density``, then ``mass_model`` and
        ``material``, so that the rebuilt grain has the same mass properties (what
        :func:`granular.checkpoint_file.grain_spec` writes to a checkpoint).

        >>> from granular import Dimer
        >>> g = Dimer(elongation=0.5, mass=2.0)
        >>> g.parameters()
        {'elongation': 0.5, 'diameter': 1.0, 'diameter2': 1.0, 'mass': 2.0, 'mass_model': 'exact', 'material': 0}
        >>> Dimer(**g.parameters()).inertia == g.inertia
        True
        """
        params = dict(self._repr_params())
        if self._mass_given:
            params["mass"] = self.mass
        else:
            params["density"] = self.density
        params["mass_model"] = self.mass_model
        params["material"] = self.material
        return params

    def __setattr__(self, name, value):
        if getattr(self, "_frozen", False):
            raise AttributeError(f"{type(self).__name__} is immutable: cannot set {name!r}; "
                                 "build a new grain with the parameters you want")
        super().__setattr__(name, value)

    def __setstate__(self, state):
        # unpickling or deep-copying makes fresh, writeable arrays: make them read-only again
        for value in state.values():
            if isinstance(value, np.ndarray):
                value.setflags(write=False)
        self.__dict__.update(state)

    def __delattr__(self, name):
        raise AttributeError(f"{type(self).__name__} is immutable: cannot delete {name!r}")

    # ------------------------------------------------------------------ geometry
    @property
    def offsets(self) -> np.ndarray:
        """Body-frame site centres, ``(M, 2)`` float64, read-only; centre of mass at the origin."""
        return self._offsets

    @property
    def radii(self) -> np.ndarray:
        """Site radii, ``(M,)`` float64, read-only [length]."""
        return self._radii

    @property
    def diameters(self) -> np.ndarray:
        """Site diameters ``2 * radii``, ``(M,)`` float64, read-only [length]."""
        return self._diameters

    @property
    def contact_mask(self) -> np.ndarray:
        """``(M,)`` bool: the sites that can touch anything, i.e. not lying inside another site.

        A simulation uses only these as contact sites; a covered disk would only repeat its cover's
        contacts (counting a wall contact twice, a grain-grain contact four times for two ``e = 0``
        dimers).

        >>> from granular.grains import Dimer
        >>> Dimer(0.0).contact_mask.tolist(), Dimer(0.5).contact_mask.tolist()
        ([True, False], [True, True])
        """
        return self._contact_mask

    @property
    def n_sites(self) -> int:
        """Number of sites ``M``."""
        return int(self._radii.shape[0])

    @property
    def bounding_radius(self) -> float:
        """Radius of the smallest origin-centred disk holding the grain, ``max(|offset| + radius)``."""
        return self._bounding_radius

    @property
    def properties(self) -> UnionProperties:
        """Area, centroid (zero) and second moment of the chosen mass model, in the body frame."""
        return self._properties

    @property
    def area(self) -> float:
        """Area of the chosen mass model [length^2]."""
        return self._properties.area

    @property
    def shape_area(self) -> float:
        """Exact area of the union of the disks [length^2], independent of the mass model."""
        return self._shape_area

    # ------------------------------------------------------------------ mass
    @property
    def density(self) -> float:
        """Areal density :math:`\\rho` [mass/length^2]."""
        return self._density

    @property
    def mass(self) -> float:
        """Mass :math:`m = \\rho A` [mass]."""
        return self._mass

    @property
    def inertia(self) -> float:
        """Polar moment of inertia about the centre of mass, :math:`I = \\rho J = m J / A` [mass length^2]."""
        return self._inertia

    @property
    def mass_model(self) -> str:
        """``"exact"`` or ``"sum"``."""
        return self._mass_model

    @property
    def material(self) -> int:
        """Material label of the grain's sites."""
        return self._material

    # ------------------------------------------------------------------ kinematics
    def rotated(self, angle) -> np.ndarray:
        r"""World-frame site offsets of the grain turned by ``angle`` [rad].

        .. math:: \mathbf a_k(\theta) = R(\theta)\, \mathbf a_k, \qquad
                  R(\theta) = \begin{pmatrix} \cos\theta & -\sin\theta \\
                                              \sin\theta & \cos\theta \end{pmatrix}

        Parameters
        ----------
        angle : float or (n,) array_like
            Rotation angle(s), counter-clockwise [rad].

        Returns
        -------
        (M, 2) float64 for a scalar angle, (n, M, 2) for n angles.

        Example
        -------
        >>> from granular.grains import Dimer
        >>> import numpy as np
        >>> Dimer(elongation=1.0).rotated(np.pi / 2).round(12).tolist()
        [[0.0, -0.5], [0.0, 0.5]]
        """
        owner = type(self).__name__
        th = check_array(owner, "angle", angle, fix="pass a finite angle in radians")
        if th.ndim > 1:
            raise GranularError(f"{owner}: angle must be a scalar or a 1-D array, got shape {th.shape}; "
                                "pass one angle or a flat array of angles")
        c, s = np.cos(th)[..., None], np.sin(th)[..., None]
        ox, oy = self._offsets[:, 0], self._offsets[:, 1]
        return np.stack([c * ox - s * oy, s * ox + c * oy], axis=-1)

    # ------------------------------------------------------------------ display
    def __repr__(self) -> str:
        params = dict(self._repr_params())
        if not params:
            params["n_sites"] = self.n_sites
        if self._mass_given:
            params["mass"] = self._mass
        else:
            params["density"] = self._density
        if self._mass_model != "exact":
            params["mass_model"] = self._mass_model
        if self._material != 0:
            params["material"] = self._material
        body = ", ".join(f"{k}={_fmt_param(v)}" for k, v in params.items())
        return f"{type(self).__name__}({body})"


def _round12(v):
    """``v`` rounded to 12 decimals for display; values so large that ``v * 1e12`` overflows stay as they are."""
    with np.errstate(over="ignore", invalid="ignore"):
        r = np.round(v, 12)
    return np.where(np.isfinite(r), r, v)


def _fmt_param(v) -> str:
    if isinstance(v, np.ndarray):
        return repr(_round12(v).tolist())
    if isinstance(v, float):
        return repr(float(_round12(v)))
    return repr(v)
