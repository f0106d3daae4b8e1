"""Loopy belief propagation on a tree-engine belief: full sweeps and the local residual schedule.

Online updates (:mod:`.belief`) send each unit copy's messages once, against the cavity of
the moment; :meth:`TreeBP.refine` sweeps every copy until no message moves, and
:meth:`TreeBP.converge` re-sends only the copies near cells whose marginal moved since its
last call (the belief a mission holds after each real step, docs/model.md section 3).
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from ..errors import InferenceError
from . import kernels as _kernels
from .belief_state import TreeState
from .interface import BPResult

__all__ = ["TreeBP"]

K: Any = _kernels


class TreeBP(TreeState):
    """Loopy BP of a tree-engine belief (a part of :class:`~knowledge.inference.belief.Belief`)."""

    def refine(self, damping: float = 0.0, tol: float = 1e-6, max_iter: int = 200) -> BPResult:
        """Loopy BP over all evidence so far: sweep every copy's messages until the largest
        change is at most ``tol`` (or ``max_iter`` sweeps).  The sweeps update messages and
        evidence only; the targets' marginals and entropies are computed from the evidence
        once, at the end."""
        if not 0.0 <= damping < 1.0:
            raise ValueError(f"damping must be in [0, 1), got {damping}")
        if self._journal is not None:
            raise InferenceError("refine() changes every message; copy() the belief instead of a trial")
        p = self.plan
        change = math.inf
        S, P, W = self._plain()
        try:
            for it in range(1, max_iter + 1):
                status, change = K.sweep(self.n_copies, damping, S, P, W)
                if status != K.OK:
                    raise InferenceError("loopy belief propagation met evidence of probability zero")
                if change <= tol:
                    return BPResult(it, True, float(change))
            return BPResult(max_iter, False, float(change))
        finally:  # the sweeps leave the marginals to the end (kernels.sweep)
            K.marginals_from_evidence(self.ev, self.zc, p.prior, self.marg, self.ent)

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
                                              *self._plain())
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
