"""The baseline planners of the paper: random, fixed pattern and greedy (docs/model.md section 13)."""

from __future__ import annotations

from typing import Any

import numpy as np

from ..rover import Action, Motion, apply_motion, action_mask
from ..sensors import Observation, coverage, observe_belief
from ..mission import Mission
from ..errors import PlannerError
from .base import MissionState

__all__ = ["RandomPlanner", "FixedPlanner", "GreedyPlanner", "expected_gain"]


class RandomPlanner:
    """Uniform over the available, affordable actions."""

    name = "random"

    def __init__(self, mission: Mission, rng: np.random.Generator) -> None:
        self.rng = rng

    def plan(self, state: MissionState) -> Action:
        acts = state.available()
        if not acts:
            raise PlannerError("no action is available")
        return acts[int(self.rng.integers(len(acts)))]

    def update(self, action: Action, observation: Observation) -> None:
        pass


class FixedPlanner:
    """The mission file's fixed pattern, repeated.

    At a border (or an obstacle) a step whose motion is blocked turns left by 90 degrees as
    often as needed (up to three times) before it moves; a step whose sensor is not affordable
    is skipped.
    """

    name = "fixed"

    def __init__(self, mission: Mission, rng: np.random.Generator) -> None:
        if not mission.fixed_pattern:
            raise PlannerError("the mission file declares no fixed pattern (add 'fixed: pattern:')")
        self.pattern = mission.fixed_pattern
        self.k = 0

    def _choose(self, state: MissionState) -> tuple[int, Action]:
        """The next step's index in the pattern (counted on from ``k``) and its action; ``k`` is
        not changed (``update`` moves on), so that ``plan`` asked twice answers the same."""
        m = state.mission
        for i in range(len(self.pattern)):
            step = self.pattern[(self.k + i) % len(self.pattern)]
            if m.cost(step) > state.budget + 1e-12:
                continue
            for extra in range(4):
                cand = Action(self._turned(step.motion, extra), step.sensor)
                if action_mask(state.pose, [cand], m.rows, m.cols, state.budget, m.costs, m.obstacles)[0]:
                    return self.k + i, cand
        raise PlannerError("no step of the fixed pattern is possible here")

    @staticmethod
    def _turned(motion: Motion, extra: int) -> Motion:
        if extra == 0:
            return motion
        return Motion(f"{motion.name}(left{90 * extra})", motion.turn + 2 * extra, motion.advance, motion.cost)

    def plan(self, state: MissionState) -> Action:
        return self._choose(state)[1]

    def finished(self, state: MissionState) -> bool:
        """True once no step of the pattern that costs budget is affordable: the free steps
        left (``[forward, none]``) would repeat for ever."""
        m = state.mission
        return not any(0.0 < m.cost(step) <= state.budget + 1e-12 for step in self.pattern)

    def update(self, action: Action, observation: Observation) -> None:
        """Move on past the pattern step that ``action`` played: the first step from ``k`` on
        with its sensor and its motion (or that motion turned further left).  ``plan`` skips a
        step only when it is unaffordable or blocked, and then so is every equal step, so this
        is the step ``plan`` chose.  An action that is no step of the pattern leaves ``k``."""
        for i in range(len(self.pattern)):
            step = self.pattern[(self.k + i) % len(self.pattern)]
            if step.sensor == action.sensor and any(self._turned(step.motion, e).name == action.motion.name
                                                    for e in range(4)):
                self.k += i + 1
                return

    def get_state(self) -> dict[str, Any]:
        """Where in the pattern the planner is (saved between on-board steps)."""
        return {"k": self.k}

    def set_state(self, state: dict[str, Any]) -> None:
        self.k = int(state.get("k", 0))


def expected_gain(state: MissionState, action: Action, samples: int, rng: np.random.Generator) -> float:
    """Mean information gain (bits) of ``action`` over ``samples`` readings drawn from the belief."""
    m = state.mission
    pose = apply_motion(state.pose, action.motion)
    spec = m.sensors[action.sensor] if action.sensor else None
    if spec is None:
        return 0.0
    total = 0.0
    belief = state.belief
    cov = coverage(spec, pose, state.rmap) if spec.kind == "footprint" else None
    for _ in range(samples):
        with belief.trial():
            _, dh = observe_belief(belief, state.rmap, spec, pose, rng, update_map=False, cov=cov)
        total += -dh
    return total / samples


class GreedyPlanner:
    """Highest sampled expected information gain per cost (``samples`` readings per action)."""

    name = "greedy"

    def __init__(self, mission: Mission, rng: np.random.Generator, samples: int = 20) -> None:
        if samples < 1:
            raise PlannerError("greedy needs at least 1 sample per action")
        self.rng = rng
        self.samples = int(samples)
        self.last_scores: list[tuple[str, float]] = []

    def plan(self, state: MissionState) -> Action:
        acts = state.available()
        if not acts:
            raise PlannerError("no action is available")
        best, best_score = acts[0], -np.inf
        self.last_scores = []
        for a in acts:
            cost = state.mission.cost(a)
            gain = expected_gain(state, a, self.samples, self.rng)
            score = gain / cost if cost > 0 else (np.inf if gain > 0 else 0.0)
            self.last_scores.append((a.name, score))
            if score > best_score:
                best, best_score = a, score
        return best

    def update(self, action: Action, observation: Observation) -> None:
        pass

