"""Footprint sensors that read cell variables (docs/model.md section 10.4) and versioned
state files."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from geoplan.mission import load_mission
from geoplan.onboard import init_state
from geoplan.rover import Pose
from geoplan.sensors import RoverMap, observe_belief, observe_world, read_cells
from geoplan.simulate import run_mission
from geoplan.state import STATE_FORMAT, StateError, load_state
from geoplan.world import generate_world
from knowledge.inference import new_belief

KNOWLEDGE = """\
geoplan: 1
domain: {name: cover, version: "1"}
variables:
  C: {role: target, states: [forest, crop, water, urban], prior: [0.3, 0.3, 0.2, 0.2]}
  G:
    states: [low, mid, high]
    parents: [C]
    kernel: {parent: C, sigma: 0.8, radius: 1}
    cpt:
      forest: [0.1, 0.2, 0.7]
      crop: [0.2, 0.6, 0.2]
      water: [0.8, 0.15, 0.05]
      urban: [0.6, 0.3, 0.1]
sensors:
  nadir:
    readings:
      Y:
        measures: G
        cpt:
          low: [0.7, 0.2, 0.1]
          mid: [0.2, 0.6, 0.2]
          high: [0.1, 0.2, 0.7]
"""

MISSION = """\
geoplan-mission: 1
name: cover-test
knowledge: knowledge.yaml
grid: {rows: 5, cols: 5, subgrid: 4}
rover:
  start: {x: 1, y: 2, heading: 0}
  motions:
    forward: {turn: 0, advance: 1}
    left90: {turn: 2}
    right90: {turn: -2}
sensors:
  nadir:
    reads: nadir
    kind: footprint
    cost: 1
    footprint: {along: 8, across: 8, offset: -2}
    cell_coverage: COVERAGE
budget: 6
"""


@pytest.fixture()
def pack(tmp_path: Path):
    def make(coverage: str = "fraction>=0.5") -> Path:
        (tmp_path / "knowledge.yaml").write_text(KNOWLEDGE)
        (tmp_path / "mission.yaml").write_text(MISSION.replace("COVERAGE", coverage))
        return tmp_path
    return make


def test_a_footprint_reads_every_cell_it_covers_enough(pack) -> None:
    mission = load_mission(pack())
    spec = mission.sensors["nadir"]
    world = generate_world(mission.model, 5, 5, 4, np.random.default_rng(0))
    rmap = RoverMap(5, 5, 4)
    obs = observe_world(world, spec, Pose(1, 2, 0), rmap, np.random.default_rng(1))
    cells = sorted({c for c, _, _ in obs.cell_readings})
    assert cells and all(v == "Y" for _, v, _ in obs.cell_readings)
    assert obs.covered is not None
    assert cells == read_cells(spec, obs.covered, 4, 5)
    # a stricter rule reads fewer cells, a looser one more
    strict = load_mission(pack("fraction>=1")).sensors["nadir"]
    loose = load_mission(pack("any")).sensors["nadir"]
    assert len(read_cells(strict, obs.covered, 4, 5)) <= len(cells) <= len(read_cells(loose, obs.covered, 4, 5))


def test_cell_readings_inform_the_belief_and_the_planners(pack) -> None:
    mission = load_mission(pack())
    belief = new_belief(mission.model, 5, 5)
    h0 = belief.entropy()
    obs, dh = observe_belief(belief, RoverMap(5, 5, 4), mission.sensors["nadir"], Pose(1, 2, 0),
                             np.random.default_rng(2))
    assert obs.cell_readings and abs(dh) > 1e-6 and abs(belief.entropy() - h0 - dh) < 1e-9
    result = run_mission(mission, "greedy", seed=4)
    assert abs(result.log["final"]["information_gain"]) > 1e-3  # the readings moved the belief
    assert all(s["observation"].get("cells_read", 0) > 0 for s in result.log["steps"])


def test_state_files_carry_a_format_version(pack, tmp_path: Path) -> None:
    mission = load_mission(pack())
    path = tmp_path / "rover.npz"
    init_state(mission, path, seed=1)
    assert load_state(path, mission).budget == mission.budget
    with np.load(path) as data:
        arrays = {k: data[k] for k in data.files}
    meta = json.loads(str(arrays["meta"]))
    assert meta["format"] == STATE_FORMAT
    meta["format"] = STATE_FORMAT - 1
    arrays["meta"] = np.array(json.dumps(meta))
    old = tmp_path / "old.npz"
    np.savez(old, **arrays)
    with pytest.raises(StateError, match="format"):
        load_state(old, mission)


def test_status_summarises_a_state(pack, tmp_path: Path, capsys) -> None:
    from geoplan.cli import main

    folder = pack()
    path = tmp_path / "rover.npz"
    assert main(["init", str(folder), "--state", str(path), "--seed", "1"]) == 0
    capsys.readouterr()
    assert main(["status", str(folder), "--state", str(path), "--json"]) == 0
    info = json.loads(capsys.readouterr().out)
    mission = load_mission(folder)
    assert info["steps"] == 0 and info["budget_left"] == mission.budget and info["targets"] == ["C"]
    assert info["information_gain"] == 0.0 and info["instances"] == {}
    assert main(["status", str(folder), "--state", str(path)]) == 0
    assert "0 step(s)" in capsys.readouterr().out
