r"""Engines: how a :class:`~granular.Simulation`'s time steps are computed (see :mod:`granular.engine.base`).

* :mod:`granular.engine.base` -- the :class:`Engine` contract and its :class:`AdvanceReport`, the contact-memory
  table, engine names;
* :mod:`granular.engine.committed` -- the committed state every engine reads and writes (``sim.committed``);
* :mod:`granular.engine.choice` -- which engine a run uses, and why (:class:`~granular.engine.choice.EngineChoice`);
* :mod:`granular.engine.reference` -- the textbook step, the oracle every engine is checked against;
* :mod:`granular.engine.numpy` -- the vectorised engine for any Python plug-in (``sim.numpy_engine``);
* :mod:`granular.engine.compiled` -- Numba kernels for the built-in grains, laws, walls and integrators.

:class:`~granular.Simulation` composes them: it holds the scene and runs the one event loop, and calls
the chosen engine's contract methods (forces, contacts, memory, ``advance`` up to the next event).
"""

from .base import (ENGINE_NAMES, AdvanceReport, ContactMemory, Engine, default_engine_name, numba_available,
                   resolve_engine_name)

__all__ = ["Engine", "AdvanceReport", "ContactMemory", "ENGINE_NAMES", "resolve_engine_name", "default_engine_name",
           "numba_available"]
