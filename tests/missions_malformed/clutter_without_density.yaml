# a camera that may see clutter on a plate without a density: the belief cannot weigh a detection
# expect: 18 | false_detection | plate 'plant' has no density | give plate 'plant' a density
geoplan-mission: 1
name: broken
knowledge: knowledge/no_density.yaml
grid: {rows: 10, cols: 10, subgrid: 4}
rover:
  start: {x: 1, y: 2, heading: 0}
  motions:
    forward: {turn: 0, advance: 1}
    left90: {turn: 2}
sensors:
  camera:
    reads: camera
    kind: footprint
    cost: 1
    detection: 0.9
    false_detection: 0.01  # <- here
    footprint: {along: 6, across: 4, offset: 2}
  uv: {reads: probe, kind: local, cost: 8}
budget: 20
