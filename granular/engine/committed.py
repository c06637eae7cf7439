r"""The committed state every engine reads and writes through the contract: :class:`CommittedState`.

What one step leaves for the next and outlives any one engine's run sits here, owned by the
:class:`~granular.Simulation` (``sim.committed``), not inside an engine:

* the **contact memory** (a :data:`~granular.engine.base.ContactMemory`): either a table, or a
  *holder*, the engine whose own arrays hold it, with a function that builds the table when someone
  else reads it (building it costs a pass over the engine's list: most runs are followed by another
  run of the same engine, which never needs the table);
* the **inverse masses** and the gravity per column (:meth:`CommittedState.inverse_mass`), which
  every engine that turns forces into accelerations in Python uses.

The energy ledger (:class:`~granular.ledger.EnergyLedger`, ``sim.ledger``) is the third piece of
committed state; engines never write it (the driver books their :class:`~granular.engine.base.AdvanceReport`).

Example
-------
>>> c = CommittedState()
>>> c.memory()
{}
>>> c.load({"site": ([1], [[0.25]])})
>>> c.memory()["site"], c.version, c.holder is None
(([1], [[0.25]]), 1, True)
>>> engine = object()
>>> c.commit(engine, lambda: {"site": ([1], [[0.5]])})    # the engine holds it now; built when read
>>> c.held_by(engine), c.memory()["site"][1], c.version
(True, [[0.5]], 1)
"""

from __future__ import annotations

import numpy as np

__all__ = ["CommittedState", "normalized_memory", "rekey_memory"]


def normalized_memory(memory: dict, k: int, kinds=()) -> dict:
    """``memory`` as a :data:`~granular.engine.base.ContactMemory` in canonical form (fresh arrays).

    Per kind: ``int64`` keys ``(m,)`` sorted, ``float64`` history ``(k, m)`` aligned with them; an empty
    entry for each of ``kinds`` (e.g. ``"site"`` and every wall's name) that ``memory`` lacks.

    >>> normalized_memory({"site": ([5, 1], [[0.5, 0.25]])}, 1, ["site", "floor"])["site"]
    (array([1, 5]), array([[0.25, 0.5 ]]))
    """
    out = {}
    for kind, (keys, hist) in memory.items():
        keys = np.array(keys, np.int64).reshape(-1)
        hist = np.array(hist, np.float64).reshape(k, keys.shape[0])
        if keys.shape[0] > 1 and not bool(np.all(keys[1:] >= keys[:-1])):
            by_key = np.argsort(keys, kind="stable")
            keys, hist = keys[by_key], hist[:, by_key]
        out[kind] = (keys, hist)
    for kind in kinds:
        if kind not in out:
            out[kind] = (np.zeros(0, np.int64), np.zeros((k, 0)))
    return out


def rekey_memory(memory: dict, site_map, n_sites: int, n_elements: dict) -> dict:
    r"""``memory`` with its keys rewritten for a new set of sites (grains added or removed), fresh arrays.

    A :data:`~granular.engine.base.ContactMemory` keys a site pair by :math:`i\,n_s + j` and a wall
    contact by :math:`s\,n_e + e`, so the keys change when the number of sites :math:`n_s` does,
    even for the pairs that stay. ``site_map`` ``(n_sites_old,)`` int64 gives each old site's new
    index, or -1 for a site that is gone; it must keep the order of the sites that stay (so
    :math:`i < j` stays :math:`i' < j'`). Entries of gone sites are dropped, the others keep their
    memory under their new keys.

    Parameters
    ----------
    memory : ContactMemory
        ``{kind: (keys, history)}``, ``"site"`` and the walls' names.
    site_map : (n_sites_old,) int64
    n_sites : int
        The number of sites after the change.
    n_elements : dict
        ``{wall name: wall.n_elements}`` for the wall kinds of ``memory``.

    Example
    -------
    >>> import numpy as np
    >>> mem = {"site": (np.array([0 * 3 + 2, 1 * 3 + 2]), np.array([[0.1, 0.2]])),   # pairs (0, 2), (1, 2)
    ...        "floor": (np.array([1, 2]), np.array([[0.3, 0.4]]))}                   # sites 1, 2 on the floor
    >>> out = rekey_memory(mem, np.array([-1, 0, 1]), 2, {"floor": 1})               # site 0 removed
    >>> out["site"][0].tolist(), out["site"][1].tolist(), out["floor"][0].tolist()    # (1, 2) -> (0, 1)
    ([1], [[0.2]], [0, 1])
    """
    site_map = np.asarray(site_map, np.int64)
    n_old = site_map.shape[0]
    out = {}
    for kind, (keys, hist) in memory.items():
        keys = np.asarray(keys, np.int64)
        hist = np.atleast_2d(np.asarray(hist, np.float64))             # (k, m)
        if kind == "site":
            i, j = (keys // n_old, keys % n_old) if n_old else (keys, keys)
            ni, nj = site_map[i], site_map[j]
            keep = (ni >= 0) & (nj >= 0)
            new = ni[keep] * np.int64(n_sites) + nj[keep]
        else:
            ne = np.int64(n_elements[kind])
            site, elem = keys // ne, keys % ne
            ns = site_map[site]
            keep = ns >= 0
            new = ns[keep] * ne + elem[keep]
        order = np.argsort(new, kind="stable")
        out[kind] = (new[order], hist[:, keep][:, order])
    return out


class CommittedState:
    """The committed contact memory and inverse masses of one simulation (see the module docstring).

    Attributes
    ----------
    holder : Engine or None
        The engine whose own arrays hold the committed memory (it may run on without taking it in);
        None when only the table here holds it.
    generation : int
        Grows with every change of the committed memory (:meth:`commit`, :meth:`load`): an engine that
        keeps a copy compares it with the generation it copied.
    version : int
        Grows with every :meth:`load` (a memory from outside the engines: a checkpoint, the user).
    """

    def __init__(self):
        self._memory: dict = {}
        self._source = None
        self._cache = True
        self.holder = None
        self.generation = 0
        self.version = 0
        self._inv = None

    # ------------------------------------------------------------------ contact memory
    def memory(self) -> dict:
        """The committed contact memory, a :data:`~granular.engine.base.ContactMemory` (built from the holder if needed)."""
        if self._source is not None:
            memory = self._source()
            if not self._cache:            # (a holder that keeps it cheaply is asked every time)
                return memory
            self._memory, self._source = memory, None
        return self._memory

    def commit(self, holder, source, cache: bool = True) -> None:
        """The memory is now ``source()`` (a function of no arguments), held in ``holder``'s arrays.

        ``source`` must return the memory as of this call until the holder runs again (the holder
        keeps its arrays unchanged until then, and takes the memory back in before it changes them
        any other way). With ``cache`` False it is called at every read (a holder whose table costs
        little); else once. Give a bound method or a ``functools.partial`` of one, not a closure, so
        that ``copy.deepcopy`` of the simulation copies the holder with it.
        """
        self._source, self._cache, self.holder = source, bool(cache), holder
        self._memory = {}
        self.generation += 1

    def load(self, memory: dict) -> None:
        """Make ``memory`` (a :data:`~granular.engine.base.ContactMemory`) the committed memory; no engine holds it."""
        self._memory, self._source, self.holder = memory, None, None
        self.generation += 1
        self.version += 1

    def release(self, holder) -> None:
        """``holder`` is about to change its arrays otherwise than by running on: build the table now, held by no engine."""
        if self.holder is holder:
            self._memory = self.memory()
            self._source, self.holder = None, None

    def held_by(self, engine) -> bool:
        """Whether ``engine``'s own arrays hold the committed memory (nothing was committed or loaded since it did)."""
        return self.holder is engine

    # ------------------------------------------------------------------ masses
    def inverse_mass(self, sim, width: int | None = None):
        r"""``(inv, g)``: two ``(3, width)`` arrays, ``(1/m, 1/m, 1/I)`` and ``(g_x, g_y, 0)`` per column.

        Zero on fixed bodies and on the columns past the bodies (the numpy engine's fused walls,
        pseudo-bodies), so that the accelerations are ``F * inv + g`` for a force array ``F`` of any
        width (:math:`a = F/m + g`, :math:`\dot\omega = \tau/I`). ``width`` defaults to the cached
        one, else ``n_bodies``; cached until the scene (``sim.scene_version``), the bodies or gravity change.

        >>> from granular import Simulation, Disk
        >>> sim = Simulation(gravity=(0.0, -10.0))
        >>> _ = sim.add_grains(Disk(1.0, mass=2.0), [[0.0, 0.0], [3.0, 0.0]], fixed=[False, True])
        >>> inv, g = sim.committed.inverse_mass(sim, 3)
        >>> inv[0].tolist(), g[1].tolist()
        ([0.5, 0.0, 0.0], [-10.0, 0.0, 0.0])
        """
        st = sim.state
        nb = st.n_bodies
        cache = self._inv
        if width is None:
            width = cache[1].shape[1] if cache is not None else nb
        key = (sim.scene_version, nb, float(sim.gravity[0]), float(sim.gravity[1]))
        if cache is None or cache[0] != key or cache[1].shape[1] != width:
            free = np.zeros(width)
            free[:nb] = ~st.fixed
            mass, inertia = np.ones(width), np.ones(width)
            mass[:nb], inertia[:nb] = st.mass, st.inertia
            inv = np.vstack([free / mass, free / mass, free / inertia])
            g = np.vstack([free * sim.gravity[0], free * sim.gravity[1], np.zeros(width)])
            self._inv = (key, inv, g, g[:2, :nb] * st.mass)     # last: m g of the free bodies
        return self._inv[1], self._inv[2]

    def weight(self, sim) -> np.ndarray:
        r"""``(2, n_bodies)`` gravity force :math:`m\,\mathbf g` on each free body (0 on fixed ones) [force], cached.

        The same numbers as :func:`granular.ledger.gravity_weight`; the ledger's ``work_gravity``
        power is ``dot(weight(sim), v[:2])``.
        """
        self.inverse_mass(sim)
        return self._inv[3]

    def __repr__(self) -> str:
        return f"CommittedState(holder={type(self.holder).__name__ if self.holder is not None else None}, " \
               f"generation={self.generation}, version={self.version})"
