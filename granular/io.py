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
           "environment"]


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

