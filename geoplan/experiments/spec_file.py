"""Reading experiment files: every problem at once, each ``path:line:column: error: ...`` with a hint.

:func:`load_experiment` validates a file with the same messages as knowledge and mission
files.  The options of a policy are checked against the keyword parameters of its planner's
factory (their names and, where annotated, their types), and the planner is built once on
the mission to catch bad values.  :func:`load_reference` reads a file of published numbers.
"""

from __future__ import annotations

import difflib
import hashlib
import inspect
import re
import types
import typing
from pathlib import Path
from typing import Any

import numpy as np

from knowledge._yaml import Node, read_yaml
from knowledge.errors import KnowledgeError

from ..mission import CheckerBase, Mission, load_mission, resolve_mission_path
from ..planners import PlannerError, available_planners, close_planner, make_planner
from .spec import FORMAT, PARALLEL_OPTIONS, ExperimentSpec, Policy, Reference, resolve_experiment_path

__all__ = ["load_experiment", "load_reference", "planner_parameters"]

_TOP = ("geoplan-experiment", "name", "description", "pack", "reference", "policies", "budgets", "trials", "seed")
_NAME = re.compile(r"^[A-Za-z0-9][A-Za-z0-9_.+\-]*$")


def planner_parameters(planner: str) -> dict[str, inspect.Parameter] | None:
    """The options planner ``planner`` accepts: its factory's keyword parameters after ``(mission, rng)``.

    Returns None when the factory takes ``**options`` (anything goes).

    >>> sorted(planner_parameters("greedy"))
    ['samples']
    """
    from ..planners.registry import _registry

    factory = _registry()[planner]
    params = list(inspect.signature(factory).parameters.values())[2:]
    if any(p.kind is inspect.Parameter.VAR_KEYWORD for p in params):
        return None
    return {p.name: p for p in params if p.kind in (inspect.Parameter.POSITIONAL_OR_KEYWORD,
                                                     inspect.Parameter.KEYWORD_ONLY)}


def _option_types(planner: str) -> dict[str, Any]:
    from ..planners.registry import _registry

    factory = _registry()[planner]
    target = factory.__init__ if inspect.isclass(factory) else factory
    try:
        return typing.get_type_hints(target)
    except Exception:  # an annotation that does not resolve: check names only
        return {}


def _accepts(hint: Any, value: Any) -> bool:
    """Whether ``value`` (a YAML scalar) fits the annotation ``hint``."""
    if hint is Any:
        return True
    args = typing.get_args(hint)
    if typing.get_origin(hint) in (typing.Union, types.UnionType):
        return any(_accepts(a, value) for a in args)
    if hint is type(None):
        return value is None
    if hint is bool:
        return isinstance(value, bool)
    if hint is int:
        return isinstance(value, int) and not isinstance(value, bool)
    if hint is float:
        return isinstance(value, (int, float)) and not isinstance(value, bool)
    if hint is str:
        return isinstance(value, str)
    return True  # a type the file cannot spell: leave it to the planner


def _hint_text(hint: Any) -> str:
    return getattr(hint, "__name__", None) or str(hint).replace("typing.", "").replace("NoneType", "None")


class _ExperimentChecker(CheckerBase):
    def run_experiment(self, root: Node, base: Path) -> ExperimentSpec:
        top = self.mapping(root, "the experiment file", _TOP, ("geoplan-experiment", "pack", "policies", "budgets",
                                                                "trials"))
        if top is None:
            self.d.raise_if_errors()
            raise KnowledgeError("the experiment file is not a mapping", self.path)
        v = top.get("geoplan-experiment")
        if v is not None and (v.kind != "number" or v.value != FORMAT):
            self.err(v, f"unsupported experiment format {v.shown}, expected {FORMAT}",
                     f"write 'geoplan-experiment: {FORMAT}'", key="geoplan-experiment")
        mission = self.pack(top.get("pack"), base)
        reference = self.reference(top.get("reference"), base)
        policies = self.policies(top.get("policies"), mission)
        budgets = self.budgets(top.get("budgets"))
        trials = int(self.number(top.get("trials"), "trials", 1, 1_000_000, True, 1) or 1)
        seed = int(self.number(top.get("seed"), "seed", 0, 2**63 - 1, True, 0) or 0)
        self.d.raise_if_errors()
        assert mission is not None
        return ExperimentSpec(self.text(top.get("name"), "name", Path(self.path).stem), mission, policies, budgets,
                              trials, seed, self.text(top.get("description"), "description"), reference, self.path,
                              _fingerprint(mission))

    # pack and reference open alike (an optional file name relative to the experiment file),
    # alike in shape only: each then looks for and reads its own kind of file
    def pack(self, node: Node | None, base: Path) -> Mission | None:
        if node is None:
            return None
        name = self.text(node, "pack")
        if not name:
            return None
        local = base / name
        if local.exists():
            path = local
        else:
            from geoplan.domains import available, pack_path

            try:
                path = pack_path(name)
            except KeyError:
                self.err(node, f"the pack '{name}' is neither a folder or mission file (looked in {base}) nor a "
                               f"built-in domain pack",
                         f"give a path relative to the experiment file, or one of: {', '.join(available())}",
                         key="pack")
                return None
        try:
            return load_mission(resolve_mission_path(path))
        except KnowledgeError as exc:
            self.d.items.extend(exc.diagnostics)
            if not exc.diagnostics:
                self.err(node, str(exc), key="pack")
            return None

    # (opens like pack above, see there)
    def reference(self, node: Node | None, base: Path) -> Reference | None:
        if node is None:
            return None
        name = self.text(node, "reference")
        if not name:
            return None
        path = base / name
        if not path.is_file():
            self.err(node, f"the reference file '{name}' does not exist (looked in {base})",
                     "give a path relative to the experiment file, or leave 'reference' out", key="reference")
            return None
        try:
            return load_reference(path)
        except KnowledgeError as exc:
            self.d.items.extend(exc.diagnostics)
            return None

    def policies(self, node: Node | None, mission: Mission | None) -> list[Policy]:
        if node is None:
            return []
        if node.kind != "mapping" or not node.value:
            self.err(node, f"policies must be a mapping of names to planners, found {node.shown}",
                     "write e.g. 'policies: {Greedy: {planner: greedy}, MCTS-50: {planner: mcts, options: "
                     "{iterations: 50}}}'", key="policies")
            return []
        known = available_planners()
        out = []
        for name, pn in node.value.items():
            if not _NAME.match(name):
                self.err(node.pos_of(name), f"the policy name '{name}' is not a plain name",
                         "use letters, digits and _ . + - (e.g. MCTS-50), starting with a letter or digit",
                         key=name)
            if pn.kind == "string":  # shorthand: the planner's name alone
                planner_node, options_node = pn, None
            else:
                pm = self.mapping(pn, f"policy '{name}'", ("planner", "options"), ("planner",))
                if pm is None:
                    continue
                planner_node, options_node = pm.get("planner"), pm.get("options")
                if planner_node is None:
                    continue
            planner = self.text(planner_node, f"the planner of '{name}'")
            if planner not in known:
                close = difflib.get_close_matches(planner, known, n=1)
                self.err(planner_node, f"policy '{name}' names the unknown planner '{planner}'",
                         f"did you mean '{close[0]}'?" if close else f"planners: {', '.join(known)}", key="planner")
                continue
            options = self.options(options_node, name, planner)
            if options is None:
                continue
            if mission is not None:
                try:
                    close_planner(make_planner(planner, mission, np.random.default_rng(0), **options))
                except PlannerError as exc:
                    self.err(options_node or planner_node, f"policy '{name}': {exc}",
                             "change the option's value", key="options")
                    continue
            out.append(Policy(name, planner, options))
        return out

    def options(self, node: Node | None, name: str, planner: str) -> dict[str, Any] | None:
        if node is None:
            return {}
        if node.kind != "mapping":
            self.err(node, f"the options of '{name}' must be a mapping, found {node.shown}",
                     "write e.g. 'options: {iterations: 50}'", key="options")
            return None
        params = planner_parameters(planner)
        hints = _option_types(planner)
        ok = True
        out: dict[str, Any] = {}
        for key, vn in node.value.items():
            value = vn.plain()
            if key in PARALLEL_OPTIONS:
                self.err(node.pos_of(key), f"policy '{name}' sets '{key}', the planner's own parallelism; an "
                                           "experiment runs one mission per core and switches it off",
                         f"remove '{key}' (spread the missions over more cores with --workers, or over a cluster "
                         "with --scheduler)", key=key)
                ok = False
                continue
            if params is not None and key not in params:
                valid = [p for p in params if p not in PARALLEL_OPTIONS]
                close = difflib.get_close_matches(key, valid, n=1)
                self.err(node.pos_of(key), f"planner '{planner}' (policy '{name}') has no option '{key}'",
                         (f"did you mean '{close[0]}'? " if close else "")
                         + f"options of '{planner}': {', '.join(valid) or 'none'}", key=key)
                ok = False
                continue
            hint = hints.get(key)
            if hint is not None and not _accepts(hint, value):
                self.err(vn, f"option '{key}' of '{name}' is {vn.shown}, expected {_hint_text(hint)}",
                         f"give '{key}' a value of type {_hint_text(hint)}", key=key)
                ok = False
                continue
            out[key] = value
        return out if ok else None

    def budgets(self, node: Node | None) -> list[float]:
        if node is None:
            return []
        items = node.value if node.kind == "list" else [node]
        out: list[float] = []
        for item in items:
            b = self.number(item, "a budget", 0, None)
            if b is not None:
                if b in out:
                    self.err(item, f"the budget {b:g} is listed twice", "list each budget once", key="budgets")
                out.append(b)
        if node.kind == "list" and not items:
            self.err(node, "budgets is empty", "list at least one budget, e.g. 'budgets: [50, 70, 100]'",
                     key="budgets")
        return out


def _fingerprint(mission: Mission) -> str:
    h = hashlib.sha256()
    for src in (mission.source, mission.model.source):
        try:
            h.update(Path(src).read_bytes())
        except OSError:
            h.update(src.encode())
    return h.hexdigest()


def load_experiment(path: str | Path) -> ExperimentSpec:
    """Load and validate an experiment file (or ``PACK:NAME``, a built-in pack's experiment).

    Raises
    ------
    KnowledgeError
        With every problem found in the experiment file, its mission or its reference file.
    """
    p = resolve_experiment_path(path)
    root = read_yaml(p)
    return _ExperimentChecker(str(p)).run_experiment(root, p.parent)


class _ReferenceChecker(CheckerBase):
    def run_reference(self, root: Node) -> Reference:
        top = self.mapping(root, "the reference file", ("geoplan-reference", "source", "trials", "metrics"),
                           ("geoplan-reference", "source", "metrics"))
        if top is None:
            self.d.raise_if_errors()
            raise KnowledgeError("the reference file is not a mapping", self.path)
        v = top.get("geoplan-reference")
        if v is not None and (v.kind != "number" or v.value != 1):
            self.err(v, f"unsupported reference format {v.shown}, expected 1", "write 'geoplan-reference: 1'")
        source = self.text(top.get("source"), "source")
        trials = self.number(top.get("trials"), "trials", 1, None, True)
        metrics: dict[str, dict[str, dict[float, tuple[float, float]]]] = {}
        for metric, mn in (self.mapping(top.get("metrics"), "metrics", ("information_gain", "accuracy")) or {}).items():
            for policy, pn in (self.mapping(mn, f"metric '{metric}'", _keys(mn)) or {}).items():
                for budget, bn in (self.mapping(pn, f"'{metric}' of '{policy}'", _keys(pn)) or {}).items():
                    try:
                        b = float(budget)
                    except ValueError:
                        self.err(pn.pos_of(budget), f"'{budget}' is not a budget", "key each entry by its budget",
                                 key=budget)
                        continue
                    if bn.kind != "list" or len(bn.value) != 2 or any(x.kind != "number" for x in bn.value):
                        self.err(bn, f"the entry of '{policy}' at budget {budget} must be [mean, standard deviation]",
                                 "write e.g. '50: [103.67, 18.68]'", key=budget)
                        continue
                    metrics.setdefault(metric, {}).setdefault(policy, {})[b] = (float(bn.value[0].value),
                                                                                 float(bn.value[1].value))
        self.d.raise_if_errors()
        return Reference(source, None if trials is None else int(trials), metrics, self.path)


def _keys(node: Node) -> list[str]:
    return list(node.value) if node.kind == "mapping" else []


def load_reference(path: str | Path) -> Reference:
    """Load a file of published numbers (``geoplan-reference: 1``; see docs/experiments.md)."""
    p = Path(path)
    return _ReferenceChecker(str(p)).run_reference(read_yaml(p))
