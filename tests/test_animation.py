"""The animation helper: a Recorder observes a run without changing it, animate() writes a valid GIF."""

import math

import numpy as np
import pytest
from PIL import Image

from granular import Disk, FlatWall, GranularError, LinearSpringDashpot, RoughWall, Simulation
from granular.animation import Recorder, animate, frame, select_frames


def tiny_box():
    """Four disks falling into a small box: one flat floor, two rough side walls (dimensionless units)."""
    walls = [FlatWall((0.0, 0.0), (4.0, 0.0), name="floor"),
             RoughWall((0.0, 0.25), (0.0, 4.0), diameter=0.5, spacing=0.5, name="left"),
             RoughWall((4.0, 0.25), (4.0, 4.0), diameter=0.5, spacing=0.5, name="right")]
    sim = Simulation(law=LinearSpringDashpot(stiffness=2e3, damping=10.0, friction=0.5), walls=walls,
                     gravity=(0.0, -9.81))
    sim.add_grains(Disk(diameter=1.0, mass=1.0), positions=[[1.0, 1.0], [2.5, 1.2], [1.5, 2.6], [2.9, 3.0]])
    return sim


def test_gif_has_one_frame_per_recorded_frame(tmp_path):
    sim = tiny_box()
    rec = Recorder(note=lambda s: f"step {s.state.step}").attach(sim, every=30)
    sim.run(steps=300)
    assert len(rec.frames) == 10
    assert [f["step"] for f in rec.frames] == list(range(30, 301, 30))
    path = animate(rec.frames, tmp_path / "box.gif", dpi=40, figsize=(3, 3), fps=10, hold=5)
    with Image.open(path) as im:
        assert im.format == "GIF"
        assert im.n_frames == 10          # the held last frame is merged into one longer frame
        assert im.info.get("loop") == 0
    assert path.stat().st_size < 500_000


def test_max_frames_thins_evenly_keeping_first_and_last(tmp_path):
    sim = tiny_box()
    rec = Recorder().attach(sim, every=10)
    sim.run(steps=200)
    picked = select_frames(rec.frames, 7)
    assert len(picked) == 7 and picked[0] is rec.frames[0] and picked[-1] is rec.frames[-1]
    path = animate(rec.frames, tmp_path / "thin.gif", max_frames=7, dpi=30, figsize=(2, 2))
    with Image.open(path) as im:
        assert im.n_frames == 7


def test_recording_does_not_change_the_run():
    a, b = tiny_box(), tiny_box()
    Recorder().attach(b, every=7)
    a.run(steps=250)
    b.run(steps=250)
    assert np.array_equal(a.state.q, b.state.q) and np.array_equal(a.state.v, b.state.v)


def test_interval_detach_and_max_frames():
    sim = tiny_box()
    sim.dt = 1e-3
    rec = Recorder(max_frames=5).attach(sim, interval=0.02)
    sim.run(until=0.2)
    assert len(rec.frames) == 5                     # capped
    ts = [f["t"] for f in rec.frames]
    assert np.allclose(np.diff(ts), 0.02)
    rec.detach(sim)
    assert all(obs is not rec for obs, _ in sim.observers)


def test_frame_content_and_frozen_grains_left_out():
    sim = tiny_box()
    sim.freeze([3])
    f = frame(sim, note="hi")
    assert f["x"].shape == (3,) and sorted(set(f["body"].tolist())) == [0, 1, 2]
    kinds = {w["name"]: w["kind"] for w in f["walls"]}
    assert kinds == {"floor": "segment", "left": "spheres", "right": "spheres"}
    sim.remove_wall("right")
    assert [w["active"] for w in frame(sim)["walls"]] == [True, True, False]


def test_upright_turns_gravity_down(tmp_path):
    """A frame whose gravity is turned by theta (as Tilt does) is drawn turned back by theta."""
    from granular.animation import _rotation, _turn

    th = math.radians(20.0)
    sim = tiny_box()
    sim.set_gravity((9.81 * math.sin(th), -9.81 * math.cos(th)))
    f = frame(sim)
    c, s, theta = _rotation(f, True)
    gx, gy = _turn([f["gravity"][0]], [f["gravity"][1]], c, s, np.zeros(2))
    assert math.isclose(theta, th) and abs(gx[0]) < 1e-12 and gy[0] < 0
    animate([f, frame(sim, note="again")], tmp_path / "up.gif", upright=True, dpi=30, figsize=(2, 2))


def test_errors():
    sim = tiny_box()
    with pytest.raises(GranularError, match="exactly one"):
        Recorder().attach(sim, every=5, interval=0.1)
    with pytest.raises(GranularError, match="no frames"):
        animate([], "never.gif")
    with pytest.raises(GranularError, match="max_frames"):
        Recorder(max_frames=0)
