r"""A contact law written once, as a function of one contact, that every engine runs; compiled on ``"compiled"``.

LAMMPS, LIGGGHTS, YADE and MercuryDPM all ask for C++ to add a contact law. Here a student writes one
plain Python function of **one contact**, and

* the ``reference`` and ``numpy`` engines call it on whole arrays of contacts (NumPy broadcasting:
  the same arithmetic on every contact at once);
* the ``compiled`` engine compiles it with Numba into its contact loop (one call per contact,
  no Python on the hot path): a student's law runs at compiled speed.

Writing a law
-------------
Subclass :class:`ScalarLaw`, give it a ``name``, its ``history_size`` (0, 1 or 2 memory values per
contact), :meth:`~ScalarLaw.parameters` (any number of numbers) and a ``@staticmethod`` ``kernel``:

.. code-block:: python

    @staticmethod
    def kernel(overlap, vn, vt, m_i, m_j, wall, r_eff, h0, h1, dt, p):
        ...
        return fn, fn_diss, ft, h0_new, h1_new

========== ===================================================================================
input      meaning (one contact; SI units or any consistent set)
========== ===================================================================================
overlap    :math:`\delta > 0` [length]
vn, vt     relative velocity at the contact point, normal (:math:`v_n > 0` approaching) and
           tangential (along :math:`\hat t`) [length/time]
m_i, m_j   masses of the two bodies [mass]; ``m_j`` is ``inf`` for a wall
wall       ``True`` for a wall contact
r_eff      effective radius :math:`r_i r_j/(r_i + r_j)` (:math:`r_i` at a flat wall) [length]
h0, h1     the contact's memory from the last step (0 for a new contact, and for unused slots)
dt         the time step [time]
p          the tuple :meth:`~ScalarLaw.parameters`
========== ===================================================================================

and it returns ``fn`` (the normal force, positive repels), ``fn_diss`` (its dissipative part: the
energy ledger books :math:`f_n^{diss} v_n` as dissipated; 0 for a purely elastic law), ``ft`` (the
tangential force on *i* along :math:`\hat t`) and the new memory ``h0_new, h1_new``.

The rules that make one function serve both worlds: only arithmetic and NumPy's element-wise
functions (``np.minimum``, ``np.maximum``, ``np.abs``, ``np.sign``, ``np.sqrt``, ``np.copysign``,
``np.exp``, ...): no ``if`` on the inputs (write ``np.maximum(fn, 0.0)``, not ``if fn < 0``), no
``np.where``, no Python objects; every input may be a scalar (compiled) or an array (numpy). For the
energy ledger's elastic energy also define :meth:`~ContactLaw.normal_energy` (optional).

:func:`granular.testing.check_scalar_kernel` checks that the compiled kernel and the NumPy evaluation
agree on random contacts (it is part of :func:`granular.testing.check_contact_law` for a ``ScalarLaw``).

Example
-------
A linear spring-dashpot with a cohesive pull (a "wet" contact): :math:`f_n = k\delta + \gamma m
v_n - f_c`, no friction.

>>> import numpy as np
>>> from granular.contact_laws import ScalarLaw
>>> from granular.contacts import Contacts
>>> class Cohesive(ScalarLaw):
...     name = "cohesive"
...     has_tangential = False
...     def __init__(self, stiffness=1e4, damping=10.0, cohesion=0.1):
...         self.stiffness, self.damping, self.cohesion = stiffness, damping, cohesion
...     def parameters(self):
...         return (self.stiffness, self.damping, self.cohesion)
...     @staticmethod
...     def kernel(overlap, vn, vt, m_i, m_j, wall, r_eff, h0, h1, dt, p):
...         k, gamma, fc = p
...         m = 1.0 / (1.0 / m_i + 1.0 / m_j)       # reduced mass; m_i at a wall (1/inf = 0): no `if`
...         fd = gamma * m * vn
...         return k * overlap + fd - fc, fd, 0.0 * vt, h0, h1
>>> c = Contacts.from_arrays(xi=[0.0], yi=[0.0], ri=[0.5], xj=[0.99], yj=[0.0], rj=[0.5],
...                          mass_i=[1.0], mass_j=[1.0])
>>> round(float(Cohesive().evaluate(c, dt=1e-4).normal[0]), 6)      # k delta - f_c
99.9
"""

from __future__ import annotations

import numpy as np

from ..contacts import Contacts
from ..errors import GranularError, KernelCompileError
from .base import ContactForces, ContactLaw

__all__ = ["ScalarLaw", "kernel_compile_error"]


class ScalarLaw(ContactLaw):
    r"""Base class of a contact law given as one scalar ``kernel`` (see the module docstring).

    Subclasses define ``name``, ``history_size`` (0-2), :meth:`parameters` and ``kernel``; this class
    supplies :meth:`evaluate`, :meth:`normal_force`, :meth:`tangential_force` and
    :meth:`normal_dissipative_force` from the kernel, vectorised with NumPy, and the compiled engine
    compiles ``kernel`` into its loop.
    """

    name = "scalar-law"
    history_size = 0

    # ------------------------------------------------------------------ what a subclass gives
    def parameters(self) -> tuple:
        """The numbers the kernel reads as ``p`` (a tuple of floats, as many as the law needs)."""
        return ()

    @staticmethod
    def kernel(overlap, vn, vt, m_i, m_j, wall, r_eff, h0, h1, dt, p):  # pragma: no cover - abstract
        """One contact's ``(fn, fn_diss, ft, h0_new, h1_new)``; see the module docstring."""
        raise NotImplementedError("a ScalarLaw subclass defines kernel(...) as a @staticmethod")

    # ------------------------------------------------------------------ the vectorised evaluation
    def _run(self, c: Contacts, dt: float):
        n = len(c)
        with np.errstate(divide="ignore", invalid="ignore"):
            out = type(self).kernel(*self.kernel_inputs(c, dt))
        if not isinstance(out, tuple) or len(out) != 5:
            raise GranularError(f"{type(self).__name__}.kernel must return 5 values (fn, fn_diss, ft, h0_new, "
                                f"h1_new), got {type(out).__name__} of length {len(out) if hasattr(out, '__len__') else '?'}")
        return [np.broadcast_to(np.asarray(v, dtype=np.float64), (n,)).copy() for v in out]

    def evaluate(self, c: Contacts, dt: float) -> ContactForces:
        """The kernel on every contact of the batch at once; pairs not touching get zero force and memory."""
        fn, fd, ft, m0, m1 = self._run(c, dt)
        if not self.has_tangential:
            ft = np.zeros_like(fn)
        hist = np.vstack([m0, m1])[:self.history_size] if self.history_size else c.history
        touching = None if c.__dict__.get("all_touching") else c.overlap > 0
        if touching is not None and not touching.all():
            fn, ft = np.where(touching, fn, 0.0), np.where(touching, ft, 0.0)
            hist = np.where(touching, hist, 0.0)
        return ContactForces(fn, ft, None, hist)

    def normal_force(self, c: Contacts) -> np.ndarray:
        """:math:`f_n` from the kernel (``dt`` does not enter a normal force; 0 is passed)."""
        return self._run(c, 0.0)[0]

    def tangential_force(self, c: Contacts, fn: np.ndarray, dt: float) -> tuple[np.ndarray, np.ndarray]:
        """:math:`f_t` and the new memory from the kernel."""
        _, _, ft, m0, m1 = self._run(c, dt)
        hist = np.vstack([m0, m1])[:self.history_size] if self.history_size else c.history
        return ft, hist

    def normal_dissipative_force(self, c: Contacts, fn: np.ndarray) -> np.ndarray:
        """:math:`f_n^{diss}` as the kernel returns it."""
        return self._run(c, 0.0)[1]


def kernel_compile_error(cls, err: BaseException) -> KernelCompileError:
    """The :class:`~granular.errors.KernelCompileError` for a ``kernel`` of ``cls`` that Numba did not compile.

    The message names the kernel (``Class.kernel``), the file and line where it is defined, and gives
    Numba's whole message (its colours removed, nothing cut: Numba says there which line of the
    kernel and which operation it could not type), then what a kernel may contain.

    Example
    -------
    >>> class Bad(ScalarLaw):
    ...     @staticmethod
    ...     def kernel(overlap, vn, vt, m_i, m_j, wall, r_eff, h0, h1, dt, p):
    ...         return overlap, 0.0, 0.0, h0, h1
    >>> msg = str(kernel_compile_error(Bad, TypeError("Failed in nopython mode pipeline")))
    >>> msg.startswith("Bad.kernel (defined in ") and "Failed in nopython mode pipeline" in msg
    True
    """
    import inspect
    import re
    func = getattr(cls, "kernel", None)
    func = getattr(func, "__func__", func)
    try:
        where = f"defined in {inspect.getsourcefile(func)}, line {inspect.getsourcelines(func)[1]}"
    except (OSError, TypeError):
        code = getattr(func, "__code__", None)
        where = (f"defined in {code.co_filename}, line {code.co_firstlineno}" if code is not None
                 else "source not found")
    plain = re.sub(r"\x1b\[[0-9;]*m", "", str(err)).strip()
    return KernelCompileError(
        f"{cls.__name__}.kernel ({where}) does not compile with Numba. Numba says ({type(err).__name__}):\n"
        f"{plain}\n"
        "A kernel may use arithmetic and NumPy element-wise functions on its scalar inputs (np.minimum, np.abs, "
        "np.sign, np.sqrt, ...), no `if` on them, no np.where, no Python objects or functions Numba cannot "
        "compile (call only other @numba.njit functions), and must return 5 numbers: see "
        "granular.contact_laws.scalar and docs/how-to/write-a-contact-law.md")
