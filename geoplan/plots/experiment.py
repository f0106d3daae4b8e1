"""Figures of an experiment (``geoplan report``): scores against budget, distributions, paired differences.

- :func:`budget_figure`: mean information gain and accuracy against the budget, one line
  per policy, error bars of one standard deviation; the published means dashed beside them;
- :func:`distribution_figure`: every trial's score, per policy, one panel per metric and budget;
- :func:`paired_figure`: the mean paired difference of every two policies with its 95%
  interval (1.96 standard errors), one panel per metric and budget.

matplotlib is imported only inside the functions that draw, never through ``pyplot``.
"""

from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

if TYPE_CHECKING:  # pragma: no cover
    from matplotlib.figure import Figure

    from ..experiments.summary import Summary

__all__ = ["budget_figure", "distribution_figure", "paired_figure", "write_figures"]

_DPI = 110
_COLOURS = ("#1b9e77", "#d95f02", "#7570b3", "#e7298a", "#66a61e", "#e6ab02", "#a6761d", "#666666")
ByCell = dict[tuple[str, float], dict[int, dict[str, Any]]]


def _figure(width: float, height: float) -> "Figure":
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    fig = Figure(figsize=(width, height))
    FigureCanvasAgg(fig)
    return fig


def _colour(i: int) -> str:
    return _COLOURS[i % len(_COLOURS)]


def budget_figure(summary: "Summary") -> "Figure":
    """Mean (error bars: one standard deviation) against budget, per policy; the paper's dashed."""
    from ..experiments.results import METRICS

    fig = _figure(9.0, 3.8)
    axes = fig.subplots(1, len(METRICS))
    budgets = summary.budgets
    offsets = np.linspace(-0.012, 0.012, max(len(summary.policies), 1)) * (max(budgets) - min(budgets) or 1.0)
    for ax, (metric, title) in zip(axes, METRICS.items()):
        for i, p in enumerate(summary.policies):
            cells = [summary.cell(metric, p, b) for b in budgets]
            xs = [b + offsets[i] for b, c in zip(budgets, cells) if c.mean is not None]
            ys = [c.mean for c in cells if c.mean is not None]
            es = [c.sd or 0.0 for c in cells if c.mean is not None]
            ax.errorbar(xs, ys, yerr=es, marker="o", ms=4, lw=1.3, capsize=3, color=_colour(i), label=p)
            paper = [(b, c.paper) for b, c in zip(budgets, cells) if c.paper]
            if paper:
                ax.plot([b for b, _ in paper], [v[0] for _, v in paper], ls="--", marker="x", ms=4, lw=0.9,
                        color=_colour(i), alpha=0.7)
        if metric == "accuracy" and summary.uniform_accuracy is not None:
            ax.axhline(summary.uniform_accuracy, color="#888888", ls=":", lw=1.0)
            ax.annotate("uniform belief", (budgets[0], summary.uniform_accuracy), fontsize=7, color="#666666",
                        xytext=(0, 3), textcoords="offset points")
        ax.set_xlabel("budget")
        ax.set_title(title, fontsize=10)
        ax.set_xticks(budgets)
        ax.grid(alpha=0.3)
    # beside the panels, never on the data
    handles, labels = axes[0].get_legend_handles_labels()
    axes[-1].legend(handles, labels, fontsize=8, frameon=False, loc="upper left", bbox_to_anchor=(1.02, 1.0),
                    title="policy", title_fontsize=8)
    if summary.reference:
        fig.text(0.5, 0.005, "solid: this run, error bars one standard deviation; dashed x: the published means",
                 ha="center", fontsize=8)
    fig.tight_layout(rect=(0, 0.04, 1, 1))
    return fig


def distribution_figure(summary: "Summary", by_cell: ByCell) -> "Figure":
    """Box plots of every trial's score per policy; one row per metric, one column per budget."""
    from ..experiments.results import METRICS

    nb = len(summary.budgets)
    fig = _figure(max(3.2 * nb, 4.5), 6.4)
    axes = np.atleast_2d(fig.subplots(len(METRICS), nb, squeeze=False))
    rng = np.random.default_rng(0)  # only the horizontal jitter of the dots
    for r, (metric, title) in enumerate(METRICS.items()):
        for c, b in enumerate(summary.budgets):
            ax = axes[r, c]
            data = [np.array([row[metric] for row in by_cell.get((p, b), {}).values()], dtype=float)
                    for p in summary.policies]
            pos = [i for i, d in enumerate(data) if len(d)]
            if pos:
                ax.boxplot([data[i] for i in pos], positions=pos, widths=0.6, showfliers=False)
            for i, d in enumerate(data):
                ax.scatter(i + rng.uniform(-0.15, 0.15, len(d)), d, s=6, color=_colour(i), alpha=0.6)
            ax.set_xticks(range(len(summary.policies)))
            ax.set_xticklabels(summary.policies, rotation=35, ha="right", fontsize=7)
            ax.set_title(f"{title}, budget {b:g}", fontsize=9)
            ax.grid(alpha=0.3, axis="y")
    fig.tight_layout()
    return fig


def paired_figure(summary: "Summary") -> "Figure":
    """Mean paired difference B - A with 1.96 standard errors, per pair; one row per metric."""
    from ..experiments.results import METRICS

    nb = len(summary.budgets)
    pairs = [(a, b) for pr in summary.paired for a, b in [(pr.a, pr.b)]]
    labels = list(dict.fromkeys(f"{b} - {a}" for a, b in pairs))
    fig = _figure(max(3.4 * nb, 4.5), max(1.2 + 0.32 * len(labels) * len(METRICS), 2.4 * len(METRICS)))
    axes = np.atleast_2d(fig.subplots(len(METRICS), nb, squeeze=False))
    for r, (metric, title) in enumerate(METRICS.items()):
        for c, budget in enumerate(summary.budgets):
            ax = axes[r, c]
            prs = [pr for pr in summary.paired if pr.metric == metric and pr.budget == budget]
            if not prs:
                ax.text(0.5, 0.5, "one policy: no pairs", ha="center", va="center", transform=ax.transAxes)
                ax.set_axis_off()
                continue
            ys = np.arange(len(prs))
            means = [pr.mean if pr.mean is not None else np.nan for pr in prs]
            errs = [1.96 * pr.se if pr.se is not None else 0.0 for pr in prs]
            ax.errorbar(means, ys, xerr=errs, fmt="o", ms=3.5, capsize=2.5, color="#333333")
            ax.axvline(0.0, color="#aa0000", lw=0.8)
            ax.set_yticks(ys)
            ax.set_yticklabels([f"{pr.b} - {pr.a}" for pr in prs] if c == 0 else [], fontsize=7)
            ax.invert_yaxis()
            ax.set_title(f"{title}, budget {budget:g}", fontsize=9)
            ax.grid(alpha=0.3, axis="x")
    fig.tight_layout()
    return fig


def write_figures(summary: "Summary", by_cell: ByCell, folder: str | Path) -> list[Path]:
    """Write the three figures as PNG into ``folder``; return their paths."""
    out = Path(folder)
    paths = [out / "budget.png", out / "distributions.png", out / "paired.png"]
    for fig, path in zip((budget_figure(summary), distribution_figure(summary, by_cell), paired_figure(summary)),
                         paths):
        fig.savefig(str(path), dpi=_DPI)
    return paths
