r"""Placing grains: checking what :meth:`Simulation.add_grains <granular.Simulation.add_grains>` is given, and laying out their sites.

A grain template (a :class:`~granular.grains.Grain`) becomes one *body* per position (centre of
mass, angle, velocity, spin, mass, inertia) and one *site* per contact disk of the template
(owning body, offset in the body frame, radius, material); see *State layout* in the docs. Two
steps, both here beside the grains:

* :func:`check_placement` checks every argument before anything is added, so that a refused
  call leaves the simulation as it was;
* :func:`template_sites` builds the site arrays of the new bodies, vectorised per template and
  with each body's sites contiguous, in body order.

Example
-------
>>> from granular.grains import Dimer, Disk
>>> grains, pos, angles, vel, omegas, fixed = check_placement(Dimer(0.5), [[0.0, 0.0], [2.0, 0.0]])
>>> len(grains), pos.shape, angles, fixed.tolist()
(2, (2, 2), None, [False, False])
>>> check_placement([Disk()], [[0.0, 0.0], [2.0, 0.0]])
Traceback (most recent call last):
...
granular.errors.GranularError: Simulation.add_grains: grains must be one Grain or a sequence of 2 Grains (one per position), got list of length 1
"""

from __future__ import annotations

import numpy as np

from ..errors import GranularError, check_array
from .base import Grain

__all__ = ["check_placement", "template_sites"]


def check_placement(grains, positions, angles=None, velocities=None, omegas=None, fixed=False,
                    owner: str = "Simulation.add_grains"):
    """Check the arguments of ``add_grains`` and return them as arrays: ``(grains, positions, angles, velocities, omegas, fixed)``.

    Parameters
    ----------
    grains : Grain or sequence of Grain
        One template for all, or one per position.
    positions : (n, 2) array_like
        Centres of mass.
    angles, omegas : (n,) array_like, optional
        One value for all, or one per position [rad, rad/time].
    velocities : (n, 2) array_like, optional
        One velocity for all, or one per position [length/time].
    fixed : bool or (n,) array_like of bool
        ``True``/``False`` only (``0``/``1`` and strings are refused).
    owner : str
        Who is checking, for the messages.

    Returns
    -------
    tuple
        ``grains`` as a list of ``n`` templates, ``positions`` ``(n, 2)`` float64, ``angles`` and
        ``omegas`` ``(n,)`` or None, ``velocities`` ``(n, 2)`` or None (broadcast, read-only
        views), ``fixed`` ``(n,)`` bool.

    Raises
    ------
    GranularError
        For a wrong shape, a non-finite value, a bool or string where a number is wanted, or
        anything but grains.
    """
    o = owner
    pos = check_array(o, "positions", positions, (None, 2),
                      fix="pass an (n, 2) array of finite centre-of-mass positions")
    n = pos.shape[0]
    if isinstance(grains, Grain):
        glist = [grains] * n
    elif isinstance(grains, (str, bytes)) or not hasattr(grains, "__iter__"):
        raise GranularError(f"{o}: grains must be one Grain or a sequence of {n} Grains (one per "
                            f"position), got {grains!r}; pass e.g. Disk() or [Disk()] * {n}")
    else:
        glist = list(grains)
    if len(glist) != n or not all(isinstance(g, Grain) for g in glist):
        raise GranularError(
            f"{o}: grains must be one Grain or a sequence of {n} Grains "
            f"(one per position), got {type(grains).__name__} of length {len(glist)}")

    def per_body(name, value, shape):
        if value is None:
            return None
        arr = check_array(o, name, value, fix=f"pass finite {name}, one value or one per grain")
        try:
            return np.broadcast_to(arr, shape)
        except ValueError:
            want = "(n,)" if len(shape) == 1 else "(n, 2)"
            raise GranularError(f"{o}: {name} must be one value or an array of shape {want} with "
                                f"n = {n}, got shape {arr.shape}; pass one entry per position") from None

    angles = per_body("angles", angles, (n,))
    velocities = per_body("velocities", velocities, (n, 2))
    omegas = per_body("omegas", omegas, (n,))
    try:
        fx = np.asarray(fixed)
    except (TypeError, ValueError):
        fx = np.asarray(None)
    if fx.dtype.kind != "b" or fx.ndim > 1 or (fx.ndim == 1 and fx.shape[0] != n):
        raise GranularError(f"{o}: fixed must be True/False or {n} of them (one per position), got "
                            f"{fixed!r}; pass e.g. fixed=False")
    return glist, pos, angles, velocities, omegas, np.broadcast_to(fx, (n,))


def template_sites(templates, tmpl: np.ndarray, bodies: np.ndarray):
    """The sites of new bodies: ``(site_body, site_offset, site_radius, site_material)``, each body's sites contiguous.

    Parameters
    ----------
    templates : sequence of Grain
        The distinct templates (``sim.grains``).
    tmpl : (n,) int64
        The template index of each new body.
    bodies : (n,) int64
        The new bodies' indices.

    Returns
    -------
    tuple
        ``site_body`` ``(s,)`` int64, ``site_offset`` ``(s, 2)`` [length], ``site_radius`` ``(s,)``
        [length], ``site_material`` ``(s,)`` int: the contact disks of every body (a disk covered by
        another of the same grain is no site, see ``Grain.contact_mask``), ordered by body.

    >>> import numpy as np
    >>> from granular.grains import Dimer, Disk
    >>> body, offset, radius, material = template_sites([Disk(1.0), Dimer(0.5)], np.array([1, 0]),
    ...                                                 np.array([0, 1]))
    >>> body.tolist(), offset.tolist(), radius.tolist()
    ([0, 0, 1], [[-0.25, 0.0], [0.25, 0.0], [0.0, 0.0]], [0.5, 0.5, 0.5])
    """
    site_body, site_off, site_r, site_mat = [], [], [], []
    for u in np.unique(tmpl):                 # grouped by template for vectorised construction
        g = templates[u]
        b = bodies[tmpl == u]
        keep = np.asarray(getattr(g, "contact_mask", np.ones(g.n_sites, bool)))  # covered disks: no site
        m = int(keep.sum())
        site_body.append(np.repeat(b, m))
        site_off.append(np.tile(np.asarray(g.offsets)[keep], (b.shape[0], 1)))
        site_r.append(np.tile(np.asarray(g.radii)[keep], b.shape[0]))
        site_mat.append(np.full(b.shape[0] * m, g.material))
    sb = np.concatenate(site_body)
    order = np.argsort(sb, kind="stable")     # keep each body's sites contiguous, in body order
    return sb[order], np.concatenate(site_off)[order], np.concatenate(site_r)[order], np.concatenate(site_mat)[order]
