r"""The shipped grain shapes: :class:`Disk`, :class:`RigidChain`, :class:`Dimer`, :class:`Cluster`.

Gallas & Sokolowski (1993, Fig. 1) build non-spherical grains from glued disks:

* (a) four collinear centres of force: ``RigidChain(diameters=1.0, spacing=0.5, n_sites=4)``;
* (b) three coplanar centres: ``Cluster.trimer(spacing=0.5)``;
* (c) the grain of the paper, two disks a distance :math:`e` (the *elongation*)
  apart: ``Dimer(elongation=0.5)``. :math:`e = 0` is the spherical (disk) limit.

All lengths are in the user's unit (the paper's preset uses metres with
:math:`\sigma = 10^{-3}` m); the common keywords ``density``, ``mass``,
``mass_model`` and ``material`` are described in :class:`granular.grains.base.Grain`.

Example
-------
>>> from granular.grains import Disk, Dimer
>>> disk, dimer = Disk(diameter=1.0, mass=1.0), Dimer(elongation=0.5, mass=1.0)
>>> disk.inertia                      # m r^2 / 2
0.125
>>> round(dimer.inertia, 4), round(dimer.bounding_radius, 4)   # longer grain, more inertia
(0.2196, 0.75)
"""

from __future__ import annotations

from numbers import Integral

import numpy as np

from granular.errors import GranularError, check_array, check_nonnegative, check_positive
from granular.grains.base import MAX_SITES, Grain

__all__ = ["Disk", "RigidChain", "Dimer", "Cluster", "check_elongation"]

#: how to fix a bad elongation, unless the boundary that reads it knows better (a flag, a file's key)
ELONGATION_FIX = "pass the centre-to-centre distance e >= 0 (e = 0 is a disk)"


def check_elongation(owner: str, value, name: str = "elongation", fix: str | None = None) -> float:
    r"""The rule of a dimer's elongation, written once: ``float(value)`` if it is a finite real number >= 0.

    :math:`e` is the distance between the centres of a dimer's two disks (:class:`Dimer`), so
    :math:`e \ge 0`, and :math:`e = 0` is the spherical (disk) limit. Every place a user gives an
    elongation checks it here, once, at that boundary: :class:`Dimer`,
    :func:`~granular.grains.populations.dimer_population`, and the scene of the paper's experiments
    (:func:`granular.experiments.presets.validate_scene`, which serves ``PaperScene``, the command
    line and the TOML files, with ``name`` the flag or the key and ``fix`` in their terms); the
    layers inside trust the value. (A dimer's other limit, disks at most 1e6 radii apart, is the
    rule of every :class:`~granular.grains.base.Grain`'s sites.)

    Parameters
    ----------
    owner : str
        Who is complaining (the start of the message).
    value : float
        The elongation given [length].
    name : str, default "elongation"
        How the message names it (``--elongation``, ``sweep.elongations[2]``).
    fix : str, optional
        How to fix it; default :data:`ELONGATION_FIX`.

    Raises
    ------
    GranularError
        Naming the parameter, the value, the rule and the fix.

    Example
    -------
    >>> check_elongation("Dimer", 0.6)
    0.6
    >>> check_elongation("Dimer", -0.5)
    Traceback (most recent call last):
    ...
    granular.errors.GranularError: Dimer: elongation must be >= 0 and finite, got -0.5; pass the centre-to-centre distance e >= 0 (e = 0 is a disk)
    """
    return check_nonnegative(owner, name, value, fix=fix or ELONGATION_FIX)


class Disk(Grain):
    r"""A round grain: one disk (``M = 1``), the spherical limit of the paper.

    .. math:: A = \pi r^2, \qquad I = \rho \frac{\pi r^4}{2} = \frac{m r^2}{2}

    Parameters
    ----------
    diameter : float, default 1.0
        Disk diameter :math:`\sigma = 2r` [length], > 0.
    density, mass, mass_model, material
        See :class:`~granular.grains.base.Grain`.

    Example
    -------
    >>> from granular.grains import Disk
    >>> g = Disk(diameter=2.0, mass=3.0)
    >>> g.inertia, g.offsets.tolist(), g.bounding_radius     # m r^2 / 2 = 3 * 1 / 2
    (1.5, [[0.0, 0.0]], 1.0)
    >>> Disk(diameter=2.0, mass=3.0)
    Disk(diameter=2.0, mass=3.0)
    """

    def __init__(self, diameter=1.0, *, density=None, mass=None, mass_model="exact", material=0):
        self.diameter = check_positive(type(self).__name__, "diameter", diameter,
                                       fix="pass a positive, finite diameter [length]")
        super().__init__(density=density, mass=mass, mass_model=mass_model, material=material)

    def _sites(self):
        return np.zeros((1, 2)), np.array([0.5 * self.diameter])

    def _repr_params(self):
        return {"diameter": self.diameter}


def _ndim(owner: str, name: str, value) -> int:
    """``np.ndim(value)``, or a GranularError for what NumPy cannot read as an array (ragged lists)."""
    try:
        return np.ndim(value)
    except (TypeError, ValueError):
        raise GranularError(f"{owner}: {name} must be a number or a flat list of numbers, got a ragged "
                            f"or unreadable {type(value).__name__}; pass e.g. {name}=[1.0, 1.0]") from None


def _check_count(owner: str, name: str, value) -> int:
    if isinstance(value, bool) or not isinstance(value, Integral) or not 1 <= value <= MAX_SITES:
        raise GranularError(f"{owner}: {name} must be an integer in [1, {MAX_SITES}], got {value!r}; "
                            f"pass e.g. {name}=2")
    return int(value)


class RigidChain(Grain):
    r"""``M`` disks glued in a straight line (the paper's Fig. 1a for ``M = 4``).

    The centres lie on the body-frame x axis at
    :math:`x_1 = 0,\ x_{k+1} = x_k + s_k` (then shifted so the centre of mass is
    at the origin), with :math:`s_k \ge 0` the centre-to-centre *spacing*. Disks
    overlap where :math:`s_k < (\sigma_k + \sigma_{k+1})/2`; the overlaps are
    counted once by the default ``mass_model="exact"``.

    Parameters
    ----------
    diameters : float or (M,) array_like
        Site diameters [length], > 0. A float means all equal; then give ``n_sites``.
    spacing : float or (M-1,) array_like
        Distance between consecutive centres [length], >= 0. A float means equal gaps.
    n_sites : int, optional
        ``M``; required when ``diameters`` and ``spacing`` are both floats, otherwise it
        follows from ``len(diameters)`` or ``len(spacing) + 1`` and, if given, must agree.
    density, mass, mass_model, material
        See :class:`~granular.grains.base.Grain`.

    Attributes
    ----------
    spacing : (M-1,) float64, read-only
        The centre-to-centre distances.

    Example
    -------
    The paper's Fig. 1a, four equal disks half a diameter apart, is 2.5 diameters long:

    >>> from granular.grains import RigidChain
    >>> g = RigidChain(diameters=1.0, spacing=0.5, n_sites=4)
    >>> g.offsets[:, 0].tolist(), g.bounding_radius
    ([-0.75, -0.25, 0.25, 0.75], 1.25)
    """

    def __init__(self, diameters, spacing, *, n_sites=None, density=None, mass=None,
                 mass_model="exact", material=0):
        owner = type(self).__name__
        if _ndim(owner, "diameters", diameters) == 0:
            if n_sites is None and _ndim(owner, "spacing", spacing) == 1:
                n_sites = len(spacing) + 1                  # one more site than gaps
            if n_sites is None:
                raise GranularError(f"{owner}: n_sites must be given when diameters and spacing are single "
                                    f"numbers, got diameters={diameters!r}, spacing={spacing!r} and "
                                    "n_sites=None; pass e.g. n_sites=4, or one diameter per site")
            m = _check_count(owner, "n_sites", n_sites)
            d = check_positive(owner, "diameters", diameters, fix="pass a positive, finite diameter [length]")
            d = np.full(m, d)
        else:
            d = check_array(owner, "diameters", diameters, (None,), positive=True,
                            fix="pass positive, finite diameters, one per site")
            m = d.shape[0]
            if m == 0:
                raise GranularError(f"{owner}: diameters must hold at least one value, got []; "
                                    "pass one diameter per site")
            if n_sites is not None and _check_count(owner, "n_sites", n_sites) != m:
                raise GranularError(f"{owner}: n_sites must equal len(diameters) = {m}, got {n_sites!r}; "
                                    "drop n_sites or make them agree")
        if _ndim(owner, "spacing", spacing) == 0:
            s = np.full(m - 1, check_nonnegative(owner, "spacing", spacing,
                                                 fix="pass a finite centre-to-centre distance >= 0"))
        else:
            s = check_array(owner, "spacing", spacing, (m - 1,), nonnegative=True,
                            fix=f"pass {m - 1} finite distances >= 0 (one per consecutive pair)")
        s = np.array(s, dtype=np.float64)
        s.setflags(write=False)
        self._chain_diameters = d
        self.spacing = s
        super().__init__(density=density, mass=mass, mass_model=mass_model, material=material)

    def _sites(self):
        x = np.concatenate([[0.0], np.cumsum(self.spacing)])
        return np.column_stack([x, np.zeros_like(x)]), 0.5 * self._chain_diameters

    @property
    def length(self) -> float:
        """End-to-end length along the chain axis [length], from the left edge of the first disk to the right edge of the last."""
        x = self.offsets[:, 0]
        return float(np.max(x + self.radii) - np.min(x - self.radii))

    def _repr_params(self):
        d = self.diameters
        diam = float(d[0]) if np.all(d == d[0]) else d
        sp = float(self.spacing[0]) if self.spacing.size and np.all(self.spacing == self.spacing[0]) \
            else self.spacing
        out = {"diameters": diam, "spacing": sp}
        if np.ndim(diam) == 0 or self.spacing.size == 0:
            out["n_sites"] = self.n_sites
        return out


class Dimer(RigidChain):
    r"""The grain of Gallas & Sokolowski (1993, Fig. 1c): two glued disks ``elongation`` apart.

    Disk 1 (diameter :math:`\sigma_1`, site 0) and disk 2 (:math:`\sigma_2`, site 1)
    have centres :math:`e` apart along the body x axis. For :math:`e = 0` the disks
    coincide ("reproducing the spherical limit"); for
    :math:`e \ge (\sigma_1 + \sigma_2)/2` they only touch (or are joined by a massless
    rod). With the default exact mass model the equal-disk dimer has

    .. math:: A = 2\pi r^2 - A_{lens}, \qquad
              A_{lens} = 2 r^2 \arccos\frac{e}{2r} - \frac e2 \sqrt{4 r^2 - e^2}.

    Unequal disks put the centre of mass nearer the bigger disk.

    Parameters
    ----------
    elongation : float
        Centre-to-centre distance :math:`e` [length], >= 0 (the paper quotes it in
        units of :math:`\sigma`).
    diameter : float, default 1.0
        :math:`\sigma_1` [length], > 0.
    diameter2 : float, optional
        :math:`\sigma_2` [length], > 0; default ``diameter`` (the paper's class A).
    density, mass, mass_model, material
        See :class:`~granular.grains.base.Grain`.

    Example
    -------
    >>> from granular.grains import Dimer, Disk
    >>> Dimer(elongation=0.0).area == Disk().area                  # spherical limit
    True
    >>> g = Dimer(elongation=1.0, diameter=1.0, diameter2=2.0)
    >>> g.offsets.round(4).tolist()                                # the big disk is nearer the centre
    [[-0.8556, 0.0], [0.1444, 0.0]]
    >>> g
    Dimer(elongation=1.0, diameter=1.0, diameter2=2.0, density=1.0)
    """

    def __init__(self, elongation, diameter=1.0, diameter2=None, *, density=None, mass=None,
                 mass_model="exact", material=0):
        owner = type(self).__name__
        e = check_elongation(owner, elongation)
        d1 = check_positive(owner, "diameter", diameter, fix="pass a positive, finite diameter [length]")
        d2 = d1 if diameter2 is None else check_positive(owner, "diameter2", diameter2,
                                                        fix="pass a positive, finite diameter2 [length]")
        self.elongation, self.diameter, self.diameter2 = e, d1, d2
        super().__init__([d1, d2], [e], density=density, mass=mass, mass_model=mass_model,
                         material=material)

    def _repr_params(self):
        return {"elongation": self.elongation, "diameter": self.diameter, "diameter2": self.diameter2}


class Cluster(Grain):
    r"""Disks glued in any planar layout.

    The body-frame centres are taken as given and then shifted so that the centre
    of mass is at the origin; ``Cluster(centers, diameters).offsets`` is
    ``centers`` minus the centroid.

    Parameters
    ----------
    centers : (M, 2) array_like
        Site centres [length], any frame.
    diameters : float or (M,) array_like
        Site diameters [length], > 0 (a float means all equal).
    density, mass, mass_model, material
        See :class:`~granular.grains.base.Grain`.

    Example
    -------
    An L-shaped tromino of three touching unit-diameter disks:

    >>> from granular.grains import Cluster
    >>> g = Cluster([[0.0, 0.0], [1.0, 0.0], [0.0, 1.0]], diameters=1.0)
    >>> g.n_sites, round(g.area, 6), g.offsets.round(6).tolist()
    (3, 2.356194, [[-0.333333, -0.333333], [0.666667, -0.333333], [-0.333333, 0.666667]])
    """

    def __init__(self, centers, diameters=1.0, *, density=None, mass=None, mass_model="exact",
                 material=0):
        owner = type(self).__name__
        c = check_array(owner, "centers", centers, (None, 2),
                        fix="pass the site centres as an (M, 2) array of finite numbers")
        m = c.shape[0]
        if m == 0:
            raise GranularError(f"{owner}: centers must hold at least one site, got shape {c.shape}; "
                                "pass an (M, 2) array with M >= 1")
        if _ndim(owner, "diameters", diameters) == 0:
            d = np.full(m, check_positive(owner, "diameters", diameters,
                                          fix="pass a positive, finite diameter [length]"))
        else:
            d = check_array(owner, "diameters", diameters, (m,), positive=True,
                            fix=f"pass {m} positive, finite diameters (one per centre)")
        self._centers, self._cluster_diameters = c, d
        super().__init__(density=density, mass=mass, mass_model=mass_model, material=material)

    def _sites(self):
        return self._centers, 0.5 * self._cluster_diameters

    def _repr_params(self):
        d = self.diameters
        return {"centers": self.offsets, "diameters": float(d[0]) if np.all(d == d[0]) else d}

    @classmethod
    def trimer(cls, spacing=0.5, diameter=1.0, *, bond_angle=np.pi / 3, **common) -> "Cluster":
        r"""Three equal disks, like the paper's Fig. 1b.

        A middle disk with two neighbours at distance ``spacing``; the two bonds
        make the angle ``bond_angle``. ``bond_angle = pi/3`` is an equilateral
        triangle, ``bond_angle = pi`` a straight chain (then prefer :class:`RigidChain`).

        Parameters
        ----------
        spacing : float, default 0.5
            Centre-to-centre distance of each bond [length], >= 0.
        diameter : float, default 1.0
            Diameter of the three disks [length], > 0.
        bond_angle : float, default pi/3
            Angle between the two bonds [rad], in (0, pi].
        **common
            ``density``, ``mass``, ``mass_model``, ``material``.

        Example
        -------
        >>> import numpy as np
        >>> from granular.grains import Cluster
        >>> g = Cluster.trimer(spacing=1.0)                            # three touching disks
        >>> d = np.linalg.norm(g.offsets[:, None] - g.offsets[None], axis=-1)
        >>> d.round(12).tolist()                                       # an equilateral triangle
        [[0.0, 1.0, 1.0], [1.0, 0.0, 1.0], [1.0, 1.0, 0.0]]
        """
        owner = f"{cls.__name__}.trimer"
        s = check_nonnegative(owner, "spacing", spacing, fix="pass a finite bond length >= 0")
        a = check_positive(owner, "bond_angle", bond_angle, fix="pass an angle in (0, pi] radians")
        if a > np.pi * (1 + 1e-12):
            raise GranularError(f"{owner}: bond_angle must be in (0, pi], got {bond_angle!r}; "
                                "pass e.g. bond_angle=np.pi/3 (equilateral) or np.pi (straight)")
        d = check_positive(owner, "diameter", diameter, fix="pass a positive, finite diameter [length]")
        half = 0.5 * a
        centers = [[0.0, 0.0],
                   [s * np.cos(half), s * np.sin(half)],
                   [s * np.cos(half), -s * np.sin(half)]]
        return cls(centers, diameters=d, **common)
