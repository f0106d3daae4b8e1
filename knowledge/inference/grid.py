"""What both belief engines share: the grid, cell checks and the joint entropy of the targets."""

from __future__ import annotations

from typing import Any

from ..errors import InferenceError, KnowledgeError

__all__ = ["GridViews"]

Cell = tuple[int, int]


class GridViews:
    """Views of a belief over a ``rows`` x ``cols`` grid; the engine supplies ``plan`` (with
    ``rows`` and ``cols``), ``ent`` (entropy of the targets per cell, bits), ``_instances``
    (per (plate, cell), the instances it holds) and ``add_instance``."""

    plan: Any
    ent: Any
    model: Any
    _instances: dict
    _surveys: dict

    @property
    def rows(self) -> int:
        return int(self.plan.rows)

    @property
    def cols(self) -> int:
        return int(self.plan.cols)

    def marginals(self, target: str | None = None) -> Any:
        """The marginals of a target (default: the first) as a pandas DataFrame: one row per
        cell (index ``row``, ``col``), one column per state name."""
        import pandas as pd

        name = target or self.targets[0]
        m = self.marginals_flat(name)
        index = pd.MultiIndex.from_product([range(self.rows), range(self.cols)], names=["row", "col"])
        return pd.DataFrame(m, index=index, columns=pd.Index(list(self.model.variables[name].states), name=name))

    def entropy(self) -> float:
        """Joint entropy of the targets in bits (the sum of the marginal entropies)."""
        return float(self.ent.sum())

    def n_instances(self, plate: str, cell: Cell) -> int:
        """How many instances of ``plate`` the belief holds in ``cell``."""
        return len(self._instances.get((plate, self._cell(cell)), []))

    def add_instances(self, plate: str, cell: Cell, n: int) -> list[int]:
        """Add ``n`` instances of ``plate`` to ``cell``; return their indices."""
        return [self.add_instance(plate, cell) for _ in range(int(n))]

    def add_instance(self, plate: str, cell: Cell) -> int:  # pragma: no cover - each engine has its own
        raise NotImplementedError

    @property
    def targets(self) -> list[str]:  # pragma: no cover - each engine has its own
        raise NotImplementedError

    def marginals_flat(self, target: str | None = None) -> Any:  # pragma: no cover - each engine has its own
        raise NotImplementedError

    def _cell(self, cell: Cell) -> Cell:
        r, c = int(cell[0]), int(cell[1])
        if not (0 <= r < self.rows and 0 <= c < self.cols):
            raise InferenceError(f"cell (row {r}, col {c}) is outside the {self.rows} x {self.cols} grid")
        return r, c

    def _flat(self, cell: Cell) -> int:
        r, c = self._cell(cell)
        return r * self.cols + c

    def _survey_counts(self, plate: str, cell: Cell, subcells: int, found: int | None) -> tuple[Cell, int, int, int]:
        """Check a survey (docs/model.md section 6): (cell, sub-cells searched before, instances
        found before, instances found now; by default those added since the last survey)."""
        cell = self._cell(cell)
        if plate not in self.model.instance_plates:
            raise KnowledgeError(f"'{plate}' is not an instance plate of '{self.model.name}'")
        n, k = self._surveys.get((plate, cell), (0, 0))
        if found is None:
            found = self.n_instances(plate, cell) - k
        if subcells < 0 or found < 0 or found > subcells:
            raise InferenceError(f"{found} instances of '{plate}' cannot be found in {subcells} searched "
                                 f"sub-cells of cell {cell}")
        return cell, n, k, int(found)
