"""The general belief engine: exact clusters, sum-product messages between cells.

:class:`ClusterBelief` runs on every template the language accepts (docs/model.md
section 3): each cell's latent variables form one cluster solved exactly, each instance
(a rock, a plant) another, summed out into the mixture factor it sends to its cell's
kernel window; only the spatial kernels between cells close loops, and there loopy
sum-product messages run (on a grid small enough the belief reported is exact inference
instead, :mod:`.cluster_exact`).  Every update is followed by a *residual* schedule: the factors
touching a cell whose belief moved by more than the tolerance are re-sent, and so on
outward, until nothing moves (``tol = 1e-6``, the converged fixed point the mission holds).
A reading with a flat likelihood changes nothing and triggers no propagation.

Its public interface is that of :class:`~knowledge.inference.belief.Belief` (the tree
engine): planners, sensors and the mission loop use either through the same methods (what
they use is :class:`~knowledge.inference.interface.PlannerBelief`), and
:func:`knowledge.inference.new_belief` picks the engine.

The engine is in parts: this module holds the updates, loopy BP and marginals; the factor
graph and its views are :mod:`.cluster_state`, surveys and clutter :mod:`.cluster_surveys`,
instance posteriors and draws from the predictive :mod:`.cluster_sampling`, trials, copies
and saving :mod:`.cluster_journal`.
"""

from __future__ import annotations

import math
from typing import Any, Mapping, Sequence

import numpy as np

from ..errors import InferenceError
from ..language import CELL
from ..names import node_name
from . import cluster_kernels as _ck
from .cluster_journal import FORMAT
from .cluster_sampling import ClusterSampling
from .cluster_state import ImpossibleEvidence, _Impossible, cluster_plan_for
from .cluster_surveys import ClusterSurveys
from .interface import BPResult, Cell, Reading

__all__ = ["ClusterBelief", "cluster_plan_for", "ImpossibleEvidence", "FORMAT"]

K: Any = _ck


class ClusterBelief(ClusterSampling, ClusterSurveys):
    """Marginals of a tiled network's latent variables, kept at a converged fixed point.

    Parameters
    ----------
    model : KnowledgeModel
        Any model the validator accepts (see :func:`~knowledge.inference.cluster_plan.cluster_unsupported_reason`).
    rows, cols : int
        The grid.
    capacity : int
        Factors allocated up front (the arrays grow by doubling).
    tol : float
        Convergence tolerance of every update (largest change of a message).
    trial_tol : float
        The tolerance used inside :meth:`trial` (planners' look-ahead: cheaper local updates).
    exact : bool or None
        Report exact inference where the grid is small enough (None, the default; docs/model.md
        section 8.7), always (True: raises where it does not fit) or never (False: loopy BP's
        fixed point).  :attr:`is_exact` says which.

    Examples
    --------
    >>> import knowledge
    >>> from knowledge.inference import ClusterBelief
    >>> b = ClusterBelief(knowledge.load("domains/mars"), 3, 3)
    >>> rock = b.add_instance("rock", (1, 1))
    >>> bool(b.update("Z_colour", (1, 1), "light", instance=rock) < 0)
    True
    >>> b.update("Z_colour", (1, 1), [1.0, 1.0, 1.0], instance=rock)  # flat: nothing moves
    0.0
    """

    def __repr__(self) -> str:
        return (f"<ClusterBelief {self.model.name} {self.rows}x{self.cols}: targets {', '.join(self.targets)}, "
                f"{sum(len(v) for v in self._instances.values())} instances, {self.n_f} factors, "
                f"entropy {self.entropy():.2f} bits>")

    # -- readings --------------------------------------------------------------------------
    def update(self, variable: str, cell: Cell, value: Reading, instance: int | None = None) -> float:
        """Fold one reading (or evidence on a latent variable) in and propagate to convergence.

        Returns the change of the targets' joint entropy in bits.  A reading with a flat
        likelihood changes nothing.  Evidence of probability zero raises
        :class:`InferenceError` and leaves the belief unchanged.
        """
        return self.update_view(cell, {variable: value}, instance)

    def update_view(self, cell: Cell, readings: Mapping[str, Reading], instance: int | None = None) -> float:
        """Fold several readings of one instance (or one cell) in at once; all or nothing."""
        cell = self._cell(cell)
        h0 = self.entropy()
        try:
            with self.deferred():
                for variable, value in readings.items():
                    self._fold(variable, cell, value, instance)
        except (_Impossible, ImpossibleEvidence):
            raise self._impossible_error(readings, cell, instance) from None
        return self.entropy() - h0

    def _impossible_error(self, readings: Mapping[str, Reading], cell: Cell,
                          instance: int | None) -> "ImpossibleEvidence":
        parts = []
        for v, val in readings.items():
            var = self.model.variables.get(v)
            shown = val if isinstance(val, str) else (
                var.states[int(val)] if var is not None and isinstance(val, (int, np.integer)) else
                [float(x) for x in np.ravel(np.asarray(val, dtype=float))])
            inst = instance if var is not None and var.plate != CELL else None
            parts.append(f"{node_name(v, cell, inst)}={shown}")
        return ImpossibleEvidence(f"the evidence has probability zero: {', '.join(parts)} is impossible given "
                                  "the evidence so far; nothing was changed")

    def _fold(self, variable: str, cell: Cell, value: Reading, instance: int | None) -> None:
        p = self.plan
        if variable not in self.model.variables:
            raise InferenceError(f"unknown variable '{variable}' of '{self.model.name}'")
        var = self.model.variables[variable]
        lik = self._lik(variable, value)
        if self._flat_vec(lik):
            return
        c = self._flat(cell)
        if var.plate == CELL:
            if variable in p.cchan:
                L = p.cchan[variable] @ lik
            elif variable in p.ckread:
                kid, par, kp, T = p.ckread[variable]
                G = T @ lik
                if self._flat_vec(G):
                    return
                self._add_factor(c, kid, par, kp, G)
                return
            else:
                L = lik[p.cdec[p.var_index(variable)]]
            if self._flat_vec(L):
                return
            self.logloc[c] += self._log(L / L.max())
            self._touch_cell(c)
            return
        plate = var.plate
        pp = p.plates[plate]
        i = self._instance_id(plate, cell, instance, variable)
        if variable in pp.chan:
            L = pp.chan[variable][1] @ lik
        else:
            L = lik[pp.idec[pp.ivars.index(variable)]]
        clutter = self._clutter.get((plate, i))
        if clutter is None:  # the common case, compiled: one call per reading
            f = self._inst_f[plate][i]
            status = K.fold_instance(self._lam[plate][i], L, pp.psi, self.G[f])
            if status == K.IMPOSSIBLE:
                raise _Impossible()
            if status == K.OK:
                self._pending.append(f)
            return
        lam = self._lam[plate][i]
        top = float(L.max())
        lam += self._log(L / top)
        if not np.any(np.isfinite(lam)):
            raise _Impossible()
        shift = float(lam[np.isfinite(lam)].max())
        lam -= shift
        f = self._inst_f[plate][i]
        out = np.zeros((p.kc, pp.kp))
        K.instance_table(pp.psi, lam, out)
        # the mixture w P(readings | instance) + (1 - w) P(readings | clutter), per cell state
        w, log_c, off = clutter
        off += math.log(top) + shift
        log_c += math.log(float(lik.mean()))
        self._clutter[(plate, i)] = (w, log_c, off)
        m = max(off, log_c)
        out = w[:, None] * out * math.exp(off - m) + (1.0 - w[:, None]) * math.exp(log_c - m)
        self.G[f, :, : pp.kp] = out / out.max()
        self._pending.append(f)

    def update_many(self, variable: str, cells: Sequence[Cell] | np.ndarray, values: Sequence[Reading] | np.ndarray,
                    instances: Sequence[int] | np.ndarray | None = None) -> float:
        """Fold many readings of one variable in (state indices, names or likelihood rows) and
        propagate once; all or nothing."""
        vals = list(values)
        cells = list(cells)
        if len(vals) != len(cells):
            raise InferenceError(f"update_many got {len(cells)} cells but {len(vals)} values")
        h0 = self.entropy()
        with self.deferred():
            for k, (cell, v) in enumerate(zip(cells, vals)):
                if isinstance(v, np.ndarray) and v.ndim == 0:
                    v = int(v)
                self._fold(variable, self._cell(cell), v, None if instances is None else int(instances[k]))
        return self.entropy() - h0

    def instance_handles(self, plate: str, members: Sequence[tuple[Cell, int]]) -> np.ndarray:
        """Handles of instances ``(cell, index)`` of ``plate`` for :meth:`update_handles`."""
        return np.array([self._instance_id(plate, self._cell(c), int(i), plate) for c, i in members], dtype=np.int64)

    def update_handles(self, variable: str, handles: np.ndarray, values: np.ndarray) -> float:
        """Fold one reading of ``variable`` into each instance of ``handles`` and propagate once
        (all or nothing)."""
        var = self.model.variables.get(variable)
        if var is None or var.plate == CELL:
            raise InferenceError(f"'{variable}' is not a reading of an instance")
        plate = var.plate
        cells = {}
        for (pl, cell), ids in self._instances.items():
            if pl == plate:
                for k, i in enumerate(ids):
                    cells[i] = (cell, k)
        vals = np.asarray(values)
        h0 = self.entropy()
        with self.deferred():
            for k, hnd in enumerate(np.asarray(handles, dtype=np.int64)):
                if int(hnd) not in cells:
                    raise InferenceError(f"handle {int(hnd)} is not an instance of plate '{plate}'")
                cell, idx = cells[int(hnd)]
                v = vals[k]
                self._fold(variable, cell, int(v) if vals.ndim == 1 else v, idx)
        return self.entropy() - h0

    # -- loopy BP ----------------------------------------------------------------------------
    def refine(self, damping: float = 0.0, tol: float = 1e-6, max_iter: int = 200,
               rng: np.random.Generator | None = None) -> BPResult:
        """Re-send every factor until no message changes by more than ``tol``.

        ``rng`` starts from random messages instead of the current ones (to find a second
        fixed point where there is one).  ``iterations`` counts factor updates per factor.
        """
        if not 0.0 <= damping < 1.0:
            raise ValueError(f"damping must be in [0, 1), got {damping}")
        p = self.plan
        if rng is not None:
            for f in range(self.n_f):
                self.mh[f] = rng.random(p.kc) + 1e-3
                self.mh[f] /= self.mh[f].sum()
                kp = int(self.fkp[f])
                self.mw[f, :, :kp] = rng.random((self.mw.shape[1], kp)) + 1e-3
                self.mw[f, :, :kp] /= self.mw[f, :, :kp].sum(axis=1, keepdims=True)
            for c in range(p.n_cells):
                if self._recompute(c) != K.OK:
                    raise InferenceError("loopy belief propagation met evidence of probability zero")
        self._pending.extend(range(self.n_f))
        nf = max(self.n_f, 1)
        status, updates = self._run(tol, max_iter * nf, float(damping))
        if status != K.OK:
            raise InferenceError("loopy belief propagation met evidence of probability zero")
        converged = updates < max_iter * nf
        return BPResult(int(math.ceil(updates / nf)), bool(converged), 0.0 if converged else float("nan"))

    def converge(self, tol: float = 1e-6) -> BPResult:
        """The belief is at its converged fixed point after every update; re-run the residual
        schedule only where a looser tolerance was used (inside trials)."""
        if tol >= self.tol:
            return BPResult(0, True, 0.0)
        return self.refine(tol=tol)

    # -- marginals -------------------------------------------------------------------------
    def marginal(self, variable: str, cell: Cell, instance: int | None = None) -> np.ndarray:
        """Marginal of any latent variable copy, shape (K,)."""
        cell = self._cell(cell)
        p = self.plan
        if variable in p.cvars:
            v = p.var_index(variable)
            return np.bincount(p.cdec[v], weights=self._bel_view()[self._flat(cell)], minlength=int(p.ccard[v]))
        var = self.model.variables.get(variable)
        if var is None:
            raise InferenceError(f"unknown variable '{variable}' of '{self.model.name}'")
        if var.plate != CELL and variable in p.plates[var.plate].ivars:
            pp = p.plates[var.plate]
            i = self._instance_id(var.plate, cell, instance, variable)
            post = self._posterior_view(var.plate, i)
            v = pp.ivars.index(variable)
            return np.bincount(pp.idec[v], weights=post, minlength=int(pp.icard[v]))
        raise InferenceError(f"'{variable}' has no marginal in the belief (it is a reading; ask for the "
                             "variable it measures)")
