"""On a forest the belief engines are exact (docs/model.md section 8.6).

A tree template without kernels tiles into a forest of per-cell trees.  There, the online
engine (assumed-density filtering, one reading at a time or a view at a time), its loopy
refinement and the generic loopy BP on the expanded pgmpy network must all equal pgmpy's
variable elimination on ``TiledNetwork.to_pgmpy()`` on every latent copy, whatever the
evidence: hard or soft, repeated readings, evidence on latent variables, surveys.
"""

from __future__ import annotations

import numpy as np
import pytest
import yaml
from hypothesis import HealthCheck, Phase, find, given, settings
from hypothesis import strategies as st
from pgmpy.factors.discrete import TabularCPD
from pgmpy.inference import VariableElimination

import knowledge
from engine_strategies import (
    Read, Scenario, belief_from, belief_marginals, exact_marginals, expand, latent_copies, mars_scenario,
    polytree_networks, scenarios, tree_templates,
)
from knowledge import node_name
from knowledge.inference import Belief, unsupported_reason
from knowledge.inference.loopy import loopy_bp

TOL = 1e-9
SETTINGS = settings(max_examples=50, deadline=None, suppress_health_check=[HealthCheck.too_slow])


def _loopy(net, evidence, names) -> dict[str, np.ndarray]:
    res = loopy_bp(net, evidence, tol=1e-14, max_iter=200)
    assert res.converged, res
    out = {}
    for n in names:
        states = list(net.get_cpds(n).state_names[n])
        out[n] = np.array([res.marginals[n][s] for s in states])
    return out


def _assert_close(got: dict[str, np.ndarray], want: dict[str, np.ndarray], what: str, tol: float = TOL) -> None:
    assert set(got) == set(want)
    worst = max(want, key=lambda n: float(np.abs(got[n] - want[n]).max()))
    err = float(np.abs(got[worst] - want[worst]).max())
    assert err <= tol, f"{what}: {worst} is {got[worst]}, exact {want[worst]} (error {err:.3g})"


# -- random tree templates --------------------------------------------------------------------
@st.composite
def _forest_cases(draw: st.DrawFn):
    template = draw(tree_templates(kernels=False))
    model = template.model()
    return template, model, draw(scenarios(model))


@SETTINGS
@given(_forest_cases())
def test_every_engine_equals_variable_elimination_on_random_forests(case) -> None:
    template, model, sc = case
    assert unsupported_reason(model) is None, template.text
    copies = latent_copies(model, sc)
    ex = expand(model, sc)
    exact = exact_marginals(ex.net, ex.evidence, copies)

    online = belief_from(model, sc, mode="update")
    _assert_close(belief_marginals(online, copies), exact, "online, one reading at a time")
    targets = online.target_marginals()
    for r, c in sc.cells:
        assert np.abs(targets[r, c] - exact[node_name("L", (r, c))]).max() <= TOL

    view = belief_from(model, sc, mode="view")
    _assert_close(belief_marginals(view, copies), exact, "online, a view at a time")

    res = online.refine(tol=1e-12, max_iter=50)
    assert res.converged
    _assert_close(belief_marginals(online, copies), exact, "refine()")

    _assert_close(_loopy(ex.net, ex.evidence, copies), exact, "loopy_bp on the expanded network")


@SETTINGS
@given(_forest_cases(), st.randoms(use_true_random=False))
def test_the_order_of_readings_does_not_matter_on_a_forest(case, random) -> None:
    _, model, sc = case
    order = list(range(len(sc.events)))
    random.shuffle(order)
    copies = latent_copies(model, sc)
    a = belief_marginals(belief_from(model, sc), copies)
    b = belief_marginals(belief_from(model, sc.reordered(order)), copies)
    _assert_close(b, a, "another order of the same readings", tol=1e-12)


# -- the Mars pack without kernels ------------------------------------------------------------
@pytest.fixture(scope="module")
def mars_forest(mars_pack):
    """Mars without kernels on 4 x 4 with 2-3 rocks per cell, repeated, soft and UV readings."""
    model = knowledge.load(mars_pack).without_kernels()
    assert not model.has_kernels
    sc = mars_scenario(4, 4, np.random.default_rng(20170301), rocks=(2, 3), p_feature=0.8,
                       p_repeat=0.35, p_soft=0.3, p_uv=0.7)
    reads = [e for e in sc.events if isinstance(e, Read)]
    keys = [(e.variable, e.cell, e.instance) for e in reads]
    # the scenario covers what the test claims to cover
    assert any(e.soft for e in reads) and any(not e.soft for e in reads)
    assert any(keys.count(k) > 1 for k in keys if k[0] == "U")
    assert any(keys.count(k) > 1 for k in keys if k[0] != "U")
    copies = latent_copies(model, sc)
    ex = expand(model, sc)
    exact = exact_marginals(ex.net, ex.evidence, copies)
    return model, sc, copies, ex, exact


def test_mars_forest_online_equals_variable_elimination(mars_forest) -> None:
    model, sc, copies, _, exact = mars_forest
    assert {v for v, _, _ in copies.values()} == {"L", "B", "R", "F_colour", "F_size", "F_circularity"}
    _assert_close(belief_marginals(belief_from(model, sc, "update"), copies), exact, "online")
    _assert_close(belief_marginals(belief_from(model, sc, "view"), copies), exact, "online by views")


def test_mars_forest_refine_equals_variable_elimination(mars_forest) -> None:
    model, sc, copies, _, exact = mars_forest
    belief = belief_from(model, sc)
    assert belief.refine(tol=1e-12).converged
    _assert_close(belief_marginals(belief, copies), exact, "refine()")


def test_mars_forest_generic_loopy_equals_variable_elimination(mars_forest) -> None:
    _, _, copies, ex, exact = mars_forest
    _assert_close(_loopy(ex.net, ex.evidence, copies), exact, "loopy_bp")


def test_mars_forest_reading_order_does_not_matter(mars_forest) -> None:
    model, sc, copies, _, exact = mars_forest
    order = np.random.default_rng(7).permutation(len(sc.events))
    _assert_close(belief_marginals(belief_from(model, sc.reordered(order)), copies), exact, "reordered")


def test_update_many_equals_one_update_at_a_time(mars_pack) -> None:
    model = knowledge.load(mars_pack).without_kernels()
    rng = np.random.default_rng(3)
    cells = [(int(r), int(c)) for r, c in rng.integers(0, 3, size=(40, 2))]
    a, b = Belief(model, 3, 3), Belief(model, 3, 3)
    for bel in (a, b):
        for cell in sorted(set(cells)):
            bel.add_instance("rock", cell)
    hard = rng.integers(0, 3, size=40)
    soft = rng.random((40, 3)) + 0.01
    a.update_many("Z_colour", cells, hard, [0] * 40)
    a.update_many("U", cells, soft)
    for cell, h, s in zip(cells, hard, soft):
        b.update("Z_colour", cell, int(h), instance=0)
        b.update("U", cell, s)
    assert np.abs(a.marg - b.marg).max() <= 1e-12
    for cell in sorted(set(cells)):
        assert np.abs(a.marginal("R", cell, 0) - b.marginal("R", cell, 0)).max() <= 1e-12
        assert np.abs(a.marginal("B", cell) - b.marginal("B", cell)).max() <= 1e-12


# -- a perfect sensor -------------------------------------------------------------------------
def perfect_colour_model(text: str, kernels: bool) -> knowledge.KnowledgeModel:
    """The Mars pack with an identity confusion matrix for Z_colour."""
    data = yaml.safe_load(text)
    states = list(data["variables"]["F_colour"]["states"])
    data["sensors"]["camera"]["readings"]["Z_colour"]["cpt"] = {
        s: {t: 1.0 if s == t else 0.0 for t in states} for s in states}
    model = knowledge.loads(yaml.safe_dump(data, sort_keys=False))
    return model if kernels else model.without_kernels()


def _snapshot(b: Belief) -> list[np.ndarray]:
    n = b.n_copies
    return [b.marg.copy(), b.ev.copy(), b.zc.copy(), b.ent.copy(), b.lam[:n].copy(), b.msg[:n].copy()]


@pytest.mark.parametrize("kernels", [False, True], ids=["forest", "kernels"])
def test_a_perfect_sensor_read_twice_changes_nothing_the_second_time(mars_text, kernels) -> None:
    model = perfect_colour_model(mars_text, kernels)
    belief = Belief(model, 3, 3)
    rocks = [belief.add_instance("rock", (1, 1)), belief.add_instance("rock", (1, 1))]
    belief.add_instance("rock", (0, 1))
    belief.update("Z_size", (0, 1), "large", instance=0)
    belief.update("U", (1, 1), "high")
    dh = belief.update("Z_colour", (1, 1), "light", instance=rocks[0])
    assert dh < 0  # the first reading is informative
    before = _snapshot(belief)
    marg_before = {v: belief.marginal(v, (1, 1), rocks[0]) for v in ("R", "F_colour", "F_size")}
    dh2 = belief.update("Z_colour", (1, 1), "light", instance=rocks[0])
    assert abs(dh2) <= 1e-15
    for x, y in zip(before, _snapshot(belief)):
        assert np.abs(x - y).max() <= 1e-15
    for v, m in marg_before.items():
        assert np.abs(belief.marginal(v, (1, 1), rocks[0]) - m).max() <= 1e-15
    assert belief.marginal("F_colour", (1, 1), rocks[0])[2] == pytest.approx(1.0, abs=1e-15)


def test_a_perfect_sensor_read_twice_in_pgmpy_too(mars_text) -> None:
    """The reference agrees: a second identical perfect reading is a copy that adds nothing."""
    model = perfect_colour_model(mars_text, kernels=False)
    sc = Scenario(1, 2, {("rock", (0, 0)): 1}, [Read("Z_colour", (0, 0), 0, 2), Read("U", (0, 0), None, 0)])
    twice = Scenario(1, 2, dict(sc.instances), [*sc.events, Read("Z_colour", (0, 0), 0, 2)])
    copies = latent_copies(model, sc)
    once_ex, twice_ex = expand(model, sc), expand(model, twice)
    a = exact_marginals(once_ex.net, once_ex.evidence, copies)
    b = exact_marginals(twice_ex.net, twice_ex.evidence, copies)
    _assert_close(b, a, "VE with the perfect reading repeated", tol=1e-12)
    _assert_close(belief_marginals(belief_from(model, twice), copies), a, "online", tol=1e-12)


# -- the reference itself -----------------------------------------------------------------------
def test_soft_readings_as_extra_children_equal_pgmpy_virtual_evidence(mars_pack) -> None:
    """The expanded network's soft-reading children are virtual evidence: check against pgmpy's."""
    model = knowledge.load(mars_pack).without_kernels()
    lik = (0.2, 0.9, 0.5)
    sc = Scenario(1, 1, {("rock", (0, 0)): 1},
                  [Read("Z_size", (0, 0), 0, 0), Read("Z_colour", (0, 0), 0, lik)])
    ex = expand(model, sc)
    name = "L[0,0]"
    ours = exact_marginals(ex.net, ex.evidence, [name])[name]
    plain = model.tile(1, 1)
    plain.add_instance("rock", (0, 0))
    net = plain.to_pgmpy()
    z = "Z_colour[0,0,#0]"
    virtual = TabularCPD(z, 3, np.array(lik).reshape(3, 1), state_names={z: list(model.variables["Z_colour"].states)})
    ref = VariableElimination(net).query([name], evidence={"Z_size[0,0,#0]": "small"},
                                         virtual_evidence=[virtual], show_progress=False).values
    assert np.abs(ours - ref).max() <= 1e-12
    assert np.abs(ours - model.variables["L"].table).max() > 1e-3  # the evidence moved L


# -- generic loopy BP on polytrees ---------------------------------------------------------------
@settings(max_examples=60, deadline=None)
@given(polytree_networks())
def test_generic_loopy_bp_is_exact_on_polytrees(case) -> None:
    net, evidence = case
    assert net.check_model()
    names = [n for n in net.nodes() if n not in evidence]
    exact = exact_marginals(net, evidence, names)
    _assert_close(_loopy(net, evidence, names), exact, "loopy_bp on a polytree")


def test_polytrees_do_have_nodes_with_two_parents() -> None:
    """The generator covers what the test above claims (not only trees)."""
    net, _ = find(polytree_networks(), lambda c: any(len(list(c[0].get_parents(n))) == 2 for n in c[0].nodes()),
                  settings=settings(phases=[Phase.generate], max_examples=200, database=None))
    assert any(len(list(net.get_parents(n))) == 2 for n in net.nodes())


# -- which models the online engine takes ----------------------------------------------------------
_ROCK_BELOW_B = """
geoplan: 1
domain: {name: below-b, version: "1"}
plates:
  rock: {inside: cell}
variables:
  L: {role: target, states: [a, b], prior: [0.5, 0.5]}
  B: {states: [x, y], parents: [L], cpt: [[0.3, 0.7], [0.6, 0.4]]}
  R: {plate: rock, states: [u, v], parents: [B], cpt: [[0.3, 0.7], [0.6, 0.4]]}
"""

_DENSITY_GIVEN_B = """
geoplan: 1
domain: {name: density-b, version: "1"}
plates:
  rock: {inside: cell, density: {given: B, probability: {x: 0.1, y: 0.2}}}
variables:
  L: {role: target, states: [a, b], prior: [0.5, 0.5]}
  B: {states: [x, y], parents: [L], cpt: [[0.3, 0.7], [0.6, 0.4]]}
  R: {plate: rock, states: [u, v], parents: [L], cpt: [[0.3, 0.7], [0.6, 0.4]]}
"""


@pytest.mark.parametrize("text", [_ROCK_BELOW_B, _DENSITY_GIVEN_B], ids=["rock-below-B", "density-given-B"])
def test_unsupported_reason_agrees_with_belief(text) -> None:
    model = knowledge.loads(text)
    try:
        Belief(model, 1, 1)
        accepted = True
    except knowledge.KnowledgeError:
        accepted = False
    assert (unsupported_reason(model) is None) == accepted


def test_query_with_the_loopy_engine_falls_back_to_generic_loopy_bp() -> None:
    from geoplan.query import run_query

    model = knowledge.loads(_ROCK_BELOW_B)
    evidence, targets = {"R[0,0,#0]": "u"}, ["L[0,0]", "B[0,0]"]
    exact = run_query(model, evidence, targets, grid=(1, 1), engine="exact")
    loopy = run_query(model, evidence, targets, grid=(1, 1), engine="loopy")
    for t in targets:
        assert np.abs(np.array(list(loopy[t].values())) - np.array(list(exact[t].values()))).max() <= 1e-9


def test_query_engines_agree_on_a_forest(mars_pack) -> None:
    """``run_query`` with each engine on Mars without kernels: repeated readings named ``@1``."""
    from geoplan.query import run_query

    model = knowledge.load(mars_pack).without_kernels()
    evidence = {"Z_colour[0,0,#0]": "light", "Z_colour[0,0,#0]@1": "grey", "Z_size[0,0,#1]": "large",
                "U[1,1]": "high", "U[1,1]@1": "medium", "Z_circularity[1,0,#0]": "angular", "L[0,1]": "crater"}
    targets = ["L[0,0]", "L[1,1]", "L[1,0]", "R[0,0,#0]", "F_size[0,0,#1]", "B[1,1]", "B[0,1]"]
    exact = run_query(model, evidence, targets, grid=(2, 2), engine="exact")
    for engine in ("online", "loopy"):
        got = run_query(model, evidence, targets, grid=(2, 2), engine=engine)
        for t in targets:
            assert list(got[t]) == list(exact[t])
            assert np.abs(np.array(list(got[t].values())) - np.array(list(exact[t].values()))).max() <= TOL, \
                (engine, t)
