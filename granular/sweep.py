"""The old home of :mod:`granular.experiments.sweep`, kept as an alias so that ``granular.sweep`` imports as before.

``import granular.sweep`` gives the very module object ``granular.experiments.sweep`` (no copy, no
warning): its names, its private helpers and a monkeypatch of either are the same. New code
imports from ``granular.experiments.sweep``.
"""

import sys

from .experiments import sweep as _home

sys.modules[__name__] = _home
