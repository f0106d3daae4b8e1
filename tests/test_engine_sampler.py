"""Readings drawn from the belief follow the exact predictive (docs/model.md section 12,
"Readings sampled for planning").

Where the belief is exact (a forest; or kernels with evidence on the targets only), the joint
of a rock's three feature readings drawn by ``sample_readings`` (27 outcomes) must pass a
chi-square goodness-of-fit test at p = 0.001 against the predictive pgmpy computes: the joint
of the next reading copies given the evidence, by variable elimination.  Instance counts
drawn by ``sample_instance_count`` must follow the mixture of binomials.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from pgmpy.inference import VariableElimination

import knowledge
from engine_strategies import chi_square_critical, chi_square_statistic
from knowledge import count_node_name, node_name
from knowledge.compiler import COUNT_STATES
from knowledge.inference import Belief

N = 100_000
FEATURES = ["Z_colour", "Z_size", "Z_circularity"]
P_VALUE = 0.001


def test_wilson_hilferty_critical_values() -> None:
    """The approximate critical values are close to the tabulated ones (chi2 p = 0.001)."""
    for df, table in ((1, 10.828), (2, 13.816), (10, 29.588), (26, 54.052), (40, 73.402)):
        tol = 0.04 if df < 3 else 0.01
        assert abs(chi_square_critical(df, P_VALUE) - table) / table < tol, df


def _draw(belief: Belief, cell, variables, instance, rng) -> np.ndarray:
    """Counts of each joint outcome (row-major over the variables' states) in N draws."""
    cards = [belief.model.variables[v].card for v in variables]
    counts = np.zeros(cards, dtype=np.int64)
    for _ in range(N):
        s = belief.sample_readings(cell, variables, rng, instance)
        counts[tuple(s[v] for v in variables)] += 1
    return counts


def _predictive(tiled, evidence: dict[str, str], nodes: list[str]) -> np.ndarray:
    """P(nodes | evidence) by variable elimination, axes in the order of ``nodes``."""
    f = VariableElimination(tiled.to_pgmpy()).query(nodes, evidence=evidence, show_progress=False)
    order = [f.variables.index(n) for n in nodes]
    values = np.transpose(f.values, order)
    for axis, n in enumerate(nodes):  # states in the model's order
        states = list(tiled.model.variables[knowledge.parse_node_name(n).variable].states)
        got = list(f.state_names[n])
        values = np.take(values, [got.index(s) for s in states], axis=axis)
    return values


def _assert_fits(counts: np.ndarray, expected: np.ndarray) -> None:
    stat, df = chi_square_statistic(counts, expected)
    crit = chi_square_critical(df, P_VALUE)
    assert stat <= crit, f"chi-square {stat:.1f} > {crit:.1f} (df {df})"


# -- a forest: Mars without kernels --------------------------------------------------------------
@pytest.fixture(scope="module")
def forest(mars_pack):
    """Mars without kernels on 1 x 2: two rocks in (0, 0), one in (0, 1), some evidence."""
    model = knowledge.load(mars_pack).without_kernels()
    belief = Belief(model, 1, 2)
    tiled = model.tile(1, 2)
    for cell, n in (((0, 0), 2), ((0, 1), 1)):
        for _ in range(n):
            belief.add_instance("rock", cell)
            tiled.add_instance("rock", cell)
    evidence = {}
    for var, cell, inst, state in (("Z_colour", (0, 0), 0, "light"), ("Z_size", (0, 0), 0, "small"),
                                   ("U", (0, 0), None, "high"), ("Z_colour", (0, 1), 0, "dark"),
                                   ("Z_circularity", (0, 0), 1, "rounded")):
        belief.update(var, cell, state, instance=inst)
        evidence[node_name(var, cell, inst)] = state
    return model, belief, tiled, evidence


def _next_readings(tiled, cell, inst) -> list[str]:
    """Names of the next reading copy of each feature of a rock (a new copy when already read)."""
    out = []
    for z in FEATURES:
        k = tiled.add_reading(z, cell, inst)
        out.append(node_name(z, cell, inst, k))
    return out


def test_readings_of_a_rock_with_evidence_follow_the_predictive(forest) -> None:
    model, belief, tiled, evidence = forest
    tiled = knowledge.TiledNetwork(model, 1, 2, dict(tiled.instances))
    nodes = _next_readings(tiled, (0, 0), 0)
    expected = _predictive(tiled, evidence, nodes)
    counts = _draw(belief, (0, 0), FEATURES, 0, np.random.default_rng(11))
    _assert_fits(counts, expected)
    # the test has power: the prior predictive of a rock (its own evidence ignored) is rejected
    own = {node_name("Z_colour", (0, 0), 0), node_name("Z_size", (0, 0), 0)}
    wrong = _predictive(tiled, {k: v for k, v in evidence.items() if k not in own}, nodes)
    stat, df = chi_square_statistic(counts, wrong)
    assert stat > 10 * chi_square_critical(df, P_VALUE)


def test_readings_of_a_fresh_rock_follow_the_predictive(forest) -> None:
    model, belief, tiled, evidence = forest
    b = belief.copy()
    fresh = b.add_instance("rock", (0, 0))
    t = knowledge.TiledNetwork(model, 1, 2, dict(tiled.instances))
    t.add_instance("rock", (0, 0))
    nodes = [node_name(z, (0, 0), fresh) for z in FEATURES]
    _assert_fits(_draw(b, (0, 0), FEATURES, fresh, np.random.default_rng(12)), _predictive(t, evidence, nodes))


def test_a_uv_reading_follows_the_predictive(forest) -> None:
    model, belief, tiled, evidence = forest
    t = knowledge.TiledNetwork(model, 1, 2, dict(tiled.instances))
    k = t.add_reading("U", (0, 0))
    expected = _predictive(t, evidence, [node_name("U", (0, 0), reading=k)])
    counts = np.zeros(3, dtype=np.int64)
    rng = np.random.default_rng(13)
    for _ in range(N // 4):
        counts[belief.sample_readings((0, 0), ["U"], rng)["U"]] += 1
    _assert_fits(counts, expected)


def test_sampling_does_not_change_the_belief(forest) -> None:
    _, belief, _, _ = forest
    n = belief.n_copies
    before = [belief.marg.copy(), belief.ev.copy(), belief.lam[:n].copy(), belief.msg[:n].copy()]
    rng = np.random.default_rng(1)
    for _ in range(100):
        belief.sample_readings((0, 0), FEATURES, rng, 1)
        belief.sample_readings((0, 1), ["U"], rng)
    assert belief.n_copies >= n
    for x, y in zip(before, [belief.marg, belief.ev, belief.lam[:n], belief.msg[:n]]):
        assert np.array_equal(x, y)


# -- kernels, where the belief is exact -------------------------------------------------------------
@pytest.mark.parametrize("cell", [(1, 1), (0, 2)], ids=["centre", "corner"])
def test_readings_with_kernels_and_target_evidence_follow_the_predictive(mars_pack, cell) -> None:
    """With kernels and evidence on the targets only the belief is exact; the predictive of a
    rock mixes the window's target marginals with the kernel weights."""
    model = knowledge.load(mars_pack)
    assert model.has_kernels
    belief = Belief(model, 3, 3)
    tiled = model.tile(3, 3)
    evidence = {}
    for c, state in (((0, 1), "desert"), ((1, 2), "crater"), ((1, 1), "riverbed")):
        belief.update("L", c, state)
        evidence[node_name("L", c)] = state
    rock = belief.add_instance("rock", cell)
    tiled.add_instance("rock", cell)
    nodes = [node_name(z, cell, rock) for z in FEATURES]
    expected = _predictive(tiled, evidence, nodes)
    # the kernel matters here: without it the predictive differs
    flat = model.without_kernels().tile(3, 3)
    flat.add_instance("rock", cell)
    assert np.abs(_predictive(flat, evidence, nodes) - expected).max() > 1e-3
    _assert_fits(_draw(belief, cell, FEATURES, rock, np.random.default_rng(21)), expected)


def test_readings_with_kernels_and_no_evidence_follow_the_predictive(mars_pack) -> None:
    model = knowledge.load(mars_pack)
    belief = Belief(model, 2, 2)
    tiled = model.tile(2, 2)
    rock = belief.add_instance("rock", (0, 0))
    tiled.add_instance("rock", (0, 0))
    expected = _predictive(tiled, {}, [node_name(z, (0, 0), rock) for z in FEATURES])
    _assert_fits(_draw(belief, (0, 0), FEATURES, rock, np.random.default_rng(22)), expected)


# -- instance counts and bare readings of the target ------------------------------------------------
DENSITY_DOMAIN = """
geoplan: 1
domain: {name: density-test, version: "1"}
plates:
  rock:
    inside: cell
    density: {given: L, probability: {dry: 0.02, wet: 0.1, flooded: 0.3}}
variables:
  L: {role: target, states: [dry, wet, flooded], prior: [0.5, 0.3, 0.2]}
  R: {plate: rock, states: [a, b], parents: [L], cpt: [[0.8, 0.2], [0.4, 0.6], [0.1, 0.9]]}
sensors:
  probe:
    readings:
      Zr: {measures: R, cpt: [[0.9, 0.1], [0.2, 0.8]]}
      Zl: {measures: L, states: [lo, hi], cpt: [[0.7, 0.3], [0.5, 0.5], [0.2, 0.8]]}
"""


@pytest.fixture(scope="module")
def density():
    """The density domain on 1 x 2: one rock found in 30 searched sub-cells of (0, 0), a rock
    reading and a reading of L itself."""
    model = knowledge.loads(DENSITY_DOMAIN)
    belief = Belief(model, 1, 2)
    tiled = model.tile(1, 2)
    belief.add_instance("rock", (0, 0))
    tiled.add_instance("rock", (0, 0))
    belief.survey("rock", (0, 0), 30)
    tiled.survey("rock", (0, 0), 30)
    belief.update("Zr", (0, 0), "b", instance=0)
    belief.update("Zl", (0, 0), "hi")
    evidence = {"Zr[0,0,#0]": "b", "Zl[0,0]": "hi", count_node_name("rock", (0, 0)): COUNT_STATES[0]}
    return model, belief, tiled, evidence


def test_instance_counts_follow_the_mixture_of_binomials(density) -> None:
    model, belief, tiled, evidence = density
    marginal = _predictive(tiled, evidence, ["L[0,0]"])
    assert np.abs(belief.marginal("L", (0, 0)) - marginal).max() <= 1e-9
    p = model.plates["rock"].density.probability
    n = 20
    mixture = np.array([sum(marginal[l] * math.comb(n, k) * p[l] ** k * (1 - p[l]) ** (n - k) for l in range(3))
                        for k in range(n + 1)])
    assert abs(mixture.sum() - 1.0) < 1e-12
    rng = np.random.default_rng(31)
    counts = np.zeros(n + 1, dtype=np.int64)
    for _ in range(N):
        counts[belief.sample_instance_count("rock", (0, 0), n, rng)] += 1
    _assert_fits(counts, mixture)
    # and not the mixture under the prior of L
    prior = model.variables["L"].table
    wrong = np.array([sum(prior[l] * math.comb(n, k) * p[l] ** k * (1 - p[l]) ** (n - k) for l in range(3))
                      for k in range(n + 1)])
    stat, df = chi_square_statistic(counts, wrong)
    assert stat > chi_square_critical(df, P_VALUE)


def test_a_reading_of_the_target_follows_the_predictive(density) -> None:
    model, belief, tiled, evidence = density
    t = knowledge.TiledNetwork(model, 1, 2, dict(tiled.instances), {}, dict(tiled.surveys))
    k = t.add_reading("Zl", (0, 0))
    expected = _predictive(t, evidence, [node_name("Zl", (0, 0), reading=k)])
    n_copies, marg = belief.n_copies, belief.marg.copy()
    rng = np.random.default_rng(32)
    counts = np.zeros(2, dtype=np.int64)
    for _ in range(N // 4):
        counts[belief.sample_readings((0, 0), ["Zl"], rng)["Zl"]] += 1
    _assert_fits(counts, expected)
    assert belief.n_copies == n_copies and np.array_equal(belief.marg, marg)


# -- determinism ---------------------------------------------------------------------------------------
def test_the_same_seed_gives_the_same_samples(forest, density) -> None:
    _, belief, _, _ = forest
    _, dbelief, _, _ = density

    def run(seed: int) -> list:
        rng = np.random.default_rng(seed)
        out = []
        for _ in range(200):
            out.append(tuple(belief.sample_readings((0, 0), FEATURES, rng, 0).values()))
            out.append(dbelief.sample_instance_count("rock", (0, 1), 50, rng))
            out.append(dbelief.sample_readings((0, 1), ["Zl"], rng)["Zl"])
        return out

    assert run(5) == run(5)
    assert run(5) != run(6)
