"""The errors geoplan raises on purpose, in one place.

Every class derives from :class:`knowledge.errors.GeoplanError` (the base of the whole
project, so that one ``except GeoplanError`` catches every refusal of bad input), and from
the built-in exception a caller would have caught before (``ValueError``, ``OSError``), so
that code written against those keeps working.  The command line prints any of them as one
line and exits with status 1.

The knowledge layer's own errors (:class:`~knowledge.errors.KnowledgeError` for invalid
files, :class:`~knowledge.errors.InferenceError`, ...) live in :mod:`knowledge.errors`;
they are re-exported here so that geoplan's callers need one import.

Each class is also importable from the module that raises it (``geoplan.files.WriteError``,
``geoplan.planners.PlannerError``, ``geoplan.query.QueryError``, ``geoplan.state.StateError``,
``geoplan.planners.options.OptionError``).

This module imports only :mod:`knowledge.errors` (the standard library): the light modules
of the command line use it.
"""

from __future__ import annotations

from knowledge.errors import (ExpansionTooLarge, GeoplanError, InferenceError, KnowledgeError, NodeNameError,
                              PerceptionError)

__all__ = ["GeoplanError", "KnowledgeError", "InferenceError", "ExpansionTooLarge", "PerceptionError",
           "NodeNameError", "WriteError", "PlannerError", "OptionError", "QueryError", "StateError", "MissionError"]


class WriteError(GeoplanError, OSError):
    """A file could not be written; the previous version, if any, is unchanged."""


class PlannerError(GeoplanError, ValueError):
    """A planner cannot be built or has no action to take."""


class OptionError(GeoplanError, ValueError):
    """A planner option is unknown, of the wrong type or out of range."""


class QueryError(GeoplanError, ValueError):
    """A query names a node or state that does not exist."""


class StateError(GeoplanError, ValueError):
    """A state file is missing, unreadable or belongs to another mission."""


class MissionError(GeoplanError, ValueError):
    """A mission cannot be played as asked: a ground truth its generator cannot draw, an
    action outside the mission's action set, a rover map used against its rules."""
