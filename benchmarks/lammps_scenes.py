"""The scenes of ``benchmarks/lammps_compare.py``, built identically in ``granular`` and in LAMMPS.

Two scenes, both a dense 2-D pile settling under gravity in a box with flat walls (floor,
left, right), linear spring-dashpot normal force with a tangential history spring and
Coulomb friction (``granular.LinearSpringDashpot`` = LAMMPS ``gran/hooke/history``):

``disks``
    monodisperse disks, diameter 1, mass 1, on a triangular lattice with small random gaps.
``pour``
    the disks of ``disks`` (same box, same N), dropped instead of settled: a loose square lattice
    (pitch 1.5 d, about 48 rows) just above the floor, each disk with a random velocity of up to
    0.5 sqrt(g d) per component, so that grains collide in flight, land and pile up while the
    timed steps run. Neighbour lists are rebuilt every few steps (falling grains leave their
    skin quickly), and contacts form as the pile grows: the cost of list builds and of a changing
    contact set, which a settled pile hides. Timed from the initial state: every timed segment of
    both codes starts again from the same arrays (``settle`` 0).
``dimers``
    rigid dimers: two disks of diameter 1 whose centres are 0.6 apart, total mass 2 (1 per
    disk), laid as horizontal bricks with small random gaps and tilts. LAMMPS needs
    ``fix rigid/small molecule`` and ``neigh_modify exclude molecule/intra all``; the moment
    of inertia that LAMMPS would compute (point masses plus 0.4 m r^2 per sphere) is
    replaced, through the fix's ``infile``, by granular's exact value for the union of the
    two disks, so both codes integrate the same body.

:func:`make_scene` returns the initial state as plain arrays (the same arrays for both
codes); :class:`GranularRunner` and :class:`LammpsRunner` build the scene in each code and
expose the same three methods: ``run(steps)``, ``observe()`` (cheap physical summaries used
as a sanity check that the two scenes are the same) and ``info()``.
"""

from __future__ import annotations

import ctypes
import math
import os
import re
import tempfile
from dataclasses import asdict, dataclass, field

import numpy as np

__all__ = ["Params", "DT", "SETTLE_TIME", "FROM_START", "Scene", "make_scene", "GranularRunner", "LammpsRunner", "observables",
           "load_lammps", "input_script", "add_common_arguments"]


@dataclass(frozen=True)
class Params:
    """Contact and scene parameters shared by both codes (LAMMPS ``units lj``)."""

    kn: float = 1e5            # normal stiffness [force/length]   (LAMMPS Kn, hooke: force/distance)
    kt: float = 2.0 / 7.0 * 1e5  # tangential stiffness [force/length] (LAMMPS Kt)
    gamma_n: float = 20.0      # normal damping [1/time], multiplied by the reduced mass (LAMMPS gamma_n)
    gamma_t: float = 10.0      # tangential damping [1/time], times the reduced mass (LAMMPS gamma_t)
    mu: float = 0.5            # Coulomb friction (LAMMPS xmu); dampflag = 1
    gravity: float = 9.81
    skin: float = 0.25         # neighbour skin (LAMMPS ``neighbor 0.25 bin``; granular ``skin``)
    diameter: float = 1.0
    site_mass: float = 1.0     # mass of a disk, and of each disk of a dimer
    elongation: float = 0.6    # dimer: distance between the two centres
    gap: float = 0.01          # lattice gap between neighbouring grains
    jitter: float = 0.002      # random displacement amplitude (uniform +-jitter per coordinate)
    rows: int = 32             # rows of the initial lattice, whatever N: the pile is a layer of the
    #                            same depth at every N (wider for more grains), so that it settles in
    #                            the same time and the timed steps see the same contact density
    tilt: float = 0.01         # dimers: random tilt amplitude [rad]
    pour_pitch: float = 1.5    # pour: lattice pitch [d]
    pour_speed: float = 0.5    # pour: random velocity amplitude per component [sqrt(g d)]


DT = {"disks": 2e-4, "dimers": 1e-4, "pour": 2e-4}   # ~ t_c/50 (disk on a wall: t_c = pi/sqrt(kn/m) ~ 0.01)
# settling before timing [time units]: the 32-row layer has landed, stopped bouncing and reached
# its final coordination (about 3.8 contacts per disk, 1.9 per dimer site) by then, at every N
SETTLE_TIME = {"disks": 1.5, "dimers": 2.0, "pour": 0.0}
#: scenes timed from their initial state, every segment afresh (the pour: its cost changes as it lands)
FROM_START = {"pour"}


@dataclass
class Scene:
    """The initial state, the box and the constants of one scene (the same arrays for both codes)."""

    name: str
    n_sites: int
    n_bodies: int
    dt: float
    width: float
    height: float
    body_xy: np.ndarray        # (nb, 2) centres of mass
    angle: np.ndarray          # (nb,)
    site_xy: np.ndarray        # (ns, 2) site centres; body b owns sites [b*m, (b+1)*m)
    site_body: np.ndarray      # (ns,)
    sites_per_body: int
    body_mass: float
    body_inertia: float
    params: Params = field(default_factory=Params)
    body_v: np.ndarray | None = None   # (nb, 2) initial velocities (None: at rest)

    @property
    def grain(self) -> str:
        """``"disk"`` or ``"dimer"``: what a body is."""
        return "dimer" if self.name == "dimers" else "disk"

    def summary(self) -> dict:
        return {"scene": self.name, "sites": self.n_sites, "bodies": self.n_bodies, "dt": self.dt,
                "box": [self.width, self.height], "body_mass": self.body_mass,
                "body_inertia": self.body_inertia, "params": asdict(self.params)}


def _dimer_inertia(p: Params) -> float:
    from granular import Dimer
    return float(Dimer(elongation=p.elongation, diameter=p.diameter, mass=2 * p.site_mass).inertia)


def make_scene(name: str, n_sites: int, seed: int = 0, params: Params | None = None) -> Scene:
    """Initial state of scene ``name`` ("disks" or "dimers") with ``n_sites`` disks (sites)."""
    p = params or Params()
    rng = np.random.default_rng(seed)
    d, r, gap, jit = p.diameter, p.diameter / 2, p.gap, p.jitter
    margin = gap
    if name == "disks":
        nb = int(n_sites)
        pitch = d + gap
        cols = max(4, -(-nb // p.rows))
        k = np.arange(nb)
        row, col = k // cols, k % cols
        x = r + margin + col * pitch + (row % 2) * (pitch / 2)
        y = r + margin + row * pitch * math.sqrt(3) / 2
        xy = np.column_stack([x, y]) + rng.uniform(-jit, jit, (nb, 2))
        width = d + 2 * margin + (cols - 1) * pitch + pitch / 2
        angle = np.zeros(nb)
        site_xy, site_body, m = xy.copy(), np.arange(nb), 1
        mass, inertia = p.site_mass, 0.5 * p.site_mass * r * r
    elif name == "dimers":
        nb = int(n_sites) // 2
        length = p.elongation + d
        px, py = length + gap, d + gap
        cols = max(2, -(-nb // p.rows))
        k = np.arange(nb)
        row, col = k // cols, k % cols
        x = length / 2 + margin + col * px + (row % 2) * (px / 2)
        y = r + margin + row * py
        xy = np.column_stack([x, y]) + rng.uniform(-jit, jit, (nb, 2))
        width = 2 * margin + cols * px + px / 2
        angle = rng.uniform(-p.tilt, p.tilt, nb)
        h = p.elongation / 2
        c, s = np.cos(angle), np.sin(angle)
        site_xy = np.empty((2 * nb, 2))
        site_xy[0::2, 0], site_xy[0::2, 1] = xy[:, 0] - h * c, xy[:, 1] - h * s   # granular's Dimer: offsets
        site_xy[1::2, 0], site_xy[1::2, 1] = xy[:, 0] + h * c, xy[:, 1] + h * s   # (-e/2, 0), (+e/2, 0)
        site_body, m = np.repeat(np.arange(nb), 2), 2
        mass, inertia = 2 * p.site_mass, _dimer_inertia(p)
    elif name == "pour":
        nb = int(n_sites)
        # the box of the disks scene for the same N (its 32-row pile, same width)
        cols_dense = max(4, -(-nb // p.rows))
        width = d + 2 * margin + (cols_dense - 1) * (d + gap) + (d + gap) / 2
        pitch = p.pour_pitch * d
        cols = max(2, int((width - d - 2 * margin) // pitch) + 1)
        k = np.arange(nb)
        row, col = k // cols, k % cols
        x = r + margin + col * pitch + (row % 2) * min(pitch / 2, width - d - 2 * margin - (cols - 1) * pitch)
        y = r + margin + row * pitch
        xy = np.column_stack([x, y]) + rng.uniform(-jit, jit, (nb, 2))
        angle = np.zeros(nb)
        site_xy, site_body, m = xy.copy(), np.arange(nb), 1
        mass, inertia = p.site_mass, 0.5 * p.site_mass * r * r
        body_v = rng.uniform(-1.0, 1.0, (nb, 2)) * p.pour_speed * math.sqrt(p.gravity * d)
    else:
        raise ValueError(f"unknown scene {name!r}; use 'disks', 'pour' or 'dimers'")
    top = float(site_xy[:, 1].max()) + r
    height = 1.5 * top + 5.0
    # the lattice must start without any overlap (grain-grain and grain-wall)
    from scipy.spatial import cKDTree
    pairs = cKDTree(site_xy).query_pairs(d, output_type="ndarray")
    if pairs.size:
        pairs = pairs[site_body[pairs[:, 0]] != site_body[pairs[:, 1]]]
    if pairs.size or site_xy[:, 0].min() < r or site_xy[:, 0].max() > width - r or site_xy[:, 1].min() < r:
        raise RuntimeError(f"make_scene({name!r}, {n_sites}): the initial lattice overlaps")
    return Scene(name, site_xy.shape[0], nb, DT[name], float(width), float(height), xy, angle, site_xy,
                 site_body, m, float(mass), float(inertia), p,
                 body_v=body_v if name == "pour" else None)


def observables(scene: Scene, body_xy, body_v, omega, site_xy) -> dict:
    """Cheap physical summaries, computed the same way from either code's state."""
    from scipy.spatial import cKDTree
    p = scene.params
    r = p.diameter / 2
    m, inertia = scene.body_mass, scene.body_inertia
    ke_t = 0.5 * m * float(np.sum(body_v[:, 0] ** 2 + body_v[:, 1] ** 2))
    ke_r = 0.5 * inertia * float(np.sum(omega ** 2))
    pairs = cKDTree(site_xy).query_pairs(p.diameter, output_type="ndarray")
    if pairs.size:
        keep = scene.site_body[pairs[:, 0]] != scene.site_body[pairs[:, 1]]
        if not keep.all():
            pairs = pairs[keep]
        del keep
        # (few temporaries: this runs inside the measured process, so its peak counts in the memory per site)
        d = site_xy[pairs[:, 0]]
        d -= site_xy[pairs[:, 1]]
        dist = np.hypot(d[:, 0], d[:, 1])
        del d
        max_ov = float(p.diameter - dist.min()) if dist.size else 0.0   # (= max(diameter - dist), exactly)
    else:
        max_ov = 0.0
    x, y = site_xy[:, 0], site_xy[:, 1]
    wall = int(np.sum(y < r) + np.sum(x < r) + np.sum(x > scene.width - r))
    return {"mean_height": float(np.mean(body_xy[:, 1])), "max_height": float(np.max(site_xy[:, 1]) + r),
            "kinetic_energy_per_body": (ke_t + ke_r) / scene.n_bodies,
            "translational_ke_per_body": ke_t / scene.n_bodies, "rotational_ke_per_body": ke_r / scene.n_bodies,
            "contacts_per_site": 2.0 * len(pairs) / scene.n_sites, "wall_contacts": wall,
            "max_overlap": max_ov, "mean_angle_abs": None}


# ============================================================================ granular
class GranularRunner:
    """The scene in ``granular``: Simulation + LinearSpringDashpot + FlatWall box + velocity Verlet."""

    code = "granular"

    def __init__(self, scene: Scene):
        from granular import Dimer, Disk, FlatWall, LinearSpringDashpot, Simulation
        p = scene.params
        self.scene = scene
        law = LinearSpringDashpot(stiffness=p.kn, damping=p.gamma_n, tangential_stiffness=p.kt,
                                  tangential_damping=p.gamma_t, friction=p.mu)
        w, h = scene.width, scene.height
        walls = [FlatWall((0.0, 0.0), (w, 0.0), name="floor"), FlatWall((0.0, 0.0), (0.0, h), name="left"),
                 FlatWall((w, 0.0), (w, h), name="right")]
        # the energy ledger is a diagnostic LAMMPS does not compute in this scene: off, so that both codes
        # do the same work (its own cost is measured side by side by bench_engine.py: ledger_cost)
        self.sim = sim = Simulation(law=law, integrator="velocity-verlet", walls=walls,
                                    gravity=(0.0, -p.gravity), dt=scene.dt, skin=p.skin,
                                    energy_ledger=os.environ.get("GRANULAR_BENCH_LEDGER", "0") == "1",
                                    engine=os.environ.get("GRANULAR_ENGINE", "auto"))
        if scene.grain == "disk":
            grain = Disk(diameter=p.diameter, mass=p.site_mass)
        else:
            grain = Dimer(elongation=p.elongation, diameter=p.diameter, mass=2 * p.site_mass)
        if abs(grain.mass - scene.body_mass) > 1e-12 or abs(grain.inertia - scene.body_inertia) > 1e-12:
            raise RuntimeError("granular grain and scene disagree on mass/inertia")
        sim.add_grains(grain, scene.body_xy, angles=scene.angle,
                       velocities=None if scene.body_v is None else scene.body_v)
        sim.state.update_sites()
        x, y = sim.state.site_pos
        if not np.allclose(np.column_stack([x, y]), scene.site_xy, atol=1e-12):
            raise RuntimeError("granular places the sites elsewhere than the scene")

    def run(self, steps: int) -> None:
        self.sim.run(steps=int(steps))

    def observe(self) -> dict:
        st = self.sim.state
        st.update_sites()
        # views, not copies (observables only reads): the sanity check should not raise the measured peak memory
        o = observables(self.scene, st.q[:2].T, st.v[:2].T, st.v[2], st.site_pos.T)
        if self.scene.name == "dimers":
            o["mean_angle_abs"] = float(np.mean(np.abs(np.angle(np.exp(1j * st.q[2])))))
        return o

    def info(self) -> dict:
        sim = self.sim
        return {"neighbour_builds": sim.engine_report()["neighbour_builds"], "time": sim.state.t,
                "steps": int(sim.state.step), "engine": sim.engine_report()}


# ============================================================================ LAMMPS
def input_script(scene: Scene, *, data_file: str | None = None, body_file: str | None = None,
                 runs=()) -> tuple[str, str]:
    """The LAMMPS input of ``scene``, in two parts: ``(before_atoms, after_atoms)`` (command text).

    ``before_atoms``: units ``lj``, 2-d, ``atom_style sphere``, the box; with ``data_file`` (a LAMMPS
    data file of the scene's sites, ``Atoms # sphere``) it ends with ``read_data`` and the atoms
    exist, without it it ends with ``create_box`` and the caller creates the atoms (as
    :class:`LammpsRunner` does, from ``scene.site_xy`` through the Python API; dimers also get their
    molecule ids there). ``after_atoms``: every atom's diameter and mass, ``gran/hooke/history`` with
    the scene's :class:`Params`, neighbour skin and checks, the integrator (``nve/sphere disc`` for
    disks; ``rigid/small molecule`` for dimers, whose bodies' mass and inertia are read from
    ``body_file``), gravity, the floor and side walls, ``enforce2d``, quiet thermo; then ``run N``
    for each N of ``runs``. Joined, the two parts are a complete script (``lmp -in``).

    >>> scene = make_scene("disks", 200)
    >>> before, after = input_script(scene, data_file="disks.data", runs=[10])
    >>> before.splitlines()[-1], after.splitlines()[-1]
    ('read_data disks.data', 'run 10')
    """
    p = scene.params
    dimers = scene.name == "dimers"
    if dimers and body_file is None:
        raise ValueError("input_script: the dimers scene needs body_file (fix rigid/small's infile)")
    if dimers and data_file is not None:
        raise ValueError("input_script: a data file is written for the disks scene only")
    before = ["units lj", "dimension 2", "atom_style sphere", "atom_modify map array", "boundary f f p",
              "comm_modify vel yes"]
    if dimers:
        before.append("fix mols all property/atom mol ghost yes")
    if data_file is not None:
        before.append(f"read_data {data_file}")
    else:
        before += [f"region box block 0 {scene.width!r} 0 {scene.height!r} -0.5 0.5", "create_box 1 box"]
    law = f"{p.kn!r} {p.kt!r} {p.gamma_n!r} {p.gamma_t!r} {p.mu!r} 1"
    if dimers:
        integ = f"fix integ all rigid/small molecule infile {body_file} reinit no"
    else:
        integ = "fix integ all nve/sphere disc"          # disc: I = m r^2 / 2, as granular's Disk
    # mass and diameter per atom: `set mass` writes LAMMPS' per-atom rmass directly, so a
    # disk of diameter 1 has mass 1 whatever the 3-d volume LAMMPS would use with `density`
    # (`set density` would need 6/pi for mass 1: LAMMPS takes the sphere volume even in 2d)
    after = [f"set group all diameter {p.diameter!r}", f"set group all mass {p.site_mass!r}",
             f"pair_style gran/hooke/history {law}", "pair_coeff * *", f"neighbor {p.skin!r} bin",
             "neigh_modify delay 0 every 1 check yes" + (" exclude molecule/intra all" if dimers else ""),
             f"timestep {scene.dt!r}", integ, f"fix grav all gravity {p.gravity!r} vector 0 -1 0",
             f"fix wx all wall/gran hooke/history {law} xplane 0 {scene.width!r}",
             f"fix wy all wall/gran hooke/history {law} yplane 0 NULL", "fix e2d all enforce2d",
             "thermo_style custom step atoms ke", "thermo_modify norm no", "thermo 0"]
    after += [f"run {int(n)}" for n in runs]
    return "\n".join(before) + "\n", "\n".join(after) + "\n"


def add_common_arguments(parser, *, sizes, scenes: str, repeats: int, timed_site_steps, out, help=None) -> None:
    """Add the options that ``lammps_compare.py`` and ``threads_compare.py`` share to an ``argparse`` parser.

    ``--sizes`` (comma-separated site counts, a string), ``--scenes`` (comma-separated: ``disks``,
    ``dimers``), ``--repeats`` (timed segments per configuration), ``--timed-site-steps`` (site-steps
    per timed segment: steps = max(100, this / N)), ``--settle-time`` (settling before timing, in time
    units; default :data:`SETTLE_TIME` of the scene), ``--seed`` (of :func:`make_scene`),
    ``--no-lammps`` (granular only) and ``--out`` (the JSON written). The keyword arguments are each
    script's defaults; ``help`` maps an option's name without dashes (``"sizes"``, ``"timed_site_steps"``)
    to the help text that script needs instead of the shared one.

    >>> import argparse
    >>> p = argparse.ArgumentParser()
    >>> add_common_arguments(p, sizes="1000", scenes="disks", repeats=3, timed_site_steps=1e6, out=None)
    >>> a = p.parse_args(["--repeats", "1"])
    >>> a.sizes, a.repeats, a.timed_site_steps, a.settle_time, a.no_lammps
    ('1000', 1, 1000000.0, None, False)
    """
    from pathlib import Path
    h = {"sizes": "comma-separated site counts (default %(default)s)",
         "scenes": "comma-separated: disks, dimers, pour (default %(default)s)",
         "repeats": "timed segments per configuration, alternating (default %(default)s)",
         "timed_site_steps": "site-steps per timed segment: steps = max(100, this/N) (default %(default)s)",
         "settle_time": "settling before timing, in time units (default: lammps_scenes.SETTLE_TIME, 1.5 for "
                        "disks, 2.0 for dimers); steps = time/dt",
         "seed": "seed of the scene's random gaps (lammps_scenes.make_scene)",
         "no_lammps": "granular only",
         "out": "JSON output (default %(default)s)"}
    h.update(help or {})
    parser.add_argument("--sizes", default=sizes, help=h["sizes"])
    parser.add_argument("--scenes", default=scenes, help=h["scenes"])
    parser.add_argument("--repeats", type=int, default=repeats, help=h["repeats"])
    parser.add_argument("--timed-site-steps", type=float, default=timed_site_steps, help=h["timed_site_steps"])
    parser.add_argument("--settle-time", type=float, default=None, help=h["settle_time"])
    parser.add_argument("--seed", type=int, default=0, help=h["seed"])
    parser.add_argument("--no-lammps", action="store_true", help=h["no_lammps"])
    parser.add_argument("--out", type=Path if out is not None else str, default=out, help=h["out"])


def load_lammps():
    """Import ``lammps.lammps`` from the PyPI wheel, first loading the MPICH library of ``lammps[mpi]``.

    The wheel's ``liblammps.so`` needs ``libmpi.so.12``, which the ``mpich`` wheel installs in
    ``<prefix>/lib``; the ``lmp`` launcher adds it to LD_LIBRARY_PATH, the Python module does
    not, so load it by path with RTLD_GLOBAL before importing.
    """
    try:
        from importlib import metadata
        libs = [f for f in metadata.files("mpich") or () if str(f).endswith("libmpi.so.12")]
        if libs:
            ctypes.CDLL(str(libs[0].locate()), mode=ctypes.RTLD_GLOBAL)
    except Exception:   # no mpich wheel: liblammps may still find an MPI of the system
        pass
    from lammps import lammps
    return lammps


class LammpsRunner:
    """The scene in LAMMPS (serial, one MPI rank, no OpenMP), driven through its Python module."""

    code = "lammps"

    def __init__(self, scene: Scene, lmp=None, workdir: str | None = None):
        self.scene = scene
        self.dir = workdir or tempfile.mkdtemp(prefix="lammps_compare_")
        self.log = os.path.join(self.dir, "log.lammps")
        if lmp is None:
            lmp = load_lammps()(cmdargs=["-log", self.log, "-screen", "none", "-nocite"])
        self.lmp = L = lmp
        n = scene.n_sites
        body_file = os.path.join(self.dir, "bodies.txt") if scene.name == "dimers" else None
        before, after = input_script(scene, body_file=body_file)
        L.commands_string(before)
        xyz = np.column_stack([scene.site_xy, np.zeros(n)]).ravel()
        L.create_atoms(n, list(range(1, n + 1)), [1] * n, xyz.tolist())
        if scene.name == "dimers":
            tag = L.numpy.extract_atom("id")[:n]
            mol = L.numpy.extract_atom("molecule")
            mol[:n] = (tag - 1) // 2 + 1                      # atoms 2b+1, 2b+2 form body b+1
            with open(body_file, "w") as f:                   # id mass xcm ycm zcm ixx iyy izz ixy ixz iyz
                f.write(f"{scene.n_bodies}\n")                # vxcm vycm vzcm lx ly lz ixcm iycm izcm
                izz = scene.body_inertia
                for b in range(scene.n_bodies):
                    f.write(f"{b + 1} {scene.body_mass!r} {float(scene.body_xy[b, 0])!r} {float(scene.body_xy[b, 1])!r} 0.0 "
                            f"{izz / 2!r} {izz / 2!r} {izz!r} 0 0 0 0 0 0 0 0 0 0 0 0\n")
        if scene.body_v is not None:              # (the pour: initial velocities, atom order = tag order)
            vel = L.numpy.extract_atom("v")
            tag = L.numpy.extract_atom("id")[:n]
            vel[:n, :2] = scene.body_v[tag - 1]
        L.commands_string(after)
        self.steps = 0

    def run(self, steps: int) -> None:
        self.lmp.command(f"run {int(steps)}")
        self.steps += int(steps)

    def _atoms(self):
        L, n = self.lmp, self.scene.n_sites
        nloc = L.extract_global("nlocal")
        tag = L.numpy.extract_atom("id")[:nloc]
        order = np.argsort(tag)
        x = L.numpy.extract_atom("x")[:nloc][order, :2].copy()
        v = L.numpy.extract_atom("v")[:nloc][order, :2].copy()
        w = L.numpy.extract_atom("omega")[:nloc][order, 2].copy()
        if x.shape[0] != n:
            raise RuntimeError(f"LAMMPS lost atoms: {x.shape[0]} of {n} left")
        return x, v, w

    def observe(self) -> dict:
        x, v, w = self._atoms()
        s = self.scene
        if s.grain == "disk":
            return observables(s, x, v, w, x)
        # dimers: equal masses, so the centre of mass and its velocity are the means of the two atoms;
        # fix rigid/small gives every atom of a body the body's angular velocity
        bxy = 0.5 * (x[0::2] + x[1::2])
        bv = 0.5 * (v[0::2] + v[1::2])
        o = observables(s, bxy, bv, w[0::2], x)
        d = x[1::2] - x[0::2]
        o["mean_angle_abs"] = float(np.mean(np.abs(np.arctan2(d[:, 1], d[:, 0]))))
        return o

    def memory(self) -> dict:
        """LAMMPS' own accounting (``info memory``) and the last run's per-rank allocation."""
        self.lmp.command("info memory out log")
        self.lmp.flush_buffers() if hasattr(self.lmp, "flush_buffers") else None
        out = {}
        try:
            text = open(self.log).read()
        except OSError:
            return out
        m = re.findall(r"Total dynamically allocated memory:\s*([\d.]+)\s*Mbyte", text)
        if m:
            out["lammps_dynamic_mbytes"] = float(m[-1])
        m = re.findall(r"Per MPI rank memory allocation \(min/avg/max\) = [\d.]+ \| ([\d.]+) \|", text)
        if m:
            out["lammps_per_rank_mbytes"] = float(m[-1])
        m = re.findall(r"Neighbor list builds = (\d+)", text)
        if m:
            out["neighbour_builds_last_run"] = int(m[-1])
        return out

    def info(self) -> dict:
        L = self.lmp
        return {"version": L.version(), "steps": self.steps, "time": self.steps * self.scene.dt,
                **self.memory()}
