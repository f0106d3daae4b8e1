"""The error hierarchy of geoplan and the diagnostics that knowledge files produce.

Every error names where it happened (file, line, column, key), what was found, what was
expected and how to fix it.  ``str(error)`` is what the command line prints.
"""

from __future__ import annotations

from dataclasses import dataclass, field

__all__ = ["Diagnostic", "GeoplanError", "KnowledgeError", "InferenceError", "ExpansionTooLarge", "PerceptionError",
           "NodeNameError"]


class GeoplanError(Exception):
    """Base class of every error geoplan raises on purpose."""


@dataclass(frozen=True)
class Diagnostic:
    """One problem found in an input file.

    Rendered as ``path:line:column: severity: message`` followed by an optional hint, the
    format compilers use, so that editors and terminals can jump to the place.
    Lines and columns count from 1; 0 means "the whole file".
    """

    path: str
    line: int
    column: int
    message: str
    hint: str = ""
    severity: str = "error"
    key: str = ""

    def __str__(self) -> str:
        where = f"{self.path}:{self.line}:{self.column}" if self.line else f"{self.path}"
        # no file (a model built in Python): no empty place before the colon
        text = f"{where}: {self.severity}: {self.message}" if where else f"{self.severity}: {self.message}"
        if self.hint:
            text += f"\n    hint: {self.hint}"
        return text


class KnowledgeError(GeoplanError, ValueError):
    """A knowledge (or mission) file is invalid.  ``diagnostics`` lists every problem."""

    def __init__(self, diagnostics: list[Diagnostic] | Diagnostic | str, path: str = "") -> None:
        if isinstance(diagnostics, str):
            diagnostics = [Diagnostic(path, 0, 0, diagnostics)]
        elif isinstance(diagnostics, Diagnostic):
            diagnostics = [diagnostics]
        self.diagnostics: list[Diagnostic] = [d for d in diagnostics if d.severity == "error"]
        self.warnings: list[Diagnostic] = [d for d in diagnostics if d.severity != "error"]
        super().__init__("\n".join(str(d) for d in self.diagnostics) or "invalid knowledge")


class ExpansionTooLarge(GeoplanError, ValueError):
    """Expanding a tiled network into an explicit pgmpy network would be too large."""


class InferenceError(GeoplanError, ValueError):
    """Inference cannot proceed, e.g. the evidence has probability zero."""


class PerceptionError(GeoplanError, ValueError):
    """An image cannot be perceived: not an image, empty, or of the wrong size or type."""


class NodeNameError(GeoplanError, ValueError):
    """A text is not the name of a node of a tiled network (:mod:`knowledge.names`), or a name
    cannot be formed from the parts given."""


@dataclass
class Diagnostics:
    """Collects diagnostics for one file, so that all problems are reported in one run."""

    path: str
    items: list[Diagnostic] = field(default_factory=list)

    def error(self, line: int, column: int, message: str, hint: str = "", key: str = "") -> None:
        self.items.append(Diagnostic(self.path, line, column, message, hint, "error", key))

    def warning(self, line: int, column: int, message: str, hint: str = "", key: str = "") -> None:
        self.items.append(Diagnostic(self.path, line, column, message, hint, "warning", key))

    @property
    def has_errors(self) -> bool:
        return any(d.severity == "error" for d in self.items)

    def raise_if_errors(self) -> None:
        if self.has_errors:
            self.items.sort(key=lambda d: (d.line, d.column))
            raise KnowledgeError(self.items, self.path)
