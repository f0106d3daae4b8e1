"""``python -m geoplan.cli``: the command line, as ``python -m geoplan`` runs it."""

import sys

from geoplan.cli import main

if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
