r"""How close the compiled engine comes to this machine's memory-bandwidth bound.

Two measurements in one run, one core:

1. **A STREAM probe** (McCalpin's kernels, compiled with Numba, one thread): ``copy`` (a = b,
   16 bytes per element), ``triad`` (a = b + s c, 24 bytes per element) and a ``gather``
   triad through a random permutation (a[i] = b[p[i]] + s c[i], 32 bytes per element: the
   access pattern of a contact loop that reads bodies in contact order), over array sizes from
   L2 to main memory. Bandwidth = bytes per element x elements / best time of ``--repeats``.

2. **The compiled engine** on the dense settled disk piles of ``lammps_compare.py`` at several
   N: site-steps per second, and the bytes the step must move at least once, ``bytes_per_step``
   from :meth:`granular.Simulation.engine_report` (every array the step reads or writes:
   body state, forces, site positions, the candidate list and the contact memory, each counted
   once per step). ``bytes_per_step x steps/s`` is the traffic the engine sustains; divided by
   the main-memory triad bandwidth it is the **fraction of the bandwidth bound** (1.0: the step
   runs as fast as streaming its working set from memory allows). Where the working set fits in
   the 32 MiB L3 the bound does not apply (the engine may exceed "1.0" there); the figure says so.

Run::

    python benchmarks/bandwidth.py                   # ~2 min; results/bandwidth.json, figures/bandwidth.png
    python benchmarks/bandwidth.py --sizes 4000,64000,256000 --steps 300

Numbers are reported as measured on the shared two-core machine; compare ratios within one run.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import sys
import time
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE))
sys.path.insert(0, str(HERE.parent))

from granular.io import portable_command  # noqa: E402


def _kernels():
    import numba as nb

    @nb.njit(cache=True, fastmath=True)
    def copy(a, b):
        for i in range(a.size):
            a[i] = b[i]

    @nb.njit(cache=True, fastmath=True)
    def triad(a, b, c, s):
        for i in range(a.size):
            a[i] = b[i] + s * c[i]

    @nb.njit(cache=True, fastmath=True)
    def gather(a, b, c, p, s):
        for i in range(a.size):
            a[i] = b[p[i]] + s * c[i]

    return copy, triad, gather


def stream(sizes, repeats: int) -> list[dict]:
    """Best-of-``repeats`` bandwidth [GB/s] of copy, triad and gather at each array length."""
    copy, triad, gather = _kernels()
    out = []
    rng = np.random.default_rng(0)
    for n in sizes:
        a, b, c = np.zeros(n), rng.random(n), rng.random(n)
        p = rng.permutation(n).astype(np.int64)
        copy(a[:8], b[:8]), triad(a[:8], b[:8], c[:8], 3.0), gather(a[:8], b[:8], c[:8], p[:8] % 8, 3.0)
        row = {"n": int(n), "bytes_per_array": int(8 * n)}
        for name, fn, args, per in (("copy", copy, (a, b), 16), ("triad", triad, (a, b, c, 3.0), 24),
                                    ("gather", gather, (a, b, c, p, 3.0), 32)):
            reps = max(repeats, int(2e8 // max(n, 1) // 8))          # at least ~0.1 s of work for small arrays
            best = float("inf")
            for _ in range(min(reps, 200)):
                t0 = time.perf_counter()
                fn(*args)
                best = min(best, time.perf_counter() - t0)
            row[name] = per * n / best / 1e9
        out.append(row)
        print(f"stream n = {n:>10,d} ({8 * n / 2**20:8.2f} MiB per array): copy {row['copy']:6.1f}  triad "
              f"{row['triad']:6.1f}  gather {row['gather']:6.1f} GB/s", flush=True)
    return out


def engine(sizes, settle: int, steps: int) -> list[dict]:
    """Site-steps/s and bytes per step of the compiled engine on the dense disk piles."""
    os.environ["GRANULAR_ENGINE"] = "compiled"
    from lammps_scenes import GranularRunner, make_scene

    out = []
    for n in sizes:
        runner = GranularRunner(make_scene("disks", n))
        runner.run(settle)                                      # compile (cached), settle, build the lists
        t0 = time.perf_counter()
        runner.run(steps)
        sec = time.perf_counter() - t0
        rep = runner.sim.engine_report()
        if rep.get("engine") != "compiled":
            raise SystemExit(f"bandwidth.py: the compiled engine did not run ({rep.get('engine_reason')})")
        bps = int(rep["bytes_per_step"])
        row = {"n_sites": int(n), "steps": steps, "seconds": sec, "steps_per_second": steps / sec,
               "site_steps_per_second": n * steps / sec, "bytes_per_step": bps,
               "bytes_per_site_step": bps / n, "traffic_GB_per_s": bps * steps / sec / 1e9,
               "working_set_MiB": bps / 2**20}
        out.append(row)
        print(f"engine n = {n:>7,d}: {row['site_steps_per_second'] / 1e6:6.2f} M site-steps/s, "
              f"{row['bytes_per_site_step']:6.0f} B/site-step, {row['traffic_GB_per_s']:6.2f} GB/s, working set "
              f"{row['working_set_MiB']:7.1f} MiB", flush=True)
    return out


def plot(res: dict, path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(7.5, 5.2))
    st = res["stream"]
    mib = [r["bytes_per_array"] * 3 / 2**20 for r in st]      # the triad's working set: three arrays
    for k, name in enumerate(("copy", "triad", "gather")):
        ax.plot(mib, [r[name] for r in st], marker="o", ms=3, label=f"STREAM {name} (Numba, 1 thread)")
    eng = res["engine"]
    ax.plot([r["working_set_MiB"] for r in eng], [r["traffic_GB_per_s"] for r in eng], marker="s", color="k",
            ls="none", ms=7, label="compiled engine: bytes per step x steps/s (dense disk piles)")
    for r in eng:
        ax.annotate(f"N = {r['n_sites']:,}\n{100 * r['fraction_of_bound']:.0f} % of bound",
                    (r["working_set_MiB"], r["traffic_GB_per_s"]), textcoords="offset points", xytext=(6, 4),
                    fontsize=7)
    ax.set_xscale("log")
    ax.set_yscale("log")
    from matplotlib.ticker import FuncFormatter, NullFormatter
    ax.yaxis.set_major_formatter(FuncFormatter(lambda v, _: f"{v:g}"))
    ax.yaxis.set_minor_formatter(NullFormatter())
    ax.axvline(32, color="0.5", ls=":", lw=1)
    ax.text(32, 1.05, " L3 = 32 MiB", fontsize=7, color="0.4", va="bottom", transform=ax.get_xaxis_transform())
    ax.set_xlabel("working set / MiB")
    ax.set_ylabel("bandwidth / GB/s")
    ax.set_title("memory bandwidth of this machine and the traffic the compiled engine sustains", fontsize=9)
    ax.legend(fontsize=7, loc="upper center", bbox_to_anchor=(0.5, -0.14), ncol=2, frameon=False)
    ax.grid(alpha=0.3, which="both")
    fig.tight_layout()
    fig.savefig(path, dpi=130)
    plt.close(fig)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--sizes", default="4000,16000,64000,256000", help="engine: numbers of disks")
    ap.add_argument("--settle", type=int, default=7500,
                    help="engine: steps before timing (7500: the settle time of lammps_compare.py, 1.5 time units)")
    ap.add_argument("--steps", type=int, default=400, help="engine: timed steps")
    ap.add_argument("--repeats", type=int, default=5, help="STREAM: best of this many")
    ap.add_argument("--out", default=str(HERE / "results" / "bandwidth.json"))
    ap.add_argument("--figure", default=str(HERE / "figures" / "bandwidth.png"))
    ap.add_argument("--plot-only", action="store_true", help="redraw the figure from --out, measure nothing")
    a = ap.parse_args(argv)
    if a.plot_only:
        plot(json.loads(Path(a.out).read_text()), Path(a.figure))
        return 0
    sizes = [int(s) for s in a.sizes.split(",")]
    st = stream([2**k for k in range(14, 27, 2)], a.repeats)
    eng = engine(sizes, a.settle, a.steps)
    dram = st[-1]["triad"]                                       # 3 x 512 MiB: main memory
    for r in eng:
        r["fraction_of_bound"] = r["traffic_GB_per_s"] / dram
        r["in_cache"] = r["working_set_MiB"] < 32
    res = {"command": "python benchmarks/bandwidth.py " + portable_command(argv or sys.argv[1:], HERE.parent),
           "machine": {"cpu": platform.processor() or platform.machine(), "cores": os.cpu_count()},
           "dram_triad_GB_per_s": dram, "stream": st, "engine": eng,
           "note": "fraction_of_bound = traffic / main-memory triad bandwidth; below the L3 size the bound "
                   "does not apply"}
    try:
        import subprocess

        res["git_commit"] = subprocess.run(["git", "rev-parse", "--short", "HEAD"], capture_output=True, text=True,
                                           cwd=HERE).stdout.strip()
    except OSError:
        pass
    Path(a.out).parent.mkdir(parents=True, exist_ok=True)
    Path(a.out).write_text(json.dumps(res, indent=2))
    plot(res, Path(a.figure))
    print(f"main-memory triad {dram:.1f} GB/s; " + ", ".join(
        f"N = {r['n_sites']:,}: {100 * r['fraction_of_bound']:.0f} %" for r in eng) + f"; wrote {a.out}, {a.figure}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
