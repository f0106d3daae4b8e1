"""Compiled MCTS rollouts beyond the tree engine's constant densities (docs/mcts.md).

The compiled rollout of the general engine (geoplan/planners/_rollout_cluster.py) and the
tree engine's with a density given the target must give the same reward distribution as
the Python rollout (``compiled=False``: geoplan.planners.mcts.rollout_reward), leave the
belief and the map as they were, and count no information from re-processing old
evidence.  The distributions are compared by a two-sample Kolmogorov-Smirnov test and by
their means (4 standard errors); the random streams differ, so only distributions can agree.
"""

from __future__ import annotations

import logging
import math
import sys
from pathlib import Path

import numpy as np
import pytest
import yaml
from scipy.stats import ks_2samp

from geoplan.mission import load_mission
from geoplan.planners import MissionState, _rollout, _rollout_cluster
from geoplan.planners.mcts import MCTSPlanner, rollout_reward
from geoplan.sensors import RoverMap
from geoplan.simulate import mission_rngs, start_pose
from knowledge.inference import Belief, ClusterBelief, new_belief

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT / "benchmarks"))
from variants import mars_density_mission  # noqa: E402

MODELS = ROOT / "benchmarks" / "models"

LANDCOVER_MISSION = """
geoplan-mission: 1
name: landcover-small
knowledge: {knowledge}
grid: {{rows: 8, cols: 8, subgrid: 4}}
rover:
  start: random
  motions:
    forward: {{turn: 0, advance: 1}}
    left90: {{turn: 2}}
    right45: {{turn: -1}}
sensors:
  camera:
    reads: camera
    kind: footprint
    cost: 1
    footprint: {{along: 8, across: 8, offset: 2}}
    cell_coverage: fraction>=0.5
  probe: {{reads: probe, kind: local, cost: 3}}
budget: 8
"""


def _landcover(tmp: Path) -> Path:
    (tmp / "mission.yaml").write_text(LANDCOVER_MISSION.format(knowledge=MODELS / "landcover.yaml"))
    return tmp / "mission.yaml"


def _mission(name: str, tmp: Path):
    if name == "plant":
        return load_mission(MODELS / "plant-mission.yaml").with_budget(18)
    if name == "plant-density":
        return load_mission(MODELS / "plant-density-mission.yaml").with_budget(18)
    if name == "mars-density":
        return load_mission(mars_density_mission(tmp)).with_budget(12)
    return load_mission(_landcover(tmp))


def _state(m, engine: str = "auto", seed: int = 0) -> MissionState:
    pose = start_pose(m, mission_rngs(seed)["start"])
    b = ClusterBelief(m.model, m.rows, m.cols) if engine == "cluster" else new_belief(m.model, m.rows, m.cols)
    return MissionState(m, pose, m.budget, b, RoverMap(m.rows, m.cols, m.subgrid))


def _compiled_rewards(state: MissionState, rng: np.random.Generator, n: int) -> list[float]:
    """n compiled rollouts from the state (gain in bits)."""
    m, b, rmap, pose = state.mission, state.belief, state.rmap, state.pose
    if isinstance(b, Belief):
        arr = _rollout.prepare(m, b, rmap, spare=4000)
        return [_rollout.rollout(np.zeros(0, dtype=np.int64), pose.x, pose.y, pose.heading, state.budget, rng,
                                 b._S(), b.plan.arrays, b._W, b.n_copies, rmap.searched, arr.geometry, arr.actions,
                                 arr.sensors, arr.density, arr.inst, arr.n_inst, arr.cell_unit, arr.scratch)[0]
                for _ in range(n)]
    carr = _rollout_cluster.prepare(m, b, rmap, spare=4000)
    return [_rollout_cluster.rollout(np.zeros(0, dtype=np.int64), pose.x, pose.y, pose.heading, state.budget, rng,
                                     carr)[0] for _ in range(n)]


def _snapshot(b) -> dict:
    if isinstance(b, Belief):
        return {"marg": b.marg.copy(), "ev": b.ev.copy(), "zc": b.zc.copy(), "ent": b.ent.copy(),
                "n": b.n_copies, "lam": b.lam[: b.n_copies].copy(), "msg": b.msg[: b.n_copies].copy()}
    n_f = b.n_f
    out = {k: getattr(b, k).copy() for k in ("logloc", "bel", "ent", "head")}
    out.update({k: getattr(b, k)[:n_f].copy() for k in ("mh", "mw", "G", "fh", "fk", "fp")})
    out.update({f"lam_{pl}": lam[: len(b._inst_f[pl])].copy() for pl, lam in b._lam.items()})
    out["n"] = (b.n_f, b.n_e)
    return out


def _same(a: dict, b: dict) -> bool:
    return a.keys() == b.keys() and all(np.array_equal(a[k], b[k]) for k in a)


@pytest.mark.parametrize("name", ["plant", "plant-density", "mars-density", "landcover"])
def test_compiled_rollout_has_the_python_rollouts_reward_distribution(name, tmp_path) -> None:
    m = _mission(name, tmp_path)
    state = _state(m, engine="cluster" if name == "landcover" else "auto")
    assert _rollout.supported(m, state.belief)
    before, searched = _snapshot(state.belief), state.rmap.searched.copy()
    rng = np.random.default_rng(11)
    compiled = _compiled_rewards(state, rng, 400)
    # the belief and the map are as they were
    assert _same(_snapshot(state.belief), before)
    assert np.array_equal(state.rmap.searched, searched)
    h = state.belief.entropy()
    python = [rollout_reward(state, [], rng)[0] * h for _ in range(150)]
    assert _same(_snapshot(state.belief), before)
    se = math.sqrt(np.var(compiled) / len(compiled) + np.var(python) / len(python))
    assert np.mean(compiled) > 0
    assert abs(np.mean(compiled) - np.mean(python)) < 4 * se, (np.mean(compiled), np.mean(python), se)
    assert ks_2samp(compiled, python).pvalue > 1e-3


def _flat_plant(tmp: Path) -> Path:
    """The plant model with uninformative camera readings (every row of their CPTs alike)."""
    data = yaml.safe_load((MODELS / "plant.yaml").read_text())
    for r in data["sensors"]["camera"]["readings"].values():
        r["cpt"] = {s: {t: 1.0 / 3 for t in row} for s, row in r["cpt"].items()}
    (tmp / "plant.yaml").write_text(yaml.safe_dump(data, sort_keys=False))
    (tmp / "mission.yaml").write_text((MODELS / "plant-mission.yaml").read_text())
    return tmp / "mission.yaml"


def test_rollouts_count_no_information_from_old_evidence(tmp_path) -> None:
    """Known plants carrying real evidence (on their latent leaf colour), re-read by views with
    flat readings: compiled and Python rollouts gain nothing (within 1e-9)."""
    m = load_mission(_flat_plant(tmp_path)).with_budget(30)
    state = _state(m)
    b, rmap = state.belief, state.rmap
    assert isinstance(b, ClusterBelief)
    rng = np.random.default_rng(3)
    r0, c0 = state.pose.cell
    for k in range(30):  # plants around the rover with evidence, known to the map
        cell = (min(max(r0 + int(rng.integers(-2, 3)), 0), m.rows - 1),
                min(max(c0 + int(rng.integers(-2, 3)), 0), m.cols - 1))
        pos = (cell[1] * m.subgrid + int(rng.integers(m.subgrid)), cell[0] * m.subgrid + int(rng.integers(m.subgrid)))
        if (("plant",) + pos) in rmap.known:
            continue
        i = rmap.recognise(b, "plant", pos, cell)
        b.update("LeafColour", cell, ["yellow", "pale", "green"][k % 3], instance=i)
    h = b.entropy()
    compiled = _compiled_rewards(state, rng, 50)
    python = [rollout_reward(state, [], rng)[0] * h for _ in range(10)]
    assert max(abs(g) for g in compiled) < 1e-9 and max(abs(g) for g in python) < 1e-9


def test_mcts_runs_compiled_on_the_general_engine_without_a_warning(caplog) -> None:
    m = load_mission(MODELS / "plant-density-mission.yaml").with_budget(18)
    state = _state(m)
    before = _snapshot(state.belief)
    planner = MCTSPlanner(m, np.random.default_rng(2), iterations=30)
    with caplog.at_level(logging.WARNING, logger="geoplan.planners.mcts"):
        planner.plan(state)
    assert planner.diagnostics()["rollout"] == "compiled" and planner.diagnostics()["iterations"] == 30
    assert not [r for r in caplog.records if "Python rollouts" in r.getMessage()]
    assert _same(_snapshot(state.belief), before)
    # the same seed, the same decision and statistics
    again = MCTSPlanner(m, np.random.default_rng(2), iterations=30)
    again.plan(_state(m))
    assert again.diagnostics() == planner.diagnostics()


def test_local_trial_updates_are_bounded_and_move_nothing_on_a_flat_reading() -> None:
    """ClusterBelief.trial(local=True): the same belief as the compiled rollout's updates, a flat
    reading moves nothing, and the trial undoes everything."""
    m = load_mission(MODELS / "plant-mission.yaml")
    b = ClusterBelief(m.model, 6, 6)
    before = _snapshot(b)
    with b.trial(local=True):
        i = b.add_instance("plant", (2, 2))
        assert b.update_view((2, 2), {"Z_leaf": [1.0, 1.0, 1.0], "Z_height": [0.5, 0.5, 0.5]}, instance=i) == 0.0
        dh = b.update("Z_leaf", (2, 2), "green", instance=i)
        assert dh < 0
        # the kernel factors carried it to the neighbours' soil
        assert not np.allclose(b.marginal("S", (2, 3)), before["bel"][2 * 6 + 3].reshape(3, 3, 3).sum(axis=(1, 2)))
    assert _same(_snapshot(b), before)
