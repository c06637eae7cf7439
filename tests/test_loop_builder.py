"""One law, one place: the compiled loop is built from the laws' kernels, names no law, and is cached on disk.

What issue 23 asked of the compiled engine: a law's compiled physics lives in its class (its ``kernel``), the
engine builds its contact loop from the kernels of the scene (``granular.engine.loop_builder``) with no per-law
branches, codes or positional parameter packing in ``granular/engine/``, and a second process loads the loop
from the cache instead of compiling it.
"""

from __future__ import annotations

import ast
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from granular import GallasSokolowski, HertzMindlin, LinearSpringDashpot, MaterialTable, RollingResistance
from granular.contact_laws import ScalarLaw
from granular.contact_laws.base import kernel_of
from granular.contacts import Contacts
from granular.engine import numba_available
from granular.engine.loop_builder import code_key, dispatch_source, law_kinds

ROOT = Path(__file__).resolve().parents[1]
needs_numba = pytest.mark.skipif(not numba_available()[0], reason="the compiled engine needs Numba")
BUILT_IN = ("GallasSokolowski", "LinearSpringDashpot", "HertzMindlin")


def test_no_module_of_the_engine_names_a_built_in_law():
    """No ``granular/engine`` module imports or names a built-in law class or a law code (``LAW_*``,
    ``N_LAW_PARAMS``: the positional parameter slots of before)."""
    found = []
    for path in sorted((ROOT / "granular" / "engine").glob("*.py")):
        tree = ast.parse(path.read_text())
        for node in ast.walk(tree):
            names = []
            if isinstance(node, ast.ImportFrom):
                names = [a.name for a in node.names]
            elif isinstance(node, ast.Name):
                names = [node.id]
            elif isinstance(node, ast.Attribute):
                names = [node.attr]
            for n in names:
                if n in BUILT_IN or n.startswith("LAW_") or n == "N_LAW_PARAMS":
                    found.append(f"{path.relative_to(ROOT)}:{node.lineno}: {n}")
    assert not found, "per-law code in granular/engine: " + ", ".join(found)


def test_the_check_finds_a_planted_law_name(tmp_path):
    """The scan above has teeth: a module that imports a built-in law and tests a law code is caught."""
    planted = "from ..contact_laws import GallasSokolowski\nLAW_LINEAR = 1\nif type(x) is GallasSokolowski:\n    y = 1\n"
    tree = ast.parse(planted)
    hits = [n for node in ast.walk(tree) for n in
            ([a.name for a in node.names] if isinstance(node, ast.ImportFrom) else
             [node.id] if isinstance(node, ast.Name) else [])
            if n in BUILT_IN or n.startswith("LAW_")]
    assert sorted(set(hits)) == ["GallasSokolowski", "LAW_LINEAR"]


@pytest.mark.parametrize("law", [GallasSokolowski(young=1e4, dissipation=10.0, shear_dissipation=10.0),
                                 GallasSokolowski(limit_damping=True, friction=0.0),
                                 LinearSpringDashpot(stiffness=1e4, damping=20.0, friction=0.3),
                                 LinearSpringDashpot(stiffness=1e4, damping=20.0, friction=0.0, limit_damping=True),
                                 HertzMindlin(stiffness=1e5, damping=5.0, friction=0.4)],
                         ids=["paper", "paper-clipped", "linear", "linear-clipped", "hertz"])
def test_a_built_in_kernel_on_arrays_is_its_numpy_law(law):
    """The built-in kernel, broadcast over a batch (grain pairs and walls, sticking and sliding), gives the
    law's own vectorised forces and memory; the compiled kernel is checked against them by
    ``check_contact_law`` (``scalar_kernel_compiles``)."""
    rng = np.random.default_rng(4)
    n = 40
    rj = np.where(np.arange(n) % 3 == 0, np.inf, 0.5)                 # every third partner a flat wall
    c = Contacts.from_arrays(xi=np.zeros(n), yi=np.zeros(n), ri=np.full(n, 0.5), xj=rng.uniform(0.9, 0.999, n),
                             yj=np.zeros(n), rj=np.where(np.isinf(rj), 0.5, rj), mass_i=np.ones(n),
                             mass_j=np.where(np.isinf(rj), np.inf, rng.uniform(0.5, 2.0, n)),
                             vi=rng.normal(0, 1, (2, n)), history=rng.normal(0, 1e-4, (law.history_size, n)))
    f = law.evaluate(c, dt=1e-4)
    fn, fd, ft, m0, m1 = law.kernel(*law.kernel_inputs(c, 1e-4))
    assert np.allclose(fn, f.normal, rtol=1e-12, atol=1e-12 * np.abs(f.normal).max())
    assert np.allclose(ft, f.tangential, rtol=1e-12, atol=1e-12 * np.abs(f.normal).max())
    assert np.allclose(fd, law.normal_dissipative_force(c, f.normal), rtol=1e-9, atol=1e-12 * np.abs(f.normal).max())
    for r, m in enumerate((m0, m1)[:law.history_size]):
        assert np.allclose(m, f.history[r], rtol=1e-9, atol=1e-12 * max(np.abs(f.history[r]).max(), 1e-300))


def test_kinds_are_kernels_and_parameter_counts():
    """Two materials with one law class are one kind; a different class is another; a subclass that
    overrides a NumPy method has no kernel (its physics may differ)."""
    class Halved(LinearSpringDashpot):
        def normal_force(self, c):
            return 0.5 * super().normal_force(c)

    kinds = law_kinds([LinearSpringDashpot(), LinearSpringDashpot(stiffness=1.0), GallasSokolowski(), HertzMindlin()])
    assert [k.name for k in kinds] == ["LinearSpringDashpot", "GallasSokolowski", "HertzMindlin"]
    assert kernel_of(Halved()) is None and kernel_of(RollingResistance(LinearSpringDashpot(), 0.1)) is None
    src = dispatch_source(kinds, 7)
    assert src.count("if kind ==") == 2 and "(pt[0], pt[1], pt[2], pt[3], pt[4], pt[5])" in src   # GS: 6 of 7


def test_the_code_key_sees_constants_globals_and_closures():
    def make(scale):
        def kernel(x, p):
            return scale * p[0] * x
        return kernel

    def a(x, p):
        return 2.0 * x

    def b(x, p):
        return 3.0 * x

    assert code_key(make(2.0)) == code_key(make(2.0)) and code_key(make(2.0)) != code_key(make(3.0))
    assert code_key(a) != code_key(b)


class Spring(ScalarLaw):
    name = "loop-builder-spring"
    has_tangential = False

    def parameters(self):
        return (1e4,)

    @staticmethod
    def kernel(overlap, vn, vt, m_i, m_j, wall, r_eff, h0, h1, dt, p):
        return p[0] * overlap, 0.0 * vn, 0.0 * vt, h0, h1

    def normal_energy(self, c):
        return 0.5e4 * c.overlap ** 2


@needs_numba
def test_a_second_process_loads_the_loop_from_the_cache(tmp_path):
    """The first process writes the loop of a scene and Numba's machine code into ``GRANULAR_CACHE``; the
    second finds both and compiles nothing (Numba's cache hits, no misses, on the driver)."""
    code = ("import sys\nsys.path.insert(0, sys.argv[1])\n"
            "from test_loop_builder import Spring\n"
            "from granular import Simulation, Disk, FlatWall\n"
            "sim = Simulation(law=Spring(), walls=[FlatWall((-3, 0), (3, 0))], engine='compiled')\n"
            "sim.add_grains(Disk(1.0), [[0.0, 0.49], [1.0, 0.6]])\n"
            "sim.run(steps=5)\n"
            "st = sim.engine_choice.compiled.loop.run_steps.stats\n"
            "print(sum(st.cache_hits.values()), sum(st.cache_misses.values()))\n")
    env = {k: v for k, v in os.environ.items() if k != "NUMBA_CACHE_DIR"}
    env["GRANULAR_CACHE"] = str(tmp_path)
    runs = [subprocess.run([sys.executable, "-c", code, str(Path(__file__).parent)], capture_output=True, text=True,
                           env=env, cwd=ROOT, timeout=600) for _ in range(2)]
    for r in runs:
        assert r.returncode == 0, r.stderr
    first, second = (tuple(int(x) for x in r.stdout.split()[-2:]) for r in runs)
    assert first[1] >= 1                                   # compiled in the first process ...
    assert second == (1, 0)                                # ... loaded from the cache in the second
    loops = list(tmp_path.glob("granular_loop_*.py"))
    assert len(loops) == 1 and "_k0 = None" in loops[0].read_text()
    assert "Spring.kernel" in loops[0].read_text()


@needs_numba
def test_a_law_defined_in_exec_code_runs_compiled_in_every_process(tmp_path):
    """A kernel whose globals belong to no importable module (a class defined by ``exec``, as the docs'
    example runner and some notebook tools do) cannot be loaded from Numba's disk cache (its environment
    is rebuilt by importing the module by name): the loop compiles in memory instead, and a second process
    with the same cache folder runs as the first did (before the fix: ``ModuleNotFoundError``)."""
    law_src = ("import numpy as np\nfrom granular.contact_laws import ScalarLaw\n"
               "class Spring(ScalarLaw):\n    name = 'exec-spring'\n    has_tangential = False\n"
               "    def parameters(self):\n        return (1e4,)\n    @staticmethod\n"
               "    def kernel(overlap, vn, vt, m_i, m_j, wall, r_eff, h0, h1, dt, p):\n"
               "        return p[0] * overlap, 0.0 * vn, 0.0 * vt, h0, h1\n"
               "    def normal_energy(self, c):\n        return 0.5e4 * c.overlap ** 2\n")
    code = ("import sys\nns = {'__name__': 'no_such_module'}\nexec(sys.argv[1], ns)\n"
            "from granular import Simulation, Disk, FlatWall\n"
            "sim = Simulation(law=ns['Spring'](), walls=[FlatWall((-3, 0), (3, 0))], engine='compiled')\n"
            "sim.add_grains(Disk(1.0), [[0.0, 0.49], [1.0, 0.6]])\n"
            "sim.run(steps=5)\n"
            "print(repr(sim.state.q.tolist()))\n")
    env = {k: v for k, v in os.environ.items() if k != "NUMBA_CACHE_DIR"}
    env["GRANULAR_CACHE"] = str(tmp_path)
    runs = [subprocess.run([sys.executable, "-c", code, law_src], capture_output=True, text=True,
                           env=env, cwd=ROOT, timeout=600) for _ in range(2)]
    for r in runs:
        assert r.returncode == 0, r.stderr
    assert runs[0].stdout.splitlines()[-1] == runs[1].stdout.splitlines()[-1]


class Remembering(ScalarLaw):
    """No parameters at all and two memory values: a fixed spring that counts its contact's steps (h0) and
    keeps the largest overlap it reached (h1), pushing harder by that largest overlap."""

    name = "remembering"
    has_tangential = False
    history_size = 2

    @staticmethod
    def kernel(overlap, vn, vt, m_i, m_j, wall, r_eff, h0, h1, dt, p):
        peak = np.maximum(h1, overlap)
        return 1e4 * overlap + 1e3 * peak * (overlap > 0.0), 0.0 * vn, 0.0 * vt, h0 + 1.0, peak

    def normal_energy(self, c):
        return 0.5e4 * c.overlap ** 2


@needs_numba
def test_a_table_of_kernels_with_no_parameters_and_two_memories_follows_numpy():
    """Two kinds in one loop (a ScalarLaw with no parameters and two memory values, HertzMindlin with seven and
    two) beside a third (GallasSokolowski, six and none): the compiled engine follows the numpy engine, the
    memory included."""
    from granular import Disk, FlatWall, Simulation

    table = MaterialTable({(0, 0): Remembering(), (0, 1): HertzMindlin(stiffness=1e5, damping=5.0, friction=0.3),
                           (1, 1): GallasSokolowski(young=1e4, dissipation=10.0, shear_dissipation=10.0)})
    sims = []
    for engine in ("compiled", "numpy"):
        sim = Simulation(law=table, engine=engine, gravity=(0.0, -9.81), walls=[FlatWall((-6, 0), (6, 0))])
        xs = np.arange(-4.0, 4.5, 1.02)
        sim.add_grains(Disk(1.0, mass=1.0), np.column_stack([xs, np.full(xs.shape, 0.52)]))
        sim.add_grains(Disk(1.0, mass=1.0), np.column_stack([xs[:-1] + 0.51, np.full(xs.shape[0] - 1, 1.4)]))
        sim.state.site_material[::3] = 1
        sim.run(steps=400)
        sims.append(sim)
    a, b = sims
    assert a.engine_report()["engine"] == "compiled", a.engine_report()["engine_reason"]
    assert np.max(np.abs(a.state.q - b.state.q)) < 1e-10
    ma, mb = a.contact_memory(), b.contact_memory()
    for name in mb:
        keys_a, hist_a = ma[name]
        keys_b, hist_b = mb[name]
        assert np.array_equal(keys_a, keys_b)
        assert np.allclose(hist_a, hist_b, rtol=1e-9, atol=1e-12)
    counted = max(float(h[0].max()) for _, h in mb.values() if h.shape[1])
    assert counted >= 20                         # a Remembering contact counted its steps: memory carried over many steps
