"""Mission files: the Mars mission loads as written, and every file in
``tests/missions_malformed/`` is rejected (or warned about) with the diagnostics its header
announces.

A header line ``# expect: LINE | key words | more key words`` means: one of the
diagnostics is on line LINE and contains every key word (case-insensitive, in the message or
its hint), as in the knowledge corpus ``tests/malformed/``.  A file whose header has only
``# warn: LINE | key words`` lines is valid: it loads, and the warning is on that line.
"""

from __future__ import annotations

import re
from pathlib import Path

import numpy as np
import pytest
import yaml

from geoplan.cli import main
from geoplan.mission import Mission, load_mission, resolve_mission_path
from geoplan.rover import Motion, Pose
from knowledge import KnowledgeError

CORPUS = Path(__file__).parent / "missions_malformed"
_EXPECT = re.compile(r"^#\s*expect:\s*(\d+)\s*\|(.*)$")
_WARN = re.compile(r"^#\s*warn:\s*(\d+)\s*\|(.*)$")

KNOWN: dict[str, pytest.MarkDecorator] = {}


def expectations(entry: Path, pattern: re.Pattern[str] = _EXPECT) -> list[tuple[int, list[str]]]:
    out = []
    for line in entry.read_text(encoding="utf-8").splitlines():
        m = pattern.match(line)
        if m:
            out.append((int(m.group(1)), [w.strip() for w in m.group(2).split("|") if w.strip()]))
    return out


ALL = sorted(CORPUS.glob("*.yaml"))
ENTRIES = [e for e in ALL if expectations(e)]
WARNED = [e for e in ALL if not expectations(e)]


def _params(known: dict[str, pytest.MarkDecorator]) -> list:
    return [pytest.param(e, id=e.name, marks=[known[e.name]] if e.name in known else []) for e in ENTRIES]


def _matches(d, line: int, words: list[str]) -> bool:
    text = f"{d.message}\n{d.hint}".lower()
    return d.line == line and all(w.lower() in text for w in words)


def test_corpus_is_complete() -> None:
    assert len(ENTRIES) >= 30 and len(WARNED) >= 4
    for entry in WARNED:
        assert expectations(entry, _WARN), f"{entry.name} states no expectation"


@pytest.mark.parametrize("entry", _params(KNOWN))
def test_malformed_mission_is_rejected(entry: Path) -> None:
    with pytest.raises(KnowledgeError) as info:
        load_mission(entry)
    diags = info.value.diagnostics
    assert diags
    for line, words in expectations(entry):
        assert any(_matches(d, line, words) for d in diags), (
            f"no diagnostic on line {line} containing {words}; got:\n{info.value}")


@pytest.mark.parametrize("entry", ENTRIES, ids=[e.name for e in ENTRIES])
def test_diagnostics_are_well_formed(entry: Path) -> None:
    with pytest.raises(KnowledgeError) as info:
        load_mission(entry)
    for d in info.value.diagnostics:
        assert d.severity == "error"
        assert d.path == str(entry)
        assert d.line > 0 and d.column > 0
        assert str(d).splitlines()[0].startswith(f"{entry}:{d.line}:{d.column}: error: ")
        assert d.message and not d.message.endswith(".")
    lines = [(d.line, d.column) for d in info.value.diagnostics]
    assert lines == sorted(lines)


@pytest.mark.parametrize("entry", ENTRIES, ids=[e.name for e in ENTRIES])
def test_simulate_on_a_bad_mission_exits_1_without_traceback(entry: Path, tmp_path: Path,
                                                             capsys: pytest.CaptureFixture[str]) -> None:
    status = main(["simulate", str(entry), "--planner", "random", "-o", str(tmp_path / "out"), "-q"])
    err = capsys.readouterr().err
    assert status == 1, err
    assert "Traceback" not in err and "internal error" not in err
    _, words = expectations(entry)[0]
    located = [ln for ln in err.splitlines() if re.match(rf"^{re.escape(str(entry))}:\d+:\d+: error: ", ln)]
    assert located, err
    assert all(w.lower() in err.lower() for w in words)
    assert not (tmp_path / "out" / "mission.json").exists()


def test_three_errors_are_reported_in_one_run() -> None:
    with pytest.raises(KnowledgeError) as info:
        load_mission(CORPUS / "three_errors.yaml")
    assert len(info.value.diagnostics) == 3


# -- the Mars mission as written -------------------------------------------------------
def test_mars_mission_loads_as_written(mars_pack: Path) -> None:
    raw = yaml.safe_load((mars_pack / "mission.yaml").read_text(encoding="utf-8"))
    m = load_mission(mars_pack)
    assert isinstance(m, Mission)
    assert m.name == raw["name"] == "mars-simulation"
    assert (m.rows, m.cols, m.subgrid) == (raw["grid"]["rows"], raw["grid"]["cols"], raw["grid"]["subgrid"])
    assert m.regions == (raw["truth"]["regions"]["rows"], raw["truth"]["regions"]["cols"])
    assert m.start is None  # 'random'
    assert m.budget == raw["budget"] == 100
    assert [(mo.name, mo.turn, mo.advance) for mo in m.motions] == [
        (name, spec.get("turn", 0), spec.get("advance", 0)) for name, spec in raw["rover"]["motions"].items()]
    for name, spec in raw["sensors"].items():
        s = m.sensors[name]
        assert (s.reads, s.kind, s.cost) == (spec["reads"], spec["kind"], spec["cost"])
    cam = m.sensors["camera"]
    assert cam.footprint is not None
    assert (cam.footprint.along, cam.footprint.across, cam.footprint.offset) == (50, 40, 10)
    assert (cam.detection, cam.false_detection) == (1.0, 0.0)
    assert [a.name for a in m.fixed_pattern] == [f"{mo}+{s}" for mo, s in raw["fixed"]["pattern"]]
    assert m.fixed_pattern[1].motion == Motion("left90", 2, 0)
    assert m.fixed_pattern[2].motion == Motion("turn180", 4, 0)
    assert m.fixed_pattern[4].sensor is None
    assert m.obstacles is None
    assert m.model.name == "mars" and m.model.targets == ["L"]
    assert m.source == str(mars_pack / "mission.yaml")
    assert resolve_mission_path(mars_pack) == mars_pack / "mission.yaml"


def test_costs_and_cost_of_an_action(mars_pack: Path) -> None:
    m = load_mission(mars_pack)
    assert m.costs == {"camera": 1.0, "uv": 8.0}
    by_name = {a.name: a for a in m.actions}
    assert m.cost(by_name["left45+uv"]) == 8.0 and m.cost(by_name["forward+camera"]) == 1.0
    assert m.cost(m.fixed_pattern[4]) == 0.0
    assert m.with_budget(12).budget == 12.0 and m.budget == 100.0


def _mission_text(mars_pack: Path, extra: str = "", start: str = "{x: 3, y: 5, heading: 6}") -> str:
    return f"""\
geoplan-mission: 1
name: small
knowledge: {mars_pack / 'knowledge.yaml'}
grid: {{rows: 6, cols: 8, subgrid: 2}}
rover:
  start: {start}
  motions:
    forward: {{advance: 1}}
sensors:
  uv: {{reads: uv, kind: local, cost: 8}}
budget: 16
{extra}"""


def test_explicit_start_obstacles_and_defaults(mars_pack: Path, tmp_path: Path) -> None:
    path = tmp_path / "m.yaml"
    path.write_text(_mission_text(mars_pack, "obstacles: [[7, 0], [2, 5]]\n"), encoding="utf-8")
    m = load_mission(path)
    assert m.start == Pose(3, 5, 6)
    assert m.regions is None and m.fixed_pattern == [] and m.name == "small"
    assert m.motions == [Motion("forward", 0, 1)]
    assert m.obstacles is not None and m.obstacles.shape == (6, 8)
    expected = np.zeros((6, 8), dtype=bool)
    expected[0, 7] = expected[5, 2] = True  # [x, y] -> row y, column x
    assert (m.obstacles == expected).all()


def test_mission_folder_without_mission_yaml(tmp_path: Path) -> None:
    with pytest.raises(KnowledgeError, match="no mission.yaml"):
        load_mission(tmp_path)


def test_mission_file_that_is_not_a_mapping(tmp_path: Path) -> None:
    path = tmp_path / "m.yaml"
    path.write_text("- forward\n- uv\n", encoding="utf-8")
    with pytest.raises(KnowledgeError) as info:
        load_mission(path)
    assert any(d.line == 1 and "must be a mapping" in d.message for d in info.value.diagnostics)


def test_a_broken_knowledge_file_is_reported_with_its_own_path(mars_pack: Path, tmp_path: Path) -> None:
    broken = tmp_path / "knowledge.yaml"
    broken.write_text((mars_pack / "knowledge.yaml").read_text(encoding="utf-8").replace(
        "prior: {desert: 0.34, riverbed: 0.33, crater: 0.33}", "prior: {desert: 0.5, riverbed: 0.33, crater: 0.33}"),
        encoding="utf-8")
    mission = tmp_path / "m.yaml"
    mission.write_text(_mission_text(mars_pack).replace(str(mars_pack / "knowledge.yaml"), "knowledge.yaml"),
                       encoding="utf-8")
    with pytest.raises(KnowledgeError) as info:
        load_mission(mission)
    assert any(d.path == str(broken) and "sum" in d.message.lower() for d in info.value.diagnostics), info.value


def test_yaml_syntax_error_is_a_knowledge_error(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    path = tmp_path / "m.yaml"
    path.write_text("geoplan-mission: 1\ngrid: {rows: 4\n", encoding="utf-8")
    with pytest.raises(KnowledgeError):
        load_mission(path)
    assert main(["simulate", str(path), "-o", str(tmp_path / "o"), "-q"]) == 1
    assert "Traceback" not in capsys.readouterr().err


# -- the corpus of warnings: the mission loads, and says what it will not do -----------
@pytest.mark.parametrize("entry", WARNED, ids=[e.name for e in WARNED])
def test_warned_mission_loads_with_its_warnings(entry: Path) -> None:
    mission = load_mission(entry)
    assert mission.warnings and all(w.severity == "warning" for w in mission.warnings)
    for line, words in expectations(entry, _WARN):
        assert any(_matches(d, line, words) for d in mission.warnings), (
            f"no warning on line {line} containing {words}; got:\n" + "\n".join(map(str, mission.warnings)))
    for w in mission.warnings:
        assert str(w).startswith(f"{entry}:{w.line}:{w.column}: warning: ") and w.line > 0 and w.column > 0


@pytest.mark.parametrize("entry", ALL, ids=[e.name for e in ALL])
def test_geoplan_validate_recognises_the_mission_file(entry: Path, capsys: pytest.CaptureFixture[str]) -> None:
    status = main(["validate", str(entry)])
    out, err = capsys.readouterr()
    assert "Traceback" not in err and "internal error" not in err
    # diagnostics of the mission itself, never the knowledge checker's complaints about mission keys
    assert "unknown top-level key" not in err and "lacks the required key 'variables'" not in err
    want = expectations(entry) or expectations(entry, _WARN)
    severity = "error" if expectations(entry) else "warning"
    for line, words in want:
        located = [ln for ln in err.splitlines() if ln.startswith(f"{entry}:{line}:") and f": {severity}: " in ln]
        assert located, err
    assert status == (1 if severity == "error" else 0), err
    if severity == "warning":
        assert f"{entry}: valid" in out
