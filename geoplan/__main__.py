"""``python -m geoplan`` and the ``geoplan`` console script: the command line (see :mod:`geoplan.cli`).

The command starts here, in a module that imports only the standard library and
:mod:`geoplan._cli_safety`, so that Ctrl-C is handled before :mod:`geoplan.cli` (and what
it imports) is loaded.
"""

import signal
import sys

from geoplan._cli_safety import install_interrupt_handler, interrupt_guard


def console() -> None:  # pragma: no cover - runs as the command
    """The ``geoplan`` command: Ctrl-C is handled before anything else is imported.

    The console script and ``python -m geoplan`` start here, so that an interrupt while the
    command line itself is being imported also ends in one line and status 130.
    """
    previous = install_interrupt_handler()
    try:
        from geoplan.cli import main
    finally:
        signal.signal(signal.SIGINT, previous)
    with interrupt_guard():
        sys.exit(main())


if __name__ == "__main__":  # pragma: no cover
    console()
