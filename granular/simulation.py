r"""The :class:`Simulation`: state + grains + contact law + walls + integrator + gravity + observers.

A simulation is a composition: it holds the scene (grains and their :class:`~granular.state.State`,
walls, the contact law, the integrator, gravity), chooses the engine that computes the forces
(:mod:`granular.engine`: its :class:`~granular.engine.numpy.NumpyEngine`, made with it, also keeps
the committed contact memory), runs the loop (step, commit, energy ledger, divergence checks,
checkpoints, observers) and answers the energy queries. Its state goes in and out as plain
arrays with :meth:`Simulation.state_dict` / :meth:`Simulation.load_state_dict`.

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
   (The numpy engine does this with per-row constants, complex numbers and blocks that fit the
   cache: :mod:`granular.engine.numpy`.)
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
import warnings
from dataclasses import dataclass
from typing import Callable, Sequence

import numpy as np

from ._malloc import allocator_tuned, tune_allocator_if_requested
from .contact_laws import ContactLaw, get_contact_law
from .contact_laws.base import ContactForces
from .contacts import Contacts
from .errors import GranularError, GranularWarning, SimulationDiverged, check_array, check_positive
from .integrators import get_integrator
from .integrators.base import Integrator
from .integrators.stability import stability_limit_at
from .ledger import EnergyLedger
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
    threads : int, optional
        Threads of the compiled engine (Numba's pool; :mod:`granular.engine.parallel`): 1 runs the
        serial kernels, more runs multi-threaded ones whose results are bit-identical to them for
        any count. Default ``$GRANULAR_THREADS`` or 1; at most ``numba.config.NUMBA_NUM_THREADS``
        run. The numpy and reference engines are single-threaded and ignore it
        (:meth:`engine_report` says how many threads ran).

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
                 energy_ledger: bool = True, engine: str | None = None, threads: int | None = None):
        from .engine.base import resolve_engine_name, resolve_threads
        self._engine = resolve_engine_name(engine)
        #: threads of the compiled engine (see the ``threads`` parameter; checked again at every run)
        self.threads = resolve_threads(threads)
        self._scene_version = 0                # grows with every outside change of the scene (see scene_version)
        self._compiled = None                  # the compiled engine, once a run has used it
        self._engine_why = ""                  # why the last run used the engine it did
        self._engine_used = None
        self.law = get_contact_law(law)
        self.integrator = get_integrator(integrator)
        self.gravity = check_array("Simulation", "gravity", gravity, (2,))
        self.state = State.empty()
        self.grains: list = []                 # distinct grain templates
        self.body_grain = np.zeros(0, np.int64)  # template index of each body
        self._walls: list[Wall] = []
        self._default_skin = None              # half the smallest site radius (cached by skin)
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
        self._max_rel_overlap = 0.0            # see pending_overlap
        #: largest overlap / smaller radius seen at any divergence check so far (a diagnostic)
        self.peak_overlap = 0.0
        self.observers: list[tuple[Callable, int]] = []
        self.n_evaluations = 0
        self._checked = False                  # initial overlaps checked (see _ensure_ready)
        self._ledger_ke_end = None
        if not isinstance(energy_ledger, (bool, np.bool_)):
            raise GranularError(f"Simulation: energy_ledger must be True or False, got {energy_ledger!r}")
        self.energy_ledger = bool(energy_ledger)
        #: the energy ledger of this simulation (see :mod:`granular.ledger`)
        self.ledger = EnergyLedger()
        from .engine.numpy import NumpyEngine
        self._numpy = NumpyEngine(self)        # the numpy engine; it also keeps the committed contact memory
        self._stepper = self._numpy            # whose forces acceleration() returns (a ReferenceRun during one)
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
        if any(w.name == wall.name for w in self._walls):
            raise GranularError(f"Simulation.add_wall: a wall named {wall.name!r} exists already; "
                                "give each wall a unique name=")
        self._walls.append(wall)
        self._invalidate()
        return wall

    @property
    def walls(self) -> list[Wall]:
        """The walls (active and removed)."""
        return list(self._walls)

    def wall(self, name: str) -> Wall:
        """The wall called ``name``."""
        for w in self._walls:
            if w.name == name:
                return w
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

    @property
    def numpy_engine(self):
        """This simulation's :class:`~granular.engine.numpy.NumpyEngine`.

        It runs the steps of ``engine="numpy"`` and keeps, for every engine, the committed contact
        memory between runs and the lists that :meth:`contacts`, :meth:`energies` and the energy
        ledger evaluate with. Its attributes (``rows``, ``neighbors``, ``links``) are what a test or
        a benchmark of that engine looks at.
        """
        return self._numpy

    def load_contact_memory(self, memory: dict) -> None:
        """Make ``memory`` (a :data:`~granular.engine.ContactMemory`) the committed contact memory.

        The inverse of :meth:`contact_memory`: entries are matched by key at the next
        neighbour search, so any superset or subset of the current pairs is fine; pairs not in
        ``memory`` start with zero memory. Engines hand their memory over with it; nothing
        else about the state changes.
        """
        self._numpy.load_memory(memory)

    def _invalidate(self) -> None:
        """Forget neighbour lists and integrator history after an outside change."""
        self._scene_version += 1
        self._default_skin = None
        self._numpy.invalidate()
        self.ledger._prev = None          # the powers change with the scene: restart the trapezoid
        self.integrator.reset()

    # ================================================================ time step
    @property
    def skin(self) -> float:
        """Neighbour-list skin [length]: default half the smallest site radius.

        A candidate pair is kept when its gap is below the skin; the lists are rebuilt when a site
        may have moved half of it. Setting it (a positive float, or None for the default) makes
        the next evaluation rebuild its lists; the contact memory is kept.

        >>> from granular import Simulation, Disk
        >>> sim = Simulation()
        >>> _ = sim.add_grains(Disk(diameter=1.0), [[0.0, 0.0]])
        >>> sim.skin
        0.25
        >>> sim.skin = 0.1
        >>> sim.skin
        0.1
        """
        if self._skin is not None:
            return self._skin
        if self._default_skin is None:
            if not self.state.n_sites:
                return 0.0
            self._default_skin = 0.5 * float(self.state.site_radius.min())
        return self._default_skin

    @skin.setter
    def skin(self, value: float | None) -> None:
        self._skin = None if value is None else check_positive("Simulation", "skin", value)
        self._numpy.forget_lists()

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
        wall the frequency is :math:`\sqrt2` lower (see :meth:`contact_frequencies`).
        This grain-grain frequency is the basis of :meth:`recommended_dt` even in a scene with
        one grain, so that adding grains later does not change the default step.
        """
        return self._stiffest_contact()[0]

    def _stiffest_contact(self, wall: bool = False) -> tuple[float, float, float, float]:
        """``(omega0, mass, radius, contact_mass)`` of the stiffest grain-grain (or grain-``wall``) contact."""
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
            mc = mc if wall else 0.5 * mc             # a wall has infinite mass; two such grains: m_c/2
            w = self.law.critical_frequency(g.mass, r, mc)
            if w > best[0]:
                best = (w, g.mass, r, mc)
        return best

    def contact_frequencies(self) -> dict:
        r"""``{kind: (omega0, zeta)}`` for the contact kinds this scene can have, stiffest template each.

        ``"grain-grain"`` when there are two bodies or more, ``"grain-wall"`` when there is a wall:
        a single grain on a floor has only the wall contact, :math:`\omega_0 = \sqrt{k/m_c}`, which is
        :math:`\sqrt 2` below the grain-grain :math:`\sqrt{2k/m_c}` (linear spring). The time-step
        check (:meth:`_check_dt`) and the cap of :meth:`recommended_dt` use these, and only these.

        Example
        -------
        >>> from granular import Simulation, Disk, FlatWall, LinearSpringDashpot
        >>> sim = Simulation(law=LinearSpringDashpot(stiffness=1e4), walls=[FlatWall((-5, 0), (5, 0))])
        >>> _ = sim.add_grains(Disk(1.0, mass=1.0), [[0.0, 0.5]])
        >>> {k: round(w, 3) for k, (w, zeta) in sim.contact_frequencies().items()}   # sqrt(k/m) = 100
        {'grain-wall': 100.0}
        """
        out = {}
        n_bodies = self.state.n_bodies if self.state is not None else 0
        for kind, wall, present in (("grain-grain", False, n_bodies >= 2 or not self.walls),
                                    ("grain-wall", True, bool(self.walls))):
            if not present:
                continue
            w, mass, r, mc = self._stiffest_contact(wall)
            zeta = self.law.damping_ratio(mass, r, mc)
            out[kind] = (w, zeta if math.isfinite(zeta) and zeta >= 0 else 0.0)
        return out

    def _stable_dt(self) -> tuple[float, str, float, float, float]:
        r"""``(dt_max, kind, omega0, zeta, limit)``: the largest stable step and the contact that sets it.

        ``dt_max = limit(zeta) / omega0`` minimised over :meth:`contact_frequencies`, with ``limit`` the
        integrator's stability limit of :math:`\omega_0\Delta t` measured at that damping ratio
        (:func:`~granular.integrators.stability.stability_limit_at`). ``inf`` if the integrator states no
        limit; 0 if it is unstable at any step (explicit Euler).
        """
        best = (math.inf, "", math.nan, 0.0, math.inf)
        if getattr(self.integrator, "stability_limit", None) is None:
            return best
        for kind, (w, zeta) in self.contact_frequencies().items():
            if not math.isfinite(w) or w <= 0:
                continue
            limit = stability_limit_at(self.integrator, zeta)
            if limit / w < best[0]:
                best = (limit / w, kind, w, zeta, limit)
        return best

    def engine_report(self) -> dict:
        """Which pieces of the engine this scene uses: the cheapest correct path, and why.

        Returns a JSON-ready dict: ``engine`` and ``engine_reason`` (which engine the last or next
        run uses, and why), ``geometry`` (``"disks"``: site = body, no offset rotation, branch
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
        if self._engine_used is None:
            try:
                self._choose_engine()
            except GranularError as err:
                self._engine_used, self._engine_why = self.engine, str(err)
        comp = self._compiled
        eng = self._numpy
        report = {
            "engine": self._engine_used,
            "engine_reason": self._engine_why,
            "compile_seconds": float(comp.compile_seconds) if comp is not None else 0.0,
            "geometry": "disks" if eng.disks_only else "rigid clusters",
            "site_is_body": bool(eng.site_is_body),
            "tangential": bool(self.law.has_tangential),
            "law": self.law.name,
            "removed_walls": [w.name for w in self._walls if not w.active],
            "moving_walls": any(not w.motion.is_static for w in self._walls if w.active),
            "integrator": self.integrator.name,
            "energy_ledger": self.energy_ledger,
            "allocator_tuned": allocator_tuned(),
        }
        if self._engine_used == "compiled" and comp is not None and comp.prepared_for(self):
            report.update(comp.report(self))        # its own lists (no numpy evaluation, no numpy memory)
        else:
            report.update(eng.report())
        return report

    def damping_ratio(self) -> float:
        r"""Damping ratio :math:`\zeta = c/(2 m_c\omega_0)` of the stiffest contact (see :meth:`contact_frequency`)."""
        w, mass, r, mc = self._stiffest_contact()
        return self.law.damping_ratio(mass, r, mc)

    #: :meth:`recommended_dt` never exceeds this fraction of the largest stable step
    STABILITY_MARGIN = 0.8

    def recommended_dt(self, fraction: float | None = None) -> float:
        r"""``fraction`` of the contact time :math:`\pi/\omega_0` of the stiffest contact, kept stable.

        :math:`\Delta t = f\,\pi/\omega_0` with :math:`f` = ``fraction`` (default ``dt_fraction`` =
        0.0283, :math:`\omega_0\Delta t = 0.089`) and :math:`\omega_0` the grain-grain frequency of
        :meth:`contact_frequency` [1/time]. The result is capped at ``STABILITY_MARGIN`` (0.8) times the
        largest stable step of the contacts the scene can have, at their damping (the criterion of the
        time-step check, :meth:`_stable_dt`), so a recommended step never draws the "beyond the
        stability limit" warning. The cap only binds for large fractions, strong damping or the Gear
        integrator; integrators that are unstable at any step (explicit Euler) get no cap.

        Example
        -------
        >>> from granular import Simulation, Disk, LinearSpringDashpot
        >>> sim = Simulation(law=LinearSpringDashpot(stiffness=1e4), gravity=(0.0, 0.0))
        >>> _ = sim.add_grains(Disk(1.0, mass=1.0), [[0.0, 0.0], [2.0, 0.0]])
        >>> round(sim.recommended_dt() * sim.contact_frequency(), 4)    # omega0 dt = 0.0283 pi
        0.0889
        >>> round(sim.recommended_dt(0.9) * sim.contact_frequency(), 3)  # 0.9 pi = 2.83 > 2: capped at 0.8 x 1.99
        1.592
        """
        fraction = self.dt_fraction if fraction is None else check_positive("Simulation", "fraction", fraction)
        w = self.contact_frequency()
        if not math.isfinite(w) or w <= 0:
            raise GranularError(f"Simulation: the contact law {self.law!r} gives no contact frequency; "
                                "pass dt= explicitly")
        dt = fraction * math.pi / w
        dt_max = self._stable_dt()[0]
        if 0.0 < dt_max < math.inf:
            dt = min(dt, self.STABILITY_MARGIN * dt_max)
        return dt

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

    def acceleration(self, q: np.ndarray, v: np.ndarray, t: float) -> np.ndarray:
        """Accelerations ``(3, n_bodies)`` at ``(q, v, t)``: forces/masses + gravity, torques/inertias.

        The contact forces come from the engine stepping this run (the numpy engine, or the
        reference engine during a reference run); the integrators call this.
        """
        self.n_evaluations += 1
        F = self._stepper.forces(q, v, t)
        inv, g = self._numpy.inverse_mass(F.shape[1])
        a = F * inv                  # 1/m, 1/m, 1/I per body (0 for fixed bodies and the walls after them)
        a[:2] += g[:2]               # gravity on the free bodies (it exerts no torque)
        return a[:, :self.state.n_bodies]   # (whole rows multiply faster than the (3, n_bodies) slice)

    @property
    def block_rows(self) -> int:
        """Candidate site-site rows per block of the numpy engine's force evaluation (see the class docstring)."""
        return self._numpy.block_rows

    @block_rows.setter
    def block_rows(self, value: int) -> None:
        self._numpy.block_rows = value

    # ================================================================ contacts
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
        try:
            engine = self._choose_engine()
        except GranularError:                         # (engine="compiled" on a scene it cannot run)
            engine = "numpy"
        if engine == "reference":
            from .engine.reference import ReferenceEngine
            return ReferenceEngine().evaluate(self).forces
        if engine == "compiled":
            return self._compiled.forces(self)
        return self._numpy.current_forces()

    def contact_memory(self) -> dict:
        """The committed contact memory as a :data:`~granular.engine.ContactMemory`.

        ``{"site": (keys, history)}`` for grain-grain pairs (keys ``i * n_sites + j``) and one entry
        per wall, by name (keys ``site * n_elements + element``); ``history`` is ``(k, m)`` with
        ``k = law.history_size``. Pairs without memory may be absent or hold zeros.
        """
        self._ensure_ready()
        return self._numpy.memory()

    #: the :class:`~granular.state.State` arrays a :meth:`state_dict` holds
    STATE_ARRAYS = ("q", "v", "mass", "inertia", "fixed", "site_body", "site_offset", "site_radius",
                    "site_material", "site_pos")

    def state_dict(self) -> dict:
        r"""Everything that evolves during a run, as plain arrays, scalars and the contact memory.

        Load it into a simulation built with the same scene objects (law, walls, integrator
        settings; see :mod:`granular.checkpoint`, which writes it to a file) with
        :meth:`load_state_dict`, and the run continues bit-identically on every engine.

        Keys (``n`` = ``n_bodies``, ``s`` = ``n_sites``, ``k`` = ``law.history_size``; copies):

        =====================  =====================  ================================================
        key                    type, shape            meaning [units]
        =====================  =====================  ================================================
        ``q``                  float64 ``(3, n)``     centre of mass ``x, y`` [length], angle [rad]
        ``v``                  float64 ``(3, n)``     velocity ``vx, vy`` [length/time], spin [rad/time]
        ``mass``               float64 ``(n,)``       [mass]
        ``inertia``            float64 ``(n,)``       moment of inertia [mass length^2]
        ``fixed``              bool ``(n,)``          bodies that do not move
        ``site_body``          int64 ``(s,)``         owning body of each site
        ``site_offset``        float64 ``(2, s)``     site centre in the body frame [length]
        ``site_radius``        float64 ``(s,)``       [length]
        ``site_material``      int64 ``(s,)``         material index (see ``MaterialTable``)
        ``site_pos``           float64 ``(2, s)``     world site centres at the last update [length]
        ``t``, ``step``        float, int             time [time], steps taken
        ``body_grain``         int64 ``(n,)``         index of each body's template in :attr:`grains`
        ``n_evaluations``      int                    force evaluations so far
        ``peak_overlap``       float                  :attr:`peak_overlap`
        ``pending_overlap``    float                  :attr:`pending_overlap`
        ``contact_memory``     dict                   :data:`~granular.engine.ContactMemory`:
                                                      ``kind -> (keys (m,) int64, history (k, m))``
        ``integrator``         dict                   the integrator's history: its attributes that
                                                      are arrays or plain scalars (``_owner``: a bool)
        ``ledger``             dict or None           :meth:`EnergyLedger.to_dict
                                                      <granular.ledger.EnergyLedger.to_dict>`
        =====================  =====================  ================================================

        Raises
        ------
        GranularError
            If there are no grains, or they overlap beyond ``overlap_tolerance`` (as :meth:`run`).

        Example
        -------
        >>> import numpy as np
        >>> from granular import Simulation, Disk, FlatWall, LinearSpringDashpot
        >>> def make():
        ...     sim = Simulation(law=LinearSpringDashpot(stiffness=1e4, damping=5.0),
        ...                      walls=[FlatWall((-5.0, 0.0), (5.0, 0.0), name="floor")])
        ...     sim.add_grains(Disk(1.0), [[0.0, 0.6], [0.2, 1.8]])
        ...     return sim
        >>> a, b = make(), make()
        >>> a.run(steps=400)
        >>> d = a.state_dict()
        >>> d["q"].shape, d["step"], sorted(d["contact_memory"])
        ((3, 2), 400, ['floor', 'site'])
        >>> b.load_state_dict(d)
        >>> a.run(steps=300); b.run(steps=300)
        >>> bool(np.array_equal(a.state.q, b.state.q) and np.array_equal(a.state.v, b.state.v))
        True
        """
        self._ensure_ready()           # (the neighbour lists exist, so the memory has its keys)
        st = self.state
        d = {name: np.array(getattr(st, name), copy=True) for name in self.STATE_ARRAYS}
        integ = {}
        for name, val in vars(self.integrator).items():
            if name == "_owner":
                integ[name] = val is not None
            elif isinstance(val, np.ndarray):
                integ[name] = val.copy()
            elif val is None or isinstance(val, (bool, int, float, str)):
                integ[name] = val
        d.update(t=float(st.t), step=int(st.step), body_grain=self.body_grain.copy(),
                 n_evaluations=int(self.n_evaluations), peak_overlap=float(self.peak_overlap),
                 pending_overlap=float(self._max_rel_overlap), contact_memory=self.contact_memory(),
                 integrator=integ, ledger=self.ledger.to_dict())
        return d

    def load_state_dict(self, d: dict) -> None:
        """Make ``d`` (a :meth:`state_dict`, e.g. read back from a checkpoint) the state of this simulation.

        The bodies and sites are replaced (the grain templates :attr:`grains` are not: keep
        ``body_grain`` consistent with them), the engines' lists are rebuilt at the next step
        with the contact memory matched by key, the integrator's history is restored, and the
        initial-overlap check is not repeated (it belongs to the start of a run, not a restart).
        ``ledger`` may be None (the books stay as they are); ``pending_overlap`` and
        ``integrator`` may be absent. See :meth:`state_dict` for the keys and an example.
        """
        from .ledger import EnergyLedger
        st = self.state
        for name in self.STATE_ARRAYS:
            setattr(st, name, np.array(d[name], copy=True))
        st.t, st.step = float(d["t"]), int(d["step"])
        self.body_grain = np.asarray(d["body_grain"], np.int64).copy()
        self.n_evaluations = int(d.get("n_evaluations", 0))
        self.peak_overlap = float(d.get("peak_overlap", 0.0))
        self._max_rel_overlap = float(d.get("pending_overlap", 0.0))
        self._invalidate()             # a new scene for every engine (this resets the integrator too)
        integ = self.integrator
        for name, val in (d.get("integrator") or {}).items():
            if name == "_owner":
                integ._owner = self if val else None
            else:
                setattr(integ, name, val.copy() if isinstance(val, np.ndarray) else val)
        if d.get("ledger") is not None:
            self.ledger = EnergyLedger.from_dict(d["ledger"])
        self._ledger_ke_end = None
        self.load_contact_memory(d["contact_memory"])
        self._checked = True

    def contacts(self) -> list[ContactSet]:
        """The touching contacts at the current state, with their forces (history not advanced)."""
        self._ensure_ready()
        return [ContactSet(k, c, f) for k, c, f in self._numpy.contact_sets()]

    # ================================================================ health
    @property
    def pending_overlap(self) -> float:
        """Largest overlap / smaller radius seen since the last divergence check (:meth:`check_divergence`).

        Engines raise it with :meth:`record_overlap` (or set it, when they run the checks in their
        own loop); each check folds it into :attr:`peak_overlap` and resets it to 0. A checkpoint
        stores it, so a restart between two checks checks the same maximum.
        """
        return self._max_rel_overlap

    @pending_overlap.setter
    def pending_overlap(self, value: float) -> None:
        self._max_rel_overlap = float(value)

    def record_overlap(self, value: float) -> None:
        """Report a relative overlap (overlap / smaller radius) an engine measured: :attr:`pending_overlap` keeps the largest.

        >>> from granular import Simulation
        >>> sim = Simulation()
        >>> sim.record_overlap(0.02); sim.record_overlap(0.01)
        >>> sim.pending_overlap
        0.02
        """
        if value > self._max_rel_overlap:
            self._max_rel_overlap = value

    # ================================================================ running
    def _ensure_ready(self) -> None:
        if self.state.n_bodies == 0:
            raise GranularError("Simulation: there are no grains; add some with add_grains()")
        self._numpy.prepare()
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
            from .checkpoint_file import periodic_save
            checkpoint_every = int(checkpoint_every)
            end_step = self.state.step + int(steps)
        self._ensure_ready()
        self._check_dt(dt)
        tune_allocator_if_requested()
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
            numpy = self._numpy
            if engine == "reference":
                from .engine.reference import ReferenceRun
                self._stepper = ReferenceRun(self)
            stepper = self._stepper
            every = self.check_every
            for k in range(int(steps)):
                if numpy.disks_only is None:          # (an observer may have changed the scene)
                    numpy.prepare()
                # overlaps are measured on the steps that are checked for divergence (and the last)
                stepper.watch_overlap = (st.step + 1) % every == 0 or k == steps - 1
                integ.step(self, dt)
                if trust:
                    integ._trusted = True
                stepper.commit()
                if ledger:
                    self.ledger.accumulate(dt, stepper.ledger_powers())
                st.step += 1
                if st.step % self.check_every == 0 or k == steps - 1:
                    self.check_divergence()
                if checkpoint_every is not None and st.step % checkpoint_every == 0:
                    self.check_divergence()       # never save a diverged state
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
            self._stepper = self._numpy
            self._numpy.watch_overlap = True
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
        r"""Warn once per time step value if ``omega_0 dt`` exceeds the integrator's stability limit.

        The criterion is :meth:`_stable_dt`: over the contacts the scene can have (grain-grain with two
        bodies or more, grain-wall with a wall), each at its own :math:`\omega_0` and damping ratio. A
        single grain on a floor is judged by its wall contact only.
        """
        if getattr(self, "_dt_checked", None) == (dt, id(self.integrator)):
            return
        self._dt_checked = (dt, id(self.integrator))
        if getattr(self.integrator, "stability_limit", None) is None:
            return
        dt_max, kind, w, zeta, limit = self._stable_dt()
        if not kind:
            return
        name = self.integrator.name
        if limit <= 0:
            warnings.warn(f"Simulation: {name} is unstable at any time step for these contacts (damping ratio "
                          f"zeta={zeta:.3g}; its energy grows by about 1 + (omega0 dt)^2 = {1 + (w * dt) ** 2:.4g} "
                          "per step in a contact); use velocity-verlet or symplectic-euler unless you are studying "
                          "this failure", GranularWarning, stacklevel=3)
        elif dt > dt_max:
            who = "two equal grains meeting" if kind == "grain-grain" else "a grain against a wall"
            warnings.warn(f"Simulation: dt={dt:.3g} gives omega0*dt={w * dt:.3g} for the stiffest {kind} contact "
                          f"(omega0={w:.4g}, {who}, damping ratio zeta={zeta:.3g}), beyond "
                          f"{name}'s stability limit {limit:.4g} at that damping (undamped: "
                          f"{self.integrator.stability_limit:.4g}): the run is likely to blow up. Use dt <= "
                          f"{dt_max:.3g} (recommended {self.recommended_dt():.3g})",
                          GranularWarning, stacklevel=3)

    def check_divergence(self) -> None:
        """Raise :class:`~granular.errors.SimulationDiverged` if the run has diverged; else fold the overlap.

        The run loop calls it every ``check_every`` steps (and engines that run steps in their own
        loop, when those checks flag a step). A run has diverged when

        * a body's position or velocity is NaN or infinite;
        * :attr:`pending_overlap` (the largest overlap / smaller radius since the last check)
          exceeds ``max_overlap``;
        * with the energy ledger on, the kinetic (plus elastic) energy grew by more than
          ``runaway_factor`` times all the energy that entered the run.

        The message gives the step, the time step and the recommended one. Otherwise
        :attr:`pending_overlap` is folded into :attr:`peak_overlap` and reset to 0.

        >>> from granular import Simulation, Disk
        >>> sim = Simulation(gravity=(0.0, 0.0))
        >>> _ = sim.add_grains(Disk(1.0), [[0.0, 0.0]])
        >>> sim.record_overlap(0.03)
        >>> sim.check_divergence()
        >>> sim.peak_overlap, sim.pending_overlap
        (0.03, 0.0)
        >>> sim.state.v[0, 0] = float("nan")
        >>> sim.check_divergence()
        Traceback (most recent call last):
        ...
        granular.errors.SimulationDiverged: Simulation diverged by step 0 (t=0): body 0 has a non-finite position or velocity. dt=... while the recommended dt is ... (contact time ..., integrator velocity-verlet); reduce dt or use a stable integrator
        """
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
        overlap = self._max_rel_overlap
        self.peak_overlap = max(self.peak_overlap, self._max_rel_overlap)
        self._max_rel_overlap = 0.0
        if why is not None:
            w = self.contact_frequency()
            rec = self.recommended_dt()
            head = (f"Simulation diverged by step {st.step} (t={st.t:.6g}): {why}. dt={self.dt:.3g} while the "
                    f"recommended dt is {rec:.3g} (contact time {math.pi / w:.3g}, integrator {self.integrator.name})")
            impact = self._impact_diagnosis(overlap) if overlap > self.max_overlap and self.dt <= rec else None
            if impact is not None:
                raise SimulationDiverged(f"{head}. {impact}")
            raise SimulationDiverged(f"{head}; reduce dt or use a stable integrator")

    def _impact_diagnosis(self, overlap: float) -> str | None:
        r"""Why a run at a step below the advice reached ``overlap`` (a fraction of the radius); None if unclear.

        An undamped linear contact hit at approach speed :math:`V` reaches the peak overlap
        :math:`\delta_{max} = V\sqrt{m_c/k} = V/\omega_0` whatever the step, so a soft contact hit fast
        overlaps a large part of the radius :math:`r` (1 mm disks of 1 g at :math:`k = 10^4` N/m dropped from
        60 diameters: :math:`V = 1.1` m/s, :math:`V\sqrt{m/k} = 0.7 r`). :math:`V` is estimated from the state
        at the check, by the energy of the spring: :math:`V^2 pprox v^2 + \omega_0^2\delta^2`, with
        :math:`v` the fastest body's speed now and :math:`\delta` = ``overlap`` :math:`	imes r`;
        :math:`\omega_0` is the softest contact the scene can have (a wall contact when there are walls).
        The message gives the ratio :math:`V/(\omega_0 r)` and the three fixes: stiffer contacts, a lower
        drop (slower impacts) or a larger ``max_overlap``.
        """
        try:
            kinds = self.contact_frequencies()
            kind = "grain-wall" if "grain-wall" in kinds else "grain-grain"
            w, mass, r, mc = self._stiffest_contact(kind == "grain-wall")
        except GranularError:
            return None
        if not (math.isfinite(w) and w > 0 and r > 0):
            return None
        st = self.state
        speeds = np.hypot(st.v[0], st.v[1])
        if hasattr(st, "fixed") and st.fixed is not None and st.fixed.size == speeds.size:
            speeds = np.where(st.fixed, 0.0, speeds)
        v_now = float(np.max(speeds)) if speeds.size else 0.0
        v_impact = math.sqrt(v_now ** 2 + (w * overlap * r) ** 2)
        ratio = v_impact / (w * r)                       # V sqrt(m_c/k) / r for a linear spring
        target = 0.1
        g = float(np.hypot(*self.gravity))
        v_ok = target * w * r
        drop = (f"a lower drop: impacts slower than {target:g} r omega0 = {v_ok:.3g} (a fall of at most "
                f"{v_ok ** 2 / (2 * g):.3g} length units at g = {g:.3g}), e.g. pour from just above the pile"
                if g > 0 else f"slower impacts: approach speeds below {target:g} r omega0 = {v_ok:.3g}")
        allowed = math.ceil(24 * ratio) / 20               # 1.2 x the expected peak, up to the next 0.05
        loosen = (f"or, if overlaps of {ratio:.0%} of r are acceptable for these grains (soft particles), "
                  f"Simulation(max_overlap={allowed:g})" if allowed < 1.0 else
                  f"raising max_overlap does not help here: an overlap of {ratio:.0%} of r is no longer a "
                  "meaningful contact")
        return (f"dt is already below the advice, so the step is not the cause: the contacts are too soft for the "
                f"impact speed. The overlap corresponds to an approach speed V ~ {v_impact:.3g} (fastest body now "
                f"{v_now:.3g}); against the stiffest {kind} contact (omega0 = sqrt(k/m_c) = {w:.4g}, site radius "
                f"r = {r:.3g}), V sqrt(m_c/k) = V/omega0 = {ratio:.2f} r, while max_overlap={self.max_overlap:.0%} "
                f"of r. Fix one of: stiffer contacts (peak overlap ~ k^-1/2 for a linear spring: about "
                f"{(ratio / target) ** 2:.3g} x the stiffness for {target:.0%} of r; then dt follows the advice); "
                f"{drop}; {loosen}")

    # ================================================================ energy ledger
    def _start_ledger(self) -> None:
        """Open the energy ledger at the current state."""
        self._ensure_ready()
        en, et, powers = self._numpy.ledger_start()
        self.ledger.start(self.kinetic_energy(), en, et, powers)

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
        en, et = self._numpy.elastic_energy()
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
