"""The JSON Schema of mission files, for editors and other tools.

The schema describes the shape of a mission file (docs/mission-format.md): its keys, their
types and the values they may take, with a description of each.  It cannot check what
:func:`geoplan.mission.validate_mission` checks beyond the shape (that the knowledge file
exists and declares the sensors named, that the mission can end, that the budget affords an
action); a file that the loader accepts always passes it.

>>> load_mission_schema()["$id"]
'https://geoplan.dev/schema/mission-1.json'
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

__all__ = ["mission_schema_path", "load_mission_schema", "MISSION_SCHEMA_ID"]

# The same two readers as knowledge/schema/__init__.py has for the knowledge schema: each
# package ships and reads its own file, and a shared helper would save one line each.
#: The identifier of the schema of mission format version 1.
MISSION_SCHEMA_ID = "https://geoplan.dev/schema/mission-1.json"


def mission_schema_path() -> Path:
    """The path of the mission schema file shipped with the package."""
    return Path(__file__).with_name("mission.schema.json")


def load_mission_schema() -> dict[str, Any]:
    """The schema as a dictionary (JSON Schema draft 2020-12)."""
    schema: dict[str, Any] = json.loads(mission_schema_path().read_text(encoding="utf-8"))
    return schema
