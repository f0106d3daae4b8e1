"""The score figures of a simulated mission: the scores against the budget, and the sensors.

- :func:`plot_metrics` / :func:`metrics_figure`: information gain, entropy left, the paper's
  accuracy and the share of cells right against the budget spent;
- :func:`plot_sensors` / :func:`sensors_figure`: readings per sensor and the share of the
  budget each took.

The curves and counts come from :func:`geoplan.plots.mission_data.score_curves` and
:func:`geoplan.plots.mission_data.sensor_usage`.
"""

from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from .mission_data import score_curves, sensor_usage, target_names
from .mission_draw import _FONT, _PATH_COLOUR, _bottom_legend, _figure, _save, _sensor_colours

if TYPE_CHECKING:  # pragma: no cover
    from matplotlib.figure import Figure

    from ..mission import Mission
    from ..simulate import MissionResult

__all__ = ["plot_metrics", "plot_sensors", "metrics_figure", "sensors_figure"]


def metrics_figure(result: "MissionResult", mission: "Mission") -> "Figure":
    """The figure of :func:`plot_metrics`."""
    from matplotlib.lines import Line2D

    sc = score_curves(result)
    log = result.log
    targets = target_names(result)
    names = [n for n in mission.sensors if any(s == n for s in sc.sensor)]
    mcol = _sensor_colours(names)
    fig = _figure(10.0, 7.4, constrained=True)
    panels = np.array(fig.subplots(2, 2)).reshape(-1)
    n_cells = log["grid"][0] * log["grid"][1]
    h0 = float(log.get("initial_entropy", 0.0))
    first = targets[0] if len(targets) > 1 else ""
    series = (
        (sc.gain, "information gain (bits)", "information gain"),
        (sc.entropy_left, "entropy left (% of the initial)", f"entropy left (initial {h0:.0f} bits = 100%)"),
        (sc.accuracy, "sum over cells of P(true class)", f"accuracy, the paper's score ({n_cells * len(targets)} "
                                                         "cells)"),
        (sc.correct, f"cells whose most probable {targets[0]} is right (%)",
         f"cells right{' (' + first + ', the first target)' if first else ''}"),
    )
    for a, (y, label, title) in zip(panels, series):
        a.plot(sc.spent[:len(y)], y, color=_PATH_COLOUR, lw=1.2, zorder=2)
        a.plot(sc.spent[:1], y[:1], ls="none", marker="o", ms=5, mfc="white", mec=_PATH_COLOUR, clip_on=False,
               zorder=3)
        for n in names:
            sel = np.array([s == n for s in sc.sensor])[:len(y)]
            a.plot(sc.spent[:len(y)][sel], y[sel], ls="none", marker="o", ms=3.5, color=mcol[n], zorder=3)
        a.set_xlabel("budget spent", fontsize=_FONT)
        a.set_ylabel(label, fontsize=_FONT)
        a.set_title(title, fontsize=_FONT + 1)
        a.set_xlim(0, max(float(log["budget"]), float(sc.spent.max()), 1e-9))
        a.grid(True, lw=0.4, alpha=0.5)
        a.tick_params(labelsize=_FONT - 1)
        a.ticklabel_format(axis="y", useOffset=False, style="plain")  # no offset text above the axes
    uni = log["final"].get("uniform_accuracy")
    handles = [Line2D([], [], ls="none", marker="o", ms=5, mfc="white", mec=_PATH_COLOUR, label="prior")]
    handles += [Line2D([], [], ls="none", marker="o", ms=4, color=tuple(mcol[n]), label=f"after a {n} reading")
                for n in names]
    if uni is not None:
        panels[2].axhline(uni, color="#666666", ls="--", lw=1.0, zorder=1)
        handles.append(Line2D([], [], color="#666666", ls="--", lw=1.0, label="uniform belief (accuracy)"))
    fig.suptitle(f"{log['mission']}: {log['planner']} planner, seed {log['seed']}, budget {log['budget']:g}",
                 fontsize=_FONT + 2)
    fig.canvas.draw()
    fig.set_layout_engine("none")
    _bottom_legend(fig, handles)
    return fig


def plot_metrics(result: "MissionResult", mission: "Mission", path: str | Path) -> None:
    """Write information gain (bits), entropy left (% of the initial), the paper's accuracy
    (sum of P(true class), the uniform belief's dashed) and the % of cells whose most
    probable class is right, against the budget spent; the legend below the panels."""
    _save(metrics_figure(result, mission), path)


def sensors_figure(result: "MissionResult", mission: "Mission") -> "Figure":
    """The figure of :func:`plot_sensors`."""
    use = sensor_usage(result, mission)
    log = result.log
    fig = _figure(10.0, 4.2, constrained=True)
    ax, bx = fig.subplots(1, 2)
    colours = _sensor_colours(use.sensors)
    if not use.sensors:
        ax.text(0.5, 0.5, "no readings", ha="center", va="center", transform=ax.transAxes, fontsize=_FONT)
    ax.bar(range(len(use.sensors)), use.readings, color=[colours[n] for n in use.sensors], width=0.6)
    for k, v in enumerate(use.readings):
        ax.text(k, v, f"{v}", ha="center", va="bottom", fontsize=_FONT)
    ax.set_xticks(range(len(use.sensors)))
    ax.set_xticklabels(use.sensors, fontsize=_FONT)
    ax.set_ylim(0, max(use.readings, default=1) * 1.18 + 0.5)
    ax.set_xlim(-0.6, max(len(use.sensors), 1) - 0.4)
    ax.set_ylabel("readings", fontsize=_FONT)
    ax.set_title(f"readings per sensor ({sum(use.readings)} in {len(log['steps'])} steps)", fontsize=_FONT + 1)
    ax.tick_params(labelsize=_FONT - 1)
    labels = [*use.sensors, "motions"]
    spent = [*use.spent, use.motion]
    bar_colours = [colours[n] for n in use.sensors] + [np.array([0.6, 0.6, 0.6])]
    total = max(use.budget, 1e-12)
    if use.motion <= 0:  # the motions cost nothing: no bar of them
        labels, spent, bar_colours = labels[:-1], spent[:-1], bar_colours[:-1]
    if not labels:
        bx.text(0.5, 0.5, "nothing spent", ha="center", va="center", transform=bx.transAxes, fontsize=_FONT)
    shares = [100.0 * s / total for s in spent]
    bx.barh(range(len(labels)), shares, color=bar_colours, height=0.6)
    top = max(shares, default=0.0)
    for k, (s, p) in enumerate(zip(spent, shares)):
        bx.text(p + top * 0.02 + 0.5, k, f"{s:g} ({p:.0f}%)", va="center", ha="left", fontsize=_FONT)
    bx.set_yticks(range(len(labels)))
    bx.set_yticklabels(labels, fontsize=_FONT)
    bx.set_ylim(max(len(labels), 1) - 0.4, -0.6)
    bx.set_xlim(0, max(top * 1.45, 10.0))
    bx.set_xlabel(f"% of the budget ({use.budget:g})", fontsize=_FONT)
    left = use.budget - sum(spent)
    bx.set_title(f"share of the budget: spent {sum(spent):g}, left {left:g}", fontsize=_FONT + 1)
    bx.tick_params(labelsize=_FONT - 1)
    fig.suptitle(f"{log['mission']}: {log['planner']} planner, seed {log['seed']}: what each sensor took",
                 fontsize=_FONT + 2)
    return fig


def plot_sensors(result: "MissionResult", mission: "Mission", path: str | Path) -> None:
    """Write the readings each sensor took and the share of the budget each took (its own
    cost per reading; the motions' cost apart)."""
    _save(sensors_figure(result, mission), path)
