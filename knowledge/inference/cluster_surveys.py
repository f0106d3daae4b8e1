"""Surveys and detections that may be clutter, on the general engine (docs/model.md sections 6 and 10.3).

A survey's counts are evidence on the cell's local factor through the density given a cell
variable: q^k (1 - q)^(n - k), q = rho d + (1 - rho) f.  A detection that may be clutter
weighs its readings as the mixture w P(readings | instance) + (1 - w) P(readings | clutter),
folded into the instance's factor (``_fold`` of :mod:`.cluster`); the instance-count
posterior of :class:`~knowledge.inference.grid.GridViews` reads both.
"""

from __future__ import annotations

import math

import numpy as np

from ..errors import InferenceError
from .cluster_journal import ClusterJournal
from .cluster_state import ImpossibleEvidence, _Impossible
from .grid import check_rates, real_weight, survey_log_likelihood
from .interface import Cell

__all__ = ["ClusterSurveys"]


class ClusterSurveys(ClusterJournal):
    """Surveys and possible clutter on a general-engine belief (a part of
    :class:`~knowledge.inference.cluster.ClusterBelief`)."""

    def survey(self, plate: str, cell: Cell, subcells: int, found: int | None = None,
               detection: float = 1.0, false_detection: float = 0.0) -> float:
        """Record that ``subcells`` more sub-cells of ``cell`` were searched and ``found``
        detections made in them (default: the instances added since the last survey), by a
        sensor of detection rate ``detection`` and false-detection rate ``false_detection``.
        With a density given a cell variable the counts are evidence: q^k (1 - q)^(n - k),
        q = rho d + (1 - rho) f (docs/model.md sections 6 and 10.3)."""
        d, f = check_rates(detection, false_detection)
        cell, n, k, found = self._survey_counts(plate, cell, subcells, found)
        rated_before = self._rated
        if (d, f) != (1.0, 0.0):
            rated = dict(self._rated)
            entries = {(e[0], e[1]): (e[2], e[3]) for e in rated.get((plate, cell), ())}
            n0, k0 = entries.get((d, f), (0, 0))
            entries[(d, f)] = (n0 + int(subcells), k0 + int(found))
            rated[(plate, cell)] = tuple((a, b, m, j) for (a, b), (m, j) in entries.items())
            self._rated = rated
        self._surveys[(plate, cell)] = (n + int(subcells), k + int(found))
        pp = self.plan.plates[plate]
        if pp.density is None or pp.density_given < 0 or self._flat_vec(pp.density):
            return 0.0
        rho = pp.density[self.plan.cdec[pp.density_given]]
        term = survey_log_likelihood(rho, int(subcells), int(found), d, f)
        term = np.asarray(term, dtype=float) + np.zeros(self.plan.kc)
        if self._flat_vec(term):
            return 0.0
        h0 = self.entropy()
        c = self._flat(cell)
        try:
            with self.deferred():
                self.logloc[c] += term - term[np.isfinite(term)].max() if np.any(np.isfinite(term)) else term
                self._touch_cell(c)
        except (_Impossible, ImpossibleEvidence):
            self._surveys[(plate, cell)] = (n, k)
            self._rated = rated_before
            raise InferenceError(f"the evidence has probability zero: finding {k + found} instance(s) of '{plate}' "
                                 f"in {n + subcells} searched sub-cells of cell {cell} is impossible given the "
                                 "evidence so far; nothing was changed") from None
        return self.entropy() - h0

    def clutter_weight(self, plate: str, i: int) -> np.ndarray | None:
        """P(real | the host cell's joint state) of instance id ``i`` of ``plate`` where the
        instance may be clutter (docs/model.md section 10.3), before its readings; None where it
        is known to be real."""
        entry = self._clutter.get((plate, int(i)))
        return None if entry is None else np.array(entry[0], dtype=float)

    # -- the instance count (docs/model.md section 10.3) --------------------------------------
    def _count_condition(self, plate: str, cell: Cell) -> tuple[np.ndarray, np.ndarray]:
        """The belief of the cell's joint state and the density in each."""
        pp = self.plan.plates[plate]
        if pp.density is None:
            raise InferenceError(f"plate '{plate}' has no density, so its instance count has no model")
        rho = np.full(self.plan.kc, float(pp.density[0])) if pp.density_given < 0 else \
            np.asarray(pp.density[self.plan.cdec[pp.density_given]], dtype=float)
        return np.asarray(self._bel_view()[self._flat(cell)], dtype=float), rho

    def _detection_reality(self, plate: str, cell: Cell) -> np.ndarray:
        """P(real | cell joint state, readings) of each detection of the cell that may be clutter."""
        pp = self.plan.plates[plate]
        rows = []
        for i in self._instances.get((plate, cell), []):
            entry = self._clutter.get((plate, i))
            if entry is None:
                continue
            if pp.par >= 0:
                raise InferenceError(f"the instance count of '{plate}' is not kept where its instances have a "
                                     "kernel parent")
            w, log_c, off = entry
            lam = self._lam[plate][i]
            m = max(off, log_c)
            real = w * (pp.psi[:, 0, :] @ np.exp(lam)) * math.exp(off - m)
            rows.append(real / (real + (1.0 - w) * math.exp(log_c - m)))
        return np.array(rows).reshape(len(rows), self.plan.kc)

    # -- detections that may be clutter (docs/model.md section 10.3) ---------------------------
    def may_be_clutter(self, plate: str, cell: Cell, instance: int, detection: float, false_detection: float) -> None:
        """Declare instance ``instance`` of ``plate`` in ``cell`` a detection by a sensor of these
        rates, so possibly clutter: its readings are then evidence through the mixture
        w P(readings | instance) + (1 - w) P(readings | clutter), clutter readings uniform over
        their states, w = rho d / (rho d + (1 - rho) f) for the density rho of each cell state.
        Call it before its readings are folded in.  Nothing to do when ``false_detection`` is 0."""
        d, f = check_rates(detection, false_detection)
        cell = self._cell(cell)
        if f == 0.0:
            return
        pp = self.plan.plates[plate]
        if pp.density is None:
            raise InferenceError(f"a detection of '{plate}' may be clutter only where the plate has a density "
                                 "(the odds of a real instance against clutter need it); give the plate a density")
        i = self._instance_id(plate, cell, instance, plate)
        if pp.density_given < 0:
            rho = np.full(self.plan.kc, float(pp.density[0]))
        else:
            rho = np.asarray(pp.density[self.plan.cdec[pp.density_given]], dtype=float)
        self._clutter[(plate, i)] = (np.asarray(real_weight(rho, d, f), dtype=float), 0.0, 0.0)
