"""``lookahead``: a non-myopic planner by information rate over a short path.

Each decision scores every available action ``a`` by the information rate of the best path
that starts with it:

    Q(a) = (g(a) + V(a)) / (c(a) + C(a))

- ``g(a)`` is the first step's expected gain, estimated as ``greedy_plus`` does (one estimate
  per distinct observation, exact for local sensors, compiled common-random-number samples
  for footprints; :class:`geoplan.planners.greedy_plus.GainEstimator`);
- ``V(a)`` is the value of the continuation of up to ``depth`` footprint actions after ``a``
  (compiled, :func:`geoplan.planners._coverage.best_continuation`): each view's gain
  estimated as ``rate`` times its *coverage value*, the summed normalised entropy of the
  location cells over the sub-cells in view that neither the map nor an earlier view of the
  path has searched; later steps are discounted by ``discount`` per step;
- ``rate`` (bits per unit of coverage value) is fitted at each decision: least squares
  through the origin of the first step's sampled footprint gains against their coverage
  values (nothing is carried from one decision to the next, so a decision depends on the
  state and the decision's generator only, as the on-board loop needs);
- ``C(a)`` is the continuation's cost: the cost of its actions (motion and sensor), and the
  cheapest footprint action's cost for each step a path blocked early falls short of
  ``depth``; ``depth`` is capped by what the budget left after ``a`` buys, and no path
  spends more than that.  The continuation chosen is the one with the best rate
  ``Q(a)``, so where driving costs budget a long drive competes with a turn on the spot by
  what it shows per unit spent, and a dear sensor competes with the cheap one by gain per
  cost over the whole path: Greedy's criterion carried along it.  With one cost per
  footprint action (Mars) this is the path of the largest value.

Only footprint sensors that find instances are looked ahead: the coverage value is the
worth of ground no view has searched, and a second reading of a cell variable still informs
(a footprint reading cell variables, as remote sensing's, leaves ``V`` at 0: there the
planner plays as ``greedy_plus``).  With ``depth=0`` it is ``greedy_plus``.  The look-ahead reads only geometry and the cells'
entropies (no belief update), so a decision costs about what ``greedy_plus``'s does.
"""

from __future__ import annotations

import math
from typing import Any, Callable

import numpy as np

from knowledge.inference.metrics import entropy_bits

from ..mission import Mission
from ..rover import Pose, apply_motion
from ..errors import PlannerError
from .base import MissionState
from .greedy_plus import GainEstimator, RatePlanner, _local_reads, gain_rate, observation_key

__all__ = ["LookaheadPlanner"]


class LookaheadPlanner(RatePlanner):
    """Information rate of the best short path (see the module docstring)."""

    name = "lookahead"

    def __init__(self, mission: Mission, rng: np.random.Generator, samples: int = 32, exact: bool = True,
                 common: bool = True, compiled: bool = True, depth: int = 2, discount: float = 1.0,
                 prior_rate: float | None = None) -> None:
        super().__init__(mission, rng, samples, exact, common, compiled)
        if depth < 0:
            raise PlannerError("lookahead needs depth >= 0")
        self.depth = int(depth)
        self.discount = float(discount)
        self.prior_rate = prior_rate
        acts = mission.actions
        self._turn = np.array([a.motion.turn for a in acts], dtype=np.int64)
        self._adv = np.array([a.motion.advance for a in acts], dtype=np.int64)
        self._fps = np.zeros((len(acts), 3))
        self._use = np.zeros(len(acts), dtype=np.bool_)
        for i, a in enumerate(acts):
            spec = mission.sensors[a.sensor] if a.sensor else None
            # the coverage value is the worth of ground no view has searched: right for sensors
            # that find instances (a second look finds nothing new), not for a footprint reading
            # cell variables (a second reading of a cell still informs): those are not looked ahead
            if spec is not None and spec.kind == "footprint" and spec.footprint is not None \
                    and not _local_reads(mission, spec.name):
                self._fps[i] = (spec.footprint.along, spec.footprint.across, spec.footprint.offset)
                self._use[i] = True
        self._cost = np.array([mission.cost(a) for a in acts], dtype=float)
        step_costs = [c for c, u in zip(self._cost, self._use) if u]
        self._step_cost = float(min(step_costs)) if step_costs else 0.0
        self._obstacles = (mission.obstacles if mission.obstacles is not None
                           else np.zeros((mission.rows, mission.cols), dtype=np.bool_))
        self.last_rate = 0.0

    def _weights(self, state: MissionState) -> np.ndarray:
        """Normalised entropy of each location cell, summed over the targets, shape (rows, cols)."""
        m = state.mission
        w = np.zeros(m.rows * m.cols)
        for t in state.belief.targets:
            marg = state.belief.marginals_flat(t)
            w += entropy_bits(marg) / math.log2(max(marg.shape[1], 2))
        return np.ascontiguousarray(w.reshape(m.rows, m.cols))

    def scorer(self, state: MissionState, avail: list[int], est: GainEstimator) -> Callable[[int], float]:
        from . import _coverage

        m = state.mission
        weight = self._weights(state)
        sub = m.subgrid
        searched = state.rmap.searched
        gains = {a: est.gain(a) for a in avail}
        # the coverage value of each first footprint view, and the fit of the rate
        values: dict[int, float] = {}
        for a in avail:
            if self._use[a]:
                p = apply_motion(state.pose, m.actions[a].motion)
                values[a] = float(_coverage.view_value(p.x, p.y, p.heading, self._fps[a], searched, weight, sub))
        # the rate: least squares through the origin of this decision's sampled gains against
        # their coverage values (nothing carried between decisions: plan changes no state)
        seen: set[tuple[Any, ...]] = set()
        fg = ff = 0.0
        for a, f in values.items():
            key = observation_key(m, state, a)
            if key in seen:
                continue
            seen.add(key)
            fg += f * gains[a]
            ff += f * f
        rate = max(fg / ff, 0.0) if ff > 0 else (self.prior_rate or 0.0)
        self.last_rate = rate
        work = None

        def path_rate(a: int) -> float:
            nonlocal work
            action = m.actions[a]
            cost = m.cost(action)
            left = state.budget - cost
            depth = self.depth
            if self._step_cost > 0:
                depth = min(depth, int(math.floor(left / self._step_cost + 1e-9)))
            v, c_more = 0.0, depth * self._step_cost
            if depth > 0 and rate > 0:
                if work is None:
                    work = np.ascontiguousarray(searched.copy())
                p = apply_motion(state.pose, action.motion)
                undo = None
                if self._use[a]:
                    undo = _mark_view(work, p, self._fps[a], sub)
                value, c_more = _coverage.best_continuation(
                    p.x, p.y, p.heading, depth, self.discount, work, weight, sub, self._obstacles, self._turn,
                    self._adv, self._fps, self._use, self._cost, left, gains[a], cost, rate, self._step_cost)
                v = rate * float(value)
                if undo is not None:
                    work.reshape(-1)[undo] = False
            c_path = cost + float(c_more)
            return gain_rate(gains[a] + v, c_path)

        return path_rate

    def diagnostics(self) -> dict[str, Any]:
        """Distinct observations estimated at the last decision, the fitted rate and every score."""
        return {"iterations": self.last_evaluations, "rate": self.last_rate, "scores": self.last_scores}



def _mark_view(searched: np.ndarray, pose: Pose, fp: np.ndarray, sub: int) -> np.ndarray:
    """Mark the unsearched sub-cells of the view from ``pose`` searched; their flat indices."""
    from ..footprint import Footprint, footprint_subcells

    rows, cols = searched.shape[0] // sub, searched.shape[1] // sub
    cells = footprint_subcells(pose, Footprint(float(fp[0]), float(fp[1]), float(fp[2])), sub, rows, cols)
    flat = cells[:, 1] * searched.shape[1] + cells[:, 0]
    fresh: np.ndarray = flat[~searched.reshape(-1)[flat]]
    searched.reshape(-1)[fresh] = True
    return fresh
