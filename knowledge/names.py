"""Names of the copies of template variables in a tiled network.

==========================================  ======================  =======================
copy                                        name                    example
==========================================  ======================  =======================
cell variable at row r, column c            ``NAME[r,c]``           ``L[2,3]``
instance i of a plate in cell (r, c)        ``NAME[r,c,#i]``        ``R[2,3,#0]``
k-th repeated reading, k >= 1               ``...@k``               ``Z_colour[2,3,#0]@1``
density evidence of a plate in a cell       ``PLATE.count[r,c]``    ``rock.count[2,3]``
==========================================  ======================  =======================

Rows and columns count from 0; rows grow downwards, columns to the right.

>>> node_name("L", (2, 3))
'L[2,3]'
>>> node_name("Z", (2, 3), instance=0, reading=1)
'Z[2,3,#0]@1'
>>> parse_node_name("R[2,3,#4]")
NodeName(variable='R', cell=(2, 3), instance=4, reading=0)
"""

from __future__ import annotations

import re
from typing import NamedTuple

from .errors import NodeNameError

__all__ = ["NodeName", "node_name", "parse_node_name", "count_node_name", "NAME_RE", "STATE_RE", "CELL"]

#: The name of the plate of the location grid.
CELL = "cell"

#: A valid name of a variable, plate or sensor in the knowledge language.
NAME_RE = re.compile(r"^[A-Za-z_][A-Za-z0-9_.\-]*$")
#: State names are free text (imported networks use e.g. '0-5', '>=7.5' or '[0,5)'): anything
#: YAML can quote, except control characters (line breaks, tabs) and spaces at the ends.
STATE_RE = re.compile(r"^[^\s\x00-\x1f\x7f](?:[^\x00-\x1f\x7f]*[^\s\x00-\x1f\x7f])?$")

_PATTERN = re.compile(
    r"^(?P<var>[A-Za-z_][A-Za-z0-9_.\-]*)"
    r"(?:\[(?P<r>\d+),(?P<c>\d+)(?:,#(?P<i>\d+))?\])?"
    r"(?:@(?P<k>\d+))?$"
)


class NodeName(NamedTuple):
    """The parts of a node name."""

    variable: str
    cell: tuple[int, int] | None
    instance: int | None
    reading: int


def node_name(variable: str, cell: tuple[int, int] | None = None, instance: int | None = None,
              reading: int = 0) -> str:
    """The name of a copy of ``variable`` (see the module docstring for the convention)."""
    name = variable
    if cell is not None:
        r, c = cell
        name += f"[{int(r)},{int(c)}]" if instance is None else f"[{int(r)},{int(c)},#{int(instance)}]"
    elif instance is not None:
        raise NodeNameError("an instance copy needs the cell that holds it")
    if reading:
        name += f"@{int(reading)}"
    return name


def count_node_name(plate: str, cell: tuple[int, int]) -> str:
    """The name of the density-evidence node of ``plate`` in ``cell``."""
    return f"{plate}.count[{int(cell[0])},{int(cell[1])}]"


def parse_node_name(name: str) -> NodeName:
    """Split a node name into variable, cell, instance and reading index.

    Raises
    ------
    NodeNameError
        If ``name`` does not follow the convention (a ``ValueError``).
    """
    m = _PATTERN.match(name)
    if not m:
        raise NodeNameError(f"'{name}' is not a node name (expected e.g. 'L[2,3]' or 'R[2,3,#0]')")
    cell = (int(m["r"]), int(m["c"])) if m["r"] is not None else None
    inst = int(m["i"]) if m["i"] is not None else None
    return NodeName(m["var"], cell, inst, int(m["k"] or 0))
