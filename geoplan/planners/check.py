"""``check_planner``: the conformance suite every planner passes (built-in or plug-in).

It plays short seeded missions and checks that the planner only chooses available actions
(on the grid, out of obstacles, affordable), that the budget is never overspent, and that
the same seed gives the same decisions.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from ..mission import Mission
from ..rover import action_mask
from ..errors import PlannerError
from .base import MissionState, planner_finished
from .registry import make_planner

__all__ = ["check_planner"]


def check_planner(name: str, mission: Mission, budget: float = 12.0, seeds: tuple[int, ...] = (0, 1),
                  options: dict[str, Any] | None = None) -> None:
    """Raise :class:`PlannerError` (saying what went wrong) unless planner ``name`` conforms."""
    from ..simulate import run_mission

    small = mission.with_budget(budget)
    for seed in seeds:
        first = run_mission(small, name, seed, options)
        again = run_mission(small, name, seed, options)
        if first.log != again.log:
            raise PlannerError(f"planner '{name}' is not deterministic: seed {seed} gave two different missions")
        spent = 0.0
        for step, pose_before in zip(first.log["steps"], first.path[:-1]):
            action = next((a for a in [*small.actions, *small.fixed_pattern] if a.name == step["action"]), None)
            if action is None:  # a pattern step turned at a border: check the pose it reached instead
                x, y, _ = step["pose"]
                if not (0 <= x < small.cols and 0 <= y < small.rows):
                    raise PlannerError(f"planner '{name}' left the grid at step {step['step']}")
            elif not action_mask(pose_before, [action], small.rows, small.cols, small.budget - spent + 1e-9,
                                 small.costs, small.obstacles)[0]:
                raise PlannerError(f"planner '{name}' chose the unavailable action {action.name} at step "
                                   f"{step['step']} from {pose_before}")
            spent += step["cost"]
            if spent > small.budget + 1e-9:
                raise PlannerError(f"planner '{name}' overspent the budget ({spent:g} > {small.budget:g})")
        if not first.log["steps"]:
            raise PlannerError(f"planner '{name}' took no step with budget {budget:g}")
        final = MissionState(small, first.path[-1], small.budget - spent, first.belief, first.rmap)
        if final.mask().any() and not planner_finished(make_planner(name, small, np.random.default_rng(0),
                                                                    **(options or {})), final):
            raise PlannerError(f"the mission with planner '{name}' stopped while an action was still affordable")
