"""Resolve what a user names on the command line into a knowledge model.

A source is a knowledge file, a domain-pack folder, the name of a built-in domain pack
(``mars``), or a network file in an interchange format (``.bif``, ``.xmlbif``, ``.xml``,
``.net``, ``.uai``, optionally gzipped).
"""

from __future__ import annotations

from pathlib import Path

from typing import TYPE_CHECKING, cast

from knowledge.errors import KnowledgeError

if TYPE_CHECKING:  # pragma: no cover
    from knowledge import KnowledgeModel

__all__ = ["resolve_source", "load_source"]


def resolve_source(source: str | Path) -> Path:
    """The path of ``source``; a bare name of a built-in pack resolves to its folder."""
    p = Path(source)
    if p.exists():
        return p
    if isinstance(source, str) and "/" not in source and "." not in source:
        from geoplan.domains import available, pack_path

        try:
            return cast(Path, pack_path(source))
        except KeyError:
            raise KnowledgeError(f"no such file, folder or built-in domain pack "
                                 f"(built-in packs: {', '.join(available())})", str(source)) from None
    raise KnowledgeError("no such file or folder", str(source))


def _suffix(p: Path) -> str:
    suffixes = [s.lower() for s in p.suffixes]
    if suffixes and suffixes[-1] == ".gz":
        suffixes = suffixes[:-1]
    return suffixes[-1] if suffixes else ""


def load_source(source: str | Path) -> "KnowledgeModel":
    """Load a knowledge model from any source (see the module docstring)."""
    from knowledge import load
    from knowledge.interchange import NETWORK_SUFFIXES, import_network

    p = resolve_source(source)
    if p.is_file() and _suffix(p) in NETWORK_SUFFIXES:
        return import_network(p)
    return load(p)
