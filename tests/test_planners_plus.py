"""The stronger planners: ``greedy_plus`` (exact local gains against brute-force enumeration,
duplicate views read once, the best gain per cost on the tiny domain) and ``lookahead``
(its compiled coverage values against the footprint geometry, same seed same log on Mars)."""

from __future__ import annotations

import itertools
import json
import math
from pathlib import Path
from typing import Any

import numpy as np
import pytest

import knowledge
from geoplan.footprint import footprint_subcells
from geoplan.mission import Mission, load_mission
from geoplan.planners import MissionState, make_planner
from geoplan.planners._coverage import best_continuation, view_value
from geoplan.planners.greedy_plus import GainEstimator, GreedyPlusPlanner, exact_local_gain, observation_key
from geoplan.rover import Pose, apply_motion
from geoplan.sensors import RoverMap
from geoplan.simulate import run_mission
from knowledge.inference import Belief, new_belief

from test_planners import P_B, PRIOR, _exact_scores, gain_outcomes, mean_sd, tiny_mission, tiny_state


def _entropy(p: np.ndarray) -> float:
    p = p[p > 0]
    return float(-(p * np.log2(p)).sum())


def brute_force_uv_gain(model: knowledge.KnowledgeModel, rows: int, cols: int, cell: tuple[int, int]) -> float:
    """E_U[sum_n H(L_n) - sum_n H(L_n | U)] of one UV reading at ``cell`` from the prior, by
    enumerating every joint state of the grid's L (B | L through the kernel's window mixture,
    U | B the sensor's table)."""
    L, B, U = model.variables["L"], model.variables["B"], model.variables["U"]
    prior = np.asarray(L.table, dtype=float)
    K = len(prior)
    cpt_b = np.asarray(B.table, dtype=float)      # [B, L]
    cpt_u = np.asarray(U.table, dtype=float)      # [U, B]
    assert B.kernel is not None
    win, w = B.kernel.window(cell, rows, cols)
    cells = [(r, c) for r in range(rows) for c in range(cols)]
    shape = [cpt_u.shape[0]] + [K] * len(cells)
    joint: np.ndarray = np.zeros(shape)
    for states in itertools.product(range(K), repeat=len(cells)):
        p_l = math.prod(prior[s] for s in states)
        by_cell = dict(zip(cells, states))
        p_b = sum(wj * cpt_b[:, by_cell[cj]] for cj, wj in zip(win, w))
        index: tuple[Any, ...] = (slice(None), *states)
        joint[index] = p_l * (cpt_u @ p_b)
    h0 = len(cells) * _entropy(prior)
    gain = 0.0
    for u in range(joint.shape[0]):
        pu = joint[u].sum()
        post = joint[u] / pu
        h = 0.0
        for i in range(len(cells)):
            axes = tuple(j for j in range(len(cells)) if j != i)
            h += _entropy(post.sum(axis=axes))
        gain += pu * (h0 - h)
    return gain


@pytest.mark.parametrize("rows,cols,cell", [(1, 1, (0, 0)), (2, 2, (0, 1)), (2, 3, (1, 1))])
def test_exact_uv_gain_matches_brute_force(mars_pack: Path, rows: int, cols: int, cell: tuple[int, int]) -> None:
    model = knowledge.load(mars_pack)
    mission = load_mission(mars_pack / "mission.yaml")
    belief = Belief(model, rows, cols)
    state = MissionState(mission, Pose(cell[1], cell[0], 0), 10.0, belief, RoverMap(rows, cols, 2))
    before = belief.to_arrays()
    exact = exact_local_gain(state, "uv", cell)
    assert exact is not None
    assert exact == pytest.approx(brute_force_uv_gain(model, rows, cols, cell), abs=1e-9)
    assert exact > 0.01
    after = belief.to_arrays()  # the enumeration leaves the belief as it was
    assert all(np.array_equal(before[k], after[k]) for k in before)


def test_exact_uv_gain_on_the_tiny_domain(tmp_path: Path) -> None:
    mission = tiny_mission(tmp_path, 2)
    state = tiny_state(mission)
    want = mean_sd(gain_outcomes(PRIOR, P_B))[0]
    assert exact_local_gain(state, "uv", (0, 0)) == pytest.approx(want, abs=1e-12)
    # a noiseless reading once made: reading it again teaches nothing
    state.belief.update("U", (0, 0), "hi")
    assert exact_local_gain(state, "uv", (0, 0)) == pytest.approx(0.0, abs=1e-12)


@pytest.mark.parametrize("uv_cost,best_sensor", [(2, "uv"), (8, "camera")])
def test_greedy_plus_picks_the_best_gain_per_cost(tmp_path: Path, uv_cost: float, best_sensor: str) -> None:
    mission = tiny_mission(tmp_path, uv_cost)
    exact = _exact_scores(mission, {(0, 0): PRIOR, (0, 1): PRIOR})
    planner = GreedyPlusPlanner(mission, np.random.default_rng(0), samples=400)
    chosen = planner.plan(tiny_state(mission))
    assert chosen.sensor == best_sensor
    assert exact[chosen.name] == pytest.approx(max(exact.values()))
    for name, score in planner.last_scores:
        tol = 1e-9 if name.endswith("+uv") else 0.03  # the UV exact, the camera sampled
        assert abs(score - exact[name]) < tol, (name, score, exact[name])


def test_duplicate_views_are_estimated_once(mars_pack: Path) -> None:
    mission = load_mission(mars_pack / "mission.yaml")
    state = MissionState(mission, Pose(20, 20, 0), 50.0, Belief(mission.model, 40, 40), RoverMap(40, 40, 20))
    acts = mission.actions
    rotate_uv = [i for i, a in enumerate(acts) if a.sensor == "uv" and a.motion.advance == 0]
    assert len(rotate_uv) == 4
    assert len({observation_key(mission, state, i) for i in rotate_uv}) == 1
    est = GainEstimator(state, np.random.default_rng(0), samples=2)
    gains = [est.gain(i) for i in range(len(acts))]
    assert est.evaluations == len(acts) - 3  # the four UV actions that stay read one cell
    assert len({gains[i] for i in rotate_uv}) == 1


def test_common_random_numbers_give_the_same_draws(mars_pack: Path) -> None:
    # the same seed draws the same view: an action's estimate does not depend on which
    # actions were estimated before it
    mission = load_mission(mars_pack / "mission.yaml")

    def state() -> MissionState:
        return MissionState(mission, Pose(20, 20, 0), 50.0, Belief(mission.model, 40, 40), RoverMap(40, 40, 20))

    cam = [i for i, a in enumerate(mission.actions) if a.sensor == "camera"]
    a = GainEstimator(state(), np.random.default_rng(5), samples=4)
    b = GainEstimator(state(), np.random.default_rng(5), samples=4)
    forward = [a.gain(i) for i in cam]
    backward = [b.gain(i) for i in reversed(cam)][::-1]
    assert forward == backward


def _grid_weights(rows: int, cols: int, seed: int) -> np.ndarray:
    return np.random.default_rng(seed).random((rows, cols))


def _python_view(pose: Pose, mission: Mission, searched: np.ndarray, weight: np.ndarray) -> tuple[float, np.ndarray]:
    fp = mission.sensors["camera"].footprint
    assert fp is not None
    sub = footprint_subcells(pose, fp, mission.subgrid, mission.rows, mission.cols)
    fresh = sub[~searched[sub[:, 1], sub[:, 0]]]
    return float(weight[fresh[:, 1] // mission.subgrid, fresh[:, 0] // mission.subgrid].sum()), fresh


def test_coverage_values_match_the_footprint_geometry(mars_pack: Path) -> None:
    mission = load_mission(mars_pack / "mission.yaml")
    rows, cols, sub = mission.rows, mission.cols, mission.subgrid
    weight = _grid_weights(rows, cols, 0)
    searched = np.zeros((rows * sub, cols * sub), dtype=bool)
    searched[300:420, 350:500] = True
    fp = mission.sensors["camera"].footprint
    assert fp is not None
    arr = np.array([fp.along, fp.across, fp.offset])
    for pose in [Pose(20, 20, h) for h in range(8)] + [Pose(0, 0, 4), Pose(39, 39, 7), Pose(17, 16, 1)]:
        want: float | tuple[float, float]
        want, _ = _python_view(pose, mission, searched, weight)
        assert view_value(pose.x, pose.y, pose.heading, arr, searched, weight, sub) == pytest.approx(want, abs=1e-9)
    # the best two-step continuation against enumeration in Python: with one cost per action
    # the largest discounted value, charged two steps; with unequal costs (and a budget that
    # rules out the dearest pairs) the path of the best rate (g0 + rate V) / (c0 + C)
    acts = mission.actions
    use = np.array([a.sensor == "camera" for a in acts])
    turn = np.array([a.motion.turn for a in acts], dtype=np.int64)
    adv = np.array([a.motion.advance for a in acts], dtype=np.int64)
    fps = np.tile(arr, (len(acts), 1))
    obstacles = np.zeros((rows, cols), dtype=bool)
    start = Pose(20, 21, 2)
    paths = []   # (V, cost, [actions]) of every path of one or two camera actions
    for a1 in [i for i in range(len(acts)) if use[i]]:
        p1 = apply_motion(start, acts[a1].motion)
        v1, fresh = _python_view(p1, mission, searched, weight)
        paths.append((v1, [a1]))
        work = searched.copy()
        work[fresh[:, 1], fresh[:, 0]] = True
        for a2 in [i for i in range(len(acts)) if use[i]]:
            v2, _ = _python_view(apply_motion(p1, acts[a2].motion), mission, work, weight)
            paths.append((v1 + 0.5 * v2, [a1, a2]))
    before = searched.copy()
    ones = np.ones(len(acts))
    got_v, got_c = best_continuation(start.x, start.y, start.heading, 2, 0.5, searched, weight, sub, obstacles, turn,
                                     adv, fps, use, ones, 10.0, 0.3, 1.0, 0.7, 1.0)
    assert got_v == pytest.approx(max(v for v, _ in paths), abs=1e-9)
    assert got_c == 2.0
    assert np.array_equal(searched, before)  # the search leaves the map as it was
    costs = np.array([1.0 + 0.4 * i for i in range(len(acts))])
    g0, c0, rate, pad, left = 0.3, 1.0, 0.7, 1.0, 4.0
    want_s, want = -1.0, (0.0, 0.0)
    for v, seq in paths:
        c = float(costs[seq].sum())
        if c > left + 1e-9:
            continue
        charged = c + (2 - len(seq)) * pad
        score = (g0 + rate * v) / (c0 + charged)
        if score > want_s + 1e-12:
            want_s, want = score, (v, charged)
    assert any(float(costs[seq].sum()) > left for _, seq in paths)  # the budget rules some out
    got_v, got_c = best_continuation(start.x, start.y, start.heading, 2, 0.5, searched, weight, sub, obstacles, turn,
                                     adv, fps, use, costs, left, g0, c0, rate, pad)
    assert (got_v, got_c) == pytest.approx(want, abs=1e-9)
    assert np.array_equal(searched, before)


@pytest.mark.parametrize("planner", ["greedy_plus", "lookahead"])
def test_same_seed_same_mission_on_mars(mars_pack: Path, planner: str) -> None:
    mission = load_mission(mars_pack / "mission.yaml").with_budget(6)
    a = run_mission(mission, planner, seed=4)
    b = run_mission(mission, planner, seed=4)
    assert json.dumps(a.log, sort_keys=True) == json.dumps(b.log, sort_keys=True)
    assert a.log["final"]["information_gain"] > 0
    c = run_mission(mission, planner, seed=5)
    assert c.log["start"] != a.log["start"] or c.log != a.log


def test_lookahead_depth_zero_is_greedy_plus(mars_pack: Path) -> None:
    mission = load_mission(mars_pack / "mission.yaml").with_budget(5)
    a = run_mission(mission, "lookahead", seed=2, options={"depth": 0})
    b = run_mission(mission, "greedy_plus", seed=2)
    assert [s["action"] for s in a.log["steps"]] == [s["action"] for s in b.log["steps"]]


def test_options_are_checked(mars_pack: Path) -> None:
    from geoplan.planners import PlannerError

    mission = load_mission(mars_pack / "mission.yaml")
    with pytest.raises(PlannerError, match="did you mean 'depth'"):
        make_planner("lookahead", mission, np.random.default_rng(0), dpth=2)
    with pytest.raises(PlannerError, match="out of range"):
        make_planner("greedy_plus", mission, np.random.default_rng(0), samples=0)


def test_lookahead_looks_ahead_where_driving_costs() -> None:
    # on the agriculture pack every motion costs budget: the continuation still counts (with
    # the path's own cost), so lookahead's scores are not greedy_plus's
    root = Path(__file__).resolve().parents[1] / "domains" / "agriculture"
    mission = load_mission(root / "mission.yaml").with_budget(15)

    def state() -> MissionState:
        return MissionState(mission, Pose(7, 7, 0), 15.0, new_belief(mission.model, mission.rows, mission.cols),
                            RoverMap(mission.rows, mission.cols, mission.subgrid))

    look: Any = make_planner("lookahead", mission, np.random.default_rng(3))
    plus: Any = make_planner("greedy_plus", mission, np.random.default_rng(3))
    look.plan(state())
    plus.plan(state())
    assert look.diagnostics()["rate"] > 0
    a, b = dict(look.diagnostics()["scores"]), dict(plus.diagnostics()["scores"])
    assert a.keys() == b.keys()
    moved = [k for k in a if "camera" in k and not math.isclose(a[k], b[k], rel_tol=1e-9)]
    assert moved, "the look-ahead changed no camera action's score"
