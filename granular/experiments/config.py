r"""Configuration files: a scene, or a sweep over it, in TOML, checked completely before any work starts.

A **scene file** has a ``[scene]`` table (the fields of :class:`~granular.experiments.presets.PaperScene`) and an
optional ``[run]`` table (the seed and the experiment's options)::

    [scene]
    elongation = 0.6         # e / sigma
    n_grains = 300

    [run]
    experiment = "repose"    # or "tilt"
    seed = 1

A **sweep file** has ``[scene]`` (the base scene, without ``elongation``) and ``[sweep]``::

    [scene]
    n_grains = 300

    [sweep]
    elongations = "0:1:0.1"  # or a list, [0.0, 0.3, 0.6]
    seeds = 5                # seeds 1..5 (first_seed = 1), or a list, [1, 7, 42]
    kind = "repose"          # or "tilt"

Every key not given takes its default (:data:`RUN_OPTIONS`, :data:`SWEEP_OPTIONS`, and the
:class:`~granular.experiments.presets.PaperScene` defaults). Loading checks the TOML syntax, unknown keys (with the
nearest valid key as a suggestion), types (a bool is not a number, ``300.0`` is not a count), ranges and
the combinations (a box too narrow for the grains, a floor shorter than the box, ...); every problem is
a :class:`~granular.errors.GranularError` whose message names the file, the dotted key, the value, the
rule and a fix. The command line uses these files with ``--config`` (its flags override the file) and
``granular check-config FILE`` prints the resolved configuration. The page *Configuration files* of the
documentation lists every key.

Example
-------
>>> scene, run = loads_scene('''
... [scene]
... elongation = 0.3
... n_grains = 60
... box_width = 10.0
... floor_length = 50.0
... [run]
... seed = 7
... ''')
>>> scene.elongation, scene.n_grains, run["seed"], run["out"]
(0.3, 60, 7, 'out')
>>> loads_scene('[scene]\nelongaton = 0.3', source="my.toml")
Traceback (most recent call last):
...
granular.errors.GranularError: my.toml: unknown key scene.elongaton (= 0.3); did you mean scene.elongation? ...
>>> loads_scene(to_toml(scene, run)) == (scene, run)       # a resolved configuration reads back the same
True
"""

from __future__ import annotations

import dataclasses
import difflib
import math
import re
import tomllib
from dataclasses import dataclass, field
from numbers import Real
from pathlib import Path

from .._version import __version__
from ..errors import GranularError
from ..io import write_text_atomic
from .presets import PaperScene, _combined, validate_scene

__all__ = ["load_scene", "loads_scene", "load_sweep", "loads_sweep", "SweepConfig", "parse_toml", "toml_table",
           "check_keys", "read_config_text", "toml_value",
           "to_toml", "dump", "validate_run", "validate_sweep", "expand_range", "RUN_OPTIONS",
           "SWEEP_OPTIONS", "SCENE_KEYS", "MAX_SWEEP_POINTS", "MAX_SEEDS"]

#: the fields of :class:`~granular.experiments.presets.PaperScene`, the keys of a ``[scene]`` table
SCENE_KEYS = tuple(f.name for f in dataclasses.fields(PaperScene))

#: ``[run]`` keys of a scene file: (type, default, rule). The defaults are those of the command line.
RUN_OPTIONS = {
    "experiment": ("str", None, '"repose" or "tilt"; not set: whichever command runs the file (granular '
                                'repose / tilt; the command also overrides it)'),
    "seed": ("int", 1, "0 <= seed < 2**63; seeds the pour (positions, angles) and the random grain classes"),
    "both_walls": ("bool", False, "repose only: remove both side walls and report left and right angles"),
    "rate": ("float", 0.05, "tilt only: > 0, degrees per sqrt(sigma/g)"),
    "mode": ("str", "gravity", 'tilt only: "gravity" (turn gravity) or "walls" (turn floor and left wall)'),
    "avalanche_threshold": ("float", 1e-2, "tilt only: > 0, kinetic energy per grain / (m g sigma) that counts "
                                           "as an avalanche; must exceed scene.rest_threshold when tilting"),
    "out": ("str", "out", "output directory, relative to the current directory; not empty"),
}

#: ``[sweep]`` keys of a sweep file: (type, default, rule); ``workers`` defaults to the number of CPUs.
SWEEP_OPTIONS = {
    "elongations": ("list of float or str", "0:1:0.1", 'e / sigma >= 0; a list or "START:STOP:STEP" (STOP '
                                                       'included); distinct to 3 decimals (one file per run)'),
    "seeds": ("int or list of int", 5, "a count N >= 1 (seeds first_seed .. first_seed + N - 1) or a list of "
                                       "distinct seeds >= 0"),
    "first_seed": ("int", 1, ">= 0; only with seeds as a count (not with a list)"),
    "kind": ("str", "repose", '"repose" or "tilt" (the tilting test after each repose run)'),
    "rate": ("float", 0.05, 'kind = "tilt" only: > 0, degrees per sqrt(sigma/g)'),
    "workers": ("int", None, "1 to 1024 processes; not set: the number of CPUs; not with scheduler"),
    "out": ("str", "out", "output directory (runs/, summary.json, figures); not empty"),
    "retry_failed": ("bool", False, "re-run the runs recorded as failed"),
    "scheduler": ("str", None, 'Dask scheduler address, e.g. "tcp://10.0.0.5:8786" (needs granular[distributed])'),
}

#: the most elongations a sweep may have
MAX_SWEEP_POINTS = 10_000
#: the most seeds a sweep may have
MAX_SEEDS = 10_000
_MAX_SEED = 2**63
_MAX_WORKERS = 1024

#: keys a user may put in the wrong table: where they belong instead
_ELSEWHERE = {
    "scene": {**{k: f"[run] {k}" for k in RUN_OPTIONS if k != "out"},
              **{k: f"[sweep] {k}" for k in SWEEP_OPTIONS}, "out": "[run] out (or [sweep] out)",
              "elongations": "[sweep] elongations", "quick": "the command line (--quick)"},
    "run": {**{k: f"[scene] {k}" for k in SCENE_KEYS}, "seeds": "[sweep] seeds in a sweep file",
            "kind": "[sweep] kind in a sweep file"},
    "sweep": {**{k: f"[scene] {k}" for k in SCENE_KEYS}, "elongation": "sweep.elongations (a list)",
              "seed": "sweep.seeds (a count or a list)", "experiment": 'sweep.kind ("repose" or "tilt")',
              "mode": "a scene file's [run] table (a sweep always tilts gravity)"},
}


# ============================================================================================ messages
def _show(value) -> str:
    """A value as in the file (TOML spelling where possible), at most ~80 characters."""
    try:
        text = toml_value(value)
    except TypeError:
        text = repr(value)
    return text if len(text) <= 80 else text[:38] + " ... " + text[-37:]


def _bad(owner: str, key: str, rule: str, value, fix: str) -> GranularError:
    return GranularError(f"{owner}: {key} must be {rule}, got {_show(value)}; {fix}")


def _is_number(v) -> bool:
    return isinstance(v, Real) and not isinstance(v, bool)


def _number(owner, key, value, fix, *, positive=False, nonnegative=False) -> float:
    rule = "> 0 and finite" if positive else ">= 0 and finite" if nonnegative else "finite"
    if not _is_number(value):
        raise _bad(owner, key, f"a number ({rule}; true/false and strings are not numbers)", value, fix)
    try:
        v = float(value)
    except OverflowError:
        raise _bad(owner, key, f"{rule} (within the float64 range)", value, fix) from None
    if not math.isfinite(v) or (positive and v <= 0) or (nonnegative and v < 0):
        raise _bad(owner, key, rule, value, fix)
    return v


def _integer(owner, key, value, low, high, fix) -> int:
    if isinstance(value, bool) or not isinstance(value, int) or not low <= value <= high:
        what = "an integer" + ("" if isinstance(value, int) and not isinstance(value, bool)
                               else " (write it without a decimal point)" if isinstance(value, float) else "")
        raise _bad(owner, key, f"{what} in [{low}, {high:_}]", value, fix)
    return int(value)


def _flag(owner, key, value, fix) -> bool:
    if not isinstance(value, bool):
        raise _bad(owner, key, "true or false (TOML booleans are lower case and unquoted)", value, fix)
    return value


def _choice(owner, key, value, choices, fix) -> str:
    if not isinstance(value, str) or value not in choices:
        raise _bad(owner, key, "one of " + ", ".join(f'"{c}"' for c in choices), value, fix)
    return value


def _text(owner, key, value, fix, *, spaces=True) -> str:
    if not isinstance(value, str) or not value.strip() or (not spaces and any(c.isspace() for c in value)):
        rule = "a non-empty string" + ("" if spaces else " without spaces")
        raise _bad(owner, key, rule, value, fix)
    return value


# ============================================================================================ run options
def validate_run(values: dict, scene: PaperScene, owner: str = "run", names: dict | None = None) -> dict:
    """Check the run options of one experiment (the ``[run]`` table) against ``scene``; return them normalised.

    A tilt-only key away from its default with ``experiment = "repose"``, or ``both_walls = true`` with
    ``"tilt"``, is an error (it would be ignored); with ``experiment`` not set (None) both kinds may be given.

    Parameters
    ----------
    values : dict
        Every key of :data:`RUN_OPTIONS`.
    scene : PaperScene
        The scene they run on (for ``experiment = "tilt"``, ``avalanche_threshold`` must exceed its
        ``rest_threshold``).
    owner, names : str, dict
        The start of each message and the shown name of each key (e.g. ``run.seed``).

    Example
    -------
    >>> from granular.experiments.presets import PaperScene
    >>> run = {k: v[1] for k, v in RUN_OPTIONS.items()}
    >>> validate_run({**run, "seed": 3}, PaperScene())["seed"]
    3
    >>> validate_run({**run, "seed": True}, PaperScene())
    Traceback (most recent call last):
    ...
    granular.errors.GranularError: run: seed must be an integer in [0, 9_223_372_036_854_775_808], got true; ...
    """
    names = names or {}
    key = {k: names.get(k, k) for k in RUN_OPTIONS}
    out = {}
    exp = values["experiment"]
    out["experiment"] = None if exp is None else _choice(owner, key["experiment"], exp, ("repose", "tilt"),
                                                         'write experiment = "repose" or "tilt"')
    out["seed"] = _integer(owner, key["seed"], values["seed"], 0, _MAX_SEED, "pass a seed such as 1")
    out["both_walls"] = _flag(owner, key["both_walls"], values["both_walls"], "write both_walls = true or false")
    out["rate"] = _number(owner, key["rate"], values["rate"], "pass a tilt rate in degrees per sqrt(sigma/g), "
                          "e.g. 0.05", positive=True)
    out["mode"] = _choice(owner, key["mode"], values["mode"], ("gravity", "walls"),
                          'write mode = "gravity" (the adiabatic limit) or "walls"')
    out["avalanche_threshold"] = _number(owner, key["avalanche_threshold"], values["avalanche_threshold"],
                                         "pass a kinetic energy per grain in m g sigma, e.g. 0.01", positive=True)
    out["out"] = _text(owner, key["out"], values["out"], 'pass a directory, e.g. out = "out"')
    if out["experiment"] == "repose":
        extra = [k for k in ("rate", "mode", "avalanche_threshold") if out[k] != RUN_OPTIONS[k][1]]
        if extra:
            raise GranularError(f"{owner}: {', '.join(key[k] for k in extra)} must be left at the default with "
                                f'{key["experiment"]} = "repose" (tilt-only options), got '
                                f"{', '.join(f'{key[k]} = {_show(out[k])}' for k in extra)}; drop them or set "
                                'experiment = "tilt"')
    elif out["experiment"] == "tilt" and out["both_walls"]:
        raise GranularError(f"{owner}: {key['both_walls']} = true only applies to the repose experiment, got it "
                            f'with {key["experiment"]} = "tilt"; drop it (the tilting test keeps the left wall)')
    if out["experiment"] == "tilt" and out["avalanche_threshold"] <= scene.rest_threshold:
        raise GranularError(f"{owner}: {key['avalanche_threshold']} ({out['avalanche_threshold']:g}) must exceed "
                            f"the scene's rest_threshold ({scene.rest_threshold:g}), or a pile at rest already "
                            "counts as an avalanche; e.g. avalanche_threshold = 0.01")
    return out


# ============================================================================================ sweeps
def expand_range(text: str, owner: str = "expand_range", key: str = "elongations") -> list[float]:
    """``"0:1:0.25"`` -> ``[0.0, 0.25, 0.5, 0.75, 1.0]`` (STOP included); ``"0.2, 0.6"`` -> ``[0.2, 0.6]``.

    START, STOP and STEP must be finite, ``STEP > 0``, ``STOP >= START`` and the range at most
    :data:`MAX_SWEEP_POINTS` long.

    Example
    -------
    >>> expand_range("0:1:0.25")
    [0.0, 0.25, 0.5, 0.75, 1.0]
    >>> expand_range("0:1:0")
    Traceback (most recent call last):
    ...
    granular.errors.GranularError: expand_range: elongations must be "START:STOP:STEP" (finite, STEP > 0, STOP >= START) or a comma list of numbers, got "0:1:0"; e.g. "0:1:0.1"
    """
    fix = 'e.g. "0:1:0.1"'
    rule = '"START:STOP:STEP" (finite, STEP > 0, STOP >= START) or a comma list of numbers'
    if not isinstance(text, str):
        raise _bad(owner, key, rule, text, fix)
    try:
        if ":" in text:
            a, b, s = (float(v) for v in text.split(":"))
            if not all(math.isfinite(v) for v in (a, b, s)) or s <= 0 or b < a:
                raise ValueError
            count = (b - a) / s
            if not count < MAX_SWEEP_POINTS:
                raise _bad(owner, key, f"a range of at most {MAX_SWEEP_POINTS:_} points", text,
                           "use a larger STEP")
            n = int(math.floor(count + 1e-9))
            return [round(a + k * s, 10) for k in range(n + 1)]
        values = [float(v) for v in text.split(",") if v.strip()]
        if not values:
            raise ValueError
        return values
    except GranularError:
        raise
    except ValueError:
        raise _bad(owner, key, rule, text, fix) from None


@dataclass(frozen=True)
class SweepConfig:
    """A validated sweep: the base scene, the elongations and seeds, and how to run them.

    Built by :func:`load_sweep`; :meth:`to_toml` writes it back (every value explicit).

    Example
    -------
    >>> cfg = loads_sweep('[sweep]\\nelongations = [0.0, 0.6]\\nseeds = 2\\nworkers = 1')
    >>> cfg.elongations, cfg.seeds, cfg.kind, len(cfg)
    ((0.0, 0.6), (1, 2), 'repose', 4)
    """

    scene: PaperScene = field(default_factory=PaperScene)
    elongations: tuple = (0.0, 0.1, 0.2, 0.3, 0.4, 0.5, 0.6, 0.7, 0.8, 0.9, 1.0)
    seeds: tuple = (1, 2, 3, 4, 5)
    kind: str = "repose"
    rate: float = 0.05
    workers: int | None = None
    out: str = "out"
    retry_failed: bool = False
    scheduler: str | None = None

    def __len__(self) -> int:
        """The number of runs: elongations x seeds."""
        return len(self.elongations) * len(self.seeds)

    def to_toml(self) -> str:
        """The sweep as a TOML document that :func:`loads_sweep` reads back to an equal :class:`SweepConfig`."""
        return to_toml(self)


def validate_sweep(values: dict, scene_values: dict, owner: str = "sweep", names: dict | None = None) -> SweepConfig:
    """Check the options of a sweep and every scene it makes (one per elongation); return a :class:`SweepConfig`.

    The combinations: ``rate`` away from its default needs ``kind = "tilt"``, ``first_seed`` away from its
    default needs ``seeds`` as a count, ``workers`` and ``scheduler`` exclude each other, and the
    elongations must differ to 3 decimals (each run's file is named after its elongation).

    Parameters
    ----------
    values : dict
        Every key of :data:`SWEEP_OPTIONS` (``workers`` and ``scheduler`` may be None).
    scene_values : dict
        Every field of :class:`~granular.experiments.presets.PaperScene` (its ``elongation`` is replaced).
    owner, names : str, dict
        The start of each message; the shown name of each sweep key and scene field.

    Example
    -------
    >>> import dataclasses
    >>> from granular.experiments.presets import PaperScene
    >>> opts = {k: v[1] for k, v in SWEEP_OPTIONS.items()}
    >>> cfg = validate_sweep({**opts, "seeds": [3, 9]}, dataclasses.asdict(PaperScene()))
    >>> cfg.seeds, cfg.elongations[-1]
    ((3, 9), 1.0)
    """
    names = names or {}
    key = {k: names.get(k, k) for k in SWEEP_OPTIONS}
    es = values["elongations"]
    if isinstance(es, str):
        es = expand_range(es, owner, key["elongations"])
    elif isinstance(es, (list, tuple)):
        es = list(es)
        for k, e in enumerate(es):    # a TOML number (its range: validate_scene below, the grains' rule)
            if not _is_number(e):
                raise _bad(owner, f"{key['elongations']}[{k}]", "a number (true/false and strings are not numbers)",
                           e, "pass e / sigma >= 0, e.g. 0.6")
    else:
        raise _bad(owner, key["elongations"], 'a list of numbers or a range "START:STOP:STEP"', es,
                   'e.g. elongations = [0.0, 0.6] or "0:1:0.1"')
    if not es or len(es) > MAX_SWEEP_POINTS:
        raise _bad(owner, key["elongations"], f"1 to {MAX_SWEEP_POINTS:_} values", values["elongations"],
                   "e.g. elongations = [0.0, 0.6]")
    seeds = values["seeds"]
    if isinstance(seeds, (list, tuple)):
        if values["first_seed"] != SWEEP_OPTIONS["first_seed"][1]:
            raise GranularError(f"{owner}: {key['first_seed']} only applies when {key['seeds']} is a count, got "
                                f"{key['seeds']} = {_show(seeds)}; drop first_seed or give seeds as a number")
        seeds = [_integer(owner, f"{key['seeds']}[{k}]", s, 0, _MAX_SEED, "pass seeds >= 0, e.g. [1, 2, 3]")
                 for k, s in enumerate(seeds)]
        if not seeds or len(seeds) > MAX_SEEDS:
            raise _bad(owner, key["seeds"], f"a list of 1 to {MAX_SEEDS:_} seeds", values["seeds"],
                       "e.g. seeds = [1, 2, 3]")
        if len(set(seeds)) != len(seeds):
            dup = next(s for s in seeds if seeds.count(s) > 1)
            raise GranularError(f"{owner}: {key['seeds']} must be distinct, got {dup} twice; a seed twice would "
                                "run (and count) the same run twice; drop the duplicate")
    else:
        count = _integer(owner, key["seeds"], seeds, 1, MAX_SEEDS,
                         "pass the number of seeds per elongation, e.g. 5, or a list of seeds")
        first = _integer(owner, key["first_seed"], values["first_seed"], 0, _MAX_SEED - MAX_SEEDS,
                         "pass the first seed, e.g. 1")
        seeds = list(range(first, first + count))
    kind = _choice(owner, key["kind"], values["kind"], ("repose", "tilt"), 'write kind = "repose" or "tilt"')
    rate = _number(owner, key["rate"], values["rate"], "pass a tilt rate in degrees per sqrt(sigma/g), e.g. 0.05",
                   positive=True)
    if kind == "repose" and rate != SWEEP_OPTIONS["rate"][1]:
        raise GranularError(f'{owner}: {key["rate"]} only applies to kind = "tilt", got it with {key["kind"]} = '
                            '"repose"; drop rate or set kind = "tilt"')
    workers = values["workers"]
    if workers is not None:
        workers = _integer(owner, key["workers"], workers, 1, _MAX_WORKERS, "pass a number of processes, e.g. 2")
    scheduler = values["scheduler"]
    if scheduler is not None:
        scheduler = _text(owner, key["scheduler"], scheduler, 'pass an address, e.g. "tcp://10.0.0.5:8786"',
                          spaces=False)
        if workers is not None:
            raise GranularError(f"{owner}: {key['workers']} has no effect with {key['scheduler']} (the Dask "
                                "cluster has its own workers); drop one of them")
    retry = _flag(owner, key["retry_failed"], values["retry_failed"], "write retry_failed = true or false")
    out = _text(owner, key["out"], values["out"], 'pass a directory, e.g. out = "sweep"')

    snames = {f: names.get(f, f) for f in SCENE_KEYS}
    # every run's scene, before any run starts: this is where each elongation is checked (once)
    base = validate_scene({**scene_values, "elongation": es[0]}, owner,
                          {**snames, "elongation": f"{key['elongations']}[0]"})
    es = [base["elongation"]] + [
        validate_scene({**base, "elongation": e}, owner, {**snames, "elongation": f"{key['elongations']}[{k}]"})
        ["elongation"] for k, e in enumerate(es[1:], start=1)]
    labels = {}
    for k, e in enumerate(es):     # each run's file is runs/e<e:.3f>_seed<s>.json
        label = f"{e:.3f}"
        if label in labels:
            raise GranularError(f"{owner}: {key['elongations']}[{labels[label]}] = {es[labels[label]]!r} and "
                                f"[{k}] = {e!r} must differ to 3 decimals (both would write runs/e{label}_seed*.json); "
                                "drop the duplicate")
        labels[label] = k
    return SweepConfig(scene=PaperScene.from_validated(base), elongations=tuple(es), seeds=tuple(seeds), kind=kind, rate=rate,
                       workers=workers, out=out, retry_failed=retry, scheduler=scheduler)


# ============================================================================================ reading
def parse_toml(text, source: str) -> dict:
    """Parse the TOML ``text`` (str or UTF-8 bytes) of the file ``source``; a syntax error is a one-line
    :class:`~granular.errors.GranularError` naming the file, the line and the column.

    >>> parse_toml('[scene]\\ngrains = 300', "a.toml")
    {'scene': {'grains': 300}}
    """
    if isinstance(text, bytes):
        try:
            text = text.decode("utf-8")
        except UnicodeDecodeError as err:
            raise GranularError(f"{source}: not UTF-8 text (byte {err.start}); save the file as UTF-8") from None
    if not isinstance(text, str):
        raise GranularError(f"{source}: a TOML document must be str or bytes, got {type(text).__name__}")
    try:
        return tomllib.loads(text)
    except tomllib.TOMLDecodeError as err:
        msg = str(err)
        m = re.search(r"line (\d+)", msg)
        where = ""
        if m:
            lines = text.splitlines()
            n = int(m.group(1))
            if 1 <= n <= len(lines):
                where = f": {lines[n - 1].strip()[:60]!r}"
        raise GranularError(f"{source}: not valid TOML: {msg}{where}; fix the syntax (key = value, strings in "
                            "double quotes, tables as [scene], true/false in lower case)") from None


def toml_table(doc: dict, name: str, source: str) -> dict:
    """The table ``[name]`` of a parsed file (``{}`` if absent); refused if ``name`` is not a table.

    >>> toml_table({"scene": {"grains": 300}}, "scene", "a.toml"), toml_table({}, "run", "a.toml")
    ({'grains': 300}, {})
    """
    t = doc.get(name, {})
    if not isinstance(t, dict):
        raise GranularError(f"{source}: {name} must be a table (a line [{name}] followed by key = value lines), "
                            f"got {name} = {_show(t)}; write [{name}] on its own line")
    return t


def check_keys(table: dict, name: str, valid, source: str) -> None:
    """Refuse the unknown keys of a table, all of them in one error (one line each)."""
    problems = []
    for k, v in table.items():
        if k in valid:
            continue
        hint = ""
        close = difflib.get_close_matches(k, list(valid), n=1, cutoff=0.6)
        if k in _ELSEWHERE.get(name, {}):
            hint = f"; {k} belongs in {_ELSEWHERE[name][k]}."
        elif close:
            hint = f"; did you mean {name}.{close[0]}?"
        else:
            hint = "; check the spelling."
        kind = "table" if isinstance(v, dict) else "key"
        problems.append(GranularError(f"{source}: unknown {kind} {name}.{k} (= {_show(v)}){hint} The keys of "
                                      f"[{name}] are: {', '.join(valid)}"))
    if problems:
        raise _combined(source, problems)


def _check_tables(doc: dict, tables: tuple, source: str, what: str) -> None:
    for k, v in doc.items():
        if k in tables:
            continue
        if not isinstance(v, dict):
            home = ("scene" if k in SCENE_KEYS else "run" if k in RUN_OPTIONS and "run" in tables
                    else "sweep" if k in SWEEP_OPTIONS and "sweep" in tables else None)
            where = f"; put it under [{home}]" if home else ""
            raise GranularError(f"{source}: key {k} (= {_show(v)}) is outside any table{where}; a {what} file has "
                                f"the tables {', '.join('[' + t + ']' for t in tables)}")
        close = difflib.get_close_matches(k, list(tables), n=1, cutoff=0.6)
        hint = f" (did you mean [{close[0]}]?)" if close else ""
        if k == "sweep" and "sweep" not in tables:
            hint = " (a sweep file is read with load_sweep or granular sweep --config)"
        if k == "run" and "run" not in tables:
            hint = " (a sweep file puts seeds, kind and rate in [sweep])"
        raise GranularError(f"{source}: unknown table [{k}]{hint}; a {what} file has the tables "
                            f"{', '.join('[' + t + ']' for t in tables)}")


def _scene_part(doc: dict, source: str, sweep: bool, problems: list | None = None) -> tuple[dict, dict]:
    """The [scene] values (defaults filled in) and their names; with ``problems`` a list, unknown keys are
    recorded there and left out, so that the known values are still checked (all errors at once)."""
    given = toml_table(doc, "scene", source)
    if problems is None:
        check_keys(given, "scene", SCENE_KEYS, source)
    else:
        try:
            check_keys(given, "scene", SCENE_KEYS, source)
        except GranularError as err:
            problems.append(err)
            given = {k: v for k, v in given.items() if k in SCENE_KEYS}
    if sweep and "elongation" in given:
        raise GranularError(f"{source}: scene.elongation = {_show(given['elongation'])} is replaced by each value "
                            "of sweep.elongations in a sweep file; drop it from [scene] and list the values in "
                            "[sweep] elongations")
    values = {**{f.name: f.default for f in dataclasses.fields(PaperScene)}, **given}
    return values, {f: f"scene.{f}" for f in SCENE_KEYS}


def loads_scene(text, source: str = "<string>") -> tuple[PaperScene, dict]:
    """Read a scene configuration from a TOML string; return ``(scene, run)``.

    ``run`` holds every key of :data:`RUN_OPTIONS`, the defaults filled in. ``source`` names the
    document in error messages (:func:`load_scene` passes the path).

    Example
    -------
    >>> scene, run = loads_scene('[scene]\\ngrain_class = "B"\\ndiameter2 = 0.7')
    >>> scene.grain_class, scene.diameter2, run["out"]
    ('B', 0.7, 'out')
    >>> loads_scene('[scene]\\ngrain_class = "B"')
    Traceback (most recent call last):
    ...
    granular.errors.GranularError: <string>: class B needs scene.diameter2 (the second diameter / sigma), got none; pass e.g. diameter2 = 0.7
    """
    doc = parse_toml(text, source)
    _check_tables(doc, ("scene", "run"), source, "scene")
    problems = []                         # every problem of the file in one error, [scene] and [run]
    scene = None
    try:
        values, names = _scene_part(doc, source, sweep=False, problems=problems)
        scene = PaperScene.from_validated(validate_scene(values, source, names))
    except GranularError as err:
        problems.append(err)
    run = None
    try:
        given = toml_table(doc, "run", source)
        check_keys(given, "run", tuple(RUN_OPTIONS), source)
        run = validate_run({**{k: v[1] for k, v in RUN_OPTIONS.items()}, **given},
                           scene if scene is not None else PaperScene(), source, {k: f"run.{k}" for k in RUN_OPTIONS})
    except GranularError as err:
        problems.append(err)
    if problems:
        raise _combined(source, problems)
    return scene, run


def load_scene(path) -> tuple[PaperScene, dict]:
    """Read a scene file (``[scene]`` and optionally ``[run]``); return ``(scene, run)`` (see :func:`loads_scene`).

    Example
    -------
    >>> import pathlib, tempfile
    >>> p = pathlib.Path(tempfile.mkdtemp()) / "scene.toml"
    >>> _ = p.write_text('[scene]\\nn_grains = 0\\n')
    >>> load_scene(p)
    Traceback (most recent call last):
    ...
    granular.errors.GranularError: .../scene.toml: scene.n_grains must be a positive int in [1, 1_000_000], got 0; pass the number of grains, e.g. n_grains = 300
    """
    doc_text, source = read_config_text(path)
    return loads_scene(doc_text, source)


def loads_sweep(text, source: str = "<string>") -> SweepConfig:
    """Read a sweep configuration (``[scene]`` and ``[sweep]``) from a TOML string; see :func:`load_sweep`."""
    doc = parse_toml(text, source)
    _check_tables(doc, ("scene", "sweep"), source, "sweep")
    values, names = _scene_part(doc, source, sweep=True)
    given = toml_table(doc, "sweep", source)
    check_keys(given, "sweep", tuple(SWEEP_OPTIONS), source)
    opts = {k: v[1] for k, v in SWEEP_OPTIONS.items()}
    return validate_sweep({**opts, **given}, values, source, {**names, **{k: f"sweep.{k}" for k in SWEEP_OPTIONS}})


def load_sweep(path) -> SweepConfig:
    """Read a sweep file; every run's scene is checked before anything runs.

    Example
    -------
    >>> import pathlib, tempfile
    >>> p = pathlib.Path(tempfile.mkdtemp()) / "sweep.toml"
    >>> _ = p.write_text('[scene]\\nbox_width = 4.0\\n[sweep]\\nelongations = [0.0, 0.6, 3.0]\\n')
    >>> load_sweep(p)
    Traceback (most recent call last):
    ...
    granular.errors.GranularError: .../sweep.toml: scene.box_width = 4.0 sigma is too narrow for the grains: ... a class-A grain of sweep.elongations[2] = 3.0 needs ...
    """
    doc_text, source = read_config_text(path)
    return loads_sweep(doc_text, source)


def read_config_text(path):
    """``(bytes, source)`` of the configuration file at ``path``: an unreadable file is a one-line
    :class:`~granular.errors.GranularError` saying why and to check the path."""
    source = str(path)
    try:
        data = Path(path).read_bytes()
    except (OSError, TypeError, ValueError) as err:
        reason = err.strerror if isinstance(err, OSError) and err.strerror else str(err)
        raise GranularError(f"{source}: cannot read the configuration file ({reason}); check the path") from None
    return data, source


# ============================================================================================ writing
def _toml_string(s: str) -> str:
    out = []
    for ch in s:
        if ch in '"\\':
            out.append("\\" + ch)
        elif ch == "\n":
            out.append("\\n")
        elif ch == "\t":
            out.append("\\t")
        elif ord(ch) < 0x20 or ord(ch) == 0x7F or 0xD800 <= ord(ch) <= 0xDFFF:
            out.append(f"\\u{ord(ch) & 0xFFFF:04X}" if not 0xD800 <= ord(ch) <= 0xDFFF else "\\uFFFD")
        else:
            out.append(ch)
    return '"' + "".join(out) + '"'


def toml_value(v) -> str:
    """``v`` (bool, int, float, str, or a list of them) written as a TOML value.

    >>> toml_value(True), toml_value(0.6), toml_value("a\\"b"), toml_value([1, 2])
    ('true', '0.6', '"a\\\\"b"', '[1, 2]')
    """
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, int):
        return str(v)
    if isinstance(v, float):
        if math.isnan(v):
            return "nan"
        if math.isinf(v):
            return "inf" if v > 0 else "-inf"
        return repr(v)
    if isinstance(v, str):
        return _toml_string(v)
    if isinstance(v, (list, tuple)):
        return "[" + ", ".join(toml_value(x) for x in v) + "]"
    raise TypeError(f"no TOML spelling for {type(v).__name__}")


def to_toml(config, run: dict | None = None) -> str:
    """A resolved configuration as TOML text, every value explicit (so it reads back the same).

    ``config`` is a :class:`~granular.experiments.presets.PaperScene` (with ``run`` the run options, written as
    ``[run]``) or a :class:`SweepConfig`. A ``diameter2`` of None is left out (TOML has no null).

    Example
    -------
    >>> from granular.experiments.presets import PaperScene
    >>> text = to_toml(PaperScene(n_grains=60), {"seed": 2, "experiment": "repose"})
    >>> [line for line in text.splitlines() if line.startswith(("[", "n_grains", "seed", "elongation"))]
    ['[scene]', 'n_grains = 60', 'elongation = 0.6', '[run]', 'seed = 2']
    """
    lines = [f"# granular {__version__} configuration: every value explicit; "
             "see docs/configuration.md for the keys", ""]
    scene = config.scene if isinstance(config, SweepConfig) else config
    if not isinstance(scene, PaperScene):
        raise GranularError(f"to_toml: config must be a PaperScene or a SweepConfig, got {config!r}")
    lines.append("[scene]")
    for f in SCENE_KEYS:
        v = getattr(scene, f)
        if isinstance(config, SweepConfig) and f == "elongation":
            continue                       # replaced by sweep.elongations
        if v is None:
            lines.append(f"# {f} = (not set)")
        else:
            lines.append(f"{f} = {toml_value(v)}")
    if isinstance(config, SweepConfig):
        lines += ["", "[sweep]"]
        for k in SWEEP_OPTIONS:
            if k == "first_seed" or (k == "rate" and config.kind != "tilt"):
                continue                   # seeds are written as a list; rate only matters for tilt
            v = getattr(config, k)
            if v is None:
                lines.append(f"# {k} = (not set: {'the number of CPUs' if k == 'workers' else 'local processes'})")
            else:
                lines.append(f"{k} = {toml_value(list(v) if isinstance(v, tuple) else v)}")
    elif run is not None:
        lines += ["", "[run]"]
        for k in RUN_OPTIONS:
            exp = run.get("experiment")
            if k not in run or (exp == "repose" and k in ("rate", "mode", "avalanche_threshold")) or \
                    (exp == "tilt" and k == "both_walls"):
                continue                   # what the experiment does not use (at its default, by validation)
            if run[k] is None:
                lines.append(f"# {k} = (not set: the command decides)")
            else:
                lines.append(f"{k} = {toml_value(run[k])}")
    return "\n".join(lines) + "\n"


def dump(config, path, run: dict | None = None) -> Path:
    """Write :func:`to_toml` of ``config`` (and ``run``) to ``path`` atomically (a temporary file, then rename).

    Example
    -------
    >>> import pathlib, tempfile
    >>> from granular.experiments.presets import PaperScene
    >>> p = dump(PaperScene(elongation=0.2), pathlib.Path(tempfile.mkdtemp()) / "config.toml")
    >>> load_scene(p)[0].elongation
    0.2
    """
    return write_text_atomic(path, to_toml(config, run))
