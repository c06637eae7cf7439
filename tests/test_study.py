"""granular.experiments.study: the file, the matrix, the threshold test, the measures, resuming, the CLI."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from granular.analysis import SurfaceProfile, heap_geometric_angles
from granular.experiments.cli import main
from granular.errors import GranularError
from granular.experiments.presets import PaperScene
from granular.experiments.study import (PACKING_GUESS, Reading, box_width_for_aspect, fit_threshold, loads_study, run_angles,
                            run_study, summarize_study)
from granular.walls import RoughWall, SphereWall

TINY = """
[study]
elongations = [0.0, 0.5]
seeds = 2
bootstrap = 100
[scene]
dissipation = 1e3         # the damping this 4-grain scene was tuned with (the preset's is 1e4)
shear_dissipation = 1e3
n_grains = 4
box_width = 4.0
floor_length = 10.0
max_time = 0.01
rest_threshold = 1e-2
[[reading]]
name = "paper"
[[reading]]
name = "damped"
dissipation = 1e4
elongations = [0.5]
seeds = [7]
"""


# ------------------------------------------------------------------------------------------------ the file
def test_study_file_resolves_readings_seeds_and_elongations():
    s = loads_study(TINY)
    assert [r.name for r in s.readings] == ["paper", "damped"]
    assert s.readings[0].elongations == (0.0, 0.5) and s.readings[0].seeds == (1, 2)
    assert s.readings[1].elongations == (0.5,) and s.readings[1].seeds == (7,)
    assert s.readings[1].changes == {"dissipation": 1e4}
    # seed-major: seed 1 of every reading and elongation before seed 2
    assert [(r.name, e, sd) for r, e, sd in s.jobs_all()] == [
        ("paper", 0.0, 1), ("paper", 0.5, 1), ("paper", 0.0, 2), ("paper", 0.5, 2), ("damped", 0.5, 7)]
    assert loads_study(s.to_toml()).readings == s.readings           # the resolved file reads back the same


def test_study_file_reports_every_problem_at_once():
    text = """
[study]
seeds = 0
bootstrp = 3
[scene]
elongation = 0.2
[[reading]]
name = "a b"
box_widht = 3
[[reading]]
name = "x"
box_aspect = -1
[[reading]]
name = "x"
"""
    with pytest.raises(GranularError) as err:
        loads_study(text, source="s.toml")
    msg = str(err.value)
    for part in ("study.seeds", "bootstrp", "scene.elongation", "reading[0].name", "box_widht", "box_width?",
                 "reading[1].box_aspect", "reading[2].name = 'x'"):
        assert part in msg, part
    assert msg.startswith("s.toml: ") and "problems" in msg


def test_every_runs_scene_is_checked_before_anything_runs():
    text = TINY + '\n[[reading]]\nname = "narrow"\nbox_width = 2.2\nelongations = [0.0, 1.0]\n'
    with pytest.raises(GranularError, match=r"reading\[2\] .*too narrow|reading\[2\]\.box_width.*too narrow"):
        loads_study(text)
    with pytest.raises(GranularError, match="box_aspect and box_width"):
        loads_study(TINY + '\n[[reading]]\nname = "both"\nbox_width = 30.0\nbox_aspect = 1.0\n')
    with pytest.raises(GranularError, match=r"at least one \[\[reading\]\]"):
        loads_study("[study]\nseeds = 1\n")


def test_box_for_aspect_follows_from_area_and_packing():
    # W = sqrt(N A / (phi a)); the dimer's area from two overlapping unit disks (lens subtracted)
    e = 0.5
    lens = 2 * math.acos(e) * 0.25 - 0.5 * e * math.sqrt(1 - e * e)     # overlap of two r = 1/2 disks
    area = 2 * math.pi / 4 - lens
    sc = PaperScene(n_grains=300, elongation=e)
    assert box_width_for_aspect(sc, 1.3) == pytest.approx(math.sqrt(300 * area / (PACKING_GUESS * 1.3)), rel=1e-9)
    r = Reading("a", {}, (e,), (1,), box_aspect=1.3)
    s = r.scene(PaperScene(), e)
    assert s.box_width == pytest.approx(box_width_for_aspect(sc, 1.3), abs=1e-3)
    assert s.floor_length == pytest.approx(max(100.0, s.box_width * 5), abs=1e-3)


# ------------------------------------------------------------------------------------------- the threshold test
def test_hinge_recovers_a_planted_threshold_and_rejects_a_line():
    rng = np.random.default_rng(3)
    e = np.repeat(np.linspace(0, 1, 11), 10)
    exact = 18 + 12 * np.maximum(0, e - 0.5)
    f = fit_threshold(e, exact, n_boot=100)
    assert f["hinge"]["c"] == pytest.approx(0.5, abs=1e-9) and f["hinge"]["d"] == pytest.approx(12, rel=1e-9)
    noisy = fit_threshold(e, exact + rng.normal(0, 0.5, e.size), n_boot=300)
    assert noisy["supported"] and noisy["hinge"]["c_ci"][0] <= 0.5 <= noisy["hinge"]["c_ci"][1]
    line = fit_threshold(e, 18 + 4 * e + rng.normal(0, 0.5, e.size), n_boot=300)
    assert line["supported"] is False and "straight line" in line["verdict"]
    late = fit_threshold(e, 18 + 30 * np.maximum(0, e - 0.85) + rng.normal(0, 0.3, e.size), n_boot=300)
    assert late["supported"] is False and late["delta_aic"] > 2 and "not near 0.5" in late["verdict"]
    assert fit_threshold([0, 1], [1, 2])["supported"] is None


def test_hinge_bootstrap_is_reproducible():
    rng = np.random.default_rng(0)
    e = np.repeat([0.0, 0.3, 0.6, 1.0], 5)
    y = 10 + rng.normal(0, 1, e.size)
    assert fit_threshold(e, y, n_boot=200, seed=4) == fit_threshold(e, y, n_boot=200, seed=4)


# ----------------------------------------------------------------------------------------------- the measures
def _heap(angle_left, angle_right, top=15.0, bins=120, width=80.0):
    x = (np.arange(bins) + 0.5) * width / bins
    peak = 40.0
    h = np.where(x < peak, top - (peak - x) * math.tan(math.radians(angle_left)),
                 top - (x - peak) * math.tan(math.radians(angle_right)))
    return x, np.clip(h, 0.0, None)


def test_run_angles_measures_both_flanks_of_a_free_heap():
    x, h = _heap(30.0, 20.0)
    a = run_angles({"both_walls": True, "pile_profile": {"x": x.tolist(), "h": h.tolist()}})
    assert a["window"]["sides"]["left"] == pytest.approx(30.0, abs=1e-6)
    assert a["window"]["sides"]["right"] == pytest.approx(20.0, abs=1e-6)
    assert a["window"]["mean"] == pytest.approx(25.0, abs=1e-6)
    # the whole flank includes the crest bins around the summit, which bend the line
    assert a["whole"]["sides"]["right"] == pytest.approx(20.0, abs=1.5)
    # eq. 2 for a heap: summit height over the distance to the foot (bins of 2/3: within a degree)
    assert a["geometric"]["sides"]["left"] == pytest.approx(30.0, abs=1.0)
    assert a["geometric"]["sides"]["right"] == pytest.approx(20.0, abs=1.0)


def test_run_angles_with_one_wall_measures_the_right_flank():
    x = np.arange(0.5, 60.0)
    h = np.clip(20.0 - x * math.tan(math.radians(25.0)), 0.0, None)
    a = run_angles({"both_walls": False, "pile_profile": {"x": x.tolist(), "h": h.tolist()}})
    assert set(a["window"]["sides"]) == {"right"}
    assert a["window"]["mean"] == pytest.approx(25.0, abs=1e-6)
    assert a["geometric"]["mean"] == pytest.approx(25.0, abs=1.5)


def test_heap_geometric_angle_is_unbiased_on_average_over_foot_positions():
    # a straight 35-degree flank whose foot falls anywhere inside a bin: the mean estimate is within 0.2 deg
    t = math.tan(math.radians(35.0))
    got = []
    for shift in np.linspace(0.0, 1.0, 21, endpoint=False):
        xc = np.arange(0.5, 60.0)
        top = 20.0
        h = np.clip(top - np.abs(xc - 30.5) * t + shift * t, 0.0, None)
        p = SurfaceProfile.from_heights(h, x_min=0.0, x_max=60.0)
        got.append(heap_geometric_angles(p)["right"])
    assert np.mean(got) == pytest.approx(35.0, abs=0.2)


# ------------------------------------------------------------------------------------------------ the scene
def test_disordered_floor_touches_and_stays_in_its_bounds():
    sc = PaperScene(floor_disorder=0.4)
    f = sc.floor(seed=3)
    assert isinstance(f, SphereWall)
    x, y = f.element_positions(0.0)
    d = 2 * np.asarray(f.radii)
    d0 = sc.wall_diameter * sc.sigma
    assert d.min() >= 0.6 * d0 - 1e-15 and d.max() <= 1.4 * d0 + 1e-15 and d.std() > 0.1 * d0
    assert np.allclose(np.diff(x), 0.5 * (d[:-1] + d[1:]), rtol=1e-12)            # neighbours touch
    assert np.all(y == 0.0) and x[0] == 0.0 and x[-1] <= sc.floor_length * sc.sigma
    assert np.array_equal(sc.floor(seed=3).radii, f.radii) and not np.array_equal(sc.floor(seed=4).radii, f.radii)
    assert isinstance(PaperScene().floor(), RoughWall)                               # the paper's floor
    with pytest.raises(GranularError, match="floor_disorder must be at most 0.9"):
        PaperScene(floor_disorder=1.2)


def test_static_friction_control_law_matches_the_papers_normal_force():
    sc = PaperScene(contact_law="linear-spring-dashpot", friction=0.5)
    law, paper = sc.law(), PaperScene().law()
    m = sc.mass
    # equal grains: the paper's f_n = Y m delta + gamma m v_n; the control's k delta + gamma_n (m/2) v_n
    assert law.stiffness == pytest.approx(paper.young * m) and law.damping * m / 2 == pytest.approx(paper.dissipation * m)
    assert law.friction == 0.5 and law.history_size == 1
    with pytest.raises(GranularError, match="contact_law must be one of"):
        PaperScene(contact_law="hertz")


# ------------------------------------------------------------------------------------------------- running
def test_study_runs_resumes_and_summarises(tmp_path):
    study = loads_study(TINY)
    out = tmp_path / "st"
    s = run_study(study, out, workers=1, progress=False)
    assert (s["runs"], s["failed"], s["to_do"]) == (5, 0, 5)
    assert (out / "study.toml").exists() and set(s["figures"]) >= {"angles.png", "tornado.png"}
    paper = next(r for r in s["readings"] if r["name"] == "paper")
    # the table's means are the mean over runs of the mean of each run's two flanks
    runs = [json.loads((out / "readings" / "paper" / "runs" / f"e0.500_seed{k}.json").read_text()) for k in (1, 2)]
    assert all(r["both_walls"] for r in runs)
    flanks = [[r["angle"]["left"]["angle"], r["angle"]["right"]["angle"]] for r in runs]
    row = next(t for t in paper["table"] if t["elongation"] == 0.5)
    assert row["window"]["mean"] == pytest.approx(np.mean([np.mean(f) for f in flanks]), abs=1e-9)
    assert row["window"]["sem"] == pytest.approx(np.std([np.mean(f) for f in flanks], ddof=1) / math.sqrt(2))
    # tornado: the damped reading against the baseline at e = 0.5
    damped = next(r for r in s["readings"] if r["name"] == "damped")
    t = [r for r in s["tornado"]["rows"] if r["reading"] == "damped"]
    assert len(t) == 1 and t[0]["delta"] == pytest.approx(damped["table"][0]["window"]["mean"] - row["window"]["mean"])
    again = run_study(study, out, workers=1, progress=False)
    assert (again["to_do"], again["already_done"], again["runs"]) == (0, 5, 5)
    # a run file of another scene in the same directory is refused, not mixed in
    other = loads_study(TINY.replace("n_grains = 4", "n_grains = 5"))
    with pytest.raises(GranularError, match="another sweep"):
        run_study(other, out, workers=1, progress=False)
    assert summarize_study(study, out, draw=False)["runs"] == 5


def test_cli_study_dry_run_and_errors(tmp_path, capsys):
    f = tmp_path / "s.toml"
    f.write_text(TINY)
    assert main(["study", str(f), "--dry-run"]) == 0
    cap = capsys.readouterr()
    assert "[[reading]]" in cap.out and "2 readings, 5 runs" in cap.err
    assert main(["study", str(f), "--dry-run", "--seeds", "1"]) == 0
    assert "2 readings, 3 runs" in capsys.readouterr().err
    f.write_text(TINY.replace('name = "damped"', 'name = "d d"'))
    assert main(["study", str(f), "--dry-run"]) == 2
    assert "reading[1].name" in capsys.readouterr().err
