r"""The time-step advisor: how stiff the scene's contacts are, and which step keeps a run stable.

A soft contact is a spring: a grain of contact mass :math:`m_c` pressed with stiffness :math:`k`
oscillates at :math:`\omega_0 = \sqrt{k/m_c}` and a collision lasts about half a period,
:math:`t_c = \pi/\omega_0`. An explicit integrator resolves it only if :math:`\omega_0\Delta t`
stays below its stability limit (2 for velocity Verlet, undamped; lower with damping), and it
resolves it *well* with 20-50 steps per contact. The :class:`TimeStepAdvisor` of a
:class:`~granular.Simulation` (``sim.advisor``) answers the questions behind the default step:

=================================  ===========================================================
:meth:`~TimeStepAdvisor.contact_frequency`    :math:`\omega_0` of the stiffest grain-grain contact
:meth:`~TimeStepAdvisor.contact_frequencies`  :math:`(\omega_0, \zeta)` per contact kind the scene can have
:meth:`~TimeStepAdvisor.damping_ratio`        :math:`\zeta` of the stiffest contact
:meth:`~TimeStepAdvisor.stable_dt`            the largest stable step and the contact that sets it
:meth:`~TimeStepAdvisor.recommended_dt`       the default step, ``dt_fraction`` of :math:`t_c`, kept stable
:meth:`~TimeStepAdvisor.check_dt`             the warning for a step beyond the stability limit
=================================  ===========================================================

The simulation's methods of the same names (``sim.recommended_dt()``, ...) call these. The
frequencies count the rotational inertia of clusters (a contact :math:`a` from the centre of
mass acts on :math:`m_c = (1/m + a^2/I)^{-1} < m`, a classic cause of unstable runs with
elongated grains), and the stability limit is measured at each contact's damping ratio
(:func:`~granular.integrators.stability.stability_limit_at`).

In a mixture of sizes (:func:`~granular.grains.disk_population`) the step follows the smallest
grain. Each template is judged meeting a grain like itself: for a linear spring
:math:`\omega_0^2 = k\,(1/m_i + 1/m_j)`, and a small grain meeting a large one
(:math:`m_j > m_i`) has :math:`1/m_i + 1/m_j < 2/m_i`, a longer contact than two small grains
meeting; so the stiffest contact of a bidisperse scene is the small-small one, and its
recommended step is the one of a scene of the small grains alone.

Example
-------
>>> from granular import Simulation, Disk, FlatWall, LinearSpringDashpot
>>> sim = Simulation(law=LinearSpringDashpot(stiffness=1e4), walls=[FlatWall((-5, 0), (5, 0))])
>>> _ = sim.add_grains(Disk(1.0, mass=1.0), [[0.0, 0.5], [2.0, 0.5]])
>>> kinds = sim.advisor.contact_frequencies()
>>> {k: round(w, 2) for k, (w, zeta) in kinds.items()}      # sqrt(2k/m) and sqrt(k/m)
{'grain-grain': 141.42, 'grain-wall': 100.0}
>>> round(sim.advisor.recommended_dt() * kinds["grain-grain"][0], 4)   # omega0 dt = 0.0283 pi
0.0889
"""

from __future__ import annotations

import math
import warnings

import numpy as np

from .errors import GranularError, GranularWarning, check_positive
from .integrators.stability import stability_limit_at

__all__ = ["TimeStepAdvisor", "STABILITY_MARGIN"]

#: :meth:`TimeStepAdvisor.recommended_dt` never exceeds this fraction of the largest stable step
STABILITY_MARGIN = 0.8


class TimeStepAdvisor:
    r"""The time-step questions of one :class:`~granular.Simulation`, answered from its public pieces.

    It reads ``sim.grains`` (the templates), ``sim.law`` (``critical_frequency``,
    ``damping_ratio``), ``sim.integrator`` (``stability_limit``), ``sim.state``, ``sim.walls``,
    ``sim.dt_fraction`` and ``sim.STABILITY_MARGIN``, so it always advises on the scene as it is.

    Parameters
    ----------
    sim : Simulation
        The simulation advised (``sim.advisor`` is made with it).
    """

    def __init__(self, sim):
        self.sim = sim
        self._warned_for = None        # (dt, integrator) that check_dt has judged last
        self._judged_default = None    # (dt, integrator, scene version) whose default step check_dt has judged last

    def stiffest_contact(self, wall: bool = False) -> tuple[float, float, float, float]:
        """``(omega0, mass, radius, contact_mass)`` of the stiffest grain-grain (or grain-``wall``) contact.

        Over the grain templates: ``radius`` is the smallest site radius, ``contact_mass`` is
        :math:`m_c = (1/m + a^2/I)^{-1}` with :math:`a` the bounding radius (:math:`m` for a disk),
        halved for two such grains meeting (a wall has infinite mass), and ``omega0`` is the law's
        ``critical_frequency(mass, radius, contact_mass)``. Pairs of different templates are not
        tried: their reduced mass lies above the lighter one's :math:`m_c/2`, so with several sizes
        the lightest (smallest) template meeting its like sets the step (see the module docstring).

        Raises
        ------
        GranularError
            If the simulation has no grains yet.
        """
        sim = self.sim
        if not sim.grains:
            raise GranularError("Simulation: add grains before asking for a time step")
        best = (0.0, 1.0, 1.0, 1.0)
        for g in sim.grains:
            r = float(np.min(g.radii))
            if g.n_sites == 1:
                mc = g.mass
            else:
                a = float(g.bounding_radius)
                mc = 1.0 / (1.0 / g.mass + a * a / g.inertia)
            mc = mc if wall else 0.5 * mc             # a wall has infinite mass; two such grains: m_c/2
            w = sim.law.critical_frequency(g.mass, r, mc)
            if w > best[0]:
                best = (w, g.mass, r, mc)
        return best

    def contact_frequency(self) -> float:
        r"""Largest contact angular frequency :math:`\omega_0` over the grain templates [1/time].

        For a cluster the contact point may lie :math:`a` (at most the bounding radius) from the
        centre of mass, where the body responds like a mass :math:`m_c = (1/m + a^2/I)^{-1} < m`:
        forgetting this rotational inertia is a classic cause of unstable runs with elongated
        grains. The stiffest contact is between two such grains (reduced mass :math:`m_c/2`);
        against a wall the frequency is :math:`\sqrt2` lower (see :meth:`contact_frequencies`).
        This grain-grain frequency is the basis of :meth:`recommended_dt` even in a scene with one
        grain, so that adding grains later does not change the default step.

        >>> from granular import Simulation, Disk, LinearSpringDashpot
        >>> sim = Simulation(law=LinearSpringDashpot(stiffness=1e4))
        >>> _ = sim.add_grains(Disk(1.0, mass=2.0), [[0.0, 0.0]])
        >>> round(sim.advisor.contact_frequency(), 6)      # sqrt(k / (m/2))
        100.0
        """
        return self.stiffest_contact()[0]

    def contact_frequencies(self) -> dict:
        r"""``{kind: (omega0, zeta)}`` for the contact kinds this scene can have, stiffest template each.

        ``"grain-grain"`` when there are two bodies or more (or no wall), ``"grain-wall"`` when
        there is a wall: a single grain on a floor has only the wall contact,
        :math:`\omega_0 = \sqrt{k/m_c}`, which is :math:`\sqrt 2` below the grain-grain
        :math:`\sqrt{2k/m_c}` (linear spring). The time-step check (:meth:`check_dt`) and the cap
        of :meth:`recommended_dt` use these, and only these.

        >>> from granular import Simulation, Disk, FlatWall, LinearSpringDashpot
        >>> sim = Simulation(law=LinearSpringDashpot(stiffness=1e4), walls=[FlatWall((-5, 0), (5, 0))])
        >>> _ = sim.add_grains(Disk(1.0, mass=1.0), [[0.0, 0.5]])
        >>> {k: round(w, 3) for k, (w, zeta) in sim.contact_frequencies().items()}   # sqrt(k/m) = 100
        {'grain-wall': 100.0}
        """
        sim = self.sim
        out = {}
        n_bodies = sim.state.n_bodies if sim.state is not None else 0
        for kind, wall, present in (("grain-grain", False, n_bodies >= 2 or not sim.walls),
                                    ("grain-wall", True, bool(sim.walls))):
            if not present:
                continue
            w, mass, r, mc = self.stiffest_contact(wall)
            zeta = sim.law.damping_ratio(mass, r, mc)
            out[kind] = (w, zeta if math.isfinite(zeta) and zeta >= 0 else 0.0)
        return out

    def damping_ratio(self) -> float:
        r"""Damping ratio :math:`\zeta = c/(2 m_c\omega_0)` of the stiffest contact (see :meth:`contact_frequency`)."""
        w, mass, r, mc = self.stiffest_contact()
        return self.sim.law.damping_ratio(mass, r, mc)

    def stable_dt(self) -> tuple[float, str, float, float, float]:
        r"""``(dt_max, kind, omega0, zeta, limit)``: the largest stable step and the contact that sets it.

        ``dt_max = limit(zeta) / omega0`` minimised over :meth:`contact_frequencies`, with ``limit``
        the integrator's stability limit of :math:`\omega_0\Delta t` measured at that damping ratio
        (:func:`~granular.integrators.stability.stability_limit_at`). ``inf`` (and ``kind = ""``) if
        the integrator states no limit; 0 if it is unstable at any step (explicit Euler).

        >>> from granular import Simulation, Disk, LinearSpringDashpot
        >>> sim = Simulation(law=LinearSpringDashpot(stiffness=1e4), gravity=(0.0, 0.0))
        >>> _ = sim.add_grains(Disk(1.0, mass=1.0), [[0.0, 0.0], [2.0, 0.0]])
        >>> dt_max, kind, w, zeta, limit = sim.advisor.stable_dt()
        >>> kind, round(limit, 2), round(dt_max * w, 2)        # velocity Verlet, undamped: 2
        ('grain-grain', 2.0, 2.0)
        """
        integ = self.sim.integrator
        best = (math.inf, "", math.nan, 0.0, math.inf)
        if getattr(integ, "stability_limit", None) is None:
            return best
        for kind, (w, zeta) in self.contact_frequencies().items():
            if not math.isfinite(w) or w <= 0:
                continue
            limit = stability_limit_at(integ, zeta)
            if limit / w < best[0]:
                best = (limit / w, kind, w, zeta, limit)
        return best

    def recommended_dt(self, fraction: float | None = None) -> float:
        r"""``fraction`` of the contact time :math:`\pi/\omega_0` of the stiffest contact, kept stable.

        :math:`\Delta t = f\,\pi/\omega_0` with :math:`f` = ``fraction`` (default the simulation's
        ``dt_fraction`` = 0.0283, :math:`\omega_0\Delta t = 0.089`) and :math:`\omega_0` the
        grain-grain frequency of :meth:`contact_frequency` [1/time]. The result is capped at
        ``STABILITY_MARGIN`` (0.8) times the largest stable step of the contacts the scene can
        have, at their damping (the criterion of the time-step check, :meth:`stable_dt`), so a
        recommended step never draws the "beyond the stability limit" warning. The cap only binds
        for large fractions, strong damping or the Gear integrator; integrators that are unstable
        at any step (explicit Euler) get no cap.

        Example
        -------
        >>> from granular import Simulation, Disk, LinearSpringDashpot
        >>> sim = Simulation(law=LinearSpringDashpot(stiffness=1e4), gravity=(0.0, 0.0))
        >>> _ = sim.add_grains(Disk(1.0, mass=1.0), [[0.0, 0.0], [2.0, 0.0]])
        >>> round(sim.recommended_dt() * sim.contact_frequency(), 4)    # omega0 dt = 0.0283 pi
        0.0889
        >>> round(sim.recommended_dt(0.9) * sim.contact_frequency(), 3)  # 0.9 pi = 2.83 > 2: capped at 0.8 x 1.99
        1.592
        """
        sim = self.sim
        fraction = sim.dt_fraction if fraction is None else check_positive("Simulation", "fraction", fraction)
        w = self.contact_frequency()
        if not math.isfinite(w) or w <= 0:
            raise GranularError(f"Simulation: the contact law {sim.law!r} gives no contact frequency; "
                                "pass dt= explicitly")
        dt = fraction * math.pi / w
        dt_max = self.stable_dt()[0]
        if 0.0 < dt_max < math.inf:
            dt = min(dt, sim.STABILITY_MARGIN * dt_max)
        return dt

    def check_dt(self, dt: float, chosen_by_default: bool = False) -> None:
        r"""Warn (a :class:`~granular.errors.GranularWarning`) if ``omega_0 dt`` exceeds the integrator's stability limit.

        With ``chosen_by_default`` (the simulation fixed ``dt`` itself, from an earlier scene) a step
        beyond the limit is refused instead: a :class:`~granular.errors.GranularError` that names the
        step the scene needs now (``sim.dt = ...``). :meth:`~granular.Simulation.run` passes it.

        The criterion is :meth:`stable_dt`: over the contacts the scene can have (grain-grain with
        two bodies or more, grain-wall with a wall), each at its own :math:`\omega_0` and damping
        ratio; a single grain on a floor is judged by its wall contact only. It warns once per
        time step value and integrator (:meth:`~granular.Simulation.run` calls it before every run).

        >>> import warnings
        >>> from granular import Simulation, Disk, LinearSpringDashpot
        >>> sim = Simulation(law=LinearSpringDashpot(stiffness=1e4), gravity=(0.0, 0.0), dt=0.05)
        >>> _ = sim.add_grains(Disk(1.0, mass=1.0), [[0.0, 0.0], [2.0, 0.0]])
        >>> with warnings.catch_warnings(record=True) as caught:
        ...     warnings.simplefilter("always")
        ...     sim.advisor.check_dt(sim.dt)
        >>> "beyond velocity-verlet's stability limit" in str(caught[0].message)
        True
        """
        sim = self.sim
        integ = sim.integrator
        judged = (dt, id(integ), getattr(sim, "scene_version", None))
        if chosen_by_default and self._judged_default != judged \
                and getattr(integ, "stability_limit", None) is not None:
            self._judged_default = judged        # (judged once per step, integrator and scene)
            dt_max, kind, w, zeta, limit = self.stable_dt()
            if kind and 0 < limit and dt > dt_max:
                raise GranularError(
                    f"Simulation: the default time step dt={dt:.3g}, fixed for the scene of the first run, is beyond "
                    f"{integ.name}'s stability limit for the {kind} contacts of the scene now (omega0*dt="
                    f"{w * dt:.3g} > {limit:.4g}; grains or walls added since need a smaller step). Set "
                    f"sim.dt = {self.recommended_dt():.3g} (the recommended step for this scene) before the next run")
        if self._warned_for == (dt, id(integ)):
            return
        self._warned_for = (dt, id(integ))
        if getattr(integ, "stability_limit", None) is None:
            return
        dt_max, kind, w, zeta, limit = self.stable_dt()
        if not kind:
            return
        name = integ.name
        if limit <= 0:
            warnings.warn(f"Simulation: {name} is unstable at any time step for these contacts (damping ratio "
                          f"zeta={zeta:.3g}; its energy grows by about 1 + (omega0 dt)^2 = {1 + (w * dt) ** 2:.4g} "
                          "per step in a contact); use velocity-verlet or symplectic-euler unless you are studying "
                          "this failure", GranularWarning, stacklevel=3)
        elif dt > dt_max:
            who = "two equal grains meeting" if kind == "grain-grain" else "a grain against a wall"
            warnings.warn(f"Simulation: dt={dt:.3g} gives omega0*dt={w * dt:.3g} for the stiffest {kind} contact "
                          f"(omega0={w:.4g}, {who}, damping ratio zeta={zeta:.3g}), beyond "
                          f"{name}'s stability limit {limit:.4g} at that damping (undamped: "
                          f"{integ.stability_limit:.4g}): the run is likely to blow up. Use dt <= "
                          f"{dt_max:.3g} (recommended {self.recommended_dt():.3g})",
                          GranularWarning, stacklevel=3)

    def __repr__(self) -> str:
        return f"TimeStepAdvisor({self.sim!r})"
