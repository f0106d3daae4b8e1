# clutter as likely as an instance being seen
# expect: 18 | false_detection | not below | detection 0.5
geoplan-mission: 1
name: broken
knowledge: ../../domains/mars/knowledge.yaml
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
    detection: 0.5
    false_detection: 0.5  # <- here
    footprint: {along: 6, across: 4, offset: 2}
  uv: {reads: uv, kind: local, cost: 8}
budget: 20
