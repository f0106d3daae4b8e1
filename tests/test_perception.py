"""Rock perception (geoplan.perception): the perception file and its errors, the renderer's
determinism, segmentation and feature scores against rendered truth (floors measured on
seeds 2000-2007, not the acceptance seeds), bad images, the camera geometry, readings with
re-sightings, the UV reading, the CLI and a mission with the rendering camera.

Small images throughout: the Mars pack's perception file with its camera scaled to the
small test mission's (300 x 240 pixels over 25 x 20 sub-cells).
"""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

pytest.importorskip("skimage")

from geoplan.footprint import Footprint, inside_footprint  # noqa: E402
from geoplan.mission import load_mission  # noqa: E402
from geoplan.perception import (Perception, PerceptionConfig, camera_observation, check_image,  # noqa: E402
                                load_perception, perception_schema, pixel_to_subcell, render_ground, render_observer,
                                render_scene, render_uv, render_view, score_scene, subcell_to_pixel, summarise,
                                uv_category)
from geoplan.rover import Pose  # noqa: E402
from geoplan.sensors import RoverMap, SensorSpec, assimilate  # noqa: E402
from geoplan.simulate import run_mission  # noqa: E402
from geoplan.world import generate_world  # noqa: E402
from knowledge import KnowledgeModel, load  # noqa: E402
from knowledge.errors import KnowledgeError, PerceptionError  # noqa: E402
from knowledge.inference import Belief  # noqa: E402

from missions import small_text  # noqa: E402

REPO = Path(__file__).resolve().parent.parent


def small_perception_text(mars_pack: Path) -> str:
    text = (mars_pack / "perception.yaml").read_text(encoding="utf-8")
    for old, new in (("image: {width: 600, height: 480}", "image: {width: 300, height: 240}"),
                     ("footprint: {along: 50, across: 40, offset: 10}", "footprint: {along: 25, across: 20, offset: 5}"),
                     ("rocks: [4, 14]", "rocks: [2, 6]")):
        assert old in text, old
        text = text.replace(old, new)
    return text


@pytest.fixture(scope="module")
def model(mars_pack: Path) -> KnowledgeModel:
    return load(mars_pack / "knowledge.yaml")


@pytest.fixture(scope="module")
def small_dir(mars_pack: Path, tmp_path_factory: pytest.TempPathFactory) -> Path:
    d = tmp_path_factory.mktemp("percep")
    (d / "perception.yaml").write_text(small_perception_text(mars_pack), encoding="utf-8")
    (d / "mission.yaml").write_text(small_text(mars_pack, budget=4), encoding="utf-8")
    return d


@pytest.fixture(scope="module")
def config(small_dir: Path, model: KnowledgeModel) -> PerceptionConfig:
    return load_perception(small_dir / "perception.yaml", model)


@pytest.fixture(scope="module")
def perception(config: PerceptionConfig) -> Perception:
    return Perception(config)


# -- the perception file ----------------------------------------------------------------
def test_the_mars_pack_file_loads_against_its_knowledge(mars_pack: Path, model: KnowledgeModel) -> None:
    import jsonschema

    jsonschema.Draft202012Validator.check_schema(perception_schema())
    cfg = load_perception(mars_pack, model)
    assert (cfg.camera.width, cfg.camera.height) == (600, 480)
    assert cfg.size.states == model.variables["F_size"].states
    assert cfg.size.readings == ("Z_size",) and cfg.uv is not None and cfg.uv.readings == ("U",)
    assert len(cfg.scene.radius) == 3 and cfg.scene.radius[0][1] < cfg.scene.radius[2][0]


@pytest.mark.parametrize("old, new, expected", [
    ("superpixel_size: 9 ", "superpixel_size: big ", r"perception.yaml:\d+:\d+: error: segmentation.superpixel_size"),
    ("compactness: 12 ", "compactnes: 12 ", r"unknown key 'compactnes' in segmentation"),
    ("cuts: [3.2, 8.9]", "cuts: [3.2]", r":\d+:\d+: error: features.size.cuts has 1 cut point\(s\), but 'F_size' has 3"),
    ("cuts: [0.75, 1.12]", "cuts: [1.12, 0.75]", r"features.colour.cuts .* is not increasing"),
    ("variable: F_size,", "variable: F_sizes,", r"names 'F_sizes', which the knowledge file lacks"),
    ("image: {width: 300,", "image: {width: 320,", r"camera.image.width is 320 pixels, but the footprint covers 25"),
    ("    medium: [1.15, 1.5]", "    medium: [1.5, 1.15]", r"scene.radius.medium is \[1.5, 1.15\]: low above high"),
    ("    large: [1.85, 2.3]", "    huge: [1.85, 2.3]", r"scene.radius names the state 'huge'"),
])
def test_a_bad_perception_file_names_line_column_and_key(small_dir: Path, model: KnowledgeModel, tmp_path: Path,
                                                         old: str, new: str, expected: str) -> None:
    text = (small_dir / "perception.yaml").read_text(encoding="utf-8")
    assert old in text
    bad = tmp_path / "perception.yaml"
    bad.write_text(text.replace(old, new, 1), encoding="utf-8")
    with pytest.raises(KnowledgeError, match=expected) as info:
        load_perception(bad, model)
    import re

    d = next(d for d in info.value.diagnostics if re.search(expected, str(d)))
    assert d.line > 0 and d.column > 0 and str(bad) == d.path
    assert new.strip() in bad.read_text().splitlines()[d.line - 1]  # the line of the mistake


# -- renderer and pipeline determinism ---------------------------------------------------
def test_scenes_are_deterministic_under_a_seed(config: PerceptionConfig) -> None:
    a, b = render_scene(config, np.random.default_rng(5)), render_scene(config, np.random.default_rng(5))
    c = render_scene(config, np.random.default_rng(6))
    assert np.array_equal(a.image, b.image) and np.array_equal(a.labels, b.labels)
    assert not np.array_equal(a.image, c.image)
    assert a.image.shape == (240, 300, 3) and a.image.dtype == np.uint8
    lo, hi = config.scene.rocks
    assert lo <= len(a.rocks) <= hi and a.labels.max() == len(a.rocks)


def test_the_pipeline_is_deterministic_in_another_process(config: PerceptionConfig, perception: Perception,
                                                          small_dir: Path) -> None:
    image = render_scene(config, np.random.default_rng(9)).image
    r1, rocks1 = perception.perceive(image)
    r2, rocks2 = Perception(config).perceive(image)
    assert np.array_equal(r1.rocks, r2.rocks) and rocks1 == rocks2
    code = (f"import numpy as np; from knowledge import load; from geoplan.perception import *; "
            f"m = load({str(REPO / 'domains/mars/knowledge.yaml')!r}); "
            f"c = load_perception({str(small_dir / 'perception.yaml')!r}, m); "
            f"r, rocks = Perception(c).perceive(render_scene(c, np.random.default_rng(9)).image); "
            f"print([(round(x.centroid[0], 9), round(x.centroid[1], 9), x.categories) for x in rocks])")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout.strip()
    assert out == str([(round(x.centroid[0], 9), round(x.centroid[1], 9), x.categories) for x in rocks1])


# -- scores against rendered truth -------------------------------------------------------
def test_segmentation_and_features_meet_their_floors(config: PerceptionConfig, perception: Perception) -> None:
    scores = []
    for seed in range(2000, 2008):
        scene = render_scene(config, np.random.default_rng(seed))
        result, rocks = perception.perceive(scene.image)
        scores.append(score_scene(scene, result, rocks, config))
    s = summarise(scores)
    # floors measured on these seeds (IoU 0.95, recall and precision 1.0, features 0.93), with a margin
    assert s["iou"] >= 0.92
    assert s["recall"] >= 0.95 and s["precision"] >= 0.95
    assert s["feature_accuracy"] >= 0.88
    assert s["accuracy_size"] >= 0.9 and s["accuracy_colour"] >= 0.9


def test_bare_ground_holds_no_rock(config: PerceptionConfig, perception: Perception) -> None:
    result, rocks = perception.perceive(render_ground(config, np.random.default_rng(77)))
    assert rocks == [] and result.n_rocks == 0


def test_the_uv_reading_finds_each_state(config: PerceptionConfig) -> None:
    assert config.uv is not None
    for state in range(len(config.uv.states)):
        for seed in range(3):
            assert uv_category(render_uv(config, state, np.random.default_rng(seed)), config) == state


# -- bad images --------------------------------------------------------------------------
@pytest.mark.parametrize("image, expected", [
    (np.zeros((10, 10, 3), dtype=np.uint8), "the image is 10x10 pixels, the camera's is 300x240"),
    (np.zeros((240, 300, 3), dtype=np.int32), "unsupported pixel type int32"),
    (np.zeros((240, 300, 3), dtype=bool), "unsupported pixel type bool"),
    (np.zeros((0, 0, 3), dtype=np.uint8), "the image is empty"),
    (np.zeros((240, 300)), r"expected an RGB image of shape \(height, width, 3\)"),
    ("not an image", "not an image \\(found a str\\)"),
    (np.full((240, 300, 3), np.nan), "NaN or infinite"),
    (np.full((240, 300, 3), 2.0), r"a float image must lie in \[0, 1\]"),
])
def test_a_bad_image_gets_a_clear_error(perception: Perception, image: object, expected: str) -> None:
    with pytest.raises(PerceptionError, match=expected):
        perception.perceive(image)


def test_float_and_uint16_images_read_like_uint8(config: PerceptionConfig) -> None:
    img = render_scene(config, np.random.default_rng(3)).image
    assert np.allclose(check_image(img.astype(np.float64) / 255.0), check_image(img))
    assert np.allclose(check_image(img.astype(np.uint16) * 257), check_image(img))


# -- camera geometry and readings --------------------------------------------------------
@pytest.mark.parametrize("heading", range(8))
def test_pixels_and_subcells_map_both_ways_inside_the_footprint(config: PerceptionConfig, heading: int) -> None:
    pose = Pose(5, 6, heading)
    rng = np.random.default_rng(heading)
    rows, cols = rng.uniform(0, 239, 50), rng.uniform(0, 299, 50)
    pts = pixel_to_subcell(rows, cols, pose, config, 10)
    back = subcell_to_pixel(pts, pose, config, 10)
    assert np.allclose(back, np.stack([rows, cols], axis=1))
    cam = config.camera
    fp = Footprint(cam.along, cam.across, cam.offset)
    assert inside_footprint(pose, fp, 10, np.floor(pts).astype(np.int64)).mean() > 0.9


def test_readings_place_rocks_at_their_subcells_and_resightings_are_not_new(
        config: PerceptionConfig, perception: Perception, small_dir: Path, model: KnowledgeModel) -> None:
    mission = load_mission(small_dir / "mission.yaml")
    world = generate_world(model, mission.rows, mission.cols, mission.subgrid, np.random.default_rng(4),
                           mission.regions)
    spec = mission.sensors["camera"]
    table = world.instances["rock"]
    found = 0
    for pose in (Pose(3, 3, 0), Pose(6, 6, 2), Pose(4, 8, 7)):
        rmap = RoverMap(mission.rows, mission.cols, mission.subgrid)
        belief = Belief(model, mission.rows, mission.cols, capacity=256)
        obs = camera_observation(perception, render_view(world, pose, config, np.random.default_rng(1)).image,
                                 spec, pose, rmap)
        for inst in obs.instances:  # each reading lies within one sub-cell of a true rock
            sx, sy = inst.pos
            window = table.at[max(sy - 1, 0):sy + 2, max(sx - 1, 0):sx + 2]
            assert (window >= 0).any(), f"no rock near {inst.pos}"
            assert set(inst.values) == {"Z_circularity", "Z_size", "Z_colour"}
        found += len(obs.instances)
        assimilate(belief, rmap, obs)
        known = dict(rmap.known)
        again = camera_observation(perception, render_view(world, pose, config, np.random.default_rng(2)).image,
                                   spec, pose, rmap)
        assert {i.pos for i in again.instances} <= set(p[1:] for p in known)
        assimilate(belief, rmap, again)
        assert rmap.known == known  # nothing new: the same rocks seen again
    assert found >= 5


def test_a_mission_with_the_rendering_camera_runs(small_dir: Path, config: PerceptionConfig,
                                                  perception: Perception) -> None:
    mission = load_mission(small_dir / "mission.yaml")
    result = run_mission(mission, "fixed", seed=2, observe=render_observer(perception))
    f = result.log["final"]
    assert f["steps"] >= 3 and f["information_gain"] > 0 and f["instances_seen"] > 0
    again = run_mission(mission, "fixed", seed=2, observe=render_observer(Perception(config)))
    assert again.log == result.log


def test_the_rendering_camera_refuses_another_footprint(small_dir: Path, perception: Perception) -> None:
    mission = load_mission(small_dir / "mission.yaml")
    spec = mission.sensors["camera"]
    other = SensorSpec(spec.name, spec.reads, spec.kind, spec.cost, Footprint(30, 20, 5))
    world = generate_world(mission.model, mission.rows, mission.cols, mission.subgrid, np.random.default_rng(0),
                           mission.regions)
    with pytest.raises(PerceptionError, match="make camera.footprint equal the mission's footprint"):
        render_observer(perception)(world, other, Pose(2, 2, 0), RoverMap(12, 12, 10), np.random.default_rng(0))


# -- command line ------------------------------------------------------------------------
def test_cli_perceive_prints_rocks_and_writes_an_overlay(config: PerceptionConfig, small_dir: Path,
                                                         tmp_path: Path, capsys: pytest.CaptureFixture) -> None:
    from skimage.io import imread, imsave

    from geoplan.cli import main

    (tmp_path / "knowledge.yaml").write_text((REPO / "domains/mars/knowledge.yaml").read_text())
    (tmp_path / "perception.yaml").write_text((small_dir / "perception.yaml").read_text())
    scene = render_scene(config, np.random.default_rng(11))
    imsave(tmp_path / "scene.png", scene.image, check_contrast=False)
    assert main(["perceive", str(tmp_path / "scene.png"), "--domain", str(tmp_path), "-o",
                 str(tmp_path / "overlay.png")]) == 0
    out = capsys.readouterr().out
    assert f"{len(scene.rocks)} rock(s)" in out and "F_size=" in out
    assert imread(tmp_path / "overlay.png").shape == (240, 300, 3)
    (tmp_path / "bad.png").write_text("not a png")
    assert main(["perceive", str(tmp_path / "bad.png"), "--domain", str(tmp_path)]) == 1
    assert "not an image file" in capsys.readouterr().err


def test_a_detection_within_one_subcell_of_a_known_rock_is_that_rock(
        config: PerceptionConfig, perception: Perception, small_dir: Path, model: KnowledgeModel) -> None:
    mission = load_mission(small_dir / "mission.yaml")
    world = generate_world(model, mission.rows, mission.cols, mission.subgrid, np.random.default_rng(4),
                           mission.regions)
    spec, pose = mission.sensors["camera"], Pose(3, 3, 0)
    image = render_view(world, pose, config, np.random.default_rng(1)).image
    first = camera_observation(perception, image, spec, pose, RoverMap(mission.rows, mission.cols, mission.subgrid))
    assert len(first.instances) >= 2
    # the map knows each rock one sub-cell to the east of where this image places it
    rmap = RoverMap(mission.rows, mission.cols, mission.subgrid)
    belief = Belief(model, mission.rows, mission.cols, capacity=64)
    shifted = {(i.pos[0] + 1, i.pos[1]) for i in first.instances}
    for x, y in shifted:
        rmap.recognise(belief, "rock", (x, y), (y // mission.subgrid, x // mission.subgrid))
    again = camera_observation(perception, image, spec, pose, rmap)
    assert {i.pos for i in again.instances} == shifted
    # far from every known rock, in ground searched before: not a new rock either
    rmap2 = RoverMap(mission.rows, mission.cols, mission.subgrid)
    assert first.covered is not None
    rmap2.mark_searched(first.covered)
    assert camera_observation(perception, image, spec, pose, rmap2).instances == []


def test_cli_simulate_with_the_rendering_camera(small_dir: Path, tmp_path: Path,
                                                capsys: pytest.CaptureFixture) -> None:
    import json

    from geoplan.cli import main

    assert main(["simulate", str(small_dir / "mission.yaml"), "--planner", "fixed", "--budget", "2", "--seed", "1",
                 "--camera", "render", "-q", "-o", str(tmp_path / "out")]) == 0
    log = json.loads((tmp_path / "out" / "mission.json").read_text())
    assert log["final"]["budget_spent"] == 2 and log["final"]["instances_seen"] > 0
    assert "information gain" in capsys.readouterr().out
