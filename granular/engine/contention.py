r"""Threads that share their cores: the compiled engine runs on one thread while they would.

A run with ``threads = T`` splits every step into parallel regions; each region ends when its
slowest thread does. When other work holds some of the cores (a second run, a sweep's other
workers, a compile in another terminal) a thread waits for a core at every region, and a thread
that waits *spinning* takes the core from the thread it waits for. Measured on 2 cores
(``benchmarks/oversubscribe.py``, 16 000 disks poured): two runs of 2 threads at once took **2.6x** as
long as two runs of 1 thread, and one 2-thread run beside a busy loop 2.5x as long as one thread alone;
a 2-thread step of the pour that takes 0.2 ms on free cores took 4-7 ms while the cores were shared.
The threaded kernels give the serial kernels' bits (:mod:`granular.engine.parallel`), so the engine
may change the thread count between chunks of steps freely, and this guard decides it, chunk by chunk.

**Look before the threads start.** Where the machine says how long its cores were idle (Linux:
:func:`machine_idle_seconds`, from ``/proc/stat``), a run that wants ``T`` threads starts on one, and
the engine reports each serial chunk's wall time :math:`w` and the machine's idle core-seconds
:math:`i` during it. The threads start after a chunk that saw

.. math:: i / w \ge f\,(T - 1), \qquad f = 0.6 \text{ (} \texttt{free\_share} \text{)},

free cores, the ``T - 1`` cores the other threads need (the run itself holds one). A run beside
other work never starts its threads, so it never pays the shared cores' price; a run alone starts
them after its first look, about ``first_look_seconds`` (0.1 s) of serial steps. A look that finds
too few free cores is repeated after twice the wait (up to ``probe_seconds``).

**Watch while they run.** After each threaded chunk the engine reports its wall time :math:`w` and
the CPU time :math:`c` of the whole process (all its threads). Their ratio :math:`c/w` is the number
of cores the run kept busy: about :math:`T` when its threads have their cores (1.7 for 2 threads on
the pour, spin-waits included), about 1 when they share one. A chunk with

.. math:: c / w < 1 + s\,(T - 1), \qquad s = 0.4 \text{ (} \texttt{share} \text{)},

is *contended*: the next ``backoff_seconds`` (30 s) run on one thread, then the engine looks again
before the threads restart. This rule catches what the look cannot see: work that starts after the
threads did, and machines whose idle time is not the run's (a container's ``/proc/stat`` counts the
host's cores). Where the idle time is unknown (no ``/proc/stat``) the threads start at once and this
rule alone guards them.

The engine returns to the driver at the guard's next look (:meth:`ContentionGuard.horizon`):
``first_look_seconds`` after the start, then twice as long after each chunk that kept its cores, up to
``probe_seconds`` (1 s). A return costs a few milliseconds (``threads_compare.py``'s ``call_cost``),
under 2 % of the first look and less of every later one. Chunks shorter than ``min_seconds`` are not
judged. With threads started at once and a fixed 1 s wait, two 2-thread runs of 5 000 steps at once
took 1.57x as long as two 1-thread runs (``benchmarks/results/speed_table_s18``): the runs were over
before their first verdict.

Turn it off for one simulation with ``sim.adapt_threads = False`` (the test suite does, so that
its threaded tests run threaded on a busy machine); :meth:`granular.Simulation.engine_report` shows
``threads`` (the last chunk's) beside ``threads_requested`` and counts the verdicts against the threads.

Example
-------
>>> from granular.engine.contention import ContentionGuard
>>> idle = iter([0.0]).__next__                        # a machine that says how idle its cores were
>>> g = ContentionGuard(clock=lambda: 0.0, idle_clock=idle)
>>> g.threads(2)                                       # before any look: one thread
1
>>> g.observe(threads=1, wanted=2, steps=500, wall=0.1, cpu=0.1, idle=0.095)   # 0.95 cores idle meanwhile
False
>>> g.threads(2)                                       # a free core for the second thread
2
>>> g.observe(threads=2, steps=1000, wall=1.0, cpu=1.05)  # one core's worth for two threads: contended
True
>>> g.threads(2)                                       # back on one thread
1
"""

from __future__ import annotations

import math
import os
import time

__all__ = ["ContentionGuard", "machine_idle_seconds"]


def machine_idle_seconds() -> float | None:
    """The machine's idle core-seconds since it booted (every core's idle and I/O-wait time), or None where unknown.

    Read from the first line of Linux's ``/proc/stat`` (its 4th and 5th numbers, in ticks of
    ``os.sysconf("SC_CLK_TCK")``, usually 100 a second); None on systems without it. The difference of
    two readings over a wall time :math:`w` divided by :math:`w` is the number of cores that were idle
    meanwhile, to about one tick per core (10 ms).

    >>> s = machine_idle_seconds()
    >>> s is None or s >= 0.0
    True
    """
    try:
        with open("/proc/stat", "rb") as f:
            fields = f.readline().split()
        return (int(fields[4]) + int(fields[5])) / os.sysconf("SC_CLK_TCK")
    except (OSError, ValueError, IndexError):
        return None


class ContentionGuard:
    r"""Decide, chunk by chunk, whether a threaded run gets its cores (see the module's docstring).

    Parameters
    ----------
    probe_seconds : float, default 1.0
        The longest wall time of a chunk between two looks [s] (:meth:`horizon`).
    first_look_seconds : float, default 0.1
        The wall time of the first judged chunk [s]; the wait doubles after each threaded chunk that
        kept its cores (and after each look that found too few free cores), up to ``probe_seconds``,
        and starts again from here after a back-off.
    backoff_seconds : float, default 30.0
        How long a contended run stays on one thread before it looks again [s].
    min_seconds : float, default 0.05
        Chunks shorter than this [s] are not judged (the clocks' granularity and the call's own cost
        dominate them).
    share : float, default 0.4
        A chunk on ``T`` threads is contended when it kept fewer than :math:`1 + s(T-1)` cores busy.
    free_share : float, default 0.6
        The threads start after a serial chunk that saw at least :math:`f(T-1)` idle cores.
    clock : callable, default :func:`time.monotonic`
        The wall clock the back-off is measured with (a fake one in tests).
    idle_clock : callable or None, default :func:`machine_idle_seconds`
        The machine's idle core-seconds (None, or a callable returning None: unknown, no look).

    Attributes
    ----------
    contended_chunks : int
        Verdicts against the threads so far: contended threaded chunks and looks that found too few
        free cores.
    step_seconds : float or None
        Wall seconds per step of the last timed chunk.
    look_seconds : float
        The wall time the next chunk is given before the guard looks [s].
    free_cores : float or None
        The idle cores the last look saw (None: no look since the start or the last back-off).
    """

    def __init__(self, *, probe_seconds: float = 1.0, backoff_seconds: float = 30.0, min_seconds: float = 0.05,
                 share: float = 0.4, first_look_seconds: float = 0.1, free_share: float = 0.6,
                 clock=time.monotonic, idle_clock=machine_idle_seconds):
        self.probe_seconds = float(probe_seconds)
        self.first_look_seconds = min(float(first_look_seconds), self.probe_seconds)
        self.look_seconds = self.first_look_seconds
        self.backoff_seconds = float(backoff_seconds)
        self.min_seconds = float(min_seconds)
        self.share = float(share)
        self.free_share = float(free_share)
        self.clock = clock
        self.idle_clock = idle_clock
        self.looks = idle_clock is not None and idle_clock() is not None      # (the machine says)
        self.backoff_until = -math.inf
        self.contended_chunks = 0
        self.step_seconds: float | None = None
        self.free_cores: float | None = None

    def idle(self) -> float | None:
        """The machine's idle core-seconds now (:attr:`idle_clock`), or None when the guard does not look.

        The engine reads it before and after each chunk and passes the difference to :meth:`observe`.
        """
        return self.idle_clock() if self.looks else None

    def threads(self, wanted: int) -> int:
        """The threads the next chunk runs on: ``wanted``, or 1 during a back-off or until a look saw free cores.

        >>> ContentionGuard(idle_clock=None).threads(2)      # (a machine that does not say: at once)
        2
        """
        if wanted <= 1:
            return int(wanted)
        if self.clock() < self.backoff_until:
            return 1
        if self.looks and (self.free_cores is None or self.free_cores < self.free_share * (wanted - 1)):
            return 1
        return int(wanted)

    def horizon(self, wanted: int) -> int | None:
        """Steps until the engine should return to the driver so the guard can look (None: no need, one thread).

        :attr:`look_seconds` of steps at the last chunk's pace (at least 20; 50 before any chunk was
        timed); ``probe_seconds`` of them during a back-off.

        >>> g = ContentionGuard(idle_clock=None)
        >>> g.horizon(1) is None, g.horizon(2)
        (True, 50)
        >>> g.observe(threads=2, steps=50, wall=0.01, cpu=0.019)   # 0.2 ms a step (too short to judge)
        False
        >>> g.horizon(2)                                          # the first look: 0.1 s of steps
        500
        """
        if wanted <= 1:
            return None
        if not self.step_seconds:
            return 50
        wait = self.probe_seconds if self.clock() < self.backoff_until else self.look_seconds
        return max(20, int(wait / self.step_seconds))

    def observe(self, *, threads: int, steps: int, wall: float, cpu: float, idle: float | None = None,
                wanted: int | None = None) -> bool:
        r"""Judge one chunk: the ``threads`` it ran on, its ``steps``, ``wall`` and the process's ``cpu`` seconds.

        ``idle`` is the machine's idle core-seconds during the chunk (None: unknown) and ``wanted``
        the threads the run asked for (default ``threads``). Returns True for a verdict against the
        threads: a contended threaded chunk (which starts a back-off), or a serial look, by a run
        that wants more threads, that saw fewer than ``free_share * (wanted - 1)`` idle cores.

        >>> g = ContentionGuard(clock=lambda: 0.0, idle_clock=None)
        >>> g.observe(threads=2, steps=100, wall=0.5, cpu=0.85)     # 1.7 cores busy: the threads have them
        False
        >>> g.observe(threads=2, steps=100, wall=0.01, cpu=0.01)    # too short to judge
        False
        """
        wanted = threads if wanted is None else int(wanted)
        if steps > 0 and wall > 0:
            self.step_seconds = wall / steps
        if wall < self.min_seconds:
            return False
        if threads <= 1:
            if idle is None or wanted <= 1:
                return False
            self.free_cores = idle / wall
            if self.free_cores < self.free_share * (wanted - 1):
                self.look_seconds = min(2.0 * self.look_seconds, self.probe_seconds)
                self.contended_chunks += 1
                return True
            self.look_seconds = self.first_look_seconds              # (the threads' first chunk is looked at soon)
            return False
        if cpu / wall < 1.0 + self.share * (threads - 1):
            self.contended_chunks += 1
            self.backoff_until = self.clock() + self.backoff_seconds
            self.look_seconds = self.first_look_seconds              # (the look after the back-off comes soon)
            self.free_cores = None
            return True
        self.look_seconds = min(2.0 * self.look_seconds, self.probe_seconds)
        return False
