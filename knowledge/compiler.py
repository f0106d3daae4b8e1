"""Compile a knowledge model into pgmpy networks, tiled over a location grid.

The template (one cell with one copy of each instance plate) compiles to a
``DiscreteBayesianNetwork`` directly.  :class:`TiledNetwork` repeats it over a grid, keeps the
*compact* form (template tables and kernel weights) that the fast engine uses, and expands a
snapshot of itself (the instances and readings known so far) into an explicit pgmpy network,
with every spatial CPT expanded per docs/model.md section 5 (the expansion itself is
:mod:`knowledge.expansion`).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from typing import TYPE_CHECKING

if TYPE_CHECKING:  # pragma: no cover - pgmpy is imported where a network is built (it is slow to import)
    import pandas as pd
    from pgmpy.models import DiscreteBayesianNetwork

    from .language import KnowledgeModel

from . import expansion as _expansion
from .errors import KnowledgeError
from .expansion import COUNT_STATES, MAX_CPD_ENTRIES, MAX_TOTAL_ENTRIES, _cpd, expand_kernel_table
from .names import CELL, node_name

__all__ = ["template_network", "TiledNetwork", "expand_kernel_table", "MAX_CPD_ENTRIES", "MAX_TOTAL_ENTRIES",
           "COUNT_STATES"]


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

    # -- expansion (knowledge.expansion) -------------------------------------------------
    def expansion_size(self) -> tuple[int, int]:
        """``(nodes, cpt_entries)`` of :meth:`to_pgmpy`, counted without building anything
        (:func:`knowledge.expansion.expansion_size`)."""
        return _expansion.expansion_size(self)

    def to_pgmpy(self, max_cpd_entries: int = MAX_CPD_ENTRIES,
                 max_total_entries: int = MAX_TOTAL_ENTRIES) -> "DiscreteBayesianNetwork":
        """Expand this snapshot into an explicit pgmpy network (passes ``check_model()``).

        Raises
        ------
        ExpansionTooLarge
            When one CPT or the whole network would exceed the given sizes.
        """
        return _expansion.to_pgmpy(self, max_cpd_entries, max_total_entries)

    def _count_nodes(self) -> list[tuple[str, str | None, tuple[int, int], np.ndarray]]:
        """Density evidence: for each surveyed cell, P(k instances in n sub-cells | given)."""
        return _expansion.count_nodes(self)
