"""The process-wide allocator setting (granular/_malloc.py) is opt-in: ``run()`` leaves it alone."""

import os
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]

_CHILD = """
import granular, granular._malloc as m
from granular import Simulation, Disk, FlatWall, LinearSpringDashpot
sim = Simulation(law=LinearSpringDashpot(friction=0.0), walls=[FlatWall((-9, 0), (9, 0))])
sim.add_grains(Disk(diameter=1.0, mass=1.0), [[0.0, 0.6]])
sim.run(steps=2)
print(m._DONE, sim.engine_report()["allocator_tuned"])
"""


def _child(value):
    env = dict(os.environ, PYTHONPATH=str(ROOT))
    env.pop("GRANULAR_MALLOC_TUNING", None)
    if value is not None:
        env["GRANULAR_MALLOC_TUNING"] = value
    out = subprocess.run([sys.executable, "-c", _CHILD], env=env, capture_output=True, text=True,
                         timeout=300, cwd=ROOT)
    assert out.returncode == 0, out.stderr
    return out.stdout.split()


def test_run_does_not_touch_the_allocator_by_default():
    assert _child(None) == ["None", "False"]
    assert _child("0") == ["None", "False"]


def test_env_var_opts_in():
    done, reported = _child("1")
    assert done in ("True", "False")            # attempted (False only without glibc)
    assert reported == done


def test_explicit_call_is_public_and_idempotent():
    """In a child process, so the test runner's own allocator is left alone."""
    code = ("import granular; a = granular.tune_allocator(); b = granular.tune_allocator(); "
            "print('tune_allocator' in granular.__all__, a is b, granular._malloc.allocator_tuned() == a)")
    env = dict(os.environ, PYTHONPATH=str(ROOT))
    env.pop("GRANULAR_MALLOC_TUNING", None)
    out = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True, timeout=120)
    assert out.stdout.split() == ["True", "True", "True"], out.stderr
