"""The environment, read in one place (granular.settings), and threads that fit the cores (sweeps)."""

from __future__ import annotations

import warnings

import pytest

from granular import settings
from granular.engine.base import default_engine_name, default_threads
from granular.errors import GranularError, GranularWarning
from granular.experiments import sweep


@pytest.fixture(autouse=True)
def _no_overrides():
    yield
    for name in settings.ENVIRONMENT:
        settings.override(name, None)


def test_an_override_wins_over_the_environment_and_leaves_it_alone(monkeypatch):
    monkeypatch.setenv("GRANULAR_THREADS", "2")
    assert default_threads() == 2
    settings.override("GRANULAR_THREADS", 1)
    assert default_threads() == 1
    import os
    assert os.environ["GRANULAR_THREADS"] == "2"          # the process environment is untouched
    settings.override("GRANULAR_THREADS", None)
    assert default_threads() == 2


def test_the_engine_default_is_read_when_asked_not_on_import(monkeypatch):
    monkeypatch.setenv("GRANULAR_ENGINE", "numpy")
    assert default_engine_name() == "numpy"
    monkeypatch.setenv("GRANULAR_ENGINE", "reference")
    assert default_engine_name() == "reference"
    monkeypatch.setenv("GRANULAR_ENGINE", "bogus")
    with pytest.raises(GranularError, match="GRANULAR_ENGINE"):
        default_engine_name()


def test_a_variable_the_library_does_not_read_is_a_key_error():
    with pytest.raises(KeyError, match="GRANULAR_ENGINE, GRANULAR_THREADS"):
        settings.environment("GRANULAR_ENGIN")


@pytest.mark.parametrize("cores, workers, asked, want, warns", [
    (2, 2, 2, 1, True),        # the case: 2 workers x 2 threads on 2 cores
    (2, 1, 2, 2, False),       # one worker may use both cores
    (8, 2, 4, 4, False),       # 2 x 4 = 8 fits
    (8, 3, 4, 2, True),        # 3 x 4 > 8: 8 // 3 = 2
    (2, 4, 1, 1, False),       # one thread never warns (more workers than cores is the user's call)
])
def test_workers_times_threads_never_exceed_the_cores(monkeypatch, cores, workers, asked, want, warns):
    monkeypatch.setattr(sweep, "available_cores", lambda: cores)
    settings.override("GRANULAR_THREADS", asked)
    with warnings.catch_warnings(record=True) as seen:
        warnings.simplefilter("always")
        assert sweep.threads_per_worker(workers) == want
    ours = [w for w in seen if issubclass(w.category, GranularWarning)]
    assert bool(ours) == warns, [str(w.message) for w in seen]
    if warns:
        text = str(ours[0].message)
        assert f"{workers} workers x GRANULAR_THREADS={asked}" in text and f"runs {want} thread" in text


def test_a_sweep_worker_gets_the_lowered_thread_count(monkeypatch):
    """execute_runs' worker processes see the lowered count (the override their initializer sets)."""
    monkeypatch.setattr(sweep, "available_cores", lambda: 2)
    monkeypatch.setattr(sweep, "run_one", _threads_in_worker)
    settings.override("GRANULAR_THREADS", 2)
    seen = []
    with pytest.warns(GranularWarning, match="each worker runs 1 thread"):
        failed, lost = sweep.execute_runs([(None, 0, "", 0.0, f"run{k}") for k in range(4)], workers=2,
                                          progress=False, on_result=seen.append)
    assert (failed, lost) == ([], [])
    assert {r["threads"] for r in seen} == {1}


def _threads_in_worker(*job):
    return {"path": job[4], "status": "ok", "threads": default_threads()}
