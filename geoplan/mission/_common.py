"""What the checkers of geoplan's files share: diagnostics and typed readers of YAML nodes.

:class:`CheckerBase` collects every problem of one file (each naming its line, column and
key, with a hint) and reads mappings, numbers and text from the nodes of
:mod:`knowledge._yaml`.  The mission checker (:mod:`geoplan.mission.checker`) and the
experiment checkers (:mod:`geoplan.experiments.spec_file`) build on it.
"""

from __future__ import annotations

import difflib
import math
from typing import Iterable, cast

from knowledge._yaml import Node
from knowledge.errors import Diagnostics

__all__ = ["CheckerBase"]


class CheckerBase:
    """The diagnostics of one file and the readers of its nodes."""

    def __init__(self, path: str) -> None:
        self.path = path
        self.d = Diagnostics(path)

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
        return cast("dict[str, Node]", node.value)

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
