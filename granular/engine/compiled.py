r"""The compiled engine: Numba kernels, a contact loop built from the scene's laws, many time steps per call.

``Simulation(engine="compiled")`` (or ``"auto"``, the default, when every piece of the scene
has a kernel and Numba imports: ``pip install "granular[fast]"``) runs whole chunks of steps in
one compiled call (:func:`granular.engine.loop.run_steps`): the neighbour list (a cell grid
with a skin), the fused contact loop (geometry, law, contact memory and the scatter of forces
and torques in one pass per contact), velocity Verlet, the energy ledger and the divergence
checks. Python is touched only between chunks: when an observer or a checkpoint is due, when
a progress bar is updated, and at the end of ``run``. The physics is the reference engine's
(:mod:`granular.engine.reference`); :func:`granular.testing.check_engine` checks it to rounding.

What has a kernel
-----------------
* grains: every grain (:class:`~granular.Disk`, :class:`~granular.Dimer`,
  :class:`~granular.RigidChain`, :class:`~granular.Cluster`, populations A-D): the engine sees sites
  with body-frame offsets;
* laws: every law whose class gives its physics as a ``kernel`` of one contact
  (:func:`~granular.contact_laws.base.kernel_of`): :class:`~granular.GallasSokolowski`,
  :class:`~granular.LinearSpringDashpot`, :class:`~granular.HertzMindlin` and a user's
  :class:`~granular.contact_laws.ScalarLaw` alike (a subclass that overrides a NumPy method without a
  kernel of its own may have changed the physics, so it runs on the numpy engine), each optionally
  wrapped in :class:`~granular.RollingResistance`, and a :class:`~granular.MaterialTable` of such laws
  (nested tables too) with or without a default;
* walls: every wall made of fixed spheres and flat segments, which it says in its
  :meth:`~granular.walls.Wall.primitives` (:func:`~granular.walls.primitives_of`: the built-in flat, sphere and
  rough walls, and a user's polygon, hopper or drum alike), on every motion that gives its
  :meth:`~granular.walls.Motion.kernel_row` (a rate about a pivot and a velocity in a time window:
  the built-in static, rotating and translating motions; :func:`~granular.walls.kernel_row_of`), and
  removed walls;
* integrators: every integrator whose :meth:`~granular.integrators.Integrator.kernel_scheme` names one of
  the kernels' schemes (:data:`~granular.integrators.KERNEL_SCHEMES`: velocity Verlet, symplectic and
  explicit Euler, Gear's predictor-corrector with its predictor and corrector coefficients;
  :func:`~granular.integrators.kernel_scheme_of`): the built-in ones;
* boundaries: :class:`~granular.boundaries.Periodic` (serial and threaded) and
  :class:`~granular.boundaries.LeesEdwards` (sliding images: the serial kernels; a run asking for more
  threads runs one and ``engine_report()["threads_note"]`` says why). The box's numbers are read from
  ``sim.boundary`` at every run, event and advance: a box replaced between runs (a pressure control's
  ``box.continued(t, y=...)``) rebuilds the neighbour list under the new box, nothing more.

Anything else (a law without a kernel, a wall, motion or integrator that does not say what it is in the
kernels' terms, a subclass that changes its parent's geometry, motion or step without saying it anew,
:class:`~granular.RollingResistance` around a :class:`~granular.MaterialTable`, a material pair
that touches but has no law in the table) runs on the numpy engine under ``engine="auto"``;
``engine="compiled"`` refuses it and names the piece, the rule and the fix.
:meth:`granular.Simulation.engine_report` says which engine ran and why.

No law, wall, motion or integrator is named here: each is asked through its contract. A law becomes a
*slot* of a small table (``lc`` the kind of kernel, ``lp`` the parameters, ``roll`` the rolling couple, see
:mod:`granular.engine.loop`): :func:`law_slot` turns one law (its rolling resistance unwrapped) into a slot,
and :func:`law_table` a whole scene's law into the kernels (kinds), the slots, the table of slots by
material pair and the per-site and per-wall material indices; :func:`granular.engine.loop_builder.contact_loop`
builds the loop for those kernels (:attr:`CompiledEngine.loop`).

It implements the :class:`~granular.engine.base.Engine` contract: :meth:`CompiledEngine.advance` is
one compiled call of many steps (the driver, :meth:`granular.Simulation.run`, calls it up to its
next event and books its :class:`~granular.engine.base.AdvanceReport`). After every call the engine
hands its state back: the contact memory as a function that builds a
:data:`~granular.engine.ContactMemory` (committed to ``sim.committed`` by the driver, built only when
someone reads it) and the integrator's history, through the methods its scheme names
(:data:`~granular.integrators.KERNEL_SCHEMES`): velocity Verlet's cached acceleration
(``cached_acceleration`` / ``adopt_acceleration``) and Gear's scaled derivatives (``cached_history`` /
``adopt_history``; the Euler methods keep none). So contacts,
energies, checkpoints and the numpy engine all see what the kernels computed, and a checkpoint
resumes bit-identically in the same engine and to rounding in the other.

The engine runs its kernels on the bodies in its own, spatially sorted order
(:mod:`granular.engine.order`; ``Simulation(sort=True)``, the default, and ``resort_every``): it gathers
the state into that order when it takes it (``self.order``) and scatters it back after every chunk, so
everything Python sees, the contact-memory keys included, stays in the user's order. The order in use
is ``sim.engine_order``, saved by :meth:`~granular.Simulation.state_dict` for bit-identical restarts.

Example
-------
>>> from granular import Simulation, Disk, FlatWall, LinearSpringDashpot
>>> from granular.engine import numba_available
>>> sim = Simulation(law=LinearSpringDashpot(stiffness=1e4, damping=20.0), walls=[FlatWall((-5, 0), (5, 0))],
...                  engine="auto")
>>> _ = sim.add_grains(Disk(1.0), [[0.0, 0.6], [0.3, 2.0]])
>>> sim.run(steps=2000)
>>> sim.engine_report()["engine"] == ("compiled" if numba_available()[0] else "numpy")
True
"""

from __future__ import annotations

import functools
import time
import warnings

import numpy as np

from ..errors import GranularError, GranularWarning
from ..neighbors import remap_history
from .base import AdvanceReport, Engine, numba_available
from .contention import ContentionGuard
from .order import BodyOrder, cell_order

__all__ = ["CompiledEngine", "law_slot", "law_table"]

_CHANNELS = ("work_gravity", "work_walls", "normal_dissipation", "tangential_power", "rolling_power")

def _state_fingerprint(q, v) -> tuple:
    """A fingerprint of the body coordinates and velocities: their shapes, dtypes and checksums of their bytes.

    The compiled engine keeps it at the end of a chunk instead of copies of ``q`` and ``v`` (48 bytes
    per body at 3 x 8 bytes each): if the next run finds the same fingerprint, nobody changed the
    state in between and the engine's lists and memory are still those of ``sim`` (its ``_current``
    check). Bytes are compared, so ``-0.0`` and ``0.0`` differ (the engine then merely rebuilds its
    list, which does not change the results). The checksums are two lanes of
    :func:`granular.engine.kernels.checksum` per array (a change of any one word always shows; 128
    bits against a change of several), one vectorised pass: about 0.04 ms for 64 000 bodies, where
    SHA-1 took 1.4 ms, twice per run. Arrays whose items are not 8 bytes wide are hashed with SHA-1.

    >>> import numpy as np
    >>> q, v = np.zeros((3, 2)), np.ones((3, 2))
    >>> _state_fingerprint(q, v) == _state_fingerprint(q.copy(), v.copy())
    True
    >>> q[2, 1] = 1e-300
    >>> _state_fingerprint(q, v) == _state_fingerprint(np.zeros((3, 2)), v)
    False
    """
    from .kernels import checksum
    q, v = np.ascontiguousarray(q), np.ascontiguousarray(v)
    sums = []
    for a in (q, v):
        if a.dtype.itemsize == 8:
            w = a.reshape(-1).view(np.uint64)
            sums += [int(checksum(w, 0)), int(checksum(w, 0x5851F42D4C957F2D))]
        else:
            import hashlib
            sums.append(hashlib.sha1(a.data).digest())
    return q.shape, v.shape, q.dtype.str, v.dtype.str, tuple(sums)


def law_slot(law):
    r"""One law as a slot of the kernels' law table: ``(law, params, roll)``, or ``None`` if it has no kernel.

    ``law`` is the law that computes the forces (a :class:`~granular.RollingResistance` unwrapped),
    ``params`` its :meth:`~granular.contact_laws.ContactLaw.checked_parameters` and ``roll``
    ``[rolling, mu_r, eta]``: the outermost wrapper gives the rolling couple :math:`\tau =
    -\mathrm{sign}(\Delta\omega)\min(\eta|\Delta\omega|, \mu_r R^*|f_n|)` (what :meth:`ContactLaw.evaluate
    <granular.contact_laws.ContactLaw.evaluate>` computes for it: the inner wrappers' torques are never
    asked for). A law has a kernel when :func:`~granular.contact_laws.base.kernel_of` gives one: its
    class's ``kernel`` is its physics.

    Example
    -------
    >>> from granular import LinearSpringDashpot, RollingResistance
    >>> law, params, roll = law_slot(RollingResistance(LinearSpringDashpot(stiffness=1e4), coefficient=0.1))
    >>> type(law).__name__, params[0], roll          # k_n first; [rolling, mu_r, eta]
    ('LinearSpringDashpot', 10000.0, (1.0, 0.1, 0.001))
    """
    from ..contact_laws import RollingResistance
    from ..contact_laws.base import kernel_of
    roll = (0.0, 0.0, 0.0)
    if type(law) is RollingResistance:
        roll = (1.0, float(law.coefficient), float(law.viscosity))
        while type(law) is RollingResistance:
            law = law.law
    if kernel_of(law) is None:
        return None
    return law, law.checked_parameters(), roll


def _resolve(law, a: int, b: int):
    """The law a :class:`~granular.MaterialTable` (or a table in it) gives materials ``a, b``; other laws as they are."""
    from ..contact_laws import MaterialTable
    while type(law) is MaterialTable:
        law = law.law_for(a, b)               # (raises GranularError for a pair without a law)
    return law


def _describe(law) -> str:
    from ..contact_laws import RollingResistance
    name = type(law).__name__
    return f"{name}({_describe(law.law)})" if type(law) is RollingResistance else name


def law_table(law, site_material, wall_material):
    r"""The kernels' law table of a scene: ``(kinds, lc, lp, roll, smat, wmat, tab)``, or a string saying why there is none.

    Parameters
    ----------
    law : ContactLaw
        The simulation's law: a law with a kernel (optionally in :class:`~granular.RollingResistance`)
        or a :class:`~granular.MaterialTable` of such laws.
    site_material : (n_sites,) int
        Material label of each site.
    wall_material : (n_walls,) int
        Material label of each wall slot of the engine (see :meth:`CompiledEngine._wall_arrays`).

    Returns
    -------
    kinds : list of :class:`~granular.engine.loop_builder.Kind`
        The kernels of the scene (:func:`~granular.engine.loop_builder.law_kinds`).
    lc : (n_slots,) int64
        The kind of each slot (an index into ``kinds``).
    lp : (n_slots, n_parameters) float64
        Parameters of each slot (its law's, zero-padded to the widest law).
    roll : (n_slots, 3) float64 or None
        ``[rolling, mu_r, eta]`` of each slot (:func:`law_slot`); None when no slot has rolling resistance.
    smat : (n_sites,) int64
        Dense material index of each site (into the sorted labels of sites and walls).
    wmat : (n_walls,) int64
        Dense material index of each wall.
    tab : (n_materials, n_materials) int64 or None
        Slot of each pair of material indices (symmetric; -1 for wall-wall pairs, which never
        touch); None for a single law (every contact uses slot 0).

    Example
    -------
    >>> import numpy as np
    >>> from granular import GallasSokolowski, LinearSpringDashpot, MaterialTable
    >>> table = MaterialTable({(0, 0): LinearSpringDashpot(), (0, 7): GallasSokolowski()}, default=LinearSpringDashpot())
    >>> kinds, lc, lp, roll, smat, wmat, tab = law_table(table, np.array([7, 0, 0]), np.array([3]))
    >>> [k.name for k in kinds], lc.tolist(), lp.shape, roll     # two kinds, three slots
    (['LinearSpringDashpot', 'GallasSokolowski'], [0, 0, 1], (3, 7), None)
    >>> smat.tolist(), wmat.tolist()      # labels 0, 3, 7 -> indices 0, 1, 2
    ([2, 0, 0], [1])
    >>> tab.tolist()                  # (0,0): slot 0; the default (first met at (0,3)): slot 1; (0,7): slot 2
    [[0, 1, 2], [1, -1, 1], [2, 1, 1]]
    """
    from ..contact_laws import MaterialTable
    from .loop_builder import law_kinds
    site_material = np.asarray(site_material, np.int64)
    wall_material = np.asarray(wall_material, np.int64)
    if type(law) is not MaterialTable:
        slot = law_slot(law)
        if slot is None:
            return f"law {_describe(law)} has no compiled kernel"
        slots = [slot]
        smat, wmat, tab = np.zeros(site_material.shape[0], np.int64), np.zeros(wall_material.shape[0], np.int64), None
    else:
        labels = np.unique(np.concatenate([site_material, wall_material]))
        smat = np.searchsorted(labels, site_material).astype(np.int64)
        wmat = np.searchsorted(labels, wall_material).astype(np.int64)
        on_sites = np.zeros(labels.shape[0], bool)
        on_sites[smat] = True
        n = labels.shape[0]
        tab = np.full((n, n), -1, np.int64)
        index, slots = {}, []
        for a in range(n):
            for b in range(a, n):
                if not (on_sites[a] or on_sites[b]):
                    continue                                  # two walls never touch
                la, lb = int(labels[a]), int(labels[b])
                try:
                    sub = _resolve(law, la, lb)
                except GranularError:
                    return (f"law MaterialTable has no law for the material pair {(la, lb)} (no default), which "
                            "the scene can touch")
                if id(sub) not in index:
                    slot = law_slot(sub)
                    if slot is None:
                        return (f"law {_describe(sub)} (in the MaterialTable, materials {(la, lb)}) has no compiled "
                                "kernel")
                    index[id(sub)] = len(slots)
                    slots.append(slot)
                tab[a, b] = tab[b, a] = index[id(sub)]
    kinds = law_kinds([s[0] for s in slots])
    keys = [k.key for k in kinds]
    lc = np.array([keys.index(law_kinds([s[0]])[0].key) for s in slots], np.int64)
    width = max(len(s[1]) for s in slots)
    lp = np.zeros((len(slots), width))
    for i, s in enumerate(slots):
        lp[i, :len(s[1])] = s[1]
    roll = np.array([s[2] for s in slots], dtype=float)
    return kinds, lc, lp, (roll if bool(np.any(roll[:, 0] != 0.0)) else None), smat, wmat, tab


def kernel_problems(law) -> list[str]:
    """Why the kernels of ``law`` cannot run compiled (empty: they can): each kernel of the law (through
    :class:`~granular.RollingResistance` and :class:`~granular.MaterialTable`) is compiled once
    (:func:`~granular.engine.loop_builder.compile_kernel`); an error is its
    :class:`~granular.errors.KernelCompileError`'s message."""
    from ..contact_laws import MaterialTable, RollingResistance
    from .loop_builder import compile_kernel, law_kinds
    subs = []

    def walk(x):
        if type(x) is MaterialTable:
            for y in list(x.laws.values()) + ([x.default] if x.default is not None else []):
                walk(y)
        elif type(x) is RollingResistance:
            walk(x.law)
        elif law_slot(x) is not None:
            subs.append(x)
    walk(law)
    why = []
    for kind in law_kinds(subs):
        try:
            compile_kernel(kind)
        except GranularError as err:
            why.append(str(err))
    return why


def _scheme_code(method: str) -> int:
    """The kernels' code (``INTEG_*`` of :mod:`granular.engine.kernels`) of one of :data:`~granular.integrators.KERNEL_SCHEMES`."""
    from . import kernels as K
    return {"velocity-verlet": K.INTEG_VELOCITY_VERLET, "symplectic-euler": K.INTEG_SYMPLECTIC_EULER,
            "explicit-euler": K.INTEG_EXPLICIT_EULER, "gear": K.INTEG_GEAR}[method]


def _asked(answer, what: str):
    """An answer of :func:`~granular.walls.primitives_of`, :func:`~granular.walls.kernel_row_of` or
    :func:`~granular.integrators.kernel_scheme_of`; a str (the piece cannot run compiled) raises, naming ``what``."""
    if isinstance(answer, str):
        raise GranularError(f"the compiled engine cannot run {what}: {answer}; run engine='numpy'")
    return answer


def wall_problems(walls) -> list[str]:
    """Why the active ``walls`` cannot run compiled (empty: they can): each wall's primitives and its motion's row.

    Example
    -------
    >>> from granular.walls import FlatWall, Motion
    >>> class Sway(Motion):                       # a motion of its own, with no kernel row
    ...     def angle(self, t):
    ...         return 0.0
    >>> print(wall_problems([FlatWall((0, 0), (1, 0), name="floor"), FlatWall((0, 0), (0, 1), motion=Sway(),
    ...                                                                                  name="side")])[0])
    wall 'side' has a motion of type Sway with no compiled kernel: Sway writes no kernel_row() (a rate about a pivot and a velocity in a time window); the compiled engine moves walls by such rows (docs/concepts/walls.md, 'Running a wall compiled'), or run engine='numpy'
    """
    from ..walls import kernel_row_of, primitives_of
    why = []
    for w in walls:
        if not w.active:
            continue
        prims = primitives_of(w)
        if isinstance(prims, str):
            why.append(f"wall {w.name!r} ({type(w).__name__}) has no compiled kernel: {prims}; the compiled engine runs "
                       "walls made of fixed spheres and flat segments (docs/concepts/walls.md, 'Running a wall "
                       "compiled'), or run engine='numpy'")
            continue
        row = kernel_row_of(w.motion)
        if isinstance(row, str):
            why.append(f"wall {w.name!r} has a motion of type {type(w.motion).__name__} with no compiled kernel: {row}; "
                       "the compiled engine moves walls by such rows (docs/concepts/walls.md, 'Running a wall "
                       "compiled'), or run engine='numpy'")
    return why


def _boundary(sim):
    """The scene's periodic boundary (:class:`granular.boundaries.Periodic`), or None."""
    return getattr(sim, "boundary", None)


def _box_key(boundary) -> tuple | None:
    """The numbers of a boundary the kernels read (its class, spans, shear rate and phase), or None: what
    :meth:`CompiledEngine._sync_boundary` compares to see that ``sim.boundary`` was replaced or changed."""
    if boundary is None:
        return None
    return (type(boundary).__name__, tuple(boundary.spans), float(getattr(boundary, "shear_rate", 0.0)),
            float(getattr(boundary, "phase", 0.0)))


def _sort_positions(sim) -> np.ndarray:
    """The body centres ``(n_bodies, 2)`` the space order sorts: wrapped into the periodic box if there is one
    (a centre the user placed outside it sorts beside its neighbours in the box)."""
    st = sim.state
    boundary = _boundary(sim)
    if boundary is None:
        return st.q[:2].T
    x, y = boundary.wrap(st.q[0], st.q[1], st.t)
    return np.column_stack([x, y])


class _numba_threads:
    """``with _numba_threads(n):`` Numba's thread count is ``n`` inside, the previous count after (1: nothing set).

    Every call of a multi-threaded kernel from Python goes inside one: setting the count starts Numba's thread
    pool, and the pool's start is what gives the threading layer's functions (``numba_parallel_for``,
    ``get_num_threads``, ...) their addresses. A parallel kernel that is *loaded* from Numba's disk cache in a
    process whose pool has not started jumps to address 0 (a segmentation fault; compiling it starts the pool,
    so only a cache hit shows it: seen in CI, where ``threads=1`` had run first and another process had cached
    :func:`granular.engine.parallel.seam_tables`)."""

    def __init__(self, n: int):
        self.n = int(n)
        self.prev = None

    def __enter__(self):
        if self.n > 1:
            import numba

            from .parallel import configure_openmp
            configure_openmp()                   # (before the pool starts: libgomp reads it once)
            self.prev = numba.get_num_threads()
            numba.set_num_threads(self.n)
        return self

    def __exit__(self, *exc):
        if self.prev is not None:
            import numba
            numba.set_num_threads(self.prev)
        return False


class CompiledEngine(Engine):
    """The Numba engine of one :class:`~granular.Simulation` (made by it on the first compiled run)."""

    name = "compiled"

    def __init__(self):
        self._seen = None            # (scene version, step, t, fingerprint of q and v) left by the last chunk
        self._scene = None           # scene version the static arrays were made for
        self.x = np.zeros((0, 2))    # site centres (n_sites, 2), the kernels' work array
        #: the candidate list ``[start, J, H]`` of :func:`~granular.engine.kernels.build_lists` (None before the first)
        self.lists = None
        #: the threaded kernels' :func:`~granular.engine.parallel.seam_tables` of ``lists`` (None: not made yet),
        #: kept from run to run while the list stays (dropped when a serial run or an import rebuilds it)
        self.seams = None
        #: seconds this engine spent compiling kernels (or loading them from the cache), with the steps of the calls that did
        self.compile_seconds = 0.0
        #: neighbour-list builds so far
        self.builds = 0
        #: the module name of the compiled loop of the scene's laws (:attr:`loop`; None before the first run)
        self.loop_name = None
        #: the working order of the bodies and sites (:class:`~granular.engine.order.BodyOrder`; see _adopt_order)
        self.order = None
        #: times the engine (re)sorted the bodies and the order changed
        self.sorts = 0
        #: threads the last run (or force evaluation) used: 1 = the serial kernels (see :meth:`threads_for`)
        self.threads_ran = 1
        #: threads the run asked for (:meth:`threads_for`); the guard may run fewer while cores are shared
        self.threads_wanted = 1
        #: falls back to one thread while the threads share their cores (:mod:`granular.engine.contention`)
        self.guard = ContentionGuard()
        self._warned_contention = False
        self._imported = -1          # the generation of sim.committed's memory the list was built with
        #: the scene's periodic boundary (None: none) and its kernels' box (:func:`~granular.engine.kernels.box_array`)
        self.boundary = None
        self.box = None
        #: a Lees-Edwards box's shear (:func:`~granular.engine.kernels.shear_array`), else None
        self.shear = None
        self._box_key = None         # the numbers of the boundary the arrays above were made from (_box_key)
        #: why a run asking for threads runs on fewer (a Lees-Edwards box: one), or ""
        self.threads_note = ""

    @property
    def loop(self):
        """The compiled loop of the scene's laws: a module made by :func:`~granular.engine.loop_builder.contact_loop`
        (its ``forces``, ``run_steps``, ``threaded_forces``, ``threaded_run_steps``, ``contact_rows``)."""
        import sys
        return sys.modules[self.loop_name]

    # ------------------------------------------------------------------ what it can run
    def unsupported(self, sim) -> list[str]:
        """Why this engine cannot run ``sim`` (empty list: it can): each message names the piece, the rule and the fix."""
        why = []
        ok, version = numba_available()
        if not ok:
            why.append(version)
        table = law_table(sim.law, sim.state.site_material, [w.material for w in sim.walls if w.active])
        if isinstance(table, str):
            why.append(table + " (a law runs compiled when its class gives its physics as one kernel: the built-in "
                       "laws, each optionally in RollingResistance, and MaterialTables of them); to run a law of your "
                       "own compiled, write it as a granular.contact_laws.ScalarLaw: one function of one contact that "
                       "Numba compiles into the loop (docs/how-to/write-a-contact-law.md, 'Make it run compiled')")
        elif ok:
            why += kernel_problems(sim.law)
        from ..integrators import kernel_scheme_of
        scheme = kernel_scheme_of(sim.integrator)
        if isinstance(scheme, str):
            why.append(f"integrator {sim.integrator.name} ({type(sim.integrator).__name__}) has no compiled kernel: "
                       f"{scheme}; the kernels step velocity Verlet, symplectic and explicit Euler and Gear's "
                       "predictor-corrector, and an integrator that steps as one of them says so in kernel_scheme() "
                       "(docs/how-to/write-an-integrator.md, 'Run it compiled'), or run engine='numpy'")
        boundary = _boundary(sim)
        if boundary is not None:
            from ..boundaries import LeesEdwards, Periodic
            if type(boundary) not in (Periodic, LeesEdwards):
                why.append(f"boundary {type(boundary).__name__} has no compiled kernel (the kernels run "
                           "granular.boundaries.Periodic and LeesEdwards)")
        why += wall_problems(sim.walls)
        return why

    # ------------------------------------------------------------------ the static arrays
    def _prepare(self, sim) -> None:
        """The static arrays of ``sim``'s scene: the sites in the engine's order and the walls (:meth:`_wall_arrays`)."""
        sim.committed.release(self)             # (a memory this engine holds is built before its arrays change)
        st = sim.state
        t = st.t
        order = self._adopt_order(sim)          # the site arrays in the engine's order (granular.engine.order)
        self.sb = np.ascontiguousarray(order.site_body, dtype=np.int64)
        self.rigid = not bool(st.all_offsets_zero)
        # the body-frame offsets (n_sites, 2); none when every site is at its body's centre (disks: the
        # kernels read ``off`` only when ``rigid``)
        self.off = (np.ascontiguousarray(order.sites(st.site_offset).T, dtype=np.float64) if self.rigid
                    else np.zeros((0, 2)))
        self.rad = np.ascontiguousarray(order.sites(st.site_radius), dtype=np.float64)
        self._wall_arrays(sim)
        self._place(t)
        self.x = np.zeros((st.n_sites, 2))
        self._scene = sim.scene_version

    def _wall_arrays(self, sim) -> None:
        """The kernels' walls, from what each active wall is made of (:func:`~granular.walls.primitives_of`) and how it
        moves (:func:`~granular.walls.kernel_row_of`).

        Each wall is a *slot* ``a`` (``self.walls[a]``): its motion row ``M[a]``, its reach and, at every placement,
        its kinematics ``WK[a]``; the walls made of spheres alone take the first slots, then the others, each in
        ``sim.walls`` order. Its spheres join the sphere table (wall-frame centres ``C0``, radii ``er``, slot
        ``e_wall``), its segments the segment table (starts ``fS``, directions ``fD``, slot ``f_wall``): all the
        walls' spheres first, then all their segments, as the candidate list numbers its partners.
        ``part_wall`` and ``part_elem`` give each sphere, then each segment, its slot and its element in its wall
        (spheres first, then segments: the :class:`~granular.walls.WallPrimitives` numbering, the keys of the
        contact memory).
        """
        from ..walls import kernel_row_of, primitives_of
        parts = [(w, _asked(primitives_of(w), f"wall {w.name!r}")) for w in sim.walls if w.active]
        parts = [x for x in parts if x[1].n_segments == 0] + [x for x in parts if x[1].n_segments > 0]
        self.walls = [w for w, _ in parts]
        n = len(parts)
        self.M = np.zeros((n, 7))
        self.reach = np.zeros(n)
        for a, (w, _) in enumerate(parts):
            self.M[a] = _asked(kernel_row_of(w.motion), f"the motion of wall {w.name!r}")
            self.reach[a] = w.reach()
        self.moving = any(not w.motion.is_static for w in self.walls)
        self.WK = np.zeros((n, 5))
        self.t_build = np.zeros(1)

        def stack(arrays, shape, dtype=np.float64):
            return np.ascontiguousarray(np.concatenate(arrays), dtype=dtype) if arrays else np.zeros(shape, dtype)
        self.C0 = stack([p.centers for _, p in parts], (0, 2))             # wall frame, (n_spheres, 2)
        self.er = stack([p.radii for _, p in parts], 0)
        self.e_wall = stack([np.full(p.n_spheres, a) for a, (_, p) in enumerate(parts)], 0, np.int64)
        self.E = self.C0.copy()                 # world positions at the last placement
        self.fS = stack([p.starts for _, p in parts], (0, 2))              # wall frame, (n_segments, 2)
        self.fD = stack([p.directions for _, p in parts], (0, 2))
        self.f_wall = stack([np.full(p.n_segments, a) for a, (_, p) in enumerate(parts)], 0, np.int64)
        self.fA, self.fE = self.fS.copy(), self.fD.copy()
        self.part_wall = np.concatenate([self.e_wall, self.f_wall])
        self.part_elem = stack([np.arange(p.n_spheres) for _, p in parts]
                               + [p.n_spheres + np.arange(p.n_segments) for _, p in parts], 0, np.int64)

    def _adopt_order(self, sim) -> BodyOrder:
        """The working order: ``sim.engine_order`` if it fits the bodies, else a new cell sort (``sim.sort``
        on; it becomes ``sim.engine_order``), else (``sort=False``) the user's own order."""
        st = sim.state
        want = sim.engine_order if sim.sort else None
        if want is not None and want.shape[0] != st.n_bodies:
            want = None
        if want is None and sim.sort:
            want = sim.engine_order = cell_order(_sort_positions(sim), self.sort_cell(sim), sim.sort_curve)
            self.sorts += 1
        if want is None:
            want = np.arange(st.n_bodies)
        if self.order is None or not np.array_equal(self.order.body, want) or not self.order.fits(
                st.n_bodies, st.site_body):
            self.order = BodyOrder(want, st.site_body)
        return self.order

    def sort_cell(self, sim) -> float:
        """The cell of the sort: the neighbour list's (twice the largest site radius plus the skin)."""
        r = sim.state.site_radius
        return 2.0 * float(r.max() if r.shape[0] else 1.0) + float(sim.skin)

    def resort(self, sim) -> bool:
        """Hand the state back to ``sim`` and sort its bodies again now, at their current places.

        What the run does every ``sim.resort_every`` steps, on demand (``benchmarks/body_order.py``
        times one re-sort with it). Returns whether the order changed (then the engine's arrays and
        neighbour list are rebuilt in the new order, the contact memory carried over by key).
        """
        before = sim.engine_order
        self._resort(sim)
        return before is None or not np.array_equal(before, sim.engine_order)

    def _resort(self, sim) -> None:
        """Sort the bodies again at the current (exported) state; if the order changed, take the state in it."""
        new = cell_order(_sort_positions(sim), self.sort_cell(sim), sim.sort_curve)
        if np.array_equal(new, sim.engine_order):
            return
        sim.engine_order = new
        self.sorts += 1
        self._prepare(sim)
        self._body_arrays(sim)
        self._import(sim)                   # (lists rebuilt; memory and history by user index)
        self._seen = self._fingerprint(sim)

    def _place(self, t: float) -> None:
        """The walls' elements and kinematics at time ``t`` (:func:`~granular.engine.kernels.place_walls`)."""
        from . import kernels as K
        K.place_walls(float(t), self.M, self.C0, self.e_wall, self.E, self.fS, self.fD, self.f_wall, self.fA,
                      self.fE, self.WK)

    def _body_arrays(self, sim) -> None:
        """Per-run body constants (gravity, masses and fixed bodies may change between runs)."""
        st, o = sim.state, self.order
        mass, inertia, fixed = o.bodies(st.mass).astype(np.float64), o.bodies(st.inertia), o.bodies(st.fixed)
        free = (~fixed).astype(float)
        self.inv = np.ascontiguousarray(np.column_stack([free / mass, free / mass, free / inertia]))
        self.grav = np.ascontiguousarray(np.column_stack([free * sim.gravity[0], free * sim.gravity[1]]))
        if sim.energy_ledger:     # the weights and the kinetic-energy factors serve the ledger only
            self.weight = np.ascontiguousarray(self.grav * mass[:, None])
            self.kin = np.ascontiguousarray(np.column_stack([free * mass, free * inertia]))
        else:                     # (the kernels read them only with the ledger on)
            self.weight, self.kin = np.zeros((0, 2)), np.zeros((0, 2))
        self.mass = np.ascontiguousarray(mass, dtype=np.float64)
        self.fixed = np.ascontiguousarray(fixed, dtype=np.bool_)
        self.any_fixed = bool(fixed.any())
        kinds, self.lc, self.lp, self.roll, self.smat, self.wmat, self.tab = law_table(
            sim.law, o.sites(st.site_material), [w.material for w in self.walls])
        if self.tab is None:               # one law: the kernels never read the site materials
            self.smat = np.zeros(0, np.int64)
        from .loop_builder import contact_loop
        loop, seconds = contact_loop(kinds, self.lp.shape[1])          # (roll None: the couple is compiled out)
        self.loop_name = loop.__name__          # (a name, not the module: the engine copies and pickles)
        self.compile_seconds += seconds
        from ..integrators import kernel_scheme_of
        self.scheme = _asked(kernel_scheme_of(sim.integrator), f"integrator {sim.integrator.name}")
        self.method = _scheme_code(self.scheme.method)
        self._sync_boundary(sim)

    def _sync_boundary(self, sim) -> bool:
        """Read the boundary's numbers from ``sim.boundary`` into the kernels' box and shear; returns whether they changed.

        Cheap (a few floats compared): it runs at every :meth:`prepare`, :meth:`resume` and :meth:`advance`, since a
        protocol may replace the box between runs or at an event (a pressure control sets ``sim.boundary =
        box.continued(t, y=...)``). A changed box also changes the engine's fingerprint (:meth:`_current`), so the
        neighbour list is built again under the new box (the memory carried over by key); nothing else is made
        again.
        """
        from .kernels import box_array, shear_array
        boundary = _boundary(sim)
        key = _box_key(boundary)
        if key == self._box_key and self.boundary is not None and boundary is not None:
            self.boundary = boundary
            return False
        changed = key != self._box_key
        self.boundary = boundary
        self.box = box_array(boundary)          # (None without periodic axes: the kernels compile without a box)
        self.shear = shear_array(boundary, sim.state.t)   # (None unless the images slide)
        self._box_key = key
        return changed

    def _shear_args(self) -> tuple:
        """``(shear,)`` for a kernel call in a Lees-Edwards box, else ``()`` (the kernels' default None: the
        specialisation without a shear, the one compiled before Lees-Edwards boxes ran compiled)."""
        return () if self.shear is None else (self.shear,)

    def _shear_at(self, t: float) -> None:
        """The shear's offset at ``t`` (``LeesEdwards.offset``, the bits the kernels' ``shear_offset`` computes)."""
        if self.shear is not None:
            self.shear[2] = self.boundary.offset(t)

    # ------------------------------------------------------------------ state in and out
    def _tables(self, ns):
        """For ``"site"`` and each wall: ``(name, rows, keys)``, the rows of the candidate list that are
        that kind's and their :data:`~granular.engine.ContactMemory` keys, in user site ids (so in no particular
        order: the rows are in the engine's order; :meth:`_memory` sorts them)."""
        start, J = self.lists[0], self.lists[1]
        n = int(start[-1])
        i = np.repeat(np.arange(ns, dtype=np.int64), np.diff(start))
        j = np.asarray(J[:n], np.int64)
        user = self.order.site
        rows = np.flatnonzero(j < ns)
        out = [("site", rows, self.order.site_keys(i[rows], j[rows], ns))]
        on_wall = np.flatnonzero(j >= ns)                   # (rows with a wall's sphere or segment)
        slot = self.part_wall[j[on_wall] - ns]
        by_slot = np.argsort(slot, kind="stable")           # (each wall's rows, ascending)
        cut = np.searchsorted(slot[by_slot], np.arange(len(self.walls) + 1))
        for a, w in enumerate(self.walls):
            rows = on_wall[by_slot[cut[a]:cut[a + 1]]]
            out.append((w.name, rows, user[i[rows]] * w.n_elements + self.part_elem[j[rows] - ns]))
        return out

    def _import(self, sim, memory=None) -> None:
        """Build the list at the current positions and take the memory (``sim.committed``'s, or ``memory``) and acceleration in."""
        from . import kernels as K
        st = sim.state
        ns, k = st.n_sites, sim.law.history_size
        if k and memory is None:
            memory = sim.committed.memory()     # (first: a memory this engine holds reads the old list)
        self._imported = sim.committed.generation
        self._place(st.t)
        self._shear_at(st.t)
        self.t_build[0] = st.t
        K.site_positions(np.ascontiguousarray(self.order.bodies(st.q).T), self.sb, self.off, self.rigid, self.x)
        # no old rows (the memory comes from sim, by key); the last list's J of these sites, if any, only as the
        # capacity to allocate (build_lists), so that a re-sort's list has the rebuilds' size
        hint = np.zeros(0, np.int32)
        if self.lists is not None and self.lists[0].shape[0] == ns + 1:
            hint = self.lists[1]
        self.lists = self.seams = None          # (the old memory is not read: freed before the new list is made)
        start, J, H = K.build_lists(self.x, self.rad, self.sb, self.fixed, self.any_fixed, float(sim.skin),
                                    self.E, self.er, self.fA, self.fE, np.zeros(ns + 1, np.int64), hint,
                                    np.zeros((k, 0)), self.box, *self._shear_args())
        del hint
        cap = int(K.list_capacity(int(start[-1])))
        if J.shape[0] > cap + cap // 8:         # (a first list has 4 rows a site: the rebuilds' capacity instead)
            J, H = J[:cap].copy(), H[:, :cap].copy()
        self.lists = [start, J, H]
        self.z0 = self.x.copy()
        if k:
            H = self.lists[2]
            for name, rows, keys in self._tables(ns):
                old_keys, old_hist = memory.get(name, (np.zeros(0, np.int64), np.zeros((k, 0))))
                H[:, rows] = remap_history(old_keys, old_hist, keys)
        self._integrator_in(sim)

    def _integrator_in(self, sim) -> None:
        """The integrator's history for the next steps (at every run: the user may have reset it or changed dt).

        The scheme's hand-over methods (:data:`~granular.integrators.KERNEL_SCHEMES`): velocity Verlet's cached
        acceleration (``cached_acceleration``); Gear's scaled derivatives rescaled to ``sim.dt``
        (``cached_history``), with the scheme's predictor and corrector; the Euler methods keep nothing.
        """
        from . import kernels as K
        st, integ = sim.state, sim.integrator
        nb = st.n_bodies
        self.a, self.a_valid = np.zeros((3, nb)), False
        self.R, self.r_valid = np.zeros((0, 3, nb)), False
        self.binom, self.gc = np.zeros((0, 0)), np.zeros(0)
        if self.method == K.INTEG_VELOCITY_VERLET:
            cached = integ.cached_acceleration(sim)
            if cached is not None:
                self.a, self.a_valid = self.order.bodies(np.asarray(cached, dtype=float)), True
        elif self.method == K.INTEG_GEAR:
            size = self.scheme.order + 1
            self.binom = np.ascontiguousarray(self.scheme.predictor, dtype=float)
            self.gc = np.ascontiguousarray(self.scheme.corrector, dtype=float)
            cached = integ.cached_history(sim, float(sim.dt))
            self.R = np.zeros((size, 3, nb))
            if cached is not None:
                self.R, self.r_valid = self.order.bodies(np.asarray(cached, dtype=float)), True

    def _export(self, sim, step: int) -> None:
        """Hand the integrator's history back to ``sim`` and remember the state left at ``step`` (see :meth:`_current`).

        The memory goes back through the :class:`~granular.engine.base.AdvanceReport` as a function
        (``functools.partial(self._memory, n_sites)``): :meth:`_memory` builds it only if something
        reads it before this engine runs on. The function reads the engine's list as it is when
        called: the engine changes its list only by running on from here (:meth:`_current`; then the
        list stays that of ``sim``'s state, and the run ends with another hand-over), or in
        :meth:`_prepare` and :meth:`_import`, which have the memory built first
        (:meth:`CommittedState.release <granular.engine.committed.CommittedState.release>`).
        """
        from . import kernels as K
        if self.method == K.INTEG_VELOCITY_VERLET and self.a_valid:
            sim.integrator.adopt_acceleration(sim, self.order.to_user(self.a))
        elif self.method == K.INTEG_GEAR and self.r_valid:
            sim.integrator.adopt_history(sim, self.order.to_user(self.R), float(sim.dt))
        self._seen = self._fingerprint(sim, step)

    def _fingerprint(self, sim, step=None) -> tuple:
        """What :meth:`_current` compares: the scene version, the step and time, the fingerprint of ``q, v``
        and the generation of the committed memory this engine took in last."""
        st = sim.state
        return (sim.scene_version, st.step if step is None else int(step), st.t,
                _state_fingerprint(st.q, st.v), self._imported, _box_key(_boundary(sim)))

    def _memory(self, ns) -> dict:
        """The engine's contact memory now, as a :data:`~granular.engine.ContactMemory` (keys sorted)."""
        H = self.lists[2]
        out = {}
        tables = self._tables(ns)
        while tables:                          # (each table freed once its memory is taken: a lower peak)
            name, rows, keys = tables.pop(0)
            by_key = np.argsort(keys, kind="stable")             # (a ContactMemory's keys are sorted)
            out[name] = (keys[by_key], H[:, rows[by_key]])
            del rows, keys, by_key
        return out

    def _current(self, sim) -> bool:
        """Whether the engine's lists, memory and acceleration still describe ``sim`` (nothing changed since the last chunk).

        The memory is current when ``sim.committed`` says this engine holds it (it committed last), or
        nothing was committed or loaded since it took it in.
        """
        s = self._seen
        st = sim.state
        c = sim.committed
        return (s is not None and s[0] == sim.scene_version and s[1] == st.step and s[2] == st.t
                and (c.held_by(self) or c.generation == s[4]) and s[5] == _box_key(_boundary(sim))
                and s[3] == _state_fingerprint(st.q, st.v))

    def prepared_for(self, sim) -> bool:
        """Whether the engine's arrays were made for ``sim``'s scene as it is now (and in its order)."""
        if not (self._scene == sim.scene_version and self.x.shape[0] == sim.state.n_sites and self.order is not None):
            return False
        if sim.sort:
            return sim.engine_order is not None and np.array_equal(self.order.body, sim.engine_order)
        return self.order.identity

    def report(self, sim) -> dict:
        """The engine's part of :meth:`granular.Simulation.engine_report`: its list, walls and builds."""
        tables = self._tables(sim.state.n_sites)
        walls = [name for name, _, _ in tables[1:]]
        return {"fused_walls": walls, "generic_walls": [],
                "walls_out_of_reach": [name for name, rows, _ in tables[1:] if rows.size == 0],
                "candidate_rows": int(self.lists[0][-1]), "blocks": 1, "neighbour_builds": int(self.builds),
                "bytes_per_step": self.bytes_per_step(sim),
                "body_order": f"cells ({sim.sort_curve})" if sim.sort else "user", "body_sorts": int(self.sorts),
                "resort_every": int(sim.resort_every) if sim.sort else None, "threads": int(self.threads_ran),
                "threads_requested": int(getattr(sim, "threads", 1)), "threads_note": self.threads_note,
                "contended_chunks": int(self.guard.contended_chunks)}

    def bytes_per_step(self, sim) -> int:
        r"""The bytes a time step must read or write at least once: a lower bound on its memory traffic.

        Counted once each: the body arrays of :func:`~granular.engine.loop.run_steps` (coordinates,
        velocities, accelerations, forces, inverse masses, gravity: :math:`(4 \cdot 3 + 3 + 2) \cdot 8`
        bytes per body, plus the masses), the site arrays (centres now and at the last build, offsets,
        radii, owning bodies, the CSR ``start``), the candidate list ``J`` and the contact memory ``H``, read
        and written back in place, both for the list's ``start[-1]`` rows (not its spare capacity, which
        depends on the history of rebuilds), and the wall elements. Where this exceeds the last-level cache, a
        step cannot run faster than ``bytes_per_step / bandwidth`` (``benchmarks/bandwidth.py``).

        Example
        -------
        >>> from granular import Disk, FlatWall, LinearSpringDashpot, Simulation
        >>> from granular.engine import numba_available
        >>> sim = Simulation(law=LinearSpringDashpot(stiffness=1e4), engine="auto", walls=[FlatWall((-3, 0), (3, 0))])
        >>> _ = sim.add_grains(Disk(1.0), [[0.0, 0.5], [1.0, 0.5]])
        >>> sim.run(steps=2)
        >>> rep = sim.engine_report()
        >>> rep["engine"] != "compiled" or rep["bytes_per_step"] > 2 * (4 * 3 + 3 + 2 + 1) * 8
        True
        """
        st = sim.state
        nb, ns = st.n_bodies, st.n_sites
        body = nb * (4 * 3 + 3 + 2 + 1) * 8                     # q, v, a, F; inv; grav; mass
        site = ns * (2 * 8 * 2 + 2 * 8 + 8 + 8) + (ns + 1) * 8   # x, z0; off; rad; sb; start
        start, J, H = self.lists
        rows = int(start[-1])                                     # (the rows past start[-1] are never touched)
        lists = rows * J.itemsize + 2 * rows * H.shape[0] * 8     # candidates; memory read and written
        walls = self.E.nbytes + self.er.nbytes + self.e_wall.nbytes
        return int(body + site + lists + walls)

    def memory_report(self) -> dict[str, int]:
        r"""The bytes of every array this engine holds between runs, by name: ``{name: nbytes}`` (int).

        What stays resident while a simulation lives, not the transients of a step: the static site
        arrays (``sb``, ``off``, ``rad``, ...), the per-run body constants (``inv``, ``grav``, ...), the
        site centres now and at the last build (``x``, ``z0``), the candidate list (``start``, ``J``,
        ``H``: ``J`` and ``H`` at their *capacity*, not their used length ``start[-1]``), the wall arrays,
        the integrator's history (``a``, ``R``) and the space order (``order.body``, ``order.site``, ...;
        with one site per body the site permutations are the body ones, one buffer). Inside a run,
        :func:`~granular.engine.loop.run_steps` adds its body-major copies of ``q, v, a`` and the force
        ``F`` (4 x 24 bytes per body) and, at a neighbour
        rebuild, a second ``J`` and ``H`` while the old ones are read (see
        :func:`~granular.engine.kernels.build_lists`); ``benchmarks/memory_probe.py`` measures those peaks.
        Each buffer counts once, under the first name that holds it (``sb`` is ``order.site_body``).
        Divide the total by ``n_sites`` for bytes per site.

        Example
        -------
        >>> from granular import Disk, FlatWall, LinearSpringDashpot, Simulation
        >>> from granular.engine import numba_available
        >>> sim = Simulation(law=LinearSpringDashpot(stiffness=1e4), engine="auto", walls=[FlatWall((-3, 0), (3, 0))])
        >>> _ = sim.add_grains(Disk(1.0), [[0.0, 0.5], [1.0, 0.5]])
        >>> sim.run(steps=2)
        >>> rep = sim.engine_choice.compiled.memory_report() if numba_available()[0] else {"J": 0}
        >>> all(isinstance(v, int) for v in rep.values()) and "J" in rep
        True
        """
        out: dict[str, int] = {}
        seen: set[int] = set()

        def add(name, value):
            if isinstance(value, np.ndarray):
                base = value
                while isinstance(base.base, np.ndarray):
                    base = base.base
                if id(base) not in seen:        # a buffer shared by two names counts once, under the first
                    seen.add(id(base))
                    out[name] = out.get(name, 0) + int(base.nbytes)

        for name, value in vars(self).items():
            if name == "lists" and value is not None:
                for part, arr in zip(("start", "J", "H"), value):
                    add(part, arr)
            elif name == "order" and value is not None:
                for part, arr in vars(value).items():
                    add(f"order.{part}", arr)
            else:
                add(name.lstrip("_"), value)
        return out

    def _at_state(self, sim) -> tuple[np.ndarray, np.ndarray]:
        """Arrays, list and memory made current for ``sim``'s state, walls and sites placed; ``(q, v)`` (n_bodies, 3) in the engine's order."""
        from . import kernels as K
        st = sim.state
        if not self.prepared_for(sim):
            self._prepare(sim)
            self._seen = None
        self._body_arrays(sim)
        if not self._current(sim):
            self._import(sim)
            self._seen = self._fingerprint(sim)
        q, v = np.ascontiguousarray(self.order.bodies(st.q).T), np.ascontiguousarray(self.order.bodies(st.v).T)
        self._place(st.t)
        self._shear_at(st.t)
        K.site_positions(q, self.sb, self.off, self.rigid, self.x)
        return q, v

    def forces(self, sim) -> np.ndarray:
        """The kernel's contact forces and torques at ``sim``'s current state, ``(3, n_bodies)``; nothing advances.

        What :meth:`granular.Simulation.forces` returns on this engine, so that
        :func:`granular.testing.check_engine` compares the kernel itself with the reference.
        The result is in your body order. With ``sim.sort`` on, a call before the first run fixes the
        engine's space order (``sim.engine_order``) at the current positions; a run started later
        keeps it until its next re-sort, so its last bits can differ from those of a run without the
        call (set ``sim.engine_order = None`` to sort afresh).
        """
        from . import kernels as K
        st = sim.state
        q, v = self._at_state(sim)
        start, J, H = self.lists
        F = np.zeros((st.n_bodies, 3))
        threads = self.threads_for(sim)
        if threads == 1:
            self.loop.forces(q, v, self.x, self.sb, self.rad, self.mass, start, J, H, np.zeros_like(H), self.E,
                             self.er, self.e_wall, self.fA, self.fE, self.f_wall, self.WK, self.lc, self.lp, self.smat,
                             self.wmat, self.tab, self.roll, float(sim.dt), F, False, np.empty((0, K.N_RECORD)),
                             np.empty(0, np.int64), np.empty(0, np.int64), self.box, *self._shear_args())
        else:
            from . import parallel as P
            from .loop_builder import with_threads
            with _numba_threads(threads):
                tables = P.seam_tables(start, J, self.sb, st.n_bodies, threads, self.x, self.rad, self.E, self.er, self.fA,
                                       self.fE, self.box)
                scratch = P.force_scratch(tables)
                with_threads(self.loop).threaded_forces(q, v, self.x, self.sb, self.rad, self.mass, start, J, H, np.zeros_like(H),
                                          self.E, self.er, self.e_wall, self.fA, self.fE, self.f_wall, self.WK, self.lc,
                                          self.lp, self.smat, self.wmat, self.tab, self.roll, float(sim.dt), False,
                                          np.empty((0, K.N_RECORD)),
                         np.empty(0, np.int64), np.empty(0, np.int64), tables, scratch, self.box)
                F = scratch[0][:st.n_bodies]
        self.threads_ran = threads
        return self.order.to_user(np.ascontiguousarray(F.T))

    def threads_for(self, sim) -> int:
        """The threads a run of ``sim`` uses: ``sim.threads`` (checked), at most Numba's pool.

        1 means the serial kernels of :mod:`granular.engine.kernels`; more, the multi-threaded ones of
        :mod:`granular.engine.parallel` (bit-identical results). See
        :func:`granular.engine.base.threads_that_run` for a request above ``NUMBA_NUM_THREADS``.
        """
        from .base import resolve_threads, threads_that_run
        n = threads_that_run(resolve_threads(getattr(sim, "threads", 1)))
        self.threads_note = ""
        if n > 1 and getattr(_boundary(sim), "shears", False):
            self.threads_note = (f"one thread ({n} asked): a Lees-Edwards box runs on the serial kernels (the threaded "
                                 "kernels of granular.engine.parallel have no sliding images yet); the results are "
                                 "those of threads=1")
            return 1
        return n

    # ------------------------------------------------------------------ running (the Engine contract)
    checks_divergence = True

    def prepare(self, sim) -> None:
        """Get ready for a run of ``sim``: the static arrays for its scene, the per-run constants, the list and memory.

        The driver calls it before the first :meth:`advance` of every run. The static arrays are made
        again only for a new scene (:meth:`prepared_for`); the per-run constants (masses, gravity, the
        law table, the integrator) every time, since they may change between runs. When nothing moved
        since the last advance (:meth:`_current`) the list and the memory stay, and only the
        integrator's history is read again; else the list is built and the memory taken in from
        ``sim.committed``.
        """
        st = sim.state
        if not self.prepared_for(sim):
            self._prepare(sim)
            self._seen = None
        self.threads_wanted = self.threads_for(sim)
        self.threads_ran = self._threads_now(sim)
        self._body_arrays(sim)
        if not self._current(sim):
            self._import(sim)
        else:
            self._integrator_in(sim)
        if not (st.q.flags.c_contiguous and st.v.flags.c_contiguous):
            st.q, st.v = np.ascontiguousarray(st.q), np.ascontiguousarray(st.v)

    def resume(self, sim) -> None:
        """After observers ran mid-run: if they changed the scene or the state, take it in again (else nothing)."""
        if not self._current(sim):
            if not self.prepared_for(sim):
                self._prepare(sim)
            self._body_arrays(sim)
            self._import(sim)

    def _threads_now(self, sim) -> int:
        """The threads of the next chunk: :attr:`threads_wanted`, or 1 while the contention guard keeps the run on one
        (before its first look at the machine's free cores, and while other work holds them; ``sim.adapt_threads``)."""
        if not getattr(sim, "adapt_threads", True):
            return self.threads_wanted
        return self.guard.threads(self.threads_wanted)

    def steps_to_event(self, sim) -> int | None:
        """Steps to the next re-sort of the bodies (at multiples of ``sim.resort_every``; none with ``sim.sort`` off),
        or sooner to the contention guard's next look (:meth:`ContentionGuard.horizon
        <granular.engine.contention.ContentionGuard.horizon>`, about a second of a threaded run)."""
        own = sim.resort_every - sim.state.step % sim.resort_every if sim.sort else None
        look = self.guard.horizon(self.threads_wanted) if getattr(sim, "adapt_threads", True) else None
        if look is None:
            return own
        return look if own is None else min(own, look)

    def at_event(self, sim) -> None:
        """The re-sort due at this step (:meth:`_resort`; the state was handed back by the last :meth:`advance`)."""
        if sim.sort and sim.state.step % sim.resort_every == 0:
            self._resort(sim)

    def advance(self, sim, n: int, *, final: bool = True) -> AdvanceReport:
        """Advance ``sim`` by up to ``n`` steps in one compiled call; return the report (see :meth:`Engine.advance
        <granular.engine.base.Engine.advance>`).

        :func:`~granular.engine.loop.run_steps` (or its threaded twin) runs the ``n`` steps, checking
        divergence every ``sim.check_every`` steps and stopping after a step that fails a check
        (``flagged``). ``q, v`` are scattered back into the simulation's arrays in your body order;
        the integrator's history is handed back (:meth:`_export`), the memory as a function
        (the report's ``memory``). Calls of the kernels that compile them (or load them from Numba's
        cache) add their seconds to :attr:`compile_seconds`; :func:`granular.warmup.compile_kernels`
        compiles them ahead of time.
        """
        from . import kernels as K
        st = sim.state
        if self._sync_boundary(sim):            # (the box replaced since prepare: the list anew, under the new box)
            self.resume(sim)
        threads = self.threads_ran = self._threads_now(sim)
        led, integ, prev, runaway = self._books_in(sim)
        acc = np.array([sim.pending_overlap, sim.peak_overlap])
        counters = np.zeros(2, np.int64)
        q, v = self.order.bodies(st.q), self.order.bodies(st.v)       # (the engine's order)
        status, done, t = self._call(sim, n, final, threads, q, v, led, integ, prev, runaway, acc, counters)
        if done:
            self.a_valid = True
            self.r_valid = self.method == K.INTEG_GEAR
        self.builds += int(counters[0])
        self.order.to_user(q, out=st.q)
        self.order.to_user(v, out=st.v)
        st.t = t                             # (q, v, t are the dynamics it integrates; the step count is the driver's)
        self._export(sim, step=st.step + done)
        return AdvanceReport(
            steps=done, t=t, flagged=status != K.DONE, evaluations=int(counters[1]),
            neighbour_builds=int(counters[0]), pending_overlap=float(acc[0]), peak_overlap=float(acc[1]),
            integrals=None if led is None else {c: float(integ[a]) for a, c in enumerate(_CHANNELS)},
            last_powers=None if led is None else {c: float(prev[a]) for a, c in enumerate(_CHANNELS)},
            memory=functools.partial(self._memory, st.n_sites))

    def _books_in(self, sim):
        """The energy ledger's running books for the kernels: ``(ledger or None, integrals (5,), last powers (5,),
        [start energy, energy added, runaway factor])`` (zeros and NaN without a started ledger)."""
        led = sim.ledger if sim.energy_ledger and sim.ledger.started else None
        if led is None:
            return None, np.zeros(5), np.full(5, np.nan), np.zeros(3)
        integ = np.array([led.integrals[c] for c in _CHANNELS])
        prev = led.last_powers
        prev = np.full(5, np.nan) if prev is None else np.array([prev[c] for c in _CHANNELS])
        return led, integ, prev, np.array([led.start_energy(), led.added, sim.runaway_factor])

    def _call(self, sim, n, final, threads, q, v, led, integ, prev, runaway, acc, counters) -> tuple:
        """The one compiled call of :meth:`advance` on the engine-ordered ``q, v`` (in place); books its seconds
        (compiling, or the contention guard's look) and keeps the list it returns. Returns ``(status, done, t)``."""
        st = sim.state
        drive = self.loop.run_steps
        extra = ()
        if threads > 1:                          # (the threaded driver also takes the thread count and the seam tables)
            from .loop_builder import with_threads
            drive = with_threads(self.loop).threaded_run_steps
            if self.seams is None or self.seams[0].shape[0] != threads + 1:      # (kept while the list stays)
                from .parallel import seam_tables
                with _numba_threads(threads):    # (Numba's pool started first: see _numba_threads)
                    self.seams = seam_tables(self.lists[0], self.lists[1], self.sb, st.n_bodies, threads, self.x,
                                             self.rad, self.E, self.er, self.fA, self.fE, self.box)
            extra = (threads, self.seams)
        compiled_before = len(drive.overloads)
        look = self.threads_wanted > 1 and getattr(sim, "adapt_threads", True)
        idle0 = self.guard.idle() if look else None
        c_call = time.process_time()
        t_call = time.perf_counter()
        with _numba_threads(threads):
            out = drive(
                int(n), float(sim.dt), float(st.t), int(st.step), int(sim.check_every), bool(final), self.method, q,
                v, self.a, self.a_valid, self.R, self.r_valid, self.binom, self.gc,
                self.inv, self.grav, self.weight, self.kin, self.sb, self.off, self.rigid,
                self.rad, self.fixed, self.any_fixed, float(sim.skin), self.x, self.z0, self.mass,
                *self.lists, self.C0, self.e_wall, self.E, self.er, self.fS, self.fD, self.f_wall,
                self.fA, self.fE, self.M, self.reach, self.moving, self.WK, self.t_build,
                self.lc, self.lp, self.smat, self.wmat, self.tab, self.roll,
                led is not None, integ, prev, runaway, float(sim.max_overlap), acc, counters, *extra, self.box,
                *(self._shear_args() if threads == 1 else ()))
        wall, cpu = time.perf_counter() - t_call, time.process_time() - c_call
        idle = None if idle0 is None else self.guard.idle() - idle0
        self._book_call(sim, threads, wall, cpu, int(out[1]), compiled=len(drive.overloads) > compiled_before,
                        idle=idle)
        self.lists = list(out[3:6])
        if threads > 1:
            self.seams = out[6]
        elif counters[0]:                    # (a serial run rebuilt the list: the kept tables are stale)
            self.seams = None
        return int(out[0]), int(out[1]), float(out[2])

    def _book_call(self, sim, threads: int, wall: float, cpu: float, done: int, compiled: bool,
                   idle: float | None = None) -> None:
        """A call's seconds: into :attr:`compile_seconds` if it compiled or loaded kernels, else shown to the
        contention guard with the machine's ``idle`` core-seconds meanwhile (the guard warns once, when it
        first keeps the run on one thread)."""
        if compiled:
            self.compile_seconds += wall
        elif getattr(sim, "adapt_threads", True) and self.guard.observe(
                threads=threads, steps=done, wall=wall, cpu=cpu, idle=idle,
                wanted=self.threads_wanted) and not self._warned_contention:
            self._warned_contention = True
            want = self.threads_wanted
            if threads > 1:
                why = (f"the {threads} threads of this run kept only {cpu / wall:.2f} cores busy (other work shares "
                       f"the cores): running on one thread for the next {self.guard.backoff_seconds:g} s, then "
                       "looking again")
            else:
                why = (f"other work holds the cores: {idle / wall:.2f} were idle while this run stepped, and "
                       f"{want} threads need {want - 1} more: running on one thread, looking again every "
                       f"{self.guard.probe_seconds:g} s or sooner")
            warnings.warn(why + " (the results are the same bits either way; set sim.adapt_threads = False to keep "
                          "the threads)", GranularWarning, stacklevel=5)

    def memory(self, sim) -> dict:
        """The committed contact memory: this engine's own (its list's rows, by key) when it holds it, else ``sim.committed``'s."""
        if sim.committed.held_by(self) and self.lists is not None:
            return self._memory(sim.state.n_sites)
        return sim.committed.memory()

    def load_memory(self, sim, memory: dict) -> None:
        """Take ``memory`` in: the list is built afresh at the current state and its rows' memory matched by key."""
        if not self.prepared_for(sim):
            self._prepare(sim)
        self._body_arrays(sim)
        self._import(sim, memory)
        self._seen = self._fingerprint(sim)

    def contacts(self, sim) -> list:
        r"""The kernel's own touching contacts with their forces at ``sim``'s state, ``[(kind, Contacts, ContactForces)]``; nothing advances.

        One pass of the scene's compiled contact loop (the very loop of a run, its rows-indexed
        record of :func:`granular.engine.loop.contact_rows`, as the multi-threaded loop with the
        energy ledger uses it) over the candidate list with the committed memory: each touching row
        records its normal :math:`\hat n`, branch vector :math:`\mathbf a_i`, contact point
        :math:`\mathbf p`, forces :math:`f_n, f_t` (and rolling torque :math:`\tau`) in the ledger's
        buffer ``cb`` (one row per candidate, ``cbi < 0`` where the pair does not touch), and its new
        memory in a scratch copy of the list's memory. The sets are assembled from that record with
        NumPy, in the structure the reference and numpy engines give:

        * one set per kind, ``"site"`` (grain-grain) first, then each active wall in ``sim.walls``
          order; kinds without touching contacts are left out (as the numpy engine does);
        * in user ids: ``i < j`` for a site pair (a pair the engine's order has the other way round
          is turned around: :math:`\hat n \to -\hat n`, the branch vectors, bodies, radii, masses,
          spins and materials swapped, :math:`\tau \to -\tau`; :math:`f_n, f_t, v_n, v_t` and the
          memory do not change), ``j`` the element of a rough wall (0 for a flat wall),
          ``body_j = -1``, ``mass_j = inf``, ``radius_j`` the sphere's (``inf`` flat), and the wall's
          branch vector zero (the reference's convention: the wall's velocity is taken at
          :math:`\mathbf p`);
        * sorted by the :data:`~granular.engine.ContactMemory` key, ``i * n_sites + j`` or
          ``site * n_elements + element``;
        * ``distance`` and ``overlap`` :math:`\delta = r_i + r_j - d` from the kernel's site positions
          (flat walls: :math:`d` to the segment's closest point), :math:`v_n, v_t` from the bodies'
          velocities at the recorded contact point, ``history`` the memory the kernel was given and
          ``forces.history`` the memory it returned.

        :meth:`granular.Engine.energies` reads these, so ``sim.energies()`` on this engine is its own too.

        Example
        -------
        >>> from granular import Simulation, Disk, FlatWall, LinearSpringDashpot
        >>> sim = Simulation(law=LinearSpringDashpot(stiffness=100.0), gravity=(0.0, 0.0), engine="compiled",
        ...                  walls=[FlatWall((-5.0, -0.49), (5.0, -0.49), name="floor")])
        >>> _ = sim.add_grains(Disk(1.0), [[0.99, 0.0], [0.0, 0.0]])
        >>> [(cs.kind, cs.contacts.i.tolist(), cs.contacts.j.tolist()) for cs in sim.contacts()]
        [('site', [0], [1]), ('floor', [0, 1], [0, 0])]
        >>> cs = sim.contacts()[0]
        >>> float(cs.contacts.nx[0]), round(float(cs.contacts.overlap[0]), 12), round(float(cs.forces.normal[0]), 9)
        (-1.0, 0.01, 1.0)
        """
        from ..contact_laws.base import ContactForces
        from ..contacts import Contacts
        st = sim.state
        q, v = self._at_state(sim)
        cb, cbi, Hn = self._contact_record(sim, q, v)
        H = self.lists[2]
        owner = np.repeat(np.arange(st.n_sites, dtype=np.int64), np.diff(self.lists[0]))   # the site of each row
        material = np.asarray(st.site_material, np.int64)
        found = {}
        for name, rows, keys in self._tables(st.n_sites):
            hit = cbi[rows] >= 0
            rows, keys = rows[hit], keys[hit]
            if rows.size == 0:
                continue
            r = rows[np.argsort(keys, kind="stable")]
            c = self._side_i(r, owner, v, cb, material)
            if name == "site":
                self._site_side(sim, c, r, v, cb, material)
            else:
                self._wall_side(sim, c, r, name)
            c = self._finish(sim, c, name == "site")
            fields = {k: c[k] for k in ("nx", "ny", "distance", "overlap", "radius_i", "radius_j", "mass_i", "mass_j",
                                        "axi", "ayi", "axj", "ayj", "vn", "vt", "omega_i", "omega_j", "material_i",
                                        "material_j")}
            contacts = Contacts(i=np.asarray(c["i"], np.int64), j=np.asarray(c["j"], np.int64),
                                body_i=np.asarray(c["body_i"], np.int64), body_j=np.asarray(c["body_j"], np.int64),
                                history=H[:, r].copy(), **fields)
            found[name] = (name, contacts, ContactForces(c["fn"], c["ft"], c["tau"], Hn[:, r].copy()))
        kinds = ["site"] + [w.name for w in sim.walls if w.active]
        return [found[kd] for kd in kinds if kd in found]

    def _contact_record(self, sim, q, v):
        """One pass of the compiled contact loop's rows-indexed record over the list: ``(cb, cbi, Hn)``, the record of
        each candidate row (``cbi < 0``: it does not touch) and the memory the law returned (see :meth:`contacts`)."""
        from . import kernels as K
        ns, nb = sim.state.n_sites, sim.state.n_bodies
        start, J, H = self.lists
        cap = J.shape[0]
        width = K.N_RECORD if self.roll is not None else K.N_RECORD - 1
        if self.shear is not None:
            width = K.N_RECORD + 1              # (a sheared box: each contact's k_y in the last column)
        cb = np.zeros((cap, width))
        cbi = np.full(cap, -1, np.int64)
        cbj = np.zeros(cap, np.int64)
        Hn = np.zeros_like(H)
        F = np.zeros((nb, 3))
        # (site flags 0: every row's sides go to their bodies' own rows; the record is indexed by row)
        self.loop.contact_rows(0, ns, q, v, self.x, self.sb, self.rad, self.mass, start, J, H, Hn, self.E, self.er,
                               self.e_wall, self.fA, self.fE, self.f_wall, self.WK, self.lc, self.lp, self.smat,
                               self.wmat, self.tab, self.roll, float(sim.dt), F, True, cb, cbi, cbj,
                               np.zeros(ns, np.int8), np.zeros(cap, np.int64), np.zeros(cap, np.int64), self.box,
                               *self._shear_args())
        return cb, cbi, Hn

    def _side_i(self, r, owner, v, cb, material) -> dict:
        """Side *i* of the recorded rows ``r``: its site and body, the normal, branch vector, contact point, forces and
        the material velocity of *i* at the contact point (``wx, wy``, from which :meth:`_site_side` and
        :meth:`_wall_side` subtract the partner's)."""
        si = owner[r]
        bi = self.sb[si]
        oi = v[bi, 2]
        axi, ayi = cb[r, 2], cb[r, 3]
        return {"si": si, "jj": np.asarray(self.lists[1][r], np.int64), "bi": bi, "m": r.shape[0],
                "nx": cb[r, 0].copy(), "ny": cb[r, 1].copy(), "axi": axi.copy(), "ayi": ayi.copy(),
                "pcx": cb[r, 8], "pcy": cb[r, 9], "fn": cb[r, 10].copy(), "ft": cb[r, 7].copy(),
                "tau": None if self.roll is None else cb[r, 11].copy(), "omega_i": oi.copy(),
                "wx": v[bi, 0] - oi * ayi, "wy": v[bi, 1] + oi * axi,
                "xi": self.x[si, 0], "yi": self.x[si, 1], "radius_i": self.rad[si].copy(),
                "i": self.order.site[si], "body_i": self.order.body[bi], "mass_i": self.mass[bi],
                "material_i": material[self.order.site[si]]}

    def _site_side(self, sim, c, r, v, cb, material) -> None:
        """Side *j* of grain-grain rows: the other site, its body, velocity at the contact point (a sheared box: its
        image's) and branch vector."""
        from . import kernels as K
        jj = c["jj"]
        bj = self.sb[jj]
        axj, ayj = cb[r, 4].copy(), cb[r, 5].copy()
        oj = v[bj, 2]
        vjx = v[bj, 0]
        if self.shear is not None:            # (j's image k_y rows away moves -k_y gamma Ly faster)
            vjx = vjx - cb[r, K.N_RECORD] * self.shear[1]
        c["wx"] = c["wx"] - (vjx - oj * ayj)
        c["wy"] = c["wy"] - (v[bj, 1] + oj * axj)
        c.update(pjx=self.x[jj, 0], pjy=self.x[jj, 1], rj=self.rad[jj], radius_j=self.rad[jj].copy(),
                 j=self.order.site[jj], body_j=self.order.body[bj], mass_j=self.mass[bj], axj=axj, ayj=ayj,
                 omega_j=oj.copy(), material_j=material[self.order.site[jj]])

    def _wall_side(self, sim, c, r, name) -> None:
        """Side *j* of the rows of wall ``name``: its sphere (centre, radius) or its segment's closest point (a partner
        of infinite radius), the element in the wall, and the wall's velocity at the contact point."""
        ns, ne, m = self.x.shape[0], self.E.shape[0], c["m"]
        w = next(a for a, wall in enumerate(self.walls) if wall.name == name)
        WK = self.WK
        uwx = WK[w, 3] - WK[w, 2] * (c["pcy"] - WK[w, 1])    # the wall's velocity at p
        uwy = WK[w, 4] + WK[w, 2] * (c["pcx"] - WK[w, 0])
        c["wx"], c["wy"] = c["wx"] - uwx, c["wy"] - uwy
        part = c["jj"] - ns
        sph = part < ne
        pjx, pjy, rj, rad_j = np.zeros(m), np.zeros(m), np.zeros(m), np.full(m, np.inf)
        e = part[sph]
        pjx[sph], pjy[sph], rj[sph], rad_j[sph] = self.E[e, 0], self.E[e, 1], self.er[e], self.er[e]
        f = part[~sph] - ne                                    # (segments: the closest point, as the kernel has it)
        ax_, ay_, ex_, ey_ = self.fA[f, 0], self.fA[f, 1], self.fE[f, 0], self.fE[f, 1]
        xi, yi = c["xi"][~sph], c["yi"][~sph]
        t_ = np.clip(((xi - ax_) * ex_ + (yi - ay_) * ey_) / (ex_ * ex_ + ey_ * ey_), 0.0, 1.0)
        pjx[~sph], pjy[~sph] = ax_ + t_ * ex_, ay_ + t_ * ey_
        c.update(pjx=pjx, pjy=pjy, rj=rj, radius_j=rad_j, j=self.part_elem[part], body_j=np.full(m, -1, np.int64),
                 mass_j=np.full(m, np.inf), axj=np.zeros(m), ayj=np.zeros(m), omega_j=np.full(m, float(WK[w, 2])),
                 material_j=np.full(m, self.walls[w].material, np.int64))

    def _finish(self, sim, c, sites: bool) -> dict:
        """The relative velocity's components, the distance (a site pair's minimum image) and overlap; a site pair the
        engine's order has the other way round turned to user ids ``i < j``."""
        wx, wy, nx, ny = c["wx"], c["wy"], c["nx"], c["ny"]
        c["vn"] = wx * nx + wy * ny
        c["vt"] = -wx * ny + wy * nx
        dx, dy = c["pjx"] - c["xi"], c["pjy"] - c["yi"]
        if sites and self.boundary is not None:    # (the kernel's minimum image, the same formula)
            dx, dy = (self.boundary.image(dx, dy, sim.state.t)[:2] if self.shear is not None else
                      self.boundary.minimum_image(dx, dy))
        d = np.sqrt(dx * dx + dy * dy)
        c["distance"], c["overlap"] = d, c["radius_i"] + c["rj"] - d
        if sites:                                  # user ids i < j: turn the pairs the engine has the other way
            sw = c["i"] > c["j"]
            for a, b in (("i", "j"), ("body_i", "body_j"), ("radius_i", "radius_j"), ("mass_i", "mass_j"),
                         ("omega_i", "omega_j"), ("material_i", "material_j"), ("axi", "axj"), ("ayi", "ayj")):
                c[a], c[b] = np.where(sw, c[b], c[a]), np.where(sw, c[a], c[b])
            sign = np.where(sw, -1.0, 1.0)
            c["nx"], c["ny"] = nx * sign, ny * sign
            if c["tau"] is not None:
                c["tau"] = c["tau"] * sign
        return c
