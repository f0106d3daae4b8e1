"""The rover: poses, headings, motions and the actions they make with the sensors.

Conventions (drawn in docs/mission.md):

- A cell is ``(x, y)`` with x the column (growing east, to the right) and y the row
  (growing south, downwards, as in an image); the belief's arrays are indexed ``[y, x]``.
- A heading is an integer 0..7, 45 degrees apart, counter-clockwise from east as seen on the
  map (north up): 0 east, 1 north-east, 2 north, 3 north-west, 4 west, 5 south-west,
  6 south, 7 south-east.  Its unit step is :data:`STEPS` ``[h] = (dx, dy)``.
- A motion turns first (``turn`` in 45-degree steps, positive = to the left, i.e.
  counter-clockwise) and then advances ``advance`` cells along the new heading.  A diagonal
  advance moves one cell in x and one in y.
- An action is a motion followed by one sensor reading; it costs the motion's ``cost``
  (0 unless the mission file gives one) plus the sensor's.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

__all__ = ["STEPS", "HEADING_NAMES", "Pose", "Motion", "Action", "apply_motion", "action_mask"]

#: (dx, dy) of one step along each heading (y grows downwards).
STEPS: tuple[tuple[int, int], ...] = ((1, 0), (1, -1), (0, -1), (-1, -1), (-1, 0), (-1, 1), (0, 1), (1, 1))
HEADING_NAMES = ("E", "NE", "N", "NW", "W", "SW", "S", "SE")


# (alike in shape only to geoplan.testing.Finding: a frozen record of three fields and its text)
@dataclass(frozen=True)
class Pose:
    """Where the rover is: cell (x, y) and heading 0..7."""

    x: int
    y: int
    heading: int

    def __str__(self) -> str:
        return f"({self.x}, {self.y}, {HEADING_NAMES[self.heading]})"

    @property
    def cell(self) -> tuple[int, int]:
        """The cell as (row, column), the belief's indexing."""
        return (self.y, self.x)


@dataclass(frozen=True)
class Motion:
    """A named motion: turn by ``turn`` x 45 degrees (positive = left), then advance cells;
    ``cost`` is the budget it takes (travel; 0 by default)."""

    name: str
    turn: int = 0
    advance: int = 0
    cost: float = 0.0


@dataclass(frozen=True)
class Action:
    """A motion followed by a reading of ``sensor`` (None: no reading, no sensor cost)."""

    motion: Motion
    sensor: str | None

    @property
    def name(self) -> str:
        return f"{self.motion.name}+{self.sensor or 'none'}"


def apply_motion(pose: Pose, motion: Motion) -> Pose:
    """The pose after ``motion`` (no check of the grid or obstacles)."""
    h = (pose.heading + motion.turn) % 8
    dx, dy = STEPS[h]
    return Pose(pose.x + motion.advance * dx, pose.y + motion.advance * dy, h)


def _path_free(pose: Pose, motion: Motion, rows: int, cols: int, obstacles: np.ndarray | None) -> bool:
    h = (pose.heading + motion.turn) % 8
    dx, dy = STEPS[h]
    for k in range(1, motion.advance + 1):
        x, y = pose.x + k * dx, pose.y + k * dy
        if not (0 <= x < cols and 0 <= y < rows):
            return False
        if obstacles is not None and obstacles[y, x]:
            return False
    return True


def action_mask(pose: Pose, actions: list[Action], rows: int, cols: int, budget: float,
                costs: dict[str, float], obstacles: np.ndarray | None = None) -> np.ndarray:
    """Which actions are available: the motion stays on the grid and out of obstacles (every
    cell it passes), and the action (the motion's cost plus the reading's, ``costs`` by
    sensor) is affordable.

    Returns
    -------
    ndarray of bool, shape (len(actions),)
    """
    out = np.zeros(len(actions), dtype=bool)
    for i, a in enumerate(actions):
        cost = a.motion.cost + (costs.get(a.sensor, 0.0) if a.sensor else 0.0)
        out[i] = cost <= budget + 1e-12 and _path_free(pose, a.motion, rows, cols, obstacles)
    return out
