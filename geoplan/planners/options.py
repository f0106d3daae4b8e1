"""The options each planner takes, declared as data, and the one place they are checked.

A planner's options are a tuple of :class:`Option` (name, type, default, range, help).  The
built-in planners' tables are here (so that ``geoplan --help`` lists them without importing
numba); a plug-in declares its own as an ``OPTIONS`` attribute of its factory.  A planner
without a declaration gets its options unchecked.

This module imports only the standard library.

>>> check_options("greedy", GREEDY, {"samples": 5})
{'samples': 5}
>>> check_options("greedy", GREEDY, {"samplez": 5})
Traceback (most recent call last):
...
geoplan.errors.OptionError: planner 'greedy' does not take the option 'samplez'; did you mean 'samples'? (options of greedy: samples)
"""

from __future__ import annotations

import difflib
import math
from dataclasses import dataclass
from importlib.metadata import entry_points
from typing import Any

from ..errors import OptionError

#: the entry-point group of planner plug-ins
ENTRY_POINT_GROUP = "geoplan.planners"

__all__ = ["ENTRY_POINT_GROUP", "Option", "OptionError", "check_options", "BUILTIN_OPTIONS", "BUILTIN_PLANNERS", "planner_names",
           "describe", "GREEDY", "MCTS", "GREEDY_PLUS", "LOOKAHEAD"]


@dataclass(frozen=True)
class Option:
    """One option of a planner."""

    name: str
    #: ``int``, ``float``, ``bool`` or ``str``
    type: type
    default: Any
    help: str
    #: the smallest and largest value allowed (numbers), None for no bound
    low: float | None = None
    high: float | None = None
    #: the values allowed (text)
    choices: tuple[str, ...] | None = None
    #: whether ``None`` (JSON ``null``) is allowed
    nullable: bool = False

    def kind(self) -> str:
        """The option's type and range in words: 'integer >= 1', 'random or informed'."""
        if self.choices:
            return " or ".join(self.choices)
        word = {int: "integer", float: "number", bool: "true or false", str: "text"}[self.type]
        if self.low is not None and self.high is not None:
            word += f" in {self.low:g}..{self.high:g}"
        elif self.low is not None:
            word += f" >= {self.low:g}"
        elif self.high is not None:
            word += f" <= {self.high:g}"
        return word + (" or null" if self.nullable else "")

    def check(self, planner: str, value: Any) -> Any:
        """``value`` converted to the option's type; :class:`OptionError` if it does not fit."""
        given = value

        def bad(why: str) -> OptionError:
            return OptionError(f"option {self.name}={given!r} of planner '{planner}' {why}; expected "
                               f"{self.kind()} (default {self.default!r})")

        if value is None:
            if self.nullable:
                return None
            raise bad("is null")
        if self.type is bool:
            if not isinstance(value, bool):
                raise bad("is not true or false")
            return value
        if self.type is str:
            if not isinstance(value, str):
                raise bad("is not text")
            if self.choices and value not in self.choices:
                close = difflib.get_close_matches(value, self.choices, n=1)
                raise bad("is not one of the choices" + (f" (did you mean '{close[0]}'?)" if close else ""))
            return value
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise bad("is not a number")
        if self.type is int:
            if isinstance(value, float) and not value.is_integer():
                raise bad("is not a whole number")
            value = int(value)
        else:
            value = float(value)
            if not math.isfinite(value):
                raise bad("is not finite")
        if (self.low is not None and value < self.low) or (self.high is not None and value > self.high):
            raise bad("is out of range")
        return value


GREEDY = (
    Option("samples", int, 20, "sampled readings per action to estimate its information gain", low=1),
)
MCTS = (
    Option("iterations", int, 100, "tree iterations per decision", low=1),
    Option("time_limit", float, None, "seconds per decision (instead of a number of iterations)", low=0,
           nullable=True),
    Option("cp", float, 0.1, "UCB exploration constant", low=0),
    Option("rollout", str, "random", "rollout policy", choices=("random", "informed")),
    Option("temperature", float, 0.1, "softmax temperature of the informed rollout", low=0),
    Option("reuse_tree", bool, False, "keep the chosen subtree for the next decision (simulate only)"),
    Option("workers", int, 1, "processes running iterations in parallel", low=1),
    Option("horizon", int, None, "most actions looked ahead (null: until the budget is spent)", low=1,
           nullable=True),
    Option("compiled", bool, True, "run the random rollout compiled (numba)"),
)
GREEDY_PLUS = (
    Option("samples", int, 32, "compiled samples per distinct footprint view (local sensors: exact)", low=1),
    Option("exact", bool, True, "exact expected gain of local sensors by enumerating their outcomes"),
    Option("common", bool, True, "sample j of every action from the same seed (common random numbers)"),
    Option("compiled", bool, True, "sample footprint views compiled (numba) where the mission allows"),
)
LOOKAHEAD = GREEDY_PLUS + (
    Option("depth", int, 2, "footprint actions looked ahead after the first (0: greedy_plus)", low=0, high=8),
    Option("discount", float, 1.0, "weight of each further look-ahead step", low=0, high=1),
    Option("prior_rate", float, None, "bits per unit of coverage value when no footprint view is sampled (null: 0)", low=0,
           nullable=True),
)
#: the built-in planners and what they do
BUILTIN_PLANNERS = {
    "random": "a random affordable action",
    "fixed": "the paper's fixed five-stage pattern",
    "greedy": "the highest sampled expected information gain per cost",
    "mcts": "the paper's UCT tree search",
    "greedy_plus": "greedy with exact or common-random-number compiled gains, duplicate views read once",
    "lookahead": "information rate of the best short path: sampled first step, compiled coverage look-ahead",
}
#: the options of the built-in planners
BUILTIN_OPTIONS: dict[str, tuple[Option, ...]] = {"random": (), "fixed": (), "greedy": GREEDY, "mcts": MCTS,
                                                 "greedy_plus": GREEDY_PLUS, "lookahead": LOOKAHEAD}


def planner_names() -> list[str]:
    """The built-in planners and the plug-ins' names (read from the metadata, nothing imported)."""
    names = set(BUILTIN_PLANNERS)
    names.update(ep.name for ep in entry_points(group=ENTRY_POINT_GROUP))
    return sorted(names)


def check_options(planner: str, declared: tuple[Option, ...] | None, options: dict[str, Any]) -> dict[str, Any]:
    """The options converted and checked against ``declared`` (None: unchecked), in one place."""
    if declared is None:
        return dict(options)
    by_name = {o.name: o for o in declared}
    out: dict[str, Any] = {}
    for key, value in options.items():
        if key not in by_name:
            if not by_name:
                raise OptionError(f"planner '{planner}' does not take the option '{key}' (it takes no options)")
            close = difflib.get_close_matches(key, list(by_name), n=1)
            raise OptionError(f"planner '{planner}' does not take the option '{key}'"
                              + (f"; did you mean '{close[0]}'?" if close else "")
                              + f" (options of {planner}: {', '.join(by_name)})")
        out[key] = by_name[key].check(planner, value)
    return out


def describe(name: str, declared: tuple[Option, ...] | None, summary: str = "") -> str:
    """A planner and its options, as ``geoplan planners`` prints them."""
    lines = [f"{name}" + (f": {summary}" if summary else "")]
    if declared is None:
        lines.append("    (its options are not declared)")
    elif not declared:
        lines.append("    no options")
    for o in declared or ():
        lines.append(f"    {o.name:<12} {o.kind():<28} default {o.default!r:<9} {o.help}")
    return "\n".join(lines)
