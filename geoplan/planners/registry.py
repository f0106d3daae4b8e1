"""The registry of planners: the built-in ones, those registered in Python, the plug-ins.

Planners are built by name (:func:`make_planner`); third-party packages add their own
through the entry-point group ``geoplan.planners`` (the entry point names a factory
``factory(mission, rng, **options) -> Planner``), or in Python with :func:`register_planner`.
A plug-in cannot shadow a built-in planner; a planner registered in Python can.

The built-in planners are imported on first use (they load numba), so that listing the
planners' names (:func:`geoplan.planners.options.planner_names`) compiles nothing.
"""

from __future__ import annotations

import inspect
import logging
from importlib.metadata import entry_points
from typing import Any, Callable

import numpy as np

from ..errors import OptionError, PlannerError
from ..mission import Mission
from .base import Planner
from .options import BUILTIN_OPTIONS, ENTRY_POINT_GROUP, Option, check_options

__all__ = ["register_planner", "available_planners", "make_planner", "planner_options", "ENTRY_POINT_GROUP"]

log = logging.getLogger(__name__)

Factory = Callable[..., Planner]
#: the planners registered in Python (:func:`register_planner`), by name
_REGISTERED: dict[str, Factory] = {}


def register_planner(name: str, factory: Factory) -> None:
    """Register a planner factory under ``name`` (it takes the place of a built-in of that name)."""
    _REGISTERED[name] = factory


def _builtin_factories() -> dict[str, Factory]:
    """The built-in planners, by the names of :data:`~geoplan.planners.options.BUILTIN_PLANNERS`."""
    from .builtin import FixedPlanner, GreedyPlanner, RandomPlanner
    from .greedy_plus import GreedyPlusPlanner
    from .lookahead import LookaheadPlanner
    from .mcts import MCTSPlanner

    return {"random": RandomPlanner, "fixed": FixedPlanner, "greedy": GreedyPlanner, "mcts": MCTSPlanner,
            "greedy_plus": GreedyPlusPlanner, "lookahead": LookaheadPlanner}


def _entry_point_factories() -> dict[str, Factory]:
    out: dict[str, Factory] = {}
    for ep in entry_points(group=ENTRY_POINT_GROUP):
        try:
            out[ep.name] = ep.load()
        except Exception as exc:  # a broken plug-in must not break the built-ins
            log.warning("planner plug-in %s (%s) failed to load: %s", ep.name, ep.value, exc)
    return out


def _registry() -> dict[str, Factory]:
    """Every planner by name: plug-ins, then the built-ins over them, then those registered in Python."""
    return {**_entry_point_factories(), **_builtin_factories(), **_REGISTERED}


def available_planners() -> list[str]:
    """Names of every planner: the built-ins and the plug-ins of ``geoplan.planners``."""
    return sorted(_registry())


def planner_options(name: str) -> tuple[Option, ...] | None:
    """The options planner ``name`` declares (None: a plug-in that declares none)."""
    reg = _registry()
    if name not in reg:
        raise _unknown_planner(name, reg)
    declared = getattr(reg[name], "OPTIONS", None)
    if declared is None and (name in _REGISTERED or name in BUILTIN_OPTIONS):  # a plug-in never shadows these
        declared = BUILTIN_OPTIONS.get(name)
    return None if declared is None else tuple(declared)


def _unknown_planner(name: str, reg: dict[str, Factory]) -> PlannerError:
    import difflib

    close = difflib.get_close_matches(name, list(reg), n=1)
    return PlannerError(f"unknown planner '{name}'" + (f"; did you mean '{close[0]}'?" if close else "")
                        + f" (available: {', '.join(sorted(reg))})")


def make_planner(name: str, mission: Mission, rng: np.random.Generator, **options: Any) -> Planner:
    """Build the planner ``name`` for ``mission``, its randomness from ``rng``.

    The options are checked against the planner's declaration first (:func:`planner_options`),
    then against its factory's signature (a plug-in that declares no options, or whose
    declaration disagrees with its factory); an error inside the planner's constructor is then
    the planner's own and is not disguised, whatever its type.
    """
    reg = _registry()
    if name not in reg:
        raise _unknown_planner(name, reg)
    declared = planner_options(name)
    try:
        checked = check_options(name, declared, options)
    except OptionError as exc:
        raise PlannerError(str(exc)) from None
    factory = reg[name]
    why = _signature_mismatch(factory, mission, rng, checked)
    if why is not None:
        said = "it declares no OPTIONS" if declared is None else "its OPTIONS declare more than its factory takes"
        raise PlannerError(f"planner '{name}' does not take these options: {why} ({said})")
    return factory(mission, rng, **checked)


def _signature_mismatch(factory: Factory, mission: Mission, rng: np.random.Generator,
                        options: dict[str, Any]) -> str | None:
    """Why ``factory(mission, rng, **options)`` does not fit the factory's signature; None if it does
    (or if the factory has no signature to read, a built-in callable: then its call says)."""
    try:
        signature = inspect.signature(factory)
    except (TypeError, ValueError):
        return None
    try:
        signature.bind(mission, rng, **options)
    except TypeError as exc:
        return str(exc)
    return None
