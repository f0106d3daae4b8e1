"""Load and validate knowledge files.

``load(path)`` reads a knowledge file (or a domain-pack folder holding ``knowledge.yaml``),
checks everything it can in one pass and returns a :class:`~knowledge.language.KnowledgeModel`.
All problems are collected and raised together as one :class:`~knowledge.errors.KnowledgeError`,
each rendered ``path:line:column: error: message`` with a hint.

The checker runs in passes, one module each: :mod:`.structure` (version, domain, plates,
states, variable headers, sensors, parents, cycles, what the engines can run), :mod:`.tables`
(priors and CPTs), :mod:`.kernels` (spatial kernels and plate densities); :mod:`._common`
holds the limits, the key lists and the checker's base (diagnostics, typed node readers).
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

from .._yaml import Node, parse_yaml, read_yaml
from ..errors import Diagnostic, KnowledgeError
from ..language import KnowledgeModel
from ._common import FORMAT_VERSION, MAX_RADIUS, MIN_SIGMA, SUM_TOLERANCE, _TOP_KEYS
from .structure import StructureChecks
from .tables import TableChecks

__all__ = ["load", "loads", "validate", "resolve_path", "SUM_TOLERANCE", "MAX_RADIUS", "MIN_SIGMA", "FORMAT_VERSION"]


def resolve_path(path: str | Path) -> Path:
    """The knowledge file of ``path``: the file itself, ``knowledge.yaml`` in a folder, or that of
    the domain pack ``path`` names (:mod:`knowledge.packs`)."""
    from ..packs import resolve_source_path

    p = resolve_source_path(path)
    if p.is_dir():
        for name in ("knowledge.yaml", "knowledge.yml"):
            if (p / name).is_file():
                return p / name
        raise KnowledgeError(Diagnostic(
            str(p), 0, 0, "the folder holds no knowledge.yaml (a domain pack needs one)",
            "name the knowledge file itself, or add knowledge.yaml to the folder"))
    return p


def load(path: str | Path) -> KnowledgeModel:
    """Load and validate a knowledge file, a domain-pack folder or a pack by name (``"mars"``).

    Raises
    ------
    KnowledgeError
        With every problem found, each naming file, line, column and key.
    """
    p = resolve_path(path)
    root = read_yaml(p)
    return _Checker(str(p)).run(root)


def loads(text: str, path: str = "<string>") -> KnowledgeModel:
    """Load a knowledge model from YAML text."""
    return _Checker(path).run(parse_yaml(text, path))


def validate(path: str | Path) -> list[Any]:
    """Validate a file; return its diagnostics (errors and warnings), never raise for bad input."""
    try:
        p = resolve_path(path)
        checker = _Checker(str(p))
        checker.run(read_yaml(p))
        return list(checker.diags.items)
    except KnowledgeError as exc:
        return exc.diagnostics + exc.warnings



class _Checker(StructureChecks, TableChecks):
    """All passes over one knowledge file, in order (:meth:`run`)."""

    def run(self, root: Node) -> KnowledgeModel:
        top = self.mapping(root, "the file", "a knowledge file is a mapping starting with 'geoplan: 1'")
        if top is None:
            self.diags.raise_if_errors()
        self.keys(root, _TOP_KEYS, "the file", required=("geoplan", "domain", "variables"))
        self.check_version(root.get("geoplan"))
        domain = self.check_domain(root.get("domain"))
        plate_nodes = self.check_plates(root.get("plates"))
        headers = self.check_variable_headers(root.get("variables"), plate_nodes)
        sensors = self.check_sensors(root.get("sensors"), headers)
        self.check_structure(headers)
        variables = self.check_tables(headers)
        plates = self.check_densities(plate_nodes, variables, headers)
        missing = [n for n in self.order if n not in variables]
        if missing and not self.diags.has_errors:  # pragma: no cover - a checker bug, never the file's
            self.err(root, f"internal error: no table was built for {', '.join(missing)}")
        self.diags.raise_if_errors()
        order = self.order
        model = KnowledgeModel(domain, {n: variables[n] for n in order}, plates, sensors, self.path)
        self.check_engine(model, headers, plate_nodes)
        self.diags.raise_if_errors()
        if not model.targets:
            self.diags.warning(root.line, root.column, "no variable has role 'target'",
                               "missions and metrics need at least one target variable")
        return model

