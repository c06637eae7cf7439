"""Small I/O helpers: atomic JSON and text writes (a crash never leaves a half-written result), provenance.

This module sits at the bottom of the layers (it imports nothing of ``granular`` but
:mod:`granular.errors`), so that every layer may use it. GSD trajectories are written by
:class:`granular.trajectory.TrajectoryWriter` and read by :func:`granular.trajectory.read_trajectory`
(``pip install "granular[io]"``), one layer up.
"""

from __future__ import annotations

import json
import math
import os
import stat
import tempfile
from pathlib import Path

import numpy as np

__all__ = ["write_text_atomic", "write_json_atomic", "current_umask", "read_json", "to_jsonable", "git_commit",
           "environment", "relative_path", "portable_traceback", "portable_command"]


def environment() -> dict:
    """Where a result was computed: host name, Python, NumPy and SciPy versions, platform (for provenance).

    Example
    -------
    >>> sorted(environment())
    ['hostname', 'numpy', 'platform', 'python', 'scipy']
    """
    import platform
    import socket
    import sys

    import scipy

    return {"hostname": socket.gethostname(), "python": sys.version.split()[0], "numpy": np.__version__,
            "scipy": scipy.__version__, "platform": platform.platform()}


def git_commit(path=None) -> str | None:
    """Short hash of the git commit of the checkout holding ``path`` (default: this package), or None.

    The hash gets a ``+dirty`` suffix when tracked files differ from that commit, so a result made
    with uncommitted code says so (untracked files, such as result directories, do not count).
    """
    import subprocess

    where = Path(path) if path is not None else Path(__file__).resolve().parent
    try:
        out = subprocess.run(["git", "rev-parse", "--short", "HEAD"], cwd=where, capture_output=True, text=True,
                             timeout=10)
        head = out.stdout.strip() or None
        if head is None:
            return None
        st = subprocess.run(["git", "status", "--porcelain", "--untracked-files=no"], cwd=where,
                            capture_output=True, text=True, timeout=10)
        return head + "+dirty" if st.returncode == 0 and st.stdout.strip() else head
    except (OSError, subprocess.SubprocessError):
        return None


def relative_path(path, base) -> str:
    """``path`` as a record should hold it: relative to ``base`` (a study's or results directory), POSIX form.

    A committed result must not carry the absolute paths of the machine that made it (``/home/ann/...``
    means nothing on a clone, and tells where someone worked). Both are made absolute first, so a
    relative ``path`` is read from the current directory; a path outside ``base`` is given from it
    with ``..`` (e.g. ``../other/x.json``), or by its name alone when there is no relative route
    (another drive on Windows).

    Example
    -------
    >>> relative_path("/data/study/readings/paper/runs/e0.600_seed1.json", "/data/study")
    'readings/paper/runs/e0.600_seed1.json'
    >>> relative_path("/data/other/x.json", "/data/study")
    '../other/x.json'
    """
    p, b = os.path.abspath(os.fspath(path)), os.path.abspath(os.fspath(base))
    try:
        return Path(os.path.relpath(p, b)).as_posix()
    except ValueError:                                   # another drive (Windows): no relative route
        return Path(p).name


def portable_command(words, root=None) -> str:
    """A command line (a list of its words) as a committed record should hold it, joined with spaces.

    A benchmark records the command that made its numbers, but its arguments may name this machine's
    directories (``--out /tmp/runs/x.json``, ``--old /home/ann/base``). Each word that is an absolute
    path (or an option ``--name=/abs/path``) is rewritten: relative to ``root`` (default: the current
    directory, normally the repository) when inside it; as ``<tmp>/...`` when under the system's
    temporary directory (``tempfile.gettempdir()``); else as ``<...>/name``. Other words are kept.

    Example
    -------
    >>> import os, tempfile
    >>> tmp = tempfile.gettempdir()
    >>> portable_command(["--sizes", "4000", "--out", os.path.join(tmp, "runs", "x.json"), "--figure=/a/b/c.png"],
    ...                  root="/repo")
    '--sizes 4000 --out <tmp>/runs/x.json --figure=<...>/c.png'
    >>> portable_command(["--out", "/repo/benchmarks/results/t.json"], root="/repo")
    '--out benchmarks/results/t.json'
    """
    import tempfile

    root = os.path.abspath(os.fspath(root)) if root is not None else os.getcwd()
    tmp = os.path.realpath(tempfile.gettempdir())

    def under(p, d):
        return p == d or p.startswith(d.rstrip(os.sep) + os.sep)

    def local(word: str) -> str:
        if not os.path.isabs(word):
            return word
        p = os.path.abspath(word)
        for d, label in ((root, None), (tmp, "<tmp>"), (os.path.realpath(root), None)):
            if under(p, d) or under(os.path.realpath(p), d):
                rel = Path(os.path.relpath(os.path.realpath(p) if not under(p, d) else p, d)).as_posix()
                return rel if label is None else f"{label}/{rel}"
        return f"<...>/{os.path.basename(p)}"

    out = []
    for w in (str(x) for x in words):
        if w.startswith("--") and "=" in w:
            name, _, value = w.partition("=")
            out.append(f"{name}={local(value)}")
        else:
            out.append(local(w))
    return " ".join(out)


def portable_traceback(text: str | None = None) -> str:
    r"""A traceback (default: of the exception being handled) without this machine's directories.

    Each ``File "..."`` of ``traceback.format_exc()`` names a source file by its absolute path
    (``/home/ann/granular/granular/sweep.py``); a failed run's record keeps the traceback, so the file
    names are made relative to the directory on ``sys.path`` that holds them (the checkout of
    ``granular``, or ``site-packages`` for NumPy, Numba, ...): ``File "granular/experiments/sweep.py"``,
    ``File "numba/core/dispatcher.py"``. A file under no such directory keeps its name alone, inside
    ``<...>/``. The line numbers and the code lines stay as they are.

    Example
    -------
    >>> import granular, os
    >>> root = os.path.dirname(os.path.dirname(os.path.abspath(granular.__file__)))
    >>> tb = f'Traceback (most recent call last):\n  File "{root}/granular/io.py", line 1, in f\n'
    >>> print(portable_traceback(tb).splitlines()[1])
      File "granular/io.py", line 1, in f
    >>> print(portable_traceback('  File "/nowhere/at/all/x.py", line 3'))
      File "<...>/x.py", line 3
    """
    import re
    import sys
    import traceback

    if text is None:
        text = traceback.format_exc()
    roots = {os.path.dirname(os.path.dirname(os.path.abspath(__file__)))}     # (the directory holding granular/)
    roots |= {os.path.abspath(p) for p in sys.path if p and os.path.isabs(p)}
    roots = sorted(roots, key=len, reverse=True)         # the deepest directory holding the file wins

    def local(m):
        name = m.group(2)
        if not os.path.isabs(name):
            return m.group(0)
        for r in roots:
            if name.startswith(r.rstrip(os.sep) + os.sep):
                return f'{m.group(1)}"{Path(os.path.relpath(name, r)).as_posix()}"'
        return f'{m.group(1)}"<...>/{os.path.basename(name)}"'

    return re.sub(r'(File )"([^"]+)"', local, text)


def to_jsonable(obj):
    """Convert NumPy scalars/arrays and non-finite floats (to None) recursively."""
    if isinstance(obj, dict):
        return {str(k): to_jsonable(v) for k, v in obj.items() if not str(k).startswith("_")}
    if isinstance(obj, (list, tuple)):
        return [to_jsonable(v) for v in obj]
    if isinstance(obj, np.ndarray):
        return to_jsonable(obj.tolist())
    if isinstance(obj, (np.integer,)):
        return int(obj)
    if isinstance(obj, (float, np.floating)):
        f = float(obj)
        return f if math.isfinite(f) else None
    if isinstance(obj, (np.bool_,)):
        return bool(obj)
    return obj


def current_umask() -> int:
    """The process's file-creation mask (e.g. ``0o022``), read without changing it where the system allows.

    On Linux it is read from ``/proc/self/status``; elsewhere it is read by setting and restoring it
    (:func:`os.umask` has no read-only form).

    Example
    -------
    >>> 0 <= current_umask() <= 0o777
    True
    """
    try:
        with open("/proc/self/status", encoding="ascii") as fh:
            for line in fh:
                if line.startswith("Umask:"):
                    return int(line.split()[1], 8)
    except (OSError, ValueError, IndexError):
        pass
    mask = os.umask(0o022)
    os.umask(mask)
    return mask


def write_text_atomic(path, text: str) -> Path:
    """Write ``text`` to ``path`` via a temporary file in the same directory, flushed to disk, then
    :func:`os.replace` (atomic on POSIX): a crash leaves the old file or the new one, never half of one.

    The file gets the permissions any other tool would give it: those of the file it replaces, or for a
    new file ``0o666`` less the umask (``-rw-r--r--`` with the usual umask 022), not the ``0o600`` of
    the temporary file it was written to.

    Example
    -------
    >>> import tempfile, pathlib, stat
    >>> p = write_text_atomic(pathlib.Path(tempfile.mkdtemp()) / "a" / "note.txt", "done\\n")
    >>> p.read_text()
    'done\\n'
    >>> stat.S_IMODE(p.stat().st_mode) == 0o666 & ~current_umask()
    True
    """
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    try:
        mode = stat.S_IMODE(path.stat().st_mode)
    except OSError:
        mode = 0o666 & ~current_umask()
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", dir=path.parent)
    try:
        if hasattr(os, "fchmod"):           # POSIX; on Windows the mode bits mean little
            os.fchmod(fd, mode)
        with os.fdopen(fd, "w", encoding="utf-8") as fh:
            fh.write(text)
            fh.flush()
            os.fsync(fh.fileno())
        os.replace(tmp, path)
    except BaseException:
        if os.path.exists(tmp):
            os.unlink(tmp)
        raise
    return path


def write_json_atomic(path, obj) -> Path:
    """Write ``obj`` as JSON to ``path`` atomically (:func:`write_text_atomic`); NaN and inf become null.

    Example
    -------
    >>> import tempfile, pathlib
    >>> p = pathlib.Path(tempfile.mkdtemp()) / "r.json"
    >>> _ = write_json_atomic(p, {"angle": np.float64(21.5), "bad": float("nan")})
    >>> read_json(p)
    {'angle': 21.5, 'bad': None}
    """
    return write_text_atomic(path, json.dumps(to_jsonable(obj), indent=1))


def read_json(path):
    """Read a JSON file."""
    with open(path) as fh:
        return json.load(fh)

