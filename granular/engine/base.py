r"""The :class:`Engine` contract, the contact-memory table engines exchange, and how an engine is chosen.

One pipeline, several engines (as OpenMM has a Reference platform and fast ones): every engine
computes the same physics from the same plug-ins (grains, :class:`~granular.contact_laws.ContactLaw`,
:class:`~granular.walls.Wall`, :class:`~granular.integrators.base.Integrator`) and is checked
against the textbook ``"reference"`` engine by :func:`granular.testing.check_engine`.

=============  ==============================================================================
engine         what it is
=============  ==============================================================================
``reference``  the textbook step, plain NumPy, every plug-in through its public contract
               (:mod:`granular.engine.reference`); the oracle the others are checked against
``numpy``      the vectorised engine for any Python plug-in (a student's own law runs fast;
               :mod:`granular.engine.numpy`)
``compiled``   Numba kernels for the built-in grains, laws, walls and integrators, many steps
               per call (:mod:`granular.engine.compiled`; ``pip install "granular[fast]"``)
``auto``       ``compiled`` when Numba imports and every piece of the scene has a kernel,
               else ``numpy`` (the default)
=============  ==============================================================================

The environment variable ``GRANULAR_ENGINE`` sets the default for a whole process (a notebook,
a sweep, a CI job), as ``NUMBA_DISABLE_JIT`` does for Numba; ``Simulation(engine=...)`` overrides it.

Contact memory
--------------
Engines store a law's per-contact memory (a tangential spring, ...) in their own layout, but
exchange it as a :data:`ContactMemory`: for each kind of contact (``"site"`` for grain-grain
pairs, else the wall's name) a pair ``(keys, history)`` of sorted ``int64`` keys ``(m,)`` and the
memory ``(k, m)``. Keys are ``i * n_sites + j`` (``i < j``) for site pairs and
``site * wall.n_elements + element`` for walls, the keys :mod:`granular.checkpoint` writes, so a
checkpoint written by one engine resumes in another.

Example
-------
>>> from granular.engine import resolve_engine_name
>>> resolve_engine_name("numpy")
'numpy'
>>> resolve_engine_name("warp")
Traceback (most recent call last):
...
granular.errors.GranularError: Simulation: engine must be one of 'auto', 'compiled', 'numpy', 'reference', got 'warp'; pass e.g. engine='auto' (or set GRANULAR_ENGINE)
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from functools import lru_cache

import numpy as np

from ..errors import GranularError
from ..settings import environment

__all__ = ["Engine", "ContactMemory", "ENGINE_NAMES", "resolve_engine_name", "default_engine_name",
           "numba_available", "resolve_threads", "default_threads", "threads_that_run"]

#: the engines ``Simulation(engine=...)`` accepts
ENGINE_NAMES = ("auto", "compiled", "numpy", "reference")

#: kind -> (keys (m,) int64 sorted, history (k, m) float64); see the module docstring
ContactMemory = dict


def numba_available() -> tuple[bool, str]:
    """``(True, version)`` if Numba imports, else ``(False, why)`` (for ``engine="auto"`` and reports).

    >>> ok, why = numba_available()
    >>> isinstance(ok, bool) and isinstance(why, str)
    True
    """
    if environment("GRANULAR_NO_NUMBA"):
        return False, "GRANULAR_NO_NUMBA is set"
    return _numba_import()


@lru_cache(maxsize=1)
def _numba_import() -> tuple[bool, str]:
    """Try ``import numba`` once per process (the answer cannot change while the process runs)."""
    try:
        import numba
    except Exception as err:            # ImportError, or a broken install
        return False, f"numba does not import ({type(err).__name__}: {err}); pip install \"granular[fast]\""
    return True, str(numba.__version__)


def default_engine_name() -> str:
    """The process-wide default engine: ``$GRANULAR_ENGINE`` if set, else ``"auto"``."""
    return resolve_engine_name(environment("GRANULAR_ENGINE") or "auto", source="GRANULAR_ENGINE")


def resolve_engine_name(name, source: str = "Simulation") -> str:
    """Check an engine name (``None``: the process default) and return it in canonical form."""
    if name is None:
        return default_engine_name()
    if not isinstance(name, str) or name.strip().lower() not in ENGINE_NAMES:
        choices = ", ".join(repr(n) for n in ENGINE_NAMES)
        what = "engine" if source == "Simulation" else f"{source}"
        raise GranularError(f"{source}: {what} must be one of {choices}, got {name!r}; pass e.g. "
                            "engine='auto' (or set GRANULAR_ENGINE)")
    return name.strip().lower()


def default_threads() -> int:
    """The process-wide default thread count of the compiled engine: ``$GRANULAR_THREADS`` if set, else 1.

    >>> from granular.settings import environment
    >>> default_threads() == resolve_threads(environment("GRANULAR_THREADS") or 1, source="GRANULAR_THREADS")
    True
    """
    return resolve_threads(environment("GRANULAR_THREADS") or 1, source="GRANULAR_THREADS")


def resolve_threads(threads, source: str = "Simulation") -> int:
    """Check a thread count for the compiled engine (``None``: the process default) and return it as an int.

    ``threads`` must be a whole number >= 1 (an int, or from the environment a string of digits).
    1 runs the serial kernels (:mod:`granular.engine.kernels`); more runs the multi-threaded ones
    (:mod:`granular.engine.parallel`), whose results are bit-identical to the serial ones. More
    threads than Numba's pool holds run as many as it holds (:func:`threads_that_run`).

    Example
    -------
    >>> resolve_threads(2)
    2
    >>> resolve_threads(0)
    Traceback (most recent call last):
    ...
    granular.errors.GranularError: Simulation: threads must be a whole number >= 1 (Numba threads of the compiled engine), got 0; pass e.g. threads=2 (or set GRANULAR_THREADS=2), or threads=1 for the serial kernels
    """
    if threads is None:
        return default_threads()
    value = threads
    if isinstance(threads, str) and threads.strip().isdigit():
        value = int(threads.strip())
    if isinstance(value, bool) or not isinstance(value, (int, np.integer)) or value < 1:
        what = "threads" if source == "Simulation" else source
        raise GranularError(f"{source}: {what} must be a whole number >= 1 (Numba threads of the compiled engine), "
                            f"got {threads!r}; pass e.g. threads=2 (or set GRANULAR_THREADS=2), or threads=1 for "
                            "the serial kernels")
    return int(value)


def threads_that_run(threads: int) -> int:
    """How many threads a run asking for ``threads`` gets: at most ``numba.config.NUMBA_NUM_THREADS``.

    Numba's thread pool has ``NUMBA_NUM_THREADS`` threads (default: the number of CPU cores; set
    the environment variable before Numba is imported to change it), and ``numba.set_num_threads``
    cannot go beyond it; so a larger request runs on the whole pool (the results do not depend on
    the count) and :meth:`granular.Simulation.engine_report` shows both numbers.

    >>> threads_that_run(1)
    1
    """
    if threads <= 1:
        return 1
    import numba
    return max(1, min(int(threads), int(numba.config.NUMBA_NUM_THREADS)))


def empty_memory(k: int) -> tuple[np.ndarray, np.ndarray]:
    """An empty ``(keys, history)`` entry of a :data:`ContactMemory` for a law with ``k`` memory values."""
    return np.zeros(0, np.int64), np.zeros((k, 0))


class Engine(ABC):
    """Base class of engines: how a :class:`~granular.Simulation`'s time steps are computed.

    An engine reads the simulation's public pieces (``sim.state``, ``sim.law``, ``sim.walls``,
    ``sim.integrator``, ``sim.gravity``, ``sim.dt``, ``sim.skin``) and never another engine's
    private fields.

    Attributes
    ----------
    name : str
        ``"reference"``, ``"numpy"`` or ``"compiled"``.
    """

    name = "engine"

    @abstractmethod
    def unsupported(self, sim) -> list[str]:
        """The pieces of ``sim``'s scene this engine cannot run, each a short reason (empty: it can)."""

    def __repr__(self) -> str:
        return f"{type(self).__name__}()"
