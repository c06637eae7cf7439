# ---
# jupyter:
#   jupytext:
#     formats: py:percent,ipynb
#     text_representation:
#       extension: .py
#       format_name: percent
# ---

# %% [markdown]
# # 6. Reproducing Fig. 5: the angle of repose against the elongation
#
# Gallas and Sokolowski's main result is their Fig. 5: the angle of repose of piles of dimers (two
# disks of diameter $\sigma$ whose centres are $e$ apart) against the elongation $e$. In their words:
# "for $e$ less than about 0.5 there is relatively small variation of the angle. However, after this
# *non-sphericity threshold* the angle increases quite rapidly". Slightly elongated grains behave like
# disks; strongly elongated ones build much steeper piles.
#
# One run of the experiment is tutorial 5 (`run_repose`). Fig. 5 is many runs: every elongation,
# several seeds each, averaged. `granular.experiments.sweep.run_sweep` does that: it runs every (elongation,
# seed) pair on any `concurrent.futures` executor, writes each result to its own JSON file the moment
# it finishes, and writes a summary table with the mean and standard error per elongation.
#
# Our full sweep (11 elongations x 5 seeds on the paper's 300-grain scene, `docs/data/fig5_summary.json`,
# reported on the paper page of the documentation, `docs/paper.md`) takes about 9 CPU-minutes on the
# compiled engine. Here we run a **reduced sweep**:
# 6 elongations x 2 seeds on `PaperScene().quick()` (60 grains in a box 10 σ wide), a few minutes on
# a laptop with two cores; `GRANULAR_FAST=1` runs 2 elongations x 1 seed on a tiny scene (24 grains)
# in seconds. Then we set it beside the full sweep and ask honestly what either of them shows.

# %%
import json
import math
import os
import tempfile
from pathlib import Path

import numpy as np

import granular
from granular.io import read_json
from granular.experiments.presets import PaperScene
from granular.experiments.sweep import run_sweep

FAST = os.environ.get("GRANULAR_FAST") == "1"
WORKERS = int(os.environ.get("GRANULAR_WORKERS", min(2, os.cpu_count() or 1)))

if FAST:
    scene = PaperScene().quick().with_(n_grains=24, box_width=6.0, floor_length=30.0,
                                       rest_threshold=1e-3, dt_fraction=0.06)
    elongations, seeds, workers = [0.0, 0.6], [1], 1
else:
    scene = PaperScene().quick()
    elongations, seeds, workers = [0.0, 0.2, 0.4, 0.6, 0.8, 1.0], [1, 2], WORKERS
print(f"{len(elongations)} elongations x {len(seeds)} seeds on {scene.n_grains} grains, box {scene.box_width} σ, "
      f"floor {scene.floor_length} σ, rest threshold {scene.rest_threshold}; {workers} worker(s)")

# %% [markdown]
# ## What the threshold would mean
#
# Why 0.5? A dimer is two overlapping disks of radius $r = \sigma/2$. Its length is $\sigma + e$ (aspect
# ratio $1 + e/\sigma$), and where the two disks cross it has a **waist**: the half-width there is
# $\sqrt{r^2 - e^2/4}$, so the notch on each side is
#
# $$ \text{depth}(e) = r - \sqrt{r^2 - e^2/4}, $$
#
# from 0 for a disk to $r$ at $e = \sigma$ (two disks touching at a point). A neighbour's disk can sit
# in the notch and lock the two grains against rolling and sliding past each other; the paper calls
# $e \ge 0.5$ "eccentricities which maximize the roughness of the grains". The notch grows like $e^2$,
# so below $e \approx 0.5\,\sigma$ it is shallow:

# %%
r = 0.5
for e in (0.0, 0.2, 0.4, 0.5, 0.6, 0.8, 1.0):
    depth = r - math.sqrt(r * r - e * e / 4)
    print(f"e = {e:.1f} σ: aspect ratio {1 + e:.1f}, notch depth {depth:.3f} σ ({depth / r:5.1%} of a radius)")

# %% [markdown]
# That is the physical picture behind a threshold: shape matters once the notches are deep enough to
# interlock. Whether it shows up in the angle depends on what else holds a pile up. The paper's
# contact law has **no static friction** (tutorial 5): the shear force is viscous, capped by Coulomb's
# $\mu |f_n|$ with $\mu = 0.2$. Disks can roll; a pile of them is held by the rough floor and by
# geometry. Grains that cannot roll slide once the slope exceeds the friction angle
# $\arctan\mu = 11.3°$, and below it they still creep.
#
# ## The reduced sweep
#
# `run_sweep(scene, elongations, seeds, out)` writes into `out/`:
#
# * `runs/e0.600_seed1.json`, one per run: the full result of `run_repose` (parameters, seed, version
#   and git commit, angles with their standard errors, profile, angle history, wall time), or the error
#   and traceback of a failed run (the others go on);
# * `summary.json`: the table of means per elongation (what `docs/data/fig5_summary.json` is for the full
#   sweep) and `fig5_angle_vs_elongation.png`, `fig4_profiles.png`, `fig2_packings.png`.
#
# The default executor is a process pool with `workers` processes (a thread when `workers=1`); any
# object with `submit` works too, e.g. a Dask client's `get_executor()` (`granular sweep --scheduler`).
# The full mode uses two workers (set `GRANULAR_WORKERS` to change that).

# %%
out = Path(tempfile.mkdtemp(prefix="granular_fig5_"))
summary = run_sweep(scene, elongations, seeds, out, workers=workers, progress=False)
print(f"{summary['runs']} runs ok, {summary['failed']} failed, written to {out.name}/ (a scratch folder)")
print(f"{'e / σ':>6s} {'n':>2s} {'angle (LSQ)':>14s} {'geometric':>10s} {'porosity':>9s} {'wall time':>10s}")
for row in summary["table"]:
    print(f"{row['elongation']:6.2f} {row['n']:2d} {row['angle_mean']:7.2f} ± {row['angle_sem']:4.2f} "
          f"{row['geometric_mean'] or float('nan'):10.2f} {row['porosity_mean']:9.3f} {row['wall_time_mean']:9.1f}s")

runs = [read_json(p) for p in sorted((out / "runs").glob("e*_seed*.json"))]
assert summary["failed"] == 0 and all(r["status"] == "ok" for r in runs)
assert len(runs) == len(elongations) * len(seeds)
assert [row["elongation"] for row in summary["table"]] == elongations        # the elongations we asked for
assert all(row["n"] == len(seeds) for row in summary["table"])
assert all(0.0 < r["angle"]["lsq"]["angle"] < 45.0 for r in runs)

# %% [markdown]
# A sweep **resumes**: calling it again on the same directory finds every run finished and only
# rebuilds the summary. Kill a long sweep (or lose the machine) and restart it with the same command:
# the finished runs are kept, and only the missing ones run (`retry_failed=True` also re-runs failures).

# %%
again = run_sweep(scene, elongations, seeds, out, workers=1, progress=False)
print(f"second call: {again['to_do']} runs to do, {again['already_done']} already done")
assert again["to_do"] == 0 and again["already_done"] == len(runs)
assert again["table"] == summary["table"]

# %% [markdown]
# ## Beside the full sweep
#
# The full sweep's table is committed with the documentation; we load it (it is the same format as our
# `summary.json`) and plot both. Error bars are the standard error of the mean over seeds; the small
# dots are the single runs of the reduced sweep.

# %%
def repo_file(relative):
    """A file of the repository, found from the installed (editable) package or from the working directory."""
    starts = [Path(granular.__file__).resolve().parents[1], Path.cwd(), *Path.cwd().parents]
    for base in starts:
        if (base / relative).is_file():
            return base / relative
    raise FileNotFoundError(f"{relative} not found; run this tutorial from a clone of the repository")


full = json.loads(repo_file("docs/data/fig5_summary.json").read_text())
full_e = np.array([row["elongation"] for row in full["table"]])
full_a = np.array([row["angle_mean"] for row in full["table"]])
full_sem = np.array([row["angle_sem"] for row in full["table"]])
full_n = [row["n"] for row in full["table"]]
cpu_hours = sum(row["wall_time_mean"] * row["n"] for row in full["table"]) / 3600
print(f"full sweep: {full['runs']} runs, {full['failed']} failed, seeds per point {sorted(set(full_n))}, "
      f"{cpu_hours:.1f} CPU-hours; angles {full_a.min():.1f}-{full_a.max():.1f} deg; "
      f"arctan(mu) = {math.degrees(math.atan(scene.friction)):.1f} deg")
assert full["failed"] == 0 and np.allclose(full_e, np.round(np.arange(0, 1.01, 0.1), 10))
assert np.all((full_a > 14.0) & (full_a < 21.0))          # what the paper page reports: 14.9-20.3 deg

# %%
import sys

import matplotlib

if "ipykernel" not in sys.modules:        # as a script, draw off-screen; in a notebook, show the figures
    matplotlib.use("Agg")
import matplotlib.pyplot as plt

from granular.plotting import save_figure   # writes figures/NN_*.png next to the run and says where

red_e = np.array([row["elongation"] for row in summary["table"]])
red_a = np.array([row["angle_mean"] for row in summary["table"]])
red_sem = np.array([row["angle_sem"] for row in summary["table"]])

fig, ax = plt.subplots(figsize=(7, 4.5))
ax.errorbar(full_e, full_a, yerr=full_sem, marker="^", capsize=3, color="C0",
            label=f"full sweep: {PaperScene().n_grains} grains, {full_n[0]} seeds (docs/data/fig5_summary.json)")
ax.errorbar(red_e + 0.01, red_a, yerr=red_sem, marker="s", capsize=3, color="C1", ls="--",
            label=f"this reduced sweep: {scene.n_grains} grains, {len(seeds)} seed(s)")
ax.plot([r["parameters"]["elongation"] + 0.01 for r in runs], [r["angle"]["lsq"]["angle"] for r in runs],
        ".", color="C1", alpha=0.5, ms=5)
ax.axhline(math.degrees(math.atan(scene.friction)), color="k", ls=":", lw=1)
ax.text(1.0, math.degrees(math.atan(scene.friction)), "arctan μ ", ha="right", va="bottom", fontsize=8)
ax.axvline(0.5, color="0.6", ls="--", lw=1)
ax.text(0.5, ax.get_ylim()[1], " the paper's threshold, e ≈ 0.5 σ", va="top", fontsize=8, color="0.4")
ax.set_xlabel("elongation e / σ")
ax.set_ylabel("angle of repose (LSQ) / deg")
ax.legend(fontsize=8, loc="best")
fig.tight_layout()
save_figure(fig, "06_fig5_reduced_sweep")

# %% [markdown]
# The sweep also drew the paper's Fig. 4 for its runs: the surface profiles $h(x)$, one seed per
# elongation (shown in a notebook; a script just writes the file).

# %%
try:
    from IPython import get_ipython
    from IPython.display import Image, display
except ImportError:                       # plain Python without IPython: nothing to show
    get_ipython = lambda: None            # noqa: E731
if get_ipython() is not None and "IPKernelApp" in get_ipython().config:
    display(Image(filename=str(out / "fig4_profiles.png")))
print("figures written by the sweep:", summary["figures"])

# %% [markdown]
# ## Is there a threshold?
#
# The paper's claim has a testable shape: flat up to $e \approx 0.5$, then rising. Fit a straight
# line to each half of the full sweep (weighted by the standard errors) and compare the slopes:

# %%
def weighted_slope(e, a, sem):
    """Slope of the weighted least-squares line and its standard error."""
    w = 1.0 / np.maximum(sem, 1e-6) ** 2
    (m, c), cov = np.polyfit(e, a, 1, w=np.sqrt(w), cov="unscaled")
    return m, math.sqrt(cov[0, 0])


lo, hi = full_e <= 0.5 + 1e-9, full_e >= 0.5 - 1e-9
m_lo, s_lo = weighted_slope(full_e[lo], full_a[lo], full_sem[lo])
m_hi, s_hi = weighted_slope(full_e[hi], full_a[hi], full_sem[hi])
print(f"full sweep, e <= 0.5: slope {m_lo:+.1f} ± {s_lo:.1f} deg per σ")
print(f"full sweep, e >= 0.5: slope {m_hi:+.1f} ± {s_hi:.1f} deg per σ")
print(f"disks {full_a[0]:.1f} deg; lowest {full_a.min():.1f} deg at e = {full_e[np.argmin(full_a)]:.1f}; "
      f"e = 1: {full_a[-1]:.1f} deg")

# %% [markdown]
# **What our full sweep found.** A flat stretch and a late rise, but not the paper's threshold: from
# $e = 0.1$ to $0.9\,\sigma$ the angle stays at 14.9-16.8°, and it jumps to 20.3° at $e = \sigma$; a
# flat-then-rise fit puts the break at $0.90\,\sigma$. Disks stand higher (19.2 ± 1.4°) than the
# shortest dimers, because the floor of touching $\sigma/2$ spheres locks unit disks into a triangular
# packing. The preset's damping ($\gamma = \gamma_s = 10^4\ \mathrm{s^{-1}}$) is one of two readings of
# the paper's garbled "100 g" that its text does not decide between (the paper page). A study of
# 1 280 runs adopted it **for the shape it gave**: with both walls removed, seeds 1-10, a break at
# $0.74\,\sigma$ whose interval (0.28-0.85) held 0.5. On seeds it never saw (1001-1020, below) that
# did not hold. The break is at $0.66\,\sigma$ (0.58-0.74). The disordered floor keeps a break
# consistent with 0.5 ($0.56\,\sigma$, 0.20-0.64), but fitted to the dimers alone ($e \ge 0.1\,\sigma$)
# both curves are straight rises (4.2 and 3.0 °/σ) with no break: the breaks come from the disks. With the other reading ($10^3$) the curve
# falls from the disks and rises late (0.77-0.86 σ), close to $\arctan\mu = 11.3°$ throughout. The paper
# gives no numbers, so the comparison is with the shape of its curve only.
#
# ## Seeds, chaos and error bars
#
# * **One run is one sample.** A granular pile is chaotic: two runs of the same seed whose time steps
#   differed only in the last bit gave 10.9° and 8.4° (see `docs/experiment.md`). The seed does not make
#   a run "typical"; only averages over seeds mean something.
# * **The fit's standard error is not the error bar.** Each run reports the standard error of its
#   least-squares slope; neighbouring bins of $h(x)$ see the same disks, so it understates even that
#   pile's uncertainty, and it says nothing about the scatter between piles:

# %%
for e in elongations:
    mine = [r for r in runs if abs(r["parameters"]["elongation"] - e) < 1e-9]
    angles = [r["angle"]["lsq"]["angle"] for r in mine]
    fits = [r["angle"]["lsq"]["stderr"] for r in mine]
    spread = f"spread between seeds {np.ptp(angles):5.2f}" if len(angles) > 1 else "one seed: no spread"
    print(f"e = {e:.1f}: angles {', '.join(f'{a:5.2f}' for a in angles)} deg; fit stderr "
          f"{', '.join(f'{s:4.2f}' for s in fits)}; {spread}")

# %% [markdown]
# * **Small piles have ill-defined slopes.** A reduced pile is only a few grains high, and its surface is
#   a staircase of grains. The fit uses the bins between 10 % and 90 % of the maximum height; on a pile
#   6 σ high that region can be a single steep step followed by a flat layer one grain thick, and the
#   "angle" is then the angle of that step. Compare the height of each pile and the length of its fit
#   region with its angle (the full sweep's piles are 2-3 times higher and wider):

# %%
print(f"{'e / σ':>6s} {'seed':>4s} {'height / σ':>10s} {'fit region / σ':>15s} {'angle':>7s}")
for r in runs:
    lo_x, hi_x = r["angle"]["lsq"]["region"]
    print(f"{r['parameters']['elongation']:6.2f} {r['seed']:4d} {max(r['pile_profile']['h']):10.1f} "
          f"{hi_x - lo_x:15.1f} {r['angle']['lsq']['angle']:7.2f}")

# %% [markdown]
# * **Two seeds give a poor error bar.** With $n$ seeds the standard error of the mean is itself
#   uncertain by about $1/\sqrt{2(n-1)}$: 70 % for $n = 2$, 35 % for the full sweep's $n = 5$. A 95 %
#   confidence interval is $t_{n-1} \times$ s.e., with $t_1 = 12.7$ and $t_4 = 2.78$: the reduced sweep's
#   error bars drawn above are 1-σ bars from two samples and should be read as "of that order".
# * **A smaller scene is a different experiment.** The reduced piles are half as wide and a fifth as
#   many grains, so the slope region holds few bins, the wall and the toe matter more, and the angle can
#   differ systematically from the 300-grain scene, not just scatter more. Differences between the two
#   curves above are not errors of either.
# * **The angle depends on when the pile is called static** (tutorial 5): the rest threshold and any
#   observation time are part of the result, and every run file records its whole `angle_history`.
#
# To run the full Fig. 5 yourself: `granular sweep --elongation 0:1:0.1 --seeds 5 --workers 2 --out sweep/`
# (resumable; about 9 CPU-minutes compiled). The tilting curve of Fig. 5 is tutorial 7.


# %% [markdown]
# ## On seeds it never saw: the confirmation
#
# Everything above, and the study of 1 280 runs, is **exploration**: ten seeds, and readings (the
# damping, the floor) chosen while looking at the curves they gave. A claim made that way has to
# survive seeds it never saw. So the claims were frozen first (`studies/fig5-confirmation/PREREGISTRATION.md`,
# committed before any run) and tested on seeds 1001-1020, disjoint from every seed used before. The
# verdict table is written from the run records by `python -m granular.experiments.confirm`; we read
# the committed one. Its intervals resample **whole seeds** (a cluster bootstrap: one seed is a
# whole curve, so a seed is what gets resampled).

# %%
verdict = json.loads(repo_file("studies/fig5-confirmation/verdict.json").read_text())
print(f"{'reading':48s} {'phase':13s} {'seeds':>5s} {'break':>6s} {'95 % (seeds)':>12s}  verdict")
for row in verdict["rows"]:
    fit = row.get("fit") or {}
    if fit.get("seed_ci"):
        ci = fit["seed_ci"]["c"]
        print(f"{row['row']:48s} {row['phase']:13s} {len(row['seeds']):5d} {fit['hinge']['c']:6.2f} "
              f"{ci[0]:5.2f}-{ci[1]:5.2f}   {fit['category']}")
    else:
        print(f"{row['row']:48s} {row['phase']:13s} {len(row.get('seeds', [])):5d}  (not enough whole seeds yet)")

# %% [markdown]
# ## What holds the pile up
#
# The angle is one number; the piles say why it changes. Every run of the confirmation records the
# structure of its final pile (`result["structure"]`, `granular.analysis.structure.pile_structure`):
# the contacts per grain $Z$, the fraction of contacts sliding at the Coulomb limit
# ($|f_t| = \mu f_n$), the share of surface grains with such a contact (*sliding*; the others are
# *locked* by geometry), the nematic order of the dimer axes, and the fabric anisotropy of the
# contact normals. Here they are beside the angle, for the preset:

# %%
structure = json.loads(repo_file("studies/fig5-confirmation/structure.json").read_text())
preset = structure.get("damping-1e4", [])
panels = [("angle", "angle / deg"), ("z", "contacts per grain Z"), ("coulomb", "contacts at the Coulomb limit"),
          ("surface.sliding", "surface grains sliding"), ("nematic", "nematic order S")]
if preset:
    fig, axes = plt.subplots(1, len(panels), figsize=(3.0 * len(panels), 2.8), sharex=True)
    for ax, (key, label) in zip(axes, panels):
        pts = [(r["elongation"], r[key]["mean"], r[key]["sem"] or 0.0) for r in preset if r[key]["mean"] is not None]
        if pts:
            x, m, err = np.array(pts).T
            ax.errorbar(x, m, yerr=err, marker="o", ms=3, capsize=2)
        ax.set_title(label, fontsize=9)
        ax.set_xlabel("e / σ")
        ax.grid(alpha=0.3)
    fig.tight_layout()
    save_figure(fig, "06_fig5_mechanism")
    for r in preset:
        print(f"e = {r['elongation']:.1f}: angle {r['angle']['mean']:5.2f} deg, Z {r['z']['mean']:.2f}, "
              f"Coulomb {r['coulomb']['mean']:.2f}, surface sliding {r['surface.sliding']['mean']:.2f}, "
              f"S {r['nematic']['mean'] if r['nematic']['mean'] is not None else float('nan'):.2f}  (n = {r['n']})")

# %% [markdown]
# **Reading the panels** (20 seeds per point; `docs/study.md`, *What holds the pile up*). Disks on the
# paper's floor form a crystal templated by its σ/2 spheres: about 4.3 partners per grain, almost no
# contact at the Coulomb limit, a locked surface. The pile stands by geometry. An elongation of 0.1 σ
# breaks the crystal: the contact number falls to about 3.5, a fifth of the contacts slide at the
# Coulomb limit, half the surface slides, and the angle falls (the dip). From 0.1 to 0.8 σ the pile
# is held by friction at the Coulomb limit, while the dimers increasingly lie flat (the nematic order
# rises), and the angle creeps up. Near $e = \sigma$ the notch sketched above becomes deep enough
# to interlock: fewer contacts slide, the contact number rises again, and the angle rises. The dip
# and the rise are the same mechanism seen twice: geometry that locks stands steeper than friction
# that slides.
