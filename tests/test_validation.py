"""Long physics validation runs (marker ``slow``). CI runs them in a reduced form; ``GRANULAR_FULL=1`` runs
them at full size (the paper's 300 grains, more seeds)."""

import os

import numpy as np
import pytest

from granular.experiments import run_repose
from granular.experiments.presets import PaperScene
from granular.testing import check_neighbor_search

FULL = os.environ.get("GRANULAR_FULL") == "1"


def test_neighbor_search_equals_brute_force():
    check_neighbor_search()


@pytest.mark.slow
def test_both_walls_removed_gives_mirror_symmetric_pile():
    """Removing both walls: left and right angles agree within their spread over seeds (the paper, p. 7).

    The test asks that the mean difference of the paired angles be within three standard errors of
    zero (a paired test), and that each side's angle is in a sane range.
    """
    scene = PaperScene() if FULL else PaperScene(n_grains=80, box_width=10.0, floor_length=60.0)
    seeds = range(1, 6) if FULL else range(1, 4)
    left, right = [], []
    for s in seeds:
        # centre the box on a long floor: both walls are interior, the floor extends both ways
        res = run_repose(scene.with_(), s, both_walls=True, keep_snapshots=False)
        left.append(res["angle"]["left"]["angle"])
        right.append(res["angle"]["right"]["angle"])
    left, right = np.array(left), np.array(right)
    diff = left - right
    sem = diff.std(ddof=1) / np.sqrt(diff.size)
    assert np.all((left > 2) & (left < 45) & (right > 2) & (right < 45))
    assert abs(diff.mean()) <= 3 * sem + 1.0, f"left {left}, right {right}"
