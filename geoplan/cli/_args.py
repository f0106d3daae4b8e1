"""What the commands of :mod:`geoplan.cli` share: argument types, planner options, the mission.

Only the standard library and :mod:`geoplan.errors` are imported at the top: ``geoplan
--help`` stays fast.
"""

from __future__ import annotations

import argparse
import json
import sys
from typing import TYPE_CHECKING, Any, Callable, ContextManager, Protocol, Sequence, cast

from geoplan.errors import GeoplanError

if TYPE_CHECKING:  # pragma: no cover
    from geoplan.mission import Mission
    from geoplan.rover import Pose

__all__ = ["Add", "Command", "planner_help"]

#: a command: the parsed arguments in, the exit status out
Command = Callable[[argparse.Namespace], int]


class Add(Protocol):
    """Adds a sub-command to the parser (``name``, its function, its help and epilog)."""

    def __call__(self, name: str, func: Command, help: str, epilog: str | None = None) -> argparse.ArgumentParser:
        ...


def _grid(text: str) -> tuple[int, int]:
    try:
        r, c = text.lower().split("x")
        rows, cols = int(r), int(c)
    except ValueError:
        raise argparse.ArgumentTypeError(f"'{text}' is not a grid size; write ROWSxCOLS, e.g. 3x3") from None
    if rows < 1 or cols < 1:
        raise argparse.ArgumentTypeError(f"'{text}': a grid needs at least 1x1 cells")
    return rows, cols


def _budget(text: str) -> float:
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"'{text}' is not a budget; give a number, e.g. 100") from None
    if not (value >= 0 and value < float("inf")):
        raise argparse.ArgumentTypeError(f"a budget must be a finite number >= 0, not {text}")
    return value


def _evidence(text: str) -> tuple[str, str]:
    if "=" not in text:
        raise argparse.ArgumentTypeError(f"'{text}' is not evidence; write VARIABLE=STATE, e.g. 'U[0,0]=high'")
    var, state = text.split("=", 1)
    return var.strip(), state.strip()


def _pose(text: str) -> "Pose":
    from geoplan.rover import Pose

    try:
        x, y, h = (int(v) for v in text.split(","))
    except ValueError:
        raise argparse.ArgumentTypeError(f"'{text}' is not a pose; write X,Y,HEADING, e.g. 3,5,0") from None
    if not 0 <= h <= 7:
        raise argparse.ArgumentTypeError(f"heading {h} is not in 0..7 (0 east, counter-clockwise)")
    return Pose(x, y, h)


def _options(pairs: list[str]) -> dict[str, Any]:
    out: dict[str, Any] = {}
    for pair in pairs:
        if "=" not in pair:
            raise GeoplanError(f"planner option '{pair}' must be NAME=VALUE, e.g. samples=20")
        k, v = pair.split("=", 1)
        try:
            out[k.strip()] = json.loads(v)
        except json.JSONDecodeError:
            out[k.strip()] = v
    return out


def _planner_options(args: argparse.Namespace) -> dict[str, Any]:
    """The ``--option`` pairs, checked against the planner's declared options before any work."""
    from geoplan.planners import PlannerError, planner_options
    from geoplan.planners.options import OptionError, check_options

    options = _options(args.option)
    try:
        return check_options(args.planner, planner_options(args.planner), options)
    except OptionError as exc:
        raise PlannerError(str(exc)) from None


def _mission(path: str) -> "Mission":
    from geoplan.mission import load_mission
    from geoplan.sources import resolve_source

    mission = load_mission(resolve_source(path))
    for w in mission.warnings:  # never silent: a mission with warnings still runs, and says so
        print(w, file=sys.stderr)
    return mission


def _compile_notice(args: argparse.Namespace) -> ContextManager[Any]:
    """Within the block, numba's compilations are announced (:mod:`geoplan._progress`)."""
    from geoplan._progress import compile_notice

    return compile_notice(quiet=bool(getattr(args, "quiet", False)))


def _did_you_mean(word: str, choices: Sequence[str]) -> str:
    import difflib

    close = difflib.get_close_matches(word, list(choices), n=1)
    return f"; did you mean '{close[0]}'?" if close else ""


def _settings_line(settings: dict[str, Any]) -> str:
    opts = ", ".join(f"{k}={v}" for k, v in settings.get("options", {}).items())
    return cast(str, settings["name"]) + (f" ({opts})" if opts else "")


def _explain(diag: dict[str, Any]) -> str:
    """The root children of a decision: visits, mean reward, UCB."""
    lines = [f"  {'action':<18} {'visits':>7} {'mean reward':>12} {'UCB':>10}   ({diag['iterations']} iterations)"]
    for r in diag["root"]:
        lines.append(f"  {r['action']:<18} {r['visits']:>7d} {r['mean']:>12.6f} {r['ucb']:>10.6f}")
    return "\n".join(lines)


def planner_help() -> str:
    """The help of ``--planner``: the planners' names, read from the metadata (nothing imported)."""
    from geoplan.planners.options import planner_names

    return f"planner: {', '.join(planner_names())} (default greedy)"
