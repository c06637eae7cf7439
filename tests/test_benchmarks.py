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
