"""What a site and a candidate row cost in the compiled contact loop: the fit behind the threads' chunk weights.

:func:`granular.engine.parallel.seam_tables` cuts the sites into one chunk per thread so that the
chunks take equal time, weighing a site :data:`~granular.engine.parallel.SITE_COST`, a row that
touches :data:`~granular.engine.parallel.TOUCH_COST` and a row that does not 1. This benchmark
measures those costs on the pile of :mod:`lammps_scenes` after ``--settle-time`` (0.5, 2 500 steps
for disks: still settling, see below; ``threads_compare.py`` times the pile after 1.5):

1. the serial contact loop :func:`granular.engine.loop.contact_rows` (the engine's generated copy) is timed on ``--ranges`` equal
   ranges of sites (the minimum over ``--batches`` single calls; the force buffer is not zeroed in
   between, so only the loop is timed). The loop updates the contact memory in place, so before
   every call the memory is restored from a copy (outside the timer): repeated calls on one state
   would otherwise keep stretching the tangential springs, and the ranges timed last would find
   more sliding contacts than the first (a drift of tens of percent over a few hundred calls);
2. each range's sites, rows that do not touch and rows that touch (site-site and wall rows
   alike) are counted, and the times are fitted by least squares,
   :math:`t = c_s n_\\mathrm{sites} + c_0 n_\\mathrm{clean} + c_1 n_\\mathrm{touch}`;
3. the two chunks of the engine's own cut (the weights in use) are timed the same way: their
   ratio is the balance the threads get;
4. the whole loop, serially, and the threaded one (:func:`granular.engine.loop.threaded_forces` on two
   threads, the engine's tables): their ratio is the contact loop's own scaling, to hold against
   the larger chunk's time (what two perfectly parallel threads would take).

In a settling pile the two halves differ: the bottom is dense (a third of its rows touch), the top
still falls (2 % touch), so a weight that is wrong by a factor shows as chunks of unequal time, and
the fit can tell the three costs apart. In the settled pile (``--settle-time 1.5``) sites, rows and
touching rows are in the same proportion everywhere: the fit is then ill-posed (it may give a
negative cost), and only the chunks' balance means something.
Writes ``benchmarks/results/chunk_costs.json`` (``--out``)::

    python benchmarks/chunk_costs.py --sizes 16000,64000
    python benchmarks/chunk_costs.py --sizes 16000,64000,256000 --settle-time 1.5 \
        --out benchmarks/results/chunk_costs_settled.json
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE))
sys.path.insert(0, str(HERE.parent))

from granular.io import portable_command  # noqa: E402

import numpy as np  # noqa: E402


def row_kinds(start, J, x, rad, E, er, fA, fE):
    """Per row of the candidate list: its site, and whether it is a site-site row, touching, a wall row."""
    from granular.engine.kernels import closest_point
    ns, ne = x.shape[0], E.shape[0]
    n = int(start[-1])
    site = np.repeat(np.arange(ns), np.diff(start))
    j = J[:n].astype(np.int64)
    pair = j < ns
    px = np.empty((n, 2))
    rj = np.zeros(n)
    px[pair], rj[pair] = x[j[pair]], rad[j[pair]]
    sph = (j >= ns) & (j < ns + ne)
    px[sph], rj[sph] = E[j[sph] - ns], er[j[sph] - ns]
    for r in np.flatnonzero(j >= ns + ne):       # (flat walls: few rows)
        f = j[r] - ns - ne
        i = site[r]
        px[r] = closest_point(x[i, 0], x[i, 1], fA[f, 0], fA[f, 1], fE[f, 0], fE[f, 1])
    d2 = ((px - x[site]) ** 2).sum(axis=1)
    touch = d2 < (rad[site] + rj) ** 2
    return site, pair, touch, ~pair


def main(argv=None) -> dict:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--sizes", default="16000,64000")
    ap.add_argument("--scene", default="disks")
    ap.add_argument("--ranges", type=int, default=32)
    ap.add_argument("--batches", type=int, default=25, help="timed calls per range; the minimum is used (25)")
    ap.add_argument("--settle-time", type=float, default=0.5, help="time units of settling before the timing (0.5)")
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--out", default=str(HERE / "results" / "chunk_costs.json"))
    args = ap.parse_args(argv)

    from lammps_scenes import DT, GranularRunner, make_scene

    from granular.engine import kernels as K
    from granular.engine import parallel as P
    from granular.engine.loop_builder import with_threads
    P.configure_openmp()                  # (as the engine does before its first threaded run)
    result = {"command": "python benchmarks/chunk_costs.py " + portable_command(sys.argv[1:] if argv is None else argv,
                                                                                   HERE.parent),
              "settle_time": args.settle_time,
              "weights_in_use": {"site": P.SITE_COST, "touching_row": P.TOUCH_COST, "clean_row": 1}, "cases": {}}
    for n in [int(float(s)) for s in args.sizes.split(",")]:
        scene = make_scene(args.scene, n, seed=args.seed)
        sim = GranularRunner(scene).sim
        sim.engine, sim.threads = "compiled", 1
        sim.run(steps=max(1, int(round(args.settle_time / DT[args.scene]))))
        c = sim.engine_choice.compiled
        q = np.ascontiguousarray(c.order.bodies(sim.state.q).T)
        v = np.ascontiguousarray(c.order.bodies(sim.state.v).T)
        K.site_positions(q, c.sb, c.off, c.rigid, c.x)
        start, J, H = c.lists
        H = H.copy()                                 # (the loop writes the memory: a copy, the run's stays)
        H0 = H.copy()                                # (and the state every timed call starts from)
        ns, nb = c.sb.shape[0], sim.state.n_bodies
        F = np.zeros((nb, 3))
        cb, cbi, cbj = np.empty((0, K.N_RECORD - 1)), np.empty(0, np.int64), np.empty(0, np.int64)
        tail = (c.E, c.er, c.e_wall, c.fA, c.fE, c.f_wall, c.WK, c.lc, c.lp, c.smat, c.wmat, c.tab, c.roll,
                float(sim.dt), F, False, cb, cbi, cbj, None, None, None)

        def loop(a, b, batches=args.batches):
            best = np.inf
            for _ in range(batches):
                H[:] = H0
                t = time.perf_counter()
                c.loop.contact_rows(a, b, q, v, c.x, c.sb, c.rad, c.mass, start, J, H, H, *tail)
                best = min(best, time.perf_counter() - t)
            return best

        loop(0, min(ns, 10))                         # (compiled or loaded before anything is timed)
        site, pair, touch, wall = row_kinds(start, J, c.x, c.rad, c.E, c.er, c.fA, c.fE)
        edges = np.linspace(0, ns, args.ranges + 1).astype(int)
        X, y = [], []
        for a, b in zip(edges[:-1], edges[1:]):
            sel = (site >= a) & (site < b)
            X.append([b - a, int((sel & ~touch).sum()), int((sel & touch).sum())])
            y.append(loop(a, b))
        X, y = np.array(X, float), np.array(y)
        coef, *_ = np.linalg.lstsq(X, y, rcond=None)
        resid = float(np.abs(X @ coef - y).max() / y.mean())
        tables = P.seam_tables(start, J, c.sb, nb, 2, c.x, c.rad, c.E, c.er, c.fA, c.fE)
        cut = [int(v) for v in tables[0]]
        halves = [loop(cut[0], cut[1]), loop(cut[1], cut[2])]
        whole = loop(0, ns)
        import numba
        scratch = P.force_scratch(tables)
        old_threads = numba.get_num_threads()
        numba.set_num_threads(2)
        try:
            threaded = np.inf
            for _ in range(args.batches + 1):        # (the first call compiles or loads the kernel)
                H[:] = H0
                t = time.perf_counter()
                with_threads(c.loop).threaded_forces(q, v, c.x, c.sb, c.rad, c.mass, start, J, H, H, *tail[:13],
                                                     float(sim.dt), False, cb, cbi, cbj, tables, scratch)
                threaded = min(threaded, time.perf_counter() - t)
        finally:
            numba.set_num_threads(old_threads)
        ns_per = dict(zip(("site", "clean_row", "touching_row"), (coef * 1e9).round(2).tolist()))
        case = {"n_sites": ns, "rows": int(start[-1]), "touching_rows": int(touch.sum()),
                "fit_ns": ns_per, "fit_max_residual_of_mean": resid,
                "fit_weights": {k: v / ns_per["clean_row"] for k, v in ns_per.items()},
                "engine_cut": cut, "engine_chunk_seconds": halves,
                "engine_chunk_balance": max(halves) / min(halves),
                "contact_loop_seconds": {"serial": whole, "two_threads": threaded, "larger_chunk": max(halves)},
                "contact_loop_scaling": whole / threaded,
                "touching_share_by_chunk": [float(touch[(site >= a) & (site < b)].mean())
                                            for a, b in zip(cut[:-1], cut[1:])]}
        result["cases"][f"{args.scene}_{n}"] = case
        print(f"N={ns}: ns per site {ns_per['site']}, clean row {ns_per['clean_row']}, touching row "
              f"{ns_per['touching_row']} (fit residual <= {resid:.0%}); "
              f"the engine's two chunks: {halves[0] * 1e6:.0f} / {halves[1] * 1e6:.0f} us; the whole loop "
              f"{whole * 1e6:.0f} us serial, {threaded * 1e6:.0f} us on two threads ({whole / threaded:.2f} x)",
              flush=True)
    out = Path(args.out)
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(json.dumps(result, indent=1))
    return result


if __name__ == "__main__":
    main()
