"""Work-precision of a macroscopic observable: the angle of repose as the time step is refined.

The paper's experiment (pour, remove the right wall, let the pile come to rest, fit the slope) on
the reduced scene ``PaperScene().quick()`` (60 dimers, e = 0.6 sigma, box 10 sigma), for each
integrator in ``--integrators`` and each time step ``dt = f * t_c`` with ``f`` in ``--fractions``
(t_c the grain-grain contact time; the default scene uses f = 0.028), over ``--seeds`` seeds.

A pile is chaotic: a one-ulp change in dt moves one pile's angle by degrees (docs/paper.md), so
no single run converges; what converges is the *distribution* over seeds. Per (integrator, f)
the script records every run's LSQ angle, force evaluations and wall time, and the mean and its
standard error over seeds; the error plotted is |mean - reference| where the reference is the
mean of the finest velocity-Verlet runs, with the reference's and the point's standard errors
combined as the error bar. The conclusion to read off: where the error falls inside the seed
scatter, a smaller time step buys nothing for this observable.

Writes ``benchmarks/results/repose_dt.json`` and ``docs/figures/work_precision_repose.png``.

Run: ``python benchmarks/repose_dt.py`` (about 8 minutes on two cores: 3 integrators x 4 steps x
4 seeds = 48 repose runs), ``--quick`` (2 integrators x 2 steps x 2 seeds, a minute;
writes ``repose_dt_quick.json``), ``--replot`` to redraw from the JSON.
"""

from __future__ import annotations

import argparse
import concurrent.futures as cf
import json
import math
import os
import platform
import sys
import time
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE.parent))

from granular.io import git_commit, portable_command  # noqa: E402


def one(integrator: str, fraction: float, seed: int) -> dict:
    """One repose run; returns the angle, cost and ledger accuracy (or the error)."""
    import warnings

    from granular.errors import GranularWarning
    from granular.experiments import run_repose
    from granular.experiments.presets import PaperScene

    scene = PaperScene().quick().with_(integrator=integrator, dt_fraction=fraction)
    t0 = time.perf_counter()
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", GranularWarning)
            res = run_repose(scene, seed)
    except Exception as err:   # a diverged run is a result too
        return {"integrator": integrator, "fraction": fraction, "seed": seed, "ok": False,
                "error": f"{type(err).__name__}: {err}"[:300], "wall_time": time.perf_counter() - t0}
    sim = res.pop("_sim")
    return {"integrator": integrator, "fraction": fraction, "seed": seed, "ok": True,
            "angle": res["angle"]["lsq"]["angle"], "stderr": res["angle"]["lsq"]["stderr"],
            "evaluations": int(sim.n_evaluations), "steps": int(sim.state.step),
            "wall_time": time.perf_counter() - t0,
            "ledger_relative_error": (res.get("energy_ledger") or {}).get("relative_error")}


def aggregate(runs: list[dict], reference: tuple[str, float]) -> dict:
    groups: dict = {}
    for r in runs:
        groups.setdefault((r["integrator"], r["fraction"]), []).append(r)
    agg = {}
    for (integ, f), rs in groups.items():
        ok = [r for r in rs if r["ok"]]
        a = np.array([r["angle"] for r in ok])
        agg[f"{integ}@{f:g}"] = {
            "integrator": integ, "fraction": f, "runs": len(rs), "ok": len(ok),
            "mean_angle": float(a.mean()) if a.size else None,
            "sem": float(a.std(ddof=1) / math.sqrt(a.size)) if a.size > 1 else None,
            "evaluations": float(np.mean([r["evaluations"] for r in ok])) if ok else None,
            "wall_time": float(np.mean([r["wall_time"] for r in ok])) if ok else None,
            "ledger_relative_error": float(np.median([r["ledger_relative_error"] for r in ok
                                                      if r["ledger_relative_error"] is not None])) if ok else None}
    ref = agg.get(f"{reference[0]}@{reference[1]:g}")
    for v in agg.values():
        if ref and v["mean_angle"] is not None and ref["mean_angle"] is not None:
            v["error"] = abs(v["mean_angle"] - ref["mean_angle"])
            v["error_bar"] = math.hypot(v["sem"] or 0.0, ref["sem"] or 0.0)
    return agg


def plot(data: dict, path: Path) -> None:
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    agg = data["aggregate"]
    fig, (ax1, ax2) = plt.subplots(1, 2, figsize=(11, 4.2))
    for integ in data["settings"]["integrators"]:
        pts = sorted((v for v in agg.values() if v["integrator"] == integ and v["mean_angle"] is not None),
                     key=lambda v: v["fraction"])
        if not pts:
            continue
        f = np.array([p["fraction"] for p in pts])
        m = np.array([p["mean_angle"] for p in pts])
        s = np.array([p["sem"] or 0.0 for p in pts])
        ax1.errorbar(f, m, yerr=s, marker="o", capsize=3, label=integ)
        cost = np.array([p["evaluations"] for p in pts])
        err = np.array([p.get("error", np.nan) for p in pts])
        bar = np.array([p.get("error_bar", 0.0) for p in pts])
        ax2.errorbar(cost, err, yerr=bar, marker="o", capsize=3, label=integ)
    ax1.set_xscale("log")
    ax1.set_xlabel("time step dt / t_c")
    ax1.set_ylabel("angle of repose (deg), mean ± s.e. over seeds")
    ax1.axvline(0.02 * math.sqrt(2), color="0.6", ls=":", label="default dt")
    ax1.legend(fontsize=8)
    ax2.set_xscale("log")
    ax2.set_ylim(bottom=0.0)
    ax2.set_xlabel("force evaluations per run")
    ax2.set_ylabel("|mean angle - reference| (deg)")
    ax2.set_title(f"reference: {data['settings']['reference'][0]} at dt = {data['settings']['reference'][1]:g} t_c",
                  fontsize=9)
    ax2.legend(fontsize=8)
    fig.suptitle(f"Angle of repose vs time step, PaperScene().quick(), {data['settings']['seeds']} seeds "
                 f"(git {data['git_commit']})", fontsize=10)
    fig.tight_layout()
    fig.savefig(path, dpi=110)


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("--integrators", default="velocity-verlet,symplectic-euler,gear3")
    p.add_argument("--fractions", default="0.1,0.056,0.028,0.014")
    p.add_argument("--seeds", type=int, default=4)
    p.add_argument("--workers", type=int, default=2)
    p.add_argument("--quick", action="store_true")
    p.add_argument("--replot", action="store_true")
    p.add_argument("--out", default=None)
    p.add_argument("--figure", default=None)
    a = p.parse_args(argv)
    if a.quick:
        a.integrators, a.fractions, a.seeds = "velocity-verlet,symplectic-euler", "0.1,0.028", 2
    out = Path(a.out or HERE / "results" / ("repose_dt_quick.json" if a.quick else "repose_dt.json"))
    fig = Path(a.figure or (HERE / "figures" / "work_precision_repose_quick.png" if a.quick
                            else HERE.parent / "docs" / "figures" / "work_precision_repose.png"))
    if a.replot:
        plot(json.loads(out.read_text()), fig)
        print(f"redrew {fig}")
        return 0
    integrators = a.integrators.split(",")
    fractions = [float(x) for x in a.fractions.split(",")]
    reference = ("velocity-verlet", min(fractions))
    jobs = [(i, f, s) for s in range(1, a.seeds + 1) for i in integrators for f in fractions]
    t0 = time.perf_counter()
    runs = []
    with cf.ProcessPoolExecutor(a.workers) as ex:
        for r in ex.map(one, *zip(*jobs)):
            runs.append(r)
            print(f"{r['integrator']:>17} f={r['fraction']:<6g} seed {r['seed']}: "
                  + (f"{r['angle']:.2f} deg, {r['evaluations']} evaluations, {r['wall_time']:.1f} s" if r["ok"]
                     else r["error"][:80]), flush=True)
    data = {"about": __doc__.split("\n")[0], "command": "python benchmarks/repose_dt.py "
            + portable_command(argv or sys.argv[1:], HERE.parent),
            "git_commit": git_commit(), "time": time.strftime("%Y-%m-%dT%H:%M:%S"),
            "machine": {"platform": platform.platform(), "cores": os.cpu_count()},
            "settings": {"integrators": integrators, "fractions": fractions, "seeds": a.seeds,
                         "scene": "PaperScene().quick()", "reference": list(reference), "workers": a.workers},
            "elapsed_seconds": time.perf_counter() - t0, "runs": runs,
            "aggregate": aggregate(runs, reference)}
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(json.dumps(data, indent=1))
    fig.parent.mkdir(parents=True, exist_ok=True)
    plot(data, fig)
    print(f"wrote {out} and {fig} in {data['elapsed_seconds']:.0f} s")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
