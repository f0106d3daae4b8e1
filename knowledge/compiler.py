"""Compile a knowledge model into pgmpy networks, tiled over a location grid.

The template (one cell with one copy of each instance plate) compiles to a
``DiscreteBayesianNetwork`` directly.  :class:`TiledNetwork` repeats it over a grid, keeps the
*compact* form (template tables and kernel weights) that the fast engine uses, and expands a
snapshot of itself (the instances and readings known so far) into an explicit pgmpy network,
with every spatial CPT expanded per docs/model.md section 5.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
from typing import TYPE_CHECKING

if TYPE_CHECKING:  # pragma: no cover - pgmpy is imported where a network is built (it is slow to import)
    import pandas as pd
    from pgmpy.factors.discrete import TabularCPD
    from pgmpy.models import DiscreteBayesianNetwork

    from .language import KnowledgeModel, Variable

from .errors import ExpansionTooLarge, KnowledgeError
from .names import CELL, count_node_name, node_name

__all__ = ["template_network", "TiledNetwork", "expand_kernel_table", "MAX_CPD_ENTRIES", "MAX_TOTAL_ENTRIES"]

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


def template_network(model: KnowledgeModel) -> "DiscreteBayesianNetwork":
    """The single-cell template: one copy of every variable, kernels as plain links."""
    from pgmpy.models import DiscreteBayesianNetwork

    net = DiscreteBayesianNetwork()
    net.add_nodes_from(model.variables)
    for v in model.variables.values():
        net.add_edges_from((p, v.name) for p in v.parents)
    cpds = []
    for v in model.variables.values():
        cpds.append(_cpd(v.name, v, list(v.parents), [model.variables[p] for p in v.parents], v.table))
    net.add_cpds(*cpds)
    return net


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


@dataclass
class TiledNetwork:
    """The template tiled over a ``rows`` x ``cols`` grid, with instances added at run time.

    The compact form is the template tables (``model.variables[name].table``) and the kernel
    windows (:meth:`window`).  ``instances[(plate, (r, c))]`` is the number of instances of a
    plate known in a cell; ``readings[(variable, (r, c), instance)]`` the number of readings of
    a repeatable observable (a leaf reading variable); ``surveys[(plate, (r, c))]`` the number
    of sub-cells of a cell searched for instances (the density model's evidence).
    """

    model: KnowledgeModel
    rows: int
    cols: int
    instances: dict[tuple[str, tuple[int, int]], int] = field(default_factory=dict)
    readings: dict[tuple[str, tuple[int, int], int | None], int] = field(default_factory=dict)
    surveys: dict[tuple[str, tuple[int, int]], int] = field(default_factory=dict)

    def __post_init__(self) -> None:
        if not (isinstance(self.rows, int) and isinstance(self.cols, int)) or self.rows < 1 or self.cols < 1:
            raise KnowledgeError(f"a grid needs at least 1 x 1 cells, got {self.rows} x {self.cols}")

    def __repr__(self) -> str:
        n_inst = sum(self.instances.values())
        nodes, entries = self.expansion_size()
        return (f"<TiledNetwork {self.model.name!r} on {self.rows} x {self.cols} cells: {nodes:,} nodes, "
                f"{entries:,} CPT entries, {n_inst} instance(s), {len(self.surveys)} surveyed cell(s)>")

    def query(self, targets: str | list[str], evidence: dict[str, str] | None = None) -> "pd.DataFrame":
        """Exact posteriors of ``targets`` given ``evidence``, labelled: a pandas DataFrame.

        The index is (node, state), the column ``probability``.  Node names are those of the
        tiling (``L[0,1]``, ``R[2,3,#0]``); the network is expanded (its size checked first).

        A high UV reading in cell (0, 0) makes it riverbed; through the kernel on B it moves
        the neighbour (0, 1) only a little from its prior (0.34, 0.33, 0.33):

        >>> import knowledge
        >>> grid = knowledge.load("mars").tile(1, 2)
        >>> grid.query(["L[0,0]", "L[0,1]"], {"U[0,0]": "high"}).round(3)  # doctest: +NORMALIZE_WHITESPACE
                         probability
        node   state
        L[0,0] desert          0.061
               riverbed        0.871
               crater          0.068
        L[0,1] desert          0.339
               riverbed        0.332
               crater          0.329
        """
        import warnings

        import pandas as pd

        with warnings.catch_warnings():  # pgmpy announces deprecations of modules not used here
            warnings.simplefilter("ignore", FutureWarning)
            from pgmpy.inference import VariableElimination

        names = [targets] if isinstance(targets, str) else list(targets)
        given = dict(evidence or {})
        for t in names:
            if t in given:
                raise KnowledgeError(f"'{t}' is both a target and evidence")
        net = self.to_pgmpy()
        for name in [*names, *given]:
            if name not in net:
                raise KnowledgeError(f"'{name}' is not a node of this {self.rows} x {self.cols} tiling "
                                     "(nodes are named like 'L[0,1]')")
        for name, state in given.items():
            states = [str(s) for s in net.get_cpds(name).state_names[name]]
            if state not in states:
                raise KnowledgeError(f"'{name}' has no state '{state}' (states: {', '.join(states)})")
        ve = VariableElimination(net)
        index, values = [], []
        for t in names:
            with warnings.catch_warnings():
                warnings.simplefilter("ignore", RuntimeWarning)
                f = ve.query([t], evidence=given, show_progress=False)
            if not (np.isfinite(f.values).all() and f.values.sum() > 0):
                raise KnowledgeError("the evidence has probability zero: "
                                     + ", ".join(f"{k}={v}" for k, v in given.items()))
            for s, p in zip(f.state_names[t], f.values):
                index.append((t, str(s)))
                values.append(float(p))
        return pd.DataFrame({"probability": values},
                            index=pd.MultiIndex.from_tuples(index, names=["node", "state"]))

    # -- structure -----------------------------------------------------------------------
    @property
    def cells(self) -> list[tuple[int, int]]:
        return [(r, c) for r in range(self.rows) for c in range(self.cols)]

    def _check_cell(self, cell: tuple[int, int]) -> tuple[int, int]:
        r, c = int(cell[0]), int(cell[1])
        if not (0 <= r < self.rows and 0 <= c < self.cols):
            raise KnowledgeError(f"cell ({r}, {c}) (row, column) is outside the {self.rows} x {self.cols} grid")
        return r, c

    def repeatable(self, variable: str) -> bool:
        """Whether copies of ``variable`` are readings that may be taken more than once."""
        v = self.model.variables[variable]
        return v.role == "observable" and not self.model.children[variable]

    def add_instance(self, plate: str, cell: tuple[int, int]) -> int:
        """Add one instance of ``plate`` to ``cell``; return its index in the cell."""
        if plate not in self.model.instance_plates:
            raise KnowledgeError(f"'{plate}' is not an instance plate of '{self.model.name}' "
                           f"(instance plates: {', '.join(self.model.instance_plates) or 'none'})")
        key = (plate, self._check_cell(cell))
        self.instances[key] = self.instances.get(key, 0) + 1
        return self.instances[key] - 1

    def add_reading(self, variable: str, cell: tuple[int, int], instance: int | None = None) -> int:
        """Add one more reading copy of ``variable``; return its reading index (0 is the first)."""
        if variable not in self.model.variables or not self.repeatable(variable):
            raise KnowledgeError(f"'{variable}' is not a reading variable of '{self.model.name}'")
        key = (variable, self._check_cell(cell), instance)
        self._check_instance(variable, key[1], instance)
        self.readings[key] = self.n_readings(variable, key[1], instance) + 1
        return self.readings[key] - 1

    def survey(self, plate: str, cell: tuple[int, int], subcells: int) -> None:
        """Record that ``subcells`` sub-cells of ``cell`` were searched for instances of ``plate``.

        The instances found are the ones added with :meth:`add_instance`.
        """
        key = (plate, self._check_cell(cell))
        self.surveys[key] = self.surveys.get(key, 0) + int(subcells)

    def _check_instance(self, variable: str, cell: tuple[int, int], instance: int | None) -> None:
        plate = self.model.variables[variable].plate
        if plate == CELL:
            if instance is not None:
                raise KnowledgeError(f"'{variable}' is a cell variable; it has no instance index")
        elif instance is None or not 0 <= instance < self.instances.get((plate, cell), 0):
            raise KnowledgeError(f"cell {cell} holds {self.instances.get((plate, cell), 0)} instance(s) of "
                             f"'{plate}'; instance {instance} of '{variable}' does not exist")

    def n_readings(self, variable: str, cell: tuple[int, int], instance: int | None = None) -> int:
        """Number of reading copies of ``variable`` (1 unless readings were added)."""
        return self.readings.get((variable, cell, instance), 1)

    def window(self, variable: str, cell: tuple[int, int]) -> tuple[list[tuple[int, int]], np.ndarray]:
        """The kernel window of ``variable`` at ``cell``: cells and weights (one cell, weight 1, without kernel)."""
        k = self.model.variables[variable].kernel
        if k is None:
            return [cell], np.ones(1)
        return k.window(cell, self.rows, self.cols)

    def window_arrays(self, variable: str) -> tuple[np.ndarray, np.ndarray]:
        """Kernel windows of every cell as padded arrays.

        Returns
        -------
        index : ndarray of int64, shape (rows * cols, W)
            Flat cell indices (``r * cols + c``) of each window, padded with -1.
        weight : ndarray of float64, shape (rows * cols, W)
            The normalised weights, 0 on padding.
        """
        k = self.model.variables[variable].kernel
        if k is None:
            return np.arange(self.rows * self.cols, dtype=np.int64)[:, None], np.ones((self.rows * self.cols, 1))
        return k.window_arrays(self.rows, self.cols)

    def copies(self) -> list[tuple[str, str, tuple[int, int], int | None, int]]:
        """Every node of the expanded network: (name, variable, cell, instance, reading)."""
        out = []
        model = self.model
        for cell in self.cells:
            for v in model.variables.values():
                if v.plate == CELL:
                    insts: list[int | None] = [None]
                else:
                    insts = list(range(self.instances.get((v.plate, cell), 0)))
                for i in insts:
                    n = self.n_readings(v.name, cell, i) if self.repeatable(v.name) else 1
                    for k in range(n):
                        out.append((node_name(v.name, cell, i, k), v.name, cell, i, k))
        return out

    # -- expansion -----------------------------------------------------------------------
    def expansion_size(self) -> tuple[int, int]:
        """``(nodes, cpt_entries)`` of :meth:`to_pgmpy`, counted without building anything.

        Linear in the variables and the instances added, not in the cells: kernel windows are
        grouped by their size, so that a 2000 x 2000 grid is counted in a few thousand steps.
        """
        model = self.model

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
            return other * kc ** (width(cell[0], self.rows, r) * width(cell[1], self.cols, r))

        nodes = entries = 0
        for v in model.variables.values():
            if v.plate != CELL:
                for (plate, cell), n in self.instances.items():
                    if plate == v.plate:
                        nodes += n
                        entries += n * size_at(v, cell)
                continue
            nodes += self.rows * self.cols
            other, kc = factors(v)
            if v.kernel is None:
                entries += self.rows * self.cols * other
                continue
            r = v.kernel.radius
            row_w: dict[int, int] = {}
            col_w: dict[int, int] = {}
            for i in range(self.rows):  # rows + cols steps, not rows x cols
                row_w[width(i, self.rows, r)] = row_w.get(width(i, self.rows, r), 0) + 1
            for j in range(self.cols):
                col_w[width(j, self.cols, r)] = col_w.get(width(j, self.cols, r), 0) + 1
            entries += sum(nr * nc * other * kc ** (wr * wc) for wr, nr in row_w.items() for wc, nc in col_w.items())
        for (var, cell, _), n in self.readings.items():
            nodes += n - 1
            entries += (n - 1) * size_at(model.variables[var], cell)
        return nodes, entries

    def to_pgmpy(self, max_cpd_entries: int = MAX_CPD_ENTRIES,
                 max_total_entries: int = MAX_TOTAL_ENTRIES) -> "DiscreteBayesianNetwork":
        """Expand this snapshot into an explicit pgmpy network (passes ``check_model()``).

        Raises
        ------
        ExpansionTooLarge
            When one CPT or the whole network would exceed the given sizes.
        """
        model = self.model
        n_nodes, estimate = self.expansion_size()  # counted first, so a huge grid is refused at once
        if estimate > max_total_entries and n_nodes > 100_000:  # a small one: its largest CPT is named below
            raise ExpansionTooLarge(
                f"the expanded {self.rows} x {self.cols} network needs {estimate:,} CPT entries in {n_nodes:,} "
                f"nodes (about {_bytes(8 * estimate)}; limit {max_total_entries:,} entries); use a smaller "
                "grid (a window around the cells you ask about), or the online engine")
        plan = []
        total = 0
        for name, var, cell, inst, _ in self.copies():
            v = model.variables[var]
            parents: list[str] = []
            pvars: list[Variable] = []
            weights = None
            kaxis = None
            for a, p in enumerate(v.parents):
                pv = model.variables[p]
                if v.kernel is not None and p == v.kernel.parent:
                    cells, weights = self.window(var, cell)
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
        counts = self._count_nodes()
        total += sum(2 * model.variables[g].card for _, g, _, _ in counts if g)
        if total > max_total_entries:
            raise ExpansionTooLarge(
                f"the expanded {self.rows} x {self.cols} network needs {total:,} CPT entries "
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

    def _count_nodes(self) -> list[tuple[str, str | None, tuple[int, int], np.ndarray]]:
        """Density evidence: for each surveyed cell, P(k instances in n sub-cells | given)."""
        out = []
        for (plate, cell), n in sorted(self.surveys.items()):
            density = self.model.plates[plate].density
            if density is None:
                continue
            k = self.instances.get((plate, cell), 0)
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
