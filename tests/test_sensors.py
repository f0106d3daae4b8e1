"""Sensors (geoplan.sensors): readings of a hand-made world, their assimilation into the
belief and the map, their JSON form, and readings sampled from the belief.

The worlds here are built by hand (a few rocks at known sub-cells), so what a footprint
must see is known without the code under test; the belief after two views of one rock is
compared with pgmpy's exact inference on the expanded network of a kernel-free model.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
import yaml
from pgmpy.inference import VariableElimination

import knowledge
from geoplan.footprint import Footprint
from geoplan.rover import Pose
from geoplan.sensors import (InstanceReading, Observation, RoverMap, SensorSpec, assimilate, coverage,
                             observation_from_json, observation_to_json, observe_belief, observe_world)
from geoplan.world import InstanceTable, World
from knowledge import GeoplanError, node_name
from knowledge.inference import Belief

SUB = 4
CAMERA = SensorSpec("camera", "camera", "footprint", 1.0, Footprint(6, 4, 2))
UV = SensorSpec("uv", "uv", "local", 8.0)
FEATURES = ("F_circularity", "F_size", "F_colour")
READINGS = ("Z_circularity", "Z_size", "Z_colour")


@pytest.fixture(scope="module")
def mars(mars_pack: Path) -> knowledge.KnowledgeModel:
    return knowledge.load(mars_pack)


@pytest.fixture(scope="module")
def perfect(mars_pack: Path) -> knowledge.KnowledgeModel:
    """The Mars pack with noiseless camera and UV sensors (each reading = the state it measures)."""
    data = yaml.safe_load((mars_pack / "knowledge.yaml").read_text(encoding="utf-8"))
    for sensor in data["sensors"].values():
        for reading in sensor["readings"].values():
            states = list(reading["cpt"])
            reading["cpt"] = {s: {t: float(s == t) for t in states} for s in states}
    return knowledge.loads(yaml.safe_dump(data, sort_keys=False))


def hand_world(model: knowledge.KnowledgeModel, rows: int, cols: int,
               rocks: dict[tuple[int, int], dict[str, int]], L: int = 0, B: int = 2) -> World:
    """A world of one class ``L`` and one UV level ``B`` everywhere, with rocks at the sub-cells
    ``(sx, sy)`` given (each with its R and F values)."""
    pos = np.array(sorted(rocks, key=lambda p: (p[1], p[0])), dtype=np.int64).reshape(-1, 2)
    cell = np.stack([pos[:, 1] // SUB, pos[:, 0] // SUB], axis=1).astype(np.int64)
    at = -np.ones((rows * SUB, cols * SUB), dtype=np.int64)
    at[pos[:, 1], pos[:, 0]] = np.arange(len(pos))
    values = {v: np.array([rocks[(p[0], p[1])][v] for p in pos.tolist()], dtype=np.int64) for v in ("R", *FEATURES)}
    cells = {"L": np.full((rows, cols), L, dtype=np.int64), "B": np.full((rows, cols), B, dtype=np.int64)}
    return World(model, rows, cols, SUB, cells, {"rock": InstanceTable(pos, cell, values, at)})


def rock(r: int, *features: int) -> dict[str, int]:
    return {"R": r, **dict(zip(FEATURES, features or (0, 1, 2)))}


# Pose (0, 1) facing east on subgrid 4: the rover's centre is the sub-grid point (2, 6); the
# footprint (along 6 from offset 2, across 4) covers sx = 4..9, sy = 4..7: 16 sub-cells of
# cell (row 1, col 1) and 8 (sx = 8, 9) of cell (1, 2).
POSE = Pose(0, 1, 0)
INSIDE = {(4, 4): rock(0, 0, 1, 2), (6, 5): rock(1, 2, 0, 1), (9, 7): rock(2, 1, 2, 0)}
OUTSIDE = {(3, 5): rock(0), (10, 5): rock(1), (6, 3): rock(2), (6, 8): rock(0), (0, 0): rock(1)}
FOOTPRINT = {(sx, sy) for sx in range(4, 10) for sy in range(4, 8)}


# -- reading the world ---------------------------------------------------------------------
def test_camera_sees_exactly_the_rocks_in_the_footprint(perfect: knowledge.KnowledgeModel) -> None:
    world = hand_world(perfect, 3, 4, {**INSIDE, **OUTSIDE})
    rmap = RoverMap(3, 4, SUB)
    obs = observe_world(world, CAMERA, POSE, rmap, np.random.default_rng(0))
    assert obs.sensor == "camera" and obs.cell == (1, 0)
    assert [i.pos for i in obs.instances] == [(4, 4), (6, 5), (9, 7)]  # sorted by sy, then sx
    assert [i.cell for i in obs.instances] == [(1, 1), (1, 1), (1, 2)]
    for inst in obs.instances:
        assert inst.plate == "rock"
        truth = INSIDE[inst.pos]
        # a noiseless camera reads each feature as it is
        assert inst.values == {z: truth[f] for z, f in zip(READINGS, FEATURES)}
    assert obs.searched == {(1, 1): 16, (1, 2): 8}
    assert obs.covered is not None and {tuple(p) for p in obs.covered.tolist()} == FOOTPRINT
    assert obs.cell_values == {}
    assert obs.summary() == {"sensor": "camera", "instances": 3, "new_subcells": 24}
    assert not rmap.searched.any()  # reading the world does not change the map


def test_camera_at_a_diagonal(perfect: knowledge.KnowledgeModel) -> None:
    # from cell (1, 2) facing north-west (centre (6, 10)) with along 4, across 2, offset 0:
    # along = (-p - q)/sqrt 2 in [0, 4] and |q - p|/sqrt 2 <= 1 for the offsets p, q of the
    # sub-cell centres; e.g. (5, 9) (p = q = -0.5) is in, (4, 9) (p = -1.5, q = -0.5) is in,
    # (3, 9) (p = -2.5, q = -0.5: |q - p| = 2 > 1.41) is out, (6, 10) (p = q = 0.5) is out.
    spec = SensorSpec("camera", "camera", "footprint", 1.0, Footprint(4, 2, 0))
    world = hand_world(perfect, 4, 4, {(5, 9): rock(0), (4, 9): rock(1), (3, 9): rock(2), (6, 10): rock(0),
                                       (3, 7): rock(1)})
    obs = observe_world(world, spec, Pose(1, 2, 3), RoverMap(4, 4, SUB), np.random.default_rng(0))
    # (3, 7): p = q = -2.5: along 3.54, across 0: in
    assert {i.pos for i in obs.instances} == {(5, 9), (4, 9), (3, 7)}


def test_new_subcells_only_count_once(perfect: knowledge.KnowledgeModel) -> None:
    world = hand_world(perfect, 3, 4, INSIDE)
    belief = Belief(perfect, 3, 4)
    rmap = RoverMap(3, 4, SUB)
    assimilate(belief, rmap, observe_world(world, CAMERA, POSE, rmap, np.random.default_rng(0)))
    # one cell further east: sx = 8..13, sy = 4..7; sx = 8, 9 were searched already
    obs = observe_world(world, CAMERA, Pose(1, 1, 0), rmap, np.random.default_rng(1))
    assert obs.searched == {(1, 2): 8, (1, 3): 8}
    assert [i.pos for i in obs.instances] == [(9, 7)]  # seen again: readings are taken again


def test_detection_and_false_detection(perfect: knowledge.KnowledgeModel) -> None:
    world = hand_world(perfect, 3, 4, INSIDE)
    blind = SensorSpec("camera", "camera", "footprint", 1.0, Footprint(6, 4, 2), detection=0.0)
    obs = observe_world(world, blind, POSE, RoverMap(3, 4, SUB), np.random.default_rng(0))
    assert obs.instances == [] and obs.searched == {(1, 1): 16, (1, 2): 8}
    ghosts = SensorSpec("camera", "camera", "footprint", 1.0, Footprint(6, 4, 2), false_detection=1.0)
    obs = observe_world(world, ghosts, POSE, RoverMap(3, 4, SUB), np.random.default_rng(0))
    # every one of the 24 sub-cells now reports a rock: the 3 real ones and 21 false ones
    assert sorted(i.pos for i in obs.instances) == sorted(FOOTPRINT)
    for inst in obs.instances:
        assert inst.cell == (inst.pos[1] // SUB, inst.pos[0] // SUB)


def test_uv_reads_the_rovers_own_cell(perfect: knowledge.KnowledgeModel, mars: knowledge.KnowledgeModel,
                                      mars_pack: Path) -> None:
    world = hand_world(perfect, 3, 4, {}, B=1)
    world.cells["B"][2, 3] = 2
    obs = observe_world(world, UV, Pose(3, 2, 5), RoverMap(3, 4, SUB), np.random.default_rng(0))
    assert obs.cell == (2, 3) and obs.cell_values == {"U": 2} and obs.instances == []
    assert obs.summary() == {"sensor": "uv", "readings": {"U": 2}}
    # the noisy Mars UV sensor: readings of B = high follow the row 'high' of its CPT
    raw = yaml.safe_load((mars_pack / "knowledge.yaml").read_text(encoding="utf-8"))
    row = np.array(list(raw["sensors"]["uv"]["readings"]["U"]["cpt"]["high"].values()))
    noisy = hand_world(mars, 3, 4, {}, B=2)
    rng = np.random.default_rng(7)
    counts = np.bincount([observe_world(noisy, UV, Pose(1, 1, 0), RoverMap(3, 4, SUB), rng).cell_values["U"]
                          for _ in range(3000)], minlength=3)
    expected = 3000 * row
    assert ((counts - expected) ** 2 / expected).sum() < 18.4  # chi-square, 2 dof, p = 1e-4


# -- assimilation --------------------------------------------------------------------------
def test_assimilate_marks_the_footprint_searched_and_adds_the_rocks(perfect: knowledge.KnowledgeModel) -> None:
    world = hand_world(perfect, 3, 4, {**INSIDE, **OUTSIDE})
    belief, rmap = Belief(perfect, 3, 4), RoverMap(3, 4, SUB)
    h0 = belief.entropy()
    obs = observe_world(world, CAMERA, POSE, rmap, np.random.default_rng(0))
    dh = assimilate(belief, rmap, obs)
    assert {tuple(p) for p in np.argwhere(rmap.searched)[:, ::-1].tolist()} == FOOTPRINT
    assert set(rmap.known) == {("rock", 4, 4), ("rock", 6, 5), ("rock", 9, 7)}
    assert belief.n_instances("rock", (1, 1)) == 2 and belief.n_instances("rock", (1, 2)) == 1
    assert belief.n_instances("rock", (0, 0)) == 0
    assert dh == pytest.approx(belief.entropy() - h0, abs=1e-9) and dh < 0


@pytest.mark.parametrize("kernels", [False, True])
def test_a_rock_seen_twice_is_one_instance(perfect: knowledge.KnowledgeModel, kernels: bool) -> None:
    model = perfect if kernels else perfect.without_kernels()
    world = hand_world(model, 3, 4, INSIDE)
    belief, rmap = Belief(model, 3, 4), RoverMap(3, 4, SUB)
    first = assimilate(belief, rmap, observe_world(world, CAMERA, POSE, rmap, np.random.default_rng(0)))
    known = dict(rmap.known)
    marg = belief.marg.copy()
    # the same view again: the same rocks, nothing new searched
    obs = observe_world(world, CAMERA, POSE, rmap, np.random.default_rng(1))
    assert obs.searched == {} and len(obs.instances) == 3
    again = assimilate(belief, rmap, obs)
    assert rmap.known == known
    assert belief.n_instances("rock", (1, 1)) == 2 and belief.n_instances("rock", (1, 2)) == 1
    assert first < -1e-3
    if not kernels:
        # a noiseless camera reading the same features again changes nothing (docs/model.md section 7)
        assert again == pytest.approx(0.0, abs=1e-12)
        np.testing.assert_allclose(belief.marg, marg, atol=1e-12)
    else:
        # with kernels the rock's messages are recomputed against its neighbours' newer
        # cavities, a small correction; counting the view twice would repeat the first change
        assert abs(again) < 0.1 * abs(first)


def _exact_after_two_views(model: knowledge.KnowledgeModel, cell: tuple[int, int],
                           views: list[dict[str, int]]) -> tuple[np.ndarray, np.ndarray]:
    """P(L | readings) and P(R | readings) at ``cell`` by pgmpy's variable elimination, with
    one rock in ``cell`` read once per view (the k-th view is reading copy ``@k``)."""
    tiled = model.tile(1, 2)
    tiled.add_instance("rock", cell)
    for _ in views[1:]:
        for z in READINGS:
            tiled.add_reading(z, cell, 0)
    net = tiled.to_pgmpy()
    evidence = {}
    for k, view in enumerate(views):
        for z, value in view.items():
            evidence[node_name(z, cell, 0, k)] = model.variables[z].states[value]
    ve = VariableElimination(net)
    out = []
    for var, inst in (("L", None), ("R", 0)):
        name = node_name(var, cell, inst)
        q = ve.query([name], evidence=evidence, show_progress=False)
        out.append(np.array([q.get_value(**{name: s}) for s in model.variables[var].states]))
    return out[0], out[1]


def test_a_second_view_combines_exactly(mars: knowledge.KnowledgeModel) -> None:
    model = mars.without_kernels()
    # one rock at sub-cell (5, 1) of cell (0, 1); the rover looks east from (0, 0) (it sees
    # sx = 2..7) and west from (1, 0) (sx = 0..5): two views of the same rock, noisy camera
    world = hand_world(model, 1, 2, {(5, 1): rock(1, 2, 0, 2)})
    cam = SensorSpec("camera", "camera", "footprint", 1.0, Footprint(6, 4, 0))
    belief, rmap = Belief(model, 1, 2), RoverMap(1, 2, SUB)
    rng = np.random.default_rng(5)
    views = []
    for pose in (Pose(0, 0, 0), Pose(1, 0, 4)):
        obs = observe_world(world, cam, pose, rmap, rng)
        assert [i.pos for i in obs.instances] == [(5, 1)]
        views.append(obs.instances[0].values)
        assimilate(belief, rmap, obs)
    assert belief.n_instances("rock", (0, 1)) == 1
    exact_l, exact_r = _exact_after_two_views(model, (0, 1), views)
    np.testing.assert_allclose(belief.marginal("L", (0, 1)), exact_l, atol=1e-9)
    np.testing.assert_allclose(belief.marginal("R", (0, 1), 0), exact_r, atol=1e-9)
    # the other cell holds no evidence: it keeps the prior
    np.testing.assert_allclose(belief.marginal("L", (0, 0)), model.variables["L"].table, atol=1e-12)
    # and the second view mattered: one view alone gives another posterior
    one_l, _ = _exact_after_two_views(model, (0, 1), views[:1])
    assert np.abs(one_l - exact_l).max() > 1e-6


# -- the JSON form -------------------------------------------------------------------------
def _observations(perfect: knowledge.KnowledgeModel) -> list[Observation]:
    world = hand_world(perfect, 3, 4, {**INSIDE, **OUTSIDE})
    rmap = RoverMap(3, 4, SUB)
    rng = np.random.default_rng(3)
    return [observe_world(world, CAMERA, POSE, rmap, rng), observe_world(world, UV, POSE, rmap, rng)]


def test_json_round_trip(perfect: knowledge.KnowledgeModel) -> None:
    for obs in _observations(perfect):
        back = observation_from_json(json.loads(json.dumps(observation_to_json(obs))))
        assert back.sensor == obs.sensor and back.cell == obs.cell
        assert back.searched == obs.searched
        assert back.instances == obs.instances
        assert back.cell_values == obs.cell_values
        want = np.zeros((0, 2)) if obs.covered is None else obs.covered
        assert back.covered is not None and np.array_equal(back.covered, want)
        assert back.summary() == obs.summary()
        assert observation_to_json(back) == observation_to_json(obs)


def test_a_round_tripped_observation_updates_the_belief_alike(perfect: knowledge.KnowledgeModel) -> None:
    beliefs = []
    for transform in (lambda o: o, lambda o: observation_from_json(json.loads(json.dumps(observation_to_json(o))))):
        belief, rmap = Belief(perfect, 3, 4), RoverMap(3, 4, SUB)
        for obs in _observations(perfect):
            assimilate(belief, rmap, transform(obs))
        beliefs.append((belief, rmap))
    (b1, m1), (b2, m2) = beliefs
    np.testing.assert_array_equal(b1.marg, b2.marg)
    assert np.array_equal(m1.searched, m2.searched) and m1.known == m2.known


@pytest.mark.parametrize("bad", [{}, {"sensor": "camera"}, {"sensor": "camera", "cell": [1]},
                                 {"sensor": "camera", "cell": [0, 0], "instances": [{"plate": "rock"}]}])
def test_a_malformed_observation_is_a_clear_error(bad: dict) -> None:
    with pytest.raises(GeoplanError, match="not an observation"):
        observation_from_json(bad)


def test_instance_reading_values_survive_json() -> None:
    obs = Observation("camera", (0, 1), {(0, 2): 5}, np.array([[8, 1]]),
                      [InstanceReading("rock", (8, 1), (0, 2), {"Z_size": 2})], {})
    data = json.loads(json.dumps(observation_to_json(obs)))
    assert data["searched"] == [[0, 2, 5]] and data["covered"] == [[8, 1]]
    assert observation_from_json(data).instances[0] == InstanceReading("rock", (8, 1), (0, 2), {"Z_size": 2})


# -- readings sampled from the belief ---------------------------------------------------------
def _snapshot(belief: Belief) -> dict[str, np.ndarray]:
    return {k: v.copy() for k, v in belief.to_arrays().items()}


def _same_belief(a: dict[str, np.ndarray], b: dict[str, np.ndarray]) -> bool:
    return a.keys() == b.keys() and all(np.array_equal(a[k], b[k]) for k in a)


def _mars_state(mars: knowledge.KnowledgeModel) -> tuple[Belief, RoverMap]:
    """A belief and map after one real view, so that known rocks are in the next footprints."""
    world = hand_world(mars, 3, 4, INSIDE)
    belief, rmap = Belief(mars, 3, 4), RoverMap(3, 4, SUB)
    assimilate(belief, rmap, observe_world(world, CAMERA, POSE, rmap, np.random.default_rng(0)))
    return belief, rmap


@pytest.mark.parametrize("spec,pose", [(CAMERA, Pose(1, 1, 0)), (CAMERA, Pose(1, 2, 2)), (UV, Pose(1, 1, 0))])
def test_observe_belief_in_a_trial_changes_nothing(mars: knowledge.KnowledgeModel, spec: SensorSpec,
                                                   pose: Pose) -> None:
    belief, rmap = _mars_state(mars)
    before, searched, known, by_cell = _snapshot(belief), rmap.searched.copy(), dict(rmap.known), dict(rmap.by_cell)
    rng = np.random.default_rng(11)
    changed = False
    for _ in range(5):
        with belief.trial():
            obs, dh = observe_belief(belief, rmap, spec, pose, rng, update_map=False)
            changed |= not np.array_equal(belief.marg, before["marg"])
            assert dh == pytest.approx(belief.entropy() - float(before["ent"].sum()), abs=1e-9)
        assert _same_belief(_snapshot(belief), before)
        assert np.array_equal(rmap.searched, searched) and rmap.known == known and rmap.by_cell == by_cell
    assert changed  # the trial did fold readings in before undoing them


def test_observe_belief_reads_the_known_rocks_in_view(mars: knowledge.KnowledgeModel) -> None:
    belief, rmap = _mars_state(mars)
    # the first view again: all 24 sub-cells searched, so only the 3 known rocks are read
    with belief.trial():
        obs, _ = observe_belief(belief, rmap, CAMERA, POSE, np.random.default_rng(0), update_map=False)
    assert sorted(i.pos for i in obs.instances) == sorted(INSIDE)
    assert obs.searched == {}
    for inst in obs.instances:
        assert set(inst.values) == set(READINGS)


def test_observe_belief_with_the_map_adds_the_sampled_rocks(mars: knowledge.KnowledgeModel) -> None:
    belief, rmap = _mars_state(mars)
    b, m = belief.copy(), rmap.copy()
    pose = Pose(1, 1, 0)  # sx = 8..13, sy = 4..7: 16 new sub-cells, (9, 7) known
    cov = coverage(CAMERA, pose, m)
    new = {tuple(p) for arr in cov.new.values() for p in arr.tolist()}
    assert len(new) == 16
    obs, _ = observe_belief(b, m, CAMERA, pose, np.random.default_rng(4), update_map=True)
    assert obs.searched == {(1, 2): 8, (1, 3): 8}
    assert m.searched.sum() == rmap.searched.sum() + 16
    added = set(m.known) - set(rmap.known)
    assert len(added) == len(obs.instances) - 1  # every instance read but the known (9, 7)
    assert {(sx, sy) for _, sx, sy in added} <= new
    assert sum(b.n_instances("rock", c) for c in [(1, 2), (1, 3)]) == 1 + len(added)
    # the original belief and map were not touched
    assert rmap.searched.sum() == 24 and belief.n_instances("rock", (1, 3)) == 0


def test_sampled_rock_counts_follow_the_density(mars: knowledge.KnowledgeModel) -> None:
    # 24 fresh sub-cells with the pack's density p: the number of sampled rocks is Binomial(24, p)
    p = float(mars.plates["rock"].density.probability[0])
    belief, rmap = Belief(mars, 3, 4), RoverMap(3, 4, SUB)
    rng = np.random.default_rng(2)
    counts = []
    for _ in range(2000):
        with belief.trial():
            obs, _ = observe_belief(belief, rmap, CAMERA, POSE, rng, update_map=False)
        counts.append(len(obs.instances))
    mean, sd = 24 * p, np.sqrt(24 * p * (1 - p) / 2000)
    assert abs(np.mean(counts) - mean) < 5 * sd
