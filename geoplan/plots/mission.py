"""Figures of a simulated mission: the true world, the final belief, the scores, a GIF.

``geoplan simulate`` writes them through :func:`geoplan.report.write_mission_outputs`:

- :func:`plot_truth`: the true target map beside the map of instances (rocks) coloured by
  their true class (the paper's Fig. 4);
- :func:`plot_belief`: the final belief of each target (colour = most probable class, with
  an opacity floor) beside its certainty, the rover's path, the outline of the explored
  cells, the last footprint and the local readings;
- :func:`plot_errors`: where the most probable class is wrong, and the confusion counts;
- :func:`plot_metrics`: information gain, entropy left, the paper's accuracy and the share of
  cells right against the budget spent;
- :func:`plot_sensors`: readings per sensor and the share of the budget each took;
- :func:`animate_belief`: a GIF of the belief evolving step by step.

:func:`plot_conventions` draws the axes, headings and footprint conventions of
``docs/mission.md``.

This module is the front door: every name is defined in one of

- :mod:`geoplan.plots.mission_data`: what the figures show, computed by plain functions from
  the mission's log, path and belief so that it can be checked without drawing
  (:func:`entropy_alpha`, :func:`belief_rgba`, :func:`camera_footprints`,
  :func:`local_readings`, :func:`frame_indices`, :func:`score_curves`, ...);
- :mod:`geoplan.plots.mission_draw`: the style and the marks the figures share, and
  :func:`label_offsets` (where the labels of local readings go);
- :mod:`geoplan.plots.mission_maps`: the truth, belief and errors figures and the GIF;
- :mod:`geoplan.plots.mission_scores`: the metrics and sensors figures;
- :mod:`geoplan.plots.conventions`: the conventions figure of the docs.

Every map is drawn in cell coordinates: cell ``(x, y)`` covers ``[x, x + 1] x [y, y + 1]``, x
grows east (right) and y grows south (down, as in an image).  Sub-cell positions are divided
by the sub-grid size.  matplotlib is imported only inside the functions that draw, and never
through ``pyplot``: nothing global is changed.
"""

from __future__ import annotations

from .conventions import conventions_figure, plot_conventions
from .mission_data import (ALPHA_FLOOR, INSTANCE_PALETTE, MAX_FRAMES, PALETTE, CameraView, LocalReading,
                           ScoreCurves, SensorUsage, belief_rgba, camera_footprints, class_boundaries, class_colours,
                           confusion, correct_percent, covered_cells, entropy_alpha, error_map, explored_window,
                           frame_indices, heading_vectors, instance_class, local_readings, mask_outline,
                           score_curves, sensor_usage, target_names)
from .mission_draw import ERROR_GID, EXPLORED_GID, FOOTPRINT_GID, label_offsets
from .mission_maps import (animate_belief, belief_figure, errors_figure, plot_belief, plot_errors, plot_truth,
                           truth_figure)
from .mission_scores import metrics_figure, plot_metrics, plot_sensors, sensors_figure

__all__ = [
    # figures
    "plot_truth", "plot_belief", "plot_errors", "plot_metrics", "plot_sensors", "animate_belief",
    "plot_conventions", "truth_figure", "belief_figure", "errors_figure", "metrics_figure", "sensors_figure",
    "conventions_figure",
    # geometry and data behind them
    "PALETTE", "INSTANCE_PALETTE", "MAX_FRAMES", "FOOTPRINT_GID", "EXPLORED_GID", "ERROR_GID", "ALPHA_FLOOR",
    "class_colours", "entropy_alpha", "belief_rgba", "instance_class", "camera_footprints", "local_readings",
    "frame_indices", "score_curves", "heading_vectors", "label_offsets", "class_boundaries", "target_names",
    "error_map", "correct_percent", "confusion", "covered_cells", "mask_outline", "explored_window",
    "sensor_usage", "CameraView", "LocalReading", "ScoreCurves", "SensorUsage",
]
