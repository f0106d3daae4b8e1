"""``check_domain``: is a domain pack ready to be planned on?

A domain pack (a folder with ``knowledge.yaml`` and ``mission.yaml``, a mission file, or the
name of an installed pack) passes when

1. its knowledge file and its mission file validate (every diagnostic is reported);
2. the knowledge tiles over the mission's grid (and a 2 x 2 corner of it builds as a pgmpy
   network that pgmpy accepts);
3. a world can be sampled on the mission's grid (its target classes and instances are
   counted);
4. every registered planner plays one short seeded mission, twice, and the two logs are the
   same byte for byte; each took at least one step and spent no more than its budget.

Nothing here knows any domain: the same checks run on every pack (``geoplan check PACK``).

>>> from geoplan.testing import QUICK_OPTIONS
>>> sorted(QUICK_OPTIONS)
['greedy', 'mcts']
"""

from __future__ import annotations

import json
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Iterable

import numpy as np

from knowledge.errors import GeoplanError, KnowledgeError

__all__ = ["check_domain", "DomainCheck", "Finding", "QUICK_OPTIONS", "DEFAULT_BUDGET"]

#: the budget of the short missions (at most the mission's own)
DEFAULT_BUDGET = 6.0

#: options that keep the built-in planners' short missions short; a plug-in planner, or a
#: built-in one that does not declare the option, runs with its defaults
QUICK_OPTIONS: dict[str, dict[str, Any]] = {"mcts": {"iterations": 8}, "greedy": {"samples": 4}}


# (alike in shape only to geoplan.rover.Pose: a frozen record of three fields and its text)
@dataclass(frozen=True)
class Finding:
    """One line of a check: what was checked, whether it passed, and what was found."""

    check: str
    ok: bool
    detail: str

    def __str__(self) -> str:
        return f"{'ok  ' if self.ok else 'FAIL'} {self.check}: {self.detail}"


@dataclass
class DomainCheck:
    """What :func:`check_domain` found; ``ok`` when every finding passed."""

    source: str
    findings: list[Finding] = field(default_factory=list)
    warnings: list[str] = field(default_factory=list)

    @property
    def ok(self) -> bool:
        return bool(self.findings) and all(f.ok for f in self.findings)

    @property
    def failures(self) -> list[Finding]:
        return [f for f in self.findings if not f.ok]

    def add(self, check: str, ok: bool, detail: str) -> Finding:
        finding = Finding(check, ok, detail)
        self.findings.append(finding)
        return finding

    def __str__(self) -> str:
        lines = [f"checking {self.source}"]
        lines += [f"  warning: {w}" for w in self.warnings]
        lines += [f"  {f}" for f in self.findings]
        n = len(self.failures)
        lines.append(f"{self.source}: " + ("every check passed" if self.ok else f"{n} check(s) failed"))
        return "\n".join(lines)

    def to_json(self) -> dict[str, Any]:
        return {"source": self.source, "ok": self.ok, "warnings": list(self.warnings),
                "findings": [{"check": f.check, "ok": f.ok, "detail": f.detail} for f in self.findings]}


def _log_bytes(log: dict[str, Any]) -> bytes:
    return json.dumps(log, sort_keys=True, allow_nan=True).encode("utf-8")


def _first_difference(a: bytes, b: bytes) -> str:
    i = next((k for k, (x, y) in enumerate(zip(a, b)) if x != y), min(len(a), len(b)))
    return f"the logs differ from byte {i}: {a[max(0, i - 30):i + 30]!r} vs {b[max(0, i - 30):i + 30]!r}"


def _quick_options(planner: str, given: dict[str, dict[str, Any]] | None) -> dict[str, Any]:
    from .planners import planner_options

    if given is not None and planner in given:
        return dict(given[planner])
    declared = {o.name for o in (planner_options(planner) or ())}
    return {k: v for k, v in QUICK_OPTIONS.get(planner, {}).items() if k in declared}


def check_domain(source: str | Path, budget: float | None = None, seed: int = 0,
                 planners: Iterable[str] | None = None,
                 options: dict[str, dict[str, Any]] | None = None) -> DomainCheck:
    """Check the domain pack ``source`` (a folder, a mission file or a pack name); see the module.

    ``budget`` is that of the short missions (default :data:`DEFAULT_BUDGET`, never more than
    the mission's own; raised to the cheapest action's cost where that is higher); ``planners``
    the planners to play (default: every registered one); ``options`` per planner replaces
    :data:`QUICK_OPTIONS`. Never raises for a bad pack: every problem is a failed finding.
    """
    from knowledge.loader import resolve_path, validate

    from .mission import is_mission_file, load_mission, resolve_mission_path, validate_mission
    from .sources import resolve_source

    report = DomainCheck(str(source))
    # 1. the files
    try:
        where = resolve_source(source)
        mission_path = where if where.is_file() and is_mission_file(where) else resolve_mission_path(where)
    except KnowledgeError as exc:
        report.add("files", False, str(exc))
        return report
    diags = validate_mission(mission_path)
    knowledge_path: Path | None = None
    if where.is_dir():
        knowledge_path = resolve_path(where)
        seen = {str(d) for d in diags}
        diags = [d for d in validate(knowledge_path) if str(d) not in seen] + diags
    errors = [d for d in diags if d.severity == "error"]
    report.warnings += [str(d) for d in diags if d.severity != "error"]
    files = f"{knowledge_path} and {mission_path}" if knowledge_path else str(mission_path)
    if errors:
        report.add("validate", False, f"{len(errors)} error(s) in {files}:\n" +
                   "\n".join(f"      {d}" for d in errors))
        return report
    try:
        mission = load_mission(mission_path)
    except GeoplanError as exc:
        report.add("validate", False, str(exc))
        return report
    model = mission.model
    report.add("validate", True, f"{files}: valid ({len(model.variables)} variables, "
               f"{len(mission.sensors)} sensor(s), {len(mission.actions)} actions, budget {mission.budget:g})")
    # 2. tiling
    try:
        tiled = model.tile(mission.rows, mission.cols)
        corner = model.tile(min(2, mission.rows), min(2, mission.cols)).to_pgmpy()
        corner.check_model()
        report.add("tile", True, f"{mission.rows} x {mission.cols} cells ({tiled!r}); the 2 x 2 corner is a "
                   f"valid pgmpy network of {len(corner.nodes())} nodes")
    except Exception as exc:  # noqa: BLE001 - a finding, not a crash
        report.add("tile", False, f"{type(exc).__name__}: {exc}")
        return report
    # 3. a world
    try:
        from .world import generate_world

        world = generate_world(model, mission.rows, mission.cols, mission.subgrid, np.random.default_rng(seed),
                               mission.regions)
        parts = []
        for t in model.targets:
            v = model.variables[t]
            counts = np.bincount(world.truth(t).reshape(-1), minlength=v.card)
            parts.append(f"{t}: " + ", ".join(f"{s} {int(n)}" for s, n in zip(v.states, counts)))
        for plate, table in world.instances.items():
            n = len(table.pos)
            parts.append(f"{n} {plate} instance(s), {n / (mission.rows * mission.cols):.2f} a cell")
        report.add("world", True, "; ".join(parts) if parts else "sampled")
    except Exception as exc:  # noqa: BLE001
        report.add("world", False, f"{type(exc).__name__}: {exc}")
        return report
    # 4. the planners
    from .planners import available_planners
    from .simulate import run_mission

    cheapest = min((mission.cost(a) for a in mission.actions), default=0.0)
    small_budget = min(mission.budget, DEFAULT_BUDGET if budget is None else float(budget))
    small_budget = max(small_budget, cheapest)
    small = mission.with_budget(small_budget)
    for name in (available_planners() if planners is None else list(planners)):
        what = f"planner {name}"
        try:
            opts = _quick_options(name, options)
            t0 = time.process_time()
            first = run_mission(small, name, seed, opts)
            again = run_mission(small, name, seed, opts)
            cpu = time.process_time() - t0
        except Exception as exc:  # noqa: BLE001 - a planner that raises is a failed finding
            report.add(what, False, f"{type(exc).__name__}: {exc}")
            continue
        a, b = _log_bytes(first.log), _log_bytes(again.log)
        f = first.log["final"]
        shown = f" {opts}" if opts else ""
        if a != b:
            report.add(what, False, f"seed {seed}{shown}: two runs gave different logs; {_first_difference(a, b)}")
        elif not first.log["steps"]:
            report.add(what, False, f"took no step with budget {small_budget:g}")
        elif f["budget_spent"] > small_budget + 1e-9:
            report.add(what, False, f"spent {f['budget_spent']:g} of a budget of {small_budget:g}")
        else:
            report.add(what, True, f"seed {seed}{shown}, budget {small_budget:g}: {f['steps']} steps, "
                       f"information gain {f['information_gain']:.3f} bits, {f['instances_seen']} instance(s) "
                       f"seen; the two logs are identical ({len(a)} bytes); {cpu:.1f} s CPU for both")
    return report
