"""Two source trees of granular side by side: the compiled engine's speed on one scene, alternated in fresh processes.

A change is compared by running two checkouts (the compiled engine's contact loop is generated from the
scene's laws, so no script swaps two commits' kernels in one process): ``git worktree add --detach ../base
REV``, then::

    python benchmarks/ab_worktrees.py ../base . --scene box --rounds 6

Each round runs the scene once in each tree (``base`` first, then ``new``), each in a fresh Python
process that imports that tree's ``granular``: settle ``--settle`` steps (not timed; the loops are
compiled or loaded from the cache there), then ``--segments`` segments of ``--steps`` steps, timed in
**CPU time** of the process (``time.process_time``: on a shared machine the time the process waited
for a core is left out) and the best kept. Scenes: ``box``, the paper's box as ``granular repose``
runs it (300 dimers, the paper's law, rough walls, ledger on; ``bench_engine.dimer_box``), and
``disks``, 4 000 disks settling (linear spring-dashpot with friction; ``bench_engine.disk_box``), and
``pour``, the 16 000-disk pour of ``lammps_scenes`` (a neighbour build every ~50 steps), all on one thread.

Prints and writes (``--out``) each round's steps per CPU second, the per-round ratios new / base,
their median and the ratio of the best rounds.
"""

from __future__ import annotations

import argparse
import json
import statistics
import subprocess
import sys
from pathlib import Path

HERE = Path(__file__).resolve().parent

_CHILD = r"""
import json, sys, time
root, scene, settle, steps, segments = sys.argv[1], sys.argv[2], int(sys.argv[3]), int(sys.argv[4]), int(sys.argv[5])
sys.path.insert(0, root + "/benchmarks"); sys.path.insert(0, root)
from bench_engine import dimer_box, disk_box
import granular
if scene == "pour":
    from lammps_scenes import GranularRunner, make_scene
    sim = GranularRunner(make_scene("pour", 16000, seed=0)).sim
else:
    sim = dimer_box(n=300) if scene == "box" else disk_box(n=4000)
sim.engine = "compiled"
sim.threads = 1
sim.run(steps=settle)
best = float("inf")
for _ in range(segments):
    t0 = time.process_time(); sim.run(steps=steps); best = min(best, time.process_time() - t0)
print(json.dumps({"granular": granular.__file__, "engine": sim.engine_report()["engine"], "steps_per_cpu_second": steps / best}))
"""


def run(tree: Path, scene: str, settle: int, steps: int, segments: int) -> dict:
    """One fresh process of ``tree`` on ``scene``: its best steps per CPU second."""
    out = subprocess.run([sys.executable, "-c", _CHILD, str(tree), scene, str(settle), str(steps), str(segments)],
                         capture_output=True, text=True, check=True, cwd=tree)
    rec = json.loads(out.stdout.strip().splitlines()[-1])
    if not rec["granular"].startswith(str(tree)):
        raise RuntimeError(f"the child imported {rec['granular']}, not the tree {tree}")
    if rec["engine"] != "compiled":
        raise RuntimeError("the scene did not run on the compiled engine")
    return rec


def main(argv=None) -> dict:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("base", type=Path)
    ap.add_argument("new", type=Path)
    ap.add_argument("--scene", default="box", choices=("box", "disks", "pour"))
    ap.add_argument("--rounds", type=int, default=6)
    ap.add_argument("--settle", type=int, default=1000)
    ap.add_argument("--steps", type=int, default=None, help="steps per timed segment (box 2000, disks 500)")
    ap.add_argument("--segments", type=int, default=5)
    ap.add_argument("--out", default=None)
    a = ap.parse_args(argv)
    steps = a.steps or (2000 if a.scene == "box" else 500)
    base, new = a.base.resolve(), a.new.resolve()
    rates = {"base": [], "new": []}
    for _ in range(a.rounds):
        rates["base"].append(run(base, a.scene, a.settle, steps, a.segments)["steps_per_cpu_second"])
        rates["new"].append(run(new, a.scene, a.settle, steps, a.segments)["steps_per_cpu_second"])
        print(f"base {rates['base'][-1]:.0f}, new {rates['new'][-1]:.0f} steps per CPU second", flush=True)
    pairs = [n / b for b, n in zip(rates["base"], rates["new"])]
    doc = {"benchmark": "ab_worktrees", "scene": a.scene, "steps": steps, "segments": a.segments,
           "settle": a.settle, "steps_per_cpu_second": rates, "ratio_new_over_base_per_round": pairs,
           "ratio_new_over_base_median": statistics.median(pairs),
           "ratio_new_over_base_best": max(rates["new"]) / max(rates["base"])}
    print(f"new / base: median of rounds {doc['ratio_new_over_base_median']:.3f}, best {doc['ratio_new_over_base_best']:.3f}")
    if a.out:
        Path(a.out).write_text(json.dumps(doc, indent=1) + "\n")
    return doc


if __name__ == "__main__":
    main()
