"""No test asserts on a measured time, rate or speed-up.

A wall time depends on the machine and on whatever else runs on it: ``assert speedup > 1.4`` passes on
an idle laptop and fails on a shared CI runner (``0.6 < 0.14`` under load), and a test that fails for
reasons outside the code teaches everyone to ignore failures. So a benchmark's *measurement* goes to
its JSON record (``benchmarks/results/``) and its test checks the *structure*: the fields present,
finite and positive, the computation done (e.g. the two kernels a probe compares return the same bits).

Every test module is parsed (``ast``) and an ``assert`` is refused when an ordering comparison
(``<``, ``<=``, ``>``, ``>=``) or a ``pytest.approx`` equality has a *timed* operand on one side and
anything but the literal 0 on the other (``> 0`` and ``>= 0`` say "measured", not "fast"). Timed is:

* a call of a clock: ``time.perf_counter``, ``time.time``, ``time.monotonic``, ``time.process_time``,
  ``time.thread_time`` (and their ``_ns`` forms), ``timeit.timeit``/``repeat``/``default_timer``, also
  imported by name (``from time import perf_counter``);
* a name assigned, in the same function, from an expression that is timed (``t0 = perf_counter()``,
  then ``dt = perf_counter() - t0``: both timed), to a fixed point;
* a call of a benchmark function that returns a timed scalar (a function of ``benchmarks/*.py``
  whose ``return`` values are all timed and none is a dict, e.g. ``threads_compare.core_probe``);
* a subscript with a constant key naming a timing (``rec["speedup_median"]``, ``case["loop_seconds"]``,
  ``"steps_per_second"``, ``"wall_time"``, ``"elapsed"``).

A polling loop's deadline (``assert time.monotonic() < deadline``) is refused too: a loop that waits on
a subprocess ends when the subprocess does. ``ALLOWED`` names the exceptions with their reasons; keep it
empty.
"""

from __future__ import annotations

import ast
import pathlib
import re
import shutil

ROOT = pathlib.Path(__file__).resolve().parents[1]
#: planted examples, as text files (not test modules: nothing collects or scans them as tests)
DATA = pathlib.Path(__file__).resolve().parent / "data"

#: ("tests/file.py", "assert source") pairs allowed, with the reason
ALLOWED: dict[tuple[str, str], str] = {}

CLOCKS = {"perf_counter", "perf_counter_ns", "time", "time_ns", "monotonic", "monotonic_ns", "process_time",
          "process_time_ns", "thread_time", "thread_time_ns"}
TIMEIT = {"timeit", "repeat", "default_timer"}
TIMING_KEY = re.compile(r"speed_?up|seconds|per_second|steps_per_s|wall_time|elapsed|run_time", re.IGNORECASE)


class _Timing:
    """What counts as timed in one module: its clock imports and the benchmark timer functions it imports.

    ``timer_functions`` holds ``(module, function)`` pairs (:func:`timer_functions`); a call counts when it
    is ``module.function(...)`` after ``import module``, or ``function(...)`` after
    ``from module import function``.
    """

    def __init__(self, tree: ast.AST, timer_functions: frozenset[tuple[str, str]] = frozenset()):
        self.clock_names: set[str] = set()               # from time import perf_counter [as pc]
        self.timer_names: set[str] = set()               # from threads_compare import core_probe
        self.timer_attrs: set[tuple[str, str]] = set()   # import threads_compare [as tc]: ("tc", "core_probe")
        modules = {m for m, _ in timer_functions}
        for node in ast.walk(tree):
            if isinstance(node, ast.ImportFrom) and node.module in ("time", "timeit"):
                names = CLOCKS if node.module == "time" else TIMEIT
                self.clock_names |= {a.asname or a.name for a in node.names if a.name in names}
            elif isinstance(node, ast.ImportFrom) and node.module in modules:
                self.timer_names |= {a.asname or a.name for a in node.names
                                     if (node.module, a.name) in timer_functions}
            elif isinstance(node, ast.Import):
                for a in node.names:
                    self.timer_attrs |= {(a.asname or a.name, f) for m, f in timer_functions if m == a.name}

    def is_clock_call(self, node: ast.AST) -> bool:
        if not isinstance(node, ast.Call):
            return False
        f = node.func
        if isinstance(f, ast.Name):
            return f.id in self.clock_names or f.id in self.timer_names
        if isinstance(f, ast.Attribute):
            owner = f.value.id if isinstance(f.value, ast.Name) else None
            return ((owner == "time" and f.attr in CLOCKS) or (owner == "timeit" and f.attr in TIMEIT)
                    or (owner, f.attr) in self.timer_attrs)
        return False

    def timed(self, expr: ast.AST, tainted: set[str]) -> bool:
        """Whether ``expr`` holds a measured time (a clock call, a timed name, a timing key)."""
        for node in ast.walk(expr):
            if self.is_clock_call(node):
                return True
            if isinstance(node, ast.Name) and node.id in tainted:
                return True
            if (isinstance(node, ast.Subscript) and isinstance(node.slice, ast.Constant)
                    and isinstance(node.slice.value, str) and TIMING_KEY.search(node.slice.value)):
                return True
        return False

    def tainted_names(self, scope: ast.AST) -> set[str]:
        """Names assigned (anywhere in ``scope``) from a timed expression, to a fixed point."""
        tainted: set[str] = set()
        assigns = [n for n in ast.walk(scope) if isinstance(n, (ast.Assign, ast.AugAssign, ast.AnnAssign))]
        while True:
            before = len(tainted)
            for a in assigns:
                if a.value is None or not self.timed(a.value, tainted):
                    continue
                targets = a.targets if isinstance(a, ast.Assign) else [a.target]
                for t in targets:
                    tainted |= {n.id for n in ast.walk(t) if isinstance(n, ast.Name)}
            if len(tainted) == before:
                return tainted


def _is_zero(node: ast.AST) -> bool:
    return isinstance(node, ast.Constant) and not isinstance(node.value, bool) and node.value == 0


def _is_approx(node: ast.AST) -> bool:
    return (isinstance(node, ast.Call) and isinstance(node.func, (ast.Attribute, ast.Name))
            and getattr(node.func, "attr", getattr(node.func, "id", None)) == "approx")


_CONTAINERS = (ast.Dict, ast.DictComp, ast.List, ast.ListComp, ast.Tuple, ast.Set, ast.SetComp)


def _container(expr: ast.AST, fn: ast.AST) -> bool:
    """Whether ``expr`` (a returned value) is a record rather than a scalar: a dict, list or tuple display,
    a ``dict(...)``/``list(...)`` call, or a name that the function binds to one of those."""
    if isinstance(expr, _CONTAINERS):
        return True
    if isinstance(expr, ast.Call) and isinstance(expr.func, ast.Name) and expr.func.id in ("dict", "list", "tuple"):
        return True
    if isinstance(expr, ast.Name):
        return any(_container(a.value, fn) for a in ast.walk(fn) if isinstance(a, ast.Assign)
                   and any(isinstance(t, ast.Name) and t.id == expr.id for t in a.targets))
    return False


def timer_functions(paths) -> frozenset[tuple[str, str]]:
    """``(module, function)`` for each function of the modules at ``paths`` that returns a timed scalar:
    every ``return`` value timed, none a record (dict, list, tuple)."""
    out = set()
    for path in paths:
        tree = ast.parse(path.read_text(encoding="utf-8"), str(path))
        timing = _Timing(tree)
        for fn in tree.body:                               # module-level functions: what a test can import
            if not isinstance(fn, (ast.FunctionDef, ast.AsyncFunctionDef)):
                continue
            tainted = timing.tainted_names(fn)
            returns = [r.value for r in ast.walk(fn) if isinstance(r, ast.Return) and r.value is not None]
            if returns and all(timing.timed(r, tainted) and not _container(r, fn) for r in returns):
                out.add((path.stem, fn.name))
    return frozenset(out)


def timing_asserts(path: pathlib.Path, root: pathlib.Path = ROOT,
                   timers: frozenset[tuple[str, str]] = frozenset()) -> list[str]:
    """Every ``assert`` in the module at ``path`` that compares a measured time, as ``"file:line: source"``."""
    tree = ast.parse(path.read_text(encoding="utf-8"), str(path))
    timing = _Timing(tree, timers)
    rel = path.relative_to(root).as_posix()
    module_taint = timing.tainted_names(ast.Module(body=[s for s in tree.body if not isinstance(
        s, (ast.FunctionDef, ast.AsyncFunctionDef, ast.ClassDef))], type_ignores=[]))
    scopes = [n for n in ast.walk(tree) if isinstance(n, (ast.FunctionDef, ast.AsyncFunctionDef))]
    found = set()
    for scope in scopes:
        tainted = timing.tainted_names(scope) | module_taint
        for node in ast.walk(scope):
            if not isinstance(node, ast.Assert):
                continue
            for cmp in (c for c in ast.walk(node.test) if isinstance(c, ast.Compare)):
                operands = [cmp.left, *cmp.comparators]
                for op, a, b in zip(cmp.ops, operands, operands[1:]):
                    ordering = isinstance(op, (ast.Lt, ast.LtE, ast.Gt, ast.GtE))
                    approx = isinstance(op, (ast.Eq, ast.NotEq)) and (_is_approx(a) or _is_approx(b))
                    if not (ordering or approx):
                        continue
                    for x, y in ((a, b), (b, a)):
                        if timing.timed(x, tainted) and not _is_zero(y):
                            code = ast.unparse(node)
                            if (rel, code) not in ALLOWED:
                                found.add((node.lineno, f"{rel}:{node.lineno}: {code}"))
    return [f for _, f in sorted(found)]


def _benchmark_timers() -> frozenset[tuple[str, str]]:
    return timer_functions(sorted((ROOT / "benchmarks").glob("*.py")))


#: what the scan says of the asserts it refuses
REFUSAL = ("these asserts compare a measured time, rate or speed-up, which fails under load and says nothing "
           "about the code: write the measurement to the benchmark's JSON record and test its structure here "
           "(fields present, finite, the computation done):\n")


def test_no_test_asserts_on_a_measured_time():
    clocked = _benchmark_timers()
    assert ("threads_compare", "core_probe") in clocked     # (the scan sees the benchmarks' clocked functions)
    bad = [f for path in sorted((ROOT / "tests").rglob("*.py")) for f in timing_asserts(path, ROOT, clocked)]
    assert not bad, REFUSAL + "\n".join(bad)


def test_the_scan_catches_planted_timing_asserts(tmp_path):
    """The planted module (``tests/data/planted_timing_asserts.txt``, kept out of the test modules) marks
    every assert the scan must refuse with ``# refused``; the scan reports exactly those, in order."""
    bench = tmp_path / "benchmarks"
    bench.mkdir()
    shutil.copy(DATA / "planted_timer_benchmark.txt", bench / "probe.py")
    clocked = timer_functions([bench / "probe.py"])
    assert clocked == {("probe", "probe")}
    tests = tmp_path / "tests"
    tests.mkdir()
    planted = tests / "test_planted.py"
    source = (DATA / "planted_timing_asserts.txt").read_text()
    planted.write_text(source)
    want = [ln.split("# refused")[0].strip() for ln in source.splitlines() if ln.rstrip().endswith("# refused")]
    assert len(want) == 6                       # (the planted module's six refused asserts)
    codes = [f.split(": ", 1)[1] for f in timing_asserts(planted, tmp_path, clocked)]
    assert codes == [ast.unparse(ast.parse(w)) for w in want], codes
