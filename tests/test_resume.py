"""Nothing lost: killed sweeps and runs resume, failures are recorded, results do not depend on where they ran.

The scenes here are tiny (4 dimers, a few thousand steps, about a second per run) so that real
subprocesses can be killed mid-sweep and a real Dask cluster can run on loopback within seconds.
"""

import concurrent.futures as cf
import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from granular import GranularError, SimulationDiverged
from granular.checkpoint import (continue_run, latest_checkpoint, load_checkpoint, previous_path, read_checkpoint,
                                 remove_checkpoint, run_resumable, save_checkpoint)
from granular.experiments.cli import main
from granular.errors import GranularWarning
from granular.experiments import run_repose, run_tilt
from granular.io import to_jsonable
from granular.experiments.presets import PaperScene
from granular.experiments.sweep import run_sweep, sweep_jobs

#: CLI flags of the tiny scene; TINY_SCENE is the same scene built in Python
#: (the damping of 1e3 1/s these 6-grain piles were tuned with: with the preset's overdamped 1e4 they are
#: too flat to fit an angle)
TINY = ["--quick", "--grains", "6", "--box-width", "4", "--floor-length", "10", "--rest-threshold", "1e-2",
        "--damping", "1e3", "--shear-damping", "1e3"]


def tiny_scene(max_time=0.02, **kw):
    return PaperScene().quick().with_(n_grains=6, box_width=4.0, floor_length=10.0, rest_threshold=1e-2,
                                      dissipation=1e3, shear_dissipation=1e3, max_time=max_time, **kw)


def valid(r) -> bool:
    """A complete run record: a measured angle, or a recorded error (a pile of 6 grains may be too flat to fit)."""
    return (r["status"] == "ok" and isinstance(r["angle"]["lsq"]["angle"], float)) or \
        (r["status"] == "failed" and r["error"] and r["traceback"])


#: what legitimately differs between two computations of the same run
# neighbour_builds (engine report): a resumed run rebuilds its lists once more after loading; body_sorts: the
# sorts this process's compiled engine made (a resumed run takes the saved order instead of sorting)
VOLATILE = {"run_time", "wall_time", "environment", "checkpoint", "command", "neighbour_builds", "compile_seconds",
            "body_sorts"}


def comparable(obj):
    if isinstance(obj, dict):
        return {k: comparable(v) for k, v in obj.items() if k not in VOLATILE}
    if isinstance(obj, list):
        return [comparable(v) for v in obj]
    return obj


def runs_of(out) -> dict:
    """name -> parsed JSON of every result file of a sweep directory."""
    return {p.name: json.loads(p.read_text()) for p in sorted((Path(out) / "runs").glob("e*_seed*.json"))}


def granular_cmd(*args):
    return [sys.executable, "-m", "granular", *args]


# ------------------------------------------------------------------------------------ killed sweep
def test_sigkilled_sweep_resumes_without_redoing_or_losing_runs(tmp_path):
    """SIGKILL a real sweep (the process group: workers too) mid-way; the same command finishes it."""
    out = tmp_path / "sweep"
    cmd = granular_cmd("sweep", *TINY, "--max-time", "0.06", "--elongation", "0,0.6", "--seeds", "2",
                       "--workers", "2", "--checkpoint-every", "500", "--no-progress", "--out", str(out))
    names = {f"e{e}_seed{s}.json" for e in ("0.000", "0.600") for s in (1, 2)}
    proc = subprocess.Popen(cmd, cwd=tmp_path, start_new_session=True, stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE)
    # (no deadline: the sweep's work is bounded by --max-time, so the loop ends when the sweep does)

    def finished_and_in_flight():
        done = {p.stem for p in (out / "runs").glob("e*_seed*.json")}
        return done and {p.stem for p in (out / "checkpoints").glob("e*_seed?.npz")} - done

    try:   # kill once a run has finished and another has checkpointed itself
        while not finished_and_in_flight():
            assert proc.poll() is None, f"the sweep ended before it could be killed: {proc.communicate()}"
            time.sleep(0.02)
    finally:
        os.killpg(proc.pid, signal.SIGKILL)
        proc.communicate(timeout=30)
    # after the kill: complete results only, anything else is a hidden temporary file
    files = sorted(p.name for p in (out / "runs").iterdir())
    done = {n: json.loads((out / "runs" / n).read_text()) for n in files if not n.startswith(".")}
    assert set(done) <= names and 1 <= len(done) < len(names), files
    assert all(valid(r) for r in done.values())
    before = {n: ((out / "runs" / n).stat().st_mtime_ns, (out / "runs" / n).read_bytes()) for n in done}
    # the runs in flight left checkpoints (written atomically, so readable after SIGKILL)
    ckpts = {p.stem: read_checkpoint(p)[0]["step"] for p in (out / "checkpoints").glob("e*.npz")
             if ".prev" not in p.name and p.stem + ".json" not in done}   # (a finished run's may be left)
    assert ckpts

    rerun = subprocess.run(cmd, cwd=tmp_path, capture_output=True, text=True, timeout=300)
    assert rerun.returncode == 0, rerun.stderr
    assert f"{len(done)} already done" in rerun.stdout
    final = runs_of(out)
    assert set(final) == names                                   # every run exactly once (one file per run)
    assert all(valid(r) for r in final.values())
    for n, (mtime, data) in before.items():                       # finished runs were not redone
        assert (out / "runs" / n).stat().st_mtime_ns == mtime and (out / "runs" / n).read_bytes() == data
    for stem, step in ckpts.items():                              # killed runs resumed from their checkpoints
        assert final[stem + ".json"]["checkpoint"]["resumed_at_step"] >= step
    assert not list((out / "checkpoints").iterdir())              # removed once the results were written
    assert sorted(p.name for p in (out / "runs").iterdir()) == sorted(names)   # and no temporary files
    summary = json.loads((out / "summary.json").read_text())
    assert summary["runs"] + summary["failed"] == 4
    # a run resumed from a checkpoint is the run that was never interrupted
    stem = sorted(ckpts)[0]
    ours = comparable(final[stem + ".json"])
    e, seed = float(stem[1:6]), int(stem.split("seed")[1])
    try:
        ref = run_repose(tiny_scene(max_time=0.06, elongation=e), seed, keep_snapshots="snapshots" in ours)
    except GranularError as err:
        assert ours["status"] == "failed" and ours["error"] == f"GranularError: {err}"
    else:
        ref.pop("_sim")
        assert ours.pop("status") == "ok"
        assert comparable(to_jsonable(ref)) == ours


# ------------------------------------------------------------------------------------ failures
def test_failed_run_is_recorded_others_go_on_and_retry_reruns_only_it(tmp_path, monkeypatch):
    """One run fails (the engine raises SimulationDiverged for e = 0); it is recorded, the other is
    done; a plain rerun keeps the record; --retry-failed reruns only the failed run."""
    import granular.experiments.runs as experiments

    real = experiments.run_repose

    def flaky(scene, seed, **kw):
        if scene.elongation == 0.0:
            raise SimulationDiverged("Simulation diverged by step 12 (injected)")
        return real(scene, seed, **kw)

    out = tmp_path / "sweep"
    args = ["sweep", *TINY, "--max-time", "0.02", "--elongation", "0,0.6", "--seeds", "1", "--workers", "1",
            "--no-progress", "--out", str(out)]
    monkeypatch.setattr(experiments, "run_repose", flaky)
    assert main(args) == 0                          # one run failed, one succeeded
    runs = runs_of(out)
    bad, good = runs["e0.000_seed1.json"], runs["e0.600_seed1.json"]
    assert bad["status"] == "failed" and bad["error"] == "SimulationDiverged: Simulation diverged by step 12 (injected)"
    assert "Traceback" in bad["traceback"] and bad["seed"] == 1 and bad["parameters"]["elongation"] == 0.0
    # the record names the source files relative to sys.path, not by this machine's absolute paths
    assert 'File "granular/experiments/sweep.py"' in bad["traceback"] and 'File "/' not in bad["traceback"]
    assert bad["granular_version"] and "hostname" in bad["environment"] and "git_commit" in bad
    assert good["status"] == "ok"
    summary = json.loads((out / "summary.json").read_text())
    assert summary["runs"] == 1 and summary["failed"] == 1 and summary["failures"][0]["elongation"] == 0.0
    assert summary["failed_now"] == ["runs/e0.000_seed1.json"]          # (relative to the sweep directory)
    good_stamp = ((out / "runs" / "e0.600_seed1.json").stat().st_mtime_ns,
                  (out / "runs" / "e0.600_seed1.json").read_bytes())
    bad_bytes = (out / "runs" / "e0.000_seed1.json").read_bytes()

    assert main(args) == 0                          # without --retry-failed: the failure stays recorded
    assert (out / "runs" / "e0.000_seed1.json").read_bytes() == bad_bytes
    monkeypatch.setattr(experiments, "run_repose", real)   # the cause is fixed
    assert main(args + ["--retry-failed"]) == 0
    runs = runs_of(out)
    assert runs["e0.000_seed1.json"]["status"] == "ok"
    assert ((out / "runs" / "e0.600_seed1.json").stat().st_mtime_ns,
            (out / "runs" / "e0.600_seed1.json").read_bytes()) == good_stamp
    summary = json.loads((out / "summary.json").read_text())
    assert summary["runs"] == 2 and summary["failed"] == 0 and summary["to_do"] == 1


def test_a_run_the_executor_loses_is_reported_and_done_at_the_next_call(tmp_path):
    """A worker that dies takes its run with it (no file); the sweep goes on, says so, and the next call does it."""
    class LosesSeed2(cf.ThreadPoolExecutor):
        def submit(self, fn, *args):
            if args[1] == 2:
                lost = cf.Future()
                lost.set_exception(RuntimeError("worker died"))
                return lost
            return super().submit(fn, *args)

    scene = tiny_scene()
    with LosesSeed2(1) as ex:
        summary = run_sweep(scene, [0.6], [1, 2], tmp_path, executor=ex, progress=False)
    assert summary["lost_now"] == ["runs/e0.600_seed2.json"]            # (relative to the sweep directory)
    assert set(runs_of(tmp_path)) == {"e0.600_seed1.json"} and summary["failed_now"] == []
    again = run_sweep(scene, [0.6], [1, 2], tmp_path, workers=1, progress=False)
    assert again["to_do"] == 1 and again["already_done"] == 1 and again["lost_now"] == []
    assert set(runs_of(tmp_path)) == {"e0.600_seed1.json", "e0.600_seed2.json"}


def test_result_directory_of_another_scene_is_refused_and_unreadable_results_are_redone(tmp_path):
    scene = tiny_scene()
    jobs, _ = sweep_jobs(scene, [0.0, 0.6], [1], tmp_path)
    runs = tmp_path / "runs"
    (runs / "e0.000_seed1.json").write_text(json.dumps({"status": "ok", "experiment": "repose",
                                                          "parameters": scene.with_(elongation=0.0).to_dict()}))
    (runs / "e0.600_seed1.json").write_text('{"status": "ok", "ang')          # damaged by hand
    with pytest.warns(GranularWarning, match="not a readable result"):
        jobs, done = sweep_jobs(scene, [0.0, 0.6], [1], tmp_path)
    assert done == 1 and [j[4] for j in jobs] == [str(runs / "e0.600_seed1.json")]
    with pytest.raises(GranularError, match=r"another sweep \(box_width = 4.0 there, 5.0 now\)"):
        sweep_jobs(scene.with_(box_width=5.0), [0.0], [1], tmp_path)
    with pytest.raises(GranularError, match="experiment 'repose' there, 'tilt' now"):
        sweep_jobs(scene, [0.0], [1], tmp_path, kind="tilt")


# ------------------------------------------------------------------------------------ killed experiments
class Killed(Exception):
    """Stands for SIGKILL inside one process: raised from a progress callback after a checkpoint exists."""


def killer(stage, ck):
    """A progress callback that 'kills' the run at its first rest check in ``stage``."""
    def progress(name, sim, kappa):
        if name == stage:
            assert latest_checkpoint(ck) is not None, "no checkpoint was written before the kill"
            raise Killed(stage)
    return progress


def test_killed_experiment_resumes_in_every_stage_bit_identically(tmp_path):
    """run_tilt killed in the pour, the relaxation, the creep observation and the tilt, resumed each time
    from its last checkpoint (mid-chunk: every 997 steps), gives the uninterrupted run's result exactly."""
    scene = tiny_scene(max_time=0.03, observe_time=3.0)
    ref = run_tilt(scene, 2, rate=2.0)
    ref_sim = ref.pop("_sim")
    ck = tmp_path / "run.npz"
    resumed_at = []
    for stage in ("pour", "remove-wall", "observe", "tilt"):
        with pytest.raises(Killed):
            run_tilt(scene, 2, rate=2.0, progress=killer(stage, ck), checkpoint=ck, checkpoint_every=997)
        resumed_at.append(read_checkpoint(latest_checkpoint(ck))[0]["step"])
    res = run_tilt(scene, 2, rate=2.0, checkpoint=ck, checkpoint_every=997)
    sim = res.pop("_sim")
    assert resumed_at == sorted(resumed_at) and len(set(resumed_at)) == 4 and all(s % 997 == 0 for s in resumed_at)
    assert res["checkpoint"]["resumed_at_step"] == resumed_at[-1]
    assert comparable(to_jsonable(res)) == comparable(to_jsonable(ref))
    assert res["angle"]["lsq"]["angle"] == ref["angle"]["lsq"]["angle"] and res["tilt_angle"] == ref["tilt_angle"]
    h = res["tilt"]["history"]        # one surface reading per tilt check, kept across the kills
    assert len(h["surface_angle"]) == len(h["angle"]) > 0 and res["creep"] == ref["creep"]
    assert np.array_equal(sim.state.q, ref_sim.state.q) and np.array_equal(sim.state.v, ref_sim.state.v)
    assert sim.observers == []                     # the returned simulation no longer writes the checkpoint


def test_sigkilled_cli_repose_resumes_from_its_checkpoint(tmp_path):
    """`granular repose --checkpoint` killed with SIGKILL, run again: same result.json, checkpoint gone."""
    ck = tmp_path / "run.npz"
    cmd = granular_cmd("repose", *TINY, "--max-time", "0.04", "--seed", "3", "--checkpoint", str(ck),
                       "--checkpoint-every", "700", "--no-progress", "--out", str(tmp_path / "out"))
    proc = subprocess.Popen(cmd, cwd=tmp_path, start_new_session=True, stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE)
    try:   # (no deadline: the run's work is bounded by --max-time, so the loop ends when the run does)
        while not previous_path(ck).exists():          # two checkpoints written: well into the run
            assert proc.poll() is None, f"the run ended before it could be killed: {proc.communicate()}"
            time.sleep(0.02)
    finally:
        os.killpg(proc.pid, signal.SIGKILL)
        proc.communicate(timeout=30)
    assert not (tmp_path / "out" / "result.json").exists()
    step = read_checkpoint(latest_checkpoint(ck))[0]["step"]
    again = subprocess.run(cmd, cwd=tmp_path, capture_output=True, text=True, timeout=300)
    res = json.loads((tmp_path / "out" / "result.json").read_text())
    assert again.returncode == (0 if res["at_rest"] else 3), again.stderr      # 3: not at rest within --max-time
    assert f"resumed from the checkpoint at step {step}" in again.stderr
    assert res["checkpoint"]["resumed_at_step"] == step
    assert not ck.exists() and not previous_path(ck).exists()       # the result supersedes the checkpoint
    ref = run_repose(tiny_scene(max_time=0.04), 3)
    ref.pop("_sim")
    res.pop("figures")
    assert comparable(res) == comparable(to_jsonable(ref))


def test_checkpoint_of_another_run_or_a_damaged_one_is_refused(tmp_path):
    scene = tiny_scene()
    ck = tmp_path / "run.npz"
    with pytest.raises(Killed):
        run_repose(scene, 1, progress=killer("remove-wall", ck), checkpoint=ck, checkpoint_every=500)
    with pytest.raises(GranularError, match="is of another run"):
        run_repose(scene, 2, checkpoint=ck, checkpoint_every=500)
    with pytest.raises(GranularError, match="is of another run"):
        run_tilt(scene, 1, checkpoint=ck, checkpoint_every=500)
    with pytest.raises(GranularError, match="give both checkpoint="):
        run_repose(scene, 1, checkpoint=ck)
    # truncated newest file: the previous checkpoint is used, with a warning; if both are damaged: an error
    data = ck.read_bytes()
    ck.write_bytes(data[: len(data) // 3])
    with pytest.warns(GranularWarning, match="using the previous checkpoint"):
        assert latest_checkpoint(ck) == previous_path(ck)
    previous_path(ck).write_bytes(b"garbage")
    with pytest.raises(GranularError, match="truncated or corrupt"):
        run_repose(scene, 1, checkpoint=ck, checkpoint_every=500)
    remove_checkpoint(ck)
    assert latest_checkpoint(ck) is None and not list(tmp_path.iterdir())


def test_sequence_with_a_wall_tilt_resumes_bit_identically(tmp_path):
    """A Sequence (pour, then tilting the walls) killed during the pour and the tilt, resumed by run_resumable."""
    from granular import Disk, GallasSokolowski, RoughWall, Simulation
    from granular.protocols import Pour, RestCriterion, Sequence, Tilt

    def setup():
        law = GallasSokolowski(young=1e4, dissipation=30.0, shear_dissipation=30.0, friction=0.1)
        walls = [RoughWall((0, 0), (20, 0), diameter=0.5, spacing=0.5, name="floor"),
                 RoughWall((0, 0.5), (0, 10), diameter=0.5, spacing=0.5, name="left")]
        sim = Simulation(law=law, walls=walls, gravity=(0.0, -9.81))
        seq = Sequence([Pour(Disk(1.0), n=8, region=(0.4, 12.0, 0.5, 4.0), rng=np.random.default_rng(4),
                             rest=RestCriterion(threshold=1e-2)),
                        Tilt(("floor", "left"), rate=5.0, max_angle=45.0, mode="walls", warmup=5.0)])
        return sim, seq

    sim, seq = setup()
    ref = seq.execute(sim)
    ck = tmp_path / "seq.npz"
    for stage in ("pour", "tilt"):
        s, q = setup()
        with pytest.raises(Killed):
            run_resumable(q, s, ck, every=401, progress=killer(stage, ck))
        loaded = load_checkpoint(latest_checkpoint(ck))
        saved = loaded.checkpoint_extra["protocol"]
        assert saved["protocol"] == "sequence" and saved["stage"] == ("pour", "tilt").index(stage)
        assert saved["current"]["protocol"] == stage
        chunk = saved["current"]["rest"] if stage == "pour" else saved["current"]   # saved during a run chunk
        assert chunk["chunk_end"] >= loaded.state.step
    s, q = setup()
    rep, resumed = run_resumable(q, s, ck, every=401)
    assert resumed is not s and resumed.observers == []
    assert np.array_equal(resumed.state.q, sim.state.q) and np.array_equal(resumed.state.v, sim.state.v)
    assert comparable(to_jsonable(rep.to_dict())) == comparable(to_jsonable(ref.to_dict()))
    assert rep.completed and rep.data["steps"][1]["tilt_angle"] == ref.data["steps"][1]["tilt_angle"]
    assert resumed.wall("floor").motion.stop == resumed.t        # the floor stopped turning at the avalanche


# ------------------------------------------------------------------------------------ long runs
def two_dimers():
    from granular import Dimer, LinearSpringDashpot, Simulation

    sim = Simulation(law=LinearSpringDashpot(stiffness=1e4, damping=5.0, friction=0.5), gravity=(0.0, -9.81))
    sim.add_grains(Dimer(0.5), [[0.0, 0.0], [1.6, 0.3]], velocities=[[1.0, 0.0], [-1.0, 0.0]])
    return sim


def test_periodic_checkpoints_do_not_change_the_run_and_continue_run_finishes_it(tmp_path):
    a = two_dimers()
    a.run(steps=700)
    b = two_dimers()
    b.run(steps=700, checkpoint_every=100, checkpoint_path=tmp_path / "b.npz")
    assert np.array_equal(a.state.q, b.state.q) and np.array_equal(a.state.v, b.state.v)
    assert a.peak_overlap == b.peak_overlap
    # killed after step 530 (an observer raises): the newest checkpoint is step 500, the previous 400
    c = two_dimers()

    def kill(sim):
        if sim.state.step == 530:
            raise Killed

    c.attach(kill)
    with pytest.raises(Killed):
        c.run(steps=700, checkpoint_every=100, checkpoint_path=tmp_path / "c.npz")
    assert read_checkpoint(tmp_path / "c.npz")[0]["step"] == 500
    assert read_checkpoint(previous_path(tmp_path / "c.npz"))[0]["step"] == 400
    d = continue_run(tmp_path / "c.npz")
    assert d.state.step == 700 and np.array_equal(a.state.q, d.state.q) and np.array_equal(a.state.v, d.state.v)
    assert d.peak_overlap == a.peak_overlap and d.energy_balance() == a.energy_balance()
    with pytest.raises(GranularError, match="checkpoint_every must be a positive int"):
        two_dimers().run(steps=10, checkpoint_every=0, checkpoint_path=tmp_path / "x.npz")
    with pytest.raises(GranularError, match="needs checkpoint_path"):
        two_dimers().run(steps=10, checkpoint_every=5)
    save_checkpoint(a, tmp_path / "plain.npz")
    with pytest.raises(GranularError, match="was not written by Simulation.run"):
        continue_run(tmp_path / "plain.npz")


def test_a_crash_while_rotating_keeps_a_complete_checkpoint(tmp_path, monkeypatch):
    """If the save dies after the old file was kept as .prev but before the new one is in place,
    the old file is still complete under its own name (it was hard-linked, not moved)."""
    sim = two_dimers()
    path = tmp_path / "r.npz"
    sim.run(steps=10)
    save_checkpoint(sim, path, keep_previous=True)
    old = path.read_bytes()
    sim.run(steps=10)
    real_replace = os.replace

    def crash_on_final_move(src, dst):
        if Path(dst) == path:
            raise OSError("killed")
        real_replace(src, dst)

    monkeypatch.setattr(os, "replace", crash_on_final_move)
    with pytest.raises(OSError, match="killed"):
        save_checkpoint(sim, path, keep_previous=True)
    assert path.read_bytes() == old and previous_path(path).read_bytes() == old
    assert sorted(p.name for p in tmp_path.iterdir()) == ["r.npz", "r.prev.npz"]
    assert load_checkpoint(path).state.step == 10


# ------------------------------------------------------------------------------------ where a run runs
def test_sweep_is_bit_identical_serial_processes_and_dask_and_resumes_on_dask(tmp_path):
    """The same scene and seeds give the same result files, bit for bit (timings and host aside), in one
    thread, in a process pool, on a Dask cluster through the Python API and through the CLI's --scheduler;
    a second invocation on the cluster does nothing."""
    distributed = pytest.importorskip("distributed", reason="pip install -e '.[test]' brings dask[distributed]")
    import logging

    scene = tiny_scene()
    es, seeds = [0.0, 0.6], [1, 2]
    names = {f"e{e:.3f}_seed{s}.json" for e in es for s in seeds}
    serial = run_sweep(scene, es, seeds, tmp_path / "serial", workers=1, progress=False)
    pool = run_sweep(scene, es, seeds, tmp_path / "pool", workers=2, progress=False)
    assert serial["to_do"] == pool["to_do"] == 4
    cluster = client = None
    try:
        cluster = distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True, host="127.0.0.1",
                                           scheduler_port=0, dashboard_address=None, silence_logs=logging.ERROR)
        client = distributed.Client(cluster, timeout=60)
        with distributed.get_task_stream(client) as stream:
            api = run_sweep(scene, es, seeds, tmp_path / "dask_api", executor=client.get_executor(pure=False),
                            progress=False)
        ran = [t for t in stream.data if str(t["key"]).startswith("run_one")]
        assert api["to_do"] == 4 and len(ran) == 4                   # the runs ran on the cluster's workers
        assert {t["worker"] for t in ran} <= set(client.scheduler_info()["workers"])
        cmd = granular_cmd("sweep", *TINY, "--max-time", "0.02", "--elongation", "0,0.6", "--seeds", "2",
                           "--scheduler", cluster.scheduler_address, "--no-progress", "--out", "dask_cli")
        first = subprocess.run(cmd, cwd=tmp_path, capture_output=True, text=True, timeout=180)
        assert first.returncode == 0, first.stderr
        assert "4 runs in" in first.stdout and f"Dask cluster {cluster.scheduler_address}" in first.stderr
        stamps = {p.name: p.stat().st_mtime_ns for p in (tmp_path / "dask_cli" / "runs").iterdir()}
        again = subprocess.run(cmd, cwd=tmp_path, capture_output=True, text=True, timeout=180)
        assert again.returncode == 0, again.stderr
        assert "0 runs in" in again.stdout and "4 already done" in again.stdout
        assert {p.name: p.stat().st_mtime_ns for p in (tmp_path / "dask_cli" / "runs").iterdir()} == stamps
        assert run_sweep(scene, es, seeds, tmp_path / "dask_api", executor=client.get_executor(pure=False),
                         progress=False)["to_do"] == 0
    finally:
        if client is not None:
            client.close()
        if cluster is not None:
            cluster.close()
    ref = runs_of(tmp_path / "serial")
    assert set(ref) == names and all(valid(r) for r in ref.values())
    for where in ("pool", "dask_api", "dask_cli"):
        got = runs_of(tmp_path / where)
        assert set(got) == names, where
        for name in names:
            assert comparable(got[name]) == comparable(ref[name]), (where, name)
            assert got[name]["environment"]["hostname"] == ref[name]["environment"]["hostname"]
    for name, r in ref.items():          # provenance: enough to redo the run
        assert r["seed"] == int(name.split("seed")[1][:-5]) and r["parameters"] == \
            scene.with_(elongation=float(name[1:6])).to_dict()
        assert r["granular_version"] and "git_commit" in r
        assert set(r["environment"]) >= {"hostname", "python", "numpy"}
