"""The engine's Numba disk cache is keyed by the sources its compiled functions call (``granular.engine.numba_cache``).

Numba stamps a cached function with its own source file only, while its machine code holds the code of the
compiled functions it calls in other modules. The claim under test: a ``cache=True`` function of
``kernels``, ``parallel`` (and any engine module that calls another's compiled functions) carries a digest of
those modules' sources in its stamp, so editing a dependency makes its cache miss; and where Numba's
internals are not as expected, the function's disk cache is switched off, never left stale and never an error.
"""

import hashlib
import os
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

from granular.engine.base import numba_available

pytestmark = pytest.mark.skipif(not numba_available()[0], reason="numba is not available: nothing is cached")

ROOT = Path(__file__).resolve().parents[1]


def test_the_engine_modules_depend_on_the_modules_whose_kernels_they_call():
    from granular.engine import grid, kernels, parallel
    from granular.engine.numba_cache import cache_dependencies
    assert cache_dependencies(vars(parallel)) == ["granular.engine.grid", "granular.engine.kernels"]
    assert cache_dependencies(vars(kernels)) == ["granular.engine.grid"]
    assert cache_dependencies(vars(grid)) == []            # (it calls no other module: Numba's own stamp is enough)


def test_the_stamps_hold_a_digest_of_the_dependencies_source_files():
    from granular.engine import grid, kernels, parallel
    from granular.engine.numba_cache import dependency_digest
    h = hashlib.sha256()                                   # the digest, from the files' bytes
    for mod in (grid, kernels):                            # (sorted by name: granular.engine.grid, .kernels)
        h.update(mod.__name__.encode() + b"\0" + Path(mod.__file__).read_bytes() + b"\0")
    assert dependency_digest(["granular.engine.kernels", "granular.engine.grid"]) == h.hexdigest()
    for fn in (parallel.build_lists, parallel.seam_tables, parallel.close_and_open):
        tag, own, digest = fn._cache._cache_file._source_stamp
        assert tag == "granular-deps" and digest == h.hexdigest(), fn
        assert own                                          # (Numba's stamp of parallel.py itself, kept)
    assert set(parallel._CACHE_KEYS.values()) == {"keyed"} and "build_lists" in parallel._CACHE_KEYS
    tag, _, digest = kernels.build_lists._cache._cache_file._source_stamp
    assert tag == "granular-deps" and digest == dependency_digest(["granular.engine.grid"])
    assert grid._CACHE_KEYS == {}
    assert not isinstance(grid.serial_grid._cache._cache_file._source_stamp, tuple)   # (Numba's own, untouched)


def test_numba_laid_out_otherwise_switches_the_disk_cache_off():
    from numba.core.caching import NullCache

    from granular.engine import kernels
    from granular.engine.numba_cache import key_caches

    def f():
        return 1
    f.__module__ = "granular.engine.probe"

    class Dispatcher:                                      # a dispatcher whose cache has no _cache_file
        py_func = f
        _cache = object()

        def __call__(self):
            return 1

    fake = Dispatcher()
    assert key_caches({"__name__": "granular.engine.probe", "K": kernels, "f": fake}) == {"f": "uncached"}
    assert isinstance(fake._cache, NullCache)


def _hits_and_misses(pkg: Path, env: dict) -> tuple[int, int]:
    """In a fresh process of the copied package: compile or load ``kernels._grid`` (it calls grid.serial_grid)."""
    probe = ("import numpy as np, granular\n"
             f"assert granular.__file__.startswith({str(pkg)!r}), granular.__file__\n"
             "from granular.engine import kernels as K\n"
             "K._grid(np.zeros((3, 2)), 3, 1.0, 100)\n"
             "s = K._grid.stats\n"
             "print(sum(s.cache_hits.values()), sum(s.cache_misses.values()))\n")
    out = subprocess.run([sys.executable, "-c", probe], cwd=pkg, env=env, capture_output=True, text=True, timeout=600,
                         check=False)
    assert out.returncode == 0, out.stderr[-3000:]
    hits, misses = out.stdout.split()[-2:]
    return int(hits), int(misses)


def test_an_edited_dependency_makes_the_cached_caller_compile_again(tmp_path):
    """A copy of the package: ``kernels._grid`` compiles (a miss), then loads (a hit); after an edit of ``grid.py``
    only (kernels.py unchanged, so Numba's own stamp of it unchanged) it misses and compiles again."""
    pkg = tmp_path / "pkg"
    shutil.copytree(ROOT / "granular", pkg / "granular", ignore=shutil.ignore_patterns("__pycache__", "*.nbi", "*.nbc"))
    env = dict(os.environ, PYTHONPATH=str(pkg), NUMBA_CACHE_DIR=str(tmp_path / "numba"))
    assert _hits_and_misses(pkg, env) == (0, 1)
    assert _hits_and_misses(pkg, env) == (1, 0)
    grid = pkg / "granular" / "engine" / "grid.py"
    grid.write_text(grid.read_text() + "\n# an edit of the grid alone\n")
    assert _hits_and_misses(pkg, env) == (0, 1)
    assert _hits_and_misses(pkg, env) == (1, 0)
