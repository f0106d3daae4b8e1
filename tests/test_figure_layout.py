"""Figures fit for a talk: every legend, label, title and colour bar inside the canvas, no
two text boxes on each other (bounding boxes from matplotlib's renderer after a draw), on the
Mars pack (and a variant with long class names), on the plant model with two targets and long
reading names (probes N_probe, M_probe), on the landcover model and on a small agriculture
pack mission (plants, imperfect detection, travel costs); the error map marks exactly the
cells whose most probable class is not the true one; no link of a template network runs
through a node other than its own two."""

from __future__ import annotations

import re
from pathlib import Path

import numpy as np
import pytest
import yaml

from geoplan.mission import load_mission
from geoplan.simulate import run_mission

from missions import MARS_MOTIONS, mars_text

REPO = Path(__file__).resolve().parent.parent
MODELS = REPO / "benchmarks" / "models"
PACKS = REPO / "domains"
LONG = {"desert": "wind_blown_desert_plain", "riverbed": "ancient_fluvial_riverbed", "crater": "impact_crater_floor"}
FIGURES = ["truth_figure", "belief_figure", "errors_figure", "metrics_figure", "sensors_figure"]


def _plant_pack(folder: Path) -> Path:
    """benchmarks/models/plant.yaml with N a second target and two local probes reading N and M."""
    data = yaml.safe_load((MODELS / "plant.yaml").read_text(encoding="utf-8"))
    data["variables"]["N"]["role"] = "target"
    for var, name in (("N", "N_probe"), ("M", "M_probe")):
        states = data["variables"][var]["states"]
        data["sensors"][f"{var.lower()}probe"] = {"readings": {name: {
            "measures": var, "cpt": {s: {t: 0.9 if t == s else 0.1 / (len(states) - 1) for t in states}
                                     for s in states}}}}
    (folder / "knowledge.yaml").write_text(yaml.safe_dump(data, sort_keys=False), encoding="utf-8")
    (folder / "mission.yaml").write_text(f"""\
geoplan-mission: 1
name: plant-test
knowledge: knowledge.yaml
grid: {{rows: 8, cols: 8, subgrid: 10}}
truth: {{regions: {{rows: 2, cols: 2}}}}
rover:
  start: {{x: 2, y: 2, heading: 0}}
  motions:
{MARS_MOTIONS}sensors:
  camera:
    reads: camera
    kind: footprint
    cost: 1
    footprint: {{along: 20, across: 16, offset: 5}}
  nprobe: {{reads: nprobe, kind: local, cost: 2}}
  mprobe: {{reads: mprobe, kind: local, cost: 2}}
budget: 14
fixed:
  motions:
    stay: {{turn: 0}}
  pattern:
    - [stay, camera]
    - [stay, nprobe]
    - [forward, mprobe]
""", encoding="utf-8")
    return folder / "mission.yaml"


def _landcover_mission(folder: Path) -> Path:
    text = (MODELS / "landcover-mission.yaml").read_text(encoding="utf-8")
    text = text.replace("knowledge: landcover.yaml", f"knowledge: {MODELS / 'landcover.yaml'}")
    text = re.sub(r"grid: \{[^}]*\}", "grid: {rows: 10, cols: 10, subgrid: 4}", text)
    text = re.sub(r"budget: \d+", "budget: 14", text)
    (folder / "mission.yaml").write_text(text, encoding="utf-8")
    return folder / "mission.yaml"


def _agriculture_mission(folder: Path) -> Path:
    """The agriculture pack's mission on 6 x 6 cells with a budget of 9: a few views and a probe."""
    text = (PACKS / "agriculture" / "mission.yaml").read_text(encoding="utf-8")
    text = text.replace("knowledge: knowledge.yaml", f"knowledge: {PACKS / 'agriculture' / 'knowledge.yaml'}")
    text = re.sub(r"grid:\n  rows: \d+\n  cols: \d+", "grid:\n  rows: 6\n  cols: 6", text)
    text = re.sub(r"regions: \{rows: \d+, cols: \d+\}", "regions: {rows: 3, cols: 3}", text)
    text = re.sub(r"start: random", "start: {x: 1, y: 1, heading: 0}", text)
    text = re.sub(r"budget: \d+", "budget: 9", text)
    assert "rows: 6" in text and "budget: 9" in text and "heading: 0" in text
    (folder / "mission.yaml").write_text(text, encoding="utf-8")
    return folder / "mission.yaml"


@pytest.fixture(scope="module", params=["mars", "long-names", "plant", "landcover", "agriculture"])
def result(request: pytest.FixtureRequest, mars_pack: Path, tmp_path_factory: pytest.TempPathFactory):
    tmp = tmp_path_factory.mktemp(request.param)
    planner, options = "greedy", {"samples": 3}
    if request.param in ("mars", "long-names"):
        pack = mars_pack
        if request.param == "long-names":
            text = (mars_pack / "knowledge.yaml").read_text(encoding="utf-8")
            for short, long in LONG.items():
                text = re.sub(rf"\b{short}\b", long, text)
            pack = tmp / "pack"
            pack.mkdir()
            (pack / "knowledge.yaml").write_text(text, encoding="utf-8")
        path = tmp / "mission.yaml"
        # 30 buys several UV readings: local labels to place
        path.write_text(mars_text(pack, rows=12, cols=12, subgrid=4, regions=3, budget=30,
                                  footprint="{along: 10, across: 8, offset: 2}"), encoding="utf-8")
        planner, options = "fixed", {}
    elif request.param == "plant":
        path = _plant_pack(tmp)
        planner, options = "fixed", {}
    elif request.param == "agriculture":
        path = _agriculture_mission(tmp)  # the fixed scouting pattern: camera views and a probe
        planner, options = "fixed", {}
    else:
        path = _landcover_mission(tmp)
    mission = load_mission(path)
    return run_mission(mission, planner, 1, options), mission


def _boxes(fig):
    """The canvas box and the drawn boxes to check: every legend, every text outside a
    legend, and every axes (colour bars included) with all it draws."""
    from matplotlib.axes import Axes
    from matplotlib.legend import Legend
    from matplotlib.text import Text

    fig.canvas.draw()
    renderer = fig.canvas.get_renderer()
    legends = fig.findobj(Legend)
    all_axes = fig.findobj(Axes)  # subfigures' and colour bars' too
    inside_legends = {id(t) for leg in legends for t in leg.findobj(Text)}
    # tick labels outside an axis's view limits exist as Text objects but are never drawn
    for ax in all_axes:
        for axis in (ax.xaxis, ax.yaxis):
            lo, hi = sorted(axis.get_view_interval())
            eps = 1e-9 * max(1.0, abs(hi - lo))
            for tick in axis.get_major_ticks() + axis.get_minor_ticks():
                if not lo - eps <= tick.get_loc() <= hi + eps:
                    inside_legends.update({id(tick.label1), id(tick.label2)})
    texts = [("legend", leg.get_window_extent(renderer)) for leg in legends]
    texts += [(t.get_text(), t.get_window_extent(renderer)) for t in fig.findobj(Text)
              if t.get_visible() and t.get_text().strip() and id(t) not in inside_legends]
    axes = [(f"axes {a.get_label() or a.get_title()!r}", a.get_tightbbox(renderer)) for a in all_axes]
    return fig.bbox, texts, axes


def _check_layout(fig, name: str) -> None:
    canvas, texts, axes = _boxes(fig)
    for what, box in texts + axes:
        assert box.x0 >= canvas.x0 - 1 and box.y0 >= canvas.y0 - 1, (name, what, box, canvas)
        assert box.x1 <= canvas.x1 + 1 and box.y1 <= canvas.y1 + 1, (name, what, box, canvas)
    for i, (a_name, a) in enumerate(texts):
        for b_name, b in texts[i + 1:]:
            overlap = (min(a.x1, b.x1) - max(a.x0, b.x0), min(a.y1, b.y1) - max(a.y0, b.y0))
            assert not (overlap[0] > 1 and overlap[1] > 1), (name, a_name, b_name)


@pytest.mark.parametrize("figure", FIGURES)
def test_legends_and_labels_are_inside_and_apart(result, figure: str) -> None:
    from geoplan.plots import mission as plots

    from matplotlib.legend import Legend

    fig = getattr(plots, figure)(*result)
    _check_layout(fig, figure)
    legends = fig.findobj(Legend)
    if figure != "sensors_figure":
        assert legends, figure


def test_belief_figure_has_a_certainty_bar_and_one_row_per_target(result) -> None:
    from geoplan.plots import mission as plots

    res, mission = result
    fig = plots.belief_figure(res, mission)
    fig.canvas.draw()
    targets = plots.target_names(res)
    titles = [a.get_title() for a in fig.axes]
    for t in targets:
        assert any(s.startswith(f"most probable {t}") for s in titles), titles
        assert f"certainty of {t}" in titles
    from matplotlib.axes import Axes

    bars = [a for a in fig.findobj(Axes) if "certainty" in a.get_ylabel()]
    assert len(bars) == len(targets)
    # the class colours are never fainter than the floor: the uniform belief still shows its class
    (image, *_) = [im for im in fig.axes[0].images]
    rgba = image.get_array()
    assert rgba is not None
    assert rgba[..., 3].min() >= plots.ALPHA_FLOOR - 1e-12


def test_local_labels_name_each_read_cell_or_are_counted(result) -> None:
    from matplotlib.text import Annotation

    from geoplan.plots import mission as plots

    res, mission = result
    readings = plots.local_readings(res, mission)
    fig = plots.belief_figure(res, mission)
    notes = [t for t in fig.axes[0].texts if isinstance(t, Annotation)]
    xlo, xhi = sorted(fig.axes[0].get_xlim())
    ylo, yhi = sorted(fig.axes[0].get_ylim())
    cells = {r.xy for r in readings if xlo <= r.xy[0] <= xhi and ylo <= r.xy[1] <= yhi}
    handles = fig.legends[0].legend_handles
    assert None not in handles
    labels = " ".join(" ".join(str(h.get_label()).split()) for h in handles if h is not None)
    omitted = int(m.group(1)) if (m := re.search(r"(\d+) labels? left out", labels)) else 0
    assert len(notes) + omitted == len(cells)
    if mission.model.targets == ["L"]:
        assert len(cells) >= 1  # the Mars missions read UV


def test_error_map_marks_exactly_the_wrong_cells(result) -> None:
    from geoplan.plots import mission as plots

    res, mission = result
    fig = plots.errors_figure(res, mission)
    images = [im for a in fig.axes for im in a.images if im.get_gid() == plots.ERROR_GID]
    targets = plots.target_names(res)
    assert len(images) == len(targets)
    for image, t in zip(images, targets):
        marg = np.asarray(res.belief.marginals_flat(t)).reshape(mission.rows, mission.cols, -1)
        truth = res.world.truth(t)
        expected = np.argmax(marg, axis=2) != truth
        drawn = np.asarray(image.get_array()).astype(bool)
        assert drawn.shape == (mission.rows, mission.cols)
        assert np.array_equal(drawn, expected)
        assert np.array_equal(plots.error_map(marg.reshape(-1, marg.shape[-1]), truth), expected)
        counts = plots.confusion(marg.reshape(-1, marg.shape[-1]), truth, marg.shape[-1])
        assert counts.sum() == truth.size and counts.sum() - np.trace(counts) == expected.sum()


def test_template_figures_keep_kernel_labels_apart(tmp_path: Path, mars_pack: Path) -> None:
    from knowledge import load

    from geoplan.plots.network import network_figure

    for path in (mars_pack / "knowledge.yaml", MODELS / "plant.yaml", MODELS / "landcover.yaml",
                 PACKS / "agriculture" / "knowledge.yaml"):
        fig = network_figure(load(path))
        _check_layout(fig, path.name)
        kernel_labels = [t for t in fig.axes[0].texts if t.get_text().startswith("kernel")]
        assert kernel_labels, path


@pytest.mark.parametrize("source", ["mars", "plant", "agriculture"])
def test_template_links_run_through_no_other_node(source: str, mars_pack: Path) -> None:
    """A link drawn through a node reads as a link from that node (agriculture's N -> Height
    once ran through Leaf): every point of every drawn arrow lies outside every node, but
    for its two ends, which sit on its own nodes' outlines."""
    from matplotlib.patches import Ellipse, FancyArrowPatch

    from knowledge import load

    from geoplan.plots.network import network_figure

    path = {"mars": mars_pack / "knowledge.yaml", "plant": MODELS / "plant.yaml",
            "agriculture": PACKS / "agriculture" / "knowledge.yaml"}[source]
    ax = network_figure(load(path)).axes[0]
    nodes = [(np.array(e.center), np.array([e.width, e.height]) / 2) for e in ax.patches
             if isinstance(e, Ellipse)]
    # the links (drawn along a path); the legend's glyph arrows are drawn between two points
    arrows = [a for a in ax.patches if isinstance(a, FancyArrowPatch)
              and getattr(a, "_path_original", None) is not None]
    assert len(arrows) == sum(len(v.parents) for v in load(path).variables.values())
    t = np.linspace(0.0, 1.0, 200)[:, None]
    for arrow in arrows:
        (p0, p1, p2) = np.asarray(getattr(arrow, "_path_original").vertices)  # the path drawn
        pts = (1 - t) ** 2 * p0 + 2 * (1 - t) * t * p1 + t**2 * p2
        for centre, half in nodes:
            inside = (((pts - centre) / half) ** 2).sum(axis=1) < 0.95
            assert not inside.any(), (source, p0, p2, centre)


def test_simulate_help_lists_every_figure_and_figures_selects_a_subset(tmp_path: Path, capsys) -> None:
    from geoplan.cli import build_parser, main
    from geoplan.report import FIGURE_FILES, FIGURES

    import argparse

    group = build_parser()._subparsers
    assert group is not None
    commands = group._group_actions[0]
    assert isinstance(commands, argparse._SubParsersAction)
    helptext = commands.choices["simulate"].format_help()
    flat = " ".join(helptext.split())
    for name in FIGURES:
        assert f"{name} ({FIGURE_FILES[name]})" in flat, name
    out = tmp_path / "o"
    mission = tmp_path / "m.yaml"
    mission.write_text((MODELS / "landcover-mission.yaml").read_text(encoding="utf-8")
                       .replace("knowledge: landcover.yaml", f"knowledge: {MODELS / 'landcover.yaml'}")
                       .replace("budget: 40", "budget: 3")
                       .replace("grid: {rows: 16, cols: 16, subgrid: 4}", "grid: {rows: 6, cols: 6, subgrid: 4}"),
                       encoding="utf-8")
    assert main(["simulate", str(mission), "--planner", "random", "-q", "-o", str(out),
                 "--figures", "errors,sensors"]) == 0
    assert sorted(p.name for p in out.iterdir()) == ["errors.png", "mission.json", "sensors.png", "timings.json"]
