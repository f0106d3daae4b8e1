"""Python level with the command line: packs by name, short reprs, a labelled query on a tiling."""

from __future__ import annotations

import re
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

import knowledge
from geoplan.mission import load_mission
from geoplan.query import run_query
from knowledge import packs
from knowledge.errors import KnowledgeError

from missions import mars_text

REPO = Path(__file__).resolve().parent.parent


# -- packs by name ----------------------------------------------------------------------------------------
def test_pack_names_load_as_on_the_command_line(mars_pack: Path) -> None:
    assert list(knowledge.load("mars").variables) == list(knowledge.load(mars_pack).variables)
    assert load_mission("mars").name == load_mission(mars_pack).name
    assert packs.available_packs()["mars"].resolve() == mars_pack.resolve()


def test_an_unknown_pack_gets_did_you_mean() -> None:
    with pytest.raises(KnowledgeError) as info:
        knowledge.load("marz")
    assert str(info.value) == ("marz: error: no such file, folder or domain pack\n"
                               "    hint: did you mean 'mars'? installed packs: " + ", ".join(packs.available_packs()))


def test_packs_come_from_the_entry_point_group(monkeypatch: pytest.MonkeyPatch, mars_pack: Path,
                                               tmp_path: Path) -> None:
    folder = tmp_path / "field"
    folder.mkdir()
    (folder / "knowledge.yaml").write_text('geoplan: 1\ndomain: {name: field, version: "1"}\nvariables:\n'
                                           "  Soil: {role: target, states: [ok, poor], prior: [0.5, 0.5]}\n",
                                           encoding="utf-8")

    class EP:
        name, value = "fieldpack", "fieldpack:packs"

        def load(self) -> object:
            return lambda: {"field": folder}

    groups: list[str] = []

    def fake(group: str) -> list[EP]:
        groups.append(group)
        return [EP()]

    monkeypatch.setattr(packs, "entry_points", fake)
    assert knowledge.load("field").name == "field"
    assert groups == ["knowledge.packs"]


def test_knowledge_never_imports_geoplan() -> None:
    for path in (REPO / "knowledge").rglob("*.py"):
        text = path.read_text(encoding="utf-8")
        assert not re.search(r"^\s*(from|import)\s+geoplan\b", text, re.M), path


# -- short reprs ---------------------------------------------------------------------------------------------
def test_reprs_are_short_and_say_what_matters(mars_pack: Path, tmp_path: Path) -> None:
    model = knowledge.load("mars")
    assert repr(model) == "<KnowledgeModel 'mars' v1.1.0: 10 variables (targets L), plates rock, 2 sensor(s)>"
    assert "<table>" in model._repr_html_() and "<td>F_colour</td>" in model._repr_html_()
    grid = model.tile(3, 3)
    grid.add_instance("rock", (1, 1))
    assert repr(grid).startswith("<TiledNetwork 'mars' on 3 x 3 cells: 34 nodes, ")
    assert "1 instance(s)" in repr(grid)
    mission = load_mission("mars")
    assert repr(mission) == ("<Mission 'mars-simulation': 40 x 40 cells of 20 x 20, knowledge 'mars', budget 100, "
                             "sensors camera (cost 1), uv (cost 8)>")


def test_mission_result_repr_is_short(mars_pack: Path, tmp_path: Path) -> None:
    from geoplan.simulate import run_mission

    path = tmp_path / "m.yaml"
    path.write_text(mars_text(mars_pack, rows=8, cols=8, subgrid=4, regions=2, budget=3), encoding="utf-8")
    result = run_mission(load_mission(path), "random", 0)
    text = repr(result)
    assert len(text) < 200
    f = result.log["final"]
    assert text.startswith("<MissionResult ") and f"{f['steps']} steps" in text
    assert f"accuracy {f['accuracy']:.2f}" in text
    html = result._repr_html_()
    assert "<table>" in html and "information_gain" in html


# -- a labelled query on a tiling -----------------------------------------------------------------------------
def test_grid_query_is_labelled_and_agrees_with_the_cli_query() -> None:
    model = knowledge.load("mars")
    grid = model.tile(2, 3)
    evidence = {"U[0,0]": "high", "U[1,2]": "low"}
    frame = grid.query(["L[0,1]", "L[1,1]"], evidence)
    assert isinstance(frame, pd.DataFrame)
    assert list(frame.index.names) == ["node", "state"] and list(frame.columns) == ["probability"]
    assert list(frame.loc["L[0,1]"].index) == list(model.variables["L"].states)
    cli = run_query(model, evidence, ["L[0,1]", "L[1,1]"], grid=(2, 3))
    for node, dist in cli.items():
        assert np.allclose([dist[s] for s in model.variables["L"].states], frame.loc[node, "probability"],
                           atol=1e-12)
        assert frame.loc[node, "probability"].sum() == pytest.approx(1.0)


@pytest.mark.parametrize("targets,evidence,message", [
    ("L[9,9]", {}, "'L[9,9]' is not a node of this 2 x 2 tiling"),
    ("L[0,0]", {"U[0,1]": "hot"}, "'U[0,1]' has no state 'hot' (states: low, medium, high)"),
    ("L[0,0]", {"L[0,0]": "crater"}, "'L[0,0]' is both a target and evidence"),
])
def test_grid_query_errors(targets: str, evidence: dict[str, str], message: str) -> None:
    with pytest.raises(KnowledgeError) as info:
        knowledge.load("mars").tile(2, 2).query(targets, evidence)
    assert message in str(info.value)
