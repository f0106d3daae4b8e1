"""A stronger Greedy: expected information gain per cost, estimated with less noise.

The paper's Greedy (:class:`geoplan.planners.builtin.GreedyPlanner`, ``greedy``) draws 20
readings per action in Python and scores each action on its own.  ``greedy_plus`` chooses by
the same criterion (expected gain / cost, the highest wins) but estimates the gain better:

- **Duplicate actions are evaluated once.**  Two actions whose readings are the same
  observation (a local sensor read in the same cell, e.g. the four rotate-in-place UV actions;
  a footprint from the same pose) share one estimate (:func:`observation_key`).
- **Exact expectation where the outcome space is small.**  A local sensor reads a few cell
  variables; every joint outcome is enumerated with its predictive probability and the gain
  is the exact expectation ``sum_z P(z) (H - H(. | z))`` (:func:`exact_local_gain`).  Readings
  whose predictive cannot be read off the belief fall back to sampling.
- **Many compiled samples with common random numbers.**  A footprint's outcome space (how many
  new rocks, each read on three features) is far too large to enumerate; its gain is the mean
  of ``samples`` readings drawn by the compiled rollout of :mod:`geoplan.planners._rollout`
  (one action, no rollout beyond it), sample ``j`` of every action drawn from the same seed
  (common random numbers: the siblings' estimates share their noise, so their differences,
  which decide the choice, are less noisy).  Missions the compiled rollout does not support
  (the general engine, densities that depend on the target, motions with a cost) are sampled
  in Python, as the paper's Greedy does.
"""

from __future__ import annotations

import itertools
import math
from typing import Any, Callable

import numpy as np

from knowledge.names import CELL

from ..mission import Mission
from ..rover import Action, apply_motion
from ..sensors import Observation, coverage, observe_belief
from ..errors import PlannerError
from .base import MissionState

__all__ = ["GreedyPlusPlanner", "RatePlanner", "observation_key", "exact_local_gain", "GainEstimator"]

#: the most joint outcomes of a local sensor enumerated exactly
MAX_OUTCOMES = 512


def observation_key(mission: Mission, state: MissionState, a: int) -> tuple[Any, ...]:
    """What action ``a`` observes from ``state``: equal keys read the same thing.

    A local sensor reads its cell (the heading does not matter); a footprint sees from a pose;
    no sensor reads nothing.
    """
    action = mission.actions[a]
    pose = apply_motion(state.pose, action.motion)
    if action.sensor is None:
        return ("none",)
    spec = mission.sensors[action.sensor]
    if spec.kind == "local":
        return (action.sensor, pose.x, pose.y)
    return (action.sensor, pose.x, pose.y, pose.heading)


def gain_rate(gain: float, cost: float) -> float:
    """Information per unit of budget, the score both planners maximise: an action that costs
    nothing is worth infinitely much if it gains anything, and nothing otherwise."""
    return gain / cost if cost > 0 else (math.inf if gain > 0 else 0.0)


def _local_reads(mission: Mission, sensor: str) -> list[str]:
    model = mission.model
    return [r for r in model.sensors[mission.sensors[sensor].reads].readings if model.variables[r].plate == CELL]


def _predictive(belief: Any, reading: str, cell: tuple[int, int]) -> np.ndarray | None:
    """P(reading | everything folded in), shape (card,), or None when it cannot be read off
    the belief exactly (a reading of several parents or through a kernel)."""
    v = belief.model.variables[reading]
    if len(v.parents) != 1 or v.kernel is not None:
        return None
    try:
        parent = belief.marginal(v.parents[0], cell)
    except Exception:  # a parent without a marginal of its own (a bare reading's target)
        return None
    p = np.asarray(v.table, dtype=float) @ np.asarray(parent, dtype=float)
    s = p.sum()
    return p / s if s > 0 else None


def exact_local_gain(state: MissionState, sensor: str, cell: tuple[int, int]) -> float | None:
    """The exact expected information gain (bits) of reading local ``sensor`` in ``cell``
    (``(row, col)``): every joint outcome of its readings enumerated, each weighted by its
    predictive probability (the readings after the first given the ones before).  None when
    an outcome's predictive cannot be computed or there are more than :data:`MAX_OUTCOMES`."""
    m = state.mission
    belief = state.belief
    reads = _local_reads(m, sensor)
    if not reads:
        return 0.0
    cards = [m.model.variables[r].card for r in reads]
    if math.prod(cards) > MAX_OUTCOMES:
        return None
    h0 = belief.entropy()
    total = 0.0
    for outcome in itertools.product(*(range(c) for c in cards)):
        prob = 1.0
        with belief.trial():
            for r, z in zip(reads, outcome):
                p = _predictive(belief, r, cell)
                if p is None:
                    return None
                prob *= float(p[z])
                if prob <= 0.0:
                    break
                belief.update(r, cell, int(z))
            h = belief.entropy()
        if prob > 0.0:
            total += prob * (h0 - h)
    return total


def _python_gain(state: MissionState, action: Action, samples: int, rng: np.random.Generator) -> float:
    """Mean gain (bits) of ``action`` over ``samples`` readings drawn from the belief in Python
    (as the paper's Greedy estimates it; for missions the compiled rollout does not play)."""
    m = state.mission
    pose = apply_motion(state.pose, action.motion)
    spec = m.sensors[action.sensor] if action.sensor else None
    if spec is None:
        return 0.0
    cov = coverage(spec, pose, state.rmap) if spec.kind == "footprint" else None
    total = 0.0
    for _ in range(samples):
        with state.belief.trial():
            _, dh = observe_belief(state.belief, state.rmap, spec, pose, rng, update_map=False, cov=cov)
        total -= dh
    return total / samples


class GainEstimator:
    """Expected gains of a set of actions from one state: one estimate per distinct
    observation, exact for local sensors where possible, otherwise ``samples`` compiled
    samples with common random numbers (or Python samples where compiled rollouts are not
    supported)."""

    def __init__(self, state: MissionState, rng: np.random.Generator, samples: int, exact: bool = True,
                 common: bool = True, compiled: bool = True, spare: int = 4000) -> None:
        from . import _rollout

        self.state = state
        self.samples = int(samples)
        self.exact = exact
        self.common = common
        self.rng = rng
        self.seed = int(rng.integers(0, 2**63 - 1))
        # the compiled samples call the tree engine's rollout (_rollout.rollout); on the general
        # engine the samples are drawn in Python
        self.compiled = (compiled and getattr(state.belief, "engine", "") == "tree"
                         and _rollout.supported(state.mission, state.belief))
        self._run: Callable[[int, np.random.Generator], float] | None = None
        self._spare = spare
        self.cache: dict[tuple[Any, ...], float] = {}
        self.evaluations = 0

    def _compiled(self) -> Callable[[int, np.random.Generator], float]:
        if self._run is None:
            from knowledge.inference import Belief

            from . import _rollout

            st = self.state
            belief, rmap = st.belief, st.rmap
            assert isinstance(belief, Belief)  # compiled samples run on the tree engine only (see __init__)
            arr = _rollout.prepare(st.mission, belief, rmap, spare=self._spare)
            S, P, W = belief.kernel_arrays()
            pose, budget = st.pose, float(st.budget)

            def run(a: int, rng: np.random.Generator) -> float:
                gain, _, _ = _rollout.rollout(np.array([a], dtype=np.int64), pose.x, pose.y, pose.heading, budget, rng,
                                              S, P, W, belief.n_copies, rmap.searched, arr.geometry, arr.actions,
                                              arr.sensors, arr.density, arr.inst, arr.n_inst, arr.cell_unit,
                                              arr.scratch, 0)
                return float(gain)

            self._run = run
        return self._run

    def gain(self, a: int) -> float:
        """The expected gain (bits) of action ``a`` (index into the mission's actions)."""
        st = self.state
        m = st.mission
        key = observation_key(m, st, a)
        if key in self.cache:
            return self.cache[key]
        action = m.actions[a]
        self.evaluations += 1
        value: float | None = None
        if action.sensor is None:
            value = 0.0
        else:
            spec = m.sensors[action.sensor]
            if spec.kind == "local" and self.exact:
                pose = apply_motion(st.pose, action.motion)
                value = exact_local_gain(st, action.sensor, pose.cell)
            if value is None:
                value = self._sampled(a)
        self.cache[key] = value
        return value

    def _sampled(self, a: int) -> float:
        st = self.state
        if not self.compiled:
            rng = np.random.default_rng([self.seed, 0]) if self.common else self.rng
            return _python_gain(st, st.mission.actions[a], self.samples, rng)
        run = self._compiled()
        total = 0.0
        if self.common:
            for j in range(self.samples):
                total += run(a, np.random.default_rng([self.seed, j]))
        else:
            for _ in range(self.samples):
                total += run(a, self.rng)
        return total / self.samples


class RatePlanner:
    """What ``greedy_plus`` and ``lookahead`` share: the gain estimator's options, the available
    actions, and the choice of the highest score (the first on a tie, every score recorded).
    A subclass says how an action is scored (:meth:`scorer`)."""

    name = "rate"

    def __init__(self, mission: Mission, rng: np.random.Generator, samples: int = 32, exact: bool = True,
                 common: bool = True, compiled: bool = True) -> None:
        if samples < 1:
            raise PlannerError(f"{self.name} needs at least 1 sample per action")
        self.mission = mission
        self.rng = rng
        self.samples = int(samples)
        self.exact = bool(exact)
        self.common = bool(common)
        self.compiled = bool(compiled)
        self.last_scores: list[tuple[str, float]] = []
        self.last_evaluations = 0

    def scorer(self, state: MissionState, avail: list[int], est: GainEstimator) -> Callable[[int], float]:
        """The score of each available action (a function of its index), from ``state``."""
        raise NotImplementedError

    def plan(self, state: MissionState) -> Action:
        m = state.mission
        avail = [int(i) for i in np.nonzero(state.mask())[0]]
        if not avail:
            raise PlannerError("no action is available")
        est = GainEstimator(state, self.rng, self.samples, self.exact, self.common, self.compiled)
        score = self.scorer(state, avail, est)
        best, best_score = avail[0], -math.inf
        self.last_scores = []
        for a in avail:
            value = score(a)
            self.last_scores.append((m.actions[a].name, value))
            if value > best_score:
                best, best_score = a, value
        self.last_evaluations = est.evaluations
        return m.actions[best]

    def update(self, action: Action, observation: Observation) -> None:
        pass


class GreedyPlusPlanner(RatePlanner):
    """The highest expected information gain per cost, estimated once per distinct
    observation, exactly for local sensors, with ``samples`` compiled common-random-number
    samples for footprints (see the module docstring)."""

    name = "greedy_plus"

    def scorer(self, state: MissionState, avail: list[int], est: GainEstimator) -> Callable[[int], float]:
        m = state.mission
        return lambda a: gain_rate(est.gain(a), m.cost(m.actions[a]))

    def diagnostics(self) -> dict[str, Any]:
        """Distinct observations estimated at the last decision, and every action's score."""
        return {"iterations": self.last_evaluations, "scores": self.last_scores}
