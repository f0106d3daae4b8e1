"""Mission files: the grid, the ground-truth generator, the rover, the sensors, the budget.

``load_mission(path)`` reads a mission file (or the ``mission.yaml`` of a domain pack),
validates it with the same quality of messages as knowledge files (every problem, each
``path:line:column: error: ...`` with a hint) and loads the knowledge it names.
"""

from __future__ import annotations

import difflib
import math
from dataclasses import dataclass, field
from functools import cached_property
from pathlib import Path
from typing import Any, Iterable

import numpy as np

from knowledge import KnowledgeModel, load
from knowledge._yaml import Node, read_yaml
from knowledge.errors import Diagnostics, KnowledgeError

from .footprint import Footprint
from .rover import Action, Motion, Pose
from .sensors import SensorSpec

__all__ = ["Mission", "load_mission", "resolve_mission_path"]

FORMAT = 1
_TOP = ("geoplan-mission", "name", "description", "knowledge", "grid", "truth", "rover", "sensors", "budget",
        "fixed", "obstacles")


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
        return self.sensors[action.sensor].cost if action.sensor else 0.0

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


class _MissionChecker:
    def __init__(self, path: str) -> None:
        self.path = path
        self.d = Diagnostics(path)

    def err(self, node: Node | tuple[int, int], msg: str, hint: str = "", key: str = "") -> None:
        line, col = (node.line, node.column) if isinstance(node, Node) else node
        self.d.error(line, col, msg, hint, key)

    def mapping(self, node: Node | None, what: str, allowed: Iterable[str], required: Iterable[str] = ()) -> dict[str, Node] | None:
        if node is None:
            return None
        if node.kind != "mapping":
            self.err(node, f"{what} must be a mapping, found a {node.kind}", key=what)
            return None
        allowed = list(allowed)
        for k in node.value:
            if k not in allowed:
                close = difflib.get_close_matches(k, allowed, n=1)
                self.err(node.pos_of(k), f"unknown key '{k}' in {what}",
                         f"did you mean '{close[0]}'?" if close else f"allowed keys: {', '.join(allowed)}", key=k)
        for k in required:
            if k not in node.value:
                self.err(node.key_at or node, f"{what} lacks the required key '{k}'",
                         f"add '{k}: ...' to {what}", key=k)
        return node.value

    def number(self, node: Node | None, what: str, lo: float | None = None, hi: float | None = None,
               integer: bool = False, default: float | None = None) -> float | None:
        if node is None:
            return default
        v = node.value
        if node.kind != "number" or isinstance(v, bool) or (integer and not float(v).is_integer()):
            self.err(node, f"{what} must be a{' whole' if integer else ''} number, found {node.shown}",
                     key=what)
            return default
        if not math.isfinite(float(v)):
            self.err(node, f"{what} is {node.shown}, expected a finite number", "write a plain number", key=what)
            return default
        if (lo is not None and v < lo) or (hi is not None and v > hi):
            rng = f"{lo if lo is not None else '-inf'}..{hi if hi is not None else 'inf'}"
            self.err(node, f"{what} is {v}, expected {rng}", f"give {what} a value in {rng}", key=what)
            return default
        return int(v) if integer else float(v)

    def text(self, node: Node | None, what: str, default: str = "") -> str:
        if node is None:
            return default
        if node.kind != "string":
            self.err(node, f"{what} must be text, found a {node.kind}", key=what)
            return default
        return str(node.value)

    def run(self, root: Node, base: Path) -> Mission:
        top = self.mapping(root, "the mission file", _TOP, ("geoplan-mission", "knowledge", "grid", "rover", "sensors",
                                                          "budget"))
        if top is None:
            self.d.raise_if_errors()
            raise KnowledgeError("the mission file is not a mapping", self.path)
        v = top.get("geoplan-mission")
        if v is not None and (v.kind != "number" or v.value != FORMAT):
            self.err(v, f"unsupported mission format {v.value!r}, expected {FORMAT}", f"write 'geoplan-mission: {FORMAT}'")
        model = None
        kn = top.get("knowledge")
        if kn is not None:
            kpath = base / self.text(kn, "knowledge")
            if not kpath.exists():
                self.err(kn, f"the knowledge file '{kn.value}' does not exist (looked in {base})",
                         "give a path relative to the mission file", key="knowledge")
            else:
                try:
                    model = load(kpath)
                except KnowledgeError as exc:
                    self.d.items.extend(exc.diagnostics)
        grid = self.mapping(top.get("grid"), "grid", ("rows", "cols", "subgrid"), ("rows", "cols", "subgrid")) or {}
        rows = self.number(grid.get("rows"), "rows", 1, 10_000, True, 1)
        cols = self.number(grid.get("cols"), "cols", 1, 10_000, True, 1)
        sub = self.number(grid.get("subgrid"), "subgrid", 1, 1_000, True, 1)
        regions = None
        truth = self.mapping(top.get("truth"), "truth", ("regions",))
        if truth and truth.get("regions") is not None:
            rg = self.mapping(truth["regions"], "regions", ("rows", "cols"), ("rows", "cols")) or {}
            regions = (int(self.number(rg.get("rows"), "region rows", 1, None, True, 1) or 1),
                       int(self.number(rg.get("cols"), "region cols", 1, None, True, 1) or 1))
        rover = self.mapping(top.get("rover"), "rover", ("start", "motions"), ("motions",)) or {}
        start = self.start(rover.get("start"), int(rows or 1), int(cols or 1))
        motions = self.motions(rover.get("motions"), "rover motions")
        sensors = self.sensors(top.get("sensors"), model)
        budget = self.number(top.get("budget"), "budget", 0, None, False, 0.0) or 0.0
        pattern: list[Action] = []
        fixed = self.mapping(top.get("fixed"), "fixed", ("motions", "pattern"))
        if fixed:
            extra = self.motions(fixed.get("motions"), "fixed motions") if fixed.get("motions") is not None else []
            pattern = self.pattern(fixed.get("pattern"), {m.name: m for m in motions + extra}, sensors)
        obstacles = self.obstacles(top.get("obstacles"), int(rows or 1), int(cols or 1))
        if obstacles is not None:
            if start is not None and obstacles[start.y, start.x]:
                self.err(rover.get("start") or root, f"the rover starts on an obstacle at ({start.x}, {start.y})",
                         "move the start or the obstacle", key="start")
            if obstacles.all():
                self.err(top["obstacles"], "every cell is an obstacle: the rover has nowhere to be",
                         "leave at least one cell free", key="obstacles")
        self.d.raise_if_errors()
        assert model is not None
        return Mission(self.text(top.get("name"), "name", "mission"), model, int(rows or 1), int(cols or 1),
                       int(sub or 1), regions, start, motions, sensors, float(budget), pattern, obstacles,
                       self.text(top.get("description"), "description"), self.path)

    def start(self, node: Node | None, rows: int, cols: int) -> Pose | None:
        if node is None or (node.kind == "string" and node.value == "random"):
            return None
        m = self.mapping(node, "start", ("x", "y", "heading"), ("x", "y", "heading"))
        if m is None:
            return None
        x = self.number(m.get("x"), "start x", 0, cols - 1, True, 0)
        y = self.number(m.get("y"), "start y", 0, rows - 1, True, 0)
        h = self.number(m.get("heading"), "start heading", 0, 7, True, 0)
        return Pose(int(x or 0), int(y or 0), int(h or 0))

    def motions(self, node: Node | None, what: str) -> list[Motion]:
        m = self.mapping(node, what, [] if node is None or node.kind != "mapping" else list(node.value))
        out = []
        for name, mn in (m or {}).items():
            mm = self.mapping(mn, f"motion '{name}'", ("turn", "advance"))
            if mm is None:
                continue
            turn = self.number(mm.get("turn"), f"turn of '{name}'", -7, 7, True, 0)
            adv = self.number(mm.get("advance"), f"advance of '{name}'", 0, 10, True, 0)
            out.append(Motion(name, int(turn or 0), int(adv or 0)))
        if node is not None and not out:
            self.err(node, f"{what} is empty", "declare e.g. 'forward: {turn: 0, advance: 1}'")
        return out

    def sensors(self, node: Node | None, model: KnowledgeModel | None) -> dict[str, SensorSpec]:
        m = self.mapping(node, "sensors", [] if node is None or node.kind != "mapping" else list(node.value))
        out: dict[str, SensorSpec] = {}
        for name, sn in (m or {}).items():
            sm = self.mapping(sn, f"sensor '{name}'", ("reads", "kind", "cost", "footprint", "detection",
                                                      "false_detection"), ("reads", "kind", "cost"))
            if sm is None:
                continue
            reads = self.text(sm.get("reads"), "reads")
            if model is not None and reads and reads not in model.sensors:
                close = difflib.get_close_matches(reads, list(model.sensors), n=1)
                self.err(sm["reads"], f"sensor '{name}' reads '{reads}', which the knowledge file does not declare",
                         f"did you mean '{close[0]}'?" if close else f"knowledge sensors: {', '.join(model.sensors)}",
                         key="reads")
            kind = self.text(sm.get("kind"), "kind", "local")
            if kind not in ("footprint", "local"):
                self.err(sm["kind"], f"unknown sensor kind '{kind}', expected 'footprint' or 'local'", key="kind")
            cost = self.number(sm.get("cost"), f"cost of '{name}'", 0, None, False, 0.0)
            fp = None
            if kind == "footprint":
                fm = self.mapping(sm.get("footprint"), f"the footprint of '{name}'", ("along", "across", "offset"),
                                  ("along", "across"))
                if sm.get("footprint") is None:
                    self.err(sn.key_at or sn, f"sensor '{name}' of kind footprint lacks its 'footprint'",
                             "add 'footprint: {along: 50, across: 40, offset: 10}' (sub-cells)", key="footprint")
                if fm is not None:
                    fp = Footprint(self.number(fm.get("along"), "along", 0.1, None, False, 1.0) or 1.0,
                                   self.number(fm.get("across"), "across", 0.1, None, False, 1.0) or 1.0,
                                   self.number(fm.get("offset"), "offset", None, None, False, 0.0) or 0.0)
            det = self.number(sm.get("detection"), "detection", 0, 1, False, 1.0)
            fd = self.number(sm.get("false_detection"), "false_detection", 0, 1, False, 0.0)
            out[name] = SensorSpec(name, reads, kind, float(cost or 0.0), fp, float(det if det is not None else 1.0),
                                   float(fd or 0.0))
        return out

    def pattern(self, node: Node | None, motions: dict[str, Motion], sensors: dict[str, SensorSpec]) -> list[Action]:
        if node is None:
            return []
        if node.kind != "list":
            self.err(node, f"the fixed pattern must be a list of [motion, sensor] steps, found a {node.kind}")
            return []
        out = []
        for step in node.value:
            if step.kind != "list" or len(step.value) != 2 or any(s.kind != "string" for s in step.value):
                self.err(step, "a pattern step must be [motion, sensor], e.g. [forward, camera] or [forward, none]")
                continue
            mname, sname = step.value[0].value, step.value[1].value
            if mname not in motions:
                close = difflib.get_close_matches(mname, list(motions), n=1)
                self.err(step.value[0], f"unknown motion '{mname}' in the fixed pattern",
                         f"did you mean '{close[0]}'?" if close else "declare it under fixed: motions:")
                continue
            if sname != "none" and sname not in sensors:
                close = difflib.get_close_matches(sname, list(sensors), n=1)
                self.err(step.value[1], f"unknown sensor '{sname}' in the fixed pattern",
                         f"did you mean '{close[0]}'?" if close else "use a mission sensor or 'none'")
                continue
            out.append(Action(motions[mname], None if sname == "none" else sname))
        return out

    def obstacles(self, node: Node | None, rows: int, cols: int) -> np.ndarray | None:
        if node is None:
            return None
        if node.kind != "list":
            self.err(node, "obstacles must be a list of [x, y] cells")
            return None
        grid = np.zeros((rows, cols), dtype=bool)
        for item in node.value:
            if item.kind != "list" or len(item.value) != 2:
                self.err(item, "an obstacle must be an [x, y] cell")
                continue
            x = self.number(item.value[0], "obstacle x", 0, cols - 1, True)
            y = self.number(item.value[1], "obstacle y", 0, rows - 1, True)
            if x is not None and y is not None:
                grid[int(y), int(x)] = True
        return grid


def load_mission(path: str | Path) -> Mission:
    """Load and validate a mission file, a domain-pack folder's ``mission.yaml`` or a pack by name."""
    p = resolve_mission_path(path)
    root = read_yaml(p)
    return _MissionChecker(str(p)).run(root, p.parent)
