"""The architecture, checked: no module pokes another module's privates.

A leading underscore means "mine": a module's private names (``_helper``, an object's ``_cache``) are
the part it may change without telling anyone. When one module reaches into another's privates
(``sim._numpy``, ``integrator._trusted``), the two are one module in disguise and every change breaks
the other, which is how a ``Simulation`` grows to 1 300 lines. So every module of ``granular/`` and
``benchmarks/`` is parsed (``ast``) and these are refused:

* ``x._name`` (an attribute with one leading underscore) where ``x`` is not ``self`` or ``cls``,
  unless ``_name`` is defined in the same module (a module's own classes may read each other's
  privates, e.g. a ``WallLink`` of its ``NumpyEngine``, or ``other._params`` in ``__eq__``);
* the same through ``getattr``/``hasattr``/``setattr``/``delattr`` with a constant name;
* ``from M import _name`` unless ``M`` is a sibling module of the same package (package-private
  helpers, e.g. ``granular.integrators.explicit._workspace`` for ``verlet``); and importing a private
  module (``granular._malloc``) from outside the package that holds it.

Dunder names (``__dict__``) are not private. The allowlist below names the exceptions, each with its
reason; keep it tiny. Tests (``tests/``) may look inside what they test and are not scanned.
"""

from __future__ import annotations

import ast
import pathlib
import textwrap

ROOT = pathlib.Path(__file__).resolve().parents[1]

_PHASES = ("a phase profile times the serial kernels' pieces one at a time (the grid, the acceleration), which no "
           "public entry point runs alone")

#: (module path relative to the repository, "expression") pairs that are allowed, with the reason
ALLOWED: dict[tuple[str, str], str] = {
    ("benchmarks/threads_phases.py", "K._grid"): _PHASES,
    ("benchmarks/threads_phases.py", "K._pgrid"): _PHASES,
    ("benchmarks/threads_phases.py", "K._accelerate"): _PHASES,
    ("granular/engine/numba_cache.py", "cache._cache_file"): (
        "Numba has no public way to key a function's disk cache by other files than its own; the one internal "
        "it reads (a dispatcher cache's IndexDataCacheFile) is named in the module's text, and if it moves the "
        "function's disk cache is switched off (tests/test_numba_cache.py)"),
}

ATTR_FUNCTIONS = {"getattr", "hasattr", "setattr", "delattr"}


def _is_private(name: str) -> bool:
    return name.startswith("_") and not (name.startswith("__") and name.endswith("__"))


def _defined_names(tree: ast.AST) -> set[str]:
    """Private names a module defines: functions, classes, assigned names and attributes, slots."""
    out: set[str] = set()
    for node in ast.walk(tree):
        if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef, ast.ClassDef)):
            out.add(node.name)
        elif isinstance(node, ast.Name) and isinstance(node.ctx, ast.Store):
            out.add(node.id)
        elif isinstance(node, ast.Attribute) and isinstance(node.ctx, (ast.Store, ast.Del)):
            out.add(node.attr)
        elif isinstance(node, ast.alias):
            out.add(node.asname or node.name.split(".")[-1])
        if (isinstance(node, ast.Assign) and any(isinstance(t, ast.Name) and t.id == "__slots__" for t in node.targets)
                and isinstance(node.value, (ast.Tuple, ast.List))):
            out.update(e.value for e in node.value.elts if isinstance(e, ast.Constant) and isinstance(e.value, str))
    return {n for n in out if _is_private(n)}


def _module_name(path: pathlib.Path, root: pathlib.Path) -> str:
    parts = list(path.relative_to(root).with_suffix("").parts)
    if parts[-1] == "__init__":
        parts = parts[:-1]
    return ".".join(parts)


def _resolve(module: str, node: ast.ImportFrom, is_package: bool) -> str:
    """The absolute module name of ``from <node.module> import ...`` written in ``module``."""
    if node.level == 0:
        return node.module or ""
    base = module.split(".") if is_package else module.split(".")[:-1]
    base = base[:len(base) - (node.level - 1)]
    return ".".join(base + ([node.module] if node.module else []))


def private_pokes(path: pathlib.Path, root: pathlib.Path = ROOT) -> list[str]:
    """Every place where the module at ``path`` touches another module's privates, as ``"file:line: code"``."""
    source = path.read_text(encoding="utf-8")
    tree = ast.parse(source, str(path))
    own = _defined_names(tree)
    rel = path.relative_to(root).as_posix()
    module = _module_name(path, root)
    package = module if path.name == "__init__.py" else module.rpartition(".")[0]
    found = []

    def flag(node, code):
        if (rel, code) not in ALLOWED:
            found.append(f"{rel}:{node.lineno}: {code}")

    for node in ast.walk(tree):
        if isinstance(node, ast.Attribute) and _is_private(node.attr):
            owner = node.value
            if isinstance(owner, ast.Name) and owner.id in ("self", "cls"):
                continue
            if node.attr not in own:
                flag(node, ast.unparse(node))
        elif (isinstance(node, ast.Call) and isinstance(node.func, ast.Name) and node.func.id in ATTR_FUNCTIONS
              and len(node.args) >= 2 and isinstance(node.args[1], ast.Constant)
              and isinstance(node.args[1].value, str) and _is_private(node.args[1].value)):
            owner = node.args[0]
            if isinstance(owner, ast.Name) and owner.id in ("self", "cls"):
                continue
            if node.args[1].value not in own:
                flag(node, ast.unparse(node))
        elif isinstance(node, (ast.ImportFrom, ast.Import)):
            if isinstance(node, ast.ImportFrom):
                source_module = _resolve(module, node, path.name == "__init__.py")
                targets = [(source_module, a.name) for a in node.names]
            else:
                targets = [(a.name, None) for a in node.names]
            for mod, name in targets:
                parts = mod.split(".")
                for k, part in enumerate(parts):           # a private module: only inside its package
                    holder = ".".join(parts[:k])
                    if _is_private(part) and not (package == holder or package.startswith(holder + ".")):
                        flag(node, ast.unparse(node))
                if name is not None and _is_private(name):  # a private name: only from a sibling module
                    if mod.rpartition(".")[0] != package and mod != package:
                        flag(node, ast.unparse(node))
    return sorted(found, key=lambda f: int(f.split(":")[1]))


def _modules():
    yield from sorted((ROOT / "granular").rglob("*.py"))
    yield from sorted((ROOT / "benchmarks").glob("*.py"))


def test_no_module_pokes_another_modules_privates():
    pokes = [p for path in _modules() for p in private_pokes(path)]
    assert not pokes, ("these modules reach into another module's private names; give the owner a public "
                       "method or attribute (with a docstring) and use that:\n" + "\n".join(pokes))


def test_the_check_catches_a_planted_poke(tmp_path):
    pkg = tmp_path / "granular" / "experiments"
    pkg.mkdir(parents=True)
    (tmp_path / "granular" / "__init__.py").write_text("")
    (pkg / "__init__.py").write_text("")
    bad = pkg / "bad.py"
    bad.write_text(textwrap.dedent('''
        from ..plotting import _plt
        from .._malloc import tune
        from .sibling import _helper

        class Probe:
            def __init__(self):
                self._mine = 1

            def look(self, sim, other):
                rows = sim._numpy.rows
                getattr(sim, "_stepper")
                hasattr(sim.integrator, "_trusted")
                return other._mine + self._mine + self.__dict__["x"]
        '''))
    found = private_pokes(bad, tmp_path)
    codes = [f.split(": ", 1)[1] for f in found]
    assert codes == ["from ..plotting import _plt", "sim._numpy", "getattr(sim, '_stepper')",
                     "hasattr(sim.integrator, '_trusted')"], found
    outside = tmp_path / "benchmarks"
    outside.mkdir()
    (outside / "bench.py").write_text("from granular._malloc import tune\nx = sim.numpy_engine.rows\n")
    assert [f.split(": ", 1)[1] for f in private_pokes(outside / "bench.py", tmp_path)] == \
        ["from granular._malloc import tune"]
