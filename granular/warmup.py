r"""Compile the compiled engine's kernels ahead of time (or load them from Numba's cache), and time it.

Numba compiles a kernel the first time it is called with new argument types, so the first run of a
compiled simulation also compiles (about 10 s on an empty cache, 0.3 s from the cache; the engine
records the seconds of such calls in ``sim.engine_report()["compile_seconds"]``).
:func:`compile_kernels` does it now, on tiny scenes of each kind, so that a benchmark's timed
segments contain no compilation; :data:`COMPILE_SECONDS` and its siblings record what it took.

It lives above the driver (it builds :class:`~granular.Simulation` objects and runs them), so the
engine package never imports the driver: the layers import downward only (*Development:
Architecture* in the docs).
"""

from __future__ import annotations

import time


from .contact_laws import LinearSpringDashpot, MaterialTable, ScalarLaw
from .engine.base import threads_that_run
from .grains import Disk
from .simulation import Simulation
from .walls import FlatWall, RoughWall

__all__ = ["compile_kernels", "COMPILE_SECONDS", "COMPILE_SECONDS_TABLES", "COMPILE_SECONDS_USER",
           "COMPILE_SECONDS_PARALLEL"]


class _WarmUpLaw(ScalarLaw):
    """A frictionless spring-dashpot as a :class:`~granular.contact_laws.ScalarLaw`: compiles a user law's loop."""

    name = "warm-up-spring-dashpot"
    history_size = 1

    def parameters(self):
        """``(k, gamma)``."""
        return (1e4, 5.0)

    @staticmethod
    def kernel(overlap, vn, vt, m_i, m_j, wall, r_eff, h0, h1, dt, p):
        """One contact: ``(f_n, f_n^diss, 0, h0, h1)``."""
        k, gamma = p
        fd = gamma / (1.0 / m_i + 1.0 / m_j) * vn
        return k * overlap + fd, fd, 0.0 * vt, h0, h1


#: seconds the first compilation (or cache load) of the kernels took in this process (None: not yet)
COMPILE_SECONDS: float | None = None


#: seconds the first compilation (or cache load) of the material-table specialisation took (None: not yet)
COMPILE_SECONDS_TABLES: float | None = None


#: seconds the first compilation (or cache load) of the loop of a user law (a ScalarLaw) took (None: not yet)
COMPILE_SECONDS_USER: float | None = None


#: seconds the first compilation (or cache load) of the multi-threaded kernels (:mod:`granular.engine.parallel`)
#: took in this process (None: not yet; only runs with ``threads > 1`` need them)
COMPILE_SECONDS_PARALLEL: float | None = None


def _two_disks(law, rough: bool = False, threads: int | None = None) -> None:
    """Two disks on a flat floor (and a rough left wall when ``rough``) run 2 steps on the compiled engine
    with ``law``: the smallest scene that makes Numba compile (or load) the pieces that scene needs."""
    walls = [FlatWall((-3, 0), (3, 0))] + ([RoughWall((-3, 0), (-3, 3), diameter=0.5)] if rough else [])
    sim = Simulation(law=law, engine="compiled", walls=walls, threads=threads)
    sim.adapt_threads = False                 # (the threads at once: no look at the machine's free cores first)
    sim.add_grains(Disk(1.0), [[0.0, 0.6], [1.2, 0.6]])
    sim.run(steps=2)


def compile_kernels(material_tables: bool = False, user_laws: bool = False, parallel: bool = False) -> float:
    """Compile (or load from Numba's cache) the kernels now; returns the seconds it took.

    The compiled engine's loop is built for the laws of a scene (:mod:`granular.engine.loop_builder`:
    one loop per set of law kernels, compiled once per machine and then loaded from the cache), so
    this compiles the loops of the scenes below: the first call, a
    :class:`~granular.LinearSpringDashpot` scene with both kinds of walls and every part of the
    driver it uses (:data:`COMPILE_SECONDS`). With ``material_tables`` the specialisation for a
    :class:`~granular.MaterialTable` is compiled too (:data:`COMPILE_SECONDS_TABLES`): Numba compiles
    it separately, on the first run that needs it, so that scenes with one law do not pay for it.
    With ``user_laws`` the loop of a :class:`~granular.contact_laws.ScalarLaw` (a spring-dashpot of
    this module) is compiled too (:data:`COMPILE_SECONDS_USER`; a loop like any other: each law class
    of yours gets its own, compiled once per machine). With ``parallel`` the multi-threaded driver of
    ``threads > 1`` (one-law scenes) is compiled too (:data:`COMPILE_SECONDS_PARALLEL`; nothing to do
    when Numba's pool has one thread). A scene with another law compiles its own loop on its first
    run (or loads it from the cache); benchmarks run their own scene once before timing it.

    Example
    -------
    >>> from granular.engine import numba_available
    >>> from granular.warmup import compile_kernels
    >>> seconds = compile_kernels() if numba_available()[0] else 0.0
    >>> seconds >= 0.0
    True
    """
    global COMPILE_SECONDS, COMPILE_SECONDS_TABLES, COMPILE_SECONDS_USER, COMPILE_SECONDS_PARALLEL
    spent = 0.0
    if COMPILE_SECONDS is None:
        t0 = time.perf_counter()
        COMPILE_SECONDS = 0.0                   # (the warm-up run below must not compile again)
        _two_disks(LinearSpringDashpot(stiffness=1e4, damping=5.0), rough=True)
        COMPILE_SECONDS = spent = time.perf_counter() - t0
    if material_tables and COMPILE_SECONDS_TABLES is None:
        t0 = time.perf_counter()
        law = MaterialTable({(0, 0): LinearSpringDashpot(stiffness=1e4, damping=5.0)})
        _two_disks(law)
        COMPILE_SECONDS_TABLES = time.perf_counter() - t0
        spent += COMPILE_SECONDS_TABLES
    if user_laws and COMPILE_SECONDS_USER is None:
        t0 = time.perf_counter()
        COMPILE_SECONDS_USER = 0.0              # (the warm-up run below must not come here again)
        _two_disks(_WarmUpLaw())
        COMPILE_SECONDS_USER = time.perf_counter() - t0
        spent += COMPILE_SECONDS_USER
    if parallel and COMPILE_SECONDS_PARALLEL is None:
        t0 = time.perf_counter()
        COMPILE_SECONDS_PARALLEL = 0.0          # (the warm-up run below must not come here again)
        if threads_that_run(2) > 1:
            _two_disks(LinearSpringDashpot(stiffness=1e4, damping=5.0), rough=True, threads=2)
        COMPILE_SECONDS_PARALLEL = time.perf_counter() - t0
        spent += COMPILE_SECONDS_PARALLEL
    return spent
