"""The numbers of an experiment's report: means, standard errors, paired tests, rankings.

:func:`summarise` turns the rows of ``results.jsonl`` into a :class:`Summary` (plain data,
checked by the tests; :mod:`geoplan.experiments.report` writes it out).

For each metric (information gain in bits, accuracy score), policy and budget: the mean and
the sample standard deviation over the trials that finished, the standard error, and, where
the experiment names published numbers, those numbers and the distance between the two
means in standard errors of their difference,

    z = (mean - mean_paper) / sqrt(sd^2 / n + sd_paper^2 / n_paper).

Between every two policies at a budget, over the trials where both finished (the same
worlds, start poses and seeds): the mean of the paired differences ``d_i = b_i - a_i``,
its standard error ``sd(d) / sqrt(n)``, the wins, ties and losses, and the two-sided
Wilcoxon signed-rank test of ``d`` (scipy; zero differences dropped, exact for small n).
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass, field
from itertools import combinations
from pathlib import Path
from typing import Any

import numpy as np

from knowledge.errors import GeoplanError

from .results import EXPERIMENT_JSON, METRICS, RESULTS, read_results
from .spec import Reference

__all__ = ["METRICS", "ALPHA", "Summary", "Cell", "Paired", "summarise", "load_summary", "ranking"]

#: Adjacent policies of a ranking joined by '>' differ at this level (paired Wilcoxon test).
ALPHA = 0.05


@dataclass
class Cell:
    """One policy at one budget for one metric."""

    n: int
    failures: int
    mean: float | None
    sd: float | None
    se: float | None
    paper: tuple[float, float] | None = None
    #: (mean - paper mean) / standard error of the difference
    z: float | None = None


@dataclass
class Paired:
    """Policy ``b`` against policy ``a`` at one budget for one metric, over common trials."""

    metric: str
    budget: float
    a: str
    b: str
    n: int
    mean: float | None
    se: float | None
    wins: int
    ties: int
    losses: int
    statistic: float | None
    p: float | None


@dataclass
class Summary:
    """Everything the report says, as numbers."""

    name: str
    policies: list[str]
    budgets: list[float]
    cells: dict[tuple[str, str, float], Cell]
    paired: list[Paired]
    rows: int
    failures: list[dict[str, Any]]
    cpu: dict[str, tuple[int, float, float]]  # policy -> (missions, CPU s, mean wall s per mission)
    sensor_share: dict[tuple[str, float], dict[str, float]]
    runs: list[dict[str, Any]] = field(default_factory=list)
    reference: Reference | None = None
    experiment: dict[str, Any] = field(default_factory=dict)
    #: the accuracy score of a uniform belief (cells / classes), where the rows say it
    uniform_accuracy: float | None = None

    def cell(self, metric: str, policy: str, budget: float) -> Cell:
        return self.cells[(metric, policy, float(budget))]

    def pair(self, metric: str, budget: float, a: str, b: str) -> Paired:
        for p in self.paired:
            if (p.metric, p.budget, p.a, p.b) == (metric, float(budget), a, b):
                return p
        raise KeyError((metric, budget, a, b))


def _stats(x: np.ndarray) -> tuple[float | None, float | None, float | None]:
    if len(x) == 0:
        return None, None, None
    mean = float(x.mean())
    if len(x) < 2:
        return mean, None, None
    sd = float(x.std(ddof=1))
    return mean, sd, sd / math.sqrt(len(x))


def _wilcoxon(d: np.ndarray) -> tuple[float | None, float | None]:
    """Two-sided Wilcoxon signed-rank test of the paired differences ``d`` (None if undefined)."""
    from scipy.stats import wilcoxon

    nz = d[d != 0]
    if len(nz) == 0:
        return 0.0, 1.0  # every pair tied: no evidence of a difference
    res = wilcoxon(nz)
    stat, p = float(res.statistic), float(res.pvalue)
    return (stat if math.isfinite(stat) else None), (p if math.isfinite(p) else None)


def summarise(rows: list[dict[str, Any]], experiment: dict[str, Any] | None = None,
              reference: Reference | None = None, runs: list[dict[str, Any]] | None = None) -> Summary:
    """The numbers of the report from the rows of a results file.

    Parameters
    ----------
    rows
        Rows of ``results.jsonl`` (one per mission).
    experiment
        The experiment as ``experiment.json`` records it: the order of its policies.
    reference
        Published numbers to set beside ours.
    """
    experiment = experiment or {}
    order = [p["name"] for p in experiment.get("policies", [])]
    policies = order + sorted({r["policy"] for r in rows} - set(order))
    policies = [p for p in policies if any(r["policy"] == p for r in rows)]
    budgets = sorted({float(r["budget"]) for r in rows})
    by: dict[tuple[str, float], dict[int, dict[str, Any]]] = {}
    failures = []
    for r in rows:
        if r.get("error"):
            failures.append(r)
        else:
            by.setdefault((r["policy"], float(r["budget"])), {})[int(r["trial"])] = r
    n_fail: dict[tuple[str, float], int] = {}
    for r in failures:
        k = (r["policy"], float(r["budget"]))
        n_fail[k] = n_fail.get(k, 0) + 1
    cells: dict[tuple[str, str, float], Cell] = {}
    for metric in METRICS:
        for p in policies:
            for b in budgets:
                x = np.array([r[metric] for r in by.get((p, b), {}).values()], dtype=float)
                mean, sd, se = _stats(x)
                paper = reference.get(metric, p, b) if reference else None
                z = None
                if paper is not None and mean is not None and sd is not None and reference and reference.trials:
                    den = math.sqrt(sd**2 / len(x) + paper[1] ** 2 / reference.trials)
                    z = (mean - paper[0]) / den if den > 0 else None
                cells[(metric, p, b)] = Cell(len(x), n_fail.get((p, b), 0), mean, sd, se, paper, z)
    paired = []
    for metric in METRICS:
        for b in budgets:
            for a, c in combinations(policies, 2):
                ra, rc = by.get((a, b), {}), by.get((c, b), {})
                trials = sorted(set(ra) & set(rc))
                d = np.array([rc[t][metric] - ra[t][metric] for t in trials], dtype=float)
                mean, _, se = _stats(d)
                stat, p_value = _wilcoxon(d) if len(d) else (None, None)
                paired.append(Paired(metric, b, a, c, len(d), mean, se, int((d > 0).sum()), int((d == 0).sum()),
                                     int((d < 0).sum()), stat, p_value))
    cpu = {}
    for p in policies:
        mine = [r for r in rows if r["policy"] == p]
        cpu[p] = (len(mine), float(sum(r.get("cpu_seconds") or 0.0 for r in mine)),
                  float(np.mean([r.get("mission_seconds") or 0.0 for r in mine])) if mine else 0.0)
    share: dict[tuple[str, float], dict[str, float]] = {}
    for (p, b), done in by.items():
        totals: dict[str, float] = {}
        for r in done.values():
            for s, v in (r.get("spent") or {}).items():
                totals[s] = totals.get(s, 0.0) + v
        whole = sum(totals.values())
        share[(p, b)] = {s: (v / whole if whole > 0 else 0.0) for s, v in totals.items()}
    uniform = sorted({r["uniform_accuracy"] for r in rows if r.get("uniform_accuracy") is not None})
    return Summary(experiment.get("name", "experiment"), policies, budgets, cells, paired, len(rows), failures, cpu,
                   share, list(runs or []), reference, experiment, uniform[0] if len(uniform) == 1 else None)


def ranking(summary: Summary, metric: str, budget: float, paper: bool = False) -> list[str]:
    """Policies by decreasing mean ``metric`` at ``budget`` (ours, or the paper's where it has them)."""
    vals = []
    for p in summary.policies:
        c = summary.cell(metric, p, budget)
        v = (c.paper[0] if c.paper else None) if paper else c.mean
        if v is not None:
            vals.append((v, p))
    return [p for _, p in sorted(vals, key=lambda t: (-t[0], summary.policies.index(t[1])))]


def load_summary(outdir: str | Path) -> Summary:
    """Read ``results.jsonl`` and ``experiment.json`` of an output folder into a :class:`Summary`.

    Raises
    ------
    GeoplanError
        If the folder holds no results of an experiment.
    """
    out = Path(outdir)
    if not (out / RESULTS).exists():
        raise GeoplanError(f"{out}: no {RESULTS} here; run 'geoplan experiment SPEC.yaml -o {out}' first")
    rows, cut = read_results(out / RESULTS)
    meta: dict[str, Any] = {}
    if (out / EXPERIMENT_JSON).exists():
        try:
            meta = json.loads((out / EXPERIMENT_JSON).read_text(encoding="utf-8"))
        except (OSError, ValueError) as exc:
            raise GeoplanError(f"{out / EXPERIMENT_JSON}: cannot read the record of the experiment ({exc})") from None
    if not rows:
        raise GeoplanError(f"{out / RESULTS}: no mission has finished yet")
    experiment = meta.get("experiment", {})
    ref = Reference.from_json(experiment["reference"]) if experiment.get("reference") else None
    return summarise(rows, experiment, ref, meta.get("runs"))
