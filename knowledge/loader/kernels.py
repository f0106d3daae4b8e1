"""The kernels-and-densities pass: spatial kernels (parent, sigma, radius) and plate densities."""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from .._yaml import Node
from ..language import CELL, Density, Kernel, Plate, Variable
from ._common import CheckerBase, MAX_RADIUS, MIN_SIGMA, _DENSITY_KEYS, _KERNEL_KEYS, _number, _suggest, _unknown_and_missing

class KernelChecks(CheckerBase):
    """Spatial kernels and plate densities."""

    def kernel(self, name: str, h: dict[str, Any], headers: dict[str, dict[str, Any]]) -> Kernel | None:
        knode = h["node"].value.get("kernel") if h["sensor"] is None else None
        if knode is None:
            return None
        km = self.mapping(knode, f"the kernel of '{name}'",
                          "write e.g. 'kernel: {parent: L, type: gaussian, sigma: 1.0, radius: 1}'")
        if km is None:
            return None
        self.keys(knode, _KERNEL_KEYS, f"the kernel of '{name}'", required=("parent", "sigma", "radius"),
                  at=h["node"].pos_of("kernel"))
        parent = self.string(km.get("parent"), "kernel parent")
        ok = self.kernel_parent(name, h, headers, km, parent)
        ktype = self.string(km.get("type"), "kernel type", "gaussian")
        if ktype != "gaussian":
            self.err(km["type"], f"unknown kernel type '{ktype}' of '{name}', expected 'gaussian'",
                     _suggest(ktype, ["gaussian"]) or "'gaussian' is the only kernel type of format version 1",
                     key="type")
            ok = False
        sig = self.kernel_sigma(name, km.get("sigma"))
        rad = self.kernel_radius(name, km.get("radius"))
        if not ok or not parent or sig is None or rad is None:
            return None
        return Kernel(parent, sig, rad, ktype)

    def kernel_parent(self, name: str, h: dict[str, Any], headers: dict[str, dict[str, Any]],
                      km: dict[str, Node], parent: str) -> bool:
        if km.get("parent") is None or not parent:
            return False
        parents = [p for p, _ in h["parents"]]
        if parent in parents:
            if headers[parent]["plate"] == CELL:
                return True
            self.err(km["parent"], f"the kernel parent '{parent}' of '{name}' is on plate "
                                   f"'{headers[parent]['plate']}', expected a parent on the cell plate",
                     "a kernel spreads a cell variable's influence to neighbouring cells", key="parent")
        elif parent == name:
            self.err(km["parent"], f"the kernel of '{name}' is on '{name}' itself: a kernel spreads the "
                                   f"influence of a parent over the neighbouring cells",
                     f"put the kernel on a child of '{name}' (a variable with '{name}' among its parents), "
                     "or remove it" if not h["declared"] else
                     f"name one of the parents of '{name}' ({', '.join(h['declared'])})", key="parent")
        elif parent not in h["declared"] and not h["broken"]:  # else the parents were reported
            self.err(km["parent"], f"the kernel of '{name}' is on '{parent}', which is not among its parents "
                                   f"({', '.join(h['declared']) or 'none'})",
                     _suggest(parent, h["declared"]) or f"add '{parent}' to the parents of '{name}'",
                     key="parent")
        return False

    def kernel_sigma(self, name: str, sigma: Node | None) -> float | None:
        if sigma is None:
            return None
        value = _number(sigma)
        if value is None:
            self.err(sigma, f"kernel sigma of '{name}' must be a number of cells, found a {sigma.kind} "
                            f"({sigma.shown})", "write e.g. 'sigma: 1.0'", key="sigma")
            return None
        if not (math.isfinite(value) and value > 0):
            self.err(sigma, f"kernel sigma of '{name}' is {sigma.shown}, expected a number > 0",
                     "sigma is the spread in cells, e.g. 1.0", key="sigma")
            return None
        if value < MIN_SIGMA:
            self.err(sigma, f"kernel sigma of '{name}' is {sigma.shown}, below the smallest spread "
                            f"{MIN_SIGMA:g} cells (the neighbours' weights are then zero and the arithmetic "
                            "breaks down)",
                     "for no spread to the neighbouring cells write 'radius: 0'; else e.g. 'sigma: 0.5'",
                     key="sigma")
            return None
        return value

    def kernel_radius(self, name: str, radius: Node | None) -> int | None:
        if radius is None:
            return None
        value = _number(radius)
        if value is None or not value.is_integer():
            found = f"a {radius.kind} ({radius.shown})" if value is None else radius.shown
            self.err(radius, f"kernel radius of '{name}' must be a whole number of cells, found {found}",
                     f"write an integer in 0..{MAX_RADIUS}, e.g. 'radius: 1'", key="radius")
            return None
        if not 0 <= value <= MAX_RADIUS:
            self.err(radius, f"kernel radius of '{name}' is {radius.shown}, expected 0..{MAX_RADIUS}",
                     "the radius counts cells (Chebyshev distance); 1 means the 3x3 window", key="radius")
            return None
        return int(value)

    def check_densities(self, plate_nodes: dict[str, Node | None], variables: dict[str, Variable],
                        headers: dict[str, dict[str, Any]]) -> dict[str, Plate]:
        plates: dict[str, Plate] = {}
        for name, pnode in plate_nodes.items():
            pm = pnode.value if pnode is not None and pnode.kind == "mapping" else {}
            desc = self.string(pm.get("description"), "plate description")
            inside = None if name == CELL else CELL
            density = None
            dnode = pm.get("density")
            if pnode is not None and name != CELL and dnode is not None:
                density = self.density(name, dnode, variables, headers, pnode.pos_of("density"))
            plates[name] = Plate(name, desc, inside, density)
        return plates

    def density(self, plate: str, node: Node, variables: dict[str, Variable],
                headers: dict[str, dict[str, Any]], at: tuple[int, int]) -> Density | None:
        m = self.mapping(node, f"the density of plate '{plate}'",
                         "write e.g. 'density: {probability: 0.01}'")
        if m is None:
            return None
        self.keys(node, _DENSITY_KEYS, f"the density of plate '{plate}'", required=("probability",), at=at)
        given = self.string(m.get("given"), "given") or None
        if given is not None:
            known = list(headers)
            if given not in known and given in self.declared:
                return None  # declared, but rejected (reported already)
            if given not in known:
                self.err(m["given"], f"the density of plate '{plate}' is given the unknown variable '{given}'",
                         _suggest(given, known) or "name a variable of the cell plate", key="given")
                return None
            if headers[given]["plate"] != CELL:
                self.err(m["given"], f"the density of plate '{plate}' must be given a cell variable, "
                                     f"'{given}' is on plate '{headers[given]['plate']}'",
                         "the density of instances in a cell may depend on a variable of that cell only",
                         key="given")
                return None
            if headers[given]["role"] == "observable" and not any(
                    given == q for h in headers.values() for q, _ in h["parents"]):
                self.err(m["given"], f"the density of plate '{plate}' is given '{given}', a reading (an observable "
                         "without children): readings are taken by sensors, they are not part of the ground",
                         "give the density a target or latent variable of the cell plate", key="given")
                return None
            if given not in variables:
                return None  # its own problems were reported
        pnode = m.get("probability")
        if pnode is None:
            return None
        if given is None:
            items = [("", pnode)]
        elif pnode.kind == "mapping":
            states = variables[given].states
            bad, missing = _unknown_and_missing(pnode.value, states)
            for s, hint in bad.items():
                self.err(pnode.pos_of(s), f"unknown state '{s}' of '{given}' in the density of plate '{plate}'",
                         hint or f"the states of '{given}' are: {', '.join(states)}", key=s)
            for s in missing:
                self.err(node.pos_of("probability"), f"the density of plate '{plate}' lacks state '{s}' "
                                                           f"of '{given}'",
                         f"give a probability for each of: {', '.join(states)}", key=s)
            if bad or missing:
                return None
            items = [(s, pnode.value[s]) for s in states]
        else:
            self.err(pnode, f"the density of plate '{plate}' given '{given}' must map each state of "
                            f"'{given}' to a probability, found a {pnode.kind} ({pnode.shown})",
                     f"write e.g. 'probability: {{{', '.join(f'{s}: 0.01' for s in variables[given].states)}}}'",
                     key="probability")
            return None
        values: list[float] = []
        for s, v in items:
            p = _number(v)
            at_state = f" at {given}={s}" if s else ""
            if p is None:
                self.err(v, f"the density of plate '{plate}'{at_state} must be a probability, found a {v.kind} "
                            f"({v.shown})", "write a number between 0 and 1, e.g. 0.01", key="probability")
            elif not (0.0 <= p <= 1.0):
                self.err(v, f"the density of plate '{plate}'{at_state} is {v.shown}, outside [0, 1]",
                         "it is the probability that one sub-cell holds an instance", key="probability")
            else:
                values.append(p)
        if len(values) < len(items):
            return None
        return Density(np.array(values), given)
