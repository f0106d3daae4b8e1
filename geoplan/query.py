"""``geoplan query``: posteriors of target nodes given evidence, on a template or a tiling."""

from __future__ import annotations

import difflib
import warnings
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from knowledge import KnowledgeModel, TiledNetwork, parse_node_name

from .errors import QueryError

if TYPE_CHECKING:  # pragma: no cover
    from pgmpy.models import DiscreteBayesianNetwork

__all__ = ["build_network_for_query", "run_query", "QueryError"]


def _unknown(name: str, known: list[str]) -> QueryError:
    close = difflib.get_close_matches(name, known, n=1)
    hint = f"; did you mean '{close[0]}'?" if close else ""
    if not close and "[" in name and name.split("[")[0] in known:
        hint = f"; without --grid the template's nodes have plain names (write '{name.split('[')[0]}'), "                "or add e.g. --grid 2x2 to tile the domain"
    sample = ", ".join(known[:6]) + (", ..." if len(known) > 6 else "")
    return QueryError(f"unknown node '{name}'{hint} (nodes: {sample})")


def build_network_for_query(model: KnowledgeModel, names: list[str], grid: tuple[int, int] | None,
                            instances: int | None = None) -> TiledNetwork | None:
    """The tiling that holds every node in ``names`` (None: use the template network).

    Instances and repeated readings are created as the names require; ``instances`` adds that
    many instances of every instance plate to every cell.
    """
    if grid is None:
        return None
    tiled = model.tile(*grid)
    need_inst: dict[tuple[str, tuple[int, int]], int] = {}
    need_read: dict[tuple[str, tuple[int, int], int | None], int] = {}
    for name in names:
        try:
            parsed = parse_node_name(name)
        except ValueError as exc:
            raise QueryError(str(exc)) from None
        if parsed.variable not in model.variables:
            raise _unknown(parsed.variable, list(model.variables))
        if parsed.cell is None:
            raise QueryError(f"'{name}' names no cell; on a tiled grid write e.g. '{parsed.variable}[0,0]'")
        r, c = parsed.cell
        if not (0 <= r < grid[0] and 0 <= c < grid[1]):
            raise QueryError(f"'{name}' lies outside the {grid[0]}x{grid[1]} grid")
        plate = model.variables[parsed.variable].plate
        if model.plates[plate].is_instance:
            if parsed.instance is None:
                raise QueryError(f"'{parsed.variable}' lives on plate '{plate}': name the instance, "
                                 f"e.g. '{parsed.variable}[{r},{c},#0]'")
            key = (plate, (r, c))
            need_inst[key] = max(need_inst.get(key, 0), parsed.instance + 1)
        elif parsed.instance is not None:
            raise QueryError(f"'{parsed.variable}' is a cell variable; write '{parsed.variable}[{r},{c}]'")
        if parsed.reading:
            if not tiled.repeatable(parsed.variable):
                raise QueryError(f"'{parsed.variable}' is not a reading; it has one copy only")
            rk = (parsed.variable, (r, c), parsed.instance)
            need_read[rk] = max(need_read.get(rk, 1), parsed.reading + 1)
    if instances:
        for plate in model.instance_plates:
            for cell in tiled.cells:
                need_inst[(plate, cell)] = max(need_inst.get((plate, cell), 0), instances)
    for (plate, cell), n in need_inst.items():
        for _ in range(n):
            tiled.add_instance(plate, cell)
    for (var, cell, inst), n in need_read.items():
        for _ in range(n - 1):
            tiled.add_reading(var, cell, inst)
    return tiled


ENGINES = ("exact", "loopy", "online")
#: the most memory a query's belief may take (the expanded network has its own limit in entries)
MAX_QUERY_BYTES = 2_000_000_000


def _array_bytes(obj: object, seen: set[int] | None = None, depth: int = 0) -> int:
    """The bytes held by the numpy arrays reachable from ``obj`` (attributes, lists, dicts)."""
    import numpy as np

    seen = set() if seen is None else seen
    if id(obj) in seen or depth > 4:
        return 0
    seen.add(id(obj))
    if isinstance(obj, np.ndarray):
        return int(obj.nbytes)
    if isinstance(obj, dict):
        items: list[object] = list(obj.values())
    elif isinstance(obj, (list, tuple)):
        items = list(obj)
    elif hasattr(obj, "__dict__"):
        items = list(vars(obj).values())
    else:
        return 0
    return sum(_array_bytes(x, seen, depth + 1) for x in items)


def belief_bytes(model: KnowledgeModel, rows: int, cols: int) -> int:
    """The memory the online engine's belief over ``rows x cols`` takes, estimated before building it.

    Measured on a 6 x 6 belief of the same model (the arrays grow with the cells), then scaled.
    """
    from knowledge.inference import new_belief

    side = 6
    small = _array_bytes(new_belief(model, side, side, capacity=64))
    # besides its arrays the belief holds Python objects of about the same size again (Mars,
    # 300 x 300: 244 MB resident for 109 MB of arrays)
    return int(_OBJECT_FACTOR * small * rows * cols / (side * side))


_OBJECT_FACTOR = 2.2


def check_belief_memory(model: KnowledgeModel, rows: int, cols: int, limit: int = MAX_QUERY_BYTES) -> None:
    """Raise :class:`QueryError` before building a belief that would take more than ``limit`` bytes."""
    if rows * cols <= 36:
        return
    need = belief_bytes(model, rows, cols)
    if need > limit:
        raise QueryError(f"a belief over the {rows} x {cols} grid needs about {need / 1e9:.1f} GB "
                         f"(limit {limit / 1e9:.1f} GB); nothing was built\n    hint: query a smaller grid "
                         "(a window around the cells you ask about)")


def run_query(source: str | Path | KnowledgeModel, evidence: dict[str, str], targets: list[str],
              grid: tuple[int, int] | None = None, instances: int | None = None,
              engine: str = "exact") -> dict[str, dict[str, float]]:
    """Posterior of each target given the evidence.

    Parameters
    ----------
    engine : {"exact", "loopy", "online"}
        ``exact``: pgmpy's variable elimination on the expanded network; ``loopy``: loopy
        belief propagation (the compact tiled engine where the template allows it, otherwise
        sum-product on the pgmpy network); ``online``: the online engine, folding the evidence
        in the order given.

    Returns
    -------
    dict
        ``{target: {state: probability}}`` in the order of ``targets``.
    """
    from geoplan.sources import load_source

    if engine not in ENGINES:
        raise QueryError(f"unknown engine '{engine}' (choose from {', '.join(ENGINES)})")
    model = source if isinstance(source, KnowledgeModel) else load_source(source)
    tiled = build_network_for_query(model, [*evidence, *targets], grid, instances)
    if engine != "exact":
        from knowledge.inference import cluster_unsupported_reason

        reason = cluster_unsupported_reason(model)
        if reason is None:
            return _compact_query(model, tiled, evidence, targets, grid, engine)
        if engine == "online":
            raise QueryError(f"the online engine cannot run this model: {reason}")
    net = model.template_network() if tiled is None else tiled.to_pgmpy()
    return _pgmpy_query(net, evidence, targets, engine)


def _compact_query(model: KnowledgeModel, tiled: TiledNetwork | None, evidence: dict[str, str],
                   targets: list[str], grid: tuple[int, int] | None, engine: str) -> dict[str, dict[str, float]]:
    from knowledge.inference import new_belief
    from knowledge.inference.evidence import apply_evidence, marginal_by_name

    rows, cols = grid if grid is not None else (1, 1)
    check_belief_memory(model, rows, cols)
    # loopy: belief propagation even where the grid is small enough to solve exactly
    belief = new_belief(model, rows, cols, exact=False if engine == "loopy" else None)
    if tiled is not None:
        for (plate, cell), n in tiled.instances.items():
            while belief.n_instances(plate, cell) < n:
                belief.add_instance(plate, cell)
    for t in targets:
        if t in evidence:
            raise QueryError(f"'{t}' is both a target and evidence")
    apply_evidence(belief, evidence)
    if engine == "loopy":
        belief.refine()
    return {t: marginal_by_name(belief, t) for t in targets}


def _pgmpy_query(net: "DiscreteBayesianNetwork", evidence: dict[str, str], targets: list[str], engine: str) -> dict[str, dict[str, float]]:
    from pgmpy.inference import VariableElimination

    nodes = list(net.nodes())
    for name, state in evidence.items():
        if name not in net:
            raise _unknown(name, nodes)
        states = net.get_cpds(name).state_names[name]
        if state not in states:
            close = difflib.get_close_matches(state, states, n=1)
            raise QueryError(f"'{name}' has no state '{state}'" + (f"; did you mean '{close[0]}'?" if close else "")
                             + f" (states: {', '.join(states)})")
    for t in targets:
        if t not in net:
            raise _unknown(t, nodes)
        if t in evidence:
            raise QueryError(f"'{t}' is both a target and evidence")
    if engine == "loopy":
        from knowledge.inference.loopy import loopy_bp

        res = loopy_bp(net, evidence)
        return {t: res.marginals[t] for t in targets}
    ve = VariableElimination(net)
    out: dict[str, dict[str, float]] = {}
    for t in targets:
        try:
            # pgmpy divides by P(evidence): its RuntimeWarnings are not for the user; what they
            # announce (a zero or NaN) is checked just below and said in words
            with warnings.catch_warnings():
                warnings.simplefilter("ignore", RuntimeWarning)
                f = ve.query([t], evidence=evidence, show_progress=False)
        except (ValueError, ZeroDivisionError) as exc:
            raise QueryError(f"the evidence has probability zero ({exc})") from None
        if not (f.values.sum() > 0) or not np.isfinite(f.values).all():
            raise QueryError("the evidence has probability zero: " + ", ".join(f"{k}={v}" for k, v in evidence.items()))
        states = f.state_names[t]
        # pgmpy's elimination order may differ between processes, moving the last bit or two:
        # 14 significant digits keep the printed answer the same everywhere
        out[t] = {s: float(f"{p:.14g}") for s, p in zip(states, f.values)}
    return out
