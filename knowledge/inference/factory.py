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
from .cluster_exact import MAX_ENTRIES, exact_fits, exact_layout, joint_entries
from .cluster_plan import cluster_unsupported_reason
from .cluster_state import cluster_plan_for
from .plan import unsupported_reason

__all__ = ["new_belief", "engine_for", "exact_on", "AnyBelief", "ENGINES"]

AnyBelief = Union[Belief, ClusterBelief]
ENGINES = ("auto", "tree", "cluster", "loopy")


def engine_for(model: KnowledgeModel, engine: str = "auto") -> str:
    """The engine ``new_belief`` uses for ``model``: 'tree' or 'cluster' ('loopy' is the general
    engine with its exact solver off)."""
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
    return "cluster" if engine == "loopy" else engine


def exact_on(model: KnowledgeModel, rows: int, cols: int) -> bool:
    """Whether the general engine solves ``model`` on ``rows`` x ``cols`` exactly (docs/model.md
    section 8.7): kernels close loops, and the exact computation fits the grid."""
    if cluster_unsupported_reason(model) is not None:
        return False
    if joint_entries(cluster_plan_for(model, 1, 1), rows * cols) > MAX_ENTRIES:
        return False  # decided without compiling the grid's plan
    plan = cluster_plan_for(model, rows, cols)
    return bool(exact_layout(plan).link_vars) and exact_fits(plan)


def new_belief(model: KnowledgeModel, rows: int, cols: int, engine: str = "auto", capacity: int = 1024,
               exact: bool | None = None) -> AnyBelief:
    """A belief over ``model`` tiled on ``rows`` x ``cols``, on the engine that fits (see :func:`engine_for`).

    ``exact`` (general engine): None solves exactly where the grid is small enough and takes
    loopy belief propagation elsewhere, True requires exact inference, False never uses it;
    ``engine="loopy"`` is the general engine with ``exact=False``.  With ``engine="auto"`` a
    grid the general engine solves exactly takes the general engine (the tree engine is loopy
    BP throughout)."""
    if engine == "loopy":
        if exact:
            raise KnowledgeError("engine='loopy' never solves exactly; use engine='cluster' with exact=True")
        exact = False
    chosen = engine_for(model, engine)
    if engine == "auto" and chosen == "tree" and (exact or (exact is None and exact_on(model, rows, cols))):
        chosen = "cluster"  # exact=True: the general engine says whether it fits
    if chosen == "tree":
        if exact:
            raise KnowledgeError("the tree engine does not solve exactly; use engine='cluster' (or 'auto') with "
                                 "exact=True")
        return Belief(model, rows, cols, capacity=capacity)
    return ClusterBelief(model, rows, cols, capacity=capacity, exact=exact)
