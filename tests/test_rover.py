"""The rover: headings, motions and which actions are available (geoplan.rover)."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from geoplan.rover import HEADING_NAMES, STEPS, Action, Motion, Pose, action_mask, apply_motion

# The convention of docs and geoplan/rover.py, written out: x grows east, y grows south.
COMPASS = {"E": (1, 0), "NE": (1, -1), "N": (0, -1), "NW": (-1, -1), "W": (-1, 0), "SW": (-1, 1),
           "S": (0, 1), "SE": (1, 1)}
ORDER = ["E", "NE", "N", "NW", "W", "SW", "S", "SE"]  # counter-clockwise on a north-up map

# The Mars motion set (domains/mars/mission.yaml) and its sensors.
FORWARD = Motion("forward", 0, 1)
MOTIONS = [FORWARD, Motion("right90", -2), Motion("right45", -1), Motion("left45", 1), Motion("left90", 2)]
ACTIONS = [Action(m, s) for m in MOTIONS for s in ("camera", "uv")]
COSTS = {"camera": 1.0, "uv": 8.0}


def names(mask: np.ndarray) -> set[str]:
    return {a.name for a, ok in zip(ACTIONS, mask) if ok}


ALL = {a.name for a in ACTIONS}
NO_FORWARD = ALL - {"forward+camera", "forward+uv"}


def test_heading_table() -> None:
    assert list(HEADING_NAMES) == ORDER
    for h, name in enumerate(ORDER):
        assert STEPS[h] == COMPASS[name]
        # and from the angle: 45 h degrees counter-clockwise from east, y pointing down
        a = math.radians(45 * h)
        assert STEPS[h] == (round(math.cos(a) / max(abs(math.cos(a)), abs(math.sin(a)))),
                            round(-math.sin(a) / max(abs(math.cos(a)), abs(math.sin(a)))))


@pytest.mark.parametrize("heading", range(8))
def test_apply_motion(heading: int) -> None:
    for turn in range(-7, 8):
        for advance in (0, 1, 2):
            after = apply_motion(Pose(5, 5, heading), Motion("m", turn, advance))
            h = (heading + turn) % 8
            dx, dy = COMPASS[ORDER[h]]
            assert after == Pose(5 + advance * dx, 5 + advance * dy, h), (turn, advance)


def test_turn_then_advance() -> None:
    # facing east, "left45 then one step" goes north-east: x + 1, y - 1 (up on the map)
    assert apply_motion(Pose(2, 2, 0), Motion("diag", 1, 1)) == Pose(3, 1, 1)
    # facing south, a right turn of 90 degrees faces west
    assert apply_motion(Pose(2, 2, 6), Motion("r", -2, 1)) == Pose(1, 2, 4)
    # a full turn and back: eight left45 steps
    pose = Pose(2, 2, 3)
    for _ in range(8):
        pose = apply_motion(pose, Motion("l", 1))
    assert pose == Pose(2, 2, 3)


def test_pose_and_action_names() -> None:
    pose = Pose(3, 5, 2)
    assert pose.cell == (5, 3)  # (row, column)
    assert str(pose) == "(3, 5, N)"
    assert Action(FORWARD, "camera").name == "forward+camera"
    assert Action(Motion("stay"), None).name == "stay+none"


# -- availability at the borders -----------------------------------------------------------
ROWS, COLS = 4, 6


@pytest.mark.parametrize("pose", [
    Pose(0, 2, 4),            # western border facing west
    Pose(COLS - 1, 1, 0),     # eastern border facing east
    Pose(3, 0, 2),            # northern border facing north
    Pose(2, ROWS - 1, 6),     # southern border facing south
    Pose(0, 0, 3),            # north-west corner facing north-west
    Pose(0, 0, 1),            # north-west corner facing north-east
    Pose(0, 0, 5),            # north-west corner facing south-west
    Pose(COLS - 1, ROWS - 1, 7),  # south-east corner facing south-east
    Pose(COLS - 1, 0, 1),     # north-east corner facing north-east
    Pose(0, ROWS - 1, 5),     # south-west corner facing south-west
    Pose(2, 0, 3),            # northern border facing north-west
    Pose(COLS - 1, 2, 7),     # eastern border facing south-east
])
def test_forward_off_the_grid_is_unavailable(pose: Pose) -> None:
    mask = action_mask(pose, ACTIONS, ROWS, COLS, 100.0, COSTS)
    assert mask.shape == (len(ACTIONS),) and mask.dtype == bool
    assert names(mask) == NO_FORWARD  # every rotation stays available


@pytest.mark.parametrize("pose", [
    Pose(0, 0, 0), Pose(0, 0, 6), Pose(0, 0, 7),      # from the corner into the grid
    Pose(COLS - 1, ROWS - 1, 3), Pose(COLS - 1, ROWS - 1, 4),
    Pose(0, 2, 0), Pose(0, 2, 1), Pose(0, 2, 7),      # from the western border, eastwards
    Pose(2, 2, 5),                                    # inside
])
def test_forward_into_the_grid_is_available(pose: Pose) -> None:
    assert names(action_mask(pose, ACTIONS, ROWS, COLS, 100.0, COSTS)) == ALL


def test_border_for_every_heading_on_a_single_cell() -> None:
    for h in range(8):
        assert names(action_mask(Pose(0, 0, h), ACTIONS, 1, 1, 100.0, COSTS)) == NO_FORWARD


# -- obstacles -----------------------------------------------------------------------------
def obstacles_at(*cells: tuple[int, int]) -> np.ndarray:
    grid = np.zeros((ROWS, COLS), dtype=bool)
    for x, y in cells:
        grid[y, x] = True
    return grid


def test_forward_into_an_obstacle_is_unavailable() -> None:
    obst = obstacles_at((3, 2))
    assert names(action_mask(Pose(2, 2, 0), ACTIONS, ROWS, COLS, 100.0, COSTS, obst)) == NO_FORWARD
    # the obstacle is at x = 3, y = 2: from (3, 1) facing south it is ahead too
    assert names(action_mask(Pose(3, 1, 6), ACTIONS, ROWS, COLS, 100.0, COSTS, obst)) == NO_FORWARD
    # but not when facing away from it
    assert names(action_mask(Pose(2, 2, 4), ACTIONS, ROWS, COLS, 100.0, COSTS, obst)) == ALL


def test_diagonal_move_into_an_obstacle() -> None:
    obst = obstacles_at((3, 2))
    # from (2, 3) north-east is (3, 2): blocked; south-east of (2, 1) is (3, 2): blocked
    assert names(action_mask(Pose(2, 3, 1), ACTIONS, ROWS, COLS, 100.0, COSTS, obst)) == NO_FORWARD
    assert names(action_mask(Pose(2, 1, 7), ACTIONS, ROWS, COLS, 100.0, COSTS, obst)) == NO_FORWARD
    # a diagonal that only passes the obstacle's corner is free: (2, 2) -> (3, 3)
    assert names(action_mask(Pose(2, 2, 7), ACTIONS, ROWS, COLS, 100.0, COSTS, obst)) == ALL


def test_every_cell_of_a_long_move_must_be_free() -> None:
    jump = [Action(Motion("jump", 0, 2), "camera")]
    free = action_mask(Pose(0, 1, 0), jump, ROWS, COLS, 100.0, COSTS, obstacles_at((3, 1)))
    blocked = action_mask(Pose(0, 1, 0), jump, ROWS, COLS, 100.0, COSTS, obstacles_at((1, 1)))
    assert free.tolist() == [True] and blocked.tolist() == [False]
    # two cells east of x = 4 is off a 6-column grid
    assert action_mask(Pose(4, 1, 0), jump, ROWS, COLS, 100.0, COSTS).tolist() == [False]


def test_turn_then_diagonal_advance_is_checked_on_the_new_heading() -> None:
    diag = [Action(Motion("left45-go", 1, 1), "camera")]
    # facing east at the northern border, left45 then forward goes north-east: off the grid
    assert action_mask(Pose(2, 0, 0), diag, ROWS, COLS, 100.0, COSTS).tolist() == [False]
    # facing south it goes south-east: fine
    assert action_mask(Pose(2, 0, 6), diag, ROWS, COLS, 100.0, COSTS).tolist() == [True]


# -- the budget ----------------------------------------------------------------------------
def test_unaffordable_sensor_is_masked() -> None:
    pose = Pose(2, 2, 0)
    cams = {a.name for a in ACTIONS if a.sensor == "camera"}
    assert names(action_mask(pose, ACTIONS, ROWS, COLS, 5.0, COSTS)) == cams
    assert names(action_mask(pose, ACTIONS, ROWS, COLS, 8.0, COSTS)) == ALL   # exactly affordable
    assert names(action_mask(pose, ACTIONS, ROWS, COLS, 7.999, COSTS)) == cams
    assert names(action_mask(pose, ACTIONS, ROWS, COLS, 0.5, COSTS)) == set()
    assert names(action_mask(pose, ACTIONS, ROWS, COLS, 0.0, COSTS)) == set()


def test_budget_and_border_combine() -> None:
    mask = action_mask(Pose(0, 0, 4), ACTIONS, ROWS, COLS, 5.0, COSTS)
    assert names(mask) == {a.name for a in ACTIONS if a.sensor == "camera" and a.motion is not FORWARD}


def test_a_move_without_reading_costs_nothing() -> None:
    acts = [Action(FORWARD, None), Action(Motion("stay"), None)]
    assert action_mask(Pose(2, 2, 0), acts, ROWS, COLS, 0.0, COSTS).tolist() == [True, True]
    assert action_mask(Pose(COLS - 1, 2, 0), acts, ROWS, COLS, 0.0, COSTS).tolist() == [False, True]


def test_mars_action_set(mars_pack: Path) -> None:
    from geoplan.mission import load_mission

    mission = load_mission(mars_pack)
    # docs/model.md section 9: forward and four rotations, each with one of two sensors: 10 actions
    assert [a.name for a in mission.actions] == [a.name for a in ACTIONS]
    assert [a.motion for a in mission.actions] == [a.motion for a in ACTIONS]
    assert mission.costs == COSTS
    mask = action_mask(Pose(0, 0, 4), mission.actions, mission.rows, mission.cols, 5.0, mission.costs)
    assert names(mask) == {"right90+camera", "right45+camera", "left45+camera", "left90+camera"}
