"""Draw ``docs/figures/pipeline.png``: the pipeline of one time step (docs/concepts/reference-step.md).

Run ``python docs/figures/make_pipeline.py`` from the repository root (matplotlib only, a second or two).
The names on the boxes and arrows are the functions and arrays of :mod:`granular.engine.reference`,
:mod:`granular.engine.base`, :mod:`granular.contacts` and the run loop of :mod:`granular.simulation`;
the Mermaid version of the same diagram is on the page, under "Diagram source".
"""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
from matplotlib.patches import FancyArrowPatch, FancyBboxPatch  # noqa: E402

OUT = Path(__file__).resolve().parent / "pipeline.png"

# colours: the run loop, the force evaluation, the data exchanged, the plug-ins, the engines
LOOP, STAGE, DATA, PLUGIN, ENGINE = "#dbe8f6", "#fde9c8", "#e4f2e1", "#eee4f3", "#f3f3f3"
EDGE = "#444444"
FS = 1.1                  # all font sizes are multiplied by this (legible at page width)
GREEN, RED, PURPLE = "#2e7d32", "#b71c1c", "#6a1b9a"


def box(ax, x, y, w, h, text, color, size=10.5, weight="normal", mono=False, align="center"):
    """A rounded box with its lower-left corner at (x, y); returns its centre and half sizes."""
    ax.add_patch(FancyBboxPatch((x, y), w, h, boxstyle="round,pad=0.02,rounding_size=0.08",
                                fc=color, ec=EDGE, lw=1.0))
    tx = x + w / 2 if align == "center" else x + 0.1
    ax.text(tx, y + h / 2, text, ha=align, va="center", fontsize=size * FS, weight=weight,
            family="monospace" if mono else "sans-serif", linespacing=1.35)
    return (x, y, w, h)


def arrow(ax, p, q, label=None, lx=0.0, ly=0.0, style="-|>", color=EDGE, rad=0.0, ls="-", size=9.5,
          ha="left", mono=True):
    ax.add_patch(FancyArrowPatch(p, q, arrowstyle=style, mutation_scale=13, lw=1.2, color=color,
                                 connectionstyle=f"arc3,rad={rad}", linestyle=ls, shrinkA=2, shrinkB=2))
    if label:
        mx, my = (p[0] + q[0]) / 2 + lx, (p[1] + q[1]) / 2 + ly
        ax.text(mx, my, label, ha=ha, va="center", fontsize=size * FS, color="#222222",
                family="monospace" if mono else "sans-serif", linespacing=1.3)


def polyline(ax, pts, color, ls="-", lw=1.2):
    """A path through ``pts`` with an arrow head at the last point."""
    xs, ys = zip(*pts)
    ax.plot(xs[:-1], ys[:-1], color=color, ls=ls, lw=lw)
    ax.add_patch(FancyArrowPatch(pts[-2], pts[-1], arrowstyle="-|>", mutation_scale=13, lw=lw, color=color,
                                 linestyle=ls, shrinkA=0, shrinkB=1))


def main() -> Path:
    W, H = 10.0, 12.4
    fig = plt.figure(figsize=(W, H))
    ax = fig.add_axes([0, 0, 1, 1])
    ax.set_xlim(0, W)
    ax.set_ylim(0, H)
    ax.axis("off")

    # ------------------------------------------------------------------ the engines, one interface
    box(ax, 0.2, 11.6, 9.6, 0.62,
        "Simulation.run(steps)  →  EngineChoice.choose(sim):  auto | reference | numpy | compiled", ENGINE, size=11, weight="bold")
    engines = [
        (0.2, "reference  ·  ReferenceRun", "stages 1–6 below in plain NumPy,\nevery plug-in through its contract"),
        (3.45, "numpy  ·  NumpyEngine", "the same stages, vectorised over\nthe rows of a Verlet neighbour list"),
        (6.7, "compiled  ·  CompiledEngine", "the whole loop in Numba kernels,\nmany steps per call"),
    ]
    for x, title, text in engines:
        box(ax, x, 10.2, 3.1, 1.05, "", ENGINE)
        ax.text(x + 1.55, 10.97, title, ha="center", va="center", fontsize=10.5 * FS, weight="bold")
        ax.text(x + 1.55, 10.55, text, ha="center", va="center", fontsize=9.5 * FS, linespacing=1.3)
        arrow(ax, (x + 1.55, 11.6), (x + 1.55, 11.25))
    ax.text(5.0, 9.92, "reference, numpy: the loop below calls stepper.forces(q, v, t), commit(), ledger_powers();"
            "  compiled: the same, in kernels", ha="center", va="center", fontsize=9.5 * FS,
            style="italic")

    # ------------------------------------------------------------------ the run loop (left)
    lx, lw = 0.35, 2.5
    ax.text(lx + lw / 2, 9.42, "run loop, one step", ha="center", fontsize=11 * FS, weight="bold")
    box(ax, lx, 8.5, lw, 0.65, "for k in range(steps):\n(re-prepare if the scene changed)", LOOP, size=9)
    box(ax, lx, 7.45, lw, 0.65, "integrator.step(sim, dt)\ncalls back for forces", LOOP, size=9.5, mono=True)
    box(ax, lx, 2.9, lw, 0.7, "stepper.commit()\npending → committed", LOOP, size=9.5, mono=True)
    box(ax, lx, 1.85, lw, 0.75, "ledger.accumulate(dt,\n stepper.ledger_powers())\n(set_powers of the sets)",
        LOOP, size=8.8, mono=True)
    box(ax, lx, 1.0, lw, 0.6, "monitor.check(sim)\nevery check_every steps", LOOP, size=9)
    box(ax, lx, 0.1, lw, 0.65, "checkpoint, observers obs(sim)\n(observers only read)",
        LOOP, size=8.6)
    c = lx + lw / 2
    arrow(ax, (c, 8.5), (c, 8.1))
    arrow(ax, (c, 2.9), (c, 2.6))
    arrow(ax, (c, 1.85), (c, 1.6))
    arrow(ax, (c, 1.0), (c, 0.75))
    polyline(ax, [(lx, 0.42), (0.1, 0.42), (0.1, 8.82), (lx, 8.82)], "#888888", ls="--", lw=1.0)
    ax.text(0.17, 1.9, "next step", rotation=90, ha="center", va="center", fontsize=8.5 * FS, color="#666666")

    # contact memory, between the integration and the commit
    box(ax, 0.55, 5.35, 2.3, 1.05, "committed ContactMemory\nkind → (keys (m,) int64,\n"
        "        history (k, m))", DATA, size=9, mono=True)
    box(ax, 0.55, 4.0, 2.3, 0.8, "pending ReferenceStep\n.memory, .sets", DATA, size=9, mono=True)
    arrow(ax, (1.75, 4.0), (1.75, 3.6))
    polyline(ax, [(lx, 3.25), (0.25, 3.25), (0.25, 5.87), (0.55, 5.87)], GREEN)

    # ------------------------------------------------------------------ the force evaluation (middle)
    mx, mw = 3.75, 3.3
    cx = mx + mw / 2
    ax.text(cx, 9.42, "one force evaluation", ha="center", fontsize=11 * FS, weight="bold")
    box(ax, mx, 7.45, mw, 0.7, "sim.acceleration(q, v, t)\n→ stepper.forces(q, v, t)", STAGE, size=10, mono=True)
    arrow(ax, (lx + lw, 7.95), (mx, 7.95), "q, v, t", lx=-0.28, ly=0.14, size=9.5)
    arrow(ax, (mx, 7.62), (lx + lw, 7.62), "a\n(3, n_bodies)", lx=-0.4, ly=-0.32, size=9, color=RED)
    box(ax, mx, 6.45, mw, 0.55, "1  site_positions(state, q)", STAGE, size=10, mono=True)
    box(ax, mx, 5.45, 2.45, 0.55, "2  touching_site_pairs\n   (k-d tree, every call)", STAGE, size=9.5, mono=True)
    box(ax, mx, 4.3, 1.6, 0.7, "3  site_contacts\n   of (i, j)", STAGE, size=9.5, mono=True)
    box(ax, mx + 1.7, 4.3, 1.6, 0.7, "4  wall_contacts\n   per wall", STAGE, size=9.5, mono=True)
    box(ax, mx, 3.2, mw, 0.6, "5  law.evaluate(c, dt)", STAGE, size=10, mono=True)
    box(ax, mx, 2.15, mw, 0.6, "6  scatter_forces(F, c, f)", STAGE, size=10, mono=True)
    box(ax, mx, 0.95, mw, 0.75, "acceleration returns\na = F / (m, m, I) + g\n(0 for fixed bodies)", STAGE,
        size=9.5, mono=True)
    arrow(ax, (cx - 0.6, 7.45), (cx - 0.6, 7.0), "q (3, n_bodies)", lx=0.08)
    arrow(ax, (mx + 0.8, 6.45), (mx + 0.8, 6.0), "x, y (n_sites,)", lx=0.08)
    arrow(ax, (mx + 2.9, 6.45), (mx + 2.9, 5.0), "x, y", lx=0.08, ly=0.2)
    arrow(ax, (mx + 0.8, 5.45), (mx + 0.8, 5.0), "i, j (m,)", lx=0.08)
    arrow(ax, (mx + 0.8, 4.3), (mx + 0.8, 3.8), "Contacts", lx=0.08)
    arrow(ax, (mx + 2.5, 4.3), (mx + 2.5, 3.8), "Contacts,\nkeys", lx=0.08)
    arrow(ax, (cx, 3.2), (cx, 2.75), "ContactForces", lx=0.08)
    arrow(ax, (cx, 2.15), (cx, 1.7), "F (3, n_bodies)", lx=0.08)
    # memory in and out of the evaluation
    arrow(ax, (2.85, 5.6), (mx, 4.75), "memory\n[kind]", lx=0.05, ly=-0.32, color=GREEN, size=8.5, ha="center")
    arrow(ax, (mx, 3.45), (2.85, 4.25), "f.history,\nkeys", lx=0.0, ly=-0.38, color=GREEN, size=8.5, ha="center")

    # ------------------------------------------------------------------ the plug-ins and hooks (right)
    rx, rw = 7.4, 2.45
    ax.text(rx + rw / 2, 9.42, "plug-ins and hooks", ha="center", fontsize=11 * FS, weight="bold")
    box(ax, rx, 5.95, rw, 1.55, "State  (to stages 1–4)\nq, v (3, n_bodies), t,\nsite_body, site_offset,\n"
        "site_radius, site_material,\nmass, fixed", PLUGIN, size=9)
    box(ax, rx, 4.25, rw, 0.95, "Wall\ncandidates, geometry,\nvelocity_at, omega", PLUGIN, size=9)
    box(ax, rx, 3.0, rw, 1.0, "ContactLaw\nnormal_force,\ntangential_force,\nrolling_torque", PLUGIN, size=9)
    box(ax, rx, 1.75, rw, 1.0, "monitor.record_overlap\nmax δ / min(r_i, r_j)\nof the sets (steps that\n"
        "are checked)", PLUGIN, size=9)
    arrow(ax, (rx, 6.72), (mx + mw, 6.72))
    arrow(ax, (rx, 4.65), (mx + mw, 4.65))
    arrow(ax, (rx, 3.5), (mx + mw, 3.5))
    arrow(ax, (mx + mw, 2.45), (rx, 2.25), color=PURPLE, ls="--")

    fig.savefig(OUT, dpi=110)
    plt.close(fig)
    return OUT


if __name__ == "__main__":
    print(main())
