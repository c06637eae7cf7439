"""The numpy engine before and after it moved out of ``Simulation`` (issue 11): no slower, bit-identical.

The engine's code moved from ``granular/simulation.py`` into ``granular/engine/numpy.py``
(:class:`~granular.engine.numpy.NumpyEngine`); every array operation stayed the same, but the hot
path now reaches the state, the law and the time step through the simulation object
(``self.sim.state``) and the forces through one more call. This script measures whether that
costs anything: the same scenes on two source trees, ``--old`` (a worktree of the commit before
the move, ``ba26d18``) and ``--new`` (this tree), each timed in its own subprocess
(``PYTHONPATH=<tree>``, ``GRANULAR_ENGINE=numpy``), alternating old/new for ``--rounds`` rounds
on the same machine at the same time. Each subprocess builds the scene, settles it (not timed),
then times three segments of ``steps`` steps in CPU time (``time.process_time``) and reports the
best segment's seconds per step and a hash of the final ``q, v`` (the two trees must give the same
trajectory, bit for bit).

Scenes: ``dimer_box_300`` (the paper's box of ``bench_engine.py``: 300 dimers, the paper's law,
rough walls, energy ledger on), ``disk_box_4000`` (``bench_engine.py``'s flat-walled disk box
at 4 000 disks: linear spring-dashpot with friction) and ``two_disks`` (two disks resting on a
floor: almost no array work, so its step time is the Python overhead of a step, where a cost of
the new layout would show first).

Writes ``benchmarks/results/numpy_split.json``: per scene and round the seconds per step of each
tree, the per-round ratios new/old, their median and the ratio of the best times.

Run: ``python benchmarks/numpy_split.py --old /tmp/base [--new .] [--rounds 5] [--quick]``
(``git worktree add --detach /tmp/base ba26d18`` makes the old tree).
"""

from __future__ import annotations

import argparse
import hashlib
import json
import os
import platform
import statistics
import subprocess
import sys
import time
from pathlib import Path

HERE = Path(__file__).resolve().parent

#: scene -> (settle steps, timed steps per segment)
SCENES = {"dimer_box_300": (6000, 1500), "disk_box_4000": (3000, 400), "two_disks": (2000, 4000)}


def build(scene: str):
    """The scene (the same construction as ``bench_engine.py``'s ``dimer_box`` and ``disk_box``)."""
    import numpy as np

    from granular import Dimer, Disk, FlatWall, GallasSokolowski, LinearSpringDashpot, RoughWall, Simulation
    if scene == "two_disks":
        sim = Simulation(law=LinearSpringDashpot(stiffness=1e4, damping=5.0), walls=[FlatWall((-5, 0), (5, 0))],
                         engine="numpy")
        sim.add_grains(Disk(1.0), [[0.0, 0.6], [1.2, 0.6]])
        return sim
    if scene == "dimer_box_300":
        sigma, n = 1e-3, 300
        law = GallasSokolowski(young=1e7, dissipation=1e3, shear_dissipation=1e3, friction=0.2)
        width, height = 28 * sigma, 80 * sigma
        walls = [RoughWall((0, 0), (width, 0), diameter=sigma / 2, spacing=sigma / 2, name="floor"),
                 RoughWall((0, 0), (0, height), diameter=sigma / 2, spacing=sigma / 2, name="left"),
                 RoughWall((width, 0), (width, height), diameter=sigma / 2, spacing=sigma / 2, name="right")]
        sim = Simulation(law=law, walls=walls, gravity=(0.0, -10.0), engine="numpy")
        rng = np.random.default_rng(1)
        k = np.arange(n)
        pos = np.column_stack([(k % 10 + 0.5) * width / 10, sigma * (1.5 + 1.8 * (k // 10))])
        sim.add_grains(Dimer(elongation=0.6 * sigma, diameter=sigma, mass=1e-3), pos, angles=rng.uniform(0, np.pi, n))
        return sim
    n, rows = 4000, 32
    cols = int(np.ceil(n / rows))
    width, height = cols * 1.02 + 1.0, rows * 1.02 * 2 + 2
    law = LinearSpringDashpot(stiffness=1e5, damping=20.0, friction=0.5)
    walls = [FlatWall((0, 0), (width, 0), name="floor"), FlatWall((0, 0), (0, height), name="left"),
             FlatWall((width, 0), (width, height), name="right")]
    sim = Simulation(law=law, walls=walls, gravity=(0.0, -9.81), engine="numpy")
    rng = np.random.default_rng(2)
    k = np.arange(n)
    pos = np.column_stack([1.0 + 1.02 * (k % cols), 0.52 + 1.02 * (k // cols)]) + rng.uniform(-0.005, 0.005, (n, 2))
    sim.add_grains(Disk(diameter=1.0, mass=1.0), pos)
    return sim


def worker(scene: str, settle: int, steps: int, segments: int = 3) -> dict:
    """Settle, then time ``segments`` runs of ``steps`` steps each (CPU time); the best, and a hash of the final state.

    The best segment is the one least disturbed by other processes on a shared machine; the
    segments are the same steps in both trees (the trajectories are identical).
    """
    import granular
    sim = build(scene)
    sim.run(steps=settle)
    per = []
    for _ in range(segments):
        t0 = time.process_time()
        sim.run(steps=steps)
        per.append((time.process_time() - t0) / steps)
    h = hashlib.sha256(sim.state.q.tobytes() + sim.state.v.tobytes()).hexdigest()[:16]
    return {"seconds_per_step": min(per), "segments": per, "state_hash": h, "granular_file": granular.__file__,
            "engine": sim.engine_report()["engine"]}


def run_tree(tree: Path, scene: str, settle: int, steps: int) -> dict:
    env = dict(os.environ, PYTHONPATH=str(tree), GRANULAR_ENGINE="numpy")
    out = subprocess.run([sys.executable, str(Path(__file__).resolve()), "--worker", scene, str(settle), str(steps)],
                         cwd="/tmp", env=env, capture_output=True, text=True, check=True)
    return json.loads(out.stdout.strip().splitlines()[-1])


def main(argv=None) -> None:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--old", default="/tmp/base", help="source tree of the commit before the move")
    p.add_argument("--new", default=str(HERE.parent), help="source tree after the move (default: this one)")
    p.add_argument("--rounds", type=int, default=5)
    p.add_argument("--quick", action="store_true", help="short runs (smoke test)")
    p.add_argument("--worker", nargs=3, metavar=("SCENE", "SETTLE", "STEPS"), help=argparse.SUPPRESS)
    p.add_argument("--out", default=str(HERE / "results" / "numpy_split.json"))
    a = p.parse_args(argv)
    if a.worker:
        print(json.dumps(worker(a.worker[0], int(a.worker[1]), int(a.worker[2]))))
        return
    trees = {"old": Path(a.old).resolve(), "new": Path(a.new).resolve()}
    sys.path.insert(0, str(HERE.parent))          # (here only: a worker imports its own tree's granular)
    from granular.io import portable_command
    commits = {k: subprocess.run(["git", "-C", str(t), "rev-parse", "--short", "HEAD"], capture_output=True,
                                 text=True).stdout.strip() for k, t in trees.items()}
    res = {"description": __doc__.split("\n")[0],
           "command": "python benchmarks/numpy_split.py " + portable_command(argv if argv is not None else sys.argv[1:],
                                                                            HERE.parent),
           # the trees as portable_command names them (this repository: relative to it; else <tmp>/... or
           # <...>/name): the commits say which code they held
           "trees": {k: portable_command([str(t)], HERE.parent) for k, t in trees.items()}, "commits": commits,
           "python": platform.python_version(), "time": time.strftime("%Y-%m-%dT%H:%M:%S"),
           "timing": "CPU time (process_time) of the timed steps, one subprocess per tree and round, "
                     "old and new alternating; GRANULAR_ENGINE=numpy", "scenes": {}}
    for scene, (settle, steps) in SCENES.items():
        if a.quick:
            settle, steps = settle // 10, max(20, steps // 10)
        rec = {"settle_steps": settle, "timed_steps": steps, "old": [], "new": [], "hash": {}}
        for r in range(a.rounds):
            order = ("old", "new") if r % 2 == 0 else ("new", "old")   # alternate who goes first
            for k in order:
                w = run_tree(trees[k], scene, settle, steps)
                assert w["engine"] == "numpy", w
                assert Path(w["granular_file"]).resolve().is_relative_to(trees[k]), (w, trees[k])
                rec[k].append(w["seconds_per_step"])
                rec["hash"].setdefault(k, set()).add(w["state_hash"])
        ratios = [n / o for n, o in zip(rec["new"], rec["old"])]
        rec["ratios_new_over_old"] = ratios
        rec["median_ratio_new_over_old"] = statistics.median(ratios)
        rec["best_ratio_new_over_old"] = min(rec["new"]) / min(rec["old"])
        rec["bit_identical"] = rec["hash"]["old"] == rec["hash"]["new"] and len(rec["hash"]["old"]) == 1
        rec["hash"] = {k: sorted(v) for k, v in rec["hash"].items()}
        res["scenes"][scene] = rec
        print(f"{scene}: old {min(rec['old']) * 1e3:.3f} ms/step, new {min(rec['new']) * 1e3:.3f} ms/step (best); "
              f"new/old median {rec['median_ratio_new_over_old']:.3f}, best {rec['best_ratio_new_over_old']:.3f}; "
              f"bit-identical: {rec['bit_identical']}", flush=True)
    out = Path(a.out)
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(json.dumps(res, indent=2) + "\n")
    print(f"wrote {out}")


if __name__ == "__main__":
    main()
