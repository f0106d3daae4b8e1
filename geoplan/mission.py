"""Mission files: the grid, the ground-truth generator, the rover, the sensors, the budget.

``load_mission(path)`` reads a mission file (or the ``mission.yaml`` of a domain pack),
validates it with the same quality of messages as knowledge files (every problem, each
``path:line:column: error: ...`` with a hint) and loads the knowledge it names;
``validate_mission(path)`` returns every diagnostic, warnings included, without raising.
Every key is described in docs/mission-format.md; the JSON Schema of the format ships as
:mod:`geoplan.schema`.

Beyond the shape of each key, a mission must be able to end (docs/model.md section 9): no
action of the planners and no whole cycle of the fixed pattern may cost nothing, and the
budget must afford at least one action.
"""

from __future__ import annotations

import difflib
import math
import re
from dataclasses import dataclass, field
from functools import cached_property
from pathlib import Path
from typing import Any, Iterable

import numpy as np

from knowledge import KnowledgeModel, load
from knowledge._yaml import Node, read_yaml
from knowledge.errors import Diagnostic, Diagnostics, KnowledgeError
from knowledge.language import CELL

from .footprint import Footprint, footprint_subcells
from .rover import Action, Motion, Pose
from .sensors import SensorSpec

__all__ = ["Mission", "load_mission", "validate_mission", "resolve_mission_path", "is_mission_file",
           "parse_cell_coverage", "CELL_COVERAGE"]

FORMAT = 1
_TOP = ("geoplan-mission", "name", "description", "knowledge", "grid", "truth", "rover", "sensors", "budget",
        "fixed", "obstacles")
_MOTION_KEYS = ("turn", "advance", "cost")
_SENSOR_KEYS = ("reads", "kind", "cost", "footprint", "detection", "false_detection", "cell_coverage")
#: the rules for a location cell a footprint covers in part (``fraction>=X`` takes 0 < X <= 1)
CELL_COVERAGE = ("any", "centre", "fraction>=X")
_FRACTION = re.compile(r"^fraction\s*>=\s*([0-9]*\.?[0-9]+(?:[eE][-+]?[0-9]+)?)$")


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


class _MissionChecker:
    def __init__(self, path: str) -> None:
        self.path = path
        self.d = Diagnostics(path)
        #: the keys of each sensor, kept for the checks of the whole mission
        self.sensor_nodes: dict[str, dict[str, Node]] = {}

    def warn(self, node: Node | tuple[int, int], msg: str, hint: str = "", key: str = "") -> None:
        line, col = (node.line, node.column) if isinstance(node, Node) else node
        self.d.warning(line, col, msg, hint, key)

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
        if root.kind == "mapping" and "geoplan" in root.value and "geoplan-mission" not in root.value:
            # a knowledge file given where a mission is expected: one clear error, not one per key
            self.err(root.pos_of("geoplan"), "this is a knowledge file ('geoplan: 1'), not a mission "
                     "file", "give the mission file (it starts with 'geoplan-mission: 1' and names its knowledge "
                     "file under 'knowledge:'; docs/mission-format.md), or the pack's folder", key="geoplan")
            self.d.raise_if_errors()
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
            mm = self.mapping(mn, f"motion '{name}'", _MOTION_KEYS)
            if mm is None:
                continue
            turn = self.number(mm.get("turn"), f"turn of '{name}'", -7, 7, True, 0)
            adv = self.number(mm.get("advance"), f"advance of '{name}'", 0, 10, True, 0)
            mcost = self.number(mm.get("cost"), f"cost of motion '{name}'", 0, None, False, 0.0)
            out.append(Motion(name, int(turn or 0), int(adv or 0), float(mcost or 0.0)))
        if node is not None and not out:
            self.err(node, f"{what} is empty", "declare e.g. 'forward: {turn: 0, advance: 1}'")
        return out

    def sensors(self, node: Node | None, model: KnowledgeModel | None) -> dict[str, SensorSpec]:
        m = self.mapping(node, "sensors", [] if node is None or node.kind != "mapping" else list(node.value))
        out: dict[str, SensorSpec] = {}
        for name, sn in (m or {}).items():
            sm = self.mapping(sn, f"sensor '{name}'", _SENSOR_KEYS, ("reads", "kind", "cost"))
            if sm is None:
                continue
            self.sensor_nodes[name] = sm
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
                    fp = Footprint(self.side(fm.get("along"), "along", name), self.side(fm.get("across"), "across", name),
                                   self.number(fm.get("offset"), "offset", None, None, False, 0.0) or 0.0)
            det = self.number(sm.get("detection"), "detection", 0, 1, False, 1.0)
            fd = self.number(sm.get("false_detection"), "false_detection", 0, 1, False, 0.0)
            det, fd = self.detection_model(sm, name, kind, reads, model, det, fd)
            coverage = self.cell_coverage(sm, name, kind, reads, model)
            out[name] = SensorSpec(name, reads, kind, float(cost or 0.0), fp, float(det if det is not None else 1.0),
                                   float(fd or 0.0), coverage)
        return out

    def detection_model(self, sm: dict[str, Node], name: str, kind: str, reads: str, model: Any,
                        det: float | None, fd: float | None) -> tuple[float | None, float | None]:
        """The detection model of a sensor (docs/model.md section 10.3): 0 < detection <= 1,
        0 <= false_detection < detection; a sensor that may see clutter needs a density on the
        plates it reads (the belief weighs a detection against clutter with it)."""
        if det is not None and det <= 0.0:
            self.err(sm["detection"], f"detection of '{name}' is {det:g}: a sensor that never sees an instance "
                     "reads nothing", "give a detection probability above 0 (1 for a perfect sensor)", key="detection")
            return 1.0, fd
        if det is not None and fd is not None and fd >= det and "false_detection" in sm:
            self.err(sm["false_detection"], f"false_detection of '{name}' is {fd:g}, not below its detection "
                     f"{det:g}: a detection would say nothing about an instance being there",
                     "give a false-detection probability below the detection probability", key="false_detection")
            return det, 0.0
        for key in ("detection", "false_detection"):
            if key in sm and kind != "footprint":
                self.warn(sm[key], f"{key} of '{name}' is ignored: only footprint sensors detect instances",
                          f"remove '{key}' from the local sensor '{name}'", key=key)
        if fd and kind == "footprint" and model is not None and reads in getattr(model, "sensors", {}):
            plates = {model.variables[r].plate for r in model.sensors[reads].readings}
            for pname in sorted(p for p in plates if p in model.plates and p in model.instance_plates):
                if model.plates[pname].density is None:
                    self.err(sm["false_detection"], f"sensor '{name}' may see clutter (false_detection {fd:g}) "
                             f"but plate '{pname}' has no density, so the belief cannot weigh a detection against "
                             "clutter", f"give plate '{pname}' a density in the knowledge file, or set "
                             "false_detection to 0", key="false_detection")
        return det, fd

    def side(self, node: Node | None, what: str, sensor: str) -> float:
        """One side of a footprint, in sub-cells: a number above 0."""
        v = self.number(node, what, None, None, False, None)
        if v is None:
            return 1.0
        if v <= 0:
            self.err(node or (0, 0), f"{what} is {v:g}: the footprint of '{sensor}' would have zero area",
                     f"give '{what}' a positive size in sub-cells", key=what)
            return 1.0
        return v

    def cell_coverage(self, sm: dict[str, Node], name: str, kind: str, reads: str,
                      model: KnowledgeModel | None) -> str | None:
        """The rule for a location cell a footprint covers in part (docs/model.md section 10.4)."""
        node = sm.get("cell_coverage")
        cell_reads: list[str] = []
        if model is not None and reads in model.sensors:
            cell_reads = [r for r in model.sensors[reads].readings if model.variables[r].plate == CELL]
        if node is None:
            if kind == "footprint" and cell_reads:
                self.err(sm["reads"], f"footprint sensor '{name}' reads the cell variable"
                         f"{'s' if len(cell_reads) > 1 else ''} {', '.join(cell_reads)}, and the mission does not say "
                         "how a cell the footprint covers in part counts",
                         "add 'cell_coverage: any', 'cell_coverage: centre' or 'cell_coverage: fraction>=0.5'",
                         key="cell_coverage")
            return None
        text = self.text(node, "cell_coverage")
        if node.kind != "string":
            return None
        rule = parse_cell_coverage(text)
        if rule is None:
            hint = "write 'any', 'centre' or 'fraction>=X' with 0 < X <= 1, e.g. 'fraction>=0.5'"
            if text.strip() == "center":
                hint = "write 'centre'"
            self.err(node, f"unknown cell_coverage '{text}' of sensor '{name}'", hint, key="cell_coverage")
            return None
        if kind != "footprint":
            self.err(node, f"sensor '{name}' of kind {kind} has a cell_coverage, which only footprint sensors take",
                     "remove 'cell_coverage', or make the sensor a footprint sensor", key="cell_coverage")
            return None
        if model is not None and not cell_reads:
            self.warn(node, f"cell_coverage of sensor '{name}' has no effect: its knowledge sensor '{reads}' reads "
                      "no cell variable", "remove 'cell_coverage'", key="cell_coverage")
        return f"fraction>={rule[1]:g}" if rule[0] == "fraction" else rule[0]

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


def load_mission(path: str | Path) -> Mission:
    """Load and validate a mission file, a domain-pack folder's ``mission.yaml`` or a pack by name.

    Raises
    ------
    KnowledgeError
        With every problem found, each naming file, line, column and key.  Warnings do not
        raise; they are kept in ``Mission.warnings``.
    """
    p = resolve_mission_path(path)
    root = read_yaml(p)
    return _MissionChecker(str(p)).run(root, p.parent)


def validate_mission(path: str | Path) -> list[Diagnostic]:
    """Every diagnostic (errors and warnings) of a mission file: those of the mission file
    first, by position, then those of the knowledge file it names.  Never raises for bad
    input."""
    p = Path(path)
    try:
        p = resolve_mission_path(path)
        return list(load_mission(p).warnings)
    except KnowledgeError as exc:
        return sorted(exc.diagnostics + exc.warnings, key=lambda d: (d.path != str(p), d.line, d.column))
