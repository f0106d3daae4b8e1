"""Figures of a knowledge model: its template network and small tilings of it.

:func:`draw_network` writes the figure that ``geoplan show -o FILE`` produces.  Without a grid
it draws the template: a layered drawing of the directed acyclic graph, one band of columns
per plate, each instance plate boxed inside the box of the ``cell`` plate.  With a grid it
draws the tiled cell variables, one panel per cell, and every spatial-kernel link from a
parent copy in a window to the child it influences (line width proportional to the weight).

This module checks the request, makes the figure and writes the file; the rest is in

- :mod:`geoplan.plots.network_layout`: the geometry, in inches, computed by plain functions
  (:func:`node_sizes`, :func:`layout`, :func:`plate_boxes`, :func:`grid_layout`,
  :func:`grid_links`) so that it can be checked without drawing;
- :mod:`geoplan.plots.network_routing`: the links, bent around the nodes (:func:`bend`), and
  where their labels go;
- :mod:`geoplan.plots.network_draw`: the drawing of the template and of a tiling.

Every public name of those modules can be imported from here.  matplotlib is imported only
inside the functions that measure or draw text, and never through ``pyplot``: nothing global
is changed.
"""

from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING

from knowledge.errors import GeoplanError
from knowledge.language import KnowledgeModel

from .network_draw import _draw_grid, _draw_template
from .network_layout import (Box, GridLayout, KernelLink, Shape, grid_layout, grid_links, layout, node_label,
                             node_sizes, plate_boxes)
from .network_routing import bend

if TYPE_CHECKING:  # pragma: no cover
    from matplotlib.figure import Figure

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

_DPI = 150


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

