"""The structure pass: version, domain, plates, states, variable headers, sensors, parents,
cycles, and what the engines can run."""

from __future__ import annotations

from typing import Any, cast

import numpy as np

from .._yaml import Node
from ..language import CELL, ROLES, Domain, KnowledgeModel, Sensor
from ._common import CheckerBase, FORMAT_VERSION, _DOMAIN_KEYS, _PLATE_KEYS, _READING_KEYS, _REQUIRED_HINTS, _SENSOR_KEYS, _VAR_KEYS, _scalar_text, _suggest, _topological_order

class StructureChecks(CheckerBase):
    """Everything about the shape of the file before any table is read."""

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
        for name, pnode, pm in self.entries(node, m, "plate", _PLATE_KEYS):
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
        from ..limits import MAX_CLUSTER, MAX_TABLE

        var = model.variables

        def at(name: str, key: str) -> Node | tuple[int, int]:
            vm = headers[name]["node"].value if isinstance(headers[name]["node"].value, dict) else {}
            return cast("Node | tuple[int, int]", vm[key] if key in vm else headers[name]["name_pos"])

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
        for name, vnode, vm in self.entries(node, m, "variable", _VAR_KEYS,
                                            "give its 'states' and its 'prior' or 'cpt'", required=("states",)):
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
        for sname, snode, sm in self.entries(node, m, "sensor", _SENSOR_KEYS, _REQUIRED_HINTS["readings"],
                                             required=("readings",)):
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
