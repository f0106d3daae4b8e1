"""The state of a tree-engine belief: its arrays, its unit copies and the views of them.

:class:`TreeState` is the base of :class:`~knowledge.inference.belief.Belief`; the other
parts of the engine build on it: updates and marginals (:mod:`.belief`), surveys and clutter
(:mod:`.belief_surveys`), loopy BP (:mod:`.belief_bp`), draws from the predictive
(:mod:`.belief_sampling`), copies, saving and trials (:mod:`.belief_journal`).

The state (docs/model.md section 8):

- per cell, the target's evidence ``ev`` (its likelihood, with ``zc`` counting exact zeros),
  marginal ``marg`` and entropy ``ent``;
- per unit copy ``c < n_copies`` (an instance's unit, a cell's subtree, or one bare reading of
  the target), its type ``copy_type``, cell ``copy_cell``, the evidence of each unit node
  ``lam``, the messages to the targets of its kernel window ``msg`` and the window's factor
  on the unit root ``gst``;
- the registry: which copies hold which instance (``_instances``) and cell-plate unit
  (``_cell_units``), the surveys so far and their factor on the target, detections that may
  be clutter.

The compiled kernels (:mod:`knowledge.inference.kernels`) take these arrays as the named tuples
``S`` (state), ``P`` (the plan's arrays) and ``W`` (scratch) of :mod:`.tree_arrays`;
:meth:`TreeState.kernel_arrays` hands them out.
"""

from __future__ import annotations

from types import MappingProxyType
from typing import TYPE_CHECKING, Any, Mapping, cast

import numpy as np

from ..errors import InferenceError, KnowledgeError
from ..language import CELL, KnowledgeModel
from ..names import node_name
from . import kernels as _kernels
from .grid import GridViews
from .interface import Cell, Reading
from .plan import OnlinePlan, compile_plan
from .tree_arrays import PlanArrays, ScratchArrays, StateArrays

if TYPE_CHECKING:  # pragma: no cover
    from .belief_journal import _Journal

__all__ = ["TreeState"]

#: the compiled message rules (typed loosely: numba dispatchers take any arrays)
K: Any = _kernels


class TreeState(GridViews):
    """The arrays and registry of a tree-engine belief, and the views of them (see the module
    docstring; the parameters are those of :class:`~knowledge.inference.belief.Belief`)."""

    engine = "tree"
    #: the targets' marginals when :meth:`converge` last ran (set there)
    _conv_marg: np.ndarray
    #: the per-cell index of the copies whose window holds the cell (set by ``_copy_index``)
    _cidx: list[Any]

    def __init__(self, model: KnowledgeModel, rows: int, cols: int, capacity: int = 64,
                 plan: OnlinePlan | None = None) -> None:
        self.model = model
        if plan is None:  # compiled once per model and grid, kept with the model (plans are read-only)
            plans = model.__dict__.setdefault("_tree_plans", {})
            key = (int(rows), int(cols))
            if key not in plans:
                plans[key] = compile_plan(model, *key)
            plan = plans[key]
        self.plan = plan
        p = self.plan
        k, kmax, n = len(p.prior), p.kmax, p.n_cells
        width = p.win_idx.shape[2]
        self.ev = np.ones((n, k))
        self.zc = np.zeros((n, k), dtype=np.int64)
        self.marg = np.tile(p.prior, (n, 1))
        self.ent = np.full(n, float(K.entropy_bits(p.prior)))
        cap = max(int(capacity), 1)
        self.copy_type = np.zeros(cap, dtype=np.int64)
        self.copy_cell = np.zeros(cap, dtype=np.int64)
        self.lam = np.ones((cap, p.nmax, kmax))
        self.msg = np.ones((cap, width, k))
        self.gst = np.ones((cap, k))
        self.n_copies = 0
        self._instances: dict[tuple[str, Cell], list[list[int]]] = {}
        self._cell_units: dict[tuple[int, Cell], int] = {}
        self._surveys: dict[tuple[str, Cell], tuple[int, int]] = {}
        self._survey_factor: dict[Cell, np.ndarray] = {}
        #: surveys at detection rates other than (1, 0): per (plate, cell), ((d, f, n, k), ...)
        self._rated: dict[tuple[str, Cell], tuple[tuple[float, float, int, int], ...]] = {}
        #: detections that may be clutter, by root copy: (P(real), readings so far, factor on the root)
        self._clutter: dict[int, tuple[float, tuple[tuple[str, tuple[float, ...]], ...], tuple[float, ...]]] = {}
        self._journal: _Journal | None = None
        self._scratch()

    def _scratch(self) -> None:
        p = self.plan
        width, k, kmax = p.win_idx.shape[2], len(p.prior), p.kmax
        self._buf = np.zeros((p.nmax, kmax))
        self._saved = np.zeros((p.nmax, kmax))
        self._cav = np.zeros((width, max(kmax, 2 * k)))  # cavity and cavity evidence
        self._mu = np.zeros((width, k))
        self._expect = np.zeros(width)
        self._norm = np.zeros(width)
        self._g = np.zeros(k)
        self._tmp = np.zeros(k)
        self._states = np.zeros(p.nmax, dtype=np.int64)
        self._W = ScratchArrays(buf=self._buf, cav=self._cav, mu=self._mu, expect=self._expect, norm=self._norm,
                                saved=self._saved, g=self._g, states=self._states,
                                liks=np.zeros((max(len(p.chan_names), 1), kmax)))
        self._W_plain = tuple(self._W)
        self._P_plain = tuple(p.arrays)

    def _touch_copy(self, c: int) -> None:
        j = self._journal
        if j is not None and c < j.n_copies and c not in j.copies:
            j.copies[c] = (self.lam[c].copy(), self.msg[c].copy(), self.gst[c].copy())

    def _touch_window(self, c: int) -> None:
        """Record copy c's rows before a trial changes them (the targets' arrays are saved whole)."""
        if self._journal is not None:
            self._touch_copy(c)

    # -- views ---------------------------------------------------------------------------
    @property
    def target(self) -> str:
        return cast(str, self.plan.target)

    def target_marginals(self) -> np.ndarray:
        """Marginals of the target, shape (rows, cols, K)."""
        return self.marg.reshape(self.rows, self.cols, -1).copy()

    @property
    def targets(self) -> list[str]:
        return [self.plan.target]

    @property
    def is_exact(self) -> bool:
        """Whether the belief is exact inference: here only on a model without kernels (the tree
        engine is loopy BP wherever kernels close loops; docs/model.md section 8.7)."""
        return int((self.plan.win_idx >= 0).sum(axis=2).max()) <= 1

    def marginals_flat(self, target: str | None = None) -> np.ndarray:
        """Marginals of the target, shape (rows * cols, K)."""
        if target not in (None, self.plan.target):
            raise InferenceError(f"'{target}' is not the target of this belief ({self.plan.target})")
        return self.marg.copy()

    def has_density(self, plate: str) -> bool:
        """Whether unseen instances of ``plate`` can be sampled (the plate has a density model)."""
        return plate in self.plan.density_target

    @property
    def instance_copies(self) -> Mapping[tuple[str, Cell], list[list[int]]]:
        """Per (plate, cell), the unit copies of each instance it holds, root unit first (a
        read-only view; the lists are the belief's own: do not change them)."""
        return MappingProxyType(self._instances)

    @property
    def cell_units(self) -> Mapping[tuple[int, Cell], int]:
        """The copy of each cell-plate unit made so far, by (unit type, cell) (a read-only view)."""
        return MappingProxyType(self._cell_units)

    def kernel_arrays(self) -> tuple[StateArrays, PlanArrays, ScratchArrays]:
        """The named tuples ``(S, P, W)`` the compiled kernels and rollouts take
        (:mod:`knowledge.inference.tree_arrays`): the state arrays, the plan's arrays and the
        scratch buffers, as they are now (call again after :meth:`reserve`, which may replace
        the state arrays)."""
        return self._S(), self.plan.arrays, self._W

    # -- structure -----------------------------------------------------------------------
    def reserve(self, capacity: int) -> None:
        """Make room for ``capacity`` unit copies without reallocating (compiled callers add copies)."""
        if capacity > len(self.copy_type):
            self._grow(capacity)

    def _grow(self, cap: int) -> None:
        for name in ("copy_type", "copy_cell", "lam", "msg", "gst"):
            old = getattr(self, name)
            fill = 0 if old.dtype == np.int64 else 1.0
            new = np.full((cap, *old.shape[1:]), fill, dtype=old.dtype)
            new[: len(old)] = old
            setattr(self, name, new)

    def _new_copy(self, t: int, cell: Cell) -> int:
        if self.n_copies == len(self.copy_type):
            self._grow(2 * len(self.copy_type))
        c = self.n_copies
        self.copy_type[c] = t
        self.copy_cell[c] = self._flat(cell)
        self.lam[c] = 1.0
        self.msg[c] = 1.0
        self.gst[c] = 1.0
        self.n_copies += 1
        return c

    def add_instance(self, plate: str, cell: Cell) -> int:
        """Add an instance of ``plate`` in ``cell`` (no evidence yet); return its index in the cell."""
        if plate not in self.model.instance_plates:
            raise KnowledgeError(f"'{plate}' is not an instance plate of '{self.model.name}'")
        cell = self._cell(cell)
        copies = [self._new_copy(t, cell) for t in self.plan.types_on(plate)]
        lst = self._instances.setdefault((plate, cell), [])
        lst.append(copies)
        if self._journal is not None:
            self._journal.instances.append((plate, cell))
        return len(lst) - 1

    def _unit_copy(self, t: int, cell: Cell, instance: int | None, variable: str) -> int:
        plate = self.plan.type_plate[t]
        if plate == CELL:
            key = (t, cell)
            if key not in self._cell_units:
                self._cell_units[key] = self._new_copy(t, cell)
                if self._journal is not None:
                    self._journal.cell_units.append(key)
            return self._cell_units[key]
        insts = self._instances.get((plate, cell), [])
        if instance is None or not 0 <= instance < len(insts):
            raise InferenceError(f"cell {cell} holds {len(insts)} instance(s) of '{plate}'; "
                                 f"{variable} needs an existing instance index, got {instance}")
        return cast(int, insts[instance][self.plan.types_on(plate).index(t)])

    def _lik(self, variable: str, value: Reading) -> np.ndarray:
        v = self.model.variables[variable]
        out = np.zeros(self.plan.kmax)
        if isinstance(value, str):
            if value not in v.states:
                raise InferenceError(f"'{variable}' has no state '{value}' (states: {', '.join(v.states)})")
            out[v.states.index(value)] = 1.0
        elif isinstance(value, (int, np.integer)):
            if not 0 <= int(value) < v.card:
                raise InferenceError(f"state index {value} of '{variable}' is outside 0..{v.card - 1}")
            out[int(value)] = 1.0
        else:
            arr = np.asarray(value, dtype=float)
            if arr.shape != (v.card,) or not np.all(np.isfinite(arr)) or np.any(arr < 0) or not arr.max() > 0:
                raise InferenceError(f"a soft reading of '{variable}' must be {v.card} finite, non-negative "
                                     f"likelihoods, not all zero; got {value!r}")
            out[: v.card] = arr / arr.max()
        return out

    def _kernel_args(self) -> tuple[tuple[np.ndarray, ...], tuple[np.ndarray, ...], tuple[np.ndarray, ...], bool]:
        """(S, P, W, track) as the compiled entry points of :mod:`kernels` take them from Python:
        plain tuples in the named tuples' order (see there), tracking entropy."""
        return (*self._plain(), True)

    def _plain(self) -> tuple[tuple[np.ndarray, ...], tuple[np.ndarray, ...], tuple[np.ndarray, ...]]:
        """(S, P, W) as plain tuples, for the compiled entry points of :mod:`kernels`.  The state
        is built in the order of :class:`StateArrays`' fields (a named tuple built by keyword
        costs about 2 microseconds more per update; tests/test_belief_interface.py checks the
        order)."""
        state = (self.copy_type, self.copy_cell, self.lam, self.msg, self.gst, self.ev, self.zc, self.marg, self.ent)
        return state, self._P_plain, self._W_plain

    def _S(self) -> StateArrays:
        return StateArrays(copy_type=self.copy_type, copy_cell=self.copy_cell, lam=self.lam, msg=self.msg,
                           gst=self.gst, ev=self.ev, zc=self.zc, marg=self.marg, ent=self.ent)

    def _impossible(self, readings: Mapping[str, Reading], instance: int | None, cell: Cell,
                    c: int | None = None) -> None:
        names = [f"{node_name(v, cell, instance if self.model.variables[v].plate != CELL else None)}="
                 f"{val if isinstance(val, str) else list(np.round(np.asarray(val, dtype=float), 4)) if not isinstance(val, (int, np.integer)) else self.model.variables[v].states[int(val)]}"
                 for v, val in readings.items()]
        touched = ""
        if c is not None:
            t = self.copy_type[c]
            idx = self.plan.win_idx[self.plan.type_kernel[t], self.copy_cell[c]]
            cells = [node_name(self.target, divmod(int(i), self.cols)) for i in idx if i >= 0]
            touched = f" (it bears on {', '.join(cells)})"
        raise InferenceError(f"the evidence has probability zero: {', '.join(names)} is impossible given "
                             f"the evidence so far{touched}; nothing was changed")
