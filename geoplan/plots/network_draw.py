"""The drawing of the network figures: the template network and a small tiling of it.

:func:`_draw_template` draws the template (plate boxes, nodes, links bent around the nodes,
kernel links dashed and labelled, a legend); :func:`_draw_grid` draws a tiling (one panel per
cell, every spatial-kernel link from a parent copy in a window to the child it influences,
line width proportional to the weight).  Both return the extent of what they drew; the
geometry comes from :mod:`geoplan.plots.network_layout` and
:mod:`geoplan.plots.network_routing`, the figure and the file from
:func:`geoplan.plots.network.draw_network`.  matplotlib is imported only inside the functions
that draw.
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING, Sequence

from knowledge.language import CELL, KnowledgeModel
from knowledge.names import node_name

from .network_layout import (_FONT, _LINE, _MARGIN, _PAD, _SMALL, Box, GridLayout, Shape, _panel_graph,
                             _panel_title, _plate_node, _plate_title, _text_size, _title_height, grid_layout,
                             grid_links, layout, node_label, node_sizes, plate_boxes)
from .network_routing import _arc_points, _bezier, _control, _leave, _place_label, bend

if TYPE_CHECKING:  # pragma: no cover
    import numpy as np
    from matplotlib.axes import Axes
    from matplotlib.patches import Patch

    from knowledge.compiler import TiledNetwork

_LATENT_FILL = "#ffffff"
_OBSERVED_FILL = "#c9d3dd"
_TARGET_EDGE = "#7a1f1f"
_KERNEL_COLOURS = ("#1f5fa8", "#c0561b", "#2a8a3e", "#8a2a7a", "#6b6b00")


# -- drawing the template --------------------------------------------------------------
def _draw_template(ax: "Axes", model: KnowledgeModel) -> Box:
    """Draw the template network; return the extent of the drawing."""
    pos = layout(model)
    sizes = node_sizes(model)
    boxes = plate_boxes(model, pos, sizes)
    for plate, box in boxes.items():
        colour = "#555555" if plate == CELL else "#2f4f6f"
        fill = "#fbfbf7" if plate == CELL else "#eef3f8"
        _rounded(ax, box, colour, fill=fill, zorder=0 if plate == CELL else 1, width=1.2)
        _plate_title_text(ax, _title_region(model, plate, box), _plate_title(model, plate), colour, fill)
    for n, v in model.variables.items():
        _ellipse(ax, pos[n], sizes[n], v.role, node_label(model, n).split("\n"))
    obstacles = [Box.around(pos[n], sizes[n]) for n in model.variables]
    obstacles += [_title_region(model, p, b) for p, b in boxes.items()]
    arcs = _draw_template_edges(ax, model, pos, sizes, obstacles)
    cell = boxes[CELL]
    title = f"{model.domain.name} {model.domain.version}: template network, {model.n_parameters} parameters"
    top = _draw_title(ax, cell, title)
    items = [("latent", "latent"), ("target", "target"), ("observable", "observable (sensor reading)"),
             ("edge", "dependency")]
    if model.has_kernels:
        items.append(("kernel", "spatial kernel (parent in neighbouring cells)"))
    items.append(("plate", "plate (repeated copies)"))
    legend = _draw_legend(ax, cell.x0, cell.y0 - 0.2, cell.width, items)
    return Box.union([cell, legend, top, *arcs]).grown(_MARGIN, _MARGIN, _MARGIN, _MARGIN)


def _draw_template_edges(ax: "Axes", model: KnowledgeModel, pos: dict[str, tuple[float, float]],
                         sizes: dict[str, tuple[float, float]], obstacles: list[Box]) -> list[Box]:
    """Every parent -> child arrow; kernel links dashed and labelled with their kernel.

    Returns the box around each link drawn (a bent link may leave the plate boxes).
    """
    shapes = {n: Shape(pos[n], sizes[n]) for n in pos}
    arcs = []
    kernels = []
    edge_points: dict[tuple[str, str], "np.ndarray"] = {}
    for v in model.variables.values():
        for p in v.parents:
            kernel = v.kernel is not None and v.kernel.parent == p and v.kernel.radius > 0
            # A link bends around the nodes it would otherwise run through.
            others = [shape for n, shape in shapes.items() if n not in (p, v.name)]
            rad = bend(pos[p], pos[v.name], others, (shapes[p], shapes[v.name]))
            _arrow(ax, shapes[p], shapes[v.name], kernel, rad=rad)
            points = _arc_points(pos[p], pos[v.name], rad)
            edge_points[(p, v.name)] = points
            arcs.append(Box(*points.min(axis=0), *points.max(axis=0)))
            if kernel:
                kernels.append((p, v.name))
    # the kernel labels: on their own link, clear of the nodes, the plate titles, the other
    # labels and every other link
    placed: list[Box] = []
    for p, child in kernels:
        text = _kernel_text(model, child)
        w, h = _text_size([text], _SMALL)
        size = (w + 0.12, h + 0.06)  # the label's white box and a little air
        lines = [Box(x - 0.01, y - 0.01, x + 0.01, y + 0.01) for key, pts in edge_points.items()
                 if key != (p, child) for x, y in pts]
        at = _place_label(edge_points[(p, child)], size, obstacles + placed, lines)
        placed.append(Box.around(at, size))
        ax.text(*at, text, ha="center", va="center", fontsize=_SMALL, color=_KERNEL_COLOURS[0],
                zorder=5, bbox=dict(boxstyle="round,pad=0.15", facecolor="white", edgecolor="none"))
    return arcs


def _kernel_text(model: KnowledgeModel, child: str) -> str:
    k = model.variables[child].kernel
    assert k is not None
    return f"kernel sigma={k.sigma:g} r={k.radius}"


def _draw_title(ax: "Axes", below: Box, title: str) -> Box:
    """Write ``title`` above the box ``below``; return the box the title takes."""
    th = _FONT * _LINE / 72.0
    ax.text(below.x0, below.y1 + 0.12 + th / 2, title, ha="left", va="center", fontsize=_FONT + 1,
            fontweight="bold")
    width = _text_size([title], _FONT + 1, bold=True)[0]
    return Box(below.x0, below.y1, below.x0 + width, below.y1 + 0.24 + th)


# -- drawing a tiling ------------------------------------------------------------------
def _draw_grid(ax: "Axes", model: KnowledgeModel, rows: int, cols: int) -> Box:
    """Draw the tiling: panels, their nodes and links, every kernel link; return the extent."""
    geo = grid_layout(model, rows, cols)
    focus = (rows // 2, cols // 2)
    kernel_children = [v.name for v in model.variables.values()
                       if v.kernel is not None and v.kernel.radius > 0]
    colour = {n: _KERNEL_COLOURS[i % len(_KERNEL_COLOURS)] for i, n in enumerate(kernel_children)}
    shapes = _draw_panels(ax, model, geo, focus if kernel_children else None)
    for link in grid_links(model, rows, cols):
        # The links into the focus cell are drawn in colour, the others in grey: the same
        # pattern repeats in every cell.
        lit = link.cell == focus or link.source == link.cell
        a, b = (link.parent, link.source), (link.target, link.cell)
        rad = bend(geo.nodes[a], geo.nodes[b], [o for key, o in shapes.items() if key not in (a, b)],
                   (shapes[a], shapes[b]))
        _arrow(ax, shapes[a], shapes[b], kernel=False, rad=rad,
               colour=colour[link.child] if lit else "#a0a0a0",
               width=0.5 + 5.0 * link.weight if lit else 0.3 + 2.0 * link.weight,
               zorder=1.6 if lit else 1.4, alpha=0.9 if lit else 0.5)
    panels = Box.union(geo.panels.values())
    links = ", ".join(f"{model.variables[n].kernel.parent} -> {n}" for n in kernel_children)  # type: ignore[union-attr]
    top = _draw_title(ax, panels, f"{model.domain.name}: {rows}x{cols} tiling; "
                                  f"spatial kernel links: {links or 'none'}")
    items = [("latent", "latent"), ("target", "target"), ("observable", "observable"),
             ("edge", "link inside a cell")]
    if any(n.startswith("<") for n in geo.sizes):
        items.append(("stack", "instance plate (its variables)"))
    if kernel_children:
        items.append(("weight", "kernel link, width ~ weight w_cj"))
    legend = _draw_legend(ax, panels.x0, panels.y0 - 0.2, panels.width, items)
    tiled = model.tile(rows, cols)
    boxes = [panels, top, legend]
    for i, n in enumerate(kernel_children):
        text = _weights_text(tiled, n, focus)
        y = legend.y0 - 0.15 - i * 0.2
        ax.text(legend.x0, y, text, color=colour[n], fontsize=_SMALL, ha="left", va="center")
        boxes.append(Box(legend.x0, y - 0.1, legend.x0 + _text_size([text], _SMALL)[0], y + 0.1))
    return Box.union(boxes).grown(_MARGIN, _MARGIN, _MARGIN, _MARGIN)


def _draw_panels(ax: "Axes", model: KnowledgeModel, geo: GridLayout,
                 focus: tuple[int, int] | None) -> dict[tuple[str, tuple[int, int]], Shape]:
    """Draw each cell's panel, nodes and plain links; return the outline of every panel node."""
    shapes: dict[tuple[str, tuple[int, int]], Shape] = {}
    for cell, panel in geo.panels.items():
        lit = cell == focus
        _rounded(ax, panel, "#555555" if lit else "#888888", width=1.2 if lit else 0.8, zorder=0.5,
                 style="-" if lit else (0, (3, 2)))
        _plate_title_text(ax, Box(panel.x0, panel.y1 - 0.2, panel.x1, panel.y1),
                          [_panel_title(cell, lit)], "#555555")
    for (n, cell), centre in geo.nodes.items():
        if n.startswith("<"):
            _stack(ax, centre, geo.sizes[n], geo.labels[n])
        else:
            _ellipse(ax, centre, geo.sizes[n], model.variables[n].role, [node_name(n, cell)])
        shapes[(n, cell)] = Shape(centre, geo.sizes[n], ellipse=not n.startswith("<"))
    graph = _panel_graph(model)
    kernel_pairs = {(v.kernel.parent, v.name if v.plate == CELL else _plate_node(v.plate))
                     for v in model.variables.values() if v.kernel is not None and v.kernel.radius > 0}
    for cell in geo.panels:
        for p, child in graph.edges:
            if (p, child) in kernel_pairs:
                continue  # drawn with the kernel links
            a, b = (p, cell), (child, cell)
            own = [o for key, o in shapes.items() if key[1] == cell and key not in (a, b)]
            rad = bend(geo.nodes[a], geo.nodes[b], own, (shapes[a], shapes[b]))
            _arrow(ax, shapes[a], shapes[b], kernel=False, rad=rad)
    return shapes


def _weights_text(tiled: "TiledNetwork", child: str, focus: tuple[int, int]) -> str:
    """The kernel of ``child`` and its weights into ``focus``, by distance."""
    v = tiled.model.variables[child]
    k = v.kernel
    assert k is not None
    cells, weights = tiled.window(child, focus)
    by_distance: dict[float, float] = {}
    for (r, c), w in zip(cells, weights):
        by_distance[round(math.hypot(r - focus[0], c - focus[1]), 3)] = float(w)
    parts = ", ".join(f"d={d:g}: {w:.3f}" for d, w in sorted(by_distance.items()))
    where = f" (plate {v.plate})" if v.plate != CELL else ""
    return (f"{k.parent} -> {child}{where}: sigma={k.sigma:g} r={k.radius}; "
            f"weights into cell ({focus[0]},{focus[1]}) by distance {parts}")


# -- drawing primitives ----------------------------------------------------------------
def _ellipse(ax: "Axes", centre: tuple[float, float], size: tuple[float, float], role: str,
             lines: Sequence[str], font: float = _FONT) -> "Patch":
    """Draw a node: latent white, observable shaded, target with a double dark border."""
    from matplotlib.patches import Ellipse

    fill = _OBSERVED_FILL if role == "observable" else _LATENT_FILL
    edge = _TARGET_EDGE if role == "target" else "black"
    patch = Ellipse(centre, size[0], size[1], facecolor=fill, edgecolor=edge,
                    linewidth=1.6 if role == "target" else 1.0, zorder=3)
    ax.add_patch(patch)
    if role == "target":
        inner = (size[0] - 0.09, size[1] - 0.09)
        ax.add_patch(Ellipse(centre, *inner, facecolor="none", edgecolor=edge, linewidth=1.0, zorder=3))
    x, y = centre
    step = font * _LINE / 72.0
    top = y + step * (len(lines) - 1) / 2
    for i, text in enumerate(lines):
        ax.text(x, top - i * step, text, ha="center", va="center", zorder=4,
                fontsize=font if i == 0 else font - 1.5, fontweight="bold" if i == 0 else "normal",
                color=edge if role == "target" and i == 0 else "black")
    return patch


def _stack(ax: "Axes", centre: tuple[float, float], size: tuple[float, float], lines: Sequence[str]) -> "Patch":
    """A representative instance plate: a stack of three boxes, the front one labelled."""
    front = Box.around(centre, size)
    for k in (2, 1):
        off = 0.05 * k
        _rounded(ax, Box(front.x0 + off, front.y0 + off, front.x1 + off, front.y1 + off), "#2f4f6f",
                 fill="#eef3f8", zorder=1.3)
    patch = _rounded(ax, front, "#2f4f6f", fill="#eef3f8", zorder=3, width=1.2)
    step = _SMALL * _LINE / 72.0
    top = centre[1] + step * (len(lines) - 1) / 2
    for i, text in enumerate(lines):
        ax.text(centre[0], top - i * step, text, ha="center", va="center", fontsize=_SMALL, zorder=4,
                fontweight="bold" if i == 0 else "normal")
    return patch


def _rounded(ax: "Axes", box: Box, colour: str, fill: str = "none", width: float = 1.0,
             zorder: float = 1, style: str | tuple[float, tuple[float, ...]] = "-") -> "Patch":
    from matplotlib.patches import FancyBboxPatch

    patch = FancyBboxPatch((box.x0, box.y0), box.width, box.height,
                           boxstyle="round,pad=0,rounding_size=0.12", facecolor=fill,
                           edgecolor=colour, linewidth=width, linestyle=style, zorder=zorder)
    ax.add_patch(patch)
    return patch


def _title_region(model: KnowledgeModel, plate: str, box: Box) -> Box:
    """Where the title of a plate is written inside its box (top for cell, bottom otherwise)."""
    h = _title_height(model, plate) + 0.05
    if plate == CELL:
        return Box(box.x0, box.y1 - h, box.x1, box.y1)
    return Box(box.x0, box.y0, box.x1, box.y0 + h)


def _plate_title_text(ax: "Axes", region: Box, lines: Sequence[str], colour: str,
                      background: str = "white") -> None:
    step = _SMALL * _LINE / 72.0
    for i, text in enumerate(lines):
        ax.text(region.x0 + _PAD, region.y1 - 0.05 - (i + 0.5) * step, text, ha="left", va="center",
                fontsize=_SMALL, color=colour, fontweight="bold" if i == 0 else "normal", zorder=2,
                bbox=dict(boxstyle="square,pad=0.1", facecolor=background, edgecolor="none"))


def _arrow(ax: "Axes", a: Shape, b: Shape, kernel: bool, colour: str = "black", width: float = 1.0,
           rad: float = 0.0, zorder: float = 2, alpha: float = 1.0) -> None:
    """An arrow from node ``a`` to node ``b`` along an ``arc3`` curve, cut at both outlines."""
    from matplotlib.patches import FancyArrowPatch
    from matplotlib.path import Path as MplPath

    p0, p2 = a.centre, b.centre
    p1 = _control(p0, p2, rad)
    t0, t1 = _leave(a, p0, p1, p2, True), _leave(b, p0, p1, p2, False)
    if t1 <= t0:  # the outlines overlap: nothing to draw
        return
    path = MplPath([_bezier(p0, p1, p2, t0, t0), _bezier(p0, p1, p2, t0, t1), _bezier(p0, p1, p2, t1, t1)],
                   [MplPath.MOVETO, MplPath.CURVE3, MplPath.CURVE3])
    ax.add_patch(FancyArrowPatch(
        path=path, arrowstyle="-|>", mutation_scale=9 + 1.5 * width, linewidth=width,
        linestyle=(0, (4, 2)) if kernel else "-", color=colour, zorder=zorder, alpha=alpha,
        shrinkA=0, shrinkB=0))


def _draw_legend(ax: "Axes", x0: float, top: float, width: float,
                 items: list[tuple[str, str]]) -> Box:
    """A legend of glyphs and texts in rows below ``top``, wrapped to ``width``; its box."""
    glyph_w, glyph_h, gap, row_h = 0.42, 0.22, 0.25, 0.34
    x, y = x0, top - row_h / 2
    right = x0
    for kind, text in items:
        item_w = glyph_w + 0.08 + _text_size([text], _SMALL)[0]
        if x > x0 and x + item_w > x0 + max(width, 6.5):
            x, y = x0, y - row_h
        _legend_glyph(ax, kind, x, y, glyph_w, glyph_h)
        ax.text(x + glyph_w + 0.08, y, text, ha="left", va="center", fontsize=_SMALL)
        right = max(right, x + item_w)
        x += item_w + gap
    return Box(x0, y - row_h / 2, right, top)


def _legend_glyph(ax: "Axes", kind: str, x: float, y: float, w: float, h: float) -> None:
    from matplotlib.patches import Ellipse, FancyArrowPatch

    if kind in ("latent", "target", "observable"):
        fill = _OBSERVED_FILL if kind == "observable" else _LATENT_FILL
        edge = _TARGET_EDGE if kind == "target" else "black"
        ax.add_patch(Ellipse((x + w / 2, y), w, h, facecolor=fill, edgecolor=edge,
                             linewidth=1.6 if kind == "target" else 1.0))
        if kind == "target":
            ax.add_patch(Ellipse((x + w / 2, y), w - 0.08, h - 0.08, facecolor="none",
                                 edgecolor=edge, linewidth=1.0))
    elif kind in ("edge", "kernel", "weight"):
        ax.add_patch(FancyArrowPatch((x, y), (x + w, y), arrowstyle="-|>", mutation_scale=9,
                                     linestyle=(0, (4, 2)) if kind == "kernel" else "-",
                                     linewidth=2.5 if kind == "weight" else 1.0,
                                     color=_KERNEL_COLOURS[0] if kind == "weight" else "black"))
    elif kind == "plate":
        _rounded(ax, Box(x, y - h / 2, x + w, y + h / 2), "#2f4f6f", fill="#eef3f8", width=1.2)
    elif kind == "stack":
        _stack(ax, (x + w / 2 - 0.05, y - 0.03), (w - 0.1, h - 0.06), [])
