"""Reading network files (BIF, XMLBIF, Hugin NET through pgmpy; UAI by its own small reader)."""

from __future__ import annotations

import gzip
import io
import math
import re
import zlib
from functools import lru_cache
from pathlib import Path
from typing import TYPE_CHECKING, Callable

import numpy as np

from ..errors import KnowledgeError
from ._common import NETWORK_SUFFIXES, _FORMAT_NAMES, _FORMAT_OF_SUFFIX, _fail, _one_line

if TYPE_CHECKING:  # pragma: no cover
    from pgmpy.models import DiscreteBayesianNetwork


def _format_of(path: Path) -> str:
    suffixes = [s.lower() for s in path.suffixes]
    if suffixes and suffixes[-1] == ".gz":
        suffixes = suffixes[:-1]
    suffix = suffixes[-1] if suffixes else ""
    if suffix not in _FORMAT_OF_SUFFIX:
        raise _fail(path, f"unknown network format '{suffix or path.name}' "
                          f"(expected {', '.join(sorted(NETWORK_SUFFIXES))}, optionally gzipped)")
    return _FORMAT_OF_SUFFIX[suffix]


def _read_bytes(path: Path) -> bytes:
    if not path.exists():
        raise _fail(path, "no such file")
    if path.is_dir():
        raise _fail(path, "is a folder, expected a network file")
    try:
        data = path.read_bytes()
    except OSError as exc:
        raise _fail(path, f"cannot read the file: {exc.strerror}") from None
    if data[:2] == b"\x1f\x8b":
        try:
            data = gzip.decompress(data)
        except (OSError, EOFError, zlib.error) as exc:
            raise _fail(path, f"not a valid gzip file ({_one_line(exc)})") from None
    elif path.suffix.lower() == ".gz":
        raise _fail(path, "not a gzip file, though its name ends in .gz")
    if not data.strip():
        raise _fail(path, "the file is empty")
    return data


def _decode(data: bytes) -> str:
    # Old network files are often Latin-1; Latin-1 decodes any byte sequence.
    try:
        return data.decode("utf-8-sig")
    except UnicodeDecodeError:
        return data.decode("latin-1")


def read_network(path: str | Path) -> "DiscreteBayesianNetwork":
    """Read a network file (``.bif``, ``.xmlbif``/``.xml``, ``.net``, ``.uai``; optionally gzipped).

    The network is checked with pgmpy's ``check_model()``.

    Raises
    ------
    KnowledgeError
        With one line naming the file, if it is missing, unreadable or not a valid network.
    """
    p = Path(path)
    fmt = _format_of(p)
    data = _read_bytes(p)
    try:
        net = _parse_bif(data, str(p)) if fmt == "bif" else _PARSERS[fmt](data)
    except KnowledgeError:
        raise
    except Exception as exc:  # pgmpy's parsers raise anything from IndexError to pyparsing errors
        raise _fail(p, f"not a readable {_FORMAT_NAMES[fmt]} file ({_one_line(exc)})") from None
    if len(net) == 0:
        raise _fail(p, f"no variables found; is this a {_FORMAT_NAMES[fmt]} file?")
    try:
        net.check_model()
    except Exception as exc:
        raise _fail(p, f"not a valid Bayesian network: {_one_line(exc)}") from None
    return net


def _parse_bif(data: bytes, path: str = "") -> "DiscreteBayesianNetwork":
    text = _decode(data)
    _check_bif(text, path)
    return _bif_reader_class()(string=text).get_model()


_BIF_VARIABLE = re.compile(r"\bvariable\s+([^\s{]+)\s*\{")
_BIF_TYPE = re.compile(r"type\s+discrete\s*\[\s*(\d+)\s*\]\s*\{([^}]*)\}\s*;")
_BIF_PROBABILITY = re.compile(r"\bprobability\s*\(\s*([^|)]+?)\s*(?:\|\s*([^)]*?))?\s*\)\s*\{")
_BIF_NUMBER = re.compile(r"[-+]?(?:\d+\.?\d*|\.\d+)(?:[eE][-+]?\d+)?")


def _check_bif(text: str, path: str) -> None:
    """The structure pgmpy's BIF grammar needs, checked first so that a mistake gets its line.

    Braces balanced; each ``variable`` block with its ``type discrete [ N ] { ... };`` and N
    states; each ``probability`` block naming declared variables with as many numbers as its
    table needs.  What passes is then read by pgmpy.
    """
    from ..errors import Diagnostic

    def fail(pos: int, message: str, hint: str) -> KnowledgeError:
        line = text.count("\n", 0, pos) + 1
        col = pos - (text.rfind("\n", 0, pos) + 1) + 1
        return KnowledgeError(Diagnostic(str(path), line, col, f"{message}; {hint}"))

    opened: list[int] = []
    blocks: list[tuple[int, int]] = []  # (start, end) of the top-level blocks
    for i, ch in enumerate(text):
        if ch == "{":
            opened.append(i)
        elif ch == "}":
            if not opened:
                raise fail(i, "a '}' closes no block", "remove it, or add the '{' it closes")
            start = opened.pop()
            if not opened:
                blocks.append((start, i))
    if opened:
        raise fail(opened[0], "this block is not closed (the file ends first)",
                   "close it with '}'; the file may be cut short")
    body_of = {start: text[start + 1:end] for start, end in blocks}
    cards: dict[str, int] = {}
    for m in _BIF_VARIABLE.finditer(text):
        body = body_of.get(m.end() - 1)
        if body is None:
            continue
        t = _BIF_TYPE.search(body)
        if t is None:
            raise fail(m.start(), f"variable '{m.group(1)}' has no 'type discrete [ N ] {{ ... }};' line",
                       "declare its states, e.g. 'type discrete [ 2 ] { low, high };'")
        states = [x.strip() for x in t.group(2).split(",") if x.strip()]
        if len(states) != int(t.group(1)):
            raise fail(m.start(), f"variable '{m.group(1)}' declares {t.group(1)} states but lists "
                                  f"{len(states)}", "make the count in [ ] match the states listed")
        cards[m.group(1)] = len(states)
    for m in _BIF_PROBABILITY.finditer(text):
        body = body_of.get(m.end() - 1)
        names = [m.group(1).strip(), *(x.strip() for x in (m.group(2) or "").split(",") if x.strip())]
        unknown = [n for n in names if n not in cards]
        if unknown:
            raise fail(m.start(), f"the probability block names '{unknown[0]}', which no variable block declares",
                       "declare it with a 'variable' block, or fix the name")
        if body is None or "table" not in body:
            continue
        values = _BIF_NUMBER.findall(body.split("table", 1)[1])
        need = math.prod(cards[n] for n in names)
        if len(values) != need:
            raise fail(m.start(), f"the table of '{names[0]}' holds {len(values)} number(s), expected {need} "
                                  f"({' x '.join(str(cards[n]) for n in names)} states)",
                       "give one probability per combination of the states")


@lru_cache(maxsize=1)
def _bif_reader_class() -> type:
    from pgmpy.readwrite import BIFReader

    grammars: dict[str, object] = {}

    # pgmpy ships no type information: its classes are Any, which --strict will not subclass
    class _BIFReader(BIFReader):  # type: ignore[misc, unused-ignore]
        """pgmpy's BIFReader, building its grammar once.

        pgmpy 1.1 builds it (from pyparsing's Unicode character classes) for every file,
        which costs most of a second even for a five-node network.
        """

        def get_variable_grammar(self) -> object:
            if "variable" not in grammars:
                grammars["variable"] = super().get_variable_grammar()
            return grammars["variable"]

        def get_probability_grammar(self) -> object:
            if "probability" not in grammars:
                grammars["probability"] = super().get_probability_grammar()
            return grammars["probability"]

    return _BIFReader


def _parse_xmlbif(data: bytes) -> "DiscreteBayesianNetwork":
    from pgmpy.readwrite import XMLBIFReader

    # bytes, so that the XML declaration decides the encoding
    return XMLBIFReader(path=io.BytesIO(data)).get_model()


def _parse_net(data: bytes) -> "DiscreteBayesianNetwork":
    # Hugin comments run from '%' to the end of the line; pgmpy knows only // and /* */
    text = re.sub(r'("(?:[^"\\]|\\.)*")|%[^\n]*', lambda m: m.group(1) or "", _decode(data))
    return _net_reader_class()(string=text).get_model()


@lru_cache(maxsize=1)
def _net_reader_class() -> type:
    from pgmpy.readwrite import NETReader

    node_re = re.compile(r"^[ \t]*(?:discrete[ \t]+)?node[ \t]+([A-Za-z0-9_\-]+)", re.MULTILINE)
    states_re = re.compile(r"\bstates\s*=\s*\(([^)]*)\)\s*;")

    # pgmpy ships no type information: its classes are Any, which --strict will not subclass
    class _NETReader(NETReader):  # type: ignore[misc, unused-ignore]
        """pgmpy's NETReader, finding nodes and their states in one pass.

        pgmpy 1.1 re-scans the whole file for every node (quadratic: minutes for a few
        hundred nodes) and also takes ``node NAME`` inside a potential's parent list (a parent
        whose name ends in "node") for a declaration.
        """

        def _blocks(self) -> list[tuple[str, str]]:
            found = list(node_re.finditer(self.network))
            ends = [m.start() for m in found[1:]] + [len(self.network)]
            return [(m.group(1), self.network[m.end():end]) for m, end in zip(found, ends)]

        def get_variables(self) -> list[str]:
            return [name for name, _ in self._blocks()]

        def get_states(self) -> dict[str, list[str]]:
            out = {}
            for name, body in self._blocks():
                m = states_re.search(body)
                if m is None:
                    raise ValueError(f"node {name} declares no states")
                raw = m.group(1)
                quoted = re.findall(r'"([^"]*)"', raw)
                out[name] = quoted if quoted else raw.replace(",", " ").split()
            return out

    return _NETReader


def _parse_uai(data: bytes) -> "DiscreteBayesianNetwork":
    """Read a UAI file by the UAI 2008 specification.

    pgmpy 1.1's UAIReader takes the parents of a table in an arbitrary order (a set's),
    expects the child to vary slowest (the specification lets it vary fastest), cannot read
    numbers in exponent notation, and re-parses the whole file once per table; hence this
    reader.  Variables are named ``var_0, var_1, ...`` and states ``s0, s1, ...``.
    """
    from pgmpy.factors.discrete import TabularCPD
    from pgmpy.models import DiscreteBayesianNetwork

    lines = (line.split("#", 1)[0] for line in _decode(data).splitlines())
    tokens = [t for line in lines if line.split()[:1] != ["c"] for t in line.split()]
    pos = 0

    def take(n: int = 1) -> list[str]:
        nonlocal pos
        if pos + n > len(tokens):
            raise ValueError("the file ends early")
        pos += n
        return tokens[pos - n:pos]

    kind = take()[0].upper()
    if kind != "BAYES":
        raise ValueError(f"a '{kind}' file is not a Bayesian network (expected BAYES)")
    n = int(take()[0])
    cards = [int(t) for t in take(n)]
    if any(k < 1 for k in cards):
        raise ValueError("a variable has no states")
    scopes = [[int(t) for t in take(int(take()[0]))] for _ in range(int(take()[0]))]
    names = [f"var_{i}" for i in range(n)]
    net = DiscreteBayesianNetwork()
    net.add_nodes_from(names)
    cpds = []
    for scope in scopes:
        if not scope or any(not 0 <= i < n for i in scope):
            raise ValueError(f"a table's scope {scope} names unknown variables")
        count = int(take()[0])
        shape = [cards[i] for i in scope]
        if count != math.prod(shape):
            raise ValueError(f"the table of var_{scope[-1]} has {count} entries, expected {math.prod(shape)}")
        values = np.array([float(t) for t in take(count)]).reshape(shape)
        child, parents = scope[-1], scope[:-1]
        net.add_edges_from((names[p], names[child]) for p in parents)
        # the last variable of the scope (the child) varies fastest
        table = np.moveaxis(values, -1, 0).reshape(cards[child], -1)
        state_names = {names[i]: [f"s{k}" for k in range(cards[i])] for i in scope}
        cpds.append(TabularCPD(names[child], cards[child], table,
                               evidence=[names[p] for p in parents] or None,
                               evidence_card=[cards[p] for p in parents] or None,
                               state_names=state_names))
    if pos != len(tokens):
        raise ValueError(f"{len(tokens) - pos} unexpected values after the last table")
    net.add_cpds(*cpds)
    return net


_PARSERS: dict[str, Callable[[bytes], "DiscreteBayesianNetwork"]] = {
    "bif": _parse_bif, "xmlbif": _parse_xmlbif, "net": _parse_net, "uai": _parse_uai,
}
