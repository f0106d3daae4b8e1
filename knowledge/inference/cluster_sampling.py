"""Draws from a general-engine belief's predictive, for planners (docs/model.md section 12).

A reading of a cell is drawn from the cell's joint belief (a reading through a kernel draws
its window cell first); a reading of an instance from the instance's posterior, which
:meth:`ClusterSampling._instance_posterior` computes from its host cell's cavity and its
kernel window.  ``sample_and_update`` folds each instance's readings in before the next is
drawn.  Counts of unseen instances are drawn from the density given the cell's state.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any, Mapping, Sequence, cast

import numpy as np

from ..errors import InferenceError
from ..language import CELL
from . import cluster_kernels as _ck
from .cluster_state import ClusterState, ImpossibleEvidence
from .interface import Cell, Reading

__all__ = ["ClusterSampling"]

K: Any = _ck


class ClusterSampling(ClusterState):
    """Instance posteriors and draws from the predictive of a general-engine belief (a part of
    :class:`~knowledge.inference.cluster.ClusterBelief`)."""

    if TYPE_CHECKING:  # defined by ClusterBelief (knowledge.inference.cluster)
        def update_view(self, cell: Cell, readings: Mapping[str, Reading], instance: int | None = None) -> float:
            ...

    # -- the posterior of an instance ------------------------------------------------------
    def _instance_posterior(self, plate: str, i: int) -> np.ndarray:
        """P(instance joint state | all evidence), shape (Ki,)."""
        p = self.plan
        pp = p.plates[plate]
        f = self._inst_f[plate][i]
        h = int(self.fh[f])
        cav = self.bel[h] / np.where(self.mh[f] > 0, self.mh[f], 1.0)
        cav = np.where(self.mh[f] > 0, cav, 0.0)
        if not cav.sum() > 0:  # a zero in the message: rebuild without it
            cav = self._cavity_product(h, f, -1)
        real = self._clutter.get((plate, i))
        if real is not None:  # the posterior given that the instance is real: weigh P(real | x)
            cav = cav * real[0]
        cav = cav / cav.sum()
        kid = pp.kid
        pred = np.zeros(pp.ki)
        if pp.par < 0:
            pred = cav @ pp.psi[:, 0, :]
        else:
            pstate = p.cdec[pp.par]
            for j, k in enumerate(p.win_idx[kid, h]):
                if k < 0:
                    continue
                w = p.win_w[kid, h, j]
                if k == h:
                    pred += w * np.einsum("x,xi->i", cav, pp.psi[np.arange(p.kc), pstate, :])
                else:
                    q: np.ndarray = np.bincount(pstate, weights=self.bel[k], minlength=pp.kp)[: pp.kp].astype(float)
                    q = q / np.where(self.mw[f, j, : pp.kp] > 0, self.mw[f, j, : pp.kp], 1.0)
                    q = q / q.sum()
                    pred += w * np.einsum("x,p,xpi->i", cav, q, pp.psi)
        post = pred * np.exp(self._lam[plate][i])
        return cast("np.ndarray", post / post.sum())

    def _posterior_view(self, plate: str, i: int) -> np.ndarray:
        """An instance's posterior as reported: exact outside trials where the solver runs
        (docs/model.md section 8.7), the engine's own otherwise (as :meth:`_bel_view` for cells)."""
        solver = self._xsolver
        if solver is None or self._in_trial:
            return self._instance_posterior(plate, i)
        pp = self.plan.plates[plate]
        self._exact_now()
        real = self._clutter.get((plate, i))
        return solver.instance_posterior(self, self._inst_f[plate][i], pp.psi, pp.par, self._lam[plate][i],
                                         None if real is None else real[0])

    def _cavity_product(self, c: int, f: int, slot: int) -> np.ndarray:
        p = self.plan
        out = np.zeros(p.kc)
        K._product(c, f, slot, self.logloc, self.head, self.enext, self.ef, self.eslot, self.mh, self.mw,
                   self.fp, p.cdec, out)
        return out

    # -- sampling --------------------------------------------------------------------------
    @staticmethod
    def _draw(prob: np.ndarray, rng: np.random.Generator) -> int:
        cum = np.cumsum(prob)
        return int(min(np.searchsorted(cum, rng.random() * cum[-1], side="right"), len(prob) - 1))

    def sample_readings(self, cell: Cell, variables: Sequence[str], rng: np.random.Generator,
                        instance: int | None = None) -> dict[str, int]:
        """Draw one reading of each of ``variables`` (readings of one instance or one cell)
        from the predictive; the belief does not change."""
        cell = self._cell(cell)
        p = self.plan
        if not variables:
            return {}
        var0 = self.model.variables[variables[0]]
        if var0.plate == CELL:
            c = self._flat(cell)
            x = self._draw(self.bel[c], rng)
            out = {}
            for v in variables:
                if v in p.cchan:
                    out[v] = self._draw(p.cchan[v][x], rng)
                elif v in p.ckread:
                    kid, par, kp, T = p.ckread[v]
                    j = self._draw(p.win_w[kid, c][p.win_idx[kid, c] >= 0], rng)
                    k = int(p.win_idx[kid, c, j])
                    pv = int(p.cdec[par, x]) if k == c else self._draw(
                        np.bincount(p.cdec[par], weights=self.bel[k], minlength=kp), rng)
                    out[v] = self._draw(T[x, pv], rng)
                else:
                    raise InferenceError(f"cannot sample '{v}': it is not a reading of the cell plate")
            return out
        plate = var0.plate
        pp = p.plates[plate]
        i = self._instance_id(plate, cell, instance, variables[0])
        s = self._draw(self._instance_posterior(plate, i), rng)
        out = {}
        for v in variables:
            if v not in pp.chan:
                raise InferenceError(f"cannot sample '{v}': it is not a reading of plate '{plate}'")
            out[v] = self._draw(pp.chan[v][1][s], rng)
        return out

    def sample_and_update(self, plate: str, members: Sequence[tuple[Cell, int]], variables: Sequence[str],
                          rng: np.random.Generator) -> tuple[np.ndarray, float]:
        """Draw readings of ``variables`` for each instance in turn, folding each instance's
        readings in before the next is drawn.  Returns (values (n, len(variables)), dh)."""
        out = np.zeros((len(members), len(variables)), dtype=np.int64)
        h0 = self.entropy()
        local = self._local and self._in_trial
        if local:  # the local update folds each reading into its cell; the kernels spread once, at the end
            self._view = []
        try:
            for k, (cell, i) in enumerate(members):
                vals = self.sample_readings(cell, variables, rng, instance=i)
                out[k] = [vals[v] for v in variables]
                self.update_view(cell, vals, instance=i)
        finally:
            view, self._view = self._view, None
        if local and view:
            self._moved.extend(view)
            if self._run(self._tol(), self._cap())[0] != K.OK:
                raise ImpossibleEvidence("the evidence has probability zero given the evidence so far")
        return out, self.entropy() - h0

    def sample_instance_counts(self, plate: str, cells: Sequence[Cell], subcells: Sequence[int],
                               rng: np.random.Generator) -> np.ndarray:
        """How many instances unsearched sub-cells hold: d ~ b (the density's condition), k ~ Bin(n, rho_d)."""
        pp = self.plan.plates.get(plate)
        if pp is None or pp.density is None:
            raise InferenceError(f"plate '{plate}' has no density model, so unseen instances cannot be sampled")
        n = np.asarray(subcells, dtype=np.int64)
        if pp.density_given < 0 or self._flat_vec(pp.density):
            return rng.binomial(n, float(pp.density[0]))
        flat = np.array([self._flat(c) for c in cells], dtype=np.int64)
        d = self.plan.cdec[pp.density_given]
        rho = np.array([pp.density[d[self._draw(self.bel[c], rng)]] for c in flat])
        return rng.binomial(n, rho)

    def sample_instance_count(self, plate: str, cell: Cell, subcells: int, rng: np.random.Generator) -> int:
        return int(self.sample_instance_counts(plate, [cell], [subcells], rng)[0])

    def _draw_density(self, plate: str, cells: Sequence[Cell], rng: np.random.Generator) -> np.ndarray:
        """The density of ``plate`` in each cell, its condition drawn from the belief."""
        pp = self.plan.plates.get(plate)
        if pp is None or pp.density is None:
            raise InferenceError(f"plate '{plate}' has no density model, so unseen instances cannot be sampled")
        if pp.density_given < 0 or self._flat_vec(pp.density):
            return np.full(len(cells), float(pp.density[0]))
        d = self.plan.cdec[pp.density_given]
        return np.array([pp.density[d[self._draw(self.bel[self._flat(c)], rng)]] for c in cells], dtype=float)
