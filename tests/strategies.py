"""Hypothesis strategies: random valid knowledge files and small tilings of them.

The generated networks are tiny on purpose (1-4 cell variables, an optional instance plate
with 1-3 variables, 2-3 states each, at most two parents) so that :mod:`oracle` can
enumerate their joint on grids up to 2 x 2 or 1 x 3.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import yaml
from hypothesis import strategies as st

from oracle import Template, Tiling, name_of, read_template

__all__ = ["GeneratedModel", "knowledge_models", "tilings", "template_evidence", "GRIDS", "BUDGET"]

#: Grids a tiling may use, smallest first.
GRIDS = ((1, 1), (1, 2), (2, 1), (1, 3), (2, 2))
#: Largest enumeration cost (joint configurations of the cell copies times one plus those
#: of all instances) a generated tiling may have.
BUDGET = 30000

_VARIABLE_NAMES = ("L", "B", "soil", "Leaf.colour", "_hidden", "x-1", "T2", "moisture", "A_b")
_PLATE_NAMES = ("rock", "plant", "item")
_READING_NAMES = ("Z", "U_uv", "cam.tone", "Zb")
_STATE_SETS = (
    ("s0", "s1", "s2"),
    ("low", "medium", "high"),
    ("dry", "wet", "flooded"),
    ("0-5", ">100", "very high"),  # freer state names (quoted by the YAML writer)
    ("yes", "no", "maybe"),        # YAML 1.1 booleans when unquoted
)


@dataclass(frozen=True)
class GeneratedModel:
    """A generated knowledge file: its YAML ``text`` and the plain ``data`` it was dumped from."""

    text: str
    data: dict[str, Any]

    @property
    def template(self) -> Template:
        return read_template(self.text)


@st.composite
def _distribution(draw: st.DrawFn, states: tuple[str, ...]) -> dict[str, float] | list[float]:
    """Probabilities w_i / sum(w) from integer weights; the last is 1 - the others."""
    weights = draw(st.lists(st.integers(1, 9), min_size=len(states), max_size=len(states)))
    total = sum(weights)
    probs = [w / total for w in weights[:-1]]
    probs.append(1.0 - math.fsum(probs))
    if draw(st.booleans()):
        return dict(zip(states, probs))
    return probs


@st.composite
def _table(draw: st.DrawFn, states: tuple[str, ...], parent_states: list[tuple[str, ...]]) -> dict[str, Any]:
    """A ``prior`` (no parents) or a ``cpt`` in the keyed or the array form."""
    if not parent_states:
        return {"prior": draw(_distribution(states))}
    if draw(st.booleans()):  # array form: rows in the order where the last parent varies fastest
        n_rows = math.prod(len(s) for s in parent_states)
        return {"cpt": [draw(_distribution(states)) for _ in range(n_rows)]}

    def keyed(depth: int) -> dict[str, Any]:
        if depth == len(parent_states) - 1:
            return {s: draw(_distribution(states)) for s in parent_states[depth]}
        return {s: keyed(depth + 1) for s in parent_states[depth]}

    return {"cpt": keyed(0)}


@st.composite
def _states(draw: st.DrawFn) -> tuple[str, ...]:
    names = draw(st.sampled_from(_STATE_SETS))
    return names[: draw(st.integers(2, 3))]


@st.composite
def knowledge_models(draw: st.DrawFn) -> GeneratedModel:
    """A random valid knowledge file (see the module docstring for its size)."""
    n_cell = draw(st.integers(1, 4))
    n_inst = draw(st.integers(0, 3))
    names = draw(st.lists(st.sampled_from(_VARIABLE_NAMES), min_size=n_cell + n_inst,
                          max_size=n_cell + n_inst, unique=True))
    cell_vars, inst_vars = names[:n_cell], names[n_cell:]
    plate = draw(st.sampled_from(_PLATE_NAMES)) if inst_vars else None
    states: dict[str, tuple[str, ...]] = {}
    variables: dict[str, dict[str, Any]] = {}
    for i, name in enumerate(names):
        on_cell = i < n_cell
        candidates = names[:i] if on_cell else cell_vars + names[n_cell:i]
        parents = draw(st.lists(st.sampled_from(candidates), max_size=2, unique=True)) if candidates else []
        states[name] = draw(_states())
        spec: dict[str, Any] = {}
        if i == 0:
            spec["role"] = "target"
        elif draw(st.booleans()):  # targets live on the cell plate
            spec["role"] = draw(st.sampled_from(("target", "latent", "observable") if on_cell
                                                else ("latent", "observable")))
        if not on_cell:
            spec["plate"] = plate
        spec["states"] = list(states[name])
        if parents:
            spec["parents"] = parents
        spec.update(draw(_table(states[name], [states[p] for p in parents])))
        cell_parents = [p for p in parents if p in cell_vars]
        one_per_plate = on_cell or not any("kernel" in variables[q] for q in inst_vars if q in variables)
        if cell_parents and one_per_plate and draw(st.booleans()):  # one kernel per instance plate
            spec["kernel"] = {"parent": draw(st.sampled_from(cell_parents)), "type": "gaussian",
                              "sigma": draw(st.floats(0.3, 3.0)), "radius": draw(st.integers(0, 2))}
        variables[name] = spec
    # a reading of an instance (an observable leaf) depends on the instance's own variables only
    has_child = {p for spec in variables.values() for p in spec.get("parents", [])}
    for name in inst_vars:
        spec = variables[name]
        if spec.get("role") == "observable" and name not in has_child and \
                any(p in cell_vars for p in spec.get("parents", [])):
            spec["role"] = "latent"
    order = draw(st.permutations(names))  # declaration order is free
    data: dict[str, Any] = {"geoplan": 1, "domain": {"name": "generated", "version": "1"}}
    if plate is not None:
        pspec: dict[str, Any] = {"inside": "cell"}
        if draw(st.booleans()):
            if draw(st.booleans()):
                pspec["density"] = {"probability": draw(st.floats(0.05, 0.5))}
            else:
                latent = [v for v in cell_vars if variables[v].get("role") != "observable"]  # not a reading
                given = draw(st.sampled_from(latent))
                pspec["density"] = {"given": given, "probability": {
                    s: draw(st.floats(0.05, 0.5)) for s in states[given]}}
        data["plates"] = {plate: pspec}
    data["variables"] = {n: variables[n] for n in order}
    readings = draw(st.lists(st.tuples(st.sampled_from(_READING_NAMES), st.sampled_from(names)),
                             max_size=2, unique_by=lambda t: t[0]))
    if readings:
        specs = {}
        for rname, measures in readings:
            spec = {"measures": measures}
            own = states[measures]
            if draw(st.booleans()):
                own = draw(_states())
                spec["states"] = list(own)
            spec.update({"cpt": draw(_table(own, [states[measures]]))["cpt"]})
            specs[rname] = spec
        data["sensors"] = {"probe": {"readings": specs}}
    return GeneratedModel(yaml.safe_dump(data, sort_keys=False), data)


# -- tilings ---------------------------------------------------------------------------------
def repeatable(template: Template, data: dict[str, Any], name: str) -> bool:
    """Whether copies of ``name`` are readings that may be repeated: observable leaves."""
    spec = data["variables"].get(name)
    observable = spec is None or spec.get("role") == "observable"  # sensor readings are observable
    return observable and not template.children(name)


def _cost(template: Template, tiling: Tiling, data: dict[str, Any]) -> int:
    """Joint configurations of the cell copies times one plus those of every instance."""
    cells = tiling.rows * tiling.cols
    per_cell = math.prod(len(v.states) for v in template.variables.values() if v.plate == "cell")
    per_instance = {p: math.prod(len(v.states) for v in template.variables.values() if v.plate == p)
                    for p in template.plates}
    n_inst = sum(per_instance[p] * n for (p, _), n in tiling.instances.items())
    extra = math.prod(len(template.variables[v].states) ** (n - 1)
                      for (v, _, i), n in tiling.readings.items() if i is None)
    return per_cell**cells * extra * (1 + n_inst)


@st.composite
def tilings(draw: st.DrawFn, model: GeneratedModel, budget: int = BUDGET) -> tuple[Tiling, dict[str, str]]:
    """A small tiling of ``model`` (grid, instances, repeated readings, surveys) and random evidence.

    The evidence names copies of the tiling with random states; the density evidence is in
    ``tiling.surveys`` (the oracle's Binomial factor), not in the evidence.
    """
    template = model.template
    grids = [g for g in GRIDS if _cost(template, Tiling(*g), model.data) <= budget]
    # the largest grid that fits half of the time, so that kernels meet borders and neighbours
    rows, cols = grids[-1] if draw(st.booleans()) else draw(st.sampled_from(grids))
    tiling = Tiling(rows, cols)
    cells = [(r, c) for r in range(rows) for c in range(cols)]
    for plate in template.plates:
        for cell in cells:
            n = draw(st.integers(0, 2))
            trial = Tiling(rows, cols, {**tiling.instances, (plate, cell): n})
            if n and _cost(template, trial, model.data) <= budget:
                tiling.instances[(plate, cell)] = n
    copies: list[tuple[str, tuple[int, int], int | None]] = []
    for v in template.variables.values():
        for cell in cells:
            insts = [None] if v.plate == "cell" else list(range(tiling.instances.get((v.plate, cell), 0)))
            copies.extend((v.name, cell, i) for i in insts)
    for key in copies:
        if repeatable(template, model.data, key[0]) and draw(st.integers(0, 3)) == 0:
            trial = Tiling(rows, cols, tiling.instances, {**tiling.readings, key: 2})
            if _cost(template, trial, model.data) <= budget:
                tiling.readings[key] = 2
    for plate in template.densities:
        for cell in cells:
            if draw(st.booleans()):
                k = tiling.instances.get((plate, cell), 0)
                tiling.surveys[(plate, cell)] = k + draw(st.integers(0, 4))
    evidence: dict[str, str] = {}
    for name, cell, inst in copies:
        for k in range(tiling.readings.get((name, cell, inst), 1)):
            if draw(st.integers(0, 3)) == 0:
                evidence[name_of(name, cell, inst, k)] = draw(st.sampled_from(template.variables[name].states))
    return tiling, evidence


@st.composite
def template_evidence(draw: st.DrawFn, model: GeneratedModel) -> dict[str, str]:
    """Random evidence on the template network (nodes named as the template variables)."""
    out = {}
    for v in model.template.variables.values():
        if draw(st.integers(0, 2)) == 0:
            out[v.name] = draw(st.sampled_from(v.states))
    return out
