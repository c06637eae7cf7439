r"""Bodies in space order: the compiled engine's private, spatially sorted working order.

Why
---
The compiled contact loop visits the sites in memory order and, for each, reads its partners'
positions and adds forces into their bodies. When bodies that touch are near each other in memory,
those reads hit the cache; when the bodies are in a random order (grains placed at random positions
in random order, or a long mixing flow), almost every partner is a cache miss.
``benchmarks/body_order.py`` measured the cost on dense settled disk piles: a shuffled order takes
x1.35 the time at 4 000 disks, x2.0 at 64 000 and x8.0 at 256 000, and sorting the bodies by cell
gives the time back (and at 256 000 disks beats the order the pile was built in).

What
----
The engine keeps a :class:`BodyOrder`: a permutation ``body`` (internal index -> user body index)
and the site permutation it implies (each body's sites together, in the user's order within the
body). It *gathers* the state into internal order when it takes it from the simulation, runs the
kernels on the internal arrays, and *scatters* the results back (:meth:`BodyOrder.to_user`) whenever
Python may look: ``sim.state``, ``sim.forces()``, ``sim.contacts()``, the contact memory (its keys
are user site ids: :meth:`BodyOrder.site_keys`), checkpoints, observers and trajectories all stay
in the user's order. Gathers and scatters copy numbers, so they are exact; only the order in which
the contact loop sums the forces on a body changes, which changes results in the last bits (well
inside the 1e-12 of :func:`granular.testing.check_engine`).

:func:`cell_order` is the ordering itself: bodies by the cell of a square grid that holds their
centre (cells about the neighbour list's cell size), cells in row-major order (``curve="rows"``) or
along a Morton (Z-order) curve (``curve="morton"``), ties in user order, so it is a pure function of
the positions: the same positions give the same order on every machine.

When and how it is kept (see :class:`granular.Simulation`, ``sort`` and ``resort_every``): the
compiled engine sorts at its first run of a scene and then every ``resort_every`` steps, at global
step multiples (``step % resort_every == 0``), whatever the chunks of the run (observers,
checkpoints, progress bars); a re-sort forces a neighbour-list rebuild. The order in use is part of
:meth:`granular.Simulation.state_dict` (``engine_order``), so a checkpoint stores it and a restart
continues with the same summation order: bit-identical to the uninterrupted run.

Example
-------
>>> import numpy as np
>>> xy = np.array([[5.0, 0.0], [0.0, 0.0], [5.0, 5.0], [0.1, 5.0]])   # (n, 2) body centres
>>> cell_order(xy, cell=1.0).tolist()             # row by row (y), then x: bodies 1, 0, then 3, 2
[1, 0, 3, 2]
>>> order = BodyOrder([1, 0, 3, 2], site_body=np.array([0, 0, 1, 2, 3]))   # body 0 has two sites
>>> order.site.tolist()                           # internal site -> user site
[2, 0, 1, 4, 3]
>>> order.bodies(np.array([10.0, 11.0, 12.0, 13.0])).tolist()          # user -> internal (gather)
[11.0, 10.0, 13.0, 12.0]
>>> order.to_user(np.array([11.0, 10.0, 13.0, 12.0])).tolist()        # internal -> user (scatter)
[10.0, 11.0, 12.0, 13.0]
"""

from __future__ import annotations

import numpy as np

__all__ = ["BodyOrder", "cell_order", "sorted_order", "CURVES"]

#: the cell orders :func:`cell_order` knows
CURVES = ("rows", "morton")


def _morton(cx: np.ndarray, cy: np.ndarray) -> np.ndarray:
    """Z-order keys of non-negative cell coordinates (below 2**31): the bits of ``cx`` and ``cy`` interleaved."""
    def spread(a):
        a = a.astype(np.uint64) & np.uint64(0xFFFFFFFF)
        for shift, mask in ((16, 0x0000FFFF0000FFFF), (8, 0x00FF00FF00FF00FF), (4, 0x0F0F0F0F0F0F0F0F),
                            (2, 0x3333333333333333), (1, 0x5555555555555555)):
            a = (a | (a << np.uint64(shift))) & np.uint64(mask)
        return a
    return spread(cx) | (spread(cy) << np.uint64(1))


def cell_order(xy, cell: float, curve: str = "rows") -> np.ndarray:
    r"""The bodies sorted by the cell of their centre: a permutation ``p`` (internal index -> body index).

    Parameters
    ----------
    xy : (n, 2) array_like
        Body centres [length].
    cell : float
        Side of the square cells [length]; about the neighbour list's cell (twice the largest site
        radius plus the skin) keeps the partners of a body within a few cells' bodies in memory.
    curve : {"rows", "morton"}
        Order of the cells: ``"rows"`` row by row (cell row :math:`c_y`, then :math:`c_x`),
        ``"morton"`` along the Z-order curve (bits of :math:`c_x, c_y` interleaved), which keeps
        square blocks of cells together.

    Returns
    -------
    (n,) int64
        The body indices in the new order; bodies in one cell keep their relative order, so the
        result is a pure function of ``xy`` (non-finite coordinates count as the lowest cell).

    Example
    -------
    >>> import numpy as np
    >>> xy = np.array([[0.0, 0.0], [1.5, 0.0], [0.0, 1.5], [1.5, 1.5], [2.5, 0.0]])
    >>> cell_order(xy, 1.0).tolist(), cell_order(xy, 1.0, "morton").tolist()
    ([0, 1, 4, 2, 3], [0, 1, 2, 3, 4])
    """
    if curve not in CURVES:
        raise ValueError(f"cell_order: curve must be one of {CURVES}, got {curve!r}")
    xy = np.asarray(xy, dtype=float).reshape(-1, 2)
    n = xy.shape[0]
    if n == 0:
        return np.zeros(0, np.int64)
    ok = np.isfinite(xy)
    lo = np.array([xy[ok[:, d], d].min() if ok[:, d].any() else 0.0 for d in range(2)])
    rel = np.where(ok, xy - lo, 0.0)
    c = np.floor(rel / float(cell))
    c = np.clip(c, 0, 2**30 - 1).astype(np.int64)
    if curve == "rows":
        key = c[:, 1] * (int(c[:, 0].max()) + 1) + c[:, 0]
    else:
        key = _morton(c[:, 0], c[:, 1])
    return np.argsort(key, kind="stable").astype(np.int64)


class BodyOrder:
    """A working order of the bodies and of their sites: internal index -> user index, and back.

    Parameters
    ----------
    body : (n_bodies,) array_like of int
        A permutation: ``body[k]`` is the user index of the body at internal index ``k``.
    site_body : (n_sites,) array_like of int
        The owning (user) body of each (user) site, ``State.site_body``.

    Attributes
    ----------
    body, rank : (n_bodies,) int64
        Internal -> user body index, and its inverse (user -> internal).
    site, site_rank : (n_sites,) int64
        Internal -> user site index (each body's sites together, in internal body order, in user
        order within a body), and its inverse. When every body has one site and site ``s`` belongs
        to body ``s`` (a scene of disks), they *are* ``body`` and ``rank`` (the same arrays, no copy:
        16 bytes per site saved); read them, never write into them.
    site_body : (n_sites,) int64
        The internal body index of each internal site (what the kernels' ``sb`` holds).
    identity : bool
        Whether the order is the user's own (nothing moves).

    Gathers (:meth:`bodies`, :meth:`sites`) act on the last axis, so they take ``(n,)``, ``(3, n)``
    and Gear's ``(K, 3, n)`` alike; :meth:`to_user` is their inverse. See the module example.
    """

    def __init__(self, body, site_body):
        body = np.asarray(body, dtype=np.int64).ravel()
        site_body = np.asarray(site_body, dtype=np.int64).ravel()
        nb = body.shape[0]
        rank = np.full(nb, -1, np.int64)
        rank[body] = np.arange(nb)
        if nb and (rank.min() < 0 or body.min() < 0 or body.max() >= nb):
            raise ValueError(f"BodyOrder: body must be a permutation of 0..{nb - 1}")
        self.body = body
        self.rank = rank
        if site_body.shape[0] == nb and np.array_equal(site_body, np.arange(nb)):
            # one site per body, site s on body s (disks): the site permutations are the body ones
            self.site, self.site_rank = body, rank
        else:
            self.site = np.argsort(rank[site_body], kind="stable").astype(np.int64)
            self.site_rank = np.empty_like(self.site)
            self.site_rank[self.site] = np.arange(self.site.shape[0])
        self.site_body = np.ascontiguousarray(rank[site_body[self.site]])
        self.identity = bool(np.array_equal(body, np.arange(nb)) and np.array_equal(self.site, np.arange(self.site.shape[0])))

    @classmethod
    def identity_of(cls, n_bodies: int, site_body) -> "BodyOrder":
        """The user's own order (the engine with ``sort=False``).

        >>> import numpy as np
        >>> BodyOrder.identity_of(3, np.array([0, 1, 1, 2])).identity
        True
        """
        return cls(np.arange(int(n_bodies)), site_body)

    def fits(self, n_bodies: int, site_body) -> bool:
        """Whether this order is one of these bodies and sites (same counts, same owners).

        >>> import numpy as np
        >>> o = BodyOrder([1, 0], np.array([0, 1]))
        >>> o.fits(2, np.array([0, 1])), o.fits(3, np.array([0, 1, 2]))
        (True, False)
        """
        site_body = np.asarray(site_body, np.int64)
        return (self.body.shape[0] == int(n_bodies) and self.site.shape[0] == site_body.shape[0]
                and bool(np.array_equal(self.rank[site_body[self.site]], self.site_body)))

    def bodies(self, a) -> np.ndarray:
        """A per-body array (bodies on the last axis) in internal order: ``a[..., body]`` (a C-contiguous copy)."""
        return np.ascontiguousarray(np.asarray(a)[..., self.body])

    def sites(self, a) -> np.ndarray:
        """A per-site array (sites on the last axis) in internal order: ``a[..., site]`` (a C-contiguous copy)."""
        return np.ascontiguousarray(np.asarray(a)[..., self.site])

    def to_user(self, a, out=None) -> np.ndarray:
        """A per-body array in internal order back in user order (into ``out`` if given, in place).

        >>> import numpy as np
        >>> o = BodyOrder([2, 0, 1], np.arange(3))
        >>> q = np.zeros((3, 3)); _ = o.to_user(np.array([[2.0, 0.0, 1.0]] * 3), out=q); q[0].tolist()
        [0.0, 1.0, 2.0]
        """
        a = np.asarray(a)
        if out is None:
            out = np.empty_like(a)
        out[..., self.body] = a
        return out

    def site_keys(self, i, j, n_sites: int) -> np.ndarray:
        """:data:`~granular.engine.ContactMemory` keys of site pairs given by internal ids: ``min * n_sites + max`` of the user ids.

        A pair keeps its key whatever the order, so the memory crosses re-sorts and engines. (The
        built-in laws' memory does not depend on which site of the pair comes first: swapping
        them turns the normal, the tangent and the relative velocity around, and the tangential
        velocity :math:`v_t` and the spring's elongation stay as they are.)

        >>> import numpy as np
        >>> BodyOrder([1, 0], np.arange(2)).site_keys(np.array([0]), np.array([1]), 2).tolist()
        [1]
        """
        ui, uj = self.site[np.asarray(i, np.int64)], self.site[np.asarray(j, np.int64)]
        keys = np.minimum(ui, uj)
        np.maximum(ui, uj, out=ui)          # (in place: three arrays of the pairs' length, not six)
        keys *= int(n_sites)
        keys += ui
        return keys


def sorted_order(state, cell: float, curve: str = "rows") -> BodyOrder:
    """The :class:`BodyOrder` of a :class:`~granular.state.State`'s bodies sorted by :func:`cell_order`.

    >>> import numpy as np
    >>> from granular import Disk, Simulation
    >>> sim = Simulation()
    >>> _ = sim.add_grains(Disk(1.0), [[3.0, 0.0], [0.0, 0.0], [1.5, 0.0]])
    >>> sorted_order(sim.state, cell=1.2).body.tolist()
    [1, 2, 0]
    """
    return BodyOrder(cell_order(state.q[:2].T, cell, curve), state.site_body)
