"""The choice of engine: the tree engine where it applies, the general engine elsewhere.

Both keep the same beliefs at their converged fixed point (tests/test_engine_general.py
checks this on the Mars pack and on random tree templates); the tree engine is faster and
its compiled rollouts serve the MCTS planner.
"""

from __future__ import annotations

from typing import Union

from ..errors import KnowledgeError
from ..language import KnowledgeModel
from .belief import Belief
from .cluster import ClusterBelief
from .cluster_plan import cluster_unsupported_reason
from .plan import unsupported_reason

__all__ = ["new_belief", "engine_for", "AnyBelief", "ENGINES"]

AnyBelief = Union[Belief, ClusterBelief]
ENGINES = ("auto", "tree", "cluster")


def engine_for(model: KnowledgeModel, engine: str = "auto") -> str:
    """The engine ``new_belief`` uses for ``model``: 'tree' or 'cluster'."""
    if engine not in ENGINES:
        raise KnowledgeError(f"unknown engine '{engine}'; choose one of {', '.join(ENGINES)}")
    if engine == "auto":  # decided once per model (compiling a 1 x 1 plan is not free)
        cache = model.__dict__.setdefault("_engine_choice", {})
        if "auto" not in cache:
            cache["auto"] = "tree" if unsupported_reason(model) is None else "cluster"
        return str(cache["auto"])
    if engine == "tree":
        why = unsupported_reason(model)
        if why is not None:
            raise KnowledgeError(f"the tree engine cannot run '{model.name}': {why}")
    else:
        why = cluster_unsupported_reason(model)
        if why is not None:
            raise KnowledgeError(f"the general engine cannot run '{model.name}': {why}")
    return engine


def new_belief(model: KnowledgeModel, rows: int, cols: int, engine: str = "auto", capacity: int = 1024) -> AnyBelief:
    """A belief over ``model`` tiled on ``rows`` x ``cols``, on the engine that fits (see :func:`engine_for`)."""
    if engine_for(model, engine) == "tree":
        return Belief(model, rows, cols, capacity=capacity)
    return ClusterBelief(model, rows, cols, capacity=capacity)
