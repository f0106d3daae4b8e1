"""What a footprint covers from a pose: its sub-cells, the cells it touches and the cells it reads."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from ..footprint import footprint_subcells
from ..rover import Pose
from .rover_map import RoverMap
from .spec import SensorSpec, parse_cell_coverage

__all__ = ["Coverage", "coverage", "read_cells"]


def read_cells(spec: SensorSpec, sub: np.ndarray, subgrid: int, cols: int) -> list[tuple[int, int]]:
    """The location cells a footprint reads, by the sensor's ``cell_coverage`` rule
    (docs/model.md section 10.4): ``any`` sub-cell in view, the cell's ``centre`` sub-cell in
    view, or a ``fraction>=X`` of its sub-cells in view.  ``sub``: the sub-cells in view,
    shape (n, 2) as (sx, sy); row-major order."""
    if not len(sub):
        return []
    rule = parse_cell_coverage(spec.cell_coverage or "fraction>=0.5") or ("fraction", 0.5)
    flat = (sub[:, 1] // subgrid) * cols + sub[:, 0] // subgrid
    if rule[0] == "centre":
        mid = subgrid // 2
        centre = (sub[:, 0] % subgrid == mid) & (sub[:, 1] % subgrid == mid)
        return [divmod(int(f), cols) for f in np.unique(flat[centre])]
    cells, counts = np.unique(flat, return_counts=True)
    need = rule[1] * subgrid * subgrid - 1e-9 if rule[0] == "fraction" else 1
    return [divmod(int(f), cols) for f, n in zip(cells, counts) if n >= need]


@dataclass
class Coverage:
    """What a footprint covers from a pose: every sub-cell in view, the cells it touches, the
    sub-cells not searched before (by cell), and the recognised instances in view (by plate,
    filled on first use)."""

    subcells: np.ndarray
    cells: list[tuple[int, int]]
    new: dict[tuple[int, int], np.ndarray]
    known: dict[str, list[tuple[int, int]]] = field(default_factory=dict)


def coverage(spec: SensorSpec, pose: Pose, rmap: RoverMap) -> Coverage:
    """The :class:`Coverage` of ``spec``'s footprint from ``pose`` given what ``rmap`` has searched."""
    assert spec.footprint is not None
    sub = footprint_subcells(pose, spec.footprint, rmap.subgrid, rmap.rows, rmap.cols)
    if not len(sub):
        return Coverage(sub, [], {})
    flat = (sub[:, 1] // rmap.subgrid) * rmap.cols + sub[:, 0] // rmap.subgrid
    cells = [divmod(int(f), rmap.cols) for f in np.unique(flat)]
    fresh = ~rmap.searched[sub[:, 1], sub[:, 0]]
    new_sub, new_flat = sub[fresh], flat[fresh]
    order = np.argsort(new_flat, kind="stable")
    new_sub, new_flat = new_sub[order], new_flat[order]
    keys, starts = np.unique(new_flat, return_index=True)
    bounds = list(starts) + [len(new_flat)]
    new = {divmod(int(k), rmap.cols): new_sub[bounds[i]:bounds[i + 1]] for i, k in enumerate(keys)}
    return Coverage(sub, cells, new)
