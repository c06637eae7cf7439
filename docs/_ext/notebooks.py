"""The tutorials as Jupyter notebooks: built from the jupytext percent scripts in ``tutorials/``.

The scripts are the only source; the notebooks are generated, never committed. The docs build
(``docs/_ext/hooks.py``) writes one beside each tutorial page (``tutorials/NN_name/NN_name.ipynb``) and
links it for download next to the script, and ``tests/test_notebooks.py`` executes each one with nbclient.
A teacher can make one by hand too::

    python docs/_ext/notebooks.py tutorials/05_angle_of_repose.py      # writes 05_angle_of_repose.ipynb here

What :func:`tutorial_notebook` adds to what ``jupytext --to notebook`` gives:

* a **kernelspec** (``python3``) and ``language_info``, so Jupyter opens the notebook on a Python kernel
  without asking (jupytext alone writes none);
* the images the text links from the repository (``![...](../docs/figures/pour.gif)``) **embedded as cell
  attachments**, so a downloaded notebook shows them wherever it is opened;
* no jupytext pairing metadata (a handed-out notebook is a plain notebook, not half of a pair).

Only nbformat and jupytext are needed (both come with the ``docs``, ``test`` and ``notebooks`` extras).
"""

from __future__ import annotations

import base64
import mimetypes
import re
import sys
from pathlib import Path

KERNELSPEC = {"name": "python3", "display_name": "Python 3 (ipykernel)", "language": "python"}
LANGUAGE_INFO = {"name": "python", "file_extension": ".py", "mimetype": "text/x-python"}
_IMAGE = re.compile(r"!\[([^\]]*)\]\(((?!https?:|data:|attachment:)[^)\s]+\.(?:gif|png|jpe?g|svg))\)")


def _embed_images(cell, base: Path) -> None:
    """Replace the local images of a Markdown cell by attachments (``attachment:name``)."""
    attachments = dict(cell.get("attachments") or {})

    def embed(m):
        target = (base / m.group(2)).resolve()
        if not target.is_file():                  # leave a broken link as it is: the docs build reports it
            return m.group(0)
        mime = mimetypes.guess_type(target.name)[0] or "application/octet-stream"
        attachments[target.name] = {mime: base64.b64encode(target.read_bytes()).decode("ascii")}
        return f"![{m.group(1)}](attachment:{target.name})"

    cell["source"] = _IMAGE.sub(embed, cell["source"])
    if attachments:
        cell["attachments"] = attachments


def tutorial_notebook(path):
    """The notebook (an ``nbformat.NotebookNode``, version 4) of the jupytext percent script ``path``."""
    import jupytext

    path = Path(path)
    nb = jupytext.read(path, fmt="py:percent")
    nb.metadata.pop("jupytext", None)
    nb.metadata["kernelspec"] = dict(KERNELSPEC)
    nb.metadata["language_info"] = dict(LANGUAGE_INFO)
    for cell in nb.cells:
        if cell.cell_type == "markdown":
            _embed_images(cell, path.parent)
    return nb


def notebook_text(path) -> str:
    """:func:`tutorial_notebook` as the JSON text of an ``.ipynb`` file."""
    import nbformat

    nb = tutorial_notebook(path)
    nbformat.validate(nb)
    return nbformat.writes(nb)


def main(argv: list[str]) -> int:
    if not argv:
        print("usage: python docs/_ext/notebooks.py tutorials/NN_name.py [...]  (writes NN_name.ipynb in the "
              "current directory)", file=sys.stderr)
        return 2
    for name in argv:
        out = Path(Path(name).stem + ".ipynb")
        out.write_text(notebook_text(name), encoding="utf-8")
        print(f"notebook written: {out}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main(sys.argv[1:]))
