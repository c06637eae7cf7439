"""The old home of :mod:`granular.experiments.cli`, kept as an alias so that ``granular.cli`` imports as before.

``import granular.cli`` gives the very module object ``granular.experiments.cli`` (no copy, no
warning): its names, its private helpers and a monkeypatch of either are the same. New code
imports from ``granular.experiments.cli``.
"""

import sys

from .experiments import cli as _home

sys.modules[__name__] = _home
