"""The checks of a mission's ``sensors``: kinds, costs, footprints, detection models, cell coverage."""

from __future__ import annotations

import difflib
from typing import Any

from knowledge import KnowledgeModel
from knowledge._yaml import Node
from knowledge.language import CELL

from ..footprint import Footprint
from ..sensors import SensorSpec, parse_cell_coverage
from ._common import CheckerBase

__all__ = ["SensorChecks", "SENSOR_KEYS"]

#: the keys of one sensor of a mission file
SENSOR_KEYS = ("reads", "kind", "cost", "footprint", "detection", "false_detection", "cell_coverage")


class SensorChecks(CheckerBase):
    """Reads the ``sensors`` of a mission file into :class:`~geoplan.sensors.SensorSpec`."""

    def __init__(self, path: str) -> None:
        super().__init__(path)
        #: the keys of each sensor, kept for the checks of the whole mission
        self.sensor_nodes: dict[str, dict[str, Node]] = {}

    def sensors(self, node: Node | None, model: KnowledgeModel | None) -> dict[str, SensorSpec]:
        m = self.mapping(node, "sensors", [] if node is None or node.kind != "mapping" else list(node.value))
        out: dict[str, SensorSpec] = {}
        for name, sn in (m or {}).items():
            sm = self.mapping(sn, f"sensor '{name}'", SENSOR_KEYS, ("reads", "kind", "cost"))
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
