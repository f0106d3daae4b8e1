"""Rock perception (paper Section VI-C): camera images to discrete evidence.

Needs scikit-image (``pip install geoplan[perception]``).  The pieces:

- :mod:`.config` the perception file of a domain pack (camera, thresholds, cut points,
  scene ranges) and its schema;
- :mod:`.segment` SLIC superpixels compared with a bare-ground image: ground, rock, shadow;
- :mod:`.features` circularity, size, colour and the UV blue-to-red ratio, discretised;
- :mod:`.evidence` readings for the belief, with re-sightings recognised;
- :mod:`.render` synthetic scenes with known truth;
- :mod:`.metrics` scores of segmentation and features against that truth.
"""

from .config import (Camera, FeatureCuts, PerceptionConfig, SceneRanges, Segmentation, load_perception,
                     perception_schema, resolve_perception_path)
from .evidence import (Perception, camera_observation, pixel_to_subcell, read_image, render_observer, render_view,
                       subcell_to_pixel, uv_observation)
from .features import RockFeatures, measure_rocks, uv_category, uv_ratio
from .metrics import SceneScore, score_scene, summarise
from .render import RockTruth, Scene, render_ground, render_scene, render_uv
from .segment import GROUND, ROCK, SHADOW, RockSegmenter, SegmentationResult, check_image

__all__ = [
    # configuration
    "Camera", "FeatureCuts", "PerceptionConfig", "SceneRanges", "Segmentation", "load_perception",
    "perception_schema", "resolve_perception_path",
    # pipeline
    "Perception", "RockSegmenter", "SegmentationResult", "check_image", "GROUND", "ROCK", "SHADOW",
    "RockFeatures", "measure_rocks", "uv_category", "uv_ratio", "read_image",
    # evidence
    "camera_observation", "uv_observation", "pixel_to_subcell", "subcell_to_pixel", "render_view",
    "render_observer",
    # synthetic scenes and scores
    "RockTruth", "Scene", "render_ground", "render_scene", "render_uv", "SceneScore", "score_scene", "summarise",
]
