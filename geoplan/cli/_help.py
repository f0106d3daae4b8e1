"""Help that helps: "did you mean" for commands and options, and the planners' options.

Only the standard library and :mod:`geoplan.planners.options` (itself light) are imported,
so that ``geoplan --help`` stays fast.
"""

from __future__ import annotations

import argparse
import difflib
import re
import sys
from typing import NoReturn

__all__ = ["SuggestingParser", "planners_epilog", "planners_listing"]


class SuggestingParser(argparse.ArgumentParser):
    """An argument parser whose errors suggest the closest command or option (difflib)."""

    def error(self, message: str) -> NoReturn:
        m = re.search(r"invalid choice: '([^']*)' \(choose from (.*)\)", message)
        if m:
            choices = re.findall(r"'([^']*)'", m.group(2)) or [c.strip() for c in m.group(2).split(",")]
            close = difflib.get_close_matches(m.group(1), choices, n=1)
            if close:
                message = f"{message}; did you mean '{close[0]}'?"
        m = re.search(r"unrecognized arguments: (.*)", message)
        if m:
            known = sorted({s for parser in _all_parsers(self) for a in parser._actions
                            for s in a.option_strings if s.startswith("--")})
            hints = []
            for word in m.group(1).split():
                if word.startswith("-"):
                    close = difflib.get_close_matches(word.split("=", 1)[0], known, n=1)
                    if close and close[0] == word.split("=", 1)[0]:  # an option of another command
                        hints.append(f"'{word}' is not an option of this command")
                    elif close:
                        hints.append(f"'{word}': did you mean '{close[0]}'?")
            if hints:
                message = f"{message} ({'; '.join(hints)})"
        self.print_usage(sys.stderr)
        self.exit(2, f"{self.prog}: error: {message}\n")


def _all_parsers(parser: argparse.ArgumentParser) -> list[argparse.ArgumentParser]:
    """``parser`` and its sub-command parsers (an unknown option is reported by the top one)."""
    out = [parser]
    for a in parser._actions:
        if isinstance(a, argparse._SubParsersAction):
            out.extend(a.choices.values())
    return out


def planners_epilog() -> str:
    """The built-in planners and their options, for the help of ``simulate`` and ``plan``."""
    from geoplan.planners.options import BUILTIN_OPTIONS

    parts = []
    for name, opts in BUILTIN_OPTIONS.items():
        parts.append(f"{name}: " + (", ".join(f"{o.name}={o.default!r}" for o in opts) if opts else "no options"))
    return ("planners and their options (--option NAME=VALUE; 'geoplan planners' explains each): "
            + "; ".join(parts))


def planners_listing() -> str:
    """Every planner (built-in and plug-in) with its declared options, for ``geoplan planners``."""
    from geoplan.planners import available_planners, planner_options
    from geoplan.planners.options import BUILTIN_PLANNERS, describe

    return "\n".join(describe(n, planner_options(n), BUILTIN_PLANNERS.get(n, "a plug-in planner"))
                     for n in available_planners())
