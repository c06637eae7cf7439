"""Public conformance suites: run them on your own grains, contact laws, integrators, walls, protocols and engines.

>>> from granular.testing import check_contact_law, check_integrator, check_grain, check_neighbor_search
>>> from granular.testing import check_protocol, check_engine, check_wall
"""

from .contact_laws import (CONTACT_LAW_CHECKS, MAX_OVERLAP, check_contact_law, check_scalar_kernel, contact_samples,
                           random_contact_scene)
from .engines import ENGINE_CHECKS, ScalarSpringDashpot, check_engine, engine_scenes
from .grains import check_grain
from .integrators import Oscillator, check_integrator, measure_order
from .neighbors import check_neighbor_search
from .protocols import PROTOCOL_CHECKS, check_protocol
from .walls import check_wall

__all__ = ["check_contact_law", "check_integrator", "check_grain", "check_neighbor_search", "check_protocol",
           "check_engine", "engine_scenes", "random_contact_scene", "CONTACT_LAW_CHECKS", "PROTOCOL_CHECKS",
           "ENGINE_CHECKS", "Oscillator", "measure_order", "check_scalar_kernel", "ScalarSpringDashpot",
           "contact_samples", "MAX_OVERLAP", "check_wall"]
