"""Where a step of the pour goes, on 1 and 2 threads: the neighbour grid, the rest of the list build, the seam
tables, the force pass and the integration, each timed alone on states of the pour.

``threads_compare.py --scenes pour`` times whole segments; this script splits them. The pour of
:mod:`lammps_scenes` (``--steps`` steps from the initial arrays) is stopped at ``--snapshots`` evenly
spaced points, and on each state every phase is timed alone, ``--calls`` calls, at one thread (the serial engine's kernels) and at two (the
threaded engine's), with Numba's thread count set around each call:

* ``grid``: the sites' cell grid: :func:`granular.engine.kernels._grid` (1 thread), the threaded
  :func:`granular.engine.grid.site_grid` (2 threads);
* ``build``: the whole neighbour build: :func:`granular.engine.kernels.build_lists` (1 thread, what
  ``threads=1`` runs), :func:`granular.engine.parallel.build_lists` (2 threads), grid included;
* ``seam``: :func:`granular.engine.parallel.seam_tables` for two chunks (only the threaded engine makes
  them; timed at 2 threads, and at 1 for reference);
* ``build_parallel_1`` (beside the phases): :func:`granular.engine.parallel.build_lists` at one thread, to
  compare with the serial build on the same state (the serial build shares its algorithm);
* ``force``: the contact loop, ``loop.forces`` (1 thread) and ``loop.threaded_forces`` (2 threads);
* ``integration``: a velocity-Verlet step boundary without forces: ``_accelerate`` (second half kick),
  ``kick_drift``, ``place_sites`` serially (1 thread), the fused :func:`granular.engine.parallel.close_and_open`
  (2 threads; the threaded driver's usual boundary).

Each phase's time is the median of its calls (the minimum beside it). The same pour also runs on two
threads beside it (a second simulation, the segments alternated; the states are checked to be the same
bits), each segment timed whole. Between two snapshots the engine's own count of neighbour builds is
read, so a segment's model is ``builds x (build + seam) + steps x (force + integration)`` per thread
count, phase by phase, and ``measured_minus_model`` what the phases alone do not explain: the driver's
remaining work (the checks, the calls) and, on two threads, the synchronisation of the regions as the
driver meets them. The machine
probe of ``threads_compare.py`` (:func:`core_probe`) runs before each snapshot's timings: a probe well
below 2 means another job held a core, and every two-thread time of that snapshot is inflated.

    python benchmarks/threads_phases.py --sizes 16000,64000 --out benchmarks/results/threads_phases_s17.json
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import sys
import time
from pathlib import Path

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE))
sys.path.insert(0, str(HERE.parent))

from granular.io import portable_command  # noqa: E402

import numpy as np  # noqa: E402

PHASES = ("grid", "build", "seam", "force", "integration")


def _timed(fn, calls: int, setup=None) -> dict:
    ts = []
    for _ in range(calls):
        if setup is not None:
            setup()
        t0 = time.perf_counter()
        fn()
        ts.append(time.perf_counter() - t0)
    return {"median": statistics.median(ts), "min": min(ts)}


def phases(sim, calls: int, threads: int = 2) -> dict:
    """Every phase of :data:`PHASES` on ``sim``'s state at 1 and ``threads`` threads: ``{threads: {phase: {median,
    min}}}`` (seconds), plus ``seam_1`` (the seam tables at one thread)."""
    import numba

    from granular.engine import kernels as K
    from granular.engine import parallel as P
    from granular.engine.loop_builder import with_threads
    try:
        from granular.engine.grid import site_grid
        parts = (threads,)
    except ImportError:                             # (a tree before the threaded grid: its build's grid is serial)
        def site_grid(x, cell, box, parts):
            n = x.shape[0]
            return K._grid(x, n, cell, 4 * n + 64) if box is None else K._pgrid(x, n, cell, 16 * n + 64, box)
        parts = ()
    c = sim.engine_choice.compiled
    start, J, H = c.lists
    nb = sim.state.n_bodies
    ns = c.sb.shape[0]
    skin = float(sim.skin)
    dt = float(sim.dt)
    box = c.box
    q0 = np.ascontiguousarray(c.order.bodies(sim.state.q).T)
    v0 = np.ascontiguousarray(c.order.bodies(sim.state.v).T)
    q, v = q0.copy(), v0.copy()
    x = c.x.copy()
    K.site_positions(q, c.sb, c.off, c.rigid, x)
    z0 = x.copy()
    a = np.zeros((nb, 3))
    cell = 2.0 * float(c.rad.max()) + skin
    rec = (np.empty((0, K.N_RECORD)), np.empty(0, np.int64), np.empty(0, np.int64))
    law = (c.E, c.er, c.e_wall, c.fA, c.fE, c.f_wall, c.WK, c.lc, c.lp, c.smat, c.wmat, c.tab, c.roll, dt)
    Hn = np.zeros_like(H)
    F = np.zeros((nb, 3))
    loop = with_threads(c.loop)
    tables = P.seam_tables(start, J, c.sb, nb, threads, x, c.rad, c.E, c.er, c.fA, c.fE, box)
    scratch = P.force_scratch(tables)
    bstart, grouped = P.body_sites(c.sb, nb)
    qf, vf, af = q.reshape(3 * nb), v.reshape(3 * nb), a.reshape(3 * nb)
    half = 0.5 * dt

    def restore():
        q[:] = q0
        v[:] = v0

    def serial_boundary():
        K._accelerate(F, c.inv, c.grav, a, v, half, True)
        K.kick_drift(af, vf, qf, half, dt)
        if box is not None:
            K.wrap_bodies(q, box)
        K.place_sites(q, c.sb, c.off, c.rigid, x, z0, box)

    jobs = {
        1: {"grid": lambda: K._grid(x, ns, cell, 4 * ns + 64) if box is None else K._pgrid(x, ns, cell, 16 * ns + 64,
                                                                                            box),
            "build": lambda: K.build_lists(x, c.rad, c.sb, c.fixed, c.any_fixed, skin, c.E, c.er, c.fA, c.fE, start, J,
                                           H, box),
            "force": lambda: c.loop.forces(q, v, x, c.sb, c.rad, c.mass, start, J, H, Hn, *law, F, False, *rec, box),
            "integration": serial_boundary},
        threads: {"grid": lambda: site_grid(x, cell, box, threads),
                  "build": lambda: P.build_lists(x, c.rad, c.sb, c.fixed, c.any_fixed, skin, c.E, c.er, c.fA, c.fE,
                                                 start, J, H, box, *parts),
                  "seam": lambda: P.seam_tables(start, J, c.sb, nb, threads, x, c.rad, c.E, c.er, c.fA, c.fE, box),
                  "force": lambda: loop.threaded_forces(q, v, x, c.sb, c.rad, c.mass, start, J, H, Hn, *law, False,
                                                        *rec, tables, scratch, box),
                  "integration": lambda: P.close_and_open(scratch[0][:nb], c.inv, c.grav, a, v, q, af, vf, qf, half,
                                                          dt, bstart, c.sb, c.off, c.rigid, x, z0, tables[1], box)}}
    old = numba.get_num_threads()
    out = {}
    try:
        for th in (1, threads):
            numba.set_num_threads(th)
            res = {}
            for name, fn in jobs[th].items():
                fn()                                   # (compiled or loaded before it is timed)
                res[name] = _timed(fn, calls, restore if name == "integration" else None)
            if th == 1:
                res["seam"] = {"median": 0.0, "min": 0.0}
                res["seam_1"] = _timed(lambda: P.seam_tables(start, J, c.sb, nb, threads, x, c.rad, c.E, c.er, c.fA,
                                                             c.fE, box), calls)
                res["build_parallel_1"] = _timed(lambda: P.build_lists(x, c.rad, c.sb, c.fixed, c.any_fixed, skin, c.E,
                                                                       c.er, c.fA, c.fE, start, J, H, box,
                                                                       *((1,) if parts else ())), calls)
            out[th] = res
    finally:
        numba.set_num_threads(old)
    if not grouped:
        out["note"] = "sites not grouped by body: close_and_open is not what the driver runs"
    return out


def main(argv=None) -> dict:
    os.environ.setdefault("GRANULAR_MALLOC_TUNING", "1")
    os.environ.setdefault("GRANULAR_ENGINE", "compiled")
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--sizes", default="16000,64000")
    ap.add_argument("--steps", type=int, default=10_000, help="steps of the pour (default %(default)s: 2.0 time units)")
    ap.add_argument("--snapshots", type=int, default=4, help="states timed, evenly spaced (default %(default)s)")
    ap.add_argument("--calls", type=int, default=15, help="calls per phase (default %(default)s)")
    ap.add_argument("--threads", type=int, default=2)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--note", default="", help="a note kept in the record (e.g. the machine's state)")
    ap.add_argument("--out", type=Path, default=HERE / "results" / "threads_phases.json")
    a = ap.parse_args(argv)

    from lammps_scenes import GranularRunner, make_scene
    from threads_compare import core_probe

    from granular.engine import parallel as P
    from granular.io import git_commit
    from granular.warmup import compile_kernels
    P.configure_openmp()
    compile_kernels()
    compile_kernels(parallel=True)
    res = {"description": __doc__.split("\n\n")[0],
           "command": "python benchmarks/threads_phases.py " + portable_command(
               argv if argv is not None else sys.argv[1:], HERE.parent),
           "time": time.strftime("%Y-%m-%dT%H:%M:%S"), "git_commit": git_commit(), "note": a.note,
           "cores": os.cpu_count(), "load_average_at_start": list(os.getloadavg()), "cases": {}}
    for n in [int(s) for s in a.sizes.split(",") if s.strip()]:
        scene = make_scene("pour", n, seed=a.seed)
        sims = {}
        for th in (1, a.threads):                    # the same pour on 1 and on 2 threads: the same bits
            sims[th] = GranularRunner(scene).sim
            sims[th].engine = "compiled"
            sims[th].threads = th
            sims[th].adapt_threads = False         # (the contention guard off: 2 threads stay 2)
            sims[th].run(steps=1)
        sim = sims[1]
        seg = a.steps // a.snapshots
        snaps = []
        for k in range(a.snapshots):
            b0 = sim.engine_report()["neighbour_builds"]
            wall = {}
            for th in ((1, a.threads) if k % 2 == 0 else (a.threads, 1)):     # (alternated)
                t0 = time.perf_counter()
                sims[th].run(steps=seg)
                wall[str(th)] = time.perf_counter() - t0
            builds = sim.engine_report()["neighbour_builds"] - b0
            if not np.array_equal(sims[1].state.q, sims[a.threads].state.q):
                raise RuntimeError("the 1- and 2-thread runs differ: the threaded kernels are not the serial bits")
            probe = core_probe(a.threads)
            ph = phases(sim, a.calls, a.threads)
            snaps.append({"step": sim.state.step, "segment_steps": seg, "segment_builds": builds,
                          "segment_seconds": wall, "core_probe": probe,
                          "rows": int(sim.engine_choice.compiled.lists[0][-1]),
                          "seconds": {str(th): v for th, v in ph.items()}})
            p1, p2 = ph[1], ph[a.threads]
            print(f"N={n} step {sim.state.step}: {builds} builds in {seg} steps, probe {probe:.2f}; "
                  + "; ".join(f"{name} {p1[name]['median'] * 1e6:.0f} / {p2[name]['median'] * 1e6:.0f} us"
                              for name in PHASES), flush=True)
            print(f"    build on 1 thread: kernels.build_lists {p1['build']['median'] * 1e6:.0f} us, "
                  f"parallel.build_lists {p1['build_parallel_1']['median'] * 1e6:.0f} us (medians)", flush=True)
        model = {}
        for th in ("1", str(a.threads)):
            m = {name: 0.0 for name in PHASES}
            for s in snaps:
                sec = s["seconds"][th]
                for name in ("grid", "build", "seam"):
                    m[name] += s["segment_builds"] * sec[name]["median"]
                for name in ("force", "integration"):
                    m[name] += s["segment_steps"] * sec[name]["median"]
            m["build_without_grid"] = m["build"] - m["grid"]
            m["total"] = m["build"] + m["seam"] + m["force"] + m["integration"]
            m["measured"] = sum(s["segment_seconds"][th] for s in snaps)
            m["measured_minus_model"] = m["measured"] - m["total"]    # (the driver, the regions' synchronisation)
            m["shares"] = {name: m[name] / m["total"] for name in ("grid", "build_without_grid", "seam", "force",
                                                                   "integration")}
            model[th] = m
        model["speedup"] = model["1"]["total"] / model[str(a.threads)]["total"]
        model["speedup_by_phase"] = {name: (model["1"][name] / model[str(a.threads)][name]
                                            if model[str(a.threads)][name] else None) for name in PHASES}
        model["measured_speedup"] = model["1"]["measured"] / model[str(a.threads)]["measured"]
        res["cases"][f"pour/{n}"] = {"n_sites": n, "steps": seg * a.snapshots, "snapshots": snaps,
                                     "model_seconds_per_segment": model}
        print(f"N={n}: model of a {seg * a.snapshots}-step segment (medians x counts): "
              + ", ".join(f"{th} thread(s) {model[th]['total']:.2f} s (measured {model[th]['measured']:.2f} s)"
                          for th in ("1", str(a.threads)))
              + f", speedup {model['speedup']:.2f} (measured {model['measured_speedup']:.2f}); by phase "
              + ", ".join(f"{k} {v:.2f}" for k, v in model["speedup_by_phase"].items() if v), flush=True)
        a.out.parent.mkdir(parents=True, exist_ok=True)
        a.out.write_text(json.dumps(res, indent=1))
    print(f"wrote {a.out}")
    return res


if __name__ == "__main__":
    main()
