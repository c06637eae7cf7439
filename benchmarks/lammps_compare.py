"""granular vs LAMMPS on the same scenes, in one run, alternating, on one core.

For each scene (``disks``, ``dimers``, ``pour``; see ``benchmarks/lammps_scenes.py``) and each size N
(number of sites = disks), two worker processes are started, one per code, both from the
same initial arrays: each builds the scene and settles it for the same number of steps
(not timed, one code after the other); then fixed segments of the same number of steps
are timed alternately, granular / LAMMPS / granular / LAMMPS (``--repeats`` each). The ``pour``
(disks dropped into the box, landing while they are timed) is not settled: each of its timed
segments starts again from the initial arrays (``--pour-time`` of simulated time, default 2.0: the
lower rows land and the pile grows while the upper ones still fall). A
process per code and size keeps the peak-memory numbers (peak resident size, VmHWM, minus
the resident size just before the scene is built) of one size from polluting another.

Writes ``benchmarks/results/lammps_compare.json``: versions, machine, and per scene and N
the timed steps, seconds, site-steps per second of both codes (best and median), their
ratio granular/LAMMPS, memory per site of both, and sanity numbers (mean height, kinetic
energy, contacts per site, ...) after settling and after the timed segments.

Run: ``python benchmarks/lammps_compare.py [--quick] [--sizes 1000,4000] [--scenes disks]``.
Needs ``pip install "lammps[mpi]"`` (LAMMPS with GRANULAR and RIGID; the mpi extra brings the
MPICH library its binary links to). Without LAMMPS the granular half still runs.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import resource
import statistics
import subprocess
import sys
import tempfile
import time
import traceback
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE))
sys.path.insert(0, str(HERE.parent))

from granular.io import portable_command  # noqa: E402

def _git_commit():
    from granular.io import git_commit
    return git_commit()


THREAD_VARS = ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS", "NUMEXPR_NUM_THREADS")

PHYSICS_DIFFERENCES = [
    "Lever arm: LAMMPS gran/hooke/history takes the tangential relative velocity and the torque with "
    "the particle radius as lever arm; granular uses the contact point at mid-overlap (radius - overlap/2). "
    "Relative difference of order overlap/radius (< 1% here).",
    "Coulomb cap: LAMMPS caps |f_t| at xmu*|f_n| (absolute value, so also while the damped normal force is "
    "tensile at the end of a contact); granular at mu*max(f_n, 0).",
    "Tangential spring: LAMMPS stores a 3-vector, adds v_t dt and projects it back on the tangent plane "
    "each step (its length shrinks by the projection); granular stores a scalar along the current tangent "
    "(the spring turns with the contact, its length kept).",
    "Walls: LAMMPS fix wall/gran xplane/yplane are infinite planes; granular FlatWall segments (both faces "
    "active, rounded ends) along the same lines; the same contacts inside the box.",
    "Rigid dimers: LAMMPS fix rigid/small integrates angular momentum with a quaternion (Richardson "
    "iteration); granular integrates the 2-D angle with velocity Verlet. Same mass (2) and, through the "
    "fix's infile, the same moment of inertia (granular's exact union of the two disks, "
    "0.487 for e = 0.6, m = 2); LAMMPS' own default for these two spheres would be 0.38 (point masses "
    "0.18 + 2 * 0.4 m r^2), and 0.43 with the 2-d disc value 0.5 m r^2.",
    "Disks: fix nve/sphere disc gives I = m r^2/2 like granular's Disk (LAMMPS' default is the sphere's 0.4 m r^2).",
    "Neighbour lists: both use skin 0.25 and rebuild when a site has moved more than half the skin; LAMMPS "
    "bins and also re-sorts atoms in memory every 1000 steps (its default), granular does not sort.",
]


# ============================================================================ worker side
def _rss_now() -> int:
    with open("/proc/self/statm") as f:
        return int(f.read().split()[1]) * os.sysconf("SC_PAGE_SIZE")


def _rss_peak() -> int:
    """Peak resident size of this process image: VmHWM (reset by exec).

    ``getrusage().ru_maxrss`` is not used: Linux keeps it across fork + exec, so a worker
    would inherit the parent's (larger) peak.
    """
    try:
        with open("/proc/self/status") as f:
            for line in f:
                if line.startswith("VmHWM:"):
                    return int(line.split()[1]) * 1024
    except OSError:
        pass
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss * 1024   # Linux: kilobytes


def _reset_peak() -> None:
    """Reset this process's peak resident size (VmHWM) to the current one (Linux: ``clear_refs`` 5)."""
    try:
        with open("/proc/self/clear_refs", "w") as fh:
            fh.write("5")
    except OSError:
        pass


def worker_main(a) -> None:
    proto = os.fdopen(os.dup(1), "w", buffering=1)
    os.dup2(2, 1)   # anything a library prints to stdout goes to stderr, not into the protocol

    def send(**msg):
        msg.setdefault("rss_now", _rss_now())
        msg.setdefault("rss_peak", _rss_peak())
        proto.write(json.dumps(msg) + "\n")
        proto.flush()

    try:
        if a.pin is not None:
            os.sched_setaffinity(0, {a.pin})
        import numpy as np  # noqa: F401
        import scipy.spatial  # noqa: F401  (used by the scene builder and the sanity numbers)
        import granular  # noqa: F401  (the scene builder asks it for the dimer's inertia)
        from lammps_scenes import GranularRunner, LammpsRunner, load_lammps, make_scene
        workdir = tempfile.mkdtemp(prefix="lammps_compare_")
        lmp = None
        if a.worker == "lammps":
            lmp = load_lammps()(cmdargs=["-log", os.path.join(workdir, "log.lammps"), "-screen", "none",
                                         "-nocite"])
        elif os.environ.get("GRANULAR_ENGINE", "auto") in ("auto", "compiled"):
            from granular.engine import numba_available
            if numba_available()[0]:           # load the compiled kernels first, as LAMMPS loads its library
                from granular.warmup import compile_kernels
                compile_kernels()
        _reset_peak()            # the peak of loading (LLVM, the kernel cache) is not the scene's
        baseline = _rss_now()   # libraries loaded, no scene yet
        peak_before = _rss_peak()
        t0 = time.perf_counter()
        scene = make_scene(a.scene, a.n, seed=a.seed)

        def build():
            if a.worker == "lammps":
                lmp.command("clear")
                return LammpsRunner(scene, lmp=lmp, workdir=workdir)
            return GranularRunner(scene)

        runner = build()
        send(event="ready", build_seconds=time.perf_counter() - t0, n_sites=scene.n_sites,
             n_bodies=scene.n_bodies, scene=scene.summary(), rss_baseline=baseline, rss_peak_before=peak_before)
        for line in sys.stdin:
            cmd = json.loads(line)
            op = cmd["op"]
            if op == "settle":
                t = time.perf_counter()
                runner.run(cmd["steps"])
                send(event="settled", seconds=time.perf_counter() - t, observe=runner.observe(), info=runner.info())
            elif op == "reset":                   # (the pour: the next segment starts from the initial arrays)
                del runner
                runner = build()
                send(event="reset")
            elif op == "time":
                c = time.process_time()
                t = time.perf_counter()
                runner.run(cmd["steps"])
                el = time.perf_counter() - t
                msg = {"seconds": el, "cpu_seconds": time.process_time() - c}
                if a.worker == "lammps":
                    msg["lammps_loop_seconds"] = _last_loop_time(runner.log)
                send(event="timed", **msg)
            elif op == "finish":
                send(event="finished", observe=runner.observe(), info=runner.info(), rss_baseline=baseline,
                     rss_peak=_rss_peak(), rss_now=_rss_now())
                break
            else:
                raise ValueError(f"unknown op {op!r}")
    except Exception:
        send(event="error", error=traceback.format_exc())
        raise SystemExit(1)


def _last_loop_time(log: str):
    import re
    try:
        m = re.findall(r"Loop time of ([\d.eE+-]+) on", open(log).read())
    except OSError:
        return None
    return float(m[-1]) if m else None


# ============================================================================ parent side
class Worker:
    """One code at one size in its own process, driven line by line (JSON)."""

    def __init__(self, code: str, scene: str, n: int, seed: int, pin, env):
        cmd = [sys.executable, str(Path(__file__).resolve()), "--worker", code, "--scene", scene, "--n", str(n),
               "--seed", str(seed)]
        if pin is not None:
            cmd += ["--pin", str(pin)]
        self.code = code
        self.p = subprocess.Popen(cmd, stdin=subprocess.PIPE, stdout=subprocess.PIPE, text=True, env=env)
        self.ready = self._read()

    def _read(self) -> dict:
        line = self.p.stdout.readline()
        if not line:
            self.p.wait()
            raise RuntimeError(f"{self.code} worker died (exit {self.p.returncode}); see stderr above")
        msg = json.loads(line)
        if msg.get("event") == "error":
            self.p.wait()
            raise RuntimeError(f"{self.code} worker failed:\n{msg['error']}")
        return msg

    def ask(self, op: str, **kw) -> dict:
        self.p.stdin.write(json.dumps({"op": op, **kw}) + "\n")
        self.p.stdin.flush()
        return self._read()

    def close(self):
        try:
            self.p.stdin.close()
        except OSError:
            pass
        try:
            self.p.wait(timeout=60)
        except subprocess.TimeoutExpired:
            self.p.kill()
            self.p.wait()


def _machine() -> dict:
    cpu = platform.processor()
    try:
        for line in open("/proc/cpuinfo"):
            if line.startswith("model name"):
                cpu = line.split(":", 1)[1].strip()
                break
    except OSError:
        pass
    mem = None
    try:
        mem = os.sysconf("SC_PAGE_SIZE") * os.sysconf("SC_PHYS_PAGES") / 2 ** 30
    except (ValueError, OSError):
        pass
    return {"platform": platform.platform(), "machine": platform.machine(), "cpu": cpu, "cores": os.cpu_count(),
            "memory_gib": mem, "load_average_at_start": list(os.getloadavg())}


def _versions() -> dict:
    import numpy
    import scipy
    import granular
    v = {"granular": granular.__version__, "numpy": numpy.__version__, "scipy": scipy.__version__,
         "python": platform.python_version(), "lammps": None}
    try:
        from importlib import metadata
        v["lammps_wheel"] = metadata.version("lammps")
        v["mpich_wheel"] = metadata.version("mpich")
    except Exception:
        pass
    return v


def _summ(seconds, steps, n):
    rates = [steps * n / s for s in seconds]
    return {"seconds": seconds, "site_steps_per_second": rates, "best_site_steps_per_second": max(rates),
            "median_site_steps_per_second": statistics.median(rates), "best_seconds": min(seconds),
            "steps_per_second_best": steps / min(seconds)}


def _mem(fin: dict, n: int) -> dict:
    delta = fin["rss_peak"] - fin["rss_baseline"]
    out = {"rss_baseline_mib": fin["rss_baseline"] / 2 ** 20, "rss_peak_mib": fin["rss_peak"] / 2 ** 20,
           "peak_delta_mib": delta / 2 ** 20, "bytes_per_site": delta / n}
    info = fin.get("info", {})
    if "lammps_dynamic_mbytes" in info:
        out["lammps_dynamic_mbytes"] = info["lammps_dynamic_mbytes"]
        out["lammps_dynamic_bytes_per_site"] = info["lammps_dynamic_mbytes"] * 2 ** 20 / n
    return out


def run_case(scene: str, n: int, a, env, settle_steps: int, timed_steps: int) -> dict:
    from lammps_scenes import FROM_START

    rec = {"n_sites_requested": n, "settle_steps": settle_steps, "timed_steps": timed_steps, "repeats": a.repeats,
           "load_average_before": list(os.getloadavg())}
    codes = ["granular"] + ([] if a.no_lammps else ["lammps"])
    workers = {}
    try:
        for c in codes:   # one at a time: never two heavy things at once
            workers[c] = Worker(c, scene, n, a.seed, a.pin, env)
        g = workers["granular"].ready
        rec.update(n_sites=g["n_sites"], n_bodies=g["n_bodies"], dt=g["scene"]["dt"], box=g["scene"]["box"])
        rec["build_seconds"] = {c: w.ready["build_seconds"] for c, w in workers.items()}
        settled = {c: w.ask("settle", steps=settle_steps) for c, w in workers.items()}
        rec["settle_seconds"] = {c: s["seconds"] for c, s in settled.items()}
        times = {c: [] for c in codes}
        cpu = {c: [] for c in codes}
        loops = []
        for _ in range(a.repeats):        # alternate: granular, LAMMPS, granular, LAMMPS
            for c in codes:
                if scene in FROM_START:
                    workers[c].ask("reset")
                m = workers[c].ask("time", steps=timed_steps)
                times[c].append(m["seconds"])
                cpu[c].append(m["cpu_seconds"])
                if c == "lammps":
                    loops.append(m.get("lammps_loop_seconds"))
        fins = {c: w.ask("finish") for c, w in workers.items()}
    finally:
        for w in workers.values():
            w.close()
    rec["load_average_after"] = list(os.getloadavg())
    ns = rec["n_sites"]
    for c in codes:
        rec[c] = _summ(times[c], timed_steps, ns)
        rec[c]["cpu_seconds"] = cpu[c]
        rec[c]["cpu_share"] = [cs / w for cs, w in zip(cpu[c], times[c])]   # < 1: the core was shared
        rec[c]["best_site_steps_per_cpu_second"] = max(timed_steps * ns / cs for cs in cpu[c])
        rec[c]["memory"] = _mem(fins[c], ns)
        rec[c]["info"] = fins[c]["info"]
    if "lammps" in codes:
        rec["lammps"]["lammps_loop_seconds"] = loops
        rec["ratio_granular_over_lammps"] = {
            "best": rec["granular"]["best_site_steps_per_second"] / rec["lammps"]["best_site_steps_per_second"],
            "median": rec["granular"]["median_site_steps_per_second"] / rec["lammps"]["median_site_steps_per_second"],
            "best_cpu_time": rec["granular"]["best_site_steps_per_cpu_second"]
                             / rec["lammps"]["best_site_steps_per_cpu_second"]}
        rec["memory_ratio_granular_over_lammps"] = (rec["granular"]["memory"]["bytes_per_site"]
                                                    / max(rec["lammps"]["memory"]["bytes_per_site"], 1.0))
    rec["sanity"] = {"after_settle": {c: s["observe"] for c, s in settled.items()},
                     "after_timing": {c: f["observe"] for c, f in fins.items()},
                     "note": "reported, not asserted: the codes start from identical arrays but contact "
                             "dynamics is chaotic, so only averages should agree"}
    if "lammps" in codes:
        rec["sanity"]["relative_difference_after_settle"] = _rel(settled["granular"]["observe"],
                                                                 settled["lammps"]["observe"])
    return rec


def _rel(g: dict, l: dict) -> dict:
    out = {}
    for k, vg in g.items():
        vl = l.get(k)
        if isinstance(vg, (int, float)) and isinstance(vl, (int, float)):
            den = max(abs(vg), abs(vl))
            out[k] = 0.0 if den == 0 else (vg - vl) / den
    return out


def _marginal(runs: list[dict], code: str):
    """Bytes per extra site between consecutive sizes (baseline noise cancels)."""
    out = []
    for r0, r1 in zip(runs, runs[1:]):
        if code in r0 and code in r1:
            d = (r1[code]["memory"]["peak_delta_mib"] - r0[code]["memory"]["peak_delta_mib"]) * 2 ** 20
            out.append({"from": r0["n_sites"], "to": r1["n_sites"], "bytes_per_site": d / (r1["n_sites"] - r0["n_sites"])})
    return out


def main(argv=None):
    # opt in to the process-wide allocator setting (granular/_malloc.py); workers inherit it
    os.environ.setdefault("GRANULAR_MALLOC_TUNING", "1")
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    from lammps_scenes import add_common_arguments
    p.add_argument("--quick", action="store_true", help="smoke test: small N, few steps (< 2 minutes)")
    add_common_arguments(p, sizes=None, scenes="disks,dimers", repeats=2, timed_site_steps=None, out=None, help={
        "sizes": "comma-separated site counts (default 1000,4000,16000,64000; quick: 400,1000)",
        "settle_time": "settling before timing, in time units, for every scene (default: 1.5 for disks, "
                       "2.0 for dimers; quick: a tenth of that); steps = time/dt",
        "timed_site_steps": "site-steps per timed segment: steps = max(100, this/N) (default 1.5e7; quick 5e5)",
        "repeats": "timed segments per code, alternating (default %(default)s)",
        "out": "JSON output (default benchmarks/results/lammps_compare.json; --quick: lammps_compare_quick.json)"})
    p.add_argument("--pin", type=int, default=None, help="pin both workers to this CPU (os.sched_setaffinity)")
    p.add_argument("--pour-time", type=float, default=2.0,
                   help="the pour scene: simulated time of each timed segment, from the initial arrays "
                        "(default %(default)s: 10 000 steps; quick: a tenth)")
    p.add_argument("--figure", type=Path, default=None,
                   help="figure (default benchmarks/figures/lammps_speed.png; --quick: lammps_speed_quick.png)")
    p.add_argument("--replot", action="store_true", help="only redraw the figure from the existing JSON")
    # internal: worker mode
    p.add_argument("--worker", choices=["granular", "lammps"], help=argparse.SUPPRESS)
    p.add_argument("--scene", help=argparse.SUPPRESS)
    p.add_argument("--n", type=int, help=argparse.SUPPRESS)
    a = p.parse_args(argv)
    if a.worker:
        return worker_main(a)

    out = Path(a.out or HERE / "results" / ("lammps_compare_quick.json" if a.quick else "lammps_compare.json"))
    fig_path = a.figure or HERE / "figures" / ("lammps_speed_quick.png" if a.quick else "lammps_speed.png")
    if a.replot:
        plot(json.loads(out.read_text()), fig_path)
        print(f"wrote {fig_path}")
        return None
    from lammps_scenes import DT, FROM_START, SETTLE_TIME
    sizes = [int(s) for s in (a.sizes or ("400,1000" if a.quick else "1000,4000,16000,64000")).split(",")]
    scenes = [s.strip() for s in a.scenes.split(",") if s.strip()]
    settle_time = {s: (0.0 if s in FROM_START else a.settle_time if a.settle_time is not None
                       else SETTLE_TIME[s] * (0.1 if a.quick else 1.0)) for s in scenes}
    target = a.timed_site_steps if a.timed_site_steps is not None else (5e5 if a.quick else 1.5e7)
    env = dict(os.environ)
    for v in THREAD_VARS:
        env[v] = "1"
    os.environ.update({v: "1" for v in THREAD_VARS})
    res = {"description": "granular vs LAMMPS (gran/hooke/history), same scene, same initial arrays, same dt, "
                          "one core each, timed segments alternating granular/LAMMPS; site-steps/s = sites x "
                          "steps / wall-clock seconds of the timed segment",
           "command": Path(sys.argv[0]).name + " " + portable_command(argv if argv is not None else sys.argv[1:],
                                                                            HERE.parent),
           "time": time.strftime("%Y-%m-%dT%H:%M:%S"), "versions": _versions(), "machine": _machine(),
           "git_commit": _git_commit(),
           "threads": {v: env[v] for v in THREAD_VARS},
           "openblas_env": {k: os.environ.get(k) for k in ("OPENBLAS_CORETYPE", "OPENBLAS_L2_SIZE")},
           "settings": {"quick": a.quick, "sizes": sizes, "scenes": scenes, "settle_time": settle_time,
                        "timed_site_steps_target": target, "repeats": a.repeats, "seed": a.seed, "pin": a.pin,
                        "lammps_run": "serial (1 MPI rank, no mpirun, no OpenMP suffix), via its Python module"},
           "timing_method": "wall-clock (perf_counter) of each timed segment in the worker; site_steps_per_second "
                            "uses it. cpu_seconds (process_time) of the same segment is reported beside it: "
                            "cpu_share = cpu/wall < 1 means the core was shared with other load, and "
                            "best_site_steps_per_cpu_second is then the less load-sensitive number "
                            "(caches and memory bandwidth are still shared)",
           "physics_differences": PHYSICS_DIFFERENCES,
           "memory_method": "per process: peak RSS (VmHWM; getrusage's ru_maxrss survives fork+exec) at the end minus the current RSS just before the "
                            "scene is built (libraries already loaded); one process per code and size. LAMMPS' "
                            "own 'info memory' accounting is reported beside it. Small N are dominated by "
                            "allocator granularity: see marginal_bytes_per_site.",
           "scenes": {}}
    if not a.no_lammps:
        try:
            from lammps_scenes import load_lammps
            lmp = load_lammps()(cmdargs=["-log", "none", "-screen", "none", "-nocite"])
            res["versions"]["lammps"] = lmp.version()
            res["versions"]["lammps_packages"] = {k: bool(lmp.has_package(k)) for k in ("GRANULAR", "RIGID")}
            lmp.close()
        except Exception as e:
            res["lammps_error"] = f"{type(e).__name__}: {e}"
            print(f"LAMMPS unavailable ({res['lammps_error']}); running granular only", file=sys.stderr)
            a.no_lammps = True
    out.parent.mkdir(parents=True, exist_ok=True)
    t_start = time.perf_counter()
    for scene in scenes:
        dt = DT[scene]
        settle_steps = int(round(settle_time[scene] / dt))
        block = res["scenes"].setdefault(scene, {"dt": dt, "settle_time": settle_time[scene],
                                                 "settle_steps": settle_steps, "runs": []})
        for n in sizes:
            timed = max(100, int(round(target / n)))
            if scene in FROM_START:                   # the pour: a fixed span of simulated time from the start
                timed = int(round(a.pour_time * (0.1 if a.quick else 1.0) / dt))
            print(f"[{time.perf_counter() - t_start:7.1f}s] {scene} N={n}: settle {settle_steps} steps, "
                  f"time {a.repeats} x {timed} steps per code", file=sys.stderr, flush=True)
            try:
                rec = run_case(scene, n, a, env, settle_steps, timed)
            except Exception as e:
                rec = {"n_sites_requested": n, "error": f"{type(e).__name__}: {e}"}
                print(rec["error"], file=sys.stderr)
            block["runs"].append(rec)
            if "ratio_granular_over_lammps" in rec:
                g, l_ = rec["granular"], rec["lammps"]
                print(f"    granular {g['best_site_steps_per_second']:.3g}  LAMMPS {l_['best_site_steps_per_second']:.3g}"
                      f" site-steps/s  ratio {rec['ratio_granular_over_lammps']['best']:.3f}  memory "
                      f"{g['memory']['bytes_per_site']:.0f} / {l_['memory']['bytes_per_site']:.0f} B/site, cpu share "
                      f"{min(g['cpu_share']):.2f} / {min(l_['cpu_share']):.2f}",
                      file=sys.stderr, flush=True)
            ok = [r for r in block["runs"] if "error" not in r]
            block["marginal_bytes_per_site"] = {c: _marginal(ok, c) for c in ("granular", "lammps")}
            res["total_seconds"] = time.perf_counter() - t_start
            out.write_text(json.dumps(res, indent=2))   # after every case: a partial run leaves its results
    print_table(res)
    plot(res, fig_path)
    print(f"wrote {out} ({res['total_seconds']:.0f} s) and {fig_path}")


def _engine_of(res: dict) -> str:
    """The granular engine the runs used (results written before engines existed: ``"numpy"``)."""
    for block in res["scenes"].values():
        for r in block["runs"]:
            e = (r.get("granular") or {}).get("info", {}).get("engine")
            if isinstance(e, dict):
                e = e.get("engine")
            if e:
                return str(e)
    return "numpy"


def plot(res: dict, path: Path) -> None:
    """Throughput of both codes, their ratio, and granular's cost per site-step against N (one figure)."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, (a0, a1, a2) = plt.subplots(1, 3, figsize=(16, 4.8))
    colours = {"disks": "tab:blue", "dimers": "tab:orange", "pour": "tab:green"}
    sizes = sorted({r["n_sites"] for b in res["scenes"].values() for r in b["runs"] if "error" not in r})
    ref_n = 4000 if 4000 in sizes else (sizes[0] if sizes else 4000)     # (the scaling panel's reference size)
    for scene, block in res["scenes"].items():
        runs = [r for r in block["runs"] if "error" not in r]
        if not runs:
            continue
        c = colours.get(scene, "k")
        n = np.array([r["n_sites"] for r in runs])
        g = np.array([r["granular"]["best_site_steps_per_second"] for r in runs])
        a0.loglog(n, g, "o-", color=c, label=f"granular, {scene}")
        if all(r.get("lammps") for r in runs):
            l_ = np.array([r["lammps"]["best_site_steps_per_second"] for r in runs])
            a0.loglog(n, l_, "s--", color=c, mfc="none", label=f"LAMMPS, {scene}")
            a1.semilogx(n, g / l_, "o-", color=c, label=scene)
        ref = n == ref_n
        if ref.any() and len(n) > 1:
            a2.semilogx(n, g[ref][0] / g, "o-", color=c, label=f"granular, {scene}")
            if all(r.get("lammps") for r in runs):
                a2.semilogx(n, l_[ref][0] / l_, "s--", color=c, mfc="none", label=f"LAMMPS, {scene}")
    engine = _engine_of(res)
    a0.set(xlabel="N (sites)", ylabel="site-steps per second (best segment)",
           title=f"throughput, one core (granular: {engine} engine)")
    a1.axhline(1.0, color="k", lw=0.8)
    if engine == "compiled":
        a1.axhline(2.0, color="k", lw=0.8, ls=":")
        a1.set(xlabel="N (sites)", ylabel="granular / LAMMPS", title="ratio (target: >= 2 at every N)",
               ylim=(0, None))
        a2.axhline(1.2, color="k", lw=0.8, ls=":")
        a2.set(xlabel="N (sites)", ylabel=f"cost per site-step / cost at N = {ref_n:,}".replace(",", " "),
               title="scaling (target <= 1.2 against N = 4 000)")
    else:
        a1.axhline(0.5, color="k", lw=0.8, ls=":")
        a1.set(xlabel="N (sites)", ylabel="granular / LAMMPS", title="ratio (targets: disks >= 0.5, >= 1 from "
               "16 000;\n dimers >= 1)", ylim=(0, None))
        a2.axhline(1.25, color="k", lw=0.8, ls=":")
        a2.set(xlabel="N (sites)", ylabel=f"cost per site-step / cost at N = {ref_n:,}".replace(",", " "),
               title="scaling (target <= 1.25 against N = 4 000)")
    if len(sizes) < 2:                       # (no scaling from one size: say so rather than draw an empty frame)
        for line in a2.get_lines():
            line.remove()
        a2.set(yticks=[], xticks=[])
        a2.text(0.5, 0.5, "one size only: no scaling to draw\n(pass two or more --sizes, 4000 among them)",
                transform=a2.transAxes, ha="center", va="center")
    for ax in (a0, a1, a2):
        ax.grid(True, which="both", alpha=0.3)
        if ax.get_legend_handles_labels()[0]:
            ax.legend(fontsize=8)
    what = {"pour": "disks poured into a box", "disks": "dense 2-D pile", "dimers": "dense 2-D pile"}
    scenes = ", ".join(dict.fromkeys(what.get(sc, sc) for sc in res["scenes"]))
    fig.suptitle(f"granular {res['versions'].get('granular')} ({res.get('git_commit')}) vs LAMMPS "
                 f"{res['versions'].get('lammps')}: {scenes}, gran/hooke/history, same dt "
                 f"({res['time'][:10]}, {res['machine'].get('cpu')})", fontsize=10)
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=110)
    plt.close(fig)


def print_table(res: dict) -> None:
    print(f"{'scene':7} {'N':>6} {'steps':>6} {'granular s-s/s':>15} {'LAMMPS s-s/s':>13} {'ratio':>7} "
          f"{'g B/site':>9} {'L B/site':>9}")
    for scene, block in res["scenes"].items():
        for r in block["runs"]:
            if "error" in r:
                print(f"{scene:7} {r['n_sites_requested']:>6} error: {r['error']}")
                continue
            g = r["granular"]
            l_ = r.get("lammps")
            print(f"{scene:7} {r['n_sites']:>6} {r['timed_steps']:>6} {g['best_site_steps_per_second']:>15.3g} "
                  f"{(l_['best_site_steps_per_second'] if l_ else float('nan')):>13.3g} "
                  f"{(r['ratio_granular_over_lammps']['best'] if l_ else float('nan')):>7.3f} "
                  f"{g['memory']['bytes_per_site']:>9.0f} "
                  f"{(l_['memory']['bytes_per_site'] if l_ else float('nan')):>9.0f}")


if __name__ == "__main__":
    main()
