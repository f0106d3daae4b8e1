"""With spatial kernels the belief engines approximate exact inference: measured error bounds.

The Mars pack's B and R depend on L through a radius-1 Gaussian kernel, so the tiled network
has loops.  On small tilings with seeded random evidence (rocks, repeated and soft readings,
UV readings; ``KERNEL_SCENARIO`` in engine_strategies.py) the largest absolute marginal
error of L, B and R against pgmpy's variable elimination must stay within the bounds
measured by ``benchmarks/measure_accuracy.py --part kernel`` (docs/engine-accuracy.md), for the online
engine (assumed-density filtering) and for ``Belief.refine()`` (loopy BP).  ``refine()`` and
the generic ``loopy_bp`` on the expanded network reach the same fixed point, on the Mars pack
and on random tree templates with kernels.  Where the
evidence touches the kernels without closing a loop (one unit, or units whose windows do not
overlap) both engines are exact.
"""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import HealthCheck, assume, given, settings
from hypothesis import strategies as st

import knowledge
from engine_strategies import (
    KERNEL_VARIABLES, Read, Scenario, belief_from, belief_marginals, exact_marginals, expand, kernel_accuracy,
    latent_copies, scenarios, tree_templates,
)

#: Largest errors measured by benchmarks/measure_accuracy.py --part kernel (2x2 .. 5x5; docs/engine-accuracy.md),
#: times 1.5, rounded up; Mars pack 1.1.0: online L 0.03327, B 0.02809, R 0.01126; loopy L 0.00313,
#: B 0.00126, R 0.00446.  Keys: "<engine> <variable>".
BOUNDS = {
    "online L": 0.050, "online B": 0.043, "online R": 0.017,
    "loopy L": 0.0047, "loopy B": 0.0019, "loopy R": 0.0067,
}
#: The project's target for loopy BP on the Mars pack.
LOOPY_TARGET = 0.02
#: (grid side, seed): a subset of the measured evidence sets.
CASES = [(2, s) for s in range(6)] + [(3, s) for s in range(4)] + [(4, s) for s in range(3)] + [(5, 0)]
#: Cases also run through the generic loopy_bp (slower: pure numpy on the expanded network).
GENERIC = {(2, 0), (2, 1), (3, 0), (4, 0)}


@pytest.fixture(scope="module")
def mars(mars_pack) -> knowledge.KnowledgeModel:
    model = knowledge.load(mars_pack)
    assert model.has_kernels
    return model


@pytest.fixture(scope="module")
def measured(mars) -> dict[tuple[int, int], dict[str, float]]:
    return {case: kernel_accuracy(mars, *case, generic=case in GENERIC) for case in CASES}


@pytest.mark.parametrize("key", sorted(BOUNDS))
def test_errors_are_within_the_measured_bounds(measured, key) -> None:
    worst_case = max(measured, key=lambda c: measured[c][key])
    worst = measured[worst_case][key]
    assert worst <= BOUNDS[key], f"{key}: {worst:.4f} on {worst_case[0]}x{worst_case[0]} seed {worst_case[1]}"


def test_loopy_bp_meets_the_target_on_the_mars_pack(measured) -> None:
    for v in KERNEL_VARIABLES:
        assert max(m[f"loopy {v}"] for m in measured.values()) <= LOOPY_TARGET


def test_refine_is_more_accurate_than_the_online_engine(measured) -> None:
    for v in KERNEL_VARIABLES:
        assert max(m[f"loopy {v}"] for m in measured.values()) < max(m[f"online {v}"] for m in measured.values())


def test_the_approximation_is_measurable(measured) -> None:
    """The evidence does create loops: the online engine is not exact (else the bounds are vacuous)."""
    assert max(m["online L"] for m in measured.values()) > 1e-3


def test_refine_reaches_the_fixed_point_of_the_generic_loopy_bp(measured) -> None:
    for case in GENERIC:
        assert measured[case]["refine vs loopy_bp"] <= 1e-6, case


def test_the_kernels_matter_in_these_scenarios(mars) -> None:
    """Exact marginals with and without kernels differ by much more than the loopy bound."""
    from engine_strategies import KERNEL_SCENARIO, mars_scenario

    sc = mars_scenario(3, 3, np.random.default_rng(0), **KERNEL_SCENARIO)
    names = [n for n, c in latent_copies(mars, sc).items() if c[0] == "L"]
    with_k, without = expand(mars, sc), expand(mars.without_kernels(), sc)
    a = exact_marginals(with_k.net, with_k.evidence, names)
    b = exact_marginals(without.net, without.evidence, names)
    assert max(float(np.abs(a[n] - b[n]).max()) for n in names) > 5 * BOUNDS["loopy L"]


# -- evidence that touches the kernels without closing a loop: exact ------------------------------------
_ROCK: list[tuple[str, int | tuple[float, ...]]] = [("Z_colour", 2), ("Z_size", (0.2, 1.0, 0.5)), ("Z_circularity", 0), ("Z_colour", 1)]


def _rock_at(cell, inst: int = 0) -> list[Read]:
    return [Read(z, cell, inst, v) for z, v in _ROCK]


@pytest.mark.parametrize("events", [
    pytest.param(_rock_at((1, 1)), id="rock-centre"),
    pytest.param(_rock_at((0, 2)), id="rock-corner"),
    pytest.param(_rock_at((1, 0)), id="rock-edge"),
    pytest.param([Read("U", (2, 1), None, 2), Read("U", (2, 1), None, (0.3, 1.0, 0.1))], id="uv-twice"),
    pytest.param(_rock_at((0, 0)) + [Read("U", (3, 3), None, 0)] + _rock_at((3, 0)), id="disjoint-windows"),
])
def test_evidence_without_loops_is_exact_with_kernels(mars, events) -> None:
    size = 4 if any(e.cell[0] == 3 for e in events) else 3
    instances = {("rock", e.cell): 1 for e in events if e.variable != "U"}
    sc = Scenario(size, size, instances, list(events))
    copies = latent_copies(mars, sc)
    ex = expand(mars, sc)
    exact = exact_marginals(ex.net, ex.evidence, copies)
    prior = mars.variables["L"].table
    assert max(float(np.abs(exact[n] - prior).max()) for n, c in copies.items() if c[0] == "L") > 1e-2
    belief = belief_from(mars, sc)
    for name, got in belief_marginals(belief, copies).items():
        assert np.abs(got - exact[name]).max() <= 1e-9, f"online: {name}"
    assert belief.refine(tol=1e-12).converged
    for name, got in belief_marginals(belief, copies).items():
        assert np.abs(got - exact[name]).max() <= 1e-9, f"refine: {name}"


# -- random tree templates with kernels ------------------------------------------------------------
@st.composite
def _kernel_cases(draw: st.DrawFn):
    template = draw(tree_templates(kernels=True, max_plates=1))
    model = template.model()
    return template, model, draw(scenarios(model, grids=((1, 2), (2, 2), (1, 3)), max_instances=1, max_events=8))


@settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(_kernel_cases())
def test_refine_reaches_the_generic_fixed_point_on_random_kernel_templates(case) -> None:
    from knowledge.inference.loopy import loopy_bp

    template, model, sc = case
    copies = latent_copies(model, sc)
    belief = belief_from(model, sc)
    for name, m in belief_marginals(belief, copies).items():  # the online pass is a distribution
        assert np.all(np.isfinite(m)) and abs(m.sum() - 1.0) <= 1e-9, name
    res = belief.refine(tol=1e-11, max_iter=500)
    ex = expand(model, sc)
    ref = loopy_bp(ex.net, ex.evidence, tol=1e-11, max_iter=2000)
    assume(res.converged and ref.converged)
    for name, got in belief_marginals(belief, copies).items():
        want = np.array([ref.marginals[name][s] for s in model.variables[copies[name][0]].states])
        assert np.abs(got - want).max() <= 1e-6, (name, template.text)
