"""Each parameter is validated once, at the boundary where a user gives it (issue 23): the elongation.

The rule of a dimer's elongation (a finite real number >= 0) is written once,
:func:`granular.grains.shapes.check_elongation`; the boundaries call it (``Dimer``, ``dimer_population``,
and ``validate_scene`` for ``PaperScene``, the command line and the TOML files, with the flag or the key
in the message), and the layers inside trust what it returned.
"""

from __future__ import annotations

import re
from pathlib import Path

import numpy as np
import pytest

import granular.errors as errors_module
from granular.errors import GranularError
from granular.experiments.cli import build_parser, main
from granular.experiments.config import loads_scene, loads_sweep
from granular.grains import Dimer, dimer_population

PACKAGE = Path(__file__).resolve().parent.parent / "granular"


def _one_message(text: str, name: str, value: str) -> None:
    """One problem, naming the parameter, the value, the rule and a fix."""
    assert text.count(name) >= 1, text
    assert value in text and ">= 0" in text and "pass " in text, text
    assert "problems" not in text and "\n" not in text.strip(), text


@pytest.mark.parametrize("bad", [-0.5, float("nan"), float("inf"), "0.6", True])
def test_a_bad_elongation_in_python_names_the_parameter_the_value_the_rule_and_the_fix(bad):
    with pytest.raises(GranularError) as err:
        Dimer(elongation=bad)
    msg = str(err.value)
    assert msg.startswith("Dimer: elongation must be >= 0 and finite"), msg
    assert repr(bad) in msg and "pass the centre-to-centre distance e >= 0" in msg, msg
    with pytest.raises(GranularError, match=r"^dimer_population: elongation must be >= 0 and finite"):
        dimer_population(0, "A", elongation=bad)         # no grain built, still refused at its boundary


def test_a_bad_elongation_on_the_command_line_names_the_flag(capsys):
    assert main(["repose", "--elongation", "-0.5", "--dry-run"]) == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith("granular repose: error: "), err
    _one_message(err, "--elongation", "-0.5")
    assert "scene.elongation" not in err and "Dimer" not in err, err


def test_a_bad_elongation_in_a_toml_file_names_the_key():
    with pytest.raises(GranularError) as err:
        loads_scene("[scene]\nelongation = -0.5\n", "scene.toml")
    _one_message(str(err.value), "scene.elongation", "-0.5")
    assert str(err.value).startswith("scene.toml: "), err.value
    with pytest.raises(GranularError) as err:
        loads_sweep("[sweep]\nelongations = [0.0, -0.5]\nseeds = 1\n", "sweep.toml")
    _one_message(str(err.value), "sweep.elongations[1]", "-0.5")


def test_the_rule_is_checked_once_per_boundary(monkeypatch):
    """Count the checks of an elongation from the command line to the grains: each boundary checks it once.

    ``check_elongation`` is the only function that applies the rule (see the grep test below), through
    :func:`granular.errors.check_nonnegative`; spying on that one sees every check.
    """
    import granular.grains.shapes as shapes
    from granular.experiments.cli import _scene

    seen = []
    real = errors_module.check_nonnegative

    def spy(owner, name, value, fix=None):
        if "elongation" in str(name):
            seen.append((owner, name))
        return real(owner, name, value, fix)

    monkeypatch.setattr(shapes, "check_nonnegative", spy)
    scene = _scene(build_parser().parse_args(["repose", "--elongation", "0.6", "--quick"]))
    # the command line's boundary (its flag), and the reference grain validate_scene builds (a Dimer: its own)
    assert seen == [("granular repose", "--elongation"), ("Dimer", "elongation")], seen
    seen.clear()
    scene.grains(np.random.default_rng(1))                  # class A: one Dimer, shared by every grain
    assert seen == [("dimer_population", "elongation"), ("Dimer", "elongation")], seen
    seen.clear()
    loads_sweep("[sweep]\nelongations = [0.0, 0.6]\nseeds = 1\n", "s.toml")
    assert [name for _, name in seen] == ["sweep.elongations[0]", "elongation", "sweep.elongations[1]",
                                          "elongation"], seen


def test_the_elongation_rule_is_written_once():
    """No module of the package checks an elongation's range but :func:`check_elongation` (grep)."""
    rule = re.compile(r"check_nonnegative\([^)]*elong|elong\w*\s*(>=|<|<=)\s*0(\.0)?\b|_NONNEGATIVE\s*=.*elongation")
    hits = []
    for path in PACKAGE.rglob("*.py"):
        if "testing" in path.parts:
            continue
        for no, line in enumerate(path.read_text().splitlines(), 1):
            if rule.search(line) and not line.lstrip().startswith(("#", ">>>")):
                hits.append(f"{path.relative_to(PACKAGE)}:{no}: {line.strip()}")
    assert hits == [], "\n".join(hits)
    src = (PACKAGE / "grains" / "shapes.py").read_text()
    assert "def check_elongation(" in src and "check_nonnegative(owner, name, value" in src
