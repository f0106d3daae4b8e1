"""knowledge model -> network files (BIF, XMLBIF, Hugin NET, UAI) through pgmpy's writers, with fixes."""

from __future__ import annotations

import gzip
import re
from functools import lru_cache
from pathlib import Path
from typing import TYPE_CHECKING, Callable

import numpy as np

from ..language import KnowledgeModel
from ._common import FORMATS, _FORMAT_NAMES, _fail
from .names import portable_name
from .yaml_writer import _num

if TYPE_CHECKING:  # pragma: no cover
    from pgmpy.models import DiscreteBayesianNetwork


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

    # pgmpy ships no type information: its classes are Any, which --strict will not subclass
    class _XMLBIFWriter(XMLBIFWriter):  # type: ignore[misc, unused-ignore]
        """pgmpy's XMLBIFWriter, keeping state names verbatim.

        pgmpy 1.1 turns every character other than letters, digits and '_' into '_'
        (``'0-5'`` becomes ``'0_5'``), which can merge states; XML holds any text.
        """

        def _make_valid_state_name(self, state_name: object) -> str:
            return str(state_name)

    # pgmpy ships no type information: its classes are Any, which --strict will not subclass
    class _NETWriter(NETWriter):  # type: ignore[misc, unused-ignore]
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

    # pgmpy ships no type information: its classes are Any, which --strict will not subclass
    class _UAIWriter(UAIWriter):  # type: ignore[misc, unused-ignore]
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
