"""Imperfect detection in the belief (docs/model.md section 10.3), checked against brute-force
enumeration on tiny worlds: a 1 x 1 and a 1 x 2 grid of 4 sub-cells per cell, each sub-cell
empty or holding an instance (whose class and feature are hidden), each instance seen with
probability d and each empty sub-cell showing clutter with probability f.  The posterior over
the targets given which sub-cells showed a detection, and what the detections read, is
enumerated over every hidden configuration of every sub-cell, and compared with both
engines' beliefs (exact here: no kernels, docs/model.md section 8.6)."""

from __future__ import annotations

import itertools
import math
from pathlib import Path

import numpy as np
import pytest

import knowledge
from knowledge.errors import InferenceError
from knowledge.inference import Belief, ClusterBelief

KNOWLEDGE = """\
geoplan: 1
domain: {{name: tiny, version: "1.0"}}
plates:
  cell: {{description: a cell}}
  rock:
    description: a rock
    inside: cell
    density: {density}
variables:
  L: {{role: target, states: [a, b], prior: [0.6, 0.4]}}
  R:
    plate: rock
    states: [x, y, z]
    parents: [L]
    cpt: {{a: {{x: 0.7, y: 0.2, z: 0.1}}, b: {{x: 0.1, y: 0.3, z: 0.6}}}}
  F:
    plate: rock
    states: [s, t]
    parents: [R]
    cpt: {{x: {{s: 0.9, t: 0.1}}, y: {{s: 0.5, t: 0.5}}, z: {{s: 0.2, t: 0.8}}}}
sensors:
  camera:
    readings:
      Z_R:
        measures: R
        cpt: {{x: {{x: 0.8, y: 0.1, z: 0.1}}, y: {{x: 0.1, y: 0.8, z: 0.1}}, z: {{x: 0.2, y: 0.2, z: 0.6}}}}
      Z_F:
        measures: F
        cpt: {{s: {{s: 0.85, t: 0.15}}, t: {{s: 0.3, t: 0.7}}}}
"""

CONSTANT = "{probability: 0.3}"
GIVEN = "{given: L, probability: {a: 0.15, b: 0.5}}"

PRIOR = np.array([0.6, 0.4])
P_R = np.array([[0.7, 0.2, 0.1], [0.1, 0.3, 0.6]])          # P(R | L)
P_F = np.array([[0.9, 0.1], [0.5, 0.5], [0.2, 0.8]])        # P(F | R)
Z_R = np.array([[0.8, 0.1, 0.1], [0.1, 0.8, 0.1], [0.2, 0.2, 0.6]])  # P(Z_R | R)
Z_F = np.array([[0.85, 0.15], [0.3, 0.7]])                  # P(Z_F | F)


def model(density: str, tmp_path: Path) -> knowledge.KnowledgeModel:
    path = tmp_path / f"tiny_{abs(hash(density))}.yaml"
    path.write_text(KNOWLEDGE.format(density=density), encoding="utf-8")
    return knowledge.load(path)


def rho_of(density: str) -> np.ndarray:
    return np.array([0.3, 0.3]) if density == CONSTANT else np.array([0.15, 0.5])


def brute_force(density: str, cells: int, sub: int, seen: dict[tuple[int, int], tuple[int | None, int | None]],
                d: float, f: float) -> np.ndarray:
    """P(L of each cell | the survey outcome), by enumerating the hidden state of every sub-cell.

    ``seen``: (cell, sub-cell) -> (Z_R, Z_F) of the detection there (None: not read); every other
    sub-cell showed no detection.  A sub-cell is hidden-empty or holds a rock of class r and
    feature s; a detection comes from the rock (probability d) or, on empty ground, from clutter
    (probability f), whose readings are uniform over their states."""
    return _enumerate(density, cells, sub, seen, d, f)[0]


def count_posterior(density: str, sub: int, seen: dict[tuple[int, int], tuple[int | None, int | None]],
                    d: float, f: float) -> np.ndarray:
    """P(N = n | the survey outcome) of a 1 x 1 world, by the same enumeration."""
    return _enumerate(density, 1, sub, seen, d, f)[1]


def _enumerate(density: str, cells: int, sub: int, seen: dict[tuple[int, int], tuple[int | None, int | None]],
               d: float, f: float) -> tuple[np.ndarray, np.ndarray]:
    rho = rho_of(density)
    counts = np.zeros(sub + 1)  # of the first cell, jointly with the others' sums
    post = np.zeros((2,) * cells)
    for ls in itertools.product(range(2), repeat=cells):
        total = math.prod(PRIOR[l] for l in ls)
        by_count = np.zeros(sub + 1)
        for c, l in enumerate(ls):
            # every joint hidden state of the cell's sub-cells: each None (empty) or (r, s)
            cell_sum = 0.0
            for hidden in itertools.product([None] + list(itertools.product(range(3), range(2))), repeat=sub):
                p = 1.0
                for j, h in enumerate(hidden):
                    obs = seen.get((c, j))
                    if h is None:
                        p *= 1 - rho[l]
                        if obs is None:
                            p *= 1 - f
                        else:
                            zr, zf = obs
                            p *= f * (1 / 3 if zr is not None else 1.0) * (1 / 2 if zf is not None else 1.0)
                    else:
                        r, s = h
                        p *= rho[l] * P_R[l, r] * P_F[r, s]
                        if obs is None:
                            p *= 1 - d
                        else:
                            zr, zf = obs
                            p *= d * (Z_R[r, zr] if zr is not None else 1.0) * (Z_F[s, zf] if zf is not None else 1.0)
                    if p == 0.0:
                        break
                cell_sum += p
                if c == 0:
                    by_count[sum(h is not None for h in hidden)] += p
            total *= cell_sum
            if c == 0:
                first = cell_sum
        post[ls] = total
        counts += by_count * (total / first if first > 0 else 0.0)
    post /= post.sum()
    marg = np.array([[post.sum(axis=tuple(k for k in range(cells) if k != c))[l] for l in range(2)]
                     for c in range(cells)])
    return marg, counts / counts.sum()


def belief_posterior(engine: type, km: knowledge.KnowledgeModel, cells: int, sub: int,
                     seen: dict[tuple[int, int], tuple[int | None, int | None]], d: float, f: float,
                     split: bool = False) -> np.ndarray:
    return np.asarray(belief_after(engine, km, cells, sub, seen, d, f, split).marginals_flat())


def belief_after(engine: type, km: knowledge.KnowledgeModel, cells: int, sub: int,
                 seen: dict[tuple[int, int], tuple[int | None, int | None]], d: float, f: float,
                 split: bool = False):
    b = engine(km, 1, cells)
    for c in range(cells):
        ids = []
        for j in range(sub):
            if (c, j) in seen:
                i = b.add_instance("rock", (0, c))
                b.may_be_clutter("rock", (0, c), i, d, f)
                ids.append((i, seen[(c, j)]))
        b.survey("rock", (0, c), sub, detection=d, false_detection=f)
        for i, (zr, zf) in ids:
            reads = {k: v for k, v in (("Z_R", zr), ("Z_F", zf)) if v is not None}
            if split:  # the readings of one detection folded in one at a time
                for k, v in reads.items():
                    b.update_view((0, c), {k: v}, instance=i)
            else:
                b.update_view((0, c), reads, instance=i)
    if isinstance(b, Belief):
        b.refine(tol=1e-12, max_iter=500)
    return b


#: ``seen`` of the enumerations: (cell, sub-cell) -> (Z_R, Z_F) of the detection there (None: not read)
Seen = dict[tuple[int, int], tuple[int | None, int | None]]
OUTCOMES: dict[str, Seen] = {
    "one-detection": {(0, 1): (2, 1)},
    "none-seen": {},
    "two-detections": {(0, 0): (0, 0), (0, 3): (2, None)},
    "all-four": {(0, 0): (1, 1), (0, 1): (2, 0), (0, 2): (0, None), (0, 3): (None, 1)},
}


@pytest.mark.parametrize("engine", [Belief, ClusterBelief], ids=["tree", "general"])
@pytest.mark.parametrize("outcome", sorted(OUTCOMES))
@pytest.mark.parametrize("rates", [(0.7, 0.0), (0.7, 0.1), (1.0, 0.05), (0.95, 0.0)])
def test_constant_density_1x1_matches_enumeration(tmp_path: Path, engine: type, outcome: str,
                                                  rates: tuple[float, float]) -> None:
    km = model(CONSTANT, tmp_path)
    d, f = rates
    seen = OUTCOMES[outcome]
    want = brute_force(CONSTANT, 1, 4, seen, d, f)
    for split in (False, True):
        got = belief_posterior(engine, km, 1, 4, seen, d, f, split)
        assert np.allclose(got, want, atol=1e-9, rtol=0), (got, want)


@pytest.mark.parametrize("engine", [Belief, ClusterBelief], ids=["tree", "general"])
@pytest.mark.parametrize("outcome", sorted(OUTCOMES))
@pytest.mark.parametrize("d", [0.6, 0.9, 1.0])
def test_density_given_the_target_with_misses_matches_enumeration(tmp_path: Path, engine: type, outcome: str,
                                                                  d: float) -> None:
    """A density given the target: every searched sub-cell without a detection is evidence,
    through 1 - rho_l d (no clutter: every detection is a real instance)."""
    km = model(GIVEN, tmp_path)
    seen = OUTCOMES[outcome]
    want = brute_force(GIVEN, 1, 4, seen, d, 0.0)
    got = belief_posterior(engine, km, 1, 4, seen, d, 0.0)
    assert np.allclose(got, want, atol=1e-9, rtol=0), (got, want)


@pytest.mark.parametrize("outcome", sorted(OUTCOMES))
@pytest.mark.parametrize("rates", [(0.7, 0.1), (0.9, 0.3)])
def test_density_given_the_target_with_clutter_matches_enumeration_on_the_general_engine(
        tmp_path: Path, outcome: str, rates: tuple[float, float]) -> None:
    """The general engine weighs a detection by rho_l d against (1 - rho_l) f per state of L."""
    km = model(GIVEN, tmp_path)
    d, f = rates
    seen = OUTCOMES[outcome]
    want = brute_force(GIVEN, 1, 4, seen, d, f)
    got = belief_posterior(ClusterBelief, km, 1, 4, seen, d, f)
    assert np.allclose(got, want, atol=1e-9, rtol=0), (got, want)


@pytest.mark.parametrize("engine", [Belief, ClusterBelief], ids=["tree", "general"])
@pytest.mark.parametrize("outcome", sorted(OUTCOMES))
@pytest.mark.parametrize("density,rates", [(CONSTANT, (0.7, 0.1)), (CONSTANT, (1.0, 0.05)), (GIVEN, (0.6, 0.0)),
                                           (GIVEN, (0.8, 0.2)), (CONSTANT, (1.0, 0.0))])
def test_the_instance_count_posterior_matches_enumeration(tmp_path: Path, engine: type, outcome: str,
                                                          density: str, rates: tuple[float, float]) -> None:
    """P(how many instances the 4 searched sub-cells hold | detections, readings, misses)."""
    d, f = rates
    if engine is Belief and density == GIVEN and f > 0:
        pytest.skip("the tree engine weighs clutter under a constant density only")
    seen = OUTCOMES[outcome]
    want = count_posterior(density, 4, seen, d, f)
    got = belief_after(engine, model(density, tmp_path), 1, 4, seen, d, f).instance_count_posterior("rock", (0, 0))
    assert np.allclose(got, want, atol=1e-9, rtol=0), (got, want)


def test_the_tree_engine_refuses_clutter_it_cannot_weigh(tmp_path: Path) -> None:
    b = Belief(model(GIVEN, tmp_path), 1, 1)
    i = b.add_instance("rock", (0, 0))
    with pytest.raises(InferenceError, match="general engine"):
        b.may_be_clutter("rock", (0, 0), i, 0.9, 0.1)


@pytest.mark.parametrize("engine", [Belief, ClusterBelief], ids=["tree", "general"])
@pytest.mark.parametrize("density", [CONSTANT, GIVEN], ids=["constant", "given"])
def test_1x2_matches_enumeration(tmp_path: Path, engine: type, density: str) -> None:
    km = model(density, tmp_path)
    d, f = (0.8, 0.1) if density == CONSTANT or engine is ClusterBelief else (0.8, 0.0)
    seen: Seen = {(0, 2): (1, 0), (1, 0): (2, 1), (1, 3): (None, 0)}
    want = brute_force(density, 2, 4, seen, d, f)
    got = belief_posterior(engine, km, 2, 4, seen, d, f)
    assert np.allclose(got, want, atol=1e-9, rtol=0), (got, want)


def test_misses_make_an_empty_view_weaker_evidence(tmp_path: Path) -> None:
    """With a density given the target, an empty view moves the belief less when the sensor
    misses instances (a missed rock explains the empty sub-cell), and not at all when it never
    could see one... which the loader refuses (detection 0)."""
    km = model(GIVEN, tmp_path)
    moved = []
    for d in (1.0, 0.5, 0.1):
        b = ClusterBelief(km, 1, 1)
        b.survey("rock", (0, 0), 4, detection=d)
        moved.append(abs(float(b.marginals_flat()[0, 0]) - 0.6))
    assert moved[0] > moved[1] > moved[2] > 0
    with pytest.raises(InferenceError, match="detection"):
        ClusterBelief(km, 1, 1).survey("rock", (0, 0), 4, detection=0.0)
    with pytest.raises(InferenceError, match="detection"):
        Belief(km, 1, 1).survey("rock", (0, 0), 4, detection=0.5, false_detection=0.6)


@pytest.mark.parametrize("engine", [Belief, ClusterBelief], ids=["tree", "general"])
def test_rated_surveys_survive_trials_copies_and_saving(tmp_path: Path, engine: type) -> None:
    km = model(CONSTANT if engine is Belief else GIVEN, tmp_path)
    f = 0.1
    b = engine(km, 1, 2)
    i = b.add_instance("rock", (0, 0))
    b.may_be_clutter("rock", (0, 0), i, 0.8, f)
    b.survey("rock", (0, 0), 4, detection=0.8, false_detection=f)
    b.update_view((0, 0), {"Z_R": 2}, instance=i)
    before = np.array(b.marginals_flat())
    with b.trial():
        j = b.add_instance("rock", (0, 1))
        b.may_be_clutter("rock", (0, 1), j, 0.8, f)
        b.survey("rock", (0, 1), 4, detection=0.8, false_detection=f)
        b.update_view((0, 0), {"Z_F": 1}, instance=i)
    assert np.array_equal(np.array(b.marginals_flat()), before)
    again = type(b).from_arrays(km, b.to_arrays())
    for other in (again, b.copy()):
        other.update_view((0, 0), {"Z_F": 1}, instance=i)
        b2 = b.copy()
        b2.update_view((0, 0), {"Z_F": 1}, instance=i)
        assert np.allclose(other.marginals_flat(), b2.marginals_flat(), atol=1e-12)


# -- missions ------------------------------------------------------------------------------------
def _log_digest(log: dict) -> str:
    import hashlib
    import json

    return hashlib.sha256(json.dumps(log, sort_keys=True).encode()).hexdigest()[:16]


#: full-log digests of Mars missions (budget 12; MCTS with 20 iterations) made by commit e1c4fca
#: (main, Mars pack 1.1.0), before the belief modelled detection: a perfect camera (detection 1,
#: false detection 0) must play exactly as it did.  Regenerate only for a change that is meant
#: to alter seeded Mars results, and say so.
MARS_BEFORE = {
    ("greedy", 1): "160dd4cb6a41cb2e", ("greedy", 2): "8f4073a9c83b689e",
    ("random", 1): "ec8398950f6cec88", ("random", 2): "eb4b517a11b6aa93",
    ("fixed", 1): "243e4c5c408becea", ("fixed", 2): "0e05d813cc95c971",
    ("mcts", 1): "e1ce28cac220a2e8", ("mcts", 2): "78023d86500fe84a",
    ("greedy-cluster", 1): "057b8279a6f2d8f5", ("greedy-cluster", 2): "86f3e5c8ae2418ac",
}


@pytest.mark.parametrize("planner,seed", sorted(MARS_BEFORE))
def test_mars_plays_exactly_as_before_the_detection_model(planner: str, seed: int) -> None:
    from geoplan.mission import load_mission
    from geoplan.simulate import run_mission

    name, _, engine = planner.partition("-")
    options = {"iterations": 20} if name == "mcts" else {}
    log = run_mission(load_mission("mars").with_budget(12), name, seed=seed, options=options,
                      engine=engine or "auto").log
    assert _log_digest(log) == MARS_BEFORE[(planner, seed)]


def _imperfect(d: float, f: float):
    from dataclasses import replace

    from geoplan.mission import load_mission

    m = load_mission("mars").with_budget(10)
    sensors = dict(m.sensors)
    sensors["camera"] = replace(sensors["camera"], detection=d, false_detection=f)
    return replace(m, sensors=sensors)


@pytest.mark.parametrize("engine", ["tree", "cluster"])
def test_a_mission_with_misses_and_clutter_runs_and_repeats(engine: str) -> None:
    from geoplan.simulate import run_mission

    # with misses a camera view can meet a rock an earlier view missed in a sub-cell it had
    # searched: planning must not count such a rock as a detection of the sub-cells it searches next
    m = _imperfect(0.8, 0.002)
    opts = {"samples": 3}
    a = run_mission(m, "greedy", seed=3, engine=engine, options=opts).log
    b = run_mission(m, "greedy", seed=3, engine=engine, options=opts).log
    assert a == b
    assert a["final"]["information_gain"] > 0
    perfect = run_mission(_imperfect(1.0, 0.0), "greedy", seed=3, engine=engine, options=opts).log
    assert a != perfect


def test_compiled_rollouts_leave_imperfect_sensors_to_python() -> None:
    from geoplan.planners import _rollout
    from knowledge.inference import new_belief

    for d, f, want in ((1.0, 0.0, True), (0.9, 0.0, False), (1.0, 0.01, False)):
        m = _imperfect(d, f)
        assert _rollout.supported(m, new_belief(m.model, m.rows, m.cols)) is want


def test_sampled_detections_follow_the_detection_model(tmp_path: Path) -> None:
    """Planning draws how many new sub-cells show a real instance (rho d each) and how many
    clutter ((1 - rho) f each): the means over many draws match."""
    km = model(CONSTANT, tmp_path)
    rng = np.random.default_rng(0)
    for engine in (Belief, ClusterBelief):
        b = engine(km, 1, 1)
        real, clutter = zip(*(b.sample_detections("rock", [(0, 0)], [400], rng, 0.7, 0.05) for _ in range(400)))
        assert abs(np.mean(real) - 400 * 0.3 * 0.7) < 1.0
        assert abs(np.mean(clutter) - 400 * 0.7 * 0.05) < 0.6
