"""The map figures of a simulated mission: the true world, the final belief, its errors, a GIF.

- :func:`plot_truth` / :func:`truth_figure`: the true target map beside the map of instances
  (rocks) coloured by their true class (the paper's Fig. 4);
- :func:`plot_belief` / :func:`belief_figure`: the final belief of each target (colour = most
  probable class, with an opacity floor) beside its certainty, the rover's path, the outline
  of the explored cells, the last footprint and the local readings;
- :func:`plot_errors` / :func:`errors_figure`: where the most probable class is wrong, and the
  confusion counts;
- :func:`animate_belief`: a GIF of the belief evolving step by step.

What they show is computed in :mod:`geoplan.plots.mission_data`; the style and the marks they
share are in :mod:`geoplan.plots.mission_draw`.
"""

from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from .mission_data import (ALPHA_FLOOR, INSTANCE_PALETTE, MAX_FRAMES, belief_rgba, camera_footprints, class_colours,
                           confusion, covered_cells, entropy_alpha, error_map, explored_window, frame_indices,
                           heading_vectors, instance_class, local_readings, score_curves, target_names)
from .mission_draw import (_FONT, _FOOTPRINT_COLOUR, _GIF_DPI, _LOCAL_COLOUR, _PATH_COLOUR, _RIGHT_COLOUR,
                           _WRONG_COLOUR, ERROR_GID, FOOTPRINT_GID, _bottom_legend, _class_handles,
                           _draw_boundaries, _draw_explored, _draw_local, _draw_obstacles, _draw_path,
                           _explored_handle, _figure, _fit_legend, _footprint_collection, _map_axes, _save,
                           _target, _which, _wrap)

if TYPE_CHECKING:  # pragma: no cover
    from matplotlib.figure import Figure

    from ..mission import Mission
    from ..simulate import MissionResult

__all__ = ["plot_truth", "plot_belief", "plot_errors", "animate_belief", "truth_figure", "belief_figure",
           "errors_figure"]


def truth_figure(result: "MissionResult", mission: "Mission") -> "Figure":
    """The figure of :func:`plot_truth`: one panel per target, then the instances."""
    from matplotlib.lines import Line2D

    model = mission.model
    targets = target_names(result)
    rows, cols = mission.rows, mission.cols
    found = instance_class(model)
    has_instances = found is not None and found[0] in result.world.instances
    n = len(targets) + 1
    fig = _figure(10.0 if n <= 2 else 4.6 * n, 5.6, constrained=True)
    subs = list(np.atleast_1d(fig.subfigures(1, n)))  # type: ignore[arg-type]
    axes = [sub.subplots() for sub in subs]
    for sub, ax, target in zip(subs, axes, targets):
        tvar = model.variables[target]
        colours = class_colours(tvar.card)
        ax.imshow(colours[result.world.truth(target)], extent=(0, cols, rows, 0), origin="upper",
                  interpolation="nearest")
        _draw_obstacles(ax, mission)
        _map_axes(ax, rows, cols, f"true {target}, {rows} x {cols} cells")
        _fit_legend(sub, _class_handles(tvar.states, colours), fig, title=target, share=0.9 / n,
                    loc="outside lower center")
    bx = axes[-1]
    bx.set_facecolor("#F4F4F4")
    if not has_instances:
        bx.text(0.5, 0.5, "the model has no instance plate", ha="center", va="center", transform=bx.transAxes,
                fontsize=_FONT)
        _map_axes(bx, rows, cols, "instances")
    else:
        assert found is not None
        plate, var = found
        table = result.world.instances[plate]
        ivar = model.variables[var]
        icol = class_colours(ivar.card, INSTANCE_PALETTE)
        xy = (table.pos + 0.5) / mission.subgrid
        # dots of about a fifth of a cell, whatever the grid
        size = (0.2 * 4.3 * 72.0 / max(rows, cols)) ** 2
        bx.scatter(xy[:, 0], xy[:, 1], s=size, c=icol[table.values[var]], marker="o", linewidths=0,
                   rasterized=True)
        _draw_boundaries(bx, result.world.truth(targets[0]), zorder=3)
        _draw_obstacles(bx, mission)
        _map_axes(bx, rows, cols, f"{len(table.pos)} {plate} instances by true {var}")
        edge = Line2D([], [], color="#333333", lw=0.8, alpha=0.7, label=f"{targets[0]} borders")
        _fit_legend(subs[-1], _class_handles(ivar.states, icol, marker=True) + [edge], fig, title=var,
                    share=0.9 / n, loc="outside lower center")
    return fig


def plot_truth(result: "MissionResult", mission: "Mission", path: str | Path) -> None:
    """Write the true world: the target map (one per target) and the instances coloured by
    their true class, on the same cell axes (the paper's Fig. 4)."""
    _save(truth_figure(result, mission), path)


def belief_figure(result: "MissionResult", mission: "Mission") -> "Figure":
    """The figure of :func:`plot_belief`: per target, the most probable class (left) and the
    certainty (right); the path, the explored cells' outline and the last footprint."""
    from matplotlib.cm import ScalarMappable
    from matplotlib.colors import Normalize
    from matplotlib.lines import Line2D
    from matplotlib.patches import Patch

    model = mission.model
    targets = target_names(result)
    rows, cols = mission.rows, mission.cols
    mask = covered_cells(result, mission)
    window = explored_window(mask, result.path)
    # an on-board state (geoplan.onboard.state_result) has no truth: NaN accuracy, no borders
    truth_known = bool(np.isfinite(float(result.log["final"].get("accuracy", np.nan))))
    views = camera_footprints(result, mission)
    readings = local_readings(result, mission)
    wx, wy = (window[1] - window[0], window[3] - window[2]) if window is not None else (cols, rows)
    # two maps of about 4 inches side by side; their height by the window's shape, plus the
    # titles, labels and the class legend of each row
    row_height = float(np.clip(3.4 * wy / wx, 1.6, 6.0)) + 1.3
    fig = _figure(10.0, 0.6 + row_height * len(targets), constrained=True)
    grid = np.array(fig.subplots(len(targets), 2, squeeze=False))
    where = "" if window is None else (f", cells x {window[0]}-{window[1] - 1}, y {window[2]}-{window[3] - 1} "
                                       f"of {rows} x {cols}")
    handles: list[Any] = []
    for i, target in enumerate(targets):
        ax, cx = grid[i]
        tvar = model.variables[target]
        colours = class_colours(tvar.card)
        marg = result.belief.marginals_flat(target)
        ax.imshow(belief_rgba(marg, rows, cols, colours, ALPHA_FLOOR), extent=(0, cols, rows, 0), origin="upper",
                  interpolation="nearest")
        cert = entropy_alpha(np.asarray(marg, dtype=float).reshape(rows, cols, -1))
        image = cx.imshow(cert, extent=(0, cols, rows, 0), origin="upper", interpolation="nearest", cmap="viridis",
                          vmin=0.0, vmax=1.0)
        for a in (ax, cx):
            _draw_obstacles(a, mission)
            _draw_boundaries(a, result.world.truth(target), linestyles=(0, (2, 2)), colors="#555555",
                             linewidths=0.7)
            _draw_explored(a, mask)
        bar = fig.colorbar(image, cax=cx.inset_axes((1.04, 0.0, 0.045, 1.0)))
        bar.set_label("certainty 1 - H/H$_{max}$ (0 uniform, 1 sure)", fontsize=_FONT - 0.5)
        bar.ax.tick_params(labelsize=_FONT - 1)
        _map_axes(ax, rows, cols, f"most probable {target}{where}", window)
        _map_axes(cx, rows, cols, f"certainty of {target}", window)
        fade = f"faded where uncertain: opacity {ALPHA_FLOOR:g} + {1 - ALPHA_FLOOR:g} x certainty"
        legend = ax.legend(handles=_class_handles(tvar.states, colours),
                           title=_wrap(f"most probable {target} ({fade})", 20), loc="upper left",
                           bbox_to_anchor=(1.02, 1.0), fontsize=_FONT - 0.5, title_fontsize=_FONT - 1,
                           frameon=False, handlelength=1.2, alignment="left")
        for text in legend.get_texts():
            text.set_text(_wrap(text.get_text(), 18))
        if i == 0:
            if truth_known:
                handles.append(Line2D([], [], color="#555555", lw=0.7, ls=(0, (2, 2)),
                                      label=f"true {target} borders"))
            handles.append(_explored_handle())
            last = {}
            for v in views:
                last[result.observations[v.step - 1].sensor] = v  # type: ignore[union-attr]
            if last:
                coll = _footprint_collection([v.corners for v in last.values()], lw=1.2, alpha=0.9)
                coll.set_facecolor((1.0, 1.0, 1.0, 0.25))
                coll.set_gid(FOOTPRINT_GID)
                ax.add_collection(coll)
                handles.append(Patch(facecolor=(1.0, 1.0, 1.0, 0.25), edgecolor=_FOOTPRINT_COLOUR, lw=1.2,
                                     label=f"last {'/'.join(last)} footprint (of {len(views)})"))
            handles += _draw_path(ax, result.path)
        else:
            _draw_path(ax, result.path, arrows=False)
        xy = np.array([(p.x + 0.5, p.y + 0.5) for p in result.path])
        cx.plot(xy[:, 0], xy[:, 1], color="white", lw=0.9, alpha=0.8, zorder=5)
    fig.canvas.draw()  # settle the layout: the local labels are placed in display space
    fig.set_layout_engine("none")
    ax0 = grid[0][0]
    if readings:
        ends = [(result.path[0].x + 0.5, result.path[0].y + 0.5), (result.path[-1].x + 0.5, result.path[-1].y + 0.5)]
        omitted = _draw_local(ax0, readings, ends)
        for sensor in dict.fromkeys(r.sensor for r in readings):
            mine = [r for r in readings if r.sensor == sensor]
            names = ", ".join(dict.fromkeys(t.split("=")[0] for r in mine for t in r.text.split(", ")))
            note = f"; {omitted} label{'s' if omitted > 1 else ''} left out for room" if omitted else ""
            handles.append(Line2D([], [], ls="none", marker="D", ms=6, mfc=_LOCAL_COLOUR, mec="white",
                                  label=f"{sensor} reading ({len(mine)}), labelled {names}{note}"))
    log = result.log
    f = log["final"]
    score = (f"accuracy {f['accuracy']:.1f} (uniform {f['uniform_accuracy']:.1f})" if truth_known
             else "the truth is unknown on board")
    fig.suptitle(f"{log['planner']} planner, seed {log['seed']}, {f['steps']} steps: information gain "
                 f"{f['information_gain']:.1f} bits, {score}", fontsize=_FONT + 2)
    _bottom_legend(fig, handles)
    return fig


def plot_belief(result: "MissionResult", mission: "Mission", path: str | Path) -> None:
    """Write the final belief of each target: colour = most probable class (opacity
    ``ALPHA_FLOOR + (1 - ALPHA_FLOOR) x certainty``) beside the certainty ``1 - H/H_max``
    with a colour bar, both zoomed to the explored cells when they are a small part of the
    map; the true borders, the explored cells' outline, the last footprint, the path and
    headings, and the local readings labelled with the states read."""
    _save(belief_figure(result, mission), path)


def errors_figure(result: "MissionResult", mission: "Mission") -> "Figure":
    """The figure of :func:`plot_errors`: per target, the cells whose most probable class is
    wrong (left, the whole map) and the counts of true against most probable class (right)."""
    from matplotlib.colors import ListedColormap
    from matplotlib.patches import Patch

    model = mission.model
    targets = target_names(result)
    rows, cols = mission.rows, mission.cols
    mask = covered_cells(result, mission)
    fig = _figure(10.0, 0.4 + 5.6 * len(targets), constrained=True)
    subs = list(np.atleast_1d(fig.subfigures(len(targets), 1)))  # type: ignore[arg-type]
    for i, target in enumerate(targets):
        sub = subs[i]
        ax, cx = sub.subplots(1, 2, gridspec_kw={"width_ratios": [1.35, 1.0]})
        tvar = model.variables[target]
        marg = result.belief.marginals_flat(target)
        truth = result.world.truth(target)
        wrong = error_map(marg, truth)
        n_wrong = int(wrong.sum())
        cmap = ListedColormap([_RIGHT_COLOUR, _WRONG_COLOUR])
        ax.imshow(wrong.astype(int), extent=(0, cols, rows, 0), origin="upper", interpolation="nearest", cmap=cmap,
                  vmin=0, vmax=1).set_gid(ERROR_GID)
        _draw_obstacles(ax, mission)
        _draw_explored(ax, mask)
        _draw_boundaries(ax, truth, linestyles=(0, (2, 2)), colors="#555555", linewidths=0.7)
        inside = int((wrong & mask).sum())
        _map_axes(ax, rows, cols, f"where the most probable {target} is wrong{_which(targets, target)}")
        share = 100.0 * n_wrong / max(wrong.size, 1)
        handles = [Patch(facecolor=_WRONG_COLOUR, label=f"wrong: {n_wrong} of {wrong.size} cells ({share:.1f}%), "
                                                        f"{inside} of them explored"),
                   Patch(facecolor=_RIGHT_COLOUR, edgecolor="#999999", lw=0.5, label="right"),
                   _explored_handle()]
        from matplotlib.lines import Line2D

        handles.append(Line2D([], [], color="#555555", lw=0.7, ls=(0, (2, 2)), label=f"true {target} borders"))
        _fit_legend(sub, handles, fig, ncol=2, loc="outside lower center")
        counts = confusion(marg, truth, tvar.card)
        top = max(int(counts.max()), 1) * 1.6
        cx.imshow(counts, cmap="Greys", interpolation="nearest", vmin=0, vmax=top)
        for (r, c), v in np.ndenumerate(counts):
            dark = v > 0.45 * top  # white text on the darker cells
            colour = "white" if dark else (_WRONG_COLOUR if r != c and v else "black")
            cx.text(c, r, str(v), ha="center", va="center", fontsize=_FONT - (0 if tvar.card <= 5 else 2),
                    color=colour, fontweight="bold" if r == c else "normal")
        cx.set_xticks(range(tvar.card))
        cx.set_yticks(range(tvar.card))
        names = [_wrap(n, 12) for n in tvar.states]
        longest = max(len(line) for n in names for line in n.split("\n"))
        cx.set_xticklabels(names, fontsize=_FONT - 1, rotation=0 if longest * tvar.card <= 40 else 90)
        cx.set_yticklabels(names, fontsize=_FONT - 1)
        cx.set_xlabel(f"most probable {target}", fontsize=_FONT)
        cx.set_ylabel(f"true {target}", fontsize=_FONT)
        cx.set_title(f"cells by true and most probable {target}\n{100 - share:.1f}% right", fontsize=_FONT + 1)
        cx.tick_params(length=2)
    log = result.log
    fig.suptitle(f"{log['planner']} planner, seed {log['seed']}, {log['final']['steps']} steps: errors of the "
                 f"final belief", fontsize=_FONT + 2)
    return fig


def plot_errors(result: "MissionResult", mission: "Mission", path: str | Path) -> None:
    """Write where the most probable class of the final belief is wrong (each target), with
    the outline of the explored cells, beside the counts of cells by true and most probable class."""
    _save(errors_figure(result, mission), path)


def animate_belief(result: "MissionResult", mission: "Mission", path: str | Path,
                   max_frames: int = MAX_FRAMES, fps: int = 5) -> None:
    """A GIF of the belief after each step (subsampled to ``max_frames``), with the path so
    far, the current pose and the last three footprints read; the last frame is held."""
    from matplotlib.animation import PillowWriter

    target = _target(result, mission)
    tvar = mission.model.variables[target]
    colours = class_colours(tvar.card)
    rows, cols = mission.rows, mission.cols
    frames = frame_indices(len(result.history), max_frames)
    views = camera_footprints(result, mission)
    readings = local_readings(result, mission)
    sc = score_curves(result)
    fig = _figure(5.4, 6.0)
    ax = fig.add_axes((0.12, 0.16, 0.84, 0.76))
    fig.legend(handles=_class_handles(tvar.states, colours), loc="lower center", ncol=tvar.card, frameon=False,
               fontsize=_FONT - 0.5, bbox_to_anchor=(0.54, 0.0), title=f"most probable {target}; faded = uncertain",
               title_fontsize=_FONT - 0.5)
    image = ax.imshow(belief_rgba(result.history[0], rows, cols, colours, ALPHA_FLOOR), extent=(0, cols, rows, 0), origin="upper",
                      interpolation="nearest")
    _draw_obstacles(ax, mission)
    _map_axes(ax, rows, cols, "")
    fps_coll = _footprint_collection([], lw=0.5, alpha=0.35)
    ax.add_collection(fps_coll)
    (current,) = ax.fill([], [], facecolor="#FFFFFF", alpha=0.35, edgecolor="black", lw=1.0, zorder=6)
    (line,) = ax.plot([], [], color=_PATH_COLOUR, lw=1.2, zorder=5)
    (local,) = ax.plot([], [], ls="none", marker="D", ms=4.5, mfc=_LOCAL_COLOUR, mec="white", mew=0.6, zorder=8)
    p0 = result.path[0]
    ax.plot(p0.x + 0.5, p0.y + 0.5, marker="o", ms=6, mfc="white", mec=_PATH_COLOUR, mew=1.4, zorder=7)
    arrow = ax.quiver([p0.x + 0.5], [p0.y + 0.5], [0.0], [0.0], angles="xy", scale_units="xy", scale=1.0,
                      color="black", width=0.008, zorder=9)
    title = ax.set_title("", fontsize=_FONT)
    xy = np.array([(p.x + 0.5, p.y + 0.5) for p in result.path])
    n_steps = len(result.history) - 1
    writer = PillowWriter(fps=fps)
    with writer.saving(fig, str(path), dpi=_GIF_DPI):
        for k in list(frames) + [int(frames[-1])] * fps:
            k = int(k)
            image.set_data(belief_rgba(result.history[k], rows, cols, colours, ALPHA_FLOOR))
            line.set_data(xy[:k + 1, 0], xy[:k + 1, 1])
            fps_coll.set_verts([v.corners for v in views if v.step <= k][-3:])  # the last three read
            last = [v for v in views if v.step == k]
            current.set_xy(last[0].corners if last else np.zeros((0, 2)))
            seen = [r.xy for r in readings if r.step <= k]
            local.set_data([s[0] for s in seen], [s[1] for s in seen])
            pose = result.path[min(k, len(result.path) - 1)]
            arrow.set_offsets([[pose.x + 0.5, pose.y + 0.5]])
            uv = heading_vectors([pose.heading])[0] * 1.2
            arrow.set_UVC([uv[0]], [uv[1]])
            j = min(k, len(sc.spent) - 1)
            title.set_text(f"{result.log['planner']}: step {k}/{n_steps}, budget spent {sc.spent[j]:g}, "
                           f"IG {sc.gain[j]:.1f} bits")
            writer.grab_frame()
