"""Engine throughput: a 300-dimer box settling under gravity, 10 000 disks in a box, blocks on 64 000.

Writes ``benchmarks/results/engine.json`` with steps per second and site-steps per second, the
cost of the energy ledger (segments with it on and off, alternating, CPU time), the cost of the
force evaluation in one block against blocks of ``block_rows`` rows (64 000 disks: a loose
falling box, and the pile of ``lammps_compare.py`` landing and settled; alternating)
and the engine report (which pieces each scene used).
Run: ``python benchmarks/bench_engine.py [--quick]``.
Numbers are wall-clock on a shared machine: compare ratios measured in the same run. This script
measures the numpy engine (``engine="numpy"``); ``bench_engines.py`` sets it against the compiled one.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import time
from pathlib import Path

import numpy as np

import granular
from granular import Dimer, Disk, FlatWall, GallasSokolowski, LinearSpringDashpot, RoughWall, Simulation


def dimer_box(n=300, elongation=0.6, seed=1, engine="numpy"):
    """The paper's scene: dimers (sigma = 1 mm, m = 1 g) in a rough box, paper's law."""
    sigma = 1e-3
    law = GallasSokolowski(young=1e7, dissipation=1e3, shear_dissipation=1e3, friction=0.2)
    width, height = 28 * sigma, 80 * sigma
    walls = [RoughWall((0, 0), (width, 0), diameter=sigma / 2, spacing=sigma / 2, name="floor"),
             RoughWall((0, 0), (0, height), diameter=sigma / 2, spacing=sigma / 2, name="left"),
             RoughWall((width, 0), (width, height), diameter=sigma / 2, spacing=sigma / 2, name="right")]
    sim = Simulation(law=law, walls=walls, gravity=(0.0, -10.0), engine=engine)
    rng = np.random.default_rng(seed)
    cols = 10
    k = np.arange(n)
    pos = np.column_stack([(k % cols + 0.5) * width / cols, sigma * (1.5 + 1.8 * (k // cols))])
    sim.add_grains(Dimer(elongation=elongation * sigma, diameter=sigma, mass=1e-3), pos,
                   angles=rng.uniform(0, np.pi, n))
    return sim


def disk_box(n=10_000, seed=2, rows=32, engine="numpy"):
    """Monodisperse disks (d = 1, m = 1) in a layer ``rows`` deep settling in a flat-walled box.

    Linear spring-dashpot with friction (k = 1e5, gamma = 20, mu = 0.5). The layer has the same depth
    at every N (as in lammps_compare.py), so it settles in the same time.
    """
    cols = int(np.ceil(n / rows))
    width = cols * 1.02 + 1.0
    height = rows * 1.02 * 2 + 2
    law = LinearSpringDashpot(stiffness=1e5, damping=20.0, friction=0.5)
    walls = [FlatWall((0, 0), (width, 0), name="floor"), FlatWall((0, 0), (0, height), name="left"),
             FlatWall((width, 0), (width, height), name="right")]
    sim = Simulation(law=law, walls=walls, gravity=(0.0, -9.81), engine=engine)
    rng = np.random.default_rng(seed)
    k = np.arange(n)
    pos = np.column_stack([1.0 + 1.02 * (k % cols), 0.52 + 1.02 * (k // cols)]) + rng.uniform(-0.005, 0.005, (n, 2))
    sim.add_grains(Disk(diameter=1.0, mass=1.0), pos)
    return sim


def measure(sim, settle_steps, steps):
    sim.run(steps=settle_steps)
    t0 = time.perf_counter()
    sim.run(steps=steps)
    el = time.perf_counter() - t0
    n_contacts = sum(len(cs.contacts) for cs in sim.contacts())
    return {"bodies": sim.state.n_bodies, "sites": sim.state.n_sites, "steps": steps, "seconds": el,
            "steps_per_second": steps / el, "site_steps_per_second": steps * sim.state.n_sites / el,
            "contacts": n_contacts, "dt": sim.dt, "neighbour_builds": sim.engine_report()["neighbour_builds"]}


def ledger_cost(sim, steps, repeats=3):
    """Side-by-side cost of the energy ledger: alternate segments with ``energy_ledger`` on and off.

    Returns the median ratio of seconds per step (on / off) over ``repeats`` pairs, CPU time.
    (Switching the ledger off mid-run leaves its books incomplete; this is a timing only.)
    """
    on, off = [], []
    for _ in range(repeats):
        for flag, acc in ((True, on), (False, off)):
            sim.energy_ledger = flag
            t0 = time.process_time()
            sim.run(steps=steps)
            acc.append((time.process_time() - t0) / steps)
    sim.energy_ledger = True
    return {"seconds_per_step_on": on, "seconds_per_step_off": off,
            "median_ratio_on_over_off": float(np.median(np.array(on) / np.array(off)))}


def blocking_cost(sim, steps, sizes=(10**9, 32768, 16384), repeats=3):
    """Side-by-side cost of the force evaluation in one block and in blocks of ``sizes`` rows.

    Alternates ``sim.block_rows`` over ``sizes`` (the first: one block), ``repeats`` rounds of
    ``steps`` steps each (CPU time); returns seconds per step and the median ratio to one block.
    """
    sim.engine = "numpy"                          # (blocks are the numpy engine's; a LAMMPS scene may say "auto")
    per = {int(b): [] for b in sizes}
    blocks = {}
    for _ in range(repeats):
        for b in sizes:
            sim.block_rows = int(b)
            sim.run(steps=2)                      # the rebuild that cuts the blocks, not timed
            rows = sim.numpy_engine.rows
            blocks[int(b)] = len(rows.blocks)
            n_rows = int(rows.I.shape[0])
            t0 = time.process_time()
            sim.run(steps=steps)
            per[int(b)].append((time.process_time() - t0) / steps)
    sim.block_rows = 32768
    one = np.array(per[int(sizes[0])])
    return {"rows": n_rows, "seconds_per_step": {str(b): v for b, v in per.items()},
            "blocks": {str(b): n for b, n in blocks.items()},
            "median_ratio_to_one_block": {str(b): float(np.median(np.array(v) / one)) for b, v in per.items()}}


def main(argv=None):
    # opt in to the process-wide allocator setting (granular/_malloc.py); workers inherit it
    os.environ.setdefault("GRANULAR_MALLOC_TUNING", "1")
    p = argparse.ArgumentParser(description=__doc__)
    p.add_argument("--quick", action="store_true", help="short runs (smoke test)")
    p.add_argument("--out", default=str(Path(__file__).parent / "results" / "engine.json"))
    a = p.parse_args(argv)
    f = 0.1 if a.quick else 1.0
    res = {"granular_version": granular.__version__, "python": platform.python_version(),
           "numpy": np.__version__, "machine": platform.machine(), "time": time.strftime("%Y-%m-%dT%H:%M:%S")}
    # settle first so that the measured steps have a realistic number of contacts
    sim = dimer_box()
    res["dimer_box_300"] = measure(sim, int(20000 * f), int(5000 * f))
    res["dimer_box_300"]["ledger_cost"] = ledger_cost(sim, int(2000 * f))
    res["dimer_box_300"]["engine"] = sim.engine_report()
    sim = disk_box()
    res["disk_box_10000"] = measure(sim, int(5000 * f), int(1000 * f))
    res["disk_box_10000"]["ledger_cost"] = ledger_cost(sim, int(300 * f) or 30)
    res["disk_box_10000"]["engine"] = sim.engine_report()
    # blocks on 64 000 disks: a loose box early in its fall (one candidate row in four touching),
    # then the pile of lammps_compare.py as it lands and once it has settled (dense)
    sim = disk_box(n=64_000)
    sim.energy_ledger = False
    sim.run(steps=int(5000 * f))
    rec = blocking_cost(sim, int(40 * f) or 4)
    rec["time"], rec["contacts"] = sim.t, sum(len(cs.contacts) for cs in sim.contacts())
    res["disk_pile_64000"] = {"loose": rec}
    from lammps_scenes import DT, SETTLE_TIME, GranularRunner, make_scene
    runner = GranularRunner(make_scene("disks", 64_000))
    sim = runner.sim
    for label, settle in (("landing", int(0.3 / DT["disks"] * f)),
                          ("settled", int((SETTLE_TIME["disks"] - 0.3) / DT["disks"] * f))):
        sim.run(steps=settle)
        rec = blocking_cost(sim, int(40 * f) or 4)
        rec["time"] = sim.t
        rec["contacts"] = sum(len(cs.contacts) for cs in sim.contacts())
        res["disk_pile_64000"][label] = rec
    res["disk_pile_64000"]["engine"] = sim.engine_report()
    out = Path(a.out)
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(json.dumps(res, indent=2))
    for k in ("dimer_box_300", "disk_box_10000"):
        r = res[k]
        print(f"{k}: {r['steps_per_second']:.0f} steps/s, {r['site_steps_per_second']:.3g} site-steps/s, "
              f"{r['contacts']} contacts; ledger on/off cost {r['ledger_cost']['median_ratio_on_over_off']:.3f}")
    for label in ("loose", "landing", "settled"):
        b = res["disk_pile_64000"][label]
        print(f"disk_pile_64000 {label} ({b['rows']} rows, {b['contacts']} contacts): cost relative to one block, "
              "median of 3 alternating rounds: " + ", ".join(
                  f"{k} rows/block ({b['blocks'][k]} blocks) {v:.3f}" for k, v in b["median_ratio_to_one_block"].items()))
    print(f"wrote {out}")


if __name__ == "__main__":
    main()
