"""Ground truth: a world sampled from the knowledge network.

The target follows the mission's generator (homogeneous rectangular regions whose class is
drawn from the target's prior, as in the paper, or plain ancestral sampling); every other
cell variable, the instances (one per sub-cell with the plate's density) and their variables
are sampled through the network and its spatial kernels (docs/model.md section 5: the mixture is
sampled by drawing a window cell j with probability w_cj, then the child given L_j).
Readings are not part of the world: sensors draw them when they read.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import cast

import numpy as np

from knowledge import KnowledgeModel, TiledNetwork
from knowledge.language import CELL

from .errors import MissionError

__all__ = ["World", "InstanceTable", "generate_world"]


@dataclass
class InstanceTable:
    """The instances of one plate: where they are and the state of each plate variable.

    ``pos[n] = (sx, sy)`` (sub-cells), ``cell[n] = (row, col)``, ``values[var][n]`` state index.
    ``at[sy, sx]`` is the instance index at a sub-cell, -1 where there is none.
    """

    pos: np.ndarray
    cell: np.ndarray
    values: dict[str, np.ndarray]
    at: np.ndarray


@dataclass
class World:
    """A sampled world: state indices of every cell variable and every instance."""

    model: KnowledgeModel
    rows: int
    cols: int
    subgrid: int
    cells: dict[str, np.ndarray]
    instances: dict[str, InstanceTable] = field(default_factory=dict)

    def truth(self, variable: str) -> np.ndarray:
        """The true states of a cell variable, shape (rows, cols)."""
        return self.cells[variable]


def _draw_rows(rng: np.random.Generator, probs: np.ndarray) -> np.ndarray:
    """One state per row of ``probs`` (n, K)."""
    u = np.asarray(rng.random(probs.shape[0]))
    cum = np.cumsum(probs, axis=1)
    cum[:, -1] = np.inf
    return cast(np.ndarray, (u[:, None] >= cum).sum(axis=1))


def _prior_marginal(model: KnowledgeModel, name: str) -> np.ndarray:
    """The prior marginal of a variable of a tree template (its ancestors have one parent each)."""
    v = model.variables[name]
    if not v.parents:
        return v.table
    if len(v.parents) > 1:
        raise MissionError(f"the region generator needs a target with at most one parent, '{name}' has "
                         f"{len(v.parents)}")
    return cast(np.ndarray, v.table @ _prior_marginal(model, v.parents[0]))


def _child_probs(tiled: TiledNetwork, var: str, parent_values: dict[str, np.ndarray],
                 cell_of: np.ndarray, rng: np.random.Generator) -> np.ndarray:
    """P(var | parents) for each copy (n, K); a kernel parent is taken from a window cell
    drawn with the kernel weights."""
    v = tiled.model.variables[var]
    n = cell_of.shape[0]
    idx: list[np.ndarray] = []
    cols = tiled.cols
    for p in v.parents:
        if v.kernel is not None and v.kernel.parent == p and v.kernel.radius > 0:
            index, weight = tiled.window_arrays(var)
            flat = cell_of[:, 0] * cols + cell_of[:, 1]
            w = weight[flat]
            j = _draw_rows(rng, w)
            src = index[flat, j]
            grid = parent_values[p]
            idx.append(grid.reshape(-1)[src])
        else:
            idx.append(parent_values[p])
    table = v.table  # (K, K_p1, ...)
    return np.moveaxis(table, 0, -1)[tuple(idx)] if idx else np.tile(table, (n, 1))


def generate_world(model: KnowledgeModel, rows: int, cols: int, subgrid: int, rng: np.random.Generator,
                   regions: tuple[int, int] | None = None) -> World:
    """Sample a world.

    Parameters
    ----------
    regions : (height, width) or None
        Give each target homogeneous regions of this many cells, the class of each drawn from
        the target's prior marginal; None samples the targets through the network.
    """
    cellv: dict[str, np.ndarray] = {}
    tiled = model.tile(rows, cols)
    all_cells = np.array([(r, c) for r in range(rows) for c in range(cols)], dtype=np.int64)
    for v in model.variables.values():
        if v.plate != CELL or (v.role == "observable" and not model.children[v.name]):
            continue
        if v.role == "target" and regions is not None:
            prior = _prior_marginal(model, v.name)
            h, w = regions
            nr, nc = -(-rows // h), -(-cols // w)
            classes = rng.choice(v.card, size=(nr, nc), p=prior / prior.sum())
            grid = np.repeat(np.repeat(classes, h, axis=0), w, axis=1)[:rows, :cols]
            cellv[v.name] = grid.astype(np.int64)
            continue
        # a kernel parent is passed as its whole grid, any other parent per cell
        parents = {p: cellv[p] if v.kernel is not None and v.kernel.parent == p and v.kernel.radius > 0
                   else cellv[p].reshape(-1)
                   for p in v.parents}
        probs = _child_probs(tiled, v.name, parents, all_cells, rng)
        cellv[v.name] = _draw_rows(rng, probs).reshape(rows, cols)
    instances: dict[str, InstanceTable] = {}
    for plate in model.instance_plates:
        dens = model.plates[plate].density
        size = (rows * subgrid, cols * subgrid)
        if dens is None:
            present = np.zeros(size, dtype=bool)
        else:
            if dens.given is None:
                p = np.full((rows, cols), float(dens.probability[0]))
            else:
                p = dens.probability[cellv[dens.given]]
            p_sub = np.repeat(np.repeat(p, subgrid, axis=0), subgrid, axis=1)
            present = rng.random(size) < p_sub
        sy, sx = np.nonzero(present)
        pos = np.stack([sx, sy], axis=1).astype(np.int64)
        cell = np.stack([sy // subgrid, sx // subgrid], axis=1).astype(np.int64)
        at = -np.ones(size, dtype=np.int64)
        at[sy, sx] = np.arange(len(sy))
        values: dict[str, np.ndarray] = {}
        for v in model.variables.values():
            if v.plate != plate or (v.role == "observable" and not model.children[v.name]):
                continue
            pv = {}
            for par in v.parents:
                pvar = model.variables[par]
                if pvar.plate == CELL:
                    if v.kernel is not None and v.kernel.parent == par and v.kernel.radius > 0:
                        pv[par] = cellv[par]
                    else:
                        pv[par] = cellv[par][cell[:, 0], cell[:, 1]]
                else:
                    pv[par] = values[par]
            probs = _child_probs(tiled, v.name, pv, cell, rng) if len(cell) else np.zeros((0, v.card))
            values[v.name] = _draw_rows(rng, probs) if len(cell) else np.zeros(0, dtype=np.int64)
        instances[plate] = InstanceTable(pos, cell, values, at)
    return World(model, rows, cols, subgrid, cellv, instances)
