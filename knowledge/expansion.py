"""Expanding a tiling into an explicit pgmpy network (docs/model.md section 5).

The compact form of a :class:`~knowledge.compiler.TiledNetwork` (template tables and kernel
windows) becomes one node per copy of a variable, with every spatial CPT expanded over its
kernel window (:func:`expand_kernel_table`) and the surveys' counts as evidence nodes
(:func:`count_nodes`).  :func:`expansion_size` counts the nodes and CPT entries first, without
building anything, so that a network too large to expand is refused at once.
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING, cast

import numpy as np

if TYPE_CHECKING:  # pragma: no cover - pgmpy is imported where a network is built (it is slow to import)
    from pgmpy.factors.discrete import TabularCPD
    from pgmpy.models import DiscreteBayesianNetwork

    from .compiler import TiledNetwork
    from .language import Variable

from .errors import ExpansionTooLarge, KnowledgeError
from .names import CELL, count_node_name, node_name

__all__ = ["expand_kernel_table", "expansion_size", "to_pgmpy", "count_nodes", "MAX_CPD_ENTRIES",
           "MAX_TOTAL_ENTRIES", "COUNT_STATES"]

#: Largest single CPT an expansion may create (entries).
MAX_CPD_ENTRIES = 2_000_000
#: Largest total number of CPT entries of an expanded network.
MAX_TOTAL_ENTRIES = 20_000_000

COUNT_STATES = ("observed", "other")
_LOG_TINY = math.log(1e-250)


def _cpd(name: str, var: Variable, parent_names: list[str], parent_vars: list[Variable],
         values: np.ndarray) -> "TabularCPD":
    """A TabularCPD from a table of shape (K, K_parent_1, ..., K_parent_n)."""
    from pgmpy.factors.discrete import TabularCPD

    card = var.card
    state_names = {name: list(var.states)}
    for pn, pv in zip(parent_names, parent_vars):
        state_names[pn] = list(pv.states)
    return TabularCPD(
        name, card, values.reshape(card, -1),
        evidence=parent_names or None,
        evidence_card=[pv.card for pv in parent_vars] or None,
        state_names=state_names,
    )


def expand_kernel_table(table: np.ndarray, axis: int, weights: np.ndarray) -> np.ndarray:
    """Expand a mixture CPT over a window of copies of one parent.

    P(X | L_1..L_n, U) = sum_j w_j P(X | L = L_j, U)

    Parameters
    ----------
    table : ndarray, shape (K, ..., K_L at ``axis``, ...)
        P(X | L, U) with L on ``axis`` (an axis >= 1).
    axis : int
        The axis of the kernel parent in ``table``.
    weights : ndarray, shape (n,)
        The normalised kernel weights of the window.

    Returns
    -------
    ndarray, shape (K, K_L, ..., K_L (n times), *U shapes)
        The window copies first (in window order), then the other parents in their order.
    """
    t = np.moveaxis(table, axis, 1)  # (K, K_L, *U)
    k, kl, rest = t.shape[0], t.shape[1], t.shape[2:]
    n = len(weights)
    out = np.zeros((k, *([kl] * n), *rest))
    for j, w in enumerate(weights):
        shape = [k] + [1] * n + list(rest)
        shape[1 + j] = kl
        out = out + w * t.reshape(shape)
    return out


def _bytes(n: float) -> str:
    """A number of bytes for people: '3.2 GB'."""
    for unit in ("bytes", "kB", "MB", "GB", "TB"):
        if n < 1000 or unit == "TB":
            return f"{n:.0f} {unit}" if unit == "bytes" else f"{n:.1f} {unit}"
        n /= 1000
    return f"{n:.1f} TB"  # pragma: no cover


def expansion_size(tiled: TiledNetwork) -> tuple[int, int]:
    """``(nodes, cpt_entries)`` of :func:`to_pgmpy`, counted without building anything.

    Linear in the variables and the instances added, not in the cells: kernel windows are
    grouped by their size, so that a 2000 x 2000 grid is counted in a few thousand steps.
    """
    model = tiled.model

    def width(i: int, length: int, r: int) -> int:
        return min(r, i) + min(r, length - 1 - i) + 1

    def factors(v: Variable) -> tuple[int, int]:
        """(entries besides the kernel parent, states of the kernel parent)."""
        other, kernel_card = v.card, 1
        for p in v.parents:
            pv = model.variables[p]
            if v.kernel is not None and p == v.kernel.parent:
                kernel_card = pv.card
            else:
                other *= pv.card
        return other, kernel_card

    def size_at(v: Variable, cell: tuple[int, int]) -> int:
        other, kc = factors(v)
        if v.kernel is None:
            return other
        r = v.kernel.radius
        # (int ** int is Any to mypy: a negative exponent would give a float)
        return cast(int, other * kc ** (width(cell[0], tiled.rows, r) * width(cell[1], tiled.cols, r)))

    nodes = entries = 0
    for v in model.variables.values():
        if v.plate != CELL:
            for (plate, cell), n in tiled.instances.items():
                if plate == v.plate:
                    nodes += n
                    entries += n * size_at(v, cell)
            continue
        nodes += tiled.rows * tiled.cols
        other, kc = factors(v)
        if v.kernel is None:
            entries += tiled.rows * tiled.cols * other
            continue
        r = v.kernel.radius
        row_w: dict[int, int] = {}
        col_w: dict[int, int] = {}
        for i in range(tiled.rows):  # rows + cols steps, not rows x cols
            row_w[width(i, tiled.rows, r)] = row_w.get(width(i, tiled.rows, r), 0) + 1
        for j in range(tiled.cols):
            col_w[width(j, tiled.cols, r)] = col_w.get(width(j, tiled.cols, r), 0) + 1
        entries += sum(nr * nc * other * kc ** (wr * wc) for wr, nr in row_w.items() for wc, nc in col_w.items())
    for (var, cell, _), n in tiled.readings.items():
        nodes += n - 1
        entries += (n - 1) * size_at(model.variables[var], cell)
    return nodes, entries

def to_pgmpy(tiled: TiledNetwork, max_cpd_entries: int = MAX_CPD_ENTRIES,
             max_total_entries: int = MAX_TOTAL_ENTRIES) -> "DiscreteBayesianNetwork":
    """Expand this snapshot into an explicit pgmpy network (passes ``check_model()``).

    Raises
    ------
    ExpansionTooLarge
        When one CPT or the whole network would exceed the given sizes.
    """
    model = tiled.model
    n_nodes, estimate = expansion_size(tiled)  # counted first, so a huge grid is refused at once
    if estimate > max_total_entries and n_nodes > 100_000:  # a small one: its largest CPT is named below
        raise ExpansionTooLarge(
            f"the expanded {tiled.rows} x {tiled.cols} network needs {estimate:,} CPT entries in {n_nodes:,} "
            f"nodes (about {_bytes(8 * estimate)}; limit {max_total_entries:,} entries); use a smaller "
            "grid (a window around the cells you ask about), or the online engine")
    plan = []
    total = 0
    for name, var, cell, inst, _ in tiled.copies():
        v = model.variables[var]
        parents: list[str] = []
        pvars: list[Variable] = []
        weights = None
        kaxis = None
        for a, p in enumerate(v.parents):
            pv = model.variables[p]
            if v.kernel is not None and p == v.kernel.parent:
                cells, weights = tiled.window(var, cell)
                kaxis = a + 1
                parents = [node_name(p, c) for c in cells] + parents
                pvars = [pv] * len(cells) + pvars
            elif pv.plate == CELL:
                parents.append(node_name(p, cell))
                pvars.append(pv)
            else:
                parents.append(node_name(p, cell, inst))
                pvars.append(pv)
        size = v.card * math.prod(pv.card for pv in pvars)
        if size > max_cpd_entries:
            raise ExpansionTooLarge(
                f"expanding {name} needs a CPT of {size:,} entries (limit {max_cpd_entries:,}): "
                f"its kernel window has {len(weights) if weights is not None else 1} cells; "
                "use a smaller grid, a smaller kernel radius, or the fast engine")
        total += size
        plan.append((name, v, parents, pvars, weights, kaxis))
    counts = count_nodes(tiled)
    total += sum(2 * model.variables[g].card for _, g, _, _ in counts if g)
    if total > max_total_entries:
        raise ExpansionTooLarge(
            f"the expanded {tiled.rows} x {tiled.cols} network needs {total:,} CPT entries "
            f"(limit {max_total_entries:,}); use a smaller grid or the fast engine")
    from pgmpy.factors.discrete import TabularCPD
    from pgmpy.models import DiscreteBayesianNetwork

    net = DiscreteBayesianNetwork()
    net.add_nodes_from(p[0] for p in plan)
    cpds = []
    for name, v, parents, pvars, weights, kaxis in plan:
        net.add_edges_from((p, name) for p in parents)
        if weights is None or kaxis is None:
            table = v.table
        else:
            table = expand_kernel_table(v.table, kaxis, weights)
        cpds.append(_cpd(name, v, parents, pvars, table))
    for name, given, cell, lik in counts:
        if given is None:
            continue  # a constant density carries no information about the cell
        gname = node_name(given, cell)
        gvar = model.variables[given]
        net.add_node(name)
        net.add_edge(gname, name)
        cpds.append(TabularCPD(name, 2, np.vstack([lik, 1.0 - lik]), evidence=[gname],
                               evidence_card=[gvar.card],
                               state_names={name: list(COUNT_STATES), gname: list(gvar.states)}))
    net.add_cpds(*cpds)
    return net

def count_nodes(tiled: TiledNetwork) -> list[tuple[str, str | None, tuple[int, int], np.ndarray]]:
    """Density evidence: for each surveyed cell, P(k instances in n sub-cells | given)."""
    out = []
    for (plate, cell), n in sorted(tiled.surveys.items()):
        density = tiled.model.plates[plate].density
        if density is None:
            continue
        k = tiled.instances.get((plate, cell), 0)
        if k > n:
            raise KnowledgeError(f"cell {cell} holds {k} instances of '{plate}' but only {n} "
                                 "sub-cells were surveyed")
        # Binomial(k; n, p), in log space so that large surveys do not underflow
        p = density.probability
        with np.errstate(divide="ignore"):
            log_lik = (math.lgamma(n + 1) - math.lgamma(k + 1) - math.lgamma(n - k + 1)
                       + k * np.log(p) + (n - k) * np.log1p(-p))
        # exact, unless that underflows: then scaled to a largest entry of 1, which leaves
        # every posterior unchanged (only P(evidence) changes by that constant)
        finite = log_lik[np.isfinite(log_lik)]
        shift = finite.max() if finite.size and finite.max() < _LOG_TINY else 0.0
        lik = np.exp(log_lik - shift)
        out.append((count_node_name(plate, cell), density.given, cell, lik))
    return out
