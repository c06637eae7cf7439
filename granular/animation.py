r"""Animations: record snapshots during a run with an observer, write them as a GIF.

Much of granular dynamics is motion (a pour, a collapsing column, an
avalanche), and a picture of the end state hides it. This module does two
things:

1. :class:`Recorder` is an *observer* (see :meth:`~granular.simulation.Simulation.attach`):
   attached to a simulation it stores a lightweight :func:`frame` (site positions and
   radii of the free grains, owning bodies, walls, gravity, time) every ``every``
   steps, or every ``interval`` of simulated time. It only reads the simulation,
   so a recorded run is bit-identical to an unrecorded one.
2. :func:`animate` draws the frames (every site a circle, coloured by the grain it
   belongs to; wall spheres grey, removed walls faint) and writes a GIF with
   matplotlib's :class:`~matplotlib.animation.PillowWriter` (Pillow comes with
   matplotlib, nothing else is needed); :func:`animate_html` draws the same frames
   as an animation that plays inside a notebook (HTML and JavaScript, matplotlib's
   ``to_jshtml``: no ffmpeg, no file).

Example
-------
Two disks dropped onto a floor, recorded every 25 steps:

>>> import pathlib, tempfile
>>> from granular import Disk, FlatWall, LinearSpringDashpot, Simulation
>>> sim = Simulation(law=LinearSpringDashpot(stiffness=2e3, damping=10.0), gravity=(0.0, -9.81),
...                  walls=[FlatWall((-2.0, 0.0), (2.0, 0.0), name="floor")])
>>> _ = sim.add_grains(Disk(diameter=1.0, mass=1.0), positions=[[0.0, 1.0], [0.3, 2.5]])
>>> rec = Recorder().attach(sim, every=25)
>>> sim.run(steps=250)
>>> len(rec.frames), rec.frames[-1]["x"].shape
(10, (2,))
>>> gif = animate(rec.frames, pathlib.Path(tempfile.mkdtemp()) / "drop.gif", fps=10, dpi=40)
>>> from PIL import Image
>>> Image.open(gif).n_frames
10
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Callable, Sequence

import numpy as np

from .errors import GranularError

__all__ = ["Recorder", "frame", "animate", "animate_html", "AnimationHTML", "select_frames"]


def frame(sim, note: str = "") -> dict:
    """A snapshot of ``sim`` for drawing: numpy copies of what a picture needs.

    Returns
    -------
    dict
        ``t`` and ``step``; ``x``, ``y``, ``r`` (site centres and radii of the free
        grains, shape ``(n_sites,)``) and ``body`` (the grain each site belongs to;
        frozen grains, e.g. those retired after falling off the floor, are left out);
        ``gravity`` (2,); ``walls``: a list of dicts with ``name``, ``kind``
        (``"spheres"`` with ``x, y, r`` of the wall spheres, or ``"segment"`` with the
        two end points in ``x, y``) and ``active``; ``note``.

    Example
    -------
    >>> from granular import Disk, Simulation
    >>> sim = Simulation(law="linear-spring-dashpot", gravity=(0.0, 0.0))
    >>> _ = sim.add_grains(Disk(1.0), positions=[[0.0, 0.0], [2.0, 0.0]])
    >>> f = frame(sim, note="start")
    >>> f["x"].tolist(), f["body"].tolist(), f["note"]
    ([0.0, 2.0], [0, 1], 'start')
    """
    st = sim.state
    st.update_sites()
    keep = ~st.fixed[st.site_body]
    walls = []
    for w in sim.walls:
        pts = np.asarray(w.element_positions(sim.t), dtype=float)
        radii = getattr(w, "radii", None)
        if radii is None:
            walls.append({"name": w.name, "kind": "segment", "x": pts[0].copy(), "y": pts[1].copy(),
                          "active": bool(w.active)})
        else:
            walls.append({"name": w.name, "kind": "spheres", "x": pts[0].copy(), "y": pts[1].copy(),
                          "r": np.broadcast_to(np.asarray(radii, float), pts[0].shape).copy(),
                          "active": bool(w.active)})
    return {"t": float(sim.t), "step": int(st.step), "x": st.site_pos[0][keep].copy(),
            "y": st.site_pos[1][keep].copy(), "r": st.site_radius[keep].copy(),
            "body": st.site_body[keep].copy(), "gravity": np.array(sim.gravity, dtype=float),
            "walls": walls, "note": str(note)}


class Recorder:
    """An observer that stores a :func:`frame` of the simulation at regular times.

    Attach it with :meth:`attach` (``every`` steps, or ``interval`` of simulated
    time) or pass it to ``sim.attach(recorder, every=k)`` yourself; call it
    directly (``recorder(sim)``) to add a frame by hand, e.g. the initial state.

    Parameters
    ----------
    note : callable, optional
        ``note(sim) -> str``, a caption stored with each frame and printed on it by
        :func:`animate` (e.g. the stage of the experiment, or the tilt angle).
    max_frames : int, optional
        Stop recording after this many frames (a guard for long runs; frames can
        also be thinned afterwards with :func:`select_frames`).

    Attributes
    ----------
    frames : list of dict
        The recorded frames, in time order.

    Example
    -------
    >>> from granular import Disk, LinearSpringDashpot, Simulation
    >>> sim = Simulation(law=LinearSpringDashpot(stiffness=10.0), gravity=(0.0, -1.0), dt=0.01)
    >>> _ = sim.add_grains(Disk(1.0), positions=[[0.0, 0.0]])
    >>> rec = Recorder(note=lambda s: f"t = {s.t:.2f}").attach(sim, interval=0.1)
    >>> sim.run(until=1.0)
    >>> len(rec.frames), rec.frames[0]["note"]
    (10, 't = 0.10')
    >>> rec.detach(sim)
    >>> sim.run(until=2.0)
    >>> len(rec.frames)
    10
    """

    def __init__(self, note: Callable | None = None, max_frames: int | None = None):
        if note is not None and not callable(note):
            raise GranularError(f"Recorder: note must be a callable note(sim) -> str, got {note!r}")
        if max_frames is not None and (not isinstance(max_frames, (int, np.integer)) or max_frames < 1):
            raise GranularError(f"Recorder: max_frames must be a positive int, got {max_frames!r}")
        self.note = note
        self.max_frames = max_frames
        self.frames: list[dict] = []
        self.interval: float | None = None
        self._next_t = -math.inf

    def __call__(self, sim) -> None:
        if self.max_frames is not None and len(self.frames) >= self.max_frames:
            return
        if self.interval is not None:
            if sim.t < self._next_t - 1e-9 * self.interval:
                return
            self._next_t = sim.t + self.interval
        self.frames.append(frame(sim, self.note(sim) if self.note is not None else ""))

    def attach(self, sim, every: int | None = None, interval: float | None = None,
               poll: int = 10) -> "Recorder":
        """Attach to ``sim``: record every ``every`` steps, or every ``interval`` of simulated time.

        With ``interval`` (in the simulation's time unit) the recorder is polled every
        ``poll`` steps and stores a frame whenever ``interval`` has passed since the
        last one; unlike ``every`` it does not need the time step to be known yet, so
        it can be attached before a :class:`~granular.protocols.Pour` adds the grains.
        Returns the recorder, so that ``rec = Recorder().attach(sim, every=50)`` works.
        """
        if (every is None) == (interval is None):
            raise GranularError("Recorder.attach: give exactly one of every= (steps) or interval= (time)")
        if interval is not None:
            if not (isinstance(interval, (int, float)) and math.isfinite(interval) and interval > 0):
                raise GranularError(f"Recorder.attach: interval must be a positive time, got {interval!r}")
            self.interval = float(interval)
            self._next_t = -math.inf
            every = poll
        else:
            self.interval = None
        sim.attach(self, every=every)
        return self

    def detach(self, sim) -> None:
        """Stop recording ``sim`` (the frames are kept)."""
        sim.observers[:] = [(obs, k) for obs, k in sim.observers if obs is not self]


def select_frames(frames: Sequence[dict], n: int) -> list[dict]:
    """At most ``n`` frames, evenly spaced in the list, always keeping the first and the last.

    Example
    -------
    >>> [f["t"] for f in select_frames([{"t": float(k)} for k in range(10)], 4)]
    [0.0, 3.0, 6.0, 9.0]
    """
    frames = list(frames)
    if n < 1:
        raise GranularError(f"select_frames: n must be >= 1, got {n}")
    if len(frames) <= n:
        return frames
    if n == 1:
        return [frames[-1]]
    idx = np.unique(np.round(np.linspace(0, len(frames) - 1, n)).astype(int))
    return [frames[k] for k in idx]


def _rotation(f: dict, upright: bool) -> tuple[float, float, float]:
    """(cos, sin, angle) of the rotation that makes the frame's gravity point straight down."""
    if not upright:
        return 1.0, 0.0, 0.0
    gx, gy = f["gravity"]
    theta = math.atan2(gx, -gy)          # 0 for gravity straight down; > 0: tilted as by Tilt
    return math.cos(-theta), math.sin(-theta), theta


def _turn(x, y, c, s, pivot):
    x, y = np.asarray(x) - pivot[0], np.asarray(y) - pivot[1]
    return pivot[0] + c * x - s * y, pivot[1] + s * x + c * y


def animate(frames: Sequence[dict], path, *, fps: float = 15, dpi: int = 100, max_frames: int | None = 80,
            scale: float = 1.0, time_unit: float = 1.0, time_label: str = "", xlim=None, ylim=None,
            figsize=(6.0, 4.0), title: str | None = None, upright: bool = False, pivot=(0.0, 0.0),
            hold: int = 0, cmap: str = "viridis", n_colors: int | None = 8, t0: float = 0.0,
            fit: str = "all") -> Path:
    r"""Write ``frames`` (from a :class:`Recorder`) as an animated GIF and return its path.

    Each site is drawn as a circle coloured by the grain it belongs to (the colour
    of a grain is the same in every frame), the spheres of rough walls in grey,
    flat walls as lines, removed walls faint. The caption shows the time,
    :math:`t/\text{time\_unit}` followed by ``time_label``, and the frame's note.

    Parameters
    ----------
    frames : sequence of dict
        From :attr:`Recorder.frames` (or :func:`frame`).
    path : path-like
        Output file, normally ``*.gif``.
    fps : float, default 15
    dpi : int, default 100
        With ``figsize`` this sets the size in pixels (and of the file).
    max_frames : int or None, default 80
        Thin the frames with :func:`select_frames` to at most this many.
    scale : float, default 1
        Lengths are divided by ``scale`` (pass sigma to draw in grain diameters).
    time_unit : float, default 1
        Times are divided by ``time_unit`` (e.g. :math:`\sqrt{\sigma/g}`).
    t0 : float, default 0
        The caption shows the time since ``t0`` (e.g. since a wall was removed).
    xlim, ylim : (float, float), optional
        The view (in units of ``scale``); default: see ``fit``.
    fit : "all" or "grains", default "all"
        Without ``xlim``/``ylim``, show everything in every frame, or only the grains
        (with a margin of one unit): walls much longer than the pile are then cut.
    upright : bool, default False
        Turn every frame about ``pivot`` so that its gravity points straight down: a
        tilt by turning gravity (:class:`~granular.protocols.Tilt`, ``mode="gravity"``)
        then looks like a tilting box.
    pivot : (float, float), default (0, 0)
        Centre of that rotation, in the simulation's length unit.
    hold : int, default 0
        Show the last frame ``hold`` frame durations longer (Pillow merges identical
        consecutive frames into one longer frame, so the GIF gets no extra frames).
    cmap : str, default "viridis"
    n_colors : int or None, default 8
        Grains get one of ``n_colors`` shades of ``cmap`` (fewer colours: a smaller GIF);
        None for a continuous range.

    Returns
    -------
    pathlib.Path
    """
    from matplotlib.animation import PillowWriter

    path = Path(path)
    fig, draw, n = _drawing(frames, fps=fps, max_frames=max_frames, scale=scale, time_unit=time_unit,
                            time_label=time_label, xlim=xlim, ylim=ylim, figsize=figsize, title=title,
                            upright=upright, pivot=pivot, cmap=cmap, n_colors=n_colors, t0=t0, fit=fit)
    path.parent.mkdir(parents=True, exist_ok=True)
    writer = PillowWriter(fps=fps)
    try:
        with writer.saving(fig, str(path), dpi):
            for k in range(n):
                draw(k)
                writer.grab_frame()
            for _ in range(int(hold)):
                writer.grab_frame()
    finally:
        _close(fig)
    return path


class AnimationHTML(str):
    """The HTML of an animation (:func:`animate_html`): a string that a notebook displays as the player."""

    def _repr_html_(self) -> str:
        return str(self)


def animate_html(frames: Sequence[dict], path=None, *, fps: float = 15, dpi: int = 100,
                 max_frames: int | None = 40, scale: float = 1.0, time_unit: float = 1.0, time_label: str = "",
                 xlim=None, ylim=None, figsize=(5.0, 3.5), title: str | None = None, upright: bool = False,
                 pivot=(0.0, 0.0), cmap: str = "viridis", n_colors: int | None = 8, t0: float = 0.0,
                 fit: str = "all", loop: bool = False) -> AnimationHTML:
    r"""``frames`` as an animation that plays **inside a notebook**: HTML with the frames embedded as PNG
    images and matplotlib's JavaScript player (play, pause, step, speed), no ffmpeg and no file needed.

    The drawing is that of :func:`animate` (same parameters); the result is an :class:`AnimationHTML`,
    shown as the player when it ends a notebook cell (it is matplotlib's
    :meth:`~matplotlib.animation.Animation.to_jshtml`). With ``path`` it is also written there as a page
    that any browser opens. Each frame is a PNG of ``figsize`` x ``dpi`` pixels (the defaults, 500 x 350,
    are about 20-40 kB a frame); ``max_frames`` thins long recordings.

    Example
    -------
    >>> from granular import Disk, FlatWall, LinearSpringDashpot, Simulation
    >>> sim = Simulation(law=LinearSpringDashpot(stiffness=2e3, damping=10.0), gravity=(0.0, -9.81),
    ...                  walls=[FlatWall((-2.0, 0.0), (2.0, 0.0), name="floor")])
    >>> _ = sim.add_grains(Disk(diameter=1.0, mass=1.0), positions=[[0.0, 1.0], [0.3, 2.5]])
    >>> rec = Recorder().attach(sim, every=50)
    >>> sim.run(steps=250)
    >>> html = animate_html(rec.frames, dpi=30)
    >>> html.count("data:image/png;base64"), "<script" in html, html._repr_html_() == html
    (5, True, True)
    >>> "http://" in html or "https://" in html                  # nothing loaded from the web
    False
    """
    from matplotlib.animation import FuncAnimation

    fig, draw, n = _drawing(frames, fps=fps, max_frames=max_frames, scale=scale, time_unit=time_unit,
                            time_label=time_label, xlim=xlim, ylim=ylim, figsize=figsize, title=title,
                            upright=upright, pivot=pivot, cmap=cmap, n_colors=n_colors, t0=t0, fit=fit)
    fig.set_dpi(dpi)
    try:
        anim = FuncAnimation(fig, draw, frames=n, interval=1000.0 / fps, repeat=loop, blit=False)
        html = AnimationHTML(_offline(anim.to_jshtml(fps=fps, default_mode="loop" if loop else "once")))
    finally:
        _close(fig)
    if path is not None:
        path = Path(path)
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_text(f"<!DOCTYPE html>\n<html><head><meta charset=\"utf-8\"><title>{title or path.stem}"
                        f"</title></head><body>\n{html}\n</body></html>\n", encoding="utf-8")
    return html


#: the icons of matplotlib's player (Font Awesome classes) as characters of common fonts
_ICONS = {"fa fa-play fa-flip-horizontal": "\u25c0", "fa fa-minus": "\u2212", "fa fa-plus": "+",
          "fa fa-fast-backward": "|\u25c0", "fa fa-step-backward": "\u25c1", "fa fa-pause": "\u275a\u275a",
          "fa fa-play": "\u25b6", "fa fa-step-forward": "\u25b7", "fa fa-fast-forward": "\u25b6|"}


def _offline(html: str) -> str:
    """matplotlib's player without its one request to the web: it loads Font Awesome from a CDN for the
    icons of its buttons; they are drawn with plain characters instead (the buttons keep their titles).

    >>> _offline('<link rel="stylesheet"\\nhref="https://x.org/font-awesome.min.css">'
    ...          '<button title="Play"><i class="fa fa-play"></i></button>')
    '<button title="Play">▶</button>'
    """
    import re

    html = re.sub(r'<link rel="stylesheet"\s+href="[^"]*font-awesome[^"]*">\s*', "", html)
    return re.sub(r'<i class="(fa [^"]+)"></i>', lambda m: _ICONS.get(m.group(1), "\u2022"), html)


def _close(fig) -> None:
    from .plotting import pyplot as _plt

    _plt().close(fig)


def _drawing(frames, *, fps, max_frames, scale, time_unit, time_label, xlim, ylim, figsize, title, upright,
             pivot, cmap, n_colors, t0, fit):
    """The figure of an animation and ``draw(k)``, which draws frame ``k`` on it; and the frame count."""
    from matplotlib.collections import EllipseCollection, LineCollection

    from .plotting import pyplot as _plt

    plt = _plt()
    frames = list(frames)
    if not frames:
        raise GranularError("animate: no frames to draw; attach a Recorder and run the simulation first")
    if max_frames is not None:
        frames = select_frames(frames, max_frames)
    pivot = np.asarray(pivot, dtype=float)
    colormap = plt.get_cmap(cmap)

    def geometry(f):
        c, s, theta = _rotation(f, upright)
        gx, gy = _turn(f["x"], f["y"], c, s, pivot)
        walls = []
        for w in f["walls"]:
            wx, wy = _turn(w["x"], w["y"], c, s, pivot)
            walls.append((w, wx / scale, wy / scale))
        return gx / scale, gy / scale, np.asarray(f["r"]) / scale, walls, theta

    drawn = [geometry(f) for f in frames]
    if fit not in ("all", "grains"):
        raise GranularError(f"animate: fit must be 'all' or 'grains', got {fit!r}")
    if xlim is None or ylim is None:
        walls_too = fit == "all"
        xs = np.concatenate([np.concatenate([gx - r, gx + r] + ([w[1] for w in walls] if walls_too else []))
                             for gx, _, r, walls, _ in drawn])
        ys = np.concatenate([np.concatenate([gy - r, gy + r] + ([w[2] for w in walls] if walls_too else []))
                             for _, gy, r, walls, _ in drawn])
        if xs.size == 0:
            raise GranularError("animate: the frames hold nothing to draw (no free grains); pass xlim and ylim")
        xlim = xlim or (float(xs.min()) - 1.0, float(xs.max()) + 1.0)
        ylim = ylim or (float(ys.min()) - 1.0, float(ys.max()) + 1.0)
    fig, ax = plt.subplots(figsize=figsize)
    ax.set_xlim(*xlim)
    ax.set_ylim(*ylim)
    ax.set_aspect("equal")
    ax.set_xticks([])
    ax.set_yticks([])
    if title:
        ax.set_title(title, fontsize=10)
    ax.set_xlabel("t", fontsize=8)                 # the caption, under the box; placeholder for the layout
    fig.tight_layout()
    artists: list = []

    def draw(k):
        f, (gx, gy, r, walls, _) = frames[k], drawn[k]
        for a in artists:
            a.remove()
        artists.clear()
        for w, wx, wy in walls:
            active = w["active"]
            if w["kind"] == "segment":
                col = LineCollection([np.column_stack([wx, wy])], colors="0.3", linewidths=1.5,
                                     alpha=1.0 if active else 0.25)
            else:
                d = 2.0 * np.asarray(w["r"]) / scale
                col = EllipseCollection(d, d, np.zeros_like(d), units="xy", offsets=np.column_stack([wx, wy]),
                                        offset_transform=ax.transData,
                                        facecolors="0.55" if active else "none", edgecolors="0.3",
                                        linewidths=0.2, alpha=1.0 if active else 0.25)
            artists.append(ax.add_collection(col))
        d = 2.0 * r
        shade = np.mod(np.asarray(f["body"]) * 0.618034, 1.0)
        if n_colors:
            shade = (np.floor(shade * n_colors) + 0.5) / n_colors
        colours = colormap(shade)
        artists.append(ax.add_collection(EllipseCollection(
            d, d, np.zeros_like(d), units="xy", offsets=np.column_stack([gx, gy]),
            offset_transform=ax.transData, facecolors=colours, edgecolors="k", linewidths=0.2)))
        text = f"t = {(f['t'] - t0) / time_unit:.1f}{(' ' + time_label) if time_label else ''}"
        if f.get("note"):
            text += f"   {f['note']}"
        ax.set_xlabel(text, fontsize=8)
        return artists

    return fig, draw, len(frames)
