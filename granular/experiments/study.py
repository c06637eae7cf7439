r"""Studies: which of our readings of the paper make (or unmake) the threshold of its Fig. 5.

A **study** is a matrix of *readings* (variants of the paper's scene: a damping
reading, a floor, a box, a law) x elongations x seeds, described in one TOML
file and run on the sweep machinery (:func:`granular.experiments.sweep.run_one`: every run
writes its own result atomically, a killed study resumes, any
``concurrent.futures`` executor runs it, Dask included). The summary answers the
paper's question for each reading:

* the angle of repose against the elongation, mean +- standard error over the
  runs (seeds) at each elongation, for three measurements of the same piles
  (:data:`MEASURES`): the least-squares line through the flank between 10 % and
  90 % of the summit height (the default), the whole flank, and the paper's
  "geometrical" eq. 2;
* a **flat-then-rise** (hinge) model against a straight line
  (:func:`fit_threshold`), with the breakpoint, its bootstrap interval and a
  verdict on whether a threshold near 0.5 sigma is supported;
* how the angle depends on *when* the pile is called static (the angle at rest
  thresholds of 1e-2, 1e-3, 1e-4 m g sigma per grain) and how fast it creeps
  after the rest call (with ``observe_time > 0``);
* a **tornado** chart: how many degrees each reading moves the angle away from
  the baseline reading at e = 0, 0.5 and 1.0, against the seed scatter.

The file
--------
::

    [study]
    name = "fig5-sensitivity"
    elongations = "0:1:0.1"      # the default of every reading
    seeds = 10                   # seeds 1..10 (or a list)
    both_walls = true            # remove both walls: two angles per run

    [scene]                      # the base scene (PaperScene fields, no elongation)
    n_grains = 300

    [[reading]]                  # the first reading is the baseline
    name = "paper"
    label = "the paper's scene, our reading"

    [[reading]]
    name = "damping-1e4"
    dissipation = 1e4            # any PaperScene field changes the base scene
    shear_dissipation = 1e4

    [[reading]]
    name = "aspect-1.3"
    box_aspect = 1.3             # box width chosen per elongation: fill height / width ~ 1.3
    elongations = [0.0, 0.5, 1.0]
    seeds = 5

    [[reading]]
    name = "lsd-mu0.5"
    contact_law = "linear-spring-dashpot"
    friction = 0.5
    control = true               # drawn apart: not the paper's law

Every reading may set ``elongations`` and ``seeds`` (else the study's), ``label``,
``control``, ``box_aspect`` and any :class:`~granular.experiments.presets.PaperScene` field.
Every problem in the file is reported at once, each naming the key, the value,
the rule and a fix.

Files written
-------------
``OUT/study.toml`` (the resolved study), ``OUT/readings/<name>/runs/e<e>_seed<s>.json``
(one per run, as a sweep writes them), ``OUT/summary.json`` and the figures
``angles.png``, ``tornado.png``, ``measures.png``, ``rest.png``.

Example
-------
>>> study = loads_study('''
... [study]
... elongations = [0.0, 0.5]
... seeds = 2
... [scene]
... n_grains = 60
... box_width = 10.0
... floor_length = 50.0
... [[reading]]
... name = "paper"
... [[reading]]
... name = "floor-0.4"
... wall_diameter = 0.4
... wall_spacing = 0.4
... ''')
>>> [r.name for r in study.readings], len(study.jobs_all())
(['paper', 'floor-0.4'], 8)
"""

from __future__ import annotations

import dataclasses
import math
import re
from dataclasses import dataclass, field
from pathlib import Path
from typing import Callable

import numpy as np

from .._version import __version__
from ..errors import GranularError
from ..io import relative_path, to_jsonable, write_json_atomic, write_text_atomic
from .presets import PaperScene, validate_scene

__all__ = ["Reading", "Study", "load_study", "loads_study", "run_study", "summarize_study", "fit_threshold",
           "run_angles", "seed_bootstrap_threshold", "threshold_verdict", "box_width_for_aspect", "figure_angles", "figure_tornado", "figure_measures",
           "figure_rest", "MEASURES", "STUDY_OPTIONS", "READING_OPTIONS",
           "PACKING_GUESS", "load_config"]

#: the measurements a study makes of every pile (all from the same saved profile)
MEASURES = {
    "window": "least-squares line through the flank between 10 % and 90 % of the summit height (the default)",
    "whole": "least-squares line through the whole flank, summit to toe (0 % to 100 %)",
    "geometric": "the paper's eq. 2, tan(alpha) = h / b: the height next to the wall (or, for a free heap, "
                 "at the summit) over the base length",
}

#: ``[study]`` keys: (type, default, rule)
STUDY_OPTIONS = {
    "name": ("str", "study", "a name for the figures and summary"),
    "elongations": ("list of float or str", "0:1:0.1", 'e / sigma >= 0; a list or "START:STOP:STEP"'),
    "seeds": ("int or list of int", 10, "a count N (seeds first_seed .. first_seed + N - 1) or a list"),
    "first_seed": ("int", 1, ">= 0; with seeds as a count"),
    "both_walls": ("bool", True, "remove both side walls (two angles per run) or only the right one"),
    "checkpoint_every": ("int", 0, "each run checkpoints itself every this many steps (0: never)"),
    "bootstrap": ("int", 1000, "bootstrap resamples for the breakpoint interval (100 to 100 000)"),
}

#: ``[[reading]]`` keys besides the :class:`~granular.experiments.presets.PaperScene` fields: (type, default, rule)
READING_OPTIONS = {
    "name": ("str", None, "required, distinct; letters, digits, '.', '_' and '-' (a directory name)"),
    "label": ("str", "", "what the reading is, for the figures"),
    "control": ("bool", False, "true for a reading that is not the paper's law (drawn apart)"),
    "box_aspect": ("float", None, "> 0: the box width is chosen per elongation so that fill height / width "
                                  "is about this (see box_width_for_aspect)"),
    "elongations": ("list of float or str", None, "this reading's elongations (default: the study's)"),
    "seeds": ("int or list of int", None, "this reading's seeds (default: the study's)"),
}

#: packing fraction assumed by :func:`box_width_for_aspect` (random 2-D packings of disks and dimers: 0.80-0.84)
PACKING_GUESS = 0.8

_SCENE_KEYS = tuple(f.name for f in dataclasses.fields(PaperScene))
_NAME = re.compile(r"^[A-Za-z0-9._-]+$")


# ============================================================================================== pieces
def box_width_for_aspect(scene: PaperScene, aspect: float) -> float:
    r"""The box width [sigma] that ``scene.n_grains`` grains fill to ``aspect`` times the width.

    A box of width :math:`W` filled at packing fraction :math:`\phi` by :math:`N` grains of area
    :math:`A` reaches the height :math:`H = N A / (\phi W)`; :math:`H / W = a` gives

    .. math:: W = \sqrt{N A / (\phi a)},

    with :math:`\phi` = :data:`PACKING_GUESS` and :math:`A` the area of the scene's class-A dimer
    (two overlapping disks). The realised aspect is in every result (``box.fill_height`` / width).

    Example
    -------
    >>> s = PaperScene(n_grains=300, elongation=0.0)
    >>> round(box_width_for_aspect(s, 1.0), 3)       # sqrt(300 pi/4 / 0.8) sigma
    17.162
    """
    from ..grains import Dimer

    g = Dimer(scene.elongation, 1.0)
    return math.sqrt(scene.n_grains * g.area / (PACKING_GUESS * aspect))


@dataclass(frozen=True)
class Reading:
    """One variant of the paper's scene: its changes to the base scene and the runs it asks for.

    Attributes
    ----------
    name : str
        Directory name of its runs (``OUT/readings/<name>/``).
    changes : dict
        PaperScene fields that differ from the study's base scene.
    elongations : tuple of float
        In sigma.
    seeds : tuple of int
    label : str
    control : bool
        Not the paper's law (e.g. a static-friction law): drawn apart.
    box_aspect : float or None
        Choose the box width per elongation (:func:`box_width_for_aspect`).
    """

    name: str
    changes: dict
    elongations: tuple
    seeds: tuple
    label: str = ""
    control: bool = False
    box_aspect: float | None = None

    def scene(self, base: PaperScene, elongation: float) -> PaperScene:
        """The scene of one run: the base scene with this reading's changes at ``elongation``.

        Example
        -------
        >>> r = Reading("wide", {"box_width": 40.0}, (0.0,), (1,))
        >>> r.scene(PaperScene(), 0.5).box_width, r.scene(PaperScene(), 0.5).elongation
        (40.0, 0.5)
        """
        sc = base.with_(**self.changes, elongation=float(elongation))
        if self.box_aspect is not None:
            w = box_width_for_aspect(sc, self.box_aspect)
            sc = sc.with_(box_width=round(w, 3), floor_length=max(sc.floor_length,
                                                                  round(w * sc.floor_length / sc.box_width, 3)))
        return sc


@dataclass(frozen=True)
class Study:
    """A validated study: the base scene, the readings (the first is the baseline) and how to run them."""

    name: str
    base: PaperScene
    readings: tuple
    both_walls: bool = True
    checkpoint_every: int = 0
    bootstrap: int = 1000
    source: dict = field(default_factory=dict, compare=False)

    def reading(self, name: str) -> Reading:
        """The reading called ``name``."""
        for r in self.readings:
            if r.name == name:
                return r
        raise GranularError(f"Study: no reading {name!r}; the readings are {[r.name for r in self.readings]}")

    def jobs_all(self) -> list[tuple]:
        """Every run of the study: ``(reading, elongation, seed)``, seed-major (the first seeds of every
        reading and elongation come first, so a study stopped early still covers the whole matrix)."""
        seeds = sorted({s for r in self.readings for s in r.seeds})
        return [(r, e, s) for s in seeds for r in self.readings if s in r.seeds for e in r.elongations]

    def run_path(self, out, reading: Reading, elongation: float, seed: int) -> Path:
        """Where a run's result goes: ``OUT/readings/<name>/runs/e<e:.3f>_seed<s>.json``."""
        return Path(out).absolute() / "readings" / reading.name / "runs" / f"e{elongation:.3f}_seed{seed}.json"

    def to_toml(self) -> str:
        """The resolved study as TOML (every reading's changes, elongations and seeds explicit)."""
        from .config import toml_value

        lines = ["# granular study, resolved", "[study]", f"name = {toml_value(self.name)}",
                 f"both_walls = {toml_value(self.both_walls)}", f"checkpoint_every = {self.checkpoint_every}",
                 f"bootstrap = {self.bootstrap}", "", "[scene]"]
        for k, v in self.base.to_dict().items():
            if k != "elongation" and v is not None:
                lines.append(f"{k} = {toml_value(v)}")
        for r in self.readings:
            lines += ["", "[[reading]]", f"name = {toml_value(r.name)}", f"label = {toml_value(r.label)}",
                      f"control = {toml_value(r.control)}"]
            if r.box_aspect is not None:
                lines.append(f"box_aspect = {toml_value(r.box_aspect)}")
            lines.append(f"elongations = {toml_value(list(r.elongations))}")
            lines.append(f"seeds = {toml_value(list(r.seeds))}")
            lines += [f"{k} = {toml_value(v)}" for k, v in r.changes.items()]
        return "\n".join(lines) + "\n"


# ============================================================================================ reading
def _errors_to_one(source: str, errors: list[str]) -> None:
    if errors:
        if len(errors) == 1:
            raise GranularError(errors[0])
        raise GranularError(f"{source}: {len(errors)} problems:\n  - " + "\n  - ".join(errors))


def loads_study(text, source: str = "<string>") -> Study:
    """Read a study from a TOML string (see the module docstring for the file); every problem at once.

    Example
    -------
    >>> loads_study('[study]\\nseeds = 0\\n[[reading]]\\nname = "a b"\\nbox_widht = 3')
    Traceback (most recent call last):
    ...
    granular.errors.GranularError: <string>: 3 problems:
      - <string>: study.seeds must be an integer in [1, 10_000], got 0; pass the number of seeds per elongation, e.g. 5, or a list of seeds
      - <string>: reading[0].name must be letters, digits, '.', '_' or '-' (a directory name), got 'a b'; e.g. name = "damping-1e4"
      - <string>: unknown key reading[0].box_widht (= 3); did you mean box_width? The keys of a [[reading]] are its options (name, label, control, box_aspect, elongations, seeds) and the PaperScene fields
    """
    import difflib

    from .config import SWEEP_OPTIONS, check_keys, parse_toml, toml_table, validate_sweep

    doc = parse_toml(text, source)
    errors: list[str] = []

    def attempt(fn, *a, **kw):
        try:
            return fn(*a, **kw)
        except GranularError as err:
            errors.append(str(err))
            return None

    for k, v in doc.items():
        if k not in ("study", "scene", "reading"):
            errors.append(f"{source}: unknown table or key {k!r}; a study file has [study], [scene] and "
                          "[[reading]] tables")
    st = attempt(toml_table, doc, "study", source) or {}
    attempt(check_keys, st, "study", tuple(STUDY_OPTIONS), source)
    opts = {k: st.get(k, v[1]) for k, v in STUDY_OPTIONS.items()}
    scene_given = attempt(toml_table, doc, "scene", source) or {}
    attempt(check_keys, scene_given, "scene", _SCENE_KEYS, source)
    if "elongation" in scene_given:
        errors.append(f"{source}: scene.elongation is set by the study's elongations; drop it from [scene]")
    scene_given = {k: v for k, v in scene_given.items() if k in _SCENE_KEYS and k != "elongation"}

    def sweep_part(es, seeds, first, where):
        sw = {k: v[1] for k, v in SWEEP_OPTIONS.items()}
        sw.update(elongations=es, seeds=seeds, first_seed=first)
        names = {"elongations": f"{where}.elongations", "seeds": f"{where}.seeds",
                 "first_seed": f"{where}.first_seed"}
        return validate_sweep(sw, {**{f.name: f.default for f in dataclasses.fields(PaperScene)}, **scene_given},
                              source, names)

    base_cfg = attempt(sweep_part, opts["elongations"], opts["seeds"], opts["first_seed"], "study")
    base = base_cfg.scene if base_cfg is not None else None
    for k in ("both_walls",):
        if not isinstance(opts[k], bool):
            errors.append(f"{source}: study.{k} must be true or false, got {opts[k]!r}; e.g. {k} = true")
    for k, lo, hi in (("checkpoint_every", 0, 10**12), ("bootstrap", 100, 100_000)):
        v = opts[k]
        if isinstance(v, bool) or not isinstance(v, int) or not lo <= v <= hi:
            errors.append(f"{source}: study.{k} must be an int in [{lo}, {hi:_}], got {v!r}; e.g. {k} = "
                          f"{STUDY_OPTIONS[k][1]}")
    raw = doc.get("reading", [])
    if isinstance(raw, dict):
        raw = [raw]
    if not isinstance(raw, list) or not raw:
        errors.append(f"{source}: a study needs at least one [[reading]] table (the first is the baseline), e.g. "
                      '[[reading]] then name = "paper"')
        raw = []
    readings, seen = [], {}
    valid = tuple(READING_OPTIONS) + _SCENE_KEYS
    for i, rd in enumerate(raw):
        where = f"reading[{i}]"
        if not isinstance(rd, dict):
            errors.append(f"{source}: {where} must be a table ([[reading]] then key = value lines)")
            continue
        name = rd.get("name")
        if not isinstance(name, str) or not _NAME.match(name):
            errors.append(f"{source}: {where}.name must be letters, digits, '.', '_' or '-' (a directory name), "
                          f"got {name!r}; e.g. name = \"damping-1e4\"")
        elif name in seen:
            errors.append(f"{source}: {where}.name = {name!r} is also reading[{seen[name]}]'s; names must be "
                          "distinct (one directory each)")
        else:
            seen[name] = i
        for k, v in rd.items():
            if k not in valid:
                close = difflib.get_close_matches(k, list(valid), n=1, cutoff=0.6)
                hint = f"did you mean {close[0]}?" if close else "check the spelling."
                errors.append(f"{source}: unknown key {where}.{k} (= {v!r}); {hint} The keys of a [[reading]] are "
                              "its options (name, label, control, box_aspect, elongations, seeds) and the "
                              "PaperScene fields")
        if "elongation" in rd:
            errors.append(f"{source}: {where}.elongation: a reading lists elongations (a list or a range), "
                          "not one elongation")
        label = rd.get("label", "")
        if not isinstance(label, str):
            errors.append(f"{source}: {where}.label must be a string, got {label!r}")
            label = ""
        control = rd.get("control", False)
        if not isinstance(control, bool):
            errors.append(f"{source}: {where}.control must be true or false, got {control!r}")
            control = False
        aspect = rd.get("box_aspect")
        if aspect is not None and (isinstance(aspect, bool) or not isinstance(aspect, (int, float))
                                   or not math.isfinite(aspect) or aspect <= 0):
            errors.append(f"{source}: {where}.box_aspect must be a number > 0 (fill height / box width), got "
                          f"{aspect!r}; e.g. box_aspect = 1.3")
            aspect = None
        if aspect is not None and "box_width" in rd:
            errors.append(f"{source}: {where} sets both box_aspect and box_width; box_aspect chooses the width "
                          "per elongation: drop one")
        changes = {k: v for k, v in rd.items() if k in _SCENE_KEYS and k != "elongation"}
        if base is None:
            continue
        cfg = attempt(sweep_part, rd.get("elongations", opts["elongations"]), rd.get("seeds", opts["seeds"]),
                      opts["first_seed"] if "seeds" not in rd or not isinstance(rd.get("seeds"), list) else 1,
                      where)
        if cfg is None:
            continue
        r = Reading(name=name if isinstance(name, str) else f"reading{i}", changes=changes,
                    elongations=cfg.elongations, seeds=cfg.seeds, label=label, control=control,
                    box_aspect=None if aspect is None else float(aspect))
        names = {f: f"{where}.{f}" for f in _SCENE_KEYS}
        names["elongation"] = "elongation"          # (the value of this run; where it came from: the owner)
        for e in r.elongations:          # every run's scene is checked before any run starts, once
            if r.box_aspect is None:     # (the scene of the run: the base with the reading's changes at e)
                values = {**dataclasses.asdict(base), **r.changes, "elongation": e}
                if attempt(validate_scene, values, f"{source}: {where} at elongation {e:g}", names) is None:
                    break
                continue
            try:                         # the aspect chooses the width: the scene is checked as it is built
                r.scene(base, e)
            except (GranularError, TypeError) as err:
                errors.append(f"{source}: {where} at elongation {e:g}: {err}")
                break
        readings.append(r)
    _errors_to_one(source, errors)
    name = opts["name"]
    return Study(name=str(name), base=base, readings=tuple(readings), both_walls=opts["both_walls"],
                 checkpoint_every=int(opts["checkpoint_every"]), bootstrap=int(opts["bootstrap"]),
                 source={"text": text if isinstance(text, str) else "", "path": source})


def load_study(path) -> Study:
    """Read a study file (see :func:`loads_study`).

    Example
    -------
    >>> import pathlib
    >>> s = load_study(pathlib.Path(__file__).parents[1] / "examples" / "fig5_sensitivity.toml")  # doctest: +SKIP
    """
    from .config import read_config_text

    text, source = read_config_text(path)
    return loads_study(text, source)


# ============================================================================================ running
def study_jobs(study: Study, out, retry_failed: bool = False) -> tuple[list, int]:
    """The runs still to do (arguments of :func:`granular.experiments.sweep.run_one`), and how many are done."""
    from .sweep import run_is_done

    jobs, done = [], 0
    for r, e, s in study.jobs_all():
        sc = r.scene(study.base, e)
        p = study.run_path(out, r, e, s)
        p.parent.mkdir(parents=True, exist_ok=True)
        if run_is_done(p, to_jsonable(sc.to_dict()), "repose", retry_failed):
            done += 1
            continue
        jobs.append((sc.to_dict(), int(s), "repose", 0.05, str(p), False, study.checkpoint_every or None, None,
                     study.both_walls))
    return jobs, done


def run_study(study: Study, out, *, executor=None, workers: int | None = None, retry_failed: bool = False,
              progress: bool = True, on_result: Callable[[dict], None] | None = None) -> dict:
    """Run every run of ``study`` not yet done, then :func:`summarize_study`; return the summary.

    Parameters
    ----------
    study : Study
    out : path
        The study directory (``study.toml``, ``readings/``, ``summary.json``, figures).
    executor : concurrent.futures.Executor, optional
        Default: ``workers`` processes (in this thread if ``workers == 1``); a Dask client's
        ``get_executor()`` runs it on a cluster.
    retry_failed : bool
        Run again the runs recorded as failed.
    on_result : callable, optional
        Called with ``{"path", "status", "error"}`` as each run finishes.

    Example
    -------
    >>> import tempfile
    >>> study = loads_study('''
    ... [study]
    ... elongations = [0.0]
    ... seeds = 1
    ... [scene]
    ... n_grains = 4
    ... box_width = 4.0
    ... floor_length = 10.0
    ... max_time = 0.01
    ... rest_threshold = 1e-2
    ... [[reading]]
    ... name = "paper"
    ... ''')
    >>> s = run_study(study, tempfile.mkdtemp(), workers=1, progress=False)
    >>> s["runs"], s["to_do"]
    (1, 1)
    """
    from .sweep import execute_runs

    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    write_text_atomic(out / "study.toml", study.to_toml())
    jobs, done = study_jobs(study, out, retry_failed)
    failed, lost = execute_runs(jobs, executor=executor, workers=workers, progress=progress, on_result=on_result,
                                desc="study runs")
    summary = summarize_study(study, out)
    summary.update({"to_do": len(jobs), "already_done": done,        # (paths relative to out: records move)
                    "failed_now": [relative_path(f["path"], out) for f in failed],
                    "lost_now": [relative_path(r["path"], out) for r in lost]})
    write_json_atomic(out / "summary.json", summary)
    return summary


# ============================================================================================ measuring
def run_angles(result: dict) -> dict:
    """The angles of one run's pile by every measure of :data:`MEASURES` [deg], from its saved profile.

    Returns ``{measure: {"sides": {side: angle}, "mean": mean over sides}}``; a side whose fit fails is
    ``None`` (and left out of the mean). With both walls removed the sides are the left and right flanks
    of the heap; with one wall, the right flank.

    Example
    -------
    A heap whose flanks are straight at 30 degrees, drawn as a result would store it:

    >>> import numpy as np
    >>> x = np.arange(0.5, 60.0)
    >>> h = np.clip(15.0 - np.abs(x - 30.0) * np.tan(np.radians(30.0)), 0.0, None)
    >>> a = run_angles({"both_walls": True, "pile_profile": {"x": x.tolist(), "h": h.tolist()}})
    >>> round(a["window"]["mean"], 6), round(a["whole"]["sides"]["left"], 1)
    (30.0, 30.0)
    """
    from ..analysis import SurfaceProfile, fit_angle, geometric_angle, heap_geometric_angles, pile_angles

    x = np.asarray(result["pile_profile"]["x"], dtype=float)
    h = np.asarray(result["pile_profile"]["h"], dtype=float)
    w = (x[-1] - x[0]) / max(x.size - 1, 1) if x.size > 1 else 1.0
    prof = SurfaceProfile.from_heights(h, x_min=x[0] - 0.5 * w, x_max=x[-1] + 0.5 * w)
    both = bool(result.get("both_walls"))
    sides = ("left", "right") if both else ("right",)
    out = {}

    def safe(fn):
        try:
            return fn()
        except GranularError:
            return None

    for m, (lo, hi) in (("window", (0.1, 0.9)), ("whole", (0.0, 1.0))):
        if both:
            fits = safe(lambda: pile_angles(prof, lower=lo, upper=hi))
            vals = {s: (None if fits is None else fits[s].angle) for s in sides}
        else:
            f = safe(lambda: fit_angle(prof, lower=lo, upper=hi, side="right"))
            vals = {"right": None if f is None else f.angle}
        out[m] = vals
    if both:
        g = safe(lambda: heap_geometric_angles(prof))
        out["geometric"] = {s: (None if g is None else g[s]) for s in sides}
    else:
        out["geometric"] = {"right": safe(lambda: geometric_angle(prof, side="right"))}
    return {m: {"sides": v, "mean": _mean([a for a in v.values() if a is not None])} for m, v in out.items()}


def _mean(values):
    return float(np.mean(values)) if len(values) else None


def _sem(v) -> float | None:
    v = np.asarray(v, dtype=float)
    return float(np.std(v, ddof=1) / math.sqrt(v.size)) if v.size > 1 else None


def _hinge_fits(e: np.ndarray, y: np.ndarray, grid: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Least squares of y = a + d max(0, e - c) for every c of ``grid`` at once: (ssr, a, d), each (len(grid),).

    Closed form of a two-parameter regression on u = max(0, e - c):
    d = (n S_uy - S_u S_y) / (n S_uu - S_u^2), a = (S_y - d S_u) / n, ssr = sum (y - a - d u)^2.
    """
    u = np.maximum(0.0, e[None, :] - grid[:, None])              # (C, n)
    n = e.size
    su, suu, suy = u.sum(1), (u * u).sum(1), u @ y
    sy = y.sum()
    den = n * suu - su * su
    d = np.where(den > 0, (n * suy - su * sy) / np.where(den > 0, den, 1.0), 0.0)
    a = (sy - d * su) / n
    r = y[None, :] - a[:, None] - d[:, None] * u
    return (r * r).sum(1), a, d


def fit_threshold(e, y, *, n_boot: int = 1000, seed: int = 0, near: float = 0.5) -> dict:
    r"""Flat-then-rise (hinge) model against a straight line, with a bootstrap breakpoint interval.

    The models, fitted by least squares to every run (not to the means):

    .. math::
        \text{line: } y = a + b\,e, \qquad
        \text{hinge: } y = a + d\,\max(0,\ e - c),

    the hinge's breakpoint :math:`c` chosen on a grid of 0.01 between the smallest and largest
    elongation (a flat part, then a straight rise: the paper's Fig. 5 shape). They are compared by
    Akaike's criterion for Gaussian residuals, :math:`\mathrm{AIC} = n\ln(\mathrm{SSR}/n) + 2k` with
    :math:`k = 2` (line) and 3 (hinge): :math:`\Delta = \mathrm{AIC_{line}} - \mathrm{AIC_{hinge}} > 2`
    favours the hinge. The breakpoint's 95 % interval comes from ``n_boot`` bootstrap resamples of the
    runs *within each elongation* (the design is kept). A **threshold near** ``near`` is *supported* when
    the hinge is favoured (:math:`\Delta > 2`), rises (:math:`d > 0`, and its 95 % bootstrap interval of
    :math:`d` excludes 0) and the breakpoint interval contains ``near``.

    Parameters
    ----------
    e, y : (n,) arrays
        Elongation [sigma] and angle [deg] of each run.
    n_boot : int
    seed : int
        Seeds the bootstrap (the result is reproducible).
    near : float
        The threshold to test [sigma] (the paper's 0.5).

    Returns
    -------
    dict
        ``line`` {a, b, ssr, aic}, ``hinge`` {a, d, c, ssr, aic, c_ci, d_ci}, ``delta_aic``, ``supported``,
        ``verdict`` (a sentence), ``n``.

    Example
    -------
    Flat at 20 deg up to e = 0.5, then rising 10 deg per sigma, with noise of 0.3 deg:

    >>> import numpy as np
    >>> rng = np.random.default_rng(1)
    >>> e = np.repeat(np.linspace(0, 1, 11), 10)
    >>> y = 20 + 10 * np.maximum(0, e - 0.5) + rng.normal(0, 0.3, e.size)
    >>> f = fit_threshold(e, y, n_boot=200)
    >>> f["supported"], abs(f["hinge"]["c"] - 0.5) < 0.1
    (True, True)
    >>> fit_threshold(e, 20 + 3 * e + rng.normal(0, 0.3, e.size), n_boot=200)["supported"]
    False
    """
    e = np.asarray(e, dtype=float)
    y = np.asarray(y, dtype=float)
    ok = np.isfinite(e) & np.isfinite(y)
    e, y = e[ok], y[ok]
    n = e.size
    levels = np.unique(e)
    if n < 6 or levels.size < 5:
        return {"n": int(n), "supported": None,
                "verdict": f"not tested: {n} runs at {levels.size} elongations (a flat part and a rise need >= 5 "
                           "elongations; a side check with fewer is read on the tornado chart)"}
    X = np.column_stack([np.ones_like(e), e])
    coef, *_ = np.linalg.lstsq(X, y, rcond=None)
    r = y - X @ coef
    ssr_l = max(float(r @ r), 1e-300)
    grid = np.arange(levels[0], levels[-1] + 1e-9, 0.01)[:-1] if levels[-1] - levels[0] > 0.02 else levels[:1]

    def best(ee, yy):
        ssr, a, d = _hinge_fits(ee, yy, grid)
        k = int(np.argmin(ssr))
        return max(float(ssr[k]), 1e-300), float(a[k]), float(d[k]), float(grid[k])

    ssr_h, a_h, d_h, c_h = best(e, y)
    aic = lambda ssr, k: float(n * math.log(ssr / n) + 2 * k)
    aic_l, aic_h = aic(ssr_l, 2), aic(ssr_h, 3)
    rng = np.random.default_rng(seed)
    groups = [np.flatnonzero(e == v) for v in levels]
    cs, ds = [], []
    for _ in range(int(n_boot)):
        idx = np.concatenate([rng.choice(g, g.size, replace=True) for g in groups])
        _, _, d_b, c_b = best(e[idx], y[idx])
        cs.append(c_b)
        ds.append(d_b)
    c_ci = [float(v) for v in np.percentile(cs, [2.5, 97.5])]
    d_ci = [float(v) for v in np.percentile(ds, [2.5, 97.5])]
    delta = aic_l - aic_h
    supported = bool(delta > 2 and d_h > 0 and d_ci[0] > 0 and c_ci[0] <= near <= c_ci[1])
    if supported:
        verdict = (f"a threshold near {near:g} sigma is supported: flat, then a rise of {d_h:.1f} deg/sigma "
                   f"from e = {c_h:.2f} sigma (95 % interval {c_ci[0]:.2f}-{c_ci[1]:.2f}), AIC favours it by "
                   f"{delta:.1f}")
    elif delta <= 2:
        verdict = (f"no threshold: a straight line ({coef[1]:+.1f} deg/sigma) fits as well (AIC difference "
                   f"{delta:.1f} <= 2)")
    elif not (d_h > 0 and d_ci[0] > 0):
        verdict = (f"no rise: the best hinge at e = {c_h:.2f} sigma has slope {d_h:+.1f} deg/sigma after it "
                   f"(95 % interval {d_ci[0]:+.1f} to {d_ci[1]:+.1f})")
    else:
        verdict = (f"a hinge is favoured (AIC by {delta:.1f}) but its breakpoint, e = {c_h:.2f} sigma (95 % "
                   f"interval {c_ci[0]:.2f}-{c_ci[1]:.2f}), is not near {near:g} sigma")
    return {"n": int(n), "line": {"a": float(coef[0]), "b": float(coef[1]), "ssr": ssr_l, "aic": aic_l},
            "hinge": {"a": a_h, "d": d_h, "c": c_h, "ssr": ssr_h, "aic": aic_h, "c_ci": c_ci, "d_ci": d_ci},
            "delta_aic": float(delta), "supported": supported, "verdict": verdict, "near": near,
            "n_boot": int(n_boot)}


def threshold_verdict(delta_aic: float, d: float, d_ci, c: float, c_ci, near: float = 0.5) -> tuple[str, str]:
    """The decision rule of the Fig. 5 test, on given intervals: ``(category, sentence)``.

    The categories (pre-registered in ``studies/fig5-confirmation/PREREGISTRATION.md``):
    ``"supported"`` (Delta AIC > 2, d > 0, d's interval above 0, ``near`` inside c's interval),
    ``"no threshold"`` (Delta AIC <= 2), ``"no rise"`` (d <= 0 or d's interval reaches 0) and
    ``"elsewhere"`` (a rising hinge whose break interval excludes ``near``).

    Example
    -------
    >>> threshold_verdict(10.0, 8.0, [3.0, 12.0], 0.74, [0.29, 0.85])[0]
    'supported'
    >>> threshold_verdict(10.0, 8.0, [3.0, 12.0], 0.84, [0.76, 0.87])[0]
    'elsewhere'
    """
    if delta_aic <= 2:
        return "no threshold", f"no threshold: a straight line fits as well (AIC difference {delta_aic:.1f} <= 2)"
    if not (d > 0 and d_ci[0] > 0):
        return "no rise", (f"no rise: the best hinge at e = {c:.2f} sigma has slope {d:+.1f} deg/sigma after it "
                           f"(95 % interval {d_ci[0]:+.1f} to {d_ci[1]:+.1f})")
    if c_ci[0] <= near <= c_ci[1]:
        return "supported", (f"consistent with {near:g} sigma: flat, then a rise of {d:.1f} deg/sigma from e = {c:.2f} "
                             f"sigma (95 % interval {c_ci[0]:.2f}-{c_ci[1]:.2f}), AIC favours it by {delta_aic:.1f}")
    return "elsewhere", (f"a hinge is favoured (AIC by {delta_aic:.1f}) but its break, e = {c:.2f} sigma (95 % "
                         f"interval {c_ci[0]:.2f}-{c_ci[1]:.2f}), excludes {near:g} sigma")


def seed_bootstrap_threshold(e, y, seeds, *, n_boot: int = 2000, seed: int = 0, near: float = 0.5,
                             point_boot: int = 1000, dip=(0.0, 0.1)) -> dict:
    r"""The Fig. 5 test with intervals that resample whole **seeds** (a cluster bootstrap).

    Why. In a study every seed is one run at *every* elongation, and it is the seed that is
    replicated: a second set of seeds is a second set of whole curves. :func:`fit_threshold`'s
    interval resamples the runs *within each elongation* independently, as if the eleven points
    of a curve were eleven unrelated experiments; it answers "how well is each mean known", not
    "where would the break fall on other seeds". Here each bootstrap sample draws :math:`S` seeds
    with replacement from the :math:`S` seeds there are and takes *all* the runs of every drawn
    seed (a seed drawn twice counts twice), refits the hinge on the same grid, and the 95 %
    intervals of the break :math:`c` and the rise :math:`d` are the 2.5 and 97.5 percentiles
    (Davison & Hinkley 1997, sec. 3.8, the bootstrap for clustered data). Whatever ties the
    elongations of one seed together (the same placement stream, the same floor) stays inside a
    resampled unit.

    The point estimates (line, hinge, Delta AIC) are :func:`fit_threshold`'s; the verdict is
    :func:`threshold_verdict` on the seed intervals. The per-point interval is kept beside them
    (``per_point``) for the comparison. Also the **dip**: :math:`D = \bar y(e_1) - \bar y(e_0)` for
    ``dip = (e_0, e_1)`` (default the fall from e = 0 to 0.1), with its seed interval; ``"dip"``
    when the interval is below 0, ``"bump"`` above, else ``"no clear change"``.

    Parameters
    ----------
    e, y, seeds : (n,) arrays
        Elongation [sigma], angle [deg] and seed of every run.
    n_boot : int
        Seed resamples.
    seed : int
        Seeds the resampling (reproducible).
    near : float
        The break to test [sigma].
    point_boot : int
        Resamples of :func:`fit_threshold`'s per-point interval.

    Returns
    -------
    dict
        ``fit_threshold``'s dict plus ``n_seeds``, ``seed_ci`` {``c``, ``d``}, ``per_point`` {``c``, ``d``},
        ``category``, ``verdict`` (both from the seed intervals), ``per_point_category``, ``dip``
        {``e``, ``value``, ``ci``, ``category``}, ``method``; and two diagnostics that are not part of
        the rule: ``c_near_mass``, the fraction of seed resamples whose best break lies within 0.1 sigma
        of ``near`` (a percentile interval can hold ``near`` while almost no resample puts the break
        there, when the resampled breaks fall in two clusters on either side of it), and ``profile``,
        the profile-likelihood set of the break, :math:`\{c : n \ln(\mathrm{SSR}(c)/\mathrm{SSR}_{\min})
        \le 3.84\}` (its hull, and whether it holds ``near``).

    Example
    -------
    Twenty seeds of a curve flat at 20 deg up to 0.5 sigma then rising 10 deg/sigma; each seed
    shifts its whole curve by a common offset (std 1 deg) plus 0.3 deg of independent noise per run:

    >>> import numpy as np
    >>> rng = np.random.default_rng(3)
    >>> lv = np.linspace(0, 1, 11)
    >>> s = np.repeat(np.arange(20), 11)
    >>> e = np.tile(lv, 20)
    >>> y = 20 + 10 * np.maximum(0, e - 0.5) + rng.normal(0, 1, 20)[s] + rng.normal(0, 0.3, e.size)
    >>> f = seed_bootstrap_threshold(e, y, s, n_boot=300, point_boot=200)
    >>> f["category"], f["n_seeds"], f["seed_ci"]["c"][0] <= 0.5 <= f["seed_ci"]["c"][1]
    ('supported', 20, True)
    """
    e = np.asarray(e, dtype=float)
    y = np.asarray(y, dtype=float)
    sd = np.asarray(seeds)
    ok = np.isfinite(e) & np.isfinite(y)
    e, y, sd = e[ok], y[ok], sd[ok]
    base = fit_threshold(e, y, n_boot=point_boot, seed=seed, near=near)
    out = dict(base)
    out["method"] = ("cluster bootstrap over seeds: every resample draws the seeds with replacement and keeps "
                     "all the runs of each drawn seed")
    units = np.unique(sd)
    out["n_seeds"] = int(units.size)
    if base.get("supported") is None or units.size < 3:
        out.update(category="not tested", seed_ci=None, per_point=None, dip=None)
        return out
    levels = np.unique(e)
    grid = np.arange(levels[0], levels[-1] + 1e-9, 0.01)[:-1] if levels[-1] - levels[0] > 0.02 else levels[:1]
    members = [np.flatnonzero(sd == u) for u in units]
    e0, e1 = dip
    rng = np.random.default_rng(seed)
    cs, ds, dips = [], [], []
    for _ in range(int(n_boot)):
        pick = rng.integers(0, units.size, units.size)
        idx = np.concatenate([members[k] for k in pick])
        ee, yy = e[idx], y[idx]
        if np.unique(ee).size < 3:
            continue
        ssr, a, d = _hinge_fits(ee, yy, grid)
        k = int(np.argmin(ssr))
        cs.append(float(grid[k]))
        ds.append(float(d[k]))
        m0, m1 = np.abs(ee - e0) < 1e-9, np.abs(ee - e1) < 1e-9
        dips.append(float(yy[m1].mean() - yy[m0].mean()) if m0.any() and m1.any() else np.nan)
    pct = lambda v: [float(x) for x in np.nanpercentile(v, [2.5, 97.5])]
    c_ci, d_ci = pct(cs), pct(ds)
    h = base["hinge"]
    out["seed_ci"] = {"c": c_ci, "d": d_ci}
    out["per_point"] = {"c": h["c_ci"], "d": h["d_ci"]}
    out["category"], out["verdict"] = threshold_verdict(base["delta_aic"], h["d"], d_ci, h["c"], c_ci, near)
    out["per_point_category"] = threshold_verdict(base["delta_aic"], h["d"], h["d_ci"], h["c"], h["c_ci"], near)[0]
    m0, m1 = np.abs(e - e0) < 1e-9, np.abs(e - e1) < 1e-9
    if m0.any() and m1.any():
        dv, dci = float(y[m1].mean() - y[m0].mean()), pct(dips)
        cat = "dip" if dci[1] < 0 else ("bump" if dci[0] > 0 else "no clear change")
        out["dip"] = {"e": [e0, e1], "value": dv, "ci": dci, "category": cat}
    else:
        out["dip"] = None
    out["n_boot_seeds"] = int(len(cs))
    # diagnostics, not the rule (reported beside it, labelled exploratory): where the resampled breaks fall,
    # and the profile-likelihood set of the break
    cs_a = np.asarray(cs)
    out["c_near_mass"] = float(np.mean(np.abs(cs_a - near) <= 0.1 + 1e-9)) if cs_a.size else None
    ssr_g, _, _ = _hinge_fits(e, y, grid)
    ssr_g = np.maximum(ssr_g, 1e-300)
    excess = e.size * np.log(ssr_g / ssr_g.min())
    inside = grid[excess <= 3.84]
    k_near = int(np.argmin(np.abs(grid - near)))
    out["profile"] = {"hull": [float(inside.min()), float(inside.max())], "contains_near": bool(excess[k_near] <= 3.84),
                      "near_excess": float(excess[k_near]),
                      "rule": "breaks c with n ln(SSR(c) / SSR_min) <= 3.84 (chi-square, 1 dof, 95 %)"}
    return out


def _load_runs(study: Study, out) -> tuple[dict, list]:
    from .sweep import _read_result

    by, failed = {}, []
    for r in study.readings:
        rows = []
        for e in r.elongations:
            for s in r.seeds:
                p = study.run_path(out, r, e, s)
                res = _read_result(p) if p.exists() else None
                if res is None:
                    continue
                if res.get("status") != "ok":
                    failed.append({"reading": r.name, "elongation": e, "seed": s, "error": res.get("error")})
                    continue
                rows.append((e, s, res))
        by[r.name] = rows
    return by, failed


def summarize_study(study: Study, out, draw: bool = True) -> dict:
    """Collect the runs of ``study`` under ``out``: tables, models, rest and creep, tornado; draw the figures.

    The sample at each (reading, elongation) is one angle per run: the mean of its sides (left and right
    flanks with both walls removed; they share a pile, so they are not counted as independent).
    """
    out = Path(out)
    by, failed = _load_runs(study, out)
    readings = []
    for r in study.readings:
        rows = by[r.name]
        per = [(e, s, run_angles(res), res) for e, s, res in rows]
        table = []
        for e in r.elongations:
            here = [p for p in per if abs(p[0] - e) < 1e-9]
            row = {"elongation": e, "n": len(here)}
            for m in MEASURES:
                v = [p[2][m]["mean"] for p in here if p[2][m]["mean"] is not None]
                row[m] = {"mean": _mean(v), "sem": _sem(v), "std": float(np.std(v, ddof=1)) if len(v) > 1 else None,
                          "n": len(v)}
            for side in ("left", "right"):
                v = [p[2]["window"]["sides"].get(side) for p in here]
                v = [a for a in v if a is not None]
                row[f"window_{side}"] = _mean(v)
            thr = {}
            for k in ("0.01", "0.001", "0.0001"):
                v = [p[3].get("angle_at_threshold", {}).get(k) for p in here]
                v = [a for a in v if a is not None and math.isfinite(a)]
                thr[k] = {"mean": _mean(v), "sem": _sem(v), "n": len(v)}
            row["angle_at_rest_threshold"] = thr
            obs = [p[3].get("observed_after_rest") or 0.0 for p in here]
            creep = [(p[2]["window"]["sides"].get("right") - p[3]["angle_at_rest"]) / o
                     for p, o in zip(here, obs) if o > 0 and p[3].get("angle_at_rest") is not None
                     and p[2]["window"]["sides"].get("right") is not None and math.isfinite(p[3]["angle_at_rest"])]
            row["creep_deg_per_time_unit"] = {"mean": _mean(creep), "sem": _sem(creep), "n": len(creep)}
            row["wall_time_mean"] = _mean([p[3].get("wall_time", 0.0) for p in here])
            table.append(row)
        models = {}
        for m in MEASURES:
            pts = [(p[0], p[2][m]["mean"], p[1]) for p in per if p[2][m]["mean"] is not None]
            if pts:
                ee, yy, ss = np.array(pts).T
                models[m] = fit_threshold(ee, yy, n_boot=study.bootstrap)
                if m == "window":     # the verdict's intervals resample whole seeds (seed_bootstrap_threshold)
                    models["window_seeds"] = seed_bootstrap_threshold(ee, yy, ss, point_boot=study.bootstrap)
            else:
                models[m] = {"n": 0, "supported": None, "verdict": "not tested: no runs"}
        readings.append({"name": r.name, "label": r.label, "control": r.control, "changes": to_jsonable(r.changes),
                         "box_aspect": r.box_aspect, "runs": len(rows), "table": table, "models": models})
    tornado = _tornado(readings)
    summary = {"granular_version": __version__, "study": study.name, "both_walls": study.both_walls,
               "baseline": study.readings[0].name, "runs": sum(x["runs"] for x in readings), "failed": len(failed),
               "failures": failed, "measures": MEASURES, "readings": readings, "tornado": tornado, "figures": []}
    if draw and summary["runs"]:
        for name, fn in (("angles.png", figure_angles), ("tornado.png", figure_tornado),
                         ("measures.png", figure_measures), ("rest.png", figure_rest)):
            try:                       # a figure must never cost the summary
                if fn(summary, out / name):
                    summary["figures"].append(name)
            except Exception as err:   # noqa: BLE001 (recorded)
                summary.setdefault("figure_errors", {})[name] = f"{type(err).__name__}: {err}"
    write_json_atomic(out / "summary.json", summary)
    return summary


def _tornado(readings: list[dict], at=(0.0, 0.5, 1.0), measure: str = "window") -> dict:
    """How far each reading moves the mean angle from the baseline's at ``at`` [deg], with errors."""
    base = readings[0]
    bt = {round(r["elongation"], 6): r[measure] for r in base["table"]}
    rows = []
    for rd in readings[1:]:
        t = {round(r["elongation"], 6): r[measure] for r in rd["table"]}
        for e in at:
            b, x = bt.get(round(e, 6)), t.get(round(e, 6))
            if not b or not x or b["mean"] is None or x["mean"] is None:
                continue
            err = math.sqrt((b["sem"] or 0.0) ** 2 + (x["sem"] or 0.0) ** 2) if (b["sem"] or x["sem"]) else None
            rows.append({"reading": rd["name"], "control": rd["control"], "elongation": e,
                         "delta": x["mean"] - b["mean"], "error": err, "n": x["n"], "n_baseline": b["n"]})
    scatter = {f"{e:g}": {"std": bt[round(e, 6)]["std"], "sem": bt[round(e, 6)]["sem"]}
               for e in at if round(e, 6) in bt and bt[round(e, 6)]["mean"] is not None}
    return {"measure": measure, "baseline": base["name"], "at": list(at), "rows": rows, "seed_scatter": scatter}



# ============================================================================================ figures
def _series(table: list[dict], measure: str):
    rows = [r for r in table if r[measure]["mean"] is not None]
    e = np.array([r["elongation"] for r in rows])
    m = np.array([r[measure]["mean"] for r in rows])
    err = np.array([r[measure]["sem"] if r[measure]["sem"] is not None else np.nan for r in rows])
    n = [r[measure]["n"] for r in rows]
    return e, m, err, n


def _draw_hinge(ax, model: dict, color, lo: float, hi: float):
    if not model.get("hinge"):
        return
    h = model["hinge"]
    x = np.linspace(lo, hi, 101)
    ax.plot(x, h["a"] + h["d"] * np.maximum(0.0, x - h["c"]), color=color, lw=1, ls="--",
            label=f"flat-then-rise fit, break at {h['c']:.2f} σ" + (" (supported)" if model["supported"] else ""))


def figure_angles(summary: dict, path) -> bool:
    """One panel per reading: angle against elongation (mean +- s.e., n runs), the baseline in grey behind,
    and the flat-then-rise fit; controls (not the paper's law) have a hatched background."""
    from ..plotting import pyplot as _plt

    plt = _plt()
    rds = summary["readings"]
    cols = min(3, len(rds))
    rows = math.ceil(len(rds) / cols)
    fig, axes = plt.subplots(rows, cols, figsize=(4.2 * cols, 3.3 * rows), squeeze=False, sharey=True)
    base = rds[0]
    be, bm, berr, _ = _series(base["table"], "window")
    for ax, rd in zip(axes.flat, rds):
        if rd is not base and be.size:
            ax.errorbar(be, bm, yerr=np.nan_to_num(berr), color="0.7", marker="o", ms=3, capsize=2,
                        label=f"baseline ({base['name']})")
        e, m, err, n = _series(rd["table"], "window")
        if e.size:
            ax.errorbar(e, m, yerr=np.nan_to_num(err), color="C3" if rd["control"] else "C0", marker="o", ms=4,
                        capsize=3, label=(f"{rd['name']}: mean ± s.e. of n = "
                                          + (f"{min(n)}" if min(n) == max(n) else f"{min(n)}-{max(n)}") + " runs")
                        if min(n) > 1 else f"{rd['name']}: one run per point, no spread")
            _draw_hinge(ax, rd["models"]["window"], "C3" if rd["control"] else "C0", e.min(), e.max())
        title = rd["name"] + (" (control: not the paper's law)" if rd["control"] else "")
        ax.set_title(title, fontsize=9)
        if rd["control"]:
            ax.set_facecolor("#fff4f0")
        ax.set_xlabel("elongation e / σ")
        ax.legend(fontsize=6, loc="upper left")
        ax.grid(alpha=0.3)
    for ax in axes[:, 0]:
        ax.set_ylabel("angle of repose / deg (10-90 % fit)")
    for ax in list(axes.flat)[len(rds):]:
        ax.set_visible(False)
    # on one line when the row of panels is wide enough, else the note on a second line (two panels: 8.4 in)
    sep = " " if cols >= 3 else "\n"
    fig.suptitle(f"study {summary['study']}: angle of repose against elongation, per reading"
                 + (f"{sep}(both walls removed: mean of the two flanks per run)" if summary["both_walls"] else ""),
                 fontsize=10)
    fig.tight_layout(rect=(0, 0, 1, 1 - (0.35 if sep == " " else 0.6) / (3.3 * rows)))
    fig.savefig(path, dpi=130)
    plt.close(fig)
    return True


def figure_tornado(summary: dict, path) -> bool:
    """How many degrees each reading moves the mean angle from the baseline's, at e = 0, 0.5 and 1.0,
    against the baseline's seed scatter (grey: +- one run's standard deviation; dark: +- its s.e.)."""
    from ..plotting import pyplot as _plt

    t = summary["tornado"]
    if not t["rows"]:
        return False
    plt = _plt()
    names = [r["name"] for r in summary["readings"][1:]]
    at = [e for e in t["at"] if any(abs(r["elongation"] - e) < 1e-9 for r in t["rows"])]   # (no empty panel)
    fig, axes = plt.subplots(1, len(at), figsize=(3.6 * max(len(at), 2), 0.45 * len(names) + 2.0), sharey=True,
                             sharex=True, squeeze=False)
    key = {n: i for i, n in enumerate(names)}
    for ax, e in zip(axes[0], at):
        sc = t["seed_scatter"].get(f"{e:g}")
        if sc and sc["std"] is not None:
            ax.axvspan(-sc["std"], sc["std"], color="0.9", label="baseline: ± 1 std of one run")
        if sc and sc["sem"] is not None:
            ax.axvspan(-sc["sem"], sc["sem"], color="0.75", label="baseline: ± s.e. of its mean")
        for r in (r for r in t["rows"] if abs(r["elongation"] - e) < 1e-9):
            y = key[r["reading"]]
            ax.barh(y, r["delta"], color="C3" if r["control"] else "C0", height=0.6)
            if r["error"] is not None:
                ax.errorbar(r["delta"], y, xerr=r["error"], color="k", capsize=2, lw=1)
        ax.axvline(0.0, color="k", lw=0.8)
        ax.set_title(f"e = {e:g} σ", fontsize=9)
        ax.set_xlabel(f"angle − {t['baseline']}'s / deg")
        ax.grid(axis="x", alpha=0.3)
    axes[0][0].set_yticks(range(len(names)), names, fontsize=8)
    axes[0][0].invert_yaxis()
    handles, labels = axes[0][0].get_legend_handles_labels()
    fig.legend(handles, labels, fontsize=7, loc="lower center", ncol=2, frameon=False)
    fig.suptitle("what each reading does to the angle (bars: difference of means ± combined s.e.; red: controls)",
                 fontsize=9)
    fig.tight_layout(rect=(0, 0.08, 1, 1))
    fig.savefig(path, dpi=130)
    plt.close(fig)
    return True


def figure_measures(summary: dict, path) -> bool:
    """The baseline's angle against elongation by each measure of :data:`MEASURES` (same piles)."""
    from ..plotting import pyplot as _plt

    plt = _plt()
    base = summary["readings"][0]
    fig, ax = plt.subplots(figsize=(6, 4.2))
    for k, (m, what) in enumerate(MEASURES.items()):
        e, mean, err, _ = _series(base["table"], m)
        if e.size:
            ax.errorbar(e + (k - 1) * 0.008, mean, yerr=np.nan_to_num(err), marker="os^"[k], capsize=3,
                        label=f"{m}: {what.split(':')[0].split('(')[0].strip()}")
    ax.set_xlabel("elongation e / σ")
    ax.set_ylabel("angle / deg")
    ax.set_title(f"{base['name']}: one set of piles, three measurements (mean ± s.e.)", fontsize=9)
    ax.legend(fontsize=7)
    ax.grid(alpha=0.3)
    fig.tight_layout()
    fig.savefig(path, dpi=130)
    plt.close(fig)
    return True


def figure_rest(summary: dict, path) -> bool:
    """The baseline's angle against elongation as measured when the kinetic energy per grain first fell
    below 1e-2, 1e-3 and 1e-4 m g sigma (when is a creeping pile "at rest"?)."""
    from ..plotting import pyplot as _plt

    base = summary["readings"][0]
    plt = _plt()
    fig, ax = plt.subplots(figsize=(6, 4.2))
    drawn = False
    for k, thr in enumerate(("0.01", "0.001", "0.0001")):
        rows = [r for r in base["table"] if r["angle_at_rest_threshold"][thr]["mean"] is not None]
        if not rows:
            continue
        e = np.array([r["elongation"] for r in rows])
        m = np.array([r["angle_at_rest_threshold"][thr]["mean"] for r in rows])
        err = np.array([r["angle_at_rest_threshold"][thr]["sem"] or 0.0 for r in rows])
        ax.errorbar(e + (k - 1) * 0.008, m, yerr=err, marker="os^"[k], capsize=3,
                    label=f"kinetic energy per grain < {float(thr):g} m g σ")
        drawn = True
    if not drawn:
        plt.close(fig)
        return False
    ax.set_xlabel("elongation e / σ")
    ax.set_ylabel("angle when first below the threshold / deg")
    ax.set_title(f"{base['name']}: the angle (right flank) depends on when the pile is called at rest", fontsize=9)
    ax.legend(fontsize=7)
    ax.grid(alpha=0.3)
    fig.tight_layout()
    fig.savefig(path, dpi=130)
    plt.close(fig)
    return True


def load_config(path):
    """Read a scene, sweep or study file, whichever it is (a ``[sweep]`` table makes it a sweep, a
    ``[study]`` or ``[[reading]]`` table a study).

    Returns ``("scene", (scene, run))``, ``("sweep", SweepConfig)`` or ``("study", Study)``;
    ``granular check-config`` uses it. It lives here, above :mod:`granular.experiments.config`
    (scenes and sweeps), because a study is built from both: the two modules import one way only.
    """
    from .config import loads_scene, loads_sweep, parse_toml, read_config_text

    data, source = read_config_text(path)
    doc = parse_toml(data, source)
    if "study" in doc or "reading" in doc:
        return "study", loads_study(data, source)
    if "sweep" in doc:
        return "sweep", loads_sweep(data, source)
    return "scene", loads_scene(data, source)
