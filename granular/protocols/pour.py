r"""Pouring: place grains at random without overlap above a box, let them fall and settle."""

from __future__ import annotations

import math
import time

import numpy as np

from ..errors import GranularError, check_array
from ..grains.base import Grain
from ..grains.populations import as_generator
from .base import Protocol, ProtocolReport, RestCriterion, kinetic_energy_per_grain

__all__ = ["Pour", "random_placement"]


def random_placement(grains, region, rng, gap: float = 0.05):
    r"""Random non-overlapping positions and angles for ``grains`` inside ``region``.

    The region is cut into square cells of side :math:`2R_{max}(1+g)`
    (:math:`R_{max}` the largest bounding radius, :math:`g` the ``gap``); each grain
    gets its own randomly chosen cell, a random angle and a random offset inside
    the cell that keeps its bounding circle in the cell. No two grains can
    overlap, whatever their shapes, and the placement is reproducible from the
    generator.

    Parameters
    ----------
    grains : sequence of Grain
    region : (x0, x1, y0, y1)
        Rectangle to fill [length]; it must hold at least ``len(grains)`` cells.
    rng : numpy.random.Generator or int
    gap : float
        Relative clearance between cells.

    Returns
    -------
    positions : (n, 2) float64
    angles : (n,) float64

    Example
    -------
    >>> from granular import Dimer
    >>> pos, ang = random_placement([Dimer(0.5)] * 4, (0.0, 10.0, 0.0, 10.0), rng=0)
    >>> pos.shape, bool(np.all((pos > 0) & (pos < 10)))
    ((4, 2), True)
    """
    rng = as_generator(rng, "random_placement")
    x0, x1, y0, y1 = map(float, region)
    n = len(grains)
    rb = np.array([g.bounding_radius for g in grains])
    cell = 2.0 * float(rb.max()) * (1.0 + gap)
    nx = int((x1 - x0) // cell)
    ny = int((y1 - y0) // cell)
    if nx * ny < n:
        raise GranularError(
            f"random_placement: the region {region} holds {max(nx, 0) * max(ny, 0)} cells of side {cell:.3g}, "
            f"fewer than the {n} grains; make the region taller (at least {math.ceil(n / max(nx, 1)) * cell:.3g})")
    cells = rng.choice(nx * ny, size=n, replace=False)
    cx = x0 + (cells % nx + 0.5) * cell
    cy = y0 + (cells // nx + 0.5) * cell
    slack = np.maximum(0.5 * cell - rb * (1.0 + 0.5 * gap), 0.0)
    jitter = rng.uniform(-1.0, 1.0, (n, 2)) * slack[:, None]
    angles = rng.uniform(0.0, 2.0 * math.pi, n)
    return np.column_stack([cx, cy]) + jitter, angles


class Pour(Protocol):
    r"""Place grains at random above the box, let them fall under gravity, and wait until at rest.

    The report says whether the pile settled; if it did not within
    ``rest.max_time``, ``completed`` is False and the message gives the final
    kinetic energy, so a caller can decide (the CLI says so loudly).

    Parameters
    ----------
    grains : Grain or sequence of Grain
        The grains to pour (one template, repeated ``n`` times, or a list).
    region : (x0, x1, y0, y1)
        Where to place them; default: the box interior above ``floor`` up to
        whatever height holds all grains (see :meth:`default_region`).
    n : int, optional
        Number of grains when ``grains`` is one template.
    rng : numpy.random.Generator or int
        Seed of the placement (required: runs are reproducible).
    rest : RestCriterion, optional
        When the pile counts as settled (default :class:`RestCriterion`).
    velocity : (2,) array_like, optional
        Initial velocity of every grain (default zero: they fall from rest).

    Example
    -------
    >>> from granular import Disk, Simulation, LinearSpringDashpot, FlatWall
    >>> sim = Simulation(law=LinearSpringDashpot(stiffness=1e4, damping=30.0), gravity=(0, -9.81),
    ...                  walls=[FlatWall((0, 0), (6, 0)), FlatWall((0, 0), (0, 9), name="l"),
    ...                         FlatWall((6, 0), (6, 9), name="r")])
    >>> rep = Pour(Disk(1.0), n=10, region=(0.1, 5.9, 0.5, 8.9), rng=1,
    ...            rest=RestCriterion(threshold=1e-3)).execute(sim)
    >>> rep.completed, sim.state.n_bodies
    (True, 10)
    """

    name = "pour"

    def __init__(self, grains, region, *, n: int | None = None, rng=None, rest: RestCriterion | None = None,
                 velocity=None, gap: float = 0.05):
        if isinstance(grains, Grain):
            if n is None or not isinstance(n, (int, np.integer)) or n < 1:
                raise GranularError(f"Pour: with one grain template, n must be a positive int, got {n!r}")
            grains = [grains] * int(n)
        else:
            grains = list(grains)
            if not grains or not all(isinstance(g, Grain) for g in grains):
                raise GranularError("Pour: grains must be a Grain (with n=) or a non-empty sequence of Grains")
        if rng is None:
            raise GranularError("Pour: rng is required (an int seed or numpy.random.Generator) so that the pour "
                                "is reproducible; pass e.g. rng=1")
        self.grains = grains
        self.region = tuple(check_array("Pour", "region", region, (4,)))
        x0, x1, y0, y1 = self.region
        if not (x1 > x0 and y1 > y0):
            raise GranularError(f"Pour: region must be (x0, x1, y0, y1) with x1 > x0 and y1 > y0, got {self.region}")
        self.rng = as_generator(rng, "Pour")
        self.rest = rest or RestCriterion()
        self.velocity = None if velocity is None else check_array("Pour", "velocity", velocity, (2,))
        self.gap = gap

    def execute(self, sim, progress=None) -> ProtocolReport:
        """Place the grains (unless resuming after the placement), then run until at rest.

        The progress (:meth:`state_dict`) records the bodies poured and the
        generator's state after the placement, so a resumed pour neither places
        the grains twice nor changes what a later user of the same generator draws.
        """
        w0 = time.perf_counter()
        ps = self.resume_state()
        if "bodies" not in ps:
            t0, s0 = sim.t, sim.state.step
            pos, ang = random_placement(self.grains, self.region, self.rng, self.gap)
            vel = None if self.velocity is None else np.broadcast_to(self.velocity, pos.shape)
            bodies = sim.add_grains(self.grains, pos, angles=ang, velocities=vel)
            ps.update(t0=t0, s0=s0, bodies=[int(bodies[0]), int(bodies[-1]) + 1],
                      rng=self.rng.bit_generator.state, rest={})
        else:                             # resumed: the grains are in the loaded simulation already
            self.rng.bit_generator.state = ps["rng"]
        settled, hist = self.run_until_rest(sim, self.rest, progress, state=ps["rest"])
        kappa = kinetic_energy_per_grain(sim)
        msg = "" if settled else (
            f"pour did not settle within {self.rest.limit(sim):.3g} time units: kinetic energy per grain "
            f"{kappa:.3g} m g d > threshold {self.rest.threshold:.3g}; raise max_time or the threshold")
        return ProtocolReport(self.name, settled, sim.t - ps["t0"], time.perf_counter() - w0,
                              sim.state.step - ps["s0"], msg,
                              {"bodies": list(ps["bodies"]), "kinetic_history": hist, "kinetic_per_grain": kappa})
