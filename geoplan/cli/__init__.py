"""The ``geoplan`` command line.

Every sub-command has ``--help``.  Bad input ends in a clear message and a non-zero exit
status, never a traceback: 1 for invalid input, 2 for wrong usage.

One module per group of sub-commands: :mod:`.models` (validate, check, show, query, import,
export), :mod:`.missions` (simulate, perceive), :mod:`.onboard` (init, status, plan, observe),
:mod:`.experiments` (experiment, report), :mod:`.info` (planners, schema); :mod:`.app` builds
the parser and runs it (:func:`main`), :mod:`._args` holds what the commands share and
:mod:`._help` the suggestions and the planners' help.  Each imports only the standard library
at the top, so that ``geoplan --help`` stays fast; a command imports what it needs when it runs.
The console script starts in :func:`geoplan.__main__.console`.
"""

from __future__ import annotations

from .app import build_parser, main

__all__ = ["main", "build_parser"]
