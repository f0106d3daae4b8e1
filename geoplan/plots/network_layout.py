"""Where the network figures put things: node sizes, the layered template layout, plate boxes
and the layout of a tiling, in inches, without drawing.

:func:`node_sizes` measures each template node's ellipse from its label; :func:`layout`
places the nodes in layers (parents above children, one band of columns per plate, edge
crossings reduced by barycentre sweeps); :func:`plate_boxes` boxes each plate around its
nodes; :func:`grid_layout` places one panel per cell of a small tiling and
:func:`grid_links` lists its spatial-kernel links.  :class:`Box` and :class:`Shape` are the
rectangles and node outlines the layout, the link routing (:mod:`geoplan.plots.network_routing`)
and the drawing (:mod:`geoplan.plots.network_draw`) share.  matplotlib is imported only to
measure text.
"""

from __future__ import annotations

import itertools
from dataclasses import dataclass
from typing import Iterable, NamedTuple, Sequence

import networkx as nx

from knowledge.language import CELL, KnowledgeModel

__all__ = [
    "layout", "node_sizes", "node_label", "plate_boxes", "Box", "Shape",
    "grid_layout", "grid_links", "GridLayout", "KernelLink",
]

# Sizes: fonts in points, lengths in inches (one data unit is one inch of the figure).
_FONT = 9.0
_SMALL = 7.5
_LINE = 1.3  # line height, in font sizes
_H_GAP = 0.3  # between nodes of one layer
_V_GAP = 0.6  # between layers
_PAD = 0.16  # between a plate's nodes and its box
_BAND_GAP = 0.45  # between the plate bands
_MARGIN = 0.25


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

