"""Inference over tiled networks: the online belief, loopy BP, exact references and metrics."""

from .belief import Belief, BPResult, Reading
from .interface import CompiledClusterBelief, CompiledTreeBelief, PlannerBelief
from .metrics import accuracy_score, entropy_bits, information_gain, joint_entropy
from .plan import OnlinePlan, compile_plan, unsupported_reason
from .cluster import ClusterBelief
from .cluster_plan import cluster_unsupported_reason
from .factory import AnyBelief, engine_for, new_belief

__all__ = [
    # the online engine
    "Belief", "BPResult", "Reading", "OnlinePlan", "compile_plan", "unsupported_reason",
    # the general engine and the choice between the two
    "ClusterBelief", "cluster_unsupported_reason", "new_belief", "engine_for", "AnyBelief",
    # what planners and rollouts use of a belief
    "PlannerBelief", "CompiledTreeBelief", "CompiledClusterBelief",
    # metrics
    "entropy_bits", "joint_entropy", "information_gain", "accuracy_score",
]
