"""Keep the C allocator from handing large temporaries back to the OS after every step.

A vectorised step allocates and frees a few dozen arrays of the size of the contact list. glibc
serves blocks above its *mmap threshold* (128 kB at start) with fresh ``mmap`` calls and returns
memory above its *trim threshold* to the kernel on ``free``, so every step of a large scene
page-faults its temporaries back in: about 20 % of the step time for 16 000 disks
(``benchmarks/bench_engine.py``). :func:`tune_allocator` raises both thresholds once per process
(``mallopt``), which keeps freed blocks for reuse; the peak memory is unchanged, the process
simply keeps its peak resident. Set the environment variable ``GRANULAR_MALLOC_TUNING=0`` to
leave the allocator alone. On systems without glibc this does nothing.

Example
-------
>>> from granular._malloc import tune_allocator
>>> tune_allocator() in (True, False)     # True where glibc's mallopt took the settings
True
"""

from __future__ import annotations

import ctypes
import ctypes.util
import os

_DONE: bool | None = None

M_TRIM_THRESHOLD, M_TOP_PAD, M_MMAP_THRESHOLD = -1, -2, -3


def tune_allocator() -> bool:
    """Raise glibc's mmap threshold to 64 MB and its trim threshold to 256 MB (once); True if applied."""
    global _DONE
    if _DONE is not None:
        return _DONE
    _DONE = False
    if os.environ.get("GRANULAR_MALLOC_TUNING", "1") == "0":
        return False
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
