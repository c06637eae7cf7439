"""Time integrators: advance ``q`` and ``v`` (each ``(3, n)``) of a :class:`Dynamics` by ``dt``.

===========================================  ============================================================
:class:`Integrator`, :class:`Dynamics`        the base class and the protocol it advances (``base``)
:class:`ExplicitEuler`                        first order, unstable on oscillators: the method that fails
:class:`SymplecticEuler`                      first order, symplectic, stable for ``omega dt < 2``
:class:`VelocityVerlet`                       second order, symplectic, one evaluation per step
:class:`GearPredictorCorrector`               Gear's predictor-corrector (``order`` 3, 4, 5), the paper's kind
:data:`INTEGRATORS`, :func:`get_integrator`   look up by name (``"gear5"``)
===========================================  ============================================================

Every integrator here passes :func:`granular.testing.integrators.check_integrator`.

Example
-------
>>> from granular.integrators import get_integrator
>>> from granular.testing.integrators import Oscillator
>>> osc, verlet = Oscillator(frequency=1.0), get_integrator("velocity-verlet")
>>> for _ in range(628):                   # one period, 2 pi, at dt = 0.01
...     verlet.step(osc, 0.01)
>>> round(float(osc.q[0, 0]), 3), round(osc.t, 2)
(1.0, 6.28)
"""

from .base import KERNEL_SCHEMES, Dynamics, Integrator, KernelScheme, kernel_scheme_of
from .explicit import ExplicitEuler, SymplecticEuler
from .gear import GEAR_CORRECTOR_COEFFICIENTS, Gear3, Gear4, Gear5, GearPredictorCorrector
from .registry import INTEGRATORS, get_integrator
from .verlet import VelocityVerlet

__all__ = [
    "Dynamics",
    "Integrator",
    "KernelScheme",
    "KERNEL_SCHEMES",
    "kernel_scheme_of",
    "ExplicitEuler",
    "SymplecticEuler",
    "VelocityVerlet",
    "GearPredictorCorrector",
    "Gear3",
    "Gear4",
    "Gear5",
    "GEAR_CORRECTOR_COEFFICIENTS",
    "INTEGRATORS",
    "get_integrator",
]
