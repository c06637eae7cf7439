"""``python -m granular`` = the ``granular`` command."""

import sys

try:
    from .experiments.cli import main
except KeyboardInterrupt:                 # Ctrl-C while Python still imports: one line, not a traceback
    print("granular: interrupted while starting; nothing was run", file=sys.stderr)
    sys.exit(130)

sys.exit(main())
