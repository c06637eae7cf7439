"""Memory per site of the compiled engine on the ``disks`` scene of ``lammps_compare.py``, and where it goes.

For each N a fresh worker process (like ``lammps_compare.py``'s) loads the libraries and the
compiled kernels, notes its resident size (RSS), builds the scene with
:func:`lammps_scenes.make_scene` and :class:`lammps_scenes.GranularRunner` (the same scene, the
same ``Simulation``), then runs it the way ``lammps_compare.py`` does, in phases:

``build``   the scene's arrays and the ``Simulation``;
settling    ``--steps`` compiled steps (default 7 500, lammps_compare's settling), in pieces: the first step
            (the initial-overlap check, the space sort, the first list), the steps up to the first
            re-sort (list rebuilds as the layer falls), the step that ends with the re-sort (step 2 000),
            the rest (two more re-sorts);
``observe`` :meth:`GranularRunner.observe` and ``info`` (``lammps_compare.py`` calls them after settling);
``timed``   ``--repeats`` segments of ``--timed-steps`` (default lammps_compare's max(100, 1.5e7 / N)),
            then observe and info again.

Peak RSS (VmHWM) is reset at the start of each phase (``/proc/self/clear_refs``) and read at its
end, so each phase has its own peak; the largest of them minus the RSS before ``build`` is the
number ``lammps_compare.py`` reports (its ``memory_method``: VmHWM at the end minus the RSS before
the scene), divided by N. The environment is ``lammps_compare.py``'s: ``GRANULAR_MALLOC_TUNING=1``,
one thread, ``GRANULAR_ENGINE=compiled``.

After those phases (not counted in that number) the worker takes the breakdown: the ``nbytes`` of
every array the compiled engine holds (:meth:`CompiledEngine.memory_report
<granular.engine.compiled.CompiledEngine.memory_report>`), of the simulation's state, of the
integrator and of the numpy engine (which keeps the contact memory Python sees). The transients
(a list rebuild inside the compiled steps, the re-sort, the hand-over of the contact memory after a
chunk) show as the RSS growth of the phase they happen in: with ``GRANULAR_MALLOC_TUNING=1`` freed
memory stays resident, so the RSS is the high-water mark of the heap, fragmentation included.

Writes ``benchmarks/results/memory_probe.json``: per ``--label`` and N, the phases (RSS before and
after, peak, all in bytes), ``bytes_per_site`` (the lammps_compare number), the breakdown (bytes),
candidate rows and list capacity per site, the neighbour builds and re-sorts, and SHA-1s of the final
``q`` and ``v`` (the trajectory, to compare labels). Bytes, not seconds: a busy machine
does not change them (only the allocator's history does, a little).

Run: ``python benchmarks/memory_probe.py [--sizes 16000,64000,256000] [--steps 7500] [--label after]``
(``--label`` names the entry in the JSON, so a before/after pair can live in one file).
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import time
from pathlib import Path

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE))
sys.path.insert(0, str(HERE.parent))

from granular.io import portable_command  # noqa: E402

THREAD_VARS = ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS", "NUMEXPR_NUM_THREADS")


# ============================================================================ worker side
def _rss_now() -> int:
    with open("/proc/self/statm") as f:
        return int(f.read().split()[1]) * os.sysconf("SC_PAGE_SIZE")


def _rss_peak() -> int:
    """VmHWM of this process (bytes): the peak resident size since the last reset."""
    with open("/proc/self/status") as f:
        for line in f:
            if line.startswith("VmHWM:"):
                return int(line.split()[1]) * 1024
    raise RuntimeError("no VmHWM in /proc/self/status (Linux only)")


def _reset_peak() -> None:
    """Reset VmHWM to the current RSS (Linux: ``clear_refs`` 5)."""
    with open("/proc/self/clear_refs", "w") as fh:
        fh.write("5")


class Phases:
    """Each ``with phases("name"):`` block gets its own peak RSS (VmHWM reset at its start)."""

    def __init__(self):
        self.rows = []

    def __call__(self, name: str):
        phases = self

        class _Phase:
            def __enter__(self):
                _reset_peak()
                self.before = _rss_now()
                self.t0 = time.perf_counter()
                return self

            def __exit__(self, *exc):
                phases.rows.append({"phase": name, "rss_before": self.before, "rss_after": _rss_now(),
                                    "rss_peak": _rss_peak(), "seconds": time.perf_counter() - self.t0})
                return False
        return _Phase()


def _array_bytes(obj, seen: set, depth: int = 3) -> int:
    """Bytes of the numpy arrays reachable from ``obj`` (its attributes, lists, tuples, dicts), each buffer once.

    Objects whose id is in ``seen`` are not entered (put the Simulation and the engine there, so that
    the integrator's back-reference to its simulation does not count the whole simulation again).
    """
    import numpy as np
    if id(obj) in seen:
        return 0
    if isinstance(obj, np.ndarray):
        base = obj
        while isinstance(base.base, np.ndarray):
            base = base.base
        if id(base) in seen:
            return 0
        seen.add(id(base))
        return int(base.nbytes)
    if depth <= 0 or isinstance(obj, (str, bytes, int, float, bool, type(None))):
        return 0
    if isinstance(obj, dict):
        items = list(obj.values())
    elif isinstance(obj, (list, tuple)):
        items = list(obj)
    elif hasattr(obj, "__dict__") and not isinstance(obj, type):
        items = list(vars(obj).values())
    else:
        return 0
    return sum(_array_bytes(x, seen, depth - 1) for x in items)


def worker_main(a) -> None:
    import numpy as np
    import scipy.spatial  # noqa: F401  (lammps_compare's worker imports it before the baseline too)

    import granular  # noqa: F401
    from granular.warmup import compile_kernels
    from lammps_scenes import GranularRunner, make_scene
    compile_kernels()
    phases = Phases()
    _reset_peak()
    baseline = _rss_now()
    with phases("build"):
        scene = make_scene("disks", a.n, seed=a.seed)
        runner = GranularRunner(scene)
    sim = runner.sim
    # the settling steps in pieces, so that the RSS growth of each is seen: the first step (the initial-overlap
    # check, the space sort, the first list), the steps up to the re-sort (list rebuilds), the step whose end
    # re-sorts (resort_every: a new order, new arrays, a new list), the rest
    every = int(sim.resort_every)
    timed = a.timed_steps if a.timed_steps is not None else max(100, int(round(1.5e7 / a.n)))
    cuts = [("first step", 1)]
    if a.steps > every:
        cuts += [("steps to the re-sort", every - 2), ("re-sort step", 1), ("rest of settling", a.steps - every)]
    else:
        cuts += [("rest of settling", a.steps - 1)]
    for name, steps in cuts:
        with phases(name):
            runner.run(steps)
    with phases("observe"):
        runner.observe()
        runner.info()
    with phases("timed"):
        for _ in range(a.repeats):
            runner.run(timed)
        runner.observe()
        runner.info()
    peak = max(r["rss_peak"] for r in phases.rows)
    n = scene.n_sites
    eng = sim.engine_choice.compiled
    engine = eng.memory_report()
    seen: set = {id(sim), id(eng), id(sim.engine_choice)}
    python = {"state": _array_bytes(sim.state, seen), "integrator": _array_bytes(sim.integrator, seen),
              "numpy_engine (contact memory Python sees)": _array_bytes(sim.numpy_engine, seen)}
    rows = int(eng.lists[0][-1])
    start, J, H = eng.lists
    rep = sim.engine_report()
    out = {"n_sites": n, "n_bodies": scene.n_bodies, "steps": a.steps, "timed_steps": timed, "repeats": a.repeats,
           "rss_baseline": baseline, "rss_peak": peak, "peak_delta": peak - baseline,
           "bytes_per_site": (peak - baseline) / n, "phases": phases.rows,
           "engine_arrays": engine, "engine_arrays_total": int(sum(engine.values())),
           "python_arrays": python, "python_arrays_total": int(sum(python.values())),
           "candidate_rows": rows, "candidate_rows_per_site": rows / n,
           "J_capacity_per_site": J.shape[0] / n, "history_size": int(H.shape[0]),
           "neighbour_builds": int(rep["neighbour_builds"]), "body_sorts": int(rep["body_sorts"]),
           "q_sha1": _sha1(sim.state.q), "v_sha1": _sha1(sim.state.v)}
    print(json.dumps(out))


def _sha1(a) -> str:
    import hashlib

    import numpy as np
    return hashlib.sha1(np.ascontiguousarray(a).tobytes()).hexdigest()


# ============================================================================ parent side
def run_size(n: int, a) -> dict:
    env = dict(os.environ, GRANULAR_MALLOC_TUNING="1", GRANULAR_ENGINE="compiled",
               PYTHONPATH=os.pathsep.join([str(HERE.parent)] + [p for p in [os.environ.get("PYTHONPATH")] if p]))
    for v in THREAD_VARS:
        env[v] = "1"
    cmd = [sys.executable, str(Path(__file__).resolve()), "--worker", "--n", str(n), "--steps", str(a.steps),
           "--repeats", str(a.repeats), "--seed", str(a.seed)]
    if a.timed_steps is not None:
        cmd += ["--timed-steps", str(a.timed_steps)]
    r = subprocess.run(cmd, capture_output=True, text=True, env=env)
    if r.returncode != 0:
        raise RuntimeError(f"worker N={n} failed:\n{r.stderr[-3000:]}")
    return json.loads(r.stdout.strip().splitlines()[-1])


def print_run(rec: dict) -> None:
    n = rec["n_sites"]
    print(f"N={n}: {rec['bytes_per_site']:.0f} B/site (peak delta {rec['peak_delta'] / 2**20:.1f} MiB); "
          f"rows/site {rec['candidate_rows_per_site']:.2f}, J capacity/site {rec['J_capacity_per_site']:.2f}, "
          f"builds {rec['neighbour_builds']}, sorts {rec['body_sorts']}")
    base = rec["rss_baseline"]
    for p in rec["phases"]:
        print(f"  phase {p['phase']:20} before {(p['rss_before'] - base) / n:7.0f}  peak {(p['rss_peak'] - base) / n:7.0f}"
              f"  after {(p['rss_after'] - base) / n:7.0f} B/site  ({p['seconds']:.1f} s)")
    print(f"  engine arrays {rec['engine_arrays_total'] / n:.0f} B/site:")
    for k, v in sorted(rec["engine_arrays"].items(), key=lambda kv: -kv[1]):
        if v / n >= 0.5:
            print(f"    {k:14} {v / n:7.1f}")
    print(f"  python-side arrays {rec['python_arrays_total'] / n:.0f} B/site: "
          + ", ".join(f"{k} {v / n:.0f}" for k, v in rec["python_arrays"].items()))


def main(argv=None):
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--sizes", default="16000,64000,256000", help="comma-separated site counts")
    p.add_argument("--steps", type=int, default=7500,
                   help="settling steps (default 7500: lammps_compare's settle time 1.5 / dt 2e-4, three re-sorts)")
    p.add_argument("--timed-steps", type=int, default=None,
                   help="steps of each timed segment (default lammps_compare's: max(100, 1.5e7 / N))")
    p.add_argument("--repeats", type=int, default=2, help="timed segments (lammps_compare's default 2)")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--label", default="current", help="key of this set of runs in the JSON")
    p.add_argument("--out", type=Path, default=HERE / "results" / "memory_probe.json")
    p.add_argument("--worker", action="store_true", help=argparse.SUPPRESS)
    p.add_argument("--n", type=int, help=argparse.SUPPRESS)
    a = p.parse_args(argv)
    if a.worker:
        return worker_main(a)
    from granular.io import git_commit
    res = json.loads(a.out.read_text()) if a.out.exists() else {}
    res.setdefault("description", "compiled engine, disks scene of lammps_compare.py: peak RSS (VmHWM) minus RSS "
                                  "before the scene, per site, one fresh process per N; breakdown of the arrays "
                                  "held (nbytes) and transients (see benchmarks/memory_probe.py)")
    entry = {"command": "python benchmarks/memory_probe.py " + portable_command(
        argv if argv is not None else sys.argv[1:], HERE.parent),
             "time": time.strftime("%Y-%m-%dT%H:%M:%S"), "git_commit": git_commit(), "runs": []}
    res.setdefault("labels", {})[a.label] = entry
    # a first small worker fills Numba's cache if the kernels changed: a worker that compiles them would
    # leave the compiler's freed memory in its heap before the baseline, and its scene would fit in it
    run_size(1000, argparse.Namespace(steps=10, timed_steps=10, repeats=1, seed=a.seed))
    for n in [int(s) for s in a.sizes.split(",") if s.strip()]:
        rec = run_size(n, a)
        print_run(rec)
        entry["runs"].append(rec)
        a.out.parent.mkdir(parents=True, exist_ok=True)
        a.out.write_text(json.dumps(res, indent=2))
    print(f"wrote {a.out}")


if __name__ == "__main__":
    main()
