"""The shipped domain packs: each is registered by name, passes ``check_domain`` with every
planner, and uses what it claims to use (issue 11); ``geoplan check`` reports failures."""

from __future__ import annotations

import re
import shutil
from pathlib import Path

import numpy as np
import pytest

from geoplan.mission import load_mission
from geoplan.planners import MissionState, available_planners, register_planner, registry
from geoplan.testing import check_domain
from knowledge.packs import available_packs

ROOT = Path(__file__).resolve().parent.parent
PACKS = ["mars", "mars_lab", "agriculture", "remote_sensing"]
BUILTIN_PLANNERS = ["fixed", "greedy", "mcts", "random"]


def test_every_pack_is_registered_by_name() -> None:
    found = available_packs()
    for name in PACKS:
        assert name in found and (found[name] / "knowledge.yaml").is_file() and (found[name] / "mission.yaml").is_file()
        assert (found[name] / "README.md").is_file()


@pytest.mark.parametrize("planner", BUILTIN_PLANNERS)
@pytest.mark.parametrize("pack", PACKS)
def test_every_planner_passes_the_check_on_every_pack(pack: str, planner: str) -> None:
    report = check_domain(pack, budget=6, seed=3, planners=[planner])
    assert report.ok, str(report)
    assert [f.check for f in report.findings] == ["validate", "tile", "world", f"planner {planner}"]
    assert "identical" in report.findings[-1].detail


def test_the_builtin_planners_are_the_registered_ones() -> None:
    # the planner x pack test above covers every planner registered in this installation
    assert set(available_planners()) >= set(BUILTIN_PLANNERS)


# -- what each pack uses that Mars does not ------------------------------------------------
def test_agriculture_has_plants_with_two_cell_parents_a_cell_density_and_misses() -> None:
    m = load_mission("agriculture")
    leaf = m.model.variables["Leaf"]
    cell_parents = [p for p in leaf.parents if m.model.variables[p].plate == "cell"]
    assert leaf.plate == "plant" and len(cell_parents) >= 2
    assert all(m.model.variables[p].role != "target" for p in cell_parents)  # below the target
    density = m.model.plates["plant"].density
    assert density is not None and density.given == "W"
    assert m.sensors["camera"].detection < 1 and m.sensors["camera"].false_detection > 0
    assert m.sensors["probe"].cost > m.sensors["camera"].cost
    assert any(v.kernel is not None for v in m.model.variables.values())
    assert any(mo.cost > 0 for mo in m.motions)


def test_remote_sensing_reads_cells_through_a_wide_footprint_and_pays_to_fly() -> None:
    m = load_mission("remote_sensing")
    target = m.model.variables[m.model.targets[0]]
    assert target.card >= 4 and m.rows * m.cols >= 3600
    wide, narrow = m.sensors["multispectral"], m.sensors["lidar"]
    assert wide.cell_coverage and narrow.cell_coverage
    assert wide.footprint is not None and narrow.footprint is not None
    assert wide.footprint.along * wide.footprint.across > 10 * narrow.footprint.along * narrow.footprint.across
    assert narrow.cost > wide.cost
    assert all(mo.cost > 0 for mo in m.motions)
    assert not m.model.instance_plates


def test_mars_lab_is_the_papers_yard() -> None:
    m = load_mission("mars_lab")
    assert (m.rows, m.cols) == (11, 38) and m.rows * m.cols == 418
    assert m.budget == 30 and m.sensors["camera"].cost == 1 and m.sensors["uv"].cost == 5
    assert len(m.actions) == 10 and len(m.model.variables[m.model.targets[0]].states) == 3
    assert {v for v in m.model.variables if v.startswith("F_")} == {"F_circularity", "F_size", "F_colour"}
    assert m.obstacles is not None and 0.1 < m.obstacles.mean() < 0.3
    # at least one concave pocket: a free cell with obstacles on three of its four sides
    occ = np.pad(m.obstacles, 1, constant_values=True)
    sides = occ[:-2, 1:-1].astype(int) + occ[2:, 1:-1] + occ[1:-1, :-2] + occ[1:-1, 2:]
    assert ((sides >= 3) & ~m.obstacles).any()


# -- the check finds problems --------------------------------------------------------------
def test_a_broken_pack_fails_the_check_and_says_where(tmp_path: Path) -> None:
    pack = tmp_path / "pack"
    shutil.copytree(ROOT / "domains" / "mars_lab", pack)
    text = (pack / "mission.yaml").read_text()
    (pack / "mission.yaml").write_text(text.replace("cost: 5", "cost: -5"))
    report = check_domain(pack, planners=["random"])
    assert not report.ok and report.failures[0].check == "validate"
    assert re.search(r"mission\.yaml:\d+:\d+: error", report.failures[0].detail)
    assert "FAIL validate" in str(report) and "1 check(s) failed" in str(report)


def test_a_missing_pack_fails_the_check() -> None:
    report = check_domain("no_such_pack_here")
    assert not report.ok and report.failures[0].check == "files"


_SHARED_CALLS = [0]  # state outside any seed, kept from one mission to the next


class _Unseeded:
    """A planner whose choices depend on state outside its seed (a count of calls shared by
    every run in the process): its logs differ run to run, for certain.  (An unseeded
    generator differs only by chance: over the 2 decisions of a budget-10 mars_lab mission
    two runs sometimes chose alike, and the test failed about once in 20.)"""

    name = "unseeded"

    def __init__(self, mission, rng) -> None:
        pass

    def plan(self, state: MissionState):
        acts = state.available()
        _SHARED_CALLS[0] += 1
        return acts[(_SHARED_CALLS[0] * 7919) % len(acts)]

    def update(self, action, observation) -> None:
        pass


def test_a_nondeterministic_planner_fails_the_check(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setattr(registry, "_REGISTERED", dict(registry._REGISTERED))
    register_planner("unseeded", _Unseeded)
    report = check_domain("mars_lab", budget=10, planners=["unseeded", "random"])
    bad = {f.check for f in report.failures}
    assert bad == {"planner unseeded"}, str(report)
    assert "different logs" in report.failures[0].detail


def test_geoplan_check_exits_non_zero_on_failure(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    from geoplan.cli import main

    assert main(["check", "mars_lab", "--planner", "random", "--budget", "4", "-q"]) == 0
    out = capsys.readouterr().out
    assert "every check passed" in out and "ok   planner random" in out
    pack = tmp_path / "pack"
    shutil.copytree(ROOT / "domains" / "mars_lab", pack)
    (pack / "knowledge.yaml").write_text((pack / "knowledge.yaml").read_text().replace("probability: 0.005",
                                                                                       "probability: 1.5"))
    assert main(["check", str(pack), "--planner", "random", "--json"]) == 1
    assert '"ok": false' in capsys.readouterr().out


# -- no domain is special ------------------------------------------------------------------
def test_no_code_tests_for_a_domain_by_name() -> None:
    names = "|".join(re.escape(p) for p in available_packs())
    pattern = re.compile(rf"""(==|!=|\bin)\s*\(?\s*["']({names})["']|["']({names})["']\s*(==|!=)""")
    hits = [f"{path.relative_to(ROOT)}:{i}: {line.strip()}"
            for top in ("geoplan", "knowledge") for path in sorted((ROOT / top).rglob("*.py"))
            for i, line in enumerate(path.read_text(encoding="utf-8").splitlines(), 1) if pattern.search(line)]
    assert not hits, "\n".join(hits)


# -- the experiments the READMEs report ----------------------------------------------------
@pytest.mark.parametrize("pack", ["mars_lab", "agriculture", "remote_sensing"])
def test_each_new_pack_ships_its_planner_comparison(pack: str) -> None:
    from geoplan.experiments import load_experiment

    spec = load_experiment(f"{pack}:planners")
    assert spec.trials == 20 and {p.planner for p in spec.policies} == set(BUILTIN_PLANNERS)
    readme = (available_packs()[pack] / "README.md").read_text()
    assert f"geoplan experiment {pack}:planners" in readme
    assert all(p.name in readme for p in spec.policies)
    assert re.search(r"commit [0-9a-f]{7}", readme)


def test_table3_is_the_papers_experiment() -> None:
    from geoplan.experiments import load_experiment

    spec = load_experiment("mars_lab:table3")
    assert spec.trials == 10 and spec.budgets == [30.0]
    assert {p.name: p.planner for p in spec.policies} == {"Random": "random", "MCTS-50": "mcts", "Greedy": "greedy"}
    assert spec.reference is not None
    assert spec.reference.get("information_gain", "MCTS-50", 30) == (59.17, 18.63)
    assert spec.reference.get("accuracy", "Random", 30) == (161.89, 8.48)


def test_a_look_ahead_survey_counts_only_the_instances_it_draws() -> None:
    """With detection < 1 a real view may add a plant in a sub-cell searched before (a plant
    missed then); a look-ahead view of that cell must not count it among its finds (greedy
    and mcts failed on the agriculture pack: 'N instances of 'plant' cannot be found in M
    searched sub-cells')."""
    from geoplan.rover import Pose
    from geoplan.sensors import RoverMap, observe_belief
    from knowledge.inference import new_belief

    m = load_mission("agriculture")
    sub = m.subgrid
    cell = (2, 3)  # (row, column): fully under the camera from (x 2, y 2) heading east
    xs, ys = np.meshgrid(np.arange(3 * sub, 4 * sub), np.arange(2 * sub, 3 * sub))
    subcells = np.stack([xs.ravel(), ys.ravel()], axis=1)
    for seed in range(12):
        belief = new_belief(m.model, m.rows, m.cols)
        rmap = RoverMap(m.rows, m.cols, sub)
        searched = subcells[1:]  # every sub-cell of the cell but one searched, no plant found ...
        rmap.mark_searched(searched)
        belief.survey("plant", cell, len(searched), found=0)
        rmap.recognise(belief, "plant", (int(searched[0][0]), int(searched[0][1])), cell)  # ... one found later
        obs, _ = observe_belief(belief, rmap, m.sensors["camera"], Pose(2, 2, 0), np.random.default_rng(seed))
        assert obs.searched[cell] == 1


def test_an_option_of_another_command_is_not_suggested_as_itself(capsys: pytest.CaptureFixture[str]) -> None:
    from geoplan.cli import main

    with pytest.raises(SystemExit) as info:
        main(["simulate", "mars", "-o", "out", "--no-figures"])  # --no-figures belongs to 'report'
    assert info.value.code == 2
    err = capsys.readouterr().err
    assert "did you mean '--no-figures'" not in err and "'--no-figures' is not an option of this command" in err
