"""The checker of mission files: every problem of a file at once, each naming its line and key.

:class:`MissionChecker` reads the top-level keys, the grid, the truth generator, the rover
(start and motions), the fixed pattern and the obstacles here, the sensors in
:mod:`geoplan.mission.sensor_checks`; once every key is well formed it checks the mission as
a whole (docs/model.md section 9): no action of the planners and no whole cycle of the fixed
pattern may cost nothing, the budget must afford an action, footprints must see something.
"""

from __future__ import annotations

import difflib
import math
from pathlib import Path

import numpy as np

from knowledge import KnowledgeModel, load
from knowledge._yaml import Node
from knowledge.errors import KnowledgeError

from ..footprint import Footprint, footprint_subcells
from ..rover import Action, Motion, Pose
from ..sensors import SensorSpec
from .core import Mission
from .sensor_checks import SensorChecks

__all__ = ["MissionChecker", "FORMAT", "TOP_KEYS", "MOTION_KEYS"]

#: the format version of mission files (``geoplan-mission: 1``)
FORMAT = 1
TOP_KEYS = ("geoplan-mission", "name", "description", "knowledge", "grid", "truth", "rover", "sensors", "budget",
        "fixed", "obstacles")
MOTION_KEYS = ("turn", "advance", "cost")


class MissionChecker(SensorChecks):
    """Reads and checks one mission file into a :class:`~geoplan.mission.Mission`."""

    def run(self, root: Node, base: Path) -> Mission:
        if root.kind == "mapping" and "geoplan" in root.value and "geoplan-mission" not in root.value:
            # a knowledge file given where a mission is expected: one clear error, not one per key
            self.err(root.pos_of("geoplan"), "this is a knowledge file ('geoplan: 1'), not a mission "
                     "file", "give the mission file (it starts with 'geoplan-mission: 1' and names its knowledge "
                     "file under 'knowledge:'; docs/mission-format.md), or the pack's folder", key="geoplan")
            self.d.raise_if_errors()
        top = self.mapping(root, "the mission file", TOP_KEYS, ("geoplan-mission", "knowledge", "grid", "rover",
                                                              "sensors", "budget"))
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
            if rows is not None and cols is not None and (regions[0] > rows or regions[1] > cols):
                self.warn(truth["regions"], f"truth regions of {regions[0]} x {regions[1]} cells are larger than "
                          f"the grid ({int(rows)} x {int(cols)} cells): the whole map is one region of one class",
                          "make the regions smaller than the grid, or drop 'regions' for plain sampling",
                          key="regions")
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
        if not self.d.has_errors and model is not None:
            self.whole_mission(top, root, model, motions, sensors, float(budget), pattern, fixed,
                               int(rows or 1), int(cols or 1), int(sub or 1))
        self.d.raise_if_errors()
        assert model is not None
        self.d.items.sort(key=lambda d: (d.line, d.column))
        return Mission(self.text(top.get("name"), "name", "mission"), model, int(rows or 1), int(cols or 1),
                       int(sub or 1), regions, start, motions, sensors, float(budget), pattern, obstacles,
                       self.text(top.get("description"), "description"), self.path, list(self.d.items))

    # -- the checks of the mission as a whole (run once every key is well formed) --------
    def whole_mission(self, top: dict[str, Node], root: Node, model: KnowledgeModel, motions: list[Motion],
                      sensors: dict[str, SensorSpec], budget: float, pattern: list[Action],
                      fixed: dict[str, Node] | None, rows: int, cols: int, sub: int) -> None:
        """Termination, affordability, footprints and densities (docs/model.md sections 9-10)."""
        costs = {name: s.cost for name, s in sensors.items()}
        # every action of the planners must cost something, or a mission may never end
        for name, spec in sensors.items():
            free = [m.name for m in motions if m.cost + spec.cost <= 0.0]
            if free:
                node = self.sensor_nodes[name].get("cost") or root
                listed = ", ".join(f"{mo}+{name}" for mo in free)
                self.err(node, f"the action{'s' if len(free) > 1 else ''} {listed} cost{'' if len(free) > 1 else 's'} "
                         f"nothing (sensor '{name}' costs 0 and so does the motion{'s' if len(free) > 1 else ''} "
                         f"{', '.join(repr(m) for m in free)}): a mission could play {'them' if len(free) > 1 else 'it'} "
                         "for ever", f"give sensor '{name}' a cost above 0, or give each of these motions a 'cost'",
                         key="cost")
        # a whole cycle of the fixed pattern must cost something
        if pattern and fixed is not None:
            cycle = sum(a.motion.cost + (costs.get(a.sensor, 0.0) if a.sensor else 0.0) for a in pattern)
            if cycle <= 0.0:
                pnode = fixed["pattern"]
                self.err(pnode.key_at or pnode, f"a whole cycle of the fixed pattern ({len(pattern)} "
                         f"step{'s' if len(pattern) > 1 else ''}) costs nothing: the fixed planner would repeat it "
                         "for ever", "add a step that reads a sensor with a cost, e.g. [stay, camera], or give a "
                         "motion of the pattern a 'cost'; a free step such as [forward, none] is fine inside a "
                         "cycle that pays", key="pattern")
        # the budget must afford at least one action
        planner_actions = [Action(m, s) for m in motions for s in sensors]
        if planner_actions:
            cheapest = min(planner_actions, key=lambda a: a.motion.cost + costs[a.sensor or ""])
            low = cheapest.motion.cost + costs[cheapest.sensor or ""]
            if budget < low - 1e-12:
                self.err(top["budget"], f"budget {budget:g} affords no action: the cheapest, {cheapest.name}, "
                         f"costs {low:g}", f"raise the budget to at least {low:g}, or lower a cost", key="budget")
        # footprints: a positive area that sees at least one sub-cell, and not larger than the grid
        side = max(rows, cols) * sub
        for name, spec in sensors.items():
            fp = spec.footprint
            if fp is None:
                continue
            fnode = self.sensor_nodes[name].get("footprint") or root
            at: Node | tuple[int, int] = fnode.key_at or fnode
            # sides of 2 sub-cells or more always hold a centre; a thin one may not
            thin = min(fp.along, fp.across) < 2.0 and max(fp.along, fp.across) <= 10_000
            blind = _blind_headings(fp, sub) if thin else []
            if blind:
                which = " and ".join(("straight" if h == 0 else "diagonal") for h in blind)
                self.err(at, f"the footprint of '{name}' ({fp.along:g} x {fp.across:g} sub-cells, offset "
                         f"{fp.offset:g}) contains no sub-cell centre at {which} headings: it has zero area on "
                         "the sub-grid and would see nothing", "make 'along' and 'across' at least 1 sub-cell",
                         key="footprint")
            elif fp.along > side or fp.across > side:
                self.warn(at, f"the footprint of '{name}' ({fp.along:g} x {fp.across:g} sub-cells) is larger "
                          f"than the grid ({rows * sub} x {cols * sub} sub-cells): every view reaches off the map",
                          "check the units: footprints are in sub-cells (grid: subgrid)", key="footprint")
        # plates without a density: the simulated world holds no instances of them
        kn = top.get("knowledge") or root
        for pname in model.instance_plates:
            if model.plates[pname].density is None:
                readers = [n for n, s in sensors.items()
                           if any(model.variables[r].plate == pname for r in model.sensors[s.reads].readings)]
                said = f"; sensor{'s' if len(readers) > 1 else ''} {', '.join(repr(r) for r in readers)} will " \
                       "never see one" if readers else ""
                self.warn(kn, f"plate '{pname}' of the knowledge file has no density: a simulated world holds no "
                          f"instances of it{said}", f"give plate '{pname}' a 'density' in the knowledge file, "
                          "e.g. 'density: {probability: 0.01}'", key="density")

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
            mm = self.mapping(mn, f"motion '{name}'", MOTION_KEYS)
            if mm is None:
                continue
            turn = self.number(mm.get("turn"), f"turn of '{name}'", -7, 7, True, 0)
            adv = self.number(mm.get("advance"), f"advance of '{name}'", 0, 10, True, 0)
            mcost = self.number(mm.get("cost"), f"cost of motion '{name}'", 0, None, False, 0.0)
            out.append(Motion(name, int(turn or 0), int(adv or 0), float(mcost or 0.0)))
        if node is not None and not out:
            self.err(node, f"{what} is empty", "declare e.g. 'forward: {turn: 0, advance: 1}'")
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


def _blind_headings(fp: Footprint, sub: int) -> list[int]:
    """The headings (0, straight, and 1, diagonal; the others are these turned by 90
    degrees) at which ``fp`` holds no sub-cell centre, seen from the middle of a grid it fits in."""
    reach = abs(fp.offset) + fp.along + fp.across
    n = 2 * (int(math.ceil(reach / sub)) + 2) + 1
    return [h for h in (0, 1) if len(footprint_subcells(Pose(n // 2, n // 2, h), fp, sub, n, n)) == 0]
