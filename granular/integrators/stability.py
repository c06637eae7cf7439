r"""Where an integrator fails: its largest stable time step on a damped contact.

A soft contact is, to first order, a damped oscillator
:math:`\ddot x = -\omega_0^2 x - 2\zeta\omega_0\dot x`. Every integrator has a largest stable
:math:`h = \omega_0\Delta t`: 2 for velocity Verlet and symplectic Euler without damping, less for
Gear predictor-correctors, none at all for explicit Euler, whose energy grows by
:math:`1 + h^2` per step unless damping holds it (:math:`h < 2\zeta` for small :math:`\zeta`).
Damping *lowers* the limit of the symplectic methods (a Verlet step evaluates the dashpot with a
lagging velocity) and *raises* it for explicit Euler, so an advisor that reads only the undamped
``stability_limit`` misjudges both; :func:`stability_limit_at` measures the limit at the actual
damping ratio, numerically, on the integrator's own implementation:

1. run the damped oscillator (:math:`\omega_0 = 1`) at many step sizes at once for 20 contact
   times :math:`t_c = \pi/\omega_0`;
2. call a step size unstable when the oscillator's energy is not finite, grows beyond 1000 times
   its start, or its maximum over the last fifth of the run exceeds that over the first fifth by
   10 %;
3. take the first run of three unstable grid points as the loss of stability and bisect.

The result is cached per integrator class and damping ratio (about 0.1 s the first time).
``benchmarks/stability.py`` draws the whole map (and checks it on granular scenes).

Example
-------
>>> from granular.integrators import VelocityVerlet, ExplicitEuler
>>> round(stability_limit_at(VelocityVerlet(), 0.0), 2)       # the textbook 2
2.0
>>> round(stability_limit_at(VelocityVerlet(), 0.3), 1) < 2.0   # damping lowers it
True
>>> stability_limit_at(ExplicitEuler(), 0.0)                   # unstable at any step
0.0
>>> 0.5 < stability_limit_at(ExplicitEuler(), 0.3) < 0.7       # damping holds it up to about 2 zeta
True
"""

from __future__ import annotations

import math

import numpy as np

__all__ = ["stability_limit_at", "probe"]

HORIZON = 20.0      # contact times per probe
GROWTH = 0.10       # late/early energy maximum beyond 1 + GROWTH: unstable
BLOWUP = 1e3
H_GRID = np.geomspace(0.02, 4.0, 80)
_CACHE: dict = {}


SEED_COEFFS = (0.7, -1.3, 0.9, 1.1, -0.8)   # Gear starts: d^k x/dt^k = c_k omega^k, k = 3, 4, ...
WINDOW = 0.2                                  # early / late windows: first / last fifth of the run


def probe(integrator_cls, h, zeta, horizon: float = HORIZON, growth: float = GROWTH) -> dict:
    """Run one damped oscillator per entry of ``h = omega0 dt`` and ``zeta`` (1-D, broadcast); classify each.

    The oscillators are scaled so that every entry runs with ``dt = 1`` and frequency ``h``, three
    entries per body of one :class:`~granular.integrators.oscillator.Oscillator`, so one integrator
    advances all of them together. Returns arrays ``unstable`` (bool), ``ratio`` (late / early
    energy maximum) and ``nonfinite``.
    """
    from .oscillator import Oscillator

    h, zeta = np.broadcast_arrays(np.asarray(h, float).ravel(), np.asarray(zeta, float).ravel())
    m = h.size
    ncol = max(1, math.ceil(m / 3))
    pad = 3 * ncol - m
    hh = np.concatenate([h, np.ones(pad)]).reshape(3, ncol)
    zz = np.concatenate([zeta, np.full(pad, 0.5)]).reshape(3, ncol)
    osc = Oscillator(n_bodies=ncol, frequency=hh, damping=2.0 * zz * hh, q0=1.0, v0=0.6 * hh)
    # Entries that blow up turn NaN; with detect_changes=True a NaN anywhere in q makes Gear's
    # "was the state changed from outside?" test (np.array_equal, NaN != NaN) fail on every step,
    # restarting the history of *all* entries. Nothing here changes q or v from outside, so the
    # test is switched off where the integrator has it.
    try:
        integ = integrator_cls(detect_changes=False)
    except TypeError:
        integ = integrator_cls()
    order = getattr(integ, "order", None) if hasattr(integ, "initialize") else None
    if order is not None and order >= 3:
        seed = np.array([SEED_COEFFS[k - 3] * hh ** k for k in range(3, order + 1)])
        integ.initialize(osc, 1.0, derivatives=seed)
    n_steps = np.ceil(horizon * math.pi / hh).astype(np.int64)
    n_a = np.ceil(WINDOW * n_steps).astype(np.int64)
    n_b = np.floor((1.0 - WINDOW) * n_steps).astype(np.int64)
    w2 = hh * hh
    e0 = 0.5 * (osc.v ** 2 + w2 * osc.q ** 2)
    max_a, max_b, max_all = e0.copy(), np.zeros_like(e0), e0.copy()
    nonfinite = np.zeros(e0.shape, bool)
    with np.errstate(all="ignore"):
        for n in range(1, int(n_steps.max()) + 1):
            integ.step(osc, 1.0)
            e = 0.5 * (osc.v ** 2 + w2 * osc.q ** 2)
            live = n <= n_steps
            bad = ~np.isfinite(e)
            nonfinite |= bad & live
            e = np.where(bad, np.inf, e)
            np.maximum(max_a, np.where(n <= n_a, e, 0.0), out=max_a)
            np.maximum(max_b, np.where((n >= n_b) & live, e, 0.0), out=max_b)
            np.maximum(max_all, np.where(live, e, 0.0), out=max_all)
        ratio = max_b / max_a
    unstable = nonfinite | (ratio > 1.0 + growth) | (max_all > BLOWUP * e0)
    return {"unstable": unstable.ravel()[:m], "ratio": ratio.ravel()[:m], "nonfinite": nonfinite.ravel()[:m]}


def stability_limit_at(integrator, zeta: float, bisections: int = 10) -> float:
    r"""Largest stable :math:`\omega_0\Delta t` of ``integrator`` on a contact of damping ratio ``zeta``.

    Parameters
    ----------
    integrator : Integrator or Integrator class
    zeta : float
        Damping ratio :math:`\zeta = c/(2 m \omega_0)` of the contact, ``>= 0``.

    Returns
    -------
    float
        The limit, 0.0 if even the smallest probed step (0.02) is unstable, or the top of the
        probed range (4.0) if none is.
    """
    cls = integrator if isinstance(integrator, type) else type(integrator)
    order = getattr(integrator, "order", None)
    zeta = round(float(zeta), 4)
    key = (cls, order if isinstance(order, int) else None, zeta)
    if key in _CACHE:
        return _CACHE[key]

    def make(**kw):
        """A fresh integrator like ``integrator`` (the same Gear order)."""
        fresh = cls(**kw)
        if isinstance(order, int) and getattr(fresh, "order", order) != order:
            fresh = cls(order=order, **kw)
        return fresh

    unstable = probe(make, H_GRID, zeta)["unstable"]
    k = None
    for j in range(H_GRID.size):
        if unstable[j:j + 3].all():
            k = j
            break
    if k is None:
        _CACHE[key] = float(H_GRID[-1])
        return _CACHE[key]
    if k == 0:
        _CACHE[key] = 0.0
        return 0.0
    lo, hi = H_GRID[k - 1], H_GRID[k]
    for _ in range(bisections):
        mid = math.sqrt(lo * hi)
        lo, hi = (lo, mid) if probe(make, np.array([mid]), zeta)["unstable"][0] else (mid, hi)
    _CACHE[key] = float(lo)
    return _CACHE[key]
