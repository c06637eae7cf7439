"""Issue 23's speed table at one commit: every measurement of its §2 and §5, one run, resumable.

The targets of issue 23 are spread over several benchmarks, each written for its own question. This
driver runs all of them **at one commit** (the tree it is run from; the commit and whether the tree is
clean are recorded), one after the other so that none shares the cores with another, and writes one
table that puts each number beside its target:

========================  ==========================================================================
step                      what it runs (each writes ``<out>/<step>.json``)
========================  ==========================================================================
``pour``                  ``lammps_compare.py --scenes pour --sizes 16000,64000 --repeats 3``: the loose
                          pour against LAMMPS serial (target: compiled >= 2.0x at 16k, 64k and 256k)
``pour_256k``             the same at 256 000 disks, ``--repeats 2`` (about 16 min)
``dense``                 ``lammps_compare.py --scenes disks,dimers --sizes 16000,64000 --repeats 2``:
                          the settled piles (target: unchanged or better)
``threads_pour``          ``threads_compare.py --scenes pour --sizes 16000,64000 --ranks 1,2``: 2 threads
                          against 1, and against LAMMPS on 2 MPI ranks (targets: >= 1.7x and >= 1.5x)
``engines``               ``bench_engines.py``: compiled against numpy on the paper's box and on disks
``user_law``              ``user_law.py``: the same law as a ScalarLaw and built in (target: ratio <= 1.1)
``oversubscribe``         ``oversubscribe.py --sites 16000 --rounds 3``: threads and processes that share
                          the cores (target: an oversubscribed pair in proportion, about 1x, not 20x)
``ab_box``, ``ab_disks``  ``ab_worktrees.py BASE . --scene box|disks --rounds 6``: this tree against the
                          commit ``--base`` (checked out once into a detached worktree), side by side
                          (target: no regression)
========================  ==========================================================================

A step whose JSON is already in ``--out`` is skipped, so a run that was stopped resumes where it stopped
(``--redo STEP`` runs one again). Then ``table.md`` and ``table.json`` are written from whatever JSON is
there. The numbers are only as good as the machine is quiet: the load average is recorded before and
after each step, and the run should be started with nothing else running (the benchmarks' ratios are
side by side in one run each, but a loaded machine still moves them). Run::

    python benchmarks/speed_table.py --out benchmarks/results/speed_table_s19 --base bf9b3a1
    python benchmarks/speed_table.py --out benchmarks/results/speed_table_s19 --table-only   # redraw

``--only pour,user_law`` runs a subset; ``--quick`` passes each benchmark's smoke-test sizes (minutes,
for checking the driver, never for the table).
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

HERE = Path(__file__).resolve().parent
ROOT = HERE.parent

#: step name -> (command arguments after ``python``, quick variant's arguments); ``{out}`` is the step's JSON
#: path, ``{fig}`` a figure beside it (lammps_compare would otherwise redraw the committed
#: ``benchmarks/figures/lammps_speed.png`` from this run alone), ``{base}`` the base tree (the ab steps only)
STEPS = {
    "pour": (["benchmarks/lammps_compare.py", "--scenes", "pour", "--sizes", "16000,64000", "--repeats", "3",
              "--out", "{out}", "--figure", "{fig}"],
             ["benchmarks/lammps_compare.py", "--quick", "--scenes", "pour", "--out", "{out}", "--figure", "{fig}"]),
    "pour_256k": (["benchmarks/lammps_compare.py", "--scenes", "pour", "--sizes", "256000", "--repeats", "2",
                   "--out", "{out}", "--figure", "{fig}"],
                  ["benchmarks/lammps_compare.py", "--quick", "--scenes", "pour", "--sizes", "2000", "--out",
                   "{out}", "--figure", "{fig}"]),
    "dense": (["benchmarks/lammps_compare.py", "--scenes", "disks,dimers", "--sizes", "16000,64000", "--repeats",
               "2", "--out", "{out}", "--figure", "{fig}"],
              ["benchmarks/lammps_compare.py", "--quick", "--scenes", "disks,dimers", "--out", "{out}", "--figure",
               "{fig}"]),
    "threads_pour": (["benchmarks/threads_compare.py", "--scenes", "pour", "--sizes", "16000,64000", "--repeats",
                      "3", "--ranks", "1,2", "--no-adapt-threads", "--out", "{out}"],
                     ["benchmarks/threads_compare.py", "--scenes", "pour", "--sizes", "2000", "--repeats", "1",
                      "--ranks", "1,2", "--no-adapt-threads", "--out", "{out}"]),
    "engines": (["benchmarks/bench_engines.py", "--out", "{out}"],
                ["benchmarks/bench_engines.py", "--quick", "--out", "{out}"]),
    "user_law": (["benchmarks/user_law.py", "--out", "{out}"],
                 ["benchmarks/user_law.py", "--disks", "1000", "--steps", "500", "--rounds", "2", "--out", "{out}"]),
    "oversubscribe": (["benchmarks/oversubscribe.py", "--sites", "16000", "--rounds", "3", "--out", "{out}"],
                      ["benchmarks/oversubscribe.py", "--sites", "2000", "--steps", "500", "--rounds", "1",
                       "--no-sweep", "--out", "{out}"]),
    "ab_box": (["benchmarks/ab_worktrees.py", "{base}", ".", "--scene", "box", "--rounds", "6", "--out", "{out}"],
               ["benchmarks/ab_worktrees.py", "{base}", ".", "--scene", "box", "--rounds", "1", "--steps", "200",
                "--segments", "1", "--out", "{out}"]),
    "ab_disks": (["benchmarks/ab_worktrees.py", "{base}", ".", "--scene", "disks", "--rounds", "6", "--out",
                  "{out}"],
                 ["benchmarks/ab_worktrees.py", "{base}", ".", "--scene", "disks", "--rounds", "1", "--steps", "50",
                  "--segments", "1", "--out", "{out}"]),
}


def _git(*args) -> str:
    return subprocess.run(["git", *args], cwd=ROOT, capture_output=True, text=True, check=False).stdout.strip()


def _base_tree(rev: str) -> Path:
    """A detached worktree of ``rev`` (made once, kept in the system's temporary folder for later steps)."""
    path = Path(tempfile.gettempdir()) / f"granular-base-{rev}"
    if not (path / "granular").is_dir():
        subprocess.run(["git", "worktree", "add", "--detach", str(path), rev], cwd=ROOT, check=True)
    return path


def run_step(name: str, out: Path, quick: bool, base: str | None) -> dict:
    """Run one step in a subprocess (from the repository's root); returns its record of the run."""
    args = STEPS[name][1 if quick else 0]
    target = out / f"{name}.json"
    if out.resolve().is_relative_to(ROOT):           # (relative inside the repository: no absolute path in records)
        target = Path(os.path.relpath(target.resolve(), ROOT))
    if "{base}" in " ".join(args):
        if base is None:
            return {"step": name, "skipped": "no --base given"}
        base_path = str(_base_tree(base))
    else:
        base_path = ""
    fig = target.with_suffix(".png")              # (lammps_compare's figure beside its JSON, not over the committed one)
    cmd = [sys.executable] + [a.replace("{out}", str(target)).replace("{fig}", str(fig)).replace("{base}", base_path)
                              for a in args]
    load0 = os.getloadavg()
    t0 = time.perf_counter()
    print(f"[speed_table] {name}: {' '.join(cmd[1:])}", flush=True)
    proc = subprocess.run(cmd, cwd=ROOT, check=False)
    shown = [a.replace(str(out), "<out>").replace(base_path or "\0", "<base>") for a in cmd[1:]]
    return {"step": name, "command": "python " + " ".join(shown), "returncode": proc.returncode,
            "commit": _git("rev-parse", "--short", "HEAD"), "granular_tree": _git("rev-parse", "--short", "HEAD:granular"),
            "wall_seconds": time.perf_counter() - t0, "load_average_before": list(load0),
            "load_average_after": list(os.getloadavg())}


def _load(out: Path, name: str):
    f = out / f"{name}.json"
    return json.loads(f.read_text()) if f.exists() else None


def _lammps_rows(doc, scene_filter=None):
    rows = []
    for scene, sc in (doc or {}).get("scenes", {}).items():
        if scene_filter and scene not in scene_filter:
            continue
        for run in sc.get("runs", []):
            r = run.get("ratio_granular_over_lammps") or {}
            rows.append((scene, run.get("n_sites"), r.get("median"), r.get("best")))
    return rows


def table(out: Path, base: str | None) -> tuple[str, dict]:
    """``table.md`` and ``table.json`` from the steps' JSON in ``out`` (missing steps are shown as missing)."""
    rows = []                     # (measure, value, target, met, step)

    def add(measure, value, target, met, step):
        rows.append({"measure": measure, "value": value, "target": target,
                     "met": None if met is None else bool(met), "step": step})

    for step, scenes in (("pour", None), ("pour_256k", None)):
        doc = _load(out, step)
        if doc is None:
            add(f"loose pour vs LAMMPS serial ({step})", "missing", ">= 2.0x (stretch 3.0x)", None, step)
        for scene, n, med, best in _lammps_rows(doc, scenes):
            add(f"{scene}, {n} disks: granular / LAMMPS serial", f"{med:.2f}x median ({best:.2f}x best)",
                ">= 2.0x (stretch 3.0x)", med >= 2.0, step)
    doc = _load(out, "dense")
    if doc is None:
        add("settled piles vs LAMMPS serial", "missing", "unchanged or better", None, "dense")
    for scene, n, med, best in _lammps_rows(doc):
        add(f"settled {scene}, {n} sites: granular / LAMMPS serial", f"{med:.2f}x median ({best:.2f}x best)",
            "unchanged or better (see ab_*)", None, "dense")
    doc = _load(out, "threads_pour")
    if doc is None:
        add("pour, 2 threads", "missing", ">= 1.7x one thread, >= 1.5x LAMMPS 2 ranks", None, "threads_pour")
    for key, case in (doc or {}).get("cases", {}).items():
        sp = case["granular"].get("speedup_median")
        add(f"{key}: 2 threads / 1 thread", f"{sp:.2f}x median", ">= 1.7x", sp >= 1.7, "threads_pour")
        r2 = case.get("ratio_granular_2_threads_over_lammps_2_ranks")
        if r2 is not None:
            add(f"{key}: granular 2 threads / LAMMPS 2 ranks", f"{r2:.2f}x", ">= 1.5x", r2 >= 1.5, "threads_pour")
    doc = _load(out, "engines")
    if doc is None:
        add("compiled / numpy", "missing", "(reported)", None, "engines")
    for r in (doc or {}).get("results", []):
        add(f"{r['scene']}: compiled / numpy", f"{r['ratio_compiled_over_numpy_median']:.2f}x median", "(reported)",
            None, "engines")
    doc = _load(out, "user_law")
    if doc is None:
        add("a user's ScalarLaw / the built-in law", "missing", "<= 1.1", None, "user_law")
    else:
        med, best = doc["ratio_user_over_builtin_median"], doc["ratio_user_over_builtin_best"]
        add("a user's ScalarLaw / the built-in law, time", f"{med:.3f} median ({best:.3f} best)", "<= 1.1",
            med <= 1.1, "user_law")
    doc = _load(out, "oversubscribe")
    if doc is None:
        add("oversubscribed pair / fitting pair", "missing", "about 1 (in proportion), not 20x", None, "oversubscribe")
    for k, v in (doc or {}).get("ratios", {}).items():
        target = ("about 1 (in proportion), not 20x" if k.startswith(("pair-2", "busy-2", "sweep"))
                  else "(reported)")
        met = v <= 1.5 if target.startswith("about") else None
        add(k, f"{v:.2f}", target, met, "oversubscribe")
    for step in ("ab_box", "ab_disks"):
        doc = _load(out, step)
        if doc is None:
            add(f"{step}: this tree / base", "missing", "no regression", None, step)
            continue
        med, best = doc["ratio_new_over_base_median"], doc["ratio_new_over_base_best"]
        add(f"{doc['scene']}: this tree / {base or 'base'} (steps per CPU second)", f"{med:.3f} median ({best:.3f} best)",
            "no regression (>= 0.98)", med >= 0.98, step)
    runs = json.loads((out / "runs.json").read_text()) if (out / "runs.json").exists() else {}
    lines = ["| measure | value | target | met | step (command) |", "|---|---|---|---|---|"]
    for r in rows:
        met = {True: "yes", False: "**no**", None: ""}[r["met"]]
        cmd = runs.get(r["step"], {}).get("command", "")
        lines.append(f"| {r['measure']} | {r['value']} | {r['target']} | {met} | `{r['step']}`: `{cmd}` |")
    meta = runs.get("_meta", {})
    trees = sorted({r.get("granular_tree") for k, r in runs.items() if k != "_meta" and r.get("granular_tree")})
    same = (f" Every step ran the same `granular/` (tree `{trees[0]}`)." if len(trees) == 1 else
            f" The steps ran different `granular/` trees ({', '.join(trees)}): see `runs.json`." if trees else "")
    head = (f"# Issue 23's speed table at one commit\n\nCommit `{meta.get('commit', '?')}`"
            f"{' (tree not clean)' if meta.get('dirty') else ''}, base of the A/B `{base or meta.get('base')}`; "
            f"written by `python benchmarks/speed_table.py --out {meta.get('out', '<out>')}`. Each step's JSON is "
            "beside this file; `runs.json` has each step's command, wall time and the load average before and "
            "after it." + same + "\n\n")
    return head + "\n".join(lines) + "\n", {"rows": rows, "runs": runs}


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", type=Path, required=True, help="folder for the steps' JSON and the table")
    ap.add_argument("--base", default=None, help="commit to A/B against (the ab_* steps; none: skipped)")
    ap.add_argument("--only", default=None, help="comma-separated steps to run (default: all)")
    ap.add_argument("--redo", default="", help="comma-separated steps to run again even if their JSON exists")
    ap.add_argument("--quick", action="store_true", help="the benchmarks' smoke-test sizes (checks the driver)")
    ap.add_argument("--table-only", action="store_true", help="only write the table from the JSON there")
    a = ap.parse_args(argv)
    only = a.only.split(",") if a.only else list(STEPS)
    unknown = [s for s in only + [s for s in a.redo.split(",") if s] if s not in STEPS]
    if unknown:
        ap.error(f"--only/--redo: unknown step(s) {unknown}; the steps are {', '.join(STEPS)}")
    out = a.out
    out.mkdir(parents=True, exist_ok=True)
    runs_file = out / "runs.json"
    runs = json.loads(runs_file.read_text()) if runs_file.exists() else {}
    rel = os.path.relpath(out.resolve(), ROOT)
    runs["_meta"] = {"commit": _git("rev-parse", "--short", "HEAD"),
                     "granular_tree": _git("rev-parse", "--short", "HEAD:granular"), "dirty": bool(_git("status", "--porcelain",
                     "--", "granular", "benchmarks/*.py")), "base": a.base, "out": rel, "quick": a.quick}
    if not a.table_only:
        for name in only:
            if (out / f"{name}.json").exists() and name not in a.redo.split(","):
                print(f"[speed_table] {name}: done before, skipped ({name}.json is there)")
                continue
            runs[name] = run_step(name, out, a.quick, a.base)
            runs_file.write_text(json.dumps(runs, indent=1) + "\n")
    runs_file.write_text(json.dumps(runs, indent=1) + "\n")
    md, doc = table(out, a.base)
    (out / "table.md").write_text(md)
    (out / "table.json").write_text(json.dumps(doc, indent=1) + "\n")
    print(md)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
