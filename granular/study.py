"""The old home of :mod:`granular.experiments.study`, kept as an alias so that ``granular.study`` imports as before.

``import granular.study`` gives the very module object ``granular.experiments.study`` (no copy, no
warning): its names, its private helpers and a monkeypatch of either are the same. New code
imports from ``granular.experiments.study``.
"""

import sys

from .experiments import study as _home

sys.modules[__name__] = _home
