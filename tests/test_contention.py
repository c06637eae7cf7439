"""The contention guard (granular.engine.contention): one thread while the cores are shared, the same bits.

The guard's rule is checked on given numbers (no clock is read: a fake clock drives the back-off),
and its effect on a run by forcing a verdict: a run whose chunks are judged contended runs its
next chunks on one thread, says so once, and steps the very bits of the threaded run.
"""

import warnings

import numpy as np
import pytest

from granular import Disk, FlatWall, GranularWarning, LinearSpringDashpot, Simulation
from granular.engine.base import numba_available, threads_that_run
from granular.engine.contention import ContentionGuard

needs_numba = pytest.mark.skipif(not numba_available()[0], reason="numba is not available: no compiled engine")


@pytest.mark.parametrize("threads, cores_busy, contended", [
    (2, 1.00, True), (2, 1.39, True), (2, 1.41, False), (2, 1.95, False),
    (4, 2.10, True), (4, 2.30, False),          # 1 + 0.4 * 3 = 2.2
    (1, 0.30, False),                           # a serial chunk is never judged
])
def test_rule_is_the_cores_kept_busy_against_one_plus_share_times_extra_threads(threads, cores_busy, contended):
    g = ContentionGuard(clock=lambda: 0.0)
    assert g.observe(threads=threads, steps=100, wall=1.0, cpu=cores_busy) is contended
    assert g.contended_chunks == int(contended)
    assert g.threads(threads) == (1 if contended else threads)


def test_back_off_ends_and_horizon_follows_the_pace():
    now = [0.0]
    g = ContentionGuard(clock=lambda: now[0], backoff_seconds=30.0, probe_seconds=1.0, first_look_seconds=0.1)
    assert g.horizon(1) is None and g.horizon(2) == 50
    g.observe(threads=2, steps=500, wall=0.5, cpu=0.5)          # 1 ms a step, one core's worth
    assert g.threads(2) == 1 and g.horizon(2) == 100            # the first look after a back-off: 0.1 s of steps
    now[0] = 29.9
    assert g.threads(2) == 1
    now[0] = 30.0
    assert g.threads(2) == 2


def test_looks_start_short_and_double_while_the_threads_keep_their_cores():
    g = ContentionGuard(clock=lambda: 0.0, probe_seconds=1.0, first_look_seconds=0.1)
    looks = []
    for _ in range(6):                                          # 0.5 ms a step, 1.8 cores busy: not contended
        n = g.horizon(2)
        looks.append(n)
        assert g.observe(threads=2, steps=n, wall=n * 5e-4, cpu=n * 9e-4) is False
    # 50 steps before the pace is known (25 ms: too short to judge, the wait stays 0.1 s), then 0.1 s of
    # steps, doubling after each judged chunk, up to probe_seconds (1 s = 2000 steps)
    assert looks == [50, 200, 400, 800, 1600, 2000]
    assert g.observe(threads=2, steps=1000, wall=1.0, cpu=1.0) is True
    assert g.look_seconds == 0.1                                # after a back-off the looks start short again


def _scene():
    sim = Simulation(LinearSpringDashpot(stiffness=2e4, damping=5.0, friction=0.4), engine="compiled",
                     walls=[FlatWall((0.0, 0.0), (40.0, 0.0))], threads=2)
    rng = np.random.default_rng(11)
    xy = np.stack(np.meshgrid(np.arange(40) * 1.05 + 0.6, np.arange(10) * 1.05 + 0.6), -1).reshape(-1, 2)
    sim.add_grains(Disk(diameter=1.0), xy + rng.uniform(-0.02, 0.02, xy.shape))
    sim.dt = 2e-4
    return sim


@needs_numba
def test_a_contended_run_goes_serial_says_so_once_and_keeps_the_bits(monkeypatch):
    ref = _scene()
    ref.adapt_threads = False
    ref.run(steps=400)
    assert ref.engine_report()["threads"] == threads_that_run(2)

    sim = _scene()
    sim.adapt_threads = True
    sim.run(steps=1)                                           # the engine exists now
    eng = sim.engine_choice.compiled
    verdicts = []

    def observe(**kw):                                         # every threaded chunk judged contended
        verdicts.append(kw["threads"])
        ContentionGuard.observe(eng.guard, threads=kw["threads"], steps=kw["steps"], wall=1.0, cpu=1.0)
        return kw["threads"] > 1
    monkeypatch.setattr(eng.guard, "observe", observe)
    monkeypatch.setattr(eng.guard, "horizon", lambda wanted: 50 if wanted > 1 else None)
    with warnings.catch_warnings(record=True) as seen:
        warnings.simplefilter("always")
        sim.run(steps=399)
    said = [w for w in seen if issubclass(w.category, GranularWarning) and "one thread" in str(w.message)]
    if threads_that_run(2) > 1:
        assert len(said) == 1, [str(w.message) for w in seen]
        assert verdicts[0] == 2 and set(verdicts[1:]) == {1}   # threaded once, then serial in the back-off
        assert sim.engine_report()["threads"] == 1 and sim.engine_report()["contended_chunks"] >= 1
    assert np.array_equal(sim.state.q, ref.state.q) and np.array_equal(sim.state.v, ref.state.v)


@needs_numba
def test_adapt_threads_off_keeps_the_threads(monkeypatch):
    sim = _scene()
    sim.adapt_threads = False
    sim.run(steps=1)
    eng = sim.engine_choice.compiled
    monkeypatch.setattr(eng.guard, "observe", lambda **kw: pytest.fail("the guard judged a chunk while off"))
    sim.run(steps=100)
    assert sim.engine_report()["threads"] == threads_that_run(2)
