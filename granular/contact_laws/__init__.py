"""Contact force laws: the paper's, linear spring-dashpot, Hertz-Mindlin, rolling resistance, materials.

>>> from granular.contact_laws import get_contact_law
>>> get_contact_law("linear-spring-dashpot", stiffness=1e4).stiffness
10000.0
"""

from ..errors import GranularError
from .base import ContactForces, ContactLaw
from .gallas_sokolowski import GallasSokolowski, pair_mass
from .hertz import HertzMindlin
from .linear import LinearSpringDashpot, coulomb_spring
from .materials import MaterialTable
from .rolling import RollingResistance
from .scalar import ScalarLaw

#: registry of shipped laws by name
CONTACT_LAWS = {cls.name: cls for cls in (GallasSokolowski, LinearSpringDashpot, HertzMindlin)}


def get_contact_law(spec, **params) -> ContactLaw:
    """Return a law from an instance (unchanged) or a registry name plus parameters."""
    if isinstance(spec, ContactLaw):
        if params:
            raise GranularError("get_contact_law: parameters given with a ContactLaw instance; "
                                "set them on the instance instead")
        return spec
    if isinstance(spec, str):
        if spec not in CONTACT_LAWS:
            raise GranularError(f"get_contact_law: unknown contact law {spec!r}; choose one of "
                                f"{sorted(CONTACT_LAWS)} or pass a ContactLaw instance")
        return CONTACT_LAWS[spec](**params)
    raise GranularError(f"get_contact_law: law must be a name or a ContactLaw instance, got {spec!r}")


__all__ = ["ContactLaw", "ContactForces", "GallasSokolowski", "LinearSpringDashpot", "HertzMindlin",
           "RollingResistance", "MaterialTable", "ScalarLaw", "CONTACT_LAWS", "get_contact_law", "pair_mass",
           "coulomb_spring"]
