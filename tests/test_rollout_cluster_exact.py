"""The general engine's compiled MCTS rollout equals its Python twin, draw for draw and bit for bit.

geoplan/planners/_rollout_cluster.py keeps the rollout as one written-out compiled function;
tests/rollout_cluster_twin.py plays the same rollout through the project's Python pieces
(action mask, coverage, map, the belief's typed interface, the engine's own message kernels,
trials).  Fed generators seeded alike the two must draw the same numbers and agree exactly:
the same information gain (compared as ``float.hex``), steps and factors created; the same
sub-cells searched for the first time, in order (the footprint of every view, hence the
chosen actions: a compiled replay of the twin's actions searches the same sub-cells); the
same cells changed, in the order first changed; the same new instances where the twin placed
them; the factors, edges and instance rows the rollout created bit for bit (the compiled
rollout leaves the rows past the live counts as it wrote them, read back here); generators
left in the same state; and the belief, the map and the rollout's own arrays exactly as they
were (the compiled undo journal, and ClusterBelief.trial / RoverMap.trial for the twin).

Missions (those MCTS plays on the general engine with compiled rollouts,
``planner.diagnostics()["rollout"] == "compiled"``): the two-parent plant model and its
density given the target (benchmarks/models; the general engine is their "auto" engine; the
plants have no kernel window, so every plant read takes the compiled rollout's written-out
update), and, on the general engine, the Mars pack (rocks with a kernel parent) and its
density given L, the remote-sensing pack and the landcover model (cell readings under
footprints, the ``fraction`` and ``centre`` coverage rules, a local sensor), plus a toy with
no kernel at all, obstacles and a diagonal heading.  Each from the start and mid-mission
(after the random planner's first actions: known instances, read cells, surveyed cells).

``test_a_broken_copy_of_the_compiled_rollout_fails`` (slow) loads copies of
_rollout_cluster.py with one line changed in a subprocess with a fresh numba cache and shows
the comparison fails on each.
"""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
import textwrap
from pathlib import Path
from typing import Any, Sequence

import numpy as np
import pytest

from geoplan.mission import Mission, load_mission
from geoplan.planners import MissionState
from geoplan.planners import _rollout_cluster as RC
from geoplan.planners.mcts import MCTSPlanner
from geoplan.rover import Pose
from geoplan.sensors import RoverMap
from geoplan.simulate import mission_rngs, run_mission, start_pose
from knowledge.inference import ClusterBelief

from rollout_cluster_twin import ClusterTwinResult, most_per_action, room_of, twin_rollout

ROOT = Path(__file__).resolve().parent.parent
MODELS = ROOT / "benchmarks" / "models"
sys.path.insert(0, str(ROOT / "benchmarks"))
from variants import mars_density_mission  # noqa: E402

#: the journal's flags in ClusterRolloutArrays.scratch (cells, factors, instance rows), left all False by an undo
_FLAGS = ("cells_saved", "factors_saved", "lam_saved")

TOY_KNOWLEDGE = """
geoplan: 1
domain: {name: toy-flat, version: "1"}
plates:
  rock:
    inside: cell
    density: {given: L, probability: {a: 0.02, b: 0.08, c: 0.2}}
variables:
  L: {role: target, states: [a, b, c], prior: [0.5, 0.3, 0.2]}
  M: {states: [x, y], parents: [L], cpt: [[0.7, 0.3], [0.4, 0.6], [0.2, 0.8]]}
  R: {plate: rock, states: [x, y], parents: [L], cpt: [[0.8, 0.2], [0.4, 0.6], [0.1, 0.9]]}
sensors:
  camera:
    readings:
      Z: {measures: R, cpt: [[0.85, 0.15], [0.2, 0.8]]}
      Q: {measures: R, cpt: [[0.5, 0.5], [0.5, 0.5]]}
  probe:
    readings:
      P: {measures: M, cpt: [[0.9, 0.1], [0.25, 0.75]]}
"""

TOY_MISSION = """
geoplan-mission: 1
name: toy-flat
knowledge: knowledge.yaml
grid: {rows: 7, cols: 8, subgrid: 5}
obstacles: [[3, 3], [4, 2], [5, 5]]
rover:
  start: {x: 2, y: 4, heading: 1}
  motions:
    forward: {turn: 0, advance: 1, cost: 0.5}
    left45: {turn: 1}
    right45: {turn: -1, advance: 1, cost: 0.25}
    back: {turn: 4, advance: 2, cost: 1}
sensors:
  camera: {reads: camera, kind: footprint, cost: 1, footprint: {along: 9, across: 7, offset: 2}}
  probe: {reads: probe, kind: local, cost: 2.5}
budget: 14
"""


# -- the two rollouts, side by side ------------------------------------------------------
def _plate(m: Mission) -> str | None:
    model = m.model
    plates = {model.variables[r].plate for s in m.sensors.values() for r in model.sensors[s.reads].readings}
    plates.discard("cell")
    return next(iter(plates)) if plates else None


def _snapshot(b: ClusterBelief, rmap: RoverMap, arr: RC.ClusterRolloutArrays, plate: str | None) -> dict[str, Any]:
    """Everything a rollout may change and must restore (factor and edge rows up to the live counts)."""
    n_f, n_e = b.n_f, b.n_e
    head, nxt, ipos, irow = arr.inst
    out: dict[str, Any] = {k: getattr(b, k).copy() for k in ("logloc", "bel", "ent", "head")}
    out.update({k: getattr(b, k)[:n_f].copy() for k in ("fh", "fk", "fp", "fkp", "G", "mh", "mw")})
    out.update({k: getattr(b, k)[:n_e].copy() for k in ("enext", "ef", "eslot")})
    out["n"] = (n_f, n_e)
    if plate is not None:
        n_lam = len(b.instance_factors(plate))
        out["lam"] = b.instance_lam(plate)[:n_lam].copy()
        out["factors"] = b.instance_factors(plate)
    out["ids"] = repr(dict(b.instance_ids))
    out.update(searched=rmap.searched.copy(), known=repr(rmap.known), by_cell=repr(rmap.by_cell),
               ihead=head.copy(), nxt=nxt[:arr.n_inst].copy(), ipos=ipos[:arr.n_inst].copy(),
               irow=irow[:arr.n_inst].copy())
    return out


def _differ(a: dict[str, Any], b: dict[str, Any]) -> list[str]:
    """The keys whose values differ (bitwise for arrays)."""
    return [k for k in a if not (np.array_equal(a[k], b[k]) if isinstance(a[k], np.ndarray) else a[k] == b[k])]


def _prefix(a: np.ndarray) -> list[int]:
    """The entries before the first -1."""
    stop = np.nonzero(a == -1)[0]
    return [int(x) for x in a[: stop[0] if len(stop) else len(a)]]


def _created(b: ClusterBelief, n_f0: int, n_e0: int, nf: int, ne: int, lam: np.ndarray | None, n_lam0: int,
             n_new: int) -> dict[str, Any]:
    """The rows a rollout wrote past the live counts: its factors, edges and instance rows."""
    out: dict[str, Any] = {k: getattr(b, k)[n_f0:n_f0 + nf].copy() for k in ("fh", "fk", "fp", "fkp", "G", "mh", "mw")}
    out.update({k: getattr(b, k)[n_e0:n_e0 + ne].copy() for k in ("enext", "ef", "eslot")})
    if lam is not None:
        out["lam"] = lam[n_lam0:n_lam0 + n_new].copy()
    return out


def _prepare(m: Mission, b: ClusterBelief, rmap: RoverMap, spare: int) -> RC.ClusterRolloutArrays:
    arr = RC.prepare(m, b, rmap, spare=spare)
    assert arr.scratch.flips.shape == (rmap.searched.size,) and arr.scratch.cell_ids.shape == (m.rows * m.cols,)
    arr.scratch.cell_ids[:] = -1
    arr.scratch.flips[:] = -1
    arr.inst[2][arr.n_inst:] = -1  # rows past the live instances: the compiled rollout writes its new ones here
    return arr


def _play(arr: RC.ClusterRolloutArrays, pose: Pose, budget: float, seq: Sequence[int], rng: np.random.Generator,
          horizon: int) -> tuple[float, int, int]:
    return RC.rollout(np.asarray(seq, dtype=np.int64), pose.x, pose.y, pose.heading, budget, rng, arr, horizon)


_BEFORE: dict[tuple[int, ...], tuple[ClusterBelief, RoverMap, dict[str, Any]]] = {}


def check_twin(m: Mission, b: ClusterBelief, rmap: RoverMap, pose: Pose, budget: float, seq: Sequence[int],
               seed: int, horizon: int = -1, spare: int = 20000) -> ClusterTwinResult:
    """Run the compiled rollout and the twin from the same state with generators seeded
    ``seed``; assert that they agree exactly and restore everything.  Returns the twin's result."""
    plate = _plate(m)
    arr = _prepare(m, b, rmap, spare)
    key = (id(b), id(rmap), b.n_f, len(rmap.known))
    if key not in _BEFORE:  # the state before any rollout from it (each one restores it: checked below)
        _BEFORE.clear()
        _BEFORE[key] = (b, rmap, _snapshot(b, rmap, arr, plate))  # (b and rmap kept alive: their ids stay theirs)
    before = _BEFORE[key][2]
    rng_c = np.random.default_rng(seed)
    gain, steps, created = _play(arr, pose, budget, seq, rng_c, horizon)
    flips, journal = _prefix(arr.scratch.flips), _prefix(arr.scratch.cell_ids)
    c_pos = [(int(x), int(y)) for x, y in arr.inst[2][arr.n_inst:arr.n_inst + created]]
    left = _differ(_snapshot(b, rmap, arr, plate), before)
    assert left == [], f"the compiled rollout did not restore {', '.join(left)}"
    assert not any(getattr(arr.scratch, f).any() for f in _FLAGS), "the compiled rollout left journal flags set"
    rng_t = np.random.default_rng(seed)
    twin = twin_rollout(m, b, rmap, pose, budget, seq, rng_t, room=room_of(arr), horizon=horizon)
    # (the twin's trial put copies of the instance rows back: prepare again for the map arrays)
    left = _differ(_snapshot(b, rmap, RC.prepare(m, b, rmap, spare=spare), plate), before)
    assert left == [], f"the twin's trials did not restore {', '.join(left)}"
    # the same play, draw for draw
    assert (float.hex(gain), steps, created) == (float.hex(twin.gain), twin.steps, twin.created), \
        (f"compiled: gain {gain!r} ({float.hex(gain)}), {steps} steps, {created} factors; twin: gain {twin.gain!r} "
         f"({float.hex(twin.gain)}), {twin.steps} steps, {twin.created} factors (stopped: {twin.stop})")
    assert rng_c.bit_generator.state == rng_t.bit_generator.state, "the two drew different amounts of numbers"
    assert flips == twin.flips, "the views searched different sub-cells"
    assert journal == twin.journal, "the rollouts changed different cells (or in another order)"
    assert c_pos == twin.instances, "the new instances lie elsewhere"
    assert arr.inst[2][arr.n_inst + created, 0] == -1, "the compiled rollout placed more instances"
    return twin


def check_created(m: Mission, b: ClusterBelief, rmap: RoverMap, pose: Pose, budget: float, seq: Sequence[int],
                  seed: int, horizon: int = -1) -> ClusterTwinResult:
    """check_twin, and the factors, edges and instance rows both created, bit for bit; and a
    compiled replay of the twin's actions searching the same sub-cells."""
    plate = _plate(m)
    n_f0, n_e0 = b.n_f, b.n_e
    n_lam0 = len(b.instance_factors(plate)) if plate is not None else 0
    W = b.plan.win_idx.shape[2]
    arr = _prepare(m, b, rmap, 20000)
    lam = b.instance_lam(plate) if plate is not None else None  # the array both rollouts write into
    gain, steps, created = _play(arr, pose, budget, seq, np.random.default_rng(seed), horizon)
    win = b.plan.win_idx
    ne = sum(1 + int(np.sum((win[int(b.fk[f]), int(b.fh[f])] >= 0) & (win[int(b.fk[f]), int(b.fh[f])] != b.fh[f])))
             for f in range(n_f0, n_f0 + created))
    assert ne <= created * (W + 1)
    compiled_rows = _created(b, n_f0, n_e0, created, ne, lam, n_lam0, created)
    flips = _prefix(arr.scratch.flips)
    twin = check_twin(m, b, rmap, pose, budget, seq, seed, horizon)
    twin_rows = _created(b, n_f0, n_e0, created, ne, lam, n_lam0, created)
    assert _differ(compiled_rows, twin_rows) == [], "the created rows differ"
    # the chosen actions: playing the twin's actions compiled searches the same sub-cells
    replay = _prepare(m, b, rmap, 20000)
    _play(replay, pose, budget, twin.actions, np.random.default_rng(seed + 1), 0)
    assert _prefix(replay.scratch.flips) == flips
    return twin


# -- situations -------------------------------------------------------------------------
def _fresh(m: Mission, seed: int) -> tuple[ClusterBelief, RoverMap, Pose]:
    return (ClusterBelief(m.model, m.rows, m.cols), RoverMap(m.rows, m.cols, m.subgrid),
            start_pose(m, mission_rngs(seed)["start"]))


def _mid_mission(m: Mission, budget: float, seed: int) -> tuple[ClusterBelief, RoverMap, Pose]:
    """The belief and map after the random planner's first actions on the general engine."""
    res = run_mission(m.with_budget(budget), "random", seed=seed, engine="cluster")
    assert isinstance(res.belief, ClusterBelief)
    return res.belief, res.rmap, res.path[-1]


def _actions(m: Mission, *names: str) -> list[int]:
    index = {a.name: i for i, a in enumerate(m.actions)}
    return [index[n] for n in names]


_CACHE: dict[str, Mission] = {}


def mission(name: str, tmp: Path) -> Mission:
    if name not in _CACHE:
        if name == "plant":
            m = load_mission(MODELS / "plant-mission.yaml")
        elif name == "plant-density":
            m = load_mission(MODELS / "plant-density-mission.yaml")
        elif name == "mars":
            m = load_mission(ROOT / "domains" / "mars")
        elif name == "mars-density":
            m = load_mission(mars_density_mission(tmp / "mars-density"))
        elif name == "remote-sensing":
            m = load_mission(ROOT / "domains" / "remote_sensing")
        elif name == "landcover":
            m = load_mission(MODELS / "landcover-mission.yaml")
        else:
            d = tmp / "toy"
            d.mkdir(exist_ok=True)
            (d / "knowledge.yaml").write_text(TOY_KNOWLEDGE)
            (d / "mission.yaml").write_text(TOY_MISSION)
            m = load_mission(d)
        _CACHE[name] = m
    return _CACHE[name]


@pytest.fixture(scope="module")
def tmp(tmp_path_factory: pytest.TempPathFactory) -> Path:
    return tmp_path_factory.mktemp("cluster-twin")


#: (mission, budget of a random rollout from the start, seeds)
FRESH = [("plant", 18.0, range(8)), ("plant-density", 18.0, range(8)), ("mars", 10.0, range(8)),
         ("mars-density", 10.0, range(8)), ("remote-sensing", 4.0, range(4)), ("landcover", 10.0, range(30)),
         ("toy", 14.0, range(50))]


@pytest.mark.parametrize("name,budget,seeds", FRESH, ids=[f[0] for f in FRESH])
def test_random_rollouts_from_the_start(tmp: Path, name: str, budget: float, seeds: range) -> None:
    m = mission(name, tmp)
    b, rmap, pose = _fresh(m, 0)
    assert RC.supported(m, b)
    assert bool(b.plan.ckern_vars) == (name != "toy")  # kernels between cells, but none in the toy
    twins = [check_twin(m, b, rmap, pose, budget, [], seed) for seed in seeds]
    twins.append(check_created(m, b, rmap, pose, budget, [], 100))
    assert all(t.stop == "budget" for t in twins)
    assert sum(t.gain for t in twins) > 0 and sum(t.gain > 0 for t in twins) > len(twins) // 2
    if _plate(m) is not None:
        assert sum(len(t.instances) for t in twins) > 0
        assert sum(t.old_reads for t in twins) == 0  # nothing was recognised before
        assert sum(t.known_reads for t in twins) > 0  # later views met instances placed by earlier ones
    if name in ("plant-density", "mars-density", "toy"):
        assert sum(t.surveys for t in twins) > 0
    if name in ("mars", "mars-density"):
        assert sum(t.windowed for t in twins) > 0  # the rocks' kernel window: local_update per read
    if name in ("plant", "plant-density", "toy"):
        assert sum(t.windowed for t in twins) == 0  # the written-out update of a factor without a window
    if name in ("remote-sensing", "landcover", "toy"):
        assert sum(t.cell_reads for t in twins) > 0


#: (mission, budget of the random planner's start, budget of the rollouts, seeds)
MID = [("plant", 14.0, 12.0, range(6)), ("plant-density", 14.0, 12.0, range(6)), ("mars", 12.0, 8.0, range(6)),
       ("mars-density", 12.0, 8.0, range(6)), ("remote-sensing", 2.0, 3.0, range(3)), ("landcover", 8.0, 8.0, range(12)),
       ("toy", 8.0, 10.0, range(30))]


@pytest.mark.parametrize("name,start,budget,seeds", MID, ids=[f[0] for f in MID])
def test_random_rollouts_mid_mission(tmp: Path, name: str, start: float, budget: float, seeds: range) -> None:
    """Known instances (recognised before the rollout), read cells, surveyed cells."""
    m = mission(name, tmp)
    b, rmap, pose = _mid_mission(m, start, 3)
    plate = _plate(m)
    known = dict(rmap.known)
    twins = [check_twin(m, b, rmap, pose, budget, [], seed) for seed in seeds]
    twins.append(check_created(m, b, rmap, pose, budget, [], 200))
    assert rmap.known == known
    if plate is not None:
        assert known and sum(t.old_reads for t in twins) > 0


def test_sequences_and_horizons(tmp: Path) -> None:
    """Sequences turning round onto the cells the first views searched (the remote-sensing one
    with the lidar's ``centre`` coverage rule), then 0..4 random actions."""
    for name, seq in [("mars", ["left90+camera", "forward+uv", "left90+camera", "left90+camera", "forward+camera"]),
                      ("plant-density", ["left90+camera", "left90+camera", "left90+camera"]),
                      ("remote-sensing", ["forward+lidar", "left90+multispectral", "left90+lidar", "left90+lidar"]),
                      ("toy", ["forward+probe", "left45+camera", "right45+camera", "back+probe", "left45+camera"])]:
        m = mission(name, tmp)
        b, rmap, pose = _fresh(m, 1)
        acts = _actions(m, *seq)
        gains = []
        for horizon in range(5 if name != "remote-sensing" else 3):
            twin = check_twin(m, b, rmap, pose, 60.0, acts, 7 + horizon, horizon=horizon)
            assert twin.actions[: len(acts)] == acts and twin.steps == len(acts) + horizon
            assert twin.stop == "sequence+horizon"
            gains.append(twin.gain)
        assert len(set(gains)) == len(gains)
        assert twin.known_reads > 0 if name != "remote-sensing" else twin.cell_reads > 0


def test_the_budget_running_out_at_an_actions_cost(tmp: Path) -> None:
    """Budgets on either side of the cheapest actions' costs (1 for the plant's turn plus its
    camera: 6; the toy's probe 2.5, its left45 turn with the camera 1)."""
    for name, budgets in [("plant", [6.0, 6.0 - 5e-13, 6.0 - 2e-12, 12.0]), ("toy", [1.0, 1.0 - 5e-13, 1.0 - 2e-12, 3.5])]:
        m = mission(name, tmp)
        b, rmap, pose = _fresh(m, 2)
        cheapest = min(m.cost(a) for a in m.actions)
        for budget in budgets:
            for seed in range(3):
                twin = check_twin(m, b, rmap, pose, budget, [], seed)
                assert twin.stop == "budget" and (twin.steps == 0) == (budget < cheapest - 1e-12)


def test_running_out_of_room(tmp: Path) -> None:
    """With room for few new factors the rollout stops early, at the same step as the twin."""
    m = mission("plant", tmp)
    b, rmap, pose = _mid_mission(m, 14.0, 4)
    most = most_per_action(m, b)
    twin = check_twin(m, b, rmap, pose, 60.0, [], 5, spare=most + 20)
    assert twin.stop == "room" and 1 <= twin.steps < 10


def test_mcts_plays_these_missions_with_compiled_rollouts(tmp: Path) -> None:
    """What the situations above cover is what MCTS runs compiled on the general engine."""
    for name in ("plant", "plant-density", "mars", "mars-density", "remote-sensing", "landcover", "toy"):
        m = mission(name, tmp)
        b, rmap, pose = _fresh(m, 0)
        planner = MCTSPlanner(m, np.random.default_rng(0), iterations=4)
        planner.plan(MissionState(m, pose, 8.0, b, rmap))
        assert planner.diagnostics()["rollout"] == "compiled", name


# -- the test fails on a broken copy -------------------------------------------------------
#: one line changed in a copy of _rollout_cluster.py: (what, the line, its replacement, a situation that shows it)
BREAKS = [
    ("an off-by-one in the footprint (its last sub-cell left out)", "for r in range(fpn[s, h]):",
     "for r in range(fpn[s, h] - 1):", "mars"),
    ("a swapped index in an instance's posterior", "q[cdec[par, x]] += bel[k, x]", "q[cdec[par, x]] += bel[hst, x]",
     "mars"),
    ("an off-by-one in the count evidence", "t += (n - kk) * math.log1p(-rho) if rho < 1.0 else -np.inf",
     "t += (n - kk - 1) * math.log1p(-rho) if rho < 1.0 else -np.inf", "plant-density"),
    ("the written-out update of a factor without a window: the old message not divided out",
     "bel[hst, xx] *= mh[f, xx] / iold[xx]", "bel[hst, xx] *= mh[f, xx]", "plant"),
    ("a missing undo of the instances' rows", "lam[lr, ii] = j_lam[lr, ii]", "pass", "plant"),
]

_DRIVER = """
import importlib.util, sys, traceback
sys.path.insert(0, {tests!r}); sys.path.insert(0, {bench!r})
from pathlib import Path
import geoplan.planners
spec = importlib.util.spec_from_file_location("geoplan.planners._rollout_cluster_broken", {path!r})
broken = importlib.util.module_from_spec(spec)
sys.modules[spec.name] = broken
spec.loader.exec_module(broken)
import test_rollout_cluster_exact as T
T.RC = broken
m = T.mission({name!r}, Path({tmp!r}))
try:
    for start in (False, True):
        b, rmap, pose = T._mid_mission(m, 12.0, 3) if start else T._fresh(m, 0)
        for seed in range(6):
            T.check_twin(m, b, rmap, pose, 10.0 if {name!r}.startswith("mars") else 18.0, [], seed)
except AssertionError as exc:
    print("FAILED:", str(exc).splitlines()[0][:300])
    sys.exit(1)
print("PASSED")
"""


@pytest.mark.slow
def test_a_broken_copy_of_the_compiled_rollout_fails(tmp_path: Path) -> None:
    """Each copy of _rollout_cluster.py with one line changed, compiled in a subprocess with a
    fresh numba cache (the warm cache's folder copied in, so that only the copy compiles),
    fails the comparison; the unchanged copy passes it."""
    src = (ROOT / "geoplan" / "planners" / "_rollout_cluster.py").read_text()
    from knowledge import _jit

    warm = Path(_jit.cache_dir())
    report = {}
    for k, (what, line, new, name) in enumerate([("unchanged", "", "", "plant")] + BREAKS):
        assert not line or src.count(line) == 1, f"the line to break is not in _rollout_cluster.py once: {line}"
        path = tmp_path / f"broken{k}.py"
        path.write_text(src.replace(line, new) if line else src)
        cache = tmp_path / f"cache{k}"
        shutil.copytree(warm, cache / warm.name)
        env = dict(os.environ, NUMBA_CACHE_DIR=str(cache))
        code = _DRIVER.format(tests=str(ROOT / "tests"), bench=str(ROOT / "benchmarks"), path=str(path), name=name,
                              tmp=str(tmp_path))
        run = subprocess.run([sys.executable, "-c", textwrap.dedent(code)], env=env, capture_output=True, text=True,
                             cwd=ROOT)
        last = (run.stdout.strip().splitlines() or [run.stderr.strip()[-300:]])[-1]
        report[what] = last
        print(f"{what}: {last}")
        assert (run.returncode == 0) == (not line), (what, run.stdout[-2000:], run.stderr[-2000:])
    (tmp_path / "report.json").write_text(json.dumps(report, indent=1))
