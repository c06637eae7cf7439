"""``granular.testing.engines.hold`` freezes any wall motion through the motion contract, not by its class.

A motion whose :func:`~granular.walls.kernel_row_of` gives a row is held by a motion of that row whose window
ends at ``t`` (so an engine with kernels for it still runs the held scene); any other motion by a wrapper that
answers with its pose at ``t``. Either way the held wall stays where the motion had it at ``t``, at rest.
"""

import math

import numpy as np
import pytest

from granular.testing.engines import hold
from granular.walls import Motion, Rotation, Static, Translation, kernel_row_of


class Swing(Motion):
    """A user's motion of the kernels' form: turning at 0.2 rad per time unit about (1, 0) while drifting at (0.1, 0.3),
    from t = 0.5 to t = 4."""

    pivot = np.array([1.0, 0.0])

    def _tau(self, t):
        return min(max(t, 0.5), 4.0) - 0.5

    def kernel_row(self):
        return np.array([1.0, 0.0, 0.2, 0.1, 0.3, 0.5, 4.0])

    def angle(self, t):
        return 0.2 * self._tau(t)

    def omega(self, t):
        return 0.2 if 0.5 <= t < 4.0 else 0.0

    def shift(self, t):
        return np.array([0.1, 0.3]) * self._tau(t)

    def shift_velocity(self, t):
        return np.array([0.1, 0.3]) if 0.5 <= t < 4.0 else np.zeros(2)


class Wobble(Rotation):
    """A rotation whose angle is changed to 0.1 sin(t) without a row of its own: no kernel row describes it."""

    def angle(self, t):
        return 0.1 * math.sin(t)

    def omega(self, t):
        return 0.1 * math.cos(t)


X, Y = np.array([0.0, 2.0, -1.5]), np.array([0.0, 1.0, 3.0])     # wall-frame points


@pytest.mark.parametrize("motion", [Swing(), Wobble(pivot=(0.5, 0.0), rate=0.3),
                                    Rotation(pivot=(1.0, 2.0), rate=-0.4, stop=5.0),
                                    Translation(velocity=(0.5, -0.2), start=1.0)],
                         ids=["row", "no-row", "rotation", "translation"])
def test_a_held_motion_stays_where_the_motion_had_it_at_rest(motion):
    t = 2.0
    held = hold(motion, t)
    wx, wy = motion.to_world(X, Y, t)
    for later in (t, 3.0, 10.0):
        hx, hy = held.to_world(X, Y, later)
        assert np.array_equal(hx, wx) and np.array_equal(hy, wy)          # the same pose, to the bit
        vx, vy = held.velocity_at(wx, wy, later)
        assert np.all(vx == 0.0) and np.all(vy == 0.0) and held.omega(later) == 0.0


def test_a_motion_with_a_row_is_held_by_a_row_and_one_without_by_a_wrapper():
    row = kernel_row_of(hold(Swing(), 2.0))
    assert not isinstance(row, str) and row.tolist() == [1.0, 0.0, 0.2, 0.1, 0.3, 0.5, 2.0]   # the window ends at t
    assert isinstance(kernel_row_of(hold(Wobble(pivot=(0.5, 0.0), rate=0.3), 2.0)), str)
    assert type(hold(Rotation(pivot=(0.0, 0.0), rate=0.5), 2.0)) is Rotation
    assert type(hold(Translation(velocity=(1.0, 0.0)), 2.0)) is Translation
    assert type(hold(Swing(), 0.25)) is Static                               # not started by t: never moves
    s = Static()
    assert hold(s, 2.0) is s
