r"""Engines: how a :class:`~granular.Simulation`'s time steps are computed (see :mod:`granular.engine.base`).

* :mod:`granular.engine.base` -- the :class:`Engine` contract, the contact-memory table, engine names;
* :mod:`granular.engine.choice` -- which engine a run uses, and why (:class:`~granular.engine.choice.EngineChoice`);
* :mod:`granular.engine.reference` -- the textbook step, the oracle every engine is checked against;
* :mod:`granular.engine.numpy` -- the vectorised engine for any Python plug-in (``sim.numpy_engine``);
* :mod:`granular.engine.compiled` -- Numba kernels for the built-in grains, laws, walls and integrators.

:class:`~granular.Simulation` composes them: it holds the scene and runs the loop, and an engine
computes the forces (or whole chunks of steps) through the simulation's public API.
"""

from .base import ENGINE_NAMES, ContactMemory, Engine, default_engine_name, numba_available, resolve_engine_name

__all__ = ["Engine", "ContactMemory", "ENGINE_NAMES", "resolve_engine_name", "default_engine_name",
           "numba_available"]
