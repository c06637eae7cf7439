"""``granular.testing.check_protocol``: the shipped protocols pass it, and broken ones fail the right check."""

import time

import numpy as np
import pytest

from granular.protocols import Protocol, ProtocolReport, RemoveWall, RestCriterion
from granular.testing import PROTOCOL_CHECKS, check_protocol
from granular.testing.protocols import default_scene


class Run(Protocol):
    """Run a fixed number of steps; a correct protocol, and the base of the broken ones."""

    name = "run"

    def __init__(self, steps=50):
        self.n = steps

    def execute(self, sim, progress=None):
        t0, w0, s0 = sim.t, time.perf_counter(), sim.state.step
        sim.run(steps=self.n)
        if progress is not None:
            progress(self.name, sim, 0.0)
        return ProtocolReport(self.name, True, sim.t - t0, time.perf_counter() - w0, sim.state.step - s0)


class Nameless(Run):
    name = "protocol"


class Miscounts(Run):
    def execute(self, sim, progress=None):
        report = super().execute(sim, progress)
        report.steps += 1
        return report


class WrongProgress(Run):
    def execute(self, sim, progress=None):
        if progress is not None:
            progress("something-else", sim, 0.0)
        return super().execute(sim, None)


class GlobalRandom(Run):
    def execute(self, sim, progress=None):
        sim.v = sim.v + np.random.normal(0.0, 1e-3, sim.v.shape)   # the global state: not reproducible
        return super().execute(sim, progress)


class NotJson(Run):
    def execute(self, sim, progress=None):
        report = super().execute(sim, progress)
        report.data["sim"] = sim
        return report


def test_shipped_protocols_pass():
    report = check_protocol(lambda: RemoveWall("right", rest=RestCriterion(threshold=1e-2)))
    assert report.completed
    check_protocol(lambda: Run(30))


@pytest.mark.parametrize("broken, check", [(Nameless, "interface"), (Miscounts, "bookkeeping"),
                                           (WrongProgress, "progress"), (GlobalRandom, "reproducible"),
                                           (NotJson, "json")])
def test_broken_protocols_fail_the_right_check(broken, check):
    with pytest.raises(AssertionError, match=rf"check_protocol\[{check}\]"):
        check_protocol(lambda: broken(20))
    check_protocol(lambda: broken(20), skip=(check,))          # and only that one


def test_unknown_skip_and_shared_object():
    with pytest.raises(ValueError, match="unknown checks"):
        check_protocol(lambda: Run(5), skip=("nope",))
    shared = Run(5)
    with pytest.raises(AssertionError, match=r"check_protocol\[reproducible\].*same object"):
        check_protocol(lambda: shared)
    assert set(PROTOCOL_CHECKS) >= {"interface", "report", "bookkeeping", "reproducible"}
    assert default_scene().state.n_bodies == 12
