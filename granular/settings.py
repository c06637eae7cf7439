r"""The environment variables ``granular`` reads, all in one place.

Every ``GRANULAR_*`` variable is read here and nowhere else, when the code that uses it asks (a
:class:`~granular.Simulation` being made, a run starting, a figure being saved), never on import;
importing ``granular`` changes nothing in the process. Shell values win over nothing: an argument
in Python (``Simulation(engine=..., threads=...)``) or on the command line always overrides them.

==========================  ==========================================================  ===========
variable                    what it sets                                                default
==========================  ==========================================================  ===========
``GRANULAR_ENGINE``         the engine of simulations that do not name one:             ``auto``
                            ``auto``, ``compiled``, ``numpy`` or ``reference``
``GRANULAR_THREADS``        Numba threads of the compiled engine (a whole number >= 1)  ``1``
``GRANULAR_NO_NUMBA``       any non-empty value: act as if Numba were not installed     unset
                            (``engine="auto"`` runs numpy; CI runs the suite so)
``GRANULAR_MALLOC_TUNING``  ``1``: tune glibc's allocator at the first run;             unset
                            ``0``: never (:mod:`granular._malloc`)
``GRANULAR_FIGURES``        the folder :func:`granular.plotting.save_figure` writes to  ``figures``
``GRANULAR_CACHE``          the folder of the compiled engine's generated loops         see below
                            (:mod:`granular.engine.loop_builder`, :func:`cache_folder`)
==========================  ==========================================================  ===========

The test suite and the tutorials read two more of their own (``GRANULAR_FULL``: physics checks at
full length; ``GRANULAR_FAST``: tutorials in their fast mode); the library never does.

Example
-------
>>> import os
>>> from granular.settings import environment
>>> os.environ["GRANULAR_THREADS"] = " 2 "
>>> environment("GRANULAR_THREADS")
'2'
>>> del os.environ["GRANULAR_THREADS"]
>>> environment("GRANULAR_THREADS")
''
>>> environment("GRANULAR_TREADS")
Traceback (most recent call last):
...
KeyError: 'GRANULAR_TREADS is not a variable granular reads; the variables are GRANULAR_ENGINE, GRANULAR_THREADS, GRANULAR_NO_NUMBA, GRANULAR_MALLOC_TUNING, GRANULAR_FIGURES, GRANULAR_CACHE'
"""

from __future__ import annotations

import os

__all__ = ["ENVIRONMENT", "environment", "override", "available_cores", "cache_folder"]

#: every environment variable the library reads -> what it sets (the table above)
ENVIRONMENT: dict[str, str] = {
    "GRANULAR_ENGINE": "the default engine: auto, compiled, numpy or reference",
    "GRANULAR_THREADS": "Numba threads of the compiled engine, a whole number >= 1",
    "GRANULAR_NO_NUMBA": "any non-empty value: act as if Numba were not installed",
    "GRANULAR_MALLOC_TUNING": "1: tune glibc's allocator at the first run; 0: never",
    "GRANULAR_FIGURES": "the folder save_figure writes figures to",
    "GRANULAR_CACHE": "the folder of the compiled engine's generated loops",
}


#: values set for this process with :func:`override` (they win over the environment)
_OVERRIDES: dict[str, str] = {}


def _known(name: str) -> None:
    if name not in ENVIRONMENT:
        raise KeyError(f"{name} is not a variable granular reads; the variables are {', '.join(ENVIRONMENT)}")


def environment(name: str) -> str:
    """The value of the environment variable ``name`` (one of :data:`ENVIRONMENT`), stripped; ``""`` if unset.

    A value given to :func:`override` in this process comes first. Raises ``KeyError`` for a name the
    library does not read (a typo in the code, caught by the tests).
    """
    _known(name)
    if name in _OVERRIDES:
        return _OVERRIDES[name]
    return os.environ.get(name, "").strip()


def override(name: str, value) -> None:
    """Make :func:`environment` return ``value`` for ``name`` in this process (None: back to the environment).

    The process environment itself is not changed, so child processes do not inherit it. A sweep
    uses it in each worker process to lower ``GRANULAR_THREADS`` so that workers x threads never
    exceed the cores (:func:`granular.experiments.sweep.execute_runs`).

    >>> override("GRANULAR_THREADS", 1); environment("GRANULAR_THREADS")
    '1'
    >>> override("GRANULAR_THREADS", None)
    """
    _known(name)
    if value is None:
        _OVERRIDES.pop(name, None)
    else:
        _OVERRIDES[name] = str(value).strip()


def available_cores() -> int:
    """The CPU cores this process may run on (its affinity mask where the system has one, else ``os.cpu_count()``).

    >>> available_cores() >= 1
    True
    """
    try:
        return max(1, len(os.sched_getaffinity(0)))
    except (AttributeError, OSError):
        return max(1, os.cpu_count() or 1)


def cache_folder() -> str:
    """The folder of the compiled engine's generated loops: ``GRANULAR_CACHE`` if set, else
    ``$XDG_CACHE_HOME/granular/loops`` (``XDG_CACHE_HOME`` defaults to ``~/.cache``, the XDG convention).

    >>> cache_folder().endswith("loops") or bool(environment("GRANULAR_CACHE"))
    True
    """
    own = environment("GRANULAR_CACHE")
    if own:
        return own
    base = os.environ.get("XDG_CACHE_HOME", "").strip() or os.path.join(os.path.expanduser("~"), ".cache")
    return os.path.join(base, "granular", "loops")
