"""The planner interface, the mission state planners see, and the registry of planners.

A planner is two methods: ``plan(state) -> Action`` and
``update(action, observation)``.  Planners are built by name from the registry; third-party
packages add their own through the entry-point group ``geoplan.planners`` (the entry point
names a factory ``factory(mission, rng, **options) -> Planner``).  A planner may also have
``finished(state) -> bool``, true when it has nothing left to do although some action is
still affordable (the fixed pattern, once none of its paying steps is); the mission then
ends (:func:`planner_finished`).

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

import logging
from dataclasses import dataclass
from importlib.metadata import entry_points
from typing import Any, Callable, Protocol, runtime_checkable

import numpy as np

from knowledge.errors import GeoplanError
from knowledge.inference import AnyBelief

from ..mission import Mission
from ..rover import Action, Pose, action_mask
from ..sensors import Observation, RoverMap

__all__ = ["Planner", "MissionState", "PlannerError", "register_planner", "available_planners", "make_planner",
           "planner_finished", "ENTRY_POINT_GROUP", "planner_options"]

log = logging.getLogger(__name__)

from .options import BUILTIN_OPTIONS, ENTRY_POINT_GROUP, Option, OptionError, check_options  # noqa: E402


class PlannerError(GeoplanError, ValueError):
    """A planner cannot be built or has no action to take."""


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


Factory = Callable[..., Planner]
_BUILTIN: dict[str, Factory] = {}


def register_planner(name: str, factory: Factory) -> None:
    """Register a planner factory under ``name`` (used by the built-in planners)."""
    _BUILTIN[name] = factory


def _entry_point_factories() -> dict[str, Factory]:
    out: dict[str, Factory] = {}
    for ep in entry_points(group=ENTRY_POINT_GROUP):
        try:
            out[ep.name] = ep.load()
        except Exception as exc:  # a broken plug-in must not break the built-ins
            log.warning("planner plug-in %s (%s) failed to load: %s", ep.name, ep.value, exc)
    return out


def _registry() -> dict[str, Factory]:
    from . import builtin, mcts  # noqa: F401  (register the built-in planners)

    return {**_entry_point_factories(), **_BUILTIN}


def available_planners() -> list[str]:
    """Names of every planner: the built-ins and the plug-ins of ``geoplan.planners``."""
    return sorted(_registry())


def planner_options(name: str) -> tuple[Option, ...] | None:
    """The options planner ``name`` declares (None: a plug-in that declares none)."""
    reg = _registry()
    if name not in reg:
        raise _unknown_planner(name, reg)
    declared = getattr(reg[name], "OPTIONS", None)
    if declared is None and name in _BUILTIN:
        declared = BUILTIN_OPTIONS.get(name)
    return None if declared is None else tuple(declared)


def _unknown_planner(name: str, reg: dict[str, Factory]) -> PlannerError:
    import difflib

    close = difflib.get_close_matches(name, list(reg), n=1)
    return PlannerError(f"unknown planner '{name}'" + (f"; did you mean '{close[0]}'?" if close else "")
                        + f" (available: {', '.join(sorted(reg))})")


def make_planner(name: str, mission: Mission, rng: np.random.Generator, **options: Any) -> Planner:
    """Build the planner ``name`` for ``mission``, its randomness from ``rng``.

    The options are checked against the planner's declaration first (:func:`planner_options`);
    an error inside the planner's constructor is then the planner's own and is not disguised.
    """
    reg = _registry()
    if name not in reg:
        raise _unknown_planner(name, reg)
    declared = planner_options(name)
    try:
        checked = check_options(name, declared, options)
    except OptionError as exc:
        raise PlannerError(str(exc)) from None
    if declared is not None:
        return reg[name](mission, rng, **checked)
    try:  # a plug-in that declares no options: a wrong keyword is the likely TypeError
        return reg[name](mission, rng, **checked)
    except TypeError as exc:
        if "unexpected keyword argument" not in str(exc):
            raise
        raise PlannerError(f"planner '{name}' does not take these options: {exc} (it declares no OPTIONS)") from None
