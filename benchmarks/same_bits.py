"""Do two source trees of granular give the same bits? A few scenes run in each, the final states compared.

Each tree runs the scenes in a subprocess of its own, started in that tree (its ``granular/`` imported first)
with a compiled-loop folder of its own (``GRANULAR_CACHE``), on 1 and 2 threads; the parent compares the final
positions, velocities, contact memory and (where the scene keeps it) the energy ledger's integrals with
``np.array_equal``. The scenes: the paper's box (its rough
walls and law) with a pour of dimers, the 16 000-disk pour of ``lammps_scenes``, and the conformance suite's
periodic gas and sheared gas (Lees-Edwards: one thread whatever is asked), the settling pile of
4 000 dimers of ``lammps_scenes``, and moving walls of built-in plug-ins (a rough floor turning about its
middle, a flat pusher translating for a while, a flat right wall, 20 disks and 15 dimers, the paper's law)
integrated with gear5, velocity Verlet and symplectic Euler, whose contact forces are compared too.
The scenes named ``numpy-...`` run on the numpy engine (once: it has one thread): the paper's box, both
gases, the moving walls (gear5, velocity Verlet), and a 2 000-dimer pile and a 4 000-disk layer settling
for 1200 steps, cut into blocks of 2048 rows (:attr:`~granular.engine.numpy.NumpyEngine.block_rows`),
which evaluate the rows block by block; their contact forces are compared too. ``--scenes`` runs only
the scenes whose names contain one of its comma-separated words (e.g. ``--scenes numpy``).

    python benchmarks/same_bits.py --trees ../main,.           # (relative to the current folder)
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
from pathlib import Path

import numpy as np

SCENES = ("paper-box-pour", "pour-16000", "periodic-gas", "sheared-gas", "dimer-pile", "walls-gear5",
          "walls-velocity-verlet", "walls-symplectic-euler",
          "numpy-paper-box-pour", "numpy-periodic-gas", "numpy-sheared-gas", "numpy-walls-gear5",
          "numpy-walls-velocity-verlet", "numpy-dimer-blocks", "numpy-disk-blocks")


def _paper_box_pour():
    from granular.experiments.presets import PaperScene
    from granular.protocols.pour import random_placement
    scene = PaperScene(n_grains=120, box_width=12.0, floor_length=20.0, elongation=0.5)
    rng = np.random.default_rng(3)
    grains = scene.grains(rng)
    sim = scene.simulation(grains, seed=3)
    pos, ang = random_placement(grains, scene.pour_region(grains), rng)
    sim.add_grains(grains, pos, angles=ang)
    return sim, 3000


def _lammps(name, n, steps):
    sys.path.insert(0, str(Path(__file__).resolve().parent))
    from lammps_scenes import GranularRunner, make_scene
    return GranularRunner(make_scene(name, n, seed=0)).sim, steps


def _moving_walls(integrator: str):
    """The moving-walls scene of the module docstring, integrated by ``integrator``, for 1500 steps."""
    from granular import Dimer, Disk, FlatWall, GallasSokolowski, RoughWall, Simulation
    from granular.walls import Rotation, Translation
    floor = RoughWall((-1.0, 0.0), (9.0, 0.0), diameter=0.5, spacing=0.5, name="floor",
                      motion=Rotation(pivot=(4.0, 0.0), rate=0.05))
    pusher = FlatWall((-0.5, 0.0), (-0.5, 10.0), name="pusher", motion=Translation(velocity=(0.2, 0.0), stop=0.5))
    right = FlatWall((8.5, 0.0), (8.5, 10.0), name="right")
    sim = Simulation(law=GallasSokolowski(), walls=[floor, pusher, right], integrator=integrator, engine="compiled")
    rng = np.random.default_rng(3)
    pos = np.array([[0.6 + 1.1 * (k % 7), 1.0 + 1.1 * (k // 7)] for k in range(20)]
                   + [[0.8 + 1.9 * (k % 4), 5.5 + 1.9 * (k // 4)] for k in range(15)])
    pos += rng.uniform(-0.05, 0.05, pos.shape)
    sim.add_grains(Disk(1.0), pos[:20])
    sim.add_grains(Dimer(0.5), pos[20:], angles=rng.uniform(0, np.pi, 15))
    return sim, 1500


def _suite(name, steps):
    from granular.testing.engines import engine_scenes
    return dict(engine_scenes(1))[name]("compiled"), steps


def _scene(name: str):
    """``(sim, steps)`` of the scene ``name`` (without its ``numpy-`` prefix: the engine is set by the caller)."""
    if name == "paper-box-pour":
        return _paper_box_pour()
    if name == "pour-16000":
        return _lammps("pour", 16000, 1500)
    if name == "dimer-pile":
        return _lammps("dimers", 4000, 1500)
    if name == "dimer-blocks":
        return _lammps("dimers", 2000, 1200)
    if name == "disk-blocks":
        return _lammps("disks", 4000, 1200)
    if name.startswith("walls-"):
        return _moving_walls(name[len("walls-"):])
    return _suite(name, 3000 if name == "periodic-gas" else 400)


def worker(out: str, only: str = "") -> None:
    """Run every scene (those ``only`` names, if given) on 1 and 2 threads (numpy scenes: once) in this process's
    tree; save the final states into ``out`` (npz)."""
    import granular
    here = os.getcwd()
    if not os.path.abspath(granular.__file__).startswith(os.path.abspath(here)):
        raise RuntimeError(f"granular imported from {granular.__file__}, not from the tree {here}")
    arrays = {}
    words = [w for w in only.split(",") if w]
    for name in SCENES:
        if words and not any(w in name for w in words):
            continue
        engine = "numpy" if name.startswith("numpy-") else "compiled"
        base = name[len("numpy-"):] if engine == "numpy" else name
        for threads in ((1,) if engine == "numpy" else (1, 2)):
            sim, steps = _scene(base)
            sim.engine = engine
            if engine == "numpy" and base.endswith("-blocks"):
                sim.block_rows = 2048
            sim.threads = threads
            sim.adapt_threads = False
            sim.run(steps=steps)
            key = f"{name}/{threads}"
            arrays[key + "/q"] = sim.state.q.copy()
            arrays[key + "/v"] = sim.state.v.copy()
            for kind, (keys, hist) in sim.contact_memory().items():
                arrays[f"{key}/memory/{kind}/keys"] = np.asarray(keys)
                arrays[f"{key}/memory/{kind}/hist"] = np.asarray(hist)
            led = getattr(sim, "ledger", None)
            if led is not None and getattr(led, "integrals", None):     # (the energy ledger's integrals: powers)
                arrays[key + "/ledger"] = np.array([led.integrals[c] for c in sorted(led.integrals)])
            report = sim.engine_report()
            if (engine == "numpy" or base.startswith("walls-")) and report["engine"] != engine:
                raise SystemExit(f"{key}: not {engine}: {report.get('engine_reason')}")
            if base.startswith("walls-") or engine == "numpy":     # (and the contact forces: moving walls, numpy)
                for cs in sim.contacts():
                    arrays[f"{key}/contacts/{cs.kind}/fn"] = cs.forces.normal
                    arrays[f"{key}/contacts/{cs.kind}/j"] = cs.contacts.j
            if engine == "numpy" and base.endswith("-blocks"):
                arrays[key + "/blocks"] = np.array(report["blocks"])
            arrays[key + "/builds"] = np.array(report["neighbour_builds"])
            print(key, "builds", int(arrays[key + "/builds"]), flush=True)
    np.savez(out, **arrays)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--trees", required=True, help="two source trees, comma-separated")
    ap.add_argument("--scenes", default="", help="only the scenes whose names contain one of these words (a,b)")
    ap.add_argument("--worker", default=None, help=argparse.SUPPRESS)
    a = ap.parse_args(argv)
    if a.worker:
        sys.path.insert(0, os.getcwd())
        worker(a.worker, a.scenes)
        return 0
    trees = [Path(t).resolve() for t in a.trees.split(",")]
    tmp = Path(tempfile.mkdtemp(prefix="same_bits_"))
    results = []
    for k, tree in enumerate(trees):
        env = dict(os.environ, GRANULAR_CACHE=str(tmp / f"loops{k}"), PYTHONPATH=str(tree))
        out = tmp / f"tree{k}.npz"
        subprocess.run([sys.executable, str(Path(__file__).resolve()), "--trees", a.trees, "--scenes", a.scenes,
                        "--worker", str(out)],
                       cwd=tree, env=env, check=True)
        results.append(np.load(out))
    a0, a1 = results
    if sorted(a0.files) != sorted(a1.files):
        print("different arrays:", sorted(set(a0.files) ^ set(a1.files)))
        return 1
    same = {f: bool(np.array_equal(a0[f], a1[f])) for f in a0.files}
    by_scene = {}
    for f, ok in same.items():
        scene = "/".join(f.split("/")[:2])
        by_scene[scene] = by_scene.get(scene, True) and ok
    print(json.dumps({"same_bits": by_scene, "arrays_compared": len(same)}, indent=1))
    return 0 if all(same.values()) else 1


if __name__ == "__main__":
    sys.exit(main())
