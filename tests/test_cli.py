"""The ``granular`` command as a newcomer meets it: its help, its messages, its output files and figures.

Each test is quick: bad input is refused before anything runs, ``--dry-run`` runs nothing, and the
figures are drawn from a tiny run (4 grains, a fraction of a second) or from a hand-made result.
"""

from __future__ import annotations

import json
import os
import stat

import matplotlib

matplotlib.use("Agg")

import matplotlib.figure  # noqa: E402
import numpy as np  # noqa: E402
import pytest  # noqa: E402

from granular import plotting  # noqa: E402
from granular.experiments.cli import _sweep_row, build_parser, check_out_dir, main  # noqa: E402
from granular.errors import GranularError  # noqa: E402
from granular.integrators import INTEGRATORS  # noqa: E402

TINY = ["--grains", "4", "--box-width", "4", "--floor-length", "10", "--max-time", "0.02",
        "--rest-threshold", "1e-2", "--no-progress"]


def _err(argv, capsys, status=2) -> str:
    assert main(argv) == status
    return capsys.readouterr().err.strip()


# ---------------------------------------------------------------------------------------- help
def test_help_says_where_every_option_is_and_names_the_integrators():
    parser = build_parser()
    top = parser.format_help()
    assert "granular COMMAND --help" in top and "integrator" in top
    repose = next(a for a in parser._actions if a.dest == "command").choices["repose"]
    action = next(a for a in repose._actions if a.dest == "integrator")
    assert set(action.choices) == set(INTEGRATORS)
    assert all(name in action.help for name in INTEGRATORS), action.help


# ---------------------------------------------------------------------------------------- messages
def test_errors_have_one_prefix_and_name_the_flag_not_toml(capsys):
    err = _err(["repose", "--class", "B", "--dry-run"], capsys)
    assert err.startswith("granular repose: error: ") and err.count("granular") == 1, err
    assert "--diameter2 0.7" in err and "diameter2 = " not in err, err
    err = _err(["repose", "--class", "A", "--diameter2", "0.7", "--dry-run"], capsys)
    assert "--class A" in err and "--class B" in err and "grain_class" not in err, err


def test_all_problems_are_reported_at_once(capsys):
    err = _err(["repose", "--grains", "0", "--box-width", "-1", "--rest-threshold", "0", "--dry-run"], capsys)
    assert "3 problems" in err and "--grains" in err and "--box-width" in err and "--rest-threshold" in err, err
    assert err.count("\n  - ") == 3, err


def test_config_file_problems_are_reported_at_once(tmp_path, capsys):
    path = tmp_path / "bad.toml"
    path.write_text('[scene]\nn_grains = 0\nbox_width = -1\nelongaton = 0.6\n[run]\nseed = -1\n')
    err = _err(["check-config", str(path)], capsys)
    for fragment in ("4 problems", "scene.n_grains", "scene.box_width", "scene.elongaton", "run.seed"):
        assert fragment in err, (fragment, err)


def test_dry_run_checks_that_out_can_be_created(tmp_path, capsys):
    blocker = tmp_path / "a-file"
    blocker.write_text("not a directory")
    for command in ("repose", "sweep"):
        err = _err([command, "--quick", "--out", str(blocker / "run"), "--dry-run"], capsys)
        assert "--out" in err and "is a file, not a directory" in err, err
    assert not (blocker.parent / "run").exists()
    assert check_out_dir(tmp_path / "new" / "deeper") == tmp_path / "new" / "deeper"
    assert not (tmp_path / "new").exists()                   # checked, not created
    with pytest.raises(GranularError, match="--out"):
        check_out_dir(blocker)


@pytest.mark.skipif(os.geteuid() == 0, reason="root may write anywhere")
def test_dry_run_refuses_an_unwritable_out(tmp_path):
    locked = tmp_path / "locked"
    locked.mkdir(mode=0o500)
    with pytest.raises(GranularError, match="not writable"):
        check_out_dir(locked / "run")


def test_disconnected_dimers_are_warned_with_the_rule_and_the_fix(capsys):
    assert main(["repose", "--elongation", "2.5", "--box-width", "40", "--floor-length", "200", "--dry-run"]) == 0
    err = capsys.readouterr().err
    assert "warning" in err and "--elongation 2.5" in err and "(sigma1 + sigma2)/2 = 1" in err, err
    assert "do not touch" in err and "--elongation <= 1" in err, err
    assert main(["repose", "--class", "B", "--diameter2", "0.5", "--elongation", "0.7", "--dry-run"]) == 0
    assert "do not touch" not in capsys.readouterr().err                # 0.7 <= (1 + 0.5)/2


def test_a_huge_elongation_is_explained_in_cli_terms(capsys):
    err = _err(["repose", "--elongation", "1e6", "--dry-run"], capsys)
    assert "--elongation 1000000.0" in err and "--elongation 0.6" in err, err
    assert "sigma = 1e-3" not in err and "mass" not in err, err           # nothing a CLI user cannot change


# ---------------------------------------------------------------------------------------- output
def test_sweep_rows_with_one_run_say_so():
    assert _sweep_row({"elongation": 0.0, "n": 1, "angle_mean": 15.9, "angle_sem": 0.0}) == \
        "e = 0.00: angle 15.90 deg (one run, no spread)"
    row = _sweep_row({"elongation": 0.6, "n": 3, "angle_mean": 9.0, "angle_sem": 0.5,
                      "tilt_mean": 3.0, "tilt_sem": 0.2})
    assert "9.00 ± 0.50" in row and "tilt 3.00 ± 0.20" in row and "n = 3" in row
    assert plotting.spread_label([1, 1]) == "one run per point, no spread"


def _canned_tilt(scene, seed, **kw):
    return {"angle": {"lsq": {"angle": 9.5, "stderr": 0.3}, "geometric": 9.0},
            "box": {"packing_fraction": 0.85, "porosity": 0.15}, "energy_ledger": None,
            "pour": {"completed": True, "message": ""}, "removal": {"completed": True, "message": ""},
            "tilt": {"message": ""}, "tilt_angle": 4.25, "surface_angle_at_avalanche": 13.75,
            "measured_surface_angle_at_avalanche": 11.5, "checkpoint": {"resumed_at_step": None},
            "creep": {"rate": -0.02, "stderr": 0.004, "window": 10.0, "change": -0.2, "creeping": True},
            "observed_after_rest": 0.0}


def test_tilt_prints_the_surface_angle_at_the_avalanche(tmp_path, capsys, monkeypatch):
    import granular.experiments.runs

    monkeypatch.setattr(granular.experiments.runs, "run_tilt", _canned_tilt)
    assert main(["tilt", "--quick", "--no-progress", "--out", str(tmp_path / "t")]) == 0
    out = capsys.readouterr().out
    assert "tilting angle 4.25 deg" in out and "surface angle at the avalanche 11.50 deg as measured" in out, out
    assert "13.75 deg as the angle of repose + the tilt" in out, out
    # the headline's caveats: what the +- means, and the creep of this (canned) pile
    assert "not the scatter between seeds" in out, out
    assert "still creeping" in out and "-0.020 ± 0.004 deg per sqrt(σ/g)" in out and "(-0.20 deg)" in out, out


def test_headline_says_when_a_pile_is_not_creeping_or_cannot_tell():
    from granular.experiments.cli import _caveats

    still = _caveats({"creep": {"rate": 0.001, "stderr": 0.002, "window": 10.0, "change": 0.01, "creeping": False}})
    assert still[1].startswith("not creeping within 0.1 deg"), still
    assert "too few angle readings" in _caveats({"creep": {"rate": None}})[1]


def test_result_and_config_files_respect_the_umask(tmp_path, capsys):
    old = os.umask(0o027)
    try:
        assert main(["repose", *TINY, "--out", str(tmp_path / "run")]) == 0
    finally:
        os.umask(old)
    capsys.readouterr()
    for name in ("result.json", "config.toml"):
        mode = stat.S_IMODE((tmp_path / "run" / name).stat().st_mode)
        assert mode == 0o640, f"{name}: {oct(mode)} (umask 027 gives 0o640)"


# ---------------------------------------------------------------------------------------- figures
@pytest.fixture(scope="module")
def tiny_result(tmp_path_factory):
    out = tmp_path_factory.mktemp("tiny")
    assert main(["repose", *TINY, "--out", str(out)]) == 0
    return json.loads((out / "result.json").read_text())


def _drawn(monkeypatch, draw, *args):
    """Draw with ``draw(*args, path)`` and return the figure it saved (before it is closed)."""
    saved = []
    real = matplotlib.figure.Figure.savefig
    monkeypatch.setattr(matplotlib.figure.Figure, "savefig",
                        lambda self, *a, **k: (saved.append(self), real(self, *a, **k))[1])
    draw(*args)
    assert len(saved) == 1
    return saved[0]


def test_pile_figure_is_labelled_cropped_and_draws_no_empty_bins(tiny_result, tmp_path, monkeypatch):
    res = json.loads(json.dumps(tiny_result))
    res["pile_profile"]["h"][-3:] = [0.0, 0.0, 0.0]           # three empty bins at the end
    fig = _drawn(monkeypatch, plotting.figure_pile, res, tmp_path / "pile.png")
    top, bottom = fig.axes
    assert top.get_xlabel() and top.get_ylabel() and bottom.get_xlabel() and bottom.get_ylabel()
    s = res["parameters"]["sigma"]
    highest = max(res["snapshots"]["pile"]["y"]) / s
    assert top.get_ylim()[1] < highest + 5, "the top panel runs far above the pile"
    assert any("removed right wall" in t.get_text() for t in top.texts), "the removed wall is unlabelled"
    points = [line for line in bottom.get_lines() if line.get_linestyle() == "None"]
    assert points and all(np.all(np.asarray(p.get_ydata()) != 0.0) for p in points), "empty bins drawn as h = 0"
    assert "no grain in the bin" in [t.get_text() for t in bottom.get_legend().get_texts()]


def test_relaxation_figure_has_a_legend_a_labelled_threshold_and_the_rest_mark(tiny_result, tmp_path,
                                                                              monkeypatch):
    fig = _drawn(monkeypatch, plotting.figure_relaxation, tiny_result, tmp_path / "relaxation.png")
    angle, kappa = fig.axes                                  # two panels: no line crosses the other's axis
    labels = [t.get_text() for ax in fig.axes for t in ax.get_legend().get_texts()]
    assert any(lab.startswith("rest threshold") for lab in labels), labels
    if tiny_result["removal"]["completed"]:
        assert any(lab.startswith("declared at rest") for lab in labels), labels
    assert kappa.get_yscale() == "log" and kappa.get_ylabel() and angle.get_ylabel()


def test_relaxation_figure_draws_the_fitted_drift(tiny_result, tmp_path, monkeypatch):
    res = json.loads(json.dumps(tiny_result))
    n = 8
    res["angle_history"] = {"t": [2.0 * k for k in range(1, n + 1)], "kinetic_per_grain": [1e-3] * n,
                            "angle": [12.0 - 0.05 * 2 * k for k in range(1, n + 1)]}
    from granular.analysis import creep_rate

    res["creep"] = creep_rate(res["angle_history"]["t"], res["angle_history"]["angle"], window=10.0)
    fig = _drawn(monkeypatch, plotting.figure_relaxation, res, tmp_path / "relaxation.png")
    labels = [t.get_text() for t in fig.axes[0].get_legend().get_texts()]
    assert any(lab.startswith("drift -0.050") and "creeping" in lab for lab in labels), labels


def test_tilt_figure_marks_the_avalanche_and_both_surface_angles(tiny_result, tmp_path, monkeypatch):
    res = json.loads(json.dumps(tiny_result))
    tilt = [0.5 * k for k in range(1, 11)]
    res.update(tilt_angle=5.0, surface_angle_at_avalanche=res["angle"]["lsq"]["angle"] + 5.0,
               measured_surface_angle_at_avalanche=14.0,
               tilt={"message": "", "avalanche_threshold": 1e-2,
                     "history": {"t": tilt, "angle": tilt, "kinetic_per_grain": [1e-4] * 9 + [2e-2],
                                 "surface_angle": [10.0 + 0.4 * a for a in tilt]}})
    fig = _drawn(monkeypatch, plotting.figure_tilt, res, tmp_path / "tilt.png")
    top, bottom = fig.axes
    labels = [t.get_text() for ax in fig.axes for t in ax.get_legend().get_texts()]
    for want in ("surface angle against the horizontal", "avalanche at a tilt of 5.0°",
                 "surface angle at the avalanche: 14.0°", "repose angle + tilt", "avalanche threshold κ = 0.01"):
        assert any(lab.startswith(want) for lab in labels), (want, labels)
    assert bottom.get_yscale() == "log" and bottom.get_xlabel() == "tilt / deg"


def test_packings_figure_has_axis_labels(tiny_result, tmp_path, monkeypatch):
    res = json.loads(json.dumps(tiny_result))
    res["parameters"]["elongation"] = 0.0
    res["box"]["packing_fraction"] = 0.8                    # the 4-grain box is too small to measure one
    fig = _drawn(monkeypatch, plotting.figure_packings, [res], tmp_path / "fig2.png")
    assert all(ax.get_xlabel() == "x / σ" and ax.get_ylabel() == "y / σ" for ax in fig.axes)
