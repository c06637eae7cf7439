"""Does the order of the bodies in memory matter to the compiled engine? (issue 11: "keep grains sorted in space
(periodic re-sorting) if it pays").

The dense settled disk piles of ``lammps_compare.py`` are built row by row, so bodies that touch are near each
other in memory (row neighbours adjacent, the next row one row-length away). Here the same pile runs three ways,
alternating timed segments in one process (median CPU time of ``--rounds``):

- ``lattice``: the order as built;
- ``shuffled``: the bodies in a random order (what a long, mixing flow tends towards);
- ``shuffled+cell-sorted``: the shuffled pile re-sorted by cell (cells of 2 d, row-major, x within a cell),
  which is what a periodic re-sort inside the engine would do;
- ``shuffled+engine-sort``: the shuffled pile as it is, with the engine's own sorting on
  (``Simulation(sort=True)``, the default since issue 11: :mod:`granular.engine.order`).

The first three run with ``sim.sort = False`` (the engine in the user's order). Each size also measures what
one re-sort costs that changes the order (export, sort, gather, list rebuild: ``resort_seconds``, and in steps
of the sorted pile, ``resort_in_steps``), which sets the default ``resort_every``.

    python benchmarks/body_order.py --sizes 4000,64000,256000      # results/body_order.json
    python benchmarks/body_order.py --sizes 256000 --settle 300 --merge   # one size more into the same file

If ``shuffled`` is much slower than ``lattice`` and the cell sort restores it, re-sorting pays in scenes whose
order gets scrambled; it cannot pay in a scene that is already in order.
"""
from __future__ import annotations

import argparse
import json
import os
import sys
import time
from dataclasses import replace
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE))
sys.path.insert(0, str(HERE.parent))

from granular.io import portable_command  # noqa: E402
os.environ.setdefault("GRANULAR_ENGINE", "compiled")


def permuted(scene, perm):
    """The same scene with its bodies (and their sites) in the order ``perm``."""
    m = scene.sites_per_body
    sp = (perm[:, None] * m + np.arange(m)).ravel()
    return replace(scene, body_xy=scene.body_xy[perm], angle=scene.angle[perm], site_xy=scene.site_xy[sp])


def measure(n: int, settle: int, steps: int, rounds: int) -> dict:
    from lammps_scenes import GranularRunner, make_scene

    sc = make_scene("disks", n)
    shuffle = np.random.default_rng(1).permutation(sc.n_bodies)
    mixed = permuted(sc, shuffle)
    cell = np.floor(mixed.body_xy / (2.0 * sc.params.diameter)).astype(np.int64)
    resort = np.lexsort((mixed.body_xy[:, 0], cell[:, 0], cell[:, 1]))
    variants = {"lattice": sc, "shuffled": mixed, "shuffled+cell-sorted": permuted(mixed, resort),
                "shuffled+engine-sort": mixed}
    runners = {k: GranularRunner(v) for k, v in variants.items()}
    for k, r in runners.items():
        r.sim.sort = k == "shuffled+engine-sort"    # (the others: the engine in the order it is given)
        r.run(settle)                               # compile (cached), settle, build the lists
        rep = r.sim.engine_report()
        if rep["engine"] != "compiled" or rep["body_order"] != ("cells (rows)" if r.sim.sort else "user"):
            raise SystemExit(f"body_order.py: the compiled engine did not run as asked ({rep['body_order']})")
    times = {k: [] for k in runners}
    for _ in range(rounds):
        for k, r in runners.items():
            t0 = time.process_time()
            r.run(steps)
            times[k].append(time.process_time() - t0)
    med = {k: float(np.median(v)) for k, v in times.items()}
    sim = runners["shuffled+engine-sort"].sim       # one re-sort that changes the order, timed alone
    eng = sim.engine_choice.compiled
    sim.engine_order = sim.engine_order[::-1].copy()    # (so that the sort must change the order)
    t0 = time.process_time()
    changed = eng.resort(sim)
    resort = time.process_time() - t0
    if not changed:
        raise SystemExit("body_order.py: the timed re-sort did not change the order")
    row = {k: {"cpu_seconds": times[k], "median_cpu_seconds": med[k],
               "M_site_steps_per_s": n * steps / med[k] / 1e6, "time_relative_to_lattice": med[k] / med["lattice"]}
           for k in med}
    row["resort_seconds"] = resort
    row["resort_in_steps"] = resort / (med["shuffled+engine-sort"] / steps)
    print(f"n = {n:>7,d}: " + ", ".join(f"{k} {v['M_site_steps_per_s']:.2f} M site-steps/s "
                                        f"(x{v['time_relative_to_lattice']:.2f} time)" for k, v in row.items()
                                        if isinstance(v, dict)),
          flush=True)
    print(f"            one re-sort: {resort:.3f} s = {row['resort_in_steps']:.1f} steps", flush=True)
    return row


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--sizes", default="4000,64000,256000")
    p.add_argument("--settle", type=int, default=1500, help="steps before timing")
    p.add_argument("--steps", type=int, default=300, help="steps per timed segment")
    p.add_argument("--rounds", type=int, default=3)
    p.add_argument("--out", type=Path, default=HERE / "results" / "body_order.json")
    p.add_argument("--merge", action="store_true", help="add these sizes to an existing --out (each size keeps "
                   "its own command, settle and load average)")
    a = p.parse_args(argv)
    sizes = [int(s) for s in a.sizes.split(",")]
    command = "python benchmarks/body_order.py " + portable_command(argv if argv is not None else sys.argv[1:],
                                                                      HERE.parent)
    res = {"what": "compiled engine, dense settled disk piles, bodies in lattice / shuffled / cell-sorted order, "
                   "and the shuffled pile with the engine's own sorting (shuffled+engine-sort)",
           "command": command, "settle_steps": a.settle, "steps": a.steps, "rounds": a.rounds, "sizes": {}}
    if a.merge and a.out.exists():
        res = json.loads(a.out.read_text())
    for n in sizes:
        load0 = os.getloadavg()
        row = measure(n, a.settle, a.steps, a.rounds)
        row.update(command=command, settle_steps=a.settle, steps=a.steps, rounds=a.rounds,
                   load_average_at_start=load0, load_average_at_end=os.getloadavg())
        res["sizes"][str(n)] = row
    a.out.parent.mkdir(parents=True, exist_ok=True)
    a.out.write_text(json.dumps(res, indent=1))
    print(f"wrote {a.out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
