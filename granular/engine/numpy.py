r"""The numpy engine: the vectorised force evaluation for any Python plug-in.

``Simulation(engine="numpy")`` (or ``"auto"`` when a piece of the scene has no compiled kernel, e.g.
a student's own contact law) computes every force evaluation in whole-array NumPy operations. The
:class:`NumpyEngine` of a simulation owns everything that evaluation keeps between steps: the
neighbour list, the candidate *rows* with their per-row constants, the blocks they are evaluated
in, the per-wall candidate lists (:class:`WallLink`), its copy of the committed contact memory
(aligned with the rows; the simulation's :class:`~granular.engine.committed.CommittedState` knows
whether it is the committed one) and the caches (site offsets). It implements the
:class:`~granular.engine.base.Engine` contract: :meth:`NumpyEngine.advance` runs the integrator's
steps (``integrator.step(sim, dt)``, whose :meth:`~granular.Simulation.acceleration` calls back
:meth:`NumpyEngine.step_acceleration`), commits each step's memory (:meth:`NumpyEngine.commit`) and
integrates the ledger's powers (:meth:`NumpyEngine.ledger_powers`) into the report it returns.

One evaluation
--------------
1. **Site positions** (:meth:`NumpyEngine.site_z`): :math:`z_s = Z_b + e^{i\theta_b} a_s` with
   complex numbers :math:`z = x + iy` (skipped when every site is its body: disks).
2. **Neighbour search, only when needed** (:meth:`NumpyEngine.maybe_rebuild`): when a site moved
   more than half the skin (or a wall moved enough) since the last build, rebuild the site-site
   candidate list (:mod:`granular.neighbors`) and each wall's candidates, and compute once per row
   what does not change between rebuilds (sum of radii, reduced mass, bodies, materials, the walls'
   segments). The rows are site-site pairs, then sites against the walls' spheres, then sites
   against the walls' segments, for every wall its primitives describe
   (:func:`~granular.walls.primitives_of`: a wall of spheres and segments has rows of both kinds);
   walls are pseudo-bodies ``n_bodies + k`` of infinite mass. Contact memory is carried over by
   pair key (:func:`~granular.neighbors.remap_history`).
3. **Rows to contacts** (:meth:`NumpyEngine.evaluate`): gather both partners of every row (a flat
   segment's partner is the closest point of the segment), keep the rows with
   :math:`|z_j - z_i| < r_i + r_j`, and make them one lazy :class:`~granular.contacts.Contacts`
   batch (fields the law does not read are never computed).
4. **Law and scatter**: one ``law.evaluate`` call; :math:`F_i = (-f_n + i f_t)\,\hat n` on side *i*,
   :math:`-F_i` on side *j*, torques :math:`\mathrm{Im}(\bar a\,F)`, summed per body with
   ``np.bincount``. Above :attr:`NumpyEngine.block_rows` candidate rows this works in blocks whose
   temporaries stay in the processor's cache.
5. **Commit** (:meth:`NumpyEngine.commit`): the memory the law returned becomes the committed
   memory (one assignment; the per-kind views are re-pointed on demand).

Walls whose primitives do not describe them (a user's :class:`~granular.walls.Wall` with its own
geometry and no :meth:`~granular.walls.Wall.primitives`, or a subclass that changes the geometry
without new ones) are evaluated through their :meth:`~granular.walls.Wall.geometry`, one batch
each, after the rows.

Example
-------
>>> from granular import Simulation, Disk, FlatWall, LinearSpringDashpot
>>> sim = Simulation(law=LinearSpringDashpot(stiffness=100.0, friction=0.0), engine="numpy",
...                  walls=[FlatWall((-5.0, 0.0), (5.0, 0.0), name="floor")], gravity=(0.0, 0.0))
>>> _ = sim.add_grains(Disk(1.0), [[0.0, 0.49], [0.99, 0.49]])
>>> eng = sim.numpy_engine
>>> F = eng.step_forces(sim.state.q, sim.state.v, sim.state.t)     # (3, n_bodies + fused walls)
>>> F.shape, F[:, :2].round(6).tolist()      # k delta = 1 apart and 1 up from the floor
((3, 3), [[-1.0, 1.0], [1.0, 1.0], [0.0, 0.0]])
>>> eng.rows.I.shape[0], [l.wall.name for l in eng.fast_links]    # one site pair, two floor rows
(3, ['floor'])
"""

from __future__ import annotations

import math
from contextlib import nullcontext
from dataclasses import fields

import numpy as np

from ..contact_laws.base import ContactForces
from ..contacts import Contacts, LazyContacts
from ..errors import GranularError
from ..ledger import boundary_jump_work, dot as _dot, set_powers, trapezoid
from ..neighbors import NeighborList, remap_history
from ..walls import Wall
from .base import AdvanceReport, Engine

__all__ = ["NumpyEngine", "WallLink"]


class WallLink:
    """One wall's candidate pairs and their committed contact memory, kept by a :class:`NumpyEngine`.

    Attributes
    ----------
    wall : Wall
    site, elem : (m,) int64
        The candidate pairs ``(site, element)`` of the last neighbour search (within the skin).
    keys : (m,) int64
        Their :data:`~granular.engine.ContactMemory` keys ``site * wall.n_elements + element``, sorted.
    hist : (k, m) float64
        The committed memory of those pairs (``k = law.history_size``), aligned with ``keys``.
    pending : (k, m) float64 or None
        For a wall evaluated through its own geometry: the memory of the step not yet committed.

    Example
    -------
    A disk on a floor, with a law that keeps one memory value (the tangential spring):

    >>> from granular import Simulation, Disk, FlatWall, LinearSpringDashpot
    >>> sim = Simulation(law=LinearSpringDashpot(friction=0.5), engine="numpy",
    ...                  walls=[FlatWall((-5.0, 0.0), (5.0, 0.0), name="floor")])
    >>> _ = sim.add_grains(Disk(1.0), [[0.0, 0.49]])
    >>> sim.run(steps=1)
    >>> link = sim.numpy_engine.links[0]
    >>> link.wall.name, link.site.tolist(), link.keys.tolist(), link.hist.shape
    ('floor', [0], [0], (1, 1))
    """

    __slots__ = ("wall", "site", "elem", "keys", "_hist", "pending", "owner")

    def __init__(self, wall: Wall, k: int, owner: "NumpyEngine | None" = None):
        self.wall = wall
        self.owner = owner
        self.site = np.zeros(0, np.int64)
        self.elem = np.zeros(0, np.int64)
        self.keys = np.zeros(0, np.int64)
        self._hist = np.zeros((k, 0))
        self.pending = None

    @property
    def hist(self) -> np.ndarray:
        """The committed contact memory of this wall's candidate pairs, ``(k, len(keys))``, aligned with ``keys``."""
        if self.owner is not None:
            self.owner._sync_history()
        return self._hist

    @hist.setter
    def hist(self, value) -> None:
        self._hist = value



def _contact_velocities(ui, omi, uj, omj, bI, bJ, n, li, lj, ai, aj, du=None):
    r"""Normal velocity, a callable for the tangential one, and both bodies' spins at the contacts.

    :math:`v_n + i v_t = \bar n\,[(u_i + i\omega_i a_i) - (u_j + i\omega_j a_j)]` with complex
    velocities ``u`` and branch vectors ``ai``, ``aj``; for disks (``ai is None``) the branch vectors lie
    along the normal, :math:`a_i = l_i\hat n`, :math:`a_j = -l_j\hat n`, so the spins only add
    :math:`\omega_i l_i + \omega_j l_j` to :math:`v_t`. ``v_t`` is returned as a callable so that a
    frictionless law never pays for it. ``ui, omi`` and ``uj, omj`` are the windows of the body
    velocities that the side-*i* and side-*j* indices ``bI``, ``bJ`` point into (the whole arrays
    when the rows are evaluated in one block). ``du`` ``(m,)``: what a sheared box adds to
    :math:`u_i - u_j` (side *j*'s image moves :math:`-k_y\dot\gamma L_y` faster), or None.
    """
    oi, oj = omi[bI], omj[bJ]
    w = ui[bI]
    w -= uj[bJ]
    if du is not None:
        w += du
    if ai is None:
        w *= n.conj()
        return w.real, (lambda: w.imag + (oi * li + oj * lj)), oi, oj
    w += 1j * (oi * ai - oj * aj)             # + omega x a on both sides
    w *= n.conj()
    return w.real, (lambda: w.imag), oi, oj


def _normals(rows, dzt, d, touch):
    r"""Unit normals :math:`\hat n = \Delta z/|\Delta z|` (complex ``(m,)``) of the touching rows ``touch`` ``(m,)``
    with separations ``dzt`` and distances ``d`` ``(m,)``; coincident centres (``d = 0``) take
    :math:`\hat n = 1`, or against a segment its face normal :math:`-i E/|E|`.
    """
    if d.all():
        return dzt * (1.0 / d)                     # (complex * real is cheaper than complex / real)
    with np.errstate(invalid="ignore", divide="ignore"):
        n = dzt / d
    ng = rows.n_gather
    bad = np.flatnonzero(d == 0)
    fallback = np.ones(bad.shape[0], np.complex128)
    isflat = touch[bad] >= ng
    if isflat.any():
        E = rows.fE[touch[bad][isflat] - ng]
        fallback[isflat] = -1j * E / np.abs(E)
    n[bad] = fallback
    return n


def _scatter(F, blk, single, f, n, li, lj, ai, aj, bI, bJ, tangential: bool) -> None:
    r"""Scatter one block's contact forces ``f`` (``m`` contacts) into ``F`` ``(3, NB)`` with ``np.bincount``.

    Force on side *i* :math:`F_c = (-f_n + i f_t)\,\hat n`, :math:`-F_c` on side *j*; torques
    :math:`\mathrm{Im}(\bar a_i F_c)` and :math:`-\mathrm{Im}(\bar a_j F_c)` (disks: :math:`l_i f_t`,
    :math:`l_j f_t`), plus the law's rolling torque. One block (``single``) writes ``F`` (zero
    before); several add into the windows ``blk = (a, b, lo_i, n_i, lo_j, n_j)`` of body indices.
    """
    m = n.shape[0]
    Fc = np.empty(m, np.complex128)                  # force on i: (-f_n + i f_t) n = -f_n n + f_t (i n)
    np.negative(f.normal, out=Fc.real)
    Fc.imag = f.tangential
    Fc *= n
    if ai is None and not tangential and f.torque is None:
        Ti = Tj = None                                # frictionless disks: no torques at all
    elif ai is None:
        Ti = li * f.tangential
        Tj = lj * f.tangential
    else:
        Ti = (ai.conj() * Fc).imag
        Tj = -(aj.conj() * Fc).imag
    if f.torque is not None and Ti is not None:
        Ti = Ti + f.torque
        Tj = Tj - f.torque
    Fx, Fy = np.ascontiguousarray(Fc.real), np.ascontiguousarray(Fc.imag)
    if single:                                        # F is zero: write it
        NB = F.shape[1]
        np.subtract(np.bincount(bI, Fx, NB), np.bincount(bJ, Fx, NB), out=F[0])
        np.subtract(np.bincount(bI, Fy, NB), np.bincount(bJ, Fy, NB), out=F[1])
        if Ti is not None:
            np.add(np.bincount(bI, Ti, NB), np.bincount(bJ, Tj, NB), out=F[2])
        return
    _, _, lo_i, n_i, lo_j, n_j = blk                  # add into the windows
    Fi, Fj = F[:, lo_i:lo_i + n_i], F[:, lo_j:lo_j + n_j]
    Fi[0] += np.bincount(bI, Fx, n_i)
    Fi[1] += np.bincount(bI, Fy, n_i)
    Fj[0] -= np.bincount(bJ, Fx, n_j)
    Fj[1] -= np.bincount(bJ, Fy, n_j)
    if Ti is not None:
        Fi[2] += np.bincount(bI, Ti, n_i)
        Fj[2] += np.bincount(bJ, Tj, n_j)


def _minimum_image_z(dz: np.ndarray, box, t: float = 0.0):
    r"""Replace complex separations ``dz`` (``(m,)``, ``x + iy``) by their minimum image, in place.

    :math:`\Delta x - L_x\,\mathrm{rint}(\Delta x/L_x)` along a periodic axis (the formula of
    :meth:`Periodic.minimum_image <granular.boundaries.Periodic.minimum_image>`, on the real and
    imaginary parts as views); in a sheared box the sheared image at time ``t``
    (:meth:`LeesEdwards.image <granular.boundaries.LeesEdwards.image>`), whose :math:`k_y` ``(m,)`` is
    returned (None in a box that does not shear).
    """
    if box.shears:
        re, im = dz.real, dz.imag
        Lx, Ly = box.length
        k = np.rint(im / Ly)
        im -= Ly * k
        re -= k * box.offset(t)
        re -= Lx * np.rint(re / Lx)
        return k
    for part, k in ((dz.real, 0), (dz.imag, 1)):
        if box.periodic[k]:
            L = box.length[k]
            part -= L * np.rint(part / L)
    return None


class _Rows:
    """The candidate contact rows of the last neighbour search and their per-row constants.

    Rows are site-site pairs, then sites against the fused walls' spheres, then sites
    against their segments. Per row: ``I`` (site), ``Jz`` (partner point in ``zext``),
    ``BI``/``BJ`` (bodies; walls are pseudo-bodies ``n_bodies + k``), ``rsum``,
    ``ri``, ``rj`` (``inf`` for segments), ``meff``, ``mi``, ``mj``,
    ``inv_rmin``, ``mat_i``, ``mat_j``, ``kind`` (group index), ``H`` (memory,
    ``(k, n_rows)``) and, for segment rows, the segment ``fA + s fE`` with ``fEc`` = conj(fE)/|fE|^2.
    """


class _RowBatch(LazyContacts):
    """The engine's batch of touching rows: a :class:`~granular.contacts.LazyContacts` whose rare
    fields (radii, masses, materials, branch vectors, indices) are computed from the rows on first
    access (cheaper to set up than a dict of closures): per-row constants through ``_ROW_FIELDS``,
    the others by the ``_f_<field>`` methods below."""

    #: field -> the per-row constant of :class:`_Rows` it gathers
    _ROW_FIELDS = {"radius_i": "ri", "radius_j": "rj", "mass_i": "mi", "mass_j": "mj",
                   "material_i": "mat_i", "material_j": "mat_j"}

    def __init__(self, rows, nb, touch, n, d, overlap, bI, bJ, oi, oj, ai, aj, li, vn, vt, lo_i=0, lo_j=0):  # noqa: D107
        s = self.__dict__
        # the sources of the lazy fields (underscored: never a Contacts field)
        s.update(_rows=rows, _nb=nb, _touch=touch, _n=n, _bI=bI, _bJ=bJ, _ai=ai, _aj=aj, _li=li,
                 _lo_i=lo_i, _lo_j=lo_j)
        s["all_touching"] = True
        s["distance"], s["overlap"], s["vn"] = d, overlap, vn
        s["omega_i"], s["omega_j"] = oi, oj
        s["effective_mass"] = rows.meff[touch]
        s["history"] = rows.H.take(touch, axis=1)      # (take: 2-D fancy indexing is 2-3x slower)
        if callable(vt):
            s["_vt"] = vt
        else:
            s["vt"] = vt

    def __getattr__(self, name):
        s = self.__dict__
        if name in _RowBatch._ROW_FIELDS:
            value = getattr(s["_rows"], _RowBatch._ROW_FIELDS[name])[s["_touch"]]
        else:
            f = getattr(type(self), "_f_" + name, None)
            if f is None:
                raise AttributeError(f"{type(self).__name__} has no field {name!r}")
            value = f(self)
        s[name] = value
        return value

    def _f_vt(self):
        return self.__dict__.pop("_vt")()

    def _f_nx(self):
        return self._n.real

    def _f_ny(self):
        return self._n.imag

    def _f_i(self):
        return self._rows.I[self._touch]

    def _f_j(self):
        rows, touch = self._rows, self._touch
        ng = rows.n_gather
        kind = rows.kind[touch]
        out = rows.Jz[np.minimum(touch, ng - 1)] if ng else np.zeros(touch.shape[0], np.int64)
        for g, (link, a, b) in enumerate(rows.groups):
            if link is not None:
                sel = kind == g
                out[sel] = rows.group_elem[g][touch[sel] - a]
        return out

    def _f_body_i(self):
        return self._bI + self._lo_i if self._lo_i else self._bI

    def _f_body_j(self):
        bJ = self._bJ + self._lo_j if self._lo_j else self._bJ
        return np.where(bJ >= self._nb, -1, bJ)

    def _branch(self, side):
        if side == "i":
            return self._ai if self._ai is not None else self._li * self._n
        if self._aj is not None:
            return self._aj
        rows, touch = self._rows, self._touch
        return (-(rows.rsum[touch] - rows.ri[touch] - 0.5 * self.overlap)) * self._n

    def _f_axi(self):
        return np.ascontiguousarray(self._branch("i").real)

    def _f_ayi(self):
        return np.ascontiguousarray(self._branch("i").imag)

    def _f_axj(self):
        return np.ascontiguousarray(self._branch("j").real)

    def _f_ayj(self):
        return np.ascontiguousarray(self._branch("j").imag)


class NumpyEngine(Engine):
    r"""The vectorised engine of one :class:`~granular.Simulation` (see the module docstring).

    Every simulation makes one at construction (``sim.numpy_engine``): it runs the steps of
    ``engine="numpy"`` and answers the queries (forces, contacts, :meth:`energies`) of a simulation
    whose engine is numpy, from the committed memory, which it takes in from ``sim.committed`` when
    another engine committed it.

    Parameters
    ----------
    sim : Simulation
        The simulation it computes; read through its public pieces (``state``, ``law``, ``walls``,
        ``gravity``, ``dt``, ``skin``, ``max_overlap``).

    Attributes
    ----------
    watch_overlap : bool
        Measure the largest relative overlap in the next evaluation (and report it with
        :meth:`~granular.Simulation.record_overlap`)? The run loop sets it on the steps that are
        checked for divergence; an evaluation whose overlap may exceed ``max_overlap`` always measures.

    Example
    -------
    >>> from granular import Simulation, Dimer
    >>> sim = Simulation(engine="numpy", gravity=(0.0, 0.0))
    >>> _ = sim.add_grains(Dimer(elongation=0.5, diameter=1.0), [[0.0, 0.0], [1.49, 0.0]])
    >>> sim.run(steps=10)
    >>> eng = sim.numpy_engine
    >>> eng.disks_only, eng.rows.I.shape[0] > 0, len(eng.rows.blocks)
    (False, True, 1)
    """

    name = "numpy"

    def __init__(self, sim):
        self.sim = sim
        self._links: list[WallLink] = []
        self._disks_only = None
        self._any_fixed = False
        self._site_is_body = False
        self._nl: NeighborList | None = None
        self._pair_hist = np.zeros((sim.law.history_size, 0))
        self._pending = None                   # forces and memory of the last evaluation, until commit
        self._wall_t0 = -math.inf
        self._rows = None                      # candidate rows and their constants (see _rebuild)
        self._hist_stale = False               # rows.H newer than the _pair_hist / link.hist views
        self._block_rows = 32768
        self._z0 = None                        # site positions at the last rebuild
        self._offset_c = None                  # body-frame site offsets as complex numbers
        self._last_eval = None
        self._fast_links: list[WallLink] = []
        self._generic_links: list[WallLink] = []
        self._moving_walls = False
        self.watch_overlap = True
        self._generation = -1                  # the generation of sim.committed's memory this engine holds
        self._advancing = False                # inside advance(): overlaps go to the report, not the monitor
        self._worst = 0.0                      # largest relative overlap measured in this advance()
        self._evals = 0                        # force evaluations of this advance()
        self._t_eval = 0.0                     # the time of the evaluation in progress
        self._jumps = None                     # a sheared box: image rows each body crossed in this step, or None

    def unsupported(self, sim) -> list[str]:
        """Nothing: the numpy engine runs every scene, any Python plug-in (an empty list)."""
        return []

    # ================================================================ what it keeps
    @property
    def rows(self):
        """The candidate rows of the last neighbour search and their per-row constants (None before the first).

        Per row: ``I`` (site), ``Jz`` (partner in ``zext``: a site, or a wall's sphere after the
        sites), ``BI``/``BJ`` (bodies; fused walls are pseudo-bodies ``n_bodies + k``), ``rsum``,
        ``ri``, ``rj`` (``inf`` for segments), ``meff``, ``mi``, ``mj``, ``inv_rmin``, ``mat_i``,
        ``mat_j``, ``kind`` (group index), ``H`` (committed memory, ``(k, n_rows)``); ``groups``
        ``[(link or None, start, stop)]`` in row order (a wall of spheres and segments has two), with
        ``group_pick`` (which of the link's candidates: None for all) and ``group_elem`` (their
        elements), ``blocks`` ``[(start, stop, lo_i, n_i, lo_j, n_j)]``, and for the segment rows
        (the last ones, from ``n_gather``) the segment ``fA + s fE``.
        """
        return self._rows

    @property
    def neighbors(self) -> NeighborList | None:
        """The site-site :class:`~granular.neighbors.NeighborList` (None before the first evaluation)."""
        return self._nl

    @property
    def links(self) -> list[WallLink]:
        """One :class:`WallLink` per wall of the simulation, in the order of ``sim.walls``."""
        self._sync_links()
        return self._links

    @property
    def fast_links(self) -> list[WallLink]:
        """The walls fused into the rows at the last neighbour search: those whose primitives describe them
        (:func:`~granular.walls.primitives_of`), the walls with spheres first; wall ``a`` is pseudo-body
        ``n_bodies + a``."""
        return self._fast_links

    @property
    def generic_links(self) -> list[WallLink]:
        """The walls evaluated through their own geometry (no primitives describe them), one batch each, at the
        last neighbour search."""
        return self._generic_links

    @property
    def disks_only(self):
        """True when every site sits at its body's centre (None until :meth:`prepare`)."""
        return self._disks_only

    @property
    def site_is_body(self) -> bool:
        """True when site ``s`` is body ``s`` (disks, one site each): positions need no rotation."""
        return self._site_is_body

    @property
    def moving_walls(self) -> bool:
        """Whether an active wall moved at the last neighbour search (wall rows then follow it every step)."""
        return self._moving_walls

    def _sync_links(self) -> None:
        """A :class:`WallLink` for every wall the simulation gained since the last call (walls are only appended)."""
        walls = self.sim.walls
        if len(self._links) != len(walls):
            k = self.sim.law.history_size
            for w in walls[len(self._links):]:
                self._links.append(WallLink(w, k, self))

    def invalidate(self) -> None:
        """Forget the lists and caches after an outside change of the scene (the contact memory is kept)."""
        self._sync_links()
        self._sync_history()
        if self._nl is not None:
            self._nl.expire()
        self._z0 = None
        self._rows = None
        self._offset_c = None
        self._wall_t0 = -math.inf
        self._last_eval = None
        self._disks_only = None
        self._any_fixed = bool(self.sim.state.fixed.any())

    def forget_lists(self) -> None:
        """Rebuild the candidate rows at the next evaluation (the contact memory is kept, remapped by key)."""
        self._sync_history()
        self._rows = None

    def site_positions(self, q: np.ndarray):
        """World site centres ``(x, y)`` [length], two contiguous ``(n_sites,)`` arrays (from :meth:`site_z`)."""
        self.prepare()
        z = self.site_z(q)
        return np.ascontiguousarray(z.real), np.ascontiguousarray(z.imag)

    def site_z(self, q: np.ndarray) -> np.ndarray:
        """World site centres as complex numbers :math:`z = x + iy`, shape ``(n_sites,)``.

        :math:`z_s = Z_b + e^{i\\theta_b} a_s` with :math:`Z_b` the body centre and :math:`a_s` the
        site's body-frame offset. Complex numbers are the engine's 2-D vectors: one gather ``z[i]``
        fetches both coordinates, :math:`\\hat n = \\Delta z/|\\Delta z|`, the tangent is
        :math:`i\\hat n`, and a rotation by :math:`\\theta` is a product with :math:`e^{i\\theta}`.

        >>> import numpy as np
        >>> from granular import Simulation, Dimer
        >>> sim = Simulation()
        >>> _ = sim.add_grains(Dimer(elongation=0.5, diameter=1.0), [[1.0, 2.0]], angles=[np.pi / 2])
        >>> sim.numpy_engine.site_z(sim.state.q).round(12).tolist()      # turned a quarter: x = 1, y = 2 -+ 0.25
        [(1+1.75j), (1+2.25j)]
        """
        st = self.sim.state
        z = np.empty(st.n_sites, np.complex128)
        if self._site_is_body:
            z.real = q[0]
            z.imag = q[1]
            return z
        b = st.site_body
        zb = np.empty(st.n_bodies, np.complex128)
        zb.real = q[0]
        zb.imag = q[1]
        rot = np.empty(st.n_bodies, np.complex128)   # e^{i theta} per body (cos, sin: faster than complex exp)
        np.cos(q[2], out=rot.real)
        np.sin(q[2], out=rot.imag)
        if self._offset_c is None or self._offset_c.shape[0] != st.n_sites:
            self._offset_c = st.site_offset[0] + 1j * st.site_offset[1]
        np.multiply(rot[b], self._offset_c, out=z)   # r_s = X_b + e^{i theta_b} a_s
        z += zb[b]
        return z

    def inverse_mass(self, width: int | None = None):
        r"""``(inv, g)``, two ``(3, width)`` arrays: the simulation's :meth:`CommittedState.inverse_mass
        <granular.engine.committed.CommittedState.inverse_mass>` (``1/m, 1/m, 1/I`` and gravity per column,
        zero on fixed bodies and on the fused walls' columns).

        >>> from granular import Simulation, Disk
        >>> sim = Simulation(gravity=(0.0, -10.0))
        >>> _ = sim.add_grains(Disk(1.0, mass=2.0), [[0.0, 0.0], [3.0, 0.0]], fixed=[False, True])
        >>> inv, g = sim.numpy_engine.inverse_mass(3)
        >>> inv[0].tolist(), g[1].tolist()
        ([0.5, 0.0, 0.0], [-10.0, 0.0, 0.0])
        """
        return self.sim.committed.inverse_mass(self.sim, width)

    def weight(self) -> np.ndarray:
        r"""``(2, n_bodies)`` gravity force :math:`m\,\mathbf g` on each free body (0 on fixed ones) [force], cached.

        The same numbers as :func:`granular.ledger.gravity_weight`; the ledger's ``work_gravity``
        power is ``dot(weight(), v[:2])``.
        """
        return self.sim.committed.weight(self.sim)

    def prepare(self, sim=None) -> None:
        """Get ready for the scene: take in the committed memory if another engine committed it (:meth:`take_committed`),
        and work out the scene's shortcuts (:meth:`shortcuts`)."""
        self.take_committed()
        self.shortcuts()

    def shortcuts(self) -> None:
        """Work out once which shortcuts the scene allows (redone after every outside change).

        :attr:`disks_only` (every offset is zero: no rotation of offsets, branch vectors along the
        normal), :attr:`site_is_body` (site ``s`` is body ``s``: positions are ``q[:2]`` itself) and
        whether any body is fixed (pairs of two fixed bodies are then left out of the lists).
        """
        st = self.sim.state
        if self._disks_only is None:
            self._disks_only = st.all_offsets_zero
            self._any_fixed = bool(st.fixed.any())
            self._site_is_body = bool(self._disks_only and st.n_sites == st.n_bodies
                                      and np.array_equal(st.site_body, np.arange(st.n_bodies)))

    def maybe_rebuild(self, z: np.ndarray, t: float) -> None:
        r"""Rebuild the contact rows if a site (or a wall) may have crossed the skin since the last build.

        With :math:`d_s = \max_s |z_s - z_s^0|` (sites since the last build) and :math:`d_w` the
        largest displacement bound of a moving wall, the lists stay valid while
        :math:`2 d_s \le` skin and :math:`d_s + d_w \le` skin (two sites closing in on each other,
        a site and a wall). :math:`d_s` is first bounded by :math:`\sqrt2\max(|\Delta x|, |\Delta y|)`
        (one cheap pass over the reals); the exact value is computed only when the bound fails.
        """
        if (self._rows is None or self._z0 is None or self._z0.shape != z.shape
                or not math.isfinite(self._wall_t0)):
            self.rebuild(z, t)
            return
        dwall = 0.0
        if self._moving_walls:
            dwall = max((l.wall.displacement_bound(self._wall_t0, t) for l in self._links if l.wall.active),
                        default=0.0) if math.isfinite(self._wall_t0) else math.inf
        dz = z - self._z0
        box = self.sim.boundary
        shear = 0.0
        if box is not None:                   # a wrapped site moved by its step, not by a box length
            _minimum_image_z(dz, box, t)
            if box.shears:                    # the images slid by gamma Ly (t - t0): pairs across the y edge
                shear = 3.0 * abs(box.velocity_jump) * (t - self._wall_t0)
        skin = self.sim.skin
        # |dz| <= sqrt(2) max(|dx|, |dy|): the largest coordinate change (a cheap pass over reals)
        # settles most steps; the exact largest |dz| is computed only when that bound is not enough
        dsite = math.sqrt(2.0) * float(np.abs(dz.view(np.float64)).max()) if dz.size else 0.0
        if 2.0 * dsite + shear > skin or dsite + dwall > skin:
            dsite = float(np.abs(dz).max())
            if 2.0 * dsite + shear > skin or dsite + dwall > skin:
                self.rebuild(z, t)

    def rebuild(self, z, t) -> None:
        """Neighbour search: the candidate rows (site-site, then walls' spheres, then their segments) and constants.

        ``z`` ``(n_sites,)`` complex site positions at time ``t``. Everything that does not change
        between rebuilds is computed here once per row: sum of radii, reduced mass, owning bodies, the
        smaller radius, the wall's segment. Contact memory is carried over from the old rows by pair
        key. The pieces: the site-site pairs (:meth:`_build_pairs`), each wall's candidates
        (:meth:`_wall_candidates`), the per-row constants (:meth:`_row_constants`), the walls' tables
        and the row groups (:meth:`_wall_tables`) and the blocks (:meth:`_set_blocks`).
        """
        self._sync_links()
        x, y = np.ascontiguousarray(z.real), np.ascontiguousarray(z.imag)
        self._build_pairs(x, y, t)
        spheres, segments = self._wall_candidates(x, y, t)
        rows = self._row_constants(spheres, segments)
        self._wall_tables(rows, spheres, segments, t)
        self._set_blocks(rows, rows.n_ss, self.sim.state.n_bodies + len(self._fast_links))
        self._rows = rows
        self._z0 = z.copy()
        self._wall_t0 = t
        self._point_views(rows.H)

    def _build_pairs(self, x, y, t) -> None:
        """Rebuild the site-site :class:`~granular.neighbors.NeighborList` from site centres ``x, y`` ``(n_sites,)``
        at time ``t``, carrying the committed memory ``(k, n_pairs)`` over by pair key."""
        st = self.sim.state
        skin = self.sim.skin
        if self._nl is None:
            self._nl = NeighborList(skin)
        self._sync_history()
        old_keys, old_hist = self._nl.keys, self._pair_hist
        self._nl.skin = skin
        self._nl.build(x, y, st.site_radius, st.site_body, st.fixed if self._any_fixed else None,
                       boundary=self.sim.boundary, t=t)
        self._pair_hist = remap_history(old_keys, old_hist, self._nl.keys)

    def _wall_candidates(self, x, y, t) -> tuple[list, list]:
        """Each active wall's candidate pairs ``(site, element)`` ``(m,)`` and their memory ``(k, m)`` (by key);
        returns the parts of the walls fused into the rows, ``(spheres, segments)``, and sets
        :attr:`fast_links`, :attr:`generic_links` and :attr:`moving_walls`.

        A wall is fused when its primitives describe it (:func:`~granular.walls.primitives_of`); the
        others take the generic path (:meth:`_evaluate_generic`). The fused walls are the ones with
        spheres first, then the others (each a pseudo-body ``n_bodies + a`` in that order). A part is
        ``(a, link, prims, pick)``: the wall's sphere candidates (elements ``< n_spheres``) or its
        segment candidates, ``pick`` their indices among the wall's candidates, or None for all of them.
        """
        from ..walls import primitives_of

        r = self.sim.state.site_radius
        k = self.sim.law.history_size
        fast, generic = [], []
        for link in self._links:
            w = link.wall
            if not w.active:
                link.site = link.elem = link.keys = np.zeros(0, np.int64)
                link.hist = np.zeros((k, 0))
                continue
            s, e = w.candidates(x, y, r, self.sim.skin, t)
            keys = s * np.int64(w.n_elements) + e
            link.hist = remap_history(link.keys, link.hist, keys)
            link.site, link.elem, link.keys = s, e, keys
            prims = primitives_of(w)
            if isinstance(prims, str):
                generic.append(link)
            else:
                fast.append((link, prims))
        fast = [f for f in fast if f[1].n_spheres] + [f for f in fast if not f[1].n_spheres]
        self._fast_links, self._generic_links = [l for l, _ in fast], generic
        self._moving_walls = any(not l.wall.motion.is_static for l in self._links if l.wall.active)
        spheres, segments = [], []
        for a, (link, prims) in enumerate(fast):
            mixed = prims.n_spheres and prims.n_segments
            is_sphere = link.elem < prims.n_spheres
            if prims.n_spheres:
                spheres.append((a, link, prims, np.flatnonzero(is_sphere) if mixed else None))
            if prims.n_segments:
                segments.append((a, link, prims, np.flatnonzero(~is_sphere) if mixed else None))
        return spheres, segments

    def _row_constants(self, spheres, segments) -> _Rows:
        """The rows' partners and constants, each ``(n_rows,)``: site-site pairs, then the sphere parts' rows,
        then the segment parts' rows (``I``, ``Jz``, ``BI``, ``BJ``, radii, masses, materials; see
        :attr:`rows`); ``group_elem``: each group's elements (None for the site-site group)."""
        st = self.sim.state
        ns, nb = st.n_sites, st.n_bodies
        r, sb, mat = st.site_radius, st.site_body, st.site_material
        parts = spheres + segments
        i, j = self._nl.i, self._nl.j
        nel = [p.n_spheres for _, _, p, _ in spheres]
        el_off = np.concatenate([[0], np.cumsum(nel)]).astype(np.int64) if spheres else np.zeros(1, np.int64)
        site = [l.site if pick is None else l.site[pick] for _, l, _, pick in parts]
        elem = [l.elem if pick is None else l.elem[pick] for _, l, _, pick in parts]
        ns_ = len(spheres)
        I = [i] + site
        Jz = [j] + [ns + el_off[q] + elem[q] for q in range(ns_)]
        BJ = [sb[j]] + [np.full(s.shape[0], nb + a, np.int64) for s, (a, _, _, _) in zip(site, parts)]
        RJ = [r[j]] + [spheres[q][2].radii[elem[q]] for q in range(ns_)] + [np.zeros(s.shape[0]) for s in site[ns_:]]
        RJphys = RJ[:1 + ns_] + [np.full(s.shape[0], np.inf) for s in site[ns_:]]
        MATJ = [mat[j]] + [np.full(s.shape[0], l.wall.material, np.int64) for s, (_, l, _, _) in zip(site, parts)]
        rows = _Rows()
        rows.el_off = el_off
        rows.group_elem = [None] + elem
        rows.n_ss = n_ss = i.shape[0]
        rows.I = np.concatenate(I).astype(np.int64)
        rows.Jz = np.concatenate(Jz).astype(np.int64)
        rows.BI = sb[rows.I]
        rows.BJ = np.concatenate(BJ).astype(np.int64)
        ri = r[rows.I]
        rj = np.concatenate(RJ)
        rows.ri, rows.rj = ri, np.concatenate(RJphys)
        rows.rsum = ri + rj
        rows.inv_rmin = 1.0 / np.minimum(ri, rows.rj)
        rows.inv_rmin_max = float(rows.inv_rmin.max()) if rows.inv_rmin.size else 0.0
        rows.uniform_rmin = bool(rows.inv_rmin.size == 0 or rows.inv_rmin.min() == rows.inv_rmin_max)
        mi = st.mass[rows.BI]
        mj = np.concatenate([st.mass[sb[j]], np.full(rows.I.shape[0] - n_ss, np.inf)])
        rows.mi, rows.mj = mi, mj
        with np.errstate(invalid="ignore"):
            rows.meff = np.where(np.isinf(mj), mi, mi * mj / (mi + mj))
        rows.mat_i, rows.mat_j = mat[rows.I], np.concatenate(MATJ).astype(np.int64)
        return rows

    def _wall_tables(self, rows, spheres, segments, t) -> None:
        """The walls' parts of ``rows`` at time ``t``: the sphere table ``zext`` ``(n_sites + n_spheres,)``, the row
        groups, the segment rows' segments ``fA, fE, fEc`` ``(n_segment_rows,)``, the velocity buffers ``u, om``
        ``(n_bodies + n_fast,)``, each row's group ``kind`` and the committed memory ``H`` ``(k, n_rows)``."""
        st = self.sim.state
        ns, nb = st.n_sites, st.n_bodies
        parts = spheres + segments
        nfast = len(self._fast_links)
        n_ss, el_off = rows.n_ss, rows.el_off
        # element table of the sphere walls (world positions, refreshed per step if they move)
        rows.zext = np.empty(ns + int(el_off[-1]), np.complex128)
        rows.spheres = [(q, l, p) for q, (_, l, p, _) in enumerate(spheres)]
        for q, l, p in rows.spheres:
            ex, ey = l.wall.motion.to_world(p.centers[:, 0], p.centers[:, 1], t)
            rows.zext[ns + el_off[q]: ns + el_off[q + 1]] = ex + 1j * ey
        # groups: (link or None, start, stop) in row order, and which of the link's candidates (None: all)
        sizes = [e.shape[0] for e in rows.group_elem[1:]]
        starts = np.concatenate([[0], np.cumsum([n_ss] + sizes)]).astype(np.int64)
        rows.groups = [(None, int(starts[0]), int(starts[1]))] + [
            (l, int(starts[q + 1]), int(starts[q + 2])) for q, (_, l, _, _) in enumerate(parts)]
        rows.group_pick = [None] + [pick for _, _, _, pick in parts]
        nflat0 = int(starts[1 + len(spheres)])
        rows.n_gather = nflat0
        rows.flat = [(l, p, int(starts[1 + len(spheres) + q]) - nflat0, int(starts[2 + len(spheres) + q]) - nflat0,
                      rows.group_elem[1 + len(spheres) + q] - p.n_spheres) for q, (_, l, p, _) in enumerate(segments)]
        nf = rows.I.shape[0] - nflat0
        rows.fA = np.empty(nf, np.complex128)
        rows.fE = np.empty(nf, np.complex128)
        rows.fEc = np.empty(nf, np.complex128)
        rows.u = np.zeros(nb + nfast, np.complex128)   # per-step buffers of the body (+ wall) velocities
        rows.om = np.zeros(nb + nfast)
        self._set_flat_segments(rows, t)
        rows.kind = np.concatenate([np.full(b - a, g, np.int64) for g, (_, a, b) in enumerate(rows.groups)]) \
            if rows.I.shape[0] else np.zeros(0, np.int64)
        k = self.sim.law.history_size
        rows.H = np.concatenate([self._pair_hist] + [l.hist if pick is None else l.hist[:, pick]
                                                     for _, l, _, pick in parts], axis=1) if k else \
            np.zeros((0, rows.I.shape[0]))

    def _set_blocks(self, rows, n_ss: int, NB: int) -> None:
        """Cut the rows into blocks of at most :attr:`block_rows` site-site rows (wall rows: one block).

        Each block records the window of body indices each of its sides touches; since the
        site-site rows are sorted by site, and sites by body, a block's bodies lie in a narrow
        window, so its gathers and ``np.bincount`` scatters work on a slice of the body arrays
        that stays in cache. With few rows there is one block and the windows are everything.
        """
        R = rows.I.shape[0]
        size = self.block_rows
        if R <= size or n_ss <= size:
            rows.blocks = [(0, R, 0, NB, 0, NB)]
            rows.BIl, rows.BJl = rows.BI, rows.BJ
            return
        blocks = []
        BIl, BJl = rows.BI.copy(), rows.BJ.copy()
        edges = list(range(0, n_ss, size)) + [n_ss]
        for a, b in zip(edges[:-1], edges[1:]):
            lo_i, hi_i = int(rows.BI[a:b].min()), int(rows.BI[a:b].max()) + 1
            lo_j, hi_j = int(rows.BJ[a:b].min()), int(rows.BJ[a:b].max()) + 1
            BIl[a:b] -= lo_i
            BJl[a:b] -= lo_j
            blocks.append((a, b, lo_i, hi_i - lo_i, lo_j, hi_j - lo_j))
        if n_ss < R:
            blocks.append((n_ss, R, 0, NB, 0, NB))     # sites against walls: few rows, whole windows
        rows.blocks, rows.BIl, rows.BJl = blocks, BIl, BJl

    def _set_flat_segments(self, rows, t) -> None:
        """Each segment row's segment at time ``t``: start ``fA``, vector ``fE`` and ``fEc`` = conj(fE)/|fE|^2, complex
        ``(n_segment_rows,)``, from its wall's primitives (world frame: the wall's motion)."""
        for l, p, a, b, seg in rows.flat:
            m = l.wall.motion
            if p.n_segments == 1:                       # (a FlatWall: one segment, scalars)
                sx, sy = m.to_world(p.starts[:1, 0], p.starts[:1, 1], t)
                ex, ey = m.direction(p.directions[0, 0], p.directions[0, 1], t)
                rows.fA[a:b] = complex(sx[0], sy[0])
                rows.fE[a:b] = complex(ex, ey)
                rows.fEc[a:b] = complex(ex, -ey) / (ex * ex + ey * ey)    # conj(E) / |E|^2
                continue
            sx, sy = m.to_world(p.starts[:, 0], p.starts[:, 1], t)
            ex, ey = m.direction(p.directions[:, 0], p.directions[:, 1], t)
            A = np.array([complex(sx[s], sy[s]) for s in range(p.n_segments)])     # (the wall's few segments)
            E = np.array([complex(ex[s], ey[s]) for s in range(p.n_segments)])
            Ec = np.array([complex(ex[s], -ey[s]) / (ex[s] * ex[s] + ey[s] * ey[s]) for s in range(p.n_segments)])
            rows.fA[a:b], rows.fE[a:b], rows.fEc[a:b] = A[seg], E[seg], Ec[seg]

    @property
    def block_rows(self) -> int:
        """Candidate site-site rows per block of the force evaluation (default 32768).

        Above this many site-site rows the evaluation works block by block; each block's
        temporaries (about 20 arrays of 8-16 bytes per row) then stay in the processor's L2 cache,
        and since rows are sorted by site and sites by body, each block touches a narrow window of
        the body arrays (``rows.blocks`` holds ``(start, stop, lo_i, n_i, lo_j, n_j)``). It changes
        no result beyond rounding (forces summed in another order). Setting it cuts the rows anew
        at the next evaluation; the contact memory is kept.

        >>> import numpy as np
        >>> from granular import Simulation, Disk
        >>> sim = Simulation(engine="numpy", gravity=(0.0, 0.0))
        >>> _ = sim.add_grains(Disk(1.0), np.column_stack([1.01 * np.arange(40), np.zeros(40)]))
        >>> sim.block_rows = 10                   # (Simulation.block_rows is this property)
        >>> sim.run(steps=1)
        >>> eng = sim.numpy_engine
        >>> eng.rows.I.shape[0], [b[:2] for b in eng.rows.blocks]
        (39, [(0, 10), (10, 20), (20, 30), (30, 39)])
        """
        return self._block_rows

    @block_rows.setter
    def block_rows(self, value: int) -> None:
        if isinstance(value, bool) or not isinstance(value, (int, np.integer)) or value < 1:
            raise GranularError(f"Simulation: block_rows must be a positive int, got {value!r}; "
                                "pass e.g. block_rows=32768 (the default)")
        self._sync_history()
        self._block_rows = int(value)
        self._rows = None                      # cut anew at the next evaluation (contact memory is kept)

    @property
    def _pair_hist(self) -> np.ndarray:
        """Committed contact memory of the site-site candidate pairs, ``(k, len(_nl.keys))``."""
        self._sync_history()
        return self._pair_hist_v

    @_pair_hist.setter
    def _pair_hist(self, value) -> None:
        self._pair_hist_v = value

    def _sync_history(self) -> None:
        """Point ``_pair_hist`` and the walls' ``hist`` at the committed memory, if a step changed it.

        :meth:`_commit` only swaps ``rows.H`` (one assignment per step); whoever reads the
        per-group memory (the neighbour rebuild, a checkpoint, an invalidation) calls this first.
        """
        if self.__dict__.get("_hist_stale"):
            self._hist_stale = False
            if self._rows is not None:
                self._point_views(self._rows.H)

    def _point_views(self, H) -> None:
        """Let ``_pair_hist`` and each wall's ``hist`` view their rows of the committed memory ``H`` ``(k, n_rows)``
        (a wall of spheres and segments, whose rows lie in two groups: a copy in its candidates' order)."""
        rows = self._rows
        split = set()
        for (link, a, b), pick in zip(rows.groups, rows.group_pick):
            if link is None:
                self._pair_hist = H[:, a:b]
            elif pick is None:
                link.hist = H[:, a:b]
            else:
                if id(link) not in split:         # (its first group: a new array, filled by both groups)
                    split.add(id(link))
                    link.hist = np.zeros((H.shape[0], link.site.shape[0]))
                link._hist[:, pick] = H[:, a:b]

    def _body_velocities(self, v, t, u, om):
        """Fill ``u`` (complex ``vx + i vy``) and ``om`` for the bodies, then the walls after them.

        Static walls keep the zeros the buffers hold; moving ones get their motion at ``t``, whose
        ``(C, U, W)`` (:meth:`_wall_motion_arrays`) is returned, else ``None``.
        """
        nb = self.sim.state.n_bodies
        u.real[:nb] = v[0]
        u.imag[:nb] = v[1]
        om[:nb] = v[2]
        if not (self._moving_walls and u.shape[0] > nb):
            return None
        C, U, W = self._wall_motion_arrays(t)
        u[nb:], om[nb:] = U, W
        return C, U, W

    def _wall_motion_arrays(self, t):
        """Centre, velocity and angular velocity of each fast wall as a pseudo-body (complex, complex, real)."""
        fast = self._fast_links
        C = np.zeros(len(fast), np.complex128)
        U = np.zeros(len(fast), np.complex128)
        W = np.zeros(len(fast))
        for a, l in enumerate(fast):
            m = l.wall.motion
            if m.is_static:
                continue
            P = m.pivot + m.shift(t)
            ud = m.shift_velocity(t)
            C[a], U[a], W[a] = complex(P[0], P[1]), complex(ud[0], ud[1]), m.omega(t)
        return C, U, W

    def evaluate(self, q, v, t, z) -> np.ndarray:
        """All contact forces at ``(q, v, t)``: returns ``(3, n_bodies + n_fast_walls)`` (fx, fy, torque).

        ``q, v`` ``(3, n_bodies)``, ``z`` ``(n_sites,)`` the complex site positions. One batch holds every
        candidate row: site-site pairs, sites against the fused walls' spheres, and sites against their
        segments (whose partner point is the closest point of the segment). The rows that overlap become
        one :class:`~granular.contacts.Contacts` batch and one call of the law per block
        (:meth:`_evaluate_rows`); the forces on both sides are scattered with ``np.bincount``. Walls are
        pseudo-bodies ``n_bodies + k`` of infinite mass, so the forces on them (and the power they
        deliver when they move) come out of the same scatter. The other walls follow, one batch
        each (:meth:`_evaluate_generic`). The record of the evaluation waits for :meth:`commit`.
        """
        self.maybe_rebuild(z, t)
        self._t_eval = t                             # (a sheared box's image offset depends on it)
        rows = self._rows
        zext = self._place_walls(rows, z, t)
        R = rows.I.shape[0]
        new_H = np.zeros((self.sim.law.history_size, R))
        NB = self.sim.state.n_bodies + len(self._fast_links)
        F = np.zeros((3, NB))
        out = {"blocks": [], "generic": [], "t": t, "NB": NB, "new_H": new_H}
        if R:
            self._evaluate_rows(q, v, t, z, zext, F, new_H, out["blocks"])
        if self._generic_links:
            self._evaluate_generic(q, v, t, z, F, out["generic"])
        out["F"] = F
        self._pending = self._last_eval = out
        return F

    def _place_walls(self, rows, z, t) -> np.ndarray:
        """Move the fused walls' segments and spheres to time ``t`` (when they move); return the partner table
        ``zext``: the sites ``z`` ``(n_sites,)``, then the rough walls' spheres (``z`` itself without any)."""
        st = self.sim.state
        if self._moving_walls:
            self._set_flat_segments(rows, t)
            for q, l, p in rows.spheres:
                m = l.wall.motion
                if not m.is_static:
                    ex, ey = m.to_world(p.centers[:, 0], p.centers[:, 1], t)
                    rows.zext[st.n_sites + rows.el_off[q]: st.n_sites + rows.el_off[q + 1]] = ex + 1j * ey
        if rows.zext.shape[0] > st.n_sites:          # the walls' spheres follow the sites in zext
            zext = rows.zext
            zext[:st.n_sites] = z
            return zext
        return z

    def _evaluate_rows(self, q, v, t, z, zext, F, new_H, records) -> None:
        """The candidate rows, block by block (one block unless there are many rows: see :attr:`block_rows`):
        forces into ``F`` ``(3, NB)``, new memory into ``new_H`` ``(k, n_rows)``, each block's record into
        ``records``. Body velocities go into the buffers ``rows.u``, ``rows.om`` ``(NB,)`` (walls after the
        bodies, zero unless they move); body centres ``zc`` ``(NB,)`` only when branch vectors are needed."""
        rows = self._rows
        nb = self.sim.state.n_bodies
        u, om = rows.u, rows.om
        motion = self._body_velocities(v, t, u, om)
        zc = None
        if not (self._disks_only and not self._moving_walls):
            zc = np.empty(F.shape[1], np.complex128)
            zc.real[:nb] = q[0]
            zc.imag[:nb] = q[1]
            zc[nb:] = 0.0 if motion is None else motion[0]   # wall centres (static: any point)
        single = len(rows.blocks) == 1
        dt = self.sim.dt
        for blk in rows.blocks:
            rec = self._evaluate_block(blk, single, z, zext, u, om, zc, F, new_H, dt)
            if rec is not None:
                records.append(rec)

    def _evaluate_generic(self, q, v, t, z, F, records) -> None:
        """Walls of other kinds, through their own geometry (:meth:`Wall.geometry <granular.walls.Wall.geometry>`),
        one batch and one law call each: forces on the bodies into ``F[:, :n_bodies]``, the memory into each
        link's ``pending`` ``(k, m)``, ``(name, Contacts, ContactForces)`` into ``records``."""
        st = self.sim.state
        law, dt, nb = self.sim.law, self.sim.dt, st.n_bodies
        x = y = None
        for link in self._generic_links:
            w = link.wall
            link.pending = np.zeros_like(link.hist)
            if link.site.size == 0:
                continue
            if x is None:
                x, y = np.ascontiguousarray(z.real), np.ascontiguousarray(z.imag)
            g = w.geometry(link.site, link.elem, x, y, st.site_radius, t)
            hit = np.flatnonzero(g.overlap > 0)
            if not hit.size:
                continue
            g = g.subset(hit)
            s = link.site[hit]
            b = st.site_body[s]
            vjx, vjy = w.velocity_at(g.px, g.py, t)
            nh = hit.size
            c = Contacts.assemble(
                i=s, j=link.elem[hit], body_i=b, body_j=np.full(nh, -1, np.int64), nx=g.nx, ny=g.ny,
                distance=g.distance, overlap=g.overlap, radius_i=st.site_radius[s], radius_j=g.radius_j,
                mass_i=st.mass[b], mass_j=np.full(nh, np.inf), px=g.px, py=g.py,
                ci=(q[0][b], q[1][b]), cj=(g.px, g.py), vi=(v[0][b], v[1][b]), vj=(vjx, vjy),
                omega_i=v[2][b], omega_j=np.full(nh, w.omega(t)), material_i=st.site_material[s],
                material_j=np.full(nh, w.material, np.int64), history=link.hist[:, hit])
            f = law.evaluate(c, dt)
            link.pending[:, hit] = f.history
            Fx = -f.normal * c.nx - f.tangential * c.ny
            Fy = -f.normal * c.ny + f.tangential * c.nx
            Ti = c.axi * Fy - c.ayi * Fx
            if f.torque is not None:
                Ti = Ti + f.torque
            F[0, :nb] += np.bincount(b, Fx, nb)
            F[1, :nb] += np.bincount(b, Fy, nb)
            F[2, :nb] += np.bincount(b, Ti, nb)
            records.append((w.name, c, f))
            self._record_overlap(float(np.max(
                g.overlap / np.minimum(c.radius_i, g.radius_j))))

    def _evaluate_block(self, blk, single, z, zext, u, om, zc, F, new_H, dt):
        """Forces of the candidate rows ``[a, b)`` of one block, scattered into ``F``; its record or None.

        ``blk = (a, b, lo_i, n_i, lo_j, n_j)``: the rows, and the windows of body indices
        ``[lo, lo + n)`` their two sides touch (``rows.BIl``/``rows.BJl`` hold the row's body
        relative to its block's window). Gathers and scatters then work on a window of the body
        arrays; with blocks of ``block_rows`` rows every temporary of the block stays in the
        processor's cache, which is what keeps the cost per contact flat as N grows. The pieces: the
        partners (:meth:`_partners`), the periodic images (:meth:`_images`), the normals
        (:func:`_normals`), the branch vectors (:meth:`_branches`), one law call, the scatter
        (:func:`_scatter`) and the overlap watch (:meth:`_watch`).
        """
        a, b, lo_i, n_i, lo_j, n_j = blk
        rows = self._rows
        law = self.sim.law
        whole = a == 0 and b == rows.I.shape[0]
        zI, zJ = self._partners(a, b, whole, z, zext)
        dz = zJ - zI
        shift = du = None                              # periodic: the image shift of the site-site rows
        if self.sim.boundary is not None and a < rows.n_ss:
            shift, du = self._images(dz, a, b, zc is not None)
        dist = np.abs(dz)                              # |z_j - z_i| (one pass; faster than re^2 + im^2 on views)
        loc = (dist < (rows.rsum if whole else rows.rsum[a:b])).nonzero()[0]
        m = loc.shape[0]
        if not m:
            return None
        touch = loc + a if a else loc
        d = dist[loc]
        dzt = dz[loc]
        n = dzt * (1.0 / d) if d.all() else _normals(rows, dzt, d, touch)   # (complex * real: cheaper than / real)
        overlap = rows.rsum[touch] - d
        bI, bJ = rows.BIl[touch], rows.BJl[touch]     # bodies, relative to the block's windows
        li = rows.ri[touch] - 0.5 * overlap           # centre of i to the contact point
        ui, omi = (u, om) if single else (u[lo_i:lo_i + n_i], om[lo_i:lo_i + n_i])
        uj, omj = (u, om) if single else (u[lo_j:lo_j + n_j], om[lo_j:lo_j + n_j])
        if zc is None:
            ai = aj = None
            lj = d - li                                   # l_i + l_j = d
        else:
            ai, aj = self._branches(blk, single, zI, zc, loc, li, n, bI, bJ, shift)
            lj = None
        if du is not None:
            du = du[loc]
        vn, vt, oi, oj = _contact_velocities(ui, omi, uj, omj, bI, bJ, n, li, lj, ai, aj, du)
        if law.has_tangential:
            vt = vt()                                     # frictionless: v_t only if someone asks
        c = _RowBatch(rows, self.sim.state.n_bodies, touch, n, d, overlap, bI, bJ, oi, oj, ai, aj, li, vn, vt,
                      lo_i, lo_j)
        f = law.evaluate(c, dt)
        for r in range(new_H.shape[0]):                   # row by row: 1-D scatters are faster than 2-D
            new_H[r][touch] = f.history[r]
        _scatter(F, blk, single, f, n, li, lj, ai, aj, bI, bJ, law.has_tangential)
        self._watch(overlap, touch)
        return {"touch": touch, "contacts": c, "forces": f,
                "geom": (bI, bJ, n, li, lj if ai is None else None, ai, aj, lo_i, n_i, lo_j, n_j, du)}

    def _partners(self, a, b, whole, z, zext):
        """Both partners of the rows ``[a, b)``, complex ``(b - a,)`` each: the sites ``zI`` and ``zJ``, gathered
        from ``zext`` (a site or a sphere) or, for a segment's row, the closest point of its segment
        :math:`A + s E`, :math:`s = \\mathrm{clip}(\\mathrm{Re}((z_I - A)\\bar E)/|E|^2, 0, 1)`."""
        rows = self._rows
        ng = rows.n_gather
        I = rows.I if whole else rows.I[a:b]
        zI = z[I]
        if b <= ng:
            return zI, zext.take(rows.Jz if whole else rows.Jz[a:b], mode="clip")
        zJ = np.empty_like(zI)
        g = max(ng - a, 0)                        # rows of this block that gather their partner
        if g:
            np.take(zext, rows.Jz[a:ng], out=zJ[:g], mode="clip")   # mode="raise" would buffer the output
        f0 = max(a, ng) - ng
        f1 = b - ng
        p = zI[g:]
        A, E = rows.fA[f0:f1], rows.fE[f0:f1]
        rel = p - A
        rel *= rows.fEc[f0:f1]
        sp = rel.real                                 # projection Re((p - A) conj(E)) / |E|^2 on the segment,
        np.maximum(sp, 0.0, out=sp)                   # clipped to [0, 1]
        np.minimum(sp, 1.0, out=sp)
        np.multiply(sp, E, out=zJ[g:])
        zJ[g:] += A
        return zI, zJ

    def _images(self, dz, a, b, branches: bool):
        """In a periodic box, replace the site-site separations of ``dz`` ``(b - a,)`` (rows ``a`` from the first
        site-site rows on) by their minimum image, in place; return ``(shift, du)``: the image shift ``(b - a,)``
        (when ``branches`` are needed) and what a sheared box adds to :math:`u_i - u_j` ``(b - a,)``, each None
        when not needed."""
        shift = du = None
        box = self.sim.boundary
        e = min(b, self._rows.n_ss) - a
        raw = dz[:e].copy()
        ky = _minimum_image_z(dz[:e], box, self._t_eval)   # (wall rows are not periodic)
        if branches:
            shift = np.zeros_like(dz)
            np.subtract(dz[:e], raw, out=shift[:e])
        if ky is not None:                         # a sheared box: j's image moves -k_y gamma Ly faster
            du = np.zeros(dz.shape[0])
            np.multiply(ky, box.velocity_jump, out=du[:e])
        return shift, du

    def _branches(self, blk, single, zI, zc, loc, li, n, bI, bJ, shift):
        """Branch vectors of the touching rows ``loc`` of the block, ``(ai, aj)``: the contact point
        :math:`z_I + l_i\\hat n` minus each side's centre ``zc`` ``(NB,)`` (complex ``(m,)``, side *j* to the image
        next to site *i*; disks without moving walls need none: :math:`l_j = d - l_i`)."""
        a, b, lo_i, n_i, lo_j, n_j = blk
        pc = zI[loc] + li * n                         # contact point
        ai = pc - (zc if single else zc[lo_i:lo_i + n_i])[bI]
        aj = pc - (zc if single else zc[lo_j:lo_j + n_j])[bJ]
        if shift is not None:                     # to the image of body j next to site i
            aj -= shift[loc]
        return ai, aj

    def _watch(self, overlap, touch) -> None:
        """Record the largest overlap / smaller radius of the touching rows ``touch`` ``(m,)``: a one-pass upper
        bound, the exact value only when it matters (watched steps, or a bound above ``max_overlap``)."""
        rows = self._rows
        bound = float(overlap.max()) * rows.inv_rmin_max
        if self.watch_overlap or bound > self.sim.max_overlap:
            if not rows.uniform_rmin:
                bound = float(np.max(overlap * rows.inv_rmin[touch]))
            self._record_overlap(bound)


    def _sets(self, out) -> list[tuple[str, Contacts, ContactForces]]:
        """Split one evaluation's batches into per-kind sets (``"site"`` or a wall's name), in row order (a wall of
        spheres and segments, whose rows lie in two groups: one set, in the order of its candidates)."""
        rows = self._rows
        slot = {id(l): a + 1 for a, l in enumerate(self._fast_links)}      # set 0: the sites, then each fused wall
        parts: dict[int, list] = {}
        for rec in out["blocks"]:
            c, f = rec["contacts"], rec["forces"]
            kind = rows.kind[rec["touch"]]
            for g, ((link, a, _), pick) in enumerate(zip(rows.groups, rows.group_pick)):
                sel = np.flatnonzero(kind == g)
                if sel.size:
                    pos = None if pick is None else pick[rec["touch"][sel] - a]   # (its place among the candidates)
                    parts.setdefault(0 if link is None else slot[id(link)], []).append((c.subset(sel), ContactForces(
                        f.normal[sel], f.tangential[sel], None if f.torque is None else f.torque[sel],
                        f.history[:, sel]), pos))
        sets = []
        for key in sorted(parts):
            cs, fs, pos = zip(*parts[key])
            if len(cs) == 1:
                c, f = cs[0], fs[0]
            else:                                   # several blocks or groups: one set, in row order
                c = Contacts(**{fl.name: np.concatenate([getattr(x, fl.name) for x in cs], axis=-1)
                                for fl in fields(Contacts)})
                f = ContactForces(np.concatenate([x.normal for x in fs]), np.concatenate([x.tangential for x in fs]),
                                  None if fs[0].torque is None else np.concatenate([x.torque for x in fs]),
                                  np.concatenate([x.history for x in fs], axis=1))
                if pos[0] is not None:              # (a split wall: in its candidates' order)
                    o = np.argsort(np.concatenate(pos), kind="stable")
                    c = c.subset(o)
                    f = ContactForces(f.normal[o], f.tangential[o], None if f.torque is None else f.torque[o],
                                      f.history[:, o])
            sets.append(("site" if key == 0 else self._fast_links[key - 1].wall.name, c, f))
        return sets + out["generic"]

    def _elastic_parts(self, out) -> tuple[float, float]:
        """Normal and tangential elastic energy of one evaluation's contacts."""
        en = et = 0.0
        batches = [(rec["contacts"], rec["forces"]) for rec in out["blocks"]] + \
            [(c, f) for _, c, f in out["generic"]]
        for c, _ in batches:
            en += float(np.sum(self.sim.law.normal_energy(c)))
            et += float(np.sum(self.sim.law.tangential_energy(c)))
        return en, et

    def ledger_powers(self) -> dict:
        """Powers of every ledger channel at the end of the step just taken (full-step velocities).

        The contact forces are those of the step's last force evaluation; the relative
        velocities at the contacts are recomputed from the bodies' velocities at the end of
        the step, so the trapezoidal rule in :meth:`EnergyLedger.accumulate` integrates
        :math:`\\mathbf F\\cdot\\mathbf v` at matching times.
        """
        st = self.sim.state
        out = self._last_eval
        v = st.v
        nb = st.n_bodies
        pw = {"work_gravity": _dot(self.sim.committed.weight(self.sim), v[:2]),
              "work_walls": 0.0, "normal_dissipation": 0.0, "tangential_power": 0.0, "rolling_power": 0.0}
        if out is None:
            return pw
        NB = out["NB"]
        if out["blocks"]:
            u, om = np.zeros(NB, np.complex128), np.zeros(NB)
            motion = self._body_velocities(v, out["t"], u, om)
            if motion is not None:
                _, U, W = motion
                Fw = out["F"][:, nb:]
                pw["work_walls"] = -float(_dot(Fw[0], U.real) + _dot(Fw[1], U.imag) + _dot(Fw[2], W))
        for rec in out["blocks"]:
            f = rec["forces"]
            bI, bJ, n, li, lj, ai, aj, lo_i, n_i, lo_j, n_j, du = rec["geom"]
            vn, vt, oi, oj = _contact_velocities(u[lo_i:lo_i + n_i], om[lo_i:lo_i + n_i], u[lo_j:lo_j + n_j],
                                                 om[lo_j:lo_j + n_j], bI, bJ, n, li, lj, ai, aj, du)
            vt = vt()
            if du is not None:                     # a sheared box: the sliding images' work on side i
                fx = -f.normal * n.real - f.tangential * n.imag
                pw["work_walls"] -= float(_dot(fx, du))
            pw["normal_dissipation"] += float(_dot(self.sim.law.normal_dissipative_force(rec["contacts"], f.normal), vn))
            pw["tangential_power"] += float(_dot(f.tangential, vt))
            if f.torque is not None:
                pw["rolling_power"] += float(_dot(f.torque, oi - oj))
        for name, c, fg in out["generic"]:
            set_powers(self.sim, name, c, fg, out["t"], pw)
        return pw

    # ================================================================ commit, memory, queries
    def commit(self) -> None:
        """Make the memory of the last evaluation the committed memory (the run loop calls it after each step).

        Only ``rows.H`` is swapped (one assignment); the per-kind views are re-pointed when someone
        reads them (:meth:`memory`, a rebuild).
        """
        out = self._pending
        if out is None:
            return
        self._pending = None
        self._rows.H = out["new_H"]
        self._hist_stale = True                 # _pair_hist / link.hist re-pointed on demand (_sync_history)
        for link in self._generic_links:
            if link.pending is not None:
                link.hist = link.pending
                link.pending = None

    def memory(self, sim=None) -> dict:
        """This engine's contact memory as a :data:`~granular.engine.ContactMemory` (copies; the committed one
        once taken in from ``sim.committed``).

        ``{"site": (keys, history)}`` with the keys of the site-site candidate pairs of the last
        neighbour search, then one entry per wall by name; empty before the first evaluation.
        """
        self.take_committed()
        self._sync_links()
        self._sync_history()
        k = self.sim.law.history_size
        keys = self._nl.keys.copy() if self._nl is not None else np.zeros(0, np.int64)   # (none yet: no memory)
        mem = {"site": (keys, np.array(self._pair_hist, copy=True).reshape(k, keys.shape[0]))}
        for link in self._links:
            mem[link.wall.name] = (link.keys.copy(), np.array(link.hist, copy=True))
        return mem

    def load_memory(self, sim, memory: dict) -> None:
        """Take ``memory`` (a :data:`~granular.engine.ContactMemory`) as this engine's contact memory.

        Entries are matched by key at the next neighbour search (which this forces), so any
        superset or subset of the current pairs is fine; pairs not in ``memory`` start at zero.
        It becomes the committed memory, held by this engine (``sim.committed``). (The simulation's
        :meth:`~granular.Simulation.load_contact_memory` loads a memory into ``sim.committed`` itself,
        from where every engine takes it.)
        """
        self._load(memory)
        sim.committed.commit(self, self.memory, cache=False)
        self._generation = sim.committed.generation

    def take_committed(self) -> None:
        """Take in ``sim.committed``'s memory if another engine committed it (or it was loaded) since this one held it.

        Every evaluation and query of this engine calls it first; ``sim.numpy_engine`` too.
        """
        c = self.sim.committed
        if c.holder is self or c.generation == self._generation:
            return
        self._generation = c.generation
        self._load(c.memory())

    def _record_overlap(self, value: float) -> None:
        """A relative overlap this engine measured: into the next report inside :meth:`advance`, else the monitor."""
        if self._advancing:
            if value > self._worst:
                self._worst = value
        else:
            self.sim.record_overlap(value)

    def _load(self, memory: dict) -> None:
        """Make ``memory`` this engine's memory (see :meth:`load_memory`)."""
        self._sync_links()
        k = self.sim.law.history_size
        empty = (np.zeros(0, np.int64), np.zeros((k, 0)))
        self._sync_history()
        if self._nl is None:
            self._nl = NeighborList(self.sim.skin)

        def table(name):
            keys, hist = memory.get(name, empty)
            keys = np.asarray(keys, np.int64)
            return keys, np.asarray(hist, float).reshape(k, keys.shape[0])

        self._nl.keys, self._pair_hist = table("site")
        for link in self._links:
            link.keys, link.hist = table(link.wall.name)
        self._rows = None                      # rebuilt (memory remapped by key) at the next evaluation
        self._z0 = None
        self._wall_t0 = -math.inf
        self._pending = None
        self._last_eval = None

    def step_forces(self, q, v, t) -> np.ndarray:
        """Contact forces at ``(q, v, t)`` with the committed memory: ``(3, n_bodies + n_fused_walls)``.

        Rows ``fx, fy, torque``; the columns after the bodies are the fused walls' pseudo-bodies
        (the reaction on each wall). The new memory waits for :meth:`commit`.
        """
        return self.evaluate(q, v, t, self.site_z(q))

    def _aside(self, fn):
        """Run ``fn()`` (an evaluation at the current state) without disturbing the step in progress."""
        saved = (self._pending, [l.pending for l in self._links], self._last_eval)
        try:
            return fn()
        finally:
            self._pending, self._last_eval = saved[0], saved[2]
            for l, p in zip(self._links, saved[1]):
                l.pending = p

    # ================================================================ the Engine contract
    def forces(self, sim) -> np.ndarray:
        """Contact forces and torques on every body at ``sim``'s current state, ``(3, n_bodies)`` (:meth:`current_forces`)."""
        return self.current_forces()

    def contacts(self, sim) -> list:
        """The touching contacts at ``sim``'s current state with their forces (:meth:`contact_sets`)."""
        return self.contact_sets()

    def energies(self, sim, powers: bool = True) -> tuple[float, float, dict | None]:
        """The ledger's energies from this engine's own evaluation: :meth:`ledger_start`, or :meth:`elastic_energy`
        without ``powers`` (see :meth:`Engine.energies <granular.engine.base.Engine.energies>`)."""
        if powers:
            return self.ledger_start()
        return (*self.elastic_energy(), None)

    def resume(self, sim) -> None:
        """After observers ran mid-run: redo :meth:`prepare` if they changed the scene."""
        self.prepare()

    def step_acceleration(self, sim, q, v, t) -> np.ndarray:
        """Accelerations ``(3, n_bodies)`` at ``(q, v, t)``: the forces of :meth:`step_forces` over the masses, plus gravity.

        ``a = F * inv + g`` with ``inv, g`` from :meth:`CommittedState.inverse_mass
        <granular.engine.committed.CommittedState.inverse_mass>` (zero on fixed bodies and on the fused
        walls' columns, which are then dropped). :meth:`granular.Simulation.acceleration` returns it.
        """
        self._evals += 1
        box = sim.boundary
        if box is not None and q is sim.state.q:      # the wrap rule (granular.engine.base): before the sites
            if not box.shears:
                box.wrap_positions(q)
            elif v is sim.state.v:                    # (a sheared box: x velocities jump at the y edge)
                k = box.wrap_state(q, v, t)
                if k.any():
                    self._jumps = k if self._jumps is None else self._jumps + k
        F = self.step_forces(q, v, t)
        inv, g = sim.committed.inverse_mass(sim, F.shape[1])
        a = F * inv                  # 1/m, 1/m, 1/I per body (0 for fixed bodies and the walls after them)
        a[:2] += g[:2]               # gravity on the free bodies (it exerts no torque)
        return a[:, :sim.state.n_bodies]   # (whole rows multiply faster than the (3, n_bodies) slice)

    #: :meth:`advance` runs the divergence checks itself (see :attr:`Engine.checks_divergence
    #: <granular.engine.base.Engine.checks_divergence>`), so the driver hands it every step up to its next event
    checks_divergence = True

    def advance(self, sim, n: int, *, final: bool = True) -> AdvanceReport:
        """Run up to ``n`` steps of ``sim.integrator`` in Python, checking divergence; return the report (see
        :meth:`Engine.advance <granular.engine.base.Engine.advance>`).

        Each step: ``integrator.step(sim, dt)`` (which calls back :meth:`step_acceleration` through
        :meth:`granular.Simulation.acceleration`), :meth:`commit`, and the ledger's trapezoid over
        :meth:`ledger_powers` (into the report's integrals: the ledger itself is the driver's). Overlaps
        are measured on the check steps (``step % check_every == 0``, and the last of the run when
        ``final``), where the divergence check runs here, as in the compiled engine:
        :meth:`DivergenceMonitor.flags <granular.diagnostics.DivergenceMonitor.flags>` with this
        advance's pending overlap and integrals; a step it flags ends the advance (``flagged``: the
        driver's :meth:`~granular.diagnostics.DivergenceMonitor.check` raises or lets it pass), else the
        pending overlap is folded into the peak, as the driver's check would. So the driver returns
        from it only at its own events (observers, checkpoints, the end), with the same steps, bits
        and books as if it had checked every ``check_every`` steps itself.
        """
        st, integ = sim.state, sim.integrator
        dt, every = sim.dt, sim.check_every
        monitor = sim.monitor
        self.take_committed()
        led = sim.ledger if sim.energy_ledger and sim.ledger.started else None
        integrals = dict(led.integrals) if led is not None else None
        prev = led.last_powers if led is not None else None
        builds0 = self._nl.builds if self._nl is not None else 0
        step0 = st.step
        pending, peak = sim.pending_overlap, sim.peak_overlap
        done, flagged = 0, False
        self._advancing, self._worst, self._evals = True, 0.0, 0
        try:
            # nobody but the integrator moves q, v inside these steps: it may skip its change detection
            with integ.exclusive(sim) if hasattr(integ, "exclusive") else nullcontext():
                # --8<-- [start:numpy-advance]
                for k in range(n):
                    if self._disks_only is None:           # (the scene changed: its shortcuts anew)
                        self.prepare()
                    # overlaps are measured on the steps that are checked for divergence (and the last)
                    check = (step0 + k + 1) % every == 0 or (final and k == n - 1)
                    self.watch_overlap = check
                    integ.step(sim, dt)
                    self.commit()
                    if integrals is not None:
                        prev = trapezoid(integrals, prev, self.ledger_powers(), dt)
                        if self._jumps is not None:        # (a sheared box's velocity jumps: the boundary's work)
                            integrals["work_walls"] += boundary_jump_work(st, sim.boundary, self._jumps)
                    self._jumps = None
                    done = k + 1
                    if check:                              # the divergence check of this step
                        pending, self._worst = max(pending, self._worst), 0.0
                        if monitor.flags(sim, pending, integrals):
                            flagged = True                 # (the driver's check raises, or lets it pass)
                            break
                        peak, pending = max(peak, pending), 0.0
                # --8<-- [end:numpy-advance]
        finally:
            self._advancing = False
            self.watch_overlap = True
        builds = (self._nl.builds if self._nl is not None else 0) - builds0
        return AdvanceReport(steps=done, t=st.t, flagged=flagged, evaluations=self._evals, neighbour_builds=builds,
                             pending_overlap=max(pending, self._worst), peak_overlap=peak,
                             integrals=integrals, last_powers=None if prev is None else dict(prev),
                             memory=self.memory, memory_cached=False)

    def current_forces(self, with_walls: bool = False) -> np.ndarray:
        """Contact forces and torques at the simulation's current state, with the committed memory; nothing advances.

        ``(3, n_bodies)`` (what :meth:`granular.Simulation.forces` returns on this engine), or with
        ``with_walls`` ``(3, n_bodies + n_fused_walls)``: the columns after the bodies hold the
        force and torque the grains exert on each fused wall (:attr:`fast_links`, in that order).
        """
        self.take_committed()
        st = self.sim.state
        return self._aside(lambda: self.step_forces(st.q, st.v, st.t)[:, :None if with_walls else st.n_bodies].copy())

    def contact_sets(self) -> list:
        """The touching contacts at the current state, ``[(kind, Contacts, ContactForces)]`` (nothing advances)."""
        self.take_committed()
        st = self.sim.state

        def run():
            self.step_forces(st.q, st.v, st.t)
            return self._sets(self._pending)
        return self._aside(run)

    def elastic_energy(self) -> tuple[float, float]:
        """Normal and tangential elastic energy stored in the contacts at the current state (nothing advances)."""
        self.take_committed()
        st = self.sim.state

        def run():
            self.step_forces(st.q, st.v, st.t)
            return self._elastic_parts(self._last_eval)
        return self._aside(run)

    def ledger_start(self) -> tuple[float, float, dict]:
        """``(normal elastic, tangential elastic, powers)`` at the current state, to open the energy ledger.

        The evaluation's record is kept as the last evaluation (the powers of the first step's
        trapezoid start from it), as a run would leave it.
        """
        self.take_committed()
        st = self.sim.state
        saved = (self._pending, [l.pending for l in self._links])
        self.step_forces(st.q, st.v, st.t)
        en, et = self._elastic_parts(self._last_eval)
        pw = self.ledger_powers()
        self._pending = saved[0]
        for l, p in zip(self._links, saved[1]):
            l.pending = p
        return en, et, pw

    def report(self, sim=None) -> dict:
        """This engine's part of :meth:`granular.Simulation.engine_report`: its walls, rows, blocks and builds."""
        self.take_committed()
        rows = self._rows
        if rows is None:
            st = self.sim.state
            self.step_forces(st.q, st.v, st.t)
            self._pending = None
            rows = self._rows
        active = [l for l in self.links if l.wall.active]
        return {"fused_walls": [l.wall.name for l in self._fast_links],
                "generic_walls": [l.wall.name for l in self._generic_links],
                "walls_out_of_reach": [l.wall.name for l in active if l.site.size == 0],
                "candidate_rows": int(rows.I.shape[0]),
                "blocks": len(rows.blocks),
                "neighbour_builds": int(self._nl.builds) if self._nl is not None else 0,
                "threads": 1, "threads_requested": int(getattr(self.sim, "threads", 1))}
