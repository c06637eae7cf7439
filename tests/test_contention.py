"""The contention guard (granular.engine.contention): one thread while the cores are shared, the same bits.

The guard's rules are checked on given numbers (no clock is read: a fake clock drives the back-off
and a fake idle clock the looks), and its effect on a run by forcing verdicts: a run whose chunks
are judged contended runs its next chunks on one thread, says so once, and steps the very bits of
the threaded run; a run whose look finds no free core never starts its threads.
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
    g = ContentionGuard(clock=lambda: 0.0, idle_clock=None)           # (no looks: the threads start at once)
    assert g.threads(threads) == threads
    assert g.observe(threads=threads, steps=100, wall=1.0, cpu=cores_busy) is contended
    assert g.contended_chunks == int(contended)
    assert g.threads(threads) == (1 if contended else threads)


def test_back_off_ends_and_horizon_follows_the_pace():
    now = [0.0]
    g = ContentionGuard(clock=lambda: now[0], backoff_seconds=30.0, probe_seconds=1.0, first_look_seconds=0.1,
                        idle_clock=None)
    assert g.horizon(1) is None and g.horizon(2) == 50
    g.observe(threads=2, steps=500, wall=0.5, cpu=0.5)          # 1 ms a step, one core's worth
    assert g.threads(2) == 1 and g.horizon(2) == 1000           # in the back-off: a look a second (probe_seconds)
    now[0] = 29.9
    assert g.threads(2) == 1
    now[0] = 30.0
    assert g.threads(2) == 2 and g.horizon(2) == 100            # then the first look again: 0.1 s of steps


def test_looks_start_short_and_double_while_the_threads_keep_their_cores():
    g = ContentionGuard(clock=lambda: 0.0, probe_seconds=1.0, first_look_seconds=0.1, idle_clock=None)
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


@pytest.mark.parametrize("wanted, idle_cores, start", [
    (2, 0.95, True), (2, 0.61, True), (2, 0.59, False), (2, 0.0, False),
    (4, 1.9, True), (4, 1.7, False),            # 0.6 * 3 = 1.8 free cores for three more threads
])
def test_a_run_looks_for_free_cores_before_its_threads_start(wanted, idle_cores, start):
    g = ContentionGuard(clock=lambda: 0.0, idle_clock=lambda: 0.0, free_share=0.6)
    assert g.looks and g.threads(wanted) == 1                   # before any look: one thread
    verdict = g.observe(threads=1, wanted=wanted, steps=400, wall=0.2, cpu=0.2, idle=idle_cores * 0.2)
    assert verdict is (not start) and g.contended_chunks == int(not start)
    assert g.free_cores == pytest.approx(idle_cores)
    assert g.threads(wanted) == (wanted if start else 1)


def test_a_look_too_short_or_without_idle_time_decides_nothing():
    g = ContentionGuard(clock=lambda: 0.0, idle_clock=lambda: 0.0)
    assert g.observe(threads=1, wanted=2, steps=10, wall=0.01, cpu=0.01, idle=0.01) is False   # under min_seconds
    assert g.free_cores is None and g.threads(2) == 1
    assert g.observe(threads=1, wanted=2, steps=400, wall=0.2, cpu=0.2, idle=None) is False
    assert g.free_cores is None and g.threads(2) == 1
    assert ContentionGuard(idle_clock=lambda: None).looks is False   # (a machine that does not say: no looks)


def test_failed_looks_wait_longer_and_a_contended_chunk_forgets_the_last_look():
    now = [0.0]
    g = ContentionGuard(clock=lambda: now[0], idle_clock=lambda: 0.0, first_look_seconds=0.1, probe_seconds=1.0,
                        backoff_seconds=30.0)
    waits = []
    for _ in range(5):                                          # 1 ms a step, no idle core: stay serial
        g.observe(threads=1, wanted=2, steps=100, wall=0.1, cpu=0.1, idle=0.0)
        waits.append(g.look_seconds)
    assert waits == pytest.approx([0.2, 0.4, 0.8, 1.0, 1.0]) and g.threads(2) == 1
    g.observe(threads=1, wanted=2, steps=100, wall=0.1, cpu=0.1, idle=0.1)      # a core came free
    assert g.threads(2) == 2 and g.look_seconds == pytest.approx(0.1)
    assert g.observe(threads=2, steps=100, wall=0.1, cpu=0.1) is True           # but the threads share it
    assert g.free_cores is None and g.threads(2) == 1
    now[0] = 31.0                                               # after the back-off: a look before the threads
    assert g.threads(2) == 1


def test_machine_idle_seconds_grows_with_the_wall_clock_on_an_idle_core():
    from granular.engine.contention import machine_idle_seconds
    a = machine_idle_seconds()
    if a is None:
        pytest.skip("this system does not say how long its cores were idle (no /proc/stat)")
    import time
    time.sleep(0.3)                                             # (this process sleeps: its core may idle)
    b = machine_idle_seconds()
    assert b >= a                                               # a count of ticks: never falls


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
    eng.guard.looks = False                                    # (threaded at once: no look at the machine first)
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


@needs_numba
def test_a_run_whose_look_finds_no_free_core_never_starts_its_threads(monkeypatch):
    ref = _scene()
    ref.adapt_threads = False
    ref.run(steps=400)

    sim = _scene()
    sim.adapt_threads = True
    sim.run(steps=1)                                           # the engine exists now
    eng = sim.engine_choice.compiled
    eng.guard.looks = True
    monkeypatch.setattr(eng.guard, "idle", lambda: 0.0)        # a machine whose cores are never idle
    eng.guard.min_seconds = 0.0                                # (every chunk judged, however short)
    eng.guard.free_cores = None
    ran = []
    observe = eng.guard.observe

    def spy(**kw):
        ran.append(kw["threads"])
        return observe(**kw)
    monkeypatch.setattr(eng.guard, "observe", spy)
    monkeypatch.setattr(eng.guard, "horizon", lambda wanted: 50 if wanted > 1 else None)
    with warnings.catch_warnings(record=True) as seen:
        warnings.simplefilter("always")
        sim.run(steps=399)
    said = [str(w.message) for w in seen if issubclass(w.category, GranularWarning) and "one thread" in str(w.message)]
    if threads_that_run(2) > 1:
        assert len(ran) >= 7 and set(ran) == {1}, ran          # looked every 50 steps, never threaded
        assert len(said) == 1 and "other work holds the cores" in said[0], said
        assert sim.engine_report()["contended_chunks"] == len(ran)
    assert np.array_equal(sim.state.q, ref.state.q) and np.array_equal(sim.state.v, ref.state.v)
