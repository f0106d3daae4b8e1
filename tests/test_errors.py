"""One error hierarchy: every refusal of the public API is a GeoplanError of its package's error
module, and stays the built-in exception callers caught before (ValueError, OSError)."""

from __future__ import annotations

import numpy as np
import pytest

import knowledge
from geoplan import errors
from geoplan.errors import GeoplanError, MissionError
from knowledge.errors import NodeNameError

HEAD = 'geoplan: 1\ndomain: {name: t, version: "1"}\n'


@pytest.mark.parametrize("name,builtin", [
    ("WriteError", OSError), ("PlannerError", ValueError), ("OptionError", ValueError), ("QueryError", ValueError),
    ("StateError", ValueError), ("MissionError", ValueError), ("NodeNameError", ValueError),
    ("KnowledgeError", ValueError), ("InferenceError", ValueError), ("PerceptionError", ValueError),
])
def test_every_error_is_a_geoplan_error_and_the_builtin_it_was(name: str, builtin: type) -> None:
    cls = getattr(errors, name)
    assert issubclass(cls, GeoplanError) and issubclass(cls, builtin)
    assert name in errors.__all__


def test_the_errors_are_importable_from_their_old_places() -> None:
    from geoplan.files import WriteError
    from geoplan.planners import OptionError as OptionError1, PlannerError
    from geoplan.planners.base import PlannerError as PlannerError2
    from geoplan.planners.options import OptionError
    from geoplan.query import QueryError
    from geoplan.state import StateError

    assert WriteError is errors.WriteError
    assert PlannerError is PlannerError2 is errors.PlannerError
    assert OptionError is OptionError1 is errors.OptionError
    assert QueryError is errors.QueryError
    assert StateError is errors.StateError


@pytest.mark.parametrize("bad", ["L[2,3", "1L", "L[a,b]", "L[2,3]@x", ""])
def test_a_bad_node_name_is_a_node_name_error(bad: str) -> None:
    with pytest.raises(NodeNameError, match="is not a node name"):
        knowledge.parse_node_name(bad)


def test_an_instance_name_needs_its_cell() -> None:
    with pytest.raises(NodeNameError, match="needs the cell"):
        knowledge.node_name("R", None, instance=0)


def test_a_bad_portable_name_is_a_node_name_error() -> None:
    from knowledge.interchange import tiled_name

    assert tiled_name("L__r2_c3") == "L[2,3]"
    with pytest.raises(NodeNameError, match="not the portable name"):
        tiled_name("L[2,3]")


def test_the_region_generator_refuses_a_target_with_two_parents() -> None:
    from geoplan.world import generate_world

    model = knowledge.loads(HEAD + """\
variables:
  A: {states: [a, b], prior: [0.5, 0.5]}
  B: {states: [a, b], prior: [0.5, 0.5]}
  L: {role: target, states: [x, y], parents: [A, B],
      cpt: {a: {a: [1, 0], b: [0, 1]}, b: {a: [0, 1], b: [1, 0]}}}
""")
    rng = np.random.default_rng(0)
    assert generate_world(model, 3, 3, 2, rng).cells["L"].shape == (3, 3)  # sampled through the network: fine
    with pytest.raises(MissionError, match="at most one parent, 'L' has 2"):
        generate_world(model, 3, 3, 2, rng, regions=(2, 2))


def test_map_trials_do_not_nest() -> None:
    from geoplan.sensors import RoverMap

    rmap = RoverMap(2, 2, 2)
    with rmap.trial():
        with pytest.raises(MissionError, match="map trials do not nest"):
            with rmap.trial():
                pass
    with rmap.trial():  # the failed attempt left the outer trial usable and closed
        pass
