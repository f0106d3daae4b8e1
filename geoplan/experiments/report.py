"""The report of an experiment: the paper's tables beside ours, paired tests, rankings, figures.

:func:`write_report` writes the :class:`~geoplan.experiments.summary.Summary` of an output
folder (the numbers, :mod:`geoplan.experiments.summary`) as ``report.md``, ``tables.csv``,
``paired.csv`` and the figures of :mod:`geoplan.plots.experiment` into that folder.
"""

from __future__ import annotations

import csv
import io
from itertools import combinations
from pathlib import Path
from typing import Any, BinaryIO

from .results import RESULTS, read_results
from .summary import (ALPHA, METRICS, Cell, Paired, Summary, load_summary, ranking,  # noqa: F401 - re-exported
                      summarise)

__all__ = ["METRICS", "Summary", "Cell", "Paired", "summarise", "load_summary", "write_report", "ranking",
           "markdown", "tables_csv", "paired_csv"]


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
