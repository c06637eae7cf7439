r"""The compiled engine: Numba kernels for the built-in pieces, many time steps per call.

``Simulation(engine="compiled")`` (or ``"auto"``, the default, when every piece of the scene
has a kernel and Numba imports: ``pip install "granular[fast]"``) runs whole chunks of steps in
one compiled call (:func:`granular.engine.kernels.run_steps`): the neighbour list (a cell grid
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
* laws: :class:`~granular.GallasSokolowski`, :class:`~granular.LinearSpringDashpot` and
  :class:`~granular.HertzMindlin` (exactly these classes: a subclass may change the physics, so it
  runs on the numpy engine);
* walls: :class:`~granular.FlatWall`, :class:`~granular.SphereWall` / :class:`~granular.RoughWall`,
  static or moving (:class:`~granular.Rotation`, :class:`~granular.Translation`), removed walls;
* integrator: :class:`~granular.VelocityVerlet`.

Anything else (rolling resistance, material tables, Gear, a
user's law or wall) runs on the numpy engine under ``engine="auto"``; ``engine="compiled"``
refuses it and names the piece. :meth:`granular.Simulation.engine_report` says which engine
ran and why.

Between chunks the engine hands its state back to the simulation through public methods:
the contact memory as a :data:`~granular.engine.ContactMemory`
(:meth:`~granular.Simulation.load_contact_memory`) and the cached acceleration to the
integrator (:meth:`~granular.VelocityVerlet.adopt_acceleration`), so contacts, energies,
checkpoints and the numpy engine all see what the kernels computed, and a checkpoint resumes
bit-identically in either engine.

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

import math
import time

import numpy as np

from ..errors import GranularError
from ..neighbors import remap_history
from .base import Engine, numba_available

__all__ = ["CompiledEngine", "compile_kernels"]

_CHANNELS = ("work_gravity", "work_walls", "normal_dissipation", "tangential_power", "rolling_power")

#: seconds the first compilation (or cache load) of the kernels took in this process (None: not yet)
COMPILE_SECONDS: float | None = None


def compile_kernels() -> float:
    """Compile (or load from Numba's cache) every kernel now; returns the seconds it took.

    The first ``run`` of a compiled simulation does this anyway; benchmarks call it first so
    that no timed segment includes compilation.
    """
    global COMPILE_SECONDS
    if COMPILE_SECONDS is not None:
        return 0.0
    t0 = time.perf_counter()
    COMPILE_SECONDS = 0.0                   # (the warm-up run below must not compile again)
    from granular import Disk, FlatWall, LinearSpringDashpot, RoughWall, Simulation
    sim = Simulation(law=LinearSpringDashpot(stiffness=1e4, damping=5.0), engine="compiled",
                     walls=[FlatWall((-3, 0), (3, 0)), RoughWall((-3, 0), (-3, 3), diameter=0.5)])
    sim.add_grains(Disk(1.0), [[0.0, 0.6], [1.2, 0.6]])
    sim.run(steps=2)
    COMPILE_SECONDS = time.perf_counter() - t0
    return COMPILE_SECONDS


def _law_code(law):
    """``(code, params)`` of a law with a kernel, else ``None``."""
    from ..contact_laws import GallasSokolowski, HertzMindlin, LinearSpringDashpot
    from . import kernels as K
    if type(law) is GallasSokolowski:
        return K.LAW_GALLAS_SOKOLOWSKI, np.array([law.young, law.dissipation, law.shear_dissipation, law.friction,
                                                  float(law.limit_damping), float(law.has_tangential)])
    if type(law) in (LinearSpringDashpot, HertzMindlin):
        code = K.LAW_LINEAR if type(law) is LinearSpringDashpot else K.LAW_HERTZ_MINDLIN
        return code, np.array([law.stiffness, law.damping, law.tangential_stiffness, law.tangential_damping,
                               law.friction, float(law.limit_damping), float(law.has_tangential)])
    return None


def _motion_row(motion) -> np.ndarray:
    """``[pivot_x, pivot_y, rate, v_x, v_y, start, stop]`` of a shipped motion (see ``kernels.place_walls``)."""
    from ..walls import Rotation, Translation
    if isinstance(motion, Rotation):
        return np.array([motion.pivot[0], motion.pivot[1], motion.rate, 0.0, 0.0, motion.start, motion.stop])
    if isinstance(motion, Translation):
        return np.array([0.0, 0.0, 0.0, motion.velocity[0], motion.velocity[1], motion.start, motion.stop])
    return np.array([0.0, 0.0, 0.0, 0.0, 0.0, 0.0, math.inf])       # static


class CompiledEngine(Engine):
    """The Numba engine of one :class:`~granular.Simulation` (made by it on the first compiled run)."""

    name = "compiled"

    def __init__(self):
        self._seen = None            # (scene version, step, t, q copy, v copy) left by the last chunk
        self._scene = None           # scene version the static arrays were made for
        self.x = np.zeros((0, 2))    # site centres (n_sites, 2), the kernels' work array
        #: seconds this engine's first run spent compiling (or loading) the kernels
        self.compile_seconds = 0.0
        #: neighbour-list builds so far
        self.builds = 0

    # ------------------------------------------------------------------ what it can run
    def unsupported(self, sim) -> list[str]:
        """Why this engine cannot run ``sim`` (empty list: it can)."""
        from ..integrators import VelocityVerlet
        from ..walls import FlatWall, Rotation, SphereWall, Static, Translation
        why = []
        ok, version = numba_available()
        if not ok:
            why.append(version)
        if _law_code(sim.law) is None:
            why.append(f"law {type(sim.law).__name__} has no compiled kernel (kernels: GallasSokolowski, "
                       "LinearSpringDashpot, HertzMindlin)")
        if type(sim.integrator) is not VelocityVerlet:
            why.append(f"integrator {sim.integrator.name} has no compiled kernel (kernel: velocity-verlet)")
        for w in sim.walls:
            if not w.active:
                continue
            if type(w).geometry not in (FlatWall.geometry, SphereWall.geometry) or not isinstance(
                    w, (FlatWall, SphereWall)):
                why.append(f"wall {w.name!r} ({type(w).__name__}) has no compiled kernel")
            elif type(w.motion) not in (Static, Rotation, Translation):
                why.append(f"wall {w.name!r} has a motion of type {type(w.motion).__name__} with no compiled "
                           "kernel (kernels: Static, Rotation, Translation)")
        return why

    # ------------------------------------------------------------------ the static arrays
    def _prepare(self, sim) -> None:
        from ..walls import FlatWall
        st = sim.state
        t = st.t
        self.sb = np.ascontiguousarray(st.site_body, dtype=np.int64)
        self.off = np.ascontiguousarray(st.site_offset.T, dtype=np.float64)        # (n_sites, 2)
        self.rad = np.ascontiguousarray(st.site_radius, dtype=np.float64)
        self.rigid = not bool(st.all_offsets_zero)
        spheres, flats = [], []
        for w in sim.walls:
            if w.active:
                (flats if isinstance(w, FlatWall) else spheres).append(w)
        self.spheres, self.flats = spheres, flats
        walls = spheres + flats                  # wall slots: the motions M[w], kinematics WK[w]
        M = np.zeros((len(walls), 7))
        reach = np.zeros(len(walls))
        for w, wall in enumerate(walls):
            M[w] = _motion_row(wall.motion)
            reach[w] = wall.reach()
        self.M, self.reach = M, reach
        self.moving = any(not wall.motion.is_static for wall in walls)
        self.WK = np.zeros((len(walls), 5))
        self.t_build = np.zeros(1)
        c0, er, ew, self.el_off = [], [], [], [0]
        for w, wall in enumerate(spheres):
            c0.append(wall.centers)
            er.append(wall.radii)
            ew.append(np.full(wall.n_elements, w, np.int64))
            self.el_off.append(self.el_off[-1] + wall.n_elements)
        self.C0 = np.ascontiguousarray(np.concatenate(c0)) if c0 else np.zeros((0, 2))   # wall frame, (n_el, 2)
        self.er = np.ascontiguousarray(np.concatenate(er)) if er else np.zeros(0)
        self.e_wall = np.ascontiguousarray(np.concatenate(ew)) if ew else np.zeros(0, np.int64)
        self.E = self.C0.copy()                 # world positions at the last placement
        self.fS = np.ascontiguousarray([w.start for w in flats], dtype=float).reshape(-1, 2)
        self.fD = np.ascontiguousarray([w.end - w.start for w in flats], dtype=float).reshape(-1, 2)
        self.f_wall = np.arange(len(spheres), len(walls), dtype=np.int64)
        self.fA, self.fE = self.fS.copy(), self.fD.copy()
        self._place(t)
        self.x = np.zeros((st.n_sites, 2))
        self._scene = sim.scene_version

    def _place(self, t: float) -> None:
        """The walls' elements and kinematics at time ``t`` (:func:`~granular.engine.kernels.place_walls`)."""
        from . import kernels as K
        K.place_walls(float(t), self.M, self.C0, self.e_wall, self.E, self.fS, self.fD, self.f_wall, self.fA,
                      self.fE, self.WK)

    def _body_arrays(self, sim) -> None:
        """Per-run body constants (gravity, masses and fixed bodies may change between runs)."""
        st = sim.state
        free = (~st.fixed).astype(float)
        self.inv = np.ascontiguousarray(np.column_stack([free / st.mass, free / st.mass, free / st.inertia]))
        self.grav = np.ascontiguousarray(np.column_stack([free * sim.gravity[0], free * sim.gravity[1]]))
        self.weight = np.ascontiguousarray(self.grav * st.mass[:, None])
        self.kin = np.ascontiguousarray(np.column_stack([free * st.mass, free * st.inertia]))
        self.mass = np.ascontiguousarray(st.mass, dtype=np.float64)
        self.fixed = np.ascontiguousarray(st.fixed, dtype=np.bool_)
        self.any_fixed = bool(st.fixed.any())
        self.law, self.lp = _law_code(sim.law)

    # ------------------------------------------------------------------ state in and out
    def _tables(self, ns):
        """For ``"site"`` and each wall: ``(name, rows, keys)``, the rows of the candidate list that are
        that kind's and their :data:`~granular.engine.ContactMemory` keys (sorted, as the rows are)."""
        start, J = self.lists[0], self.lists[1]
        n = int(start[-1])
        i = np.repeat(np.arange(ns, dtype=np.int64), np.diff(start))
        j = J[:n]
        ne = self.E.shape[0]
        rows = np.flatnonzero(j < ns)
        out = [("site", rows, i[rows] * ns + j[rows])]
        for a, w in enumerate(self.spheres):
            lo, hi = ns + self.el_off[a], ns + self.el_off[a + 1]
            rows = np.flatnonzero((j >= lo) & (j < hi))
            out.append((w.name, rows, i[rows] * w.n_elements + (j[rows] - lo)))
        for a, w in enumerate(self.flats):
            rows = np.flatnonzero(j == ns + ne + a)
            out.append((w.name, rows, i[rows]))
        return out

    def _import(self, sim) -> None:
        """Build the list at the current positions and take the memory and acceleration from ``sim``."""
        from . import kernels as K
        st = sim.state
        ns, k = st.n_sites, sim.law.history_size
        self._place(st.t)
        self.t_build[0] = st.t
        K.site_positions(np.ascontiguousarray(st.q.T), self.sb, self.off, self.rigid, self.x)
        empty = (np.zeros(ns + 1, np.int64), np.zeros(0, np.int64), np.zeros((k, 0)))
        self.lists = list(K.build_lists(self.x, self.rad, self.sb, self.fixed, self.any_fixed, float(sim.skin),
                                        self.E, self.er, self.fA, self.fE, *empty))
        self.z0 = self.x.copy()
        if k:
            memory = sim.contact_memory()
            H = self.lists[2]
            for name, rows, keys in self._tables(ns):
                old_keys, old_hist = memory.get(name, (np.zeros(0, np.int64), np.zeros((k, 0))))
                H[:, rows] = remap_history(old_keys, old_hist, keys)
        cached = getattr(sim.integrator, "cached_acceleration", lambda dyn: None)(sim)
        self.a = np.zeros((3, st.n_bodies)) if cached is None else np.array(cached, dtype=float, order="C")
        self.a_valid = cached is not None

    def _export(self, sim) -> None:
        """Hand the contact memory, the acceleration and the counters back to ``sim``."""
        st = sim.state
        H = self.lists[2]
        sim.load_contact_memory({name: (keys, H[:, rows]) for name, rows, keys in self._tables(st.n_sites)})
        if self.a_valid and hasattr(sim.integrator, "adopt_acceleration"):
            sim.integrator.adopt_acceleration(sim, self.a)
        self._seen = (sim.scene_version, st.step, st.t, st.q.copy(), st.v.copy())

    def _current(self, sim) -> bool:
        """Whether the engine's lists and acceleration still describe ``sim`` (nothing changed since the last chunk)."""
        s = self._seen
        st = sim.state
        return (s is not None and s[0] == sim.scene_version and s[1] == st.step and s[2] == st.t
                and s[3].shape == st.q.shape and np.array_equal(s[3], st.q) and np.array_equal(s[4], st.v))

    def prepared_for(self, sim) -> bool:
        """Whether the engine's arrays were made for ``sim``'s scene as it is now."""
        return self._scene == sim.scene_version and self.x.shape[0] == sim.state.n_sites

    def report(self, sim) -> dict:
        """The engine's part of :meth:`granular.Simulation.engine_report`: its list, walls and builds."""
        tables = self._tables(sim.state.n_sites)
        walls = [name for name, _, _ in tables[1:]]
        return {"fused_walls": walls, "generic_walls": [],
                "walls_out_of_reach": [name for name, rows, _ in tables[1:] if rows.size == 0],
                "candidate_rows": int(self.lists[0][-1]), "blocks": 1, "neighbour_builds": int(self.builds)}

    def forces(self, sim) -> np.ndarray:
        """The kernel's contact forces and torques at ``sim``'s current state, ``(3, n_bodies)``; nothing advances.

        What :meth:`granular.Simulation.forces` returns on this engine, so that
        :func:`granular.testing.check_engine` compares the kernel itself with the reference.
        """
        from . import kernels as K
        st = sim.state
        if not self.prepared_for(sim):
            self._prepare(sim)
            self._seen = None
        self._body_arrays(sim)
        if not self._current(sim):
            self._import(sim)
            self._seen = (sim.scene_version, st.step, st.t, st.q.copy(), st.v.copy())
        q, v = np.ascontiguousarray(st.q.T), np.ascontiguousarray(st.v.T)
        self._place(st.t)
        K.site_positions(q, self.sb, self.off, self.rigid, self.x)
        start, J, H = self.lists
        F = np.zeros((st.n_bodies, 3))
        K.forces(q, v, self.x, self.sb, self.rad, self.mass, start, J, H, np.zeros_like(H), self.E, self.er,
                 self.e_wall, self.fA, self.fE, self.f_wall, self.WK, self.law, self.lp, float(sim.dt), F, False,
                 np.empty((0, 11)), np.empty(0, np.int64), np.empty(0, np.int64))
        return np.ascontiguousarray(F.T)

    # ------------------------------------------------------------------ running
    def run(self, sim, steps: int, *, checkpoint_every=None, checkpoint_path=None, end_step=None, bar=None) -> None:
        """Advance ``sim`` by ``steps`` steps: chunks of compiled steps between the Python events."""
        from . import kernels as K
        st = sim.state
        if COMPILE_SECONDS is None:
            self.compile_seconds = compile_kernels()
        if not self.prepared_for(sim):
            self._prepare(sim)
            self._seen = None
        self._body_arrays(sim)
        if not self._current(sim):
            self._import(sim)
        if not (st.q.flags.c_contiguous and st.v.flags.c_contiguous):
            st.q, st.v = np.ascontiguousarray(st.q), np.ascontiguousarray(st.v)
        dt = float(sim.dt)
        led = sim.ledger if sim.energy_ledger and sim.ledger.started else None
        left = int(steps)
        progress_chunk = max(1, left // 100) if bar is not None else left
        counters = np.zeros(2, np.int64)
        while left > 0:
            n = min(left, progress_chunk)
            for _, every in sim.observers:
                n = min(n, every - st.step % every)
            if checkpoint_every is not None:
                n = min(n, checkpoint_every - st.step % checkpoint_every)
            if led is not None:
                integ = np.array([led.integrals[c] for c in _CHANNELS])
                prev = led.last_powers
                prev = np.full(5, np.nan) if prev is None else np.array([prev[c] for c in _CHANNELS])
                runaway = np.array([led.start_energy(), led.added, sim.runaway_factor])
            else:
                integ, prev, runaway = np.zeros(5), np.full(5, np.nan), np.zeros(3)
            acc = np.array([sim.pending_overlap, sim.peak_overlap])
            counters[:] = 0
            out = K.run_steps(n, dt, float(st.t), int(st.step), int(sim.check_every), n == left, st.q, st.v, self.a,
                              self.a_valid, self.inv, self.grav, self.weight, self.kin, self.sb, self.off, self.rigid,
                              self.rad, self.fixed, self.any_fixed, float(sim.skin), self.x, self.z0, self.mass,
                              *self.lists, self.C0, self.e_wall, self.E, self.er, self.fS, self.fD, self.f_wall,
                              self.fA, self.fE, self.M, self.reach, self.moving, self.WK, self.t_build,
                              self.law, self.lp,
                              led is not None, integ, prev, runaway, float(sim.max_overlap), acc, counters)
            status, done, t = int(out[0]), int(out[1]), float(out[2])
            self.lists = list(out[3:])
            self.a_valid = True
            st.t = t
            st.step += done
            left -= done
            sim.n_evaluations += int(counters[1])
            self.builds += int(counters[0])
            sim.pending_overlap, sim.peak_overlap = float(acc[0]), float(acc[1])
            if led is not None:
                led.integrals.update({c: float(integ[a]) for a, c in enumerate(_CHANNELS)})
                led.last_powers = {c: float(prev[a]) for a, c in enumerate(_CHANNELS)}
            if bar is not None:
                bar.update(done)
            due_ck = checkpoint_every is not None and st.step % checkpoint_every == 0
            due_obs = [obs for obs, every in sim.observers if st.step % every == 0]
            if status != K.DONE or due_ck or due_obs:
                self._export(sim)
            if status != K.DONE:
                sim.check_divergence()           # raises SimulationDiverged (a runaway candidate may pass)
            if due_ck:
                from ..checkpoint_file import periodic_save
                sim.check_divergence()
                st.update_sites()
                periodic_save(sim, checkpoint_path, end_step, checkpoint_every)
            if due_obs:
                st.update_sites()
                for obs in due_obs:
                    obs(sim)
                if not self._current(sim):     # an observer changed the scene or the state
                    if not self.prepared_for(sim):
                        self._prepare(sim)
                    self._body_arrays(sim)
                    self._import(sim)
        self._export(sim)
