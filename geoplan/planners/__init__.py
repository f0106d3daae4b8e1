"""Planners: the interface, the registry and the built-in planners."""

from .base import (ENTRY_POINT_GROUP, MissionState, Planner, PlannerError, available_planners, make_planner,
                   planner_finished, register_planner)
from .builtin import FixedPlanner, GreedyPlanner, RandomPlanner, expected_gain
from .check import check_planner

__all__ = [
    # interface and registry
    "Planner", "MissionState", "PlannerError", "available_planners", "make_planner", "register_planner",
    "ENTRY_POINT_GROUP", "check_planner", "planner_finished",
    # built-in planners
    "RandomPlanner", "FixedPlanner", "GreedyPlanner", "expected_gain",
]
