r"""Numba's on-disk cache of the engine's kernels, keyed by the sources they depend on, not only their own file.

With ``cache=True`` Numba keeps a function's machine code in ``__pycache__`` (an index file per function,
``name-line.pyXY.nbi``, and the code) and reuses it in later processes. The index holds a *stamp* of the
function's own source file (numba 0.68: a SHA-256 of the file; earlier versions: its mtime and size), and
an index whose stamp differs from the file's is ignored: the function is compiled again. Only its *own*
file: but a compiled function holds the code of every compiled function it calls (Numba links the
callees' code into the caller's; ``inline="always"`` callees are even merged into its body). So when
:mod:`granular.engine.grid` changes and :mod:`granular.engine.kernels` does not, the kernels that call
the grid would be loaded from the cache with the grid's *old* code, and likewise
:mod:`granular.engine.parallel` after a change in kernels or grid. (The generated contact loops of
:mod:`granular.engine.loop_builder` are safe: their file name is a digest of the loop template and of these
modules.)

:func:`key_caches` closes that hole for a module of the engine. Called at the end of the module, with its
``globals()``, it finds the modules of ``granular`` whose compiled functions the module uses (a compiled
function imported from another module, or a module imported whole, as ``from . import kernels``), and
theirs in turn (:func:`cache_dependencies`), and makes the stamp of each ``cache=True`` function of the
module the pair ``(own stamp, digest)``, the digest a SHA-256 of the dependencies' source files
(:func:`dependency_digest`). A change to a dependency changes the digest, so the index written before it
no longer matches and the function compiles again (and writes the new stamp). Nothing else changes: the
cache files, their folder and every other package's functions are Numba's as before (only these
dispatchers' own cache objects are touched).

It reaches into Numba's internals (``dispatcher._cache._cache_file._source_stamp``, an attribute of
``numba.core.caching.IndexDataCacheFile``). If a Numba version lays them out otherwise, the function's
disk cache is switched off instead (``numba.core.caching.NullCache``; if even that is missing, it is left
as it is): slower first calls in each process, never stale code, never an error.
``tests/test_numba_cache.py`` checks the stamps and, in a copy of the package, that an edited dependency
makes the cache miss.

>>> from granular.engine import numba_available
>>> if numba_available()[0]:
...     from granular.engine import parallel
...     print(cache_dependencies(parallel.__dict__))
... else:
...     print(['granular.engine.grid', 'granular.engine.kernels'])
['granular.engine.grid', 'granular.engine.kernels']
"""

from __future__ import annotations

import hashlib
import sys
import types

__all__ = ["cache_dependencies", "dependency_digest", "key_caches"]

_PACKAGE = "granular."


def _is_dispatcher(obj) -> bool:
    """Whether ``obj`` is a Numba dispatcher (an ``@njit`` function): it has the compiled function's ``py_func``."""
    return hasattr(obj, "py_func") and hasattr(obj, "_cache") and callable(obj)


def _direct_dependencies(namespace: dict) -> set[str]:
    """The other ``granular`` modules whose compiled functions the module of ``namespace`` can call."""
    own = namespace.get("__name__", "")
    out = set()
    for obj in list(namespace.values()):
        if _is_dispatcher(obj):
            name = getattr(obj.py_func, "__module__", "") or ""
        elif isinstance(obj, types.ModuleType):
            name = obj.__name__
            if not any(_is_dispatcher(v) for v in vars(obj).values()):
                continue
        else:
            continue
        if name.startswith(_PACKAGE) and name != own:
            out.add(name)
    return out


def cache_dependencies(namespace: dict) -> list[str]:
    """The ``granular`` modules (sorted names) whose compiled code the module of ``namespace`` (its ``globals()``) may
    hold: those whose compiled functions it imports, or that it imports whole, and theirs in turn.

    A module is looked up in ``sys.modules`` (it is imported: the module imported it). The module itself is not
    listed (its own file is in Numba's stamp already).
    """
    own = namespace.get("__name__", "")
    seen: set[str] = set()
    todo = sorted(_direct_dependencies(namespace))
    while todo:
        name = todo.pop()
        if name in seen or name == own:
            continue
        seen.add(name)
        mod = sys.modules.get(name)
        if mod is not None:
            todo.extend(sorted(_direct_dependencies(vars(mod)) - seen))
    return sorted(seen)


def dependency_digest(names) -> str:
    """A SHA-256 (hex) of the source files of the modules ``names`` (their names and bytes, in sorted order).

    >>> dependency_digest([]) == dependency_digest(())
    True
    """
    h = hashlib.sha256()
    for name in sorted(names):
        mod = sys.modules.get(name)
        path = getattr(mod, "__file__", None)
        h.update(name.encode() + b"\0")
        if path:
            with open(path, "rb") as f:
                h.update(f.read())
        h.update(b"\0")
    return h.hexdigest()


def key_caches(namespace: dict) -> dict:
    """Key the disk cache of every ``cache=True`` function defined in the module of ``namespace`` (its ``globals()``,
    called at the module's end) by the sources it depends on (see the module's text).

    Returns ``{function name: "keyed" | "uncached"}`` for the functions it touched (empty when the module
    depends on no other module of ``granular``): "keyed" when the stamp now holds the dependencies' digest,
    "uncached" when Numba's internals were not where expected and the function's disk cache was switched
    off instead, "unkeyed" if even that was not possible (Numba's own stamp left).
    """
    names = cache_dependencies(namespace)
    if not names:
        return {}
    digest = dependency_digest(names)
    own = namespace.get("__name__", "")
    done = {}
    for key, obj in list(namespace.items()):
        if not _is_dispatcher(obj) or getattr(obj.py_func, "__module__", None) != own:
            continue
        cache = obj._cache
        if type(cache).__name__ == "NullCache":      # (cache=False: nothing on disk)
            continue
        try:
            files = cache._cache_file
            stamp = files._source_stamp
            if isinstance(stamp, tuple) and len(stamp) == 3 and stamp[0] == "granular-deps":
                stamp = stamp[1]                        # (keyed already: a module run twice)
            files._source_stamp = ("granular-deps", stamp, digest)
            done[key] = "keyed"
        except AttributeError:
            try:
                from numba.core.caching import NullCache
                obj._cache = NullCache()
                done[key] = "uncached"
            except (ImportError, AttributeError, TypeError):   # (nothing safer left to do: Numba's own stamp)
                done[key] = "unkeyed"
    return done
