"""What a mission's sensor is: :class:`SensorSpec`, its cell-coverage rule, the engine it needs."""

from __future__ import annotations

import re
from dataclasses import dataclass

import numpy as np

from knowledge import KnowledgeModel

from ..footprint import Footprint

__all__ = ["SensorSpec", "mission_engine", "parse_cell_coverage", "CELL_COVERAGE", "readings_of"]

#: the rules for a location cell a footprint covers in part (``fraction>=X`` takes 0 < X <= 1)
CELL_COVERAGE = ("any", "centre", "fraction>=X")
_FRACTION = re.compile(r"^fraction\s*>=\s*([0-9]*\.?[0-9]+(?:[eE][-+]?[0-9]+)?)$")


@dataclass(frozen=True)
class SensorSpec:
    """A sensor of a mission: which knowledge sensor it is, what it covers and what it costs.

    ``kind`` is ``footprint`` (a remote sensor reading the instances inside ``footprint``, and
    the cell variables of every location cell under it) or ``local`` (reading the cell
    variables of the rover's own cell).  A cell under a footprint is read when at least
    ``cell_coverage`` of its sub-cells lie inside (docs/model.md section 4).
    """

    name: str
    reads: str
    kind: str
    cost: float
    footprint: Footprint | None = None
    detection: float = 1.0
    false_detection: float = 0.0
    #: how a location cell the footprint covers in part counts when the sensor reads a cell
    #: variable: ``any``, ``centre`` or ``fraction>=X`` (docs/model.md section 10.4)
    cell_coverage: str | None = None


def mission_engine(model: KnowledgeModel, sensors: "dict[str, SensorSpec]", engine: str = "auto") -> str:
    """The belief engine for a mission: ``engine``, except that ``auto`` takes the general
    engine when a sensor may see clutter on a plate whose density depends on a cell variable
    (the tree engine weighs clutter only under a constant density, docs/model.md section 10.3)."""
    if engine != "auto":
        return engine
    for spec in sensors.values():
        if spec.kind != "footprint" or spec.false_detection <= 0.0 or spec.reads not in model.sensors:
            continue
        for r in model.sensors[spec.reads].readings:
            plate = model.plates.get(model.variables[r].plate)
            dens = getattr(plate, "density", None)
            if dens is not None and dens.given is not None and not np.all(dens.probability == dens.probability[0]):
                return "cluster"
    return engine


def parse_cell_coverage(text: str) -> tuple[str, float] | None:
    """The rule ``cell_coverage`` names, as ``(mode, threshold)``: ``("any", 0)``,
    ``("centre", 0)`` or ``("fraction", X)``; None when the text is no such rule.

    >>> parse_cell_coverage("fraction>=0.5")
    ('fraction', 0.5)
    >>> parse_cell_coverage("centre")
    ('centre', 0.0)
    """
    t = text.strip()
    if t in ("any", "centre"):
        return (t, 0.0)
    m = _FRACTION.match(t)
    if m:
        x = float(m.group(1))
        if 0.0 < x <= 1.0:
            return ("fraction", x)
    return None


def readings_of(model: KnowledgeModel, sensor: str, plate: str) -> list[str]:
    """The reading variables of knowledge sensor ``sensor`` that live on ``plate``."""
    return [r for r in model.sensors[sensor].readings if model.variables[r].plate == plate]
