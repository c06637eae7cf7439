"""``Simulation(threads=N)``: the multi-threaded compiled kernels equal the serial ones bit for bit.

The claim under test (:mod:`granular.engine.parallel`): for every scene the compiled engine runs,
a run with ``threads=2`` (or any other count) gives exactly the bits of the same run with
``threads=1``: positions, velocities, contact memory, the energy ledger and the neighbour
builds; it passes the conformance suite of :func:`granular.testing.check_engine`; bad thread counts
are refused with a message that names the parameter, the value, the rule and the fix.
"""

import os
import subprocess
import sys

import numpy as np
import pytest

from granular import Disk, FlatWall, GranularError, LinearSpringDashpot, Simulation
from granular.engine.base import numba_available, resolve_threads, threads_that_run
from granular.testing import check_engine
from granular.testing.engines import ENGINE_CHECKS, engine_scenes

pytestmark = pytest.mark.skipif(not numba_available()[0], reason="numba is not available: the compiled engine "
                                "(and its threads) cannot run")

#: the scenes of the conformance suite the compiled engine has kernels for (all but the user's walls; the periodic
#: scenes included)
COMPILED_SCENES = [name for name, _ in engine_scenes(0) if name != "user-walls"]

#: the compiled scenes that run on one thread whatever is asked: a Lees-Edwards box (the threaded kernels have no
#: sliding images; the engine says so in engine_report()["threads_note"])
ONE_THREAD_SCENES = {"sheared-gas"}


def _pool() -> int:
    import numba
    return int(numba.config.NUMBA_NUM_THREADS)


def _fingerprint(sim) -> dict:
    """Everything a run leaves that threads could change: state, contact memory, ledger, counters."""
    memory = sim.contact_memory()
    return {"q": sim.state.q.copy(), "v": sim.state.v.copy(), "t": sim.state.t, "step": sim.state.step,
            "memory": {kind: (keys.copy(), hist.copy()) for kind, (keys, hist) in memory.items()},
            "ledger": dict(sim.ledger.integrals), "evaluations": sim.n_evaluations,
            "builds": sim.engine_report()["neighbour_builds"]}


def _assert_same_bits(a: dict, b: dict, what: str) -> None:
    assert a["step"] == b["step"] and a["t"] == b["t"], what
    for key in ("q", "v"):
        diff = np.abs(a[key] - b[key]).max() if a[key].size else 0.0
        assert np.array_equal(a[key], b[key]), f"{what}: {key} differs (largest difference {diff:.3g})"
    assert sorted(a["memory"]) == sorted(b["memory"]), what
    for kind in a["memory"]:
        ka, ha = a["memory"][kind]
        kb, hb = b["memory"][kind]
        assert np.array_equal(ka, kb) and np.array_equal(ha, hb), f"{what}: contact memory of {kind!r} differs"
    assert a["ledger"] == b["ledger"], f"{what}: ledger {a['ledger']} != {b['ledger']}"
    assert a["evaluations"] == b["evaluations"] and a["builds"] == b["builds"], what


def _run(factory, threads: int, steps: int):
    sim = factory("compiled")
    sim.threads = threads
    sim.run(steps=steps)
    return sim


@pytest.mark.parametrize("scene", COMPILED_SCENES)
def test_two_threads_equal_one_thread_bit_for_bit(scene):
    """Every compiled scene (all laws, walls, motions, grains, integrators, ledger on): 2 threads = 1 thread,
    bit for bit, over enough steps for contacts to form and part and the list to be rebuilt; a
    repeated 2-thread run equals the first."""
    factory = dict(engine_scenes(1))[scene]
    serial = _run(factory, 1, 150)
    threaded = _run(factory, 2, 150)
    assert serial.engine_report()["threads"] == 1
    if scene in ONE_THREAD_SCENES:                 # (threads=2 asked, one runs: the report says why)
        report = threaded.engine_report()
        assert report["threads"] == 1 and report["threads_requested"] == 2, report
        assert threads_that_run(2) == 1 or "Lees-Edwards" in report["threads_note"], report
    else:
        assert threaded.engine_report()["threads"] == threads_that_run(2)
    one, two = _fingerprint(serial), _fingerprint(threaded)
    _assert_same_bits(one, two, f"{scene}: threads=2 vs threads=1")
    _assert_same_bits(two, _fingerprint(_run(factory, 2, 150)), f"{scene}: two runs with threads=2")
    assert np.array_equal(serial.forces(), threaded.forces())      # one evaluation at the end, both kernels


def test_rebuilds_and_energy_ledger_match_bit_for_bit():
    """A falling, bouncing layer of 300 disks in a box (ledger on): dozens of neighbour-list rebuilds (the
    per-body table is rebuilt with each) and the ledger's integrals, 2 threads = 1 thread bit for bit."""
    def make(threads):
        sim = Simulation(law=LinearSpringDashpot(stiffness=1e4, damping=5.0, friction=0.5), engine="compiled",
                         threads=threads, walls=[FlatWall((-12, 0), (12, 0), name="floor"),
                                                 FlatWall((-12, 0), (-12, 30), name="left"),
                                                 FlatWall((12, 0), (12, 30), name="right")])
        rng = np.random.default_rng(3)
        k = np.arange(300)
        pos = np.column_stack([-11 + 1.1 * (k % 20), 0.6 + 1.1 * (k // 20)]) + rng.uniform(-0.02, 0.02, (300, 2))
        sim.add_grains(Disk(1.0), pos, velocities=rng.normal(0, 0.5, (300, 2)))
        sim.run(steps=800)
        return sim
    one, two = make(1), make(2)
    assert two.engine_report()["neighbour_builds"] >= 10
    _assert_same_bits(_fingerprint(one), _fingerprint(two), "300 disks, threads=2 vs 1")
    assert one.energy_balance() == two.energy_balance()


@pytest.mark.parametrize("scene", ["disks", "moving-rolling", "materials-rolling", "scalar-law"])
def test_ledger_off_fused_step_boundary_matches_bit_for_bit(scene):
    """With the energy ledger off, the threaded velocity-Verlet driver joins one step's accelerations to the
    next step's kick, drift and site positions in one parallel region (``parallel.close_and_open``),
    except where a check, the ledger or the run's end looks at the state. Runs of uneven lengths (so that
    chunks end between checks), 2 threads = 1 thread bit for bit, with and without the space order."""
    factory = dict(engine_scenes(1))[scene]

    def make(threads, sort):
        sim = factory("compiled")
        sim.energy_ledger = False
        sim.sort = sort
        sim.check_every = 7
        sim.threads = threads
        for steps in (23, 1, 40):
            sim.run(steps=steps)
        return sim
    for sort in (True, False):
        one, two = make(1, sort), make(2, sort)
        assert two.engine_report()["integrator"] == "velocity-verlet"     # (the integrator the fusion serves)
        assert two.engine_report()["threads"] == threads_that_run(2)
        _assert_same_bits(_fingerprint(one), _fingerprint(two), f"{scene}, ledger off, sort={sort}")


def test_thread_count_can_change_between_runs_and_crosses_checkpoints():
    """A run that switches 1 -> 2 -> 1 threads between chunks, and one resumed from a state dict at another
    count, both equal the uninterrupted serial run bit for bit."""
    factory = dict(engine_scenes(0))["moving-rolling"]
    ref = _run(factory, 1, 120)
    sim = factory("compiled")
    for threads, steps in ((1, 40), (2, 40), (1, 40)):
        sim.threads = threads
        sim.run(steps=steps)
    _assert_same_bits(_fingerprint(ref), _fingerprint(sim), "1 -> 2 -> 1 threads")
    half = _run(factory, 2, 60)
    resumed = factory("compiled")
    resumed.load_state_dict(half.state_dict())
    resumed.threads = 1
    resumed.run(steps=60)
    for key in ("q", "v"):
        assert np.array_equal(getattr(ref.state, key), getattr(resumed.state, key)), key


def test_conformance_suite_with_two_threads(monkeypatch):
    """check_engine on the compiled engine with GRANULAR_THREADS=2 (every Simulation it builds runs 2 threads):
    forces and memory equal the reference to 1e-12, Newton's third law, dissipation, bit-exact restart."""
    monkeypatch.setenv("GRANULAR_THREADS", "2")
    assert Simulation().threads == 2
    report = check_engine("compiled", seeds=(0,))
    assert report["checks"] == list(ENGINE_CHECKS)
    assert sorted(report["scenes"]) == sorted(f"{n}[0]" for n in COMPILED_SCENES)
    assert report["max_force_error"] <= 1e-12 and report["max_memory_error"] <= 1e-12
    assert report["max_energy_rise"] <= 0.0


def test_more_threads_than_the_pool_run_on_the_pool_and_numba_is_restored():
    """threads above NUMBA_NUM_THREADS run on the whole pool (engine_report shows both numbers); the
    caller's numba.get_num_threads() is the same after the run; the numpy engine reports 1 thread."""
    import numba
    before = numba.get_num_threads()
    sim = Simulation(law=LinearSpringDashpot(stiffness=1e4, damping=5.0), walls=[FlatWall((-3, 0), (3, 0))],
                     engine="compiled", threads=_pool() + 3)
    sim.add_grains(Disk(1.0), [[0.0, 0.6], [1.0, 0.6]])
    sim.run(steps=5)
    rep = sim.engine_report()
    assert rep["threads_requested"] == _pool() + 3 and rep["threads"] == threads_that_run(_pool() + 3) == _pool()
    assert numba.get_num_threads() == before
    slow = Simulation(law=LinearSpringDashpot(stiffness=1e4, damping=5.0), walls=[FlatWall((-3, 0), (3, 0))],
                      engine="numpy", threads=2)
    slow.add_grains(Disk(1.0), [[0.0, 0.6], [1.0, 0.6]])
    slow.run(steps=2)
    rep = slow.engine_report()
    assert rep["engine"] == "numpy" and rep["threads"] == 1 and rep["threads_requested"] == 2


@pytest.mark.parametrize("bad", [0, -2, 1.5, "two", "2.0", True])
def test_bad_thread_counts_are_refused_with_the_fix(bad):
    """A thread count that is not a whole number >= 1 is refused, naming threads, the value and the fix."""
    with pytest.raises(GranularError) as err:
        Simulation(threads=bad)
    msg = str(err.value)
    assert "threads must be a whole number >= 1" in msg and repr(bad) in msg and "threads=2" in msg


def test_bad_thread_counts_from_the_environment_and_later_assignment(monkeypatch):
    """GRANULAR_THREADS is checked like the keyword and named in the message; a bad count assigned to
    sim.threads after construction is refused at the next run."""
    monkeypatch.setenv("GRANULAR_THREADS", "many")
    with pytest.raises(GranularError, match="GRANULAR_THREADS: GRANULAR_THREADS must be a whole number >= 1"):
        Simulation()
    monkeypatch.setenv("GRANULAR_THREADS", " 3 ")
    assert Simulation().threads == 3 and Simulation(threads=1).threads == 1
    monkeypatch.delenv("GRANULAR_THREADS")
    assert Simulation().threads == 1 and resolve_threads(np.int64(4)) == 4
    sim = Simulation(law=LinearSpringDashpot(stiffness=1e4), walls=[FlatWall((-3, 0), (3, 0))], engine="compiled")
    sim.add_grains(Disk(1.0), [[0.0, 0.6]])
    sim.threads = 0
    with pytest.raises(GranularError, match="threads must be a whole number >= 1"):
        sim.run(steps=1)


#: a subprocess's scene: two disks on a floor, run(th) steps them 3 times on th threads (guard off) and returns them
TWO_DISKS = ("from granular import Simulation, Disk, FlatWall, LinearSpringDashpot\n"
             "def run(th):\n"
             "    s = Simulation(law=LinearSpringDashpot(stiffness=1e4), walls=[FlatWall((-3, 0), (3, 0))], "
             "engine='compiled', threads=th)\n"
             "    s.add_grains(Disk(1.0), [[0.0, 0.6], [1.0, 0.6]])\n"
             "    s.adapt_threads = False\n"
             "    s.run(steps=3)\n"
             "    return s\n")


def test_one_thread_never_loads_the_parallel_kernels():
    """threads=1 (the default) runs the serial kernels only: granular.engine.parallel is not even imported, so
    existing users compile nothing new; threads=2 imports it (the contention guard off: with it, a run starts
    on one thread until it has looked at the machine's free cores, longer than these 3 steps)."""
    code = ("import sys\n" + TWO_DISKS + "run(1)\nprint('parallel' in sys.modules['granular.engine'].__dict__, "
            "'granular.engine.parallel' in sys.modules)\n"
            "run(2)\nprint('granular.engine.parallel' in sys.modules)\n")
    env = {k: v for k, v in os.environ.items() if k != "GRANULAR_THREADS"}
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, env=env, timeout=300)
    assert out.returncode == 0, out.stderr
    lines = out.stdout.split()
    assert lines[:2] == ["False", "False"], out.stdout
    assert lines[2] == ("True" if threads_that_run(2) > 1 else "False"), out.stdout


@pytest.mark.skipif(not numba_available()[0], reason="numba")
def test_three_threads_in_a_pool_of_three_equal_one_thread():
    """In a process whose pool has 3 threads (NUMBA_NUM_THREADS=3, more than this machine may have cores),
    threads=3 gives the serial run's bits: a count with uneven chunks of sites and bodies."""
    code = ("import sys, numpy as np\nfrom granular.testing.engines import engine_scenes\n"
            "f = dict(engine_scenes(1))['free-clusters']\nout = []\n"
            "for th in (1, 3):\n    s = f('compiled'); s.threads = th; s.adapt_threads = False; s.run(steps=120)\n"
            "    out.append((s.state.q.copy(), s.state.v.copy(), s.engine_report()['threads']))\n"
            "print(np.array_equal(out[0][0], out[1][0]) and np.array_equal(out[0][1], out[1][1]), out[1][2])\n")
    env = {k: v for k, v in os.environ.items() if k != "GRANULAR_THREADS"}
    env["NUMBA_NUM_THREADS"] = "3"
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, env=env, timeout=300)
    assert out.returncode == 0, out.stderr
    assert out.stdout.split() == ["True", "3"], out.stdout


@pytest.mark.parametrize("scene", ["free-clusters", "materials-rolling"])
@pytest.mark.parametrize("shuffle", [False, True])
def test_threaded_forces_equal_serial_forces_with_sites_in_any_order(scene, shuffle):
    """The threaded contact loop (``loop.threaded_forces``) gives the serial loop's forces, torques and contact
    memory bit for bit for 1, 2 and 3 chunks, with the sites grouped by body (each chunk zeroes its bodies
    as one run) and with the sites shuffled, so that a body's sites lie apart and the seam tables list
    each chunk's bodies instead (a case the engine's own order never produces)."""
    import numba

    from granular.engine import kernels as K
    from granular.engine import parallel as P
    sim = dict(engine_scenes(1))[scene]("compiled")
    sim.run(steps=20)
    c = sim.engine_choice.compiled
    ns, nb = c.sb.shape[0], sim.state.n_bodies
    rng = np.random.default_rng(3)
    perm = rng.permutation(ns) if shuffle else np.arange(ns)
    x, rad, sb = np.ascontiguousarray(c.x[perm]), c.rad[perm].copy(), c.sb[perm].copy()
    smat = c.smat[perm].copy() if c.smat.shape[0] == ns else c.smat
    assert P.body_sites(sb, nb)[1] == (not shuffle or nb == ns)
    k = c.lists[2].shape[0]
    start, J, H = K.build_lists(x, rad, sb, c.fixed, c.any_fixed, float(sim.skin), c.E, c.er, c.fA, c.fE,
                                np.zeros(1, np.int64), np.zeros(0, np.int32), np.zeros((k, 0)))
    H[:, :start[-1]] = rng.normal(scale=1e-3, size=(k, start[-1]))      # (memory on every row)
    q = np.ascontiguousarray(c.order.bodies(sim.state.q).T)
    v = np.ascontiguousarray(c.order.bodies(sim.state.v).T)
    v += rng.normal(scale=0.1, size=v.shape)                           # (sliding and rolling contacts)
    width = K.N_RECORD if c.roll is not None else K.N_RECORD - 1
    cb, cbi, cbj = np.empty((0, width)), np.empty(0, np.int64), np.empty(0, np.int64)
    args = (q, v, x, sb, rad, c.mass, start, J, H)
    walls_law = (c.E, c.er, c.e_wall, c.fA, c.fE, c.f_wall, c.WK, c.lc, c.lp, smat, c.wmat, c.tab, c.roll,
                 float(sim.dt))
    F, Hn = np.zeros((nb, 3)), np.zeros_like(H)
    n_serial = c.loop.forces(*args, Hn, *walls_law, F, False, cb, cbi, cbj)[0]
    assert n_serial > 0
    before = numba.get_num_threads()
    try:
        for nch in (1, 2, 3):
            numba.set_num_threads(min(nch, _pool()))
            tables = P.seam_tables(start, J, sb, nb, nch, x, rad, c.E, c.er, c.fA, c.fE)
            assert (tables[6].sum() == 0) == P.body_sites(sb, nb)[1]            # ostart: a list only when not grouped
            scratch = P.force_scratch(tables)
            Hn2 = np.zeros_like(H)
            scratch[0][:] = 1.0                           # (a used buffer: the pass must zero what it adds into)
            n_threaded = c.loop.threaded_forces(*args, Hn2, *walls_law, False, cb, cbi, cbj, tables, scratch)[0]
            assert n_threaded == n_serial
            assert np.array_equal(scratch[0][:nb], F), f"{scene}, shuffled={shuffle}, {nch} chunks: forces differ"
            assert np.array_equal(Hn2[:, :start[-1]], Hn[:, :start[-1]]), f"{scene}, {nch} chunks: memory differs"
    finally:
        numba.set_num_threads(before)


def test_a_cached_parallel_kernel_is_called_with_the_thread_pool_started():
    """A multi-threaded kernel loaded from Numba's disk cache jumps to address 0 when it runs in a process whose
    thread pool has not started (the pool's start gives the threading layer's functions their addresses), so the
    engine starts the pool before it calls one from Python. Seen in CI: the seam tables cached by one process,
    then a run of threads=1 and one of threads=2 in another crashed (SIGSEGV) at the seam tables' first call.
    Here one process caches them, and a second runs 1 thread then 2 (scene and signature as in the crash)."""
    scene = TWO_DISKS
    env = {k: v for k, v in os.environ.items() if k != "GRANULAR_THREADS"}
    first = subprocess.run([sys.executable, "-c", scene + "run(2)\n"], capture_output=True, text=True, env=env,
                           timeout=300)
    assert first.returncode == 0, first.stderr
    second = subprocess.run([sys.executable, "-c", scene + "run(1)\ns = run(2)\nprint(s.engine_report()['threads'])\n"],
                            capture_output=True, text=True, env=env, timeout=300)
    assert second.returncode == 0, (second.returncode, second.stderr[-2000:])
    assert second.stdout.split()[-1] == str(threads_that_run(2))
