"""The benchmark scripts stay runnable and honest (small sizes; the real runs are in benchmarks/)."""

import json
import subprocess
import sys
from pathlib import Path

import pytest

BENCH = Path(__file__).resolve().parent.parent / "benchmarks"


@pytest.fixture()
def bench_path(monkeypatch):
    monkeypatch.syspath_prepend(str(BENCH))


@pytest.mark.parametrize("scene", ["disks", "dimers"])
def test_numpy_floor_pipeline_computes_the_engines_forces(bench_path, scene):
    """The bare pipeline of numpy_floor.py does the engine's work: the same forces, bit for bit,
    on a small settling pile with wall contacts and contact memory."""
    import numpy_floor
    rec = numpy_floor.measure(scene, 300, settle_steps={"disks": 1500, "dimers": 5000}[scene], steps=3, rounds=1)
    assert rec["touching"] > 100, rec["touching"]
    assert rec["force_relative_difference_bare_vs_engine"] < 1e-12
    assert rec["bare_best"] > 0 and rec["engine_best"] > 0


def test_lammps_compare_redraws_its_figure_from_the_committed_json(tmp_path):
    fig = tmp_path / "speed.png"
    out = subprocess.run([sys.executable, str(BENCH / "lammps_compare.py"), "--replot", "--figure", str(fig)],
                         capture_output=True, text=True, timeout=120)
    assert out.returncode == 0, out.stderr
    assert fig.stat().st_size > 20_000
    res = json.loads((BENCH / "results" / "lammps_compare.json").read_text())
    assert {"disks", "dimers"} <= set(res["scenes"])


def test_threads_compare_keeps_the_pairs_timed_while_both_cores_were_free(bench_path):
    """A pair of segments is quiet when the machine probe before it and after it both reach the threshold."""
    import threads_compare
    probes = [1.95, 1.9, 1.4, 1.96, 1.97, 1.86]
    assert threads_compare.quiet_pairs(probes, 1.85) == [0, 3, 4]
    assert threads_compare.quiet_pairs(probes, 1.99) == []
    assert threads_compare.quiet_pairs([1.9], 1.85) == []      # no pair without a probe after it


def test_core_probe_compares_like_work_on_one_thread_and_many(bench_path):
    """The probe's serial and threaded kernels do the same arithmetic: the same sums, bit for bit, on one
    entry and on four (so the ratio of their times measures the pool, not unlike work); the probe returns
    a finite positive ratio. Its measured value on one thread (about 1) is written by the benchmark
    (``core_probe_self_check`` in threads.json), not asserted here: a test does not assert on a time."""
    pytest.importorskip("numba")
    import math

    import numpy as np
    import threads_compare
    ser, par = threads_compare.probe_kernels()
    for n_entries in (1, 4):
        a = np.linspace(0.5, 1.5, n_entries)
        s, p = ser(a, 5000), par(a, 5000)
        assert s.shape == (n_entries,) and np.array_equal(s, p)
        assert s[0] == pytest.approx(sum(math.sin(a[0] + i * 1e-7) for i in range(5000)), rel=1e-12)
    ratio = threads_compare.core_probe(1, work=20_000)
    assert isinstance(ratio, float) and math.isfinite(ratio) and ratio > 0


def test_threads_compare_case_runs_end_to_end_on_a_small_pile(bench_path):
    """The whole granular side of threads_compare.py on a small pile (two pairs of segments): the
    record has a probe around each pair, the quiet pairs are a subset of the pairs, and both thread
    counts stepped the same number of steps."""
    from granular.engine import numba_available
    ok, why = numba_available()
    if not ok:                                         # (GRANULAR_NO_NUMBA set, or Numba missing)
        pytest.skip(f"the compiled engine is not available: {why}")
    import threads_compare
    rec = threads_compare.granular_case("disks", 400, settle_steps=50, timed=20, repeats=2, threads=2,
                                        seed=1, quiet=0.0)
    assert len(rec["core_probe"]) == 3
    assert rec["quiet_pairs"] == [0, 1]                      # threshold 0: every pair is quiet
    assert len(rec["speedup_per_pair"]) == 2 and rec["speedup_quiet_median"] > 0
    assert set(rec["seconds"]) == {"1", "2"} and all(len(s) == 2 for s in rec["seconds"].values())
    assert rec["candidate_rows"] > 0 and rec["n_sites"] == 400
    assert set(rec["per_call"]) == {"1", "2"}
    assert all(c["step"] > 0 and c["call"] > 0 for c in rec["per_call"].values())   # (Python's hand-over)


def _need_compiled():
    from granular.engine import numba_available
    ok, why = numba_available()
    if not ok:                                         # (GRANULAR_NO_NUMBA set, or Numba missing)
        pytest.skip(f"the compiled engine is not available: {why}")


def test_chunk_costs_counts_the_rows_the_kernel_finds_touching(bench_path, tmp_path):
    """chunk_costs.py classifies every candidate row as the contact loop does: its touching rows are
    the kernel's contacts (n_contacts of the engine's loop.forces), and its fit and the engine's cut cover the pile."""
    _need_compiled()
    import numpy as np

    import chunk_costs
    from lammps_scenes import GranularRunner, make_scene

    from granular.engine import kernels as K
    scene = make_scene("disks", 600, seed=1)
    sim = GranularRunner(scene).sim
    sim.engine = "compiled"
    sim.run(steps=800)
    c = sim.engine_choice.compiled
    q = np.ascontiguousarray(c.order.bodies(sim.state.q).T)
    v = np.ascontiguousarray(c.order.bodies(sim.state.v).T)
    K.site_positions(q, c.sb, c.off, c.rigid, c.x)
    start, J, H = c.lists
    cb, cbi, cbj = np.empty((0, K.N_RECORD - 1)), np.empty(0, np.int64), np.empty(0, np.int64)
    nc, _ = c.loop.forces(q, v, c.x, c.sb, c.rad, c.mass, start, J, H.copy(), np.zeros_like(H), c.E, c.er,
                          c.e_wall, c.fA, c.fE, c.f_wall, c.WK, c.lc, c.lp, c.smat, c.wmat, c.tab, c.roll,
                          float(sim.dt), np.zeros((sim.state.n_bodies, 3)), False, cb, cbi, cbj)
    site, pair, touch, wall = chunk_costs.row_kinds(start, J, c.x, c.rad, c.E, c.er, c.fA, c.fE)
    assert nc > 100 and int(touch.sum()) == nc
    assert site.shape[0] == start[-1] and wall.sum() > 0 and (pair ^ wall).all()
    rec = chunk_costs.main(["--sizes", "600", "--ranges", "4", "--batches", "1", "--settle-time", "0.05",
                            "--out", str(tmp_path / "chunk_costs.json")])
    case = rec["cases"]["disks_600"]
    assert case["engine_cut"][0] == 0 and case["engine_cut"][-1] == case["n_sites"] == 600
    assert set(case["fit_ns"]) == {"site", "clean_row", "touching_row"}
    assert len(case["engine_chunk_seconds"]) == 2 and min(case["engine_chunk_seconds"]) > 0
    loop = case["contact_loop_seconds"]
    assert min(loop.values()) > 0 and case["contact_loop_scaling"] == loop["serial"] / loop["two_threads"]


def test_bench_engines_times_the_engines_asked_for_with_their_cpu_time(bench_path, tmp_path):
    """``--engines numpy`` times numpy alone (no ratio without compiled), and every segment has its CPU time
    beside its wall time (the side-by-side comparisons of commits on a shared machine read both)."""
    import bench_engines
    out = tmp_path / "engines.json"
    bench_engines.main(["--quick", "--engines", "numpy", "--scenes", "box", "--repeats", "2", "--out", str(out)])
    doc = json.loads(out.read_text())
    (r,) = doc["results"]
    assert doc["engines"] == ["numpy"] and "compiled" not in r and "ratio_compiled_over_numpy_best" not in r
    assert len(r["numpy"]["seconds"]) == len(r["numpy"]["cpu_seconds"]) == 2
    assert all(c > 0 for c in r["numpy"]["cpu_seconds"])
    assert r["numpy"]["steps_per_second_cpu_best"] == r["steps"] / min(r["numpy"]["cpu_seconds"])


def test_speed_table_puts_each_number_beside_its_target(bench_path, tmp_path):
    """speed_table.py's table reads the benchmarks' JSON as they write it: a pour at 1.9x LAMMPS misses the
    2.0x target, 2.1x meets it; 2 threads at 1.8x meet 1.7x; a user law at 1.2 misses 1.1; a missing step
    is shown as missing, not as met."""
    import speed_table
    run = lambda n, med: {"n_sites": n, "ratio_granular_over_lammps": {"median": med, "best": med + 0.05}}
    (tmp_path / "pour.json").write_text(json.dumps({"scenes": {"pour": {"runs": [run(16000, 1.9), run(64000, 2.1)]}}}))
    (tmp_path / "threads_pour.json").write_text(json.dumps({"cases": {"pour/16000": {
        "granular": {"speedup_median": 1.8}, "ratio_granular_2_threads_over_lammps_2_ranks": 1.4}}}))
    (tmp_path / "user_law.json").write_text(json.dumps({"ratio_user_over_builtin_median": 1.2,
                                                        "ratio_user_over_builtin_best": 1.15}))
    md, doc = speed_table.table(tmp_path, "abc1234")
    met = {r["measure"]: r["met"] for r in doc["rows"]}
    assert met["pour, 16000 disks: granular / LAMMPS serial"] is False
    assert met["pour, 64000 disks: granular / LAMMPS serial"] is True
    assert met["pour/16000: 2 threads / 1 thread"] is True
    assert met["pour/16000: granular 2 threads / LAMMPS 2 ranks"] is False
    assert met["a user's ScalarLaw / the built-in law, time"] is False
    missing = [r for r in doc["rows"] if r["value"] == "missing"]
    assert {r["step"] for r in missing} >= {"pour_256k", "dense", "engines", "oversubscribe", "ab_box", "ab_disks"}
    assert all(r["met"] is None for r in missing)
    assert "| **no** |" in md and "| yes |" in md
