"""MCTS planner: UCB arithmetic, expansion, budget, best child, determinism, and a tiny world
where the optimal two-step plan is known and greedy is wrong."""

from __future__ import annotations

import math
import multiprocessing
from pathlib import Path

import numpy as np
import pytest

from geoplan.mission import load_mission
from geoplan.planners import MissionState, make_planner
from geoplan.planners.mcts import MCTSPlanner, Node, rollout_reward, ucb
from geoplan.sensors import RoverMap
from geoplan.rover import Pose, apply_motion
from knowledge.inference import Belief

TRAP_KNOWLEDGE = """
geoplan: 1
domain: {name: trap, version: "1"}
plates:
  rock: {inside: cell, density: {probability: 1.0}}
variables:
  L: {role: target, states: [a, b, c], prior: [0.3333333333333333, 0.3333333333333333, 0.3333333333333334]}
  R:
    plate: rock
    states: [a, b, c]
    parents: [L]
    cpt: [[0.9, 0.05, 0.05], [0.05, 0.9, 0.05], [0.05, 0.05, 0.9]]
sensors:
  camera:
    readings:
      Z: {measures: R, cpt: [[0.9, 0.05, 0.05], [0.05, 0.9, 0.05], [0.05, 0.05, 0.9]]}
  uv:
    readings:
      U: {measures: L, cpt: [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]]}
"""

TRAP_MISSION = """
geoplan-mission: 1
name: trap
knowledge: knowledge.yaml
grid: {rows: 1, cols: 2, subgrid: 1}
rover:
  start: {x: 0, y: 0, heading: 0}
  motions:
    forward: {turn: 0, advance: 1}
    stay: {turn: 0}
sensors:
  camera: {reads: camera, kind: footprint, cost: 1, footprint: {along: 1, across: 1, offset: 0.5}}
  uv: {reads: uv, kind: local, cost: 3}
budget: 3
"""


@pytest.fixture(scope="module")
def trap(tmp_path_factory: pytest.TempPathFactory):
    d: Path = tmp_path_factory.mktemp("trap")
    (d / "knowledge.yaml").write_text(TRAP_KNOWLEDGE)
    (d / "mission.yaml").write_text(TRAP_MISSION)
    return load_mission(d)


def _trap_state(mission) -> MissionState:
    belief = Belief(mission.model, 1, 2)
    belief.update("U", (0, 0), "a")  # the rover's own cell is known already
    return MissionState(mission, Pose(0, 0, 0), mission.budget, belief, RoverMap(1, 2, 1))


def test_ucb_arithmetic() -> None:
    assert ucb(0.5, 0, 10, 0.1) == math.inf
    assert ucb(0.5, 4, 16, 0.1) == pytest.approx(0.5 + 0.1 * math.sqrt(2 * math.log(16) / 4))
    assert ucb(0.2, 1, 1, 1.0) == pytest.approx(0.2)  # ln 1 = 0


def test_the_trap_fools_greedy(trap) -> None:
    """Greedy takes the camera (more bits per cost now) and can then no longer afford the UV."""
    state = _trap_state(trap)
    greedy = make_planner("greedy", trap, np.random.default_rng(0), samples=200)
    assert greedy.plan(state).name == "stay+camera"


def test_mcts_finds_the_optimal_plan_greedy_misses(trap) -> None:
    state = _trap_state(trap)
    # forward+uv reads the unknown cell perfectly: log2(3) bits, all of it
    h_now = state.belief.entropy()
    reward, steps = rollout_reward(state, [trap.actions.index(next(a for a in trap.actions
                                                                    if a.name == "forward+uv"))],
                                   np.random.default_rng(0))
    assert steps == 1 and reward == pytest.approx(math.log2(3) / h_now)
    planner = MCTSPlanner(trap, np.random.default_rng(1), iterations=400)
    assert planner.plan(state).name == "forward+uv"
    # the belief and map are untouched by planning
    assert state.belief.entropy() == pytest.approx(h_now, abs=0)
    assert not state.rmap.searched.any()


def test_expansion_tries_every_root_child_once_before_going_deeper(trap) -> None:
    state = _trap_state(trap)
    n_root = int(state.mask().sum())
    planner = MCTSPlanner(trap, np.random.default_rng(2), iterations=n_root)
    planner.plan(state)
    report = planner.diagnostics()["root"]
    assert len(report) == n_root and all(r["visits"] == 1 for r in report)


def test_best_child_is_the_highest_mean(trap) -> None:
    state = _trap_state(trap)
    planner = MCTSPlanner(trap, np.random.default_rng(3), iterations=60)
    action = planner.plan(state)
    report = planner.diagnostics()["root"]
    best = max(report, key=lambda r: r["mean"])
    assert action.name == best["action"]
    assert sum(r["visits"] for r in report) == 60


def test_seeded_determinism(trap) -> None:
    a = MCTSPlanner(trap, np.random.default_rng(7), iterations=50)
    b = MCTSPlanner(trap, np.random.default_rng(7), iterations=50)
    assert a.plan(_trap_state(trap)).name == b.plan(_trap_state(trap)).name
    assert a.diagnostics() == b.diagnostics()


def test_node_mean() -> None:
    n = Node(Pose(0, 0, 0), 5.0)
    assert n.mean == 0.0
    n.visits, n.total = 4, 2.0
    assert n.mean == 0.5


def test_bad_options(trap) -> None:
    from geoplan.planners import PlannerError

    with pytest.raises(PlannerError, match="iteration"):
        MCTSPlanner(trap, np.random.default_rng(0), iterations=0)
    with pytest.raises(PlannerError, match="rollout"):
        MCTSPlanner(trap, np.random.default_rng(0), rollout="clever")


def test_compiled_rollout_agrees_with_the_python_rollout_and_undoes_everything() -> None:
    """Same semantics (docs/model.md section 12), different random streams: the mean gains agree."""
    from geoplan.planners import _rollout
    from geoplan.simulate import mission_rngs, start_pose

    m = load_mission(Path(__file__).resolve().parent.parent / "domains" / "mars").with_budget(12)
    rngs = mission_rngs(0)
    pose = start_pose(m, rngs["start"])
    belief = Belief(m.model, m.rows, m.cols, capacity=256)
    rmap = RoverMap(m.rows, m.cols, m.subgrid)
    state = MissionState(m, pose, m.budget, belief, rmap)
    arr = _rollout.prepare(m, belief, rmap, spare=4000)
    before = (belief.marg.copy(), belief.ev.copy(), belief.n_copies, rmap.searched.sum())
    rng = np.random.default_rng(5)
    compiled = [
        _rollout.rollout(np.zeros(0, dtype=np.int64), pose.x, pose.y, pose.heading, m.budget, rng, belief._S(),
                         belief.plan.arrays, belief._W, belief.n_copies, rmap.searched, arr.geometry, arr.actions,
                         arr.sensors, arr.density, arr.inst, arr.n_inst, arr.cell_unit, arr.scratch)[0]
        for _ in range(300)]
    assert np.array_equal(belief.marg, before[0]) and np.array_equal(belief.ev, before[1])
    assert belief.n_copies == before[2] and rmap.searched.sum() == before[3]
    h = belief.entropy()
    python = [rollout_reward(state, [], rng)[0] * h for _ in range(150)]
    se = math.sqrt(np.var(compiled) / len(compiled) + np.var(python) / len(python))
    assert abs(np.mean(compiled) - np.mean(python)) < 4 * se
    assert np.mean(compiled) > 0


def test_compiled_and_python_mcts_agree_on_the_trap(trap) -> None:
    state = _trap_state(trap)
    assert MCTSPlanner(trap, np.random.default_rng(1), iterations=400, compiled=False).plan(state).name == \
        MCTSPlanner(trap, np.random.default_rng(1), iterations=400).plan(state).name == "forward+uv"


def test_root_parallel_search_finds_the_trap_plan_and_is_deterministic(trap) -> None:
    state = _trap_state(trap)
    before = set(multiprocessing.active_children())
    with MCTSPlanner(trap, np.random.default_rng(4), iterations=400, workers=2) as a, \
            MCTSPlanner(trap, np.random.default_rng(4), iterations=400, workers=2) as b:
        assert a.plan(state).name == "forward+uv"
        assert b.plan(state).name == "forward+uv"
        assert a.diagnostics() == b.diagnostics()
        assert a.diagnostics()["iterations"] == 400
        pool = set(multiprocessing.active_children()) - before
        assert pool  # the root-parallel search runs in processes of its own
    # leaving the block closed both planners: their processes are gone
    assert not pool & set(multiprocessing.active_children())


def test_tree_reuse_keeps_the_subtree_of_the_action_played(trap) -> None:
    state = _trap_state(trap)
    planner = MCTSPlanner(trap, np.random.default_rng(6), iterations=200, reuse_tree=True)
    action = planner.plan(state)
    kept = planner.root
    assert kept is not None and kept.visits > 0
    assert kept.pose == apply_motion(state.pose, action.motion)
    assert kept.budget == state.budget - trap.cost(action)
