r"""Analysis of settled piles: surface profile, angle of repose, packing, coordination.

The measurements of Gallas & Sokolowski (1993), section 3, as pure functions
on arrays (positions and radii, e.g. ``sim.state.site_pos`` and
``sim.state.site_radius``; contact sets from ``sim.contacts()``):

==============================  ===================================================
:func:`surface_profile`         heights :math:`h(x)` on ~100 bins from the left wall
:func:`fit_angle`               angle of repose by a least-squares line (with stderr)
:func:`geometric_angle`         eq. (2): :math:`\tan\alpha = h/b`
:func:`pile_angles`             left and right angles of a free heap
:func:`heap_geometric_angles`   eq. (2) for each flank of a free heap
:func:`packing_fraction`        area fraction covered by the disks; :func:`porosity`
:func:`fill_height`             fill level :math:`z_0` of a settled box
:func:`coordination_number`     mean number of contacting partners per body
:func:`contact_pairs`           distinct touching body pairs; :func:`partner_counts`
==============================  ===================================================

These submodules are imported on demand: :mod:`granular.analysis.order` (hexatic order, Voronoi local
packing fraction and :math:`g(r)` with freud, ``pip install "granular[io]"``),
:mod:`granular.analysis.forces` (the contact force network, for force-chain pictures),
:mod:`granular.analysis.stress` (the stress tensor of a box, a region or every grain, and its
recorder), :mod:`granular.analysis.wall_forces` (forces and torques on the walls, the pressure on a
segment, and their recorder) and :mod:`granular.analysis.coarse_grain` (continuum fields on a grid).

Example
-------
>>> import numpy as np
>>> from granular.analysis import surface_profile, fit_angle
>>> x = np.arange(0.5, 20.0, 0.5)
>>> p = surface_profile(x, 20.5 - x, 0.5, x_min=0.0, x_max=20.0, bins=40)
>>> round(fit_angle(p).angle, 1)
45.0
"""

from .packing import (contact_pairs, coordination_number, fill_height, packing_fraction, partner_counts,
                      porosity)
from .profile import (AngleFit, SurfaceProfile, creep_rate, fit_angle, geometric_angle, heap_geometric_angles, pile_angles,
                      surface_profile)

__all__ = [
    "SurfaceProfile", "AngleFit", "surface_profile", "fit_angle", "geometric_angle", "pile_angles",
    "heap_geometric_angles", "creep_rate", "packing_fraction", "porosity", "fill_height", "contact_pairs", "partner_counts", "coordination_number",
]
