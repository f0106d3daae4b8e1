"""The belief of a tiled network and its online update (docs/model.md section 8).

A :class:`Belief` holds the marginal of the target in every cell, and for every unit copy
(an instance such as a rock, a cell's subtree such as B -> U, or one bare reading of the
target) the evidence it has collected and the messages it sends to the targets in its
kernel window.  ``update`` folds a reading in by assumed-density filtering: the copy's
previous message is divided out and the new one, computed against that cavity, multiplied
in, so no history is kept and repeated readings of one instance combine exactly.
``refine`` runs loopy belief propagation over all evidence so far.

All arrays are plain numpy arrays; the message rules are the compiled functions of
:mod:`knowledge.inference.kernels`.
"""

from __future__ import annotations

import math
from contextlib import contextmanager
from dataclasses import dataclass
from typing import Any, Iterator, Mapping, Sequence, Union

import numpy as np

from ..errors import InferenceError, KnowledgeError
from ..language import CELL, KnowledgeModel
from ..names import node_name
from . import kernels as _kernels
from .grid import GridViews, check_rates, real_weight, survey_log_likelihood
from .plan import OnlinePlan, compile_plan

__all__ = ["Belief", "BPResult", "Reading"]

#: A reading: a state name, a state index, or a likelihood vector over the states.
Reading = Union[str, int, Sequence[float], np.ndarray]

Cell = tuple[int, int]
#: the compiled message rules (typed loosely: numba dispatchers take any arrays)
K: Any = _kernels


@dataclass(frozen=True)
class BPResult:
    """Outcome of :meth:`Belief.refine`."""

    iterations: int
    converged: bool
    max_change: float


class Belief(GridViews):
    """Marginals of a tiled network's latent variables, updated online.

    Parameters
    ----------
    model : KnowledgeModel
        A tree template (see :mod:`knowledge.inference.plan`).
    rows, cols : int
        The grid.
    capacity : int
        Unit copies allocated up front (the arrays grow by doubling).

    Examples
    --------
    >>> import knowledge
    >>> from knowledge.inference import Belief
    >>> model = knowledge.load("domains/mars")
    >>> b = Belief(model, 3, 3)
    >>> rock = b.add_instance("rock", (1, 1))
    >>> dh = b.update("Z_colour", (1, 1), "light", instance=rock)
    >>> bool(dh < 0)
    True
    """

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
        self._W = (self._buf, self._cav, self._mu, self._expect, self._norm, self._saved, self._g, self._states,
                   np.zeros((max(len(p.chan_names), 1), kmax)))

    # -- copying -------------------------------------------------------------------------
    def copy(self) -> "Belief":
        """An independent copy (arrays copied; the compiled plan is shared)."""
        new = Belief.__new__(Belief)
        new.model, new.plan = self.model, self.plan
        n = self.n_copies
        new.ev, new.zc, new.marg, new.ent = self.ev.copy(), self.zc.copy(), self.marg.copy(), self.ent.copy()
        cap = max(n, 1) * 2
        new.copy_type = np.zeros(cap, dtype=np.int64)
        new.copy_cell = np.zeros(cap, dtype=np.int64)
        new.lam = np.ones((cap, *self.lam.shape[1:]))
        new.msg = np.ones((cap, *self.msg.shape[1:]))
        new.gst = np.ones((cap, self.gst.shape[1]))
        for a, b in ((new.copy_type, self.copy_type), (new.copy_cell, self.copy_cell), (new.lam, self.lam),
                     (new.msg, self.msg), (new.gst, self.gst)):
            a[:n] = b[:n]
        new.n_copies = n
        new._instances = {key: [list(x) for x in v] for key, v in self._instances.items()}
        new._cell_units = dict(self._cell_units)
        new._surveys = dict(self._surveys)
        new._survey_factor = {key: v.copy() for key, v in self._survey_factor.items()}
        new._rated = dict(self._rated)
        new._clutter = dict(self._clutter)
        new._journal = None
        if getattr(self, "_conv_marg", None) is not None:
            new._conv_marg = self._conv_marg.copy()
        new._scratch()
        return new

    # -- saving --------------------------------------------------------------------------
    def to_arrays(self) -> dict[str, np.ndarray]:
        """The whole state as named arrays (for ``numpy.savez``); see :meth:`from_arrays`."""
        import json

        n = self.n_copies
        registry = {
            "instances": [[plate, list(cell), lst] for (plate, cell), lst in self._instances.items()],
            "cell_units": [[t, list(cell), c] for (t, cell), c in self._cell_units.items()],
            "surveys": [[plate, list(cell), list(v)] for (plate, cell), v in self._surveys.items()],
            "survey_factor": [[list(cell), v.tolist()] for cell, v in self._survey_factor.items()],
            "grid": [self.rows, self.cols],
        }
        if self._rated:
            registry["rated"] = [[plate, list(cell), [list(e) for e in v]] for (plate, cell), v in self._rated.items()]
        if self._clutter:
            registry["clutter"] = [[c, w, [[r, list(lik)] for r, lik in reads], list(g)]
                                   for c, (w, reads, g) in self._clutter.items()]
        return {"ev": self.ev, "zc": self.zc, "marg": self.marg, "ent": self.ent, "copy_type": self.copy_type[:n],
                "copy_cell": self.copy_cell[:n], "lam": self.lam[:n], "msg": self.msg[:n], "gst": self.gst[:n],
                "registry": np.array(json.dumps(registry)),
                "conv_marg": self._conv_snapshot()}

    def _conv_snapshot(self) -> np.ndarray:
        snap = getattr(self, "_conv_marg", None)
        return np.zeros((0, self.marg.shape[1])) if snap is None else np.asarray(snap)

    @classmethod
    def from_arrays(cls, model: KnowledgeModel, arrays: Mapping[str, np.ndarray]) -> "Belief":
        """Rebuild a belief saved with :meth:`to_arrays` for the same ``model``."""
        import json

        reg = json.loads(str(arrays["registry"]))
        rows, cols = reg["grid"]
        b = cls(model, rows, cols, capacity=max(len(arrays["copy_type"]) * 2, 16))
        if arrays["ev"].shape != b.ev.shape or arrays["lam"].shape[1:] != b.lam.shape[1:]:
            raise InferenceError("the saved belief does not match this knowledge model (different variables "
                                 "or grid); was it saved for another domain?")
        n = len(arrays["copy_type"])
        b.ev[:], b.zc[:], b.marg[:], b.ent[:] = arrays["ev"], arrays["zc"], arrays["marg"], arrays["ent"]
        for name in ("copy_type", "copy_cell", "lam", "msg", "gst"):
            getattr(b, name)[:n] = arrays[name]
        b.n_copies = n
        if "conv_marg" in arrays and len(arrays["conv_marg"]):
            b._conv_marg = np.array(arrays["conv_marg"], dtype=float)
        b._instances = {(plate, tuple(cell)): [list(x) for x in lst] for plate, cell, lst in reg["instances"]}
        b._cell_units = {(int(t), tuple(cell)): int(c) for t, cell, c in reg["cell_units"]}
        b._surveys = {(plate, tuple(cell)): (int(v[0]), int(v[1])) for plate, cell, v in reg["surveys"]}
        b._survey_factor = {tuple(cell): np.array(v) for cell, v in reg["survey_factor"]}
        b._rated = {(plate, tuple(cell)): tuple((float(e[0]), float(e[1]), int(e[2]), int(e[3])) for e in v)
                    for plate, cell, v in reg.get("rated", [])}
        b._clutter = {int(c): (float(w), tuple((str(r), tuple(float(x) for x in lik)) for r, lik in reads),
                               tuple(float(x) for x in g)) for c, w, reads, g in reg.get("clutter", [])}
        return b

    @contextmanager
    def trial(self) -> Iterator["Belief"]:
        """Try readings out and undo them afterwards: everything changed inside the ``with`` block
        is restored on leaving it (much cheaper than :meth:`copy` for a few readings).

        >>> import knowledge
        >>> b = Belief(knowledge.load("domains/mars"), 2, 2)
        >>> before = b.entropy()
        >>> with b.trial():
        ...     _ = b.update("U", (0, 0), "high")
        >>> b.entropy() == before
        True
        """
        if self._journal is not None:
            raise InferenceError("trials do not nest; copy() the belief instead")
        self._journal = _Journal(self.n_copies, self)
        try:
            yield self
        finally:
            journal, self._journal = self._journal, None
            journal.undo(self)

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
        return self.plan.target

    def target_marginals(self) -> np.ndarray:
        """Marginals of the target, shape (rows, cols, K)."""
        return self.marg.reshape(self.rows, self.cols, -1).copy()

    engine = "tree"

    @property
    def targets(self) -> list[str]:
        return [self.plan.target]

    def marginals_flat(self, target: str | None = None) -> np.ndarray:
        """Marginals of the target, shape (rows * cols, K)."""
        if target not in (None, self.plan.target):
            raise InferenceError(f"'{target}' is not the target of this belief ({self.plan.target})")
        return self.marg.copy()

    def has_density(self, plate: str) -> bool:
        """Whether unseen instances of ``plate`` can be sampled (the plate has a density model)."""
        return plate in self.plan.density_target

    def __repr__(self) -> str:
        return (f"<Belief {self.model.name} {self.rows}x{self.cols}: target {self.plan.target}, "
                f"{self.n_copies} unit copies, entropy {self.entropy():.2f} bits>")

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
        return insts[instance][self.plan.types_on(plate).index(t)]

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

    # -- updates -------------------------------------------------------------------------
    def update(self, variable: str, cell: Cell, value: Reading, instance: int | None = None) -> float:
        """Fold one reading (or evidence on a latent variable) into the belief.

        Returns
        -------
        float
            The change of the targets' joint entropy in bits (negative when something was learned).

        Raises
        ------
        InferenceError
            When the reading has probability zero given the evidence so far (nothing changes).
        """
        return self.update_view(cell, {variable: value}, instance)

    def update_view(self, cell: Cell, readings: Mapping[str, Reading], instance: int | None = None) -> float:
        """Fold several readings of one instance (or one cell) in at once, e.g. a rock's features.

        All or nothing: when one of the readings is impossible, none of them is folded in.
        """
        if len(readings) > 1 and self._journal is None:
            self._journal = _Journal(self.n_copies, self)
            try:
                return self._update_view(cell, readings, instance)
            except InferenceError:
                self._journal.undo(self)
                raise
            finally:
                self._journal = None
        n_copies, units = self.n_copies, len(self._cell_units)
        try:
            return self._update_view(cell, readings, instance)
        except InferenceError:
            # a single reading changes nothing when impossible, but may have created its copy
            self.n_copies = n_copies
            for key in list(self._cell_units)[units:]:
                del self._cell_units[key]
            raise

    def _update_view(self, cell: Cell, readings: Mapping[str, Reading], instance: int | None) -> float:
        cell = self._cell(cell)
        p = self.plan
        by_copy: dict[int, tuple[list[int], list[np.ndarray], list[int], list[np.ndarray]]] = {}
        dh = 0.0
        for variable, value in readings.items():
            if variable not in self.model.variables:
                raise InferenceError(f"unknown variable '{variable}' of '{self.model.name}'")
            lik = self._lik(variable, value)
            card = self.model.variables[variable].card
            if np.all(lik[:card] == lik[0]):
                continue  # a flat likelihood carries no information: nothing to propagate
            if variable == p.target:
                dh += self._core(cell, lik[: len(p.prior)], np.ones(len(p.prior)), {variable: value}, instance)
            elif variable in p.chan_names:
                ch = p.channel_of(variable)
                t = p.type_of_channel(ch)
                c = self._unit_copy(t, cell, instance, variable)
                by_copy.setdefault(c, ([], [], [], []))
                by_copy[c][0].append(ch)
                by_copy[c][1].append(lik)
            elif variable in p.node_names:
                t, n = p.node_of(variable)
                if p.type_bare[t]:
                    c = self._new_copy(t, cell)
                else:
                    c = self._unit_copy(t, cell, instance, variable)
                by_copy.setdefault(c, ([], [], [], []))
                by_copy[c][2].append(n - int(p.type_first[t]))
                by_copy[c][3].append(lik)
            else:  # pragma: no cover - every variable is one of the above
                raise InferenceError(f"'{variable}' cannot be observed")
        for c, (chans, liks, nodes, nliks) in by_copy.items():
            dh += self._run_update(c, chans, liks, nodes, nliks, readings, instance, cell)
            if c in self._clutter:
                dh += self._clutter_refresh(c, cell, instance, readings)
        return dh

    def update_many(self, variable: str, cells: Sequence[Cell] | np.ndarray, values: Sequence[Reading] | np.ndarray,
                    instances: Sequence[int] | np.ndarray | None = None) -> float:
        """Fold many readings of one variable in, in order, in one compiled loop.

        ``values`` holds state indices (shape (n,)) or likelihood rows (shape (n, K)).  When a
        reading is impossible, the ones before it stay folded in and an InferenceError names it.
        Returns the total entropy change.
        """
        p = self.plan
        cells = [self._cell(c) for c in cells]
        n = len(cells)
        if variable not in self.model.variables:
            raise InferenceError(f"unknown variable '{variable}' of '{self.model.name}'")
        card = self.model.variables[variable].card
        vals = np.asarray(values)
        liks = np.zeros((n, p.kmax))
        if vals.ndim == 1:
            if vals.dtype.kind not in "iu":
                return sum(self.update(variable, cell, v, None if instances is None else int(instances[k]))
                           for k, (cell, v) in enumerate(zip(cells, values)))
            if np.any((vals < 0) | (vals >= card)):
                raise InferenceError(f"state indices of '{variable}' must be in 0..{card - 1}")
            liks[np.arange(n), vals] = 1.0
        else:
            for k in range(n):
                liks[k] = self._lik(variable, vals[k])
        inst = [None] * n if instances is None else [int(i) for i in instances]
        if variable in p.chan_names:
            ch = p.channel_of(variable)
            t = p.type_of_channel(ch)
            copies = np.array([self._unit_copy(t, cell, i, variable) for cell, i in zip(cells, inst)], dtype=np.int64)
            for c in copies:
                self._touch_window(int(c))
            done, dh = K.update_batch(copies, np.array([ch], dtype=np.int64), liks[:, None, :], *self._kernel_args())
        elif variable in p.node_names:
            t, node = p.node_of(variable)
            if p.type_bare[t]:
                copies = np.array([self._new_copy(t, cell) for cell in cells], dtype=np.int64)
            else:
                copies = np.array([self._unit_copy(t, cell, i, variable) for cell, i in zip(cells, inst)],
                                  dtype=np.int64)
            for c in copies:
                self._touch_window(int(c))
            done, dh = K.update_node_batch(copies, node - int(p.type_first[t]), liks, *self._kernel_args())
            if p.type_bare[t] and done < n:
                self.n_copies -= n - done  # drop the unused fresh copies (they are the last ones)
        else:
            total = 0.0
            for k, (cell, v) in enumerate(zip(cells, vals)):
                try:
                    total += self.update(variable, cell, v if vals.ndim > 1 else int(v))
                except InferenceError as exc:
                    raise InferenceError(f"{exc} (the {k} reading(s) before it in this batch were folded in)") from None
            return total
        if done < n:
            try:
                self._impossible({variable: int(vals[done]) if vals.ndim == 1 else vals[done]}, inst[done], cells[done])
            except InferenceError as exc:
                raise InferenceError(f"{exc} (the {done} reading(s) before it in this batch were folded in)") from None
        return float(dh)

    # -- handles: the compiled rate from Python ----------------------------------------------
    def instance_handles(self, plate: str, members: Sequence[tuple[Cell, int]]) -> np.ndarray:
        """Handles of instances ``(cell, index)`` of ``plate`` for :meth:`update_handles`.

        A handle stays valid for the life of the belief (not across :meth:`trial` blocks
        that created the instance).
        """
        types = self.plan.types_on(plate)
        if not types:
            raise InferenceError(f"plate '{plate}' has no variables the belief keeps")
        out = np.empty(len(members), dtype=np.int64)
        for k, (cell, i) in enumerate(members):
            insts = self._instances.get((plate, self._cell(cell)), [])
            if not 0 <= int(i) < len(insts):
                raise InferenceError(f"cell {tuple(cell)} holds {len(insts)} instance(s) of '{plate}', not #{i}")
            out[k] = insts[int(i)][0]
        return out

    def update_handles(self, variable: str, handles: np.ndarray, values: np.ndarray) -> float:
        """Fold one reading of ``variable`` into each instance of ``handles`` (from
        :meth:`instance_handles`), in order, in one compiled loop: the engine's own rate.

        ``values``: state indices, shape (n,), or likelihood rows, shape (n, K).  When a reading
        is impossible, the ones before it stay folded in and the error says how many.
        Returns the entropy change of the targets (bits).
        """
        p = self.plan
        if variable not in p.chan_names:
            raise InferenceError(f"'{variable}' is not a reading of an instance (readings: {', '.join(p.chan_names)})")
        ch = p.channel_of(variable)
        t = p.type_of_channel(ch)
        handles = np.ascontiguousarray(handles, dtype=np.int64)
        if np.any((handles < 0) | (handles >= self.n_copies)) or np.any(self.copy_type[handles] != t):
            raise InferenceError(f"handles must come from instance_handles() for the plate '{variable}' is read on")
        card = self.model.variables[variable].card
        vals = np.asarray(values)
        n = len(handles)
        liks = np.zeros((n, 1, p.kmax))
        if vals.ndim == 1:
            if vals.shape[0] != n or vals.dtype.kind not in "iu" or np.any((vals < 0) | (vals >= card)):
                raise InferenceError(f"values of '{variable}' must be {n} state indices in 0..{card - 1}")
            liks[np.arange(n), 0, vals] = 1.0
        elif vals.shape == (n, card) and np.all(np.isfinite(vals)) and np.all(vals >= 0) and np.all(vals.max(axis=1) > 0):
            liks[:, 0, :card] = vals / vals.max(axis=1, keepdims=True)
        else:
            raise InferenceError(f"values of '{variable}' must be {n} state indices or {n} likelihood rows of {card} "
                                 "finite non-negative numbers, not all zero")
        if self._journal is not None:
            for c in handles:
                self._touch_window(int(c))
        done, dh = K.update_batch(handles, np.array([ch], dtype=np.int64), liks, *self._kernel_args())
        if done < n:
            raise InferenceError(f"reading {done} of the batch ({variable} of handle {int(handles[done])}) has "
                                 f"probability zero given the evidence so far; the {done} reading(s) before it were "
                                 "folded in, none after it")
        return float(dh)

    def _kernel_args(self) -> tuple:
        """(S, P, W, track): the state, plan and scratch tuples of :mod:`kernels`, tracking entropy."""
        return self._S(), self.plan.arrays, self._W, True

    def _S(self) -> tuple:
        return (self.copy_type, self.copy_cell, self.lam, self.msg, self.gst, self.ev, self.zc, self.marg, self.ent)

    def _run_update(self, c: int, chans: list[int], liks: list[np.ndarray], nodes: list[int],
                    nliks: list[np.ndarray], readings: Mapping[str, Reading], instance: int | None,
                    cell: Cell) -> float:
        p = self.plan
        kmax = p.kmax
        self._touch_window(c)
        status, dh = K.update_one(
            c, np.array(chans, dtype=np.int64), np.array(liks).reshape(-1, kmax),
            np.array(nodes, dtype=np.int64), np.array(nliks).reshape(-1, kmax), *self._kernel_args())
        if status != K.OK:
            self._impossible(readings, instance, cell, c)
        return float(dh)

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

    def _core(self, cell: Cell, lik: np.ndarray, old: np.ndarray, readings: Mapping[str, Reading],
              instance: int | None) -> float:
        status, dh = K.update_core(self._flat(cell), lik, old, self.ev, self.zc, self.marg, self.ent,
                                   self.plan.prior, self._tmp)
        if status != K.OK:
            self._impossible(readings, None, cell)
        return float(dh)

    def survey(self, plate: str, cell: Cell, subcells: int, found: int | None = None,
               detection: float = 1.0, false_detection: float = 0.0) -> float:
        """Record that ``subcells`` more sub-cells of ``cell`` were searched for instances of ``plate``
        and ``found`` detections were made in them (default: the instances added to the cell since
        its previous survey, which must be added first), by a sensor of detection rate
        ``detection`` and false-detection rate ``false_detection`` (docs/model.md section 10.3).

        With a density given the target the counts are evidence:
        P(k found in n searched | L = l) ∝ q_l^k (1 - q_l)^(n - k), q_l = p_l d + (1 - p_l) f
        (q_l = p_l for a perfect sensor).  Returns the entropy change.
        """
        d, f = check_rates(detection, false_detection)
        cell, n, k, found = self._survey_counts(plate, cell, subcells, found)
        surveys = dict(self._surveys)
        surveys[(plate, cell)] = (n + int(subcells), k + int(found))
        rated = self._rated
        if (d, f) != (1.0, 0.0):
            rated = dict(rated)
            entries = {(e[0], e[1]): (e[2], e[3]) for e in rated.get((plate, cell), ())}
            n0, k0 = entries.get((d, f), (0, 0))
            entries[(d, f)] = (n0 + int(subcells), k0 + int(found))
            rated[(plate, cell)] = tuple((a, b, m, j) for (a, b), (m, j) in entries.items())
        dens = self.plan.density_target.get(plate)
        dh = 0.0
        new = None
        if dens is not None and not np.all(dens == dens[0]):  # else the counts carry no information
            new = self._survey_likelihood(surveys, cell, rated)
            old = self._survey_factor.get(cell, np.ones(len(self.plan.prior)))
            ok = new is not None
            if ok:
                status, dh = K.update_core(self._flat(cell), new, old, self.ev, self.zc, self.marg, self.ent,
                                           self.plan.prior, self._tmp)
                ok = status == K.OK
            if not ok:
                raise InferenceError(
                    f"the evidence has probability zero: finding {k + found} instance(s) of '{plate}' in "
                    f"{n + subcells} searched sub-cells of cell {cell} is impossible given the evidence so far "
                    f"(it bears on {node_name(self.target, cell)}); nothing was changed")
        if self._journal is not None:
            self._journal.surveys.append(((plate, cell), self._surveys.get((plate, cell)),
                                          self._survey_factor.get(cell)))
        self._surveys = surveys
        self._rated = rated
        if new is not None:
            self._survey_factor[cell] = new
        return float(dh)

    def _survey_likelihood(self, surveys: Mapping[tuple[str, Cell], tuple[int, int]], cell: Cell,
                           rated: Mapping[tuple[str, Cell], tuple[tuple[float, float, int, int], ...]] | None = None
                           ) -> np.ndarray | None:
        """prod over plates and detection rates of q_l^k (1 - q_l)^(n - k), scaled to a maximum
        of 1 (None: zero everywhere)."""
        rated = self._rated if rated is None else rated
        log = np.zeros(len(self.plan.prior))
        for (plate, c), (n, found) in surveys.items():
            if c != cell or plate not in self.plan.density_target:
                continue
            pr = self.plan.density_target[plate]
            for d, f, m, j in rated.get((plate, c), ()):
                log = log + survey_log_likelihood(pr, m, j, d, f)
                n, found = n - m, found - j
            log = log + survey_log_likelihood(pr, n, found)
        if not np.any(np.isfinite(log)):
            return None
        return np.exp(log - log[np.isfinite(log)].max())

    # -- detections that may be clutter (docs/model.md section 10.3) ---------------------------
    def may_be_clutter(self, plate: str, cell: Cell, instance: int, detection: float, false_detection: float) -> None:
        """Declare instance ``instance`` of ``plate`` in ``cell`` a detection by a sensor of these
        rates, so possibly clutter: its readings are then evidence through the mixture
        P(real) P(readings | instance) + P(clutter) P(readings | clutter), with clutter readings
        uniform over their states and P(real) = p d / (p d + (1 - p) f).  Call it before its
        readings are folded in.  Nothing to do when ``false_detection`` is 0."""
        d, f = check_rates(detection, false_detection)
        cell = self._cell(cell)
        if f == 0.0:
            return
        types = self.plan.types_on(plate)
        pr = self.plan.density_target.get(plate)
        if pr is None:
            raise InferenceError(f"a detection of '{plate}' may be clutter only where the plate has a density "
                                 "(the odds of a real instance against clutter need it); give the plate a density")
        if len(types) != 1 or not np.all(pr == pr[0]):
            raise InferenceError(f"the tree engine models clutter only for a plate of one unit with a constant "
                                 f"density; run '{plate}' on the general engine (engine='cluster')")
        c = self._unit_copy(types[0], cell, instance, plate)
        root = self._root_of(plate)
        w = float(real_weight(pr[0], d, f))
        card = self.model.variables[root].card
        self._clutter[c] = (w, (), (1.0,) * card)

    def _root_of(self, plate: str) -> str:
        """The one variable of ``plate`` whose parents lie outside it (the unit's root)."""
        roots = [v.name for v in self.model.variables.values() if v.plate == plate
                 and v.name in self.plan.node_names and all(self.model.variables[q].plate != plate for q in v.parents)]
        if len(roots) != 1:
            raise InferenceError(f"clutter needs one root variable of '{plate}', found {', '.join(roots) or 'none'}")
        return roots[0]

    def _lam_below(self, plate: str, root: str, reads: tuple[tuple[str, tuple[float, ...]], ...]) -> tuple[np.ndarray, float]:
        """P(readings | root state), on its absolute scale, by an upward pass over the unit's tree,
        and the readings' probability as clutter (uniform over each reading's states)."""
        mv = self.model.variables
        by_parent: dict[str, list[str]] = {}
        for v in mv.values():
            if v.plate == plate and v.name != root and v.name in self.plan.node_names:
                by_parent.setdefault(v.parents[0], []).append(v.name)
        read_on: dict[str, list[np.ndarray]] = {}
        log_c = 0.0
        for r, lik in reads:
            arr = np.asarray(lik, dtype=float)[: mv[r].card]
            read_on.setdefault(mv[r].parents[0], []).append(np.asarray(mv[r].table, dtype=float).T @ arr)
            log_c += math.log(float(arr.mean()))

        def up(name: str) -> np.ndarray:
            out = np.ones(mv[name].card)
            for L in read_on.get(name, []):
                out = out * L
            for child in by_parent.get(name, []):
                out = out * (np.asarray(mv[child].table, dtype=float).T @ up(child))
            return out

        return up(root), log_c

    def _clutter_refresh(self, c: int, cell: Cell, instance: int | None, readings: Mapping[str, Reading]) -> float:
        """Fold the new readings of a possibly-clutter detection into its mixture: the root gets
        the factor g = w + (1 - w) C / lam (lam: P(readings | root), C: as clutter), so that
        lam g = w lam + (1 - w) C, the mixture (the new g divided by the previous one)."""
        w, reads, g_old = self._clutter[c]
        plate = self.plan.type_plate[int(self.copy_type[c])]
        root = self._root_of(plate)
        new_reads = reads + tuple((r, tuple(self._lik(r, v).tolist())) for r, v in readings.items()
                                  if r != root and self.model.variables[r].plate == plate)
        lam, log_c = self._lam_below(plate, root, new_reads)
        if not np.all(lam > 0):
            raise InferenceError(f"the tree engine cannot weigh clutter against readings that rule a state of "
                                 f"{root} out; run this mission on the general engine (engine='cluster')")
        top = float(lam.max())
        g = w + (1.0 - w) * math.exp(log_c - math.log(top)) / (lam / top)
        ratio = g / np.asarray(g_old)
        t, node = self.plan.node_of(root)
        local = node - int(self.plan.type_first[t])
        lik = np.zeros(self.plan.kmax)
        lik[: len(ratio)] = ratio / ratio.max()
        self._touch_window(c)
        status, dh = K.update_one(c, np.zeros(0, dtype=np.int64), np.zeros((0, self.plan.kmax)),
                                  np.array([local], dtype=np.int64), lik[None, :], *self._kernel_args())
        if status != K.OK:  # pragma: no cover - g > 0 everywhere
            self._impossible(readings, instance, cell, c)
        self._clutter[c] = (w, new_reads, tuple(float(x) for x in g))
        return float(dh)

    def _count_condition(self, plate: str, cell: Cell) -> tuple[np.ndarray, np.ndarray]:
        """The belief of the density's condition (the target) and the density per state."""
        pr = self.plan.density_target.get(plate)
        if pr is None:
            raise InferenceError(f"plate '{plate}' has no density, so its instance count has no model")
        return np.asarray(self.marg[self._flat(cell)], dtype=float), np.asarray(pr, dtype=float)

    def _detection_reality(self, plate: str, cell: Cell) -> np.ndarray:
        """P(real | target state, readings) of each detection of the cell that may be clutter."""
        rows = []
        root = None
        for copies in self._instances.get((plate, cell), []):
            c = copies[0]
            if c not in self._clutter:
                continue
            root = root or self._root_of(plate)
            rv = self.model.variables[root]
            if rv.kernel is not None and rv.kernel.radius > 0:
                raise InferenceError(f"the instance count of '{plate}' is not kept where its root has a kernel")
            w, reads, _ = self._clutter[c]
            lam, log_c = self._lam_below(plate, root, reads)
            real = w * (np.asarray(rv.table, dtype=float).T @ lam)  # sum_x P(x | l) lam(x), per l
            rows.append(real / (real + (1.0 - w) * math.exp(log_c)))
        return np.array(rows).reshape(len(rows), len(self.plan.prior))

    # -- loopy belief propagation ----------------------------------------------------------
    def refine(self, damping: float = 0.0, tol: float = 1e-6, max_iter: int = 200) -> BPResult:
        """Loopy BP over all evidence so far: sweep every copy's messages until the largest
        change is at most ``tol`` (or ``max_iter`` sweeps)."""
        if not 0.0 <= damping < 1.0:
            raise ValueError(f"damping must be in [0, 1), got {damping}")
        if self._journal is not None:
            raise InferenceError("refine() changes every message; copy() the belief instead of a trial")
        p = self.plan
        change = math.inf
        for it in range(1, max_iter + 1):
            status, change = K.sweep(self.n_copies, damping, self._S(), p.arrays, self._W)
            if status != K.OK:
                raise InferenceError("loopy belief propagation met evidence of probability zero")
            if change <= tol:
                return BPResult(it, True, float(change))
        return BPResult(max_iter, False, float(change))

    def converge(self, tol: float = 1e-6, max_updates: int | None = None) -> BPResult:
        """Bring the belief to the converged fixed point of all evidence so far (the belief a
        mission holds after each real step, docs/model.md section 3).

        A *local* schedule: starting from the copies whose window holds a cell whose marginal
        moved since the last call, a copy is re-sent when a cell of its window moved by more
        than ``tol``, outward until nothing moves (residual loopy BP).  ``iterations`` counts
        copy updates.  When ``max_updates`` (default 200 per copy) runs out, full sweeps
        (:meth:`refine`) finish the job.
        """
        if self._journal is not None:
            raise InferenceError("converge() inside a trial: the look-ahead keeps its online updates")
        n = self.n_copies
        last = getattr(self, "_conv_marg", None)
        if last is None or last.shape != self.marg.shape:
            moved = np.arange(self.plan.n_cells)
        else:
            moved = np.nonzero(np.abs(self.marg - last).max(axis=1) > tol)[0]
        idx = self._copy_index()
        seeds: list[int] = []
        head, nxt, cp = idx
        for i in moved:
            e = head[i]
            while e >= 0:
                seeds.append(int(cp[e]))
                e = nxt[e]
        seeds = list(dict.fromkeys(seeds))
        if not seeds:
            self._conv_marg = self.marg.copy()
            return BPResult(0, True, 0.0)
        queue = np.zeros(max(n, 1), dtype=np.int64)
        inq = np.zeros(max(n, 1), dtype=np.int64)
        queue[: len(seeds)] = seeds
        inq[seeds] = 1
        cap = int(max_updates) if max_updates is not None else 200 * max(n, 1)
        status, updates, done = K.sweep_local(queue, len(seeds), inq, head, nxt, cp, float(tol), cap,
                                              self._S(), self.plan.arrays, self._W)
        if status != K.OK:
            raise InferenceError("loopy belief propagation met evidence of probability zero")
        K.refresh_entropy(self.marg, self.ent)
        if not done:
            res = self.refine(tol=tol)
            self._conv_marg = self.marg.copy()
            return BPResult(int(updates) + res.iterations * n, res.converged, res.max_change)
        self._conv_marg = self.marg.copy()
        return BPResult(int(updates), True, 0.0)

    def _copy_index(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Per cell, the copies whose window holds it (kept up to date incrementally)."""
        p = self.plan
        n = self.n_copies
        idx = getattr(self, "_cidx", None)
        width = p.win_idx.shape[2]
        if idx is None or idx[4] > n:  # copies were dropped since: rebuild
            idx = [-np.ones(p.n_cells, dtype=np.int64), np.zeros(max(n, 16) * width, dtype=np.int64),
                   np.zeros(max(n, 16) * width, dtype=np.int64), 0, 0]
        head, nxt, cp, n_e, done = idx
        if n * width > len(nxt):
            grow = max(2 * len(nxt), n * width)
            nxt = np.concatenate([nxt, np.zeros(grow - len(nxt), dtype=np.int64)])
            cp = np.concatenate([cp, np.zeros(grow - len(cp), dtype=np.int64)])
        n_e = K.index_copies(done, n, self.copy_type, self.copy_cell, p.type_kernel, p.win_idx, head, nxt, cp, n_e)
        self._cidx = [head, nxt, cp, int(n_e), n]
        return head, nxt, cp

    # -- marginals of unit variables ---------------------------------------------------------
    def marginal(self, variable: str, cell: Cell, instance: int | None = None) -> np.ndarray:
        """Marginal of any latent variable copy, shape (K,).

        Exact within its unit given the target's cavity beliefs (exact overall on a forest).
        """
        cell = self._cell(cell)
        p = self.plan
        if variable == p.target:
            return self.marg[self._flat(cell)].copy()
        if variable not in p.node_names:
            raise InferenceError(f"'{variable}' has no marginal in the belief (it is a reading; "
                                 "ask for the variable it measures)")
        t, n = p.node_of(variable)
        if p.type_bare[t]:
            raise InferenceError(f"'{variable}' is a reading of the target; it has no marginal of its own")
        c = self._unit_copy(t, cell, instance, variable)
        return self._unit_marginals(c)[n - int(p.type_first[t])]

    def _window_mixture(self, c: int) -> np.ndarray:
        """sum_j w_j b_j^cav: the belief of the target the copy's root sees."""
        p = self.plan
        t = self.copy_type[c]
        kern, cell = p.type_kernel[t], self.copy_cell[c]
        mix = np.zeros(len(p.prior))
        cav = np.zeros((1, max(p.kmax, 2 * len(p.prior))))
        for j, i in enumerate(p.win_idx[kern, cell]):
            if i < 0:
                break
            K._cavity(int(i), c, j, self.msg, self.ev, self.zc, p.prior, cav, 0)
            mix += p.win_w[kern, cell, j] * cav[0, : len(p.prior)]
        return mix

    def _unit_marginals(self, c: int) -> list[np.ndarray]:
        p = self.plan
        t = int(self.copy_type[c])
        f, n = int(p.type_first[t]), int(p.type_size[t])
        buf = np.zeros((p.nmax, p.kmax))
        K.unit_likelihood(t, self.lam[c], p.type_first, p.type_size, p.node_parent, p.node_card, p.node_cpt,
                          len(p.prior), buf, np.zeros(len(p.prior)))
        card = p.node_card[f:f + n]
        cpt = [p.node_cpt[f + i][:, : card[i]] for i in range(n)]
        par = [int(p.node_parent[f + i]) - f if i else -1 for i in range(n)]
        kids: list[list[int]] = [[] for _ in range(n)]
        for i in range(1, n):
            kids[par[i]].append(i)
        up = [np.zeros(0)] * n
        for i in range(1, n):
            kp = card[par[i]]
            up[i] = cpt[i][:kp] @ buf[i, : card[i]]
        pi = [np.zeros(0)] * n
        pi[0] = self._window_mixture(c) @ cpt[0][: len(p.prior)]
        out = []
        for i in range(n):
            if i:
                q = par[i]
                others = pi[q] * self.lam[c, q, : card[q]]
                for s in kids[q]:
                    if s != i:
                        others = others * up[s]
                pi[i] = others @ cpt[i][: card[q]]
            m = pi[i] * buf[i, : card[i]]
            out.append(m / m.sum())
        return out

    # -- sampling --------------------------------------------------------------------------
    def sample_readings(self, cell: Cell, variables: Sequence[str], rng: np.random.Generator,
                        instance: int | None = None) -> dict[str, int]:
        """Draw one reading of each of ``variables`` (readings of one unit copy) from the predictive.

        Returns ``{variable: state index}``.  The belief does not change.
        """
        cell = self._cell(cell)
        p = self.plan
        if not variables:
            return {}
        first = variables[0]
        if first in p.chan_names:
            chans = [p.channel_of(v) for v in variables]
            t = p.type_of_channel(chans[0])
            for v, ch in zip(variables, chans):
                if p.type_of_channel(ch) != t:
                    raise InferenceError(f"'{v}' and '{first}' are not readings of the same unit")
            c = self._unit_copy(t, cell, instance, first)
            out = np.zeros(len(chans), dtype=np.int64)
            self._sample(c, np.array(chans, dtype=np.int64), out, rng)
            return {v: int(x) for v, x in zip(variables, out)}
        if first in p.node_names and len(variables) == 1:
            t, _ = p.node_of(first)
            if p.type_bare[t]:
                c = self._new_copy(t, cell)  # a temporary copy, removed below
                try:
                    root = self._sample(c, np.zeros(0, dtype=np.int64), np.zeros(0, dtype=np.int64), rng)
                finally:
                    self.n_copies -= 1
                return {first: int(root)}
        raise InferenceError(f"cannot sample {', '.join(variables)}: give readings of one instance or cell")

    def sample_and_update(self, plate: str, members: Sequence[tuple[Cell, int]], variables: Sequence[str],
                          rng: np.random.Generator) -> tuple[np.ndarray, float]:
        """Draw readings of ``variables`` for each instance ``(cell, index)`` of ``plate`` in turn,
        folding each instance's readings in before the next is drawn (one compiled loop).

        Returns
        -------
        values : ndarray of int64, shape (len(members), len(variables))
        dh : float
            The entropy change of the targets.
        """
        p = self.plan
        chans = np.array([p.channel_of(v) for v in variables], dtype=np.int64)
        if len(chans) == 0 or not members:
            return np.zeros((len(members), len(chans)), dtype=np.int64), 0.0
        t = p.type_of_channel(chans[0])
        copies = np.array([self._unit_copy(t, self._cell(cell), i, variables[0]) for cell, i in members],
                          dtype=np.int64)
        for c in copies:
            self._touch_window(int(c))
        out = np.zeros((len(copies), len(chans)), dtype=np.int64)
        done, dh = K.sample_update_batch(copies, chans, out, rng, self._S(), p.arrays, self._W, True)
        if done < len(copies):  # pragma: no cover - readings drawn from the predictive are possible
            raise InferenceError("a reading drawn from the belief turned out impossible")
        return out, float(dh)

    def _sample(self, c: int, chans: np.ndarray, out: np.ndarray, rng: np.random.Generator) -> int:
        p = self.plan
        return int(K.sample_one(c, chans, out, rng, self._S(), p.arrays, self._W))

    def sample_instance_counts(self, plate: str, cells: Sequence[Cell], subcells: Sequence[int],
                               rng: np.random.Generator) -> np.ndarray:
        """:meth:`sample_instance_count` for several cells at once (one draw of the target per cell
        when the density depends on it)."""
        pr = self.plan.density_target.get(plate)
        if pr is None:
            raise InferenceError(f"plate '{plate}' has no density model, so unseen instances cannot be sampled")
        n = np.asarray(subcells, dtype=np.int64)
        if np.all(pr == pr[0]):
            return rng.binomial(n, float(pr[0]))
        flat = np.array([self._flat(c) for c in cells], dtype=np.int64)
        b = self.marg[flat]
        u = rng.random(len(flat))
        l = (u[:, None] >= np.cumsum(b, axis=1)[:, :-1]).sum(axis=1)
        return rng.binomial(n, pr[l])

    def _draw_density(self, plate: str, cells: Sequence[Cell], rng: np.random.Generator) -> np.ndarray:
        """The density of ``plate`` in each cell, its condition (the target) drawn from the belief."""
        pr = self.plan.density_target.get(plate)
        if pr is None:
            raise InferenceError(f"plate '{plate}' has no density model, so unseen instances cannot be sampled")
        if np.all(pr == pr[0]):
            return np.full(len(cells), float(pr[0]))
        flat = np.array([self._flat(c) for c in cells], dtype=np.int64)
        b = self.marg[flat]
        u = rng.random(len(flat))
        l = (u[:, None] >= np.cumsum(b, axis=1)[:, :-1]).sum(axis=1)
        return np.asarray(pr[l], dtype=float)

    def sample_instance_count(self, plate: str, cell: Cell, subcells: int, rng: np.random.Generator) -> int:
        """Draw how many instances of ``plate`` ``subcells`` unsearched sub-cells of ``cell`` hold.

        P(k) = sum_l b(l) Binomial(k; n, p_l), drawn as l ~ b, then k ~ Binomial(n, p_l).
        """
        cell = self._cell(cell)
        pr = self.plan.density_target.get(plate)
        if pr is None:
            raise InferenceError(f"plate '{plate}' has no density model, so unseen instances cannot be sampled")
        b = self.marg[self._flat(cell)]
        l = int(rng.choice(len(b), p=b / b.sum()))
        return int(rng.binomial(int(subcells), float(pr[l])))


class _Journal:
    """What a trial changed, to be undone: the targets' arrays (saved whole, they are small),
    the rows of the copies it touched, registry entries, the copy count."""

    def __init__(self, n_copies: int, b: Belief) -> None:
        self.n_copies = n_copies
        self.copies: dict[int, tuple[np.ndarray, np.ndarray, np.ndarray]] = {}
        self.core = (b.ev.copy(), b.zc.copy(), b.marg.copy(), b.ent.copy())
        self.instances: list[tuple[str, Cell]] = []
        self.cell_units: list[tuple[int, Cell]] = []
        self.surveys: list[tuple[tuple[str, Cell], tuple[int, int] | None, np.ndarray | None]] = []
        self.side = (b._rated, dict(b._clutter))

    def undo(self, b: Belief) -> None:
        for c, (lam, msg, gst) in self.copies.items():
            b.lam[c], b.msg[c], b.gst[c] = lam, msg, gst
        b.ev[:], b.zc[:], b.marg[:], b.ent[:] = self.core
        for inst_key in reversed(self.instances):
            lst = b._instances[inst_key]
            lst.pop()
            if not lst:
                del b._instances[inst_key]
        for unit_key in self.cell_units:
            del b._cell_units[unit_key]
        for key, old, factor in reversed(self.surveys):
            if old is None:
                b._surveys.pop(key, None)
            else:
                b._surveys[key] = old
            if factor is None:
                b._survey_factor.pop(key[1], None)
            else:
                b._survey_factor[key[1]] = factor
        b._rated, b._clutter = self.side[0], dict(self.side[1])
        b.n_copies = self.n_copies
