r"""The :class:`Integrator` base class and the :class:`Dynamics` protocol it advances.

An integrator advances the generalised coordinates ``q`` (shape ``(3, n)``:
``x, y, theta`` of each body) and velocities ``v`` (shape ``(3, n)``:
``vx, vy, omega``) of a :class:`Dynamics` by one time step ``dt``. It never
sees grains, contacts or walls: all physics is hidden behind
``dynamics.acceleration(q, v, t)``, which returns ``(3, n)`` accelerations
(forces divided by masses, torques divided by moments of inertia). This makes
every integrator testable on a harmonic oscillator, and lets a student write a
new one in a dozen lines.

Writing an integrator
---------------------
1. Subclass :class:`Integrator`, set ``name`` and the declared global
   ``accuracy_order`` (the ``p`` in ``error ~ dt**p`` on a smooth problem).
2. Implement :meth:`Integrator.step`, which must update ``dynamics.q`` and
   ``dynamics.v`` *in place* and advance ``dynamics.t`` by ``dt``.
3. If it keeps history between steps (cached accelerations, Gear derivative
   arrays), clear it in :meth:`Integrator.reset`; the simulation calls
   ``reset()`` whenever the state is changed from outside.
4. Run :func:`granular.testing.check_integrator` on it.
5. It runs on the numpy engine. It runs compiled only if it is one of the schemes the kernels have
   (:data:`KERNEL_SCHEMES`) and says so in :meth:`Integrator.kernel_scheme`
   (:func:`kernel_scheme_of` checks the claim); the built-in integrators do.

Rules of the game (each is a check in :func:`granular.testing.check_integrator`):

* ``dynamics.t += dt`` exactly once per step; ``q`` and ``v`` are modified in
  place, never replaced by new arrays.
* The array returned by ``acceleration`` belongs to the dynamics: it may be a
  read-only, non-contiguous buffer that the next call overwrites. Never write
  into it; copy what you keep (``np.copyto(self._a, a)``).
* ``dt`` is validated by the caller (positive, finite) and may change between
  steps; do not re-validate it in :meth:`Integrator.step`, the hot path.
* No Python loops over bodies: every update is a whole-array NumPy operation.

Example
-------
A complete integrator (symplectic Euler) in a dozen lines:

>>> from granular.integrators.base import Integrator
>>> class KickDrift(Integrator):
...     name, accuracy_order, symplectic, evaluations_per_step = "kick-drift", 1, True, 1
...     def step(self, dynamics, dt):
...         dynamics.v += dt * dynamics.acceleration(dynamics.q, dynamics.v, dynamics.t)
...         dynamics.q += dt * dynamics.v
...         dynamics.t += dt
>>> from granular.testing.integrators import check_integrator
>>> round(check_integrator(KickDrift)["measured_order"], 1)
1.0
"""

from __future__ import annotations

import functools
from abc import ABC, abstractmethod
from contextlib import contextmanager
from typing import Protocol, runtime_checkable

import numpy as np

from ..errors import override_below

__all__ = ["Dynamics", "Integrator", "KernelScheme", "KERNEL_SCHEMES", "kernel_scheme_of"]

#: the schemes the compiled kernels run (:func:`granular.engine.loop.run_steps`), each with the methods an
#: integrator of that scheme hands its history across engines with (``(take, give back)``, or none)
KERNEL_SCHEMES = {
    "velocity-verlet": ("cached_acceleration", "adopt_acceleration"),
    "symplectic-euler": (),
    "explicit-euler": (),
    "gear": ("cached_history", "adopt_history"),
}


class KernelScheme:
    r"""What the compiled kernels run for an integrator: one of their schemes and its numbers.

    Parameters
    ----------
    method : str
        A key of :data:`KERNEL_SCHEMES`: ``"velocity-verlet"`` (kick, drift, evaluate, kick),
        ``"symplectic-euler"`` (kick, drift), ``"explicit-euler"`` (drift with the old velocity, kick) or
        ``"gear"`` (Gear's predictor-corrector on the scaled derivatives :math:`r_k`, see
        :class:`~granular.integrators.GearPredictorCorrector`).
    predictor : (K, K) array_like, optional
        Gear only: the upper-triangular predictor matrix, :math:`r^p_j = \sum_{k \ge j} P_{jk} r_k` (the
        Pascal triangle :math:`P_{jk} = \binom{k}{j}` for a Taylor step), ``K = order + 1``; the kernels start
        the history as :meth:`GearPredictorCorrector.step <granular.integrators.GearPredictorCorrector.step>`
        does (:math:`r_0 = q`, :math:`r_1 = v\Delta t`, :math:`r_2 = a\Delta t^2/2`, the rest zero).
    corrector : (K,) array_like, optional
        Gear only: the corrector coefficients :math:`c_k`, :math:`r_k = r^p_k + c_k(a\,\Delta t^2/2 - r^p_2)`.

    The integrator's history crosses engines through the methods :data:`KERNEL_SCHEMES` names for the
    scheme (velocity Verlet: ``cached_acceleration`` / ``adopt_acceleration``; Gear:
    ``cached_history`` / ``adopt_history``), which it must have.

    Example
    -------
    >>> from granular.integrators import Gear3
    >>> s = Gear3().kernel_scheme()
    >>> s.method, s.order, s.corrector.tolist()
    ('gear', 3, [0.16666666666666666, 0.8333333333333334, 1.0, 0.3333333333333333])
    >>> s.predictor.tolist()[0]                      # r_0^p = r_0 + r_1 + r_2 + r_3
    [1.0, 1.0, 1.0, 1.0]
    """

    __slots__ = ("method", "predictor", "corrector")

    def __init__(self, method: str, predictor=None, corrector=None):
        from ..errors import GranularError
        if method not in KERNEL_SCHEMES:
            raise GranularError(f"KernelScheme: method must be one of {sorted(KERNEL_SCHEMES)} (the compiled kernels' "
                                f"schemes), got {method!r}; return None from kernel_scheme() for any other method")
        gear = method == "gear"
        if gear != (predictor is not None) or gear != (corrector is not None):
            raise GranularError(f"KernelScheme: predictor and corrector are given for method 'gear' and only for it, "
                                f"got method={method!r} with predictor {'set' if predictor is not None else 'None'} "
                                f"and corrector {'set' if corrector is not None else 'None'}")
        p = np.zeros((0, 0)) if predictor is None else np.array(predictor, dtype=np.float64)
        c = np.zeros(0) if corrector is None else np.array(corrector, dtype=np.float64)
        if gear and (c.ndim != 1 or c.shape[0] < 3 or p.shape != (c.shape[0], c.shape[0])
                     or not (np.isfinite(p).all() and np.isfinite(c).all())):
            raise GranularError(f"KernelScheme: Gear's corrector must be K >= 3 finite numbers and its predictor a "
                                f"finite (K, K) matrix, got shapes {c.shape} and {p.shape}")
        if gear and np.any(np.tril(p, -1) != 0.0):
            raise GranularError("KernelScheme: Gear's predictor must be upper triangular (the kernels predict r_j from "
                                f"the r_k with k >= j), got {p.tolist()!r:.80}; a Taylor step's Pascal triangle is")
        self.method, self.predictor, self.corrector = method, p, c

    @property
    def order(self) -> int:
        """Gear's order (the highest derivative kept, ``K - 1``); 0 for the other schemes."""
        return max(int(self.corrector.shape[0]) - 1, 0)

    def __repr__(self) -> str:
        return f"KernelScheme({self.method!r}" + (f", order={self.order})" if self.order else ")")


@runtime_checkable
class Dynamics(Protocol):
    """What an integrator advances.

    Attributes
    ----------
    q : (3, n) float64
        Generalised coordinates; updated in place by the integrator.
    v : (3, n) float64
        Generalised velocities; updated in place by the integrator.
    t : float
        Current time; the integrator adds ``dt`` to it.
    """

    q: np.ndarray
    v: np.ndarray
    t: float

    def acceleration(self, q: np.ndarray, v: np.ndarray, t: float) -> np.ndarray:
        """Return ``d v / d t`` at ``(q, v, t)``, shape ``(3, n)``. Must not modify its inputs, with one exception.

        The exception: a :class:`~granular.Simulation` with periodic boundaries wraps its own
        positions (``q`` when it is ``dynamics.q``) in place by whole box lengths before it evaluates
        (the wrap rule, :mod:`granular.engine.base`). An integrator that keeps its own copy of the
        positions takes them back from ``dynamics.q`` after the call (Gear does); one that only
        updates ``dynamics.q`` in place needs nothing.

        Rows are ``ax, ay`` [length/time^2] (force / mass) and ``alpha``
        [rad/time^2] (torque / moment of inertia). The returned array may be a
        buffer reused by the next call, and may be read-only: callers must not
        write into it and must copy what they keep.
        """
        ...


class Integrator(ABC):
    """Base class of time integrators.

    Attributes
    ----------
    name : str
        Registry name (e.g. ``"velocity-verlet"``).
    accuracy_order : int
        Declared global order of accuracy on smooth, velocity-independent forces
        (the *measured* order, as :func:`granular.testing.check_integrator` checks).
    symplectic : bool
        Whether the method is symplectic (bounded energy error on conservative problems).
    evaluations_per_step : int
        Calls of ``dynamics.acceleration`` per step in steady state (start-up
        steps may cost more).
    """

    name: str = "integrator"
    accuracy_order: int = 1
    symplectic: bool = False
    #: force evaluations per step (for work-precision charts)
    evaluations_per_step: int = 1

    def reset(self) -> None:
        """Forget any history between steps (cached accelerations, predictor arrays).

        After ``reset()`` the integrator must behave exactly like a new one.
        Integrators without history need not override it.
        """

    def body_history(self, dynamics):
        """The per-body history to carry across a change of the bodies, or None (the default: nothing to carry).

        :meth:`granular.Simulation.add_grains` and :meth:`~granular.Simulation.remove_grains` call it
        before they change the bodies, then :meth:`carry_bodies` with what it returned once they have:
        an integrator whose history is one column per body (Gear's scaled derivatives) keeps the
        columns of the bodies that stay and starts new ones, instead of restarting every body. The
        base class keeps nothing, so its history restarts (:meth:`reset`) as after any outside change.
        """
        return None

    def carry_bodies(self, dynamics, history, keep, acceleration_new) -> None:
        """Continue ``history`` (from :meth:`body_history`) after a change of the bodies; the base class does nothing.

        ``keep`` ``(n_old,)`` bool: the old bodies that stay, in order, first; then the new bodies, whose
        accelerations the driver estimates as ``acceleration_new`` ``(3, n_new)``.
        """

    def history_dict(self) -> dict:
        """The integrator's history between steps as plain values: what a checkpoint stores.

        Every attribute of the instance that is an array (copied) or a plain scalar
        (``None``, bool, int, float, str), under its own name; the object it last stepped
        (``_owner``, if any) becomes a bool, "it had one". Integrators whose history needs
        something else override this and :meth:`load_history_dict` together.

        >>> import numpy as np
        >>> from granular.integrators import VelocityVerlet
        >>> h = VelocityVerlet().history_dict()
        >>> h["detect_changes"], h["_a"], h["_owner"]
        (True, None, False)
        """
        out = {}
        for name, val in vars(self).items():
            if name == "_owner":
                out[name] = val is not None
            elif isinstance(val, np.ndarray):
                out[name] = val.copy()
            elif val is None or isinstance(val, (bool, int, float, str)):
                out[name] = val
        return out

    def load_history_dict(self, history: dict, dynamics) -> None:
        """Restore a :meth:`history_dict` (e.g. read back from a checkpoint) as the history of stepping ``dynamics``.

        Arrays are copied; ``_owner`` (a bool) becomes ``dynamics`` or None, so that the next
        step of ``dynamics`` continues from the cache exactly as an uninterrupted run would.
        """
        for name, val in history.items():
            if name == "_owner":
                setattr(self, name, dynamics if val else None)
            else:
                setattr(self, name, val.copy() if isinstance(val, np.ndarray) else val)

    @contextmanager
    def exclusive(self, dynamics):
        """A block of steps in which nobody but this integrator changes ``dynamics.q`` and ``dynamics.v``.

        A driver that owns the run loop (:meth:`granular.Simulation.run`) wraps its steps in it:
        an integrator that guards a cache against outside changes (velocity Verlet compares ``q``
        and ``v`` with what it left there) may then skip that guard inside the block, and takes
        a fresh look when the block ends. The base class's block does nothing; see
        :meth:`VelocityVerlet.exclusive <granular.integrators.verlet.VelocityVerlet.exclusive>`.

        >>> from granular.integrators import SymplecticEuler
        >>> integ = SymplecticEuler()
        >>> with integ.exclusive(None):
        ...     pass
        """
        yield self

    def kernel_scheme(self) -> KernelScheme | None:
        """The compiled kernels' scheme that steps exactly as :meth:`step` does, or None (the default).

        None: the integrator runs on the numpy engine only (``engine="auto"`` picks it;
        ``engine="compiled"`` refuses and says why). An integrator that is one of the kernels' schemes
        (:data:`KERNEL_SCHEMES`) returns it with its numbers; a subclass that overrides :meth:`step`
        must then write its own ``kernel_scheme`` too (:func:`kernel_scheme_of`).

        >>> from granular.integrators import VelocityVerlet
        >>> VelocityVerlet().kernel_scheme()
        KernelScheme('velocity-verlet')
        """
        return None

    @abstractmethod
    def step(self, dynamics: Dynamics, dt: float) -> None:
        """Advance ``dynamics`` by one step ``dt`` in place.

        Updates ``dynamics.q`` and ``dynamics.v`` (each ``(3, n)``) in place and
        does ``dynamics.t += dt``. ``dt`` [time] is positive and finite (the
        caller validates it) and may differ from the previous step's.
        """

    def __repr__(self) -> str:
        return f"{type(self).__name__}()"


@functools.lru_cache(maxsize=None)
def _scheme_rule(cls, method: str) -> str:
    """Why the class's schemes cannot describe its steps (the rule of :func:`kernel_scheme_of`) with the hand-over
    methods of scheme ``method`` ("": only whether it writes one and ``step``), or ""; once a class and scheme."""
    home, where, name = override_below(cls, "kernel_scheme", ("step",) + KERNEL_SCHEMES.get(method, ()),
                                       required=True)
    if home is None or home is Integrator:
        return (f"{cls.__name__} writes no kernel_scheme() (the compiled kernels step "
                f"{', '.join(sorted(KERNEL_SCHEMES))} only)")
    if name is not None and where is None:
        return (f"{cls.__name__} has no {name}(), which the {method!r} scheme hands its history across "
                "engines with")
    if where is not None:
        return (f"{where.__name__} overrides {name} but inherits kernel_scheme() from {home.__name__}, which then "
                f"need not describe its steps; write {where.__name__}.kernel_scheme() (a KernelScheme if it steps "
                "as one of the kernels' schemes, else None)")
    return ""


def kernel_scheme_of(integrator) -> KernelScheme | str:
    """The integrator's :meth:`Integrator.kernel_scheme` if it describes its steps, else a str saying why not.

    The compiled engine steps the bodies by this scheme and by nothing else. It describes the steps
    when the class that writes ``kernel_scheme`` is the class (or a subclass of the class) that writes
    :meth:`~Integrator.step` and the scheme's hand-over methods (:data:`KERNEL_SCHEMES`): a subclass
    that overrides ``step`` without a scheme of its own may step differently, so it runs on the numpy
    engine rather than as its parent's scheme.

    Example
    -------
    >>> from granular.integrators import Gear5, VelocityVerlet
    >>> kernel_scheme_of(Gear5())
    KernelScheme('gear', order=5)
    >>> class Damped(VelocityVerlet):
    ...     def step(self, dynamics, dt):
    ...         super().step(dynamics, dt)
    ...         dynamics.v *= 0.999
    >>> print(kernel_scheme_of(Damped()))
    Damped overrides step but inherits kernel_scheme() from VelocityVerlet, which then need not describe its steps; write Damped.kernel_scheme() (a KernelScheme if it steps as one of the kernels' schemes, else None)
    """
    name = type(integrator).__name__
    why = _scheme_rule(type(integrator), "")
    if why:
        return why
    scheme = integrator.kernel_scheme()
    if scheme is None:
        return f"{name}.kernel_scheme() gives None (it steps as none of the compiled kernels' schemes)"
    if not isinstance(scheme, KernelScheme):
        return f"{name}.kernel_scheme() must return a KernelScheme or None, got {type(scheme).__name__}"
    why = _scheme_rule(type(integrator), scheme.method)
    if why:
        return why
    return scheme
