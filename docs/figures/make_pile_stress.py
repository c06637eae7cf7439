"""Regenerate ``docs/figures/pile_stress.png``: a pile's coarse-grained pressure over its floor's load profile.

    python docs/figures/make_pile_stress.py                 # well under a minute on the compiled engine
    python docs/figures/make_pile_stress.py --out /tmp/pile_stress.png

The scene (dimensionless: disk diameter d = 1, density 1, g = 1): 300 frictional dimers (mu = 0.5,
elongation 0.6 d, the paper's grains, which do not roll away) settle in a box of rough walls 20 d
wide on a rough floor 80 d long; the right wall is removed and the pile slumps into a heap against
the left wall. The figure
is :func:`granular.plotting_fields.figure_pile_stress`: the Lucy-coarse-grained pressure (width
w = 0.6 d) in units of m g / d over the floor's normal force per length in bins of 2 d. The script
prints the check of the figure: the floor carries the pile's weight less what the left wall's
friction holds (Newton's third law at rest).
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

import numpy as np

from granular import Dimer, LinearSpringDashpot, RoughWall, Simulation
from granular.analysis.wall_forces import wall_forces
from granular.plotting_fields import figure_pile_stress

HERE = Path(__file__).resolve().parent


def build(seed: int = 1, n: int = 300, width: float = 20.0) -> Simulation:
    law = LinearSpringDashpot(stiffness=2e3, damping=20.0, friction=0.5)
    walls = [RoughWall((0.0, -0.25), (80.0, -0.25), diameter=0.5, spacing=0.5, name="floor"),
             RoughWall((-0.25, 0.0), (-0.25, 40.0), diameter=0.5, spacing=0.5, name="left"),
             RoughWall((width + 0.25, 0.0), (width + 0.25, 40.0), diameter=0.5, spacing=0.5, name="right"),
             RoughWall((80.25, 0.0), (80.25, 10.0), diameter=0.5, spacing=0.5, name="end")]
    sim = Simulation(law=law, walls=walls, gravity=(0.0, -1.0))
    rng = np.random.default_rng(seed)
    per_row = int((width - 0.2) // 1.75)
    k = np.arange(n)
    pos = np.column_stack([1.0 + 1.75 * (k % per_row), 0.6 + 1.1 * (k // per_row)]) + rng.uniform(-0.03, 0.03, (n, 2))
    sim.add_grains(Dimer(elongation=0.6, diameter=1.0), pos, angles=rng.uniform(-0.1, 0.1, n))
    return sim


def settle(sim, until_still: float = 1e-8, chunk: float = 5.0, max_time: float = 300.0):
    t_end = sim.t + max_time
    while sim.t < t_end:
        sim.run(until=sim.t + chunk)
        if sim.kinetic_energy() / sim.state.mass.sum() < until_still:
            break


def main(argv=None) -> Path:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", default=str(HERE / "pile_stress.png"))
    ap.add_argument("--seed", type=int, default=1)
    args = ap.parse_args(argv)
    t0 = time.perf_counter()
    sim = build(args.seed)
    settle(sim)
    sim.remove_wall("right")
    settle(sim)
    f = wall_forces(sim)
    W = sim.state.mass.sum() * 1.0
    print(f"t = {sim.t:.1f}, weight {W:.2f}; floor normal {f['floor'].normal:.2f}, left wall's vertical force "
          f"{f['left'].force[1]:.2f}: floor + left = {f['floor'].normal - f['left'].force[1]:.2f} "
          f"(kinetic energy per mass {sim.kinetic_energy() / W:.1e})")
    extent = float(np.quantile(sim.state.q[0], 0.98)) + 3.0        # the heap, not the few grains that ran away
    figure_pile_stress(sim, args.out, width=0.6, spacing=0.15, bin_width=2.0, unit="d", xlim=(-1.0, extent),
                       title=f"{sim.state.n_bodies} dimers after the right wall was removed: pressure (Lucy, w = 0.6 d)")
    print(f"wrote {args.out} in {time.perf_counter() - t0:.0f} s")
    return Path(args.out)


if __name__ == "__main__":
    main()
