"""Regenerate ``docs/figures/pile.png``, the pile on the landing page.

    python docs/figures/make_pile.py                 # about a minute on one core
    python docs/figures/make_pile.py --out /tmp/pile.png

The paper's experiment (``granular.experiments.runs.run_repose``: the paper's law, rough walls, dimers of
elongation 0.6 sigma) on a scene of 150 grains in a box 14 sigma wide; the figure shows the pile after
the right wall was removed, with the least-squares line of the angle of repose drawn over its slope.
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt

from granular.experiments import run_repose
from granular.plotting import draw_grains
from granular.experiments.presets import PaperScene

HERE = Path(__file__).resolve().parent


def main(argv=None) -> Path:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", default=str(HERE / "pile.png"))
    ap.add_argument("--seed", type=int, default=1)
    args = ap.parse_args(argv)
    t0 = time.perf_counter()
    scene = PaperScene(n_grains=150, box_width=14.0, floor_length=60.0)
    res = run_repose(scene, seed=args.seed)
    s = scene.sigma
    snap = res["snapshots"]["pile"]
    lsq = res["angle"]["lsq"]
    floor = 0.5 * scene.wall_diameter
    x_end = max(x + r for x, r in zip(snap["x"], snap["r"])) / s
    top = max(y + r for y, r in zip(snap["y"], snap["r"])) / s

    fig, ax = plt.subplots(figsize=(8.0, 2.3))
    draw_grains(ax, snap, scale=s)
    x0, x1 = lsq["region"]
    ax.plot([x0, x1], [floor + lsq["intercept"] + lsq["slope"] * x0, floor + lsq["intercept"] + lsq["slope"] * x1],
            color="C3", lw=2, label=f"angle of repose {lsq['angle']:.1f}°")
    ax.set_xlim(-1.0, x_end + 2.0)
    ax.set_ylim(-0.6, top + 0.8)
    ax.set_axis_off()
    ax.legend(loc="upper right", frameon=False)
    ax.set_title(f"{scene.n_grains} dimers (e = {scene.elongation} σ) after the right wall was removed", fontsize=10)
    fig.tight_layout()
    out = Path(args.out)
    fig.savefig(out, dpi=110)
    print(f"angle {lsq['angle']:.2f} ± {lsq['stderr']:.2f} deg; wrote {out} in {time.perf_counter() - t0:.0f} s "
          f"({res['steps']} steps)")
    return out


if __name__ == "__main__":
    main()
