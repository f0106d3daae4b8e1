"""Domain packs by name: ``knowledge.load("mars")`` as on the command line.

A domain pack is a folder holding ``knowledge.yaml`` (and, for missions, ``mission.yaml``).
Packages offer packs through the entry-point group ``knowledge.packs``: each entry point
names a callable returning ``{pack name: folder}``.  geoplan registers its built-in packs
so; the knowledge layer reads the group with :mod:`importlib.metadata` and never imports
geoplan itself.

>>> from knowledge.packs import is_pack_name
>>> is_pack_name("mars"), is_pack_name("./mars"), is_pack_name("k.yaml")
(True, False, False)
"""

from __future__ import annotations

import difflib
import logging
from importlib.metadata import entry_points
from pathlib import Path

from .errors import Diagnostic, KnowledgeError

__all__ = ["ENTRY_POINT_GROUP", "available_packs", "pack_path", "is_pack_name", "resolve_source_path"]

log = logging.getLogger(__name__)

#: the entry-point group of domain-pack providers
ENTRY_POINT_GROUP = "knowledge.packs"


def available_packs() -> dict[str, Path]:
    """Every pack the installed packages offer, by name (a broken provider is skipped with a warning)."""
    out: dict[str, Path] = {}
    for ep in entry_points(group=ENTRY_POINT_GROUP):
        try:
            found = ep.load()()
        except Exception as exc:  # noqa: BLE001 - a broken plug-in must not break the others
            log.warning("domain-pack provider %s (%s) failed: %s", ep.name, ep.value, exc)
            continue
        for name, folder in dict(found).items():
            out.setdefault(str(name), Path(folder))
    return dict(sorted(out.items()))


def is_pack_name(text: str | Path) -> bool:
    """Whether ``text`` can only be a pack name: a bare word, no folder, no suffix."""
    return isinstance(text, str) and bool(text) and "/" not in text and "\\" not in text and "." not in text


def pack_path(name: str) -> Path:
    """The folder of pack ``name``; :class:`KnowledgeError` with the packs there are otherwise."""
    packs = available_packs()
    if name in packs:
        return packs[name]
    close = difflib.get_close_matches(name, list(packs), n=1)
    hint = (f"did you mean '{close[0]}'? " if close else "") + \
        (f"installed packs: {', '.join(packs)}" if packs else "no domain packs are installed")
    raise KnowledgeError(Diagnostic(name, 0, 0, "no such file, folder or domain pack", hint))


def resolve_source_path(source: str | Path) -> Path:
    """``source`` as a path: itself if it exists, else the folder of the pack it names."""
    p = Path(source)
    if p.exists() or not is_pack_name(source):
        return p
    return pack_path(str(source))
