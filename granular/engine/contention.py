r"""Threads that share their cores: the compiled engine falls back to one thread while they do.

A run with ``threads = T`` splits every step into parallel regions; each region ends when its
slowest thread does. When other work holds some of the cores (a second run, a sweep's other
workers, a compile in another terminal) a thread waits for a core at every region, and a thread
that waits *spinning* takes the core from the thread it waits for. Measured on 2 cores
(``benchmarks/oversubscribe.py``, 16 000 disks poured, ``results/oversubscribe.json``): two runs of
2 threads at once took **2.6x** as long as two runs of 1 thread, and one 2-thread run beside a busy
loop 2.5x as long as one thread alone. The threaded kernels give the serial kernels' bits
(:mod:`granular.engine.parallel`), so the engine may change the thread count between chunks of
steps freely, and this guard does it.

**The rule.** After each chunk of steps the engine reports the chunk's wall time :math:`w` and the
CPU time :math:`c` of the whole process (all its threads). Their ratio :math:`c/w` is the number of
cores the run kept busy: about :math:`T` when its threads have their cores (1.7 for 2 threads on
the pour, spin-waits included), about 1 when they share one. A chunk with

.. math:: c / w < 1 + s\,(T - 1), \qquad s = 0.4 \text{ (} \texttt{share} \text{)},

and at least ``min_seconds`` of wall time is *contended*: the next ``backoff_seconds`` run on one
thread; then the threads are tried again. While threaded, the engine returns to the driver at the
guard's next *look* (:meth:`ContentionGuard.horizon`) so that the rule sees chunks. The first look
comes after ``first_look_seconds`` (0.1 s, twice ``min_seconds``: the first chunk that can be judged),
and each chunk that kept its cores doubles the wait up to ``probe_seconds`` (1 s): a run that starts
beside other work leaves its threads within about 0.1 s, and a run that has its cores returns to the
driver about once a second, after a handful of shorter looks. A return costs a few milliseconds
(``threads_compare.py``'s ``call_cost``), under 2 % of the first look and less of every later one.
When a back-off ends the looks start short again. With a fixed 1 s wait a short oversubscribed run
was over before its first verdict: two 2-thread runs of 5 000 steps at once took 1.57x as long as
two 1-thread runs (``benchmarks/results/speed_table_s18``).

Turn it off for one simulation with ``sim.adapt_threads = False`` (the test suite does, so that
its threaded tests run threaded on a busy machine); :meth:`granular.Simulation.engine_report` shows
``threads`` (the last chunk's) beside ``threads_requested`` and counts the contended chunks.

Example
-------
>>> from granular.engine.contention import ContentionGuard
>>> clock = iter([0.0, 0.5, 40.0]).__next__          # a fake clock: the times the guard reads
>>> g = ContentionGuard(clock=clock)
>>> g.observe(threads=2, steps=1000, wall=1.0, cpu=1.05)  # one core's worth for two threads: contended
True
>>> g.threads(2)          # at t = 0.5 s, within the back-off: one thread
1
>>> g.threads(2)          # at t = 40 s: the threads are tried again
2
"""

from __future__ import annotations

import math
import time

__all__ = ["ContentionGuard"]


class ContentionGuard:
    r"""Decide, chunk by chunk, whether a threaded run still gets its cores (see the module's docstring).

    Parameters
    ----------
    probe_seconds : float, default 1.0
        The longest wall time of a threaded chunk between two looks [s] (:meth:`horizon`).
    first_look_seconds : float, default 0.1
        The wall time of the first judged chunk [s]; the wait doubles after each chunk that kept its
        cores, up to ``probe_seconds``, and starts again from here after a back-off.
    backoff_seconds : float, default 30.0
        How long a contended run stays on one thread before it tries its threads again [s].
    min_seconds : float, default 0.05
        Chunks shorter than this [s] are not judged (the clocks' granularity and the call's own cost
        dominate them).
    share : float, default 0.4
        A chunk on ``T`` threads is contended when it kept fewer than :math:`1 + s(T-1)` cores busy.
    clock : callable, default :func:`time.monotonic`
        The wall clock the back-off is measured with (a fake one in tests).

    Attributes
    ----------
    contended_chunks : int
        Chunks judged contended so far.
    step_seconds : float or None
        Wall seconds per step of the last timed chunk.
    look_seconds : float
        The wall time the next threaded chunk is given before the guard looks [s].
    """

    def __init__(self, *, probe_seconds: float = 1.0, backoff_seconds: float = 30.0, min_seconds: float = 0.05,
                 share: float = 0.4, first_look_seconds: float = 0.1, clock=time.monotonic):
        self.probe_seconds = float(probe_seconds)
        self.first_look_seconds = min(float(first_look_seconds), self.probe_seconds)
        self.look_seconds = self.first_look_seconds
        self.backoff_seconds = float(backoff_seconds)
        self.min_seconds = float(min_seconds)
        self.share = float(share)
        self.clock = clock
        self.backoff_until = -math.inf
        self.contended_chunks = 0
        self.step_seconds: float | None = None

    def threads(self, wanted: int) -> int:
        """The threads the next chunk runs on: ``wanted``, or 1 during a back-off.

        >>> ContentionGuard().threads(2)
        2
        """
        if wanted > 1 and self.clock() < self.backoff_until:
            return 1
        return int(wanted)

    def horizon(self, wanted: int) -> int | None:
        """Steps until the engine should return to the driver so the guard can look (None: no need, one thread).

        :attr:`look_seconds` of steps at the last chunk's pace (at least 20; 50 before any chunk was timed).

        >>> g = ContentionGuard()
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
        return max(20, int(self.look_seconds / self.step_seconds))

    def observe(self, *, threads: int, steps: int, wall: float, cpu: float) -> bool:
        r"""Judge one chunk: ``threads`` it ran on, its ``steps``, its ``wall`` and the process's ``cpu`` seconds.

        Returns True when the chunk was contended (and starts a back-off). A serial chunk is never
        judged, but its pace sets :meth:`horizon`.

        >>> g = ContentionGuard(clock=lambda: 0.0)
        >>> g.observe(threads=2, steps=100, wall=0.5, cpu=0.85)     # 1.7 cores busy: the threads have them
        False
        >>> g.observe(threads=2, steps=100, wall=0.01, cpu=0.01)    # too short to judge
        False
        """
        if steps > 0 and wall > 0:
            self.step_seconds = wall / steps
        if threads <= 1 or wall < self.min_seconds:
            return False
        if cpu / wall < 1.0 + self.share * (threads - 1):
            self.contended_chunks += 1
            self.backoff_until = self.clock() + self.backoff_seconds
            self.look_seconds = self.first_look_seconds          # (the threads' next try is looked at soon)
            return True
        self.look_seconds = min(2.0 * self.look_seconds, self.probe_seconds)
        return False
