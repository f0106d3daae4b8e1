"""The on-board loop, one step at a time: ``init``, then ``plan`` and ``observe`` in turn.

These functions run the same code as the simulator (:mod:`geoplan.simulate`) with the state
kept in a file between the steps, so a rover (or a test) driving them step by step gets the
same decisions and the same log as ``geoplan simulate`` with the same seed.

The loop's rule (docs/model.md section 14): ``plan`` reads the state and never writes it, so
asking again gives the same answer; only ``observe`` advances the state (belief, map, budget,
log and what the planner carries between steps).  Decision k (k = the number of steps logged)
draws its randomness from ``decision_rng(seed, k)``, a generator derived from the seed and the
step alone, as :func:`geoplan.simulate.run_mission` does.  What a planner keeps only in memory
(MCTS ``reuse_tree``: the subtree of the action played) does not survive between on-board
steps: each ``plan`` searches a new tree, so on board ``reuse_tree=true`` plays as
``reuse_tree=false``.
"""

from __future__ import annotations

import logging
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from knowledge.inference import new_belief
from knowledge.language import CELL

from .footprint import footprint_subcells
from .mission import Mission
from .planners import (MissionState, Planner, PlannerError, close_planner, closing_planner, make_planner,
                       planner_finished)
from .rover import Action, Pose, action_mask, apply_motion
from .sensors import Observation, RoverMap, assimilate, mission_engine
from .simulate import decision_rng, log_entry, reseed_for_decision
from .state import (RoverState, StateError, check_planner, fingerprint, load_state, planner_settings,
                    save_state)

if TYPE_CHECKING:  # pragma: no cover
    from .simulate import MissionResult

__all__ = ["init_state", "plan_step", "observe_step", "find_action", "check_reading", "MEMORY_ONLY_OPTIONS"]

log = logging.getLogger(__name__)

#: planner options whose effect lives only in the memory of one process (``simulate``); on
#: board each ``plan`` builds the planner anew, so they have no effect there
MEMORY_ONLY_OPTIONS: dict[str, tuple[str, str]] = {
    "mcts": ("reuse_tree", "the reused tree lives only in memory: on board each plan searches a new tree "
                           "(the loop plays as reuse_tree=false)"),
}


def init_state(mission: Mission, path: str | Path, seed: int = 0, budget: float | None = None,
               planner: str = "greedy", options: dict[str, Any] | None = None) -> RoverState:
    """Create the state file of a new mission for ``planner`` with ``options``; each decision's
    randomness comes from (``seed``, step), as in simulate."""
    if isinstance(seed, bool) or not isinstance(seed, (int, np.integer)) or seed < 0:
        raise StateError(f"a seed is a whole number >= 0, not {seed!r}")
    settings = planner_settings(planner, options)
    close_planner(make_planner(planner, mission, decision_rng(int(seed), 0), **settings["options"]))  # refuse a bad one now
    belief = new_belief(mission.model, mission.rows, mission.cols, engine=mission_engine(mission.model, mission.sensors),
                        capacity=1024)
    rmap = RoverMap(mission.rows, mission.cols, mission.subgrid)
    state = RoverState(belief, rmap, float(mission.budget if budget is None else budget), int(seed), settings,
                       {}, [], belief.entropy(), mission.name, fingerprint(mission, settings))
    save_state(state, path)
    return state


def _planner(mission: Mission, state: RoverState) -> Planner:
    """The state's planner as it stands before decision ``len(state.log)``: built from the saved
    settings, given what it carried (``set_state``), its generator set for this decision."""
    step = len(state.log)
    rng = decision_rng(state.seed, step)
    planner = make_planner(state.planner["name"], mission, rng, **state.planner.get("options", {}))
    if state.planner_state and hasattr(planner, "set_state"):
        planner.set_state(state.planner_state)
    reseed_for_decision(rng, state.seed, step)
    return planner


def _check_settings(state: RoverState, path: str | Path, planner_name: str | None,
                    options: dict[str, Any] | None) -> None:
    if planner_name is None and not options:
        return  # the state's own planner
    check_planner(state, planner_settings(planner_name or state.planner["name"], options), path)


def plan_step(mission: Mission, path: str | Path, pose: Pose, planner_name: str | None = None,
              budget: float | None = None, options: dict[str, Any] | None = None,
              diagnostics: list[dict[str, Any]] | None = None) -> Action:
    """The next action from the saved state.  The state file is only read: the same state gives
    the same action (``observe_step`` advances the state).

    ``planner_name`` and ``options`` default to the state's; given, they must be the settings the
    state was made with (else :class:`StateError` says how they differ).  ``budget`` overrides
    the saved budget for this decision only.
    """
    state = load_state(path, mission)
    _check_settings(state, path, planner_name, options)
    name = state.planner["name"]
    memory_only = MEMORY_ONLY_OPTIONS.get(name)
    if memory_only and state.planner.get("options", {}).get(memory_only[0]):
        log.warning("%s=true: %s", memory_only[0], memory_only[1])
    if budget is not None:
        state.budget = float(budget)
    with closing_planner(_planner(mission, state)) as planner:
        ms = MissionState(mission, pose, state.budget, state.belief, state.rmap, len(state.log))
        if not ms.mask().any():
            raise PlannerError(f"no affordable action remains with budget {state.budget:g}: the mission is over")
        if planner_finished(planner, ms):
            raise PlannerError(f"planner '{name}' has no step left that the budget {state.budget:g} affords: "
                               "the mission is over")
        action = planner.plan(ms)
        if diagnostics is not None and hasattr(planner, "diagnostics"):
            diagnostics.append(planner.diagnostics())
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


def _bad(msg: str) -> StateError:
    return StateError(f"the reading does not fit the footprint or the map: {msg}; the state is unchanged")


def check_reading(mission: Mission, rmap: RoverMap, pose: Pose, obs: Observation) -> None:
    """Refuse a reading that cannot come from sensor ``obs.sensor`` at ``pose`` (the pose after
    the action's motion) given the map ``rmap``: sub-cells outside the footprint, counts of new
    sub-cells other than those its covered sub-cells not searched before hold, instances outside
    what it covers or of unknown plates, variables or states, cell readings outside it."""
    model = mission.model
    spec = mission.sensors.get(obs.sensor)
    if spec is None:
        raise _bad(f"unknown sensor '{obs.sensor}' (sensors: {', '.join(mission.sensors)})")
    if tuple(obs.cell) != pose.cell:
        raise _bad(f"it is taken in cell (row, col) {tuple(obs.cell)} but the rover is in {pose.cell} after the action")
    readings = model.sensors[spec.reads].readings
    cell_reads = [r for r in readings if model.variables[r].plate == CELL]

    def check_value(var: str, value: int, allowed: list[str], what: str) -> None:
        if var not in allowed:
            raise _bad(f"{what} reads '{var}', which sensor '{spec.name}' does not read"
                       + (f" (it reads {', '.join(allowed)})" if allowed else " (it reads no such variable)"))
        card = model.variables[var].card
        if not 0 <= int(value) < card:
            raise _bad(f"{what}: state {value} of '{var}' does not exist (states 0..{card - 1}: "
                       f"{', '.join(model.variables[var].states)})")

    covered = np.zeros((0, 2), dtype=np.int64) if obs.covered is None else np.asarray(obs.covered, dtype=np.int64)
    if spec.kind == "local":
        if obs.searched or len(covered) or obs.instances or obs.cell_readings:
            raise _bad(f"sensor '{spec.name}' is local (it reads the rover's cell): the reading lists sub-cells, "
                       "instances or other cells")
        for var, value in obs.cell_values.items():
            check_value(var, value, cell_reads, "the reading")
        return
    if obs.cell_values:
        raise _bad(f"sensor '{spec.name}' has a footprint: its cell readings go in 'cell_readings', not "
                   "'cell_values'")
    assert spec.footprint is not None
    sub_rows, sub_cols = mission.rows * mission.subgrid, mission.cols * mission.subgrid
    view = {(int(x), int(y)) for x, y in footprint_subcells(pose, spec.footprint, mission.subgrid, mission.rows,
                                                            mission.cols)}
    listed = {(int(x), int(y)) for x, y in covered}
    outside = sorted(listed - view)
    if outside:
        raise _bad(f"{len(outside)} covered sub-cell(s) (sx, sy) lie outside the footprint from "
                   f"({pose.x}, {pose.y}, heading {pose.heading}), e.g. {outside[0]}")
    fresh: dict[tuple[int, int], int] = {}
    for x, y in listed:
        if not rmap.searched[y, x]:
            c = (y // mission.subgrid, x // mission.subgrid)
            fresh[c] = fresh.get(c, 0) + 1
    for c in sorted(set(obs.searched) | set(fresh)):
        claimed, found = obs.searched.get(c, 0), fresh.get(c, 0)
        if not (0 <= c[0] < mission.rows and 0 <= c[1] < mission.cols):
            raise _bad(f"it counts new sub-cells in cell (row, col) {c}, outside the {mission.rows}x{mission.cols} grid")
        if claimed != found:
            raise _bad(f"it counts {claimed} new sub-cell(s) in cell (row, col) {c}, but its covered sub-cells "
                       f"hold {found} of that cell not searched before")
    seen: set[tuple[str, int, int]] = set()
    for inst in obs.instances:
        plate = model.plates.get(inst.plate)
        if plate is None or not plate.is_instance:
            plates = [p for p, pl in model.plates.items() if pl.is_instance]
            raise _bad(f"an instance of plate '{inst.plate}', which the knowledge does not declare (instance "
                       f"plates: {', '.join(plates) or 'none'})")
        x, y = inst.pos
        if not (0 <= x < sub_cols and 0 <= y < sub_rows):
            raise _bad(f"an instance at sub-cell (sx, sy) {inst.pos}, outside the grid")
        if (x, y) not in listed:
            raise _bad(f"an instance at sub-cell (sx, sy) {inst.pos}, which is not among the covered sub-cells")
        if tuple(inst.cell) != (y // mission.subgrid, x // mission.subgrid):
            raise _bad(f"an instance at sub-cell (sx, sy) {inst.pos} is said to be in cell (row, col) "
                       f"{tuple(inst.cell)}; that sub-cell is in {(y // mission.subgrid, x // mission.subgrid)}")
        key = (inst.plate, x, y)
        if key in seen:
            raise _bad(f"two instances of '{inst.plate}' at sub-cell (sx, sy) {inst.pos}")
        seen.add(key)
        if (key not in rmap.known and rmap.searched[y, x] and spec.detection >= 1.0
                and spec.false_detection <= 0.0):
            raise _bad(f"a new '{inst.plate}' at sub-cell (sx, sy) {inst.pos}, which was searched before and held "
                       f"none (sensor '{spec.name}' detects every instance and makes no false detection)")
        plate_reads = [r for r in readings if model.variables[r].plate == inst.plate]
        for var, value in inst.values.items():
            check_value(var, value, plate_reads, f"the instance at sub-cell (sx, sy) {inst.pos}")
    touched = {(y // mission.subgrid, x // mission.subgrid) for x, y in view}
    for cell, var, value in obs.cell_readings:
        if tuple(cell) not in touched:
            raise _bad(f"a reading of '{var}' in cell (row, col) {tuple(cell)}, which the footprint does not touch")
        check_value(var, value, cell_reads, f"the reading of cell (row, col) {tuple(cell)}")


def observe_step(mission: Mission, path: str | Path, pose_before: Pose, action: Action,
                 obs: Observation | None, truth: np.ndarray | dict[str, np.ndarray] | None = None) -> dict[str, Any]:
    """Fold the reading that ``action`` produced into the saved state; append and return its log entry.

    The reading is checked against the footprint and the map first (:func:`check_reading`);
    a refused reading leaves the state file as it was.
    """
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
        check_reading(mission, state.rmap, pose, obs)
    planner = _planner(mission, state)  # what it carries moves on with the step, as in simulate
    if obs is not None:
        assimilate(state.belief, state.rmap, obs, mission.sensors.get(obs.sensor))
        state.belief.converge()  # the converged belief, as in simulate (docs/model.md section 8.2)
    planner.update(action, obs if obs is not None else Observation("none", pose.cell))
    if hasattr(planner, "get_state"):
        state.planner_state = planner.get_state()
    close_planner(planner)
    cost = mission.cost(action)
    state.budget -= cost
    if state.start is None:
        state.start = [pose_before.x, pose_before.y, pose_before.heading]
    truths = None if truth is None else (truth if isinstance(truth, dict) else {state.belief.target: truth})
    entry = log_entry(len(state.log) + 1, pose, action.name, cost, state.budget, obs, state.belief,
                      state.initial_entropy, truths)
    state.log.append(entry)
    save_state(state, path)
    return entry


def state_result(mission: Mission, state: RoverState, pose: Pose | None = None) -> "MissionResult":
    """A :class:`~geoplan.simulate.MissionResult` view of a saved state, for the simulator's
    figures: the belief, the map, the path (from the logged poses; ``pose``, the rover's pose,
    is the whole path of a state with no step yet) and each step's sensor and local readings
    (from the log).  On board the truth is unknown: the accuracy is NaN and the world's target
    maps are constant (no true borders are drawn)."""
    from .simulate import MissionResult
    from .world import World

    belief = state.belief
    nan = float("nan")
    path = []
    if state.start is not None:
        path = [Pose(*state.start)] + [Pose(*e["pose"]) for e in state.log]
    elif pose is not None:
        path = [pose]
    else:
        raise StateError("the state has no step yet, so it holds no pose of the rover: give the pose with "
                         "--pose X,Y,HEADING to draw it")
    observations: list[Observation | None] = []
    for e in state.log:
        o = e.get("observation", {})
        sensor = o.get("sensor")
        cell = (int(e["pose"][1]), int(e["pose"][0]))
        observations.append(None if sensor is None else
                            Observation(sensor, cell, cell_values={k: int(v) for k, v in o.get("readings", {}).items()}))
    cells = {t: np.zeros((mission.rows, mission.cols), dtype=np.int64) for t in belief.targets}
    world = World(mission.model, mission.rows, mission.cols, mission.subgrid, cells)
    h = belief.entropy()
    target = belief.targets[0] if len(belief.targets) == 1 else list(belief.targets)
    log = {"mission": state.mission, "planner": state.planner["name"], "options": state.planner.get("options", {}),
           "seed": state.seed, "budget": nan, "grid": [mission.rows, mission.cols], "target": target,
           "start": state.start, "initial_entropy": state.initial_entropy, "steps": state.log,
           "final": {"steps": len(state.log), "budget_spent": nan, "information_gain": state.initial_entropy - h,
                     "accuracy": nan,
                     "uniform_accuracy": sum(mission.rows * mission.cols / mission.model.variables[t].card
                                             for t in belief.targets), "instances_seen": len(state.rmap.known)}}
    return MissionResult(log, {}, world, belief, state.rmap, path, observations, [belief.marginals_flat()])
