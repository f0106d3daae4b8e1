"""The perception file of a domain pack: camera, thresholds, cut points, scene ranges.

A ``perception.yaml`` is checked against its JSON Schema (``perception.schema.json`` beside
this module) and then against the knowledge file (the variables it names exist, each has
one more state than its cut points, the scene ranges name those states).  Every problem is
reported as ``path:line:column: error: ...`` with a hint, all in one run.
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from functools import lru_cache
from pathlib import Path
from typing import Any

import numpy as np

from knowledge import KnowledgeModel
from knowledge._yaml import Node, read_yaml
from knowledge.errors import Diagnostics, KnowledgeError

__all__ = ["Camera", "Segmentation", "FeatureCuts", "SceneRanges", "PerceptionConfig", "load_perception",
           "perception_schema", "resolve_perception_path"]


@dataclass(frozen=True)
class Camera:
    """The camera: image size in pixels and the footprint (in sub-cells) the image covers."""

    width: int
    height: int
    pixels_per_subcell: float
    along: float
    across: float
    offset: float


@dataclass(frozen=True)
class Segmentation:
    """Thresholds of the segmentation (docs/perception.md explains each)."""

    superpixel_size: float
    compactness: float
    histogram_bins: int
    ground_below: float
    rock_above: float
    shadow_darker: float
    vote_neighbours: float
    texture_correlation: float
    min_rock_pixels: int
    outline_smoothing: float


@dataclass(frozen=True)
class FeatureCuts:
    """Cut points of one measured quantity into the states of ``variable``.

    ``readings`` are the knowledge file's reading variables that measure ``variable``;
    a measurement ``x`` falls in state ``searchsorted(cuts, x, side='right')``.
    """

    variable: str
    states: tuple[str, ...]
    cuts: tuple[float, ...]
    readings: tuple[str, ...]

    def category(self, x: float) -> int:
        """The state index of measurement ``x``.

        >>> FeatureCuts("F", ("a", "b", "c"), (1.0, 2.0), ()).category(1.5)
        1
        """
        return int(np.searchsorted(np.asarray(self.cuts), x, side="right"))


@dataclass(frozen=True)
class SceneRanges:
    """Parameter ranges of the synthetic scene renderer, each ``(low, high)``; by-state
    ranges are tuples in the order of the knowledge file's states."""

    rocks: tuple[int, int]
    radius: tuple[tuple[float, float], ...]
    vertices: tuple[tuple[int, int], ...]
    lightness: tuple[tuple[float, float], ...]
    ground_rgb: tuple[float, float, float]
    rock_rgb: tuple[float, float, float]
    ground_texture: float
    shadow_length: tuple[float, float]
    shadow_darkening: tuple[float, float]
    lighting_gradient: tuple[float, float]
    noise: tuple[float, float]
    uv_ground_rgb: tuple[float, float, float]
    uv_powder_rgb: tuple[float, float, float]
    uv_patches: tuple[tuple[float, float], ...] | None


@dataclass(frozen=True)
class PerceptionConfig:
    """A validated perception file."""

    plate: str
    camera: Camera
    segmentation: Segmentation
    circularity: FeatureCuts
    size: FeatureCuts
    colour: FeatureCuts
    uv: FeatureCuts | None
    scene: SceneRanges
    source: str = ""

    @property
    def features(self) -> dict[str, FeatureCuts]:
        """The three rock features by name."""
        return {"circularity": self.circularity, "size": self.size, "colour": self.colour}


def _schema_file() -> Path:
    return Path(__file__).with_name("perception.schema.json")


@lru_cache(maxsize=1)
def perception_schema() -> dict[str, Any]:
    """The JSON Schema of perception files (draft 2020-12)."""
    data: dict[str, Any] = json.loads(_schema_file().read_text(encoding="utf-8"))
    return data


def resolve_perception_path(path: str | Path) -> Path:
    """A perception file, or the ``perception.yaml`` of a domain-pack folder or built-in pack name."""
    p = Path(path)
    if not p.exists() and isinstance(path, str) and "/" not in path and "." not in path:
        from geoplan.sources import resolve_source

        p = resolve_source(path)
    if p.is_dir():
        if (p / "perception.yaml").is_file():
            return p / "perception.yaml"
        raise KnowledgeError("the folder holds no perception.yaml", str(p))
    if not p.is_file():
        raise KnowledgeError("no such perception file", str(p))
    return p


def _node_at(root: Node, path: list[Any]) -> Node:
    node = root
    for key in path:
        child = None
        if isinstance(node.value, dict) and isinstance(key, str):
            child = node.value.get(key)
        elif isinstance(node.value, list) and isinstance(key, int) and key < len(node.value):
            child = node.value[key]
        if child is None:
            break
        node = child
    return node


def _where(path: list[Any]) -> str:
    return ".".join(str(k) for k in path) or "the file"


def _schema_errors(root: Node, d: Diagnostics) -> None:
    import jsonschema

    validator = jsonschema.Draft202012Validator(perception_schema())
    for err in sorted(validator.iter_errors(root.plain()), key=lambda e: list(map(str, e.absolute_path))):
        path = list(err.absolute_path)
        node = _node_at(root, path)
        key = str(path[-1]) if path else ""
        if err.validator == "additionalProperties" and isinstance(node.value, dict):
            allowed = list(err.schema.get("properties", {}))
            for k in node.value:
                if k not in allowed:
                    line, col = node.pos_of(k)
                    d.error(line, col, f"unknown key '{k}' in {_where(path)}",
                            f"allowed keys: {', '.join(allowed)}" if allowed else "remove it", key=k)
            continue
        if err.validator == "required":
            line, col = node.key_at or (node.line, node.column)
            d.error(line, col, f"{_where(path)}: {err.message}", "add the missing key (docs/perception.md lists them)",
                    key=key)
            continue
        d.error(node.line, node.column, f"{_where(path)}: {err.message} (found {node.shown})",
                str(err.schema.get("description", "see docs/perception.md")), key=key)


def _readings_of(model: KnowledgeModel, variable: str) -> tuple[str, ...]:
    return tuple(v.name for v in model.variables.values() if v.sensor and v.parents and v.parents[0] == variable)


def _cuts(root: Node, path: list[str], data: dict[str, Any], model: KnowledgeModel, d: Diagnostics,
          plate: str | None) -> FeatureCuts | None:
    node = _node_at(root, path)
    name, cuts = data["variable"], [float(c) for c in data["cuts"]]
    var = model.variables.get(name)
    vnode = node.get("variable") or node
    if var is None:
        d.error(vnode.line, vnode.column, f"{_where(path)}.variable names '{name}', which the knowledge file lacks",
                f"name one of: {', '.join(model.variables)}", key="variable")
        return None
    if plate is not None and var.plate != plate:
        d.error(vnode.line, vnode.column, f"'{name}' belongs to the plate '{var.plate}', expected '{plate}'",
                f"name a variable of the plate '{plate}'", key="variable")
    cnode = node.get("cuts") or node
    if len(cuts) != var.card - 1:
        d.error(cnode.line, cnode.column, f"{_where(path)}.cuts has {len(cuts)} cut point(s), but '{name}' has "
                f"{var.card} states", f"give {var.card - 1} increasing cut points", key="cuts")
    elif any(b <= a for a, b in zip(cuts, cuts[1:])):
        d.error(cnode.line, cnode.column, f"{_where(path)}.cuts {cuts} is not increasing",
                "sort the cut points in increasing order", key="cuts")
    readings = _readings_of(model, name)
    if not readings:
        d.error(vnode.line, vnode.column, f"no sensor of the knowledge file measures '{name}'",
                "name a variable that a reading measures", key="variable")
    return FeatureCuts(name, var.states, tuple(cuts), readings)


def _by_state(root: Node, path: list[str], data: dict[str, Any], states: tuple[str, ...] | None, d: Diagnostics,
              kind: type = float) -> tuple[Any, ...]:
    node = _node_at(root, path)
    if states is None:
        return tuple((kind(a), kind(b)) for a, b in data.values())
    for k in data:
        if k not in states:
            line, col = node.pos_of(k)
            d.error(line, col, f"{_where(path)} names the state '{k}', which is not one of {', '.join(states)}",
                    "use the states of the knowledge file's variable", key=k)
    missing = [s for s in states if s not in data]
    if missing:
        d.error(node.line, node.column, f"{_where(path)} lacks the state(s) {', '.join(missing)}",
                "give a range for every state", key=path[-1])
        return ()
    out = []
    for s in states:
        lo, hi = data[s]
        if hi < lo:
            sub = node.value[s]
            d.error(sub.line, sub.column, f"{_where(path)}.{s} is [{lo}, {hi}]: low above high", "write [low, high]",
                    key=s)
        out.append((kind(lo), kind(hi)))
    return tuple(out)


def _pair(root: Node, path: list[str], data: list[Any], d: Diagnostics, kind: type = float) -> tuple[Any, ...]:
    lo, hi = data
    if hi < lo:
        node = _node_at(root, path)
        d.error(node.line, node.column, f"{_where(path)} is [{lo}, {hi}]: low above high", "write [low, high]",
                key=path[-1])
    return (kind(lo), kind(hi))


def load_perception(path: str | Path, model: KnowledgeModel) -> PerceptionConfig:
    """Load and validate a perception file (or a domain pack's) against ``model``.

    Raises
    ------
    KnowledgeError
        With every problem found, each at its line and column.
    """
    p = resolve_perception_path(path)
    root = read_yaml(p)
    d = Diagnostics(str(p))
    if root.kind != "mapping":
        raise KnowledgeError(f"a perception file must be a mapping, found a {root.kind}", str(p))
    _schema_errors(root, d)
    d.raise_if_errors()
    data = root.plain()
    plate = data["plate"]
    if plate not in model.instance_plates:
        node = root.value["plate"]
        d.error(node.line, node.column, f"plate '{plate}' is not an instance plate of the knowledge file",
                f"name one of: {', '.join(model.instance_plates) or '(none)'}", key="plate")
    cam = data["camera"]
    fp = cam["footprint"]
    pps = float(cam["pixels_per_subcell"])
    camera = Camera(int(cam["image"]["width"]), int(cam["image"]["height"]), pps, float(fp["along"]),
                    float(fp["across"]), float(fp.get("offset", 0.0)))
    for side, sub, name in ((camera.width, camera.along, "width"), (camera.height, camera.across, "height")):
        if abs(side - sub * pps) > 0.5:
            node = _node_at(root, ["camera", "image", name])
            d.error(node.line, node.column, f"camera.image.{name} is {side} pixels, but the footprint covers "
                    f"{sub:g} sub-cells of {pps:g} pixels = {sub * pps:g}",
                    "make the image size equal the footprint times pixels_per_subcell", key=name)
    sd = data["segmentation"]
    seg = Segmentation(float(sd["superpixel_size"]), float(sd["compactness"]), int(sd["histogram_bins"]),
                       float(sd["ground_below"]), float(sd["rock_above"]), float(sd["shadow_darker"]),
                       float(sd["vote_neighbours"]), float(sd["texture_correlation"]), int(sd["min_rock_pixels"]),
                       float(sd["outline_smoothing"]))
    pl = plate if plate in model.instance_plates else None
    feats = {k: _cuts(root, ["features", k], data["features"][k], model, d, pl) for k in ("circularity", "size", "colour")}
    uv = _cuts(root, ["uv"], data["uv"], model, d, None) if "uv" in data else None
    sc = data["scene"]
    f_states = {k: (f.states if f is not None else None) for k, f in feats.items()}
    scene = SceneRanges(
        rocks=_pair(root, ["scene", "rocks"], sc["rocks"], d, int),
        radius=_by_state(root, ["scene", "radius"], sc["radius"], f_states["size"], d),
        vertices=_by_state(root, ["scene", "vertices"], sc["vertices"], f_states["circularity"], d, int),
        lightness=_by_state(root, ["scene", "lightness"], sc["lightness"], f_states["colour"], d),
        ground_rgb=tuple(float(x) for x in sc["ground_rgb"]),  # type: ignore[arg-type]
        rock_rgb=tuple(float(x) for x in sc["rock_rgb"]),  # type: ignore[arg-type]
        ground_texture=float(sc["ground_texture"]),
        shadow_length=_pair(root, ["scene", "shadow_length"], sc["shadow_length"], d),
        shadow_darkening=_pair(root, ["scene", "shadow_darkening"], sc["shadow_darkening"], d),
        lighting_gradient=_pair(root, ["scene", "lighting_gradient"], sc["lighting_gradient"], d),
        noise=_pair(root, ["scene", "noise"], sc["noise"], d),
        uv_ground_rgb=tuple(float(x) for x in sc["uv_ground_rgb"]),  # type: ignore[arg-type]
        uv_powder_rgb=tuple(float(x) for x in sc["uv_powder_rgb"]),  # type: ignore[arg-type]
        uv_patches=_by_state(root, ["scene", "uv_patches"], sc["uv_patches"], uv.states if uv else None, d),
    )
    d.raise_if_errors()
    assert feats["circularity"] and feats["size"] and feats["colour"]
    return PerceptionConfig(plate, camera, seg, feats["circularity"], feats["size"], feats["colour"], uv, scene, str(p))
