"""Sensors: readings from the ground truth, or sampled from the belief for planning.

The same code serves both: a sensor decides *what* a reading covers (the instances inside a
footprint, or the rover's own cell) and asks a *source* for the values — the world (readings
drawn through the sensor model from the true states) or the belief (readings drawn from the
belief's predictive, each folded in before the next is drawn, docs/model.md section 12).

The rover's map (:class:`RoverMap`) remembers which sub-cells it has searched and which
instance each sub-cell holds, so that a rock seen twice is recognised as the same rock.

The modules: :mod:`.spec` (a mission's sensor, its cell-coverage rule, the engine it needs),
:mod:`.rover_map`, :mod:`.observation` (readings and their JSON form), :mod:`.view` (what a
footprint covers), :mod:`.truth` (readings of the world) and :mod:`.belief` (readings folded
into the belief, or sampled from it).
"""

from __future__ import annotations

from .belief import assimilate, observe_belief
from .observation import InstanceReading, Observation, observation_from_json, observation_to_json
from .rover_map import RoverMap
from .spec import CELL_COVERAGE, SensorSpec, mission_engine, parse_cell_coverage
from .truth import observe_world
from .view import Coverage, coverage, read_cells

__all__ = ["SensorSpec", "mission_engine", "RoverMap", "Observation", "InstanceReading", "Coverage", "coverage",
           "observe_world", "observe_belief", "assimilate", "observation_to_json", "observation_from_json",
           "read_cells", "parse_cell_coverage", "CELL_COVERAGE"]
