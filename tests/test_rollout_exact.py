"""The tree engine's compiled MCTS rollout equals its Python twin, draw for draw.

geoplan/planners/_rollout.py keeps the rollout as one written-out compiled function (its
docstring says why).  tests/rollout_twin.py plays the same rollout through the project's
Python pieces (action mask, footprint, map, belief updates, trials); fed generators seeded
alike, the two must draw the same numbers and so agree exactly: the same steps, the same
unit copies and new instances (the compiled rollout's arrays keep the rows it wrote past
their live counts, read back here), the same information gain (to 1e-12 bits: the density
evidence is folded in as one factor per view there and as the cell's whole survey factor
by ``Belief.survey``), generators left in the same state, and the belief, the map and the
rollout's own arrays as they were (the compiled undo journal, and Belief.trial /
RoverMap.trial for the twin).

Situations: the Mars pack from the start, a sequence then random actions, a mid-mission
belief with known rocks and read cells (after the fixed planner's first actions), the
budget running out exactly at a reading's cost, the rock density given the target
(benchmarks/variants.py), horizons, the rollout running out of room, and a toy model with a
bare reading of the target, diagonal headings and obstacles.
"""

from __future__ import annotations

import sys
from pathlib import Path
from typing import Any, Sequence

import numpy as np
import pytest

from geoplan.mission import Mission, load_mission
from geoplan.planners import _rollout
from geoplan.rover import Pose
from geoplan.sensors import RoverMap
from geoplan.simulate import mission_rngs, run_mission, start_pose
from knowledge._jit import njit
from knowledge.inference import Belief

from rollout_twin import TwinResult, most_per_action, twin_rollout

ROOT = Path(__file__).resolve().parent.parent
MARS = ROOT / "domains" / "mars"
sys.path.insert(0, str(ROOT / "benchmarks"))
from variants import mars_density_mission  # noqa: E402

TOY_KNOWLEDGE = """
geoplan: 1
domain: {name: toy-bare, version: "1"}
plates:
  rock:
    inside: cell
    density: {given: L, probability: {a: 0.02, b: 0.08, c: 0.2}}
variables:
  L: {role: target, states: [a, b, c], prior: [0.5, 0.3, 0.2]}
  R:
    plate: rock
    states: [x, y]
    parents: [L]
    kernel: {parent: L, type: gaussian, sigma: 1.0, radius: 1}
    cpt: [[0.8, 0.2], [0.4, 0.6], [0.1, 0.9]]
sensors:
  camera:
    readings:
      Z: {measures: R, cpt: [[0.85, 0.15], [0.2, 0.8]]}
  probe:
    readings:
      P: {measures: L, cpt: [[0.7, 0.2, 0.1], [0.2, 0.6, 0.2], [0.1, 0.2, 0.7]]}
"""

TOY_MISSION = """
geoplan-mission: 1
name: toy-bare
knowledge: knowledge.yaml
grid: {rows: 7, cols: 8, subgrid: 5}
obstacles: [[3, 3], [4, 2], [5, 5]]
rover:
  start: {x: 2, y: 4, heading: 1}
  motions:
    forward: {turn: 0, advance: 1}
    left45: {turn: 1}
    right45: {turn: -1, advance: 1}
    back: {turn: 4, advance: 2}
sensors:
  camera: {reads: camera, kind: footprint, cost: 1, footprint: {along: 9, across: 7, offset: 2}}
  probe: {reads: probe, kind: local, cost: 2.5}
budget: 14
"""


# -- the two rollouts, side by side ------------------------------------------------------
def _snapshot(b: Belief, rmap: RoverMap, arr: _rollout.RolloutArrays) -> dict[str, Any]:
    """Everything a rollout may change and must restore (copy rows up to the live count)."""
    n = b.n_copies
    head, nxt, ipos, icopy = arr.inst
    return {
        "n": n, "copy_type": b.copy_type[:n].copy(), "copy_cell": b.copy_cell[:n].copy(),
        "lam": b.lam[:n].copy(), "msg": b.msg[:n].copy(), "gst": b.gst[:n].copy(),
        "ev": b.ev.copy(), "zc": b.zc.copy(), "marg": b.marg.copy(), "ent": b.ent.copy(),
        "instances": repr(b._instances), "cell_units": repr(b._cell_units), "surveys": repr(b._surveys),
        "survey_factor": repr({k: v.tolist() for k, v in b._survey_factor.items()}),
        "searched": rmap.searched.copy(), "known": repr(rmap.known), "by_cell": repr(rmap.by_cell),
        "head": head.copy(), "nxt": nxt[:arr.n_inst].copy(), "ipos": ipos[:arr.n_inst].copy(),
        "icopy": icopy[:arr.n_inst].copy(), "cell_unit": arr.cell_unit.copy(),
    }


def _same(a: dict[str, Any], b: dict[str, Any]) -> list[str]:
    """The keys whose values differ (bitwise for arrays)."""
    return [k for k in a if not (np.array_equal(a[k], b[k]) if isinstance(a[k], np.ndarray) else a[k] == b[k])]


def check_twin(m: Mission, b: Belief, rmap: RoverMap, pose: Pose, budget: float, seq: Sequence[int], seed: int,
               horizon: int = -1, spare: int = 20000) -> TwinResult:
    """Run the compiled rollout and the twin from the same state with generators seeded
    ``seed``; assert that they agree exactly and restore everything.  Returns the twin's result."""
    arr = _rollout.prepare(m, b, rmap, spare=spare)
    head, nxt, ipos, icopy = arr.inst
    ipos[arr.n_inst:] = -1  # rows past the live instances: the compiled rollout writes its new ones here
    before = _snapshot(b, rmap, arr)
    n0 = b.n_copies
    rng_c = np.random.default_rng(seed)
    gain, steps, created = _rollout.rollout(
        np.asarray(seq, dtype=np.int64), pose.x, pose.y, pose.heading, budget, rng_c, b._S(), b.plan.arrays, b._W,
        b.n_copies, rmap.searched, arr.geometry, arr.actions, arr.sensors, arr.density, arr.inst, arr.n_inst,
        arr.cell_unit, arr.scratch, horizon)
    # what it created, from the rows it wrote past the live counts
    c_types, c_cells = b.copy_type[n0:n0 + created].copy(), b.copy_cell[n0:n0 + created].copy()
    c_pos, c_copy = ipos[arr.n_inst:].copy(), icopy[arr.n_inst:].copy()
    assert _same(_snapshot(b, rmap, arr), before) == [], "the compiled rollout did not restore these"
    assert not arr.scratch[0].any(), "the compiled rollout left copies marked as saved"
    rng_t = np.random.default_rng(seed)
    twin = twin_rollout(m, b, rmap, pose, budget, seq, rng_t, room_copies=len(b.copy_type),
                        room_instances=nxt.shape[0], horizon=horizon)
    assert _same(_snapshot(b, rmap, arr), before) == [], "the twin's trials did not restore these"
    assert (steps, created) == (twin.steps, twin.created), ((steps, created), twin)
    assert abs(gain - twin.gain) <= 1e-12 * max(1.0, abs(twin.gain)), (gain, twin.gain, gain - twin.gain)
    assert rng_c.bit_generator.state == rng_t.bit_generator.state, "the two drew different amounts of numbers"
    k = len(twin.instances)
    assert [tuple(int(v) for v in p) for p in c_pos[:k]] == [p for p, _ in twin.instances]
    assert [int(c) for c in c_copy[:k]] == [c for _, c in twin.instances]
    assert k == len(c_pos) or tuple(c_pos[k]) == (-1, -1), "the compiled rollout placed more instances"
    assert np.array_equal(c_types, b.copy_type[n0:n0 + created]) and np.array_equal(c_cells, b.copy_cell[n0:n0 + created])
    assert twin.created == len(twin.instances) + twin.units + twin.bare
    # the same rollout again: the same result (nothing left behind changes it)
    again = _rollout.rollout(
        np.asarray(seq, dtype=np.int64), pose.x, pose.y, pose.heading, budget, np.random.default_rng(seed), b._S(),
        b.plan.arrays, b._W, b.n_copies, rmap.searched, arr.geometry, arr.actions, arr.sensors, arr.density, arr.inst,
        arr.n_inst, arr.cell_unit, arr.scratch, horizon)
    assert again == (gain, steps, created)
    return twin


# -- situations -------------------------------------------------------------------------
def _fresh(m: Mission, seed: int) -> tuple[Belief, RoverMap, Pose]:
    return (Belief(m.model, m.rows, m.cols, capacity=256), RoverMap(m.rows, m.cols, m.subgrid),
            start_pose(m, mission_rngs(seed)["start"]))


def _mid_mission(m: Mission, seed: int) -> tuple[Belief, RoverMap, Pose]:
    """The belief and map after the fixed planner's first actions (camera views all round, a
    UV reading, a move): known rocks around the rover, a cell read, the belief converged."""
    res = run_mission(m.with_budget(12), "fixed", seed=seed)
    assert isinstance(res.belief, Belief) and res.rmap.known
    return res.belief, res.rmap, res.path[-1]


def _actions(m: Mission, *names: str) -> list[int]:
    index = {a.name: i for i, a in enumerate(m.actions)}
    return [index[n] for n in names]


@pytest.fixture(scope="module")
def mars() -> Mission:
    return load_mission(MARS)


@pytest.fixture(scope="module")
def mars_density(tmp_path_factory: pytest.TempPathFactory) -> Mission:
    return load_mission(mars_density_mission(tmp_path_factory.mktemp("mars-density")))


@pytest.fixture(scope="module")
def toy(tmp_path_factory: pytest.TempPathFactory) -> Mission:
    d = tmp_path_factory.mktemp("toy")
    (d / "knowledge.yaml").write_text(TOY_KNOWLEDGE)
    (d / "mission.yaml").write_text(TOY_MISSION)
    return load_mission(d)


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_random_rollouts_on_mars_until_the_budget_runs_out(mars: Mission, seed: int) -> None:
    b, rmap, pose = _fresh(mars, seed)
    assert _rollout.supported(mars, b)
    twin = check_twin(mars, b, rmap, pose, 12.0, [], seed + 10)
    assert twin.stop == "budget" and twin.steps >= 4 and twin.instances and twin.gain > 0


def test_a_sequence_then_random_actions(mars: Mission) -> None:
    b, rmap, _ = _fresh(mars, 4)
    pose = Pose(20, 20, 0)
    seq = _actions(mars, "left90+camera", "forward+uv", "right45+camera", "forward+camera", "forward+uv",
                   "left90+camera", "left90+camera")
    twin = check_twin(mars, b, rmap, pose, 24.0, seq, 7)
    assert twin.actions[:len(seq)] == seq and twin.steps > len(seq) and twin.units == 2
    # later views of the sequence see rocks the rollout placed in earlier ones
    assert twin.stop == "budget" and twin.known_reads > 0 and twin.old_reads == 0


@pytest.mark.parametrize("seed", [3, 5])
def test_a_mid_mission_belief_with_known_rocks(mars: Mission, seed: int) -> None:
    b, rmap, pose = _mid_mission(mars, seed)
    units, known = len(b._cell_units), len(rmap.known)
    # turn round and step back onto the cell the UV read, then random actions
    seq = _actions(mars, "right90+camera", "right90+camera", "forward+uv", "left45+camera")
    twin = check_twin(mars, b, rmap, pose, 14.0, seq, seed)
    assert twin.old_reads > 0 and twin.units == 0  # the UV reading re-read an existing cell unit
    assert len(b._cell_units) == units and len(rmap.known) == known


def test_the_budget_running_out_at_a_readings_cost(mars: Mission) -> None:
    """The UV (cost 8) is affordable from a budget of 8 less 1e-12 on, the camera (cost 1)
    from 1 less 1e-12: budgets on either side of those edges, several seeds each."""
    b, rmap, pose = _mid_mission(mars, 1)
    for budget in [9.0, 8.0, 8.0 - 5e-13, 8.0 - 2e-12, 1.0 - 5e-13, 0.5]:
        for seed in range(3):
            twin = check_twin(mars, b, rmap, pose, budget, [], seed)
            assert twin.stop == "budget" and twin.steps <= int(budget + 1e-12)  # each action costs 1 at least
            assert (twin.steps == 0) == (budget < 1.0 - 1e-12)
    uv = _actions(mars, "left90+uv")
    assert check_twin(mars, b, rmap, pose, 8.0 - 5e-13, uv, 4).steps == 1  # then nothing is affordable
    assert check_twin(mars, b, rmap, pose, 9.0, uv, 4).steps == 2  # then one camera


@pytest.mark.parametrize("seed", [0, 6])
def test_the_rock_density_given_the_target(mars_density: Mission, seed: int) -> None:
    b, rmap, pose = _fresh(mars_density, seed)
    assert _rollout.supported(mars_density, b)
    twin = check_twin(mars_density, b, rmap, pose, 12.0, [], seed)
    assert twin.surveys > 0 and twin.instances


def test_density_evidence_on_a_mid_mission_belief_and_horizons(mars_density: Mission) -> None:
    """Cells surveyed before (their survey factor is replaced by Belief.survey, multiplied by
    a factor per view in the compiled rollout), and every horizon from 0 to 5."""
    b, rmap, pose = _mid_mission(mars_density, 2)
    assert b._survey_factor
    seq = _actions(mars_density, "right90+camera", "right45+camera")
    gains = []
    for horizon in range(6):
        twin = check_twin(mars_density, b, rmap, pose, 30.0, seq, 9, horizon=horizon)
        assert twin.steps == len(seq) + horizon and twin.stop == "sequence+horizon"
        gains.append(twin.gain)
    assert twin.old_reads > 0 and twin.surveys > 0
    assert len(set(gains)) > 3  # each further action changed the gain


def test_running_out_of_room(mars: Mission) -> None:
    """With room for few new instances the rollout stops early, at the same step as the twin."""
    b, rmap, pose = _mid_mission(mars, 3)
    most = most_per_action(mars)
    twin = check_twin(mars, b, rmap, pose, 40.0, [], 5, spare=most + 20)
    assert twin.stop == "room" and 1 <= twin.steps < 40


@pytest.mark.parametrize("seed", [0, 1, 2, 3])
def test_a_bare_reading_of_the_target_diagonals_and_obstacles(toy: Mission, seed: int) -> None:
    b, rmap, pose = _fresh(toy, 0)
    assert pose == Pose(2, 4, 1)
    seq = _actions(toy, "forward+probe", "left45+camera", "right45+camera", "back+probe")
    twin = check_twin(toy, b, rmap, pose, toy.budget, seq if seed % 2 else [], seed)
    assert twin.stop == "budget"
    if seed % 2:
        assert twin.bare >= 2 and twin.surveys > 0
    assert twin.gain > 0


@pytest.mark.xfail(strict=True, reason="the tree engine's compiled rollout reads no cell variables under a "
                   "footprint, yet _rollout.supported() lets MCTS use it for such a mission (landcover on the "
                   "tree engine): its camera rollouts gain nothing; remove this mark once either is fixed")
def test_a_footprint_reading_cell_variables_is_read_or_not_compiled() -> None:
    m = load_mission(ROOT / "benchmarks" / "models" / "landcover-mission.yaml")
    b, rmap, pose = _fresh(m, 0)
    arr = _rollout.prepare(m, b, rmap, spare=4000)
    cam = _actions(m, "forward+camera")
    gain = _rollout.rollout(np.array(cam), pose.x, pose.y, pose.heading, m.budget, np.random.default_rng(0), b._S(),
                            b.plan.arrays, b._W, b.n_copies, rmap.searched, arr.geometry, arr.actions, arr.sensors,
                            arr.density, arr.inst, arr.n_inst, arr.cell_unit, arr.scratch, 0)[0]
    assert not _rollout.supported(m, b) or gain > 0.0


# -- the assumption the twin rests on ------------------------------------------------------
@njit(cache=True)
def _compiled_binomials(rng: np.random.Generator, ns: np.ndarray, ps: np.ndarray) -> np.ndarray:
    out = np.empty(ns.shape[0], dtype=np.int64)
    for i in range(ns.shape[0]):
        out[i] = rng.binomial(ns[i], ps[i])
    return out


def test_compiled_binomial_and_uniform_draws_are_numpys() -> None:
    """numba's Generator.binomial follows NumPy's algorithm (inversion, and BTPE above n p = 30)
    and draws from the same bit generator: the twin's counts rest on it.  The range covers the
    rollouts' counts (up to a few hundred new sub-cells of a cell, densities up to 0.3)."""
    ns = np.array([1, 5, 20, 80, 400, 400, 400, 1000, 2500] * 40, dtype=np.int64)
    ps = np.tile([0.005, 0.01, 0.3, 0.5, 0.0125, 0.1, 0.7, 0.05, 0.02], 40)
    a, b = np.random.default_rng(17), np.random.default_rng(17)
    compiled = _compiled_binomials(a, ns, ps)
    numpy = np.array([b.binomial(int(n), float(p)) for n, p in zip(ns, ps)])
    assert np.array_equal(compiled, numpy)
    assert a.random() == b.random()
