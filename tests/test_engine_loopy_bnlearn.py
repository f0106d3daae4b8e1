"""Generic loopy BP on bnlearn networks, against exact variable elimination.

``loopy_bp`` runs on any pgmpy network; ``geoplan query --engine loopy`` uses it for models the
online engine does not take.  On asia, alarm, child and insurance (bnlearn's BIF files as pgmpy
ships them, read with pgmpy's BIFReader) its largest marginal error over several seeded
evidence sets stays within the bounds measured by ``benchmarks/measure_accuracy.py --part bnlearn`` and
recorded in docs/engine-accuracy.md.  Evidence is a random subset of the nodes of a
configuration drawn from the network, so it always has positive probability.
"""

from __future__ import annotations

import contextlib
import io
import json
from pathlib import Path

import numpy as np
import pytest

from engine_strategies import BNLEARN_EVIDENCE, BNLEARN_NETWORKS, bnlearn_evidence, exact_marginals, loopy_error, read_bif
from geoplan.cli import main
from knowledge.inference.loopy import loopy_bp
from knowledge.interchange import import_network

#: Largest |loopy - exact| measured over 5 evidence sets per evidence size (docs/engine-accuracy.md),
#: times 1.5, rounded up.
BOUNDS = {"asia": 0.0051, "alarm": 0.47, "child": 0.065, "insurance": 0.19}
#: The evidence sets the tests use: every evidence size, the first two seeds of the measurement.
SEEDS = (0, 1)


@pytest.fixture(scope="module")
def networks(example_models: Path) -> dict:
    return {name: read_bif(str(example_models / f"{name}.bif.gz")) for name in BNLEARN_NETWORKS}


@pytest.mark.parametrize("name", BNLEARN_NETWORKS)
def test_loopy_bp_error_is_within_the_measured_bound(networks, name) -> None:
    net = networks[name]
    worst = 0.0
    for k in BNLEARN_EVIDENCE:
        for seed in SEEDS:
            evidence = bnlearn_evidence(net, seed, k)
            assert len(evidence) == k
            err, converged = loopy_error(net, evidence)
            assert converged, (name, evidence)
            worst = max(worst, err)
    assert worst <= BOUNDS[name], f"{name}: loopy BP error {worst:.4f} > {BOUNDS[name]}"


def test_the_bounds_are_not_vacuous(networks) -> None:
    """The networks have loops: loopy BP is measurably inexact on each (so the bounds mean something)."""
    for name in BNLEARN_NETWORKS:
        err, _ = loopy_error(networks[name], {})
        assert err > 1e-3, name


def _cli_query(path: Path, evidence: dict[str, str], targets: list[str], engine: str) -> dict:
    args = ["query", str(path), "--engine", engine, "--json"]
    for node, state in evidence.items():
        args += ["--evidence", f"{node}={state}"]
    for t in targets:
        args += ["--target", t]
    out = io.StringIO()
    with contextlib.redirect_stdout(out):
        status = main(args)
    assert status == 0
    return json.loads(out.getvalue())


@pytest.mark.parametrize("name", BNLEARN_NETWORKS)
def test_geoplan_query_engine_loopy(networks, example_models, name) -> None:
    """The command line gives loopy BP's marginals, within the bound of exact ones."""
    path = example_models / f"{name}.bif.gz"
    net = networks[name]
    model = import_network(path)  # the names the command line knows (a state may be renamed)
    rng = np.random.default_rng(len(name))
    for k, seed in ((2, 0), (4, 1)):
        evidence = bnlearn_evidence(net, seed, k)
        free = sorted(n for n in net.nodes() if n not in evidence)
        targets = [free[int(i)] for i in rng.choice(len(free), size=3, replace=False)]
        bif_states = {n: list(net.get_cpds(n).state_names[n]) for n in net.nodes()}
        cli_evidence = {n: model.variables[n].states[bif_states[n].index(s)] for n, s in evidence.items()}
        got = _cli_query(path, cli_evidence, targets, "loopy")
        assert list(got) == targets
        direct = loopy_bp(net, evidence)
        exact = exact_marginals(net, evidence, targets)
        for t in targets:
            cli = np.array(list(got[t].values()))
            assert list(got[t]) == list(model.variables[t].states)
            ref = np.array([direct.marginals[t][s] for s in bif_states[t]])
            assert np.abs(cli - ref).max() <= 1e-9, t
            assert np.abs(cli - exact[t]).max() <= BOUNDS[name], t


@pytest.mark.parametrize("name", BNLEARN_NETWORKS)
def test_damping_reaches_the_same_fixed_point(networks, name) -> None:
    net = networks[name]
    evidence = bnlearn_evidence(net, 0, 2)
    plain = loopy_bp(net, evidence, tol=1e-10, max_iter=2000)
    damped = loopy_bp(net, evidence, damping=0.5, tol=1e-10, max_iter=2000)
    assert plain.converged and damped.converged
    assert damped.iterations > plain.iterations
    for n in net.nodes():
        a = np.array(list(plain.marginals[n].values()))
        b = np.array(list(damped.marginals[n].values()))
        assert np.abs(a - b).max() <= 1e-7, n


@pytest.mark.parametrize("name", BNLEARN_NETWORKS)
def test_without_evidence_loopy_bp_propagates_as_if_parents_were_independent(networks, name) -> None:
    """Without evidence every upward message is flat, so the fixed point is the forward pass
    P(x) = sum_u P(x | u) prod_i P(u_i) in topological order: an exact account of loopy BP's
    error on these networks (it is the correlation between parents that it ignores).

    Up to 1e-7: some of alarm's CPT columns sum to 1 only within 1e-7, which tilts the upward
    messages by that much."""
    import networkx as nx

    net = networks[name]
    forward: dict[str, np.ndarray] = {}
    for node in nx.topological_sort(net):
        cpd = net.get_cpds(node)
        col = np.ones(1)
        for p in cpd.variables[1:]:
            col = np.kron(col, forward[p])
        forward[node] = np.asarray(cpd.get_values(), dtype=float) @ col
    res = loopy_bp(net, {}, tol=1e-12, max_iter=1000)
    assert res.converged
    for node in net.nodes():
        got = np.array([res.marginals[node][s] for s in net.get_cpds(node).state_names[node]])
        assert np.abs(got - forward[node]).max() <= 1e-7, node
