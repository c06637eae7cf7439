"""Every tutorial as the notebook the site hands out: built from its script, it runs in a Jupyter kernel.

The notebook is made by ``docs/_ext/notebooks.py`` (what the docs build writes beside each tutorial page)
and executed with nbclient on a ``python3`` kernel (ipykernel) in fast mode (``GRANULAR_FAST=1``), in a
fresh working directory, as a student who downloaded it would run it. One test per tutorial, so that
pytest-xdist spreads them over the cores. ``tests/test_tutorials.py`` runs the same files as scripts.

Each notebook must run without error, save its figures in ``figures/`` of its working directory and say
so with a path relative to it (nothing of the machine in its output); the pour (tutorial 4) and the
tilt (tutorial 7) must show an animation that plays in the notebook (HTML and JavaScript).
"""

from __future__ import annotations

import importlib.util
import json
import re
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
TUTORIALS = sorted((ROOT / "tutorials").glob("[0-9][0-9]_*.py"))
#: tutorials that need optional packages (pip install -e ".[test]" installs them)
NEEDS = {"10_force_chains_and_order": {"gsd": "gsd", "freud": "freud-analysis"}}
#: tutorials that show an in-notebook animation
ANIMATED = {"04_pouring_and_packing", "07_tilting_and_avalanches"}


def _notebooks():
    spec = importlib.util.spec_from_file_location("granular_docs_notebooks", ROOT / "docs" / "_ext" / "notebooks.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def _needs_jupyter():
    for module, package in (("jupytext", "jupytext"), ("nbformat", "nbformat"), ("nbclient", "nbclient"),
                            ("ipykernel", "ipykernel")):
        pytest.importorskip(module, reason=f"the notebooks are not tested: {package} is not installed "
                                           f"(pip install -e \".[test]\")")


def _text(output) -> str:
    if output.get("output_type") == "stream":
        return output.get("text", "")
    if output.get("output_type") == "error":
        return "\n".join(output.get("traceback", []))
    data = output.get("data", {})
    return "\n".join(str(data.get(k, "")) for k in ("text/plain", "text/html"))


def test_notebooks_are_built_from_the_scripts_with_a_kernel():
    _needs_jupyter()
    import jupytext
    import nbformat

    nbs = _notebooks()
    for path in TUTORIALS:
        nb = nbformat.reads(nbs.notebook_text(path), as_version=4)
        nbformat.validate(nb)
        assert nb.metadata["kernelspec"] == {"name": "python3", "display_name": "Python 3 (ipykernel)",
                                             "language": "python"}, path.name
        assert nb.metadata["language_info"]["name"] == "python"
        script = jupytext.read(path)
        assert [(c.cell_type, c.source) for c in nb.cells if c.cell_type == "code"] == \
            [(c.cell_type, c.source) for c in script.cells if c.cell_type == "code"], path.name
        assert len(nb.cells) == len(script.cells), path.name
        # images of the text travel inside the notebook (a downloaded notebook has no docs/figures/ beside it)
        for cell in nb.cells:
            if cell.cell_type == "markdown":
                local = re.findall(r"!\[[^\]]*\]\((?!https?:|attachment:)([^)]+)\)", cell.source)
                assert not local, f"{path.name}: images left as links to files: {local}"
                for name in re.findall(r"\(attachment:([^)]+)\)", cell.source):
                    assert name in cell.get("attachments", {}), f"{path.name}: attachment {name} missing"


def test_images_are_embedded(tmp_path):
    """A Markdown cell's image from the repository becomes an attachment; a missing one stays a link."""
    _needs_jupyter()
    (tmp_path / "img.png").write_bytes(b"\x89PNG\r\n\x1a\nfake")
    script = tmp_path / "01_x.py"
    script.write_text("# %% [markdown]\n# # 1. X\n#\n# ![a picture](img.png) ![gone](nothere.png)\n\n# %%\nx = 1\n",
                      encoding="utf-8")
    nb = json.loads(_notebooks().notebook_text(script))
    cell = nb["cells"][0]
    assert "](attachment:img.png)" in "".join(cell["source"]) and "](nothere.png)" in "".join(cell["source"])
    assert list(cell["attachments"]) == ["img.png"] and "image/png" in cell["attachments"]["img.png"]


@pytest.mark.parametrize("path", TUTORIALS, ids=lambda p: p.stem)
def test_notebook_runs(path, tmp_path, monkeypatch):
    _needs_jupyter()
    for module, package in NEEDS.get(path.stem, {}).items():
        pytest.importorskip(module, reason=f"{path.name} needs {package}: pip install 'granular[io]'")
    import nbformat
    from nbclient import NotebookClient

    monkeypatch.setenv("GRANULAR_FAST", "1")          # the kernel inherits the environment
    monkeypatch.delenv("GRANULAR_FIGURES", raising=False)
    monkeypatch.delenv("MPLBACKEND", raising=False)
    nb = nbformat.reads(_notebooks().notebook_text(path), as_version=4)
    client = NotebookClient(nb, timeout=900, kernel_name=nb.metadata["kernelspec"]["name"],
                            resources={"metadata": {"path": str(tmp_path)}})   # the kernel's working directory
    client.execute()                                   # raises CellExecutionError, with the cell, on an error
    outputs = [o for c in nb.cells if c.cell_type == "code" for o in c.get("outputs", [])]
    text = "\n".join(_text(o) for o in outputs)
    saved = sorted((tmp_path / "figures").glob("*.png"))
    assert saved, f"{path.name} saved no figure in figures/ of its working directory"
    assert all(p.name.startswith(path.name[:3]) for p in saved), [p.name for p in saved]
    for p in saved:
        assert f"figure saved: figures/{p.name}" in text, f"{path.name} did not print where {p.name} went"
    assert str(tmp_path) not in text, f"{path.name}: its output shows the path of its working directory"
    assert "Warning" not in "".join(o.get("text", "") for o in outputs if o.get("name") == "stderr"), \
        f"{path.name} warns: " + "".join(o.get("text", "") for o in outputs if o.get("name") == "stderr")[:500]
    players = [o for o in outputs if "text/html" in o.get("data", {}) and "<script" in o["data"]["text/html"]
               and "data:image/png;base64" in o["data"]["text/html"]]
    if path.stem in ANIMATED:
        assert players, f"{path.name} shows no animation in the notebook"
        html = players[0]["data"]["text/html"]
        assert html.count("data:image/png;base64") >= 5, "the animation has fewer than 5 frames"
        assert "src=\"http" not in html and "src='http" not in html, "the animation loads a script from the web"
