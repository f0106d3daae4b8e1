"""A validated mission (:class:`Mission`) and where mission files are found."""

from __future__ import annotations

import re
from dataclasses import dataclass, field
from functools import cached_property
from pathlib import Path

import numpy as np

from knowledge import KnowledgeModel
from knowledge.errors import Diagnostic, KnowledgeError

from ..rover import Action, Motion, Pose
from ..sensors import SensorSpec

__all__ = ["Mission", "resolve_mission_path", "is_mission_file"]


@dataclass
class Mission:
    """A validated mission with its knowledge model."""

    name: str
    model: KnowledgeModel
    rows: int
    cols: int
    subgrid: int
    regions: tuple[int, int] | None
    start: Pose | None
    motions: list[Motion]
    sensors: dict[str, SensorSpec]
    budget: float
    fixed_pattern: list[Action] = field(default_factory=list)
    obstacles: np.ndarray | None = None
    description: str = ""
    source: str = ""
    #: warnings found while validating the file (each a Diagnostic naming its line)
    warnings: list[Diagnostic] = field(default_factory=list, compare=False, repr=False)

    def __repr__(self) -> str:
        sensors = ", ".join(f"{n} (cost {s.cost:g})" for n, s in self.sensors.items())
        return (f"<Mission {self.name!r}: {self.rows} x {self.cols} cells of {self.subgrid} x {self.subgrid}, "
                f"knowledge {self.model.name!r}, budget {self.budget:g}, sensors {sensors or 'none'}>")

    @cached_property
    def actions(self) -> list[Action]:
        """The planners' action set: every motion with every sensor, motions first."""
        return [Action(m, s) for m in self.motions for s in self.sensors]

    @property
    def costs(self) -> dict[str, float]:
        return {name: s.cost for name, s in self.sensors.items()}

    def cost(self, action: Action) -> float:
        """The budget ``action`` takes: its motion's cost plus its sensor's."""
        return action.motion.cost + (self.sensors[action.sensor].cost if action.sensor else 0.0)

    def with_budget(self, budget: float) -> "Mission":
        from dataclasses import replace

        return replace(self, budget=float(budget))


def resolve_mission_path(path: str | Path) -> Path:
    """The mission file of ``path``: the file, ``mission.yaml`` in a folder, or that of a pack by name."""
    from knowledge.packs import resolve_source_path

    p = resolve_source_path(path)
    if p.is_dir():
        if (p / "mission.yaml").is_file():
            return p / "mission.yaml"
        raise KnowledgeError("the folder holds no mission.yaml", str(p))
    return p


def is_mission_file(path: str | Path) -> bool:
    """Whether ``path`` is a mission file rather than a knowledge file: it declares
    ``geoplan-mission:`` at the top level, or, when it declares neither format, it is named
    ``mission.yaml`` (or ``*.mission.yaml``)."""
    p = Path(path)
    try:
        text = p.read_text(encoding="utf-8", errors="replace")
    except OSError:
        return False
    if re.search(r"^geoplan-mission\s*:", text, re.MULTILINE):
        return True
    if re.search(r"^geoplan\s*:", text, re.MULTILINE):
        return False
    name = p.name.lower()
    return name in ("mission.yaml", "mission.yml") or name.endswith((".mission.yaml", ".mission.yml"))
