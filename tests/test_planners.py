"""Planners (geoplan.planners): the registry and its plug-ins, the conformance check, and the
built-in planners' decisions, the greedy one against expected information gains computed
exactly by hand on a tiny domain.
"""

from __future__ import annotations

import logging
import math
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from geoplan.mission import Mission, load_mission
from geoplan.planners import (ENTRY_POINT_GROUP, FixedPlanner, GreedyPlanner, MissionState, PlannerError,
                              RandomPlanner, available_planners, check_planner, expected_gain, make_planner,
                              register_planner)
from geoplan.planners import base
from geoplan.planners import registry as planner_registry
from geoplan.rover import Action, Motion, Pose, action_mask
from geoplan.sensors import Observation, RoverMap
from knowledge.inference import Belief

from missions import small_text

# -- missions --------------------------------------------------------------------------------
def small_mars_text(mars_pack: Path, start: str = "random", budget: float = 12) -> str:
    """The Mars mission scaled down (12 x 12 cells of 10 x 10 sub-cells) to keep tests fast."""
    return small_text(mars_pack, start=start, budget=budget, name="mars-small")


@pytest.fixture(scope="module")
def small(mars_pack: Path, tmp_path_factory: pytest.TempPathFactory) -> Mission:
    path = tmp_path_factory.mktemp("small") / "mission.yaml"
    path.write_text(small_mars_text(mars_pack), encoding="utf-8")
    return load_mission(path)


# The tiny domain of the greedy test: L uniform over {a, b}; B | L read by a noiseless UV
# sensor; rocks with density 0.5 per sub-cell and R | L read by a noiseless camera.  One
# sub-cell per cell, a 1 x 2 grid, no kernels: every expected gain is a short sum.
PRIOR = np.array([0.5, 0.5])
P_B = np.array([[0.9, 0.2], [0.1, 0.8]])   # P(B = lo, hi | L = a, b): [B, L]
P_R = np.array([[0.8, 0.3], [0.2, 0.7]])   # P(R = x, y | L = a, b)
DENSITY = 0.5

TINY_KNOWLEDGE = f"""\
geoplan: 1
domain: {{name: tiny, version: "1"}}
plates:
  rock:
    inside: cell
    density: {{probability: {DENSITY}}}
variables:
  L:
    role: target
    states: [a, b]
    prior: {{a: {PRIOR[0]}, b: {PRIOR[1]}}}
  B:
    states: [lo, hi]
    parents: [L]
    cpt:
      a: {{lo: {P_B[0, 0]}, hi: {P_B[1, 0]}}}
      b: {{lo: {P_B[0, 1]}, hi: {P_B[1, 1]}}}
  R:
    plate: rock
    states: [x, y]
    parents: [L]
    cpt:
      a: {{x: {P_R[0, 0]}, y: {P_R[1, 0]}}}
      b: {{x: {P_R[0, 1]}, y: {P_R[1, 1]}}}
sensors:
  camera:
    readings:
      Z:
        measures: R
        cpt: {{x: {{x: 1.0, y: 0.0}}, y: {{x: 0.0, y: 1.0}}}}
  uv:
    readings:
      U:
        measures: B
        cpt: {{lo: {{lo: 1.0, hi: 0.0}}, hi: {{lo: 0.0, hi: 1.0}}}}
"""


def tiny_mission(tmp: Path, uv_cost: float) -> Mission:
    (tmp / "knowledge.yaml").write_text(TINY_KNOWLEDGE, encoding="utf-8")
    (tmp / "mission.yaml").write_text(f"""\
geoplan-mission: 1
name: tiny
knowledge: knowledge.yaml
grid: {{rows: 1, cols: 2, subgrid: 1}}
rover:
  start: {{x: 0, y: 0, heading: 0}}
  motions:
    stay: {{turn: 0}}
    left90: {{turn: 2}}
sensors:
  camera:
    reads: camera
    kind: footprint
    cost: 1
    footprint: {{along: 1, across: 1, offset: 0.5}}
  uv: {{reads: uv, kind: local, cost: {uv_cost}}}
budget: 20
""", encoding="utf-8")
    return load_mission(tmp / "mission.yaml")


def entropy(p: np.ndarray) -> float:
    p = np.asarray(p, dtype=float)
    return float(-sum(x * math.log2(x) for x in p if x > 0))


def gain_outcomes(prior: np.ndarray, lik: np.ndarray) -> list[tuple[float, float]]:
    """(probability, information gain) of each outcome of a noiseless reading with P(o | L) = lik[o]."""
    out = []
    for row in lik:
        joint = row * prior
        p = joint.sum()
        out.append((float(p), entropy(prior) - entropy(joint / p)))
    return out


def exact_outcomes(action: Action, belief_prior: dict[tuple[int, int], np.ndarray]) -> list[tuple[float, float]]:
    """The distribution of the information gain of ``action`` from pose (0, 0) facing east.

    The UV reads the rover's cell (0, 0); the camera, facing east, sees the single sub-cell of
    cell (0, 1) (0 rocks w.p. 1 - density, else 1 rock whose class it reads); facing north
    (after left90) it sees nothing.
    """
    if action.sensor == "uv":
        return gain_outcomes(belief_prior[(0, 0)], P_B)
    if action.motion.turn % 8 != 0:
        return [(1.0, 0.0)]
    rock = gain_outcomes(belief_prior[(0, 1)], P_R)
    return [(1 - DENSITY, 0.0)] + [(DENSITY * p, g) for p, g in rock]


def mean_sd(outcomes: list[tuple[float, float]]) -> tuple[float, float]:
    m = sum(p * g for p, g in outcomes)
    var = sum(p * (g - m) ** 2 for p, g in outcomes)
    return m, math.sqrt(max(var, 0.0))


def tiny_state(mission: Mission) -> MissionState:
    assert mission.start is not None
    return MissionState(mission, mission.start, mission.budget, Belief(mission.model, 1, 2),
                        RoverMap(1, 2, 1))


# -- the registry ------------------------------------------------------------------------------
def test_builtin_planners_are_registered() -> None:
    names = available_planners()
    assert {"random", "fixed", "greedy"} <= set(names)
    assert names == sorted(names)


@pytest.mark.parametrize("name", available_planners())
def test_every_registered_planner_conforms(name: str, small: Mission) -> None:
    check_planner(name, small, options={"samples": 5} if name == "greedy" else None)


def test_make_planner(small: Mission) -> None:
    rng = np.random.default_rng(0)
    assert isinstance(make_planner("random", small, rng), RandomPlanner)
    assert isinstance(make_planner("fixed", small, rng), FixedPlanner)
    g = make_planner("greedy", small, rng, samples=3)
    assert isinstance(g, GreedyPlanner) and g.samples == 3
    for p in (make_planner(n, small, rng) for n in ("random", "fixed", "greedy")):
        assert isinstance(p, base.Planner)


def test_make_planner_errors(small: Mission, mars_pack: Path) -> None:
    rng = np.random.default_rng(0)
    with pytest.raises(PlannerError, match=r"unknown planner 'gredy'; did you mean 'greedy'\? \(available: .*greedy"):
        make_planner("gredy", small, rng)
    with pytest.raises(PlannerError, match=r"'random' does not take the option 'samples' \(it takes no options\)"):
        make_planner("random", small, rng, samples=3)
    with pytest.raises(PlannerError, match=r"option samples=0 of planner 'greedy' is out of range; expected integer >= 1"):
        make_planner("greedy", small, rng, samples=0)
    from dataclasses import replace

    with pytest.raises(PlannerError, match="no fixed pattern"):
        make_planner("fixed", replace(small, fixed_pattern=[]), rng)


# -- broken planners fail the check ------------------------------------------------------------
class _Base:
    name = "broken"

    def __init__(self, mission: Mission, rng: np.random.Generator) -> None:
        self.rng = rng

    def update(self, action: Action, observation: Observation) -> None:
        pass


class AlwaysForward(_Base):
    """Drives straight on, off the grid in the end."""

    def plan(self, state: MissionState) -> Action:
        return Action(Motion("forward", 0, 1), "camera")


class Teleport(_Base):
    """An action outside the action set that lands off the grid."""

    def plan(self, state: MissionState) -> Action:
        return Action(Motion("jump", 0, 50), "camera")


class Spendthrift(_Base):
    """The UV every time, affordable or not."""

    def plan(self, state: MissionState) -> Action:
        return Action(Motion("left90", 2, 0), "uv")


class Unseeded(_Base):
    """Available actions only, but chosen with a generator nobody seeded."""

    def plan(self, state: MissionState) -> Action:
        acts = state.available()
        return acts[int(np.random.default_rng().integers(len(acts)))]


class FirstAvailable(_Base):
    """A correct (if dull) planner: the first available action."""

    def plan(self, state: MissionState) -> Action:
        return state.available()[0]


@pytest.fixture
def registry(monkeypatch: pytest.MonkeyPatch) -> None:
    """Planners registered in a test are forgotten after it."""
    monkeypatch.setattr(planner_registry, "_REGISTERED", dict(planner_registry._REGISTERED))


@pytest.mark.parametrize("cls,message", [
    (AlwaysForward, "chose the unavailable action forward"),
    (Teleport, "left the grid"),
    (Spendthrift, "chose the unavailable action left90\\+uv"),
    (Unseeded, "not deterministic"),
])
def test_broken_planners_fail_the_check(registry: None, small: Mission, cls: type, message: str) -> None:
    register_planner("broken", cls)
    assert "broken" in available_planners()
    with pytest.raises(PlannerError, match=message):
        check_planner("broken", small)


def test_a_correct_registered_planner_passes(registry: None, small: Mission) -> None:
    register_planner("first", FirstAvailable)
    check_planner("first", small)


# -- entry-point plug-ins ----------------------------------------------------------------------
class FakeEntryPoint:
    def __init__(self, name: str, value: str, target: Any) -> None:
        self.name, self.value, self._target = name, value, target

    def load(self) -> Any:
        if isinstance(self._target, Exception):
            raise self._target
        return self._target


def _fake_entry_points(monkeypatch: pytest.MonkeyPatch, eps: list[FakeEntryPoint]) -> list[str]:
    groups: list[str] = []

    def entry_points(group: str) -> list[FakeEntryPoint]:
        groups.append(group)
        return eps if group == ENTRY_POINT_GROUP else []

    monkeypatch.setattr(planner_registry, "entry_points", entry_points)
    return groups


def test_an_entry_point_plugin_is_found(monkeypatch: pytest.MonkeyPatch, small: Mission) -> None:
    groups = _fake_entry_points(monkeypatch, [FakeEntryPoint("first", "somepkg.planners:First", FirstAvailable)])
    assert "first" in available_planners()
    assert groups and set(groups) == {"geoplan.planners"}
    planner = make_planner("first", small, np.random.default_rng(0))
    assert isinstance(planner, FirstAvailable)
    check_planner("first", small)
    # the command line offers it too
    from geoplan.cli import build_parser

    args = build_parser().parse_args(["simulate", "mars", "--planner", "first", "-o", "out"])
    assert args.planner == "first"


def test_a_plugin_cannot_shadow_a_builtin(monkeypatch: pytest.MonkeyPatch, small: Mission) -> None:
    _fake_entry_points(monkeypatch, [FakeEntryPoint("random", "evil:Random", FirstAvailable)])
    assert isinstance(make_planner("random", small, np.random.default_rng(0)), RandomPlanner)


def test_a_broken_plugin_is_skipped_with_a_warning(monkeypatch: pytest.MonkeyPatch, small: Mission,
                                                   caplog: pytest.LogCaptureFixture) -> None:
    _fake_entry_points(monkeypatch, [FakeEntryPoint("bad", "missing.module:Planner", ImportError("no module")),
                                     FakeEntryPoint("first", "pkg:First", FirstAvailable)])
    with caplog.at_level(logging.WARNING, logger="geoplan.planners.registry"):
        names = available_planners()
    assert "bad" not in names and {"first", "random", "fixed", "greedy"} <= set(names)
    assert any("bad" in r.getMessage() and "missing.module:Planner" in r.getMessage() for r in caplog.records)


# -- the random planner ---------------------------------------------------------------------------
def test_random_planner_is_uniform_over_available_actions(small: Mission) -> None:
    # at the north-west corner facing west with budget 5: forward is off the grid and the UV
    # unaffordable, so exactly the four camera rotations remain
    state = MissionState(small, Pose(0, 0, 4), 5.0, Belief(small.model, small.rows, small.cols),
                         RoverMap(small.rows, small.cols, small.subgrid))
    planner = RandomPlanner(small, np.random.default_rng(1))
    counts: dict[str, int] = {}
    for _ in range(2000):
        a = planner.plan(state)
        counts[a.name] = counts.get(a.name, 0) + 1
    assert set(counts) == {"right90+camera", "right45+camera", "left45+camera", "left90+camera"}
    assert all(abs(c - 500) < 5 * math.sqrt(2000 * 0.25 * 0.75) for c in counts.values())


def test_random_planner_without_actions(small: Mission) -> None:
    state = MissionState(small, Pose(0, 0, 4), 0.0, Belief(small.model, small.rows, small.cols),
                         RoverMap(small.rows, small.cols, small.subgrid))
    with pytest.raises(PlannerError, match="no action"):
        RandomPlanner(small, np.random.default_rng(0)).plan(state)


# -- the fixed planner ------------------------------------------------------------------------------
def _state(mission: Mission, pose: Pose, budget: float) -> MissionState:
    return MissionState(mission, pose, budget, Belief(mission.model, mission.rows, mission.cols),
                        RoverMap(mission.rows, mission.cols, mission.subgrid))


def _played(planner: FixedPlanner, state: MissionState):
    """Plan, then hear the action played (as the mission loop does)."""
    from geoplan.sensors import Observation

    a = planner.plan(state)
    assert planner.plan(state) == a  # plan alone does not move the pattern on
    planner.update(a, Observation("none", state.pose.cell))
    return a


def test_fixed_planner_follows_the_pattern(small: Mission) -> None:
    planner = FixedPlanner(small, np.random.default_rng(0))
    names = [_played(planner, _state(small, Pose(5, 5, 0), 100.0)).name for _ in range(7)]
    assert names == ["stay+camera", "left90+camera", "turn180+camera", "left90+uv", "forward+none",
                     "stay+camera", "left90+camera"]
    assert planner.get_state() == {"k": 7}


def test_fixed_planner_skips_an_unaffordable_reading(small: Mission) -> None:
    planner = FixedPlanner(small, np.random.default_rng(0))
    planner.set_state({"k": 3})  # next: left90+uv
    assert planner.plan(_state(small, Pose(5, 5, 0), 5.0)).name == "forward+none"
    assert planner.get_state() == {"k": 3}
    _played(planner, _state(small, Pose(5, 5, 0), 5.0))
    assert planner.get_state() == {"k": 5}


def test_fixed_planner_moves_past_a_turned_step_and_ignores_other_actions(small: Mission) -> None:
    from geoplan.onboard import find_action
    from geoplan.sensors import Observation

    planner = FixedPlanner(small, np.random.default_rng(0))
    planner.set_state({"k": 4})  # next: forward
    planner.update(find_action(small, "forward(left90)+none"), Observation("none", (5, 11)))
    assert planner.get_state() == {"k": 5}
    planner.update(find_action(small, "right45+camera"), Observation("camera", (5, 11)))  # not in the pattern
    assert planner.get_state() == {"k": 5}


def test_fixed_planner_turns_left_at_a_border(small: Mission) -> None:
    planner = FixedPlanner(small, np.random.default_rng(0))
    planner.set_state({"k": 4})  # next: forward
    a = planner.plan(_state(small, Pose(11, 5, 0), 5.0))  # the eastern border, facing east
    assert a.name == "forward(left90)+none" and (a.motion.turn, a.motion.advance) == (2, 1)
    planner.set_state({"k": 4})
    a = planner.plan(_state(small, Pose(11, 0, 0), 5.0))  # the north-east corner: east and north blocked
    assert a.name == "forward(left180)+none" and (a.motion.turn, a.motion.advance) == (4, 1)


def test_fixed_planner_with_nothing_affordable(small: Mission) -> None:
    # budget 0 on a 1 x 1 grid: every reading unaffordable and forward blocked in all directions
    from dataclasses import replace

    one = replace(small, rows=1, cols=1)
    with pytest.raises(PlannerError, match="no step of the fixed pattern"):
        FixedPlanner(one, np.random.default_rng(0)).plan(_state(one, Pose(0, 0, 0), 0.0))


# -- the greedy planner, against exact expected gains ----------------------------------------------
def _exact_scores(mission: Mission, prior: dict[tuple[int, int], np.ndarray]) -> dict[str, float]:
    return {a.name: mean_sd(exact_outcomes(a, prior))[0] / mission.cost(a) for a in mission.actions}


def test_hand_computed_gains() -> None:
    # the numbers the test below relies on, by hand: P(B = lo) = 0.55, P(a | lo) = 9/11,
    # P(a | hi) = 1/9, so I(L; B) = 1 - 0.55 H(9/11) - 0.45 H(1/9) = 0.3973 bits
    h = lambda p: -p * math.log2(p) - (1 - p) * math.log2(1 - p)  # noqa: E731
    assert mean_sd(gain_outcomes(PRIOR, P_B))[0] == pytest.approx(1 - 0.55 * h(9 / 11) - 0.45 * h(1 / 9))
    assert mean_sd(gain_outcomes(PRIOR, P_B))[0] == pytest.approx(0.3973, abs=1e-4)
    assert mean_sd(gain_outcomes(PRIOR, P_R))[0] == pytest.approx(1 - 0.55 * h(8 / 11) - 0.45 * h(2 / 9))


@pytest.mark.parametrize("uv_cost,best_sensor", [(2, "uv"), (8, "camera")])
def test_greedy_picks_the_best_gain_per_cost(tmp_path: Path, uv_cost: float, best_sensor: str) -> None:
    mission = tiny_mission(tmp_path, uv_cost)
    prior = {(0, 0): PRIOR, (0, 1): PRIOR}
    exact = _exact_scores(mission, prior)
    best = max(exact.values())
    planner = GreedyPlanner(mission, np.random.default_rng(0), samples=400)
    chosen = planner.plan(tiny_state(mission))
    assert chosen.sensor == best_sensor
    assert exact[chosen.name] == pytest.approx(best)
    # its scores are the sampled gains per cost, close to the exact ones
    assert [n for n, _ in planner.last_scores] == [a.name for a in mission.actions]
    for name, score in planner.last_scores:
        assert abs(score - exact[name]) < 0.03, (name, score, exact[name])


def test_greedy_after_a_noiseless_reading(tmp_path: Path) -> None:
    # once U has been read at (0, 0), reading it again teaches nothing: the camera wins even
    # though the UV's first reading was worth more per cost
    mission = tiny_mission(tmp_path, 2)
    state = tiny_state(mission)
    state.belief.update("U", (0, 0), "hi")
    post = PRIOR * P_B[1]
    post = post / post.sum()
    np.testing.assert_allclose(state.belief.marginal("L", (0, 0)), post)
    # the UV again: B is known, so its reading is certain and the gain 0; the camera still
    # looks at the untouched cell (0, 1) when facing east, and at nothing when facing north
    exact = {"stay+camera": DENSITY * mean_sd(gain_outcomes(PRIOR, P_R))[0], "left90+camera": 0.0,
             "stay+uv": 0.0, "left90+uv": 0.0}
    planner = GreedyPlanner(mission, np.random.default_rng(1), samples=400)
    assert planner.plan(state).name == "stay+camera"
    for name, score in planner.last_scores:
        assert abs(score - exact[name]) < 0.03, (name, score)


@pytest.mark.parametrize("name", ["stay+camera", "stay+uv", "left90+camera", "left90+uv"])
def test_expected_gain_converges_to_the_exact_value(tmp_path: Path, name: str) -> None:
    mission = tiny_mission(tmp_path, 2)
    action = next(a for a in mission.actions if a.name == name)
    mean, sd = mean_sd(exact_outcomes(action, {(0, 0): PRIOR, (0, 1): PRIOR}))
    n = 400
    state = tiny_state(mission)
    before = state.belief.to_arrays()
    estimate = expected_gain(state, action, n, np.random.default_rng(3))
    assert abs(estimate - mean) <= 5 * sd / math.sqrt(n) + 1e-9, (estimate, mean, sd)
    # planning does not touch the belief or the map
    after = state.belief.to_arrays()
    assert all(np.array_equal(before[k], after[k]) for k in before)
    assert not state.rmap.searched.any() and not state.rmap.known


def test_expected_gain_of_a_move_without_reading_is_zero(tmp_path: Path) -> None:
    mission = tiny_mission(tmp_path, 2)
    assert expected_gain(tiny_state(mission), Action(Motion("stay"), None), 10, np.random.default_rng(0)) == 0.0


def test_greedy_chooses_only_available_actions(small: Mission) -> None:
    # at the north-west corner facing north with budget 3 (no UV, no forward)
    state = _state(small, Pose(0, 0, 2), 3.0)
    planner = GreedyPlanner(small, np.random.default_rng(0), samples=2)
    a = planner.plan(state)
    assert action_mask(state.pose, [a], small.rows, small.cols, 3.0, small.costs)[0]
    assert a.sensor == "camera" and a.motion.name != "forward"
    assert len(planner.last_scores) == 4
