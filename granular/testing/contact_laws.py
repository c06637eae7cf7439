r"""Public conformance checks for contact laws: run :func:`check_contact_law` on your own law.

Like scikit-learn's ``check_estimator``: every shipped law passes these checks in the test suite,
and a user's new law should too. A failed check raises :class:`~granular.errors.ConformanceError`
(an ``AssertionError``) naming the check, the law, the numbers and the failing contact: its kind,
overlap, motion, sliding or sticking and how many steps of memory it carried, e.g.
``... at a flat-wall contact #52: overlap 0.31 of the smaller radius (62 % of max_overlap=0.5),
approaching, sliding (|f_t| at the Coulomb limit), step 12 of 40 (memory carried 11 steps)``.
Malformed input to a check (an unknown check name, a bad ``max_overlap``) raises
:class:`~granular.errors.GranularError`.

What the checks sample
----------------------
:func:`contact_samples` builds the contacts a scene can give a law, vectorised, in one batch:

* three **kinds**: grain-grain (with centres of mass off the site centres, as for clusters), a
  **flat wall** (``radius_j = mass_j = inf``, ``body_j = -1``) and a **sphere wall** (a rough
  wall's sphere: finite ``radius_j``, ``mass_j = inf``), the wall moving and spinning;
* the **whole overlap range** a scene may reach, from :math:`10^{-4}` of ``max_overlap`` up to it
  (``max_overlap`` is a fraction of the smaller radius, the limit beyond which a
  :class:`~granular.Simulation` declares a run diverged: default 0.5, the simulation's default), in
  four decades, every regime in every decade;
* contacts **approaching**, **receding** and **at rest** in the normal direction, and in the
  tangential one **sticking** (a slip of :math:`10^{-5}`-:math:`10^{-3}` of the overlap per step),
  **sliding** (2 %-50 % of the overlap per step: a spring saturates within a few steps) or not
  slipping, with spins (so rolling laws see a rolling velocity);
* **memory carried over many steps**: every contact is evaluated for ``STEPS`` = 40 successive
  steps, its overlap moving at its normal velocity, each step given the memory the law returned
  the step before.

Velocities are set relative to the overlap and the step (a slip per step, an overlap change per
step), so the same samples suit a law of any stiffness.

The checks
----------
``zero_without_overlap``
    Separated pairs (grain-grain and both walls) feel no force and keep no memory.
``inputs_not_mutated``
    The law does not write into the contact arrays it was given.
``newton_third_law``
    Evaluating a grain-grain pair from *j*'s side gives the opposite force (and torque), at every
    step of every sequence.
``rotation_equivariance``, ``mirror_equivariance``
    Rotating (mirroring) the whole configuration rotates (mirrors) the forces, on every kind of
    contact and every step (so the memory is checked too). A law sees no absolute position (a
    :class:`~granular.contacts.Contacts` batch holds only relative geometry), so translation
    invariance holds by construction; :func:`~granular.testing.check_engine` checks the engines.
``batch_equals_rows``
    A batch gives the same numbers as the same contacts shuffled, and as single rows.
``elastic_matches_energy``
    At zero velocity :math:`f_n = \partial E_n/\partial\delta` (central differences) on every
    contact, each to its own size (not only the largest).
``repulsive_when_deep``
    Over the deep half of the range (:math:`\delta \ge` ``max_overlap``/2 of the smaller radius)
    the elastic normal force pushes the bodies apart and does not fall as they press deeper: a
    contact that pulls, or softens, there lets grains sink through each other. A cohesive pull
    near :math:`\delta = 0` is allowed.
``no_energy_injection``
    The power :math:`-(f_n - f_n^{el})v_n + f_t v_t + \dot E_t + \tau\,\omega_{rel}` is never
    positive, on every contact and step: the dashpot and the friction only dissipate (a friction
    force pushing along the slip fails it), with the tangential spring's energy
    :math:`E_t` (:meth:`~granular.contact_laws.ContactLaw.tangential_energy`) allowed to rise by
    the work put into it.
``collision_work``
    Each contact is taken through a complete collision, its overlap rising from 0 to its peak
    and back as :math:`\delta_{peak}\sin(\pi t/T)` over 64 steps, slipping and spinning as
    sampled, with memory carried: the work the contact force does on the bodies,
    :math:`W = \sum \Delta t\,(-f_n v_n + f_t v_t + \tau\,\omega_{rel})`, must not be positive.
    The elastic work of a conservative force cancels exactly between the way in and the way
    out, so this check relies on none of the law's own energy functions.
``binary_collision``
    A head-on collision of two disks in a :class:`~granular.Simulation` conserves
    momentum and has restitution in [0, 1 + 1e-4]. Above it, the message tells integration error at
    a force jump (the excess shrinks with ``dt``; skip with a reason, ``skip=("binary_collision",)``)
    from a law that injects energy (see :func:`check_binary_collision`).
``scalar_kernel_compiles``
    For a law with a kernel (a :class:`~granular.contact_laws.ScalarLaw`, a built-in law; other laws
    pass it trivially, and so does any law where Numba is not installed): its kernel compiles as the
    compiled engine compiles it (:func:`~granular.engine.loop_builder.compile_kernel`; if not, the message names the kernel, its
    file and line and gives Numba's whole message), and called one contact at a time on every
    sample and step, carrying its own memory, gives the vectorised NumPy evaluation's ``f_n``,
    ``f_n^diss``, ``f_t`` and memory (see :func:`check_scalar_kernel`).

Example
-------
>>> from granular.contact_laws import LinearSpringDashpot
>>> from granular.testing import check_contact_law
>>> law = LinearSpringDashpot(stiffness=1e4, damping=10.0, tangential_damping=0.0)
>>> check_contact_law(law)   # silent when all pass
"""

from __future__ import annotations

import functools
import math

import numpy as np

from ..contact_laws.base import ContactLaw
from ..contacts import Contacts
from ..errors import ConformanceError, GranularError, check_positive

__all__ = ["check_contact_law", "check_scalar_kernel", "random_contact_scene", "contact_samples",
           "CONTACT_LAW_CHECKS", "MAX_OVERLAP", "KINDS", "STEPS"]

#: the default ``max_overlap`` of the checks: the largest overlap (a fraction of the smaller radius) a
#: scene may reach, equal to ``Simulation(max_overlap=...)``'s default, beyond which a run is diverged
MAX_OVERLAP = 0.5

#: the kinds of contact the checks sample
KINDS = ("grain-grain", "flat-wall", "sphere-wall")

#: successive steps every sample is evaluated for, memory carried
STEPS = 40

#: steps of the complete collision of ``collision_work`` (an even number: half in, half out)
COLLISION_STEPS = 64


def random_contact_scene(n: int = 32, *, seed: int = 0, touching: bool = True, velocity_scale: float = 0.3,
                         overlap_fraction: float = 0.05) -> dict:
    """Random pairs of sites as a dict of raw arrays (positions, radii, velocities, masses, centres of mass).

    The centres of mass are offset from the site centres, as for sites of clusters.
    ``touching=False`` gives separated pairs.
    """
    rng = np.random.default_rng(seed)
    ri = rng.uniform(0.3, 0.7, n)
    rj = rng.uniform(0.3, 0.7, n)
    xi, yi = rng.normal(0, 1, n), rng.normal(0, 1, n)
    phi = rng.uniform(0, 2 * np.pi, n)
    if touching:
        d = (ri + rj) * (1.0 - rng.uniform(0.1, 1.0, n) * overlap_fraction)
    else:
        d = (ri + rj) * rng.uniform(1.01, 1.5, n)
    xj, yj = xi + d * np.cos(phi), yi + d * np.sin(phi)
    off = lambda: rng.normal(0, 0.2, (2, n))
    return dict(
        xi=xi, yi=yi, ri=ri, xj=xj, yj=yj, rj=rj,
        vi=rng.normal(0, velocity_scale, (2, n)), vj=rng.normal(0, velocity_scale, (2, n)),
        omega_i=rng.normal(0, velocity_scale, n), omega_j=rng.normal(0, velocity_scale, n),
        mass_i=rng.uniform(0.5, 2.0, n), mass_j=rng.uniform(0.5, 2.0, n),
        com_i=np.vstack([xi, yi]) + off(), com_j=np.vstack([xj, yj]) + off(),
    )


# ============================================================================================ the samples
_NORMAL = ("approaching", "receding", "at rest (v_n = 0)")
_SLIP = ("stick", "slide", "none", "stick")
#: decades of overlap / max_overlap the samples span, each holding every (normal, slip) regime
_DECADES = ((1e-4, 1e-3), (1e-3, 1e-2), (1e-2, 0.3), (0.3, 0.8))


def _loguniform(rng, lo, hi, n):
    return np.exp(rng.uniform(math.log(lo), math.log(hi), n))


def _check_max_overlap(owner: str, max_overlap) -> float:
    v = check_positive(owner, "max_overlap", max_overlap,
                       "pass the largest overlap a scene may reach as a fraction of the smaller radius, e.g. 0.5 "
                       "(the Simulation's max_overlap)")
    if v > 1.0:
        raise GranularError(f"{owner}: max_overlap must be <= 1 (a fraction of the smaller radius: at 1 a site's "
                            f"centre reaches its partner's surface), got {v!r}; pass e.g. max_overlap=0.5")
    return v


@functools.lru_cache(maxsize=16)
def _raw_samples(dt: float, max_overlap: float, seed: int = 0, per_kind: int = 48) -> dict:
    """The per-contact description of the samples (see :func:`contact_samples`); cached, read-only arrays."""
    rng = np.random.default_rng(seed)
    n = per_kind * len(KINDS)
    kind = np.repeat(np.arange(len(KINDS)), per_kind)
    m = np.tile(np.arange(per_kind), len(KINDS))
    normal = m % 3
    slip = (m // 3) % 4
    decade = (m // 12) % len(_DECADES)
    ri = rng.uniform(0.3, 0.7, n)
    rj = np.where(kind == 0, rng.uniform(0.3, 0.7, n), np.where(kind == 1, np.inf, rng.uniform(0.1, 0.7, n)))
    rmin = np.minimum(ri, rj)
    lo = np.array([d[0] for d in _DECADES])[decade]
    hi = np.array([d[1] for d in _DECADES])[decade]
    frac = np.exp(rng.uniform(np.log(lo), np.log(hi)))            # overlap / (max_overlap r_min)
    dmax = max_overlap * rmin
    overlap = frac * dmax
    u = _loguniform(rng, 1e-3, 1.0, n)
    rate = np.where(normal == 0, u * 0.9 * np.minimum(overlap, dmax - overlap) / (STEPS * dt),
                    np.where(normal == 1, -u * 0.5 * overlap / (STEPS * dt), 0.0))
    sign = rng.choice([-1.0, 1.0], n)
    per_step = np.where(slip == 1, _loguniform(rng, 0.02, 0.5, n), _loguniform(rng, 1e-5, 1e-3, n))
    vt = np.where(slip == 2, 0.0, sign * per_step * overlap / dt)
    speed = np.abs(rate) + np.abs(vt) + overlap / (STEPS * dt)
    phi = rng.uniform(0.0, 2.0 * np.pi, n)
    wall = kind > 0
    grain_off = (rng.random(n) < 0.5)[None, :] * rng.normal(0.0, 0.2, (2, n)) * ri   # half of them: clusters
    raw = dict(
        kind=kind, normal=normal, slip=slip,
        xi=rng.normal(0.0, 1.0, n), yi=rng.normal(0.0, 1.0, n), ri=ri, rj=rj,
        nx=np.cos(phi), ny=np.sin(phi), overlap=overlap, rate=rate, vt=vt,
        mass_i=rng.uniform(0.5, 2.0, n), mass_j=np.where(wall, np.inf, rng.uniform(0.5, 2.0, n)),
        off_i=grain_off, off_j=np.where(wall, 0.0, rng.normal(0.0, 0.2, (2, n)) * np.where(wall, 0.0, rj)),
        omega_i=rng.normal(0.0, 0.5, n) * speed / ri,
        omega_j=rng.normal(0.0, 0.5, n) * speed / np.where(wall, 5.0 * ri, rj),
        vj=rng.normal(0.0, 1.0, (2, n)) * speed,
    )
    for v in raw.values():
        v.setflags(write=False)
    return raw


def _assemble(raw: dict, overlap, history, vn=None, vt=None) -> Contacts:
    """The :class:`~granular.contacts.Contacts` of the samples ``raw`` at ``overlap``, with relative
    velocities ``vn`` (default ``raw["rate"]``) and ``vt`` (default ``raw["vt"]``) at the contact point."""
    ri, rj, nx, ny = raw["ri"], raw["rj"], raw["nx"], raw["ny"]
    n = ri.shape[0]
    wall = np.isinf(raw["mass_j"])
    flat = np.isinf(rj)
    overlap = np.asarray(overlap, np.float64)
    d = ri + np.where(flat, 0.0, rj) - overlap
    xi, yi = raw["xi"], raw["yi"]
    xj, yj = xi + nx * d, yi + ny * d
    px, py = xi + nx * (ri - 0.5 * overlap), yi + ny * (ri - 0.5 * overlap)
    cix, ciy = xi + raw["off_i"][0], yi + raw["off_i"][1]
    cjx = np.where(wall, px, xj + raw["off_j"][0])
    cjy = np.where(wall, py, yj + raw["off_j"][1])
    vn = raw["rate"] if vn is None else vn
    vt = raw["vt"] if vt is None else vt
    # the body velocity of i that gives the wanted relative velocity at the contact point
    wi, wj = raw["omega_i"], raw["omega_j"]
    aix, aiy, ajx, ajy = px - cix, py - ciy, px - cjx, py - cjy
    tx, ty = -ny, nx
    vix = vn * nx + vt * tx + raw["vj"][0] - wj * ajy + wi * aiy
    viy = vn * ny + vt * ty + raw["vj"][1] + wj * ajx - wi * aix
    idx = np.arange(n, dtype=np.int64)
    z = np.zeros(n, np.int64)
    return Contacts.assemble(
        i=idx, j=idx, body_i=idx, body_j=np.where(wall, -1, n + idx), nx=nx.copy(), ny=ny.copy(), distance=d,
        overlap=overlap.copy(), radius_i=ri.copy(), radius_j=rj.copy(), mass_i=raw["mass_i"].copy(),
        mass_j=raw["mass_j"].copy(), px=px, py=py, ci=(cix, ciy), cj=(cjx, cjy), vi=(vix, viy),
        vj=(raw["vj"][0].copy(), raw["vj"][1].copy()), omega_i=wi.copy(), omega_j=wj.copy(), material_i=z,
        material_j=z.copy(), history=np.array(history, dtype=np.float64))


def _overlaps(raw: dict, dt: float, steps: int = STEPS) -> np.ndarray:
    """Overlap of every sample at each step, ``(steps, n)``: moving at its normal velocity."""
    return raw["overlap"][None, :] + raw["rate"][None, :] * dt * np.arange(steps)[:, None]


def _transform(raw: dict, R: np.ndarray, pseudo_sign: float) -> dict:
    """The samples turned (or mirrored) by ``R``; spins are pseudo-scalars (``pseudo_sign`` = det R)."""
    out = dict(raw)
    p = R @ np.vstack([raw["xi"], raw["yi"]])
    out["xi"], out["yi"] = p[0], p[1]
    nrm = R @ np.vstack([raw["nx"], raw["ny"]])
    out["nx"], out["ny"] = nrm[0], nrm[1]
    for k in ("off_i", "off_j", "vj"):
        out[k] = R @ raw[k]
    out["omega_i"] = pseudo_sign * raw["omega_i"]
    out["omega_j"] = pseudo_sign * raw["omega_j"]
    out["vt"] = pseudo_sign * raw["vt"]            # the tangent (-n_y, n_x) turns with R times det R
    return out


def _swap(raw: dict) -> dict:
    """The grain-grain samples seen from *j*'s side (walls are left out: a wall has no side to be seen from)."""
    keep = raw["kind"] == 0
    r = {k: (v[..., keep] if isinstance(v, np.ndarray) else v) for k, v in raw.items()}
    d = r["ri"] + r["rj"] - r["overlap"]
    out = dict(r)
    out["xi"], out["yi"] = r["xi"] + r["nx"] * d, r["yi"] + r["ny"] * d
    out["ri"], out["rj"] = r["rj"], r["ri"]
    out["nx"], out["ny"] = -r["nx"], -r["ny"]
    out["off_i"], out["off_j"] = r["off_j"], r["off_i"]
    out["mass_i"], out["mass_j"] = r["mass_j"], r["mass_i"]
    out["omega_i"], out["omega_j"] = r["omega_j"], r["omega_i"]
    # the same relative motion seen from j: v_ji = -v_ij and the normal and tangent both reverse, so v_n and
    # v_t keep their values (``rate``, ``vt``); the partner now moves as body i did (the contact point is the same)
    out["vj"] = _velocity_i(r)
    return out


def _velocity_i(raw: dict) -> np.ndarray:
    """Centre-of-mass velocity of *i* of the samples at their initial overlap, ``(2, n)``."""
    c = _assemble(raw, raw["overlap"], np.zeros((0, raw["ri"].shape[0])))
    # v_i = v_ij + v_j + w_j x a_j - w_i x a_i, as _assemble built it
    return np.vstack([c.vn * c.nx - c.vt * c.ny + raw["vj"][0] - c.omega_j * c.ayj + c.omega_i * c.ayi,
                      c.vn * c.ny + c.vt * c.nx + raw["vj"][1] + c.omega_j * c.axj - c.omega_i * c.axi])


def contact_samples(*, dt: float = 1e-4, max_overlap: float = MAX_OVERLAP, seed: int = 0, step: int = 0,
                    history=None) -> tuple[Contacts, dict]:
    r"""The contacts the checks give a law: every kind, the whole overlap range, every motion.

    144 contacts, 48 of each kind in :data:`KINDS` (grain-grain, flat wall, sphere wall); in each kind
    every combination of normal motion (approaching, receding, at rest) and slip (sticking,
    sliding, none) in each of four decades of overlap up to ``max_overlap`` of the smaller radius
    (see the module docstring). ``step`` gives the contacts at that step of the sequences the
    checks run (the overlap moved on by ``step`` steps of its normal velocity).

    Parameters
    ----------
    dt : float
        Time step [time]: velocities are set so that a slip per step is a given part of the overlap.
    max_overlap : float
        Deepest overlap sampled, as a fraction of the smaller radius (0 < max_overlap <= 1).
    seed : int
        Random seed of the radii, masses, directions, spins and speeds.
    step : int
        Which step of the sequences (0 to ``STEPS - 1``).
    history : (k, 144) array_like, optional
        The memory to give the contacts (default: none, ``(0, 144)``).

    Returns
    -------
    contacts : Contacts
    labels : dict
        ``kind``, ``normal``, ``slip`` (per contact: names) and ``overlap_fraction`` (overlap / smaller radius).

    Example
    -------
    >>> c, labels = contact_samples()
    >>> len(c), sorted(set(labels["kind"].tolist()))
    (144, ['flat-wall', 'grain-grain', 'sphere-wall'])
    >>> bool(labels["overlap_fraction"].max() <= 0.5), bool(labels["overlap_fraction"].min() < 1e-4)
    (True, True)
    >>> bool((c.mass_j[labels["kind"] == "flat-wall"] == float("inf")).all())
    True
    """
    dt = check_positive("contact_samples", "dt", dt)
    max_overlap = _check_max_overlap("contact_samples", max_overlap)
    raw = _raw_samples(dt, max_overlap, int(seed))
    n = raw["ri"].shape[0]
    ov = _overlaps(raw, dt, step + 1)[step]
    c = _assemble(raw, ov, np.zeros((0, n)) if history is None else history)
    labels = {"kind": np.array(KINDS)[raw["kind"]], "normal": np.array(_NORMAL)[raw["normal"]],
              "slip": np.array(["sticking", "sliding", "none", "sticking"])[raw["slip"]],
              "overlap_fraction": ov / np.minimum(raw["ri"], raw["rj"])}
    return c, labels


# ============================================================================================ helpers
class _Ctx:
    """One law under check: its step, tolerances, samples, and the base sequence (computed once)."""

    def __init__(self, law, dt, rtol, max_overlap):
        self.law, self.dt, self.rtol, self.max_overlap = law, float(dt), float(rtol), float(max_overlap)
        self.raw = _raw_samples(self.dt, self.max_overlap)
        self.name = type(law).__name__
        self._base = None

    def sequence(self, raw=None, steps: int = STEPS):
        """``[(contacts, forces)]`` for ``steps`` steps, each step given the memory of the step before."""
        if raw is None:
            if self._base is None:
                self._base = _sequence(self.law, self.raw, self.dt, steps)
            return self._base
        return _sequence(self.law, raw, self.dt, steps)

    def fail(self, check: str, what: str, index=None, step=None, contacts=None, raw=None):
        where = "" if index is None else " at " + _describe(self, int(index), step, contacts, raw)
        raise ConformanceError(f"{self.name}: {check}: {what}{where}")


def _sequence(law, raw, dt, steps=STEPS):
    n = raw["ri"].shape[0]
    hist = law.init_history(n)
    out = []
    for ov in _overlaps(raw, dt, steps):
        c = _assemble(raw, ov, hist)
        f = law.evaluate(c, dt)
        out.append((c, f))
        hist = np.asarray(f.history, dtype=np.float64).reshape(law.history_size, n)
    return out


def _regime(law, c: Contacts, k: int, dt: float) -> str:
    """``"sticking"`` or ``"sliding"`` for contact ``k`` of ``c``: whether its tangential force still
    follows the slip (a small change of ``v_t`` and of the memory changes it) or sits at the Coulomb limit."""
    if not law.has_tangential:
        return "frictionless law"
    if c.vt[k] == 0.0:
        return "not slipping (v_t = 0)"
    one = c.subset(np.array([k]))
    f0 = law.evaluate(one, dt).tangential[0]
    changed = False
    for field in ("vt", "history"):                   # nudge the slip, then the memory: does f_t follow?
        nudged = one.copy()
        setattr(nudged, field, getattr(one, field) * (1.0 + 1e-6))
        f1 = law.evaluate(nudged, dt).tangential[0]
        changed = changed or abs(f1 - f0) > 1e-13 * max(abs(f0), 1e-300)
    if not changed:
        return "sliding (|f_t| at the Coulomb limit)"
    return "sticking (|f_t| below the Coulomb limit)"


def _describe(ctx: _Ctx, k: int, step, contacts, raw=None) -> str:
    """Name contact ``k`` of the samples: kind, overlap, normal motion, sticking/sliding, step."""
    raw = ctx.raw if raw is None else raw
    rmin = min(float(raw["ri"][k]), float(raw["rj"][k]))
    ov = float(contacts.overlap[k]) if contacts is not None else float(raw["overlap"][k])
    frac = ov / rmin
    normal = _NORMAL[int(raw["normal"][k])]
    text = (f"a {KINDS[int(raw['kind'][k])]} contact #{k}: overlap {frac:.3g} of the smaller radius "
            f"({frac / ctx.max_overlap:.1%} of max_overlap={ctx.max_overlap:g}), {normal}")
    if contacts is not None:
        text += ", " + _regime(ctx.law, contacts, k, ctx.dt)
    if step is not None:
        text += f", step {step + 1} of {STEPS} (memory carried over {step} steps)"
    return text


def _vectors(c: Contacts, f):
    fx = -f.normal * c.nx - f.tangential * c.ny
    fy = -f.normal * c.ny + f.tangential * c.nx
    tau = np.zeros(len(c)) if f.torque is None else np.asarray(f.torque)
    return fx, fy, tau


def _worst(got, want, scale, rtol):
    """Index of the largest excess of ``|got - want|`` over ``rtol * scale`` (per contact), or None."""
    excess = np.abs(np.asarray(got, float) - np.asarray(want, float)) - rtol * scale
    if excess.size == 0 or not np.any(excess > 0) and np.all(np.isfinite(excess)):
        return None
    excess = np.where(np.isfinite(excess), excess, np.inf)
    return int(np.argmax(excess))


def _per_contact_scale(*arrays, floor: float = 1e-9):
    """Per-contact scale: the largest magnitude among ``arrays`` at each contact, at least ``floor`` of
    the largest over all contacts (so each contact is held to its own size, not the biggest one's)."""
    mag = np.max(np.abs(np.vstack([np.asarray(a, float) for a in arrays])), axis=0)
    top = float(np.max(mag)) if mag.size else 0.0
    return np.maximum(mag, max(floor * top, 1e-300))


def _compare_sequences(ctx, check, base, other, mapping, *, index_map=None, raw=None):
    """Compare forces, torques and memory of two sequences after ``mapping`` (what the other's must be)."""
    for step, ((c, f), (c2, f2)) in enumerate(zip(base, other)):
        if index_map is not None:
            c, f = c.subset(index_map), _subset_forces(f, index_map)
        fx, fy, tau = _vectors(c, f)
        gx, gy, gtau = _vectors(c2, f2)
        wx, wy, wtau = mapping(fx, fy, tau)
        s = _per_contact_scale(fx, fy)
        for got, want, scale, what in ((gx, wx, s, "x force"), (gy, wy, s, "y force"),
                                       (gtau, wtau, _per_contact_scale(tau, s * c.radius_i), "torque")):
            k = _worst(got, want, scale, ctx.rtol)
            if k is not None:
                i = k if index_map is None else int(index_map[k])
                ctx.fail(check, f"the {what} is {got[k]:.6g}, expected {want[k]:.6g} (rtol {ctx.rtol:g})", i, step,
                         base[step][0], raw)


def _subset_forces(f, idx):
    from ..contact_laws.base import ContactForces
    return ContactForces(f.normal[idx], f.tangential[idx], None if f.torque is None else f.torque[idx],
                         np.asarray(f.history)[:, idx])


# ============================================================================================ the checks
def check_zero_without_overlap(law, dt, rtol, max_overlap=MAX_OVERLAP):
    """Separated pairs of every kind (gaps up to half a radius) get no force, no torque and no memory."""
    ctx = _Ctx(law, dt, rtol, max_overlap)
    raw = ctx.raw
    n = raw["ri"].shape[0]
    gap = -np.linspace(1e-6, 0.5, n) * np.minimum(raw["ri"], raw["rj"])
    c = _assemble(raw, gap, np.ones((law.history_size, n)))
    f = law.evaluate(c, dt)
    tau = np.zeros(n) if f.torque is None else np.asarray(f.torque)
    bad = (np.asarray(f.normal) != 0) | (np.asarray(f.tangential) != 0) | (tau != 0)
    if bad.any():
        k = int(np.flatnonzero(bad)[0])
        raise ConformanceError(f"{ctx.name}: zero_without_overlap: a separated {KINDS[raw['kind'][k]]} pair (gap "
                               f"{-gap[k]:.3g}) got f_n = {f.normal[k]:.3e}, f_t = {f.tangential[k]:.3e}, "
                               f"torque {tau[k]:.3e}")
    h = np.asarray(f.history).reshape(law.history_size, n)
    if np.any(h != 0):
        k = int(np.flatnonzero(np.any(h != 0, axis=0))[0])
        raise ConformanceError(f"{ctx.name}: zero_without_overlap: memory kept after separation at a "
                               f"{KINDS[raw['kind'][k]]} pair (gap {-gap[k]:.3g}): {h[:, k].tolist()}")


def check_inputs_not_mutated(law, dt, rtol, max_overlap=MAX_OVERLAP):
    """The law does not write into the contact arrays it is given (they belong to the engine)."""
    ctx = _Ctx(law, dt, rtol, max_overlap)
    c0, _ = ctx.sequence()[STEPS // 2]
    c = c0.copy()
    before = c.copy()
    law.evaluate(c, dt)
    for name in vars(before):
        if not np.array_equal(getattr(before, name), getattr(c, name)):
            raise ConformanceError(f"{ctx.name}: inputs_not_mutated: the law wrote into contacts.{name}")


def check_newton_third_law(law, dt, rtol, max_overlap=MAX_OVERLAP):
    """Every grain-grain sample seen from *j*'s side gets the opposite force and torque, at every step."""
    ctx = _Ctx(law, dt, rtol, max_overlap)
    swapped = _swap(ctx.raw)
    gg = np.flatnonzero(ctx.raw["kind"] == 0)
    _compare_sequences(ctx, "newton_third_law (the force on j is minus the force on i)", ctx.sequence(),
                       ctx.sequence(swapped), lambda fx, fy, tau: (-fx, -fy, -tau), index_map=gg)


def check_rotation_equivariance(law, dt, rtol, max_overlap=MAX_OVERLAP):
    """Turning every sample by 0.7 rad turns its force by 0.7 rad and keeps its torque, at every step."""
    ctx = _Ctx(law, dt, rtol, max_overlap)
    a = 0.7
    R = np.array([[math.cos(a), -math.sin(a)], [math.sin(a), math.cos(a)]])

    def turned(fx, fy, tau):
        v = R @ np.vstack([fx, fy])
        return v[0], v[1], tau
    _compare_sequences(ctx, "rotation_equivariance", ctx.sequence(), ctx.sequence(_transform(ctx.raw, R, 1.0)), turned)


def check_mirror_equivariance(law, dt, rtol, max_overlap=MAX_OVERLAP):
    """Mirroring every sample (x -> -x) mirrors its force and flips its torque (a pseudo-scalar)."""
    ctx = _Ctx(law, dt, rtol, max_overlap)
    M = np.array([[-1.0, 0.0], [0.0, 1.0]])
    _compare_sequences(ctx, "mirror_equivariance (the torque is a pseudo-scalar)", ctx.sequence(),
                       ctx.sequence(_transform(ctx.raw, M, -1.0)), lambda fx, fy, tau: (-fx, fy, -tau))


def check_batch_equals_rows(law, dt, rtol, max_overlap=MAX_OVERLAP):
    """A batch gives the same numbers as the same contacts shuffled, and as single rows (at several steps)."""
    ctx = _Ctx(law, dt, rtol, max_overlap)
    seq = ctx.sequence()
    n = ctx.raw["ri"].shape[0]
    perm = np.random.default_rng(5).permutation(n)
    rows = np.concatenate([np.flatnonzero(ctx.raw["kind"] == k)[::8] for k in range(len(KINDS))])
    for step in (0, 1, STEPS - 1):
        c, f = seq[step]
        fp = law.evaluate(c.subset(perm), dt)
        single = [law.evaluate(c.subset(np.array([k])), dt) for k in rows]
        pairs = [("shuffled", perm, fp, slice(None))] + [(f"row {k} alone", np.array([k]), g, slice(None))
                                                         for k, g in zip(rows, single)]
        for how, idx, g, _ in pairs:
            want = _subset_forces(f, idx)
            for q, a, b in (("normal", g.normal, want.normal), ("tangential", g.tangential, want.tangential),
                            *((f"memory {r}", np.asarray(g.history)[r], np.asarray(want.history)[r])
                              for r in range(law.history_size))):
                s = _per_contact_scale(b, a)
                k = _worst(a, b, s, ctx.rtol)
                if k is not None:
                    ctx.fail("batch_equals_rows", f"evaluated {how}, the {q} is {a[k]:.6g} instead of "
                             f"{b[k]:.6g} (the law's result for one contact depends on the others in the batch)",
                             idx[k], step, c)


def _at_rest(c: Contacts) -> Contacts:
    rest = c.copy()
    rest.vn = np.zeros(len(c))
    rest.vt = np.zeros(len(c))
    rest.omega_i = np.zeros(len(c))
    rest.omega_j = np.zeros(len(c))
    return rest


def check_elastic_matches_energy(law, dt, rtol, max_overlap=MAX_OVERLAP):
    r"""At rest, :math:`f_n = \partial E_n/\partial\delta` on every sample (central differences, each contact
    to 1e-6 of its own force)."""
    ctx = _Ctx(law, dt, rtol, max_overlap)
    n = ctx.raw["ri"].shape[0]
    c = _at_rest(_assemble(ctx.raw, ctx.raw["overlap"], law.init_history(n)))
    try:
        law.normal_energy(c)
    except NotImplementedError:
        raise ConformanceError(f"{ctx.name}: elastic_matches_energy: normal_energy is not defined; implement it "
                               "(the energy whose derivative is the elastic normal force)") from None
    fn = law.normal_force(c)
    h = 1e-6 * c.overlap
    plus, minus = c.copy(), c.copy()
    plus.overlap = c.overlap + h
    minus.overlap = c.overlap - h
    dE = (law.normal_energy(plus) - law.normal_energy(minus)) / (2 * h)
    k = _worst(dE, fn, _per_contact_scale(fn), 1e-6)
    if k is not None:
        ctx.fail("elastic_matches_energy", f"f_n = {fn[k]:.6g} but dE_n/d(overlap) = {dE[k]:.6g} at rest (normal_energy "
                 "must be the potential of the elastic normal force)", k, None, None)


def check_repulsive_when_deep(law, dt, rtol, max_overlap=MAX_OVERLAP):
    r"""Over the deep half of the range (overlap from ``max_overlap``/2 to ``max_overlap`` of the smaller
    radius) the elastic normal force is repulsive and does not fall as the overlap grows."""
    ctx = _Ctx(law, dt, rtol, max_overlap)
    raw = ctx.raw
    n = raw["ri"].shape[0]
    grid = np.linspace(0.5, 1.0, 17)
    dmax = ctx.max_overlap * np.minimum(raw["ri"], raw["rj"])
    rows = []
    for g in grid:
        c = _at_rest(_assemble(raw, g * dmax, law.init_history(n)))
        rows.append(np.asarray(law.normal_force(c), float))
    F = np.vstack(rows)                                   # (grid, n)
    scale = float(np.max(np.abs(F))) if F.size else 1.0
    pulls = F <= 0
    if pulls.any():
        g, k = np.argwhere(pulls)[0]
        ctx.fail("repulsive_when_deep", f"the elastic normal force at overlap {grid[g] * dmax[k]:.4g} "
                 f"({grid[g] * ctx.max_overlap:.3g} of the smaller radius) is {F[g, k]:.4g}: it does not push the "
                 "bodies apart, so a contact pressed this deep sinks in further (an overlap this large happens in a "
                 "hard impact; check the sign of f_n at large overlaps, or pass a smaller max_overlap if your scenes "
                 "never get there)", k, None, None)
    drop = F[:-1] - F[1:] > 1e-12 * scale
    if drop.any():
        g, k = np.argwhere(drop)[0]
        ctx.fail("repulsive_when_deep", f"the elastic normal force falls from {F[g, k]:.6g} to {F[g + 1, k]:.6g} as the "
                 f"overlap grows from {grid[g] * ctx.max_overlap:.3g} to {grid[g + 1] * ctx.max_overlap:.3g} of the "
                 "smaller radius (a negative stiffness: the contact gives way as it is pressed)", k, None, None)


def check_no_energy_injection(law, dt, rtol, max_overlap=MAX_OVERLAP):
    r"""The non-elastic power :math:`-(f_n - f_n^{el})v_n + f_t v_t + \dot E_t + \tau\omega_{rel}` is never
    positive, on every sample and step (each contact to its own size)."""
    ctx = _Ctx(law, dt, rtol, max_overlap)
    tol = max(ctx.rtol, 1e-9)
    n = ctx.raw["ri"].shape[0]
    for step, (c, f) in enumerate(ctx.sequence()):
        rest = c.copy()
        rest.vn = np.zeros(n)
        fn_el = law.normal_force(rest)
        after = c.copy()
        after.history = np.asarray(f.history, float).reshape(law.history_size, n)
        e_old = law.tangential_energy(c)
        e_new = law.tangential_energy(after)
        tau = np.zeros(n) if f.torque is None else np.asarray(f.torque)
        parts = (-(f.normal - fn_el) * c.vn, f.tangential * c.vt, (e_new - e_old) / dt, tau * c.rolling_omega)
        power = sum(parts)
        scale = _per_contact_scale(*parts, fn_el * c.vn, floor=1e-12)
        allowed = tol * scale + 64 * np.finfo(float).eps * ((np.abs(e_new) + np.abs(e_old)) / dt + np.abs(fn_el * c.vn))
        excess = power - allowed
        if np.any(excess > 0) or not np.all(np.isfinite(power)):
            k = int(np.argmax(np.where(np.isfinite(excess), excess, np.inf)))
            ctx.fail("no_energy_injection", f"the contact injects power {power[k]:.3e} (dashpot "
                     f"{parts[0][k]:.3e}, friction f_t v_t {parts[1][k]:.3e}, tangential spring dE_t/dt "
                     f"{parts[2][k]:.3e}, rolling {parts[3][k]:.3e}; f_t = {f.tangential[k]:.4g} with v_t = "
                     f"{c.vt[k]:.4g}: friction must oppose the slip unless a spring gives back stored energy)", k,
                     step, c)


def check_collision_work(law, dt, rtol, max_overlap=MAX_OVERLAP):
    r"""A complete collision of every sample (overlap 0 -> peak -> 0 in ``COLLISION_STEPS`` steps, slipping and
    spinning as sampled, memory carried) does no positive work on the bodies."""
    ctx = _Ctx(law, dt, rtol, max_overlap)
    raw = ctx.raw
    n = raw["ri"].shape[0]
    half = COLLISION_STEPS // 2
    nodes = np.sin(0.5 * np.pi * np.arange(half + 1) / half)          # 0 -> 1 over the way in
    mids = np.sin(0.5 * np.pi * (np.arange(half) + 0.5) / half)
    shape_in = nodes[1:] - nodes[:-1]
    peak = raw["overlap"]
    path = np.concatenate([mids, mids[::-1]])                       # the way out retraces the way in
    speed = np.concatenate([shape_in, -shape_in[::-1]]) / dt
    hist = law.init_history(n)
    work = np.zeros(n)
    size = np.zeros(n)
    for s in range(COLLISION_STEPS):
        c = _assemble(raw, path[s] * peak, hist, vn=speed[s] * peak)
        f = law.evaluate(c, dt)
        tau = np.zeros(n) if f.torque is None else np.asarray(f.torque)
        parts = (-f.normal * c.vn, f.tangential * c.vt, tau * c.rolling_omega)
        work += dt * sum(parts)
        size += dt * sum(np.abs(p) for p in parts)
        hist = np.asarray(f.history, float).reshape(law.history_size, n)
    allowed = max(ctx.rtol, 1e-9) * size + 1e-300
    excess = work - allowed
    if np.any(excess > 0) or not np.all(np.isfinite(work)):
        k = int(np.argmax(np.where(np.isfinite(excess), excess, np.inf)))
        ctx.fail("collision_work", f"over a complete collision (overlap 0 -> {peak[k]:.4g} -> 0 in "
                 f"{COLLISION_STEPS} steps, v_t = {raw['vt'][k]:.4g}) the contact did work {work[k]:.3e} on the bodies "
                 f"(it must be <= 0: a contact only stores and dissipates; total |work| {size[k]:.3e}); the law "
                 "creates energy", k, None, None)


def _engine_without_fallback(sim) -> None:
    """Run a check's own simulation on numpy where ``engine="auto"`` would fall back to it.

    The fallback is warned once per reason and process (:func:`granular.engine.choice.warn_fallback`):
    a check must neither print it nor use it up, so that the user's own run of the law still says why
    it runs on numpy.
    """
    if sim.engine == "auto" and sim.engine_choice.choose(sim, warn=False) == "numpy":
        sim.engine = "numpy"


def _binary_collision(law, fraction: float):
    """Head-on collision of two unit disks at ``dt = recommended_dt(fraction)``: ``(e, p0, p1)``."""
    from ..grains import Disk
    from ..simulation import Simulation

    sim = Simulation(law=law, gravity=(0.0, 0.0), integrator="velocity-verlet")
    g = Disk(diameter=1.0, mass=1.0)
    sim.add_grains(g, positions=[[0.0, 0.0], [1.05, 0.0]], velocities=[[0.05, 0.0], [-0.05, 0.0]])
    _engine_without_fallback(sim)
    sim.dt = sim.recommended_dt(fraction)
    p0 = sim.momentum()
    chunk = max(50, int(round(50 * 0.01 / fraction)))
    for _ in range(2000):
        sim.run(steps=chunk)
        if sim.state.q[0, 1] - sim.state.q[0, 0] > 1.06 and sim.state.v[0, 1] >= sim.state.v[0, 0]:
            break
    e = float((sim.state.v[0, 1] - sim.state.v[0, 0]) / 0.1)
    return e, p0, sim.momentum()


#: the excess over e = 1 that ``binary_collision`` tolerates: velocity Verlet's error for an elastic
#: collision with a *continuous* force at dt = t_c/100 is below it. It is not loosened for laws with
#: a force jump (see :func:`check_binary_collision`): a tolerance of a few 1e-3 would also pass a law
#: that really injects a little energy.
RESTITUTION_EXCESS = 1e-4


def check_binary_collision(law, dt, rtol, max_overlap=MAX_OVERLAP):
    r"""Head-on collision at ``dt = t_c/100``: momentum conserved and :math:`0 \le e \le 1 + 10^{-4}`.

    A restitution slightly above 1 has two possible causes, and on failure the check tells which by
    colliding again at a four times smaller step:

    * **integration error at a force jump**: a law whose force is discontinuous (a cohesive force
      :math:`-f_c` that switches on at :math:`\delta = 0`, a step in stiffness) makes velocity Verlet
      first order at the jump, so an undamped such law gives e.g. :math:`e = 1.0023`, and the excess
      shrinks about in proportion to ``dt``. The law is fine; skip the check in your test with a
      reason, ``check_contact_law(law, skip=("binary_collision",))  # force jump at delta = 0``, or
      ramp the jump over a small overlap to make the force continuous;
    * **energy injection by the law**: the excess does not shrink with ``dt``: a bug to fix.
    """
    e, p0, p1 = _binary_collision(law, 0.01)
    dp = float(np.max(np.abs(np.asarray(p1) - np.asarray(p0))))
    if not dp <= 0.05 * 1e-12:
        raise ConformanceError(f"{type(law).__name__}: binary_collision: momentum changed by {dp:.3e} in a head-on "
                               "collision of two free disks (the force on j must be minus the force on i)")
    if -1e-9 <= e <= 1.0 + RESTITUTION_EXCESS:
        return
    name = type(law).__name__
    if e < 0:
        raise ConformanceError(f"{name}: binary_collision: restitution {e:.6f} < 0 (the disks did not separate, "
                             "or passed through each other); check the sign of the normal force")
    e4, _, _ = _binary_collision(law, 0.0025)
    shrink = (e - 1.0) / (e4 - 1.0) if e4 > 1.0 else math.inf
    head = (f"{name}: binary_collision: restitution {e:.6f} > 1 + {RESTITUTION_EXCESS:g} at dt = t_c/100 "
            f"(e = {e4:.6f} at dt = t_c/400)")
    if shrink >= 2.0:
        raise ConformanceError(
            f"{head}: the excess shrinks with dt ({'gone' if math.isinf(shrink) else f'{shrink:.1f} times smaller'} "
            "at dt/4), so this is most likely "
            "integration error at a force jump (a force that is discontinuous, e.g. a cohesive force switching "
            "on at overlap 0), not energy created by the law. If the jump is intended, skip this check with a "
            "reason: check_contact_law(law, skip=(\"binary_collision\",))  # force jump at delta = 0; or make "
            "the force continuous (ramp it over a small overlap)")
    raise ConformanceError(
        f"{head}: the excess does not shrink with dt (only {shrink:.2f} times smaller at dt/4), so the law likely injects energy; "
        "check that its dissipative force opposes the normal velocity (f_n^diss * v_n >= 0 with v_n > 0 "
        "approaching) and that normal_energy is the potential of the elastic force")




# ============================================================================================ the scalar kernel
def _kernel_caller(law):
    """The compiled kernel of ``law`` as the compiled engine compiles it: ``call(contacts, dt) -> (5, n)``
    (``fn, fn_diss, ft, h0_new, h1_new`` per contact, one call per contact). Raises
    :class:`~granular.errors.ConformanceError` if Numba cannot compile the kernel."""
    from ..engine.loop_builder import compile_kernel, law_kinds
    try:
        disp, _ = compile_kernel(law_kinds([law])[0])
    except GranularError as err:
        raise ConformanceError(f"{type(law).__name__}: scalar_kernel_compiles: {err}") from err

    def run(c: Contacts, dt: float) -> np.ndarray:
        inputs = law.kernel_inputs(c, dt)
        p = tuple(inputs[-1])
        n = len(c)
        cols = [np.broadcast_to(np.asarray(a, np.float64), (n,)) for a in inputs[:5]]
        wall = np.broadcast_to(np.asarray(inputs[5], bool), (n,))
        rest = [np.broadcast_to(np.asarray(a, np.float64), (n,)) for a in inputs[6:10]]
        got = np.zeros((5, n))
        for k in range(n):
            got[:, k] = disp(*(float(a[k]) for a in cols), bool(wall[k]), *(float(a[k]) for a in rest), p)
        got[3 + law.history_size:] = 0.0            # (the loop keeps no memory beyond the law's history_size)
        return got
    return run


def check_scalar_kernel(law, dt: float = 1e-4, rtol: float = 1e-12, max_overlap: float = MAX_OVERLAP) -> int:
    """The compiled kernel of a law (a :class:`~granular.contact_laws.ScalarLaw`, a built-in law) against its NumPy evaluation.

    The kernel is compiled as the compiled engine compiles it
    (:func:`~granular.engine.loop_builder.compile_kernel`); if Numba cannot compile it, this raises
    :class:`~granular.errors.ConformanceError` naming the kernel, its file and line, with Numba's
    whole message. Then every sample of :func:`contact_samples` (grain-grain, flat-wall and
    sphere-wall contacts over the whole overlap range up to ``max_overlap``, approaching, receding,
    sticking and sliding) is run through :data:`STEPS` steps twice over: the compiled kernel, one
    contact at a time (what the compiled engine's loop does), carries its own memory from step to
    step, and at every step the law's :meth:`~granular.contact_laws.ContactLaw.evaluate` (NumPy, all
    contacts at once: a ScalarLaw's kernel broadcast, a built-in law's own vectorised methods) is given the same contacts and memory. ``f_n``, ``f_n^diss``, ``f_t``
    and the new memory must agree within ``rtol`` of each contact's own size (at least 1e-9 of the
    largest). Returns the number of contact evaluations compared (0: nothing to check, because the
    law has no kernel, :func:`~granular.contact_laws.base.kernel_of`, or Numba is missing).

    Example
    -------
    >>> from granular.testing import ScalarSpringDashpot
    >>> check_scalar_kernel(ScalarSpringDashpot()) in (0, 144 * 40)        # 0 without Numba
    True
    """
    from ..contact_laws.base import kernel_of
    from ..engine.base import numba_available
    if kernel_of(law) is None or not numba_available()[0]:
        return 0
    dt = check_positive("check_scalar_kernel", "dt", dt)
    ctx = _Ctx(law, dt, rtol, _check_max_overlap("check_scalar_kernel", max_overlap))
    run = _kernel_caller(law)
    raw = ctx.raw
    n = raw["ri"].shape[0]
    hist = law.init_history(n)
    labels = ["f_n", "f_n^diss", "f_t", "memory 0", "memory 1"]
    for step, ov in enumerate(_overlaps(raw, dt)):
        c = _assemble(raw, ov, hist)
        got = run(c, dt)
        f = law.evaluate(c, dt)
        fd = law.normal_dissipative_force(c, f.normal)
        want = [f.normal, fd, f.tangential if law.has_tangential else got[2]] + \
            [np.asarray(f.history)[r] for r in range(law.history_size)]
        for r, w in enumerate(want):
            w = np.asarray(w, float)
            # (f_n^diss is f_n less its elastic part: held to the size of f_n, the difference's rounding)
            scale = _per_contact_scale(w, got[r], f.normal) if r == 1 else _per_contact_scale(w, got[r])
            k = _worst(got[r], w, scale, rtol)
            if k is not None:
                ctx.fail("scalar_kernel_compiles", f"the compiled kernel's {labels[r]} is {got[r][k]:.17g}, the NumPy "
                         f"evaluation's {w[k]:.17g} (rtol {rtol:g}); the kernel must compute the same thing on one "
                         "number as on an array: only element-wise operations (no `if` on an input, no np.where, "
                         "no Python objects), and no NumPy method of the class overriding what the kernel says",
                         k, step, c)
        hist = got[3:3 + law.history_size].copy()
    return n * STEPS


def _check_scalar_kernel(law, dt, rtol, max_overlap=MAX_OVERLAP):
    check_scalar_kernel(law, dt, min(rtol, 1e-12), max_overlap)


CONTACT_LAW_CHECKS = {
    "zero_without_overlap": check_zero_without_overlap,
    "inputs_not_mutated": check_inputs_not_mutated,
    "newton_third_law": check_newton_third_law,
    "rotation_equivariance": check_rotation_equivariance,
    "mirror_equivariance": check_mirror_equivariance,
    "batch_equals_rows": check_batch_equals_rows,
    "elastic_matches_energy": check_elastic_matches_energy,
    "repulsive_when_deep": check_repulsive_when_deep,
    "no_energy_injection": check_no_energy_injection,
    "collision_work": check_collision_work,
    "binary_collision": check_binary_collision,
    "scalar_kernel_compiles": _check_scalar_kernel,
}


def check_contact_law(law: ContactLaw, *, dt: float = 1e-4, rtol: float = 1e-10, skip: tuple[str, ...] = (),
                      max_overlap: float = MAX_OVERLAP) -> None:
    """Run every conformance check on ``law``; raise :class:`~granular.errors.ConformanceError` at the first failure.

    The checks and the contacts they sample are listed in the module docstring
    (:mod:`granular.testing.contact_laws`): grain-grain, flat-wall and sphere-wall contacts, from
    tiny overlaps to ``max_overlap``, approaching, receding, sticking and sliding, over 40 steps of
    carried memory. The message names the failing check and contact, e.g.
    ``WallPush: no_energy_injection: the contact injects power 3.1e+01 (...) at a flat-wall contact
    #60: overlap 0.0042 of the smaller radius (0.8% of max_overlap=0.5), approaching, sliding (|f_t|
    at the Coulomb limit), step 1 of 40 (memory carried over 0 steps)``.

    Parameters
    ----------
    law : ContactLaw
        An instance of the law under test.
    dt : float
        Time step passed to ``evaluate`` (matters for memory laws).
    rtol : float
        Relative tolerance of the comparisons (equivariance, batches), per contact.
    skip : tuple of str
        Names of checks to skip, with a reason in your test (like scikit-learn's ``_xfail_checks``),
        e.g. ``skip=("binary_collision",)  # undamped cohesive law: force jump at delta = 0``.
    max_overlap : float
        The deepest overlap sampled, as a fraction of the smaller radius (default
        :data:`MAX_OVERLAP` = 0.5, what ``Simulation(max_overlap=...)`` allows before it declares a
        run diverged). Lower it only if your scenes set a lower ``max_overlap``.

    Raises
    ------
    ConformanceError
        (an ``AssertionError``) naming the check, the law and the failing contact.
    GranularError
        For a malformed call: ``law`` not a ``ContactLaw``, an unknown name in ``skip``, a bad
        ``dt`` or ``max_overlap``.
    """
    if not isinstance(law, ContactLaw):
        raise GranularError(f"check_contact_law: law must be a ContactLaw instance, got {law!r}; pass an instance, "
                            "e.g. check_contact_law(MyLaw(stiffness=1e4))")
    unknown = set(skip) - set(CONTACT_LAW_CHECKS)
    if unknown:
        raise GranularError(f"check_contact_law: unknown checks to skip {sorted(unknown)}; "
                            f"known: {sorted(CONTACT_LAW_CHECKS)}")
    dt = check_positive("check_contact_law", "dt", dt)
    max_overlap = _check_max_overlap("check_contact_law", max_overlap)
    for name, check in CONTACT_LAW_CHECKS.items():
        if name not in skip:
            check(law, dt, rtol, max_overlap)
