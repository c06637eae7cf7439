"""The ``granular`` command as a newcomer meets it: its help, its messages, its output files and figures.

Each test is quick: bad input is refused before anything runs, ``--dry-run`` runs nothing, and the
figures are drawn from a tiny run (4 grains, a fraction of a second) or from a hand-made result.
"""

from __future__ import annotations

import json
import os
import signal
import stat
import subprocess
import sys
import time

import matplotlib

matplotlib.use("Agg")

import matplotlib.figure  # noqa: E402
import numpy as np  # noqa: E402
import pytest  # noqa: E402

from granular import plotting  # noqa: E402
from granular.experiments.cli import (EXIT_INTERRUPTED, EXIT_NOT_AT_REST, _Progress, _sweep_row,  # noqa: E402
                                      build_parser, check_out_dir, main, prove_writable)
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
        assert main(["repose", *TINY, "--out", str(tmp_path / "run")]) == EXIT_NOT_AT_REST   # (4 grains, 0.02 s)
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
    assert main(["repose", *TINY, "--out", str(out)]) == EXIT_NOT_AT_REST     # 0.02 s is too short to settle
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
    # the drift's unit is the time axis's: degrees per sqrt(sigma/g)
    assert "sqrt(σ/g)" in fig.axes[0].get_xlabel() + fig.axes[1].get_xlabel()
    assert any(lab.startswith("drift -0.050° per sqrt(σ/g)") for lab in labels), labels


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


# ---------------------------------------------------------------------------------------- argparse in one line
def _one_line(argv, capsys, status=2) -> str:
    """Run ``granular ARGV``; check the exit status and that stderr is exactly one line; return it."""
    assert main(argv) == status
    err = capsys.readouterr().err
    assert err.endswith("\n") and err.count("\n") == 1, err
    return err.strip()


def test_no_abbreviations_an_unknown_option_is_one_line_with_what_was_meant(capsys):
    err = _one_line(["repose", "--n", "0", "--dry-run"], capsys)          # not --no-progress
    assert err.startswith("granular repose: error: unknown option --n: did you mean --grains?"), err
    err = _one_line(["repose", "--dt", "0", "--dry-run"], capsys)         # no such flag: the config key
    assert "unknown option --dt" in err and "dt_fraction" in err and "--config FILE" in err, err
    err = _one_line(["repose", "--seeds", "0", "--dry-run"], capsys)      # another command's option
    assert "granular sweep" in err and "granular study" in err and "--seed N" in err, err
    err = _one_line(["repose", "--grians", "3", "--dry-run"], capsys)     # a typo
    assert "did you mean --grains?" in err, err
    err = _one_line(["repose", "--bins", "30", "--dry-run"], capsys)      # a scene field with no flag
    assert "[scene] bins = ..." in err and "--config FILE" in err, err
    err = _one_line(["repose", "--no-prog", "--dry-run"], capsys)         # a prefix is not taken either
    assert "did you mean --no-progress?" in err, err
    err = _one_line(["sweep", "--seed", "3", "--dry-run"], capsys)
    assert "--first-seed" in err and "--seeds N" in err, err
    err = _one_line(["repose", "--dt=0", "--foo", "--dry-run"], capsys)   # several: each with its hint
    assert "unknown options --dt (" in err and "--foo (not an option of granular repose)" in err, err


def test_every_argparse_error_is_one_line_after_the_prefix(capsys):
    err = _one_line(["repose", "--grains", "abc"], capsys)
    assert err == "granular repose: error: --grains: invalid int value: 'abc'; see granular repose --help", err
    err = _one_line(["repose", "--integrator", "nonsense"], capsys)
    assert err.startswith("granular repose: error: --integrator: invalid choice: 'nonsense'"), err
    assert "velocity-verlet" in err and "usage:" not in err, err
    err = _one_line(["repsoe"], capsys)
    assert err.startswith("granular: error: unknown command 'repsoe'; did you mean repose?"), err
    err = _one_line([], capsys)
    assert err.startswith("granular: error: the following arguments are required: command"), err
    assert main(["--version"]) == 0 and capsys.readouterr().out.startswith("granular ")


def test_help_documents_the_exit_statuses():
    parser = build_parser()
    subs = next(a for a in parser._actions if a.dest == "command").choices
    for text in (parser.format_help(), subs["repose"].format_help(), subs["sweep"].format_help()):
        flat = " ".join(text.split())
        assert "3 the pile did not come to rest within --max-time" in flat and "130 interrupted" in flat, flat
        assert '"at_rest": false' in flat and "2 bad input" in flat, flat


def test_environment_errors_speak_shell(capsys, monkeypatch):
    monkeypatch.setenv("GRANULAR_ENGINE", "bogus")
    err = _one_line(["repose", "--dry-run"], capsys)
    assert err == ("granular repose: error: GRANULAR_ENGINE='bogus' is not an engine; use one of auto, compiled, "
                   "numpy, reference (e.g. export GRANULAR_ENGINE=auto) or unset it"), err
    monkeypatch.delenv("GRANULAR_ENGINE")
    monkeypatch.setenv("GRANULAR_THREADS", "0")
    err = _one_line(["sweep", "--quick", "--dry-run"], capsys)
    assert "GRANULAR_THREADS='0' is not a thread count" in err and "export GRANULAR_THREADS=2" in err, err
    assert "threads=" not in err and err.count("GRANULAR_THREADS") == 2, err      # no Python fix, no doubled prefix


# ---------------------------------------------------------------------------------------- --dry-run proves paths
def test_dry_run_proves_the_checkpoint_path_and_leaves_nothing(tmp_path, capsys):
    blocker = tmp_path / "passwd"
    blocker.write_text("a file, like /etc/passwd")
    err = _one_line(["repose", "--quick", "--checkpoint", str(blocker / "ck.npz"), "--out", str(tmp_path / "o"),
                     "--dry-run"], capsys)
    assert f"--checkpoint '{blocker / 'ck.npz'}': cannot be created" in err and "is a file" in err, err
    err = _one_line(["repose", "--quick", "--checkpoint", str(tmp_path), "--dry-run"], capsys)
    assert "is a directory; pass a file path" in err, err
    assert main(["repose", "--quick", "--checkpoint", str(tmp_path / "a" / "b" / "ck.npz"),
                 "--out", str(tmp_path / "new" / "out"), "--dry-run"]) == 0
    capsys.readouterr()
    assert sorted(p.name for p in tmp_path.iterdir()) == ["passwd"]       # proved by writing, then removed
    assert prove_writable(tmp_path / "x" / "f.npz", "--checkpoint") == tmp_path / "x" / "f.npz"
    assert not (tmp_path / "x").exists()


@pytest.mark.skipif(not os.path.isdir("/proc/self"), reason="needs /proc")
def test_dry_run_refuses_an_out_in_proc_even_as_root(capsys):
    for command in ("repose", "sweep"):
        err = _one_line([command, "--quick", "--out", "/proc/granular-no-such-dir", "--dry-run"], capsys)
        assert "--out '/proc/granular-no-such-dir': cannot be created" in err, err


def test_an_unreadable_checkpoint_says_which_files_to_delete(tmp_path, capsys):
    ck = tmp_path / "ck.npz"
    ck.write_bytes(b"PK\x03\x04 truncated")
    err = _one_line(["repose", "--quick", "--checkpoint", str(ck), "--out", str(tmp_path / "o"), "--dry-run"],
                    capsys)
    assert "truncated or corrupt" in err and f"rm {ck}" in err and "pass another --checkpoint" in err, err
    (tmp_path / "ck.prev.npz").write_bytes(b"garbage")
    err = _one_line(["repose", "--quick", "--checkpoint", str(ck), "--out", str(tmp_path / "o")], capsys)
    assert f"rm {ck} {tmp_path / 'ck.prev.npz'}" in err and "nor can the previous one" in err, err
    assert not (tmp_path / "o" / "result.json").exists()


# ---------------------------------------------------------------------------------------- not at rest
def test_a_run_that_does_not_reach_rest_exits_3_and_says_so(tmp_path, capsys):
    out = tmp_path / "run"
    assert main(["repose", *TINY, "--out", str(out)]) == EXIT_NOT_AT_REST
    cap = capsys.readouterr()
    first = cap.out.splitlines()[0]
    assert first.startswith("NOT AT REST: ") and "--max-time 0.02" in first and "not an angle of repose" in first
    assert "angle of repose" not in cap.out.splitlines()[1], cap.out
    assert "max_time" not in cap.err.replace("--max-time", ""), cap.err             # the flag, not the TOML key
    last = cap.err.strip().splitlines()[-1]
    assert "exit status 3" in last and "--max-time" in last and '"at_rest": false' in last, last
    res = json.loads((out / "result.json").read_text())
    assert res["at_rest"] is False and not res["pour"]["completed"]
    # from a configuration file, the hint names the file's key too
    cfg = tmp_path / "scene.toml"
    cfg.write_text("[scene]\nn_grains = 4\nbox_width = 4.0\nfloor_length = 10.0\nmax_time = 0.02\n"
                   "rest_threshold = 1e-2\n")
    assert main(["repose", "--config", str(cfg), "--no-progress", "--out", str(tmp_path / "c")]) == EXIT_NOT_AT_REST
    last = capsys.readouterr().err.strip().splitlines()[-1]
    assert "--max-time" in last and f"{cfg} sets scene.max_time and scene.rest_threshold" in last, last


# ---------------------------------------------------------------------------------------- Ctrl-C
#: a 4-grain scene that runs for 0.3 s simulated (57 000 steps, about 2 s), never at rest
LONG = ["--grains", "4", "--box-width", "4", "--floor-length", "10", "--max-time", "0.3",
        "--rest-threshold", "1e-9", "--no-progress"]


def _as_from_a_terminal():
    """(In the child, before exec.) Ctrl-C at its default, as a shell in a terminal starts a command: a child
    inherits an ignored SIGINT, and Python then installs no KeyboardInterrupt handler at all; in CI's full run
    some test had left SIGINT ignored in the pytest worker, and the interrupted sweep ran to its end (exit 0)."""
    signal.signal(signal.SIGINT, signal.SIG_DFL)


def _ctrl_c(cmd, ready, cwd, timeout=120):
    """Start ``cmd`` in its own session, wait until ``ready()`` is true, send SIGINT to the session (as a
    terminal's Ctrl-C does: to every process of it); return (exit status, stdout, stderr)."""
    proc = subprocess.Popen(cmd, cwd=cwd, start_new_session=True, stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                            text=True, preexec_fn=_as_from_a_terminal)
    deadline = time.monotonic() + timeout
    try:
        while not ready():
            if proc.poll() is not None:
                out, err = proc.communicate()
                pytest.fail(f"the run ended ({proc.returncode}) before Ctrl-C: {out} {err}")
            if time.monotonic() > deadline:      # (a guard against a hang, not a claim about speed)
                pytest.fail("not ready within the timeout")
            time.sleep(0.01)
        os.killpg(proc.pid, signal.SIGINT)
        out, err = proc.communicate(timeout=timeout)
        deadline = time.monotonic() + 30
        while _alive(proc.pid):                  # nothing of it keeps running (a sweep's workers neither)
            if time.monotonic() > deadline:      # (a guard against a hang, not a claim about speed)
                pytest.fail("a process of the interrupted command is still running")
            time.sleep(0.05)
    finally:
        if proc.poll() is None or _alive(proc.pid):
            os.killpg(proc.pid, signal.SIGKILL)
            proc.communicate()
    return proc.returncode, out, err


def _alive(group: int) -> bool:
    try:
        os.killpg(group, 0)
    except ProcessLookupError:
        return False
    return True


def _granular(*args):
    return [sys.executable, "-m", "granular", *args]


def test_ctrl_c_checkpoints_says_one_line_exits_130_and_the_same_command_resumes(tmp_path):
    from granular.checkpoint import read_checkpoint
    from granular.experiments.runs import run_repose
    from granular.io import to_jsonable
    from granular.experiments.presets import PaperScene

    ck, out = tmp_path / "ck.npz", tmp_path / "out"
    cmd = _granular("repose", *LONG, "--seed", "2", "--checkpoint", str(ck), "--checkpoint-every", "300",
                    "--out", str(out))
    status, stdout, err = _ctrl_c(cmd, ck.exists, tmp_path)
    assert status == EXIT_INTERRUPTED, err
    assert "Traceback" not in err and err.count("\n") == 1 and stdout == "", err
    assert err.startswith("granular repose: interrupted at step ") and "rerun the same command to resume" in err, err
    step = int(err.split("interrupted at step ")[1].split(",")[0])
    assert read_checkpoint(ck)[0]["step"] == step            # saved where it stopped, not at the last 300
    again = subprocess.run(cmd, cwd=tmp_path, capture_output=True, text=True, timeout=300)
    assert again.returncode == EXIT_NOT_AT_REST, again.stderr
    assert f"resumed from the checkpoint at step {step}" in again.stderr
    res = json.loads((out / "result.json").read_text())
    ref = run_repose(PaperScene(n_grains=4, box_width=4.0, floor_length=10.0, max_time=0.3, rest_threshold=1e-9),
                     2)
    ref.pop("_sim")
    ref = to_jsonable(ref)                              # the run never interrupted, bit for bit
    for key in ("steps", "angle", "box", "pile_profile", "angle_history", "snapshots"):
        assert res[key] == ref[key], key


def test_ctrl_c_without_a_checkpoint_says_how_to_turn_one_on(tmp_path):
    out = tmp_path / "out"
    status, stdout, err = _ctrl_c(_granular("repose", *LONG, "--out", str(out)),
                                  lambda: (out / "config.toml").exists(), tmp_path)
    assert status == EXIT_INTERRUPTED and "Traceback" not in err and err.count("\n") == 1, err
    assert err.startswith("granular repose: interrupted") and "--checkpoint-every" in err, err
    assert not (out / "result.json").exists()


def test_ctrl_c_stops_a_sweep_and_its_workers_with_one_line(tmp_path):
    out = tmp_path / "sweep"
    cmd = _granular("sweep", *LONG[:-1], "--max-time", "5", "--elongation", "0,0.6", "--seeds", "1",
                    "--workers", "2", "--checkpoint-every", "300", "--no-progress", "--out", str(out))
    status, stdout, err = _ctrl_c(cmd, lambda: len(list((out / "checkpoints").glob("*.npz"))) >= 2
                                  if (out / "checkpoints").is_dir() else False, tmp_path)
    lines = err.strip().splitlines()
    files = sorted(str(f.relative_to(out)) for f in out.rglob("*")) if out.is_dir() else []
    assert status == EXIT_INTERRUPTED and "Traceback" not in err, f"exit {status}; stderr: {err}; stdout: {stdout}; {files}"
    assert lines[-1].startswith("granular sweep: interrupted") and "rerun the same command" in lines[-1], err
    assert len(lines) == 2 and lines[0].startswith("granular sweep: 2 elongations"), err   # (the start line)


# ---------------------------------------------------------------------------------------- progress
class _FakeState:
    step = 1200


class _FakeSim:
    t = 0.25
    state = _FakeState()


def test_progress_says_its_rate_in_simulated_seconds_per_second(capsys):
    prog = _Progress(True)
    prog("pour", _FakeSim(), 1e-3)
    prog.bar.refresh()
    text = capsys.readouterr().err
    prog.close()
    assert "s simulated" in text and "s(sim)" not in text, text
    assert "s simulated per s of wall time" in text or "starting" in text, text


def test_a_library_warning_is_one_line_at_the_shell(monkeypatch, tmp_path, capsys):
    """workers x threads above the cores: the sweep lowers the threads and says so in one line."""
    from granular import settings
    from granular.experiments import sweep

    monkeypatch.setattr(sweep, "available_cores", lambda: 2)
    settings.override("GRANULAR_THREADS", 2)
    try:
        code = main(["sweep", "--quick", "--elongation", "0", "--seeds", "1", "--workers", "2", "--out",
                     str(tmp_path / "s"), "--no-progress"])
    finally:
        settings.override("GRANULAR_THREADS", None)
    err = capsys.readouterr().err
    lines = [ln for ln in err.splitlines() if "warning" in ln]
    assert code in (0, 3), err
    assert len(lines) == 1 and lines[0].startswith("granular sweep: warning: 2 workers x GRANULAR_THREADS=2"), err
    assert "sweep.py" not in err and "execute_runs(" not in err
