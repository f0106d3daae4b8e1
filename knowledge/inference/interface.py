"""What planners, sensors and rollouts may use of a belief: typed interfaces both engines satisfy.

:class:`PlannerBelief` is the interface of a belief as the planners (``geoplan/planners``) and
the sensors (``geoplan/sensors.py``) see it: views (entropy, marginals), trials, updates,
surveys, and draws from the predictive.  Both engines,
:class:`~knowledge.inference.Belief` (the tree engine) and
:class:`~knowledge.inference.ClusterBelief` (the general engine), satisfy it (mypy checks it
statically in tests/test_belief_interface.py; the protocols are ``runtime_checkable``, so
``isinstance(b, PlannerBelief)`` checks that the members exist).

The compiled rollouts work on an engine's own arrays; what they read besides
:class:`PlannerBelief` is :class:`CompiledTreeBelief` (:mod:`geoplan.planners._rollout`) and
:class:`CompiledClusterBelief` (:mod:`geoplan.planners._rollout_cluster`).  Nothing outside
``knowledge.inference`` reads a belief's private attributes.

This module also holds the small types both engines share: :data:`Reading`, :data:`Cell`,
:class:`BPResult`.
"""

from __future__ import annotations

from contextlib import AbstractContextManager
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any, Mapping, Protocol, Sequence, Union, runtime_checkable

import numpy as np

if TYPE_CHECKING:  # pragma: no cover
    from ..language import KnowledgeModel
    from .tree_arrays import PlanArrays, ScratchArrays, StateArrays

__all__ = ["Reading", "Cell", "BPResult", "PlannerBelief", "CompiledTreeBelief", "CompiledClusterBelief"]

#: A reading: a state name, a state index, or a likelihood vector over the states.
Reading = Union[str, int, Sequence[float], np.ndarray]

#: A location cell, (row, col).
Cell = tuple[int, int]


@dataclass(frozen=True)
class BPResult:
    """Outcome of ``refine`` and ``converge`` (loopy belief propagation)."""

    iterations: int
    converged: bool
    max_change: float


@runtime_checkable
class PlannerBelief(Protocol):
    """A belief as planners and sensors use it (docs/model.md sections 8 and 12).

    Cells are ``(row, col)``; ``instance`` is the index of an instance within its cell (from
    :meth:`add_instance`); a planner that simulates readings does so inside :meth:`trial`
    (or on a :meth:`copy`) and leaves the belief as it found it.
    """

    #: ``"tree"`` or ``"cluster"``: which engine (the compiled rollouts differ by engine)
    engine: str
    #: the knowledge model the belief is over
    model: KnowledgeModel
    #: the engine's compiled plan (read only; its layout is the engine's own)
    plan: Any

    @property
    def rows(self) -> int:
        """Rows of the grid."""

    @property
    def cols(self) -> int:
        """Columns of the grid."""

    @property
    def target(self) -> str:
        """The (first) target variable."""

    @property
    def targets(self) -> list[str]:
        """Every target variable: the ones whose joint entropy a mission reduces."""

    @property
    def is_exact(self) -> bool:
        """Whether the belief reported is exact inference (docs/model.md section 8.7)."""

    # -- views -------------------------------------------------------------------------------
    def entropy(self) -> float:
        """Joint entropy of the targets in bits (the sum of their marginal entropies)."""

    def marginal(self, variable: str, cell: Cell, instance: int | None = None) -> np.ndarray:
        """Marginal of one copy of a latent variable, shape (K,)."""

    def marginals_flat(self, target: str | None = None) -> np.ndarray:
        """Marginals of a target (default: the first), shape (rows * cols, K)."""

    def has_density(self, plate: str) -> bool:
        """Whether unseen instances of ``plate`` can be sampled (the plate has a density model)."""

    def n_instances(self, plate: str, cell: Cell) -> int:
        """How many instances of ``plate`` the belief holds in ``cell``."""

    def instances(self, plate: str) -> list[tuple[Cell, int]]:
        """Every instance of ``plate`` as ``(cell, index)``, cells in row-major order."""

    def copy(self) -> PlannerBelief:
        """An independent copy."""

    # -- structure and evidence --------------------------------------------------------------
    def trial(self, local: bool = False) -> AbstractContextManager[Any]:
        """A ``with`` block whose changes are undone on leaving it (``local``: the general
        engine's cheap local updates, as its compiled rollout makes them)."""

    def add_instance(self, plate: str, cell: Cell) -> int:
        """Add an instance of ``plate`` in ``cell``; its index in the cell."""

    def add_instances(self, plate: str, cell: Cell, n: int) -> list[int]:
        """Add ``n`` instances of ``plate`` to ``cell``; their indices."""

    def update(self, variable: str, cell: Cell, value: Reading, instance: int | None = None) -> float:
        """Fold one reading in; the change of the targets' joint entropy (bits)."""

    def update_view(self, cell: Cell, readings: Mapping[str, Reading], instance: int | None = None) -> float:
        """Fold several readings of one instance (or one cell) in, all or nothing."""

    def survey(self, plate: str, cell: Cell, subcells: int, found: int | None = None,
               detection: float = 1.0, false_detection: float = 0.0) -> float:
        """Record a search of ``subcells`` sub-cells of ``cell`` for ``plate`` and its detections."""

    def may_be_clutter(self, plate: str, cell: Cell, instance: int, detection: float,
                       false_detection: float) -> None:
        """Declare an instance a detection that may be clutter (before its readings)."""

    # -- the predictive ----------------------------------------------------------------------
    def sample_readings(self, cell: Cell, variables: Sequence[str], rng: np.random.Generator,
                        instance: int | None = None) -> dict[str, int]:
        """One reading of each of ``variables`` drawn from the predictive (the belief does not change)."""

    def sample_and_update(self, plate: str, members: Sequence[tuple[Cell, int]], variables: Sequence[str],
                          rng: np.random.Generator) -> tuple[np.ndarray, float]:
        """Draw readings of each instance in turn, folding each in before the next is drawn."""

    def sample_instance_counts(self, plate: str, cells: Sequence[Cell], subcells: Sequence[int],
                               rng: np.random.Generator) -> np.ndarray:
        """How many instances of ``plate`` unsearched sub-cells of each cell hold, drawn."""

    def sample_detections(self, plate: str, cells: Any, subcells: Any, rng: Any, detection: float = 1.0,
                          false_detection: float = 0.0) -> tuple[Any, Any]:
        """Per cell, real detections and clutter among new searched sub-cells, drawn."""


@runtime_checkable
class CompiledTreeBelief(PlannerBelief, Protocol):
    """What :mod:`geoplan.planners._rollout` reads of a tree-engine belief besides
    :class:`PlannerBelief`: the unit copies' arrays, which it changes and restores."""

    #: unit copies in use
    n_copies: int
    #: per copy: evidence of each unit node, messages to the window, window factor
    lam: np.ndarray
    msg: np.ndarray
    gst: np.ndarray

    @property
    def instance_copies(self) -> Mapping[tuple[str, Cell], list[list[int]]]:
        """Per (plate, cell), the unit copies of each instance, root unit first (read only)."""

    @property
    def cell_units(self) -> Mapping[tuple[int, Cell], int]:
        """The copy of each cell-plate unit made so far, by (unit type, cell) (read only)."""

    def reserve(self, capacity: int) -> None:
        """Room for ``capacity`` unit copies without reallocating."""

    def kernel_arrays(self) -> tuple[StateArrays, PlanArrays, ScratchArrays]:
        """The compiled kernels' named tuples ``(S, P, W)``: state, plan and scratch
        (:mod:`knowledge.inference.tree_arrays`)."""


@runtime_checkable
class CompiledClusterBelief(PlannerBelief, Protocol):
    """What :mod:`geoplan.planners._rollout_cluster` reads of a general-engine belief besides
    :class:`PlannerBelief`: the factor graph's arrays, which it changes and restores."""

    #: factors and edges in use
    n_f: int
    n_e: int
    #: the tolerance of updates inside trials
    trial_tol: float
    logloc: np.ndarray
    bel: np.ndarray
    ent: np.ndarray
    fh: np.ndarray
    fk: np.ndarray
    fp: np.ndarray
    fkp: np.ndarray
    G: np.ndarray
    mh: np.ndarray
    mw: np.ndarray
    inq: np.ndarray
    queue: np.ndarray
    head: np.ndarray
    enext: np.ndarray
    ef: np.ndarray
    eslot: np.ndarray

    @property
    def instance_ids(self) -> Mapping[tuple[str, Cell], list[int]]:
        """Per (plate, cell), the id of each instance (read only)."""

    def reserve(self, capacity: int) -> None:
        """Room for ``capacity`` factors without reallocating."""

    def reserve_instances(self, plate: str, capacity: int) -> None:
        """Room for ``capacity`` instances of ``plate`` in :meth:`instance_lam`."""

    def instance_lam(self, plate: str) -> np.ndarray:
        """The instances' log-likelihood rows of ``plate`` (the live array)."""

    def instance_factors(self, plate: str) -> np.ndarray:
        """The factor of each instance of ``plate``, by instance id (a copy)."""
