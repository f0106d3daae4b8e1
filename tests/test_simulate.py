"""The mission loop (geoplan.simulate): budget accounting, the fixed pattern's poses, the
metrics of the log recomputed by hand, and determinism within and across processes.
"""

from __future__ import annotations

import filecmp
import json
import math
import os
import subprocess
import sys
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from geoplan.mission import Mission, load_mission
from geoplan.planners import MissionState
from geoplan.rover import Pose
from geoplan.sensors import RoverMap
from geoplan.simulate import mission_rngs, run_mission, start_pose
from knowledge.inference import Belief

from missions import mars_text, small_text

REPO = Path(__file__).resolve().parent.parent

def write_mission(tmp: Path, text: str, name: str = "mission.yaml") -> Mission:
    path = tmp / name
    path.write_text(text, encoding="utf-8")
    return load_mission(path)


@pytest.fixture(scope="module")
def small(mars_pack: Path, tmp_path_factory: pytest.TempPathFactory) -> Mission:
    return write_mission(tmp_path_factory.mktemp("small"), small_text(mars_pack))


COST = {"camera": 1.0, "uv": 8.0, "none": 0.0}


def sensor_of(action_name: str) -> str:
    return action_name.rsplit("+", 1)[1]


# -- budget accounting --------------------------------------------------------------------
@pytest.mark.parametrize("planner,options", [("random", None), ("greedy", {"samples": 3}), ("fixed", None)])
@pytest.mark.parametrize("budget", [9, 23])
def test_budget_accounting(small: Mission, planner: str, options: dict | None, budget: float) -> None:
    result = run_mission(small.with_budget(budget), planner, seed=2, options=options)
    steps = result.log["steps"]
    left = float(budget)
    for i, s in enumerate(steps, start=1):
        assert s["step"] == i
        assert s["cost"] == COST[sensor_of(s["action"])]
        assert s["cost"] <= left + 1e-12, "a reading was not affordable"
        left -= s["cost"]
        assert s["budget_left"] == pytest.approx(left) and s["budget_left"] >= 0
    assert sum(s["cost"] for s in steps) == pytest.approx(budget - steps[-1]["budget_left"])
    assert result.log["final"]["budget_spent"] == pytest.approx(budget - left)
    assert result.log["final"]["steps"] == len(steps)
    # the mission ends when nothing is affordable: less than the camera's 1 is left
    assert left < 1.0
    final = MissionState(small, result.path[-1], left, result.belief, result.rmap)
    assert not final.mask().any()
    # once less than the UV's 8 is left, only the camera reads
    after = [s for s in steps if s["budget_left"] + s["cost"] < 8]
    assert all(sensor_of(s["action"]) in ("camera", "none") for s in after)


def test_budget_9_after_one_uv_only_the_camera_remains(mars_pack: Path, tmp_path: Path, small: Mission) -> None:
    # a pattern that starts with the UV: 9 - 8 = 1 left, which buys one camera reading and
    # nothing else, whatever the pattern asks for next
    pattern = ("fixed:\n  motions: {stay: {turn: 0}}\n"
               "  pattern:\n    - [stay, uv]\n    - [stay, uv]\n    - [left90, camera]\n")
    mission = write_mission(tmp_path, small_text(mars_pack, start="{x: 5, y: 5, heading: 0}", budget=9,
                                                 fixed=pattern))
    result = run_mission(mission, "fixed", seed=0)
    assert [(s["action"], s["cost"], s["budget_left"]) for s in result.log["steps"]] == [
        ("stay+uv", 8.0, 1.0), ("left90+camera", 1.0, 0.0)]
    # and the choice a planner has with 1 left: the five camera actions
    state = MissionState(small, Pose(5, 5, 0), 1.0, Belief(small.model, small.rows, small.cols),
                         RoverMap(small.rows, small.cols, small.subgrid))
    assert sorted(a.name for a in state.available()) == sorted(
        f"{m}+camera" for m in ("forward", "right90", "right45", "left45", "left90"))


def test_zero_budget_takes_no_step(small: Mission) -> None:
    result = run_mission(small.with_budget(0.5), "random", seed=0)
    assert result.log["steps"] == [] and result.log["final"]["budget_spent"] == 0
    assert len(result.path) == 1 and len(result.history) == 1


# -- the fixed pattern -------------------------------------------------------------------
CYCLE = ["stay+camera", "left90+camera", "turn180+camera", "left90+uv", "forward+none"]


def test_fixed_pattern_in_the_middle(mars_pack: Path, tmp_path: Path) -> None:
    mission = write_mission(tmp_path, mars_text(mars_pack, start="{x: 20, y: 20, heading: 0}", budget=23))
    log = run_mission(mission, "fixed", seed=0).log
    # by hand: stay (E), left 90 (N), turn 180 (S), left 90 (E again), one cell east; twice,
    # and a last camera reading with the 1 left
    expected = [
        ("stay+camera", [20, 20, 0], 1), ("left90+camera", [20, 20, 2], 1), ("turn180+camera", [20, 20, 6], 1),
        ("left90+uv", [20, 20, 0], 8), ("forward+none", [21, 20, 0], 0),
        ("stay+camera", [21, 20, 0], 1), ("left90+camera", [21, 20, 2], 1), ("turn180+camera", [21, 20, 6], 1),
        ("left90+uv", [21, 20, 0], 8), ("forward+none", [22, 20, 0], 0),
        ("stay+camera", [22, 20, 0], 1),
    ]
    assert [(s["action"], s["pose"], s["cost"]) for s in log["steps"]] == expected
    assert log["start"] == [20, 20, 0]


def test_a_free_move_is_not_taken_once_nothing_is_affordable(mars_pack: Path, tmp_path: Path) -> None:
    # budget 11 pays for one cycle's readings; the mission ends with 0 left, before the step
    # forward, since no action of the planners' action set (each reads) is affordable
    mission = write_mission(tmp_path, mars_text(mars_pack, start="{x: 20, y: 20, heading: 0}", budget=11))
    assert [s["action"] for s in run_mission(mission, "fixed", seed=0).log["steps"]] == CYCLE[:4]


def test_fixed_pattern_from_another_heading(mars_pack: Path, tmp_path: Path) -> None:
    # facing south-west (5) from (10, 30): left 90 faces south-east (7), then north-west (3)
    mission = write_mission(tmp_path, mars_text(mars_pack, start="{x: 10, y: 30, heading: 5}", budget=12))
    log = run_mission(mission, "fixed", seed=0).log
    assert [(s["action"], s["pose"]) for s in log["steps"]] == [
        ("stay+camera", [10, 30, 5]), ("left90+camera", [10, 30, 7]), ("turn180+camera", [10, 30, 3]),
        ("left90+uv", [10, 30, 5]), ("forward+none", [9, 31, 5]), ("stay+camera", [9, 31, 5])]


def test_fixed_pattern_at_a_border_turns_left(mars_pack: Path, tmp_path: Path) -> None:
    # the eastern border facing east: forward is blocked, so it turns 90 degrees further
    # left (north) and moves one cell up; the next cycle starts from there facing north
    mission = write_mission(tmp_path, mars_text(mars_pack, start="{x: 39, y: 20, heading: 0}", budget=23))
    log = run_mission(mission, "fixed", seed=0).log
    assert [(s["action"], s["pose"]) for s in log["steps"]] == [
        ("stay+camera", [39, 20, 0]), ("left90+camera", [39, 20, 2]), ("turn180+camera", [39, 20, 6]),
        ("left90+uv", [39, 20, 0]), ("forward(left90)+none", [39, 19, 2]),
        ("stay+camera", [39, 19, 2]), ("left90+camera", [39, 19, 4]), ("turn180+camera", [39, 19, 0]),
        ("left90+uv", [39, 19, 2]), ("forward+none", [39, 18, 2]), ("stay+camera", [39, 18, 2])]


def test_fixed_pattern_in_a_corner_turns_twice(mars_pack: Path, tmp_path: Path) -> None:
    # docs/mission.md: from the north-east corner facing east, step 5 turns to the west
    mission = write_mission(tmp_path, mars_text(mars_pack, start="{x: 39, y: 0, heading: 0}", budget=12))
    steps = run_mission(mission, "fixed", seed=0).log["steps"]
    assert (steps[3]["action"], steps[3]["pose"]) == ("left90+uv", [39, 0, 0])
    assert (steps[4]["action"], steps[4]["pose"]) == ("forward(left180)+none", [38, 0, 4])


def test_fixed_pattern_skips_the_unaffordable_uv(mars_pack: Path, tmp_path: Path) -> None:
    # budget 16: one cycle (11 spent), three camera readings (2 left), the UV skipped, the
    # step forward, and two more camera readings
    mission = write_mission(tmp_path, mars_text(mars_pack, start="{x: 20, y: 20, heading: 0}", budget=16))
    steps = run_mission(mission, "fixed", seed=0).log["steps"]
    assert [(s["action"], s["pose"], s["budget_left"]) for s in steps[5:]] == [
        ("stay+camera", [21, 20, 0], 4), ("left90+camera", [21, 20, 2], 3), ("turn180+camera", [21, 20, 6], 2),
        ("forward+none", [21, 21, 6], 2), ("stay+camera", [21, 21, 6], 1), ("left90+camera", [21, 21, 0], 0)]
    assert [s["action"] for s in steps[:5]] == CYCLE


# -- the metrics, recomputed --------------------------------------------------------------
def entropy_bits(p: np.ndarray) -> np.ndarray:
    p = np.asarray(p, dtype=float)
    logs = np.log2(np.where(p > 0, p, 1.0))
    return -(p * logs).sum(axis=-1)


def test_metrics_follow_the_history(small: Mission) -> None:
    result = run_mission(small.with_budget(20), "random", seed=5)
    log, steps = result.log, result.log["steps"]
    truth = result.world.truth("L").reshape(-1)
    prior = np.array([0.34, 0.33, 0.33])  # domains/mars/knowledge.yaml
    assert len(result.history) == len(steps) + 1 == len(result.path) == len(result.observations) + 1
    np.testing.assert_allclose(result.history[0], np.tile(prior, (144, 1)))
    h0 = entropy_bits(result.history[0]).sum()
    assert log["initial_entropy"] == pytest.approx(144 * entropy_bits(prior), rel=1e-9)
    for s, marg in zip(steps, result.history[1:]):
        assert s["information_gain"] == pytest.approx(h0 - entropy_bits(marg).sum(), abs=1e-9)
        assert s["accuracy"] == pytest.approx(marg[np.arange(144), truth].sum(), abs=1e-9)
    last = result.history[-1]
    assert log["final"]["information_gain"] == pytest.approx(h0 - entropy_bits(last).sum(), abs=1e-9)
    assert log["final"]["accuracy"] == pytest.approx(last[np.arange(144), truth].sum(), abs=1e-9)
    assert log["final"]["uniform_accuracy"] == pytest.approx(144 / 3)
    assert log["final"]["instances_seen"] == len(result.rmap.known)
    # poses of the log are the path; observations match the sensors of the actions
    for s, pose, obs in zip(steps, result.path[1:], result.observations):
        assert s["pose"] == [pose.x, pose.y, pose.heading]
        assert (obs.sensor if obs is not None else "none") == sensor_of(s["action"])


# A domain where the log can be recomputed with pencil and paper: one cell, L in {a, b},
# B | L read by a noisy UV sensor.
TINY = """\
geoplan: 1
domain: {name: tiny-uv, version: "1"}
variables:
  L:
    role: target
    states: [a, b]
    prior: {a: 0.6, b: 0.4}
  B:
    states: [lo, hi]
    parents: [L]
    cpt:
      a: {lo: 0.9, hi: 0.1}
      b: {lo: 0.25, hi: 0.75}
sensors:
  uv:
    readings:
      U:
        measures: B
        cpt:
          lo: {lo: 0.8, hi: 0.2}
          hi: {lo: 0.3, hi: 0.7}
"""
TINY_MISSION = """\
geoplan-mission: 1
name: tiny-uv
knowledge: knowledge.yaml
grid: {rows: 1, cols: 1, subgrid: 1}
rover:
  start: {x: 0, y: 0, heading: 0}
  motions:
    stay: {turn: 0}
sensors:
  uv: {reads: uv, kind: local, cost: 1}
budget: 4
fixed:
  pattern:
    - [stay, uv]
"""


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_metrics_by_hand_on_one_cell(tmp_path: Path, seed: int) -> None:
    (tmp_path / "knowledge.yaml").write_text(TINY, encoding="utf-8")
    mission = write_mission(tmp_path, TINY_MISSION)
    result = run_mission(mission, "fixed", seed=seed)
    steps = result.log["steps"]
    assert [s["action"] for s in steps] == ["stay+uv"] * 4
    prior = np.array([0.6, 0.4])
    p_b = np.array([[0.9, 0.25], [0.1, 0.75]])      # [B, L]
    p_u = np.array([[0.8, 0.3], [0.2, 0.7]])        # [U, B]
    truth = int(result.world.truth("L")[0, 0])
    like_b = np.ones(2)                              # prod_i P(u_i | B)
    for s, obs in zip(steps, result.observations):
        assert obs is not None
        u = obs.cell_values["U"]
        assert s["observation"] == {"sensor": "uv", "readings": {"U": u}}
        like_b = like_b * p_u[u]
        post = prior * (like_b @ p_b)               # P(L | u_1..u_t) up to a constant
        post = post / post.sum()
        h = lambda p: float(-(p * np.log2(p)).sum())  # noqa: E731
        assert s["information_gain"] == pytest.approx(h(prior) - h(post), abs=1e-9)
        assert s["accuracy"] == pytest.approx(post[truth], abs=1e-9)
    assert result.log["initial_entropy"] == pytest.approx(-(0.6 * math.log2(0.6) + 0.4 * math.log2(0.4)))
    assert result.log["final"]["uniform_accuracy"] == 0.5


# -- determinism -------------------------------------------------------------------------
def test_same_seed_same_log(small: Mission) -> None:
    for planner, options in (("random", None), ("greedy", {"samples": 3}), ("fixed", None)):
        a = run_mission(small.with_budget(12), planner, 7, options)
        b = run_mission(small.with_budget(12), planner, 7, options)
        assert json.dumps(a.log) == json.dumps(b.log)
        c = run_mission(small.with_budget(12), planner, 8, options)
        assert c.log["start"] != a.log["start"] or c.log["steps"] != a.log["steps"]


def test_the_world_does_not_depend_on_the_planner(small: Mission) -> None:
    a = run_mission(small.with_budget(3), "random", 3)
    b = run_mission(small.with_budget(3), "fixed", 3)
    assert np.array_equal(a.world.truth("L"), b.world.truth("L"))
    assert np.array_equal(a.world.instances["rock"].pos, b.world.instances["rock"].pos)
    assert a.log["start"] == b.log["start"]


def test_mission_rngs_and_start_pose(small: Mission) -> None:
    a, b = mission_rngs(4), mission_rngs(4)
    assert set(a) == {"world", "start", "sensors", "planner"}
    draws = {k: a[k].random(3).tolist() for k in a}
    assert draws == {k: b[k].random(3).tolist() for k in b}
    assert len({tuple(v) for v in draws.values()}) == 4  # independent streams
    poses = {start_pose(small, mission_rngs(s)["start"]) for s in range(30)}
    assert len(poses) > 20
    assert all(0 <= p.x < 12 and 0 <= p.y < 12 and 0 <= p.heading < 8 for p in poses)
    fixed = replace(small, start=Pose(3, 4, 5))
    assert start_pose(fixed, mission_rngs(0)["start"]) == Pose(3, 4, 5)


def test_each_decision_draws_from_its_own_generator(small: Mission) -> None:
    """Decision k's planner generator is the k-th child of the planner's stream, set before
    the decision whatever earlier decisions drew (docs/model.md section 14)."""
    from geoplan.planners import register_planner
    from geoplan.planners.registry import _REGISTERED
    from geoplan.simulate import PLANNER_STREAM, decision_rng

    seed = 11
    stream = np.random.SeedSequence(seed).spawn(4)[PLANNER_STREAM]
    children = stream.spawn(5)
    for k in range(5):
        assert decision_rng(seed, k).random(4).tolist() == np.random.default_rng(children[k]).random(4).tolist()
    seen: list[list[float]] = []

    class Recorder:
        name = "recorder"

        def __init__(self, mission: Mission, rng: np.random.Generator) -> None:
            self.rng = rng

        def plan(self, state: MissionState):
            seen.append(self.rng.random(2).tolist())
            self.rng.random(state.step * 7)  # draw more at some steps: the next decision must not care
            return state.available()[0]

        def update(self, action, observation) -> None:
            pass

    register_planner("recorder", Recorder)
    try:
        result = run_mission(small.with_budget(5), "recorder", seed)
    finally:
        del _REGISTERED["recorder"]
    assert len(seen) == len(result.log["steps"]) >= 5
    assert seen == [decision_rng(seed, k).random(2).tolist() for k in range(len(seen))]


@pytest.mark.parametrize("fail_at", [None, 2])
def test_the_mission_closes_its_planner(small: Mission, monkeypatch: pytest.MonkeyPatch,
                                        fail_at: int | None) -> None:
    """run_mission calls the planner's close() once when the mission ends, also when a decision raises."""
    from geoplan.planners import registry

    monkeypatch.setattr(registry, "_REGISTERED", dict(registry._REGISTERED))
    closed: list[int] = []

    class Holder:
        name = "holder"

        def __init__(self, mission: Mission, rng: np.random.Generator) -> None:
            self.decisions = 0

        def plan(self, state: MissionState):
            self.decisions += 1
            if self.decisions == fail_at:
                raise RuntimeError("a planner bug")
            assert not closed  # still open while the mission plays
            return state.available()[0]

        def update(self, action, observation) -> None:
            pass

        def close(self) -> None:
            closed.append(self.decisions)

    registry.register_planner("holder", Holder)
    if fail_at is None:
        result = run_mission(small.with_budget(5), "holder", 0)
        assert closed == [len(result.log["steps"])]
    else:
        with pytest.raises(RuntimeError, match="a planner bug"):
            run_mission(small.with_budget(5), "holder", 0)
        assert closed == [fail_at]


def test_random_start_avoids_obstacles(small: Mission) -> None:
    obstacles = np.ones((12, 12), dtype=bool)
    obstacles[7, 2] = False
    blocked = replace(small, obstacles=obstacles)
    for s in range(5):
        p = start_pose(blocked, mission_rngs(s)["start"])
        assert (p.x, p.y) == (2, 7)


def test_progress_sees_every_entry(small: Mission) -> None:
    seen: list[dict] = []
    result = run_mission(small.with_budget(5), "random", 1, progress=seen.append)
    assert seen == result.log["steps"]


def test_the_log_holds_no_time(small: Mission) -> None:
    result = run_mission(small.with_budget(5), "random", 1)
    text = json.dumps(result.log)
    assert "seconds" not in text and "time" not in text
    assert len(result.timings["plan_seconds"]) == len(result.log["steps"])
    assert result.timings["total_plan_seconds"] == pytest.approx(sum(result.timings["plan_seconds"]))


PLANNERS = ("random", "fixed", "greedy")


def _simulate_args(planner: str, out: Path) -> list[str]:
    args = ["simulate", "mars", "--planner", planner, "--budget", "10", "--seed", "4", "-o", str(out), "-q",
            "--figures", "none"]  # the logs are compared; figures have tests of their own
    return args + (["--option", "samples=5"] if planner == "greedy" else [])


def _subprocess(planner: str, out: Path, hash_seed: int) -> subprocess.Popen:
    env = {**os.environ, "PYTHONHASHSEED": str(hash_seed)}
    return subprocess.Popen([sys.executable, "-m", "geoplan.cli", *_simulate_args(planner, out)], cwd=out.parent,
                            env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)


def _wait(procs: dict) -> None:
    for key, proc in procs.items():
        _, err = proc.communicate(timeout=600)
        assert proc.returncode == 0, (key, err)
        assert "Traceback" not in err


def _check_logs(runs: dict[str, list[Path]]) -> None:
    for planner, (a, *others) in runs.items():
        for b in others:
            assert filecmp.cmp(a / "mission.json", b / "mission.json", shallow=False), (planner, a, b)
        log = json.loads((a / "mission.json").read_text(encoding="utf-8"))
        assert log["planner"] == planner and log["seed"] == 4 and log["budget"] == 10
        assert log["final"]["budget_spent"] <= 10 and log["steps"]
        timings = json.loads((a / "timings.json").read_text(encoding="utf-8"))
        assert len(timings["plan_seconds"]) == len(timings["plan_seconds"]) == len(log["steps"])
        assert "plan_seconds" not in (a / "mission.json").read_text(encoding="utf-8")
    # the planners met the same world from the same start
    starts = {tuple(json.loads((paths[0] / "mission.json").read_text(encoding="utf-8"))["start"])
              for paths in runs.values()}
    assert len(starts) == 1


def test_same_seed_same_mission_json_in_and_out_of_process(tmp_path: Path,
                                                           capsys: pytest.CaptureFixture[str]) -> None:
    """One fresh process per planner against this one: byte for byte the same mission.json."""
    from geoplan.cli import main

    runs = {p: [tmp_path / f"{p}-sub", tmp_path / f"{p}-here"] for p in PLANNERS}
    procs = {p: _subprocess(p, runs[p][0], 1234) for p in PLANNERS}
    for p in PLANNERS:
        assert main(_simulate_args(p, runs[p][1])) == 0
    _wait(procs)
    capsys.readouterr()
    _check_logs(runs)


@pytest.mark.slow
def test_same_seed_same_mission_json_across_two_processes(tmp_path: Path) -> None:
    """Two fresh processes per planner (with different hash seeds)."""
    runs = {p: [tmp_path / f"{p}-{k}" for k in range(2)] for p in PLANNERS}
    procs = {(p, k): _subprocess(p, runs[p][k], 100 + k) for p in PLANNERS for k in range(2)}
    _wait(procs)
    _check_logs(runs)
