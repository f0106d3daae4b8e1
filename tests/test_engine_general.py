"""The general (cluster) engine: exact on kernel-free tilings of any template, the same
fixed point as the tree engine where both run (docs/model.md section 3).

Random valid knowledge files (tests/strategies.py: several parents, several targets,
kernels on any cell parent, densities given any cell variable) are tiled with instances,
repeated readings, surveys and evidence; without kernels every cluster is exact, so the
engine's marginals equal the brute-force enumeration of tests/oracle.py to 1e-9.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
import yaml
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

import knowledge
from knowledge.errors import InferenceError, KnowledgeError
from knowledge.inference import Belief, ClusterBelief, new_belief
from knowledge.names import parse_node_name
from oracle import enumerate_tiling, read_template
from strategies import GeneratedModel, knowledge_models, tilings

TOL = 1e-9
SETTINGS = settings(max_examples=40, deadline=None, suppress_health_check=[HealthCheck.too_slow])


def _strip_kernels(generated: GeneratedModel) -> GeneratedModel:
    data = yaml.safe_load(generated.text)
    for spec in data["variables"].values():
        spec.pop("kernel", None)
    return GeneratedModel(yaml.safe_dump(data, sort_keys=False), data)


def _belief_for(model, tiling, evidence, exact: bool | None = None) -> ClusterBelief:
    b = ClusterBelief(model, tiling.rows, tiling.cols, exact=exact)
    for (plate, cell), n in sorted(tiling.instances.items()):
        b.add_instances(plate, cell, n)
    for (plate, cell), n in tiling.surveys.items():
        b.survey(plate, cell, n, found=tiling.instances.get((plate, cell), 0))
    for name, state in evidence.items():
        node = parse_node_name(name)
        assert node.cell is not None, name  # evidence on cell copies only
        b.update(node.variable, node.cell, state, instance=node.instance)
    return b


def _compare(b: ClusterBelief, model, expected) -> float:
    worst = 0.0
    for name, dist in expected.marginals.items():
        node = parse_node_name(name)
        var = model.variables[node.variable]
        if var.role == "observable" and not model.children[node.variable]:
            continue  # a reading copy that was not observed
        assert node.cell is not None, name  # the models here have no global variables
        got = b.marginal(node.variable, node.cell, node.instance)
        want = np.array([dist[s] for s in var.states])
        worst = max(worst, float(np.abs(got - want).max()))
    return worst


def _against_enumeration(generated: GeneratedModel, data: st.DataObject):
    """A drawn tiling and evidence of ``generated``: (belief, model, enumeration); the belief is
    None when the evidence is impossible (the engine must then raise)."""
    model = knowledge.loads(generated.text)
    tiling, evidence = data.draw(tilings(generated), label="tiling and evidence")
    expected = enumerate_tiling(read_template(generated.text), tiling, evidence)
    if expected.p_evidence <= 1e-300:
        with pytest.raises(InferenceError):
            _belief_for(model, tiling, evidence)
        return None, model, expected
    return _belief_for(model, tiling, evidence), model, expected


@SETTINGS
@given(knowledge_models(), st.data())
def test_cluster_engine_equals_enumeration_without_kernels(generated: GeneratedModel, data: st.DataObject) -> None:
    b, model, expected = _against_enumeration(_strip_kernels(generated), data)
    if b is not None:
        assert _compare(b, model, expected) <= TOL


@SETTINGS
@given(knowledge_models(), st.data())
def test_cluster_engine_equals_enumeration_with_kernels_where_it_solves_exactly(generated: GeneratedModel,
                                                                              data: st.DataObject) -> None:
    """With kernels, on grids small enough for the exact solver (docs/model.md section 8.7),
    every latent marginal, cell or instance, equals the enumeration to 1e-9."""
    b, model, expected = _against_enumeration(generated, data)
    if b is None:
        return
    assert b.is_exact  # these grids are small
    assert _compare(b, model, expected) <= TOL
    assert abs(b.entropy() - sum(float(-(m[m > 0] * np.log2(m[m > 0])).sum())
                                 for t in b.targets for m in b.marginals_flat(t))) <= 1e-9


def _mars_reads(rng, rows, cols) -> list[tuple[tuple[int, int], dict[str, int]]]:
    """Per cell 1-3 rocks, each read with its three features, then a UV reading: (cell, readings)."""
    reads = []
    for r in range(rows):
        for c in range(cols):
            for _ in range(int(rng.integers(1, 4))):
                reads.append(((r, c), {"Z_colour": int(rng.integers(3)), "Z_size": int(rng.integers(3)),
                                       "Z_circularity": int(rng.integers(3))}))
            reads.append(((r, c), {"U": int(rng.integers(3))}))
    return reads


def _apply_reads(b, reads) -> None:
    """Fold ``_mars_reads`` in, in the order given (a rock reading adds its rock)."""
    for cell, view in reads:
        if "U" in view:
            b.update("U", cell, view["U"])
        else:
            b.update_view(cell, view, instance=b.add_instance("rock", cell))


def _mars_like_evidence(b, rng, rows, cols):
    _apply_reads(b, _mars_reads(rng, rows, cols))


@pytest.mark.parametrize("size", [2, 3])
def test_tree_and_cluster_engines_reach_the_same_fixed_point_on_mars(size: int) -> None:
    model = knowledge.load("domains/mars")
    rng1, rng2 = np.random.default_rng(size), np.random.default_rng(size)
    tree, cluster = Belief(model, size, size), ClusterBelief(model, size, size, exact=False)
    _mars_like_evidence(tree, rng1, size, size)
    _mars_like_evidence(cluster, rng2, size, size)
    assert tree.refine(tol=1e-12, max_iter=5000).converged
    cluster.refine(tol=1e-12, max_iter=5000)
    assert np.abs(tree.marg - cluster.marg).max() < 1e-8
    assert abs(tree.entropy() - cluster.entropy()) < 1e-7
    assert np.abs(tree.marginal("R", (0, 0), 0) - cluster.marginal("R", (0, 0), 0)).max() < 1e-8


def test_flat_readings_change_nothing_and_order_does_not_matter() -> None:
    model = knowledge.load("domains/mars")
    rng = np.random.default_rng(5)
    b = ClusterBelief(model, 3, 3)
    _mars_like_evidence(b, rng, 3, 3)
    h = b.entropy()
    assert b.update("Z_colour", (1, 1), [0.3, 0.3, 0.3], instance=0) == 0.0
    assert b.update("U", (0, 0), [1.0, 1.0, 1.0]) == 0.0
    assert abs(b.entropy() - h) <= 1e-12
    # the same readings in another order reach the same converged belief
    reads = [((r, c), int(rng.integers(3))) for r in range(3) for c in range(3)]
    x = ClusterBelief(model, 3, 3)
    y = ClusterBelief(model, 3, 3)
    for cell, v in reads:
        x.update("U", cell, v)
    for cell, v in reversed(reads):
        y.update("U", cell, v)
    assert np.abs(x.marg - y.marg).max() < 1e-4


def test_underflow_is_not_impossible() -> None:
    model = knowledge.load("domains/mars")
    b = ClusterBelief(model, 1, 1)
    i = b.add_instance("rock", (0, 0))
    for _ in range(400):
        b.update("Z_colour", (0, 0), "dark", instance=i)
    b.update("F_colour", (0, 0), [0.0, 1.0, 1.0], instance=i)  # true probability about 1e-430
    assert np.isfinite(b.entropy())
    b.update("B", (0, 0), [1e-200, 1.0, 1.0])
    b.update("B", (0, 0), [1e-200, 1.0, 1.0])
    m = b.marginal("B", (0, 0))
    assert m[0] < 1e-300 and abs(m.sum() - 1) < 1e-12


def test_impossible_evidence_raises_and_changes_nothing() -> None:
    model = knowledge.load("domains/mars")
    b = ClusterBelief(model, 2, 2)
    i = b.add_instance("rock", (0, 0))
    b.update("F_colour", (0, 0), "dark", instance=i)
    before = b.to_arrays()
    with pytest.raises(InferenceError, match="probability zero"):
        b.update("F_colour", (0, 0), "light", instance=i)
    after = b.to_arrays()
    for k in before:
        assert np.array_equal(before[k], after[k]), k


def test_trial_restores_and_copy_is_independent() -> None:
    model = knowledge.load("domains/mars")
    b = ClusterBelief(model, 3, 3)
    _mars_like_evidence(b, np.random.default_rng(2), 3, 3)
    saved = {k: v.copy() for k, v in b.to_arrays().items()}
    with b.trial():
        j = b.add_instance("rock", (2, 2))
        b.update_view((2, 2), {"Z_colour": 0, "Z_size": 2}, instance=j)
        b.update("U", (1, 2), 2)
    for k, v in b.to_arrays().items():
        assert np.array_equal(v, saved[k]), k
    c = b.copy()
    c.update("U", (0, 0), 0)
    for k, v in b.to_arrays().items():
        assert np.array_equal(v, saved[k]), k
    restored = ClusterBelief.from_arrays(model, b.to_arrays())
    assert np.array_equal(restored.bel, b.bel)


def test_new_belief_picks_the_engine() -> None:
    mars = knowledge.load("domains/mars")
    assert isinstance(new_belief(mars, 5, 5), Belief)  # a tree template, too large to solve exactly
    small = new_belief(mars, 3, 3)  # small enough: the general engine, exact (docs/model.md section 8.7)
    assert isinstance(small, ClusterBelief) and small.is_exact
    assert isinstance(new_belief(mars, 2, 2, exact=False), Belief)
    assert not new_belief(mars, 2, 2, engine="cluster", exact=False).is_exact
    loopy = new_belief(mars, 2, 2, engine="loopy")
    assert isinstance(loopy, ClusterBelief) and not loopy.is_exact
    assert not new_belief(mars, 5, 5).is_exact
    with pytest.raises(InferenceError, match="does not fit a 5 x 5 grid"):
        new_belief(mars, 5, 5, engine="cluster", exact=True)
    with pytest.raises(KnowledgeError, match="tree engine does not solve exactly"):
        new_belief(mars, 2, 2, engine="tree", exact=True)


@pytest.mark.parametrize("engine", ["tree", "cluster"])
def test_no_false_impossible_from_underflow_on_either_engine(engine: str) -> None:
    model = knowledge.load("domains/mars")
    b = new_belief(model, 1, 1, engine=engine)
    i = b.add_instance("rock", (0, 0))
    for _ in range(400):
        b.update("Z_colour", (0, 0), "dark", instance=i)
    b.update("F_colour", (0, 0), [0.0, 1.0, 1.0], instance=i)
    b.update("B", (0, 0), [1e-200, 1.0, 1.0])
    b.update("B", (0, 0), [1e-200, 1.0, 1.0])
    assert np.isfinite(b.entropy())
    with pytest.raises(InferenceError, match="probability zero"):  # real impossibility still raises
        b.update("F_colour", (0, 0), "dark", instance=i)


@pytest.mark.parametrize("engine", ["tree", "cluster"])
def test_handles_batch_equals_one_by_one(engine: str) -> None:
    model = knowledge.load("domains/mars")
    rng = np.random.default_rng(11)
    a, b = new_belief(model, 3, 3, engine=engine), new_belief(model, 3, 3, engine=engine)
    members = []
    for r in range(3):
        for c in range(3):
            for x in (a, b):
                i = x.add_instance("rock", (r, c))
            members.append(((r, c), i))
    vals = rng.integers(0, 3, len(members))
    rows = rng.random((len(members), 3)) + 0.1
    for (cell, i), v, row in zip(members, vals, rows):
        a.update("Z_colour", cell, int(v), instance=i)
        a.update("Z_size", cell, row, instance=i)
    hb = b.instance_handles("rock", members)
    b.update_handles("Z_colour", hb, vals)
    b.update_handles("Z_size", hb, rows)
    a.refine(tol=1e-10, max_iter=1000), b.refine(tol=1e-10, max_iter=1000)  # the fixed point, whatever the order
    tol = 1e-8
    assert np.abs(a.marginals_flat() - b.marginals_flat()).max() < tol


def test_update_many_takes_likelihood_rows_and_says_what_was_applied() -> None:
    model = knowledge.load("domains/mars")
    b = Belief(model, 2, 2)
    rows = np.array([[0.9, 0.05, 0.05], [0.2, 0.5, 0.3]])
    b.update_many("U", [(0, 0), (1, 1)], rows)
    i = b.add_instance("rock", (0, 0))
    b.update("F_colour", (0, 0), "dark", instance=i)
    with pytest.raises(InferenceError, match="probability zero"):
        b.update("F_colour", (0, 0), "light", instance=i)
    with pytest.raises(InferenceError, match="the 1 reading"):
        b.update_many("F_colour", [(0, 0), (0, 0)], np.array([[1.0, 0.0, 0.0], [0.0, 1.0, 0.0]]),
                      instances=[i, i])


@pytest.mark.parametrize("engine", ["tree", "cluster"])
def test_marginals_are_a_labelled_table(engine: str) -> None:
    model = knowledge.load("domains/mars")
    b = new_belief(model, 2, 3, engine=engine)
    b.update("U", (1, 2), "high")
    df = b.marginals()
    assert list(df.columns) == ["desert", "riverbed", "crater"] and df.columns.name == "L"
    assert df.shape == (6, 3) and list(df.index.names) == ["row", "col"]
    assert np.allclose(df.loc[(1, 2)].to_numpy(), b.marginals_flat()[1 * 3 + 2])
    assert np.allclose(df.sum(axis=1), 1.0)


def test_an_impossible_batch_on_the_general_engine_raises_an_inference_error_and_changes_nothing() -> None:
    model = knowledge.load("domains/mars")
    b = ClusterBelief(model, 2, 2)
    i = b.add_instance("rock", (0, 0))
    b.update("F_colour", (0, 0), "dark", instance=i)
    before = b.to_arrays()
    with pytest.raises(InferenceError, match="probability zero"):
        b.update_many("F_colour", [(0, 0), (0, 0)], np.array([0, 2]), instances=[i, i])
    assert all(np.array_equal(v, b.to_arrays()[k]) for k, v in before.items())


def _mars_belief(seed: int = 3, size: int = 3, exact: bool | None = None) -> ClusterBelief:
    b = ClusterBelief(knowledge.load("domains/mars"), size, size, exact=exact)
    _mars_like_evidence(b, np.random.default_rng(seed), size, size)
    return b


def test_the_exact_belief_is_consistent_copied_saved_and_anchored_in_trials() -> None:
    """docs/model.md section 8.7: on a small grid the belief is exact inference, so a flat
    reading changes nothing, the order of readings does not matter, copies are independent,
    a saved belief comes back the same (and a loopy one stays loopy), and inside a trial the
    entropy moves only with the engine's own belief."""
    b = _mars_belief()
    assert b.is_exact
    h0, m0 = b.entropy(), b.target_marginals().copy()
    assert b.update("Z_colour", (1, 1), [1.0, 1.0, 1.0], instance=0) == 0.0
    assert b.entropy() == h0 and np.array_equal(b.target_marginals(), m0)
    # another order of the same readings: the same exact answer
    model = knowledge.load("domains/mars")
    reads = _mars_reads(np.random.default_rng(3), 3, 3)
    other = ClusterBelief(model, 3, 3)
    _apply_reads(other, [reads[int(k)] for k in np.random.default_rng(9).permutation(len(reads))])
    assert np.abs(other.target_marginals() - m0).max() < 1e-10
    # copies are independent
    twin = b.copy()
    twin.update("U", (0, 0), 2)
    assert np.array_equal(b.target_marginals(), m0) and not np.allclose(twin.target_marginals(), m0)
    # saving
    back = ClusterBelief.from_arrays(model, b.to_arrays())
    assert back.is_exact and np.abs(back.target_marginals() - m0).max() < 1e-12
    assert np.abs(back.marginal("R", (2, 2), 0) - b.marginal("R", (2, 2), 0)).max() < 1e-12
    loopy = _mars_belief(exact=False)
    assert not ClusterBelief.from_arrays(model, loopy.to_arrays()).is_exact
    # trials: the entropy is anchored at the exact one and moves with the engine's own belief
    with b.trial():
        assert b.entropy() == h0
        b.update("Z_colour", (1, 1), [1.0, 1.0, 1.0], instance=0)
        assert b.entropy() == h0
        inside = b.update("U", (1, 1), 0)
        assert inside != 0.0 and abs(b.entropy() - (h0 + inside)) < 1e-12
    assert b.entropy() == h0
    # the loopy belief of the same evidence is not the exact one
    assert np.abs(loopy.target_marginals() - m0).max() > 1e-4


#: X = ok ties T of the window (through the kernel) to the cell's own T (through S) by a
#: 3-cycle of the states; X2 is the same table
_CHILD = """  {name}:
    states: ["ok", "no"]
    parents: [T, S]
    kernel: {{parent: T, type: gaussian, sigma: 1.0, radius: 1}}
    cpt:
      a: {{a: [0, 1], b: [0, 1], c: [1, 0]}}
      b: {{a: [1, 0], b: [0, 1], c: [0, 1]}}
      c: {{a: [0, 1], b: [1, 0], c: [0, 1]}}
"""
_CYCLE = """
geoplan: 1
domain: {name: cycle, version: "1", description: two kernels that force each other round a 3-cycle, authors: [tests]}
plates:
  cell: {description: a cell}
  obj: {description: an object, inside: cell}
variables:
  T: {role: target, states: [a, b, c], prior: [0.3, 0.4, 0.3]}
  S:
    states: [a, b, c]
    parents: [T]
    cpt: {a: [1, 0, 0], b: [0, 1, 0], c: [0, 0, 1]}
{children}  I:
    plate: obj
    states: [p, q, r]
    parents: [T]
    kernel: {parent: T, type: gaussian, sigma: 1.0, radius: 1}
    cpt: {a: [0.7, 0.2, 0.1], b: [0.2, 0.6, 0.2], c: [0.1, 0.3, 0.6]}
sensors:
  s:
    readings:
      ZI:
        measures: I
        cpt: {p: [0.8, 0.1, 0.1], q: [0.1, 0.8, 0.1], r: [0.1, 0.1, 0.8]}
"""


def test_evidence_impossible_as_a_whole_raises_and_changes_nothing() -> None:
    """On a 1 x 2 grid X=ok in cell 0 and X2=ok in cell 1 each force the other cell's T one step
    round a 3-cycle: possible one at a time, impossible together.  Loopy BP accepts the second;
    where the belief is exact the update raises and leaves everything as it was, copies
    included (the solver keeps no table of the rejected state)."""
    model = knowledge.loads(_CYCLE.replace("{children}", _CHILD.format(name="X") + _CHILD.format(name="X2")))

    def start(exact: bool | None) -> ClusterBelief:
        b = ClusterBelief(model, 1, 2, exact=exact)
        i = b.add_instance("obj", (0, 1))
        b.update("ZI", (0, 1), "p", instance=i)
        b.update("X", (0, 0), "ok")
        return b

    loopy = start(False)
    loopy.update("X2", (0, 1), "ok")  # accepted by loopy BP
    b = start(None)
    assert b.is_exact
    h0, t0, i0 = b.entropy(), b.target_marginals().copy(), b.marginal("I", (0, 1), 0).copy()
    with pytest.raises(InferenceError, match="probability zero"):
        b.update("X2", (0, 1), "ok")
    assert b.entropy() == h0 and np.array_equal(b.target_marginals(), t0)
    assert np.array_equal(b.marginal("I", (0, 1), 0), i0)
    twin = b.copy()
    assert np.array_equal(twin.marginal("I", (0, 1), 0), i0) and twin.entropy() == h0
    # a loopy belief holding that evidence, saved, comes back loopy (exact inference would refuse it)
    assert not ClusterBelief.from_arrays(model, loopy.to_arrays()).is_exact


def test_a_copy_reports_instance_marginals() -> None:
    b = _mars_belief(size=2)
    want = b.marginal("R", (0, 0), 0)
    twin = b.copy()
    assert np.abs(twin.marginal("R", (0, 0), 0) - want).max() < 1e-12
    twin.update("U", (0, 0), 1)
    assert np.abs(b.marginal("R", (0, 0), 0) - want).max() == 0.0


@pytest.mark.parametrize("rows,cols,kernels", [(1, 3, True), (2, 2, True), (2, 2, False)])
def test_exact_solver_equals_brute_force_over_its_factor_graph(rows: int, cols: int, kernels: bool) -> None:
    """Every kind of factor at once (tests/models/two_links.yaml: two link variables, kernels of
    radius 1 and 2, a reading through a kernel, instances with and without a kernel parent, a
    density given the target with surveys, a detection that may be clutter, hard evidence on an
    instance's latent variable): the exact cell
    beliefs and instance posteriors equal the enumeration of the belief's own factor graph.
    Without kernels the engine's own messages (no exact solver: a forest) must do the same."""
    from factor_graph_brute import brute_cells, brute_instance
    from knowledge.inference.cluster_exact import exact_layout

    data = yaml.safe_load((Path(__file__).parent / "models" / "two_links.yaml").read_text(encoding="utf-8"))
    if not kernels:
        for spec in data["variables"].values():
            spec.pop("kernel", None)
    model = knowledge.loads(yaml.safe_dump(data, sort_keys=False))
    b = ClusterBelief(model, rows, cols)
    assert b.is_exact and bool(exact_layout(b.plan).link_vars) == kernels  # without: a forest, no solver
    rng = np.random.default_rng(rows * 10 + cols)
    last = (rows - 1, cols - 1)
    for r in range(rows):
        for c in range(cols):
            i = b.add_instance("obj", (r, c))
            b.update("ZI", (r, c), int(rng.integers(3)), instance=i)
            k = b.add_instance("obj2", (r, c))
            b.update("ZK", (r, c), int(rng.integers(2)), instance=k)
            b.update("ZX", (r, c), int(rng.integers(2)))
            b.update("Zk", (r, c), int(rng.integers(2)))
            b.survey("obj", (r, c), 6)
    b.update("I", (0, 0), "p", instance=0)  # hard evidence on a latent: zeros in the factor (its own path)
    odd = b.add_instance("obj", last)
    b.may_be_clutter("obj", last, odd, 0.9, 0.3)
    b.update("ZI", last, "p", instance=odd)
    b.update("ZI", last, "p", instance=odd)
    bel, X, w = brute_cells(b)
    for t in ("T", "Q", "X", "Y"):
        v = b.plan.var_index(t)
        for h in range(b.plan.n_cells):
            want = np.bincount(b.plan.cdec[v], weights=bel[h], minlength=int(b.plan.ccard[v]))
            assert np.abs(b.marginal(t, divmod(h, cols)) - want).max() < 1e-12, (t, h)
    for plate in ("obj", "obj2"):
        pp = b.plan.plates[plate]
        for (pl, cell), ids in b.instance_ids.items():
            if pl != plate:
                continue
            for idx, i in enumerate(ids):
                want = brute_instance(b, plate, i, X, w)
                for v, name in enumerate(pp.ivars):
                    got = b.marginal(name, cell, idx)
                    assert np.abs(got - np.bincount(pp.idec[v], weights=want, minlength=len(got))).max() < 1e-12
    # the clutter-weighted posterior differs from the unweighted one here (the check has teeth)
    real = b.clutter_weight("obj", b.instance_ids[("obj", last)][odd])
    assert real is not None and np.ptp(real) > 0.1
