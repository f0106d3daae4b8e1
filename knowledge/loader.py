"""Load and validate knowledge files.

``load(path)`` reads a knowledge file (or a domain-pack folder holding ``knowledge.yaml``),
checks everything it can in one pass and returns a :class:`~knowledge.language.KnowledgeModel`.
All problems are collected and raised together as one :class:`~knowledge.errors.KnowledgeError`,
each rendered ``path:line:column: error: message`` with a hint.
"""

from __future__ import annotations

import difflib
import itertools
import math
from pathlib import Path
from typing import Any, Iterable

import numpy as np

from ._yaml import NONDECIMAL_HINT, Node, parse_yaml, read_yaml
from .errors import Diagnostic, Diagnostics, KnowledgeError
from .language import CELL, ROLES, Density, Domain, Kernel, KnowledgeModel, Plate, Sensor, Variable
from .names import NAME_RE, STATE_RE

__all__ = ["load", "loads", "validate", "resolve_path", "SUM_TOLERANCE", "MAX_RADIUS"]

#: How far a distribution may sum away from 1.
SUM_TOLERANCE = 1e-6
#: Largest kernel radius accepted (cells).
#: the smallest kernel sigma, in cells (smaller spreads underflow: use radius 0)
MIN_SIGMA = 1e-3
MAX_RADIUS = 10
FORMAT_VERSION = 1

_TOP_KEYS = ("geoplan", "domain", "plates", "variables", "sensors")
_DOMAIN_KEYS = ("name", "version", "description", "authors", "references")
_PLATE_KEYS = ("description", "inside", "density")
_DENSITY_KEYS = ("given", "probability")
_VAR_KEYS = ("description", "role", "plate", "states", "parents", "prior", "cpt", "kernel")
_KERNEL_KEYS = ("parent", "type", "sigma", "radius")
_SENSOR_KEYS = ("description", "readings")
_READING_KEYS = ("measures", "description", "states", "cpt")


def resolve_path(path: str | Path) -> Path:
    """The knowledge file of ``path``: the file itself, ``knowledge.yaml`` in a folder, or that of
    the domain pack ``path`` names (:mod:`knowledge.packs`)."""
    from .packs import resolve_source_path

    p = resolve_source_path(path)
    if p.is_dir():
        for name in ("knowledge.yaml", "knowledge.yml"):
            if (p / name).is_file():
                return p / name
        raise KnowledgeError(Diagnostic(
            str(p), 0, 0, "the folder holds no knowledge.yaml (a domain pack needs one)",
            "name the knowledge file itself, or add knowledge.yaml to the folder"))
    return p


def load(path: str | Path) -> KnowledgeModel:
    """Load and validate a knowledge file, a domain-pack folder or a pack by name (``"mars"``).

    Raises
    ------
    KnowledgeError
        With every problem found, each naming file, line, column and key.
    """
    p = resolve_path(path)
    root = read_yaml(p)
    return _Checker(str(p)).run(root)


def loads(text: str, path: str = "<string>") -> KnowledgeModel:
    """Load a knowledge model from YAML text."""
    return _Checker(path).run(parse_yaml(text, path))


def validate(path: str | Path) -> list[Any]:
    """Validate a file; return its diagnostics (errors and warnings), never raise for bad input."""
    try:
        p = resolve_path(path)
        checker = _Checker(str(p))
        checker.run(read_yaml(p))
        return list(checker.diags.items)
    except KnowledgeError as exc:
        return exc.diagnostics + exc.warnings


def _suggest(word: str, choices: Iterable[str]) -> str:
    close = difflib.get_close_matches(word, list(choices), n=1, cutoff=0.6)
    return f"did you mean '{close[0]}'?" if close else ""


def _fmt(x: float) -> str:
    return f"{x:.10g}"


def _number(node: Node) -> float | None:
    """The value of a number node as a float (+-inf when too large), None for anything else."""
    if node.kind != "number":
        return None
    try:
        return float(node.value)
    except OverflowError:
        return math.inf if node.value > 0 else -math.inf


def _topological_order(nodes: list[str], edges: list[tuple[str, str]]) -> list[str] | None:
    """The nodes parents first, generation by generation (networkx's order); None if there is a cycle.

    Written out so that reading a knowledge file needs no networkx (``geoplan validate`` starts fast).
    """
    children: dict[str, list[str]] = {n: [] for n in nodes}
    indegree = dict.fromkeys(nodes, 0)
    for u, v in edges:
        children[u].append(v)
        indegree[v] += 1
    generation = [n for n in nodes if indegree[n] == 0]
    order: list[str] = []
    while generation:
        order.extend(generation)
        following = []
        for n in generation:
            for c in children[n]:
                indegree[c] -= 1
                if indegree[c] == 0:
                    following.append(c)
        generation = following
    return order if len(order) == len(nodes) else None


def _count(n: int, word: str, plural: str = "") -> str:
    return f"{n} {word if n == 1 else plural or word + 's'}"


def _unknown_and_missing(given: Iterable[str], states: tuple[str, ...]) -> tuple[dict[str, str], list[str]]:
    """Keys that are not states (with a hint each) and states that no key names.

    A misspelt key is reported once, with its suggestion: the state it most likely means is
    not reported missing as well.
    """
    given = list(given)
    missing = [s for s in states if s not in given]
    unknown: dict[str, str] = {}
    meant: set[str] = set()
    for key in given:
        if key in states:
            continue
        close = difflib.get_close_matches(key, missing, n=1, cutoff=0.6)
        if close and close[0] not in meant:
            meant.add(close[0])
            unknown[key] = f"did you mean '{close[0]}'?"
        else:
            unknown[key] = _suggest(key, states)
    return unknown, [s for s in missing if s not in meant]


def _scalar_text(node: Node) -> str:
    """A scalar as the expert wrote it: state names may be words, numbers or true/false."""
    return node.text if node.text is not None else str(node.value)


#: How to fill in a required key that is missing, by key.
_REQUIRED_HINTS = {
    "geoplan": "add 'geoplan: 1' (the format version) at the top of the file",
    "domain": "add e.g. 'domain: {name: my_domain, version: \"1.0\"}'",
    "variables": "add 'variables:' with at least one variable",
    "name": "add e.g. 'name: my_domain' (letters, digits, -, _)",
    "version": "add e.g. 'version: \"1.0\"'",
    "states": "add e.g. 'states: [low, high]' (at least two states)",
    "readings": "add 'readings:' with the observable variables the sensor produces",
    "measures": "add 'measures: VARIABLE', the variable the reading measures",
    "cpt": "add the sensor model, keyed by the measured variable's states",
    "parent": "add 'parent: NAME', the parent whose influence spreads between cells",
    "sigma": "add e.g. 'sigma: 1.0' (the spread in cells)",
    "radius": "add e.g. 'radius: 1' (1 is the 3x3 window)",
    "probability": "add e.g. 'probability: 0.01' (P(a sub-cell holds an instance))",
}


class _Checker:
    def __init__(self, path: str) -> None:
        self.path = path
        self.diags = Diagnostics(path)
        #: Whether 'variables' is a mapping, and every name declared there (valid or not):
        #: references to a declared but rejected variable are not reported a second time.
        self.have_variables = False
        self.declared: set[str] = set()

    # -- helpers -------------------------------------------------------------------------
    def err(self, node: Node | tuple[int, int], message: str, hint: str = "", key: str = "") -> None:
        line, col = (node.line, node.column) if isinstance(node, Node) else node
        if isinstance(node, Node) and node.nondecimal:
            hint = NONDECIMAL_HINT
        self.diags.error(line, col, message, hint, key)

    def mapping(self, node: Node | None, what: str, hint: str = "") -> dict[str, Node] | None:
        if node is None:
            return None
        if node.kind == "null":
            self.err(node, f"{what} is empty, expected a mapping (key: value lines)", hint, key=what)
            return None
        if node.kind != "mapping":
            found = f"a {node.kind}" + (f" ({node.shown})" if node.kind in ("number", "string", "boolean") else "")
            self.err(node, f"{what} must be a mapping (key: value lines), found {found}", hint, key=what)
            return None
        return node.value

    def keys(self, node: Node, allowed: Iterable[str], where: str, required: Iterable[str] = (),
             at: tuple[int, int] | None = None) -> None:
        """Report unknown keys of ``node`` and missing ``required`` ones (at ``at`` if given)."""
        allowed = list(allowed)
        for k in node.value:
            if k not in allowed:
                hint = _suggest(k, allowed) or f"allowed keys: {', '.join(allowed)}"
                self.err(node.pos_of(k), f"unknown key '{k}' in {where}", hint, key=k)
        for k in required:
            if k not in node.value:
                self.err(at or node, f"{where} lacks the required key '{k}'",
                         _REQUIRED_HINTS.get(k, ""), key=k)

    def string(self, node: Node | None, what: str, default: str = "") -> str:
        if node is None:
            return default
        if node.kind != "string":
            self.err(node, f"{what} must be text, found a {node.kind} ({node.shown})",
                     "quote the value" if node.kind in ("number", "boolean") else "write a single word or sentence",
                     key=what)
            return default
        return str(node.value)

    def name(self, node: Node | tuple[int, int], text: str, what: str) -> bool:
        if not NAME_RE.match(text):
            self.err(node, f"{what} '{text}' is not a valid name",
                     "use letters, digits, '_', '.', '-', starting with a letter or '_'", key=text)
            return False
        if what != "domain name" and text.endswith(".count"):
            self.err(node, f"{what} '{text}' ends in '.count', which names the density count of a plate "
                           f"(e.g. '{text}[2,3]' is the count of plate '{text[:-len('.count')]}' in cell (2, 3))",
                     f"rename it, e.g. '{text[:-len('.count')]}_count'", key=text)
            return False
        return True

    def state_name(self, node: Node | tuple[int, int], text: str, owner: str) -> bool:
        if not STATE_RE.match(text):
            self.err(node, f"state '{text}' of '{owner}' is not a valid state name",
                     "a state name may be any text (quote it if YAML would read it otherwise) but not be empty, "
                     "start or end with spaces, or hold line breaks, tabs or other control characters",
                     key=text)
            return False
        return True

    def string_list(self, node: Node | None, what: str) -> list[tuple[str, Node]]:
        if node is None:
            return []
        if node.kind == "string":
            return [(node.value, node)]
        if node.kind != "list":
            self.err(node, f"{what} must be a list, found a {node.kind}",
                     "write a list in brackets, e.g. '[A, B]'", key=what)
            return []
        out = []
        for item in node.value:
            if item.kind != "string":
                self.err(item, f"each entry of {what} must be text, found a {item.kind} ({item.shown})",
                         "write names, one per entry" if item.kind in ("list", "mapping", "null") else "quote it",
                         key=what)
            else:
                out.append((item.value, item))
        return out

    # -- the passes ----------------------------------------------------------------------
    def run(self, root: Node) -> KnowledgeModel:
        top = self.mapping(root, "the file", "a knowledge file is a mapping starting with 'geoplan: 1'")
        if top is None:
            self.diags.raise_if_errors()
        self.keys(root, _TOP_KEYS, "the file", required=("geoplan", "domain", "variables"))
        self.check_version(root.get("geoplan"))
        domain = self.check_domain(root.get("domain"))
        plate_nodes = self.check_plates(root.get("plates"))
        headers = self.check_variable_headers(root.get("variables"), plate_nodes)
        sensors = self.check_sensors(root.get("sensors"), headers)
        self.check_structure(headers)
        variables = self.check_tables(headers)
        plates = self.check_densities(plate_nodes, variables, headers)
        missing = [n for n in self.order if n not in variables]
        if missing and not self.diags.has_errors:  # pragma: no cover - a checker bug, never the file's
            self.err(root, f"internal error: no table was built for {', '.join(missing)}")
        self.diags.raise_if_errors()
        order = self.order
        model = KnowledgeModel(domain, {n: variables[n] for n in order}, plates, sensors, self.path)
        self.check_engine(model, headers, plate_nodes)
        self.diags.raise_if_errors()
        if not model.targets:
            self.diags.warning(root.line, root.column, "no variable has role 'target'",
                               "missions and metrics need at least one target variable")
        return model

    def check_version(self, node: Node | None) -> None:
        if node is None:
            return
        if node.kind == "number" and node.value == FORMAT_VERSION:
            return
        if node.kind == "number":
            found = f"unsupported format version {node.shown}, expected {FORMAT_VERSION}"
        else:
            found = f"the format version must be the number {FORMAT_VERSION}, found a {node.kind} ({node.shown})"
        self.err(node, found,
                 f"write 'geoplan: {FORMAT_VERSION}' (this geoplan reads format version {FORMAT_VERSION})",
                 key="geoplan")

    def check_domain(self, node: Node | None) -> Domain:
        m = self.mapping(node, "domain", _REQUIRED_HINTS["domain"])
        if m is None or node is None:
            return Domain("unnamed", "0")
        self.keys(node, _DOMAIN_KEYS, "domain", required=("name", "version"))
        name = self.string(m.get("name"), "domain name", "unnamed")
        if m.get("name") is not None and name != "unnamed":
            self.name(m["name"], name, "domain name")
        version_node = m.get("version")
        version = "0"
        if version_node is not None:
            if version_node.kind in ("string", "number"):
                version = str(version_node.value)
            else:
                self.err(version_node, f"domain version must be text, found a {version_node.kind}",
                         "write e.g. 'version: \"1.0\"'", key="version")
        return Domain(
            name, version, self.string(m.get("description"), "domain description"),
            tuple(s for s, _ in self.string_list(m.get("authors"), "authors")),
            tuple(s for s, _ in self.string_list(m.get("references"), "references")),
        )

    def check_plates(self, node: Node | None) -> dict[str, Node | None]:
        plates: dict[str, Node | None] = {CELL: None}
        m = self.mapping(node, "plates")
        if m is None or node is None:
            return plates
        for name, pnode in m.items():
            if not self.name(node.pos_of(name), name, "plate name"):
                continue
            pm = self.mapping(pnode, f"plate '{name}'")
            if pm is None:
                continue
            self.keys(pnode, _PLATE_KEYS, f"plate '{name}'")
            inside = pm.get("inside")
            if name == CELL:
                if inside is not None:
                    self.err(inside, "the cell plate is the location grid and is inside nothing",
                             "remove 'inside' from the cell plate", key="inside")
                if pm.get("density") is not None:
                    self.err(pm["density"], "the cell plate cannot have a density",
                             "densities belong to instance plates", key="density")
                plates[CELL] = pnode
                continue
            if inside is None:
                self.err(pnode, f"instance plate '{name}' lacks the key 'inside'",
                         "write 'inside: cell'", key="inside")
            elif inside.kind != "string":
                self.err(inside, f"'inside' of plate '{name}' must be a plate name, found a {inside.kind} "
                                 f"({inside.shown})", "write 'inside: cell'", key="inside")
            elif inside.value != CELL:
                if inside.value in m:
                    self.err(inside, f"plate '{name}' is inside instance plate '{inside.value}'",
                             "instance plates can only be inside 'cell' in format version 1",
                             key="inside")
                else:
                    self.err(inside, f"plate '{name}' is inside the unknown plate '{inside.value}'",
                             _suggest(inside.value, [CELL, *m]) or "write 'inside: cell'", key="inside")
            plates[name] = pnode
        return plates

    def check_states(self, node: Node | None, owner: str) -> tuple[tuple[str, ...], dict[str, str]] | None:
        if node is None:
            return None
        states: list[str] = []
        descriptions: dict[str, str] = {}
        bad = False  # every invalid state is reported, then the variable is given up
        if node.kind == "mapping":
            for s, d in node.value.items():
                states.append(s)
                if d.kind == "string":
                    descriptions[s] = d.value
                elif d.kind != "null":
                    self.err(d, f"the description of state '{s}' of '{owner}' must be text, "
                                f"found a {d.kind}", key=s)
                if not self.state_name(node.pos_of(s), s, owner):
                    bad = True
        elif node.kind == "list":
            seen: dict[str, Node] = {}
            for item in node.value:
                if item.kind not in ("string", "number", "boolean", "number not written in decimal"):
                    self.err(item, f"a state of '{owner}' must be a name, found a {item.kind}",
                             "write the states as a list of names, e.g. '[low, high]'", key="states")
                    bad = True
                    continue
                s = _scalar_text(item)
                if s in seen:
                    self.err(item, f"state '{s}' of '{owner}' is listed twice (first on line {seen[s].line})",
                             "state names of one variable must be distinct", key=s)
                    bad = True
                    continue
                if not self.state_name(item, s, owner):
                    bad = True
                seen[s] = item
                states.append(s)
        else:
            self.err(node, f"the states of '{owner}' must be a list of names, found a {node.kind} "
                           f"({node.shown})",
                     "write e.g. 'states: [low, medium, high]'", key="states")
            return None
        if bad:
            return None
        if len(states) < 2:
            self.err(node, f"'{owner}' has {len(states)} state(s), expected at least 2",
                     "a variable with a single state carries no information; add the other states",
                     key="states")
            return None
        return tuple(states), descriptions

    def check_engine(self, model: KnowledgeModel, headers: dict[str, dict[str, Any]],
                     plate_nodes: dict[str, Node | None]) -> None:
        """What the belief engine cannot run is an error here, never at mission time
        (docs/model.md section 3: cells and instances are solved as exact clusters)."""
        from .limits import MAX_CLUSTER, MAX_TABLE

        var = model.variables

        def at(name: str, key: str) -> Node | tuple[int, int]:
            vm = headers[name]["node"].value if isinstance(headers[name]["node"].value, dict) else {}
            return vm[key] if key in vm else headers[name]["name_pos"]

        def channel(n: str) -> bool:
            return var[n].role == "observable" and not model.children[n]

        for n, v in var.items():
            if v.role == "target" and v.plate != CELL:
                self.err(at(n, "role"), f"the target '{n}' lives on plate '{v.plate}'; targets live on the cell "
                         "plate (one copy per location cell)", f"make '{n}' latent, or move it to the cell plate",
                         key="role")
        cell_vars = [n for n, v in var.items() if v.plate == CELL and not channel(n)]
        kc = int(np.prod([var[n].card for n in cell_vars])) if cell_vars else 1
        if kc > MAX_CLUSTER and model.targets:  # a network without targets is for queries, not missions
            last = cell_vars[-1]
            self.err(headers[last]["name_pos"], f"the latent variables of one cell ({', '.join(cell_vars)}) have "
                     f"{kc} joint states; the engine solves each cell exactly and allows at most {MAX_CLUSTER}",
                     "use fewer states or fewer latent cell variables", key=last)
        for plate in model.instance_plates:
            inside = model.plates[plate].inside
            if inside not in (None, CELL):
                pnode = plate_nodes.get(plate)
                where = pnode.pos_of("inside") if pnode is not None and hasattr(pnode, "pos_of") else (0, 0)
                self.err(where, f"plate '{plate}' lies inside '{inside}'; instance plates lie inside 'cell'",
                         "write 'inside: cell'", key="inside")
            ivars = [n for n in model.on_plate(plate) if not channel(n)]
            ki = int(np.prod([var[n].card for n in ivars])) if ivars else 1
            kerns = [n for n in ivars if (kv := var[n].kernel) is not None and kv.radius > 0]
            if ki > MAX_CLUSTER and ivars and model.targets:
                self.err(headers[ivars[-1]]["name_pos"], f"the latent variables of one '{plate}' "
                         f"({', '.join(ivars)}) have {ki} joint states; the engine allows at most {MAX_CLUSTER}",
                         "use fewer states or fewer variables on the plate", key=ivars[-1])
            for extra in kerns[1:]:
                self.err(at(extra, "kernel"), f"plate '{plate}' already has a kernel (on '{kerns[0]}'); the engine "
                         "allows one kernel per instance plate", f"remove the kernel of '{extra}'", key="kernel")
            kp = var[var[kerns[0]].kernel.parent].card if kerns else 1  # type: ignore[union-attr]
            if kc * kp * ki > MAX_TABLE and ivars and model.targets and kc <= MAX_CLUSTER and ki <= MAX_CLUSTER:
                self.err(headers[ivars[-1]]["name_pos"], f"plate '{plate}' needs a link table of {kc * kp * ki} "
                         f"entries (cell joint {kc} x kernel parent {kp} x instance joint {ki}); the engine allows "
                         f"{MAX_TABLE}", "use fewer states or fewer variables", key=ivars[-1])
            for n in model.on_plate(plate):
                if not channel(n):
                    continue
                cellp = [q for q in var[n].parents if var[q].plate == CELL]
                if cellp:
                    pos = at(n, "parents")
                    line, col = (pos.line, pos.column) if isinstance(pos, Node) else (int(pos[0]), int(pos[1]))
                    self.diags.warning(line, col, f"the observable '{n}' of plate '{plate}' depends on the cell "
                                       f"variable(s) {', '.join(cellp)}, so the engine keeps it inside each instance: "
                                       "a second reading of the same instance multiplies in as evidence on the same "
                                       "copy", f"add a latent variable on plate '{plate}' between them if '{n}' is "
                                       "read repeatedly", key="parents")
                elif (kern := var[n].kernel) is not None and kern.radius > 0:
                    self.err(at(n, "kernel"), f"the reading '{n}' of plate '{plate}' has a kernel; readings of an "
                             "instance cannot have one", "put the kernel on a latent variable of the plate",
                             key="kernel")

    def check_variable_headers(self, node: Node | None, plates: dict[str, Node | None]) -> dict[str, dict[str, Any]]:
        headers: dict[str, dict[str, Any]] = {}
        m = self.mapping(node, "variables", _REQUIRED_HINTS["variables"])
        self.have_variables = m is not None
        if m is None or node is None:
            return headers
        self.declared = set(m)
        if not m:
            self.err(node, "'variables' is empty", "declare at least one variable", key="variables")
        for name, vnode in m.items():
            if not self.name(node.pos_of(name), name, "variable name"):
                continue
            vm = self.mapping(vnode, f"variable '{name}'", "give its 'states' and its 'prior' or 'cpt'")
            if vm is None:
                continue
            self.keys(vnode, _VAR_KEYS, f"variable '{name}'", required=("states",), at=node.pos_of(name))
            role = self.string(vm.get("role"), "role", "latent")
            if role not in ROLES:
                self.err(vm["role"], f"unknown role '{role}' of '{name}', expected one of {', '.join(ROLES)}",
                         _suggest(role, ROLES), key="role")
                role = "latent"
            plate = self.string(vm.get("plate"), "plate", CELL)
            bad_plate = plate not in plates
            if bad_plate:
                self.err(vm["plate"], f"variable '{name}' is on the unknown plate '{plate}'",
                         _suggest(plate, plates) or f"declare '{plate}' under 'plates:' or use 'cell'",
                         key="plate")
                plate = CELL
            checked = self.check_states(vm.get("states"), name)
            n_errors = len(self.diags.items)
            parents = self.string_list(vm.get("parents"), f"the parents of '{name}'")
            headers[name] = dict(node=vnode, role=role, plate=plate,
                                 states=checked[0] if checked else None,
                                 desc=checked[1] if checked else {}, parents=parents,
                                 sensor=None, name_pos=node.pos_of(name), bad_plate=bad_plate,
                                 broken=len(self.diags.items) > n_errors)
        return headers

    def check_sensors(self, node: Node | None, headers: dict[str, dict[str, Any]]) -> dict[str, Sensor]:
        sensors: dict[str, Sensor] = {}
        m = self.mapping(node, "sensors")
        if m is None or node is None:
            return sensors
        for sname, snode in m.items():
            if not self.name(node.pos_of(sname), sname, "sensor name"):
                continue
            sm = self.mapping(snode, f"sensor '{sname}'", _REQUIRED_HINTS["readings"])
            if sm is None:
                continue
            self.keys(snode, _SENSOR_KEYS, f"sensor '{sname}'", required=("readings",), at=node.pos_of(sname))
            rnode = sm.get("readings")
            rm = self.mapping(rnode, f"the readings of sensor '{sname}'", "map each reading name to its "
                                                                            "'measures' and 'cpt'")
            names: list[str] = []
            if rm is None or rnode is None:
                continue
            if not rm:
                self.err(rnode, f"sensor '{sname}' has no readings", _REQUIRED_HINTS["readings"], key="readings")
            for rname, r in rm.items():
                pos = rnode.pos_of(rname)
                if not self.name(pos, rname, "reading name"):
                    continue
                if rname in headers:
                    other = headers[rname]
                    what = (f"another reading of sensor '{other['sensor']}'" if other["sensor"]
                            else "a variable")
                    self.err(pos, f"reading '{rname}' has the name of {what} (line {other['name_pos'][0]})",
                             "readings are variables too; give it its own name", key=rname)
                    continue
                rmap = self.mapping(r, f"reading '{rname}'", "give its 'measures' and its 'cpt'")
                if rmap is None:
                    continue
                self.keys(r, _READING_KEYS, f"reading '{rname}'", required=("measures", "cpt"), at=pos)
                measures = self.string(rmap.get("measures"), "measures")
                checked = self.check_states(rmap.get("states"), rname) if "states" in rmap else None
                states = checked[0] if checked else None
                plate, bad_plate = CELL, False
                if measures:
                    if measures not in headers:
                        if self.have_variables and measures not in self.declared:
                            self.err(rmap["measures"], f"reading '{rname}' measures the unknown variable '{measures}'",
                                     _suggest(measures, headers) or f"declare '{measures}' under 'variables:'",
                                     key="measures")
                        measures = ""
                    else:
                        plate, bad_plate = headers[measures]["plate"], headers[measures]["bad_plate"]
                        if states is None and "states" not in rmap:
                            states = headers[measures]["states"]
                headers[rname] = dict(node=r, role="observable", plate=plate, states=states,
                                      desc=checked[1] if checked else {},
                                      parents=[(measures, rmap["measures"])] if measures else [],
                                      sensor=sname, name_pos=pos, bad_plate=bad_plate,
                                      broken=not measures)
                names.append(rname)
            sensors[sname] = Sensor(sname, tuple(names), self.string(sm.get("description"), "description"))
        return sensors

    def check_structure(self, headers: dict[str, dict[str, Any]]) -> None:
        edges: list[tuple[str, str]] = []
        for name, h in headers.items():
            h["declared"] = [p for p, _ in h["parents"]]
            kept = []
            seen: set[str] = set()
            for parent, pnode in h["parents"]:
                if self.check_parent(name, h, parent, pnode, headers, seen):
                    kept.append((parent, pnode))
                    edges.append((parent, name))
                else:
                    h["broken"] = True  # its table cannot be checked against the parents
                seen.add(parent)
            h["parents"] = kept
        order = _topological_order(list(headers), edges)
        if order is None:  # a cycle: networkx finds and reports it (only then is it imported)
            import networkx as nx

            g = nx.DiGraph()
            g.add_nodes_from(headers)
            g.add_edges_from(edges)
            self.check_cycles(g, headers)
            order = list(nx.topological_sort(g))
        self.order: list[str] = order

    def check_parent(self, name: str, h: dict[str, Any], parent: str, pnode: Node,
                     headers: dict[str, dict[str, Any]], seen: set[str]) -> bool:
        """Whether ``parent`` is a valid parent of ``name`` (report why not)."""
        if parent == name:
            self.err(pnode, f"'{name}' is its own parent", "remove it from 'parents'", key=parent)
            return False
        if parent not in headers:
            if parent in self.declared:
                return False  # declared, but rejected (reported already)
            self.err(pnode, f"unknown parent '{parent}' of '{name}'",
                     _suggest(parent, headers) or f"declare '{parent}' under 'variables:'", key=parent)
            return False
        if parent in seen:
            self.err(pnode, f"parent '{parent}' of '{name}' is listed twice",
                     "list each parent once", key=parent)
            return False
        if h.get("bad_plate") or headers[parent].get("bad_plate"):
            return True  # the unknown plate was reported already
        pp, cp = headers[parent]["plate"], h["plate"]
        if pp != CELL and pp != cp:
            where = "a cell variable" if cp == CELL else f"a variable on plate '{cp}'"
            self.err(pnode, f"'{name}' is {where} but its parent '{parent}' is on plate '{pp}'",
                     "a variable may have parents on its own plate and on 'cell' only", key=parent)
            return False
        return True

    def check_cycles(self, g: Any, headers: dict[str, dict[str, Any]]) -> None:
        """Report one cycle per strongly connected group of variables, then break them all."""
        import networkx as nx

        line_of = {n: headers[n]["name_pos"] for n in g}
        groups = [c for c in nx.strongly_connected_components(g) if len(c) > 1]
        for group in sorted(groups, key=lambda c: min(line_of[n] for n in c)):
            first = min(group, key=lambda n: line_of[n])
            sub = g.subgraph(group)
            back = min((nx.shortest_path(sub, c, first) for c in sub.successors(first)), key=len)
            names = [first, *back]
            links = ", ".join(f"'{u}' is a parent of '{v}'" for u, v in zip(names, names[1:]))
            self.err(headers[first]["name_pos"], "the parents form a cycle: " + " -> ".join(names),
                     f"a Bayesian network is acyclic ({links}); remove one of these links", key=first)
        while True:  # break every cycle (all were reported above)
            try:
                u, v = nx.find_cycle(g)[0]
            except nx.NetworkXNoCycle:
                break
            g.remove_edge(u, v)

    # -- tables --------------------------------------------------------------------------
    def distribution(self, node: Node, states: tuple[str, ...], owner: str, context: str,
                     at: tuple[int, int] | None = None) -> np.ndarray | None:
        """One distribution over ``states``: a mapping state -> p or a list in state order.

        Problems about the whole distribution are reported at ``at`` (the key holding it).
        """
        label = f"{owner}" + (f" given {context}" if context else "")
        where = at or (node.line, node.column)
        if node.kind == "mapping":
            unknown, missing = _unknown_and_missing(node.value, states)
            for s, hint in unknown.items():
                self.err(node.pos_of(s), f"unknown state '{s}' of '{owner}' in the distribution of {label}",
                         hint or f"the states of '{owner}' are: {', '.join(states)}", key=s)
            for s in missing:
                self.err(where, f"the distribution of {label} lacks state '{s}'",
                         f"give a probability for each of: {', '.join(states)}", key=s)
            if unknown or missing:
                return None
            items = [(s, node.value[s]) for s in states]
        elif node.kind == "list":
            if len(node.value) != len(states):
                self.err(node, f"the distribution of {label} has {_count(len(node.value), 'entry', 'entries')}, "
                               f"expected {len(states)} (one per state: {', '.join(states)})",
                         "give one probability per state, in the order of 'states'")
                return None
            items = list(zip(states, node.value))
        else:
            self.err(node, f"the distribution of {label} must be a mapping state: probability "
                           f"or a list, found a {node.kind} ({node.shown})",
                     f"write e.g. '{{{', '.join(f'{s}: ...' for s in states)}}}'")
            return None
        values = []
        for s, v in items:
            p = _number(v)
            if p is None:
                self.err(v, f"P({owner}={s}) of {label} must be a number, found a {v.kind} ({v.shown})",
                         "write a probability between 0 and 1, e.g. 0.25", key=s)
            elif not math.isfinite(p) or p < 0.0 or p > 1.0:
                self.err(v, f"P({owner}={s}) of {label} is {_fmt(p)}, outside [0, 1]",
                         "a probability lies between 0 and 1", key=s)
            else:
                values.append(p)
        if len(values) < len(items):
            return None
        total = math.fsum(values)
        if abs(total - 1.0) > SUM_TOLERANCE:
            self.err(where, f"the distribution of {label} sums to {_fmt(total)}, expected 1 "
                            f"(within {SUM_TOLERANCE:g})",
                     "adjust the probabilities so that they sum to 1")
            return None
        return np.array(values)

    def table(self, name: str, h: dict[str, Any], variables_states: dict[str, tuple[str, ...]]) -> np.ndarray | None:
        vnode: Node = h["node"]
        states: tuple[str, ...] = h["states"]
        parents = [p for p, _ in h["parents"]]
        vm = vnode.value
        prior = vm.get("prior") if h["sensor"] is None else None  # readings: flagged as unknown key
        cpt = vm.get("cpt")
        if not parents:
            if cpt is not None:
                self.err(vnode.pos_of("cpt"), f"'{name}' has no parents, so it takes a 'prior', not a 'cpt'",
                         "rename 'cpt' to 'prior' (or add its 'parents')" if prior is None
                         else "remove the 'cpt' (or add its 'parents')", key="cpt")
                return None
            if prior is None:
                self.err(h["name_pos"], f"'{name}' has no parents and lacks its 'prior'",
                         f"add e.g. 'prior: {{{', '.join(f'{s}: ...' for s in states)}}}'", key="prior")
                return None
            return self.distribution(prior, states, name, "", vnode.pos_of("prior"))
        if prior is not None:
            self.err(vnode.pos_of("prior"), f"'{name}' has parents ({', '.join(parents)}), so it takes a 'cpt', "
                                            f"not a 'prior'",
                     "rename 'prior' to 'cpt' keyed by the parents' states" if cpt is None
                     else "remove the 'prior' (or the 'parents')", key="prior")
            return None
        if cpt is None:
            if h["sensor"] is not None:
                return None  # reported as a missing key of the reading
            self.err(h["name_pos"], f"'{name}' lacks its 'cpt' (P({name} | {', '.join(parents)}))",
                     f"add 'cpt:' keyed by the states of '{parents[0]}' "
                     f"({', '.join(variables_states[parents[0]])})", key="cpt")
            return None
        pstates = [variables_states[p] for p in parents]
        shape = (len(states), *[len(s) for s in pstates])
        out = np.zeros(shape)
        if cpt.kind == "list":
            return self.array_table(cpt, name, states, parents, pstates, out)
        if cpt.kind != "mapping":
            self.err(cpt, f"the cpt of '{name}' must be a mapping keyed by the states of "
                          f"'{parents[0]}' or a list of rows, found a {cpt.kind} ({cpt.shown})",
                     f"write e.g. 'cpt: {{{pstates[0][0]}: ..., {pstates[0][1]}: ...}}'", key="cpt")
            return None
        ok = self.keyed(cpt, name, states, parents, pstates, 0, (), out, vnode.pos_of("cpt"))
        return out if ok else None

    def array_table(self, cpt: Node, name: str, states: tuple[str, ...], parents: list[str],
                    pstates: list[tuple[str, ...]], out: np.ndarray) -> np.ndarray | None:
        """The array form: one row per parent configuration, the last parent varying fastest."""
        n_rows = int(np.prod(out.shape[1:]))
        if len(cpt.value) != n_rows:
            sizes = f" ({' x '.join(str(len(s)) for s in pstates)})" if len(pstates) > 1 else ""
            self.err(cpt, f"the array form of the cpt of '{name}' has {_count(len(cpt.value), 'row')}, "
                          f"expected {n_rows}{sizes}: one per configuration of {', '.join(parents)}, "
                          f"the last parent varying fastest",
                     "add or remove rows, or use the keyed form", key="cpt")
            return None
        ok = True
        for row, config in zip(cpt.value, itertools.product(*[range(len(s)) for s in pstates])):
            ctx = ", ".join(f"{p}={pstates[i][j]}" for i, (p, j) in enumerate(zip(parents, config)))
            d = self.distribution(row, states, name, ctx)
            if d is None:
                ok = False
            else:
                index: tuple[slice | int, ...] = (slice(None), *config)
                out[index] = d
        return out if ok else None

    def keyed(self, node: Node, name: str, states: tuple[str, ...], parents: list[str],
              pstates: list[tuple[str, ...]], depth: int, config: tuple[int, ...], out: np.ndarray,
              at: tuple[int, int]) -> bool:
        """The keyed form below ``config``: a mapping keyed by the states of ``parents[depth]``."""
        parent, pst = parents[depth], pstates[depth]
        ok = True
        done = ", ".join(f"{p}={pstates[i][j]}" for i, (p, j) in enumerate(zip(parents, config)))
        unknown, missing = _unknown_and_missing(node.value, pst)
        for key, hint in unknown.items():
            extra = f" (extra parent configuration {done + ', ' if done else ''}{parent}={key})"
            self.err(node.pos_of(key), f"unknown state '{key}' of parent '{parent}' in the cpt of '{name}'{extra}",
                     hint or f"the states of '{parent}' are: {', '.join(pst)}", key=key)
            ok = False
        for j, s in enumerate(pst):
            ctx = f"{done + ', ' if done else ''}{parent}={s}"
            child = node.value.get(s)
            if child is None and s not in missing:
                ok = False  # a misspelt key stands for it (reported above)
                continue
            if child is None:
                rest = parents[depth + 1:]
                self.err(at, f"the cpt of '{name}' lacks the parent configuration {ctx}"
                             + (f" (and every {', '.join(rest)} below it)" if rest else ""),
                         f"add an entry '{s}:'", key=s)
                ok = False
                continue
            if depth + 1 == len(parents):
                d = self.distribution(child, states, name, ctx, node.pos_of(s))
                if d is None:
                    ok = False
                else:
                    index: tuple[slice | int, ...] = (slice(None), *config, j)
                    out[index] = d
            elif child.kind != "mapping":
                self.err(child, f"the cpt of '{name}' at {ctx} must be a mapping keyed by the states of "
                                f"'{parents[depth + 1]}', found a {child.kind}",
                         f"the keyed form nests one level per parent ({', '.join(parents)})", key=s)
                ok = False
            else:
                ok = self.keyed(child, name, states, parents, pstates, depth + 1, (*config, j), out,
                                node.pos_of(s)) and ok
        return ok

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

    def check_tables(self, headers: dict[str, dict[str, Any]]) -> dict[str, Variable]:
        out: dict[str, Variable] = {}
        states = {n: h["states"] for n, h in headers.items() if h["states"] is not None}
        for name, h in headers.items():
            kernel = self.kernel(name, h, headers)
            if h["states"] is None or h["broken"] or any(p not in states for p, _ in h["parents"]):
                continue  # the reason was reported; the table cannot be checked
            table = self.table(name, h, states)
            if table is None:
                continue
            vm = h["node"].value
            out[name] = Variable(
                name=name, states=h["states"], table=table,
                parents=tuple(p for p, _ in h["parents"]), role=h["role"], plate=h["plate"],
                description=self.string(vm.get("description"), "description"),
                state_descriptions=h["desc"], kernel=kernel, sensor=h["sensor"],
            )
        return out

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
