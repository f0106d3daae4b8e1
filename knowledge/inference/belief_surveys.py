"""Surveys and detections that may be clutter, on the tree engine (docs/model.md sections 6 and 10.3).

A survey records how many sub-cells of a cell were searched for instances of a plate and
how many detections were made; with a density given the target the counts are evidence on
the cell's target, one factor per cell (``_survey_factor``) replaced as the counts grow.  A
detection that may be clutter weighs its readings as the mixture of a real instance and
clutter, folded in as a factor on the unit root that is refreshed with every new reading.
The instance-count posterior of :class:`~knowledge.inference.grid.GridViews` reads both.
"""

from __future__ import annotations

import math
from typing import Any, Mapping, cast

import numpy as np

from ..errors import InferenceError
from ..names import node_name
from . import kernels as _kernels
from .belief_state import TreeState
from .grid import check_rates, real_weight, survey_log_likelihood
from .interface import Cell, Reading

__all__ = ["TreeSurveys"]

K: Any = _kernels


class TreeSurveys(TreeState):
    """Surveys and possible clutter on a tree-engine belief (a part of
    :class:`~knowledge.inference.belief.Belief`)."""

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
        return cast("np.ndarray", np.exp(log - log[np.isfinite(log)].max()))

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
        roots: list[str] = [v.name for v in self.model.variables.values() if v.plate == plate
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
