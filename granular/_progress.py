"""The progress bar class: tqdm's notebook widget in a Jupyter kernel that has ipywidgets, its text bar
everywhere else.

``tqdm.auto`` alone warns ``TqdmWarning: IProgress not found. Please update jupyter and ipywidgets`` (with
the path of tqdm's file) in a kernel without ipywidgets, as in the executed tutorials of the docs site;
here the text bar is used then, silently (``pip install -e ".[notebooks]"`` brings ipywidgets for the
widget).

>>> tqdm().__name__ in ("tqdm", "tqdm_notebook")
True
"""

from __future__ import annotations

import importlib.util
import sys


def tqdm():
    """The ``tqdm`` class to use here."""
    if "ipykernel" in sys.modules and importlib.util.find_spec("ipywidgets") is not None:
        from tqdm.auto import tqdm as bar
    else:
        from tqdm.std import tqdm as bar
    return bar
