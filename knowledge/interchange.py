"""Exchange knowledge models with other Bayesian-network tools.

Reading goes through pgmpy's readers (BIF, XMLBIF, Hugin NET; UAI has its own small reader,
see below) and :func:`from_pgmpy`; writing goes through pgmpy's writers, with the fixes
listed in ``docs/format.md`` (section "Interchange"):

==========  =====================  ==========================================================
format      suffixes               notes
==========  =====================  ==========================================================
``bif``     ``.bif``               states kept; exact numbers
``xmlbif``  ``.xmlbif``, ``.xml``  states kept verbatim (pgmpy's writer would rewrite them)
``net``     ``.net``               Hugin; full precision (pgmpy's writer rounds to 8 decimals)
``uai``     ``.uai``               no names or states; tables in the order of the UAI spec
==========  =====================  ==========================================================

Every reader accepts gzipped files (``.gz`` after the suffix, or gzip content).

>>> import knowledge
>>> from knowledge.interchange import to_yaml
>>> model = knowledge.loads(to_yaml(knowledge.loads('''
... geoplan: 1
... domain: {name: demo, version: "1"}
... variables:
...   A: {states: ["yes", "no"], prior: [0.1, 0.9]}
... ''')))
>>> model.variables["A"].states
('yes', 'no')
>>> safe_state(">=7.5")
'>=7.5'
>>> portable_name("R[2,3,#0]"), tiled_name("R__r2_c3_i0")
('R__r2_c3_i0', 'R[2,3,#0]')
"""

from __future__ import annotations

import gzip
import io
import itertools
import json
import logging
import math
import re
import zlib
from functools import lru_cache
from pathlib import Path
from typing import TYPE_CHECKING, Callable, Iterable

import networkx as nx
import numpy as np
import yaml

from .errors import KnowledgeError
from .language import CELL, Domain, KnowledgeModel, Plate, Variable
from .loader import _NAME, _STATE, SUM_TOLERANCE
from .names import node_name, parse_node_name

if TYPE_CHECKING:  # pragma: no cover
    from pgmpy.factors.discrete import TabularCPD
    from pgmpy.models import DiscreteBayesianNetwork

__all__ = [
    "NETWORK_SUFFIXES", "FORMATS", "KEYED_MAX_ROWS", "KEYED_MAX_STATES", "RENORMALISE_TOLERANCE",
    "read_network", "from_pgmpy", "import_network", "to_yaml",
    "to_pgmpy_template", "export_network",
    "safe_name", "safe_state", "portable_name", "tiled_name", "uai_variable_order",
]

log = logging.getLogger(__name__)

#: File suffixes of the network formats that can be imported (before an optional ``.gz``).
NETWORK_SUFFIXES: frozenset[str] = frozenset({".bif", ".xmlbif", ".xml", ".net", ".uai"})
#: Formats :func:`export_network` writes.
FORMATS = ("bif", "xmlbif", "uai", "net")
#: :func:`to_yaml` writes a CPT in the keyed form when it has at most this many parent
#: configurations and the variable at most :data:`KEYED_MAX_STATES` states; otherwise
#: in the array form, one row per line with the configuration in a comment.
KEYED_MAX_ROWS = 16
#: See :data:`KEYED_MAX_ROWS`; also the largest prior written as a mapping.
KEYED_MAX_STATES = 8
#: Imported distributions that sum to 1 within this (pgmpy's own tolerance) but not within
#: the knowledge format's 1e-6 are renormalised, with a warning; beyond it, import fails.
RENORMALISE_TOLERANCE = 0.01

_FORMAT_OF_SUFFIX = {".bif": "bif", ".xmlbif": "xmlbif", ".xml": "xmlbif", ".net": "net", ".uai": "uai"}
_FORMAT_NAMES = {"bif": "BIF", "xmlbif": "XMLBIF", "net": "Hugin NET", "uai": "UAI"}
_PORTABLE = re.compile(r"^(?P<var>.+)__r(?P<r>\d+)_c(?P<c>\d+)(?:_i(?P<i>\d+))?(?:_k(?P<k>\d+))?$")


# -- names -------------------------------------------------------------------------------
def safe_name(text: str) -> str:
    """A valid knowledge name for ``text``: each other character becomes ``_``.

    A name that does not start with a letter or ``_`` gets a leading ``_``.

    >>> safe_name("Heart rate"), safe_name("2nd"), safe_name("ok.name-1")
    ('Heart_rate', '_2nd', 'ok.name-1')
    """
    name = re.sub(r"[^A-Za-z0-9_.\-]", "_", text.strip())
    if not name or not (name[0].isascii() and (name[0].isalpha() or name[0] == "_")):
        name = "_" + name
    return name


def safe_state(text: str) -> str:
    """A valid knowledge state name for ``text``: the text itself, but for its control characters.

    Spaces at the ends are dropped; line breaks, tabs and other control characters become
    spaces.  Every other state name (``>=7.5``, ``[0,5)``) is kept exactly, so that networks
    survive a round trip through the knowledge language.

    >>> safe_state(">=7.5"), safe_state("[0,5)"), safe_state(" low "), safe_state("a\\nb")
    ('>=7.5', '[0,5)', 'low', 'a b')
    """
    state = re.sub(r"[\x00-\x1f\x7f]", " ", text).strip()
    return state or "_"


def portable_name(name: str) -> str:
    """The name of a tiled node in exported files: ``L[2,3]`` -> ``L__r2_c3``.

    Instances add ``_iI`` and repeated readings ``_kK``: ``Z[2,3,#0]@1`` ->
    ``Z__r2_c3_i0_k1``.  Names without a cell are returned unchanged.
    :func:`tiled_name` is the inverse.
    """
    parsed = parse_node_name(name)
    if parsed.cell is None:
        return name
    out = f"{parsed.variable}__r{parsed.cell[0]}_c{parsed.cell[1]}"
    if parsed.instance is not None:
        out += f"_i{parsed.instance}"
    if parsed.reading:
        out += f"_k{parsed.reading}"
    return out


def tiled_name(name: str) -> str:
    """The tiled node name of a portable name (the inverse of :func:`portable_name`).

    Raises
    ------
    ValueError
        If ``name`` is not a portable tiled name.
    """
    m = _PORTABLE.match(name)
    if not m:
        raise ValueError(f"'{name}' is not the portable name of a tiled node (e.g. 'L__r2_c3')")
    inst = int(m["i"]) if m["i"] is not None else None
    return node_name(m["var"], (int(m["r"]), int(m["c"])), inst, int(m["k"] or 0))


# -- reading -----------------------------------------------------------------------------
def _fail(path: str | Path, message: str) -> KnowledgeError:
    return KnowledgeError(message, str(path))


_NUMPY_SCALAR = re.compile(r"\bnp\.(?:float|int|uint|bool|str)_?(?:\d+)?\(([^()]*)\)")


def _one_line(exc: BaseException) -> str:
    """A library's error in one line, numpy scalars shown as numbers (``np.float64(0.5)`` -> ``0.5``).

    >>> _one_line(ValueError("values [np.float64(0.0), np.float64(1.5)]\\n bad"))
    'values [0.0, 1.5] bad'
    """
    text = _NUMPY_SCALAR.sub(r"\1", " ".join(str(exc).split())) or type(exc).__name__
    return text if len(text) <= 160 else text[:157] + "..."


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
    from .errors import Diagnostic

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

    class _BIFReader(BIFReader):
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

    class _NETReader(NETReader):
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


# -- pgmpy -> knowledge ------------------------------------------------------------------
def _renamed(originals: Iterable[str], convert: Callable[[str], str], what: str, source: str) -> dict[str, str]:
    """Map each original to its converted form; raise if two collide."""
    out: dict[str, str] = {}
    seen: dict[str, str] = {}
    for orig in originals:
        new = convert(orig)
        if new in seen:
            raise _fail(source, f"{what} '{seen[new]}' and '{orig}' both become '{new}' as knowledge names; "
                                "rename one of them in the network")
        seen[new] = orig
        out[orig] = new
    return out


def _checked_table(name: str, table: np.ndarray, parents: list[str], pstates: list[tuple[str, ...]],
                   source: str) -> np.ndarray:
    """Check that each column of ``table`` (shape (K, ...)) is a distribution; renormalise small slips."""
    if not np.all(np.isfinite(table)) or np.any(table < 0.0):
        raise _fail(source, f"the table of '{name}' holds a negative or non-finite probability")
    sums = table.sum(axis=0)
    worst = float(np.max(np.abs(sums - 1.0))) if sums.size else 0.0
    if worst <= SUM_TOLERANCE:
        return table
    flat = int(np.argmax(np.abs(sums - 1.0)))
    config = np.unravel_index(flat, sums.shape) if sums.ndim else ()
    where = ", ".join(f"{p}={pstates[i][j]}" for i, (p, j) in enumerate(zip(parents, config)))
    label = f"P({name}" + (f" | {where})" if where else ")")
    if worst > RENORMALISE_TOLERANCE:
        raise _fail(source, f"{label} sums to {float(sums.flat[flat]):.10g}, not 1")
    log.warning("%s: renormalised the table of '%s' (%s summed to %.10g)", source, name, label,
                float(sums.flat[flat]))
    return table / sums


def from_pgmpy(net: "DiscreteBayesianNetwork", name: str = "imported", source: str = "") -> KnowledgeModel:
    """A knowledge model of a pgmpy network: every variable latent, on the cell plate.

    Names that are not valid knowledge names are changed by :func:`safe_name` (variables)
    and :func:`safe_state` (states); the original is kept as the description. States come
    from the CPDs (``str`` of each state name).  Tables keep the CPDs' evidence order:
    ``Variable.table`` has shape (K, K_parent_1, ...).

    Raises
    ------
    KnowledgeError
        If a node has no CPD, a variable has fewer than 2 states, two names collide after
        conversion, or a distribution does not sum to 1 (see :data:`RENORMALISE_TOLERANCE`).
    """
    where = source or name
    nodes = [str(n) for n in net.nodes()]
    cpds: dict[str, TabularCPD] = {}
    for node in net.nodes():
        cpd = net.get_cpds(node)
        if cpd is None:
            raise _fail(where, f"the node '{node}' has no CPD")
        cpds[str(node)] = cpd
    names = _renamed(nodes, safe_name, "the variables", where)
    raw_states = {n: [str(s) for s in cpds[n].state_names[n]] for n in nodes}
    states: dict[str, tuple[str, ...]] = {}
    state_desc: dict[str, dict[str, str]] = {}
    for n in nodes:
        mapping = _renamed(raw_states[n], safe_state, f"the states of '{n}':", where)
        if len(mapping) < 2:
            raise _fail(where, f"'{n}' has {len(mapping)} state(s); knowledge variables need at least 2")
        states[n] = tuple(mapping[s] for s in raw_states[n])
        state_desc[n] = {new: f"'{orig}' in the imported network" for orig, new in mapping.items() if new != orig}
    variables: dict[str, Variable] = {}
    for n in nodes:
        cpd = cpds[n]
        parents = [str(p) for p in cpd.variables[1:]]
        if set(parents) != {str(p) for p in net.predecessors(n)}:
            raise _fail(where, f"the CPD of '{n}' is given {parents}, which are not its parents in the graph")
        for p in parents:
            if [str(s) for s in cpd.state_names[p]] != raw_states[p]:
                raise _fail(where, f"the CPD of '{n}' lists the states of '{p}' differently from '{p}' itself")
        values = np.asarray(cpd.get_values(), dtype=float)
        table = values.reshape(len(states[n]), *[len(states[p]) for p in parents])
        if not parents:
            table = table.reshape(len(states[n]))
        table = _checked_table(n, table, parents, [states[p] for p in parents], where)
        new = names[n]
        variables[new] = Variable(
            name=new, states=states[n], table=table, parents=tuple(names[p] for p in parents),
            description=f"'{n}' in the imported network" if new != n else "",
            state_descriptions=state_desc[n],
        )
    domain = Domain(safe_name(name), "1", f"Imported from {Path(source).name}." if source else "")
    return KnowledgeModel(domain, _topological(variables), {CELL: Plate(CELL)}, {}, source)


def _topological(variables: dict[str, Variable]) -> dict[str, Variable]:
    # the same order as knowledge.loader gives, so that to_yaml -> loads keeps it
    g = nx.DiGraph()
    g.add_nodes_from(variables)
    for v in variables.values():
        g.add_edges_from((p, v.name) for p in v.parents)
    return {n: variables[n] for n in nx.topological_sort(g)}


def import_network(path: str | Path) -> KnowledgeModel:
    """Read a network file and convert it (:func:`read_network` + :func:`from_pgmpy`).

    The domain is named after the file (``alarm.bif.gz`` -> ``alarm``).
    """
    p = Path(path)
    net = read_network(p)
    stem = p.name
    for suffix in reversed(p.suffixes):
        if suffix.lower() in NETWORK_SUFFIXES or suffix.lower() == ".gz":
            stem = stem[: -len(suffix)]
        else:
            break
    return from_pgmpy(net, name=stem or "imported", source=str(p))


# -- knowledge -> YAML -------------------------------------------------------------------
def _num(x: float) -> str:
    """A float as YAML reads it back exactly (``repr`` precision)."""
    value = float(x)
    if not math.isfinite(value):
        raise ValueError(f"cannot write the probability {value}")
    text = repr(value)
    mantissa, e, exponent = text.partition("e")
    if e and "." not in mantissa:  # YAML 1.1 reads '1e-05' as text, '1.0e-05' as a number
        text = f"{mantissa}.0e{exponent}"
    return text


def _quoted(text: str) -> str:
    if text.isprintable():
        return "'" + text.replace("'", "''") + "'"
    return json.dumps(text, ensure_ascii=False)


@lru_cache(maxsize=4096)
def _name(text: str) -> str:
    """A name (variable, state, key) as a YAML scalar, quoted unless it reads back as itself."""
    if _NAME.match(text):
        try:
            if yaml.safe_load(text) == text:
                return text
        except yaml.YAMLError:  # pragma: no cover - names that match _NAME always parse
            pass
    return _quoted(text)


def _text(text: str) -> str:
    """Free text (descriptions, authors) as a YAML scalar after ``key: ``."""
    if text and "\n" not in text and text == text.strip():
        try:
            if yaml.safe_load("k: " + text) == {"k": text}:
                return text
        except yaml.YAMLError:
            pass
    return _quoted(text)


def _dist_map(states: tuple[str, ...], values: np.ndarray) -> str:
    return "{" + ", ".join(f"{_name(s)}: {_num(p)}" for s, p in zip(states, values)) + "}"


def _dist_list(values: np.ndarray) -> str:
    return "[" + ", ".join(_num(p) for p in values) + "]"


def _column(table: np.ndarray, config: tuple[int, ...]) -> np.ndarray:
    """The distribution of a CPT (shape (K, ...)) at one parent configuration."""
    return table.reshape(table.shape[0], -1)[:, int(np.ravel_multi_index(config, table.shape[1:]))]


def _padded(keys: list[str]) -> list[str]:
    width = max(len(k) for k in keys) + 1
    return [f"{k + ':':<{width}}" for k in keys]


def _table_lines(key: str, table: np.ndarray, states: tuple[str, ...], parents: list[str],
                 pstates: list[tuple[str, ...]], indent: str) -> list[str]:
    if not parents:
        body = _dist_map(states, table) if len(states) <= KEYED_MAX_STATES else _dist_list(table)
        return [f"{indent}{key}: {body}"]
    lines = [f"{indent}{key}:"]
    n_rows = math.prod(len(s) for s in pstates)
    if n_rows <= KEYED_MAX_ROWS and len(states) <= KEYED_MAX_STATES:
        _keyed_lines(lines, table, states, pstates, (), indent + "  ")
        return lines
    for config in itertools.product(*[range(len(s)) for s in pstates]):
        where = ", ".join(f"{p}={pstates[i][j]}" for i, (p, j) in enumerate(zip(parents, config)))
        lines.append(f"{indent}  - {_dist_list(_column(table, config))}  # {where}")
    return lines


def _keyed_lines(lines: list[str], table: np.ndarray, states: tuple[str, ...],
                 pstates: list[tuple[str, ...]], config: tuple[int, ...], indent: str) -> None:
    depth = len(config)
    keys = _padded([_name(s) for s in pstates[depth]])
    for j, key in enumerate(keys):
        if depth + 1 == len(pstates):
            lines.append(f"{indent}{key} {_dist_map(states, _column(table, (*config, j)))}")
        else:
            lines.append(f"{indent}{key.rstrip()}")
            _keyed_lines(lines, table, states, pstates, (*config, j), indent + "  ")


def _states_lines(v: Variable, indent: str) -> list[str]:
    if not v.state_descriptions:
        return [f"{indent}states: [{', '.join(_name(s) for s in v.states)}]"]
    lines = [f"{indent}states:"]
    for s in v.states:
        d = v.state_descriptions.get(s)
        lines.append(f"{indent}  {_name(s)}:" + (f" {_text(d)}" if d is not None else ""))
    return lines


def _variable_lines(model: KnowledgeModel, v: Variable, indent: str) -> list[str]:
    lines = [f"{indent}{_name(v.name)}:"]
    ind = indent + "  "
    if v.description:
        lines.append(f"{ind}description: {_text(v.description)}")
    if v.role != "latent":
        lines.append(f"{ind}role: {v.role}")
    if v.plate != CELL:
        lines.append(f"{ind}plate: {_name(v.plate)}")
    lines += _states_lines(v, ind)
    if v.parents:
        lines.append(f"{ind}parents: [{', '.join(_name(p) for p in v.parents)}]")
    if v.kernel is not None:
        k = v.kernel
        lines.append(f"{ind}kernel: {{parent: {_name(k.parent)}, type: {_name(k.type)}, "
                     f"sigma: {_num(k.sigma)}, radius: {int(k.radius)}}}")
    key = "cpt" if v.parents else "prior"
    lines += _table_lines(key, v.table, v.states, list(v.parents),
                          [model.variables[p].states for p in v.parents], ind)
    return lines


def _reading_lines(model: KnowledgeModel, v: Variable, indent: str) -> list[str]:
    measured = model.variables[v.parents[0]]
    lines = [f"{indent}{_name(v.name)}:", f"{indent}  measures: {_name(measured.name)}"]
    if v.description:
        lines.append(f"{indent}  description: {_text(v.description)}")
    if v.states != measured.states or v.state_descriptions:
        lines += _states_lines(v, indent + "  ")
    lines += _table_lines("cpt", v.table, v.states, [measured.name], [measured.states], indent + "  ")
    return lines


def _domain_lines(d: Domain) -> list[str]:
    lines = ["domain:", f"  name: {_name(d.name)}", f"  version: {_text(d.version)}"]
    if d.description:
        lines.append(f"  description: {_text(d.description)}")
    for key, items in (("authors", d.authors), ("references", d.references)):
        if items:
            lines.append(f"  {key}:")
            lines += [f"    - {_text(s)}" for s in items]
    return lines


def _plate_lines(model: KnowledgeModel) -> list[str]:
    plates = list(model.plates.values())
    if not any(p.description or p.is_instance for p in plates):
        return []
    lines = ["plates:"]
    for p in plates:
        if p.name == CELL and not p.description:
            continue
        lines.append(f"  {_name(p.name)}:")
        if p.description:
            lines.append(f"    description: {_text(p.description)}")
        if p.is_instance:
            lines.append(f"    inside: {_name(p.inside or CELL)}")
        if p.density is not None:
            lines.append("    density:")
            if p.density.given is None:
                lines.append(f"      probability: {_num(p.density.probability[0])}")
            else:
                given = model.variables[p.density.given]
                lines.append(f"      given: {_name(given.name)}")
                lines.append(f"      probability: {_dist_map(given.states, p.density.probability)}")
    return lines


def to_yaml(model: KnowledgeModel) -> str:
    """The knowledge file of ``model`` (format version 1, ``docs/format.md``).

    ``knowledge.loads(to_yaml(model))`` gives back the same model: variables in the same
    order, parents, states, roles, plates, kernels, sensors, domain metadata, and every
    probability exactly (numbers are written with ``repr`` precision).  Small CPTs use the
    keyed form, large ones the array form (see :data:`KEYED_MAX_ROWS`).
    """
    lines = ["geoplan: 1", *_domain_lines(model.domain), *_plate_lines(model), "variables:"]
    readings = {r for s in model.sensors.values() for r in s.readings}
    for v in model.variables.values():
        if v.name not in readings:
            lines += _variable_lines(model, v, "  ")
    if model.sensors:
        lines.append("sensors:")
        for s in model.sensors.values():
            lines.append(f"  {_name(s.name)}:")
            if s.description:
                lines.append(f"    description: {_text(s.description)}")
            lines.append("    readings:")
            for r in s.readings:
                lines += _reading_lines(model, model.variables[r], "      ")
    return "\n".join(lines) + "\n"


# -- knowledge -> network files ----------------------------------------------------------
def to_pgmpy_template(model: KnowledgeModel) -> "DiscreteBayesianNetwork":
    """The template network of ``model`` (``model.template_network()``)."""
    return model.template_network()


def uai_variable_order(net: "DiscreteBayesianNetwork") -> list[str]:
    """The node names of ``net`` in the order of a UAI file written from it (``var_0`` first).

    UAI keeps no names; pgmpy's writer orders the variables by their number of states
    (compared as text) and then by name.
    """
    cards = {str(c.variable): str(c.variable_card) for c in net.get_cpds()}
    return [n for n, _ in sorted(cards.items(), key=lambda x: (x[1], x[0]))]


def _renamed_network(net: "DiscreteBayesianNetwork", rename: Callable[[str], str]) -> "DiscreteBayesianNetwork":
    from pgmpy.factors.discrete import TabularCPD
    from pgmpy.models import DiscreteBayesianNetwork

    out = DiscreteBayesianNetwork()
    out.add_nodes_from(rename(n) for n in net.nodes())
    out.add_edges_from((rename(u), rename(v)) for u, v in net.edges())
    cpds = []
    for cpd in net.get_cpds():
        evidence = [rename(e) for e in cpd.variables[1:]]
        cpds.append(TabularCPD(rename(cpd.variable), cpd.variable_card, cpd.get_values(),
                               evidence=evidence or None,
                               evidence_card=list(cpd.cardinality[1:]) or None,
                               state_names={rename(k): list(v) for k, v in cpd.state_names.items()}))
    out.add_cpds(*cpds)
    return out


def _check_exportable(net: "DiscreteBayesianNetwork", fmt: str, path: Path) -> None:
    """Raise if a node or state name cannot be written in ``fmt`` and read back."""
    states = {str(c.variable): [str(s) for s in c.state_names[c.variable]] for c in net.get_cpds()}
    hint = "; export as xmlbif, which holds any name"
    if fmt == "bif":
        bad_name = re.compile(r"[\s,(){}|;\"]|//|/\*|^(table|default)[0-9eE.+\-]")
        bad_state = re.compile(r"[,(){};\"|]|//|/\*|^\s|\s$")
        lower: dict[str, str] = {}
        for n in states:
            if n.lower() in lower:
                raise _fail(path, f"BIF readers take '{lower[n.lower()]}' and '{n}' for the same variable "
                                  f"(names differing only in case){hint}")
            lower[n.lower()] = n
    elif fmt == "net":
        bad_name = re.compile(r"[^A-Za-z0-9_\-]")
        bad_state = re.compile(r"[\s(),\"]")
    else:
        return
    for n, sts in states.items():
        if bad_name.search(n):
            raise _fail(path, f"the node name '{n}' cannot be written in {_FORMAT_NAMES[fmt]}{hint}")
        for s in sts:
            if bad_state.search(s):
                raise _fail(path, f"the state '{s}' of '{n}' cannot be written in {_FORMAT_NAMES[fmt]}{hint}")


@lru_cache(maxsize=1)
def _writer_classes() -> dict[str, type]:
    from pgmpy.readwrite import BIFWriter, NETWriter, UAIWriter, XMLBIFWriter

    class _XMLBIFWriter(XMLBIFWriter):
        """pgmpy's XMLBIFWriter, keeping state names verbatim.

        pgmpy 1.1 turns every character other than letters, digits and '_' into '_'
        (``'0-5'`` becomes ``'0_5'``), which can merge states; XML holds any text.
        """

        def _make_valid_state_name(self, state_name: object) -> str:
            return str(state_name)

    class _NETWriter(NETWriter):
        """pgmpy's NETWriter, writing probabilities with ``repr`` precision.

        pgmpy 1.1 rounds them to 8 decimals and prints 8 significant digits.
        """

        def net_cpd(self, var_name: str) -> str:
            table = np.moveaxis(np.asarray(self.tables[var_name], dtype=float), 0, -1)  # child last

            def nest(a: np.ndarray, depth: int) -> str:
                if a.ndim == 1:
                    return "(" + " ".join(_num(x) for x in a) + ")"
                pad = "\n" + "    " * (depth + 2)
                return "(" + pad + pad.join(nest(b, depth + 1) for b in a) + ")"

            return nest(table, 0)

    class _UAIWriter(UAIWriter):
        """pgmpy's UAIWriter, following the UAI specification for the tables.

        Each scope lists the parents in the CPD's order, then the child; the entries run
        with the last variable of the scope (the child) fastest, written without exponents.
        pgmpy 1.1 reverses the parents, runs the child slowest and writes ``1e-05``, which its
        own reader cannot parse.
        """

        def get_functions(self) -> list[list[str]]:
            order = {n: str(i) for i, n in enumerate(uai_variable_order(self.model))}
            cpds = sorted(self.model.get_cpds(), key=lambda c: c.variable)
            return [[order[v] for v in [*c.variables[1:], c.variable]] for c in cpds]

        def get_tables(self) -> list[list[str]]:
            cpds = sorted(self.model.get_cpds(), key=lambda c: c.variable)
            out = []
            for c in cpds:
                values = np.asarray(c.values, dtype=float)  # (child, parent_1, ..., parent_n)
                spec = np.moveaxis(values, 0, -1).ravel()   # (parent_1, ..., parent_n, child)
                out.append([np.format_float_positional(x, unique=True, trim="0") for x in spec])
            return out

    return {"bif": BIFWriter, "xmlbif": _XMLBIFWriter, "net": _NETWriter, "uai": _UAIWriter}


def export_network(model: KnowledgeModel, path: str | Path, fmt: str,
                   grid: tuple[int, int] | None = None) -> None:
    """Write ``model`` as a network file in ``fmt`` (``bif``, ``xmlbif``, ``uai`` or ``net``).

    Without ``grid`` the template network is written; with ``grid=(rows, cols)`` the tiled
    network ``model.tile(rows, cols).to_pgmpy()``, its nodes renamed by :func:`portable_name`
    (``L[2,3]`` -> ``L__r2_c3``) in every format.  A path ending in ``.gz`` is gzipped.

    Raises
    ------
    KnowledgeError
        For an unknown format, or a name the format cannot hold (the message says which).
    """
    p = Path(path)
    if fmt not in FORMATS:
        raise _fail(p, f"unknown format '{fmt}' (choose from {', '.join(FORMATS)})")
    if grid is None:
        net = model.template_network()
    else:
        net = _renamed_network(model.tile(*grid).to_pgmpy(), portable_name)
    net.name = model.domain.name
    _check_exportable(net, fmt, p)
    text = str(_writer_classes()[fmt](net))
    data = text.encode("utf-8")
    if p.suffix.lower() == ".gz":
        data = gzip.compress(data, mtime=0)
    try:
        p.write_bytes(data)
    except OSError as exc:
        raise _fail(p, f"cannot write the file: {exc.strerror}") from None
