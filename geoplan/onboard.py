"""The on-board loop, one step at a time: ``init``, then ``plan`` and ``observe`` in turn.

These functions run the same code as the simulator (:mod:`geoplan.simulate`) with the state
kept in a file between the steps, so a rover (or a test) driving them step by step gets the
same decisions and the same log as ``geoplan simulate`` with the same seed.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from knowledge.inference import new_belief

from .mission import Mission
from .planners import MissionState, PlannerError, make_planner, planner_finished
from .rover import Action, Pose, action_mask, apply_motion
from .sensors import Observation, RoverMap, assimilate
from .simulate import log_entry, mission_rngs
from .state import RoverState, StateError, fingerprint, load_state, save_state

__all__ = ["init_state", "plan_step", "observe_step", "find_action"]


def init_state(mission: Mission, path: str | Path, seed: int = 0, budget: float | None = None) -> RoverState:
    """Create the state file of a new mission (the planner's randomness from ``seed``, as in simulate)."""
    belief = new_belief(mission.model, mission.rows, mission.cols, capacity=1024)
    rmap = RoverMap(mission.rows, mission.cols, mission.subgrid)
    rng = mission_rngs(seed)["planner"]
    state = RoverState(belief, rmap, float(mission.budget if budget is None else budget), dict(rng.bit_generator.state),
                       {}, [], belief.entropy(), mission.name, fingerprint(mission))
    save_state(state, path)
    return state


def _planner(mission: Mission, state: RoverState, name: str, options: dict[str, Any]):
    rng = np.random.default_rng()
    rng.bit_generator.state = state.planner_rng
    planner = make_planner(name, mission, rng, **options)
    if state.planner_state and hasattr(planner, "set_state"):
        planner.set_state(state.planner_state)
    return planner, rng


def plan_step(mission: Mission, path: str | Path, pose: Pose, planner_name: str, budget: float | None = None,
              options: dict[str, Any] | None = None, diagnostics: list | None = None) -> Action:
    """The next action from the saved state; the planner's state is saved back."""
    state = load_state(path, mission)
    if budget is not None:
        state.budget = float(budget)
    planner, rng = _planner(mission, state, planner_name, options or {})
    ms = MissionState(mission, pose, state.budget, state.belief, state.rmap, len(state.log))
    if not ms.mask().any():
        raise PlannerError(f"no affordable action remains with budget {state.budget:g}: the mission is over")
    if planner_finished(planner, ms):
        raise PlannerError(f"planner '{planner_name}' has no step left that the budget {state.budget:g} affords: "
                           "the mission is over")
    action = planner.plan(ms)
    if diagnostics is not None and hasattr(planner, "diagnostics"):
        diagnostics.append(planner.diagnostics())
    state.planner_rng = dict(rng.bit_generator.state)
    if hasattr(planner, "get_state"):
        state.planner_state = planner.get_state()
    save_state(state, path)
    return action


def find_action(mission: Mission, name: str) -> Action:
    """The action called ``name`` (``motion+sensor``), from the action set or the fixed pattern."""
    for a in [*mission.actions, *mission.fixed_pattern]:
        if a.name == name:
            return a
    if "+" in name:
        mname, sname = name.split("+", 1)
        motions = {a.motion.name: a.motion for a in [*mission.actions, *mission.fixed_pattern]}
        base = mname.split("(")[0]
        if base in motions and (sname == "none" or sname in mission.sensors):
            m = motions[base]
            extra = 0
            if "(left" in mname:
                try:
                    extra = int(mname.split("(left")[1].rstrip(")")) // 45
                except ValueError:
                    raise StateError(f"unknown action '{name}'") from None
            from .rover import Motion

            return Action(Motion(mname, m.turn + extra, m.advance, m.cost), None if sname == "none" else sname)
    raise StateError(f"unknown action '{name}' (actions: {', '.join(a.name for a in mission.actions)})")


def observe_step(mission: Mission, path: str | Path, pose_before: Pose, action: Action,
                 obs: Observation | None, truth: np.ndarray | dict[str, np.ndarray] | None = None) -> dict[str, Any]:
    """Fold the reading that ``action`` produced into the saved state; append and return its log entry."""
    state = load_state(path, mission)
    if not action_mask(pose_before, [action], mission.rows, mission.cols, state.budget, mission.costs,
                       mission.obstacles)[0]:
        raise StateError(f"the action {action.name} is not possible from {pose_before} with budget "
                         f"{state.budget:g} (it leaves the grid, meets an obstacle or costs too much)")
    if action.sensor is not None and obs is None:
        raise StateError(f"the action {action.name} reads {action.sensor}: give its reading with --reading")
    pose = apply_motion(pose_before, action.motion)
    if obs is not None:
        if action.sensor is None or obs.sensor != action.sensor:
            raise StateError(f"the reading comes from sensor '{obs.sensor}' but the action '{action.name}' "
                             f"reads {action.sensor or 'nothing'}")
        assimilate(state.belief, state.rmap, obs)
        state.belief.converge()  # the converged belief, as in simulate (docs/model.md section 3)
    cost = mission.cost(action)
    state.budget -= cost
    truths = None if truth is None else (truth if isinstance(truth, dict) else {state.belief.target: truth})
    entry = log_entry(len(state.log) + 1, pose, action.name, cost, state.budget, obs, state.belief,
                      state.initial_entropy, truths)
    state.log.append(entry)
    save_state(state, path)
    return entry
