r"""Public conformance checks for contact laws: run :func:`check_contact_law` on your own law.

Like scikit-learn's ``check_estimator``: every shipped law passes these checks
in the test suite, and a user's new law should too. Each check raises an
``AssertionError`` naming the check, the law and the numbers.

The checks
----------
``zero_without_overlap``
    Separated pairs feel no force and keep no memory.
``newton_third_law``
    Evaluating the pair from *j*'s side gives the opposite force (and torque).
``rotation_equivariance``, ``mirror_equivariance``
    Rotating (mirroring) the whole configuration rotates (mirrors) the forces,
    over several successive evaluations (so memory is checked too).
``batch_equals_rows``
    A batch gives the same numbers as its contacts one at a time.
``inputs_not_mutated``
    The law does not write into the contact arrays it was given.
``elastic_matches_energy``
    At zero velocity :math:`f_n = \partial E_n/\partial\delta` (central differences).
``no_energy_injection``
    The dissipated power :math:`-(f_n - f_n^{el})v_n + f_t v_t + \dot E_t + \tau\,\omega_{rel}`
    is never positive.
``binary_collision``
    A head-on collision of two disks in a :class:`~granular.Simulation` conserves
    momentum and has restitution in [0, 1 + 1e-4]. Above it, the message tells integration error at
    a force jump (the excess shrinks with ``dt``; skip with a reason, ``skip=("binary_collision",)``)
    from a law that injects energy (see :func:`check_binary_collision`).
``scalar_kernel_compiles``
    For a :class:`~granular.contact_laws.ScalarLaw` (other laws pass it trivially, and so does any
    law where Numba is not installed): its kernel, compiled as the compiled engine compiles it
    (:func:`~granular.engine.compiled.compile_user_law`) and called one contact at a time, gives the
    vectorised NumPy evaluation's ``f_n``, ``f_n^diss``, ``f_t`` and memory (see :func:`check_scalar_kernel`).

Example
-------
>>> from granular.contact_laws import LinearSpringDashpot
>>> from granular.testing import check_contact_law
>>> check_contact_law(LinearSpringDashpot(stiffness=1e4, damping=10.0))   # silent when all pass
"""

from __future__ import annotations

import math

import numpy as np

from ..contact_laws.base import ContactLaw
from ..contacts import Contacts

__all__ = ["check_contact_law", "check_scalar_kernel", "random_contact_scene", "CONTACT_LAW_CHECKS"]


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


def _contacts(scene, history):
    return Contacts.from_arrays(**scene, history=history)


def _vectors(c: Contacts, f):
    fx = -f.normal * c.nx - f.tangential * c.ny
    fy = -f.normal * c.ny + f.tangential * c.nx
    tau = np.zeros(len(c)) if f.torque is None else f.torque
    return fx, fy, tau


def _swap(s):
    return dict(xi=s["xj"], yi=s["yj"], ri=s["rj"], xj=s["xi"], yj=s["yi"], rj=s["ri"], vi=s["vj"], vj=s["vi"],
                omega_i=s["omega_j"], omega_j=s["omega_i"], mass_i=s["mass_j"], mass_j=s["mass_i"],
                com_i=s["com_j"], com_j=s["com_i"])


def _transform(s, R, pseudo_sign):
    out = dict(s)
    for a, b in (("xi", "yi"), ("xj", "yj")):
        p = R @ np.vstack([s[a], s[b]])
        out[a], out[b] = p[0], p[1]
    for k in ("vi", "vj", "com_i", "com_j"):
        out[k] = R @ s[k]
    out["omega_i"] = pseudo_sign * s["omega_i"]
    out["omega_j"] = pseudo_sign * s["omega_j"]
    return out


def _close(a, b, scale, rtol, what, law):
    a, b = np.asarray(a), np.asarray(b)
    err = float(np.max(np.abs(a - b))) if a.size else 0.0
    assert err <= rtol * scale + 1e-300, (
        f"{type(law).__name__}: {what}: max deviation {err:.3e} exceeds {rtol:g} x scale {scale:.3e}")


def _scale(*arrays):
    return max([float(np.max(np.abs(a))) if np.size(a) else 0.0 for a in arrays] + [1e-300])


def _sequence(law, scene, dt, steps=3):
    """Evaluate ``steps`` times, feeding the law its own memory."""
    n = scene["xi"].shape[0]
    hist = law.init_history(n)
    out = []
    for _ in range(steps):
        c = _contacts(scene, hist)
        f = law.evaluate(c, dt)
        out.append((c, f))
        hist = f.history
    return out


def check_zero_without_overlap(law, dt, rtol):
    scene = random_contact_scene(seed=1, touching=False)
    n = scene["xi"].shape[0]
    hist = np.ones((law.history_size, n))
    f = law.evaluate(_contacts(scene, hist), dt)
    assert np.all(f.normal == 0) and np.all(f.tangential == 0), \
        f"{type(law).__name__}: zero_without_overlap: separated pairs got forces (max {np.max(np.abs(f.normal)):.3e})"
    assert f.torque is None or np.all(f.torque == 0), f"{type(law).__name__}: zero_without_overlap: torque"
    assert np.all(f.history == 0), f"{type(law).__name__}: zero_without_overlap: memory kept after separation"


def check_newton_third_law(law, dt, rtol):
    scene = random_contact_scene(seed=2)
    for (c, f), (cs, fs) in zip(_sequence(law, scene, dt), _sequence(law, _swap(scene), dt)):
        fx, fy, tau = _vectors(c, f)
        gx, gy, gtau = _vectors(cs, fs)
        s = _scale(fx, fy)
        _close(gx, -fx, s, rtol, "newton_third_law (x force on j = -force on i)", law)
        _close(gy, -fy, s, rtol, "newton_third_law (y force)", law)
        _close(gtau, -tau, _scale(tau), rtol, "newton_third_law (rolling torque)", law)


def check_rotation_equivariance(law, dt, rtol):
    scene = random_contact_scene(seed=3)
    a = 0.7
    R = np.array([[math.cos(a), -math.sin(a)], [math.sin(a), math.cos(a)]])
    for (c, f), (cr, fr) in zip(_sequence(law, scene, dt), _sequence(law, _transform(scene, R, 1.0), dt)):
        fx, fy, tau = _vectors(c, f)
        gx, gy, gtau = _vectors(cr, fr)
        want = R @ np.vstack([fx, fy])
        s = _scale(fx, fy)
        _close(gx, want[0], s, rtol, "rotation_equivariance (x)", law)
        _close(gy, want[1], s, rtol, "rotation_equivariance (y)", law)
        _close(gtau, tau, _scale(tau), rtol, "rotation_equivariance (torque)", law)


def check_mirror_equivariance(law, dt, rtol):
    scene = random_contact_scene(seed=4)
    M = np.array([[-1.0, 0.0], [0.0, 1.0]])
    for (c, f), (cm, fm) in zip(_sequence(law, scene, dt), _sequence(law, _transform(scene, M, -1.0), dt)):
        fx, fy, tau = _vectors(c, f)
        gx, gy, gtau = _vectors(cm, fm)
        s = _scale(fx, fy)
        _close(gx, -fx, s, rtol, "mirror_equivariance (x)", law)
        _close(gy, fy, s, rtol, "mirror_equivariance (y)", law)
        _close(gtau, -tau, _scale(tau), rtol, "mirror_equivariance (torque is a pseudo-scalar)", law)


def check_batch_equals_rows(law, dt, rtol):
    scene = random_contact_scene(n=12, seed=5)
    c = _contacts(scene, law.init_history(12) + 1e-3)
    f = law.evaluate(c, dt)
    for k in range(12):
        fk = law.evaluate(c.subset(np.array([k])), dt)
        s = _scale(f.normal, f.tangential)
        _close(fk.normal, f.normal[k:k + 1], s, rtol, f"batch_equals_rows (normal, row {k})", law)
        _close(fk.tangential, f.tangential[k:k + 1], s, rtol, f"batch_equals_rows (tangential, row {k})", law)
        _close(fk.history, f.history[:, k:k + 1], _scale(f.history), rtol, f"batch_equals_rows (memory, row {k})",
               law)


def check_inputs_not_mutated(law, dt, rtol):
    scene = random_contact_scene(seed=6)
    c = _contacts(scene, law.init_history(scene["xi"].shape[0]) + 1e-3)
    before = c.copy()
    law.evaluate(c, dt)
    for name in vars(before):
        assert np.array_equal(getattr(before, name), getattr(c, name)), \
            f"{type(law).__name__}: inputs_not_mutated: the law wrote into contacts.{name}"


def check_elastic_matches_energy(law, dt, rtol):
    scene = random_contact_scene(seed=7, velocity_scale=0.0)
    n = scene["xi"].shape[0]
    try:
        law.normal_energy(_contacts(scene, law.init_history(n)))
    except NotImplementedError:
        raise AssertionError(f"{type(law).__name__}: elastic_matches_energy: normal_energy is not defined; "
                             "implement it (the energy whose derivative is the elastic normal force)")
    c = _contacts(scene, law.init_history(n))
    fn = law.normal_force(c)
    h = 1e-6 * float(np.min(c.overlap))
    plus, minus = c.copy(), c.copy()
    plus.overlap = c.overlap + h
    minus.overlap = c.overlap - h
    dE = (law.normal_energy(plus) - law.normal_energy(minus)) / (2 * h)
    _close(dE, fn, _scale(fn), max(rtol, 1e-5), "elastic_matches_energy (f_n vs dE/d(overlap) at rest)", law)


def check_no_energy_injection(law, dt, rtol):
    for seed in range(8, 12):
        scene = random_contact_scene(n=64, seed=seed)
        n = scene["xi"].shape[0]
        hist = law.init_history(n)
        for _ in range(4):
            c = _contacts(scene, hist)
            f = law.evaluate(c, dt)
            rest = c.copy()
            rest.vn = np.zeros(n)
            fn_el = law.normal_force(rest)
            after = c.copy()
            after.history = f.history
            e_t_old = law.tangential_energy(c)
            e_t_new = law.tangential_energy(after)
            tau = np.zeros(n) if f.torque is None else f.torque
            power = -(f.normal - fn_el) * c.vn + f.tangential * c.vt + (e_t_new - e_t_old) / dt \
                + tau * c.rolling_omega
            scale = _scale(f.normal * c.vn, f.tangential * c.vt)
            worst = float(np.max(power))
            assert worst <= max(rtol, 1e-9) * scale, (
                f"{type(law).__name__}: no_energy_injection: the contact injects power {worst:.3e} "
                f"(scale {scale:.3e}) at contact {int(np.argmax(power))}")
            hist = f.history


def _binary_collision(law, fraction: float):
    """Head-on collision of two unit disks at ``dt = recommended_dt(fraction)``: ``(e, p0, p1)``."""
    from ..grains import Disk
    from ..simulation import Simulation

    sim = Simulation(law=law, gravity=(0.0, 0.0), integrator="velocity-verlet")
    g = Disk(diameter=1.0, mass=1.0)
    sim.add_grains(g, positions=[[0.0, 0.0], [1.05, 0.0]], velocities=[[0.05, 0.0], [-0.05, 0.0]])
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


def check_binary_collision(law, dt, rtol):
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
    _close(p1, p0, 0.05, 1e-12, "binary_collision (momentum conservation)", law)
    if -1e-9 <= e <= 1.0 + RESTITUTION_EXCESS:
        return
    name = type(law).__name__
    if e < 0:
        raise AssertionError(f"{name}: binary_collision: restitution {e:.6f} < 0 (the disks did not separate, "
                             "or passed through each other); check the sign of the normal force")
    e4, _, _ = _binary_collision(law, 0.0025)
    shrink = (e - 1.0) / (e4 - 1.0) if e4 > 1.0 else math.inf
    head = (f"{name}: binary_collision: restitution {e:.6f} > 1 + {RESTITUTION_EXCESS:g} at dt = t_c/100 "
            f"(e = {e4:.6f} at dt = t_c/400)")
    if shrink >= 2.0:
        raise AssertionError(
            f"{head}: the excess shrinks with dt ({'gone' if math.isinf(shrink) else f'{shrink:.1f} times smaller'} "
            "at dt/4), so this is most likely "
            "integration error at a force jump (a force that is discontinuous, e.g. a cohesive force switching "
            "on at overlap 0), not energy created by the law. If the jump is intended, skip this check with a "
            "reason: check_contact_law(law, skip=(\"binary_collision\",))  # force jump at delta = 0; or make "
            "the force continuous (ramp it over a small overlap)")
    raise AssertionError(
        f"{head}: the excess does not shrink with dt (only {shrink:.2f} times smaller at dt/4), so the law likely injects energy; "
        "check that its dissipative force opposes the normal velocity (f_n^diss * v_n >= 0 with v_n > 0 "
        "approaching) and that normal_energy is the potential of the elastic force")


def check_scalar_kernel(law, dt: float = 1e-4, rtol: float = 1e-12) -> int:
    """The compiled kernel of a :class:`~granular.contact_laws.ScalarLaw` against its NumPy evaluation.

    Random touching contacts (grain-grain and, with an infinite ``mass_j`` and radius, flat-wall
    ones, with random memory) are evaluated twice: by :meth:`ScalarLaw.evaluate` (NumPy, all at once)
    and by the C callback :func:`~granular.engine.compiled.compile_user_law` makes (what the compiled
    engine's loop calls), one contact at a time. ``f_n``, ``f_n^diss``, ``f_t`` and the new memory must
    agree within ``rtol`` of their scale. Returns the number of contacts compared (0: nothing to check,
    because the law is not a ScalarLaw or Numba is missing).

    Example
    -------
    >>> from granular.testing import ScalarSpringDashpot
    >>> check_scalar_kernel(ScalarSpringDashpot()) in (0, 64)        # 0 without Numba
    True
    """
    import ctypes

    from ..contact_laws.scalar import ScalarLaw
    from ..engine.base import numba_available
    if not isinstance(law, ScalarLaw) or not numba_available()[0]:
        return 0
    from ..engine.compiled import compile_user_law
    cf, _ = compile_user_law(law)
    call = cf.ctypes
    n = 64
    scene = random_contact_scene(n=n, seed=11)
    rng = np.random.default_rng(12)
    wall = np.arange(n) % 4 == 0                      # every fourth contact: a flat wall (inf radius and mass)
    scene["mass_j"] = np.where(wall, np.inf, scene["mass_j"])
    hist = rng.normal(0.0, 1e-3, (law.history_size, n))
    c = _contacts(scene, hist)
    if wall.any():
        c.radius_j = np.where(wall, np.inf, c.radius_j)
    f = law.evaluate(c, dt)
    fd = law.normal_dissipative_force(c, f.normal)
    inputs = law.kernel_inputs(c, dt)
    p = list(inputs[-1]) + [0.0] * (7 - len(inputs[-1]))
    out = (ctypes.c_double * 5)()
    got = np.zeros((5, n))
    for k in range(n):
        args = [float(a[k]) if np.ndim(a) else float(a) for a in inputs[:5]] + [bool(inputs[5][k])] + \
               [float(a[k]) if np.ndim(a) else float(a) for a in inputs[6:10]]
        call(*args, *p, out)
        got[:, k] = list(out)
    name = type(law).__name__
    want = [f.normal, fd, f.tangential if law.has_tangential else got[2]] + \
        [f.history[r] for r in range(law.history_size)]
    labels = ["normal", "normal_dissipative", "tangential", "memory 0", "memory 1"]
    for r, w in enumerate(want):
        scale = max(float(np.max(np.abs(w))), 1e-300)
        err = float(np.max(np.abs(got[r] - w)))
        assert err <= rtol * scale, (f"{name}: scalar_kernel_compiles: the compiled kernel's {labels[r]} differs from "
                                     f"the NumPy evaluation by {err:.3g} (scale {scale:.3g}, rtol {rtol:g}); does "
                                     "the kernel use only element-wise operations (no `if`, no np.where)?")
    return n


def _check_scalar_kernel(law, dt, rtol):
    check_scalar_kernel(law, dt, min(rtol, 1e-12))


CONTACT_LAW_CHECKS = {
    "zero_without_overlap": check_zero_without_overlap,
    "inputs_not_mutated": check_inputs_not_mutated,
    "newton_third_law": check_newton_third_law,
    "rotation_equivariance": check_rotation_equivariance,
    "mirror_equivariance": check_mirror_equivariance,
    "batch_equals_rows": check_batch_equals_rows,
    "elastic_matches_energy": check_elastic_matches_energy,
    "no_energy_injection": check_no_energy_injection,
    "binary_collision": check_binary_collision,
    "scalar_kernel_compiles": _check_scalar_kernel,
}


def check_contact_law(law: ContactLaw, *, dt: float = 1e-4, rtol: float = 1e-10, skip: tuple[str, ...] = ()) -> None:
    """Run every conformance check on ``law``; raise ``AssertionError`` at the first failure.

    Parameters
    ----------
    law : ContactLaw
        An instance of the law under test.
    dt : float
        Time step passed to ``evaluate`` (matters for memory laws).
    rtol : float
        Relative tolerance of the equivariance checks.
    skip : tuple of str
        Names of checks to skip, with a reason in your test (like scikit-learn's ``_xfail_checks``),
        e.g. ``skip=("binary_collision",)  # undamped cohesive law: force jump at delta = 0``.
    """
    if not isinstance(law, ContactLaw):
        raise TypeError(f"check_contact_law: expected a ContactLaw instance, got {law!r}")
    unknown = set(skip) - set(CONTACT_LAW_CHECKS)
    if unknown:
        raise ValueError(f"check_contact_law: unknown checks to skip {sorted(unknown)}; "
                         f"known: {sorted(CONTACT_LAW_CHECKS)}")
    for name, check in CONTACT_LAW_CHECKS.items():
        if name not in skip:
            check(law, dt, rtol)
