"""Readings of the ground truth: drawn through the sensor models from the world's true states."""

from __future__ import annotations

import numpy as np

from knowledge.language import CELL, Variable

from ..rover import Pose
from ..world import World
from .observation import InstanceReading, Observation
from .rover_map import RoverMap
from .spec import SensorSpec, readings_of
from .view import coverage, read_cells

__all__ = ["observe_world"]


def _reading_probs(world: World, v: Variable, cell: tuple[int, int], rng: np.random.Generator) -> np.ndarray:
    """P(reading | the true states of its parents in ``cell``); a kernel parent is taken from a
    window cell drawn with the kernel weights (docs/model.md section 2)."""
    idx = []
    for p in v.parents:
        src = cell
        if v.kernel is not None and v.kernel.radius > 0 and v.kernel.parent == p:
            cells, w = v.kernel.window(cell, world.rows, world.cols)
            src = cells[int(rng.choice(len(cells), p=w))]
        idx.append(int(world.cells[p][src]))
    return np.asarray(v.table[(slice(None),) + tuple(idx)], dtype=float)


def observe_world(world: World, spec: SensorSpec, pose: Pose, rmap: RoverMap, rng: np.random.Generator) -> Observation:
    """A reading of the ground truth (readings drawn through the sensor models)."""
    model = world.model
    obs = Observation(spec.name, pose.cell)
    if spec.kind == "local":
        for r in model.sensors[spec.reads].readings:
            v = model.variables[r]
            if v.plate != CELL:
                continue
            obs.cell_values[r] = int(rng.choice(v.card, p=_reading_probs(world, v, pose.cell, rng)))
        return obs
    cov = coverage(spec, pose, rmap)
    sub, per_cell = cov.subcells, cov.new
    obs.searched = {c: len(s) for c, s in per_cell.items()}
    obs.covered = sub
    creads = readings_of(model, spec.reads, CELL)
    if creads:
        for cell in read_cells(spec, sub, rmap.subgrid, rmap.cols):
            for r in creads:
                v = model.variables[r]
                obs.cell_readings.append((cell, r, int(rng.choice(v.card, p=_reading_probs(world, v, cell, rng)))))
    for plate, table in world.instances.items():
        reads = readings_of(model, spec.reads, plate)
        if not reads or not len(sub):
            continue
        idx = table.at[sub[:, 1], sub[:, 0]]
        for n in idx[idx >= 0]:
            if spec.detection < 1.0 and rng.random() >= spec.detection:
                continue
            values = {}
            for r in reads:
                v = model.variables[r]
                x = table.values[v.parents[0]][n]
                values[r] = int(rng.choice(v.card, p=v.table[:, x]))
            sx, sy = table.pos[n]
            obs.instances.append(InstanceReading(plate, (int(sx), int(sy)), (int(table.cell[n][0]), int(table.cell[n][1])),
                                                 values))
        if spec.false_detection > 0.0:
            for cell, subs in per_cell.items():
                empty = subs[table.at[subs[:, 1], subs[:, 0]] < 0]
                hit = empty[rng.random(len(empty)) < spec.false_detection]
                for sx, sy in hit:
                    values = {r: int(rng.integers(model.variables[r].card)) for r in reads}
                    obs.instances.append(InstanceReading(plate, (int(sx), int(sy)), cell, values))
    obs.instances.sort(key=lambda i: (i.pos[1], i.pos[0]))
    return obs
