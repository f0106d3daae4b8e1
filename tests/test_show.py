"""``geoplan show``: the text summary, the figure files and the geometry of their layout."""

from __future__ import annotations

import itertools
import math
import struct
import subprocess
import sys
import textwrap
import xml.etree.ElementTree as ET
from pathlib import Path

import networkx as nx
import pytest
import yaml
from hypothesis import HealthCheck, given, settings

import knowledge
from geoplan.cli import main
from geoplan.plots.network import (
    MAX_GRID, Box, Shape, bend, draw_network, grid_layout, grid_links, layout, node_sizes, plate_boxes,
)
from knowledge.errors import GeoplanError
from strategies import knowledge_models

PNG_MAGIC = b"\x89PNG\r\n\x1a\n"

#: A model with two instance plates, a density given a cell variable, links that skip
#: layers and kernels of radius 2 and 1.
RICH = textwrap.dedent("""\
    geoplan: 1
    domain: {name: rich, version: "0.1"}
    plates:
      rock: {inside: cell, density: {given: A, probability: {a0: 0.01, a1: 0.02}}}
      plant: {inside: cell}
    variables:
      A: {role: target, states: [a0, a1], prior: [0.5, 0.5]}
      C: {states: [c0, c1], prior: [0.5, 0.5]}
      D: {states: [d0, d1], parents: [A, C], cpt: [[0.5, 0.5], [0.5, 0.5], [0.5, 0.5], [0.5, 0.5]],
          kernel: {parent: A, sigma: 0.8, radius: 2}}
      E: {states: [e0, e1], parents: [D, A], cpt: [[0.5, 0.5], [0.5, 0.5], [0.5, 0.5], [0.5, 0.5]]}
      R: {plate: rock, states: [r0, r1, r2], parents: [A], cpt: {a0: [0.2, 0.3, 0.5], a1: [0.3, 0.3, 0.4]}}
      G: {plate: rock, states: [g0, g1], parents: [R, E],
          cpt: [[0.5, 0.5], [0.5, 0.5], [0.5, 0.5], [0.5, 0.5], [0.5, 0.5], [0.5, 0.5]]}
      P: {plate: plant, states: [healthy, sick], parents: [C], cpt: {c0: [0.9, 0.1], c1: [0.2, 0.8]},
          kernel: {parent: C, sigma: 1.5, radius: 1}}
      Q: {plate: plant, states: [q0, q1], parents: [P, A], cpt: [[0.5, 0.5], [0.5, 0.5], [0.5, 0.5], [0.5, 0.5]]}
    sensors:
      cam:
        readings:
          ZG: {measures: G, cpt: [[0.9, 0.1], [0.1, 0.9]]}
          ZQ: {measures: Q, cpt: [[0.9, 0.1], [0.1, 0.9]]}
""")


@pytest.fixture(scope="module")
def mars(mars_pack: Path) -> knowledge.KnowledgeModel:
    return knowledge.load(mars_pack)


@pytest.fixture(scope="module")
def rich() -> knowledge.KnowledgeModel:
    return knowledge.loads(RICH)


def png_size(path: Path) -> tuple[int, int]:
    data = path.read_bytes()
    assert data[:8] == PNG_MAGIC, "not a PNG file"
    assert data[12:16] == b"IHDR"
    return struct.unpack(">II", data[16:24])


# -- the text summary ----------------------------------------------------------------------
def hand_parameter_count(text: str) -> int:
    """(K - 1) x (number of parent configurations), summed, read straight from the YAML."""
    data = yaml.safe_load(text)
    states = {n: len(v["states"]) for n, v in data["variables"].items()}
    total = sum((states[n] - 1) * math.prod(states[p] for p in v.get("parents", []))
                for n, v in data["variables"].items())
    for sensor in data.get("sensors", {}).values():
        for reading in sensor["readings"].values():
            k = len(reading.get("states", [])) or states[reading["measures"]]
            total += (k - 1) * states[reading["measures"]]
    return total


def test_show_summary_lists_every_variable_and_the_parameter_count(mars_pack, mars_text, capsys):
    assert main(["show", str(mars_pack)]) == 0
    out = capsys.readouterr().out
    # L: 2; B, R and U: 2 x 3 each; three features and three camera readings: 2 x 3 each
    assert hand_parameter_count(mars_text) == 2 + 3 * 6 + 6 * 6 == 56
    assert "parameters: 56" in out
    listed = {line.split()[0] for line in out.splitlines() if line.startswith("  ") and line.split()}
    expected = {"L", "B", "U", "R", "F_circularity", "F_size", "F_colour",
                "Z_circularity", "Z_size", "Z_colour"}
    assert expected <= listed


def test_show_writes_the_figure_into_a_new_folder(mars_pack, tmp_path, capsys):
    out = tmp_path / "new" / "folder" / "mars.png"
    assert main(["show", str(mars_pack), "-o", str(out)]) == 0
    assert f"wrote {out}" in capsys.readouterr().out
    width, height = png_size(out)
    assert 600 < width < 4000 and 400 < height < 4000


def test_show_refuses_a_large_grid(mars_pack, tmp_path, capsys):
    out = tmp_path / "grid.png"
    assert main(["show", str(mars_pack), "--grid", "6x6", "-o", str(out)]) == 1
    err = capsys.readouterr().err
    assert "6x6" in err and f"{MAX_GRID}x{MAX_GRID}" in err
    assert not out.exists()


def test_show_refuses_an_unknown_extension(mars_pack, tmp_path, capsys):
    out = tmp_path / "mars.jpg"
    assert main(["show", str(mars_pack), "-o", str(out)]) == 1
    err = capsys.readouterr().err
    assert "'.jpg'" in err and ".png" in err and ".svg" in err
    assert not out.exists()


# -- the files -----------------------------------------------------------------------------
def test_svg_is_an_svg_document(mars, tmp_path):
    out = draw_network(mars, tmp_path / "mars.svg")
    root = ET.parse(out).getroot()
    assert root.tag == "{http://www.w3.org/2000/svg}svg"
    width = float(root.attrib["width"].removesuffix("pt"))
    assert 300 < width < 3000


def test_grid_figure_grows_with_the_grid(mars, tmp_path):
    one_row = png_size(draw_network(mars, tmp_path / "a.png", grid=(1, 2)))
    two_rows = png_size(draw_network(mars, tmp_path / "b.png", grid=(2, 2)))
    assert 600 < one_row[0] == two_rows[0] < 4000
    assert one_row[1] < two_rows[1] < 4000


@pytest.mark.parametrize("grid", [(6, 6), (1, MAX_GRID + 1), (0, 2)])
def test_bad_grids_are_refused(mars, tmp_path, grid):
    with pytest.raises(GeoplanError, match="grid"):
        draw_network(mars, tmp_path / "g.png", grid=grid)
    assert not (tmp_path / "g.png").exists()


@pytest.mark.parametrize("name", ["mars.pdf", "mars", "mars.png.txt"])
def test_unknown_extensions_are_refused(mars, tmp_path, name):
    with pytest.raises(GeoplanError, match="extension"):
        draw_network(mars, tmp_path / name)
    assert list(tmp_path.iterdir()) == []


def test_drawing_leaves_matplotlib_global_state_alone(tmp_path):
    code = textwrap.dedent(f"""
        import sys
        import knowledge
        from geoplan.plots.network import draw_network
        assert "matplotlib" not in sys.modules, "matplotlib imported at import time"
        draw_network(knowledge.load({str(Path(__file__).parent.parent / 'domains' / 'mars')!r}),
                     {str(tmp_path / 'm.svg')!r}, grid=(1, 2))
        assert "matplotlib.pyplot" not in sys.modules, "pyplot imported"
        import matplotlib
        assert matplotlib.rcParams["figure.figsize"] == matplotlib.rcParamsDefault["figure.figsize"]
    """)
    run = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert run.returncode == 0, run.stderr
    assert (tmp_path / "m.svg").read_text(encoding="utf-8").lstrip().startswith("<?xml")


# -- the geometry of the template layout ---------------------------------------------------
def check_template_geometry(model: knowledge.KnowledgeModel) -> None:
    pos = layout(model)
    sizes = node_sizes(model)
    assert set(pos) == set(model.variables)
    node_box = {n: Box.around(pos[n], sizes[n]) for n in pos}
    for a, b in itertools.combinations(pos, 2):
        assert not node_box[a].overlaps(node_box[b]), f"{a} and {b} overlap"
    for v in model.variables.values():
        for p in v.parents:
            assert pos[p][1] > pos[v.name][1], f"parent {p} is not above its child {v.name}"
    boxes = plate_boxes(model, pos, sizes)
    for plate in model.instance_plates:
        members = set(model.on_plate(plate))
        if not members:
            continue
        box = boxes[plate]
        for n in pos:
            if n in members:
                assert box.contains(node_box[n]), f"{n} is outside its plate {plate}"
            else:
                assert not box.overlaps(node_box[n]), f"{n} is inside plate {plate}"
        assert boxes["cell"].contains(box)
        for other in model.instance_plates:
            if other != plate and other in boxes:
                assert not box.overlaps(boxes[other])
    for n in pos:
        assert boxes["cell"].contains(node_box[n])


def test_mars_layout(mars):
    check_template_geometry(mars)
    pos = layout(mars)
    # three layers below L: B and R, then U and the features, then the camera readings
    ys = sorted({round(y, 6) for _, y in pos.values()}, reverse=True)
    assert len(ys) == 4
    assert pos["B"][1] == pos["R"][1] and math.isclose(pos["Z_size"][1], ys[-1], abs_tol=1e-6)


def test_rich_layout(rich):
    check_template_geometry(rich)


@settings(max_examples=30, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(knowledge_models())
def test_generated_layouts(generated):
    check_template_geometry(knowledge.loads(generated.text))


def test_imported_network_layout(example_models, tmp_path):
    interchange = pytest.importorskip("knowledge.interchange")
    model = interchange.import_network(example_models / "asia.bif.gz")
    check_template_geometry(model)
    assert png_size(draw_network(model, tmp_path / "asia.png"))[0] > 300


# -- the geometry of the grid layout -------------------------------------------------------
@pytest.mark.parametrize("rows, cols", [(1, 1), (2, 3), (3, 3)])
def test_grid_layout(rich, rows, cols):
    geo = grid_layout(rich, rows, cols)
    cells = [(r, c) for r in range(rows) for c in range(cols)]
    assert sorted(geo.panels) == cells
    per_cell = rich.on_plate("cell") + [f"<{p}>" for p in rich.instance_plates]
    assert sorted(geo.nodes) == sorted((n, cell) for n in per_cell for cell in cells)
    for a, b in itertools.combinations(cells, 2):
        assert not geo.panels[a].overlaps(geo.panels[b])
    for (n, cell), centre in geo.nodes.items():
        assert geo.panels[cell].contains(Box.around(centre, geo.sizes[n]))
    for cell in cells:
        boxes = [Box.around(geo.nodes[(n, cell)], geo.sizes[n]) for n in per_cell]
        assert not any(a.overlaps(b) for a, b in itertools.combinations(boxes, 2))
    # rows grow downwards, columns to the right
    if rows > 1:
        assert geo.nodes[("A", (1, 0))][1] < geo.nodes[("A", (0, 0))][1]
    if cols > 1:
        assert geo.nodes[("A", (0, 1))][0] > geo.nodes[("A", (0, 0))][0]


def test_grid_links_of_mars(mars, mars_text):
    links = grid_links(mars, 3, 3)
    spec = yaml.safe_load(mars_text)["variables"]
    for child, target in (("B", "B"), ("R", "<rock>")):
        assert spec[child]["kernel"]["radius"] == 1
        sigma = spec[child]["kernel"]["sigma"]

        def w(d2: float) -> float:
            return math.exp(-d2 / (2 * sigma**2))

        mine = [k for k in links if k.child == child]
        assert all(k.parent == "L" and k.target == target for k in mine)
        # windows of radius 1 clipped to the 3x3 grid: 4 corners x 4 + 4 sides x 6 + 9
        assert len(mine) == 4 * 4 + 4 * 6 + 9
        for cell in itertools.product(range(3), range(3)):
            into = [k for k in mine if k.cell == cell]
            assert math.isclose(sum(k.weight for k in into), 1.0)
            assert all(max(abs(k.source[0] - cell[0]), abs(k.source[1] - cell[1])) <= 1 for k in into)
        # interior cell: itself, 4 side neighbours (d^2 = 1), 4 corners (d^2 = 2)
        centre = {k.source: k.weight for k in mine if k.cell == (1, 1)}
        z = 1 + 4 * w(1) + 4 * w(2)
        assert math.isclose(centre[(1, 1)], 1 / z)
        assert math.isclose(centre[(0, 1)], w(1) / z)
        assert math.isclose(centre[(0, 0)], w(2) / z)
        # corner cell: the window is clipped to 2 x 2 and renormalised
        corner = {k.source: k.weight for k in mine if k.cell == (0, 0)}
        zc = 1 + 2 * w(1) + w(2)
        assert math.isclose(corner[(0, 0)], 1 / zc) and math.isclose(corner[(1, 1)], w(2) / zc)
    assert {k.child for k in links} == {"B", "R"}


def test_grid_links_without_kernels(mars):
    assert grid_links(mars.without_kernels(), 3, 3) == []


def test_panel_links_follow_the_template(rich):
    """Inside a panel the links are those of the template between cell variables and plates."""
    from geoplan.plots.network_layout import _panel_graph

    g = _panel_graph(rich)
    assert nx.is_directed_acyclic_graph(g)
    assert set(g.edges) == {("A", "D"), ("C", "D"), ("D", "E"), ("A", "E"), ("A", "<rock>"),
                            ("E", "<rock>"), ("C", "<plant>"), ("A", "<plant>")}


def test_a_plate_without_variables_takes_no_room():
    text = RICH.replace("  plant: {inside: cell}\n", "  plant: {inside: cell}\n  empty: {inside: cell}\n")
    with_empty, without = knowledge.loads(text), knowledge.loads(RICH)
    assert layout(with_empty) == layout(without)
    assert "empty" not in plate_boxes(with_empty, layout(with_empty))


def test_links_bend_around_nodes_in_their_way():
    start, end = (0.0, 0.0), (4.0, 0.0)
    ends = (Shape(start, (0.5, 0.3)), Shape(end, (0.5, 0.3)))
    assert bend(start, end, [], ends) == 0.0
    assert bend(start, end, [Shape((2.0, 3.0), (0.5, 0.3))], ends) == 0.0  # out of the way
    blocker = Shape((2.0, 0.0), (0.6, 0.4))
    rad = bend(start, end, [blocker], ends)
    assert rad != 0.0
    # arc3's control point is moved off the chord by rad x length, so the middle of the
    # curve by half of that: it must pass clear of the blocker
    mid_y = -rad * (end[0] - start[0]) / 2
    assert abs(mid_y) > blocker.size[1] / 2
    assert not blocker.inside(2.0, mid_y)
