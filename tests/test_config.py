"""Configuration files (granular.experiments.config) and the CLI's --config, --dry-run and check-config.

Every bad file must be refused before any work starts, with a GranularError that names the file, the
dotted key, the value, the rule and a fix; the CLI turns it into one line on stderr and exit status 2.
"""

from __future__ import annotations

import dataclasses
import json
import re
from pathlib import Path

import pytest

from granular.experiments.cli import main
from granular.experiments.config import (RUN_OPTIONS, SCENE_KEYS, SWEEP_OPTIONS, SweepConfig, dump, load_scene,
                             load_sweep, loads_scene, loads_sweep, to_toml)
from granular.experiments.study import load_config  # noqa: E402
from granular.errors import GranularError
from granular.experiments.presets import PaperScene

ROOT = Path(__file__).resolve().parents[1]
EXAMPLES = sorted((ROOT / "examples").glob("*.toml"))
TINY = dict(n_grains=4, box_width=4.0, floor_length=10.0, max_time=0.02, rest_threshold=1e-2)


def _write(tmp_path, text, name="c.toml") -> Path:
    p = tmp_path / name
    p.write_text(text, encoding="utf-8")
    return p


# ---------------------------------------------------------------------------------------- examples
def test_there_are_example_files():
    names = {p.name for p in EXAMPLES}
    assert {"paper_scene.toml", "fig5_sweep.toml"} <= names


@pytest.mark.parametrize("path", EXAMPLES, ids=lambda p: p.name)
def test_example_files_load_and_round_trip(path):
    kind, cfg = load_config(path)
    if kind == "study":
        from granular.experiments.study import loads_study

        assert len(cfg.readings) >= 1 and len(cfg.jobs_all()) >= 1
        assert loads_study(cfg.to_toml()) == cfg
    elif kind == "sweep":
        assert isinstance(cfg, SweepConfig) and len(cfg) >= 1
        assert loads_sweep(cfg.to_toml()) == cfg
    else:
        scene, run = cfg
        assert isinstance(scene, PaperScene)
        assert loads_scene(to_toml(scene, run)) == (scene, run)


def test_paper_example_is_the_paper_preset():
    scene, run = load_scene(ROOT / "examples" / "paper_scene.toml")
    assert scene == PaperScene()
    assert run["experiment"] == "repose" and run["seed"] == 1


def test_fig5_example_is_eleven_elongations_by_five_seeds():
    cfg = load_sweep(ROOT / "examples" / "fig5_sweep.toml")
    assert cfg.elongations == pytest.approx([0.1 * k for k in range(11)])
    assert cfg.seeds == (1, 2, 3, 4, 5) and cfg.kind == "repose" and len(cfg) == 55


# ---------------------------------------------------------------------------------------- reading
def test_values_reach_the_scene_and_defaults_fill_the_rest():
    scene, run = loads_scene('[scene]\nelongation = 1\ngrain_class = "B"\ndiameter2 = 0.7\n'
                             '[run]\nexperiment = "tilt"\nseed = 9\nrate = 0.2\nmode = "walls"\n')
    assert scene == PaperScene(elongation=1.0, grain_class="B", diameter2=0.7)
    assert isinstance(scene.elongation, float)             # an int in the file is a float in the scene
    assert run == {"experiment": "tilt", "seed": 9, "both_walls": False, "rate": 0.2, "mode": "walls",
                   "avalanche_threshold": 1e-2, "out": "out"}


def test_sweep_values():
    cfg = loads_sweep('[scene]\nn_grains = 100\n[sweep]\nelongations = "0:0.6:0.3"\nseeds = 3\nfirst_seed = 10\n'
                      'kind = "tilt"\nrate = 0.5\nworkers = 2\nout = "s"\nretry_failed = true\n')
    assert cfg.elongations == (0.0, 0.3, 0.6) and cfg.seeds == (10, 11, 12)
    assert (cfg.kind, cfg.rate, cfg.workers, cfg.out, cfg.retry_failed) == ("tilt", 0.5, 2, "s", True)
    assert cfg.scene.n_grains == 100 and cfg.scene.elongation == 0.0


@pytest.mark.parametrize("scene, run", [
    (PaperScene(), {k: v[1] for k, v in RUN_OPTIONS.items()}),
    (PaperScene(grain_class="B", diameter2=0.5, elongation=0.25, integrator="gear5", bins=40),
     {**{k: v[1] for k, v in RUN_OPTIONS.items()}, "experiment": "tilt", "rate": 1e-3, "out": 'odd "dir"\\x'}),
    (PaperScene(dt_fraction=0.1 / 3, young=1.2345678901234567e7, observe_time=300.0),
     {**{k: v[1] for k, v in RUN_OPTIONS.items()}, "experiment": "repose", "both_walls": True, "seed": 2**62}),
])
def test_to_toml_reads_back_the_same(scene, run, tmp_path):
    assert loads_scene(to_toml(scene, run)) == (scene, run)
    assert load_scene(dump(scene, tmp_path / "x" / "config.toml", run)) == (scene, run)


def test_sweep_to_toml_reads_back_the_same(tmp_path):
    cfg = loads_sweep('[scene]\ngrain_class = "C"\n[sweep]\nelongations = [0.2, 0.45]\nseeds = [4, 2]\n'
                      'scheduler = "tcp://127.0.0.1:8786"\nkind = "tilt"\nrate = 0.3\n')
    assert loads_sweep(cfg.to_toml()) == cfg
    assert load_sweep(dump(cfg, tmp_path / "sweep.toml")) == cfg


# ---------------------------------------------------------------------------------------- refusals
BAD_SCENES = [
    # (document, fragments the message must contain: key, value, rule, fix)
    ('[scene]\nelongation = -0.5\n', ["scene.elongation", "-0.5", ">= 0", "pass the centre-to-centre"]),
    ('[scene]\nelongation = true\n', ["scene.elongation", "True", "real number"]),
    ('[scene]\nelongation = "0.6"\n', ["scene.elongation", "'0.6'", "real number"]),
    ('[scene]\nfriction = nan\n', ["scene.friction", "nan", "finite"]),
    ('[scene]\nyoung = inf\n', ["scene.young", "inf", "finite"]),
    ('[scene]\nyoung = 1e400\n', ["scene.young", "inf", "finite"]),
    ('[scene]\nmass = ' + "9" * 400 + '\n', ["scene.mass", "float64 range", " ... "]),
    ('[scene]\nn_grains = 300.0\n', ["scene.n_grains", "300.0", "positive int", "number of grains"]),
    ('[scene]\nn_grains = 99999999999999999999999\n', ["scene.n_grains", "1_000_000"]),
    ('[scene]\nn_grains = [300]\n', ["scene.n_grains", "[300]"]),
    ('[scene]\nbins = 2\n', ["scene.bins", "[3,"]),
    ('[scene]\ngrain_class = "E"\n', ["scene.grain_class", "'E'", "'A', 'B', 'C', 'D'"]),
    ('[scene]\ngrain_class = "B"\n', ["class B needs scene.diameter2", "diameter2 = 0.7"]),
    ('[scene]\ngrain_class = "B"\ndiameter2 = 1.0\n', ["scene.diameter2", "!= 1"]),
    ('[scene]\ndiameter2 = 0.7\n', ["scene.diameter2", "only by class B", "grain_class = 'B'"]),
    ('[scene]\nintegrator = "verlet"\n', ["scene.integrator", "'verlet'", "velocity-verlet"]),
    ('[scene]\nfloor_length = 15.0\n', ["scene.floor_length (15.0)", "scene.box_width (20.0)", "must exceed"]),
    ('[scene]\nbox_width = 1.5\nfloor_length = 10.0\n', ["scene.box_width = 1.5", "too narrow", "box_width >="]),
    ('[scene]\nelongation = 30.0\n', ["scene.box_width", "too narrow", "scene.elongation = 30"]),
    ('[scene]\nwall_spacing = 1.6\n', ["scene.wall_spacing", "scene.wall_diameter", "fall through"]),
    ('[scene]\nfloor_length = 1e9\nbox_width = 20.0\n', ["scene.floor_length", "floor spheres"]),
    ('[scene]\nsigma = 1e-80\n', ["scene.sigma", "1e-80", "is invalid", "paper's scale"]),
    ('[scene]\nelongaton = 0.6\n', ["unknown key scene.elongaton", "0.6", "did you mean scene.elongation?"]),
    ('[scene]\nseed = 1\n', ["unknown key scene.seed", "belongs in [run] seed"]),
    ('[scene]\n[scene.walls]\nd = 1\n', ["unknown table scene.walls"]),
    ('[[scene]]\nelongation = 0.6\n', ["scene must be a table", "[scene]"]),
    ('elongation = 0.6\n', ["key elongation", "outside any table", "put it under [scene]"]),
    ('[scen]\nelongation = 0.6\n', ["unknown table [scen]", "did you mean [scene]?"]),
    ('[sweep]\nseeds = 2\n', ["unknown table [sweep]", "granular sweep --config"]),
    ('[run]\nexperiment = "pour"\n', ["run.experiment", '"pour"', '"repose", "tilt"']),
    ('[run]\nseed = -1\n', ["run.seed", "-1", "integer in [0,"]),
    ('[run]\nseed = 1.5\n', ["run.seed", "1.5", "without a decimal point"]),
    ('[run]\nboth_walls = "yes"\n', ["run.both_walls", '"yes"', "true or false"]),
    ('[run]\nboth_walls = 1\n', ["run.both_walls", "true or false"]),
    ('[run]\nrate = 0\n', ["run.rate", "> 0"]),
    ('[run]\nmode = "floor"\n', ["run.mode", '"gravity", "walls"']),
    ('[run]\nout = ""\n', ["run.out", "non-empty"]),
    ('[run]\nexperiment = "repose"\nrate = 0.3\n', ["run.rate", 'run.experiment = "repose"', "tilt-only"]),
    ('[run]\nexperiment = "tilt"\nboth_walls = true\n', ["run.both_walls = true", "repose"]),
    ('[run]\nexperiment = "tilt"\navalanche_threshold = 1e-5\n',
     ["run.avalanche_threshold (1e-05)", "rest_threshold (0.0001)"]),
    ('[run]\nsed = 1\n', ["unknown key run.sed", "did you mean run.seed?"]),
]


@pytest.mark.parametrize("doc, fragments", BAD_SCENES, ids=[d.replace("\n", " ")[:45] for d, _ in BAD_SCENES])
def test_bad_scene_files_are_refused_with_a_precise_message(doc, fragments, tmp_path):
    path = _write(tmp_path, doc, "bad_scene.toml")
    with pytest.raises(GranularError) as err:
        load_scene(path)
    msg = str(err.value)
    assert msg.startswith(f"{path}: "), msg              # the file, first
    for frag in fragments:
        assert frag in msg, f"{frag!r} not in {msg!r}"
    assert "\n" not in msg and len(msg) < 700


BAD_SWEEPS = [
    ('[scene]\nelongation = 0.6\n[sweep]\nseeds = 2\n', ["scene.elongation", "replaced by each value"]),
    ('[sweep]\nelongations = [0.1, -0.2]\n', ["sweep.elongations[1]", "-0.2", ">= 0"]),
    ('[sweep]\nelongations = [0.1, false]\n', ["sweep.elongations[1]", "false", "not numbers"]),
    ('[sweep]\nelongations = []\n', ["sweep.elongations", "1 to"]),
    ('[sweep]\nelongations = 0.6\n', ["sweep.elongations", "a list of numbers"]),
    ('[sweep]\nelongations = "1:0:0.1"\n', ["sweep.elongations", '"1:0:0.1"', "STOP >= START"]),
    ('[sweep]\nelongations = "0:1:0"\n', ["sweep.elongations", "STEP > 0"]),
    ('[sweep]\nelongations = "0:1e9:1e-9"\n', ["sweep.elongations", "at most 10_000 points"]),
    ('[sweep]\nelongations = [0.1, 0.1004]\n', ["sweep.elongations[0] = 0.1", "[1] = 0.1004", "3 decimals"]),
    ('[scene]\nbox_width = 4.0\n[sweep]\nelongations = [0.0, 3.0]\n', ["sweep.elongations[1] = 3", "too narrow"]),
    ('[sweep]\nseeds = 0\n', ["sweep.seeds", "[1, 10_000]"]),
    ('[sweep]\nseeds = [1, 2, 1]\n', ["sweep.seeds", "distinct", "1 twice"]),
    ('[sweep]\nseeds = [1, "2"]\n', ["sweep.seeds[1]", '"2"']),
    ('[sweep]\nseeds = [1, 2]\nfirst_seed = 3\n', ["sweep.first_seed", "only applies when sweep.seeds is a count"]),
    ('[sweep]\nkind = "avalanche"\n', ["sweep.kind", '"repose", "tilt"']),
    ('[sweep]\nrate = 0.2\n', ["sweep.rate", 'kind = "tilt"']),
    ('[sweep]\nworkers = 0\n', ["sweep.workers", "[1, 1_024]"]),
    ('[sweep]\nworkers = 2\nscheduler = "tcp://h:1"\n', ["sweep.workers", "sweep.scheduler", "drop one"]),
    ('[sweep]\nscheduler = "tcp:// h:1"\n', ["sweep.scheduler", "without spaces"]),
    ('[sweep]\nretry_failed = "no"\n', ["sweep.retry_failed", "true or false"]),
    ('[sweep]\nelongation = [0.0]\n', ["unknown key sweep.elongation", "sweep.elongations"]),
    ('[run]\nseed = 1\n[sweep]\nseeds = 1\n', ["unknown table [run]", "in [sweep]"]),
]


@pytest.mark.parametrize("doc, fragments", BAD_SWEEPS, ids=[d.replace("\n", " ")[:45] for d, _ in BAD_SWEEPS])
def test_bad_sweep_files_are_refused_with_a_precise_message(doc, fragments, tmp_path):
    path = _write(tmp_path, doc, "bad_sweep.toml")
    with pytest.raises(GranularError) as err:
        load_sweep(path)
    msg = str(err.value)
    assert msg.startswith(f"{path}: "), msg
    for frag in fragments:
        assert frag in msg, f"{frag!r} not in {msg!r}"


def test_toml_syntax_error_names_the_line(tmp_path):
    path = _write(tmp_path, '[scene]\nelongation = 0.6\nn_grains = three hundred\n')
    with pytest.raises(GranularError, match=r"not valid TOML: .*line 3.*'n_grains = three hundred'"):
        load_scene(path)


@pytest.mark.parametrize("data, fragment", [
    (b"\xff\xfe[scene]", "not UTF-8"),
    (b'[scene]\nelongation = 0.6\nelongation = 0.7\n', "line 3"),       # a key twice
    (b'[scene]\ngrain_class = "A\n', "not valid TOML"),
])
def test_unreadable_documents(data, fragment, tmp_path):
    path = tmp_path / "c.toml"
    path.write_bytes(data)
    with pytest.raises(GranularError, match=re.escape(fragment)):
        load_config(path)


def test_missing_file_is_an_error(tmp_path):
    with pytest.raises(GranularError, match="cannot read the configuration file"):
        load_scene(tmp_path / "nope.toml")


def test_paper_scene_itself_refuses_the_same_combinations():
    """Direct construction is as safe as a file: PaperScene.__post_init__ runs the same checks."""
    for kw, fragment in [(dict(n_grains=True), "n_grains"), (dict(box_width=1.0, floor_length=5.0), "too narrow"),
                         (dict(wall_spacing=2.0), "fall through"), (dict(grain_class="C", diameter2=0.5), "class B"),
                         (dict(integrator=3), "integrator"), (dict(grain_class=["A"]), "grain_class"),
                         (dict(sigma=10**400), "sigma")]:
        with pytest.raises(GranularError, match=fragment):
            PaperScene(**kw)
    assert PaperScene(elongation=2.0, box_width=30.0).elongation == 2.0     # e > 1 is allowed if it fits


# ---------------------------------------------------------------------------------------- the CLI
def test_cli_check_config_prints_a_configuration_that_reads_back(tmp_path, capsys):
    path = _write(tmp_path, '[scene]\nelongation = 0.3\n[run]\nseed = 4\n')
    assert main(["check-config", str(path)]) == 0
    cap = capsys.readouterr()
    assert loads_scene(cap.out) == load_scene(path) and "valid scene configuration" in cap.err
    sweep = ROOT / "examples" / "fig5_sweep.toml"
    assert main(["check-config", str(sweep)]) == 0
    cap = capsys.readouterr()
    assert loads_sweep(cap.out) == load_sweep(sweep) and "55 runs" in cap.err


@pytest.mark.parametrize("argv, fragment", [
    (["check-config", "{bad}"], "scene.elongation must be >= 0"),
    (["repose", "--config", "{bad}", "--dry-run"], "scene.elongation must be >= 0"),
    (["tilt", "--config", "{bad}"], "scene.elongation"),
    (["sweep", "--config", "{bad}"], "scene.elongation"),
    (["check-config", "{missing}"], "cannot read"),
    (["repose", "--quick", "--elongation", "-1", "--dry-run"], "elongation must be >= 0"),
    (["sweep", "--elongation", "0:1:0", "--dry-run"], "--elongation must be"),
    (["sweep", "--quick", "--elongation", "0,0.6", "--rate", "0.3", "--dry-run"], "--rate only applies"),
    (["tilt", "--quick", "--avalanche-threshold", "1e-9", "--dry-run"], "must exceed the scene's rest_threshold"),
])
def test_cli_errors_are_one_line_and_exit_2(argv, fragment, tmp_path, capsys):
    bad = _write(tmp_path, "[scene]\nelongation = -1.0\n")
    argv = [a.format(bad=bad, missing=tmp_path / "missing.toml") for a in argv]
    assert main(argv) == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith(f"granular {argv[0]}: error: ") and fragment in err, err   # as argparse says it
    assert err.count("granular") == 1 or "granular sweep --config" in err, f"a doubled prefix: {err}"
    assert "\n" not in err and "Traceback" not in err


def _dry(argv, capsys):
    assert main(argv + ["--dry-run"]) == 0
    return capsys.readouterr().out


def test_cli_flags_override_the_file(tmp_path, capsys):
    path = _write(tmp_path, '[scene]\nelongation = 0.3\nn_grains = 100\ngrain_class = "B"\ndiameter2 = 0.7\n'
                            '[run]\nseed = 4\nout = "from-file"\n')
    scene, run = loads_scene(_dry(["repose", "--config", str(path)], capsys))
    assert (scene.elongation, scene.n_grains, scene.grain_class, run["seed"], run["out"]) == (0.3, 100, "B", 4,
                                                                                               "from-file")
    scene, run = loads_scene(_dry(["repose", "--config", str(path), "--elongation", "0.5", "--seed", "8",
                                   "--class", "A", "--out", "cli"], capsys))
    assert (scene.elongation, scene.n_grains, scene.grain_class, scene.diameter2) == (0.5, 100, "A", None)
    assert (run["seed"], run["out"], run["experiment"]) == (8, "cli", "repose")
    scene, _ = loads_scene(_dry(["repose", "--config", str(path), "--quick", "--grains", "30"], capsys))
    assert (scene.n_grains, scene.box_width, scene.elongation) == (30, 10.0, 0.3)     # --quick, then --grains


def test_cli_tilt_uses_the_file_run_options_and_notes_the_unused(tmp_path, capsys):
    path = _write(tmp_path, '[run]\nboth_walls = true\nrate = 0.2\n')
    _, run = loads_scene(_dry(["tilt", "--config", str(path), "--mode", "walls"], capsys))
    assert (run["experiment"], run["rate"], run["mode"], run["both_walls"]) == ("tilt", 0.2, "walls", False)
    main(["tilt", "--config", str(path), "--dry-run"])
    assert "run.both_walls, which granular tilt does not use" in capsys.readouterr().err


def test_cli_sweep_flags_override_the_file(tmp_path, capsys):
    path = _write(tmp_path, '[scene]\nn_grains = 100\n[sweep]\nelongations = [0.0, 0.6]\nseeds = [3, 4]\n'
                            'workers = 3\nout = "w"\n')
    cfg = loads_sweep(_dry(["sweep", "--config", str(path)], capsys))
    assert (cfg.elongations, cfg.seeds, cfg.workers, cfg.scene.n_grains) == ((0.0, 0.6), (3, 4), 3, 100)
    cfg = loads_sweep(_dry(["sweep", "--config", str(path), "--elongation", "0:0.2:0.1", "--first-seed", "7",
                            "--tilt", "--rate", "0.4", "--scheduler", "tcp://h:1"], capsys))
    assert cfg.elongations == (0.0, 0.1, 0.2) and cfg.seeds == (7, 8)      # --first-seed keeps the number
    assert (cfg.kind, cfg.rate, cfg.scheduler, cfg.workers) == ("tilt", 0.4, "tcp://h:1", None)


def test_cli_dry_run_starts_nothing(tmp_path, capsys, monkeypatch):
    monkeypatch.chdir(tmp_path)
    _dry(["repose", "--quick", "--out", "never"], capsys)
    _dry(["sweep", "--quick", "--out", "never"], capsys)
    assert not (tmp_path / "never").exists()


def test_cli_repose_with_config_writes_its_resolved_configuration(tmp_path, capsys, monkeypatch):
    monkeypatch.chdir(tmp_path)
    body = "\n".join(f"{k} = {v!r}" for k, v in TINY.items())
    path = _write(tmp_path, f'[scene]\n{body}\n[run]\nseed = 2\nout = "tiny"\n')
    assert main(["repose", "--config", str(path), "--no-progress"]) == 3      # (too short to settle: exit 3)
    res = json.loads((tmp_path / "tiny" / "result.json").read_text())
    assert res["seed"] == 2 and res["parameters"] == dataclasses.asdict(PaperScene(**TINY))
    scene, run = load_scene(tmp_path / "tiny" / "config.toml")          # the run can be repeated from it
    assert scene == PaperScene(**TINY) and run["seed"] == 2 and run["experiment"] == "repose"


# ---------------------------------------------------------------------------------------- the docs
def test_every_key_is_documented():
    page = (ROOT / "docs" / "configuration.md").read_text(encoding="utf-8")
    missing = [k for k in (*SCENE_KEYS, *RUN_OPTIONS, *SWEEP_OPTIONS) if f"`{k}`" not in page]
    assert not missing, f"keys missing from docs/configuration.md: {missing}"
