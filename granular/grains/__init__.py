r"""Grains: rigid clusters of glued disks (Gallas & Sokolowski 1993, Fig. 1).

=========================  ====================================================
:class:`Grain`             abstract base: subclasses give site centres and radii
:class:`Disk`              one disk, the spherical limit
:class:`RigidChain`        ``M`` disks in a line (Fig. 1a)
:class:`Dimer`             two disks ``elongation`` apart (Fig. 1c, the paper's grain)
:class:`Cluster`           any layout; :meth:`Cluster.trimer` (Fig. 1b)
:func:`dimer_population`   ``n`` dimers of class A, B, C or D (:data:`GRAIN_CLASSES`)
:func:`disk_population`    ``n`` polydisperse disks (:class:`BidisperseDiameters`, ...)
:func:`union_properties`   exact area, centroid, second moment of a union of disks
:func:`sum_properties`     the same for the naive sum of disks (overlaps twice)
=========================  ====================================================

A grain's body frame has the centre of mass at the origin; its arrays
(``offsets`` (M, 2), ``radii`` (M,)) are read-only and the object is immutable,
so one grain can be the template of many bodies. Check your own grain class with
:func:`granular.testing.grains.check_grain`.

Example
-------
>>> from granular.grains import Dimer
>>> g = Dimer(elongation=0.5, mass=1.0)     # the paper: sigma = 1, m = 1
>>> g.n_sites, g.offsets.tolist(), round(g.inertia, 4)
(2, [[-0.25, 0.0], [0.25, 0.0]], 0.2196)
"""

from granular.grains.base import MASS_MODELS, Grain
from granular.grains.geometry import UnionProperties, boundary_arcs, sum_properties, union_properties
from granular.grains.populations import (GRAIN_CLASSES, BidisperseDiameters, DiameterDistribution,
                                        LogNormalDiameters, UniformDiameters, dimer_population,
                                        disk_population)
from granular.grains.shapes import Cluster, Dimer, Disk, RigidChain

__all__ = [
    "Grain",
    "Disk",
    "RigidChain",
    "Dimer",
    "Cluster",
    "dimer_population",
    "disk_population",
    "DiameterDistribution",
    "BidisperseDiameters",
    "UniformDiameters",
    "LogNormalDiameters",
    "GRAIN_CLASSES",
    "MASS_MODELS",
    "UnionProperties",
    "union_properties",
    "sum_properties",
    "boundary_arcs",
]
