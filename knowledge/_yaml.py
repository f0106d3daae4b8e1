"""Safe YAML reading that keeps the position of every node.

PyYAML is used only to *compose* the node graph (never to construct arbitrary objects), so
a ``!!python/...`` tag can never execute anything: any tag outside the YAML core schema is
reported as an error.  Duplicate keys, which PyYAML silently overwrites, are reported too.

Plain scalars are resolved closer to YAML 1.2 than PyYAML's YAML 1.1 default: only
``true``/``false`` are booleans (``yes``, ``no``, ``on`` and ``off`` stay words, as domain
experts mean them), dates stay text and ``=`` is ordinary text; ``<<`` merge keys are refused.  Keys and state names keep the text as
written (``Node.text``), so ``1.50`` and ``0x10`` name states by what the expert typed.
"""

from __future__ import annotations

import re
from dataclasses import dataclass, field
from functools import lru_cache
from pathlib import Path
from typing import Any

import yaml
from yaml.constructor import SafeConstructor

from .errors import Diagnostic, Diagnostics, KnowledgeError

__all__ = ["Node", "read_yaml", "parse_yaml", "MAX_TEXT_CHARS", "MAX_EXPANDED_VALUES"]

#: the largest document read, in characters (the largest bnlearn network written out is far smaller)
MAX_TEXT_CHARS = 20_000_000
#: the most values a document may hold once its aliases ('*name') are expanded
MAX_EXPANDED_VALUES = 1_000_000

_BOOL = "tag:yaml.org,2002:bool"
#: Implicit resolvers of YAML 1.1 that knowledge files do without.
_DROPPED = {"tag:yaml.org,2002:timestamp", "tag:yaml.org,2002:value", "tag:yaml.org,2002:merge", _BOOL}
_TRUE_FALSE = re.compile(r"^(?:true|True|TRUE|false|False|FALSE)$")

_COLLECTION_TAGS = {"tag:yaml.org,2002:map", "tag:yaml.org,2002:seq"}
_CORE_TAGS = {
    "tag:yaml.org,2002:str",
    "tag:yaml.org,2002:int",
    "tag:yaml.org,2002:float",
    "tag:yaml.org,2002:bool",
    "tag:yaml.org,2002:null",
    "tag:yaml.org,2002:map",
    "tag:yaml.org,2002:seq",
}


@dataclass
class Node:
    """A YAML value with its position (1-based line and column).

    ``value`` is a ``dict[str, Node]`` for mappings, a ``list[Node]`` for sequences and a
    plain Python scalar otherwise.  For mappings, ``key_pos[key]`` is the position of the key.
    """

    value: Any
    line: int
    column: int
    key_pos: dict[str, tuple[int, int]] = field(default_factory=dict)
    #: For scalars, the text as written in the file (without quotes); None otherwise.
    text: str | None = None
    #: Where the key holding this value stands (None for the root and list items).
    key_at: tuple[int, int] | None = None
    #: What YAML 1.1 would read as a number but is not written in decimal (``0x1``, ``0o7``,
    #: ``1:00``, ``.inf``, ``.nan``): kept as its text, so a state may be named so, but it is no number.
    nondecimal: bool = False

    @property
    def shown(self) -> str:
        """The value as the expert wrote it, for messages."""
        if self.value is None and not self.text:
            return "nothing written"
        if self.text is not None and not isinstance(self.value, str):
            return self.text
        return repr(self.value)

    @property
    def kind(self) -> str:
        if isinstance(self.value, dict):
            return "mapping"
        if isinstance(self.value, list):
            return "list"
        if self.nondecimal:
            return "number not written in decimal"
        if self.value is None:
            return "null"
        if isinstance(self.value, bool):
            return "boolean"
        if isinstance(self.value, (int, float)):
            return "number"
        return "string"

    def get(self, key: str) -> "Node | None":
        if isinstance(self.value, dict):
            return self.value.get(key)
        return None

    def pos_of(self, key: str) -> tuple[int, int]:
        return self.key_pos.get(key, (self.line, self.column))

    def plain(self, _done: dict[int, Any] | None = None) -> Any:
        """The value without positions (nested dicts, lists and scalars).

        Shared nodes (YAML aliases) stay shared, so a self-referencing alias ends.
        """
        done = {} if _done is None else _done
        if id(self) in done:
            return done[id(self)]
        if isinstance(self.value, dict):
            out: dict[str, Any] = {}
            done[id(self)] = out
            out.update((k, v.plain(done)) for k, v in self.value.items())
            return out
        if isinstance(self.value, list):
            items: list[Any] = []
            done[id(self)] = items
            items.extend(v.plain(done) for v in self.value)
            return items
        return self.value


_SIGNED_DOT_FLOAT = re.compile(r"^[-+]\.[0-9]+(?:[eE][-+]?[0-9]+)?$")
_EXP_FLOAT = re.compile(r"^[-+]?(?:[0-9]+(?:\.[0-9]*)?|\.[0-9]+)[eE][-+]?[0-9]+$")


@lru_cache(maxsize=1)
def _loader() -> type[yaml.SafeLoader]:
    """A safe loader with the scalar resolution of the module docstring."""

    class KnowledgeLoader(yaml.SafeLoader):
        pass

    KnowledgeLoader.yaml_implicit_resolvers = {
        first: [(tag, rx) for tag, rx in resolvers if tag not in _DROPPED]
        for first, resolvers in yaml.SafeLoader.yaml_implicit_resolvers.items()
    }
    KnowledgeLoader.add_implicit_resolver(_BOOL, _TRUE_FALSE, list("tTfF"))
    # YAML 1.2 also reads '1e-3' (no dot) as a number; YAML 1.1 would keep it text
    KnowledgeLoader.add_implicit_resolver("tag:yaml.org,2002:float", _EXP_FLOAT, list("-+0123456789."))
    # and '-.5' (YAML 1.1 reads it as text)
    KnowledgeLoader.add_implicit_resolver("tag:yaml.org,2002:float", _SIGNED_DOT_FLOAT, list("-+"))
    return KnowledgeLoader


class _Builder:
    def __init__(self, diags: Diagnostics) -> None:
        self.diags = diags
        self.constructor = SafeConstructor()
        # Aliases ('*name') share one node: build it once, so that nested aliases cannot
        # blow up exponentially and each problem is reported once.
        self.built: dict[int, Node] = {}

    def build(self, node: yaml.Node) -> Node:
        line, col = node.start_mark.line + 1, node.start_mark.column + 1
        if id(node) in self.built:
            return self.built[id(node)]
        if node.tag not in _CORE_TAGS:
            self.diags.error(
                line, col, f"the tag '{_short_tag(node.tag)}' is not allowed",
                "knowledge files are plain data; remove the tag (nothing tagged is ever executed)",
            )
            return Node(None, line, col)
        if isinstance(node, yaml.MappingNode) and node.tag == "tag:yaml.org,2002:map":
            out = self.mapping(node, line, col)
        elif isinstance(node, yaml.SequenceNode) and node.tag == "tag:yaml.org,2002:seq":
            out = Node([], line, col)
            self.built[id(node)] = out
            out.value.extend(self.build(v) for v in node.value)
        elif isinstance(node, yaml.ScalarNode) and node.tag not in _COLLECTION_TAGS:
            out = self.scalar(node, line, col)
        else:  # a collection tagged as the other kind of collection, or as a scalar
            self.diags.error(line, col, f"a {_kind_of(node)} cannot carry the tag '{_short_tag(node.tag)}'",
                             "remove the tag")
            out = Node(None, line, col)
        self.built[id(node)] = out
        return out

    def mapping(self, node: yaml.MappingNode, line: int, col: int) -> Node:
        out = Node({}, line, col)
        self.built[id(node)] = out
        for key_node, value_node in node.value:
            kl, kc = key_node.start_mark.line + 1, key_node.start_mark.column + 1
            if isinstance(key_node, yaml.ScalarNode) and key_node.style is None and key_node.value == "<<":
                self.diags.error(kl, kc, "merge keys ('<<') are not supported",
                                 "write the entries out in full")
                continue
            if not isinstance(key_node, yaml.ScalarNode):
                self.diags.error(kl, kc, f"a key must be a name, found a {_kind_of(key_node)}",
                                 "write 'name: value'; a key cannot be a list or a mapping")
                continue
            key = self.build(key_node)
            if key.value is None:
                if key.text is not None:  # a tagged key was reported by build()
                    self.diags.error(kl, kc, f"a key must be a name, found an empty (null) key "
                                             f"{key_node.value!r}",
                                     "quote the key if it is a name, e.g. 'null': ...")
                continue
            k = key.text if key.text is not None else str(key.value)
            if k in out.value:
                first = out.key_pos[k][0]
                self.diags.error(
                    kl, kc, f"duplicate key '{k}' (first given on line {first})",
                    "YAML would silently keep only the last one; remove or rename one of them",
                    key=k,
                )
                continue
            child = self.build(value_node)
            if child.key_at is None:
                child.key_at = (kl, kc)
            out.value[k] = child
            out.key_pos[k] = (kl, kc)
        return out

    def scalar(self, node: yaml.ScalarNode, line: int, col: int) -> Node:
        try:
            value = self.constructor.construct_object(node, deep=True)
        except (yaml.YAMLError, ValueError, KeyError, TypeError, OverflowError):
            kind = node.tag.rsplit(":", 1)[-1]
            self.diags.error(line, col, f"cannot read {node.value!r} as {kind}",
                             f"remove the tag '!!{kind}' or fix the value")
            return Node(None, line, col)
        if node.style is None and isinstance(value, (int, float, str)) and not isinstance(value, bool):
            written = node.value.strip()
            if isinstance(value, str) and _OCTAL_1_2.match(written):
                return Node(node.value, line, col, text=node.value, nondecimal=True)
            if not isinstance(value, str) and not _DECIMAL.match(written):
                return Node(node.value, line, col, text=node.value, nondecimal=True)
            if isinstance(value, int) and written.lstrip("+-").isdigit():
                value = int(written, 10)  # '010' is ten (YAML 1.1 would read eight)
        return Node(value, line, col, text=node.value)


#: a number as knowledge files write it: decimal digits, an optional fraction and exponent
_DECIMAL = re.compile(r"^[-+]?(?:[0-9]+(?:\.[0-9]*)?|\.[0-9]+)(?:[eE][-+]?[0-9]+)?$")
#: YAML 1.2's octal, which YAML 1.1 reads as text
_OCTAL_1_2 = re.compile(r"^[-+]?0o[0-7]+$")
#: the hint for a number not written in decimal
NONDECIMAL_HINT = ("numbers are written in decimal only (no 0x, 0o, 0b, no sexagesimal 1:00, no .inf or "
                   ".nan); quote the value if it is a name")


def _short_tag(tag: str) -> str:
    prefix = "tag:yaml.org,2002:"
    return "!!" + tag[len(prefix):] if tag.startswith(prefix) else tag


def _kind_of(node: yaml.Node) -> str:
    if isinstance(node, yaml.MappingNode):
        return "mapping"
    if isinstance(node, yaml.SequenceNode):
        return "list"
    return "scalar"


def parse_yaml(text: str, path: str = "<string>") -> Node:
    """Parse YAML text into a :class:`Node` tree; raise :class:`KnowledgeError` on failure."""
    diags = Diagnostics(path)
    if len(text) > MAX_TEXT_CHARS:
        raise KnowledgeError(Diagnostic(path, 0, 0, f"the file holds {len(text):,} characters, more than the "
                                                    f"{MAX_TEXT_CHARS:,} a knowledge file may hold",
                                        "split the domain, or check that this is the file you meant"))
    if not text.strip():
        raise KnowledgeError(Diagnostic(path, 0, 0, "the file is empty, expected a knowledge file",
                                        _START_HINT))
    if all(not ln.strip() or ln.lstrip().startswith("#") for ln in text.splitlines()):
        raise KnowledgeError(Diagnostic(path, 0, 0, "the file holds only comments, expected a "
                                                    "knowledge file", _START_HINT))
    try:
        nodes = list(yaml.compose_all(text, Loader=_loader()))
    except yaml.MarkedYAMLError as exc:
        raise KnowledgeError(_syntax_error(exc, path)) from None
    except yaml.YAMLError as exc:  # reader errors (e.g. control characters) carry no mark
        raise KnowledgeError(Diagnostic(path, 0, 0, f"not valid YAML: {exc}",
                                        "remove the control characters from the file")) from None
    except RecursionError:
        raise KnowledgeError(Diagnostic(path, 0, 0, _TOO_DEEP)) from None
    nodes = [n for n in nodes if n is not None]
    if nodes:
        _check_expansion(nodes[0], path)
    if not nodes:
        raise KnowledgeError(Diagnostic(path, 0, 0, "the file holds no data, expected a knowledge file",
                                        _START_HINT))
    if len(nodes) > 1:
        n = nodes[1]
        raise KnowledgeError(Diagnostic(path, n.start_mark.line + 1, 1,
                                        f"the file holds {len(nodes)} YAML documents, expected one",
                                        "keep one document per file (remove the '---' and what follows)"))
    try:
        root = _Builder(diags).build(nodes[0])
    except RecursionError:
        raise KnowledgeError(Diagnostic(path, 0, 0, _TOO_DEEP)) from None
    diags.raise_if_errors()
    return root


def _check_expansion(root: yaml.Node, path: str) -> None:
    """Refuse a document whose aliases expand to more than :data:`MAX_EXPANDED_VALUES` values.

    The sizes are counted once per shared node (linear in the document, not in its expansion);
    a node that refers to itself counts once.
    """
    sizes: dict[int, int] = {}
    active: set[int] = set()
    # iterative post-order walk: the document may be nested deeply
    stack: list[tuple[yaml.Node, bool]] = [(root, False)]
    while stack:
        node, done = stack.pop()
        key = id(node)
        if key in sizes and not done:
            continue
        children: list[yaml.Node] = []
        if isinstance(node, yaml.MappingNode):
            children = [n for kv in node.value for n in kv]
        elif isinstance(node, yaml.SequenceNode):
            children = list(node.value)
        if not done:
            if key in active:  # a self-reference, met again on the way down
                continue
            active.add(key)
            stack.append((node, True))
            stack.extend((c, False) for c in children if id(c) not in sizes and id(c) not in active)
            continue
        active.discard(key)
        total = 1 + sum(sizes.get(id(c), 1) for c in children)
        sizes[key] = total
        if total > MAX_EXPANDED_VALUES:
            mark = node.start_mark
            raise KnowledgeError(Diagnostic(
                path, mark.line + 1, mark.column + 1,
                f"the aliases ('*name') here expand to more than {MAX_EXPANDED_VALUES:,} values",
                "write the values out, or nest fewer aliases (a knowledge file never needs this many)"))


def _syntax_error(exc: yaml.MarkedYAMLError, path: str) -> Diagnostic:
    """A YAML syntax error in plain words, at the place PyYAML noticed it."""
    mark = exc.problem_mark or exc.context_mark
    line, col = (mark.line + 1, mark.column + 1) if mark else (0, 0)
    problem = exc.problem or "syntax error"
    opened = exc.context_mark.line + 1 if exc.context_mark is not None else 0
    detail = f"{problem} {exc.context}" if exc.context else problem
    if "'\\t'" in problem or "\t" in problem:
        what, hint = "a tab character", "YAML indents with spaces only; replace the tabs by spaces"
    elif problem.startswith("expected <block end>") or "could not find expected ':'" in problem:
        what, hint = "this line does not line up with the lines above", \
            "check the indentation: keys of one mapping start in the same column"
    elif "flow sequence" in (exc.context or "") or "flow mapping" in (exc.context or ""):
        bracket = "[" if "sequence" in (exc.context or "") else "{"
        what = f"the '{bracket}' opened on line {opened} is not closed" if opened else "a bracket is not closed"
        hint = "close every '[' with ']' and every '{' with '}'"
    elif "quoted scalar" in (exc.context or ""):
        what = f"the quote opened on line {opened} is not closed" if opened else "a quote is not closed"
        hint = "close every quote on the line where it opens"
    elif "mapping values are not allowed" in problem:
        what, hint = "a ':' where no key can start", "quote a value that holds ': ', or check the indentation"
    else:
        what, hint = "", "check the indentation (spaces, not tabs), that brackets and quotes are closed and " \
                         "that every ': ' inside a value is quoted"
    message = f"not valid YAML: {what} ({detail})" if what else f"not valid YAML: {detail}"
    return Diagnostic(path, line, col, message, hint)


_START_HINT = "a knowledge file starts with 'geoplan: 1', then 'domain:' and 'variables:' (docs/format.md)"
_TOO_DEEP = "the file is nested too deeply to be a knowledge file"


def read_yaml(path: str | Path) -> Node:
    """Read a YAML file into a :class:`Node` tree with clear one-line errors."""
    p = Path(path)
    if not p.exists():
        raise KnowledgeError(Diagnostic(str(p), 0, 0, "no such file or folder",
                                        "check the path (relative paths start from the current folder)"))
    if p.is_dir():
        raise KnowledgeError(Diagnostic(str(p), 0, 0, "is a folder, expected a YAML file",
                                        "name the knowledge file inside the folder"))
    try:
        size = p.stat().st_size
    except OSError:
        size = 0
    if size > 4 * MAX_TEXT_CHARS:  # do not read it at all (UTF-8 holds at most 4 bytes a character)
        raise KnowledgeError(Diagnostic(str(p), 0, 0, f"the file holds {size:,} bytes, more than a knowledge "
                                                      f"file may hold ({MAX_TEXT_CHARS:,} characters)",
                                        "split the domain, or check that this is the file you meant"))
    try:
        text = p.read_text(encoding="utf-8")
    except UnicodeDecodeError as exc:
        raise KnowledgeError(Diagnostic(str(p), 0, 0, f"not a UTF-8 text file ({exc.reason})",
                                        "save the file as UTF-8 text")) from None
    except OSError as exc:
        raise KnowledgeError(Diagnostic(str(p), 0, 0, f"cannot read the file: {exc.strerror}",
                                        "check that the file is readable")) from None
    return parse_yaml(text, str(p))
