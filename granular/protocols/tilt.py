r"""Tilting: turn the floor (and the walls attached to it) slowly about a pivot until an avalanche."""

from __future__ import annotations

import math
import time

import numpy as np

from ..errors import GranularError, check_positive
from ..walls import Rotation
from .base import (Protocol, ProtocolReport, RestCriterion, energy_scale, kinetic_energy_per_grain, run_chunk,
                   steps_until)

__all__ = ["Tilt", "relative_kinetic_energy_per_grain"]


def relative_kinetic_energy_per_grain(sim, pivot, omega) -> float:
    r"""Kinetic energy per free grain in the frame turning with the floor, in units of m g d.

    .. math:: \mathbf v' = \mathbf v - \Omega\,\hat z\times(\mathbf X - \mathbf P),\qquad \omega' = \omega - \Omega

    A pile carried rigidly by the tilting floor has zero relative kinetic energy;
    an avalanche has a lot.
    """
    st = sim.state
    free = ~st.fixed
    if not free.any():
        return 0.0
    x, y = st.q[0][free] - pivot[0], st.q[1][free] - pivot[1]
    vx = st.v[0][free] + omega * y
    vy = st.v[1][free] - omega * x
    w = st.v[2][free] - omega
    e = 0.5 * np.sum(st.mass[free] * (vx * vx + vy * vy) + st.inertia[free] * w * w)
    return float(e) / int(free.sum()) / energy_scale(sim)


class Tilt(Protocol):
    r"""Tilt the pile slowly until an avalanche; report the tilting angle.

    The paper raises the left end of the floor by turning it clockwise about
    its right corner, "adiabatically", and records the angle at which the
    kinetic energy jumps. Two ways to do this are offered:

    ``mode="gravity"`` (default)
        Turn the gravity vector instead of the container:
        :math:`\mathbf g(\theta) = g(\sin\theta, -\cos\theta)`. For a rigid
        container this is exactly the paper's test seen from the container's
        frame, minus the inertial forces of the turning frame (centrifugal,
        Euler, Coriolis), which vanish in the adiabatic limit the paper asks
        for. It is the cheapest correct model of the scene: no wall moves, and no
        transient from suddenly setting a long floor in motion.
    ``mode="walls"``
        Turn the named walls about ``pivot`` (default: the floor's right end)
        with a :class:`~granular.walls.Rotation`. The kinetic energy is then
        measured in the turning frame (:func:`relative_kinetic_energy_per_grain`);
        detection starts after ``warmup`` time units, when the grains have
        picked up the floor's motion.

    Every ``check_interval`` the kinetic energy per grain (units of m g d) is
    compared with ``avalanche_threshold``; the tilt stops at the first check
    above it and the tilt angle θ is reported. The rate matters: a pile needs
    tens of :math:`\sqrt{d/g}` to respond, so a fast tilt overshoots; rates are
    in degrees per :math:`\sqrt{d/g}` and the default 0.05 turns by 1° while a
    typical avalanche develops (20 time units).

    Parameters
    ----------
    walls : sequence of str, default ("floor", "left")
        Walls that turn (``mode="walls"`` only).
    rate : float, default 0.05
        Degrees per :math:`\sqrt{d/g}`.
    max_angle : float, default 45
        Give up (report not completed) at this tilt [deg].
    avalanche_threshold : float, default 1e-2
        Kinetic energy per grain [m g d] that counts as an avalanche: 100 times the
        default rest threshold, well above the slow creep of a pile held only by
        viscous friction (about 1e-4 to 1e-3 with the paper's law).
    check_interval : float, optional
        In time units; default 2 :math:`\sqrt{d/g}`.
    mode : "gravity" or "walls"
    pivot : (2,) array_like, optional
    warmup : float, default 20
        Time units without detection at the start (``mode="walls"``).

    Example
    -------
    >>> Tilt(rate=1.0).rate
    1.0
    """

    name = "tilt"

    def __init__(self, walls=("floor", "left"), *, rate: float = 0.05, max_angle: float = 45.0,
                 avalanche_threshold: float = 1e-2, check_interval: float | None = None, mode: str = "gravity",
                 pivot=None, warmup: float = 20.0, floor: str = "floor"):
        self.walls = (walls,) if isinstance(walls, str) else tuple(walls)
        self.rate = check_positive("Tilt", "rate", rate, "pass a tilting rate in degrees per sqrt(d/g)")
        self.max_angle = check_positive("Tilt", "max_angle", max_angle)
        if self.max_angle >= 90:
            raise GranularError(f"Tilt: max_angle must be < 90 degrees, got {max_angle}")
        self.avalanche_threshold = check_positive("Tilt", "avalanche_threshold", avalanche_threshold)
        self.check_interval = None if check_interval is None else check_positive("Tilt", "check_interval",
                                                                                check_interval)
        if mode not in ("gravity", "walls"):
            raise GranularError(f"Tilt: mode must be 'gravity' or 'walls', got {mode!r}")
        self.mode = mode
        self.pivot = pivot
        self.warmup = float(warmup)
        self.floor = floor

    def execute(self, sim, progress=None) -> ProtocolReport:
        """Tilt until an avalanche or ``max_angle``; resumable (the progress holds the start, the angle, the chunk)."""
        w0 = time.perf_counter()
        ts = self.resume_state()
        tu = RestCriterion.time_unit(sim)
        omega = math.radians(self.rate) / tu   # tilt rate [rad/time]
        if "t0" not in ts:
            ts.update(t0=sim.t, s0=sim.state.step, g0=sim.gravity.tolist(), pivot=None, angle=0.0, history=[],
                      t_end=None, chunk_end=None)
            if self.mode == "walls":
                floor = sim.wall(self.floor)
                pts = floor.element_positions(sim.t)
                pivot = pts[:, int(np.argmax(pts[0]))].copy() if self.pivot is None else np.asarray(self.pivot, float)
                ts["pivot"] = pivot.tolist()
                motion = Rotation(pivot=pivot, rate=-omega, start=sim.t)   # clockwise: raises the left end
                for name in self.walls:
                    sim.set_motion(name, motion)
        t0 = ts["t0"]
        g0 = np.asarray(ts["g0"], dtype=float)
        pivot = None if ts["pivot"] is None else np.asarray(ts["pivot"], dtype=float)
        gmag = float(np.hypot(*g0))
        base = math.atan2(g0[0], -g0[1])       # 0 for gravity straight down
        dt_check = (self.check_interval or 2.0) * tu
        # gravity is turned in small steps between short runs (observers only read)
        n_sub = max(1, int(round(dt_check / sim.dt / 10)))

        def advance(t_end):
            if self.mode == "walls":
                run_chunk(sim, ts, t_end)
                return
            while ts["chunk_end"] is not None or sim.t < t_end - 1e-12 * max(1.0, abs(t_end)):
                if ts["chunk_end"] is None:   # (a resumed chunk runs under the gravity saved with it)
                    th = base + omega * (sim.t - t0)
                    sim.set_gravity((gmag * math.sin(th), -gmag * math.cos(th)))
                    ts["chunk_end"] = sim.state.step + min(n_sub, max(1, steps_until(sim, t_end)))
                run_chunk(sim, ts, t_end)

        history = ts["history"]
        avalanche = False
        angle = ts["angle"]
        try:
            while True:
                if ts["t_end"] is None:
                    ts["t_end"] = sim.t + dt_check
                advance(ts["t_end"])
                ts["t_end"] = None
                angle = ts["angle"] = math.degrees(omega * (sim.t - t0))
                if self.mode == "walls":
                    kappa = relative_kinetic_energy_per_grain(sim, pivot, -omega)
                    armed = sim.t - t0 >= self.warmup * tu
                else:
                    kappa = kinetic_energy_per_grain(sim)
                    armed = True
                history.append([sim.t, angle, kappa])
                if progress is not None:
                    progress(self.name, sim, kappa)
                if armed and kappa > self.avalanche_threshold:
                    avalanche = True
                    break
                if angle >= self.max_angle:
                    break
        finally:
            if self.mode == "walls":
                for name in self.walls:      # the floor stays where it is
                    sim.wall(name).motion.stop = sim.t
        msg = "" if avalanche else f"no avalanche up to {self.max_angle} degrees"
        return ProtocolReport(self.name, avalanche, sim.t - t0, time.perf_counter() - w0, sim.state.step - ts["s0"],
                              msg, {"tilt_angle": angle, "mode": self.mode, "rate_deg_per_time_unit": self.rate,
                                    "pivot": None if pivot is None else pivot.tolist(),
                                    "gravity_after": sim.gravity.tolist(), "history": history})
