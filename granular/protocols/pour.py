r"""Pouring: place grains at random without overlap above a box, let them fall and settle."""

from __future__ import annotations

import math
import time
from numbers import Real

import numpy as np

from ..errors import GranularError, check_array, check_positive
from ..grains.base import Grain
from ..grains.populations import as_generator
from .base import Protocol, ProtocolReport, RestCriterion, energy_scale, kinetic_energy_per_grain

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

    Pouring in layers
    -----------------
    By default every grain is placed at once (:func:`random_placement` in ``region``) and falls
    from where it was placed. In a tall box that is a long drop: a grain released at rest
    :math:`h` above the surface it lands on arrives at

    .. math:: v = \sqrt{2 g h},

    and a soft contact of stiffness :math:`Y` (force per mass per overlap) stops it within an overlap
    of about :math:`v/\sqrt{2Y}` (its kinetic energy :math:`m v^2/2` stored as :math:`m Y \delta^2`,
    two grains of mass :math:`m` sharing the impact). With the paper's :math:`Y = 10^7\,s^{-2}` and
    :math:`\sigma = 1` mm, 3 000 dimers placed in a box of 63 sigma (a region ~250 sigma tall for
    e = sigma) fall up to ~200 sigma onto the pile, arrive at ~2 m/s and compress a contact by
    ~0.45 mm, 90 % of the radius: the run diverges.

    ``layer = H`` pours the same placement in horizontal slices instead: the grains whose placed
    centres lie in :math:`[y_0 + kH, y_0 + (k+1)H)` form layer :math:`k`; layer 0 falls as placed,
    and each next layer is moved down (all its grains by the same shift, so they still do not
    overlap) until its lowest grain's bounding circle is one clearance (``gap`` times the cell
    side :math:`2R_{max}(1+g)`) above the highest point of every grain poured so far, and is
    released once the layer before it has settled by ``release`` (its own kinetic energy per
    grain, in units of :math:`\bar m |g| \bar d`, below ``release.threshold``). No grain then
    starts more than :math:`H + c` above the top of the pile (:math:`c` the clearance, plus
    the spread of bounding radii), so it meets the surface at most at
    :math:`\sqrt{2 g (H + c + \Delta)}`, :math:`\Delta` the height of the pile's highest point over
    the lowest surface point under the grain (a few grains in a box that is being filled
    level). The placement draws the same random numbers as without layers; ``layer=None`` (the
    default) is the pour above, unchanged bit for bit.

    Parameters
    ----------
    grains : Grain or sequence of Grain
        The grains to pour (one template, repeated ``n`` times, or a list).
    region : (x0, x1, y0, y1)
        Where to place them [length] (every grain in its own cell, :func:`random_placement`).
    n : int, optional
        Number of grains when ``grains`` is one template.
    rng : numpy.random.Generator or int
        Seed of the placement (required: runs are reproducible).
    rest : RestCriterion, optional
        When the pile counts as settled (default :class:`RestCriterion`).
    velocity : (2,) array_like, optional
        Initial velocity of every grain (default zero: they fall from rest).
    gap : float
        Relative clearance between placement cells (and, with ``layer``, above the pile).
    layer : float, optional
        Pour in layers of this thickness [length] (see above); None (default): all at once.
    release : RestCriterion, optional
        With ``layer``: when the layer just released counts as settled, so that the next one is
        released (default ``RestCriterion(threshold=1e-2, hold=1)``, its kinetic energy per grain
        below 0.01 m g d once, checked every :math:`2\sqrt{d/g}`; if it is not reached within
        ``release.max_time`` the next layer is released anyway and the report counts it in
        ``layers_released_unsettled``).

    Example
    -------
    >>> from granular import Disk, Simulation, LinearSpringDashpot, FlatWall
    >>> def box():
    ...     return Simulation(law=LinearSpringDashpot(stiffness=1e4, damping=30.0), gravity=(0, -9.81),
    ...                       walls=[FlatWall((0, 0), (6, 0)), FlatWall((0, 0), (0, 9), name="l"),
    ...                              FlatWall((6, 0), (6, 9), name="r")])
    >>> sim = box()
    >>> rep = Pour(Disk(1.0), n=10, region=(0.1, 5.9, 0.5, 8.9), rng=1,
    ...            rest=RestCriterion(threshold=1e-3)).execute(sim)
    >>> rep.completed, sim.state.n_bodies
    (True, 10)

    The same ten disks in layers 2 long (the region's rows of cells 2.1 long: one row a layer):

    >>> sim = box()
    >>> rep = Pour(Disk(1.0), n=10, region=(0.1, 5.9, 0.5, 8.9), rng=1, layer=2.0,
    ...            rest=RestCriterion(threshold=1e-3)).execute(sim)
    >>> rep.completed, sim.state.n_bodies, rep.data["layers"]
    (True, 10, 4)
    """

    name = "pour"

    def __init__(self, grains, region, *, n: int | None = None, rng=None, rest: RestCriterion | None = None,
                 velocity=None, gap: float = 0.05, layer: float | None = None, release: RestCriterion | None = None):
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
        if layer is not None:
            if isinstance(layer, bool) or not isinstance(layer, Real):
                raise GranularError(f"Pour: layer must be a thickness [length] > 0 or None (all grains at once), "
                                    f"got {layer!r}; pass e.g. layer=30 * diameter")
            layer = check_positive("Pour", "layer", float(layer),
                                   fix="pass the thickness of a layer [length], e.g. 30 grain diameters, or "
                                       "layer=None to pour every grain at once")
        self.layer = layer
        if release is not None and not isinstance(release, RestCriterion):
            raise GranularError(f"Pour: release must be a RestCriterion, got {release!r}; pass e.g. "
                                "release=RestCriterion(threshold=1e-2, hold=1)")
        if release is not None and layer is None:
            raise GranularError("Pour: release says when the next layer is released, so it needs layer=; "
                                "pass layer=<thickness> or drop release")
        self.release = release or RestCriterion(threshold=1e-2, hold=1)

    # ---------------------------------------------------------------------------------------- layers
    def layers(self, positions) -> list[np.ndarray]:
        r"""The layers of a placement: indices into ``positions`` ``(n, 2)``, lowest layer first.

        Layer :math:`k` holds the grains whose centre height lies in
        :math:`[y_0 + kH, y_0 + (k+1)H)` (:math:`y_0` the region's bottom, :math:`H` = ``layer``);
        empty slices are skipped, and inside a layer the grains keep their order.

        Example
        -------
        >>> from granular import Disk
        >>> p = Pour(Disk(1.0), n=3, region=(0, 4, 0, 10), rng=0, layer=2.0)
        >>> [k.tolist() for k in p.layers(np.array([[1.0, 5.0], [2.0, 1.0], [3.0, 1.5]]))]
        [[1, 2], [0]]
        """
        y = np.asarray(positions, float)[:, 1]
        if self.layer is None:
            return [np.arange(y.size)]
        k = np.floor((y - self.region[2]) / self.layer).astype(np.int64)
        return [np.flatnonzero(k == j) for j in np.unique(k)]

    def execute(self, sim, progress=None) -> ProtocolReport:
        """Place the grains (unless resuming after the placement), then run until at rest.

        The progress (:meth:`state_dict`) records the bodies poured and the
        generator's state after the placement, so a resumed pour neither places
        the grains twice nor changes what a later user of the same generator draws.
        With ``layer`` it also records the generator's state before the placement
        (a resumed pour recomputes the same placement from it), the layers released
        and the progress of the wait for the last one to settle.
        """
        w0 = time.perf_counter()
        ps = self.resume_state()
        data = {}
        if self.layer is not None:
            data = self._pour_layers(sim, ps, progress)
        elif "bodies" not in ps:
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
                              {"bodies": list(ps["bodies"]), "kinetic_history": hist, "kinetic_per_grain": kappa,
                               **data})

    def _pour_layers(self, sim, ps: dict, progress) -> dict:
        """Release the layers one by one, each on the settled one before; return what the report adds."""
        if "rng0" not in ps:
            ps.update(t0=sim.t, s0=sim.state.step, rng0=self.rng.bit_generator.state)
        self.rng.bit_generator.state = ps["rng0"]          # (resumed: the same placement again)
        pos, ang = random_placement(self.grains, self.region, self.rng, self.gap)
        if "rng" not in ps:
            ps.update(rng=self.rng.bit_generator.state, released=0, releases=[], wait=None, rest={})
        self.rng.bit_generator.state = ps["rng"]
        layers = self.layers(pos)
        rb = np.array([g.bounding_radius for g in self.grains])
        clearance = self.gap * 2.0 * float(rb.max()) * (1.0 + self.gap)
        poured_rb = np.concatenate([rb[k] for k in layers[:ps["released"]]]) if ps["released"] else np.zeros(0)
        while True:
            if ps["wait"] is not None:                     # the last layer released is settling
                b0, b1 = ps["releases"][-1]["bodies"]
                settled, _ = self.run_until_rest(sim, self.release, progress, state=ps["wait"],
                                                 measure=lambda s: _kappa_of(s, b0, b1))
                ps["releases"][-1].update(settled=bool(settled), t_settled=sim.t - ps["t0"])
                ps["wait"] = None
            if ps["released"] == len(layers):
                break
            idx = layers[ps["released"]]
            p = pos[idx].copy()
            shift = 0.0
            if ps["released"]:                             # onto the pile: clearance above its highest point
                b0, b1 = ps["bodies"]
                top = float(np.max(sim.state.q[1, b0:b1] + poured_rb))
                shift = top + clearance - float(np.min(p[:, 1] - rb[idx]))
                p[:, 1] += shift
            vel = None if self.velocity is None else np.broadcast_to(self.velocity, p.shape)
            bodies = sim.add_grains([self.grains[i] for i in idx], p, angles=ang[idx], velocities=vel)
            first = int(ps["bodies"][0]) if ps["released"] else int(bodies[0])
            ps["bodies"] = [first, int(bodies[-1]) + 1]
            poured_rb = np.concatenate([poured_rb, rb[idx]])
            ps["releases"].append({"t": sim.t - ps["t0"], "n": int(idx.size), "shift": shift,
                                   "bodies": [int(bodies[0]), int(bodies[-1]) + 1]})
            ps["released"] += 1
            if ps["released"] < len(layers):
                ps["wait"] = {}
        rel = ps["releases"]
        return {"layer": self.layer, "layers": len(layers),
                "layers_released_unsettled": sum(1 for r in rel[:-1] if not r.get("settled", True)),
                "releases": [{k: r[k] for k in ("t", "n", "shift") if k in r} | (
                    {"t_settled": r["t_settled"]} if "t_settled" in r else {}) for r in rel]}


def _kappa_of(sim, b0: int, b1: int) -> float:
    r"""Kinetic energy per grain of bodies ``b0:b1`` in units of :func:`energy_scale` (translation + rotation)."""
    st = sim.state
    v = st.v[:, b0:b1]
    e = 0.5 * (st.mass[b0:b1] * (v[0] ** 2 + v[1] ** 2) + st.inertia[b0:b1] * v[2] ** 2)
    return float(e.sum()) / max(b1 - b0, 1) / energy_scale(sim)
