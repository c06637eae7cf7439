"""The energy ledger's accuracy figure against the time step, for every shipped contact law.

Forty dimers (e = 0.5, d = 1, m = 1) dropped with random velocities into a box with a rough floor
and flat side walls settle for 1 time unit; every law, with and without dissipation, at
``dt = f t_c`` for f in 0.0566, 0.0283 (the default), 0.01415. Records the ledger (work of
gravity, dissipation by the dashpot and friction) and its relative residual, the run's accuracy
figure (``Simulation.energy_balance()``), and the observed order of the residual in dt.

Writes ``benchmarks/results/ledger.json``. Run: ``python benchmarks/ledger.py`` (about 30 s).
"""

from __future__ import annotations

import json
import math
import sys
import time
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE.parent))

from granular import (Dimer, FlatWall, GallasSokolowski, HertzMindlin, LinearSpringDashpot,  # noqa: E402
                      RoughWall, Simulation)
from granular.contact_laws import RollingResistance  # noqa: E402
from granular.io import git_commit  # noqa: E402

LAWS = {
    "linear-spring-dashpot": lambda: LinearSpringDashpot(stiffness=2e4, damping=10.0, friction=0.4),
    "gallas-sokolowski": lambda: GallasSokolowski(young=2e4, dissipation=30.0, shear_dissipation=30.0, friction=0.4),
    "hertz-mindlin": lambda: HertzMindlin(stiffness=1e5, damping=5.0, friction=0.4),
    "rolling-resistance": lambda: RollingResistance(LinearSpringDashpot(stiffness=2e4, damping=10.0, friction=0.4), 0.05),
    "elastic, frictionless": lambda: LinearSpringDashpot(stiffness=2e4, damping=0.0, friction=0.0),
}
FRACTIONS = (0.0566, 0.0283, 0.01415)


def box(law, dt_fraction, n=40, seed=0, until=1.0):
    rng = np.random.default_rng(seed)
    walls = [RoughWall((-0.5, 0.0), (8.5, 0.0), diameter=0.5, spacing=0.5, name="floor"),
             FlatWall((0.0, -0.5), (0.0, 30.0), name="left"), FlatWall((8.0, -0.5), (8.0, 30.0), name="right")]
    sim = Simulation(law=law, walls=walls, dt_fraction=dt_fraction)
    k = np.arange(n)
    sim.add_grains(Dimer(elongation=0.5, diameter=1.0, mass=1.0),
                   np.column_stack([1.0 + 1.9 * (k % 4), 1.0 + 1.6 * (k // 4)]),
                   angles=rng.uniform(0, np.pi, n), velocities=rng.normal(0, 0.5, (n, 2)))
    sim.run(until=until)
    return sim.energy_balance()


def main() -> int:
    t0 = time.perf_counter()
    out = {"about": __doc__.split("\n")[0], "command": "python benchmarks/ledger.py", "git_commit": git_commit(),
           "time": time.strftime("%Y-%m-%dT%H:%M:%S"), "fractions": list(FRACTIONS), "laws": {}}
    for name, make in LAWS.items():
        rows = [box(make(), f) for f in FRACTIONS]
        err = [r["relative_error"] for r in rows]
        order = math.log(err[0] / err[-1]) / math.log(FRACTIONS[0] / FRACTIONS[-1]) if err[-1] > 0 else None
        out["laws"][name] = {"balances": rows, "relative_error": err, "observed_order": order}
        print(f"{name:>24}: relative error " + ", ".join(f"{e:.2e}" for e in err)
              + f" at dt/t_c = {', '.join(map(str, FRACTIONS))}; order {order:.2f}; "
              f"W_g = {rows[1]['work_gravity']:.1f}, D_n = {rows[1]['dissipated_normal']:.1f}, "
              f"D_t = {rows[1]['dissipated_friction']:.1f}")
    out["elapsed_seconds"] = time.perf_counter() - t0
    path = HERE / "results" / "ledger.json"
    path.write_text(json.dumps(out, indent=1))
    print(f"wrote {path} in {out['elapsed_seconds']:.0f} s")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
