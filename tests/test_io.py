"""Provenance: the commit a result was made with, and whether the code was modified."""

import shutil
import subprocess

import pytest

from granular.io import git_commit


@pytest.mark.skipif(shutil.which("git") is None, reason="needs git")
def test_git_commit_says_when_tracked_files_were_modified(tmp_path):
    def git(*args):
        subprocess.run(["git", *args], cwd=tmp_path, check=True, capture_output=True)

    git("init", "-q")
    (tmp_path / "code.py").write_text("x = 1\n")
    git("add", "code.py")
    git("-c", "user.name=t", "-c", "user.email=t@t", "commit", "-q", "-m", "one")
    clean = git_commit(tmp_path)
    assert clean and "+" not in clean and len(clean) >= 7
    (tmp_path / "results.json").write_text("{}")          # untracked output does not count
    assert git_commit(tmp_path) == clean
    (tmp_path / "code.py").write_text("x = 2\n")          # modified code does
    assert git_commit(tmp_path) == clean + "+dirty"


def test_git_commit_outside_a_repository_is_none(tmp_path):
    assert git_commit(tmp_path) is None
