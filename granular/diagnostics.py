r"""A run's health checks: refuse a bad start, stop a run that diverges, and say why.

Soft-contact DEM fails in recognisable ways, and each has a check here:

* **a bad start** -- grains placed inside each other: :func:`check_initial_overlaps` refuses
  overlaps beyond ``overlap_tolerance`` before the first step;
* **divergence** -- a NaN or infinite coordinate, an overlap beyond ``max_overlap`` (soft-contact DEM
  assumes overlaps of a few per cent; a grain half inside another means the step is too large or the
  contacts too soft), or kinetic energy that grew beyond everything that entered the run:
  :meth:`DivergenceMonitor.check` raises :class:`~granular.errors.SimulationDiverged` with the step,
  the time step and the fix;
* **a soft impact** -- a large overlap although the step is below the advice:
  :func:`impact_diagnosis` explains it by the impact speed, and gives the three fixes.

The monitor is a hook that every engine feeds: an engine measures the overlaps of the steps it
is asked to watch and reports them (the reference engine with ``sim.record_overlap(x)`` during a
step, the numpy and compiled engines in the :class:`~granular.engine.base.AdvanceReport` of their
chunk of steps); the run loop calls ``sim.check_divergence()`` every ``check_every`` steps, or, for an
engine that checks inside its chunk (the numpy engine with :meth:`DivergenceMonitor.flags`, the
compiled one in its kernels), at the step the engine flagged. A :class:`~granular.Simulation` owns one (``sim.monitor``) and exposes its
numbers as ``sim.pending_overlap``, ``sim.peak_overlap``, ``sim.max_overlap`` and
``sim.runaway_factor``.

Example
-------
>>> from granular import Simulation, Disk
>>> sim = Simulation(gravity=(0.0, 0.0))
>>> _ = sim.add_grains(Disk(1.0), [[0.0, 0.0]])
>>> sim.monitor.record_overlap(0.03)
>>> sim.monitor.check(sim)
>>> sim.monitor.peak_overlap, sim.monitor.pending_overlap
(0.03, 0.0)
"""

from __future__ import annotations

import math

import numpy as np

from .errors import GranularError, SimulationDiverged, check_positive

__all__ = ["DivergenceMonitor", "check_initial_overlaps", "impact_diagnosis"]


class DivergenceMonitor:
    """The overlaps engines report, and the divergence check of a run.

    Parameters
    ----------
    max_overlap : float, default 0.5
        Largest overlap, as a fraction of the smaller radius, that a run may reach before it is
        declared diverged.
    runaway_factor : float, default 2.0
        A run whose kinetic (plus elastic) energy grew by more than this many times the energy
        that entered it has diverged (checked when the energy ledger is on).

    Attributes
    ----------
    pending_overlap : float
        Largest overlap / smaller radius reported since the last :meth:`check` (a checkpoint
        stores it, so a restart between two checks checks the same maximum).
    peak_overlap : float
        Largest overlap / smaller radius seen at any check so far (a diagnostic).
    """

    def __init__(self, max_overlap: float = 0.5, runaway_factor: float = 2.0):
        self.max_overlap = check_positive("Simulation", "max_overlap", max_overlap)
        self.runaway_factor = float(runaway_factor)
        self.pending_overlap = 0.0
        self.peak_overlap = 0.0

    def record_overlap(self, value: float) -> None:
        """Report a relative overlap (overlap / smaller radius) an engine measured; :attr:`pending_overlap` keeps the largest.

        >>> m = DivergenceMonitor()
        >>> m.record_overlap(0.02); m.record_overlap(0.01)
        >>> m.pending_overlap
        0.02
        """
        if value > self.pending_overlap:
            self.pending_overlap = value

    def check(self, sim) -> None:
        """Raise :class:`~granular.errors.SimulationDiverged` if ``sim`` has diverged; else fold the overlap.

        A run has diverged when

        * a body's position or velocity is NaN or infinite;
        * :attr:`pending_overlap` exceeds ``max_overlap``;
        * with the energy ledger on, the kinetic (plus elastic) energy grew by more than
          ``runaway_factor`` times all the energy that entered the run.

        The message gives the step, the time step and the recommended one (and, for an overlap
        reached below the advised step, :func:`impact_diagnosis`). Otherwise
        :attr:`pending_overlap` is folded into :attr:`peak_overlap` and reset to 0.

        >>> from granular import Simulation, Disk
        >>> sim = Simulation(gravity=(0.0, 0.0))
        >>> _ = sim.add_grains(Disk(1.0), [[0.0, 0.0]])
        >>> sim.state.v[0, 0] = float("nan")
        >>> sim.monitor.check(sim)
        Traceback (most recent call last):
        ...
        granular.errors.SimulationDiverged: Simulation diverged by step 0 (t=0): body 0 has a non-finite position or velocity. dt=... while the recommended dt is ... (contact time ..., integrator velocity-verlet); reduce dt or use a stable integrator
        """
        st = sim.state
        why = None
        first = self._first_look(sim, self.pending_overlap, sim.ledger.integrals)
        if first == "non-finite":
            bad = int(np.flatnonzero(~(np.isfinite(st.q).all(0) & np.isfinite(st.v).all(0)))[0])
            why = f"body {bad} has a non-finite position or velocity"
        elif first == "overlap":
            why = (f"an overlap reached {self.pending_overlap:.0%} of the smaller radius "
                   f"(max_overlap={self.max_overlap:.0%})")
        elif first == "runaway":
            # a cohesive law's (negative) elastic energy can legitimately turn into kinetic energy: count it
            inflow = sim.ledger.inflow()
            b = sim.energy_balance()
            gain = b["kinetic"] + b["elastic"] - sim.ledger.start_energy()
            if gain > self.runaway_factor * inflow + 1e-300:
                why = (f"the kinetic plus elastic energy grew by {gain:.4g}, more than {self.runaway_factor:g} "
                       f"times all the energy that entered the run ({inflow:.4g}: initial energy, work of "
                       "gravity and walls, added grains): the integrator is creating energy")
        overlap = self.pending_overlap
        self.peak_overlap = max(self.peak_overlap, self.pending_overlap)
        self.pending_overlap = 0.0
        if why is not None:
            w = sim.contact_frequency()
            rec = sim.recommended_dt()
            head = (f"Simulation diverged by step {st.step} (t={st.t:.6g}): {why}. dt={sim.dt:.3g} while the "
                    f"recommended dt is {rec:.3g} (contact time {math.pi / w:.3g}, integrator {sim.integrator.name})")
            impact = impact_diagnosis(sim, overlap, self.max_overlap) if overlap > self.max_overlap and sim.dt <= rec \
                else None
            if impact is not None:
                raise SimulationDiverged(f"{head}. {impact}")
            raise SimulationDiverged(f"{head}; reduce dt or use a stable integrator")

    def flags(self, sim, pending_overlap: float, integrals: dict | None = None) -> bool:
        r"""Whether :meth:`check` would stop ``sim`` now, or look closer, with ``pending_overlap`` pending; nothing changes.

        For an engine that runs many steps before it returns to the driver (:attr:`Engine.checks_divergence
        <granular.engine.base.Engine.checks_divergence>`): at each of its check steps it asks this with its
        own pending overlap and ledger ``integrals`` (not yet booked; default ``sim.ledger.integrals``). True
        means: return to the driver, which runs :meth:`check` (that raises, or lets a runaway candidate of a
        cohesive law pass); False means the check passes, and the engine folds the pending overlap into the
        peak as :meth:`check` would. The first look of :meth:`check` is this one, so the two cannot disagree:
        a non-finite position or velocity, ``pending_overlap > max_overlap``, or with the energy ledger on
        kinetic energy :math:`K - E_0 > f\,E_{in}` (``runaway_factor`` :math:`f`, :meth:`EnergyLedger.inflow
        <granular.ledger.EnergyLedger.inflow>` :math:`E_{in}`).

        >>> from granular import Simulation, Disk
        >>> sim = Simulation(gravity=(0.0, 0.0), max_overlap=0.5)
        >>> _ = sim.add_grains(Disk(1.0), [[0.0, 0.0]])
        >>> sim.monitor.flags(sim, 0.2), sim.monitor.flags(sim, 0.7), sim.monitor.pending_overlap
        (False, True, 0.0)
        """
        return self._first_look(sim, pending_overlap, sim.ledger.integrals if integrals is None else integrals) \
            is not None

    def _first_look(self, sim, pending_overlap: float, integrals: dict) -> str | None:
        """``"non-finite"``, ``"overlap"``, ``"runaway"`` (a candidate: :meth:`check` looks closer) or None (see :meth:`flags`)."""
        st = sim.state
        if not (np.isfinite(st.q).all() and np.isfinite(st.v).all()):
            return "non-finite"
        if pending_overlap > self.max_overlap:
            return "overlap"
        if sim.energy_ledger and sim.ledger.started:
            # runaway energy: more kinetic energy than ever entered the books (dissipation only takes out)
            led = sim.ledger
            if sim.kinetic_energy() - led.start_energy() > self.runaway_factor * led.inflow(integrals) + 1e-300:
                return "runaway"
        return None

    def __repr__(self) -> str:
        return (f"DivergenceMonitor(max_overlap={self.max_overlap!r}, runaway_factor={self.runaway_factor!r}, "
                f"pending_overlap={self.pending_overlap!r}, peak_overlap={self.peak_overlap!r})")


def impact_diagnosis(sim, overlap: float, max_overlap: float) -> str | None:
    r"""Why a run at a step below the advice reached ``overlap`` (a fraction of the radius); None if unclear.

    An undamped linear contact hit at approach speed :math:`V` reaches the peak overlap
    :math:`\delta_{max} = V\sqrt{m_c/k} = V/\omega_0` whatever the step, so a soft contact hit fast
    overlaps a large part of the radius :math:`r` (1 mm disks of 1 g at :math:`k = 10^4` N/m dropped from
    60 diameters: :math:`V = 1.1` m/s, :math:`V\sqrt{m/k} = 0.7 r`). :math:`V` is estimated from the state
    at the check, by the energy of the spring: :math:`V^2 \approx v^2 + \omega_0^2\delta^2`, with
    :math:`v` the fastest body's speed now and :math:`\delta` = ``overlap`` :math:`\times r`;
    :math:`\omega_0` is the softest contact the scene can have (a wall contact when there are walls).
    The message gives the ratio :math:`V/(\omega_0 r)` and the three fixes: stiffer contacts, a lower
    drop (slower impacts) or a larger ``max_overlap``.

    >>> from granular import Simulation, Disk, FlatWall, LinearSpringDashpot
    >>> sim = Simulation(law=LinearSpringDashpot(stiffness=1e4), walls=[FlatWall((-5, 0), (5, 0))])
    >>> _ = sim.add_grains(Disk(1.0, mass=1.0), [[0.0, 0.5]], velocities=[[0.0, -40.0]])
    >>> impact_diagnosis(sim, 0.6, 0.5)[:60]
    'dt is already below the advice, so the step is not the cause'
    """
    try:
        kinds = sim.contact_frequencies()
        kind = "grain-wall" if "grain-wall" in kinds else "grain-grain"
        w, mass, r, mc = sim.advisor.stiffest_contact(kind == "grain-wall")
    except GranularError:
        return None
    if not (math.isfinite(w) and w > 0 and r > 0):
        return None
    st = sim.state
    speeds = np.hypot(st.v[0], st.v[1])
    if hasattr(st, "fixed") and st.fixed is not None and st.fixed.size == speeds.size:
        speeds = np.where(st.fixed, 0.0, speeds)
    v_now = float(np.max(speeds)) if speeds.size else 0.0
    v_impact = math.sqrt(v_now ** 2 + (w * overlap * r) ** 2)
    ratio = v_impact / (w * r)                       # V sqrt(m_c/k) / r for a linear spring
    target = 0.1
    g = float(np.hypot(*sim.gravity))
    v_ok = target * w * r
    drop = (f"a lower drop: impacts slower than {target:g} r omega0 = {v_ok:.3g} (a fall of at most "
            f"{v_ok ** 2 / (2 * g):.3g} length units at g = {g:.3g}), e.g. pour from just above the pile"
            if g > 0 else f"slower impacts: approach speeds below {target:g} r omega0 = {v_ok:.3g}")
    allowed = math.ceil(24 * ratio) / 20               # 1.2 x the expected peak, up to the next 0.05
    loosen = (f"or, if overlaps of {ratio:.0%} of r are acceptable for these grains (soft particles), "
              f"Simulation(max_overlap={allowed:g})" if allowed < 1.0 else
              f"raising max_overlap does not help here: an overlap of {ratio:.0%} of r is no longer a "
              "meaningful contact")
    return (f"dt is already below the advice, so the step is not the cause: the contacts are too soft for the "
            f"impact speed. The overlap corresponds to an approach speed V ~ {v_impact:.3g} (fastest body now "
            f"{v_now:.3g}); against the stiffest {kind} contact (omega0 = sqrt(k/m_c) = {w:.4g}, site radius "
            f"r = {r:.3g}), V sqrt(m_c/k) = V/omega0 = {ratio:.2f} r, while max_overlap={max_overlap:.0%} "
            f"of r. Fix one of: stiffer contacts (peak overlap ~ k^-1/2 for a linear spring: about "
            f"{(ratio / target) ** 2:.3g} x the stiffness for {target:.0%} of r; then dt follows the advice); "
            f"{drop}; {loosen}")


def check_initial_overlaps(sim, first_body: int = 0) -> None:
    """Refuse a start with grains overlapping beyond ``sim.overlap_tolerance`` (a fraction of the smaller radius).

    The touching contacts come from the reference engine (only the overlaps matter here), so
    that no engine has to build its lists for a check. Resets ``sim.pending_overlap`` (at the start,
    ``first_body = 0``). Only contacts of a body numbered ``first_body`` or higher count: :meth:`Simulation.run
    <granular.simulation.Simulation.run>` passes the first body added since the last check, so grains
    added to a simulation that has run (a :class:`~granular.protocols.Pour` in layers) are checked
    against everything there, while the grains already there, pressed together by their weight, are not
    checked again.

    Raises
    ------
    GranularError
        Naming the two sites, their bodies, the overlap and the rule.

    >>> from granular import Simulation, Disk
    >>> sim = Simulation(gravity=(0.0, 0.0))
    >>> _ = sim.add_grains(Disk(1.0), [[0.0, 0.0], [0.5, 0.0]])
    >>> check_initial_overlaps(sim)
    Traceback (most recent call last):
    ...
    granular.errors.GranularError: Simulation: site 0 (body 0) and site 1 overlap by 0.5 at the start, 100.0% of the smaller radius; the rule is overlap_tolerance=5.0%. Place the grains further apart, or raise overlap_tolerance if you mean it
    """
    from .engine.reference import ReferenceEngine
    st = sim.state
    worst, where = 0.0, None
    for kind, c, _ in ReferenceEngine().evaluate(sim, memory={}).sets:
        if len(c) == 0:
            continue
        rel = c.overlap / np.minimum(c.radius_i, c.radius_j)
        if first_body > 0:                          # only the contacts of the bodies added since the last check
            rel = np.where((c.body_i >= first_body) | (c.body_j >= first_body), rel, 0.0)
        k = int(np.argmax(rel))
        if rel[k] > worst:
            worst, where = float(rel[k]), (kind, int(c.i[k]), int(c.j[k]), float(c.overlap[k]))
    if first_body == 0:                             # (a check during a run keeps what the monitor has seen)
        sim.pending_overlap = 0.0
    if worst > sim.overlap_tolerance:
        kind, i, j, ov = where
        other = f"site {j}" if kind == "site" else f"wall {kind!r}"
        raise GranularError(
            f"Simulation: site {i} (body {st.site_body[i]}) and {other} overlap by {ov:.3g} at the start, "
            f"{worst:.1%} of the smaller radius; the rule is overlap_tolerance={sim.overlap_tolerance:.1%}. "
            "Place the grains further apart, or raise overlap_tolerance if you mean it")
