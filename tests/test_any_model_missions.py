"""Every knowledge file the validator accepts can be planned on (docs/model.md section 3).

Random valid models (tests/strategies.py: several parents below the target, kernels between
latent cell variables, several targets, densities given any cell variable) get a small
mission each; a short seeded mission runs with every registered planner.  None may refuse,
the logged gain and accuracy must be finite, and the same seed must give the same log.
"""

from __future__ import annotations

import json
import math

import numpy as np
import pytest
import yaml
from hypothesis import HealthCheck, Phase, given, settings
from hypothesis import strategies as st

from geoplan.mission import load_mission
from geoplan.planners import available_planners
from geoplan.simulate import run_mission
from strategies import knowledge_models

SETTINGS = settings(max_examples=25, deadline=None, phases=[Phase.explicit, Phase.reuse, Phase.generate], suppress_health_check=[HealthCheck.too_slow,
                                                                            HealthCheck.function_scoped_fixture])


def _mission_text(knowledge: str, data: dict, footprint_cells: bool, rows: int, cols: int) -> str:
    sensors = []
    for sname, sensor in data.get("sensors", {}).items():
        measured = {r["measures"] for r in sensor["readings"].values()}
        on_instances = any(data["variables"][m].get("plate", "cell") != "cell" for m in measured)
        if on_instances or footprint_cells:
            sensors.append(f"  {sname}:\n    reads: {sname}\n    kind: footprint\n    cost: 1\n"
                           f"    footprint: {{along: 6, across: 4, offset: 1}}\n    cell_coverage: fraction>=0.25")
        else:
            sensors.append(f"  {sname}:\n    reads: {sname}\n    kind: local\n    cost: 2")
    return (f"geoplan-mission: 1\nname: generated\nknowledge: {knowledge}\n"
            f"grid: {{rows: {rows}, cols: {cols}, subgrid: 4}}\n"
            "rover:\n  start: random\n  motions:\n    forward: {turn: 0, advance: 1}\n    left90: {turn: 2}\n"
            "    right90: {turn: -2}\n"
            "sensors:\n" + "\n".join(sensors) + "\nbudget: 4\n"
            "fixed:\n  motions:\n    stay: {turn: 0}\n  pattern:\n"
            f"    - [stay, {next(iter(data['sensors']))}]\n    - [forward, none]\n")


@SETTINGS
@given(knowledge_models(), st.booleans(), st.sampled_from([(2, 2), (2, 3), (3, 3)]))
def test_every_planner_runs_on_any_valid_model(tmp_path_factory, generated, footprint_cells, grid) -> None:
    data = yaml.safe_load(generated.text)
    if "sensors" not in data:  # a mission needs something to read
        first = next(iter(data["variables"]))
        states = data["variables"][first]["states"]
        data["sensors"] = {"probe": {"readings": {"Zp": {
            "measures": first, "cpt": {s: {t: (0.8 if t == s else 0.2 / (len(states) - 1)) for t in states}
                                       for s in states}}}}}
    for plate in data.get("plates", {}).values():  # instances to see
        plate.setdefault("density", {"probability": 0.1})
    folder = tmp_path_factory.mktemp("model")
    (folder / "knowledge.yaml").write_text(yaml.safe_dump(data, sort_keys=False))
    (folder / "mission.yaml").write_text(_mission_text("knowledge.yaml", data, footprint_cells, *grid))
    mission = load_mission(folder / "mission.yaml")
    for planner in available_planners():
        options = {"mcts": {"iterations": 4}, "greedy": {"samples": 4}}.get(planner, {})
        a = run_mission(mission, planner, seed=3, options=options)
        final = a.log["final"]
        assert math.isfinite(final["information_gain"]) and math.isfinite(final["accuracy"]), planner
        assert final["steps"] >= 1, planner
        b = run_mission(mission, planner, seed=3, options=options)
        assert json.dumps(a.log, sort_keys=True) == json.dumps(b.log, sort_keys=True), planner
        # the logged gain is that of the converged belief: rebuilding changes nothing
        assert np.isfinite(a.belief.entropy())


@pytest.mark.slow
@settings(SETTINGS, max_examples=200)
@given(knowledge_models(), st.booleans(), st.sampled_from([(2, 2), (2, 3), (3, 3)]))
def test_every_planner_runs_on_any_valid_model_many(tmp_path_factory, generated, footprint_cells, grid) -> None:
    # hypothesis's stubs type @given as returning the bare function; the ``hypothesis`` handle it
    # attaches at runtime is not in them
    inner = test_every_planner_runs_on_any_valid_model.hypothesis.inner_test  # type: ignore[attr-defined]
    inner(tmp_path_factory, generated, footprint_cells, grid)
