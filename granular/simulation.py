r"""The :class:`Simulation`: state + grains + contact law + walls + integrator + gravity + observers.

The life of one time step
-------------------------
1. **Neighbour search** (only when needed): if some site moved more than half
   the skin since the last build (or a wall moved enough), rebuild the
   site-site candidate list (:mod:`granular.neighbors`) and each wall's
   candidates; contact memory (tangential springs) is carried over by pair key.
2. **Integration**: the integrator calls :meth:`Simulation.acceleration`
   (once per step for every shipped method), which
   a. places every site from the body coordinates
      (:math:`\mathbf r_s = \mathbf X_b + R(\theta_b)\mathbf a_s`, skipped for disks);
   b. keeps the candidates that overlap and builds a
      :class:`~granular.contacts.Contacts` batch of them only;
   c. asks the contact law for :math:`f_n, f_t` (and rolling torques);
   d. scatters :math:`\mathbf F_i = -f_n\hat n + f_t\hat t`, :math:`-\mathbf F_i`
      and the torques :math:`\mathbf a\times\mathbf F` onto the bodies with
      ``np.bincount``, adds gravity and divides by masses and inertias.
3. **Commit**: the contact memory computed during the step becomes the state;
   observers run.

Example
-------
Two disks collide head-on:

>>> import numpy as np
>>> from granular import Simulation, Disk, LinearSpringDashpot
>>> sim = Simulation(law=LinearSpringDashpot(stiffness=1e4, damping=20.0, friction=0.0),
...                  gravity=(0.0, 0.0))
>>> sim.add_grains(Disk(diameter=1.0, mass=1.0), positions=[[0.0, 0.0], [1.2, 0.0]],
...                velocities=[[1.0, 0.0], [-1.0, 0.0]])
array([0, 1])
>>> sim.run(until=0.5)
>>> e = (sim.state.v[0, 1] - sim.state.v[0, 0]) / 2.0
>>> round(float(e), 2)       # restitution, closed form 0.8004
0.8
"""

from __future__ import annotations

import math
from dataclasses import dataclass, fields
from typing import Callable, Sequence

import numpy as np

from .contact_laws import ContactLaw, get_contact_law
from .contact_laws.base import ContactForces
from ._malloc import tune_allocator
from .contacts import Contacts, LazyContacts
from .ledger import EnergyLedger
import warnings

from .errors import GranularError, GranularWarning, SimulationDiverged, check_array, check_positive
from .integrators import get_integrator
from .integrators.base import Integrator
from .integrators.stability import stability_limit_at
from .neighbors import NeighborList, remap_history
from .state import State
from .walls import Wall

__all__ = ["Simulation", "ContactSet"]


@dataclass
class ContactSet:
    """Touching contacts of one kind at one instant, with their forces.

    ``kind`` is ``"site"`` for grain-grain contacts or the wall's name.
    """

    kind: str
    contacts: Contacts
    forces: ContactForces


class _WallLink:
    """Per-wall candidate lists and contact memory kept by the simulation."""

    __slots__ = ("wall", "site", "elem", "keys", "_hist", "pending", "owner")

    def __init__(self, wall: Wall, k: int, owner: "Simulation | None" = None):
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


def _dot(a, b) -> float:
    """Sum of ``a * b`` without BLAS (``np.dot`` may wake BLAS threads: milliseconds on a busy machine)."""
    return float(np.multiply(a, b).sum())


def _contact_velocities(ui, omi, uj, omj, bI, bJ, n, li, lj, ai, aj):
    r"""Normal velocity, a callable for the tangential one, and both bodies' spins at the contacts.

    :math:`v_n + i v_t = \bar n\,[(u_i + i\omega_i a_i) - (u_j + i\omega_j a_j)]` with complex
    velocities ``u`` and branch vectors ``ai``, ``aj``; for disks (``ai is None``) the branch vectors lie
    along the normal, :math:`a_i = l_i\hat n`, :math:`a_j = -l_j\hat n`, so the spins only add
    :math:`\omega_i l_i + \omega_j l_j` to :math:`v_t`. ``v_t`` is returned as a callable so that a
    frictionless law never pays for it. ``ui, omi`` and ``uj, omj`` are the windows of the body
    velocities that the side-*i* and side-*j* indices ``bI``, ``bJ`` point into (the whole arrays
    when the rows are evaluated in one block).
    """
    oi, oj = omi[bI], omj[bJ]
    w = ui[bI]
    w -= uj[bJ]
    if ai is None:
        w *= n.conj()
        return w.real, (lambda: w.imag + (oi * li + oj * lj)), oi, oj
    w += 1j * (oi * ai - oj * aj)             # + omega x a on both sides
    w *= n.conj()
    return w.real, (lambda: w.imag), oi, oj


class _Rows:
    """The candidate contact rows of the last neighbour search and their per-row constants.

    Rows are site-site pairs, then sites against rough-wall spheres, then sites
    against flat walls. Per row: ``I`` (site), ``Jz`` (partner point in ``zext``),
    ``BI``/``BJ`` (bodies; walls are pseudo-bodies ``n_bodies + k``), ``rsum``,
    ``ri``, ``rj`` (``inf`` for flat walls), ``meff``, ``mi``, ``mj``,
    ``inv_rmin``, ``mat_i``, ``mat_j``, ``kind`` (group index), ``H`` (memory,
    ``(k, n_rows)``) and, for flat rows, the segment ``fA + s fE`` with ``fEc`` = conj(fE)/|fE|^2.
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
                out[sel] = link.elem[touch[sel] - a]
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


class Simulation:
    r"""A 2-D soft-contact granular dynamics simulation.

    Parameters
    ----------
    law : ContactLaw or str, default "gallas-sokolowski"
        The contact law (an instance, or a registry name with default
        parameters); use :class:`~granular.contact_laws.MaterialTable` for a law
        per pair of materials.
    integrator : Integrator or str, default "velocity-verlet"
        Time integrator (see :mod:`granular.integrators`).
    walls : sequence of Wall, optional
    gravity : (2,) array_like, default (0, -9.81)
        Gravitational acceleration [length/time^2].
    dt : float, optional
        Time step; default :meth:`recommended_dt` (set when the first step runs).
    dt_fraction : float, default 0.02 sqrt(2) = 0.0283
        The default time step as a fraction of the stiffest (grain-grain) contact time: 1/35 of
        it, which is 1/50 of a grain-wall contact; :math:`\omega_0\,dt = 0.089`, far inside the
        stability limit of every shipped integrator except explicit Euler.
    skin : float, optional
        Neighbour-list skin [length]; default half the smallest site radius.
    overlap_tolerance : float, default 0.05
        Largest initial overlap allowed, as a fraction of the smaller radius.
    check_every : int, default 10
        Steps between checks for divergence: NaN/inf, or an overlap beyond ``max_overlap``.
    max_overlap : float, default 0.5
        Largest overlap, as a fraction of the smaller radius, that a run may reach before it is
        declared diverged (soft-contact DEM assumes overlaps of a few per cent at most; a grain
        half inside another means the time step is too large or the contacts too soft).

    engine : str, optional
        How the steps are computed (:mod:`granular.engine`): ``"compiled"`` (Numba kernels for the
        built-in pieces, many steps per call; ``pip install "granular[fast]"``), ``"numpy"`` (the
        vectorised engine, any Python plug-in), ``"reference"`` (the textbook step, used as the
        oracle of :func:`granular.testing.check_engine`) or ``"auto"``: compiled when Numba imports
        and every piece of the scene has a kernel, else numpy. Default ``$GRANULAR_ENGINE`` or
        ``"auto"``. :meth:`engine_report` says which engine ran and why.
    energy_ledger : bool, default True
        Keep the energy ledger (:mod:`granular.ledger`): the work of gravity and moving walls and
        the energy dissipated by damping and friction, integrated over every step, so that
        :meth:`energy_balance` can check :math:`E(t) + D - W = E(0)`. Costs 12-30 % of a step
        (``benchmarks/bench_engine.py``); switch it off for the fastest runs.

    Attributes
    ----------
    state : State
        The bodies and sites.
    n_evaluations : int
        Force evaluations so far.
    block_rows : int, default 32768
        Above this many candidate site-site rows the force evaluation works in blocks of this
        many rows, so that each block's temporaries (about 20 arrays of 8-16 bytes per row) stay
        in the processor's L2 cache. It changes no result beyond rounding (forces summed in
        another order). Measured side by side on 64 000 disks by ``benchmarks/bench_engine.py``
        (``blocking`` in ``results/engine.json``).
    """

    def __init__(self, law: ContactLaw | str = "gallas-sokolowski", *, integrator: Integrator | str = "velocity-verlet",
                 walls: Sequence[Wall] = (), gravity=(0.0, -9.81), dt: float | None = None,
                 skin: float | None = None, overlap_tolerance: float = 0.05, check_every: int = 10,
                 max_overlap: float = 0.5, dt_fraction: float = 0.02 * math.sqrt(2.0),
                 energy_ledger: bool = True, engine: str | None = None):
        from .engine.base import resolve_engine_name
        self._engine = resolve_engine_name(engine)
        self._scene_version = 0                # grows with every outside change of the scene (see scene_version)
        self._compiled = None                  # the compiled engine, once a run has used it
        self._reference_run = None             # during a reference-engine run: its engine, memory, last step
        self._engine_why = ""                  # why the last run used the engine it did
        self._engine_used = None
        self.law = get_contact_law(law)
        self.integrator = get_integrator(integrator)
        self.gravity = check_array("Simulation", "gravity", gravity, (2,))
        self.state = State.empty()
        self.grains: list = []                 # distinct grain templates
        self.body_grain = np.zeros(0, np.int64)  # template index of each body
        self._links: list[_WallLink] = []
        self._disks_only = None
        self._default_skin = None              # half the smallest site radius (cached by _prepare)
        self._any_fixed = False
        self._dt = None if dt is None else check_positive("Simulation", "dt", dt, "pass a positive time step")
        self.dt_fraction = check_positive("Simulation", "dt_fraction", dt_fraction)
        self._skin = None if skin is None else check_positive("Simulation", "skin", skin)
        self.overlap_tolerance = check_positive("Simulation", "overlap_tolerance", overlap_tolerance)
        if isinstance(check_every, bool) or not isinstance(check_every, (int, np.integer)) or check_every < 1:
            raise GranularError(f"Simulation: check_every must be a positive int, got {check_every!r}; "
                                "pass e.g. check_every=10")
        self.check_every = int(check_every)
        self.max_overlap = check_positive("Simulation", "max_overlap", max_overlap)
        #: a run whose kinetic energy exceeds this many times the energy that entered it has diverged
        self.runaway_factor = 2.0
        self._max_rel_overlap = 0.0
        self._watch_overlap = True            # measure the largest overlap in this evaluation?
        #: largest overlap / smaller radius seen at any divergence check so far (a diagnostic)
        self.peak_overlap = 0.0
        self.observers: list[tuple[Callable, int]] = []
        self.n_evaluations = 0
        self._nl: NeighborList | None = None
        self._pair_hist = np.zeros((self.law.history_size, 0))
        self._pending = None                   # forces and memory of the last evaluation, until commit
        self._wall_t0 = -math.inf
        self._checked = False
        self._rows = None                      # candidate rows and their constants (see _rebuild)
        self._hist_stale = False               # rows.H newer than the _pair_hist / link.hist views
        self._block_rows = 32768
        self._inv_cache = None
        self._z0 = None                        # site positions at the last rebuild
        self._site_is_body = False
        self._offset_c = None                  # body-frame site offsets as complex numbers
        self._last_eval = None
        self._ledger_ke_end = None
        if not isinstance(energy_ledger, (bool, np.bool_)):
            raise GranularError(f"Simulation: energy_ledger must be True or False, got {energy_ledger!r}")
        self.energy_ledger = bool(energy_ledger)
        #: the energy ledger of this simulation (see :mod:`granular.ledger`)
        self.ledger = EnergyLedger()
        self._fast_links: list[_WallLink] = []
        self._generic_links: list[_WallLink] = []
        self._moving_walls = False
        if isinstance(walls, (Wall, str, bytes)) or not hasattr(walls, "__iter__"):
            raise GranularError(f"Simulation: walls must be a sequence of Wall objects, got {walls!r}; "
                                "pass e.g. walls=[floor] (a list, also for one wall)")
        for w in walls:
            self.add_wall(w)

    # ================================================================ building
    def add_grains(self, grains, positions, angles=None, velocities=None, omegas=None, fixed=False) -> np.ndarray:
        """Add grains as bodies; return their body indices, shape ``(n,)``.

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

        Raises
        ------
        GranularError
            For a wrong shape, a non-finite value, a bool or string where a number is wanted, or
            anything but grains; every argument is checked before anything is added, so a refused
            call leaves the simulation as it was. ``n = 0`` adds nothing and returns an empty array.
        """
        from .grains.base import Grain

        o = "Simulation.add_grains"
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
                f"Simulation.add_grains: grains must be one Grain or a sequence of {n} Grains "
                f"(one per position), got {type(grains).__name__} of length {len(glist)}")

        # every per-body array is checked before anything is added, so a bad call leaves the simulation as it was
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
        fixed = np.broadcast_to(fx, (n,))
        if n == 0:
            return np.zeros(0, np.int64)
        ids: dict[int, int] = {id(g): k for k, g in enumerate(self.grains)}
        tmpl = np.empty(n, np.int64)
        for k, g in enumerate(glist):  # setup only: one dict lookup per grain
            if id(g) not in ids:
                ids[id(g)] = len(self.grains)
                self.grains.append(g)
            tmpl[k] = ids[id(g)]
        uniq = np.unique(tmpl)
        mass = np.array([g.mass for g in self.grains])[tmpl]
        inertia = np.array([g.inertia for g in self.grains])[tmpl]
        bodies = self.state.add_bodies(pos, mass, inertia, angle=angles, velocity=velocities, omega=omegas,
                                       fixed=fixed)
        # sites, grouped by template for vectorised construction
        site_body, site_off, site_r, site_mat = [], [], [], []
        for u in uniq:
            g = self.grains[u]
            b = bodies[tmpl == u]
            keep = np.asarray(getattr(g, "contact_mask", np.ones(g.n_sites, bool)))  # covered disks: no site
            m = int(keep.sum())
            site_body.append(np.repeat(b, m))
            site_off.append(np.tile(np.asarray(g.offsets)[keep], (b.shape[0], 1)))
            site_r.append(np.tile(np.asarray(g.radii)[keep], b.shape[0]))
            site_mat.append(np.full(b.shape[0] * m, g.material))
        sb = np.concatenate(site_body)
        order = np.argsort(sb, kind="stable")   # keep each body's sites contiguous, in body order
        self.state.add_sites(sb[order], np.concatenate(site_off)[order], np.concatenate(site_r)[order],
                             np.concatenate(site_mat)[order])
        self.body_grain = np.concatenate([self.body_grain, tmpl])
        if self.ledger.started:   # the new grains bring their kinetic energy into the books
            st = self.state
            b = bodies[~st.fixed[bodies]]
            self.ledger.added += 0.5 * float(np.sum(st.mass[b] * (st.v[0][b] ** 2 + st.v[1][b] ** 2))
                                             + np.sum(st.inertia[b] * st.v[2][b] ** 2))
            if self._ledger_ke_end is not None:
                self._ledger_ke_end = self.kinetic_energy()
        self._checked = False   # new grains: check initial overlaps again
        self._invalidate()
        return bodies

    def add_wall(self, wall: Wall) -> Wall:
        """Add a wall; returns it."""
        if not isinstance(wall, Wall):
            raise GranularError(f"Simulation.add_wall: expected a Wall (FlatWall, RoughWall, ...), got {wall!r}")
        if any(link.wall.name == wall.name for link in self._links):
            raise GranularError(f"Simulation.add_wall: a wall named {wall.name!r} exists already; "
                                "give each wall a unique name=")
        self._links.append(_WallLink(wall, self.law.history_size, self))
        self._invalidate()
        return wall

    @property
    def walls(self) -> list[Wall]:
        """The walls (active and removed)."""
        return [link.wall for link in self._links]

    def wall(self, name: str) -> Wall:
        """The wall called ``name``."""
        for link in self._links:
            if link.wall.name == name:
                return link.wall
        raise GranularError(f"Simulation: no wall named {name!r}; walls are {[w.name for w in self.walls]}")

    def remove_wall(self, wall: Wall | str) -> None:
        """Remove a wall during a run (it stays in :attr:`walls`, inactive)."""
        w = self.wall(wall) if isinstance(wall, str) else wall
        if self.ledger.started and w.active and self.state.n_bodies:
            lost = [cs for cs in self.contacts() if cs.kind == w.name]   # their stored energy leaves the books
            self.ledger.removed += sum(float(np.sum(self.law.elastic_energy(cs.contacts))) for cs in lost)
        w.remove()
        self._invalidate()

    def set_gravity(self, gravity) -> None:
        """Change the gravitational acceleration, shape (2,), between steps (e.g. to tilt a scene)."""
        self.gravity[...] = check_array("Simulation", "gravity", gravity, (2,))

    def set_motion(self, wall: Wall | str, motion) -> None:
        """Give a wall a new prescribed motion (e.g. start tilting the floor)."""
        from .walls import Motion
        w = self.wall(wall) if isinstance(wall, str) else wall
        if not isinstance(motion, Motion):
            raise GranularError(f"Simulation.set_motion: motion must be a Motion, got {motion!r}")
        w.motion = motion
        self._invalidate()

    def freeze(self, bodies) -> None:
        """Make bodies fixed and at rest (e.g. grains that fell off the floor); they then feel no force."""
        st = self.state
        if self.ledger.started:
            sel = np.zeros(st.n_bodies, bool)
            sel[bodies] = True
            sel &= ~st.fixed
            self.ledger.removed += 0.5 * float(np.sum(st.mass[sel] * (st.v[0][sel] ** 2 + st.v[1][sel] ** 2))
                                               + np.sum(st.inertia[sel] * st.v[2][sel] ** 2))
        st.fixed[bodies] = True
        st.v[:, bodies] = 0.0
        if self._ledger_ke_end is not None:        # booked above, not an outside change
            self._ledger_ke_end = self.kinetic_energy()
        self._any_fixed = bool(st.fixed.any())
        self._invalidate()

    def attach(self, observer: Callable[["Simulation"], None], every: int = 1) -> None:
        """Call ``observer(sim)`` after every ``every``-th step. Observers only read."""
        if not callable(observer):
            raise GranularError(f"Simulation.attach: observer must be callable, got {observer!r}")
        if not isinstance(every, int) or every < 1:
            raise GranularError(f"Simulation.attach: every must be a positive int, got {every!r}")
        self.observers.append((observer, every))

    @property
    def engine(self) -> str:
        """The engine asked for: ``"auto"``, ``"compiled"``, ``"numpy"`` or ``"reference"`` (see :mod:`granular.engine`).

        It may be changed between runs; the next run hands the state over (contact memory and
        the integrator's cache go through public methods, so nothing is lost or recomputed).
        """
        return self._engine

    @engine.setter
    def engine(self, value) -> None:
        from .engine.base import resolve_engine_name
        self._engine = resolve_engine_name(value)
        self._engine_used = None

    @property
    def scene_version(self) -> int:
        """A counter that grows with every outside change of the scene (grains, walls, motions, frozen bodies).

        Engines compare it with the value they prepared for, to know when to start afresh.
        """
        return self._scene_version

    def load_contact_memory(self, memory: dict) -> None:
        """Make ``memory`` (a :data:`~granular.engine.ContactMemory`) the committed contact memory.

        The inverse of :meth:`contact_memory`: entries are matched by key at the next
        neighbour search, so any superset or subset of the current pairs is fine; pairs not in
        ``memory`` start with zero memory. Engines hand their memory over with it; nothing
        else about the state changes.
        """
        k = self.law.history_size
        empty = (np.zeros(0, np.int64), np.zeros((k, 0)))
        self._sync_history()
        if self._nl is None:
            self._nl = NeighborList(self.skin)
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

    def _invalidate(self) -> None:
        """Forget neighbour lists and integrator history after an outside change."""
        self._scene_version += 1
        self._sync_history()
        if self._nl is not None:
            self._nl._x0 = None
        self._z0 = None
        self._rows = None
        self._inv_cache = None
        self._offset_c = None
        self._wall_t0 = -math.inf
        self._last_eval = None
        self.ledger._prev = None          # the powers change with the scene: restart the trapezoid
        self.integrator.reset()
        self._disks_only = None

    # ================================================================ time step
    @property
    def skin(self) -> float:
        """Neighbour-list skin [length]."""
        if self._skin is not None:
            return self._skin
        if self._disks_only is None or self._default_skin is None:   # (cached by _prepare)
            return 0.5 * float(self.state.site_radius.min()) if self.state.n_sites else 0.0
        return self._default_skin

    @property
    def dt(self) -> float:
        """The time step (default :meth:`recommended_dt`)."""
        if self._dt is None:
            self._dt = self.recommended_dt()
        return self._dt

    @dt.setter
    def dt(self, value: float) -> None:
        self._dt = check_positive("Simulation", "dt", value, "pass a positive time step")

    def contact_frequency(self) -> float:
        r"""Largest contact angular frequency :math:`\omega_0` over the grain templates.

        For a cluster the contact point may lie :math:`a` (at most the bounding
        radius) from the centre of mass, where the body responds like a mass
        :math:`m_c = (1/m + a^2/I)^{-1} < m`: forgetting this rotational inertia
        is a classic cause of unstable runs with elongated grains. The stiffest
        contact is between two such grains (reduced mass :math:`m_c/2`); against a
        wall the frequency is :math:`\sqrt2` lower.
        """
        return self._stiffest_contact()[0]

    def _stiffest_contact(self) -> tuple[float, float, float, float]:
        """``(omega0, mass, radius, contact_mass)`` of the stiffest grain-grain contact over the templates."""
        if not self.grains:
            raise GranularError("Simulation: add grains before asking for a time step")
        best = (0.0, 1.0, 1.0, 1.0)
        for g in self.grains:
            r = float(np.min(g.radii))
            if g.n_sites == 1:
                mc = g.mass
            else:
                a = float(g.bounding_radius)
                mc = 1.0 / (1.0 / g.mass + a * a / g.inertia)
            w = self.law.critical_frequency(g.mass, r, 0.5 * mc)   # two such grains meet
            if w > best[0]:
                best = (w, g.mass, r, 0.5 * mc)
        return best

    def engine_report(self) -> dict:
        """Which pieces of the engine this scene uses: the cheapest correct path, and why.

        Returns a JSON-ready dict: ``geometry`` (``"disks"``: site = body, no offset rotation, branch
        vectors along the normal; or ``"rigid clusters"``), ``tangential`` (False: the law is
        frictionless, so no tangential velocity, force or torque is computed), ``fused_walls`` (walls
        whose contacts join the one batch), ``generic_walls`` (walls with their own geometry, one
        batch each), ``walls_out_of_reach`` (active walls with no site within the skin at the last
        neighbour search: they cost nothing per step), ``moving_walls``, ``candidate_rows``,
        ``blocks`` (how many blocks the rows are evaluated in, see ``block_rows``),
        ``neighbour_builds``, ``integrator``, ``energy_ledger`` and ``allocator_tuned``.

        Example
        -------
        >>> from granular import Simulation, Disk, FlatWall, LinearSpringDashpot
        >>> sim = Simulation(law=LinearSpringDashpot(friction=0.0), walls=[FlatWall((-9, 0), (9, 0)),
        ...                  FlatWall((50, 0), (50, 9), name="far")])
        >>> _ = sim.add_grains(Disk(diameter=1.0, mass=1.0), [[0.0, 0.6], [1.2, 0.6]])
        >>> sim.run(steps=1)
        >>> r = sim.engine_report()
        >>> r["geometry"], r["tangential"], r["walls_out_of_reach"]
        ('disks', False, ['far'])
        """
        self._ensure_ready()
        from ._malloc import _DONE
        if self._engine_used is None:
            try:
                self._choose_engine()
            except GranularError as err:
                self._engine_used, self._engine_why = self.engine, str(err)
        comp = self._compiled
        report = {
            "engine": self._engine_used,
            "engine_reason": self._engine_why,
            "compile_seconds": float(comp.compile_seconds) if comp is not None else 0.0,
            "geometry": "disks" if self._disks_only else "rigid clusters",
            "site_is_body": bool(self._site_is_body),
            "tangential": bool(self.law.has_tangential),
            "law": self.law.name,
            "removed_walls": [l.wall.name for l in self._links if not l.wall.active],
            "moving_walls": any(not l.wall.motion.is_static for l in self._links if l.wall.active),
            "integrator": self.integrator.name,
            "energy_ledger": self.energy_ledger,
            "allocator_tuned": bool(_DONE),
        }
        if self._engine_used == "compiled" and comp is not None and comp.prepared_for(self):
            report.update(comp.report(self))        # its own lists (no numpy evaluation, no numpy memory)
            return report
        rows = self._rows
        if rows is None:
            self._evaluate(self.state.q, self.state.v, self.state.t, self._site_z(self.state.q))
            self._pending = None
            rows = self._rows
        active = [l for l in self._links if l.wall.active]
        report.update({
            "fused_walls": [l.wall.name for l in self._fast_links],
            "generic_walls": [l.wall.name for l in self._generic_links],
            "walls_out_of_reach": [l.wall.name for l in active if l.site.size == 0],
            "candidate_rows": int(rows.I.shape[0]),
            "blocks": len(rows.blocks),
            "neighbour_builds": int(self._nl.builds) if self._nl is not None else 0,
        })
        return report

    def damping_ratio(self) -> float:
        r"""Damping ratio :math:`\\zeta = c/(2 m_c\\omega_0)` of the stiffest contact (see :meth:`contact_frequency`)."""
        w, mass, r, mc = self._stiffest_contact()
        return self.law.damping_ratio(mass, r, mc)

    def recommended_dt(self, fraction: float | None = None) -> float:
        r"""``fraction`` of the contact time :math:`\pi/\omega_0` of the stiffest contact (default ``dt_fraction``)."""
        fraction = self.dt_fraction if fraction is None else check_positive("Simulation", "fraction", fraction)
        w = self.contact_frequency()
        if not math.isfinite(w) or w <= 0:
            raise GranularError(f"Simulation: the contact law {self.law!r} gives no contact frequency; "
                                "pass dt= explicitly")
        return fraction * math.pi / w

    # ================================================================ Dynamics protocol
    @property
    def q(self) -> np.ndarray:
        """Body coordinates, (3, n_bodies) (the integrator updates them in place)."""
        return self.state.q

    @q.setter
    def q(self, value: np.ndarray) -> None:
        if value is not self.state.q:
            self.state.q[...] = value

    @property
    def v(self) -> np.ndarray:
        """Body velocities, (3, n_bodies)."""
        return self.state.v

    @v.setter
    def v(self, value: np.ndarray) -> None:
        if value is not self.state.v:
            self.state.v[...] = value

    @property
    def t(self) -> float:
        """Simulation time."""
        return self.state.t

    @t.setter
    def t(self, value: float) -> None:
        self.state.t = value

    def _site_positions(self, q: np.ndarray):
        """World site centres ``(x, y)``, two ``(n_sites,)`` arrays (from :meth:`_site_z`)."""
        self._prepare()
        z = self._site_z(q)
        return np.ascontiguousarray(z.real), np.ascontiguousarray(z.imag)

    def _site_z(self, q: np.ndarray) -> np.ndarray:
        """World site centres as complex numbers :math:`z = x + iy`, shape ``(n_sites,)``.

        Complex numbers are the engine's 2-D vectors: one gather ``z[i]`` fetches
        both coordinates, :math:`\\hat n = \\Delta z/|\\Delta z|`, the tangent is
        :math:`i\\hat n`, and a rotation by :math:`\\theta` is a product with
        :math:`e^{i\\theta}`.
        """
        st = self.state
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

    def acceleration(self, q: np.ndarray, v: np.ndarray, t: float) -> np.ndarray:
        """Accelerations ``(3, n_bodies)`` at ``(q, v, t)``: forces/masses + gravity, torques/inertias."""
        self.n_evaluations += 1
        st = self.state
        nb = st.n_bodies
        if self._reference_run is not None:           # engine="reference": the textbook step
            F = self._reference_forces(q, v, t)
        else:
            F = self._evaluate(q, v, t, self._site_z(q))
        inv, g = self._inverse_mass(F.shape[1])
        a = F * inv                  # 1/m, 1/m, 1/I per body (0 for fixed bodies and the walls after them)
        a[:2] += g[:2]               # gravity on the free bodies (it exerts no torque)
        return a[:, :nb]             # (whole rows multiply faster than the (3, n_bodies) slice)

    def _inverse_mass(self, width: int | None = None):
        """``(3, width)`` arrays ``(1/m, 1/m, 1/I)`` and gravity, zero on fixed bodies and on the
        columns past the bodies (the walls' pseudo-bodies); ``width`` defaults to the cached one,
        else ``n_bodies`` (cached)."""
        st = self.state
        nb = st.n_bodies
        cache = self._inv_cache
        if width is None:
            width = cache[1].shape[1] if cache is not None else nb
        key = (nb, float(self.gravity[0]), float(self.gravity[1]), self._any_fixed)
        if cache is None or cache[0] != key or cache[1].shape[1] != width:
            free = np.zeros(width)
            free[:nb] = ~st.fixed
            mass, inertia = np.ones(width), np.ones(width)
            mass[:nb], inertia[:nb] = st.mass, st.inertia
            inv = np.vstack([free / mass, free / mass, free / inertia])
            g = np.vstack([free * self.gravity[0], free * self.gravity[1], np.zeros(width)])
            self._inv_cache = (key, inv, g, g[:2, :nb] * st.mass)     # last: m g of the free bodies
        return self._inv_cache[1], self._inv_cache[2]

    def _weight(self) -> np.ndarray:
        """``(2, n)`` gravity force ``m g`` on each free body (0 on fixed ones), cached."""
        self._inverse_mass()
        return self._inv_cache[3]

    # ================================================================ contacts
    def _prepare(self) -> None:
        """Work out once which shortcuts the scene allows (redone after every outside change)."""
        st = self.state
        if self._disks_only is None:
            self._disks_only = st.all_offsets_zero
            self._any_fixed = bool(st.fixed.any())
            self._site_is_body = bool(self._disks_only and st.n_sites == st.n_bodies
                                      and np.array_equal(st.site_body, np.arange(st.n_bodies)))
            self._default_skin = 0.5 * float(st.site_radius.min()) if st.n_sites else 0.0

    def _maybe_rebuild(self, z: np.ndarray, t: float) -> None:
        """Rebuild the contact rows if a site (or a wall) may have crossed the skin since the last build."""
        if (self._rows is None or self._z0 is None or self._z0.shape != z.shape
                or not math.isfinite(self._wall_t0)):
            self._rebuild(z, t)
            return
        dwall = 0.0
        if self._moving_walls:
            dwall = max((l.wall.displacement_bound(self._wall_t0, t) for l in self._links if l.wall.active),
                        default=0.0) if math.isfinite(self._wall_t0) else math.inf
        dz = z - self._z0
        skin = self.skin
        # |dz| <= sqrt(2) max(|dx|, |dy|): the largest coordinate change (a cheap pass over reals)
        # settles most steps; the exact largest |dz| is computed only when that bound is not enough
        dsite = math.sqrt(2.0) * float(np.abs(dz.view(np.float64)).max()) if dz.size else 0.0
        if 2.0 * dsite > skin or dsite + dwall > skin:
            dsite = float(np.abs(dz).max())
            if 2.0 * dsite > skin or dsite + dwall > skin:
                self._rebuild(z, t)

    def _rebuild(self, z, t) -> None:
        """Neighbour search: the candidate rows (site-site, then sphere walls, then flat walls) and their constants.

        Everything that does not change between rebuilds is computed here once per
        row: sum of radii, reduced mass, owning bodies, the smaller radius, the
        wall's segment. Contact memory is carried over from the old rows by pair key.
        """
        from .walls.flat import FlatWall
        from .walls.rough import SphereWall

        st = self.state
        skin = self.skin
        ns, nb = st.n_sites, st.n_bodies
        x, y = np.ascontiguousarray(z.real), np.ascontiguousarray(z.imag)
        k = self.law.history_size
        if self._nl is None:
            self._nl = NeighborList(skin)
        self._sync_history()
        old_keys, old_hist = self._nl.keys, self._pair_hist
        self._nl.skin = skin
        self._nl.build(x, y, st.site_radius, st.site_body, st.fixed if self._any_fixed else None)
        self._pair_hist = remap_history(old_keys, old_hist, self._nl.keys)
        r, sb, mat = st.site_radius, st.site_body, st.site_material
        # ---- wall candidates
        sphere, flat, generic = [], [], []
        for link in self._links:
            w = link.wall
            if not w.active:
                link.site = link.elem = link.keys = np.zeros(0, np.int64)
                link.hist = np.zeros((k, 0))
                continue
            s, e = w.candidates(x, y, r, skin, t)
            keys = s * np.int64(w.n_elements) + e
            link.hist = remap_history(link.keys, link.hist, keys)
            link.site, link.elem, link.keys = s, e, keys
            if type(w).geometry is SphereWall.geometry and isinstance(w, SphereWall):
                sphere.append(link)
            elif type(w).geometry is FlatWall.geometry and isinstance(w, FlatWall):
                flat.append(link)
            else:
                generic.append(link)
        fast = sphere + flat
        self._fast_links, self._generic_links = fast, generic
        self._moving_walls = any(not l.wall.motion.is_static for l in self._links if l.wall.active)
        # ---- rows
        i, j = self._nl.i, self._nl.j
        nel = [l.wall.n_elements for l in sphere]
        el_off = np.concatenate([[0], np.cumsum(nel)]).astype(np.int64) if sphere else np.zeros(1, np.int64)
        I = [i] + [l.site for l in fast]
        Jz = [j] + [ns + el_off[a] + l.elem for a, l in enumerate(sphere)]
        BJ = [sb[j]] + [np.full(l.site.shape[0], nb + a, np.int64) for a, l in enumerate(fast)]
        RJ = [r[j]] + [l.wall.radii[l.elem] for l in sphere] + [np.zeros(l.site.shape[0]) for l in flat]
        RJphys = RJ[:1 + len(sphere)] + [np.full(l.site.shape[0], np.inf) for l in flat]
        MATJ = [mat[j]] + [np.full(l.site.shape[0], l.wall.material, np.int64) for l in fast]
        rows = _Rows()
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
        n_ss = i.shape[0]
        mj = np.concatenate([st.mass[sb[j]], np.full(rows.I.shape[0] - n_ss, np.inf)])
        rows.mi, rows.mj = mi, mj
        with np.errstate(invalid="ignore"):
            rows.meff = np.where(np.isinf(mj), mi, mi * mj / (mi + mj))
        rows.mat_i, rows.mat_j = mat[rows.I], np.concatenate(MATJ).astype(np.int64)
        # element table of the sphere walls (world positions, refreshed per step if they move)
        n_el = int(el_off[-1])
        rows.zext = np.empty(ns + n_el, np.complex128)
        for a, l in enumerate(sphere):
            ex, ey = l.wall.motion.to_world(l.wall.centers[:, 0], l.wall.centers[:, 1], t)
            rows.zext[ns + el_off[a]: ns + el_off[a + 1]] = ex + 1j * ey
        rows.el_off = el_off
        # groups: (link or None, start, stop) in row order; flat rows come last
        starts = np.concatenate([[0], np.cumsum([n_ss] + [l.site.shape[0] for l in fast])]).astype(np.int64)
        rows.groups = [(None, int(starts[0]), int(starts[1]))] + [
            (l, int(starts[a + 1]), int(starts[a + 2])) for a, l in enumerate(fast)]
        nflat0 = int(starts[1 + len(sphere)])
        rows.n_gather = nflat0
        rows.flat = [(l, int(starts[1 + len(sphere) + a]) - nflat0, int(starts[2 + len(sphere) + a]) - nflat0)
                     for a, l in enumerate(flat)]
        nf = rows.I.shape[0] - nflat0
        rows.fA = np.empty(nf, np.complex128)
        rows.fE = np.empty(nf, np.complex128)
        rows.fEc = np.empty(nf, np.complex128)
        rows.u = np.zeros(nb + len(fast), np.complex128)   # per-step buffers of the body (+ wall) velocities
        rows.om = np.zeros(nb + len(fast))
        self._set_flat_segments(rows, t)
        rows.kind = np.concatenate([np.full(b - a, g, np.int64) for g, (_, a, b) in enumerate(rows.groups)]) \
            if rows.I.shape[0] else np.zeros(0, np.int64)
        rows.H = np.concatenate([self._pair_hist] + [l.hist for l in fast], axis=1) if k else \
            np.zeros((0, rows.I.shape[0]))
        self._set_blocks(rows, n_ss, nb + len(fast))
        self._rows = rows
        self._z0 = z.copy()
        self._wall_t0 = t
        self._point_views(rows.H)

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
        for l, a, b in rows.flat:
            w = l.wall
            sx, sy = w.motion.to_world(np.array([w.start[0]]), np.array([w.start[1]]), t)
            ex, ey = w.motion.direction(w.end[0] - w.start[0], w.end[1] - w.start[1], t)
            rows.fA[a:b] = complex(sx[0], sy[0])
            rows.fE[a:b] = complex(ex, ey)
            rows.fEc[a:b] = complex(ex, -ey) / (ex * ex + ey * ey)    # conj(E) / |E|^2

    @property
    def block_rows(self) -> int:
        """Candidate site-site rows per block of the force evaluation (default 32768; see the class docstring)."""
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
        """Let ``_pair_hist`` and each wall's ``hist`` view their rows of the committed memory ``H``."""
        rows = self._rows
        for link, a, b in rows.groups:
            if link is None:
                self._pair_hist = H[:, a:b]
            else:
                link.hist = H[:, a:b]

    def _body_velocities(self, v, t, u, om):
        """Fill ``u`` (complex ``vx + i vy``) and ``om`` for the bodies, then the walls after them.

        Static walls keep the zeros the buffers hold; moving ones get their motion at ``t``, whose
        ``(C, U, W)`` (:meth:`_wall_motion_arrays`) is returned, else ``None``.
        """
        nb = self.state.n_bodies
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

    def _evaluate(self, q, v, t, z) -> np.ndarray:
        """All contact forces at ``(q, v, t)``: returns ``(3, n_bodies + n_fast_walls)`` (fx, fy, torque).

        One batch holds every candidate row: site-site pairs, sites against the
        spheres of rough walls, and sites against flat walls (whose partner point is
        the closest point of the segment). The rows that overlap become one
        :class:`~granular.contacts.Contacts` batch and one call of the law; the
        forces on both sides are scattered with ``np.bincount``. Walls are
        pseudo-bodies ``n_bodies + k`` of infinite mass, so the forces on them (and
        the power they deliver when they move) come out of the same scatter.
        """
        self._maybe_rebuild(z, t)
        st = self.state
        rows = self._rows
        law = self.law
        dt = self.dt
        nb = st.n_bodies
        nw = len(self._fast_links)
        NB = nb + nw
        moving = self._moving_walls
        if moving:
            self._set_flat_segments(rows, t)
            for a, l in enumerate(self._fast_links[:len(rows.el_off) - 1]):
                w = l.wall
                if not w.motion.is_static:
                    ex, ey = w.motion.to_world(w.centers[:, 0], w.centers[:, 1], t)
                    rows.zext[st.n_sites + rows.el_off[a]: st.n_sites + rows.el_off[a + 1]] = ex + 1j * ey
        if rows.zext.shape[0] > st.n_sites:          # rough-wall spheres follow the sites in zext
            zext = rows.zext
            zext[:st.n_sites] = z
        else:
            zext = z
        # ---- the candidate rows, block by block (one block unless there are many rows: see block_rows)
        k = law.history_size
        R = rows.I.shape[0]
        new_H = np.zeros((k, R))
        F = np.zeros((3, NB))
        out = {"blocks": [], "generic": [], "t": t, "NB": NB, "new_H": new_H}
        if R:
            u, om = rows.u, rows.om                   # body velocities; walls (zero unless moving) after them
            motion = self._body_velocities(v, t, u, om)
            zc = None                                 # body centres, when branch vectors are needed
            if not (self._disks_only and not moving):
                zc = np.empty(NB, np.complex128)
                zc.real[:nb] = q[0]
                zc.imag[:nb] = q[1]
                zc[nb:] = 0.0 if motion is None else motion[0]   # wall centres (static: any point)
            single = len(rows.blocks) == 1
            for blk in rows.blocks:
                rec = self._evaluate_block(blk, single, z, zext, u, om, zc, F, new_H, dt)
                if rec is not None:
                    out["blocks"].append(rec)
        # ---- walls of other kinds: their own geometry, one batch each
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
            out["generic"].append((w.name, c, f))
            self._max_rel_overlap = max(self._max_rel_overlap, float(np.max(
                g.overlap / np.minimum(c.radius_i, g.radius_j))))
        out["F"] = F
        self._pending = self._last_eval = out
        return F

    def _evaluate_block(self, blk, single, z, zext, u, om, zc, F, new_H, dt):
        """Forces of the candidate rows ``[a, b)`` of one block, scattered into ``F``; its record or None.

        ``blk = (a, b, lo_i, n_i, lo_j, n_j)``: the rows, and the windows of body indices
        ``[lo, lo + n)`` their two sides touch (``rows.BIl``/``rows.BJl`` hold the row's body
        relative to its block's window). Gathers and scatters then work on a window of the body
        arrays; with blocks of ``block_rows`` rows every temporary of the block stays in the
        processor's cache, which is what keeps the cost per contact flat as N grows.
        """
        a, b, lo_i, n_i, lo_j, n_j = blk
        rows = self._rows
        law = self.law
        ng = rows.n_gather
        whole = a == 0 and b == rows.I.shape[0]
        I = rows.I if whole else rows.I[a:b]
        zI = z[I]
        if b <= ng:
            zJ = zext.take(rows.Jz if whole else rows.Jz[a:b], mode="clip")
        else:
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
        dz = zJ - zI
        dist = np.abs(dz)                              # |z_j - z_i| (one pass; faster than re^2 + im^2 on views)
        loc = (dist < (rows.rsum if whole else rows.rsum[a:b])).nonzero()[0]
        m = loc.shape[0]
        if not m:
            return None
        touch = loc + a if a else loc
        dzt = dz[loc]
        d = dist[loc]
        if d.all():
            n = dzt * (1.0 / d)                          # (complex * real is cheaper than complex / real)
        else:                                         # coincident centres: pick a normal
            with np.errstate(invalid="ignore", divide="ignore"):
                n = dzt / d
            bad = np.flatnonzero(d == 0)
            fallback = np.ones(bad.shape[0], np.complex128)
            isflat = touch[bad] >= ng
            if isflat.any():
                E = rows.fE[touch[bad][isflat] - ng]
                fallback[isflat] = -1j * E / np.abs(E)
            n[bad] = fallback
        overlap = rows.rsum[touch] - d
        bI, bJ = rows.BIl[touch], rows.BJl[touch]     # bodies, relative to the block's windows
        li = rows.ri[touch] - 0.5 * overlap           # centre of i to the contact point
        ui, omi = (u, om) if single else (u[lo_i:lo_i + n_i], om[lo_i:lo_i + n_i])
        uj, omj = (u, om) if single else (u[lo_j:lo_j + n_j], om[lo_j:lo_j + n_j])
        if zc is None:
            lj = d - li                                   # l_i + l_j = d
            ai = aj = None
        else:
            pc = zI[loc] + li * n                         # contact point
            ai = pc - (zc if single else zc[lo_i:lo_i + n_i])[bI]
            aj = pc - (zc if single else zc[lo_j:lo_j + n_j])[bJ]
            lj = None
        vn, vt, oi, oj = _contact_velocities(ui, omi, uj, omj, bI, bJ, n, li, lj, ai, aj)
        if law.has_tangential:
            vt = vt()                                     # frictionless: v_t only if someone asks
        c = _RowBatch(rows, self.state.n_bodies, touch, n, d, overlap, bI, bJ, oi, oj, ai, aj, li, vn, vt,
                      lo_i, lo_j)
        f = law.evaluate(c, dt)
        for r in range(new_H.shape[0]):                   # row by row: 1-D scatters are faster than 2-D
            new_H[r][touch] = f.history[r]
        Fc = np.empty(m, np.complex128)                  # force on i: (-f_n + i f_t) n = -f_n n + f_t (i n)
        np.negative(f.normal, out=Fc.real)
        Fc.imag = f.tangential
        Fc *= n
        if ai is None and not law.has_tangential and f.torque is None:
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
        else:                                             # add into the windows
            Fi, Fj = F[:, lo_i:lo_i + n_i], F[:, lo_j:lo_j + n_j]
            Fi[0] += np.bincount(bI, Fx, n_i)
            Fi[1] += np.bincount(bI, Fy, n_i)
            Fj[0] -= np.bincount(bJ, Fx, n_j)
            Fj[1] -= np.bincount(bJ, Fy, n_j)
            if Ti is not None:
                Fi[2] += np.bincount(bI, Ti, n_i)
                Fj[2] += np.bincount(bJ, Tj, n_j)
        # largest overlap / smaller radius: a one-pass upper bound, the exact value only when it matters
        bound = float(overlap.max()) * rows.inv_rmin_max
        if self._watch_overlap or bound > self.max_overlap:
            if not rows.uniform_rmin:
                bound = float(np.max(overlap * rows.inv_rmin[touch]))
            self._max_rel_overlap = max(self._max_rel_overlap, bound)
        return {"touch": touch, "contacts": c, "forces": f,
                "geom": (bI, bJ, n, li, lj if ai is None else None, ai, aj, lo_i, n_i, lo_j, n_j)}

    def _reference_forces(self, q, v, t) -> np.ndarray:
        """Forces of the reference engine at ``(q, v, t)`` with the committed memory; the step is kept until commit."""
        run = self._reference_run
        step = run["engine"].evaluate(self, q, v, t, memory=run["memory"])
        run["pending"] = step
        if self._watch_overlap:
            for _, c, _ in step.sets:
                if len(c):
                    self._max_rel_overlap = max(self._max_rel_overlap,
                                                float(np.max(c.overlap / np.minimum(c.radius_i, c.radius_j))))
        return step.forces

    def _commit(self) -> None:
        run = self._reference_run
        if run is not None:                           # the reference step's memory becomes the state
            step = run.pop("pending", None)
            if step is not None:
                run["memory"], run["last"] = step.memory, step
                self.load_contact_memory(step.memory)  # (so contacts(), energies and checkpoints see it)
            return
        out = self._pending
        if out is None:
            return
        self._pending = None
        rows = self._rows
        rows.H = out["new_H"]
        self._hist_stale = True                 # _pair_hist / link.hist re-pointed on demand (_sync_history)
        for link in self._generic_links:
            if link.pending is not None:
                link.hist = link.pending
                link.pending = None

    def _sets(self, out) -> list[tuple[str, Contacts, ContactForces]]:
        """Split one evaluation's batches into per-kind sets (``"site"`` or a wall's name)."""
        rows = self._rows
        parts: dict[int, list] = {}
        for rec in out["blocks"]:
            c, f = rec["contacts"], rec["forces"]
            kind = rows.kind[rec["touch"]]
            for g in range(len(rows.groups)):
                sel = np.flatnonzero(kind == g)
                if sel.size:
                    parts.setdefault(g, []).append((c.subset(sel), ContactForces(
                        f.normal[sel], f.tangential[sel], None if f.torque is None else f.torque[sel],
                        f.history[:, sel])))
        sets = []
        for g in sorted(parts):
            link = rows.groups[g][0]
            cs, fs = zip(*parts[g])
            if len(cs) == 1:
                c, f = cs[0], fs[0]
            else:                                   # several blocks: one set, in row order
                c = Contacts(**{fl.name: np.concatenate([getattr(x, fl.name) for x in cs], axis=-1)
                                for fl in fields(Contacts)})
                f = ContactForces(np.concatenate([x.normal for x in fs]), np.concatenate([x.tangential for x in fs]),
                                  None if fs[0].torque is None else np.concatenate([x.torque for x in fs]),
                                  np.concatenate([x.history for x in fs], axis=1))
            sets.append(("site" if link is None else link.wall.name, c, f))
        return sets + out["generic"]

    def forces(self) -> np.ndarray:
        """Contact forces and torques on every body at the current state, ``(3, n_bodies)``.

        Rows are ``fx, fy`` [force] and the torque [force length] about each body's centre of mass,
        summed over its contacts with grains and walls (gravity not included), with the committed
        contact memory; nothing is advanced. They are computed by the engine the next run would use
        (:attr:`engine`), which is what :func:`granular.testing.check_engine` compares with the
        reference engine.

        Example
        -------
        >>> from granular import Simulation, Disk, LinearSpringDashpot
        >>> sim = Simulation(law=LinearSpringDashpot(stiffness=100.0, friction=0.0), gravity=(0.0, 0.0))
        >>> _ = sim.add_grains(Disk(1.0), [[0.0, 0.0], [0.99, 0.0]])
        >>> sim.forces()[0].round(6).tolist()          # k delta = 100 * 0.01, pushing them apart
        [-1.0, 1.0]
        """
        self._ensure_ready()
        st = self.state
        try:
            engine = self._choose_engine()
        except GranularError:                         # (engine="compiled" on a scene it cannot run)
            engine = "numpy"
        if engine == "reference":
            from .engine.reference import ReferenceEngine
            return ReferenceEngine().evaluate(self).forces
        if engine == "compiled":
            return self._compiled.forces(self)
        saved = (self._pending, [l.pending for l in self._links], self._last_eval)
        F = self._evaluate(st.q, st.v, st.t, self._site_z(st.q))[:, :st.n_bodies].copy()
        self._pending, self._last_eval = saved[0], saved[2]
        for l, p in zip(self._links, saved[1]):
            l.pending = p
        return F

    def contact_memory(self) -> dict:
        """The committed contact memory as a :data:`~granular.engine.ContactMemory`.

        ``{"site": (keys, history)}`` for grain-grain pairs (keys ``i * n_sites + j``) and one entry
        per wall, by name (keys ``site * n_elements + element``); ``history`` is ``(k, m)`` with
        ``k = law.history_size``. Pairs without memory may be absent or hold zeros.
        """
        self._ensure_ready()
        self._sync_history()
        keys = self._nl.keys.copy() if self._nl is not None else np.zeros(0, np.int64)   # (none yet: no memory)
        mem = {"site": (keys, np.array(self._pair_hist, copy=True).reshape(self.law.history_size, keys.shape[0]))}
        for link in self._links:
            mem[link.wall.name] = (link.keys.copy(), np.array(link.hist, copy=True))
        return mem

    def contacts(self) -> list[ContactSet]:
        """The touching contacts at the current state, with their forces (history not advanced)."""
        self._ensure_ready()
        st = self.state
        saved = (self._pending, [l.pending for l in self._links], self._last_eval)
        self._evaluate(st.q, st.v, st.t, self._site_z(st.q))
        out = self._pending
        self._pending, self._last_eval = saved[0], saved[2]
        for l, p in zip(self._links, saved[1]):
            l.pending = p
        return [ContactSet(k, c, f) for k, c, f in self._sets(out)]

    # ================================================================ running
    def _ensure_ready(self) -> None:
        if self.state.n_bodies == 0:
            raise GranularError("Simulation: there are no grains; add some with add_grains()")
        self._prepare()
        if not self._checked:
            self._check_initial()
            self._checked = True

    def _check_initial(self) -> None:
        """Refuse a start with grains overlapping beyond ``overlap_tolerance``.

        The touching contacts come from the reference engine (only the overlaps matter here), so
        that no engine has to build its lists for a check.
        """
        from .engine.reference import ReferenceEngine
        st = self.state
        worst, where = 0.0, None
        for kind, c, _ in ReferenceEngine().evaluate(self, memory={}).sets:
            if len(c) == 0:
                continue
            rel = c.overlap / np.minimum(c.radius_i, c.radius_j)
            k = int(np.argmax(rel))
            if rel[k] > worst:
                worst, where = float(rel[k]), (kind, int(c.i[k]), int(c.j[k]), float(c.overlap[k]))
        self._max_rel_overlap = 0.0
        if worst > self.overlap_tolerance:
            kind, i, j, ov = where
            other = f"site {j}" if kind == "site" else f"wall {kind!r}"
            raise GranularError(
                f"Simulation: site {i} (body {st.site_body[i]}) and {other} overlap by {ov:.3g} at the start, "
                f"{worst:.1%} of the smaller radius; the rule is overlap_tolerance={self.overlap_tolerance:.1%}. "
                "Place the grains further apart, or raise overlap_tolerance if you mean it")

    def step(self, n: int = 1) -> None:
        """Advance ``n`` time steps."""
        self.run(steps=n)

    def run(self, steps: int | None = None, until: float | None = None, progress: bool = False,
            checkpoint_every: int | None = None, checkpoint_path=None) -> None:
        """Advance by ``steps`` time steps, or until time ``until``.

        Parameters
        ----------
        steps : int, optional
        until : float, optional
            Stop at the first step end with ``t >= until`` (within rounding).
        progress : bool, default False
            Show a tqdm progress bar.
        checkpoint_every : int, optional
            Write a checkpoint to ``checkpoint_path`` after every step whose number
            (``state.step``, counted from the start of the simulation) is a multiple
            of this, before the observers of that step run. Each write is atomic and the
            checkpoint it replaces is kept as ``NAME.prev.npz`` until the new one is
            complete; the file records where this call would stop, so
            :func:`granular.checkpoint.continue_run` finishes an interrupted run
            bit-identically. Checkpointing does not change the trajectory.
        checkpoint_path : path, optional
            Required with ``checkpoint_every``.

        Raises
        ------
        SimulationDiverged
            If positions or velocities become NaN/inf; the message gives the step and a fix.

        Example
        -------
        >>> import tempfile, pathlib
        >>> from granular import Simulation, Disk, LinearSpringDashpot
        >>> sim = Simulation(law=LinearSpringDashpot(stiffness=1e4, damping=5.0), gravity=(0.0, -1.0))
        >>> _ = sim.add_grains(Disk(1.0), [[0.0, 0.0]])
        >>> path = pathlib.Path(tempfile.mkdtemp()) / "fall.npz"
        >>> sim.run(steps=25, checkpoint_every=10, checkpoint_path=path)
        >>> from granular.checkpoint import load_checkpoint
        >>> saved = load_checkpoint(path)
        >>> saved.state.step, saved.checkpoint_extra["run"]
        (20, {'end_step': 25, 'checkpoint_every': 10})
        """
        if (steps is None) == (until is None):
            raise GranularError("Simulation.run: give exactly one of steps= or until=")
        if self.state.n_bodies == 0:
            raise GranularError("Simulation: there are no grains; add some with add_grains()")
        dt = self.dt
        if steps is None:
            until = float(until)
            if not math.isfinite(until):
                raise GranularError(f"Simulation.run: until must be finite, got {until}")
            steps = max(0, int(math.ceil((until - self.state.t) / dt - 1e-9)))
        elif isinstance(steps, bool) or not isinstance(steps, (int, np.integer)) or steps < 0:
            raise GranularError(f"Simulation.run: steps must be an int >= 0, got {steps!r}")
        if checkpoint_every is not None:
            if isinstance(checkpoint_every, bool) or not isinstance(checkpoint_every, (int, np.integer)) \
                    or checkpoint_every < 1:
                raise GranularError(f"Simulation.run: checkpoint_every must be a positive int (steps), got "
                                    f"{checkpoint_every!r}")
            if checkpoint_path is None:
                raise GranularError("Simulation.run: checkpoint_every needs checkpoint_path= (where to write)")
            from .checkpoint import periodic_save
            checkpoint_every = int(checkpoint_every)
            end_step = self.state.step + int(steps)
        self._ensure_ready()
        self._check_dt(dt)
        tune_allocator()
        ledger = self.energy_ledger
        if ledger and not self.ledger.started:
            self._start_ledger()
        elif ledger and self._ledger_ke_end is not None:
            ke = self.kinetic_energy()        # the user changed velocities between runs: book it
            if ke != self._ledger_ke_end:
                self.ledger.added += ke - self._ledger_ke_end
                self.ledger._prev = None
        bar = None
        if progress:
            from tqdm.auto import tqdm
            bar = tqdm(total=int(steps), unit="step", desc="granular")
        st = self.state
        integ = self.integrator
        engine = self._choose_engine()
        trust = engine != "compiled" and hasattr(integ, "remember")   # skip change detection inside this run
        try:
            if engine == "compiled":
                self._compiled.run(self, int(steps), checkpoint_every=checkpoint_every,
                                   checkpoint_path=checkpoint_path,
                                   end_step=end_step if checkpoint_every is not None else None, bar=bar)
                return
            if engine == "reference":
                from .engine.reference import ReferenceEngine
                self._reference_run = {"engine": ReferenceEngine(), "memory": self.contact_memory()}
            every = self.check_every
            for k in range(int(steps)):
                if self._disks_only is None:          # (an observer may have changed the scene)
                    self._prepare()
                # overlaps are measured on the steps that are checked for divergence (and the last)
                self._watch_overlap = (st.step + 1) % every == 0 or k == steps - 1
                integ.step(self, dt)
                if trust:
                    integ._trusted = True
                self._commit()
                if ledger:
                    self.ledger.accumulate(dt, self._ledger_powers())
                st.step += 1
                if st.step % self.check_every == 0 or k == steps - 1:
                    self._check_finite()
                if checkpoint_every is not None and st.step % checkpoint_every == 0:
                    self._check_finite()          # never save a diverged state
                    st.update_sites()
                    periodic_save(self, checkpoint_path, end_step, checkpoint_every)
                due = [obs for obs, every in self.observers if st.step % every == 0] if self.observers else None
                if due:
                    st.update_sites()
                    for obs in due:
                        obs(self)
                if bar is not None:
                    bar.update(1)
        finally:
            self._reference_run = None
            self._watch_overlap = True
            self._ledger_ke_end = self.kinetic_energy() if ledger and self.ledger.started else None
            if trust:
                integ.remember(self)
            st.update_sites()
            if bar is not None:
                bar.close()

    def _choose_engine(self) -> str:
        """The engine this run uses (``"compiled"``, ``"numpy"`` or ``"reference"``), and why (kept for :meth:`engine_report`)."""
        want = self.engine
        if want == "numpy":
            self._engine_used, self._engine_why = "numpy", "engine='numpy' was asked for"
            return "numpy"
        if want == "reference":
            self._engine_used, self._engine_why = "reference", "engine='reference' was asked for (the textbook step)"
            return "reference"
        from .engine.compiled import CompiledEngine
        if self._compiled is None:
            self._compiled = CompiledEngine()
        why = self._compiled.unsupported(self)
        if not why:
            self._engine_used = "compiled"
            self._engine_why = ("engine='compiled' was asked for" if want == "compiled" else
                                "engine='auto': numba imports and every piece of the scene has a kernel")
            return "compiled"
        if want == "compiled":
            raise GranularError("Simulation: engine='compiled' cannot run this scene: " + "; ".join(why)
                                + ". Use engine='auto' (compiled where it can, numpy otherwise) or engine='numpy'")
        self._engine_used, self._engine_why = "numpy", "engine='auto' chose numpy: " + "; ".join(why)
        return "numpy"

    def _check_dt(self, dt: float) -> None:
        """Warn once per time step value if ``omega_0 dt`` exceeds the integrator's stability limit."""
        if getattr(self, "_dt_checked", None) == (dt, id(self.integrator)):
            return
        self._dt_checked = (dt, id(self.integrator))
        if getattr(self.integrator, "stability_limit", None) is None:
            return
        w = self.contact_frequency()
        if not math.isfinite(w) or w <= 0:
            return
        zeta = self.damping_ratio()
        zeta = zeta if math.isfinite(zeta) and zeta >= 0 else 0.0
        limit = stability_limit_at(self.integrator, zeta)     # measured at this damping (cached)
        name = self.integrator.name
        if limit <= 0:
            warnings.warn(f"Simulation: {name} is unstable at any time step for these contacts (damping ratio "
                          f"zeta={zeta:.3g}; its energy grows by about 1 + (omega0 dt)^2 = {1 + (w * dt) ** 2:.4g} "
                          "per step in a contact); use velocity-verlet or symplectic-euler unless you are studying "
                          "this failure", GranularWarning, stacklevel=3)
        elif w * dt > limit:
            warnings.warn(f"Simulation: dt={dt:.3g} gives omega0*dt={w * dt:.3g} for the stiffest contact "
                          f"(omega0={w:.4g}, two equal grains meeting, damping ratio zeta={zeta:.3g}), beyond "
                          f"{name}'s stability limit {limit:.4g} at that damping (undamped: "
                          f"{self.integrator.stability_limit:.4g}): the run is likely to blow up. Use dt <= "
                          f"{limit / w:.3g} (recommended {self.recommended_dt():.3g})",
                          GranularWarning, stacklevel=3)

    def _check_finite(self) -> None:
        st = self.state
        why = None
        if not (np.isfinite(st.q).all() and np.isfinite(st.v).all()):
            bad = int(np.flatnonzero(~(np.isfinite(st.q).all(0) & np.isfinite(st.v).all(0)))[0])
            why = f"body {bad} has a non-finite position or velocity"
        elif self._max_rel_overlap > self.max_overlap:
            why = (f"an overlap reached {self._max_rel_overlap:.0%} of the smaller radius "
                   f"(max_overlap={self.max_overlap:.0%})")
        elif self.energy_ledger and self.ledger.started:
            # runaway energy: more kinetic energy than ever entered the books (dissipation only takes out)
            ke = self.kinetic_energy()
            inflow = self.ledger.inflow()
            e0 = self.ledger.start_energy()
            if ke - e0 > self.runaway_factor * inflow + 1e-300:
                # a cohesive law's (negative) elastic energy can legitimately turn into kinetic energy: count it
                b = self.energy_balance()
                gain = b["kinetic"] + b["elastic"] - e0
                if gain > self.runaway_factor * inflow + 1e-300:
                    why = (f"the kinetic plus elastic energy grew by {gain:.4g}, more than {self.runaway_factor:g} "
                           f"times all the energy that entered the run ({inflow:.4g}: initial energy, work of "
                           "gravity and walls, added grains): the integrator is creating energy")
        self.peak_overlap = max(self.peak_overlap, self._max_rel_overlap)
        self._max_rel_overlap = 0.0
        if why is not None:
            w = self.contact_frequency()
            raise SimulationDiverged(
                f"Simulation diverged by step {st.step} (t={st.t:.6g}): {why}. dt={self.dt:.3g} while the "
                f"recommended dt is {self.recommended_dt():.3g} (contact time {math.pi / w:.3g}, "
                f"integrator {self.integrator.name}); reduce dt or use a stable integrator")

    # ================================================================ energy ledger
    def _elastic_parts(self, out) -> tuple[float, float]:
        """Normal and tangential elastic energy of one evaluation's contacts."""
        en = et = 0.0
        batches = [(rec["contacts"], rec["forces"]) for rec in out["blocks"]] + \
            [(c, f) for _, c, f in out["generic"]]
        for c, _ in batches:
            en += float(np.sum(self.law.normal_energy(c)))
            et += float(np.sum(self.law.tangential_energy(c)))
        return en, et

    def _ledger_powers(self) -> dict:
        """Powers of every ledger channel at the end of the step just taken (full-step velocities).

        The contact forces are those of the step's last force evaluation; the relative
        velocities at the contacts are recomputed from the bodies' velocities at the end of
        the step, so the trapezoidal rule in :meth:`EnergyLedger.accumulate` integrates
        :math:`\\mathbf F\\cdot\\mathbf v` at matching times.
        """
        st = self.state
        out = self._last_eval
        v = st.v
        nb = st.n_bodies
        pw = {"work_gravity": _dot(self._weight(), v[:2]),
              "work_walls": 0.0, "normal_dissipation": 0.0, "tangential_power": 0.0, "rolling_power": 0.0}
        run = self._reference_run
        if run is not None:                           # the reference step's contact sets
            if "last" in run:
                for kind, c, f in run["last"].sets:
                    if len(c):
                        self._add_set_powers(kind, c, f, st.t, pw)
            return pw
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
            bI, bJ, n, li, lj, ai, aj, lo_i, n_i, lo_j, n_j = rec["geom"]
            vn, vt, oi, oj = _contact_velocities(u[lo_i:lo_i + n_i], om[lo_i:lo_i + n_i], u[lo_j:lo_j + n_j],
                                                 om[lo_j:lo_j + n_j], bI, bJ, n, li, lj, ai, aj)
            vt = vt()
            pw["normal_dissipation"] += float(_dot(self.law.normal_dissipative_force(rec["contacts"], f.normal), vn))
            pw["tangential_power"] += float(_dot(f.tangential, vt))
            if f.torque is not None:
                pw["rolling_power"] += float(_dot(f.torque, oi - oj))
        for name, c, fg in out["generic"]:
            self._add_set_powers(name, c, fg, out["t"], pw)
        return pw

    def _add_set_powers(self, kind: str, c: Contacts, f: ContactForces, t: float, pw: dict) -> None:
        r"""Add one contact set's ledger powers to ``pw``, with the full-step velocities (any engine, any wall).

        The velocity of each side at the contact point is :math:`\mathbf v + \omega\times\mathbf a`
        (a wall's: ``wall.velocity_at`` the contact point); against a wall the force on the grains
        also does the wall's work :math:`\mathbf F\cdot\mathbf v_{wall}`.
        """
        st = self.state
        v = st.v
        b = c.body_i
        rvx = v[0][b] - v[2][b] * c.ayi
        rvy = v[1][b] + v[2][b] * c.axi
        if kind == "site":
            bj = c.body_j
            rvx = rvx - (v[0][bj] - v[2][bj] * c.ayj)
            rvy = rvy - (v[1][bj] + v[2][bj] * c.axj)
            om_j = v[2][bj]
        else:
            wall = self.wall(kind)
            px, py = st.q[0][b] + c.axi, st.q[1][b] + c.ayi
            wx, wy = wall.velocity_at(px, py, t)
            om_j = wall.omega(t)
            rvx = rvx - wx
            rvy = rvy - wy
            Fx = -f.normal * c.nx - f.tangential * c.ny
            Fy = -f.normal * c.ny + f.tangential * c.nx
            pw["work_walls"] += float(_dot(Fx, wx) + _dot(Fy, wy))
        vn = rvx * c.nx + rvy * c.ny
        vt = -rvx * c.ny + rvy * c.nx
        pw["normal_dissipation"] += float(_dot(self.law.normal_dissipative_force(c, f.normal), vn))
        pw["tangential_power"] += float(_dot(f.tangential, vt))
        if f.torque is not None:
            pw["rolling_power"] += float(_dot(f.torque, v[2][b] - om_j))

    def _start_ledger(self) -> None:
        """Open the energy ledger at the current state."""
        self._ensure_ready()
        st = self.state
        saved = (self._pending, [l.pending for l in self._links])
        self._evaluate(st.q, st.v, st.t, self._site_z(st.q))
        en, et = self._elastic_parts(self._last_eval)
        self.ledger.start(self.kinetic_energy(), en, et, self._ledger_powers())
        self._pending = saved[0]
        for l, p in zip(self._links, saved[1]):
            l.pending = p

    def energy_balance(self) -> dict[str, float]:
        r"""The energy ledger now: work in, energy dissipated, and how well the books balance.

        Returns a dict with ``kinetic``, ``elastic``, ``initial_energy``, ``work_gravity``,
        ``work_walls``, ``dissipated_normal``, ``dissipated_friction``, ``dissipated_rolling``,
        ``added``, ``removed``, the ``residual`` of
        :math:`K + E_{el} + D - W - E_{added} + E_{removed} - E(0)` and its ``relative_error``
        (the run's accuracy figure); see :mod:`granular.ledger`.

        Raises
        ------
        GranularError
            If the ledger is switched off (``energy_ledger=False``) or no step has run.
        """
        if not self.energy_ledger:
            raise GranularError("Simulation.energy_balance: this simulation was made with energy_ledger=False; "
                                "make it with energy_ledger=True to keep the books")
        if not self.ledger.started:
            raise GranularError("Simulation.energy_balance: no step has run yet; call run() first")
        st = self.state
        saved = (self._pending, [l.pending for l in self._links], self._last_eval)
        self._evaluate(st.q, st.v, st.t, self._site_z(st.q))
        en, et = self._elastic_parts(self._last_eval)
        self._pending, self._last_eval = saved[0], saved[2]
        for l, p in zip(self._links, saved[1]):
            l.pending = p
        return self.ledger.balance(self.kinetic_energy(), en, et)

    # ================================================================ energies
    def energies(self) -> dict[str, float]:
        r"""Energies at the current state.

        Returns a dict with ``translational`` :math:`\sum \tfrac12 m v^2`,
        ``rotational`` :math:`\sum \tfrac12 I\omega^2`, ``potential``
        :math:`-\sum m\,\mathbf g\cdot\mathbf X`, ``elastic`` (the laws' stored
        energy) and their sum ``total``; fixed bodies are left out.
        """
        st = self.state
        free = ~st.fixed
        m, inertia = st.mass[free], st.inertia[free]
        vx, vy, w = st.v[0][free], st.v[1][free], st.v[2][free]
        trans = 0.5 * float(np.sum(m * (vx * vx + vy * vy)))
        rot = 0.5 * float(np.sum(inertia * w * w))
        pot = -float(np.sum(m * (self.gravity[0] * st.q[0][free] + self.gravity[1] * st.q[1][free])))
        el = 0.0
        for cs in self.contacts():
            el += float(np.sum(self.law.elastic_energy(cs.contacts)))
        return {"translational": trans, "rotational": rot, "kinetic": trans + rot, "potential": pot,
                "elastic": el, "total": trans + rot + pot + el}

    def kinetic_energy(self) -> float:
        """Translational plus rotational kinetic energy of the free bodies."""
        st = self.state
        free = ~st.fixed
        return 0.5 * float(np.sum(st.mass[free] * (st.v[0][free] ** 2 + st.v[1][free] ** 2))
                           + np.sum(st.inertia[free] * st.v[2][free] ** 2))

    def momentum(self) -> np.ndarray:
        """Total linear momentum of the free bodies, shape (2,)."""
        st = self.state
        free = ~st.fixed
        return np.array([np.sum(st.mass[free] * st.v[0][free]), np.sum(st.mass[free] * st.v[1][free])])

    def angular_momentum(self, origin=(0.0, 0.0)) -> float:
        r"""Total angular momentum :math:`\sum m\,(\mathbf X-\mathbf o)\times\mathbf v + I\omega` about ``origin``."""
        st = self.state
        free = ~st.fixed
        x = st.q[0][free] - origin[0]
        y = st.q[1][free] - origin[1]
        m = st.mass[free]
        return float(np.sum(m * (x * st.v[1][free] - y * st.v[0][free]) + st.inertia[free] * st.v[2][free]))

    def __repr__(self) -> str:
        return (f"Simulation(bodies={self.state.n_bodies}, sites={self.state.n_sites}, law={self.law.name}, "
                f"integrator={self.integrator.name}, walls={[w.name for w in self.walls]}, t={self.state.t:.6g})")
