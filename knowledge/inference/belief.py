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

The engine is in parts: this module holds the updates and the marginals of unit variables;
the state and its views are :mod:`.belief_state`, surveys and clutter
:mod:`.belief_surveys`, loopy BP :mod:`.belief_bp`, draws from the predictive
:mod:`.belief_sampling`, copies, saving and trials :mod:`.belief_journal`.
"""

from __future__ import annotations

from typing import Any, Mapping, Sequence, cast

import numpy as np

from ..errors import InferenceError
from . import kernels as _kernels
from .belief_bp import TreeBP
from .belief_journal import TreeJournal, _Journal
from .belief_sampling import TreeSampling
from .belief_surveys import TreeSurveys
from .interface import BPResult, Cell, Reading

__all__ = ["Belief", "BPResult", "Reading"]

#: the compiled message rules (typed loosely: numba dispatchers take any arrays)
K: Any = _kernels


class Belief(TreeSampling, TreeSurveys, TreeBP, TreeJournal):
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

    def __repr__(self) -> str:
        return (f"<Belief {self.model.name} {self.rows}x{self.cols}: target {self.plan.target}, "
                f"{self.n_copies} unit copies, entropy {self.entropy():.2f} bits>")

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

    def _core(self, cell: Cell, lik: np.ndarray, old: np.ndarray, readings: Mapping[str, Reading],
              instance: int | None) -> float:
        status, dh = K.update_core(self._flat(cell), lik, old, self.ev, self.zc, self.marg, self.ent,
                                   self.plan.prior, self._tmp)
        if status != K.OK:
            self._impossible(readings, None, cell)
        return float(dh)

    # -- marginals of unit variables ---------------------------------------------------------
    def marginal(self, variable: str, cell: Cell, instance: int | None = None) -> np.ndarray:
        """Marginal of any latent variable copy, shape (K,).

        Exact within its unit given the target's cavity beliefs (exact overall on a forest).
        """
        cell = self._cell(cell)
        p = self.plan
        if variable == p.target:
            return cast("np.ndarray", self.marg[self._flat(cell)].copy())
        if variable not in p.node_names:
            raise InferenceError(f"'{variable}' has no marginal in the belief (it is a reading; "
                                 "ask for the variable it measures)")
        t, n = p.node_of(variable)
        if p.type_bare[t]:
            raise InferenceError(f"'{variable}' is a reading of the target; it has no marginal of its own")
        c = self._unit_copy(t, cell, instance, variable)
        return cast("np.ndarray", self._unit_marginals(c)[n - int(p.type_first[t])])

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
