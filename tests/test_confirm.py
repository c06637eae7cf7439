"""Issue 25: intervals that resample seeds, the check of the Fig. 5 rule, the verdict table, the pile's structure.

Every statistic is tested on synthetic data with a known answer (no simulated result is hard-coded).
"""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from granular.analysis.structure import coulomb_fraction, fabric_anisotropy, nematic_order, pile_structure
from granular.experiments.confirm import (reading_runs, rule_check, seed_scatter, structure_table, verdict_markdown,
                                          phase_rows)
from granular.experiments.study import (fit_threshold, loads_study, run_study, seed_bootstrap_threshold,
                                        threshold_verdict)

LV = np.linspace(0.0, 1.0, 11)


def _curves(n_seeds, c, d, seed_std, run_std, rng, base=16.0):
    s = np.repeat(np.arange(n_seeds), LV.size)
    e = np.tile(LV, n_seeds)
    y = base + d * np.maximum(0.0, e - c) + rng.normal(0, seed_std, n_seeds)[s] + rng.normal(0, run_std, e.size)
    return e, y, s


# ---------------------------------------------------------------------------------- the seed bootstrap
def test_seed_bootstrap_recovers_a_planted_break_and_keeps_the_point_estimates():
    e, y, s = _curves(20, 0.5, 12.0, 0.5, 0.3, np.random.default_rng(1))
    f = seed_bootstrap_threshold(e, y, s, n_boot=400, point_boot=200)
    assert f["category"] == "supported" and f["n_seeds"] == 20
    assert f["seed_ci"]["c"][0] <= 0.5 <= f["seed_ci"]["c"][1]
    assert f["hinge"] == fit_threshold(e, y, n_boot=200)["hinge"]          # same fit, other intervals
    assert f["seed_ci"]["d"][0] > 0


def test_seed_bootstrap_is_reproducible_and_resamples_whole_seeds():
    e, y, s = _curves(10, 0.6, 10.0, 0.5, 0.5, np.random.default_rng(2))
    a = seed_bootstrap_threshold(e, y, s, n_boot=200, point_boot=100, seed=4)
    b = seed_bootstrap_threshold(e, y, s, n_boot=200, point_boot=100, seed=4)
    assert a["seed_ci"] == b["seed_ci"] and a["dip"] == b["dip"]
    # the dip is a paired difference: a seed's common offset cancels in it only if seeds are resampled whole.
    # With a large seed offset (3 deg) and little run noise (0.2 deg) the seed interval of the dip is narrow;
    # resampling the two elongations independently would give a width of about 2 * 1.96 * 3 * sqrt(2 / 20) = 3.7
    e, y, s = _curves(20, 0.5, 12.0, 3.0, 0.2, np.random.default_rng(3))
    f = seed_bootstrap_threshold(e, y, s, n_boot=500, point_boot=100)
    lo, hi = f["dip"]["ci"]
    assert hi - lo < 0.6 and lo <= f["dip"]["value"] <= hi
    assert f["dip"]["category"] == "no clear change"      # the planted curve is flat from 0 to 0.1


def test_seed_bootstrap_sees_a_dip():
    e, y, s = _curves(12, 0.5, 12.0, 0.3, 0.3, np.random.default_rng(5))
    y = y - 2.0 * (e > 0.05)                                   # everything after e = 0 sits 2 deg lower
    f = seed_bootstrap_threshold(e, y, s, n_boot=300, point_boot=100)
    assert f["dip"]["category"] == "dip" and f["dip"]["value"] == pytest.approx(-2.0, abs=0.5)


def test_too_few_seeds_or_elongations_is_not_tested():
    e, y, s = _curves(2, 0.5, 10.0, 0.1, 0.1, np.random.default_rng(0))
    assert seed_bootstrap_threshold(e, y, s, n_boot=50)["category"] == "not tested"
    k = e < 0.35
    assert seed_bootstrap_threshold(e[k], y[k], s[k], n_boot=50)["category"] == "not tested"


def test_threshold_verdict_categories():
    assert threshold_verdict(1.0, 5.0, [1, 9], 0.5, [0.4, 0.6])[0] == "no threshold"
    assert threshold_verdict(9.0, 5.0, [-1, 9], 0.5, [0.4, 0.6])[0] == "no rise"
    assert threshold_verdict(9.0, -5.0, [-9, -1], 0.5, [0.4, 0.6])[0] == "no rise"
    assert threshold_verdict(9.0, 5.0, [1, 9], 0.5, [0.4, 0.6])[0] == "supported"
    assert threshold_verdict(9.0, 5.0, [1, 9], 0.8, [0.7, 0.9])[0] == "elsewhere"


# ---------------------------------------------------------------------------------- the rule's own check
def test_rule_check_reduced_finds_a_true_break_and_rejects_a_far_one():
    sc = {"elongations": LV, "std": np.full(11, 0.4), "seed_std": 0.2, "means": np.full(11, 16.0)}
    rng = np.random.default_rng(7)
    at = rule_check(0.5, 15.0, sc, n_seeds=12, n_rep=20, n_boot=150, rng=rng)
    far = rule_check(0.85, 15.0, sc, n_seeds=12, n_rep=20, n_boot=150, rng=rng)
    assert at["seed"]["supported"] >= 0.8 and at["coverage_seed"] >= 0.8
    assert far["seed"]["supported"] <= 0.2 and far["coverage_seed"] >= 0.7
    assert sum(at["seed"].values()) == pytest.approx(1.0) and sum(far["per_point"].values()) == pytest.approx(1.0)
    flat = rule_check(None, 0.0, sc, n_seeds=12, n_rep=10, n_boot=100, rng=rng)     # the truth: a flat curve
    assert flat["coverage_seed"] is None and flat["seed"]["supported"] <= 0.3


def test_seed_scatter_splits_a_planted_seed_offset():
    rng = np.random.default_rng(11)
    e, y, s = _curves(1000, 0.5, 0.0, 1.5, 0.7, rng)
    sc = seed_scatter(e, y, s)
    assert sc["seed_std"] == pytest.approx(1.5, rel=0.1) and sc["within_std"] == pytest.approx(0.7, rel=0.05)
    assert np.allclose(sc["std"], math.hypot(1.5, 0.7), rtol=0.15)


# ---------------------------------------------------------------------------------- the structure measures
def test_nematic_fabric_and_coulomb_known_answers():
    rng = np.random.default_rng(0)
    assert nematic_order(rng.uniform(-np.pi, np.pi, 20000))[0] < 0.03           # isotropic axes
    S, d = nematic_order(np.full(5, 0.3) + np.array([0, np.pi, 0, -np.pi, 0]))  # head-tail symmetric
    assert S == pytest.approx(1.0) and d == pytest.approx(0.3)
    assert nematic_order([np.pi / 2] * 3, reference=0.0)[0] == pytest.approx(-1.0)
    t = rng.uniform(-np.pi, np.pi, 20000)
    assert fabric_anisotropy(np.cos(t), np.sin(t))[0] < 0.05
    # P(theta) ~ 1 + a cos 2(theta - pi/2), a = 0.6, by rejection: the fabric returns a and the vertical
    t = rng.uniform(-np.pi, np.pi, 200000)
    keep = rng.uniform(0, 1.6, t.size) < 1 + 0.6 * np.cos(2 * (t - np.pi / 2))
    a, d = fabric_anisotropy(np.cos(t[keep]), np.sin(t[keep]))
    assert a == pytest.approx(0.6, abs=0.02) and d == pytest.approx(np.pi / 2, abs=0.02)
    assert coulomb_fraction([1, 1, 1, 1], [0.2, -0.2, 0.1, 0.0], 0.2) == 0.5
    assert math.isnan(coulomb_fraction([0.0], [0.0], 0.2))


def test_pile_structure_of_a_dimer_lying_on_a_floor():
    from granular import Dimer, FlatWall, LinearSpringDashpot, Simulation

    sim = Simulation(law=LinearSpringDashpot(stiffness=1e4, friction=0.2),
                     walls=[FlatWall((-5.0, 0.0), (5.0, 0.0), name="floor")])
    g = Dimer(0.5, 1.0)
    sim.add_grains(g, [[0.0, 0.4995], [3.0, 0.4995]])            # two dimers lying flat (axis along x)
    r = pile_structure(sim, friction=0.2, sigma=1.0, floor=0.0,
                       flanks={"right": {"region": [-1.0, 1.0], "intercept": 1.0, "slope": 0.0}})
    assert r["n_grains"] == 2 and r["z"] == 0.0 and r["z_walls"] == 1.0 and r["rattlers"] == 1.0
    assert r["nematic"] == pytest.approx(1.0) and r["horizontal_order"] == pytest.approx(1.0)
    assert r["surface"]["n"] == 1 and r["surface"]["along_flank"] == pytest.approx(1.0)   # only the one at x = 0
    assert r["coulomb"] == 0.0 and r["surface"]["sliding"] == 0.0                         # at rest: no friction
    json.dumps(r)


def test_structure_table_averages_per_elongation_and_skips_old_records():
    res = [{"structure": {"z": 3.0, "surface": {"sliding": 0.5}}}, {"structure": {"z": 4.0}}, {}]
    t = structure_table([0.5, 0.5, 0.5], [10.0, 12.0, 14.0], res)
    assert t[0]["angle"]["mean"] == 12.0 and t[0]["angle"]["n"] == 3
    assert t[0]["z"]["mean"] == 3.5 and t[0]["z"]["n"] == 2 and t[0]["surface.sliding"]["n"] == 1


# ---------------------------------------------------------------------------------- the records, end to end
TINY = """
[study]
elongations = "0:1:0.25"
seeds = 3
first_seed = 1001
bootstrap = 100
[scene]
dissipation = 1e3
shear_dissipation = 1e3
n_grains = 4
box_width = 4.0
floor_length = 10.0
max_time = 0.01
rest_threshold = 1e-2
[[reading]]
name = "paper"
"""


def test_records_carry_the_structure_and_feed_the_verdict_table(tmp_path):
    (tmp_path / "s.toml").write_text(TINY)
    s = run_study(loads_study(TINY), tmp_path / "out", workers=1, progress=False)
    assert s["runs"] >= 10                   # a 4-grain heap may fail its flank fit: recorded, left out
    e, y, seeds, res = reading_runs(tmp_path / "s.toml", tmp_path / "out", "paper")
    assert e.size == s["runs"] and set(seeds.tolist()) <= {1001, 1002, 1003}
    assert all("z" in r["structure"] and "surface" in r["structure"] for r in res)
    whole = [u for u in (1001, 1002, 1003) if (seeds == u).sum() == 5]
    plan = [("tiny", [("exploration", "s.toml", "out", "paper"), ("confirmation", "missing.toml", "none", "paper")])]
    rows = phase_rows(plan, tmp_path, n_boot=50)
    assert rows[0]["seeds"] == whole and rows[0]["runs_used"] == 5 * len(whole) and rows[1]["runs"] == 0
    md = verdict_markdown(rows)
    assert "no runs yet" in md and md.count("\n") == 4 and md.splitlines()[1].count("|") == 14
    assert "window_seeds" in s["readings"][0]["models"]


def test_diagnostics_see_where_the_resampled_breaks_fall():
    e, y, s = _curves(20, 0.5, 12.0, 0.2, 0.3, np.random.default_rng(8))
    f = seed_bootstrap_threshold(e, y, s, n_boot=300, point_boot=100)
    assert f["c_near_mass"] > 0.8 and f["profile"]["contains_near"]
    e, y, s = _curves(20, 0.8, 30.0, 0.2, 0.3, np.random.default_rng(9))
    f = seed_bootstrap_threshold(e, y, s, n_boot=300, point_boot=100)
    assert f["c_near_mass"] < 0.05 and not f["profile"]["contains_near"]
    assert f["profile"]["hull"][0] <= 0.8 <= f["profile"]["hull"][1]
