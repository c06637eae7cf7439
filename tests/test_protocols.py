"""Protocols (pour, wall removal, tilt), the paper preset, the experiment runner and the CLI."""

import json
import math

import numpy as np
import pytest

from granular import Dimer, Disk, FlatWall, GallasSokolowski, GranularError, LinearSpringDashpot, RoughWall, Simulation
from granular.experiments.cli import main, parse_range
from granular.experiments.presets import PROVENANCE, PaperScene
from granular.protocols import (Pour, RemoveWall, RestCriterion, Sequence, Tilt, kinetic_energy_per_grain,
                                random_placement, relative_kinetic_energy_per_grain)


def test_random_placement_never_overlaps_and_is_reproducible():
    grains = [Dimer(0.8), Disk(1.0), Dimer(0.3)] * 30
    pos, ang = random_placement(grains, (0.0, 30.0, 0.0, 30.0), rng=3)
    pos2, ang2 = random_placement(grains, (0.0, 30.0, 0.0, 30.0), rng=3)
    assert np.array_equal(pos, pos2) and np.array_equal(ang, ang2)
    # bounding circles are disjoint
    rb = np.array([g.bounding_radius for g in grains])
    d = np.hypot(*(pos[:, None, :] - pos[None, :, :]).transpose(2, 0, 1))
    np.fill_diagonal(d, np.inf)
    assert np.all(d > rb[:, None] + rb[None, :])
    with pytest.raises(GranularError, match="fewer than the 90 grains"):
        random_placement(grains, (0.0, 5.0, 0.0, 5.0), rng=3)


def small_scene_sim():
    law = LinearSpringDashpot(stiffness=1e4, damping=30.0, friction=0.5)
    walls = [RoughWall((0, 0), (30, 0), diameter=0.5, spacing=0.5, name="floor"),
             RoughWall((0, 0.5), (0, 20), diameter=0.5, spacing=0.5, name="left"),
             RoughWall((6, 0.5), (6, 20), diameter=0.5, spacing=0.5, name="right")]
    return Simulation(law=law, walls=walls, gravity=(0.0, -9.81))


def test_pour_settles_and_reports():
    sim = small_scene_sim()
    rep = Pour(Dimer(0.5), n=20, region=(0.4, 5.6, 0.5, 19.0), rng=2,
               rest=RestCriterion(threshold=1e-4)).execute(sim)
    assert rep.completed and rep.message == ""
    assert kinetic_energy_per_grain(sim) < 1e-4
    assert sim.state.n_bodies == 20
    assert np.all(sim.state.q[0] > 0) and np.all(sim.state.q[0] < 6) and np.all(sim.state.q[1] < 10)


def test_pour_that_cannot_settle_says_so():
    sim = small_scene_sim()
    rep = Pour(Disk(1.0), n=10, region=(0.4, 5.6, 5.0, 19.0), rng=2,
               rest=RestCriterion(threshold=1e-4, max_time=0.05)).execute(sim)
    assert not rep.completed
    assert "did not settle" in rep.message and "raise max_time" in rep.message


def test_pour_requires_a_seed():
    with pytest.raises(GranularError, match="rng is required"):
        Pour(Disk(1.0), n=3, region=(0, 1, 0, 1))
    with pytest.raises(GranularError, match="n must be a positive int"):
        Pour(Disk(1.0), region=(0, 1, 0, 1), rng=1)


def test_remove_wall_then_escaping_grains_are_counted():
    sim = small_scene_sim()
    seq = Sequence([Pour(Disk(1.0), n=25, region=(0.4, 5.6, 0.5, 19.0), rng=1,
                         rest=RestCriterion(threshold=1e-3)),
                    RemoveWall("right", rest=RestCriterion(threshold=1e-3, max_time=4.0))])
    rep = seq.execute(sim)
    removal = rep.data["steps"][1]
    assert not sim.wall("right").active
    # grains that left the 30-long floor (if any) were frozen below it and counted
    fell = int(np.sum(sim.state.fixed))
    assert removal["escaped"] == fell
    assert np.all(sim.state.q[1][sim.state.fixed] < 0)


def test_tilt_detects_an_avalanche_and_reports_the_angle():
    """Frictionless-ish disks on a rough floor slide at small tilt angles: the avalanche comes early."""
    law = GallasSokolowski(young=1e4, dissipation=30.0, shear_dissipation=30.0, friction=0.1)
    walls = [RoughWall((0, 0), (20, 0), diameter=0.5, spacing=0.5, name="floor"),
             RoughWall((0, 0.5), (0, 10), diameter=0.5, spacing=0.5, name="left")]
    sim = Simulation(law=law, walls=walls, gravity=(0.0, -9.81))
    Pour(Disk(1.0), n=12, region=(0.4, 12.0, 0.5, 4.0), rng=4, rest=RestCriterion(threshold=1e-4)).execute(sim)
    rep = Tilt(("floor", "left"), rate=0.5, max_angle=45.0, mode="walls", warmup=5.0).execute(sim)
    assert rep.completed, rep.message
    assert 0.0 < rep.data["tilt_angle"] < 45.0
    # the floor turned clockwise about its right end: its left end is now higher
    pts = sim.wall("floor").element_positions(sim.t)
    assert pts[1, 0] == pytest.approx(20.0 * math.sin(math.radians(rep.data["tilt_angle"])), rel=0.05)


def test_tilting_gravity_is_the_adiabatic_limit_of_tilting_the_box():
    """A disk at rest on a frictionless flat floor starts to slide at once when gravity turns."""
    law = LinearSpringDashpot(stiffness=1e4, damping=30.0, friction=0.0)
    sim = Simulation(law=law, walls=[FlatWall((-50, 0), (50, 0), name="floor")], gravity=(0.0, -9.81))
    sim.add_grains(Disk(1.0, mass=1.0), positions=[[0.0, 0.5 - 9.81 / 1e4]])
    rep = Tilt(rate=0.05, max_angle=10.0, avalanche_threshold=1e-3).execute(sim)
    assert rep.completed and rep.data["tilt_angle"] < 2.0
    g = np.array(rep.data["gravity_after"])
    assert np.hypot(*g) == pytest.approx(9.81)
    assert math.degrees(math.atan2(g[0], -g[1])) == pytest.approx(rep.data["tilt_angle"], abs=0.05)
    assert sim.state.v[0, 0] > 0          # downhill is +x: the raised end is on the left


def test_relative_kinetic_energy_removes_rigid_rotation():
    sim = Simulation(law=LinearSpringDashpot(), gravity=(0.0, -9.81))
    sim.add_grains(Disk(1.0), positions=[[3.0, 4.0], [5.0, 1.0]])
    w, pivot = 0.3, np.array([1.0, 1.0])
    x, y = sim.state.q[0] - pivot[0], sim.state.q[1] - pivot[1]
    sim.state.v[0], sim.state.v[1], sim.state.v[2] = -w * y, w * x, w   # rigid rotation about the pivot
    assert kinetic_energy_per_grain(sim) > 0.01
    assert relative_kinetic_energy_per_grain(sim, pivot, w) == pytest.approx(0.0, abs=1e-15)


def test_paper_preset_is_traced():
    scene = PaperScene()
    for name in scene.to_dict():
        if name not in ("diameter2",):
            assert name in PROVENANCE, f"{name} has no provenance"
    assert scene.law().young == 1e7 and scene.law().friction == 0.2
    with pytest.raises(GranularError, match="class B needs diameter2"):
        PaperScene(grain_class="B").grains(1)
    with pytest.raises(GranularError, match="grain_class"):
        PaperScene(grain_class="E")
    with pytest.raises(GranularError, match="floor_length"):
        PaperScene(floor_length=10.0)


@pytest.mark.parametrize("cls, extra", [("A", []), ("B", ["--diameter2", "0.7"]), ("C", []), ("D", [])])
def test_cli_grain_classes_build_their_populations(cls, extra):
    """--class selects the paper's class A-D; the populations differ as the classes say."""
    from granular.experiments.cli import _scene, build_parser

    args = build_parser().parse_args(["repose", "--class", cls, "--grains", "40", *extra])
    scene = _scene(args)
    assert scene.grain_class == cls
    grains = scene.grains(np.random.default_rng(3))
    d = np.array([sorted(g.diameters) for g in grains]) / scene.sigma
    e = np.array([g.elongation for g in grains]) / scene.sigma
    if cls == "A":
        assert np.allclose(d, 1.0) and np.allclose(e, 0.6)
    elif cls == "B":
        assert np.allclose(d, [0.7, 1.0]) and np.allclose(e, 0.6)
    elif cls == "C":
        assert d.std() > 0.05 and np.allclose(e, 0.6)
    else:
        assert d.std() > 0.05 and e.std() > 0.05


def test_parse_range():
    assert parse_range("0:1:0.5") == [0.0, 0.5, 1.0]
    assert parse_range("0.2, 0.6") == [0.2, 0.6]
    with pytest.raises(GranularError, match="START:STOP:STEP"):
        parse_range("1:0:0.1")


def test_cli_repose_quick_writes_json_and_figures(tmp_path, capsys):
    out = tmp_path / "run"
    assert main(["repose", "--quick", "--seed", "1", "--out", str(out), "--no-progress"]) == 0
    res = json.loads((out / "result.json").read_text())
    assert res["experiment"] == "repose" and res["seed"] == 1 and res["granular_version"]
    assert res["parameters"]["n_grains"] == 60
    a = res["angle"]["lsq"]
    assert 3.0 < a["angle"] < 45.0 and a["stderr"] > 0
    assert 0.6 < res["box"]["packing_fraction"] < 0.95
    assert res["pour"]["completed"] and res["removal"]["completed"]
    for f in ("box.png", "pile.png", "relaxation.png"):
        assert (out / f).stat().st_size > 1000
    assert "angle of repose" in capsys.readouterr().out


def test_cli_sweep_two_points_quick(tmp_path):
    out = tmp_path / "sweep"
    args = ["sweep", "--quick", "--elongation", "0,0.6", "--seeds", "1", "--workers", "2", "--out", str(out),
            "--no-progress"]
    assert main(args) == 0
    runs = sorted((out / "runs").glob("*.json"))
    assert len(runs) == 2
    summary = json.loads((out / "summary.json").read_text())
    assert summary["runs"] == 2 and [r["elongation"] for r in summary["table"]] == [0.0, 0.6]
    for f in ("fig5_angle_vs_elongation.png", "fig4_profiles.png", "fig2_packings.png"):
        assert (out / f).stat().st_size > 1000
    # resuming does nothing new
    mtimes = [p.stat().st_mtime for p in runs]
    assert main(args) == 0
    assert [p.stat().st_mtime for p in sorted((out / "runs").glob("*.json"))] == mtimes


def test_cli_sweep_with_tilt_draws_both_curves(tmp_path):
    out = tmp_path / "tilt"
    args = ["sweep", "--quick", "--grains", "30", "--box-width", "8", "--floor-length", "30", "--elongation",
            "0,0.6", "--seeds", "1", "--workers", "2", "--tilt", "--rate", "0.5", "--out", str(out), "--no-progress"]
    assert main(args) == 0
    summary = json.loads((out / "summary.json").read_text())
    assert summary["runs"] == 2 and summary["failed"] == 0
    for row in summary["table"]:
        assert row["tilt_mean"] is not None and 0.0 < row["tilt_mean"] < 45.0
    run = json.loads(next((out / "runs").glob("e0.600_*.json")).read_text())
    assert run["experiment"] == "tilt" and run["tilt"]["completed"]
    assert run["surface_angle_at_avalanche"] == pytest.approx(run["angle"]["lsq"]["angle"] + run["tilt_angle"])
    assert (out / "fig5_angle_vs_elongation.png").stat().st_size > 1000


def test_cli_bad_input_is_an_error_message(capsys):
    assert main(["repose", "--quick", "--grains", "0", "--out", "/tmp/never"]) == 2
    assert "--grains must be a positive int" in capsys.readouterr().err      # named by its flag
