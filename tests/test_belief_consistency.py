"""Consistent beliefs (issue 8, item 2): the mission's belief is a converged fixed point of its
evidence, and nothing but evidence moves it.

1. A flat reading (every likelihood equal), inserted at random steps of seeded Mars missions,
   changes nothing: no propagation, the same arrays, the same joint target entropy (1e-9).
2. The same readings in two random orders, refined, agree within 1e-4 -- outside the worlds
   where loopy BP has two fixed points (a refine from the prior and one from random messages
   end more than 1e-4 apart); those are counted and reported.
3. On 2x2 and 3x3 Mars missions each step's change of the logged information gain matches
   exact inference (pgmpy variable elimination on the expanded network) within 0.01 bits: as
   missions run (the general engine's exact solver, docs/model.md section 8.7) to 1e-8; with
   loopy BP (the tree engine, or the exact solver off) within 0.01 bits on most missions, and
   the missions where loopy BP's own error exceeds that (benchmarks/step_gain_accuracy.py
   finds them) are strict xfails.
4. The final gain and accuracy of ``mission.json`` equal those of a belief rebuilt from
   scratch from the mission's evidence and refined, within 0.1%, for every planner.
5. Greedy's sampled gain of readings that are all flat is 0 (1e-9) from a converged belief
   that holds evidence.
"""

from __future__ import annotations

import functools
from pathlib import Path

import numpy as np
import pytest
import yaml

import knowledge
from geoplan.mission import Mission, load_mission
from geoplan.planners import MissionState, available_planners
from geoplan.planners.builtin import expected_gain
from geoplan.sensors import RoverMap, assimilate
from geoplan.simulate import run_mission
from knowledge.inference import AnyBelief, ClusterBelief, new_belief

from consistency import exact_entropy, rebuild_difference, tiled_evidence
from engine_strategies import mars_scenario
from missions import mars_text, small_text

ENGINES = ("tree", "cluster")
TINY_FOOTPRINT = "{along: 25, across: 20, offset: 5}"


def write_mission(folder: Path, text: str) -> Mission:
    path = folder / "mission.yaml"
    path.write_text(text, encoding="utf-8")
    return load_mission(path)


def grid_mission(mars_pack: Path, folder: Path, n: int, budget: float) -> Mission:
    """An n x n Mars mission of 10 x 10 sub-cells per cell (about one rock per cell)."""
    return write_mission(folder, mars_text(mars_pack, rows=n, cols=n, subgrid=10, regions=max(n // 2, 1),
                                           footprint=TINY_FOOTPRINT, budget=budget, name=f"mars-{n}x{n}"))


@pytest.fixture(scope="module")
def small(mars_pack: Path, tmp_path_factory: pytest.TempPathFactory) -> Mission:
    """The scaled-down Mars mission (12 x 12 cells)."""
    return write_mission(tmp_path_factory.mktemp("small"), small_text(mars_pack, budget=15))


@pytest.fixture(scope="module")
def four(mars_pack: Path, tmp_path_factory: pytest.TempPathFactory) -> Mission:
    return grid_mission(mars_pack, tmp_path_factory.mktemp("four"), 4, 30)


def on_engine(monkeypatch: pytest.MonkeyPatch, engine: str) -> None:
    """Make ``run_mission`` hold its belief on ``engine`` ('auto' leaves it alone; 'loopy' is the
    general engine without its exact solver)."""
    if engine != "auto":
        import geoplan.simulate

        monkeypatch.setattr(geoplan.simulate, "new_belief", lambda *a, **k: new_belief(*a, **{**k, "engine": engine}))


def options_for(planner: str) -> dict | None:
    return {"mcts": {"iterations": 20}, "greedy": {"samples": 3}}.get(planner)


def snapshot(belief: AnyBelief) -> dict[str, np.ndarray]:
    return {k: np.array(v, copy=True) for k, v in belief.to_arrays().items()}


def assert_identical(before: dict[str, np.ndarray], after: dict[str, np.ndarray], what: str) -> None:
    assert before.keys() == after.keys(), what
    for k in before:
        assert np.array_equal(before[k], after[k]), f"{what}: array '{k}' changed"


# -- 1. flat readings ---------------------------------------------------------------------------
def _flat_readings(belief: AnyBelief, rmap: RoverMap, rng: np.random.Generator) -> list[tuple[str, tuple, dict, int | None]]:
    """Flat readings of things the belief knows: a known rock's camera readings (and a latent
    feature), a cell's UV reading and its UV-reflective material; each likelihood constant."""
    rows, cols = belief.rows, belief.cols
    out: list[tuple[str, tuple, dict, int | None]] = []
    cell = (int(rng.integers(rows)), int(rng.integers(cols)))
    c = float(rng.uniform(0.05, 3.0))
    out.append(("U", cell, {"U": [c, c, c]}, None))
    out.append(("B", cell, {"B": np.full(3, 0.5)}, None))
    if rmap.known:
        keys = sorted(rmap.known)
        plate, sx, sy = keys[int(rng.integers(len(keys)))]
        rcell = (sy // rmap.subgrid, sx // rmap.subgrid)
        i = rmap.known[(plate, sx, sy)]
        out.append(("rock view", rcell, {"Z_colour": [1.0, 1.0, 1.0], "Z_size": [0.2, 0.2, 0.2],
                                         "Z_circularity": [c, c, c]}, i))
        out.append(("rock feature", rcell, {"F_colour": [0.7, 0.7, 0.7]}, i))
    return out


@pytest.mark.parametrize("engine", ENGINES)
@pytest.mark.parametrize("seed", [0, 1, 2])
def test_flat_reading_changes_nothing(four: Mission, engine: str, seed: int) -> None:
    result = run_mission(four, "random", seed=seed)
    model = four.model
    belief = new_belief(model, four.rows, four.cols, engine=engine)
    rmap = RoverMap(four.rows, four.cols, four.subgrid)
    rng = np.random.default_rng(100 + seed)
    steps = [o for o in result.observations if o is not None]
    assert steps, "the mission read nothing"
    inserted = 0
    checked_rock = False
    for k, obs in enumerate(steps):
        assimilate(belief, rmap, obs)
        belief.converge()
        if rng.random() > 0.5 and k != len(steps) - 1:
            continue
        for what, cell, readings, inst in _flat_readings(belief, rmap, rng):
            before, h0 = snapshot(belief), belief.entropy()
            if isinstance(belief, ClusterBelief):
                belief.last_updates = -1
            dh = belief.update_view(cell, readings, instance=inst)
            assert abs(dh) <= 1e-9 and abs(belief.entropy() - h0) <= 1e-9, f"{what}: entropy moved by {dh}"
            assert_identical(before, snapshot(belief), f"a flat {what} reading at step {k} ({engine})")
            if isinstance(belief, ClusterBelief):
                assert belief.last_updates == -1, f"a flat {what} reading propagated {belief.last_updates} updates"
            # one reading at a time too, through update()
            for variable, value in readings.items():
                assert abs(belief.update(variable, cell, value, instance=inst)) <= 1e-9
            assert_identical(before, snapshot(belief), f"a flat {what} reading by update() ({engine})")
            checked_rock |= what == "rock view"
            inserted += 1
    assert inserted >= 2
    assert checked_rock or not rmap.known
    # the control: a reading that is not flat does propagate
    before = snapshot(belief)
    if isinstance(belief, ClusterBelief):
        belief.last_updates = -1
    belief.update("U", (0, 0), [1.0, 0.5, 0.25])
    assert not all(np.array_equal(before[k], v) for k, v in snapshot(belief).items() if k in before)
    if isinstance(belief, ClusterBelief):
        assert belief.last_updates > 0


@pytest.mark.parametrize("engine", ["tree", "cluster"])  # converge() is local: nothing moved, nothing re-sent
def test_flat_reading_as_a_mission_step(four: Mission, engine: str) -> None:
    """A flat reading folded in as a step of its own, converged as the mission converges
    every step, leaves the joint target entropy where it was (1e-9)."""
    result = run_mission(four, "fixed", seed=4)
    belief = new_belief(four.model, four.rows, four.cols, engine=engine)
    rmap = RoverMap(four.rows, four.cols, four.subgrid)
    rng = np.random.default_rng(7)
    worst = 0.0
    for obs in (o for o in result.observations if o is not None):
        assimilate(belief, rmap, obs)
        belief.converge()
        h0 = belief.entropy()
        m0 = belief.marginals_flat()
        for _, cell, readings, inst in _flat_readings(belief, rmap, rng):
            belief.update_view(cell, readings, instance=inst)
        belief.converge()
        worst = max(worst, abs(belief.entropy() - h0))
        assert worst <= 1e-9, f"flat readings plus converge() moved the entropy by {worst:.3g} bits"
        assert np.abs(belief.marginals_flat() - m0).max() <= 1e-9


@pytest.mark.parametrize("engine", ENGINES)
def test_flat_reading_of_a_new_rock(four: Mission, engine: str) -> None:
    """A new rock of which nothing is known, read flat, carries no information either."""
    result = run_mission(four, "random", seed=5)
    belief = new_belief(four.model, four.rows, four.cols, engine=engine)
    rmap = RoverMap(four.rows, four.cols, four.subgrid)
    for obs in (o for o in result.observations if o is not None):
        assimilate(belief, rmap, obs)
    belief.converge()
    h0, m0 = belief.entropy(), belief.marginals_flat()
    for cell in [(0, 0), (1, 2), (3, 3)]:
        i = belief.add_instance("rock", cell)
        dh = belief.update_view(cell, {"Z_colour": [1, 1, 1], "Z_size": [2, 2, 2]}, instance=i)
        dh += belief.survey("rock", cell, 5, found=1)  # the Mars density does not depend on L
        assert abs(dh) <= 1e-9
    assert abs(belief.entropy() - h0) <= 1e-9
    assert np.abs(belief.marginals_flat() - m0).max() <= 1e-9


# -- 2. reading order -----------------------------------------------------------------------------
def _events_of_mission(result) -> tuple[list[tuple[str, tuple[int, int], tuple[int, int]]], list[tuple]]:
    """A mission's evidence as instances (plate, cell, position) and readings (cell, values, position or None)."""
    instances: dict[tuple[int, int], tuple[str, tuple[int, int]]] = {}
    reads: list[tuple] = []
    for obs in result.observations:
        if obs is None:
            continue
        for r, v in obs.cell_values.items():
            reads.append((obs.cell, {r: v}, None))
        for inst in obs.instances:
            instances.setdefault(inst.pos, (inst.plate, inst.cell))
            reads.append((inst.cell, dict(inst.values), inst.pos))
    return [(pl, c, pos) for pos, (pl, c) in instances.items()], reads


def _events_of_scenario(sc) -> tuple[list, list]:
    instances = [("rock", cell, (cell, i)) for (_, cell), n in sorted(sc.instances.items()) for i in range(n)]
    reads = [(e.cell, {e.variable: e.value if isinstance(e.value, int) else np.asarray(e.value)},
              None if e.instance is None else (e.cell, e.instance)) for e in sc.events]
    return instances, reads


def _apply(model, rows: int, cols: int, engine: str, instances: list, reads: list,
           rng: np.random.Generator) -> AnyBelief:
    """Instances in a random order, then the readings in a random order, then refine()."""
    b = new_belief(model, rows, cols, engine=engine)
    index = {}
    for j in rng.permutation(len(instances)):
        plate, cell, key = instances[j]
        index[key] = b.add_instance(plate, cell)
    for j in rng.permutation(len(reads)):
        cell, values, key = reads[j]
        b.update_view(cell, values, instance=None if key is None else index[key])
    res = b.refine(tol=1e-10, max_iter=1000)
    assert res.converged, res
    return b


def _two_fixed_points(model, rows: int, cols: int, instances: list, reads: list, seed: int) -> float:
    """Largest difference between a refine from the prior and refines from random messages."""
    b = _apply(model, rows, cols, "cluster", instances, reads, np.random.default_rng(seed))
    assert isinstance(b, ClusterBelief)  # refine(rng=...) is the general engine's
    ref = b.marginals_flat()
    worst = 0.0
    for k in range(2):
        other = b.copy()
        other.refine(tol=1e-10, max_iter=1000, rng=np.random.default_rng([seed, k]))
        worst = max(worst, float(np.abs(other.marginals_flat() - ref).max()))
    return worst


@pytest.mark.parametrize("source", ["mission", "scenario"])
def test_reading_order_does_not_matter(four: Mission, source: str) -> None:
    model = four.model
    worlds = []
    if source == "mission":
        for seed in range(3):
            result = run_mission(four, "greedy", seed=seed, options={"samples": 2})
            worlds.append((four.rows, four.cols, *_events_of_mission(result)))
    else:
        for seed in range(16):  # 1-3 rocks per cell with random readings: mixed rocks in a cell
            n = 2 + seed % 2
            sc = mars_scenario(n, n, np.random.default_rng(seed), rocks=(1, 3), p_feature=0.8, p_repeat=0.3,
                               p_soft=0.25, p_uv=0.5)
            worlds.append((n, n, *_events_of_scenario(sc)))
    bistable, compared, worst = 0, 0, 0.0
    for w, (rows, cols, instances, reads) in enumerate(worlds):
        split = _two_fixed_points(model, rows, cols, instances, reads, seed=w)
        if split > 1e-4:
            bistable += 1
            print(f"\n{source} world {w}: refines from the prior and from random messages end {split:.3g} apart")
            continue
        for engine in ENGINES:
            a = _apply(model, rows, cols, engine, instances, reads, np.random.default_rng([w, 1]))
            b = _apply(model, rows, cols, engine, instances, reads, np.random.default_rng([w, 2]))
            d = float(np.abs(a.marginals_flat() - b.marginals_flat()).max())
            worst = max(worst, d)
            assert d <= 1e-4, f"{source} world {w}, {engine} engine: two reading orders differ by {d:.3g}"
        compared += 1
    print(f"\nreading order ({source}): {len(worlds)} worlds, {bistable} with two fixed points, "
          f"largest difference of the others {worst:.3g}")
    assert compared >= len(worlds) // 2, f"{bistable} of {len(worlds)} worlds have two fixed points"


# -- 3. exact inference, step by step ----------------------------------------------------------
LOOPY_ERROR = pytest.mark.xfail(strict=True, reason=(
    "loopy BP's own error (Mars pack 1.1.0), seen where the exact solver is switched off: the converged "
    "fixed point (unique here: refines from random messages end within 2e-10 of it, and both engines agree to "
    "1e-10) is 0.002-0.005 from exact marginals and overstates one step's gain by 0.010-0.018 bits. Of 20 seeds "
    "each (budget 20 at 2x2, 14 at 3x3; benchmarks/step_gain_accuracy.py --engines tree,loopy), steps beyond "
    "0.01 bits: tree engine 2x2 random 1 (seed 12), 2x2 greedy 1 (12), 3x3 random 1 (8), 3x3 greedy 2 (8); "
    "general engine 2x2 random 1 (12), 2x2 greedy 0, 3x3 random 1 (8), 3x3 greedy 2 (8); max 0.0181 (3x3 "
    "greedy seed 8 step 4, right90+camera: logs +0.6211 bits, variable elimination gives +0.6030)"))


@pytest.mark.parametrize("n,planner,seed,engine", [
    # the mission as it runs: on these grids the general engine, solved exactly
    (2, "greedy", 0, "auto"), (2, "random", 12, "auto"), (2, "greedy", 12, "auto"), (3, "greedy", 8, "auto"),
    (3, "random", 8, "auto"), (3, "random", 3, "auto"), (2, "mcts", 1, "auto"), (3, "mcts", 2, "auto"),
    # loopy BP (the tree engine, or the general engine without its exact solver): within 0.01 bits on
    # most missions, not all
    (2, "random", 1, "tree"), (3, "greedy", 0, "tree"), (2, "greedy", 5, "loopy"), (3, "random", 7, "loopy"),
    pytest.param(2, "random", 12, "tree", marks=LOOPY_ERROR), pytest.param(3, "greedy", 8, "tree", marks=LOOPY_ERROR),
    pytest.param(3, "random", 8, "loopy", marks=LOOPY_ERROR)])
def test_logged_gain_matches_exact_inference(mars_pack: Path, tmp_path: Path, monkeypatch: pytest.MonkeyPatch,
                                             n: int, planner: str, seed: int, engine: str) -> None:
    mission = grid_mission(mars_pack, tmp_path, n, budget=20 if n == 2 else 14)
    on_engine(monkeypatch, engine)
    result = run_mission(mission, planner, seed=seed, options=options_for(planner))
    assert result.belief.engine == ("tree" if engine == "tree" else "cluster")
    assert result.belief.is_exact == (engine == "auto")
    model, steps = mission.model, result.log["steps"]
    h0 = result.log["initial_entropy"]
    tiled, ev = tiled_evidence(model, n, n, [])
    assert abs(exact_entropy(tiled, ev) - h0) <= 1e-9
    exact_prev, logged_prev = h0, 0.0
    worst = 0.0
    for i, step in enumerate(steps):
        obs = result.observations[i]
        logged = step["information_gain"]
        if obs is None:
            assert logged == logged_prev
            continue
        tiled, ev = tiled_evidence(model, n, n, result.observations[: i + 1])
        exact_now = exact_entropy(tiled, ev)
        d = abs((logged - logged_prev) - (exact_prev - exact_now))
        worst = max(worst, d)
        assert d <= (1e-8 if engine == "auto" else 0.01), (f"step {i + 1} ({step['action']}): logged gain moved by {logged - logged_prev:.5f}, "
                           f"exact inference by {exact_prev - exact_now:.5f} bits")
        exact_prev, logged_prev = exact_now, logged
    assert len([o for o in result.observations if o is not None]) >= 3
    print(f"\n{n}x{n} {planner} seed {seed} ({engine}): largest step difference against exact inference {worst:.2g} bits")


# -- 4. the log against a belief rebuilt from scratch ------------------------------------------
def _planner_engines() -> list:
    """Every registered planner on the mission's own engine (the tree engine for Mars), and the
    cheap planners on the general engine too (Greedy and MCTS on it take ~5 and ~11 s a mission
    of the scaled-down mission: under ``-m slow``)."""
    out = [pytest.param(p, "auto", id=f"{p}-auto") for p in available_planners()]
    for p in available_planners():
        marks = [pytest.mark.slow] if p in ("greedy", "mcts", "greedy_plus", "lookahead") else []
        out.append(pytest.param(p, "cluster", id=f"{p}-cluster", marks=marks))
    return out


@pytest.mark.parametrize("planner,engine", _planner_engines())
def test_log_equals_rebuilt_belief(small: Mission, monkeypatch: pytest.MonkeyPatch, planner: str, engine: str) -> None:
    worst = {"gain": 0.0, "accuracy": 0.0}
    on_engine(monkeypatch, engine)
    for seed in range(10):
        result = run_mission(small, planner, seed=seed, options=options_for(planner))
        d = rebuild_difference(result, small.model, small.subgrid, engine=engine)
        assert d["instances"][0] == d["instances"][1]
        for k in worst:
            worst[k] = max(worst[k], d[k])
            assert d[k] <= 1e-3, (f"{planner} seed {seed}: the log's final {k} {d[k + '_log']} differs from the "
                                  f"rebuilt belief's {d[k + '_rebuilt']} by {100 * d[k]:.3g}%")
    print(f"\n{planner} ({engine}): worst relative difference gain {worst['gain']:.2g}, accuracy {worst['accuracy']:.2g}")


# -- 5. Greedy's sampled gain of flat readings ------------------------------------------------------
def flat_mars(mars_pack: Path, folder: Path) -> Path:
    """The Mars knowledge file with every reading CPT row equal (camera and UV): readings carry nothing."""
    data = yaml.safe_load((mars_pack / "knowledge.yaml").read_text(encoding="utf-8"))
    for sensor in data["sensors"].values():
        for reading in sensor["readings"].values():
            cpt = reading["cpt"]
            states = list(next(iter(cpt.values())))
            reading["cpt"] = {row: {s: 1.0 / len(states) for s in states} for row in cpt}
    data["domain"]["name"] = "mars-flat"
    folder.mkdir(parents=True, exist_ok=True)
    (folder / "knowledge.yaml").write_text(yaml.safe_dump(data, sort_keys=False), encoding="utf-8")
    return folder


def _state_with_evidence(mission: Mission, engine: str, source: Mission, seed: int) -> MissionState:
    """The end of a seeded mission of ``source`` replayed into a belief over ``mission``'s model,
    with hard evidence on the features of the rocks seen and on B where UV was read; converged."""
    result = run_mission(source, "fixed", seed=seed)
    belief = new_belief(mission.model, mission.rows, mission.cols, engine=engine)
    rmap = RoverMap(mission.rows, mission.cols, mission.subgrid)
    fixed: set[tuple[str, int, int]] = set()
    for obs in result.observations:
        if obs is None:
            continue
        assimilate(belief, rmap, obs)
        for r, v in obs.cell_values.items():
            belief.update("B", obs.cell, v)
        for inst in obs.instances:
            key = (inst.plate, inst.pos[0], inst.pos[1])
            if key not in fixed:  # evidence on a rock's feature once (a second one may contradict it)
                fixed.add(key)
                belief.update("F_colour", inst.cell, inst.values["Z_colour"], instance=rmap.known[key])
        belief.converge()
    assert rmap.known, "no rock was seen"
    return MissionState(mission, result.path[-1], mission.budget, belief, rmap, len(result.path) - 1)


@pytest.mark.parametrize("engine", ENGINES)
def test_greedy_gain_of_flat_readings_is_zero(mars_pack: Path, tmp_path: Path, small: Mission, engine: str) -> None:
    folder = flat_mars(mars_pack, tmp_path / "flat")
    flat = write_mission(tmp_path, small_text(folder, budget=15))
    assert knowledge.load(folder).sensors["camera"].readings
    state = _state_with_evidence(flat, engine, small, seed=3)
    prior = new_belief(flat.model, flat.rows, flat.cols, engine=engine).entropy()
    assert state.belief.entropy() < prior - 0.1, "the belief holds no evidence"
    acts = [a for a in state.available() if a.sensor is not None]
    assert {a.sensor for a in acts} == {"camera", "uv"}
    rng = np.random.default_rng(0)
    for a in acts:
        gain = expected_gain(state, a, 4, rng)
        assert abs(gain) <= 1e-9, f"{a.name}: Greedy's sampled gain of flat readings is {gain:.3g} bits ({engine})"
    # the control: the same state over the real sensor model expects to learn something
    real = _state_with_evidence(small, engine, small, seed=3)
    gains = [expected_gain(real, a, 4, rng) for a in acts]
    assert max(gains) > 1e-3


def test_greedy_gain_of_flat_readings_is_zero_on_an_exact_belief(mars_pack: Path, tmp_path: Path) -> None:
    """The same on a 3 x 3 grid, where the mission's belief is exact (docs/model.md section 8.7):
    Greedy's samples run on the engine's own messages, anchored at the exact entropy."""
    (tmp_path / "real").mkdir()
    source = grid_mission(mars_pack, tmp_path / "real", 3, budget=14)
    folder = flat_mars(mars_pack, tmp_path / "flat")
    flat = write_mission(tmp_path, mars_text(folder, rows=3, cols=3, subgrid=10, regions=1,
                                             footprint=TINY_FOOTPRINT, budget=14, name="mars-flat-3x3"))
    state = _state_with_evidence(flat, "auto", source, seed=3)
    assert state.belief.is_exact
    acts = [a for a in state.available() if a.sensor is not None]
    rng = np.random.default_rng(0)
    for a in acts:
        gain = expected_gain(state, a, 4, rng)
        assert abs(gain) <= 1e-9, f"{a.name}: Greedy's sampled gain of flat readings is {gain:.3g} bits (exact)"
    real = _state_with_evidence(source, "auto", source, seed=3)
    assert real.belief.is_exact
    assert max(expected_gain(real, a, 4, rng) for a in acts) > 1e-3
