r"""Force-chain figures: the contact network drawn as segments, width and colour by :math:`|f_n|`.

:func:`draw_force_chains` draws a :class:`~granular.analysis.forces.ForceNetwork` on a matplotlib
``Axes`` (optionally over the grains of a snapshot, drawn faintly); :func:`figure_force_chains` is the
``forces.png`` figure of ``granular repose``: the settled box and the pile side by side, from the
result's ``force_networks`` and ``snapshots``.

Example
-------
>>> import matplotlib
>>> matplotlib.use("Agg")
>>> import matplotlib.pyplot as plt
>>> import numpy as np
>>> from granular.analysis.forces import ForceNetwork
>>> net = ForceNetwork(np.zeros(2), np.zeros(2), np.ones(2), np.array([0.0, 1.0]),
...                    np.array([1.0, 3.0]), np.zeros(2), np.array(["site", "floor"]))
>>> fig, ax = plt.subplots()
>>> lines = draw_force_chains(ax, net)
>>> len(lines.get_segments()), np.round(lines.get_linewidths(), 2).tolist()   # the stronger one is wider
(2, [1.0, 3.0])
>>> plt.close(fig)
"""

from __future__ import annotations

import numpy as np

from .errors import GranularError

__all__ = ["draw_force_chains", "figure_force_chains"]


def draw_force_chains(ax, network, *, scale: float = 1.0, force_unit: float | None = None, grains: dict | None = None,
                      cmap: str = "inferno_r", max_width: float = 4.0, vmax: float | None = None, walls: bool = True):
    r"""Draw ``network`` on ``ax``: one segment per contact, width and colour proportional to :math:`f_n`.

    Parameters
    ----------
    ax : matplotlib Axes
    network : ForceNetwork
        From :func:`~granular.analysis.forces.force_network` or :meth:`ForceNetwork.from_frame`.
    scale : float, default 1
        Divides every length (pass sigma to draw in grain diameters).
    force_unit : float, optional
        Divides every force (pass ``m g`` to read forces in grain weights); default the mean
        :math:`f_n` of the grain-grain contacts, so that a width of 1 point is an average contact.
    grains : dict, optional
        A snapshot (:func:`granular.plotting.snapshot`) drawn underneath, in light grey.
    cmap : str, default "inferno_r"
        Colour map of :math:`f_n` (light = weak, dark = strong, as in photoelastic pictures).
    max_width : float, default 4
        Line width [points] of the strongest contact drawn (``vmax``); widths are
        ``max_width * f_n / vmax``, at least 0.2.
    vmax : float, optional
        The force given ``max_width`` and the top colour (in ``force_unit``); default the
        largest :math:`f_n` (with ``force_unit`` default: ``max_width`` = that maximum /
        the mean, capped at 4).
    walls : bool, default True
        Draw the grain-wall contacts too.

    Returns
    -------
    matplotlib.collections.LineCollection
        The segments (``fig.colorbar(lines)`` adds the scale of :math:`f_n`).
    """
    from matplotlib.collections import EllipseCollection, LineCollection

    if not (np.isfinite(scale) and scale > 0):
        raise GranularError(f"draw_force_chains: scale must be a positive length, got {scale!r}; pass e.g. "
                            "scale=sigma (lengths in grain diameters) or 1")
    keep = np.ones(len(network), bool) if walls else network.grain_grain
    fn = np.abs(np.asarray(network.normal, float))[keep]
    gg = network.grain_grain[keep]
    if force_unit is None:
        ref = fn[gg] if np.any(gg) else fn
        force_unit = float(ref.mean()) if ref.size and ref.mean() > 0 else 1.0
    if not (np.isfinite(force_unit) and force_unit > 0):
        raise GranularError(f"draw_force_chains: force_unit must be a positive force, got {force_unit!r}; pass e.g. "
                            "m * g (a grain's weight) or leave it out (the mean contact force)")
    f = fn / force_unit
    top = float(vmax) if vmax is not None else (float(f.max()) if f.size else 1.0)
    top = top if top > 0 else 1.0
    width_top = max_width if vmax is not None else min(max_width, top)
    seg = np.stack([np.column_stack([network.x0[keep], network.y0[keep]]),
                    np.column_stack([network.x1[keep], network.y1[keep]])], axis=1) / scale
    if grains is not None:
        x, y = np.asarray(grains["x"]) / scale, np.asarray(grains["y"]) / scale
        d = 2.0 * np.asarray(grains["r"]) / scale
        ax.add_collection(EllipseCollection(d, d, np.zeros_like(d), units="xy", offsets=np.column_stack([x, y]),
                                            offset_transform=ax.transData, facecolors="0.93", edgecolors="0.75",
                                            linewidths=0.3))
        for w in grains.get("walls", {}).values():
            if not w.get("active", True):
                continue
            wx, wy = np.asarray(w["x"]) / scale, np.asarray(w["y"]) / scale
            wr = np.broadcast_to(np.asarray(w["r"]) / scale, wx.shape)
            if wx.size > 2 or np.all(wr > 0):
                ax.add_collection(EllipseCollection(2 * wr, 2 * wr, np.zeros_like(wr), units="xy",
                                                    offsets=np.column_stack([wx, wy]), offset_transform=ax.transData,
                                                    facecolors="0.6", edgecolors="0.45", linewidths=0.2))
    lines = LineCollection(seg, linewidths=np.clip(width_top * f / top, 0.2, width_top), cmap=cmap, capstyle="round")
    lines.set_array(f)
    lines.set_clim(0.0, top)
    ax.add_collection(lines)
    frame = _frame(seg, gg)
    if frame is not None:              # frame the grain-grain network (stray grains on the floor fall outside)
        ax.set_xlim(*frame[0])
        ax.set_ylim(*frame[1])
    ax.set_aspect("equal")
    return lines


def _frame(seg, gg):
    """The limits ``((x0, x1), (y0, y1))`` that :func:`draw_force_chains` gives segments ``seg`` (n, 2, 2)
    whose grain-grain ones are ``gg``: the grain-grain network plus 4 % of its extent (None if empty)."""
    if not seg.size:
        return None
    core = seg[gg] if np.any(gg) else seg
    lo, hi = core.reshape(-1, 2).min(axis=0), core.reshape(-1, 2).max(axis=0)
    pad = 0.04 * float(max(hi - lo)) + 1e-12
    return (lo[0] - pad, hi[0] + pad), (min(lo[1], seg[..., 1].min()) - pad, hi[1] + pad)


def figure_force_chains(res: dict, path=None):
    """The force chains of the settled box and of the pile (``forces.png`` of ``granular repose``).

    ``res`` is a result of :func:`~granular.experiments.runs.run_repose` with ``keep_snapshots`` (it has
    ``force_networks`` and ``snapshots``). Forces are in grain weights ``m g``, lengths in sigma;
    both panels share the colour scale. Returns the figure (saved to ``path`` if given).
    """
    from .analysis.forces import ForceNetwork
    from .plotting import pyplot as _plt

    nets = res.get("force_networks") or {}
    if not nets.get("pile"):
        raise GranularError("figure_force_chains: res has no force_networks (run the experiment with "
                            "keep_snapshots=True, the default)")
    plt = _plt()
    p = res["parameters"]
    sigma, weight = p["sigma"], p["mass"] * p["gravity"]
    panels = [(k, ForceNetwork.from_dict(nets[k])) for k in ("settled", "pile") if nets.get(k)]
    # one colour scale for both panels, to the 99th percentile: a few very strong contacts (a dimer wedged
    # against the floor) would otherwise wash out every chain; stronger ones get the top colour and width
    every = np.concatenate([np.abs(n.normal) for _, n in panels]) / weight if panels else np.ones(1)
    vmax = float(np.percentile(every, 99)) if every.size else 1.0
    # The figure's height follows from its panels: each is drawn to scale (equal aspect) within the
    # frame draw_force_chains gives it, side by side at one scale (widths in proportion), so the figure
    # is as tall as the tallest panel at that scale plus the titles and labels; a taller figure would
    # leave empty bands above and below the panels (constrained layout cannot stretch an equal aspect).
    widths, heights = [], []
    for k, n in panels:
        seg = np.stack([np.column_stack([n.x0, n.y0]), np.column_stack([n.x1, n.y1])], axis=1) / sigma
        frame = _frame(seg, n.grain_grain)
        (x0, x1), (y0, y1) = frame if frame is not None else ((0.0, 1.0), (0.0, 1.0))
        widths.append(max(1.0, x1 - x0))
        heights.append(max(1.0, y1 - y0))
    fig_width = 11.0
    inches = (fig_width - 2.1 - 0.35 * (len(panels) - 1)) / sum(widths)   # per sigma (colour bar, y label, gaps)
    height = inches * max(heights) + 1.25                                 # suptitle, panel titles, x label
    fig, axes = plt.subplots(1, len(panels), figsize=(fig_width, min(8.0, max(2.5, height))),
                             gridspec_kw={"width_ratios": widths}, squeeze=False, layout="constrained")
    snaps = res.get("snapshots") or {}
    lines = None
    for ax, (k, n) in zip(axes[0], panels):
        lines = draw_force_chains(ax, n, scale=sigma, force_unit=weight, grains=snaps.get(k), vmax=vmax)
        title = "settled box" if k == "settled" else "pile, wall removed"
        ax.set_title(f"{title} ({int(np.sum(n.grain_grain))} grain contacts)", fontsize=10)
        ax.set_xlabel("x / σ")
    axes[0][0].set_ylabel("y / σ")
    if lines is not None:
        fig.colorbar(lines, ax=axes[0].tolist(), shrink=0.9, aspect=15, extend="max",
                     label=r"normal force $f_n$ / (m g)")
    fig.suptitle(f"Force chains, e = {p['elongation']:.2f}σ, {p['n_grains']} grains (width and colour ∝ $f_n$)")
    if path is not None:
        fig.savefig(path, dpi=150)
        plt.close(fig)
    return fig
