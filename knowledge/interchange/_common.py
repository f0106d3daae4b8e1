"""What the interchange modules share: formats, suffixes, tolerances and error helpers."""

from __future__ import annotations

import logging
import re
from pathlib import Path

from ..errors import KnowledgeError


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

log = logging.getLogger("knowledge.interchange")


def _fail(path: str | Path, message: str) -> KnowledgeError:
    return KnowledgeError(message, str(path))


_NUMPY_SCALAR = re.compile(r"\bnp\.(?:float|int|uint|bool|str)_?(?:\d+)?\(([^()]*)\)")


def scalar_text(text: str) -> str:
    """``text`` with numpy scalars shown as numbers (``np.float64(0.5)`` -> ``0.5``).

    >>> scalar_text("p = np.float64(0.5)")
    'p = 0.5'
    """
    return _NUMPY_SCALAR.sub(r"\1", text)


def _one_line(exc: BaseException) -> str:
    """A library's error in one line, numpy scalars shown as numbers (``np.float64(0.5)`` -> ``0.5``).

    >>> _one_line(ValueError("values [np.float64(0.0), np.float64(1.5)]\\n bad"))
    'values [0.0, 1.5] bad'
    """
    text = scalar_text(" ".join(str(exc).split())) or type(exc).__name__
    return text if len(text) <= 160 else text[:157] + "..."
