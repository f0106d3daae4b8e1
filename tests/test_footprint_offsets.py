"""The footprints' sub-cells as the compiled rollouts read them (``_coverage.footprint_offsets``):
a footprint's sub-cells at each heading, computed once from cell (0, 0) and shifted to the
rover's cell, are exactly :func:`geoplan.footprint.footprint_subcells` of that pose -- the same
sub-cells in the same order (rows from the top, each from the left), clipped to the grid --
for every heading, cells in the middle and at the edges of the grid, and footprints with
fractional sizes and negative offsets.  The centre flag marks each cell's (sub // 2, sub // 2)."""

from __future__ import annotations

import numpy as np
import pytest

from geoplan.footprint import Footprint, footprint_subcells
from geoplan.planners._coverage import OFF_CX, OFF_CY, OFF_MID, OFF_SX, OFF_SY, footprint_offsets
from geoplan.rover import Pose

FOOTPRINTS = [(50.0, 40.0, 0.0), (25.0, 20.0, 5.0), (3.0, 3.0, -1.5), (7.5, 2.25, 0.75), (1.0, 1.0, 0.0),
              (10.0, 30.0, -12.0)]


def shifted(offs: np.ndarray, n: int, pose: Pose, sub: int, rows: int, cols: int) -> np.ndarray:
    rows_ = offs[:n]
    gx, gy = pose.x + rows_[:, OFF_CX], pose.y + rows_[:, OFF_CY]
    keep = (gx >= 0) & (gy >= 0) & (gx < cols) & (gy < rows)
    return np.stack([pose.x * sub + rows_[keep, OFF_SX], pose.y * sub + rows_[keep, OFF_SY]], axis=1)


@pytest.mark.parametrize("sub", [1, 4, 5, 10, 20])
def test_offsets_shifted_to_a_pose_are_the_footprints_sub_cells(sub: int) -> None:
    rows, cols = 7, 9
    fp = np.array(FOOTPRINTS + [(0.0, 0.0, 0.0)])  # the last row: not a footprint sensor
    offs, counts = footprint_offsets(fp, sub)
    assert counts[-1].sum() == 0
    assert not offs.flags.writeable and footprint_offsets(fp, sub)[0] is offs  # computed once
    rng = np.random.default_rng(sub)
    poses = [(0, 0), (cols - 1, rows - 1), (cols // 2, rows // 2), (0, rows - 1)] + [
        (int(rng.integers(cols)), int(rng.integers(rows))) for _ in range(4)]
    checked = 0
    for s, (along, across, off) in enumerate(FOOTPRINTS):
        for h in range(8):
            n = counts[s, h]
            rel = offs[s, h, :n]
            assert np.array_equal(rel[:, OFF_CX], rel[:, OFF_SX] // sub)
            assert np.array_equal(rel[:, OFF_CY], rel[:, OFF_SY] // sub)
            mid = (rel[:, OFF_SX] % sub == sub // 2) & (rel[:, OFF_SY] % sub == sub // 2)
            assert np.array_equal(rel[:, OFF_MID] == 1, mid)
            for x, y in poses:
                pose = Pose(x, y, h)
                want = footprint_subcells(pose, Footprint(along, across, off), sub, rows, cols)
                got = shifted(offs[s, h], n, pose, sub, rows, cols)
                assert got.tolist() == want.tolist(), (sub, (along, across, off), (x, y, h))
                checked += len(want)
    assert checked > 0
