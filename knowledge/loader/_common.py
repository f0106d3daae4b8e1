"""What the loader's passes share: limits, key lists, small helpers and the checker base
(diagnostics and the typed readers of YAML nodes)."""

from __future__ import annotations

import difflib
import math
from typing import Iterable, Iterator, cast


from .._yaml import NONDECIMAL_HINT, Node
from ..errors import Diagnostics
from ..names import NAME_RE, STATE_RE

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


class CheckerBase:
    """Collects diagnostics; reads names, strings and mappings from YAML nodes."""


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
        return cast("dict[str, Node]", node.value)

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

    def entries(self, section: Node, m: dict[str, Node], what: str, allowed: Iterable[str], hint: str = "",
                required: Iterable[str] = ()) -> Iterator[tuple[str, Node, dict[str, Node]]]:
        """The entries of the section mapping ``m`` (read from ``section``) named validly and
        written as mappings, as ``(name, node, mapping)``, each after its unknown and missing
        keys are reported (a missing one at its name); ``what`` names one entry ("plate")."""
        for name, sub in m.items():
            if not self.name(section.pos_of(name), name, f"{what} name"):
                continue
            sm = self.mapping(sub, f"{what} '{name}'", hint)
            if sm is None:
                continue
            self.keys(sub, allowed, f"{what} '{name}'", required=required, at=section.pos_of(name))
            yield name, sub, sm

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
