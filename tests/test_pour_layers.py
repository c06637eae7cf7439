"""The pour in layers (``Pour(layer=)``, the scene's ``pour_layer``): placement, impact speed, default unchanged."""

import math
import pathlib

import numpy as np
import pytest

from granular import Disk, FlatWall, GranularError, LinearSpringDashpot, Simulation
from granular.diagnostics import check_initial_overlaps
from granular.experiments.cli import main
from granular.experiments.presets import PaperScene
from granular.experiments.runs import run_repose
from granular.protocols import Pour, RestCriterion, random_placement

G = 9.81
D = 1.0                       # disk diameter
REST = RestCriterion(threshold=1e-4, max_time=20.0)


def column(width=1.4, height=60.0, tolerance=0.05):
    """A box one disk wide (width < 2 D: no two disks side by side), flat walls, a stiff damped law."""
    law = LinearSpringDashpot(stiffness=1e5, damping=20.0)
    walls = [FlatWall((0.0, 0.0), (width, 0.0), name="floor"), FlatWall((0.0, 0.0), (0.0, height), name="left"),
             FlatWall((width, 0.0), (width, height), name="right")]
    return Simulation(law=law, walls=walls, gravity=(0.0, -G), overlap_tolerance=tolerance)


REGION = (0.1, 1.3, 0.1, 0.1 + 40 * 1.05 * D)       # one column of 40 cells (cell = 2 r (1 + gap) = 1.05 D)


def peak_speed(sim, every=2):
    """Attach an observer recording the fastest grain's speed every ``every`` steps; return the list."""
    seen = []
    sim.attach(lambda s: seen.append(float(np.max(np.hypot(s.state.v[0], s.state.v[1])))), every=every)
    return seen


def test_layers_bound_the_impact_speed_by_the_layer_thickness():
    r"""In a column one disk wide the surface a grain lands on is the top of the stack below it. A disk
    of layer k starts (its bottom) at most H + c above the pile's top (the layer spans H in centre
    height, its lowest disk is put c above the top), and in free fall it gains v = sqrt(2 g h) over a
    drop h: no disk can meet the stack faster than sqrt(2 g (H + c)). After an impact the lower disk
    (equal mass, damped contact) takes at most the impactor's speed, so the fastest speed seen during the
    pour is bounded by the same number (5 % for sampling every other step and the spring's rebound).
    Dropped at once, the top disks fall past the empty cells below them, much farther."""
    H, n = 3.0 * 1.05 * D, 30
    c = 0.05 * 2 * 0.5 * D * 1.05                 # gap x the cell side
    bound = math.sqrt(2 * G * (H + c))

    sim = column()
    seen = peak_speed(sim)
    rep = Pour(Disk(D), n=n, region=REGION, rng=4, rest=REST, layer=H).execute(sim)
    assert rep.completed and sim.state.n_bodies == n
    assert rep.data["layers"] >= 8 and rep.data["layers_released_unsettled"] == 0
    assert max(seen) <= 1.05 * bound

    drop = column()
    seen_drop = peak_speed(drop)
    assert Pour(Disk(D), n=n, region=REGION, rng=4, rest=REST).execute(drop).completed
    assert max(seen_drop) > 1.5 * bound           # the test can fail: the same grains dropped at once

    # the pile is one file of n disks: each sits on the one below, at most a diameter higher and at least
    # sqrt(D^2 - (W - D)^2) = 0.917 D (touching, shifted across the 1.4 D wide column), to the overlaps of weight
    dy = np.diff(np.sort(sim.state.q[1]))
    assert np.all(dy > math.sqrt(D**2 - 0.4**2) - 0.01) and np.all(dy < D + 0.01)


def test_every_layer_is_placed_without_overlap():
    """With overlap_tolerance tiny, the check before the next step refuses any new disk that touches a grain or
    a wall; the grains already there (pressed together by their weight) are not checked again."""
    sim = column(tolerance=1e-9)
    rep = Pour(Disk(D), n=30, region=REGION, rng=7, rest=REST, layer=2.0).execute(sim)
    assert rep.completed and rep.data["layers"] >= 10
    shifts = [r["shift"] for r in rep.data["releases"]]
    assert shifts[0] == 0.0 and all(s < 0 for s in shifts[1:])          # moved down onto the pile
    # a disk put into the settled pile is refused at the next step, naming it (the check is not switched off)
    sim.add_grains(Disk(D), [[0.7, float(np.max(sim.state.q[1]))]])
    with pytest.raises(GranularError, match=f"site {sim.state.n_sites - 1} overlap"):
        sim.run(steps=1)


def test_check_of_new_bodies_only():
    """``check_initial_overlaps(first_body=k)`` ignores the contacts between bodies below k."""
    sim = Simulation(gravity=(0.0, 0.0))
    sim.add_grains(Disk(1.0), [[0.0, 0.0], [0.5, 0.0], [3.0, 0.0]])
    check_initial_overlaps(sim, first_body=2)                    # 0 and 1 overlap: not looked at
    with pytest.raises(GranularError, match="site 0"):
        check_initial_overlaps(sim, first_body=1)


def test_no_layers_is_the_pour_as_it_was_bit_for_bit():
    """layer=None places every grain at once, exactly as random_placement + add_grains + run until rest; one layer
    thicker than the region is the same pour again, and the generator is left in the same state."""
    def by_hand():
        sim, rng = column(), np.random.default_rng(5)
        grains = [Disk(D)] * 20
        pos, ang = random_placement(grains, REGION, rng, 0.05)
        sim.add_grains(grains, pos, angles=ang)
        Pour(Disk(D), n=1, region=REGION, rng=0, rest=REST).run_until_rest(sim, REST, state={})
        return sim, rng

    ref, ref_rng = by_hand()
    for layer in (None, 100.0):
        rng = np.random.default_rng(5)
        sim = column()
        Pour(Disk(D), n=20, region=REGION, rng=rng, rest=REST, layer=layer).execute(sim)
        assert np.array_equal(sim.state.q, ref.state.q) and np.array_equal(sim.state.v, ref.state.v)
        assert sim.state.step == ref.state.step
        assert rng.bit_generator.state == ref_rng.bit_generator.state
    assert PaperScene().pour_layer == 0.0 and PaperScene().pour_layer_length() is None


def test_a_layered_pour_resumes_bit_identically(tmp_path):
    """Killed between two layers (a checkpoint written during the wait) and resumed, the run gives the same pile."""
    scene = PaperScene(n_grains=24, box_width=5.0, floor_length=12.0, max_time=0.3, rest_threshold=1e-2,
                       pour_layer=4.0, elongation=0.5)
    ck = pathlib.Path(tmp_path) / "run.npz"

    def kill(stage, sim, kappa):
        if stage == "pour" and ck.exists() and 0 < sim.state.n_bodies < 24:
            raise KeyboardInterrupt

    with pytest.raises(KeyboardInterrupt):
        run_repose(scene, 3, progress=kill, checkpoint=ck, checkpoint_every=200, keep_snapshots=False)
    resumed = run_repose(scene, 3, checkpoint=ck, checkpoint_every=200, keep_snapshots=False)
    assert resumed["checkpoint"]["resumed_at_step"] > 0
    straight = run_repose(scene, 3, keep_snapshots=False)
    assert straight["pour"]["layers"] >= 2
    assert resumed["pour"]["releases"] == straight["pour"]["releases"]
    assert resumed["angle"]["lsq"]["angle"] == straight["angle"]["lsq"]["angle"]
    assert np.array_equal(resumed["_sim"].state.q, straight["_sim"].state.q)


@pytest.mark.parametrize("bad, match", [(0.0, "layer must be > 0"), (-2.0, "layer must be > 0"),
                                        (float("nan"), "layer must be > 0"), ("3", "layer must be a thickness"),
                                        (True, "layer must be a thickness")])
def test_bad_layer_is_refused(bad, match):
    with pytest.raises(GranularError, match=match):
        Pour(Disk(D), n=3, region=REGION, rng=1, layer=bad)


def test_release_needs_layers_and_a_rest_criterion():
    with pytest.raises(GranularError, match="needs layer="):
        Pour(Disk(D), n=3, region=REGION, rng=1, release=RestCriterion())
    with pytest.raises(GranularError, match="release must be a RestCriterion"):
        Pour(Disk(D), n=3, region=REGION, rng=1, layer=2.0, release=0.01)


def test_scene_key_and_flag(capsys):
    assert PaperScene(pour_layer=30).pour_layer_length() == pytest.approx(0.03)
    with pytest.raises(GranularError, match=r"pour_layer must be >= 0.*or 0 to drop every grain at once"):
        PaperScene(pour_layer=-1.0)
    assert main(["repose", "--quick", "--pour-layer", "-3", "--no-progress"]) == 2
    assert "--pour-layer" in capsys.readouterr().err


def test_scene_file_key_round_trips_and_names_itself():
    from granular.experiments.config import loads_scene, to_toml

    scene, run = loads_scene("[scene]\npour_layer = 30\n")
    assert scene.pour_layer == 30.0 and loads_scene(to_toml(scene, run)) == (scene, run)
    with pytest.raises(GranularError, match=r"scene\.pour_layer must be >= 0"):
        loads_scene("[scene]\npour_layer = -5.0\n")
