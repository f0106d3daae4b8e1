"""The parser of the ``geoplan`` command and :func:`main`, which runs it.

Bad input ends in a clear message and a non-zero exit status, never a traceback: 1 for
invalid input, 2 for wrong usage, 130 after Ctrl-C, 141 when standard output closes.
"""

from __future__ import annotations

import argparse
import logging
import sys
from typing import Sequence

from geoplan.errors import GeoplanError, KnowledgeError

from . import experiments, info, missions, models, onboard
from ._args import Command

__all__ = ["main", "build_parser"]

log = logging.getLogger(__name__)

#: the commands that run numba kernels (a first run compiles them)
_JIT_COMMANDS = frozenset({"plan", "observe", "query"})  # simulate and init: after their refusals


def build_parser() -> argparse.ArgumentParser:
    """The parser of every sub-command, in the order of ``geoplan --help``."""
    from geoplan import __version__

    from ._help import SuggestingParser

    p = SuggestingParser(
        prog="geoplan",
        description="Autonomous science: validate, draw and query domain knowledge; plan sensing missions.",
    )
    p.add_argument("--version", action="version", version=f"geoplan {__version__}")
    p.add_argument("-v", "--verbose", action="store_true", help="log what happens")
    sub = p.add_subparsers(dest="command", metavar="COMMAND")
    sub.required = True

    def add(name: str, func: Command, help: str, epilog: str | None = None) -> argparse.ArgumentParser:
        sp = sub.add_parser(name, help=help, description=help, epilog=epilog)
        sp.set_defaults(func=func)
        return sp

    for group in (models, missions, onboard, experiments, info):
        group.add_commands(add)
    return p


def main(argv: Sequence[str] | None = None) -> int:
    """Run the command line; return the exit status.

    Ctrl-C at any moment leaves complete files or none and exits 130; a closed standard output
    (``| head -1``) ends quietly with 141 (see :mod:`geoplan._cli_safety`).
    """
    from geoplan._cli_safety import interrupt_guard, quiet_broken_pipe

    with interrupt_guard():
        return quiet_broken_pipe(lambda: _main(argv))


def _main(argv: Sequence[str] | None) -> int:
    import warnings

    # pgmpy announces deprecations of modules geoplan does not use; keep them off the terminal
    warnings.filterwarnings("ignore", category=FutureWarning, module=r"pgmpy(\.|$)")
    parser = build_parser()
    args = parser.parse_args(argv)
    logging.basicConfig(level=logging.INFO if args.verbose else logging.WARNING,
                        format="%(levelname)s %(name)s: %(message)s")
    try:
        if args.command in _JIT_COMMANDS:  # numba compiles on a first run: say so
            from geoplan._progress import compile_notice

            with compile_notice(quiet=bool(getattr(args, "quiet", False))):
                return int(args.func(args))
        return int(args.func(args))
    except GeoplanError as exc:
        print(f"error: {exc}" if not isinstance(exc, KnowledgeError) else str(exc), file=sys.stderr)
        return 1
    except KeyboardInterrupt:  # pragma: no cover - only when the guard could not be installed
        print("interrupted", file=sys.stderr)
        return 130
    except BrokenPipeError:
        raise
    except Exception as exc:  # pragma: no cover - a bug, not bad input: say so, briefly
        if args.verbose:
            raise
        from knowledge.interchange import scalar_text

        shown = scalar_text(str(exc))  # 0.5, not np.float64(0.5)
        print(f"internal error: {type(exc).__name__}: {shown}\n    (run with --verbose for the traceback, and "
              "please report it)", file=sys.stderr)
        return 3
