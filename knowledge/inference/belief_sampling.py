"""Draws from a tree-engine belief's predictive, for planners (docs/model.md section 12).

Readings of a unit copy are drawn by sampling its unit's tree top-down from the target's
cavity belief (:func:`knowledge.inference.kernels.sample_one`); ``sample_and_update`` draws
each instance's readings and folds them in before the next instance is drawn, in one compiled
loop.  Counts of unseen instances are drawn from the density given the target, the target
drawn from its marginal.  Nothing here changes the belief except ``sample_and_update``.
"""

from __future__ import annotations

from typing import Any, Sequence

import numpy as np

from ..errors import InferenceError
from . import kernels as _kernels
from .belief_state import TreeState
from .interface import Cell

__all__ = ["TreeSampling"]

K: Any = _kernels


class TreeSampling(TreeState):
    """Draws from the predictive of a tree-engine belief (a part of
    :class:`~knowledge.inference.belief.Belief`)."""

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
        done, dh = K.sample_update_batch(copies, chans, out, rng, *self._plain(), True)
        if done < len(copies):  # pragma: no cover - readings drawn from the predictive are possible
            raise InferenceError("a reading drawn from the belief turned out impossible")
        return out, float(dh)

    def _sample(self, c: int, chans: np.ndarray, out: np.ndarray, rng: np.random.Generator) -> int:
        p = self.plan
        return int(K.sample_one(c, chans, out, rng, *self._plain()))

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
