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


def test_core_probe_measures_the_pool_against_one_thread(bench_path):
    """On one thread the probe times the same arithmetic twice: its ratio is about 1 (2 when the code ran
    twice as fast on more threads, so a ratio far from 1 here means the probe compares unlike work)."""
    pytest.importorskip("numba")
    import threads_compare
    assert 0.6 < threads_compare.core_probe(1, work=200_000) < 1.6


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
