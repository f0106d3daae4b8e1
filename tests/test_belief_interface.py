"""The typed interface between beliefs and planners (knowledge/inference/interface.py).

Both engines satisfy :class:`PlannerBelief`, the tree engine :class:`CompiledTreeBelief`
and the general engine :class:`CompiledClusterBelief` (checked at run time by the
``runtime_checkable`` protocols and statically by mypy on this file: the functions below
only type-check when the engines conform); the protocols list every member of a belief that
the planners and sensors use, and neither reads a belief's private attributes; the public
accessors the compiled rollouts use return what the engine's state holds.
"""

from __future__ import annotations

import ast
from pathlib import Path

import numpy as np
import pytest

import knowledge
from knowledge.errors import InferenceError, KnowledgeError
from knowledge.inference import (Belief, BPResult, ClusterBelief, CompiledClusterBelief, CompiledTreeBelief,
                                 PlannerBelief)
from knowledge.inference import belief as belief_module
from knowledge.inference import cluster as cluster_module
from knowledge.inference.tree_arrays import PlanArrays, ScratchArrays, StateArrays

ROOT = Path(__file__).resolve().parents[1]
#: where the planners and sensors live: what they use of a belief is the interface
USERS = sorted((ROOT / "geoplan" / "planners").glob("*.py")) + sorted((ROOT / "geoplan" / "sensors").glob("*.py"))
#: names a belief goes by in those files
BELIEF_NAMES = {"belief"}


def _as_planner_beliefs(tree: Belief, general: ClusterBelief) -> list[PlannerBelief]:
    return [tree, general]  # mypy: both engines conform to PlannerBelief


def _as_compiled(tree: Belief, general: ClusterBelief) -> tuple[CompiledTreeBelief, CompiledClusterBelief]:
    return tree, general  # mypy: each engine conforms to its compiled rollout's protocol


@pytest.fixture(scope="module")
def mars() -> knowledge.KnowledgeModel:
    return knowledge.load(ROOT / "domains" / "mars")


def _members(proto: type) -> set[str]:
    out: set[str] = set()
    for cls in proto.__mro__:
        if cls.__module__ != "knowledge.inference.interface":
            continue
        out |= {n for n in vars(cls) if not n.startswith("_")}
        out |= {n for n in getattr(cls, "__annotations__", {}) if not n.startswith("_")}
    return out


def _belief_attributes(path: Path) -> list[tuple[int, str]]:
    """(line, attribute) of every ``belief.X`` / ``state.belief.X`` in a file."""
    out = []
    for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
        if not isinstance(node, ast.Attribute):
            continue
        v = node.value
        if (isinstance(v, ast.Name) and v.id in BELIEF_NAMES) or (isinstance(v, ast.Attribute) and v.attr == "belief"):
            out.append((node.lineno, node.attr))
    return out


def test_both_engines_satisfy_the_planner_interface(mars: knowledge.KnowledgeModel) -> None:
    tree, general = Belief(mars, 3, 3), ClusterBelief(mars, 3, 3)
    for b in _as_planner_beliefs(tree, general):
        assert isinstance(b, PlannerBelief)
    t, g = _as_compiled(tree, general)
    assert isinstance(t, CompiledTreeBelief) and isinstance(g, CompiledClusterBelief)
    # the compiled protocols tell the engines apart: each engine lacks the other's arrays
    assert not isinstance(tree, CompiledClusterBelief)
    assert not isinstance(general, CompiledTreeBelief)
    assert not isinstance(object(), PlannerBelief)


def test_the_public_classes_import_from_where_they_were() -> None:
    assert belief_module.Belief is Belief
    assert cluster_module.ClusterBelief is ClusterBelief
    assert belief_module.BPResult is BPResult
    assert callable(cluster_module.cluster_plan_for)
    assert issubclass(cluster_module.ImpossibleEvidence, InferenceError)


def test_planners_and_sensors_use_only_the_interface() -> None:
    allowed = _members(CompiledTreeBelief) | _members(CompiledClusterBelief)
    allowed |= {"deferred"}  # the general engine's, used through sensors._Deferring
    private, unknown = [], []
    for path in USERS:
        for line, attr in _belief_attributes(path):
            where = f"{path.relative_to(ROOT)}:{line} belief.{attr}"
            if attr.startswith("_"):
                private.append(where)
            elif attr not in allowed:
                unknown.append(where)
    assert not private, f"planners read a belief's private attributes: {private}"
    assert not unknown, f"not in knowledge.inference.interface: {unknown}"
    # the scan sees something: the interface is what these files use
    used = {attr for path in USERS for _, attr in _belief_attributes(path)}
    assert {"trial", "update", "sample_readings", "kernel_arrays", "instance_lam", "instance_ids",
            "instance_copies"} <= used


def test_the_scan_catches_a_private_read(tmp_path: Path) -> None:
    bad = tmp_path / "bad.py"
    bad.write_text("def f(state):\n    x = state.belief._instances\n    return belief._S()\n")
    assert [a for _, a in _belief_attributes(bad)] == ["_instances", "_S"]


def test_tree_accessors_show_the_state(mars: knowledge.KnowledgeModel) -> None:
    b = Belief(mars, 3, 3)
    b.update("U", (1, 2), "high")  # a cell unit
    rock = b.add_instance("rock", (2, 0))
    units = b.cell_units
    assert len(units) == 1 and b.copy_cell[next(iter(units.values()))] == 1 * 3 + 2
    with pytest.raises(TypeError):
        units[(0, (0, 0))] = 5  # type: ignore[index]  # read only
    S, P, W = b.kernel_arrays()
    # named tuples whose every field is the belief's (or the plan's) array of that name
    assert isinstance(S, StateArrays) and isinstance(P, PlanArrays) and isinstance(W, ScratchArrays)
    assert all(getattr(S, f) is getattr(b, f) for f in StateArrays._fields)
    assert all(getattr(P, f) is getattr(b.plan, f) for f in PlanArrays._fields)
    assert W is b._W and W.buf is b._buf and W.states is b._states and W.liks.shape[1] == b.plan.kmax
    # the plain tuples the compiled entry points take hold the same arrays in the fields' order
    plain = b._plain()
    assert all(type(t) is tuple for t in plain)
    assert all(len(x) == len(y) and all(u is v for u, v in zip(x, y)) for x, y in zip(plain, (S, P, W)))
    handle = b.instance_handles("rock", [((2, 0), rock)])
    assert b.copy_type[handle[0]] in b.plan.types_on("rock") and b.copy_cell[handle[0]] == 6
    assert b.instance_copies[("rock", (2, 0))][rock][0] == handle[0] and ("rock", (0, 0)) not in b.instance_copies
    with pytest.raises(TypeError):
        b.instance_copies[("rock", (0, 0))] = [[1]]  # type: ignore[index]  # read only
    b.reserve(500)
    assert len(b.lam) >= 500 and b.kernel_arrays()[0].lam is b.lam  # fresh tuples after growing


def test_cluster_accessors_show_the_state(mars: knowledge.KnowledgeModel) -> None:
    b = ClusterBelief(mars, 3, 3)
    rocks = [b.add_instance("rock", (0, 1)) for _ in range(3)]
    b.update("Z_colour", (0, 1), "light", instance=rocks[1])
    factors = b.instance_factors("rock")
    assert factors.dtype == np.int64 and len(factors) == 3 and np.all(b.fh[factors] == 1)
    factors[0] = -7  # a copy: the belief keeps its own
    assert b.instance_factors("rock")[0] != -7
    lam = b.instance_lam("rock")
    before = lam[: len(factors)].copy()
    assert np.any(before[1] != 0) and np.all(before[0] == 0)  # the read instance's row moved
    b.reserve_instances("rock", len(lam) + 40)
    grown = b.instance_lam("rock")
    assert len(grown) == len(lam) + 40 and np.array_equal(grown[:3], before)
    b.reserve_instances("rock", 2)  # never shrinks
    assert b.instance_lam("rock") is grown
    cap = len(b.fh)
    b.reserve(cap + 10)
    assert len(b.fh) == cap + 10 and len(b.mw) == cap + 10
    assert list(b.instance_handles("rock", [((0, 1), 2), ((0, 1), 0)])) == [2, 0]
    assert b.instance_ids[("rock", (0, 1))] == [0, 1, 2] and len(b.instance_ids) == 1


def test_the_tree_trial_takes_the_interface_argument(mars: knowledge.KnowledgeModel) -> None:
    b = Belief(mars, 2, 2)
    h = b.entropy()
    with b.trial(local=True):
        b.update("U", (0, 0), "high")
        assert b.entropy() < h
    assert b.entropy() == h


@pytest.mark.parametrize("engine", [Belief, ClusterBelief])
def test_instances_lists_every_instance_of_a_plate(mars: knowledge.KnowledgeModel, engine: type) -> None:
    b = engine(mars, 3, 3)
    assert b.instances("rock") == []
    b.add_instances("rock", (2, 1), 2)
    b.add_instance("rock", (0, 2))
    b.add_instance("rock", (2, 1))
    assert b.instances("rock") == [((0, 2), 0), ((2, 1), 0), ((2, 1), 1), ((2, 1), 2)]
    assert len(b.instances("rock")) == sum(b.n_instances("rock", (r, c)) for r in range(3) for c in range(3))
    if engine is Belief:  # the members instance_handles takes
        assert len(b.instance_handles("rock", b.instances("rock"))) == 4
    with pytest.raises(KnowledgeError, match="not an instance plate"):
        b.instances("L")
