"""``python -m granular`` = the ``granular`` command."""

import sys

from .experiments.cli import main

sys.exit(main())
