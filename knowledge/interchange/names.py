"""Names across tools: knowledge names and states for foreign ones, portable names of tiled nodes."""

from __future__ import annotations

import re

from ..errors import NodeNameError
from ..names import node_name, parse_node_name
from ._common import _PORTABLE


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
    NodeNameError
        If ``name`` is not a portable tiled name (a ``ValueError``).
    """
    m = _PORTABLE.match(name)
    if not m:
        raise NodeNameError(f"'{name}' is not the portable name of a tiled node (e.g. 'L__r2_c3')")
    inst = int(m["i"]) if m["i"] is not None else None
    return node_name(m["var"], (int(m["r"]), int(m["c"])), inst, int(m["k"] or 0))
