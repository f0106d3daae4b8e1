"""The report of an experiment: the paper's tables beside ours, paired tests, rankings, figures.

:func:`summarise` turns the rows of ``results.jsonl`` into numbers (plain data, checked by
the tests); :func:`write_report` writes them as ``report.md``, ``tables.csv``,
``paired.csv`` and the figures of :mod:`geoplan.plots.experiment` into the output folder.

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

import csv
import io
import json
import math
from dataclasses import dataclass, field
from itertools import combinations
from pathlib import Path
from typing import Any, BinaryIO

import numpy as np

from knowledge.errors import GeoplanError

from .results import RESULTS, read_results
from .spec import Reference

__all__ = ["METRICS", "Summary", "Cell", "Paired", "summarise", "load_summary", "write_report", "ranking"]

#: The metrics reported, with their titles (the paper's Tables I and II).
METRICS = {"information_gain": "Information gain (bits)", "accuracy": "Accuracy score"}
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


def _ranking_text(summary: Summary, metric: str, budget: float) -> str:
    """Ours, with '>' where the paired test separates neighbours at ALPHA and '≈' where it does not."""
    order = ranking(summary, metric, budget)
    if not order:
        return "n/a"
    out = order[0]
    for hi, lo in zip(order, order[1:]):
        a, b = (hi, lo) if summary.policies.index(hi) < summary.policies.index(lo) else (lo, hi)
        p = summary.pair(metric, budget, a, b).p
        out += (" > " if p is not None and p < ALPHA else " ≈ ") + lo
    return out


def _concordant(ours: list[str], paper: list[str]) -> tuple[int, int]:
    common = [p for p in ours if p in paper]
    agree = total = 0
    for a, b in combinations(common, 2):
        total += 1
        agree += (ours.index(a) < ours.index(b)) == (paper.index(a) < paper.index(b))
    return agree, total


def _f(x: float | None, digits: int = 2) -> str:
    return "n/a" if x is None else f"{x:.{digits}f}"


def _p(x: float | None) -> str:
    return "n/a" if x is None else (f"{x:.2g}" if x >= 1e-4 else f"{x:.1e}")


def _ms(mean: float | None, sd: float | None) -> str:
    return "n/a" if mean is None else f"{mean:.2f} ({_f(sd)})"


def markdown(summary: Summary, figures: list[str] | None = None) -> str:
    """The report as Markdown."""
    s = summary
    e = s.experiment
    ref = s.reference
    lines = [f"# Experiment {s.name}", ""]
    if e.get("description"):
        lines += [e["description"], ""]
    n_fail = len(s.failures)
    planned = len(e.get("policies", [])) * len(e.get("budgets", [])) * int(e.get("trials", 0))
    lines += [f"- experiment file: `{e.get('source', '?')}`; mission: `{e.get('mission', '?')}`",
              f"- {s.rows} missions recorded of {planned} planned; {n_fail} failed; trial *i* has seed "
              f"{e.get('seed', 0)} + *i* for every policy and budget (paired)",
              f"- replay one mission: `geoplan simulate {e.get('mission', 'PACK')} --planner PLANNER "
              "[--option KEY=VALUE ...] --budget B --seed S -o OUT`"]
    if ref:
        lines.append(f"- published numbers: {ref.source}" + (f" ({ref.trials} trials each)" if ref.trials else ""))
    lines.append("")
    for metric, title in METRICS.items():
        lines += [f"## {title}", "",
                  (f"A uniform belief scores {s.uniform_accuracy:.2f}. " if metric == "accuracy" and s.uniform_accuracy
                   else "") + "Mean (standard deviation) over the trials that finished"
                  + ("; *paper*: the published mean (standard deviation); *z*: our mean minus the paper's in "
                     "standard errors of the difference." if ref else "."), ""]
        head = ["Policy"]
        for b in s.budgets:
            head += [f"{b:g}"] + ([f"{b:g} paper", "z"] if ref else [])
        lines += ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
        for p in s.policies:
            row = [p]
            for b in s.budgets:
                c = s.cell(metric, p, b)
                row.append(_ms(c.mean, c.sd) + (f" [{c.failures} failed]" if c.failures else ""))
                if ref:
                    row += [_ms(*c.paper) if c.paper else "", _f(c.z, 1) if c.z is not None else ""]
            lines.append("| " + " | ".join(row) + " |")
        lines.append("")
    lines += ["## Rankings", "",
              "Policies by mean, best first; `>` where the paired Wilcoxon test separates neighbours at "
              f"p < {ALPHA}, `≈` where it does not. *agree*: pairs of policies in the same order as the paper's.",
              "", "| budget | metric | ours | paper | agree |", "|---|---|---|---|---|"]
    for b in s.budgets:
        for metric in METRICS:
            ours = ranking(s, metric, b)
            paper = ranking(s, metric, b, paper=True)
            agree, total = _concordant(ours, paper)
            lines.append(f"| {b:g} | {metric} | {_ranking_text(s, metric, b)} | "
                         f"{' > '.join(paper) if paper else 'n/a'} | {f'{agree}/{total}' if total else 'n/a'} |")
    lines += ["", "## Paired comparisons", "",
              "Over the trials where both finished: mean of B - A (its standard error), t = mean / se, the trials "
              "where B is higher / tied / lower, and the two-sided Wilcoxon signed-rank test of the differences.",
              ""]
    for metric, title in METRICS.items():
        lines += [f"### {title}", "",
                  "| budget | A | B | n | mean B - A (se) | t | B higher / tied / lower | Wilcoxon W | p |",
                  "|---|---|---|---|---|---|---|---|---|"]
        for pr in s.paired:
            if pr.metric == metric:
                t = pr.mean / pr.se if pr.mean is not None and pr.se else None
                lines.append(f"| {pr.budget:g} | {pr.a} | {pr.b} | {pr.n} | {_f(pr.mean)} ({_f(pr.se)}) | {_f(t, 1)} | "
                             f"{pr.wins} / {pr.ties} / {pr.losses} | {_f(pr.statistic, 1)} | {_p(pr.p)} |")
        lines.append("")
    sensors = sorted({k for v in s.sensor_share.values() for k in v})
    if sensors:
        lines += ["## Budget spent per sensor", "", "Share of the budget spent on each sensor, over all trials.", "",
                  "| Policy | budget | " + " | ".join(sensors) + " |", "|---|---|" + "---|" * len(sensors)]
        for p in s.policies:
            for b in s.budgets:
                sh = s.sensor_share.get((p, b))
                if sh:
                    lines.append(f"| {p} | {b:g} | " + " | ".join(f"{100 * sh.get(x, 0.0):.0f}%" for x in sensors)
                                 + " |")
        lines.append("")
    lines += ["## Time", "", "CPU time is that of the process that ran the mission; wall time per mission includes "
              "building the planner.", "", "| Policy | missions | CPU s | CPU s per mission | wall s per mission |",
              "|---|---|---|---|---|"]
    for p in s.policies:
        n, cpu, wall = s.cpu[p]
        lines.append(f"| {p} | {n} | {cpu:.1f} | {cpu / max(n, 1):.2f} | {wall:.2f} |")
    if s.runs:
        lines += ["", "| run started (UTC) | executor | workers | missions run | failed | wall s | finished |",
                  "|---|---|---|---|---|---|---|"]
        for r in s.runs:
            lines.append(f"| {r.get('started')} | {r.get('executor')} | {r.get('workers') or 'cluster'} | {r.get('ran')} | "
                         f"{r.get('failures')} | {_f(r.get('wall_seconds'), 1)} | "
                         f"{'yes' if r.get('finished') else 'no'} |")
    lines.append("")
    if s.failures:
        lines += ["## Failed missions", "", "| policy | budget | trial | seed | error |", "|---|---|---|---|---|"]
        for r in sorted(s.failures, key=lambda r: (r["policy"], r["budget"], r["trial"]))[:50]:
            lines.append(f"| {r['policy']} | {r['budget']:g} | {r['trial']} | {r['seed']} | "
                         f"{str(r['error']).replace('|', '/')} |")
        if len(s.failures) > 50:
            lines.append(f"| ... | | | | {len(s.failures) - 50} more |")
        lines.append("")
    if figures:
        lines += ["## Figures", ""] + [f"![{Path(f).stem}]({f})" for f in figures] + [""]
    return "\n".join(lines)


def tables_csv(summary: Summary) -> str:
    """One line per metric, policy and budget."""
    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    w.writerow(["metric", "policy", "budget", "n", "failures", "mean", "sd", "se", "paper_mean", "paper_sd", "z"])
    for (metric, p, b), c in summary.cells.items():
        w.writerow([metric, p, f"{b:g}", c.n, c.failures, _csv(c.mean), _csv(c.sd), _csv(c.se),
                    _csv(c.paper[0] if c.paper else None), _csv(c.paper[1] if c.paper else None), _csv(c.z)])
    return buf.getvalue()


def paired_csv(summary: Summary) -> str:
    """One line per metric, budget and pair of policies."""
    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    w.writerow(["metric", "budget", "a", "b", "n", "mean_b_minus_a", "se", "b_higher", "tied", "b_lower",
                "wilcoxon_w", "p"])
    for pr in summary.paired:
        w.writerow([pr.metric, f"{pr.budget:g}", pr.a, pr.b, pr.n, _csv(pr.mean), _csv(pr.se), pr.wins, pr.ties,
                    pr.losses, _csv(pr.statistic), _csv(pr.p)])
    return buf.getvalue()


def _csv(x: float | None) -> str:
    return "" if x is None else f"{x:.10g}"


def load_summary(outdir: str | Path) -> Summary:
    """Read ``results.jsonl`` and ``experiment.json`` of an output folder into a :class:`Summary`.

    Raises
    ------
    GeoplanError
        If the folder holds no results of an experiment.
    """
    from .runner import EXPERIMENT_JSON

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


def write_report(outdir: str | Path, figures: bool = True) -> list[Path]:
    """Write ``report.md``, ``tables.csv``, ``paired.csv`` and (with ``figures``) the figures; return the paths."""
    out = Path(outdir)
    summary = load_summary(out)
    written: list[Path] = []
    names: list[str] = []
    if figures:
        from ..plots.experiment import write_figures

        fig_dir = out / "figures"
        fig_dir.mkdir(exist_ok=True)
        paths = write_figures(summary, _rows_by_cell(out), fig_dir)
        written += paths
        names = [str(p.relative_to(out)) for p in paths]
    for name, text in (("report.md", markdown(summary, names)), ("tables.csv", tables_csv(summary)),
                       ("paired.csv", paired_csv(summary))):
        _write_text(out / name, text)
        written.append(out / name)
    return written


def _write_text(path: Path, text: str) -> None:
    from ..files import atomic_write

    data = text.encode("utf-8")

    def write(fh: BinaryIO) -> None:
        fh.write(data)

    atomic_write(path, write, path.name)


def _rows_by_cell(out: Path) -> dict[tuple[str, float], dict[int, dict[str, Any]]]:
    rows, _ = read_results(out / RESULTS)
    by: dict[tuple[str, float], dict[int, dict[str, Any]]] = {}
    for r in rows:
        if not r.get("error"):
            by.setdefault((r["policy"], float(r["budget"])), {})[int(r["trial"])] = r
    return by
