"""The on-board loop (geoplan.onboard, geoplan.state and the commands init / plan / observe /
status): a mission driven one step at a time through the command line, with the test playing
the world, ends with the same log as ``geoplan simulate`` with the same seed, for every
registered planner; ``plan`` never changes the state file; the state's fingerprint (knowledge,
mission, planner settings) survives every step and refuses other settings; ``observe`` refuses
readings that do not fit the footprint or the map.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any, Callable

import numpy as np
import pytest
import yaml

from geoplan.cli import main
from geoplan.mission import Mission, load_mission
from geoplan.onboard import find_action, init_state, observe_step, plan_step
from geoplan.rover import Pose
from geoplan.sensors import RoverMap, assimilate, observation_to_json, observe_world
from geoplan.planners import available_planners
from geoplan.simulate import mission_rngs, start_pose
from geoplan.state import RoverState, StateError, fingerprint, load_state, planner_settings, save_state
from geoplan.world import generate_world
from knowledge.inference import Belief

from missions import small_text


def mission_text(mars_pack: Path, start: str = "random", name: str = "mars-onboard") -> str:
    """The Mars mission scaled down to 12 x 12 cells of 10 x 10 sub-cells."""
    return small_text(mars_pack, start=start, budget=100, name=name)


def _write(tmp: Path, text: str, name: str = "mission.yaml") -> Path:
    path = tmp / name
    path.write_text(text, encoding="utf-8")
    return path


def _pose_arg(p: Pose) -> str:
    return f"{p.x},{p.y},{p.heading}"


def _run(capsys: pytest.CaptureFixture[str], args: list[str]) -> tuple[int, str, str]:
    capsys.readouterr()
    status = main(args)
    out = capsys.readouterr()
    return status, out.out, out.err


def play_onboard(capsys: pytest.CaptureFixture[str], path: Path, planner: str, seed: int, budget: float,
                 options: list[str], tmp: Path, max_steps: int = 200) -> tuple[Path, list[dict], Pose]:
    """Drive a mission through init / plan / observe; the test plays the world as simulate does.

    ``plan`` is asked twice per step (once naming the planner, once leaving it to the state),
    and must give the same answer.  Returns the state file, the entries ``observe`` printed and
    the final pose.
    """
    mission = load_mission(path)
    state_file, reading = tmp / "rover.npz", tmp / "reading.json"
    status, out, err = _run(capsys, ["init", str(path), "--state", str(state_file), "--seed", str(seed),
                                     "--budget", str(budget), "--planner", planner, *options])
    assert status == 0, err
    assert f"budget {budget:g}" in out and f"planner {planner}" in out
    # the same world, start and sensor noise as run_mission draws for this seed
    rngs = mission_rngs(seed)
    world = generate_world(mission.model, mission.rows, mission.cols, mission.subgrid, rngs["world"], mission.regions)
    pose = start_pose(mission, rngs["start"])
    printed = []
    for _ in range(max_steps):
        before = state_file.read_bytes()
        status, out, err = _run(capsys, ["plan", str(path), "--state", str(state_file), "--pose", _pose_arg(pose),
                                         "--planner", planner, "--json", *options])
        assert state_file.read_bytes() == before  # plan only reads the state
        if status == 0:
            again = _run(capsys, ["plan", str(path), "--state", str(state_file), "--pose", _pose_arg(pose), "--json"])
            assert again[:2] == (0, out), again[2]
        if status != 0:
            assert status == 1 and "the mission is over" in err and "Traceback" not in err, err
            break
        plan = json.loads(out)
        after = Pose(*plan["pose_after"])
        args = ["observe", str(path), "--state", str(state_file), "--pose", _pose_arg(pose), "--action", plan["action"]]
        if plan["sensor"] is not None:
            state = load_state(state_file, mission)
            obs = observe_world(world, mission.sensors[plan["sensor"]], after, state.rmap, rngs["sensors"])
            reading.write_text(json.dumps(observation_to_json(obs)), encoding="utf-8")
            args += ["--reading", str(reading)]
        status, out, err = _run(capsys, args)
        assert status == 0, err
        printed.append(json.loads(out))
        pose = after
    else:
        if max_steps == 200:  # pragma: no cover
            pytest.fail("the on-board mission did not end")
    return state_file, printed, pose


def simulate_log(capsys: pytest.CaptureFixture[str], path: Path, planner: str, seed: int, budget: float,
                 options: list[str], out: Path) -> dict:
    status, _, err = _run(capsys, ["simulate", str(path), "--planner", planner, "--seed", str(seed),
                                   "--budget", str(budget), "-o", str(out), "-q", *options])
    assert status == 0, err
    return json.loads((out / "mission.json").read_text(encoding="utf-8"))


#: short options for the planners that search (the loop must agree with simulate, not plan well)
SHORT = {"greedy": ["--option", "samples=5"], "mcts": ["--option", "iterations=20"]}
CASES = [
    ("fixed", "{x: 11, y: 5, heading: 0}", []),   # at the eastern border: forward(left90) is played
    *[(name, "random", SHORT.get(name, [])) for name in available_planners()],
]


@pytest.mark.parametrize("planner,start,options", CASES, ids=[f"{p}-{'border' if s != 'random' else 'random'}"
                                                                 for p, s, _ in CASES])
def test_onboard_loop_matches_simulate(capsys: pytest.CaptureFixture[str], mars_pack: Path, tmp_path: Path,
                                       planner: str, start: str, options: list[str]) -> None:
    path = _write(tmp_path, mission_text(mars_pack, start))
    seed, budget = 6, 12
    state_file, printed, pose = play_onboard(capsys, path, planner, seed, budget, options, tmp_path)
    log = simulate_log(capsys, path, planner, seed, budget, options, tmp_path / "sim")
    mission = load_mission(path)
    state = load_state(state_file, mission)
    assert printed == state.log
    sim_steps = log["steps"]
    assert len(state.log) == len(sim_steps) > 0
    for mine, theirs in zip(state.log, sim_steps):
        assert "accuracy" not in mine  # the rover does not know the truth
        # simulate also logs the planner's diagnostics (MCTS iterations), which observe cannot know
        assert mine == {k: v for k, v in theirs.items() if k not in ("accuracy", "planner")}
    if start != "random":
        assert any("(left90)" in s["action"] for s in sim_steps)
    # the accuracy of the saved belief against the world the test played
    world = generate_world(mission.model, mission.rows, mission.cols, mission.subgrid, mission_rngs(seed)["world"],
                           mission.regions)
    truth = world.truth("L").reshape(-1)
    accuracy = float(state.belief.marg[np.arange(truth.size), truth].sum())
    assert accuracy == pytest.approx(log["final"]["accuracy"], abs=1e-9)
    assert accuracy == pytest.approx(sim_steps[-1]["accuracy"], abs=1e-9)
    assert state.initial_entropy - state.belief.entropy() == pytest.approx(log["final"]["information_gain"], abs=1e-9)
    assert state.budget == pytest.approx(budget - log["final"]["budget_spent"])
    assert len(state.rmap.known) == log["final"]["instances_seen"]
    assert [pose.x, pose.y, pose.heading] == sim_steps[-1]["pose"]


# -- the pieces ------------------------------------------------------------------------------
@pytest.fixture
def onboard(mars_pack: Path, tmp_path: Path) -> tuple[Mission, Path]:
    return load_mission(_write(tmp_path, mission_text(mars_pack, "{x: 5, y: 5, heading: 0}"))), tmp_path / "s.npz"


def test_init_state(onboard: tuple[Mission, Path]) -> None:
    mission, state_file = onboard
    state = init_state(mission, state_file, seed=3, budget=7)
    assert state_file.is_file()
    loaded = load_state(state_file, mission)
    assert loaded.budget == 7 and loaded.log == [] and loaded.mission == mission.name
    h0 = Belief(mission.model, mission.rows, mission.cols).entropy()
    assert loaded.initial_entropy == pytest.approx(h0)
    assert loaded.seed == 3 and loaded.planner == {"name": "greedy", "options": {"samples": 20}}
    assert loaded.fingerprint == fingerprint(mission, loaded.planner) and set(loaded.fingerprint) == {
        "knowledge", "mission", "planner"}
    assert init_state(mission, state_file).budget == mission.budget
    with pytest.raises(StateError, match="a seed is a whole number"):
        init_state(mission, state_file, seed=-1)


def test_state_round_trip(onboard: tuple[Mission, Path]) -> None:
    mission, state_file = onboard
    rngs = mission_rngs(2)
    world = generate_world(mission.model, mission.rows, mission.cols, mission.subgrid, rngs["world"], mission.regions)
    belief, rmap = Belief(mission.model, mission.rows, mission.cols), RoverMap(mission.rows, mission.cols, 10)
    for pose in (Pose(5, 5, 0), Pose(5, 5, 2)):
        assimilate(belief, rmap, observe_world(world, mission.sensors["camera"], pose, rmap, rngs["sensors"]))
    assimilate(belief, rmap, observe_world(world, mission.sensors["uv"], Pose(5, 5, 2), rmap, rngs["sensors"]))
    assert rmap.known  # some rocks were seen
    settings = planner_settings("fixed")
    state = RoverState(belief, rmap, 90.0, 7, settings, {"k": 3}, [{"step": 1}], 12.5, mission.name,
                       fingerprint(mission, settings), [5, 5, 0])
    save_state(state, state_file)
    back = load_state(state_file, mission)
    a, b = belief.to_arrays(), back.belief.to_arrays()
    assert a.keys() == b.keys() and all(np.array_equal(a[k], b[k]) for k in a)
    assert np.array_equal(back.rmap.searched, rmap.searched)
    assert back.rmap.known == rmap.known and back.rmap.by_cell == rmap.by_cell
    assert (back.budget, back.planner_state, back.log, back.initial_entropy) == (90.0, {"k": 3}, [{"step": 1}], 12.5)
    assert (back.seed, back.planner, back.fingerprint, back.start) == (7, settings, state.fingerprint, [5, 5, 0])
    # the restored belief goes on exactly as the original would
    reading = observe_world(world, mission.sensors["camera"], Pose(6, 5, 0), rmap.copy(), np.random.default_rng(0))
    d1 = assimilate(belief, rmap, reading)
    d2 = assimilate(back.belief, back.rmap, reading)
    assert d1 == d2 and np.array_equal(belief.marg, back.belief.marg)


def test_state_of_another_mission_is_refused(onboard: tuple[Mission, Path], mars_pack: Path, tmp_path: Path,
                                             capsys: pytest.CaptureFixture[str]) -> None:
    mission, state_file = onboard
    init_state(mission, state_file)
    other = _write(tmp_path, mission_text(mars_pack, name="another"), "other.yaml")
    with pytest.raises(StateError, match="belongs to mission 'mars-onboard'"):
        load_state(state_file, load_mission(other))
    status, _, err = _run(capsys, ["plan", str(other), "--state", str(state_file), "--pose", "1,1,0"])
    assert status == 1 and "belongs to mission" in err and "Traceback" not in err


def test_missing_or_corrupt_state_file(onboard: tuple[Mission, Path], tmp_path: Path,
                                       capsys: pytest.CaptureFixture[str]) -> None:
    mission, state_file = onboard
    with pytest.raises(StateError, match="no such state file"):
        load_state(tmp_path / "nowhere.npz", mission)
    junk = tmp_path / "junk.npz"
    junk.write_bytes(b"not a state")
    with pytest.raises(StateError, match="not a geoplan state file"):
        load_state(junk, mission)
    status, _, err = _run(capsys, ["plan", str(mission.source), "--state", str(junk), "--pose", "1,1,0"])
    assert status == 1 and "Traceback" not in err


def test_observe_advances_the_planner_state(onboard: tuple[Mission, Path]) -> None:
    mission, state_file = onboard
    init_state(mission, state_file, seed=0, budget=30, planner="fixed")
    pose = Pose(5, 5, 0)
    names = []
    for _ in range(3):
        a = plan_step(mission, state_file, pose, "fixed")
        assert plan_step(mission, state_file, pose) == a  # plan does not move the pattern on
        names.append(a.name)
        observe_step(mission, state_file, pose, a, None if a.sensor is None else _reading(mission, a, pose, state_file))
    assert names == ["stay+camera", "left90+camera", "turn180+camera"]
    assert load_state(state_file, mission).planner_state == {"k": 3}


def _reading(mission: Mission, action, pose: Pose, state_file: Path):
    from geoplan.rover import apply_motion

    rngs = mission_rngs(0)
    world = generate_world(mission.model, mission.rows, mission.cols, mission.subgrid, rngs["world"], mission.regions)
    state = load_state(state_file, mission)
    return observe_world(world, mission.sensors[action.sensor], apply_motion(pose, action.motion), state.rmap,
                         rngs["sensors"])


def test_observe_step_pays_and_logs(onboard: tuple[Mission, Path]) -> None:
    mission, state_file = onboard
    init_state(mission, state_file, budget=20)
    action = find_action(mission, "left45+uv")
    obs = _reading(mission, action, Pose(5, 5, 0), state_file)
    entry = observe_step(mission, state_file, Pose(5, 5, 0), action, obs)
    assert entry["pose"] == [5, 5, 1] and entry["cost"] == 8 and entry["budget_left"] == 12
    assert entry["observation"]["sensor"] == "uv" and entry["step"] == 1
    state = load_state(state_file, mission)
    assert state.budget == 12 and state.log == [entry]
    assert entry["information_gain"] == pytest.approx(state.initial_entropy - state.belief.entropy())
    # a free move
    entry = observe_step(mission, state_file, Pose(5, 5, 1), find_action(mission, "forward+none"), None)
    assert entry["pose"] == [6, 4, 1] and entry["cost"] == 0 and entry["budget_left"] == 12


def test_observe_refuses_a_reading_of_another_sensor(onboard: tuple[Mission, Path],
                                                     capsys: pytest.CaptureFixture[str]) -> None:
    mission, state_file = onboard
    init_state(mission, state_file)
    uv = _reading(mission, find_action(mission, "left45+uv"), Pose(5, 5, 0), state_file)
    with pytest.raises(StateError, match="comes from sensor 'uv'"):
        observe_step(mission, state_file, Pose(5, 5, 0), find_action(mission, "left45+camera"), uv)
    assert load_state(state_file, mission).log == []  # nothing was changed


@pytest.mark.parametrize("name,turn,advance,sensor", [
    ("forward+camera", 0, 1, "camera"), ("right90+uv", -2, 0, "uv"), ("turn180+camera", 4, 0, "camera"),
    ("forward+none", 0, 1, None), ("forward(left90)+none", 2, 1, None), ("forward(left180)+none", 4, 1, None),
    ("stay(left90)+camera", 2, 0, "camera"),
])
def test_find_action_by_name(onboard: tuple[Mission, Path], name: str, turn: int, advance: int,
                             sensor: str | None) -> None:
    mission, _ = onboard
    a = find_action(mission, name)
    assert (a.motion.turn, a.motion.advance, a.sensor, a.name) == (turn, advance, sensor, name)


@pytest.mark.parametrize("name", ["jump+camera", "forward+kamera", "forward", ""])
def test_find_action_unknown(onboard: tuple[Mission, Path], name: str) -> None:
    mission, _ = onboard
    with pytest.raises(StateError, match="unknown action"):
        find_action(mission, name)


def test_plan_at_the_end_of_the_budget(onboard: tuple[Mission, Path], capsys: pytest.CaptureFixture[str]) -> None:
    mission, state_file = onboard
    init_state(mission, state_file, budget=0.5, planner="random")
    status, out, err = _run(capsys, ["plan", str(mission.source), "--state", str(state_file), "--pose", "5,5,0",
                                     "--planner", "random"])
    assert status == 1 and "the mission is over" in err and out == ""
    # --budget overrides the saved budget (for this decision only: the file is not written)
    init_state(mission, state_file, budget=0.5, planner="fixed")
    before = state_file.read_bytes()
    status, out, _ = _run(capsys, ["plan", str(mission.source), "--state", str(state_file), "--pose", "5,5,0",
                                   "--planner", "fixed", "--budget", "3"])
    assert status == 0 and out.strip() == "stay+camera"
    assert state_file.read_bytes() == before


def test_bad_pose_is_a_usage_error(onboard: tuple[Mission, Path], capsys: pytest.CaptureFixture[str]) -> None:
    mission, state_file = onboard
    init_state(mission, state_file)
    for pose, message in (("5,5,9", "heading 9 is not in 0..7"), ("5,5", "is not a pose"), ("a,b,c", "is not a pose")):
        capsys.readouterr()
        with pytest.raises(SystemExit) as info:
            main(["plan", str(mission.source), "--state", str(state_file), "--pose", pose])
        assert info.value.code == 2
        assert message in capsys.readouterr().err


# -- plan only reads; the state's fingerprint; readings checked ----------------------------
@pytest.mark.parametrize("planner,options", [("random", []), ("greedy", ["--option", "samples=3"]),
                                             ("mcts", ["--option", "iterations=15"])])
def test_plan_three_times_one_answer_and_an_unchanged_file(onboard: tuple[Mission, Path], planner: str,
                                                           options: list[str],
                                                           capsys: pytest.CaptureFixture[str]) -> None:
    mission, state_file = onboard
    status, _, err = _run(capsys, ["init", str(mission.source), "--state", str(state_file), "--planner", planner,
                                   "--seed", "4", *options])
    assert status == 0, err
    before = state_file.read_bytes()
    answers = set()
    for _ in range(3):
        status, out, err = _run(capsys, ["plan", str(mission.source), "--state", str(state_file), "--pose", "5,5,0"])
        assert status == 0, err
        answers.add(out)
        assert state_file.read_bytes() == before
    assert len(answers) == 1


def test_decisions_differ_between_steps_and_seeds(onboard: tuple[Mission, Path]) -> None:
    """The per-decision generator depends on the step and the seed (not one number for ever)."""
    from geoplan.simulate import decision_rng

    draws = {(s, k): decision_rng(s, k).integers(0, 2**62) for s in (0, 1) for k in (0, 1, 2)}
    assert len(set(draws.values())) == 6
    mission, state_file = onboard
    init_state(mission, state_file, seed=2, planner="random")
    pose = Pose(5, 5, 0)
    picked = []
    for _ in range(8):  # random moves without reading (free ones only)
        picked.append(plan_step(mission, state_file, pose).name)
        observe_step(mission, state_file, pose, find_action(mission, "left45+none"), None)
        pose = Pose(5, 5, (pose.heading + 1) % 8)
    assert len(set(picked)) > 1


def test_reuse_tree_lives_only_in_simulate(mars_pack: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str],
                                           caplog: pytest.LogCaptureFixture) -> None:
    """On board each plan searches a new tree: with reuse_tree=true the loop plays as simulate
    with reuse_tree=false (and plan says so)."""
    path = _write(tmp_path, mission_text(mars_pack))
    seed, budget = 6, 10
    opts = ["--option", "iterations=20"]
    with caplog.at_level("WARNING"):
        state_file, _, _ = play_onboard(capsys, path, "mcts", seed, budget, [*opts, "--option", "reuse_tree=true"],
                                        tmp_path)
    assert "reused tree lives only in memory" in caplog.text
    fresh = simulate_log(capsys, path, "mcts", seed, budget, [*opts, "--option", "reuse_tree=false"], tmp_path / "a")
    state = load_state(state_file, load_mission(path))
    assert state.log == [{k: v for k, v in e.items() if k not in ("accuracy", "planner")} for e in fresh["steps"]]


def _other_knowledge(mars_pack: Path, tmp: Path) -> Path:
    """The Mars mission with the rock density 1.1 times the pack's (same name, nothing else changed)."""
    knowledge = (mars_pack / "knowledge.yaml").read_text(encoding="utf-8")
    p = yaml.safe_load(knowledge)["plates"]["rock"]["density"]["probability"]
    line = f"probability: {p}\n"
    assert knowledge.count(line) == 1, f"the pack's density line {line!r} is not in it once"
    changed = knowledge.replace(line, f"probability: {p * 1.1:.6g}\n")
    assert yaml.safe_load(changed)["plates"]["rock"]["density"]["probability"] == pytest.approx(1.1 * p)
    (tmp / "other.knowledge.yaml").write_text(changed, encoding="utf-8")
    text = mission_text(mars_pack, "{x: 5, y: 5, heading: 0}").replace(str(mars_pack / "knowledge.yaml"),
                                                                        str(tmp / "other.knowledge.yaml"))
    return _write(tmp, text, "other-knowledge.yaml")


def test_other_settings_are_refused_after_ten_steps(onboard: tuple[Mission, Path], mars_pack: Path,
                                                     tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    mission, state_file = onboard
    init_state(mission, state_file, seed=1, budget=40, planner="fixed")
    pose = Pose(5, 5, 0)
    for _ in range(10):
        a = plan_step(mission, state_file, pose)
        observe_step(mission, state_file, pose, a, None if a.sensor is None else _reading(mission, a, pose, state_file))
        pose = __import__("geoplan.rover", fromlist=["apply_motion"]).apply_motion(pose, a.motion)
    state = load_state(state_file, mission)
    assert len(state.log) == 10
    assert state.fingerprint == fingerprint(mission, planner_settings("fixed"))  # kept through every step
    saved = json.loads(str(np.load(state_file)["meta"]))
    assert saved["fingerprint"] == state.fingerprint and saved["planner"]["name"] == "fixed"
    before = state_file.read_bytes()
    # other knowledge (one density changed)
    other = load_mission(_other_knowledge(mars_pack, tmp_path))
    with pytest.raises(StateError, match="the knowledge differs") as info:
        load_state(state_file, other)
    assert "mission differs" not in str(info.value)
    # another mission around the same knowledge: a motion costs more; another grid
    dearer = _write(tmp_path, mission_text(mars_pack, "{x: 5, y: 5, heading: 0}").replace(
        "forward: {turn: 0, advance: 1}", "forward: {turn: 0, advance: 1, cost: 0.5}"), "dearer.yaml")
    with pytest.raises(StateError, match=r"the mission differs \(its motions") as info:
        load_state(state_file, load_mission(dearer))
    assert "knowledge differs" not in str(info.value)
    bigger = _write(tmp_path, mission_text(mars_pack, "{x: 5, y: 5, heading: 0}").replace(
        "rows: 12, cols: 12", "rows: 13, cols: 12"), "bigger.yaml")
    with pytest.raises(StateError, match="its grid was 12x12 cells of 10 sub-cells, now 13x12 of 10"):
        load_state(state_file, load_mission(bigger))
    # other planner settings, on the command line: named in the message
    for args, shown in ((["--planner", "random"], "not random"), (["--planner", "greedy"], "not greedy (samples=20)"),
                        (["--option", "samples=3"], "planner 'fixed' does not take the option")):
        status, out, err = _run(capsys, ["plan", str(mission.source), "--state", str(state_file),
                                         "--pose", _pose_arg(pose), *args])
        assert status == 1 and out == "" and shown in err and "Traceback" not in err, err
        if "--planner" in args:
            assert "the planner settings differ: this state was made for planner fixed" in err
    status, _, err = _run(capsys, ["observe", str(other.source), "--state", str(state_file), "--pose",
                                   _pose_arg(pose), "--action", "forward+none"])
    assert status == 1 and "the knowledge differs" in err
    assert state_file.read_bytes() == before  # every refusal left the file alone


def test_planner_options_are_part_of_the_fingerprint(onboard: tuple[Mission, Path]) -> None:
    mission, state_file = onboard
    init_state(mission, state_file, planner="greedy", options={"samples": 3})
    with pytest.raises(StateError, match=r"made for planner greedy \(samples=3\), not greedy \(samples=4\)"):
        plan_step(mission, state_file, Pose(5, 5, 0), "greedy", options={"samples": 4})
    a = plan_step(mission, state_file, Pose(5, 5, 0), "greedy", options={"samples": 3})
    assert plan_step(mission, state_file, Pose(5, 5, 0)) == a
    # the defaults filled in: samples=20 and no option are the same settings
    init_state(mission, state_file, planner="greedy")
    assert plan_step(mission, state_file, Pose(5, 5, 0), "greedy", options={"samples": 20}).sensor is not None


def test_an_older_state_format_is_refused(onboard: tuple[Mission, Path]) -> None:
    from geoplan.state import STATE_FORMAT

    mission, state_file = onboard
    init_state(mission, state_file)
    with np.load(state_file) as data:
        arrays = {k: data[k] for k in data.files}
    meta = json.loads(str(arrays["meta"]))
    meta["format"] = 2
    meta["fingerprint"] = ""
    arrays["meta"] = np.array(json.dumps(meta))
    old = state_file.with_name("old.npz")
    np.savez_compressed(old, **arrays)
    with pytest.raises(StateError, match=f"has format 2; this version of geoplan reads format {STATE_FORMAT} only"):
        load_state(old, mission)


def _camera_reading(mission: Mission, state_file: Path, pose: Pose) -> tuple[dict[str, Any], Pose]:
    from geoplan.rover import apply_motion

    action = find_action(mission, "forward+camera")
    return observation_to_json(_reading(mission, action, pose, state_file)), apply_motion(pose, action.motion)


def _mutations(mission: Mission) -> list[tuple[str, Callable[[dict[str, Any]], None], str]]:
    def claim_500(d: dict) -> None:
        d["searched"] = [[d["searched"][0][0], d["searched"][0][1], 500]] + d["searched"][1:]

    def outside(d: dict) -> None:
        d["covered"].append([0, 0])

    def unknown_plate(d: dict) -> None:
        d["instances"].append({"plate": "boulder", "pos": d["covered"][0], "cell": [0, 0], "values": {}})

    def instance_elsewhere(d: dict) -> None:
        d["instances"].append({"plate": "rock", "pos": [0, 0], "cell": [0, 0], "values": {}})

    def bad_state(d: dict) -> None:
        inst = d["instances"][0]
        inst["values"] = {k: 9 for k in inst["values"]}

    def bad_variable(d: dict) -> None:
        d["instances"][0]["values"] = {"U": 0}

    def wrong_cell(d: dict) -> None:
        d["cell"] = [0, 0]

    def twice(d: dict) -> None:
        d["instances"].append(dict(d["instances"][0]))

    def cell_values(d: dict) -> None:
        d["cell_values"] = {"U": 0}

    return [("claims 500", claim_500, "it counts 500 new sub-cell(s) in cell (row, col)"),
            ("outside", outside, "lie outside the footprint"),
            ("plate", unknown_plate, "plate 'boulder', which the knowledge does not declare"),
            ("elsewhere", instance_elsewhere, "not among the covered sub-cells"),
            ("state", bad_state, "state 9 of"),
            ("variable", bad_variable, "reads 'U', which sensor 'camera' does not read"),
            ("cell", wrong_cell, "the rover is in"),
            ("twice", twice, "two instances of 'rock'"),
            ("cell_values", cell_values, "its cell readings go in 'cell_readings'")]


def test_observe_refuses_readings_that_do_not_fit(onboard: tuple[Mission, Path], tmp_path: Path,
                                                  capsys: pytest.CaptureFixture[str]) -> None:
    mission, state_file = onboard
    init_state(mission, state_file, seed=0)
    pose = Pose(5, 5, 0)
    good, after = _camera_reading(mission, state_file, pose)
    assert good["searched"] and good["instances"]  # the mutations below need both
    before = state_file.read_bytes()
    reading = tmp_path / "r.json"
    for label, mutate, message in _mutations(mission):
        bad = json.loads(json.dumps(good))
        mutate(bad)
        reading.write_text(json.dumps(bad), encoding="utf-8")
        status, out, err = _run(capsys, ["observe", str(mission.source), "--state", str(state_file), "--pose",
                                         _pose_arg(pose), "--action", "forward+camera", "--reading", str(reading)])
        assert status == 1 and out == "" and "Traceback" not in err, (label, err)
        assert message in err and "the state is unchanged" in err, (label, err)
        assert state_file.read_bytes() == before, label
    # the reading as taken is accepted; the same reading again claims sub-cells searched now
    reading.write_text(json.dumps(good), encoding="utf-8")
    args = ["observe", str(mission.source), "--state", str(state_file), "--pose", _pose_arg(pose), "--action",
            "forward+camera", "--reading", str(reading)]
    assert _run(capsys, args)[0] == 0
    again = state_file.read_bytes()
    # from the same pose again (turn 180 twice: back where the rover was after the first step)
    status, _, err = _run(capsys, ["observe", str(mission.source), "--state", str(state_file), "--pose",
                                   f"{after.x},{after.y},{(after.heading + 4) % 8}", "--action", "turn180+camera",
                                   "--reading", str(reading)])
    assert status == 1 and "but its covered sub-cells hold 0 of that cell not searched before" in err, err
    assert state_file.read_bytes() == again


def test_observe_checks_local_readings(onboard: tuple[Mission, Path]) -> None:
    from geoplan.sensors import Observation

    mission, state_file = onboard
    init_state(mission, state_file)
    action = find_action(mission, "left45+uv")
    good = _reading(mission, action, Pose(5, 5, 0), state_file)
    var = next(iter(good.cell_values))
    for obs, message in ((Observation("uv", good.cell, cell_values={var: 7}), f"state 7 of '{var}' does not exist"),
                         (Observation("uv", good.cell, cell_values={"L": 0}), "reads 'L', which sensor 'uv'"),
                         (Observation("uv", good.cell, searched={good.cell: 1}), "sensor 'uv' is local")):
        with pytest.raises(StateError, match=message):
            observe_step(mission, state_file, Pose(5, 5, 0), action, obs)
    assert load_state(state_file, mission).log == []
    observe_step(mission, state_file, Pose(5, 5, 0), action, good)


def test_status_summarises_and_draws(onboard: tuple[Mission, Path], tmp_path: Path,
                                     capsys: pytest.CaptureFixture[str]) -> None:
    mission, state_file = onboard
    init_state(mission, state_file, seed=5, budget=20, planner="fixed")
    src = str(mission.source)
    figure = tmp_path / "belief0.png"
    status, out, err = _run(capsys, ["status", src, "--state", str(state_file), "--figure", str(figure)])
    assert status == 1 and "give the pose with --pose" in err and not figure.exists()
    status, out, err = _run(capsys, ["status", src, "--state", str(state_file), "--figure", str(figure),
                                     "--pose", "5,5,0"])
    assert status == 0, err
    assert "0 step(s)" in out and "planner fixed, seed 5" in out and figure.read_bytes()[:4] == b"\x89PNG"
    pose = Pose(5, 5, 0)
    from geoplan.rover import apply_motion

    for _ in range(4):
        a = plan_step(mission, state_file, pose)
        observe_step(mission, state_file, pose, a, None if a.sensor is None else _reading(mission, a, pose, state_file))
        pose = apply_motion(pose, a.motion)
    before = state_file.read_bytes()
    status, out, err = _run(capsys, ["status", src, "--state", str(state_file), "--json"])
    info = json.loads(out)
    state = load_state(state_file, mission)
    assert info["steps"] == 4 and info["planner"] == {"name": "fixed", "options": {}} and info["seed"] == 5
    assert info["fingerprint"] == state.fingerprint
    assert info["information_gain"] == pytest.approx(state.initial_entropy - state.belief.entropy(), abs=1e-8)
    assert info["budget_left"] == pytest.approx(state.budget)
    figure = tmp_path / "belief4.png"
    status, out, err = _run(capsys, ["status", src, "--state", str(state_file), "--figure", str(figure)])
    assert status == 0 and f"wrote {figure}" in out, err
    assert figure.stat().st_size > 10_000 and sorted(p.name for p in tmp_path.glob("*.png")) == [
        "belief0.png", "belief4.png"]
    status, _, err = _run(capsys, ["status", src, "--state", str(state_file), "--figure", str(figure)])
    assert status == 1 and "--force" in err
    assert state_file.read_bytes() == before
