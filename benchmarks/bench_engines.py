"""Engines side by side: the compiled engine against the numpy engine on the same scenes, one run.

For each scene, two simulations are built from the same arrays, one per engine, and settled for
the same number of steps (not timed); then timed segments of the same number of steps alternate
numpy / compiled / numpy / compiled (``--repeats`` each). The kernels are compiled (or loaded
from Numba's cache) before any timed segment; that time is reported on its own
(``compile_seconds``, and ``first_run_seconds``: the first compiled call in a fresh process).

Scenes: the paper's box (300 dimers, e = 0.6 sigma, the paper's law and rough walls, energy
ledger on, as ``granular repose`` runs it) and settled layers of disks (linear spring-dashpot with
friction, flat walls) at ``--sizes`` disks.

``--reference`` adds the reference engine (the textbook step, :mod:`granular.engine.reference`) to
the alternation, so that its cost is reported beside the others (it has no speed target).
``--engines numpy`` times only the engines named (the ratios need both numpy and compiled). Each
segment's process CPU time is recorded beside its wall time (``cpu_seconds``,
``steps_per_second_cpu_best``): on a machine shared with other jobs the wall time includes the time
the process waited for a core, the CPU time does not.

To compare commits, run the same script in each commit's checkout in alternated rounds (e.g.
``git worktree add /tmp/base 1df4982``, copy this file there if that commit's lacks a flag, and run
``cd /tmp/base && python benchmarks/bench_engines.py ...`` then the same in your checkout, several times);
the script imports the ``granular`` of the checkout it sits in.

Writes ``benchmarks/results/engines.json``: per scene, steps per second and site-steps per second
of each engine (best and median), the ratio compiled / numpy (and reference / numpy), and the largest position
difference between the two after the timed segments (they start equal and differ by rounding,
which grows in a dense pile; a sanity number, not a test).

Run: ``python benchmarks/bench_engines.py [--quick] [--sizes 1000,4000,16000] [--repeats 3] [--reference]
[--engines numpy,compiled] [--scenes box,disks]``.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import statistics
import subprocess
import sys
import time
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE))
sys.path.insert(0, str(HERE.parent))

from bench_engine import dimer_box, disk_box  # noqa: E402

import granular  # noqa: E402
from granular.io import git_commit  # noqa: E402


def _with_engine(factory, engine, **kw):
    sim = factory(**kw)
    sim.engine = engine
    return sim


def compare(name, factory, kw, settle, steps, repeats, engines=("numpy", "compiled")):
    sims = {e: _with_engine(factory, e, **kw) for e in engines}
    for e, sim in sims.items():
        sim.run(steps=settle)
    times = {e: [] for e in sims}
    cpu = {e: [] for e in sims}
    for _ in range(repeats):
        for e, sim in sims.items():
            t0, c0 = time.perf_counter(), time.process_time()
            sim.run(steps=steps)
            times[e].append(time.perf_counter() - t0)
            cpu[e].append(time.process_time() - c0)
    first = next(iter(sims.values()))
    n_sites = first.state.n_sites
    out = {"scene": name, "sites": n_sites, "bodies": first.state.n_bodies, "steps": steps,
           "settle_steps": settle, "dt": first.dt}
    for e in sims:
        best, med = min(times[e]), statistics.median(times[e])
        out[e] = {"seconds": times[e], "cpu_seconds": cpu[e], "steps_per_second_best": steps / best,
                  "steps_per_second_median": steps / med, "site_steps_per_second_best": steps * n_sites / best,
                  "steps_per_second_cpu_best": steps / min(cpu[e]),
                  "engine_report": {k: v for k, v in sims[e].engine_report().items()
                                    if k in ("engine", "engine_reason", "neighbour_builds")}}
    if "numpy" in sims and "compiled" in sims:
        out["ratio_compiled_over_numpy_best"] = min(times["numpy"]) / min(times["compiled"])
        out["ratio_compiled_over_numpy_median"] = (statistics.median(times["numpy"])
                                                   / statistics.median(times["compiled"]))
        out["max_position_difference"] = float(np.abs(sims["numpy"].state.q[:2] - sims["compiled"].state.q[:2]).max())
    if "reference" in sims and "numpy" in sims:
        out["ratio_reference_over_numpy_best"] = min(times["numpy"]) / min(times["reference"])
    return out


def _line(r, per_site: bool) -> str:
    """One printed line: each engine's best speed, and the compiled / numpy ratio when both ran."""
    key, unit, fmt = (("site_steps_per_second_best", "site-steps/s", ".3g") if per_site
                      else ("steps_per_second_best", "steps/s", ".0f"))
    parts = [f"{e} {r[e][key]:{fmt}} {unit}" for e in ("numpy", "compiled", "reference") if e in r]
    if "ratio_compiled_over_numpy_best" in r:
        parts.append(f"ratio {r['ratio_compiled_over_numpy_best']:.2f}")
    return f"{r['scene']}: " + ", ".join(parts)


def first_run_seconds() -> float:
    """Seconds of the first compiled run in a fresh process (Numba cache load, or compilation if cold)."""
    code = ("import time; t0 = time.perf_counter(); from granular.warmup import compile_kernels; "
            "compile_kernels(); print(time.perf_counter() - t0)")
    res = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    return float(res.stdout.strip().splitlines()[-1])


def main(argv=None):
    # opt in to the process-wide allocator setting (granular/_malloc.py); workers inherit it
    os.environ.setdefault("GRANULAR_MALLOC_TUNING", "1")
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="small sizes and few steps (a smoke test)")
    ap.add_argument("--sizes", default="1000,4000,16000", help="disk counts, comma-separated")
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--out", default=str(HERE / "results" / "engines.json"))
    ap.add_argument("--reference", action="store_true", help="time the reference engine too")
    ap.add_argument("--engines", default="numpy,compiled",
                    help="engines to time, comma-separated (default numpy,compiled; --reference adds reference)")
    ap.add_argument("--scenes", default="box,disks", help="scenes: box (the paper's), disks (--sizes)")
    a = ap.parse_args(argv)
    engines = tuple(e.strip() for e in a.engines.split(",") if e.strip()) + (("reference",) if a.reference else ())
    scenes = {s.strip() for s in a.scenes.split(",")}
    from granular.warmup import compile_kernels
    timed_compiled = "compiled" in engines
    t_first = first_run_seconds() if timed_compiled else None
    t_compile = compile_kernels() if timed_compiled else None
    sizes = [int(s) for s in a.sizes.split(",")] if not a.quick else [1000]
    results = []
    steps = 200 if a.quick else 2000
    if "box" in scenes:
        r = compare("paper box, 300 dimers", dimer_box, {"n": 300}, 200 if a.quick else 4000, steps, a.repeats,
                    engines)
        results.append(r)
        print(_line(r, per_site=False), flush=True)
    for n in sizes if "disks" in scenes else ():
        st = max(50, int(steps * 1000 / n)) if not a.quick else 50
        r = compare(f"disks, {n}", disk_box, {"n": n}, 200 if a.quick else 1000, st, a.repeats, engines)
        results.append(r)
        print(_line(r, per_site=True), flush=True)
    import numba
    doc = {"benchmark": "bench_engines", "granular_version": granular.__version__, "git_commit": git_commit(),
           "numba": numba.__version__, "numpy": np.__version__, "python": platform.python_version(),
           "machine": platform.machine(), "quick": a.quick, "repeats": a.repeats, "engines": list(engines),
           "first_run_seconds": t_first, "compile_seconds_this_process": t_compile, "results": results}
    Path(a.out).parent.mkdir(parents=True, exist_ok=True)
    Path(a.out).write_text(json.dumps(doc, indent=1))
    print(f"wrote {a.out}")


if __name__ == "__main__":
    main()
