"""Regenerate the animations of the documentation (pour, column collapse, avalanche).

    python docs/figures/make_animations.py                   # all three, into docs/figures/
    python docs/figures/make_animations.py --only avalanche  # one of them
    python docs/figures/make_animations.py --out /tmp/anim   # somewhere else

Every frame is recorded from a run of the paper's scene (``granular.experiments.presets.PaperScene``: the paper's
contact law, rough walls, dimers of elongation 0.6 sigma) on a reduced scene, with
``granular.animation.Recorder`` attached as an observer, and written with
``granular.animation.animate`` (matplotlib's PillowWriter). The whole script takes about two minutes on
one core and prints, for each GIF, the simulated time, the wall time, the number of frames and the size
(each GIF is about 1 MB). The frames depend on the engine bit for bit (granular piles are chaotic), so a
change to the engine redraws slightly different, equally valid, runs.
"""

from __future__ import annotations

import argparse
import math
import time
from pathlib import Path

import numpy as np

from granular.animation import Recorder, animate
from granular.experiments import run_repose
from granular.experiments.presets import PaperScene
from granular.protocols import Pour, RemoveWall, RestCriterion, Tilt, kinetic_energy_per_grain

HERE = Path(__file__).resolve().parent


def _grain_extent(frames, scale):
    x = np.concatenate([np.concatenate([f["x"] - f["r"], f["x"] + f["r"]]) for f in frames]) / scale
    y = np.concatenate([f["y"] + f["r"] for f in frames]) / scale
    return float(x.min()), float(x.max()), float(y.max())


def _report(name, path, frames, t_sim, tu, wall):
    print(f"{name}: {t_sim / tu:.0f} sqrt(sigma/g) simulated, {wall:.0f} s wall time, {len(frames)} frames "
          f"recorded, {path.stat().st_size / 1e6:.2f} MB -> {path}")


def pour(out: Path, seed: int = 3) -> Path:
    """80 dimers (e = 0.6 sigma) fall into a box 12 sigma wide, until at rest (at most 30 sqrt(sigma/g) recorded)."""
    w0 = time.perf_counter()
    scene = PaperScene(n_grains=80, box_width=12.0, floor_length=30.0)
    s, tu = scene.sigma, math.sqrt(scene.sigma / scene.gravity)
    rng = np.random.default_rng(seed)
    grains = scene.grains(rng)
    sim = scene.simulation(grains)
    rec = Recorder(max_frames=76).attach(sim, interval=0.4 * tu)      # at most 30 sqrt(sigma/g) of the fall
    Pour(grains, scene.pour_region(grains), rng=rng,
         rest=RestCriterion(threshold=scene.rest_threshold, max_time=scene.max_time)).execute(sim)
    top = scene.wall_height(grains) / s
    path = animate(rec.frames, out / "pour.gif", scale=s, time_unit=tu, time_label="√(σ/g)", fps=15, dpi=80,
                   xlim=(-1.0, scene.box_width + 1.0), ylim=(-1.0, top + 0.5), figsize=(3.2, 4.6), hold=15,
                   title=f"pour: {scene.n_grains} dimers, e = {scene.elongation} σ")
    _report("pour", path, rec.frames, sim.t, tu, time.perf_counter() - w0)
    return path


def column_collapse(out: Path, seed: int = 1) -> Path:
    """A column of 100 dimers 6 sigma wide (about 5 times taller than wide) collapses when its right wall goes."""
    w0 = time.perf_counter()
    scene = PaperScene(n_grains=100, box_width=6.0, floor_length=60.0)
    s, tu = scene.sigma, math.sqrt(scene.sigma / scene.gravity)
    rng = np.random.default_rng(seed)
    grains = scene.grains(rng)
    sim = scene.simulation(grains)
    rest = RestCriterion(threshold=scene.rest_threshold, max_time=scene.max_time)
    Pour(grains, scene.pour_region(grains), rng=rng, rest=rest).execute(sim)
    rec = Recorder()
    for _ in range(6):                       # a short pause on the settled column
        rec(sim)
    t_removed = sim.t
    rec.attach(sim, interval=0.3 * tu)       # the collapse itself is over in ~15 sqrt(sigma/g) ...

    def slow_down(name, sm, kappa):          # ... then the heap creeps: fewer frames
        if sm.t - t_removed > 15 * tu:
            rec.interval = 2.5 * tu

    RemoveWall("right", rest=rest).execute(sim, progress=slow_down)
    rec(sim)
    x0, x1, y1 = _grain_extent(rec.frames, s)
    path = animate(rec.frames, out / "column_collapse.gif", scale=s, time_unit=tu, t0=t_removed,
                   time_label="√(σ/g) after the wall removal", fps=12,
                   dpi=80, xlim=(-1.5, x1 + 2.0), ylim=(-1.0, y1 + 1.0), figsize=(7.0, 3.6), hold=15,
                   title=f"column collapse: {scene.n_grains} dimers, e = {scene.elongation} σ, "
                         f"{scene.box_width:g} σ wide")
    _report("column_collapse", path, rec.frames, sim.t, tu, time.perf_counter() - w0)
    return path


def avalanche(out: Path, seed: int = 1, rate: float = 0.2, after: float = 40.0) -> Path:
    """The quick scene's pile (60 dimers) tilted by turning gravity until an avalanche, then 40 more time units.

    Drawn upright (gravity down), turned about the floor's right end, as in the paper's tilting test.
    """
    w0 = time.perf_counter()
    scene = PaperScene().quick()
    res = run_repose(scene, seed, keep_snapshots=False)
    sim = res.pop("_sim")
    s, tu = scene.sigma, res["time_unit"]
    repose = res["angle"]["lsq"]["angle"]
    state = {"stage": "tilting", "t0": sim.t}

    def note(sm):
        tilt = math.degrees(math.atan2(sm.gravity[0], -sm.gravity[1]))
        return f"tilt {tilt:4.1f}°  {state['stage']}  κ = {kinetic_energy_per_grain(sm):.0e}"

    rec = Recorder(note=note, max_frames=200)
    rec(sim)
    rec.attach(sim, interval=1.0 * tu)
    report = Tilt(rate=rate, mode="gravity").execute(sim)
    state["stage"] = "avalanche" if report.completed else "no avalanche"
    sim.run(until=sim.t + after * tu)        # gravity stays at the tilt reached: watch the avalanche run
    rec(sim)
    pivot = (scene.floor_length * s, 0.0)
    path = animate(rec.frames, out / "avalanche.gif", scale=s, time_unit=tu, t0=state["t0"],
                   time_label="√(σ/g) since the tilt began", fps=12, dpi=80,
                   max_frames=80, upright=True, pivot=pivot, fit="grains", figsize=(6.4, 3.3), hold=15,
                   title=f"tilting test: angle of repose {repose:.1f}°, avalanche at a tilt of "
                         f"{report.data['tilt_angle']:.1f}°")
    _report("avalanche", path, rec.frames, sim.t - state["t0"], tu, time.perf_counter() - w0)
    return path


MAKERS = {"pour": pour, "column_collapse": column_collapse, "avalanche": avalanche}


def main(argv=None) -> None:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--only", choices=sorted(MAKERS), action="append", help="make only this one (repeatable)")
    p.add_argument("--out", type=Path, default=HERE, help="output directory (default: docs/figures)")
    args = p.parse_args(argv)
    for name in args.only or MAKERS:
        MAKERS[name](args.out)


if __name__ == "__main__":
    main()
