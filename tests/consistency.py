"""A mission's evidence, replayed: into a fresh belief, or into an explicit network for exact inference.

Used by tests/test_belief_consistency.py and benchmarks/bench_consistency.py, so that the
test and the benchmark compute the same thing.

* :func:`rebuild` -- a fresh belief and rover map with every observation of a mission
  folded in (``geoplan.sensors.assimilate``), in the mission's order, then refined;
* :func:`rebuild_difference` -- the relative differences between the final information
  gain and accuracy of a mission's log and those of :func:`rebuild`;
* :func:`tiled_evidence` -- the evidence of a mission's first steps as a
  :class:`knowledge.TiledNetwork` (instances, repeated readings, surveys) and the evidence
  of each reading copy, named as :func:`knowledge.names.node_name` names them;
* :func:`exact_target_marginals` -- the targets' marginals of that network by pgmpy's
  variable elimination.
"""

from __future__ import annotations

from typing import Any, Sequence

import numpy as np

from geoplan.sensors import Observation, RoverMap, assimilate
from geoplan.simulate import MissionResult, accuracy, true_targets
from knowledge import CELL, KnowledgeModel, TiledNetwork, count_node_name, node_name
from knowledge.compiler import COUNT_STATES
from knowledge.inference import AnyBelief, entropy_bits, new_belief

__all__ = ["rebuild", "rebuild_difference", "tiled_evidence", "exact_target_marginals", "relative"]


def rebuild(model: KnowledgeModel, rows: int, cols: int, subgrid: int, observations: Sequence[Observation | None],
            engine: str = "auto", tol: float = 1e-6) -> tuple[AnyBelief, RoverMap]:
    """A fresh belief and map with ``observations`` folded in, in order, then refined."""
    belief = new_belief(model, rows, cols, engine=engine, capacity=1024)
    rmap = RoverMap(rows, cols, subgrid)
    for obs in observations:
        if obs is not None:
            assimilate(belief, rmap, obs)
    res = belief.refine(tol=tol, max_iter=500)
    if not res.converged:
        raise AssertionError(f"refine() of the rebuilt belief did not converge: {res}")
    return belief, rmap


def relative(a: float, b: float, floor: float = 1e-9) -> float:
    """|a - b| / max(|b|, floor)."""
    return abs(a - b) / max(abs(b), floor)


def rebuild_difference(result: MissionResult, model: KnowledgeModel, subgrid: int,
                       engine: str = "auto") -> dict[str, Any]:
    """Relative differences of the log's final gain and accuracy against a belief rebuilt from scratch."""
    rows, cols = result.log["grid"]
    belief, rmap = rebuild(model, rows, cols, subgrid, result.observations, engine=engine)
    gain = result.log["initial_entropy"] - belief.entropy()
    acc = accuracy(belief, true_targets(result.world, belief))
    final = result.log["final"]
    return {
        "gain_log": final["information_gain"], "gain_rebuilt": gain,
        "accuracy_log": final["accuracy"], "accuracy_rebuilt": acc,
        "gain": relative(final["information_gain"], gain), "accuracy": relative(final["accuracy"], acc),
        "instances": (final["instances_seen"], len(rmap.known)),
    }


def tiled_evidence(model: KnowledgeModel, rows: int, cols: int,
                   observations: Sequence[Observation | None]) -> tuple[TiledNetwork, dict[str, str]]:
    """The evidence of ``observations`` as a tiled network and hard evidence on its reading copies.

    Instances are recognised by their sub-cell (as :class:`geoplan.sensors.RoverMap` does);
    a reading of a copy read before becomes one more reading copy (``...@k``); each cell's
    searched sub-cells become surveys.
    """
    tiled = model.tile(rows, cols)
    index: dict[tuple[str, int, int], int] = {}
    seen: dict[tuple[str, tuple[int, int], int | None], int] = {}
    evidence: dict[str, str] = {}

    def read(variable: str, cell: tuple[int, int], instance: int | None, value: int) -> None:
        inst = instance if model.variables[variable].plate != CELL else None
        key = (variable, cell, inst)
        k = seen.get(key, 0)
        if k:
            tiled.add_reading(variable, cell, inst)
        seen[key] = k + 1
        evidence[node_name(variable, cell, inst, k)] = model.variables[variable].states[int(value)]

    for obs in observations:
        if obs is None:
            continue
        for r, value in obs.cell_values.items():
            read(r, obs.cell, None, value)
        for cell, r, value in obs.cell_readings:
            read(r, cell, None, value)
        for inst in obs.instances:
            key = (inst.plate, inst.pos[0], inst.pos[1])
            if key not in index:
                index[key] = tiled.add_instance(inst.plate, inst.cell)
        for cell, n in obs.searched.items():
            for plate in model.instance_plates:
                tiled.survey(plate, cell, n)
        for inst in obs.instances:
            i = index[(inst.plate, inst.pos[0], inst.pos[1])]
            for r, value in inst.values.items():
                read(r, inst.cell, i, value)
    return tiled, evidence


def exact_target_marginals(tiled: TiledNetwork, evidence: dict[str, str]) -> dict[str, np.ndarray]:
    """P(T_n | evidence) of every target copy by variable elimination, shape (rows * cols, K) per
    target, in the order of :meth:`marginals_flat`."""
    from pgmpy.inference import VariableElimination

    model = tiled.model
    net = tiled.to_pgmpy()
    ev = dict(evidence)
    for plate, cell in tiled.surveys:
        name = count_node_name(plate, cell)
        if name in net:
            ev[name] = COUNT_STATES[0]
    ve = VariableElimination(net)
    out = {}
    for t in model.targets:
        names = [node_name(t, (r, c)) for r in range(tiled.rows) for c in range(tiled.cols)]
        joint = ve.query(names, evidence=ev, joint=True, show_progress=False)
        states = list(model.variables[t].states)
        rows = []
        for n in names:
            f = joint.marginalize([m for m in names if m != n], inplace=False)
            f.normalize()
            got = list(f.state_names[n])
            rows.append([float(f.values[got.index(s)]) for s in states])
        out[t] = np.array(rows)
    return out


def exact_entropy(tiled: TiledNetwork, evidence: dict[str, str]) -> float:
    """Joint entropy of the targets (the sum of their exact marginal entropies), bits."""
    return float(sum(entropy_bits(m).sum() for m in exact_target_marginals(tiled, evidence).values()))
