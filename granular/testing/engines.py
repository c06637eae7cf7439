r"""Public conformance checks for engines: :func:`check_engine` runs an engine against the textbook one.

Every engine (:mod:`granular.engine`) must compute the physics of the reference engine
(:mod:`granular.engine.reference`), which builds each contact from the plug-ins' public
contracts and nothing else. :func:`check_engine` builds small random scenes that between them
use every kind of piece (:func:`engine_scenes`: disks and rigid clusters, fixed bodies, flat,
rough, moving, removed and user-written walls, laws with and without memory, rolling resistance,
a material table), runs each for ``steps`` steps with the engine under test, so that contacts,
motion and contact memory exist, and then checks the engine's state. Each check raises an
:class:`~granular.errors.ConformanceError` (an ``AssertionError``) naming the check, the scene and the numbers.

The checks
----------
``forces_match_reference``
    ``sim.forces()`` (fx, fy, torque on every body) equals
    :meth:`ReferenceEngine().evaluate(sim) <granular.engine.reference.ReferenceEngine.evaluate>`
    to ``rtol`` of the scene's force scale :math:`\max_b |F_b|`; torques to ``rtol`` of
    :math:`\max(\max_b|\tau_b|,\ \max_b|F_b|\,\bar r)` (:math:`\bar r` the mean site radius, so
    that scenes whose torques all vanish compare at the rounding level of a force times a lever).
    On top, both may differ by what rounding a site position differently in its last bits changes
    (the force change when every overlap deepens by a few ulps of the largest coordinate,
    :func:`position_rounding`): engines are free to form :math:`\mathbf X_b + R\,\mathbf a_s` their
    own way. See :func:`compare_forces`.
``memory_matches_reference``
    The touching contacts are the same: per kind (``"site"`` or a wall's name) the sorted keys
    (``i * n_sites + j`` for site pairs, ``site * n_elements + element`` for walls) of
    ``sim.contacts()`` (the engine's own contact sets: :meth:`~granular.engine.Engine.contacts`)
    equal those of the reference, and per contact the normal and tangential force, the rolling
    torque, the memory the law was given and the new memory it returned, and the geometry the law
    was given (overlap, normal, :math:`v_n, v_t`) agree to ``rtol`` of their scales (with the same
    rounding allowance). See :func:`compare_contact_sets`.
``newton_third_law``
    Contact forces are internal: the forces on all bodies plus the reactions on the walls
    (:math:`-\mathbf F_i` at each wall contact point) sum to zero, and so do their torques about
    the origin, :math:`\sum_b (\tau_b + x_b F_{y,b} - y_b F_{x,b})` plus the walls' share, to
    ``rtol`` of the sum of the magnitudes. In a scene without walls this is the plain statement
    :math:`\sum_b \mathbf F_b = 0`, :math:`\sum_b \tau_b + \mathbf X_b\times\mathbf F_b = 0`.
    In a periodic scene a contact across the box's edge acts on body *j* through its image, a
    whole number of box lengths :math:`\mathbf l` away: its :math:`\mathbf l\times\mathbf F` is taken
    out of the torque sum (the two branch vectors must meet at one contact point up to
    :math:`\mathbf l`, else the sum fails).
``dissipation``
    With gravity off and every wall held still where it is, the total energy
    (``sim.energies()["total"]``: kinetic + elastic) of a scene with a dissipative law never grows
    from one sample to the next by more than :data:`ENERGY_TOLERANCE` of its initial value
    (sampled every 10 steps over ``2 * steps`` steps); an engine with a sign error in a dashpot,
    in the friction or in a branch vector creates energy and fails.
``restart_bit_exact``
    :func:`~granular.checkpoint_file.save_checkpoint` after ``steps // 2`` steps,
    :func:`~granular.checkpoint.load_checkpoint`, and the rest of the run: positions and
    velocities equal those of the uninterrupted run bit for bit.

Example
-------
>>> from granular.testing import check_engine
>>> report = check_engine("numpy", seeds=(0,), steps=20)          # silent when all pass
>>> sorted(report["checks"]) == sorted(ENGINE_CHECKS)
True
>>> report["max_force_error"] < 1e-12
True
"""

from __future__ import annotations

import math
import tempfile
from dataclasses import dataclass, field
from pathlib import Path
from typing import Callable

import numpy as np

from ..contact_laws.scalar import ScalarLaw
from ..errors import ConformanceError
from ..walls.flat import FlatWall
from ..walls.motion import Motion

__all__ = ["check_engine", "engine_scenes", "ENGINE_CHECKS", "compare_forces", "compare_contact_sets",
           "position_rounding", "deposit", "hold", "UserFlatWall", "ScalarSpringDashpot", "ENERGY_TOLERANCE",
           "contact_sweep",
           "ROUNDING_ULPS"]

#: largest rise of the total energy between two samples of the ``dissipation`` check, as a fraction
#: of the initial energy. The shipped engines lose energy between every two samples on the scenes
#: of :func:`engine_scenes`; velocity Verlet's energy wobbles by about (omega0 dt)^2 / 8 ~ 1e-3 of one
#: contact's energy at the default time step, so a rise beyond this means the engine creates energy.
ENERGY_TOLERANCE = 1e-3


# ============================================================================================ scenes
class UserFlatWall(FlatWall):
    """A flat wall as a user would write one: it overrides :meth:`geometry` (here only by calling
    :class:`~granular.walls.FlatWall`'s), so no engine can recognise it as a built-in wall and
    must reach it through the :class:`~granular.walls.Wall` contract."""

    def geometry(self, site, element, x, y, radius, t):
        """The :class:`FlatWall` geometry, reached through the subclass."""
        return super().geometry(site, element, x, y, radius, t)


class ScalarSpringDashpot(ScalarLaw):
    r"""A student's law as a :class:`~granular.contact_laws.ScalarLaw`: a spring-dashpot with a
    Coulomb-capped tangential spring (one memory value), written once as a function of one contact.

    .. math::
        f_n = k\,\delta + \gamma\, m^* v_n, \qquad
        \xi' = \xi + v_t\,\Delta t, \quad
        f_t = \operatorname{sign}(-k_t\xi')\min(k_t|\xi'|,\ \mu\max(f_n, 0)), \quad \xi \leftarrow -f_t/k_t,

    with the reduced mass :math:`m^* = 1/(1/m_i + 1/m_j)` (:math:`m_i` at a wall). The scene
    ``scalar-law`` of :func:`engine_scenes` uses it, so every engine's conformance covers a user's
    compiled kernel.

    Example
    -------
    >>> from granular.contacts import Contacts
    >>> law = ScalarSpringDashpot(stiffness=1e4, damping=0.0)
    >>> c = Contacts.from_arrays(xi=[0.0], yi=[0.0], ri=[0.5], xj=[0.999], yj=[0.0], rj=[0.5],
    ...                          mass_i=[1.0], mass_j=[1.0], history=law.init_history(1))
    >>> round(float(law.evaluate(c, dt=1e-3).normal[0]), 9)          # k delta
    10.0
    """

    name = "scalar-spring-dashpot"
    history_size = 1

    def __init__(self, stiffness: float = 1e4, damping: float = 40.0, tangential_stiffness: float | None = None,
                 friction: float = 0.4):
        self.stiffness = float(stiffness)
        self.damping = float(damping)
        self.tangential_stiffness = 2.0 / 7.0 * self.stiffness if tangential_stiffness is None else float(
            tangential_stiffness)
        self.friction = float(friction)

    def parameters(self):
        """``(k, gamma, k_t, mu)``."""
        return (self.stiffness, self.damping, self.tangential_stiffness, self.friction)

    @staticmethod
    def kernel(overlap, vn, vt, m_i, m_j, wall, r_eff, h0, h1, dt, p):
        """One contact: ``(f_n, f_n^diss, f_t, xi_new, 0)`` (see the class docstring)."""
        k, gamma, kt, mu = p
        m = 1.0 / (1.0 / m_i + 1.0 / m_j)
        fd = gamma * m * vn
        fn = k * overlap + fd
        xi = h0 + vt * dt
        trial = -kt * xi
        ft = np.sign(trial) * np.minimum(np.abs(trial), mu * np.maximum(fn, 0.0))
        return fn, fd, ft, -ft / kt, 0.0 * h1

    def normal_energy(self, c):
        r""":math:`k\delta^2/2`."""
        return 0.5 * self.stiffness * c.overlap ** 2

    def tangential_energy(self, c):
        r""":math:`k_t\xi^2/2` of the stored spring."""
        return 0.5 * self.tangential_stiffness * c.history[0] ** 2


class _Held(Motion):
    """Any wall motion frozen at its pose at time ``t``: every later pose is the one ``motion`` gives at ``t``
    (its :meth:`~granular.walls.Motion.to_world`, :meth:`~granular.walls.Motion.to_wall`,
    :meth:`~granular.walls.Motion.direction`, angle and shift at ``t``), the velocity zero (for ``dissipation``)."""

    def __init__(self, motion: Motion, t: float):
        self.motion, self.t = motion, float(t)
        self.pivot = np.array(motion.pivot, dtype=float)

    def angle(self, t):
        return self.motion.angle(self.t)

    def shift(self, t):
        return np.array(self.motion.shift(self.t), dtype=float)

    def to_world(self, x, y, t):
        return self.motion.to_world(x, y, self.t)

    def to_wall(self, x, y, t):
        return self.motion.to_wall(x, y, self.t)

    def direction(self, vx, vy, t):
        return self.motion.direction(vx, vy, self.t)

    def __repr__(self):
        return f"held({self.motion!r}, t={self.t})"


class _RowMotion(Motion):
    r"""The motion a kernel row ``[pivot_x, pivot_y, rate, v_x, v_y, start, stop]`` describes (see
    :meth:`Motion.kernel_row <granular.walls.Motion.kernel_row>`): with :math:`\tau = \mathrm{clip}(t, start,
    stop) - start`, turned by :math:`rate\,\tau` about the pivot and shifted by :math:`\mathbf v\,\tau`, with
    the arithmetic of :class:`~granular.walls.Rotation` and :class:`~granular.walls.Translation`."""

    def __init__(self, row):
        self.row = np.array(row, dtype=np.float64)
        self.pivot = self.row[:2].copy()
        self.rate, self.velocity = float(self.row[2]), self.row[3:5].copy()
        self.start, self.stop = float(self.row[5]), float(self.row[6])

    def kernel_row(self):
        return self.row.copy()

    def _tau(self, t):
        return min(max(t, self.start), self.stop) - self.start

    def angle(self, t):
        return self.rate * self._tau(t)

    def omega(self, t):
        return self.rate if self.start <= t < self.stop else 0.0

    def shift(self, t):
        return self.velocity * self._tau(t)

    def shift_velocity(self, t):
        return self.velocity.copy() if self.start <= t < self.stop else np.zeros(2)

    def __repr__(self):
        return f"_RowMotion({self.row.tolist()})"


def hold(motion: Motion, t: float) -> Motion:
    r"""A motion that puts the wall where ``motion`` has it at time ``t`` and keeps it there, at rest.

    Through the motion's contract: a motion whose kernel row describes it
    (:func:`~granular.walls.kernel_row_of` gives ``[pivot_x, pivot_y, rate, v_x, v_y, start, stop]``) is held
    by the motion of the same row with its window ending at ``t`` (``stop = min(t, stop)``: the pose at any
    later time is the one at ``t``, the velocity zero): a :class:`~granular.walls.Rotation` when the row has no
    velocity, a :class:`~granular.walls.Translation` when it has no turn and its pivot at the origin, else a
    motion of that row; :class:`~granular.walls.Static` if it has not started by ``t``. So an engine with
    kernels for the motion still runs the scene. Any other motion is frozen by a wrapper that answers every
    question with the motion's pose at ``t`` and a zero velocity; a static motion is its own hold.

    Example
    -------
    >>> from granular.walls import Rotation
    >>> held = hold(Rotation(pivot=(0.0, 0.0), rate=0.5), t=2.0)
    >>> held, float(held.angle(7.0)), float(held.omega(7.0))
    (Rotation(pivot=[0.0, 0.0], rate=0.5, start=0.0, stop=2.0), 1.0, 0.0)
    """
    from ..walls import Rotation, Static, Translation, kernel_row_of
    if motion.is_static:
        return motion
    row = kernel_row_of(motion)
    if isinstance(row, str):
        return _Held(motion, t)
    px, py, rate, vx, vy, start, stop = (float(a) for a in row)
    if not t > start:
        return Static()
    window = dict(start=start, stop=min(float(t), stop))
    if vx == 0.0 and vy == 0.0:
        return Rotation(pivot=(px, py), rate=rate, **window)
    if rate == 0.0 and px == 0.0 and py == 0.0:
        return Translation(velocity=(vx, vy), **window)
    return _RowMotion([px, py, rate, vx, vy, window["start"], window["stop"]])


#: how deep [fraction of the smaller radius] grains are pressed into what they land on when a scene is built
PRESS = 0.002


def deposit(rng, grains, x_lo: float, x_hi: float, *, floor: float | None = 0.0, base=None,
            press: float = PRESS, periodic: bool = False) -> tuple[np.ndarray, np.ndarray, tuple]:
    r"""Drop ``grains`` one by one, at random ``x`` and angle, until each lands on the floor or on what lies below.

    A grain of sites at body-frame offsets :math:`\mathbf a_k` (radii :math:`r_k`), turned by a
    random :math:`\theta` and placed at a random :math:`x \in [x_{lo} + R_b, x_{hi} - R_b]`
    (:math:`R_b` its bounding radius), comes down from above and stops at the lowest height
    :math:`y` at which no site is pressed deeper than ``press`` times the smaller radius into a
    site placed before (or into ``base``, or below ``floor``): for a placed site at
    :math:`(X_j, Y_j)`, radius :math:`R_j`, and a horizontal gap :math:`\Delta x` below the reach
    :math:`L = r_k + R_j - \mathrm{press}\,\min(r_k, R_j)`,

    .. math:: y \ge Y_j + \sqrt{L^2 - \Delta x^2} - a_{y,k}.

    The largest of these bounds is where it comes to rest, touching (by exactly ``press``) at
    least one neighbour; no pair overlaps by more. This random sequential deposition gives dense,
    contact-rich piles of any shape of grain in :math:`O(n^2)` work, without running dynamics.

    Parameters
    ----------
    rng : numpy.random.Generator
    grains : sequence of Grain
        In order of deposition.
    x_lo, x_hi : float
        Horizontal extent of the pile [length].
    floor : float or None
        Height of a flat floor [length] (None: none; then ``base`` must catch the first grain).
    base : (x, y, r) tuple of (m,) arrays, optional
        Sites already in place (rough-wall spheres, fixed grains).
    press : float
    periodic : bool
        The pile is periodic along x with period ``x_hi - x_lo`` (a box of
        :class:`~granular.boundaries.Periodic` ``x=(x_lo, x_hi)``): ``x`` is drawn from the whole
        ``[x_lo, x_hi)`` and the horizontal gap :math:`\Delta x` is its minimum image, so grains
        near one edge rest on those near the other.

    Returns
    -------
    positions : (n, 2) float64
    angles : (n,) float64
    sites : (x, y, r) tuple of arrays
        Every site of the pile (without ``base``), for placing walls around it.

    Example
    -------
    Two unit disks dropped at the same ``x`` stack up, each pressed ``press * r`` into what is below:

    >>> import numpy as np
    >>> from granular import Disk
    >>> pos, ang, sites = deposit(np.random.default_rng(0), [Disk(1.0)] * 2, 0.0, 1.0, press=0.01)
    >>> pos.round(6).tolist()
    [[0.5, 0.495], [0.5, 1.49]]
    """
    bx, by, br = (np.zeros(0),) * 3 if base is None else (np.asarray(a, dtype=float) for a in base)
    X, Y, Rr = [bx], [by], [br]
    out_x, out_y, out_r = [], [], []
    pos, ang = [], []
    for g in grains:
        th = float(rng.uniform(0.0, 2.0 * np.pi))
        c, s = np.cos(th), np.sin(th)
        ax, ay = np.asarray(g.offsets, dtype=float).T
        ox, oy = c * ax - s * ay, s * ax + c * ay
        r = np.asarray(g.radii, dtype=float)
        if periodic:
            x = float(rng.uniform(x_lo, x_hi))
        else:
            x = float(rng.uniform(x_lo + g.bounding_radius, x_hi - g.bounding_radius))
        y = -np.inf if floor is None else float(np.max(floor + r - press * r - oy))
        px, py, pr = np.concatenate(X), np.concatenate(Y), np.concatenate(Rr)
        for k in range(r.shape[0]):
            reach = r[k] + pr - press * np.minimum(r[k], pr)
            dx = x + ox[k] - px
            if periodic:
                dx = dx - (x_hi - x_lo) * np.rint(dx / (x_hi - x_lo))
            near = np.abs(dx) < reach
            if near.any():
                y = max(y, float(np.max(py[near] + np.sqrt(reach[near] ** 2 - dx[near] ** 2) - oy[k])))
        if not np.isfinite(y):
            raise ValueError("deposit: a grain fell through: give a floor or a base under the whole extent")
        X.append(x + ox), Y.append(y + oy), Rr.append(r)
        out_x.append(x + ox), out_y.append(y + oy), out_r.append(r)
        pos.append((x, y)), ang.append(th)
    return np.array(pos), np.array(ang), (np.concatenate(out_x), np.concatenate(out_y), np.concatenate(out_r))


def _sim(engine: str, law, walls=(), gravity=(0.0, -9.81), integrator="velocity-verlet", boundary=None):
    from ..simulation import Simulation
    return Simulation(law=law, walls=list(walls), gravity=gravity, engine=engine, integrator=integrator,
                      boundary=boundary)


def engine_scenes(seed: int = 0, *, max_overlap: float = 0.5) -> list[tuple[str, Callable]]:
    r"""Small random scenes that together use every kind of piece an engine must handle.

    Returns ``(name, factory)`` pairs; ``factory(engine)`` builds a fresh, ready
    :class:`~granular.Simulation` with ``Simulation(..., engine=engine)``, the same one for the
    same ``seed`` every time (for the restart check). Lengths are in grain diameters (1), masses in
    grain masses (1), gravity 9.81. Grains are stacked, or dropped into a pile by :func:`deposit`,
    each pressed 0.2 % of a radius (about what its weight gives) into what it lands on; walls are
    placed to touch the pile, and every grain gets a random velocity (0.05) and spin (0.2), so that
    contacts slide, roll, form and part during the run. Stiffnesses are
    scaled so that a grain's weight compresses a contact by about :math:`10^{-3}` diameters (the
    paper's :math:`Y = 1000\,g/\sigma`), with damping ratios of 0.1-0.3.

    =====================  ==============================================================================
    scene                  pieces (integrator: ``VelocityVerlet`` unless named)
    =====================  ==============================================================================
    ``disks``              a 5 x 5 stack of disks with 11 smaller ones on top; ``FlatWall`` floor,
                           ``RoughWall`` side walls touching every row;
                           ``GallasSokolowski`` (no memory, viscous friction)
    ``clusters-fixed``     dimers, trimers (``Cluster``) and ``RigidChain``\ s on a row of fixed disks
                           (pairs of fixed bodies are skipped); a ``RoughWall``, and a ``FlatWall``
                           removed after 10 steps while grains touch it (its contacts and memory go);
                           ``LinearSpringDashpot`` with a tangential spring (contact memory);
                           ``SymplecticEuler``
    ``moving-rolling``     disks and dimers on a turning ``RoughWall`` floor (``Rotation``), a
                           ``FlatWall`` pushed in (``Translation``) and a static one;
                           ``RollingResistance`` around ``HertzMindlin`` (two memory values)
    ``materials-rolling``  two materials; a ``MaterialTable`` of ``RollingResistance`` (linear),
                           ``HertzMindlin`` and ``GallasSokolowski``; a floor sliding along itself, a
                           rotating rough wall
    ``free-clusters``      no walls, no gravity: disks, dimers and trimers squeezed together;
                           ``LinearSpringDashpot``; ``Gear5`` (its history crosses the restart)
    ``scalar-law``         disks and dimers between a ``FlatWall`` floor and ``RoughWall`` sides; a
                           user's law, :class:`ScalarSpringDashpot` (a
                           :class:`~granular.contact_laws.ScalarLaw`: the compiled engine compiles its
                           kernel into the loop)
    ``user-walls``         disks and dimers on a :class:`UserFlatWall` belt sliding along itself, a
                           static :class:`UserFlatWall` and a ``FlatWall`` beside them;
                           ``LinearSpringDashpot``
    ``periodic-floor``     a pile of disks and dimers on a ``FlatWall`` floor in a box periodic along x
                           (:class:`~granular.boundaries.Periodic`), resting on each other across the
                           box's edges, with a row of fixed disks (sites of a "wall" of fixed grains)
                           under part of it; ``LinearSpringDashpot`` with a tangential spring
    ``periodic-gas``       no walls, no gravity, periodic along x and y: a pressed lattice of disks
                           (two sizes) and dimers touching across both edges and the corners;
                           ``LinearSpringDashpot``; ``Gear5`` (its wrapped positions cross the restart)
    ``sheared-gas``        no walls, no gravity, a :class:`~granular.boundaries.LeesEdwards` box (shear rate
                           0.5, a phase of two lattice spacings): a pressed, jittered lattice of disks (two
                           sizes) on the linear shear profile, three dimers straddling the x and the sliding y
                           edge, pairs pressed across both; ``LinearSpringDashpot`` with friction (its
                           tangential springs build up across the sliding edge)
    ``contact-sweep``      :func:`contact_sweep`: columns of disks pressed between a ``FlatWall`` and a
                           ``SphereWall`` at overlaps up to ``max_overlap`` of the radius, breathing,
                           sliding and sticking; no gravity;
                           ``GallasSokolowski`` or :class:`ScalarSpringDashpot` by seed
    =====================  ==============================================================================

    Every piece of the first six scenes has a compiled kernel (:mod:`granular.engine.compiled`);
    ``user-walls`` holds what no engine can recognise (a user's wall, reached only through the
    :class:`~granular.walls.Wall` contract), so the compiled engine leaves it to the numpy engine;
    the periodic and sheared scenes run where the engine supports their boundaries
    (:meth:`~granular.engine.Engine.unsupported` says so otherwise).

    Example
    -------
    >>> scenes = engine_scenes(0)
    >>> [name for name, _ in scenes]
    ['disks', 'clusters-fixed', 'moving-rolling', 'materials-rolling', 'free-clusters', 'scalar-law', 'user-walls', 'periodic-floor', 'periodic-gas', 'sheared-gas', 'contact-sweep']
    >>> sim = dict(scenes)["disks"]("numpy")
    >>> sim.state.n_bodies, [w.name for w in sim.walls]
    (36, ['floor', 'left', 'right'])
    """
    from ..contact_laws import GallasSokolowski, HertzMindlin, LinearSpringDashpot, MaterialTable, RollingResistance
    from ..grains import Cluster, Dimer, Disk, RigidChain
    from ..walls import FlatWall as Flat, RoughWall, Rotation, Translation

    def rng(k):
        return np.random.default_rng([seed, k])

    def paper():                    # Y = 1000 g / sigma; damping ratio gamma / sqrt(2 Y) ~ 0.2
        return GallasSokolowski(young=1e4, dissipation=30.0, shear_dissipation=30.0, friction=0.3)

    def linear(friction=0.4):       # k = 1000 m g / sigma; damping ratio gamma / (2 omega0) ~ 0.15
        return LinearSpringDashpot(stiffness=1e4, damping=40.0, friction=friction)

    def hertz(friction=0.4):        # k sqrt(R*) delta^1.5 = m g at delta ~ 1e-3; damping ratio ~ 0.14
        return HertzMindlin(stiffness=1e6, damping=3000.0, friction=friction)

    def rough(x0, y0, x1, y1, **kw):
        return RoughWall((x0, y0), (x1, y1), diameter=0.5, spacing=0.5, **kw)

    def spheres(w):                 # a rough wall's spheres as base sites for deposit
        return w.centers[:, 0], w.centers[:, 1], w.radii

    def add(r, sim, grains, pos, ang, drift=0.0):   # with random velocities (0.05) and spins (0.2)
        n = len(grains)
        return sim.add_grains(grains, pos, angles=ang, velocities=drift + r.normal(0.0, 0.05, (n, 2)),
                              omegas=r.normal(0.0, 0.2, n))

    def side_walls(sites, make_left, make_right):   # touching the pile's extreme sites
        x, _, rad = sites
        lo, hi = int(np.argmin(x - rad)), int(np.argmax(x + rad))
        return (make_left(float(x[lo] - rad[lo] + PRESS * rad[lo])),
                make_right(float(x[hi] + rad[hi] - PRESS * rad[hi])))

    def disks(engine):
        r = rng(1)
        big, small = Disk(1.0, mass=1.0), Disk(0.8, mass=0.64)
        press = PRESS * 0.5                                  # 1e-3: about what a grain's weight gives
        k = np.arange(25)                                    # a 5 x 5 stack of big disks, pressed together
        stack = np.column_stack([0.5 + (1.0 - press) * (k % 5), 0.5 - press + (1.0 - press) * (k // 5)])
        base = (stack[:, 0], stack[:, 1], np.full(25, 0.5))
        pos, ang, _ = deposit(r, [small] * 11, 0.0, 5.0, floor=None, base=base)   # small ones on top
        left = stack[0, 0] - 0.75 + press                    # rough spheres (radius 0.25) touch each row
        right = stack[4, 0] + 0.75 - press
        walls = [Flat((-1.0, 0.0), (6.0, 0.0), name="floor"),
                 rough(left, 0.0, left, 12.0, name="left"), rough(right, 0.0, right, 12.0, name="right")]
        sim = _sim(engine, paper(), walls)
        add(r, sim, [big] * 25 + [small] * 11, np.vstack([stack, pos]), np.concatenate([np.zeros(25), ang]))
        return sim

    def clusters_fixed(engine):
        r = rng(2)
        shapes = [Dimer(0.5, mass=1.0), Cluster.trimer(spacing=0.5, mass=1.0),
                  RigidChain(1.0, 0.25, n_sites=3, mass=1.0)]
        grains = [shapes[k] for k in r.integers(0, 3, 24)]
        fx = 0.5 + 0.99 * np.arange(7)                       # a row of fixed disks, pressed into each other
        base = (fx, np.full(7, 0.5), np.full(7, 0.5))
        pos, ang, sites = deposit(r, grains, 0.0, 7.0, floor=None, base=base)
        everything = tuple(np.concatenate(a) for a in zip(sites, base))    # the walls touch the fixed row too
        left, gate = side_walls(everything, lambda x: rough(x - 0.25, -0.5, x - 0.25, 15.0, name="left"),
                                lambda x: Flat((x, 0.0), (x, 15.0), name="gate"))
        sim = _sim(engine, linear(), [left, gate], integrator="symplectic-euler")
        sim.add_grains(Disk(1.0, mass=1.0), np.column_stack([fx, np.full(7, 0.5)]), fixed=True)
        add(r, sim, grains, pos, ang)
        sim.run(steps=10)
        sim.remove_wall("gate")           # removed while grains touch it: its contacts and memory go
        return sim

    def moving_rolling(engine):
        r = rng(3)
        shapes = [Disk(1.0, mass=1.0), Dimer(0.4, mass=1.0)]
        grains = [shapes[k] for k in r.integers(0, 2, 30)]
        floor = rough(-1.0, 0.0, 8.0, 0.0, name="floor", motion=Rotation(pivot=(3.5, 0.0), rate=0.5))
        pos, ang, sites = deposit(r, grains, 0.0, 7.0, floor=None, base=spheres(floor))
        pusher, right = side_walls(
            sites, lambda x: Flat((x, 0.0), (x, 15.0), name="pusher", motion=Translation(velocity=(0.5, 0.0))),
            lambda x: Flat((x, 0.0), (x, 15.0), name="right"))
        law = RollingResistance(hertz(), coefficient=0.1, viscosity=1e-2)
        sim = _sim(engine, law, [floor, pusher, right])
        add(r, sim, grains, pos, ang)
        return sim

    def user_walls(engine):
        r = rng(6)
        shapes = [Disk(1.0, mass=1.0), Dimer(0.4, mass=1.0)]
        grains = [shapes[k] for k in r.integers(0, 2, 20)]
        pos, ang, sites = deposit(r, grains, 0.0, 4.0)
        belt = UserFlatWall((-2.0, 0.0), (7.0, 0.0), name="user-belt", motion=Translation(velocity=(0.3, 0.0)))
        left, right = side_walls(sites, lambda x: UserFlatWall((x, 0.0), (x, 12.0), name="user-left"),
                                 lambda x: Flat((x, 0.0), (x, 12.0), name="right"))
        sim = _sim(engine, linear(0.5), [belt, left, right])
        add(r, sim, grains, pos, ang)
        return sim

    def scalar_law(engine):
        r = rng(7)
        shapes = [Disk(1.0, mass=1.0), Dimer(0.5, mass=1.0)]
        grains = [shapes[k] for k in r.integers(0, 2, 24)]
        pos, ang, sites = deposit(r, grains, 0.0, 5.0)
        left, right = side_walls(sites, lambda x: rough(x - 0.25, -0.5, x - 0.25, 12.0, name="left"),
                                 lambda x: rough(x + 0.25, -0.5, x + 0.25, 12.0, name="right"))
        sim = _sim(engine, ScalarSpringDashpot(stiffness=1e4, damping=40.0, friction=0.5),
                   [Flat((-2.0, 0.0), (7.0, 0.0), name="floor"), left, right])
        add(r, sim, grains, pos, ang)
        return sim

    def materials_rolling(engine):
        r = rng(4)
        shapes = [Disk(1.0, mass=1.0, material=0), Disk(0.9, mass=0.81, material=1),
                  Dimer(0.3, diameter=0.8, mass=0.8, material=1)]
        grains = [shapes[k] for k in r.integers(0, 3, 30)]
        law = MaterialTable({(0, 0): RollingResistance(linear(0.5), coefficient=0.2, viscosity=1e-2),
                             (0, 1): hertz(0.3), (1, 1): paper()})
        pos, ang, sites = deposit(r, grains, 0.0, 6.0)
        left, right = side_walls(
            sites, lambda x: rough(x - 0.25, -0.5, x - 0.25, 12.0, name="left", material=0,
                                   motion=Rotation(pivot=(x - 0.25, 0.0), rate=-0.2)),
            lambda x: Flat((x, 0.0), (x, 12.0), name="right", material=0))
        floor = Flat((-3.0, 0.0), (9.0, 0.0), name="floor", material=1, motion=Translation(velocity=(0.2, 0.0)))
        sim = _sim(engine, law, [floor, left, right])
        add(r, sim, grains, pos, ang)
        return sim

    def free_clusters(engine):
        r = rng(5)
        shapes = [Disk(1.0, mass=1.0), Dimer(0.5, mass=1.0), Cluster.trimer(spacing=0.5, mass=1.0)]
        grains = [shapes[k] for k in r.integers(0, 3, 30)]
        pos, ang, _ = deposit(r, grains, 0.0, 6.0)
        sim = _sim(engine, linear(0.5), gravity=(0.0, 0.0), integrator="gear5")
        add(r, sim, grains, pos, ang, drift=-0.1 * (pos - pos.mean(axis=0)))   # squeezed towards the middle
        return sim

    def periodic_floor(engine):
        from ..boundaries import Periodic
        r = rng(8)
        shapes = [Disk(1.0, mass=1.0), Dimer(0.5, mass=1.0)]
        grains = [shapes[k] for k in r.integers(0, 2, 26)]
        fx = np.array([4.5, 5.5, 6.5, 0.5])                  # fixed disks on the floor, across the edge at x = 7
        reach = 1.0 - PRESS * 0.5
        edge = (0.0, 0.5 + np.sqrt(reach ** 2 - 0.25))     # a disk on the two fixed ones at the edge, x = 7 = 0
        base = (np.append(fx, edge[0]), np.append(np.full(4, 0.5), edge[1]), np.full(5, 0.5))
        pos, ang, _ = deposit(r, grains, 0.0, 7.0, base=base, periodic=True)
        sim = _sim(engine, linear(0.5), [Flat((-2.0, 0.0), (9.0, 0.0), name="floor")],
                   boundary=Periodic(x=(0.0, 7.0)))
        sim.add_grains(Disk(1.0, mass=1.0), np.column_stack([fx, np.full(4, 0.5)]), fixed=True)
        add(r, sim, [Disk(1.0, mass=1.0)] + grains, np.vstack([edge, pos]), np.concatenate([[0.0], ang]))
        return sim

    def periodic_gas(engine):
        from ..boundaries import Periodic
        r = rng(9)
        n, gap = 7, 0.99                                     # a 7 x 7 lattice, neighbours pressed 1 %
        k = np.arange(n * n)
        pos = np.column_stack([(k % n) * gap, (k // n) * gap]) + 0.004    # the first row and column at the edges
        shapes = [Disk(1.0, mass=1.0), Disk(0.9, mass=0.81), Dimer(0.3, diameter=0.62, mass=0.6)]
        pick = r.integers(0, 3, n * n)
        pick[k % n == 0] = 0                                 # (the columns and rows at the edges: big disks,
        pick[k // n == 0] = 0                                #  pressed against their images)
        grains = [shapes[j] for j in pick]
        sim = _sim(engine, linear(0.5), gravity=(0.0, 0.0), integrator="gear5",
                   boundary=Periodic(x=(0.0, n * gap), y=(0.0, n * gap)))
        add(r, sim, grains, pos, r.uniform(0.0, 2.0 * np.pi, n * n), drift=np.array([-0.3, -0.2]))   # (they cross)
        return sim

    def sheared_gas(engine):
        from ..boundaries import LeesEdwards
        r = rng(10)
        n, gap, rate = 7, 0.99, 0.5                          # a 7 x 7 lattice, neighbours pressed 1 %
        L = n * gap
        k = np.arange(n * n)
        pos = np.column_stack([(k % n) * gap, (k // n) * gap]) + 0.004 + r.uniform(-0.002, 0.002, (n * n, 2))
        shapes = [Disk(1.0, mass=1.0), Disk(0.9, mass=0.81), Dimer(0.3, diameter=0.62, mass=0.6)]
        pick = r.integers(0, 2, n * n)
        pick[k % n == 0] = 0                                 # (the edges' columns and rows: big disks, pressed
        pick[k // n == 0] = 0                                #  against their images through both edges)
        ang = r.uniform(0.0, 2.0 * np.pi, n * n)
        for site, a in ((3, 0.5 * np.pi), (5 * n, 0.0), (n + 6, 0.0)):   # dimers with a site across the y edge
            pick[site], ang[site] = 2, a                     # (the bottom row), the x edge and beside it
        grains = [shapes[j] for j in pick]
        box = LeesEdwards(x=(0.0, L), y=(0.0, L), shear_rate=rate, phase=2.0 * gap)   # (rows aligned across y)
        sim = _sim(engine, linear(0.5), gravity=(0.0, 0.0), boundary=box)
        drift = np.column_stack([rate * (pos[:, 1] - 0.5 * L), np.zeros(n * n)])       # the shear profile
        add(r, sim, grains, pos, ang, drift=drift)
        return sim

    return [("disks", disks), ("clusters-fixed", clusters_fixed), ("moving-rolling", moving_rolling),
            ("materials-rolling", materials_rolling), ("free-clusters", free_clusters), ("scalar-law", scalar_law),
            ("user-walls", user_walls), ("periodic-floor", periodic_floor), ("periodic-gas", periodic_gas),
            ("sheared-gas", sheared_gas),
            ("contact-sweep", contact_sweep(None, max_overlap=max_overlap, seed=seed))]


def contact_sweep(law=None, *, max_overlap: float = 0.5, seed: int = 0) -> Callable:
    r"""A scene of every kind of contact at every depth: ``factory(engine)`` builds it (gravity off).

    Ten columns of two unit disks (diameter 1, mass 1) stand between a ``FlatWall`` floor and a
    sphere of a ``SphereWall`` (diameter 1), every contact pressed to an overlap from
    :math:`10^{-3}` to 0.9 of ``max_overlap`` (a fraction of the smaller radius, log-spaced over the
    columns) so that the forces about balance and the contacts last (3 % off balance: they breathe,
    approaching and receding); the disks are launched sideways to slide (speed 1) or stick
    (1e-3), with spins. It is the engine checks' counterpart of :func:`~granular.testing.contact_samples`:
    deep contacts, wall contacts, sliding and sticking, with the forces, memory and energy of the
    engine under test compared with the reference's. ``law`` (default: ``GallasSokolowski`` or
    :class:`ScalarSpringDashpot`, by ``seed``) lets
    :func:`check_engine` run a user's law through every engine.

    Example
    -------
    >>> sim = contact_sweep(max_overlap=0.5)("numpy")
    >>> sim.state.n_bodies, [w.name for w in sim.walls]
    (20, ['floor', 'spheres'])
    >>> 0.43 < float(0.5 - sim.state.q[1, :10].min()) / 0.5 < 0.47    # the deepest floor contact, in radii
    True
    """
    from ..contact_laws import GallasSokolowski, HertzMindlin
    from ..grains import Disk
    from ..walls import FlatWall as Flat
    if law is None:
        law = [GallasSokolowski(young=1e4, dissipation=30.0, shear_dissipation=30.0, friction=0.3),
               ScalarSpringDashpot(stiffness=1e4, damping=40.0, friction=0.5)][seed % 2]

    def factory(engine):
        from ..simulation import Simulation
        from ..walls import SphereWall
        rng = np.random.default_rng([seed, 99])
        # columns floor | disk | disk | sphere, each contact pressed so that the forces balance (the Hertz
        # force k sqrt(R* d) d needs a deeper grain-grain and sphere contact, R* = 1/4, than the floor's 1/2)
        hertz = isinstance(law, HertzMindlin) or isinstance(getattr(law, "law", None), HertzMindlin)
        deeper = 2.0 ** (1.0 / 3.0) if hertz else 1.0
        depth = 0.5 * max_overlap * 0.9 / deeper * np.geomspace(1e-3, 1.0, 10)  # floor overlaps [length]
        depth = depth * (1.0 + 0.03 * rng.choice([-1.0, 1.0], 10))               # a little off: they breathe
        x = 3.0 * np.arange(10)
        ya = 0.5 - depth
        yb = ya + 1.0 - deeper * depth
        ys = yb + 1.0 - deeper * depth
        spheres = SphereWall(np.column_stack([x, ys]), 1.0, name="spheres")
        pos = np.vstack([np.column_stack([x, ya]), np.column_stack([x, yb])])
        vt = np.where(np.arange(20) % 2 == 0, 1.0, 1e-3) * rng.choice([-1.0, 1.0], 20)   # sliding / sticking
        vel = np.column_stack([vt, rng.normal(0.0, 1e-3, 20)])
        sim = Simulation(law=law, walls=[Flat((-2.0, 0.0), (32.0, 0.0), name="floor"), spheres], gravity=(0.0, 0.0),
                         engine=engine, overlap_tolerance=max(0.05, max_overlap),
                         max_overlap=min(1.0, 1.5 * max_overlap))
        sim.add_grains(Disk(1.0, mass=1.0), pos, velocities=vel, omegas=rng.normal(0.0, 0.5, 20))
        return sim
    return factory


# ============================================================================================ comparisons
#: how many units in the last place (ulp) of the largest site coordinate two correct engines may place
#: a site apart (measured on the scenes of :func:`engine_scenes`: the numpy engine's forces differ from
#: the reference's by at most 0.5 ulp times the stiffness; see :func:`position_rounding`)
ROUNDING_ULPS = 8


def _max_abs(a) -> float:
    a = np.asarray(a, dtype=np.float64)
    return float(np.max(np.abs(a))) if a.size else 0.0


def position_rounding(law, sets, x, y, dt: float) -> dict:
    r"""How much two correct engines may differ because they round site positions differently.

    A site centre :math:`\mathbf X_b + R(\theta_b)\mathbf a_s` is a sum of rounded numbers, and two
    engines that form it in a different order (complex numbers, a fused multiply-add, another
    summation order) may place a site one unit in the last place (ulp) apart: at coordinates of
    size 6 that is :math:`9\times10^{-16}`, which changes an overlap of :math:`10^{-3}` by a part in
    :math:`10^{12}`, and with it the force and the memory of the contact. So the reference's
    contacts are evaluated again with every overlap deepened by

    .. math:: \Delta\delta = N_{ulp}\;\operatorname{ulp}\!\left(\max_s \max(|x_s|, |y_s|)\right),
              \qquad N_{ulp} = \texttt{ROUNDING\_ULPS},

    and the largest changes of :math:`f_n, f_t` (``"force"``) and of each row of the new memory
    (``"memory"``) are the allowances added to the relative tolerances of :func:`compare_forces`
    and :func:`compare_contact_sets`. For a linear spring the force allowance is
    :math:`k\,\Delta\delta`.

    Parameters
    ----------
    law : ContactLaw
    sets : iterable of (kind, Contacts, ContactForces)
        The touching contacts (:attr:`ReferenceStep.sets <granular.engine.reference.ReferenceStep>`).
    x, y : (n_sites,) float64
        Site centres [length].
    dt : float
        Time step (for laws with memory).

    Returns
    -------
    dict
        ``shift`` :math:`\Delta\delta` [length], ``force`` [force] and ``memory`` (``(k,)``, the
        memory's own units); zeros without contacts.

    Example
    -------
    >>> import numpy as np
    >>> from granular.contacts import Contacts
    >>> from granular.contact_laws import LinearSpringDashpot
    >>> c = Contacts.from_arrays(xi=[0.0], yi=[0.0], ri=[0.5], xj=[0.99], yj=[0.0], rj=[0.5], history=[[0.0]])
    >>> r = position_rounding(LinearSpringDashpot(stiffness=1e4), [("site", c, None)], np.array([6.0]),
    ...                       np.zeros(1), dt=1e-3)
    >>> bool(np.isclose(r["force"], 1e4 * r["shift"])), bool(r["shift"] == ROUNDING_ULPS * np.spacing(6.0))
    (True, True)
    """
    shift = float(ROUNDING_ULPS * np.spacing(max(_max_abs(x), _max_abs(y))))
    force, memory = 0.0, np.zeros(law.history_size)
    for _, c, _ in sets:
        if len(c) == 0:
            continue
        pressed = c.copy()
        pressed.overlap = c.overlap + shift
        a, b = law.evaluate(c, dt), law.evaluate(pressed, dt)
        force = max(force, _max_abs(b.normal - a.normal), _max_abs(b.tangential - a.tangential))
        if memory.size:
            memory = np.maximum(memory, np.abs(np.asarray(b.history) - np.asarray(a.history)).max(axis=1))
    return {"shift": shift, "force": float(force), "memory": memory}


def compare_forces(forces, reference, *, rtol: float = 1e-12, length: float = 1.0, floor: float = 0.0,
                   scene: str = "") -> dict:
    r"""Check an engine's per-body forces against the reference's; raise :class:`~granular.errors.ConformanceError` if they differ.

    With :math:`S_F = \max_b \max(|F^{ref}_{x,b}|, |F^{ref}_{y,b}|)` the scene's force scale,
    :math:`S_\tau = \max(\max_b |\tau^{ref}_b|,\ S_F\,\ell)` its torque scale (``length``
    :math:`\ell`, e.g. the mean site radius, keeps the torque scale meaningful when every torque
    vanishes) and :math:`\delta F` = ``floor`` the rounding allowance of
    :func:`position_rounding`, the check is

    .. math:: \max_b |\mathbf F_b - \mathbf F^{ref}_b| \le \mathrm{rtol}\,S_F + \delta F, \qquad
              \max_b |\tau_b - \tau^{ref}_b| \le \mathrm{rtol}\,S_\tau + \delta F\,\ell

    (componentwise): an absolute tolerance, so bodies with almost no force are not held to a
    relative error they cannot have.

    Parameters
    ----------
    forces, reference : (3, n_bodies) array_like
        ``fx, fy, torque`` per body [force, force length], from the engine and from
        :class:`~granular.engine.reference.ReferenceEngine`.
    rtol : float
        Tolerance relative to the scales.
    length : float
        Lever arm [length] of the torque scale and of the rounding allowance.
    floor : float
        Rounding allowance :math:`\delta F` [force] (default 0: rtol alone).
    scene : str
        Named in the message.

    Returns
    -------
    dict
        ``force_error`` and ``torque_error`` (the largest deviations divided by their scales),
        ``force_scale``, ``torque_scale``, ``rounding_floor``.

    Example
    -------
    >>> import numpy as np
    >>> ref = np.array([[1.0, -1.0], [0.5, -0.5], [0.1, 0.1]])
    >>> compare_forces(ref + 1e-14, ref)["force_error"] < 1e-12
    True
    >>> compare_forces(1.001 * ref, ref, scene="demo")
    Traceback (most recent call last):
    ...
    granular.errors.ConformanceError: forces_match_reference: demo: fx, fy differ from the reference by up to 1.000e-03 at body 0 ...
    """
    F = np.asarray(forces, dtype=np.float64)
    R = np.asarray(reference, dtype=np.float64)
    if not (F.shape == R.shape and F.ndim == 2 and F.shape[0] == 3):
        raise ConformanceError(f"forces_match_reference: {scene}: the engine's forces have shape {F.shape}, the "
                             f"reference's {R.shape}; both must be (3, n_bodies)")
    if not np.isfinite(F).all():
        raise ConformanceError(f"forces_match_reference: {scene}: the engine's forces are not all finite")
    f_scale = max(_max_abs(R[:2]), 1e-300)
    t_scale = max(_max_abs(R[2]), f_scale * float(length), 1e-300)
    df = np.abs(F[:2] - R[:2]).max(axis=0) if F.shape[1] else np.zeros(0)
    dt = np.abs(F[2] - R[2])
    worst_f, worst_t = (float(df.max()), float(dt.max())) if df.size else (0.0, 0.0)
    if not worst_f <= rtol * f_scale + floor:
        raise ConformanceError(f"forces_match_reference: {scene}: fx, fy differ from the reference by up to "
                             f"{worst_f:.3e} at body {int(np.argmax(df))} ({worst_f / f_scale:.3e} of the force scale "
                             f"{f_scale:.3e} = max |F|; allowed rtol {rtol:g} of it + rounding {floor:.3e})")
    if not worst_t <= rtol * t_scale + floor * float(length):
        raise ConformanceError(f"forces_match_reference: {scene}: torques differ from the reference by up to "
                             f"{worst_t:.3e} at body {int(np.argmax(dt))} ({worst_t / t_scale:.3e} of the torque "
                             f"scale {t_scale:.3e}; allowed rtol {rtol:g} of it + rounding {floor * length:.3e})")
    return {"force_error": worst_f / f_scale, "torque_error": worst_t / t_scale, "force_scale": f_scale,
            "torque_scale": t_scale, "rounding_floor": float(floor)}


def _by_key(kind, c, f, n_sites: int, n_elements: dict, k: int) -> dict:
    """One contact set as arrays sorted by contact key."""
    width = n_sites if kind == "site" else n_elements[kind]
    keys = np.asarray(c.i, np.int64) * np.int64(width) + np.asarray(c.j, np.int64)
    o = np.argsort(keys, kind="stable")
    m = keys.shape[0]
    tau = np.zeros(m) if f.torque is None else np.asarray(f.torque, np.float64)
    return {"keys": keys[o], "normal": np.asarray(f.normal, np.float64)[o],
            "tangential": np.asarray(f.tangential, np.float64)[o], "torque": tau[o],
            "memory_in": np.asarray(c.history, np.float64).reshape(k, m)[:, o],
            "memory_out": np.asarray(f.history, np.float64).reshape(k, m)[:, o],
            **{g: np.asarray(getattr(c, g), np.float64)[o] for g in _GEOMETRY + ("distance", "omega_i", "omega_j")}}


#: the contact geometry and kinematics :func:`compare_contact_sets` compares (with the forces and memory)
_GEOMETRY = ("overlap", "nx", "ny", "vn", "vt")


def compare_contact_sets(engine_sets, reference_sets, *, n_sites: int, n_elements: dict, history_size: int,
                         rtol: float = 1e-12, length: float = 1.0, floor: float = 0.0, memory_floor=None,
                         shift: float = 0.0, scene: str = "") -> dict:
    r"""Check that an engine found the reference's touching contacts, with the same geometry, forces and memory.

    For every kind (``"site"`` or a wall's name) the contacts are identified by their keys,
    ``i * n_sites + j`` (site pairs, ``i < j``) or ``site * n_elements + element`` (walls), and
    the two sorted key lists must be equal. For matched contacts the normal and tangential forces
    must agree to ``rtol`` times the largest :math:`|f_n|, |f_t|` of the scene plus the rounding
    allowance ``floor`` (:func:`position_rounding`), rolling torques to ``length`` times that, and
    each row of memory (the memory the law was given and the memory it returned) to ``rtol``
    times the largest magnitude of that row plus that row's ``memory_floor``. The geometry the
    law was given must agree too (so that the sets an engine reports, which its energies are
    computed from, are its own answer and right, not only its forces): the overlap
    :math:`\delta` to ``rtol`` of the largest overlap plus the position rounding ``shift``
    :math:`\Delta\delta`; the unit normal :math:`\hat n` to ``rtol`` plus the turn
    :math:`\Delta\delta / d_{min}` that shift makes at the closest contact (:math:`d_{min}` the
    smallest centre distance); :math:`v_n, v_t` to ``rtol`` of the largest relative speed
    :math:`v_{max}` plus :math:`v_{max}\Delta\delta/d_{min} + \omega_{max}\Delta\delta`.

    Parameters
    ----------
    engine_sets : iterable of ContactSet or (kind, Contacts, ContactForces)
        What the engine reports (``sim.contacts()``); kinds without contacts may be missing.
    reference_sets : iterable of (kind, Contacts, ContactForces)
        :attr:`ReferenceStep.sets <granular.engine.reference.ReferenceStep>`.
    n_sites : int
    n_elements : dict
        ``wall name -> wall.n_elements``.
    history_size : int
        ``law.history_size``.
    rtol, length, floor, scene :
        As for :func:`compare_forces`.
    memory_floor : (history_size,) array_like, optional
        Rounding allowance of each memory row (default zeros).
    shift : float
        The rounding of the overlaps, :math:`\Delta\delta` of :func:`position_rounding` [length] (default 0).

    Returns
    -------
    dict
        ``contacts`` (per kind, how many), ``contact_force_error``, ``memory_error`` and
        ``geometry_error`` (the largest deviations divided by their scales).
    """
    def table(sets):
        out = {}
        for s in sets:
            kind, c, f = (s.kind, s.contacts, s.forces) if hasattr(s, "kind") else s
            out[kind] = _by_key(kind, c, f, n_sites, n_elements, history_size)
        return out

    eng, ref = table(engine_sets), table(reference_sets)
    empty = {"keys": np.zeros(0, np.int64)}
    for kind in sorted(set(eng) | set(ref)):
        a, b = eng.get(kind, empty)["keys"], ref.get(kind, empty)["keys"]
        if not np.array_equal(a, b):
            only_e = np.setdiff1d(a, b)[:5].tolist()
            only_r = np.setdiff1d(b, a)[:5].tolist()
            raise ConformanceError(
                f"memory_matches_reference: {scene}: the engine's touching {kind!r} contacts differ from the "
                f"reference's: {a.shape[0]} vs {b.shape[0]}; keys only in the engine {only_e}, only in the "
                f"reference {only_r}")
    kinds = [kd for kd in ref if ref[kd]["keys"].size]
    f_scale = max([_max_abs(ref[kd][q]) for kd in kinds for q in ("normal", "tangential")] + [1e-300])
    scales = {"normal": f_scale, "tangential": f_scale, "torque": max(f_scale * float(length), 1e-300)}
    allowed = {"normal": floor, "tangential": floor, "torque": floor * float(length)}
    f_err = m_err = 0.0
    for q in ("normal", "tangential", "torque"):
        for kd in kinds:
            d = _max_abs(eng[kd][q] - ref[kd][q])
            if not d <= rtol * scales[q] + allowed[q]:
                raise ConformanceError(f"memory_matches_reference: {scene}: {q} force of the {kd!r} contacts differs "
                                     f"from the reference by {d:.3e}, {d / scales[q]:.3e} of the scale "
                                     f"{scales[q]:.3e} (allowed rtol {rtol:g} of it + rounding {allowed[q]:.3e})")
            f_err = max(f_err, d / scales[q])
    g_err = 0.0
    if kinds:
        big = lambda *qs: max([_max_abs(ref[kd][q]) for kd in kinds for q in qs] + [1e-300])
        d_min = min(float(np.min(ref[kd]["distance"])) for kd in kinds)
        turn = float(shift) / d_min if d_min > 0 else math.inf
        v_max, w_max = big("vn", "vt"), big("omega_i", "omega_j")
        for q, scale, extra in (("overlap", big("overlap"), float(shift)), ("nx", 1.0, turn), ("ny", 1.0, turn),
                                ("vn", v_max, v_max * turn + w_max * float(shift)),
                                ("vt", v_max, v_max * turn + w_max * float(shift))):
            for kd in kinds:
                d = _max_abs(eng[kd][q] - ref[kd][q])
                if not d <= rtol * scale + extra:
                    raise ConformanceError(f"memory_matches_reference: {scene}: the {q} of the {kd!r} contacts differs "
                                         f"from the reference by {d:.3e}, {d / scale:.3e} of the scale {scale:.3e} "
                                         f"(allowed rtol {rtol:g} of it + rounding {extra:.3e})")
                g_err = max(g_err, d / scale)
    mfloor = np.zeros(history_size) if memory_floor is None else np.asarray(memory_floor, np.float64)
    for q in ("memory_in", "memory_out"):
        for row in range(history_size):
            scale = max([_max_abs(ref[kd][q][row]) for kd in kinds] + [1e-300])
            extra = float(mfloor[row]) if q == "memory_out" else 0.0     # the given memory is the same table
            for kd in kinds:
                d = _max_abs(eng[kd][q][row] - ref[kd][q][row])
                what = "the memory given to the law" if q == "memory_in" else "the new memory"
                if not d <= rtol * scale + extra:
                    raise ConformanceError(f"memory_matches_reference: {scene}: {what} (row {row}) of the {kd!r} "
                                         f"contacts differs from the reference by {d:.3e}, {d / scale:.3e} of the "
                                         f"scale {scale:.3e} (allowed rtol {rtol:g} of it + rounding {extra:.3e})")
                m_err = max(m_err, d / scale)
    return {"contacts": {kd: int(ref[kd]["keys"].size) for kd in ref}, "contact_force_error": f_err,
            "memory_error": m_err, "geometry_error": g_err}


# ============================================================================================ the checks
@dataclass
class _Case:
    """One scene of one seed, run once for ``steps`` steps with the engine under test."""

    label: str
    factory: Callable
    engine: str
    rtol: float
    steps: int
    law_class: type = None
    _sim: object = field(default=None, repr=False)

    @property
    def sim(self):
        if self._sim is None:
            sim = self.factory(self.engine)
            sim.run(steps=self.steps)
            self.q, self.v = sim.state.q.copy(), sim.state.v.copy()
            self._sim = sim
        return self._sim


def _length(sim) -> float:
    return float(np.mean(sim.state.site_radius))


def _reference(case: _Case):
    """The reference step at the case's state, and the rounding allowances (:func:`position_rounding`)."""
    from ..engine.reference import ReferenceEngine, site_positions
    sim = case.sim
    step = ReferenceEngine().evaluate(sim)
    x, y = site_positions(sim.state, sim.state.q)
    return step, position_rounding(sim.law, step.sets, x, y, sim.dt)


def check_forces_match_reference(case: _Case) -> dict:
    """``sim.forces()`` against :meth:`ReferenceEngine.evaluate` (see :func:`compare_forces`)."""
    sim = case.sim
    step, rounding = _reference(case)
    return compare_forces(sim.forces(), step.forces, rtol=case.rtol, length=_length(sim),
                          floor=rounding["force"], scene=case.label)


def check_memory_matches_reference(case: _Case) -> dict:
    """``sim.contacts()`` (the engine under test's own :meth:`~granular.engine.Engine.contacts`) against the
    reference's touching contacts (see :func:`compare_contact_sets`)."""
    sim = case.sim
    step, rounding = _reference(case)
    return compare_contact_sets(sim.contacts(), step.sets, n_sites=sim.state.n_sites,
                                n_elements={w.name: w.n_elements for w in sim.walls},
                                history_size=sim.law.history_size, rtol=case.rtol, length=_length(sim),
                                floor=rounding["force"], memory_floor=rounding["memory"], shift=rounding["shift"],
                                scene=case.label)


def check_newton_third_law(case: _Case) -> dict:
    r"""Forces and torques about the origin on bodies plus walls sum to zero (the engine's own numbers)."""
    sim = case.sim
    F = sim.forces()
    x, y = sim.state.q[0], sim.state.q[1]
    total = np.array([F[0].sum(), F[1].sum()])
    size = float(np.abs(F[:2]).sum())
    moment = float(np.sum(F[2] + x * F[1] - y * F[0]))
    msize = float(np.sum(np.abs(F[2]) + np.abs(x * F[1]) + np.abs(y * F[0])))
    box = sim.boundary
    for cs in sim.contacts():
        if cs.kind == "site":
            if box is not None and len(cs.contacts):        # periodic: F and -F act at points a box length apart
                c, f = cs.contacts, cs.forces
                fx = -f.normal * c.nx - f.tangential * c.ny
                fy = -f.normal * c.ny + f.tangential * c.nx
                dx = x[c.body_i] + c.axi - x[c.body_j] - c.axj     # a whole number of box lengths, if the
                dy = y[c.body_i] + c.ayi - y[c.body_j] - c.ayj     # branch vectors meet at one contact point
                mx, my = (box.image(dx, dy, sim.state.t)[:2] if box.shears else box.minimum_image(dx, dy))
                lx, ly = dx - mx, dy - my                        # (a sheared box: k_y (delta(t), L_y) + n L_x)
                moment -= float(np.sum(lx * fy - ly * fx))       # (the rest, mx, my, must vanish: it stays in)
                msize += float(np.sum(np.abs(lx * fy) + np.abs(ly * fx)))
            continue
        c, f = cs.contacts, cs.forces                     # the wall takes -F_i at the contact point
        fx = -f.normal * c.nx - f.tangential * c.ny
        fy = -f.normal * c.ny + f.tangential * c.nx
        px, py = x[c.body_i] + c.axi, y[c.body_i] + c.ayi
        tau = np.zeros(len(c)) if f.torque is None else f.torque
        total -= (fx.sum(), fy.sum())
        size += float(np.abs(fx).sum() + np.abs(fy).sum())
        moment -= float(np.sum(px * fy - py * fx + tau))
        msize += float(np.sum(np.abs(px * fy) + np.abs(py * fx) + np.abs(tau)))
    f_err = float(np.abs(total).max()) / max(size, 1e-300)
    m_err = abs(moment) / max(msize, 1e-300)
    if not f_err <= case.rtol:
        raise ConformanceError(f"newton_third_law: {case.label}: the contact forces on bodies and walls sum to "
                             f"{total.tolist()}, {f_err:.3e} of their total magnitude {size:.3e} (rtol {case.rtol:g})")
    if not m_err <= case.rtol:
        raise ConformanceError(f"newton_third_law: {case.label}: the contact torques about the origin sum to "
                             f"{moment:.3e}, {m_err:.3e} of their total magnitude {msize:.3e} (rtol {case.rtol:g})")
    return {"force_sum": f_err, "torque_sum": m_err}


def check_dissipation(case: _Case) -> dict:
    """Gravity off, walls held still: the total energy never rises by more than :data:`ENERGY_TOLERANCE`.

    A sheared box (:class:`~granular.boundaries.LeesEdwards`) cannot be held still: its sliding images drive the
    grains. There the energy less the work the boundary did so far (the ledger's ``work_walls``, the contacts'
    :math:`F_x(v_{j'} - v_j)` and the x-velocity jumps of the wraps) must not rise: an engine that books the
    boundary's work wrongly, or creates energy at the sliding edge, fails.
    """
    sim = case.factory(case.engine)
    sim.set_gravity((0.0, 0.0))
    for w in sim.walls:
        if not w.motion.is_static:
            sim.set_motion(w, hold(w.motion, sim.state.t))
    shears = bool(getattr(sim.boundary, "shears", False))
    if shears and not sim.energy_ledger:
        raise ConformanceError(f"dissipation: {case.label}: a sheared box's scene needs the energy ledger on (the "
                               "boundary's work is taken out of the energy); build it with energy_ledger=True")

    def budget():
        e = sim.energies()["total"]
        return e - sim.energy_balance()["work_walls"] if shears and sim.state.step else e
    e = [budget()]
    every = 10
    for _ in range(max(1, 2 * case.steps // every)):
        sim.run(steps=every)
        e.append(budget())
    e = np.array(e)
    if not (np.isfinite(e).all() and e[0] > 0):
        raise ConformanceError(f"dissipation: {case.label}: the energies must be finite and start positive, got "
                             f"{e.tolist()}")
    rise = float(np.max(np.diff(e))) / e[0]
    if not rise <= ENERGY_TOLERANCE:
        raise ConformanceError(f"dissipation: {case.label}: with gravity off and the walls still, the total energy rose "
                             f"by {rise:.3e} of its initial value {e[0]:.4g} between two samples (allowed "
                             f"{ENERGY_TOLERANCE:g}); energies every {every} steps: {np.round(e, 6).tolist()}")
    return {"energy_rise": rise, "energy_lost": float(1.0 - e[-1] / e[0])}


def check_restart_bit_exact(case: _Case) -> dict:
    """Save after ``steps // 2`` steps, load, finish: positions and velocities equal the uninterrupted run's."""
    from ..checkpoint import load_checkpoint, save_checkpoint
    case.sim                                              # the uninterrupted run (its q, v were recorded)
    half = case.steps // 2
    first = case.factory(case.engine)
    first.run(steps=half)
    with tempfile.TemporaryDirectory() as tmp:
        path = save_checkpoint(first, Path(tmp) / "engine-check.npz")
        classes = {"UserFlatWall": UserFlatWall, "ScalarSpringDashpot": ScalarSpringDashpot}
        if case.law_class is not None:
            classes[case.law_class.__name__] = case.law_class
        for piece in [*first.walls, *(w.motion for w in first.walls), first.law, first.integrator]:
            classes.setdefault(type(piece).__name__, type(piece))     # (a scene's own classes, by name)
        resumed = load_checkpoint(path, classes=classes)
    if getattr(resumed, "engine", case.engine) != case.engine:
        resumed.engine = case.engine                      # continue with the engine under test
    resumed.run(steps=case.steps - half)
    dq = float(np.max(np.abs(resumed.state.q - case.q))) if case.q.size else 0.0
    dv = float(np.max(np.abs(resumed.state.v - case.v))) if case.v.size else 0.0
    if not (np.array_equal(resumed.state.q, case.q) and np.array_equal(resumed.state.v, case.v)):
        raise ConformanceError(f"restart_bit_exact: {case.label}: after a checkpoint at step {half} and "
                             f"{case.steps - half} more steps the run differs from the uninterrupted one: "
                             f"max |dq| = {dq:.3e}, max |dv| = {dv:.3e} (must be 0)")
    return {"restart_steps": (half, case.steps - half)}


def _cannot_run(engine: str, factory) -> list[str]:
    """Why ``engine`` cannot run the scene ``factory`` builds (empty: it can), from the engine's own
    :meth:`~granular.engine.Engine.unsupported`. ``"numpy"`` runs everything and ``"auto"`` falls back
    to it; ``"compiled"`` has kernels for the built-in pieces only."""
    if engine != "compiled":
        return []
    from ..engine.compiled import CompiledEngine
    return list(CompiledEngine().unsupported(factory("numpy")))


#: the checks of :func:`check_engine`, in the order they run
ENGINE_CHECKS = {
    "forces_match_reference": check_forces_match_reference,
    "memory_matches_reference": check_memory_matches_reference,
    "newton_third_law": check_newton_third_law,
    "dissipation": check_dissipation,
    "restart_bit_exact": check_restart_bit_exact,
}


def check_engine(engine: str = "numpy", *, seeds=(0, 1), rtol: float = 1e-12, steps: int = 60,
                 skip: tuple[str, ...] = (), law=None, max_overlap: float = 0.5, scenes=None) -> dict:
    r"""Run every engine check on every scene of :func:`engine_scenes` for each seed.

    Parameters
    ----------
    engine : str
        The engine under test, as ``Simulation(engine=...)`` takes it: ``"numpy"``,
        ``"compiled"``, ``"reference"`` or ``"auto"``.
    seeds : iterable of int
        One set of random scenes per seed.
    rtol : float
        Tolerance of the comparisons with the reference and of Newton's third law, relative to
        each quantity's scale (1e-12: agreement to rounding).
    steps : int
        Steps run before the checks (so that contacts, memory and motion exist); the
        ``dissipation`` check runs ``2 * steps``, ``restart_bit_exact`` saves at ``steps // 2``.
    skip : tuple of str
        Names of checks to leave out (give the reason in your test).
    law : ContactLaw, optional
        A law of your own: then only :func:`contact_sweep` runs, with this law (grain-grain, flat-wall
        and sphere-wall contacts up to ``max_overlap``, sliding and sticking), so that e.g.
        ``check_engine("compiled", law=MyScalarLaw())`` compares your compiled kernel, and
        ``check_engine("numpy", law=MyLaw())`` your law's energy, in a running scene with the
        reference. Default: the shipped scenes of :func:`engine_scenes`, ``contact-sweep`` among them.
    max_overlap : float
        Deepest overlap of ``contact-sweep``, a fraction of the radius (default 0.5, the simulation's).
    scenes : list of (str, callable), optional
        Scenes of your own instead: ``(name, factory)`` pairs, ``factory(engine)`` a new
        :class:`~granular.Simulation` on that engine (``seeds`` then only label the runs), e.g. a scene
        with a wall of your own, so that ``check_engine("compiled", scenes=[("hopper", make)])`` compares
        its compiled run with the reference. The classes of its walls, motions, law and integrator are
        passed to :func:`~granular.checkpoint.load_checkpoint` by ``restart_bit_exact``.

    Returns
    -------
    dict
        ``engine``, ``seeds``, ``steps``, ``rtol``, ``checks`` (the names run), ``scenes``
        (``"name[seed]"`` -> bodies, contacts per kind and every number the checks measured),
        ``skipped`` (``"name[seed]"`` -> why the engine cannot run that scene: the compiled engine
        has kernels for the built-in pieces only) and the largest ``max_force_error``,
        ``max_torque_error``, ``max_memory_error``, ``max_geometry_error`` (relative to the scales) and ``max_energy_rise``
        over all scenes.

    Raises
    ------
    ConformanceError
        (an ``AssertionError``) at the first failing check, naming it, the scene and the numbers; or when the engine can
        run none of the scenes.

    Example
    -------
    >>> report = check_engine("numpy", seeds=(3,), steps=10, skip=("dissipation", "restart_bit_exact"))
    >>> report["checks"]
    ['forces_match_reference', 'memory_matches_reference', 'newton_third_law']
    >>> len(report["scenes"]), report["max_force_error"] < 1e-12
    (11, True)
    """
    unknown = set(skip) - set(ENGINE_CHECKS)
    if unknown:
        raise ValueError(f"check_engine: unknown checks to skip {sorted(unknown)}; known: {sorted(ENGINE_CHECKS)}")
    if isinstance(steps, bool) or not isinstance(steps, (int, np.integer)) or steps < 2:
        raise ValueError(f"check_engine: steps must be an int >= 2, got {steps!r}")
    names = [n for n in ENGINE_CHECKS if n not in skip]
    report = {"engine": engine, "seeds": [int(s) for s in seeds], "steps": int(steps), "rtol": rtol,
              "checks": names, "scenes": {}, "skipped": {}}
    for seed in report["seeds"]:
        if scenes is not None:
            chosen = list(scenes)
        elif law is None:
            chosen = engine_scenes(seed, max_overlap=max_overlap)
        else:
            chosen = [("contact-sweep", contact_sweep(law, max_overlap=max_overlap, seed=seed))]
        for scene, factory in chosen:
            label = f"{scene}[{seed}]"
            why = _cannot_run(engine, factory)
            if why:
                report["skipped"][label] = why
                continue
            case = _Case(label, factory, engine, rtol, int(steps), law_class=None if law is None else type(law))
            rec = {"bodies": int(case.sim.state.n_bodies), "sites": int(case.sim.state.n_sites)}
            for name in names:
                rec.update(ENGINE_CHECKS[name](case))
            report["scenes"][label] = rec
    if not report["scenes"]:
        raise ConformanceError(f"check_engine: the {engine!r} engine can run none of the scenes, so nothing was "
                             f"checked: {report['skipped']}")
    for key, field_ in (("max_force_error", "force_error"), ("max_torque_error", "torque_error"),
                        ("max_memory_error", "memory_error"), ("max_geometry_error", "geometry_error"),
                        ("max_energy_rise", "energy_rise")):
        vals = [r[field_] for r in report["scenes"].values() if field_ in r]
        report[key] = max(vals) if vals else math.nan
    return report
