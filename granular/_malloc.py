"""Opt-in: keep the C allocator from handing large temporaries back to the OS after every step.

What it does
------------
A vectorised step allocates and frees a few dozen arrays of the size of the contact list. glibc
serves blocks above its *mmap threshold* (128 kB at start) with fresh ``mmap`` calls and returns
memory above its *trim threshold* to the kernel on ``free``, so every step of a large scene
page-faults its temporaries back in: about 20 % of the step time for 16 000 disks
(``benchmarks/bench_engine.py``). :func:`tune_allocator` raises the mmap threshold to 64 MB, the
trim threshold to 256 MB and the top pad to 16 MB (glibc's ``mallopt``), once per process, so freed
blocks are kept for reuse. The peak memory is unchanged; the process simply keeps its peak resident.

Why it is off by default
------------------------
``mallopt`` changes the allocator of the *whole process*, not just granular's arrays: every other
library in the same Python (a notebook kernel, a web server, a test runner) then keeps up to
256 MB of freed memory resident, and the change cannot be undone. A library must not do that
behind its caller's back, so :meth:`granular.Simulation.run` applies it only when asked:

* call ``granular.tune_allocator()`` once (a script, a benchmark), or
* set the environment variable ``GRANULAR_MALLOC_TUNING=1`` before the first ``run``.

``GRANULAR_MALLOC_TUNING=0`` (or unset) leaves the allocator alone, and also makes
:func:`tune_allocator` a no-op. On systems without glibc it does nothing and returns False.
``Simulation.engine_report()["allocator_tuned"]`` says whether it is in effect.

Example
-------
>>> from granular import tune_allocator
>>> tune_allocator() in (True, False)     # True where glibc's mallopt took the settings
True
"""

from __future__ import annotations

import ctypes
import ctypes.util

from .settings import environment

_DONE: bool | None = None

M_TRIM_THRESHOLD, M_TOP_PAD, M_MMAP_THRESHOLD = -1, -2, -3

ENV = "GRANULAR_MALLOC_TUNING"


def tune_allocator() -> bool:
    """Raise glibc's mmap threshold to 64 MB and its trim threshold to 256 MB, process-wide (once).

    Returns True if glibc took the settings, False otherwise (no glibc, or
    ``GRANULAR_MALLOC_TUNING=0``). Off by default: see the module docstring for why; call this
    yourself to get the speed-up (about 20 % per step on 16 000 disks).
    """
    global _DONE
    if _DONE is not None:
        return _DONE
    if environment(ENV) == "0":
        return False
    _DONE = False
    try:
        libc = ctypes.CDLL(ctypes.util.find_library("c") or "libc.so.6")
        mallopt = libc.mallopt
    except (OSError, AttributeError):
        return False
    ok = mallopt(M_MMAP_THRESHOLD, 64 << 20) == 1
    ok &= mallopt(M_TRIM_THRESHOLD, 256 << 20) == 1
    ok &= mallopt(M_TOP_PAD, 16 << 20) == 1
    _DONE = bool(ok)
    return _DONE


def tune_allocator_if_requested() -> bool:
    """What ``Simulation.run`` calls: tune only if ``GRANULAR_MALLOC_TUNING=1``; True if tuned."""
    if _DONE is not None:
        return _DONE
    if environment(ENV) == "1":
        return tune_allocator()
    return False


def allocator_tuned() -> bool:
    """True if :func:`tune_allocator` has been applied in this process."""
    return bool(_DONE)
