"""The JSON Schema of knowledge files, for editors and other tools.

The schema describes the shape of a knowledge file (docs/format.md): its keys, their types
and the values they may take, with a description of each for editors to show.  It cannot
check everything :func:`knowledge.validate` checks (tables that sum to 1, parents that exist,
cycles); a file that the loader accepts always passes it.

>>> load_schema()["$id"]
'https://geoplan.dev/schema/knowledge-1.json'
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

__all__ = ["schema_path", "load_schema", "SCHEMA_ID"]

# The same two readers as geoplan/schema/__init__.py has for the mission schema: each
# package ships and reads its own file, and a shared helper would save one line each.
#: The identifier of the schema of format version 1.
SCHEMA_ID = "https://geoplan.dev/schema/knowledge-1.json"


def schema_path() -> Path:
    """The path of the schema file shipped with the package."""
    return Path(__file__).with_name("knowledge.schema.json")


def load_schema() -> dict[str, Any]:
    """The schema as a dictionary (JSON Schema draft 2020-12)."""
    schema: dict[str, Any] = json.loads(schema_path().read_text(encoding="utf-8"))
    return schema
