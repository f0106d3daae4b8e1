"""The rover's map: which sub-cells it has searched and which instance each one holds."""

from __future__ import annotations

from contextlib import contextmanager
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any, Iterator

import numpy as np

if TYPE_CHECKING:  # pragma: no cover - the engine (numba) loads only where beliefs are built
    from knowledge.inference import AnyBelief

from ..errors import MissionError
from ..footprint import Footprint, inside_footprint
from ..rover import Pose

__all__ = ["RoverMap"]


@dataclass
class RoverMap:
    """What the rover knows of where things are: searched sub-cells and recognised instances."""

    rows: int
    cols: int
    subgrid: int
    searched: np.ndarray = field(init=False)
    #: belief instance index of each recognised instance, by (plate, sx, sy)
    known: dict[tuple[str, int, int], int] = field(default_factory=dict)
    #: positions of the recognised instances of each (plate, cell)
    by_cell: dict[tuple[str, tuple[int, int]], list[tuple[int, int]]] = field(default_factory=dict)

    def __post_init__(self) -> None:
        self.searched = np.zeros((self.rows * self.subgrid, self.cols * self.subgrid), dtype=bool)
        self._undo: list[Any] | None = None

    def copy(self) -> "RoverMap":
        new = RoverMap.__new__(RoverMap)
        new.rows, new.cols, new.subgrid = self.rows, self.cols, self.subgrid
        new._undo = None
        new.searched = self.searched.copy()
        new.known = dict(self.known)
        new.by_cell = {k: list(v) for k, v in self.by_cell.items()}
        return new

    def recognise(self, belief: AnyBelief, plate: str, pos: tuple[int, int], cell: tuple[int, int]) -> int:
        """The belief's index of the instance at ``pos``, adding it to the belief when new."""
        key = (plate, pos[0], pos[1])
        if key not in self.known:
            self.known[key] = belief.add_instance(plate, cell)
            self.by_cell.setdefault((plate, cell), []).append(pos)
            if self._undo is not None:
                self._undo.append(("known", key, (plate, cell)))
        return self.known[key]

    def mark_searched(self, sub: np.ndarray) -> None:
        """Mark sub-cells ``(sx, sy)`` (shape (n, 2)) as searched."""
        if not len(sub):
            return
        if self._undo is not None:
            fresh = sub[~self.searched[sub[:, 1], sub[:, 0]]]
            if len(fresh):
                self._undo.append(("searched", fresh, None))
        self.searched[sub[:, 1], sub[:, 0]] = True

    @contextmanager
    def trial(self) -> Iterator["RoverMap"]:
        """Like :meth:`Belief.trial`: everything marked or recognised inside is forgotten on leaving."""
        if self._undo is not None:
            raise MissionError("map trials do not nest; copy() the map instead")
        self._undo = []
        try:
            yield self
        finally:
            undo, self._undo = self._undo, None
            for kind, a, b in reversed(undo):
                if kind == "searched":
                    self.searched[a[:, 1], a[:, 0]] = False
                else:
                    del self.known[a]
                    lst = self.by_cell[b]
                    lst.pop()
                    if not lst:
                        del self.by_cell[b]

    def known_in_view(self, plate: str, pose: Pose, fp: Footprint, cells: list[tuple[int, int]]) -> list[tuple[int, int]]:
        """Positions of recognised instances of ``plate`` inside the footprint (cells: those it touches)."""
        out: list[tuple[int, int]] = []
        for cell in cells:
            pts = self.by_cell.get((plate, cell))
            if pts:
                arr = np.array(pts, dtype=np.int64)
                out.extend(pts[k] for k in np.nonzero(inside_footprint(pose, fp, self.subgrid, arr))[0])
        return out
