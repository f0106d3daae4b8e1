"""Mission files: the grid, the ground-truth generator, the rover, the sensors, the budget.

``load_mission(path)`` reads a mission file (or the ``mission.yaml`` of a domain pack),
validates it with the same quality of messages as knowledge files (every problem, each
``path:line:column: error: ...`` with a hint) and loads the knowledge it names;
``validate_mission(path)`` returns every diagnostic, warnings included, without raising.
Every key is described in docs/mission-format.md; the JSON Schema of the format ships as
:mod:`geoplan.schema`.

Beyond the shape of each key, a mission must be able to end (docs/model.md section 9): no
action of the planners and no whole cycle of the fixed pattern may cost nothing, and the
budget must afford at least one action.

The modules: :mod:`.core` (the :class:`Mission` object, where mission files are found),
:mod:`.checker` (the checks of the file and of the mission as a whole), :mod:`.sensor_checks`
(the sensors' keys) and :mod:`._common` (the diagnostics and typed node readers every checker
of geoplan's files shares, :class:`CheckerBase`).
"""

from __future__ import annotations

from pathlib import Path

from knowledge._yaml import read_yaml
from knowledge.errors import Diagnostic, KnowledgeError

from ..sensors import CELL_COVERAGE, parse_cell_coverage
from ._common import CheckerBase
from .checker import FORMAT, MissionChecker
from .core import Mission, is_mission_file, resolve_mission_path

__all__ = ["Mission", "load_mission", "validate_mission", "resolve_mission_path", "is_mission_file",
           "parse_cell_coverage", "CELL_COVERAGE", "FORMAT", "CheckerBase", "MissionChecker"]


def load_mission(path: str | Path) -> Mission:
    """Load and validate a mission file, a domain-pack folder's ``mission.yaml`` or a pack by name.

    Raises
    ------
    KnowledgeError
        With every problem found, each naming file, line, column and key.  Warnings do not
        raise; they are kept in ``Mission.warnings``.
    """
    p = resolve_mission_path(path)
    root = read_yaml(p)
    return MissionChecker(str(p)).run(root, p.parent)


def validate_mission(path: str | Path) -> list[Diagnostic]:
    """Every diagnostic (errors and warnings) of a mission file: those of the mission file
    first, by position, then those of the knowledge file it names.  Never raises for bad
    input."""
    p = Path(path)
    try:
        p = resolve_mission_path(path)
        return list(load_mission(p).warnings)
    except KnowledgeError as exc:
        return sorted(exc.diagnostics + exc.warnings, key=lambda d: (d.path != str(p), d.line, d.column))
