"""Property tests: compiled networks of random knowledge files against brute-force enumeration.

For random valid knowledge files (``strategies.knowledge_models``) and small tilings with
random instances, repeated readings, density surveys and evidence, the pgmpy network the
compiler builds must be a valid Bayesian network whose exact posteriors (variable
elimination) equal those of :mod:`oracle`, which sums the joint written from docs/model.md.
"""

from __future__ import annotations

import math

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from pgmpy.inference import VariableElimination

import knowledge
from oracle import Tiling, enumerate_tiling, read_template, template_copy, template_name, template_tiling
from strategies import GeneratedModel, knowledge_models, template_evidence, tilings

TOL = 1e-9
SETTINGS = settings(max_examples=120, deadline=None, suppress_health_check=[HealthCheck.too_slow])


def _tile(model: knowledge.KnowledgeModel, tiling: Tiling) -> knowledge.TiledNetwork:
    """The compiler's tiling of ``model`` holding the same instances, readings and surveys."""
    tiled = model.tile(tiling.rows, tiling.cols)
    for (plate, cell), n in tiling.instances.items():
        for _ in range(n):
            tiled.add_instance(plate, cell)
    for (var, cell, inst), n in tiling.readings.items():
        for _ in range(n - 1):
            tiled.add_reading(var, cell, inst)
    for (plate, cell), n in tiling.surveys.items():
        tiled.survey(plate, cell, n)
    return tiled


def _count_evidence(generated: GeneratedModel, tiling: Tiling) -> dict[str, str]:
    """Evidence that selects the Binomial likelihood of each informative survey."""
    out = {}
    for (plate, (r, c)) in tiling.surveys:
        density = generated.template.densities.get(plate)
        if density is not None and density[0] is not None:
            out[f"{plate}.count[{r},{c}]"] = "observed"
    return out


def _constant_surveys(generated: GeneratedModel, tiling: Tiling) -> bool:
    """Whether a survey has a constant density (a factor the compiler rightly leaves out)."""
    densities = generated.template.densities
    return any(plate in densities and densities[plate][0] is None for plate, _ in tiling.surveys)


def _assert_marginals_equal(net, evidence: dict[str, str], expected: dict[str, dict[str, float]],
                            rename=lambda n: n) -> None:
    ve = VariableElimination(net)
    for node, dist in expected.items():
        name = rename(node)
        f = ve.query([name], evidence=evidence, show_progress=False)
        got = dict(zip(f.state_names[name], (float(p) for p in f.values)))
        assert got.keys() == dist.keys(), node
        for state, p in dist.items():
            assert got[state] == pytest.approx(p, abs=TOL), (node, state, got, dist)


@SETTINGS
@given(knowledge_models(), st.data())
def test_tiled_network_equals_enumeration(generated: GeneratedModel, data: st.DataObject) -> None:
    tiling, evidence = data.draw(tilings(generated), label="tiling and evidence")
    model = knowledge.loads(generated.text)
    net = _tile(model, tiling).to_pgmpy()
    assert net.check_model() is True
    expected = enumerate_tiling(generated.template, tiling, evidence)
    assert set(net.nodes()) == (set(expected.marginals) | set(evidence)
                                | set(_count_evidence(generated, tiling)))
    full_evidence = {**evidence, **_count_evidence(generated, tiling)}
    _assert_marginals_equal(net, full_evidence, expected.marginals)
    if full_evidence and not _constant_surveys(generated, tiling):
        joint = VariableElimination(net).query(list(full_evidence), joint=True, show_progress=False)
        assert joint.get_value(**full_evidence) == pytest.approx(expected.p_evidence, rel=1e-9, abs=1e-300)


@SETTINGS
@given(knowledge_models(), st.data())
def test_template_network_equals_enumeration_on_one_cell(generated: GeneratedModel,
                                                         data: st.DataObject) -> None:
    evidence = data.draw(template_evidence(generated), label="evidence")
    net = knowledge.loads(generated.text).template_network()
    assert net.check_model() is True
    template = generated.template
    tiling = template_tiling(template)
    expected = enumerate_tiling(template, tiling, {template_copy(template, n): s for n, s in evidence.items()})
    assert set(net.nodes()) == {template_name(n) for n in expected.marginals} | set(evidence)
    _assert_marginals_equal(net, evidence, expected.marginals, rename=template_name)


# -- the oracle itself -------------------------------------------------------------------------
HAND_EXAMPLE = """
geoplan: 1
domain: {name: hand, version: "1"}
plates:
  rock: {inside: cell, density: {given: L, probability: {dry: 0.1, wet: 0.4}}}
variables:
  L: {role: target, states: [dry, wet], prior: [0.3, 0.7]}
  X:
    states: [lo, hi]
    parents: [L]
    cpt: {dry: [0.8, 0.2], wet: [0.4, 0.6]}
    kernel: {parent: L, type: gaussian, sigma: 1.0, radius: 1}
"""


def test_oracle_on_a_hand_example() -> None:
    template = read_template(HAND_EXAMPLE)
    # 1 x 2 grid, X[0,0] = hi observed, 3 of 5 sub-cells of cell (0,1) hold rocks
    tiling = Tiling(1, 2, {("rock", (0, 1)): 3}, surveys={("rock", (0, 1)): 5})
    got = enumerate_tiling(template, tiling, {"X[0,0]": "hi"}, ["L[0,1]", "L[0,0]"])
    w_self, w_other = 1 / (1 + math.exp(-0.5)), math.exp(-0.5) / (1 + math.exp(-0.5))
    prior = {"dry": 0.3, "wet": 0.7}
    hi = {"dry": 0.2, "wet": 0.6}
    survey = {"dry": 10 * 0.1**3 * 0.9**2, "wet": 10 * 0.4**3 * 0.6**2}
    joint = {(a, b): prior[a] * prior[b] * (w_self * hi[a] + w_other * hi[b]) * survey[b]
             for a in prior for b in prior}  # (L[0,0], L[0,1])
    total = sum(joint.values())
    assert got.p_evidence == pytest.approx(total, rel=1e-12)
    for b in prior:
        assert got.marginals["L[0,1]"][b] == pytest.approx(sum(joint[a, b] for a in prior) / total, rel=1e-12)
        assert got.marginals["L[0,0]"][b] == pytest.approx(sum(joint[b, a] for a in prior) / total, rel=1e-12)


@settings(max_examples=30, deadline=None)
@given(knowledge_models(), st.data())
def test_oracle_shortcuts_agree_with_the_full_sum(generated: GeneratedModel, data: st.DataObject) -> None:
    """Dropping barren copies and summing instances apart change nothing."""
    tiling, evidence = data.draw(tilings(generated, budget=2000), label="tiling and evidence")
    full = enumerate_tiling(generated.template, tiling, evidence)
    some = data.draw(st.lists(st.sampled_from(sorted(full.marginals)), min_size=1, max_size=2, unique=True)
                     if full.marginals else st.just([]), label="targets")
    part = enumerate_tiling(generated.template, tiling, evidence, some)
    assert part.p_evidence == pytest.approx(full.p_evidence, rel=1e-12)
    for t in some:
        for s, p in full.marginals[t].items():
            assert part.marginals[t][s] == pytest.approx(p, abs=1e-12)
