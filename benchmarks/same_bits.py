"""Same bits in two source trees: a scene of built-in plug-ins run compiled in each, final arrays compared exactly.

The scene: a rough floor turning about its middle, a flat pusher translating for a while, a flat right
wall, 20 disks and 15 dimers, the paper's law; integrated with gear5, velocity Verlet and symplectic Euler,
on 1 and 2 threads (``adapt_threads = False``), 1500 steps each. Each tree runs in its own process
(``cwd`` and ``PYTHONPATH`` the tree, its own ``GRANULAR_CACHE`` and ``NUMBA_CACHE_DIR``) and saves the
final ``q``, ``v``, the committed contact memory (keys and values) and the contact sets' normal forces
and elements; the two files must agree with ``np.array_equal``, array for array.

Usage: ``python benchmarks/same_bits.py TREE_A TREE_B`` (e.g. a worktree and the main checkout); prints
the arrays compared and those that differ, exits 1 if any does.
"""

from __future__ import annotations

import os
import subprocess
import sys
import tempfile
from pathlib import Path

import numpy as np


def scene(integrator: str, threads: int):
    """The scene described above, on the compiled engine."""
    from granular import Dimer, Disk, FlatWall, GallasSokolowski, RoughWall, Simulation
    from granular.walls import Rotation, Translation
    floor = RoughWall((-1.0, 0.0), (9.0, 0.0), diameter=0.5, spacing=0.5, name="floor",
                      motion=Rotation(pivot=(4.0, 0.0), rate=0.05))
    pusher = FlatWall((-0.5, 0.0), (-0.5, 10.0), name="pusher", motion=Translation(velocity=(0.2, 0.0), stop=0.5))
    right = FlatWall((8.5, 0.0), (8.5, 10.0), name="right")
    sim = Simulation(law=GallasSokolowski(), walls=[floor, pusher, right], integrator=integrator, engine="compiled")
    sim.threads = threads
    sim.adapt_threads = False
    rng = np.random.default_rng(3)
    pos = np.array([[0.6 + 1.1 * (k % 7), 1.0 + 1.1 * (k // 7)] for k in range(20)]
                   + [[0.8 + 1.9 * (k % 4), 5.5 + 1.9 * (k // 4)] for k in range(15)])
    pos += rng.uniform(-0.05, 0.05, pos.shape)
    sim.add_grains(Disk(1.0), pos[:20])
    sim.add_grains(Dimer(0.5), pos[20:], angles=rng.uniform(0, np.pi, 15))
    return sim


def record(path: str) -> None:
    """Run every integrator and thread count; save the final arrays to ``path`` (.npz)."""
    out = {}
    for integ in ("gear5", "velocity-verlet", "symplectic-euler"):
        for threads in (1, 2):
            sim = scene(integ, threads)
            sim.run(steps=1500)
            if sim.engine_report()["engine"] != "compiled":
                raise SystemExit(f"not compiled: {sim.engine_report()['engine_reason']}")
            tag = f"{integ}-{threads}"
            out[f"{tag}-q"], out[f"{tag}-v"] = sim.state.q.copy(), sim.state.v.copy()
            for kind, (keys, h) in sim.committed.memory().items():
                out[f"{tag}-memory-{kind}-keys"], out[f"{tag}-memory-{kind}"] = keys, h
            for cs in sim.contacts():
                out[f"{tag}-contacts-{cs.kind}-fn"], out[f"{tag}-contacts-{cs.kind}-j"] = cs.forces.normal, cs.contacts.j
    np.savez(path, **out)


def main(argv) -> int:
    if len(argv) == 3 and argv[1] == "--record":
        record(argv[2])
        return 0
    if len(argv) != 3:
        print(__doc__)
        return 2
    trees = [Path(a).resolve() for a in argv[1:]]
    with tempfile.TemporaryDirectory() as tmp:
        procs, files = [], []
        for k, tree in enumerate(trees):
            env = dict(os.environ, PYTHONPATH=str(tree), GRANULAR_CACHE=f"{tmp}/cache{k}", NUMBA_CACHE_DIR=f"{tmp}/numba{k}")
            files.append(f"{tmp}/run{k}.npz")
            procs.append(subprocess.Popen([sys.executable, str(Path(__file__).resolve()), "--record", files[-1]],
                                          cwd=tree, env=env))
        if any(p.wait() for p in procs):
            return 1
        a, b = np.load(files[0]), np.load(files[1])
        differ = sorted(set(a.files) ^ set(b.files)) + [k for k in a.files if k in b.files
                                                         and not np.array_equal(a[k], b[k])]
        print(f"{len(a.files)} arrays compared; differ: {differ}")
        return 1 if differ else 0


if __name__ == "__main__":
    raise SystemExit(main(sys.argv))
