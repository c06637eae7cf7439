r"""Largest stable time step of every registered integrator, and how it depends on damping.

Three measurements, all on the implementations in ``granular.integrators.INTEGRATORS``:

1. **Damped oscillator** (``granular.testing.integrators.Oscillator``):
   :math:`\ddot x = -\omega_0^2 x - 2\zeta\omega_0\dot x`. For every damping ratio ``zeta`` the
   critical :math:`h = \omega_0\Delta t` is found by a scan of ``h`` (log grid from ``H_MIN`` to
   4) followed by bisection on the first stable -> unstable transition (the first run of at
   least three consecutive unstable grid points: isolated unstable points below it occur at
   near-resonant steps of the neutral methods and are listed, not used). Thousands of
   oscillators run at once: with ``dt = 1`` and ``omega = h`` every entry of the ``(3, n)``
   arrays is an independent oscillator with its own ``h`` and ``zeta``. Integrators with a
   derivative history (Gear) are started with ``initialize()`` and higher derivatives of
   order-one relative error (``d^k x/dt^k = c_k omega^k``), as a contact that has just started
   leaves them; the others from ``x = 1, v = 0.6 omega``.
2. **Linear analysis of the implementation** (undamped): the one-step matrix of each
   integrator on :math:`\ddot x = -\omega^2 x` is *measured* by stepping it (for Gear through
   ``initialize`` and ``scaled_derivatives``: the full derivative history), and its eigenvalues
   give the exact limit: the first ``h`` where a parasitic root (Gear) or, for the two-state
   methods, the principal root leaves the unit circle. This is what ``stability_limit``
   declares; the growth of the principal roots ``|lambda| - 1`` is reported too.
3. **Granular scenes** run through ``Simulation`` with ``LinearSpringDashpot(stiffness=1e4,
   friction=0)`` and unit disks (diameter 1, mass 1), so that
   :math:`\omega_0 = \sqrt{k/m^*} = \sqrt{2\cdot 10^4}` (``sim.contact_frequency()``,
   the pair contact) and the law's damping ratio is :math:`\zeta = \gamma_n / (2\omega_0)`
   (that of a binary collision, :math:`e = \exp(-\pi\zeta/\sqrt{1-\zeta^2})`):

   * ``pressed-disk``: one disk squeezed between two flat walls (overlap 1e-3 on each side),
     set oscillating horizontally at 3e-4 (amplitude 2e-6, far below the overlap). One mode, :math:`\omega = \omega_0` exactly,
     damped by two dashpots: modal damping ratio :math:`2\zeta`.
   * ``column``: five disks stacked on a flat floor under gravity 9.81, started at the exact
     static equilibrium with small vertical velocities (3e-4 x a fixed random vector). The
     stiffest mode of this chain has :math:`\omega = 1.357\,\omega_0`.

   The critical ``h`` is bisected from a bracket around the oscillator's prediction for the
   scene's stiffest mode (``h_osc(zeta_mode) * omega_0 / omega_mode``, modal analysis of the
   scene's mass, stiffness and dashpot matrices), which is reported next to the measurement.

**Stability criterion** (the same for the oscillators and the scenes). A run lasts
``HORIZON = 50`` contact times :math:`t_c = \pi/\omega_0` (``ceil(50 pi / h)`` steps). Let
``E'`` be the perturbation energy (oscillator: :math:`(v^2 + \omega^2 x^2)/2`; scene:
``sim.energies()["total"]`` minus its value at static equilibrium), ``A`` its maximum over the
first fifth of the run and ``B`` its maximum over the last fifth. The run is **unstable** if
``B > (1 + X) A`` with ``X = 0.10``, or ``E'`` exceeds ``1e3`` times its initial value, or a
position/velocity becomes non-finite, or ``Simulation`` raises ``SimulationDiverged``.
Comparing window maxima rather than ``E'(t)`` with ``E'(0)`` keeps bounded but large energy
oscillations (velocity Verlet near ``h = 2`` swings by a factor ``1/(1 - h^2/4)``) stable; a
growth of 10 % over 30 contact times is an amplitude growth of about 0.16 % per contact time,
so a weak but steady drift counts as unstable. ``--growth`` changes ``X``.

Writes ``benchmarks/results/stability.json`` and ``benchmarks/figures/stability_map.png``.
Run: ``python benchmarks/stability.py`` (about three minutes on a shared two-core machine) or
``python benchmarks/stability.py --quick`` (coarse grids, pressed disk only, about 12 s;
writes ``stability_quick.json`` and ``stability_map_quick.png`` unless ``--out`` /
``--figure`` are given). ``--replot`` redraws the figure from the existing JSON.
"""

from __future__ import annotations

import argparse
import json
import math
import platform
import sys
import time
import warnings
from pathlib import Path

import numpy as np

from granular.io import git_commit as _git_commit

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE.parent))

import granular  # noqa: E402
from granular import (Disk, FlatWall, GranularWarning, LinearSpringDashpot, Simulation,  # noqa: E402
                      SimulationDiverged)
from granular.integrators import INTEGRATORS  # noqa: E402
# the advisor's probe and its criterion: BLOWUP (energy beyond this many times its start), WINDOW (first /
# last fifth of a run), SEED_COEFFS (Gear starts)
from granular.integrators.stability import BLOWUP, SEED_COEFFS, WINDOW, probe  # noqa: E402
from granular.testing.integrators import Oscillator  # noqa: E402

HORIZON = 50.0          # run length in contact times t_c = pi / omega0
GROWTH_X = 0.10         # unstable if the late energy maximum exceeds the early one by more than this
MIN_RUN = 3             # oscillator scan: stability is lost at the first run of >= 3 unstable grid points
H_MAX = 4.0
STIFFNESS = 1e4
OMEGA0 = math.sqrt(STIFFNESS / 0.5)   # pair of unit disks
STYLE = {
    "explicit-euler": ("tab:red", "v"),
    "symplectic-euler": ("tab:orange", "s"),
    "velocity-verlet": ("tab:blue", "o"),
    "gear3": ("tab:green", "^"),
    "gear4": ("tab:purple", "D"),
    "gear5": ("tab:brown", "P"),
}


# ============================================================================ oscillators
def _gear_order(integ) -> int | None:
    return getattr(integ, "order", None) if hasattr(integ, "initialize") else None


def oscillator_probe(name: str, h, zeta, horizon: float = HORIZON, growth: float = GROWTH_X) -> dict:
    """Run one damped oscillator per entry of ``h``, ``zeta`` (1-D, same length); classify each.

    This is :func:`granular.integrators.stability.probe` (the time-step advisor's own test) with
    this script's horizon and growth criterion. Returns arrays ``unstable`` (bool), ``ratio``
    (late / early energy maximum) and ``nonfinite``.
    """
    return probe(INTEGRATORS[name], h, zeta, horizon=horizon, growth=growth)


def _blocks(h: np.ndarray) -> list[np.ndarray]:
    """Index groups of ``h`` whose run lengths (~1/h) differ by at most a factor 2."""
    k = np.floor(np.log2(h / h.min())).astype(int)
    return [np.flatnonzero(k == b) for b in np.unique(k)]


def oscillator_map(name: str, zetas, h_grid, refine: int, horizon: float, growth: float) -> dict:
    """Scan ``h_grid`` for every ``zeta``, then bisect the first stable -> unstable transition."""
    zetas = np.asarray(zetas, float)
    H, Z = np.meshgrid(h_grid, zetas)                     # (nz, nh)
    flat_h, flat_z = H.ravel(), Z.ravel()
    unstable = np.zeros(flat_h.size, bool)
    for idx in _blocks(flat_h):
        unstable[idx] = oscillator_probe(name, flat_h[idx], flat_z[idx], horizon, growth)["unstable"]
    unstable = unstable.reshape(H.shape)
    lo = np.full(zetas.size, np.nan)
    hi = np.full(zetas.size, np.nan)
    islands = []
    isolated = []
    for i in range(zetas.size):
        bad = np.flatnonzero(unstable[i])
        # the first run of >= MIN_RUN consecutive unstable grid points (or one reaching the end of
        # the grid) is the loss of stability; shorter runs below it are listed, not used: they are
        # near-resonant step sizes (omega dt = sqrt 2, sqrt 3: 4 or 3 steps per period) where a
        # neutral method's energy band is sampled at slowly drifting phases, so the late window
        # can see a band maximum the early one missed
        k = None
        for j in bad:
            seg = unstable[i, j:j + MIN_RUN]
            if seg.all():
                k = j
                break
        isolated.append([float(h_grid[j]) for j in bad if k is None or j < k])
        if k is None:
            lo[i], hi[i] = h_grid[-1], np.inf
            islands.append([])
            continue
        hi[i] = h_grid[k]
        lo[i] = h_grid[k - 1] if k > 0 else 0.0
        # stable grid points above the first unstable one: stability regained further up
        above = np.flatnonzero(~unstable[i, k:]) + k
        runs = []
        for j in above:
            if runs and j == runs[-1][1] + 1:
                runs[-1][1] = j
            else:
                runs.append([j, j])
        islands.append([[float(h_grid[a]), float(h_grid[b])] for a, b in runs])
    todo = np.flatnonzero((lo > 0) & np.isfinite(hi))
    for _ in range(refine):
        if todo.size == 0:
            break
        mid = np.sqrt(lo[todo] * hi[todo])
        res = np.zeros(todo.size, bool)
        for idx in _blocks(mid):
            res[idx] = oscillator_probe(name, mid[idx], zetas[todo][idx], horizon, growth)["unstable"]
        hi[todo] = np.where(res, mid, hi[todo])
        lo[todo] = np.where(res, lo[todo], mid)
    crit = np.where(lo > 0, np.sqrt(lo * np.where(np.isfinite(hi), hi, lo)), 0.0)
    return {"zeta": zetas.tolist(), "critical_h": crit.tolist(), "bracket_lo": lo.tolist(),
            "bracket_hi": [None if not np.isfinite(x) else float(x) for x in hi],
            "below_grid": (lo == 0).tolist(), "stable_islands_above": islands,
            "isolated_unstable_below": isolated,
            "critical_dt_over_tc": (crit / math.pi).tolist()}


# ============================================================================ linear analysis
def one_step_matrix(name: str, h: float) -> np.ndarray:
    """The measured one-step matrix of integrator ``name`` on x'' = -x at dt = h (omega = 1).

    Two-state methods: columns are one step from (x, v) = (1, 0) and (0, 1) with a fresh
    integrator (exact for explicit/symplectic Euler, and for velocity Verlet, whose cached
    acceleration is -x on this problem). Gear: the state is the scaled history r_0..r_K-1;
    ``initialize`` sets K-1 independent directions (r_2 = -h^2/2 r_0 is fixed by x), one step
    and two steps map them, which spans all K dimensions; M = [Y | z] [B | y]^-1.
    """
    integ = INTEGRATORS[name]()
    order = _gear_order(integ)
    if order is None:
        cols = []
        for q0, v0 in ((1.0, 0.0), (0.0, 1.0)):
            osc = Oscillator(frequency=1.0, q0=q0, v0=v0)
            INTEGRATORS[name]().step(osc, h)
            cols.append([osc.q[0, 0], osc.v[0, 0]])
        return np.array(cols).T
    size = order + 1
    base, once, twice = [], [], []
    for j in range(size - 1):           # directions: x, v, r_3 .. r_order
        unit = np.zeros(size - 1)
        unit[j] = 1.0
        osc = Oscillator(frequency=1.0, q0=unit[0], v0=unit[1])
        g = INTEGRATORS[name]()
        derivs = np.zeros((order - 2, 3, 1))
        for k in range(3, order + 1):
            derivs[k - 3] = unit[k - 1] * math.factorial(k) / h ** k   # r_k = unit (scaled)
        g.initialize(osc, h, derivatives=derivs)
        base.append(g.scaled_derivatives[:, 0, 0])
        g.step(osc, h)
        once.append(g.scaled_derivatives[:, 0, 0])
        g.step(osc, h)
        twice.append(g.scaled_derivatives[:, 0, 0])
    B, Y, Z = np.array(base).T, np.array(once).T, np.array(twice).T
    return np.column_stack([Y, Z[:, 0]]) @ np.linalg.inv(np.column_stack([B, Y[:, 0]]))


def roots(name: str, h: float) -> tuple[float, float | None]:
    """(|lambda| of the principal pair, largest |lambda| of the other roots or None)."""
    lam = np.linalg.eigvals(one_step_matrix(name, h))
    if lam.size == 2:
        return float(np.max(np.abs(lam))), None
    target = np.exp(1j * h)
    i1 = int(np.argmin(np.abs(lam - target)))
    i2 = int(np.argmin(np.abs(lam - np.conj(target)) + np.where(np.arange(lam.size) == i1, np.inf, 0)))
    rest = np.delete(lam, [i1, i2])
    return float(max(abs(lam[i1]), abs(lam[i2]))), float(np.max(np.abs(rest)))


def linear_analysis(name: str, tol: float = 1e-7) -> dict:
    """First h where the limiting root (parasitic for Gear, principal otherwise) leaves |lambda| = 1."""
    def limiting(h):
        p, q = roots(name, h)
        return (p if q is None else q) - 1.0

    grid = np.geomspace(1e-3, H_MAX, 400)
    vals = np.array([limiting(h) for h in grid])
    bad = np.flatnonzero(vals > tol)
    if bad.size == 0:
        limit = None
    elif bad[0] == 0:
        limit = 0.0
    else:
        lo, hi = grid[bad[0] - 1], grid[bad[0]]
        for _ in range(60):
            mid = 0.5 * (lo + hi)
            lo, hi = (lo, mid) if limiting(mid) > tol else (mid, hi)
        limit = 0.5 * (lo + hi)
    samples = {}
    for h in (0.1, 0.3, 0.5, 0.8):
        p, q = roots(name, h)
        samples[str(h)] = {"principal_minus_1": p - 1.0, "parasitic_minus_1": None if q is None else q - 1.0}
    curve_h = np.geomspace(0.05, 3.0, 160)
    curve = [roots(name, h) for h in curve_h]
    declared = getattr(INTEGRATORS[name], "stability_limit", None)
    out = {"declared_stability_limit": declared, "measured_limit": limit,
           "limiting_root": "principal" if roots(name, 0.5)[1] is None else "parasitic",
           "tolerance": tol, "roots_at": samples,
           "curve": {"h": curve_h.tolist(), "principal_minus_1": [c[0] - 1 for c in curve],
                     "parasitic_minus_1": [None if c[1] is None else c[1] - 1 for c in curve]}}
    if declared is not None and limit is not None:
        out["relative_difference"] = (limit - declared) / declared if declared else limit
    if limit:
        p, q = roots(name, limit * (1 - 1e-6))
        out["principal_minus_1_at_limit"] = p - 1.0
    return out


# ============================================================================ scenes
def _perturbation(n: int) -> np.ndarray:
    return np.random.default_rng(1).normal(size=n)


class Scene:
    """A small granular scene with a known static equilibrium and its linearised matrices."""

    def __init__(self, kind: str, n_disks: int = 5, amplitude: float = 3e-4):
        self.kind, self.n, self.amplitude = kind, (1 if kind == "pressed-disk" else n_disks), amplitude

    def matrices(self, gamma: float):
        """Mass, stiffness and dashpot matrices of the small oscillations (1-D)."""
        m, k = 1.0, STIFFNESS
        if self.kind == "pressed-disk":
            return np.eye(1) * m, np.eye(1) * 2 * k, np.eye(1) * 2 * gamma * m
        n = self.n
        K = np.zeros((n, n))
        C = np.zeros((n, n))
        K[0, 0] += k
        C[0, 0] += gamma * m                     # floor contact: reduced mass m
        for i in range(1, n):                    # disk-disk contacts: reduced mass m/2
            for mat, val in ((K, k), (C, gamma * m / 2)):
                mat[i - 1, i - 1] += val
                mat[i, i] += val
                mat[i - 1, i] -= val
                mat[i, i - 1] -= val
        return np.eye(n) * m, K, C

    def stiffest_mode(self, zeta: float) -> tuple[float, float]:
        """(omega_mode / omega0, modal damping ratio) of the stiffest mode for the law's zeta."""
        gamma = 2.0 * zeta * OMEGA0
        M, K, C = self.matrices(gamma)
        w2, vecs = np.linalg.eigh(K)             # M = identity
        phi = vecs[:, -1]
        w = math.sqrt(w2[-1])
        return w / OMEGA0, float(phi @ C @ phi) / (2.0 * w)

    def build(self, name: str, zeta: float, h: float) -> tuple[Simulation, float]:
        gamma = 2.0 * zeta * OMEGA0
        law = LinearSpringDashpot(stiffness=STIFFNESS, damping=gamma, friction=0.0)
        disk = Disk(diameter=1.0, mass=1.0)
        pert = _perturbation(self.n) * self.amplitude
        if self.kind == "pressed-disk":
            d0 = 1e-3
            sim = Simulation(law=law, integrator=name, gravity=(0.0, 0.0), dt=h / OMEGA0,
                             walls=[FlatWall((-0.5 + d0, -5.0), (-0.5 + d0, 5.0), name="left"),
                                    FlatWall((0.5 - d0, -5.0), (0.5 - d0, 5.0), name="right")])
            sim.add_grains(disk, positions=[[0.0, 0.0]])
            velocity = np.array([[pert[0]], [0.0]])
        else:
            g = 9.81
            sim = Simulation(law=law, integrator=name, gravity=(0.0, -g), dt=h / OMEGA0,
                             walls=[FlatWall((-5.0, 0.0), (5.0, 0.0), name="floor")])
            y = [0.5 - self.n * g / STIFFNESS]
            for i in range(1, self.n):
                y.append(y[-1] + 1.0 - (self.n - i) * g / STIFFNESS)
            sim.add_grains(disk, positions=[[0.0, yi] for yi in y])
            velocity = np.vstack([np.zeros(self.n), pert])
        if sim.contact_frequency() != OMEGA0 and not math.isclose(sim.contact_frequency(), OMEGA0):
            raise RuntimeError("unexpected contact frequency")
        e_eq = sim.energies()["total"]           # at rest, at equilibrium
        sim.state.v[:2, :] = velocity
        return sim, e_eq

    def energy(self, sim: Simulation) -> float:
        """Total energy from the state: kinetic + gravity + the law's 0.5 k overlap^2 per contact.

        The same sum as ``sim.energies()["total"]`` (checked at the start and end of every probe)
        at a fraction of the cost, because the contacts are known: the two walls, or the floor
        and the neighbours in the column.
        """
        st = sim.state
        q, v = st.q, st.v
        kin = 0.5 * float(np.sum(st.mass * (v[0] ** 2 + v[1] ** 2)) + np.sum(st.inertia * v[2] ** 2))
        k = STIFFNESS
        if self.kind == "pressed-disk":
            x = float(q[0, 0])
            d = np.array([1e-3 - x, 1e-3 + x])
            return kin + 0.5 * k * float(np.sum(np.maximum(d, 0.0) ** 2))
        dist = np.hypot(np.diff(q[0]), np.diff(q[1]))
        over = np.concatenate([[0.5 - q[1, 0]], 1.0 - dist])
        pot = -float(np.sum(st.mass * (sim.gravity[0] * q[0] + sim.gravity[1] * q[1])))
        return kin + pot + 0.5 * k * float(np.sum(np.maximum(over, 0.0) ** 2))

    def probe(self, name: str, zeta: float, h: float, horizon: float = HORIZON,
              growth: float = GROWTH_X) -> dict:
        sim, e_eq = self.build(name, zeta, h)
        n_steps = math.ceil(horizon * math.pi / h)
        check = [abs(self.energy(sim) - sim.energies()["total"])]
        energies = [self.energy(sim) - e_eq]
        sim.attach(lambda s: energies.append(self.energy(s) - e_eq))
        diverged = None
        t0 = time.perf_counter()
        try:
            with warnings.catch_warnings(), np.errstate(all="ignore"):
                warnings.simplefilter("ignore", GranularWarning)
                warnings.simplefilter("ignore", RuntimeWarning)
                sim.run(steps=n_steps)
        except SimulationDiverged as err:
            diverged = str(err).split(";")[0]
        e = np.array(energies)
        e0 = e[0]
        if diverged is None and np.all(np.isfinite(sim.state.q)):
            check.append(abs(self.energy(sim) - sim.energies()["total"]))
        finite = bool(np.all(np.isfinite(e)))
        na, nb = math.ceil(WINDOW * n_steps), math.floor((1 - WINDOW) * n_steps)
        max_a = float(np.max(e[: na + 1]))
        max_b = float(np.max(e[nb:])) if e.size > nb else math.inf
        ratio = max_b / max_a if finite and diverged is None else math.inf
        unstable = (diverged is not None or not finite or ratio > 1.0 + growth
                    or float(np.nanmax(np.where(np.isfinite(e), e, np.inf))) > BLOWUP * e0)
        return {"h": h, "unstable": bool(unstable), "ratio": ratio, "diverged": diverged,
                "steps": int(sim.state.step), "evaluations": int(sim.n_evaluations),
                "energy_check": max(check) / max(abs(e_eq), 1e-300),
                "seconds": time.perf_counter() - t0}


def scene_critical(scene: Scene, name: str, zeta: float, predicted: float | None, h_min: float,
                   bisections: int, horizon: float, growth: float) -> dict:
    probes = []

    def unstable(h):
        r = scene.probe(name, zeta, h, horizon, growth)
        probes.append(r)
        return r["unstable"]

    guess = predicted if predicted and predicted > h_min else max(2 * h_min, 0.05)
    lo, hi = guess / 1.25, guess * 1.25
    while unstable(lo):
        hi = lo
        lo = lo / 1.6
        if lo < h_min:
            if unstable(h_min):
                return {"critical_h": 0.0, "upper_bound": h_min, "below_h_min": True, "probes": probes}
            lo = h_min
            break
    while hi < H_MAX and not unstable(hi):
        lo, hi = hi, min(H_MAX, hi * 1.6)
    for _ in range(bisections):
        mid = math.sqrt(lo * hi)
        if unstable(mid):
            hi = mid
        else:
            lo = mid
    return {"critical_h": math.sqrt(lo * hi), "bracket": [lo, hi], "below_h_min": False, "probes": probes}


def interpolate_map(osc: dict, zeta: float) -> float | None:
    z = np.array(osc["zeta"])
    c = np.array(osc["critical_h"])
    if zeta > z[-1] + 1e-12:
        return None
    return float(np.interp(zeta, z, c))


# ============================================================================ figure
def plot(result: dict, path: Path, quick: bool) -> None:
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    scenes = result["scenes"]
    fig, axes = plt.subplots(2, 2, figsize=(14, 10.5))
    ax = axes[0, 0]
    for name, m in result["oscillator"].items():
        colour, marker = STYLE.get(name, ("k", "x"))
        z, c = np.array(m["zeta"]), np.array(m["critical_h"])
        sel = z <= 0.5 + 1e-9
        ax.plot(z[sel], c[sel], color=colour, lw=1.6, label=name)
        below = np.array(m["below_grid"])[sel]
        if below.any():
            ax.scatter(z[sel][below], np.full(below.sum(), result["criterion"]["h_min"]), marker="v",
                       color=colour, s=25, zorder=5)
        lim = result["linear_analysis"][name]["declared_stability_limit"]
        if lim:
            ax.scatter([0], [lim], marker="*", s=140, color=colour, edgecolors="k", zorder=6)
    ax.scatter([], [], marker="*", s=140, color="w", edgecolors="k", label="declared stability_limit")
    ax.set_xlabel(r"damping ratio $\zeta$")
    ax.set_ylabel(r"critical $\omega_0\Delta t$")
    ax.set_title("damped oscillator $\\ddot x=-\\omega_0^2x-2\\zeta\\omega_0\\dot x$: largest stable "
                 "$\\omega_0\\Delta t$\n(energy growth > %g%% over %g $t_c$ = unstable)"
                 % (100 * result["criterion"]["growth_X"], result["criterion"]["horizon_tc"]), fontsize=10)
    ax.set_xlim(-0.01, 0.5)
    ax.set_ylim(0, 2.3)
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8, loc="upper right")
    sec = ax.secondary_yaxis("right", functions=(lambda y: y / np.pi, lambda y: y * np.pi))
    sec.set_ylabel(r"$\Delta t / t_c$,  $t_c = \pi/\omega_0$")

    ax = axes[0, 1]
    for name, la in result["linear_analysis"].items():
        colour, _ = STYLE.get(name, ("k", "x"))
        hh = np.array(la["curve"]["h"])
        p = np.array(la["curve"]["principal_minus_1"])
        ax.plot(hh, p, color=colour, lw=1.6, label=f"{name} principal")
        q = la["curve"]["parasitic_minus_1"]
        if q[0] is not None:
            ax.plot(hh, np.array(q, float), color=colour, lw=1.2, ls="--", label=f"{name} parasitic")
        if la["measured_limit"]:
            ax.axvline(la["measured_limit"], color=colour, lw=0.6, ls=":")
    ax.set_xscale("log")
    ax.set_yscale("symlog", linthresh=1e-6)
    ax.set_ylim(-1.2, 10)
    ax.axhline(0, color="k", lw=0.8)
    ax.set_xlabel(r"$\omega\Delta t$ (undamped)")
    ax.set_ylabel(r"$|\lambda| - 1$ per step (symlog)")
    ax.set_title("roots of the measured one-step matrix, undamped oscillator\n"
                 "(> 0: growth; dotted: measured limit)", fontsize=10)
    ax.grid(alpha=0.3)
    ax.legend(fontsize=7, ncol=2, loc="upper left")

    for ax, key in zip(axes[1], ("pressed-disk", "column")):
        if key not in scenes:
            ax.set_visible(False)
            continue
        sc = scenes[key]
        for name, rows in sc["integrators"].items():
            colour, marker = STYLE.get(name, ("k", "x"))
            z = np.array([r["zeta"] for r in rows])
            c = np.array([r["critical_h"] for r in rows])
            pr = np.array([np.nan if r["predicted_h"] is None else r["predicted_h"] for r in rows])
            ax.plot(z, c, marker=marker, color=colour, lw=1.2, ms=6, label=name)
            ax.plot(z, pr, color=colour, lw=0.9, ls=":", alpha=0.9)
            below = np.array([r["below_h_min"] for r in rows])
            if below.any():
                ax.scatter(z[below], np.full(below.sum(), result["criterion"]["h_min"]), marker="v",
                           color=colour, s=40, zorder=5)
        ax.plot([], [], "k:", label="predicted from the oscillator map")
        ax.set_xlabel(r"damping ratio of the law $\zeta=\gamma_n/(2\omega_0)$ (binary collision)")
        ax.set_ylabel(r"critical $\omega_0\Delta t$,  $\omega_0=$ sim.contact_frequency()")
        ax.set_title(f"Simulation: {sc['description']}\n(stiffest mode {sc['omega_mode_over_omega0']:.3f} "
                     f"$\\omega_0$, its damping ratio {sc['modal_damping_per_zeta']:.2f} $\\zeta$)", fontsize=10)
        ax.set_ylim(0, 2.8)
        ax.set_xlim(-0.01, 0.52)
        ax.grid(alpha=0.3)
        ax.legend(fontsize=7.5, loc="upper right", ncol=2)
        sec = ax.secondary_yaxis("right", functions=(lambda y: y / np.pi, lambda y: y * np.pi))
        sec.set_ylabel(r"$\Delta t / t_c$")
    fig.suptitle("Stability limits of the registered integrators" + (" (quick)" if quick else ""), fontsize=12)
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=110)
    plt.close(fig)


# ============================================================================ main

def main(argv=None) -> dict:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--quick", action="store_true", help="coarse grids, pressed disk only (well under 30 s)")
    ap.add_argument("--growth", type=float, default=GROWTH_X, help="X: allowed late/early energy growth (0.10)")
    ap.add_argument("--horizon", type=float, default=HORIZON, help="run length in contact times (50)")
    ap.add_argument("--integrators", default=None, help="comma-separated subset of the registry")
    ap.add_argument("--out", type=Path, default=None)
    ap.add_argument("--figure", type=Path, default=None)
    ap.add_argument("--replot", action="store_true", help="only redraw the figure from the existing JSON")
    args = ap.parse_args(argv)
    names = list(INTEGRATORS) if args.integrators is None else args.integrators.split(",")
    suffix = "_quick" if args.quick else ""
    out = args.out or HERE / "results" / f"stability{suffix}.json"
    fig_path = args.figure or HERE / "figures" / f"stability_map{suffix}.png"
    if args.replot:
        result = json.loads(out.read_text())
        plot(result, fig_path, result["quick"])
        print(f"redrew {fig_path} from {out}")
        return result
    if args.quick:
        h_min, ratio, refine = 0.05, 1.12, 5
        zetas = [0.0, 0.01, 0.05, 0.1, 0.2, 0.3, 0.5, 0.7, 1.0]
        scene_kinds, scene_zetas, bisections = ["pressed-disk"], [0.0, 0.2], 3
    else:
        h_min, ratio, refine = 0.01, 1.02, 12
        zetas = sorted(set(np.round(np.r_[[0.0, 0.0025, 0.005, 0.0075, 0.01, 0.015, 0.02, 0.03, 0.04],
                                          np.arange(0.05, 1.0001, 0.025)], 6).tolist()))
        scene_kinds, scene_zetas, bisections = ["pressed-disk", "column"], [0.0, 0.05, 0.1, 0.2, 0.3, 0.5], 8
    h_grid = np.exp(np.arange(math.log(h_min), math.log(H_MAX) + 1e-9, math.log(ratio)))
    start = time.perf_counter()

    linear = {}
    for name in names:
        linear[name] = linear_analysis(name)
    print(f"linear analysis done ({time.perf_counter() - start:.1f} s)", flush=True)
    osc = {}
    for name in names:
        osc[name] = oscillator_map(name, zetas, h_grid, refine, args.horizon, args.growth)
        print(f"oscillator map {name:17s} done ({time.perf_counter() - start:.1f} s)", flush=True)

    descriptions = {"pressed-disk": "one disk pressed between two flat walls",
                    "column": "a column of 5 disks on a floor under gravity"}
    scenes = {}
    for kind in scene_kinds:
        scene = Scene(kind)
        w_ratio, zeta_mode_1 = scene.stiffest_mode(1.0)
        sc = {"description": descriptions[kind], "omega_mode_over_omega0": w_ratio,
              "modal_damping_per_zeta": zeta_mode_1, "integrators": {}}
        for name in names:
            rows = []
            for zeta in scene_zetas:
                zm = zeta_mode_1 * zeta
                h_osc = interpolate_map(osc[name], zm)
                predicted = None if h_osc is None else h_osc / w_ratio
                r = scene_critical(scene, name, zeta, predicted, h_min, bisections, args.horizon, args.growth)
                r.update(zeta=zeta, zeta_mode=zm, predicted_h=predicted,
                         critical_dt_over_tc=r["critical_h"] / math.pi,
                         seconds=sum(p["seconds"] for p in r["probes"]))
                rows.append(r)
            sc["integrators"][name] = rows
            print(f"scene {kind:12s} {name:17s} done ({time.perf_counter() - start:.1f} s)", flush=True)
        scenes[kind] = sc
    elapsed = time.perf_counter() - start

    def at(m, z):
        zz = np.array(m["zeta"])
        i = int(np.argmin(np.abs(zz - z)))
        return m["critical_h"][i] if abs(zz[i] - z) < 1e-9 else None

    summary = {}
    for name in names:
        s = {"declared_stability_limit": linear[name]["declared_stability_limit"],
             "linear_analysis_limit": linear[name]["measured_limit"],
             "oscillator_h_zeta_0": at(osc[name], 0.0), "oscillator_h_zeta_0.02": at(osc[name], 0.02),
             "oscillator_h_zeta_0.1": at(osc[name], 0.1), "oscillator_h_zeta_0.2": at(osc[name], 0.2),
             "oscillator_h_zeta_0.5": at(osc[name], 0.5)}
        for kind, sc in scenes.items():
            for r in sc["integrators"][name]:
                s[f"{kind}_h_zeta_{r['zeta']:g}"] = r["critical_h"]
        summary[name] = s

    result = {
        "about": ("Largest stable omega0*dt of each registered integrator versus damping: damped oscillators, "
                  "the eigenvalues of each implementation's one-step matrix, and two granular scenes."),
        "command": "python benchmarks/stability.py" + (" --quick" if args.quick else ""),
        "granular_version": granular.__version__, "git_commit": _git_commit(HERE),
        "python": platform.python_version(), "numpy": np.__version__, "machine": platform.machine(),
        "time": time.strftime("%Y-%m-%dT%H:%M:%S"), "elapsed_seconds": elapsed, "quick": args.quick,
        "criterion": {
            "horizon_tc": args.horizon, "growth_X": args.growth, "blowup_factor": BLOWUP, "window": WINDOW,
            "h_min": h_min, "h_max": H_MAX, "grid_ratio": ratio, "refine_bisections": refine,
            "scene_bisections": bisections,
            "definition": (f"run {args.horizon:g} t_c (t_c = pi/omega0, ceil({args.horizon:g} pi / h) steps); E' = "
                           "perturbation energy; A, B = max E' over the first / last fifth; unstable if "
                           f"B > (1 + {args.growth:g}) A, or E' > {BLOWUP:g} E'(0), or non-finite, or "
                           "SimulationDiverged"),
            "gear_start": "initialize() with d^k x/dt^k = c_k omega^k, c = " + str(SEED_COEFFS[:3]),
            "oscillator_start": "x = 1, v = 0.6 omega"},
        "summary": summary,
        "linear_analysis": linear,
        "oscillator": osc,
        "scenes": scenes,
    }
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(json.dumps(result, indent=1))
    plot(result, fig_path, args.quick)
    print("\ncritical omega0*dt  (declared | linear analysis | oscillator zeta=0, 0.2 | scenes zeta=0, 0.2)")
    for name in names:
        s = summary[name]
        fmt = lambda x: "  none" if x is None else f"{x:6.4f}"
        sc = "  ".join(f"{k}: {fmt(s.get(f'{k}_h_zeta_0'))} {fmt(s.get(f'{k}_h_zeta_0.2'))}" for k in scenes)
        print(f"  {name:17s} {fmt(s['declared_stability_limit'])} | {fmt(s['linear_analysis_limit'])} | "
              f"{fmt(s['oscillator_h_zeta_0'])} {fmt(s['oscillator_h_zeta_0.2'])} | {sc}")
    print(f"wrote {out} and {fig_path} in {elapsed:.1f} s")
    return result


if __name__ == "__main__":
    main()
