r"""Remove a wall (the paper's right wall) and let the grains relax to a new rest state."""

from __future__ import annotations

import time

import numpy as np

from ..errors import GranularError
from .base import Protocol, ProtocolReport, RestCriterion, kinetic_energy_per_grain

__all__ = ["RemoveWall", "retire_escaped"]


def retire_escaped(sim, below: float) -> np.ndarray:
    """Freeze grains whose centre fell below ``below``; return the indices newly frozen.

    Grains that roll off the end of the floor fall forever; left free they would
    keep the kinetic energy high so the pile would never count as at rest. They
    are frozen where they are, excluded from energies and measurements, and counted.
    """
    st = sim.state
    gone = np.flatnonzero((st.q[1] < below) & ~st.fixed)
    if gone.size:
        sim.freeze(gone)
    return gone


class RemoveWall(Protocol):
    r"""Remove walls by name, then run until at rest.

    Parameters
    ----------
    names : str or sequence of str, default "right"
        Walls to remove (``("left", "right")`` for the paper's two-sided pile).
    rest : RestCriterion, optional
    escape_depth : float, optional
        Grains whose centre falls more than this below the lowest point of the
        remaining floor are retired (frozen and counted, see :func:`retire_escaped`);
        default 2 mean site diameters.
    floor : str, default "floor"
        Name of the floor wall (for the escape level).

    Example
    -------
    >>> RemoveWall("right").names
    ('right',)
    """

    name = "remove-wall"

    def __init__(self, names=("right",), *, rest: RestCriterion | None = None, escape_depth: float | None = None,
                 floor: str = "floor"):
        self.names = (names,) if isinstance(names, str) else tuple(names)
        if not self.names:
            raise GranularError("RemoveWall: give at least one wall name")
        self.rest = rest or RestCriterion()
        self.escape_depth = escape_depth
        self.floor = floor

    def execute(self, sim, progress=None) -> ProtocolReport:
        """Remove the walls (unless resuming), run until at rest, retiring grains that fall off the floor."""
        w0 = time.perf_counter()
        rs = self.resume_state()
        if "level" not in rs:
            rs.update(t0=sim.t, s0=sim.state.step)
            for n in self.names:
                sim.remove_wall(n)
            depth = self.escape_depth if self.escape_depth is not None else 4.0 * float(np.mean(sim.state.site_radius))
            try:
                level = float(sim.wall(self.floor).element_positions(sim.t)[1].min()) - depth
            except GranularError:
                level = -np.inf
            rs.update(level=level, retired=[], rest={})
        level = -np.inf if rs["level"] is None else rs["level"]      # JSON keeps no infinities
        retired = rs["retired"]
        settled, hist = self.run_until_rest(sim, self.rest, progress, state=rs["rest"],
                                            on_check=lambda s: retired.append(retire_escaped(s, level).tolist()))
        retired.append(retire_escaped(sim, level).tolist())
        escaped = np.array([b for batch in retired for b in batch], dtype=int)
        lost = int(escaped.size)
        kappa = kinetic_energy_per_grain(sim)
        msg = "" if settled else (
            f"after removing {self.names} the grains did not come to rest within {self.rest.limit(sim):.3g}: "
            f"kinetic energy per grain {kappa:.3g} m g d > {self.rest.threshold:.3g}")
        if lost:
            msg = (msg + "; " if msg else "") + f"{lost} grains fell off the floor and were retired"
        return ProtocolReport(self.name, settled, sim.t - rs["t0"], time.perf_counter() - w0, sim.state.step - rs["s0"], msg,
                              {"removed": list(self.names), "escaped": lost, "escaped_bodies": escaped.tolist(), "kinetic_history": hist,
                               "kinetic_per_grain": kappa})
