"""Errors and input validation shared by every part of ``granular``.

Every check on user input raises :class:`GranularError` (a :class:`ValueError`)
with a message that names the class, the parameter, the value, the rule and a
fix, for example::

    LinearSpringDashpot: stiffness must be > 0 and finite, got -1.0; pass a positive stiffness [force/length].

Example
-------
>>> from granular.errors import check_positive, GranularError
>>> check_positive("Disk", "diameter", 1.0)
1.0
>>> try:
...     check_positive("Disk", "diameter", -2.0, fix="pass a positive diameter in your length unit")
... except GranularError as err:
...     print(err)
Disk: diameter must be > 0 and finite, got -2.0; pass a positive diameter in your length unit
"""

from __future__ import annotations

import math
from numbers import Real

import numpy as np

__all__ = [
    "GranularError",
    "SimulationDiverged",
    "GranularWarning",
    "EngineFallbackWarning",
    "ConformanceError",
    "KernelCompileError",
    "check_positive",
    "check_nonnegative",
    "check_finite",
    "check_array",
    "check_choice",
    "check_flag",
    "override_below",
]


class GranularError(ValueError):
    """Raised for invalid user input: names the owner, parameter, value, rule and fix."""


class GranularWarning(UserWarning):
    """Warned for legal but risky input, e.g. a time step beyond the integrator's stability limit."""


class EngineFallbackWarning(GranularWarning):
    """Warned once per reason and process when ``engine="auto"`` runs a scene on the numpy engine instead of
    the compiled one (the message says which piece has no compiled kernel and how to give it one)."""


class KernelCompileError(GranularError):
    """Raised when Numba cannot compile a :class:`~granular.contact_laws.ScalarLaw`'s ``kernel``: the message
    names the kernel, its file and line, and gives Numba's whole message."""


class ConformanceError(AssertionError):
    """Raised by a conformance check of :mod:`granular.testing` when the object under test breaks the rule
    the check tests ("your law is wrong"); the message names the check, the object and the failing case.

    It is an :class:`AssertionError`, so ``pytest.raises(AssertionError)`` and ``except AssertionError``
    catch it, and it is raised explicitly (not by an ``assert`` statement), so ``python -O`` does not
    silence a check. Malformed *input* to a check (an unknown check name, a negative ``max_overlap``)
    raises :class:`GranularError` instead.
    """


class SimulationDiverged(RuntimeError):
    """Raised when a run produces NaN/inf or runaway energy; says at which step and what to change."""


#: longest ``repr`` of a bad value quoted in a message (a huge int or list is cut in the middle)
_MAX_REPR = 120


def _short_repr(value) -> str:
    text = repr(value)
    if len(text) > _MAX_REPR:
        text = text[:_MAX_REPR // 2 - 3] + " ... " + text[-(_MAX_REPR // 2 - 3):]
    return text


def _fmt(owner: str, name: str, rule: str, value, fix: str | None) -> str:
    msg = f"{owner}: {name} must be {rule}, got {_short_repr(value)}"
    if fix:
        msg += f"; {fix}"
    return msg


def _as_real(owner: str, name: str, value, rule: str, fix: str | None) -> float:
    if isinstance(value, bool) or not isinstance(value, (Real, np.floating, np.integer)):
        raise GranularError(_fmt(owner, name, rule + " (a real number)", value, fix))
    try:
        return float(value)
    except OverflowError:   # an int beyond the float64 range, e.g. 10**400
        raise GranularError(_fmt(owner, name, rule + " (within the float64 range, |x| < 1.8e308)", value,
                                 fix)) from None


def _holds_non_real(value) -> bool:
    """True if ``value`` (a scalar, a nested list/tuple or an array) holds a bool, str, bytes or complex.

    NumPy would silently turn ``True`` into 1.0 and ``"2"`` into 2.0, and drop the imaginary part of a
    complex number; for input checks these are mistakes, not numbers.
    """
    if isinstance(value, (bool, np.bool_, str, bytes, complex, np.complexfloating)):
        return True
    if isinstance(value, np.ndarray):
        if value.dtype.kind in "bUSVc":
            return True
        return value.dtype.kind == "O" and any(_holds_non_real(v) for v in value.flat)
    if isinstance(value, (list, tuple)):
        return any(_holds_non_real(v) for v in value)
    return False


def check_finite(owner: str, name: str, value, fix: str | None = None) -> float:
    """Return ``float(value)`` if it is a finite real number, else raise :class:`GranularError`."""
    v = _as_real(owner, name, value, "finite", fix)
    if not math.isfinite(v):
        raise GranularError(_fmt(owner, name, "finite", value, fix))
    return v


def check_positive(owner: str, name: str, value, fix: str | None = None) -> float:
    """Return ``float(value)`` if it is finite and > 0, else raise :class:`GranularError`."""
    fix = fix or f"pass a positive, finite {name}"
    v = _as_real(owner, name, value, "> 0 and finite", fix)
    if not (math.isfinite(v) and v > 0):
        raise GranularError(_fmt(owner, name, "> 0 and finite", value, fix))
    return v


def check_nonnegative(owner: str, name: str, value, fix: str | None = None) -> float:
    """Return ``float(value)`` if it is finite and >= 0, else raise :class:`GranularError`."""
    fix = fix or f"pass a finite {name} >= 0"
    v = _as_real(owner, name, value, ">= 0 and finite", fix)
    if not (math.isfinite(v) and v >= 0):
        raise GranularError(_fmt(owner, name, ">= 0 and finite", value, fix))
    return v


def check_array(owner: str, name: str, value, shape: tuple | None = None, *, positive: bool = False,
                nonnegative: bool = False, fix: str | None = None) -> np.ndarray:
    """Convert ``value`` to a float64 array and check shape and finiteness.

    ``shape`` may contain ``None`` for a free dimension, e.g. ``(None, 2)``.
    """
    bad = "an array of real numbers (not bool, str or complex)"
    try:
        raw = np.asarray(value)                     # the inferred dtype tells bools and strings apart
    except (TypeError, ValueError, OverflowError):  # ragged nesting, ...
        raise GranularError(_fmt(owner, name, "an array of real numbers", value, fix)) from None
    if raw.dtype.kind in "bUSVc" or ((raw.dtype.kind == "O" or isinstance(value, (list, tuple)))
                                     and _holds_non_real(value)):
        raise GranularError(_fmt(owner, name, bad, value, fix))
    try:
        arr = raw.astype(np.float64, copy=False)
    except (TypeError, ValueError, OverflowError):  # None inside a list, a dict, an int beyond float64, ...
        raise GranularError(_fmt(owner, name, "an array of real numbers", value, fix)) from None
    if shape is not None:
        ok = arr.ndim == len(shape) and all(s is None or s == a for s, a in zip(shape, arr.shape))
        if not ok:
            want = "(" + ", ".join("n" if s is None else str(s) for s in shape) + ")"
            raise GranularError(_fmt(owner, name, f"an array of shape {want}", f"shape {arr.shape}", fix))
    if not np.all(np.isfinite(arr)):
        raise GranularError(_fmt(owner, name, "finite everywhere (no NaN or inf)", value, fix))
    if positive and not np.all(arr > 0):
        raise GranularError(_fmt(owner, name, "> 0 everywhere", value, fix))
    if nonnegative and not np.all(arr >= 0):
        raise GranularError(_fmt(owner, name, ">= 0 everywhere", value, fix))
    return arr


def check_flag(owner: str, name: str, value) -> bool:
    """Return ``bool(value)`` for ``True``/``False`` (or a NumPy bool), else raise :class:`GranularError`.

    ``bool("no")`` is True in Python; a flag given as a string or a number is a mistake.

    >>> check_flag("Law", "limit_damping", False)
    False
    """
    if not isinstance(value, (bool, np.bool_)):
        raise GranularError(f"{owner}: {name} must be True or False, got {_short_repr(value)}; "
                            f"pass {name}=True or {name}=False")
    return bool(value)


def check_choice(owner: str, name: str, value, choices) -> str:
    """Return ``value`` if it is one of ``choices``, else raise with the list of valid names."""
    try:
        known = value in choices
    except TypeError:   # an unhashable value (a list, a dict) is no valid name either
        known = False
    if not known:
        raise GranularError(
            f"{owner}: unknown {name} {_short_repr(value)}; choose one of {sorted(choices)}"
        )
    return value


def override_below(cls: type, description: str, methods, required: bool = False):
    """Where a plug-in class may compute differently from what it describes: the rule the compiled engine uses.

    A plug-in describes itself to the compiled kernels by one method (``description``: a wall's
    ``primitives``, a motion's ``kernel_row``, an integrator's ``kernel_scheme``) and computes with others
    (``methods``). The description holds only if the class that writes ``description`` (its *home*, the first
    class of ``cls.__mro__`` whose own namespace holds it) is the class, or a subclass of the class, that
    writes each method: a subclass that overrides a method below the home may compute what the inherited
    description no longer says. Returns ``(home, where, method)``: ``home`` (None: no class writes it),
    and the first ``method`` written by a class ``where`` below the home, or ``(home, None, method)`` for a
    ``required`` method no class writes, or ``(home, None, None)`` when the description holds.

    >>> class A:
    ...     def describe(self): ...
    ...     def compute(self): ...
    >>> class B(A):
    ...     def compute(self): ...
    >>> home, where, method = override_below(B, "describe", ("compute",))
    >>> home.__name__, where.__name__, method
    ('A', 'B', 'compute')
    >>> override_below(A, "describe", ("compute",)) == (A, None, None)
    True
    """
    def owner(name):
        for k in cls.__mro__:
            if name in vars(k):
                return k
        return None
    home = owner(description)
    if home is None:
        return None, None, None
    for method in methods:
        where = owner(method)
        if where is None:
            if required:
                return home, None, method
            continue
        if where is not home and issubclass(where, home):
            return home, where, method
    return home, None, None
