"""Planners: the interface, the registry and the built-in planners.

Nothing heavy at import: the registry and the planners (which use numba) load on first use,
so that the command line can list the planners and their options
(:mod:`geoplan.planners.options`) without compiling anything.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

from ..errors import OptionError, PlannerError
from .options import ENTRY_POINT_GROUP, Option, planner_names

_LAZY = {
    "MissionState": "base", "Planner": "base", "planner_finished": "base", "close_planner": "base",
    "closing_planner": "base",
    "available_planners": "registry", "make_planner": "registry", "register_planner": "registry",
    "planner_options": "registry",
    "FixedPlanner": "builtin", "GreedyPlanner": "builtin", "RandomPlanner": "builtin", "expected_gain": "builtin",
    "check_planner": "check",
}

if TYPE_CHECKING:  # pragma: no cover
    from .base import MissionState, Planner, close_planner, closing_planner, planner_finished
    from .registry import available_planners, make_planner, planner_options, register_planner
    from .builtin import FixedPlanner, GreedyPlanner, RandomPlanner, expected_gain
    from .check import check_planner

__all__ = [
    # interface and registry
    "Planner", "MissionState", "PlannerError", "available_planners", "make_planner", "register_planner",
    "ENTRY_POINT_GROUP", "check_planner", "planner_finished", "planner_options", "planner_names", "Option",
    "OptionError", "close_planner", "closing_planner",
    # built-in planners
    "RandomPlanner", "FixedPlanner", "GreedyPlanner", "expected_gain",
]


def __getattr__(name: str) -> Any:
    if name in _LAZY:
        from importlib import import_module

        value = getattr(import_module(f".{_LAZY[name]}", __name__), name)
        globals()[name] = value
        return value
    raise AttributeError(f"module 'geoplan.planners' has no attribute '{name}'")


def __dir__() -> list[str]:
    return sorted({*globals(), *_LAZY})
