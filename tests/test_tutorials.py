"""Every tutorial runs top to bottom in fast mode and asserts what it teaches."""

import os
import runpy
import sys
from pathlib import Path

import pytest

TUTORIALS = sorted((Path(__file__).parents[1] / "tutorials").glob("[0-9][0-9]_*.py"))


@pytest.mark.parametrize("path", TUTORIALS, ids=lambda p: p.stem)
def test_tutorial_runs(path, monkeypatch):
    monkeypatch.setenv("GRANULAR_FAST", "1")
    monkeypatch.setattr(sys, "argv", [str(path)])
    try:
        runpy.run_path(str(path), run_name="__main__")
    finally:
        import matplotlib.pyplot as plt
        plt.close("all")              # tutorials run in one process: do not keep their figures


def test_there_are_tutorials():
    assert TUTORIALS, "no tutorials found"
