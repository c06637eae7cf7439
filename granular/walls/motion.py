r"""Prescribed rigid motions of walls: static, translation, rotation about a pivot.

A motion maps wall-frame points to the world at time *t*,

.. math:: \mathbf p(t) = \mathbf P + R(\phi(t))\,(\mathbf p_0 - \mathbf P) + \mathbf u(t),

with pivot :math:`\mathbf P`, angle :math:`\phi(t)` and translation
:math:`\mathbf u(t)`; the velocity of the wall material at world point
:math:`\mathbf p` is :math:`\dot{\mathbf u} + \dot\phi\,\hat z\times(\mathbf p - \mathbf P - \mathbf u)`.
Several walls sharing one motion object move together (a tilting box).

Example
-------
>>> import math
>>> m = Rotation(pivot=(1.0, 0.0), rate=0.1, start=0.0, stop=10.0)
>>> round(math.degrees(m.angle(5.0)), 6), round(math.degrees(m.angle(20.0)), 6)
(28.64789, 57.29578)
>>> m.omega(5.0), m.omega(20.0)
(0.1, 0.0)
"""

from __future__ import annotations

import functools
import math
from numbers import Real

import numpy as np

from ..errors import GranularError, check_array, check_finite, override_below

__all__ = ["Motion", "Static", "Translation", "Rotation", "MOTION_LIMIT", "MOTION_METHODS", "kernel_row_of"]


class Motion:
    """Base class: override :meth:`angle`, :meth:`omega`, :meth:`shift`, :meth:`shift_velocity`.

    A motion the compiled kernels can follow (a constant rate about a pivot and a constant velocity,
    both in a time window) also says so in :meth:`kernel_row`; any other runs on the numpy engine.
    """

    pivot = np.zeros(2)

    def kernel_row(self) -> np.ndarray | None:
        r"""The motion as the compiled kernels' row ``[pivot_x, pivot_y, rate, v_x, v_y, start, stop]`` (7,), or None.

        With :math:`\tau = \mathrm{clip}(t, start, stop) - start` the kernels turn the wall by
        :math:`\phi = rate\,\tau` about the pivot and shift it by :math:`\mathbf u = \mathbf v\,\tau`
        (:func:`granular.engine.kernels.place_walls`), moving at ``rate`` and ``v`` inside
        ``[start, stop)`` and at rest outside. A motion whose :meth:`angle`, :meth:`omega`,
        :meth:`shift` and :meth:`shift_velocity` are exactly these returns its row; None (the
        default) means it is not of that form and runs on the numpy engine (:func:`kernel_row_of`).

        >>> Motion().kernel_row() is None
        True
        """
        return None

    def angle(self, t: float) -> float:
        """Rotation angle :math:`\\phi(t)` [rad]."""
        return 0.0

    def omega(self, t: float) -> float:
        """Angular velocity :math:`\\dot\\phi(t)` [rad/time]."""
        return 0.0

    def shift(self, t: float) -> np.ndarray:
        """Translation :math:`\\mathbf u(t)`, shape (2,)."""
        return np.zeros(2)

    def shift_velocity(self, t: float) -> np.ndarray:
        """:math:`\\dot{\\mathbf u}(t)`, shape (2,)."""
        return np.zeros(2)

    @property
    def is_static(self) -> bool:
        return False

    # -- derived, shared by all motions
    def to_world(self, x, y, t):
        """Map wall-frame points ``(x, y)`` to the world at time ``t``."""
        a = self.angle(t)
        c, s = math.cos(a), math.sin(a)
        px, py = self.pivot
        u = self.shift(t)
        dx, dy = x - px, y - py
        return px + c * dx - s * dy + u[0], py + s * dx + c * dy + u[1]

    def to_wall(self, x, y, t):
        """Map world points to the wall frame at time ``t`` (inverse of :meth:`to_world`)."""
        a = self.angle(t)
        c, s = math.cos(a), math.sin(a)
        px, py = self.pivot
        u = self.shift(t)
        dx, dy = x - px - u[0], y - py - u[1]
        return px + c * dx + s * dy, py - s * dx + c * dy

    def velocity_at(self, x, y, t):
        """World velocity of the wall material at world points ``(x, y)``."""
        w = self.omega(t)
        ud = self.shift_velocity(t)
        px, py = self.pivot
        u = self.shift(t)
        return ud[0] - w * (y - py - u[1]), ud[1] + w * (x - px - u[0])

    def direction(self, vx, vy, t):
        """Rotate wall-frame directions to the world."""
        a = self.angle(t)
        c, s = math.cos(a), math.sin(a)
        return c * vx - s * vy, s * vx + c * vy


class Static(Motion):
    """A wall that never moves."""

    @property
    def is_static(self) -> bool:
        return True

    def kernel_row(self) -> np.ndarray:
        """No turn, no shift: ``[0, 0, 0, 0, 0, 0, inf]`` (see :meth:`Motion.kernel_row`).

        >>> Static().kernel_row().tolist()
        [0.0, 0.0, 0.0, 0.0, 0.0, 0.0, inf]
        """
        return np.array([0.0, 0.0, 0.0, 0.0, 0.0, 0.0, math.inf])

    def __repr__(self):
        return "Static()"


#: the largest |velocity|, |rate|, |start| and finite |stop| a motion accepts: beyond, the displacement
#: velocity * (t - start) of an ordinary time t overflows float64
MOTION_LIMIT = 1e100


def _check_size(owner: str, name: str, value, what: str):
    if np.any(np.abs(value) > MOTION_LIMIT):
        raise GranularError(f"{owner}: {name} must be within +-{MOTION_LIMIT:g}, got {value!r}; beyond it the "
                            f"motion's {what} overflows float64; rescale your units")
    return value


def _check_stop(owner: str, start: float, stop) -> float:
    """``stop`` as a float: a real number (``math.inf`` allowed, NaN not) greater than ``start``."""
    if isinstance(stop, bool) or not isinstance(stop, (Real, np.floating, np.integer)):
        raise GranularError(f"{owner}: stop must be a real number (math.inf for never), got {stop!r}; "
                            "pass e.g. stop=math.inf")
    try:
        value = float(stop)
    except OverflowError:
        value = math.inf if stop > 0 else -math.inf
    if not value > start:      # NaN fails this too
        raise GranularError(f"{owner}: stop must be > start, got start={start}, stop={stop!r}; "
                            "pass a later stop, or math.inf for a motion that never ends")
    if value != math.inf:
        _check_size(owner, "stop", value, "time window")
    return value


def _ramp(t, start, stop):
    return min(max(t, start), stop) - start


class Translation(Motion):
    """Translate with constant ``velocity`` between ``start`` and ``stop`` (at rest otherwise).

    Parameters
    ----------
    velocity : (2,) array_like [length/time]
    start, stop : float
        Time window of the motion (``stop`` may be ``inf``); ``stop > start``.

    Velocity, start and a finite stop must lie within :data:`MOTION_LIMIT` in magnitude (else the
    displacement overflows float64), or :class:`~granular.errors.GranularError` is raised.
    """

    def __init__(self, velocity, start: float = 0.0, stop: float = math.inf):
        self.velocity = _check_size("Translation", "velocity", check_array("Translation", "velocity", velocity, (2,)),
                                    "displacement")
        self.start = _check_size("Translation", "start", check_finite("Translation", "start", start), "time window")
        self.stop = _check_stop("Translation", self.start, stop)

    def shift(self, t):
        return self.velocity * _ramp(t, self.start, self.stop)

    def shift_velocity(self, t):
        return self.velocity.copy() if self.start <= t < self.stop else np.zeros(2)

    def kernel_row(self) -> np.ndarray:
        """``[0, 0, 0, v_x, v_y, start, stop]`` (see :meth:`Motion.kernel_row`).

        >>> Translation(velocity=(0.5, 0.0), stop=2.0).kernel_row().tolist()
        [0.0, 0.0, 0.0, 0.5, 0.0, 0.0, 2.0]
        """
        return np.array([0.0, 0.0, 0.0, self.velocity[0], self.velocity[1], self.start, self.stop])

    def __repr__(self):
        return f"Translation(velocity={self.velocity.tolist()}, start={self.start}, stop={self.stop})"


class Rotation(Motion):
    """Rotate about ``pivot`` at constant ``rate`` [rad/time] between ``start`` and ``stop``.

    A positive rate turns counter-clockwise. Raising the *left* end of a floor
    about its *right* corner (the paper's tilting test) is a clockwise turn:
    ``rate < 0``.
    """

    def __init__(self, pivot, rate: float, start: float = 0.0, stop: float = math.inf):
        self.pivot = check_array("Rotation", "pivot", pivot, (2,))
        self.rate = _check_size("Rotation", "rate", check_finite("Rotation", "rate", rate), "angle")
        self.start = _check_size("Rotation", "start", check_finite("Rotation", "start", start), "time window")
        self.stop = _check_stop("Rotation", self.start, stop)

    def angle(self, t):
        return self.rate * _ramp(t, self.start, self.stop)

    def omega(self, t):
        return self.rate if self.start <= t < self.stop else 0.0

    def kernel_row(self) -> np.ndarray:
        """``[pivot_x, pivot_y, rate, 0, 0, start, stop]`` (see :meth:`Motion.kernel_row`).

        >>> Rotation(pivot=(1.0, 0.0), rate=-0.1).kernel_row().tolist()
        [1.0, 0.0, -0.1, 0.0, 0.0, 0.0, inf]
        """
        return np.array([self.pivot[0], self.pivot[1], self.rate, 0.0, 0.0, self.start, self.stop])

    def __repr__(self):
        return f"Rotation(pivot={self.pivot.tolist()}, rate={self.rate}, start={self.start}, stop={self.stop})"


#: what a motion computes: a class that overrides one of them below the class that writes its
#: :meth:`Motion.kernel_row` may move differently from that row (see :func:`kernel_row_of`)
MOTION_METHODS = ("angle", "omega", "shift", "shift_velocity", "is_static", "to_world", "to_wall", "velocity_at",
                  "direction")


@functools.lru_cache(maxsize=None)
def _motion_rule(cls) -> str:
    """Why the class's kernel rows cannot describe its motions (the rule of :func:`kernel_row_of`), or ""; once a class."""
    home, where, method = override_below(cls, "kernel_row", MOTION_METHODS)
    if home is None or home is Motion:
        return f"{cls.__name__} writes no kernel_row() (a rate about a pivot and a velocity in a time window)"
    if where is not None:
        return (f"{where.__name__} overrides {method} but inherits kernel_row() from {home.__name__}, which then "
                f"need not describe it; write {where.__name__}.kernel_row() (the [pivot_x, pivot_y, rate, v_x, v_y, "
                "start, stop] it moves by, or None if it is not of that form)")
    return ""


def kernel_row_of(motion) -> np.ndarray | str:
    """The motion's :meth:`Motion.kernel_row` if it describes the motion, else a str saying why not (the rule and the fix).

    The compiled engine moves a wall by this row and by nothing else. The row describes the motion when
    the class that writes ``kernel_row`` is the class (or a subclass of the class) that writes each of
    :data:`MOTION_METHODS`: a subclass of :class:`Rotation` that changes :meth:`~Motion.angle` without a
    row of its own does not run compiled as the rotation it no longer is.

    Example
    -------
    >>> kernel_row_of(Translation(velocity=(1.0, 0.0))).tolist()
    [0.0, 0.0, 0.0, 1.0, 0.0, 0.0, inf]
    >>> class Wobble(Rotation):
    ...     def angle(self, t):
    ...         return 0.1 * math.sin(t)
    >>> print(kernel_row_of(Wobble(pivot=(0.0, 0.0), rate=0.1)))
    Wobble overrides angle but inherits kernel_row() from Rotation, which then need not describe it; write Wobble.kernel_row() (the [pivot_x, pivot_y, rate, v_x, v_y, start, stop] it moves by, or None if it is not of that form)
    """
    name = type(motion).__name__
    why = _motion_rule(type(motion))
    if why:
        return why
    row = motion.kernel_row()
    if row is None:
        return f"{name}.kernel_row() gives None (it is not a rate about a pivot and a velocity in a time window)"
    row = np.asarray(row, dtype=np.float64)
    if row.shape != (7,) or np.isnan(row).any():
        return (f"{name}.kernel_row() must give 7 numbers [pivot_x, pivot_y, rate, v_x, v_y, start, stop], got "
                f"{row.tolist()!r:.80}")
    return row
