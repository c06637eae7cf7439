r"""Exploration against confirmation: the Fig. 5 verdict on seeds the exploration never saw (issue 25).

A study that picks its readings from the curves it sees (the damping, the floor) cannot also count
those curves as evidence for its picks. So the claims of the exploration
(``studies/fig5-sensitivity/``, seeds 1-10) were frozen in ``studies/fig5-confirmation/PREREGISTRATION.md``
and tested on new seeds (1001-1020). This module writes the side-by-side table from the run records
(never by hand) and checks the test itself on synthetic curves.

=====================================  ==================================================================
:func:`reading_runs`                   ``(e, y, seed)`` of every finished run of one reading of a study
:func:`phase_rows`                     :func:`~granular.experiments.study.seed_bootstrap_threshold` for
                                       each (phase, reading) of a plan
:func:`verdict_markdown`               the table, exploration and confirmation side by side
:func:`seed_scatter`                   the measured scatter: per-elongation std and the seed offset
:func:`rule_check`                     how often the rule says each verdict on synthetic curves with a
                                       known break and the measured scatter
:func:`structure_table`                the pile's structure per elongation (``result["structure"]``)
:func:`size_runs`                      one column of the size table, with the seeds added to it
:func:`rest_rule_markdown`             the size table's piles under a stricter and a looser rest rule
=====================================  ==================================================================

Run it (from the repository root)::

    python -m granular.experiments.confirm                 # tables -> studies/fig5-confirmation/verdict.*
    python -m granular.experiments.confirm --rule-check    # also the simulation check (minutes)

Example
-------
>>> import numpy as np
>>> rng = np.random.default_rng(0)
>>> sc = {"elongations": np.linspace(0, 1, 11), "std": np.full(11, 0.5), "seed_std": 0.0}
>>> r = rule_check(0.5, 10.0, sc, n_seeds=10, n_rep=3, n_boot=100, rng=rng)
>>> sorted(r["seed"])
['elsewhere', 'no rise', 'no threshold', 'supported']
"""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np

from .study import load_study, run_angles, seed_bootstrap_threshold, threshold_verdict, _hinge_fits

__all__ = ["PLAN", "reading_runs", "phase_rows", "verdict_markdown", "seed_scatter", "rule_check",
           "structure_table", "secondary_markdown", "within_correlations", "figure_structure", "size_tables", "size_markdown",
           "pour_check_markdown", "POUR_CHECKS", "aspect_tables", "aspect_markdown", "figure_aspect",
           "figure_size", "ASPECT", "N300", "SIZE_SEEDS", "size_runs", "REST", "REST_TWINS", "REST_RULES",
           "rest_rule_markdown",
           "exploration_intervals", "SIZES", "STRUCTURE_KEYS", "main"]

#: (row label, [(phase, study file, output directory, reading), ...]): what the verdict table compares
PLAN = [
    ("gamma = gamma_s = 1e4 (the preset), both walls", [
        ("exploration", "examples/fig5_sensitivity.toml", "studies/fig5-sensitivity", "damping-1e4"),
        ("confirmation", "examples/fig5_confirmation.toml", "studies/fig5-confirmation", "damping-1e4")]),
    ("gamma = gamma_s = 1e3, both walls", [
        ("exploration", "examples/fig5_sensitivity.toml", "studies/fig5-sensitivity", "paper"),
        ("confirmation", "examples/fig5_confirmation.toml", "studies/fig5-confirmation", "paper")]),
    ("the preset on the disordered floor, both walls", [
        ("exploration", "examples/fig5_sensitivity.toml", "studies/fig5-sensitivity", "damping-1e4-floor-disordered"),
        ("confirmation", "examples/fig5_confirmation.toml", "studies/fig5-confirmation",
         "damping-1e4-floor-disordered")]),
    ("the preset, one wall removed", [
        ("exploration", "examples/fig5_exploration_one_wall.toml", "studies/fig5-exploration-one-wall",
         "damping-1e4-one-wall"),
        ("confirmation", "examples/fig5_confirmation_one_wall.toml", "studies/fig5-confirmation-one-wall",
         "damping-1e4-one-wall")]),
]

#: the structure measures drawn beside the angle: (key path in ``result["structure"]``, label)
STRUCTURE_KEYS = [
    (("z",), "contacts per grain Z (grain partners)"),
    (("coulomb",), "fraction of contacts at the Coulomb limit"),
    (("surface", "sliding"), "surface grains with a contact at the Coulomb limit"),
    (("nematic",), "nematic order S of the axes"),
    (("horizontal_order",), "<cos 2 theta> (+1: lying flat)"),
    (("surface", "along_flank"), "surface: <cos 2(theta - flank)> (+1: along the slope)"),
    (("fabric",), "fabric anisotropy a (contact normals)"),
    (("surface", "speed"), "surface speed / sqrt(g sigma) (creep at the rest call)"),
]


def reading_runs(study_file, out, reading: str, measure: str = "window"):
    """``(e, y, seed, results)`` of every finished run of ``reading`` in the study ``study_file`` run into ``out``.

    ``y`` is the run's angle by ``measure`` (:func:`~granular.experiments.study.run_angles`: the mean of
    both flanks with both walls removed, the right flank with one). Missing or failed runs are left
    out; ``results`` are the run records (for :func:`structure_table`). Empty arrays when the study
    file or the directory does not exist.
    """
    from .sweep import _read_result

    study_file, out = Path(study_file), Path(out)
    if not study_file.exists() or not out.exists():
        return np.zeros(0), np.zeros(0), np.zeros(0, int), []
    st = load_study(study_file)
    r = st.reading(reading)
    rows = []
    for s in r.seeds:
        for e in r.elongations:
            p = st.run_path(out, r, e, s)
            res = _read_result(p) if p.exists() else None
            if not res or res.get("status") != "ok":
                continue
            a = run_angles(res)[measure]["mean"]
            if a is not None:
                rows.append((e, a, s, res))
    if not rows:
        return np.zeros(0), np.zeros(0), np.zeros(0, int), []
    e, y, s, res = zip(*rows)
    return np.array(e), np.array(y), np.array(s), list(res)


def _complete_seeds(e, s, levels):
    """Seeds with a run at every elongation of ``levels`` (the verdict uses whole seeds only)."""
    return [u for u in np.unique(s) if all(np.any((s == u) & (np.abs(e - lv) < 1e-9)) for lv in levels)]


def phase_rows(plan=PLAN, root=".", n_boot: int = 2000, whole_seeds: bool = True) -> list[dict]:
    """For each (row, phase) of ``plan``: the seeds, the run counts and :func:`seed_bootstrap_threshold`.

    With ``whole_seeds`` only seeds that have a run at every elongation of the reading enter
    (a study stopped early holds whole seeds plus the start of one more, which would weigh the
    elongations unequally).
    """
    root = Path(root)
    out = []
    for label, phases in plan:
        for phase, f, d, reading in phases:
            e, y, s, _ = reading_runs(root / f, root / d, reading)
            row = {"row": label, "phase": phase, "study": f, "out": d, "reading": reading, "runs": int(e.size)}
            if e.size:
                levels = load_study(root / f).reading(reading).elongations
                keep = _complete_seeds(e, s, levels) if whole_seeds else list(np.unique(s))
                m = np.isin(s, keep)
                row["seeds"] = [int(v) for v in keep]
                row["runs_used"] = int(m.sum())
                row["fit"] = seed_bootstrap_threshold(e[m], y[m], s[m], n_boot=n_boot) if len(keep) >= 3 else None
                k = m & (e > 0.05)      # the pre-registered secondary fit (exploratory): without the disks' dip
                row["fit_without_disks"] = (seed_bootstrap_threshold(e[k], y[k], s[k], n_boot=n_boot)
                                            if len(keep) >= 3 else None)
                row["means"] = {f"{lv:g}": float(np.mean(y[m & (np.abs(e - lv) < 1e-9)]))
                                for lv in levels if np.any(m & (np.abs(e - lv) < 1e-9))}
            out.append(row)
    return out


def secondary_markdown(rows: list[dict]) -> str:
    """The pre-registered secondary fit, labelled exploratory: the flat-then-rise model on e >= 0.1 sigma only
    (without the fall from the disks), per reading and phase, with seed-resampled intervals."""
    lines = ["| reading | phase | seeds | break c / sigma (e >= 0.1) | 95 % seed-resampled | rise d / deg/sigma "
             "(seed 95 %) | Delta AIC | verdict by the same rule |", "|---|---|---|---|---|---|---|---|"]
    for r in rows:
        f = r.get("fit_without_disks")
        if not f or not f.get("seed_ci"):
            lines.append(f"| {r['row']} | {r['phase']} | {len(r.get('seeds', []))} | - | - | - | - | "
                         f"{(f or {}).get('category', 'no runs')} |")
            continue
        h, sc = f["hinge"], f["seed_ci"]
        lines.append(f"| {r['row']} | {r['phase']} | {len(r['seeds'])} | {h['c']:.2f} | {sc['c'][0]:.2f}-{sc['c'][1]:.2f} "
                     f"| {h['d']:.1f} ({sc['d'][0]:.1f} to {sc['d'][1]:.1f}) | {f['delta_aic']:.1f} | {f['category']} |")
    return "\n".join(lines) + "\n"


def _seeds_text(seeds) -> str:
    if not seeds:
        return "-"
    s = sorted(seeds)
    return f"{s[0]}-{s[-1]}" if s == list(range(s[0], s[-1] + 1)) else ",".join(map(str, s))


def verdict_markdown(rows: list[dict], target: int = 20) -> str:
    """The verdict table as Markdown: per reading and phase, the break with both intervals, the rise, the dip.

    A confirmation with fewer than ``target`` whole seeds is marked *interim*.
    """
    lines = ["| reading | phase | seeds (runs) | break c / sigma | 95 % seed-resampled | 95 % per-point "
             "(today's) | rise d / deg/sigma (seed 95 %) | Delta AIC | dip e 0 -> 0.1 / deg (seed 95 %) | verdict "
             "(seed intervals) | per-point verdict | resamples with c in 0.4-0.6 (exploratory) | profile-likelihood set of c "
             "(exploratory) |",
             "|---|---|---|---|---|---|---|---|---|---|---|---|---|"]
    for r in rows:
        f = r.get("fit")
        n = len(r.get("seeds", []))
        tag = r["phase"] + (f" **interim ({n} of {target} seeds)**" if r["phase"] == "confirmation" and n < target
                            else "")
        if not f or f.get("category") in (None, "not tested"):
            lines.append(f"| {r['row']} | {tag} | {_seeds_text(r.get('seeds'))} ({r['runs']}) | - | - | - | - | - | - "
                         f"| {'no runs yet' if not r['runs'] else 'not tested'} | - |")
            continue
        h, sc, pp, dp = f["hinge"], f["seed_ci"], f["per_point"], f["dip"]
        dip = (f"{dp['value']:+.1f} ({dp['ci'][0]:+.1f} to {dp['ci'][1]:+.1f}): {dp['category']}" if dp else "-")
        lines.append(f"| {r['row']} | {tag} | {_seeds_text(r['seeds'])} ({r['runs_used']}) | {h['c']:.2f} | "
                     f"{sc['c'][0]:.2f}-{sc['c'][1]:.2f} | {pp['c'][0]:.2f}-{pp['c'][1]:.2f} | {h['d']:.1f} "
                     f"({sc['d'][0]:.1f} to {sc['d'][1]:.1f}) | {f['delta_aic']:.1f} | {dip} | **{f['category']}** | "
                     f"{f['per_point_category']} | {f['c_near_mass']:.0%} | {f['profile']['hull'][0]:.2f}-"
                     f"{f['profile']['hull'][1]:.2f}, {'holds' if f['profile']['contains_near'] else 'excludes'} 0.5 |")
    return "\n".join(lines) + "\n"


# ========================================================================= the check of the test itself
def seed_scatter(e, y, s) -> dict:
    r"""The measured scatter of a reading's runs, for :func:`rule_check`.

    Residuals from the per-elongation means, :math:`r_{se} = y_{se} - \bar y_e`, split into a
    **seed offset** :math:`u_s` (the mean residual of a seed over its elongations: a seed whose
    whole curve sits high) and the rest. With :math:`L` elongations,
    :math:`\mathrm{var}(\bar r_s) = \sigma_u^2 + \sigma_w^2 / L`, so
    :math:`\hat\sigma_u^2 = \max(0, \mathrm{var}(\bar r_s) - \hat\sigma_w^2 / L)`.

    Returns ``{"elongations", "means", "std" (per elongation, of the runs), "seed_std" (sigma_u),
    "within_std" (sigma_w)}``.

    Example
    -------
    >>> rng = np.random.default_rng(0)
    >>> s = np.repeat(np.arange(400), 11); e = np.tile(np.linspace(0, 1, 11), 400)
    >>> y = rng.normal(0, 2.0, 400)[s] + rng.normal(0, 1.0, e.size)
    >>> sc = seed_scatter(e, y, s)
    >>> abs(sc["seed_std"] - 2.0) < 0.2, abs(sc["within_std"] - 1.0) < 0.1
    (True, True)
    """
    e, y, s = np.asarray(e, float), np.asarray(y, float), np.asarray(s)
    lv = np.unique(e)
    means = np.array([y[e == v].mean() for v in lv])
    std = np.array([y[e == v].std(ddof=1) if (e == v).sum() > 1 else np.nan for v in lv])
    r = y - means[np.searchsorted(lv, e)]
    units = np.unique(s)
    rbar = np.array([r[s == u].mean() for u in units])
    w = np.concatenate([r[s == u] - r[s == u].mean() for u in units])
    dof = max(w.size - units.size, 1)
    sw2 = float(w @ w / dof)
    su2 = max(0.0, float(np.var(rbar, ddof=1)) - sw2 / len(lv)) if units.size > 1 else 0.0
    return {"elongations": lv.tolist(), "means": means.tolist(), "std": std.tolist(), "seed_std": math.sqrt(su2),
            "within_std": math.sqrt(sw2)}


def rule_check(true_c, true_d: float, scatter: dict, *, n_seeds: int = 20, n_rep: int = 200, n_boot: int = 500,
               base: float = 16.0, near: float = 0.5, rng=None) -> dict:
    r"""How often the Fig. 5 rule says each verdict when the truth is known.

    Synthetic studies of ``n_seeds`` seeds at ``scatter["elongations"]``: every seed's curve is the
    truth plus a seed offset :math:`u_s \sim N(0, \sigma_u^2)` plus independent noise per run, of a
    std chosen so that the per-elongation spread of the runs is the measured one
    (:math:`\sqrt{\max(0, s_e^2 - \sigma_u^2)}`). The truth is a hinge
    :math:`\mathrm{base} + d\,\max(0, e - c)` with ``true_c``, ``true_d``, or, with ``true_c = None``,
    the measured mean curve itself (``scatter["means"]``: "what would another set of seeds say").

    For each synthetic study the rule is applied with both intervals (seed-resampled,
    per-point). Returns the fractions of each verdict (``seed``, ``per_point``), and how often each
    break interval contains the true break (``coverage_seed``, ``coverage_per_point``; None for the
    measured curve, which has no single true break).
    """
    from .study import fit_threshold

    rng = np.random.default_rng(0) if rng is None else rng
    lv = np.asarray(scatter["elongations"], float)
    su = float(scatter["seed_std"])
    sd_e = np.sqrt(np.maximum(np.nan_to_num(np.asarray(scatter["std"], float)) ** 2 - su ** 2, 0.0))
    truth = (np.asarray(scatter["means"], float) if true_c is None
             else base + true_d * np.maximum(0.0, lv - true_c))
    cats = ("supported", "no threshold", "no rise", "elsewhere")
    count = {"seed": dict.fromkeys(cats, 0), "per_point": dict.fromkeys(cats, 0)}
    cover = {"seed": 0, "per_point": 0}
    e = np.tile(lv, n_seeds)
    s = np.repeat(np.arange(n_seeds), lv.size)
    for _ in range(int(n_rep)):
        y = (np.tile(truth, n_seeds) + rng.normal(0.0, su, n_seeds)[s]
             + rng.normal(0.0, 1.0, e.size) * np.tile(sd_e, n_seeds))
        f = seed_bootstrap_threshold(e, y, s, n_boot=n_boot, point_boot=n_boot, seed=int(rng.integers(2**31)),
                                     near=near)
        if f.get("category") in (None, "not tested"):
            continue
        count["seed"][f["category"]] += 1
        count["per_point"][f["per_point_category"]] += 1
        if true_c is not None:
            cover["seed"] += int(f["seed_ci"]["c"][0] <= true_c <= f["seed_ci"]["c"][1])
            cover["per_point"] += int(f["per_point"]["c"][0] <= true_c <= f["per_point"]["c"][1])
    n = max(sum(count["seed"].values()), 1)
    return {"true_c": true_c, "true_d": true_d, "n_seeds": n_seeds, "n_rep": int(n_rep), "n_boot": int(n_boot),
            "seed": {k: v / n for k, v in count["seed"].items()},
            "per_point": {k: v / n for k, v in count["per_point"].items()},
            "coverage_seed": None if true_c is None else cover["seed"] / n,
            "coverage_per_point": None if true_c is None else cover["per_point"] / n,
            "scatter": {"seed_std": su, "std": list(map(float, np.nan_to_num(scatter["std"])))}}


# ========================================================================= the mechanism
def _get(d, path):
    for k in path:
        if not isinstance(d, dict):
            return None
        d = d.get(k)
    return d if isinstance(d, (int, float)) and not isinstance(d, bool) and math.isfinite(d) else None


def structure_table(e, y, results, keys=STRUCTURE_KEYS) -> list[dict]:
    """Per elongation: the angle and every structure measure of ``keys``, mean and s.e. over the runs.

    ``results`` are run records (:func:`reading_runs`); a run without ``result["structure"]`` (recorded
    before the measure existed) is skipped for the measures, not for the angle.
    """
    e = np.asarray(e, float)
    rows = []
    for lv in np.unique(e):
        k = np.flatnonzero(np.abs(e - lv) < 1e-9)
        row = {"elongation": float(lv), "n": int(k.size), "angle": _ms([y[i] for i in k])}
        for path, _ in keys:
            row[".".join(path)] = _ms([v for v in (_get(results[i].get("structure"), path) for i in k) if v is not None])
        rows.append(row)
    return rows


def within_correlations(e, y, results, keys=STRUCTURE_KEYS, exclude=(0.0,)) -> dict:
    r"""Does a pile with more of a measure stand steeper, *at the same elongation*?

    For every measure of ``keys``: the Pearson correlation of the angle with the measure after
    subtracting each elongation's mean from both (pooled over the elongations, leaving out those
    in ``exclude``: the disks, whose crystal is another mechanism), with the number of runs and an
    approximate 95 % interval (Fisher's z, :math:`\tanh(\operatorname{artanh} r \pm 1.96/\sqrt{n - 3 - L})`
    with :math:`L` elongations). Across elongations the measures and the angle all change with e, so
    a correlation of the means says little; within an elongation the shape is fixed and only the
    pile differs.

    Example
    -------
    >>> rng = np.random.default_rng(0)
    >>> e = np.repeat([0.2, 0.4], 200); x = rng.normal(0, 1, 400)
    >>> res = [{"structure": {"z": v}} for v in x]
    >>> r = within_correlations(e, 10 * e + x + rng.normal(0, 1, 400), res, keys=[(("z",), "Z")])
    >>> round(r["z"]["r"], 1)
    0.7
    """
    e = np.asarray(e, float)
    y = np.asarray(y, float)
    out = {}
    for path, _ in keys:
        v = np.array([_get(r.get("structure"), path) if _get(r.get("structure"), path) is not None else np.nan
                      for r in results], float)
        ok = np.isfinite(v) & np.isfinite(y) & ~np.isin(np.round(e, 6), np.round(np.asarray(exclude, float), 6))
        xs, ys, lv = [], [], np.unique(e[ok])
        for level in lv:
            m = ok & (np.abs(e - level) < 1e-9)
            if m.sum() > 2:
                xs.append(v[m] - v[m].mean())
                ys.append(y[m] - y[m].mean())
        if not xs:
            out[".".join(path)] = {"r": None, "n": 0, "ci": None}
            continue
        xx, yy = np.concatenate(xs), np.concatenate(ys)
        n = xx.size
        r = float(np.corrcoef(xx, yy)[0, 1]) if xx.std() > 0 and yy.std() > 0 else float("nan")
        dof = n - 3 - len(xs)
        ci = ([float(np.tanh(np.arctanh(r) + k * 1.96 / math.sqrt(dof))) for k in (-1, 1)]
              if dof > 0 and math.isfinite(r) and abs(r) < 1 else None)
        out[".".join(path)] = {"r": r if math.isfinite(r) else None, "n": int(n), "ci": ci}
    return out


def _ms(v):
    v = np.asarray(v, float)
    return {"mean": float(v.mean()) if v.size else None,
            "sem": float(v.std(ddof=1) / math.sqrt(v.size)) if v.size > 1 else None, "n": int(v.size)}


#: names shown in the figures' legends for readings whose directory name says less than it should: the reading
#: "paper" of the pre-registered study (its name, frozen with the study files, is the exploration's baseline)
#: is the 1e3 s^-1 damping reading, which a legend must say
LEGEND_NAMES = {"paper": "damping-1e3 (reading 'paper')"}


def figure_structure(tables: dict, path, keys=STRUCTURE_KEYS) -> bool:
    """The angle and the structure measures against the elongation, one panel each, one line per reading."""
    from ..plotting import pyplot as _plt

    plt = _plt()
    panels = [("angle", "angle of repose / deg (10-90 % fit)")] + [(".".join(p), lab) for p, lab in keys]
    cols = 3
    rows = math.ceil(len(panels) / cols)
    fig, axes = plt.subplots(rows, cols, figsize=(4.3 * cols, 3.0 * rows), squeeze=False, sharex=True)
    drawn = False
    for k, (name, tab) in enumerate(tables.items()):
        for ax, (key, lab) in zip(axes.flat, panels):
            pts = [(r["elongation"], r[key]["mean"], r[key]["sem"] or 0.0) for r in tab if r[key]["mean"] is not None]
            if not pts:
                continue
            x, m, s = np.array(pts).T
            ax.errorbar(x + 0.006 * (k - 1), m, yerr=s, marker="os^dv"[k % 5], ms=3.5, capsize=2, color=f"C{k}",
                        label=f"{LEGEND_NAMES.get(name, name)} (n = {max(r[key]['n'] for r in tab)})")
            ax.set_title(lab, fontsize=8.5)
            ax.grid(alpha=0.3)
            drawn = True
    for ax in axes[-1]:
        ax.set_xlabel("elongation e / σ")
    for ax in list(axes.flat)[len(panels):]:
        ax.set_visible(False)
    axes[0][0].legend(fontsize=6.5)
    fig.suptitle("what holds the pile: structure of the final piles per elongation (mean ± s.e. over seeds)",
                 fontsize=10)
    fig.tight_layout()
    if drawn:
        fig.savefig(path, dpi=120)
    plt.close(fig)
    return drawn


#: the size study: (label, study file, directory, reading)
#: (N = 3000 dropped at once, reading ``n-3000``, lost 6 of 55 runs at e >= 0.6 in the pour: its curve is
#: poured in layers, ``n-3000-layered``; :func:`pour_check_markdown` compares the two protocols)
SIZES = [("N = 1000", "examples/fig5_size.toml", "studies/fig5-size", "n-1000"),
         ("N = 3000", "examples/fig5_size.toml", "studies/fig5-size", "n-3000-layered")]

#: the size table's N = 300 column: the confirmation's preset (the same scene; its pre-registration names it
#: as this comparison's N = 300 point)
N300 = ("N = 300", "examples/fig5_confirmation.toml", "studies/fig5-confirmation", "damping-1e4")

#: more disks for the size table (issue 25: every point's s.e. below 0.3 deg): new seeds 4001-4050 at e = 0 in the
#: same scenes (``examples/fig5_size_seeds.toml``), pooled into the column of that label by :func:`size_runs`
SIZE_SEEDS = {"N = 300": ("examples/fig5_size_seeds.toml", "studies/fig5-size-seeds", "n-300"),
              "N = 1000": ("examples/fig5_size_seeds.toml", "studies/fig5-size-seeds", "n-1000"),
              "N = 3000": ("examples/fig5_size_seeds.toml", "studies/fig5-size-seeds", "n-3000-layered")}


def size_runs(label, f, d, reading, root=".", extra=None):
    """:func:`reading_runs` of one column of the size table, with the runs of its added seeds appended.

    ``extra`` (default ``SIZE_SEEDS.get(label)``) is another ``(study file, directory, reading)`` of the same
    scene on other seeds. Its runs are exchangeable with the column's, so they pool into the mean and the
    s.e. of every elongation they have. They are not whole seeds of the column's elongations (the added
    disks have e = 0 only), so the verdict's fit (whole seeds, :func:`_complete_seeds`) leaves them out. A
    seed in both sources is refused: it would count one pile twice.

    Example
    -------
    No records under the root: no runs (empty arrays, no records):

    >>> e, y, seed, records = size_runs(*N300, root="/nonexistent")
    >>> e.size, y.size, seed.size, records
    (0, 0, 0, [])
    """
    from ..errors import GranularError

    root = Path(root)
    e, y, s, res = reading_runs(root / f, root / d, reading)
    extra = SIZE_SEEDS.get(label) if extra is None else extra
    if not extra:
        return e, y, s, res
    e2, y2, s2, r2 = reading_runs(root / extra[0], root / extra[1], extra[2])
    both = sorted(set(s.tolist()) & set(s2.tolist()))
    if both:
        raise GranularError(f"size_runs: seeds {both} are in both {d} ({reading}) and {extra[1]} ({extra[2]}); "
                            "the added seeds must be new ones (one seed in both counts a pile twice): give the "
                            "added study seeds of its own")
    return (np.concatenate([e, e2]), np.concatenate([y, y2]), np.concatenate([s, s2]).astype(int), res + r2)


def _ranges(seeds) -> str:
    """Seeds as runs of consecutive numbers: ``_ranges([1, 2, 3, 7, 9, 10])`` is ``'1-3, 7, 9-10'``."""
    s, out = sorted(set(int(x) for x in seeds)), []
    for x in s:
        if out and x == out[-1][1] + 1:
            out[-1][1] = x
        else:
            out.append([x, x])
    return ", ".join(f"{a}" if a == b else f"{a}-{b}" for a, b in out) if out else "-"


def _seeds_by_elongation(e, s) -> str:
    """The seeds of a column: the whole ones (a run at every elongation), then the others grouped by the
    elongations they have ('2005 at 4 of 11 e', '4001-4050 at e = 0 only')."""
    lv = np.unique(np.round(e, 9))
    have = {int(u): frozenset(np.round(e[s == u], 9).tolist()) for u in np.unique(s)}
    whole = [u for u, x in have.items() if len(x) == lv.size]
    groups = {}
    for u, x in have.items():
        if len(x) < lv.size:
            groups.setdefault(x, []).append(u)
    parts = [f"whole {_ranges(whole)}"] if whole else []
    for x, us in sorted(groups.items(), key=lambda g: (-len(g[0]), min(g[1]))):
        where = (f"at e = {next(iter(x)):g} only" if len(x) == 1 else f"at {len(x)} of {lv.size} e")
        parts.append(f"{_ranges(us)} {where}")
    return "; ".join(parts)

#: the pour check: (label, study file, directory, reading dropped at once, reading poured in layers)
POUR_CHECKS = [("N = 1000, seeds 3001-3006 (the check)", "examples/fig5_size_pour_check.toml",
                "studies/fig5-size-pour-check", "drop", "layered"),
               ("N = 3000, seeds 2001-2005 (the size study's runs)", "examples/fig5_size.toml", "studies/fig5-size",
                "n-3000", "n-3000-layered")]


def size_tables(root=".") -> dict:
    """:func:`structure_table` of N = 300 (:data:`N300`) and every reading of :data:`SIZES` that has runs,
    their added seeds included (:func:`size_runs`), keyed by the label."""
    root = Path(root)
    out = {}
    for label, f, d, reading in [N300] + SIZES:
        e, y, s, res = size_runs(label, f, d, reading, root)
        if e.size:
            out[label] = structure_table(e, y, res)
    return out


def size_markdown(rows: list[dict], root=".", n_boot: int = 2000) -> str:
    """The angle per elongation at N = 300 (the confirmation's preset), the sizes of :data:`SIZES` and N = 3000
    dropped at once, each with its added seeds (:data:`SIZE_SEEDS`, :func:`size_runs`): mean +- s.e. (n), each
    size's flat-then-rise verdict with seed-resampled intervals (whole seeds only, at least three), the dip, the
    rise, the largest s.e. of a point and the seeds of each column."""
    root = Path(root)
    series = []
    sets = ([N300] + SIZES
            + [("N = 3000 dropped at once (6 runs lost)", "examples/fig5_size.toml", "studies/fig5-size", "n-3000")])
    seeds = []
    for label, f, d, reading in sets:
        e, y, s, res = size_runs(label, f, d, reading, root)
        seeds.append(_seeds_by_elongation(e, s) if e.size else "-")
        if not e.size:
            series.append((label, {}, None, 0, None, None))
            continue
        tab = {float(lv): _ms(y[np.abs(e - lv) < 1e-9]) for lv in np.unique(e)}
        levels = load_study(root / f).reading(reading).elongations
        keep = _complete_seeds(e, s, levels)
        m = np.isin(s, keep)
        fit = seed_bootstrap_threshold(e[m], y[m], s[m], n_boot=n_boot) if len(keep) >= 3 else None
        k = m & (e > 0.05)
        sec = seed_bootstrap_threshold(e[k], y[k], s[k], n_boot=n_boot) if len(keep) >= 3 else None
        asp = [r["box"]["fill_height"] / r["parameters"]["box_width"] for r, ok in zip(res, m) if ok
               and r.get("box", {}).get("fill_height")]
        series.append((label, tab, fit, len(keep), sec, float(np.mean(asp)) if asp else None))
    lv = sorted({k for _, t, *_ in series for k in t})
    head = "| e / sigma | " + " | ".join(f"{lab} (deg, mean ± s.e. (n))" for lab, *_ in series) + " |"
    lines = [head, "|---|" + "---|" * len(series)]
    for v in lv:
        cells = []
        for _, t, *_ in series:
            c = t.get(v)
            cells.append("-" if not c or c["mean"] is None else
                         f"{c['mean']:.1f} ± {c['sem']:.2f} ({c['n']})" if c["sem"] is not None else f"{c['mean']:.1f} (1)")
        lines.append(f"| {v:.1f} | " + " | ".join(cells) + " |")
    lines.append("| **verdict** (whole seeds) | " + " | ".join(
        "-" if f is None else f"{f['category']}: break {f['hinge']['c']:.2f} ({f['seed_ci']['c'][0]:.2f}-"
        f"{f['seed_ci']['c'][1]:.2f}), dip {f['dip']['value']:+.1f} ({f['dip']['ci'][0]:+.1f} to "
        f"{f['dip']['ci'][1]:+.1f}), {k} seeds" if f.get("seed_ci") else f"{f.get('category')}, {k} seeds"
        for _, _, f, k, _, _ in series) + " |")
    lines.append("| dimers alone (e >= 0.1, exploratory): straight-line slope; hinge against line | " + " | ".join(
        "-" if not sec or not sec.get("line") else f"{sec['line']['b']:+.1f} deg/sigma; Delta AIC {sec['delta_aic']:.1f}: "
        f"{sec.get('category')}" for *_, sec, _ in series) + " |")
    lines.append("| fill height / box width of the settled box (mean) | " + " | ".join(
        "-" if a is None else f"{a:.2f}" for *_, a in series) + " |")

    def diff(t, a, b):
        """mean(b) - mean(a) +- the s.e. of the difference (independent runs)."""
        if not t.get(a) or not t.get(b) or t[a]["mean"] is None or t[b]["mean"] is None:
            return "-"
        if t[a]["sem"] is None or t[b]["sem"] is None:
            return f"{t[b]['mean'] - t[a]['mean']:+.1f} (one run each, no s.e.)"
        return f"{t[b]['mean'] - t[a]['mean']:+.1f} ± {math.hypot(t[a]['sem'], t[b]['sem']):.2f}"

    lines.append("| dip: angle(0.1) - angle(0), difference of means ± s.e. | " + " | ".join(
        diff(t, 0.0, 0.1) for _, t, *_ in series) + " |")
    lines.append("| rise: angle(1.0) - angle(0.1) | " + " | ".join(diff(t, 0.1, 1.0) for _, t, *_ in series) + " |")
    lines.append("| near sigma: angle(1.0) - angle(0.8) | " + " | ".join(diff(t, 0.8, 1.0) for _, t, *_ in series)
                 + " |")
    lines.append("| largest s.e. of a point (deg) | " + " | ".join(
        "-" if not any(c["sem"] is not None for c in t.values()) else
        f"{max(c['sem'] for c in t.values() if c['sem'] is not None):.2f}"
        for _, t, *_ in series) + " |")
    lines.append("| seeds (the verdict row: whole seeds only) | " + " | ".join(seeds) + " |")
    return "\n".join(lines) + "\n"


#: the aspect-ratio check: (study file, directory); readings ``n-<N>-box-<width>``
ASPECT = ("examples/fig5_size_aspect.toml", "studies/fig5-size-aspect")


def aspect_tables(root=".") -> list[dict]:
    """Per reading of the aspect study (:data:`ASPECT`): N, the box width, and per elongation the angle
    (mean ± s.e. (n)) and the settled fill height / width (mean over the runs)."""
    root = Path(root)
    f, d = root / ASPECT[0], root / ASPECT[1]
    if not f.exists() or not d.exists():
        return []
    rows = []
    for r in load_study(f).readings:
        e, y, s, res = reading_runs(f, d, r.name)
        if not e.size:
            continue
        per = {}
        for lv in np.unique(e):
            k = np.abs(e - lv) < 1e-9
            asp = [q["box"]["fill_height"] / q["parameters"]["box_width"] for q, ok in zip(res, k) if ok]
            per[float(lv)] = {**_ms(y[k]), "aspect": float(np.mean(asp))}
        rows.append({"reading": r.name, "n_grains": int(res[0]["parameters"]["n_grains"]),
                     "box_width": float(res[0]["parameters"]["box_width"]), "per_e": per})
    return rows


def aspect_markdown(rows: list[dict]) -> str:
    """The aspect table: one row per (N, box), the angle at each elongation with the realised aspect ratio,
    and for each N the spread of the angle across its boxes (widest minus narrowest box)."""
    if not rows:
        return ""
    lv = sorted({k for r in rows for k in r["per_e"]})
    lines = ["| N | box / sigma | " + " | ".join(f"e = {v:g}: angle (deg), fill height / width" for v in lv) + " |",
             "|---|---|" + "---|" * len(lv)]
    for r in sorted(rows, key=lambda r: (r["n_grains"], r["box_width"])):
        cells = []
        for v in lv:
            c = r["per_e"].get(v)
            cells.append("-" if not c else f"{c['mean']:.1f} ± {c['sem']:.2f} ({c['n']}), {c['aspect']:.2f}"
                         if c["sem"] is not None else f"{c['mean']:.1f} (1), {c['aspect']:.2f}")
        lines.append(f"| {r['n_grains']} | {r['box_width']:g} | " + " | ".join(cells) + " |")
    for n in sorted({r["n_grains"] for r in rows}):
        rs = sorted((r for r in rows if r["n_grains"] == n), key=lambda r: r["box_width"])
        if len(rs) < 2:
            continue
        cells = []
        for v in lv:
            a, b = rs[0]["per_e"].get(v), rs[-1]["per_e"].get(v)
            cells.append("-" if not a or not b or a["sem"] is None or b["sem"] is None else
                         f"{b['mean'] - a['mean']:+.1f} ± {math.hypot(a['sem'], b['sem']):.2f}")
        lines.append(f"| {n}: widest - narrowest box | {rs[-1]['box_width']:g} - {rs[0]['box_width']:g} | "
                     + " | ".join(cells) + " |")
    return "\n".join(lines) + "\n"


def figure_aspect(rows: list[dict], path) -> bool:
    """The angle against the settled fill height / box width (log scale), one line per (N, elongation)."""
    from ..plotting import pyplot as _plt

    if not rows:
        return False
    plt = _plt()
    fig, ax = plt.subplots(figsize=(6.4, 4.2))
    lv = sorted({k for r in rows for k in r["per_e"]})
    for i, v in enumerate(lv):
        for n, mk, ls in ((300, "o", "-"), (1000, "s", "--")):
            rs = sorted((r for r in rows if r["n_grains"] == n and v in r["per_e"]), key=lambda r: -r["box_width"])
            if not rs:
                continue
            x = [r["per_e"][v]["aspect"] for r in rs]
            y = [r["per_e"][v]["mean"] for r in rs]
            err = [r["per_e"][v]["sem"] or 0.0 for r in rs]
            ax.errorbar(x, y, yerr=err, marker=mk, ls=ls, color=f"C{i}", capsize=2, ms=5,
                        label=f"N = {n}, e = {v:g} sigma")
    ax.set_xscale("log")
    from matplotlib.ticker import FixedLocator, NullFormatter, NullLocator
    ax.xaxis.set_major_locator(FixedLocator([0.1, 0.2, 0.5, 1.0, 2.0, 5.0]))   # plain labels that do not collide
    ax.xaxis.set_major_formatter(lambda v, _pos: f"{v:g}")
    ax.xaxis.set_minor_locator(NullLocator())
    ax.xaxis.set_minor_formatter(NullFormatter())
    ax.set_xlabel("fill height / box width of the settled box (log scale)")
    ax.set_ylabel("angle of repose / deg (10-90 % fit)")
    ax.set_title("The box's aspect ratio at two sizes (preset, poured in layers of 30 sigma)", fontsize=9.5)
    ax.grid(alpha=0.3)
    ax.legend(fontsize=7.5, ncol=2)
    fig.tight_layout()
    fig.savefig(path, dpi=130)
    plt.close(fig)
    return True


def figure_size(root, path) -> bool:
    """The angle against the elongation at N = 300 (the confirmation's preset), 1000 and 3000 (poured in layers),
    mean ± s.e. per point; N = 3000 dropped at once (6 runs lost) drawn faint for comparison."""
    from ..plotting import pyplot as _plt

    root = Path(root)
    sets = [("N = 300", N300, 1.0), ("N = 1000", SIZES[0], 1.0), ("N = 3000, in layers", SIZES[1], 1.0),
            ("N = 3000, dropped at once", ("-", "examples/fig5_size.toml", "studies/fig5-size", "n-3000"), 0.35)]
    plt = _plt()
    fig, ax = plt.subplots(figsize=(6.4, 4.2))
    drawn = False
    for k, (lab, source, alpha) in enumerate(sets):
        e, y, s, _ = size_runs(*source, root)
        if not e.size:
            continue
        lv = np.unique(e)
        m = [float(np.mean(y[np.abs(e - v) < 1e-9])) for v in lv]
        se = [_ms(y[np.abs(e - v) < 1e-9])["sem"] or 0.0 for v in lv]
        ax.errorbar(lv + 0.006 * (k - 1.5), m, yerr=se, marker="os^v"[k], ms=4, capsize=2, alpha=alpha,
                    color=f"C{min(k, 2)}", ls="-" if alpha == 1.0 else ":",
                    label=f"{lab} ({np.unique(s).size} seeds, {e.size} runs)")
        drawn = True
    ax.set_xlabel("elongation e / sigma")
    ax.set_ylabel("angle of repose / deg (10-90 % fit)")
    ax.set_title("Fig. 5 at three sizes (preset, box scaled with sqrt(N))", fontsize=9.5)
    ax.grid(alpha=0.3)
    ax.legend(fontsize=7.5, loc="upper center", ncol=2)
    lo, hi = ax.get_ylim()
    ax.set_ylim(lo, hi + 0.18 * (hi - lo))            # room for the legend above the curves
    fig.tight_layout()
    if drawn:
        fig.savefig(path, dpi=130)
    plt.close(fig)
    return drawn


def pour_check_markdown(root=".", checks=None) -> str:
    """Does pouring in layers move the angle? For each check of :data:`POUR_CHECKS`, per elongation: the angle
    dropped at once and poured in layers (mean ± s.e. (n)), their difference over the seeds that ran both
    (the same placement of the same grains: a paired difference, mean ± s.e. (pairs)), the peak overlap and
    the pour's simulated time; a last row pools the elongations (the mean paired difference, its s.e. over
    all pairs)."""
    root = Path(root)
    out = []
    for label, f, d, a, b in (POUR_CHECKS if checks is None else checks):
        ea, ya, sa, ra = reading_runs(root / f, root / d, a)
        eb, yb, sb, rb = reading_runs(root / f, root / d, b)
        if not ea.size or not eb.size:
            continue
        lines = [f"**{label}**", "",
                 "| e / sigma | dropped at once (deg) | in layers of 30 sigma (deg) | layers - dropped, paired (deg) | "
                 "peak overlap / r, dropped : layers | pour time (s), dropped : layers |",
                 "|---|---|---|---|---|---|"]
        pooled = []
        for lv in sorted(set(np.round(ea, 9)) | set(np.round(eb, 9))):
            ka, kb = np.abs(ea - lv) < 1e-9, np.abs(eb - lv) < 1e-9
            A, B = dict(zip(sa[ka], ya[ka])), dict(zip(sb[kb], yb[kb]))
            pair = [B[u] - A[u] for u in sorted(set(A) & set(B))]
            pooled += pair
            ma, mb, md = _ms(ya[ka]), _ms(yb[kb]), _ms(pair)

            def show(m):
                return "-" if m["mean"] is None else (f"{m['mean']:.2f} ± {m['sem']:.2f} ({m['n']})" if m["sem"]
                                                      is not None else f"{m['mean']:.2f} (1)")

            def med(res, k, key):
                v = [r[key] if key == "peak_overlap" else r["pour"]["sim_time"] for r, ok in zip(res, k) if ok]
                return f"{np.mean(v):.2f}" if v else "-"

            lines.append(f"| {lv:.1f} | {show(ma)} | {show(mb)} | {show(md).replace('(', '(pairs ')} | "
                         f"{med(ra, ka, 'peak_overlap')} : {med(rb, kb, 'peak_overlap')} | "
                         f"{med(ra, ka, 'pour')} : {med(rb, kb, 'pour')} |")
        pm = _ms(pooled)
        if pm["sem"] is not None:
            lines.append(f"| all | | | {pm['mean']:+.2f} ± {pm['sem']:.2f} (pairs {pm['n']}) | | |")
        out.append("\n".join(lines))
    return "\n\n".join(out) + "\n" if out else ""


#: the rest rule at three sizes: the study of the other rules (``examples/fig5_size_rest.toml``)
REST = ("examples/fig5_size_rest.toml", "studies/fig5-size-rest")
#: (label, the twins: (study file, directory, reading) of the size table's runs, the rest study's reading prefix)
REST_TWINS = [("N = 300", N300[1:], "n-300"), ("N = 1000", SIZES[0][1:], "n-1000"),
              ("N = 3000 (layers)", SIZES[1][1:], "n-3000-layered")]
#: (reading suffix, what the rule is); the table's own rule is rest_threshold = 1e-4 m g sigma, measured at the call
REST_RULES = [("observe-100", "stricter, measured 1 s (100 sqrt(sigma/g)) after the rest call"),
              ("rest-1e-3", "looser, rest_threshold 1e-3")]


def rest_rule_markdown(root=".") -> str:
    """Does the rest rule move the angle, and more at large N? The paired table of the rest study (:data:`REST`).

    For every size of :data:`REST_TWINS` and rule of :data:`REST_RULES`, per elongation: the twins' angle
    (the size table's runs of the same seeds, rest_threshold = 1e-4) and the rule's angle minus its twin's,
    paired by seed (the same scene and placement: mean ± s.e. (pairs)); an "all" row pools the pairs of
    every elongation; a last row per rule gives the largest N's pooled difference minus the smallest's
    (independent pairs: the s.e. add in quadrature). For the stricter rule the column "rest call" is the
    largest |angle_at_rest - twin's angle_at_rest|: 0 when the run was its twin's, step for step, up to the
    call, so that its difference is what the later measurement alone changes.

    Example
    -------
    No rest study under the root, no table:

    >>> rest_rule_markdown("/nonexistent")
    ''
    """
    root = Path(root)
    f, d = root / REST[0], root / REST[1]
    if not f.exists() or not d.exists():
        return ""
    names = {r.name for r in load_study(f).readings}

    def show(m, sign=False):
        if m["mean"] is None:
            return "-"
        v = f"{m['mean']:+.2f}" if sign else f"{m['mean']:.2f}"
        return f"{v} ± {m['sem']:.2f} ({m['n']})" if m["sem"] is not None else f"{v} (1)"

    head = ("| N | e / sigma | twins, rest_threshold 1e-4 (deg) | "
            + " | ".join(f"{lab}, minus twin (deg, paired)" for _, lab in REST_RULES)
            + " | stricter: its rest call minus the twin's (max abs, deg) | run time, twin : " + " : ".join(
                s for s, _ in REST_RULES) + " (s, mean) |")
    lines = [head, "|---|---|---|" + "---|" * len(REST_RULES) + "---|---|"]
    pooled_by = {}
    for label, (tf, td, treading), prefix in REST_TWINS:
        te, ty, ts, tres = reading_runs(root / tf, root / td, treading)
        rules = []
        for suffix, _ in REST_RULES:
            name = f"{prefix}-{suffix}"
            rules.append(reading_runs(f, d, name) if name in names else (np.zeros(0), np.zeros(0), np.zeros(0, int), []))
        if not any(r[0].size for r in rules) or not te.size:
            continue
        pooled = [[] for _ in REST_RULES]
        for lv in sorted(set(np.round(np.concatenate([r[0] for r in rules]), 9))):
            kt = np.abs(te - lv) < 1e-9
            twin = {int(u): (float(a), q) for u, a, q, ok in zip(ts, ty, tres, kt) if ok}
            diffs, calls, times, seeds_paired = [], [], [[] for _ in range(len(REST_RULES) + 1)], set()
            for j, (re_, ry, rs, rres) in enumerate(rules):
                k = np.abs(re_ - lv) < 1e-9
                pair = [(int(u), float(a), q) for u, a, q, ok in zip(rs, ry, rres, k) if ok and int(u) in twin]
                diffs.append([a - twin[u][0] for u, a, _ in pair])
                pooled[j] += diffs[-1]
                seeds_paired |= {u for u, _, _ in pair}
                times[j + 1] += [q.get("run_time", q.get("wall_time")) or 0.0 for _, _, q in pair]
                if REST_RULES[j][0].startswith("observe"):
                    calls += [abs(q["angle_at_rest"] - twin[u][1]["angle_at_rest"]) for u, _, q in pair
                              if q.get("angle_at_rest") is not None and twin[u][1].get("angle_at_rest") is not None]
            times[0] = [twin[u][1].get("run_time", twin[u][1].get("wall_time")) or 0.0 for u in sorted(seeds_paired)]
            tw = _ms([twin[u][0] for u in sorted(seeds_paired)])
            call = f"{max(calls):.2g}" if calls else "-"
            cost = " : ".join(f"{np.mean(t):.0f}" if t else "-" for t in times)
            lines.append(f"| {label} | {lv:.1f} | {show(tw)} | " + " | ".join(show(_ms(x), True) for x in diffs)
                         + f" | {call} | {cost} |")
        pooled_by[label] = [_ms(x) for x in pooled]
        lines.append(f"| {label} | all | | " + " | ".join(f"**{show(m, True)}**" for m in pooled_by[label])
                     + " | | |")
    if len(pooled_by) > 1:
        lo, hi = list(pooled_by)[0], list(pooled_by)[-1]
        cells = []
        for a, b in zip(pooled_by[lo], pooled_by[hi]):
            cells.append("-" if a["sem"] is None or b["sem"] is None else
                         f"{b['mean'] - a['mean']:+.2f} ± {math.hypot(a['sem'], b['sem']):.2f}")
        lines.append(f"| {hi} - {lo} | all | | " + " | ".join(cells) + " | | |")
    if len(lines) <= 2:
        return ""
    return "\n".join(lines) + "\n\n" + _threshold_markdown(root)


def _threshold_markdown(root) -> str:
    """Within the size table's own runs (every seed, added ones included): the right flank's angle when the
    kinetic energy per grain first fell below 1e-3 and 1e-2 m g sigma, minus its angle at the rest call
    (``angle_at_threshold`` and ``angle_at_rest`` of each record: the same pile, earlier), mean ± s.e. (runs)."""
    lines = ["| N | e / sigma | first below 1e-3, minus at the call (deg, right flank) | first below 1e-2, minus at "
             "the call |", "|---|---|---|---|"]
    for label, source, _ in REST_TWINS:
        e, _, _, res = size_runs(label.split(" (")[0], *source, root)
        for lv in (0.0, 0.5, 1.0):
            k = [r for r, x in zip(res, e) if abs(x - lv) < 1e-9 and r.get("angle_at_rest") is not None]
            if not k:
                continue
            cells = []
            for thr in ("0.001", "0.01"):
                d = [r["angle_at_threshold"][thr] - r["angle_at_rest"] for r in k
                     if (r.get("angle_at_threshold") or {}).get(thr) is not None]
                m = _ms(d)
                cells.append("-" if m["mean"] is None else f"{m['mean']:+.2f} ± {m['sem']:.2f} ({m['n']})"
                             if m["sem"] is not None else f"{m['mean']:+.2f} (1)")
            lines.append(f"| {label} | {lv:.1f} | " + " | ".join(cells) + " |")
    return "\n".join(lines) + "\n" if len(lines) > 2 else ""


def exploration_intervals(root=".", n_boot: int = 2000) -> str:
    """Markdown: for every reading of the exploration (``examples/fig5_sensitivity.toml``) with at least five
    elongations, the break with today's per-point interval beside the seed-resampled one, both verdicts,
    and the two diagnostics (the share of resamples near 0.5, the profile-likelihood set)."""
    root = Path(root)
    f, d = root / "examples/fig5_sensitivity.toml", root / "studies/fig5-sensitivity"
    if not f.exists() or not d.exists():
        return ""
    lines = ["| reading (seeds 1-10) | break c | 95 % per-point | 95 % seed-resampled | per-point verdict | seed verdict "
             "| resamples with c in 0.4-0.6 | profile-likelihood set of c |", "|---|---|---|---|---|---|---|---|"]
    for r in load_study(f).readings:
        if len(r.elongations) < 5:
            continue
        e, y, sd, _ = reading_runs(f, d, r.name)
        fit = seed_bootstrap_threshold(e, y, sd, n_boot=n_boot)
        if not fit.get("seed_ci"):
            lines.append(f"| `{r.name}` | {fit.get('verdict', '-')} | | | | | | |")
            continue
        h, p = fit["hinge"], fit["profile"]
        lines.append(f"| `{r.name}` | {h['c']:.2f} | {fit['per_point']['c'][0]:.2f}-{fit['per_point']['c'][1]:.2f} | "
                     f"{fit['seed_ci']['c'][0]:.2f}-{fit['seed_ci']['c'][1]:.2f} | {fit['per_point_category']} | "
                     f"{fit['category']} | {fit['c_near_mass']:.0%} | {p['hull'][0]:.2f}-{p['hull'][1]:.2f}, "
                     f"{'holds' if p['contains_near'] else 'excludes'} 0.5 |")
    return "\n".join(lines) + "\n"


def _size_outputs(root: Path, out: Path, n_boot: int, tables: dict | None = None) -> int:
    """The size study's outputs: the structure figure across sizes, ``size.md``, the pour check's ``check.md``,
    the rest rule's ``rest.md`` (:func:`rest_rule_markdown`), the aspect study's ``aspect.md`` / ``aspect.json`` and the
    figures of the size and the aspect ratio."""
    import shutil

    from ..io import write_json_atomic, write_text_atomic

    if tables is None:                    # (--size-only: the sizes, N = 300 with its added seeds)
        tables = size_tables(root)
        if (out / "structure.json").exists():    # the sizes' entries of the full run's structure.json, renewed
            whole = json.loads((out / "structure.json").read_text(encoding="utf-8"))
            whole.update({k: v for k, v in tables.items() if k.startswith("N = ")})
            write_json_atomic(out / "structure.json", whole)
    figs = (root / "docs" / "figures").is_dir()
    size = {k: v for k, v in tables.items() if k.startswith("N = ")}
    if len(size) > 1 and figure_structure(size, out / "structure_size.png") and figs:
        shutil.copyfile(out / "structure_size.png", root / "docs" / "figures" / "fig5_size_structure.png")
    smd = size_markdown([], root, n_boot=n_boot)
    write_text_atomic(out / "size.md", smd)
    print(smd)
    rmd = rest_rule_markdown(root)
    if rmd:
        write_text_atomic(root / REST[1] / "rest.md", rmd)
        print(rmd)
    pmd = pour_check_markdown(root)
    if pmd and (root / "studies" / "fig5-size-pour-check").is_dir():
        write_text_atomic(root / "studies" / "fig5-size-pour-check" / "check.md", pmd)
        print(pmd)
    if figs:
        figure_size(root, root / "docs" / "figures" / "fig5_size_angles.png")
    arows = aspect_tables(root)
    if arows:
        amd = aspect_markdown(arows)
        write_text_atomic(root / ASPECT[1] / "aspect.md", amd)
        write_json_atomic(root / ASPECT[1] / "aspect.json", arows)
        figure_aspect(arows, root / ASPECT[1] / "aspect.png")
        print(amd)
    return 0


def main(argv=None) -> int:
    """``python -m granular.experiments.confirm [--rule-check] [--root .] [--out studies/fig5-confirmation]``."""
    import argparse

    from ..io import write_json_atomic, write_text_atomic

    ap = argparse.ArgumentParser(prog="python -m granular.experiments.confirm", description=__doc__.split("\n")[0])
    ap.add_argument("--root", default=".", help="the repository root (study files and records are relative to it)")
    ap.add_argument("--out", default="studies/fig5-confirmation", help="where verdict.md / verdict.json go")
    ap.add_argument("--boot", type=int, default=2000, help="seed resamples")
    ap.add_argument("--rule-check", action="store_true", help="also the simulation check of the rule (minutes)")
    ap.add_argument("--reps", type=int, default=200, help="synthetic studies per scenario of the rule check")
    ap.add_argument("--no-structure", action="store_true", help="skip the structure tables and figure")
    ap.add_argument("--size-only", action="store_true",
                    help="only the size study's tables and figures (size.md, the pour check, the aspect study)")
    a = ap.parse_args(argv)
    root, out = Path(a.root), Path(a.root) / a.out
    if a.size_only:
        return _size_outputs(root, out, a.boot)
    rows = phase_rows(PLAN, root, n_boot=a.boot)
    md = ["# Fig. 5: exploration against confirmation", "",
          "Written by `python -m granular.experiments.confirm` from the run records (the rule: "
          "`PREREGISTRATION.md`). Break c and rise d of the flat-then-rise fit to every run; the verdict "
          "uses the seed-resampled (cluster bootstrap) intervals, the per-point verdict is today's rule for "
          "comparison.", "", verdict_markdown(rows)]
    result = {"rows": rows}
    out.mkdir(parents=True, exist_ok=True)
    write_text_atomic(out / "verdict.md", "\n".join(md) + "\n")
    write_text_atomic(out / "verdict_table.md", md[-1])        # the table alone, for the docs' snippets
    write_text_atomic(out / "secondary_table.md", secondary_markdown(rows))
    write_json_atomic(out / "verdict.json", result)
    print("\n".join(md))
    write_text_atomic(out / "exploration_intervals.md", exploration_intervals(root, n_boot=a.boot))
    if not a.no_structure:
        tables, corr = {}, {}
        for label, phases in PLAN:
            for phase, f, d, reading in phases:
                if phase != "confirmation":
                    continue
                e, y, sd, res = reading_runs(root / f, root / d, reading)
                if e.size:
                    tables[reading] = structure_table(e, y, res)
                    corr[reading] = within_correlations(e, y, res)
        tables.update(size_tables(root))
        write_json_atomic(out / "structure.json", tables)
        write_json_atomic(out / "structure_correlations.json", corr)
        cl = ["| measure | " + " | ".join(f"`{k}`" for k in corr) + " |", "|---|" + "---|" * len(corr)]
        for path, lab in STRUCTURE_KEYS:
            key = ".".join(path)
            cells = []
            for k in corr:
                c = corr[k].get(key, {})
                cells.append("-" if c.get("r") is None else f"{c['r']:+.2f}" + (
                    f" ({c['ci'][0]:+.2f} to {c['ci'][1]:+.2f})" if c.get("ci") else "") + f", n = {c['n']}")
            cl.append(f"| {lab} | " + " | ".join(cells) + " |")
        write_text_atomic(out / "structure_correlations.md", "\n".join(cl) + "\n")
        conf = {k: v for k, v in tables.items() if not k.startswith("N = ")}
        if conf and figure_structure(conf, out / "structure.png") and (root / "docs" / "figures").is_dir():
            import shutil                       # the docs page shows the committed figure
            shutil.copyfile(out / "structure.png", root / "docs" / "figures" / "fig5_confirmation_structure.png")
        _size_outputs(root, out, a.boot, tables)
    if a.rule_check:
        e, y, s, _ = reading_runs(root / "examples/fig5_sensitivity.toml", root / "studies/fig5-sensitivity",
                                  "damping-1e4")
        sc = seed_scatter(e, y, s)
        h = seed_bootstrap_threshold(e, y, s, n_boot=200)["hinge"]
        checks = []
        rng = np.random.default_rng(25)
        for n in (10, 20):
            for c in (0.5, 0.75, 0.85, None):
                checks.append(rule_check(c, h["d"], sc, n_seeds=n, n_rep=a.reps, n_boot=300, base=h["a"], rng=rng))
        rc = {"scatter_from": "studies/fig5-sensitivity damping-1e4 (seeds 1-10)",
                                "scatter": sc, "rise": h["d"], "base": h["a"], "checks": checks}
        md = ["# The Fig. 5 rule on synthetic curves with a known break", "", "Written by `python -m granular.experiments.confirm --rule-check`.", "", "## The measured scatter of the preset, seeds 1-10", "",
               f"Seed offset std {sc['seed_std']:.2f} deg, run scatter per elongation "
               f"{min(sc['std']):.2f}-{max(sc['std']):.2f} deg; true rise {h['d']:.1f} deg/sigma from a flat "
               f"{h['a']:.1f} deg. {a.reps} synthetic studies per line.", "",
               "| seeds | true break | P(supported) seed / per-point | P(elsewhere) seed / per-point | "
               "P(no threshold or no rise) seed / per-point | coverage of the true break seed / per-point |",
               "|---|---|---|---|---|---|"]
        for c in checks:
            tb = "the measured mean curve" if c["true_c"] is None else f"{c['true_c']:.2f}"
            cov = ("-" if c["coverage_seed"] is None else f"{c['coverage_seed']:.2f} / {c['coverage_per_point']:.2f}")
            md.append(f"| {c['n_seeds']} | {tb} | {c['seed']['supported']:.2f} / {c['per_point']['supported']:.2f} | "
                      f"{c['seed']['elsewhere']:.2f} / {c['per_point']['elsewhere']:.2f} | "
                      f"{c['seed']['no threshold'] + c['seed']['no rise']:.2f} / "
                      f"{c['per_point']['no threshold'] + c['per_point']['no rise']:.2f} | {cov} |")
        write_text_atomic(out / "rule_check.md", "\n".join(md) + "\n")
        write_text_atomic(out / "rule_check_table.md", "\n".join(md[6:]) + "\n")
        write_json_atomic(out / "rule_check.json", rc)
        print("\n".join(md))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
