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

import os
from abc import ABC, abstractmethod

import numpy as np

from ..errors import GranularError

__all__ = ["Engine", "EngineChoice", "ContactMemory", "ENGINE_NAMES", "resolve_engine_name", "default_engine_name",
           "numba_available", "resolve_threads", "default_threads", "threads_that_run", "warn_fallback"]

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
    if os.environ.get("GRANULAR_NO_NUMBA"):
        return False, "GRANULAR_NO_NUMBA is set"
    try:
        import numba
    except Exception as err:            # ImportError, or a broken install
        return False, f"numba does not import ({type(err).__name__}: {err}); pip install \"granular[fast]\""
    return True, str(numba.__version__)


def default_engine_name() -> str:
    """The process-wide default engine: ``$GRANULAR_ENGINE`` if set, else ``"auto"``."""
    return resolve_engine_name(os.environ.get("GRANULAR_ENGINE", "auto") or "auto", source="GRANULAR_ENGINE")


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

    >>> import os
    >>> default_threads() == resolve_threads(os.environ.get("GRANULAR_THREADS") or 1, source="GRANULAR_THREADS")
    True
    """
    return resolve_threads(os.environ.get("GRANULAR_THREADS", "") or 1, source="GRANULAR_THREADS")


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


#: the fallback reasons :func:`warn_fallback` has warned about in this process
_WARNED_FALLBACKS: set = set()


def warn_fallback(reason: str) -> bool:
    """Warn (:class:`~granular.errors.EngineFallbackWarning`) that ``engine="auto"`` runs on numpy, once per reason.

    ``engine="auto"`` picks the compiled engine when it can; when it cannot, the run still works (on
    the numpy engine, several times slower), and this says why, once per distinct reason and
    process, so that a sweep of a thousand runs warns once. Returns whether it warned.
    ``sim.engine_report()["engine_reason"]`` keeps the reason of every run.

    Example
    -------
    >>> import warnings
    >>> with warnings.catch_warnings(record=True) as caught:
    ...     warnings.simplefilter("always")
    ...     first, again = warn_fallback("demo: no kernel"), warn_fallback("demo: no kernel")
    >>> first, again, caught[0].category.__name__
    (True, False, 'EngineFallbackWarning')
    """
    import warnings

    from ..errors import EngineFallbackWarning
    if reason in _WARNED_FALLBACKS:
        return False
    _WARNED_FALLBACKS.add(reason)
    warnings.warn(f"{reason}. The run uses the numpy engine (correct, but slower); "
                  "sim.engine_report()['engine_reason'] keeps this reason. Pass engine='numpy' to choose it "
                  "without this warning.", EngineFallbackWarning, stacklevel=4)
    return True


class EngineChoice:
    """Which engine a simulation's runs use, and why: the engine asked for, the one chosen, the reason.

    ``engine="auto"`` runs the compiled engine when Numba imports and every piece of the scene has
    a kernel (:meth:`~granular.engine.compiled.CompiledEngine.unsupported` is empty), else the
    numpy engine; ``"compiled"`` refuses a scene it cannot run, naming the pieces. A
    :class:`~granular.Simulation` keeps one (``sim.engine_choice``); :meth:`choose` runs before
    every run and :meth:`report` is the engine part of ``sim.engine_report()``.

    Parameters
    ----------
    name : str or None
        The engine asked for (None: ``$GRANULAR_ENGINE`` or ``"auto"``); see :func:`resolve_engine_name`.

    Attributes
    ----------
    asked : str
        ``"auto"``, ``"compiled"``, ``"numpy"`` or ``"reference"``.
    used : str or None
        The engine the last :meth:`choose` picked (None: not chosen since :attr:`asked` changed).
    reason : str
        Why.
    compiled : CompiledEngine or None
        The compiled engine, made at the first choice that considers it and kept (its lists and
        compiled kernels belong to this simulation).

    Example
    -------
    >>> from granular import Simulation, Disk
    >>> sim = Simulation(engine="numpy")
    >>> _ = sim.add_grains(Disk(1.0), [[0.0, 0.0]])
    >>> sim.engine_choice.choose(sim), sim.engine_choice.reason
    ('numpy', "engine='numpy' was asked for")
    """

    def __init__(self, name=None):
        self.asked = resolve_engine_name(name)
        self.used = None
        self.reason = ""
        self.compiled = None

    def ask(self, name) -> None:
        """Ask for another engine (checked, canonical form); the next :meth:`choose` decides afresh."""
        self.asked = resolve_engine_name(name)
        self.used = None

    def choose(self, sim) -> str:
        """The engine the next run of ``sim`` uses (``"compiled"``, ``"numpy"`` or ``"reference"``); records why.

        Raises
        ------
        GranularError
            For ``engine="compiled"`` on a scene without kernels for every piece.
        """
        want = self.asked
        if want == "numpy":
            self.used, self.reason = "numpy", "engine='numpy' was asked for"
            return "numpy"
        if want == "reference":
            self.used, self.reason = "reference", "engine='reference' was asked for (the textbook step)"
            return "reference"
        from .compiled import CompiledEngine
        if self.compiled is None:
            self.compiled = CompiledEngine()
        why = self.compiled.unsupported(sim)
        if not why:
            self.used = "compiled"
            self.reason = ("engine='compiled' was asked for" if want == "compiled" else
                           "engine='auto': numba imports and every piece of the scene has a kernel")
            return "compiled"
        if want == "compiled":
            raise GranularError("Simulation: engine='compiled' cannot run this scene: " + "; ".join(why)
                                + ". Use engine='auto' (compiled where it can, numpy otherwise) or engine='numpy'")
        self.used, self.reason = "numpy", "engine='auto' chose numpy: " + "; ".join(why)
        warn_fallback(self.reason)
        return "numpy"

    def report(self, sim) -> dict:
        """Which pieces of the engine ``sim``'s scene uses: the cheapest correct path, and why (``sim.engine_report()``).

        Returns a JSON-ready dict: ``engine`` and ``engine_reason`` (which engine the last or next
        run uses, and why), ``geometry`` (``"disks"``: site = body, no offset rotation, branch
        vectors along the normal; or ``"rigid clusters"``), ``tangential`` (False: the law is
        frictionless, so no tangential velocity, force or torque is computed), ``fused_walls`` (walls
        whose contacts join the one batch), ``generic_walls`` (walls with their own geometry, one
        batch each), ``walls_out_of_reach`` (active walls with no site within the skin at the last
        neighbour search: they cost nothing per step), ``moving_walls``, ``candidate_rows``,
        ``blocks`` (how many blocks the rows are evaluated in, see ``block_rows``),
        ``neighbour_builds``, ``integrator``, ``energy_ledger`` and ``allocator_tuned``; on the compiled
        engine also ``body_order`` (``"cells (rows)"``: it keeps the bodies sorted in space, see
        ``Simulation(sort=...)``; ``"user"``: your order), ``body_sorts`` (the sorts this engine made that
        changed the order; a counter of this process, like ``neighbour_builds``) and ``resort_every``.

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

        It chooses first if no run has chosen yet (a scene the asked engine refuses is reported
        with the refusal as the reason). The per-scene facts come from the engine that runs it:
        the compiled engine's own lists when it ran the last run, else the numpy engine's.
        """
        from .._malloc import allocator_tuned
        if self.used is None:
            try:
                self.choose(sim)
            except GranularError as err:
                self.used, self.reason = self.asked, str(err)
        comp = self.compiled
        eng = sim.numpy_engine
        report = {
            "engine": self.used,
            "engine_reason": self.reason,
            "compile_seconds": float(comp.compile_seconds) if comp is not None else 0.0,
            "geometry": "disks" if eng.disks_only else "rigid clusters",
            "site_is_body": bool(eng.site_is_body),
            "tangential": bool(sim.law.has_tangential),
            "law": sim.law.name,
            "removed_walls": [w.name for w in sim.walls if not w.active],
            "moving_walls": any(not w.motion.is_static for w in sim.walls if w.active),
            "integrator": sim.integrator.name,
            "energy_ledger": sim.energy_ledger,
            "allocator_tuned": allocator_tuned(),
        }
        if self.used == "compiled" and comp is not None and comp.prepared_for(sim):
            report.update(comp.report(sim))        # its own lists (no numpy evaluation, no numpy memory)
        else:
            report.update(eng.report())
        return report

    def __repr__(self) -> str:
        return f"EngineChoice(asked={self.asked!r}, used={self.used!r})"
