"""Doctest collection: modules whose optional packages are absent are not collected (``pip install -e ".[test]"``
installs them; see pyproject.toml's ``io`` extra)."""

import importlib.util

collect_ignore = []
if importlib.util.find_spec("gsd") is None:
    collect_ignore.append("granular/trajectory.py")
if importlib.util.find_spec("freud") is None:
    collect_ignore.append("granular/analysis/order.py")

# The old flat modules of the paper's experiment are aliases of granular.experiments.* (the same module
# objects): their doctests are collected there, not twice.
collect_ignore += [f"granular/{name}.py" for name in ("presets", "sweep", "study", "config", "cli")]
