"""The GSD trajectory writer's cost per step and file size per frame, side by side in one run.

The paper's scene (:class:`granular.experiments.presets.PaperScene`, 300 dimers) is poured (``--warmup`` steps,
until the grains pile up with ~1000 contacts) and then, in the same simulation, runs blocks of
``--block`` steps alternately with and without a :class:`granular.trajectory.TrajectoryWriter`
attached: every round runs a (without, with) pair for each writer variant, in ABBA order and rotating
the variants, so that the pour's growing cost per step is shared evenly. Reported per variant
(contacts on/off, float32/float64, flush every frame or every 5 s): the file size per frame, the
writer's own wall time per frame (``writer.seconds``, and the part spent flushing), its cost per step
at ``--every``, and the difference of the with and without blocks' wall times (noisier: the machine
is shared).

    python benchmarks/bench_trajectory.py                  # ~2 min on 2 cores
    python benchmarks/bench_trajectory.py --engine numpy

Output: ``benchmarks/results/trajectory.json``.
"""

from __future__ import annotations

import argparse
import json
import os
import tempfile
import time
from pathlib import Path

import numpy as np

from granular.experiments.presets import PaperScene
from granular.protocols.pour import random_placement
from granular.trajectory import TrajectoryWriter, read_trajectory


def scene_sim(engine: str, seed: int = 1):
    scene = PaperScene()
    rng = np.random.default_rng(seed)
    grains = scene.grains(rng)
    sim = scene.simulation(grains)
    sim.engine = engine
    pos, ang = random_placement(grains, scene.pour_region(grains), rng, 0.05)
    sim.add_grains(grains, pos, angles=ang)
    return sim


def _first_frame_bytes(path) -> int:
    """Size of a copy of the file holding only its first frame (the static arrays are in it)."""
    import gsd.fl

    tmp = Path(path).with_suffix(".first.gsd")
    with gsd.fl.open(str(path), "r") as f, gsd.fl.open(str(tmp), "w", application=f.application, schema=f.schema,
                                                       schema_version=f.schema_version) as out:
        for name in f.find_matching_chunk_names(""):
            if f.chunk_exists(0, name):
                out.write_chunk(name, f.read_chunk(0, name))
        out.end_frame()
    size = tmp.stat().st_size
    tmp.unlink()
    return size


def main(argv=None) -> dict:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--engine", default="auto")
    ap.add_argument("--every", type=int, default=1000)
    ap.add_argument("--block", type=int, default=5000, help="steps per block")
    ap.add_argument("--rounds", type=int, default=8, help="with/without pairs per variant")
    ap.add_argument("--warmup", type=int, default=30_000, help="steps before measuring (the pour piles up)")
    ap.add_argument("--out", default=str(Path(__file__).parent / "results" / "trajectory.json"))
    args = ap.parse_args(argv)

    sim = scene_sim(args.engine)
    t0 = time.perf_counter()
    sim.run(steps=args.warmup)               # compile; the grains fall and pile up (~1000 contacts)
    warm = time.perf_counter() - t0
    tmp = Path(tempfile.mkdtemp())
    variants = {"contacts, float32, flush every frame": dict(contacts=True, precision="single"),
                "contacts, float32, flush every 5 s": dict(contacts=True, precision="single", flush_seconds=5.0),
                "no contacts, float32, flush every frame": dict(contacts=False, precision="single"),
                "no contacts, float32, flush every 5 s": dict(contacts=False, precision="single", flush_seconds=5.0),
                "contacts, float64, flush every 5 s": dict(contacts=True, precision="double", flush_seconds=5.0)}
    rep = sim.engine_report()
    out = {"scene": "PaperScene() 300 dimers (600 sites, 3 rough walls), poured", "engine": rep.get("engine", args.engine),
           "every": args.every, "block_steps": args.block, "rounds": args.rounds, "warmup_steps": args.warmup,
           "warmup_seconds": warm, "load_average_before": os.getloadavg(), "cpus": os.cpu_count(), "variants": {}}
    writers = {name: TrajectoryWriter(tmp / f"v{k}.gsd", every=args.every, **kw)
               for k, (name, kw) in enumerate(variants.items())}
    t_with = dict.fromkeys(variants, 0.0)
    t_without = dict.fromkeys(variants, 0.0)
    names = list(variants)
    # one simulation; every round runs each variant's pair (without, with: ABBA order), the variants rotating,
    # so that the pour's growing cost per step is shared evenly
    for r in range(args.rounds):
        for name in names[r % len(names):] + names[:r % len(names)]:
            w = writers[name]
            for on in ((False, True) if r % 2 == 0 else (True, False)):
                if on:
                    sim.attach(w, every=args.every)
                t0 = time.perf_counter()
                sim.run(steps=args.block)
                dt = time.perf_counter() - t0
                if on:
                    sim.observers[:] = [(o, e) for o, e in sim.observers if o is not w]
                    t_with[name] += dt
                else:
                    t_without[name] += dt
    steps = args.rounds * args.block
    for name, writer in writers.items():
        writer.close()
        path = writer.path
        with read_trajectory(path) as traj:
            n = len(traj)
            contacts = int(np.mean([len(traj[i].bonds) for i in range(0, n, max(1, n // 5))]))
        size = path.stat().st_size
        first = _first_frame_bytes(path)
        r = {"frames": n, "file_bytes": size, "bytes_per_frame": size / n, "first_frame_bytes": first,
             "bytes_per_later_frame": (size - first) / max(1, n - 1),
             "writer_ms_per_frame": 1e3 * writer.seconds / writer.frames_written,
             "writer_ms_per_frame_building": 1e3 * (writer.seconds - writer.seconds_flushing) / writer.frames_written,
             "writer_ms_per_frame_flushing": 1e3 * writer.seconds_flushing / writer.frames_written,
             "writer_us_per_step": 1e6 * writer.seconds / steps,
             "step_us_without": 1e6 * t_without[name] / steps, "step_us_with": 1e6 * t_with[name] / steps,
             "measured_us_per_step_difference": 1e6 * (t_with[name] - t_without[name]) / steps,
             "bonds_per_frame": contacts}
        r["writer_fraction_of_step"] = r["writer_us_per_step"] / r["step_us_without"]
        out["variants"][name] = r
        print(f"{name:40s}: {r['bytes_per_later_frame'] / 1e3:6.1f} kB/frame (first {first / 1e3:.0f} kB, "
              f"{contacts} bonds); writer {r['writer_ms_per_frame']:.2f} ms/frame ({r['writer_ms_per_frame_flushing']:.2f} "
              f"flushing) = {r['writer_us_per_step']:.2f} us/step = {100 * r['writer_fraction_of_step']:.1f} % of a "
              f"{r['step_us_without']:.1f} us step; with - without: {r['measured_us_per_step_difference']:+.2f} us/step")
    out["load_average_after"] = os.getloadavg()
    Path(args.out).parent.mkdir(parents=True, exist_ok=True)
    Path(args.out).write_text(json.dumps(out, indent=1) + "\n")
    return out


if __name__ == "__main__":
    main()
