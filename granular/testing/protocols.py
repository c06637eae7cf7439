r"""Conformance check for protocols: run :func:`check_protocol` on your own :class:`~granular.protocols.Protocol`.

A protocol is one step of an experiment with its own stopping rule (see
:mod:`granular.protocols.base`). Its physics is up to you; what the rest of
``granular`` relies on is its bookkeeping, and that is what this check checks:

``interface``
    ``make_protocol()`` returns a :class:`~granular.protocols.base.Protocol` with a
    ``name`` of its own (a non-empty string other than the base class's ``"protocol"``).
``report``
    ``execute(sim, progress=...)`` returns a :class:`~granular.protocols.base.ProtocolReport`
    whose ``name`` is the protocol's, ``completed`` a bool, ``message`` a string and ``data`` a dict.
``bookkeeping``
    The report's ``steps`` and ``sim_time`` are the steps and simulated time the simulation
    actually advanced; ``wall_time`` is finite and not negative.
``progress``
    Every call of the ``progress`` callback is ``progress(name, sim, kappa)`` with the
    protocol's name, the simulation and a real number.
``json``
    ``report.to_dict()`` can be written as JSON (:func:`granular.io.to_jsonable`), as the
    experiment runners do.
``finite``
    Positions and velocities are finite afterwards.
``reproducible``
    A fresh protocol on a fresh simulation ends in a bit-identical state, with the same
    ``completed``, ``steps`` and ``data`` keys: a protocol must take its randomness from an
    explicit seed, never from a global state.

Example
-------
The shipped :class:`~granular.protocols.remove_wall.RemoveWall` on the default scene (a box of 12 disks):

>>> from granular.protocols import RemoveWall, RestCriterion
>>> from granular.testing.protocols import check_protocol
>>> report = check_protocol(lambda: RemoveWall("right", rest=RestCriterion(threshold=1e-2)))
>>> report.name, report.completed
('remove-wall', True)
"""

from __future__ import annotations

import json
import math
from numbers import Real
from typing import Callable

import numpy as np

__all__ = ["check_protocol", "default_scene", "PROTOCOL_CHECKS"]

#: the checks of :func:`check_protocol`, in order, with what each asserts
PROTOCOL_CHECKS = {
    "interface": "make_protocol() returns a Protocol with a name of its own",
    "report": "execute() returns a ProtocolReport named after the protocol",
    "bookkeeping": "the report's steps and sim_time are what the simulation advanced",
    "progress": "progress is called as progress(name, sim, kappa)",
    "json": "report.to_dict() can be written as JSON",
    "finite": "positions and velocities are finite afterwards",
    "reproducible": "a fresh protocol on a fresh simulation ends in a bit-identical state",
}


def default_scene():
    """A small box (8 x 8 diameters) with 12 frictional unit disks in two rows, in dimensionless units.

    Flat walls named ``floor``, ``left`` and ``right``; a linear spring-dashpot law with friction;
    gravity 9.81 downwards. Every call builds a new, identical simulation.

    Example
    -------
    >>> sim = default_scene()
    >>> sim.state.n_bodies, [w.name for w in sim.walls]
    (12, ['floor', 'left', 'right'])
    """
    from ..contact_laws import LinearSpringDashpot
    from ..grains import Disk
    from ..simulation import Simulation
    from ..walls import FlatWall

    walls = [FlatWall((0.0, 0.0), (8.0, 0.0), name="floor"), FlatWall((0.0, 0.0), (0.0, 8.0), name="left"),
             FlatWall((8.0, 0.0), (8.0, 8.0), name="right")]
    sim = Simulation(law=LinearSpringDashpot(stiffness=2e3, damping=40.0, friction=0.5), walls=walls,
                     gravity=(0.0, -9.81))
    positions = [[0.8 + 1.28 * k + 0.3 * row, 0.6 + 1.1 * row] for row in range(2) for k in range(6)]
    sim.add_grains(Disk(diameter=1.0, mass=1.0), positions=positions)
    return sim


def _fail(check: str, protocol, message: str):
    raise AssertionError(f"check_protocol[{check}] failed for {protocol!r}: {message}")


def _run(make_protocol, make_simulation):
    from ..protocols.base import Protocol

    protocol = make_protocol()
    if not isinstance(protocol, Protocol):
        _fail("interface", protocol, f"make_protocol() must return a Protocol instance, got {type(protocol).__name__}; "
                                     "subclass granular.protocols.Protocol")
    sim = make_simulation()
    calls = []
    t0, s0 = sim.t, sim.state.step
    report = protocol.execute(sim, progress=lambda *args: calls.append(args))
    return protocol, sim, report, calls, t0, s0


def check_protocol(make_protocol: Callable, make_simulation: Callable | None = None, *,
                   skip: tuple[str, ...] = ()):
    """Run every check on the protocol that ``make_protocol()`` builds; return the first run's report.

    Parameters
    ----------
    make_protocol : callable
        ``make_protocol()`` returns a new protocol (it is called twice, for the
        reproducibility check, so it must not hand out one shared, stateful object).
    make_simulation : callable, optional
        ``make_simulation()`` returns a new simulation to run it on; default
        :func:`default_scene`.
    skip : tuple of str
        Names of checks (:data:`PROTOCOL_CHECKS`) to skip, with a reason in your test.

    Returns
    -------
    ProtocolReport
        The report of the first run.

    Raises
    ------
    AssertionError
        Naming the failed check (``check_protocol[<name>]``) and the numbers.
    """
    from ..io import to_jsonable
    from ..protocols.base import ProtocolReport

    unknown = set(skip) - set(PROTOCOL_CHECKS)
    if unknown:
        raise ValueError(f"check_protocol: unknown checks to skip {sorted(unknown)}; known: {list(PROTOCOL_CHECKS)}")
    make_simulation = default_scene if make_simulation is None else make_simulation
    protocol, sim, report, calls, t0, s0 = _run(make_protocol, make_simulation)

    def on(name):
        return name not in skip

    if on("interface"):
        name = getattr(protocol, "name", None)
        if not isinstance(name, str) or not name or name == "protocol":
            _fail("interface", protocol, f"name must be a non-empty string of its own, got {name!r}; "
                                         "set a class attribute, e.g. name = \"tap\"")
    if on("report"):
        if not isinstance(report, ProtocolReport):
            _fail("report", protocol, f"execute() must return a ProtocolReport, got {type(report).__name__}")
        if report.name != protocol.name:
            _fail("report", protocol, f"the report is named {report.name!r}, the protocol {protocol.name!r}")
        if not isinstance(report.completed, (bool, np.bool_)):
            _fail("report", protocol, f"completed must be a bool, got {report.completed!r}")
        if not isinstance(report.message, str) or not isinstance(report.data, dict):
            _fail("report", protocol, f"message must be a str and data a dict, got {type(report.message).__name__} "
                                      f"and {type(report.data).__name__}")
    if on("bookkeeping"):
        steps, elapsed = sim.state.step - s0, sim.t - t0
        if report.steps != steps:
            _fail("bookkeeping", protocol, f"the report says {report.steps} steps, the simulation advanced {steps}")
        if not math.isclose(report.sim_time, elapsed, rel_tol=1e-12, abs_tol=1e-12 * max(1.0, abs(sim.t))):
            _fail("bookkeeping", protocol, f"the report says sim_time {report.sim_time!r}, the simulation advanced "
                                           f"{elapsed!r}")
        if not (isinstance(report.wall_time, Real) and math.isfinite(report.wall_time) and report.wall_time >= 0):
            _fail("bookkeeping", protocol, f"wall_time must be finite and >= 0, got {report.wall_time!r}")
    if on("progress"):
        for args in calls:
            ok = (len(args) == 3 and args[0] == protocol.name and args[1] is sim and isinstance(args[2], Real))
            if not ok:
                _fail("progress", protocol, f"progress must be called as progress({protocol.name!r}, sim, kappa), "
                                            f"got progress{tuple(type(a).__name__ for a in args)}")
    if on("json"):
        try:
            json.dumps(to_jsonable(report.to_dict()), allow_nan=False)
        except (TypeError, ValueError) as err:
            _fail("json", protocol, f"report.to_dict() cannot be written as JSON: {err}")
    if on("finite"):
        if not (np.all(np.isfinite(sim.state.q)) and np.all(np.isfinite(sim.state.v))):
            _fail("finite", protocol, "the positions or velocities are not finite after the protocol ran")
    if on("reproducible"):
        protocol2, sim2, report2, _, _, _ = _run(make_protocol, make_simulation)
        if protocol2 is protocol:
            _fail("reproducible", protocol, "make_protocol() returned the same object twice; return a new one")
        same = (np.array_equal(sim.state.q, sim2.state.q) and np.array_equal(sim.state.v, sim2.state.v)
                and sim.t == sim2.t and report.completed == report2.completed and report.steps == report2.steps
                and sorted(report.data) == sorted(report2.data))
        if not same:
            dq = float(np.max(np.abs(sim.state.q - sim2.state.q))) if sim.state.q.shape == sim2.state.q.shape else "n/a"
            _fail("reproducible", protocol, f"two runs on identical simulations differ (steps {report.steps} vs "
                                            f"{report2.steps}, max |dq| {dq}); take randomness from an explicit seed")
    return report
