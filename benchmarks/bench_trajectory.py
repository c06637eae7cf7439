"""The GSD trajectory writer's cost per step and file size per frame, side by side in one run.

The paper's scene (:class:`granular.presets.PaperScene`, 300 dimers) is poured and, in one
simulation, runs blocks of ``--block`` steps alternately with and without a
:class:`granular.trajectory.TrajectoryWriter` attached (ABBA order, so that the settling pour,
whose cost per step changes with time, is shared evenly). Reported: steps/s with and without the
writer, the writer's own wall time per frame (``writer.seconds``), its cost per step at
``--every``, and the file size per frame, for the writer variants (contacts on/off, float32/float64).

    python benchmarks/bench_trajectory.py                  # ~1-2 min on 2 cores
    python benchmarks/bench_trajectory.py --engine numpy

Output: ``benchmarks/results/trajectory.json``.
"""

from __future__ import annotations

import argparse
import json
import tempfile
import time
from pathlib import Path

import numpy as np

from granular.presets import PaperScene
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
    ap.add_argument("--block", type=int, default=10_000, help="steps per block")
    ap.add_argument("--pairs", type=int, default=6, help="with/without pairs per variant")
    ap.add_argument("--out", default=str(Path(__file__).parent / "results" / "trajectory.json"))
    args = ap.parse_args(argv)

    sim = scene_sim(args.engine)
    sim.run(steps=2000)                      # compile / warm up, grains start falling
    tmp = Path(tempfile.mkdtemp())
    variants = {"contacts, float32, flush every frame": dict(contacts=True, precision="single"),
                "contacts, float32, flush every 5 s": dict(contacts=True, precision="single", flush_seconds=5.0),
                "no contacts, float32, flush every frame": dict(contacts=False, precision="single"),
                "no contacts, float32, flush every 5 s": dict(contacts=False, precision="single", flush_seconds=5.0),
                "contacts, float64, flush every 5 s": dict(contacts=True, precision="double", flush_seconds=5.0)}
    out = {"scene": "PaperScene() 300 dimers (600 sites, 300 wall spheres), poured", "engine": sim.engine_report()["engine"]
           if "engine" in sim.engine_report() else args.engine, "every": args.every, "block_steps": args.block,
           "pairs": args.pairs, "variants": {}}
    for name, kw in variants.items():
        path = tmp / (name.replace(", ", "_").replace(" ", "_") + ".gsd")
        writer = TrajectoryWriter(path, every=args.every, **kw)
        t_with, t_without, steps_with = 0.0, 0.0, 0
        for k in range(args.pairs):
            order = (True, False) if k % 2 == 0 else (False, True)
            for on in order:
                if on:
                    sim.attach(writer, every=args.every)
                t0 = time.perf_counter()
                sim.run(steps=args.block)
                dt = time.perf_counter() - t0
                if on:
                    sim.observers[:] = [(o, e) for o, e in sim.observers if o is not writer]
                    t_with += dt
                    steps_with += args.block
                else:
                    t_without += dt
        writer.close()
        with read_trajectory(path) as traj:
            n = len(traj)
            contacts = int(np.mean([len(traj[i].bonds) for i in range(0, n, max(1, n // 5))]))
        size = path.stat().st_size
        first = _first_frame_bytes(path)
        steps = args.pairs * args.block
        r = {"frames": n, "file_bytes": size, "bytes_per_frame": size / n, "first_frame_bytes": first,
             "bytes_per_later_frame": (size - first) / max(1, n - 1),
             "writer_ms_per_frame_building": 1e3 * (writer.seconds - writer.seconds_flushing) / writer.frames_written,
             "writer_ms_per_frame_flushing": 1e3 * writer.seconds_flushing / writer.frames_written,
             "steps_per_s_with": steps / t_with, "steps_per_s_without": steps / t_without,
             "writer_seconds_per_frame": writer.seconds / writer.frames_written,
             "writer_us_per_step": 1e6 * writer.seconds / steps_with,
             "measured_us_per_step_difference": 1e6 * (t_with - t_without) / steps,
             "step_us_without": 1e6 * t_without / steps, "bonds_per_frame": contacts}
        r["writer_fraction_of_run"] = r["writer_us_per_step"] / r["step_us_without"]
        out["variants"][name] = r
        print(f"{name:40s}: {r['bytes_per_later_frame'] / 1e3:6.1f} kB/frame (first {first / 1e3:.0f} kB), writer {1e3 * r['writer_seconds_per_frame']:.2f} "
              f"ms/frame = {r['writer_us_per_step']:.2f} us/step ({100 * r['writer_fraction_of_run']:.1f} % of a "
              f"{r['step_us_without']:.1f} us step); steps/s {r['steps_per_s_with']:.0f} with, "
              f"{r['steps_per_s_without']:.0f} without; {contacts} bonds/frame")
    Path(args.out).parent.mkdir(parents=True, exist_ok=True)
    Path(args.out).write_text(json.dumps(out, indent=1) + "\n")
    return out


if __name__ == "__main__":
    main()
