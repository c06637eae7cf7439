"""Draw ``docs/figures/event_loop.png``: the engine contract and the one event loop (docs/concepts/engines.md).

Run ``python docs/figures/make_event_loop.py`` from the repository root (matplotlib only, a second or two).
The left column is the loop of :meth:`granular.Simulation.run` (``granular/simulation.py``, between its
``run-loop`` markers), in its order; the right column is the contract of :class:`granular.engine.base.Engine`
that the loop calls (top) and that users and the checks call (below), and the committed state of
:mod:`granular.engine.committed` that every engine reads and writes through it. The Mermaid version of the
loop is on the page, under "Diagram source". The boxes and arrows are drawn with the helpers of
``make_pipeline.py`` (the pipeline figure of docs/concepts/reference-step.md), so both figures look alike.
"""

from __future__ import annotations

import sys
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402

sys.path.insert(0, str(Path(__file__).resolve().parent))
from make_pipeline import DATA, ENGINE, FS, GREEN, LOOP, PLUGIN, arrow, box, polyline  # noqa: E402

OUT = Path(__file__).resolve().parent / "event_loop.png"

#: the loop's boxes, top down: (text, height, the contract method it calls or None)
LOOP_BOXES = [
    ("engine = EngineChoice.choose(sim)\n(auto warns once when it falls back)", 0.62, "unsupported"),
    ("engine.prepare(sim)", 0.45, "prepare"),
    ("n = steps to the next event: the end, an observer,\na checkpoint, a source / sink, check_every*,\n"
     "engine.steps_to_event(sim), a progress update", 0.9, "steps_to_event"),
    ("report = engine.advance(sim, n, final=...)\nq, v, t integrated in place; nothing else written", 0.62,
     "advance"),
    ("book the report: step, evaluations, builds,\nmonitor overlaps, ledger integrals;\n"
     "sim.committed.commit(engine, report.memory)", 0.9, None),
    ("divergence check: if the report flagged a step,\nor at check_every* (raises SimulationDiverged)", 0.62,
     None),
    ("engine.at_event(sim) when its own event is due\n(the compiled engine's re-sort)", 0.62, "at_event"),
    ("sources and sinks add / remove grains;\nthen engine.resume(sim)", 0.62, "resume"),
    ("checkpoint every checkpoint_every steps\n(atomic; a diverged state is never saved)", 0.62, None),
    ("observers obs(sim); then engine.resume(sim)\n(an observer may change the scene)", 0.62, "resume"),
]

#: the contract, as the right column lists it: (method, what it does)
DRIVER_CALLS = [
    ("unsupported(sim)", "why it cannot run the scene ([] = it can)"),
    ("prepare(sim)", "lists, per-run constants, memory in"),
    ("steps_to_event(sim)", "steps to its own next event, or None"),
    ("advance(sim, n, final)", "up to n steps → AdvanceReport"),
    ("at_event(sim)", "its own event (a re-sort)"),
    ("resume(sim)", "notice what observers changed"),
]
OTHER_CALLS = [
    ("forces(sim)", "(3, n_bodies) at the state, nothing advanced"),
    ("contacts(sim)", "its own touching contacts and forces"),
    ("energies(sim)", "elastic energies and the ledger's powers"),
    ("memory(sim) / load_memory", "ContactMemory out / in"),
    ("step_acceleration(...)", "inside a Python integrator's step"),
]


def main() -> Path:
    W, H = 13.4, 11.0
    fig = plt.figure(figsize=(W, H + 0.5))
    ax = fig.add_axes([0, 0, 1, 1])
    ax.set_xlim(0, W)
    ax.set_ylim(-0.5, H)
    ax.axis("off")

    # ------------------------------------------------------------------ the event loop (left)
    lx, lw = 0.55, 5.6
    c = lx + lw / 2
    ax.text(c, 10.65, "Simulation.run(steps): the one event loop, every engine", ha="center", fontsize=11.5 * FS,
            weight="bold")
    y = 10.0
    gap = 0.24
    placed = {}
    decision_y = None
    for k, (text, h, method) in enumerate(LOOP_BOXES):
        if k == 2:                                 # the loop's test before the next chunk
            y -= 0.5
            decision_y = y + 0.25
            box(ax, lx + 1.55, y, lw - 3.1, 0.42, "steps left?", ENGINE, size=10, weight="bold")
            arrow(ax, (c, y + 0.5 + 0.0), (c, y + 0.42))
            y -= gap
        y -= h
        box(ax, lx, y, lw, h, text, LOOP, size=9.2, mono=True)
        if k:
            arrow(ax, (c, y + h + gap), (c, y + h))
        placed[k] = (y, h, method)
        y -= gap
    bottom = y + gap
    # back to the test, and out of it at the end
    ytop_next = decision_y
    polyline(ax, [(lx, bottom + 0.3), (0.25, bottom + 0.3), (0.25, ytop_next), (lx + 1.55, ytop_next)],
             "#888888", ls="--", lw=1.1)
    ax.text(0.15, (bottom + ytop_next) / 2, "next chunk", rotation=90, ha="center", va="center",
            fontsize=8.8 * FS, color="#666666")
    box(ax, lx + lw - 1.25, ytop_next - 0.3, 1.25, 0.6, "close the run\n(ledger, sites)", ENGINE, size=8.6)
    arrow(ax, (lx + lw - 1.55, ytop_next), (lx + lw - 1.25, ytop_next), "no", lx=-0.08, ly=0.17, size=8.8,
          mono=False)
    ax.text(c + 0.1, ytop_next - 0.42, "yes", fontsize=8.8 * FS, va="center")
    ax.text(c, bottom - 0.25, "* check_every: only for an engine that does not check divergence itself "
            "(the reference engine);\n   the numpy and compiled engines check inside advance and return at a "
            "flagged step", ha="center", va="top", fontsize=8.2 * FS, color="#444444", style="italic")

    # ------------------------------------------------------------------ the contract (right)
    rx, rw = 6.75, 6.4
    ax.text(rx + rw / 2, 10.65, "Engine (engine/base.py): the contract", ha="center", fontsize=11.5 * FS,
            weight="bold")
    ax.text(rx + rw / 2, 10.25, "reference · numpy · compiled implement all of it", ha="center",
            fontsize=9.5 * FS, style="italic")
    row = 0.42
    top = 9.5
    box(ax, rx, top - row * len(DRIVER_CALLS) - 0.45, rw, row * len(DRIVER_CALLS) + 0.45, "", PLUGIN)
    ax.text(rx + 0.12, top - 0.2, "called by the loop", fontsize=9.5 * FS, weight="bold", va="center")
    ys = {}
    for k, (m, what) in enumerate(DRIVER_CALLS):
        yy = top - 0.45 - row * (k + 0.5)
        ax.text(rx + 0.15, yy, m, family="monospace", fontsize=9.2 * FS, va="center")
        ax.text(rx + 2.75, yy, what, fontsize=8.8 * FS, va="center")
        ys[m.split("(")[0]] = yy
    for k, (y0, h, method) in placed.items():      # the loop's calls into the contract
        if method is None or method not in ys or (method == "resume" and k != 7):
            continue
        arrow(ax, (lx + lw, y0 + h / 2), (rx, ys[method]), color="#7b5ea7", rad=0.0, style="-|>")
    top2 = top - row * len(DRIVER_CALLS) - 0.85
    box(ax, rx, top2 - row * len(OTHER_CALLS) - 0.45, rw, row * len(OTHER_CALLS) + 0.45, "", PLUGIN)
    ax.text(rx + 0.12, top2 - 0.2, "called by users and the checks (check_engine)", fontsize=9.5 * FS,
            weight="bold", va="center")
    for k, (m, what) in enumerate(OTHER_CALLS):
        yy = top2 - 0.45 - row * (k + 0.5)
        ax.text(rx + 0.15, yy, m, family="monospace", fontsize=9.2 * FS, va="center")
        ax.text(rx + 2.75, yy, what, fontsize=8.8 * FS, va="center")
    # the committed state, read and written through the contract
    cy = top2 - row * len(OTHER_CALLS) - 2.15
    box(ax, rx, cy, rw, 1.25, "sim.committed (engine/committed.py): the contact memory,\nthe masses and inverse "
        "masses, held by no engine;\nsim.ledger: its integrals, written by the loop from the report.\n"
        "Every engine reads them in prepare and hands its memory back\nin the report (or on "
        "memory(sim) when another asks).", DATA, size=8.6)
    y_book = placed[4][0] + placed[4][1] / 2
    arrow(ax, (lx + lw, y_book), (rx, cy + 0.9), "commit", lx=-0.75, ly=-0.2, color=GREEN, size=9)
    ax.text(rx + rw / 2, cy - 0.3, "the state q, v, t, step is the simulation's: advance integrates\nq, v, t in "
            "place (the integrator's history is valid only with them)", ha="center", va="top",
            fontsize=8.6 * FS, color="#444444")

    fig.savefig(OUT, dpi=110)
    plt.close(fig)
    return OUT


if __name__ == "__main__":
    print(main())
