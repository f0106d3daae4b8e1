"""The built-in domain packs of geoplan, one folder each (installed as ``geoplan.domains``).

A domain pack is a folder with ``knowledge.yaml`` (the domain knowledge), a ``README.md``
saying where its numbers come from, a ``mission.yaml`` (the simulated mission) and optionally
a ``perception.yaml`` (camera images to readings, :mod:`geoplan.perception`).
"""

from __future__ import annotations

from pathlib import Path

__all__ = ["pack_path", "available", "packs"]


def packs() -> dict[str, Path]:
    """The built-in packs by name: the provider of the entry-point group ``knowledge.packs``."""
    return {name: Path(__file__).parent / name for name in available()}


def available() -> list[str]:
    """Names of the built-in domain packs."""
    here = Path(__file__).parent
    return sorted(p.name for p in here.iterdir() if (p / "knowledge.yaml").is_file())


def pack_path(name: str) -> Path:
    """The folder of the built-in domain pack ``name``.

    Raises
    ------
    KeyError
        If there is no such pack.
    """
    path = Path(__file__).parent / name
    if not (path / "knowledge.yaml").is_file():
        raise KeyError(f"no built-in domain pack '{name}' (available: {', '.join(available())})")
    return path
