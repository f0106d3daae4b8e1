"""Evidence given by node name (``Z_colour[1,2,#0]@1=light``) applied to a :class:`Belief`."""

from __future__ import annotations

from typing import Mapping

import numpy as np

from ..errors import InferenceError
from ..language import CELL
from ..names import parse_node_name
from .factory import AnyBelief

__all__ = ["apply_evidence", "marginal_by_name"]


def _locate(belief: AnyBelief, name: str) -> tuple[str, tuple[int, int], int | None]:
    try:
        parsed = parse_node_name(name)
    except ValueError as exc:
        raise InferenceError(str(exc)) from None
    model = belief.model
    if parsed.variable not in model.variables:
        raise InferenceError(f"unknown variable '{parsed.variable}' in '{name}'")
    cell = parsed.cell if parsed.cell is not None else (0, 0)
    plate = model.variables[parsed.variable].plate
    inst = parsed.instance
    if plate != CELL:
        if inst is None:
            inst = 0 if parsed.cell is None else None
        if inst is None:
            raise InferenceError(f"'{parsed.variable}' lives on plate '{plate}': name the instance, e.g. "
                                 f"'{parsed.variable}[{cell[0]},{cell[1]},#0]'")
        while belief.n_instances(plate, cell) <= inst:
            belief.add_instance(plate, cell)
    elif inst is not None:
        raise InferenceError(f"'{parsed.variable}' is a cell variable and has no instance index")
    return parsed.variable, cell, inst


def apply_evidence(belief: AnyBelief, evidence: Mapping[str, str]) -> float:
    """Fold evidence in, in the order given; instances named in it are created.

    Template names without a cell (``Z_colour``) mean cell (0, 0) and instance 0.
    Returns the total entropy change of the targets (bits).
    """
    dh = 0.0
    for name, state in evidence.items():
        var, cell, inst = _locate(belief, name)
        dh += belief.update(var, cell, state, instance=inst)
    return dh


def marginal_by_name(belief: AnyBelief, name: str) -> dict[str, float]:
    """``{state: probability}`` of a named latent node."""
    var, cell, inst = _locate(belief, name)
    m = belief.marginal(var, cell, inst)
    states = belief.model.variables[var].states
    return {s: float(p) for s, p in zip(states, np.asarray(m)[: len(states)])}
