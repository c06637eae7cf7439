r"""The paper's experiments end to end: pour, remove the wall(s), measure; and the tilting test.

:func:`run_repose` and :func:`run_tilt` take a :class:`~granular.experiments.presets.PaperScene`
and a seed and return a JSON-ready ``dict`` (parameters, seed, version,
measurements, reports, run time). They are what ``granular repose``,
``granular tilt`` and ``granular sweep`` call.

Both can checkpoint themselves: with ``checkpoint=PATH, checkpoint_every=N``
the simulation and the experiment's progress (the stage, each protocol's
:meth:`~granular.protocols.Protocol.state_dict`, what was measured so far) are
saved every ``N`` steps, and a later call with the same arguments resumes from
the newest checkpoint instead of starting over; the result is the same, bit for
bit, as the uninterrupted run's (wall-clock times aside). A checkpoint of
another experiment, seed or scene is refused.

Example
-------
>>> from granular.experiments.presets import PaperScene
>>> scene = PaperScene(n_grains=12, box_width=6.0, floor_length=20.0)
>>> res = run_repose(scene, seed=1)                      # doctest: +SKIP
>>> res["angle"]["lsq"]                                   # doctest: +SKIP
"""

from __future__ import annotations

import math
import time
from typing import Callable

import numpy as np

from .. import __version__
from ..analysis.forces import force_network
from ..analysis import (coordination_number, creep_rate, fill_height, fit_angle, geometric_angle, packing_fraction,
                       pile_angles, surface_profile)
from ..errors import GranularError
from ..io import environment, git_commit, to_jsonable
from .presets import PaperScene
from ..protocols import Pour, RemoveWall, RestCriterion, Tilt, kinetic_energy_per_grain
from ..protocols.base import run_chunk

__all__ = ["run_repose", "run_tilt", "snapshot", "measure_pile", "measure_box", "CREEP_WINDOW"]

#: The tail of the angle's history, in :math:`\sqrt{\sigma/g}`, over which a result's ``creep`` (the
#: drift of the angle, :func:`~granular.analysis.creep_rate`) is fitted: the last 10 time units before
#: the rest call (or before the end of ``observe_time``), five rest checks of the default interval.
CREEP_WINDOW = 10.0


def snapshot(sim) -> dict:
    """Site positions, radii and owning bodies of the free grains, plus wall elements (lists, for JSON/npz).

    The same as :func:`granular.plotting.snapshot` (its home, beside :func:`granular.plotting.draw`,
    which draws a simulation in one call); kept here for the results it fills and for old code.
    """
    from ..plotting import snapshot as _plotting_snapshot
    return _plotting_snapshot(sim)


def _free_sites(sim):
    st = sim.state
    keep = ~st.fixed[st.site_body]
    return st.site_pos[0][keep], st.site_pos[1][keep], st.site_radius[keep]


def measure_box(sim, scene: PaperScene) -> dict:
    """Fill height, packing fraction, porosity and coordination number of the settled box."""
    s = scene.sigma
    x, y, r = _free_sites(sim)
    floor = 0.5 * scene.wall_diameter * s
    prof = surface_profile(x, y, r, x_min=0.0, x_max=scene.box_width * s, bins=scene.bins, floor=floor)
    z0 = fill_height(prof)
    x0, x1 = floor, scene.box_width * s - floor
    y1 = floor + z0 - 2.0 * s   # stay below the rough free surface
    phi = packing_fraction(x, y, r, region=(x0, x1, floor, y1)) if y1 > floor + s else float("nan")
    z = coordination_number(sim.contacts(), sim.state.n_bodies, fixed=sim.state.fixed)
    return {"fill_height": z0 / s, "packing_fraction": phi, "porosity": 1.0 - phi, "coordination_number": z,
            "profile": {"x": (prof.centers / s).tolist(), "h": (prof.height / s).tolist()}}


def measure_pile(sim, scene: PaperScene, both_walls: bool = False) -> dict:
    """h(x) over ``scene.bins`` bins from the left wall to the pile's end, the LSQ and geometric angles."""
    s = scene.sigma
    x, y, r = _free_sites(sim)
    floor = 0.5 * scene.wall_diameter * s       # top of the floor spheres; also the left wall's inner face
    x_lo = float(np.min(x - r)) if both_walls else floor
    x_hi = float(np.max(x + r))
    prof = surface_profile(x, y, r, x_min=x_lo, x_max=x_hi, bins=scene.bins, floor=floor)
    out = {"profile": {"x": (prof.centers / s).tolist(), "h": (prof.height / s).tolist()}}
    if both_walls:
        fits = pile_angles(prof)
        for side, f in fits.items():
            out[side] = {"angle": f.angle, "stderr": f.stderr, "region": [v / s for v in f.region],
                         "intercept": f.intercept / s, "slope": f.slope}
        return out
    f = fit_angle(prof, side="right")
    out["lsq"] = {"angle": f.angle, "stderr": f.stderr, "region": [v / s for v in f.region],
                  "slope": f.slope, "intercept": f.intercept / s, "r_squared": f.r_squared}
    try:
        out["geometric"] = geometric_angle(prof, side="right")
    except GranularError as err:   # e.g. the pile left the wall: say so instead of failing the run
        out["geometric"] = None
        out["geometric_error"] = str(err)
    return out


def _angle_now(sim, scene, both_walls):
    try:
        m = measure_pile(sim, scene, both_walls)
        return m["right"]["angle"] if both_walls else m["lsq"]["angle"]
    except GranularError:
        return float("nan")


class _Run:
    """One experiment's progress record ``P`` (JSON-able) and its checkpoints.

    ``P`` holds the identity of the run (experiment, seed, scene, options), the
    results of the stages already done, and (in the checkpoint) the progress of
    the protocol running. With a checkpoint path, an existing checkpoint of the
    same run is loaded (``self.sim``) and ``P`` continues from it.
    """

    def __init__(self, identity: dict, path=None, every: int | None = None, trajectory=None,
                 trajectory_every: int | None = None, on_start: Callable | None = None):
        from ..checkpoint import latest_checkpoint, load_checkpoint

        self.on_start = on_start

        if (trajectory is None) != (trajectory_every is None):
            raise GranularError("give both trajectory= (a .gsd path) and trajectory_every= (steps between frames), "
                                f"or neither; got trajectory={trajectory!r}, trajectory_every={trajectory_every!r}")
        self.trajectory = None if trajectory is None else (trajectory, trajectory_every)
        self.writer = None

        if every is not None and (isinstance(every, bool) or not isinstance(every, (int, np.integer)) or every < 1):
            raise GranularError(f"checkpoint_every must be a positive int (steps), got {every!r}")
        if (path is None) != (every is None):
            raise GranularError("give both checkpoint= (a path) and checkpoint_every= (steps), or neither")
        self.identity = to_jsonable(identity)
        self.path, self.every = path, every
        self.P: dict = {"identity": self.identity}
        self.tracked: dict = {}
        self.sim = None
        self.resumed_at = None
        self.autosave = None
        found = latest_checkpoint(path) if path is not None else None
        if found is not None:
            sim = load_checkpoint(found)
            saved = sim.checkpoint_extra.get("experiment")
            if not isinstance(saved, dict) or saved.get("identity") != self.identity:
                theirs = saved.get("identity") if isinstance(saved, dict) else None
                raise GranularError(f"checkpoint {str(found)!r} is of another run ({theirs}), not of this one "
                                    f"({self.identity}); use another checkpoint path or delete it")
            self.P, self.sim, self.resumed_at = saved, sim, sim.state.step
            # JSON has no NaN: angles that could not be measured come back as None
            self.P["history"] = [[t, k, math.nan if a is None else a] for t, k, a in self.P.get("history", [])]

    def start(self, sim) -> None:
        """Attach the autosave observer (checkpointing) and the trajectory writer (``trajectory=``) to ``sim``,
        then call ``on_start(sim)``."""
        from ..checkpoint import Autosave

        if self.path is not None:
            self.autosave = Autosave(self.path, extra=self.extra)
            sim.attach(self.autosave, every=int(self.every))
        if self.trajectory is not None and self.writer is None:
            from ..trajectory import TrajectoryWriter
            # resumed: continue the file (frames after the checkpoint's step are dropped); flushed before
            # every checkpoint (extra), so that a resumed run skips no frame
            self.writer = TrajectoryWriter(self.trajectory[0], every=self.trajectory[1], flush_seconds=5.0,
                                           append=self.resumed_at is not None).attach(sim)
        if self.on_start is not None:
            self.on_start(sim)

    def abandon(self) -> None:
        """Close the trajectory file of a run that failed or was interrupted: its buffered frames reach the disk now.

        Without this the writer was closed when Python collected it (``TrajectoryWriter.__del__``), which can be
        after a resumed run has opened the same file to continue it: two writers on one file, and a corrupt
        file (seen in CI: ``tests/test_trajectory.py::test_experiment_kill_and_resume``). The resumed run then
        drops the frames past its checkpoint, as it always does."""
        if self.writer is not None:
            self.writer.close()

    def stop(self, sim) -> None:
        """Detach the autosave observer (the returned simulation must not overwrite the checkpoint) and the writer."""
        sim.observers[:] = [(o, e) for o, e in sim.observers if o is not self.autosave]
        if self.writer is not None:
            self.writer.detach(sim)

    def track(self, key: str, protocol):
        """Register the protocol of a stage; resuming, it continues from its saved progress."""
        saved = self.P.get("protocols", {}).get(key)
        if saved:
            protocol.load_state_dict(saved)
        self.tracked[key] = protocol
        return protocol

    def extra(self) -> dict:
        if self.writer is not None:        # the frames so far reach the disk before the checkpoint does
            self.writer.flush()
        return {"experiment": {**self.P, "protocols": {k: p.state_dict() for k, p in self.tracked.items()}}}

    def info(self) -> dict:
        return {"path": None if self.path is None else str(self.path), "every": self.every,
                "resumed_at_step": self.resumed_at}

    def trajectory_info(self) -> dict | None:
        """Where the trajectory went: path, steps between frames, frames this call wrote, the newest frame's step."""
        w = self.writer
        if w is None:
            return None
        return {"path": str(w.path), "every": w.every, "frames_written": w.frames_written, "last_step": w.last_step,
                "writer_seconds": w.seconds}


def _report(d: dict) -> dict:
    d = dict(d)
    d.pop("kinetic_history", None)
    return d


def _ledger(sim) -> dict | None:
    """The run's energy ledger (:meth:`Simulation.energy_balance`); its ``relative_error`` is the accuracy figure."""
    if not sim.energy_ledger or not sim.ledger.started:
        return None
    return {k: float(v) for k, v in sim.energy_balance().items()}


def run_repose(scene: PaperScene, seed: int, *, both_walls: bool = False,
               progress: Callable | None = None, keep_snapshots: bool = True,
               checkpoint=None, checkpoint_every: int | None = None,
               trajectory=None, trajectory_every: int | None = None, on_start: Callable | None = None) -> dict:
    """Pour ``scene.n_grains`` grains, settle, remove the right (or both) walls, relax, measure.

    The angle is also measured at every rest check during the relaxation, so
    the result records how it depends on when the pile is called static
    (``angle_history``, ``angle_at_threshold``): with the paper's law, which
    has no static friction, a pile keeps creeping.

    Parameters
    ----------
    scene : PaperScene
    seed : int
        Seeds the grain population (classes C, D) and the placement.
    both_walls : bool
        Remove both walls and report the left and right angles.
    progress : callable, optional
        ``progress(stage, sim, kappa)`` after every rest check.
    keep_snapshots : bool
        Store the settled and final grain positions in the result.
    checkpoint : path, optional
        Save the run here every ``checkpoint_every`` steps (the previous file is
        kept as ``NAME.prev.npz``); if a checkpoint of this same run exists there,
        resume from it. The files are left in place: delete them
        (:func:`~granular.checkpoint_file.remove_checkpoint`) once the result is saved.
    checkpoint_every : int, optional
        Steps between checkpoints (required with ``checkpoint``).
    trajectory : path, optional
        Write a GSD trajectory here (:class:`~granular.trajectory.TrajectoryWriter`: sites, walls,
        contact forces) every ``trajectory_every`` steps; a resumed run continues the file, with no
        frame twice or missing.
    trajectory_every : int, optional
        Steps between frames (required with ``trajectory``).
    on_start : callable, optional
        ``on_start(sim)`` once the simulation is built (or loaded from the checkpoint), with its
        autosave observer attached, before it runs: e.g. to keep a handle on it for Ctrl-C
        (``granular repose`` stops it at a step boundary and checkpoints it there).

    Returns
    -------
    dict
        JSON-ready (the simulation itself is under ``"_sim"``); ``"checkpoint"`` says
        where the run checkpointed and at which step it resumed (None: from the start);
        ``"trajectory"`` where the frames went (None without ``trajectory``);
        ``"force_networks"`` the contact forces of the settled box and of the pile
        (:meth:`~granular.analysis.forces.ForceNetwork.to_dict`, with ``keep_snapshots``).

    Example
    -------
    A run "killed" during the relaxation (the progress callback raises once a
    checkpoint has been written) and resumed gives the same angle:

    >>> import pathlib, tempfile
    >>> scene = PaperScene(n_grains=4, box_width=4.0, floor_length=10.0, max_time=0.02, rest_threshold=1e-2)
    >>> ck = pathlib.Path(tempfile.mkdtemp()) / "run.npz"
    >>> def kill(stage, sim, kappa):
    ...     if stage == "remove-wall" and ck.exists():
    ...         raise KeyboardInterrupt
    >>> try:
    ...     run_repose(scene, 1, progress=kill, checkpoint=ck, checkpoint_every=1000)
    ... except KeyboardInterrupt:
    ...     pass
    >>> resumed = run_repose(scene, 1, checkpoint=ck, checkpoint_every=1000)
    >>> resumed["checkpoint"]["resumed_at_step"] > 0
    True
    >>> resumed["angle"]["lsq"]["angle"] == run_repose(scene, 1)["angle"]["lsq"]["angle"]
    True
    """
    identity = {"experiment": "repose", "seed": int(seed), "parameters": scene.to_dict(), "both_walls": both_walls,
                "keep_snapshots": keep_snapshots}
    run = _Run(identity, checkpoint, checkpoint_every, trajectory, trajectory_every, on_start)
    try:
        res = _repose(scene, seed, both_walls, progress, keep_snapshots, run)
    except BaseException:                   # (a failed or interrupted run: its trajectory file closed now)
        run.abandon()
        raise
    run.stop(res["_sim"])
    res["trajectory"] = run.trajectory_info()
    return res


def _repose(scene: PaperScene, seed: int, both_walls: bool, progress, keep_snapshots: bool, run: _Run) -> dict:
    """The repose experiment, stage by stage; each stage's outcome goes into ``run.P`` as it completes."""
    t_wall = time.perf_counter()
    P = run.P
    rng = np.random.default_rng(seed)
    grains = scene.grains(rng)            # (resuming too: the placement generator continues from here)
    sim = run.sim if run.sim is not None else scene.simulation(grains, both_sides=both_walls, seed=seed)
    run.start(sim)
    if "repose" in P:                     # resumed after the repose part (during a tilt)
        return {**P["repose"], "_sim": sim}
    tu = math.sqrt(scene.sigma / scene.gravity)
    rest = RestCriterion(threshold=scene.rest_threshold, max_time=scene.max_time)
    if "pour" not in P:
        pour = run.track("pour", Pour(grains, scene.pour_region(grains), rng=rng, rest=rest,
                                        layer=scene.pour_layer_length()))
        P["pour"] = _report(pour.execute(sim, progress=progress).to_dict())
        P["box"] = measure_box(sim, scene)
        P["settled_snapshot"] = snapshot(sim) if keep_snapshots else None
        P["settled_forces"] = force_network(sim).to_dict() if keep_snapshots else None
        P["t_removed"] = sim.t
        P["history"] = []
    history = P["history"]

    def watch(name, s, kappa):
        if progress is not None:
            progress(name, s, kappa)
        if name in ("remove-wall", "observe"):
            history.append([s.t, kappa, _angle_now(s, scene, both_walls)])

    walls = ("left", "right") if both_walls else ("right",)
    if "removal" not in P:
        removal = run.track("removal", RemoveWall(walls, rest=rest))
        P["removal"] = _report(removal.execute(sim, progress=watch).to_dict())
        P["angle_at_rest"] = _angle_now(sim, scene, both_walls)
        P["observe"] = {"t_end": sim.t + scene.observe_time * tu, "chunk_end": None}
    observe = P["observe"]
    if scene.observe_time > 0:   # keep watching the pile creep after it was called static
        while observe["chunk_end"] is not None or sim.t < observe["t_end"] - 1e-12:
            run_chunk(sim, observe, min(observe["t_end"], sim.t + rest.interval(sim)))
            watch("observe", sim, kinetic_energy_per_grain(sim))
    pile = measure_pile(sim, scene, both_walls)
    hist = np.array(history, dtype=float) if history else np.zeros((0, 3))
    at_threshold = {}
    for thr in (1e-2, 1e-3, 1e-4):
        k = np.flatnonzero(hist[:, 1] < thr) if hist.size else np.array([], int)
        at_threshold[f"{thr:g}"] = float(hist[k[0], 2]) if k.size else None
    result = {
        "experiment": "repose",
        "granular_version": __version__,
        "git_commit": git_commit(),
        "environment": environment(),
        "seed": int(seed),
        "parameters": scene.to_dict(),
        "both_walls": both_walls,
        "dt": sim.dt,
        "time_unit": tu,
        "angle": {k: pile[k] for k in pile if k != "profile"},
        "box": P["box"],
        "pile_profile": pile["profile"],
        "pour": P["pour"],
        "removal": P["removal"],
        # False: the pour or the relaxation hit max_time before the rest criterion (the angle is of a moving pile)
        "at_rest": bool(P["pour"]["completed"] and P["removal"]["completed"]),
        "angle_history": {"t": ((hist[:, 0] - P["t_removed"]) / tu).tolist(), "kinetic_per_grain": hist[:, 1].tolist(),
                          "angle": hist[:, 2].tolist()},
        "angle_at_threshold": at_threshold,
        "angle_at_rest": P["angle_at_rest"],
        "creep": creep_rate((hist[:, 0] - P["t_removed"]) / tu, hist[:, 2], window=CREEP_WINDOW),
        "observed_after_rest": scene.observe_time,
        "escaped": P["removal"].get("escaped", 0),
        "steps": sim.state.step,
        "peak_overlap": sim.peak_overlap,
        "energy_ledger": _ledger(sim),
        "engine": sim.engine_report(),
        "wall_time": time.perf_counter() - t_wall,
        "checkpoint": run.info(),
        "structure": _structure(sim, scene, pile, both_walls),
    }
    if keep_snapshots:
        result["snapshots"] = {"settled": P["settled_snapshot"], "pile": snapshot(sim)}
        result["force_networks"] = {"settled": P.get("settled_forces"), "pile": force_network(sim).to_dict()}
    result["_sim"] = sim
    return result


def _structure(sim, scene: PaperScene, pile: dict, both_walls: bool) -> dict | None:
    """The pile's structure (:func:`granular.analysis.structure.pile_structure`) for a result; a failure is recorded,
    never costs the run."""
    from ..analysis.structure import pile_structure

    flanks = {k: pile[k] for k in (("left", "right") if both_walls else ("lsq",)) if isinstance(pile.get(k), dict)}
    try:
        return pile_structure(sim, friction=scene.friction, sigma=scene.sigma, gravity=scene.gravity,
                              floor=0.5 * scene.wall_diameter * scene.sigma, flanks=flanks)
    except Exception as err:   # noqa: BLE001 (a measure of the mechanism must never cost the angle)
        return {"error": f"{type(err).__name__}: {err}"}


def run_tilt(scene: PaperScene, seed: int, *, rate: float = 0.05, mode: str = "gravity",
             avalanche_threshold: float = 1e-2, progress: Callable | None = None,
             keep_snapshots: bool = True, checkpoint=None, checkpoint_every: int | None = None,
             trajectory=None, trajectory_every: int | None = None, on_start: Callable | None = None) -> dict:
    """The repose experiment, then the tilting test on the resulting pile (see :class:`~granular.protocols.Tilt`).

    The surface angle at the avalanche is the pile's angle of repose plus the tilt.
    ``checkpoint``, ``checkpoint_every``, ``trajectory``, ``trajectory_every`` and ``on_start`` work as
    in :func:`run_repose`, across both parts (one trajectory file).
    """
    identity = {"experiment": "tilt", "seed": int(seed), "parameters": scene.to_dict(), "rate": rate, "mode": mode,
                "avalanche_threshold": avalanche_threshold, "keep_snapshots": keep_snapshots}
    run = _Run(identity, checkpoint, checkpoint_every, trajectory, trajectory_every, on_start)
    try:
        res = _repose(scene, seed, False, progress, keep_snapshots, run)
    except BaseException:                   # (a failed or interrupted run: its trajectory file closed now)
        run.abandon()
        raise
    sim = res.pop("_sim")
    if "repose" not in run.P:       # the repose part is done: from here on a resume starts at the tilt
        run.P["repose"] = res
    t_wall = time.perf_counter()
    tilt = run.track("tilt", Tilt(("floor", "left"), rate=rate, mode=mode, avalanche_threshold=avalanche_threshold))
    surface = run.P.setdefault("tilt_surface", [])     # [t, pile angle as measured] at every tilt check

    def watch(name, s, kappa):
        if progress is not None:
            progress(name, s, kappa)
        if name == tilt.name:
            surface.append([s.t, _angle_now(s, scene, False)])

    try:
        report = tilt.execute(sim, progress=watch)
    except BaseException:
        run.abandon()
        raise
    run.stop(sim)
    res = dict(res)
    res["experiment"] = "tilt"
    h = np.array(report.data.pop("history"), dtype=float).reshape(-1, 3)
    # the surface angle against the horizontal: with gravity turned, the box frame's angle plus the tilt;
    # with the walls turned, the box turns in the lab frame and the measured angle is already that
    sa = np.array([a for _, a in surface], dtype=float)[:h.shape[0]]
    if mode == "gravity":
        sa = sa + h[:sa.size, 1]
    res["tilt"] = {**report.to_dict(), "avalanche_threshold": avalanche_threshold, "history": {"t": (h[:, 0] / res["time_unit"]).tolist(),
                                                   "angle": h[:, 1].tolist(), "kinetic_per_grain": h[:, 2].tolist(),
                                                   "surface_angle": sa.tolist()}}
    res["tilt_angle"] = report.data["tilt_angle"] if report.completed else None
    res["surface_angle_at_avalanche"] = (res["angle"]["lsq"]["angle"] + res["tilt_angle"]
                                         if report.completed else None)
    # what the surface shows at the avalanche: the pile relaxes while it is tilted, so this is
    # usually below the repose angle + the tilt (the last reading, at the check that saw the avalanche)
    res["measured_surface_angle_at_avalanche"] = (float(sa[-1]) if report.completed and sa.size
                                                  and np.isfinite(sa[-1]) else None)
    res["wall_time"] += time.perf_counter() - t_wall
    res["energy_ledger"] = _ledger(sim)
    res["checkpoint"] = run.info()
    res["trajectory"] = run.trajectory_info()
    if keep_snapshots:
        res["snapshots"] = {**res["snapshots"], "tilted": snapshot(sim)}
    res["_sim"] = sim
    return res
