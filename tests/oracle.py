"""Brute-force enumeration of tiled knowledge networks: the reference the compiler is tested against.

Written from the definitions of docs/model.md sections 1-6 and docs/format.md, directly over the
parsed YAML text (``yaml.safe_load``), without the loader or the compiler, so that a test
compares two independent computations:

* every template variable is copied once per cell (cell plate) or once per instance of its
  plate in a cell (instance plates); a reading taken ``n`` times has ``n`` copies, the k-th
  named ``...@k``;
* a copy's parents are the copies of its template parents in the same cell (cell plate) or
  the same instance (its own plate); a parent under a spatial kernel is replaced by the
  mixture ``sum_j w_cj P(X | L_j, U)`` over the window of the cell holding the copy
  (Chebyshev radius, clipped at the border, Gaussian weights on the Euclidean distance);
* a survey of ``n`` sub-cells of a cell holding ``k`` instances multiplies the joint by the
  Binomial likelihood ``C(n, k) p^k (1 - p)^(n - k)``, ``p`` the density (given a cell
  variable of that cell, or constant).

The joint is the product of all these factors; the enumeration sums it over every
assignment (``itertools.product``) consistent with the evidence.  Two exact savings keep the
Mars pack within reach, both textbook facts: copies that are neither evidence, targets nor
ancestors of those are dropped (they sum to one), and given all cell copies, the instances
are independent of each other, so each instance's copies are summed on their own.
"""

from __future__ import annotations

import itertools
import math
from dataclasses import dataclass, field
from typing import Any

import yaml

__all__ = [
    "TemplateVariable", "Template", "Tiling", "Enumeration", "read_template", "name_of",
    "enumerate_tiling", "template_tiling", "template_name", "template_copy", "MAX_CONFIGURATIONS",
]

#: Largest number of joint configurations the enumeration accepts.
MAX_CONFIGURATIONS = 2_000_000

Cell = tuple[int, int]


# -- the template, read from the YAML text -----------------------------------------------
@dataclass(frozen=True)
class TemplateVariable:
    """A template variable as written in the file.

    ``table[config]`` is the distribution over ``states`` for the parent state indices
    ``config`` (in the order of ``parents``); ``kernel`` is (parent, sigma, radius) or None.
    """

    name: str
    states: tuple[str, ...]
    parents: tuple[str, ...]
    plate: str
    table: dict[tuple[int, ...], tuple[float, ...]]
    kernel: tuple[str, float, int] | None = None


@dataclass(frozen=True)
class Template:
    """Variables by name and instance plates with their densities.

    ``densities[plate]`` is (given, {given state: p}) or (None, {"": p}).
    """

    variables: dict[str, TemplateVariable]
    plates: tuple[str, ...]
    densities: dict[str, tuple[str | None, dict[str, float]]] = field(default_factory=dict)

    def children(self, name: str) -> list[str]:
        return [v.name for v in self.variables.values() if name in v.parents]


def _text(value: Any) -> str:
    """A YAML scalar as the name it stands for (yes/no read as booleans mean the words)."""
    if value is True:
        return "true"
    if value is False:
        return "false"
    return str(value)


def _states(spec: Any) -> tuple[str, ...]:
    items = list(spec) if isinstance(spec, (list, dict)) else []
    return tuple(_text(s) for s in items)


def _distribution(spec: Any, states: tuple[str, ...]) -> tuple[float, ...]:
    if isinstance(spec, dict):
        by_name = {_text(k): float(v) for k, v in spec.items()}
        assert set(by_name) == set(states), (by_name, states)
        return tuple(by_name[s] for s in states)
    assert isinstance(spec, list) and len(spec) == len(states), (spec, states)
    return tuple(float(v) for v in spec)


def _table(spec: dict[str, Any], states: tuple[str, ...], parent_states: list[tuple[str, ...]]
           ) -> dict[tuple[int, ...], tuple[float, ...]]:
    if not parent_states:
        return {(): _distribution(spec["prior"], states)}
    cpt = spec["cpt"]
    configs = list(itertools.product(*[range(len(s)) for s in parent_states]))
    table: dict[tuple[int, ...], tuple[float, ...]] = {}
    if isinstance(cpt, list):  # array form: one row per configuration, last parent fastest
        assert len(cpt) == len(configs)
        for config, row in zip(configs, cpt):
            table[config] = _distribution(row, states)
        return table

    def walk(node: Any, config: tuple[int, ...]) -> None:
        depth = len(config)
        if depth == len(parent_states):
            table[config] = _distribution(node, states)
            return
        for key, child in node.items():
            walk(child, (*config, parent_states[depth].index(_text(key))))

    walk(cpt, ())
    assert sorted(table) == configs
    return table


def read_template(text: str) -> Template:
    """Read the template of a knowledge file from its YAML text."""
    doc = yaml.safe_load(text)
    raw: dict[str, dict[str, Any]] = {}
    for name, spec in doc["variables"].items():
        raw[name] = dict(spec, plate=spec.get("plate", "cell"))
    for sensor in (doc.get("sensors") or {}).values():
        for name, spec in sensor["readings"].items():
            measured = doc["variables"][spec["measures"]]
            raw[name] = dict(spec, parents=[spec["measures"]], plate=measured.get("plate", "cell"),
                             states=spec.get("states", measured["states"]))
    states = {name: _states(spec["states"]) for name, spec in raw.items()}
    variables = {}
    for name, spec in raw.items():
        parents = spec.get("parents") or []
        parents = [parents] if isinstance(parents, str) else list(parents)
        k = spec.get("kernel")
        kernel = (k["parent"], float(k["sigma"]), int(k["radius"])) if k else None
        variables[name] = TemplateVariable(
            name, states[name], tuple(parents), spec["plate"],
            _table(spec, states[name], [states[p] for p in parents]), kernel)
    plates = tuple(p for p in (doc.get("plates") or {}) if p != "cell")
    densities = {}
    for plate in plates:
        d = (doc["plates"][plate] or {}).get("density")
        if d is None:
            continue
        given = d.get("given")
        prob = d["probability"]
        densities[plate] = ((given, {_text(s): float(p) for s, p in prob.items()}) if given
                            else (None, {"": float(prob)}))
    return Template(variables, plates, densities)


# -- the tiling ----------------------------------------------------------------------------
@dataclass
class Tiling:
    """A grid with instances, repeated readings and density surveys.

    ``instances[(plate, cell)]``: instances of ``plate`` in ``cell``;
    ``readings[(variable, cell, instance)]``: copies of a reading (default 1);
    ``surveys[(plate, cell)]``: sub-cells of ``cell`` searched for instances of ``plate``.
    """

    rows: int
    cols: int
    instances: dict[tuple[str, Cell], int] = field(default_factory=dict)
    readings: dict[tuple[str, Cell, int | None], int] = field(default_factory=dict)
    surveys: dict[tuple[str, Cell], int] = field(default_factory=dict)


def name_of(variable: str, cell: Cell, instance: int | None = None, reading: int = 0) -> str:
    """``X[r,c]``, ``X[r,c,#i]``, with ``@k`` appended for the k-th repeated reading (k >= 1)."""
    inside = f"{cell[0]},{cell[1]}" + ("" if instance is None else f",#{instance}")
    return f"{variable}[{inside}]" + (f"@{reading}" if reading else "")


def _window(cell: Cell, rows: int, cols: int, sigma: float, radius: int) -> list[tuple[Cell, float]]:
    """Cells within Chebyshev distance ``radius`` of ``cell`` inside the grid, Gaussian weights."""
    r0, c0 = cell
    cells = [(r, c) for r in range(rows) for c in range(cols)
             if max(abs(r - r0), abs(c - c0)) <= radius]
    raw = [math.exp(-((r - r0) ** 2 + (c - c0) ** 2) / (2 * sigma * sigma)) for r, c in cells]
    total = sum(raw)
    return [(cell_j, w / total) for cell_j, w in zip(cells, raw)]


@dataclass(frozen=True)
class _Copy:
    """One node of the tiled network and how to compute P(node | its parents)."""

    name: str
    var: TemplateVariable
    group: tuple[str, Cell, int] | None  # (plate, cell, instance), None for cell copies
    # per template parent: [(parent node name, weight), ...] (one entry without a kernel)
    parents: tuple[tuple[tuple[str, float], ...], ...]

    def probability(self, state: int, values: dict[str, int]) -> float:
        # P(X = state | parents) = sum over the kernel window (if any) of w_j P(X | L_j, U)
        total = 0.0
        for choice in itertools.product(*self.parents):
            weight = math.prod(w for _, w in choice)
            config = tuple(values[n] for n, _ in choice)
            total += weight * self.var.table[config][state]
        return total


def _copies(template: Template, tiling: Tiling) -> dict[str, _Copy]:
    cells = [(r, c) for r in range(tiling.rows) for c in range(tiling.cols)]
    out: dict[str, _Copy] = {}
    for cell in cells:
        for var in template.variables.values():
            instances: list[int | None] = (
                [None] if var.plate == "cell" else list(range(tiling.instances.get((var.plate, cell), 0))))
            for inst in instances:
                parents = []
                for p in var.parents:
                    pv = template.variables[p]
                    if var.kernel is not None and var.kernel[0] == p:
                        win = _window(cell, tiling.rows, tiling.cols, var.kernel[1], var.kernel[2])
                        parents.append(tuple((name_of(p, cj), w) for cj, w in win))
                    elif pv.plate == "cell":
                        parents.append(((name_of(p, cell), 1.0),))
                    else:
                        parents.append(((name_of(p, cell, inst), 1.0),))
                n = tiling.readings.get((var.name, cell, inst), 1)
                assert n == 1 or not template.children(var.name), f"{var.name} is not a leaf reading"
                group = None if inst is None else (var.plate, cell, inst)
                for k in range(n):
                    name = name_of(var.name, cell, inst, k)
                    out[name] = _Copy(name, var, group, tuple(parents))
    return out


def _ancestral(copies: dict[str, _Copy], wanted: set[str]) -> set[str]:
    keep: set[str] = set()
    todo = list(wanted)
    while todo:
        n = todo.pop()
        if n in keep:
            continue
        keep.add(n)
        todo.extend(p for choice in copies[n].parents for p, _ in choice)
    return keep


# -- the enumeration -----------------------------------------------------------------------
@dataclass
class Enumeration:
    """P(evidence) and the posterior marginal of each target: ``marginals[node][state]``."""

    p_evidence: float
    marginals: dict[str, dict[str, float]]


def _survey_factors(template: Template, tiling: Tiling) -> list[tuple[str | None, dict[str, float]]]:
    """Per survey: (given node or None, {given state: Binomial(k; n, p(state))})."""
    out = []
    for (plate, cell), n in tiling.surveys.items():
        if plate not in template.densities:
            continue
        k = tiling.instances.get((plate, cell), 0)
        given, probs = template.densities[plate]
        lik = {s: math.comb(n, k) * p**k * (1 - p) ** (n - k) for s, p in probs.items()}
        out.append((None if given is None else name_of(given, cell), lik))
    return out


def _check_query(copies: dict[str, _Copy], evidence: dict[str, str], targets: list[str]) -> None:
    for n, s in evidence.items():
        if n not in copies:
            raise KeyError(n)
        if s not in copies[n].var.states:
            raise ValueError(f"{n} has no state {s!r}")
    for t in targets:
        if t not in copies:
            raise KeyError(t)
        if t in evidence:
            raise ValueError(f"{t} is both a target and evidence")


def enumerate_tiling(template: Template, tiling: Tiling, evidence: dict[str, str],
                     targets: list[str] | None = None) -> Enumeration:
    """Exact P(evidence) and posterior marginals by summing the joint of the tiling.

    Parameters
    ----------
    template : Template
        From :func:`read_template`.
    tiling : Tiling
        Grid, instances, repeated readings and surveys.
    evidence : dict
        Node name -> observed state name.
    targets : list of str, optional
        Nodes whose posterior is wanted; default every node that is not evidence.
    """
    copies = _copies(template, tiling)
    if targets is None:
        targets = [n for n in copies if n not in evidence]
    _check_query(copies, evidence, targets)
    surveys = _survey_factors(template, tiling)
    wanted = set(evidence) | set(targets) | {g for g, _ in surveys if g is not None}
    keep = _ancestral(copies, wanted)
    fixed = {n: copies[n].var.states.index(s) for n, s in evidence.items()}

    cell_free = [n for n in copies if n in keep and copies[n].group is None and n not in fixed]
    groups: dict[tuple[str, Cell, int], list[str]] = {}
    for n in copies:
        group = copies[n].group
        if n in keep and group is not None:
            groups.setdefault(group, []).append(n)
    n_cell = math.prod(len(copies[n].var.states) for n in cell_free)
    n_groups = sum(math.prod(len(copies[n].var.states) for n in g if n not in fixed)
                   for g in groups.values())
    assert n_cell * (1 + n_groups) <= MAX_CONFIGURATIONS, (
        f"too many configurations to enumerate: {n_cell} x {1 + n_groups}")

    marg = {t: [0.0] * len(copies[t].var.states) for t in targets}
    total = 0.0
    for config in itertools.product(*[range(len(copies[n].var.states)) for n in cell_free]):
        values = dict(fixed)
        values.update(zip(cell_free, config))
        weight = math.prod(copies[n].probability(values[n], values)
                           for n in copies if n in keep and copies[n].group is None)
        for given, lik in surveys:
            weight *= lik[""] if given is None else lik[copies[given].var.states[values[given]]]
        sums = {g: _sum_group(copies, members, values, fixed, set(marg)) for g, members in groups.items()}
        z_all = weight * math.prod(z for z, _ in sums.values())
        total += z_all
        for t in targets:
            if copies[t].group is None:
                marg[t][values[t]] += z_all
        for g, (z_g, m_g) in sums.items():
            rest = weight * math.prod(z for h, (z, _) in sums.items() if h != g)
            for t, row in m_g.items():
                for i, p in enumerate(row):
                    marg[t][i] += rest * p
    if total <= 0.0:
        raise ZeroDivisionError("the evidence has probability zero")
    marginals = {t: {s: marg[t][i] / total for i, s in enumerate(copies[t].var.states)} for t in targets}
    return Enumeration(total, marginals)


def _sum_group(copies: dict[str, _Copy], members: list[str], cell_values: dict[str, int],
               fixed: dict[str, int], wanted: set[str]) -> tuple[float, dict[str, list[float]]]:
    """Sum one instance's copies given the cell copies.

    Returns its total weight and, for each target among its copies, the weight of each state.
    """
    free = [n for n in members if n not in fixed]
    targets = [n for n in members if n in wanted]
    rows = {t: [0.0] * len(copies[t].var.states) for t in targets}
    z = 0.0
    for config in itertools.product(*[range(len(copies[n].var.states)) for n in free]):
        values = dict(cell_values)
        values.update({n: fixed[n] for n in members if n in fixed})
        values.update(zip(free, config))
        w = math.prod(copies[n].probability(values[n], values) for n in members)
        z += w
        for t in targets:
            rows[t][values[t]] += w
    return z, rows


# -- the template as a 1 x 1 tiling --------------------------------------------------------
def template_tiling(template: Template) -> Tiling:
    """The template network as a tiling: one cell, one instance of every instance plate."""
    return Tiling(1, 1, {(p, (0, 0)): 1 for p in template.plates})


def template_name(node: str) -> str:
    """The template node of a copy in :func:`template_tiling` (``X[0,0]`` or ``X[0,0,#0]`` -> ``X``)."""
    for suffix in ("[0,0]", "[0,0,#0]"):
        if node.endswith(suffix):
            return node[: -len(suffix)]
    raise ValueError(f"{node} is not a copy of the 1 x 1 template tiling")


def template_copy(template: Template, variable: str) -> str:
    """The copy of a template variable in :func:`template_tiling` (the inverse of :func:`template_name`)."""
    plate = template.variables[variable].plate
    return name_of(variable, (0, 0), None if plate == "cell" else 0)
