"""The planner interface and the mission state planners see.

A planner is two methods: ``plan(state) -> Action`` and
``update(action, observation)``.  Planners are built by name from the registry
(:mod:`geoplan.planners.registry`).  A planner may also have
``finished(state) -> bool``, true when it has nothing left to do although some action is
still affordable (the fixed pattern, once none of its paying steps is); the mission then
ends (:func:`planner_finished`).  A planner that holds resources beyond memory (MCTS's
process pool with ``workers > 1``) has ``close()``, and whoever built it calls it when the
planner is done with (:func:`closing_planner`); ``close()`` may be called more than once.

Two rules make a planner repeatable on board (docs/model.md section 14).  It draws its
randomness, during ``plan``, from the generator it was built with: before decision k the
mission loop sets that generator in place to ``decision_rng(seed, k)``
(:func:`geoplan.simulate.reseed_for_decision`), so a planner that derives generators of its
own in its constructor falls outside the rule.  And ``plan`` changes nothing that must
survive the step: what the planner carries from one step to the next is moved on in
``update`` and saved through ``get_state()`` / ``set_state(dict)`` (JSON-ready), because on
board ``plan`` runs in a process that writes nothing back and ``observe`` rebuilds the
planner to call ``update``.  What lives only in memory (MCTS's reused tree) is lost between
on-board steps.
"""

from __future__ import annotations

from contextlib import contextmanager
from dataclasses import dataclass
from typing import Any, Iterator, Protocol, TypeVar, runtime_checkable

import numpy as np

from knowledge.inference import AnyBelief

from ..errors import PlannerError
from ..mission import Mission
from ..rover import Action, Pose, action_mask
from ..sensors import Observation, RoverMap

__all__ = ["Planner", "MissionState", "PlannerError", "planner_finished", "close_planner", "closing_planner"]


@dataclass
class MissionState:
    """What a planner may look at: the mission, the pose, the budget, the belief and the map.

    Planners must not change ``belief`` or ``rmap``: copy them to simulate.
    """

    mission: Mission
    pose: Pose
    budget: float
    belief: AnyBelief
    rmap: RoverMap
    step: int = 0

    def mask(self, actions: list[Action] | None = None) -> np.ndarray:
        """Available and affordable actions among ``actions`` (default: the mission's action set)."""
        m = self.mission
        return action_mask(self.pose, m.actions if actions is None else actions, m.rows, m.cols, self.budget,
                           m.costs, m.obstacles)

    def available(self) -> list[Action]:
        acts = self.mission.actions
        return [a for a, ok in zip(acts, self.mask(acts)) if ok]


def planner_finished(planner: Any, state: "MissionState") -> bool:
    """Whether ``planner`` says it has nothing left to do in ``state`` (its optional
    ``finished`` method; planners without one play while an action is affordable)."""
    done = getattr(planner, "finished", None)
    return bool(done(state)) if callable(done) else False


@runtime_checkable
class Planner(Protocol):
    """Choose the next action; hear what it produced."""

    name: str

    def plan(self, state: MissionState) -> Action:
        """The next action (one of ``state.available()``, or a pattern action for fixed planners)."""
        ...

    def update(self, action: Action, observation: Observation) -> None:
        """Called after ``action`` was taken and produced ``observation``."""
        ...


def close_planner(planner: Any) -> None:
    """Release what ``planner`` holds beyond memory (its optional ``close`` method)."""
    close = getattr(planner, "close", None)
    if callable(close):
        close()


_P = TypeVar("_P")


@contextmanager
def closing_planner(planner: _P) -> Iterator[_P]:
    """Within the block, ``planner``; on leaving it, however, :func:`close_planner`."""
    try:
        yield planner
    finally:
        close_planner(planner)
