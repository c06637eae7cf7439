"""The old home of :mod:`granular.experiments.presets`, kept as an alias so that ``granular.presets`` imports as before.

``import granular.presets`` gives the very module object ``granular.experiments.presets`` (no copy, no
warning): its names, its private helpers and a monkeypatch of either are the same. New code
imports from ``granular.experiments.presets``.
"""

import sys

from .experiments import presets as _home

sys.modules[__name__] = _home
