"""Figures fit for a talk: every legend and label inside the canvas, none on another
(bounding boxes from matplotlib's renderer), on the Mars pack and on a variant with long names."""

from __future__ import annotations

import re
from pathlib import Path

import pytest

from geoplan.mission import load_mission
from geoplan.simulate import run_mission

from missions import mars_text

LONG = {"desert": "wind_blown_desert_plain", "riverbed": "ancient_fluvial_riverbed", "crater": "impact_crater_floor"}


@pytest.fixture(scope="module", params=["mars", "long-names"])
def result(request: pytest.FixtureRequest, mars_pack: Path, tmp_path_factory: pytest.TempPathFactory):
    tmp = tmp_path_factory.mktemp(request.param)
    pack = mars_pack
    if request.param == "long-names":
        text = (mars_pack / "knowledge.yaml").read_text(encoding="utf-8")
        for short, long in LONG.items():
            text = re.sub(rf"\b{short}\b", long, text)
        pack = tmp / "pack"
        pack.mkdir()
        (pack / "knowledge.yaml").write_text(text, encoding="utf-8")
    path = tmp / "mission.yaml"
    path.write_text(mars_text(pack, rows=12, cols=12, subgrid=4, regions=3, budget=30), encoding="utf-8")
    mission = load_mission(path)
    return run_mission(mission, "greedy", 1, {"samples": 3}), mission


def _boxes(fig):
    from matplotlib.text import Text

    fig.canvas.draw()
    renderer = fig.canvas.get_renderer()
    legends = [*fig.legends, *(a.get_legend() for a in fig.axes if a.get_legend() is not None)]
    inside_legends = {id(t) for leg in legends for t in leg.findobj(Text)}
    # tick labels outside an axis's view limits exist as Text objects but are never drawn
    for ax in fig.axes:
        for axis in (ax.xaxis, ax.yaxis):
            lo, hi = sorted(axis.get_view_interval())
            eps = 1e-9 * max(1.0, abs(hi - lo))
            for tick in axis.get_major_ticks() + axis.get_minor_ticks():
                if not lo - eps <= tick.get_loc() <= hi + eps:
                    inside_legends.update({id(tick.label1), id(tick.label2)})
    items = [("legend", leg.get_window_extent(renderer)) for leg in legends]
    items += [(t.get_text(), t.get_window_extent(renderer)) for t in fig.findobj(Text)
              if t.get_visible() and t.get_text().strip() and id(t) not in inside_legends]
    return fig.bbox, items


@pytest.mark.parametrize("figure", ["truth_figure", "belief_figure", "metrics_figure"])
def test_legends_and_labels_are_inside_and_apart(result, figure: str) -> None:
    import matplotlib.pyplot as plt

    from geoplan.plots import mission as plots

    fig = getattr(plots, figure)(*result)
    try:
        canvas, items = _boxes(fig)
        assert any(name == "legend" for name, _ in items)
        for name, box in items:
            assert box.x0 >= canvas.x0 - 1 and box.y0 >= canvas.y0 - 1, (figure, name)
            assert box.x1 <= canvas.x1 + 1 and box.y1 <= canvas.y1 + 1, (figure, name)
        for i, (a_name, a) in enumerate(items):
            for b_name, b in items[i + 1:]:
                overlap = (min(a.x1, b.x1) - max(a.x0, b.x0), min(a.y1, b.y1) - max(a.y0, b.y0))
                assert not (overlap[0] > 1 and overlap[1] > 1), (figure, a_name, b_name)
    finally:
        plt.close(fig)
