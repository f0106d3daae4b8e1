"""Figures of a knowledge model: its template network and small tilings of it.

:func:`draw_network` writes the figure that ``geoplan show -o FILE`` produces.  Without a grid
it draws the template: a layered drawing of the directed acyclic graph, one band of columns
per plate, each instance plate boxed inside the box of the ``cell`` plate.  With a grid it
draws the tiled cell variables, one panel per cell, and every spatial-kernel link from a
parent copy in a window to the child it influences (line width proportional to the weight).

The geometry is computed by plain functions (:func:`node_sizes`, :func:`layout`,
:func:`plate_boxes`, :func:`grid_layout`) in inches, so that it can be checked without
drawing.  matplotlib is imported only inside the functions that measure or draw text, and
never through ``pyplot``: nothing global is changed.
"""

from __future__ import annotations

import itertools
import math
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Iterable, NamedTuple, Sequence

import networkx as nx

from knowledge.errors import GeoplanError
from knowledge.language import CELL, KnowledgeModel
from knowledge.names import node_name

if TYPE_CHECKING:  # pragma: no cover
    import numpy as np
    from matplotlib.axes import Axes
    from matplotlib.figure import Figure
    from matplotlib.patches import Patch

    from knowledge.compiler import TiledNetwork

__all__ = [
    # drawing
    "draw_network", "network_figure", "MAX_GRID", "SUFFIXES",
    # geometry of the template figure
    "layout", "node_sizes", "node_label", "plate_boxes", "bend", "Box", "Shape",
    # geometry of the tiled figure
    "grid_layout", "grid_links", "GridLayout", "KernelLink",
]

#: Largest grid side ``draw_network`` accepts (a figure of more cells is unreadable).
MAX_GRID = 5
#: Figure formats, by file extension.
SUFFIXES = (".png", ".svg")

# Sizes: fonts in points, lengths in inches (one data unit is one inch of the figure).
_FONT = 9.0
_SMALL = 7.5
_LINE = 1.3  # line height, in font sizes
_H_GAP = 0.3  # between nodes of one layer
_V_GAP = 0.6  # between layers
_PAD = 0.16  # between a plate's nodes and its box
_BAND_GAP = 0.45  # between the plate bands
_MARGIN = 0.25
_DPI = 150

_LATENT_FILL = "#ffffff"
_OBSERVED_FILL = "#c9d3dd"
_TARGET_EDGE = "#7a1f1f"
_KERNEL_COLOURS = ("#1f5fa8", "#c0561b", "#2a8a3e", "#8a2a7a", "#6b6b00")


# -- shapes ----------------------------------------------------------------------------
@dataclass(frozen=True)
class Box:
    """An axis-aligned rectangle, in inches: ``x0 <= x <= x1``, ``y0 <= y <= y1``."""

    x0: float
    y0: float
    x1: float
    y1: float

    @classmethod
    def around(cls, centre: tuple[float, float], size: tuple[float, float]) -> "Box":
        """The box of the given size centred on ``centre``."""
        (x, y), (w, h) = centre, size
        return cls(x - w / 2, y - h / 2, x + w / 2, y + h / 2)

    @property
    def width(self) -> float:
        return self.x1 - self.x0

    @property
    def height(self) -> float:
        return self.y1 - self.y0

    def contains(self, other: "Box") -> bool:
        """Whether ``other`` lies inside this box."""
        return (self.x0 <= other.x0 and other.x1 <= self.x1
                and self.y0 <= other.y0 and other.y1 <= self.y1)

    def overlaps(self, other: "Box") -> bool:
        """Whether the interiors of the two boxes intersect."""
        return (self.x0 < other.x1 and other.x0 < self.x1
                and self.y0 < other.y1 and other.y0 < self.y1)

    def grown(self, left: float, bottom: float, right: float, top: float) -> "Box":
        return Box(self.x0 - left, self.y0 - bottom, self.x1 + right, self.y1 + top)

    @staticmethod
    def union(boxes: Iterable["Box"]) -> "Box":
        bs = list(boxes)
        return Box(min(b.x0 for b in bs), min(b.y0 for b in bs),
                   max(b.x1 for b in bs), max(b.y1 for b in bs))


@dataclass(frozen=True)
class Shape:
    """The outline of a drawn node: an ellipse, or a box (an instance plate's stack)."""

    centre: tuple[float, float]
    size: tuple[float, float]
    ellipse: bool = True

    def inside(self, x: float, y: float) -> bool:
        dx, dy = (x - self.centre[0]) / (self.size[0] / 2), (y - self.centre[1]) / (self.size[1] / 2)
        return dx * dx + dy * dy <= 1.0 if self.ellipse else abs(dx) <= 1.0 and abs(dy) <= 1.0

    @property
    def box(self) -> Box:
        return Box.around(self.centre, self.size)


# -- text ------------------------------------------------------------------------------
def _text_size(lines: Sequence[str], size: float, bold: bool = False) -> tuple[float, float]:
    """Width and height (inches) of lines of text set in the default font."""
    from matplotlib.font_manager import FontProperties
    from matplotlib.textpath import text_to_path

    prop = FontProperties(size=size, weight="bold" if bold else "normal")
    width = max(text_to_path.get_text_width_height_descent(s, prop, ismath=False)[0] for s in lines)
    return width / 72.0, len(lines) * size * _LINE / 72.0


def node_label(model: KnowledgeModel, name: str) -> str:
    """The label of a template node: its name, its number of states and its sensor."""
    v = model.variables[name]
    second = f"{v.card} states" + (f", {v.sensor}" if v.sensor else "")
    return f"{name}\n{second}"


def _ellipse_size(lines: Sequence[str], size: float) -> tuple[float, float]:
    # An ellipse of axes sqrt(2) (w, h) passes through the corners of a w x h text box.
    w, h = _text_size(lines, size, bold=True)
    return 1.42 * w + 0.12, 1.42 * h + 0.06


def node_sizes(model: KnowledgeModel) -> dict[str, tuple[float, float]]:
    """Width and height (inches) of the ellipse of every template node."""
    return {n: _ellipse_size(node_label(model, n).split("\n"), _FONT) for n in model.variables}


def _plate_title(model: KnowledgeModel, plate: str) -> list[str]:
    p = model.plates[plate]
    if not p.is_instance:
        return [f"plate {plate}: one copy per grid cell"]
    lines = [f"plate {plate}: 0 or more per cell"]
    if p.density is not None:
        d = p.density
        if d.given is None:
            lines.append(f"density {float(d.probability[0]):g} per sub-cell")
        else:
            lines.append(f"density given {d.given}")
    return lines


# -- layered layout of the template ----------------------------------------------------
def _layers(graph: nx.DiGraph) -> dict[str, int]:
    """Layer of each node, parents above children, links kept short.

    A node sits at the length of the longest path from a root to it, except that a root
    moves down to just above its highest child, so that a root whose only child is deep in
    the network does not sit at the top with a long link.
    """
    layer = {n: i for i, gen in enumerate(nx.topological_generations(graph)) for n in gen}
    for n in graph.nodes:
        children = list(graph.successors(n))
        if children and not any(True for _ in graph.predecessors(n)):
            layer[n] = min(layer[c] for c in children) - 1
    return layer


def _order(graph: nx.DiGraph, layer: dict[str, int], band: dict[str, int],
           initial: Sequence[str], sweeps: int = 3) -> list[list[str]]:
    """Order the nodes of each layer (bands kept apart) to reduce edge crossings.

    Barycentre heuristic: alternately sort each layer by the mean rank of the node's parents
    (downward sweep) and of its children (upward sweep).
    """
    n_layers = max(layer.values()) + 1
    rows: list[list[str]] = [[] for _ in range(n_layers)]
    for n in initial:
        rows[layer[n]].append(n)
    for sweep in range(2 * sweeps):
        down = sweep % 2 == 0
        rank = {n: i for row in rows for i, n in enumerate(row)}
        sequence = range(1, n_layers) if down else range(n_layers - 2, -1, -1)
        for li in sequence:
            def key(n: str) -> tuple[int, float]:
                near = list(graph.predecessors(n) if down else graph.successors(n))
                near = [m for m in near if band[m] == band[n]] or near
                centre = sum(rank[m] for m in near) / len(near) if near else rank[n]
                return band[n], centre
            rows[li].sort(key=key)
            rank.update({n: i for i, n in enumerate(rows[li])})
    return rows


def _band_positions(rows: list[list[str]], band: dict[str, int], n_bands: int,
                    sizes: dict[str, tuple[float, float]], min_width: Sequence[float],
                    row_height: float) -> dict[str, tuple[float, float]]:
    """Centre each layer's nodes inside its band; bands side by side, left to right."""
    widths = list(min_width)
    for row in rows:
        for b in range(n_bands):
            nodes = [n for n in row if band[n] == b]
            if nodes:
                w = sum(sizes[n][0] for n in nodes) + _H_GAP * (len(nodes) - 1)
                widths[b] = max(widths[b], w)
    left = [sum(widths[:b]) + (_BAND_GAP + 2 * _PAD) * b for b in range(n_bands)]
    pos: dict[str, tuple[float, float]] = {}
    for li, row in enumerate(rows):
        y = -li * (row_height + _V_GAP)
        for b in range(n_bands):
            nodes = [n for n in row if band[n] == b]
            w = sum(sizes[n][0] for n in nodes) + _H_GAP * (len(nodes) - 1)
            x = left[b] + (widths[b] - w) / 2
            for n in nodes:
                pos[n] = (x + sizes[n][0] / 2, y)
                x += sizes[n][0] + _H_GAP
    return pos


def _template_graph(model: KnowledgeModel) -> nx.DiGraph:
    g = nx.DiGraph()
    g.add_nodes_from(model.variables)
    g.add_edges_from((p, v.name) for v in model.variables.values() for p in v.parents)
    return g


def _plate_order(model: KnowledgeModel) -> list[str]:
    """The plates that get a band of columns: ``cell``, then the instance plates in use."""
    return [CELL, *(p for p in model.instance_plates if model.on_plate(p))]


def layout(model: KnowledgeModel) -> dict[str, tuple[float, float]]:
    """Centre (x, y) in inches of every template node.

    Every node sits in a layer below all its parents (y decreasing downwards), a root just
    above its highest child; each plate gets its own band of columns
    (the ``cell`` plate on the left, then the instance plates), so that a plate's box
    encloses its nodes and no other.
    """
    graph = _template_graph(model)
    sizes = node_sizes(model)
    plates = _plate_order(model)
    band = {n: plates.index(v.plate) for n, v in model.variables.items()}
    rows = _order(graph, _layers(graph), band, list(model.variables))
    min_width = [_text_size(_plate_title(model, p), _SMALL, bold=True)[0] for p in plates]
    row_height = max(h for _, h in sizes.values())
    return _band_positions(rows, band, len(plates), sizes, min_width, row_height)


def _title_height(model: KnowledgeModel, plate: str) -> float:
    return _text_size(_plate_title(model, plate), _SMALL)[1] + 0.04


def plate_boxes(model: KnowledgeModel, positions: dict[str, tuple[float, float]],
                sizes: dict[str, tuple[float, float]] | None = None) -> dict[str, Box]:
    """The box of every plate: instance plates around their nodes, ``cell`` around everything.

    Each box leaves room for the plate's title (at the top of the ``cell`` box, at the
    bottom of an instance plate's box).  A plate without variables gets no box.
    """
    sizes = sizes if sizes is not None else node_sizes(model)
    out: dict[str, Box] = {}
    for plate in model.instance_plates:
        nodes = model.on_plate(plate)
        if not nodes:
            continue
        inner = Box.union(Box.around(positions[n], sizes[n]) for n in nodes)
        title_w = _text_size(_plate_title(model, plate), _SMALL, bold=True)[0]
        # An instance plate's title sits at its bottom, clear of the links entering from above.
        box = inner.grown(_PAD, _PAD + _title_height(model, plate), _PAD, _PAD)
        extra = max(0.0, title_w + 2 * _PAD - box.width) / 2
        out[plate] = box.grown(extra, 0, extra, 0)
    inner = Box.union([*(Box.around(positions[n], sizes[n]) for n in model.variables), *out.values()])
    top = _PAD + _title_height(model, CELL)
    out[CELL] = inner.grown(_PAD, _PAD, _PAD, top)
    return out


# -- layout of a tiling ----------------------------------------------------------------
@dataclass(frozen=True)
class GridLayout:
    """Geometry of a tiled figure, in inches.

    ``nodes`` maps a panel node (a cell variable, or ``<plate>`` for the representative box
    of an instance plate) of every cell to its centre; ``sizes`` the size of each panel node
    (the same in every cell); ``panels`` the box of each cell's panel.
    """

    nodes: dict[tuple[str, tuple[int, int]], tuple[float, float]]
    sizes: dict[str, tuple[float, float]]
    panels: dict[tuple[int, int], Box]
    labels: dict[str, list[str]]


def _plate_node(plate: str) -> str:
    return f"<{plate}>"


def _panel_graph(model: KnowledgeModel) -> nx.DiGraph:
    """Cell variables, one node per instance plate, and the links between them in one cell."""
    g = nx.DiGraph()
    cell_vars = model.on_plate(CELL)
    g.add_nodes_from(cell_vars)
    for v in model.variables.values():
        target = v.name if v.plate == CELL else _plate_node(v.plate)
        g.add_node(target)
        for p in v.parents:
            if model.variables[p].plate == CELL and p != v.name:
                g.add_edge(p, target)
    for plate in model.instance_plates:
        d = model.plates[plate].density
        if d is not None and d.given is not None:
            g.add_edge(d.given, _plate_node(plate))
    return g


def _panel_labels(model: KnowledgeModel) -> dict[str, list[str]]:
    labels = {n: [n + "[r,c]"] for n in model.on_plate(CELL)}
    for plate in model.instance_plates:
        names = model.on_plate(plate)
        listed = ", ".join(names[:3]) + (f" +{len(names) - 3}" if len(names) > 3 else "")
        labels[_plate_node(plate)] = [f"{plate} x n", listed or "(no variables)"]
    return labels


def _panel_title(cell: tuple[int, int], focus: bool) -> str:
    return f"cell ({cell[0]},{cell[1]})" + (": links in colour" if focus else "")


def grid_layout(model: KnowledgeModel, rows: int, cols: int) -> GridLayout:
    """Geometry of the tiled figure: one panel per cell, rows downwards, columns rightwards."""
    graph = _panel_graph(model)
    labels = _panel_labels(model)
    sizes: dict[str, tuple[float, float]] = {}
    for n, lines in labels.items():
        probe = [lines[0].replace("[r,c]", f"[{rows - 1},{cols - 1}]"), *lines[1:]]
        if n.startswith("<"):
            w, h = _text_size(probe, _SMALL, bold=True)
            sizes[n] = (w + 0.3, h + 0.16)
        else:
            sizes[n] = _ellipse_size(probe, _FONT)
    band = dict.fromkeys(graph.nodes, 0)
    order = _order(graph, _layers(graph), band, list(nx.topological_sort(graph)))
    row_height = max(h for _, h in sizes.values())
    local = _band_positions(order, band, 1, sizes, [0.0], row_height)
    inner = Box.union(Box.around(local[n], sizes[n]) for n in local)
    title = _SMALL * _LINE / 72.0 + 0.04
    panel = inner.grown(_PAD, _PAD, _PAD, _PAD + title)
    title_w = _text_size([_panel_title((rows - 1, cols - 1), True)], _SMALL, bold=True)[0] + 2 * _PAD
    if panel.width < title_w:
        extra = (title_w - panel.width) / 2
        panel = panel.grown(extra, 0, extra, 0)
    # Wide gaps between panels leave room for the links that cross them.
    step_x, step_y = panel.width + 0.75, panel.height + 0.75
    nodes: dict[tuple[str, tuple[int, int]], tuple[float, float]] = {}
    panels: dict[tuple[int, int], Box] = {}
    for r, c in itertools.product(range(rows), range(cols)):
        dx, dy = c * step_x - panel.x0, -r * step_y - panel.y1
        panels[(r, c)] = Box(panel.x0 + dx, panel.y0 + dy, panel.x1 + dx, panel.y1 + dy)
        for n, (x, y) in local.items():
            nodes[(n, (r, c))] = (x + dx, y + dy)
    return GridLayout(nodes, sizes, panels, labels)


class KernelLink(NamedTuple):
    """One spatial-kernel link of a tiling: ``parent`` in cell ``source`` influences ``child``
    in cell ``cell`` with weight ``weight``; ``target`` is the panel node drawn for the child
    (the child itself, or ``<plate>`` for a child on an instance plate)."""

    parent: str
    source: tuple[int, int]
    child: str
    target: str
    cell: tuple[int, int]
    weight: float


def grid_links(model: KnowledgeModel, rows: int, cols: int) -> list[KernelLink]:
    """Every spatial-kernel link of the ``rows`` x ``cols`` tiling (docs/model.md section 5).

    For a child X with a kernel on parent P, one link from P[j] to X[c] for every cell j of
    the clipped window N(c), weighted by the normalised Gaussian weight w_cj.
    """
    tiled = model.tile(rows, cols)
    out: list[KernelLink] = []
    for v in model.variables.values():
        if v.kernel is None or v.kernel.radius == 0:
            continue
        target = v.name if v.plate == CELL else _plate_node(v.plate)
        for cell in tiled.cells:
            cells, weights = tiled.window(v.name, cell)
            out.extend(KernelLink(v.kernel.parent, j, v.name, target, cell, float(w))
                       for j, w in zip(cells, weights))
    return out


# -- links: arcs that go around the nodes ----------------------------------------------
#: Bends tried for a link, by preference: straight first, then more and more curved.
_BENDS = (0.0, 0.12, -0.12, 0.25, -0.25, 0.4, -0.4, 0.6, -0.6)
#: Largest distance (inches) between the middle of a bent link and the straight line.
_MAX_BOW = 0.8
#: Wider bends, tried only when every bend within ``_MAX_BOW`` runs through a node.
_WIDE_BENDS = (0.12, -0.12, 0.18, -0.18, 0.25, -0.25, 0.32, -0.32, 0.4, -0.4)


def _control(start: tuple[float, float], end: tuple[float, float], rad: float) -> tuple[float, float]:
    """Control point of matplotlib's ``arc3`` connection (a quadratic Bezier curve)."""
    (x1, y1), (x2, y2) = start, end
    return (x1 + x2) / 2 + rad * (y2 - y1), (y1 + y2) / 2 - rad * (x2 - x1)


def _bezier(p0: tuple[float, float], p1: tuple[float, float], p2: tuple[float, float],
            u: float, v: float) -> tuple[float, float]:
    """The blossom b(u, v) of a quadratic Bezier curve: b(t, t) is the point at t, and
    b(t0, t0), b(t0, t1), b(t1, t1) are the control points of the piece between t0 and t1."""
    a, b, c = (1 - u) * (1 - v), (1 - u) * v + u * (1 - v), u * v
    return a * p0[0] + b * p1[0] + c * p2[0], a * p0[1] + b * p1[1] + c * p2[1]


def _arc_points(start: tuple[float, float], end: tuple[float, float], rad: float,
                n: int = 40) -> "np.ndarray":
    """Points along matplotlib's ``arc3`` connection of the given ``rad``, shape (n, 2).

    The arc is the quadratic Bezier curve through ``start`` and ``end`` whose control point
    sits at the midpoint moved by ``rad`` times the segment, turned by -90 degrees.
    """
    import numpy as np

    control = _control(start, end, rad)
    t = np.linspace(0.0, 1.0, n)[:, None]
    p0, p1, p2 = np.array(start), np.array(control), np.array(end)
    return (1 - t) ** 2 * p0 + 2 * (1 - t) * t * p1 + t**2 * p2


def bend(start: tuple[float, float], end: tuple[float, float], obstacles: Sequence["Shape"],
         ends: Sequence["Shape"] = ()) -> float:
    """The ``arc3`` bend of a link from ``start`` to ``end`` that crosses the fewest obstacles.

    Points of the link inside ``ends`` (the outlines of its own two nodes) do not count; of
    the bends that cross equally few obstacles the straightest wins.  A long link is bent
    at most ``_MAX_BOW`` inches away from the straight line, unless every such bend runs
    through a node: then a wider bend that clears every node is taken if there is one (a
    link drawn through a node would read as a link from that node).
    """
    import numpy as np

    if not obstacles:
        return 0.0
    centre = np.array([o.centre for o in obstacles])
    half = np.array([o.size for o in obstacles]) / 2
    round_ = np.array([o.ellipse for o in obstacles])
    length = math.dist(start, end)

    def hits(rad: float) -> int:
        pts = _arc_points(start, end, rad)
        pts = pts[[not any(e.inside(x, y) for e in ends) for x, y in pts]]
        d = (pts[:, None, :] - centre[None, :, :]) / half[None, :, :]  # (points, obstacles, 2)
        inside = np.where(round_[None, :], (d**2).sum(axis=2) < 1.0, np.abs(d).max(axis=2) < 1.0)
        return int(inside.any(axis=0).sum())

    best, best_hits = 0.0, None
    for rad in _BENDS:
        if abs(rad) * length / 2 > _MAX_BOW:
            continue
        n = hits(rad)
        if best_hits is None or n < best_hits:
            best, best_hits = rad, n
        if n == 0:
            return best
    for rad in _WIDE_BENDS:
        if abs(rad) * length / 2 > _MAX_BOW and hits(rad) == 0:
            return rad
    return best


def _leave(shape: Shape, p0: tuple[float, float], p1: tuple[float, float], p2: tuple[float, float],
           from_start: bool) -> float:
    """The parameter where the curve crosses the outline of ``shape`` (bisection).

    ``shape`` holds the start of the curve (``from_start``) or its end.
    """
    lo, hi = (0.0, 1.0) if from_start else (1.0, 0.0)  # lo inside, hi outside
    for _ in range(30):
        mid = (lo + hi) / 2
        if shape.inside(*_bezier(p0, p1, p2, mid, mid)):
            lo = mid
        else:
            hi = mid
    return hi


# -- the figure ------------------------------------------------------------------------
def _check_output(path: Path) -> str:
    suffix = path.suffix.lower()
    if suffix not in SUFFIXES:
        raise GeoplanError(f"cannot write a figure to '{path}': unknown extension "
                           f"'{path.suffix or '(none)'}'; use one of {', '.join(SUFFIXES)}")
    return suffix[1:]


def _check_grid(grid: tuple[int, int]) -> tuple[int, int]:
    try:
        rows, cols = (int(g) for g in grid)
    except (TypeError, ValueError):
        raise GeoplanError(f"a grid is two whole numbers (rows, cols), got {grid!r}") from None
    if rows < 1 or cols < 1:
        raise GeoplanError(f"a grid needs at least 1x1 cells, got {rows}x{cols}")
    if rows > MAX_GRID or cols > MAX_GRID:
        raise GeoplanError(f"a {rows}x{cols} grid is too large to draw (at most {MAX_GRID}x{MAX_GRID}); "
                           f"draw a smaller grid, e.g. --grid 3x3: the links repeat in every cell")
    return rows, cols


def draw_network(model: KnowledgeModel, path: str | Path, grid: tuple[int, int] | None = None) -> Path:
    """Draw the template network (or a small tiling of it) to a PNG or SVG file.

    Parameters
    ----------
    model : KnowledgeModel
        The knowledge model to draw.
    path : str or Path
        The file to write; its extension (``.png`` or ``.svg``) chooses the format.  Missing
        parent folders are created.
    grid : (rows, cols), optional
        Draw the tiling over this grid (at most ``MAX_GRID`` x ``MAX_GRID``) instead of the
        template.

    Returns
    -------
    Path
        The file written.

    Raises
    ------
    GeoplanError
        For an unknown extension or a grid that is too large.
    """
    out = Path(path)
    fmt = _check_output(out)
    fig = network_figure(model, grid)
    out.parent.mkdir(parents=True, exist_ok=True)
    metadata = {"Date": None} if fmt == "svg" else {"Software": None}
    fig.savefig(out, format=fmt, dpi=_DPI, metadata=metadata)
    return out


def network_figure(model: KnowledgeModel, grid: tuple[int, int] | None = None) -> "Figure":
    """The figure of :func:`draw_network`: the template, or the tiling over ``grid``."""
    shape = _check_grid(grid) if grid is not None else None

    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    fig = Figure()
    FigureCanvasAgg(fig)
    ax = fig.add_axes((0.0, 0.0, 1.0, 1.0))
    ax.set_axis_off()
    if shape is None:
        extent = _draw_template(ax, model)
    else:
        extent = _draw_grid(ax, model, *shape)
    ax.set_xlim(extent.x0, extent.x1)
    ax.set_ylim(extent.y0, extent.y1)
    fig.set_size_inches(extent.width, extent.height)
    return fig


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


def _place_label(points: "np.ndarray", size: tuple[float, float], obstacles: list[Box],
                 lines: Sequence[Box] = ()) -> tuple[float, float]:
    """Where a label of ``size`` goes on the link through ``points``: the point nearest the
    middle whose box meets no obstacle and crosses no other link (``lines``), else the one
    meeting fewest; beside the link (across it) when no point on it is free."""
    import numpy as np

    n = len(points)
    order = sorted(range(int(0.2 * n), int(0.8 * n) + 1), key=lambda i: abs(i - (n - 1) / 2))
    best, best_hits = (float(points[n // 2][0]), float(points[n // 2][1])), None
    for shift in (0.0, 0.6, -0.6, 1.2, -1.2):
        for i in order:
            d = points[min(i + 1, n - 1)] - points[max(i - 1, 0)]
            normal = np.array([-d[1], d[0]]) / max(float(np.hypot(*d)), 1e-9)
            c = points[i] + shift * size[1] * normal
            box = Box.around((float(c[0]), float(c[1])), size)
            hits = 2 * sum(box.overlaps(o) for o in obstacles) + sum(box.overlaps(b) for b in lines)
            if best_hits is None or hits < best_hits:
                best, best_hits = (float(c[0]), float(c[1])), hits
            if hits == 0:
                return best
    return best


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
