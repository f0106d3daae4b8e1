"""knowledge model -> YAML text in the knowledge language, exact numbers, keyed or array tables."""

from __future__ import annotations

import itertools
import json
import math
from functools import lru_cache

import numpy as np
import yaml

from ..errors import KnowledgeError
from ..language import CELL, Domain, KnowledgeModel, Variable
from ..names import NAME_RE
from ._common import KEYED_MAX_ROWS, KEYED_MAX_STATES


# -- knowledge -> YAML -------------------------------------------------------------------
def _num(x: float) -> str:
    """A float as YAML reads it back exactly (``repr`` precision)."""
    value = float(x)
    if not math.isfinite(value):
        raise KnowledgeError(f"cannot write the probability {value}: a table holds a number that is not finite")
    text = repr(value)
    mantissa, e, exponent = text.partition("e")
    if e and "." not in mantissa:  # YAML 1.1 reads '1e-05' as text, '1.0e-05' as a number
        text = f"{mantissa}.0e{exponent}"
    return text


def _quoted(text: str) -> str:
    if text.isprintable():
        return "'" + text.replace("'", "''") + "'"
    return json.dumps(text, ensure_ascii=False)


@lru_cache(maxsize=4096)
def _name(text: str) -> str:
    """A name (variable, state, key) as a YAML scalar, quoted unless it reads back as itself."""
    if NAME_RE.match(text):
        try:
            if yaml.safe_load(text) == text:
                return text
        except yaml.YAMLError:  # pragma: no cover - names that match NAME_RE always parse
            pass
    return _quoted(text)


def _text(text: str) -> str:
    """Free text (descriptions, authors) as a YAML scalar after ``key: ``."""
    if text and "\n" not in text and text == text.strip():
        try:
            if yaml.safe_load("k: " + text) == {"k": text}:
                return text
        except yaml.YAMLError:
            pass
    return _quoted(text)


def _dist_map(states: tuple[str, ...], values: np.ndarray) -> str:
    return "{" + ", ".join(f"{_name(s)}: {_num(p)}" for s, p in zip(states, values)) + "}"


def _dist_list(values: np.ndarray) -> str:
    return "[" + ", ".join(_num(p) for p in values) + "]"


def _column(table: np.ndarray, config: tuple[int, ...]) -> np.ndarray:
    """The distribution of a CPT (shape (K, ...)) at one parent configuration."""
    return table.reshape(table.shape[0], -1)[:, int(np.ravel_multi_index(config, table.shape[1:]))]


def _padded(keys: list[str]) -> list[str]:
    width = max(len(k) for k in keys) + 1
    return [f"{k + ':':<{width}}" for k in keys]


def _table_lines(key: str, table: np.ndarray, states: tuple[str, ...], parents: list[str],
                 pstates: list[tuple[str, ...]], indent: str) -> list[str]:
    if not parents:
        body = _dist_map(states, table) if len(states) <= KEYED_MAX_STATES else _dist_list(table)
        return [f"{indent}{key}: {body}"]
    lines = [f"{indent}{key}:"]
    n_rows = math.prod(len(s) for s in pstates)
    if n_rows <= KEYED_MAX_ROWS and len(states) <= KEYED_MAX_STATES:
        _keyed_lines(lines, table, states, pstates, (), indent + "  ")
        return lines
    for config in itertools.product(*[range(len(s)) for s in pstates]):
        where = ", ".join(f"{p}={pstates[i][j]}" for i, (p, j) in enumerate(zip(parents, config)))
        lines.append(f"{indent}  - {_dist_list(_column(table, config))}  # {where}")
    return lines


def _keyed_lines(lines: list[str], table: np.ndarray, states: tuple[str, ...],
                 pstates: list[tuple[str, ...]], config: tuple[int, ...], indent: str) -> None:
    depth = len(config)
    keys = _padded([_name(s) for s in pstates[depth]])
    for j, key in enumerate(keys):
        if depth + 1 == len(pstates):
            lines.append(f"{indent}{key} {_dist_map(states, _column(table, (*config, j)))}")
        else:
            lines.append(f"{indent}{key.rstrip()}")
            _keyed_lines(lines, table, states, pstates, (*config, j), indent + "  ")


def _states_lines(v: Variable, indent: str) -> list[str]:
    if not v.state_descriptions:
        return [f"{indent}states: [{', '.join(_name(s) for s in v.states)}]"]
    lines = [f"{indent}states:"]
    for s in v.states:
        d = v.state_descriptions.get(s)
        lines.append(f"{indent}  {_name(s)}:" + (f" {_text(d)}" if d is not None else ""))
    return lines


def _variable_lines(model: KnowledgeModel, v: Variable, indent: str) -> list[str]:
    lines = [f"{indent}{_name(v.name)}:"]
    ind = indent + "  "
    if v.description:
        lines.append(f"{ind}description: {_text(v.description)}")
    if v.role != "latent":
        lines.append(f"{ind}role: {v.role}")
    if v.plate != CELL:
        lines.append(f"{ind}plate: {_name(v.plate)}")
    lines += _states_lines(v, ind)
    if v.parents:
        lines.append(f"{ind}parents: [{', '.join(_name(p) for p in v.parents)}]")
    if v.kernel is not None:
        k = v.kernel
        lines.append(f"{ind}kernel: {{parent: {_name(k.parent)}, type: {_name(k.type)}, "
                     f"sigma: {_num(k.sigma)}, radius: {int(k.radius)}}}")
    key = "cpt" if v.parents else "prior"
    lines += _table_lines(key, v.table, v.states, list(v.parents),
                          [model.variables[p].states for p in v.parents], ind)
    return lines


def _reading_lines(model: KnowledgeModel, v: Variable, indent: str) -> list[str]:
    measured = model.variables[v.parents[0]]
    lines = [f"{indent}{_name(v.name)}:", f"{indent}  measures: {_name(measured.name)}"]
    if v.description:
        lines.append(f"{indent}  description: {_text(v.description)}")
    if v.states != measured.states or v.state_descriptions:
        lines += _states_lines(v, indent + "  ")
    lines += _table_lines("cpt", v.table, v.states, [measured.name], [measured.states], indent + "  ")
    return lines


def _domain_lines(d: Domain) -> list[str]:
    lines = ["domain:", f"  name: {_name(d.name)}", f"  version: {_text(d.version)}"]
    if d.description:
        lines.append(f"  description: {_text(d.description)}")
    for key, items in (("authors", d.authors), ("references", d.references)):
        if items:
            lines.append(f"  {key}:")
            lines += [f"    - {_text(s)}" for s in items]
    return lines


def _plate_lines(model: KnowledgeModel) -> list[str]:
    plates = list(model.plates.values())
    if not any(p.description or p.is_instance for p in plates):
        return []
    lines = ["plates:"]
    for p in plates:
        if p.name == CELL and not p.description:
            continue
        lines.append(f"  {_name(p.name)}:")
        if p.description:
            lines.append(f"    description: {_text(p.description)}")
        if p.is_instance:
            lines.append(f"    inside: {_name(p.inside or CELL)}")
        if p.density is not None:
            lines.append("    density:")
            if p.density.given is None:
                lines.append(f"      probability: {_num(p.density.probability[0])}")
            else:
                given = model.variables[p.density.given]
                lines.append(f"      given: {_name(given.name)}")
                lines.append(f"      probability: {_dist_map(given.states, p.density.probability)}")
    return lines


def to_yaml(model: KnowledgeModel) -> str:
    """The knowledge file of ``model`` (format version 1, ``docs/format.md``).

    ``knowledge.loads(to_yaml(model))`` gives back the same model: variables in the same
    order, parents, states, roles, plates, kernels, sensors, domain metadata, and every
    probability exactly (numbers are written with ``repr`` precision).  Small CPTs use the
    keyed form, large ones the array form (see :data:`KEYED_MAX_ROWS`).
    """
    lines = ["geoplan: 1", *_domain_lines(model.domain), *_plate_lines(model), "variables:"]
    readings = {r for s in model.sensors.values() for r in s.readings}
    for v in model.variables.values():
        if v.name not in readings:
            lines += _variable_lines(model, v, "  ")
    if model.sensors:
        lines.append("sensors:")
        for s in model.sensors.values():
            lines.append(f"  {_name(s.name)}:")
            if s.description:
                lines.append(f"    description: {_text(s.description)}")
            lines.append("    readings:")
            for r in s.readings:
                lines += _reading_lines(model, model.variables[r], "      ")
    return "\n".join(lines) + "\n"
