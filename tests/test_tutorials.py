"""Every tutorial runs top to bottom in fast mode, as a script, asserts what it teaches and saves its figures.

(``tests/test_notebooks.py`` runs each one as the notebook the site hands out, on a Jupyter kernel.)
"""

import os
import runpy
import sys
from pathlib import Path

import pytest

TUTORIALS = sorted((Path(__file__).parents[1] / "tutorials").glob("[0-9][0-9]_*.py"))
#: tutorials that need optional packages (pip install -e ".[test]" installs them)
NEEDS = {"10_force_chains_and_order": {"gsd": "gsd", "freud": "freud-analysis"}}


@pytest.mark.parametrize("path", TUTORIALS, ids=lambda p: p.stem)
def test_tutorial_runs(path, monkeypatch, tmp_path, capsys):
    for module, package in NEEDS.get(path.stem, {}).items():
        pytest.importorskip(module, reason=f"{path.name} needs {package}: pip install 'granular[io]'")
    monkeypatch.setenv("GRANULAR_FAST", "1")
    monkeypatch.delenv("GRANULAR_FIGURES", raising=False)
    monkeypatch.chdir(tmp_path)                 # figures go to figures/ next to the run: here
    monkeypatch.setattr(sys, "argv", [str(path)])
    try:
        runpy.run_path(str(path), run_name="__main__")
    finally:
        import matplotlib.pyplot as plt
        plt.close("all")              # tutorials run in one process: do not keep their figures
    saved = sorted((tmp_path / "figures").glob("*.png"))
    assert saved, f"{path.name} saved no figure in figures/ of the working directory"
    assert all(p.name.startswith(path.name[:3]) for p in saved), [p.name for p in saved]
    printed = capsys.readouterr().out
    for p in saved:
        assert f"figure saved: figures/{p.name}" in printed, f"{path.name} did not print where {p.name} went"


def test_there_are_tutorials():
    assert TUTORIALS, "no tutorials found"
