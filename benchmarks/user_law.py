"""A user's law at built-in speed: the same law as a ScalarLaw and as the built-in, same scene, same bits, time ratio.

The frictionless linear spring-dashpot :math:`f_n = k_n\\delta + \\gamma_n m^* v_n` written twice:

* as the built-in :class:`granular.LinearSpringDashpot` with ``friction=0``;
* as a user's :class:`granular.contact_laws.ScalarLaw` (:class:`UserSpringDashpot` below), whose
  kernel is the built-in's own arithmetic, operation for operation (so both loops must step the
  same bits).

Both run on the compiled engine the scene ``disks`` of ``lammps_scenes.py`` (``--disks`` disks in
its 32-row layer, settling from its lattice: every disk in contact from the first steps, so the law's
share of a step is the largest) or, with ``--scene pour``, its ``pour`` (dropped from a lattice,
falling and colliding), from the same initial state, for ``--steps`` steps per round. Rounds
alternate built-in / user (``--rounds`` of each, each round from the initial state, every loop
compiled or loaded from the cache before the first timed round); the report gives each one's
seconds, the ratio user / built-in of the best and of the median rounds (target <= 1.1), and
whether the final positions and velocities are bit-identical (asserted).

Before the loops were built from the laws' kernels (``granular.engine.loop_builder``) the user's
kernel was a Numba ``cfunc`` called through a pointer, never inlined: this script on that commit
(bf9b3a1, ``results/user_law_bf9b3a1.json``) measured 1.85 (best) / 1.79 (median) on ``disks``,
1.04 / 0.98 on the ``pour``, where few disks touch (``results/user_law_pour_bf9b3a1.json``).

Writes ``benchmarks/results/user_law.json``. Run::

    python benchmarks/user_law.py [--disks 4000] [--steps 8000] [--rounds 4]
"""

from __future__ import annotations

import argparse
import json
import platform
import statistics
import sys
import time
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE))
sys.path.insert(0, str(HERE.parent))

from lammps_scenes import GranularRunner, make_scene  # noqa: E402

import granular  # noqa: E402
from granular import LinearSpringDashpot  # noqa: E402
from granular.contact_laws import ScalarLaw  # noqa: E402
from granular.io import git_commit  # noqa: E402


class UserSpringDashpot(ScalarLaw):
    """The frictionless linear spring-dashpot as a user writes it: ``f_n = k_n delta + gamma_n m* v_n``."""

    name = "user-spring-dashpot"
    has_tangential = False
    history_size = 0

    def __init__(self, stiffness: float, damping: float):
        self.stiffness, self.damping = float(stiffness), float(damping)

    def parameters(self):
        """``(k_n, gamma_n)``."""
        return (self.stiffness, self.damping)

    @staticmethod
    def kernel(overlap, vn, vt, m_i, m_j, wall, r_eff, h0, h1, dt, p):
        """One contact: ``m* = m_i / (1 + m_i/m_j)``, ``f_n = m* v_n gamma_n + k_n delta``, ``f_n^diss = f_n - k_n delta``."""
        k_n, gamma_n = p
        m_eff = m_i / (1.0 + m_i / m_j)
        fn = m_eff * vn * gamma_n + k_n * overlap
        return fn, fn - k_n * overlap, 0.0 * vt, 0.0 * h0, 0.0 * h1

    def normal_energy(self, c):
        """``k_n delta^2 / 2``."""
        return 0.5 * self.stiffness * np.maximum(c.overlap, 0.0) ** 2


def build(law, n: int, seed: int, scene: str = "pour"):
    """The scene with ``law`` on the compiled engine (the energy ledger off, as in ``lammps_compare.py``)."""
    runner = GranularRunner(make_scene(scene, n, seed=seed))
    sim = runner.sim
    sim.law = law
    sim.engine = "compiled"
    return sim


def main(argv=None) -> dict:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--disks", type=int, default=4000)
    ap.add_argument("--steps", type=int, default=8000)
    ap.add_argument("--rounds", type=int, default=4)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--scene", default="disks", choices=("disks", "pour"),
                    help="disks: the 32-row layer settling from its lattice (default), "
                         "every disk in contact from the first steps; pour: dropped from a lattice")
    ap.add_argument("--out", default=str(HERE / "results" / "user_law.json"))
    a = ap.parse_args(argv)
    p = make_scene("pour", 8, seed=a.seed).params
    laws = {"builtin": lambda: LinearSpringDashpot(stiffness=p.kn, damping=p.gamma_n, friction=0.0),
            "user": lambda: UserSpringDashpot(stiffness=p.kn, damping=p.gamma_n)}
    compile_s = {}
    for name, make in laws.items():                 # compile (or load) every loop before any timed round
        t0 = time.perf_counter()
        build(make(), 64, a.seed, a.scene).run(steps=20)
        compile_s[name] = time.perf_counter() - t0
    seconds = {name: [] for name in laws}
    final = {}
    for _ in range(a.rounds):
        for name, make in laws.items():
            sim = build(make(), a.disks, a.seed, a.scene)
            t0 = time.perf_counter()
            sim.run(steps=a.steps)
            seconds[name].append(time.perf_counter() - t0)
            assert sim.engine_report()["engine"] == "compiled", sim.engine_report()["engine_reason"]
            final[name] = (sim.state.q.copy(), sim.state.v.copy(), sim.engine_report()["neighbour_builds"])
    same = bool(np.array_equal(final["builtin"][0], final["user"][0]) and
                np.array_equal(final["builtin"][1], final["user"][1]))
    best = min(seconds["user"]) / min(seconds["builtin"])
    median = statistics.median(seconds["user"]) / statistics.median(seconds["builtin"])
    import numba
    doc = {"benchmark": "user_law", "granular_version": granular.__version__, "git_commit": git_commit(),
           "numba": numba.__version__, "python": platform.python_version(), "machine": platform.machine(),
           "scene": f"{a.scene}, {a.disks} disks", "steps": a.steps, "rounds": a.rounds,
           "law": "frictionless linear spring-dashpot (k_n, gamma_n of lammps_scenes.Params)",
           "seconds": seconds, "first_run_seconds_in_this_process": compile_s,
           "ratio_user_over_builtin_best": best, "ratio_user_over_builtin_median": median,
           "bit_identical": same, "neighbour_builds": final["builtin"][2],
           "note": "rounds alternate built-in / user on a machine shared with other jobs: the ratio of the best "
                   "rounds is the measure, the median beside it"}
    Path(a.out).parent.mkdir(parents=True, exist_ok=True)
    Path(a.out).write_text(json.dumps(doc, indent=1) + "\n")
    print(f"user / built-in: best {best:.3f}, median {median:.3f}; bit-identical: {same}; "
          f"built-in {min(seconds['builtin']):.2f} s, user {min(seconds['user']):.2f} s (best of {a.rounds}); "
          f"wrote {a.out}")
    assert same, "the user's law and the built-in one stepped different bits"
    return doc


if __name__ == "__main__":
    main()
