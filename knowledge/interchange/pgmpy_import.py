"""pgmpy network -> knowledge model: names and states made valid, tables checked."""

from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING, Callable, Iterable, cast

import networkx as nx
import numpy as np

from ..language import CELL, Domain, KnowledgeModel, Plate, Variable
from ..loader import SUM_TOLERANCE
from ._common import NETWORK_SUFFIXES, RENORMALISE_TOLERANCE, _fail, log
from .names import safe_name, safe_state
from .readers import read_network

if TYPE_CHECKING:  # pragma: no cover
    from pgmpy.factors.discrete import TabularCPD
    from pgmpy.models import DiscreteBayesianNetwork


# -- pgmpy -> knowledge ------------------------------------------------------------------
def _renamed(originals: Iterable[str], convert: Callable[[str], str], what: str, source: str) -> dict[str, str]:
    """Map each original to its converted form; raise if two collide."""
    out: dict[str, str] = {}
    seen: dict[str, str] = {}
    for orig in originals:
        new = convert(orig)
        if new in seen:
            raise _fail(source, f"{what} '{seen[new]}' and '{orig}' both become '{new}' as knowledge names; "
                                "rename one of them in the network")
        seen[new] = orig
        out[orig] = new
    return out


def _checked_table(name: str, table: np.ndarray, parents: list[str], pstates: list[tuple[str, ...]],
                   source: str) -> np.ndarray:
    """Check that each column of ``table`` (shape (K, ...)) is a distribution; renormalise small slips."""
    if not np.all(np.isfinite(table)) or np.any(table < 0.0):
        raise _fail(source, f"the table of '{name}' holds a negative or non-finite probability")
    sums = table.sum(axis=0)
    worst = float(np.max(np.abs(sums - 1.0))) if sums.size else 0.0
    if worst <= SUM_TOLERANCE:
        return table
    flat = int(np.argmax(np.abs(sums - 1.0)))
    config = np.unravel_index(flat, sums.shape) if sums.ndim else ()
    where = ", ".join(f"{p}={pstates[i][j]}" for i, (p, j) in enumerate(zip(parents, config)))
    label = f"P({name}" + (f" | {where})" if where else ")")
    if worst > RENORMALISE_TOLERANCE:
        raise _fail(source, f"{label} sums to {float(sums.flat[flat]):.10g}, not 1")
    log.warning("%s: renormalised the table of '%s' (%s summed to %.10g)", source, name, label,
                float(sums.flat[flat]))
    return cast("np.ndarray", table / sums)


def from_pgmpy(net: "DiscreteBayesianNetwork", name: str = "imported", source: str = "") -> KnowledgeModel:
    """A knowledge model of a pgmpy network: every variable latent, on the cell plate.

    Names that are not valid knowledge names are changed by :func:`safe_name` (variables)
    and :func:`safe_state` (states); the original is kept as the description. States come
    from the CPDs (``str`` of each state name).  Tables keep the CPDs' evidence order:
    ``Variable.table`` has shape (K, K_parent_1, ...).

    Raises
    ------
    KnowledgeError
        If a node has no CPD, a variable has fewer than 2 states, two names collide after
        conversion, or a distribution does not sum to 1 (see :data:`RENORMALISE_TOLERANCE`).
    """
    where = source or name
    nodes = [str(n) for n in net.nodes()]
    cpds: dict[str, TabularCPD] = {}
    for node in net.nodes():
        cpd = net.get_cpds(node)
        if cpd is None:
            raise _fail(where, f"the node '{node}' has no CPD")
        cpds[str(node)] = cpd
    names = _renamed(nodes, safe_name, "the variables", where)
    raw_states = {n: [str(s) for s in cpds[n].state_names[n]] for n in nodes}
    states: dict[str, tuple[str, ...]] = {}
    state_desc: dict[str, dict[str, str]] = {}
    for n in nodes:
        mapping = _renamed(raw_states[n], safe_state, f"the states of '{n}':", where)
        if len(mapping) < 2:
            raise _fail(where, f"'{n}' has {len(mapping)} state(s); knowledge variables need at least 2")
        states[n] = tuple(mapping[s] for s in raw_states[n])
        state_desc[n] = {new: f"'{orig}' in the imported network" for orig, new in mapping.items() if new != orig}
    variables: dict[str, Variable] = {}
    for n in nodes:
        cpd = cpds[n]
        parents = [str(p) for p in cpd.variables[1:]]
        if set(parents) != {str(p) for p in net.predecessors(n)}:
            raise _fail(where, f"the CPD of '{n}' is given {parents}, which are not its parents in the graph")
        for p in parents:
            if [str(s) for s in cpd.state_names[p]] != raw_states[p]:
                raise _fail(where, f"the CPD of '{n}' lists the states of '{p}' differently from '{p}' itself")
        values = np.asarray(cpd.get_values(), dtype=float)
        table = values.reshape(len(states[n]), *[len(states[p]) for p in parents])
        if not parents:
            table = table.reshape(len(states[n]))
        table = _checked_table(n, table, parents, [states[p] for p in parents], where)
        new = names[n]
        variables[new] = Variable(
            name=new, states=states[n], table=table, parents=tuple(names[p] for p in parents),
            description=f"'{n}' in the imported network" if new != n else "",
            state_descriptions=state_desc[n],
        )
    domain = Domain(safe_name(name), "1", f"Imported from {Path(source).name}." if source else "")
    return KnowledgeModel(domain, _topological(variables), {CELL: Plate(CELL)}, {}, source)


def _topological(variables: dict[str, Variable]) -> dict[str, Variable]:
    # the same order as knowledge.loader gives, so that to_yaml -> loads keeps it
    g = nx.DiGraph()
    g.add_nodes_from(variables)
    for v in variables.values():
        g.add_edges_from((p, v.name) for p in v.parents)
    return {n: variables[n] for n in nx.topological_sort(g)}


def import_network(path: str | Path) -> KnowledgeModel:
    """Read a network file and convert it (:func:`read_network` + :func:`from_pgmpy`).

    The domain is named after the file (``alarm.bif.gz`` -> ``alarm``).
    """
    p = Path(path)
    net = read_network(p)
    stem = p.name
    for suffix in reversed(p.suffixes):
        if suffix.lower() in NETWORK_SUFFIXES or suffix.lower() == ".gz":
            stem = stem[: -len(suffix)]
        else:
            break
    return from_pgmpy(net, name=stem or "imported", source=str(p))
