r"""The :class:`Protocol` base class: one step of an experiment with its own stopping rule.

A protocol acts on a :class:`~granular.Simulation` (adds grains, removes or
moves walls, runs time) until its stopping rule says it is done, and returns a
:class:`ProtocolReport`. Protocols compose: ``Sequence([Pour(...), RemoveWall(...)])``
is itself a protocol.

Rest criterion
--------------
"At rest" is a choice, and with the paper's law (viscous shear, no static
friction) it matters: a pile creeps forever, so the measured angle depends on
when it is called static. ``granular`` makes the choice explicit and
scale-aware: the mean kinetic energy per free grain, in units of
:math:`\bar m\,|g|\,\bar d` (mean grain mass, gravity, mean site diameter),

.. math:: \kappa = \frac{E_{kin}/N}{\bar m |g| \bar d},

must stay below ``rest_threshold`` for ``hold`` consecutive checks, ``check_interval``
apart in time. The paper stopped at a total of :math:`\sim 10^{-6}` J for 300
grains of 1 g and 1 mm under g = 10 m/s² (its p. 5), i.e.
:math:`\kappa \approx 3\times10^{-4}`; our default :math:`10^{-4}` is a little stricter.

Resuming
--------
A protocol keeps the progress of the :meth:`Protocol.execute` in flight in a
JSON-able dict, :meth:`Protocol.state_dict`: the times and step it started at,
the rest counter and energy history of :meth:`Protocol.run_until_rest`, the
step at which the chunk being run ends, and what is particular to it (a
:class:`~granular.protocols.Pour`'s placement and generator state, the escape
level of a :class:`~granular.protocols.RemoveWall`, a
:class:`~granular.protocols.Tilt`'s angle, the stage of a :class:`Sequence`).
Stored in a checkpoint's ``extra`` (:class:`~granular.checkpoint_file.Autosave`)
it lets a killed run continue: build the same protocol, ``load_state_dict``
the saved progress and ``execute`` it on the simulation loaded from the
checkpoint; the result is bit-identical to the run that was not interrupted
(:func:`~granular.checkpoint.run_resumable` does all of this).
All runs are made in whole numbers of steps, so a resumed chunk ends at the
same step as the original one.
"""

from __future__ import annotations

import math
import time
from abc import ABC, abstractmethod
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from ..errors import GranularError, check_positive

__all__ = ["Protocol", "ProtocolReport", "Sequence", "RestCriterion", "energy_scale", "kinetic_energy_per_grain",
           "steps_until", "run_chunk"]


def energy_scale(sim) -> float:
    r""":math:`\bar m |g| \bar d` of the free grains [energy] (1 if there is no gravity)."""
    st = sim.state
    free = ~st.fixed
    m = float(np.mean(st.mass[free])) if free.any() else 1.0
    g = float(np.hypot(*sim.gravity)) or 1.0
    d = 2.0 * float(np.mean(st.site_radius)) if st.n_sites else 1.0
    return m * g * d


def kinetic_energy_per_grain(sim) -> float:
    """Kinetic energy per free grain in units of :func:`energy_scale` (the :math:`\\kappa` above)."""
    n = int(np.count_nonzero(~sim.state.fixed))
    if n == 0:
        return 0.0
    return sim.kinetic_energy() / n / energy_scale(sim)


@dataclass
class RestCriterion:
    r"""Kinetic energy per grain below ``threshold`` (units of m g d) for ``hold`` checks in a row.

    Parameters
    ----------
    threshold : float, default 1e-4
    check_interval : float, optional
        Simulated time between checks; default :math:`2\sqrt{d/g}` (see :meth:`interval`).
    hold : int, default 3
    max_time : float, optional
        Give up after this simulated time (default :math:`1000\sqrt{d/g}`, see :meth:`limit`).
    """

    threshold: float = 1e-4
    check_interval: float | None = None
    hold: int = 3
    max_time: float | None = None

    def __post_init__(self):
        self.threshold = check_positive("RestCriterion", "threshold", self.threshold)
        if self.check_interval is not None:
            self.check_interval = check_positive("RestCriterion", "check_interval", self.check_interval)
        if self.max_time is not None:
            self.max_time = check_positive("RestCriterion", "max_time", self.max_time)
        if not isinstance(self.hold, int) or self.hold < 1:
            raise GranularError(f"RestCriterion: hold must be a positive int, got {self.hold!r}")

    @staticmethod
    def time_unit(sim) -> float:
        r"""The grain time scale :math:`\sqrt{\bar d/|g|}`."""
        g = float(np.hypot(*sim.gravity)) or 1.0
        d = 2.0 * float(np.mean(sim.state.site_radius))
        return math.sqrt(d / g)

    def interval(self, sim) -> float:
        return self.check_interval if self.check_interval is not None else 2.0 * self.time_unit(sim)

    def limit(self, sim) -> float:
        return self.max_time if self.max_time is not None else 1000.0 * self.time_unit(sim)


@dataclass
class ProtocolReport:
    """What a protocol did: its name, whether it reached its goal, times, and measurements."""

    name: str
    completed: bool
    sim_time: float
    wall_time: float
    steps: int
    message: str = ""
    data: dict[str, Any] = field(default_factory=dict)

    def to_dict(self) -> dict:
        return {"name": self.name, "completed": self.completed, "sim_time": self.sim_time,
                "wall_time": self.wall_time, "steps": self.steps, "message": self.message, **self.data}

    @classmethod
    def from_dict(cls, d: dict) -> "ProtocolReport":
        """The report ``to_dict`` gave (e.g. read back from a checkpoint).

        Example
        -------
        >>> r = ProtocolReport("pour", True, 0.5, 1.2, 100, data={"bodies": [0, 3]})
        >>> ProtocolReport.from_dict(r.to_dict()) == r
        True
        """
        d = dict(d)
        head = [d.pop(k) for k in ("name", "completed", "sim_time", "wall_time", "steps")]
        return cls(*head, message=d.pop("message", ""), data=d)


def steps_until(sim, until: float) -> int:
    """The number of steps ``sim.run(until=until)`` makes from the current time (the same formula)."""
    return max(0, int(math.ceil((float(until) - sim.state.t) / sim.dt - 1e-9)))


def run_chunk(sim, state: dict, until: float) -> None:
    """Run to ``until`` as a resumable chunk: its end step is recorded in ``state["chunk_end"]`` first.

    If ``state`` already holds a chunk end (the progress loaded from a checkpoint
    written during that chunk), only the steps left are run. ``chunk_end`` is
    None again when the chunk is done.
    """
    if state.get("chunk_end") is None:
        state["chunk_end"] = sim.state.step + steps_until(sim, until)
    left = state["chunk_end"] - sim.state.step
    if left > 0:
        sim.run(steps=left)
    state["chunk_end"] = None


class Protocol(ABC):
    """Base class of experiment steps.

    Subclasses implement :meth:`execute`, which returns a :class:`ProtocolReport`;
    :meth:`run_until_rest` is the shared "run until at rest" loop.
    """

    name = "protocol"
    _state: dict | None = None       # progress of the execute in flight (see state_dict)
    _resume: dict | None = None      # progress to continue from at the next execute (see load_state_dict)

    @abstractmethod
    def execute(self, sim, progress=None) -> ProtocolReport:
        """Carry out the protocol on ``sim``."""

    def __call__(self, sim, progress=None) -> ProtocolReport:
        return self.execute(sim, progress=progress)

    # progress, for checkpoints ---------------------------------------------------------
    def state_dict(self) -> dict:
        """The progress of the current (or last) :meth:`execute`, JSON-able; ``{}`` before the first.

        It is the live record the protocol updates as it goes, so a checkpoint
        written during a run (by an observer) stores where the protocol stands.
        """
        return {} if self._state is None else self._state

    def load_state_dict(self, state: dict) -> None:
        """Make the next :meth:`execute` continue from ``state`` (a :meth:`state_dict` read back).

        The simulation it is executed on must be the one saved together with
        ``state`` (:func:`~granular.checkpoint.load_checkpoint`).

        Example
        -------
        >>> from granular.protocols import RemoveWall
        >>> RemoveWall("right").load_state_dict({"protocol": "pour"})
        Traceback (most recent call last):
        ...
        granular.errors.GranularError: RemoveWall.load_state_dict: the progress is of a 'pour', not a 'remove-wall'
        """
        if state and state.get("protocol", self.name) != self.name:
            raise GranularError(f"{type(self).__name__}.load_state_dict: the progress is of a "
                                f"{state.get('protocol')!r}, not a {self.name!r}")
        self._resume = dict(state) if state else None

    def resume_state(self) -> dict:
        """Call at the start of :meth:`execute`: the dict to keep its progress in, updated in place.

        It is the state loaded by :meth:`load_state_dict` when resuming, else a new
        ``{"protocol": name}``; :meth:`state_dict` returns it while the protocol runs.
        A resumable ``execute`` records in it what it has done (before each run of
        the simulation) and skips what is recorded; see :class:`~granular.protocols.Pour`.
        """
        state, self._resume = self._resume or {"protocol": self.name}, None
        self._state = state
        return state

    # shared loop --------------------------------------------------------------------
    def run_until_rest(self, sim, rest: RestCriterion, progress=None, on_check=None, state: dict | None = None,
                       measure=None):
        """Run in chunks of ``rest.interval`` until at rest or ``rest.limit`` is reached.

        Returns ``(settled, history)`` where history is a list of ``[t, kappa]``.
        ``on_check(sim)`` is called after every chunk (e.g. to retire escaped grains).
        ``measure(sim)`` is the :math:`\\kappa` compared with ``rest.threshold`` (default
        :func:`kinetic_energy_per_grain`, all free grains; a layered :class:`~granular.protocols.Pour`
        measures only the layer it released last).
        ``state`` is the dict that holds the loop's progress (start time, check
        interval, time limit, the counter of checks in a row below the threshold,
        the history, the end step of the chunk being run); pass one saved in a
        checkpoint to continue the loop where it was.
        """
        st = {} if state is None else state
        if "t0" not in st:
            st.update(t0=sim.t, interval=rest.interval(sim), limit=rest.limit(sim), below=0, history=[],
                      chunk_end=None)
        history = st["history"]
        while st["chunk_end"] is not None or sim.t - st["t0"] < st["limit"] - 1e-12:
            run_chunk(sim, st, sim.t + st["interval"])
            if on_check is not None:
                on_check(sim)
            kappa = kinetic_energy_per_grain(sim) if measure is None else float(measure(sim))
            history.append([sim.t, kappa])
            if progress is not None:
                progress(self.name, sim, kappa)
            st["below"] = st["below"] + 1 if kappa < rest.threshold else 0
            if st["below"] >= rest.hold:
                return True, history
        return False, history


class Sequence(Protocol):
    """Run protocols one after another; report a list.

    Example
    -------
    >>> Sequence([]).name
    'sequence'
    """

    name = "sequence"

    def __init__(self, steps):
        steps = list(steps)
        if not all(isinstance(s, Protocol) for s in steps):
            raise GranularError(f"Sequence: every step must be a Protocol, got {steps!r}")
        self.steps = steps

    def execute(self, sim, progress=None) -> ProtocolReport:
        w0 = time.perf_counter()
        ss = self.resume_state()
        if "stage" not in ss:
            ss.update(t0=sim.t, s0=sim.state.step, stage=0, reports=[])
        in_flight = ss.pop("current", None)     # the stage that was running when the checkpoint was written
        while ss["stage"] < len(self.steps):
            p = self.steps[ss["stage"]]
            if in_flight:
                p.load_state_dict(in_flight)
                in_flight = None
            ss["reports"].append(p.execute(sim, progress=progress).to_dict())
            ss["stage"] += 1
        reports = [ProtocolReport.from_dict(d) for d in ss["reports"]]
        ok = all(r.completed for r in reports)
        return ProtocolReport(self.name, ok, sim.t - ss["t0"], time.perf_counter() - w0, sim.state.step - ss["s0"],
                              "; ".join(r.message for r in reports if r.message),
                              {"steps": [r.to_dict() for r in reports]})

    def state_dict(self) -> dict:
        """The sequence's progress: the stage running, the reports of those done, and the running one's progress."""
        ss = super().state_dict()
        stage = ss.get("stage")
        if stage is not None and stage < len(self.steps):
            return {**ss, "current": self.steps[stage].state_dict()}
        return ss
