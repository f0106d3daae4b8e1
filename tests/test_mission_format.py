"""The mission format as a first-class format: its JSON Schema, its reference
(docs/mission-format.md) and the loader agree; motions may cost budget, and the mission
loop, the planners and the on-board loop charge it; `cell_coverage` is parsed and checked."""

from __future__ import annotations

import json
import re
import tomllib
from pathlib import Path
from typing import Any, Iterator

import jsonschema
import numpy as np
import pytest
import yaml

from geoplan.mission import checker as mission_checker, sensor_checks
from geoplan.cli import main
from geoplan.mission import (is_mission_file, load_mission, parse_cell_coverage, validate_mission)
from geoplan.planners import MissionState, _rollout
from geoplan.planners.check import check_planner
from geoplan.rover import Action, Motion, Pose, action_mask
from geoplan.schema import MISSION_SCHEMA_ID, load_mission_schema, mission_schema_path
from geoplan.simulate import run_mission
from knowledge.inference import Belief

REPO = Path(__file__).resolve().parent.parent
DOC = REPO / "docs" / "mission-format.md"
CORPUS = Path(__file__).parent / "missions_malformed"


@pytest.fixture(scope="module")
def validator() -> jsonschema.Draft202012Validator:
    return jsonschema.Draft202012Validator(load_mission_schema())


def subschemas(node: Any, where: str = "#") -> Iterator[tuple[str, dict[str, Any]]]:
    if isinstance(node, dict):
        yield where, node
        for key, value in node.items():
            yield from subschemas(value, f"{where}/{key}")
    elif isinstance(node, list):
        for i, value in enumerate(node):
            yield from subschemas(value, f"{where}/{i}")


def yaml_blocks(path: Path) -> list[str]:
    cur: list[str]
    blocks, cur, inside = [], [], False
    for line in path.read_text(encoding="utf-8").splitlines():
        if not inside and line.strip() == "```yaml":
            inside, cur = True, []
        elif inside and line.strip() == "```":
            blocks.append("\n".join(cur) + "\n")
            inside = False
        elif inside:
            cur.append(line)
    return blocks


# -- the schema ------------------------------------------------------------------------
def test_schema_is_valid_and_describes_every_property() -> None:
    schema = load_mission_schema()
    jsonschema.Draft202012Validator.check_schema(schema)
    assert schema["$id"] == MISSION_SCHEMA_ID
    missing = [f"{where}/properties/{name}" for where, node in subschemas(schema)
               if isinstance(node.get("properties"), dict) and where.rsplit("/", 1)[-1] not in ("if", "then")
               for name, sub in node["properties"].items() if "description" not in sub]
    assert missing == []
    open_objects = [where for where, node in subschemas(schema)
                    if isinstance(node.get("properties"), dict) and "additionalProperties" not in node
                    and where.rsplit("/", 1)[-1] not in ("if", "then")]
    assert open_objects == []


def test_schema_keys_are_the_loaders_keys() -> None:
    schema = load_mission_schema()
    assert set(schema["properties"]) == set(mission_checker.TOP_KEYS)
    assert set(schema["$defs"]["motion"]["properties"]) == set(mission_checker.MOTION_KEYS)
    assert set(schema["$defs"]["sensor"]["properties"]) == set(sensor_checks.SENSOR_KEYS)
    assert set(schema["$defs"]["sensor"]["properties"]["kind"]["enum"]) == {"footprint", "local"}


def test_schema_ships_with_the_package() -> None:
    import geoplan.schema

    path = mission_schema_path()
    assert path.is_file() and path.parent == Path(geoplan.schema.__file__).parent
    pyproject = tomllib.loads((REPO / "pyproject.toml").read_text(encoding="utf-8"))
    assert "geoplan.schema" in pyproject["tool"]["setuptools"]["packages"]
    assert any(path.match(p) for p in pyproject["tool"]["setuptools"]["package-data"]["geoplan.schema"])


def test_mars_mission_passes_the_schema(validator: jsonschema.Draft202012Validator, mars_pack: Path) -> None:
    data = yaml.safe_load((mars_pack / "mission.yaml").read_text(encoding="utf-8"))
    assert list(validator.iter_errors(data)) == []
    first = (mars_pack / "mission.yaml").read_text(encoding="utf-8").splitlines()[0]
    assert first.endswith("$schema=../../geoplan/schema/mission.schema.json")
    assert (mars_pack / first.split("$schema=")[1]).resolve() == mission_schema_path().resolve()


def test_warned_corpus_files_pass_the_schema(validator: jsonschema.Draft202012Validator) -> None:
    """The loader accepts them (with warnings), so the schema must accept them too."""
    warned = [p for p in sorted(CORPUS.glob("*.yaml")) if "# expect:" not in p.read_text(encoding="utf-8")]
    assert len(warned) >= 4
    for p in warned:
        load_mission(p)
        assert list(validator.iter_errors(yaml.safe_load(p.read_text(encoding="utf-8")))) == [], p.name


@pytest.mark.parametrize("name, path_words", [
    ("unknown_top_key.yaml", "budjet"), ("footprint_zero_along.yaml", "along"),
    ("motion_cost_negative.yaml", "cost"), ("cell_coverage_unknown.yaml", "cell_coverage"),
    ("start_heading_9.yaml", "heading"), ("unknown_kind.yaml", "kind"),
])
def test_schema_rejects_structural_mistakes(validator: jsonschema.Draft202012Validator, name: str,
                                            path_words: str) -> None:
    data = yaml.safe_load((CORPUS / name).read_text(encoding="utf-8"))
    errs = list(validator.iter_errors(data))
    assert errs, name
    assert any(path_words in (e.json_path + e.message) for e in errs), [e.message for e in errs]


def test_geoplan_schema_mission(capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["schema", "--mission"]) == 0
    assert json.loads(capsys.readouterr().out) == load_mission_schema()
    assert main(["schema", "--mission", "--path"]) == 0
    assert Path(capsys.readouterr().out.strip()).resolve() == mission_schema_path().resolve()


# -- the reference ---------------------------------------------------------------------
def test_the_reference_names_every_key_of_the_schema() -> None:
    text = DOC.read_text(encoding="utf-8")
    keys: set[str] = set()
    for _, node in subschemas(load_mission_schema()):
        if isinstance(node.get("properties"), dict):
            keys.update(node["properties"])
    assert len(keys) >= 25
    missing = sorted(k for k in keys if f"`{k}`" not in text)
    assert missing == []


def _knowledge_with_density(tmp_path: Path) -> Path:
    text = (CORPUS / "knowledge" / "no_density.yaml").read_text(encoding="utf-8")
    text = text.replace("    inside: cell\n", "    inside: cell\n    density: {probability: 0.05}\n")
    (tmp_path / "knowledge.yaml").write_text(text, encoding="utf-8")
    return tmp_path / "knowledge.yaml"


def test_the_complete_example_loads_runs_and_passes_the_schema(
        tmp_path: Path, validator: jsonschema.Draft202012Validator) -> None:
    blocks = [b for b in yaml_blocks(DOC) if b.startswith("geoplan-mission:")]
    assert len(blocks) == 1
    _knowledge_with_density(tmp_path)
    path = tmp_path / "mission.yaml"
    path.write_text(blocks[0], encoding="utf-8")
    assert list(validator.iter_errors(yaml.safe_load(blocks[0]))) == []
    m = load_mission(path)
    assert m.warnings == []
    assert [(mo.name, mo.cost) for mo in m.motions] == [("forward", 0.5), ("left90", 0.0), ("right90", 0.0)]
    assert m.sensors["camera"].detection == 0.9 and m.sensors["probe"].kind == "local"
    result = run_mission(m.with_budget(8), "random", seed=3)
    steps = result.log["steps"]
    assert steps and result.log["final"]["budget_spent"] <= 8
    for s in steps:
        motion, sensor = s["action"].split("+")
        assert s["cost"] == (0.5 if motion == "forward" else 0.0) + {"camera": 1.0, "probe": 4.0}[sensor]
    assert result.log["final"]["budget_spent"] == pytest.approx(sum(s["cost"] for s in steps))


# -- motions that cost budget ----------------------------------------------------------
def _travel_mission(mars_pack: Path, tmp_path: Path, uv_cost: str = "8", forward: str = "2",
                    fixed: str = "") -> Path:
    path = tmp_path / "travel.yaml"
    path.write_text(f"""\
geoplan-mission: 1
name: travel
knowledge: {mars_pack / 'knowledge.yaml'}
grid: {{rows: 6, cols: 6, subgrid: 4}}
rover:
  start: {{x: 2, y: 2, heading: 0}}
  motions:
    forward: {{advance: 1, cost: {forward}}}
    left90: {{turn: 2, cost: 0.5}}
sensors:
  camera: {{reads: camera, kind: footprint, cost: 1, footprint: {{along: 8, across: 6, offset: 2}}}}
  uv: {{reads: uv, kind: local, cost: {uv_cost}}}
budget: 12
{fixed}""", encoding="utf-8")
    return path


def test_a_motion_cost_is_part_of_the_action_cost(mars_pack: Path, tmp_path: Path) -> None:
    m = load_mission(_travel_mission(mars_pack, tmp_path))
    by = {a.name: a for a in m.actions}
    assert m.cost(by["forward+camera"]) == 3.0 and m.cost(by["left90+uv"]) == 8.5
    pose = Pose(2, 2, 0)
    # 2.9 affords left90+camera (1.5) but not forward+camera (3)
    mask = action_mask(pose, m.actions, m.rows, m.cols, 2.9, m.costs, m.obstacles)
    assert dict(zip([a.name for a in m.actions], mask.tolist())) == {
        "forward+camera": False, "forward+uv": False, "left90+camera": True, "left90+uv": False}
    assert action_mask(pose, [by["forward+camera"]], m.rows, m.cols, 3.0, m.costs)[0]
    # a free sensor is fine when every motion pays
    free_uv = load_mission(_travel_mission(mars_pack, tmp_path, uv_cost="0"))
    assert free_uv.cost(Action(free_uv.motions[1], "uv")) == 0.5


@pytest.mark.parametrize("planner, options", [
    ("random", {}), ("greedy", {"samples": 2}), ("mcts", {"iterations": 8}), ("fixed", {})])
def test_planners_pay_for_travel_and_never_overspend(mars_pack: Path, tmp_path: Path, planner: str,
                                                     options: dict[str, Any]) -> None:
    fixed = "fixed:\n  motions:\n    stay: {turn: 0}\n  pattern:\n    - [stay, camera]\n    - [forward, none]\n"
    m = load_mission(_travel_mission(mars_pack, tmp_path, fixed=fixed))
    check_planner(planner, m, budget=9.0, seeds=(0,), options=options)
    result = run_mission(m.with_budget(9.0), planner, seed=0, options=options)
    costs = [s["cost"] for s in result.log["steps"]]
    assert sum(costs) <= 9.0 + 1e-9
    moved = [s for s in result.log["steps"] if s["action"].startswith("forward")]
    assert all(s["cost"] >= 2.0 for s in moved)
    if planner == "fixed":
        assert [s["action"] for s in result.log["steps"]][:2] == ["stay+camera", "forward+none"]
        assert costs[:2] == [1.0, 2.0]


def test_the_compiled_rollout_leaves_travel_costs_to_the_python_rollout(mars_pack: Path, tmp_path: Path) -> None:
    travel = load_mission(_travel_mission(mars_pack, tmp_path))
    mars = load_mission(mars_pack)
    assert not _rollout.supported(travel, Belief(travel.model, travel.rows, travel.cols))
    assert _rollout.supported(mars, Belief(mars.model, 4, 4))


def test_the_onboard_loop_charges_the_motion(mars_pack: Path, tmp_path: Path) -> None:
    path = _travel_mission(mars_pack, tmp_path)
    state = tmp_path / "rover.npz"
    assert main(["init", str(path), "--state", str(state), "--seed", "1"]) == 0
    reading = tmp_path / "uv.json"
    reading.write_text(json.dumps({"sensor": "uv", "cell": [2, 3], "searched": [], "covered": [],
                                   "instances": [], "cell_values": {"U": 1}}), encoding="utf-8")
    assert main(["observe", str(path), "--state", str(state), "--pose", "2,2,0", "--action", "forward+uv",
                 "--reading", str(reading)]) == 0
    from geoplan.state import load_state

    st = load_state(state, load_mission(path))
    assert st.budget == pytest.approx(12 - 2 - 8)


# -- recognising a mission file --------------------------------------------------------
def test_a_mission_file_is_recognised_by_its_format_key(tmp_path: Path, mars_pack: Path) -> None:
    assert is_mission_file(mars_pack / "mission.yaml")
    assert not is_mission_file(mars_pack / "knowledge.yaml")
    odd = tmp_path / "survey.yaml"
    odd.write_text("# a mission\ngeoplan-mission: 1\n", encoding="utf-8")
    assert is_mission_file(odd)
    named = tmp_path / "mission.yaml"
    named.write_text("grid: {rows: 2\n", encoding="utf-8")  # broken, but named like one
    assert is_mission_file(named)
    assert not is_mission_file(tmp_path / "absent.yaml")


def test_validate_a_pack_checks_both_files(mars_pack: Path, tmp_path: Path,
                                           capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["validate", str(mars_pack)]) == 0
    out = capsys.readouterr().out
    assert f"{mars_pack / 'knowledge.yaml'}: valid" in out and f"{mars_pack / 'mission.yaml'}: valid" in out
    pack = tmp_path / "pack"
    pack.mkdir()
    (pack / "knowledge.yaml").write_text((mars_pack / "knowledge.yaml").read_text(encoding="utf-8"),
                                         encoding="utf-8")
    (pack / "mission.yaml").write_text((mars_pack / "mission.yaml").read_text(encoding="utf-8")
                                       .replace("budget: 100", "budget: 0.5"), encoding="utf-8")
    assert main(["validate", str(pack)]) == 1
    err = capsys.readouterr().err
    assert f"{pack / 'mission.yaml'}:" in err and "budget 0.5 affords no action" in err


def test_validate_mission_lists_knowledge_errors_after_its_own(mars_pack: Path, tmp_path: Path) -> None:
    (tmp_path / "knowledge.yaml").write_text((mars_pack / "knowledge.yaml").read_text(encoding="utf-8")
                                             .replace("prior: {desert: 0.34", "prior: {desert: 0.5"), encoding="utf-8")
    text = (mars_pack / "mission.yaml").read_text(encoding="utf-8").replace("subgrid: 20", "subgrid: 0")
    (tmp_path / "mission.yaml").write_text(text, encoding="utf-8")
    diags = validate_mission(tmp_path)
    paths = [d.path for d in diags]
    assert paths[0] == str(tmp_path / "mission.yaml") and paths[-1] == str(tmp_path / "knowledge.yaml")
    assert any("subgrid is 0" in d.message for d in diags)


def test_simulate_prints_the_warnings(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    entry = CORPUS / "warn_regions_larger_than_grid.yaml"
    assert main(["simulate", str(entry), "--planner", "random", "--budget", "3", "-q",
                 "-o", str(tmp_path / "out")]) == 0
    err = capsys.readouterr().err
    assert f"{entry}:" in err and "warning: truth regions" in err
    assert (tmp_path / "out" / "mission.json").exists()


# -- cell_coverage -----------------------------------------------------------------------
@pytest.mark.parametrize("text, rule", [
    ("any", ("any", 0.0)), ("centre", ("centre", 0.0)), ("fraction>=0.5", ("fraction", 0.5)),
    ("fraction >= 1", ("fraction", 1.0)), ("fraction>=.25", ("fraction", 0.25)),
    ("fraction>=0", None), ("fraction>=1.01", None), ("center", None), ("most", None), ("", None),
])
def test_parse_cell_coverage(text: str, rule: tuple[str, float] | None) -> None:
    assert parse_cell_coverage(text) == rule


def test_a_footprint_sensor_reading_a_cell_variable_keeps_its_rule(mars_pack: Path, tmp_path: Path) -> None:
    text = re.sub(r"  uv:\n    reads: uv\n    kind: local[^\n]*\n", "  uv:\n    reads: uv\n    kind: footprint\n"
                  "    footprint: {along: 40, across: 40}\n    cell_coverage: fraction >= 0.5\n",
                  (mars_pack / "mission.yaml").read_text(encoding="utf-8").replace(
                      "knowledge: knowledge.yaml", f"knowledge: {mars_pack / 'knowledge.yaml'}"))
    assert "cell_coverage" in text
    path = tmp_path / "m.yaml"
    path.write_text(text, encoding="utf-8")
    m = load_mission(path)
    assert m.sensors["uv"].cell_coverage == "fraction>=0.5" and m.sensors["uv"].kind == "footprint"
    assert m.sensors["camera"].cell_coverage is None
    # the format is ahead of the simulation, and the loader says so
    assert m.warnings == []  # footprint sensors read cell variables (docs/model.md section 10.4)
    schema = jsonschema.Draft202012Validator(load_mission_schema())
    assert list(schema.iter_errors(yaml.safe_load(text))) == []


def test_the_mars_mission_is_unchanged_by_the_new_keys(mars_pack: Path) -> None:
    m = load_mission(mars_pack)
    assert all(mo.cost == 0.0 for mo in m.motions) and m.warnings == []
    assert [m.cost(a) for a in m.fixed_pattern] == [1.0, 1.0, 1.0, 8.0, 0.0]
    assert sorted({m.cost(a) for a in m.actions}) == [1.0, 8.0]
    assert np.isclose(sum(m.cost(a) for a in m.fixed_pattern), 11.0)
    assert Motion("forward", 0, 1) == m.motions[0]


def test_the_fixed_pattern_ends_when_none_of_its_paying_steps_is_affordable(mars_pack: Path, tmp_path: Path) -> None:
    """The cycle pays (uv 8), so the file is valid; once 8 is out of reach only the free
    [forward, none] step is left, and the mission ends instead of moving for ever (a camera
    reading, which the pattern never takes, is still affordable): here at once after the
    first UV reading."""
    fixed = "fixed:\n  motions:\n    stay: {turn: 0}\n  pattern:\n    - [stay, uv]\n    - [forward, none]\n"
    m = load_mission(_travel_mission(mars_pack, tmp_path, forward="0", fixed=fixed))
    result = run_mission(m.with_budget(12.0), "fixed", seed=0)
    assert [s["action"] for s in result.log["steps"]] == ["stay+uv"]
    assert result.log["final"]["budget_spent"] == 8.0
    state = MissionState(m, result.path[-1], 4.0, result.belief, result.rmap)
    assert state.mask().any()  # the planners' camera actions are still affordable
    check_planner("fixed", m, budget=12.0, seeds=(0,))


def test_a_knowledge_file_given_as_a_mission_gets_one_clear_error(mars_pack: Path,
                                                                capsys: pytest.CaptureFixture[str]) -> None:
    diags = validate_mission(mars_pack / "knowledge.yaml")
    assert len(diags) == 1
    assert "this is a knowledge file" in diags[0].message and "geoplan-mission: 1" in diags[0].hint
    assert diags[0].line > 0
    assert main(["init", str(mars_pack / "knowledge.yaml"), "--state", "unused.npz"]) == 1
    err = capsys.readouterr().err
    assert err.count("error:") == 1 and "not a mission file" in err
