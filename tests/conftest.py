"""Shared test configuration: hypothesis profiles (``HYPOTHESIS_PROFILE=thorough`` for longer fuzzing)."""

import os

from hypothesis import HealthCheck, settings

settings.register_profile("default", max_examples=25, deadline=None,
                          suppress_health_check=[HealthCheck.too_slow])
settings.register_profile("thorough", max_examples=300, deadline=None,
                          suppress_health_check=[HealthCheck.too_slow])
settings.load_profile(os.environ.get("HYPOTHESIS_PROFILE", "default"))

# Subprocesses of the tests (``python -m granular`` in tests/test_resume.py, ...) must import the package
# under test, this checkout, also where another copy is pip-installed (a git worktree beside the clone
# that ``pip install -e`` points at): otherwise they run the other copy's code and record its commit.
_ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
os.environ["PYTHONPATH"] = os.pathsep.join([_ROOT] + [p for p in os.environ.get("PYTHONPATH", "").split(os.pathsep)
                                                      if p and p != _ROOT])


# ------------------------------------------------------------------ fuzzing counts (tests/test_fuzz.py)
#: inputs tried per fuzz target, filled by tests/test_fuzz.py; reported at the end of the session
FUZZ_COUNTS: dict[str, int] = {}


def pytest_sessionfinish(session, exitstatus):
    """Write the fuzz counts of this process to tests/.fuzz_counts.json (one file per xdist worker)."""
    if not FUZZ_COUNTS:
        return
    import json
    from pathlib import Path

    worker = os.environ.get("PYTEST_XDIST_WORKER")
    path = Path(__file__).with_name(f".fuzz_counts{'.' + worker if worker else ''}.json")
    path.write_text(json.dumps({"total": sum(FUZZ_COUNTS.values()), "per_target": dict(sorted(FUZZ_COUNTS.items()))},
                               indent=1) + "\n")


def pytest_terminal_summary(terminalreporter, exitstatus, config):
    """Print how many inputs the fuzz tests tried (see tests/test_fuzz.py)."""
    if not FUZZ_COUNTS:
        return
    total = sum(FUZZ_COUNTS.values())
    terminalreporter.write_sep("-", f"fuzzing: {total} inputs tried (tests/.fuzz_counts.json)")
    terminalreporter.write_line(", ".join(f"{k} {v}" for k, v in sorted(FUZZ_COUNTS.items())))
