"""GSD trajectories (granular.trajectory): round trip, a real client (OVITO), nothing lost, nothing changed.

* round trip: what is written reads back equal (float32 where the file is single precision: the
  ``particles`` arrays; the ``log`` arrays and forces are float64 and compare exactly);
* ``test_ovito_reads_the_file``: OVITO's importer (``pip install "granular[ovito]"``; skipped without it)
  sees the particle count, radii and positions;
* a run with a writer is bit-identical to one without (numpy and the default engine);
* kill-and-resume: a process killed by SIGKILL leaves a readable file; resumed from its checkpoint,
  the frames are consecutive, none duplicated, and equal to an uninterrupted run's.
"""

from __future__ import annotations

import gc
import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

pytest.importorskip("gsd", reason="the trajectory tests need gsd: pip install 'granular[io]'")

from granular import Disk, FlatWall, GranularError, LinearSpringDashpot, Simulation  # noqa: E402
from granular.grains import Dimer  # noqa: E402
from granular.trajectory import FORMAT, TrajectoryWriter, read_trajectory  # noqa: E402
from granular.walls import RoughWall  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]


def tiny(engine=None, n=6):
    """Dimers and a disk falling into a rough-floored box with a flat right wall: every kind of contact."""
    sim = Simulation(law=LinearSpringDashpot(stiffness=2e4, damping=100.0, friction=0.3), engine=engine,
                     gravity=(3.0, -9.81),
                     walls=[RoughWall((0.0, 0.0), (6.0, 0.0), diameter=0.5, name="floor"),
                            RoughWall((0.0, 0.5), (0.0, 6.0), diameter=0.5, name="left"),
                            FlatWall((6.0, 0.0), (6.0, 6.0), name="right")])
    rng = np.random.default_rng(3)
    xs = 1.0 + 1.35 * (np.arange(n) % 4)
    ys = 2.0 + 1.4 * (np.arange(n) // 4)
    sim.add_grains(Dimer(diameter=0.8, elongation=0.4), np.column_stack([xs, ys]), angles=rng.uniform(0, 3, n))
    sim.add_grains(Disk(0.7), [[5.2, 0.8]], velocities=[[2.0, 0.0]])
    return sim


def test_round_trip_arrays(tmp_path):
    sim = tiny()
    sim.run(steps=4500)                       # touching the floor, the flat wall and each other
    for precision, dtype in (("single", np.float32), ("double", np.float64)):
        path = tmp_path / f"{precision}.gsd"
        TrajectoryWriter(path, every=100, precision=precision).attach(sim).close()
        f = read_trajectory(path)[0]
        st = sim.state
        ns = st.n_sites
        floor = sim.wall("floor").element_positions(sim.t)
        assert f.step == st.step and f.t == sim.t and f.n_sites == ns
        assert f.types == ["wall_floor", "wall_left", "grain0", "grain1"]
        n_floor, n_left = sim.wall("floor").n_elements, sim.wall("left").n_elements
        assert f.position.shape == (ns + n_floor + n_left, 2)
        # positions: stored relative to the box centre, in the file's precision
        stored = (st.site_pos.T - f.origin).astype(dtype).astype(float) + f.origin
        np.testing.assert_array_equal(f.position[:ns], stored)
        np.testing.assert_array_equal(f.diameter[:ns], (2 * st.site_radius).astype(dtype))
        np.testing.assert_array_equal(f.body[:ns], st.site_body)
        assert np.all(f.body[ns:] == -1)
        np.testing.assert_allclose(f.position[ns:ns + floor.shape[1]], floor.T, rtol=0, atol=1e-6)
        np.testing.assert_allclose(f.angle[:ns], np.angle(np.exp(1j * st.q[2][st.site_body])), atol=1e-6)
        # exact float64 copies in the log
        np.testing.assert_array_equal(f.body_q, st.q)
        np.testing.assert_array_equal(f.body_v, st.v)
        # the contact network: every site-site and site-sphere contact, forces exactly
        sets = {cs.kind: cs for cs in sim.contacts()}
        site = sets["site"]
        assert len(site.contacts) > 0 and len(sets["floor"].contacts) > 0
        pairs = f.bonds[f.bond_type == 0]
        np.testing.assert_array_equal(pairs, np.column_stack([site.contacts.i, site.contacts.j]))
        np.testing.assert_array_equal(f.normal_force[f.bond_type == 0], site.forces.normal)
        np.testing.assert_array_equal(f.tangential_force[f.bond_type == 0], site.forces.tangential)
        wall = f.bonds[f.bond_type == 1]
        start = {"floor": ns, "left": ns + n_floor}
        want = np.concatenate([np.column_stack([sets[k].contacts.i, start[k] + sets[k].contacts.j])
                               for k in ("floor", "left") if k in sets])
        np.testing.assert_array_equal(wall, want)
        np.testing.assert_allclose(f.position[wall[:, 1]], np.concatenate(
            [sim.wall(k).element_positions(sim.t).T[sets[k].contacts.j] for k in ("floor", "left") if k in sets]),
            atol=1e-6)
        assert f.log["granular/format"].tobytes().decode() == FORMAT


def test_flat_wall_contacts_are_logged(tmp_path):
    sim = tiny()
    sim.run(steps=4500)
    right = [cs for cs in sim.contacts() if cs.kind == "right"][0]
    assert len(right.contacts) >= 1                # gravity leans the grains on the flat wall
    path = tmp_path / "a.gsd"
    TrajectoryWriter(path, every=100).attach(sim).close()
    lg = read_trajectory(path)[0].log
    np.testing.assert_array_equal(lg["granular/flat_contacts/site"], right.contacts.i)
    np.testing.assert_array_equal(lg["granular/flat_contacts/normal_force"], right.forces.normal)
    assert lg["granular/flat_wall_names"].tobytes().decode() == "right"


def test_frames_and_seed(tmp_path):
    sim = tiny()
    path = tmp_path / "a.gsd"
    w = TrajectoryWriter(path, every=50, contacts=False).attach(sim)
    sim.run(steps=210)
    w.close()
    with read_trajectory(path) as traj:
        assert traj.steps.tolist() == [0, 50, 100, 150, 200]
        np.testing.assert_allclose(traj.times, np.array([0, 50, 100, 150, 200]) * sim.dt, rtol=1e-12)
        assert len(traj[1].bonds) == 0
        last = traj[-1]
        with pytest.raises(GranularError, match="frame index must be an int in"):
            traj[5]
    sim2 = tiny()
    sim2.run(steps=200)
    new = last.seed(Simulation(law=sim.law, walls=[RoughWall((0.0, 0.0), (6.0, 0.0), diameter=0.5, name="floor")]))
    np.testing.assert_array_equal(new.state.q, sim2.state.q)
    np.testing.assert_array_equal(new.state.v, sim2.state.v)
    np.testing.assert_array_equal(new.state.site_radius, sim2.state.site_radius)
    np.testing.assert_allclose(new.state.site_pos, sim2.state.site_pos, atol=1e-12)
    assert new.state.step == 200
    new.run(steps=10)                               # it runs (not bit-exact: no contact memory)
    with pytest.raises(GranularError, match="sim must be empty"):
        last.seed(new)


@pytest.mark.parametrize("engine", ["numpy", None])
def test_writing_does_not_change_the_trajectory(tmp_path, engine):
    a, b = tiny(engine), tiny(engine)
    a.run(steps=900)
    w = TrajectoryWriter(tmp_path / "b.gsd", every=7).attach(b)     # every 7 steps, with contacts
    b.run(steps=400)
    b.run(steps=500)
    w.close()
    assert w.frames_written == 900 // 7 + 1
    assert np.array_equal(a.state.q, b.state.q) and np.array_equal(a.state.v, b.state.v)


def test_plain_observer_and_rewind(tmp_path):
    """``sim.attach(writer, every)`` works too; a step at or before the last frame drops the later frames."""
    sim = tiny()
    path = tmp_path / "a.gsd"
    w = TrajectoryWriter(path, every=10)
    sim.attach(w, every=10)
    sim.run(steps=35)
    assert read_trajectory(path).steps.tolist() == [10, 20, 30]
    sim.state.step = 15                             # (as a simulation reloaded from an earlier state)
    sim.run(steps=15)
    w.close()
    assert read_trajectory(path).steps.tolist() == [10, 20, 30]


def test_errors(tmp_path, monkeypatch):
    with pytest.raises(GranularError, match=r"every must be a positive int .* got 0; pass e.g. every=1000"):
        TrajectoryWriter(tmp_path / "a.gsd", every=0)
    with pytest.raises(GranularError, match="precision must be 'single'"):
        TrajectoryWriter(tmp_path / "a.gsd", every=1, precision="half")
    with pytest.raises(GranularError, match="flush_seconds must be a finite number >= 0"):
        TrajectoryWriter(tmp_path / "a.gsd", every=1, flush_seconds=-1)
    with pytest.raises(GranularError, match="no such file"):
        read_trajectory(tmp_path / "none.gsd")
    (tmp_path / "junk.gsd").write_bytes(b"not a gsd file at all" * 10)
    with pytest.raises(GranularError, match="not a readable GSD file"):
        read_trajectory(tmp_path / "junk.gsd")
    import gsd.hoomd
    with gsd.hoomd.open(str(tmp_path / "other.gsd"), "w") as f:     # a HOOMD file, not ours
        fr = gsd.hoomd.Frame()
        fr.particles.N = 1
        f.append(fr)
    with pytest.raises(GranularError, match="is not a granular trajectory"):
        TrajectoryWriter(tmp_path / "other.gsd", every=10, append=True).attach(tiny())
    monkeypatch.setitem(sys.modules, "gsd.hoomd", None)
    with pytest.raises(GranularError, match=r"needs the gsd package.*pip install 'granular\[io\]'"):
        TrajectoryWriter(tmp_path / "a.gsd", every=1)


# ---------------------------------------------------------------------------------------- kill and resume
_KILLED = """
import os, signal, sys
import numpy as np
sys.path.insert(0, {tests!r})
from test_trajectory import tiny
from granular.trajectory import TrajectoryWriter
sim = tiny()
w = TrajectoryWriter({path!r}, every=20).attach(sim)
def kill(s):
    if s.state.step == 330:
        os.kill(os.getpid(), signal.SIGKILL)      # no clean-up of any kind
sim.attach(kill, every=10)
sim.run(steps=600, checkpoint_every=100, checkpoint_path={ck!r})
"""


def test_kill_and_resume_consecutive_frames(tmp_path):
    from granular.checkpoint import latest_checkpoint, load_checkpoint

    path, ck = tmp_path / "run.gsd", tmp_path / "run.npz"
    env = dict(os.environ, PYTHONPATH=str(ROOT))
    proc = subprocess.run([sys.executable, "-c", _KILLED.format(tests=str(ROOT / "tests"), path=str(path),
                                                                 ck=str(ck))],
                          env=env, capture_output=True, text=True, timeout=300)
    assert proc.returncode == -9, proc.stderr[-2000:]
    with read_trajectory(path) as traj:            # readable after SIGKILL, every frame written so far
        assert traj.steps.tolist() == list(range(0, 321, 20))
    sim = load_checkpoint(latest_checkpoint(ck))
    assert sim.state.step == 300
    w = TrajectoryWriter(path, every=20, append=True).attach(sim)    # drops 300, 320; writes 300 again
    sim.run(steps=300)
    w.close()
    ref = tiny()
    rw = TrajectoryWriter(tmp_path / "ref.gsd", every=20).attach(ref)
    ref.run(steps=600)
    rw.close()
    with read_trajectory(path) as traj, read_trajectory(tmp_path / "ref.gsd") as want:
        assert traj.steps.tolist() == list(range(0, 601, 20))        # consecutive, none twice
        assert len(traj) == len(want)
        for k in (0, 15, 16, 30):
            np.testing.assert_array_equal(traj[k].body_q, want[k].body_q)
            np.testing.assert_array_equal(traj[k].position, want[k].position)
            np.testing.assert_array_equal(traj[k].normal_force, want[k].normal_force)


def test_experiment_kill_and_resume(tmp_path):
    """``run_repose(trajectory=...)`` killed and resumed from its checkpoint: one frame per step multiple."""
    from granular.experiments import run_repose
    from granular.experiments.presets import PaperScene

    scene = PaperScene(n_grains=4, box_width=4.0, floor_length=10.0, max_time=0.02, rest_threshold=1e-2)
    ck, path = tmp_path / "run.npz", tmp_path / "trajectory.gsd"

    def kill(stage, sim, kappa):
        if stage == "remove-wall" and ck.exists():
            raise KeyboardInterrupt

    kw = dict(checkpoint=ck, checkpoint_every=1000, trajectory=path, trajectory_every=200)
    with pytest.raises(KeyboardInterrupt) as killed:
        run_repose(scene, 1, progress=kill, **kw)
    before = read_trajectory(path).steps
    res = run_repose(scene, 1, **kw)           # (the killed run's traceback, and its writer, still alive)
    steps = read_trajectory(path).steps
    del killed                                 # the killed run's writer closed its file when it was killed,
    gc.collect()                               # not when it is collected: nothing reaches the file now
    np.testing.assert_array_equal(read_trajectory(path).steps, steps)
    assert res["checkpoint"]["resumed_at_step"] > 0
    assert np.all(np.diff(steps[:-1]) == 200) and steps[-2] == res["steps"] // 200 * 200
    assert steps[-1] == res["steps"]                                 # the last frame: the final pile
    # every frame before the checkpoint reached the disk before the checkpoint did (the writer is flushed
    # then); the checkpoint's own frame, written after it, is written again by the resumed run
    assert steps[0] == 200 and before[-1] >= res["checkpoint"]["resumed_at_step"] - 200
    assert res["trajectory"]["path"] == str(path) and res["trajectory"]["every"] == 200


# ---------------------------------------------------------------------------------------- a real client
def test_ovito_reads_the_file(tmp_path):
    ovito_io = pytest.importorskip("ovito.io", reason="OVITO is not installed: pip install 'granular[ovito]'")
    sim = tiny()
    sim.run(steps=300)
    path = tmp_path / "a.gsd"
    TrajectoryWriter(path, every=100).attach(sim).close()
    f = read_trajectory(path)[0]
    data = ovito_io.import_file(str(path)).compute(0)
    n = f.position.shape[0]
    assert data.particles.count == n
    np.testing.assert_allclose(np.asarray(data.particles["Radius"]), 0.5 * f.diameter, rtol=1e-6)
    np.testing.assert_allclose(np.asarray(data.particles.positions)[:, :2], f.position - f.origin, atol=1e-6)
    assert data.cell.is2D


# ---------------------------------------------------------------------------------------- the command line
_TINY = ["--grains", "4", "--box-width", "4", "--floor-length", "10", "--max-time", "0.02", "--rest-threshold",
         "1e-2", "--no-progress"]


def test_cli_repose_and_tilt_write_trajectory_beside_result(tmp_path, capsys):
    from granular.experiments.cli import main

    for kind in ("repose", "tilt"):
        out = tmp_path / kind
        extra = ["--rate", "5", "--avalanche-threshold", "0.1"] if kind == "tilt" else []
        status = main([kind, *_TINY, *extra, "--trajectory", "200", "--out", str(out)])
        res = json.loads((out / "result.json").read_text())
        assert status == (0 if res["at_rest"] else 3)             # 3: the tiny pile is not at rest in 0.02 s
        assert res["trajectory"]["path"] == str(out / "trajectory.gsd") and "forces.png" in res["figures"]
        with read_trajectory(out / "trajectory.gsd") as traj:
            steps = traj.steps
            assert np.all(np.diff(steps[:-1]) == 200) and steps[-1] == res["trajectory"]["last_step"]
            assert steps[-1] == res["steps"] if kind == "repose" else steps[-1] > res["steps"]   # (tilt: after)
            assert traj[-1].n_sites == 8                      # 4 dimers
    assert main(["repose", *_TINY, "--trajectory", "0", "--out", str(tmp_path / "bad")]) == 2
    assert "--trajectory must be a positive number of steps" in capsys.readouterr().err


def test_sweep_writes_one_trajectory_per_run(tmp_path):
    from granular.experiments.presets import PaperScene
    from granular.experiments.sweep import run_sweep

    scene = PaperScene(n_grains=4, box_width=4.0, floor_length=10.0, max_time=0.01, rest_threshold=1e-2,
                       dissipation=1e3, shear_dissipation=1e3)   # the damping this 4-grain toy was tuned with
    summary = run_sweep(scene, [0.0, 0.5], [1], tmp_path, workers=1, progress=False, trajectory_every=300)
    assert summary["failed"] == 0
    for name in ("e0.000_seed1", "e0.500_seed1"):
        res = json.loads((tmp_path / "runs" / f"{name}.json").read_text())
        with read_trajectory(tmp_path / "runs" / f"{name}.gsd") as traj:
            assert traj.steps[-1] == res["steps"] and traj.steps[0] == 300
            assert np.all(np.diff(traj.steps[:-1]) == 300)
        assert res["trajectory"]["path"] == f"{name}.gsd"          # relative to the run's file (records move)
    with pytest.raises(GranularError, match="trajectory_every must be a positive int"):
        run_sweep(scene, [0.0], [1], tmp_path, workers=1, progress=False, trajectory_every=0)


def test_benchmark_runs_small(tmp_path, monkeypatch):
    """benchmarks/bench_trajectory.py stays runnable (tiny blocks; the real numbers are in results/)."""
    monkeypatch.syspath_prepend(str(ROOT / "benchmarks"))
    import bench_trajectory

    out = bench_trajectory.main(["--warmup", "300", "--block", "100", "--rounds", "2", "--every", "50",
                                 "--out", str(tmp_path / "t.json")])
    assert len(out["variants"]) == 5 and json.loads((tmp_path / "t.json").read_text())["every"] == 50
    for v in out["variants"].values():
        assert v["frames"] == 4 and v["bytes_per_frame"] > 10_000 and v["writer_ms_per_frame"] > 0


def test_file_mode_follows_the_umask(tmp_path):
    """gsd creates files 0640; the writer gives them 0666 & ~umask like every other file the tool writes."""
    old = os.umask(0o022)
    try:
        path = tmp_path / "m.gsd"
        w = TrajectoryWriter(path, every=10).attach(tiny())
        w.close()
        assert path.stat().st_mode & 0o777 == 0o644
    finally:
        os.umask(old)
