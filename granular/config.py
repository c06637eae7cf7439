"""The old home of :mod:`granular.experiments.config`, kept as an alias so that ``granular.config`` imports as before.

``import granular.config`` gives the very module object ``granular.experiments.config`` (no copy, no
warning): its names, its private helpers and a monkeypatch of either are the same. New code
imports from ``granular.experiments.config``.
"""

import sys

from .experiments import config as _home

sys.modules[__name__] = _home
