"""The general engine against exact inference on worlds drawn from the model: measured bounds.

On seeded 2 x 2 worlds drawn from each model of ``WORLD_MODELS`` (the Mars pack and the two
benchmark models of benchmarks/models/: ``world_scenario`` in engine_strategies.py), the
largest absolute error of loopy BP's converged fixed point (``ClusterBelief(exact=False)``)
against pgmpy's variable elimination must stay within ``BOUNDS``, and the belief a mission
holds there (exact inference: docs/model.md section 8.7) must equal it to 1e-9.  Each bound is 1.5 times the largest error
that ``benchmarks/measure_accuracy.py`` measured over its 20 worlds at 2 x 2 (world seeds
``[2, 0..19]``; docs/engine-accuracy.md), rounded up; the worlds here use other seeds
(``[2, 1000..1005]``).  A plan whose kernels are made sharper (the own cell's weight doubled)
must break the bound on these worlds, so the bound is tight enough to see a wrong kernel.

The constructed two-fixed-point case (32 rocks in one cell of a 2 x 2 Mars grid, half read
as riverbed, half as crater; on Mars pack 1.1.0 16 such rocks still have one fixed point,
24 and 32 two: ``benchmarks/measure_accuracy.py --part bistable``) checks what the engine
does there: it keeps the fixed point its residual schedule reaches from the previous belief;
a refine from random messages can land on the other one.
"""

from __future__ import annotations

import dataclasses
from pathlib import Path

import numpy as np
import pytest

import knowledge
from engine_strategies import WORLD_MODELS, world_accuracy, world_scenario
from knowledge.inference import ClusterBelief
from knowledge.inference.cluster import cluster_plan_for
from knowledge.inference.cluster_plan import ClusterPlan

REPO = Path(__file__).resolve().parent.parent

#: 1.5 x the largest |error| measured at 2 x 2 over the benchmark's 20 worlds, rounded up:
#: mars 0.00496 (pack 1.1.0), plant 0.0014, landcover 0.0016 (docs/engine-accuracy.md).
BOUNDS = {"mars": 0.0075, "plant": 0.0021, "landcover": 0.0024}
#: The world seeds checked here (the benchmark uses [2, 0] .. [2, 19]).
SEEDS = range(1000, 1006)


def _sharper(plan: ClusterPlan) -> ClusterPlan:
    """A copy of ``plan`` whose kernel windows weigh the own cell twice (renormalised)."""
    w = plan.win_w.copy()
    own = plan.win_idx == np.arange(plan.n_cells)[None, :, None]
    w[own] *= 2.0
    total = w.sum(axis=2, keepdims=True)
    w = np.divide(w, total, out=w, where=total > 0)
    return dataclasses.replace(plan, win_w=w)


def _worst(name: str, plan: ClusterPlan | None = None, seeds: range = SEEDS) -> tuple[float, int, float]:
    path, subgrid, p_cell = WORLD_MODELS[name]
    model = knowledge.load(REPO / path)
    worst, at, gap = 0.0, -1, 0.0
    for k in seeds:
        ws = world_scenario(model, 2, np.random.default_rng([2, k]), subgrid, p_cell)
        res = world_accuracy(model, ws, seed=k, plan=plan)
        gap = max(gap, res["gap"])
        # the belief a mission holds on this 2 x 2 grid is exact inference (docs/model.md section 8.7)
        # of the plan it runs (a changed plan is exact inference of another model)
        assert res["exact"] and (plan is not None or res["held"].max() <= 1e-9), (name, k, float(res["held"].max()))
        if res["cluster"].max() > worst:
            worst, at = float(res["cluster"].max()), k
    return worst, at, gap


@pytest.mark.parametrize("name", sorted(BOUNDS))
def test_error_on_drawn_worlds_is_within_the_measured_bound(name: str) -> None:
    worst, at, gap = _worst(name)
    assert gap <= 1e-4, f"{name}: two fixed points on a drawn world (gap {gap:.2e})"
    assert worst <= BOUNDS[name], f"{name}: |error| {worst:.4f} on world [2, {at}] > bound {BOUNDS[name]}"


@pytest.mark.parametrize("name", sorted(BOUNDS))
def test_the_bound_sees_a_wrong_kernel(name: str) -> None:
    model = knowledge.load(REPO / WORLD_MODELS[name][0])
    worst, _, _ = _worst(name, plan=_sharper(cluster_plan_for(model, 2, 2)), seeds=SEEDS[:3])
    assert worst > BOUNDS[name], f"{name}: a sharper kernel stays within the bound ({worst:.4f})"


def test_the_engine_keeps_the_fixed_point_it_reaches() -> None:
    model = knowledge.load(REPO / "domains" / "mars")
    riverbed = {"Z_colour": 2, "Z_size": 0, "Z_circularity": 2}
    crater = {"Z_colour": 1, "Z_size": 2, "Z_circularity": 0}
    held = ClusterBelief(model, 2, 2, exact=False)  # loopy BP (exact inference has one answer)
    for k in range(32):
        i = held.add_instance("rock", (0, 0))
        held.update_view((0, 0), riverbed if k % 2 == 0 else crater, instance=i)
    before = held.marg.copy()
    held.refine(tol=1e-10, max_iter=5000)  # from the held messages: it stays
    assert np.abs(held.marg - before).max() < 1e-5
    other = held.copy()
    other.refine(tol=1e-10, max_iter=5000, rng=np.random.default_rng(0))
    assert np.abs(other.marg - held.marg).max() > 0.5  # another fixed point exists
    assert held.marginal("L", (0, 0))[1] > 0.9 and other.marginal("L", (0, 0))[2] > 0.9
