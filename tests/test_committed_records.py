"""No committed JSON record carries an absolute path of the machine that made it.

A result file in the repository (a study's summary, a run's record, a benchmark's output) is read on
other machines: ``/home/ann/granular/studies/...`` means nothing there, breaks when the record is
moved, and tells where someone worked. The code that writes records stores paths relative to the
study or results directory (:func:`granular.io.relative_path`) and tracebacks relative to
``sys.path`` (:func:`granular.io.portable_traceback`). This test reads every committed ``*.json``
(``git ls-files``) and fails naming the file and the key of each string (or key) that holds

* a whole absolute POSIX path: ``/`` then at least two components (``/tmp/base``, ``/opt/x/y.json``);
* anywhere inside it, one of the usual roots of a machine's files: ``/tmp/``, ``/work/``, ``/root/``,
  ``/home/``, ``/Users/``, ``/mnt/``, ``/var/folders/``, ``/private/``, or a Windows drive (``C:\\``);
* a traceback line naming a file absolutely (``File "/...``).
"""

from __future__ import annotations

import json
import pathlib
import re
import shutil
import subprocess

import pytest

ROOT = pathlib.Path(__file__).resolve().parents[1]

WHOLE = re.compile(r"^/[\w.+-]+/\S*$")
ROOTS = re.compile(r"(?:^|[\s\"'=(,:\[])(?:/tmp/|/work/|/root/|/home/|/Users/|/mnt/|/var/folders/|/private/)"
                   r"|(?:^|[\s\"'=(,\[])[A-Za-z]:\\|File \"/")


def absolute_paths(obj, where: str = "") -> list[str]:
    """Every string (value or key) in the JSON value ``obj`` that holds an absolute path, as ``"key: value"``.

    ``where`` is the key path so far (``failed_now[0]``, ``trees.old``).

    >>> absolute_paths({"a": {"b": ["runs/x.json", "/tmp/s/x.json"]}, "n": 1.5})
    ["a.b[1]: '/tmp/s/x.json'"]
    """
    found = []
    if isinstance(obj, dict):
        for k, v in obj.items():
            key = f"{where}.{k}" if where else str(k)
            if absolute(str(k)):
                found.append(f"{key} (the key itself)")
            found += absolute_paths(v, key)
    elif isinstance(obj, list):
        for i, v in enumerate(obj):
            found += absolute_paths(v, f"{where}[{i}]")
    elif isinstance(obj, str) and absolute(obj):
        shown = obj if len(obj) <= 120 else obj[:60] + " ... " + _first_match(obj)
        found.append(f"{where or '<top>'}: {shown!r}")
    return found


def absolute(s: str) -> bool:
    """Whether the string ``s`` is or holds an absolute filesystem path (see the module's docstring)."""
    return bool(WHOLE.match(s) or ROOTS.search(s))


def _first_match(s: str) -> str:
    m = ROOTS.search(s) or WHOLE.match(s)
    return s[max(0, m.start() - 20):m.end() + 60]


def _committed_json() -> list[pathlib.Path]:
    if shutil.which("git") is None or not (ROOT / ".git").exists():
        pytest.skip("not a git checkout: the committed files are unknown")
    out = subprocess.run(["git", "ls-files", "-z", "*.json"], cwd=ROOT, capture_output=True, text=True, check=True)
    return [ROOT / p for p in out.stdout.split("\0") if p]


def test_no_committed_record_holds_an_absolute_path():
    files = _committed_json()
    assert len(files) > 100                    # (the records are there: studies, docs/data, benchmarks)
    bad = []
    for path in files:
        if not path.exists():                  # (deleted in the working tree, not yet committed)
            continue
        data = json.loads(path.read_text(encoding="utf-8"))
        bad += [f"{path.relative_to(ROOT).as_posix()}: {f}" for f in absolute_paths(data)]
    assert not bad, ("these committed records hold absolute paths of the machine that made them; record paths "
                     "relative to the study or results directory (granular.io.relative_path; tracebacks: "
                     "granular.io.portable_traceback) and rewrite the files:\n" + "\n".join(bad))


@pytest.mark.parametrize("value", [
    "/tmp/base", "/work/main/studies/x/runs/e1.000_seed10.json", "/opt/data/summary.json",
    "python benchmarks/numpy_split.py --old /tmp/base --rounds 12",
    'Traceback (most recent call last):\n  File "/srv/granular/granular/sweep.py", line 89, in run_one',
    "C:\\Users\\ann\\study\\summary.json", "see /home/ann/notes.txt", "/Users/ann/x",
])
def test_the_scan_catches_planted_absolute_paths(value):
    assert absolute_paths({"k": [value]}) and absolute_paths({value: 1}), value


@pytest.mark.parametrize("value", [
    "runs/e1.000_seed10.json", "../checkpoints/e0.600_seed1.npz", "site-steps/s", "deg/time unit",
    "1/2", "sqrt(sigma/g)", "/", "/s", 'File "granular/experiments/sweep.py", line 89',
    "python benchmarks/numpy_split.py --old <a worktree of ba26d18> --rounds 12", "kg/m^3 / (m/s)",
])
def test_the_scan_passes_relative_paths_and_units(value):
    assert absolute_paths({"k": [value]}) == [], value
