"""Experiments as data: which planners, with which options, at which budgets, over how many trials.

An experiment names a domain pack (its ``mission.yaml``), the policies to compare (a
policy is a planner of the registry with fixed options: ``MCTS-50`` is ``mcts`` with
``iterations: 50``), the budgets, the number of trials and a base seed.  Trial ``i`` plays
the mission with seed ``seed + i`` for every policy and every budget, so that all policies
meet the same world, start pose and sensor noise stream at trial ``i`` (paired trials);
``geoplan simulate PACK --planner P --budget B --seed S`` replays any one of them.

Experiment files are read and checked by :mod:`geoplan.experiments.spec_file`
(:func:`~geoplan.experiments.load_experiment`); the published numbers to compare against
(:class:`Reference`) live in a file of their own.
"""

from __future__ import annotations

import difflib
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any, Iterable, cast

from knowledge.errors import KnowledgeError

from ..mission import Mission

__all__ = ["Policy", "Task", "ExperimentSpec", "Reference", "resolve_experiment_path", "schema_path", "FORMAT",
           "PARALLEL_OPTIONS"]

#: The format version of experiment files (``geoplan-experiment: 1``).
FORMAT = 1
#: Planner options that start processes of their own: an experiment runs one mission per
#: core, so these are fixed to 1 inside its workers and may not be set in the file.
PARALLEL_OPTIONS = ("workers",)


@dataclass(frozen=True)
class Policy:
    """A planner of the registry with fixed options, under a name of its own (``MCTS-50``)."""

    name: str
    planner: str
    options: dict[str, Any] = field(default_factory=dict)

    def to_json(self) -> dict[str, Any]:
        return {"name": self.name, "planner": self.planner, "options": dict(self.options)}


@dataclass(frozen=True)
class Task:
    """One mission of an experiment: a policy at a budget in a trial (seed ``base seed + trial``)."""

    policy: Policy
    budget: float
    trial: int
    seed: int

    @property
    def key(self) -> tuple[str, float, int]:
        return (self.policy.name, float(self.budget), int(self.trial))


@dataclass(frozen=True)
class Reference:
    """Published numbers: ``metrics[metric][policy][budget] = (mean, standard deviation)``."""

    source: str
    trials: int | None
    metrics: dict[str, dict[str, dict[float, tuple[float, float]]]]
    path: str = ""

    def get(self, metric: str, policy: str, budget: float) -> tuple[float, float] | None:
        return self.metrics.get(metric, {}).get(policy, {}).get(float(budget))

    def to_json(self) -> dict[str, Any]:
        return {"source": self.source, "trials": self.trials, "path": self.path,
                "metrics": {m: {p: {f"{b:g}": list(v) for b, v in by_b.items()} for p, by_b in by_p.items()}
                            for m, by_p in self.metrics.items()}}

    @classmethod
    def from_json(cls, data: dict[str, Any]) -> "Reference":
        metrics = {m: {p: {float(b): (float(v[0]), float(v[1])) for b, v in by_b.items()} for p, by_b in by_p.items()}
                   for m, by_p in data["metrics"].items()}
        return cls(data["source"], data.get("trials"), metrics, data.get("path", ""))


@dataclass
class ExperimentSpec:
    """A validated experiment file (with the command line's overrides applied, if any)."""

    name: str
    mission: Mission
    policies: list[Policy]
    budgets: list[float]
    trials: int
    seed: int = 0
    description: str = ""
    reference: Reference | None = None
    source: str = ""
    #: sha256 of the mission and knowledge files: a resumed run must use the same ones
    fingerprint: str = ""

    def tasks(self) -> list[Task]:
        """Every mission, trial by trial (so that a partial run holds whole paired trials)."""
        return [Task(p, b, t, self.seed + t) for t in range(self.trials) for b in self.budgets for p in self.policies]

    def policy(self, name: str) -> Policy:
        for p in self.policies:
            if p.name == name:
                return p
        raise KeyError(name)

    def with_overrides(self, trials: int | None = None, budgets: Iterable[float] | None = None,
                       policies: Iterable[str] | None = None) -> "ExperimentSpec":
        """The same experiment with fewer (or more) trials, other budgets or a subset of the policies.

        Raises
        ------
        KnowledgeError
            Naming the unknown policy or the bad number, and what would be accepted.
        """
        spec = self
        if trials is not None:
            if trials < 1:
                raise KnowledgeError(f"--trials {trials}: an experiment needs at least 1 trial", self.source)
            spec = replace(spec, trials=int(trials))
        if budgets is not None:
            bs = [float(b) for b in budgets]
            bad = [b for b in bs if not (0 <= b < float("inf"))]
            if not bs or bad:
                raise KnowledgeError("--budgets needs finite numbers >= 0, e.g. --budgets 50 100", self.source)
            spec = replace(spec, budgets=list(dict.fromkeys(bs)))
        if policies is not None:
            names = list(dict.fromkeys(policies))
            known = [p.name for p in self.policies]
            for n in names:
                if n not in known:
                    close = difflib.get_close_matches(n, known, n=1)
                    raise KnowledgeError(f"--policies: the experiment has no policy '{n}'"
                                         + (f"; did you mean '{close[0]}'?" if close else "")
                                         + f" (policies: {', '.join(known)})", self.source)
            spec = replace(spec, policies=[self.policy(n) for n in names])
        return spec

    def to_json(self) -> dict[str, Any]:
        """What a run records of its experiment (``OUTDIR/experiment.json``)."""
        return {"name": self.name, "description": self.description, "source": _absolute(self.source),
                "mission": _absolute(self.mission.source), "fingerprint": self.fingerprint, "seed": self.seed,
                "trials": self.trials, "budgets": self.budgets, "policies": [p.to_json() for p in self.policies],
                "reference": self.reference.to_json() if self.reference else None}


def _absolute(path: str) -> str:
    return str(Path(path).resolve()) if path else path


def schema_path() -> Path:
    """The JSON Schema of experiment files, shipped with the package (draft 2020-12)."""
    return Path(__file__).with_name("experiment.schema.json")


def resolve_experiment_path(source: str | Path) -> Path:
    """An experiment file's path; ``PACK:NAME`` names ``NAME.yaml`` in a built-in pack's ``experiments/``.

    >>> resolve_experiment_path("mars:paper_tables").name
    'paper_tables.yaml'
    """
    p = Path(source)
    if p.exists() or not isinstance(source, str) or ":" not in source or "/" in source:
        return p
    pack, name = source.split(":", 1)
    from geoplan.domains import available, pack_path

    try:
        folder = cast(Path, pack_path(pack)) / "experiments"
    except KeyError:
        raise KnowledgeError(f"no such file, and no built-in domain pack '{pack}' (built-in packs: "
                             f"{', '.join(available())})", source) from None
    path = folder / (name if name.endswith((".yaml", ".yml")) else f"{name}.yaml")
    if not path.is_file():
        shipped = sorted(q.stem for q in folder.glob("*.yaml")) if folder.is_dir() else []
        raise KnowledgeError(f"the pack '{pack}' ships no experiment '{name}' (it ships: "
                             f"{', '.join(shipped) or 'none'})", source)
    return path
