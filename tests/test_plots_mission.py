"""The mission figures: files written, and the geometry drawn checked against hand values,
the mission log and :mod:`geoplan.footprint`."""

from __future__ import annotations

import math
from itertools import combinations

import numpy as np
import pytest

from geoplan.footprint import Footprint, footprint_corners
from geoplan.mission import Mission, load_mission
from geoplan.plots import mission as pm
from geoplan.rover import Pose
from geoplan.simulate import MissionResult, run_mission

PNG = b"\x89PNG\r\n\x1a\n"


@pytest.fixture(scope="module")
def mission(mars_pack) -> Mission:
    # 12 buys the fixed pattern's three camera readings, one UV reading and a fourth camera one
    return load_mission(mars_pack).with_budget(12)


@pytest.fixture(scope="module")
def result(mission: Mission) -> MissionResult:
    return run_mission(mission, "fixed", seed=3)


def _sensor_steps(result: MissionResult, sensor: str) -> list[dict]:
    return [s for s in result.log["steps"] if s["observation"].get("sensor") == sensor]


# -- files ------------------------------------------------------------------------------


@pytest.mark.parametrize("fn", [pm.plot_truth, pm.plot_belief, pm.plot_errors, pm.plot_metrics, pm.plot_sensors])
def test_figures_are_png_files_of_the_documented_size(fn, result, mission, tmp_path):
    from PIL import Image

    out = tmp_path / "fig.png"
    fn(result, mission, out)
    assert out.read_bytes()[:8] == PNG
    with Image.open(out) as im:
        w, h = im.size
    # about 10 inches wide at 120 dpi, wider than high
    assert 1100 <= w <= 1300 and 400 <= h < w


def test_animation_is_a_gif_with_a_frame_per_step(result, mission, tmp_path):
    from PIL import Image

    out = tmp_path / "belief.gif"
    pm.animate_belief(result, mission, out)
    data = out.read_bytes()
    assert data[:6] in (b"GIF89a", b"GIF87a")
    assert len(data) < 3_000_000
    with Image.open(out) as im:
        n = im.n_frames
    # one frame per belief (identical successive frames may be merged), the last one held
    assert 3 <= n <= len(result.history) + 1


def test_animation_is_subsampled(result, mission, tmp_path):
    from PIL import Image

    out = tmp_path / "short.gif"
    pm.animate_belief(result, mission, out, max_frames=3)
    with Image.open(out) as im:
        assert 2 <= im.n_frames <= 4


def test_conventions_figure_is_written(tmp_path):
    out = tmp_path / "conventions.png"
    pm.plot_conventions(out)
    assert out.read_bytes()[:8] == PNG


def test_no_global_pyplot_figure_is_left(result, mission, tmp_path):
    import matplotlib._pylab_helpers as helpers

    before = len(helpers.Gcf.get_all_fig_managers())
    pm.plot_belief(result, mission, tmp_path / "b.png")
    assert len(helpers.Gcf.get_all_fig_managers()) == before


# -- geometry ---------------------------------------------------------------------------


def test_alpha_is_one_when_certain_and_zero_when_uniform():
    k = 3
    alpha = pm.entropy_alpha(np.array([[0.0, 1.0, 0.0], np.full(k, 1 / k)]))
    assert alpha == pytest.approx([1.0, 0.0], abs=1e-12)


def test_alpha_against_hand_values():
    # H(0.5, 0.5, 0) = 1 bit of log2(3); H(0.25, 0.75) = 0.5 + 0.75 log2(4/3)
    assert pm.entropy_alpha(np.array([0.5, 0.5, 0.0])) == pytest.approx(1 - 1 / math.log2(3))
    h = 0.25 * 2 + 0.75 * math.log2(4 / 3)
    assert pm.entropy_alpha(np.array([0.25, 0.75])) == pytest.approx(1 - h)
    assert pm.entropy_alpha(np.array([[1.0]])) == pytest.approx([1.0])


def test_belief_image_takes_the_most_probable_class_at_y_x():
    rows, cols = 2, 3
    marg = np.full((rows * cols, 3), 1 / 3)
    marg[0 * cols + 2] = [0.0, 0.0, 1.0]  # cell x=2, y=0: certain of class 2
    marg[1 * cols + 0] = [0.5, 0.5, 0.0]  # cell x=0, y=1: a tie of 0 and 1
    colours = pm.class_colours(3)
    floored = pm.belief_rgba(marg, rows, cols, colours, floor=0.3)
    assert floored[0, 0, 3] == pytest.approx(0.3) and floored[0, 2, 3] == pytest.approx(1.0)
    img = pm.belief_rgba(marg, rows, cols, colours)
    assert img.shape == (rows, cols, 4)
    assert img[0, 2, :3] == pytest.approx(colours[2]) and img[0, 2, 3] == pytest.approx(1.0)
    assert img[1, 0, 3] == pytest.approx(1 - 1 / math.log2(3))
    assert img[0, 0, 3] == pytest.approx(0.0, abs=1e-12)


def test_class_colours_parse_the_hex_palette():
    assert pm.class_colours(1, ("#FF8000",))[0] == pytest.approx([1.0, 128 / 255, 0.0])
    # more classes than colours: the palette repeats
    assert pm.class_colours(3, ("#000000", "#FFFFFF"))[2] == pytest.approx([0.0, 0.0, 0.0])


def test_heading_vectors_point_up_the_map_for_north():
    v = pm.heading_vectors(range(8))
    s = 1 / math.sqrt(2)
    assert v[1] == pytest.approx([s, -s])  # NE: east and up (y grows south)
    assert v[2] == pytest.approx([0.0, -1.0])
    assert v[6] == pytest.approx([0.0, 1.0])
    assert np.linalg.norm(v, axis=1) == pytest.approx(np.ones(8))


def test_class_boundaries_are_the_edges_between_classes():
    grid = np.array([[0, 0],
                     [0, 1]])
    segs = {tuple(map(tuple, s)) for s in pm.class_boundaries(grid).tolist()}
    # the cell (x=1, y=1) differs from its west and north neighbours
    assert segs == {((1.0, 1.0), (1.0, 2.0)), ((1.0, 1.0), (2.0, 1.0))}
    assert pm.class_boundaries(np.zeros((3, 3), dtype=int)).shape == (0, 2, 2)


def test_instance_class_is_the_rock_class(mission):
    assert pm.instance_class(mission.model) == ("rock", "R")


def test_instance_class_is_none_without_instance_plates():
    from knowledge import loads

    model = loads("""
geoplan: 1
domain: {name: tiny, version: "1", description: d, authors: [a], references: [r]}
variables:
  T: {role: target, states: [a, b], prior: {a: 0.5, b: 0.5}}
  Y: {role: observable, states: [a, b], parents: [T], cpt: {a: {a: 0.9, b: 0.1}, b: {a: 0.1, b: 0.9}}}
sensors:
  probe: {readings: {Z: {measures: Y, cpt: {a: {a: 0.9, b: 0.1}, b: {a: 0.1, b: 0.9}}}}}
""")
    assert pm.instance_class(model) is None


def test_frame_indices_keep_first_and_last():
    assert pm.frame_indices(4, 10).tolist() == [0, 1, 2, 3]
    idx = pm.frame_indices(200, 60)
    assert len(idx) == 60 and idx[0] == 0 and idx[-1] == 199
    assert np.all(np.diff(idx) > 0)
    assert len(pm.frame_indices(0)) == 0


def test_label_offsets_keep_labels_apart_and_off_markers():
    # the second marker sits where the first label would go by default (right, above)
    anchors = np.array([[0.0, 0.0], [10.0, 6.0], [12.0, -4.0]])
    sizes = np.full((3, 2), [20.0, 8.0])
    avoid = np.vstack([anchors, [[-15.0, 8.0]]])
    off = pm.label_offsets(anchors, sizes, avoid, clear=3.0, gap=4.0)
    assert off[0].tolist() != [4.0, 4.0]
    boxes = [np.r_[a + o, a + o + s] for a, o, s in zip(anchors, off, sizes)]
    for b, c in combinations(boxes, 2):
        assert not (b[0] < c[2] and c[0] < b[2] and b[1] < c[3] and c[1] < b[3])
    for b in boxes:
        for p in avoid:
            assert not (b[0] < p[0] + 3 and p[0] - 3 < b[2] and b[1] < p[1] + 3 and p[1] - 3 < b[3])


# -- what the figures are drawn from -----------------------------------------------------


def test_camera_footprints_are_those_of_the_logged_camera_poses(result, mission):
    views = pm.camera_footprints(result, mission)
    steps = _sensor_steps(result, "camera")
    assert len(views) == len(steps) >= 3
    fp = mission.sensors["camera"].footprint
    for view, step in zip(views, steps):
        pose = Pose(*step["pose"])
        assert view.step == step["step"] and view.pose == pose
        assert view.corners * mission.subgrid == pytest.approx(footprint_corners(pose, fp, mission.subgrid))


def test_explored_cells_are_those_under_a_footprint_or_read_locally(result, mission):
    from geoplan.footprint import footprint_subcells

    fp = mission.sensors["camera"].footprint
    expected = np.zeros((mission.rows, mission.cols), dtype=bool)
    for s in _sensor_steps(result, "camera"):
        sub = footprint_subcells(Pose(*s["pose"]), fp, mission.subgrid, mission.rows, mission.cols)
        for sx, sy in sub:
            expected[sy // mission.subgrid, sx // mission.subgrid] = True
    for s in _sensor_steps(result, "uv"):
        x, y, _ = s["pose"]
        expected[y, x] = True
    assert expected.any()
    assert np.array_equal(pm.covered_cells(result, mission), expected)


def test_mask_outline_is_the_border_of_the_union():
    mask = np.array([[1, 1, 0],
                     [1, 0, 0],
                     [0, 0, 1]], dtype=bool)
    segs = {tuple(sorted(map(tuple, s))) for s in pm.mask_outline(mask).tolist()}
    # an L of three cells (perimeter 8) and a lone cell (4): no edge inside the union
    assert len(segs) == 12
    assert ((1.0, 0.0), (1.0, 1.0)) not in segs  # between the two cells of the top row
    assert ((2.0, 2.0), (3.0, 2.0)) in segs and ((3.0, 2.0), (3.0, 3.0)) in segs  # the lone cell, map border


def test_belief_figure_draws_one_outline_and_only_the_last_footprint(result, mission):
    fig = pm.belief_figure(result, mission)
    outlines = [c for ax in fig.axes for c in ax.collections if c.get_gid() == pm.EXPLORED_GID]
    assert len(outlines) == 2  # the class map and the certainty map
    drawn = {tuple(sorted(map(tuple, np.round(seg, 9)))) for seg in outlines[0].get_segments()}
    expected = {tuple(sorted(map(tuple, seg))) for seg in pm.mask_outline(pm.covered_cells(result, mission)).tolist()}
    assert drawn == expected
    (coll,) = [c for ax in fig.axes for c in ax.collections if c.get_gid() == pm.FOOTPRINT_GID]
    (last,) = [p.vertices[:4] * mission.subgrid for p in coll.get_paths()]
    step = _sensor_steps(result, "camera")[-1]
    assert last == pytest.approx(footprint_corners(Pose(*step["pose"]), mission.sensors["camera"].footprint,
                                                   mission.subgrid))


def test_explored_window_zooms_only_when_the_explored_part_is_small():
    mask = np.zeros((20, 20), dtype=bool)
    mask[2:4, 3:6] = True
    assert pm.explored_window(mask, [Pose(3, 2, 0), Pose(5, 3, 0)]) == (1, 8, 0, 6)
    mask[:, :] = True
    assert pm.explored_window(mask, [Pose(0, 0, 0)]) is None
    assert pm.explored_window(np.zeros((4, 4), dtype=bool), []) is None


def test_sensor_usage_adds_up_to_the_budget_spent(result, mission):
    use = pm.sensor_usage(result, mission)
    assert use.sensors == ["camera", "uv"]
    assert use.readings == [len(_sensor_steps(result, "camera")), len(_sensor_steps(result, "uv"))]
    assert use.spent == pytest.approx([1.0 * use.readings[0], 8.0 * use.readings[1]])
    assert sum(use.spent) + use.motion == pytest.approx(result.log["final"]["budget_spent"])


def test_sensors_figure_labels_the_readings_and_shares(result, mission):
    fig = pm.sensors_figure(result, mission)
    texts = {t.get_text() for ax in fig.axes for t in ax.texts}
    use = pm.sensor_usage(result, mission)
    for n, s in zip(use.readings, use.spent):
        assert str(n) in texts
        assert f"{s:g} ({100 * s / use.budget:.0f}%)" in texts


def test_correct_percent_and_confusion_against_hand_values():
    marg = np.array([[0.6, 0.4], [0.2, 0.8], [0.5, 0.5], [0.1, 0.9]])
    truth = np.array([[0, 0], [0, 1]])
    # argmax: 0, 1, 0 (tie: the first state), 1; wrong at cell 1 only
    assert pm.error_map(marg, truth).tolist() == [[False, True], [False, False]]
    assert pm.correct_percent(marg, truth) == pytest.approx(75.0)
    assert pm.confusion(marg, truth, 2).tolist() == [[2, 1], [0, 1]]


def test_local_readings_name_the_state_read(result, mission):
    readings = pm.local_readings(result, mission)
    steps = _sensor_steps(result, "uv")
    assert len(readings) == len(steps) >= 1
    states = mission.model.variables["U"].states
    for r, s in zip(readings, steps):
        x, y, _ = s["pose"]
        assert r.xy == (x + 0.5, y + 0.5) and r.sensor == "uv"
        assert r.text == f"U={states[s['observation']['readings']['U']]}"


def test_score_curves_start_at_the_prior(result, mission):
    sc = pm.score_curves(result)
    steps = result.log["steps"]
    assert len(sc.spent) == len(steps) + 1
    # budget spent is the running sum of the logged costs
    assert sc.spent == pytest.approx(np.r_[0.0, np.cumsum([s["cost"] for s in steps])])
    assert sc.gain[0] == 0.0 and sc.gain[-1] == pytest.approx(result.log["final"]["information_gain"])
    # the prior's accuracy: the prior probability of each cell's true class, summed
    prior = mission.model.variables["L"].table
    assert sc.accuracy[0] == pytest.approx(prior[result.world.truth("L")].sum())
    assert sc.accuracy[-1] == pytest.approx(result.log["final"]["accuracy"])
    # the entropy left: 100% before any reading, then 100 (H0 - gain) / H0
    h0 = result.log["initial_entropy"]
    assert sc.entropy_left[0] == pytest.approx(100.0)
    assert sc.entropy_left[-1] == pytest.approx(100.0 * (h0 - result.log["final"]["information_gain"]) / h0)
    # cells right: the argmax of each snapshot against the truth
    truth = result.world.truth("L")
    for k in (0, len(result.history) - 1):
        guess = result.history[k].reshape(mission.rows, mission.cols, -1).argmax(axis=2)
        assert sc.correct[k] == pytest.approx(100.0 * np.mean(guess == truth))


def test_footprint_corners_in_conventions_match_the_mars_mission(mission):
    # the conventions figure is drawn with the Mars camera and sub-grid by default
    assert mission.sensors["camera"].footprint == Footprint(50, 40, 10)
    assert mission.subgrid == 20


def test_a_mission_without_steps_still_draws(mission, tmp_path):
    from PIL import Image

    empty = run_mission(mission.with_budget(0), "fixed", seed=3)
    assert empty.log["steps"] == []
    for fn, name in ((pm.plot_truth, "t.png"), (pm.plot_belief, "b.png"), (pm.plot_metrics, "m.png"),
                     (pm.plot_errors, "e.png"), (pm.plot_sensors, "s.png")):
        fn(empty, mission, tmp_path / name)
        assert (tmp_path / name).read_bytes()[:8] == PNG
    pm.animate_belief(empty, mission, tmp_path / "e.gif")
    with Image.open(tmp_path / "e.gif") as im:
        assert im.n_frames == 1


def test_every_public_name_resolves():
    for name in pm.__all__:
        assert hasattr(pm, name), name
